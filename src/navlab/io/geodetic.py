"""Geodetic conversions at import: lat/lon/height → ECEF, NED/ENU vectors and covariances → E.

All through :mod:`navlab.nvector` (WGS-84, E axes z to the North Pole, x to lat = lon = 0).
"""

from __future__ import annotations

import numpy as np

from navlab.nvector import lat_lon2n_E, n_E2R_EN, n_EB_E2p_EB_E

__all__ = ["R_EN_from_lat_lon", "cov_N2E", "enu2ned", "lat_lon_height2p_EB_E", "vec_N2E"]

#: ENU → NED permutation-with-sign: x_NED = ENU2NED @ x_ENU
ENU2NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def lat_lon_height2p_EB_E(lat: np.ndarray, lon: np.ndarray, height: np.ndarray) -> np.ndarray:
    """ECEF position [m] (N,3) from geodetic lat, lon [rad] and ellipsoidal height [m]."""
    return n_EB_E2p_EB_E(lat_lon2n_E(lat, lon), depth=-np.asarray(height, dtype=float))


def R_EN_from_lat_lon(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """(N,3,3) rotation matrices R_EN (north-east-down) at the given latitudes/longitudes [rad]."""
    return n_E2R_EN(lat_lon2n_E(lat, lon))


def vec_N2E(R_EN: np.ndarray, x_N: np.ndarray) -> np.ndarray:
    """x_E = R_EN x_N for (N,3) vectors."""
    return np.einsum("nij,nj->ni", R_EN, x_N)


def cov_N2E(R_EN: np.ndarray, C_N: np.ndarray) -> np.ndarray:
    """C_E = R_EN C_N R_ENᵀ for (N,3,3) covariances."""
    return np.einsum("nij,njk,nlk->nil", R_EN, C_N, R_EN)


def enu2ned(x_enu: np.ndarray) -> np.ndarray:
    """(…,3) east-north-up components → north-east-down."""
    x = np.asarray(x_enu, dtype=float)
    return np.stack([x[..., 1], x[..., 0], -x[..., 2]], axis=-1)
