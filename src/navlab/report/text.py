"""The short text summary printed after ``navlab process`` (and by the demo): innovation statistics
per stream and, when a truth is available, actual error against predicted σ for the filter and
the smoother. The numbers are those of the report's ``summary.json`` (:mod:`navlab.report`)."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from navlab.report.errors import truth_errors
from navlab.report.summary import error_stats, innovation_stats

__all__ = ["error_summary", "print_summary"]


def error_summary(result: Any, truth: Any) -> dict[str, dict[str, Any]]:
    """``{solution: error_stats}`` of the result's solutions against ``truth``."""
    sols = {"filter": result.filter}
    if result.smoother is not None:
        sols["smoother"] = result.smoother
    return {name: error_stats(truth_errors(sol, truth)) for name, sol in sols.items()}


def _fmt(x: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "—" if x is None else f"{x * scale:.{digits}g}"


def print_summary(result: Any, truth: Any = None, console: Console | None = None) -> None:
    """Print the innovation table and (with ``truth``) the error-vs-σ table."""
    console = console or Console()
    inn = Table(title="innovations (mean NIS of the accepted ones should be ≈ dof; re-admitted "
                      "samples excluded, as in the one-click verdict)")
    for col in ("stream", "samples", "rejected", "re-admitted", "dof", "mean NIS", "95 % band",
                "inside ±3σ"):
        inn.add_column(col)
    for stream, d in sorted(result.innovations.items()):
        st = innovation_stats(d)
        band = st.get("mean_nis_95") or (None, None)
        inn.add_row(
            escape(stream),
            str(st["count"]),
            str(st["rejected"]),
            str(st["readmitted"]),
            str(st["dof"]),
            _fmt(st.get("mean_nis")),
            f"{_fmt(band[0])} – {_fmt(band[1])}",
            _fmt(st.get("fraction_inside_3sigma"), digits=4),
        )
    console.print(inn)
    if truth is None:
        return
    stats = error_summary(result, truth)
    err = Table(title="actual error vs predicted σ")
    err.add_column("quantity")
    for name in stats:
        err.add_column(f"{name} RMS error", justify="right")
        err.add_column(f"{name} mean σ", justify="right")
    deg = 57.29577951308232
    for ax, unit, scale in (("horizontal", "m", 1.0), ("north", "m", 1.0), ("east", "m", 1.0),
                            ("down", "m", 1.0), ("roll", "°", deg), ("pitch", "°", deg),
                            ("yaw", "°", deg)):
        cells = []
        for st in stats.values():
            a = st.get(ax) or {}
            cells += [_fmt(a.get("rms"), scale), _fmt(a.get("mean_sigma"), scale)]
        err.add_row(escape(f"{ax} [{unit}]"), *cells)
    console.print(err)
