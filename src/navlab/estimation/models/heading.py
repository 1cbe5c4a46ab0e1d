"""Heading measurements: magnetic compass (with a bias state) and the shared yaw-of-R_NS model.

Measurement: ``ψ = atan2(x_N[1], x_N[0])`` with ``x_N = R_NS e_x`` the sensor's x-axis in the
north-east-down frame N at B, ``R_NS = R_NE R_EB R_BS`` (= the yaw of ``R2zyx(R_NS)`` away from
gimbal lock), plus the bias nominal ``b̂`` (estimated with ``bias_sigma``, else fixed at 0),
wrapped to (−π, π]; the residual is wrapped too.

Jacobian: the true ``R_NS`` is ``exp(S(ε_N)) R_NS`` with ``ε_N = R_NL δψ − Φ δθ`` (the attitude
error rotates S, the position error rotates N by ``Φ``, :func:`._geo.n_frame`) and
``∂ψ/∂ε_N = [−x₁x₃, −x₂x₃, x₁² + x₂²]/(x₁² + x₂²)``. Derivation in
``docs/measurement_models.md``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

from navlab.estimation.blocks import StateBlock

from . import _geo
from ._geometry import check_tau, column_offsets, make_block
from .base import Model, Nominal, wrap_angle

Array = NDArray[np.float64]

__all__ = ["Compass", "HeadingModel", "heading_kernel", "wrap_angle"]


@numba.njit(cache=True)
def heading_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h = wrap(yaw(R_NS) + b̂)`` (1,) and ``H = [∂/∂pos, ∂/∂att, (∂/∂bias)]``. ``c``:
    ``R_BS`` (9), ``p_BS_B`` (3), the bias column (−1: not estimated); ``ic``: the bias
    nominal."""
    R_EL = np.empty((3, 3))
    R_LB = np.empty((3, 3))
    R_EB = np.empty((3, 3))
    n = np.empty(3)
    _geo.frames(nom, R_EL, R_LB, R_EB, n)
    R_EN = np.empty((3, 3))
    R_NL = np.empty((3, 3))
    Phi = np.empty((3, 2))
    _geo.n_frame(nom, R_EN, R_NL, Phi)
    s_B = np.empty(3)  # R_BS e_x
    for i in range(3):
        s_B[i] = c[3 * i]
    s_E = np.empty(3)
    _geo.mv(R_EB, s_B, s_E)
    x = np.empty(3)
    _geo.mtv(R_EN, s_E, x)
    h2 = x[0] * x[0] + x[1] * x[1]
    if h2 <= 1e-24:
        raise ValueError("heading undefined: the sensor x-axis is vertical")
    g0, g1, g2 = -x[0] * x[2] / h2, -x[1] * x[2] / h2, 1.0
    h[0] = _geo.wrap(math.atan2(x[1], x[0]) + nom[ic[0]])
    for j in range(2):
        H[0, j] = -(g0 * Phi[0, j] + g1 * Phi[1, j] + g2 * Phi[2, j])
    for j in range(3):
        H[0, 3 + j] = g0 * R_NL[0, j] + g1 * R_NL[1, j] + g2 * R_NL[2, j]
    if c[12] >= 0:
        H[0, int(c[12])] = 1.0


class HeadingModel(Model):
    """Yaw of ``R_NS`` [rad] + bias nominal ``"<stream>.bias"``.

    ``bias_sigma`` [rad]: initial σ of the bias block (``None``: not estimated, the bias stays
    0); the bias is a random constant, a random walk (``bias_psd`` [rad/√s]) or a first-order
    Gauss–Markov (``bias_tau`` [s], ``bias_sigma`` the stationary σ; its nominal decays as
    ``e^{−Δt/τ}``). ``sigma`` [rad] overrides the stream's σ; ``min_quality``: samples with
    lower ``quality`` are invalid.
    """

    kinds: tuple[str, ...] = ("compass", "gnss_heading")
    option_dims: ClassVar[dict[str, str]] = {
        "bias_sigma": "angle", "bias_tau": "time", "sigma": "angle"}
    field = "heading"
    angle_components: tuple[int, ...] = (0,)
    kernel = heading_kernel

    def __init__(self, stream: Any, *, bias_sigma: float | None = None, bias_psd: float = 0.0,
                 bias_tau: float | None = None, sigma: float | None = None,
                 min_quality: int = 1) -> None:
        self._estimated = bias_sigma is not None
        super().__init__(stream, sigma=sigma, min_quality=min_quality)
        bias_tau = check_tau(bias_tau, bias_sigma, bias_psd, type(self).__name__, "bias")
        self._block = None if bias_sigma is None else make_block(
            self.bias_block, ("heading",), bias_sigma, bias_psd, bias_tau,
            truth=f"{self.name}.bias")

    @property
    def bias_block(self) -> str:
        return f"{self.name}.bias"

    def columns(self) -> list[tuple[str, int]]:
        return [("pos", 3), ("att", 3)] + ([(self.bias_block, 1)] if self._estimated else [])

    def nominals(self) -> list[Nominal]:
        return [Nominal(self.bias_block, np.zeros(1))]

    def blocks(self) -> list[StateBlock]:
        return [] if self._block is None else [self._block]

    def constants(self) -> Array:
        return np.concatenate([super().constants(),
                               column_offsets(self.columns(), [self.bias_block])])


class Compass(HeadingModel):
    """Magnetic/gyro compass (kind ``compass``): yaw of ``R_NS`` + bias ``"<stream>.bias"``
    (e.g. a declination error; estimated with ``bias_sigma``)."""

    kinds = ("compass",)
