"""Tests of navlab.sensors.imu: specification, presets, unit conversions and the simulator.

Statistical tolerances follow tests/test_errors.py (χ² bounds at P = 1e-6 for variances of n iid
values, Z = 5 standard errors for Allan deviations with the conservative cluster count).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import stats

from navlab import units
from navlab.sensors.imu import AccelSpec, GyroSpec, ImuSpec, imu_preset, simulate_imu
from navlab.sim import errors as E
from navlab.sim.seeding import sensor_rng

Z = 5.0
DEG = math.pi / 180.0
G0 = 9.80665


def chi2_ok(x: np.ndarray, sigma2: float) -> bool:
    x = np.ravel(x)
    n = x.size
    r = np.mean(x * x) / sigma2
    return stats.chi2.ppf(1e-6, n) / n < r < stats.chi2.ppf(1 - 1e-6, n) / n


def stream(n: int, dt: float = 0.005):
    """A rotating, accelerating ideal increment stream (sensor frame)."""
    t = np.arange(1, n + 1) * dt
    w = np.stack([0.1 * np.sin(0.3 * t), 0.05 * np.ones(n), -0.2 * np.cos(0.1 * t)], axis=1)
    f = np.stack([0.5 * np.cos(0.2 * t), 0.1 * np.ones(n), -9.81 + 0.3 * np.sin(t)], axis=1)
    return t, np.full(n, dt), w * dt, f * dt


# ---------------------------------------------------------------------------------------------
# specification and unit conversion


def test_preset_conversions_against_hand_computation():
    g = imu_preset("navigation").gyro.to_si()
    a = imu_preset("navigation").accel.to_si()
    assert g.bias == pytest.approx(0.005 * DEG / 3600, rel=1e-14)  # °/h → rad/s
    assert g.white == pytest.approx(0.002 * DEG / 60, rel=1e-14)  # °/√h → rad/√s
    assert g.bias_instability == pytest.approx(0.002 * DEG / 3600, rel=1e-14)
    assert g.scale_factor == pytest.approx(5e-6, rel=1e-14)
    assert g.misalignment == pytest.approx(5 * DEG / 3600, rel=1e-14)  # arcsec → rad
    assert a.bias == pytest.approx(30e-6 * G0, rel=1e-14)  # µg → m/s²
    assert a.white == pytest.approx(0.0025 / 60, rel=1e-14)  # m/s/√h → m/s/√s
    assert a.bias_tau == 3600.0
    c = imu_preset("consumer")
    assert c.gyro.to_si().bias_random_walk == pytest.approx(1.0 * DEG / 3600 / 60, rel=1e-14)
    assert c.accel.to_si().bias_random_walk == pytest.approx(10 * 1e-6 * G0 / 60, rel=1e-14)
    t = imu_preset("tactical")
    assert t.gyro.to_si().bias == pytest.approx(1.0 * DEG / 3600, rel=1e-14)
    assert t.accel.to_si().bias == pytest.approx(1e-3 * G0, rel=1e-14)
    assert t.gyro.to_si().white == pytest.approx(0.1 * DEG / 60, rel=1e-14)
    assert ImuSpec.preset("perfect") == ImuSpec(name="perfect")
    with pytest.raises(ValueError, match="presets"):
        imu_preset("military")


def test_strings_with_units_are_converted_to_the_default_unit():
    a = AccelSpec(white="40 µg/√Hz", bias="1.5 mg", bias_random_walk="2 ug/sqrt(s)")
    assert a.white == pytest.approx(40e-6 * G0 * 60, rel=1e-14)  # m/s/√h
    assert a.bias == pytest.approx(1500.0, rel=1e-14)  # µg
    assert a.bias_random_walk == pytest.approx(2 * 60, rel=1e-14)  # µg/√h
    g = GyroSpec(white="0.01 deg/s/sqrt(Hz)", misalignment="0.1 mrad", bias_tau="2 h")
    assert g.white == pytest.approx(0.01 * 60, rel=1e-14)  # °/√h
    assert g.misalignment == pytest.approx(1e-4 / (DEG / 3600), rel=1e-14)
    assert g.bias_tau == 7200.0
    assert g.to_si().white == pytest.approx(0.01 * DEG, rel=1e-14)
    # round trip: the dumped spec reads back identically
    spec = ImuSpec(gyro=g, accel=a)
    assert ImuSpec.model_validate(spec.model_dump()) == spec


def test_validation_errors_name_the_key():
    with pytest.raises(ValidationError, match=r"gyro\.white must be ≥ 0"):
        ImuSpec(gyro={"white": -0.1})
    with pytest.raises(ValidationError, match=r"accel\.bias_tau .* must be > 0"):
        ImuSpec(accel={"bias_tau": 0})
    with pytest.raises(ValidationError, match=r"accel\.bias_instability"):
        ImuSpec(accel={"bias_instability": "-3 ug"})
    with pytest.raises(ValidationError, match=r"gyro\.bias: unit 'ug'"):
        ImuSpec(gyro={"bias": "3 ug"})
    with pytest.raises(ValidationError, match=r"gyro\.scale_factor.*number"):
        ImuSpec(gyro={"scale_factor": "lots"})
    with pytest.raises(ValidationError, match=r"gyro\.arw"):
        ImuSpec(gyro={"arw": 0.1})  # unknown key (extra="forbid"); the field is 'white'
    with pytest.raises(ValidationError, match="finite"):
        GyroSpec(bias=float("nan"))
    with pytest.raises(ValidationError, match=r"gyro\.quantization"):
        GyroSpec(quantization=True)
    with pytest.raises(ValidationError, match="extra"):
        ImuSpec(magnetometer={})


@pytest.mark.parametrize("cls", [GyroSpec, AccelSpec])
def test_unit_tables_are_consistent_with_navlab_units(cls):
    """Each field's (dimension, default unit) is a valid pair of navlab.units, to_si uses that
    unit's factor, and a bare number is stored bit-exactly (no SI round trip)."""
    assert set(cls.UNITS) == set(cls.model_fields)
    # ~15 % of these change in the last bit under x·f/f (f ≠ 1), so a round trip would fail
    xs = np.random.default_rng(0).uniform(0.5, 10.0, 40)
    for field, (dim, unit) in cls.UNITS.items():
        assert units.dimension(unit) == dim, field
        for x in xs:
            x = float(x)
            spec = cls(**{field: x})
            assert getattr(spec, field) == x, field  # exact
            assert getattr(spec.to_si(), field) == x * units.unit_factor(unit)
            assert cls(**{field: repr(x)}).model_dump()[field] == x  # unit-less string: default


