"""KML, GeoJSON and SBET/smrmsg export (navlab.export), on synthetic solutions built directly
from arrays (no filter run). Also holds the synthetic world used by tests/test_report.py."""

from __future__ import annotations

import json
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from navlab import nvector as nv
from navlab.earth import OMEGA_IE
from navlab.export import (
    SBET_DTYPE,
    SBET_FIELDS,
    SMRMSG_FIELDS,
    geojson_dict,
    point_track,
    read_sbet,
    read_smrmsg,
    sbet_records,
    sbet_to_navigation,
    write_geojson,
    write_kml,
    write_sbet,
    write_smrmsg,
)
from navlab.processing.result import Result, Solution
from navlab.rotations import R2zyx, rot_z, zyx2R

LAT0, LON0, H0 = np.deg2rad(59.9), np.deg2rad(10.7), 120.0
RADIUS, SPEED = 200.0, 10.0
OMEGA = SPEED / RADIUS  # turn rate [rad/s]


def circle_truth(t):
    """Closed-form truth: a level circle (radius RADIUS about a centre east of the start,
    clockwise seen from above) at constant height; yaw = course. Returns n_EB_E, z_EB,
    v_EB_N, R_NB, p_EB_E, yaw."""
    t = np.asarray(t, dtype=float)
    n0 = nv.lat_lon2n_E(LAT0, LON0)
    R_EN0 = nv.n_E2R_EN(n0)
    p0 = nv.n_EB_E2p_EB_E(n0, -H0)
    a = OMEGA * t
    p_N = np.column_stack([RADIUS * np.sin(a), RADIUS * (1 - np.cos(a)), np.zeros_like(a)])
    p_E = p0 + p_N @ R_EN0.T
    n, z = nv.p_EB_E2n_EB_E(p_E)
    z = np.reshape(z, -1)
    v0 = np.column_stack([SPEED * np.cos(a), SPEED * np.sin(a), np.zeros_like(a)])
    # velocity in the local N frame of each point (rotate from N0 through E)
    R_EN = nv.n_E2R_EN(n)
    v_N = np.einsum("kji,kj->ki", R_EN, v0 @ R_EN0.T)
    yaw = np.arctan2(v_N[:, 1], v_N[:, 0])
    R_NB = zyx2R(yaw, np.zeros_like(a), np.zeros_like(a))
    return {"n_EB_E": n, "z_EB": z, "v_EB_N": v_N, "R_NB": R_NB, "p_EB_E": p_E, "yaw": yaw}


def omega_IB_B_of(tr):
    """ω_IB_B of the circle truth: turn rate about body z plus Earth rate."""
    R_EB = nv.n_E2R_EN(tr["n_EB_E"]) @ tr["R_NB"]
    w_ie = np.einsum("kji,j->ki", R_EB, np.array([0.0, 0.0, OMEGA_IE]))
    return w_ie + np.array([0.0, 0.0, OMEGA])


def solution_from_truth(t, dp_N=None, dv_N=None, drpy=None, sig=(1.0, 0.1, 0.01), sensors=None,
                        sigma_sensors=None) -> Solution:
    """A Solution = closed-form truth at ``t`` plus the given errors (estimate − truth): position
    error dp_N (M,3) in the true NED frame, velocity error, roll/pitch/yaw error [rad]."""
    tr = circle_truth(t)
    M = len(t)
    p = tr["p_EB_E"]
    if dp_N is not None:
        p = p + np.einsum("kij,kj->ki", nv.n_E2R_EN(tr["n_EB_E"]), dp_N)
    n, z = nv.p_EB_E2n_EB_E(p)
    z = np.reshape(z, -1)
    lat, lon = nv.n_E2lat_lon(n)
    v = tr["v_EB_N"] + (0 if dv_N is None else dv_N)
    rpy = np.column_stack([np.zeros(M), np.zeros(M), tr["yaw"]])
    if drpy is not None:
        rpy = rpy + drpy
    ones = np.ones((M, 3))
    return Solution(np.asarray(t, dtype=float), n, z, lat, lon, -z, v, rpy[:, 0], rpy[:, 1],
                    rpy[:, 2], omega_IB_B_of(tr), sig[0] * ones, sig[1] * ones,
                    sig[2] * ones, sensors or {}, sigma_sensors or {})


