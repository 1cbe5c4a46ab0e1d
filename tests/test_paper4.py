"""Gade's Paper IV Figure 5 (filter vs smoother north σ over a 2 h fix gap) and the slowly varying
DVL error processes it needs (Gauss–Markov scale factor, bias and misalignment in the simulator
and the estimator's DVL model). Derivations and the error budget: docs/paper4.md."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from navlab.estimation.models.dvl import DvlBottomTrack
from navlab.rotations import rotvec2R
from navlab.sensors.dvl_bottom_track import DvlParams, simulate_dvl_bottom_track

_spec = importlib.util.spec_from_file_location(
    "paper4_figure5", Path(__file__).resolve().parents[1] / "benchmarks" / "paper4_figure5.py"
)
fig5 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fig5)


# ---------------------------------------------------------------------------------------------
# simulator: Gauss–Markov DVL errors


def _straight_truth(n: int, dt: float = 1.0, speed: float = 2.0):
    """Truth double: eastward at 45° N, level, constant speed (what the DVL simulator reads)."""
    from navlab import nvector as nv
    from navlab.rotations import zyx2R

    t = np.arange(n) * dt
    n_E = np.broadcast_to(nv.lat_lon2n_E(np.deg2rad(45.0), 0.0), (n, 3)).copy()
    z = np.full(n, 100.0)
    R_EN = nv.n_E2R_EN(n_E)
    R_EB = R_EN @ zyx2R(np.pi / 2, 0.0, 0.0)
    v_E = R_EN @ np.array([0.0, speed, 0.0])
    return SimpleNamespace(t=t, p_EB_E=nv.n_EB_E2p_EB_E(n_E, z), n_EB_E=n_E, z_EB=z, R_EB=R_EB,
                           v_EB_E=v_E, omega_EB_B=np.zeros((n, 3)))


def test_gauss_markov_dvl_errors_have_the_stated_sigma_and_time_constant():
    n, tau, dt = 20000, 50.0, 1.0
    sig = {"scale_factor": 0.002, "bias": 0.001, "misalignment": 0.0017}
    p = DvlParams(scale_sigma=sig["scale_factor"], bias_sigma=sig["bias"],
                  misalignment_sigma=sig["misalignment"], scale_tau=tau, bias_tau=tau,
                  misalignment_tau=tau, sigma=0.0)
    out = simulate_dvl_bottom_track(_straight_truth(n, dt), p, 3)
    phi = math.exp(-dt / tau)
    for key, s in sig.items():
        x = out.true_errors[key]
        assert x.shape == (n, 3)
        # innovations of the exact AR(1) are iid N(0, σ²(1 − φ²)): χ² bounds at P = 1e-6
        w = x[1:] - phi * x[:-1]
        m = w.size
        lo, hi = stats.chi2.ppf([1e-6, 1 - 1e-6], m) / m
        ratio = np.mean(w**2) / (s**2 * (1 - phi**2))
        assert lo < ratio < hi, (key, ratio)
        # a wrong τ (×1.2) is detected by the same test
        phi_bad = math.exp(-dt / (1.2 * tau))
        w_bad = x[1:] - phi_bad * x[:-1]
        assert not lo < np.mean(w_bad**2) / (s**2 * (1 - phi_bad**2)) < hi


def test_dvl_measurement_is_the_documented_sum_of_its_error_processes():
    n = 500
    tr = _straight_truth(n)
    p = DvlParams(scale_sigma=0.01, bias_sigma=0.01, misalignment_sigma=0.02, scale_tau=30.0,
                  bias_tau=60.0, misalignment_tau=90.0, sigma=0.003)
    out = simulate_dvl_bottom_track(tr, p, 11)
    e = out.true_errors
    v_true_S = np.einsum("nji,nj->ni", tr.R_EB, tr.v_EB_E)  # R_BE v_EB_E (identity R_BS)
    rebuilt = (1 + e["scale_factor"]) * np.einsum("nij,nj->ni", rotvec2R(e["misalignment"]),
                                                  v_true_S) + e["bias"] + e["white"]
    np.testing.assert_allclose(out.fields["v_ES_S"], rebuilt, atol=1e-12)
    # without τ the processes stay random constants
    out_c = simulate_dvl_bottom_track(tr, DvlParams(scale_sigma=0.01, bias_sigma=0.01), 11)
    assert out_c.true_errors["scale_factor"].shape == (3,)
    assert out_c.true_errors["bias"].shape == (3,)


@pytest.mark.parametrize("field", ["scale_tau", "bias_tau", "misalignment_tau"])
def test_bad_dvl_time_constant_names_the_field(field):
    with pytest.raises(ValueError, match=f"DvlParams.{field} must be > 0"):
        DvlParams(**{field: 0.0})


# ---------------------------------------------------------------------------------------------
# estimator model: Gauss–Markov blocks and the decaying nominal


def _dvl_stream(n: int = 3):
    from navlab.data.stream import Stream

    return Stream(name="dvl", kind="dvl_bottom_track", t=np.arange(n, dtype=float),
                  fields={"v_ES_S": np.tile([2.0, 0.0, 0.0], (n, 1))},
                  sigma=np.full((n, 3), 0.005))


def test_gauss_markov_blocks_have_the_gm_dynamics():
    m = DvlBottomTrack(_dvl_stream(), scale_sigma=0.002, bias_sigma=0.001,
                       misalignment_sigma=0.0017, scale_tau=1800.0, bias_tau=600.0,
                       misalignment_tau=3600.0)
    for b in m.blocks():
        what = b.name.split(".")[1]
        tau = {"scale": 1800.0, "bias": 600.0, "misalignment": 3600.0}[what]
        sigma = {"scale": 0.002, "bias": 0.001, "misalignment": 0.0017}[what]
        np.testing.assert_allclose(b.F_at(), -np.eye(3) / tau)
        np.testing.assert_allclose(b.Q_at(), np.eye(3) * 2 * sigma**2 / tau)  # PSD 2σ²/τ
        np.testing.assert_allclose(b.P0, np.eye(3) * sigma**2)


def _bound_dvl(**options):
    """A DVL model bound to a full filter layout (INS blocks + its own) and the nominal vector
    at a moving, rotated navigation state (velocity over ground ≈ 2 m/s in B)."""
    from navlab.ins import Compensation, NavState
    from navlab.processing.initial import FilterInit
    from navlab.processing.loop import build_layout
    from navlab.processing.nominal import NominalLayout
    from navlab.sensors.imu import ImuErrorModel

    m = DvlBottomTrack(_dvl_stream(), **options)
    nav = NavState.from_lat_lon(0.0, 0.8, 0.2, -50.0, v_EB_N=[1.5, 1.2, 0.1], roll=0.05,
                                pitch=-0.03, yaw=0.7)
    init = FilterInit(nav, np.ones(3), np.full(3, 0.1), np.full(3, 0.01))
    lay = build_layout(init, ImuErrorModel(gyro_arw=1e-5, accel_vrw=1e-3, gyro_bias_sigma=0.0,
                                                accel_bias_sigma=0.0), [m])
    nl = NominalLayout.build(lay, extra=m.nominals())
    m.bind(nl)
    nom = nl.initial(nav, Compensation())
    for q in m.nominals():  # fixed (not estimated) nominals, as the filter loop sets them
        if q.name not in lay:
            o = nl.offset[q.name]
            v = np.asarray(q.value0, dtype=float).ravel()
            nom[o:o + v.size] = v
    return m, nl, nom


def test_gauss_markov_nominal_decays_with_the_process_mean():
    """After feedback at t0 the nominal at t0 + Δt (the compiled decay every propagation
    applies) holds ŝ e^{−Δt/τ}, b̂ e^{−Δt/τ} and exp(θ̂ e^{−Δt/τ}): the prediction there equals
    that of a model built with those values as fixed (not estimated) nominals."""
    from navlab.processing import _kernels as K

    tau_s, tau_b, tau_m, dt = 1800.0, 600.0, 3600.0, 250.0
    m, nl, nom = _bound_dvl(scale_sigma=0.002, bias_sigma=0.001, misalignment_sigma=0.002,
                            scale_tau=tau_s, bias_tau=tau_b, misalignment_tau=tau_m)
    assert {"dvl.scale", "dvl.bias", "dvl.misalignment"} <= set(nl.layout.names)
    ds, db, dm = np.array([1e-3, -2e-3, 5e-4]), np.array([3e-3, 1e-3, -1e-3]), np.array(
        [1e-3, -2e-3, 3e-3])
    nom = nl.oplus(nom, {"dvl.scale": ds, "dvl.bias": db, "dvl.misalignment": dm})
    rates = np.array([0.01, -0.02, 0.03, 0.1, 0.0, -9.8])
    h0, _ = m.evaluate(nom, rates)
    K.decay(nom, dt, nl.dec_idx, nl.dec_rate, nl.rot_off, nl.rot_rate)
    np.testing.assert_allclose(nl.value(nom, "dvl.scale"), ds * math.exp(-dt / tau_s),
                               rtol=1e-14)
    np.testing.assert_allclose(nl.value(nom, "dvl.bias"), db * math.exp(-dt / tau_b),
                               rtol=1e-14)
    np.testing.assert_allclose(nl.value(nom, "dvl.misalignment"),
                               rotvec2R(dm * math.exp(-dt / tau_m)), rtol=0, atol=1e-15)
    ref, _, nom_ref = _bound_dvl(scale0=ds * math.exp(-dt / tau_s),
                                 bias0=db * math.exp(-dt / tau_b),
                                 misalignment0=dm * math.exp(-dt / tau_m))
    assert not ref.blocks()
    h1, _ = m.evaluate(nom, rates)
    np.testing.assert_allclose(h1, ref.evaluate(nom_ref, rates)[0], rtol=0, atol=1e-15)
    assert np.abs(h1 - h0).max() > 1e-4  # the decay changes the prediction visibly


def test_bad_gauss_markov_options_are_refused():
    s = _dvl_stream()
    with pytest.raises(ValueError, match="scale_tau must be a finite time > 0"):
        DvlBottomTrack(s, scale_sigma=0.002, scale_tau=-1.0)
    with pytest.raises(ValueError, match=r"bias_tau \(Gauss–Markov\) or bias_psd"):
        DvlBottomTrack(s, bias_sigma=0.001, bias_tau=60.0, bias_psd=1e-5)
    with pytest.raises(ValueError, match="misalignment_tau needs misalignment_sigma"):
        DvlBottomTrack(s, misalignment_tau=60.0)


# ---------------------------------------------------------------------------------------------
# Figure 5


def _check_shape(res, scn) -> dict[str, float]:
    """The three shape properties (smoother below the filter, peak in the middle, equal at the
    last epoch); returns the figures."""
    p = fig5.properties(res, scn)
    f, s = res.filter, res.smoother
    np.testing.assert_array_equal(f.t, s.t)
    assert np.all(s.sigma_p_EB_N[:, 0] <= f.sigma_p_EB_N[:, 0] * (1 + 1e-9))
    assert abs(p["smoother_peak_t_s"] - p["gap_middle_t_s"]) < 0.05 * p["gap_length_s"]
    assert p["smoother_last_m"] == pytest.approx(p["filter_last_m"], rel=1e-9)
    last, first, _ = fig5.gap_of(scn)
    gap = (f.t > last + 50) & (f.t < first)
    assert np.all(np.diff(f.sigma_p_EB_N[gap, 0]) > 0)  # the filter's σ grows all through
    # the cross-track Gauss–Markov velocity error, perfectly calibrated at the last fix, is a
    # lower bound of the filter's north σ (docs/paper4.md §3)
    in_gap = (f.t > last) & (f.t < first)
    closed = fig5.closed_form_north_sigma(scn, f.t[in_gap] - last)
    assert np.all(f.sigma_p_EB_N[in_gap, 0] >= closed)
    return p


def test_figure5_shape_on_a_shortened_gap():
    """Fixes 100 s, gap 1500 s, fixes 100 s: the shape of Figure 5 (not the 5 m figures)."""
    data = fig5.shortened(fig5.scenario_data(), 100.0, 1500.0, 100.0)
    data["imu"]["rate"] = "20 Hz"  # a straight line: the navigation is exact at any rate
    scn, _, res = fig5.run_case(data)
    p = _check_shape(res, scn)
    assert p["smoother_max_m"] < 0.75 * p["filter_max_m"]


@pytest.mark.slow
def test_figure5_reproduced():
    """The paper's figures: the filter passes 5 m about 2500 s after the last fix (we accept
    ±25 %: "about", read from a plot), the smoothed σ stays below 5 m through the 2 h gap and
    peaks in its middle, and equals the filter's at the last epoch; actual errors inside 4σ."""
    scn, ds, res = fig5.run_case(fig5.scenario_data())
    p = _check_shape(res, scn)
    assert 0.75 * 2500 < p["filter_crosses_after_last_fix_s"] < 1.25 * 2500
    assert p["smoother_max_m"] < fig5.THRESHOLD_M
    # ... and it explains the growth: beyond 1500 s the other sources add < 20 % (measured:
    # 8 % at the 5 m crossing, 5 % at the end of the gap)
    last, first, _ = fig5.gap_of(scn)
    f = res.filter
    late = (f.t > last + 1500) & (f.t < first)
    ratio = f.sigma_p_EB_N[late, 0] / fig5.closed_form_north_sigma(scn, f.t[late] - last)
    assert np.all(ratio < 1.2)
    for sol in (res.filter, res.smoother):
        t, e = fig5.north_error(sol, ds)
        sig = np.interp(t, sol.t, sol.sigma_p_EB_N[:, 0])
        assert np.max(np.abs(e) / sig) < 4.0


