"""Simulation: trajectory (truth and ideal IMU increments), error processes, sensors."""

from navlab.sim.trajectory import ImuIncrements, InitialState, Segment, Trajectory, Truth

__all__ = ["ImuIncrements", "InitialState", "Segment", "Trajectory", "Truth"]
