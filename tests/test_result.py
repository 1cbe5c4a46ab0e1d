"""The estimator result: σ mappings, HDF5 round trip (navlab.processing.result), CSV export
(navlab.export.csv)."""

from __future__ import annotations

import functools
import hashlib

import numpy as np
import pytest

from navlab import nvector as nv
from navlab.errors import InputError
from navlab.export import CSV_HEADER, export_csv
from navlab.ins import Compensation, NavState, apply_correction
from navlab.processing.config import FilterConfig
from navlab.processing.initial import pos_jacobian_NED
from navlab.processing.loop import run_filter
from navlab.processing.result import Result, dataset_hash, euler_jacobian, make_result
from navlab.processing.smoothing import smooth
from navlab.rotations import R2zyx, rotvec2R, zyx2R
from test_ins_filter import GnssDouble, _gnss, _imu, _imu_model, _init, _world

EXACT_HEADER = ("time_s,lat_deg,lon_deg,height_m,vel_n_mps,vel_e_mps,vel_d_mps,roll_deg,"
                "pitch_deg,yaw_deg,sd_north_m,sd_east_m,sd_down_m,sd_vel_n_mps,sd_vel_e_mps,"
                "sd_vel_d_mps,sd_roll_deg,sd_pitch_deg,sd_yaw_deg")


@functools.lru_cache(maxsize=1)
def _run():
    _, truth, _ = _world("car")
    g = _gnss(truth, 21, lever=(0.5, -0.3, -1.2))
    g.fields["p_ES_E"][30] += 80.0  # an outlier for the rejected list
    m = GnssDouble(g, lever=g.p_BS_B)
    run = run_filter(_imu("car", 21), [g], [m], _init(truth, 21),
                     FilterConfig(output_rate=5.0, gate_prob=0.9999), imu_model=_imu_model())
    return run, smooth(run)


def test_euler_jacobian_against_finite_differences():
    rng = np.random.default_rng(1)
    for _ in range(20):
        yaw, pitch, roll = rng.uniform(-3, 3), rng.uniform(-1.3, 1.3), rng.uniform(-3, 3)
        R = zyx2R(yaw, pitch, roll)
        E = euler_jacobian(roll, pitch, yaw)
        J = np.empty((3, 3))
        h = 1e-6
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            yp, pp, rp = R2zyx(rotvec2R(e) @ R)
            ym, pm, rm = R2zyx(rotvec2R(-e) @ R)
            d = np.array([rp - rm, pp - pm, yp - ym])
            J[:, j] = (np.mod(d + np.pi, 2 * np.pi) - np.pi) / (2 * h)
        np.testing.assert_allclose(np.linalg.inv(E), J, atol=1e-6)


def test_euler_sigma_monte_carlo():
    """σ of roll/pitch/yaw from E⁻¹ P Eᵀ⁻¹ matches sampled attitude errors (n = 20000: the
    relative σ error of a sample σ is 1/√(2n) = 0.5 %, bound 3 %)."""
    rng = np.random.default_rng(2)
    A = rng.normal(size=(3, 3)) * 1e-3
    P = A @ A.T + np.diag([1e-7, 2e-7, 5e-7])
    roll, pitch, yaw = 0.3, -0.5, 2.0
    R = zyx2R(yaw, pitch, roll)
    Ei = np.linalg.inv(euler_jacobian(roll, pitch, yaw))
    s_pred = np.sqrt(np.diag(Ei @ P @ Ei.T))
    eps = rng.multivariate_normal(np.zeros(3), P, size=20000)
    y, p, r = R2zyx(rotvec2R(eps) @ R)
    d = np.column_stack([r - roll, p - pitch, (y - yaw + np.pi) % (2 * np.pi) - np.pi])
    np.testing.assert_allclose(d.std(axis=0), s_pred, rtol=0.03)


def test_position_jacobian_NED_against_nvector():
    rng = np.random.default_rng(3)
    for wa in (0.0, 0.7, -2.5):
        nav = NavState.from_lat_lon(0.0, 1.1, 0.2, 350.0, yaw=0.4, wander_azimuth=wa)
        J = pos_jacobian_NED(nav.R_EL, nav.z_EB)
        R_EN = nav.R_EN
        for _ in range(3):
            d = rng.normal(size=3) * np.array([1e-7, 1e-7, 1.0])
            moved, _ = apply_correction(nav, Compensation(), {"pos": d})
            dp_N = R_EN.T @ (moved.p_EB_E() - nav.p_EB_E())
            np.testing.assert_allclose(dp_N, J @ d, atol=2e-5 * np.linalg.norm(J @ d))


