"""Format version 1 → 2: files written by the old code are read with the documented, logged
renames (navlab.data.migrate); old names in user files are errors naming the new name.

``tests/data/format_v1/dataset.h5`` and ``result.h5`` were written by navlab de53b02 (format
version 1) with ``tests/data/format_v1/make_v1.py``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import h5py
import numpy as np
import pytest

import navlab.data as nd
from navlab.data.migrate import V1_ACCEL, V1_FIELDS, V1_KINDS

V1 = Path(__file__).parent / "data" / "format_v1"


def _raw(path: Path, name: str) -> np.ndarray:
    with h5py.File(path) as f:
        return f[name][()]


def test_a_version_1_dataset_reads_with_the_new_names(caplog):
    path = V1 / "dataset.h5"
    with caplog.at_level(logging.WARNING, logger="navlab.data"):
        ds = nd.read_dataset(path)
    assert ds.header["format_version"] == 1
    kinds = {n: s.kind for n, s in ds.streams.items()}
    assert kinds == {"dvl": "dvl_bottom_track", "dvl_water": "dvl_water_track",
                     "gnss": "gnss_position", "gnss_velocity": "gnss_velocity", "imu": "imu",
                     "usbl": "usbl"}
    # every renamed field holds the file's array under its old name, bit for bit
    old = {"dvl": "v_S", "dvl_water": "v_S", "gnss": "p_EB_E", "gnss_velocity": "v_EB_E",
           "usbl": "p_EB_E"}
    new = {"dvl": "v_ES_S", "dvl_water": "v_WS_S", "gnss": "p_ES_E",
           "gnss_velocity": "v_ES_E", "usbl": "p_ES_E"}
    for name, f in old.items():
        s = ds.streams[name]
        assert next(iter(s.fields)) == new[name] and f not in s.fields
        assert s.sigma_fields == (new[name],)
        np.testing.assert_array_equal(s.fields[new[name]], _raw(path, f"streams/{name}/fields/{f}"))
        np.testing.assert_array_equal(ds.truth.sensor_errors[name].arrays[new[name]],
                                      _raw(path, f"truth/sensor_errors/{name}/{f}"))
    imu = ds.truth.sensor_errors["imu"]
    np.testing.assert_array_equal(imu.arrays["accel_bias"],
                                  _raw(path, "truth/sensor_errors/imu/acc_bias"))
    assert {"accel_scale", "accel_matrix", "gyro_scale"} <= set(imu.attrs)
    assert not any(k.startswith("acc_") for k in (*imu.arrays, *imu.attrs))
    # the migration is logged once, naming the file and each rename
    (msg,) = [r.getMessage() for r in caplog.records if "format version 1" in r.getMessage()]
    assert str(path) in msg and "docs/dataset_format.md" in msg
    for needle in ("kind 'dvl' → 'dvl_bottom_track'", "field 'v_S' → 'v_WS_S'",
                   "field 'p_EB_E' → 'p_ES_E'", "'acc_bias' → 'accel_bias'"):
        assert needle in msg


def test_writing_a_migrated_dataset_gives_a_version_2_file(tmp_path, caplog):
    ds = nd.read_dataset(V1 / "dataset.h5")
    nd.write_dataset(tmp_path / "v2.h5", ds)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="navlab.data"):
        back = nd.read_dataset(tmp_path / "v2.h5")
    assert back.header["format_version"] == nd.FORMAT_VERSION == 2
    assert not [r for r in caplog.records if "format version" in r.getMessage()]
    with h5py.File(tmp_path / "v2.h5") as f:
        assert f["streams/dvl"].attrs["kind"] == "dvl_bottom_track"
        assert "v_ES_S" in f["streams/dvl/fields"]
    assert nd.identical(back, ds)
    # a time window of a version-1 file is migrated too
    part = nd.read_dataset(V1 / "dataset.h5", t0=5.0, t1=10.0, streams=["gnss"])
    assert list(part.streams["gnss"].fields) == ["p_ES_E"] and part.streams["gnss"].n == 5


def test_a_version_1_result_reads_with_accel_blocks(tmp_path):
    from navlab.processing.result import Result
    from navlab.report import make_report

    res = Result.read(V1 / "result.h5")
    for sol in (res.filter, res.smoother):
        assert {"accel_bias", "accel_scale", "accel_misalignment", "dvl.scale"} <= set(
            sol.sensors)
        assert not any(b.startswith("acc_") for b in sol.sensors)
        np.testing.assert_array_equal(sol.sensors["accel_bias"],
                                      _raw(V1 / "result.h5", "filter/x_acc_bias")
                                      if sol is res.filter else
                                      _raw(V1 / "result.h5", "smoother/x_acc_bias"))
    assert "accel_bias" in res.blocks and "acc_bias" not in res.blocks
    files = make_report(res, tmp_path / "report", dataset=V1 / "dataset.h5")
    assert files.summary["dataset_matches_result"] is True
    assert "sensor_accel_bias.png" in files.summary["plots"]


def test_the_migration_tables_are_the_registry_renames():
    from navlab import sensors

    for old, new in V1_KINDS.items():
        assert sensors.renamed_kind(old) == new
    for kind, fields in V1_FIELDS.items():
        k = sensors.get(kind)
        for old, new in fields.items():
            assert k.renamed[old] == new and new in k.stream.specs
    imu = sensors.get("imu").truth_keys
    assert {V1_ACCEL["acc_bias"], V1_ACCEL["acc_scale"]} <= set(imu.values())


# ---------------------------------------------------------------------------------------------
# old names in user files: errors naming the new name


def test_old_kind_in_a_scenario_names_the_new_kind():
    from navlab.sim.scenario import ScenarioError, parse_scenario

    scn = {"name": "x", "trajectory": {"start": {"lat": "1 deg", "lon": "2 deg"},
                                       "segments": [{"duration": "1 s"}]},
           "imu": {"rate": "10 Hz"},
           "sensors": {"d": {"kind": "dvl", "times": {"rate": "1 Hz"}}}}
    with pytest.raises(ScenarioError, match=r"sensors\.d\.kind: .*kind 'dvl' is now called "
                                            r"'dvl_bottom_track': write kind: dvl_bottom_track"):
        parse_scenario(scn)
    scn["sensors"]["d"]["kind"] = "dvl_water"
    with pytest.raises(ScenarioError, match="'dvl_water' is now called 'dvl_water_track'"):
        parse_scenario(scn)


def test_old_model_name_in_an_estimator_config_names_the_new_name(tmp_path):
    from navlab.estimation.models import get_model
    from navlab.processing.config import ConfigError, parse_config
    from navlab.processing.pipeline import run_estimator

    with pytest.raises(KeyError, match="'dvl' is now called 'dvl_bottom_track': write model: "
                                       "dvl_bottom_track"):
        get_model("dvl")
    cfg = parse_config({"dataset": str(V1 / "dataset.h5"), "streams": {"dvl": {"model": "dvl"}},
                        "init": {"mode": "truth"}})
    # at the configuration boundary the old name is an input error (exit 2), naming the field
    with pytest.raises(ConfigError, match=r"streams\.dvl.*write model: dvl_bottom_track"):
        run_estimator(cfg)


def test_old_names_in_streams_and_text_formats_name_the_new_name():
    from pydantic import ValidationError

    from navlab.io.columns import TextFormat

    with pytest.raises(nd.DatasetError, match="sensor kind 'dvl' is now called "
                                              "'dvl_bottom_track'"):
        nd.Stream("d", "dvl", [0.0], {"v_S": [[1.0, 0, 0]]})
    with pytest.raises(nd.DatasetError, match="field 'p_EB_E' of kind 'gnss_position' is now "
                                              "called 'p_ES_E'"):
        nd.Stream("g", "gnss_position", [0.0], {"p_EB_E": [[1.0, 2, 3]]})
    with pytest.raises(nd.DatasetError, match="field 'v_S' of kind 'dvl_water_track' is now "
                                              "called 'v_WS_S'"):
        nd.Stream("w", "dvl_water_track", [0.0], {"v_S": [[1.0, 0, 0]]})
    with pytest.raises(ValidationError, match="'dvl' is now called 'dvl_bottom_track'"):
        TextFormat.model_validate({"kind": "dvl", "time": {"column": 1},
                                   "fields": {"v_ES_S": {"columns": [2, 3, 4]}}})
    with pytest.raises(ValidationError, match=r"fields\.sigma_p_EB_N: this source field of kind "
                                              r"'gnss_position' is now called 'sigma_p_ES_N'"):
        TextFormat.model_validate({"kind": "gnss_position", "time": {"column": 1},
                                   "fields": {"p_ES_E": {"columns": [2, 3, 4]},
                                              "sigma_p_EB_N": {"columns": [5, 6, 7]}}})
