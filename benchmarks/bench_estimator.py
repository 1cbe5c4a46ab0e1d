"""Estimator: 1 h of 100 Hz IMU with 1 Hz GNSS, 21 error states (INS 9 + IMU biases 6 + IMU scale
factors 6), filter + smoother on one core: × real time and peak memory.

The baseline is real time (the goal is ≥ 1000×). Runs in a child process so its peak resident
memory is its own.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from harness import Row

DURATION = 3600.0

CHILD = textwrap.dedent("""
    import json, resource, sys, time
    from navlab.data import write_dataset
    from navlab.estimation.config import parse_config
    from navlab.estimation.ins_filter import run_estimator
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    duration, out = float(sys.argv[1]), sys.argv[2]
    scn = parse_scenario({
        "name": "bench_gnss_ins", "seed": 3,
        "trajectory": {"start": {"lat": "60 deg", "lon": "10 deg", "height": "100 m",
                                 "v_EB_B": {"value": [15, 0, 0], "unit": "m/s"}},
                       "segments": [{"duration": "60 s"},
                                    {"duration": "30 s",
                                     "omega_LB_B": {"value": [0, 0, 3], "unit": "deg/s"}},
                                    {"duration": f"{duration - 90} s"}]},
        "imu": {"rate": "100 Hz", "preset": "tactical"},
        "sensors": {"gnss": {"kind": "gnss_position", "times": {"rate": "1 Hz"}}},
    })
    ds = simulate(scn).dataset
    cfg = parse_config({"imu": {"stream": "imu", "spec": "tactical", "scale_factors": True},
                        "streams": {"gnss": {"model": "gnss_position"}},
                        "init": {"mode": "truth"}, "filter": {"output_rate_hz": 1.0}})
    t0 = time.perf_counter()
    res = run_estimator(cfg, dataset=ds)
    t_est = time.perf_counter() - t0
    n = sum(len(c) for c in res.blocks.values())
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    json.dump({"seconds": t_est, "states": n, "peak_mb": peak,
               "filter_s": res.meta.get("filter_s"), "smoother_s": res.meta.get("smoother_s")},
              open(out, "w"))
""")


def measure(duration: float) -> dict:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "m.json"
        subprocess.run([sys.executable, "-c", CHILD, str(duration), str(out)], check=True)
        return json.loads(out.read_text())


def run() -> list[Row]:
    measure(120.0)  # compile caches
    m = measure(DURATION)
    return [Row(f"filter + smoother, 1 h 100 Hz IMU + 1 Hz GNSS, {m['states']} states",
                m["seconds"], "real time (3600 s)", DURATION,
                {"peak_rss_MB": f"{m['peak_mb']:.0f}", "filter_s": f"{m['filter_s']:.2f}",
                 "smoother_s": f"{m['smoother_s']:.2f}"})]
