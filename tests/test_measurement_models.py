"""Aiding measurement models (navlab.estimation.models): Jacobians, simulator consistency,
angle wrapping, invalid samples and bad input.

Jacobians are checked against central finite differences of each model's non-linear ``predict``
with the truth built by ``apply_correction(nav, comp, ε e_j)`` (the error-state convention the
filter uses) and, for the model's own blocks, by ``apply_feedback(ε e_j)`` on a copy. Every
block is differenced, including those a model does *not* list in H (their derivative must be
zero). The reference for the predictions is the sensor simulators (``navlab.sensors``) run
with zero noise on a trajectory from ``navlab.sim.trajectory``.
"""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from navlab import nvector as nv
from navlab.data.stream import Stream
from navlab.estimation.blocks import ErrorState, StateBlock
from navlab.estimation.models.base import Linearization, MeasurementModel, NavContext
from navlab.estimation.models.depth import Depth
from navlab.estimation.models.dvl import DvlBottomTrack, DvlWaterTrack
from navlab.estimation.models.gnss import GnssHeading, GnssPosition, GnssVelocity
from navlab.estimation.models.heading import Compass, wrap_angle
from navlab.estimation.models.position_fix import PositionFix
from navlab.estimation.models.range import Range
from navlab.estimation.models.zupt import Zupt
from navlab.ins.error_model import BLOCK_SIZES, apply_correction, nav_error
from navlab.ins.strapdown import Compensation, NavState
from navlab.rotations import rotvec2R, zyx2R
from navlab.sensors.compass import CompassParams, simulate_compass
from navlab.sensors.depth import DepthParams, simulate_depth
from navlab.sensors.dvl import DvlParams, simulate_dvl
from navlab.sensors.dvl_water import DvlWaterParams, simulate_dvl_water
from navlab.sensors.gnss_heading import GnssHeadingParams, simulate_gnss_heading
from navlab.sensors.gnss_position import GnssPositionParams, simulate_gnss_position
from navlab.sensors.gnss_velocity import GnssVelocityParams, simulate_gnss_velocity
from navlab.sensors.range import RangeParams, simulate_range
from navlab.sensors.usbl import UsblParams, simulate_usbl
from navlab.sensors.zupt import ZuptParams, simulate_zupt
from navlab.sim.trajectory import InitialState, Segment, Trajectory

RNG = np.random.default_rng(20261214)
OMEGA_RAW = np.array([0.3, -0.2, 0.45])  # raw gyro rate [rad/s] (large: lever-arm terms matter)
EPS = {"pos": np.array([1e-8, 1e-8, 1e-3]), "vel": 1e-4, "att": 1e-7, "gyro_bias": 1e-6,
       "accel_bias": 1e-4, "gyro_scale": 1e-6, "accel_scale": 1e-6, "gyro_misalignment": 1e-6,
       "accel_misalignment": 1e-6}
EPS_OWN = 1e-6
P_EO_E = None  # set per state (a transponder 800 m away)


# ---------------------------------------------------------------------------------------------
# helpers


def ctx_for(nav: NavState, comp: Compensation, omega_raw=OMEGA_RAW) -> NavContext:
    """Context with the gyro rate compensated by ``comp`` (raw rate fixed)."""
    w = (np.asarray(omega_raw) - comp.bias_g) / (1.0 + comp.scale_g)
    return NavContext(nav.t, nav, comp, w)


def stream(kind, fields, *, n=1, sigma=None, cov=None, quality=None, R_BS=None, p_BS_B=None,
           params=None, name=None):
    fields = {k: np.asarray(v) for k, v in fields.items()}
    return Stream(name or kind, kind, np.arange(n, dtype=float), fields, sigma=sigma, cov=cov,
                  quality=np.ones(n, int) if quality is None else quality, R_BS=R_BS,
                  p_BS_B=p_BS_B, params=params or {})


def random_rotation(rng):
    return rotvec2R(rng.normal(size=3) * 1.5)


def random_state(rng, lat_deg=None, exact_pole=False):
    if exact_pole:
        n = np.array([0.0, 0.0, 1.0])
    else:
        lat = np.radians(rng.uniform(-80, 80) if lat_deg is None else lat_deg)
        n = nv.lat_lon2n_E(lat, rng.uniform(-np.pi, np.pi))
    nav = NavState.from_n_E(0.0, n, rng.uniform(-3000, 200), v_EB_E=rng.normal(size=3) * 5,
                            R_EB=random_rotation(rng), wander_azimuth=rng.uniform(-np.pi, np.pi))
    comp = Compensation(rng.normal(size=3) * 1e-3, rng.normal(size=3) * 1e-2,
                        rng.normal(size=3) * 1e-3, rng.normal(size=3) * 1e-3)
    return nav, comp


