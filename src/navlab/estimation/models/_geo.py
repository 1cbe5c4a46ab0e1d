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

from navlab._geodesy_kernels import n2p_point, ned_axes_point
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
