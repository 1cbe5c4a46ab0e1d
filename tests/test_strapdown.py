"""Strapdown navigation equations against independent truth (navlab.ins.strapdown).

The truth generators here are independent of the INS: a trajectory is given in closed form in
ECEF (position, velocity, acceleration, R_EB, ω_EB_B); the IMU increments are the exact
integrals of ω_IB_B and f_IB_B over each interval by 8-point Gauss–Legendre quadrature
(error ~1e-16 for these smooth signals), and gravity is ``earth.gravity_n_E``.
"""

from __future__ import annotations

import numpy as np
import pytest

from navlab import nvector as nv
from navlab.earth import OMEGA_IE, WGS84, gravity_n_E, sphere
from navlab.ins import Compensation, NavState, integrate, propagate
from navlab.ins._kernels import gravity
from navlab.rotations import R2rotvec, quat2R, rotvec2R, skew
from navlab.sim import trajectory as sim_traj

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


# ------------------------------------------------------------------------------------------
# truth generators


class Trajectory:
    """Closed-form ECEF trajectory: callables of t (N,) → arrays with trailing axes."""

    def __init__(self, p, v, a, R_EB, w_EB_B, ellipsoid=WGS84, omega_ie=OMEGA_IE):
        self.p, self.v, self.a, self.R_EB, self.w_EB_B = p, v, a, R_EB, w_EB_B
        self.ell = ellipsoid
        self.omega_ie = omega_ie

    def n_z(self, t):
        p = self.p(t)
        if self.ell.f == 0.0:
            r = np.linalg.norm(p, axis=-1)
            return p / r[..., None], self.ell.a - r
        return nv.p_EB_E2n_EB_E(p, self.ell.a, self.ell.f)

    def rates(self, t):
        """ω_IB_B and f_IB_B at times t."""
        R_EB = self.R_EB(t)
        w_ie_E = np.array([0.0, 0.0, self.omega_ie])
        n, z = self.n_z(t)
        w = self.w_EB_B(t) + np.einsum("...ji,j->...i", R_EB, w_ie_E)
        f_E = self.a(t) + 2.0 * np.cross(w_ie_E, self.v(t)) - gravity_n_E(n, z)
        return w, np.einsum("...ji,...j->...i", R_EB, f_E)

    def imu(self, t_end, dt):
        """Exact increments over (t_end − dt, t_end]."""
        t_end = np.asarray(t_end, dtype=float)
        dt = np.broadcast_to(np.asarray(dt, dtype=float), t_end.shape)
        tq = t_end[:, None] - dt[:, None] * 0.5 * (1.0 - _GL_X[None, :])
        w, f = self.rates(tq.ravel())
        wq = (0.5 * dt[:, None] * _GL_W[None, :])[..., None]
        dtheta = np.sum(w.reshape(tq.shape + (3,)) * wq, axis=1)
        dv = np.sum(f.reshape(tq.shape + (3,)) * wq, axis=1)
        return dtheta, dv

    def state(self, t) -> NavState:
        n, z = self.n_z(np.array([t]))
        return NavState.from_n_E(t, n[0], z[0], v_EB_E=self.v(np.array([t]))[0],
                                 R_EB=self.R_EB(np.array([t]))[0])


def static(lat, lon, height, R_NB=np.eye(3), ell=WGS84):
    n0 = nv.lat_lon2n_E(lat, lon)
    p0 = nv.n_EB_E2p_EB_E(n0, -height, a=ell.a, f=ell.f)
    R_EB0 = nv.n_E2R_EN(n0) @ R_NB
    z3 = lambda t: np.zeros(np.shape(t) + (3,))  # noqa: E731
    return Trajectory(lambda t: np.broadcast_to(p0, np.shape(t) + (3,)), z3, z3,
                      lambda t: np.broadcast_to(R_EB0, np.shape(t) + (3, 3)), z3, ell)


