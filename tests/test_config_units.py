"""Unit strings in the estimator and one-click configurations (issue 9, item 5): values with
units parsed to SI (closed forms), a unit of the wrong dimension and a renamed key each an
input error naming the key, mounting given one way, and the shipped configurations giving the
same numbers as before the change (tests/data/shipped_configs_before_units.json: their parsed
values with the old keys, dumped by the previous code)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from navlab.cli import app
from navlab.errors import EXIT_INPUT, InputError
from navlab.estimation.models import _with_units as with_units
from navlab.estimation.models import get_model, option_dims
from navlab.oneclick.config import RENAMED as ONECLICK_RENAMED
from navlab.oneclick.config import OneClickConfigError, load_oneclick, parse_oneclick
from navlab.processing.config import RENAMED, ConfigError, load_config, parse_config
from navlab.rotations import zyx2R
from navlab.schema import R_BS_from_rpy

CONFIGS = Path(__file__).resolve().parent.parent / "src" / "navlab" / "configs"
BEFORE = json.loads((Path(__file__).parent / "data" / "shipped_configs_before_units.json")
                    .read_text())
DEG = math.pi / 180.0

# the old key's unit suffix → factor to SI
SUFFIX = {"_deg": DEG, "_dps": DEG, "_mps": 1.0, "_hz": 1.0, "_m": 1.0, "_s": 1.0}


def _factor(old: str) -> float:
    return next((f for s, f in SUFFIX.items() if old.endswith(s)), 1.0)


# ------------------------------------------------------------------- values with units → SI


def test_units_parsed_to_si_closed_form() -> None:
    cfg = parse_config({
        "init": {"mode": "given", "lat": "59.5 deg", "lon": "600 arcmin", "height": "-60 m",
                 "yaw": "90 deg", "t0": "2 min", "v_EB_N": ["2 kn", "0 m/s", "10 cm/s"],
                 "sigma_pos": "5 cm", "sigma_att": ["0.1 deg", "6 arcmin", "1 deg"],
                 "course_max_rate": "3 deg/s", "alignment_duration": "1.5 min"},
        "filter": {"output_rate": "10 Hz", "max_interval": "500 ms", "gate_recovery": "0.5 min"},
        "streams": {"gnss": {"model": "gnss_position", "lever_arm": ["0.1 m", "-5 cm", "1 ft"],
                             "mounting_rpy": ["0 deg", "0 deg", "90 deg"]}},
    })
    i, f = cfg.init, cfg.filter
    assert i.lat == 59.5 * math.pi / 180
    assert i.lon == pytest.approx(10.0 * math.pi / 180, rel=1e-15)
    assert i.height == -60.0 and i.t0 == 120.0 and i.alignment_duration == 90.0
    assert i.yaw == pytest.approx(math.pi / 2, rel=1e-15)
    assert i.v_EB_N == pytest.approx((1852.0 / 3600.0 * 2, 0.0, 0.1), rel=1e-15)
    assert i.sigma_pos == (0.05, 0.05, 0.05)
    assert i.sigma_att == pytest.approx((0.1 * DEG, 0.1 * DEG, DEG), rel=1e-15)
    assert i.course_max_rate == pytest.approx(3 * math.pi / 180, rel=1e-15)
    assert (f.output_rate, f.max_interval, f.gate_recovery) == (10.0, 0.5, 30.0)
    g = cfg.streams["gnss"]
    assert g.lever_arm == pytest.approx((0.1, -0.05, 0.3048), rel=1e-15)
    R = R_BS_from_rpy(g.mounting_rpy)  # yaw 90°: x_S along y_B
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_bare_number_is_si() -> None:
    cfg = parse_config({"init": {"lat": 1.0, "yaw": 0.5, "sigma_vel": 0.2},
                        "filter": {"output_rate": 25}})
    assert (cfg.init.lat, cfg.init.yaw, cfg.init.sigma_vel) == (1.0, 0.5, (0.2, 0.2, 0.2))
    assert cfg.filter.output_rate == 25.0


def test_bare_degrees_for_latitude_refused_with_the_unit_hint() -> None:
    with pytest.raises(ConfigError, match=r"init\.lat: 59\.5 is a bare number.*write '59\.5 deg'"):
        parse_config({"init": {"lat": 59.5}})  # beyond a full turn: the bare-angle check
    with pytest.raises(ConfigError,
                       match=r"init\.lat: latitude must be within ±90°, got 114\.592°"):
        parse_config({"init": {"lat": 2.0}})  # within a turn, beyond ±90°: the latitude range


@pytest.mark.parametrize("section, key, value", [
    ("init", "yaw", 88), ("init", "sigma_att", [0.5, 0.5, 10]), ("init", "roll", -7.0)])
def test_bare_degrees_for_an_angle_beyond_a_turn_refused(section: str, key: str, value) -> None:
    """A bare angle is rad; beyond 2π it is degrees written without a unit, never taken as rad."""
    with pytest.raises(ConfigError, match=rf"{section}\.{key}: .*bare number, so rad.*"
                                          rf"write '.*deg'"):
        parse_config({section: {key: value}})
    ok = parse_config({section: {key: [6.0, 0.5, 0.1] if isinstance(value, list) else 6.0}})
    assert getattr(ok.init, key) == ((6.0, 0.5, 0.1) if isinstance(value, list) else 6.0)


def test_bare_angle_beyond_a_turn_in_a_scenario_refused() -> None:
    from navlab.sim.scenario import parse_scenario

    with pytest.raises(ValueError, match=r"bare number, so rad"):
        parse_scenario({"name": "x", "trajectory": {"start": {"lat": "60 deg", "lon": "10 deg",
                                                              "height": "0 m", "yaw": 90}}})


def test_model_options_with_units_closed_form() -> None:
    """0.1 deg/sqrt(h) is 0.1·π/180/60 rad/√s (the one parser: navlab.units); model options take
    units by their declared dimension."""
    from navlab.units import parse_quantity

    assert parse_quantity("0.1 deg/sqrt(h)", "angle_random_walk") == pytest.approx(
        0.1 * math.pi / 180 / 60, rel=1e-15)
    dims = option_dims(get_model("dvl_water_track"))
    assert dims["bias_sigma"] == "velocity" and dims["current_sigma"] == "velocity"
    assert with_units("2 mm/s", "velocity", "x") == 0.002
    assert with_units(["0.1 deg", "0.2 deg"], "angle", "x") == pytest.approx(
        [0.1 * DEG, 0.2 * DEG], rel=1e-15)
    assert with_units({"1": ["1 km", "2 m", "3 m"]}, "length", "x") == {"1": [1000.0, 2.0, 3.0]}
    assert with_units(0.5, "angle", "x") == 0.5  # bare: SI


def test_spec_in_its_own_unit_is_the_number_as_written() -> None:
    from navlab.units import parse_in_unit

    for x in (0.1, 0.03, 3.0, 1000.0, 0.0038, 7.0):
        assert parse_in_unit(f"{x} deg/sqrt(h)", "angle_random_walk", "deg/sqrt(h)") == x
    assert parse_in_unit("60 deg/h", "angular_rate", "deg/s") == pytest.approx(1 / 60, rel=1e-15)


# ------------------------------------------------------------------- errors naming the key


@pytest.mark.parametrize(("section", "key", "value", "path"), [
    ("init", "lat", "45 m", "init.lat"),
    ("init", "sigma_att", ["1 deg", "1 deg", "2 m/s"], "init.sigma_att"),
    ("init", "t0", "5 Hz", "init.t0"),
    ("filter", "output_rate", "1 s", "filter.output_rate"),
    ("filter", "max_interval", "1 m", "filter.max_interval"),
])
def test_wrong_dimension_names_the_key(section: str, key: str, value, path: str) -> None:
    with pytest.raises(ConfigError, match=rf"  {re.escape(path)}: .*unit '.*' is for"):
        parse_config({section: {key: value}})


def test_wrong_dimension_in_mounting_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"streams\.dvl\.lever_arm: unit 'deg' is for angle"):
        parse_config({"streams": {"dvl": {"model": "dvl_bottom_track",
                                          "lever_arm": ["1 deg", "0 m", "0 m"]}}})
    with pytest.raises(OneClickConfigError,
                       match=r"preproc\.streams\.imu\.mounting_rpy: unit 'm' is for length"):
        parse_oneclick({"inputs": {"imu": {"file": "x.csv", "format": "drive_0708_imu"}},
                        "estimator": "e.yaml",
                        "preproc": {"streams": {"imu": {"mounting_rpy": ["1 m", 0, 0]}}}})


def test_model_option_wrong_dimension_names_the_option() -> None:
    from navlab.estimation.models import configured_model

    class _Stream:
        name, kind = "dvl", "dvl_bottom_track"

    with pytest.raises(ConfigError, match=r"streams\.dvl\.options\.bias_sigma: unit 'deg' is "
                                          r"for angle, but this is velocity"):
        configured_model("dvl_bottom_track", _Stream(), {"bias_sigma": "2 deg"}, "streams.dvl")


@pytest.mark.parametrize(("old", "value", "new_text"), [
    ("lat_deg", 59.5, "write lat: 59.5 deg"),
    ("sigma_pos_m", [2, 2, 0.5], "write sigma_pos: [2 m, 2 m, 0.5 m]"),
    ("v_EB_N_mps", [1, 0, 0], "write v_EB_N: [1 m/s, 0 m/s, 0 m/s]"),
    ("course_max_rate_dps", 3, "write course_max_rate: 3 deg/s"),
    ("alignment_s", 30, "write alignment_duration: 30 s"),
])
def test_old_init_key_names_the_new_key(old: str, value, new_text: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_config({"init": {old: value}})
    msg = str(exc.value)
    assert f"  init.{old}: renamed to {RENAMED[old]!r}" in msg and new_text in msg, msg
    assert "unknown key" not in msg


def test_old_filter_key_and_every_renamed_key_named() -> None:
    with pytest.raises(ConfigError, match=r"filter\.output_rate_hz: renamed to 'output_rate'.*"
                                          r"write output_rate: 25 Hz"):
        parse_config({"filter": {"output_rate_hz": 25}})
    for old, new in RENAMED.items():
        section = "filter" if old in ("max_interval_s", "output_rate_hz", "gate_recovery_s") \
            else "streams" if not isinstance(new, str) or old == "lever_arm_m" else "init"
        data = {section: {"g": {"model": "gnss_position", old: [1, 2, 3]}}} \
            if section == "streams" else {section: {old: 1.0}}
        with pytest.raises(ConfigError) as exc:
            parse_config(data)
        assert "renamed" in str(exc.value) and "unknown key" not in str(exc.value), old


def test_old_mounting_keys_name_mounting_rpy_with_the_values() -> None:
    """R_SB_zyx_deg of the drive_0708 README → mounting_rpy: the suggested roll, pitch, yaw give
    R_BS = R_SBᵀ."""
    base = {"inputs": {"imu": {"file": "x.csv", "format": "drive_0708_imu"}},
            "estimator": "e.yaml"}
    with pytest.raises(OneClickConfigError) as exc:
        parse_oneclick({**base, "preproc": {"streams": {
            "imu": {"time_offset_s": -0.125, "R_SB_zyx_deg": [185.35, -6.79, 180.0]},
            "gnss": {"lever_arm_m": [0, -0.05, 0]}}}})
    msg = str(exc.value)
    assert "preproc.streams.imu.time_offset_s: renamed to 'time_offset'" in msg
    assert "write time_offset: -0.125 s" in msg
    assert "preproc.streams.gnss.lever_arm_m: renamed to 'lever_arm'" in msg
    assert "write lever_arm: [0 m, -0.05 m, 0 m]" in msg
    line = next(ln for ln in msg.splitlines() if "R_SB_zyx_deg" in ln)
    rpy = [float(x.split()[0]) for x in line.split("mounting_rpy: [")[1].rstrip("]").split(",")]
    R_SB = zyx2R(*np.radians([185.35, -6.79, 180.0]))
    np.testing.assert_allclose(R_BS_from_rpy(np.radians(rpy)), R_SB.T, atol=1e-12)


def test_old_key_in_an_inline_estimator_of_a_oneclick() -> None:
    with pytest.raises(OneClickConfigError, match=r"estimator\.init\.yaw_deg: renamed to 'yaw'"):
        parse_oneclick({"inputs": {"imu": {"file": "x.csv", "format": "drive_0708_imu"}},
                        "estimator": {"init": {"yaw_deg": 10}}})


def test_old_key_is_an_input_error_exit_2(tmp_path: Path) -> None:
    p = tmp_path / "old.yaml"
    p.write_text("dataset: none.h5\nstreams:\n  dvl: {model: dvl_bottom_track, lever_arm_m: "
                 "[1, 0, 0]}\ninit: {lat_deg: 59.5}\n")
    with pytest.raises(InputError):
        load_config(p)
    res = CliRunner().invoke(app, ["process", str(p)])
    out = res.output + (res.stderr if res.stderr_bytes is not None else "")
    assert res.exit_code == EXIT_INPUT, out
    assert "streams.dvl.lever_arm_m: renamed to 'lever_arm'" in out
    assert "init.lat_deg: renamed to 'lat'" in out
    assert "Traceback" not in out


# ------------------------------------------------------------------- shipped configurations


def _old_to_new(old: dict, new: dict, where: str, renamed: dict = RENAMED) -> None:
    """Every old value (old key, old unit) equals the new one in SI, exactly."""
    for k, v in old.items():
        nk = renamed.get(k, k)
        assert isinstance(nk, str), (where, k)
        got = new[nk]
        if isinstance(v, dict):
            _old_to_new(v, got, f"{where}.{k}", renamed)
        elif isinstance(v, list) and any(isinstance(x, str) for x in v):
            assert got == v, (where, k)
        elif isinstance(v, list | tuple) or (isinstance(v, int | float)
                                               and not isinstance(v, bool)):
            want = np.asarray(v, dtype=float) * _factor(k)
            np.testing.assert_array_equal(np.asarray(got, dtype=float), want,
                                          err_msg=f"{where}.{k}")
        else:
            assert got == v, (where, k)


@pytest.mark.parametrize("name", [n for n in BEFORE if not n.startswith("oneclick")])
def test_shipped_estimator_config_same_numbers_as_before(name: str) -> None:
    cfg, _ = load_config(CONFIGS / name)
    new = cfg.model_dump(mode="json")
    old = BEFORE[name]
    for sc_name, sc in old["streams"].items():  # model options: converted by their dimension
        dims = option_dims(get_model(sc["model"]))
        opts = {k: with_units(v, dims[k], k) if k in dims else v
                for k, v in new["streams"][sc_name]["options"].items()}
        for k, v in sc["options"].items():
            np.testing.assert_array_equal(np.broadcast_to(opts[k], np.shape(v)), v,
                                          err_msg=f"{name}: streams.{sc_name}.options.{k}")
        sc.pop("options")
        new["streams"][sc_name].pop("options")
    _old_to_new(old, new, name)


@pytest.mark.parametrize("name", [n for n in BEFORE if n.startswith("oneclick")])
def test_shipped_oneclick_config_same_numbers_as_before(name: str) -> None:
    cfg, _ = load_oneclick(CONFIGS / name)
    new = cfg.model_dump(mode="json", exclude={"estimator"})
    old = BEFORE[name]
    for s, sp in old["preproc"]["streams"].items():
        n = new["preproc"]["streams"][s]
        assert n["time_offset"] == sp["time_offset_s"]
        assert n["lever_arm"] == sp["lever_arm_m"]
        if sp["R_SB_zyx_deg"] is not None:  # the one form now: roll, pitch, yaw of R_BS
            R_SB = zyx2R(*np.deg2rad(sp["R_SB_zyx_deg"]))
            np.testing.assert_allclose(R_BS_from_rpy(n["mounting_rpy"]), R_SB.T, rtol=0,
                                       atol=4e-16)
        else:
            assert n["mounting_rpy"] is None and sp["R_BS_zyx_deg"] is None
    old["preproc"].pop("streams")
    new["preproc"].pop("streams")
    _old_to_new(old, new, name, ONECLICK_RENAMED)


def test_estimator_mounting_replaces_the_datasets() -> None:
    """``streams.<name>.lever_arm``/``mounting_rpy`` and ``imu.mounting_rpy`` replace the
    recorded mounting (as a scenario's sensor gives it: R_BS = zyx2R(yaw, pitch, roll)); a stream
    without them keeps the dataset's."""
    from navlab.data import Stream
    from navlab.processing.pipeline import _mounted

    R0 = zyx2R(0.1, 0.2, 0.3)
    dvl = Stream("dvl", "dvl_bottom_track", [0.0, 1.0], {"v_ES_S": np.zeros((2, 3))},
                 sigma=np.full((2, 3), 0.01), R_BS=R0, p_BS_B=[1.0, 2.0, 3.0])
    imu = Stream("imu", "imu", [0.01, 0.02], {"dt": np.full(2, 0.01),
                                              "dtheta": np.zeros((2, 3)),
                                              "dv": np.zeros((2, 3))})
    cfg = parse_config({"imu": {"mounting_rpy": ["180 deg", 0, 0]},
                        "streams": {"dvl": {"model": "dvl_bottom_track",
                                            "lever_arm": ["10 cm", 0, "-2 m"],
                                            "mounting_rpy": ["1 deg", "2 deg", "30 deg"]}}})
    out = _mounted(cfg, {"dvl": dvl, "imu": imu})
    np.testing.assert_array_equal(out["dvl"].p_BS_B, [0.1, 0.0, -2.0])
    np.testing.assert_allclose(out["dvl"].R_BS, zyx2R(30 * DEG, 2 * DEG, 1 * DEG), atol=1e-16)
    np.testing.assert_allclose(out["imu"].R_BS, np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    kept = _mounted(parse_config({"streams": {"dvl": {"model": "dvl_bottom_track"}}}),
                    {"dvl": dvl, "imu": imu})
    assert kept["dvl"] is dvl and kept["imu"] is imu
    np.testing.assert_array_equal(dvl.R_BS, R0)  # the dataset's stream is not changed
