"""A moving start for ``init.mode: auto`` (issue 11 §3): the static check over every stream, the
clear error when nothing gives the heading, a typed heading honoured, the static window's
length on jittered time stamps, the initial velocity with the lever arm's ω × l, and the
in-motion alignment (a bank of filters) of a navigation-grade INS + DVL. References: the
simulator's truth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from navlab.processing.config import ConfigError, parse_config
from navlab.processing.initial import init_from_config
from navlab.rotations import R2rotvec


def _auv(seed: int = 1, seconds: float = 150.0, lever=(0.8, 0.0, 0.3), imu: str = "navigation",
         dvl_sigma: str = "1 cm/s", turn_first: bool = False, yaw_deg: float = 37.0):
    """An AUV at 50 m depth, 60° N, moving at 2 m/s from the first sample (10 s straight, a
    120° turn at 4°/s, straight), DVL bottom track at 1 Hz with a lever arm, depth; no GNSS."""
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    turn = {"pattern": "turn", "angle": "120 deg", "speed": "2 m/s", "rate": "4 deg/s"}
    segs = [turn, {"duration": f"{seconds - 30} s"}] if turn_first else \
        [{"duration": "10 s"}, turn, {"duration": f"{seconds - 40} s"}]
    scn = parse_scenario({
        "name": "auv_moving_start", "seed": seed,
        "trajectory": {"start": {"lat": "60 deg", "lon": "5 deg", "height": "-50 m",
                                 "yaw": f"{yaw_deg} deg",
                                 "v_EB_B": {"value": [2, 0, 0], "unit": "m/s"}},
                       "segments": segs},
        "imu": {"rate": "100 Hz", "preset": imu},
        "sensors": {"dvl": {"kind": "dvl_bottom_track", "times": {"rate": "1 Hz"},
                            "lever_arm": {"value": list(lever), "unit": "m"},
                            "errors": {"sigma": dvl_sigma}},
                    "depth": {"kind": "depth", "times": {"rate": "1 Hz"},
                              "errors": {"sigma": "0.05 m"}}}})
    return simulate(scn).dataset


def _cfg(spec: str = "navigation", streams=("dvl", "depth"), **init):
    models = {"dvl": "dvl_bottom_track", "depth": "depth"}
    return parse_config({
        "imu": {"stream": "imu", "spec": spec},
        "streams": {n: {"model": models[n]} for n in streams},
        "init": {"mode": "auto", "lat": "60 deg", "lon": "5 deg", "height": "-50 m", **init},
        "filter": {"output_rate": 1.0, "smoother": False}})


@pytest.fixture(scope="module")
def auv():
    return _auv()


def _init(cfg, ds, **kw):
    return init_from_config(cfg.init, ds.streams["imu"], cfg.imu.error_model(), None,
                            streams={n: ds.streams[n] for n in cfg.streams}, **kw)


def _yaw(R):
    return float(np.arctan2(R[1, 0], R[0, 0]))


def test_a_moving_auv_is_never_taken_as_static(auv):
    """The user's failure (issue 11 §3): a navigation-grade INS + DVL started at 2 m/s. Before,
    ``auto`` took the first 60 s as static (zero velocity, a gyrocompass heading tens of degrees
    off with σ ≈ 0.4°). Now the DVL's speed vetoes "static", and without a typed heading or the
    filter's models for the in-motion alignment the error names the keys to set."""
    cfg = _cfg()
    with pytest.raises(ConfigError, match=r"(?s)speed of 'dvl'.*set init\.yaw and "
                                          r"init\.sigma_yaw"):
        _init(cfg, auv)
    # the typed heading is honoured on a moving start: velocity from the DVL, σ as typed
    cfg = _cfg(yaw="40 deg", sigma_yaw="5 deg")
    ini = _init(cfg, auv)
    tr = auv.truth
    assert ini.info["start"] == "moving" and ini.info["heading_source"] == "given"
    assert np.rad2deg(ini.nav.roll_pitch_yaw[2]) == pytest.approx(40.0)
    assert ini.sigma_att_N[2] == pytest.approx(np.deg2rad(5.0))
    # the velocity: the DVL's (true 2 m/s) turned by the typed heading; its error is the
    # 3° heading error × 2 m/s across track, inside the σ that carries the heading's
    v_true = np.asarray(tr.arrays["v_EB_E"][0]) @ ini.nav.R_EN
    e = v_true - ini.nav.v_EB_N
    assert np.linalg.norm(ini.nav.v_EB_N) == pytest.approx(2.0, abs=0.05)
    assert np.all(np.abs(e) < 3.0 * ini.sigma_vel_N)
    # the tilt from the accelerometers (the vehicle's acceleration from the DVL removed)
    e_att = R2rotvec(np.asarray(tr.arrays["R_NB"][0]) @ ini.nav.R_NB.T)
    assert np.all(np.abs(e_att[:2]) < 3.0 * ini.sigma_att_N[:2])


