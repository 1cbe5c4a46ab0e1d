"""GNSS aiding: antenna position and velocity with lever arm, and multi-antenna heading.

* :class:`GnssPosition` — ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF), residual and R in E.
* :class:`GnssVelocity` — ``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)``,
  ``ω_EB_B = ω_IB_B − R_BE ω_IE_E`` (the compensated gyro rate), residual in E.
* :class:`GnssHeading` — heading of the baseline (S x-axis) in N, wrapped residual.

Error-state conventions of :mod:`navlab.ins.error_model`; derivations in
``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid

from . import _geo
from ._geometry import GYRO_BLOCKS, column_offsets, gyro_columns
from .base import Model
from .heading import HeadingModel
from .position_fix import PositionFix

Array = NDArray[np.float64]

__all__ = ["GnssHeading", "GnssPosition", "GnssVelocity", "velocity_kernel"]


class GnssPosition(PositionFix):
    """GNSS antenna position (kind ``gnss_position``, field ``p_ES_E`` = antenna in ECEF).

    Options as :class:`~.position_fix.PositionFix` (``sigma`` override [m], ``min_quality`` —
    the fix flag, e.g. 4 to accept RTK fixes only —, ``ellipsoid``, and the slowly varying
    N-E-D error ``"<stream>.bias"``: ``bias_sigma`` [m], ``bias_psd`` or ``bias_tau``)."""

    kinds = ("gnss_position",)


@numba.njit(cache=True)
def velocity_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h = v_ES_E`` (3,) and ``H = [∂/∂vel, ∂/∂att, gyro blocks…]``. ``c``: ``R_BS`` (9),
    ``p_BS_B`` (3), the column offsets of ``gyro_bias``, ``gyro_scale``,
    ``gyro_misalignment`` (3, −1: absent)."""
    Hv = np.empty((3, 3))
    Ha = np.empty((3, 3))
    Dw = np.empty((3, 3))
    _geo.sensor_velocity(nom, rates[0:3], c[9:12], h, Hv, Ha, Dw)
    _geo.put(H, 0, 0, Hv)
    _geo.put(H, 0, 3, Ha)
    _geo.add_gyro_columns(nom, rates[0:3], Dw, c[12:15], H)


class GnssVelocity(Model):
    """GNSS antenna velocity (kind ``gnss_velocity``, field ``v_ES_E``, in E).

    ``gyro_blocks``: the IMU blocks whose coupling through the lever-arm term ``ω × l`` goes
    into H (subset of ``("gyro_bias", "gyro_scale", "gyro_misalignment")``; default none —
    blocks the filter does not estimate are dropped). ``sigma`` (3,) [m/s] overrides the
    stream's uncertainty; ``min_quality`` as for position. ``ellipsoid`` is accepted for
    symmetry with the position models (the velocity does not depend on it).
    """

    kinds = ("gnss_velocity",)
    option_dims: ClassVar[dict[str, str]] = {"sigma": "velocity"}
    field = "v_ES_E"
    size = 3
    kernel = velocity_kernel

    def __init__(self, stream: Any, *, gyro_blocks: Sequence[str] = (),
                 sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        self.ellipsoid = ellipsoid
        super().__init__(stream, sigma=sigma, min_quality=min_quality, gyro_blocks=gyro_blocks)

    def columns(self) -> list[tuple[str, int]]:
        return [("vel", 3), ("att", 3)] + gyro_columns(self.gyro_blocks)

    def constants(self) -> Array:
        return np.concatenate([super().constants(),
                               column_offsets(self.columns(), GYRO_BLOCKS)])


class GnssHeading(HeadingModel):
    """Multi-antenna GNSS heading (kind ``gnss_heading``): heading of the baseline along S's
    x-axis in N at B; no bias state by default (``bias_sigma`` adds ``"<stream>.bias"``)."""

    kinds = ("gnss_heading",)
