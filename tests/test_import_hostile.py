"""Hostile and damaged inputs to the importers (issue 10 §2, §6): every one a ParseError naming
file, line and column, or a documented repair that is logged and recorded in the streams.

One test (at least) per class: physical ranges (latitude, longitude, height/ECEF, 1e300, σ ≤ 0,
IMU sensor range and its override), header sanity (ECEF header over geodetic numbers, renamed
or incomplete σ columns, foreign .pos headers), duplicate YAML keys, time fields, encodings
(BOM, CRLF, UTF-16, binary), garbage NMEA, compressed inputs, constant σ, ``navlab import``.
"""

from __future__ import annotations

import bz2
import gzip
import logging
import lzma
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from navlab.cli import app
from navlab.data import read_dataset
from navlab.io import ParseError, load_format, read_nmea, read_pos, read_text
from navlab.yamlfile import DuplicateKeyError, load_yaml

DATA = Path(__file__).parent / "data"
POS = (DATA / "sample_llh.pos").read_text()
NMEA = (DATA / "sample.nmea").read_text()
KF_GNSS = (DATA / "kfgins_gnss.txt").read_text()


def _write(folder: Path, name: str, text: str | bytes) -> Path:
    p = folder / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def _raises(fn, *, line: int | None, column: str | None = None, match: str = "") -> ParseError:
    with pytest.raises(ParseError) as ei:
        fn()
    e = ei.value
    msg = str(e)
    assert e.file is not None and Path(e.file).name in msg, msg
    assert e.line == line, msg
    if column is not None:
        assert e.column is not None and column in e.column, msg
    assert match in msg, msg
    return e


def _pos_row(i: int, field: int, value: str, *more: tuple[int, str]) -> str:
    """The sample .pos with field ``field`` (1-based, date = 1) of data row ``i`` replaced by
    ``value`` (and the further ``(field, value)`` pairs)."""
    lines = POS.splitlines()
    data = [k for k, ln in enumerate(lines) if not ln.startswith("%")]
    tok = lines[data[i]].split()
    for f, v in ((field, value), *more):
        tok[f - 1] = v
    lines[data[i]] = " ".join(tok)
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------- physical ranges


@pytest.mark.parametrize("lat", ["95.0", "99.5", "-105.1474483"])
def test_latitude_out_of_range_is_refused_not_wrapped(tmp_path, lat):
    rows = KF_GNSS.splitlines()
    rows[1] = " ".join([rows[1].split()[0], lat, *rows[1].split()[2:]])
    p = _write(tmp_path, "gnss.txt", "\n".join(rows) + "\n")
    _raises(lambda: read_text(p, "kf_gins_gnss"), line=2, column="2 (lat)",
            match="outside the plausible range [-90, 90] deg of lat")
    q = _write(tmp_path, "lat.pos", _pos_row(1, 3, lat))
    _raises(lambda: read_pos(q), line=7, column="3 (latitude)", match="of lat")


def test_longitude_out_of_range(tmp_path):
    p = _write(tmp_path, "lon.pos", _pos_row(0, 4, "400.0"))
    _raises(lambda: read_pos(p), line=6, column="4 (longitude)", match="of lon")


@pytest.mark.parametrize(("col", "label"), [(4, "height"), (2, "lat"), (6, "sigma_p_ES_N[1]")])
def test_1e300_is_not_a_plausible_value(tmp_path, col, label):
    rows = KF_GNSS.splitlines()
    tok = rows[2].split()
    tok[col - 1] = "1e300"
    rows[2] = " ".join(tok)
    p = _write(tmp_path, "big.txt", "\n".join(rows) + "\n")
    _raises(lambda: read_text(p, "kf_gins_gnss"), line=3, column=label, match="1e+300")