def test_the_imu_itself_vetoes_a_turning_start():
    """Without any speed stream a turn from the first sample is seen by the IMU (the mean rate
    is far from the Earth rate): no static start, and the error says so."""
    ds = _auv(seconds=40.0, turn_first=True, imu="navigation")
    with pytest.raises(ConfigError, match=r"(?s)the IMU moves.*init\.static_max_rate.*"
                                          r"set init\.yaw"):
        _init(_cfg(streams=("depth",)), ds)


def test_a_running_propeller_vetoes_static():
    """A parked navigation-grade IMU with a ``vehicle_control`` stream (an AUV's propeller
    rate): at 0 rev/s the static window is the whole alignment window; a propeller at 8 rev/s
    from t = 10 s ends it 0.5 s before the last still sample (the IMU alone cannot tell steady
    motion from rest); running from the first sample, there is no static start, and without
    a heading source the error names the propeller."""
    from navlab.data import Stream
    from test_alignment import _auto_cfg, _car

    ds = _car(end_static=True, imu="navigation", seed=2)
    t0 = float(ds.streams["imu"].t[0] - ds.streams["imu"].fields["dt"][0])
    tc = t0 + np.arange(0.0, 30.0, 1.0)
    cfg = _auto_cfg("navigation", alignment_duration="20 s", lat="52 deg", lon="5 deg",
                    height="10 m")

    def run(on_from: float):
        ctl = Stream("control", "vehicle_control", tc,
                     {"prop_rate": np.where(tc >= t0 + on_from, 8.0, 0.0),
                      "rudder": np.zeros(tc.size)})
        return init_from_config(cfg.init, ds.streams["imu"], cfg.imu.error_model(), None,
                                streams={"gnss_velocity": ds.streams["gnss_velocity"],
                                         "control": ctl})

    w = run(1e9).info["window_s"]
    assert w[1] - w[0] == pytest.approx(20.0, abs=0.02)
    ini = run(10.0)
    assert ini.info["window_s"][1] - t0 == pytest.approx(8.5, abs=0.02)
    assert "propeller rate of 'control'" in ini.info["window_end"]
    with pytest.raises(ConfigError, match=r"(?s)propeller rate of 'control'.*reaches 8\.00 "
                                          r"rev/s.*set init\.yaw and init\.sigma_yaw"):
        run(0.0)


def test_a_typed_heading_takes_priority_over_gyrocompassing():
    """Parked navigation-grade IMU (gyrocompassing works): a typed yaw is the heading prior,
    with its own σ (before, gyrocompassing came first and the typed yaw was ignored)."""
    from test_alignment import _auto_cfg, _car

    ds = _car(end_static=True, imu="navigation", seed=2)
    cfg = _auto_cfg("navigation", yaw="-69 deg", sigma_yaw="2 deg")
    ini = init_from_config(cfg.init, ds.streams["imu"], cfg.imu.error_model(), None,
                           streams=ds.streams, filter_streams=["gnss"])
    assert ini.info["heading_source"] == "given"
    assert ini.sigma_att_N[2] == pytest.approx(np.deg2rad(2.0), rel=1e-9)
    e = R2rotvec(np.asarray(ds.truth.arrays["R_NB"][0]) @ ini.nav.R_NB.T)
    assert abs(e[2]) < 3.0 * ini.sigma_att_N[2]


