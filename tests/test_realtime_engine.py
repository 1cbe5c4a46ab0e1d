"""The streaming estimator (navlab.realtime.engine) against the batch filter of ``navlab process``.

* fed in order, its output rows equal the batch filter's (short demo_auv piece; drive_0708 slow);
* USBL-like position fixes delayed by 2–5 s (Paper IV AUV case, shortened): applied at their own
  time by re-propagation from a checkpoint, the result equals the batch filter that had them on
  time; a filter applying them when they arrive (their stamp lost) does not;
* robustness: rejected stamps are counted by reason, a stopped stream is reported, a sample
  older than the history is dropped and counted.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from navlab.realtime.engine import StreamingFilter, dataset_samples

EARTH_RADIUS = 6371e3


def _shipped(name: str):
    import yaml

    import navlab
    from navlab.sim.scenario import shipped_scenarios

    data = yaml.safe_load(shipped_scenarios()[name].read_text())
    return data, Path(navlab.__file__).parent / "configs" / f"{name}.yaml"


def _case(name: str, t_end: float, **filter_kw):
    """A shipped scenario simulated and cut at ``t_end``, its configuration without outputs
    and smoother (``filter_kw`` override filter settings)."""
    from navlab.processing.config import load_config
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    scenario, path = _shipped(name)
    ds = simulate(parse_scenario(scenario)).dataset.slice(None, t_end)
    cfg = load_config(path)[0]
    cfg = cfg.model_copy(update={
        "outputs": cfg.outputs.model_copy(update={"result": None, "csv": None}),
        "filter": cfg.filter.model_copy(update={"smoother": False, **filter_kw})})
    return ds, cfg


@functools.cache
def demo():
    return _case("demo_auv", 40.0)


@functools.cache
def paper4():
    # output every second (the shipped 0.1 Hz leaves few rows in 30 s)
    return _case("paper4_dvl_gap", 30.0, output_rate=1.0)


@functools.cache
def batch(which: str):
    from navlab.processing.pipeline import run_estimator

    ds, cfg = {"demo": demo, "paper4": paper4}[which]()
    return run_estimator(cfg, dataset=ds).solution("filter")


def _names(cfg):
    return [cfg.imu.stream, *[n for n, s in cfg.streams.items() if s.enabled]]


def _stream(ds, cfg, feed, **kw):
    sf = StreamingFilter.from_dataset(cfg, ds, **kw)
    for name, t, v in feed:
        sf.push(name, t, v)
    sf.flush()
    return sf


def _latest(rows):
    """The last revision of every output time."""
    out = {}
    for r in rows:
        out[r["t"]] = r
    return [out[t] for t in sorted(out)]


def worst_difference(rows, sol) -> dict[str, float]:
    """Largest difference of the streaming rows from the batch solution per quantity:
    relative for lat/lon/height, velocity and the σ's (to the value), attitude relative to its
    σ, and the horizontal position in metres relative to its σ."""
    assert np.array_equal([r["t"] for r in rows], sol.t), "output times differ"

    def arr(key):
        return np.array([r[key] for r in rows])

    def rel(a, b, scale=None):
        s = np.abs(b) if scale is None else scale
        return float(np.max(np.abs(a - b) / np.maximum(s, 1e-300)))

    out = {k: rel(arr(k), getattr(sol, k)) for k in ("lat", "lon", "height", "v_EB_N",
                                                       "sigma_p_EB_N", "sigma_v_EB_N",
                                                       "sigma_rpy")}
    for i, k in enumerate(("roll", "pitch", "yaw")):
        d = np.angle(np.exp(1j * (arr(k) - getattr(sol, k))))
        out[k] = rel(d, 0.0, sol.sigma_rpy[:, i])
    dn = (arr("lat") - sol.lat) * EARTH_RADIUS
    de = (arr("lon") - sol.lon) * EARTH_RADIUS * np.cos(sol.lat)
    out["position/σ"] = rel(np.hypot(dn, de), 0.0, np.hypot(*sol.sigma_p_EB_N[:, :2].T))
    return out


def test_in_order_equals_batch_demo():
    """Fed in order with the demo's samples, the streaming output rows are the batch filter's
    to 1e-9 relative (every quantity of the solution, σ's included)."""
    ds, cfg = demo()
    sf = _stream(ds, cfg, dataset_samples(ds, _names(cfg)))
    rows = sf.solutions()
    assert all(r["revision"] == 0 for r in rows)
    worst = worst_difference(rows, batch("demo"))
    assert max(worst.values()) <= 1e-9, worst
    st = sf.status()
    assert st["revisions"] == 0 and st["pending"] == 0
    assert st["streams"]["dvl"]["received"] == ds.streams["dvl"].t.size
    assert st["streams"]["imu"]["rate"] == pytest.approx(100.0)
    assert np.isfinite(st["streams"]["dvl"]["last_nis"])


def _delays(ds, seed=1):
    return np.random.default_rng(seed).uniform(2.0, 5.0, ds.streams["position"].t.size)


@functools.cache
def delayed_run():
    """The Paper IV piece with the fixes 2–5 s late: (feed, delays, filter, its outputs)."""
    ds, cfg = paper4()
    d = _delays(ds)
    feed = dataset_samples(ds, _names(cfg), delays={"position": d})
    sf = _stream(ds, cfg, feed)
    return feed, d, sf, sf.solutions()


def test_delayed_fixes_equal_batch_on_time():
    """Position fixes delayed by 2–5 s (random) on the Paper IV AUV case: re-propagated from the
    checkpoint before each, the result equals the batch filter with on-time fixes to 1e-6; the
    same fixes applied when they arrive (stamped with their arrival) do not."""
    ds, cfg = paper4()
    ref = batch("paper4")
    feed, d, sf, rows = delayed_run()
    assert [f[0] for f in feed][:200].count("position") < 1  # the first fix is 2–5 s late
    st = sf.status()
    assert st["revisions"] == ds.streams["position"].t.size  # every fix came late
    assert any(r["revision"] for r in rows)
    worst = worst_difference(_latest(rows), ref)
    assert max(worst.values()) <= 1e-6, worst
    # without the delay handling: each fix applied at its arrival time
    t_fix = ds.streams["position"].t
    naive = [(n, t + d[np.searchsorted(t_fix, t)], v) if n == "position" else (n, t, v)
             for n, t, v in feed]
    sf2 = _stream(ds, cfg, naive)
    assert sf2.status()["revisions"] == 0
    worst2 = worst_difference(_latest(sf2.solutions()), ref)
    assert worst2["position/σ"] > 1e-2, worst2


def test_robustness_counters(caplog):
    """Duplicate and backwards IMU stamps, a duplicate aiding sample, an unknown stream and a
    sample older than the history are rejected and counted by reason; a stream that stops is
    reported stale while the filter keeps running on the others."""
    ds, cfg = paper4()
    feed = [f for f in dataset_samples(ds, _names(cfg)) if f[1] <= 20.0]
    sf = StreamingFilter.from_dataset(cfg, ds, history=3.0)
    for k, (name, t, v) in enumerate(feed):
        if name == "position" and t > 10.0:
            continue  # the fixes stop at 10 s
        sf.push(name, t, v)
        if k == 500:
            sf.push(name, t, v)  # duplicate
            sf.push(cfg.imu.stream, t - 0.5, v if name == "imu" else feed[0][2])  # backwards
            sf.push("nosuch", t, {})
    dvl = [f for f in feed if f[0] == "dvl"]
    sf.push("dvl", dvl[3][1], dvl[3][2])  # a duplicate of a processed sample
    with caplog.at_level("WARNING", logger="navlab.realtime"):
        sf.push("dvl", 2.5, dvl[3][2])  # 17 s late, history 3 s
    assert "older than the history" in caplog.text
    st = sf.status()
    rej = {nm: d["rejected"] for nm, d in st["streams"].items()}
    assert rej["nosuch"] == {"unknown stream": 1}
    assert sum(rej["imu"].values()) == 2 and rej["imu"].get("backwards stamp") == 1
    assert rej["dvl"] == {"duplicate stamp": 1, "late: older than the history": 1}
    assert st["streams"]["position"]["stale"] and not st["streams"]["dvl"]["stale"]
    assert st["t"] >= 19.0  # propagated on the others
    assert sf.solutions()[-1]["t"] >= 19.0  # output continued after the fixes stopped


def _rows_differ(a: dict, b: dict) -> float:
    """Largest relative difference of two solution rows (angles and position to their σ)."""
    out = 0.0
    for k in ("height", "v_EB_N", "sigma_p_EB_N", "sigma_v_EB_N", "sigma_rpy"):
        x, y = np.asarray(a[k]), np.asarray(b[k])
        out = max(out, float(np.max(np.abs(x - y) / np.maximum(np.abs(y), 1e-12))))
    dn = (a["lat"] - b["lat"]) * EARTH_RADIUS
    de = (a["lon"] - b["lon"]) * EARTH_RADIUS * np.cos(b["lat"])
    out = max(out, float(np.hypot(dn, de) / np.hypot(*b["sigma_p_EB_N"][:2])))
    for i, k in enumerate(("roll", "pitch", "yaw")):
        out = max(out, abs(float(np.angle(np.exp(1j * (a[k] - b[k]))))) / b["sigma_rpy"][i])
    return out


def test_fixed_lag_equals_rts_of_data_so_far():
    """At lag L the fixed-lag estimate at epoch j (t_j ≤ t_k − L) equals the RTS smoother of the
    batch filter run on the data up to t_k, at t_j (the backward pass from t_k never reaches
    before t_j, so the window is exact) — and differs from the filter at t_j."""
    from navlab.processing.loop import run_filter
    from navlab.processing.pipeline import prepare_run
    from navlab.processing.smoothing import smooth

    ds, cfg = paper4()
    lag = 5.0
    sf = _stream(ds, cfg, dataset_samples(ds, _names(cfg)), lag=lag)
    # in order, the filter outputs beside the fixed lag are the batch filter's
    assert max(worst_difference(sf.solutions(), batch("paper4")).values()) <= 1e-9
    lagged = sf.smoothed()
    assert lagged and all(r["lag"] >= lag - 1e-9 for r in lagged)
    checked = 0
    for t_k in (12.0, 25.0):
        row = min(lagged, key=lambda r: abs(r["t"] + r["lag"] - t_k))
        assert row["t"] + row["lag"] == pytest.approx(t_k)
        cut = ds.slice(None, t_k + 1e-6)
        imu, used, models, init, imu_model = prepare_run(cfg, cut)
        run = run_filter(imu, used, models, init, cfg, imu_model=imu_model)
        assert run.epoch_t[-1] == pytest.approx(t_k)
        sm = smooth(run)
        j = int(np.argmin(np.abs(run.epoch_t - row["t"])))
        assert run.epoch_t[j] == pytest.approx(row["t"])
        ref = sf._solution_of(row["t"], sm.epoch_nom[j], sm.epoch_P[j])
        assert _rows_differ(row, ref) <= 1e-6, (t_k, row, ref)
        filt = sf._solution_of(row["t"], run.epoch_nom_post(j, j + 1)[0],
                               run.storage.read("P_post", j, j + 1)[0])
        assert _rows_differ(row, filt) > 1e-3  # the smoother did something
        checked += 1
    assert checked == 2


def test_checkpoint_round_trip(tmp_path):
    """Save a checkpoint half way (fixes 2–5 s late, so the history matters), restore it into
    a new filter and continue: the outputs equal the uninterrupted run's."""
    ds, cfg = paper4()
    feed, _, _, rows = delayed_run()
    whole = _latest(rows)
    cut = len(feed) // 2
    a = StreamingFilter.from_dataset(cfg, ds)
    for name, t, v in feed[:cut]:
        a.push(name, t, v)
    first = a.solutions()
    path = a.save_checkpoint(tmp_path / "rt.npz")
    b = StreamingFilter.from_dataset(cfg, ds)
    b.load_checkpoint(path)
    for name, t, v in feed[cut:]:
        b.push(name, t, v)
    b.flush()
    second = b.solutions()
    assert second and second[0]["t"] > first[-1]["t"] - 5.0
    assert b.status()["streams"]["imu"]["received"] == len([f for f in feed if f[0] == "imu"])
    joined = _latest(first + second)
    assert [r["t"] for r in joined] == [r["t"] for r in whole]
    worst = max(_rows_differ(x, y) for x, y in zip(joined, whole, strict=True))
    assert worst <= 1e-9


@pytest.mark.slow
def test_in_order_equals_batch_drive_0708():
    """The real drive (../shared/data/drive_0708), fed in order with its recorded S-frame IMU
    increments: rotated to B in ``push`` by the batch filter's own function
    (:func:`~navlab.processing.initial.rotate_increments`, the same bits for one sample as for
    the whole record), the outputs equal the batch filter's to 1e-9 relative, every quantity
    and σ; early navigation rows too."""
    from navlab.cases import drive_0708 as case
    from navlab.processing.pipeline import run_estimator

    root = case.data_dir()
    if not root.is_dir():
        pytest.skip(f"drive_0708 data not found at {root}")
    ds = case.prepare(root)
    cfg, _ = case.load_config(ds)
    cfg = cfg.model_copy(update={
        "outputs": cfg.outputs.model_copy(update={"result": None, "csv": None}),
        "filter": cfg.filter.model_copy(update={"smoother": False})})
    ref = run_estimator(cfg, dataset=ds).solution("filter")
    assert not np.allclose(ds.streams[cfg.imu.stream].R_BS, np.eye(3))  # a real rotation
    sf = StreamingFilter.from_dataset(cfg, ds, max_solutions=10**7, early=True)
    rows = []
    for name, t, v in dataset_samples(ds, _names(cfg)):
        sf.push(name, t, v)
        rows += sf.solutions()
    sf.flush()
    rows += sf.solutions()
    full = [r for r in rows if r["part"] != "nav"]
    nav = [r for r in rows if r["part"] != "cov"]
    worst = worst_difference(full, ref)
    worst_nav = worst_difference(nav, ref)
    print("drive_0708, S-frame increments: worst differences", worst, "early navigation rows",
          {k: worst_nav[k] for k in NAV_KEYS})
    assert max(worst.values()) <= 1e-9, worst
    assert max(worst_nav[k] for k in NAV_KEYS) <= 1e-9, worst_nav


# --------------------------------------------------------------------------- early rows


def _early_case():
    """12 s of a simulated car (IMU 100 Hz, a position fix every 4 s), output at every IMU
    sample, sub-chunks of 1.5 s: intervals of several sub-chunks, each longer than the
    strapdown's 100-sample orthonormalisation period."""
    from navlab.processing.config import parse_config
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    scn = parse_scenario({
        "name": "rt_early", "seed": 5,
        "trajectory": {"start": {"lat": "59.9 deg", "lon": "10.7 deg", "height": "100 m",
                                 "v_EB_B": {"value": [12, 0, 0], "unit": "m/s"}},
                       "segments": [{"duration": "5 s"},
                                    {"duration": "7 s",
                                     "omega_LB_B": {"value": [0, 0, 4], "unit": "deg/s"}}]},
        "imu": {"rate": "100 Hz", "preset": "tactical"},
        "sensors": {"gnss": {"kind": "gnss_position", "times": {"rate": "0.25 Hz"}}}})
    ds = simulate(scn).dataset
    cfg = parse_config({
        "imu": {"stream": "imu", "spec": "tactical", "scale_factors": True},
        "streams": {"gnss": {"model": "gnss_position"}},
        "init": {"mode": "truth", "sigma_pos": [1, 1, 2], "sigma_vel": 0.1,
                 "sigma_att": ["0.1 deg", "0.1 deg", "0.5 deg"]},
        "filter": {"output_rate": None, "max_interval": "1.5 s", "smoother": False}})
    return ds, cfg


NAV_KEYS = ("lat", "lon", "height", "v_EB_N", "roll", "pitch", "yaw", "position/σ")


def test_early_rows_at_their_sample_equal_batch():
    """``early``: every output row's navigation state comes out on the push of its own IMU
    sample (before its sub-chunk closes), equal to the batch filter's row; its covariance
    follows (``part`` "cov") when ``work()`` closes the sub-chunk or at the next epoch. An
    epoch's row too: its navigation after the update on the push of the sample at the epoch
    (``solutions(urgent=True)``), its covariance at the next drain; drained at once
    (``urgent=False``) it comes out whole (``part`` "full")."""
    from navlab.processing.pipeline import run_estimator

    ds, cfg = _early_case()
    ref = run_estimator(cfg, dataset=ds).solution("filter")
    sf = StreamingFilter.from_dataset(cfg, ds, early=True, defer=True)
    rng = np.random.default_rng(0)
    first, complete, where = {}, {}, {}
    epochs = set(ds.streams["gnss"].t[1:].tolist())
    for k, (name, t, v) in enumerate(dataset_samples(ds, _names(cfg))):
        sf.push(name, t, v)
        urgent = k < 700  # (the completions wait, as in navlab realtime; later all at once)
        rows = sf.solutions(urgent=urgent)
        if rng.random() < 0.3:  # idle now and then: the deferred covariance rows
            sf.work()
            rows += sf.solutions()
        for r in rows:
            assert r["revision"] == 0
            if r["part"] in ("nav", "full"):
                assert r["t"] not in first
                first[r["t"]], where[r["t"]] = r, (name, t)
            if r["part"] in ("cov", "full"):
                assert r["part"] == "full" or r["t"] in first  # a completion follows its row
                complete[r["t"]] = r
            if r["part"] == "nav":
                assert np.isnan(r["sigma_p_EB_N"]).all()
    sf.flush()
    for r in sf.solutions():
        assert r["part"] == "cov"
        complete[r["t"]] = r
    assert all(w == ("imu", t) for t, w in where.items())  # each row on its own sample's push
    t_cut = dataset_samples(ds, _names(cfg))[699][1]
    for t, r in first.items():  # an epoch's row: nav first when urgent, else whole
        assert r["part"] == ("full" if t in epochs and t > t_cut else "nav"), (t, r["part"])
    assert any(t in epochs and t <= t_cut for t in first)
    assert any(t in epochs and t > t_cut for t in first)
    nav = worst_difference([first[t] for t in sorted(first)], ref)
    full = worst_difference([complete[t] for t in sorted(complete)], ref)
    print("early rows: navigation at the sample's push", {k: nav[k] for k in NAV_KEYS},
          "completed rows", max(full.values()))
    assert max(nav[k] for k in NAV_KEYS) <= 1e-12, nav
    assert max(full.values()) <= 1e-9, full


def test_early_rows_with_delayed_fixes_equal_batch_on_time():
    """``early`` with the Paper IV fixes 2–5 s late: navigation rows emitted before a fix
    arrived are emitted again as revisions; the last revision of every row equals the batch
    filter with on-time fixes."""
    from navlab.processing.pipeline import run_estimator

    ds, cfg = _case("paper4_dvl_gap", 15.0, output_rate=None, max_interval=0.25)
    ref = run_estimator(cfg, dataset=ds).solution("filter")
    feed = dataset_samples(ds, _names(cfg), delays={"position": _delays(ds)})
    sf = StreamingFilter.from_dataset(cfg, ds, early=True, defer=True)
    rows = []
    for k, (name, t, v) in enumerate(feed):
        sf.push(name, t, v)
        if k % 5 == 0:
            sf.work()
        rows += sf.solutions()
    sf.flush()
    rows += sf.solutions()
    assert sf.status()["revisions"] >= ds.streams["position"].t.size - 1
    assert {r["part"] for r in rows} == {"nav", "cov", "full"}
    assert any(r["revision"] and r["part"] == "nav" for r in rows)
    worst = worst_difference(_latest(rows), ref)
    assert max(worst.values()) <= 1e-6, worst


def test_nav_rows_scalar_conversion_equals_the_array_one():
    """``nav_solution_row`` (the early rows' conversion, scalar) gives the values of
    ``nav_solution_arrays`` (the batch filter's) to 4 ulp — random navigation states, the
    poles and gimbal lock included. (Bit-identical where numpy's sin/cos/atan2 are libm's;
    numpy's SIMD versions, e.g. SVML on AVX-512, may differ in the last bits.)"""
    from navlab import nvector as nv
    from navlab.processing.result import nav_solution_arrays, nav_solution_row
    from navlab.rotations import rot_z, zyx2R

    rng = np.random.default_rng(3)
    navs = []
    for k in range(400):
        lat = [np.pi / 2, -np.pi / 2][k % 2] if k % 50 < 2 else rng.uniform(-1.5, 1.5)
        R_EL = nv.n_E2R_EN(nv.lat_lon2n_E(lat, rng.uniform(-3, 3))) @ rot_z(rng.uniform(-3, 3))
        R_LB = zyx2R(rng.uniform(-3, 3), np.pi / 2 if k % 40 == 5 else rng.uniform(-1.5, 1.5),
                     rng.uniform(-3, 3))
        navs.append(np.concatenate([R_EL.ravel(), [rng.normal() * 100],
                                    rng.normal(size=3) * 10, R_LB.ravel()]))
    N = np.array(navs)
    _, lat, lon, v_N, roll, pitch, yaw, _ = nav_solution_arrays(
        N[:, :9].reshape(-1, 3, 3), N[:, 10:13], N[:, 13:].reshape(-1, 3, 3))
    ref = np.column_stack([lat, lon, -N[:, 9], v_N, roll, pitch, yaw])
    got = np.array([nav_solution_row(n) for n in N])
    np.testing.assert_array_max_ulp(got, ref, maxulp=4)
