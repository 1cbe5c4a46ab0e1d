"""Wild-point (outlier) detection on position-like streams, before filtering.

Test: each sample is compared with a local polynomial (default degree 2) fitted by least
squares to its ``half_window`` nearest *accepted* neighbours on each side (itself left out;
near the ends, ``2·half_window`` from the one side available).
The innovation ``e_k = x_k − x̂_k`` is scaled per component by a robust σ, ``1.4826·MAD`` of the
innovations of the ``scale_window`` accepted samples around it, but never below that of all
samples, the stream's own σ of that component, or ``min_scale``, so the scale follows
the dynamics (model error of the local fit) and the receiver mode; a sample is a candidate
when any component exceeds ``threshold`` robust σ. Only candidates that are the largest in
their neighbourhood are flagged per pass (a wild point inflates its neighbours' innovations),
then the fits are redone without them, until nothing new is flagged. Only first-pass
candidates can be flagged later: a gap left by a flagged sample widens its neighbours' fits,
and their larger model error must not cascade into flagging good data. An ECEF position
(``p_ES_E``) is tested in local north/east/down about the mean position so horizontal and
vertical get their own scales.

Flagged samples get ``quality = 0`` (invalid); nothing is deleted. The previous quality
values and the flagged rows are kept in the report and ``params['wild_points']``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numba
import numpy as np

from navlab.data import Stream
from navlab.nvector import n_E2R_EN, p_EB_E2n_EB_E
from navlab.preproc.report import Report

__all__ = ["WildPointReport", "detect_wild_points", "loo_innovations"]


@numba.njit(cache=True)
def loo_innovations(t: np.ndarray, x: np.ndarray, used: np.ndarray, m: int,
                    degree: int) -> np.ndarray:
    """Leave-one-out innovations (N,d): x_k minus the degree-``degree`` polynomial fitted to the
    ``m`` nearest used samples before and after k (near the ends, up to 2m from the side that
    has them); NaN when fewer than degree + 2 neighbours."""
    n, d = x.shape
    e = np.full((n, d), np.nan)
    p = degree + 1
    idx = np.empty(2 * m, np.int64)
    left = np.empty(2 * m, np.int64)
    right = np.empty(2 * m, np.int64)
    for k in range(n):
        # up to 2m used neighbours each side; take m + m, or more from one side at the ends
        nl = 0
        j = k - 1
        while j >= 0 and nl < 2 * m:
            if used[j]:
                left[nl] = j
                nl += 1
            j -= 1
        nr = 0
        j = k + 1
        while j < n and nr < 2 * m:
            if used[j]:
                right[nr] = j
                nr += 1
            j += 1
        tl = min(nl, max(m, 2 * m - nr))
        tr = min(nr, 2 * m - tl)
        c = 0
        for q in range(tl):
            idx[c] = left[q]
            c += 1
        for q in range(tr):
            idx[c] = right[q]
            c += 1
        if c < degree + 2:
            continue
        ts = 0.0
        for q in range(c):
            ts = max(ts, abs(t[idx[q]] - t[k]))
        if ts <= 0.0:
            continue
        A = np.zeros((p, p))
        B = np.zeros((p, d))
        pw = np.empty(p)
        for q in range(c):
            j = idx[q]
            tau = (t[j] - t[k]) / ts
            pw[0] = 1.0
            for r in range(1, p):
                pw[r] = pw[r - 1] * tau
            for r in range(p):
                for s in range(p):
                    A[r, s] += pw[r] * pw[s]
                for i in range(d):
                    B[r, i] += pw[r] * x[j, i]
        sol = np.linalg.solve(A, B)
        for i in range(d):
            e[k, i] = x[k, i] - sol[0, i]
    return e


def _field_sigma(stream: Stream, field: str, d: int) -> np.ndarray | None:
    """The stream's 1-σ (N,d) or covariance (N,d,d) block of ``field``, if it has one."""
    sf = list(stream.sigma_fields or ())
    if field not in sf or (stream.sigma is None and stream.cov is None):
        return None
    i0 = sum(int(np.prod(np.shape(stream.fields[f])[1:])) for f in sf[:sf.index(field)])
    if stream.cov is not None:
        return np.asarray(stream.cov)[:, i0:i0 + d, i0:i0 + d]
    return np.asarray(stream.sigma)[:, i0:i0 + d]


@numba.njit(cache=True)
def _moving_median(a: np.ndarray, w: int) -> np.ndarray:
    """Column-wise median of a (N,d) over a centred window of ``w`` rows, truncated at the ends
    (no padding, so an extreme end value is not replicated)."""
    n, d = a.shape
    out = np.empty((n, d))
    h0 = w // 2
    for k in range(n):
        i0 = max(0, k - h0)
        i1 = min(n, i0 + w)
        i0 = max(0, i1 - w)
        for i in range(d):
            out[k, i] = np.median(a[i0:i1, i])
    return out