def test_a_window_as_long_as_static_min_duration_is_accepted():
    """Time stamps at 1e5 s jittering by ±3 µs: ``alignment_duration = static_min_duration``
    was refused by one sample (4.99 s < 5 s); the window now holds the samples whose interval
    middle is in it."""
    from test_alignment import _auto_cfg, _car

    ds = _car(end_static=True, imu="navigation", seed=2)
    imu = ds.streams["imu"]
    rng = np.random.default_rng(0)
    imu = dataclasses.replace(imu, t=np.asarray(imu.t) + 1e5 + rng.uniform(-3e-6, 3e-6,
                                                                           imu.t.size))
    for d in (2.0, 5.0, 10.0):
        cfg = _auto_cfg("navigation", alignment_duration=d, static_min_duration=d,
                        lat="52 deg", lon="5 deg")
        ini = init_from_config(cfg.init, imu, cfg.imu.error_model(), None, streams={})
        w = ini.info["window_s"]
        assert w[1] - w[0] == pytest.approx(d, abs=0.006)


def test_initial_velocity_has_the_lever_arms_omega_cross_l():
    """Error-free IMU, a DVL 5 m from the IMU with 0.1 mm/s noise, turning at 4°/s from the
    first sample: the DVL point moves at v_B + ω × l (0.35 m/s more across track); the initial
    velocity is the body origin's, as the truth's, to the DVL noise."""
    ds = _auv(seconds=40.0, turn_first=True, imu="perfect", lever=(5.0, 0.0, 0.0),
              dvl_sigma="0.1 mm/s")
    ini = _init(_cfg("perfect", yaw="37 deg", sigma_yaw="1 deg"), ds)
    tr = ds.truth
    R_NB = np.asarray(tr.arrays["R_NB"][0])
    v_B_true = R_NB.T @ (np.asarray(tr.arrays["v_EB_E"][0]) @ ini.nav.R_EN)
    v_B = ini.nav.R_NB.T @ ini.nav.v_EB_N
    np.testing.assert_allclose(v_B, v_B_true, atol=2e-3)
    omega = np.deg2rad(4.0)  # the lever-arm term this checks is ω l = 0.35 m/s
    assert abs(v_B_true[1]) < 0.02 and omega * 5.0 > 0.3


