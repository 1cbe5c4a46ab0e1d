"""Checks shared by the exporters."""

from __future__ import annotations

import numpy as np

_REQUIRED = ("t", "lat", "lon", "height", "v_EB_N", "roll", "pitch", "yaw")


def check_solution(sol, what: str) -> int:
    """Validate the arrays an exporter needs; returns the number of samples. Errors name the
    array and the first bad row."""
    for k in _REQUIRED:
        if not hasattr(sol, k):
            raise ValueError(f"{what}: the solution has no {k!r} array")
    t = np.asarray(sol.t, dtype=float)
    n = t.size
    if n < 1:
        raise ValueError(f"{what}: the solution has no samples")
    if t.ndim != 1:
        raise ValueError(f"{what}: t must be 1-D, got shape {t.shape}")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise ValueError(f"{what}: t is not strictly increasing at row {bad[0] + 1}")
    for k in _REQUIRED:
        a = np.asarray(getattr(sol, k), dtype=float)
        if a.shape[:1] != (n,):
            raise ValueError(f"{what}: {k} has {a.shape[:1]} rows, t has {n}")
        rows = np.flatnonzero(~np.all(np.isfinite(a.reshape(n, -1)), axis=1))
        if rows.size:
            raise ValueError(f"{what}: {k} is not finite at row {rows[0]} (t = {t[rows[0]]} s)")
    return n


def placemark_rows(t: np.ndarray, every: float) -> np.ndarray:
    """Row indices of the first sample at or after each multiple of ``every`` seconds from
    ``t[0]`` (the first and last samples always included)."""
    if not np.isfinite(every) or every <= 0:
        raise ValueError(f"placemark_every must be a positive number of seconds, got {every!r}")
    marks = t[0] + every * np.arange(int(np.floor((t[-1] - t[0]) / every)) + 1)
    idx = np.searchsorted(t, marks - 1e-9 * max(1.0, abs(every)))
    idx = np.unique(np.concatenate([idx[idx < t.size], [t.size - 1]]))
    return idx
