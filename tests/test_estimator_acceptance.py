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
