"""Measurement times: exact grids, piecewise rates, dropouts, latency, jitter, stamp order."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import stats

from navlab.sim.seeding import sensor_rng
from navlab.sim.timing import MeasurementTimes, keep_strictly_increasing


def _chi2_bounds(dof: int, p: float = 1e-6) -> tuple[float, float]:
    """Two-sided bounds on a sample variance / true variance with ``dof`` degrees of freedom."""
    return stats.chi2.ppf(p / 2, dof) / dof, stats.chi2.ppf(1 - p / 2, dof) / dof


def test_constant_rate_grid_is_exact_and_inclusive():
    t0, rate = 12.3, 7.0
    t_true, t_stamp = MeasurementTimes(rate_hz=rate).times(t0, t0 + 100.0)
    k = np.arange(701)
    assert np.array_equal(t_true, t0 + k / rate)  # bit-exact, not a cumulative sum
    assert np.array_equal(t_stamp, t_true)
    # the end is included when it lies on the grid, within rounding (0.1 + 1/5 > 0.3 in floats)
    assert MeasurementTimes(rate_hz=10).grid(0.0, 1.0).size == 11
    assert 0.1 + 1 / 5 > 0.3
    assert MeasurementTimes(rate_hz=5).grid(0.1, 0.3).size == 2
    assert MeasurementTimes(rate_hz=10).grid(0.0, 0.95).size == 10
    # a long grid does not drift: the last sample is exactly t0 + K/rate
    g = MeasurementTimes(rate_hz=100.0).grid(0.0, 86400.0)
    assert g.size == 8640001 and g[-1] == 86400.0 and g[123457] == 123457 / 100.0


def test_piecewise_rates():
    mt = MeasurementTimes(rates=[(0.0, 1.0), (2.5, 4.0), (4.0, 0.5)])
    g = mt.grid(0.0, 8.0)
    expected = np.concatenate([[0.0, 1.0, 2.0], 2.5 + np.arange(6) / 4.0, 4.0 + np.arange(3) / 0.5])
    assert np.array_equal(g, expected)
    # starting inside a piece anchors that piece at t_start; a sample on a boundary belongs to
    # the next piece only (no duplicates)
    g2 = mt.grid(0.7, 5.0)
    assert np.array_equal(g2, np.concatenate([[0.7, 1.7], 2.5 + np.arange(6) / 4.0, [4.0]]))
    assert np.all(np.diff(g) > 0) and np.all(np.diff(g2) > 0)
    with pytest.raises(ValueError, match="before the first piece"):
        mt.grid(-1.0, 3.0)


def test_explicit_times_filtered_to_window():
    mt = MeasurementTimes(explicit=[0.5, 1.25, 3.0, 9.0])
    assert np.array_equal(mt.grid(1.0, 9.0), [1.25, 3.0, 9.0])


def test_dropouts_half_open():
    mt = MeasurementTimes(rate_hz=1.0, dropouts=[(2.0, 4.0), (3.5, 6.0), (9.0, 9.5)])
    t_true, _ = mt.times(0.0, 10.0)
    assert np.array_equal(t_true, [0, 1, 6, 7, 8, 10])  # t0 removed, t1 kept, overlap = union


def test_latency_and_jitter_statistics():
    sigma, lat = 2e-3, 0.05
    mt = MeasurementTimes(rate_hz=10.0, latency=lat, jitter_sigma=sigma)
    t_true, t_stamp = mt.times(0.0, 2000.0, sensor_rng(1, "gnss", "timing"))
    e = t_stamp - t_true - lat
    n = e.size
    # mean: |mean| < 5σ/√n; variance: χ² bounds
    assert abs(e.mean()) < 5 * sigma / np.sqrt(n)
    lo, hi = _chi2_bounds(n)
    assert lo < np.mean(e**2) / sigma**2 < hi
    assert np.all(np.diff(t_stamp) > 0)


def test_latency_only_is_exact():
    t_true, t_stamp = MeasurementTimes(rate_hz=4.0, latency=0.125).times(0.0, 3.0)
    assert np.array_equal(t_stamp, t_true + 0.125)


def test_stamps_strictly_increasing_under_large_jitter():
    mt = MeasurementTimes(rate_hz=100.0, jitter_sigma=0.05, min_stamp_step=1e-4)
    t_true, t_stamp = mt.times(0.0, 20.0, np.random.default_rng(3))
    assert np.all(np.diff(t_stamp) >= 1e-4 * (1 - 1e-9))
    assert np.all(np.diff(t_true) > 0)


def test_keep_strictly_increasing_matches_loop():
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(0.01, 0.05, 500))
    g = 1e-3
    ref = x.copy()
    for k in range(1, x.size):  # the defining recursion, written out
        ref[k] = max(x[k], ref[k - 1] + g)
    np.testing.assert_allclose(keep_strictly_increasing(x, g), ref, rtol=0, atol=1e-12)
    assert keep_strictly_increasing(np.empty(0), g).size == 0


def test_determinism_and_dropouts_do_not_shift_jitter():
    base = MeasurementTimes(rate_hz=5.0, jitter_sigma=1e-3)
    with_drop = MeasurementTimes(rate_hz=5.0, jitter_sigma=1e-3, dropouts=[(10.0, 20.0)])
    a = base.times(0.0, 60.0, sensor_rng(5, "dvl", "timing"))
    b = base.times(0.0, 60.0, sensor_rng(5, "dvl", "timing"))
    c = with_drop.times(0.0, 60.0, sensor_rng(5, "dvl", "timing"))
    assert np.array_equal(a.t_stamp, b.t_stamp)
    keep = ~((a.t_true >= 10.0) & (a.t_true < 20.0))
    assert np.array_equal(c.t_true, a.t_true[keep])
    assert np.array_equal(c.t_stamp, a.t_stamp[keep])
    d = base.times(0.0, 60.0, sensor_rng(6, "dvl", "timing"))
    assert not np.array_equal(a.t_stamp, d.t_stamp)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"rate_hz": -1.0}, "rate_hz"),
        ({"rates": [(0.0, 1.0), (5.0, 0.0)]}, r"rates\[1\]"),
        ({"rates": [(5.0, 1.0), (1.0, 2.0)]}, r"rates\[1\].*increasing"),
        ({"rates": []}, "rates"),
        ({"explicit": [1.0, 3.0, 2.0]}, r"explicit\[2\]"),
        ({"rate_hz": 1.0, "dropouts": [(0.0, 1.0), (4.0, 3.0)]}, r"dropouts\[1\]"),
        ({"rate_hz": 1.0, "jitter_sigma": -1e-3}, "jitter_sigma"),
        ({"rate_hz": 1.0, "latency": float("nan")}, "latency"),
        ({"rate_hz": 1.0, "min_stamp_step": 0.0}, "min_stamp_step"),
        ({"rate_hz": 1.0, "explicit": [1.0]}, "exactly one"),
        ({}, "exactly one"),
        ({"rate_hz": 1.0, "rat": 2.0}, "rat"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        MeasurementTimes(**kwargs)


def test_bad_calls():
    mt = MeasurementTimes(rate_hz=1.0, jitter_sigma=1e-3)
    with pytest.raises(ValueError, match="rng"):
        mt.times(0.0, 10.0)
    with pytest.raises(ValueError, match="t_end"):
        mt.times(10.0, 0.0, np.random.default_rng(0))