def great_circle(n_c, d_c, t_c, speed, height, radius=6371e3):
    """Constant speed and height along the great circle through n_c (direction d_c) at t_c.

    Sphere of ``radius``; B: x along the velocity, z down, so ``ω_EB_B = [0, −ω, 0]``.
    """
    n_c, d_c = nv.unit(n_c), nv.unit(d_c)
    r = radius + height
    w = speed / r

    def n(t):
        s = w * (np.asarray(t) - t_c)
        return np.cos(s)[..., None] * n_c + np.sin(s)[..., None] * d_c

    def d(t):
        s = w * (np.asarray(t) - t_c)
        return -np.sin(s)[..., None] * n_c + np.cos(s)[..., None] * d_c

    def R_EB(t):
        x, zz = d(t), -n(t)
        return np.stack([x, np.cross(zz, x), zz], axis=-1)

    return Trajectory(lambda t: r * n(t), lambda t: speed * d(t), lambda t: -r * w * w * n(t),
                      R_EB, lambda t: np.broadcast_to([0.0, -w, 0.0], np.shape(t) + (3,)),
                      sphere(radius))


def cone_quat(t, alpha, Om):
    """Classic coning: rotation α about an axis rotating at Ω in the y–z plane."""
    t = np.asarray(t, dtype=float)
    c, s = np.cos(alpha / 2), np.sin(alpha / 2)
    return np.stack([np.full_like(t, c), 0 * t, s * np.cos(Om * t), s * np.sin(Om * t)], -1)


def cone_rate(t, alpha, Om):
    """ω of the coning motion (body axes), from ω = 2 q* ⊗ q̇ (derived in closed form)."""
    t = np.asarray(t, dtype=float)
    return np.stack([np.full_like(t, -2 * np.sin(alpha / 2) ** 2 * Om),
                     -np.sin(alpha) * Om * np.sin(Om * t), np.sin(alpha) * Om * np.cos(Om * t)], -1)


def coning_trajectory(alpha, Om, lat=np.deg2rad(45.0)):
    base = static(lat, 0.2, 50.0)
    R0 = base.R_EB(np.array([0.0]))[0]
    return Trajectory(base.p, base.v, base.a, lambda t: R0 @ quat2R(cone_quat(t, alpha, Om)),
                      lambda t: cone_rate(t, alpha, Om))


def sculling_trajectory(A, D, Om, lat=np.deg2rad(45.0)):
    """Roll oscillation A·sin(Ωt) in phase with an east displacement D·sin(Ωt)."""
    n0 = nv.lat_lon2n_E(lat, 0.2)
    p0 = nv.n_EB_E2p_EB_E(n0, -50.0)
    R_EN = nv.n_E2R_EN(n0)
    e = R_EN[:, 1]
    from navlab.rotations import rot_x

    def col(x):
        return np.asarray(x)[..., None]

    return Trajectory(
        lambda t: p0 + D * col(np.sin(Om * t)) * e,
        lambda t: D * Om * col(np.cos(Om * t)) * e,
        lambda t: -D * Om * Om * col(np.sin(Om * t)) * e,
        lambda t: R_EN @ rot_x(A * np.sin(Om * np.asarray(t))),
        lambda t: np.stack([A * Om * np.cos(Om * t), 0 * t, 0 * t], -1),
    )


def run(traj, t, dt, t0=0.0, **kw):
    dtheta, dv = traj.imu(t, dt)
    return integrate(traj.state(t0), t, dt, dtheta, dv, **kw)


def att_err(sol, traj):
    """Attitude error angle [rad] of R_EB per output sample."""
    R = np.swapaxes(traj.R_EB(sol.t), -1, -2) @ sol.R_EB
    return np.linalg.norm(R2rotvec(R), axis=-1)


def pos_err(sol, traj):
    ell = traj.ell
    p = nv.n_EB_E2p_EB_E(sol.n_EB_E, sol.z_EB, a=ell.a, f=ell.f)
    return np.linalg.norm(p - traj.p(sol.t), axis=-1)


# ------------------------------------------------------------------------------------------
# the truth generators themselves


def test_cone_rate_matches_quaternion_derivative():
    t = np.linspace(0, 1, 7)
    alpha, Om = 0.3, 5.0
    h = 1e-6
    R = quat2R(cone_quat(t, alpha, Om))
    Rp = quat2R(cone_quat(t + h, alpha, Om))
    Rm = quat2R(cone_quat(t - h, alpha, Om))
    w_fd = np.stack([np.array([m[2, 1], m[0, 2], m[1, 0]]) for m in
                     np.swapaxes(R, -1, -2) @ (Rp - Rm) / (2 * h)])
    np.testing.assert_allclose(w_fd, cone_rate(t, alpha, Om), atol=1e-8)


