"""Simulation: trajectory (truth and ideal IMU increments), error processes, measurement times,
the scenario runner. The sensors' simulators are in :mod:`navlab.sensors`.

The trajectory names below are imported on first use, so ``navlab.sim.errors`` (the error
processes the sensor simulators draw from) loads without the trajectory integrator.
"""

from typing import Any

__all__ = ["ImuIncrements", "InitialState", "Segment", "Trajectory", "Truth"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from navlab.sim import trajectory

        return getattr(trajectory, name)
    raise AttributeError(f"module 'navlab.sim' has no attribute {name!r}")
