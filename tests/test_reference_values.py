"""Stored values: the estimator's results equal those of the reference code (issue 9).

The reference files ``tests/data/reference_<case>.npz`` were computed by
``tests/tools/make_reference_values.py`` with the code named in each file's ``meta.source``
(main after the gate-recovery fix, before the estimator-core rebuild of issue 9). Each case below
is re-run with the current code and compared quantity by quantity. A case is a scenario (or the
real drive) and its estimator configuration, shortened where needed so that it runs in seconds:

* ``demo_auv_300s`` — the shipped ``demo_auv`` scenario with ``configs/demo_auv.yaml``, the
  dataset cut to its first 300 s (DVL, depth, compass with a Gauss–Markov bias, USBL; the first
  USBL outage starts at 250 s);
* ``mc_car_gnss_<seed>`` — ``mc_car_gnss`` (``configs/mc_car_gnss.yaml``) cut to the first five
  segments of lap 1 (≈ 215 s: start, straight, turn, straight), Monte Carlo seeds 1000 and 1001;
  ``mc_car_gnss_step_1000`` the same with a 25 m datum step of the fixes at 150 s (rejected,
  then re-admitted as a step by the gate);
* ``mc_auv_dvl_1000`` — ``mc_auv_dvl`` (``configs/mc_auv_dvl.yaml``) with two 150 m lawn-mower
  lines instead of three of 250 m, seed 1000. The Monte Carlo cases start from the truth as
  configured (without the Monte Carlo's initial-error draw, which is not the estimator's);
* ``drive_0708_100s`` — the real drive (``navlab.cases.drive_0708``, its configuration: gate on,
  25 Hz output) cut 100 s after the start epoch (two GNSS outages); ``drive_0708_late_60s``
  60 s started 365 s later (attitude from the GNSS course there): tight turns with 12
  rejected fixes and 6 re-admissions; ``drive_0708`` the whole drive (``slow``). They skip
  without ``../shared/data``.

What is compared (filter and smoother): at a subsample of the output rows latitude, longitude,
height, ``v_EB_N``, roll/pitch/yaw, every sensor-error estimate, the σ of position, velocity,
attitude and every sensor-error component, and at a few rows the full 3×3 N-E-D position
covariance; the NIS and the accepted flag of every innovation of every stream; the rejected
measurements and the gate's re-admissions (time, stream, reason, λ, R factor). The input itself
is fingerprinted first, so a changed simulator or importer is reported as such, not as an
estimator difference.

Tolerances: ``rtol`` is 1e-9 for the filter and 1e-8 for the smoother
(issue 9: "filter ≤ 1e-9 relative, smoothed covariances ≤ 1e-8"; the smoothed estimates pass the
same RTS gain as its covariances, so they get its tolerance). "Relative" per quantity:

* position: the N, E, D difference in metres relative to the trajectory's size (its largest
  distance from the first row, at least 100 m) — relative to the Earth radius would allow
  millimetres, relative to σ would ask for less than the float64 resolution of a latitude;
* velocity relative to the largest speed (at least 1 m/s); angles (wrapped) relative to 1 rad;
* a sensor-error estimate relative to the largest σ of that component (its own scale);
* variances elementwise: ``|Δσ²| ≤ rtol σ²``; a covariance block ``|ΔP_ij| ≤ rtol √(P_ii P_jj)``;
* NIS: ``|ΔNIS| ≤ 1e-6 max(NIS, 1)`` (``NIS_RTOL``: the innovation is a centimetre-size
  difference of ECEF coordinates of 6.4e6 m, one unit in their last place is 1e-7 of it); λ and
  the R factor of a re-admission relative; accepted
  flags, rejected and re-admitted streams (and reasons) exactly, their times and the output
  times to 1 ns.

**The reference's own rounding floor.** The stored values hold a second run of the reference
code on the input moved by one unit in the last place (``floor.*``, :func:`perturbed`). On the
real drive that alone moves the smoothed σ and some NIS by up to 30–150 times the tolerances
above (a consumer IMU in GNSS outages amplifies rounding), so a quantity passes when it is within
its tolerance *or* within ``FLOOR_FACTOR`` (10) times the largest floor of that quantity: the
rebuilt code must agree with the reference as well as the reference agrees with itself.

**Deliberate differences** (issue 9), each excluded as narrowly as possible and tested on its
own: the demo case runs with the compass bias a random constant (the reference never let a
Gauss–Markov nominal decay: with ``bias_tau`` the rebuilt core differs by design); smoothed
estimates of a *rotation* block (the DVL misalignment) compare at 1e-3 of their σ (the reference
added δ to the rotation vector, the rebuilt core applies ``exp(S(δ)) R``: a second-order
difference).

``compute`` is the one place that calls the estimator; after an API change only it changes (it
runs the reference code too, for :mod:`tests.tools.make_reference_values`).
"""

