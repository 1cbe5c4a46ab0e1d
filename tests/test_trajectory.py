"""Trajectory simulator: kinematic consistency, closed forms, global regularity, exact increments.

References are independent of the simulator: finite differences of its own outputs, Clairaut's
relation for geodesics on a surface of revolution, closed-form meridian/equator lengths,
``navlab.earth`` gravity, ``navlab.nvector`` positions and Gauss–Legendre quadrature.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from navlab import earth
from navlab import nvector as nv
from navlab.rotations import R2rotvec, rot_z, unskew, zyx2R
from navlab.sim import InitialState, Segment, Trajectory
from navlab.sim._kernels import normal_gravity_scalar

W84 = earth.WGS84
D = np.deg2rad


def _manoeuvre() -> Trajectory:
    """A smooth 3-D manoeuvre (roll, pitch and yaw rates, acceleration) plus constant pieces."""

    def omega(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.2 * np.sin(0.7 * t), 0.05 * np.cos(0.3 * t), 0.1 + 0.05 * np.sin(t)],
                        axis=-1)

    def dv(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.5 * np.cos(0.2 * t), 0.3 * np.sin(0.5 * t), -0.2 * np.sin(0.4 * t)],
                        axis=-1)

    init = InitialState(D(59.9), D(10.7), 300.0, D(5), D(-3), D(120), v_EB_B=(60.0, 2.0, -1.0))
    return Trajectory(init, [Segment(20.0, omega, dv), Segment(10.0, (0.01, -0.02, 0.03),
                                                                (0.1, 0.0, 0.2)),
                             Segment(20.0, omega, dv)])


# ----------------------------------------------------------------------------------------------
# gravity twin and basic behaviour


def test_compiled_normal_gravity_matches_earth_module():
    lat = np.linspace(-np.pi / 2, np.pi / 2, 37)
    for h in (-500.0, 0.0, 1234.5, 15000.0):
        ref = earth.normal_gravity(lat, h)
        got = np.array([normal_gravity_scalar(np.sin(x) ** 2, h) for x in lat])
        np.testing.assert_allclose(got, ref, rtol=1e-15, atol=0)


@pytest.mark.parametrize("lat_deg", [0.0, 45.0, -63.0, 90.0, -90.0])
def test_static_vehicle_measures_minus_gravity_and_earth_rate(lat_deg):
    init = InitialState(D(lat_deg), D(-170.0), 250.0, D(10), D(-20), D(200))
    traj = Trajectory(init, [Segment(100.0)])
    tr = traj.truth(np.array([0.0, 37.3, 100.0]))
    g_N = np.array([0.0, 0.0, earth.normal_gravity(D(lat_deg), 250.0)])
    f_expect = np.einsum("nji,j->ni", tr.R_NB, -g_N)  # R_BN (−g_N)
    np.testing.assert_allclose(tr.f_IB_B, f_expect, atol=1e-12)
    w_expect = np.einsum("nji,j->ni", tr.R_EB, [0.0, 0.0, earth.OMEGA_IE])
    np.testing.assert_allclose(tr.omega_IB_B, w_expect, atol=1e-18)
    np.testing.assert_allclose(tr.omega_EB_B, 0.0, atol=1e-18)
    np.testing.assert_allclose(tr.v_EB_E, 0.0, atol=0)
    np.testing.assert_allclose(tr.p_EB_E, np.broadcast_to(tr.p_EB_E[0], (3, 3)), atol=1e-9)
    np.testing.assert_allclose(tr.R_NB[0], zyx2R(D(200), D(-20), D(10)), atol=1e-15)


def test_truth_accepts_any_order_and_duplicates_and_t0():
    traj = _manoeuvre()
    shifted = Trajectory(traj.initial, traj.segments, t0=1000.0)
    t = np.array([12.5, 3.0, 40.0, 3.0, 0.0, 50.0])
    a = traj.truth(t)
    b = traj.truth(np.sort(np.unique(t)))
    c = shifted.truth(t + 1000.0)
    for k, v in a.as_dict().items():
        ref = b.as_dict()[k][np.searchsorted(np.unique(t), t)]
        np.testing.assert_allclose(v, ref, rtol=0, atol=1e-9 if k == "p_EB_E" else 1e-12,
                                   err_msg=k)
        if k != "t":
            np.testing.assert_allclose(c.as_dict()[k], v, rtol=0, atol=1e-9, err_msg=k)
    assert a.t.tolist() == t.tolist()
    assert len(a) == 6 and set(a.as_dict()) >= {"R_EB", "f_IB_B", "wander_azimuth"}


def test_bad_input_is_rejected_with_clear_errors():
    with pytest.raises(ValueError, match="duration"):
        Segment(0.0)
    with pytest.raises(ValueError, match="omega_LB_B"):
        Segment(1.0, omega_LB_B=(1.0, 2.0))
    with pytest.raises(ValueError, match="lat"):
        InitialState(60.0, 10.0)  # degrees by mistake
    with pytest.raises(ValueError, match="v_EB_B"):
        InitialState(0.1, 0.2, v_EB_B=(1.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="at least one Segment"):
        Trajectory(InitialState(0.1, 0.2), [])
    with pytest.raises(TypeError, match=r"segments\[1\]"):
        Trajectory(InitialState(0.1, 0.2), [Segment(1.0), (0, 0, 0)])
    traj = Trajectory(InitialState(0.1, 0.2), [Segment(10.0)])
    with pytest.raises(ValueError, match=r"t\[2\] = 11.0 is outside"):
        traj.truth([0.0, 1.0, 11.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        traj.imu_increments([0.0, 2.0, 2.0, 3.0])
    bad = Trajectory(InitialState(0.1, 0.2), [Segment(10.0, lambda t: (0.0, 0.0))])
    with pytest.raises(ValueError, match="omega_LB_B"):
        bad.truth([0.0, 5.0])
    nan = Trajectory(InitialState(0.1, 0.2), [Segment(10.0, dv_EB_B_dt=lambda t: (0, 0, np.inf))])
    with pytest.raises(ValueError, match=r"dv_EB_B_dt.*finite"):
        nan.truth([0.0, 5.0])


def test_scalar_only_callables_give_the_same_result_as_vectorised():
    def vec(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.1 * np.sin(t), 0.0 * t, 0.05 + 0.0 * t], axis=-1)

    def scalar(t):
        return np.array([0.1 * np.sin(t), 0.0, 0.05])  # fails on arrays → per-node calls

    init = InitialState(D(10), D(20), 0.0, v_EB_B=(30.0, 0.0, 0.0))
    t = np.linspace(0.0, 5.0, 11)
    a = Trajectory(init, [Segment(5.0, vec)]).truth(t)
    b = Trajectory(init, [Segment(5.0, scalar)]).truth(t)
    np.testing.assert_allclose(a.R_EB, b.R_EB, atol=1e-15)
    np.testing.assert_allclose(a.p_EB_E, b.p_EB_E, atol=1e-9)


# ----------------------------------------------------------------------------------------------
# kinematic consistency by finite differences


def _d1(f, t, dt):
    """4th-order central difference of samples f(t + k dt), k = −2..2 (stacked on axis 0)."""
    return (f[0] - 8 * f[1] + 8 * f[3] - f[4]) / (12 * dt)


def test_finite_differences_reproduce_velocities_and_rates():
    traj = _manoeuvre()
    tc = np.array([3.3, 11.1, 24.0, 33.7, 45.2])  # away from the segment boundaries 20 and 30
    dt = 0.01
    ts = (tc[None, :] + dt * np.arange(-2, 3)[:, None]).ravel()
    tr = traj.truth(ts)
    m = tc.size

    def S(x):
        return x.reshape((5, m) + x.shape[1:])

    mid = slice(2 * m, 3 * m)
    # truncation: dt⁴/30·|x⁽⁵⁾| with the manoeuvre's rates ≲ 1 rad/s, speeds ~60 m/s,
    # accelerations ~10 m/s²: ≲ 3e-10·(60·1⁴) m/s; round-off 1.5·eps·|p|/dt ≈ 1.5e-7 m/s.
    v_fd = _d1(S(tr.p_EB_E), None, dt)
    np.testing.assert_allclose(v_fd, tr.v_EB_E[mid], atol=5e-7)
    a_fd = _d1(S(tr.v_EB_E), None, dt)
    np.testing.assert_allclose(a_fd, tr.a_EB_E[mid], atol=1e-8)
    zdot = _d1(S(tr.z_EB), None, dt)
    np.testing.assert_allclose(zdot, tr.v_EB_N[mid, 2], atol=5e-8)
    # attitude: S(ω_EB_B) = R_BE dR_EB/dt ; S(ω_IB_B) = R_BI dR_IB/dt with R_IE = Rz(ω_ie t)
    R_BE = np.swapaxes(tr.R_EB[mid], -1, -2)
    w_EB = unskew(R_BE @ _d1(S(tr.R_EB), None, dt))
    np.testing.assert_allclose(w_EB, tr.omega_EB_B[mid], atol=1e-11)
    R_IB = rot_z(earth.OMEGA_IE * ts) @ tr.R_EB
    w_IB = unskew(np.swapaxes(R_IB[mid], -1, -2) @ _d1(S(R_IB), None, dt))
    np.testing.assert_allclose(w_IB, tr.omega_IB_B[mid], atol=1e-11)
    # ω_LB_B equals the input; ω_EL_L has no vertical component (wander azimuth)
    w_LB = unskew(np.swapaxes(tr.R_LB[mid], -1, -2) @ _d1(S(tr.R_LB), None, dt))
    np.testing.assert_allclose(w_LB, traj._inputs_at(tc)[:, 0:3], atol=1e-11)
    w_EL = unskew(np.swapaxes(tr.R_EL[mid], -1, -2) @ _d1(S(tr.R_EL), None, dt))
    np.testing.assert_allclose(w_EL[:, 2], 0.0, atol=1e-14)
    assert np.all(np.abs(w_EL[:, :2]).max(axis=1) > 1e-7)  # but it does rotate horizontally
    # body-frame velocity rate equals the input: d/dt v_EB_B
    dvB = _d1(S(tr.v_EB_B), None, dt)
    np.testing.assert_allclose(dvB, traj._inputs_at(tc)[:, 3:6], atol=1e-9)
    # specific force from the definition with navlab.earth gravity
    g_E = earth.gravity_n_E(tr.n_EB_E[mid], tr.z_EB[mid])
    cor = 2 * np.cross([0.0, 0.0, earth.OMEGA_IE], tr.v_EB_E[mid])
    f_E = a_fd + cor - g_E
    np.testing.assert_allclose(np.einsum("nji,nj->ni", tr.R_EB[mid], f_E), tr.f_IB_B[mid],
                               atol=1e-8)
    # the other outputs are consistent with the primary ones
    np.testing.assert_allclose(tr.p_EB_E, nv.n_EB_E2p_EB_E(tr.n_EB_E, tr.z_EB), atol=0)
    np.testing.assert_allclose(tr.R_EB, tr.R_EL @ tr.R_LB, atol=1e-15)
    np.testing.assert_allclose(tr.R_EL, nv.n_E_and_wa2R_EL(tr.n_EB_E, tr.wander_azimuth),
                               atol=1e-14)
    np.testing.assert_allclose(nv.n_E2R_EN(tr.n_EB_E) @ tr.R_NB, tr.R_EB, atol=1e-15)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", tr.R_EB, tr.v_EB_B), tr.v_EB_E,
                               atol=1e-12)
    eye = np.broadcast_to(np.eye(3), tr.R_EB.shape)
    np.testing.assert_allclose(np.swapaxes(tr.R_EB, -1, -2) @ tr.R_EB, eye, atol=1e-15)


def test_integration_converges_with_step_size():
    """Halving the internal step changes the result by far less than the tolerances used."""
    traj = _manoeuvre()
    fine = Trajectory(traj.initial, traj.segments, max_step=0.0025)
    t = np.array([0.0, 17.0, 50.0])
    a, b = traj.truth(t), fine.truth(t)
    np.testing.assert_allclose(a.p_EB_E, b.p_EB_E, atol=1e-8)
    # RK4 truncation ~ (|ω| h)⁵/120 per step over 5000 steps: ~1e-11 rad
    assert np.abs(R2rotvec(np.swapaxes(a.R_EB, -1, -2) @ b.R_EB)).max() < 1e-11


# ----------------------------------------------------------------------------------------------
# zero input: level flight around the Earth, over the pole and across ±180°


def _around(lat, lon, yaw, height, speed, duration, step=0.5):
    init = InitialState(lat, lon, height, 0.0, 0.0, yaw, v_EB_B=(speed, 0.0, 0.0))
    traj = Trajectory(init, [Segment(duration / 2), Segment(duration / 2)], max_step=step)
    t = np.linspace(0.0, duration, 4001)
    return traj, traj.truth(t)


def _check_level_and_continuous(tr, speed, height, dt, level=True):
    np.testing.assert_allclose(tr.height, height, atol=1e-6)
    np.testing.assert_allclose(tr.R_LB, np.broadcast_to(tr.R_LB[0], tr.R_LB.shape), atol=1e-15)
    if level:  # body z stays down
        np.testing.assert_allclose(tr.R_NB[:, 2, :], np.broadcast_to([0, 0, 1], (len(tr), 3)),
                                   atol=1e-12)
    np.testing.assert_allclose(tr.v_EB_N[:, 2], 0.0, atol=1e-9)
    step = np.linalg.norm(np.diff(tr.p_EB_E, axis=0), axis=1)
    assert step.max() < speed * dt * (1 + 1e-6)  # continuous: no jumps at poles or ±180°
    np.testing.assert_allclose(np.linalg.norm(tr.v_EB_E, axis=1), speed, rtol=1e-12)


def test_level_flight_along_the_meridian_over_both_poles_closes_after_one_meridian():
    h, v = 500.0, 7000.0
    # meridian length at height h: 4 ∫₀^{π/2} (M(φ) + h) dφ
    quarter = quad(lambda p: W84.meridian_radius(p) + h, 0.0, np.pi / 2, epsabs=1e-9)[0]
    T = 4.0 * quarter / v
    _, tr = _around(0.0, D(170.0), 0.0, h, v, T)
    _check_level_and_continuous(tr, v, h, T / 4000)
    # stays in the meridian plane of longitude 170°/−10° and reaches both poles
    east0 = np.array([-np.sin(D(170.0)), np.cos(D(170.0)), 0.0])
    np.testing.assert_allclose(tr.n_EB_E @ east0, 0.0, atol=1e-12)
    assert tr.n_EB_E[:, 2].max() > 1 - 1e-6 and tr.n_EB_E[:, 2].min() < -1 + 1e-6
    assert np.linalg.norm(tr.p_EB_E[-1] - tr.p_EB_E[0]) < 1e-3
    # wander azimuth: L keeps pointing along the track; seen from N it flips at the poles
    assert np.ptp(tr.wander_azimuth) > 3.0


def test_level_flight_along_the_equator_across_180_closes_after_one_circumference():
    h, v = -30.0, 8000.0
    T = 2 * np.pi * (W84.a + h) / v
    _, tr = _around(0.0, D(179.0), D(90.0), h, v, T)
    _check_level_and_continuous(tr, v, h, T / 4000)
    np.testing.assert_allclose(tr.n_EB_E[:, 2], 0.0, atol=1e-12)
    assert np.linalg.norm(tr.p_EB_E[-1] - tr.p_EB_E[0]) < 1e-3
    lon = tr.lon
    assert np.any(np.diff(lon) < -np.pi)  # crossed ±180°


@pytest.mark.parametrize("lat0, yaw0", [(0.0, 30.0), (70.0, 80.0), (-45.0, -135.0)])
def test_level_flight_is_a_geodesic_clairaut(lat0, yaw0):
    """Zero input flies a geodesic of the surface at constant height: (N+h)·cos φ·sin α const."""
    h, v = 2000.0, 7500.0
    _, tr = _around(D(lat0), D(175.0), D(yaw0), h, v, 6000.0)
    _check_level_and_continuous(tr, v, h, 6000.0 / 4000)
    lat = tr.lat
    r = (W84.transverse_radius(lat) + h) * np.cos(lat)
    alpha = np.arctan2(tr.v_EB_N[:, 1], tr.v_EB_N[:, 0])
    clairaut = r * np.sin(alpha)
    np.testing.assert_allclose(clairaut, clairaut[0], atol=1e-6 * W84.a * 1e-3)
    assert np.any(np.abs(np.diff(tr.lon)) > np.pi)  # crossed ±180°


def test_vertical_attitude_and_the_exact_pole_are_regular():
    # start exactly at the North Pole, nose straight up: climbs along the normal
    init = InitialState.from_nvector([0.0, 0.0, 1.0], 0.0, zyx2R(0.3, np.pi / 2, 0.0),
                                     v_EB_B=(10.0, 0.0, 0.0))
    tr = Trajectory(init, [Segment(100.0)]).truth(np.linspace(0, 100, 11))
    np.testing.assert_allclose(tr.height, 10.0 * tr.t, atol=1e-9)
    np.testing.assert_allclose(tr.n_EB_E, [[0.0, 0.0, 1.0]] * 11, atol=1e-15)
    # fly level across the pole with a vertical body attitude (body z horizontal, to north)
    init = InitialState.from_nvector(nv.lat_lon2n_E(D(89.99), D(-30.0)), -100.0,
                                     zyx2R(0.0, np.pi / 2, 0.0), v_EB_B=(0.0, 0.0, 50.0))
    tr = Trajectory(init, [Segment(50.0)]).truth(np.linspace(0, 50, 501))
    _check_level_and_continuous(tr, 50.0, 100.0, 0.1, level=False)
    assert tr.n_EB_E[:, 2].max() > 1 - 1e-12  # passes (within 1 m of) the pole
    assert np.ptp(tr.lon) > 3.0  # and comes out on the other side


# ----------------------------------------------------------------------------------------------
# closed forms: straight line and circle


def test_straight_line_ground_track_is_the_normal_section_at_short_range():
    lat0, lon0, yaw, v = D(48.0), D(-123.0), D(37.0), 50.0
    init = InitialState(lat0, lon0, 0.0, 0.0, 0.0, yaw, v_EB_B=(v, 0.0, 0.0))
    t = np.array([0.0, 20.0, 100.0, 200.0])
    tr = Trajectory(init, [Segment(200.0)]).truth(t)
    d = nv.delta(tr.n_EB_E[0], tr.n_EB_E, tr.z_EB[0], tr.z_EB)
    s = v * t[1:]
    # Euler's radius of the normal section in azimuth yaw at the start
    R_a = 1.0 / (np.cos(yaw) ** 2 / W84.meridian_radius(lat0)
                 + np.sin(yaw) ** 2 / W84.transverse_radius(lat0))
    horiz = np.hypot(d.p_AB_N[1:, 0], d.p_AB_N[1:, 1])
    # chord of an arc s of radius R_a: horizontal R_a sin(s/R_a), down R_a (1 − cos(s/R_a));
    # the geodesic and the normal section differ by O(e² s³/R²) ≲ 1e-5 m at 10 km
    np.testing.assert_allclose(horiz, R_a * np.sin(s / R_a), atol=1e-4)
    np.testing.assert_allclose(d.p_AB_N[1:, 2], R_a * (1 - np.cos(s / R_a)), rtol=1e-4)
    np.testing.assert_allclose(d.azimuth[1:], yaw, atol=2e-8)
    np.testing.assert_allclose(np.linalg.norm(tr.v_EB_N, axis=1), v, rtol=1e-14)


@pytest.mark.parametrize("bank", [False, True])
def test_circle_radius_is_speed_over_turn_rate(bank):
    v, w = 40.0, 0.08  # radius 500 m
    r = v / w
    phi = np.arctan(v * w / earth.normal_gravity(D(30.0), 100.0)) if bank else 0.0
    init = InitialState(D(30.0), D(0.0), 100.0, phi, 0.0, D(10.0), v_EB_B=(v, 0.0, 0.0))
    omega = (0.0, w * np.sin(phi), w * np.cos(phi))  # R_BL [0, 0, w] at pitch 0, roll phi
    T = 2 * np.pi / w
    traj = Trajectory(init, [Segment(T, omega_LB_B=omega)])
    t = np.linspace(0.0, T, 361)
    tr = traj.truth(t)
    # centre: r to the right of the initial track (yaw 10° + 90°)
    R_EN0 = nv.n_E2R_EN(tr.n_EB_E[0])
    centre = tr.p_EB_E[0] + R_EN0 @ (r * np.array([np.cos(D(100.0)), np.sin(D(100.0)), 0.0]))
    n_c, z_c = nv.p_EB_E2n_EB_E(centre)
    d = nv.delta(n_c, tr.n_EB_E, z_c, tr.z_EB)  # horizontal offsets from the centre
    radius = np.hypot(d.p_AB_N[:, 0], d.p_AB_N[:, 1])
    np.testing.assert_allclose(radius, r, rtol=2e-7)
    assert np.linalg.norm(tr.p_EB_E[-1] - tr.p_EB_E[0]) < 1e-4 * r
    np.testing.assert_allclose(tr.height, 100.0, atol=1e-6)
    if bank:  # coordinated: no side force beyond Coriolis/transport terms (≲ 2 ω_ie v)
        assert np.abs(tr.f_IB_B[:, 1]).max() < 4 * earth.OMEGA_IE * v


# ----------------------------------------------------------------------------------------------
# exact increments


def test_increments_are_additive_over_incommensurate_grids():
    traj = _manoeuvre()
    coarse = np.arange(0.0, 50.0 + 1e-9, 1.0)
    fine = np.linspace(0.0, 50.0, 50 * 300 + 1)  # 1/300 s: a different RK4 step grid
    dt_c, th_c, dv_c = traj.imu_increments(coarse)
    dt_f, th_f, dv_f = traj.imu_increments(fine)
    np.testing.assert_allclose(dt_c, 1.0, rtol=1e-12)
    idx = np.searchsorted(fine, coarse[:-1] - 1e-9)
    # the two grids differ by RK4 truncation: attitude ~(|ω|h)⁵/120 per step ≈ 2e-12 rad after
    # 50 s (see test_integration_converges_with_step_size) → Δθ ≲ 1e-12 rad, Δv ≲ g·2e-12·1 s
    # plus the velocity error's share; observed 2e-13 and 6e-11.
    np.testing.assert_allclose(np.add.reduceat(th_f, idx), th_c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.add.reduceat(dv_f, idx), dv_c, rtol=0, atol=2e-10)
    np.testing.assert_allclose(np.add.reduceat(dt_f, idx), dt_c, rtol=1e-12)
    # segment boundaries (20 s, 30 s) strictly inside the intervals of an offset grid
    off = np.arange(0.25, 50.0, 1.0)
    _, th_o, dv_o = traj.imu_increments(off)
    idx = np.searchsorted(fine, off - 1e-9)
    np.testing.assert_allclose(np.add.reduceat(th_f, idx)[:-1], th_o, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.add.reduceat(dv_f, idx)[:-1], dv_o, rtol=0, atol=2e-10)
    # a grid that starts later gives the same increments (the state is integrated up to it)
    _, th_l, dv_l = traj.imu_increments(coarse[5:])
    np.testing.assert_allclose(th_l, th_c[5:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(dv_l, dv_c[5:], rtol=0, atol=1e-13)


def test_increments_equal_gauss_legendre_quadrature_of_truth_rates():
    traj = _manoeuvre()
    # intervals avoiding the discontinuities at 20 and 30 s (inputs jump there)
    edges = np.array([0.0, 0.37, 1.0, 2.5, 7.0, 19.99, 20.0, 21.3, 29.0, 30.0, 30.004, 42.0,
                      50.0])
    dt, th, dv = traj.imu_increments(edges)
    xg, wg = np.polynomial.legendre.leggauss(40)
    a, b = edges[:-1], edges[1:]
    tq = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * xg[None, :]
    tr = traj.truth(tq.ravel())
    w = (0.5 * (b - a))[:, None] * wg[None, :]
    th_q = np.einsum("kq,kqc->kc", w, tr.omega_IB_B.reshape(tq.shape + (3,)))
    dv_q = np.einsum("kq,kqc->kc", w, tr.f_IB_B.reshape(tq.shape + (3,)))
    np.testing.assert_allclose(dt, b - a, rtol=1e-13)
    # 40-point Gauss–Legendre is exact to round-off for these smooth rates over ≤ 13 s; the
    # remaining difference is the RK4 truncation of the attitude (≲ 2e-12 rad, times g·13 s)
    np.testing.assert_allclose(th, th_q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dv, dv_q, rtol=0, atol=5e-10)
    # and the increments contain the coning of the manoeuvre: Σ dθ differs from the
    # rotation vector of the total attitude change (first interval longer than 10 s)
    k = 4
    tab = traj.truth([a[k], b[k]])
    R_IB = rot_z(earth.OMEGA_IE * tab.t) @ tab.R_EB
    R_BB = R_IB[0].T @ R_IB[1]
    assert np.linalg.norm(R2rotvec(R_BB) - th[k]) > 1e-4


# ----------------------------------------------------------------------------------------------
# patterns


def _yaw_L(R_LB):
    """Heading of the body x-axis in L (the frame turns are made in), level attitude."""
    return np.arctan2(R_LB[..., 1, 0], R_LB[..., 0, 0])


@pytest.mark.parametrize("angle_deg, coordinated", [(90.0, True), (-180.0, True), (3.0, True),
                                                    (-90.0, False), (1.0, False)])
def test_turn_changes_heading_by_the_angle_and_ends_level(angle_deg, coordinated):
    from navlab.sim import patterns as P

    v, lat, h = 60.0, D(60.0), 500.0
    g = float(earth.normal_gravity(lat, h))
    segs = P.turn(D(angle_deg), v, D(3.0), coordinated=coordinated, g=g)
    traj = Trajectory(P.level_start(lat, D(5.0), h, 0.3, v), segs)
    tr = traj.truth(np.linspace(0.0, traj.duration, 801))
    np.testing.assert_allclose(np.unwrap(_yaw_L(tr.R_LB))[-1] - 0.3, D(angle_deg), atol=1e-8)
    np.testing.assert_allclose(tr.R_NB[-1, 2], [0.0, 0.0, 1.0], atol=1e-9)  # wings level again
    np.testing.assert_allclose(tr.height, h, atol=1e-6)
    rate = np.abs(tr.omega_EB_B[:, 2] if not coordinated else
                  np.linalg.norm(tr.omega_EB_B, axis=1))
    assert rate.max() < D(3.0) * 1.001 + 0.2 * coordinated  # roll rate adds when coordinated
    if coordinated:  # no side force beyond Coriolis (2 ω_ie v)
        assert np.abs(tr.f_IB_B[:, 1]).max() < 2.1 * earth.OMEGA_IE * v
        bank = np.arctan2(tr.R_NB[:, 2, 1], tr.R_NB[:, 2, 2])
        assert np.abs(bank).max() <= np.arctan(v * D(3.0) / g) + 1e-9


def test_climb_and_speed_change_reach_their_targets():
    from navlab import nvector as nvl
    from navlab.sim import patterns as P

    for dh in (150.0, -40.0, 2.0):
        segs, x = P.climb(dh, 50.0, 10.0, D(2.0))
        traj = Trajectory(P.level_start(D(60), D(5), 100.0, 0.3, 50.0), segs)
        tr = traj.truth([0.0, traj.duration])
        np.testing.assert_allclose(tr.height[1] - tr.height[0], dh, atol=1e-8)
        d = nvl.delta(tr.n_EB_E[0], tr.n_EB_E[1], tr.z_EB[0], tr.z_EB[1])
        # planned horizontal distance (flat-Earth integral) vs true chord: curvature terms
        # only, relative O(h/R) ≈ 2e-5
        np.testing.assert_allclose(np.hypot(d.p_AB_N[0], d.p_AB_N[1]), x, rtol=3e-5)
        np.testing.assert_allclose(tr.R_NB[1, 2], [0.0, 0.0, 1.0], atol=1e-12)  # level again
        vz = tr.v_EB_N[:, 2]
        assert abs(vz[1]) < 1e-9
    segs, T, x = P.speed_change(50.0, 20.0, 0.5)
    tr = Trajectory(P.level_start(D(60), D(5), 100.0, 0.3, 50.0), segs).truth([0.0, T])
    np.testing.assert_allclose(tr.v_EB_B[1], [20.0, 0.0, 0.0], atol=1e-9)
    assert T == pytest.approx(2 * 30.0 / 0.5)


def test_circle_and_figure_eight_close():
    from navlab.sim import patterns as P

    v, r, lat = 30.0, 300.0, D(-33.0)
    g = float(earth.normal_gravity(lat, 0.0))
    bank = np.arctan(v * v / (r * g))
    traj = Trajectory(P.level_start(lat, D(151.0), 0.0, 1.0, v, roll=bank),
                      P.circle(r, v, 2, coordinated=True, g=g))
    tr = traj.truth(np.linspace(0, traj.duration, 401))
    assert np.linalg.norm(tr.p_EB_E[-1] - tr.p_EB_E[0]) < 1e-3
    assert np.abs(tr.f_IB_B[:, 1]).max() < 2.1 * earth.OMEGA_IE * v
    traj = Trajectory(P.level_start(lat, D(151.0), 0.0, 1.0, v), P.figure_eight(r, v))
    tr = traj.truth(np.linspace(0, traj.duration, 801))
    assert np.linalg.norm(tr.p_EB_E[-1] - tr.p_EB_E[0]) < 1e-3
    mid = tr.p_EB_E[400] - tr.p_EB_E[0]
    assert np.linalg.norm(mid) < 1e-3  # the crossing point of the eight is the start
    assert np.linalg.norm(tr.p_EB_E[200] - tr.p_EB_E[600]) == pytest.approx(4 * r, rel=1e-6)


def test_lawnmower_lines_are_parallel_and_spaced():
    from navlab.sim import patterns as P

    L, s, v, r = 800.0, 100.0, 5.0, 30.0
    init = P.level_start(D(10.0), D(20.0), -50.0, D(0.0), v)  # heading north
    segs = P.lawnmower(L, s, 5, v, r)
    traj = Trajectory(init, segs)
    # ends of lines: cumulative durations of the straight segments
    b = traj.boundaries
    line_starts = [b[i] for i, sg in enumerate(segs) if sg.name == "straight"
                   and sg.duration == pytest.approx(L / v)]
    assert len(line_starts) == 5
    tr = traj.truth(np.r_[line_starts, np.array(line_starts) + L / v])
    d = nv.delta(tr.n_EB_E[0], tr.n_EB_E, tr.z_EB[0], tr.z_EB)
    north, east = d.p_AB_N[:, 0], d.p_AB_N[:, 1]
    np.testing.assert_allclose(east[:5], s * np.arange(5), atol=1e-3)  # spacing (to the right)
    np.testing.assert_allclose(east[5:], s * np.arange(5), atol=2e-3)  # lines stay straight
    np.testing.assert_allclose(north[:5], [0, L, 0, L, 0], atol=1e-3)
    np.testing.assert_allclose(north[5:], [L, 0, L, 0, L], atol=1e-3)
    with pytest.raises(ValueError, match="turn_radius"):
        P.lawnmower(L, 50.0, 3, v, 30.0)


def test_waypoints_pass_the_points_and_end_at_the_last():
    from navlab.sim import patterns as P

    pts = np.array([[0, 0, -100.0], [6000, 0, -100], [6000, 8000, -300], [-3000, 7500, -200],
                    [0, -1500, -100]])
    speeds = [50.0, 60.0, 40.0, 50.0, 50.0]
    origin = (D(60.0), D(5.0), 0.0)
    rate = D(3.0)
    traj = P.waypoints(pts, speeds, frame="ned", origin=origin, max_climb_rate=10.0,
                       max_turn_rate=rate)
    t = np.r_[np.arange(0.0, traj.duration, 0.1), traj.duration]
    tr = traj.truth(t)
    n0 = nv.lat_lon2n_E(origin[0], origin[1])
    # waypoints as true n-vectors and heights (north/east projected, heights relative)
    p_E = (nv.n_E2R_EN(n0) @ (pts * [1, 1, 0]).T).T
    n_w, _ = nv.n_EA_E_and_p_AB_E2n_EB_E(n0, p_E, 0.0)
    z_w = pts[:, 2]
    for k in range(1, 4):
        d = nv.delta(n_w[k], tr.n_EB_E, z_w[k], tr.z_EB)
        leg_in = nv.delta(n_w[k], n_w[k - 1]).azimuth
        leg_out = nv.delta(n_w[k], n_w[k + 1]).azimuth
        dpsi = abs((leg_out - leg_in - np.pi + np.pi) % (2 * np.pi) - np.pi)
        cut = speeds[k] / rate * (1 / np.cos(dpsi / 2) - 1)
        horiz = np.hypot(d.p_AB_N[:, 0], d.p_AB_N[:, 1])
        assert horiz.min() < 1.05 * cut + 5.0, k
        # at the closest approach the vehicle is at the waypoint's height
        assert abs(d.p_AB_N[np.argmin(horiz), 2]) < 0.5, k
    d = nv.delta(n_w[-1], tr.n_EB_E[-1], z_w[-1], tr.z_EB[-1])
    assert d.distance < 0.5
    assert np.linalg.norm(tr.v_EB_B[-1]) == pytest.approx(50.0, abs=1e-9)
    np.testing.assert_allclose(tr.v_EB_B[:, 1:], 0.0, atol=1e-9)  # along body x throughout
    with pytest.raises(ValueError, match=r"leg 0→1"):
        P.waypoints(pts / 10, speeds, frame="ned", origin=origin)


def test_aircraft_and_car_profiles():
    from navlab.sim import patterns as P

    air = P.aircraft(D(63.4), D(10.4), 50.0, D(120.0), cruise_height=800.0)
    t = np.r_[np.arange(0.0, air.duration, 0.01), air.duration]
    tr = air.truth(t)
    np.testing.assert_allclose(tr.height[[0, -1]], 50.0, atol=1e-6)
    assert tr.height.max() == pytest.approx(850.0, abs=1e-6)
    assert tr.height.min() > 50.0 - 1e-6
    np.testing.assert_allclose(tr.v_EB_E[[0, -1]], 0.0, atol=1e-9)
    assert np.linalg.norm(tr.v_EB_E, axis=1).max() == pytest.approx(90.0, rel=1e-9)
    # smooth rates: no jumps; the steepest ramp (roll-in, 10°/s peak over ~4 s: 0.13 rad/s²)
    # changes ω by ≲ 1.3e-3 rad/s in 0.01 s, while a jump would be the full rate (≥ 0.05)
    assert np.abs(np.diff(tr.omega_EB_B[:-1], axis=0)).max() < 2e-3
    car = P.car(D(45.0), D(7.0), 200.0, 0.3)
    tr = car.truth(np.r_[np.arange(0.0, car.duration, 0.5), car.duration])
    np.testing.assert_allclose(tr.height, 200.0, atol=1e-6)
    np.testing.assert_allclose(tr.v_EB_B[:, 1:], 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.v_EB_E[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.unwrap(_yaw_L(tr.R_LB))[-1] - 0.3, 1.5 * np.pi, atol=1e-9)


def test_long_intervals_are_split_internally_without_changing_results():
    def omega(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.05 * np.sin(0.3 * t), 0.0 * t, 0.02 * np.cos(0.1 * t)], axis=-1)

    init = InitialState(D(40.0), D(-3.0), 100.0, 0.0, 0.0, 0.5, v_EB_B=(80.0, 0.0, 0.0))
    traj = Trajectory(init, [Segment(300.0, omega), Segment(100.0)])  # 30000 steps > 4096
    coarse = np.array([0.0, 150.0, 350.0])
    dense = np.linspace(0.0, 350.0, 3501)
    a, inc_a = traj.simulate(coarse)
    b, inc_b = traj.simulate(dense)
    np.testing.assert_allclose(a.p_EB_E, b.p_EB_E[[0, 1500, 3500]], atol=1e-8)
    np.testing.assert_allclose(a.R_EB, b.R_EB[[0, 1500, 3500]], atol=1e-12)
    np.testing.assert_allclose(inc_a.dtheta_IB_B, np.add.reduceat(inc_b.dtheta_IB_B, [0, 1500]),
                               atol=1e-12)
    np.testing.assert_allclose(inc_a.dv_IB_B, np.add.reduceat(inc_b.dv_IB_B, [0, 1500]),
                               atol=1e-9)