@pytest.fixture(scope="module")
def sol():
    t = np.arange(0.0, 60.0, 0.5)
    rng = np.random.default_rng(3)
    return solution_from_truth(t, dp_N=rng.normal(0, 1.0, (t.size, 3)))


# ----------------------------------------------------------------------------------- KML


def test_kml_parses_and_matches_solution(sol, tmp_path):
    path = write_kml(sol, tmp_path / "track.kml", name="run <1>", placemark_every=10.0)
    root = ET.parse(path).getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    ls = root.findall(".//k:LineString", ns)
    assert len(ls) == 1
    assert ls[0].find("k:altitudeMode", ns).text == "absolute"
    rows = [list(map(float, c.split(","))) for c in ls[0].find("k:coordinates", ns).text.split()]
    c = np.array(rows)
    assert c.shape == (sol.t.size, 3)
    np.testing.assert_allclose(c[:, 0], np.rad2deg(sol.lon), atol=2e-9)
    np.testing.assert_allclose(c[:, 1], np.rad2deg(sol.lat), atol=2e-9)
    np.testing.assert_allclose(c[:, 2], sol.height, atol=1e-3)
    points = root.findall(".//k:Folder/k:Placemark", ns)
    # marks at 0, 10, …, 50 s and the last sample (59.5 s)
    assert [p.find("k:name", ns).text for p in points] == [
        "0.0 s", "10.0 s", "20.0 s", "30.0 s", "40.0 s", "50.0 s", "59.5 s"]
    assert root.find(".//k:Document/k:name", ns).text == "run <1>"


def test_kml_lever_arm_point(sol, tmp_path):
    lev = np.array([2.0, -1.0, -3.0])
    path = write_kml(sol, tmp_path / "ant.kml", p_BS_B=lev)
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    text = ET.parse(path).getroot().find(".//k:coordinates", ns).text
    c = np.array([list(map(float, r.split(","))) for r in text.split()])
    n_S = nv.lat_lon2n_E(np.deg2rad(c[:, 1]), np.deg2rad(c[:, 0]))
    # independent: the point seen from the body origin in N is R_NB p_BS_B
    d = nv.delta(sol.n_EB_E, n_S, sol.z_EB, -c[:, 2]).p_AB_N
    np.testing.assert_allclose(d, sol.R_NB @ lev, atol=2e-3)


# ------------------------------------------------------------------------------- GeoJSON


def test_geojson_parses_and_matches_solution(sol, tmp_path):
    path = write_geojson(sol, tmp_path / "track.geojson", placemark_every=20.0,
                         properties={"run": "x"})
    obj = json.loads(path.read_text())
    assert obj["type"] == "FeatureCollection"
    line = obj["features"][0]
    assert line["geometry"]["type"] == "LineString"
    c = np.array(line["geometry"]["coordinates"])
    np.testing.assert_allclose(c[:, 0], np.rad2deg(sol.lon), atol=1e-9)
    np.testing.assert_allclose(c[:, 1], np.rad2deg(sol.lat), atol=1e-9)
    np.testing.assert_allclose(c[:, 2], sol.height, atol=1e-4)
    p = line["properties"]
    assert p["run"] == "x" and p["samples"] == sol.t.size
    np.testing.assert_allclose(p["t_s"], sol.t)
    np.testing.assert_allclose(p["sigma_p_EB_N_m"], sol.sigma_p_EB_N, atol=1e-4)
    pts = [f for f in obj["features"][1:] if f["geometry"]["type"] == "Point"]
    assert [f["properties"]["t_s"] for f in pts] == [0.0, 20.0, 40.0, 59.5]


