"""Time windows (e.g. GNSS outages to withhold for a test): read from a CSV, test membership."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["in_windows", "read_windows"]


def read_windows(path: str | Path) -> np.ndarray:
    """Windows ``[start, end)`` (K, 2) [s] from a CSV of rows ``start,end`` (``#`` comments);
    a malformed file or a row with ``end <= start`` raises ``ValueError`` naming file and row."""
    path = Path(path)
    try:
        a = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    bad = np.flatnonzero(~(np.isfinite(a).all(axis=1) & (a[:, -1] > a[:, 0]))) \
        if a.shape[1] == 2 else np.array([0])
    if bad.size:
        raise ValueError(f"{path}: expected rows 'start,end' with end > start; data row "
                         f"{int(bad[0]) + 1} is not")
    return a


def in_windows(t: Any, windows: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Boolean mask of ``t`` [s] inside any half-open window ``[start, end)`` of ``windows``
    (K, 2); a time within ``tol`` [s] of an edge counts as on it (float time stamps)."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(windows, dtype=float).reshape(-1, 2) - tol
    inside = (t[:, None] >= w[None, :, 0]) & (t[:, None] < w[None, :, 1])
    return inside.any(axis=1) if w.size else np.zeros(t.shape, dtype=bool)
