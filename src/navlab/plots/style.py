"""NavLab's plot colours and a figure factory (Agg backend: works without a display)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

#: The colours used everywhere (also in Gade's thesis).
COLORS = {
    "truth": "black",
    "measurement": "tab:blue",
    "ins": "magenta",
    "filter": "green",
    "smoother": "red",
}


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    title: str = "",
    sharex: bool = True,
    size: tuple[float, float] = (10.0, 7.0),
):
    """A figure and its axes array (always 2-D-indexable as ``axes[i]`` for one column)."""
    fig, axes = plt.subplots(nrows, ncols, figsize=size, sharex=sharex, squeeze=False)
    if title:
        fig.suptitle(title)
    return fig, (axes[:, 0] if ncols == 1 else axes)


def save(fig: Figure, path) -> None:
    """Save as PNG (tight layout; written atomically) and release the figure's memory."""
    import io

    from navlab.outputs import atomic_write_bytes

    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