def test_point_velocity_against_finite_differences():
    """Lever-arm velocity v_ES_N vs central differences of the point's position."""
    t = np.arange(0.0, 20.0, 0.01)
    s = solution_from_truth(t)
    lev = np.array([3.0, 1.5, -2.0])
    tr = point_track(s, lev)
    n_S = nv.lat_lon2n_E(tr.lat, tr.lon)
    ned = nv.delta(n_S[0], n_S, -tr.height[0], -tr.height).p_AB_N
    # differences in the N frame of the first point; rotate to each point's N (tiny angles)
    R = nv.n_E2R_EN(n_S[0]).T @ nv.n_E2R_EN(n_S)
    fd = np.gradient(ned, t, axis=0)
    fd_local = np.einsum("kji,kj->ki", R, fd)
    np.testing.assert_allclose(tr.v_ES_N[1:-1], fd_local[1:-1], atol=2e-4)
    body = point_track(s, None)
    assert np.all(body.lat == s.lat)


def test_bad_solution_errors_name_file_and_row(sol, tmp_path):
    bad = Solution(**{**sol.__dict__, "height": sol.height.copy()})
    bad.height[7] = np.nan
    with pytest.raises(ValueError, match=r"bad\.kml: kml: height is not finite at row 7"):
        write_kml(bad, tmp_path / "bad.kml")
    with pytest.raises(ValueError, match=r"bad\.json.*row 7"):
        write_geojson(bad, tmp_path / "bad.json")
    with pytest.raises(ValueError, match=r"bad\.sbet.*row 7"):
        write_sbet(bad, tmp_path / "bad.sbet")
    with pytest.raises(ValueError, match="lever arm"):
        geojson_dict(sol, p_BS_B=[1.0, 2.0])
    with pytest.raises(ValueError, match="placemark_every"):
        write_kml(sol, tmp_path / "x.kml", placemark_every=0.0)
    assert not (tmp_path / "bad.kml").exists()
    with pytest.raises(OSError, match="nodir"):
        write_kml(sol, tmp_path / "nodir" / "x.kml")


# ---------------------------------------------------------------------------------- SBET


def test_sbet_layout_and_round_trip(sol, tmp_path):
    path = write_sbet(sol, tmp_path / "sbet_run.out", time_offset=345600.0)
    raw = path.read_bytes()
    assert len(raw) == 136 * sol.t.size
    assert SBET_DTYPE.itemsize == 136 and len(SBET_FIELDS) == 17
    # independent decoding: plain little-endian doubles, 17 per record, documented order
    cols = np.frombuffer(raw, dtype="<f8").reshape(-1, 17)
    first = struct.unpack("<17d", raw[:136])
    np.testing.assert_array_equal(cols[0], first)
    np.testing.assert_array_equal(cols[:, 0], sol.t + 345600.0)
    np.testing.assert_array_equal(cols[:, 1], sol.lat)
    np.testing.assert_array_equal(cols[:, 2], sol.lon)
    np.testing.assert_allclose(cols[:, 3], sol.height, atol=1e-9)
    np.testing.assert_array_equal(cols[:, 4:7], sol.v_EB_N)
    np.testing.assert_array_equal(cols[:, 7], sol.roll)
    np.testing.assert_array_equal(cols[:, 8], sol.pitch)
    np.testing.assert_array_equal(cols[:, 9], sol.yaw)
    np.testing.assert_array_equal(cols[:, 10], 0.0)
    np.testing.assert_array_equal(cols[:, 14:17], sol.omega_IB_B)
    rec = read_sbet(path)
    for i, k in enumerate(SBET_FIELDS):
        np.testing.assert_array_equal(rec[k], cols[:, i])
    nav = sbet_to_navigation(rec)
    np.testing.assert_allclose(nav["v_EB_N"], sol.v_EB_N, atol=1e-12)
    np.testing.assert_allclose(nav["R_NB"], sol.R_NB, atol=1e-12)


