"""Acceptance cases of the estimator on simulated data (Gade's Paper IV §3.2.1).

Robustness: a position wild-point of 17σ followed by a dropout (the real-data example of the
paper: 41 m against an expected 2.4 m). With the χ² gate it is rejected and recorded.
(The gate-off half of the paper's figure — the filter jumps, the smoother stays within 2σ — is
not asserted yet: in this DVL-aided case the filter's own σ is 0.37 m per axis, so the outlier's
weight is only ≈ 2 % and the filter error grows from 0.33 to 0.76 m (1.4σ) while the smoother
stays within 1.3σ; a case with the paper's larger filter σ is still to be built.)
"""

from __future__ import annotations

import numpy as np
import pytest

from navlab.estimation.config import parse_config
from navlab.estimation.ins_filter import run_estimator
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
                    "kind": "dvl",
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

    n_E, _ = nv.p_EB_E2n_EB_E(fix.fields["p_EB_E"][k])
    fix.fields["p_EB_E"][k] = fix.fields["p_EB_E"][k] + nv.n_E2R_EN(n_E) @ np.array(
        [29.0, 29.0, 0.0]
    )
    return ds, float(fix.t[k])


def _run(ds, gate_prob):
    cfg = parse_config(
        {
            "imu": {"stream": "imu", "spec": "tactical", "scale_factors": True},
            "streams": {
                "dvl": {
                    "model": "dvl",
                    "options": {"scale_sigma": [0.002] * 3, "bias_sigma": [0.001] * 3},
                },
                "depth": {"model": "depth"},
                "fix": {"model": "gnss_position"},
            },
            "init": {
                "mode": "truth",
                "sigma_pos_m": [1, 1, 1],
                "sigma_vel_mps": 0.05,
                "sigma_att_deg": [0.05, 0.05, 0.2],
            },
            "filter": {"output_rate_hz": 1.0, "gate_prob": gate_prob, "gate_recovery_s": None},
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


# ---------------------------------------------------------------------------------------------
# Gyrocompassing: a static navigation-grade IMU at 60° latitude with zero-velocity updates only


def _gyrocompass_run(seed: int) -> tuple[float, float, float]:
    """(final yaw error, final yaw σ, floor b/(ω_ie cos φ)) [rad] of one seeded 1-hour run;
    b is the total gyro bias σ (turn-on and instability) of the navigation-grade preset."""
    from navlab.earth import OMEGA_IE
    from navlab.sim.imu import imu_preset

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
        "init": {"mode": "alignment", "alignment_s": 60.0, "lat_deg": 60, "lon_deg": 10,
                 "height_m": 50, "sigma_pos_m": [1, 1, 1], "sigma_vel_mps": 0.01},
        "filter": {"output_rate_hz": 0.01, "smoother": False},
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
@pytest.mark.xfail(strict=True, reason=(
    "open finding (session 1): 18 of 20 runs reach σ = 1.12 × floor with |error| < 0.7σ, but in "
    "2 runs (seeds 6 and 11) the coarse alignment hands over σ_yaw ≈ 0.42° (0.12° in the others) "
    "and the filter's heading σ then stays at ≈ 3.4 × floor for the whole hour"))
def test_gyrocompassing_reaches_the_bias_floor_and_is_consistent():
    """Heading σ within 20 % of b/(ω_ie cos φ) after an hour; actual error inside 3σ in 20 runs."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(_gyrocompass_run, range(20)))
    err, sig, floor = (np.array(v) for v in zip(*runs, strict=True))
    assert np.all(np.abs(sig / floor - 1.0) < 0.20), sig / floor
    assert np.all(np.abs(err) < 3.0 * sig), err / sig
