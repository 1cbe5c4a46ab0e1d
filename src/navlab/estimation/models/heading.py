"""Heading measurements: magnetic compass (with a bias state) and the shared yaw-of-R_NS model.

Measurement: ``ψ = atan2(x_N[1], x_N[0])`` with ``x_N = R_NS e_x`` the sensor's x-axis in the
north-east-down frame N at B, ``R_NS = R_NE R_EB R_BS`` (= the yaw of ``R2zyx(R_NS)`` away from
gimbal lock), plus the estimated bias ``b̂`` for a compass. The residual is wrapped to (−π, π].

Jacobian: the true ``R_NS`` is ``exp(S(ε_N)) R_NS`` with ``ε_N = R_NL δψ − Φ δθ`` (the attitude
error rotates S, the position error rotates N by ``Φ``, :func:`~._geometry.n_frame_jacobian`)
and ``∂ψ/∂ε_N = [−x₁x₃, −x₂x₃, x₁² + x₂²]/(x₁² + x₂²)``. Derivation in
``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.estimation.blocks import StateBlock

from ._geometry import make_block, n_frame_jacobian, nav_R_EN, nav_R_NL, take_feedback, wrap_angle
from .base import ModelBase, NavContext

Array = NDArray[np.float64]

__all__ = ["Compass", "HeadingModel", "wrap_angle", "yaw_and_gradient"]


def yaw_and_gradient(R_NS: Array) -> tuple[float, Array]:
    """Heading of S's x-axis in N [rad] and its gradient (3,) w.r.t. a small left rotation
    ``ε_N`` (``R_NS → exp(S(ε_N)) R_NS``). Undefined when the x-axis is vertical."""
    x = R_NS[:, 0]
    h2 = x[0] * x[0] + x[1] * x[1]
    if h2 <= 1e-24:
        raise ValueError("heading undefined: the sensor x-axis is vertical")
    return float(np.arctan2(x[1], x[0])), np.array([-x[0] * x[2], -x[1] * x[2], h2]) / h2


class HeadingModel(ModelBase):
    """Yaw of ``R_NS`` [rad] (+ optional bias block ``"<stream>.bias"``).

    ``bias_sigma`` [rad]: initial σ of the bias state (``None``: no bias state); the bias is a
    random constant, a random walk (``bias_psd`` [rad/√s]) or a first-order Gauss–Markov
    (``bias_tau`` [s], ``bias_sigma`` the stationary σ). ``sigma`` [rad] overrides the stream's
    σ; ``min_quality``: samples with lower ``quality`` are skipped.
    """

    kinds: tuple[str, ...] = ("compass", "gnss_heading")
    field = "heading"
    angle_components: tuple[int, ...] = (0,)

    def __init__(self, stream: Any, *, bias_sigma: float | None = None, bias_psd: float = 0.0,
                 bias_tau: float | None = None, sigma: float | None = None,
                 min_quality: int = 1) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality)
        self.bias = 0.0
        self._block = None if bias_sigma is None else make_block(
            f"{self.name}.bias", ("heading",), bias_sigma, bias_psd, bias_tau)

    @property
    def bias_block(self) -> str:
        return f"{self.name}.bias"

    def blocks(self) -> list[StateBlock]:
        return [] if self._block is None else [self._block]

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """Heading (1,) [rad] in (−π, π] and its H."""
        nav = ctx.nav
        R_EN = nav_R_EN(nav)
        yaw, g = yaw_and_gradient(R_EN.T @ nav.R_EB @ self.R_BS)
        h = np.array([float(wrap_angle(yaw + self.bias))])
        if not jacobian:
            return h, {}
        R_NL = nav_R_NL(nav, R_EN)
        Hp = np.zeros((1, 3))
        Hp[0, :2] = -g @ n_frame_jacobian(nav, R_NL)
        H = {"pos": Hp, "att": (g @ R_NL)[None, :]}
        if self._block is not None:
            H[self.bias_block] = np.ones((1, 1))
        return h, H

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """``b̂ ← b̂ + δb``."""
        if self._block is None:
            return
        d = take_feedback(dx, self.bias_block, 1)
        if d is not None:
            self.bias += float(d[0])


class Compass(HeadingModel):
    """Magnetic/gyro compass (kind ``compass``): yaw of ``R_NS`` + bias ``"<stream>.bias"``
    (e.g. a declination error; enabled by ``bias_sigma``)."""

    kinds = ("compass",)
