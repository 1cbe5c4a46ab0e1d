"""Time-axis checks and documented repairs: order, duplicates, gaps, rate jitter.

Repairs (``policy``, applied in the order given):

- ``"error"`` (default): any time not strictly after its predecessor raises an error naming
  the file, line (when known), stream, row and the ``t`` column.
- ``"sort"``: stable sort of all samples by time (equal times keep their file order).
- ``"drop_exact_duplicates"``: drop a sample whose time *and* values equal the previous
  sample's (a logger that wrote a record twice). Needs ``values``.
- ``"drop_duplicates"``: drop a sample whose time equals the previous kept sample's, keeping
  the first; how many of them had different values is reported.
- ``"drop_backwards"``: drop every sample whose time is not after the largest time before it
  (the clock stepped back; the samples until it catches up are dropped).

Whatever remains must be strictly increasing, otherwise an error names the first bad row.
Every dropped or moved sample is listed in the :class:`TimeReport` (rows, and source lines).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navlab.data import DatasetError, Stream
from navlab.preproc.report import Report

__all__ = ["POLICIES", "TimeReport", "check_stream_time", "check_time", "time_statistics"]

log = logging.getLogger("navlab.preproc")

POLICIES = ("error", "sort", "drop_exact_duplicates", "drop_duplicates", "drop_backwards")


@dataclass
class TimeReport(Report):
    """What the time check found and did. Rows are 0-based input rows; lines are 1-based."""

    step: str = "time check"
    source: str | None = None
    stream: str | None = None
    policy: tuple[str, ...] = ()
    n_in: int = 0
    n_out: int = 0
    n_duplicates: int = 0
    n_backwards: int = 0
    first_bad_row: int | None = None
    actions: list[str] = field(default_factory=list)
    dropped_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    dropped_lines: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    n_moved: int = 0
    n_conflicting_duplicates: int = 0
    median_dt: float = float("nan")
    rate_hz: float = float("nan")
    dt_min: float = float("nan")
    dt_max: float = float("nan")
    dt_std: float = float("nan")
    dt_p01: float = float("nan")
    dt_p99: float = float("nan")
    gap_factor: float = 5.0
    gap_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    gap_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gap_duration: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> bool:
        """True when the input needed no repair and has no gaps."""
        return self.n_in == self.n_out and self.n_moved == 0 and self.gap_rows.size == 0


def time_statistics(t: np.ndarray, gap_factor: float = 5.0) -> dict[str, Any]:
    """Interval statistics of increasing times: median/min/max/std/1 %/99 % of Δt, rate, gaps.

    A gap is an interval longer than ``gap_factor`` × the median interval; ``gap_rows`` are the
    rows that end a gap (the first sample after it).
    """
    out: dict[str, Any] = {"gap_factor": float(gap_factor)}
    if t.size < 2:
        return out
    d = np.diff(t)
    med = float(np.median(d))
    out.update(median_dt=med, rate_hz=1.0 / med if med > 0 else float("nan"),
               dt_min=float(d.min()), dt_max=float(d.max()), dt_std=float(d.std()),
               dt_p01=float(np.percentile(d, 1)), dt_p99=float(np.percentile(d, 99)))
    g = np.flatnonzero(d > gap_factor * med) if med > 0 else np.zeros(0, np.int64)
    out.update(gap_rows=(g + 1).astype(np.int64), gap_start=t[g].copy(), gap_duration=d[g].copy())
    return out


def _fail(msg: str, row: int, lines: np.ndarray | None, source: Any, stream: str | None
          ) -> DatasetError:
    if lines is not None:
        from navlab.io.errors import ParseError

        return ParseError(msg, file=source, line=int(lines[row]), column="t", stream=stream,
                          row=row)
    return DatasetError(msg, file=source, stream=stream, field="t", row=row)


def _where(row: int, lines: np.ndarray | None) -> str:
    return f"line {int(lines[row])}" if lines is not None else f"row {row}"


def check_time(
    t: Any,
    *,
    policy: str | Sequence[str] = "error",
    gap_factor: float = 5.0,
    values: np.ndarray | None = None,
    lines: np.ndarray | None = None,
    source: Any = None,
    stream: str | None = None,
) -> tuple[np.ndarray, TimeReport]:
    """Check (and repair with ``policy``) the times ``t`` [s]; returns ``(keep, report)``.

    ``keep`` are the input rows to use, in their new order. ``values`` (N, k) are the sample
    values (for ``drop_exact_duplicates`` and the conflict count); ``lines`` the source line of
    each row (for messages). NaN/inf times are always an error.
    """
    policies = (policy,) if isinstance(policy, str) else tuple(policy)
    for p in policies:
        if p not in POLICIES:
            raise ValueError(f"unknown time policy {p!r}; use one of {', '.join(POLICIES)}")
    t = np.asarray(t, dtype=np.float64)
    n = t.size
    lines = None if lines is None else np.asarray(lines)
    v = None if values is None else np.asarray(values, dtype=np.float64).reshape(n, -1)
    rep = TimeReport(source=None if source is None else str(source), stream=stream,
                     policy=policies, n_in=n, gap_factor=float(gap_factor))
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.argmax(bad))
        raise _fail(f"time is {float(t[i])} (must be a finite number)", i, lines, source, stream)
    if n > 1:
        d = np.diff(t)
        rep.n_duplicates = int((d == 0).sum())
        rep.n_backwards = int((d < 0).sum())
        nb = np.flatnonzero(d <= 0)
        rep.first_bad_row = int(nb[0] + 1) if nb.size else None
    keep = np.arange(n)
    for p in policies:
        tk = t[keep]
        if p == "error":
            if tk.size > 1 and (np.diff(tk) <= 0).any():
                j = int(np.argmax(np.diff(tk) <= 0)) + 1
                i, i0 = int(keep[j]), int(keep[j - 1])
                what = "duplicates" if tk[j] == tk[j - 1] else "is before"
                raise _fail(
                    f"time {float(tk[j])!r} {what} the time {float(tk[j - 1])!r} of "
                    f"{_where(i0, lines)}; "
                    "times must be strictly increasing (repair with policy 'sort', "
                    "'drop_duplicates', 'drop_exact_duplicates' or 'drop_backwards')",
                    i, lines, source, stream)
        elif p == "sort":
            order = np.argsort(tk, kind="stable")
            moved = int((order != np.arange(order.size)).sum())
            if moved:
                keep = keep[order]
                rep.n_moved += moved
                rep.actions.append(f"sorted by time: {moved} sample(s) moved")
        else:
            if tk.size < 2:
                continue
            if p == "drop_backwards":
                prev_max = np.maximum.accumulate(tk)[:-1]
                drop = np.concatenate([[False], tk[1:] <= prev_max])
            else:
                same_t = np.concatenate([[False], tk[1:] == tk[:-1]])
                same_v = np.ones(tk.size, bool)
                if v is not None:
                    vk = v[keep]
                    eq = (vk[1:] == vk[:-1]) | (np.isnan(vk[1:]) & np.isnan(vk[:-1]))
                    same_v = np.concatenate([[True], eq.all(axis=1)])
                elif p == "drop_exact_duplicates":
                    raise ValueError("policy 'drop_exact_duplicates' needs the sample values")
                if p == "drop_exact_duplicates":
                    drop = same_t & same_v
                else:
                    # runs of equal times: keep the first of each run
                    drop = same_t
                    first = np.maximum.accumulate(np.where(~same_t, np.arange(tk.size), 0))
                    if v is not None:
                        vk = v[keep]
                        diff = ~((vk == vk[first]) | (np.isnan(vk) & np.isnan(vk[first]))).all(1)
                        rep.n_conflicting_duplicates += int((drop & diff).sum())
            if drop.any():
                rows = keep[drop]
                rep.dropped_rows = np.concatenate([rep.dropped_rows, rows]).astype(np.int64)
                if lines is not None:
                    rep.dropped_lines = np.concatenate([rep.dropped_lines, lines[rows]]
                                                       ).astype(np.int64)
                where = ", ".join(_where(int(r), lines) for r in rows[:5])
                rep.actions.append(f"{p}: dropped {rows.size} sample(s) ({where}"
                                   f"{', …' if rows.size > 5 else ''})")
                keep = keep[~drop]
    tk = t[keep]
    if tk.size > 1 and (np.diff(tk) <= 0).any():
        j = int(np.argmax(np.diff(tk) <= 0)) + 1
        raise _fail(f"time {float(tk[j])!r} is not after {float(tk[j - 1])!r} after the repairs "
                    f"{policies}", int(keep[j]), lines, source, stream)
    rep.n_out = int(keep.size)
    for k, val in time_statistics(tk, gap_factor).items():
        setattr(rep, k, val)
    if rep.gap_rows.size:
        rep.gap_rows = keep[rep.gap_rows].astype(np.int64)
    for a in rep.actions:
        log.warning("%s%s: %s", "" if source is None else f"{source}: ",
                    stream or "stream", a)
    return keep, rep


def check_stream_time(stream: Stream, *, policy: str | Sequence[str] = "error",
                      gap_factor: float = 5.0) -> tuple[Stream, TimeReport]:
    """:func:`check_time` on a stream (build a broken one with ``Stream(..., validate=False)``);
    returns the repaired, validated stream and the report."""
    stream = dataclasses.replace(
        stream, t=np.asarray(stream.t, dtype=np.float64),
        fields={k: np.asarray(v) for k, v in stream.fields.items()},
        sigma=None if stream.sigma is None else np.asarray(stream.sigma),
        cov=None if stream.cov is None else np.asarray(stream.cov),
        quality=None if stream.quality is None else np.asarray(stream.quality),
        validate=False)
    per = stream.per_sample()
    n = np.shape(stream.t)[0]
    cols = [np.asarray(a, dtype=np.float64).reshape(n, -1) for k, a in per.items() if k != "t"]
    values = np.concatenate(cols, axis=1) if cols else None
    keep, rep = check_time(stream.t, policy=policy, gap_factor=gap_factor, values=values,
                           stream=stream.name)
    s = stream.rows(keep) if rep.n_out != rep.n_in or rep.n_moved else stream
    return s.check(), rep
