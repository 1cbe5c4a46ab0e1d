"""Static coarse alignment (navlab.ins.alignment) against closed-form expectations."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.data import DatasetError
from navlab.earth import OMEGA_IE, normal_gravity
from navlab.ins.alignment import coarse_alignment
from navlab.processing.config import ConfigError
from navlab.rotations import R2rotvec, zyx2R


def _static_rates(lat, roll, pitch, yaw, height=0.0):
    """True ω_IB_B and f_IB_B of a static body (N frame: ω_IE_N, g_N closed form)."""
    R_NB = zyx2R(yaw, pitch, roll)
    w_N = OMEGA_IE * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    g_N = np.array([0.0, 0.0, normal_gravity(lat, height)])
    return R_NB.T @ w_N, -R_NB.T @ g_N, R_NB


def _static_runs(rng, lat, rpy, runs, n, dt, sbg, sba, qg, qa):
    """Monte Carlo static alignments: (Alignment, true gyro bias, true accelerometer bias) of
    ``runs`` windows of ``n`` samples with random biases (σ sbg, sba) and white noise."""
    w, f, _ = _static_rates(lat, *rpy)
    for _ in range(runs):
        bg, ba = sbg * rng.standard_normal(3), sba * rng.standard_normal(3)
        dth = (w + bg) * dt + qg * np.sqrt(dt) * rng.standard_normal((n, 3))
        dv = (f + ba) * dt + qa * np.sqrt(dt) * rng.standard_normal((n, 3))
        yield coarse_alignment(dt, dth, dv, lat, gyro_bias_sigma=sbg, accel_bias_sigma=sba,
                               gyro_arw=qg, accel_vrw=qa), bg, ba


def test_error_free_alignment_is_exact():
    lat = np.deg2rad(60.0)
    for roll, pitch, yaw in [(0.1, -0.2, 2.5), (-0.3, 0.4, -1.0), (0.0, 0.0, 0.0)]:
        w, f, R_NB = _static_rates(lat, roll, pitch, yaw)
        n = 100
        al = coarse_alignment(0.01, np.tile(w * 0.01, (n, 1)), np.tile(f * 0.01, (n, 1)), lat)
        assert al.heading_from_gyros
        np.testing.assert_allclose([al.roll, al.pitch, al.yaw], [roll, pitch, yaw], atol=1e-10)
        np.testing.assert_allclose(al.R_NB, R_NB, atol=1e-10)


def test_bias_errors_match_small_error_theory():
    """Level body, yaw 0: pitch err ≈ b_ax/g, roll err ≈ −b_ay/g, yaw err ≈ −b_gy/(Ω cosφ)."""
    lat = np.deg2rad(45.0)
    w, f, _ = _static_rates(lat, 0.0, 0.0, 0.0)
    g = normal_gravity(lat)
    b_a = np.array([2e-3, -1e-3, 0.0])
    b_g = np.array([0.0, 3e-8, 0.0])  # ≈ 0.006 °/h about east
    al = coarse_alignment(1.0, (w + b_g)[None], (f + b_a)[None], lat)
    assert al.pitch == pytest.approx(b_a[0] / g, rel=1e-3)
    assert al.roll == pytest.approx(-b_a[1] / g, rel=1e-3)
    # heading: gyro part plus the vertical Earth rate leaking through the roll error δφ:
    # ω_H,y = b_gy + δφ·Ω sinφ  →  ψ ≈ −b_gy/(Ω cosφ) − tanφ·δφ
    d_roll = -b_a[1] / g
    expected = -b_g[1] / (OMEGA_IE * np.cos(lat)) - np.tan(lat) * d_roll
    assert al.yaw == pytest.approx(expected, rel=2e-2)


def test_monte_carlo_sigma_is_honest():
    rng = np.random.default_rng(11)
    lat = np.deg2rad(60.0)
    runs, n, dt = 400, 3000, 0.02  # 60 s at 50 Hz
    sbg, sba = np.deg2rad(0.02) / 3600, 5e-4  # 0.02 °/h, ≈ 50 µg
    qg, qa = np.deg2rad(0.005) / 60, 0.02 / 60  # 0.005 °/√h, 0.02 m/s/√h
    roll, pitch, yaw = 0.05, -0.03, 1.2
    R_NB = zyx2R(yaw, pitch, roll)
    err = np.empty((runs, 3))
    for r, (al, _, _) in enumerate(_static_runs(rng, lat, (roll, pitch, yaw), runs, n, dt,
                                                sbg, sba, qg, qa)):
        err[r] = R2rotvec(R_NB @ al.R_NB.T)  # δψ in N: R_true = exp(S δψ) R_est
    sig = np.sqrt(np.diag(al.P_att))
    # 4σ bounds of a standard-deviation estimate from 400 samples: ±4/√(2·400) ≈ ±14 %
    np.testing.assert_allclose(err.std(axis=0) / sig, 1.0, atol=4 / np.sqrt(2 * runs))
    assert np.abs(err.mean(axis=0) / sig).max() < 4 / np.sqrt(runs)


def test_heading_fallback_and_bad_input():
    lat = np.deg2rad(89.9)  # near the pole: Ω cosφ is tiny, gyros cannot find north
    w, f, _ = _static_rates(lat, 0.0, 0.0, 0.3)
    dth, dv = np.tile(w * 0.01, (100, 1)), np.tile(f * 0.01, (100, 1))
    with pytest.raises(ValueError, match="sigma_yaw"):
        coarse_alignment(0.01, dth, dv, lat, gyro_bias_sigma=1e-7)
    al = coarse_alignment(0.01, dth, dv, lat, gyro_bias_sigma=1e-7, yaw=0.25, sigma_yaw=0.05)
    # the external heading is a prior; the gyros' weak information (σ_g = b/(Ω cosφ) ≈ 0.79
    # rad, centred on the true 0.3) is combined with it: inverse-variance weighting
    w_e, w_g = 0.05**-2, (OMEGA_IE * np.cos(lat) / 1e-7) ** 2
    assert not al.heading_from_gyros
    assert al.yaw == pytest.approx((0.25 * w_e + 0.3 * w_g) / (w_e + w_g), abs=1e-6)
    assert al.sigma_yaw == pytest.approx((w_e + w_g) ** -0.5, rel=1e-6)
    with pytest.raises(ValueError, match="not static"):
        coarse_alignment(0.01, dth, dv * 1.1, lat)
    bad = dv.copy()
    bad[7, 0] = np.inf
    with pytest.raises(ValueError, match="dv in row 7"):
        coarse_alignment(0.01, dth, bad, lat)
    s = al.nav_state(0.0, lat, 0.1, 10.0)
    assert s.roll_pitch_yaw[2] == pytest.approx(al.yaw)


# ------------------------------------------------------------------------ joint posterior


def test_joint_posterior_is_consistent_monte_carlo():
    """Attitude and bias errors [δψ_N, δb_g, δb_a] against the joint P: the mean NEES of the
    9-vector is 9 (4σ band of a χ²(9) mean over the runs); the vertical accelerometer error is
    estimated (its error std matches √P, a tenth of the prior σ)."""
    rng = np.random.default_rng(5)
    lat = np.deg2rad(50.0)
    runs, n, dt = 300, 1500, 0.02  # 30 s at 50 Hz
    sbg, sba = np.deg2rad(0.05) / 3600, 1e-3
    qg, qa = np.deg2rad(0.01) / 60, 0.03 / 60
    roll, pitch, yaw = -0.04, 0.02, -2.0
    R_NB = zyx2R(yaw, pitch, roll)
    nees, e_az, s_az = np.empty(runs), np.empty(runs), 0.0
    for r, (al, bg, ba) in enumerate(_static_runs(rng, lat, (roll, pitch, yaw), runs, n, dt,
                                                  sbg, sba, qg, qa)):
        e = np.concatenate([R2rotvec(R_NB @ al.R_NB.T), bg - al.bias_g, ba - al.bias_a])
        nees[r] = e @ np.linalg.solve(al.P, e)
        e_az[r], s_az = e[8], float(np.sqrt(al.P[8, 8]))
    assert abs(nees.mean() - 9.0) < 4.0 * np.sqrt(2 * 9 / runs), nees.mean()
    # b_a along down is measured by g − |f̄| with the noise of the mean (posterior
    # 1/σ² = 1/σ_ba² + T/q_a², ≈ 0.09 σ_ba here), the horizontal part is not (prior σ_ba,
    # absorbed by the tilt); body z is 2.6° off down and mixes the two
    T = n * dt
    r_z = R_NB[:, 2]  # body z in N
    var_z = r_z[2] ** 2 / (sba**-2 + T / qa**2) + (r_z[0] ** 2 + r_z[1] ** 2) * sba**2
    assert s_az == pytest.approx(np.sqrt(var_z), rel=0.01)
    assert abs(e_az.std() / s_az - 1.0) < 4 / np.sqrt(2 * runs)


def test_vertical_accelerometer_scale_error_goes_into_the_bias_estimate():
    """The session-1 gyrocompassing finding: a z scale-factor error s makes |f̄| = g(1 + s);
    the alignment estimates it as the vertical accelerometer bias −g·s (level body, z down),
    so the filter does not start with a vertical acceleration error."""
    lat = np.deg2rad(60.0)
    w, f, _ = _static_rates(lat, 0.0, 0.0, 0.7)
    s = -235e-6
    f_meas = f * np.array([1.0, 1.0, 1.0 + s])
    al = coarse_alignment(0.05, np.tile(w * 0.05, (1200, 1)), np.tile(f_meas * 0.05, (1200, 1)),
                          lat, gyro_bias_sigma=2.6e-8, accel_bias_sigma=3.1e-4,
                          gyro_arw=5.8e-7, accel_vrw=4.2e-5)
    g = normal_gravity(lat)
    assert al.bias_a[2] == pytest.approx(-g * s, rel=1e-3)
    np.testing.assert_allclose(al.bias_a[:2], 0.0, atol=1e-9)
    # heading ↔ east gyro bias: correlation ≈ −1 (δψ_D ≈ b_E/(Ω cosφ)); tilt ↔ horizontal
    # accelerometer bias likewise (δψ_N ≈ b_a,E/g)
    P = al.P
    R_BN = al.R_NB.T
    C_gE = P[2, 3:6] @ R_BN[:, 1] / np.sqrt(P[2, 2] * (R_BN[:, 1] @ P[3:6, 3:6] @ R_BN[:, 1]))
    C_aE = P[0, 6:] @ R_BN[:, 1] / np.sqrt(P[0, 0] * (R_BN[:, 1] @ P[6:, 6:] @ R_BN[:, 1]))
    assert abs(C_gE) > 0.3 and abs(C_aE) > 0.99


# ------------------------------------------------------------------------ course heading


def test_course_heading_closed_form():
    """yaw = course of the body-origin velocity: the antenna's lever-arm velocity ω × l is
    removed; σ² = σ_cross²/v² + σ_slip²."""
    from navlab.ins.alignment import course_heading

    chi, v, r = np.deg2rad(123.0), 5.0, 0.2  # yaw rate 0.2 rad/s, antenna 1 m ahead
    R_NB = zyx2R(chi, 0.0, 0.0)
    v_B = v * np.array([np.cos(chi), np.sin(chi), 0.0])
    v_A = v_B + R_NB @ np.cross([0.0, 0.0, r], [1.0, 0.0, 0.0])
    C = np.diag([0.04**2, 0.09**2, 0.1**2])
    yaw, s = course_heading(v_A, C, [0.0, 0.0, r], R_NB, [1.0, 0.0, 0.0], np.deg2rad(0.5))
    assert yaw == pytest.approx(chi, abs=1e-12)
    u = np.array([-np.sin(chi), np.cos(chi), 0.0])
    assert s == pytest.approx(np.hypot(np.sqrt(u @ C @ u) / v, np.deg2rad(0.5)), rel=1e-12)
    # without the lever-arm term the antenna course is off by atan(r·1 m / v)
    yaw_a, _ = course_heading(v_A, C, [0.0, 0.0, r], R_NB)
    assert yaw_a - chi == pytest.approx(np.arctan2(r, v), abs=1e-12)
    with pytest.raises(ValueError, match="zero horizontal speed"):
        course_heading([0.0, 0.0, 1.0], C, [0.0, 0.0, 0.0], R_NB)


# ------------------------------------------------------------------------ init.mode: auto


def _car(seed: int = 4, static_s: float = 20.0, v0: float = 0.0, end_static: bool = False,
         compass: bool = False, imu: str = "consumer"):
    """Static start, slow 45° turn, acceleration to 8 m/s, straight; consumer MEMS IMU (cannot
    gyrocompass), 4 Hz GNSS position (2 cm) and velocity (5 cm/s) at a 1.2 m lever arm."""
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    segs = [{"pattern": "static", "duration": f"{static_s} s"}] if static_s else []
    if end_static:
        segs = [{"pattern": "static", "duration": "40 s"}]
    else:
        segs += [{"pattern": "speed_change", "v0": f"{v0} m/s", "v1": "2 m/s",
                  "max_accel": "1 m/s^2"},
                 {"pattern": "turn", "angle": "45 deg", "speed": "2 m/s", "rate": "10 deg/s"},
                 {"pattern": "speed_change", "v0": "2 m/s", "v1": "8 m/s", "max_accel": "1 m/s^2"},
                 {"pattern": "straight_line", "length": "200 m", "speed": "8 m/s"}]
    lever = {"value": [0.3, -0.2, -1.1], "unit": "m"}
    scn = parse_scenario({
        "name": "car_align", "seed": seed,
        "trajectory": {"start": {"lat": "52 deg", "lon": "5 deg", "height": "10 m",
                                 "yaw": "-70 deg",
                                 "v_EB_B": {"value": [v0, 0, 0], "unit": "m/s"}},
                       "segments": segs},
        "imu": {"rate": "100 Hz", "preset": imu},
        "sensors": {
            **({"compass": {"kind": "compass", "times": {"rate": "1 Hz"},
                            "errors": {"sigma": "0.5 deg", "gm_sigma": "1 deg",
                                       "gm_tau": "600 s"}}} if compass else {}),
            "gnss": {"kind": "gnss_position", "times": {"rate": "4 Hz"}, "lever_arm": lever,
                     "errors": {"sigma_N": {"value": [0.02, 0.02, 0.04], "unit": "m"}}},
            "gnss_velocity": {"kind": "gnss_velocity", "times": {"rate": "4 Hz"},
                              "lever_arm": lever,
                              "errors": {"sigma_N": {"value": [0.05, 0.05, 0.1],
                                                     "unit": "m/s"}}}},
    })
    return simulate(scn).dataset


def _auto_cfg(spec: str = "consumer", **init):
    from navlab.processing.config import parse_config

    return parse_config({
        "imu": {"stream": "imu", "spec": spec},
        "streams": {"gnss": {"model": "gnss_position"},
                    "gnss_velocity": {"model": "gnss_velocity", "enabled": False}},
        "init": {"mode": "auto", **init},
        "filter": {"output_rate": 4.0, "smoother": False},
    })


@pytest.fixture(scope="module")
def car():
    return _car()


def test_auto_init_from_the_first_imu_sample(car):
    """No attitude, position or velocity typed in: levelled on the 20 s static start, the
    heading from the first steady GNSS course ≥ 3 m/s carried back through the 45° turn,
    position = first fix − lever arm. Errors against the truth at the first IMU sample."""
    from navlab import nvector as nv
    from navlab.processing.initial import init_from_config
    from navlab.processing.pipeline import run_estimator

    cfg = _auto_cfg()
    imu = car.streams["imu"]
    ini = init_from_config(cfg.init, imu, cfg.imu.error_model(), None, streams=car.streams,
                           filter_streams=["gnss"])
    t0 = float(imu.t[0] - imu.fields["dt"][0])
    assert ini.nav.t == pytest.approx(t0)
    info = ini.info
    assert info["heading_source"] == "gnss_course" and "max_sigma_yaw" in info["gyrocompass"]
    # static window: until 0.5 s before the last GNSS epoch below max(0.2 m/s, 4σ ≈ 0.3 m/s);
    # the (jerk-limited) acceleration starts at 20 s: the window must end before the truth
    # moves by more than a few mm/s
    tr = car.truth
    t_e = info["window_s"][1]
    assert t_e - t0 >= 19.0
    assert np.linalg.norm(tr.arrays["v_EB_E"][int(np.argmin(np.abs(tr.t - t_e)))]) < 0.05
    assert info["course_t_s"] > 20.0 + 4.5  # after the turn
    i0 = int(np.argmin(np.abs(tr.t - t0)))
    R_NB_true = np.asarray(tr.arrays["R_NB"][i0])
    e_att = R2rotvec(R_NB_true @ ini.nav.R_NB.T)
    s_att = ini.sigma_att_N
    assert np.all(np.abs(e_att) < 3.0 * s_att), (e_att, s_att)
    assert abs(np.rad2deg(e_att[2])) < 3.0 and np.rad2deg(s_att[2]) < 3.0
    d = nv.delta(nv.n_EB_E2p_EB_E(tr.arrays["n_EB_E"][i0], tr.arrays["z_EB"][i0]),
                 ini.nav.p_EB_E())
    assert np.all(np.abs(d[0]) < 0.15)  # 2 cm fix; the 1.2 m lever arm rotated by the attitude
    # a course from a velocity stream the filter also processes starts from 3σ (not twice)
    ini3 = init_from_config(cfg.init, imu, cfg.imu.error_model(), None, streams=car.streams)
    assert ini3.sigma_att_N[2] == pytest.approx(3.0 * s_att[2], rel=1e-9)
    # the whole record is processed from the first IMU sample and ends consistent
    res = run_estimator(cfg, dataset=car)
    sol = res.solution("filter")
    assert sol.t[0] - t0 < 0.26
    i1 = int(np.argmin(np.abs(tr.t - sol.t[-1])))
    yaw_err = (sol.yaw[-1] - np.arctan2(*np.asarray(tr.arrays["R_NB"][i1])[[1, 0], 0])
               + np.pi) % (2 * np.pi) - np.pi
    assert abs(yaw_err) < 3.0 * sol.sigma_rpy[-1, 2]


def test_auto_init_needs_a_static_start_and_motion():
    from navlab.processing.initial import init_from_config

    moving = _car(static_s=0.0, v0=2.0)
    cfg = _auto_cfg()
    with pytest.raises(ValueError, match="no static start"):
        init_from_config(cfg.init, moving.streams["imu"], cfg.imu.error_model(), None,
                         streams=moving.streams)
    parked = _car(end_static=True)
    with pytest.raises(ValueError, match="no heading"):
        init_from_config(cfg.init, parked.streams["imu"], cfg.imu.error_model(), None,
                         streams=parked.streams)
    cfg = _auto_cfg(heading="gnss_course")
    with pytest.raises(ValueError, match="never reaches"):
        init_from_config(cfg.init, parked.streams["imu"], cfg.imu.error_model(), None,
                         streams=parked.streams)
    # a given heading is the fallback; a named stream must exist and be of the right kind
    cfg = _auto_cfg(yaw="-70.0 deg", sigma_yaw="5.0 deg")
    ini = init_from_config(cfg.init, parked.streams["imu"], cfg.imu.error_model(), None,
                           streams=parked.streams)
    assert ini.info["heading_source"] == "given"
    with pytest.raises(ConfigError, match=r"init\.gnss_velocity_stream"):
        init_from_config(_auto_cfg(gnss_velocity_stream="gps").init, parked.streams["imu"],
                         cfg.imu.error_model(), None, streams=parked.streams)
    with pytest.raises(ValueError, match="kind 'gnss_position', expected 'gnss_velocity'"):
        init_from_config(_auto_cfg(gnss_velocity_stream="gnss").init, parked.streams["imu"],
                         cfg.imu.error_model(), None, streams=parked.streams)


def test_auto_init_config_is_validated():
    from navlab.processing.config import ConfigError

    with pytest.raises(ConfigError, match=r"init\.heading"):
        _auto_cfg(heading="magnetic")
    with pytest.raises(ConfigError, match=r"init\.course_min_speed"):
        _auto_cfg(course_min_speed=0)


def test_auto_init_heading_from_a_compass_when_parked():
    """Parked (never moving: no course), consumer gyros: the heading comes from the compass
    samples in the static window, with the σ given for its correlated errors."""
    from navlab.processing.initial import init_from_config

    ds = _car(end_static=True, compass=True, seed=9)
    cfg = _auto_cfg(heading_stream_sigma="1.2 deg")
    ini = init_from_config(cfg.init, ds.streams["imu"], cfg.imu.error_model(), None,
                           streams=ds.streams, filter_streams=["gnss"])
    assert ini.info["heading_source"] == "heading_stream" and ini.info["n_heading_samples"] >= 39
    assert ini.sigma_att_N[2] == pytest.approx(np.deg2rad(1.2), rel=1e-3)
    e = R2rotvec(np.asarray(ds.truth.arrays["R_NB"][0]) @ ini.nav.R_NB.T)
    assert abs(e[2]) < 3.0 * ini.sigma_att_N[2]
    # what the result's meta['alignment'] and the report get: the same findings, as data
    from navlab.processing.initial import alignment_summary
    from navlab.units import from_si

    al = alignment_summary(ini)
    assert al["heading_source"] == "heading_stream" and al["window_s"] == ini.info["window_s"]
    assert al["yaw_deg"] == pytest.approx(np.rad2deg(ini.nav.roll_pitch_yaw[2]))
    np.testing.assert_allclose(al["sigma_att_deg"][2], 1.2, rtol=1e-3)
    np.testing.assert_allclose(al["gyro_bias_dph"], from_si(ini.comp.bias_g, "deg/h"))


def test_auto_init_gyrocompasses_a_navigation_grade_imu():
    """A navigation-grade IMU parked for 40 s at 52°: gyrocompassing (σ ≈ 0.12°) is chosen; the
    filter re-observes it through the window's data, so its initial heading σ is 3× that."""
    from navlab.processing.initial import init_from_config

    ds = _car(end_static=True, imu="navigation", seed=2)
    cfg = _auto_cfg("navigation")
    ini = init_from_config(cfg.init, ds.streams["imu"], cfg.imu.error_model(), None,
                           streams=ds.streams, filter_streams=["gnss"])
    assert ini.info["heading_source"] == "gyrocompass"
    al_sigma = np.deg2rad(ini.info["sigma_yaw_deg"]) / 3.0
    assert ini.sigma_att_N[2] == pytest.approx(3.0 * al_sigma)
    e = R2rotvec(np.asarray(ds.truth.arrays["R_NB"][0]) @ ini.nav.R_NB.T)
    assert abs(e[2]) < 3.0 * al_sigma and np.rad2deg(al_sigma) < 0.2