STATES = [random_state(RNG) for _ in range(3)] + [
    random_state(RNG, 89.99), random_state(RNG, -89.9), random_state(RNG, 0.0)]
POLE = random_state(RNG, exact_pole=True)
LEVER = np.array([25.0, -12.0, 8.0])  # large lever arm [m]
R_MOUNT = zyx2R(2.5, 0.3, -0.4)


def _one(kind, fields, k, **kw):
    return stream(kind, fields, sigma=np.full((1, k), 0.1), R_BS=R_MOUNT, p_BS_B=LEVER, **kw)


def make_models(p_EO_E):
    """(model, stream) pairs with every own block enabled and non-trivial own estimates."""
    out = []
    s = _one("gnss_position", {"p_EB_E": [[1.0, 2.0, 3.0]]}, 3)
    out.append((GnssPosition(s), s))
    s = _one("usbl", {"p_EB_E": [[1.0, 2.0, 3.0]]}, 3)
    out.append((PositionFix(s), s))
    s = _one("gnss_velocity", {"v_EB_E": [[1.0, 2.0, 3.0]]}, 3)
    out.append((GnssVelocity(s, gyro_blocks=("gyro_bias", "gyro_scale")), s))
    s = _one("gnss_heading", {"heading": [0.3]}, 1)
    out.append((GnssHeading(s, bias_sigma=0.01), s))
    s = _one("compass", {"heading": [0.3]}, 1)
    m = Compass(s, bias_sigma=0.02, bias_tau=600.0)
    m.apply_feedback({"compass.bias": [0.05]})
    out.append((m, s))
    s = _one("zupt", {"v_EB_E": [[0.0, 0.0, 0.0]]}, 3)
    out.append((Zupt(s), s))
    s = _one("depth", {"depth": [10.0]}, 1, params={"bias": 0.7})
    m = Depth(s, bias_sigma=0.1, scale_sigma=0.01)
    m.apply_feedback({"depth.bias": [0.2], "depth.scale": [0.003]})
    out.append((m, s))
    dvl_kw = dict(scale_sigma=0.01, bias_sigma=0.01, misalignment_sigma=0.02,
                  scale0=[0.01, -0.02, 0.005], bias0=[0.01, 0.0, -0.02],
                  misalignment0=[0.02, -0.01, 0.03], gyro_blocks=("gyro_bias", "gyro_scale"))
    s = _one("dvl", {"v_S": [[1.0, 0.0, 0.0]]}, 3)
    out.append((DvlBottomTrack(s, **dvl_kw), s))
    s = _one("dvl_water", {"v_S": [[1.0, 0.0, 0.0]]}, 3)
    m = DvlWaterTrack(s, current_sigma=0.5, current_tau=3600.0, current0=[0.4, -0.3, 0.01],
                      **dvl_kw)
    out.append((m, s))
    s = _one("range", {"range": [800.0], "transponder_id": [3], "p_EO_E": [p_EO_E]}, 1,
             params={"c_assumed": 1480.0, "turnaround": 0.2})
    out.append((Range(s, estimate_transponders=True, gyro_blocks=("gyro_bias", "gyro_scale")),
                s))
    s = _one("range", {"range": [800.0], "transponder_id": [3], "p_EO_E": [p_EO_E]}, 1)
    out.append((Range(s, motion=False), s))
    return out


