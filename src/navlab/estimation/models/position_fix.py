"""Position fix of a body point S (USBL/LBL transponder, GNSS antenna).

Measurement: ``p_ES_E = p_EB_E + R_EB p_BS_B + R_EN b̂_N`` [m], ECEF, with an optional
slowly varying error ``b_N`` (north, east, down in N at B; block ``"<stream>.bias"``: random
constant, random walk or first-order Gauss–Markov — a GNSS position error that wanders over
minutes, the simulators' ``gm_sigma_N``/``gm_tau``). The residual is formed **in E**
(``z − h``, the stream's covariance is in E too), so no frame conversion of R is needed.

Jacobian of the bias term: the true N frame is ``R_EN exp(S(Φ [δθ_x, δθ_y]))``
(:func:`._geo.n_frame`), so ``R_EN,true b̂ ≈ R_EN (b̂ − S(b̂) Φ δθ)``: ``∂/∂pos`` gains
``−R_EN S(b̂) Φ`` and ``∂/∂bias = R_EN``. Geometry and Jacobians: :mod:`._geo`; derivations:
``docs/measurement_models.md``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock

from . import _geo
from ._geometry import check_tau, column_offsets, make_block
from .base import Model, Nominal

Array = NDArray[np.float64]

__all__ = ["PositionFix", "position_kernel"]

_NED = ("north", "east", "down")


@numba.njit(cache=True)
def position_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h = p_ES_E (+ R_EN b̂_N)`` (3,) and ``H = [∂/∂pos, ∂/∂att, (∂/∂bias)]`` (3, 6 or 9).
    ``c``: ``R_BS`` (9), ``p_BS_B`` (3), ellipsoid ``a``, ``f``, the bias column (−1: no
    bias); ``ic``: the bias nominal (with the bias only)."""
    Hp = np.empty((3, 3))
    Ha = np.empty((3, 3))
    _geo.sensor_position(nom, c[9:12], c[12], c[13], h, Hp, Ha)
    _geo.put(H, 0, 0, Hp)
    _geo.put(H, 0, 3, Ha)
    k = int(c[14])
    if k < 0:
        return
    R_EN = np.empty((3, 3))
    R_NL = np.empty((3, 3))
    Phi = np.empty((3, 2))
    _geo.n_frame(nom, R_EN, R_NL, Phi)
    b = np.empty(3)
    for i in range(3):
        b[i] = nom[ic[0] + i]
    Rb = np.empty(3)
    _geo.mv(R_EN, b, Rb)
    S = np.empty((3, 3))
    _geo.skew(b, S)
    T = np.empty((3, 3))
    _geo.mm(R_EN, S, T)  # R_EN S(b̂)
    for i in range(3):
        h[i] += Rb[i]
        for j in range(2):
            H[i, j] -= T[i, 0] * Phi[0, j] + T[i, 1] * Phi[1, j] + T[i, 2] * Phi[2, j]
        for j in range(3):
            H[i, k + j] = R_EN[i, j]


class PositionFix(Model):
    """Position fix of the body point S: ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF, kind ``usbl``).

    ``stream``: the fix stream (field ``p_ES_E``, ``cov`` (N,3,3) in E or ``sigma`` (N,3),
    mounting ``p_BS_B``); ``sigma`` (3,) [m] overrides the stream's uncertainty (then
    ``R = diag(σ²)`` in E); ``min_quality``: samples with lower ``quality`` are skipped;
    ``ellipsoid``: the Earth model of the navigation equations.

    ``bias_sigma`` (3,) [m]: the fix's slowly varying error north, east, down as the block
    ``"<stream>.bias"`` (``None``: none, the fixes' errors are white); a random constant, a
    random walk (``bias_psd`` [m/√s]) or a first-order Gauss–Markov process (``bias_tau`` [s],
    ``bias_sigma`` its stationary σ; the block's τ lets the filter decay its nominal as
    ``e^{−Δt/τ}``). It is resolved in N at B (the simulators use N at S: the difference is the
    angle |p_BS_B|/R_E, below 1e-6 rad). With the bias the model is undefined at the exact
    poles, where N is (an error).
    """

    kinds: tuple[str, ...] = ("usbl",)
    option_dims: ClassVar[dict[str, str]] = {
        "sigma": "length", "bias_sigma": "length", "bias_tau": "time"}
    field = "p_ES_E"
    size = 3
    kernel = position_kernel

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84, bias_sigma: ArrayLike | None = None,
                 bias_psd: ArrayLike = 0.0, bias_tau: float | None = None) -> None:
        self.ellipsoid = ellipsoid
        self._estimated = bias_sigma is not None
        super().__init__(stream, sigma=sigma, min_quality=min_quality)
        who = type(self).__name__
        bias_tau = check_tau(bias_tau, bias_sigma, bias_psd, who, "bias")
        if bias_sigma is None and np.any(np.asarray(bias_psd, dtype=float) != 0):
            raise ValueError(f"{who}: bias_psd needs bias_sigma (the initial σ)")
        self._block = None if bias_sigma is None else make_block(
            self.bias_block, _NED, bias_sigma, bias_psd, bias_tau,
            truth=f"{self.name}.gauss_markov_N")

    @property
    def bias_block(self) -> str:
        return f"{self.name}.bias"

    def columns(self) -> list[tuple[str, int]]:
        return [("pos", 3), ("att", 3)] + ([(self.bias_block, 3)] if self._estimated else [])

    def nominals(self) -> list[Nominal]:
        return [Nominal(self.bias_block, np.zeros(3))] if self._estimated else []

    def blocks(self) -> list[StateBlock]:
        return [] if self._block is None else [self._block]

    def constants(self) -> Array:
        return np.concatenate([super().constants(), [self.ellipsoid.a, self.ellipsoid.f],
                               column_offsets(self.columns(), [self.bias_block])])