@pytest.mark.parametrize("cls", [GyroSpec, AccelSpec])
def test_every_unit_of_a_fields_dimension_is_accepted(cls):
    """A string in any unit of the field's dimension lands in the default unit (hand formula
    x·f_unit/f_default), and a unit of every other dimension is rejected naming the key."""
    all_units = units.known_units()
    for field, (dim, unit) in cls.UNITS.items():
        for u in all_units:
            if units.dimension(u) == dim:
                got = getattr(cls(**{field: f"2.5 {u}"}), field)
                want = 2.5 * units.unit_factor(u) / units.unit_factor(unit)
                assert got == pytest.approx(want, rel=1e-15), (field, u)
            else:
                with pytest.raises(ValidationError, match=rf"{cls.SENSOR}\.{field}: unit"):
                    cls(**{field: f"2.5 {u}"})


def test_wrong_unit_message_names_the_dimension_and_default_unit():
    with pytest.raises(ValidationError, match=r"accel\.white: unit 'deg/h' is for angular rate"
                       r", but this is velocity random walk .*a bare number is in m/s/sqrt\(h\)"):
        AccelSpec(white="1 deg/h")
    with pytest.raises(ValidationError, match=r"gyro\.white: unknown unit 'furlong'"):
        GyroSpec(white="1 furlong")
    with pytest.raises(ValidationError, match=r"gyro\.bias: expected a number"):
        GyroSpec(bias=[1.0, 2.0])
    with pytest.raises(ValidationError, match=r"accel\.bias_tau.*finite"):
        AccelSpec(bias_tau="inf s")


# ---------------------------------------------------------------------------------------------
# simulator


def test_perfect_imu_reproduces_the_input():
    t, dt, dth, dv = stream(1000)
    out = simulate_imu(imu_preset("perfect"), t, dt, dth, dv, sensor_rng(0, "imu"))
    np.testing.assert_array_equal(out.dtheta, dth)
    np.testing.assert_array_equal(out.dv, dv)
    np.testing.assert_array_equal(out.truth.gyro_bias, 0.0)
    np.testing.assert_allclose(out.omega_IS_S, dth / dt[:, None], rtol=1e-15)


