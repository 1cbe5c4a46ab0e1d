"""Pre-processing (navlab.preproc) on synthetic data with known answers, and on drive_0708."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console
from scipy.stats import chi2

from navlab.data import DatasetError, Stream
from navlab.io import read_pos, read_text
from navlab.preproc import (
    apply_mounting,
    check_stream_time,
    check_time,
    detect_static,
    detect_wild_points,
    loo_innovations,
    moving_variance,
    set_mounting,
    shift_time,
)
from navlab.rotations import zyx2R

SHARED = (Path(__file__).parents[2] / ".." / "shared" / "data" / "drive_0708").resolve()
if not SHARED.is_dir():
    SHARED = (Path(__file__).parents[1] / ".." / "shared" / "data" / "drive_0708").resolve()
needs_drive = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"real recording not found at {SHARED} (../shared/data absent)")


def _printable(rep) -> None:
    d = rep.as_dict()
    json.dumps(d)  # plain Python only
    buf = io.StringIO()
    Console(file=buf, width=120).print(rep)
    assert rep.step in buf.getvalue()
    assert rep.step in str(rep)


# ----------------------------------------------------------------------------- time checks


def test_time_statistics_jitter_and_gaps():
    rng = np.random.default_rng(0)
    dt = 0.01 + rng.uniform(-0.001, 0.001, 1000)
    dt[[100, 500]] = [0.2, 0.5]  # two gaps
    t = np.cumsum(dt)
    keep, rep = check_time(t, gap_factor=5.0)
    # t[k] − t[k−1] = dt[k]: the gaps end at rows 100 and 500
    assert rep.ok is False and list(rep.gap_rows) == [100, 500]
    np.testing.assert_allclose(rep.gap_duration, [0.2, 0.5])
    np.testing.assert_allclose(rep.gap_start, t[[99, 499]])
    assert rep.median_dt == pytest.approx(0.01, abs=1e-4)
    # uniform jitter ±1 ms: std = 2 ms/√12 (1000 samples: ±5 % tolerance is > 3σ of the estimate)
    d = np.delete(np.diff(t), [99, 499])
    assert np.std(d) == pytest.approx(0.002 / math.sqrt(12), rel=0.05)
    assert rep.dt_min >= 0.009 and keep.size == 1000
    _printable(rep)


def test_time_policies_known_answers():
    t = np.array([0.0, 1.0, 1.0, 2.0, 1.5, 3.0, 3.0])
    v = np.array([[0], [1], [1], [2], [9], [3], [4]], float)
    lines = np.arange(10, 17)
    with pytest.raises(DatasetError, match=r"line 12.*duplicates the time 1\.0 of line 11"):
        check_time(t, lines=lines, source="x.csv")
    with pytest.raises(DatasetError, match="row 2"):
        check_time(t)
    keep, rep = check_time(t, policy=("drop_exact_duplicates", "drop_backwards"), values=v)
    # exact duplicate (row 2) goes; the backwards row 4 goes; row 6 has t=3 but other values:
    # not an exact duplicate, and 'drop_backwards' drops it too (not after the max so far)
    assert list(keep) == [0, 1, 3, 5] and list(rep.dropped_rows) == [2, 4, 6]
    keep, rep = check_time(t, policy=("sort", "drop_duplicates"), values=v)
    assert list(t[keep]) == [0.0, 1.0, 1.5, 2.0, 3.0] and rep.n_conflicting_duplicates == 1
    assert rep.n_duplicates == 2 and rep.n_backwards == 1
    with pytest.raises(DatasetError, match="after the repairs"):
        check_time(t, policy="drop_exact_duplicates", values=v)
    with pytest.raises(ValueError, match="unknown time policy"):
        check_time(t, policy="magic")


def test_check_stream_time_repairs_a_broken_stream():
    t = np.array([0.0, 0.2, 0.1, 0.3])
    s = Stream("d", "depth", t, {"depth": np.array([1.0, 3.0, 2.0, 4.0])}, validate=False)
    fixed, rep = check_stream_time(s, policy="sort")
    np.testing.assert_allclose(fixed.t, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(fixed.fields["depth"], [1.0, 2.0, 3.0, 4.0])
    assert rep.n_moved == 2 and rep.n_out == 4


# ----------------------------------------------------------------------------- mounting


def _imu(n: int = 5) -> Stream:
    rng = np.random.default_rng(3)
    return Stream("imu", "imu", np.arange(1, n + 1) * 0.01,
                  {"dt": np.full(n, 0.01), "dtheta": rng.normal(size=(n, 3)) * 1e-3,
                   "dv": rng.normal(size=(n, 3)) * 1e-2})


def test_time_offset_mounting_and_lever_arm():
    s = _imu()
    s2, rep = shift_time(s, -0.125)
    np.testing.assert_allclose(s2.t, s.t - 0.125)
    s3, _ = shift_time(s2, 0.025)
    assert s3.params["time_offset_applied"] == pytest.approx(-0.1)
    np.testing.assert_allclose(s.t, np.arange(1, 6) * 0.01)  # input untouched
    R_SB = zyx2R(math.radians(185.35), math.radians(-6.79), math.radians(180.0))
    s4, _ = set_mounting(s, R_BS=R_SB.T, p_BS_B=[0.0, -0.05, 0.0])
    np.testing.assert_allclose(s4.R_BS, R_SB.T)
    np.testing.assert_allclose(s4.fields["dv"], s.fields["dv"])  # recorded, not applied
    s5, rep = apply_mounting(s4)
    np.testing.assert_allclose(s5.R_BS, np.eye(3))
    for k in range(s.n):  # x_B = R_BS x_S
        np.testing.assert_allclose(s5.fields["dv"][k], R_SB.T @ s.fields["dv"][k])
        np.testing.assert_allclose(s5.fields["dtheta"][k], R_SB.T @ s.fields["dtheta"][k])
    np.testing.assert_allclose(s5.params["R_BS_applied"], R_SB.T)
    _printable(rep)
    with pytest.raises(DatasetError, match="R_BS"):
        set_mounting(s, R_BS=np.diag([1.0, 1.0, -1.0]))


def test_apply_mounting_rotates_dvl_covariance():
    R = zyx2R(0.3, -0.2, 0.1)
    sig = np.array([[0.01, 0.02, 0.03], [0.02, 0.02, 0.05]])
    v = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    s = Stream("dvl", "dvl_bottom_track", [0.0, 1.0], {"v_ES_S": v}, sigma=sig, R_BS=R)
    s2, _ = apply_mounting(s)
    for k in range(2):
        np.testing.assert_allclose(s2.cov[k], R @ np.diag(sig[k] ** 2) @ R.T, atol=1e-15)
        np.testing.assert_allclose(s2.fields["v_ES_S"][k], R @ s.fields["v_ES_S"][k])


# ----------------------------------------------------------------------------- wild points


def test_loo_innovations_exact_for_polynomials():
    t = np.cumsum(np.random.default_rng(1).uniform(0.2, 0.3, 50))
    x = np.c_[1 + 2 * t - 0.5 * t**2, 3 * t, np.full_like(t, 7.0)]
    e = loo_innovations(t, x, np.ones(t.size, bool), 3, 2)
    assert np.isfinite(e).all() and np.abs(e).max() < 1e-9  # ends: one-sided fits
    used = np.ones(t.size, bool)
    used[10] = False
    x2 = x.copy()
    x2[10] += 5.0
    e2 = loo_innovations(t, x2, used, 3, 2)
    assert e2[10, 0] == pytest.approx(5.0) and np.abs(np.delete(e2, 10, 0)).max() < 1e-9


def _gnss_track(n: int = 2000, noise: float = 0.01, seed: int = 5):
    """4 Hz antenna track at 40°N: a circle of 80 m radius at 10 m/s, 1 cm noise, in ECEF."""
    from navlab.io.geodetic import lat_lon_height2p_EB_E
    from navlab.nvector import lat_lon2n_E, n_E2R_EN

    rng = np.random.default_rng(seed)
    t = 1000.0 + 0.25 * np.arange(n)
    w = 10.0 / 80.0
    ned = np.c_[80 * np.sin(w * t), 80 * (1 - np.cos(w * t)), 0.2 * np.sin(0.05 * t)]
    ned += rng.normal(scale=noise, size=ned.shape)
    lat0, lon0 = math.radians(40.0), math.radians(-105.0)
    p0 = lat_lon_height2p_EB_E(np.array([lat0]), np.array([lon0]), np.array([1600.0]))[0]
    R_EN = n_E2R_EN(lat_lon2n_E(lat0, lon0))
    return t, p0 + ned @ R_EN.T, rng


def test_wild_points_flagged_not_deleted():
    t, p, rng = _gnss_track()
    bad = np.array([100, 101, 700, 1500, 1999])  # incl. two neighbours and the last sample
    jumps = np.array([[0.5, 0, 0], [0, -0.8, 0], [3.0, 2.0, 0], [0, 0, 0.4], [0.3, 0.3, 0]])
    p_bad = p.copy()
    p_bad[bad] += jumps  # R_EN ≈ const over the area: jumps in E axes are fine here
    q = np.where(rng.uniform(size=t.size) < 0.1, 2, 1)
    s = Stream("gnss", "gnss_position", t, {"p_ES_E": p_bad}, quality=q,
               sigma=np.full((t.size, 3), 0.01))
    out, rep = detect_wild_points(s)
    assert set(bad) <= set(rep.rows)
    # false alarms: 6 robust σ on ~2000 Gaussian samples ≈ 4e-6 expected; allow one
    assert len(set(rep.rows) - set(bad)) <= 1, rep.rows
    assert (out.quality[rep.rows] == 0).all()
    others = np.setdiff1d(np.arange(t.size), rep.rows)
    np.testing.assert_array_equal(out.quality[others], q[others])
    np.testing.assert_array_equal(out.fields["p_ES_E"], p_bad)  # nothing changed or lost
    np.testing.assert_array_equal(rep.quality_before, q[rep.rows])
    assert rep.scale.max() < 0.05  # robust scale ≈ noise × fit inflation, not the outliers
    _printable(rep)
    # clean data: nothing flagged
    _, rep0 = detect_wild_points(Stream("g", "gnss_position", t, {"p_ES_E": p}))
    assert rep0.n_flagged == 0


@needs_drive
@pytest.mark.realdata
def test_wild_points_on_drive_0708_rtk():
    """The RTK file has no wild points: its position increments agree with the independent
    Doppler velocities to < 0.2 m at every epoch. Injected jumps of 0.3–2 m are all found."""
    r = read_pos(SHARED / "original" / "gnss_1934_sf.pos")
    g, v = r["gnss"], r["gnss_velocity"].fields["v_ES_E"]
    p = g.fields["p_ES_E"]
    res = np.diff(p, axis=0) - 0.5 * (v[1:] + v[:-1]) * np.diff(g.t)[:, None]
    assert np.linalg.norm(res, axis=1).max() < 0.2
    _, rep = detect_wild_points(g)
    assert rep.n_flagged == 0, rep.rows
    rng = np.random.default_rng(8)
    rows = np.sort(rng.choice(np.arange(10, g.n - 10), 8, replace=False))
    jump = rng.normal(size=(8, 3))
    jump *= rng.uniform(0.3, 2.0, (8, 1)) / np.linalg.norm(jump, axis=1, keepdims=True)
    p2 = p.copy()
    p2[rows] += jump
    g2 = Stream("gnss", "gnss_position", g.t, {"p_ES_E": p2}, cov=g.cov, quality=g.quality)
    _, rep2 = detect_wild_points(g2)
    assert set(rows) <= set(rep2.rows) and rep2.n_flagged <= rows.size + 2, rep2.rows


# ----------------------------------------------------------------------------- static


def test_moving_variance_matches_direct_computation():
    x = np.random.default_rng(2).normal(size=(300, 2)) + 100.0
    got = moving_variance(x, 25)
    want = np.array([sum(np.var(x[max(0, k - 12):k + 13, i], ddof=1) for i in range(2))
                     for k in range(300)])
    np.testing.assert_allclose(got, want, rtol=1e-9)


def _synthetic_imu(seed: int = 4):
    """100 Hz; static [0,20) and [50,60), moving [20,50) and [60,80); white noise."""
    rng = np.random.default_rng(seed)
    dt = 0.01
    t = dt * np.arange(1, 8001)
    moving = ((t >= 20) & (t < 50)) | (t >= 60)
    sf, sw = 0.02, 0.002  # per-sample σ of f [m/s²] and ω [rad/s]
    f = np.tile([0.0, 0.0, -9.81], (t.size, 1)) + rng.normal(scale=sf, size=(t.size, 3))
    w = rng.normal(scale=sw, size=(t.size, 3))
    f[moving] += np.c_[0.5 * np.sin(2.0 * t), 0.3 * np.cos(3.1 * t), 0.4 * np.sin(5 * t)][moving]
    w[moving] += np.c_[0.05 * np.sin(1.3 * t), 0.1 * np.cos(0.7 * t), 0.2 * np.sin(t)][moving]
    imu = Stream("imu", "imu", t, {"dt": np.full(t.size, dt), "dtheta": w * dt, "dv": f * dt})
    return imu, sf, sw


@pytest.mark.parametrize("noise", ["given", "data", "reference"])
def test_static_detection_synthetic(noise):
    imu, sf, sw = _synthetic_imu()
    kw = {"given": {"sigma_f": sf, "sigma_omega": sw}, "data": {"quantile": 0.1},
          "reference": {"reference": (0.0, 15.0)}}[noise]
    iv, zupt, rep = detect_static(imu, window=1.0, min_duration=2.0, **kw)
    assert iv.shape == (2, 2), iv
    # truth [0.01, 20) and [50, 60): edges within one window (trimmed by half a window)
    np.testing.assert_allclose(iv[0], [0.01, 20.0], atol=1.0)
    np.testing.assert_allclose(iv[1], [50.0, 60.0], atol=1.0)
    assert zupt.kind == "zupt" and np.all(zupt.fields["v_EB_E"] == 0)
    inside = ((zupt.t >= iv[0, 0]) & (zupt.t <= iv[0, 1])) | ((zupt.t >= iv[1, 0]) &
                                                              (zupt.t <= iv[1, 1]))
    assert inside.all()
    assert np.median(np.diff(zupt.t)) == pytest.approx(0.1)  # decimated to 10 Hz
    if noise == "given":
        # statistics: windowed var of |f| at rest ~ σ²χ²(ν)/ν → threshold from the quantile
        assert rep.threshold_f == pytest.approx(sf**2 * chi2.ppf(0.999, 99) / 99)
    else:  # estimated noise levels agree with the truth to ~10 %
        assert rep.sigma_f == pytest.approx(sf, rel=0.15)
        assert rep.sigma_omega == pytest.approx(sw, rel=0.15)
    _printable(rep)


def _static_noise(n: int, sf: float, sw: float, seed: int) -> Stream:
    rng = np.random.default_rng(seed)
    dt = 0.01
    f = np.tile([0.0, 0.0, -9.8], (n, 1)) + rng.normal(scale=sf, size=(n, 3))
    w = rng.normal(scale=sw, size=(n, 3))
    return Stream("imu", "imu", dt * np.arange(1, n + 1),
                  {"dt": np.full(n, dt), "dtheta": w * dt, "dv": f * dt})


def test_static_thresholds_have_the_stated_false_alarm_rate():
    """At rest with white noise each statistic exceeds its threshold a fraction alpha of the
    time. 100 000 samples in 100-sample windows ≈ 1000 independent windows: σ of the observed
    fraction ≈ √(α(1−α)/1000) = 0.003 for α = 0.01; tolerance 4σ."""
    sf, sw, alpha = 0.05, 0.003, 0.01
    imu = _static_noise(100_000, sf, sw, 9)
    _, _, rep = detect_static(imu, sigma_f=sf, sigma_omega=sw, alpha=alpha)
    f = imu.fields["dv"] / 0.01
    w = imu.fields["dtheta"] / 0.01
    s_f = moving_variance(np.linalg.norm(f, axis=1)[:, None].copy(), 100)[50:-50]
    s_w = moving_variance(w.copy(), 100)[50:-50]
    assert abs((s_f > rep.threshold_f).mean() - alpha) < 0.012
    assert abs((s_w > rep.threshold_omega).mean() - alpha) < 0.012
    # with a tiny alpha a purely static record is one interval from start to end
    iv, _, rep2 = detect_static(_static_noise(20_000, sf, sw, 10), sigma_f=sf, sigma_omega=sw,
                                alpha=1e-7)
    assert iv.shape == (1, 2) and rep2.static_fraction == pytest.approx(1.0)


@needs_drive
@pytest.mark.realdata
def test_static_detection_on_drive_0708_against_gnss_speed():
    imu = read_text(SHARED / "imu_raw_sensor_frame.csv", "drive_0708_imu")["imu"]
    gv = read_pos(SHARED / "original" / "gnss_1934_sf.pos")["gnss_velocity"]
    speed = np.linalg.norm(gv.fields["v_ES_E"], axis=1)
    t0 = imu.t[0]
    # noise level measured on the first 30 s (README: static for the first ≈ 40 s)
    iv, _, rep = detect_static(imu, reference=(t0, t0 + 30.0), factor=1.5, merge_gap=1.0)
    _printable(rep)
    # README: static at the start and several brief stops; GNSS speed < 0.1 m/s confirms
    # stops at ≈ 197–206 s, 261–264 s and 527–546 s after the IMU start
    assert iv[0, 0] - t0 < 1.0 and iv[0, 1] - t0 > 15.0
    starts = iv[:, 0] - t0
    for stop in (200.0, 263.0, 535.0):
        assert np.any((starts < stop) & (iv[:, 1] - t0 > stop)), (stop, iv - t0)
    # inside the detected intervals the car is (almost) still according to GNSS
    m = np.zeros(gv.n, bool)
    for a, b in iv:
        m |= (gv.t >= a) & (gv.t <= b)
    assert np.median(speed[m]) < 0.05 and np.quantile(speed[m], 0.95) < 0.6
    assert rep.static_fraction < 0.25


def test_read_windows_and_membership(tmp_path):
    """``start,end`` rows read back; a row with end ≤ start is refused with file and row named;
    membership is half-open with the edge tolerance."""
    from navlab.preproc import in_windows, read_windows

    ok = tmp_path / "w.csv"
    ok.write_text("# start,end\n10,20\n30.5,31\n")
    w = read_windows(ok)
    np.testing.assert_array_equal(w, [[10, 20], [30.5, 31]])
    t = np.array([9.9999999, 10.0, 19.9999999, 20.0, 30.75, 31.0])
    np.testing.assert_array_equal(in_windows(t, w), [True, True, False, False, True, False])
    bad = tmp_path / "bad.csv"
    bad.write_text("10,20\n40,35\n")
    with pytest.raises(ValueError, match=r"bad\.csv: expected rows 'start,end'.*data row 2"):
        read_windows(bad)
