"""Compiled (numba) kernels of the trajectory simulator: state rates and the RK4 integrator.

State vector ``x`` (length :data:`NX`), all SI units:

====== ===== ===========================================================================
slice  size  content
====== ===== ===========================================================================
0:9    9     ``R_EL`` row-major (wander-azimuth frame L relative to Earth E)
9      1     depth ``z_EB`` [m] (height = −depth)
10:19  9     ``R_LB`` row-major (body B relative to L)
19:22  3     ``v_EB_B`` [m/s]
22:25  3     ∫ ω_IB_B dt [rad] over the current interval (augmented state)
25:28  3     ∫ f_IB_B dt [m/s] over the current interval (augmented state)
====== ===== ===========================================================================

Inputs ``u`` (length 6): ``omega_LB_B`` [rad/s] and ``d/dt v_EB_B`` [m/s²]. The equations are
derived in ``docs/trajectory.md``; everything is non-singular (no latitude, no Euler angles).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab import earth
from navlab._geodesy_kernels import normal_gravity_scalar

NX = 28
#: Number of derived quantities returned by :func:`derived_many` per sample.
NDER = 12  # omega_IB_B, omega_EB_B, f_IB_B, a_EB_E

_A = earth.WGS84.a
_F = earth.WGS84.f
_E2 = earth.WGS84.e2
_OMEGA = earth.OMEGA_IE


@numba.njit(cache=True)
def _rates(x, u, dx, der):
    """Time derivative ``dx`` of the state ``x`` under inputs ``u``; ``der`` gets the
    derived quantities ω_IB_B, ω_EB_B, f_IB_B, a_EB_E (12 values)."""
    # v_EB_L = R_LB v_EB_B ; v_EB_E = R_EL v_EB_L
    vB0, vB1, vB2 = x[19], x[20], x[21]
    vL0 = x[10] * vB0 + x[11] * vB1 + x[12] * vB2
    vL1 = x[13] * vB0 + x[14] * vB1 + x[15] * vB2
    vL2 = x[16] * vB0 + x[17] * vB1 + x[18] * vB2
    vE0 = x[0] * vL0 + x[1] * vL1 + x[2] * vL2
    vE1 = x[3] * vL0 + x[4] * vL1 + x[5] * vL2
    vE2 = x[6] * vL0 + x[7] * vL1 + x[8] * vL2
    # n-vector = -(third column of R_EL)
    n0, n1, n2 = -x[2], -x[5], -x[8]
    height = -x[9]
    w2 = 1.0 - _E2 * n2 * n2
    w = math.sqrt(w2)
    Nh = _A / w + height
    Mh = _A * (1.0 - _E2) / (w2 * w) + height
    # dn/dt = P v /(N+h) + a e² /(W³ (M+h)(N+h)) h (h·v),  P = I - n nᵀ, h = ẑ - n_z n
    vn = n0 * vE0 + n1 * vE1 + n2 * vE2
    h0, h1, h2 = -n2 * n0, -n2 * n1, 1.0 - n2 * n2
    c = _A * _E2 / (w2 * w * Mh * Nh) * (h0 * vE0 + h1 * vE1 + h2 * vE2)
    nd0 = (vE0 - vn * n0) / Nh + c * h0
    nd1 = (vE1 - vn * n1) / Nh + c * h1
    nd2 = (vE2 - vn * n2) / Nh + c * h2
    # transport rate ω_EL_E = n × dn/dt (no vertical component), ω_EL_L = R_LE ω_EL_E
    wE0 = n1 * nd2 - n2 * nd1
    wE1 = n2 * nd0 - n0 * nd2
    wE2 = n0 * nd1 - n1 * nd0
    wL0 = x[0] * wE0 + x[3] * wE1 + x[6] * wE2
    wL1 = x[1] * wE0 + x[4] * wE1 + x[7] * wE2
    wL2 = x[2] * wE0 + x[5] * wE1 + x[8] * wE2
    # dR_EL/dt = R_EL S(ω_EL_L)
    for i in range(3):
        r0, r1, r2 = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        dx[3 * i] = r1 * wL2 - r2 * wL1
        dx[3 * i + 1] = r2 * wL0 - r0 * wL2
        dx[3 * i + 2] = r0 * wL1 - r1 * wL0
    dx[9] = vL2  # depth rate (L's z axis is down)
    # dR_LB/dt = R_LB S(ω_LB_B)
    p, q, r = u[0], u[1], u[2]
    for i in range(3):
        r0, r1, r2 = x[10 + 3 * i], x[11 + 3 * i], x[12 + 3 * i]
        dx[10 + 3 * i] = r1 * r - r2 * q
        dx[11 + 3 * i] = r2 * p - r0 * r
        dx[12 + 3 * i] = r0 * q - r1 * p
    dx[19] = u[3]
    dx[20] = u[4]
    dx[21] = u[5]
    # ω_EB_B = R_BL ω_EL_L + ω_LB_B ; ω_IB_B = R_BL (ω_IE_L + ω_EL_L) + ω_LB_B
    eb0 = x[10] * wL0 + x[13] * wL1 + x[16] * wL2 + p
    eb1 = x[11] * wL0 + x[14] * wL1 + x[17] * wL2 + q
    eb2 = x[12] * wL0 + x[15] * wL1 + x[18] * wL2 + r
    iL0, iL1, iL2 = _OMEGA * x[6], _OMEGA * x[7], _OMEGA * x[8]  # R_LE [0, 0, ω_ie]
    ib0 = eb0 + x[10] * iL0 + x[13] * iL1 + x[16] * iL2
    ib1 = eb1 + x[11] * iL0 + x[14] * iL1 + x[17] * iL2
    ib2 = eb2 + x[12] * iL0 + x[15] * iL1 + x[18] * iL2
    # a_EB_B-components: d/dt(R_EB v_EB_B) = R_EB (ω_EB_B × v_EB_B + d/dt v_EB_B)
    aB0 = eb1 * vB2 - eb2 * vB1 + u[3]
    aB1 = eb2 * vB0 - eb0 * vB2 + u[4]
    aB2 = eb0 * vB1 - eb1 * vB0 + u[5]
    aL0 = x[10] * aB0 + x[11] * aB1 + x[12] * aB2
    aL1 = x[13] * aB0 + x[14] * aB1 + x[15] * aB2
    aL2 = x[16] * aB0 + x[17] * aB1 + x[18] * aB2
    aE0 = x[0] * aL0 + x[1] * aL1 + x[2] * aL2
    aE1 = x[3] * aL0 + x[4] * aL1 + x[5] * aL2
    aE2 = x[6] * aL0 + x[7] * aL1 + x[8] * aL2
    # f_IB_E = a_EB_E + 2 ω_IE_E × v_EB_E − g_E,  g_E = −γ n
    gam = normal_gravity_scalar(n2 * n2, height)
    fE0 = aE0 - 2.0 * _OMEGA * vE1 + gam * n0
    fE1 = aE1 + 2.0 * _OMEGA * vE0 + gam * n1
    fE2 = aE2 + gam * n2
    fL0 = x[0] * fE0 + x[3] * fE1 + x[6] * fE2
    fL1 = x[1] * fE0 + x[4] * fE1 + x[7] * fE2
    fL2 = x[2] * fE0 + x[5] * fE1 + x[8] * fE2
    fB0 = x[10] * fL0 + x[13] * fL1 + x[16] * fL2
    fB1 = x[11] * fL0 + x[14] * fL1 + x[17] * fL2
    fB2 = x[12] * fL0 + x[15] * fL1 + x[18] * fL2
    dx[22] = ib0
    dx[23] = ib1
    dx[24] = ib2
    dx[25] = fB0
    dx[26] = fB1
    dx[27] = fB2
    der[0], der[1], der[2] = ib0, ib1, ib2
    der[3], der[4], der[5] = eb0, eb1, eb2
    der[6], der[7], der[8] = fB0, fB1, fB2
    der[9], der[10], der[11] = aE0, aE1, aE2


@numba.njit(cache=True)
def _reorthonormalize(x, k):
    """One Newton step towards the nearest rotation, ``R ← R (3I − RᵀR)/2``, for x[k:k+9]."""
    m = np.empty(9)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for l in range(3):
                s += x[k + 3 * l + i] * x[k + 3 * l + j]
            m[3 * i + j] = -0.5 * s
        m[4 * i] += 1.5
    y = np.empty(9)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for l in range(3):
                s += x[k + 3 * i + l] * m[3 * l + j]
            y[3 * i + j] = s
    for i in range(9):
        x[k + i] = y[i]


@numba.njit(cache=True)
def integrate_chunk(x, knots, nsub, record, row, u_const, u_nodes, use_nodes,
                    R_EL, z_EB, R_LB, v_EB_B, incs):
    """Integrate the state ``x`` (modified in place) through ``knots`` with classical RK4.

    Knot interval ``i`` (``knots[i]`` → ``knots[i+1]``) is split into ``nsub[i]`` equal steps.
    Inputs are ``u_const`` (6,) or, when ``use_nodes``, ``u_nodes[(2·S+1), 6]`` at the step starts
    and midpoints of the S steps in order (node 2j: start of step j, 2j+1: its midpoint). Where
    ``record[i]``, the state at ``knots[i+1]`` is written to row ``row`` of the outputs (then
    ``row += 1``) together with the augmented integrals since the previous recorded knot, which
    are then reset. Returns the next free row.
    """
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    der = np.empty(NDER)
    ua = u_const.copy()
    um = u_const.copy()
    ub = u_const.copy()
    node = 0
    for i in range(knots.shape[0] - 1):
        n = nsub[i]
        h = (knots[i + 1] - knots[i]) / n
        for _ in range(n):
            if use_nodes:
                for c in range(6):
                    ua[c] = u_nodes[node, c]
                    um[c] = u_nodes[node + 1, c]
                    ub[c] = u_nodes[node + 2, c]
                node += 2
            _rates(x, ua, k1, der)
            for c in range(NX):
                xt[c] = x[c] + 0.5 * h * k1[c]
            _rates(xt, um, k2, der)
            for c in range(NX):
                xt[c] = x[c] + 0.5 * h * k2[c]
            _rates(xt, um, k3, der)
            for c in range(NX):
                xt[c] = x[c] + h * k3[c]
            _rates(xt, ub, k4, der)
            for c in range(NX):
                x[c] += h / 6.0 * (k1[c] + 2.0 * (k2[c] + k3[c]) + k4[c])
            _reorthonormalize(x, 0)
            _reorthonormalize(x, 10)
        if record[i]:
            for a in range(3):
                for b in range(3):
                    R_EL[row, a, b] = x[3 * a + b]
                    R_LB[row, a, b] = x[10 + 3 * a + b]
                v_EB_B[row, a] = x[19 + a]
            z_EB[row] = x[9]
            for c in range(6):
                incs[row, c] = x[22 + c]
                x[22 + c] = 0.0
            row += 1
    return row


@numba.njit(cache=True)
def derived_many(R_EL, z_EB, R_LB, v_EB_B, inputs):
    """Derived quantities for each sample under inputs (N, 6).

    Returns ``R_EB (N,3,3)``, ``v_EB_E (N,3)`` and ``der (N,12)`` = ω_IB_B, ω_EB_B, f_IB_B,
    a_EB_E.
    """
    n = z_EB.shape[0]
    out = np.empty((n, NDER))
    R_EB = np.empty((n, 3, 3))
    v_EB_E = np.empty((n, 3))
    x = np.zeros(NX)
    dx = np.empty(NX)
    der = np.empty(NDER)
    for k in range(n):
        for a in range(3):
            for b in range(3):
                x[3 * a + b] = R_EL[k, a, b]
                x[10 + 3 * a + b] = R_LB[k, a, b]
            x[19 + a] = v_EB_B[k, a]
        x[9] = z_EB[k]
        _rates(x, inputs[k], dx, der)
        for c in range(NDER):
            out[k, c] = der[c]
        for a in range(3):
            s = 0.0
            for b in range(3):
                r = 0.0
                for m in range(3):
                    r += R_EL[k, a, m] * R_LB[k, m, b]
                R_EB[k, a, b] = r
                s += r * v_EB_B[k, b]
            v_EB_E[k, a] = s
    return R_EB, v_EB_E, out
