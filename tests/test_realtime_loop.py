"""``navlab replay`` → sockets → ``navlab realtime`` (the streaming filter) → a reader, end to
end, against the filter of ``navlab process`` on the same data.

Default tier: a real UDP round trip on localhost with 20 s of a simulated car. Slow tier
(``-m slow``): the demo (demo_auv, ~22 min of AUV data) and the real drive drive_0708 replayed
in order through TCP at maximum speed; the streamed filter output equals the batch filter's to
≤ 1e-9 relative."""

from __future__ import annotations

import io
import re
import threading

import numpy as np
import pytest
from rich.console import Console

from navlab.data import write_dataset
from navlab.processing.config import parse_config
from navlab.processing.pipeline import run_estimator
from navlab.realtime.live import run_realtime, run_realtime_command
from navlab.realtime.net import open_sink, open_source
from navlab.realtime.protocol import Decoder, End
from navlab.realtime.replay import open_recording, replay

KEYS = ("lat", "lon", "height", "v_EB_N", "roll", "pitch", "yaw", "sigma_p_EB_N",
        "sigma_v_EB_N", "sigma_rpy")


def _car(tmp_path, duration=20.0):
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    scn = parse_scenario({
        "name": "rt_car", "seed": 3,
        "trajectory": {
            "start": {"lat": "59.9 deg", "lon": "10.7 deg", "height": "100 m", "yaw": "30 deg",
                      "v_EB_B": {"value": [12, 0, 0], "unit": "m/s"}},
            "segments": [{"duration": f"{duration / 2} s"},
                         {"duration": f"{duration / 2} s",
                          "omega_LB_B": {"value": [0, 0, 3], "unit": "deg/s"}}]},
        "imu": {"rate": "100 Hz", "preset": "tactical"},
        "sensors": {"gnss": {"kind": "gnss_position", "times": {"rate": "1 Hz"},
                             "lever_arm": {"value": [0.5, 0, -1.2], "unit": "m"},
                             "errors": {"sigma_N": {"value": [1.0, 1.0, 2.0], "unit": "m"}}}},
    })
    ds = simulate(scn).dataset
    path = tmp_path / "car.h5"
    write_dataset(path, ds)
    cfg = parse_config({
        "dataset": str(path), "imu": {"stream": "imu", "spec": "tactical"},
        "streams": {"gnss": {"model": "gnss_position"}},
        "init": {"mode": "truth", "sigma_pos": [1, 1, 2], "sigma_vel": 0.1,
                 "sigma_att": ["0.1 deg", "0.1 deg", "0.5 deg"]},
        "filter": {"output_rate": "10 Hz", "smoother": False}})
    return ds, path, cfg


def _read_solutions(src, timeout=120.0):
    """Solution messages from a source until the sender's ``end``."""
    import selectors
    import time

    dec = Decoder()
    sel = selectors.DefaultSelector()
    src.register(sel)
    sols, t_end = [], time.monotonic() + timeout
    while time.monotonic() < t_end:
        for key, _ in sel.select(0.1):
            for _, line, _ in src.read(key):
                m = dec.feed(line)
                if isinstance(m, End):
                    assert not dec.rejected and dec.lost == 0
                    return sols
                if isinstance(m, dict) and m.get("type") == "solution":
                    sols.append(m)
    raise AssertionError(f"no end from the realtime output within {timeout} s "
                         f"({len(sols)} solutions)")


def _final(sols):
    """The last revision of every output time (a revision replaces the earlier output)."""
    out = {}
    for s in sols:
        out[s["t"]] = s
    return [out[t] for t in sorted(out)]