from __future__ import annotations

import functools
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
RTOL = {"filter": 1e-9, "smoother": 1e-8}
#: the NIS's: its innovation is a centimetre-size difference of two ECEF coordinates of 6.4e6 m,
#: so one unit in the last place of the measurement (1e-9 m) is already 1e-7 of the innovation
NIS_RTOL = 1e-6
#: a difference up to this many times the reference's own rounding floor passes (module doc)
FLOOR_FACTOR = 10.0
#: smoothed rotation-block estimates: the reference added δ to the rotation vector, the rebuilt
#: core applies the rotation ⊕ ``exp(S(δ)) R``; they differ at second order, ½|r||δ|
ROTATION_SMOOTHED_RTOL = 1e-3
N_ROWS = 41  # output rows compared (evenly spaced, first and last included)
COV_EVERY = 8  # a full 3×3 position covariance at every 8th of them
EARTH_RADIUS = 6371e3  # m: converts latitude/longitude differences to metres (tolerances only)
SEEDS = (1000, 1001)


# --------------------------------------------------------------------------- the cases


def _shipped(name: str) -> tuple[dict, Path]:
    """A shipped scenario as a mapping and the path of its shipped estimator configuration."""
    import yaml

    import navlab
    from navlab.sim.scenario import shipped_scenarios

    data = yaml.safe_load(shipped_scenarios()[name].read_text())
    return data, Path(navlab.__file__).parent / "configs" / f"{name}.yaml"


def _simulated(scenario: dict, config: Path, t_end: float | None = None):
    from navlab.processing.config import load_config
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    ds = simulate(parse_scenario(scenario)).dataset
    if t_end is not None:
        ds = ds.slice(None, t_end)
    return ds, load_config(config)[0]


def demo_auv_300s():
    """The demo's first 300 s with its configuration, but the compass bias a random constant:
    the reference code did not let that Gauss–Markov bias's nominal decay (issue 9 names it a
    defect; the rebuilt core decays every block with a ``tau``), so with ``bias_tau`` the two
    differ by design (up to 2 cm in position)."""
    from navlab.processing.config import parse_config
    from navlab.yamlfile import load_yaml

    scenario, config = _shipped("demo_auv")
    ds, _ = _simulated(scenario, config, t_end=300.0)
    data = load_yaml(config.read_text())
    data["streams"]["compass"].get("options", {}).pop("bias_tau", None)
    return ds, parse_config(data, str(config))


def mc_car_gnss(seed: int):
    scenario, config = _shipped("mc_car_gnss")
    scenario["seed"] = seed
    scenario["trajectory"]["segments"] = scenario["trajectory"]["segments"][:5]
    return _simulated(scenario, config)


def mc_car_gnss_step(seed: int, t_step: float = 150.0):
    """:func:`mc_car_gnss` with the GNSS fixes from ``t_step`` on moved 25 m north, 15 m west
    (a datum step): rejected, then re-admitted as a step by the gate's trend test."""
    import navlab.nvector as nv

    ds, cfg = mc_car_gnss(seed)
    g = ds.streams["gnss"]
    key = _field_name(g, "p_ES_E", "p_EB_E")
    p = np.array(g.fields[key], dtype=float)
    k = np.asarray(g.t) >= t_step
    R_EN = nv.n_E2R_EN(nv.p_EB_E2n_EB_E(p[k])[0])
    p[k] += R_EN @ np.array([25.0, -15.0, 0.0])
    g.fields[key] = p
    return ds, cfg


def _field_name(stream: Any, *names: str) -> str:
    """The first of ``names`` the stream has (the reference code predates the field renames of
    issue 9: ``p_EB_E`` → ``p_ES_E``, ``v_EB_E`` → ``v_ES_E``)."""
    return next(n for n in names if n in stream.fields)


