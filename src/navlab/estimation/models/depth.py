"""Pressure depth of the sensor point S with lever arm, optional bias and scale-factor states.

Measurement: ``d = (1 + ŝ) z_ES + k + b̂``, ``z_ES`` the exact n-vector depth of
``p_ES_E = p_EB_E + R_EB p_BS_B`` (≈ ``z_EB + [R_NB p_BS_B]_down``), ``k`` a known constant bias
[m] (default: the stream's ``params["bias"]``, else 0). Jacobian: the gradient of the depth
w.r.t. the ECEF point is exactly ``−n_ES_E`` (the ellipsoid normal through S), so
``H = −(1 + ŝ) n_ES_Eᵀ ∂p_ES_E/∂δx``, ``H_bias = 1``, ``H_scale = z_ES``. Nominals
``"<stream>.bias"`` [m] and ``"<stream>.scale"`` [1] (0 unless estimated); each is estimated
when its σ is given (random constant, random walk with ``*_psd``, or Gauss–Markov with
``*_tau``, whose nominal then decays as ``e^{−Δt/τ}``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock

from . import _geo
from ._geometry import check_tau, column_offsets, make_block
from .base import Model, Nominal

Array = NDArray[np.float64]

__all__ = ["Depth", "depth_kernel"]


@numba.njit(cache=True)
def depth_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h = (1 + ŝ) z_ES + k + b̂`` (1,) and ``H = [∂/∂pos, ∂/∂att, (bias), (scale)]``.
    ``c``: ``R_BS`` (9), ``p_BS_B`` (3), ellipsoid ``a``, ``f``, ``k`` [m], the bias and scale
    columns (−1: not estimated); ``ic``: the bias and scale nominals."""
    n_S = np.empty(3)
    gp = np.empty(3)
    ga = np.empty(3)
    zS = _geo.sensor_depth(nom, c[9:12], c[12], c[13], n_S, gp, ga)
    b = nom[ic[0]]
    s = nom[ic[1]]
    h[0] = (1.0 + s) * zS + c[14] + b
    for j in range(3):
        H[0, j] = (1.0 + s) * gp[j]
        H[0, 3 + j] = (1.0 + s) * ga[j]
    if c[15] >= 0:
        H[0, int(c[15])] = 1.0
    if c[16] >= 0:
        H[0, int(c[16])] = zS


class Depth(Model):
    """Pressure depth (kind ``depth``, field ``depth`` [m], σ (N,1)).

    ``bias_sigma`` [m] / ``scale_sigma`` [1]: initial σ of the bias / scale-factor blocks
    (``None``: not estimated, the nominal stays 0); ``bias_psd``, ``bias_tau``, ``scale_psd``:
    their dynamics (``bias_tau``: Gauss–Markov, ``bias_sigma`` the stationary σ);
    ``known_bias`` [m]: subtracted constant (``None``: ``stream.params.get("bias", 0)``);
    ``sigma`` [m] overrides the stream's σ; ``ellipsoid`` the Earth model.
    """

    kinds: tuple[str, ...] = ("depth",)
    option_dims: ClassVar[dict[str, str]] = {
        "bias_sigma": "length", "bias_tau": "time", "scale_sigma": "ratio",
        "known_bias": "length", "sigma": "length"}
    field = "depth"
    kernel = depth_kernel

    def __init__(self, stream: Any, *, bias_sigma: float | None = None, bias_psd: float = 0.0,
                 bias_tau: float | None = None, scale_sigma: float | None = None,
                 scale_psd: float = 0.0, known_bias: float | None = None,
                 sigma: float | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        who = type(self).__name__
        self.ellipsoid = ellipsoid
        if known_bias is None:
            known_bias = (getattr(stream, "params", None) or {}).get("bias", 0.0)
        self.known_bias = float(known_bias)
        self._est = {"bias": bias_sigma is not None, "scale": scale_sigma is not None}
        super().__init__(stream, sigma=sigma, min_quality=min_quality)
        if not np.isfinite(self.known_bias):
            raise ValueError(f"{who}: known_bias must be finite, got {self.known_bias}")
        bias_tau = check_tau(bias_tau, bias_sigma, bias_psd, who, "bias")
        self._blocks: list[StateBlock] = []
        if bias_sigma is not None:
            self._blocks.append(make_block(f"{self.name}.bias", ("depth",), bias_sigma,
                                           bias_psd, bias_tau, truth=f"{self.name}.bias"))
        if scale_sigma is not None:
            self._blocks.append(make_block(f"{self.name}.scale", ("depth",), scale_sigma,
                                           scale_psd, truth=f"{self.name}.scale_factor"))

    def _names(self) -> list[str]:
        return [f"{self.name}.bias", f"{self.name}.scale"]

    def columns(self) -> list[tuple[str, int]]:
        return [("pos", 3), ("att", 3)] + [(nm, 1) for nm, w in zip(
            self._names(), ("bias", "scale"), strict=True) if self._est[w]]

    def nominals(self) -> list[Nominal]:
        return [Nominal(nm, np.zeros(1)) for nm in self._names()]

    def blocks(self) -> list[StateBlock]:
        return list(self._blocks)

    def constants(self) -> Array:
        return np.concatenate([super().constants(),
                               [self.ellipsoid.a, self.ellipsoid.f, self.known_bias],
                               column_offsets(self.columns(), self._names())])