def _compare(sols, batch, rtol=1e-9, keys=KEYS):
    """The streamed solutions against the batch filter's: the largest relative difference
    (to the value) per key, asserted ≤ ``rtol`` for ``keys``; plus the largest position
    difference [m], velocity difference [m/s] and attitude difference relative to its σ."""
    sols = _final(sols)
    t = np.array([s["t"] for s in sols])
    np.testing.assert_array_equal(t, batch.t)
    worst = {}
    got = {k: np.array([s[k] for s in sols], dtype=float) for k in KEYS}
    for k in KEYS:
        b = np.asarray(getattr(batch, k), dtype=float)
        worst[k] = float(np.max(np.abs(got[k] - b) / np.maximum(np.abs(b), 1e-300)))
    dn = (got["lat"] - batch.lat) * 6371e3
    de = (got["lon"] - batch.lon) * 6371e3 * np.cos(batch.lat)
    worst["position_m"] = float(np.max(np.sqrt(dn**2 + de**2 + (got["height"] -
                                                                batch.height)**2)))
    worst["velocity_mps"] = float(np.max(np.abs(got["v_EB_N"] - batch.v_EB_N)))
    d_att = np.angle(np.exp(1j * (np.stack([got[k] for k in ("roll", "pitch", "yaw")], 1) -
                                  np.stack([batch.roll, batch.pitch, batch.yaw], 1))))
    worst["attitude/sigma"] = float(np.max(np.abs(d_att) / batch.sigma_rpy))
    for k in keys:
        assert worst[k] <= rtol, (k, worst)
    return worst


def _run_loop(path, cfg, source, sink_for, speed, **kw):
    """realtime in a thread on ``source``; replay ``path`` into it at ``speed``; the reader's
    solutions and the run's final status."""
    reader = open_source("udp://127.0.0.1:0" if source.startswith("udp") else
                         "tcp-listen://127.0.0.1:0")
    out_spec = (f"udp://127.0.0.1:{reader.address[1]}" if source.startswith("udp") else
                f"tcp://127.0.0.1:{reader.address[1]}")
    box: dict = {}
    ready = threading.Event()

    def started(inputs):
        box["port"] = inputs.inputs[0].source.address[1]
        ready.set()

    def rt():
        try:
            box["run"] = run_realtime(cfg, [source], [out_spec], wait=120, idle_exit=60,
                                      started=started, **kw)
        except BaseException as exc:  # shown by the main thread
            box["error"] = exc
            ready.set()

    th = threading.Thread(target=rt, daemon=True)
    th.start()
    assert ready.wait(120) and "error" not in box, box.get("error")
    # the reader reads while the replay sends (a TCP output that nobody reads would, once the
    # socket buffers are full, hold up the realtime loop and with it the replay)
    got: dict = {}
    rd = threading.Thread(target=lambda: got.update(sols=_read_solutions(reader, 600.0)),
                          daemon=True)
    rd.start()
    sink = open_sink(sink_for(box["port"]))
    with open_recording(path) as rec:
        stats = replay(rec, [sink], speed=speed)
    sink.close()
    rd.join(600)
    assert "sols" in got, "no end from the realtime output"
    sols = got["sols"]
    th.join(120)
    reader.close()
    assert "error" not in box, box.get("error")
    return sols, box["run"], stats


def test_udp_round_trip_replay_realtime_reader_equals_the_batch_filter(tmp_path):
    ds, path, cfg = _car(tmp_path)
    batch = run_estimator(cfg, dataset=ds).solution("filter")
    sols, run, stats = _run_loop(path, cfg, "udp://127.0.0.1:0",
                                 lambda port: f"udp://127.0.0.1:{port}", speed=10.0)
    assert stats.samples == {"gnss": 21, "imu": 2000}
    inp = next(iter(run.inputs.values()))
    assert inp["lost"] == 0 and not inp["rejected"] and inp["done"]
    assert run.engine["streams"]["gnss"]["used"] == 21
    assert run.latency["receive_to_output"]["n"] > 0
    print("udp round trip: largest relative difference", _compare(sols, batch))


@pytest.mark.slow
def test_demo_replayed_through_tcp_equals_navlab_process(tmp_path):
    from navlab.processing.config import load_config, shipped_configs
    from navlab.sim.run import simulate
    from navlab.sim.scenario import load_scenario

    scn, _ = load_scenario("demo_auv")
    ds = simulate(scn).dataset
    path = tmp_path / "demo_auv.h5"
    write_dataset(path, ds)
    cfg, _ = load_config(shipped_configs()["demo_auv"])
    cfg = cfg.model_copy(update={
        "dataset": str(path), "filter": cfg.filter.model_copy(update={"smoother": False}),
        "outputs": cfg.outputs.model_copy(update={"result": None, "csv": None})})
    batch = run_estimator(cfg, dataset=ds).solution("filter")
    sols, run, _ = _run_loop(path, cfg, "tcp-listen://127.0.0.1:0",
                             lambda port: f"tcp://127.0.0.1:{port}", speed=None)
    worst = _compare(sols, batch)
    print("demo: largest relative difference", worst, "revisions", run.engine["revisions"])