def test_measurement_is_the_documented_sum_of_its_parts():
    t, dt, dth, dv = stream(20_000)
    out = simulate_imu(
        imu_preset("consumer"), t, dt, dth, dv, sensor_rng(1, "imu"), keep_details=True
    )
    d = out.truth.details
    spec = imu_preset("consumer")
    for prefix, x_true, meas, tr_bias, A, p in (
        ("g", dth, out.dtheta, out.truth.gyro_bias, out.truth.gyro_matrix, spec.gyro.to_si()),
        ("a", dv, out.dv, out.truth.accel_bias, out.truth.accel_matrix, spec.accel.to_si()),
    ):
        integral = d[f"{prefix}_bias_integral"]
        expect = x_true @ A.T + integral + d[f"{prefix}_white"] + d[f"{prefix}_quantization"]
        np.testing.assert_allclose(meas, expect, rtol=0, atol=1e-15)
        parts = d[f"{prefix}_bias_turn_on"] + d[f"{prefix}_bias_gm"] + d[f"{prefix}_bias_rw"]
        np.testing.assert_allclose(tr_bias, parts, rtol=1e-15)
        # ∫b over an interval deviates from the trapezoid of the end values by a Brownian-bridge
        # term of σ = √(q²h³/12), q² = 2σ_GM²/τ + q_RW² (h ≪ τ); 6σ bounds the max of 1.2e5 draws
        h = dt[0]
        q2 = 2 * p.bias_instability**2 / p.bias_tau + p.bias_random_walk**2
        trap = 0.5 * (tr_bias[1:] + tr_bias[:-1]) * h
        assert np.max(np.abs(integral[1:] - trap)) < 6 * math.sqrt(q2 * h**3 / 12)
    # quantization: measured increments are multiples of the step, error does not accumulate
    q = imu_preset("consumer").gyro.to_si().quantization
    np.testing.assert_allclose(out.dtheta / q, np.rint(out.dtheta / q), atol=1e-6)
    assert np.max(np.abs(np.cumsum(d["g_quantization"], axis=0))) <= q


def test_scale_factor_and_misalignment_apply_as_matrix():
    spec = ImuSpec(
        gyro={"scale_factor": 500.0, "misalignment": 200.0},
        accel={"scale_factor": 300.0, "misalignment": 100.0},
    )
    t, dt, dth, dv = stream(500)
    out = simulate_imu(spec, t, dt, dth, dv, sensor_rng(2, "imu"))
    np.testing.assert_allclose(out.dtheta, dth @ out.truth.gyro_matrix.T, rtol=0, atol=1e-18)
    np.testing.assert_allclose(out.dv, dv @ out.truth.accel_matrix.T, rtol=0, atol=1e-15)
    M = out.truth.gyro_misalignment
    assert np.all(np.diag(M) == 0) and np.all(M[~np.eye(3, dtype=bool)] != 0)


def test_random_constants_have_the_specified_sigma_across_runs():
    # 600 independent runs (child streams of one master seed) → 1800 draws per quantity
    spec = ImuSpec(
        gyro={"bias": 1.0, "scale_factor": 100.0, "misalignment": 30.0},
        accel={"bias": 500.0, "scale_factor": 200.0},
    )
    gs, a_b, g_sf, g_m, a_sf = [], [], [], [], []
    t, dt, dth, dv = stream(2)
    for run in range(600):
        tr = simulate_imu(spec, t, dt, dth, dv, sensor_rng(5, "imu", str(run))).truth
        gs.append(tr.gyro_bias[0])
        a_b.append(tr.accel_bias[0])
        g_sf.append(tr.gyro_scale_factor)
        a_sf.append(tr.accel_scale_factor)
        g_m.append(tr.gyro_misalignment[~np.eye(3, dtype=bool)])
    assert chi2_ok(np.array(gs), (1.0 * DEG / 3600) ** 2)
    assert chi2_ok(np.array(a_b), (500e-6 * G0) ** 2)
    assert chi2_ok(np.array(g_sf), 1e-8)
    assert chi2_ok(np.array(a_sf), 4e-8)
    assert chi2_ok(np.array(g_m), (30 * DEG / 3600) ** 2)


def test_white_noise_increment_and_rate_sigma_and_arw_allan():
    arw, vrw = 0.2, 0.05  # °/√h, m/s/√h
    spec = ImuSpec(gyro={"white": arw}, accel={"white": vrw})
    n, dt = 400_000, 0.01
    t, dts, dth, dv = stream(n, dt)
    out = simulate_imu(spec, t, dts, dth, dv, sensor_rng(6, "imu"))
    q_g, q_a = arw * DEG / 60, vrw / 60
    assert chi2_ok(out.dtheta - dth, q_g**2 * dt)  # increment σ = q·√Δt
    assert chi2_ok(out.f_IS_S - dv / dt, q_a**2 / dt)  # rate σ = q/√Δt
    _, adev = E.allan_deviation(out.omega_IS_S - dth / dt, dt, [1.0])
    rel = E.allan_relative_sigma(n, 100)
    assert np.all(np.abs(adev[0] / q_g - 1) < Z * rel)  # ADEV(1 s) = N


