"""The documented Python API (docs/python_api.md) and the result tables
(``Result.to_dataframe``, ``Result.to_xarray``, :mod:`navlab.processing.tables`).

References: the doc's own code blocks, run as one script; hand-built solutions whose values
are known; calendar GPS times from :func:`navlab.io.gpstime.datetime2week_sow` and RTKLIB's
own week column (tests/data/sample_xyz_week.pos).
"""

from __future__ import annotations

import datetime as dt
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from navlab.data import Dataset, Stream
from navlab.export import CSV_HEADER
from navlab.io.gpstime import datetime2week_sow
from navlab.processing.result import Result, Solution
from navlab.processing.tables import gps_datetime, gps_week

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"


def test_the_docs_code_runs(tmp_path, monkeypatch):
    """Every ```python block of docs/python_api.md, in order, in one namespace, in an empty
    folder (the doc must not need files it does not make)."""
    import matplotlib

    matplotlib.use("Agg")  # the doc plots; no display here
    text = (ROOT / "docs" / "python_api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 5
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "python_api_doc"}
    for i, code in enumerate(blocks):
        exec(compile(code, f"docs/python_api.md block {i + 1}", "exec"), ns)
    # what the doc shows holds: the shipped pair fits, the careless configuration is flagged
    assert ns["fit_warnings"](ns["result"], ns["dataset"].truth) == []
    assert any("smoother − filter" in w for w in ns["fit_warnings"](ns["overconfident"],
                                                                    ns["dataset"].truth))
    assert list(tmp_path.iterdir()) == [], "the doc's code wrote files"
    matplotlib.pyplot.close("all")


# --------------------------------------------------------------------------- tables


def _result(t, week=None) -> Result:
    M = len(t)
    k = np.arange(M, dtype=float)
    lat, lon = np.radians(60.0 + 1e-4 * k), np.radians(10.0 - 2e-4 * k)
    sol = Solution(
        t=np.asarray(t, dtype=float), n_EB_E=np.zeros((M, 3)), z_EB=-(100.0 + k),
        lat=lat, lon=lon, height=100.0 + k, v_EB_N=np.column_stack([k, 2 * k, -k]),
        roll=np.radians(1.0 + 0 * k), pitch=np.radians(-2.0 + 0 * k), yaw=np.radians(170 + k),
        omega_IB_B=np.tile([0.1, 0.2, 0.3], (M, 1)),
        sigma_p_EB_N=np.tile([1.0, 2.0, 3.0], (M, 1)),
        sigma_v_EB_N=np.tile([0.1, 0.2, 0.3], (M, 1)),
        sigma_rpy=np.tile(np.radians([0.1, 0.2, 0.5]), (M, 1)),
        sensors={"gyro_bias": np.tile([1e-5, 2e-5, 3e-5], (M, 1)), "dvl.scale": 1e-3 * k[:, None]},
        sigma_sensors={"gyro_bias": np.full((M, 3), 1e-6), "dvl.scale": np.full((M, 1), 1e-4)})
    meta = {} if week is None else {"gps_week": week}
    return Result(sol, sol, blocks={"pos": ["x", "y", "z"], "gyro_bias": ["x", "y", "z"],
                                    "dvl.scale": ["s"]}, meta=meta)


def test_dataframe_columns_units_and_values():
    """The CSV export's 19 names in its order (time as the index), the sensor blocks after them,
    degrees where the CSV has degrees, SI elsewhere; indexed by seconds without a GPS week."""
    res = _result([10.0, 10.2, 10.4])
    df = res.to_dataframe("smoother")
    csv = CSV_HEADER.split(",")
    assert df.index.name == "time_s" and list(df.columns[:18]) == csv[1:]
    np.testing.assert_array_equal(df.index.to_numpy(), [10.0, 10.2, 10.4])
    assert list(df.columns[18:]) == ["gyro_bias.x", "sd_gyro_bias.x", "gyro_bias.y",
                                     "sd_gyro_bias.y", "gyro_bias.z", "sd_gyro_bias.z",
                                     "dvl.scale.s", "sd_dvl.scale.s"]
    np.testing.assert_allclose(df["lat_deg"], 60.0 + 1e-4 * np.arange(3), rtol=0, atol=1e-12)
    np.testing.assert_allclose(df["yaw_deg"], [170.0, 171.0, 172.0], atol=1e-12)
    np.testing.assert_allclose(df["sd_yaw_deg"], 0.5, atol=1e-12)
    np.testing.assert_allclose(df["vel_e_mps"], [0.0, 2.0, 4.0])
    np.testing.assert_allclose(df["sd_down_m"], 3.0)
    np.testing.assert_allclose(df["gyro_bias.z"], 3e-5)
    u = df.attrs["units"]
    assert (u["lat_deg"], u["sd_vel_n_mps"], u["gyro_bias.x"], u["dvl.scale.s"]) == (
        "deg", "m/s", "rad/s", "SI")
    assert df.attrs["gps_week"] is None and df.attrs["solution"] == "smoother"
    with pytest.raises(ValueError, match="solution must be"):
        res.to_dataframe("smoothed")


