"""Error-free IMU increments from the trajectory simulator, integrated by an INDEPENDENT strapdown
integrator written here (no simulator code reused), must reproduce the simulated truth.

The integrator: the increments of a uniform 100 Hz stream are turned into continuous rates by
differentiating the quintic through the local cumulative sums of six neighbouring increments
(so each interval's rate integrates exactly to its increment); the inertial attitude ``q_IB`` is
integrated by quaternion RK4 and ``R_EB = R_IE(t)ᵀ R_IB`` with the exact Earth rotation; velocity
and position are integrated in E (``dv_EB_E/dt = R_EB f_IB_B − 2 Ω×v + g``) by the same RK4.
Gravity is the WGS-84 normal gravity along the normal from an iterative ECEF → geodetic
conversion written here. The vertical channel (unstable) is held at the true height and
vertical velocity after every step; horizontal position and attitude are free.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from navlab import earth
from navlab.rotations import R2quat, R2rotvec, quat2R
from navlab.sim import InitialState, Segment, Trajectory

_A = earth.WGS84.a
_F = earth.WGS84.f
_E2 = earth.WGS84.e2
_W = earth.OMEGA_IE
_GE = earth.GAMMA_E
_KS = earth.K_SOMIGLIANA
_MG = earth.M_WGS84


def _derivative_weights(nodes: np.ndarray, s: float) -> np.ndarray:
    """Weights w_j with p'(s) = Σ w_j p(nodes_j) for the interpolating polynomial."""
    m = nodes.size
    w = np.zeros(m)
    for j in range(m):
        # derivative of the Lagrange basis polynomial l_j at s
        total = 0.0
        for i in range(m):
            if i == j:
                continue
            prod = 1.0 / (nodes[j] - nodes[i])
            for k in range(m):
                if k not in (i, j):
                    prod *= (s - nodes[k]) / (nodes[j] - nodes[k])
            total += prod
        w[j] = total
    return w


@numba.njit(cache=True)
def _geodetic(p):
    """(n-vector, height) of ECEF p by fixed-point iteration on latitude (not near the poles)."""
    x, y, z = p[0], p[1], p[2]
    r = math.hypot(x, y)
    lon = math.atan2(y, x)
    lat = math.atan2(z, r * (1.0 - _E2))
    h = 0.0
    for _ in range(8):
        s = math.sin(lat)
        N = _A / math.sqrt(1.0 - _E2 * s * s)
        h = r / math.cos(lat) - N
        lat = math.atan2(z, r * (1.0 - _E2 * N / (N + h)))
    n = np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
    return n, h


@numba.njit(cache=True)
def _accel(q, v, p, f_B):
    """dv_EB_E/dt = R_EB f_IB_B − 2 Ω × v_EB_E + g_E for the unit quaternion q = q_EB."""
    w0, x1, y1, z1 = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y1 * y1 + z1 * z1)
    R[0, 1] = 2 * (x1 * y1 - w0 * z1)
    R[0, 2] = 2 * (x1 * z1 + w0 * y1)
    R[1, 0] = 2 * (x1 * y1 + w0 * z1)
    R[1, 1] = 1 - 2 * (x1 * x1 + z1 * z1)
    R[1, 2] = 2 * (y1 * z1 - w0 * x1)
    R[2, 0] = 2 * (x1 * z1 - w0 * y1)
    R[2, 1] = 2 * (y1 * z1 + w0 * x1)
    R[2, 2] = 1 - 2 * (x1 * x1 + y1 * y1)
    n, h = _geodetic(p)
    s2 = n[2] * n[2]
    g0 = _GE * (1.0 + _KS * s2) / math.sqrt(1.0 - _E2 * s2)
    g = g0 * (1.0 - 2.0 / _A * (1.0 + _F + _MG - 2.0 * _F * s2) * h + 3.0 / _A**2 * h * h)
    a = R @ f_B - g * n
    a[0] += 2.0 * _W * v[1]
    a[1] -= 2.0 * _W * v[0]
    return a


@numba.njit(cache=True)
def _qmul(a, b):
    return np.array([
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ])


@numba.njit(cache=True)
def _q_EI(t):
    """q_EI = conjugate of q_IE for R_IE = Rz(ω_ie t)."""
    return np.array([math.cos(0.5 * _W * t), 0.0, 0.0, -math.sin(0.5 * _W * t)])