def test_heading_back_to_recovers_the_start_yaw_through_a_turn():
    """Error-free IMU (the simulator's exact increments) of the car, 45° turn and 8 m/s: from
    the true start position, roll and pitch but a yaw 30° off, the yaw that makes the
    strapdown attitude end at the true yaw 35 s later is the true start yaw."""
    from navlab.ins import Compensation, NavState
    from navlab.ins.alignment import heading_back_to
    from navlab.rotations import R2zyx

    ds = _car(imu="perfect")
    imu, tr = ds.streams["imu"], ds.truth
    R_NB = np.asarray(tr.arrays["R_NB"])
    yaw_true = np.arctan2(R_NB[:, 1, 0], R_NB[:, 0, 0])
    k = int(np.argmin(np.abs(tr.t - 35.0)))
    rows = imu.t <= tr.t[k] + 1e-9
    _, pitch, roll = R2zyx(R_NB[0])
    nav0 = NavState.from_n_E(0.0, tr.arrays["n_EB_E"][0], float(tr.arrays["z_EB"][0]),
                             R_NB=zyx2R(yaw_true[0] + np.deg2rad(30.0), pitch, roll))
    psi0 = heading_back_to(nav0, Compensation(), imu.fields["dt"][rows],
                           imu.fields["dtheta"][rows], imu.fields["dv"][rows], yaw_true[k])
    assert abs(yaw_true[k] - yaw_true[0]) > np.deg2rad(40.0)  # the turn is in the interval
    assert abs((psi0 - yaw_true[0] + np.pi) % (2 * np.pi) - np.pi) < 1e-6



