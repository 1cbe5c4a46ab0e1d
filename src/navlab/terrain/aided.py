"""Terrain-aided navigation behind ``navlab terrain`` (an *application*: it runs the process
layer): the free INS filter → the terrain filter's fixes → the INS filter with the fixes.

1. The estimator configuration runs without fix streams: the free (DVL-)INS solution is the
   dead-reckoned track (:class:`~navlab.terrain.fixes.DrTrack`: its position, depth, attitude,
   σ_z and horizontal velocity σ at the output rows).
2. The point-mass filter (or TERCOM) matches the altimeter/multibeam soundings along that track
   with the map and makes fixes of decorrelated information (:mod:`navlab.terrain.pmf`).
3. The fixes, a ``terrain_fix`` stream, are added to the dataset and the same configuration
   runs again with them (model ``terrain_fix``, the position-fix kernel) — HUGIN's TerrP
   scheme, post-processed. Smoother included.

:func:`run_once` does this for one seeded simulation and returns the errors of free filter,
aided filter and smoother and the PMF's own error/σ; :func:`monte_carlo` stacks seeds
(``docs/terrain.md``: the Monterey acceptance).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navlab import nvector as nv
from navlab.data import Dataset

from .fixes import DrTrack, TerrainOptions, fix_stream, run_pmf, run_tercom, soundings
from .geometry import load_map

Array = NDArray[np.float64]

#: the shipped missions: synthetic ``terrain_hills`` and the Monterey acceptance mission
#: (scenario, ``.estimator.yaml``, ``.terrain.yaml``)
MISSIONS = Path(__file__).resolve().parent / "missions"
#: the Monterey acceptance mission is flown terrain-following at 40 m altitude
MONTEREY_FOLLOW = {"altitude": 40.0}

__all__ = [
    "MISSIONS",
    "MONTEREY_FOLLOW",
    "TerrainErrors",
    "TerrainRun",
    "dr_track",
    "flat_terrain_summary",
    "monte_carlo",
    "monterey_mission",
    "predicted_sigma_along",
    "run_once",
    "run_terrain",
    "simulate_mission",
    "summary",
]


def dr_track(run: Any, smoothed: Any = None) -> DrTrack:
    """The DR track of a :class:`~navlab.processing.loop.FilterRun` at its output rows (of its
    :class:`~navlab.processing.smoothing.SmoothedRun` ``smoothed`` when given)."""
    from navlab.processing.result import wander_R_NL

    src = run if smoothed is None else smoothed
    nav = src.out_nav
    n_E = -nav["R_EL"][:, :, 2]
    lat, lon = nv.n_E2lat_lon(n_E)
    R_NL = wander_R_NL(nav["R_EL"])
    sv = np.sqrt(np.maximum(np.linalg.eigvalsh(src.out_cov["vel"][:, :2, :2])[:, 1], 0.0))
    sz = np.sqrt(np.maximum(src.out_cov["pos"][:, 2, 2], 0.0))
    return DrTrack(np.asarray(run.out_t, float), np.asarray(lat), np.asarray(lon),
                   np.asarray(nav["z_EB"], float), R_NL @ nav["R_LB"], sz, sv)


def horizontal_cov_N(run: Any, row: int) -> Array:
    """The horizontal N/E position covariance [m²] at output row ``row`` of a filter or
    smoothed run."""
    from navlab.processing.initial import pos_jacobian_NED

    nav = run.out_nav
    J = pos_jacobian_NED(nav["R_EL"][row:row + 1], nav["z_EB"][row:row + 1])[0]
    P = J @ run.out_cov["pos"][row] @ J.T
    return P[:2, :2]


@dataclass
class TerrainRun:
    """``free`` and ``aided`` filter runs, ``smoothed`` aided run, the fix stream ``fixes``,
    the PMF history ``pmf`` (``None`` for TERCOM), the DR track ``dr``."""

    free: Any
    aided: Any
    smoothed: Any
    fixes: Any
    pmf: Any
    dr: DrTrack
    seconds: dict[str, float] = field(default_factory=dict)


def run_terrain(config: Any, dataset: Dataset, terrain_map: Any, stream: str,
                opt: TerrainOptions | None = None, *, init: Any = None,
                fix_name: str = "terrain", smooth_aided: bool = True) -> TerrainRun:
    """Free filter → terrain fixes from ``stream`` on ``terrain_map`` (a :class:`Map`, path
    or ``synthetic:<name>``) → aided filter (+ smoother). ``config``: the estimator
    configuration without the fix stream; ``init``: a :class:`FilterInit` to use for both runs
    (default: the configuration's)."""
    from threadpoolctl import threadpool_limits

    from navlab.processing.config import StreamConfig
    from navlab.processing.loop import run_filter
    from navlab.processing.pipeline import prepare_run
    from navlab.processing.smoothing import smooth

    opt = opt or TerrainOptions()
    m = load_map(terrain_map)
    if stream not in dataset.streams:
        raise ValueError(f"terrain: no stream {stream!r} in the dataset; streams are "
                         f"{sorted(dataset.streams)}")
    sec = {}
    tic = time.perf_counter()
    imu, used, models, init0, imu_model = prepare_run(config, dataset)
    init = init0 if init is None else init
    with threadpool_limits(limits=1, user_api="blas"):
        free = run_filter(imu, used, models, init, config, imu_model=imu_model)
        free_sm = smooth(free) if opt.dr == "smoothed" else None
    sec["free"] = time.perf_counter() - tic
    tic = time.perf_counter()
    dr = dr_track(free, free_sm)
    snd = soundings(dataset.streams[stream], dr, opt.decimate)
    if snd.t.size == 0:
        raise ValueError(f"terrain: stream {stream!r} has no valid sounding in the track's span")
    hist = None
    if opt.method == "pmf":
        row = int(np.clip(np.searchsorted(free.out_t, snd.t[0]), 0, free.out_t.size - 1))
        hist = run_pmf(m, snd, dr, horizontal_cov_N(free if free_sm is None else free_sm, row),
                       opt)
        fixes = hist.fixes
    else:
        fixes = run_tercom(m, snd, dr, opt)
    fs = fix_stream(fixes, dr, fix_name, opt.vertical_sigma, source=f"{opt.method} {m.name}")
    sec["terrain"] = time.perf_counter() - tic
    tic = time.perf_counter()
    ds2 = Dataset(streams={**dataset.streams, fix_name: fs}, truth=dataset.truth,
                  meta=dataset.meta, validate=False)
    cfg2 = config.model_copy(update={"streams": {**config.streams,
                                                 fix_name: StreamConfig(model="terrain_fix")}})
    imu, used, models, _, imu_model = prepare_run(cfg2, ds2)
    with threadpool_limits(limits=1, user_api="blas"):
        aided = run_filter(imu, used, models, init, cfg2, imu_model=imu_model)
        sm = smooth(aided) if smooth_aided else None
    sec["aided"] = time.perf_counter() - tic
    return TerrainRun(free, aided, sm, fs, hist, dr, sec)


# ---------------------------------------------------------------------------------------------
# Monte Carlo


@dataclass(frozen=True)
class TerrainErrors:
    """One seeded run: output times ``t`` (M,); per solution (``free``, ``filter``,
    ``smoother``) NEES (M,3) of pos/vel/att and N-E-D errors (M,9) (as
    :class:`navlab.verify.montecarlo.RunErrors`); the PMF's epochs ``pmf_t`` (K,), its error
    of the DR error ``pmf_err`` (K,2) [m], covariance ``pmf_P`` (K,2,2) and the map's slope
    ``pmf_slope`` (K,) [m/m] at the true position (flat terrain: small); the fixes' times,
    errors (F,2) and covariances (F,2,2); ``seconds``."""

    seed: int
    t: Array
    nees: dict[str, Array]
    err_ned: dict[str, Array]
    pmf_t: Array
    pmf_err: Array
    pmf_P: Array
    pmf_slope: Array
    fix_t: Array
    fix_err: Array
    fix_P: Array
    seconds: dict[str, float]


def _true_dr_error(truth: Any, dr: DrTrack, t: Array) -> Array:
    """``p_true − p_DR`` north/east [m] at ``t``, in N at the DR point."""
    from navlab.report.errors import truth_at

    tr = truth_at(truth, t)
    d = dr.at(t)
    n_dr = nv.lat_lon2n_E(d.lat, d.lon)
    p_AB_N, _ = nv.delta(n_dr, tr["n_EB_E"])
    return np.asarray(p_AB_N)[:, :2]


def simulate_mission(scenario: Any, terrain_map: Any = None, follow: dict | None = None,
                     seed: int | None = None) -> Dataset:
    """The dataset of ``scenario`` (with ``seed``), flown terrain-following over
    ``terrain_map`` when ``follow`` gives the :func:`~navlab.terrain.mission.terrain_following`
    keywords (``altitude`` [m], …)."""
    from navlab.sim.run import build_trajectory, simulate

    from .mission import terrain_following

    if seed is not None:
        scenario = scenario.model_copy(update={"seed": int(seed)})
    traj = None
    if follow:
        traj = terrain_following(build_trajectory(scenario.trajectory), load_map(terrain_map),
                                 **follow)
    return simulate(scenario, trajectory=traj).dataset


def predicted_sigma_along(scenario: Any, terrain_map: Any, follow: dict | None, t: Array,
                          sigma: float, *, radius: float = 50.0, soundings: int = 28) -> Array:
    """The information measure's predicted fix σ [m] (:func:`~navlab.terrain.information.
    information_map`: ``soundings`` soundings of σ ``sigma`` within ``radius``) at the true
    positions of the mission at the times ``t`` (the trajectory is the same in every seed)."""
    from navlab.sim.run import build_trajectory

    from .information import information_map
    from .maps import Map
    from .mission import terrain_following

    m = load_map(terrain_map)
    traj = build_trajectory(scenario.trajectory)
    if follow:
        traj = terrain_following(traj, m, **follow)
    lat, lon = nv.n_E2lat_lon(np.asarray(traj.truth(np.asarray(t, float)).n_EB_E))
    s = information_map(m, sigma, radius=radius, soundings=soundings)
    grid = Map(m.x, m.y, np.minimum(s, 1e6), m.crs, m.origin, name="predicted σ")
    val, _, st = grid.lookup(lat, lon)
    return np.where(st == 0, val, np.inf)


def run_once(scenario: Any, config: Any, terrain_map: Any, stream: str,
             opt: TerrainOptions | None = None, seed: int = 0, *, follow: dict | None = None,
             perturb_init: bool = True, smooth_aided: bool = True) -> TerrainErrors:
    """Simulate ``scenario`` with ``seed`` (terrain-following with ``follow``), run
    :func:`run_terrain` with the initial error drawn from the configuration's P0 (the same for
    the free and aided runs) and return the errors."""
    from navlab.processing.pipeline import prepare_run
    from navlab.verify.montecarlo import _errors, _perturbed_init, _truth_arrays

    tic = time.perf_counter()
    ds = simulate_mission(scenario, terrain_map, follow, seed)
    sim_s = time.perf_counter() - tic
    _, _, _, init, _ = prepare_run(config, ds)
    if perturb_init and config.init.mode == "truth":
        init = _perturbed_init(init, seed)
    tr = run_terrain(config, ds, terrain_map, stream, opt, init=init, smooth_aided=smooth_aided)
    truth = _truth_arrays(ds.truth, tr.aided.out_t)
    nees, ned = {}, {}
    nees["free"], ned["free"] = _errors(truth, tr.free.out_nav, tr.free.out_cov)
    nees["filter"], ned["filter"] = _errors(truth, tr.aided.out_nav, tr.aided.out_cov)
    if tr.smoothed is not None:
        nees["smoother"], ned["smoother"] = _errors(truth, tr.smoothed.out_nav,
                                                    tr.smoothed.out_cov)
    if tr.pmf is not None:
        from navlab.report.errors import truth_at

        pe = _true_dr_error(ds.truth, tr.dr, tr.pmf.t) - tr.pmf.m
        pt, pP = tr.pmf.t, tr.pmf.P
        la, lo = nv.n_E2lat_lon(truth_at(ds.truth, pt)["n_EB_E"])
        _, g, _ = load_map(terrain_map).lookup(la, lo)
        slope = np.hypot(g[:, 0], g[:, 1])
    else:
        pt, pe, pP, slope = np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0)
    fx = tr.pmf.fixes if tr.pmf is not None else []
    ft = np.array([f.t for f in fx])
    fe = (_true_dr_error(ds.truth, tr.dr, ft) - np.array([f.m for f in fx])
          if fx else np.zeros((0, 2)))
    fP = np.array([f.C for f in fx]) if fx else np.zeros((0, 2, 2))
    return TerrainErrors(int(seed), tr.aided.out_t.copy(), nees, ned, pt, pe, pP, slope, ft, fe, fP,
                         {"simulate": sim_s, **tr.seconds})


