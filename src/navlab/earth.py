"""Earth models: reference ellipsoids, Earth rotation rate, radii of curvature, normal gravity.

Units: metres, radians, seconds. Latitudes are geodetic. The Earth-fixed frame E has its z-axis
to the North Pole and x-axis to latitude = longitude = 0 (see :mod:`navlab.nvector` for the
alternative axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: WGS-84 Earth rotation rate ω_IE [rad/s] (NIMA TR8350.2, 3rd ed., Table 3.1).
OMEGA_IE = 7.292115e-5
#: WGS-84 Earth gravitational constant GM [m³/s²] (with atmosphere).
GM_WGS84 = 3.986004418e14


@dataclass(frozen=True)
class Ellipsoid:
    """A reference ellipsoid of revolution: semi-major axis ``a`` [m] and flattening ``f``."""

    a: float
    f: float
    name: str = ""

    @property
    def b(self) -> float:
        """Semi-minor axis [m]."""
        return self.a * (1.0 - self.f)

    @property
    def e2(self) -> float:
        """First eccentricity squared."""
        return self.f * (2.0 - self.f)

    def meridian_radius(self, lat: ArrayLike) -> Array:
        """Meridian (north–south) radius of curvature M(lat) [m]."""
        s = np.sin(np.asarray(lat, dtype=float))
        return self.a * (1.0 - self.e2) / (1.0 - self.e2 * s * s) ** 1.5

    def transverse_radius(self, lat: ArrayLike) -> Array:
        """Transverse (prime-vertical, east–west) radius of curvature N(lat) [m]."""
        s = np.sin(np.asarray(lat, dtype=float))
        return self.a / np.sqrt(1.0 - self.e2 * s * s)


WGS84 = Ellipsoid(6378137.0, 1.0 / 298.257223563, "WGS-84")
GRS80 = Ellipsoid(6378137.0, 1.0 / 298.257222101, "GRS-80")
WGS72 = Ellipsoid(6378135.0, 1.0 / 298.26, "WGS-72")


def sphere(radius: float = 6371e3) -> Ellipsoid:
    """A spherical Earth of the given radius [m] (flattening 0)."""
    if not radius > 0:
        raise ValueError(f"sphere radius must be positive, got {radius}")
    return Ellipsoid(float(radius), 0.0, f"sphere R={radius:g} m")


ELLIPSOIDS = {
    "WGS84": WGS84,
    "WGS-84": WGS84,
    "GRS80": GRS80,
    "GRS-80": GRS80,
    "WGS72": WGS72,
    "WGS-72": WGS72,
}


def ellipsoid(name: str) -> Ellipsoid:
    """Look up a named ellipsoid (``'WGS84'``, ``'GRS80'``, ``'WGS72'``)."""
    try:
        return ELLIPSOIDS[name.upper()]
    except KeyError:
        raise ValueError(f"unknown ellipsoid {name!r}; known: WGS84, GRS80, WGS72") from None


# WGS-84 normal gravity (NIMA TR8350.2, 3rd ed., eqs. 4-1 and 4-3, Table 3.4)
GAMMA_E = 9.7803253359  # normal gravity at the equator [m/s²]
GAMMA_P = 9.8321849378  # normal gravity at the poles [m/s²]
K_SOMIGLIANA = 0.00193185265241  # (b·γp)/(a·γe) − 1
M_WGS84 = 0.00344978650684  # ω²a²b/GM
_A84, _F84, _E2_84 = (
    6378137.0,
    1.0 / 298.257223563,
    (1.0 / 298.257223563) * (2.0 - 1.0 / 298.257223563),
)


def normal_gravity_sin2(sin2_lat, height):
    """WGS-84 normal gravity [m/s²] from sin²(latitude) and height [m] — the formula of
    :func:`normal_gravity` in plain arithmetic, so it also runs compiled (numba) and on complex
    numbers (complex-step derivatives)."""
    g0 = GAMMA_E * (1.0 + K_SOMIGLIANA * sin2_lat) / (1.0 - _E2_84 * sin2_lat) ** 0.5
    return g0 * (
        1.0
        - 2.0 / _A84 * (1.0 + _F84 + M_WGS84 - 2.0 * _F84 * sin2_lat) * height
        + 3.0 / (_A84 * _A84) * height * height
    )


def normal_gravity(lat: ArrayLike, height: ArrayLike = 0.0) -> Array:
    """WGS-84 normal gravity magnitude γ [m/s²] at geodetic latitude ``lat`` [rad], ``height`` [m].

    Somigliana's closed formula on the ellipsoid (NIMA TR8350.2 eq. 4-1) and the second-order
    Taylor series in height above it (eq. 4-3), valid for heights up to some 20 km. It includes
    the centrifugal acceleration (gravity, not gravitation) and acts along the ellipsoid normal
    (downwards).
    """
    s2 = np.sin(np.asarray(lat, dtype=float)) ** 2
    return normal_gravity_sin2(s2, np.asarray(height, dtype=float))


def gravity_n_E(n_E: ArrayLike, depth: ArrayLike = 0.0) -> Array:
    """WGS-84 normal gravity vector ``g_E`` [m/s²] at n-vector ``n_E`` and ``depth`` (= −height).

    Directed along −n (down). ``n_E`` in the default E axes (z to the North Pole).
    """
    n = np.asarray(n_E, dtype=float)
    lat = np.arctan2(n[..., 2], np.hypot(n[..., 0], n[..., 1]))
    g = normal_gravity(lat, -np.asarray(depth, dtype=float))
    return -g[..., None] * n
