"""Report against estimator on the demo (``navlab demo``'s AUV survey, 22 figures): the report's
CPU time as a ratio to the estimator's, measured side by side in one child process (warm numba
cache; ``NAVLAB_BENCH_REPEAT`` pairs, default 3, after one warm-up pair). Goal: the report
within 2× the estimator (report/estimator ≤ 2). Rows give the minima; notes the medians and
the min/median of the per-pair ratios (a loaded machine makes single pairs noisy). With
``NAVLAB_BASELINE_SRC`` (the ``src`` folder of another navlab version) that code runs the same
case and a second row gives its figures.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from harness import Row

CHILD = textwrap.dedent("""
    import json, sys, time
    from pathlib import Path
    import navlab
    from navlab.data import write_dataset
    try:
        from navlab.processing.config import load_config
    except ImportError:  # a baseline from before the package split
        from navlab.estimation.config import load_config
    from navlab.processing.pipeline import run_estimator
    from navlab.report import make_report
    from navlab.sim.run import simulate
    from navlab.sim.scenario import load_scenario

    out, repeat = Path(sys.argv[1]), int(sys.argv[2])
    scn, text = load_scenario("demo_auv")
    ds = simulate(scn, text).dataset
    write_dataset(out / "demo_auv.h5", ds)
    cfg, cfg_text = load_config(Path(navlab.__file__).parent / "configs" / "demo_auv.yaml")
    cfg = cfg.model_copy(update={"outputs": cfg.outputs.model_copy(
        update={"result": "r.h5", "csv": None})})
    est, rep = [], []
    for _ in range(repeat + 1):  # the first pair warms caches and imports
        c = time.process_time()
        res = run_estimator(cfg, cfg_text, base_dir=out)
        est.append(time.process_time() - c)
        c = time.process_time()
        files = make_report(res, out / "report", dataset=ds)
        rep.append(time.process_time() - c)
    json.dump({"estimator_cpu_s": est[1:], "report_cpu_s": rep[1:],
               "figures": len(files.plots)}, open(out / "m.json", "w"))
""")


def measure(src: str | None, repeat: int) -> dict:
    """CPU seconds of every timed pair: ``estimator_cpu_s``, ``report_cpu_s`` (lists)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, "-c", CHILD, d, str(repeat)], check=True, env=env)
        return json.loads((Path(d) / "m.json").read_text())


def run() -> list[Row]:
    base = os.environ.get("NAVLAB_BASELINE_SRC")
    repeat = int(os.environ.get("NAVLAB_BENCH_REPEAT", "3"))
    rows = []
    for label, src in [("this tree", None)] + ([("baseline src", base)] if base else []):
        m = measure(src, repeat)
        est, rep = m["estimator_cpu_s"], m["report_cpu_s"]
        ratios = [r / e for r, e in zip(rep, est, strict=True)]
        rows.append(Row(f"report vs estimator, demo ({label}), CPU", min(rep), "estimator",
                        min(est),
                        {"figures": str(m["figures"]),
                         "median report/estimator [s]":
                             f"{statistics.median(rep):.2f}/{statistics.median(est):.2f}",
                         "report/estimator per pair min/median":
                             f"{min(ratios):.2f}/{statistics.median(ratios):.2f}"}))
    return rows