def test_gauss_markov_bias_truth_and_increment_consistency():
    spec = ImuSpec(gyro={"bias_instability": 10.0, "bias_tau": 50.0})
    n, dt = 200_000, 0.01
    t, dts, dth, dv = stream(n, dt)
    out = simulate_imu(spec, t, dts, dth, dv, sensor_rng(7, "imu"))
    sigma = 10 * DEG / 3600
    b = out.truth.gyro_bias
    # interval-average bias seen in the increments ≈ the truth bias (h/τ = 2e-4)
    err = out.omega_IS_S - dth / dt
    # (Brownian-bridge deviation σ = q·√(h/12), q = σ√(2/τ); 6σ bounds the max of 6e5 draws)
    bound = 6 * sigma * math.sqrt(2 / 50.0) * math.sqrt(dt / 12)
    assert np.max(np.abs(err[1:] - 0.5 * (b[1:] + b[:-1]))) < bound
    # wiring: the truth is exactly the GaussMarkov process with σ, τ converted by hand, drawn
    # from the documented child stream (gyro streams first; bias_gm is the second)
    child = sensor_rng(7, "imu").spawn(14)[1]
    v, integ = E.GaussMarkov(sigma, 50.0).sample_integrated(t, dts, child, 3)
    np.testing.assert_array_equal(b, v)
    eps = 4 * np.finfo(float).eps * np.max(np.abs(dth))  # rounding of (Δθ + ∫b) − Δθ
    np.testing.assert_allclose(out.dtheta - dth, integ, rtol=0, atol=eps)


def test_streams_are_independent_of_other_processes():
    t, dt, dth, dv = stream(5000)
    base = ImuSpec(gyro={"white": 0.1, "bias_instability": 1.0})
    more = ImuSpec(
        gyro={"white": 0.1, "bias_instability": 1.0, "bias_random_walk": 0.5, "quantization": 0.0},
        accel={"white": 0.05, "bias": 100.0, "scale_factor": 50.0},
    )
    a = simulate_imu(base, t, dt, dth, dv, sensor_rng(8, "imu"))
    b = simulate_imu(more, t, dt, dth, dv, sensor_rng(8, "imu"))
    c = simulate_imu(base, t, dt, dth, dv, sensor_rng(8, "imu"))
    np.testing.assert_array_equal(a.dtheta, c.dtheta)  # same seed → identical
    # accel errors on: the gyro GM bias is unchanged; the RW adds to it, nothing else moves
    gm_only = ImuSpec(gyro={"bias_instability": 1.0})
    gm_rw = ImuSpec(gyro={"bias_instability": 1.0, "bias_random_walk": 0.5})
    x = simulate_imu(gm_only, t, dt, dth, dv, sensor_rng(8, "imu"), keep_details=True)
    y = simulate_imu(gm_rw, t, dt, dth, dv, sensor_rng(8, "imu"), keep_details=True)
    np.testing.assert_array_equal(x.truth.details["g_bias_gm"], y.truth.details["g_bias_gm"])
    assert b.truth.gyro_bias.shape == (5000, 3)
    with_accel = ImuSpec(gyro=base.gyro, accel={"white": 0.05, "bias": 100.0})
    d = simulate_imu(with_accel, t, dt, dth, dv, sensor_rng(8, "imu"))
    np.testing.assert_array_equal(a.dtheta, d.dtheta)  # accel errors do not move the gyro
    assert not np.array_equal(a.dv, d.dv)
    assert not np.array_equal(
        a.dtheta, simulate_imu(base, t, dt, dth, dv, sensor_rng(9, "imu")).dtheta
    )


def test_irregular_sampling_with_a_gap():
    t, dt, dth, dv = stream(1000)
    keep = np.ones(1000, bool)
    keep[400:450] = False  # a 50-sample data gap
    out = simulate_imu(
        imu_preset("tactical"), t[keep], dt[keep], dth[keep], dv[keep], sensor_rng(1, "imu")
    )
    assert out.dtheta.shape == (950, 3) and np.all(np.isfinite(out.dtheta))


def test_bad_input_names_the_row():
    t, dt, dth, dv = stream(10)
    spec = imu_preset("navigation")
    bad = dth.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match="dtheta: row 7"):
        simulate_imu(spec, t, dt, bad, dv, sensor_rng(0, "imu"))
    with pytest.raises(ValueError, match=r"dv must have shape \(N, 3\)"):
        simulate_imu(spec, t, dt, dth, dv[:, :2], sensor_rng(0, "imu"))
    t2 = t.copy()
    t2[5] = t2[3]
    with pytest.raises(ValueError, match=r"t must be non-decreasing|overlap"):
        simulate_imu(spec, t2, dt, dth, dv, sensor_rng(0, "imu"))
