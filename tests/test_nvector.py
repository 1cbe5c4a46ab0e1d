"""The n-vector library: Gade's ten published examples, the `nvector` package as an independent
implementation, round trips, and the hard cases (poles, ±180°, antipodes, micrometres, heights)."""

import numpy as np
import nvector as ref_nv
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab import nvector as nv
from navlab.earth import WGS72, WGS84
from navlab.rotations import R2zyx, zyx2R

r = np.deg2rad
DEG_TOL = 1e-11  # degrees, vs the reference implementation
R_MEAN = 6371e3

# the reference package uses x-to-North-Pole axes by default; ask for z-to-North-Pole ('e')
R_EE_REF = ref_nv.E_rotation("e")


def ref_lat_lon2n(lat, lon):
    return ref_nv.lat_lon2n_E(lat, lon, R_Ee=R_EE_REF).T


def assert_deg(actual_rad, expected_deg, tol_deg):
    np.testing.assert_allclose(np.rad2deg(actual_rad), expected_deg, rtol=0, atol=tol_deg)


# ---------------------------------------------------------------------------------------------
# The ten examples (published values, Gade's n-vector page; printed to the digits shown there)


def test_example_1_delta():
    nA, nB = nv.lat_lon2n_E(r(1), r(2)), nv.lat_lon2n_E(r(4), r(5))
    p_AB_N, azimuth = nv.delta(nA, nB, z_EA=3, z_EB=6)
    np.testing.assert_allclose(
        p_AB_N, [331730.23478089, 332997.87498927, 17404.27136194], atol=1e-7
    )
    assert_deg(azimuth, 45.10926324, 5e-9)
    d = nv.delta(nA, nB, 3, 6)
    assert d.distance == pytest.approx(np.linalg.norm(p_AB_N), rel=1e-15)
    # elevation is positive up; B lies below A's horizontal plane (Earth curvature)
    assert d.elevation == pytest.approx(np.arcsin(-p_AB_N[2] / d.distance), abs=1e-15)
    # independent implementation, to full precision
    fr = ref_nv.FrameE(a=WGS84.a, f=WGS84.f)
    pA = fr.GeoPoint(1, 2, 3, degrees=True)
    pB = fr.GeoPoint(4, 5, 6, degrees=True)
    ref = pA.delta_to(pB)
    np.testing.assert_allclose(p_AB_N, ref.pvector.ravel(), atol=1e-8)
    assert_deg(azimuth, ref.azimuth_deg, DEG_TOL)
    assert_deg(d.elevation, -ref.elevation_deg, DEG_TOL)  # the package counts it positive down


def test_example_2_B_and_delta_to_C():
    n_EB_E, z_EB = nv.unit([1, 2, 3]), -400.0
    R_NB = zyx2R(r(10), r(20), r(30))
    p_BC_B = np.array([3000.0, 2000.0, 100.0])
    p_BC_E = nv.n_E2R_EN(n_EB_E) @ R_NB @ p_BC_B
    n_EC_E, z_EC = nv.n_EA_E_and_p_AB_E2n_EB_E(n_EB_E, p_BC_E, z_EB, a=WGS72.a, f=WGS72.f)
    lat, lon = nv.n_E2lat_lon(n_EC_E)
    assert_deg(lat, 53.32637826, 5e-9)
    assert_deg(lon, 63.46812344, 5e-9)
    assert -z_EC == pytest.approx(406.00719607, abs=5e-9)


def test_example_3_ecef_to_geodetic():
    n, z = nv.p_EB_E2n_EB_E(6371e3 * np.array([0.9, -1.0, 1.1]))
    lat, lon = nv.n_E2lat_lon(n)
    assert_deg(lat, 39.37874867, 5e-9)
    assert_deg(lon, -48.0127875, 5e-9)
    assert -z == pytest.approx(4702059.83429485, abs=5e-9)


def test_example_4_geodetic_to_ecef():
    p = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(r(1), r(2)), depth=-3.0)
    np.testing.assert_allclose(p, [6373290.27721828, 222560.20067474, 110568.82718179], atol=5e-9)


