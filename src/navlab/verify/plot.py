"""The plot of a Monte Carlo check: the mean NEES against its χ² bounds (``navlab montecarlo
--plot``; the command itself is in :mod:`navlab.cli`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from navlab.verify.montecarlo import MonteCarloResult

__all__ = ["plot_nees"]


def plot_nees(res: MonteCarloResult, path: str | Path) -> Path:
    """PNG of the mean NEES over the runs vs time, one panel per block (pos, vel, att), filter
    (green) and smoother (red), with the two-sided χ² bounds (black, dashed) and the expected
    value 3 (grey)."""
    import numpy as np

    from navlab.plots.style import COLORS, new_figure, save
    from navlab.verify.montecarlo import BLOCKS, SOLUTIONS

    lo, hi = res.bounds()
    fig, axes = new_figure(3, 1, title=f"Monte Carlo {res.scenario}: mean NEES of {res.runs} "
                           f"runs, {100 * res.prob:g} % bounds")
    for i, (ax, b) in enumerate(zip(axes, BLOCKS, strict=True)):
        for s in SOLUTIONS:
            f = res.inside(s)[i]
            ax.plot(res.t, res.mean_nees(s)[:, i], color=COLORS[s], lw=1.0,
                    label=f"{s} ({100 * f:.0f} % inside)")
        ax.axhline(3.0, color="0.6", lw=0.8)
        for v in (lo, hi):
            ax.axhline(v, color="black", ls="--", lw=0.8)
        if res.t_skip > res.t[0]:
            ax.axvspan(res.t[0], res.t_skip, color="0.9")
        top = max(2.0 * hi, float(np.nanpercentile(
            np.concatenate([res.mean_nees(s)[:, i] for s in SOLUTIONS]), 99)))
        ax.set_ylim(0.0, top)
        ax.set_ylabel(f"{b} NEES")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    out = Path(path)
    save(fig, out)
    return out
