"""Outlier gating, fault detection and exclusion, and re-admission (navlab.estimation.gating).

Unit level: the trend test's χ² statistic against its distribution (Monte Carlo), the
covariance-matching inflation against its defining equation, the jump noise against its
closed-form properties, the scale identity behind the drift re-admission, the monitor's
decisions, and the filter/smoother consistency of both re-admissions (the same as adding the
noise in ``predict`` or using R/λ). Estimator level
(simulated car, tactical IMU, 1 Hz GNSS): a burst of wild points stays rejected, a genuine
step is followed after ``gate_confirm`` samples. Real data (drive_0708, skipped without it):
the gate on at noise factors 1–30 without divergence, and the acceptance figures with it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from navlab.estimation import ErrorState, KalmanFilter, random_walk, rts_smooth
from navlab.estimation.gating import (
    GateCheck,
    GateMonitor,
    Readmission,
    jump_noise,
    matching_inflation,
    trend_test,
)
from navlab.processing.config import parse_config
from navlab.processing.pipeline import run_estimator

RNG = np.random.default_rng


# ------------------------------------------------------------------------------- unit level


def test_trend_test_statistic_is_chi2_for_a_linear_run():
    """Linear trend + Gaussian noise with per-sample R: χ² has mean m(k−2); the mean of 4000
    draws lies within 5 standard errors (√(2·dof/N)); the 1 − prob tail is respected."""
    rng = RNG(1)
    k, m, N = 4, 3, 4000
    t = np.array([0.0, 0.25, 0.5, 1.0])
    R = np.stack([np.diag(rng.uniform(0.5, 2.0, m)) ** 2 for _ in range(k)])
    L = np.linalg.cholesky(R)
    stats = []
    for _ in range(N):
        a, b = rng.normal(0, 50, m), rng.normal(0, 20, m)
        nu = a + t[:, None] * b + np.einsum("kij,kj->ki", L, rng.normal(size=(k, m)))
        c2, thr = trend_test(t, nu, R, 0.99)
        stats.append(c2)
    stats = np.array(stats)
    dof = m * (k - 2)
    assert thr == pytest.approx(chi2.ppf(0.99, dof))
    assert abs(stats.mean() - dof) < 5 * np.sqrt(2 * dof / N)
    frac = np.mean(stats > thr)  # binomial: 0.01 ± 5·√(0.01·0.99/N)
    assert abs(frac - 0.01) < 5 * np.sqrt(0.01 * 0.99 / N)
    # k = 2: a common constant, dof m
    c2, thr2 = trend_test(t[:2], np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]), R[:2], 0.99)
    assert c2 == pytest.approx(0.0, abs=1e-20) and thr2 == pytest.approx(chi2.ppf(0.99, m))


def test_trend_test_rejects_scattered_wild_points():
    R = np.stack([np.eye(3)] * 3)
    rng = RNG(2)
    nu = rng.normal(0, 40.0, (3, 3))  # three independent 40 m wild points, σ 1 m
    c2, thr = trend_test(np.array([0.0, 1.0, 2.0]), nu, R, 0.9999)
    assert c2 > 10 * thr
    with pytest.raises(ValueError, match="at least 2"):
        trend_test(np.array([0.0]), nu[:1], R[:1], 0.9)


def test_matching_inflation_solves_its_equation():
    rng = RNG(3)
    for _ in range(20):
        M = rng.normal(size=(3, 3))
        A = M @ M.T + 0.1 * np.eye(3)
        N = rng.normal(size=(3, 3))
        R = 0.01 * (N @ N.T + 0.1 * np.eye(3))
        nu = rng.normal(0, 30.0, 3)
        lam = matching_inflation(nu, A, R, 3.0)
        assert lam > 1.0
        assert nu @ np.linalg.solve(lam * A + R, nu) == pytest.approx(3.0, rel=1e-8)
    # already consistent: no inflation
    assert matching_inflation(np.array([0.1, 0.0, 0.0]), np.eye(3), np.eye(3), 3.0) == 1.0
    # a component that P cannot explain (A singular there) is capped, not an endless search
    from navlab.estimation.gating import LAMBDA_MAX
    A = np.diag([1.0, 1.0, 0.0])
    assert matching_inflation(np.array([0.0, 0.0, 100.0]), A, np.eye(3), 3.0) == LAMBDA_MAX


def test_jump_noise_is_seen_as_the_inflation_and_ignores_correlations():
    rng = RNG(4)
    n = 6
    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.5 * np.eye(n)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    H[:, 3:] = 0.01 * rng.normal(size=(3, 3))  # a lever-arm-like small coupling
    lam = 7.0
    Q = jump_noise(P, H, lam)
    np.testing.assert_allclose(Q, Q.T, atol=0)
    assert np.linalg.eigvalsh(Q).min() > -1e-10
    np.testing.assert_allclose(H @ Q @ H.T, (lam - 1) * H @ P @ H.T, rtol=1e-10)
    # almost all of it on the directly measured states
    assert np.abs(Q[3:, 3:]).max() < 1e-3 * np.abs(Q[:3, :3]).max()


def test_uniform_model_scale_equals_deflated_R():
    """The drift re-admission's identity: a prior λP with R gives the same update as P with
    R/λ, and a λ-times larger posterior covariance (so the filter and smoother gains of
    (λP, λQ, R) and (P, Q, R/λ) are the same)."""
    rng = RNG(8)
    n, m, lam = 5, 2, 37.0
    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    H = rng.normal(size=(m, n))
    R = np.diag([0.3, 0.5])
    nu = rng.normal(size=m)

    def upd(Pp, Rr):
        K = Pp @ H.T @ np.linalg.inv(H @ Pp @ H.T + Rr)
        return K @ nu, (np.eye(n) - K @ H) @ Pp

    x1, P1 = upd(lam * P, R)
    x2, P2 = upd(P, R / lam)
    np.testing.assert_allclose(x1, x2, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P1, lam * P2, rtol=1e-9, atol=1e-12)


def _check(name, t, nu, R=None, S=None, can=True):
    nu = np.asarray(nu, dtype=float)
    m = nu.size
    R = np.eye(m) if R is None else R
    S = 4 * np.eye(m) if S is None else S
    return GateCheck(name, t, nu, S, np.eye(m), R, 3 * np.eye(m), float(nu @ np.linalg.solve(
        S, nu)), 21.1, can)


def test_monitor_burst_step_and_timeout():
    # burst: scattered innovations never confirm, the backstop re-admits after recovery_s
    mon = GateMonitor(confirm=3, recovery_s=5.0, prob=0.9999)
    rng = RNG(5)
    for i in range(5):
        assert mon.screen(_check("g", float(i), rng.normal(0, 40, 3))) is None
    assert mon.rejected_since("g") == 0.0
    ra = mon.screen(_check("g", 5.0, rng.normal(0, 40, 3)))
    assert ra is not None and ra.reason.startswith("timeout") and ra.n_rejected == 6
    mon.observe("g", True)
    assert mon.rejected_since("g") is None
    # step: three consistent innovations without a rate confirm at the third, as a jump
    mon = GateMonitor(confirm=3, recovery_s=None)
    assert mon.screen(_check("g", 0.0, [30.0, -20, 10])) is None
    assert mon.screen(_check("g", 1.0, [30.5, -20, 10])) is None
    ra = mon.screen(_check("g", 2.0, [30.2, -19.5, 10.3]))
    assert ra is not None and ra.reason == "trend step" and ra.inflation > 1.0
    assert ra.Q is not None and ra.R_factor == 1.0
    # drift: on a line with a significant rate (the filter drifts away): "trend", R / λ
    mon = GateMonitor(confirm=3, recovery_s=None)
    for i, t in enumerate([0.0, 1.0]):
        assert mon.screen(_check("g", t, [10.0 + 8 * i, 0, 0])) is None
    ra = mon.screen(_check("g", 2.0, [26.0, 0.5, 0]))
    assert ra is not None and ra.reason == "trend"
    # the step's jump noise goes only where the measurement looks
    P = np.array([[4.0, 1.5], [1.5, 1.0]])
    H = np.array([[1.0, 0.0]])
    Qj = jump_noise(P, H, 5.0)
    assert Qj[1, 1] == 0.0 and (H @ Qj @ H.T).item() == pytest.approx(16.0)
    assert ra.Q is None and ra.R_factor == pytest.approx(1 / ra.inflation)
    # a confirmed step in an epoch that already had an update waits for the next sample
    mon = GateMonitor(confirm=3, recovery_s=None)
    mon.screen(_check("g", 0.0, [30.0, 0, 0]))
    mon.screen(_check("g", 1.0, [30.0, 0, 0]))
    assert mon.screen(_check("g", 2.0, [30.0, 0, 0], can=False)) is None
    assert mon.screen(_check("g", 3.0, [30.0, 0, 0])).reason == "trend step"
    # streams are independent; bad settings are refused with the setting named
    assert mon.rejected_since("other") is None
    with pytest.raises(ValueError, match="confirm"):
        GateMonitor(confirm=1)
    with pytest.raises(ValueError, match="recovery"):
        GateMonitor(recovery_s=0.0)


def _posterior(P, H, R):
    """Textbook update ``P − P Hᵀ (H P Hᵀ + R)⁻¹ H P`` (the independent reference)."""
    return P - P @ H.T @ np.linalg.inv(H @ P @ H.T + R) @ H @ P


def test_drift_readmission_posterior_scalar_closed_form():
    """P = R = 1, a 10σ innovation: λ from ``ν²/(λ + 1) = 1``; the re-admitted posterior is
    that of the prior λ with R, ``λ/(λ + 1)`` (σ ≈ 1, the sensor's), never ``1/(λ + 1)``
    (σ ≈ 0.1, the R/λ update's); the estimate is the R/λ gain's, ``λ ν/(λ + 1)``."""
    lay = ErrorState([random_walk("p", ["x"], [1.0], [0.0])])
    nu = 10.0
    lam = nu ** 2 - 1.0

    def readmit(c: GateCheck) -> Readmission:
        assert matching_inflation(c.nu, c.S - c.R, c.R, 1.0) == pytest.approx(lam, rel=1e-9)
        return Readmission(c.t, c.name, "trend", lam, c.nis, 3, None, 1.0 / lam)

    kf = KalmanFilter(lay, t0=0.0, P0=np.eye(1), gate_prob=0.9999)
    rec = kf.update("g", [nu], np.eye(1), 1.0, readmit=readmit)
    assert rec.accepted and rec.inflation == lam and rec.nis_gate == pytest.approx(nu ** 2 / 2)
    assert kf.x[0] == pytest.approx(lam * nu / (lam + 1.0), rel=1e-12)
    assert kf.P[0, 0] == pytest.approx(lam / (lam + 1.0), rel=1e-12)
    inflated = 1.0 / (1.0 / (lam * 1.0) + 1.0 / 1.0)  # prior λP with R: 1/(1/(λP) + 1/R)
    assert kf.P[0, 0] >= inflated * (1 - 1e-12)
    assert kf.epoch == 1  # the zero-length epoch that holds D for the smoother
    st = kf.finish()
    assert len(st) == 2
    np.testing.assert_allclose(st.read("P_post", 0, 1)[0], [[1.0 / (lam + 1.0)]], rtol=1e-12)
    np.testing.assert_allclose(st.read("P_prior", 1, 2)[0], [[lam / (lam + 1.0)]], rtol=1e-12)


@pytest.mark.parametrize("kind", ["step", "drift"])
def test_readmission_is_consistent_for_the_smoother(kind):
    """A step re-admission stores its added noise in the epoch's prior; a drift re-admission
    is the R/λ update followed by a zero-length epoch with ``Q_d = D``. Filter and RTS smoother
    equal those of an independent filter that added the same Q in ``predict`` (or used R/λ
    and then ``predict(I, D)``, D from the textbook posterior of the prior inflated in the
    measured subspace), and the drift's posterior is that inflated prior's with R — not the
    λ× smaller one of R/λ."""
    lay = ErrorState([random_walk("p", ["x", "y"], [1.0, 1.0], [0.1, 0.1]),
                      random_walk("v", ["x", "y"], [0.1, 0.1], [0.01, 0.01])])
    Phi = np.eye(4)
    Phi[0, 2] = Phi[1, 3] = 1.0
    Qd = np.diag([0.01, 0.01, 1e-4, 1e-4])
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    R = 0.04 * np.eye(2)
    rng = RNG(6)
    z = [rng.normal(0, 0.2, 2) for _ in range(8)]
    z[7] = z[7] + np.array([25.0, -15.0])  # the filter cannot explain this one

    done = []

    def readmit(c: GateCheck) -> Readmission:  # re-admit at the first rejection
        lam = matching_inflation(c.nu, c.S - c.R, c.R, 2.0)
        if kind == "step":
            done.append(Readmission(c.t, c.name, kind, lam, c.nis, 1, jump_noise(c.P, c.H, lam)))
        else:
            done.append(Readmission(c.t, c.name, kind, lam, c.nis, 1, None, 1.0 / lam))
        return done[-1]

    a = KalmanFilter(lay, gate_prob=0.9999)
    recs = []
    for k in range(1, 8):
        a.predict(Phi, Qd, float(k))
        if k == 7:
            P_prior = a.P
        recs.append(a.update("g", z[k], H, R, readmit=readmit))
    (ra,) = done
    lam = ra.inflation
    assert ra.t == 7.0 and recs[6].inflation == pytest.approx(lam)
    # the re-admitted NIS: m = 2 against the inflated prior; 2λ against A + R/λ
    nis_expected = 2.0 if kind == "step" else 2.0 * lam
    assert recs[6].nis_gate > 21.1 and recs[6].nis == pytest.approx(nis_expected, rel=1e-6)
    assert all(r.inflation == 1.0 and r.nis_gate is None for r in recs[:6])
    b = KalmanFilter(lay, gate_prob=None)
    for k in range(1, 8):
        last = k == 7
        b.predict(Phi, Qd + (ra.Q if last and kind == "step" else 0.0), float(k))
        b.update("g", z[k], H, R / lam if last and kind == "drift" else R)
    if kind == "drift":
        A = H @ P_prior @ H.T
        P_lam = P_prior + (lam - 1) * P_prior @ H.T @ np.linalg.inv(A) @ H @ P_prior
        D = _posterior(P_lam, H, R) - _posterior(P_prior, H, R / lam)
        b.predict(np.eye(4), 0.5 * (D + D.T), 7.0)
        np.testing.assert_allclose(a.P, _posterior(P_lam, H, R), rtol=1e-8, atol=1e-12)
        # measured subspace: the sensor's σ (0.2 m), not 0.2/√λ
        assert np.all(np.diag(a.P)[:2] > 0.9 * 0.04) and lam > 100
    np.testing.assert_allclose(a.x, b.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-9, atol=1e-12)
    sa, sb = rts_smooth(a.finish(), lay), rts_smooth(b.finish(), lay)
    assert sa.dx.shape[0] == (9 if kind == "drift" else 8)
    np.testing.assert_allclose(sa.dx, sb.dx, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sa.P, sb.P, rtol=1e-9, atol=1e-14)


def _drift_case(seed: int, dv_sigma: float = 3.0) -> list[tuple[str, float, float, float]]:
    """A 2-D constant-velocity filter, 1 Hz fixes (σ 0.5 m), a 20 s outage starting with an
    unmodelled velocity change of σ ``dv_sigma`` m/s (the induced filter drift). Per re-admission:
    ``(reason, NEES of the position posterior, that NEES with the R/λ posterior, full NEES)``."""
    rng = RNG(seed)
    lay = ErrorState([random_walk("p", ["x", "y"], [1.0, 1.0], [0.0, 0.0]),
                      random_walk("v", ["x", "y"], [0.1, 0.1], [0.0, 0.0])])
    Phi = np.eye(4)
    Phi[0, 2] = Phi[1, 3] = 1.0
    Qd = np.zeros((4, 4))
    for i in (0, 1):  # white acceleration, PSD 1e-3 m²/s³, over 1 s
        Qd[np.ix_([i, i + 2], [i, i + 2])] = 1e-3 * np.array([[1 / 3, 1 / 2], [1 / 2, 1]])
    L = np.linalg.cholesky(Qd)
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    R = 0.25 * np.eye(2)
    x = np.concatenate([rng.normal(0, 1.0, 2), rng.normal(0, 0.1, 2)])  # the true error
    kf = KalmanFilter(lay, P0=np.diag([1.0, 1.0, 0.01, 0.01]), gate_prob=0.9999)
    mon = GateMonitor(confirm=3, recovery_s=10.0, prob=0.9999)
    out = []
    for k in range(1, 60):
        x = Phi @ x + L @ rng.normal(size=4)
        if k == 20:
            x[2:] += rng.normal(0, dv_sigma, 2)
        kf.predict(Phi, Qd, float(k))
        if 20 <= k < 40:
            continue
        n_before = len(mon.readmissions)
        rec = kf.update("g", H @ x + rng.normal(0, 0.5, 2), H, R, readmit=mon.screen)
        mon.observe("g", rec.accepted)
        if len(mon.readmissions) > n_before:
            ra = mon.readmissions[-1]
            e = x - kf.x
            # a drift's R/λ posterior is the stored posterior of the epoch it closed
            P_rl = (kf.storage.read("P_post", kf.epoch - 1, kf.epoch)[0] if ra.R_factor != 1.0
                    else kf.P)
            out.append((ra.reason, float(e[:2] @ np.linalg.solve(kf.P[:2, :2], e[:2])),
                        float(e[:2] @ np.linalg.solve(P_rl[:2, :2], e[:2])),
                        float(e @ np.linalg.solve(kf.P, e))))
    return out


def test_nees_after_drift_readmissions_monte_carlo():
    """Monte Carlo (200 runs, ≈ 190 drift re-admissions): the NEES of the measured states
    (position) right after a drift re-admission has mean inside the 99 % two-sided band of
    χ²(2n)/n; the R/λ posterior of before (the review finding) is far outside (× λ). The
    velocity, which one fix cannot tell, stays over-confident (full NEES ≫ 4: documented in
    docs/estimator.md §8, not hidden)."""
    rows = [r for seed in range(200) for r in _drift_case(seed)]
    drift = np.array([r[1:] for r in rows if not r[0].endswith("step")])
    n = drift.shape[0]
    assert n >= 150, n
    lo, hi = chi2.ppf([0.005, 0.995], 2 * n) / n
    assert lo <= drift[:, 0].mean() <= hi, (drift[:, 0].mean(), lo, hi)
    assert drift[:, 1].mean() > 20 * hi  # the R/λ posterior: over-confident by λ
    steps = np.array([r[1] for r in rows if r[0].endswith("step")])
    assert steps.size == 0 or steps.mean() < chi2.ppf(0.995, 2 * steps.size) / steps.size


# -------------------------------------------------------------------------- estimator level

T_EVENT = 120.0  # s, start of the burst / step


def _car_dataset(seed=31):
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    scn = parse_scenario({
        "name": "gate_car", "seed": seed,
        "trajectory": {
            "start": {"lat": "59.9 deg", "lon": "10.7 deg", "height": "100 m", "yaw": "30 deg",
                      "v_EB_B": {"value": [12, 0, 0], "unit": "m/s"}},
            "segments": [{"duration": "60 s"},
                         {"duration": "30 s", "omega_LB_B": {"value": [0, 0, 3], "unit": "deg/s"}},
                         {"duration": "110 s"}]},
        "imu": {"rate": "100 Hz", "preset": "tactical"},
        "sensors": {"gnss": {"kind": "gnss_position", "times": {"rate": "1 Hz"},
                             "errors": {"sigma_N": {"value": [1.0, 1.0, 2.0], "unit": "m"}}}},
    })
    return simulate(scn).dataset


def _estimate(ds, **filt):
    cfg = parse_config({
        "imu": {"stream": "imu", "spec": "tactical"},
        "streams": {"gnss": {"model": "gnss_position"}},
        "init": {"mode": "truth", "sigma_pos": [1, 1, 2], "sigma_vel": 0.1,
                 "sigma_att": ["0.1 deg", "0.1 deg", "0.5 deg"]},
        "filter": {"output_rate": 1.0, "gate_prob": 0.9999, **filt},
    })
    return run_estimator(cfg, dataset=ds)


def _errors_N(res, ds, which="filter"):
    """``t``, the N-E-D position error against the truth (M, 3) [m] and the horizontal σ."""
    from navlab import nvector as nv

    sol = res.solution(which)
    tr = ds.truth
    idx = np.searchsorted(np.asarray(tr.t), sol.t - 1e-9)
    p_sol = nv.n_EB_E2p_EB_E(sol.n_EB_E, depth=sol.z_EB)
    d_N = np.einsum("kji,kj->ki", nv.n_E2R_EN(sol.n_EB_E), p_sol - np.asarray(tr.p_EB_E)[idx])
    return sol.t, d_N, np.hypot(*sol.sigma_p_EB_N[:, :2].T)


def _horizontal_error(res, ds, which="filter"):
    t, d_N, s = _errors_N(res, ds, which)
    return t, np.hypot(d_N[:, 0], d_N[:, 1]), s


def _shift(ds, k, d_N):
    from navlab import nvector as nv

    g = ds.streams["gnss"]
    n_E, _ = nv.p_EB_E2n_EB_E(g.fields["p_ES_E"][k])
    g.fields["p_ES_E"][k] = g.fields["p_ES_E"][k] + nv.n_E2R_EN(n_E) @ d_N


def test_burst_of_wild_points_stays_rejected():
    """Five consecutive fixes with independent 30–60 m errors: all five rejected and recorded,
    none re-admitted; the filter is not pulled (error after the burst < 4σ and < 2 m)."""
    ds = _car_dataset()
    g = ds.streams["gnss"]
    k0 = int(np.searchsorted(g.t, T_EVENT))
    rng = RNG(7)
    for k in range(k0, k0 + 5):
        ang = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(30, 60)
        _shift(ds, k, np.array([r * np.cos(ang), r * np.sin(ang), rng.normal(0, 10)]))
    res = _estimate(ds)
    np.testing.assert_allclose(res.rejected["t"], g.t[k0:k0 + 5])
    assert res.readmissions == []
    t, e, s = _horizontal_error(res, ds)
    after = (t > g.t[k0 + 4]) & (t < g.t[k0 + 4] + 20)
    assert np.all(e[after] < 4 * s[after]) and e[after].max() < 2.0
    ts, es, _ = _horizontal_error(res, ds, "smoother")
    assert es[(ts > T_EVENT - 5) & (ts < T_EVENT + 25)].max() < 2.0


@pytest.mark.parametrize("iekf", [1, 2])
def test_genuine_step_is_followed_after_confirmation(iekf):
    """A datum step of 25 m north, −15 m east from T_EVENT on: rejected at the first
    ``gate_confirm − 1`` samples, re-admitted as a step at the ``gate_confirm``-th, then
    accepted; the filter follows the new datum (error against the shifted truth < 4σ after
    5 s). With the trend test off and no backstop the stream stays locked out."""
    ds = _car_dataset()
    g = ds.streams["gnss"]
    k0 = int(np.searchsorted(g.t, T_EVENT))
    step = np.array([25.0, -15.0, 0.0])
    for k in range(k0, g.t.size):
        _shift(ds, k, step)
    res = _estimate(ds, gate_confirm=3, iekf_iterations=iekf)
    np.testing.assert_allclose(res.rejected["t"], g.t[k0:k0 + 2])
    rec, = res.readmissions
    assert (rec.t, rec.stream, rec.reason, rec.n_rejected) == (g.t[k0 + 2], "gnss", "trend step",
                                                               3), rec
    assert rec.inflation > 1 and rec.nis_gate > 21.1 and not rec.lockout
    inn = res.innovations["gnss"]
    k = int(np.flatnonzero(inn["t"] == rec.t)[0])
    assert inn["inflation"][k] == rec.inflation and inn["nis_gate"][k] == rec.nis_gate
    assert np.all(inn["inflation"][np.arange(inn["t"].size) != k] == 1.0)
    # error against the shifted datum: the filter must have moved by the step
    t, d_N, s = _errors_N(res, ds)
    late = t > g.t[k0 + 2] + 5
    e_step = np.hypot(*(d_N[late, :2] - step[:2]).T)
    assert np.all(e_step < 4 * s[late])
    if iekf == 1:
        locked = _estimate(ds, gate_confirm=None, gate_recovery=None)
        assert len(locked.rejected["t"]) > 30 and locked.readmissions == []


def test_drift_readmission_adds_a_zero_length_epoch_in_the_loop():
    """A GNSS ramp of 4 m/s over 15 s makes the filter drift away from a consistent sensor: the
    gate re-admits by ``trend`` (R/λ). The loop then records the closed epoch and the
    zero-length one (Φ = I) at the same time: one stored epoch, one ``epoch_t`` and one
    ``epoch_nom`` more per drift, the closed epoch without feedback (same nominal, u = 0), no
    output row referring to it, and the smoother runs through it."""
    from navlab.processing.loop import run_filter
    from navlab.processing.pipeline import prepare_run
    from navlab.processing.smoothing import smooth

    ds = _car_dataset()
    g = ds.streams["gnss"]
    k0 = int(np.searchsorted(g.t, T_EVENT))
    for k in range(k0, g.t.size):
        _shift(ds, k, np.array([4.0 * min(g.t[k] - T_EVENT, 15.0), 0.0, 0.0]))
    cfg = parse_config({
        "imu": {"stream": "imu", "spec": "tactical"},
        "streams": {"gnss": {"model": "gnss_position"}},
        "init": {"mode": "truth", "sigma_pos": [1, 1, 2], "sigma_vel": 0.1,
                 "sigma_att": ["0.1 deg", "0.1 deg", "0.5 deg"]},
        "filter": {"output_rate": 2.0, "gate_prob": 0.9999}})
    imu, used, models, init, imu_model = prepare_run(cfg, ds)
    run = run_filter(imu, used, models, init, cfg.filter, imu_model=imu_model)
    drifts = [r for r in run.readmissions if r.R_factor < 1.0]
    assert drifts and all(r.reason == "trend" for r in drifts)
    st = run.storage
    N = len(st)
    base = np.unique(g.t).size + (0 if g.t[0] <= run.epoch_t[0] + 1e-9 else 1)
    assert N == base + len(drifts) == run.epoch_t.size == run.epoch_nom.shape[0]
    Phi, dx_fb = st.read("Phi"), st.read("dx_fb")
    for r in drifts:
        j = int(np.flatnonzero(np.isclose(run.epoch_t, r.t, rtol=0, atol=1e-9))[0])
        assert run.epoch_t[j + 1] == run.epoch_t[j]
        assert not dx_fb[j].any() and np.array_equal(run.epoch_nom[j], run.epoch_nom[j + 1])
        assert np.array_equal(Phi[j + 1], np.eye(run.layout.n))
        assert j not in run.out_k and (run.out_k == j + 1).any()
    sm = smooth(run)
    assert sm.epoch_nom.shape[0] == N and np.isfinite(sm.epoch_nom).all()
    assert np.isfinite(sm.out_navvec).all() and np.isfinite(sm.out_cov["var"]).all()


def test_gate_options_are_validated_with_their_key():
    from navlab.processing.config import ConfigError

    base = {"imu": {"stream": "imu", "spec": "tactical"},
            "streams": {"gnss": {"model": "gnss_position"}}, "init": {"mode": "truth"}}
    for bad in ({"gate_confirm": 1}, {"gate_recovery": 0.0}):
        with pytest.raises(ConfigError, match=f"filter.{next(iter(bad))}"):
            parse_config({**base, "filter": bad})
    assert parse_config({**base, "filter": {"gate_confirm": None}}).filter.gate_confirm is None


# ------------------------------------------------------------------------------- real data

def _drive():
    from navlab.cases import drive_0708 as d

    return d


@pytest.fixture(scope="module")
def drive_ds():
    d = _drive()
    if not (d.data_dir() / "imu_raw_sensor_frame.csv").is_file():
        pytest.skip(f"drive_0708 data not found at {d.data_dir()}")
    return d.prepare()


@pytest.mark.slow
@pytest.mark.realdata
@pytest.mark.parametrize("factor", [1.0, 3.0, 10.0])
def test_drive_0708_gate_on_does_not_diverge(drive_ds, factor):
    """Gate on (0.9999) at the README's noise × 1, 3, 10 (an over-confident IMU model: mean
    NIS 158/40/9): no crash, no divergence (the lock-out gave 190 km and a non-PD S at factor
    1). Against the gate-off runs (docs/drive_0708.md): filter max in outages within 1 m, RMS
    in outages within 25 % (fixes are lost before each confirmation), and the smoother still
    bridges the outages (gate off: max 0.68/0.65/0.55 m, RMS all 0.18/0.15/0.13 m)."""
    d = _drive()
    cfg, text = d.load_config(drive_ds, imu={"noise_factor": factor},
                              filter={"gate_prob": 0.9999})
    s = d.score(d.estimate(drive_ds, cfg, text))
    off = {1.0: (16.64, 3.23), 3.0: (16.36, 3.27), 10.0: (15.93, 3.14)}[factor]
    assert s["filter"]["max_outage"] < off[0] + 1.0
    assert s["filter"]["rms_outage"] < 1.25 * off[1]
    assert s["smoother"]["max_outage"] < 1.0 and s["smoother"]["rms_all"] < 0.25


@pytest.mark.slow
@pytest.mark.realdata
def test_drive_0708_committed_configuration_with_the_gate_on(drive_ds):
    """The committed configuration with the gate on (0.9999): the four figures of issue 5 §5,
    few rejections (< 2 % of the fixes, each recorded) and the smoother over all epochs as
    good as with the gate off (0.107 m; the lock-out gave 0.61 m)."""
    d = _drive()
    cfg, text = d.load_config(drive_ds, filter={"gate_prob": 0.9999})
    res = d.estimate(drive_ds, cfg, text)
    s = d.score(res)
    assert s["filter"]["max_outage"] <= 16.0 and s["filter"]["rms_outage"] <= 3.4
    assert s["smoother"]["max_outage"] <= 0.65 and s["smoother"]["rms_all"] < 0.15
    n_fix = res.innovations["gnss"]["t"].size
    assert 0 < len(res.rejected["t"]) < 0.02 * n_fix
    ds_all = d.prepare(remove_outages=False)
    cfg, text = d.load_config(ds_all, filter={"gate_prob": 0.9999, "smoother": False})
    assert d.score(d.estimate(ds_all, cfg, text))["filter"]["rms_all"] <= 0.09