def test_sbet_body_acceleration_is_centripetal():
    """On the circle the kinematic acceleration in B is v²/R to the right (+y)."""
    t = np.arange(0.0, 30.0, 0.05)
    rec = sbet_records(solution_from_truth(t))
    a = np.column_stack([rec["x_body_accel"], rec["y_body_accel"], rec["z_body_accel"]])
    expected = np.broadcast_to([0.0, SPEED**2 / RADIUS, 0.0], a[1:-1].shape)
    np.testing.assert_allclose(a[1:-1], expected, atol=2e-3)


def test_sbet_wander_angle_read_convention():
    """true heading = platform_heading − wander angle (Applanix): a record with α ≠ 0."""
    rng = np.random.default_rng(5)
    n = 50
    yaw, pitch, roll = rng.uniform(-3, 3, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n)
    alpha = rng.uniform(-3, 3, n)
    v_N = rng.normal(0, 5, (n, 3))
    rec = np.zeros(n, dtype=SBET_DTYPE)
    R_LN = rot_z(alpha)  # L's x axis at azimuth −α: R_NL = Rz(−α)
    R_LB = R_LN @ zyx2R(yaw, pitch, roll)
    h, p, r = R2zyx(R_LB)
    rec["platform_heading"], rec["pitch"], rec["roll"], rec["wander_angle"] = h, p, r, alpha
    v_L = np.einsum("kij,kj->ki", R_LN, v_N)
    rec["x_velocity"], rec["y_velocity"], rec["z_velocity"] = v_L.T
    nav = sbet_to_navigation(rec)
    d = np.mod(nav["yaw"] - yaw + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    # the stated formula, exact for a level attitude: heading = platform_heading − α
    flat = np.zeros(n, dtype=SBET_DTYPE)
    flat["platform_heading"], flat["wander_angle"] = yaw + alpha, alpha
    d = np.mod(sbet_to_navigation(flat)["yaw"] - yaw + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    np.testing.assert_allclose(nav["v_EB_N"], v_N, atol=1e-9)


def test_smrmsg_round_trip_units(sol, tmp_path):
    arcmin = np.pi / 180 / 60
    s = Solution(**{**sol.__dict__, "sigma_rpy": np.full((sol.t.size, 3), 2.0 * arcmin)})
    path = write_smrmsg(s, tmp_path / "smrmsg_run.out")
    raw = path.read_bytes()
    assert len(raw) == 80 * s.t.size and len(SMRMSG_FIELDS) == 10
    cols = np.frombuffer(raw, dtype="<f8").reshape(-1, 10)
    np.testing.assert_array_equal(cols[:, 0], s.t)
    np.testing.assert_array_equal(cols[:, 1:4], s.sigma_p_EB_N)
    np.testing.assert_array_equal(cols[:, 4:7], s.sigma_v_EB_N)
    np.testing.assert_allclose(cols[:, 7:10], 2.0, rtol=1e-12)
    rec = read_smrmsg(path)
    np.testing.assert_array_equal(rec["heading_rms"], cols[:, 9])


def test_sbet_read_errors_name_file(tmp_path):
    p = tmp_path / "short.out"
    p.write_bytes(b"\0" * 100)
    with pytest.raises(ValueError, match=r"short\.out: not an SBET file: size 100"):
        read_sbet(p)
    with pytest.raises(OSError, match=r"missing\.out"):
        read_sbet(tmp_path / "missing.out")
    q = tmp_path / "nan.out"
    q.write_bytes(np.full(17 * 2, np.nan).astype("<f8").tobytes())
    with pytest.raises(ValueError, match=r"nan\.out: SBET record 0"):
        read_sbet(q)


def test_result_objects_export(sol, tmp_path):
    """Exporters accept the Solution inside a Result (filter or smoother)."""
    res = Result(sol, sol)
    write_sbet(res.solution("smoother"), tmp_path / "s.out")
    assert read_sbet(tmp_path / "s.out").size == sol.t.size
