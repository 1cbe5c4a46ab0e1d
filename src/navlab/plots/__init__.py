"""Plots in NavLab's colours: black truth, blue measurements, magenta navigation equations,
green Kalman filter, red smoothed. Matplotlib with the non-interactive Agg backend."""

from navlab.plots.simulation import save_simulation_plots
from navlab.plots.style import COLORS

__all__ = ["COLORS", "save_simulation_plots"]
