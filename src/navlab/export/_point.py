"""Position and velocity of a point fixed in the body (lever arm), shared by the exporters."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab import nvector as nv
from navlab.earth import OMEGA_IE

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PointTrack:
    """Geodetic track of one point: ``lat``/``lon`` [rad], ``height`` [m] (WGS-84 ellipsoid),
    ``v_ES_N`` [m/s] north-east-down, at the solution times ``t`` [s]."""

    t: Array
    lat: Array
    lon: Array
    height: Array
    v_ES_N: Array


def point_track(sol, p_BS_B: ArrayLike | None = None) -> PointTrack:
    """The track of the point S with lever arm ``p_BS_B`` [m] (in B) of a ``Solution``.

    ``p_ES_E = p_EB_E + R_EB p_BS_B``; ``v_ES_N = v_EB_N + R_NB (ω_EB_B × p_BS_B)`` with
    ``ω_EB_B = ω_IB_B − R_BE ω_IE_E``. ``None`` (or zeros) gives the body origin unchanged.
    """
    t = np.asarray(sol.t, dtype=float)
    lat = np.asarray(sol.lat, dtype=float).reshape(-1)
    lon = np.asarray(sol.lon, dtype=float).reshape(-1)
    h = np.asarray(sol.height, dtype=float).reshape(-1)
    v = np.asarray(sol.v_EB_N, dtype=float)
    if p_BS_B is None:
        return PointTrack(t, lat, lon, h, v)
    lev = np.asarray(p_BS_B, dtype=float)
    if lev.shape != (3,) or not np.all(np.isfinite(lev)):
        raise ValueError(f"lever arm p_BS_B must be 3 finite numbers [m], got {p_BS_B!r}")
    if not np.any(lev):
        return PointTrack(t, lat, lon, h, v)
    R_NB = sol.R_NB
    R_EB = nv.n_E2R_EN(sol.n_EB_E) @ R_NB
    p = sol.p_EB_E + np.einsum("kij,j->ki", R_EB, lev)
    n_S, z_S = nv.p_EB_E2n_EB_E(p)
    lat_s, lon_s = nv.n_E2lat_lon(n_S)
    w_IE_B = np.einsum("kji,j->ki", R_EB, np.array([0.0, 0.0, OMEGA_IE]))
    v_s = v + np.einsum("kij,kj->ki", R_NB, np.cross(np.asarray(sol.omega_IB_B) - w_IE_B, lev))
    return PointTrack(t, np.reshape(lat_s, -1), np.reshape(lon_s, -1),
                      -np.reshape(z_S, -1), v_s)
