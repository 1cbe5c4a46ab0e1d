"""Consistency of the DVL + USBL aided INS of the Paper VII case (docs/dvl.md §7).

    python benchmarks/dvl_usbl_consistency.py base 4000 4150     # DVL + USBL + depth
    python benchmarks/dvl_usbl_consistency.py model 4000 4100    # + the vehicle model
    python benchmarks/dvl_usbl_consistency.py base 2000 2050
    python benchmarks/dvl_usbl_consistency.py monterey_flat 1000 1020

The case is the 50-run Monte Carlo's of ``tests/test_auv_model.py`` (the shipped
``auv_model_aided`` pair on two 1 km lines, DVL and USBL out 400–1000 s, 20 Hz IMU), forward
filter only, the initial error drawn from P0 per run as in ``navlab.verify``. ``base`` disables
the vehicle-model stream. ``monterey_flat`` is the Monterey terrain mission's free DVL-INS
(``src/navlab/terrain/missions/terrain_monterey*.yaml``: tactical IMU, DVL, depth) on two of
its lines at constant depth, without the altimeter and the map (the time spans printed are
the AUV case's). Per run and block (pos, vel, att): the time-mean NEES (3 for a
consistent filter) and, per N-E-D component, the mean of (error/σ)² (1); per stream the mean
NIS and its per-component normalised innovation² (accepted samples). Printed: the means over
the runs with their standard errors (from the spread of the per-run means: the runs are
independent, the epochs within a run are not), and the NEES of the seeds' initial attitude
draws — which sets most of a run's attitude NEES (docs/dvl.md §7).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import yaml

BLOCKS = ("pos", "vel", "att")


def case(variant: str):
    """The scenario and configuration of ``variant`` (module docstring)."""
    from navlab.processing.config import parse_config, read_config_data, shipped_configs
    from navlab.sim.scenario import parse_scenario, shipped_scenarios

    if variant == "monterey_flat":
        from pathlib import Path

        mission = Path(__file__).resolve().parents[1] / "src/navlab/terrain/missions"
        d = yaml.safe_load((mission / "terrain_monterey.yaml").read_text())
        d["sensors"].pop("altimeter")
        d["trajectory"]["segments"][1]["n_lines"] = 2
        c = yaml.safe_load((mission / "terrain_monterey.estimator.yaml").read_text())
        c.pop("dataset")
        c["filter"] = {**c["filter"], "smoother": False}
        return parse_scenario(d, "monterey flat"), parse_config(c, "monterey flat")

    d = yaml.safe_load(shipped_scenarios()["auv_model_aided"].read_text())
    d["trajectory"]["pattern"].update(n_lines=2)
    for s in ("dvl", "usbl"):
        d["sensors"][s]["times"]["dropouts"] = [["400 s", "1000 s"]]
    d["imu"]["rate"] = "20 Hz"
    c = read_config_data(shipped_configs()["auv_model_aided"])
    c.pop("dataset")
    c["streams"]["control"]["enabled"] = variant == "model"
    c["filter"] = {**c["filter"], "smoother": False}
    return parse_scenario(d, "auv_model_aided mc"), parse_config(c, "auv_model_aided mc")


def initial_attitude_nees(seed: int) -> float:
    """NEES of the initial attitude error ``navlab.verify`` draws for ``seed`` (the draw is
    ``chol(P0) z`` with z standard normal, so its NEES is ``|z|²``)."""
    from navlab.sim.seeding import sensor_rng

    rng = sensor_rng(seed, "montecarlo", "initial_error")
    z = [rng.multivariate_normal(np.zeros(3), np.eye(3), method="cholesky") for _ in BLOCKS]
    return float(z[2] @ z[2])


def gyro_misalignment_z(scenario, seed: int) -> np.ndarray:
    """The six gyro misalignment angles the simulator draws for ``seed``, in units of their σ
    (the IMU's own random stream: the same draw as in the full simulation)."""
    from navlab.ins.strapdown import MISALIGNMENT_INDEX
    from navlab.sensors.imu import simulate_imu
    from navlab.sim.run import build_imu_spec
    from navlab.sim.seeding import sensor_rng

    spec = build_imu_spec(scenario.imu)
    z = np.zeros((2, 3))
    out = simulate_imu(spec, np.array([0.05, 0.1]), np.full(2, 0.05), z, z,
                       sensor_rng(seed, "imu"))
    M = out.truth.gyro_misalignment
    return np.array([M[i, j] for i, j in MISALIGNMENT_INDEX]) / spec.gyro.to_si().misalignment


def run(scenario, config, seed: int) -> dict:
    """One seeded run: per block the time-mean NEES and the per-component mean (e/σ)² in
    N-E-D; per stream the mean NIS and per-component normalised innovation²."""
    from threadpoolctl import threadpool_limits

    from navlab.processing.loop import run_filter
    from navlab.processing.pipeline import prepare_run
    from navlab.processing.result import wander_R_NL
    from navlab.sim.run import simulate
    from navlab.verify.montecarlo import _perturbed_init, _truth_arrays, _with_seed, nav_errors

    ds = simulate(_with_seed(scenario, seed)).dataset
    imu, used, models, init, imu_model = prepare_run(config, ds)
    init = _perturbed_init(init, seed)
    with threadpool_limits(limits=1, user_api="blas"):
        fr = run_filter(imu, used, models, init, config, imu_model=imu_model)
    e = nav_errors(_truth_arrays(ds.truth, fr.out_t), fr.out_nav)
    R_NL = wander_R_NL(fr.out_nav["R_EL"])
    out: dict = {"t": fr.out_t}
    for i, b in enumerate(BLOCKS):
        eb, P = e[:, 3 * i:3 * i + 3], fr.out_cov[b]
        out[b] = np.einsum("ki,kij,kj->k", eb, np.linalg.inv(P), eb)
        if b != "pos":  # velocity and attitude errors to N-E-D (position is N, E, down already)
            eb = np.einsum("kij,kj->ki", R_NL, eb)
            P = R_NL @ P @ np.swapaxes(R_NL, 1, 2)
        out[b + "_z2"] = eb**2 / np.einsum("kii->ki", P)
    for name in sorted({r.name for r in fr.kf.records}):
        iv = fr.kf.innovations(name)
        a = iv["accepted"]
        out["nis", name] = (iv["nis"][a].mean(),
                            (iv["innovation"][a] ** 2 / np.einsum("kii->ki", iv["S"][a])).mean(0))
    return out


def _mean_sem(x: np.ndarray) -> str:
    x = np.asarray(x, dtype=float)
    return f"{x.mean(0):.3f} ± {x.std(0, ddof=1) / np.sqrt(len(x)):.3f}" if x.ndim == 1 else \
        " ".join(f"{m:.2f}±{s:.2f}" for m, s in
                 zip(x.mean(0), x.std(0, ddof=1) / np.sqrt(len(x)), strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variant", choices=["base", "model", "monterey_flat"])
    ap.add_argument("first", type=int)
    ap.add_argument("stop", type=int)
    a = ap.parse_args()
    scn, cfg = case(a.variant)
    seeds = range(a.first, a.stop)
    tic = time.process_time()
    runs = [run(scn, cfg, s) for s in seeds]
    t = runs[0]["t"]
    print(f"{a.variant}, seeds {a.first}–{a.stop - 1} ({len(runs)} runs, "
          f"{time.process_time() - tic:.0f} s CPU)")
    for key in sorted(k for k in runs[0] if isinstance(k, tuple)):
        print(f"  NIS {key[1]}: {_mean_sem([r[key][0] for r in runs])} (per component "
              f"{_mean_sem(np.array([r[key][1] for r in runs]))})")
    spans = {"all": t >= 0, "before the gap": t < 400, "gap": (t >= 400) & (t < 1000),
             "after": t >= 1000}
    for b in BLOCKS:
        for name, m in spans.items():
            z2 = np.array([r[b + "_z2"][m].mean(0) for r in runs])
            print(f"  {b} {name}: NEES {_mean_sem([r[b][m].mean() for r in runs])}, "
                  f"(e/σ)² N E D {_mean_sem(z2)}")
    z0 = [initial_attitude_nees(s) for s in seeds]
    print(f"  NEES of the initial attitude draws: {_mean_sem(z0)}")
    zm = np.array([gyro_misalignment_z(scn, s) for s in seeds])
    k = np.unravel_index(np.argsort(-np.abs(zm), axis=None)[:3], zm.shape)
    print("  largest gyro misalignment draws [σ]: " + ", ".join(
        f"seed {seeds[i]} angle {j} {zm[i, j]:+.2f}" for i, j in zip(*k, strict=True)))


if __name__ == "__main__":
    main()
