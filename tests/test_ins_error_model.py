"""INS error model (navlab.ins.error_model) against the full nonlinear navigation equations.

Key test: perturb the state by δx, propagate perturbed and nominal states with ``propagate``
(same IMU data) and compare the central difference (D(δx) − D(−δx))/2 — which removes the
second-order terms — with Φ δx, Φ the product of expm(F Δt) over 0.25 s chunks (F averaged
over each chunk: trapezoid, error O(Δt²) relative).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from navlab.ins import Compensation, NavState, integrate, propagate
from navlab.ins.error_model import (
    BLOCK_SIZES,
    F_ins,
    G_ins,
    Q_ins,
    Q_state,
    apply_correction,
    assemble,
    nav_error,
    reset_jacobian,
)
from navlab.ins.strapdown import misalignment_angles, misalignment_from_angles
from navlab.rotations import zyx2R

BLOCKS = ("pos", "vel", "att", "gyro_bias", "accel_bias", "gyro_scale", "accel_scale",
          "gyro_misalignment", "accel_misalignment")
OFF = dict(zip(BLOCKS, np.cumsum([0] + [BLOCK_SIZES[b] for b in BLOCKS])[:-1], strict=True))
NX = sum(BLOCK_SIZES[b] for b in BLOCKS)


def _imu(n, dt, state):
    """Manoeuvring IMU stream (not a physical trajectory: the test needs only consistency)."""
    t = np.arange(1, n + 1) * dt
    g_B = state.R_LB.T @ np.array([0.0, 0.0, -9.8])
    w = np.stack([0.05 * np.sin(0.3 * t), 0.03 * np.cos(0.2 * t), 0.02 + 0.0 * t], -1)
    f = g_B + np.stack([0.5 * np.sin(0.1 * t), 0.3 * np.cos(0.15 * t), 0.2 * np.sin(0.05 * t)], -1)
    return t, dt, w * dt, f * dt


def _nominal():
    s = NavState.from_lat_lon(0.0, np.deg2rad(71.0), np.deg2rad(-179.0), 300.0,
                              v_EB_N=[120.0, -80.0, 2.0], roll=0.2, pitch=-0.1, yaw=2.0,
                              wander_azimuth=0.6)
    comp = Compensation(bias_g=[1e-5, -2e-5, 3e-5], bias_a=[0.01, -0.02, 0.005],
                        scale_g=[1e-4, -2e-4, 5e-5], scale_a=[-3e-4, 1e-4, 2e-4],
                        mis_g=misalignment_from_angles([3e-4, -2e-4, 1e-4, 4e-4, -3e-4, 2e-4]),
                        mis_a=misalignment_from_angles([-2e-4, 1e-4, 3e-4, -1e-4, 2e-4, 4e-4]))
    return s, comp


def _propagate_phi(s, comp, imu, chunk):
    t, dt, dth, dv = imu
    n = len(t)
    Phi = np.eye(NX)
    for i in range(0, n, chunk):
        sl = slice(i, i + chunk)
        s1, mean = propagate(s, (t[sl], dt, dth[sl], dv[sl]), comp)
        F0 = F_ins(s, comp=comp, mean=mean, scale_factors=True, misalignment=True)
        F1 = F_ins(s1, comp=comp, mean=mean, scale_factors=True, misalignment=True)
        F = 0.5 * (assemble(F0, BLOCKS) + assemble(F1, BLOCKS))
        Phi = expm(F * mean.T) @ Phi
        s = s1
    return s, Phi


def _run_perturbed(s, comp, imu, dx):
    s_t, c_t = apply_correction(s, comp, dx)
    t, dt, dth, dv = imu
    s_t, _ = propagate(s_t, (t, dt, dth, dv), c_t)
    return s_t


def _dx(s_t, s_e, dx0):
    e = nav_error(s_t, s_e)
    return np.concatenate([e["pos"], e["vel"], e["att"]]
                          + [dx0.get(b, np.zeros(BLOCK_SIZES[b])) for b in BLOCKS[3:]])


PERTURB = {
    "pos": [2e-6, -1.5e-6, 3.0],
    "vel": [0.05, -0.08, 0.03],
    "att": [1e-3, -2e-3, 1.5e-3],
    "gyro_bias": [2e-6, -3e-6, 1e-6],
    "accel_bias": [2e-3, 1e-3, -3e-3],
    "gyro_scale": [1e-4, -2e-4, 3e-4],
    "accel_scale": [3e-4, 2e-4, -1e-4],
    "gyro_misalignment": [2e-4, -3e-4, 1e-4, 3e-4, -2e-4, 1.5e-4],
    "accel_misalignment": [3e-4, 1e-4, -2e-4, 2e-4, -1e-4, 3e-4],
}


FLOOR = {"pos": np.array([1e-13, 1e-13, 1e-8]), "vel": 1e-10, "att": 1e-13}


@pytest.fixture(scope="module")
def linearisation():
    s, comp = _nominal()
    imu = _imu(6000, 0.01, s)  # 60 s
    s_end, Phi = _propagate_phi(s, comp, imu, 25)
    return s, comp, imu, s_end, Phi


@pytest.mark.parametrize("block", BLOCKS)
def test_F_against_nonlinear_propagation(linearisation, block):
    s, comp, imu, s_end, Phi = linearisation
    lin, quad, x0 = _central(s, comp, imu, s_end, block)
    check_linear(block, lin, quad, Phi @ x0)


GROUPS = {"horizontal position": (slice(0, 2), 1e-14), "depth": (slice(2, 3), 1e-8),
          "velocity": (slice(3, 6), 1e-10), "attitude": (slice(6, 9), 1e-13)}


def check_linear(block, lin, quad, pred, rel=1e-4):
    """Per group of the result: |lin − Φδx| ≤ rel·max|Φδx| + rounding floor of 6000 steps."""
    for name, (sl, floor) in GROUPS.items():
        scale = np.abs(pred[sl]).max()
        np.testing.assert_allclose(lin[sl], pred[sl], rtol=0, atol=rel * scale + floor,
                                   err_msg=f"{block} → {name}")
        # the perturbations are in the linear regime (second-order part small)
        assert np.abs(quad[sl]).max() <= 0.05 * scale + floor, f"{block} → {name} nonlinear"


def _central(s, comp, imu, s_end, block):
    dx0 = {block: np.array(PERTURB[block])}
    plus = _dx(_run_perturbed(s, comp, imu, dx0), s_end, dx0)
    minus = _dx(_run_perturbed(s, comp, imu, {block: -dx0[block]}), s_end, {block: -dx0[block]})
    x0 = np.zeros(NX)
    x0[OFF[block]:OFF[block] + BLOCK_SIZES[block]] = dx0[block]
    return 0.5 * (plus - minus), 0.5 * (plus + minus), x0


@pytest.mark.parametrize("term", ["curvature gradient", "gravity gradient"])
def test_F_comparison_detects_small_missing_terms(linearisation, term, monkeypatch):
    """The comparison is sharp: dropping a small term of F (O(v/R²), O(γ/R)) fails it."""
    import navlab.ins.error_model as em

    s, comp, imu, s_end, _ = linearisation
    if term == "curvature gradient":
        monkeypatch.setattr(em, "_dKv", lambda *a: np.zeros((3, 3)))
    else:
        gam = em._gamma
        monkeypatch.setattr(em, "_gamma", lambda nz, h: gam(nz.real, h.real)
                            if np.iscomplexobj(nz) or np.iscomplexobj(h) else gam(nz, h))
    _, Phi2 = _propagate_phi(s, comp, imu, 25)
    lin, quad, x0 = _central(s, comp, imu, s_end, "pos")
    with pytest.raises(AssertionError):
        check_linear("pos", lin, quad, Phi2 @ x0)


def test_apply_correction_inverts_nav_error():
    s, comp = _nominal()
    dx = {k: np.array(v) * 3 for k, v in PERTURB.items()}
    s2, c2 = apply_correction(s, comp, dx)
    e = nav_error(s2, s)
    for k in ("pos", "vel", "att"):
        np.testing.assert_allclose(e[k], dx[k], rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(c2.bias_g - comp.bias_g, dx["gyro_bias"], atol=1e-18)
    np.testing.assert_allclose(c2.scale_a - comp.scale_a, dx["accel_scale"], atol=1e-18)
    with pytest.raises(ValueError, match="unknown blocks"):
        apply_correction(s, comp, {"position": np.zeros(3)})
    with pytest.raises(ValueError, match="'vel'"):
        apply_correction(s, comp, {"vel": np.zeros(2)})


def test_reset_jacobian_by_finite_differences():
    s, comp = _nominal()
    truth, _ = apply_correction(s, comp, {"pos": [3e-4, -2e-4, 10.0], "vel": [0.3, -0.2, 0.1],
                                          "att": [0.02, -0.03, 0.05]})
    dx = nav_error(truth, s)
    # feedback with an estimate that is off by e
    e = {"pos": np.array([1e-7, -2e-7, 0.2]), "vel": np.array([1e-3, 2e-3, -1e-3]),
         "att": np.array([1e-4, -2e-4, 1e-4])}
    est = {k: dx[k] - e[k] for k in dx}
    s_new, _ = apply_correction(s, comp, est)
    after = nav_error(truth, s_new)
    J = reset_jacobian(est)
    for k in ("pos", "vel", "att"):
        pred = J[k] @ e[k]
        np.testing.assert_allclose(after[k], pred, atol=1e-3 * np.abs(e[k]).max())
        # and identity alone is measurably worse for vel/att (the first-order terms matter)
    err_identity = np.abs(after["att"] - e["att"]).max()
    assert err_identity > 3 * np.abs(after["att"] - J["att"] @ e["att"]).max()


def test_noise_model_monte_carlo():
    """Attitude/velocity error spread from white IMU noise vs the covariance from F, G, Q."""
    rng = np.random.default_rng(7)
    s = NavState.from_lat_lon(0.0, 0.5, 0.1, roll=0.1, pitch=0.05, yaw=0.3)
    dt, n, runs = 0.01, 1000, 300
    from navlab.earth import OMEGA_IE, gravity_n_E

    w_B = s.R_EB.T @ np.array([0.0, 0.0, OMEGA_IE])
    f_B = -s.R_EB.T @ gravity_n_E(s.n_EB_E, s.z_EB)
    q_g, q_a = 1e-4, 1e-3  # rad/√s, m/s/√s (large, so noise dominates everything else)
    errs = np.empty((runs, 9))
    for r in range(runs):
        dth = w_B * dt + q_g * np.sqrt(dt) * rng.standard_normal((n, 3))
        dv = f_B * dt + q_a * np.sqrt(dt) * rng.standard_normal((n, 3))
        sol = integrate(s, None, dt, dth, dv, vertical_aid=s.z_EB, every=n)
        # truth is the static state; error = true − estimated
        e = nav_error(s, sol.final)
        errs[r] = np.concatenate([e["pos"], e["vel"], e["att"]])
    F = assemble(F_ins(s, f_B, w_B), ("pos", "vel", "att"))
    G = assemble(G_ins(s), ("pos", "vel", "att"), ("gyro_arw", "accel_vrw"))
    Q = assemble({(k, k): v for k, v in Q_ins(q_g, q_a).items()}, ("gyro_arw", "accel_vrw"))
    # Van Loan
    m = 9
    T = n * dt
    A = np.zeros((2 * m, 2 * m))
    A[:m, :m] = -F
    A[:m, m:] = G @ Q @ G.T
    A[m:, m:] = F.T
    B = expm(A * T)
    Phi = B[m:, m:].T
    P = Phi @ B[:m, m:]
    var = errs.var(axis=0)
    # horizontal velocity and attitude (vertical velocity is held): χ² bound for 300 runs
    for i in (3, 4, 6, 7, 8):
        assert var[i] / P[i, i] == pytest.approx(1.0, abs=4 * np.sqrt(2 / runs)), i


def test_blocks_and_bad_input():
    s, comp = _nominal()
    F = F_ins(s, [0, 0, -9.8], [0, 0, 1e-4], comp, gyro_bias_tau=100.0)
    np.testing.assert_allclose(F["gyro_bias", "gyro_bias"], -np.eye(3) / 100.0)
    assert all(b.shape == (3, 3) for b in F.values())
    M = assemble(F, ("pos", "vel", "att", "gyro_bias", "accel_bias"))
    assert M.shape == (15, 15)
    assert set(BLOCK_SIZES) >= {r for r, _ in F}
    with pytest.raises(ValueError, match="unknown block"):
        assemble(F, ("pos", "velocity"))
    with pytest.raises(ValueError, match="f_IB_B"):
        F_ins(s)
    with pytest.raises(ValueError, match="accel_bias_tau"):
        F_ins(s, [0, 0, -9.8], [0, 0, 0], accel_bias_tau=0.0)
    with pytest.raises(ValueError, match="gyro_arw"):
        Q_ins(-1.0, 0.0)
    # state-space PSD blocks equal the assembled G Q Gᵀ
    rows = ("pos", "vel", "att", "gyro_bias", "accel_bias")
    noises = ("gyro_arw", "accel_vrw", "gyro_bias_rw", "accel_bias_rw")
    Qs = Q_state(s, comp, gyro_arw=1e-4, accel_vrw=1e-3, gyro_bias_rw=1e-7, accel_bias_rw=1e-6)
    Gm = assemble(G_ins(s, comp), rows, noises)
    Qm = assemble({(k, k): v for k, v in Q_ins(1e-4, 1e-3, 1e-7, 1e-6).items()}, noises)
    np.testing.assert_allclose(assemble(Qs, rows), Gm @ Qm @ Gm.T, rtol=1e-14, atol=1e-30)
    # G for white noise equals the bias columns of F (noise enters like a bias)
    G = G_ins(s, comp)
    np.testing.assert_allclose(G["vel", "accel_vrw"], F["vel", "accel_bias"])
    np.testing.assert_allclose(G["att", "gyro_arw"], F["att", "gyro_bias"])
    assert np.allclose(zyx2R(0, 0, 0), np.eye(3))


def test_misalignment_ordering_matches_simulator():
    from navlab.ins.strapdown import MISALIGNMENT_INDEX
    from navlab.sim import errors

    assert MISALIGNMENT_INDEX == errors.MISALIGNMENT_INDEX
    a = np.arange(1.0, 7.0) * 1e-4
    np.testing.assert_array_equal(misalignment_from_angles(a), errors.misalignment_matrix(a))
    np.testing.assert_array_equal(misalignment_angles(errors.misalignment_matrix(a)), a)


def test_compensation_inverts_the_sensor_model_in_kernel_and_numpy():
    """raw = (I + S + M) true + b Δt (the simulator's model) → the compensation recovers the
    true increments; the compiled loop uses the same compensation (same navigation result as
    integrating the pre-compensated increments without compensation)."""
    from navlab.sim.errors import scale_misalignment_matrix

    s, comp = _nominal()
    t, dt, dth, dv = _imu(500, 0.01, s)
    A_g = scale_misalignment_matrix(comp.scale_g, misalignment_angles(comp.mis_g))
    A_a = scale_misalignment_matrix(comp.scale_a, misalignment_angles(comp.mis_a))
    raw_g = dth @ A_g.T + comp.bias_g * dt
    raw_a = dv @ A_a.T + comp.bias_a * dt
    dt_arr = np.full(len(t), dt)
    g, a = comp.compensate(dt_arr, raw_g, raw_a)
    np.testing.assert_allclose(g, dth, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a, dv, rtol=0, atol=1e-14)
    ref = integrate(s, t, dt, dth, dv)
    sol = integrate(s, t, dt, raw_g, raw_a, bias_g=comp.bias_g, bias_a=comp.bias_a,
                    scale_g=comp.scale_g, scale_a=comp.scale_a, mis_g=comp.mis_g,
                    mis_a=comp.mis_a)
    np.testing.assert_allclose(sol.v_EB_L, ref.v_EB_L, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.R_LB, ref.R_LB, rtol=0, atol=1e-12)
    # and without the misalignment the result differs measurably (the test can fail)
    off = integrate(s, t, dt, raw_g, raw_a, bias_g=comp.bias_g, bias_a=comp.bias_a,
                    scale_g=comp.scale_g, scale_a=comp.scale_a)
    assert np.abs(off.v_EB_L - ref.v_EB_L).max() > 1e-4


@pytest.mark.parametrize("block", ["gyro_misalignment", "accel_misalignment"])
def test_misalignment_columns_are_sharp(linearisation, block, monkeypatch):
    """The F check fails if the misalignment columns use the transposed element order."""
    import navlab.ins.error_model as em

    s, comp, imu, s_end, _ = linearisation
    monkeypatch.setattr(em, "_MI", em._MI[:, ::-1].copy())
    _, Phi2 = _propagate_phi(s, comp, imu, 25)
    lin, quad, x0 = _central(s, comp, imu, s_end, block)
    with pytest.raises(AssertionError):
        check_linear(block, lin, quad, Phi2 @ x0)


def test_misalignment_feedback_and_bad_input():
    s, comp = _nominal()
    d = np.array([1e-4, -2e-4, 3e-4, -4e-4, 5e-4, -6e-4])
    _, c2 = apply_correction(s, comp, {"gyro_misalignment": d, "accel_misalignment": -d})
    np.testing.assert_allclose(c2.mis_g - comp.mis_g, misalignment_from_angles(d), atol=1e-19)
    np.testing.assert_allclose(c2.mis_a - comp.mis_a, misalignment_from_angles(-d), atol=1e-19)
    J = reset_jacobian({"gyro_misalignment": d})
    assert "gyro_misalignment" not in J  # additive feedback: identity reset
    with pytest.raises(ValueError, match="'accel_misalignment' must be 6"):
        apply_correction(s, comp, {"accel_misalignment": np.zeros(3)})
    with pytest.raises(ValueError, match=r"mis_g.*zero diagonal"):
        Compensation(mis_g=np.eye(3) * 1e-3)
    with pytest.raises(ValueError, match=r"mis_a.*shape"):
        Compensation(mis_a=np.zeros(6))
    F = F_ins(s, [0, 0, -9.8], [0.1, 0, 0.2], comp, misalignment=True)
    assert F["att", "gyro_misalignment"].shape == (3, 6)
    assert F["vel", "accel_misalignment"].shape == (3, 6)
    # instantaneous columns: −R A⁻¹ e_i x_j for the pair (i, j)
    Ai = np.linalg.inv(comp.sensor_matrix("g"))
    w = np.array([0.1, 0, 0.2])
    np.testing.assert_allclose(F["att", "gyro_misalignment"][:, 1],
                               -s.R_LB @ Ai[:, 0] * w[2], rtol=1e-13)
    np.testing.assert_allclose(F["att", "gyro_bias"], -s.R_LB @ Ai, rtol=1e-13)