def test_example_5_surface_distance():
    nA, nB = nv.lat_lon2n_E(r(88), r(0)), nv.lat_lon2n_E(r(89), r(-170))
    s = nv.great_circle_distance(nA, nB, R_MEAN)
    d = nv.euclidean_distance(nA, nB, R_MEAN)
    assert s / 1e3 == pytest.approx(332.456, abs=5e-4)  # published to the metre
    # haversine as an independent closed form
    h = np.sin(r(0.5)) ** 2 + np.cos(r(88)) * np.cos(r(89)) * np.sin(r(-85)) ** 2
    assert s == pytest.approx(2 * R_MEAN * np.arcsin(np.sqrt(h)), rel=1e-13)
    assert d == pytest.approx(2 * R_MEAN * np.sin(s / R_MEAN / 2), rel=1e-13)  # chord of the arc
    assert s == pytest.approx(
        ref_nv.great_circle_distance(nA[:, None], nB[:, None], R_MEAN)[0], rel=1e-14
    )


def test_example_6_interpolation():
    n = nv.interpolate(16.0, 10.0, nv.lat_lon2n_E(r(89), r(0)), 20.0, nv.lat_lon2n_E(r(89), r(180)))
    lat, lon = nv.n_E2lat_lon(n)
    # closed form: 0.4·n0 + 0.6·n1 = (−0.2 cos 89°, 0, sin 89°) before normalisation
    assert_deg(lat, np.rad2deg(np.arctan2(np.sin(r(89)), 0.2 * np.cos(r(89)))), 1e-12)
    assert abs(abs(np.rad2deg(lon)) - 180.0) < 1e-12
    assert np.rad2deg(lat) == pytest.approx(89.7999805, abs=5e-8)
    # ends are exact, slerp keeps constant angular rate
    n0, n1 = nv.lat_lon2n_E(r(10), r(20)), nv.lat_lon2n_E(r(-30), r(100))
    np.testing.assert_allclose(nv.interpolate(0.0, 0.0, n0, 1.0, n1), n0, atol=1e-16)
    np.testing.assert_allclose(
        nv.interpolate(1.0, 0.0, n0, 1.0, n1, method="slerp"), n1, atol=1e-15
    )
    ts = np.linspace(0, 1, 11)
    ns = nv.interpolate(ts, 0.0, n0, 1.0, n1, method="slerp")
    steps = nv.great_circle_distance(ns[:-1], ns[1:])
    np.testing.assert_allclose(steps, steps[0], rtol=1e-12)
    with pytest.raises(ValueError, match="method"):
        nv.interpolate(0.5, 0.0, n0, 1.0, n1, method="cubic")


def test_example_7_mean_position():
    pts = nv.lat_lon2n_E(r([90, 60, 50]), r([0, 10, -20]))
    n_EM_E = nv.mean_horizontal_position(pts)
    np.testing.assert_allclose(n_EM_E, [0.384117, -0.046602, 0.922107], atol=5e-7)
    np.testing.assert_allclose(
        n_EM_E, ref_nv.unit(pts.T.sum(axis=1, keepdims=True)).ravel(), atol=1e-16
    )


def test_example_8_destination():
    n = nv.destination(nv.lat_lon2n_E(r(80), r(-90)), r(200), 1000.0, R_MEAN)
    lat, lon = nv.n_E2lat_lon(n)
    assert_deg(lat, 79.99154867, 5e-9)
    assert_deg(lon, -90.01769837, 5e-9)
    # the distance and azimuth are reproduced
    nA = nv.lat_lon2n_E(r(80), r(-90))
    assert nv.great_circle_distance(nA, n, R_MEAN) == pytest.approx(1000.0, abs=1e-9)


def test_example_9_intersection():
    pts = [nv.lat_lon2n_E(r(a), r(b)) for a, b in [(10, 20), (30, 40), (50, 60), (70, 80)]]
    lat, lon = nv.n_E2lat_lon(nv.intersection(*pts))
    assert_deg(lat, 40.31864307, 5e-9)
    assert_deg(lon, 55.90186788, 5e-9)


