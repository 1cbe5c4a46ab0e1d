"""Simulate 1 h at 200 Hz IMU with every aiding-sensor kind: seconds and × real time.

The baseline is real time itself (the goal is ≥ 1000× real time on one core); the write of
the dataset to HDF5 is timed separately.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from harness import Row
from navlab.data import write_dataset
from navlab.sim.run import simulate
from navlab.sim.scenario import parse_scenario

DURATION = 3600.0


def scenario(duration: float = DURATION) -> dict:
    s = lambda rate: {"rate": rate}  # noqa: E731
    return {
        "name": "bench_all_sensors",
        "seed": 7,
        "trajectory": {
            "start": {
                "lat": "59.5 deg",
                "lon": "10.5 deg",
                "height": "-50 m",
                "v_EB_B": {"value": [2, 0, 0], "unit": "m/s"},
            },
            "segments": [
                {"duration": "60 s"},
                {
                    "pattern": "lawnmower",
                    "line_length": "1 km",
                    "spacing": "100 m",
                    "n_lines": 6,
                    "speed": "2 m/s",
                    "turn_radius": "30 m",
                },
                {"duration": f"{duration - 60 - 3335.62:.3f} s"},
            ],
        },
        "imu": {"rate": "200 Hz", "preset": "tactical"},
        "sensors": {
            "gnss": {"kind": "gnss_position", "times": s("1 Hz")},
            "gnss_velocity": {"kind": "gnss_velocity", "times": s("1 Hz")},
            "gnss_heading": {
                "kind": "gnss_heading",
                "times": s("1 Hz"),
                "errors": {"sigma": "0.1 deg"},
            },
            "dvl": {"kind": "dvl_bottom_track", "times": s("5 Hz"), "errors": {"seabed": "150 m"}},
            "dvl_water": {
                "kind": "dvl_water_track",
                "times": s("5 Hz"),
                "errors": {"current_N": {"value": [0.2, 0.1, 0], "unit": "m/s"}},
            },
            "depth": {"kind": "depth", "times": s("5 Hz")},
            "compass": {"kind": "compass", "times": s("5 Hz")},
            "zupt": {"kind": "zupt", "times": s("1 Hz")},
            "usbl": {
                "kind": "usbl",
                "times": s("0.5 Hz"),
                "errors": {"ship": ["59.505 deg", "10.51 deg"]},
            },
            "range": {
                "kind": "range",
                "times": s("0.5 Hz"),
                "errors": {"transponder": ["59.502 deg", "10.505 deg", "150 m"]},
            },
        },
    }


def run() -> list[Row]:
    scn = parse_scenario(scenario())
    simulate(parse_scenario(scenario(60.0 + 3335.62 + 10.0)))  # compile / warm caches
    t0 = time.perf_counter()
    res = simulate(scn)
    t_sim = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        write_dataset(Path(d) / "bench.h5", res.dataset)
        t_write = time.perf_counter() - t0
    n_imu = res.dataset.streams["imu"].n
    return [
        Row(
            "simulate 1 h, 200 Hz IMU + 10 aiding sensors",
            t_sim,
            "real time (3600 s)",
            DURATION,
            {"imu_samples": str(n_imu), "write_hdf5_s": f"{t_write:.2f}"},
        ),
    ]