def mc_auv_dvl(seed: int):
    scenario, config = _shipped("mc_auv_dvl")
    scenario["seed"] = seed
    mower = scenario["trajectory"]["segments"][1]
    assert mower["pattern"] == "lawnmower"
    mower.update(line_length="150 m", n_lines=2)
    return _simulated(scenario, config)


@functools.lru_cache(maxsize=1)
def _drive_dataset():
    from navlab.cases import drive_0708 as d

    return d.prepare()


def _reference_start(ds, cfg):
    """``cfg`` with the reference code's initial velocity: the GNSS velocity without the lever
    arm's ``ω × l`` that ``drive_0708.initial_state`` now removes (a deliberate difference,
    tested in tests/test_inmotion.py)."""
    import navlab.nvector as nv
    from navlab.processing.initial import lever_arm_velocity_N
    from navlab.rotations import zyx2R

    ini, gv = cfg.init, ds.streams["gnss_velocity"]
    j = int(np.argmin(np.abs(gv.t - ini.t0)))
    R_EN = nv.n_E2R_EN(nv.lat_lon2n_E(ini.lat, ini.lon))
    v = np.asarray(ini.v_EB_N) + lever_arm_velocity_N(
        ds.streams["imu"], float(gv.t[j]), zyx2R(ini.yaw, ini.pitch, ini.roll), R_EN, gv.p_BS_B)
    return cfg.model_copy(update={"init": ini.model_copy(update={"v_EB_N": tuple(v)})})


def drive_0708(duration: float | None = None):
    from navlab.cases import drive_0708 as d

    ds = _drive_dataset()
    if duration is not None:
        ds = ds.slice(None, d.T0 + duration)
    return ds, _reference_start(ds, d.load_config(ds)[0])


def drive_0708_late(offset: float, duration: float):
    """The drive started ``offset`` s after the case's start epoch, at the GNSS epoch there
    (position and velocity from the fixes as the case does, roll 0, pitch and yaw from the
    GNSS velocity's course), for ``duration`` s: a stretch with the gate's rejections and
    re-admissions (tight turns)."""
    import navlab.nvector as nv
    from navlab.cases import drive_0708 as d

    ds = _drive_dataset()
    g, gv = ds.streams["gnss"], ds.streams["gnss_velocity"]
    j = int(np.argmin(np.abs(gv.t - (d.T0 + offset))))
    t0 = float(gv.t[j])
    i = int(np.argmin(np.abs(g.t - t0)))
    assert abs(float(g.t[i]) - t0) < 1e-6
    p = g.fields[_field_name(g, "p_ES_E", "p_EB_E")]
    R_EN = nv.n_E2R_EN(nv.p_EB_E2n_EB_E(np.asarray(p[i], dtype=float))[0])
    v_N = R_EN.T @ np.asarray(gv.fields[_field_name(gv, "v_ES_E", "v_EB_E")][j], dtype=float)
    yaw, pitch = np.arctan2(v_N[1], v_N[0]), np.arctan2(-v_N[2], np.hypot(v_N[0], v_N[1]))
    ds = ds.slice(None, t0 + duration)
    return ds, _reference_start(ds, d.load_config(ds, init={"t0": t0, "yaw": float(yaw),
                                                            "pitch": float(pitch)})[0])


def drive_available() -> bool:
    from navlab.cases import drive_0708 as d

    return (d.data_dir() / "imu_raw_sensor_frame.csv").is_file()


@dataclass(frozen=True)
class Case:
    name: str
    build: Callable[[], tuple[Any, Any]]  # → (dataset, EstimatorConfig)
    realdata: bool = False
    slow: bool = False


CASES = [
    Case("demo_auv_300s", demo_auv_300s),
    *(Case(f"mc_car_gnss_{s}", functools.partial(mc_car_gnss, s)) for s in SEEDS),
    Case(f"mc_car_gnss_step_{SEEDS[0]}", functools.partial(mc_car_gnss_step, SEEDS[0])),
    Case(f"mc_auv_dvl_{SEEDS[0]}", functools.partial(mc_auv_dvl, SEEDS[0])),
    Case("drive_0708_100s", functools.partial(drive_0708, 100.0), realdata=True),
    Case("drive_0708_late_60s", functools.partial(drive_0708_late, 365.0, 60.0),
         realdata=True),
    Case("drive_0708", drive_0708, realdata=True, slow=True),
]


# --------------------------------------------------------------------------- the values