def test_example_10_cross_track():
    a1, a2, b = (nv.lat_lon2n_E(r(a), r(c)) for a, c in [(0, 0), (10, 0), (1, 0.1)])
    assert nv.cross_track_distance(a1, a2, b, R_MEAN) == pytest.approx(11117.79911015, abs=1e-7)
    assert nv.cross_track_distance(a1, a2, b, R_MEAN, method="euclidean") == pytest.approx(
        11117.79346741, abs=1e-7
    )
    # B is right of the northbound path, so positive; swapping the direction flips the sign
    assert nv.cross_track_distance(a2, a1, b) < 0
    c = nv.closest_point_on_great_circle(a1, a2, b)
    # C lies on the path, and CB is perpendicular to it
    assert abs(np.dot(np.cross(a1, a2), c)) < 1e-16
    assert nv.great_circle_distance(c, b, R_MEAN) == pytest.approx(11117.79911015, abs=1e-7)


# ---------------------------------------------------------------------------------------------
# ECEF ↔ geodetic: independent implementations on a dense grid, extreme heights, the polar axis


def test_geodetic_to_ecef_against_pymap3d_dense_grid():
    lat, lon, h = np.meshgrid(
        np.linspace(-90, 90, 73),
        np.linspace(-180, 180, 73),
        [-11e3, 0.0, 5e3, 1e6, 1e7],
        indexing="ij",
    )
    p = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(r(lat), r(lon)), -h)
    x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
    np.testing.assert_allclose(p, np.stack([x, y, z], axis=-1), rtol=0, atol=1e-8)


