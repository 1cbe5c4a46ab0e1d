"""Plots in NavLab's colours: black truth, blue measurements, magenta navigation equations,
green Kalman filter, red smoothed. Saved figures are plain matplotlib ``Figure`` objects
rendered by Agg; importing navlab never selects a backend (notebooks keep theirs).

Modules: :mod:`~navlab.plots.results` (estimator results), :mod:`~navlab.plots.simulation`
(simulations), :mod:`~navlab.plots.lines` (gaps, decimation, unwrapping, robust limits, time
axis), :mod:`~navlab.plots.quantities` (names and display units),
:mod:`~navlab.plots.truth` (true value of each estimated block), :mod:`~navlab.plots.ins`
(the pure-INS curve)."""

from navlab.plots.simulation import save_simulation_plots
from navlab.plots.style import COLORS

__all__ = ["COLORS", "save_simulation_plots"]
