"""The INS/Kalman filter loop and the smoothing of navigation (navlab.processing.loop,
navlab.processing.smoothing).

References are independent of the code under test: the simulator's truth (its own integrator),
measurement models written here with finite-difference Jacobians through
``navlab.ins.apply_correction`` (not the registry's compiled models; only the plumbing of
:class:`~navlab.estimation.models.base.Model` — binding, reading the samples — is reused),
χ² bounds derived from the number of runs, and the exact error ``navlab.ins.nav_error``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.stats import chi2

from navlab import nvector as nv
from navlab.data import Stream, write_dataset
from navlab.estimation.blocks import random_constant
from navlab.estimation.models.base import Model, Nominal
from navlab.ins import Compensation, NavState, apply_correction, nav_error
from navlab.processing.config import (
    ConfigError,
    FilterConfig,
    InitConfig,
    parse_config,
)
from navlab.processing.initial import FilterInit, init_from_config
from navlab.processing.loop import build_layout, run_filter
from navlab.processing.nominal import NominalLayout
from navlab.processing.smoothing import smooth
from navlab.sensors.depth import DepthParams, simulate_depth
from navlab.sensors.dvl_bottom_track import DvlParams, simulate_dvl_bottom_track
from navlab.sensors.gnss_position import GnssPositionParams, simulate_gnss_position
from navlab.sensors.imu import ImuErrorModel, ImuSpec, simulate_imu
from navlab.sim.patterns import car, lawnmower, level_start
from navlab.sim.seeding import sensor_rng
from navlab.sim.trajectory import Trajectory
from navlab.units import to_si

RATE = 100.0
# tactical-grade errors that the filter's "auto" model represents exactly: white noise, turn-on
# bias (random constant) and bias random walk (no misalignment/scale factor: not estimated;
# a Gauss–Markov instability is modelled conservatively as a random walk, see docs)
SPEC = ImuSpec(name="test", gyro=dict(white=0.1, bias=1.0, bias_random_walk=3.0),
               accel=dict(white=0.03, bias=1000.0, bias_random_walk=300.0))
STEPS = {"pos": np.array([1e-8, 1e-8, 1e-3]), "vel": np.full(3, 1e-4), "att": np.full(3, 1e-7)}


# --------------------------------------------------------------------------- test doubles


class _NumericModel(Model):
    """A stateless measurement model written in plain Python: ``h`` of the navigation (and of
    its own scale block's nominal) read from the nominal vector, Jacobians by central
    differences through :func:`navlab.ins.apply_correction`."""

    depends = ("pos", "vel", "att")  # blocks h depends on (others have zero Jacobian)
    mounted = False  # the lever arm is given explicitly

    def __init__(self, stream, lever=(0.0, 0.0, 0.0), scale_block: str | None = None,
                 scale_sigma: float = 0.0):
        self.size = int(np.atleast_2d(np.asarray(stream.fields[self.field]).T).shape[0])
        self.lever = np.asarray(lever, dtype=float)
        self.scale_block = scale_block
        self.scale_sigma = scale_sigma
        super().__init__(stream)

    def columns(self):
        return [(b, 3) for b in self.depends] + \
            ([(self.scale_block, 1)] if self.scale_block else [])

    def nominals(self):
        return [Nominal(self.scale_block, np.zeros(1))] if self.scale_block else []

    def blocks(self):
        if self.scale_block is None:
            return []
        return [random_constant(self.scale_block, 1, self.scale_sigma)]

    def h(self, nav, comp, scale):  # pragma: no cover - overridden
        raise NotImplementedError

    def evaluate(self, nom, rates, z=None, aux=None):
        nav = NominalLayout.nav_state(nom)
        comp = NominalLayout.compensation(nom)
        scale = float(nom[self.ic[0]]) if self.scale_block else 0.0
        y0 = self.h(nav, comp, scale)
        H = np.zeros((self.size, self.ncols))
        for c, blk in enumerate(self.depends):
            steps = STEPS[blk]
            for j in range(3):
                e = np.zeros(3)
                e[j] = steps[j]
                yp = self.h(*apply_correction(nav, comp, {blk: e}), scale)
                ym = self.h(*apply_correction(nav, comp, {blk: -e}), scale)
                H[:, 3 * c + j] = (yp - ym) / (2 * steps[j])
        if self.scale_block is not None:
            H[:, -1] = self.d_scale(nav)
        return y0, H


class GnssDouble(_NumericModel):
    kinds = ("gnss_position",)
    field = "p_ES_E"
    depends = ("pos", "att")

    def h(self, nav, comp, scale):
        return nav.p_EB_E() + nav.R_EB @ self.lever


class DepthDouble(_NumericModel):
    kinds = ("depth",)
    field = "depth"
    depends = ("pos",)

    def h(self, nav, comp, scale):
        return np.array([nav.z_EB])


class DvlDouble(_NumericModel):
    """v_ES_S = (1 + s) R_EBᵀ v_EB_E (lever arm and mounting zero)."""

    kinds = ("dvl_bottom_track",)
    field = "v_ES_S"
    depends = ("vel", "att")

    def h(self, nav, comp, scale):
        return (1.0 + scale) * (nav.R_EB.T @ nav.v_EB_E)

    def d_scale(self, nav):
        return nav.R_EB.T @ nav.v_EB_E


# --------------------------------------------------------------------------- scenarios


class _Sub:
    def __init__(self, truth, idx):
        for k in ("t", "p_EB_E", "R_EB", "n_EB_E", "z_EB", "v_EB_E", "omega_EB_B"):
            setattr(self, k, getattr(truth, k)[idx])


@functools.lru_cache(maxsize=4)
def _world(which: str):
    if which == "car":
        traj = car(math.radians(60.0), math.radians(10.0))
    else:  # AUV survey at 50 m depth, 1.5 m/s
        start = level_start(math.radians(63.4), math.radians(10.4), -50.0, 0.3, 1.5)
        traj = Trajectory(start, lawnmower(120.0, 20.0, 3, 1.5, 10.0))
    t = traj.t0 + np.arange(0.0, math.floor(traj.duration * RATE) + 1) / RATE
    truth, inc = traj.simulate(t)
    return traj, truth, inc


def _imu(which: str, seed: int, spec=SPEC):
    _, truth, inc = _world(which)
    imu = simulate_imu(spec, truth.t[1:], inc.dt, inc.dtheta_IB_B, inc.dv_IB_B,
                       sensor_rng(seed, "imu"))
    return Stream("imu", "imu", imu.t, fields={"dt": imu.dt, "dtheta": imu.dtheta, "dv": imu.dv})


def _init(truth, seed: int, sp=(3.0, 3.0, 3.0), sv=(0.2, 0.2, 0.2), sa_deg=(0.5, 0.5, 2.0),
          perturb=True) -> FilterInit:
    nav0 = NavState.from_truth(truth, 0)
    sp, sv, sa = np.array(sp), np.array(sv), np.deg2rad(sa_deg)
    init = FilterInit(nav0, sp, sv, sa)
    if perturb:  # draw the initial error from the stated covariance
        rng = np.random.default_rng([seed, 7])
        P0 = init.block_P0()
        dx = {k: rng.multivariate_normal(np.zeros(3), P0[k]) for k in ("pos", "vel", "att")}
        # nav_error(true, est) = dx  ⇔  est = true ⊖ dx (to first order: apply −dx)
        est, _ = apply_correction(nav0, Compensation(), {k: -v for k, v in dx.items()})
        init.nav = est
    return init


def _gnss(truth, seed, every=100, sigma=(1.0, 1.0, 2.0), offset=0, name="gnss", report=1.0,
          lever=(0.0, 0.0, 0.0)):
    idx = np.arange(offset, truth.t.size, every)
    p = GnssPositionParams(name=name, sigma_N=sigma, report_factor=report, p_BS_B=lever)
    return simulate_gnss_position(_Sub(truth, idx), p, seed).to_stream()


def _errors(truth, run_t, navvec, P):
    """True errors (M, 9) and NEES of pos, vel, att (M, 3) at the output samples (``navvec``
    the rows' navigation vectors, ``FilterRun.out_navvec``/``SmoothedRun.out_navvec``)."""
    idx = np.searchsorted(truth.t, run_t - 1e-9)
    assert np.allclose(truth.t[idx], run_t, atol=1e-9)
    e = np.empty((run_t.size, 9))
    for j in range(run_t.size):
        d = nav_error(NavState.from_truth(truth, idx[j]), NominalLayout.nav_state(navvec[j]))
        e[j] = np.concatenate([d["pos"], d["vel"], d["att"]])
    nees = np.empty((run_t.size, 3))
    for b in range(3):
        s = slice(3 * b, 3 * b + 3)
        w = np.linalg.solve(P[:, s, s], e[:, s, None])[..., 0]
        nees[:, b] = np.einsum("ki,ki->k", e[:, s], w)
    return e, nees


def _imu_model(spec=SPEC) -> ImuErrorModel:
    return ImuErrorModel.from_spec(spec)


def _car_case(seed: int, report: float = 1.0, smoother: bool = True, world: str = "car"):
    _, truth, _ = _world(world)
    imu = _imu(world, seed)
    g = _gnss(truth, seed)
    if report != 1.0:  # an over-confident filter: the reported covariance shrunk
        g.cov = g.cov * report**2
    init = _init(truth, seed)
    run = run_filter(imu, {"gnss": g}, [GnssDouble(g)], init, FilterConfig(output_rate=1.0),
                     imu_model=_imu_model())
    _, nf = _errors(truth, run.out_t, run.out_navvec, run.out_P)
    out = {"filter": nf, "t": run.out_t}
    if smoother:
        sm = smooth(run)
        es, ns = _errors(truth, run.out_t, sm.out_navvec, sm.out_P)
        ef, _ = _errors(truth, run.out_t, run.out_navvec, run.out_P)
        out.update(smoother=ns, rms_f=np.sqrt((ef**2).mean(0)), rms_s=np.sqrt((es**2).mean(0)))
    return out


def _auv_case(seed: int, smoother: bool = True):
    _, truth, _ = _world("auv")
    imu = _imu("auv", seed)
    idx = np.arange(0, truth.t.size, 100)
    # the double models one common scale factor: draw one and apply it to all axes
    dvl_o = simulate_dvl_bottom_track(_Sub(truth, idx), DvlParams(name="dvl",
                                sigma=(0.01, 0.01, 0.01)), seed)
    s_true = 0.003 * np.random.default_rng([seed, 11]).normal()
    dvl_o.fields["v_ES_S"] = dvl_o.fields["v_ES_S"] + s_true * (dvl_o.fields["v_ES_S"]
                                                         - dvl_o.true_errors["v_ES_S"])
    dvl = dvl_o.to_stream()
    dep = simulate_depth(_Sub(truth, idx), DepthParams(name="depth", sigma=0.05),
                                seed).to_stream()
    init = _init(truth, seed, sp=(2.0, 2.0, 0.5), sv=(0.05, 0.05, 0.05), sa_deg=(0.1, 0.1, 0.5))
    mdvl = DvlDouble(dvl, scale_block="dvl.scale", scale_sigma=0.003)
    run = run_filter(imu, {"dvl": dvl, "depth": dep}, [mdvl, DepthDouble(dep)], init,
                     FilterConfig(output_rate=1.0), imu_model=_imu_model())
    _, nf = _errors(truth, run.out_t, run.out_navvec, run.out_P)
    out = {"filter": nf, "s_true": s_true, "run": run}
    if smoother:
        sm = smooth(run)
        es, ns = _errors(truth, run.out_t, sm.out_navvec, sm.out_P)
        ef, _ = _errors(truth, run.out_t, run.out_navvec, run.out_P)
        out.update(smoother=ns, sm=sm, rms_f=np.sqrt((ef**2).mean(0)),
                   rms_s=np.sqrt((es**2).mean(0)))
    return out


def _inside_fraction(nees_runs: np.ndarray, dof: int = 3, prob: float = 0.95) -> np.ndarray:
    """Per block, the fraction of epochs whose mean NEES over the runs lies inside the
    two-sided ``prob`` bounds of χ²(dof·S)/S."""
    S = nees_runs.shape[0]
    lo, hi = chi2.ppf([(1 - prob) / 2, (1 + prob) / 2], dof * S) / S
    m = nees_runs.mean(axis=0)
    return ((m >= lo) & (m <= hi)).mean(axis=0)


DECORRELATION = 10  # output samples (1 Hz) between nearly independent NEES values (ρ ≈ 0.27)


def _consistent(nees_runs: np.ndarray, prob: float = 0.95) -> tuple[np.ndarray, float]:
    """Inside-fraction on epochs ``DECORRELATION`` apart (≈ independent) and the minimum a
    consistent filter reaches with 99 % probability: the binomial 1 % quantile of
    ``N`` epochs with success probability ``prob``, divided by ``N``."""
    from scipy.stats import binom

    sub = nees_runs[:, 5::DECORRELATION]
    N = sub.shape[1]
    return _inside_fraction(sub, prob=prob), float(binom.ppf(0.01, N, prob) / N)


# --------------------------------------------------------------------------- error-free


def _perfect_imu(which="car"):
    _, truth, inc = _world(which)
    return Stream("imu", "imu", truth.t[1:], fields={"dt": inc.dt, "dtheta": inc.dtheta_IB_B,
                                                     "dv": inc.dv_IB_B})


def _tiny_model() -> ImuErrorModel:
    return ImuErrorModel(gyro_arw=1e-7, accel_vrw=1e-5, gyro_bias_sigma=0.0, accel_bias_sigma=0.0)


def test_error_free_exact_start_stays_on_truth_with_off_grid_measurements():
    """Ideal IMU, error-free GNSS stamped between IMU samples (split increments), exact start:
    the estimate must stay on the truth (only the strapdown algorithm error remains)."""
    traj, _, _ = _world("car")
    t_meas = np.arange(0.5037, traj.duration - 1.0, 1.0)  # 3.7 ms after IMU samples
    truth_m = traj.truth(t_meas)
    _, truth, _ = _world("car")
    p = GnssPositionParams(name="gnss", sigma_N=(0.0, 0.0, 0.0))
    g = simulate_gnss_position(truth_m, p, 1).to_stream()
    g.cov = np.broadcast_to(np.eye(3) * 0.01**2, (t_meas.size, 3, 3)).copy()
    init = FilterInit(NavState.from_truth(truth, 0), np.full(3, 0.01), np.full(3, 1e-3),
                      np.full(3, 1e-5))
    run = run_filter(_perfect_imu(), [g], [GnssDouble(g)], init,
                     FilterConfig(output_rate=10.0, gate_prob=None), imu_model=_tiny_model())
    assert len(run.epoch_t) == t_meas.size + 1
    np.testing.assert_allclose(run.epoch_t[1:], t_meas, atol=1e-12)
    e, _ = _errors(truth, run.out_t, run.out_navvec, run.out_P)
    r = nv.n_EB_E2p_EB_E(np.array([1.0, 0, 0]), 0.0)[0]
    assert np.abs(e[:, :2]).max() * r < 0.01  # horizontal [m]
    assert np.abs(e[:, 2]).max() < 0.01
    assert np.abs(e[:, 3:6]).max() < 2e-3
    assert np.abs(e[:, 6:9]).max() < 2e-5
    # innovations at the off-grid times are tiny: the nominal is exactly at the measurement time
    nu = run.kf.innovations("gnss")["innovation"]
    assert np.abs(nu).max() < 0.01


def test_error_free_converges_without_bias():
    """Ideal IMU, GNSS every second, a perturbed start: the errors converge, stay within 3σ,
    and have no bias (mean normalised error over 4 seeds ≈ 0 within its sampling bound)."""
    _, truth, _ = _world("car")
    z_all = []
    for seed in range(4):
        g = _gnss(truth, seed, sigma=(0.5, 0.5, 0.5))
        init = _init(truth, seed)
        run = run_filter(_perfect_imu(), [g], [GnssDouble(g)], init,
                         FilterConfig(output_rate=1.0), imu_model=_tiny_model())
        e, _ = _errors(truth, run.out_t, run.out_navvec, run.out_P)
        sig = np.sqrt(np.diagonal(run.out_P, axis1=1, axis2=2))[:, :9]
        # converged: σ of position and velocity down by ≥ 5 × from the start
        P0 = init.block_P0()
        assert np.all(sig[-1, 2] < np.sqrt(P0["pos"][2, 2]) / 5)
        assert np.all(sig[-1, 3:6] < np.sqrt(np.diag(P0["vel"])) / 5)
        assert np.all(np.abs(e[-20:]) < 4 * sig[-20:])
        z_all.append(e[len(e) // 2:] / sig[len(e) // 2:])
    z = np.concatenate(z_all)
    # normalised errors ~ N(0, 1) with strong time correlation: bound the mean with 4 independent
    # runs only (σ of the mean ≤ 1/√4)
    assert np.all(np.abs(z.mean(axis=0)) < 3.0 / np.sqrt(4))


# --------------------------------------------------------------------------- consistency


def test_car_gnss_ins_consistent_filter_and_smoother():
    """3 seeds: mean NEES of pos/vel/att inside the two-sided 95 % χ²(3·3)/3 bounds on
    decorrelated epochs, at least as often as a consistent filter does with 99 % probability."""
    runs = [_car_case(seed) for seed in range(3)]
    for which in ("filter", "smoother"):
        nees = np.stack([r[which] for r in runs])
        frac, need = _consistent(nees)
        assert np.all(frac >= need), (which, frac, need)
    rms_f = np.mean([r["rms_f"] for r in runs], axis=0)
    rms_s = np.mean([r["rms_s"] for r in runs], axis=0)
    assert np.all(rms_s <= rms_f)


def test_overconfident_filter_is_detected():
    """The same check fails for a filter that believes the GNSS is 5 × better than it is."""
    runs = [_car_case(seed, report=0.2, smoother=False) for seed in range(3)]
    nees = np.stack([r["filter"] for r in runs])
    frac, need = _consistent(nees)
    assert frac[0] < need / 2


def test_auv_dvl_ins_consistent_and_estimates_scale():
    runs = [_auv_case(seed) for seed in range(3)]
    for which in ("filter", "smoother"):
        nees = np.stack([r[which] for r in runs])
        frac, need = _consistent(nees)
        assert np.all(frac >= need), (which, frac, need)
    for r in runs:
        run, sm = r["run"], r["sm"]
        # the scale estimate lives in the one nominal vector: feedback reaches it through ⊕
        pre, post = run.epoch_est_pre["dvl.scale"], run.epoch_est_post["dvl.scale"]
        assert (post != pre).sum() > 0.5 * pre.shape[0]
        np.testing.assert_array_equal(pre[1:], post[:-1])  # a random constant: no decay
        s_est = sm.epoch_est["dvl.scale"][:, 0]
        s_sig = sm.result.block_sigma("dvl.scale")[:, 0]
        assert abs(s_est[-1] - r["s_true"]) < 3.5 * s_sig[-1]
        assert s_sig[-1] < 0.8 * 0.003  # information gained while moving


def test_scale_factor_states_estimated():
    """IMU scale-factor errors (3000 ppm gyro, 3000 ppm accel) simulated and estimated
    (``scale_factors``): the smoothed scale states end within 3.5σ of the truth, the filter
    stays consistent, and the turns make the gyro z scale observable (σ halved)."""
    from navlab.sensors.imu import ImuSpec

    spec = ImuSpec(name="sf", gyro=dict(white=0.1, bias=1.0, scale_factor=3000.0),
                   accel=dict(white=0.03, bias=1000.0, scale_factor=3000.0))
    _, truth, inc = _world("car")
    imu_o = simulate_imu(spec, truth.t[1:], inc.dt, inc.dtheta_IB_B, inc.dv_IB_B,
                         sensor_rng(12, "imu"))
    imu = Stream("imu", "imu", imu_o.t, fields={"dt": imu_o.dt, "dtheta": imu_o.dtheta,
                                                "dv": imu_o.dv})
    g = _gnss(truth, 12, sigma=(0.3, 0.3, 0.5))
    model = ImuErrorModel.from_spec(spec, scale_factors=True)
    run = run_filter(imu, [g], [GnssDouble(g)], _init(truth, 12),
                     FilterConfig(output_rate=1.0), imu_model=model)
    assert "gyro_scale" in run.layout and "accel_scale" in run.layout
    sm = smooth(run)
    for blk, true in (("gyro_scale", imu_o.truth.gyro_scale_factor),
                      ("accel_scale", imu_o.truth.accel_scale_factor)):
        est = sm.epoch_est[blk][-1]
        sig = sm.result.block_sigma(blk)[-1]
        assert np.all(np.abs(est - true) < 3.5 * sig), (blk, est, true, sig)
    assert sm.result.block_sigma("gyro_scale")[-1, 2] < 0.5 * 3e-3
    _, nf = _errors(truth, run.out_t, run.out_navvec, run.out_P)
    # one run, ≈ 15 independent 10 s blocks: time-mean NEES below the 99.9 % χ²(3·15)/15 bound
    assert np.all(nf[5:].mean(axis=0) < chi2.ppf(0.999, 45) / 15)


def test_misalignment_states_estimated():
    """IMU misalignment (1000″ σ per angle, both triads) simulated and estimated
    (``misalignment``): every smoothed angle ends within 3.5σ of the simulator's M (12 angles:
    P(any outside | consistent) ≈ 0.6 %), some become observable (σ reduced by ≥ 30 % by the car’s
    manoeuvres) and the filter stays consistent; without the states it is not."""
    from navlab.ins.strapdown import misalignment_angles
    from navlab.sensors.imu import ImuSpec

    spec = ImuSpec(name="mis", gyro=dict(white=0.1, bias=1.0, misalignment=1000.0),
                   accel=dict(white=0.03, bias=1000.0, misalignment=1000.0))
    _, truth, inc = _world("car")
    imu_o = simulate_imu(spec, truth.t[1:], inc.dt, inc.dtheta_IB_B, inc.dv_IB_B,
                         sensor_rng(13, "imu"))
    imu = Stream("imu", "imu", imu_o.t, fields={"dt": imu_o.dt, "dtheta": imu_o.dtheta,
                                                "dv": imu_o.dv})
    g = _gnss(truth, 13, sigma=(0.3, 0.3, 0.5))
    sig0 = np.deg2rad(1000.0 / 3600.0)
    nees = {}
    for on in (True, False):
        model = ImuErrorModel.from_spec(spec, misalignment=on)
        run = run_filter(imu, [g], [GnssDouble(g)], _init(truth, 13),
                         FilterConfig(output_rate=1.0), imu_model=model)
        _, nees[on] = _errors(truth, run.out_t, run.out_navvec, run.out_P)
        if not on:
            assert "gyro_misalignment" not in run.layout
            continue
        assert run.layout.block("gyro_misalignment").n == 6
        sm = smooth(run)
        for blk, M in (("gyro_misalignment", imu_o.truth.gyro_misalignment),
                       ("accel_misalignment", imu_o.truth.accel_misalignment)):
            est = sm.epoch_est[blk][-1]
            sig = sm.result.block_sigma(blk)[-1]
            true = misalignment_angles(M)
            assert np.all(np.abs(est - true) < 3.5 * sig), (blk, est, true, sig)
            assert sig.min() < 0.7 * sig0, (blk, sig)
    # one run, ≈ 15 independent 10 s blocks: time-mean NEES below the 99.9 % χ²(3·15)/15 bound
    bound = chi2.ppf(0.999, 45) / 15
    assert np.all(nees[True][5:].mean(axis=0) < bound)
    assert np.any(nees[False][5:].mean(axis=0) > bound)


def test_every_gauss_markov_block_decays_in_the_loop():
    """IMU biases (``gauss_markov``), a depth bias and a DVL misalignment (a rotation block)
    with τ, through the loop: each block's estimate before an epoch's reset is the previous
    epoch's after its reset decayed by e^{−Δt/τ} (rotations: the rotation vector), and so is
    every output row's; the random-constant DVL scale does not decay."""
    from navlab.estimation.models import build_model

    spec = ImuSpec(name="gm", gyro=dict(white=0.1, bias=1.0, bias_instability=3.0,
                                        bias_tau=300),
                   accel=dict(white=0.03, bias=1000.0, bias_instability=300.0, bias_tau=200))
    imu_m = ImuErrorModel.from_spec(spec, "gauss_markov")
    _, truth, inc = _world("auv")
    imu_o = simulate_imu(spec, truth.t[1:], inc.dt, inc.dtheta_IB_B, inc.dv_IB_B,
                         sensor_rng(14, "imu"))
    imu = Stream("imu", "imu", imu_o.t, fields={"dt": imu_o.dt, "dtheta": imu_o.dtheta,
                                                "dv": imu_o.dv})
    idx = np.arange(0, truth.t.size, 100)
    dvl = simulate_dvl_bottom_track(_Sub(truth, idx[::3]), DvlParams(name="dvl",
                                     sigma=(0.01,) * 3), 14)
    dep = simulate_depth(_Sub(truth, idx), DepthParams(name="depth", sigma=0.05,
                                                       bias=0.3), 14)
    dvl, dep = dvl.to_stream(), dep.to_stream()
    models = [build_model("dvl_bottom_track", dvl, scale_sigma=[0.003] * 3,
                          misalignment_sigma=[0.01] * 3, misalignment_tau=400.0),
              build_model("depth", dep, bias_sigma=0.5, bias_tau=150.0)]
    init = _init(truth, 14, sp=(2.0, 2.0, 0.5), sv=(0.05,) * 3, sa_deg=(0.1, 0.1, 0.5))
    run = run_filter(imu, [dvl, dep], models, init, FilterConfig(output_rate=2.0),
                     imu_model=imu_m)
    taus = {"gyro_bias": 300.0, "accel_bias": 200.0, "dvl.misalignment": 400.0,
            "depth.bias": 150.0, "dvl.scale": None}
    assert set(taus) <= set(run.layout.names)
    t, k = run.epoch_t, run.out_k
    dt_row = run.out_t - t[k]
    assert t.size > 100 and (dt_row > 0).sum() > run.out_t.size // 3
    pre, post = run.epoch_est_pre, run.epoch_est_post
    for nm, tau in taus.items():
        f = np.ones(t.size - 1) if tau is None else np.exp(-np.diff(t) / tau)
        fr = np.ones(k.size) if tau is None else np.exp(-dt_row / tau)
        assert np.abs(post[nm]).max() > 0, nm
        np.testing.assert_allclose(pre[nm][1:], post[nm][:-1] * f[:, None], rtol=1e-12,
                                   atol=1e-18, err_msg=nm)
        np.testing.assert_allclose(run.out_est[nm], post[nm][k] * fr[:, None], rtol=1e-12,
                                   atol=1e-18, err_msg=nm)


def test_smoothed_sigma_below_filtered_and_equal_at_end():
    r = _auv_case(0)
    run, sm = r["run"], r["sm"]
    sf = np.sqrt(np.diagonal(run.out_P, axis1=1, axis2=2))
    ss = np.sqrt(np.diagonal(sm.out_P, axis1=1, axis2=2))
    assert np.all(ss <= sf * (1 + 1e-9) + 1e-15)
    # at the epochs
    st = run.storage
    P_post = st.read("P_post")
    sfe = np.sqrt(np.diagonal(P_post, axis1=1, axis2=2))
    sse = sm.result.sigma
    assert np.all(sse <= sfe * (1 + 1e-9) + 1e-15)
    np.testing.assert_allclose(sse[-1], sfe[-1], rtol=1e-12)
    # output samples after the last epoch: smoother = filter prediction
    after = run.out_k == len(st) - 1
    assert after.any()
    np.testing.assert_allclose(ss[after], sf[after], rtol=1e-6)
    # and somewhere strictly smaller (the smoother does something)
    assert np.any(ss[:-5, :3] < 0.9 * sf[:-5, :3])


# --------------------------------------------------------------------------- loop mechanics


def test_asynchronous_streams_merged_and_out_of_span_recorded():
    _, truth, _ = _world("car")
    imu = _imu("car", 3)
    g1 = _gnss(truth, 3, every=100, name="gnss")
    g2 = _gnss(truth, 4, every=70, name="gnss2")
    # one sample of g2 after the end of the IMU data
    g2 = Stream("gnss2", "gnss_position", np.append(g2.t, truth.t[-1] + 5.0),
                fields={"p_ES_E": np.vstack([g2.fields["p_ES_E"], g2.fields["p_ES_E"][-1]])},
                cov=np.concatenate([g2.cov, g2.cov[-1:]]))
    run = run_filter(imu, [g1, g2], [GnssDouble(g1), GnssDouble(g2)], _init(truth, 3),
                     FilterConfig(output_rate=2.0), imu_model=_imu_model())
    recs = run.kf.records
    assert sum(r.name == "gnss" for r in recs) == g1.t.size
    assert sum(r.name == "gnss2" for r in recs) == g2.t.size - 1
    assert np.all(np.diff([r.t for r in recs]) >= 0)
    assert run.skipped == {"gnss2": {"outside the IMU record or before the start": 1}}
    # coincident times of the two streams share one epoch; epoch 0 (t0 = 0) takes the fix at 0
    both = np.intersect1d(np.round(g1.t, 9), np.round(g2.t[:-1], 9))
    assert both.size >= 1
    times = np.union1d(np.union1d(np.round(g1.t, 9), np.round(g2.t[:-1], 9)), [0.0])
    assert len(run.epoch_t) == times.size
    np.testing.assert_allclose(run.epoch_t, times, atol=1e-9)


def test_outlier_rejected_and_recorded():
    _, truth, _ = _world("car")
    g = _gnss(truth, 5)
    g.fields["p_ES_E"][40] += np.array([60.0, -40.0, 30.0])
    run = run_filter(_imu("car", 5), [g], [GnssDouble(g)], _init(truth, 5),
                     FilterConfig(output_rate=1.0, gate_prob=0.9999), imu_model=_imu_model())
    rej = run.kf.rejected
    assert [r.t for r in rej] == [pytest.approx(g.t[40])]
    # without a gate the outlier is accepted
    run2 = run_filter(_imu("car", 5), [g], [GnssDouble(g)], _init(truth, 5),
                      FilterConfig(output_rate=1.0, gate_prob=None), imu_model=_imu_model())
    assert not run2.kf.rejected


def test_gate_lockout_recovers_after_gate_recovery_s():
    """A sustained jump (e.g. a datum change) is gated at first; with ``gate_recovery`` the
    filter accepts the stream again after that long, without it it stays locked out until its
    own covariance has grown enough (here almost a minute)."""
    _, truth, _ = _world("car")
    g = _gnss(truth, 6)
    jump = 60
    g.fields["p_ES_E"][jump:] += np.array([30.0, -20.0, 10.0])

    def run(recovery):
        return run_filter(_imu("car", 6), [g], [GnssDouble(g)], _init(truth, 6),
                          FilterConfig(output_rate=1.0, gate_recovery=recovery,
                                       gate_confirm=None),
                          imu_model=_imu_model())

    locked = run(None)
    assert len(locked.kf.rejected) > 30 and not locked.readmissions
    rec = run(10.0)
    (ra,) = rec.readmissions
    t_forced, name = ra.t, ra.stream
    assert ra.lockout and name == "gnss"
    assert t_forced == pytest.approx(g.t[jump] + 10.0, abs=1.01)
    # after the forced sample the jumped stream is accepted again
    # 1 Hz for 10 s rejected, then re-admitted (prior inflated by NIS/dof): nearly all accepted
    before = [r for r in rec.kf.rejected if r.t <= t_forced]
    after = [r for r in rec.kf.rejected if r.t > t_forced]
    assert len(before) == 10 and ra.n_rejected == 11  # the run includes the re-admitted one
    assert len(after) <= 0.05 * (g.t > t_forced).sum()
    assert len(locked.kf.rejected) > 3 * len(rec.kf.rejected)


def test_max_interval_and_discretisation_agree():
    """Splitting long chunks (max_interval) and the series discretisation give the same
    covariance as one Van Loan step per 1 s chunk, to the accuracy of holding F constant."""
    _, truth, _ = _world("car")
    g = _gnss(truth, 6, every=300)  # 3 s between fixes
    imu = _imu("car", 6)
    base = dict(output_rate=1.0)
    runs = {}
    for key, cfg in {"vl_3s": FilterConfig(max_interval=3.5, **base),
                     "vl_1s": FilterConfig(max_interval=1.0, **base),
                     "vl_01s": FilterConfig(max_interval=0.25, **base),
                     "series": FilterConfig(max_interval=0.25, discretization="series",
                                            series_order=3, **base)}.items():
        runs[key] = run_filter(imu, [g], [GnssDouble(g)], _init(truth, 6), cfg,
                               imu_model=_imu_model())
    s = {k: np.sqrt(np.diagonal(r.out_P, axis1=1, axis2=2)) for k, r in runs.items()}
    ref = s["vl_01s"]
    assert np.max(np.abs(s["series"] / ref - 1)) < 1e-3
    assert np.max(np.abs(s["vl_1s"] / ref - 1)) < 0.05
    # the 3 s chunks are visibly worse than 1 s ones (F held over a turn)
    assert np.max(np.abs(s["vl_3s"] / ref - 1)) > np.max(np.abs(s["vl_1s"] / ref - 1))


def test_iekf_matches_ekf_for_gnss():
    _, truth, _ = _world("car")
    g = _gnss(truth, 8)
    imu = _imu("car", 8)
    r1 = run_filter(imu, [g], [GnssDouble(g)], _init(truth, 8), FilterConfig(output_rate=1.0),
                    imu_model=_imu_model())
    r3 = run_filter(imu, [g], [GnssDouble(g)], _init(truth, 8),
                    FilterConfig(output_rate=1.0, iekf_iterations=3), imu_model=_imu_model())
    e1, _ = _errors(truth, r1.out_t, r1.out_navvec, r1.out_P)
    e3, _ = _errors(truth, r3.out_t, r3.out_navvec, r3.out_P)
    sig = np.sqrt(np.diagonal(r1.out_P, axis1=1, axis2=2))[:, :9]
    assert np.max(np.abs(e1 - e3) / sig) < 0.1
    assert max(r.iterations for r in r3.kf.records) >= 2


def test_loop_iekf_reaches_the_map_through_the_one_oplus():
    """One DVL sample with a 20° heading σ, 1 % scale and 1.7° misalignment (a rotation block)
    σ: ``h(nom ⊕ δx)`` is strongly non-linear. The loop's iterated update (the registry's
    compiled model re-evaluated at ``nom ⊕ δx`` for every block) converges to the MAP of prior ×
    likelihood in the filter's chart — found independently by ``scipy.optimize.least_squares``
    on the same h — to the accuracy of its difference Jacobian (step 1e-4 σ); the EKF is
    far from it. (With the model's H at ``nom ⊕ δx`` as the Jacobian, the derivative of ⊕
    itself missing, the fixed point was 0.16 σ off the MAP here.)"""
    from scipy.linalg import solve_triangular
    from scipy.optimize import least_squares

    from navlab.estimation.models import build_model

    _, truth, _ = _world("auv")
    dvl = simulate_dvl_bottom_track(_Sub(truth, np.array([150])), DvlParams(
        name="dvl", sigma=(0.005,) * 3, misalignment_sigma=0.03), 5).to_stream()
    runs = {}
    for its in (1, 30):
        m = build_model("dvl_bottom_track", dvl, scale_sigma=[0.01] * 3,
                        misalignment_sigma=[0.03] * 3)
        init = _init(truth, 40, sp=(1.0, 1.0, 0.5), sv=(0.05,) * 3, sa_deg=(2.0, 2.0, 20.0))
        runs[its] = run_filter(_imu("auv", 40), [dvl], [m], init,
                               FilterConfig(iekf_iterations=its, gate_prob=None),
                               imu_model=_imu_model())
    run = runs[30]
    st = run.storage
    np.testing.assert_allclose(run.epoch_t, [0.0, 1.5])
    assert run.kf.records[0].iterations > 3 and "dvl.misalignment" in run.layout
    x_pri, P_pri = st.read("x_prior")[1], st.read("P_prior")[1]
    assert np.array_equal(runs[1].storage.read("P_prior")[1], P_pri)
    m = run.models[0]
    smp = m.samples(dvl)
    z, R = smp.z[0], smp.R[0]
    nom = run.epoch_nom[1]  # the nominal the update linearises about (pre-reset)
    Lp, Lr = np.linalg.cholesky(P_pri), np.linalg.cholesky(R)

    def resid(x):  # whitened prior and measurement residuals: cost = |resid|²
        h, _ = m.evaluate(run.nominal.oplus(nom, x), np.zeros(6), z)
        return np.concatenate([solve_triangular(Lp, x - x_pri, lower=True),
                               solve_triangular(Lr, z - h, lower=True)])

    x_ekf = runs[1].storage.read("x_post")[1]
    x_map = x_ekf
    for _ in range(2):
        x_map = least_squares(resid, x_map, x_scale=np.sqrt(np.diag(P_pri)), xtol=1e-15,
                              ftol=1e-15, gtol=1e-15, max_nfev=100000).x
    sig = np.sqrt(np.diag(st.read("P_post")[1]))
    x_iekf = st.read("x_post")[1]
    dev = np.abs(x_iekf - x_map) / sig
    assert dev.max() < 1e-6, dev

    def cost(x):
        r = resid(x)
        return float(r @ r)

    assert cost(x_iekf) <= cost(x_map) * (1 + 1e-12)
    assert np.max(np.abs(x_ekf - x_map) / sig) > 0.5 and cost(x_ekf) > 100 * cost(x_map)


def test_the_one_oplus_equals_apply_correction():
    """``NominalLayout.oplus_rows`` (the filter's feedback, the smoother and the iterated
    update all use it) against :func:`navlab.ins.apply_correction` per row: navigation and
    every IMU block (biases, scale factors, misalignments)."""
    from navlab.ins.strapdown import misalignment_angles, misalignment_from_angles

    _, truth, _ = _world("car")
    rng = np.random.default_rng(0)
    idx = np.arange(0, truth.t.size, 1000)
    navs = [NavState.from_truth(truth, i) for i in idx]
    spec = ImuSpec(name="all", gyro=dict(white=0.1, bias=1.0, scale_factor=300.0,
                                         misalignment=100.0),
                   accel=dict(white=0.03, bias=1000.0, scale_factor=300.0, misalignment=100.0))
    imu = ImuErrorModel.from_spec(spec, scale_factors=True, misalignment=True)
    lay = build_layout(_init(truth, 0), imu, [])
    nl = NominalLayout.build(lay)
    comp = Compensation(rng.normal(size=3) * 1e-5, rng.normal(size=3) * 1e-3,
                        rng.normal(size=3) * 1e-4, rng.normal(size=3) * 1e-4,
                        misalignment_from_angles(rng.normal(size=6) * 1e-4),
                        misalignment_from_angles(rng.normal(size=6) * 1e-4))
    noms = np.stack([nl.initial(s, comp) for s in navs])
    scale = {"pos": [1e-5, 1e-5, 3], "vel": 1.0, "att": 0.01, "gyro_bias": 1e-6,
             "accel_bias": 1e-4, "gyro_scale": 1e-4, "accel_scale": 1e-4,
             "gyro_misalignment": 1e-4, "accel_misalignment": 1e-4}
    dx = {nm: rng.normal(size=(idx.size, lay.block(nm).n)) * np.asarray(scale[nm])
          for nm in lay.names}
    out = nl.oplus_rows(noms, np.column_stack([dx[nm] for nm in lay.names]))
    for j, s in enumerate(navs):
        ref, rc = apply_correction(s, comp, {k: v[j] for k, v in dx.items()})
        got = NominalLayout.nav_state(out[j])
        for k in ("R_EL", "v_EB_L", "R_LB"):
            np.testing.assert_allclose(getattr(got, k), getattr(ref, k), atol=1e-12)
        assert got.z_EB == pytest.approx(ref.z_EB, abs=1e-12)
        gc = NominalLayout.compensation(out[j])
        for k in ("bias_g", "bias_a", "scale_g", "scale_a"):
            np.testing.assert_allclose(getattr(gc, k), getattr(rc, k), rtol=1e-15, atol=0)
        for k in ("mis_g", "mis_a"):
            np.testing.assert_allclose(misalignment_angles(getattr(gc, k)),
                                       misalignment_angles(getattr(rc, k)), rtol=1e-14,
                                       atol=1e-20)
        # one row at a time through oplus (blocks by name) is the same
        assert np.array_equal(nl.oplus(noms[j], {k: v[j] for k, v in dx.items()}), out[j])


def truth_yaw(truth):
    from navlab.rotations import R2zyx

    return R2zyx(truth.R_NB[0])[0]


def test_alignment_initialisation():
    """Coarse alignment on the static start of the car run (external heading: a 1 °/h gyro
    cannot find north in 4 s): attitude within the 99.9 % χ² bound of its stated σ."""
    _, truth, _ = _world("car")
    imu = _imu("car", 9)
    lat, lon = nv.n_E2lat_lon(truth.n_EB_E[0])
    cfg = InitConfig(mode="alignment", lat=float(lat), lon=float(lon),
                     height=float(-truth.z_EB[0]), alignment_duration="4 s",
                     yaw=float(truth_yaw(truth) + np.deg2rad(1.0)), sigma_yaw="1.0 deg")
    init = init_from_config(cfg, imu, _imu_model())
    i = int(np.searchsorted(truth.t, init.nav.t - 1e-9))
    d = nav_error(NavState.from_truth(truth, i), init.nav)
    Pa = init.block_P0()["att"]
    assert d["att"] @ np.linalg.solve(Pa, d["att"]) < chi2.ppf(0.999, 3)
    assert init.nav.t == pytest.approx(4.0, abs=0.011)
    with pytest.raises(ValueError, match=r"init\.yaw: required"):
        init_from_config(InitConfig(mode="given"), imu, _imu_model())


def test_bad_inputs_name_the_problem():
    _, truth, _ = _world("car")
    g = _gnss(truth, 1)
    imu = _imu("car", 1)
    with pytest.raises(KeyError, match="nope"):
        m = GnssDouble(g)
        m.name = "nope"
        run_filter(imu, [g], [m], _init(truth, 1), FilterConfig(), imu_model=_imu_model())
    bad = Stream("imu", "imu", imu.t, fields={k: v.copy() for k, v in imu.fields.items()})
    bad.fields["dtheta"][17, 1] = np.nan
    with pytest.raises(ValueError, match="row 17"):
        run_filter(bad, [g], [GnssDouble(g)], _init(truth, 1), FilterConfig(),
                   imu_model=_imu_model())
    gap = Stream("imu", "imu", np.delete(imu.t, 50),
                 fields={k: np.delete(v, 50, axis=0) for k, v in imu.fields.items()})
    with pytest.raises(ValueError, match=r"row 50 .* gap"):
        run_filter(gap, [g], [GnssDouble(g)], _init(truth, 1), FilterConfig(),
                   imu_model=_imu_model())
    late = _init(truth, 1)
    late.nav.t = 1e6
    with pytest.raises(ValueError, match="outside the IMU record"):
        run_filter(imu, [g], [GnssDouble(g)], late, FilterConfig(), imu_model=_imu_model())


# --------------------------------------------------------------------------- configuration


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError) as e:
        parse_config({"filter": {"gate_prb": 0.9}, "init": {"sigma_pos": [1, 2]},
                      "streams": {"gnss": {"options": {}}}})
    msg = str(e.value)
    assert "filter.gate_prb: unknown key" in msg
    assert "init.sigma_pos" in msg
    assert "streams.gnss.model: required key is missing" in msg
    with pytest.raises(ConfigError, match=r"imu\.spec"):
        parse_config({"imu": {"spec": "no_such_preset"}})


def test_imu_error_model_from_spec_units():
    spec = ImuSpec(name="gm", gyro=dict(white=0.1, bias=1.0, bias_instability=0.3, bias_tau=600),
                   accel=dict(white=0.03, bias=1000.0, bias_instability=100.0, bias_tau=600))
    m = ImuErrorModel.from_spec(spec)
    assert m.gyro_arw == pytest.approx(0.1 * math.pi / 180 / 60)
    assert m.accel_vrw == pytest.approx(0.03 / 60)
    sg = to_si(1.0, "deg/h")
    sgm = to_si(0.3, "deg/h")
    assert m.gyro_bias_sigma == pytest.approx(math.hypot(sg, sgm))
    assert m.gyro_bias_model == "random_walk"
    assert m.gyro_bias_q == pytest.approx(math.sqrt(2 * sgm**2 / 600))
    gm = ImuErrorModel.from_spec(spec, "gauss_markov")
    assert gm.accel_bias_tau == 600 and gm.accel_bias_model == "gauss_markov"
    cfg = parse_config({"imu": {"spec": {"gyro": {"white": "0.2 deg/sqrt(h)"}}}})
    assert cfg.imu.error_model().gyro_arw == pytest.approx(0.2 * math.pi / 180 / 60)
    assert cfg.imu.error_model().gyro_bias_model == "random_constant"
    rw = ImuErrorModel.from_spec(SPEC)
    assert rw.gyro_bias_q == pytest.approx(to_si(3.0, "deg/h/sqrt(h)"))
    assert rw.gyro_bias_sigma == pytest.approx(to_si(1.0, "deg/h"))



def test_misalignment_config_switch_and_errors():
    """``imu.misalignment: true``: σ from the spec's arcsec figure; a zero σ is refused."""
    cfg = parse_config({"imu": {"spec": "tactical", "misalignment": True}})
    m = cfg.imu.error_model()
    assert m.misalignment and not parse_config({}).imu.error_model().misalignment
    assert m.gyro_mis_sigma == pytest.approx(100.0 / 3600.0 * math.pi / 180.0)
    assert m.accel_mis_sigma == pytest.approx(100.0 / 3600.0 * math.pi / 180.0)
    _, truth, _ = _world("car")
    with pytest.raises(ValueError, match=r"imu\.misalignment: the spec's gyro_misalignment"):
        build_layout(_init(truth, 0), ImuErrorModel.from_spec(SPEC, misalignment=True), [])
    lay = build_layout(_init(truth, 0), m, [])
    assert lay.block("accel_misalignment").n == 6
    assert tuple(lay.names[-2:]) == ("gyro_misalignment", "accel_misalignment")


# --------------------------------------------------------------------------- Monte Carlo
# The ≥ 50-run acceptance studies (car GNSS/INS, AUV DVL/INS) are in tests/test_monte_carlo.py
# (navlab.verify); the session-1 finding they replace is explained in docs/monte_carlo.md §4.


# --------------------------------------------------------------------------- pipeline


def test_run_estimator_pipeline_with_registry_model(tmp_path):
    """Dataset file + YAML configuration → result file and CSV, with the registry's
    ``gnss_position`` model."""
    from navlab.data import Dataset, Truth
    from navlab.export import CSV_HEADER
    from navlab.processing.config import parse_config
    from navlab.processing.pipeline import run_estimator
    from navlab.processing.result import Result

    _, truth, _ = _world("car")
    sel = np.arange(0, truth.t.size, 10)
    tr = Truth(truth.t[sel], {"R_EL": truth.R_EL[sel], "z_EB": truth.z_EB[sel],
                              "v_EB_E": truth.v_EB_E[sel], "R_LB": truth.R_LB[sel]})
    ds = Dataset([_imu("car", 30), _gnss(truth, 30)], truth=tr)
    write_dataset(tmp_path / "car.h5", ds)
    text = """
dataset: car.h5
imu: {stream: imu, spec: {gyro: {white: 0.1, bias: 1.0, bias_instability: 0.3, bias_tau: 600},
      accel: {white: 0.03, bias: 1000, bias_instability: 100, bias_tau: 600}}}
streams:
  gnss: {model: gnss_position}
init: {mode: truth, sigma_pos: 3, sigma_vel: 0.2, sigma_att: ["0.5 deg", "0.5 deg", "2 deg"]}
filter: {output_rate: 2}
outputs: {result: out.h5, csv: out.csv}
"""
    import yaml

    cfg = parse_config(yaml.safe_load(text))
    res = run_estimator(cfg, text, base_dir=tmp_path)
    back = Result.read(tmp_path / "out.h5")
    assert back.config_text == text
    assert len(back.dataset_hash) == 64
    assert (tmp_path / "out.csv").read_text().splitlines()[0] == CSV_HEADER
    assert back.smoother is not None and back.filter.t.size == res.filter.t.size
    idx = np.searchsorted(truth.t, back.smoother.t - 1e-9)
    err = np.linalg.norm(back.smoother.p_EB_E - truth.p_EB_E[idx], axis=1)
    assert np.median(err) < 2.0
    with pytest.raises(ConfigError, match=r"streams\.dvl"):
        run_estimator(parse_config({"dataset": "car.h5",
                                    "streams": {"dvl": {"model": "dvl_bottom_track"}},
                                    "init": {"mode": "truth"}}), base_dir=tmp_path)


CAR_TACTICAL = """
name: car_tactical_outages
seed: 3
trajectory:
  start: {lat: 40.097 deg, lon: -105.147 deg, height: 1600 m, yaw: 90 deg}
  segments:
    - {pattern: static, duration: 40 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 400 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 300 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 400 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 600 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 800 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 20 s}
imu: {rate: 100 Hz, preset: tactical}
sensors:
  gnss:
    kind: gnss_position
    times: {rate: 5 Hz, dropouts: [[90 s, 120 s], [150 s, 180 s], [210 s, 240 s]]}
    lever_arm: {value: [0.5, 0, -1.5], unit: m}
    errors: {sigma_N: {value: [0.02, 0.02, 0.04], unit: m}}
  gnss_velocity:
    kind: gnss_velocity
    times: {rate: 5 Hz, dropouts: [[90 s, 120 s], [150 s, 180 s], [210 s, 240 s]]}
    lever_arm: {value: [0.5, 0, -1.5], unit: m}
    errors: {sigma_N: {value: [0.05, 0.05, 0.1], unit: m/s}}
"""


def test_car_tactical_outages_consistent_with_misalignment_states(tmp_path):
    """Tactical IMU (100″ misalignment), 20 °/s turns and three 30 s GNSS outages: without the
    misalignment states the smoothed depth error is far outside its σ; with ``misalignment``
    the normalised position errors e/σ (t > 45 s) are consistent: RMS of e_D/σ_D below the
    99.9 % bound √(χ²(15)/15) for ≈ 15 independent samples and no |e/σ| ≥ 4."""
    import yaml

    from navlab.processing.pipeline import run_estimator
    from navlab.report.errors import truth_errors
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    sim = simulate(parse_scenario(yaml.safe_load(CAR_TACTICAL)))
    write_dataset(tmp_path / "car.h5", sim.dataset)
    bound = math.sqrt(chi2.ppf(0.999, 15) / 15)
    stats = {}
    for mis in (False, True):
        cfg = parse_config({
            "dataset": "car.h5",
            "imu": {"spec": "tactical", "scale_factors": True, "misalignment": mis},
            "streams": {"gnss": {"model": "gnss_position"},
                        "gnss_velocity": {"model": "gnss_velocity"}},
            "init": {"mode": "truth"}, "filter": {"output_rate": 10}})
        res = run_estimator(cfg, base_dir=tmp_path)
        for which in ("filter", "smoother"):
            e = truth_errors(res.solution(which), sim.dataset.truth)
            z = (e.dp_N / e.sigma_p)[e.t > 45.0]
            stats[mis, which] = (float(np.sqrt(np.mean(z[:, 2] ** 2))), np.abs(z).max(axis=0))
    for which in ("filter", "smoother"):
        rms_d, zmax = stats[True, which]
        assert rms_d < bound and np.all(zmax < 4.0), (which, rms_d, zmax)
    rms_d, zmax = stats[False, "smoother"]
    assert rms_d > bound and zmax[2] > 4.0, (rms_d, zmax)