@pytest.mark.parametrize("sigma", ["-0.004", "0"])
def test_sigma_must_be_positive(tmp_path, sigma):
    rows = KF_GNSS.splitlines()
    tok = rows[0].split()
    tok[5] = sigma
    rows[0] = " ".join(tok)
    p = _write(tmp_path, "neg.txt", "\n".join(rows) + "\n")
    _raises(lambda: read_text(p, "kf_gins_gnss"), line=1, column="6 (sigma_p_ES_N[1])",
            match="σ must be positive")
    q = _write(tmp_path, "neg.pos", _pos_row(2, 9, sigma))  # sde of the third epoch
    _raises(lambda: read_pos(q), line=8, column="9 (sde)", match="σ must be positive")


def test_imu_sensor_range_default_and_override(tmp_path):
    # 40 rad/s = 2292 °/s, beyond the default ±2000 °/s gyro range
    body = "".join(f"{0.01 * k:.2f},0,0,9.8,0,0,{40.0 if k == 3 else 0.1}\n" for k in range(6))
    p = _write(tmp_path, "imu.csv", "# t,ax,ay,az,gx,gy,gz\n" + body)
    _raises(lambda: read_text(p, "drive_0708_imu"), line=5, column="7 (omega_IS_S[2])",
            match="40 rad/s = 2291.83 deg/s is outside the plausible range [-2000, 2000] deg/s")
    fmt = load_format({**_drive_fmt(), "limits": {"omega_IS_S": "4000 deg/s"}})
    imu = read_text(p, fmt)["imu"]
    assert np.isclose(imu.fields["dtheta"][2, 2], 40.0 * 0.01)
    acc = body.replace("9.8,0,0,40.0", "200.0,0,0,0.1")  # 20 g > 16 g
    _raises(lambda: read_text(_write(tmp_path, "acc.csv", "# h\n" + acc), "drive_0708_imu"),
            line=5, column="4 (f_IS_S[2])", match="of f_IS_S")
    with pytest.raises(ValidationError, match=r"limits.omega_IS_S: unit 'g' is for "
                                              "acceleration"):
        load_format({**_drive_fmt(), "limits": {"omega_IS_S": "30 g"}})


def test_imu_increments_checked_as_rates(tmp_path):
    rows = [f"{k * 0.005:.3f} 1e-5 0 0 0 0 0.049" for k in range(6)]
    rows[4] = "0.020 0.2 0 0 0 0 0.049"  # 0.2 rad in 5 ms = 2292 °/s
    p = _write(tmp_path, "imu.txt", "\n".join(rows) + "\n")
    _raises(lambda: read_text(p, "kf_gins_imu"), line=5, column="2 (dtheta[0])",
            match="dtheta / dt checked as omega_IS_S")


def test_time_column_in_the_wrong_unit(tmp_path):
    p = _write(tmp_path, "ns.csv", "# h\n1.7e18,0,0,9.8,0,0,0\n1.70000001e18,0,0,9.8,0,0,0\n")
    _raises(lambda: read_text(p, "drive_0708_imu"), line=2, column="t",
            match="is time.unit right?")


# ----------------------------------------------------------------------- header sanity


def test_ecef_header_over_geodetic_numbers(tmp_path):
    head = POS.splitlines()[:5]
    head[4] = ("%  GPST            x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   "
               "sdy(m)   sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio")
    row = "2025/07/08 19:34:18.499 40.0966268 -105.1474483 1601.474 1 21 0.01 0.02 0.03 0 0 0 " \
          "0.2 999.9"
    p = _write(tmp_path, "mislabelled.pos", "\n".join([*head, row]) + "\n")
    _raises(lambda: read_pos(p), line=6, column="3 (x-ecef)",
            match="these look like geodetic lat/lon/height, not ECEF x/y/z")
    fmt = {"kind": "gnss_position", "delimiter": None, "time": {"column": 1},
           "fields": {"p_ES_E": {"columns": [2, 3, 4]}}}
    q = _write(tmp_path, "ecef.txt", "1 40.1 -105.1 1601.5\n2 40.1 -105.1 1601.6\n")
    _raises(lambda: read_text(q, fmt), line=1, column="p_ES_E[0]", match="geodetic")


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [("sdn(m)", "std_n(m)", "unknown column 'std_n' for an RTKLIB geodetic .pos file"),
     ("sdun(m)", "", "incomplete σ columns"),
     ("latitude(deg)", "lat(deg)", "unknown column 'lat'"),
     ("ratio", "ns", "column 'ns' is named twice"),
     ("Q ", "QQ ", "unknown column 'qq'")],
    ids=["renamed_sigma", "missing_sigma", "foreign_header", "repeated", "renamed_q"])