def _local_mad(dev: np.ndarray, ok: np.ndarray, w: int) -> np.ndarray:
    """1.4826 × moving median (centred, ``w`` accepted samples) of the absolute deviations."""
    out = np.full(dev.shape, np.nan)
    idx = np.flatnonzero(ok)
    if idx.size:
        med = 1.4826 * _moving_median(np.ascontiguousarray(dev[idx]), min(w, idx.size))
        # every row takes the scale of the nearest accepted row at or after it
        nearest = np.clip(np.searchsorted(idx, np.arange(dev.shape[0])), 0, idx.size - 1)
        out = med[nearest]
    return out


@dataclass
class WildPointReport(Report):
    """Flagged rows (0-based), their times and innovations (components as tested, in
    ``frame``), the robust scales and the settings."""

    step: str = "wild points"
    stream: str = ""
    field_name: str = ""
    frame: str = ""
    n: int = 0
    n_flagged: int = 0
    rows: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    innovation: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    quality_before: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    scale: np.ndarray = field(default_factory=lambda: np.zeros(0))
    threshold: float = 0.0
    passes: int = 0


def detect_wild_points(
    stream: Stream,
    *,
    field: str | None = None,
    half_window: int = 3,
    degree: int = 2,
    threshold: float = 6.0,
    min_scale: float = 1e-3,
    scale_window: int | None = 41,
    max_passes: int = 20,
) -> tuple[Stream, WildPointReport]:
    """Flag wild points of ``stream.fields[field]`` (default: the first measurement field).

    Returns the stream with ``quality`` 0 at flagged rows and the report. Rows already invalid
    (quality 0 or NaN) are neither used nor flagged. ``min_scale`` is in the field's unit.
    """
    if field is None:
        from navlab.data.kinds import get_kind

        meas = get_kind(stream.kind).measurement
        if not meas:
            raise ValueError(f"stream '{stream.name}': give the field to test")
        field = meas[0]
    if field not in stream.fields:
        raise KeyError(f"stream '{stream.name}' has no field {field!r}")
    x = np.asarray(stream.fields[field], dtype=float)
    x = x.reshape(x.shape[0], -1)
    frame = stream.frames.get(field, "")
    finite = np.isfinite(x).all(axis=1)
    sig = _field_sigma(stream, field, x.shape[1])
    if field.startswith("p_") and frame == "E" and finite.any():  # an ECEF position
        n0, _ = p_EB_E2n_EB_E(x[finite].mean(axis=0))
        R_EN = n_E2R_EN(n0)
        x = (x - x[finite].mean(axis=0)) @ R_EN  # rows: R_ENᵀ (p − p̄) = NED
        frame = "N (local north-east-down about the mean)"
        if sig is not None:
            if sig.ndim == 3:
                sig = np.einsum("ji,njk,kl->nil", R_EN, sig, R_EN)
            else:
                sig = np.einsum("ji,nj,jl->nil", R_EN, sig**2, R_EN)
    if sig is not None and sig.ndim == 3:
        sig = np.sqrt(np.clip(np.einsum("nii->ni", sig), 0.0, None))
    floor = np.full(x.shape, min_scale)
    if sig is not None:
        floor = np.maximum(floor, np.where(np.isfinite(sig), sig, 0.0))
    q_in = (np.ones(stream.n, np.int64) if stream.quality is None
            else np.asarray(stream.quality).astype(np.int64))
    used = finite & (q_in != 0)
    xs = np.where(finite[:, None], x, 0.0)
    t = np.asarray(stream.t, dtype=float)
    flagged = np.zeros(stream.n, bool)
    innov_at = np.full(x.shape, np.nan)
    scale = np.full(x.shape[1], np.nan)
    passes = 0
    first: np.ndarray | None = None
    for passes in range(1, max_passes + 1):  # noqa: B007
        e = loo_innovations(t, xs, used, half_window, degree)
        ok = used & np.isfinite(e).all(axis=1)
        if ok.sum() < 3:
            break
        med = np.median(e[ok], axis=0)
        dev = np.abs(e - med)
        scale = np.maximum(1.4826 * np.median(dev[ok], axis=0), min_scale)
        sc = _local_mad(dev, ok, scale_window) if scale_window else np.broadcast_to(scale,
                                                                                    dev.shape)
        sc = np.maximum(np.maximum(np.where(np.isfinite(sc), sc, scale), scale), floor)
        r = np.where(ok, (dev / sc).max(axis=1), 0.0)
        if first is None:
            first = r > threshold
        cand = np.flatnonzero((r > threshold) & first)
        if cand.size == 0:
            break
        new = [k for k in cand
               if r[k] >= r[max(0, k - half_window):k + half_window + 1].max()]
        new = np.asarray(new, dtype=np.int64)
        innov_at[new] = e[new]
        flagged[new] = True
        used[new] = False
    rows = np.flatnonzero(flagged)
    q = q_in.copy()
    q[rows] = 0
    params = dict(stream.params)
    params["wild_points"] = {"rows": rows, "quality_before": q_in[rows]}
    s = dataclasses.replace(stream, quality=q, fields=dict(stream.fields), params=params)
    rep = WildPointReport(stream=stream.name, field_name=field, frame=frame, n=stream.n,
                          n_flagged=int(rows.size), rows=rows, t=t[rows],
                          innovation=innov_at[rows], quality_before=q_in[rows], scale=scale,
                          threshold=float(threshold), passes=passes)
    return s.check(), rep
