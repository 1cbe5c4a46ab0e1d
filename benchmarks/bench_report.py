"""Report against estimator on the demo (``navlab demo``'s AUV survey, 22 figures): the report's
CPU time as a ratio to the estimator's, measured side by side in one child process (warm numba
cache, best of ``NAVLAB_BENCH_REPEAT`` runs, default 2). Goal: the report within 2× the
estimator (ratio estimator/report ≥ 0.5). With ``NAVLAB_BASELINE_SRC`` (the ``src`` folder of
another navlab version) that code runs the same case and a second row gives its figures.
"""

from __future__ import annotations

import json
import os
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
    from navlab.processing.config import load_config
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
    json.dump({"estimator_cpu_s": min(est[1:]), "report_cpu_s": min(rep[1:]),
               "figures": len(files.plots)}, open(out / "m.json", "w"))
""")


def measure(src: str | None, repeat: int) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, "-c", CHILD, d, str(repeat)], check=True, env=env)
        return json.loads((Path(d) / "m.json").read_text())


def run() -> list[Row]:
    base = os.environ.get("NAVLAB_BASELINE_SRC")
    repeat = int(os.environ.get("NAVLAB_BENCH_REPEAT", "2"))
    rows = []
    for label, src in [("this tree", None)] + ([("baseline src", base)] if base else []):
        m = measure(src, repeat)
        rows.append(Row(f"report vs estimator, demo ({label}), CPU", m["report_cpu_s"],
                        "estimator", m["estimator_cpu_s"],
                        {"figures": str(m["figures"]),
                         "report/estimator": f"{m['report_cpu_s'] / m['estimator_cpu_s']:.2f}"}))
    return rows