def fingerprint(ds: Any) -> dict[str, np.ndarray]:
    """Per input stream: sample count, first and last time, Σt and Σ|x| over all its fields
    (NaN ignored; independent of field names)."""
    out = {}
    for name, s in sorted(ds.streams.items()):
        t = np.asarray(s.t, dtype=float)
        total = sum(float(np.nansum(np.abs(np.asarray(v, dtype=float))))
                    for v in s.fields.values())
        out[f"input.{name}"] = np.array([t.size, t[0] if t.size else 0.0,
                                         t[-1] if t.size else 0.0, t.sum(), total])
    return out


def compute(ds: Any, cfg: Any) -> dict[str, np.ndarray]:
    """Filter + smoother on ``ds`` with ``cfg``; the compared values (see the module doc)."""
    from threadpoolctl import threadpool_limits

    from navlab.processing.initial import pos_jacobian_NED
    from navlab.processing.result import make_result

    try:
        from navlab.processing.loop import run_filter
        from navlab.processing.pipeline import prepare_run
        from navlab.processing.smoothing import smooth
    except ModuleNotFoundError:  # the reference code, before the core rebuild of issue 9
        from navlab.estimation.ins_filter import prepare_run, run_filter, smooth

    imu, used, models, init, imu_model = prepare_run(cfg, ds)
    with threadpool_limits(limits=1, user_api="blas"):
        run = run_filter(imu, used, models, init, cfg, imu_model=imu_model)
        sm = smooth(run)
    res = make_result(run, sm)
    M = res.filter.t.size
    rows = np.unique(np.linspace(0, M - 1, N_ROWS).round().astype(int))
    crows = rows[::COV_EVERY]
    out: dict[str, np.ndarray] = {"meta.rows": rows, "meta.M": np.array(M)}
    for which, nav, cov in (("filter", run.out_nav, run.out_cov),
                            ("smoother", sm.out_nav, sm.out_cov)):
        sol = res.solution(which)
        v = {"t": sol.t, "lat": sol.lat, "lon": sol.lon, "height": sol.height,
             "v_EB_N": sol.v_EB_N, "rpy": np.stack([sol.roll, sol.pitch, sol.yaw], axis=-1),
             "sd.p_EB_N": sol.sigma_p_EB_N, "sd.v_EB_N": sol.sigma_v_EB_N,
             "sd.rpy": sol.sigma_rpy}
        for blk, x in sol.sensors.items():
            v[f"x.{blk}"] = x
            v[f"sd.{blk}"] = sol.sigma_sensors[blk]
        out.update({f"{which}.{k}": np.asarray(a)[rows] for k, a in v.items()})
        J = pos_jacobian_NED(nav["R_EL"][crows], nav["z_EB"][crows])
        out[f"{which}.P_p_EB_N"] = J @ cov["pos"][crows] @ np.swapaxes(J, -1, -2)
    for stream, d in res.innovations.items():
        out[f"nis.{stream}"] = np.asarray(d["nis"], dtype=float)
        out[f"accepted.{stream}"] = np.asarray(d["accepted"], dtype=np.int8)
    out["rejected.t"] = np.asarray(res.rejected["t"], dtype=float)
    out["rejected.stream"] = np.asarray(res.rejected["stream"], dtype=str)
    re = res.readmissions
    out["readmitted.t"] = np.array([r.t for r in re], dtype=float)
    out["readmitted.stream"] = np.array([f"{r.stream} {r.reason}" for r in re], dtype=str)
    out["readmitted.inflation"] = np.array([[r.inflation, r.R_factor] for r in re],
                                           dtype=float).reshape(-1, 2)
    return out


def source_label() -> str:
    """Where the running navlab comes from: its git commit (``+dirty`` with local changes)."""
    import navlab

    here = Path(navlab.__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], check=True,
                                capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--", "."],
                               check=True, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return f"navlab at {here} (not a git checkout)"
    return f"{commit}{'+dirty' if dirty else ''} ({here})"


