"""RTS smoother with feedback resets vs the batch (full-information) Gaussian posterior.

The reference stacks the whole trajectory X_0..X_N into one Gaussian (X = T ξ with ξ the initial
state and the process noises) and conditions it on all measurements at once; it shares no code
with the filter or smoother.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import chi2

from navlab.estimation import (
    EpochStorage,
    ErrorState,
    KalmanFilter,
    accumulate_steps,
    gauss_markov,
    interpolate,
    random_constant,
    rts_smooth,
    van_loan,
)

LAYOUT = ErrorState([random_constant("a", ["u", "v"], 1.0), random_constant("b", ["w"], 1.0)])
N_STATES = 3


def _spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.5 * np.eye(n))


def _system(seed, N=25):
    """Random linear Gauss-Markov system with an irregular measurement schedule."""
    rng = np.random.default_rng(seed)
    n = N_STATES
    A = rng.normal(size=(n, n))
    F = 0.4 * (A - A.T) - 0.1 * np.eye(n)  # stable, oscillatory: values stay O(1)
    Qc = _spd(rng, n, 0.2)
    dts = rng.uniform(0.2, 1.5, size=N - 1)
    steps = [van_loan(F, Qc, dt) for dt in dts]
    t = np.concatenate([[0.0], np.cumsum(dts)])
    meas = []
    for k in range(N):
        m_k = [] if k % 5 == 2 else [(rng.normal(size=(1 + k % 2, n)), None)]
        if k % 4 == 0:
            m_k.append((rng.normal(size=(1, n)), None))
        meas.append([(H, _spd(rng, H.shape[0], 0.3)) for H, _ in m_k])
    m0 = rng.normal(size=n)
    P0 = _spd(rng, n, 2.0)
    # truth and measurements
    X = [rng.multivariate_normal(m0, P0)]
    for Phi, Qd in steps:
        X.append(Phi @ X[-1] + rng.multivariate_normal(np.zeros(n), Qd))
    zs = [[H @ X[k] + rng.multivariate_normal(np.zeros(H.shape[0]), R) for H, R in meas[k]]
          for k in range(N)]
    return dict(t=t, steps=steps, meas=meas, zs=zs, m0=m0, P0=P0, X=np.array(X), rng=rng)


def _batch(sys):
    """Posterior mean (N, n) and marginal covariances (N, n, n) by stacked conditioning."""
    steps, meas, zs = sys["steps"], sys["meas"], sys["zs"]
    n, N = N_STATES, len(meas)
    nx = n * N
    nxi = n * N  # ξ = (X_0, w_0, ..., w_{N-2})
    T = np.zeros((nx, nxi))
    T[:n, :n] = np.eye(n)
    for k, (Phi, _) in enumerate(steps):
        T[(k + 1) * n:(k + 2) * n] = Phi @ T[k * n:(k + 1) * n]
        T[(k + 1) * n:(k + 2) * n, (k + 1) * n:(k + 2) * n] += np.eye(n)
    Sxi = np.zeros((nxi, nxi))
    Sxi[:n, :n] = sys["P0"]
    for k, (_, Qd) in enumerate(steps):
        Sxi[(k + 1) * n:(k + 2) * n, (k + 1) * n:(k + 2) * n] = Qd
    mu = T @ np.concatenate([sys["m0"], np.zeros(nxi - n)])
    C = T @ Sxi @ T.T
    rows, Rs, zz = [], [], []
    for k in range(N):
        for (H, R), z in zip(meas[k], zs[k], strict=True):
            Hb = np.zeros((H.shape[0], nx))
            Hb[:, k * n:(k + 1) * n] = H
            rows.append(Hb)
            Rs.append(R)
            zz.append(z)
    Hb = np.vstack(rows)
    m = Hb.shape[0]
    Rb = np.zeros((m, m))
    i = 0
    for R in Rs:
        Rb[i:i + len(R), i:i + len(R)] = R
        i += len(R)
    S = Hb @ C @ Hb.T + Rb
    K = np.linalg.solve(S, Hb @ C).T
    mean = mu + K @ (np.concatenate(zz) - Hb @ mu)
    cov = C - K @ Hb @ C
    return (mean.reshape(N, n),
            np.stack([cov[k * n:(k + 1) * n, k * n:(k + 1) * n] for k in range(N)]))


def _run(sys, feedback=None, C=None, D=None, storage=True):
    """Error-state filter around a nominal trajectory that receives feedback.

    Error coordinates: e_k = C_k (X_k − nom_k) before and D_k (X_k − nom^r_k) after the reset at
    k, so the reset is e^r = G (e − u) with G = D_k C_k⁻¹ (identity for C = D = I).
    ``feedback(k)`` gives the block names fed back at epoch k (``None`` = none).
    """
    n, N = N_STATES, len(sys["meas"])
    eye = np.eye(n)
    C = C or [eye] * N
    D = D or [eye] * N
    kf = KalmanFilter(LAYOUT, t0=0.0, P0=C[0] @ sys["P0"] @ C[0].T, storage=storage)
    nom = sys["m0"].copy()
    noms, Cinvs = [], []
    nom_r = nom
    for k in range(N):
        if k:
            Phi, Qd = sys["steps"][k - 1]
            nom = Phi @ nom_r
            kf.predict(C[k] @ Phi @ np.linalg.inv(D[k - 1]), C[k] @ Qd @ C[k].T, sys["t"][k])
        noms.append(nom.copy())
        Cinv = np.linalg.inv(C[k])
        Cinvs.append(Cinv)
        for (H, R), z in zip(sys["meas"][k], sys["zs"][k], strict=True):
            kf.update("z", z - H @ nom, {"a": (H @ Cinv)[:, :2], "b": (H @ Cinv)[:, 2:]}, R)
        names = feedback(k) if feedback is not None else None
        G = D[k] @ Cinv
        nom_r = nom
        if names is not None or not np.allclose(G, eye, rtol=0, atol=0):
            u = kf.take_feedback(names or [], G=None if np.array_equal(G, eye) else G)
            nom_r = nom + Cinv @ LAYOUT.join(u)
    st = kf.finish()
    return kf, st, np.array(noms), np.array(Cinvs)


def _totals(res, noms, Cinvs):
    X = noms + np.einsum("kij,kj->ki", Cinvs, res.dx)
    P = np.einsum("kij,kjl,kml->kim", Cinvs, res.P, Cinvs)
    return X, P


def test_rts_equals_batch_posterior():
    sys = _system(11)
    mean, cov = _batch(sys)
    _, st, noms, Cinvs = _run(sys)
    res = rts_smooth(st, LAYOUT)
    X, P = _totals(res, noms, Cinvs)
    np.testing.assert_allclose(X, mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(P, cov, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.sigma, np.sqrt(np.diagonal(cov, axis1=1, axis2=2)),
                               atol=1e-9)
    # the last epoch: smoothed = filtered
    np.testing.assert_array_equal(res.dx[-1], st.read("x_post", len(st) - 1)[0])
    # the smoother is not the filter: earlier epochs differ substantially
    x_f = noms + st.read("x_post")
    assert np.abs(x_f[:-1] - mean[:-1]).max() > 0.1
    assert res.block("b").shape == (25, 1)


@pytest.mark.parametrize("pattern", ["all", "partial"])
def test_rts_with_feedback_resets_equals_batch(pattern):
    sys = _system(12)
    mean, cov = _batch(sys)

    def fb(k):
        if pattern == "all":
            return ["a", "b"]
        return ["a"] if k % 3 else (["b"] if k % 2 else None)

    _, st, noms, Cinvs = _run(sys, feedback=fb)
    assert np.abs(st.read("dx_fb")).max() > 0.1  # feedback really happened
    res = rts_smooth(st, LAYOUT)
    X, P = _totals(res, noms, Cinvs)
    np.testing.assert_allclose(X, mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(P, cov, rtol=0, atol=1e-9)
    # and equals the smoother without resets
    _, st0, noms0, _ = _run(sys)
    X0 = noms0 + rts_smooth(st0).dx
    np.testing.assert_allclose(X, X0, rtol=0, atol=1e-9)
    # the filtered totals agree too
    np.testing.assert_allclose(noms + st.read("x_post"), noms0 + st0.read("x_post"), atol=1e-9)
    # post-reset smoothed error pairs with the post-reset nominal
    nom_r = noms + st.read("dx_fb")
    np.testing.assert_allclose(nom_r + res.dx_reset, mean, atol=1e-9)
    # pairing the smoothed error with the wrong (post-reset) nominal is detectably wrong
    assert np.abs(nom_r + res.dx - mean).max() > 1e-2
    # so is smoothing the post-reset estimates (x⁺ − u) as if they were the a-posteriori ones
    naive = EpochStorage(N_STATES)
    for k in range(len(st)):
        e = st.epoch(k)
        naive.append(e["t"], e["Phi"], e["x_prior"], e["P_prior"], e["x_post"] - e["dx_fb"],
                     e["P_post"])
    assert np.abs(nom_r + rts_smooth(naive).dx - mean).max() > 1e-2


def test_rts_with_reset_jacobian_equals_batch():
    """Resets that change the error coordinates (G ≠ I), as small-angle attitude resets do."""
    sys = _system(13)
    mean, cov = _batch(sys)
    rng = np.random.default_rng(99)
    N = len(sys["meas"])

    def near_identity():
        return expm(0.3 * (rng.normal(size=(3, 3))))

    C = [near_identity() for _ in range(N)]
    D = [near_identity() for _ in range(N)]
    _, st, noms, Cinvs = _run(sys, feedback=lambda k: ["a", "b"] if k % 2 else ["a"], C=C, D=D)
    assert st.G(3) is not None
    res = rts_smooth(st, LAYOUT)
    X, P = _totals(res, noms, Cinvs)
    np.testing.assert_allclose(X, mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(P, cov, rtol=0, atol=1e-9)
    # a smoother that ignores G (Φ̃ = Φ) is detectably wrong
    st.G_range = lambda a, b: np.broadcast_to(np.eye(3), (b - a, 3, 3)).copy()
    Xw, _ = _totals(rts_smooth(st, LAYOUT), noms, Cinvs)
    assert np.abs(Xw - mean).max() > 1e-2


def test_rts_from_hdf5_storage_and_small_blocks(tmp_path):
    sys = _system(14, N=40)
    mean, cov = _batch(sys)
    st_file = EpochStorage(N_STATES, labels=LAYOUT.labels, path=tmp_path / "s.h5", chunk=7)
    C = [expm(0.2 * np.random.default_rng(k).normal(size=(3, 3))) for k in range(40)]
    _, st, noms, Cinvs = _run(sys, feedback=lambda k: ["a", "b"], C=C, D=C[1:] + C[:1],
                              storage=st_file)
    res = rts_smooth(st, LAYOUT, block=5)  # many backward blocks across file chunks
    X, P = _totals(res, noms, Cinvs)
    np.testing.assert_allclose(X, mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(P, cov, rtol=0, atol=1e-9)
    st.close()
    ro = EpochStorage.open(tmp_path / "s.h5")
    res2 = rts_smooth(ro, LAYOUT, keep_cov=False)
    np.testing.assert_allclose(res2.dx, res.dx, atol=1e-13)
    np.testing.assert_allclose(res2.sigma, res.sigma, atol=1e-13)
    assert res2.P is None
    ro.close()


def test_interpolation_between_epochs_equals_fine_batch():
    """Coarse filter epochs + ``interpolate`` reproduce the batch posterior at every fine
    (IMU-rate) step, also after the last epoch."""
    rng = np.random.default_rng(21)
    n, fine, every = N_STATES, 31, 4
    A = rng.normal(size=(n, n))
    F = 0.4 * (A - A.T) - 0.05 * np.eye(n)
    Qc = _spd(rng, n, 0.3)
    dt = 0.25
    step = van_loan(F, Qc, dt)
    sys_f = dict(t=dt * np.arange(fine), steps=[step] * (fine - 1), m0=rng.normal(size=n),
                 P0=_spd(rng, n, 2.0))
    coarse_idx = list(range(0, fine - 6, every))  # fine steps with measurements; last 2 epochs
    meas = [[] for _ in range(fine)]
    X = [rng.multivariate_normal(sys_f["m0"], sys_f["P0"])]
    for _ in range(fine - 1):
        X.append(step[0] @ X[-1] + rng.multivariate_normal(np.zeros(n), step[1]))
    for j in coarse_idx:
        H = rng.normal(size=(2, n))
        meas[j] = [(H, _spd(rng, 2, 0.2))]
    sys_f["meas"] = meas
    sys_f["zs"] = [[H @ X[j] + rng.multivariate_normal(np.zeros(2), R) for H, R in meas[j]]
                   for j in range(fine)]
    mean, cov = _batch(sys_f)
    # coarse system: one epoch per measurement time, accumulated transitions
    Phi_c, Qd_c = accumulate_steps(np.stack([step[0]] * every), np.stack([step[1]] * every))
    sys_c = dict(t=sys_f["t"][coarse_idx], steps=[(Phi_c, Qd_c)] * (len(coarse_idx) - 1),
                 m0=sys_f["m0"], P0=sys_f["P0"], meas=[meas[j] for j in coarse_idx],
                 zs=[sys_f["zs"][j] for j in coarse_idx])
    _, st, noms, _ = _run(sys_c, feedback=lambda k: ["a"] if k % 2 else ["a", "b"])
    res = rts_smooth(st, LAYOUT)
    nom_r = noms + st.read("dx_fb")
    Phi_p, Qd_p = accumulate_steps(np.stack([step[0]] * every), np.stack([step[1]] * every),
                                   partial=True)
    checked = 0
    for j in range(fine):
        k = min(j // every, len(coarse_idx) - 1)
        r = j - coarse_idx[k]
        if r == 0:
            continue
        if r <= every:
            Ptk, Qtk = Phi_p[r - 1], Qd_p[r - 1]
        else:  # beyond the last epoch
            Ptk, Qtk = accumulate_steps(np.stack([step[0]] * r), np.stack([step[1]] * r))
        # remaining transition to t_{k+1} (only used when an epoch follows)
        Pk1t = np.linalg.matrix_power(step[0], every - r) if r <= every else np.eye(n)
        dx, P = interpolate(res, st, k, Ptk, Qtk, Pk1t, cov=True)
        nom_t = np.linalg.matrix_power(step[0], r) @ nom_r[k]
        np.testing.assert_allclose(nom_t + dx, mean[j], rtol=0, atol=1e-9)
        np.testing.assert_allclose(P, cov[j], rtol=0, atol=1e-9)
        if r < every:  # default Φ(t_{k+1}, t) = Φ_k Φ(t, t_k)⁻¹
            dx2, _ = interpolate(res, st, k, Ptk, Qtk)
            np.testing.assert_allclose(dx2, dx, atol=1e-10)
            # dropping the process-noise term (pure propagation of the smoothed epoch
            # estimate) is not the smoothed estimate
            if k < len(coarse_idx) - 1:
                assert np.abs(Ptk @ res.dx_reset[k] + nom_t - mean[j]).max() > 1e-3
        checked += 1
    assert checked == fine - len(coarse_idx)
    # vectorised call
    ks = np.array([2, 0, len(st) - 1])
    dxv, Pv = interpolate(res, st, ks, np.stack([Phi_p[1]] * 3), np.stack([Qd_p[1]] * 3),
                          cov=True)
    for i, k in enumerate(ks):
        dx1, P1 = interpolate(res, st, int(k), Phi_p[1], Qd_p[1], cov=True)
        np.testing.assert_allclose(dxv[i], dx1, atol=1e-14)
        np.testing.assert_allclose(Pv[i], P1, atol=1e-14)


def _mc_system():
    """Position/velocity (white acceleration) with a Gauss-Markov velocity-sensor bias, dt = 1 s.
    Strong process noise keeps the estimation errors weakly correlated from epoch to epoch, so
    the per-epoch NEES checks are nearly independent."""
    blocks = [random_constant("pv", ["p", "v"], [10.0, 1.0]),
              gauss_markov("b", ["v"], sigma=0.5, tau=5.0)]
    lay = ErrorState(blocks)
    F = lay.F().copy()
    F[0, 1] = 1.0  # dp/dt = v
    Qc = lay.Q().copy()
    Qc[1, 1] = 1.0  # white acceleration PSD [m²/s³]
    return lay, van_loan(F, Qc, 1.0)


def _monte_carlo(runs, N, R_scale=1.0, seed=7):
    lay, (Phi, Qd) = _mc_system()
    P0 = lay.P0()
    R_pos, R_vel = 1.0, 0.25
    n = lay.n
    rng = np.random.default_rng(seed)
    nees_f = np.empty((runs, N))
    nees_s = np.empty((runs, N))
    err_f = np.empty((runs, N, n))
    err_s = np.empty((runs, N, n))
    Hp = {"pv": [[1.0, 0.0]]}
    Hv = {"pv": [[0.0, 1.0]], "b": [[1.0]]}
    Lq = np.linalg.cholesky(Qd)
    for r in range(runs):
        X = rng.multivariate_normal(np.zeros(n), P0)
        kf = KalmanFilter(lay, P0=P0)
        nom = np.zeros(n)
        Xs, noms = [], []
        for k in range(N):
            if k:
                X = Phi @ X + Lq @ rng.normal(size=n)
                nom = Phi @ nom
                kf.predict(Phi, Qd, float(k))
            Xs.append(X.copy())
            noms.append(nom.copy())
            z = X[0] + np.sqrt(R_pos) * rng.normal()
            kf.update("pos", [z - nom[0]], Hp, R_pos * R_scale)
            if k % 2 == 0:
                z = X[1] + X[2] + np.sqrt(R_vel) * rng.normal()
                kf.update("vel", [z - nom[1] - nom[2]], Hv, R_vel * R_scale)
            nom = nom + lay.join(kf.take_feedback())
        st = kf.finish()
        res = rts_smooth(st, lay)
        Xs, noms = np.array(Xs), np.array(noms)
        ef = Xs - (noms + st.read("x_post"))
        es = Xs - (noms + res.dx)
        nees_f[r] = np.einsum("ki,kij,kj->k", ef, np.linalg.inv(st.read("P_post")), ef)
        nees_s[r] = np.einsum("ki,kij,kj->k", es, np.linalg.inv(res.P), es)
        err_f[r], err_s[r] = ef, es
    # RMS of the predicted σ (identical in every run: same linear model and schedule)
    sig_f = np.sqrt(np.diagonal(st.read("P_post"), axis1=1, axis2=2).mean(axis=0))
    sig_s = np.sqrt(np.diagonal(res.P, axis1=1, axis2=2).mean(axis=0))
    return nees_f, nees_s, err_f, err_s, n, sig_f, sig_s


@pytest.mark.slow
def test_monte_carlo_nees_filter_and_smoother():
    runs, N = 200, 200  # enough epochs that "≥ 90 % inside" is a > 3σ event when consistent
    nees_f, nees_s, err_f, err_s, n, sig_f, sig_s = _monte_carlo(runs, N)
    lo = chi2.ppf(0.025, runs * n) / runs
    hi = chi2.ppf(0.975, runs * n) / runs
    mf, ms = nees_f.mean(axis=0), nees_s.mean(axis=0)
    assert np.mean((mf > lo) & (mf < hi)) >= 0.9
    assert np.mean((ms > lo) & (ms < hi)) >= 0.9
    rms_f = np.sqrt((err_f**2).mean(axis=(0, 1)))
    rms_s = np.sqrt((err_s**2).mean(axis=(0, 1)))
    assert np.all(rms_s <= rms_f)
    # actual errors match the predicted σ (RMS over 40 000 weakly correlated samples: ±3 %)
    np.testing.assert_allclose(rms_f, sig_f, rtol=0.03)
    np.testing.assert_allclose(rms_s, sig_s, rtol=0.03)
    assert np.all(sig_s < 0.95 * sig_f)  # smoothing helps every state here
    # the check has power: an over-confident filter (R too small by 10) fails it
    _, ns_bad, *_ = _monte_carlo(40, 30, R_scale=0.1, seed=8)
    lo40, hi40 = chi2.ppf(0.025, 40 * n) / 40, chi2.ppf(0.975, 40 * n) / 40
    assert np.mean((ns_bad.mean(0) > lo40) & (ns_bad.mean(0) < hi40)) < 0.5


def test_smoother_errors():
    with pytest.raises(ValueError, match="no epochs"):
        rts_smooth(EpochStorage(2))
    sys = _system(15, N=5)
    _, st, _, _ = _run(sys)
    res = rts_smooth(st, keep_cov=False)
    with pytest.raises(ValueError, match="keep_cov=True"):
        interpolate(res, st, 0, np.eye(3), np.zeros((3, 3)), cov=True)
    with pytest.raises(IndexError):
        interpolate(res, st, 7, np.eye(3), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="no layout"):
        res.block("a")


def test_zero_length_epochs_for_updates_after_a_reset():
    """Two sensors at one time with feedback in between: a zero-length epoch (Φ = I, Q = 0)
    keeps the chain exact; every sub-epoch's smoothed total equals the batch posterior."""
    sys = _system(16)
    mean, _ = _batch(sys)
    n = N_STATES
    kf = KalmanFilter(LAYOUT, P0=sys["P0"])
    nom = sys["m0"].copy()
    noms, which = [], []
    for k in range(len(sys["meas"])):
        if k:
            Phi, Qd = sys["steps"][k - 1]
            nom = Phi @ nom
            kf.predict(Phi, Qd, sys["t"][k])
        for i, ((H, R), z) in enumerate(zip(sys["meas"][k], sys["zs"][k], strict=True)):
            if i:
                kf.predict(np.eye(n), np.zeros((n, n)), sys["t"][k])
            noms.append(nom.copy())
            which.append(k)
            kf.update("z", z - H @ nom, H, R)
            nom = nom + LAYOUT.join(kf.take_feedback())
        if not sys["meas"][k]:
            noms.append(nom.copy())
            which.append(k)
    st = kf.finish()
    assert len(st) == len(which) > len(sys["meas"])
    res = rts_smooth(st)
    np.testing.assert_allclose(np.array(noms) + res.dx, mean[which], rtol=0, atol=1e-9)


def test_propagate_uses_layout_model():
    lay = ErrorState([gauss_markov("b", 2, sigma=[1.0, 2.0], tau=[10.0, 5.0])])
    kf = KalmanFilter(lay, x0=[1.0, 1.0], storage=None)
    kf.propagate(3.0)
    np.testing.assert_allclose(kf.x, np.exp(-3.0 / np.array([10.0, 5.0])), rtol=1e-13)
    # stationary Gauss-Markov: the variance stays σ²
    np.testing.assert_allclose(np.diag(kf.P), [1.0, 4.0], rtol=1e-12)
    assert kf.t == 3.0 and kf.storage is None and kf.finish() is None
