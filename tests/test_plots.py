"""Plots a navigation engineer reads at a glance (navlab.plots): every property is checked on the
figure objects (no pixel comparisons) — units on every axis, yaw without ±180° jumps, lines
broken at gaps, robust y-limits, the true value of every block that has one, the withheld
reference drawn apart, the pure-INS curve — and the truth mapping and the pure INS against
independent references (the estimator's IMU compensation and measurement formulas, the
simulated truth)."""

from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest

from navlab import nvector as nv
from navlab.data import Dataset, Stream, Truth
from navlab.plots import results as rp
from navlab.plots.ins import free_inertial
from navlab.plots.lines import (
    apply_limits,
    gap_starts,
    line_xy,
    minmax_decimate,
    robust_limits,
    time_axis,
    unwrap_angle,
)
from navlab.plots.style import COLORS
from navlab.plots.truth import block_truth
from navlab.processing.result import Result, Solution
from navlab.report.errors import wrap_angle
from navlab.rotations import R2zyx, rotvec2R
from test_export import circle_truth, solution_from_truth

_UNIT = re.compile(r"\[[^\]]+\]")

# ------------------------------------------------------------------------- line helpers


def test_minmax_decimation_keeps_every_extreme():
    rng = np.random.default_rng(1)
    t = np.arange(100_003) * 0.01
    y = rng.normal(size=t.size)
    y[[17, 5000, 77_777]] = [50.0, -60.0, 40.0]  # single-sample spikes
    y[300:310] = np.nan
    td, yd = minmax_decimate(t, y, 4000)
    assert td.size <= 4004 and np.all(np.diff(td) >= 0)
    assert np.nanmax(yd) == 50.0 and np.nanmin(yd) == -60.0 and 40.0 in yd
    # each bin is drawn by exactly its minimum and maximum
    k = int(np.ceil(t.size / 2000))
    bins = y[: (t.size // k) * k].reshape(-1, k)
    pairs = yd[: 2 * bins.shape[0]].reshape(-1, 2)
    np.testing.assert_array_equal(np.min(pairs, axis=1), np.nanmin(bins, axis=1))
    np.testing.assert_array_equal(np.max(pairs, axis=1), np.nanmax(bins, axis=1))


def test_lines_break_at_gaps_only():
    t = np.concatenate([np.arange(0, 10, 0.1), np.arange(20, 30, 0.1)])
    y = np.sin(t)
    assert list(gap_starts(t)) == [99]
    x, v = line_xy(t, y)
    nan = np.flatnonzero(np.isnan(v))
    assert nan.size == 1 and 9.9 < x[nan[0]] < 20.0
    # jittered sampling (±40 %) is not a gap
    tj = np.cumsum(np.random.default_rng(2).uniform(0.06, 0.14, 500))
    assert gap_starts(tj).size == 0


def test_decimated_lines_keep_every_extreme_and_every_gap():
    """Display decimation of a long series with outages: each piece between gaps keeps its
    minimum and maximum (single-sample spikes, also at a piece's edge), the line is broken
    exactly once inside every gap and nowhere else, and every drawn point is a sample."""
    rng = np.random.default_rng(3)
    t = np.arange(200_000) * 0.01
    keep = ~(((t > 300) & (t < 340)) | ((t > 1200) & (t < 1201)) | ((t > 1700) & (t < 1800)))
    t = t[keep]
    y = rng.normal(size=t.size)
    gaps = gap_starts(t)
    assert gaps.size == 3
    spikes = [5, gaps[0], gaps[0] + 1, gaps[1] + 7, t.size - 1]  # edges of pieces too
    y[spikes] = [70.0, -80.0, 90.0, -65.0, 75.0]
    x, v = line_xy(t, y)
    assert x.size <= 4000 + 4 * (gaps.size + 1) and np.all(np.diff(x) >= 0)
    nan = np.flatnonzero(np.isnan(v))
    assert nan.size == gaps.size
    for i, g in zip(nan, gaps, strict=True):  # the break lies inside its gap
        assert t[g] < x[i] < t[g + 1]
    edges = np.concatenate([[0], gaps + 1, [t.size]])
    for k, (a, b) in enumerate(itertools.pairwise(edges)):
        lo = nan[k - 1] + 1 if k else 0
        hi = nan[k] if k < nan.size else x.size
        piece = v[lo:hi]
        assert piece.max() == y[a:b].max() and piece.min() == y[a:b].min(), k
        assert t[a] <= x[lo] and x[hi - 1] <= t[b - 1]
    ok = np.isfinite(v)
    i = np.searchsorted(t, x[ok])
    np.testing.assert_array_equal(t[i], x[ok])  # drawn points are samples ...
    np.testing.assert_array_equal(y[i], v[ok])  # ... with their own values
    # a gap-free short series is drawn as it is
    x2, v2 = line_xy(t[:100], y[:100])
    np.testing.assert_array_equal(x2, t[:100])
    np.testing.assert_array_equal(v2, y[:100])


def test_unwrap_ignores_nan_and_starts_on_the_principal_branch():
    true = np.linspace(0, 6 * np.pi, 200) + 3.0
    a = wrap_angle(true)
    a[50:60] = np.nan
    u = unwrap_angle(a)
    ok = np.isfinite(a)
    np.testing.assert_allclose(u[ok], true[ok], atol=1e-12)
    assert -np.pi < u[0] <= np.pi and np.isnan(u[55])


def test_robust_limits_ignore_a_start_transient():
    t = np.arange(0, 600, 1.0)
    y = 0.01 * np.sin(t / 30) + 5.0 * np.exp(-t / 5)  # converges from 5 to ±0.01
    lim = robust_limits([(t, y)])
    assert lim is not None and lim[1] < 0.1 and lim[0] > -0.1
    # without a transient the limits are left to matplotlib
    assert robust_limits([(t, 0.01 * np.sin(t / 30))]) is None
    # a dense series cannot outvote a sparse one: the union of per-series ranges is kept
    sparse = (t[::50], 0.05 + 0 * t[::50])
    assert robust_limits([(t, y), sparse])[1] > 0.05
    fig, ax = plt.subplots()
    n = apply_limits(ax, lim, [(t, y, "green")])
    assert n >= 1 and ax.get_ylim() == pytest.approx(lim)
    marks = [ln for ln in ax.lines if ln.get_marker() == "^"]
    assert marks and np.all(marks[0].get_xdata() < 40)  # marked where clipped: the start
    plt.close(fig)


def test_time_axis_names_the_gps_epoch():
    from navlab.io.gpstime import date2week_day

    week, day = date2week_day(2023, 7, 8)  # navlab's independent calendar → GPS week
    t0 = day * 86400.0 + 3600 * 10 + 60 * 12 + 4.0
    imu = Stream("imu", "imu", t0 + np.arange(1, 11) * 0.1,
                 {"dt": np.full(10, 0.1), "dtheta": np.zeros((10, 3)), "dv": np.zeros((10, 3))},
                 params={"gps_week": week, "time_system": "GPST seconds of week"})
    ax = time_axis(t0, {"imu": imu})
    assert "2023-07-08 10:12:04 GPST" in ax.label and ax.label.endswith("[s]")
    assert ax(t0 + 5.0) == 5.0
    assert "start" in time_axis(12.5).label and "[s]" in time_axis(12.5).label


# ------------------------------------------------------------------- a synthetic result


@pytest.fixture(scope="module")
def circle_run():
    """Circle at 10 m/s, radius 200 m (yaw crosses ±180° every lap) with an output gap from
    100 s to 150 s, a filter block with a start transient, a used GNSS stream, a withheld
    one and a compass."""
    rng = np.random.default_rng(5)
    t = np.concatenate([np.arange(0.0, 100.0, 0.5), np.arange(150.0, 400.0, 0.5)])
    M = t.size
    trans = 1e-3 * (1 + 200 * np.exp(-t / 10))[:, None] * np.ones((1, 3))
    sols = [solution_from_truth(t, dp_N=rng.normal(0, s, (M, 3)), dv_N=rng.normal(0, 0.1 * s,
                                                                                 (M, 3)),
                                drpy=rng.normal(0, 0.002, (M, 3)), sig=(s, 0.1 * s, 0.002),
                                sensors={"accel_bias": trans * f},
                                sigma_sensors={"accel_bias": 1e-4 * np.ones((M, 3))})
            for s, f in ((1.0, 1.0), (0.5, 0.0))]
    tg = np.arange(0.0, 400.0, 1.0)
    pg = circle_truth(tg)["p_EB_E"]
    S = np.broadcast_to(np.eye(3), (tg.size, 3, 3)).copy()
    e = rng.normal(0, 1, (tg.size, 3))
    inn = {"gnss": {"t": tg, "innovation": e, "S": S, "nis": np.sum(e * e, 1),
                    "accepted": np.ones(tg.size, bool), "threshold": np.full(tg.size, 20.0)}}
    res = Result(sols[0], sols[1], inn, {}, {}, {"accel_bias": ["x", "y", "z"]},
                 "streams: {gnss: {model: gnss_position}}")
    tt = np.arange(0.0, 400.0, 0.1)
    tr = circle_truth(tt)
    truth = Truth(tt, {k: tr[k] for k in ("n_EB_E", "z_EB", "v_EB_N", "R_NB")})
    gnss = Stream("gnss", "gnss_position", tg, {"p_ES_E": pg + e}, sigma=np.ones((tg.size, 3)))
    ref = Stream("gnss_withheld", "gnss_position", tg + 0.5,
                 {"p_ES_E": circle_truth(tg + 0.5)["p_EB_E"]}, sigma=np.ones((tg.size, 3)))
    comp = Stream("compass", "compass", tg, {"heading": circle_truth(tg)["yaw"]},
                  sigma=np.full((tg.size, 1), 0.01))
    return res, Dataset([gnss, ref, comp], truth=truth)


def _figures(res, ds):
    tr = ds.truth
    yield "track", rp.plot_track(res, tr, ds.streams)
    yield "position", rp.plot_position(res, tr, streams=ds.streams)
    yield "velocity", rp.plot_velocity(res, tr, streams=ds.streams)
    yield "attitude", rp.plot_attitude(res, tr, streams=ds.streams)
    yield "sigma", rp.plot_sigma(res)
    yield "sensor", rp.plot_sensor_errors(res, "accel_bias")
    yield "innovations", rp.plot_innovations(res, "gnss", kind="gnss_position")
    from navlab.report import truth_errors

    errs = {k: truth_errors(s, tr) for k, s in (("filter", res.filter),
                                                ("smoother", res.smoother))}
    for q in ("position", "velocity", "attitude"):
        yield f"error_{q}", rp.plot_errors(errs, q)


def test_every_axis_names_its_quantity_and_unit(circle_run):
    res, ds = circle_run
    for name, fig in _figures(res, ds):
        axes = fig.axes
        for ax in axes:
            lab = ax.get_ylabel()
            assert _UNIT.search(lab), (name, lab)
            assert not re.search(r"component|\[\d\]|^x$|^y$", lab), (name, lab)
        x = axes[-1].get_xlabel()
        assert _UNIT.search(x), (name, x)
        if name != "track":
            assert "time from" in x and "[s]" in x, (name, x)
        plt.close(fig)


def test_innovations_in_e_are_shown_north_east_down(circle_run):
    res, _ = circle_run
    fig = rp.plot_innovations(res, "gnss", kind="gnss_position")
    assert [ax.get_ylabel() for ax in fig.axes] == ["gnss north [m]", "gnss east [m]",
                                                    "gnss down [m]"]
    # the N components are R_NE e_E at the filter position
    f = res.filter
    e = res.innovations["gnss"]["innovation"]
    j = np.clip(np.searchsorted(f.t, res.innovations["gnss"]["t"]), 0, len(f.t) - 1)
    e_N = np.einsum("kji,kj->ki", nv.n_E2R_EN(f.n_EB_E[j]), e)
    y = fig.axes[0].lines[0].get_ydata()
    np.testing.assert_allclose(np.sort(y), np.sort(e_N[:, 0]))
    plt.close(fig)


def test_yaw_has_no_180_degree_jumps(circle_run):
    res, ds = circle_run
    raw = np.rad2deg(circle_truth(ds.truth.t)["yaw"])
    assert np.max(np.abs(np.diff(raw))) > 300  # the wrapped truth jumps ...
    fig = rp.plot_attitude(res, ds.truth, streams=ds.streams)
    yaw_ax = fig.axes[2]
    drawn = [ln for ln in yaw_ax.lines if len(ln.get_xdata()) > 10]
    assert len(drawn) >= 4  # truth, filter, smoother, compass
    for ln in drawn:  # ... the plotted curves do not (NaN: a gap), and all lie on one branch
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert np.nanmax(np.abs(np.diff(y))) < 90.0, ln.get_label()
        assert np.nanmax(y) > 360.0  # unwrapped over several laps
    truth_line = next(ln for ln in drawn if ln.get_label() == "truth")
    for ln in drawn:
        x = np.asarray(ln.get_xdata(), dtype=float)
        ok = np.isfinite(ln.get_ydata())
        ref = np.interp(x[ok], truth_line.get_xdata(), truth_line.get_ydata())
        assert np.max(np.abs(np.asarray(ln.get_ydata())[ok] - ref)) < 5.0, ln.get_label()
    plt.close(fig)


def test_no_line_is_joined_across_the_output_gap(circle_run):
    res, ds = circle_run
    t0 = res.filter.t[0]
    for fig in (rp.plot_position(res, ds.truth), rp.plot_sigma(res),
                rp.plot_sensor_errors(res, "accel_bias")):
        n_checked = 0
        for ax in fig.axes:
            for ln in ax.lines:
                if ln.get_color() not in (COLORS["filter"], COLORS["smoother"]):
                    continue
                x = np.asarray(ln.get_xdata(), dtype=float) + t0
                y = np.asarray(ln.get_ydata(), dtype=float)
                if x.size < 50:
                    continue
                ok = np.isfinite(y)
                # no segment between two finite points spans the gap 100 … 150 s
                assert not np.any((x[:-1] < 100.0) & (x[1:] >= 150.0) & ok[:-1] & ok[1:])
                assert np.any(~ok)  # broken by NaN
                n_checked += 1
        assert n_checked >= 3
        plt.close(fig)


def test_sensor_plot_limits_ignore_the_transient(circle_run):
    res, _ = circle_run
    fig = rp.plot_sensor_errors(res, "accel_bias")
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    # the filter starts at 0.2 m/s² (≈ 20 500 µg) and settles at 1e-3 m/s² (≈ 102 µg): the
    # axis shows the settled value, not the start
    assert hi < 1000 and lo < 102 < hi, (lo, hi)
    assert "[µg]" in ax.get_ylabel()
    marks = [ln for ln in ax.lines if ln.get_marker() == "^"]
    assert marks and all(np.all(np.asarray(m.get_xdata()) < 60) for m in marks)
    plt.close(fig)


def test_withheld_reference_is_drawn_unlike_used_measurements(circle_run):
    res, ds = circle_run
    for fig in (rp.plot_track(res, ds.truth, ds.streams),
                rp.plot_position(res, ds.truth, streams=ds.streams)):
        lines = fig.axes[0].lines
        used = [ln for ln in lines if ln.get_label() == "gnss"]
        ref = [ln for ln in lines if "withheld" in ln.get_label()]
        assert used and ref
        u, r = used[0], ref[0]
        assert u.get_color() == COLORS["measurement"]
        assert r.get_color() != u.get_color() and r.get_markerfacecolor() == "none"
        assert r.get_marker() != u.get_marker()
        plt.close(fig)


# ------------------------------------------------------------- simulated: truth and INS

_SCENARIO = {
    "name": "plots_truth", "seed": 3,
    "trajectory": {
        "start": {"lat": "59.5 deg", "lon": "10.5 deg", "height": "-50 m", "yaw": "170 deg",
                  "v_EB_B": {"value": [2, 0, 0], "unit": "m/s"}},
        "segments": [{"duration": "10 s"},
                     {"duration": "20 s", "omega_LB_B": {"value": [0, 0, 6], "unit": "deg/s"}},
                     {"duration": "10 s"}]},
    "imu": {"rate": "100 Hz", "preset": "perfect",
            "mounting_rpy": {"value": [10, -5, 30], "unit": "deg"},
            "gyro": {"bias": 200.0, "scale_factor": 3000.0, "misalignment": 2000.0},
            "accel": {"bias": 3000.0, "scale_factor": 3000.0, "misalignment": 2000.0}},
    "truth_rate": "100 Hz",
    "sensors": {
        "dvl": {"kind": "dvl_bottom_track", "times": {"rate": "2 Hz"},
                "errors": {"scale_sigma": "1 %", "bias_sigma": "1 cm/s",
                           "misalignment_sigma": "1 deg", "sigma": "5 mm/s"}},
        "dvlw": {"kind": "dvl_water_track", "times": {"rate": "1 Hz"},
                 "errors": {"scale_sigma": "1 %", "bias_sigma": "1 cm/s",
                            "current_N": {"value": [0.3, -0.2, 0.0], "unit": "m/s"}}},
        "depth": {"kind": "depth", "times": {"rate": "1 Hz"},
                  "errors": {"sigma": "5 cm", "bias": "0.4 m", "bias_sigma": "0.1 m",
                             "scale_sigma": "1 %"}},
        "compass": {"kind": "compass", "times": {"rate": "1 Hz"},
                    "errors": {"sigma": "0.5 deg", "gm_sigma": "2 deg", "gm_tau": "60 s",
                               "bias_sigma": "3 deg"}},
    },
}
_BLOCKS = {"gyro_bias": 3, "accel_bias": 3, "gyro_scale": 3, "accel_scale": 3,
           "gyro_misalignment": 6, "accel_misalignment": 6, "dvl.scale": 3, "dvl.bias": 3,
           "dvl.misalignment": 3, "dvlw.scale": 3, "dvlw.bias": 3, "current.v_EW_N": 3,
           "depth.bias": 1, "depth.scale": 1, "compass.bias": 1}


@pytest.fixture(scope="module")
def sim():
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    return simulate(parse_scenario(_SCENARIO))


def test_imu_truth_is_what_the_estimator_compensation_removes(sim):
    """With the mapped bias, scale factor and misalignment (in B), the estimator's own
    compensation turns the raw increments (rotated to B) back into the exact ones."""
    from navlab.ins.strapdown import Compensation, misalignment_from_angles

    ds = sim.dataset
    imu = ds.streams["imu"]
    T = {b: block_truth(b, ds) for b in ("gyro_bias", "accel_bias", "gyro_scale", "accel_scale",
                                         "gyro_misalignment", "accel_misalignment")}
    assert all(v is not None for v in T.values())
    assert np.ptp(T["gyro_bias"].values, axis=0).max() == 0  # constant in this scenario
    comp = Compensation(T["gyro_bias"].values[0], T["accel_bias"].values[0],
                        T["gyro_scale"].values, T["accel_scale"].values,
                        misalignment_from_angles(T["gyro_misalignment"].values),
                        misalignment_from_angles(T["accel_misalignment"].values))
    R_BS = imu.R_BS
    assert not np.allclose(R_BS, np.eye(3))
    dth, dv = comp.compensate(imu.fields["dt"], imu.fields["dtheta"] @ R_BS.T,
                              imu.fields["dv"] @ R_BS.T)
    t_imu = np.concatenate([[imu.t[0] - imu.fields["dt"][0]], imu.t])
    _, inc = sim.trajectory.simulate(t_imu)
    np.testing.assert_allclose(dth, inc.dtheta_IB_B, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dv, inc.dv_IB_B, rtol=0, atol=1e-10)


def test_aiding_truth_fits_the_estimator_measurement_models(sim):
    """Mapped DVL, depth and compass truths plugged into the models' formulas
    (docs/measurement_models.md) give the simulated measurement minus its white noise."""
    ds = sim.dataset
    errs = ds.truth.sensor_errors
    # DVL: v = (1 + s) R_mis v_true + b
    dvl, e = ds.streams["dvl"], errs["dvl"]
    s, b, m = (block_truth(f"dvl.{k}", ds).values for k in ("scale", "bias", "misalignment"))
    v = dvl.fields["v_ES_S"]
    v_true = v - e.arrays["v_ES_S"]
    np.testing.assert_allclose(v - e.arrays["white"],
                               (1 + s) * (v_true @ rotvec2R(m).T) + b, atol=1e-12)
    # depth: d = (1 + s) z + known + b (the model subtracts the stream's known bias)
    d, e = ds.streams["depth"].fields["depth"], errs["depth"]
    z = d - e.arrays["depth"]
    b, s = block_truth("depth.bias", ds).values, block_truth("depth.scale", ds).values
    known = ds.streams["depth"].params["bias"]
    assert known == pytest.approx(0.4)
    np.testing.assert_allclose(d - e.arrays["white"], (1 + s) * z + known + b, atol=1e-12)
    # compass: heading = yaw + b (+ white); the block is the bias and the Gauss–Markov part
    h, e = ds.streams["compass"].fields["heading"], errs["compass"]
    yaw = wrap_angle(h - e.arrays["heading"])
    bt = block_truth("compass.bias", ds)
    assert bt.t is not None and bt.values.shape == (h.size, 1)
    np.testing.assert_allclose(wrap_angle(h - e.arrays["white"] - yaw - bt.values[:, 0]), 0,
                               atol=1e-12)
    assert block_truth("current.v_EW_N", ds).values == pytest.approx([0.3, -0.2, 0.0])
    assert block_truth("usbl.bias", ds) is None and block_truth("gnss.bias", ds) is None


def _result_on_truth(sim, t_out):
    """A Result whose filter is the truth at ``t_out`` with every block of :data:`_BLOCKS`
    (IMU blocks at their true values in B, the others zero)."""
    tr = sim.dataset.truth
    i = np.searchsorted(tr.t, t_out)
    assert np.allclose(tr.t[i], t_out)
    n, z = tr.n_EB_E[i], np.reshape(tr.z_EB, -1)[i]
    yaw, pitch, roll = R2zyx(tr.R_NB[i])
    sensors, sig = {}, {}
    for b, nb in _BLOCKS.items():
        bt = block_truth(b, sim.dataset) if b in ("gyro_bias", "accel_bias", "gyro_scale",
                                                  "accel_scale", "gyro_misalignment",
                                                  "accel_misalignment") else None
        sensors[b] = bt.at(t_out) if bt is not None else np.zeros((t_out.size, nb))
        sig[b] = np.full((t_out.size, nb), 1e-6)
    lat, lon = nv.n_E2lat_lon(n)
    ones = np.ones((t_out.size, 3))
    sol = Solution(t_out, n, z, lat, lon, -z, tr.v_EB_N[i], roll, pitch, yaw, 0 * ones,
                   ones, 0.1 * ones, 0.01 * ones, sensors, sig)
    blocks = {"gyro_misalignment": ["xy", "xz", "yx", "yz", "zx", "zy"],
              "accel_misalignment": ["xy", "xz", "yx", "yz", "zx", "zy"],
              "current.v_EW_N": ["north", "east", "down"], "depth.bias": ["depth"],
              "depth.scale": ["depth"], "compass.bias": ["heading"]}
    return Result(sol, None, {}, {}, {}, blocks, "imu: {stream: imu}")


def test_true_value_drawn_for_every_block_that_has_one(sim):
    res = _result_on_truth(sim, np.arange(0.0, 40.0, 1.0))
    ds = sim.dataset
    for block in _BLOCKS:
        bt = block_truth(block, ds)
        assert bt is not None, block
        fig = rp.plot_sensor_errors(res, block, bt)
        assert len(fig.axes) == _BLOCKS[block]
        for ax in fig.axes:
            truth = [ln for ln in ax.lines if ln.get_label() == "truth"]
            assert truth and truth[0].get_color() == COLORS["truth"], (block, ax.get_ylabel())
            assert _UNIT.search(ax.get_ylabel()), ax.get_ylabel()
        plt.close(fig)
    fig = rp.plot_sensor_errors(res, "gyro_bias", block_truth("gyro_bias", ds))
    assert fig.axes[0].get_ylabel() == "gyro bias x [°/h]"
    y = fig.axes[0].lines[-1].get_ydata()  # the truth, converted to °/h
    b = block_truth("gyro_bias", ds).values[0, 0]
    assert np.nanmean(y) == pytest.approx(np.rad2deg(b) * 3600)
    plt.close(fig)


def test_report_shows_truth_for_every_block_with_truth(sim, tmp_path):
    from navlab.report import make_report

    res = _result_on_truth(sim, np.arange(0.0, 40.0, 1.0))
    rep = make_report(res, tmp_path, dataset=sim.dataset)
    html = rep.index.read_text()
    for block in _BLOCKS:
        assert f"Estimated {block} with ±σ and its true value" in html, block


def test_pure_ins_follows_the_truth_with_true_compensation(sim):
    """From the true state and with the IMU errors compensated exactly, the navigation
    equations alone stay on the simulated truth (40 s, turning, mounted IMU)."""
    res = _result_on_truth(sim, np.arange(0.0, 40.0, 1.0))
    ins = free_inertial(res, sim.dataset)
    assert ins is not None and ins.imu == "imu"
    tr = sim.dataset.truth
    i = np.searchsorted(tr.t, ins.t)
    d = nv.delta(tr.n_EB_E[i], ins.n_EB_E, np.reshape(tr.z_EB, -1)[i], ins.z_EB).p_AB_N
    assert np.max(np.abs(d)) < 0.02, np.max(np.abs(d))
    assert np.max(np.abs(ins.v_EB_N - tr.v_EB_N[i])) < 2e-3
    yaw = R2zyx(tr.R_NB[i])[0]
    assert np.max(np.abs(wrap_angle(ins.yaw - yaw))) < 1e-5
    # without the compensation it drifts: the curve shows the IMU's errors
    raw = _result_on_truth(sim, np.arange(0.0, 40.0, 1.0))
    raw.filter.sensors = {}
    drift = free_inertial(raw, sim.dataset)
    d = nv.delta(tr.n_EB_E[i], drift.n_EB_E, np.reshape(tr.z_EB, -1)[i], drift.z_EB).p_AB_N
    assert np.max(np.abs(d[:, :2])) > 5.0
    # drawn in magenta, not part of the limits: the position axes follow the truth
    fig = rp.plot_position(raw, tr, ins=drift)
    assert any(ln.get_color() == COLORS["ins"] for ln in fig.axes[0].lines)
    lo, hi = fig.axes[2].get_ylim()
    assert hi - lo < 1.0  # the truth's constant height, not the diverging INS
    plt.close(fig)


# ---------------------------------------------------------------------------- backend


def test_importing_navlab_keeps_the_users_backend():
    code = ("import matplotlib, sys\n"
            "import navlab, navlab.plots, navlab.plots.results, navlab.report, navlab.cli\n"
            "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "MPLBACKEND": "svg"}, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["svg", "False"], r.stdout


def test_saving_uses_no_pyplot_figure(circle_run, tmp_path):
    res, ds = circle_run
    before = plt.get_fignums()
    rp.plot_attitude(res, ds.truth, path=tmp_path / "a.png")
    assert plt.get_fignums() == before and (tmp_path / "a.png").stat().st_size > 10_000


def _pixels(data: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))


def test_png_writer_gives_the_pixels_of_savefig(circle_run):
    """The report's PNG writer (Agg canvas, RGB, zlib level 1) stores exactly the pixels of
    matplotlib's ``savefig`` at the same dpi (whose alpha channel is opaque)."""
    import io

    from navlab.plots.style import DPI, new_figure, png_bytes

    res, _ = circle_run
    fig, axes = new_figure(3, 1, title="t", size=(10.0, 8.0))
    for ax, y in zip(axes, np.asarray(res.filter.v_EB_N).T, strict=True):
        ax.plot(*line_xy(res.filter.t, y), color="green", label="filter")
        ax.set_ylabel("v [m/s]")
    fig.legend()
    mine = png_bytes(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    ref = _pixels(buf.getvalue())
    assert np.all(ref[..., 3] == 255)
    np.testing.assert_array_equal(_pixels(mine), ref)


def test_reused_figures_draw_what_new_figures_draw(circle_run, tmp_path):
    """Inside ``reused_figures`` every figure of a layout is drawn on the figure saved before
    (axes and ticks made once): each PNG is pixel for pixel the one of a new figure, in an
    order that goes through log scales, fixed limits, legends and off-scale marks."""
    from navlab.plots.style import reused_figures
    from navlab.report import truth_errors

    res, ds = circle_run
    tr = ds.truth
    errs = {k: truth_errors(s, tr) for k, s in (("filter", res.filter),
                                                ("smoother", res.smoother))}
    plots = [("sigma", rp.plot_sigma, (res,), {}),
             ("position", rp.plot_position, (res, tr), {"streams": ds.streams}),
             ("sensor", rp.plot_sensor_errors, (res, "accel_bias"), {}),
             ("attitude", rp.plot_attitude, (res, tr), {"streams": ds.streams}),
             ("innovations", rp.plot_innovations, (res, "gnss"), {"kind": "gnss_position"}),
             ("error_attitude", rp.plot_errors, (errs, "attitude"), {}),
             ("sigma2", rp.plot_sigma, (res,), {}),
             ("track", rp.plot_track, (res, tr, ds.streams), {}),
             ("velocity", rp.plot_velocity, (res, tr), {"streams": ds.streams})]
    for sub in ("new", "reused"):
        (tmp_path / sub).mkdir()
    for name, fn, a, kw in plots:
        fn(*a, path=tmp_path / "new" / f"{name}.png", **kw)
    with reused_figures():
        for name, fn, a, kw in plots:
            fn(*a, path=tmp_path / "reused" / f"{name}.png", **kw)
    for name, *_ in plots:
        new = _pixels((tmp_path / "new" / f"{name}.png").read_bytes())
        reused = _pixels((tmp_path / "reused" / f"{name}.png").read_bytes())
        assert new.shape == reused.shape and np.array_equal(new, reused), name


def test_a_registered_kind_gets_its_truth_and_units_from_the_registry():
    """A kind registered from a test alone: the block's truth key and the display unit come
    from the registry (its ``truth_keys`` and the unit of its measurement field)."""
    from navlab import sensors
    from navlab.data import FieldSpec, Series
    from navlab.plots.quantities import block_display, innovation_display

    toy = sensors.SensorKind("toy_alt", "altimeter height", required=(FieldSpec("height"),),
                             measurement=("height",), truth_keys={"bias": "offset"})
    sensors.register(toy)
    try:
        t = np.arange(5.0)
        alt = Stream("alt", "toy_alt", t, {"height": np.full(5, 10.3)},
                     sigma=np.full((5, 1), 0.1))
        truth = Truth(t, {"n_EB_E": np.tile([1.0, 0, 0], (5, 1)), "z_EB": np.full(5, -10.0)})
        truth.sensor_errors = {"alt": Series(t, {"height": np.full(5, 0.3)},
                                             attrs={"offset": 0.25}, name="errors.alt")}
        ds = Dataset([alt], truth=truth)
        bt = block_truth("alt.bias", ds)
        assert bt is not None and bt.t is None and bt.values == pytest.approx([0.25])
        assert block_display("alt.bias", ["height"], 1, "toy_alt").labels == ("alt bias [m]",)
        assert innovation_display("alt", "toy_alt", 1)[1].labels == ("alt [m]",)
    finally:
        sensors.unregister("toy_alt")
