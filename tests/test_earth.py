"""Earth models against published constants and an independent closed-form gravity."""

import numpy as np
import pytest

from navlab import nvector as nv
from navlab.earth import (
    GAMMA_E,
    GAMMA_P,
    GM_WGS84,
    GRS80,
    OMEGA_IE,
    WGS72,
    WGS84,
    ellipsoid,
    gravity_n_E,
    normal_gravity,
    sphere,
)


def test_ellipsoid_constants():
    # NIMA TR8350.2 Table 3.1 / 3.3: b and e² of WGS-84
    assert WGS84.b == pytest.approx(6356752.3142, abs=1e-4)
    assert WGS84.e2 == pytest.approx(6.69437999014e-3, rel=1e-11)
    assert GRS80.b == pytest.approx(6356752.3141, abs=1e-4)
    assert WGS72.a == 6378135.0 and WGS72.f == 1 / 298.26
    assert sphere(6371e3).f == 0.0 and sphere(6371e3).b == 6371e3
    assert ellipsoid("wgs84") is WGS84
    with pytest.raises(ValueError, match="unknown ellipsoid"):
        ellipsoid("Clarke1866")
    with pytest.raises(ValueError, match="positive"):
        sphere(-1.0)


def test_radii_of_curvature():
    # closed-form values at the equator and the poles
    assert WGS84.meridian_radius(0.0) == pytest.approx(WGS84.a * (1 - WGS84.e2), rel=1e-15)
    assert WGS84.transverse_radius(0.0) == pytest.approx(WGS84.a, rel=1e-15)
    polar = WGS84.a**2 / WGS84.b
    assert WGS84.meridian_radius(np.pi / 2) == pytest.approx(polar, rel=1e-14)
    assert WGS84.transverse_radius(np.pi / 2) == pytest.approx(polar, rel=1e-14)


def test_meridian_radius_by_finite_difference():
    # M = ds/dlat along a meridian: compare with the ECEF arc length of a small latitude step
    lat = np.deg2rad(np.array([0.0, 23.0, 45.0, 67.0, 89.0]))
    d = 1e-6
    p1 = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat - d / 2, 0.3))
    p2 = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat + d / 2, 0.3))
    np.testing.assert_allclose(
        np.linalg.norm(p2 - p1, axis=-1) / d, WGS84.meridian_radius(lat), rtol=1e-9
    )
    # N cos(lat) is the radius of the parallel circle
    p = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat, 0.3))
    np.testing.assert_allclose(
        np.hypot(p[:, 0], p[:, 1]), WGS84.transverse_radius(lat) * np.cos(lat), rtol=1e-14
    )


def test_normal_gravity_published_values():
    assert normal_gravity(0.0) == pytest.approx(GAMMA_E, abs=1e-10)
    assert normal_gravity(np.pi / 2) == pytest.approx(GAMMA_P, abs=1e-10)
    # Somigliana in its original form: (a γe cos² + b γp sin²)/sqrt(a² cos² + b² sin²)
    lat = np.linspace(-np.pi / 2, np.pi / 2, 181)
    c2, s2 = np.cos(lat) ** 2, np.sin(lat) ** 2
    a, b = WGS84.a, WGS84.b
    ref = (a * GAMMA_E * c2 + b * GAMMA_P * s2) / np.sqrt(a * a * c2 + b * b * s2)
    np.testing.assert_allclose(normal_gravity(lat), ref, atol=2e-9)


def _exact_normal_gravity(lat, h):
    """Closed-form normal gravity above the ellipsoid in ellipsoidal-harmonic coordinates
    (Heiskanen & Moritz §2-7; NIMA TR8350.2 eqs. 4-4 .. 4-11), an independent reference."""
    a, b, w = WGS84.a, WGS84.b, OMEGA_IE
    E = np.sqrt(a * a - b * b)
    p = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat, 0.0), -h)
    x, z = p[..., 0], p[..., 2]
    r2 = x * x + z * z
    u = np.sqrt(0.5 * (r2 - E * E) * (1 + np.sqrt(1 + 4 * E * E * z * z / (r2 - E * E) ** 2)))
    beta = np.arctan(z * np.sqrt(u * u + E * E) / (u * x))
    wfac = np.sqrt((u * u + E * E * np.sin(beta) ** 2) / (u * u + E * E))
    q = 0.5 * ((1 + 3 * u * u / E**2) * np.arctan(E / u) - 3 * u / E)
    q0 = 0.5 * ((1 + 3 * b * b / E**2) * np.arctan(E / b) - 3 * b / E)
    q0p = 3 * (1 + u * u / E**2) * (1 - u / E * np.arctan(E / u)) - 1
    gu = (
        -1
        / wfac
        * (
            GM_WGS84 / (u * u + E * E)
            + w * w * a * a * E / (u * u + E * E) * q0p / q0 * (0.5 * np.sin(beta) ** 2 - 1 / 6)
            - w * w * u * np.cos(beta) ** 2
        )
    )
    gb = (
        1
        / wfac
        * (w * w * a * a / np.sqrt(u * u + E * E) * q / q0 - w * w * np.sqrt(u * u + E * E))
        * np.sin(beta)
        * np.cos(beta)
    )
    return np.hypot(gu, gb)


def test_normal_gravity_with_height_against_closed_form():
    lat = np.deg2rad(np.linspace(-89, 89, 37))
    # the closed form must itself reproduce Somigliana on the ellipsoid
    np.testing.assert_allclose(_exact_normal_gravity(lat, 0.0), normal_gravity(lat), atol=1e-8)
    for h in (-11e3, -1e3, 1e3, 10e3, 20e3):
        # The series (TR8350.2 eq. 4-3) is first order in the flattening: its height gradient is
        # off by O(f²)·2γ/a, measured here as 1.0–1.8e-10 m/s² per metre of height (≤ 2e-6 m/s²,
        # 0.2 µg, over −11 … 20 km). A wrong coefficient (e.g. a dropped m or f) shifts the
        # gradient by ≥ 1e-8 m/s² per metre and fails this bound.
        np.testing.assert_allclose(
            normal_gravity(lat, h), _exact_normal_gravity(lat, h), rtol=0, atol=2e-10 * abs(h)
        )


def test_gravity_vector_points_down():
    n = nv.lat_lon2n_E(np.deg2rad([60.0, -30.0, 90.0]), np.deg2rad([10.0, 170.0, 0.0]))
    g = gravity_n_E(n, depth=np.array([0.0, 100.0, -500.0]))
    np.testing.assert_allclose(np.sum(g * n, axis=-1), -np.linalg.norm(g, axis=-1), rtol=1e-15)
    assert np.linalg.norm(g[1]) == pytest.approx(normal_gravity(np.deg2rad(-30), -100.0), rel=1e-15)