def test_result_round_trip_hdf5(tmp_path):
    from navlab.estimation.gating import Readmission

    run, sm = _run()
    run.readmissions = [Readmission(1.5, "gnss", "trend", 25.0, 40.0, 3, None, 0.04),
                        Readmission(9.0, "gnss", "timeout step", 7.0, 30.0, 11, None)]
    cfg_text = "filter:\n  gate_prob: 0.9999\n"
    dsf = tmp_path / "data.h5"
    dsf.write_bytes(b"pretend dataset")
    res = make_result(run, sm, config_text=cfg_text, dataset_hash=dataset_hash(dsf))
    assert res.rejected["stream"] == ["gnss"] and res.rejected["t"].size == 1
    path = res.write(tmp_path / "res.h5")
    back = Result.read(path)
    for which in ("filter", "smoother"):
        a, b = res.solution(which), back.solution(which)
        for k in ("t", "n_EB_E", "z_EB", "lat", "lon", "height", "v_EB_N", "roll", "pitch",
                  "yaw", "omega_IB_B", "sigma_p_EB_N", "sigma_v_EB_N", "sigma_rpy"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), (which, k)
        assert a.sensors.keys() == b.sensors.keys() == {"gyro_bias", "accel_bias"}
        for k in a.sensors:
            assert np.array_equal(a.sensors[k], b.sensors[k])
            assert np.array_equal(a.sigma_sensors[k], b.sigma_sensors[k])
    for k in ("t", "innovation", "S", "nis", "accepted", "threshold", "inflation", "nis_gate"):
        assert np.array_equal(res.innovations["gnss"][k], back.innovations["gnss"][k],
                              equal_nan=k == "nis_gate"), k
    # re-admissions as records, the alignment as data (not strings)
    assert back.readmissions == run.readmissions and back.readmissions[1].lockout
    assert res.meta["alignment"]["mode"] == back.meta["alignment"]["mode"]
    np.testing.assert_array_equal(back.meta["alignment"]["sigma_pos_m"],
                                  run.alignment["sigma_pos_m"])
    assert back.innovations["gnss"]["accepted"].sum() == len(run.kf.records) - 1
    assert back.rejected["stream"] == ["gnss"]
    np.testing.assert_array_equal(back.rejected["t"], res.rejected["t"])
    assert back.config_text == cfg_text
    assert back.dataset_hash == hashlib.sha256(b"pretend dataset").hexdigest()
    np.testing.assert_array_equal(back.lever_arms["gnss"], [0.5, -0.3, -1.2])
    assert back.blocks["att"] == ["x", "y", "z"]
    # filter only
    res_f = make_result(run)
    back_f = Result.read(res_f.write(tmp_path / "f.h5"))
    assert back_f.smoother is None
    with pytest.raises(ValueError, match="no smoother"):
        back_f.solution("smoother")


def test_dataset_hash_changes_with_content(tmp_path):
    p = tmp_path / "d.h5"
    p.write_bytes(b"a" * 3_000_000)
    h1 = dataset_hash(p)
    assert h1 == hashlib.sha256(b"a" * 3_000_000).hexdigest()
    p.write_bytes(b"a" * 2_999_999 + b"b")
    assert dataset_hash(p) != h1


