"""Aiding-sensor simulators: closed forms, finite differences, statistics, dropouts, seeding.

Truth inputs are built here from closed-form motion (duck-typed ``SimpleNamespace``), so these
tests do not depend on the trajectory simulator. Statistical bounds are χ² (variances) or
normal (means, correlations) quantiles with a two-sided false-alarm probability of 1e-6 for
the fixed seeds used.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pymap3d
import pytest
from scipy import optimize, stats
from scipy.spatial.transform import Rotation

from navlab import nvector as nv
from navlab.rotations import rot_x, rot_y, rot_z, rotvec2R, zyx2R
from navlab.sensors.base import rng_factory, wrap_angle
from navlab.sensors.compass import CompassParams, simulate_compass
from navlab.sensors.depth import DepthParams, simulate_depth
from navlab.sensors.dvl_bottom_track import DvlParams, simulate_dvl_bottom_track
from navlab.sensors.dvl_water_track import DvlWaterParams, simulate_dvl_water_track
from navlab.sensors.gnss_heading import GnssHeadingParams, simulate_gnss_heading
from navlab.sensors.gnss_position import GnssPositionParams, simulate_gnss_position
from navlab.sensors.gnss_velocity import GnssVelocityParams, simulate_gnss_velocity
from navlab.sensors.range import RangeParams, simulate_range
from navlab.sensors.usbl import UsblParams, simulate_usbl
from navlab.sensors.zupt import ZuptParams, simulate_zupt
from navlab.sim.run import simulate_sensors
from navlab.sim.seeding import sensor_rng
from navlab.sim.timing import MeasurementTimes
from navlab.sim.trajectory import InitialState, Segment, Trajectory

LAT, LON = math.radians(59.9), math.radians(10.7)
P = 1e-6  # two-sided false-alarm probability of the statistical checks


def chi2_ok(sample_var: float, var: float, dof: int) -> bool:
    lo, hi = stats.chi2.ppf(P / 2, dof) / dof, stats.chi2.ppf(1 - P / 2, dof) / dof
    return lo < sample_var / var < hi


def z_bound(n: int) -> float:
    """Bound on |mean| of n standard normals (and on |ρ| of n independent pairs)."""
    return stats.norm.ppf(1 - P / 2) / math.sqrt(n)


# ------------------------------------------------------------------------------------------
# truth doubles


def make_truth(t, p_EB_E, R_EB, v_EB_E, omega_EB_B):
    n_EB_E, z_EB = nv.p_EB_E2n_EB_E(p_EB_E)
    return SimpleNamespace(
        t=np.asarray(t, float), p_EB_E=p_EB_E, n_EB_E=n_EB_E, z_EB=np.asarray(z_EB),
        R_EB=R_EB, v_EB_E=v_EB_E, omega_EB_B=omega_EB_B,
    )


def static_truth(t, depth=0.0, yaw=0.0, pitch=0.0, roll=0.0, lat=LAT, lon=LON):
    t = np.asarray(t, float)
    n = t.size
    n_E = nv.lat_lon2n_E(lat, lon)
    p = np.tile(nv.n_EB_E2p_EB_E(n_E, depth), (n, 1))
    R_EB = np.broadcast_to(nv.n_E2R_EN(n_E) @ zyx2R(yaw, pitch, roll), (n, 3, 3)).copy()
    return make_truth(t, p, R_EB, np.zeros((n, 3)), np.zeros((n, 3)))


def helix_truth(t, v_E=(3.0, -2.0, 1.0), rate=0.2, R0=None):
    """Constant ECEF velocity ``v_E``, and B spinning about its z-axis: R_EB = R0 Rz(rate·t).

    Then ω_EB_B = (0, 0, rate) exactly.
    """
    t = np.asarray(t, float)
    n_E = nv.lat_lon2n_E(LAT, LON)
    R0 = nv.n_E2R_EN(n_E) @ zyx2R(0.3, 0.1, -0.2) if R0 is None else R0
    p = nv.n_EB_E2p_EB_E(n_E, 20.0) + t[:, None] * np.asarray(v_E)
    return make_truth(t, p, R0 @ rot_z(rate * t), np.tile(v_E, (t.size, 1)),
                      np.tile([0.0, 0.0, rate], (t.size, 1)))


def sensor_position(truth, p_BS_B):
    return truth.p_EB_E + truth.R_EB @ np.asarray(p_BS_B, float)


def ned_of(n_E):
    return nv.n_E2R_EN(n_E)


# ------------------------------------------------------------------------------------------
# GNSS position and velocity


def test_gnss_position_lever_arm_against_pymap3d_and_cov():
    yaw, pitch, roll = 0.4, 0.1, -0.05
    tr = static_truth(np.arange(3.0), depth=-120.0, yaw=yaw, pitch=pitch, roll=roll)
    l_B = np.array([1.5, -0.7, -2.0])
    sig = np.array([1.0, 2.0, 3.0])
    out = simulate_gnss_position(
        tr, GnssPositionParams(p_BS_B=l_B, sigma_N=0.0), 0
    )
    l_N = zyx2R(yaw, pitch, roll) @ l_B
    ref = pymap3d.ned2ecef(*l_N, LAT, LON, 120.0, deg=False)
    np.testing.assert_allclose(out.fields["p_ES_E"], np.tile(ref, (3, 1)), rtol=0, atol=1e-6)
    assert out.kind == "gnss_position" and out.cov.shape == (3, 3, 3)
    np.testing.assert_array_equal(out.quality, 1)
    # reported covariance: variances along north/east/down (independent unit vectors) and
    # the inflation factor
    out2 = simulate_gnss_position(
        tr, GnssPositionParams(p_BS_B=l_B, sigma_N=sig, report_factor=1.5, quality=4), 0
    )
    c = out2.cov[0]
    lat_s, lon_s, _ = pymap3d.ecef2geodetic(*ref, deg=False)  # N is taken at the antenna
    up_E = np.array([math.cos(lat_s) * math.cos(lon_s), math.cos(lat_s) * math.sin(lon_s),
                     math.sin(lat_s)])
    east_E = np.array([-math.sin(lon_s), math.cos(lon_s), 0.0])
    north_E = np.cross(up_E, east_E)
    for u, s in ((north_E, sig[0]), (east_E, sig[1]), (up_E, sig[2])):
        assert u @ c @ u == pytest.approx((1.5 * s) ** 2, rel=1e-6)
    assert north_E @ c @ up_E == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_array_equal(out2.quality, 4)


def test_gnss_position_white_noise_statistics_and_substream():
    n = 20000
    tr = static_truth(np.arange(n) * 0.1)
    sig = np.array([0.5, 1.0, 2.0])
    out = simulate_gnss_position(tr, GnssPositionParams(sigma_N=sig), 11)
    e_N = np.einsum("ij,ni->nj", ned_of(tr.n_EB_E[0]), out.fields["p_ES_E"] - tr.p_EB_E)
    for j in range(3):
        assert abs(e_N[:, j].mean()) < sig[j] * z_bound(n)
        assert chi2_ok(np.mean(e_N[:, j] ** 2), sig[j] ** 2, n)
    rho = np.corrcoef(e_N.T)
    assert np.all(np.abs(rho[np.triu_indices(3, 1)]) < z_bound(n))
    # the documented sub-stream: sensor_rng(seed, name, "white") standard normals times σ
    z = sensor_rng(11, "gnss", "white").standard_normal((n, 3))
    np.testing.assert_allclose(out.true_errors["white_N"], sig * z, rtol=1e-15)
    np.testing.assert_allclose(e_N, out.true_errors["white_N"], atol=1e-6)


def test_gnss_position_gauss_markov_part():
    n, dt, tau, s = 20000, 1.0, 50.0, 3.0
    tr = static_truth(np.arange(n) * dt)
    out = simulate_gnss_position(
        tr, GnssPositionParams(sigma_N=0.0, gm_sigma_N=(s, s, 0.0), gm_tau=tau), 2
    )
    g = out.true_errors["gauss_markov_N"]
    assert np.all(g[:, 2] == 0)
    # lag-1 correlation e^{−Δt/τ}; the estimator's σ ≈ √((1 − φ²)/n_eff) with n_eff = n·Δt/(2τ)
    phi = math.exp(-dt / tau)
    r1 = np.mean(g[1:, :2] * g[:-1, :2]) / np.mean(g[:, :2] ** 2)
    assert abs(r1 - phi) < 5 * math.sqrt((1 - phi**2) / (2 * n * dt / (2 * tau)))
    e_N = np.einsum("ij,ni->nj", ned_of(tr.n_EB_E[0]), out.fields["p_ES_E"] - tr.p_EB_E)
    np.testing.assert_allclose(e_N, g, atol=1e-6)


def test_gnss_velocity_lever_arm_finite_difference():
    t = np.linspace(0.0, 30.0, 61)
    h = 1e-3
    l_B = np.array([2.0, 1.0, -3.0])
    tr = helix_truth(t)
    out = simulate_gnss_velocity(tr, GnssVelocityParams(p_BS_B=l_B, sigma_N=0.0), 0)
    fd = (sensor_position(helix_truth(t + h), l_B) - sensor_position(helix_truth(t - h), l_B)) / (
        2 * h
    )
    np.testing.assert_allclose(out.fields["v_ES_E"], fd, rtol=0, atol=1e-5)
    # closed form: a static vehicle spinning at ω about z gives ω × l (in B)
    w = 0.3
    ts = static_truth(np.zeros(1))
    ts.omega_EB_B = np.array([[0.0, 0.0, w]])
    v = simulate_gnss_velocity(ts, GnssVelocityParams(p_BS_B=(1.0, 0.0, 0.0),
                                                           sigma_N=0.0), 0).fields["v_ES_E"]
    np.testing.assert_allclose(ts.R_EB[0].T @ v[0], [0.0, w, 0.0], atol=1e-12)


# ------------------------------------------------------------------------------------------
# DVL


def test_dvl_rotated_mount_closed_form():
    # vehicle going north at 2 m/s, heading north, level; DVL rotated 90° about z
    n = 5
    tr = static_truth(np.arange(n) * 1.0, depth=50.0)
    tr.v_EB_E = np.tile(tr.R_EB[0] @ [2.0, 0.0, 0.0], (n, 1))
    out = simulate_dvl_bottom_track(tr, DvlParams(R_BS=rot_z(math.pi / 2), sigma=0.0), 0)
    np.testing.assert_allclose(out.fields["v_ES_S"], np.tile([0.0, -2.0, 0.0], (n, 1)), atol=1e-12)
    assert out.kind == "dvl_bottom_track" and out.sigma.shape == (n, 3)
    assert "altitude" not in out.fields


def test_dvl_lever_arm_and_mount_finite_difference():
    t = np.linspace(0.0, 20.0, 41)
    h = 1e-3
    l_B = np.array([0.5, -0.3, 1.2])
    R_BS = zyx2R(0.7, -0.2, 0.4)
    tr = helix_truth(t, rate=0.3)
    out = simulate_dvl_bottom_track(tr, DvlParams(p_BS_B=l_B, R_BS=R_BS, sigma=0.0), 0)
    v_E = (sensor_position(helix_truth(t + h, rate=0.3), l_B)
           - sensor_position(helix_truth(t - h, rate=0.3), l_B)) / (2 * h)
    R_SE = R_BS.T @ np.swapaxes(tr.R_EB, -1, -2)
    np.testing.assert_allclose(out.fields["v_ES_S"], np.einsum("nij,nj->ni", R_SE, v_E), atol=1e-5)


def test_dvl_error_model_and_constants_statistics():
    # the model v = (I + diag s) R_mis v_true + b + w with the drawn constants
    tr = static_truth(np.arange(4.0), depth=30.0, yaw=1.0)
    v_B = np.array([1.5, 0.2, -0.1])
    tr.v_EB_E = np.tile(tr.R_EB[0] @ v_B, (4, 1))
    prm = DvlParams(scale_sigma=0.01, bias_sigma=0.02, misalignment_sigma=0.03, sigma=0.0)
    out = simulate_dvl_bottom_track(tr, prm, 4)
    te = out.true_errors
    ref = (np.eye(3) + np.diag(te["scale_factor"])) @ rotvec2R(te["misalignment"]) @ v_B
    np.testing.assert_allclose(out.fields["v_ES_S"], np.tile(ref + te["bias"], (4, 1)), atol=1e-12)
    # across seeds, the constants have the configured σ
    K = 400
    draws = {k: [] for k in ("scale_factor", "bias", "misalignment")}
    for seed in range(K):
        te = simulate_dvl_bottom_track(tr, prm, seed).true_errors
        for k in draws:
            draws[k].append(te[k])
    for k, s in (("scale_factor", 0.01), ("bias", 0.02), ("misalignment", 0.03)):
        d = np.array(draws[k])
        assert chi2_ok(np.mean(d**2), s**2, d.size), k


def test_dvl_white_noise_statistics_independent_of_other_processes():
    n = 20000
    tr = static_truth(np.arange(n) * 0.2, depth=40.0)
    sig = np.array([0.003, 0.004, 0.01])
    out = simulate_dvl_bottom_track(tr, DvlParams(sigma=sig), 8)
    e = out.fields["v_ES_S"]
    for j in range(3):
        assert chi2_ok(np.mean(e[:, j] ** 2), sig[j] ** 2, n)
    np.testing.assert_allclose(out.sigma, np.tile(sig, (n, 1)))
    # adding the constant error processes leaves the white noise unchanged
    out2 = simulate_dvl_bottom_track(tr, DvlParams(sigma=sig, bias_sigma=0.1, scale_sigma=0.01), 8)
    np.testing.assert_array_equal(out2.true_errors["white"], out.true_errors["white"])


def test_dvl_altitude_and_range_dropouts():
    t = np.arange(0.0, 200.0, 0.5)
    n_E = nv.lat_lon2n_E(LAT, LON)
    depth = 1.0 * t  # diving straight down at 1 m/s
    p = nv.n_EB_E2p_EB_E(n_E, depth)
    R_EB = np.broadcast_to(nv.n_E2R_EN(n_E), (t.size, 3, 3)).copy()
    tr = make_truth(t, p, R_EB, np.tile(-n_E, (t.size, 1)), np.zeros((t.size, 3)))
    l_B = np.array([0.0, 0.0, 0.5])  # DVL 0.5 m below B
    prm = DvlParams(p_BS_B=l_B, seabed=150.0, min_range=0.7, max_range=100.2, sigma=0.0)
    out = simulate_dvl_bottom_track(tr, prm, 0)
    alt = 150.0 - (depth + 0.5)
    keep = (alt >= 0.7) & (alt <= 100.2)  # no sample on a limit
    np.testing.assert_array_equal(out.t, t[keep])
    np.testing.assert_allclose(out.fields["altitude"], alt[keep], atol=1e-6)
    np.testing.assert_allclose(out.fields["v_ES_S"], np.tile([0.0, 0.0, 1.0], (keep.sum(), 1)),
                               atol=1e-9)
    # invalid="nan" keeps the rows, NaN values, quality 0
    out_nan = simulate_dvl_bottom_track(tr, DvlParams(p_BS_B=l_B, seabed=150.0, min_range=0.7,
                                             max_range=100.2, sigma=0.0, invalid="nan"), 0)
    assert out_nan.t.size == t.size
    assert np.all(np.isnan(out_nan.fields["v_ES_S"][~keep]))
    assert np.all(out_nan.quality[~keep] == 0)
    np.testing.assert_array_equal(out_nan.fields["v_ES_S"][keep], out.fields["v_ES_S"])
    # a callable seabed (sloping with depth is not needed: a function of position)
    out_c = simulate_dvl_bottom_track(
        tr, DvlParams(p_BS_B=l_B, seabed=lambda n_E: np.full(len(n_E), 150.0), min_range=0.7,
                      max_range=100.2, sigma=0.0), 0)
    np.testing.assert_array_equal(out_c.fields["altitude"], out.fields["altitude"])


def test_dvl_bottom_lock_loss_probability():
    n, p = 20000, 0.3
    tr = static_truth(np.arange(n) * 0.2, depth=10.0)
    out = simulate_dvl_bottom_track(tr, DvlParams(lock_loss_prob=p), 3)
    kept = out.t.size
    assert abs(kept - n * (1 - p)) < stats.norm.ppf(1 - P / 2) * math.sqrt(n * p * (1 - p))
    # the white noise of the kept samples is the same realisation as without lock loss
    full = simulate_dvl_bottom_track(tr, DvlParams(), 3)
    sel = np.isin(full.t, out.t)
    np.testing.assert_array_equal(full.fields["v_ES_S"][sel], out.fields["v_ES_S"])


def test_dvl_altitude_dependent_lock_loss():
    # lock-loss probability rising linearly with altitude: the kept fraction per altitude bin
    n = 40000
    t = np.arange(n) * 0.1
    n_E = nv.lat_lon2n_E(LAT, LON)
    depth = 100.0 * (t / t[-1])  # altitude 200 → 100 m over a flat seabed at 200 m
    tr = make_truth(t, nv.n_EB_E2p_EB_E(n_E, depth),
                    np.broadcast_to(nv.n_E2R_EN(n_E), (n, 3, 3)).copy(),
                    np.tile(-n_E * 100.0 / t[-1], (n, 1)), np.zeros((n, 3)))

    def p_loss(alt):
        return np.clip((alt - 100.0) / 200.0, 0.0, 1.0)  # 0.5 at 200 m, 0 at 100 m

    out = simulate_dvl_bottom_track(tr, DvlParams(seabed=200.0, lock_loss_prob=p_loss), 6)
    alt = 200.0 - depth
    expected = np.sum(1 - p_loss(alt))
    var = np.sum(p_loss(alt) * (1 - p_loss(alt)))
    assert abs(out.t.size - expected) < stats.norm.ppf(1 - P / 2) * math.sqrt(var)
    hi = alt > 150.0  # losses concentrated at high altitude
    kept_hi = np.isin(t[hi], out.t).mean()
    kept_lo = np.isin(t[~hi], out.t).mean()
    assert kept_hi < kept_lo - 0.1
    with pytest.raises(ValueError, match="needs a seabed"):
        DvlParams(lock_loss_prob=p_loss)


def test_dvl_water_track_current():
    n = 3
    tr = static_truth(np.arange(n) * 1.0, depth=20.0, yaw=math.pi / 2)  # heading east
    cur = np.array([0.5, 0.2, 0.0])  # v_EW_N
    out = simulate_dvl_water_track(tr, DvlWaterParams(current_N=cur, sigma=0.0), 0)
    # v_WS_N = −cur; in B (heading east): x_B = east, y_B = south
    np.testing.assert_allclose(out.fields["v_WS_S"], np.tile([-0.2, 0.5, 0.0], (n, 1)), atol=1e-12)
    assert out.kind == "dvl_water_track"
    # a current field depending on (t, n_EB_E, z_EB), vectorised

    def field(t, n_E, z):
        return np.stack([0.01 * z, 0.001 * t, 0.0 * t], axis=-1)

    out2 = simulate_dvl_water_track(tr, DvlWaterParams(current_N=field, sigma=0.0), 0)
    exp = np.stack([-0.001 * tr.t, 0.01 * 20.0 * np.ones(n), np.zeros(n)], axis=-1)
    np.testing.assert_allclose(out2.fields["v_WS_S"], exp, atol=1e-9)
    with pytest.raises(ValueError, match="simulate_dvl_water_track"):
        simulate_dvl_bottom_track(tr, DvlWaterParams(), 0)


# ------------------------------------------------------------------------------------------
# depth, compass, heading, ZUPT


def test_depth_lever_arm_and_roll_against_pymap3d():
    roll, pitch = 0.5, -0.2
    tr = static_truth(np.arange(2.0), depth=100.0, yaw=0.3, pitch=pitch, roll=roll)
    l_B = np.array([0.4, 0.3, 1.0])
    out = simulate_depth(tr, DepthParams(p_BS_B=l_B, sigma=0.0), 0)
    l_N = zyx2R(0.3, pitch, roll) @ l_B
    _, _, h = pymap3d.ned2geodetic(*l_N, LAT, LON, -100.0, deg=False)
    np.testing.assert_allclose(out.fields["depth"], -h, atol=1e-6)
    # first-order approximation z_EB + [R_NB l]_down (level lever arm of 1 m: curvature ~1e-7 m)
    assert out.fields["depth"][0] == pytest.approx(100.0 + l_N[2], abs=1e-5)
    # pure roll with a vertical lever arm: cos(roll)
    tr2 = static_truth(np.arange(1.0), depth=100.0, roll=roll)
    d = simulate_depth(tr2, DepthParams(p_BS_B=(0, 0, 1.0), sigma=0.0), 0).fields["depth"]
    assert d[0] == pytest.approx(100.0 + math.cos(roll), abs=1e-6)


def test_depth_errors():
    n = 20000
    tr = static_truth(np.arange(n) * 0.1, depth=200.0)
    out = simulate_depth(tr, DepthParams(sigma=0.05, bias=0.3), 9)
    e = out.fields["depth"] - 200.0 - 0.3
    assert chi2_ok(np.mean(e**2), 0.05**2, n)
    out2 = simulate_depth(tr, DepthParams(sigma=0.0, scale_sigma=0.01, bias_sigma=0.1), 9)
    s, b = float(out2.true_errors["scale_factor"]), float(out2.true_errors["bias"])
    np.testing.assert_allclose(out2.fields["depth"], (1 + s) * 200.0 + b, atol=1e-9)
    assert s != 0 and b != 0


def test_compass_mounting_yaw_and_wrap():
    tr = static_truth(np.arange(2.0), yaw=math.radians(170.0))
    out = simulate_compass(tr, CompassParams(R_BS=rot_z(math.radians(20.0)), sigma=0.0), 0)
    np.testing.assert_allclose(out.fields["heading"], math.radians(-170.0), atol=1e-12)
    # a general attitude and mounting against SciPy's Euler decomposition
    ypr, R_BS = (2.5, 0.3, -0.6), zyx2R(-0.4, 0.2, 0.1)
    tr2 = static_truth(np.arange(1.0), yaw=ypr[0], pitch=ypr[1], roll=ypr[2])
    h = simulate_compass(tr2, CompassParams(R_BS=R_BS, sigma=0.0), 0).fields["heading"]
    R_NS = Rotation.from_euler("ZYX", ypr) * Rotation.from_matrix(R_BS)
    assert h[0] == pytest.approx(R_NS.as_euler("ZYX")[0], abs=1e-12)


def test_compass_noise_statistics_and_wrapping_range():
    n = 20000
    tr = static_truth(np.arange(n) * 0.1, yaw=math.pi - 1e-3)
    out = simulate_compass(tr, CompassParams(sigma=0.02), 5)
    e = wrap_angle(out.fields["heading"] - (math.pi - 1e-3))
    assert chi2_ok(np.mean(e**2), 0.02**2, n)
    h = out.fields["heading"]
    assert np.all((h > -math.pi) & (h <= math.pi)) and np.any(h < 0)  # wrapped across ±π
    # adding a Gauss–Markov process leaves the white part unchanged
    out2 = simulate_compass(tr, CompassParams(sigma=0.02, gm_sigma=0.05, gm_tau=30.0), 5)
    np.testing.assert_array_equal(out2.true_errors["white"], out.true_errors["white"])
    np.testing.assert_allclose(
        wrap_angle(out2.fields["heading"] - out.fields["heading"]),
        out2.true_errors["gauss_markov"], atol=1e-12,
    )
    # and a random-constant bias (its own sub-stream) shifts every sample by the same amount
    out3 = simulate_compass(tr, CompassParams(sigma=0.02, bias_sigma=0.05), 5)
    b = float(out3.true_errors["bias"])
    np.testing.assert_allclose(wrap_angle(out3.fields["heading"] - out.fields["heading"]), b,
                               atol=1e-12)
    assert b == pytest.approx(0.05 * sensor_rng(5, "compass", "bias").standard_normal(), rel=1e-12)


def test_wrap_angle():
    x = np.array([-3 * math.pi, -math.pi, 0.0, math.pi, 3 * math.pi + 0.1, -0.5])
    np.testing.assert_allclose(wrap_angle(x), [math.pi, math.pi, 0.0, math.pi, -math.pi + 0.1,
                                                 -0.5], atol=1e-12)
    # one rule for simulator, measurement models and report (navlab.rotations)
    from navlab import rotations
    from navlab.estimation.models import base as models_base
    from navlab.report import errors as report_errors

    assert wrap_angle is rotations.wrap_angle is models_base.wrap_angle \
        is report_errors.wrap_angle


def test_gnss_heading_closed_form_and_sigma_per_metre():
    psi, phi = math.radians(30.0), math.radians(25.0)
    tr = static_truth(np.arange(1.0), yaw=psi, pitch=0.0, roll=phi)
    # baseline along body y: heading ψ + 90° for any roll |φ| < 90°
    out = simulate_gnss_heading(tr, GnssHeadingParams(R_BS=rot_z(math.pi / 2), sigma=0.0), 0)
    assert out.fields["heading"][0] == pytest.approx(psi + math.pi / 2, abs=1e-12)
    # baseline pitched up in the body (rotation about y) keeps the heading ψ
    tr2 = static_truth(np.arange(1.0), yaw=psi, pitch=0.2)
    h = simulate_gnss_heading(tr2, GnssHeadingParams(R_BS=rot_y(0.4), sigma=0.0), 0)
    assert h.fields["heading"][0] == pytest.approx(psi, abs=1e-12)
    prm = GnssHeadingParams(sigma_angle_per_m=0.01, baseline_length=2.5)
    assert prm.sigma_heading == pytest.approx(0.004)
    n = 20000
    o = simulate_gnss_heading(static_truth(np.arange(n) * 1.0, yaw=psi), prm, 1)
    assert chi2_ok(np.mean((o.fields["heading"] - psi) ** 2), 0.004**2, n)
    np.testing.assert_allclose(o.sigma, 0.004)
    np.testing.assert_array_equal(o.fields["baseline_length"], 2.5)


def test_zupt_only_at_standstill():
    t = np.arange(0.0, 20.0, 0.5)
    tr = static_truth(t)
    v = np.where(t[:, None] < 10.0, 0.0, 1.0) * tr.R_EB[0][:, 0]
    tr.v_EB_E = v
    tr.omega_EB_B = np.where((t > 4.0) & (t < 6.0), 0.1, 0.0)[:, None] * np.array([0, 0, 1.0])
    out = simulate_zupt(tr, ZuptParams(sigma=0.02), 0)
    still = (t < 10.0) & ~((t > 4.0) & (t < 6.0))
    np.testing.assert_array_equal(out.t, t[still])
    np.testing.assert_array_equal(out.fields["v_EB_E"], 0.0)
    np.testing.assert_allclose(out.sigma, 0.02)
    out2 = simulate_zupt(tr, ZuptParams(rate_threshold=None), 0)
    np.testing.assert_array_equal(out2.t, t[t < 10.0])


# ------------------------------------------------------------------------------------------
# USBL and acoustic range


def test_usbl_slant_range_sigma_and_cov():
    tr = static_truth(np.arange(1.0), depth=1000.0)
    prm = UsblParams(ship=(LAT, LON), sigma0_h=0.5, k_h=0.002, sigma0_v=0.3, k_v=0.004,
                       report_factor=1.0)
    out = simulate_usbl(tr, prm, 0)
    assert out.true_errors["slant_range"][0] == pytest.approx(1000.0, abs=1e-6)
    s_h, s_v = math.hypot(0.5, 2.0), math.hypot(0.3, 4.0)
    R_EN = ned_of(tr.n_EB_E[0])
    np.testing.assert_allclose(R_EN.T @ out.cov[0] @ R_EN, np.diag([s_h**2, s_h**2, s_v**2]),
                               atol=1e-9)


def test_usbl_normalised_errors_and_moving_ship():
    n = 20000
    t = np.arange(n) * 1.0
    depth = 100.0 + 0.1 * t  # ranges from 100 m to 2100 m
    n_E = nv.lat_lon2n_E(LAT, LON)
    p = nv.n_EB_E2p_EB_E(n_E, depth)
    tr = make_truth(t, p, np.broadcast_to(nv.n_E2R_EN(n_E), (n, 3, 3)).copy(),
                    np.tile(-0.1 * n_E, (n, 1)), np.zeros((n, 3)))

    def ship(tt):  # ship drifting east, ~1 m/s
        return nv.lat_lon2n_E(LAT, LON + 1.0 / 6.4e6 / math.cos(LAT) * tt)

    prm = UsblParams(ship=ship, ship_depth=5.0, sigma0_h=0.5, k_h=0.01, sigma0_v=0.2,
                       k_v=0.005)
    out = simulate_usbl(tr, prm, 21)
    r = nv.delta(ship(t), n_E, 5.0, depth).distance  # independent slant range
    np.testing.assert_allclose(out.true_errors["slant_range"], r, rtol=1e-9)
    s = np.stack([np.hypot(0.5, 0.01 * r)] * 2 + [np.hypot(0.2, 0.005 * r)], axis=-1)
    e_N = np.einsum("ij,ni->nj", nv.n_E2R_EN(n_E), out.fields["p_ES_E"] - p) / s
    for j in range(3):
        assert chi2_ok(np.mean(e_N[:, j] ** 2), 1.0, n)


def test_range_static_twtt():
    tr = static_truth(np.arange(3.0), depth=50.0, yaw=0.5)
    l_B = np.array([1.0, 0.5, 0.8])
    p_O = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(LAT + 2e-5, LON - 1e-5), 400.0)
    geo = np.linalg.norm(p_O - sensor_position(tr, l_B), axis=-1)
    out = simulate_range(tr, RangeParams(p_BS_B=l_B, p_EO_E=p_O, sigma=0.0,
                                             transponder_id=7, turnaround=0.02), 0)
    np.testing.assert_allclose(out.fields["range"], geo, rtol=1e-12)
    np.testing.assert_allclose(out.true_errors["twtt"], 2 * geo / 1500.0 + 0.02, rtol=1e-12)
    np.testing.assert_array_equal(out.fields["transponder_id"], 7)
    np.testing.assert_allclose(out.fields["p_EO_E"], np.tile(p_O, (3, 1)))
    # wrong assumed sound speed scales the range
    out2 = simulate_range(tr, RangeParams(p_BS_B=l_B, p_EO_E=p_O, sigma=0.0, c_true=1480.0,
                                              c_assumed=1500.0), 0)
    np.testing.assert_allclose(out2.fields["range"], geo * 1500.0 / 1480.0, rtol=1e-12)


def test_range_moving_vehicle_against_root_finding():
    v_E = np.array([30.0, -40.0, 12.0])  # fast (~51 m/s) to make the motion term visible
    t = np.array([0.0, 5.0, 10.0])
    tr = helix_truth(t, v_E=v_E, rate=0.0)
    p_O = tr.p_EB_E[0] + np.array([900.0, 1200.0, -300.0])
    c, tat = 1490.0, 0.1
    out = simulate_range(tr, RangeParams(p_EO_E=p_O, sigma=0.0, c_true=c, c_assumed=c,
                                             turnaround=tat), 0)
    for i in range(t.size):
        p0 = tr.p_EB_E[i]
        t1 = np.linalg.norm(p_O - p0) / c + tat

        def f(tau, p0=p0, t1=t1):
            return np.linalg.norm(p_O - (p0 + v_E * (t1 + tau))) - c * tau

        tau = optimize.brentq(f, 0.0, 10.0, xtol=1e-14, rtol=1e-15)
        assert out.true_errors["twtt"][i] == pytest.approx(t1 + tau, rel=1e-12)
        assert out.fields["range"][i] == pytest.approx(c / 2 * (t1 - tat + tau), rel=1e-12)
    # the motion term is not negligible here (range differs from the static geometry)
    geo = np.linalg.norm(p_O - tr.p_EB_E, axis=-1)
    assert np.all(np.abs(out.fields["range"] - geo) > 1.0)


def test_range_noise_statistics():
    n = 20000
    tr = static_truth(np.arange(n) * 1.0, depth=50.0)
    p_O = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(LAT + 1e-4, LON), 300.0)
    out = simulate_range(tr, RangeParams(p_EO_E=p_O, sigma=0.2), 2)
    e = out.true_errors["range"]
    assert chi2_ok(np.mean(e**2), 0.04, n)


# ------------------------------------------------------------------------------------------
# outages, determinism and independence


def test_gnss_outages_drop_or_nan():
    t = np.arange(0.0, 100.0, 1.0)
    tr = static_truth(t)
    a = simulate_gnss_position(tr, GnssPositionParams(outages=[(10.0, 20.0), (50.0, 51.0)]),
                                 1)
    keep = ~(((t >= 10) & (t < 20)) | (t == 50))
    np.testing.assert_array_equal(a.t, t[keep])
    np.testing.assert_array_equal(a.t_true, t[keep])
    b = simulate_gnss_position(tr, GnssPositionParams(), 1)
    np.testing.assert_array_equal(a.fields["p_ES_E"], b.fields["p_ES_E"][keep])
    assert a.cov.shape[0] == keep.sum() and a.true_errors["white_N"].shape[0] == keep.sum()
    c = simulate_gnss_position(tr, GnssPositionParams(outages=[(10.0, 20.0)], invalid="nan"),
                                 1)
    assert c.t.size == t.size and np.all(np.isnan(c.fields["p_ES_E"][10:20]))
    np.testing.assert_array_equal(c.quality, np.where((t >= 10) & (t < 20), 0, 1))


SIMS = [
    (simulate_gnss_position, GnssPositionParams(gm_sigma_N=1.0)),
    (simulate_gnss_velocity, GnssVelocityParams()),
    (simulate_dvl_bottom_track, DvlParams(bias_sigma=0.01, seabed=100.0, altitude_sigma=0.1,
                                 lock_loss_prob=0.1)),
    (simulate_dvl_water_track, DvlWaterParams(scale_sigma=0.01)),
    (simulate_depth, DepthParams(bias_sigma=0.1)),
    (simulate_compass, CompassParams(gm_sigma=0.01, bias_sigma=0.02)),
    (simulate_gnss_heading, GnssHeadingParams(sigma=0.01)),
    (simulate_usbl, UsblParams(ship=(LAT, LON), gm_sigma_N=0.5)),
    (simulate_range, RangeParams(p_EO_E=(0.0, 0.0, 0.0))),
]


@pytest.mark.parametrize(("sim", "prm"), SIMS, ids=lambda x: getattr(x, "__name__", ""))
def test_same_seed_same_numbers_other_seed_other_numbers(sim, prm):
    tr = static_truth(np.arange(50) * 1.0, depth=30.0)
    a, b, c = sim(tr, prm, 3), sim(tr, prm, 3), sim(tr, prm, 4)
    key = next(iter(a.fields))
    np.testing.assert_array_equal(a.fields[key], b.fields[key])
    np.testing.assert_array_equal(a.t, b.t)
    assert not np.array_equal(a.fields[key], c.fields[key])
    # the factory form is equivalent to the master seed
    d = sim(tr, prm, rng_factory(3, prm.name))
    np.testing.assert_array_equal(a.fields[key], d.fields[key])


def test_sensor_name_selects_streams_and_gm_does_not_change_white():
    tr = static_truth(np.arange(100) * 1.0)
    g1 = simulate_gnss_position(tr, GnssPositionParams(name="gnss1"), 5)
    g2 = simulate_gnss_position(tr, GnssPositionParams(name="gnss2"), 5)
    assert not np.array_equal(g1.true_errors["white_N"], g2.true_errors["white_N"])
    g1b = simulate_gnss_position(tr, GnssPositionParams(name="gnss1", gm_sigma_N=2.0), 5)
    np.testing.assert_array_equal(g1b.true_errors["white_N"], g1.true_errors["white_N"])


def test_simulate_driver_with_measurement_times():
    class Traj:  # duck-typed trajectory: the helix
        t0, t_end = 0.0, 10.0

        def truth(self, t):
            return helix_truth(t)

    mt = MeasurementTimes(rate_hz=2.0, latency=0.1, jitter_sigma=1e-3, dropouts=[(3.0, 5.0)])
    params = GnssVelocityParams(sigma_N=0.0)
    out = simulate_sensors({"gnss_velocity": (params, mt)}, Traj(), 9)["gnss_velocity"]
    ref = mt.times(0.0, 10.0, sensor_rng(9, "gnss_velocity", "times"))
    np.testing.assert_array_equal(out.t_true, ref.t_true)
    np.testing.assert_array_equal(out.t, ref.t_stamp)
    np.testing.assert_allclose(out.fields["v_ES_E"], np.tile([3.0, -2.0, 1.0], (len(out), 1)),
                               atol=1e-12)


def test_with_trajectory_simulator():
    traj = Trajectory(InitialState(lat=LAT, lon=LON, height=-30.0, yaw=0.5, v_EB_B=(2.0, 0, 0)),
                      [Segment(20.0, omega_LB_B=(0.0, 0.0, 0.05))])
    truth = traj.truth(np.arange(0.0, 20.0, 1.0))
    l_B = np.array([1.0, 0.5, 0.2])
    R_BS = rot_x(0.1) @ rot_z(0.5)
    out = simulate_dvl_bottom_track(truth, DvlParams(p_BS_B=l_B, R_BS=R_BS, sigma=0.0), 0)
    ref = R_BS.T @ (truth.v_EB_B + np.cross(truth.omega_EB_B, l_B)).T
    np.testing.assert_allclose(out.fields["v_ES_S"], ref.T, atol=1e-9)


def test_outputs_convert_to_validated_dataset_streams():
    tr = static_truth(np.arange(20) * 1.0, depth=30.0)
    extra = [
        (simulate_zupt, ZuptParams(rate_threshold=None)),
        (simulate_dvl_bottom_track, DvlParams(seabed=100.0, lock_loss_prob=0.3, invalid="nan")),
        (simulate_gnss_position, GnssPositionParams(outages=[(3.0, 5.0)], invalid="nan")),
    ]
    for sim, prm in SIMS + extra:
        out = sim(tr, prm, 1, tr.t + 0.01)
        s = out.to_stream()
        assert s.kind == out.kind and s.name == prm.name
        np.testing.assert_array_equal(s.t, out.t)
        np.testing.assert_array_equal(out.t, out.t_true + 0.01)


# ------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (GnssPositionParams, {"sigma_N": (1.0, -1.0, 1.0)}, r"GnssPositionParams\.sigma_N"),
        (GnssPositionParams, {"gm_tau": 0.0}, r"GnssPositionParams\.gm_tau"),
        (GnssPositionParams, {"outages": [(5.0, 1.0)]}, r"GnssPositionParams\.outages\[0\]"),
        (GnssPositionParams, {"p_BS_B": (1.0, 2.0)}, r"GnssPositionParams\.p_BS_B"),
        (GnssPositionParams, {"quality": 0}, r"GnssPositionParams\.quality"),
        (GnssVelocityParams, {"report_factor": -1.0}, r"GnssVelocityParams\.report_factor"),
        (DvlParams, {"R_BS": np.diag([1.0, 1.0, -1.0])}, r"DvlParams\.R_BS"),
        (DvlParams, {"bias_sigma": -0.1}, r"DvlParams\.bias_sigma"),
        (DvlParams, {"lock_loss_prob": 1.5}, r"DvlParams\.lock_loss_prob"),
        (DvlParams, {"min_range": 5.0, "max_range": 2.0}, r"DvlParams\.max_range"),
        (DvlParams, {"invalid": "skip"}, r"DvlParams\.invalid"),
        (DvlWaterParams, {"current_N": (1.0, float("nan"), 0.0)}, r"DvlWaterParams\.current_N"),
        (DepthParams, {"sigma": -0.01}, r"DepthParams\.sigma"),
        (CompassParams, {"gm_tau": -5.0}, r"CompassParams\.gm_tau"),
        (ZuptParams, {"speed_threshold": 0.0}, r"ZuptParams\.speed_threshold"),
        (GnssHeadingParams, {}, "exactly one of sigma and sigma_angle_per_m"),
        (GnssHeadingParams, {"sigma": 0.1, "baseline_length": 0.0},
         r"GnssHeadingParams\.baseline_length"),
        (UsblParams, {"k_h": -0.001}, r"UsblParams\.k_h"),
        (UsblParams, {"ship": (1.0, 2.0, 3.0)}, r"UsblParams\.ship"),
        (RangeParams, {"c_true": 0.0}, r"RangeParams\.c_true"),
        (RangeParams, {"transponder_id": 1.5}, r"RangeParams\.transponder_id"),
        (RangeParams, {"name": ""}, r"RangeParams\.name"),
    ],
)
def test_bad_parameters_name_the_parameter(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_bad_truth_and_calls():
    tr = static_truth(np.arange(5.0))
    del tr.omega_EB_B
    with pytest.raises(ValueError, match="omega_EB_B"):
        simulate_gnss_velocity(tr, GnssVelocityParams(), 0)
    tr = static_truth(np.arange(5.0))
    tr.R_EB = tr.R_EB[:4]
    with pytest.raises(ValueError, match=r"truth\.R_EB has shape"):
        simulate_compass(tr, CompassParams(), 0)
    tr = static_truth(np.array([0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="strictly increasing"):
        simulate_depth(tr, DepthParams(), 0)
    tr = static_truth(np.arange(5.0))
    with pytest.raises(ValueError, match="t_stamp has shape"):
        simulate_depth(tr, DepthParams(), 0, t_stamp=np.arange(4.0))
    with pytest.raises(ValueError, match="params must be a DepthParams"):
        simulate_depth(tr, CompassParams(), 0)
    with pytest.raises(ValueError, match="rng must be"):
        simulate_depth(tr, DepthParams(), "seed")


def test_empty_and_single_sample():
    for sim, prm in SIMS:
        out = sim(static_truth(np.zeros(1), depth=30.0), prm, 0)
        assert len(out) <= 1
        out0 = sim(static_truth(np.zeros(0), depth=30.0), prm, 0)
        assert len(out0) == 0


@pytest.mark.parametrize("cls, field", [(ZuptParams, "speed_threshold"),
                                        (DepthParams, "sigma"), (DvlParams, "sigma"),
                                        (CompassParams, "gm_tau")])
def test_params_refuse_none_for_required_numbers(cls, field):
    """``None`` is not a number: a required parameter given as ``None`` is refused with the
    field named (only the documented optional ones may be ``None``)."""
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{field} must be (a number|finite)"):
        cls(**{field: None})
