"""Compiled geometry of the sensor point shared by the measurement-model kernels (numba).

All functions read the nominal vector ``nom`` (layout: :mod:`navlab.processing._kernels`:
``R_EL`` row-major at 0, ``z_EB`` at 9, ``v_EB_L`` at 10, ``R_LB`` at 13, the IMU
compensation from 22) and write into caller-provided arrays. Error-state conventions of
:mod:`navlab.ins.error_model` (``pos`` = [δθ_x, δθ_y, δz] in L, ``vel``, ``att`` in L, "true −
estimated"); derivations in ``docs/measurement_models.md``. The numpy versions these replace
are the references of the tests (finite differences through the one ⊕).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab._geodesy_kernels import n2p_point, ned_axes_point, p2n_point
from navlab.earth import OMEGA_IE

#: Earth rate [rad/s] about E's z-axis
W_IE = OMEGA_IE


@numba.njit(cache=True, inline="always")
def nav_R(nom, o, R):
    """The 3×3 matrix stored row-major at ``nom[o:o + 9]``."""
    for i in range(3):
        for j in range(3):
            R[i, j] = nom[o + 3 * i + j]


@numba.njit(cache=True)
def frames(nom, R_EL, R_LB, R_EB, n_E):
    """``R_EL``, ``R_LB``, ``R_EB = R_EL R_LB`` and the unit n-vector ``n_EB_E = −R_EL[:, 2]``."""
    nav_R(nom, 0, R_EL)
    nav_R(nom, 13, R_LB)
    for i in range(3):
        for j in range(3):
            R_EB[i, j] = R_EL[i, 0] * R_LB[0, j] + R_EL[i, 1] * R_LB[1, j] + R_EL[i, 2] * R_LB[2, j]
    nn = math.sqrt(R_EL[0, 2] ** 2 + R_EL[1, 2] ** 2 + R_EL[2, 2] ** 2)
    for i in range(3):
        n_E[i] = -R_EL[i, 2] / nn


@numba.njit(cache=True)
def mv(A, x, y):
    """``y = A x`` (3×3)."""
    for i in range(3):
        y[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]


@numba.njit(cache=True)
def mtv(A, x, y):
    """``y = Aᵀ x`` (3×3)."""
    for i in range(3):
        y[i] = A[0, i] * x[0] + A[1, i] * x[1] + A[2, i] * x[2]


@numba.njit(cache=True)
def skew(v, S):
    """``S(v)`` (3×3), ``S(v) x = v × x``."""
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -v[2], v[1]
    S[1, 0], S[1, 1], S[1, 2] = v[2], 0.0, -v[0]
    S[2, 0], S[2, 1], S[2, 2] = -v[1], v[0], 0.0


@numba.njit(cache=True)
def p_EB_E(n_E, z, a, f, p):
    """ECEF position [m] of the n-vector ``n_E`` at depth ``z`` (:func:`navlab.nvector.
    n_EB_E2p_EB_E`)."""
    p[0], p[1], p[2] = n2p_point(n_E[0], n_E[1], n_E[2], z, a, f)


@numba.njit(cache=True)
def dp_dn(n_E, z, a, e2, J):
    """∂p_EB_E/∂n_EB_E (3, 3) [m] at fixed depth (``models._geometry.dp_dn``)."""
    nz = n_E[2]
    W2 = 1.0 - e2 * nz * nz
    Nr = a / math.sqrt(W2)
    h = -z
    for i in range(3):
        for j in range(3):
            J[i, j] = 0.0
    J[0, 0] = Nr + h
    J[1, 1] = Nr + h
    J[2, 2] = Nr * (1.0 - e2) + h
    c = Nr * e2 * nz / W2
    J[0, 2] += c * n_E[0]
    J[1, 2] += c * n_E[1]
    J[2, 2] += c * (1.0 - e2) * nz


@numba.njit(cache=True)
def sensor_position(nom, l, a, f, p, Hpos, Hatt):
    """``p_ES_E = p_EB_E + R_EB l`` [m] (3,) and its Jacobians ``∂/∂pos`` (from
    ``δn_E = R_EL (e3 × δθ)``, ``∂p/∂z = −n``) and ``∂/∂att = −S(R_EB l) R_EL``."""
    R_EL = np.empty((3, 3))
    R_LB = np.empty((3, 3))
    R_EB = np.empty((3, 3))
    n = np.empty(3)
    frames(nom, R_EL, R_LB, R_EB, n)
    z = nom[9]
    p_EB_E(n, z, a, f, p)
    Rl = np.empty(3)
    mv(R_EB, l, Rl)
    for i in range(3):
        p[i] += Rl[i]
    e2 = f * (2.0 - f)
    J = np.empty((3, 3))
    dp_dn(n, z, a, e2, J)
    # δn_E = R_EL [−δθ_y, δθ_x, 0]: columns of R_EL S(e3)[:, :2]
    for i in range(3):
        c0 = J[i, 0] * R_EL[0, 1] + J[i, 1] * R_EL[1, 1] + J[i, 2] * R_EL[2, 1]
        c1 = J[i, 0] * R_EL[0, 0] + J[i, 1] * R_EL[1, 0] + J[i, 2] * R_EL[2, 0]
        Hpos[i, 0] = c0
        Hpos[i, 1] = -c1
        Hpos[i, 2] = -n[i]
    S = np.empty((3, 3))
    skew(Rl, S)
    for i in range(3):
        for j in range(3):
            Hatt[i, j] = -(S[i, 0] * R_EL[0, j] + S[i, 1] * R_EL[1, j] + S[i, 2] * R_EL[2, j])


@numba.njit(cache=True)
def R_EN(n_E, R):
    """North-east-down axes at ``n_E`` (:func:`navlab.nvector.n_E2R_EN`; at the exact poles
    north along the meridian of longitude 0)."""
    nx, ny, nz, ex, ey = ned_axes_point(n_E[0], n_E[1], n_E[2])
    R[0, 0], R[1, 0], R[2, 0] = nx, ny, nz
    R[0, 1], R[1, 1], R[2, 1] = ex, ey, 0.0
    R[0, 2], R[1, 2], R[2, 2] = -n_E[0], -n_E[1], -n_E[2]


# --------------------------------------------------------------------------- small algebra


@numba.njit(cache=True)
def mm(A, B, C):
    """``C = A B`` (3×3)."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@numba.njit(cache=True)