@pytest.mark.slow
@pytest.mark.realdata
def test_drive_0708_replayed_through_tcp_equals_navlab_process(tmp_path):
    from navlab.cases import drive_0708 as d

    root = d.data_dir()
    if not (root / "imu_raw_sensor_frame.csv").is_file():
        pytest.skip(f"drive_0708 data not found at {root} (a sibling ../shared/data)")
    ds = d.prepare(root)
    cfg, text = d.load_config(ds, filter={"smoother": False})
    path = tmp_path / "drive_0708.h5"
    write_dataset(path, ds)
    cfg = cfg.model_copy(update={"dataset": str(path), "outputs": cfg.outputs.model_copy(
        update={"result": None, "csv": None})})
    batch = run_estimator(cfg, text, dataset=ds).solution("filter")
    sols, run, _ = _run_loop(path, cfg, "tcp-listen://127.0.0.1:0",
                             lambda port: f"tcp://127.0.0.1:{port}", speed=None)
    # The samples arrive bit for bit (the protocol) and the engine rotates each S-frame IMU
    # increment with the batch filter's own function (rotate_increments): every quantity and
    # σ to 1e-9 relative.
    worst = _compare(sols, batch)
    print("drive_0708: largest differences", worst, "revisions", run.engine["revisions"])


def _solutions_in(path):
    dec = Decoder()
    out = []
    for line in path.read_bytes().splitlines(keepends=True):
        m = dec.feed(line)
        if isinstance(m, dict) and m.get("type") == "solution":
            out.append(m)
    assert not dec.rejected
    return out


def test_checkpoint_restart_continues_as_the_uninterrupted_run(tmp_path):
    """``navlab realtime --checkpoint``: a run on the first half of a recording writes the
    filter's state (at the end, before its final flush); a new run ``--resume``s from it on
    the second half. Joined, the two runs' outputs (the last of each time) equal the
    uninterrupted run's to 1e-9, and that equals the batch filter."""
    ds, path, cfg = _car(tmp_path, duration=12.0)
    files = {}
    with open_recording(path) as rec:
        for name, kw in (("a", {"stop": 6.005}), ("b", {"start": 6.005}), ("all", {})):
            files[name] = tmp_path / f"{name}.jsonl"
            sink = open_sink(f"file:{files[name]}")
            replay(rec, [sink], speed=None, **kw)
            sink.close()

    def run(name, **kw):
        out = tmp_path / f"out_{name}.jsonl"
        r = run_realtime(cfg, [f"file:{files[name]}"], [f"file:{out}"], **kw)
        return _solutions_in(out), r

    ck = tmp_path / "rt.npz"
    # the uninterrupted run through the command's path, polling without sleeping (--spin)
    buf = io.StringIO()
    run_realtime_command(cfg, [f"file:{files['all']}"], [f"file:{tmp_path / 'out_all.jsonl'}"],
                         quiet=True, console=Console(file=buf, width=200), spin=True)
    whole = _solutions_in(tmp_path / "out_all.jsonl")
    assert re.search(r"kernels loaded in \d+\.\d s", buf.getvalue()), buf.getvalue()
    first, r1 = run("a", checkpoint=ck)
    second, r2 = run("b", resume=ck, checkpoint=ck)
    assert r1.checkpoints >= 1 and ck.is_file()
    assert r2.engine["streams"]["imu"]["received"] == ds.streams["imu"].t.size
    assert min(s["t"] for s in second) > 5.0  # continued: the first half is not repeated
    joined, ref = _final(first + second), _final(whole)
    assert [s["t"] for s in joined] == [s["t"] for s in ref]
    worst = max(float(np.max(np.abs(np.asarray(a[k], float) - np.asarray(b[k], float)) /
                             np.maximum(np.abs(np.asarray(b[k], float)), 1e-300)))
                for a, b in zip(joined, ref, strict=True) for k in KEYS)
    print("restart from a checkpoint: largest relative difference to the uninterrupted run",
          worst)
    assert worst <= 1e-9
    _compare(whole, run_estimator(cfg, dataset=ds).solution("filter"))