def test_csv_header_values_and_lever_arm(tmp_path):
    run, sm = _run()
    res = make_result(run, sm)
    assert CSV_HEADER == EXACT_HEADER
    p = export_csv(res, tmp_path / "s.csv", solution="smoother")
    lines = p.read_text().splitlines()
    assert lines[0] == EXACT_HEADER
    data = np.loadtxt(p, delimiter=",", skiprows=1)
    sol = res.smoother
    assert data.shape == (sol.t.size, 19)
    np.testing.assert_allclose(data[:, 0], sol.t, atol=1e-6)
    np.testing.assert_allclose(data[:, 1], np.rad2deg(sol.lat), atol=1e-9)
    np.testing.assert_allclose(data[:, 3], sol.height, atol=1e-4)
    np.testing.assert_allclose(data[:, 4:7], sol.v_EB_N, atol=1e-5)
    np.testing.assert_allclose(data[:, 9], np.rad2deg(sol.yaw), atol=1e-6)
    np.testing.assert_allclose(data[:, 10:13], sol.sigma_p_EB_N, rtol=1e-4)
    np.testing.assert_allclose(data[:, 16:19], np.rad2deg(sol.sigma_rpy), rtol=1e-4)
    # the antenna point: 1.4 m from the body origin, displaced by R_EB p_BS_B
    pa = export_csv(res, tmp_path / "a.csv", solution="filter", point="gnss")
    da = np.loadtxt(pa, delimiter=",", skiprows=1)
    n_a = nv.lat_lon2n_E(np.deg2rad(da[:, 1]), np.deg2rad(da[:, 2]))
    p_a = nv.n_EB_E2p_EB_E(n_a, -da[:, 3])
    f = res.filter
    R_EB = nv.n_E2R_EN(f.n_EB_E) @ f.R_NB
    expect = f.p_EB_E + np.einsum("kij,j->ki", R_EB, [0.5, -0.3, -1.2])
    assert np.abs(p_a - expect).max() < 0.02  # print precision of 1e-10 deg ≈ 1 cm
    # standing still at the start: the antenna's velocity equals the body's (ω ≈ 0); in the
    # 90° turns (ω ≈ 0.75 rad/s) it differs by |ω × p_BS_B| ≈ 0.4 m/s
    di = np.loadtxt(export_csv(res, tmp_path / "i.csv", solution="filter"), delimiter=",",
                    skiprows=1)
    assert np.abs(da[:20, 4:7] - di[:20, 4:7]).max() < 0.01
    v_point = f.v_EB_N + np.einsum("kij,kj->ki", f.R_NB, np.cross(
        f.omega_IB_B - np.einsum("kji,j->ki", R_EB, [0, 0, 7.292115e-5]), [0.5, -0.3, -1.2]))
    np.testing.assert_allclose(da[:, 4:7], v_point, atol=2e-5)
    assert np.abs(da[:, 4:7] - di[:, 4:7]).max() > 0.2
    with pytest.raises(InputError, match="dvl"):
        export_csv(res, tmp_path / "x.csv", point="dvl")
    with pytest.raises(ValueError, match="solution"):
        export_csv(res, tmp_path / "x.csv", solution="both")


def test_filter_solution_sigma_matches_truth_errors():
    """The result's N-E-D σ (P mapped through the position Jacobian) describe the actual
    position errors. One run, ~140 samples with a correlation time of tens of seconds: ≈ 5
    effective degrees of freedom, whose two-sided 99 % χ² range for the mean square is
    [0.08, 3.3]; the RMS bound [0.3, 1.8] is that range's square root."""
    run, sm = _run()
    res = make_result(run, sm)
    _, truth, _ = _world("car")
    idx = np.searchsorted(truth.t, res.filter.t - 1e-9)
    for sol in (res.filter, res.smoother):
        dp = np.einsum("kji,kj->ki", nv.n_E2R_EN(truth.n_EB_E[idx]),
                       sol.p_EB_E - truth.p_EB_E[idx])
        z = dp[::5] / sol.sigma_p_EB_N[::5]
        rms = np.sqrt((z[10:] ** 2).mean(axis=0))
        assert np.all((rms > 0.3) & (rms < 1.8)), rms


def test_solution_from_compact_rows_equals_the_one_from_full_covariances():
    """``make_result`` uses the compact per-row covariance (σ² and 3×3 pos/vel/att blocks);
    the solution from the full rebuilt covariances must be the same."""
    from navlab.processing.result import solution_from_arrays

    run, sm = _run()
    res = make_result(run, sm)
    for sol, nav, P in ((res.filter, run.out_nav, run.out_P), (res.smoother, sm.out_nav,
                                                                sm.out_P)):
        est = sol.sensors
        ref = solution_from_arrays(run.out_t, nav, P, run.layout, est, run.out_omega_IB_B)
        for key in ("sigma_p_EB_N", "sigma_v_EB_N", "sigma_rpy"):
            np.testing.assert_allclose(getattr(sol, key), getattr(ref, key), rtol=1e-12,
                                       atol=0, err_msg=key)
        for nm in est:
            np.testing.assert_allclose(sol.sigma_sensors[nm], ref.sigma_sensors[nm],
                                       rtol=1e-12, atol=0, err_msg=nm)
    # computed in row blocks: any block size gives the same numbers
    small = solution_from_arrays(run.out_t, sm.out_nav, sm.out_cov, run.layout, sm.out_est,
                                 run.out_omega_IB_B, rows=7)
    for key in ("n_EB_E", "lat", "lon", "v_EB_N", "roll", "pitch", "yaw", "sigma_p_EB_N",
                "sigma_v_EB_N", "sigma_rpy"):
        assert np.array_equal(getattr(small, key), getattr(res.smoother, key)), key
    bad = dict(run.out_cov)
    del bad["att"]
    with pytest.raises(KeyError, match="'att'"):
        solution_from_arrays(run.out_t, run.out_nav, bad, run.layout, run.out_est,
                             run.out_omega_IB_B)
    bad = {k: v[:-1] for k, v in run.out_cov.items()}
    with pytest.raises(ValueError, match="'var' has"):
        solution_from_arrays(run.out_t, run.out_nav, bad, run.layout, run.out_est,
                             run.out_omega_IB_B)
