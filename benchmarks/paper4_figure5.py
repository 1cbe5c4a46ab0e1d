"""Gade's Paper IV Figure 5: north-position σ of the Kalman filter and the optimal smoother over a
2-hour gap in the position fixes (straight line east at 45° N, 1 nmi/h IMU, 600 kHz DVL).

    python benchmarks/paper4_figure5.py                  # docs/figures/paper4_figure5.png
    python benchmarks/paper4_figure5.py --sweep-tau      # + crossing time vs DVL error τ
    python benchmarks/paper4_figure5.py --breakdown      # + north σ with one DVL error at a time

The scenario is the shipped ``paper4_dvl_gap`` (the error budget and its sources are in
``docs/paper4.md``); the estimator models the DVL with exactly the scenario's error processes
(read from the simulator's parameters, so the two cannot drift apart). The helpers here are
also used by ``tests/test_paper4.py``.
"""

from __future__ import annotations

import argparse
import copy
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from navlab.processing.config import EstimatorConfig, parse_config
from navlab.processing.pipeline import run_estimator
from navlab.report.errors import truth_errors
from navlab.sim.run import build_sensor, simulate
from navlab.sim.scenario import Scenario, parse_scenario, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "figures" / "paper4_figure5.png"
THRESHOLD_M = 5.0  # the paper's accuracy requirement
#: gyrocompassing accuracy of a 1 nmi/h INS, 0.02°/cos(latitude) (thesis, Paper V §2.2.2)
HEADING_SIGMA_DEG_AT_EQUATOR = 0.02


def scenario_data(name: str = "paper4_dvl_gap") -> dict[str, Any]:
    """The shipped scenario as a mapping (to be modified by callers)."""
    return yaml.safe_load(shipped_scenarios()[name].read_text())


def shortened(data: dict[str, Any], fix_s: float, gap_s: float, end_s: float) -> dict[str, Any]:
    """The same case with fixes for the first ``fix_s``, a gap of ``gap_s`` and fixes for the
    last ``end_s`` seconds."""
    d = copy.deepcopy(data)
    d["trajectory"]["segments"] = [{"duration": f"{fix_s + gap_s + end_s} s"}]
    d["sensors"]["position"]["times"]["dropouts"] = [[f"{fix_s + 0.5} s", f"{fix_s + gap_s} s"]]
    return d


def gap_of(scn: Scenario) -> tuple[float, float, float]:
    """(time of the last fix before the gap, time of the first fix after it, end time) [s]."""
    ((d0, d1),) = scn.sensors["position"].times.dropouts
    rate = scn.sensors["position"].times.rate
    last = math.floor(d0 * rate - 1e-9) / rate
    first = math.ceil(d1 * rate - 1e-9) / rate
    return last, first, sum(seg.duration for seg in scn.trajectory.segments)


def estimator_config(scn: Scenario, gate_prob: float | None = None) -> EstimatorConfig:
    """Filter configuration with the scenario's DVL error processes (σ, τ) and IMU preset."""
    dvl, _ = build_sensor("dvl", scn.sensors["dvl"])
    options: dict[str, Any] = {}
    for what in ("scale", "bias", "misalignment"):
        sigma = np.asarray(getattr(dvl, f"{what}_sigma"), dtype=float)
        if np.any(sigma > 0):
            options[f"{what}_sigma"] = sigma.tolist()
            tau = getattr(dvl, f"{what}_tau")
            if tau is not None:
                options[f"{what}_tau"] = float(tau)
    lat = scn.trajectory.start.lat
    heading_deg = HEADING_SIGMA_DEG_AT_EQUATOR / math.cos(lat)
    return parse_config(
        {
            "imu": {"stream": "imu", "spec": scn.imu.preset},
            "streams": {
                "dvl": {"model": "dvl_bottom_track", "options": options},
                "depth": {"model": "depth"},
                "position": {"model": "gnss_position"},
            },
            "init": {
                "mode": "truth",
                "sigma_pos": [1.0, 1.0, 1.0],
                "sigma_vel": 0.01,
                "sigma_att": ["0.005 deg", "0.005 deg", f"{heading_deg} deg"],
            },
            "filter": {"output_rate": 0.1, "gate_prob": gate_prob},
        }
    )


