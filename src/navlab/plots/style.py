"""NavLab's plot colours, a figure factory and the PNG writer.

Importing navlab never selects a matplotlib backend: figures that are saved are plain
:class:`matplotlib.figure.Figure` objects (no pyplot, no GUI, drawn by Agg when written);
figures returned for interactive use are made by pyplot with the user's backend (notebooks
keep theirs).

Speed (most of a report's time is matplotlib's per-axis work): inside :func:`reused_figures`
a saved figure is cleared and drawn again for the next figure of the same layout, so its axes
and their tick objects are made once (the PNGs are pixel for pixel those of new figures,
``tests/test_plots.py``); PNGs are written as RGB at zlib level 1 (the figures are opaque:
lossless, ≈ 2× faster to encode than matplotlib's RGBA at level 6, and no larger).
"""

from __future__ import annotations

import contextlib
import contextvars
import io
from collections.abc import Iterator

import numpy as np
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
#: Resolution of the saved PNGs [dots per inch].
DPI = 110
#: zlib level of the saved PNGs (1: fastest; the plots compress well at any level).
PNG_LEVEL = 1

#: Figures free for reuse, by layout, while :func:`reused_figures` is active (else ``None``).
_POOL: contextvars.ContextVar[dict[tuple, list[Figure]] | None] = contextvars.ContextVar(
    "navlab_figure_pool", default=None)


@contextlib.contextmanager
def reused_figures() -> Iterator[None]:
    """Within this block, :func:`new_figure` (for saving) hands out a figure that
    :func:`save` has written before, of the same layout, cleared (:func:`_clear`): axes, spines
    and tick objects are then made once per layout instead of once per figure. The figures
    are released at the end of the block."""
    token = _POOL.set({})
    try:
        yield
    finally:
        _POOL.reset(token)


def _clear(fig: Figure) -> None:
    """Put a saved figure of :func:`new_figure` back to the state of a new one: every data
    artist, legend and label removed; limits, autoscaling, scales, aspect, grid and the
    property cycle reset. (Only what navlab's plot functions change is reset; the pixel
    comparison in ``tests/test_plots.py`` checks every report figure.)"""
    for leg in list(fig.legends):
        leg.remove()
    for ax in fig.axes:
        for art in [*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images,
                    *ax.tables, *ax.artists]:
            art.remove()
        if ax.legend_ is not None:
            ax.legend_.remove()
        ax.containers.clear()
        for loc in ("left", "center", "right"):
            ax.set_title("", loc=loc)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.grid(False, which="both")
        ax.set_xscale("linear")
        ax.set_yscale("linear")
        ax.set_aspect("auto")
        ax.set_prop_cycle(None)
        ax.set_xlim(0.0, 1.0)  # (a shared x turns autoscaling off on every sibling)
        ax.set_ylim(0.0, 1.0)
    for ax in fig.axes:
        ax.relim()
        ax.set_autoscale_on(True)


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
    pool = None if pyplot else _POOL.get()
    key = (nrows, ncols, sharex, tuple(size), bool(title))
    if pyplot:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(nrows, ncols, figsize=size, sharex=sharex, squeeze=False)
    elif pool is not None and pool.get(key):
        fig = pool[key].pop()
        _clear(fig)
        axes = np.array(fig.axes, dtype=object).reshape(nrows, ncols)
    else:
        fig = Figure(figsize=size, dpi=DPI)
        axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    if pool is not None:
        fig._navlab_layout = key  # save() returns it to the pool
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


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG at :data:`DPI`: drawn by Agg, stored as RGB at zlib level
    :data:`PNG_LEVEL` (the pixels of ``fig.savefig(format="png", dpi=DPI)`` without its alpha
    channel, which is opaque). A figure made by pyplot goes through ``savefig`` (its canvas
    stays the user's)."""
    buf = io.BytesIO()
    if fig.canvas.manager is not None or fig.dpi != DPI:
        fig.savefig(buf, format="png", dpi=DPI, pil_kwargs={"compress_level": PNG_LEVEL})
        return buf.getvalue()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    rgba = canvas.buffer_rgba()
    img = Image.frombuffer("RGBA", (rgba.shape[1], rgba.shape[0]), rgba, "raw", "RGBA", 0, 1)
    img.convert("RGB").save(buf, format="png", compress_level=PNG_LEVEL, dpi=(DPI, DPI))
    return buf.getvalue()


def save(fig: Figure, path) -> None:
    """Save as PNG (:func:`png_bytes`, written atomically) and release the figure (to the
    :func:`reused_figures` pool it came from, or from pyplot if it is registered there)."""
    from navlab.outputs import atomic_write_bytes

    data = png_bytes(fig)
    if fig.canvas.manager is not None:  # made by pyplot
        import matplotlib.pyplot as plt

        plt.close(fig)
    atomic_write_bytes(path, data)
    pool, key = _POOL.get(), getattr(fig, "_navlab_layout", None)
    if pool is not None and key is not None:
        pool.setdefault(key, []).append(fig)
