"""A small benchmark harness: time a candidate and a baseline in the same run, report the ratio.

Every figure navlab publishes about speed comes from here, as ``baseline time / navlab time``
measured side by side on the same machine in the same process, so machine speed cancels out.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class Row:
    """One benchmark line: a navlab timing, optionally against a baseline timing."""

    name: str
    seconds: float
    baseline: str | None = None
    baseline_seconds: float | None = None
    notes: dict[str, str] = field(default_factory=dict)

    @property
    def speedup(self) -> float | None:
        """``baseline_seconds / seconds`` (> 1: navlab is faster)."""
        if self.baseline_seconds is None:
            return None
        return self.baseline_seconds / self.seconds


def best_time(fn: Callable[[], object], repeat: int = 5, warmup: int = 1) -> float:
    """Best wall-clock time [s] of ``fn()`` over ``repeat`` runs, after ``warmup`` untimed runs.

    The minimum is the least noisy estimate of the cost (noise only ever adds time).
    """
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        gc.collect()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def compare(
    name: str,
    fn: Callable[[], object],
    baseline: str | None = None,
    baseline_fn: Callable[[], object] | None = None,
    repeat: int = 5,
    **notes: str,
) -> Row:
    """Time ``fn`` and (optionally) ``baseline_fn`` alternately in this process; return a Row."""
    t = best_time(fn, repeat)
    tb = best_time(baseline_fn, repeat) if baseline_fn is not None else None
    return Row(name, t, baseline, tb, dict(notes))


def print_rows(rows: list[Row]) -> None:
    """Print rows as a table (rich)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="navlab benchmarks (ratio = baseline time / navlab time)")
    for col in ("benchmark", "navlab [s]", "baseline", "baseline [s]", "ratio", "notes"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r.name,
            f"{r.seconds:.4g}",
            r.baseline or "—",
            "—" if r.baseline_seconds is None else f"{r.baseline_seconds:.4g}",
            "—" if r.speedup is None else f"{r.speedup:.2f}×",
            "; ".join(f"{k}={v}" for k, v in r.notes.items()),
        )
    Console(width=200).print(table)