def run_case(data: dict[str, Any]):
    """Simulate and estimate; returns ``(scenario, dataset, result)``."""
    scn = parse_scenario(data, "paper4 figure 5")
    ds = simulate(scn).dataset
    return scn, ds, run_estimator(estimator_config(scn), dataset=ds)


def closed_form_north_sigma(scn: Scenario, T: np.ndarray) -> np.ndarray:
    """North σ [m] at ``T`` seconds after the last fix from the cross-track velocity error alone:
    ``c = V m_z + b_y`` (DVL yaw misalignment m_z and body-y bias b_y, independent Gauss–Markov
    processes with the same τ, so c is one with σ_c² = V²σ_m² + σ_b²), known exactly at the last
    fix. Then δp_N(T) = ∫₀ᵀ (c − E[c | c(0)]) dt has variance ``2σ_c²τ² g(T/τ)``, the exact
    integral covariance of :func:`navlab.sim.errors.gm_integral_covariance`. A lower bound
    of the filter's σ (which also has the imperfect calibration, heading, white noise)."""
    from navlab.sim.errors import gm_integral_covariance

    dvl, _ = build_sensor("dvl", scn.sensors["dvl"])
    taus = {dvl.bias_tau, dvl.misalignment_tau}
    if len(taus) != 1 or None in taus:
        raise ValueError("closed form needs Gauss–Markov bias and misalignment with one τ")
    speed = float(np.linalg.norm(scn.trajectory.start.v_EB_B))
    sigma_c = math.hypot(speed * dvl.misalignment_sigma[2], dvl.bias_sigma[1])
    tau = float(taus.pop())
    return np.array([math.sqrt(gm_integral_covariance(sigma_c, tau, float(x))[1][1, 1])
                     if x > 0 else 0.0 for x in np.atleast_1d(T)])


def north_error(sol, ds) -> tuple[np.ndarray, np.ndarray]:
    """(t, estimated − true north position [m]) at the solution times inside the truth."""
    e = truth_errors(sol, ds.truth)
    return e.t, e.dp_N[:, 0]


def properties(res, scn: Scenario) -> dict[str, float]:
    """The four figures the paper states, from a result."""
    last, first, _ = gap_of(scn)
    f, s = res.filter, res.smoother
    fn, sn = f.sigma_p_EB_N[:, 0], s.sigma_p_EB_N[:, 0]
    in_gap = (f.t > last) & (f.t < first)
    above = np.flatnonzero(in_gap & (fn > THRESHOLD_M))
    if above.size:
        k = above[0]  # first output above 5 m; interpolate the crossing linearly
        t_cross = float(np.interp(THRESHOLD_M, fn[k - 1 : k + 1], f.t[k - 1 : k + 1]))
    else:
        t_cross = math.inf
    ks = np.flatnonzero(in_gap)[np.argmax(sn[in_gap])]
    return {
        "filter_crosses_after_last_fix_s": t_cross - last,
        "smoother_max_m": float(sn[ks]),
        "smoother_peak_t_s": float(s.t[ks]),
        "gap_middle_t_s": 0.5 * (last + first),
        "gap_length_s": first - last,
        "filter_last_m": float(fn[-1]),
        "smoother_last_m": float(sn[-1]),
        "filter_max_m": float(fn[in_gap].max()),
    }


