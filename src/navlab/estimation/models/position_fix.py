"""Position fix of a body point S (USBL/LBL transponder, GNSS antenna).

Measurement: ``p_ES_E = p_EB_E + R_EB p_BS_B`` [m], ECEF. The residual is formed **in E**
(``z − h``, the stream's covariance is in E too), so no frame conversion of R is needed.
Geometry and Jacobians: :mod:`._geo`; derivations: ``docs/measurement_models.md``.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike

from navlab.earth import WGS84, Ellipsoid

from . import _geo
from .base import Model

__all__ = ["PositionFix"]


@numba.njit(cache=True)
def position_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h = p_ES_E`` (3,) and ``H = [∂/∂pos, ∂/∂att]`` (3, 6). ``c``: ``R_BS`` (9),
    ``p_BS_B`` (3), ellipsoid ``a``, ``f``."""
    Hp = np.empty((3, 3))
    Ha = np.empty((3, 3))
    _geo.sensor_position(nom, c[9:12], c[12], c[13], h, Hp, Ha)
    for i in range(3):
        for j in range(3):
            H[i, j] = Hp[i, j]
            H[i, 3 + j] = Ha[i, j]


class PositionFix(Model):
    """Position fix of the body point S: ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF, kind ``usbl``).

    ``stream``: the fix stream (field ``p_ES_E``, ``cov`` (N,3,3) in E or ``sigma`` (N,3),
    mounting ``p_BS_B``); ``sigma`` (3,) [m] overrides the stream's uncertainty (then
    ``R = diag(σ²)`` in E); ``min_quality``: samples with lower ``quality`` are skipped;
    ``ellipsoid``: the Earth model of the navigation equations. No own blocks.
    """

    kinds: tuple[str, ...] = ("usbl",)
    field = "p_ES_E"
    size = 3
    kernel = position_kernel

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        self.ellipsoid = ellipsoid
        super().__init__(stream, sigma=sigma, min_quality=min_quality)

    def columns(self) -> list[tuple[str, int]]:
        return [("pos", 3), ("att", 3)]

    def constants(self) -> np.ndarray:
        return np.concatenate([super().constants(), [self.ellipsoid.a, self.ellipsoid.f]])