def fd_jacobian(model, nav, comp, stream_, block, n):
    """Central differences of ``predict`` over block ``block`` (n components)."""
    ctx0 = ctx_for(nav, comp)
    h0 = model.predict(ctx0, stream_, 0)
    J = np.zeros((h0.size, n))
    floor = np.zeros(n)
    own = block not in BLOCK_SIZES
    eps = EPS_OWN if own else np.broadcast_to(EPS[block], (n,)).copy()
    # models that difference ECEF coordinates (|p| ≈ 6.4e6 m) internally: larger position
    # steps and a rounding floor from that magnitude
    inner = 6.4e6 if isinstance(model, Depth | Range) else 0.0
    if block == "pos" and inner:
        eps[:2] = 1e-6 if isinstance(model, Depth) else 1e-7
    for j in range(n):
        hs = []
        for sgn in (1.0, -1.0):
            d = np.zeros(n)
            d[j] = sgn * (eps if own else eps[j])
            if own:
                m = copy.deepcopy(model)
                m.apply_feedback({block: d})
                hs.append(m.predict(ctx0, stream_, 0))
            else:
                nav_t, comp_t = apply_correction(nav, comp, {block: d})
                hs.append(model.predict(ctx_for(nav_t, comp_t), stream_, 0))
        diff = hs[0] - hs[1]
        if isinstance(model, GnssHeading | Compass):
            diff = wrap_angle(diff)
        J[:, j] = diff / (2.0 * (eps if own else eps[j]))
        floor[j] = 16 * np.finfo(float).eps * max(1.0, inner, np.abs(h0).max()) / (
            2.0 * (eps if own else eps[j]))
    return J, floor


def check_jacobians(model, stream_, nav, comp):
    lin = model.linearize(ctx_for(nav, comp), stream_, 0)
    assert isinstance(lin, Linearization)
    own = {b.name: b.n for b in model.blocks()}
    assert set(lin.H) <= set(BLOCK_SIZES) | set(own), f"{model.name}: unknown H blocks"
    assert set(own) <= set(lin.H), f"{model.name}: own blocks missing from H"
    m = lin.residual.size
    scale = max(np.abs(H).max() for H in lin.H.values())
    for block, n in {**BLOCK_SIZES, **own}.items():
        H = lin.H.get(block, np.zeros((m, n)))
        assert H.shape == (m, n), f"{model.name}: H[{block}] shape {H.shape}"
        J, floor = fd_jacobian(model, nav, comp, stream_, block, n)
        err = np.abs(J - H).max()
        tol = 2e-6 * max(np.abs(H).max(), np.abs(J).max()) + 1e-9 * scale + floor.max()
        assert err <= tol, (f"{model.name} ({type(model).__name__}) H[{block}] vs finite "
                            f"differences: max err {err:.3g} > {tol:.3g}\nH={H}\nFD={J}")


# ---------------------------------------------------------------------------------------------
# Jacobians


@pytest.mark.parametrize("k", range(len(STATES)))
def test_jacobians_match_finite_differences(k):
    nav, comp = STATES[k]
    p_O = nav.p_EB_E() + nav.R_EL @ np.array([600.0, -400.0, 300.0])
    for model, s in make_models(p_O):
        check_jacobians(model, s, nav, comp)


def test_jacobians_at_the_exact_pole():
    """Position-type models are regular at the pole (heading and the N-frame current are not:
    north is undefined there)."""
    nav, comp = POLE
    p_O = nav.p_EB_E() + nav.R_EL @ np.array([600.0, -400.0, 300.0])
    for model, s in make_models(p_O):
        if not isinstance(model, GnssHeading | Compass | DvlWaterTrack):
            check_jacobians(model, s, nav, comp)


def test_finite_difference_check_detects_a_wrong_jacobian():
    """The check above can fail: drop the lever-arm attitude term of the GNSS position."""
    nav, comp = STATES[0]
    s = _one("gnss_position", {"p_EB_E": [[1.0, 2.0, 3.0]]}, 3)
    good = GnssPosition(s)

    class Broken(GnssPosition):
        def jacobian(self, ctx):
            H = super().jacobian(ctx)
            H["att"] = np.zeros((3, 3))
            return H

    check_jacobians(good, s, nav, comp)
    with pytest.raises(AssertionError, match="H\\[att\\]"):
        check_jacobians(Broken(s), s, nav, comp)