def test_pos_with_an_unexpected_header(tmp_path, old, new, match):
    p = _write(tmp_path, "odd.pos", POS.replace(old, new, 1))
    _raises(lambda: read_pos(p), line=5, match=match)


def test_pos_quality_and_counts_are_integers_in_range(tmp_path):
    p = _write(tmp_path, "q.pos", _pos_row(0, 6, "21"))  # Q and ns swapped, say
    _raises(lambda: read_pos(p), line=6, column="6 (q)", match="is not an integer in [0, 6]")


def test_pos_covariance_not_positive_definite_names_the_line(tmp_path):
    p = _write(tmp_path, "cov.pos", _pos_row(1, 11, "0.9"))  # sdne 0.9 with sdn 0.1, sde 0.2
    _raises(lambda: read_pos(p), line=7, column="11 (sdne)", match="not positive semi-definite")


def test_pos_zero_velocity_sigma_is_a_logged_repair(tmp_path, caplog):
    p = _write(tmp_path, "v0.pos", _pos_row(1, 19, "0", *((f, "0") for f in range(20, 25))))
    with caplog.at_level(logging.WARNING, logger="navlab.io"):
        r = read_pos(p)
    v = r["gnss_velocity"]
    assert list(v.quality) == [1, 0, 5] and list(r["gnss"].quality) == [1, 2, 5]
    assert "velocity σ 0" in v.params["import_repairs"][0] and "line 7" in r.repairs[0]
    assert "velocity σ 0" in caplog.text


# ----------------------------------------------------------------------- YAML


def test_yaml_loader_refuses_duplicate_keys_everywhere(tmp_path):
    with pytest.raises(DuplicateKeyError, match=r"line 4, column 3: duplicate key 'unit' in "
                                                 r"'time' \(first given on line 3\)"):
        load_yaml("kind: imu\ntime:\n  unit: s\n  unit: ms\n")
    assert load_yaml("a: &a {x: 1}\nb:\n  <<: *a\n  x: 2\n") == {"a": {"x": 1},
                                                                "b": {"x": 2}}  # merge: ok
    fmt = _write(tmp_path, "fmt.yaml", "kind: gnss_position\ntime: {column: 1}\nfields:\n"
                 "  lat: {columns: [2], unit: deg}\n  lat: {columns: [3], unit: deg}\n")
    _raises(lambda: load_format(fmt), line=5, column="3", match="duplicate key 'lat' in "
                                                                "'fields'")
    from navlab.oneclick import OneClickConfigError, load_oneclick
    from navlab.sim.scenario import ScenarioError, load_scenario

    one = _write(tmp_path, "one.yaml", "name: a\nname: b\n")
    with pytest.raises(OneClickConfigError, match="line 2, column 1: duplicate key 'name'"):
        load_oneclick(one)
    scn = _write(tmp_path, "scn.yaml", "name: a\nduration_s: 1\nduration_s: 2\n")
    with pytest.raises(ScenarioError, match="duplicate key 'duration_s'"):
        load_scenario(scn)


# ----------------------------------------------------------------------- time fields


@pytest.mark.parametrize(
    ("field", "value", "column", "match"),
    [(2, "25:99:99.000", "2 (time)", "is not a time of day"),
     (2, "19:34:60.000", "2 (time)", "ss < 60"),
     (1, "2025/13/40", "1 (date)", "month must be in 1..12")],
    ids=["25:99:99", "second_60_in_gpst", "month_13"])
