"""GNSS aiding: antenna position and velocity with lever arm, and multi-antenna heading.

* :class:`GnssPosition` — ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF), residual and R in E.
* :class:`GnssVelocity` — ``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)``,
  ``ω_EB_B = ω_IB_B − R_BE ω_IE_E`` (the compensated gyro rate of the context), residual in E.
* :class:`GnssHeading` — heading of the baseline (S x-axis) in N, wrapped residual.

Error-state conventions of :mod:`navlab.ins.error_model`; derivations in
``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid

from ._geometry import sensor_velocity, velocity_jacobian
from .base import ModelBase, NavContext
from .heading import HeadingModel
from .position_fix import PositionFix

Array = NDArray[np.float64]

__all__ = ["GnssHeading", "GnssPosition", "GnssVelocity"]


class GnssPosition(PositionFix):
    """GNSS antenna position (kind ``gnss_position``, field ``p_ES_E`` = antenna in ECEF).

    Options as :class:`~.position_fix.PositionFix` (``sigma`` override [m], ``min_quality`` —
    the fix flag, e.g. 4 to accept RTK fixes only —, ``ellipsoid``)."""

    kinds = ("gnss_position",)


class GnssVelocity(ModelBase):
    """GNSS antenna velocity (kind ``gnss_velocity``, field ``v_ES_E``, in E).

    ``gyro_blocks``: the IMU blocks whose coupling through the lever-arm term ``ω × l`` goes
    into H (subset of ``("gyro_bias", "gyro_scale")``; default none — name only blocks the
    filter's layout has, ``ErrorState.assemble_H`` rejects others).
    ``sigma`` (3,) [m/s] overrides the stream's uncertainty; ``min_quality`` as for position.
    """

    kinds = ("gnss_velocity",)
    field = "v_ES_E"
    size = 3

    def __init__(self, stream: Any, *, gyro_blocks: Sequence[str] = (),
                 sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality, gyro_blocks=gyro_blocks)
        self.ellipsoid = ellipsoid

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """``v_ES_E`` (3,) [m/s] and ``∂v_ES_E/∂δx``."""
        h = sensor_velocity(ctx, self.p_BS_B)
        return h, velocity_jacobian(ctx, self.p_BS_B, self.gyro_blocks) if jacobian else {}


class GnssHeading(HeadingModel):
    """Multi-antenna GNSS heading (kind ``gnss_heading``): heading of the baseline along S's
    x-axis in N at B; no bias state by default (``bias_sigma`` adds ``"<stream>.bias"``)."""

    kinds = ("gnss_heading",)
