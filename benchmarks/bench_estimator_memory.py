"""Estimator memory over long missions: peak resident memory of ``navlab process`` (read the
dataset file, filter, smooth, build the result) for 100 Hz IMU + 1 Hz GNSS, 21 error states,
output at 1 Hz (or the rates in ``NAVLAB_MEMORY_RATES``), for missions of several hours — the
per-hour slope and the 24-hour figure.

Each mission is simulated in its own child process and written to a temporary dataset file
(IMU and GNSS streams only); a second child processes the file, so the peak RSS is the
estimator's own (plus the IMU data it must hold). ``NAVLAB_MEMORY_HOURS`` (comma-separated,
default ``2,4,8``; add ``24`` for the full day) selects the missions, ``NAVLAB_MEMORY_RATES``
(comma-separated output rates in Hz, ``imu`` = every IMU sample; default ``1``) the output
rates (each mission is simulated once and processed at every rate). With
``NAVLAB_BASELINE_SRC`` (a ``src`` folder of another navlab version) the same file is also
processed by that code, side by side.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from bench_estimator import SCENARIO
from harness import Row

SIMULATE = SCENARIO + textwrap.dedent("""
    import sys
    from navlab.data import Dataset, write_dataset
    from navlab.sim.run import simulate

    duration, path = float(sys.argv[1]), sys.argv[2]
    ds = simulate(scenario(duration, truth_rate="0.1 Hz")).dataset
    write_dataset(path, Dataset(streams={k: ds.streams[k] for k in ("imu", "gnss")}))
""")


PROCESS = textwrap.dedent("""
    import json, resource, sys, time
    from navlab.processing.config import FilterConfig, parse_config
    from navlab.processing.pipeline import run_estimator

    path, out, rate = sys.argv[1], sys.argv[2], sys.argv[3]
    init = {"mode": "given", "lat": "60 deg", "lon": "10 deg", "height": "100 m",
            "v_EB_N": ["15 m/s", 0, 0], "yaw": "0 deg", "sigma_pos": "1 m",
            "sigma_att": ["0.1 deg", "0.1 deg", "0.5 deg"]}
    filt = {"output_rate": None if rate == "imu" else float(rate)}
    if "output_rate" not in FilterConfig.model_fields:  # a version before the unit strings
        init = {"mode": "given", "lat_deg": 60, "lon_deg": 10, "height_m": 100,
                "v_EB_N_mps": [15, 0, 0], "yaw_deg": 0, "sigma_pos_m": [1, 1, 1],
                "sigma_att_deg": [0.1, 0.1, 0.5]}
        filt = {"output_rate_hz": filt["output_rate"]}
    cfg = parse_config({"dataset": path,
                        "imu": {"stream": "imu", "spec": "tactical", "scale_factors": True},
                        "streams": {"gnss": {"model": "gnss_position"}},
                        "init": init, "filter": filt})
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_estimator(cfg)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    json.dump({"seconds": wall, "cpu_s": cpu, "peak_mb": peak, "start_mb": rss0,
               "rows": int(res.filter.t.size)}, open(out, "w"))
""")


def _child(code: str, args: list[str], src: str | None = None) -> None:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = src
    subprocess.run([sys.executable, "-c", code, *args], check=True, env=env)


def measure(hours: float, baseline_src: str | None = None,
            rates: tuple[str, ...] = ("1",)) -> dict:
    """Simulate ``hours`` of data, process it at each output rate of ``rates`` (Hz or
    ``imu``; and with ``baseline_src`` by that code too): ``{rate: {code: figures}}``."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "mission.h5"
        _child(SIMULATE, [str(hours * 3600.0), str(path)])
        out: dict = {}
        for rate in rates:
            out[rate] = {}
            for name, src in (("navlab", None), ("baseline", baseline_src)):
                if name == "baseline" and src is None:
                    continue
                res = Path(d) / f"{name}.json"
                _child(PROCESS, [str(path), str(res), rate], src)
                out[rate][name] = json.loads(res.read_text())
        return out


def run() -> list[Row]:
    hours = [float(h) for h in os.environ.get("NAVLAB_MEMORY_HOURS", "2,4,8").split(",")]
    rates = tuple(r.strip() for r in os.environ.get("NAVLAB_MEMORY_RATES", "1").split(","))
    base = os.environ.get("NAVLAB_BASELINE_SRC")
    rows = []
    for h in hours:
        for rate, m in measure(h, base, rates).items():
            me = m["navlab"]
            notes = {"peak_rss_MB": f"{me['peak_mb']:.0f}", "cpu_s": f"{me['cpu_s']:.1f}",
                     "rows": str(me["rows"])}
            if "baseline" in m:
                b = m["baseline"]
                notes |= {"baseline_peak_MB": f"{b['peak_mb']:.0f}",
                          "baseline_s": f"{b['seconds']:.1f}",
                          "peak_ratio": f"{me['peak_mb'] / b['peak_mb']:.2f}"}
            what = "IMU-rate" if rate == "imu" else f"{rate} Hz"
            rows.append(Row(f"process {h:g} h, 100 Hz IMU + 1 Hz GNSS, 21 states, {what} output",
                            me["seconds"], "real time", h * 3600.0, notes))
    return rows