def test_pos_impossible_times(tmp_path, field, value, column, match):
    p = _write(tmp_path, "t.pos", _pos_row(1, field, value))
    _raises(lambda: read_pos(p), line=7, column=column, match=match)


def test_pos_week_seconds_out_of_range(tmp_path):
    text = (DATA / "sample_xyz_week.pos").read_text().splitlines()
    k = next(i for i, ln in enumerate(text) if not ln.startswith("%"))
    tok = text[k].split()
    tok[1] = "604800.5"
    text[k] = " ".join(tok)
    p = _write(tmp_path, "w.pos", "\n".join(text) + "\n")
    _raises(lambda: read_pos(p), line=k + 1, column="2 (seconds of week)", match="[0, 604800)")


def test_nmea_impossible_time_and_position(tmp_path):
    for old, new, column, match in [
            ("235959.00,4005.7976", "256199.00,4005.7976", "1 (time)", "not a time of day"),
            ("4005.7976,N,10508.8469,W,4", "9505.7976,N,10508.8469,W,4", "2 (latitude)",
             "95.096627° is impossible"),
            ("4005.7976,N,10508.8469,W,4", "4075.7976,N,10508.8469,W,4", "2 (latitude)",
             "minutes < 60"),
            ("4005.7976,N,10508.8469,W,4", "4005.7976,X,10508.8469,W,4",
             "3 (latitude hemisphere)", "is not N or S")]:
        lines = NMEA.splitlines()
        lines[2] = lines[2].replace(old, new).split("*")[0]  # no checksum: not garbage
        p = _write(tmp_path, "bad.nmea", "\n".join(lines) + "\n")
        _raises(lambda p=p: read_nmea(p, check=False), line=3, column=column, match=match)


# ----------------------------------------------------------------------- encodings


def test_utf8_bom_and_crlf_are_read_and_the_bom_logged(tmp_path, caplog):
    text = "t,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n" + "".join(
        f"{0.01 * k:.2f},0.1,0,0,0,0,9.8\n" for k in range(4))
    fmt = {"kind": "imu", "header_rows": 1, "names_row": 0, "time": {"column": "t"},
           "fields": {"omega_IS_S": {"columns": ["gyr_x", "gyr_y", "gyr_z"]},
                      "f_IS_S": {"columns": ["acc_x", "acc_y", "acc_z"]}}}
    plain = read_text(_write(tmp_path, "plain.csv", text), fmt)["stream"]
    with caplog.at_level(logging.WARNING, logger="navlab.io"):
        bom = read_text(_write(tmp_path, "bom.csv", b"\xef\xbb\xbf" + text.encode()), fmt)
    crlf = read_text(_write(tmp_path, "crlf.csv", text.replace("\n", "\r\n").encode()), fmt)
    for r in (bom["stream"], crlf["stream"]):
        np.testing.assert_array_equal(r.fields["dtheta"], plain.fields["dtheta"])
    assert bom.repairs == ["UTF-8 byte-order mark at the start of the file removed"]
    assert bom["stream"].params["import_repairs"] == bom.repairs and "byte-order" in caplog.text
    assert crlf.repairs == [] and list(crlf.lines) == [2, 3, 4, 5]
    p = _write(tmp_path, "bom.pos", b"\xef\xbb\xbf" + POS.replace("\n", "\r\n").encode())
    assert read_pos(p).repairs == bom.repairs


