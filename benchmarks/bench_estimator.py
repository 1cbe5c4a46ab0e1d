"""Estimator: 1 h of 100 Hz IMU with 1 Hz GNSS, 21 error states (INS 9 + IMU biases 6 + IMU scale
factors 6), filter + smoother on one core: × real time and peak memory.

The baseline is real time (the goal is ≥ 1000×). Runs in a child process so its peak resident
memory is its own. With ``NAVLAB_BASELINE_SRC`` (the ``src`` folder of another navlab version,
e.g. a checkout of an older commit) that code runs the same case in alternation and a second
row gives the ratio. Wall times are the best of ``NAVLAB_BENCH_REPEAT`` (default 2) runs; the
CPU time of the same run is reported too (on a loaded machine it is the steadier figure).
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

DURATION = 3600.0

#: the benchmark mission (source text shared by the child processes of the estimator benches)
SCENARIO = textwrap.dedent("""
    def scenario(duration, **extra):
        from navlab.sim.scenario import parse_scenario
        return parse_scenario({
            "name": "bench_gnss_ins", "seed": 3, **extra,
            "trajectory": {"start": {"lat": "60 deg", "lon": "10 deg", "height": "100 m",
                                     "v_EB_B": {"value": [15, 0, 0], "unit": "m/s"}},
                           "segments": [{"duration": "60 s"},
                                        {"duration": "30 s",
                                         "omega_LB_B": {"value": [0, 0, 3], "unit": "deg/s"}},
                                        {"duration": f"{duration - 90} s"}]},
            "imu": {"rate": "100 Hz", "preset": "tactical"},
            "sensors": {"gnss": {"kind": "gnss_position", "times": {"rate": "1 Hz"}}},
        })
""")

CHILD = SCENARIO + textwrap.dedent("""
    import json, resource, sys, time
    try:
        from navlab.processing.config import FilterConfig, parse_config
        from navlab.processing.pipeline import run_estimator
    except ImportError:  # a baseline from before the issue-9 rebuild (NAVLAB_BASELINE_SRC)
        from navlab.estimation.config import FilterConfig, parse_config
        from navlab.estimation.ins_filter import run_estimator
    from navlab.sim.run import simulate

    duration, out = float(sys.argv[1]), sys.argv[2]
    ds = simulate(scenario(duration)).dataset
    # the key of this version (output_rate_hz before the unit strings)
    rate = "output_rate" if "output_rate" in FilterConfig.model_fields else "output_rate_hz"
    cfg = parse_config({"imu": {"stream": "imu", "spec": "tactical", "scale_factors": True},
                        "streams": {"gnss": {"model": "gnss_position"}},
                        "init": {"mode": "truth"}, "filter": {rate: 1.0}})
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_estimator(cfg, dataset=ds)
    t_est, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = sum(len(c) for c in res.blocks.values())
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    json.dump({"seconds": t_est, "cpu_s": cpu, "states": n, "peak_mb": peak,
               "filter_s": res.meta.get("filter_s"), "smoother_s": res.meta.get("smoother_s")},
              open(out, "w"))
""")



def measure(duration: float, src: str | None = None) -> dict:
    """One child run of ``duration`` seconds (with ``src`` on ``PYTHONPATH`` if given)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "m.json"
        subprocess.run([sys.executable, "-c", CHILD, str(duration), str(out)], check=True,
                       env=env)
        return json.loads(out.read_text())


def run() -> list[Row]:
    base = os.environ.get("NAVLAB_BASELINE_SRC")
    repeat = int(os.environ.get("NAVLAB_BENCH_REPEAT", "2"))
    codes = [None] + ([base] if base else [])
    for src in codes:
        measure(120.0, src)  # compile caches
    runs: dict = {src: [] for src in codes}
    for _ in range(repeat):  # alternate, so load changes hit both alike
        for src in codes:
            runs[src].append(measure(DURATION, src))
    best = {src: min(r, key=lambda m: m["seconds"]) for src, r in runs.items()}
    cpu = {src: min(m["cpu_s"] for m in r) for src, r in runs.items()}
    m = best[None]
    rows = [Row(f"filter + smoother, 1 h 100 Hz IMU + 1 Hz GNSS, {m['states']} states",
                m["seconds"], "real time (3600 s)", DURATION,
                {"peak_rss_MB": f"{m['peak_mb']:.0f}", "filter_s": f"{m['filter_s']:.2f}",
                 "smoother_s": f"{m['smoother_s']:.2f}", "cpu_s": f"{cpu[None]:.2f}",
                 "x_real_time_cpu": f"{DURATION / cpu[None]:.0f}"})]
    if base:
        b = best[base]
        rows.append(Row("the same, this code vs NAVLAB_BASELINE_SRC", m["seconds"],
                        "baseline code", b["seconds"],
                        {"baseline_peak_rss_MB": f"{b['peak_mb']:.0f}",
                         "cpu_ratio": f"{cpu[base] / cpu[None]:.2f}"}))
    return rows
