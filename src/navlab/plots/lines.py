"""What goes onto an axis, prepared for a reader: lines broken at gaps, decimated for display
by min/max envelopes, angles without ±180° jumps, y-limits that a start-up transient cannot
flatten (points outside marked at the edge) and a time axis in seconds from the start.

All functions take and return numpy arrays; nothing here draws except :func:`apply_limits`
(limits and edge marks on a matplotlib axis). Statistics never use these display arrays.
"""

from __future__ import annotations

import datetime as _dt
import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Points kept per line for display: min and max of each of ``MAX_LINE_POINTS/2`` time bins
#: (≈ 2 per pixel column of a 10-inch, 110 dpi figure).
MAX_LINE_POINTS = 4000
#: A line is broken (NaN inserted) where the time step exceeds this many median steps.
GAP_FACTOR = 5.0
#: Share of the time span at the start excluded when the robust limits are computed.
TRANSIENT_FRACTION = 0.1
#: Robust limits are used only when the full data range is this many times wider.
CLIP_RATIO = 3.0

__all__ = [
    "CLIP_RATIO",
    "GAP_FACTOR",
    "MAX_LINE_POINTS",
    "TimeAxis",
    "align_angles",
    "apply_limits",
    "gap_starts",
    "line_xy",
    "minmax_decimate",
    "robust_limits",
    "time_axis",
    "unwrap_angle",
]


# --------------------------------------------------------------------------- time axis


@dataclass(frozen=True)
class TimeAxis:
    """Plot time = data time − ``t0`` [s]; ``label`` names the start epoch."""

    t0: float
    label: str

    def __call__(self, t: ArrayLike) -> Array:
        return np.asarray(t, dtype=float) - self.t0


def _gps_week(streams: Mapping[str, Any] | None) -> int | None:
    """The GPS week the data clock counts from, when a stream's importer recorded one
    (``params['gps_week']`` with a GPST ``time_system``)."""
    for s in (streams or {}).values():
        p = getattr(s, "params", None) or {}
        week, system = p.get("gps_week"), str(p.get("time_system", ""))
        try:
            week = int(week)
        except (TypeError, ValueError):
            continue
        if week > 0 and system.startswith("GPST"):
            return week
    return None


def time_axis(t0: float, streams: Mapping[str, Any] | None = None) -> TimeAxis:
    """Seconds from ``t0`` (the first filter sample), labelled with the start epoch: GPS date
    and time when the data clock is GPST seconds of a known week, else ``t0`` on the clock."""
    t0 = float(t0)
    week = _gps_week(streams)
    if week is not None:
        gps0 = _dt.datetime(1980, 1, 6)
        start = gps0 + _dt.timedelta(weeks=week, seconds=t0)
        return TimeAxis(t0, f"time from {start:%Y-%m-%d %H:%M:%S} GPST (week {week}, "
                            f"{t0:.1f} s) [s]")
    return TimeAxis(t0, f"time from start [s] (start: t = {t0:.3f} s of the data clock)")


# --------------------------------------------------------------------------- lines


