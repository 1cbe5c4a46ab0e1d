"""Compiled inner loop of the strapdown navigation equations (numba).

State per sample: ``R_EL`` (3×3), depth ``z_EB`` [m], ``v_EB_L`` [m/s], ``R_LB`` (3×3). One
call integrates a whole block of IMU increments; nothing here allocates per sample. The
algorithm is documented in ``docs/navigation_equations.md``:

* body attitude: rotation vector ``φ = Δθ + c·(Δθ_prev × Δθ)`` (two-sample coning with the
  previous interval, ``c = T²/(6 T_p (T_p + T))``, = 1/12 for equal intervals);
* specific-force increment: ``∫R_LB f dt`` exact to second order in the body and frame
  rotations (``R[Δv + ½Δθ×Δv + ⅙Δθ×(Δθ×Δv)] − ½ζ×RΔv − ⅓ζ×R(Δθ×Δv) + ⅙ζ×(ζ×RΔv)``) plus
  two-sample sculling ``c·R(Δθ_prev × Δv + Δv_prev × Δθ)``;
* the slow terms (Earth rate, transport rate, gravity, Coriolis) at the interval midpoint,
  found by one predictor step: second order, no forward/backward-Euler bias;
* ``R_LB ← exp(−S(ζ)) R_LB exp(S(φ))``, ``R_EL ← R_EL exp(S(ξ))``, ``ζ = ω_IL_L Δt``,
  ``ξ = ω_EL_L Δt`` (wander azimuth: ``ω_EL_L`` has no vertical component);
* rotations applied as small increments ``R + R·(exp(S(φ)) − I)`` (no systematic rounding);
* first-order orthonormalisation of ``R_LB`` and ``R_EL`` every 100 samples
  when it exceeds 1e-14.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab._geodesy_kernels import normal_gravity_scalar

#: number of accumulator slots filled by :func:`nav_loop` (see ``strapdown.Accumulated``)
N_ACC = 1 + 3 + 3 + 9 + 3 + 9 + 9 + 27 + 27


@numba.njit(cache=True)
def gravity(nz, height):
    """WGS-84 normal gravity magnitude [m/s²]; ``nz`` = sin(latitude), ``height`` [m]."""
    return normal_gravity_scalar(nz * nz, height)


@numba.njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True)
def _rotvec2Rm1(th, A):
    """``A = exp(S(th)) − I`` (Rodrigues, series for small angles), without forming I.

    Updates are applied as ``R + R·A`` so that, e.g. for a static vehicle, the nearly
    cancelling body and frame rotations do not leave systematic rounding in R every sample.
    """
    a2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    if a2 < 1e-8:
        s1 = 1.0 - a2 / 6.0 + a2 * a2 / 120.0
        c1 = 0.5 - a2 / 24.0 + a2 * a2 / 720.0
    else:
        a = math.sqrt(a2)
        s1 = math.sin(a) / a
        h = math.sin(0.5 * a)
        c1 = 2.0 * h * h / a2
    x, y, z = th[0], th[1], th[2]
    A[0, 0] = -c1 * (y * y + z * z)
    A[1, 1] = -c1 * (x * x + z * z)
    A[2, 2] = -c1 * (x * x + y * y)
    A[0, 1] = -s1 * z + c1 * x * y
    A[1, 0] = s1 * z + c1 * x * y
    A[0, 2] = s1 * y + c1 * x * z
    A[2, 0] = -s1 * y + c1 * x * z
    A[1, 2] = -s1 * x + c1 * y * z
    A[2, 1] = s1 * x + c1 * y * z


@numba.njit(cache=True)
def _matmul(A, B, C):
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@numba.njit(cache=True)
def _matmul_tn(A, B, C):
    """C = Aᵀ B."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]


@numba.njit(cache=True)
def _matvec(A, x, y):
    for i in range(3):
        y[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]


