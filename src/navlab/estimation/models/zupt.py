"""Zero-velocity update: the pseudo-measurement ``v_EB_E = 0`` at standstill.

Measurement ``h = v_EB_E = R_EL v_EB_L`` (the body origin's velocity, in E); ``H_vel = R_EL``
(``v_EB_E,true = R_EL (v_EB_L + δv)``), no other block. The residual is ``z − h`` in E with
``z`` the stream's ``v_EB_E`` (zeros). No own blocks.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import ArrayLike

from . import _geo
from .base import Model

__all__ = ["Zupt", "zupt_kernel"]


@numba.njit(cache=True)
def zupt_kernel(nom, rates, c, ic, z, aux, h, H):
    """``h = v_EB_E = R_EL v_EB_L`` (3,) and ``H = ∂/∂vel = R_EL`` (3, 3)."""
    R_EL = np.empty((3, 3))
    _geo.nav_R(nom, 0, R_EL)
    v = np.empty(3)
    for i in range(3):
        v[i] = nom[10 + i]
    _geo.mv(R_EL, v, h)
    _geo.put(H, 0, 0, R_EL)


class Zupt(Model):
    """ZUPT (kind ``zupt``, field ``v_EB_E``, σ (N,3)); ``sigma`` (3,) [m/s] overrides the
    stream's σ."""

    kinds: tuple[str, ...] = ("zupt",)
    option_dims: ClassVar[dict[str, str]] = {"sigma": "velocity"}
    field = "v_EB_E"
    size = 3
    mounted = False
    kernel = zupt_kernel

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None,
                 min_quality: int = 1) -> None:
        super().__init__(stream, sigma=sigma, min_quality=min_quality)

    def columns(self) -> list[tuple[str, int]]:
        return [("vel", 3)]