def test_gps_time_index_matches_the_calendar():
    """With the week known the index is GPST: a calendar time → (week, sow) by
    ``datetime2week_sow`` → the result → the same calendar time, also past a week rollover
    (t continuous beyond 604 800 s), from the argument or ``meta['gps_week']``."""
    week, sow = datetime2week_sow(2024, 2, 29, 23, 59, 58.25)
    t = [sow, sow + 2.0, sow + 86400.0 * 3]  # + 3 days: past Saturday midnight, next week
    df = _result(t, week).to_dataframe("filter")
    assert df.index.name == "gps_time"
    got = [x.to_pydatetime() for x in df.index]
    ref = dt.datetime(2024, 2, 29, 23, 59, 58, 250000)
    assert got == [ref, ref + dt.timedelta(seconds=2), ref + dt.timedelta(days=3)]
    assert df["time_s"].iloc[2] > 604800.0
    assert datetime2week_sow(2024, 3, 3, 23, 59, 58.25)[0] == week + 1  # it did roll over
    df2 = _result(t).to_dataframe("filter", gps_week=week)
    assert (df2.index == df.index).all() and df2.attrs["gps_week"] == week
    np.testing.assert_array_equal(gps_datetime(np.array([0.0]), 0), [np.datetime64(
        "1980-01-06T00:00:00", "ns")])
    with pytest.raises(ValueError, match="week must be"):
        gps_datetime(np.zeros(1), -1)


def test_gps_week_of_an_imported_dataset():
    """The week of RTKLIB's own week column; a simulation has none; disagreeing streams are an
    error naming them."""
    from navlab.io import read_pos

    imp = read_pos(DATA / "sample_xyz_week.pos")
    ds = Dataset(streams=list(imp.streams.values()))
    assert gps_week(ds) == 2374  # the file's first epoch: week 2374, 604799 s
    first = next(iter(imp.streams.values()))
    assert first.t[0] == pytest.approx(604799.0)
    other = Stream("other", "gnss_position", np.array([0.0]), {"p_ES_E": np.ones((1, 3))},
                   sigma=np.ones((1, 3)), params={"gps_week": 2000})
    with pytest.raises(ValueError, match=r"different params\[.gps_week.\].*other: 2000"):
        gps_week(Dataset(streams=[*imp.streams.values(), other]))
    assert gps_week(Dataset(streams=[Stream("a", "gnss_position", np.array([0.0]),
                                            {"p_ES_E": np.ones((1, 3))},
                                            sigma=np.ones((1, 3)))])) is None


def test_xarray_dataset_dims_coords_units():
    """Vectors on labelled dimensions; the values equal the DataFrame's; units in attrs; the
    GPST coordinate when the week is known; the result round-trips through HDF5 with its week."""
    week, sow = datetime2week_sow(2025, 7, 8, 19, 34, 18.5)
    res = _result([sow, sow + 0.2, sow + 0.4], week)
    xs = res.to_xarray("smoother")
    df = res.to_dataframe("smoother")
    assert dict(xs.sizes) == {"time": 3, "ned": 3, "rpy": 3, "xyz": 3,
                              "gyro_bias_component": 3, "dvl.scale_component": 1}
    assert (xs.time.values == df.index.values).all()
    np.testing.assert_array_equal(xs.time_s.values, df["time_s"].to_numpy())
    np.testing.assert_allclose(xs.sigma_p_EB_N.sel(ned="east").values, df["sd_east_m"])
    np.testing.assert_allclose(xs.euler.sel(rpy="yaw").values, df["yaw_deg"])
    np.testing.assert_allclose(xs["gyro_bias"].sel(gyro_bias_component="y").values,
                               df["gyro_bias.y"])
    assert xs.v_EB_N.attrs["units"] == "m/s" and xs.lat.attrs["units"] == "deg"
    assert xs["sd_dvl.scale"].attrs["units"] == "SI" and xs.attrs["gps_week"] == week
    assert "gps_week" not in _result([0.0, 1.0]).to_xarray().attrs


def test_gps_week_survives_the_result_file(tmp_path):
    week, sow = datetime2week_sow(2025, 7, 8, 19, 34, 18.5)
    res = _result([sow, sow + 0.2], week)
    back = Result.read(res.write(tmp_path / "r.h5"))
    assert int(back.meta["gps_week"]) == week
    assert (back.to_dataframe().index == res.to_dataframe().index).all()


def test_pandas_and_xarray_are_not_imported_with_navlab():
    """Optional: importing navlab, the result and tables modules, the CLI loads neither."""
    code = ("import sys, navlab, navlab.processing.result, navlab.processing.tables, navlab.cli;"
            "bad = [m for m in ('pandas', 'xarray') if m in sys.modules]; print(bad); "
            "sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
