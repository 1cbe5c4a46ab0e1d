"""The unit layer against hand computations from the datasheet definitions."""

import math

import numpy as np
import pytest

from navlab.units import (
    from_si,
    gauss_markov_psd,
    normalize_unit,
    to_si,
    unit_factor,
    white_noise_sigma,
)


@pytest.mark.parametrize(
    ("value", "unit", "si"),
    [
        (1.0, "°/√h", math.pi / 180 / 60),  # ARW: 1 °/√h = (π/180)/60 rad/√s
        (1.0, "deg/h", math.pi / 180 / 3600),
        (1.0, "°/s/√Hz", math.pi / 180),
        (1.0, "m/s/√h", 1 / 60),  # VRW
        (70.0, "µg/√Hz", 70 * 9.80665e-6),
        (30.0, "µg", 30 * 9.80665e-6),
        (1.0, "mg", 9.80665e-3),
        (1.0, "°/h/√h", math.pi / 180 / 3600 / 60),  # rate random walk
        (200.0, "ppm", 2e-4),
        (0.2, "%", 2e-3),
        (1.0, "kn", 1852 / 3600),
        (1.0, "arcsec", math.pi / 180 / 3600),
        (1.0, "mm/s", 1e-3),
        (0.1, "rev/s", 0.1),  # a propeller rate [rev/s = Hz]
        (600.0, "rpm", 10.0),
    ],
)
def test_datasheet_units(value, unit, si):
    assert to_si(value, unit) == pytest.approx(si, rel=1e-15)
    assert from_si(si, unit) == pytest.approx(value, rel=1e-15)


def test_spellings_are_equivalent():
    assert normalize_unit("°/√h") == "deg/sqrt(h)"
    assert unit_factor("deg/sqrt(h)") == unit_factor("°/√h") == unit_factor("deg / sqrt h")
    assert unit_factor("ug") == unit_factor("µg") == unit_factor("μg")


def test_arrays_and_unknown_units():
    np.testing.assert_allclose(to_si([1.0, 2.0], "deg"), np.deg2rad([1.0, 2.0]), rtol=1e-15)
    with pytest.raises(ValueError, match="unknown unit 'furlong'"):
        unit_factor("furlong")


def test_white_noise_and_gauss_markov_conventions():
    q, dt = 0.01, 0.005
    assert white_noise_sigma(q, dt) == pytest.approx(q / math.sqrt(dt))
    assert white_noise_sigma(q, dt, increment=True) == pytest.approx(q * math.sqrt(dt))
    assert gauss_markov_psd(2.0, 100.0) == pytest.approx(0.08)
    with pytest.raises(ValueError):
        white_noise_sigma(q, 0.0)
    with pytest.raises(ValueError):
        gauss_markov_psd(1.0, -1.0)


def test_parse_quantity_forms_and_errors():
    from navlab.units import parse_quantity

    assert parse_quantity("0.005 deg/h", "angular_rate") == pytest.approx(
        0.005 * math.pi / 180 / 3600
    )
    np.testing.assert_allclose(
        parse_quantity({"value": [1, 2, 3], "unit": "cm"}, "length"), [0.01, 0.02, 0.03]
    )
    assert parse_quantity(3, "length") == 3.0  # bare numbers are SI
    np.testing.assert_allclose(parse_quantity(["1 deg", "2 deg"], "angle"), np.deg2rad([1, 2]))
    with pytest.raises(
        ValueError, match=r"imu\.gyro\.bias: unit 'm' is for length, but this is angular rate"
    ):
        parse_quantity("5 m", "angular_rate", where="imu.gyro.bias")
    with pytest.raises(ValueError, match="has no unit"):
        parse_quantity("5", "angle")
    with pytest.raises(ValueError, match="unknown unit 'furlong'; units for length"):
        parse_quantity("5 furlong", "length")
    with pytest.raises(ValueError, match="finite"):
        parse_quantity(float("nan"), "length")
    with pytest.raises(ValueError, match="exactly the keys"):
        parse_quantity({"value": 1}, "length")


def test_parse_in_unit_keeps_bare_numbers_and_converts_strings():
    from navlab.units import parse_in_unit

    # bare numbers and unit-less strings are already in the target unit: returned unchanged
    assert parse_in_unit(0.3, "angle_random_walk", "deg/sqrt(h)") == 0.3
    assert parse_in_unit(7, "acceleration", "ug") == 7.0
    assert parse_in_unit(" 2.5 ", "time", "s") == 2.5
    # strings in another unit of the dimension, against the datasheet definitions:
    # 1 °/s/√Hz = 1 °/√s = 60 °/√h; 40 µg/√Hz = 40e-6·g0 m/s/√s = 40e-6·g0·60 m/s/√h
    assert parse_in_unit("0.01 °/s/√Hz", "angle_random_walk", "deg/sqrt(h)") == pytest.approx(
        0.6, rel=1e-15
    )
    assert parse_in_unit("40 µg/√Hz", "velocity_random_walk", "m/s/sqrt(h)") == pytest.approx(
        40e-6 * 9.80665 * 60, rel=1e-15
    )
    assert parse_in_unit("1.5 mg", "acceleration", "ug") == pytest.approx(1500.0, rel=1e-15)
    assert parse_in_unit("2\th", "time", "s") == 7200.0  # any whitespace separates


def test_parse_in_unit_errors_name_the_key():
    from navlab.units import parse_in_unit

    with pytest.raises(
        ValueError,
        match=r"^gyro\.bias: unit 'ug' is for acceleration, but this is angular rate "
        r"\(units: rad/s, deg/s, deg/h, mrad/s\); a bare number is in deg/h$",
    ):
        parse_in_unit("3 ug", "angular_rate", "deg/h", "gyro.bias")
    with pytest.raises(ValueError, match=r"^k: unknown unit 'furlong'; units for length"):
        parse_in_unit("1 furlong", "length", "m", "k")
    with pytest.raises(ValueError, match=r"^k: cannot read a number from 'lots'$"):
        parse_in_unit("lots", "ratio", "ppm", "k")
    with pytest.raises(ValueError, match=r"^k: cannot read a number from ''$"):
        parse_in_unit("", "ratio", "ppm", "k")
    for bad in (True, None, [1.0], {"value": 1, "unit": "m"}):
        with pytest.raises(ValueError, match=r"^k: expected a number or '<number> <unit>'"):
            parse_in_unit(bad, "length", "m", "k")
    for bad in (math.nan, math.inf, "nan", "inf m"):
        with pytest.raises(ValueError, match=r"^k: .*must be finite"):
            parse_in_unit(bad, "length", "m", "k")
    # programming errors: the dimension and the target unit themselves
    with pytest.raises(ValueError, match="unknown dimension 'speed'"):
        parse_in_unit(1.0, "speed", "m/s")
    with pytest.raises(ValueError, match="'deg' is not a unit of length"):
        parse_in_unit(1.0, "length", "deg")