def test_models_satisfy_the_protocol_and_blocks_are_valid():
    nav, _ = STATES[0]
    models = make_models(nav.p_EB_E() + 500.0)
    names = []
    for model, _s in models:
        assert isinstance(model, MeasurementModel)
        for b in model.blocks():
            assert isinstance(b, StateBlock)
            assert b.name.startswith(f"{model.name}.") or b.name == "current.v_EW_N"
            names.append(b.name)
    # the expected names of the issue
    for nm in ("dvl.scale", "dvl.bias", "dvl.misalignment", "compass.bias", "depth.bias",
               "current.v_EW_N", "range.transponder3"):
        assert nm in names
    dvl = next(m for m, _ in models if isinstance(m, DvlWaterTrack))
    es = ErrorState(dvl.blocks())
    assert es.names == ("dvl_water.scale", "dvl_water.bias", "dvl_water.misalignment",
                        "current.v_EW_N")
    np.testing.assert_allclose(np.diag(es.P0())[-3:], [0.25] * 3)
    np.testing.assert_allclose(np.diag(es.F())[-3:], -1.0 / 3600.0)  # Gauss–Markov current
    np.testing.assert_allclose(np.diag(es.Q())[-3:], 2 * 0.25 / 3600.0)
    s = _one("dvl_water", {"v_S": [[1.0, 0.0, 0.0]]}, 3)
    es = ErrorState(DvlWaterTrack(s, current_psd=0.01).blocks())  # default: horizontal σ
    np.testing.assert_allclose(np.diag(es.P0()), [0.25, 0.25, 0.0])
    np.testing.assert_allclose(np.diag(es.Q()), 1e-4)
    np.testing.assert_allclose(es.F(), 0.0)


# ---------------------------------------------------------------------------------------------
# predictions equal the simulators' noise-free outputs


@pytest.fixture(scope="module")
def truth():
    init = InitialState(lat=np.radians(63.4), lon=np.radians(10.4), height=-40.0, roll=0.1,
                        pitch=-0.05, yaw=3.0, v_EB_B=(2.0, 0.1, 0.05))
    segs = [Segment(10.0, omega_LB_B=(0.02, -0.01, 0.08), dv_EB_B_dt=(0.1, 0.0, 0.01)),
            Segment(10.0, omega_LB_B=lambda t: (0.05 * np.cos(t), 0.03, -0.1))]
    return Trajectory(init, segs).truth(np.linspace(0.0, 20.0, 9))


def _predict_all(model, tr, out):
    preds = []
    for i in range(len(tr.t)):
        nav = NavState.from_truth(tr, i)
        ctx = NavContext(tr.t[i], nav, Compensation(), tr.omega_IB_B[i])
        preds.append(model.predict(ctx, out, i))
    return np.array(preds)


def _sim(sim, tr, params):
    out = sim(tr, params, 7)
    assert len(out) == len(tr.t)
    return out


