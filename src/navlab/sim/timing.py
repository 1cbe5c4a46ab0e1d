"""Measurement times of a simulated sensor: when it samples the world and when the log says so.

A :class:`MeasurementTimes` describes one sensor's sampling: a constant rate, piecewise constant
rates ``[(t_start, rate_hz), …]`` or an explicit list of times; dropout intervals
``[(t0, t1), …]`` (half-open, the samples in them are removed); a constant time-stamp latency and
a white time-stamp jitter σ. :meth:`MeasurementTimes.times` returns ``(t_true, t_stamp)``: the
sensor samples the world at ``t_true`` and the log says ``t_stamp = t_true + latency + jitter``.

Grids are exact: sample k of a piece with anchor ``a`` is ``a + k/rate`` (never a cumulative
sum). The anchor of a piece is ``max(piece start, t_start)``; a constant rate is one piece from
−∞, i.e. anchored at ``t_start``. The samples of a piece lie in ``[anchor, next piece start)``;
the last piece ends at ``t_end`` inclusive. Comparisons with piece ends use a tolerance of 1e-9
of the sample period, so ``0 + 10·(1/10)`` counts as lying on ``t_end = 1``.

Time stamps are kept strictly increasing the way a logger that serialises messages does: a
stamp that would not come at least ``min_stamp_step`` after its predecessor is set to
predecessor + ``min_stamp_step`` (``s_k = max(x_k, s_{k−1} + g)``, computed without a loop as
``cummax(x − k·g) + k·g``). The jitter is drawn for every grid sample before the dropouts are
removed, so changing the dropouts never changes the jitter of the samples that remain.
Times in seconds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, field_validator, model_validator

Array = NDArray[np.float64]

__all__ = ["MeasurementTimes", "SampleTimes", "keep_strictly_increasing"]

_TOL = 1e-9  # tolerance on piece ends, as a fraction of the sample period


class SampleTimes(NamedTuple):
    """Result of :meth:`MeasurementTimes.times`; unpacks as ``(t_true, t_stamp)`` [s], both (N,)."""

    t_true: Array
    t_stamp: Array


def keep_strictly_increasing(x: Array, min_step: float) -> Array:
    """``s_k = max(x_k, s_{k−1} + min_step)`` with ``s_0 = x_0`` (vectorised, exact for k·step).

    Writing ``y_k = x_k − k·g`` gives ``s_k − k·g = max(y_k, s_{k−1} − (k−1)·g)``, so
    ``s = cummax(y) + k·g``.
    """
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return x.copy()
    k = np.arange(x.size, dtype=float)
    return np.maximum.accumulate(x - k * min_step) + k * min_step


class MeasurementTimes(BaseModel):
    """When a sensor samples (``t_true``) and what the log stamps (``t_stamp``) [s].

    Give exactly one of ``rate_hz`` (> 0), ``rates`` (pieces ``(t_start, rate_hz)`` with strictly
    increasing ``t_start`` and rates > 0) or ``explicit`` (strictly increasing finite times).
    ``dropouts``: half-open intervals ``[t0, t1)`` with ``t0 < t1`` whose samples are removed
    (they may overlap). ``latency`` [s] (any finite value, typically ≥ 0) and ``jitter_sigma``
    [s] (≥ 0) give ``t_stamp = t_true + latency + N(0, jitter_sigma²)``; ``min_stamp_step`` [s]
    (> 0) is the smallest step between consecutive stamps (see the module docstring).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    rate_hz: float | None = None
    rates: list[tuple[float, float]] | None = None
    explicit: list[float] | None = None
    dropouts: list[tuple[float, float]] = []
    latency: float = 0.0
    jitter_sigma: float = 0.0
    min_stamp_step: float = 1e-6

    @field_validator("rate_hz")
    @classmethod
    def _rate_positive(cls, v: float | None) -> float | None:
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ValueError(f"rate_hz must be finite and > 0, got {v}")
        return v

    @field_validator("rates")
    @classmethod
    def _rates_ordered(
        cls, v: list[tuple[float, float]] | None
    ) -> list[tuple[float, float]] | None:
        if v is None:
            return v
        if not v:
            raise ValueError("rates must have at least one (t_start, rate_hz) piece")
        for i, (t0, r) in enumerate(v):
            if not math.isfinite(t0):
                raise ValueError(f"rates[{i}]: t_start must be finite, got {t0}")
            if not (math.isfinite(r) and r > 0):
                raise ValueError(f"rates[{i}]: rate_hz must be finite and > 0, got {r}")
            if i and t0 <= v[i - 1][0]:
                raise ValueError(
                    f"rates[{i}]: t_start = {t0} must be after rates[{i - 1}] t_start = "
                    f"{v[i - 1][0]} (pieces must be in strictly increasing order)"
                )
        return v

    @field_validator("explicit")
    @classmethod
    def _explicit_increasing(cls, v: list[float] | None) -> list[float] | None:
        if v is None:
            return v
        a = np.asarray(v, dtype=float)
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"explicit[{bad[0]}] is not finite: {a[bad[0]]}")
        bad = np.flatnonzero(np.diff(a) <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(
                f"explicit times must be strictly increasing; explicit[{i}] = {a[i]} ≤ "
                f"explicit[{i - 1}] = {a[i - 1]}"
            )
        return v

    @field_validator("dropouts")
    @classmethod
    def _dropouts_ordered(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for i, (t0, t1) in enumerate(v):
            if math.isnan(t0) or math.isnan(t1) or not t0 < t1:
                raise ValueError(f"dropouts[{i}] = ({t0}, {t1}): need t0 < t1 (half-open [t0, t1))")
        return v

    @field_validator("latency")
    @classmethod
    def _latency_finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError(f"latency must be finite, got {v}")
        return v

    @field_validator("jitter_sigma")
    @classmethod
    def _jitter_nonneg(cls, v: float) -> float:
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"jitter_sigma must be finite and ≥ 0, got {v}")
        return v

    @field_validator("min_stamp_step")
    @classmethod
    def _step_positive(cls, v: float) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"min_stamp_step must be finite and > 0, got {v}")
        return v

    @model_validator(mode="after")
    def _exactly_one_source(self) -> MeasurementTimes:
        given = [n for n in ("rate_hz", "rates", "explicit") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of rate_hz, rates, explicit (got {', '.join(given) or 'none'})"
            )
        return self

    # -----------------------------------------------------------------------------------------

    def grid(self, t_start: float, t_end: float) -> Array:
        """The nominal sample times in ``[t_start, t_end]`` before dropouts [s], (N,)."""
        if not (math.isfinite(t_start) and math.isfinite(t_end)):
            raise ValueError(f"t_start and t_end must be finite, got {t_start}, {t_end}")
        if t_end < t_start:
            raise ValueError(f"t_end = {t_end} is before t_start = {t_start}")
        if self.explicit is not None:
            a = np.asarray(self.explicit, dtype=float)
            return a[(a >= t_start) & (a <= t_end)]
        pieces = [(-math.inf, self.rate_hz)] if self.rate_hz is not None else list(self.rates)
        if pieces[0][0] > t_start:
            raise ValueError(
                f"rates: t_start = {t_start} is before the first piece, which starts at "
                f"{pieces[0][0]}"
            )
        out = []
        for i, (p0, rate) in enumerate(pieces):
            a = max(p0, t_start)
            nxt = pieces[i + 1][0] if i + 1 < len(pieces) else math.inf
            inclusive = nxt > t_end  # this piece reaches t_end: the end is included
            b = t_end if inclusive else nxt
            if a > b or (a == b and not inclusive):
                continue
            tol = _TOL / rate
            t = a + np.arange(math.floor((b - a) * rate) + 2, dtype=float) / rate
            out.append(t[t <= b + tol] if inclusive else t[t < b - tol])
            if inclusive:
                break
        return np.concatenate(out) if out else np.empty(0)

    def times(
        self, t_start: float, t_end: float, rng: np.random.Generator | None = None
    ) -> SampleTimes:
        """``(t_true, t_stamp)`` (N,) in ``[t_start, t_end]``, dropouts removed.

        ``rng`` draws the jitter (needed only when ``jitter_sigma > 0``); one normal per grid
        sample, dropouts included, so the dropouts never change other samples' jitter.
        """
        g = self.grid(t_start, t_end)
        jit = np.zeros_like(g)
        if self.jitter_sigma > 0:
            if rng is None:
                raise ValueError("jitter_sigma > 0 needs a random generator (rng)")
            jit = self.jitter_sigma * rng.standard_normal(g.size)
        keep = np.ones(g.size, dtype=bool)
        for t0, t1 in self.dropouts:
            keep &= ~((g >= t0) & (g < t1))
        t_true = g[keep]
        raw = t_true + self.latency + jit[keep]
        return SampleTimes(t_true, keep_strictly_increasing(raw, self.min_stamp_step))
