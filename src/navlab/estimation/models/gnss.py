"""GNSS aiding: antenna position and velocity with lever arm, and multi-antenna heading.

* :class:`GnssPosition` — ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF), residual and R in E.
* :class:`GnssVelocity` — ``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)``,
  ``ω_EB_B = ω_IB_B − R_BE ω_IE_E`` (the compensated gyro rate of the context), residual in E.
* :class:`GnssHeading` — heading of the baseline (S x-axis) in N, wrapped residual.

Error-state conventions of :mod:`navlab.ins.error_model`; derivations in
``docs/measurement_models.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid
from navlab.estimation.blocks import StateBlock

from .base import Linearization, NavContext
from .heading import HeadingModel
from .position_fix import (
    PositionFix,
    check_gyro_blocks,
    check_kind,
    check_uncertainty,
    read_mounting,
    read_sample,
    sensor_velocity,
    velocity_jacobian,
)

Array = NDArray[np.float64]

__all__ = ["GnssHeading", "GnssPosition", "GnssVelocity"]


class GnssPosition(PositionFix):
    """GNSS antenna position (kind ``gnss_position``, field ``p_EB_E`` = antenna in ECEF).

    Options as :class:`~.position_fix.PositionFix` (``sigma`` override [m], ``min_quality`` —
    the fix flag, e.g. 4 to accept RTK fixes only —, ``ellipsoid``)."""

    kinds = ("gnss_position",)


class GnssVelocity:
    """GNSS antenna velocity (kind ``gnss_velocity``, field ``v_EB_E`` = ``v_ES_E`` in E).

    ``gyro_blocks``: the IMU blocks whose coupling through the lever-arm term ``ω × l`` goes
    into H (subset of ``("gyro_bias", "gyro_scale")``; default none — name only blocks the
    filter's layout has, ``ErrorState.assemble_H`` rejects others).
    ``sigma`` (3,) [m/s] overrides the stream's uncertainty; ``min_quality`` as for position.
    """

    kinds = ("gnss_velocity",)
    field = "v_EB_E"

    def __init__(self, stream: Any, *, gyro_blocks: Sequence[str] = (),
                 sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        who = type(self).__name__
        self.name = check_kind(stream, self.kinds, who)
        self.R_BS, self.p_BS_B = read_mounting(stream, who)
        self.gyro_blocks = check_gyro_blocks(gyro_blocks, who)
        self._sigma = check_uncertainty(stream, 3, sigma, who)
        self.min_quality = int(min_quality)
        self.ellipsoid = ellipsoid

    def blocks(self) -> list[StateBlock]:
        return []

    def predict(self, ctx: NavContext, stream: Any = None, i: int | None = None) -> Array:
        """``v_ES_E`` (3,) [m/s]."""
        return sensor_velocity(ctx, self.p_BS_B)

    def jacobian(self, ctx: NavContext) -> dict[str, Array]:
        return velocity_jacobian(ctx, self.p_BS_B, self.gyro_blocks)

    def linearize(self, ctx: NavContext, stream: Any, i: int) -> Linearization | None:
        s = read_sample(stream, i, self.field, 3, self._sigma, self.min_quality)
        if s is None:
            return None
        z, R = s
        return Linearization(z - self.predict(ctx), self.jacobian(ctx), R, f"{self.name}[{i}]")

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """No own blocks."""


class GnssHeading(HeadingModel):
    """Multi-antenna GNSS heading (kind ``gnss_heading``): heading of the baseline along S's
    x-axis in N at B; no bias state by default (``bias_sigma`` adds ``"<stream>.bias"``)."""

    kinds = ("gnss_heading",)