def test_predictions_equal_noise_free_simulators(truth):
    tr = truth
    l_B = np.array([3.0, -1.5, 2.0])
    R_BS = zyx2R(-2.9, 0.2, 0.15)
    common = dict(p_BS_B=l_B, R_BS=R_BS)
    # GNSS position / USBL
    out = _sim(simulate_gnss_position, tr, GnssPositionParams(sigma_N=0.0, **common))
    np.testing.assert_allclose(_predict_all(GnssPosition(out, sigma=1.0), tr, out),
                               out.fields["p_EB_E"], atol=1e-6, rtol=0)
    out = _sim(simulate_usbl, tr, UsblParams(sigma0_h=0, k_h=0, sigma0_v=0, k_v=0,
                                                  ship=(1.1, 0.18), **common))
    np.testing.assert_allclose(_predict_all(PositionFix(out, sigma=1.0), tr, out),
                               out.fields["p_EB_E"], atol=1e-6, rtol=0)
    # GNSS velocity
    out = _sim(simulate_gnss_velocity, tr, GnssVelocityParams(sigma_N=0.0, **common))
    np.testing.assert_allclose(_predict_all(GnssVelocity(out, sigma=0.1), tr, out),
                               out.fields["v_EB_E"], atol=1e-9, rtol=0)
    # DVL bottom track with scale, bias, misalignment set to the simulator's constants
    prm = DvlParams(scale_sigma=0.01, bias_sigma=0.02, misalignment_sigma=0.03, sigma=0.0,
                      **common)
    out = _sim(simulate_dvl, tr, prm)
    te = out.true_errors
    m = DvlBottomTrack(out, scale_sigma=0.01, bias_sigma=0.01, misalignment_sigma=0.01,
                       sigma=0.01)
    m.apply_feedback({"dvl.scale": te["scale_factor"], "dvl.bias": te["bias"],
                      "dvl.misalignment": te["misalignment"]})
    np.testing.assert_allclose(_predict_all(m, tr, out), out.fields["v_S"], atol=1e-10, rtol=0)
    assert np.abs(_predict_all(DvlBottomTrack(out), tr, out) - out.fields["v_S"]).max() > 1e-3
    # DVL water track with a constant current
    cur = np.array([0.4, -0.25, 0.02])
    out = _sim(simulate_dvl_water, tr, DvlWaterParams(sigma=0.0, current_N=cur, **common))
    m = DvlWaterTrack(out, current0=cur)
    np.testing.assert_allclose(_predict_all(m, tr, out), out.fields["v_S"], atol=1e-10, rtol=0)
    # depth with scale, known and random bias
    out = _sim(simulate_depth, tr, DepthParams(sigma=0.0, bias=0.8, bias_sigma=0.3,
                                                   scale_sigma=0.01, **common))
    m = Depth(out, bias_sigma=1.0, scale_sigma=0.01)
    te = out.true_errors
    m.apply_feedback({"depth.bias": [te["bias"] - 0.8], "depth.scale": [te["scale_factor"]]})
    np.testing.assert_allclose(_predict_all(m, tr, out)[:, 0], out.fields["depth"], atol=1e-8)
    # compass (bias) and GNSS heading
    out = _sim(simulate_compass, tr, CompassParams(sigma=0.0, bias_sigma=0.1, **common))
    m = Compass(out, bias_sigma=0.1)
    m.apply_feedback({"compass.bias": [out.true_errors["bias"]]})
    d = wrap_angle(_predict_all(m, tr, out)[:, 0] - out.fields["heading"])
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    out = _sim(simulate_gnss_heading, tr, GnssHeadingParams(sigma=0.0, **common))
    d = wrap_angle(_predict_all(GnssHeading(out, sigma=0.01), tr, out)[:, 0]
                   - out.fields["heading"])
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    # range: two-way travel time with motion, lever arm, turnaround
    p_O = tr.p_EB_E[0] + np.array([300.0, -700.0, 200.0])
    out = _sim(simulate_range, tr, RangeParams(p_EO_E=p_O, sigma=0.0, turnaround=0.25,
                                                   c_true=1490.0, c_assumed=1490.0, **common))
    pr = _predict_all(Range(out), tr, out)[:, 0]
    np.testing.assert_allclose(pr, out.fields["range"], atol=1e-7, rtol=0)
    geo = np.linalg.norm(p_O - (tr.p_EB_E + tr.R_EB @ l_B), axis=-1)
    static = _predict_all(Range(out, motion=False), tr, out)[:, 0]
    np.testing.assert_allclose(static, geo, atol=1e-7, rtol=0)
    assert np.abs(pr - geo).max() > 1e-3  # the motion term is really there


def test_zupt_prediction_is_the_velocity(truth):
    out = simulate_zupt(truth, ZuptParams(speed_threshold=1e9, rate_threshold=None))
    np.testing.assert_allclose(_predict_all(Zupt(out), truth, out), truth.v_EB_E, atol=1e-12)


def test_residuals_are_first_order_in_the_true_error(truth):
    """Independent of apply_correction: a perturbed estimate, the residual against the
    noise-free measurement of the truth, and H·nav_error(truth, est) agree to first order."""
    tr = truth
    out = _sim(simulate_gnss_position, tr, GnssPositionParams(sigma_N=0.0, p_BS_B=LEVER))
    out_v = _sim(simulate_dvl, tr, DvlParams(sigma=0.0, p_BS_B=LEVER, R_BS=R_MOUNT))
    out_h = _sim(simulate_compass, tr, CompassParams(sigma=0.0, R_BS=R_MOUNT))
    models = [(GnssPosition(out, sigma=1.0), out), (DvlBottomTrack(out_v), out_v),
              (Compass(out_h), out_h)]
    i = 4
    true = NavState.from_truth(tr, i)
    dx0 = {"pos": np.array([2e-7, -1e-7, 0.5]), "vel": np.array([0.05, -0.02, 0.01]),
           "att": np.array([1e-3, -2e-3, 3e-3])}
    for model, s in models:
        mismatch = []
        for alpha in (1.0, 0.1):
            # estimate = truth with the error removed, so true ≈ apply_correction(est, dx)
            est, _ = apply_correction(true, Compensation(),
                                      {k: -alpha * v for k, v in dx0.items()})
            err = nav_error(true, est)
            ctx = NavContext(tr.t[i], est, Compensation(), tr.omega_IB_B[i])
            lin = model.linearize(ctx, s, i)
            pred = sum(lin.H[b] @ err[b] for b in ("pos", "vel", "att") if b in lin.H)
            mismatch.append(np.abs(lin.residual - pred).max())
            if alpha == 1.0:
                size = np.abs(lin.residual).max()
        # H is right to first order: the mismatch is second order, i.e. ≪ the residual and
        # ~100× smaller for 10× smaller errors (a wrong H gives a 10× drop only)
        assert mismatch[0] < 0.01 * size and mismatch[1] < 0.03 * mismatch[0], (
            model.name, size, mismatch)


