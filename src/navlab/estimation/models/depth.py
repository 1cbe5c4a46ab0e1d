"""Pressure depth of the sensor point S with lever arm, optional bias and scale-factor states.

Measurement: ``d = (1 + ŝ) z_ES + k + b̂``, ``z_ES`` the exact n-vector depth of
``p_ES_E = p_EB_E + R_EB p_BS_B`` (≈ ``z_EB + [R_NB p_BS_B]_down``), ``k`` a known constant bias
[m] (default: the stream's ``params["bias"]``, else 0). Jacobian: the gradient of the depth
w.r.t. the ECEF point is exactly ``−n_ES_E`` (the ellipsoid normal through S), so
``H = −(1 + ŝ) n_ES_Eᵀ ∂p_ES_E/∂δx``. Own blocks: ``"<stream>.bias"`` [m] and
``"<stream>.scale"`` [1], each enabled by its σ (random constant, random walk with ``*_psd`` or
Gauss–Markov with ``bias_tau``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab import nvector as nv
from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock

from ._geometry import make_block, position_jacobian, sensor_position, take_feedback
from .base import ModelBase, NavContext

Array = NDArray[np.float64]

__all__ = ["Depth"]


class Depth(ModelBase):
    """Pressure depth (kind ``depth``, field ``depth`` [m], σ (N,1)).

    ``bias_sigma`` [m] / ``scale_sigma`` [1]: initial σ of the bias / scale-factor blocks
    (``None``: not estimated); ``bias_psd``, ``bias_tau``, ``scale_psd``: their dynamics;
    ``known_bias`` [m]: subtracted constant (``None``: ``stream.params.get("bias", 0)``);
    ``sigma`` [m] overrides the stream's σ.
    """

    kinds: tuple[str, ...] = ("depth",)
    field = "depth"

    def __init__(self, stream: Any, *, bias_sigma: float | None = None, bias_psd: float = 0.0,
                 bias_tau: float | None = None, scale_sigma: float | None = None,
                 scale_psd: float = 0.0, known_bias: float | None = None,
                 sigma: float | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality)
        who = type(self).__name__
        self.ellipsoid = ellipsoid
        if known_bias is None:
            known_bias = (getattr(stream, "params", None) or {}).get("bias", 0.0)
        self.known_bias = float(known_bias)
        if not np.isfinite(self.known_bias):
            raise ValueError(f"{who}: known_bias must be finite, got {self.known_bias}")
        self.bias = 0.0
        self.scale = 0.0
        self._blocks: dict[str, StateBlock] = {}
        if bias_sigma is not None:
            nm = f"{self.name}.bias"
            self._blocks[nm] = make_block(nm, ("depth",), bias_sigma, bias_psd, bias_tau)
        if scale_sigma is not None:
            nm = f"{self.name}.scale"
            self._blocks[nm] = make_block(nm, ("depth",), scale_sigma, scale_psd)

    def blocks(self) -> list[StateBlock]:
        return list(self._blocks.values())

    def _n_z(self, ctx: NavContext) -> tuple[Array, float]:
        n, z = nv.p_EB_E2n_EB_E(sensor_position(ctx.nav, self.p_BS_B, self.ellipsoid),
                                a=self.ellipsoid.a, f=self.ellipsoid.f)
        return n, float(z)

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """Measured depth (1,) [m] and its H."""
        n, z = self._n_z(ctx)
        h = np.array([(1.0 + self.scale) * z + self.known_bias + self.bias])
        if not jacobian:
            return h, {}
        g = -(1.0 + self.scale) * n
        H = {k: (g @ J)[None, :] for k, J in position_jacobian(
            ctx.nav, self.p_BS_B, self.ellipsoid).items()}
        if f"{self.name}.bias" in self._blocks:
            H[f"{self.name}.bias"] = np.ones((1, 1))
        if f"{self.name}.scale" in self._blocks:
            H[f"{self.name}.scale"] = np.array([[z]])
        return h, H

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """``b̂ += δb``, ``ŝ += δs`` for the blocks present."""
        for what in ("bias", "scale"):
            nm = f"{self.name}.{what}"
            if nm in self._blocks and (d := take_feedback(dx, nm, 1)) is not None:
                setattr(self, what, getattr(self, what) + float(d[0]))
