"""Static-period (ZUPT) detection from IMU increments.

Per IMU sample k: specific force ``f_k = dv_k/dt_k`` and rate ``ω_k = dθ_k/dt_k`` (S frame).
Over a centred moving window of ``window`` seconds (W samples) two statistics are formed:

- ``s_f`` = sample variance of ``|f|`` (at rest ≈ σ_f², the accelerometer noise along gravity);
- ``s_ω`` = sum over the three axes of the sample variances of ω (at rest ≈ 3σ_ω²; the trace is
  used rather than var(|ω|) because |ω| at rest is noise-dominated and far from Gaussian).

For white noise at rest ``(W−1)·s_f/σ_f² ~ χ²(W−1)`` and ``(W−1)·s_ω/σ_ω² ~ χ²(3(W−1))``, so the
thresholds are the ``1 − alpha`` quantiles: ``σ²·χ²_{1−α}(ν)/(W−1)`` (× ``factor``). The noise
levels σ_f [m/s²], σ_ω [rad/s] (per-sample rate σ, e.g. ``units.white_noise_sigma(q, dt)``) are
given; or measured on a ``reference`` interval known to be static (mean of the statistics
there — the right choice on vibrating platforms, where datasheet noise is meaningless and the
vibration is not white, so use ``factor`` > 1); or estimated from the data as the ``quantile``
of the windowed statistic (the quietest part of the record is taken as the rest level). A sample
is static when both statistics are below threshold; static runs separated by at most
``merge_gap`` seconds are joined, then runs shorter than ``min_duration`` are discarded. Each
run is then shortened by ``trim`` seconds at both ends (default half a window: a centred
window straddling a start/stop still looks quiet) — except where the record begins or ends.

The zero-velocity stream (kind ``zupt``) has ``v_EB_E = 0`` at IMU epochs inside the intervals,
decimated to ``zupt_rate`` Hz, with 1-σ ``sigma_v`` per axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from navlab.data import Stream
from navlab.preproc.report import Report

__all__ = ["StaticReport", "detect_static", "moving_variance"]


@numba.njit(cache=True)
def moving_variance(x: np.ndarray, w: int) -> np.ndarray:
    """Sum over columns of the sample variance of x (N,d) in a centred window of ``w`` samples
    (truncated at the ends); O(N·d)."""
    n, d = x.shape
    out = np.zeros(n)
    h0 = w // 2
    h1 = w - h0 - 1
    for i in range(d):
        mu = 0.0
        for k in range(n):
            mu += x[k, i]
        mu /= n
        c1 = np.zeros(n + 1)
        c2 = np.zeros(n + 1)
        for k in range(n):
            y = x[k, i] - mu
            c1[k + 1] = c1[k] + y
            c2[k + 1] = c2[k] + y * y
        for k in range(n):
            a = max(0, k - h0)
            b = min(n, k + h1 + 1)
            m = b - a
            if m < 2:
                continue
            s1 = c1[b] - c1[a]
            s2 = c2[b] - c2[a]
            v = (s2 - s1 * s1 / m) / (m - 1)
            out[k] += v if v > 0.0 else 0.0
    return out


@dataclass
class StaticReport(Report):
    """Detected static intervals ``[start, end]`` [s] and the thresholds used."""

    step: str = "static detection"
    stream: str = ""
    window_samples: int = 0
    sigma_f: float = 0.0
    sigma_omega: float = 0.0
    noise_from: str = ""
    threshold_f: float = 0.0
    threshold_omega: float = 0.0
    min_duration: float = 0.0
    intervals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    durations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    static_fraction: float = 0.0
    n_zupt: int = 0


def _runs(mask: np.ndarray) -> np.ndarray:
    """(K,2) [first, last] index pairs of the True runs of ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1], axis=1)


