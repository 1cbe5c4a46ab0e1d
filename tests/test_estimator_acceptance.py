"""Acceptance cases of the estimator on simulated data (Gade's Paper IV §3.2.1).

Robustness: a position wild-point of 17σ followed by a dropout (the real-data example of the
paper: 41 m against an expected 2.4 m). With the χ² gate it is rejected and recorded (a tactical
case with frequent fixes, where the filter's σ is only 0.37 m and the outlier's weight ≈ 2 %).
The gate-off half (the filter jumps, the smoother stays within 2σ) uses the paper's situation:
a HUGIN-class DVL-aided INS with DGPS+USBL fixes where the wild point is the first fix after a
15-minute dropout (filter σ 2.3 m, weight ≈ 48 %), followed by a 60 s dropout (docs/paper4.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from navlab.processing.config import parse_config
from navlab.processing.pipeline import run_estimator
from navlab.sim.run import simulate
from navlab.sim.scenario import parse_scenario

SIGMA_FIX = 2.4  # m, horizontal σ of the position fixes (as in the paper's example)
T_WILD = 400.0  # s, time of the wild point; fixes drop out for 300 s after it


def _dataset():
    scn = parse_scenario(
        {
            "name": "wild_point",
            "seed": 21,
            "trajectory": {
                "start": {
                    "lat": "63.4 deg",
                    "lon": "10.4 deg",
                    "height": "-80 m",
                    "yaw": "45 deg",
                    "v_EB_B": {"value": [2, 0, 0], "unit": "m/s"},
                },
                "segments": [
                    {"duration": "300 s"},
                    {"duration": "90 s", "omega_LB_B": {"value": [0, 0, 1], "unit": "deg/s"}},
                    {"duration": "510 s"},
                ],
            },
            "imu": {"rate": "100 Hz", "preset": "tactical"},
            "sensors": {
                "dvl": {
                    "kind": "dvl_bottom_track",
                    "times": {"rate": "1 Hz"},
                    "errors": {"scale_sigma": "0.2 %", "bias_sigma": "1 mm/s", "sigma": "5 mm/s"},
                },
                "depth": {"kind": "depth", "times": {"rate": "1 Hz"}},
                "fix": {
                    "kind": "gnss_position",
                    "times": {
                        "rate": "0.3333333333333333 Hz",
                        "dropouts": [[f"{T_WILD + 1} s", f"{T_WILD + 300} s"]],
                    },
                    "errors": {"sigma_N": {"value": [SIGMA_FIX, SIGMA_FIX, 5.0], "unit": "m"}},
                },
            },
        }
    )
    ds = simulate(scn).dataset
    fix = ds.streams["fix"]
    k = int(np.argmin(np.abs(fix.t - T_WILD)))
    # 41 m north-east at the fix (17σ of the 2.4 m horizontal σ), in ECEF via the local N frame
    from navlab import nvector as nv

    n_E, _ = nv.p_EB_E2n_EB_E(fix.fields["p_ES_E"][k])
    fix.fields["p_ES_E"][k] = fix.fields["p_ES_E"][k] + nv.n_E2R_EN(n_E) @ np.array(
        [29.0, 29.0, 0.0]
    )
    return ds, float(fix.t[k])


def _run(ds, gate_prob):
    cfg = parse_config(
        {
            "imu": {"stream": "imu", "spec": "tactical", "scale_factors": True},
            "streams": {
                "dvl": {
                    "model": "dvl_bottom_track",
                    "options": {"scale_sigma": [0.002] * 3, "bias_sigma": [0.001] * 3},
                },
                "depth": {"model": "depth"},
                "fix": {"model": "gnss_position"},
            },
            "init": {
                "mode": "truth",
                "sigma_pos": [1, 1, 1],
                "sigma_vel": 0.05,
                "sigma_att": ["0.05 deg", "0.05 deg", "0.2 deg"],
            },
            "filter": {"output_rate": 1.0, "gate_prob": gate_prob, "gate_recovery": None},
        }
    )
    return run_estimator(cfg, dataset=ds)


@pytest.fixture(scope="module")
def wild():
    return _dataset()


def test_wild_point_is_rejected_by_the_gate(wild):
    ds, t_wild = wild
    res = _run(ds, 0.9999)
    rejected_t = list(res.rejected["t"])
    assert rejected_t == [pytest.approx(t_wild)]
    assert res.rejected["stream"] == ["fix"]
    assert res.rejected["nis"][0] > 17.0**2 * 0.5  # far beyond any gate


# Paper IV §3.2.1 as in the paper: DGPS+USBL fixes (σ 2.4 m) at 1 Hz for 300 s, a 15-min
# dropout, the 41 m (17σ) wild point as the first fix after it, a 60 s dropout, then sound
# fixes for 540 s; the DVL-aided INS of Figure 5 (1 nmi/h IMU, WHN-600 error budget), going
# north-west. Three estimator runs, 14–37 s on the shared machine.
PAPER_T_WILD = 1200.0
PAPER_WILD_N = np.array([29.0, 29.0, 0.0])  # m, north-east-down: 41 m horizontally


def _paper_case():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "paper4_figure5.py"
    spec = importlib.util.spec_from_file_location("paper4_figure5", path)
    fig5 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fig5)
    d = fig5.scenario_data()
    d["name"], d["seed"] = "paper4_wild_point", 21
    d["imu"]["rate"] = "20 Hz"  # a straight line: the navigation is exact at any rate
    d["trajectory"] = {
        "start": {"lat": "59.4 deg", "lon": "10.5 deg", "height": "-80 m", "yaw": "-45 deg",
                  "v_EB_B": {"value": [2, 0, 0], "unit": "m/s"}},
        "segments": [{"duration": "1800 s"}],
    }
    t = PAPER_T_WILD
    d["sensors"]["position"] = {
        "kind": "gnss_position",
        "times": {"rate": "1 Hz", "dropouts": [["300.5 s", f"{t} s"], [f"{t + 0.5} s",
                                                                         f"{t + 60} s"]]},
        "errors": {"sigma_N": {"value": [SIGMA_FIX, SIGMA_FIX, 5.0], "unit": "m"}},
    }
    scn = parse_scenario(d)
    return scn, fig5


@pytest.fixture(scope="module")
def paper_wild():
    """Datasets with and without the wild point (otherwise identical) and the results."""
    from navlab import nvector as nv

    scn, fig5 = _paper_case()
    clean, ds = simulate(scn).dataset, simulate(scn).dataset
    fix = ds.streams["position"]
    k = int(np.argmin(np.abs(fix.t - PAPER_T_WILD)))
    assert fix.t[k] == PAPER_T_WILD and fix.t[k - 1] == 300.0 and fix.t[k + 1] == 1260.0
    n_E, _ = nv.p_EB_E2n_EB_E(fix.fields["p_ES_E"][k])
    R_EN = nv.n_E2R_EN(n_E)
    e_E = R_EN @ PAPER_WILD_N
    fix.fields["p_ES_E"][k] = fix.fields["p_ES_E"][k] + e_E
    off = fig5.estimator_config(scn, gate_prob=None)
    return {
        "ds": ds, "clean": clean, "k": k, "e_E": e_E, "R_EN": R_EN,
        "gated": run_estimator(fig5.estimator_config(scn, gate_prob=0.9999), dataset=ds),
        "off": run_estimator(off, dataset=ds),
        "off_clean": run_estimator(off, dataset=clean),
    }


def test_paper_wild_point_is_rejected_when_the_filter_sigma_is_large(paper_wild):
    res = paper_wild["gated"]
    mine = [t for t, s in zip(res.rejected["t"], res.rejected["stream"], strict=True)
            if s == "position"]
    assert mine == [pytest.approx(PAPER_T_WILD)]


def test_paper_wild_point_gate_off_filter_jumps_smoother_stays_within_2_sigma(paper_wild):
    """Outlier-caused displacement Δ = estimate(with) − estimate(without), N and E: the filter's
    jump equals the Kalman gain's (S − R)S⁻¹e (from the recorded innovation covariance S), is
    > 5σ and stays > 5σ through the dropout; the smoother's |Δ| stays < 2σ everywhere (the
    paper: "barely affected"). (The smoother's total error, its own random error plus Δ, is
    not bounded here: it is a single seed's random error; with this seed it reaches 2.07σ
    east 40 s before the outlier, and 3.0σ east without any outlier at the start of the run.)"""
    from navlab.report.errors import truth_errors

    w = paper_wild
    res, clean = w["off"], w["off_clean"]
    d = {}
    for which in ("filter", "smoother"):
        e1 = truth_errors(getattr(res, which), w["ds"].truth)
        e0 = truth_errors(getattr(clean, which), w["clean"].truth)
        d[which] = (e1.t, e1.dp_N[:, :2] - e0.dp_N[:, :2], e1.sigma_p[:, :2])
    t, D, sig = d["filter"]
    i = int(np.argmin(np.abs(t - PAPER_T_WILD)))
    assert t[i] == PAPER_T_WILD  # the output at the epoch is after its update
    inn = res.innovations["position"]
    q = int(np.argmin(np.abs(inn["t"] - PAPER_T_WILD)))
    S, R = inn["S"][q], w["ds"].streams["position"].cov[w["k"]]
    predicted = (w["R_EN"].T @ ((S - R) @ np.linalg.solve(S, w["e_E"])))[:2]
    np.testing.assert_allclose(D[i], predicted, rtol=1e-3)
    assert np.all(np.abs(D[i]) > 5 * sig[i])
    during = (t >= PAPER_T_WILD) & (t < PAPER_T_WILD + 60)
    assert np.all(np.abs(D[during]) > 5 * sig[during])
    t, D, sig = d["smoother"]
    assert np.all(np.abs(D) < 2 * sig)  # measured ≤ 1.24σ (29 m·σ_s/R = 1.3σ at the epoch)


# ---------------------------------------------------------------------------------------------
# Gyrocompassing: a static navigation-grade IMU at 60° latitude with zero-velocity updates only


def _gyrocompass_run(seed: int) -> tuple[float, float, float]:
    """(final yaw error, final yaw σ, floor b/(ω_ie cos φ)) [rad] of one seeded 1-hour run;
    b is the total gyro bias σ (turn-on and instability) of the navigation-grade preset."""
    from navlab.earth import OMEGA_IE
    from navlab.sensors.imu import imu_preset

    scn = parse_scenario({
        "name": "gyrocompass", "seed": seed,
        "trajectory": {"start": {"lat": "60 deg", "lon": "10 deg", "height": "50 m",
                                 "yaw": f"{(37 * seed) % 360} deg"},
                       "segments": [{"duration": "3600 s"}]},
        "imu": {"rate": "20 Hz", "preset": "navigation"},
        "sensors": {"zupt": {"kind": "zupt", "times": {"rate": "0.2 Hz"},
                             "errors": {"sigma": {"value": [1, 1, 1], "unit": "mm/s"}}}},
    })
    ds = simulate(scn).dataset
    # no heading is given: coarse alignment (levelling + analytic gyrocompassing) on the first
    # 60 s, then the filter gyrocompasses as part of its estimation
    cfg = parse_config({
        "imu": {"stream": "imu", "spec": "navigation"},
        "streams": {"zupt": {"model": "zupt"}},
        "init": {"mode": "alignment", "alignment_duration": 60.0, "lat": "60 deg", "lon": "10 deg",
                 "height": 50, "sigma_pos": [1, 1, 1], "sigma_vel": 0.01},
        "filter": {"output_rate": 0.01, "smoother": False},
    })
    res = run_estimator(cfg, dataset=ds)
    sol = res.solution("filter")
    true_yaw = np.deg2rad((37 * seed) % 360)
    err = (sol.yaw[-1] - true_yaw + np.pi) % (2 * np.pi) - np.pi
    g = imu_preset("navigation").gyro
    # the gyro's total bias σ: turn-on bias and bias instability (Gauss–Markov σ), °/h
    bias = np.deg2rad(np.hypot(g.bias, g.bias_instability) / 3600.0)
    floor = bias / (OMEGA_IE * np.cos(np.deg2rad(60.0)))
    return float(err), float(sol.sigma_rpy[-1, 2]), float(floor)


@pytest.mark.slow
def test_gyrocompassing_reaches_the_bias_floor_and_is_consistent():
    """Heading σ within 20 % of b/(ω_ie cos φ) after an hour; actual error inside 3σ in 20 runs.

    Session-1 finding (seeds 6, 11 stuck at 3.4 × floor), found in session 2: the simulated
    accelerometer scale-factor error (100 ppm σ; −235 ppm on z in seed 6) makes the static
    |f| differ from g by 2.3e-3 m/s², which the old hand-over (attitude σ only, biases zero and
    uncorrelated) left to the filter as a vertical acceleration: the first two ZUPTs were
    rejected, and the gate's lock-out recovery inflated the whole covariance, gyro biases
    included, by NIS/dof ≈ 12 — a heading floor 3.4× too high for the rest of the hour. The
    alignment now hands over its joint posterior (vertical accelerometer error from g − |f̄|,
    tilt ↔ accelerometer-bias and heading ↔ gyro-bias correlations): no ZUPT is rejected and
    every run ends at 1.125 × floor (the random-walk bias model's growth over the hour), RMS
    e/σ 0.91 over the 20 runs."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(_gyrocompass_run, range(20)))
    err, sig, floor = (np.array(v) for v in zip(*runs, strict=True))
    assert np.all(np.abs(sig / floor - 1.0) < 0.20), sig / floor
    assert np.all(np.abs(err) < 3.0 * sig), err / sig