# ---------------------------------------------------------------------------------------------
# wrapping, invalid samples, bad input


@pytest.mark.parametrize("cls,kind", [(Compass, "compass"), (GnssHeading, "gnss_heading")])
def test_heading_residual_is_wrapped_near_pi(cls, kind):
    yaw = np.pi - 0.01
    nav = NavState.from_lat_lon(0.0, 0.5, 0.2, 0.0, yaw=yaw)
    s = stream(kind, {"heading": [-np.pi + 0.02]}, sigma=np.full((1, 1), 0.01))
    lin = cls(s).linearize(NavContext(0.0, nav, Compensation(), np.zeros(3)), s, 0)
    np.testing.assert_allclose(lin.residual, [0.03], atol=1e-12)
    assert -np.pi < cls(s).predict(NavContext(0.0, nav, Compensation(), np.zeros(3)))[0] <= np.pi
    nav = NavState.from_lat_lon(0.0, 0.5, 0.2, 0.0, yaw=-yaw)
    s = stream(kind, {"heading": [np.pi - 0.02]}, sigma=np.full((1, 1), 0.01))
    lin = cls(s).linearize(NavContext(0.0, nav, Compensation(), np.zeros(3)), s, 0)
    np.testing.assert_allclose(lin.residual, [-0.03], atol=1e-12)
    np.testing.assert_allclose(wrap_angle([np.pi, -np.pi, 3 * np.pi]), [np.pi] * 3)


