"""Static coarse alignment (navlab.ins.alignment) against closed-form expectations."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.earth import OMEGA_IE, normal_gravity
from navlab.ins.alignment import coarse_alignment
from navlab.rotations import R2rotvec, zyx2R


def _static_rates(lat, roll, pitch, yaw, height=0.0):
    """True ω_IB_B and f_IB_B of a static body (N frame: ω_IE_N, g_N closed form)."""
    R_NB = zyx2R(yaw, pitch, roll)
    w_N = OMEGA_IE * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    g_N = np.array([0.0, 0.0, normal_gravity(lat, height)])
    return R_NB.T @ w_N, -R_NB.T @ g_N, R_NB


def test_error_free_alignment_is_exact():
    lat = np.deg2rad(60.0)
    for roll, pitch, yaw in [(0.1, -0.2, 2.5), (-0.3, 0.4, -1.0), (0.0, 0.0, 0.0)]:
        w, f, R_NB = _static_rates(lat, roll, pitch, yaw)
        n = 100
        al = coarse_alignment(0.01, np.tile(w * 0.01, (n, 1)), np.tile(f * 0.01, (n, 1)), lat)
        assert al.heading_from_gyros
        np.testing.assert_allclose([al.roll, al.pitch, al.yaw], [roll, pitch, yaw], atol=1e-10)
        np.testing.assert_allclose(al.R_NB, R_NB, atol=1e-10)


def test_bias_errors_match_small_error_theory():
    """Level body, yaw 0: pitch err ≈ b_ax/g, roll err ≈ −b_ay/g, yaw err ≈ −b_gy/(Ω cosφ)."""
    lat = np.deg2rad(45.0)
    w, f, _ = _static_rates(lat, 0.0, 0.0, 0.0)
    g = normal_gravity(lat)
    b_a = np.array([2e-3, -1e-3, 0.0])
    b_g = np.array([0.0, 3e-8, 0.0])  # ≈ 0.006 °/h about east
    al = coarse_alignment(1.0, (w + b_g)[None], (f + b_a)[None], lat)
    assert al.pitch == pytest.approx(b_a[0] / g, rel=1e-3)
    assert al.roll == pytest.approx(-b_a[1] / g, rel=1e-3)
    # heading: gyro part plus the vertical Earth rate leaking through the roll error δφ:
    # ω_H,y = b_gy + δφ·Ω sinφ  →  ψ ≈ −b_gy/(Ω cosφ) − tanφ·δφ
    d_roll = -b_a[1] / g
    expected = -b_g[1] / (OMEGA_IE * np.cos(lat)) - np.tan(lat) * d_roll
    assert al.yaw == pytest.approx(expected, rel=2e-2)


def test_monte_carlo_sigma_is_honest():
    rng = np.random.default_rng(11)
    lat = np.deg2rad(60.0)
    runs, n, dt = 400, 3000, 0.02  # 60 s at 50 Hz
    sbg, sba = np.deg2rad(0.02) / 3600, 5e-4  # 0.02 °/h, ≈ 50 µg
    qg, qa = np.deg2rad(0.005) / 60, 0.02 / 60  # 0.005 °/√h, 0.02 m/s/√h
    roll, pitch, yaw = 0.05, -0.03, 1.2
    w, f, R_NB = _static_rates(lat, roll, pitch, yaw)
    err = np.empty((runs, 3))
    for r in range(runs):
        bg, ba = sbg * rng.standard_normal(3), sba * rng.standard_normal(3)
        dth = (w + bg) * dt + qg * np.sqrt(dt) * rng.standard_normal((n, 3))
        dv = (f + ba) * dt + qa * np.sqrt(dt) * rng.standard_normal((n, 3))
        al = coarse_alignment(dt, dth, dv, lat, gyro_bias_sigma=sbg, acc_bias_sigma=sba,
                              gyro_arw=qg, acc_vrw=qa)
        err[r] = R2rotvec(R_NB @ al.R_NB.T)  # δψ in N: R_true = exp(S δψ) R_est
    sig = np.sqrt(np.diag(al.P_att))
    # 4σ bounds of a standard-deviation estimate from 400 samples: ±4/√(2·400) ≈ ±14 %
    np.testing.assert_allclose(err.std(axis=0) / sig, 1.0, atol=4 / np.sqrt(2 * runs))
    assert np.abs(err.mean(axis=0) / sig).max() < 4 / np.sqrt(runs)


def test_heading_fallback_and_bad_input():
    lat = np.deg2rad(89.9)  # near the pole: Ω cosφ is tiny, gyros cannot find north
    w, f, _ = _static_rates(lat, 0.0, 0.0, 0.3)
    dth, dv = np.tile(w * 0.01, (100, 1)), np.tile(f * 0.01, (100, 1))
    with pytest.raises(ValueError, match="sigma_yaw"):
        coarse_alignment(0.01, dth, dv, lat, gyro_bias_sigma=1e-7)
    al = coarse_alignment(0.01, dth, dv, lat, gyro_bias_sigma=1e-7, yaw=0.25, sigma_yaw=0.05)
    assert not al.heading_from_gyros and al.yaw == 0.25 and al.sigma_yaw == 0.05
    with pytest.raises(ValueError, match="not static"):
        coarse_alignment(0.01, dth, dv * 1.1, lat)
    bad = dv.copy()
    bad[7, 0] = np.inf
    with pytest.raises(ValueError, match="dv in row 7"):
        coarse_alignment(0.01, dth, bad, lat)
    s = al.nav_state(0.0, lat, 0.1, 10.0)
    assert s.roll_pitch_yaw[2] == pytest.approx(0.25)