# --------------------------------------------------------------------------- comparison


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def differences(ref: dict[str, np.ndarray], got: dict[str, np.ndarray]) -> list[str]:
    """Every quantity whose difference exceeds its tolerance, as ``name: worst |Δ|/tol``
    (empty: equal within the module doc's tolerances). With a rounding floor in ``ref``
    (``floor.*``, the reference code on a 1-ulp perturbed input) a difference up to
    :data:`FLOOR_FACTOR` times the floor's passes too."""
    bad, excess = _excesses(ref, got)
    floor = {k[len("floor."):]: v for k, v in ref.items() if k.startswith("floor.")}
    allowed: dict[str, np.ndarray] = {}
    if floor:
        _, ex_f = _excesses(ref, {**{k: v for k, v in ref.items() if k.startswith("meta.")},
                                  **floor})
        # the floor of a quantity is its worst excess anywhere (a rounding scale, not a
        # per-element bound: which element the perturbation moves most is chance)
        allowed = {k: max(1.0, FLOOR_FACTOR * float(np.max(v, initial=0.0)))
                   for k, v in ex_f.items()}
    for name, ex in excess.items():
        ratio = ex / allowed.get(name, 1.0)
        worst = float(np.max(ratio, initial=0.0)) if ratio.size else 0.0
        if not np.isfinite(worst) or worst > 1.0:
            i = np.unravel_index(int(np.argmax(np.where(np.isfinite(ratio), ratio, np.inf))),
                                 ratio.shape)
            bad.append(f"{name}: |Δ|/tol = {worst:.3g} at {tuple(int(j) for j in i)}"
                       + (" (beyond the reference's own rounding floor)" if floor else ""))
    return bad


def _excesses(ref: dict[str, np.ndarray], got: dict[str, np.ndarray]
              ) -> tuple[list[str], dict[str, np.ndarray]]:
    """Structural differences (messages) and ``{quantity: |Δ|/tol}`` of ``got`` against
    ``ref``."""
    bad: list[str] = []
    out: dict[str, np.ndarray] = {}

    def check(name: str, excess: np.ndarray) -> None:
        out[name] = np.asarray(excess, dtype=float)

    skip = ("meta.", "input.", "floor.")
    ref_keys = {k for k in ref if not k.startswith(skip)}
    for k in sorted(ref_keys ^ {k for k in got if not k.startswith(skip)}):
        bad.append(f"{k}: only in the {'reference' if k in ref else 'current result'}")
    if int(ref["meta.M"]) != int(got["meta.M"]):
        bad.append(f"output rows: {int(got['meta.M'])}, reference {int(ref['meta.M'])}")
        return bad, out
    for k in sorted(ref_keys & set(got)):
        if ref[k].shape != got[k].shape:
            bad.append(f"{k}: shape {got[k].shape}, reference {ref[k].shape}")
    common = {k for k in ref_keys & set(got) if ref[k].shape == got[k].shape}
    for which, rtol in RTOL.items():
        r = {k[len(which) + 1:]: ref[k] for k in common if k.startswith(which + ".")}
        g = {k: got[f"{which}.{k}"] for k in r}
        if not {"t", "lat", "lon", "height", "v_EB_N", "rpy", "P_p_EB_N"} <= set(r):
            continue  # reported above
        check(f"{which}.t", np.abs(g["t"] - r["t"]) / 1e-9)
        lat = r["lat"]
        d_N = (g["lat"] - lat) * EARTH_RADIUS
        d_E = _wrap(g["lon"] - r["lon"]) * EARTH_RADIUS * np.cos(lat)
        d_D = -(g["height"] - r["height"])
        size = max(100.0, float(np.max(np.sqrt(((lat - lat[0]) * EARTH_RADIUS) ** 2
                                               + (_wrap(r["lon"] - r["lon"][0]) * EARTH_RADIUS
                                                  * np.cos(lat)) ** 2
                                               + (r["height"] - r["height"][0]) ** 2))))
        for nm, d in (("north", d_N), ("east", d_E), ("down", d_D)):
            check(f"{which}.position {nm} [m]", np.abs(d) / (rtol * size))
        vmax = max(1.0, float(np.max(np.linalg.norm(r["v_EB_N"], axis=-1))))
        check(f"{which}.v_EB_N", np.abs(g["v_EB_N"] - r["v_EB_N"]) / (rtol * vmax))
        check(f"{which}.rpy", np.abs(_wrap(g["rpy"] - r["rpy"])) / rtol)
        for k in r:
            if k.startswith("x.") and "sd." + k[2:] in r:
                scale = np.max(r["sd." + k[2:]], axis=0)
                rt = ROTATION_SMOOTHED_RTOL if which == "smoother" and _rotation(k) else rtol
                check(f"{which}.{k}", np.abs(g[k] - r[k]) / (rt * scale + 1e-300))
            elif k.startswith("sd."):
                v_r, v_g = r[k] ** 2, g[k] ** 2
                check(f"{which}.{k} (variance)", np.abs(v_g - v_r) / (rtol * v_r + 1e-300))
        P_r, P_g = r["P_p_EB_N"], g["P_p_EB_N"]
        s = np.sqrt(np.diagonal(P_r, axis1=-2, axis2=-1))
        check(f"{which}.P_p_EB_N", np.abs(P_g - P_r) / (rtol * s[..., :, None] * s[..., None, :]
                                                        + 1e-300))
    for k in sorted(common):
        if k.startswith(("nis.", "accepted.")):
            if k.startswith("nis."):
                check(k, np.abs(got[k] - ref[k]) / (NIS_RTOL * np.maximum(ref[k], 1.0)))
            elif not np.array_equal(got[k], ref[k]):
                bad.append(f"{k}: accepted flags differ at {np.flatnonzero(got[k] != ref[k])}")
    for what in ("rejected", "readmitted"):
        if f"{what}.stream" not in common or f"{what}.t" not in common:
            continue  # reported above
        if not np.array_equal(got[f"{what}.stream"], ref[f"{what}.stream"]):
            bad.append(f"{what}: {list(got[f'{what}.stream'])}, reference "
                       f"{list(ref[f'{what}.stream'])}")
            continue
        check(f"{what}.t", np.abs(got[f"{what}.t"] - ref[f"{what}.t"]) / 1e-9)
        if what == "readmitted" and "readmitted.inflation" in common:
            r = ref["readmitted.inflation"]
            check("readmitted λ, R factor",
                  np.abs(got["readmitted.inflation"] - r) / (RTOL["filter"] * np.abs(r)))
    return bad, out