def test_ecef_to_geodetic_against_pymap3d_and_nvector():
    rng = np.random.default_rng(42)
    n_pts = 20000
    lat = rng.uniform(-90, 90, n_pts)
    lon = rng.uniform(-180, 180, n_pts)
    h = np.concatenate([rng.uniform(-11e3, 10e3, n_pts // 2), 10 ** rng.uniform(4, 7, n_pts // 2)])
    x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
    p = np.stack([x, y, z], axis=-1)
    n, depth = nv.p_EB_E2n_EB_E(p)
    lat2, lon2 = nv.n_E2lat_lon(n)
    # compare as positions: the point at the recovered (lat, lon, h) must be the input point
    p_back = np.stack(pymap3d.geodetic2ecef(np.rad2deg(lat2), np.rad2deg(lon2), -depth), axis=-1)
    assert np.max(np.linalg.norm(p_back - p, axis=-1)) < 1e-8
    assert np.max(np.abs(-depth - h)) < 1e-8
    # the nvector package (same method family, separate code)
    n_ref, z_ref = ref_nv.p_EB_E2n_EB_E(p.T, a=WGS84.a, f=WGS84.f, R_Ee=R_EE_REF)
    np.testing.assert_allclose(depth, z_ref.ravel(), atol=1e-8)
    np.testing.assert_allclose(n, n_ref.T, atol=1e-15)
    # pymap3d's own inverse (a different algorithm) agrees in height
    _, _, h_pm = pymap3d.ecef2geodetic(x, y, z)
    np.testing.assert_allclose(-depth, h_pm, atol=1e-6)


@pytest.mark.parametrize("height", [-11e3, -1.0, 0.0, 1.0, 1e4, 1e5, 1e6, 1e7])
def test_round_trip_all_heights_including_poles(height):
    lat = r(np.array([-90.0, -89.999999, -45.0, 0.0, 1e-9, 33.3, 89.9999999999, 90.0]))
    lon = r(np.array([0.0, 180.0, -179.999999, 0.0, 179.9999999, -180.0, 45.0, 123.0]))
    n = nv.lat_lon2n_E(lat, lon)
    p = nv.n_EB_E2p_EB_E(n, -height)
    n2, z2 = nv.p_EB_E2n_EB_E(p)
    p2 = nv.n_EB_E2p_EB_E(n2, z2)
    assert np.max(np.linalg.norm(p2 - p, axis=-1)) < 1e-8
    np.testing.assert_allclose(-z2, height, atol=1e-8)


def test_exactly_on_polar_axis_and_near_it():
    for zc in (WGS84.b + 100.0, -(WGS84.b - 11e3), 1e7):
        n, depth = nv.p_EB_E2n_EB_E(np.array([0.0, 0.0, zc]))
        np.testing.assert_allclose(n, [0, 0, np.sign(zc)], atol=0)
        assert -depth == pytest.approx(abs(zc) - WGS84.b, abs=1e-8)
    # a micrometre off the axis
    n, depth = nv.p_EB_E2n_EB_E(np.array([1e-6, 0.0, WGS84.b]))
    assert abs(depth) < 1e-8
    assert np.all(np.isfinite(n))


def test_alternative_axes_R_Ee():
    # Gade's x-to-North-Pole axes: the North Pole is [1, 0, 0]
    np.testing.assert_allclose(
        nv.lat_lon2n_E(r(90), 0.0, R_Ee=nv.R_EE_X_NORTH), [1, 0, 0], atol=1e-16
    )
    lat, lon = r(40.0), r(-75.0)
    n_x = nv.lat_lon2n_E(lat, lon, R_Ee=nv.R_EE_X_NORTH)
    np.testing.assert_allclose(
        n_x, ref_nv.lat_lon2n_E(lat, lon, R_Ee=ref_nv.E_rotation("E")).ravel(), atol=1e-16
    )
    np.testing.assert_allclose(nv.n_E2lat_lon(n_x, R_Ee=nv.R_EE_X_NORTH), (lat, lon), atol=1e-15)
    p_x = nv.n_EB_E2p_EB_E(n_x, 100.0, R_Ee=nv.R_EE_X_NORTH)
    n_back, z_back = nv.p_EB_E2n_EB_E(p_x, R_Ee=nv.R_EE_X_NORTH)
    np.testing.assert_allclose(n_back, n_x, atol=1e-15)
    assert z_back == pytest.approx(100.0, abs=1e-8)
    # R_EN in other axes is the same frame: R_EN' = R_Ee @ R_eN
    R_EN_x = nv.n_E2R_EN(n_x, R_Ee=nv.R_EE_X_NORTH)
    np.testing.assert_allclose(
        R_EN_x, nv.R_EE_X_NORTH @ nv.n_E2R_EN(nv.lat_lon2n_E(lat, lon)), atol=1e-15
    )


# ---------------------------------------------------------------------------------------------
# R_EN, R_EL


def test_R_EN_against_lat_lon_closed_form_and_reference():
    lat, lon = np.meshgrid(r(np.linspace(-89.5, 89.5, 30)), r(np.linspace(-180, 180, 31)))
    n = nv.lat_lon2n_E(lat, lon)
    R_EN = nv.n_E2R_EN(n)
    # closed form: R_EN = Rz(lon) Ry(−lat − 90°)
    from navlab.rotations import rot_y, rot_z

    np.testing.assert_allclose(R_EN, rot_z(lon) @ rot_y(-lat - np.pi / 2), atol=1e-15)
    np.testing.assert_allclose(nv.R_EN2n_E(R_EN), n, atol=1e-16)
    ref = ref_nv.n_E2R_EN(n[3, 4][:, None], R_Ee=R_EE_REF)
    np.testing.assert_allclose(R_EN[3, 4], np.squeeze(ref), atol=1e-15)


def test_R_EN_at_the_poles_is_the_limit_along_lon_0():
    for lat in (90.0, -90.0):
        R = nv.n_E2R_EN(nv.lat_lon2n_E(r(lat), 0.0))
        R_lim = nv.n_E2R_EN(nv.lat_lon2n_E(r(lat - np.sign(lat) * 1e-7), 0.0))
        np.testing.assert_allclose(R, R_lim, atol=1e-8)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)


def test_R_EL_wander_azimuth():
    n = nv.lat_lon2n_E(r(60.0), r(10.0))
    wa = r(30.0)
    R_EL = nv.n_E_and_wa2R_EL(n, wa)
    R_EN = nv.n_E2R_EN(n)
    R_NL = R_EN.T @ R_EL
    # L is level, and its x-axis points at azimuth wa (towards east)
    np.testing.assert_allclose(R_NL[:, 0], [np.cos(wa), np.sin(wa), 0.0], atol=1e-15)
    np.testing.assert_allclose(nv.R_EL2n_E(R_EL), n, atol=1e-16)
    # the yaw in L is the yaw in N minus the wander azimuth
    R_NB = zyx2R(r(100.0), r(5.0), r(-3.0))
    z_L, _, _ = R2zyx(R_NL.T @ R_NB)
    assert np.rad2deg(z_L) == pytest.approx(70.0, abs=1e-12)
    # same as Gade's closed form R_EL = R_Ee^T xyz2R(lon, −lat, wa) in x-to-North axes
    ref = ref_nv.n_E_and_wa2R_EL(n[:, None], wa, R_Ee=R_EE_REF)
    np.testing.assert_allclose(R_EL, np.squeeze(ref), atol=1e-15)


# ---------------------------------------------------------------------------------------------
# hard cases for the spherical examples


def test_distances_tiny_and_antipodal():
    nA = nv.lat_lon2n_E(r(45.0), r(179.9999))
    # 1 µm east, across nothing but rounding: compare with the local flat-Earth distance
    nB = nv.destination(nA, r(90.0), 1e-6)
    assert nv.great_circle_distance(nA, nB) == pytest.approx(1e-6, rel=1e-6)
    # antipodes: exactly π R, no NaN (acos would lose everything here)
    nC = -nA
    assert nv.great_circle_distance(nA, nC) == pytest.approx(np.pi * 6371e3, rel=1e-15)
    nD = nv.unit(-nA + 1e-9 * nv.n_E2R_EN(nA)[:, 1])
    assert nv.great_circle_distance(nA, nD) == pytest.approx(
        np.pi * 6371e3 - 1e-9 * 6371e3, rel=1e-14
    )


def test_delta_across_the_date_line_and_over_the_pole():
    # 1 km east across ±180°
    nA = nv.lat_lon2n_E(0.0, r(179.99))
    nB = nv.destination(nA, r(90.0), 2000.0, radius=WGS84.a)
    _, lon = nv.n_E2lat_lon(nB)
    assert lon < 0  # crossed the date line
    p_AB_N, az = nv.delta(nA, nB)
    assert np.rad2deg(az) == pytest.approx(90.0, abs=1e-3)
    assert p_AB_N[1] == pytest.approx(2000.0, rel=1e-5)
    # from the North Pole the N frame follows lon 0: a point at lon 0 is to the south (−x)
    nP = nv.lat_lon2n_E(r(90.0), 0.0)
    p, az = nv.delta(nP, nv.lat_lon2n_E(r(89.0), 0.0))
    assert p[0] < 0 and abs(p[1]) < 1e-6


def test_destination_and_cross_track_vectorised():
    rng = np.random.default_rng(5)
    nA = nv.unit(rng.normal(size=(500, 3)))
    az = rng.uniform(-np.pi, np.pi, 500)
    s = rng.uniform(1.0, 5e6, 500)
    nB = nv.destination(nA, az, s)
    np.testing.assert_allclose(nv.great_circle_distance(nA, nB), s, rtol=1e-10, atol=1e-7)
    # the initial azimuth is reproduced by delta on the sphere (short distances: local plane)
    nB_short = nv.destination(nA, az, 10.0)
    _, az2 = nv.delta(nA, nB_short, a=6371e3, f=0.0)
    np.testing.assert_allclose(np.angle(np.exp(1j * (az2 - az))), 0.0, atol=1e-6)
    # the start of a path is on its own great circle: zero cross-track
    xt = nv.cross_track_distance(nA, nB, nv.interpolate(0.3, 0.0, nA, 1.0, nB, method="slerp"))
    np.testing.assert_allclose(xt, 0.0, atol=1e-6)


def test_intersection_returns_the_nearer_of_the_antipodal_pair():
    pts = [nv.lat_lon2n_E(r(a), r(b)) for a, b in [(-10, -170), (10, 170), (10, -170), (-10, 170)]]
    lat, lon = nv.n_E2lat_lon(nv.intersection(*pts))
    assert abs(np.rad2deg(lat)) < 1e-12 and abs(abs(np.rad2deg(lon)) - 180.0) < 1e-12


# ---------------------------------------------------------------------------------------------
# property-based round trips

lat_s = st.floats(-90, 90, allow_nan=False)
lon_s = st.floats(-180, 180, allow_nan=False)
h_s = st.floats(-11e3, 1e7, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(lat_s, lon_s, h_s)
def test_property_ecef_round_trip(lat_deg, lon_deg, h):
    n = nv.lat_lon2n_E(r(lat_deg), r(lon_deg))
    p = nv.n_EB_E2p_EB_E(n, -h)
    n2, z2 = nv.p_EB_E2n_EB_E(p)
    assert np.linalg.norm(nv.n_EB_E2p_EB_E(n2, z2) - p) < 1e-8
    assert abs(-z2 - h) < 1e-8


@settings(max_examples=300, deadline=None)
@given(lat_s, lon_s)
def test_property_lat_lon_round_trip_and_frame_rules(lat_deg, lon_deg):
    n = nv.lat_lon2n_E(r(lat_deg), r(lon_deg))
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-15)
    R_EN = nv.n_E2R_EN(n)
    np.testing.assert_allclose(R_EN @ R_EN.T, np.eye(3), atol=1e-14)  # R_EN @ R_NE = I
    assert np.linalg.det(R_EN) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(nv.R_EN2n_E(R_EN), n, atol=1e-15)
    lat, lon = nv.n_E2lat_lon(n)
    if abs(lat_deg) < 90 - 1e-6:
        assert np.rad2deg(lat) == pytest.approx(lat_deg, abs=1e-12)
        d_lon = (np.rad2deg(lon) - lon_deg + 180.0) % 360.0 - 180.0
        assert abs(d_lon) < 1e-9


@settings(max_examples=200, deadline=None)
@given(lat_s, lon_s, st.floats(-1e5, 1e5), st.floats(-1e5, 1e5), st.floats(-1e4, 1e4))
def test_property_delta_inverse(lat_deg, lon_deg, dn, de, dd):
    # A plus p_AB_N gives B, and delta(A, B) recovers p_AB_N (closest-frame cancellation R_NE R_EN)
    nA = nv.lat_lon2n_E(r(lat_deg), r(lon_deg))
    p_AB_N = np.array([dn, de, dd])
    p_AB_E = nv.n_E2R_EN(nA) @ p_AB_N
    nB, zB = nv.n_EA_E_and_p_AB_E2n_EB_E(nA, p_AB_E, 100.0)
    np.testing.assert_allclose(nv.delta(nA, nB, 100.0, zB).p_AB_N, p_AB_N, atol=2e-8)


def test_spherical_examples_against_the_nvector_package_full_precision():
    """Examples 5, 8, 9, 10 on random arrays: agreement with an independent implementation."""
    rng = np.random.default_rng(11)
    m = 200
    nA = nv.unit(rng.normal(size=(m, 3)))
    nB = nv.unit(rng.normal(size=(m, 3)))
    nC = nv.unit(rng.normal(size=(m, 3)))
    nD = nv.unit(rng.normal(size=(m, 3)))
    az, s = rng.uniform(-np.pi, np.pi, m), rng.uniform(1.0, 1e7, m)

    def deg_close(n1, n2):
        # compare as positions in degrees of arc
        assert np.max(np.rad2deg(nv.great_circle_distance(n1, n2, 1.0))) < DEG_TOL

    ref = ref_nv.n_EA_E_distance_and_azimuth2n_EB_E(nA.T, s / R_MEAN, az, R_Ee=R_EE_REF).T
    deg_close(nv.destination(nA, az, s, R_MEAN), ref)
    deg_close(
        nv.intersection(nA, nB, nC, nD),
        _nearer(ref_nv.intersect((nA.T, nB.T), (nC.T, nD.T)).T, nA + nB + nC + nD),
    )
    deg_close(
        nv.closest_point_on_great_circle(nA, nB, nC),
        ref_nv.closest_point_on_great_circle((nA.T, nB.T), nC.T).T,
    )
    np.testing.assert_allclose(
        nv.cross_track_distance(nA, nB, nC, R_MEAN),
        ref_nv.cross_track_distance((nA.T, nB.T), nC.T, radius=R_MEAN).ravel(),
        rtol=1e-12,
        atol=1e-6,
    )
    np.testing.assert_allclose(
        nv.euclidean_distance(nA, nB, R_MEAN),
        ref_nv.euclidean_distance(nA.T, nB.T, R_MEAN).ravel(),
        rtol=1e-14,
    )


def _nearer(n, towards):
    """Of ±n, the one nearer ``towards`` (the convention navlab documents for intersection)."""
    return np.where(np.sum(n * towards, axis=-1, keepdims=True) < 0, -n, n)
