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

