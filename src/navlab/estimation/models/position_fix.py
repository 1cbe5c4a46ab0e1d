"""Position fix of a body point S (USBL/LBL transponder, GNSS antenna).

Measurement: ``p_ES_E = p_EB_E + R_EB p_BS_B`` [m], ECEF. The residual is formed **in E**
(``z − h``, the stream's covariance is in E too), so no frame conversion of R is needed.
Geometry and Jacobians: :mod:`._geometry`; derivations: ``docs/measurement_models.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.earth import WGS84, Ellipsoid

from ._geometry import position_jacobian, read_sample, sensor_position
from .base import ModelBase, NavContext

Array = NDArray[np.float64]

# read_sample: re-exported for navlab.estimation.initial (its old home)
__all__ = ["PositionFix", "read_sample"]


class PositionFix(ModelBase):
    """Position fix of the body point S: ``p_ES_E = p_EB_E + R_EB p_BS_B`` (ECEF, kind ``usbl``).

    ``stream``: the fix stream (field ``p_ES_E``, ``cov`` (N,3,3) in E or ``sigma`` (N,3),
    mounting ``p_BS_B``); ``sigma`` (3,) [m] overrides the stream's uncertainty (then
    ``R = diag(σ²)`` in E); ``min_quality``: samples with lower ``quality`` are skipped;
    ``ellipsoid``: the Earth model of the navigation equations. No own blocks.
    """

    kinds: tuple[str, ...] = ("usbl",)
    field = "p_ES_E"
    size = 3

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None, min_quality: int = 1,
                 ellipsoid: Ellipsoid = WGS84) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality, require_field=True)
        self.ellipsoid = ellipsoid

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """``p_ES_E`` (3,) [m] and ``∂p_ES_E/∂δx``."""
        h = sensor_position(ctx.nav, self.p_BS_B, self.ellipsoid)
        return h, position_jacobian(ctx.nav, self.p_BS_B, self.ellipsoid) if jacobian else {}