def _job(args: tuple) -> TerrainErrors:
    return run_once(*args[:5], seed=args[5], follow=args[6], smooth_aided=args[7])


def monte_carlo(scenario: Any, config: Any, terrain_map: Any, stream: str,
                opt: TerrainOptions | None = None, seeds: Any = range(50),
                workers: int = 1, progress: Any = None, follow: dict | None = None,
                smooth_aided: bool = False, save_dir: Any = None) -> list[TerrainErrors]:
    """:func:`run_once` for each seed (``workers`` processes); the runs in seed order.
    ``save_dir``: each finished run is also pickled there (``run_<seed>.pkl``; a run found
    there is not repeated), so a long study can be stopped and resumed."""
    import pickle
    from concurrent.futures import ProcessPoolExecutor, as_completed

    done: dict[int, TerrainErrors] = {}
    save = Path(save_dir) if save_dir is not None else None
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        for s in seeds:
            f = save / f"run_{int(s)}.pkl"
            if f.is_file():
                done[int(s)] = pickle.loads(f.read_bytes())
    jobs = [(scenario, config, terrain_map, stream, opt, int(s), follow, smooth_aided)
            for s in seeds if int(s) not in done]

    def finished(r: TerrainErrors) -> None:
        done[r.seed] = r
        if save is not None:
            (save / f"run_{r.seed}.pkl").write_bytes(pickle.dumps(r))
        if progress:
            progress(len(done), len(jobs))

    if workers <= 1:
        for j in jobs:
            finished(_job(j))
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for fut in as_completed([ex.submit(_job, j) for j in jobs]):
                finished(fut.result())
    return [done[int(s)] for s in seeds]


