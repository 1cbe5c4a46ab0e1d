"""Position fix of a body point S (USBL/LBL transponder, GNSS antenna).

Measurement: ``p_ES_E = p_EB_E + R_EB p_BS_B + R_EN b_N`` [m], ECEF, with an optional
time-correlated error ``b_N`` (north, east, down at B; block ``"<stream>.bias"``: random
constant, random walk or first-order Gauss–Markov — a GNSS position error that wanders over
minutes, the simulators' ``gm_sigma_N``/``gm_tau``). The residual is formed **in E**
(``z − h``, the stream's covariance is in E too), so no frame conversion of R is needed.
Geometry and Jacobians: :mod:`._geometry`; derivations: ``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock
from navlab.rotations import skew

from ._geometry import (
    make_block,
    n_frame_jacobian,
    nav_R_EN,
    position_jacobian,
    read_sample,
    sensor_position,
    take_feedback,
)
from .base import ModelBase, NavContext

Array = NDArray[np.float64]

# read_sample: re-exported for navlab.estimation.initial (its old home)
__all__ = ["PositionFix", "read_sample"]

_NED = ("north", "east", "down")


class PositionFix(ModelBase):
    """Position fix of the body point S: ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF, kind ``usbl``).

    ``stream``: the fix stream (field ``p_ES_E``, ``cov`` (N,3,3) in E or ``sigma`` (N,3),
    mounting ``p_BS_B``); ``sigma`` (3,) [m] overrides the stream's uncertainty (then
    ``R = diag(σ²)`` in E); ``min_quality``: samples with lower ``quality`` are skipped;
    ``ellipsoid``: the Earth model of the navigation equations.

    ``bias_sigma`` (3,) [m]: the fix's slowly varying error north, east, down as the block
    ``"<stream>.bias"`` (``None``: none, the fixes' errors are white); a random constant, a
    random walk (``bias_psd`` [m/√s]) or a first-order Gauss–Markov process (``bias_tau`` [s],
    ``bias_sigma`` its stationary σ; the nominal then decays as ``e^{−Δt/τ}``). It is resolved
    in N at B (the simulators use N at S: the difference is the angle |p_BS_B|/R_E, below
    1e-6 rad). Undefined at the exact poles, where N is.
    """

    kinds: tuple[str, ...] = ("usbl",)
    field = "p_ES_E"
    size = 3

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84, bias_sigma: ArrayLike | None = None,
                 bias_psd: ArrayLike = 0.0, bias_tau: float | None = None) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality, require_field=True)
        who = type(self).__name__
        self.ellipsoid = ellipsoid
        self.bias = np.zeros(3)
        self._tau: float | None = None
        self._t_nominal: float | None = None  # the time the Gauss–Markov nominal refers to
        self._block: StateBlock | None = None
        if bias_tau is not None:
            tau = float(bias_tau)
            if not np.isfinite(tau) or tau <= 0:
                raise ValueError(f"{who}.bias_tau must be a finite time > 0 s, got {bias_tau}")
            if np.any(np.asarray(bias_psd, dtype=float) != 0):
                raise ValueError(f"{who}: give bias_tau (Gauss–Markov) or bias_psd (random "
                                 "walk), not both")
            if bias_sigma is None:
                raise ValueError(f"{who}: bias_tau needs bias_sigma (the stationary σ)")
            self._tau = tau
        if bias_sigma is not None:
            self._block = make_block(self.bias_block, _NED, bias_sigma, bias_psd, self._tau)
        elif np.any(np.asarray(bias_psd, dtype=float) != 0):
            raise ValueError(f"{who}: bias_psd needs bias_sigma (the initial σ)")

    @property
    def bias_block(self) -> str:
        return f"{self.name}.bias"

    def blocks(self) -> list[StateBlock]:
        return [] if self._block is None else [self._block]

    def _nominal(self, t: float) -> Array:
        """The bias estimate at ``t`` (a Gauss–Markov one decayed from its time)."""
        if self._tau is None or self._t_nominal is None:
            return self.bias
        return self.bias * np.exp(-(float(t) - self._t_nominal) / self._tau)

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """``p_ES_E`` (3,) [m] (plus the estimated bias) and ``∂p_ES_E/∂δx``."""
        h = sensor_position(ctx.nav, self.p_BS_B, self.ellipsoid)
        if self._block is None:
            return h, position_jacobian(ctx.nav, self.p_BS_B, self.ellipsoid) if jacobian \
                else {}
        R_EN = nav_R_EN(ctx.nav)
        b = self._nominal(ctx.t)
        h = h + R_EN @ b
        if not jacobian:
            return h, {}
        H = position_jacobian(ctx.nav, self.p_BS_B, self.ellipsoid)
        # the true N frame is R_EN exp(S(Φ δθ)): R_EN,true b ≈ R_EN (b − S(b) Φ δθ)
        H["pos"] = H["pos"].copy()
        H["pos"][:, :2] -= R_EN @ skew(b) @ n_frame_jacobian(ctx.nav)
        H[self.bias_block] = R_EN
        return h, H

    def _begin_sample(self, ctx: NavContext, stream: Any, i: int) -> None:
        """Move a Gauss–Markov nominal to this sample's time."""
        if self._tau is not None:
            self.bias = self._nominal(ctx.t)
            self._t_nominal = float(ctx.t)

    def estimates(self, t: float) -> dict[str, Array]:
        """The bias estimate [m] N-E-D at ``t`` (the filter's epoch; ``{}`` without the block).
        Side effect: a Gauss–Markov nominal is moved (decayed) to ``t``, so that this epoch's
        feedback is added at its own time; ``t`` must not go backwards."""
        if self._block is None:
            return {}
        if self._tau is not None:
            self.bias = self._nominal(t)
            self._t_nominal = float(t)
        return {self.bias_block: self.bias.copy()}

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """``b̂ ← b̂ + δb``."""
        if self._block is not None and (d := take_feedback(dx, self.bias_block, 3)) is not None:
            self.bias = self.bias + d