def _rotation(key: str) -> bool:
    """A rotation block's estimate (``x.<stream>.misalignment`` of a DVL; the IMU's
    ``gyro_/accel_misalignment`` angles are additive)."""
    return key.endswith(".misalignment") and key.count(".") >= 2


def perturbed(ds: Any, seed: int = 7) -> Any:
    """``ds`` with every IMU increment moved by about one unit in the last place (relative
    ±1.1e-16 or 0, random): running the reference code on it measures the reference's own
    rounding floor (``floor.*`` in the stored values)."""
    import copy

    out = copy.deepcopy(ds)
    rng = np.random.default_rng(seed)
    f = out.streams["imu"].fields
    for k in ("dtheta", "dv"):
        f[k] = f[k] * (1.0 + rng.choice([-1.1e-16, 0.0, 1.1e-16], size=f[k].shape))
    return out


def input_differences(ref: dict[str, np.ndarray], got: dict[str, np.ndarray]) -> list[str]:
    keys = {k for k in (*ref, *got) if k.startswith("input.")}
    bad = []
    for k in sorted(keys):
        if k not in ref or k not in got:
            bad.append(f"stream {k[6:]!r} only in the {'reference' if k in ref else 'current'}")
        elif not np.allclose(got[k], ref[k], rtol=1e-12, atol=0.0):
            bad.append(f"stream {k[6:]!r}: (n, t0, t1, Σt, Σ|x|) = {got[k]}, reference {ref[k]}")
    return bad


def reference_path(name: str) -> Path:
    return DATA / f"reference_{name}.npz"


def load_reference(name: str) -> dict[str, np.ndarray]:
    """The stored values, block names in the present spelling (the references were made before
    the accelerometer's blocks were renamed ``acc_*`` → ``accel_*``, navlab.data.migrate)."""
    try:
        from navlab.data.migrate import V1_ACCEL
    except ModuleNotFoundError:  # the reference code itself (make_reference_values.py)
        V1_ACCEL = {}

    def key(k: str) -> str:
        *head, last = k.split(".")
        return ".".join([*head, V1_ACCEL.get(last, last)])

    with np.load(reference_path(name)) as z:
        return {key(k): z[k] for k in z.files}


# --------------------------------------------------------------------------- tests