def mtm(A, B, C):
    """``C = Aᵀ B`` (3×3)."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]


@numba.njit(cache=True)
def mmt(A, B, C):
    """``C = A Bᵀ`` (3×3)."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[j, 0] + A[i, 1] * B[j, 1] + A[i, 2] * B[j, 2]


@numba.njit(cache=True)
def cross(a, b, out):
    """``out = a × b``."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True)
def put(H, r0, c0, A):
    """``H[r0:r0 + m, c0:c0 + k] = A`` (A (m, k)); nothing if ``c0 < 0`` (column absent)."""
    if c0 < 0:
        return
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            H[r0 + i, c0 + j] = A[i, j]


@numba.njit(cache=True)
def wrap(x):
    """Angle wrapped to (−π, π] [rad] (``models.base.wrap_angle``)."""
    return x - 2.0 * math.pi * math.ceil((x - math.pi) / (2.0 * math.pi))


# --------------------------------------------------------------------------- gyro blocks

#: nominal offsets of the gyro compensation (``processing._kernels``: ``IMU_SG``, ``IMU_MG``)
_SG, _MG = 28, 34
#: misalignment angle k tilts axis _MI[k, 0] towards _MI[k, 1] (``ins.strapdown``)
_MI = np.array(((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)), dtype=np.int64)


@numba.njit(cache=True)
def gyro_inverse(nom, Ai):
    """``A_g⁻¹ = (I + diag(ŝ_g) + M_g)⁻¹`` (3, 3) of the nominal compensation (exactly
    ``diag(1/(1 + ŝ_g))`` without misalignment)."""
    A = np.zeros((3, 3))
    anym = False
    for i in range(3):
        A[i, i] = 1.0 + nom[_SG + i]
    for k in range(6):
        A[_MI[k, 0], _MI[k, 1]] = nom[_MG + k]
        anym = anym or nom[_MG + k] != 0.0
    if not anym:
        for i in range(3):
            for j in range(3):
                Ai[i, j] = 1.0 / A[i, i] if i == j else 0.0
        return
    det = (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
           - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
           + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))
    for i in range(3):
        for j in range(3):
            i1, i2 = (j + 1) % 3, (j + 2) % 3
            j1, j2 = (i + 1) % 3, (i + 2) % 3
            Ai[i, j] = (A[i1, j1] * A[i2, j2] - A[i1, j2] * A[i2, j1]) / det


@numba.njit(cache=True)
def add_gyro_columns(nom, w, D, cols, H):
    """Gyro-block columns of ``H``: ``D ∂ω_IB_B,true/∂δx_k`` for ``k`` = gyro_bias,
    gyro_scale, gyro_misalignment at the column offsets ``cols`` (3,) (floats, < 0: absent).

    ``ω_true = A_g⁻¹ (ω_raw − b_g)`` with the true compensation, so at the compensated rate
    ``w``: ``∂ω/∂δb_g = −A⁻¹``, ``∂ω/∂δs_g = −A⁻¹ diag(w)``, ``∂ω/∂δm_ij = −A⁻¹ e_i w_j``.
    ``D`` (m, 3) = ``∂h/∂ω_IB_B``."""
    if cols[0] < 0 and cols[1] < 0 and cols[2] < 0:
        return
    Ai = np.empty((3, 3))
    gyro_inverse(nom, Ai)
    DA = np.empty((D.shape[0], 3))
    for r in range(D.shape[0]):
        for j in range(3):
            DA[r, j] = -(D[r, 0] * Ai[0, j] + D[r, 1] * Ai[1, j] + D[r, 2] * Ai[2, j])
    cb, cs, cm = int(cols[0]), int(cols[1]), int(cols[2])
    for r in range(D.shape[0]):
        for j in range(3):
            if cb >= 0:
                H[r, cb + j] = DA[r, j]
            if cs >= 0:
                H[r, cs + j] = DA[r, j] * w[j]
        if cm >= 0:
            for k in range(6):
                H[r, cm + k] = DA[r, _MI[k, 0]] * w[_MI[k, 1]]


# --------------------------------------------------------------------------- sensor point


@numba.njit(cache=True)
def sensor_velocity(nom, w, l, v, Hvel, Hatt, Dw):
    """``v_ES_E = v_EB_E + R_EB (ω_IB_B × l) − ω_IE_E × (R_EB l)`` [m/s] (3,) at the
    compensated rate ``w`` (from ``ω_EB_B = ω_IB_B − R_BE ω_IE_E``) and its Jacobians
    ``∂/∂vel = R_EL``, ``∂/∂att = (−S(R_EB(ω × l)) + S(ω_IE) S(R_EB l)) R_EL``,
    ``Dw = ∂v/∂ω_IB_B = −R_EB S(l)`` (no ``pos`` dependence: ``v_EB_E`` and ``R_EB`` are kept
    by the position ⊕)."""
    R_EL = np.empty((3, 3))
    R_LB = np.empty((3, 3))
    R_EB = np.empty((3, 3))
    n = np.empty(3)
    frames(nom, R_EL, R_LB, R_EB, n)
    vL = np.empty(3)
    for i in range(3):
        vL[i] = nom[10 + i]
    vE = np.empty(3)
    mv(R_EL, vL, vE)
    wl = np.empty(3)
    cross(w, l, wl)
    Rwl = np.empty(3)
    mv(R_EB, wl, Rwl)
    Rl = np.empty(3)
    mv(R_EB, l, Rl)
    v[0] = vE[0] + Rwl[0] + W_IE * Rl[1]
    v[1] = vE[1] + Rwl[1] - W_IE * Rl[0]
    v[2] = vE[2] + Rwl[2]
    S1 = np.empty((3, 3))
    skew(Rwl, S1)
    S2 = np.empty((3, 3))
    skew(Rl, S2)
    # S(ω_IE) S(R_EB l) with S(ω_IE) = W_IE [[0, −1, 0], [1, 0, 0], [0, 0, 0]]
    M = np.empty((3, 3))
    for j in range(3):
        M[0, j] = -S1[0, j] - W_IE * S2[1, j]
        M[1, j] = -S1[1, j] + W_IE * S2[0, j]
        M[2, j] = -S1[2, j]
    mm(M, R_EL, Hatt)
    for i in range(3):
        for j in range(3):
            Hvel[i, j] = R_EL[i, j]
    Sl = np.empty((3, 3))
    skew(l, Sl)
    mm(R_EB, Sl, Dw)
    for i in range(3):
        for j in range(3):
            Dw[i, j] = -Dw[i, j]


@numba.njit(cache=True)
def sensor_depth(nom, l, a, f, n_S, Hpos, Hatt):
    """Depth ``z_ES`` [m] of the sensor point ``p_ES_E = p_EB_E + R_EB l`` (exact n-vector
    depth) and its gradients (3,) ``∂z/∂pos``, ``∂z/∂att``: the gradient of the geodetic depth
    w.r.t. the ECEF point is exactly ``−n_ES_E`` (written to ``n_S``)."""
    p = np.empty(3)
    Hp = np.empty((3, 3))
    Ha = np.empty((3, 3))
    sensor_position(nom, l, a, f, p, Hp, Ha)
    nx, ny, nz, z = p2n_point(p[0], p[1], p[2], a, f)
    n_S[0], n_S[1], n_S[2] = nx, ny, nz
    for j in range(3):
        Hpos[j] = -(nx * Hp[0, j] + ny * Hp[1, j] + nz * Hp[2, j])
        Hatt[j] = -(nx * Ha[0, j] + ny * Ha[1, j] + nz * Ha[2, j])
    return z


@numba.njit(cache=True)
def n_frame(nom, R_EN_, R_NL, Phi):
    """The north-east-down frame at B: ``R_EN``, ``R_NL = R_ENᵀ R_EL`` and ``Φ`` (3, 2), the
    first-order rotation of N with the position error: ``R_EN(true) = R_EN exp(S(Φ [δθ_x,
    δθ_y]))``, ``Φ = T R_NL[:, :2]``, ``T = I`` except ``T[2, 0] = −tan(lat)`` (N turns
    about the vertical by ``−sin(lat) δλ``). Undefined at the exact poles (an error)."""
    R_EL = np.empty((3, 3))
    nav_R(nom, 0, R_EL)
    nn = math.sqrt(R_EL[0, 2] ** 2 + R_EL[1, 2] ** 2 + R_EL[2, 2] ** 2)
    n = np.empty(3)
    for i in range(3):
        n[i] = -R_EL[i, 2] / nn
    R_EN(n, R_EN_)
    mtm(R_EN_, R_EL, R_NL)
    hor = math.sqrt(n[0] * n[0] + n[1] * n[1])
    if hor == 0.0:
        raise ValueError("the north-east-down frame is undefined at the exact poles")
    t = n[2] / hor
    for j in range(2):
        Phi[0, j] = R_NL[0, j]
        Phi[1, j] = R_NL[1, j]
        Phi[2, j] = R_NL[2, j] - t * R_NL[0, j]