def test_quadrature_matches_closed_form_coning_increment():
    alpha, Om = 0.1, 7.0
    traj = coning_trajectory(alpha, Om)
    traj.omega_ie = 0.0
    t = np.arange(1, 11) * 0.01
    dtheta, _ = traj.imu(t, 0.01)
    t1 = t - 0.01
    exact = np.stack([np.full(10, -2 * np.sin(alpha / 2) ** 2 * Om * 0.01),
                      np.sin(alpha) * (np.cos(Om * t) - np.cos(Om * t1)),
                      np.sin(alpha) * (np.sin(Om * t) - np.sin(Om * t1))], -1)
    np.testing.assert_allclose(dtheta, exact, atol=1e-16, rtol=1e-13)


def test_great_circle_truth_is_consistent():
    traj = great_circle([0, 0, 1], [1, 0, 0], 10.0, 200.0, 1000.0)
    t = np.array([3.0])
    h = 1e-3
    R = traj.R_EB(t)[0]
    W = R.T @ (traj.R_EB(t + h)[0] - traj.R_EB(t - h)[0]) / (2 * h)
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], traj.w_EB_B(t)[0], atol=1e-12)
    np.testing.assert_allclose((traj.p(t + h) - traj.p(t - h)) / (2 * h), traj.v(t), atol=1e-5)


def test_kernel_gravity_equals_earth_model():
    from navlab.earth import normal_gravity

    for lat in np.linspace(-1.5, 1.5, 7):
        for h in (-500.0, 0.0, 3000.0):
            assert gravity(np.sin(lat), h) == pytest.approx(normal_gravity(lat, h), abs=2e-15)


# ------------------------------------------------------------------------------------------
# error-free data reproduces the truth


def test_static_60deg_stays_put_for_an_hour():
    traj = static(np.deg2rad(60.0), 0.3, 100.0, R_NB=rotvec2R([0.1, -0.2, 0.4]))
    t = np.arange(1, 360_001) * 0.01
    sol = run(traj, t, 0.01, every=6000)
    assert pos_err(sol, traj).max() < 1e-6  # m, over 1 h, no vertical aiding
    assert np.abs(sol.v_EB_L).max() < 1e-9
    assert att_err(sol, traj).max() < 1e-12


@pytest.mark.parametrize(
    "n_c, d_c",
    [
        # exactly over the North Pole (along meridians 170° / −10°)
        ([0.0, 0.0, 1.0], [np.cos(np.deg2rad(170)), np.sin(np.deg2rad(170)), 0.0]),
        # 50 m from the pole on the 180° side: crosses ±180° and sweeps 90°E → 90°W
        ([-np.sin(50 / 6371e3), 0.0, np.cos(50 / 6371e3)], [0.0, -1.0, 0.0]),
    ],
)
def test_great_circle_over_the_pole_one_hour(n_c, d_c):
    traj = great_circle(n_c, d_c, 1800.0, 200.0, 1000.0)
    t = np.arange(1, 360_001) * 0.01
    sol = run(traj, t, 0.01, ellipsoid=traj.ell, every=500)
    lon = sol.lon
    if n_c[0] < 0:  # crossed ±180° eastwards: longitude wraps from +π to −π
        assert np.any(np.diff(lon) < -np.pi) and np.abs(lon).max() > np.pi - 1e-3
    assert sol.lat.max() > np.pi / 2 - 1e-5
    assert pos_err(sol, traj).max() < 0.01  # m after 1 h (720 km)
    assert att_err(sol, traj).max() < 1e-8


def test_varying_dt_great_circle_and_chunks():
    traj = great_circle([0, 0, 1], [0, 1, 0], 300.0, 200.0, 1000.0)
    rng = np.random.default_rng(1)
    dt = rng.uniform(0.005, 0.015, 60_000)
    t = np.cumsum(dt)
    sol = run(traj, t, dt, ellipsoid=traj.ell, every=100)
    assert pos_err(sol, traj).max() < 1e-3
    assert att_err(sol, traj).max() < 1e-9
    # the same data in chunks through propagate() gives the same result (coning memory kept)
    dtheta, dv = traj.imu(t, dt)
    s = traj.state(0.0)
    for i in range(0, len(t), 7_001):
        s, acc = propagate(s, (t[i:i + 7001], dt[i:i + 7001], dtheta[i:i + 7001],
                               dv[i:i + 7001]), Compensation(), ellipsoid=traj.ell)
        assert acc.T == pytest.approx(dt[i:i + 7001].sum(), rel=1e-12)
    np.testing.assert_allclose(s.R_EL, sol.final.R_EL, atol=1e-14)
    np.testing.assert_allclose(s.v_EB_L, sol.final.v_EB_L, atol=1e-10)


