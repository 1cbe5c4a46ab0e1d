"""Importers (navlab.io): generic text with a column map, KF-GINS, drive_0708, RTKLIB .pos.

References are independent: pymap3d for geodetic → ECEF, the textbook ENU rotation matrix for
covariance rotation, closed-form integrals for rate → increment rules, and the numbers in
drive_0708/README.md for the real files.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pydantic import ValidationError

from navlab.io import (
    ParseError,
    TextFormat,
    get_format,
    read_kf_gins_gnss,
    read_kf_gins_imu,
    read_pos,
    read_text,
)
from navlab.io.gpstime import date2week_day, datetime2week_sow
from navlab.io.nmea import read_nmea
from navlab.io.rtklib import signed_square
from navlab.io.timetag import read_counter_imu, read_timetag

DATA = Path(__file__).parent / "data"
SHARED = (Path(__file__).parents[2] / ".." / "shared" / "data" / "drive_0708").resolve()
if not SHARED.is_dir():  # the checkout may be one level deeper than expected
    SHARED = (Path(__file__).parents[1] / ".." / "shared" / "data" / "drive_0708").resolve()
needs_drive = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"real recording not found at {SHARED} (../shared/data absent)")


def R_ENU_E(lat: float, lon: float) -> np.ndarray:
    """Rows: east, north, up unit vectors in E (textbook formula, independent of navlab)."""
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def R_NED_E(lat: float, lon: float) -> np.ndarray:
    e, n, u = R_ENU_E(lat, lon)
    return np.array([n, e, -u])  # rows: north, east, down in E  (= R_EN.T)


# ----------------------------------------------------------------------------- GPS time


def test_gps_week_and_sow_of_known_dates():
    assert date2week_day(1980, 1, 6) == (0, 0)
    # README: 2025-07-08 is GPS week 2374; 19:34:21.854 GPST is sow 243261.854 (Tuesday)
    w, sow = datetime2week_sow(2025, 7, 8, 19, 34, 21.854)
    assert w == 2374 and sow == pytest.approx(2 * 86400 + 19 * 3600 + 34 * 60 + 21.854)
    with pytest.raises(ValueError, match="before the GPS epoch"):
        date2week_day(1979, 12, 31)


# ----------------------------------------------------------------------------- KF-GINS


def test_kf_gins_imu_increments():
    r = read_kf_gins_imu(DATA / "kfgins_imu.txt")
    s = r["imu"]
    assert s.kind == "imu" and s.n == 4
    np.testing.assert_allclose(s.t, 456300.0 + 0.005 * np.arange(4))
    np.testing.assert_allclose(s.fields["dt"], 0.005)
    assert s.params["dt0_assumed"] is True
    np.testing.assert_allclose(s.fields["dtheta"][2], [1.2e-5, -2.2e-5, 3.2e-5])
    np.testing.assert_allclose(s.fields["dv"][3], [0.013, -0.023, -0.0980665])
    assert s.frames["dtheta"] == "S" and s.units["dv"] == "m/s"
    assert list(r.lines) == [2, 3, 4, 5]


def test_kf_gins_gnss_position_and_covariance_against_pymap3d():
    s = read_kf_gins_gnss(DATA / "kfgins_gnss.txt")["gnss"]
    raw = np.loadtxt(DATA / "kfgins_gnss.txt")
    x, y, z = pymap3d.geodetic2ecef(raw[:, 1], raw[:, 2], raw[:, 3])
    np.testing.assert_allclose(s.fields["p_ES_E"], np.c_[x, y, z], atol=1e-6, rtol=0)
    for k in range(3):
        R = R_NED_E(math.radians(raw[k, 1]), math.radians(raw[k, 2]))
        C_ned = R @ s.cov[k] @ R.T
        np.testing.assert_allclose(C_ned, np.diag(raw[k, 4:7] ** 2), atol=1e-15)


# ----------------------------------------------------------------------------- generic text


def _imu_csv(tmp_path: Path, t: np.ndarray, w: np.ndarray, f: np.ndarray) -> Path:
    """Rates in deg/s and g, columns in the order: time, gz, gx, gy, az, ax, ay (scrambled)."""
    p = tmp_path / "rates.csv"
    rows = np.c_[t, np.degrees(w[:, 2]), np.degrees(w[:, 0]), -np.degrees(w[:, 1]),
                 f[:, 2] / 9.80665, f[:, 0] / 9.80665, f[:, 1] / 9.80665]
    header = "time_ms;gz;gx;minus_gy;az;ax;ay\n"
    p.write_text(header + "\n".join(";".join(f"{v:.17g}" for v in r) for r in rows) + "\n")
    return p


def _rate_fmt(rule: str, *, t_unit: str = "s") -> dict:
    return {
        "name": "imu", "kind": "imu", "delimiter": ";", "header_rows": 1, "names_row": 0,
        "time": {"column": "time_ms", "unit": t_unit},
        "fields": {
            "omega_IS_S": {"columns": ["gx", 4, "gz"], "unit": "deg/s", "signs": [1, -1, 1]},
            "f_IS_S": {"columns": [6, 7, 5], "unit": "g"},
        },
        "imu_rule": rule,
    }


@pytest.mark.parametrize("rule", ["rectangular", "trapezoid"])
def test_rates_to_increments_closed_form_with_axis_map_and_units(tmp_path, rule):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.008, 0.012, 200))  # jittery clock
    a, b = np.array([0.1, -0.2, 0.3]), np.array([0.01, 0.02, -0.03])  # ω(t) = a + b t
    fa, fb = np.array([0.5, -1.0, 9.8]), np.array([0.1, 0.0, -0.2])
    w, f = a + np.outer(t, b), fa + np.outer(t, fb)
    s = read_text(_imu_csv(tmp_path, t, w, f), _rate_fmt(rule))["imu"]
    assert s.n == t.size - 1 and s.params["t_start"] == pytest.approx(t[0])
    np.testing.assert_allclose(s.t, t[1:])
    dt = np.diff(t)
    np.testing.assert_allclose(s.fields["dt"], dt, rtol=1e-12)
    if rule == "trapezoid":  # exact for a linear rate: ∫ω dt
        exact = a * dt[:, None] + b * 0.5 * (t[1:] ** 2 - t[:-1] ** 2)[:, None]
        exact_f = fa * dt[:, None] + fb * 0.5 * (t[1:] ** 2 - t[:-1] ** 2)[:, None]
    else:  # the sample at the end of the interval times its length
        exact, exact_f = w[1:] * dt[:, None], f[1:] * dt[:, None]
    np.testing.assert_allclose(s.fields["dtheta"], exact, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(s.fields["dv"], exact_f, rtol=1e-9, atol=1e-15)


def test_rate_rules_against_the_exact_integral_of_a_turn():
    """ω(t) = A sin(2π f t) at 100 Hz (f = 1 Hz, A = 50 °/s: a tight turn). Against the exact
    ∫ω over (t_{k−1}, t_k]: the trapezoid's error is ≤ A Ω² dt³/12 (Ω = 2πf); the rectangular
    rule is off by ≈ ω̇ dt²/2 (first order) and equals instead the exact integral over the
    interval shifted by +dt/2 to second order, i.e. it delays the whole IMU by dt/2."""
    from navlab.sensors.imu import rates2increments

    dt, A, Om = 0.01, np.deg2rad(50.0), 2 * np.pi * 1.0
    t = np.arange(301) * dt + 0.123
    w = A * np.sin(Om * t)[:, None] * np.ones(3)
    f = np.zeros((t.size, 3))

    def exact(a, b):  # ∫_a^b A sin(Ω s) ds
        return (A / Om * (np.cos(Om * a) - np.cos(Om * b)))[:, None] * np.ones(3)

    ex = exact(t[:-1], t[1:])
    tt, dts, d_trap, _ = rates2increments(t, w, f, "trapezoid")
    _, _, d_rect, _ = rates2increments(t, w, f, "rectangular")
    np.testing.assert_allclose(tt, t[1:])
    np.testing.assert_allclose(dts, dt, rtol=1e-9)
    assert np.abs(d_trap - ex).max() <= A * Om**2 * dt**3 / 12 * 1.001
    err_rect = np.abs(d_rect - ex).max()
    assert err_rect == pytest.approx(A * Om * dt**2 / 2, rel=0.02)  # max |ω̇| dt²/2
    assert err_rect > 50 * np.abs(d_trap - ex).max()  # ratio 6/(Ω dt) ≈ 95
    shifted = exact(t[:-1] + dt / 2, t[1:] + dt / 2)
    assert np.abs(d_rect - shifted).max() <= A * Om**2 * dt**3 / 24 * 1.001

def test_time_unit_and_week_column(tmp_path):
    p = tmp_path / "g.txt"
    p.write_text("2374 604799.5 1000 2000 6000\n2375 0.5 1000 2000 6000\n"
                 "2375 1.5 1000 2000 6000\n")  # 43 km above the ellipsoid
    fmt = {"kind": "gnss_position", "name": "ecef", "delimiter": None,
           "time": {"column": 2, "week_column": 1},
           "fields": {"p_ES_E": {"columns": [3, 4, 5], "unit": "km"}}}
    s = read_text(p, fmt)["ecef"]
    np.testing.assert_allclose(s.t, [604799.5, 604800.5, 604801.5])
    assert s.params["gps_week"] == 2374
    np.testing.assert_allclose(s.fields["p_ES_E"][0], [1e6, 2e6, 6e6])


def test_generic_gnss_with_velocity_dvl_depth_heading(tmp_path):
    p = tmp_path / "gnss.csv"
    lat, lon, h = 59.9, 10.7, 50.0
    p.write_text(f"0.0,{lat},{lon},{h},0.1,0.2,0.3,1.0,2.0,-0.5,4,12\n"
                 f"1.0,{lat},{lon},{h},0.1,0.2,0.3,1.0,2.0,-0.5,4,12\n")
    fmt = {"kind": "gnss_position", "name": "gps", "time": {"column": 1},
           "fields": {"lat": {"columns": [2], "unit": "deg"}, "lon": {"columns": [3],
                                                                      "unit": "deg"},
                      "height": {"columns": [4]}, "sigma_p_ES_N": {"columns": [5, 6, 7]},
                      "v_ES_N": {"columns": [8, 9, 10]}, "quality": {"columns": [11]},
                      "n_sats": {"columns": [12]}},
           "p_BS_B": [0.0, -0.05, 0.0]}
    r = read_text(p, fmt)
    g, v = r["gps"], r["gps_velocity"]
    assert v.kind == "gnss_velocity" and list(g.quality) == [4, 4]
    assert g.fields["n_sats"].dtype.kind == "i"
    np.testing.assert_allclose(g.p_BS_B, [0.0, -0.05, 0.0])
    R = R_NED_E(math.radians(lat), math.radians(lon))  # rows N,E,D in E
    np.testing.assert_allclose(R @ v.fields["v_ES_E"][0], [1.0, 2.0, -0.5], atol=1e-12)
    # DVL with a flipped z axis, depth in cm, heading in degrees
    d = tmp_path / "dvl.txt"
    d.write_text("1.0 0.5 0.1 0.2 12.0 150 45\n2.0 0.6 0.1 -0.2 12.5 160 46\n")
    dvl = read_text(d, {"kind": "dvl_bottom_track", "delimiter": None, "time": {"column": 1},
                        "fields": {"v_ES_S": {"columns": [2, 3, 4], "signs": [1, 1, -1]},
                                   "altitude": {"columns": [5]}}})["stream"]
    np.testing.assert_allclose(dvl.fields["v_ES_S"][1], [0.6, 0.1, 0.2])
    dep = read_text(d, {"kind": "depth", "name": "depth", "delimiter": None,
                        "time": {"column": 1},
                        "fields": {"depth": {"columns": [6], "unit": "cm"}}})["depth"]
    np.testing.assert_allclose(dep.fields["depth"], [1.5, 1.6])
    hdg = read_text(d, {"kind": "compass", "name": "hdg", "delimiter": None,
                        "time": {"column": 1},
                        "fields": {"heading": {"columns": [7], "unit": "deg"}}})["hdg"]
    np.testing.assert_allclose(hdg.fields["heading"], np.radians([45.0, 46.0]))


def test_format_validation_names_the_key():
    with pytest.raises(ValidationError, match=r"fields\.f_IS_S: unit 'deg/s'"):
        TextFormat.model_validate({"kind": "imu", "time": {"column": 1}, "fields": {
            "omega_IS_S": {"columns": [2, 3, 4]},
            "f_IS_S": {"columns": [5, 6, 7], "unit": "deg/s"}}})
    with pytest.raises(ValidationError, match="needs 3 column"):
        TextFormat.model_validate({"kind": "dvl_bottom_track", "time": {"column": 1},
                                   "fields": {"v_ES_S": {"columns": [2, 3]}}})
    with pytest.raises(ValidationError, match="needs the fields"):
        TextFormat.model_validate({"kind": "gnss_position", "time": {"column": 1},
                                   "fields": {"lat": {"columns": [2]}}})
    with pytest.raises(ValidationError, match="1-based"):
        TextFormat.model_validate({"kind": "depth", "time": {"column": 0},
                                   "fields": {"depth": {"columns": [0]}}})
    with pytest.raises(KeyError, match="built-in formats"):
        get_format("nope")


def test_yaml_format_file(tmp_path):
    y = tmp_path / "fmt.yaml"
    y.write_text("kind: depth\nname: z\ndelimiter: whitespace\ntime: {column: 1, unit: ms}\n"
                 "fields:\n  depth: {columns: [2], unit: m}\n")
    d = tmp_path / "z.txt"
    d.write_text("1000 1.0\n2000 2.0\n")
    s = read_text(d, y)["z"]
    np.testing.assert_allclose(s.t, [1.0, 2.0])


# ----------------------------------------------------------------------------- malformed files


GOOD = "# t,ax,ay,az,gx,gy,gz\n0.00,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0,0\n0.02,0,0,9.8,0,0,0\n"


@pytest.mark.parametrize(
    ("body", "line", "column", "what"),
    [
        ("0.00,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0,0\n", 4, "t", "duplicates"),
        ("0.00,0,0,9.8,0,0,0\n0.02,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0,0\n", 4, "t", "is before"),
        ("0.00,0,0,9.8,0,0,0\n0.01,0,nan,9.8,0,0,0\n0.02,0,0,9.8,0,0,0\n", 3, "f_IS_S[1]",
         "nan"),
        ("0.00,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0\n0.02,0,0,9.8,0,0,0\n", 3, None,
         "has 6 columns, expected 7"),
        ("0.00,0,0,9.8,0,0,0\n0.01,0,x,9.8,0,0,0\n0.02,0,0,9.8,0,0,0\n", 3, "3", "not a number"),
        ("0.00,0,0,9.8,0,0,0\nnan,0,0,9.8,0,0,0\n0.02,0,0,9.8,0,0,0\n", 3, "t", "finite"),
    ],
    ids=["duplicate", "backwards", "nan", "column_count", "not_a_number", "nan_time"],
)
def test_malformed_files_name_file_line_and_column(tmp_path, body, line, column, what):
    p = tmp_path / "bad_imu.csv"
    p.write_text("# t,ax,ay,az,gx,gy,gz\n" + body)
    with pytest.raises(ParseError) as ei:
        read_text(p, "drive_0708_imu")
    e = ei.value
    msg = str(e)
    assert "bad_imu.csv" in msg and f"line {line}" in msg and what in msg, msg
    assert e.line == line
    if column is not None:
        assert column in e.column, msg


def test_missing_column_is_named(tmp_path):
    p = tmp_path / "short.csv"
    p.write_text("0.00,0,0,9.8,0,0\n0.01,0,0,9.8,0,0\n")
    with pytest.raises(ParseError, match=r"short.csv', line 1, column 7: missing: "
                                         r"omega_IS_S\[2\] is column 7"):
        read_text(p, "drive_0708_imu")
    q = tmp_path / "named.csv"
    q.write_text("time_ms;gx;a;b;c;d;e\n0;1;1;1;1;1;1\n")
    with pytest.raises(ParseError, match="no column named 'gz'"):
        read_text(q, _rate_fmt("rectangular"))


def test_time_repair_policies_are_logged(tmp_path):
    p = tmp_path / "dups.csv"
    p.write_text(GOOD + "0.02,0,0,9.8,0,0,0\n0.015,0,0,9.8,0,0,0\n0.03,0,0,9.8,0,0,0\n")
    with pytest.raises(ParseError, match="line 5"):
        read_text(p, "drive_0708_imu")
    r = read_text(p, "drive_0708_imu", time_policy=("drop_exact_duplicates", "drop_backwards"))
    assert r.time.n_in == 6 and r.time.n_out == 4
    assert list(r.time.dropped_lines) == [5, 6]
    np.testing.assert_allclose(r["imu"].t, [0.01, 0.02, 0.03])
    assert any("drop_backwards" in a for a in r["imu"].params["time_repair"])
    r2 = read_text(p, "drive_0708_imu", time_policy=("sort", "drop_exact_duplicates"))
    np.testing.assert_allclose(r2["imu"].t, [0.01, 0.015, 0.02, 0.03])
    assert r2.time.n_moved > 0


def test_no_such_file():
    with pytest.raises(ParseError, match="no such file"):
        read_text(DATA / "missing.csv", "drive_0708_imu")


# ----------------------------------------------------------------------------- drive_0708 IMU


def test_drive_0708_format_on_sample():
    s = read_text(DATA / "drive_like_imu.csv", "drive_0708_imu")["imu"]
    assert s.n == 3 and s.params["format"] == "drive_0708_imu"
    np.testing.assert_allclose(s.fields["dv"][0], np.array([1.1, 0.4, 9.7]) * 0.01, rtol=1e-9)
    np.testing.assert_allclose(s.fields["dtheta"][2], np.array([0.04, 0.01, 0.06]) * 0.01,
                               rtol=1e-9)


@needs_drive
@pytest.mark.realdata
def test_drive_0708_imu_file_against_readme():
    r = read_text(SHARED / "imu_raw_sensor_frame.csv", "drive_0708_imu")
    s = r["imu"]
    assert r.time.n_in == 54858 and s.n == 54857  # README: 54,858 samples
    assert r.time.rate_hz == pytest.approx(99.97, abs=0.05)
    assert 0.008 <= r.time.dt_min and r.time.dt_max <= 0.0111  # README: jitter 8–11 ms
    f = s.fields["dv"][:2000] / s.fields["dt"][:2000, None]
    # README: mean of the first 2,000 samples ≈ (1.156, 0.301, 9.859) m/s² (3 decimals)
    np.testing.assert_allclose(f.mean(axis=0), [1.156, 0.301, 9.859], atol=2e-3)


# ----------------------------------------------------------------------------- RTKLIB


def test_signed_sqrt_convention():
    np.testing.assert_allclose(signed_square([-0.05, 0.1, 0.0]), [-0.0025, 0.01, 0.0])


def test_rtklib_llh_sample_position_covariance_velocity():
    r = read_pos(DATA / "sample_llh.pos")
    g, v, st = r["gnss"], r["gnss_velocity"], r["gnss_status"]
    assert list(g.quality) == [1, 2, 5] and list(g.fields["n_sats"]) == [21, 18, 9]
    assert g.params["gps_week"] == 2374
    sow0 = 2 * 86400 + 19 * 3600 + 34 * 60 + 18.499
    np.testing.assert_allclose(g.t, sow0 + 0.25 * np.arange(3), atol=1e-9)
    raw = [ln.split() for ln in (DATA / "sample_llh.pos").read_text().splitlines()
           if not ln.startswith("%")]
    num = np.array([[float(x) for x in row[2:]] for row in raw])
    x, y, z = pymap3d.geodetic2ecef(num[:, 0], num[:, 1], num[:, 2])
    np.testing.assert_allclose(g.fields["p_ES_E"], np.c_[x, y, z], atol=1e-6, rtol=0)
    for k in range(3):
        sdn, sde, sdu, sdne, sdeu, sdun = num[k, 5:11]
        sq = lambda s: math.copysign(s * s, s)  # noqa: E731
        C_enu = np.array([[sde**2, sq(sdne), sq(sdeu)], [sq(sdne), sdn**2, sq(sdun)],
                          [sq(sdeu), sq(sdun), sdu**2]])
        R = R_ENU_E(math.radians(num[k, 0]), math.radians(num[k, 1]))
        np.testing.assert_allclose(R @ g.cov[k] @ R.T, C_enu, atol=1e-15)
        vn, ve, vu = num[k, 13:16]
        np.testing.assert_allclose(R @ v.fields["v_ES_E"][k], [ve, vn, vu], atol=1e-12)
        sdvn, sdve, sdvu, sdvne, sdveu, sdvun = num[k, 16:22]
        Cv = np.array([[sdve**2, sq(sdvne), sq(sdveu)], [sq(sdvne), sdvn**2, sq(sdvun)],
                       [sq(sdveu), sq(sdvun), sdvu**2]])
        np.testing.assert_allclose(R @ v.cov[k] @ R.T, Cv, atol=1e-15)
    # the negative off-diagonal of row 2 must come out negative (signed-sqrt convention)
    R = R_ENU_E(math.radians(num[1, 0]), math.radians(num[1, 1]))
    assert (R @ g.cov[1] @ R.T)[0, 1] == pytest.approx(-0.0025)
    np.testing.assert_allclose(st.fields["age"], [0.2, 1.2, 0.0])
    np.testing.assert_allclose(st.fields["ratio"], [999.9, 2.5, 0.0])


def test_rtklib_ecef_week_format_with_rollover():
    r = read_pos(DATA / "sample_xyz_week.pos")
    g = r["gnss"]
    assert "gnss_velocity" not in r.streams
    np.testing.assert_allclose(g.t, [604799.0, 604800.0, 604801.0])
    assert g.params["gps_week"] == 2374
    np.testing.assert_allclose(g.fields["p_ES_E"][0], [-1288398.0, -4721697.0, 4078625.0])
    C = g.cov[0]
    np.testing.assert_allclose(np.diag(C), [1e-4, 4e-4, 9e-4])
    np.testing.assert_allclose([C[0, 1], C[1, 2], C[2, 0]], [1e-4, -1e-4, 2.5e-5])


def test_rtklib_errors_name_line(tmp_path):
    src = (DATA / "sample_llh.pos").read_text().splitlines()
    bad = src[:-1] + [src[-1].replace("1601.4780000", "abc")]
    p = tmp_path / "bad.pos"
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(ParseError, match=r"bad.pos', line 8, column 5 \(height\)"):
        read_pos(p)
    p.write_text("\n".join(src[:-1] + [src[-1].replace("19:34:18.999", "19:34:18.499")]))
    with pytest.raises(ParseError, match=r"line 8, column t, stream 'gnss': time 243258\.499 is "
                                         r"before the time 243258\.749 of line 7"):
        read_pos(p)
    p.write_text("% no header\n2025/07/08 19:34:18.499 1 2 3\n")
    with pytest.raises(ParseError, match="no column header"):
        read_pos(p)


@needs_drive
@pytest.mark.realdata
def test_rtklib_real_file_against_readme_and_reference():
    r = read_pos(SHARED / "original" / "gnss_1934_sf.pos")
    g, v = r["gnss"], r["gnss_velocity"]
    assert g.n == 2197 and int((g.quality == 1).sum()) == 2189  # README
    assert g.t[0] == pytest.approx(243258.499) and g.t[-1] == pytest.approx(243807.499)
    assert g.params["gps_week"] == 2374 and r.time.median_dt == pytest.approx(0.25)
    # independent: the README's reference file (RTK-fixed epochs, lat/lon/h and NED velocity)
    ref = np.loadtxt(SHARED / "reference_rtk_fix.csv", delimiter=",", comments="#")
    ref = ref[np.isfinite(ref).all(axis=1)] if ref.ndim == 2 else ref
    idx = np.searchsorted(g.t, ref[:, 0])
    assert np.allclose(g.t[idx], ref[:, 0], atol=1e-6)
    assert (g.quality[idx] == 1).all()
    x, y, z = pymap3d.geodetic2ecef(ref[:, 1], ref[:, 2], ref[:, 3])
    # same lat/lon/h digits as the .pos file: agreement to float rounding (measured 2e-9 m)
    assert np.abs(g.fields["p_ES_E"][idx] - np.c_[x, y, z]).max() < 1e-6
    R = np.stack([R_NED_E(math.radians(a), math.radians(b))
                  for a, b in ref[:, 1:3]])
    v_ned = np.einsum("nij,nj->ni", R, v.fields["v_ES_E"][idx])
    assert np.abs(v_ned - ref[:, 4:7]).max() < 1e-9  # vd = −vu


# ----------------------------------------------------------------------------- RTKLIB time tag


def _write_tag(p: Path, start_unix: int, frac: float, pairs: list[tuple[int, int]]) -> None:
    head = b"TIMETAG RTKLIB demo5".ljust(60, b"\0") + struct.pack("<I", 123456)
    p.write_bytes(head + struct.pack("<Id", start_unix, frac)
                  + b"".join(struct.pack("<II", a, b) for a, b in pairs))


def test_timetag_and_counter_imu_hand_made(tmp_path):
    # 2025-07-08 19:34:21 (unix 1752003261) + 0.854 s → GPS week 2374, sow 243261.854
    tag = tmp_path / "imu.csv.tag"
    _write_tag(tag, 1752003261, 0.854, [(10, 40), (20, 80), (40, 160)])
    tt = read_timetag(tag)
    assert (tt.start_week, tt.version, tt.tick_open) == (2374, "demo5", 123456)
    assert tt.start_sow == pytest.approx(243261.854, abs=1e-9) and tt.span == 0.04
    # five lines, first and last dropped; kept counters 100, 110, 120 (20 ms) scaled to 40 ms
    csv = tmp_path / "imu.csv"
    csv.write_text("0.1,0,1,0,0,0,90\n0,0,1,1,0,0,100\n0,0,1,2,0,0,110\n0,0,1,3,0,0,120\n"
                   "0,0,1,4,0,0,1")
    s = read_counter_imu(csv)["imu"]
    np.testing.assert_allclose(s.t, 243261.854 + np.array([0.02, 0.04]), atol=1e-9)
    np.testing.assert_allclose(s.fields["dt"], 0.02, rtol=1e-9)
    np.testing.assert_allclose(s.fields["dv"][:, 2], 9.80665 * 0.02, rtol=1e-9)
    np.testing.assert_allclose(s.fields["dtheta"][:, 0], np.radians([2.0, 3.0]) * 0.02)
    assert list(s.params["dropped_end_lines"]) == [1, 5]
    assert s.params["counter_scale"] == pytest.approx(2.0)
    (tmp_path / "bad.tag").write_bytes(b"hello")
    with pytest.raises(ParseError, match="not an RTKLIB time-tag file"):
        read_timetag(tmp_path / "bad.tag")


@needs_drive
@pytest.mark.realdata
def test_counter_imu_reproduces_the_convenience_file():
    raw = read_counter_imu(SHARED / "original" / "imu_1934.csv")["imu"]
    conv = read_text(SHARED / "imu_raw_sensor_frame.csv", "drive_0708_imu")["imu"]
    assert raw.n == conv.n
    assert np.abs(raw.t - conv.t).max() < 1.5e-6  # convenience file: µs resolution
    # g·9.80665 and °/s·π/180 with 7-decimal rounding in the convenience file
    np.testing.assert_allclose(raw.fields["dv"], conv.fields["dv"], atol=2e-5)
    np.testing.assert_allclose(raw.fields["dtheta"], conv.fields["dtheta"], atol=2e-6)


# ----------------------------------------------------------------------------- NMEA


def test_nmea_gga_rmc_hdt_with_midnight_rollover():
    r = read_nmea(DATA / "sample.nmea")
    g, rmc, hdt = r["gnss"], r["gnss_rmc"], r["gnss_heading"]
    # 2025-07-08 23:59:59 UTC + 18 s = Wednesday 00:00:17 GPST, week 2374
    sow0 = 3 * 86400 + 17.0
    np.testing.assert_allclose(g.t, sow0 + np.arange(3))
    assert g.params["gps_week"] == 2374
    assert list(g.quality) == [4, 5, 0] and list(g.fields["n_sats"]) == [21, 20, 0]
    lat = 40 + 5.7976 / 60
    lon = -(105 + 8.8469 / 60)
    x, y, z = pymap3d.geodetic2ecef(lat, lon, 1622.9 - 21.4)
    np.testing.assert_allclose(g.fields["p_ES_E"][0], [x, y, z], atol=1e-6)
    assert np.isnan(g.fields["p_ES_E"][2]).all()
    np.testing.assert_allclose(rmc.fields["speed_over_ground"], [10.0 * 1852 / 3600])
    np.testing.assert_allclose(rmc.fields["course"], [math.radians(45.0)])
    np.testing.assert_allclose(hdt.t, [sow0])
    np.testing.assert_allclose(hdt.fields["heading"], [math.radians(91.5)])
    assert g.params["untimed_hdt_lines"] == 1 and g.params["ignored_sentences"] == {"GSV": 1}


def test_nmea_bad_checksum_names_line(tmp_path):
    src = (DATA / "sample.nmea").read_text().splitlines()
    src[2] = src[2][:-2] + "00"
    p = tmp_path / "bad.nmea"
    p.write_text("\n".join(src))
    with pytest.raises(ParseError, match=r"bad.nmea', line 3: bad checksum"):
        read_nmea(p)


def test_imported_and_preprocessed_streams_round_trip_through_hdf5(tmp_path):
    from navlab.data import Dataset, Provenance, identical, read_dataset, write_dataset
    from navlab.preproc import detect_wild_points

    r = read_pos(DATA / "sample_llh.pos")
    g, _ = detect_wild_points(r["gnss"])
    imu = read_text(DATA / "drive_like_imu.csv", "drive_0708_imu")["imu"]
    nm = read_nmea(DATA / "sample.nmea", name="nmea")
    ds = Dataset([g, r["gnss_velocity"], r["gnss_status"], imu, *nm.streams.values()],
                 provenance=Provenance(created_utc="2026-01-01T00:00:00Z"))
    write_dataset(tmp_path / "imported.h5", ds)
    back = read_dataset(tmp_path / "imported.h5")
    assert identical(ds, back)
