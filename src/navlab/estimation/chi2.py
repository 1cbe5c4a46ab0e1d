"""χ² and normal quantiles from :mod:`scipy.special` (light to import, unlike
:mod:`scipy.stats`, which would cost ``navlab process`` about a second of start-up)."""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike
from scipy import special

__all__ = ["chi2_cdf", "chi2_ppf", "chi2_sf", "norm_ppf"]


@functools.lru_cache(maxsize=1024)
def _ppf(p: float, df: float) -> float:
    return float(2.0 * special.gammaincinv(0.5 * df, p))


def chi2_ppf(p: ArrayLike, df: ArrayLike) -> float | np.ndarray:
    """Quantile of χ² with ``df`` degrees of freedom at probability ``p`` (as
    ``scipy.stats.chi2.ppf``; scalars cached)."""
    if np.ndim(p) == 0 and np.ndim(df) == 0:
        return _ppf(float(p), float(df))
    return 2.0 * special.gammaincinv(0.5 * np.asarray(df, dtype=float),
                                     np.asarray(p, dtype=float))


def chi2_cdf(x: ArrayLike, df: ArrayLike) -> float | np.ndarray:
    """``P(χ²_df ≤ x)`` (as ``scipy.stats.chi2.cdf``)."""
    return special.chdtr(np.asarray(df, dtype=float), np.asarray(x, dtype=float))


def chi2_sf(x: ArrayLike, df: ArrayLike) -> float | np.ndarray:
    """``P(χ²_df > x)`` (as ``scipy.stats.chi2.sf``)."""
    return special.chdtrc(np.asarray(df, dtype=float), np.asarray(x, dtype=float))


def norm_ppf(p: ArrayLike) -> float | np.ndarray:
    """Standard normal quantile (as ``scipy.stats.norm.ppf``)."""
    return special.ndtri(np.asarray(p, dtype=float))
