"""Compiled per-epoch linear algebra of the estimator (numba).

* :func:`van_loan_ss` — ``Φ = exp(F Δt)`` and ``Q_d = ∫₀^Δt exp(F s) Q exp(Fᵀ s) ds`` by
  scaling and squaring on the n×n pair instead of the 2n×2n Van Loan exponential: Taylor
  series at ``h = Δt/2^s`` with ``‖F h‖₁ ≤ 1/8`` (order 10: truncation ≤ 3e-14 relative),
  then ``s`` doublings ``Q_d(2h) = Φ(h) Q_d(h) Φ(h)ᵀ + Q_d(h)``, ``Φ(2h) = Φ(h)²`` — the
  same exact quantity as Van Loan (1978) to rounding.
"""

from __future__ import annotations

import numba
import numpy as np

Array = np.ndarray

__all__ = ["van_loan_ss"]

#: Taylor order and the scaled-norm bound of :func:`van_loan_ss`
ORDER = 10
THETA = 0.125


@numba.njit(cache=True)
def van_loan_ss(F: Array, Q: Array, dt: float, Phi: Array, Qd: Array) -> None:
    """Write ``Φ`` and ``Q_d`` (n, n) of ``ẋ = F x + w`` (PSD ``Q``) over ``dt`` [s]."""
    n = F.shape[0]
    nrm = 0.0
    for j in range(n):
        c = 0.0
        for i in range(n):
            c += abs(F[i, j])
        nrm = max(nrm, c)
    nrm *= dt
    s = 0
    while nrm > THETA and s < 200:
        nrm *= 0.5
        s += 1
    h = dt / 2.0**s
    A = np.ascontiguousarray(F * h)
    eye = np.eye(n)
    # Φ(h) by Horner: I + A (I + A/2 (I + A/3 (…)))
    T = eye.copy()
    for j in range(ORDER, 0, -1):
        T = eye + (A @ T) / j
    # Q_d(h) = h Σ_j N_j / (j+1)!,  N_0 = Q, N_{j+1} = A N_j + N_j Aᵀ (N_j symmetric)
    N = np.ascontiguousarray(Q.copy())
    Qs = Q * h
    fact = 1.0
    for j in range(1, ORDER):
        AN = A @ N
        N = AN + AN.T
        fact *= j + 1
        Qs += N * (h / fact)
    Qs = 0.5 * (Qs + Qs.T)
    for _ in range(s):
        Qs = T @ Qs @ T.T + Qs
        Qs = 0.5 * (Qs + Qs.T)
        T = T @ T
    Phi[:, :] = T
    Qd[:, :] = Qs



# --------------------------------------------------------------------------- Kalman filter


@numba.njit(cache=True)
def predict(x, P, Phi, Qd):
    """``δx ← Φ δx``, ``P ← sym(Φ P Φᵀ + sym(Q_d))`` in place."""
    x[:] = Phi @ x
    A = Phi @ P @ Phi.T + 0.5 * (Qd + Qd.T)
    P[:, :] = 0.5 * (A + A.T)


@numba.njit(cache=True)
def cholesky(S, L):
    """Lower Cholesky factor of symmetric ``S`` (m, m) into ``L``; False when S is not
    positive definite (no exception: the caller names the measurement)."""
    m = S.shape[0]
    for i in range(m):
        for j in range(m):
            L[i, j] = 0.0
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    return True


@numba.njit(cache=True)
def innovation(x, P, H, z, R, nu, S):
    """Innovation ``ν = z − H δx`` and its covariance ``S = sym(H P Hᵀ + R)`` (written to
    ``nu``, ``S``); returns ``NIS = νᵀ S⁻¹ ν``, or −1 when S is not positive definite."""
    nu[:] = z - H @ x
    A = H @ P @ H.T + R
    S[:, :] = 0.5 * (A + A.T)
    m = S.shape[0]
    L = np.empty((m, m))
    if not cholesky(S, L):  # the positive-definiteness check
        return -1.0
    return float(nu @ np.linalg.solve(S, nu))  # LU, as the reference implementation


@numba.njit(cache=True)
def linearized_innovation(x, P, cols, Hc, h, z, R, angles, H, nu, S):
    """A model's prediction ``h`` and Jacobian columns ``Hc`` (m, k) → the full ``H`` (m, n)
    (column ``j`` of ``Hc`` to state ``cols[j]``, dropped when −1), the residual ``z − h``
    (components where ``angles`` is non-zero wrapped to (−π, π]) and :func:`innovation`;
    returns the NIS (−1: S not positive definite)."""
    m = h.shape[0]
    for i in range(m):
        for j in range(H.shape[1]):
            H[i, j] = 0.0
    for j in range(cols.shape[0]):
        c = cols[j]
        if c >= 0:
            for i in range(m):
                H[i, c] = Hc[i, j]
    r = np.empty(m)
    for i in range(m):
        d = z[i] - h[i]
        if angles[i]:
            d = d - 2.0 * np.pi * np.ceil((d - np.pi) / (2.0 * np.pi))
        r[i] = d
    return innovation(x, P, H, r, R, nu, S)


@numba.njit(cache=True)
def joseph(x, P, H, nu, S, R):
    """The update in place: ``K = (S⁻¹ H P)ᵀ``, ``δx += K ν``,
    ``P ← sym((I − K H) P (I − K H)ᵀ + K R Kᵀ)``."""
    K = np.linalg.solve(S, H @ P).T
    x += K @ nu
    n = P.shape[0]
    A = np.eye(n) - K @ H
    B = A @ P @ A.T + K @ R @ K.T
    P[:, :] = 0.5 * (B + B.T)


@numba.njit(cache=True)
def reset(x, P, G):
    """Full feedback in place: ``δx ← 0``, ``P ← sym(G P Gᵀ)``."""
    x[:] = 0.0
    A = G @ P @ G.T
    P[:, :] = 0.5 * (A + A.T)