def test_drive_0708_case_initial_velocity_has_omega_cross_l():
    """``navlab.cases.drive_0708.initial_state`` (the case's own start from a GNSS epoch):
    an antenna 2 m ahead of the body origin on a car turning at 0.3 rad/s moves 0.6 m/s faster
    to the right than the origin, which the initial velocity removes (before, it was the
    antenna's), as the one-click ``initial_position`` does. Synthetic dataset, level, yaw 30°,
    IMU mounted rotated (R_BS); closed form."""
    import navlab.nvector as nv
    from navlab.cases import drive_0708 as d
    from navlab.data import Dataset, Stream
    from navlab.earth import OMEGA_IE
    from navlab.rotations import zyx2R

    lat, lon, yaw, t0 = np.deg2rad(59.9), np.deg2rad(10.7), np.deg2rad(30.0), 10.0
    R_EN = nv.n_E2R_EN(nv.lat_lon2n_E(lat, lon))
    R_NB = zyx2R(yaw, 0.0, 0.0)
    R_BS = zyx2R(np.deg2rad(185.0), np.deg2rad(-7.0), np.pi)
    w_IB_B = np.array([0.0, 0.0, 0.3]) + R_NB.T @ np.array(
        [OMEGA_IE * np.cos(lat), 0.0, -OMEGA_IE * np.sin(lat)])
    t = np.arange(1, 2001) * 0.01
    imu = Stream("imu", "imu", t, {"dt": np.full(t.size, 0.01),
                                   "dtheta": np.tile(R_BS.T @ w_IB_B * 0.01, (t.size, 1)),
                                   "dv": np.tile([0.0, 0.0, -0.098], (t.size, 1))}, R_BS=R_BS)
    lever = np.array([2.0, 0.0, 0.0])
    p_EA_E = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat, lon), depth=-100.0) + R_EN @ R_NB @ lever
    v_EA_N = np.array([8.0, 3.0, 0.1])
    g = Stream("gnss", "gnss_position", [t0], {"p_ES_E": p_EA_E[None]},
               sigma=np.full((1, 3), 0.01), p_BS_B=lever)
    gv = Stream("gnss_velocity", "gnss_velocity", [t0], {"v_ES_E": (R_EN @ v_EA_N)[None]},
                sigma=np.full((1, 3), 0.01), p_BS_B=lever)
    ds = Dataset(streams={"imu": imu, "gnss": g, "gnss_velocity": gv})
    right_N = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    out = d.initial_state(ds, t0, 0.0, 0.0, yaw)
    np.testing.assert_allclose(out["v_EB_N"], v_EA_N - 0.6 * right_N, atol=1e-9)
    assert np.rad2deg(out["lat"]) == pytest.approx(59.9, abs=1e-9)
    # the one-click path (the same helper) on the same streams
    from navlab.oneclick.config import InitPositionConfig
    from navlab.oneclick.pipeline import initial_position

    ip = InitPositionConfig(stream="gnss", velocity_stream="gnss_velocity")
    out = initial_position(ip, ds.streams, t0, 0.0, 0.0, yaw, imu=imu)
    np.testing.assert_allclose(out["v_EB_N"], v_EA_N - 0.6 * right_N, atol=1e-9)


def test_in_motion_alignment_needs_no_typed_attitude(auv):
    """The bank of filters (8 headings 45° apart, refined by 3 over 1.4 × 45°, 21° apart; σ of
    each its cell's, step/√12; 40 s each) on the moving AUV: the winning hypothesis is within
    2σ of the true heading and the filter started from it ends consistent (heading within 3σ
    after 150 s)."""
    from navlab.processing.pipeline import prepare_run, run_estimator

    cfg = _cfg(in_motion_hypotheses=8, in_motion_refine=3, in_motion_duration="40 s")
    _, _, _, ini, _ = prepare_run(cfg, auv)
    tr = auv.truth
    psi_true = _yaw(np.asarray(tr.arrays["R_NB"][0]))
    st = ini.info["in_motion"]["stages"]
    assert ini.info["heading_source"] == "in_motion" and len(st) == 2
    assert st[0]["weight"][st[0]["chosen"]] > 0.99
    err = (ini.nav.roll_pitch_yaw[2] - psi_true + np.pi) % (2 * np.pi) - np.pi
    assert abs(err) < 2.0 * ini.sigma_att_N[2] and ini.sigma_att_N[2] == \
        pytest.approx(np.deg2rad(21.0 / np.sqrt(12.0)))
    res = run_estimator(cfg, dataset=auv)
    sol = res.solution("filter")
    i = int(np.argmin(np.abs(tr.t - sol.t[-1])))
    e = (sol.yaw[-1] - _yaw(np.asarray(tr.arrays["R_NB"][i])) + np.pi) % (2 * np.pi) - np.pi
    assert abs(e) < 3.0 * sol.sigma_rpy[-1, 2] and np.rad2deg(sol.sigma_rpy[-1, 2]) < 1.0


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


#: the scored Monte Carlo's first seed: its runs are disjoint from the design studies'
#: (``benchmarks/inmotion_consistency.py``: seeds 100–119), so the bank is not scored on the
#: runs it was chosen on
SCORED_SEED = 500