def gap_starts(t: ArrayLike, factor: float = GAP_FACTOR) -> NDArray[np.intp]:
    """Indices ``i`` with ``t[i+1] − t[i]`` > ``factor`` × the median step (a gap follows i)."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return np.empty(0, dtype=np.intp)
    d = np.diff(t)
    med = np.median(d)
    if not med > 0:
        return np.empty(0, dtype=np.intp)
    return np.flatnonzero(d > factor * med)


def minmax_decimate(t: ArrayLike, y: ArrayLike, max_points: int = MAX_LINE_POINTS
                    ) -> tuple[Array, Array]:
    """At most ≈ ``max_points`` points that draw like ``(t, y)``: the minimum and the maximum
    of each of ``max_points/2`` equal-count bins, in time order (extremes are never dropped;
    NaN is ignored, an all-NaN bin gives NaN)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    nb = max(1, int(max_points) // 2)
    if n <= max_points:
        return t, y
    k = int(np.ceil(n / nb))
    m = (n // k) * k
    bins_y = y[:m].reshape(-1, k)
    ok = np.isfinite(bins_y)
    imin = np.argmin(np.where(ok, bins_y, np.inf), axis=1)
    imax = np.argmax(np.where(ok, bins_y, -np.inf), axis=1)
    first, second = np.minimum(imin, imax), np.maximum(imin, imax)
    base = np.arange(bins_y.shape[0]) * k
    idx = np.column_stack([base + first, base + second]).reshape(-1)
    if m < n:  # the short last bin
        tail = y[m:]
        okt = np.isfinite(tail)
        if okt.any():
            a = m + int(np.argmin(np.where(okt, tail, np.inf)))
            b = m + int(np.argmax(np.where(okt, tail, -np.inf)))
            idx = np.concatenate([idx, sorted((a, b))])
        else:
            idx = np.concatenate([idx, [n - 1]])
    return t[idx], y[idx]


def line_xy(t: ArrayLike, y: ArrayLike, max_points: int = MAX_LINE_POINTS,
            factor: float = GAP_FACTOR) -> tuple[Array, Array]:
    """Display data of one line: broken by a NaN point at every gap (:func:`gap_starts`) and
    each piece decimated by :func:`minmax_decimate` (the pieces share ``max_points``)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if t.size != y.size:
        raise ValueError(f"line_xy: t has {t.size} samples, y {y.size}")
    gaps = gap_starts(t, factor)
    if gaps.size == 0:
        return minmax_decimate(t, y, max_points)
    edges = np.concatenate([[0], gaps + 1, [t.size]])
    ts, ys = [], []
    for a, b in itertools.pairwise(edges):
        share = max(4, int(max_points * (b - a) / t.size))
        tt, yy = minmax_decimate(t[a:b], y[a:b], share)
        ts += [tt, [0.5 * (t[b - 1] + t[b]) if b < t.size else tt[-1]]]
        ys += [yy, [np.nan]]
    return np.concatenate(ts[:-1]), np.concatenate(ys[:-1])


# --------------------------------------------------------------------------- angles


def unwrap_angle(a: ArrayLike, period: float = 2 * np.pi) -> Array:
    """``np.unwrap`` over the finite samples only (NaN stays NaN and does not poison the rest);
    the first finite value stays in (−period/2, period/2]."""
    a = np.asarray(a, dtype=float).copy()
    ok = np.isfinite(a)
    if ok.any():
        v = np.unwrap(a[ok], period=period)
        v -= period * np.round(v[0] / period)
        a[ok] = v
    return a


def align_angles(t: ArrayLike, a: ArrayLike, t_ref: ArrayLike, a_ref: ArrayLike,
                 period: float = 2 * np.pi, pointwise: bool = False) -> Array:
    """Angles ``a`` at ``t`` shifted by multiples of ``period`` to follow an unwrapped
    reference ``(t_ref, a_ref)``: unwrapped and offset once (a line) or each sample to the
    reference interpolated at its time (``pointwise``, for scattered measurements)."""
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(a_ref)
    if not ok.any():
        return unwrap_angle(a, period)
    ref = np.interp(t, np.asarray(t_ref, dtype=float)[ok], np.asarray(a_ref, dtype=float)[ok])
    if pointwise:
        a = np.asarray(a, dtype=float)
        return a + period * np.round((ref - a) / period)
    u = unwrap_angle(a, period)
    f = np.flatnonzero(np.isfinite(u))
    if f.size == 0:
        return u
    return u + period * np.round((ref[f[0]] - u[f[0]]) / period)


# --------------------------------------------------------------------------- y-limits


def _series_range(t: Array, y: Array, q: float, transient: float) -> tuple[float, float]:
    """Quantile range of one series' steady part (all of it when that is too short)."""
    a, b = float(t.min()), float(t.max())
    steady = y[t >= a + transient * (b - a)]
    if steady.size < 10:
        steady = y
    lo, hi = np.quantile(steady, [q, 1.0 - q])
    return float(lo), float(hi)


def robust_limits(series: Iterable[tuple[ArrayLike, ArrayLike]], *, q: float = 0.005,
                  transient: float = TRANSIENT_FRACTION, ratio: float = CLIP_RATIO,
                  pad: float = 0.08) -> tuple[float, float] | None:
    """y-limits for the ``(t, y)`` series of one axis, or ``None`` (let matplotlib choose).

    Each series' robust range is the ``q`` … ``1 − q`` quantile range of its samples after
    the first ``transient`` share of its time span (the "steady part"); the axis gets the union
    of them, padded by ``pad`` of its width. It is returned only when the full range of all
    samples is more than ``ratio`` times wider (an initial transient or a few wild values would
    flatten the rest); otherwise ``None``. Per series, so that a densely sampled truth does
    not outvote sparse measurements."""
    lows, highs, full_lo, full_hi = [], [], [], []
    for t, y in series:
        t = np.asarray(t, dtype=float).reshape(-1)
        y = np.asarray(y, dtype=float).reshape(-1)
        ok = np.isfinite(t) & np.isfinite(y)
        if ok.sum() < 2:
            continue
        lo, hi = _series_range(t[ok], y[ok], q, transient)
        lows.append(lo)
        highs.append(hi)
        full_lo.append(float(y[ok].min()))
        full_hi.append(float(y[ok].max()))
    if not lows:
        return None
    lo, hi = min(lows), max(highs)
    full = max(full_hi) - min(full_lo)
    width = hi - lo
    if width <= 0:
        width = max(abs(hi), 1e-12) * 0.1
    if full <= ratio * width * (1 + 2 * pad):
        return None
    return lo - pad * width, hi + pad * width


def _mark_indices(x: Array, sel: NDArray[np.bool_], n_bins: int) -> NDArray[np.intp]:
    """Where to mark a clipped line: the first sample of every clipped stretch and of every
    one of ``n_bins`` time bins it stays clipped in."""
    i = np.flatnonzero(sel)
    if i.size == 0:
        return i
    starts = i[np.concatenate([[True], np.diff(i) > 1])]
    span = float(np.nanmax(x) - np.nanmin(x)) or 1.0
    bins = np.floor((x[i] - np.nanmin(x)) / span * n_bins)
    _, first = np.unique(bins, return_index=True)
    return np.union1d(starts, i[first])


def apply_limits(ax: Any, lim: tuple[float, float] | None,
                 lines: Sequence[tuple[ArrayLike, ArrayLike, str]] = (), n_bins: int = 25,
                 ) -> int:
    """Set ``ax``'s y-limits to ``lim`` (``None``: leave them) and mark each ``(t, y, colour)``
    line where it is clipped with a ▲/▼ at the edge: where it leaves the axis and every
    1/``n_bins`` of the time span it stays outside. Returns the number of marks drawn."""
    if lim is None:
        return 0
    lo, hi = lim
    ax.set_ylim(lo, hi)
    span = hi - lo
    n = 0
    for t, y, color in lines:
        t = np.asarray(t, dtype=float)
        y = np.asarray(y, dtype=float)
        for sel, edge, mk in ((y > hi, hi - 0.025 * span, "^"),
                              (y < lo, lo + 0.025 * span, "v")):
            i = _mark_indices(t, sel, n_bins)
            if i.size == 0:
                continue
            ax.plot(t[i], np.full(i.size, edge), mk, ms=4, color=color, alpha=0.8,
                    label="_off scale")
            n += i.size
    return n