@numba.njit(cache=True)
def _strapdown(t, dth, dv, W, q_IB0, v0, p0, h_true, vup_true):
    """Integrate uniform-rate increments; returns q_EB (N,4), v_EB_E (N,3), p_EB_E (N,3)."""
    n_int = dth.shape[0]
    dt = t[1] - t[0]
    nq = np.empty((n_int + 1, 4))
    nv = np.empty((n_int + 1, 3))
    npos = np.empty((n_int + 1, 3))
    q = q_IB0.copy()
    v = v0.copy()
    p = p0.copy()
    nq[0] = _qmul(_q_EI(t[0]), q)
    nv[0] = v
    npos[0] = p
    w_stage = np.empty((3, 3))
    f_stage = np.empty((3, 3))
    for k in range(n_int):
        j0 = min(max(k - 2, 0), n_int - 6)  # first increment of the 6-increment stencil
        # local cumulative sums at the 7 nodes t[j0] .. t[j0+6] (node j0 has C = 0)
        for st in range(3):
            for c in range(3):
                w_stage[st, c] = 0.0
                f_stage[st, c] = 0.0
        ci = np.zeros(3)
        cv = np.zeros(3)
        for m in range(7):
            if m > 0:
                ci += dth[j0 + m - 1]
                cv += dv[j0 + m - 1]
            for st in range(3):
                wt = W[k - j0, st, m] / dt
                for c in range(3):
                    w_stage[st, c] += wt * ci[c]
                    f_stage[st, c] += wt * cv[c]
        # RK4 on (q_IB, v_EB_E, p_EB_E)
        tk = t[k]
        h = dt
        qs = q
        vs = v
        ps = p
        kq = np.zeros((4, 4))
        kv = np.zeros((4, 3))
        kp = np.zeros((4, 3))
        for s in range(4):
            st = 0 if s == 0 else (1 if s < 3 else 2)
            ts = tk + (0.0 if s == 0 else (0.5 * h if s < 3 else h))
            om = np.array([0.0, w_stage[st, 0], w_stage[st, 1], w_stage[st, 2]])
            kq[s] = 0.5 * _qmul(qs, om)
            q_EB = _qmul(_q_EI(ts), qs)
            kv[s] = _accel(q_EB / math.sqrt(np.sum(q_EB * q_EB)), vs, ps, f_stage[st])
            kp[s] = vs
            if s < 3:
                c = 0.5 * h if s < 2 else h
                qs = q + c * kq[s]
                vs = v + c * kv[s]
                ps = p + c * kp[s]
        q = q + h / 6.0 * (kq[0] + 2.0 * kq[1] + 2.0 * kq[2] + kq[3])
        q = q / math.sqrt(np.sum(q * q))
        v = v + h / 6.0 * (kv[0] + 2.0 * kv[1] + 2.0 * kv[2] + kv[3])
        p = p + h / 6.0 * (kp[0] + 2.0 * kp[1] + 2.0 * kp[2] + kp[3])
        # vertical channel held at the true height and vertical velocity
        n, hh = _geodetic(p)
        p = p + (h_true[k + 1] - hh) * n
        v = v + (vup_true[k + 1] - np.dot(v, n)) * n
        nq[k + 1] = _qmul(_q_EI(t[k + 1]), q)
        nv[k + 1] = v
        npos[k + 1] = p
    return nq, nv, npos


def _stencil_weights() -> np.ndarray:
    """W[r, stage, m]: derivative weights at s = r + {0, ½, 1} of the polynomial through the
    7 nodes 0..6 (units of dt), for an interval starting at node r (r = 0..5)."""
    nodes = np.arange(7.0)
    W = np.zeros((6, 3, 7))
    for r in range(6):
        for st, ds in enumerate((0.0, 0.5, 1.0)):
            W[r, st] = _derivative_weights(nodes, r + ds)
    return W