def plot(res, ds, scn: Scenario, path: Path) -> None:
    from navlab.plots.style import COLORS, new_figure, save

    last, first, end = gap_of(scn)
    f, s = res.filter, res.smoother
    fig, (ax,) = new_figure(1, 1, size=(9.0, 4.8), title=(
        "Paper IV Fig. 5: north position σ (straight line east, 45° N, 1 nmi/h IMU, 600 kHz DVL)"))
    ax.axvspan(0, last, color="tab:blue", alpha=0.08, lw=0)
    ax.axvspan(first, end, color="tab:blue", alpha=0.08, lw=0, label="position fixes")
    ax.plot(f.t, f.sigma_p_EB_N[:, 0], color=COLORS["filter"], lw=1.6, label="Kalman filter σ")
    ax.plot(s.t, s.sigma_p_EB_N[:, 0], color=COLORS["smoother"], lw=1.6, label="smoother σ")
    for sol, which in ((f, "filter"), (s, "smoother")):
        t_e, e = north_error(sol, ds)
        ax.plot(t_e, np.abs(e), color=COLORS[which], lw=0.6, ls=":", label=f"|{which} error|")
    tg = np.linspace(last, first, 200)
    ax.plot(tg, closed_form_north_sigma(scn, tg - last), color="black", lw=0.8, ls="--",
            label="closed form (cross-track GM, calibrated)")
    ax.axhline(THRESHOLD_M, color="grey", lw=0.8, ls="--", label="5 m")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("north position [m]")
    ax.set_xlim(0, end)
    ax.set_ylim(0, None)
    ax.legend(loc="upper left", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    save(fig, path)


def _with_dvl(data: dict[str, Any], **errors: Any) -> dict[str, Any]:
    d = copy.deepcopy(data)
    d["sensors"]["dvl"]["errors"].update(errors)
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=FIGURE)
    ap.add_argument("--sweep-tau", action="store_true", help="crossing time vs the DVL τ")
    ap.add_argument("--breakdown", action="store_true", help="north σ per DVL error source")
    args = ap.parse_args()
    data = scenario_data()
    t0 = time.perf_counter()
    scn, ds, res = run_case(data)
    props = properties(res, scn)
    plot(res, ds, scn, args.output)
    print(f"figure: {args.output}  ({time.perf_counter() - t0:.0f} s)")
    for k, v in props.items():
        print(f"  {k:34s} {v:10.4f}")
    last, first, _ = gap_of(scn)
    for which in ("filter", "smoother"):
        sol = getattr(res, which)
        t_e, e = north_error(sol, ds)
        z = np.abs(e) / np.interp(t_e, sol.t, sol.sigma_p_EB_N[:, 0])
        in_gap = (t_e > last) & (t_e < first)
        print(f"  {which} max |north error|/σ in the gap  {z[in_gap].max():.2f}")
    T = np.array([2135.0, first - last - 10.0])
    print("  closed form at", T, "s:", np.round(closed_form_north_sigma(scn, T), 3))
    if args.sweep_tau:
        print("DVL τ [s] | filter crosses 5 m after the last fix [s] | smoother max [m]")
        for tau in (600, 1800, 3600, 7200):
            d = _with_dvl(data, scale_tau=tau, bias_tau=tau, misalignment_tau=tau)
            scn_t, _, res_t = run_case(d)
            p = properties(res_t, scn_t)
            print(f"  {tau:6d} | {p['filter_crosses_after_last_fix_s']:8.0f} | "
                  f"{p['smoother_max_m']:.2f}")
    if args.breakdown:
        last = gap_of(scn)[0]
        at = last + 2500.0
        zero = {"scale_sigma": 0.0, "bias_sigma": 0.0, "misalignment_sigma": 0.0}
        print(f"north σ of the filter at {at:.0f} s (2500 s after the last fix) [m]:")
        for keep in ("scale_sigma", "bias_sigma", "misalignment_sigma", None):
            errs = dict(zero)
            if keep is not None:
                errs[keep] = data["sensors"]["dvl"]["errors"][keep]
            _, _, res_b = run_case(_with_dvl(data, **errs))
            f = res_b.filter
            print(f"  only {keep or 'white noise + IMU'}: "
                  f"{np.interp(at, f.t, f.sigma_p_EB_N[:, 0]):.2f}")


if __name__ == "__main__":
    main()
