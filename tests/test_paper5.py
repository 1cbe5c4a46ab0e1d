"""Paper V's DVL-aided INS drift (Table 3 and §2.2.2) by covariance analysis
(``benchmarks/paper5_drift.py``, docs/paper5.md): a 1 nmi/h IMU and a "±0.2 % o.s. ± 1 mm/s"
DVL at 45° N, 2 m/s, one hour without position fixes after 500 s with them. Slow tier only
(each case is a one-hour covariance analysis); the figures are in docs/paper5.md.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest


def _bench():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "paper5_drift.py"
    spec = importlib.util.spec_from_file_location("paper5_drift_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _within(x: float, ref: float, tol: float = 0.25) -> bool:
    return abs(x - ref) <= tol * ref


@pytest.fixture(scope="module")
def straight():
    return _bench().drift("straight")


@pytest.mark.slow
def test_straight_line_drift_within_25_percent_of_paper_v(straight):
    """Along track 0.11 % of the distance and ≈ 8 m/h, across track ≈ 2.5 m/h (Paper V §2.2.2,
    Table 3), each within 25 %. Measured: along 0.1315 % = 9.47 m/h, across 2.84 m/h."""
    b, r = _bench(), straight
    assert _within(r["along_pct"], b.PAPER["straight"]["along"]), r["along_pct"]
    assert _within(r["along_m_per_h"], b.PAPER["straight_m_per_h"]["along"]), r
    assert _within(r["across_m_per_h"], b.PAPER["straight_m_per_h"]["across"]), r


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="across track 0.0394 % against Table 3's 0.03 % (+31 %); "
                   "the paper's own across figures differ: 2.5 m/h at 2 m/s is 0.035 %, and "
                   "the 2.84 m/h measured is within 25 % of that (docs/paper5.md)")
def test_straight_line_across_percent_within_25_percent_of_table_3(straight):
    b = _bench()
    assert _within(straight["across_pct"], b.PAPER["straight"]["across"]), straight["across_pct"]


@pytest.fixture(scope="module")
def lawnmower():
    return _bench().drift("lawnmower")


@pytest.mark.slow
def test_lawn_mower_cancels_the_drift(straight, lawnmower):
    """1 km lines cut the drift of the straight line in both directions — at least 3×, a
    clear cancelling effect (measured 6.6× along, 5.5× across; Paper V: 11×, 30×, limited here
    by the DVL errors' τ and white noise, docs/paper5.md)."""
    assert lawnmower["along_pct"] * 3 <= straight["along_pct"], (lawnmower, straight)
    assert lawnmower["across_pct"] * 3 <= straight["across_pct"], (lawnmower, straight)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="lawn mower 0.020 % along, 0.0072 % across against "
                   "Table 3's 0.01 %, 0.001 %: the DVL's τ = 30 min errors change between "
                   "lines (τ 100 h: 0.0050 %, 0.0048 %; white noise 0.1 mm/s too: 0.0025 %, "
                   "0.0017 %), but τ 100 h takes the straight line to 0.0275 %/0.0213 % "
                   "against 0.11/0.03 %: no single τ of the unpublished DVL model gives both "
                   "columns (docs/paper5.md)")
def test_lawn_mower_drift_within_25_percent_of_table_3(lawnmower):
    b = _bench()
    assert _within(lawnmower["along_pct"], b.PAPER["lawnmower"]["along"]), lawnmower
    assert _within(lawnmower["across_pct"], b.PAPER["lawnmower"]["across"]), lawnmower


def _gyro():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "gyrocompass_latitude.py"
    spec = importlib.util.spec_from_file_location("gyrocompass_latitude_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_gyrocompass_heading_sigma_is_the_bias_over_the_horizontal_earth_rate():
    """A static INS with zero-velocity updates for an hour, latitudes 0–80°
    (``benchmarks/gyrocompass_latitude.py``): with a 0.005°/h random-constant gyro bias and
    little white noise the heading σ is ``σ_b/(ω_IE cos φ)`` within 5 % (measured 0.0191° at
    the equator, 0.1102° at 80°: ratios 1.003–1.005); with the navigation preset (ARW
    0.002°/√h, a Gauss–Markov bias part) σ·cos φ is the same at every latitude within 5 %
    (the 1/cos φ law; measured ratio to the bias-only formula 1.206–1.215)."""
    g = _gyro()
    for lat in g.LATITUDES_DEG:
        r = g.heading_sigma(lat, "clean")
        assert abs(r["sigma_deg"] / r["closed_form_deg"] - 1) <= 0.05, r
    scaled = [g.heading_sigma(lat, "navigation")["sigma_deg"] * np.cos(np.deg2rad(lat))
              for lat in g.LATITUDES_DEG]
    assert max(scaled) <= 1.05 * min(scaled), scaled