def _param(case: Case):
    marks = []
    if case.realdata:
        marks += [pytest.mark.realdata,
                  pytest.mark.skipif(not drive_available(), reason="drive_0708 data not found "
                                     "(a sibling ../shared/data of the checkout)")]
    if case.slow:
        marks.append(pytest.mark.slow)
    return pytest.param(case, id=case.name, marks=marks)


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_results_equal_the_stored_reference(case):
    ref = load_reference(case.name)
    ds, cfg = case.build()
    got = fingerprint(ds)
    bad = input_differences(ref, got)
    assert not bad, ("the INPUT differs from the reference's (simulator or importer changed, "
                     "the estimator comparison does not apply):\n" + "\n".join(bad))
    bad = differences(ref, compute(ds, cfg))
    assert not bad, (f"{case.name}: results differ from the reference "
                     f"({ref['meta.source']}):\n" + "\n".join(bad))


def test_every_case_has_a_compact_reference_file():
    for case in CASES:
        p = reference_path(case.name)
        assert p.is_file(), f"{p} missing: run tests/tools/make_reference_values.py"
        assert p.stat().st_size < 400_000, f"{p}: {p.stat().st_size} bytes"


def test_the_comparison_detects_changes_at_the_tolerance():
    """Perturbing one stored value by 3× its tolerance fails, by 0.3× passes (for each kind of
    quantity), so the comparison can fail and is not looser than documented."""
    ref = {k: v for k, v in load_reference("mc_car_gnss_1000").items()
           if not k.startswith("floor.")}  # the tolerances alone (the floor widens them)
    assert differences(ref, ref) == []
    size = 100.0  # the position scale of this case is ≥ 100 m (and < 100 km)

    def moved(key: str, index: tuple, delta: float) -> list[str]:
        got = {k: v.copy() for k, v in ref.items()}
        got[key][index] += delta
        return differences(ref, got)

    rt_f, rt_s = RTOL["filter"], RTOL["smoother"]
    sd_b = ref["filter.sd.gyro_bias"]
    vmax = np.linalg.norm(ref["filter.v_EB_N"], axis=-1).max()
    cases = [("filter.lat", (5,), 0.3 * rt_f * size / EARTH_RADIUS, False),
             ("filter.lat", (5,), 1e3 * rt_f * size / EARTH_RADIUS, True),
             ("filter.v_EB_N", (7, 1), 3 * rt_f * vmax, True),
             ("filter.v_EB_N", (7, 1), 0.3 * rt_f * vmax, False),
             ("filter.rpy", (3, 2), 3 * rt_f, True), ("filter.rpy", (3, 2), 0.3 * rt_f, False),
             ("smoother.rpy", (3, 2), 3 * rt_s, True), ("smoother.rpy", (3, 2), 0.3 * rt_s, False),
             ("filter.x.gyro_bias", (9, 0), 3 * rt_f * sd_b[:, 0].max(), True),
             ("filter.x.gyro_bias", (9, 0), 0.3 * rt_f * sd_b[:, 0].max(), False),
             ("filter.sd.gyro_bias", (9, 0), 3 * rt_f * sd_b[9, 0], True),
             ("filter.sd.gyro_bias", (9, 0), 0.3 * rt_f * sd_b[9, 0], False),
             ("smoother.P_p_EB_N", (2, 0, 1), 3 * rt_s * np.sqrt(
                 ref["smoother.P_p_EB_N"][2, 0, 0] * ref["smoother.P_p_EB_N"][2, 1, 1]), True),
             ("nis.gnss", (4,), 3 * NIS_RTOL * max(ref["nis.gnss"][4], 1.0), True),
             ("nis.gnss", (4,), 0.3 * NIS_RTOL * max(ref["nis.gnss"][4], 1.0), False)]
    for key, index, delta, fails in cases:
        assert bool(moved(key, index, delta)) == fails, (key, delta, moved(key, index, delta))
    got = {k: v.copy() for k, v in ref.items()}
    got["accepted.gnss"][0] ^= 1
    assert differences(ref, got)
    step = load_reference("mc_car_gnss_step_1000")  # one re-admission (a step)
    assert differences(step, step) == [] and step["readmitted.t"].size == 1
    for factor, fails in ((3.0, True), (0.3, False)):
        got = {k: v.copy() for k, v in step.items()}
        got["readmitted.inflation"][0, 0] *= 1.0 + factor * rt_f
        assert bool(differences(step, got)) == fails
    got = {k: v.copy() for k, v in step.items()}
    got["readmitted.stream"] = np.array(["gnss trend"])
    assert differences(step, got)