@pytest.mark.parametrize("form", ["sigma", "cov"])
def test_valid_rows_follow_the_models_sample_rules(form):
    """The whole-stream selection of the auto initialisation equals ``read_sample`` sample by
    sample (quality, NaN value, NaN σ/covariance), and a negative variance names its sample."""
    from types import SimpleNamespace

    from navlab.estimation.models._geometry import read_sample
    from navlab.processing.initial import _valid_rows

    rng = np.random.default_rng(3)
    n = 12
    p = rng.normal(size=(n, 3)) * 100
    p[2, 1] = np.nan
    q = np.ones(n, int)
    q[5] = 0
    sig = np.abs(rng.normal(size=(n, 3))) + 0.1
    sig[7, 0] = np.nan
    kw = ({"sigma": sig} if form == "sigma" else
          {"cov": sig[:, :, None] * sig[:, None, :] * np.eye(3) + 0.01})
    def stream(**err):  # duck-typed: navlab.data.Stream itself refuses NaN/negative σ
        return SimpleNamespace(name="gnss", t=np.arange(n, dtype=float), fields={"p_ES_E": p},
                               quality=q, sigma=err.get("sigma"), cov=err.get("cov"))

    s = stream(**kw)
    t, z, R = _valid_rows(s, "p_ES_E")
    ref = [(i, read_sample(s, i, "p_ES_E", 3)) for i in range(n)]
    ref = [(i, g) for i, g in ref if g is not None]
    np.testing.assert_array_equal(t, [float(i) for i, _ in ref])
    np.testing.assert_array_equal(z, np.array([g[0] for _, g in ref]))
    np.testing.assert_array_equal(R, np.array([g[1] for _, g in ref]))
    assert t.size == n - 3
    bad = (sig.copy() if form == "sigma" else kw["cov"].copy())
    if form == "sigma":
        bad[9, 2] = -1.0
    else:
        bad[9, 2, 2] = -1.0
    s2 = stream(**{form: bad})
    with pytest.raises(DatasetError, match="stream 'gnss', row 9: negative"):
        _valid_rows(s2, "p_ES_E")