def test_utf16_binary_and_not_utf8(tmp_path):
    r = read_text(_write(tmp_path, "u16.txt", KF_GNSS.encode("utf-16")), "kf_gins_gnss")
    assert "UTF-16" in r.repairs[0] and len(r["gnss"].t) == 3
    _raises(lambda: read_text(_write(tmp_path, "u16le.txt", KF_GNSS.encode("utf-16-le")),
                              "kf_gins_gnss"), line=1, match="UTF-16 text without a byte-order")
    blob = KF_GNSS.encode()[:70] + bytes(range(0, 40)) + KF_GNSS.encode()[70:]
    _raises(lambda: read_text(_write(tmp_path, "bin.txt", blob), "kf_gins_gnss"), line=2,
            match="binary data")
    latin = ("# σ in m, °\n" + KF_GNSS).encode("latin-1", errors="replace")
    r = read_text(_write(tmp_path, "latin.txt", latin), "kf_gins_gnss")
    assert "not UTF-8 replaced" in r.repairs[0] and "line 1" in r.repairs[0]
    bad = KF_GNSS.replace("20.899", "20.8\xb09").encode("latin-1")
    _raises(lambda: read_text(_write(tmp_path, "latin2.txt", bad), "kf_gins_gnss"), line=1,
            column="4", match="is not a number")


# ----------------------------------------------------------------------- NMEA garbage


def test_nmea_garbage_counted_and_reported(tmp_path, caplog):
    good = NMEA.splitlines()
    body = good[:3] + ["$GPGGA,garbage*00", "\x01\x02binary", "no dollar"] + good[3:]
    body += [good[4]] * 60  # enough good (GSV) sentences: 3 bad of 70 lines < 5 %
    p = _write(tmp_path, "g.nmea", "\n".join(body) + "\n")
    with caplog.at_level(logging.WARNING, logger="navlab.io"):
        r = read_nmea(p)
    msg = r.repairs[0]
    assert msg.startswith("skipped 3 garbage line(s) of 70") and "lines 4, 5, 6" in msg, msg
    assert "bad checksum: 1" in msg and "binary or non-ASCII bytes: 1" in msg
    assert r["gnss"].params["import_repairs"] == r.repairs and "garbage" in caplog.text
    with pytest.raises(ParseError, match="line 4: bad checksum"):
        read_nmea(p, bad_lines="error")
    junk = _write(tmp_path, "junk.nmea", "\n".join(["hello"] * 5 + good) + "\n")
    _raises(lambda: read_nmea(junk), line=1, match="5 of 12 lines are not valid NMEA")


# ----------------------------------------------------------------------- compression


@pytest.mark.parametrize(("suffix", "pack"), [(".gz", gzip.compress), (".xz", lzma.compress),
                                              (".bz2", bz2.compress)])
def test_compressed_inputs_for_every_importer(tmp_path, suffix, pack):
    for name, text, read in [("g.txt", KF_GNSS, lambda p: read_text(p, "kf_gins_gnss")),
                             ("s.pos", POS, read_pos), ("s.nmea", NMEA, read_nmea)]:
        plain = read(_write(tmp_path, name, text))
        packed = read(_write(tmp_path, name + suffix, pack(text.encode())))
        for k, s in plain.streams.items():
            np.testing.assert_array_equal(packed[k].t, s.t)
            for f, v in s.fields.items():
                np.testing.assert_array_equal(packed[k].fields[f], v)
    broken = _write(tmp_path, "cut" + suffix, pack((KF_GNSS * 50).encode())[:-20])
    _raises(lambda: read_text(broken, "kf_gins_gnss"), line=None, match="corrupt or truncated")


# ----------------------------------------------------------------------- constant σ