def detect_static(
    imu: Stream,
    *,
    window: float = 1.0,
    sigma_f: float | None = None,
    sigma_omega: float | None = None,
    alpha: float = 1e-3,
    factor: float = 1.0,
    quantile: float = 0.05,
    reference: tuple[float, float] | None = None,
    min_duration: float = 2.0,
    merge_gap: float = 0.0,
    trim: float | None = None,
    zupt_rate: float = 10.0,
    sigma_v: float = 0.02,
    name: str = "zupt",
) -> tuple[np.ndarray, Stream, StaticReport]:
    """Static intervals (K,2) [s], the ``zupt`` stream and the report (see the module doc)."""
    from scipy.stats import chi2  # here, not at import: `navlab process` never needs it
    if imu.kind != "imu":
        raise ValueError(f"stream '{imu.name}' is of kind {imu.kind!r}, expected 'imu'")
    t = np.asarray(imu.t, dtype=float)
    dt = np.asarray(imu.fields["dt"], dtype=float)
    f = np.asarray(imu.fields["dv"], dtype=float) / dt[:, None]
    w = np.asarray(imu.fields["dtheta"], dtype=float) / dt[:, None]
    W = max(3, round(window / float(np.median(dt))))
    s_f = moving_variance(np.ascontiguousarray(np.linalg.norm(f, axis=1)[:, None]), W)
    s_w = moving_variance(np.ascontiguousarray(w), W)
    nu = W - 1
    if (sigma_f is None) != (sigma_omega is None):
        raise ValueError("give both sigma_f and sigma_omega, or neither (estimate from data)")
    if reference is not None:
        if sigma_f is not None:
            raise ValueError("give the noise levels or a reference interval, not both")
        m = (t >= reference[0]) & (t < reference[1])
        if m.sum() < 2 * W:
            raise ValueError(f"reference interval {reference} holds {int(m.sum())} samples; "
                             f"need at least two windows ({2 * W})")
        noise_from = f"reference interval [{reference[0]:.3f}, {reference[1]:.3f}) s"
        sf2, sw2 = float(s_f[m].mean()), float(s_w[m].mean()) / 3.0
    elif sigma_f is None:
        noise_from = f"data ({quantile:g} quantile of the windowed statistics)"
        # invert the χ² quantile: the q-quantile of s equals σ²·χ²_q(ν)/ν at rest
        sf2 = np.quantile(s_f, quantile) * nu / chi2.ppf(quantile, nu)
        sw2 = np.quantile(s_w, quantile) * nu / chi2.ppf(quantile, 3 * nu)
    else:
        noise_from = "given"
        sf2, sw2 = float(sigma_f) ** 2, float(sigma_omega) ** 2
    thr_f = factor * sf2 * chi2.ppf(1 - alpha, nu) / nu
    thr_w = factor * sw2 * chi2.ppf(1 - alpha, 3 * nu) / nu
    static = (s_f < thr_f) & (s_w < thr_w)
    runs = _runs(static)
    if runs.shape[0] > 1 and merge_gap > 0:
        short = t[runs[1:, 0]] - t[runs[:-1, 1]] <= merge_gap
        if short.any():
            for k in np.flatnonzero(short):
                static[runs[k, 1]:runs[k + 1, 0]] = True
            runs = _runs(static)
    trim = 0.5 * window if trim is None else float(trim)
    if runs.size and trim > 0:
        a = np.where(runs[:, 0] == 0, 0,
                     np.searchsorted(t, t[runs[:, 0]] + trim, side="left"))
        b = np.where(runs[:, 1] == t.size - 1, t.size - 1,
                     np.searchsorted(t, t[runs[:, 1]] - trim, side="right") - 1)
        runs = np.stack([a, b], axis=1)[b >= a]
    if runs.size:
        dur = t[runs[:, 1]] - t[runs[:, 0]]
        runs = runs[dur >= min_duration]
    intervals = np.stack([t[runs[:, 0]], t[runs[:, 1]]], axis=1) if runs.size else \
        np.zeros((0, 2))
    # zero-velocity epochs, decimated
    tz: list[np.ndarray] = []
    for a, b in runs:
        tt = t[a:b + 1]
        step = max(1, round(1.0 / (zupt_rate * float(np.median(dt)))))
        tz.append(tt[::step])
    tzz = np.concatenate(tz) if tz else np.zeros(0)
    zupt = Stream(name, "zupt", tzz, {"v_EB_E": np.zeros((tzz.size, 3))},
                  sigma=np.full((tzz.size, 3), float(sigma_v)), p_BS_B=imu.p_BS_B,
                  params={"source_stream": imu.name, "intervals": intervals})
    durations = intervals[:, 1] - intervals[:, 0]
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    rep = StaticReport(stream=imu.name, window_samples=W, sigma_f=float(np.sqrt(sf2)),
                       sigma_omega=float(np.sqrt(sw2)), noise_from=noise_from,
                       threshold_f=float(thr_f), threshold_omega=float(thr_w),
                       min_duration=float(min_duration), intervals=intervals,
                       durations=durations,
                       static_fraction=float(durations.sum() / span) if span else 0.0,
                       n_zupt=int(tzz.size))
    return intervals, zupt, rep
