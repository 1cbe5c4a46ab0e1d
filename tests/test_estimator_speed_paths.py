"""The estimator's fast paths against their independent references.

* compiled Van Loan (scaling and squaring) vs SciPy's ``expm`` of the 2n×2n Van Loan matrix and
  closed forms;
* compiled INS ``F``/``Q`` (``InsFQ``) vs the block dictionaries of ``F_ins``/``Q_state``
  (themselves verified against the nonlinear equations in ``test_ins_error_model.py``);
* ``ErrorState.F_Q`` vs ``F``/``Q``; the feedback (``apply_correction`` and the compiled ⊕ of
  ``NominalLayout``) and the reset Jacobians vs ``rotations.rotvec2R`` formulas;
* the compiled series discretisation of row-holding sub-chunks vs ``van_loan_expm`` (SciPy),
  the rows' transitions kept by the filter vs rebuilt from the segments (bit for bit), the
  compact row covariance vs the full product;
* a whole short run against values computed with the session-start code (before the fast
  paths; stored below), to 1e-9 relative.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.linalg import expm

from navlab.estimation.blocks import ErrorState, gauss_markov, random_constant
from navlab.estimation.discretize import accumulate, van_loan, van_loan_expm
from navlab.ins import Compensation, NavState, apply_correction, nav_error, propagate
from navlab.ins.error_model import (
    BLOCK_SIZES,
    FQ_BLOCKS,
    F_ins,
    InsFQ,
    Q_state,
    assemble,
    reset_jacobian,
)
from navlab.ins.strapdown import misalignment_angles, misalignment_from_angles
from navlab.processing import _kernels as K
from navlab.processing.loop import FilterLoop, _check_fast_FQ, _ins_fq, build_layout
from navlab.processing.nominal import NominalLayout
from navlab.rotations import rotvec2R, skew


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300))


def _chunk(seed: int = 0, mis: bool = True):
    """A navigation state, a compensation with all error kinds and one propagated chunk."""
    rng = np.random.default_rng(seed)
    nav = NavState.from_lat_lon(0.0, 0.7, 0.3, 500.0, v_EB_N=[50, -20, 3], roll=0.1, pitch=-0.2,
                                yaw=2.0, wander_azimuth=0.4)
    z33 = np.zeros((3, 3))
    comp = Compensation(rng.normal(size=3) * 1e-5, rng.normal(size=3) * 1e-3,
                        rng.normal(size=3) * 1e-4, rng.normal(size=3) * 1e-4,
                        misalignment_from_angles(rng.normal(size=6) * 1e-4) if mis else z33,
                        misalignment_from_angles(rng.normal(size=6) * 1e-4) if mis else z33)
    N = 100
    dt = np.full(N, 0.01)
    dth = rng.normal(size=(N, 3)) * 1e-3
    dv = np.array([0.0, 0.0, -9.81]) * 0.01 + rng.normal(size=(N, 3)) * 1e-3
    nav1, mean = propagate(nav, (None, dt, dth, dv), comp)
    return nav1, comp, mean


# --------------------------------------------------------------------------- Van Loan


@pytest.mark.parametrize("n, scale, dt", [(21, 0.3, 1.0), (21, 3.0, 1.0), (5, 3.0, 3.0),
                                          (30, 0.01, 0.01), (3, 0.0, 1.0), (4, 1.0, 0.0)])
def test_compiled_van_loan_equals_expm_reference(n, scale, dt):
    rng = np.random.default_rng(n)
    F = rng.normal(size=(n, n)) * scale
    B = rng.normal(size=(n, n))
    Q = B @ B.T
    P1, Q1 = van_loan(F, Q, dt)
    P2, Q2 = van_loan_expm(F, Q, dt)
    assert _rel(P1, P2) < 1e-12 and _rel(Q1, Q2) < 1e-11
    np.testing.assert_allclose(P1, expm(F * dt), rtol=0, atol=1e-12 * np.abs(P2).max())
    assert np.array_equal(Q1, Q1.T)


def test_compiled_van_loan_closed_forms_at_large_norms():
    # rotation generator: Φ = Rz(ω Δt) exactly, and Φ orthogonal gives Q_d = q Δt I
    w, dt = 10.0, 10.0
    F = np.zeros((3, 3))
    F[0, 1], F[1, 0] = -w, w
    P, Q = van_loan(F, 2.0 * np.eye(3), dt)
    c, s_ = np.cos(w * dt), np.sin(w * dt)
    np.testing.assert_allclose(P, [[c, -s_, 0], [s_, c, 0], [0, 0, 1]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(Q, 2.0 * dt * np.eye(3), rtol=1e-12, atol=1e-12)
    # Gauss–Markov far beyond τ: Φ = e^{−Δt/τ}, Q_d = q τ/2 (1 − e^{−2Δt/τ})
    tau, q = 0.2, 3.0
    P, Q = van_loan(np.array([[-1.0 / tau]]), np.array([[q]]), 10.0)
    assert abs(P[0, 0] - np.exp(-50.0)) < 1e-12 * np.exp(-50.0) + 1e-300
    assert abs(Q[0, 0] - q * tau / 2 * (1 - np.exp(-100.0))) < 1e-13


def test_compiled_van_loan_of_the_ins_model():
    nav, comp, mean = _chunk()
    F = assemble(F_ins(nav, comp=comp, mean=mean, scale_factors=True, misalignment=True),
                 FQ_BLOCKS)
    Q = assemble(Q_state(nav, comp, gyro_arw=1e-5, accel_vrw=1e-3, gyro_bias_rw=1e-7,
                         accel_bias_rw=1e-6, mean=mean), FQ_BLOCKS)
    Q = 0.5 * (Q + Q.T)
    for dt in (0.01, 1.0, 10.0):
        P1, Q1 = van_loan(F, Q, dt)
        P2, Q2 = van_loan_expm(F, Q, dt)
        assert _rel(P1, P2) < 1e-12 and _rel(Q1, Q2) < 1e-11, dt


# --------------------------------------------------------------------------- compiled F, Q


def _offsets(blocks):
    off, o = {}, 0
    for b in blocks:
        off[b] = o
        o += BLOCK_SIZES[b]
    return off, o


@pytest.mark.parametrize("sf, mis, tg, ta", [(True, True, 300.0, 200.0), (False, False, None, None),
                                             (True, False, None, 100.0), (False, True, 50.0, None)])
@pytest.mark.parametrize("blocks", [FQ_BLOCKS, ("pos", "vel", "att", "accel_bias"),
                                    ("vel", "att", "gyro_bias", "gyro_scale")])
def test_compiled_ins_FQ_equals_block_dictionaries(sf, mis, tg, ta, blocks):
    nav, comp, mean = _chunk(mis=mis)
    noise = dict(gyro_arw=[1e-5, 2e-5, 3e-5], accel_vrw=1e-3, gyro_bias_rw=1e-7, accel_bias_rw=2e-6)
    Fd = F_ins(nav, comp=comp, mean=mean, scale_factors=sf, misalignment=mis, gyro_bias_tau=tg,
               accel_bias_tau=ta)
    Qd = Q_state(nav, comp, mean=mean, **noise)
    off, n = _offsets(blocks)
    fq = InsFQ(off, scale_factors=sf, misalignment=mis, gyro_bias_tau=tg, accel_bias_tau=ta,
               **noise)
    F, Q = np.zeros((n, n)), np.zeros((n, n))
    fq.add(nav, comp, mean, F, Q)
    F0, Q0 = assemble(Fd, list(blocks)), assemble(Qd, list(blocks))
    assert _rel(F, F0) < 1e-14
    assert _rel(Q, 0.5 * (Q0 + Q0.T)) < 1e-14
    assert np.array_equal(Q, Q.T)


def test_InsFQ_refuses_unknown_blocks_and_bad_tau():
    with pytest.raises(ValueError, match="unknown blocks"):
        InsFQ({"pos": 0, "dvl.scale": 3})
    with pytest.raises(ValueError, match="gyro_bias_tau"):
        InsFQ({"pos": 0}, gyro_bias_tau=0.0)


class _GMModel:
    """A model contributing a Gauss–Markov block and a callable block (the generic path)."""

    name = "x"

    def blocks(self):
        cb = random_constant("x.c", 2, 0.1)
        dyn = type(cb)("x.d", ("a",), np.eye(1), lambda ctx: np.array([[-1.0 / (10 + ctx.t)]]),
                       lambda ctx: np.array([[1e-4 * (1 + ctx.t)]]))
        return [gauss_markov("x.gm", 3, 0.5, 100.0), cb, dyn]


@pytest.mark.parametrize("spec", [dict(scale_factors=True), dict(misalignment=True,
                                                                 bias_model="gauss_markov"),
                                  dict(bias_model="random_constant")])
def test_layout_F_Q_with_the_compiled_terms_equals_F_and_Q(spec):
    from navlab.processing.config import ImuModelConfig
    from navlab.processing.initial import FilterInit

    imu = ImuModelConfig(spec="tactical", **spec).error_model()
    nav, comp, mean = _chunk(mis=spec.get("misalignment", False))
    init = FilterInit(nav, np.ones(3), np.ones(3) * 0.1, np.ones(3) * 0.01)
    lay = build_layout(init, imu, [_GMModel()])
    ctx = SimpleNamespace(t=nav.t, nav=nav, comp=comp, mean=mean)
    fq = _ins_fq(lay, imu)

    def dense(c, F_, Q_):
        fq.add(c.nav, c.comp, c.mean, F_, Q_)

    F, Q = lay.F_Q(ctx, dense)
    assert _rel(F, lay.F(ctx)) < 1e-14 and _rel(Q, lay.Q(ctx)) < 1e-14
    _check_fast_FQ(lay, fq, nav, comp)  # no error
    F2, Q2 = lay.F_Q(ctx)
    assert np.array_equal(F2, lay.F(ctx)) and np.array_equal(Q2, lay.Q(ctx))
    # a compiled writer that disagrees with the layout is caught, naming the state
    wrong = InsFQ({nm: lay.slice(nm).start for nm in ("pos", "vel", "att")})
    with pytest.raises(RuntimeError, match=r"compiled INS [FQ] differs .* at "):
        _check_fast_FQ(lay, wrong, nav, comp)


def test_F_Q_names_non_finite_terms():
    lay = ErrorState([random_constant("a", 2, 1.0)])
    with pytest.raises(ValueError, match="non-finite"):
        lay.F_Q(None, lambda nav, F, Q: F.__setitem__((0, 0), np.nan))


# --------------------------------------------------------------------------- feedback


def _full_nominal_layout(nav, comp):
    """A NominalLayout with every INS block (scale factors and misalignments included)."""
    from navlab.processing.config import ImuModelConfig
    from navlab.processing.initial import FilterInit

    imu = ImuModelConfig(spec="tactical", scale_factors=True, misalignment=True).error_model()
    lay = build_layout(FilterInit(nav, np.ones(3), np.ones(3), np.ones(3)), imu, [])
    return NominalLayout.build(lay)


def test_compiled_feedback_equals_rotation_formulas():
    """``apply_correction`` and the one compiled ⊕ (``NominalLayout.oplus``, the filter's
    feedback) against the rotation formulas; ``reset_jacobian`` and the compiled
    ``reset_matrix`` against theirs."""
    rng = np.random.default_rng(3)
    nav, comp, _ = _chunk()
    nl = _full_nominal_layout(nav, comp)
    nom0 = nl.initial(nav, comp)
    for _ in range(20):
        dx = {"pos": rng.normal(size=3) * [1e-5, 1e-5, 3.0], "vel": rng.normal(size=3),
              "att": rng.normal(size=3) * 1e-2, "gyro_bias": rng.normal(size=3) * 1e-6,
              "accel_scale": rng.normal(size=3) * 1e-4,
              "accel_misalignment": rng.normal(size=6) * 1e-4}
        new, c = apply_correction(nav, comp, dx)
        p = dx["pos"]
        R_EL = nav.R_EL @ rotvec2R([p[0], p[1], 0.0])
        R_EB = nav.R_EL @ rotvec2R(dx["att"]) @ nav.R_LB
        np.testing.assert_allclose(new.R_EL, R_EL, rtol=0, atol=1e-15)
        np.testing.assert_allclose(new.R_LB, R_EL.T @ R_EB, rtol=0, atol=1e-15)
        np.testing.assert_allclose(new.v_EB_L, R_EL.T @ (nav.R_EL @ (nav.v_EB_L + dx["vel"])),
                                   rtol=1e-15, atol=1e-13)
        assert new.z_EB == nav.z_EB + p[2]
        err = nav_error(new, nav)
        for k in ("pos", "vel", "att"):
            np.testing.assert_allclose(err[k], dx[k], rtol=1e-9, atol=1e-14)
        np.testing.assert_array_equal(c.bias_g, comp.bias_g + dx["gyro_bias"])
        np.testing.assert_array_equal(c.scale_a, comp.scale_a + dx["accel_scale"])
        np.testing.assert_array_equal(c.mis_a, comp.mis_a
                                      + misalignment_from_angles(dx["accel_misalignment"]))
        np.testing.assert_array_equal(c.mis_g, comp.mis_g)
        J = reset_jacobian(dx)
        Rm = rotvec2R([-p[0], -p[1], 0.0])
        np.testing.assert_allclose(J["vel"], Rm, rtol=0, atol=1e-16)
        np.testing.assert_allclose(J["att"], Rm @ (np.eye(3) + 0.5 * skew(dx["att"])), rtol=0,
                                   atol=1e-16)
        np.testing.assert_array_equal(J["pos"], np.eye(3))
        # the compiled ⊕ on the nominal vector: the same navigation and compensation
        got = nl.oplus(nom0, dx)
        gn = NominalLayout.nav_state(got)
        np.testing.assert_allclose(gn.R_EL, R_EL, rtol=0, atol=1e-15)
        np.testing.assert_allclose(gn.R_LB, R_EL.T @ R_EB, rtol=0, atol=1e-15)
        np.testing.assert_allclose(gn.v_EB_L, new.v_EB_L, rtol=1e-15, atol=1e-13)
        assert gn.z_EB == nav.z_EB + p[2]
        gc = NominalLayout.compensation(got)
        np.testing.assert_array_equal(gc.bias_g, comp.bias_g + dx["gyro_bias"])
        np.testing.assert_array_equal(gc.scale_a, comp.scale_a + dx["accel_scale"])
        np.testing.assert_allclose(misalignment_angles(gc.mis_a), misalignment_angles(
            comp.mis_a) + dx["accel_misalignment"], rtol=0, atol=1e-18)
        np.testing.assert_array_equal(gc.mis_g, comp.mis_g)
        G = nl.reset_matrix(nl.layout.join(dx))
        lay = nl.layout
        for nm in lay.names:
            s_ = lay.slice(nm)
            ref = J.get(nm, np.eye(s_.stop - s_.start))
            np.testing.assert_allclose(G[s_, s_], ref, rtol=0, atol=1e-16, err_msg=nm)
        off = np.ones_like(G, dtype=bool)
        for nm in lay.names:
            off[lay.slice(nm), lay.slice(nm)] = False
        assert not G[off].any()


def test_fast_feedback_still_refuses_bad_input():
    nav, comp, _ = _chunk(mis=False)
    with pytest.raises(ValueError, match="block 'vel' must be 3 finite"):
        apply_correction(nav, comp, {"vel": [np.nan, 0.0, 0.0]})
    with pytest.raises(ValueError, match="block 'pos' must be 3 finite"):
        apply_correction(nav, comp, {"pos": [0.0, 0.0]})
    with pytest.raises(ValueError, match="unknown blocks"):
        apply_correction(nav, comp, {"dvl": [0.0]})
    with pytest.raises(ValueError, match=r"scale_g must be > −1"):
        apply_correction(nav, comp, {"gyro_scale": [-2.0, 0.0, 0.0]})
    with pytest.raises(ValueError, match="near-singular"):
        apply_correction(nav, comp, {"accel_scale": [-0.999, 0.0, 0.0],
                                     "accel_misalignment": [0.9, 0, 0, 0, 0, 0]})


def test_validated_propagate_equals_checked_propagate():
    rng = np.random.default_rng(5)
    nav, comp, _ = _chunk()
    dt = np.full(50, 0.01)
    dth, dv = rng.normal(size=(50, 3)) * 1e-3, rng.normal(size=(50, 3)) * 1e-2
    a, ma = propagate(nav, (None, dt, dth, dv), comp)
    b, mb = propagate(nav, (None, dt, dth, dv), comp, validated=True)
    for k in ("R_EL", "v_EB_L", "R_LB", "prev_dtheta"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.t == b.t and a.z_EB == b.z_EB
    np.testing.assert_array_equal(ma.R_LB_f, mb.R_LB_f)


# --------------------------------------------------------------------------- output rows


@pytest.mark.parametrize("scale", [0.5, 5.0])  # 5: ‖F g‖₁ > THETA, scaling and squaring
def test_row_transitions_equal_the_exponential_and_rebuild_bitwise(scale):
    """The compiled series of a row-holding sub-chunk (steps between rows chained onto the
    interval's transition so far) against SciPy's Van Loan ``expm`` at every row and at the
    sub-chunk's end; the smoother's rebuild from the stored segment gives the same numbers bit
    for bit, for any row range."""
    rng = np.random.default_rng(7)
    n = 6
    segs = []
    for _ in range(3):
        F = rng.normal(size=(n, n)) * scale
        B = rng.normal(size=(n, n))
        segs.append((F, B @ B.T))
    Phi_acc, Qd_acc = np.eye(n), np.zeros((n, n))
    for F, Q in segs[:2]:  # two row-less sub-chunks of the interval before the segment
        Phi_acc, Qd_acc = accumulate(Phi_acc, Qd_acc, *van_loan(F, Q, 0.3))
    F, Q = segs[2]
    t0, t_end = 10.6, 10.9
    t_rows = t0 + np.array([0.05, 0.1, 0.15, 0.27])
    m = t_rows.size
    TM, TN = np.empty((K.P_MAX + 1, n, n)), np.empty((K.P_MAX + 1, n, n))
    Pf, Qf = Phi_acc.copy(), Qd_acc.copy()
    Pr, Qr = np.empty((m, n, n)), np.empty((m, n, n))
    K.row_transitions(F, Q, t0, t_rows, t_end, Pf, Qf, Pr, Qr, TM, TN)
    assert K._norm1(F) * 0.12 > K.THETA if scale > 1 else K._norm1(F) * 0.12 < K.THETA
    for r, t in enumerate(list(t_rows) + [t_end]):
        P_t, Q_t = van_loan_expm(F, Q, t - t0)
        got_P, got_Q = (Pr[r], Qr[r]) if r < m else (Pf, Qf)
        assert _rel(got_P, P_t @ Phi_acc) < 1e-11, r
        assert _rel(got_Q, P_t @ Qd_acc @ P_t.T + Q_t) < 1e-11, r
    # the segment as the filter stores it; rows 0:m belong to it, a row at an epoch (c = −1)
    # after them is left alone
    out_t = np.append(t_rows, t_end + 0.5)
    out_c = np.array([0] * m + [-1], dtype=np.int64)
    seg = dict(F=F[None], Q=Q[None], T=np.array([t_end - t0]), t0=np.array([t0]),
               acc_F=Phi_acc[None], acc_Q=Qd_acc[None])
    for lo, hi in ((0, m + 1), (1, 3), (3, m), (m, m + 1)):
        Phi = np.broadcast_to(np.eye(n), (hi - lo, n, n)).copy()
        Qd = np.zeros((hi - lo, n, n))
        K.rebuild_rows(out_t, out_c, lo, hi, seg["F"], seg["Q"], seg["T"], seg["t0"],
                       seg["acc_F"], seg["acc_Q"], Phi, Qd, TM, TN)
        q = min(hi, m) - lo
        assert np.array_equal(Phi[:q], Pr[lo:lo + q]) and np.array_equal(Qd[:q], Qr[lo:lo + q])
        assert np.array_equal(Phi[q:], np.broadcast_to(np.eye(n), Phi[q:].shape))
        assert not Qd[q:].any()


# --------------------------------------------------------------------------- whole run


def _short_run(out_rate, imu_extra, filt_extra, duration=40.0, latency="0.0037 s"):
    """A short car run with 1 Hz GNSS through :class:`FilterLoop` (the compiled INS F/Q checked
    against the generic assembly first) and the smoother."""
    from threadpoolctl import threadpool_limits

    from navlab.estimation.models import build_model
    from navlab.processing.config import parse_config
    from navlab.processing.initial import init_from_config
    from navlab.processing.smoothing import smooth
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    scn = parse_scenario({
        "name": "speed_paths", "seed": 3,
        "trajectory": {"start": {"lat": "60 deg", "lon": "10 deg", "height": "100 m",
                                 "v_EB_B": {"value": [15, 0, 0], "unit": "m/s"}},
                       "segments": [{"duration": "10 s"},
                                    {"duration": "20 s",
                                     "omega_LB_B": {"value": [0, 1, 3], "unit": "deg/s"}},
                                    {"duration": f"{duration - 30} s"}]},
        "imu": {"rate": "100 Hz", "preset": "tactical"},
        "sensors": {"gnss": {"kind": "gnss_position",
                             "times": {"rate": "1 Hz", "latency": latency}}},
    })
    ds = simulate(scn).dataset
    cfg = parse_config({"imu": {"stream": "imu", "spec": "tactical", **imu_extra},
                        "streams": {"gnss": {"model": "gnss_position"}},
                        "init": {"mode": "truth"},
                        "filter": {"output_rate": out_rate, **filt_extra}})
    imu_model = cfg.imu.error_model()
    init = init_from_config(cfg.init, ds.streams["imu"], imu_model, ds.truth)
    with threadpool_limits(limits=1, user_api="blas"):
        loop = FilterLoop(ds.streams["imu"], {"gnss": ds.streams["gnss"]},
                          [build_model("gnss_position", ds.streams["gnss"])], init, cfg.filter,
                          imu_model)
        loop.check_compiled_FQ()
        run = loop.run()
        sm = smooth(run)
    return run, sm


def _summary(run, sm, rows):
    """Numbers that pin a run: navigation and σ of filter and smoother at some output rows."""
    sf = np.sqrt(np.diagonal(run.out_P, axis1=1, axis2=2))
    ss = np.sqrt(np.diagonal(sm.out_P, axis1=1, axis2=2))
    return np.concatenate([run.out_nav["z_EB"][rows], run.out_nav["v_EB_L"][rows].ravel(),
                           sm.out_nav["z_EB"][rows], sm.out_nav["v_EB_L"][rows].ravel(),
                           sm.out_nav["R_LB"][rows, 0, 1], sf[rows].ravel(), ss[rows].ravel()])


ROWS = [3, 57, 158, 271, 399]
# computed with the session-start code (commit 59c2522, before the compiled paths) by
# ``_summary(*_short_run(10.0, {"scale_factors": True}, {"max_interval": 0.4}), ROWS)``
GOLDEN = [-99.8675782600952, -98.73467857274734, -104.33704474155934, -134.75864443837725,
    -189.21530774454584, 15.000324195245561, -0.003374742747687885, 0.000920627108607676,
    14.272390110933086, -0.6085959164367396, -0.0016768412379845846, 14.26380064642403,
    4.59228570881708, -1.560936800247492, 8.840964152450638, 11.66822903073197,
    -3.7759630192174307, 6.779551061448729, 12.711862493010452, -4.2208159765040705,
    -99.2603216967778, -99.3478050146279, -104.03554773552787, -135.54542551979168,
    -189.21530774454584, 14.98611956888999, -0.02442489452746412, -0.016652464248781307,
    14.99488839203312, -0.02002120604338342, -0.017941650641429163, 14.232585649101546,
    4.539628530182021, -1.5321856365984123, 8.775331623768484, 11.580483141266717,
    -3.863082970270989, 6.779551061448727, 12.71186249301049, -4.22081597650404,
    0.005184458078687803, 0.005188569997843401, -0.2985712453281001, -0.7678999165744791,
    -0.8443074442748476, 1.557511026341091e-07, 1.5601351905361495e-07, 1.9615626658139944,
    0.12129461057941321, 0.12129408391497011, 0.10008515897276807, 0.017453302333923632,
    0.017453302379963138, 0.08726646455314174, 5.061882043201064e-06, 5.061882043201064e-06,
    5.061882043201064e-06, 0.009855626328981562, 0.009855626328981562, 0.009855626328981562,
    0.00015, 0.00015, 0.00015, 0.0003, 0.0003, 0.0003, 1.672797521563349e-07,
    1.6756327137314748e-07, 0.8845365288021002, 0.4731908437664399, 0.4731906681544215,
    0.11411219017913062, 0.00876198451296907, 0.008758169802580689, 0.0872578914534359,
    5.065641313921155e-06, 5.065641313953832e-06, 5.0656418148815695e-06, 0.00984428228176756,
    0.00984428141105326, 0.009842754443265666, 0.00014999999999998218, 0.00014999999999999869,
    0.00015, 0.00029999999999974497, 0.00029999999996013765, 0.00029996264527151306,
    1.0932092199824665e-07, 1.3468978414396162e-07, 0.9534519564676334, 0.3084254057238811,
    0.14763187250013637, 0.13394000166122058, 0.0016799990427101984, 0.0017202626342192307,
    0.07699872619937173, 5.0725863118096775e-06, 5.072600571653564e-06, 5.072666243214321e-06,
    0.009841829458048883, 0.009841783198817034, 0.008717523880432126, 0.00014999999999690906,
    0.0001499999924390225, 0.00014999999958819642, 0.0002999999435384634, 0.000299999570861189,
    0.00029705001112748905, 8.620203292532597e-08, 8.884436102966615e-08, 0.8788570247019609,
    0.10389137203488352, 0.11719988487415091, 0.10168471493291291, 0.0012170788887467465,
    0.0014799755921980349, 0.026863336998211716, 5.0782106176164916e-06, 5.080008344283316e-06,
    5.080506914461444e-06, 0.009647277006235633, 0.009795036148590496, 0.006002697457285193,
    0.0001499999999089186, 0.00014999817358159206, 0.00014999958418292472,
    0.00029998944682232406, 0.0002999937278712989, 0.0002912799137658688, 8.455474660744451e-08,
    9.025893595861722e-08, 0.8743859027655754, 0.10847710707610728, 0.08785047949521667,
    0.08453334333019168, 0.001092464392205025, 0.0010144884542558931, 0.020014152505662013,
    5.079372294915787e-06, 5.079869300108096e-06, 5.089180663768011e-06, 0.008267397475487716,
    0.008524743548161124, 0.0043949568434577665, 0.0001499999996131048, 0.00014995002949557212,
    0.00014998888147036923, 0.00029976116883655005, 0.000299924043121571, 0.00028896573624017415,
    6.347452689698381e-08, 6.320151147852744e-08, 0.6727137130090035, 0.07200031163121579,
    0.06416223506506168, 0.06812287628193481, 0.001078170778118826, 0.0010238561564478645,
    0.020012036962060033, 5.0519031114704106e-06, 5.052402521925418e-06, 5.061675052368833e-06,
    0.008261082486300987, 0.008519569247970728, 0.004389306365624732, 0.0001499999996131048,
    0.00014995002949557212, 0.00014998888147036923, 0.00029976116883655, 0.000299924043121571,
    0.00028896573624017426, 4.127583466498173e-08, 4.445572396535551e-08, 0.48141694007012026,
    0.03725070704180792, 0.038492635632959, 0.050845907343829905, 0.0011614403004951144,
    0.0009630435612881525, 0.020010880732560413, 5.055641238654724e-06, 5.056141613240141e-06,
    5.065434362975118e-06, 0.008261650804834755, 0.008520087334127194, 0.004388387165649001,
    0.0001499999996131048, 0.00014995002949557212, 0.00014998888147036923, 0.00029976116883655,
    0.000299924043121571, 0.00028896573624017556, 3.4778131279889796e-08, 4.009002057179107e-08,
    0.4020089002511373, 0.022665161733827, 0.02946226358531546, 0.028050972755560052,
    0.0010729461615259757, 0.0010203148856594531, 0.02001323887027348, 5.0626362473491626e-06,
    5.063136811177527e-06, 5.072458200110197e-06, 0.008263258815292019, 0.008521169310611747,
    0.0043881792810087465, 0.0001499999996131048, 0.00014995002949557212, 0.00014998888147036923,
    0.0002997611688365498, 0.000299924043121571, 0.00028896573624016917, 3.8367740272935793e-08,
    3.6619731580409306e-08, 0.38958545396623573, 0.03300341623729228, 0.02966438727801392,
    0.04148459756770514, 0.0010823031407846033, 0.001021500344657237, 0.020013500235736753,
    5.070481084791326e-06, 5.070979388682262e-06, 5.0803054870628045e-06, 0.008265068277102753,
    0.008522528552679426, 0.004390500298158924, 0.0001499999996131048, 0.00014995002949557052,
    0.00014998888147036926, 0.000299761168836548, 0.00029992404312156987, 0.00028896573624008146,
    8.455474660744451e-08, 9.025893595861722e-08, 0.8743859027655754, 0.10847710707610728,
    0.08785047949521667, 0.08453334333019168, 0.001092464392205025, 0.0010144884542558931,
    0.020014152505662013, 5.079372294915787e-06, 5.079869300108096e-06, 5.089180663768011e-06,
    0.008267397475487716, 0.008524743548161124, 0.0043949568434577665, 0.0001499999996131048,
    0.00014995002949557212, 0.00014998888147036923, 0.00029976116883655005, 0.000299924043121571,
    0.00028896573624017415]


def test_short_run_equals_the_session_start_code():
    run, sm = _short_run(10.0, {"scale_factors": True}, {"max_interval": 0.4})
    assert run.out_t.size == 400 and (run.out_c >= 0).sum() > 300
    got, ref = _summary(run, sm, ROWS), np.array(GOLDEN)
    # navigation and filter σ to 1e-9; the smoothed σ pass P⁻⁻¹ of the RTS gain, whose
    # conditioning lifts rounding-level (1e-14) differences to ≈ 1e-9 (measured 1.4e-9)
    nav_f = slice(0, 45 + 21 * len(ROWS))
    np.testing.assert_allclose(got[nav_f], ref[nav_f], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got[nav_f.stop:], ref[nav_f.stop:], rtol=1e-8, atol=1e-15)
    # the rebuilt partial transitions give back the stored filter covariance
    Phi, Qd = run.out_transitions()
    kf_P = run.out_P
    i = int(np.flatnonzero(run.out_c >= 0)[5])
    assert np.array_equal(Phi[i], run.out_Phi[i]) and np.array_equal(Qd[i], run.out_Qd[i])
    assert run.row_blocks(7)[-1][1] == run.out_t.size
    assert all(run.out_c[hi - 1] != run.out_c[hi] or run.out_c[hi] < 0
               for _, hi in run.row_blocks(7)[:-1])
    assert np.isfinite(kf_P).all()


def test_epoch_storage_spills_to_a_temporary_file_and_reads_back_identically(tmp_path):
    from navlab.estimation.smoother import rts_smooth
    from navlab.estimation.storage import EpochStorage

    rng = np.random.default_rng(11)
    n, N = 4, 40
    mem = EpochStorage(n, chunk=5, memory_limit=None)
    spill = EpochStorage(n, chunk=5, memory_limit=1, spill_dir=tmp_path)
    x = np.zeros(n)
    P = np.eye(n)
    for k in range(N):
        Phi = np.eye(n) + 0.01 * rng.normal(size=(n, n))
        Pp = Phi @ P @ Phi.T + 0.01 * np.eye(n)
        xp = Phi @ x
        K = Pp[:, :1] / (Pp[0, 0] + 0.1)
        xq = xp + K[:, 0] * rng.normal()
        Pq = Pp - K @ Pp[:1]
        G = None if k % 3 else np.eye(n) + 1e-3 * rng.normal(size=(n, n))
        for st in (mem, spill):
            st.append(float(k), Phi, xp, Pp, xq, Pq, 0.5 * xq, G)
        x, P = (xq - 0.5 * xq), Pq
    assert spill.spilled and not mem.spilled and list(tmp_path.iterdir()) == []  # unlinked
    assert spill._memory_bytes() < mem._memory_bytes()
    for name in ("t", "Phi", "x_prior", "P_prior", "x_post", "P_post", "dx_fb"):
        assert np.array_equal(mem.read(name), spill.read(name)), name
        assert np.array_equal(mem.read(name, 7, 23), spill.read(name, 7, 23)), name
    assert np.array_equal(mem.G_range(0, N), spill.G_range(0, N))
    assert np.array_equal(mem.G_range(4, 17), spill.G_range(4, 17))
    a, b = rts_smooth(mem, block=6), rts_smooth(spill, block=6)
    assert np.array_equal(a.dx, b.dx) and np.array_equal(a.P, b.P)
    spill.close()
    # the rows are gone with the closed anonymous file: reading them raises, never a silent
    # shorter answer (session-2 review: read() returned only the last in-memory rows)
    with pytest.raises(RuntimeError, match="closed"):
        spill.read("t")
    with pytest.raises(RuntimeError, match="closed"):
        spill.G_range(0, N)


def test_rows_at_epochs_use_the_exact_reduction_of_the_interpolation():
    """With 1 Hz output every row sits at an epoch: ``smooth`` takes ``G_k P_s(k) G_kᵀ`` and
    ``G_k(δx_s(k) − u_k)`` directly; the general interpolation gives the same."""
    from navlab.estimation.smoother import interpolate

    run, sm = _short_run(1.0, {}, {}, duration=35.0, latency="0 s")
    assert run.out_t.size > 30 and np.all(run.out_c < 0) and run.segments["T"].size == 0
    k = run.out_k
    Phi, Qd = run.out_transitions()
    N = len(run.storage)
    Phi_k1t = run.storage.read("Phi")[np.minimum(k + 1, N - 1)]
    dx, P = interpolate(sm.result, run.storage, k, Phi, Qd, Phi_k1t=Phi_k1t, cov=True)
    scale = np.sqrt(np.einsum("kii,kjj->kij", P, P))  # √(P_ii P_jj)
    assert (np.abs(sm.out_P - P) <= 1e-9 * scale + 1e-300).all()
    # the rows' navigation ⊕ the interpolated navigation error (the one ⊕, row-wise)
    nl = run.nominal
    dx_nav = np.zeros_like(dx)
    for nm in ("pos", "vel", "att"):
        dx_nav[:, run.layout.slice(nm)] = dx[:, run.layout.slice(nm)]
    base = np.zeros((run.out_t.size, nl.size))
    base[:, :K.NAV_SIZE] = run.out_navvec
    nav = NominalLayout.nav_arrays(nl.oplus_rows(base, dx_nav))
    np.testing.assert_allclose(sm.out_nav["v_EB_L"], nav["v_EB_L"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sm.out_nav["z_EB"], nav["z_EB"], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- compact row covariance


def _scaled_err(A, B):
    """max |A − B| / √(B_ii B_jj) over the rows of (m, n, n) covariances (B the reference)."""
    d = np.sqrt(np.abs(np.diagonal(B, axis1=-2, axis2=-1)))
    scale = d[..., :, None] * d[..., None, :] + 1e-300
    return float((np.abs(A - B) / scale).max())


def test_propagated_cov_blocks_equal_the_full_product():
    from navlab.estimation.storage import cov_blocks, propagated_cov_blocks

    rng = np.random.default_rng(5)
    m, n = 7, 12
    Phi = np.eye(n) + 0.3 * rng.normal(size=(m, n, n))
    B = rng.normal(size=(n, n))
    P0 = B @ B.T
    C = rng.normal(size=(m, n, n))
    Qd = C @ np.swapaxes(C, -1, -2)
    sl = {"pos": slice(0, 3), "vel": slice(3, 6), "att": slice(6, 9)}
    full = Phi @ P0 @ np.swapaxes(Phi, -1, -2) + Qd
    ref = cov_blocks(full, sl)
    got = propagated_cov_blocks(Phi, P0, Qd, sl)
    assert set(got) == set(ref) == {"var", "pos", "vel", "att"}
    # the filter's compiled rows (pos, vel, att at any offsets; an absent block untouched)
    comp = {"var": np.empty((m, n)), **{nm: np.full((m, 3, 3), -7.0) for nm in sl}}
    K.cov_rows(Phi, Qd, P0, np.array([0, 3, -1], dtype=np.int64), comp["var"], comp["pos"],
               comp["vel"], comp["att"])
    assert (comp["att"] == -7.0).all()
    comp["att"] = None
    for res in (got, comp):
        np.testing.assert_allclose(res["var"], np.einsum("kii->ki", full), rtol=1e-13)
        for nm, s in sl.items():
            if res[nm] is None:
                continue
            np.testing.assert_allclose(res[nm], full[:, s, s], rtol=1e-12, atol=1e-13)
            assert np.array_equal(res[nm], np.swapaxes(res[nm], -1, -2))


@pytest.mark.parametrize("out_rate, keep", [(10.0, True), (None, False)])  # None: every IMU
def test_compact_row_covariances_equal_the_rebuilt_full_ones(out_rate, keep, monkeypatch):
    """The filter keeps per row only σ² and the pos/vel/att 3×3 blocks, computed from the live
    ``kf.P`` and the live partial transitions; ``out_P_rows`` rebuilds the full covariance from
    the epoch store and the rows' transitions (kept, or — ``KEEP_TRANSITIONS = 0`` — rebuilt
    from the segments) — two paths that must agree. The smoothed compact rows are the blocks
    of the full rebuilt smoothed covariance."""
    if not keep:
        monkeypatch.setattr(FilterLoop, "KEEP_TRANSITIONS", 0)
    run, sm = _short_run(out_rate, {"scale_factors": True}, {"max_interval": 0.4},
                         duration=32.0)
    assert (run.out_Phi_kept is not None) == keep
    M, n = run.out_t.size, run.layout.n
    assert M == (3200 if out_rate is None else 320) and (run.out_c >= 0).sum() > M // 2
    Pf, Ps = run.out_P, sm.out_P
    assert Pf.shape == Ps.shape == (M, n, n)
    for P, cov, tol in ((Pf, run.out_cov, 1e-12), (Ps, sm.out_cov, 0.0)):
        var = np.einsum("kii->ki", P)
        assert np.abs(cov["var"] - var).max() <= tol * np.abs(var).max()
        for nm in ("pos", "vel", "att"):
            s = run.layout.slice(nm)
            assert _scaled_err(cov[nm], P[:, s, s]) <= max(tol, 1e-300), nm
    # rebuilt in arbitrary row ranges (cutting segments) = the same rows of the whole
    for lo, hi in ((0, 1), (5, 17), (M - 9, M)):
        assert _scaled_err(run.out_P_rows(lo, hi), Pf[lo:hi]) == 0.0
        assert _scaled_err(sm.out_P_rows(lo, hi), Ps[lo:hi]) <= 1e-12
    # without kept transitions no per-row n×n array is kept: the per-row record is O(n)
    # (nav, est, σ², 3×3 blocks)
    per_row = 0
    for obj in (run.out_nav, run.out_cov, run.out_est, sm.out_nav, sm.out_cov, sm.out_est):
        for v in obj.values():
            assert v.shape[0] == M and v[0].size < n * n
            per_row += v[0].nbytes
    per_row += sum(a[0].nbytes for a in (run.out_t, run.out_k, run.out_c, run.out_omega_IB_B))
    assert per_row <= 2 * 8 * (22 + 27 + 2 * n) + 8 * 6


def test_kept_row_transitions_equal_the_ones_rebuilt_from_the_segments(monkeypatch):
    """Output rows between epochs: the transitions the filter keeps (they fit in
    ``KEEP_TRANSITIONS``) and the ones the smoother rebuilds from the stored segments when they
    do not (``KEEP_TRANSITIONS = 0``) are the same bit for bit — and so are the rebuilt filter
    covariances, the smoothed rows and their covariances."""
    args = (10.0, {"scale_factors": True}, {"max_interval": 0.4})
    kept, sm_k = _short_run(*args, duration=32.0)
    monkeypatch.setattr(FilterLoop, "KEEP_TRANSITIONS", 0)
    rebuilt, sm_r = _short_run(*args, duration=32.0)
    assert kept.out_Phi_kept is not None and rebuilt.out_Phi_kept is None
    c = kept.out_c
    assert (c >= 0).sum() > c.size // 2 and np.unique(c[c >= 0]).size > 10
    assert np.array_equal(c, rebuilt.out_c) and np.array_equal(kept.out_k, rebuilt.out_k)
    for lo, hi in ((0, c.size), (5, 17), (c.size - 9, c.size)):
        (Pk, Qk), (Pb, Qb) = kept.out_transitions(lo, hi), rebuilt.out_transitions(lo, hi)
        assert np.array_equal(Pk, Pb) and np.array_equal(Qk, Qb), (lo, hi)
        assert np.array_equal(kept.out_P_rows(lo, hi), rebuilt.out_P_rows(lo, hi))
    for a, b in ((kept.out_navvec, rebuilt.out_navvec), (sm_k.out_navvec, sm_r.out_navvec),
                 (sm_k.out_estvec, sm_r.out_estvec)):
        assert np.array_equal(a, b)
    for nm in sm_k.out_cov:
        assert np.array_equal(sm_k.out_cov[nm], sm_r.out_cov[nm]), nm
