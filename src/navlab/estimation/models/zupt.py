"""Zero-velocity update: the pseudo-measurement ``v_EB_E = 0`` at standstill.

Measurement ``h = v_EB_E = R_EL v_EB_L`` (the body origin's velocity, in E); ``H_vel = R_EL``
(``v_EB_E,true = R_EL (v_EB_L + δv)``), no other block. The residual is ``z − h`` in E with
``z`` the stream's ``v_EB_E`` (zeros). No own blocks.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.estimation.blocks import StateBlock

from .base import Linearization, NavContext
from .position_fix import check_kind, check_uncertainty, read_sample

Array = NDArray[np.float64]

__all__ = ["Zupt"]


class Zupt:
    """ZUPT (kind ``zupt``, field ``v_EB_E``, σ (N,3)); ``sigma`` (3,) [m/s] overrides the
    stream's σ."""

    kinds: tuple[str, ...] = ("zupt",)

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None,
                 min_quality: int = 1) -> None:
        who = type(self).__name__
        self.name = check_kind(stream, self.kinds, who)
        self._sigma = check_uncertainty(stream, 3, sigma, who)
        self.min_quality = int(min_quality)

    def blocks(self) -> list[StateBlock]:
        return []

    def predict(self, ctx: NavContext, stream: Any = None, i: int | None = None) -> Array:
        """``v_EB_E`` (3,) [m/s]."""
        return ctx.nav.R_EL @ ctx.nav.v_EB_L

    def jacobian(self, ctx: NavContext) -> dict[str, Array]:
        return {"vel": np.array(ctx.nav.R_EL, dtype=float)}

    def linearize(self, ctx: NavContext, stream: Any, i: int) -> Linearization | None:
        s = read_sample(stream, i, "v_EB_E", 3, self._sigma, self.min_quality)
        if s is None:
            return None
        z, R = s
        return Linearization(z - self.predict(ctx), self.jacobian(ctx), R, f"{self.name}[{i}]")

    def apply_feedback(self, dx: Mapping[str, ArrayLike]) -> None:
        """No own blocks."""
