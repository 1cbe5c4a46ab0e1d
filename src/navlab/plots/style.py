"""NavLab's plot colours and a figure factory.

Importing navlab never selects a matplotlib backend: figures that are saved are plain
:class:`matplotlib.figure.Figure` objects (no pyplot, no GUI, rendered by Agg when written);
figures returned for interactive use are made by pyplot with the user's backend (notebooks
keep theirs).
"""

from __future__ import annotations

from matplotlib.figure import Figure

#: The colours used everywhere (also in Gade's thesis).
COLORS = {
    "truth": "black",
    "measurement": "tab:blue",
    "ins": "magenta",
    "filter": "green",
    "smoother": "red",
}
#: A position stream withheld from the estimator and used as a reference only.
REFERENCE_STYLE = {"marker": "o", "ls": "none", "ms": 4.0, "mfc": "none", "mew": 0.8,
                   "color": "0.35", "zorder": 1.8}

#: Margins [inch] of the fixed layout (no tight-layout pass: it costs a second draw).
_MARGINS = {"left": 0.95, "right": 0.2, "top": 0.45, "bottom": 0.55, "hspace": 0.28}


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    title: str = "",
    sharex: bool = True,
    size: tuple[float, float] = (10.0, 7.0),
    pyplot: bool = False,
):
    """A figure and its axes array (always indexable as ``axes[i]`` for one column).

    ``pyplot=False`` (for saving): a plain ``Figure`` with a fixed layout, not registered with
    pyplot; ``True``: made by ``pyplot.subplots`` for interactive display."""
    if pyplot:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(nrows, ncols, figsize=size, sharex=sharex, squeeze=False)
    else:
        fig = Figure(figsize=size)
        axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    w, h = size
    m = _MARGINS
    top = m["top"] + (0.1 if title else 0.0)
    gap = m["hspace"] if sharex else 0.6  # room for the x tick labels of every panel
    axis_h = max((h - top - m["bottom"] - (nrows - 1) * gap) / nrows, 0.3)
    fig.subplots_adjust(left=m["left"] / w, right=1 - m["right"] / w, top=1 - top / h,
                        bottom=m["bottom"] / h, hspace=gap / axis_h, wspace=0.25)
    if title:
        fig.suptitle(title, y=1 - 0.12 / h, va="top")
    return fig, (axes[:, 0] if ncols == 1 else axes)


def save(fig: Figure, path) -> None:
    """Save as PNG (written atomically) and release the figure (also from pyplot, if it is
    registered there)."""
    import io

    from navlab.outputs import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    if fig.canvas.manager is not None:  # made by pyplot
        import matplotlib.pyplot as plt

        plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