def monte_carlo(runs: int = 50, seconds: float = 600.0, every: float = 30.0,
                first_seed: int = 100) -> dict:
    """``runs`` 10-minute AUV missions (seeds ``first_seed`` on, a random start heading
    each), each processed from the first sample by the in-motion alignment (default bank: 12
    members 30° apart, 7 over 42°, 5 over 8.4°: σ 8.7°, 1.7°, 0.49°; 240 s) and, for
    comparison, from the true state with navigation-grade σ (``mode: truth``). Per epoch
    (every ``every`` s): heading error and σ, horizontal position error and its covariance,
    for NEES."""
    from navlab import nvector as nv
    from navlab.processing.pipeline import run_estimator

    rng = np.random.default_rng(2026 + first_seed - 100)
    yaws = rng.uniform(-180.0, 180.0, runs)
    out: dict = {"yaw_deg": [], "e_psi": [], "s_psi": [], "nees_h": [], "end_h": [],
                 "end_h_truth": [], "end_psi_truth": [], "s_psi_truth": [], "chosen_err": []}
    t_chk = None
    for r in range(runs):
        ds = _auv(seed=first_seed + r, seconds=seconds, yaw_deg=float(yaws[r]))
        tr = ds.truth
        for mode in ("auto", "truth"):  # the start position known to 0.1 m in both
            init = {"sigma_pos": "0.1 m"} if mode == "auto" else {
                "mode": "truth", "sigma_pos": "0.1 m", "sigma_vel": "0.01 m/s",
                "sigma_att": ["0.01 deg", "0.01 deg", "0.1 deg"]}
            res = run_estimator(_cfg(**init), dataset=ds)
            sol = res.solution("filter")
            t_chk = np.arange(every, sol.t[-1] + 1e-9, every)
            k = np.searchsorted(sol.t, t_chk - 1e-6)
            i = np.searchsorted(tr.t, sol.t[k] - 1e-9)
            R = np.asarray(tr.arrays["R_NB"])[i]
            e_psi = _wrap(sol.yaw[k] - np.arctan2(R[:, 1, 0], R[:, 0, 0]))
            d = nv.delta(nv.n_EB_E2p_EB_E(np.asarray(tr.arrays["n_EB_E"])[i],
                                          np.asarray(tr.arrays["z_EB"])[i]), sol.p_EB_E[k])[0]
            eh = d[:, :2]
            if mode == "auto":
                sp = sol.sigma_p_EB_N[k, :2]
                out["nees_h"].append(np.sum((eh / sp) ** 2, axis=1))
                out["e_psi"].append(e_psi)
                out["s_psi"].append(sol.sigma_rpy[k, 2])
                out["end_h"].append(float(np.hypot(*eh[-1])))
                st = res.meta["alignment"]["in_motion"]["stages"][-1]
                psi0 = _yaw(np.asarray(tr.arrays["R_NB"][0]))
                out["chosen_err"].append(float(np.rad2deg(_wrap(
                    np.deg2rad(st["yaw_deg"][st["chosen"]]) - psi0))))
            else:
                out["end_h_truth"].append(float(np.hypot(*eh[-1])))
                out["end_psi_truth"].append(float(e_psi[-1]))
                out["s_psi_truth"].append(float(sol.sigma_rpy[k[-1], 2]))
        out["yaw_deg"].append(float(yaws[r]))
    out["t"] = t_chk
    for key in ("e_psi", "s_psi", "nees_h"):
        out[key] = np.array(out[key])
    return out


