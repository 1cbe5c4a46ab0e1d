"""A 24 h, 100 Hz IMU dataset file (8.64 M rows): a one-minute windowed read against the full
read of the same file (its baseline, measured in the same run; the goal is ≥ 10×), and
``navlab info`` on it (without reading the series)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from harness import Row, best_time

N = 8_640_000


def run() -> list[Row]:
    import navlab.data as nd

    rng = np.random.default_rng(0)
    s = nd.Stream("imu", "imu", 0.01 * np.arange(1, N + 1),
                  {"dt": np.full(N, 0.01),
                   "dtheta": np.round(rng.normal(size=(N, 3)) * 30 + 100) * 1e-7,
                   "dv": np.round(rng.normal(size=(N, 3)) * 30 + [0, 0, -9800]) * 1e-5})
    with tempfile.TemporaryDirectory() as tmp:
        path = nd.write_dataset(Path(tmp) / "day.h5", nd.Dataset([s]))
        full = best_time(lambda: nd.read_dataset(path), repeat=2, warmup=0)
        window = best_time(lambda: nd.read_dataset(path, t0=43200.0, t1=43260.0), repeat=5)
        t0 = time.perf_counter()
        nd.info_text(path)
        info = time.perf_counter() - t0
    return [Row("read a 1-min window of a 24 h 100 Hz IMU file", window, "full read", full,
                {"rows": str(N)}),
            Row("navlab info of that file (info_text)", info, None, None, {"rows": str(N)})]


if __name__ == "__main__":
    from harness import print_rows

    print_rows(run())
