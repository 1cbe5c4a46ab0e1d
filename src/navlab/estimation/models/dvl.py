"""Doppler velocity log: bottom track and water track with lever arm, misalignment, scale factor,
bias and sea-current states.

Bottom track (kind ``dvl_bottom_track``): ``v_meas = (I + diag(ŝ)) R̂_mis R_SB u_B + b̂``,
``u_B = v_EB_B + ω_EB_B × p_BS_B = R_BE v_ES_E`` (the sensor point's velocity over ground, in B).
Water track (kind ``dvl_water_track``): ``u_B = R_BE (v_ES_E − R_EN ĉ_N)`` with the sea current
``ĉ_N = v_EW_N`` (in N at B) as a state block.

Own blocks (each enabled by its σ; random constant, random walk with ``*_psd``, or first-order
Gauss–Markov with ``*_tau``, whose nominal estimate then decays as ``e^{−Δt/τ}`` like the
process mean):
``"<stream>.scale"`` δs [1], ``"<stream>.bias"`` δb [m/s] (in S), ``"<stream>.misalignment"`` δm
[rad] with ``R_mis,true = exp(S(δm)) R̂_mis`` (feedback ``R̂_mis ← exp(S(δm̂)) R̂_mis``), and for
water track ``"<current>.v_EW_N"`` [m/s] (Gauss–Markov with ``current_tau`` or random walk with
``current_psd``). Derivations: ``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.estimation.blocks import StateBlock
from navlab.rotations import R2rotvec, rotvec2R, skew

from ._geometry import (
    OMEGA_IE_E,
    S_OMEGA_IE_E,
    make_block,
    n_frame_jacobian,
    nav_R_EN,
    nav_R_NL,
    omega_true_jacobian,
    take_feedback,
)
from .base import ModelBase, NavContext

Array = NDArray[np.float64]

__all__ = ["DvlBottomTrack", "DvlWaterTrack"]

_XYZ = ("x", "y", "z")


class DvlBottomTrack(ModelBase):
    """DVL bottom-track velocity ``v_ES_S`` (field ``v_ES_S``, σ (N,3)).

    ``scale_sigma``, ``bias_sigma`` [m/s], ``misalignment_sigma`` [rad]: initial σ (3,) of the
    own blocks (``None``: block not estimated, its estimate stays at the initial value);
    ``*_psd``: random-walk root-PSDs (0: random constant); ``scale_tau``, ``bias_tau``,
    ``misalignment_tau`` [s]: Gauss–Markov correlation times (σ is then the stationary σ; not
    with a ``*_psd``). The nominal of a Gauss–Markov block decays as ``e^{−Δt/τ}``; the
    filter moves it to every epoch's time (:meth:`estimates`, before that epoch's feedback),
    so feedback from any stream is added at its own time. ``scale0``, ``bias0``,
    ``misalignment0`` (rotation vector): initial estimates. ``gyro_blocks``: IMU blocks whose
    coupling through ``ω × l`` goes into H (default none; see :class:`~.gnss.GnssVelocity`).
    ``sigma`` (3,) [m/s] overrides the stream's σ.
    """

    kinds: tuple[str, ...] = ("dvl_bottom_track",)
    field = "v_ES_S"
    size = 3

    def __init__(self, stream: Any, *, scale_sigma: ArrayLike | None = None,
                 bias_sigma: ArrayLike | None = None,
                 misalignment_sigma: ArrayLike | None = None, scale_psd: ArrayLike = 0.0,
                 bias_psd: ArrayLike = 0.0, misalignment_psd: ArrayLike = 0.0,
                 scale0: ArrayLike = 0.0, bias0: ArrayLike = 0.0,
                 misalignment0: ArrayLike = 0.0, gyro_blocks: Sequence[str] = (),
                 sigma: ArrayLike | None = None, min_quality: int = 1,
                 scale_tau: float | None = None, bias_tau: float | None = None,
                 misalignment_tau: float | None = None) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality, require_field=True,
                         gyro_blocks=gyro_blocks)
        who = type(self).__name__
        self.scale = _vec3(scale0, f"{who}.scale0")
        self.bias = _vec3(bias0, f"{who}.bias0")
        self.R_mis = rotvec2R(_vec3(misalignment0, f"{who}.misalignment0"))
        self._blocks: dict[str, StateBlock] = {}
        self._tau: dict[str, float] = {}  # Gauss–Markov blocks: "scale" etc. -> τ [s]
        self._t_nominal: float | None = None  # time the GM nominals refer to
        for what, s0, q, tau in (("scale", scale_sigma, scale_psd, scale_tau),
                                 ("bias", bias_sigma, bias_psd, bias_tau),
                                 ("misalignment", misalignment_sigma, misalignment_psd,
                                  misalignment_tau)):
            if tau is not None:
                tau = float(tau)
                if not np.isfinite(tau) or tau <= 0:
                    raise ValueError(f"{who}.{what}_tau must be a finite time > 0 s, got {tau}")
                if np.any(np.asarray(q, dtype=float) != 0):
                    raise ValueError(f"{who}: give {what}_tau (Gauss–Markov) or {what}_psd "
                                     "(random walk), not both")
                if s0 is None:
                    raise ValueError(f"{who}: {what}_tau needs {what}_sigma (the stationary σ)")
                self._tau[what] = tau
            if s0 is not None:
                nm = f"{self.name}.{what}"
                self._blocks[nm] = make_block(nm, _XYZ, s0, q, tau)

    @property
    def misalignment(self) -> Array:
        """Rotation vector of the estimated ``R_mis`` [rad]."""
        return R2rotvec(self.R_mis)

    def blocks(self) -> list[StateBlock]:
        return list(self._blocks.values())

    # the velocity of S in B that the DVL sees (over ground / through water) and ∂/∂δx
    def _u_B(self, ctx: NavContext, jacobian: bool) -> tuple[Array, dict[str, Array]]:
        nav = ctx.nav
        R_EL, R_BE = nav.R_EL, nav.R_EB.T
        l = self.p_BS_B
        w = np.asarray(ctx.omega_IB_B, dtype=float)
        v_E = R_EL @ nav.v_EB_L
        u = R_BE @ v_E + skew(w) @ l - skew(R_BE @ OMEGA_IE_E) @ l
        if not jacobian:
            return u, {}
        H = {"vel": R_BE @ R_EL,
             "att": R_BE @ skew(v_E) @ R_EL + skew(l) @ R_BE @ S_OMEGA_IE_E @ R_EL}
        for b, J in omega_true_jacobian(ctx, self.gyro_blocks).items():
            H[b] = -skew(l) @ J
        return u, H

    def _nominal(self, t: float) -> tuple[Array, Array, Array]:
        """Scale, bias and ``R_mis`` estimates at ``t`` (Gauss–Markov ones decayed from their
        time; the misalignment's rotation vector decays, its mean to first order)."""
        scale, bias, R_mis = self.scale, self.bias, self.R_mis
        if self._tau and self._t_nominal is not None:
            dt = float(t) - self._t_nominal
            if "scale" in self._tau:
                scale = scale * np.exp(-dt / self._tau["scale"])
            if "bias" in self._tau:
                bias = bias * np.exp(-dt / self._tau["bias"])
            if "misalignment" in self._tau:
                R_mis = rotvec2R(R2rotvec(R_mis) * np.exp(-dt / self._tau["misalignment"]))
        return scale, bias, R_mis

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """Measured velocity (3,) [m/s] in S and its H."""
        u, dU = self._u_B(ctx, jacobian)
        scale, bias, R_mis = self._nominal(ctx.t)
        mu = R_mis @ (self.R_BS.T @ u)
        h = (1.0 + scale) * mu + bias
        if not jacobian:
            return h, {}
        D = np.diag(1.0 + scale)
        A = D @ R_mis @ self.R_BS.T
        H = {k: A @ J for k, J in dU.items()}
        nm = self.name
        if f"{nm}.scale" in self._blocks:
            H[f"{nm}.scale"] = np.diag(mu)
        if f"{nm}.bias" in self._blocks:
            H[f"{nm}.bias"] = np.eye(3)
        if f"{nm}.misalignment" in self._blocks:
            H[f"{nm}.misalignment"] = -D @ skew(mu)
        return h, H

    def _begin_sample(self, ctx: NavContext, stream: Any, i: int) -> None:
        """Move the Gauss–Markov nominals to this sample's time."""
        if self._tau:
            self.scale, self.bias, self.R_mis = self._nominal(ctx.t)
            self._t_nominal = float(ctx.t)

    def estimates(self, t: float) -> dict[str, Array]:
        """The estimates of this model's blocks at ``t`` (the filter's epoch): scale [-], bias
        [m/s], misalignment as the rotation vector of ``R̂_mis`` [rad]. Side effect: the
        Gauss–Markov nominals are moved (decayed) to ``t``, so that this epoch's feedback is
        added at its own time; ``t`` must not go backwards."""
        if self._tau:
            self.scale, self.bias, self.R_mis = self._nominal(t)
            self._t_nominal = float(t)
        scale, bias, R_mis = self.scale, self.bias, self.R_mis
        nm = self.name
        vals = {f"{nm}.scale": scale, f"{nm}.bias": bias, f"{nm}.misalignment": R2rotvec(R_mis)}
        return {k: np.array(v, dtype=float) for k, v in vals.items() if k in self._blocks}

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """``ŝ += δs``, ``b̂ += δb``, ``R̂_mis ← exp(S(δm)) R̂_mis`` for the blocks present."""
        nm = self.name
        if f"{nm}.scale" in self._blocks and (d := take_feedback(dx, f"{nm}.scale", 3)) is not None:
            self.scale = self.scale + d
        if f"{nm}.bias" in self._blocks and (d := take_feedback(dx, f"{nm}.bias", 3)) is not None:
            self.bias = self.bias + d
        if f"{nm}.misalignment" in self._blocks and (
                d := take_feedback(dx, f"{nm}.misalignment", 3)) is not None:
            self.R_mis = rotvec2R(d) @ self.R_mis


class DvlWaterTrack(DvlBottomTrack):
    """DVL water-track velocity ``v_WS_S`` (kind ``dvl_water_track``) with the sea current
    ``v_EW_N`` (north, east, down, in N at B) as block ``"<current_name>.v_EW_N"``.

    ``current_sigma`` (3,) [m/s]: initial σ (stationary σ with ``current_tau`` [s] for a
    Gauss–Markov current; else random walk with ``current_psd`` [m/s/√s], or constant);
    ``current0``: initial estimate. Other options as :class:`DvlBottomTrack`.
    """

    kinds = ("dvl_water_track",)
    field = "v_WS_S"

    def __init__(self, stream: Any, *, current_sigma: ArrayLike = (0.5, 0.5, 0.0),
                 current_psd: ArrayLike = 0.0, current_tau: float | None = None,
                 current0: ArrayLike = 0.0, current_name: str = "current",
                 **kwargs: Any) -> None:
        super().__init__(stream, **kwargs)
        self.current_block = f"{current_name}.v_EW_N"
        self.current = _vec3(current0, f"{type(self).__name__}.current0")
        self._blocks[self.current_block] = make_block(
            self.current_block, ("north", "east", "down"), current_sigma, current_psd,
            current_tau)

    def _u_B(self, ctx: NavContext, jacobian: bool) -> tuple[Array, dict[str, Array]]:
        nav = ctx.nav
        u, H = super()._u_B(ctx, jacobian)
        R_BE = nav.R_EB.T
        R_EN = nav_R_EN(nav)
        c_E = R_EN @ self.current
        u = u - R_BE @ c_E
        if not jacobian:
            return u, H
        H["att"] = H["att"] - R_BE @ skew(c_E) @ nav.R_EL
        Hp = np.zeros((3, 3))
        Hp[:, :2] = R_BE @ R_EN @ skew(self.current) @ n_frame_jacobian(nav, nav_R_NL(nav, R_EN))
        H["pos"] = Hp
        H[self.current_block] = -R_BE @ R_EN
        return u, H

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """As :class:`DvlBottomTrack`, plus ``ĉ += δc``."""
        super().apply_feedback(dx)
        d = take_feedback(dx, self.current_block, 3)
        if d is not None:
            self.current = self.current + d


def _vec3(x: ArrayLike, what: str) -> Array:
    try:
        a = np.broadcast_to(np.asarray(x, dtype=float), (3,)).copy()
    except ValueError:
        raise ValueError(f"{what} must be a scalar or 3 values, got {x!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a}")
    return a