@numba.njit(cache=True)
def _orthonormalize(R, tmp, r):
    """First-order polar step ``R ← R − ½ R (RᵀR − I)`` (quadratic convergence).

    Skipped while ``|RᵀR − I| ≤ 1e-14``: at the rounding floor the step would only add
    rounding of its own, systematically so for a repeated (e.g. static) state.
    """
    _matmul_tn(R, R, tmp)
    emax = 0.0
    for i in range(3):
        tmp[i, i] -= 1.0
        for j in range(3):
            emax = max(emax, abs(tmp[i, j]))
    if emax <= 1e-14:
        return
    _matmul(R, tmp, r)
    for i in range(3):
        for j in range(3):
            R[i, j] -= 0.5 * r[i, j]


@numba.njit(cache=True)
def curvature_terms(nz, z, a, e2):
    """``(N + h, c)`` of the regular curvature operator ``K_L = P/(N+h) + c·h_L h_Lᵀ``:
    ``nz`` = the n-vector's z component (−R_EL[2, 2]), ``z`` depth [m], ``c = a e²/(W³ (M+h)
    (N+h))`` with ``W² = 1 − e² nz²``. Real or complex (complex-step derivatives)."""
    h = -z
    W2 = 1.0 - e2 * nz * nz
    W = np.sqrt(W2)
    Nh = a / W + h
    Mh = a * (1.0 - e2) / (W2 * W) + h
    return Nh, a * e2 / (W2 * W * Mh * Nh)


@numba.njit(cache=True)
def slow_terms(R_EL, z, v, a, e2, omega_ie, rho, w_ie, g_L):
    """Transport rate ``rho`` = ω_EL_L, Earth rate ``w_ie`` = ω_IE_L and gravity ``g_L``.

    Regular curvature operator (no 1/cos(lat)): ``K_L = P/(N+h) + c·h_L h_Lᵀ`` with
    ``h_L = [R_EL[2,0], R_EL[2,1], 0]`` (the polar axis projected on the horizontal plane),
    ``c = a e²/(W³ (M+h)(N+h))``; ``ω_EL_L = (K_L v) × e3``.
    """
    Nh, c = curvature_terms(-R_EL[2, 2], z, a, e2)
    hx = R_EL[2, 0]
    hy = R_EL[2, 1]
    hv = c * (hx * v[0] + hy * v[1])
    kx = v[0] / Nh + hv * hx
    ky = v[1] / Nh + hv * hy
    rho[0] = ky
    rho[1] = -kx
    rho[2] = 0.0
    w_ie[0] = omega_ie * R_EL[2, 0]
    w_ie[1] = omega_ie * R_EL[2, 1]
    w_ie[2] = omega_ie * R_EL[2, 2]
    g_L[0] = 0.0
    g_L[1] = 0.0
    g_L[2] = gravity(-R_EL[2, 2], -z)


@numba.njit(cache=True)
def _sf_increment(uL, wL, yL, sL, zeta, t1, t2, t3, out):
    """``∫R_LB f dt`` over the interval, exact to second order in the body and L rotations.

    ``u + ½w + y/6 − ½ζ×u − ⅓ζ×w + ⅙ζ×(ζ×u) + s`` with ``u = R Δv``, ``w = R(Δθ×Δv)``,
    ``y = R(Δθ×(Δθ×Δv))``, ``s`` = sculling (R = R_LB at the start, ζ = ∫ω_IL_L dt).
    """
    _cross(zeta, uL, t1)
    _cross(zeta, t1, t2)
    _cross(zeta, wL, t3)
    for i in range(3):
        out[i] = (uL[i] + 0.5 * wL[i] + sL[i]) + ((yL[i] + t2[i]) / 6.0 - 0.5 * t1[i] - t3[i] / 3.0)