# ------------------------------------------------------------------------------------------
# coning and sculling


def test_coning_correction():
    alpha, Om, dt = np.deg2rad(1.0), 2 * np.pi * 5.0, 0.01
    traj = coning_trajectory(alpha, Om)
    t = np.arange(1, 6001) * dt  # 60 s
    e_with = att_err(run(traj, t, dt, every=100), traj)
    e_without = att_err(run(traj, t, dt, every=100, coning=False), traj)
    # classic uncorrected coning drift Ω·α²/2·(1 − sin(ΩΔt)/(ΩΔt)) (small α)
    x = Om * dt
    drift = 0.5 * Om * np.sin(alpha) ** 2 * (1 - np.sin(x) / x)
    assert e_without[-1] == pytest.approx(drift * 60.0, rel=0.02)
    # two-sample algorithm: residual drift of order (ΩΔt)² · uncorrected
    assert e_with.max() < 0.02 * e_without[-1]
    # varying dt: the general coefficient T²/(6 T_p (T_p + T)) keeps the correction effective;
    # alternating 4/16 ms intervals: ≈ 1.5 % residual (with Savage's fixed 1/12: ≈ 70 %)
    random_dt = np.random.default_rng(2).uniform(0.008, 0.012, 6000)
    for dts in (random_dt, np.tile([0.004, 0.016], 3000)):
        ts = np.cumsum(dts)
        e_var = att_err(run(traj, ts, dts, every=100), traj)
        e_var0 = att_err(run(traj, ts, dts, every=100, coning=False), traj)
        assert e_var.max() < 0.03 * e_var0[-1]


def test_sculling_correction():
    A, D, Om, dt = np.deg2rad(1.0), 0.5, 2 * np.pi * 5.0, 0.01
    traj = sculling_trajectory(A, D, Om)
    t = np.arange(1, 3001) * dt  # 30 s

    def verr(sol):
        return np.linalg.norm(sol.v_EB_E - traj.v(sol.t), axis=-1)

    e_with = verr(run(traj, t, dt, every=50))
    e_without = verr(run(traj, t, dt, every=50, sculling=False))
    # the in-phase roll and sway rectify into a vertical velocity error ≈ 2 m/s in 30 s
    # without the correction; the two-sample correction removes ≈ 98 % of it
    assert e_without[-1] > 1.0
    assert e_with.max() < 0.025 * e_without[-1]
    # alternating 4/16 ms intervals (general coefficient): ≈ 1.5 %
    dts = np.tile([0.004, 0.016], 1500)
    ts = np.cumsum(dts)
    e_alt = verr(run(traj, ts, dts, every=50))
    e_alt0 = verr(run(traj, ts, dts, every=50, sculling=False))
    assert e_alt.max() < 0.025 * e_alt0[-1]


# ------------------------------------------------------------------------------------------
# error propagation: Schuler oscillation and gyro-bias growth (closed form)


def _equator_static():
    return static(0.0, 0.5, 0.0)


def test_schuler_period_of_initial_velocity_error():
    traj = _equator_static()
    dt = 0.1
    t = np.arange(1, 72_001) * dt  # 2 h
    dtheta, dv = traj.imu(t, dt)
    s0 = traj.state(0.0)
    dv0 = 0.1
    s0.v_EB_L = s0.v_EB_L + np.array([dv0, 0, 0])  # north (L = N at the equator, wa = 0)
    sol = integrate(s0, t, dt, dtheta, dv, vertical_aid=0.0)
    vn = sol.v_EB_N[:, 0]
    # zero crossings of the north velocity error
    i = np.nonzero(np.diff(np.sign(vn)) != 0)[0]
    tc = t[i] - vn[i] * dt / (vn[i + 1] - vn[i])
    period = 2 * (tc[2] - tc[0]) / 2
    M = WGS84.meridian_radius(0.0)
    expected = 2 * np.pi * np.sqrt(M / gravity(0.0, 0.0))
    assert period == pytest.approx(expected, abs=1.0)  # s (linear-interpolated crossings)
    assert 84.0 * 60 < period < 84.6 * 60
    # closed-form single channel: δp_N = δv0/ω_s · sin(ω_s t)
    ws = 2 * np.pi / expected
    d = nv.delta(traj.n_z(np.array([0.0]))[0][0], sol.n_EB_E).p_AB_N[:, 0]
    np.testing.assert_allclose(d, dv0 / ws * np.sin(ws * t), atol=2e-3 * dv0 / ws)


