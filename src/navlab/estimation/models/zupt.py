"""Zero-velocity update: the pseudo-measurement ``v_EB_E = 0`` at standstill.

Measurement ``h = v_EB_E = R_EL v_EB_L`` (the body origin's velocity, in E); ``H_vel = R_EL``
(``v_EB_E,true = R_EL (v_EB_L + δv)``), no other block. The residual is ``z − h`` in E with
``z`` the stream's ``v_EB_E`` (zeros). No own blocks.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import ModelBase, NavContext

Array = NDArray[np.float64]

__all__ = ["Zupt"]


class Zupt(ModelBase):
    """ZUPT (kind ``zupt``, field ``v_EB_E``, σ (N,3)); ``sigma`` (3,) [m/s] overrides the
    stream's σ."""

    kinds: tuple[str, ...] = ("zupt",)
    field = "v_EB_E"
    size = 3
    mounted = False

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None,
                 min_quality: int = 1) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality)

    def _evaluate(self, ctx: NavContext, jacobian: bool, stream: Any = None,
                  i: int | None = None) -> tuple[Array, dict[str, Array]]:
        """``v_EB_E`` (3,) [m/s] and ``H_vel = R_EL``."""
        nav = ctx.nav
        return nav.R_EL @ nav.v_EB_L, {"vel": np.array(nav.R_EL, dtype=float)} if jacobian else {}