def summary(runs: list[TerrainErrors], prob: float = 0.95) -> dict[str, Any]:
    """Acceptance figures of stacked runs: horizontal errors (free at the end, aided max),
    mean NEES of pos/vel/att per solution against the two-sided χ²(3S)/S bounds and the
    fraction of epochs inside, the PMF's 2-D NEES and the fixes' normalised errors (per
    direction a fix holds: a 1-D fix leaves the other out, :data:`~navlab.terrain.pmf.NO_INFO`)."""
    from navlab.verify.stats import nees_bounds

    S = len(runs)
    lo3, hi3 = nees_bounds(S, 3, prob)
    out: dict[str, Any] = {"runs": S, "nees_bounds_3dof": [lo3, hi3]}
    for sol in ("free", "filter", "smoother"):
        if sol not in runs[0].nees:
            continue
        N = np.stack([r.nees[sol] for r in runs])  # (S, M, 3)
        E = np.stack([r.err_ned[sol] for r in runs])
        h = np.hypot(E[..., 0], E[..., 1])
        mean = N.mean(axis=0)
        out[sol] = {
            "horizontal_end_rms": float(np.sqrt(np.mean(h[:, -1] ** 2))),
            "horizontal_end_max": float(h[:, -1].max()),
            "horizontal_max": float(h.max()),
            "horizontal_p99": float(np.percentile(h, 99)),
            "mean_nees_time_avg": mean.mean(axis=0).tolist(),
            "inside_fraction": ((mean >= lo3) & (mean <= hi3)).mean(axis=0).tolist(),
        }
    lo2, hi2 = nees_bounds(S, 2, prob)
    K = min(r.pmf_t.size for r in runs)
    if K:
        e = np.stack([r.pmf_err[:K] for r in runs])
        P = np.stack([r.pmf_P[:K] for r in runs])
        z = np.einsum("ski,skij,skj->sk", e, np.linalg.inv(P), e)
        mz = z.mean(axis=0)
        out["pmf"] = {"mean_nees_2dof": float(mz.mean()), "bounds_2dof": [lo2, hi2],
                      "inside_fraction": float(((mz >= lo2) & (mz <= hi2)).mean()),
                      "sigma_max": float(np.sqrt(np.linalg.eigvalsh(P)[..., 1]).max())}
    fr = [r for r in runs if r.fix_t.size]
    if fr:
        from scipy.stats import chi2

        from .pmf import NO_INFO

        E = np.concatenate([r.fix_err for r in fr])
        w, V = np.linalg.eigh(np.concatenate([r.fix_P for r in fr]))
        given = w < 0.01 * NO_INFO ** 2  # the directions a fix holds (the others: no info)
        zc = np.where(given, np.einsum("kji,kj->ki", V, E) ** 2 / w, 0.0)
        dof = given.sum(axis=1)
        z = zc.sum(axis=1)
        out["fixes"] = {"count": int(z.size), "per_run": z.size / S,
                        "one_dimensional": float((dof == 1).mean()),
                        "mean_nees_per_dof": float(z.sum() / dof.sum()),
                        "mean_nees_strong_axis": float(zc[:, 0].mean()),
                        "fraction_chi2_95": float((z <= chi2.ppf(0.95, dof)).mean())}
    return out