def test_gyro_bias_position_error_growth():
    traj = _equator_static()
    dt = 0.1
    t = np.arange(1, 36_001) * dt  # 1 h
    dtheta, dv = traj.imu(t, dt)
    b = np.deg2rad(1.0) / 3600.0  # 1 °/h about the east (body y) axis
    dtheta = dtheta + np.array([0.0, b * dt, 0.0])
    sol = integrate(traj.state(0.0), t, dt, dtheta, dv, vertical_aid=0.0)
    # north error, true − estimated (the error-state convention of navlab.ins.error_model)
    d = -nv.delta(traj.n_z(np.array([0.0]))[0][0], sol.n_EB_E).p_AB_N[:, 0]
    M = WGS84.meridian_radius(0.0)
    g = gravity(0.0, 0.0)
    ws2 = g / M
    ws = np.sqrt(ws2)
    W = OMEGA_IE
    # closed form with the Earth-rate coupling of the ECEF attitude error (ψ_E = −b sin(Ωt)/Ω)
    exact = g * b / (W * (ws2 - W * W)) * (np.sin(W * t) - W / ws * np.sin(ws * t))
    np.testing.assert_allclose(d, exact, atol=2e-3 * np.abs(exact).max())
    # textbook single channel R·b·(t − sin(ω_s t)/ω_s): ≈ 135 km after 1 h, within (Ωt)²/6
    single = M * b * (t - np.sin(ws * t) / ws)
    assert d[-1] == pytest.approx(single[-1], rel=0.02)
    assert 100e3 < d[-1] < 150e3


# ------------------------------------------------------------------------------------------
# API and bad input


def test_compensation_removes_bias_and_scale():
    traj = coning_trajectory(np.deg2rad(0.5), 3.0)
    t = np.arange(1, 2001) * 0.01
    dtheta, dv = traj.imu(t, 0.01)
    bg, ba = np.array([1e-4, -2e-4, 3e-4]), np.array([0.01, -0.02, 0.03])
    sg, sa = np.array([1e-3, -2e-3, 5e-4]), np.array([-1e-3, 2e-3, 1e-3])
    meas_th = (1 + sg) * dtheta + bg * 0.01
    meas_v = (1 + sa) * dv + ba * 0.01
    s0 = traj.state(0.0)
    ref = integrate(s0, t, 0.01, dtheta, dv)
    sol = integrate(s0, t, 0.01, meas_th, meas_v, bias_g=bg, bias_a=ba, scale_g=sg, scale_a=sa)
    np.testing.assert_allclose(sol.final.v_EB_L, ref.final.v_EB_L, atol=1e-11)
    np.testing.assert_allclose(sol.final.R_LB, ref.final.R_LB, atol=1e-13)