def _smooth_flight(duration: float, n_pieces: int) -> Trajectory:
    """Manoeuvring flight: rolls, turns, climbs and speed changes given as smooth Euler-angle
    histories, converted to ω_LB_B; split into segments whose boundaries are smooth."""

    def euler(t):
        phi = 0.35 * np.sin(2 * np.pi * t / 71.0) ** 2 * np.sin(2 * np.pi * t / 400.0)
        dphi = 0.35 * (2 * np.sin(2 * np.pi * t / 71.0) * np.cos(2 * np.pi * t / 71.0)
                       * 2 * np.pi / 71.0 * np.sin(2 * np.pi * t / 400.0)
                       + np.sin(2 * np.pi * t / 71.0) ** 2 * np.cos(2 * np.pi * t / 400.0)
                       * 2 * np.pi / 400.0)
        th = 0.08 * np.sin(2 * np.pi * t / 97.0)
        dth = 0.08 * 2 * np.pi / 97.0 * np.cos(2 * np.pi * t / 97.0)
        dpsi = 9.81 * np.tan(phi) / 120.0  # coordinated turn rate
        return phi, dphi, th, dth, dpsi

    def omega(t):
        phi, dphi, th, dth, dpsi = euler(np.asarray(t, dtype=float))
        return np.stack([dphi - dpsi * np.sin(th),
                         dth * np.cos(phi) + dpsi * np.sin(phi) * np.cos(th),
                         -dth * np.sin(phi) + dpsi * np.cos(phi) * np.cos(th)], axis=-1)

    def dv(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0.4 * np.sin(2 * np.pi * t / 150.0), 0.0 * t, 0.0 * t], axis=-1)

    piece = duration / n_pieces
    segs = [Segment(piece, (lambda tr, o=k * piece: omega(tr + o)),
                    (lambda tr, o=k * piece: dv(tr + o))) for k in range(n_pieces)]
    init = InitialState(np.deg2rad(63.4), np.deg2rad(10.4), 1000.0, 0.0, 0.0,
                        np.deg2rad(30.0), v_EB_B=(120.0, 0.0, 0.0))
    return Trajectory(init, segs)


def _run(duration: float, rate: float = 100.0):
    traj = _smooth_flight(duration, n_pieces=max(1, int(duration // 300)))
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    truth, inc = traj.simulate(t)
    W = _stencil_weights()
    # q_IB(0) = q_EB(0) since R_IE(0) = I
    q_IB0 = R2quat(truth.R_EB[0])
    q, v, p = _strapdown(t, inc.dtheta_IB_B, inc.dv_IB_B, W, q_IB0, truth.v_EB_E[0].copy(),
                         truth.p_EB_E[0].copy(), truth.height, -truth.v_EB_N[:, 2])
    dp = p - truth.p_EB_E
    n = truth.n_EB_E
    dp_h = dp - np.sum(dp * n, axis=1)[:, None] * n
    err_h = np.linalg.norm(dp_h, axis=1)
    R_err = np.swapaxes(truth.R_EB, -1, -2) @ quat2R(q)
    err_att = np.linalg.norm(R2rotvec(R_err), axis=1)
    err_v = np.linalg.norm(v - truth.v_EB_E, axis=1)
    return truth, err_h, err_att, err_v


def test_stencil_weights_differentiate_polynomials_exactly():
    W = _stencil_weights()
    nodes = np.arange(7.0)
    for r in range(6):
        for st, ds in enumerate((0.0, 0.5, 1.0)):
            s = r + ds
            for deg in range(7):
                expected = deg * s ** (deg - 1) if deg else 0.0
                assert W[r, st] @ nodes**deg == pytest.approx(expected, abs=1e-9 * (1 + s**6))


def test_independent_strapdown_reproduces_one_hour_of_manoeuvring_flight():
    truth, err_h, err_att, err_v = _run(3600.0)
    # the flight really manoeuvres: bank up to ~20°, pitch ±4.6°, heading changes of tens of °
    roll = np.arctan2(truth.R_NB[:, 2, 1], truth.R_NB[:, 2, 2])
    assert np.max(np.abs(roll)) > np.deg2rad(15)
    assert np.ptp(truth.height) > 100.0
    assert np.ptp(np.unwrap(np.arctan2(truth.v_EB_N[:, 1], truth.v_EB_N[:, 0]))) > 1.0
    assert err_h.max() < 0.01, f"horizontal error {err_h.max():.3g} m"
    assert err_att.max() < 1e-7, f"attitude error {err_att.max():.3g} rad"
    assert err_v.max() < 1e-3