@pytest.fixture(scope="module")
def mc():
    from scipy.stats import chi2

    m = monte_carlo(50, first_seed=SCORED_SEED)
    n = m["e_psi"].shape[0]
    z = m["e_psi"] / m["s_psi"]
    m["anees_psi"] = np.mean(z**2, axis=0)
    m["anees_h"] = np.mean(m["nees_h"], axis=0) / 2.0
    m["b1"] = chi2.ppf([0.025, 0.975], n) / n
    m["b2"] = chi2.ppf([0.025, 0.975], 2 * n) / (2 * n)
    m["frac_psi"] = float(np.mean((m["anees_psi"] >= m["b1"][0]) &
                                  (m["anees_psi"] <= m["b1"][1])))
    m["frac_h"] = float(np.mean((m["anees_h"] >= m["b2"][0]) & (m["anees_h"] <= m["b2"][1])))
    m["end_z"] = np.abs(z[:, -1])
    print(f"\nin-motion MC ({n} runs): chosen-hypothesis error (deg) RMS "
          f"{np.sqrt(np.mean(np.square(m['chosen_err']))):.2f}, max "
          f"{np.max(np.abs(m['chosen_err'])):.2f}")
    print("t [s]      " + " ".join(f"{t:6.0f}" for t in m["t"]))
    print("ANEES psi  " + " ".join(f"{a:6.2f}" for a in m["anees_psi"]) +
          f"  bounds [{m['b1'][0]:.2f}, {m['b1'][1]:.2f}] inside {m['frac_psi']:.0%}")
    print("ANEES horiz" + " ".join(f"{a:6.2f}" for a in m["anees_h"]) +
          f"  bounds [{m['b2'][0]:.2f}, {m['b2'][1]:.2f}] inside {m['frac_h']:.0%}")
    print(f"end heading |e|/σ max {m['end_z'].max():.2f}, σ max "
          f"{np.rad2deg(m['s_psi'][:, -1].max()):.4f}°, RMS error "
          f"{np.rad2deg(np.sqrt(np.mean(m['e_psi'][:, -1] ** 2))):.4f}°; truth-start RMS "
          f"{np.rad2deg(np.sqrt(np.mean(np.square(m['end_psi_truth'])))):.4f}° σ "
          f"{np.rad2deg(np.mean(m['s_psi_truth'])):.4f}°")
    print(f"end horizontal error RMS {np.sqrt(np.mean(np.square(m['end_h']))):.2f} m (max "
          f"{np.max(m['end_h']):.2f}); truth-start RMS "
          f"{np.sqrt(np.mean(np.square(m['end_h_truth']))):.2f} m (max "
          f"{np.max(m['end_h_truth']):.2f})")
    return m


@pytest.mark.slow
def test_in_motion_alignment_monte_carlo_acceptance(mc):
    """50 moving starts at random headings, no typed attitude (issue 11 §3 acceptance): after 10
    minutes the heading is within 3σ of the truth with σ ≤ 0.1° in every run (figures:
    docs/estimator.md §12)."""
    assert np.all(mc["end_z"] < 3.0) and np.all(np.rad2deg(mc["s_psi"][:, -1]) <= 0.1)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured (seeds 500–549, disjoint from the design "
                   "study's): horizontal ANEES inside [0.74, 1.30] at 75 % of the epochs — "
                   "inside through convergence, cautious at 270–390 s (0.57–0.67; the "
                   "truth-started filter as cautious); docs/estimator.md §12")
def test_in_motion_alignment_monte_carlo_horizontal_nees(mc):
    """The horizontal-position NEES (2-D, from the σ: the N–E cross term neglected) averaged
    over the 50 runs inside its 95 % χ² bounds at ≥ 90 % of the 30 s epochs (on the design
    study's seeds 100–149: 0.78–1.25 inside [0.74, 1.30] at all 20; with the former bank, σ 3°
    last stage over 120 s: 80 %, 1.68 at 120 s, 0.61 at 60 s; docs/estimator.md §12)."""
    assert mc["frac_h"] >= 0.9


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured (seeds 500–549, disjoint from the design "
                   "study's): heading ANEES inside [0.65, 1.43] at 80 % of the epochs — "
                   "inside through convergence, cautious at 300–390 s (0.56–0.61; "
                   "truth-started end RMS 0.039° vs σ 0.052°); docs/estimator.md §12")
def test_in_motion_alignment_monte_carlo_heading_nees(mc):
    """The heading NEES averaged over the 50 runs inside its 95 % χ² bounds at ≥ 90 % of the
    30 s epochs, from the first sample (seeds 100–149: 0.97–1.34 inside [0.65, 1.43] at all 20;
    former bank 85 %, 1.78 at 120 s, 0.63 at 60 s)."""
    assert mc["frac_psi"] >= 0.9
