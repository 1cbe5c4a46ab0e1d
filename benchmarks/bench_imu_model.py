"""IMU model: ``simulate_imu`` on 1 h of 200 Hz increments (720 000 samples) with every error
process on (white noise, bias, bias instability, random walk, scale factor, misalignment,
quantisation): seconds and × real time (the goal is ≥ 1000×; the speed claim of the former
``test_one_hour_at_200_hz_is_fast``, which asserted < 2 s on the clock).
"""

from __future__ import annotations

import numpy as np

from harness import Row, best_time
from navlab.sim.imu import ImuSpec, simulate_imu
from navlab.sim.seeding import sensor_rng

DURATION = 3600.0
RATE = 200.0


def increments(n: int, dt: float):
    """A rotating, accelerating ideal increment stream (sensor frame)."""
    t = np.arange(1, n + 1) * dt
    w = np.stack([0.1 * np.sin(0.3 * t), 0.05 * np.ones(n), -0.2 * np.cos(0.1 * t)], axis=1)
    f = np.stack([0.5 * np.cos(0.2 * t), 0.1 * np.ones(n), -9.81 + 0.3 * np.sin(t)], axis=1)
    return t, np.full(n, dt), w * dt, f * dt


SPEC = ImuSpec(
    gyro={"white": 0.1, "bias": 1.0, "bias_instability": 0.3, "bias_random_walk": 0.01,
          "scale_factor": 100.0, "misalignment": 50.0, "quantization": 1e-6},
    accel={"white": 0.03, "bias": 1000.0, "bias_instability": 100.0, "bias_random_walk": 1.0,
           "scale_factor": 300.0, "misalignment": 50.0, "quantization": 1e-5},
)


def run() -> list[Row]:
    n = int(DURATION * RATE)
    t, dt, dth, dv = increments(n, 1.0 / RATE)
    simulate_imu(SPEC, t[:100], dt[:100], dth[:100], dv[:100], sensor_rng(0, "imu"))  # compile
    s = best_time(lambda: simulate_imu(SPEC, t, dt, dth, dv, sensor_rng(0, "imu")), repeat=3)
    return [Row("simulate_imu, 1 h at 200 Hz, every error process", s, "real time (3600 s)",
                DURATION, {"samples": str(n)})]