def test_constant_sigma_for_a_format_without_sigma_columns(tmp_path):
    p = _write(tmp_path, "v.txt", "".join(f"{k} 40 -105 1 2 -0.5\n" for k in range(5)))
    fmt = {"kind": "gnss_velocity", "delimiter": None, "time": {"column": 1},
           "fields": {"lat": {"columns": [2], "unit": "deg"},
                      "lon": {"columns": [3], "unit": "deg"},
                      "v_ES_N": {"columns": [4, 5, 6]}}}
    assert read_text(p, fmt)["stream"].cov is None  # no σ: the estimator must be given one
    fmt["fields"]["sigma_v_ES_N"] = {"value": [5, 5, 10], "unit": "cm/s"}
    s = read_text(p, fmt)["stream"]
    R_EN = _R_EN(40.0, -105.0)
    np.testing.assert_allclose(s.cov[3], R_EN @ np.diag([0.05, 0.05, 0.1]) ** 2 @ R_EN.T,
                               atol=1e-15)
    fmt["fields"]["sigma_v_ES_N"] = {"value": 0.1}
    np.testing.assert_allclose(np.linalg.eigvalsh(read_text(p, fmt)["stream"].cov[0]),
                               [0.01] * 3)
    fmt["fields"]["sigma_v_ES_N"] = {"value": -0.1}
    with pytest.raises(ValidationError, match=r"fields\.sigma_v_ES_N\.value: σ must be positive"):
        read_text(p, fmt)
    fmt["fields"]["sigma_v_ES_N"] = {"value": [1, 2], "columns": [4, 5]}
    with pytest.raises(ValidationError, match="either columns or a constant value"):
        read_text(p, fmt)
    g = read_nmea(_write(tmp_path, "s.nmea", NMEA), sigma_p_ES_N=(1.0, 1.0, 2.0))["gnss"]
    assert np.isclose(np.trace(g.cov[0]), 6.0) and np.isnan(g.cov[2]).all()


def _R_EN(lat_deg: float, lon_deg: float) -> np.ndarray:
    """R_EN (columns north, east, down in E) from the textbook formula."""
    la, lo = np.radians(lat_deg), np.radians(lon_deg)
    n = [-np.sin(la) * np.cos(lo), -np.sin(la) * np.sin(lo), np.cos(la)]
    e = [-np.sin(lo), np.cos(lo), 0.0]
    d = [-np.cos(la) * np.cos(lo), -np.cos(la) * np.sin(lo), -np.sin(la)]
    return np.array([n, e, d]).T


def _drive_fmt() -> dict:
    from navlab.io import FORMATS

    return dict(FORMATS["drive_0708_imu"])


# ----------------------------------------------------------------------- navlab import


def test_navlab_import_cli(tmp_path):
    pos = _write(tmp_path, "run.pos.gz", gzip.compress(POS.encode()))
    out = tmp_path / "ds.h5"
    res = CliRunner().invoke(app, ["import", str(pos), "-o", str(out)])
    assert res.exit_code == 0, res.output
    ds = read_dataset(out)
    assert set(ds.streams) == {"gnss", "gnss_velocity", "gnss_status"}
    np.testing.assert_array_equal(ds.streams["gnss"].t, read_pos(DATA / "sample_llh.pos")
                                  ["gnss"].t)
    _write(tmp_path, "g.txt", KF_GNSS)
    _write(tmp_path, "s.nmea", "\ufeff" + NMEA)
    cfg = _write(tmp_path, "imp.yaml", "inputs:\n  rover: {file: g.txt, format: kf_gins_gnss}\n"
                 "  nav: {file: s.nmea, format: nmea}\n")
    res = CliRunner().invoke(app, ["import", str(cfg), "-o", str(out)])
    assert res.exit_code == 0, res.output
    ds = read_dataset(out)
    assert {"rover", "nav", "nav_rmc", "nav_heading"} <= set(ds.streams)
    assert "byte-order mark" in res.output and "byte-order mark" in ds.meta["import_notes"][0]
    for bad, match in [(["import", str(cfg), "-o", str(cfg)], "is the configuration"),
                       (["import", str(pos), "-o", str(pos)], "is inputs.gnss"),
                       (["import", str(tmp_path / "g.txt"), "-o", str(out)], "give --format"),
                       (["import", str(tmp_path / "g.txt"), "--format", "kf_gins_imu", "-o",
                         str(out)], "line 1")]:
        res = CliRunner().invoke(app, bad)
        assert res.exit_code == 2 and match in res.output, res.output
    assert cfg.read_text().startswith("inputs:")  # never overwritten