def monterey_mission() -> tuple[Any, Any]:
    """The Monterey acceptance mission's scenario and estimator configuration (its terrain
    options: ``TerrainOptions(decimate=2)``, flown with :data:`MONTEREY_FOLLOW`)."""
    from navlab.processing.config import load_config
    from navlab.sim.scenario import load_scenario

    sc, _ = load_scenario(MISSIONS / "terrain_monterey.yaml")
    cfg, _ = load_config(MISSIONS / "terrain_monterey.estimator.yaml")
    return sc, cfg


def flat_terrain_summary(runs: list[TerrainErrors], scenario: Any, terrain_map: Any,
                         follow: dict | None, sigma: float = 0.3,
                         threshold: float = 3.0) -> tuple[dict[str, float], Array, Array]:
    """The PMF where the terrain is flat: epochs where the information measure predicts no
    fix better than ``threshold`` [m] from 100 m of track (28 soundings of ``sigma`` within
    50 m, :func:`predicted_sigma_along` on the true track) against the rest — their fraction,
    the PMF's mean 2-D NEES and σ (largest axis) median/95 %. Returns the figures and the
    predicted σ on its time grid (``t``, ``pred``)."""
    tg = np.arange(0.0, max(r.pmf_t[-1] for r in runs) + 2.0, 2.0)
    pred = predicted_sigma_along(scenario, terrain_map, follow, tg, sigma)
    e = np.concatenate([r.pmf_err for r in runs])
    P = np.concatenate([r.pmf_P for r in runs])
    z = np.einsum("ki,kij,kj->k", e, np.linalg.inv(P), e)
    sig = np.sqrt(np.linalg.eigvalsh(P)[:, 1])
    flat = np.concatenate([np.interp(r.pmf_t, tg, pred) for r in runs]) > threshold
    out = {"fraction_of_epochs": float(flat.mean()),
           "mean_nees_2dof_flat": float(z[flat].mean()),
           "mean_nees_2dof_rough": float(z[~flat].mean()),
           "median_sigma_flat": float(np.median(sig[flat])),
           "median_sigma_rough": float(np.median(sig[~flat])),
           "p95_sigma_flat": float(np.percentile(sig[flat], 95))}
    return out, tg, pred
