"""The innovation-consistency statistics shared by ``navlab process`` (the summary table and
the report's ``summary.json``) and the one-click verdict, so both judge the same samples
against the same band.

A consistent filter's NIS values are χ²(m); the mean of K of them is ``χ²(K·m)/K``. The mean is
taken over the innovations the gate **accepted as they came**: samples it rejected are
outliers, and so are samples it rejected and then re-admitted (``inflation`` ≠ 1: their
recorded NIS is against the inflated model, m by construction, so it says nothing about the
filter). Re-admitted samples are excluded from the mean and counted (the verdict's outlier
fraction counts them as outliers, with the NIS the gate saw).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab.estimation.chi2 import chi2_ppf

__all__ = ["mean_nis_band", "nis_selection"]


def mean_nis_band(count: int, dof: int, prob: float = 0.95,
                  tolerance: float = 1.0) -> tuple[float, float]:
    """Two-sided ``prob`` interval of the mean of ``count`` χ²(``dof``) values,
    ``χ²(count·dof)/count``, widened to ``[lo/tolerance, hi·tolerance]`` (``tolerance`` ≥ 1:
    the one-click verdict's allowance for a real sensor's variance)."""
    if count < 1 or dof < 1:
        raise ValueError(f"mean_nis_band: count and dof must be >= 1, got {count}, {dof}")
    if not tolerance >= 1.0:
        raise ValueError(f"mean_nis_band: tolerance must be >= 1, got {tolerance}")
    a = (1.0 - prob) / 2.0
    lo, hi = chi2_ppf(np.array([a, 1.0 - a]), count * dof) / count
    return float(lo) / tolerance, float(hi) * tolerance


def nis_selection(inn: dict[str, Any]) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """``(used, readmitted)`` masks (K,) of one stream's innovations (``nis``, ``accepted``,
    optional ``inflation``): ``used`` = accepted without re-admission and finite NIS (the mean
    NIS is over these), ``readmitted`` = rejected by the gate and processed after all."""
    nis = np.asarray(inn["nis"], dtype=float).reshape(-1)
    acc = np.asarray(inn["accepted"]).astype(bool).reshape(-1)
    infl = np.asarray(inn.get("inflation", np.ones(nis.size)), dtype=float).reshape(-1)
    readmitted = acc & (infl != 1.0)
    return acc & ~readmitted & np.isfinite(nis), readmitted
