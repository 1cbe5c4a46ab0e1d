"""Tests of navlab.sim.errors and navlab.sim.seeding.

Statistical tolerances are derived from the sample size (never tuned):

- Variance of n iid N(0, σ²) values with known mean: n·s²/σ² ~ χ²_n. We accept inside the
  two-sided [P = 1e-6, 1 − 1e-6] quantiles (a false alarm once in ~5·10⁵ runs per check; the
  seeds are fixed, so a pass is reproducible).
- Correlation between two jointly Gaussian variables from n pairs: Fisher's z = atanh(r) is
  ≈ N(atanh ρ, 1/(n − 3)); accept |z − atanh ρ| < Z·/√(n − 3) with Z = 5.
- Sample covariance of n iid zero-mean Gaussian pairs: Var(s_ij) = (Σ_ij² + Σ_ii Σ_jj)/n
  (Wishart); accept within Z = 5 standard errors.
- Allan deviation: conservative relative standard error 1/√(2(K − 1)), K = ⌊N/m⌋ independent
  clusters (``allan_relative_sigma``; the Allan variance has ≈ K − 1 χ² degrees of freedom, the
  relative σ of a χ²_ν variance is √(2/ν), halved for the deviation; the overlapping estimator
  has at least as many degrees of freedom for the noise types tested). Accept within Z = 5.
- Autocorrelation of an AR(1) series at lag L (Bartlett's formula):
  Var(ρ̂_L) ≈ (1/N)[(1 + φ²)(1 − φ^{2L})/(1 − φ²) − 2Lφ^{2L}].
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from navlab import units
from navlab.sim import errors as E
from navlab.sim.seeding import name_key, sensor_rng, sensor_seed_sequence

Z = 5.0
P_CHI2 = 1e-6


def chi2_bounds(n: int) -> tuple[float, float]:
    """Acceptance interval for s²/σ² from n iid values (known zero mean)."""
    return stats.chi2.ppf(P_CHI2, n) / n, stats.chi2.ppf(1 - P_CHI2, n) / n


def assert_variance(x: np.ndarray, sigma2: float | np.ndarray) -> None:
    """Each column of x (n, k): zero-mean iid with variance sigma2 (χ² bounds)."""
    x = np.asarray(x).reshape(x.shape[0], -1)
    lo, hi = chi2_bounds(x.shape[0])
    ratio = np.mean(x * x, axis=0) / sigma2
    assert np.all((ratio > lo) & (ratio < hi)), (ratio, lo, hi)


def assert_correlation(a: np.ndarray, b: np.ndarray, rho: float) -> None:
    """Sample correlation of paired samples a, b against rho (Fisher z)."""
    n = a.size
    r = np.corrcoef(a, b)[0, 1]
    assert abs(np.arctanh(r) - np.arctanh(rho)) < Z / math.sqrt(n - 3), (r, rho, n)


def assert_covariance(x: np.ndarray, y: np.ndarray, S: np.ndarray) -> None:
    """Sample covariance (about zero) of pairs (x, y) against the 2×2 matrix S (Wishart)."""
    n = x.size
    data = np.stack([x, y])
    C = data @ data.T / n
    se = np.sqrt((S**2 + np.outer(np.diag(S), np.diag(S))) / n)
    assert np.all(np.abs(C - S) < Z * se), (C, S, se)


def assert_adev(adev: np.ndarray, theory: np.ndarray, n: int, m: np.ndarray) -> None:
    rel = E.allan_relative_sigma(n, m)
    dev = np.abs(adev / theory - 1.0)
    assert np.all(dev < Z * rel), (adev / theory, Z * rel)


# ---------------------------------------------------------------------------------------------
# seeding


def test_sensor_rng_is_deterministic_and_independent_of_other_sensors():
    a1 = sensor_rng(42, "imu").standard_normal(5)
    _ = sensor_rng(42, "dvl").standard_normal(1000)  # adding a sensor consumes nothing of "imu"
    a2 = sensor_rng(42, "imu").standard_normal(5)
    np.testing.assert_array_equal(a1, a2)
    assert not np.allclose(a1, sensor_rng(42, "dvl").standard_normal(5))
    assert not np.allclose(a1, sensor_rng(43, "imu").standard_normal(5))
    assert not np.allclose(a1, sensor_rng(42, "imu", "gyro_white").standard_normal(5))
    np.testing.assert_array_equal(
        sensor_rng(42, "imu", "gyro_white").random(3), sensor_rng(42, "imu", "gyro_white").random(3)
    )


def test_sensor_seed_is_stable_across_runs():
    # literals recorded once: SHA-256 keys and numpy's SeedSequence/PCG64 (stable by numpy's
    # policy) — a change here means every stored simulation would change its numbers
    assert name_key("imu") == 0xD7C6D2A2B81E3CCA
    ss = sensor_seed_sequence(7, "imu")
    assert ss.entropy == 7 and ss.spawn_key == (0xD7C6D2A2B81E3CCA,)
    np.testing.assert_array_equal(
        sensor_rng(7, "imu").random(3),
        [0.3154425879723698, 0.2559222422931663, 0.47317479907418614],
    )
    np.testing.assert_array_equal(
        sensor_rng(7, "imu", "gyro_white").random(2), [0.7559808071805243, 0.9886458852283497]
    )


def test_sensor_rng_rejects_bad_input():
    with pytest.raises(ValueError, match="master_seed"):
        sensor_rng(-1, "imu")
    with pytest.raises(ValueError, match="master_seed"):
        sensor_rng(1.5, "imu")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="name"):
        sensor_rng(1, "")


# ---------------------------------------------------------------------------------------------
# white noise


def test_white_noise_sigma_convention_matches_units():
    q = 0.02
    for dt in (0.005, 0.1, 2.0):
        d = np.full(3, dt)
        assert E._white_sigma(np.array([[q]]), d, True)[0, 0] == pytest.approx(
            units.white_noise_sigma(q, dt, increment=True), rel=1e-15
        )
        assert E._white_sigma(np.array([[q]]), d, False)[0, 0] == pytest.approx(
            units.white_noise_sigma(q, dt), rel=1e-15
        )
    d = np.array([0.01, 0.02, 0.5])  # irregular: element-wise path
    s_inc = E._white_sigma(np.array([[q]]), d, True)[:, 0]
    s_rate = E._white_sigma(np.array([[q]]), d, False)[:, 0]
    for i, dt in enumerate(d):
        assert s_inc[i] == pytest.approx(units.white_noise_sigma(q, dt, increment=True), rel=1e-15)
        assert s_rate[i] == pytest.approx(units.white_noise_sigma(q, dt), rel=1e-15)


def test_white_noise_rate_and_increment_variance():
    q = units.to_si(0.3, "deg/sqrt(h)")
    n, dt = 200_000, 0.01
    t = np.arange(1, n + 1) * dt
    w = E.WhiteNoise(root_psd=q)
    rate = w.sample(t, np.random.default_rng(1), 2)
    assert_variance(rate, q * q / dt)
    incr = w.sample(t, np.random.default_rng(2), 2, np.full(n, dt), increment=True)
    assert_variance(incr, q * q * dt)
    # integrated version: consistent pair
    r, i = w.sample_integrated(t, np.full(n, dt), np.random.default_rng(3), 1)
    np.testing.assert_allclose(i, r * dt, rtol=1e-15)
    # irregular intervals: standardised values are iid N(0, 1)
    rng = np.random.default_rng(4)
    d = rng.uniform(0.001, 0.05, n)
    ti = np.cumsum(d)
    inc = w.sample(ti, np.random.default_rng(5), 1, d, increment=True)[:, 0]
    assert_variance(inc / (q * np.sqrt(d)), 1.0)
    rt = w.sample(ti, np.random.default_rng(5), 1, d)[:, 0]
    np.testing.assert_allclose(rt * d, inc, rtol=1e-12)  # same draws: rate·dt = increment


def test_white_noise_discrete_sigma_and_piecewise_psd():
    n = 100_000
    t = np.arange(n) * 0.1
    x = E.WhiteNoise(sigma=[1.0, 3.0]).sample(t, np.random.default_rng(0), 2)
    assert_variance(x, np.array([1.0, 9.0]))
    w = E.WhiteNoise(root_psd=[(0.0, 1.0), (5000.0, 2.0)])
    y = w.sample(t, np.random.default_rng(1), 1, np.full(n, 0.1), increment=True)[:, 0]
    assert_variance(y[t < 5000.0][:, None], 0.1)
    assert_variance(y[t >= 5000.0][:, None], 4.0 * 0.1)


def test_white_noise_allan_slope_minus_half_and_value_at_one_second():
    N_arw = 0.3  # °/√h
    q = units.to_si(N_arw, "deg/sqrt(h)")
    n, dt = 400_000, 0.01
    t = np.arange(1, n + 1) * dt
    y = E.WhiteNoise(root_psd=q).sample(t, np.random.default_rng(11), 1)[:, 0]
    taus, adev = E.allan_deviation(y, dt, [0.1, 1.0, 10.0])
    assert_adev(adev, q / np.sqrt(taus), n, np.rint(taus / dt))
    # value at τ = 1 s equals the ARW (in rad/s vs rad/√s) — in datasheet units °/√h
    assert units.from_si(adev[1], "deg/sqrt(h)") == pytest.approx(
        N_arw, rel=Z * E.allan_relative_sigma(n, 100)
    )
    slope = np.log(adev[2] / adev[0]) / np.log(100.0)
    rel = E.allan_relative_sigma(n, np.rint(taus / dt))
    assert abs(slope + 0.5) < Z * math.hypot(rel[0], rel[2]) / np.log(100.0)


# ---------------------------------------------------------------------------------------------
# random constant and deterministic


def test_random_constant_variance_constancy_and_pieces():
    k = 30_000
    t = np.linspace(0.0, 100.0, 11)
    rc = E.RandomConstant(2.0)
    x = rc.sample(t, np.random.default_rng(0), k)
    assert np.all(x == x[0])
    assert_variance(x[:1].T, 4.0)
    v, integ = rc.sample_integrated(t[1:], np.full(10, 10.0), np.random.default_rng(0), 3)
    np.testing.assert_allclose(integ, v * 10.0, rtol=1e-15)
    # pieces: independent new constant in each piece, σ per piece
    pw = E.RandomConstant([(0.0, 1.0), (50.0, 3.0)])
    y = pw.sample(t, np.random.default_rng(1), k)
    before, after = y[t < 50.0], y[t >= 50.0]
    assert np.all(before == before[0]) and np.all(after == after[0])
    assert_variance(before[:1].T, 1.0)
    assert_variance(after[:1].T, 9.0)
    assert abs(np.corrcoef(before[0], after[0])[0, 1]) < Z / math.sqrt(k - 3)


def test_piecewise_integral_is_exact_across_a_boundary():
    d = E.Deterministic([(0.0, [1.0, -2.0]), (10.0, [3.0, 5.0])])
    t = np.array([5.0, 12.0, 20.0])
    dt = np.array([5.0, 7.0, 8.0])  # second interval (5, 12] straddles t = 10
    v, integ = d.sample_integrated(t, dt, None, 2)
    np.testing.assert_array_equal(v, [[1, -2], [3, 5], [3, 5]])
    np.testing.assert_allclose(integ, [[5, -10], [5 * 1 + 2 * 3, 5 * -2 + 2 * 5], [24, 40]])
    # random constant with pieces: same exactness with the drawn values
    rc = E.RandomConstant([(0.0, 1.0), (10.0, 1.0)])
    v, integ = rc.sample_integrated(t, dt, np.random.default_rng(3), 1)
    c = rc.draw(np.random.default_rng(3), 1)[:, 0]
    np.testing.assert_allclose(integ[:, 0], [5 * c[0], 5 * c[0] + 2 * c[1], 8 * c[1]])


# ---------------------------------------------------------------------------------------------
# Gauss–Markov


def test_gauss_markov_stationary_variance_and_correlation():
    k = 40_000
    sigma, tau = 1.5, 20.0
    rng = np.random.default_rng(5)
    d = rng.uniform(0.5, 5.0, 60)  # irregular sampling
    t = np.cumsum(d)
    x = E.GaussMarkov(sigma, tau).sample(t, np.random.default_rng(6), k)
    assert_variance(x[0][:, None], sigma**2)
    assert_variance(x[-1][:, None], sigma**2)
    for i in (1, 5, 20):
        assert_correlation(x[0], x[i], math.exp(-(t[i] - t[0]) / tau))


def test_gauss_markov_correlation_time_of_one_long_series():
    tau, dt, n = 1.0, 0.01, 1_000_000
    t = np.arange(n) * dt
    x = E.GaussMarkov(2.0, tau).sample(t, np.random.default_rng(8), 1)[:, 0]
    phi = math.exp(-dt / tau)
    L = round(tau / dt)

    def var_r(lag):  # Bartlett's formula for an AR(1) series
        p2 = phi ** (2 * lag)
        return ((1 + phi**2) * (1 - p2) / (1 - phi**2) - 2 * lag * p2) / n

    # τ̂ from ρ(L) = e^{−L·dt/τ}: dτ/τ = e·dρ  (at ρ = 1/e)
    tau_hat = E.correlation_time(x, dt, 5 * L)
    assert tau_hat == pytest.approx(tau, rel=Z * math.e * math.sqrt(var_r(L)))
    rho = E.autocorrelation(x, 3 * L)
    for lag in (L // 2, L, 2 * L, 3 * L):
        assert abs(rho[lag] - phi**lag) < Z * math.sqrt(var_r(lag)), lag


def test_gm_integral_covariance_closed_form_against_quadrature():
    # conditional covariance of (b(h), ∫b) given b(0): Itô isometry integrals, by quadrature
    sigma, tau = 0.7, 3.0
    q2 = 2 * sigma**2 / tau
    for h in (3e-6, 3e-3, 0.02, 1.5, 15.0):
        phi, Q = E.gm_integral_covariance(sigma, tau, h)
        assert phi == pytest.approx(math.exp(-h / tau), rel=1e-14)

        def ker1(v):
            return math.exp(-v / tau)  # weight of dW at h − v in b(h)

        def ker2(v):
            return tau * (1 - math.exp(-v / tau))  # … in ∫b

        v11 = q2 * integrate.quad(lambda v: ker1(v) ** 2, 0, h, epsabs=0, epsrel=1e-13)[0]
        v12 = q2 * integrate.quad(lambda v: ker1(v) * ker2(v), 0, h, epsabs=0, epsrel=1e-13)[0]
        v22 = q2 * integrate.quad(lambda v: ker2(v) ** 2, 0, h, epsabs=0, epsrel=1e-13)[0]
        np.testing.assert_allclose(Q, [[v11, v12], [v12, v22]], rtol=1e-9, atol=0)


def test_gauss_markov_integrated_first_interval_matches_stationary_theory():
    # unconditional (stationary start) moments of (b(h), ∫_0^h b): textbook integrated OU
    sigma, tau, k = 1.0, 2.0, 40_000
    for h in (0.01, 1.4, 10.0):
        x = h / tau
        S = np.array(
            [
                [sigma**2, sigma**2 * tau * (1 - math.exp(-x))],
                [
                    sigma**2 * tau * (1 - math.exp(-x)),
                    2 * sigma**2 * tau**2 * (x - 1 + math.exp(-x)),
                ],
            ]
        )
        v, integ = E.GaussMarkov(sigma, tau).sample_integrated(
            np.array([h]), np.array([h]), np.random.default_rng(int(h * 100)), k
        )
        assert_covariance(v[0], integ[0], S)


def test_gauss_markov_integrated_against_fine_grid_and_bridge():
    # (1) values at the interval ends follow the exact point process (correlations across k)
    sigma, tau, dt, k, n = 1.0, 0.5, 0.2, 20_000, 12
    t = (np.arange(n) + 1) * dt
    v, integ = E.GaussMarkov(sigma, tau).sample_integrated(
        t, np.full(n, dt), np.random.default_rng(2), k
    )
    assert_variance(v[-1][:, None], sigma**2)
    assert_correlation(v[0], v[3], math.exp(-3 * dt / tau))
    # (2) a fine-grid simulation of one interval from a stationary start with the independent
    #     point kernel, integrated by the trapezoid rule (bias O((h_fine/τ)²) ≈ 1e-5)
    fine = 200
    tf = np.arange(fine + 1) * (dt / fine)
    xf = E.GaussMarkov(sigma, tau).sample(tf, np.random.default_rng(3), k)
    I_f = integrate.trapezoid(xf, dx=dt / fine, axis=0)
    x = dt / tau  # stationary moments of (b(h), ∫ over the last interval), textbook integrated OU
    S = np.array(
        [
            [sigma**2, sigma**2 * tau * (1 - math.exp(-x))],
            [sigma**2 * tau * (1 - math.exp(-x)), 2 * sigma**2 * tau**2 * (x - 1 + math.exp(-x))],
        ]
    )
    assert_covariance(v[-1], integ[-1], S)
    assert_covariance(xf[-1], I_f, S)
    # (3) Brownian-bridge check of the conditional part: given both end values the integral
    #     deviates from the trapezoid by ≈ N(0, q²h³/12) for h ≪ τ (relative O(h/τ) correction)
    sig, ta, h, m = 1.0, 100.0, 0.01, 200_000
    tt = (np.arange(m) + 1) * h
    bv, bi = E.GaussMarkov(sig, ta).sample_integrated(
        tt, np.full(m, h), np.random.default_rng(9), 1
    )
    b_prev = np.concatenate([[np.nan], bv[:-1, 0]])
    resid = bi[1:, 0] - 0.5 * h * (b_prev[1:] + bv[1:, 0])
    assert_variance(resid[:, None], 2 * sig**2 / ta * h**3 / 12)


def test_gauss_markov_allan_deviation_matches_theory():
    sigma, tau_c, dt, n = 1.0, 10.0, 0.1, 1_000_000
    t = (np.arange(n) + 1) * dt
    _, integ = E.GaussMarkov(sigma, tau_c).sample_integrated(
        t, np.full(n, dt), np.random.default_rng(21), 1
    )
    y = integ[:, 0] / dt  # exact interval averages of the bias
    taus, adev = E.allan_deviation(y, dt, [0.1, 1.0, 5.0, 18.9, 60.0, 300.0])

    def theory(tau):  # IEEE Std 952 annex C, written out independently of the module
        u = tau / tau_c
        return np.sqrt(2 * sigma**2 / u * (1 - (3 - 4 * np.exp(-u) + np.exp(-2 * u)) / (2 * u)))

    assert_adev(adev, theory(taus), n, np.rint(taus / dt))
    np.testing.assert_allclose(
        E.gauss_markov_allan_deviation(taus, sigma, tau_c), theory(taus), rtol=1e-9
    )
    u_pk, r_pk = E.gauss_markov_allan_peak()
    assert u_pk == pytest.approx(1.89, abs=0.005)  # literature: peak at τ ≈ 1.89 τ_c
    assert r_pk == pytest.approx(float(theory(u_pk * tau_c)), rel=1e-12)
    assert r_pk == pytest.approx(0.6174, abs=1e-4)


def test_gauss_markov_bias_instability_floor_is_0664_B():
    # GM with σ from a datasheet bias instability B: Allan curve flat at ≈ 0.664·B around 1.89 τ_c
    B, tau_c, dt, n = 2.0, 5.0, 0.05, 1_000_000
    sigma = E.gm_sigma_from_bias_instability(B)
    t = (np.arange(n) + 1) * dt
    _, integ = E.GaussMarkov(sigma, tau_c).sample_integrated(
        t, np.full(n, dt), np.random.default_rng(4), 1
    )
    taus, adev = E.allan_deviation(integ[:, 0] / dt, dt, [1.89 * tau_c])
    assert_adev(adev, np.array([0.664 * B]), n, np.rint(taus / dt))
    # flat region: within 10 % of the floor for τ in [τ_c, 4 τ_c] (theory: ≥ 0.91 of the peak)
    taus, adev = E.allan_deviation(integ[:, 0] / dt, dt, [tau_c, 2 * tau_c, 4 * tau_c])
    assert np.all(np.abs(adev / (0.664 * B) - 1) < 0.09 + Z * E.allan_relative_sigma(n, taus / dt))


def test_gauss_markov_piecewise_sigma_relaxes_to_new_level():
    k, tau = 30_000, 10.0
    gm = E.GaussMarkov([(0.0, 1.0), (100.0, 3.0)], tau)
    t = np.array([0.0, 99.0, 100.0, 105.0, 200.0])
    x = gm.sample(t, np.random.default_rng(1), k)
    assert_variance(x[1][:, None], 1.0)
    # exact transient: Var = σ2² + (σ1² − σ2²) e^{−2Δ/τ} (the 100→100 step uses σ2, Δ = 0)
    var_105 = 9.0 + (1.0 - 9.0) * math.exp(-2 * 6.0 / tau)
    assert_variance(x[3][:, None], var_105)
    assert_variance(x[4][:, None], 9.0 + (1.0 - 9.0) * math.exp(-2 * 101.0 / tau))


def test_gauss_markov_integrated_with_gaps():
    sigma, tau, k = 1.0, 4.0, 30_000
    t = np.array([1.0, 2.0, 6.0, 6.5])  # gaps between intervals
    dt = np.array([1.0, 0.5, 1.0, 0.5])
    v, integ = E.GaussMarkov(sigma, tau).sample_integrated(t, dt, np.random.default_rng(7), k)
    assert_variance(v[2][:, None], sigma**2)
    assert_correlation(v[0], v[2], math.exp(-5.0 / tau))
    # integral over an interval starting from a stationary state: same law as the first interval
    x = dt[2] / tau
    S_I = 2 * sigma**2 * tau**2 * (x - 1 + math.exp(-x))
    assert_variance(integ[2][:, None], S_I)


# ---------------------------------------------------------------------------------------------
# random walk


def test_random_walk_variance_growth_and_joint_increment():
    q, k = 0.3, 40_000
    t = np.array([0.0, 1.0, 5.0, 25.0])
    x = E.RandomWalk(q, initial_sigma=2.0).sample(t, np.random.default_rng(1), k)
    for i in range(4):
        assert_variance(x[i][:, None], 4.0 + q * q * t[i])
    h = 2.0
    v, integ = E.RandomWalk(q).sample_integrated(
        np.array([h]), np.array([h]), np.random.default_rng(2), k
    )
    S = q * q * np.array([[h, h * h / 2], [h * h / 2, h**3 / 3]])  # textbook Wiener moments
    assert_covariance(v[0], integ[0], S)


def test_random_walk_bridge_residual():
    q, h, m = 0.5, 0.02, 200_000
    t = (np.arange(m) + 1) * h
    bv, bi = E.RandomWalk(q).sample_integrated(t, np.full(m, h), np.random.default_rng(3), 1)
    b_prev = np.concatenate([[0.0], bv[:-1, 0]])
    resid = bi[:, 0] - 0.5 * h * (b_prev + bv[:, 0])
    assert_variance(resid[:, None], q * q * h**3 / 12)  # exact Brownian bridge


def test_rate_random_walk_allan_slope_plus_half_K_at_three_seconds():
    K_rrw = 10.0  # °/h/√h
    K = units.to_si(K_rrw, "deg/h/sqrt(h)")
    dt, n = 0.01, 1_000_000
    t = (np.arange(n) + 1) * dt
    _, integ = E.RandomWalk(K).sample_integrated(t, np.full(n, dt), np.random.default_rng(13), 1)
    taus, adev = E.allan_deviation(integ[:, 0] / dt, dt, [1.0, 3.0, 30.0])
    assert_adev(adev, K * np.sqrt(taus / 3.0), n, np.rint(taus / dt))
    assert units.from_si(adev[1], "deg/h/sqrt(h)") == pytest.approx(
        K_rrw, rel=Z * E.allan_relative_sigma(n, 300)
    )
    rel = E.allan_relative_sigma(n, np.rint(taus / dt))
    slope = np.log(adev[2] / adev[0]) / np.log(30.0)
    assert abs(slope - 0.5) < Z * math.hypot(rel[0], rel[2]) / np.log(30.0)


# ---------------------------------------------------------------------------------------------
# quantization


def test_quantization_carries_the_residual():
    step, n = 0.1, 100_000
    x = np.full((n, 1), 0.037)  # below half a step: naive rounding would output zeros forever
    y = E.quantize_increments(x, step)
    np.testing.assert_allclose(y / step, np.rint(y / step), atol=1e-9)
    err = np.cumsum(y - x)
    assert np.max(np.abs(err)) <= step / 2 + 1e-9
    assert np.sum(y) == pytest.approx(np.sum(x), abs=step)
    naive = E.quantize_values(x, step)
    assert np.all(naive == 0.0)  # the no-carry quantizer loses the signal entirely
    # step 0 passes through; 1-D input; random initial residual within half a step
    np.testing.assert_array_equal(E.quantize_increments(x[:, 0], 0.0), x[:, 0])
    y1 = E.quantize_increments(np.zeros(4), 1.0, np.random.default_rng(0))
    assert np.all(y1 == 0.0)


def test_quantization_allan_slope_minus_one():
    step, dt, n = 1e-3, 0.01, 500_000
    x = np.random.default_rng(1).normal(0.0, 10 * step, (n, 1))  # residuals ≈ iid uniform
    e = E.quantize_increments(x, step, np.random.default_rng(2)) - x
    taus, adev = E.allan_deviation(e[:, 0] / dt, dt, [0.01, 0.1, 1.0, 10.0])
    # e_i = r_{i−1} − r_i, r ~ U(−Δ/2, Δ/2): σ_A = √3·Q/τ with Q = Δ/√12, i.e. Δ/(2τ)
    assert_adev(adev, step / (2 * taus), n, np.rint(taus / dt))
    slope = np.log(adev[-1] / adev[0]) / np.log(1000.0)
    assert slope == pytest.approx(-1.0, abs=0.02)


def test_quantize_values_rounds_each_value():
    np.testing.assert_allclose(
        E.quantize_values(np.array([[0.26, -0.26], [0.74, 1.0]]), [0.5, 0.0]),
        [[0.5, -0.26], [0.5, 1.0]],
    )


# ---------------------------------------------------------------------------------------------
# scale factor and misalignment


def test_scale_and_misalignment_matrix_layout():
    ang = np.array([1, 2, 3, 4, 5, 6]) * 1e-3
    M = E.misalignment_matrix(ang)
    np.testing.assert_array_equal(M, np.array([[0, 1, 2], [3, 0, 4], [5, 6, 0]]) * 1e-3)
    A = E.scale_misalignment_matrix([0.1, 0.2, 0.3], ang)
    w = np.array([1.0, -2.0, 0.5])
    # row i: (1 + s_i) w_i + Σ_j≠i M_ij w_j, written out by hand
    expect = [
        1.1 * 1.0 + 1e-3 * -2.0 + 2e-3 * 0.5,
        3e-3 * 1.0 + 1.2 * -2.0 + 4e-3 * 0.5,
        5e-3 * 1.0 + 6e-3 * -2.0 + 1.3 * 0.5,
    ]
    np.testing.assert_allclose(A @ w, expect, rtol=1e-15)
    assert E.scale_misalignment_matrix(np.zeros((4, 3)), np.zeros((4, 6))).shape == (4, 3, 3)
    with pytest.raises(ValueError, match="6"):
        E.misalignment_matrix(np.zeros(5))


# ---------------------------------------------------------------------------------------------
# helpers against naive implementations; determinism; bad input


def test_allan_deviation_against_naive_loop():
    rng = np.random.default_rng(0)
    y = rng.standard_normal((301, 2)).cumsum(axis=0) * 0.1 + rng.standard_normal((301, 2))
    dt = 0.5
    for m in (1, 3, 17, 150):
        avg = np.array([y[j : j + m].mean(axis=0) for j in range(301 - m + 1)])  # cluster means
        d = avg[m:] - avg[:-m]
        naive = np.sqrt(0.5 * np.mean(d * d, axis=0))
        _, ad = E.allan_deviation(y, dt, [m * dt])
        np.testing.assert_allclose(ad[0], naive, rtol=1e-10)
    with pytest.raises(ValueError, match="taus"):
        E.allan_deviation(y, dt, [dt * 151])


def test_autocorrelation_against_naive_and_correlation_time():
    x = np.random.default_rng(1).standard_normal(500).cumsum()
    xc = x - x.mean()
    naive = np.array([np.dot(xc[: 500 - L], xc[L:]) for L in range(20)]) / np.dot(xc, xc)
    np.testing.assert_allclose(E.autocorrelation(x, 19), naive, rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="max_lag"):
        E.autocorrelation(x, 500)
    assert np.isnan(E.correlation_time(np.arange(100.0), 1.0, 5))  # never falls below 1/e


def test_same_seed_same_numbers():
    t = np.arange(1, 1001) * 0.01
    dt = np.full(1000, 0.01)
    for p in (
        E.WhiteNoise(root_psd=1.0),
        E.GaussMarkov(1.0, 2.0),
        E.RandomWalk(1.0),
        E.RandomConstant(1.0),
    ):
        a = p.sample_integrated(t, dt, sensor_rng(3, "x"), 3)
        b = p.sample_integrated(t, dt, sensor_rng(3, "x"), 3)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])


def test_bad_parameters_and_times_name_the_field():
    with pytest.raises(ValueError, match="sigma must be ≥ 0"):
        E.GaussMarkov(-1.0, 2.0)
    with pytest.raises(ValueError, match="tau must be > 0"):
        E.GaussMarkov(1.0, 0.0)
    with pytest.raises(ValueError, match="root_psd"):
        E.RandomWalk(float("nan"))
    with pytest.raises(ValueError, match="strictly increasing"):
        E.GaussMarkov([(0.0, 1.0), (0.0, 2.0)], 1.0)
    with pytest.raises(ValueError, match="exactly one"):
        E.WhiteNoise()
    with pytest.raises(ValueError, match="before the first piece"):
        E.GaussMarkov([(10.0, 1.0)], 1.0).sample(np.array([5.0, 11.0]), np.random.default_rng(0))
    with pytest.raises(ValueError, match="k = 3"):
        E.GaussMarkov([1.0, 2.0], 1.0).sample(np.array([0.0, 1.0]), np.random.default_rng(0), 3)
    with pytest.raises(ValueError, match=r"t\[2\]"):
        E.check_times([0.0, 1.0, 0.5])
    with pytest.raises(ValueError, match=r"dt\[1\]"):
        E.check_times([0.0, 1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="sample 1"):
        E.check_times([1.0, 1.5], [1.0, 1.0])  # (0.5, 1.5] overlaps (0, 1]


def test_discrete_sigma_white_noise_needs_no_interval():
    x = E.WhiteNoise(sigma=[1.0, 2.0]).sample(np.array([3.0]), np.random.default_rng(0), 2)
    assert x.shape == (1, 2)
    with pytest.raises(ValueError, match="dt must be given"):
        E.WhiteNoise(root_psd=1.0).sample(np.array([3.0]), np.random.default_rng(0), 1)


def test_piecewise_parsing_errors_and_per_component_steps():
    with pytest.raises(ValueError, match="piece 1 must be a"):
        E.Piecewise.of([(0.0, 1.0), (1.0, 2.0, 3.0)], "sigma")
    with pytest.raises(ValueError, match="same shape"):
        E.Piecewise.of([(0.0, [1.0, 2.0]), (1.0, [1.0, 2.0, 3.0])], "sigma")
    with pytest.raises(ValueError, match=r"sigma must be ≥ 0.*piece 1"):
        E.Piecewise.of([(0.0, 1.0), (1.0, -2.0)], "sigma")
    with pytest.raises(ValueError, match="bias_instability"):
        E.gm_sigma_from_bias_instability(-1.0)
    # a single piece with a finite start is checked too
    with pytest.raises(ValueError, match="before the first piece"):
        E.RandomConstant([(5.0, 1.0)]).sample(np.array([4.0, 6.0]), np.random.default_rng(0))
    x = np.full((50, 2), 0.3)
    y = E.quantize_increments(x, [1.0, 0.25])
    np.testing.assert_allclose(np.cumsum(y, axis=0)[-1], [15.0, 15.0], atol=0.5)
    np.testing.assert_allclose(y[:, 1] / 0.25, np.rint(y[:, 1] / 0.25), atol=1e-12)
    with pytest.raises(ValueError, match="quantization step"):
        E.quantize_increments(x, -1.0)
