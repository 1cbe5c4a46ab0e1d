"""Outlier gating with fault detection and exclusion, and the re-admission of a stream.

The χ² gate of :meth:`KalmanFilter.update` rejects a sample whose normalised innovation
``NIS = νᵀS⁻¹ν`` exceeds ``χ²_m(p)``. A rejection has two possible causes: the sample is wrong
(a wild point), or the filter is wrong (its prior is over-confident, e.g. after an outage with
heavy-tailed real INS errors, or the sensor's datum stepped). The gate alone cannot tell them
apart, and treating a wrong filter as a wild point locks the stream out: the unaided INS drifts,
the next innovations are larger still, and the filter diverges.

:class:`GateMonitor` (one per filter run) keeps, per stream, the run of consecutive rejected
samples and decides (``docs/estimator.md``, "Outliers and gate recovery"):

* **wild point / burst** — the rejected innovations do not agree with each other: keep
  rejecting (every rejection recorded);
* **the filter is wrong** — the last ``confirm`` rejected innovations lie on a common linear
  trend within their measurement noise ``R`` (:func:`trend_test`): the sensors agree with each
  other and only the filter disagrees. The current sample is re-admitted;
* **backstop** — a stream rejected for ``recovery_s`` (at least ``confirm`` samples) is
  re-admitted whatever the trend test says, so a lock-out is always bounded.

A re-admitted sample is processed with a consistent model. ``λ`` is the covariance-matching
inflation of the sample, ``νᵀ(λ H P Hᵀ + R)⁻¹ν = m`` (:func:`matching_inflation`). The fit's
rate (:func:`trend_fit`) tells which model failed:

* **drift** (significant rate; the filter ran away from a consistent sensor): the prior is
  over-confident by λ in the measured subspace. The sample is processed with ``R/λ``
  (``Readmission.R_factor``; the gain of the prior ``P + (λ−1) P Hᵀ(HPHᵀ)⁻¹H P`` with R), and
  :func:`drift_posterior_noise` ``D`` then raises the posterior to that model's, in a
  zero-length epoch (so the smoother, exact for it, keeps bridging the outage);
* **step** (no significant rate; the sensor's datum moved): a jump of the measured states, as
  process noise of the epoch ``H Q Hᵀ = (λ−1) H P Hᵀ`` spread without P's correlations
  (:func:`jump_noise`) — stored in the epoch's prior, so the smoother is consistent and does
  not smear the step backwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from navlab.estimation.chi2 import chi2_ppf

Array = NDArray[np.float64]

__all__ = ["GateCheck", "GateMonitor", "Readmission", "drift_posterior_noise", "jump_noise",
           "matching_inflation", "trend_fit", "trend_test"]

#: a confirmed run whose fitted rate is below this χ²_m quantile is a step of the sensor (jump
#: noise); above it the filter has drifted away (R deflated by λ)
STEP_RATE_PROB = 0.99
#: largest R deflation of a drift re-admission (keeps S well conditioned)
R_SCALE_MAX = 1e6
#: largest prior inflation of a re-admission (numerical safety; 1e12 = a factor 1e6 in σ)
LAMBDA_MAX = 1e12


@dataclass(frozen=True)
class GateCheck:
    """What the gate saw for one rejected sample: stream ``name``, time ``t`` [s], innovation
    ``nu`` (m,), its covariance ``S`` (m, m), ``H`` (m, n), ``R`` (m, m), the prior ``P``
    (n, n), ``nis``, the gate ``threshold``, and ``can_inflate`` (no update applied yet at this
    epoch, so process noise may still be added)."""

    name: str
    t: float
    nu: Array
    S: Array
    H: Array
    R: Array
    P: Array
    nis: float
    threshold: float
    can_inflate: bool


@dataclass(frozen=True)
class Readmission:
    """A rejected sample processed after all: ``reason`` ``"trend"`` (the last ``n_rejected``
    rejected samples agree) or ``"timeout"`` (rejected for ``recovery_s``), with ``" step"``
    appended for a step; ``inflation`` λ; ``nis_gate`` the NIS the gate rejected;
    ``n_rejected`` the run length (rejected samples including this one); the process noise
    ``Q`` (n, n) to add at the epoch (a step) or ``None`` (also when read back from a result);
    ``R_factor`` the factor on R (1/λ for a drift)."""

    t: float
    stream: str
    reason: str
    inflation: float
    nis_gate: float
    n_rejected: int
    Q: Array | None = field(repr=False, compare=False)
    R_factor: float = 1.0

    @property
    def lockout(self) -> bool:
        """Re-admitted only by the ``recovery_s`` backstop: the stream stayed locked out."""
        return self.reason.startswith("timeout")


def trend_test(t: Array, nu: Array, R: Array, prob: float) -> tuple[float, float]:
    """``trend_fit`` without the rate: ``(χ², threshold)``."""
    c2, thr, _ = trend_fit(t, nu, R, prob)
    return c2, thr


def trend_fit(t: Array, nu: Array, R: Array, prob: float) -> tuple[float, float, float]:
    """Do innovations ``nu`` (k, m) at times ``t`` (k,) [s] with noise covariances ``R``
    (k, m, m) agree with a common linear trend ``a + b (t − t_k)`` (a constant for k = 2)?

    Weighted least squares over the k samples; returns ``(χ², threshold, rate χ²)`` with the
    threshold ``χ²_{m(k−p)}(prob)`` (p = 2 parameters per component, 1 for k = 2): a
    consistent run has ``χ² ≤ threshold`` with probability ``prob``. ``rate χ²`` is
    ``b̂ᵀ Cov(b̂)⁻¹ b̂`` of the fitted rate (χ²_m if the true rate is zero; 0 for k = 2)."""
    t = np.asarray(t, dtype=float)
    nu = np.asarray(nu, dtype=float)
    R = np.asarray(R, dtype=float)
    k, m = nu.shape
    if k < 2:
        raise ValueError(f"trend_test: needs at least 2 samples, got {k}")
    p = 1 if k == 2 else 2
    tau = t - t[-1]
    N = np.zeros((p * m, p * m))
    b = np.zeros(p * m)
    Wi = np.linalg.inv(R)
    Bs = []
    for i in range(k):
        B = np.eye(m) if p == 1 else np.hstack([np.eye(m), tau[i] * np.eye(m)])
        Bs.append(B)
        N += B.T @ Wi[i] @ B
        b += B.T @ Wi[i] @ nu[i]
    theta = np.linalg.solve(N, b)
    chi2 = 0.0
    for i in range(k):
        r = nu[i] - Bs[i] @ theta
        chi2 += float(r @ Wi[i] @ r)
    rate = 0.0
    if p == 2:  # Cov(θ̂) = N⁻¹: the rate's χ² is b̂ᵀ (N⁻¹)_bb⁻¹ b̂
        C = np.linalg.inv(N)[m:, m:]
        rate = float(theta[m:] @ np.linalg.solve(C, theta[m:]))
    return chi2, chi2_ppf(prob, m * (k - p)), rate


def matching_inflation(nu: Array, A: Array, R: Array, target: float) -> float:
    """The λ ≥ 1 with ``νᵀ (λ A + R)⁻¹ ν = target`` (``A = H P Hᵀ`` the prior's part of the
    innovation covariance): covariance matching of one sample. 1 if the NIS is already
    ≤ target; capped at :data:`LAMBDA_MAX` if no λ reaches it (ν outside the range of A)."""
    nu = np.asarray(nu, dtype=float)
    L = np.linalg.cholesky(np.asarray(R, dtype=float))
    Aw = np.linalg.solve(L, np.linalg.solve(L, A).T)  # L⁻¹ A L⁻ᵀ
    a, U = np.linalg.eigh(0.5 * (Aw + Aw.T))
    a = np.maximum(a, 0.0)
    u2 = (U.T @ np.linalg.solve(L, nu)) ** 2

    def f(lam: float) -> float:
        return float(np.sum(u2 / (lam * a + 1.0)))

    if f(1.0) <= target:
        return 1.0
    if f(LAMBDA_MAX) > target:
        return LAMBDA_MAX
    lo, hi = 0.0, np.log(LAMBDA_MAX)  # bisection in log λ; f decreases monotonically
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if f(np.exp(mid)) > target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-10:
            break
    return float(np.exp(hi))


def jump_noise(P: Array, H: Array, lam: float) -> Array:
    """Process noise of a jump seen by the measurement, ``H Q Hᵀ = (λ−1) H P Hᵀ``, spread
    over the states in proportion to their variance ``W = diag(P)`` and without using their
    correlations: ``Q = W Hᵀ M (λ−1)(H P Hᵀ) Mᵀ H W`` with ``M = (H W Hᵀ)⁻¹`` (n, n). For a
    position fix nearly all of it falls on the position states: a step, not a drift."""
    W = np.diag(np.diag(P))
    HW = H @ W
    Mi = np.linalg.pinv(HW @ H.T, hermitian=True)
    G = HW.T @ Mi
    Q = (lam - 1.0) * G @ (H @ P @ H.T) @ G.T
    return 0.5 * (Q + Q.T)


def drift_posterior_noise(P: Array, H: Array, R: Array, lam: float) -> Array:
    """What a drift re-admission adds after its ``R/λ`` update (n, n):
    ``D = (λ−1) P Hᵀ (A + λ A R⁻¹ A)⁻¹ H P`` with ``A = H P Hᵀ``. The ``R/λ`` posterior plus D
    is the posterior of the prior inflated by λ in the measured subspace,
    ``P + (λ−1) P Hᵀ A⁻¹ H P``, updated with ``R`` (docs/estimator.md §8)."""
    PH = P @ H.T
    A = H @ PH
    M = A + lam * A @ np.linalg.solve(R, A)
    D = (lam - 1.0) * PH @ np.linalg.solve(0.5 * (M + M.T), PH.T)
    return 0.5 * (D + D.T)


@dataclass
class _Run:
    t: list[float] = field(default_factory=list)
    nu: list[Array] = field(default_factory=list)
    R: list[Array] = field(default_factory=list)


class GateMonitor:
    """Per-stream fault detection and exclusion around the χ² gate.

    ``confirm``: number of consecutive rejected samples of a stream whose innovations, agreeing
    on a linear trend (:func:`trend_fit` at ``prob``), prove the filter wrong (``None``: no
    trend test); ``recovery_s``: the longest lock-out [s] before a re-admission regardless
    (``None``: none). Pass :meth:`screen` as the ``readmit`` callback of
    :meth:`KalmanFilter.update` and every record to :meth:`observe`; :attr:`readmissions` lists
    every re-admission."""

    def __init__(self, confirm: int | None = 3, recovery_s: float | None = 10.0,
                 prob: float = 0.9999) -> None:
        if confirm is not None and confirm < 2:
            raise ValueError(f"gate confirm must be >= 2 samples (or None), got {confirm}")
        if recovery_s is not None and not recovery_s > 0:
            raise ValueError(f"gate recovery time must be > 0 s (or None), got {recovery_s}")
        if not 0.0 < prob < 1.0:
            raise ValueError(f"trend-test probability must be in (0, 1), got {prob}")
        self.confirm = confirm
        self.recovery_s = recovery_s
        self.prob = prob
        self.readmissions: list[Readmission] = []
        self._runs: dict[str, _Run] = {}

    def rejected_since(self, name: str) -> float | None:
        """Time [s] of the first of the current consecutive rejections of ``name``."""
        run = self._runs.get(name)
        return run.t[0] if run is not None and run.t else None

    def screen(self, check: GateCheck) -> Readmission | None:
        """Called for a sample the gate rejected: a :class:`Readmission` (process it as that
        says) or ``None`` (it stays rejected and joins the stream's run)."""
        run = self._runs.setdefault(check.name, _Run())
        ts = [*run.t, check.t]
        reason = None
        jump = False
        min_n = self.confirm if self.confirm is not None else 2
        if self.confirm is not None and len(ts) >= self.confirm:
            k = self.confirm
            chi2, thr, rate = trend_fit(np.array(ts[-k:]), np.stack([*run.nu, check.nu][-k:]),
                                        np.stack([*run.R, check.R][-k:]), self.prob)
            if chi2 <= thr:
                reason = "trend"
                # no significant rate: the sensor stepped (a jump); else the filter drifted
                jump = k >= 3 and rate <= chi2_ppf(STEP_RATE_PROB, check.nu.size)
        if (reason is None and self.recovery_s is not None and len(ts) >= min_n
                and check.t - ts[0] >= self.recovery_s - 1e-9):
            reason = "timeout"
            if len(ts) >= 3:  # step or drift, judged on the last three samples
                _, _, rate = trend_fit(np.array(ts[-3:]), np.stack([*run.nu, check.nu][-3:]),
                                       np.stack([*run.R, check.R][-3:]), self.prob)
                jump = rate <= chi2_ppf(STEP_RATE_PROB, check.nu.size)
        if reason is None or (jump and not check.can_inflate):
            run.t.append(check.t)
            run.nu.append(np.array(check.nu, dtype=float))
            run.R.append(np.array(check.R, dtype=float))
            return None
        A = check.S - check.R
        lam = matching_inflation(check.nu, A, check.R, float(check.nu.size))
        if jump:  # the sensor stepped: a jump of the measured states (process noise)
            ra = Readmission(check.t, check.name, reason + " step", lam, check.nis, len(ts),
                             jump_noise(check.P, check.H, lam))
        else:  # the model is over-confident by λ: same gains as (P, Q, R/λ)
            ra = Readmission(check.t, check.name, reason, lam, check.nis, len(ts), None,
                             1.0 / min(lam, R_SCALE_MAX))
        self.readmissions.append(ra)
        return ra

    def observe(self, name: str, accepted: bool) -> None:
        """After each update of ``name``: an accepted sample ends the run of rejections."""
        if accepted:
            self._runs.pop(name, None)