@numba.njit(cache=True)
def nav_loop(
    R_EL, z, v, R_LB, prev, dt, dtheta, dv, comp, a, e2, omega_ie, flags, hold_z,
    out_every, out_R_EL, out_z, out_v, out_R_LB, acc, out_mask,
):
    """Integrate all samples; state arrays ``R_EL, z (1,), v, R_LB, prev (7,)`` updated in place.

    ``prev`` = [Δθ_prev (3), Δv_prev (3), Δt_prev] of compensated increments (Δt_prev = 0: none).
    ``comp`` = [b_g (3), b_a (3), s_g (3), s_a (3), A_g⁻¹ (9), A_a⁻¹ (9)] (30,):
    ``Δθ = (Δθ_raw − b_g Δt)/(1 + s_g)`` etc., or ``Δθ = A_g⁻¹ (Δθ_raw − b_g Δt)`` when
    ``A_g⁻¹`` = (I + S_g + M_g)⁻¹ has off-diagonal elements (misalignment compensation).
    ``flags`` = [coning, sculling, hold]; with ``hold`` the depth is taken from ``hold_z[k]`` and
    the vertical velocity from its differences. Every ``out_every``-th state goes to ``out_*``
    (``out_every = 0``: none; ``out_every < 0``: the states after the samples where
    ``out_mask`` (n,) is non-zero). ``acc`` (N_ACC,) accumulates, see ``strapdown.Accumulated``.
    """
    n = dt.shape[0]
    coning = flags[0] != 0
    sculling = flags[1] != 0
    hold = flags[2] != 0
    dth = np.empty(3)
    dvk = np.empty(3)
    phi = np.empty(3)
    dvb = np.empty(3)
    tmp3 = np.empty(3)
    tmp3b = np.empty(3)
    dvL = np.empty(3)
    uL = np.empty(3)
    wL = np.empty(3)
    yL = np.empty(3)
    sL = np.empty(3)
    tmp3c = np.empty(3)
    tmp3d = np.empty(3)
    rho = np.empty(3)
    w_ie = np.empty(3)
    g_L = np.empty(3)
    v_mid = np.empty(3)
    zeta = np.empty(3)
    xi = np.empty(3)
    Rx = np.empty((3, 3))
    Rt = np.empty((3, 3))
    R_EL_mid = np.empty((3, 3))
    R_LB0 = np.empty((3, 3))
    tmpm = np.empty((3, 3))
    Bm = np.empty((3, 3))
    x_raw = np.empty(3)
    Ainv_g = comp[12:21].reshape(3, 3)
    Ainv_a = comp[21:30].reshape(3, 3)
    full_g = False
    full_a = False
    for i in range(3):
        for j in range(3):
            if i != j:
                full_g = full_g or Ainv_g[i, j] != 0.0
                full_a = full_a or Ainv_a[i, j] != 0.0
    j_out = 0
    n_since = 0
    ortho_every = 100
    for k in range(n):
        T = dt[k]
        if full_g:
            for i in range(3):
                x_raw[i] = dtheta[k, i] - comp[i] * T
            _matvec(Ainv_g, x_raw, dth)
        else:
            for i in range(3):
                dth[i] = (dtheta[k, i] - comp[i] * T) / (1.0 + comp[6 + i])
        if full_a:
            for i in range(3):
                x_raw[i] = dv[k, i] - comp[3 + i] * T
            _matvec(Ainv_a, x_raw, dvk)
        else:
            for i in range(3):
                dvk[i] = (dv[k, i] - comp[3 + i] * T) / (1.0 + comp[9 + i])
        Tp = prev[6]
        c = T * T / (6.0 * Tp * (Tp + T)) if Tp > 0.0 else 0.0
        # body rotation vector with coning correction
        for i in range(3):
            phi[i] = dth[i]
        if coning and c != 0.0:
            _cross(prev[0:3], dth, tmp3)
            for i in range(3):
                phi[i] += c * tmp3[i]
        # specific-force increment: u = R Δv, w = R(Δθ×Δv), y = R(Δθ×(Δθ×Δv)), sculling
        _matvec(R_LB, dvk, uL)
        _cross(dth, dvk, tmp3)
        _matvec(R_LB, tmp3, wL)
        _cross(dth, tmp3, tmp3b)
        _matvec(R_LB, tmp3b, yL)
        for i in range(3):
            dvb[i] = 0.0
        if sculling and c != 0.0:
            _cross(prev[0:3], dvk, tmp3)
            _cross(prev[3:6], dth, tmp3b)
            for i in range(3):
                dvb[i] = c * (tmp3[i] + tmp3b[i])
        _matvec(R_LB, dvb, sL)
        # predictor with start-of-interval slow terms
        slow_terms(R_EL, z[0], v, a, e2, omega_ie, rho, w_ie, g_L)
        for i in range(3):
            zeta[i] = (w_ie[i] + rho[i]) * T
        _sf_increment(uL, wL, yL, sL, zeta, tmp3, tmp3c, tmp3d, dvL)
        for i in range(3):
            tmp3[i] = 2.0 * w_ie[i] + rho[i]
        _cross(tmp3, v, tmp3b)
        for i in range(3):
            v_mid[i] = v[i] + 0.5 * (dvL[i] + (g_L[i] - tmp3b[i]) * T)
        z_mid = z[0] + 0.5 * T * 0.5 * (v[2] + v_mid[2])
        slow_terms(R_EL, z_mid, v_mid, a, e2, omega_ie, rho, w_ie, g_L)
        for i in range(3):
            xi[i] = 0.5 * T * rho[i]
        _rotvec2Rm1(xi, Rx)
        _matmul(R_EL, Rx, R_EL_mid)
        for i in range(3):
            for j in range(3):
                R_EL_mid[i, j] += R_EL[i, j]
        # corrector: slow terms at the midpoint
        slow_terms(R_EL_mid, z_mid, v_mid, a, e2, omega_ie, rho, w_ie, g_L)
        for i in range(3):
            zeta[i] = (w_ie[i] + rho[i]) * T
            xi[i] = rho[i] * T
            tmp3[i] = 2.0 * w_ie[i] + rho[i]
        _cross(tmp3, v_mid, tmp3b)
        _sf_increment(uL, wL, yL, sL, zeta, tmp3, tmp3c, tmp3d, dvL)
        vz_old = v[2]
        for i in range(3):
            v[i] = v[i] + ((dvL[i] + g_L[i] * T) - tmp3b[i] * T)
        if hold:
            v[2] = (hold_z[k] - z[0]) / T
            z[0] = hold_z[k]
        else:
            z[0] = z[0] + 0.5 * T * (vz_old + v[2])
        # position (wander-azimuth frame) and attitude
        _rotvec2Rm1(xi, Rx)
        _matmul(R_EL, Rx, Rt)
        for i in range(3):
            for j in range(3):
                R_EL[i, j] += Rt[i, j]
        # R_LB ← (I + B) R_LB (I + A) = R_LB + (R_LB A + B R_LB + B R_LB A)
        for i in range(3):
            for j in range(3):
                R_LB0[i, j] = R_LB[i, j]
        _rotvec2Rm1(phi, Rx)
        for i in range(3):
            tmp3[i] = -zeta[i]
        _rotvec2Rm1(tmp3, Bm)
        _matmul(R_LB0, Rx, Rt)  # R A
        _matmul(Bm, R_LB0, tmpm)  # B R
        _matmul(Bm, Rt, R_EL_mid)  # B R A
        for i in range(3):
            for j in range(3):
                R_LB[i, j] += (Rt[i, j] + tmpm[i, j]) + R_EL_mid[i, j]
        n_since += 1
        if n_since >= ortho_every:
            _orthonormalize(R_LB, tmpm, Rt)
            _orthonormalize(R_EL, tmpm, Rt)
            n_since = 0
        # accumulators for covariance propagation (attitude at the interval midpoint ≈ mean)
        acc[0] += T
        for i in range(3):
            acc[1 + i] += dth[i]
            acc[4 + i] += dvk[i]
            acc[16 + i] += dvL[i]
        for i in range(3):
            for j in range(3):
                Rm = 0.5 * (R_LB0[i, j] + R_LB[i, j])
                acc[7 + 3 * i + j] += Rm * T
                acc[19 + 3 * i + j] += Rm * dvk[j]
                acc[28 + 3 * i + j] += Rm * dth[j]
                for m in range(3):
                    acc[37 + 9 * i + 3 * j + m] += Rm * dvk[m]
                    acc[64 + 9 * i + 3 * j + m] += Rm * dth[m]
        for i in range(3):
            prev[i] = dth[i]
            prev[3 + i] = dvk[i]
        prev[6] = T
        if (out_every > 0 and (k + 1) % out_every == 0) or (out_every < 0 and out_mask[k]):
            for i in range(3):
                out_v[j_out, i] = v[i]
                for j in range(3):
                    out_R_EL[j_out, i, j] = R_EL[i, j]
                    out_R_LB[j_out, i, j] = R_LB[i, j]
            out_z[j_out] = z[0]
            j_out += 1
