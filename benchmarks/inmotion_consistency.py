"""In-motion alignment (issue 11 §3, docs/estimator.md §12): where the error-state filter is
consistent during heading convergence, and the bank designs compared.

    python benchmarks/inmotion_consistency.py prior 3 --runs 30    # typed prior σ 3°
    python benchmarks/inmotion_consistency.py prior 3 --runs 30 --iekf 3
    python benchmarks/inmotion_consistency.py perfect              # noise-free sensors
    python benchmarks/inmotion_consistency.py bank --runs 20 \\
        --init '{"in_motion_refine": [7], "in_motion_duration": "120 s"}'

``prior S``: the moving AUV of ``tests/test_inmotion.py::_auv`` (240 s, seeds 100…, random
start headings) started with a typed heading = truth + N(0, S°) and ``sigma_yaw`` S° (the
in-motion start's own velocity–heading correlation, no bank): the heading ANEES over the runs
every 15 s (``--iekf``: ``filter.iekf_iterations``; ``--max-interval``:
``filter.max_interval``). ``perfect``: the same AUV with an error-free IMU and a 0.1 mm/s DVL
(the filter told the navigation-grade IMU and 1 cm/s), started ±1°, ±3°, ±6° off with σ 3°:
the heading error over the start's (a linear filter gives the same ratio for every start).
``bank``: ``tests/test_inmotion.py::monte_carlo`` (10-minute missions, the bank
from the first sample) with the ``init`` entries given; heading and horizontal ANEES every
30 s against their 95 % χ² bounds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def prior(s_deg: float, runs: int, seconds: float = 240.0, iekf: int = 1,
          max_interval: float = 1.0) -> dict:
    """Heading ANEES and mean σ [deg] every 15 s from a typed prior N(truth, s_deg²)."""
    from navlab.processing.pipeline import run_estimator
    from test_inmotion import _auv, _cfg, _wrap, _yaw

    rng = np.random.default_rng(7)
    yaws, errs = rng.uniform(-180, 180, runs), rng.normal(0.0, 1.0, runs) * s_deg
    z2, sig = [], []
    for r in range(runs):
        ds = _auv(seed=100 + r, seconds=seconds, yaw_deg=float(yaws[r]))
        tr = ds.truth
        psi0 = np.rad2deg(_yaw(np.asarray(tr.arrays["R_NB"][0])))
        cfg = _cfg(sigma_pos="0.1 m", yaw=f"{psi0 + errs[r]} deg", sigma_yaw=f"{s_deg} deg")
        cfg = cfg.model_copy(update={"filter": cfg.filter.model_copy(update={
            "iekf_iterations": iekf, "max_interval": max_interval})})
        sol = run_estimator(cfg, dataset=ds).solution("filter")
        t = np.arange(15.0, sol.t[-1] + 1e-9, 15.0)
        k = np.searchsorted(sol.t, t - 1e-6)
        i = np.searchsorted(tr.t, sol.t[k] - 1e-9)
        R = np.asarray(tr.arrays["R_NB"])[i]
        e = _wrap(sol.yaw[k] - np.arctan2(R[:, 1, 0], R[:, 0, 0]))
        z2.append((e / sol.sigma_rpy[k, 2]) ** 2)
        sig.append(np.rad2deg(sol.sigma_rpy[k, 2]))
    return {"t": t, "anees": np.mean(z2, axis=0), "sigma_deg": np.mean(sig, axis=0)}


def perfect(starts=(-6.0, -3.0, -1.0, 1.0, 3.0, 6.0), s_deg: float = 3.0) -> dict:
    """Heading error / start error at 1, 20, 40, 60, 90, 120, 150, 200 s, noise-free sensors."""
    from navlab.processing.config import parse_config
    from navlab.processing.pipeline import run_estimator
    from test_inmotion import _auv, _wrap, _yaw

    ds = _auv(seconds=210.0, imu="perfect", dvl_sigma="0.1 mm/s")
    tr = ds.truth
    psi0 = np.rad2deg(_yaw(np.asarray(tr.arrays["R_NB"][0])))
    t = np.array([1.0, 20.0, 40.0, 60.0, 90.0, 120.0, 150.0, 200.0])
    out = {"t": t}
    for e0 in starts:
        cfg = parse_config({
            "imu": {"stream": "imu", "spec": "navigation"},
            "streams": {"dvl": {"model": "dvl_bottom_track", "options": {"sigma": "1 cm/s"}},
                        "depth": {"model": "depth", "options": {"sigma": "0.05 m"}}},
            "init": {"mode": "auto", "lat": "60 deg", "lon": "5 deg", "height": "-50 m",
                     "sigma_pos": "0.1 m", "yaw": f"{psi0 + e0} deg", "sigma_yaw": f"{s_deg} deg"},
            "filter": {"output_rate": 1.0, "smoother": False}})
        sol = run_estimator(cfg, dataset=ds).solution("filter")
        k = np.searchsorted(sol.t, sol.t[0] + t - 1e-6)
        i = np.searchsorted(tr.t, sol.t[k] - 1e-9)
        R = np.asarray(tr.arrays["R_NB"])[i]
        e = np.rad2deg(_wrap(sol.yaw[k] - np.arctan2(R[:, 1, 0], R[:, 0, 0])))
        out[e0] = (e / e0, (np.rad2deg(sol.sigma_rpy[k, 2]) / s_deg) ** 2)
    return out


def bank(runs: int, init: dict) -> dict:
    """``monte_carlo(runs)`` of tests/test_inmotion.py with ``init`` added to the bank runs."""
    from scipy.stats import chi2

    import test_inmotion as ti

    base = ti._cfg

    def cfg(spec="navigation", streams=("dvl", "depth"), **kw):
        return base(spec, streams, **(kw if kw.get("mode") == "truth" else {**init, **kw}))

    ti._cfg = cfg
    try:
        m = ti.monte_carlo(runs)
    finally:
        ti._cfg = base
    n = m["e_psi"].shape[0]
    a1 = np.mean((m["e_psi"] / m["s_psi"]) ** 2, axis=0)
    a2 = np.mean(m["nees_h"], axis=0) / 2.0
    b1, b2 = chi2.ppf([0.025, 0.975], n) / n, chi2.ppf([0.025, 0.975], 2 * n) / (2 * n)
    return {"t": m["t"], "heading": a1, "horizontal": a2, "b1": b1, "b2": b2,
            "chosen_rms": float(np.sqrt(np.mean(np.square(m["chosen_err"])))),
            "chosen_max": float(np.max(np.abs(m["chosen_err"])))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    p = sub.add_parser("prior")
    p.add_argument("sigma_deg", type=float)
    p.add_argument("--runs", type=int, default=30)
    p.add_argument("--iekf", type=int, default=1)
    p.add_argument("--max-interval", type=float, default=1.0)
    sub.add_parser("perfect")
    b = sub.add_parser("bank")
    b.add_argument("--runs", type=int, default=20)
    b.add_argument("--init", default="{}", help="init entries as JSON")
    a = ap.parse_args()
    tic = time.process_time()
    if a.what == "perfect":
        r = perfect()
        print("t [s]            " + " ".join(f"{x:6.0f}" for x in r["t"]))
        for e0 in (k for k in r if k != "t"):
            q, lin = r[e0]
            print(f"start {e0:+4.1f}°: e/e0 " + " ".join(f"{x:6.3f}" for x in q) +
                  "   σ²/σ0² " + " ".join(f"{x:6.3f}" for x in lin))
    elif a.what == "prior":
        r = prior(a.sigma_deg, a.runs, iekf=a.iekf, max_interval=a.max_interval)
        print(f"typed prior σ {a.sigma_deg}°, {a.runs} runs, IEKF {a.iekf}, max_interval "
              f"{a.max_interval} s")
        print("t [s]  " + " ".join(f"{x:5.0f}" for x in r["t"]))
        print("ANEES  " + " ".join(f"{x:5.2f}" for x in r["anees"]))
        print("σ [°]  " + " ".join(f"{x:5.2f}" for x in r["sigma_deg"]))
    else:
        r = bank(a.runs, json.loads(a.init))
        print(f"bank {a.init}, {a.runs} runs: chosen heading error RMS {r['chosen_rms']:.2f}°, "
              f"max {r['chosen_max']:.2f}°")
        print("t [s]      " + " ".join(f"{x:5.0f}" for x in r["t"]))
        for key, bb in (("heading", r["b1"]), ("horizontal", r["b2"])):
            x = r[key]
            inside = np.mean((x >= bb[0]) & (x <= bb[1]))
            print(f"{key:10} " + " ".join(f"{v:5.2f}" for v in x) +
                  f"  [{bb[0]:.2f}, {bb[1]:.2f}] inside {inside:.0%}")
    print(f"CPU {time.process_time() - tic:.0f} s")


if __name__ == "__main__":
    main()