def test_invalid_samples_are_skipped():
    nav, comp = STATES[0]
    ctx = ctx_for(nav, comp)
    v = np.array([[1.0, 0, 0], [np.nan, 0, 0], [1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    sig = np.full((5, 3), 0.01)
    s = stream("dvl", {"v_S": v}, n=5, sigma=sig, quality=np.array([1, 1, 0, 1, 2]))
    s.sigma[3, 1] = np.nan  # (a duck-typed stream may carry NaN σ; Stream itself rejects it)
    m = DvlBottomTrack(s)
    assert [m.linearize(ctx, s, i) is None for i in range(5)] == [False, True, True, True,
                                                                   False]
    assert DvlBottomTrack(s, min_quality=2).linearize(ctx, s, 0) is None
    lin = m.linearize(ctx, s, 4)
    np.testing.assert_allclose(lin.R, np.diag([1e-4] * 3))
    np.testing.assert_allclose(DvlBottomTrack(s, sigma=0.5).linearize(ctx, s, 4).R,
                               np.eye(3) * 0.25)
    with pytest.raises(IndexError, match="out of range"):
        m.linearize(ctx, s, 5)
    # the "nan" invalid policy of a simulator: rows with quality 0 / NaN are skipped
    tr = SimpleNamespace(t=np.arange(6.0), p_EB_E=np.tile(nav.p_EB_E(), (6, 1)),
                         R_EB=np.tile(nav.R_EB, (6, 1, 1)))
    out = simulate_gnss_position(tr, GnssPositionParams(outages=[(2.0, 4.0)],
                                                            invalid="nan"), 1)
    m = GnssPosition(out)
    assert [m.linearize(ctx, out, i) is None for i in range(6)] == [False, False, True, True,
                                                                     False, False]
    s.sigma[0, 0] = -1.0
    with pytest.raises(ValueError, match=r"sample 0.*negative"):
        DvlBottomTrack(s).linearize(ctx, s, 0)


def test_gnss_covariance_is_used_as_R():
    nav, comp = STATES[1]
    C = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    s = stream("gnss_position", {"p_EB_E": [nav.p_EB_E()]}, cov=C[None])
    lin = GnssPosition(s).linearize(ctx_for(nav, comp), s, 0)
    np.testing.assert_array_equal(lin.R, C)
    np.testing.assert_allclose(lin.residual, 0.0, atol=1e-6)
    assert lin.label == "gnss_position[0]"


def test_bad_input_is_reported():
    s = stream("dvl", {"v_S": [[1.0, 0, 0]]}, sigma=np.full((1, 3), 0.01))
    with pytest.raises(ValueError, match=r"stream 'dvl' has kind 'dvl'.*gnss_position"):
        GnssPosition(s)
    s2 = stream("zupt", {"v_EB_E": [[0.0, 0, 0]]})
    with pytest.raises(ValueError, match="neither sigma nor cov"):
        Zupt(s2)
    Zupt(s2, sigma=0.01)
    m = DvlBottomTrack(s, bias_sigma=0.1)
    with pytest.raises(ValueError, match=r"'dvl\.bias' must be 3 finite"):
        m.apply_feedback({"dvl.bias": [1.0, 2.0]})
    with pytest.raises(ValueError, match="gyro_blocks"):
        GnssVelocity(stream("gnss_velocity", {"v_EB_E": [[0.0, 0, 0]]},
                            sigma=np.ones((1, 3))), gyro_blocks=("accel_bias",))
    r = stream("range", {"range": [10.0], "transponder_id": [1]}, sigma=np.ones((1, 1)))
    with pytest.raises(ValueError, match="no position for transponder 1"):
        Range(r)
    Range(r, transponders={1: [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="sigma override"):
        Depth(stream("depth", {"depth": [1.0]}), sigma=-1.0)


def test_dvl_calibration_by_gauss_newton_is_statistically_consistent():
    """Own-block Jacobians and the feedback convention at work: weighted Gauss–Newton on the
    DVL's own blocks (navigation = truth) recovers the simulated scale factor, bias and
    misalignment; the estimation error is χ²(9) under the covariance (HᵀR⁻¹H)⁻¹, and the
    final residuals are white with the simulated σ (two-sided bounds, false alarm 1e-6)."""
    from scipy import stats

    init = InitialState(lat=np.radians(-35.0), lon=np.radians(150.0), height=-200.0,
                        yaw=0.4, v_EB_B=(1.5, 0.2, 0.1))
    segs = [Segment(40.0, omega_LB_B=(0.0, 0.01, 0.05), dv_EB_B_dt=(0.03, 0.02, 0.01)),
            Segment(40.0, omega_LB_B=(0.02, -0.01, -0.08), dv_EB_B_dt=(-0.06, -0.04, -0.02))]
    tr = Trajectory(init, segs, max_step=0.05).truth(np.arange(0.0, 80.0, 0.5))
    sig = 0.003
    prm = DvlParams(scale_sigma=0.01, bias_sigma=0.01, misalignment_sigma=0.02, sigma=sig,
                      p_BS_B=(1.0, 0.3, 0.8), R_BS=zyx2R(0.785, 0.0, 0.0))
    out = simulate_dvl(tr, prm, 11)
    te = out.true_errors
    m = DvlBottomTrack(out, scale_sigma=0.01, bias_sigma=0.01, misalignment_sigma=0.02)
    names = ["dvl.scale", "dvl.bias", "dvl.misalignment"]
    ctxs = [NavContext(tr.t[i], NavState.from_truth(tr, i), Compensation(), tr.omega_IB_B[i])
            for i in range(len(tr.t))]
    for _ in range(4):
        rows, res = [], []
        for i, ctx in enumerate(ctxs):
            lin = m.linearize(ctx, out, i)
            rows.append(np.hstack([lin.H[b] for b in names]) / sig)
            res.append(lin.residual / sig)
        Hw, rw = np.vstack(rows), np.concatenate(res)
        dx, *_ = np.linalg.lstsq(Hw, rw, rcond=None)
        m.apply_feedback(dict(zip(names, np.split(dx, 3), strict=True)))
    C = np.linalg.inv(Hw.T @ Hw)
    from navlab.rotations import R2rotvec

    err = np.concatenate([te["scale_factor"] - m.scale, te["bias"] - m.bias,
                          R2rotvec(rotvec2R(te["misalignment"]) @ m.R_mis.T)])
    chi2 = float(err @ np.linalg.solve(C, err))
    assert stats.chi2.ppf(1e-6, 9) < chi2 < stats.chi2.isf(1e-6, 9), chi2
    # and the estimates moved far from the start (zero), in the same metric
    e0 = np.concatenate([te["scale_factor"], te["bias"], te["misalignment"]])
    assert float(e0 @ np.linalg.solve(C, e0)) > 1e3 * max(chi2, 1.0)
    dof = rw.size - 9
    assert stats.chi2.ppf(5e-7, dof) < float(rw @ rw) < stats.chi2.isf(5e-7, dof)


def test_range_with_several_transponders():
    nav, comp = STATES[2]
    ctx = ctx_for(nav, comp)
    p = nav.p_EB_E()
    O = {1: p + np.array([500.0, 0.0, 0.0]), 2: p + np.array([0.0, -900.0, 100.0])}
    ids = np.array([1, 2, 1])
    s = stream("range", {"range": [500.0, 905.0, 500.0], "transponder_id": ids},
               n=3, sigma=np.full((3, 1), 0.5))
    m = Range(s, transponders=O, motion=False, estimate_transponders=True)
    assert [b.name for b in m.blocks()] == ["range.transponder1", "range.transponder2"]
    geo = [np.linalg.norm(O[k] - (p + nav.R_EB @ m.p_BS_B)) for k in ids]
    np.testing.assert_allclose([m.predict(ctx, s, i)[0] for i in range(3)], geo, rtol=1e-12)
    lin = m.linearize(ctx, s, 1)
    assert set(lin.H) == {"pos", "att", "range.transponder2"}
    np.testing.assert_allclose(m.predict(ctx), geo[1], rtol=1e-12)  # the last linearised one
    m.apply_feedback({"range.transponder2": [0.0, 0.0, 10.0], "range.transponder1": [1.0, 0, 0]})
    np.testing.assert_allclose(m.positions[2], O[2] + [0.0, 0.0, 10.0])
    with pytest.raises(ValueError, match="several transponders"):
        Range(s, transponders=O).predict(ctx)


def test_gyro_coupling_only_on_request():
    nav, comp = STATES[0]
    ctx = ctx_for(nav, comp)
    s = _one("gnss_velocity", {"v_EB_E": [[1.0, 2.0, 3.0]]}, 3)
    assert set(GnssVelocity(s).linearize(ctx, s, 0).H) == {"vel", "att"}
    H = GnssVelocity(s, gyro_blocks=("gyro_bias",)).linearize(ctx, s, 0).H
    assert set(H) == {"vel", "att", "gyro_bias"}
    # hand value of the first column: ω_true = ω̂ − δb/(1 + ŝ) in v = R_EB (ω × l)
    e = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(H["gyro_bias"][:, 0],
                               -nav.R_EB @ np.cross(e, LEVER) / (1 + comp.scale_g[0]), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# ModelBase: the skeleton a new model derives from (docs/measurement_models.md §5)


def test_model_base_skeleton_gives_predict_jacobian_linearize():
    """A minimal model written as the docs show (the depth of B itself, h = z_EB) gets
    ``predict``, ``jacobian`` and ``linearize`` from ``_evaluate``; its Jacobian passes the
    finite-difference check; a wrong stream kind and a missing ``_evaluate`` are refused."""
    from navlab.estimation.models.base import ModelBase

    class DepthOfB(ModelBase):
        kinds = ("depth",)
        field = "depth"
        size = 1
        mounted = False

        def _evaluate(self, ctx, jacobian, stream=None, i=None):
            h = np.array([ctx.nav.z_EB])
            return h, ({"pos": np.array([[0.0, 0.0, 1.0]])} if jacobian else {})

    nav, comp = STATES[0]
    s = stream("depth", {"depth": [nav.z_EB + 0.3]}, sigma=np.full((1, 1), 0.1))
    m = DepthOfB(s)
    assert m.name == "depth" and m.blocks() == []
    lin = m.linearize(ctx_for(nav, comp), s, 0)
    np.testing.assert_allclose(lin.residual, [0.3], atol=1e-9)
    np.testing.assert_allclose(lin.R, [[0.01]])
    assert lin.label == "depth[0]"
    np.testing.assert_allclose(m.predict(ctx_for(nav, comp)), [nav.z_EB])
    check_jacobians(m, s, nav, comp)
    with pytest.raises(ValueError, match="expected depth"):
        DepthOfB(stream("compass", {"heading": [0.0]}, sigma=np.full((1, 1), 0.1)))

    class NoEvaluate(ModelBase):
        kinds = ("depth",)
        field = "depth"
        mounted = False

    with pytest.raises(NotImplementedError):
        NoEvaluate(s).predict(ctx_for(nav, comp))