def test_navstate_conversions_roundtrip():
    s = NavState.from_lat_lon(5.0, 0.3, -2.0, 120.0, v_EB_N=[1, 2, 3], roll=0.1, pitch=0.2,
                              yaw=-2.5, wander_azimuth=0.7)
    assert s.lat == pytest.approx(0.3) and s.lon == pytest.approx(-2.0)
    assert s.height == pytest.approx(120.0) and s.wander_azimuth == pytest.approx(0.7)
    np.testing.assert_allclose(s.v_EB_N, [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(s.roll_pitch_yaw, [0.1, 0.2, -2.5], atol=1e-12)
    np.testing.assert_allclose(s.R_EL @ skew([0, 0, 1]) @ s.R_EL.T @ s.n_EB_E,
                               np.zeros(3) + np.cross(-s.R_EL[:, 2], s.n_EB_E), atol=1e-15)


def test_bad_input_names_field_and_row():
    s = NavState.from_lat_lon(0.0, 0.1, 0.2)
    dth = np.zeros((5, 3))
    with pytest.raises(ValueError, match="dv"):
        integrate(s, None, 0.01, dth, np.zeros((4, 3)))
    bad = dth.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"dtheta.*row 3"):
        integrate(s, None, 0.01, bad, dth)
    with pytest.raises(ValueError, match=r"dt.*row 2"):
        integrate(s, None, [0.01, 0.01, 0.0, 0.01, 0.01], dth, dth)
    t = np.array([0.01, 0.02, 0.05, 0.06, 0.07])  # gap before row 2
    with pytest.raises(ValueError, match="row 2"):
        integrate(s, t, 0.01, dth, dth)
    with pytest.raises(ValueError, match="R_LB"):
        NavState(0.0, np.eye(3), 0.0, np.zeros(3), 2 * np.eye(3))


# ------------------------------------------------------------------------------------------
# the project's trajectory simulator (independent implementation: RK4 of the kinematics)


def _sim_run(tr, dt):
    t = np.arange(0.0, tr.duration + 1e-9, dt)
    truth, imu = tr.simulate(t)
    s0 = NavState.from_truth(truth, 0)
    sol = integrate(s0, t[1:], imu.dt, imu.dtheta_IB_B, imu.dv_IB_B)
    d = nv.delta(truth.n_EB_E[1:], sol.n_EB_E, truth.z_EB[1:], sol.z_EB).distance
    dv_ = np.linalg.norm(sol.v_EB_E - truth.v_EB_E[1:], axis=-1)
    da = np.linalg.norm(R2rotvec(np.swapaxes(truth.R_EB[1:], -1, -2) @ sol.R_EB), axis=-1)
    return d.max(), dv_.max(), da.max()


def test_simulator_output_reproduces_truth_segments():
    init = sim_traj.InitialState(np.deg2rad(63.4), np.deg2rad(10.4), -50.0, 0.05, 0.02, 1.0,
                                 v_EB_B=(2.0, 0, 0), wander_azimuth=0.3)
    segs = [sim_traj.Segment(60.0), sim_traj.Segment(60.0, omega_LB_B=(0, 0, 0.02),
                                                     dv_EB_B_dt=(0.02, 0, 0.001)),
            sim_traj.Segment(60.0, omega_LB_B=(0.01, -0.01, 0.01)), sim_traj.Segment(120.0)]
    dp, dv_, da = _sim_run(sim_traj.Trajectory(init, segs), 0.01)
    # step changes of ω at segment boundaries: the previous-interval sculling term makes a
    # one-sample error ≈ T²|Δω||f|/12 ≈ 1e-6 m/s there, and a jump inside an interval an
    # attitude error up to ½T²|ω₁ × ω₂| ≈ 1e-8 rad (physical IMU rates are continuous)
    assert dp < 1e-3 and dv_ < 1e-5 and da < 1e-8


def test_simulator_output_smooth_manoeuvre_near_pole_converges():
    def w(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.05 * np.sin(0.5 * t), 0.03 * np.sin(0.3 * t), 0.02 * np.cos(0.1 * t)],
                        -1)

    def acc(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.1 * np.sin(0.05 * t), 0.0 * t, 0.01 * np.cos(0.2 * t)], -1)

    init = sim_traj.InitialState(np.deg2rad(89.99), np.deg2rad(179.9), -50.0, 0.05, 0.02, 1.0,
                                 v_EB_B=(20.0, 0, 0), wander_azimuth=0.3)
    tr = sim_traj.Trajectory(init, [sim_traj.Segment(100.0, omega_LB_B=w, dv_EB_B_dt=acc)])
    dp1, dv1, da1 = _sim_run(tr, 0.01)
    _, dv2, _ = _sim_run(tr, 0.02)
    assert dp1 < 1e-5 and dv1 < 1e-7 and da1 < 1e-10
    assert dv2 / dv1 > 4.0  # at least second order in the sample interval


def test_vertical_aid_callable_and_decimated_output():
    traj = great_circle([0, 0, 1], [0, 1, 0], 30.0, 100.0, 500.0)
    t = np.arange(1, 1001) * 0.01
    dtheta, dv = traj.imu(t, 0.01)
    s0 = traj.state(0.0)
    sol = integrate(s0, t, 0.01, dtheta, dv, ellipsoid=traj.ell, every=7,
                    vertical_aid=lambda tt: -500.0 - 0.1 * tt)
    np.testing.assert_allclose(sol.t, t[6::7][: len(sol)])
    assert len(sol) == 1000 // 7
    np.testing.assert_allclose(sol.z_EB, -500.0 - 0.1 * sol.t, atol=1e-12)
    np.testing.assert_allclose(sol.v_EB_L[1:, 2], -0.1, atol=1e-9)
    st = sol.state(3)
    assert st.t == sol.t[3] and st.z_EB == sol.z_EB[3]