def test_recorded_gauss_markov_dvl_estimates_decay_between_epochs():
    """A DVL every 5 s, depth every 1 s: the DVL Gauss–Markov bias estimate the filter records
    before an epoch's feedback is the previous epoch's (after feedback) decayed by
    e^{−Δt/τ} — the block's nominal in the one nominal vector, not a constant sum of
    corrections — and so is every output row's estimate after its epoch."""
    from navlab.processing.loop import run_filter
    from navlab.processing.pipeline import prepare_run

    data = fig5.shortened(fig5.scenario_data(), 60.0, 60.0, 20.0)
    data["imu"]["rate"] = "20 Hz"
    data["sensors"]["dvl"]["times"] = {"rate": "0.2 Hz"}
    scn, ds, _ = fig5.run_case(data)
    cfg = fig5.estimator_config(scn)
    # output rows between the 1 Hz epochs (the case's 0.1 Hz rows all sit at epochs)
    cfg = cfg.model_copy(update={"filter": cfg.filter.model_copy(
        update={"output_rate": 3.0})})
    tau = float(cfg.streams["dvl"].options["bias_tau"])
    imu, used, models, init, _ = prepare_run(cfg, ds)
    # the aiding ends 3 s before the IMU: rows after the last epoch too
    t_end = float(imu.t[-1]) - 3.0
    run = run_filter(imu, {nm: s.slice(None, t_end) for nm, s in used.items()}, models, init,
                     cfg)
    t, pre, post = run.epoch_t, run.epoch_est_pre["dvl.bias"], run.epoch_est_post["dvl.bias"]
    assert t.size > 100 and np.abs(post).max() > 1e-5
    np.testing.assert_allclose(pre[1:], post[:-1] * np.exp(-np.diff(t) / tau)[:, None],
                               rtol=1e-12, atol=1e-16)
    # every output row (between epochs, and after the last one) records its epoch's
    # post-reset estimate decayed to the row's time
    k = run.out_k
    dt_row = run.out_t - t[k]
    assert (dt_row > 0).any() and (dt_row[k == t.size - 1] > 2.0).any()
    np.testing.assert_allclose(run.out_est["dvl.bias"],
                               post[k] * np.exp(-dt_row / tau)[:, None], rtol=1e-12,
                               atol=1e-16)
    # the smoother refers its rows to the same decayed nominal: after the last epoch (nothing
    # left to smooth) its rows are the filter's
    from navlab.processing.smoothing import smooth

    sm = smooth(run)
    after = k == t.size - 1
    np.testing.assert_allclose(sm.out_est["dvl.bias"][after], run.out_est["dvl.bias"][after],
                               rtol=1e-9, atol=1e-16)
