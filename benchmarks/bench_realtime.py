"""Real time: latency per IMU sample and memory over a day of data, through real sockets.

``latency()``: a 200 Hz IMU + GNSS drive (``NAVLAB_RT_SECONDS``, default 120 s; GNSS 1 Hz,
``NAVLAB_RT_GNSS``) is replayed at 1× real time over TCP (``navlab replay``, its own process)
into ``navlab realtime`` (its own process, ``--early``: every IMU sample's navigation row
written on its push; output at every IMU sample to a UDP reader; ``max_interval`` 50 ms,
``NAVLAB_RT_MAX_INTERVAL``); the figures are the realtime process's own: from the arrival of
an IMU sample (the socket read) to its first solution row written to the output socket,
p50/p99/max over every IMU sample after the first 10 s (``--warmup``), apart for the samples
that carry an epoch (a GNSS update on that push), and the per-sample push into the filter.
The machine load (1-minute load average, sampled every second during the run: min, median,
max) is reported beside them: on a shared machine the latency tail is the scheduler's.
``python benchmarks/bench_realtime.py latency`` prints the acceptance figures (stderr; JSON on
stdout): every IMU sample, the samples without and with an epoch, the push alone, the load —
under normal scheduling, then with ``--spin`` (the loop polls without sleeping);
``NAVLAB_RT_PRIORITY=N`` runs only one, with ``navlab realtime --priority N`` (``SCHED_FIFO``,
opt-in only: it takes the CPU from the machine's other work; ``0``: normal scheduling),
``NAVLAB_RT_SPIN=1`` only the ``--spin`` one.
``python benchmarks/bench_realtime.py latency-all`` runs the variants of docs/realtime.md.

``memory()``: ``NAVLAB_RT_HOURS`` (default 24) hours of 100 Hz IMU + 1 Hz GNSS, simulated into a
dataset file, replayed at maximum speed over TCP into ``navlab realtime`` (output 1 Hz to a
file); the resident memory (VmRSS, peak VmHWM) of both processes is sampled with the data time
reached (the last solution's ``t``): peak RSS at 1 h and at the end.

``python benchmarks/bench_realtime.py [latency|memory]``; ``run()`` for ``benchmarks/run.py``
runs ``latency`` only (the day takes long).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

from harness import Row

HERE = Path(__file__).resolve().parent

SIMULATE = textwrap.dedent("""
    import sys
    from navlab.data import Dataset, write_dataset
    from navlab.sim.run import simulate
    from navlab.sim.scenario import parse_scenario

    duration, rate, path = float(sys.argv[1]), sys.argv[2], sys.argv[3]
    gnss = sys.argv[4] if len(sys.argv) > 4 else "1 Hz"
    scn = parse_scenario({
        "name": "bench_realtime", "seed": 3, "truth_rate": "0.1 Hz",
        "trajectory": {"start": {"lat": "60 deg", "lon": "10 deg", "height": "100 m",
                                 "v_EB_B": {"value": [15, 0, 0], "unit": "m/s"}},
                       "segments": [{"duration": "60 s"},
                                    {"duration": "30 s",
                                     "omega_LB_B": {"value": [0, 0, 3], "unit": "deg/s"}},
                                    {"duration": f"{duration - 90} s"}]},
        "imu": {"rate": rate, "preset": "tactical"},
        "sensors": {"gnss": {"kind": "gnss_position", "times": {"rate": gnss}}},
    })
    ds = simulate(scn).dataset
    write_dataset(path, Dataset(streams={k: ds.streams[k] for k in ("imu", "gnss")}))
""")

CONFIG = textwrap.dedent("""
    imu: {{stream: imu, spec: tactical, scale_factors: true}}
    streams:
      gnss: {{model: gnss_position}}
    init: {{mode: given, lat: 60 deg, lon: 10 deg, height: 100 m, v_EB_N: [15 m/s, 0 m/s, 0 m/s],
           yaw: 0 deg, sigma_pos: 1 m, sigma_att: [0.1 deg, 0.1 deg, 0.5 deg]}}
    filter: {{output_rate: {rate}, max_interval: {max_interval}, smoother: false}}
""")


def _free_port(kind: int) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _navlab(*args: str) -> list[str]:
    return [sys.executable, "-c", "from navlab.cli import app; app()", *args]


def _simulate(seconds: float, rate: str, path: Path, gnss: str = "1 Hz") -> None:
    subprocess.run([sys.executable, "-c", SIMULATE, str(seconds), rate, str(path), gnss],
                   check=True)


def _load_monitor(stop: threading.Event, out: list) -> None:
    while not stop.wait(1.0):
        out.append(os.getloadavg()[0])


def latency(seconds: float | None = None, max_interval: str | None = None,
            gnss: str | None = None, early: bool = True, priority: str | None = None,
            spin: bool | None = None) -> dict:
    """``max_interval``: the filter's sub-chunk length (``NAVLAB_RT_MAX_INTERVAL``, default
    ``50 ms``: the covariance rows of a sub-chunk are computed while the filter is idle, an
    epoch propagates at most one sub-chunk); ``gnss``: the position-fix rate
    (``NAVLAB_RT_GNSS``, default ``1 Hz``: every fix lands on an IMU sample, its update is
    processed on that sample's push); ``early``: navigation rows at once (``--early``)."""
    seconds = float(os.environ.get("NAVLAB_RT_SECONDS", 120)) if seconds is None else seconds
    warmup = 10.0  # s of data not counted (the start of the TCP stream)
    max_interval = max_interval or os.environ.get("NAVLAB_RT_MAX_INTERVAL", "50 ms")
    gnss = gnss or os.environ.get("NAVLAB_RT_GNSS", "1 Hz")
    priority = os.environ.get("NAVLAB_RT_PRIORITY", "") if priority is None else priority
    spin = os.environ.get("NAVLAB_RT_SPIN", "") not in ("", "0") if spin is None else spin
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        _simulate(max(seconds, 100.0), "200 Hz", d / "drive.h5", gnss)
        (d / "rt.yaml").write_text(CONFIG.format(rate="null", max_interval=max_interval))
        p_in, p_out = _free_port(socket.SOCK_STREAM), _free_port(socket.SOCK_DGRAM)
        reader = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        reader.bind(("127.0.0.1", p_out))
        reader.settimeout(0.5)
        got = {"lines": 0}
        stop = threading.Event()

        def read() -> None:
            while not stop.is_set():
                try:
                    got["lines"] += reader.recv(1 << 16).count(b"\n")
                except TimeoutError:
                    pass

        th = threading.Thread(target=read, daemon=True)
        th.start()
        loads: list[float] = []
        mon = threading.Thread(target=_load_monitor, args=(stop, loads), daemon=True)
        mon.start()
        rt = subprocess.Popen(_navlab("realtime", str(d / "rt.yaml"), "--from",
                                      f"tcp-listen://127.0.0.1:{p_in}", "--to",
                                      f"udp://127.0.0.1:{p_out}", "--quiet", "--summary",
                                      str(d / "summary.json"), "--warmup", str(warmup),
                                      "--early" if early else "--complete",
                                      *(["--priority", priority] if priority not in ("", "0")
                                        else []), *(["--spin"] if spin else [])))
        subprocess.run(_navlab("replay", str(d / "drive.h5"), "--speed", "1", "--to",
                               f"tcp://127.0.0.1:{p_in}?wait=120", "--stop", str(seconds)),
                       check=True)
        rt.wait(timeout=600)
        stop.set()
        th.join()
        mon.join()
        s = json.loads((d / "summary.json").read_text())
    lat, push = s["latency"]["receive_to_output"], s["latency"]["push"]

    def part(key: str) -> dict:  # (a run of an older navlab may lack one)
        return {k: (float("nan") if v is None else v)
                for k, v in s["latency"].get(key, {}).items()}

    ep, no = part("receive_to_output_epoch"), part("receive_to_output_no_epoch")
    nan = float("nan")
    return {"seconds": seconds, "imu_rate_hz": 200, "gnss": gnss, "max_interval": max_interval,
            "early": early, "priority": priority if priority not in ("", "0") else None,
            "spin": spin,
            "p50_ms": lat["p50"] * 1e3,
            "p99_ms": lat["p99"] * 1e3,
            "max_ms": lat["max"] * 1e3, "n": lat["n"],
            "no_epoch_p50_ms": no.get("p50", nan) * 1e3,
            "no_epoch_p99_ms": no.get("p99", nan) * 1e3,
            "no_epoch_max_ms": no.get("max", nan) * 1e3, "no_epoch_n": no.get("n", 0),
            "epoch_p50_ms": ep.get("p50", nan) * 1e3, "epoch_p99_ms": ep.get("p99", nan) * 1e3,
            "epoch_max_ms": ep.get("max", nan) * 1e3, "epoch_n": ep.get("n", 0),
            "push_p50_ms": push["p50"] * 1e3, "push_p99_ms": push["p99"] * 1e3,
            "warm_up_s": s.get("warm_up"), "solutions_read": got["lines"],
            "load_min": min(loads, default=nan),
            "load_median": sorted(loads)[len(loads) // 2] if loads else nan,
            "load_max": max(loads, default=nan),
            "cpus": os.cpu_count(), "lost": sum(i["lost"] for i in s["inputs"].values())}


def latency_text(m: dict) -> str:
    """The acceptance figures of one :func:`latency` run as a few lines."""
    return (f"receive → row out, {m['imu_rate_hz']} Hz IMU + {m['gnss']} GNSS, "
            f"{m['seconds']:g} s ({m['n']} IMU samples counted), {m['cpus']} CPUs, "
            f"{'SCHED_FIFO ' + m['priority'] if m['priority'] else 'normal scheduling'}"
            f"{', --spin' if m.get('spin') else ''}, "
            f"load {m['load_min']:.2f}–{m['load_max']:.2f}:\n"
            f"  every IMU sample         p50 {m['p50_ms']:.3f}  p99 {m['p99_ms']:.3f}  "
            f"max {m['max_ms']:.2f} ms\n"
            f"  samples without an epoch p50 {m['no_epoch_p50_ms']:.3f}  "
            f"p99 {m['no_epoch_p99_ms']:.3f}  max {m['no_epoch_max_ms']:.2f} ms "
            f"(n {m['no_epoch_n']})\n"
            f"  samples with an epoch    p50 {m['epoch_p50_ms']:.3f}  "
            f"p99 {m['epoch_p99_ms']:.3f}  max {m['epoch_max_ms']:.2f} ms (n {m['epoch_n']})\n"
            f"  push alone               p50 {m['push_p50_ms']:.3f}  p99 {m['push_p99_ms']:.3f} ms"
            f"\n  target p99 < 1 ms: {'met' if m['p99_ms'] < 1.0 else 'NOT met'}")


def _rss(pid: int) -> tuple[float, float]:
    """(VmRSS, VmHWM) [MB] of a process."""
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(("VmRSS", "VmHWM")):
            out[line.split(":")[0]] = float(line.split()[1]) / 1024.0
    return out.get("VmRSS", 0.0), out.get("VmHWM", 0.0)


def _last_t(path: Path) -> float:
    try:
        with open(path, "rb") as f:
            f.seek(max(0, f.seek(0, 2) - 4096))
            lines = f.read().splitlines()
    except OSError:
        return 0.0
    for ln in reversed(lines):
        try:
            return float(json.loads(ln).get("t", 0.0))
        except ValueError:
            continue
    return 0.0


def memory(hours: float | None = None, dataset: str | None = None) -> dict:
    hours = float(os.environ.get("NAVLAB_RT_HOURS", 24)) if hours is None else hours
    dataset = dataset or os.environ.get("NAVLAB_RT_DATASET")
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        ds = Path(dataset) if dataset else d / "day.h5"
        if not dataset:
            _simulate(hours * 3600.0, "100 Hz", ds)
        (d / "rt.yaml").write_text(CONFIG.format(rate="1 Hz", max_interval="1 s"))
        port = _free_port(socket.SOCK_STREAM)
        sol = d / "sol.jsonl"
        t0 = time.perf_counter()
        rt = subprocess.Popen(_navlab("realtime", str(d / "rt.yaml"), "--from",
                                      f"tcp-listen://127.0.0.1:{port}", "--to", f"file:{sol}",
                                      "--quiet", "--summary", str(d / "summary.json"),
                                      "--wait", "600"))
        rp = subprocess.Popen(_navlab("replay", str(ds), "--speed", "max", "--to",
                                      f"tcp://127.0.0.1:{port}?wait=600"))
        samples = []
        while rt.poll() is None:
            try:
                r_rt, h_rt = _rss(rt.pid)
                r_rp, h_rp = _rss(rp.pid) if rp.poll() is None else (0.0, 0.0)
            except (OSError, ValueError):
                break
            samples.append((time.perf_counter() - t0, _last_t(sol), r_rt, h_rt, r_rp, h_rp))
            time.sleep(2.0)
        rp.wait()
        wall = time.perf_counter() - t0
        s = json.loads((d / "summary.json").read_text())
    t_data = [x[1] for x in samples]
    t_start = next((t for t in t_data if t > 0), 0.0)

    def at(hour: float) -> dict:
        sel = [x for x in samples if 0 < x[1] <= t_start + hour * 3600.0]
        if not sel:
            return {}
        return {"rss_mb": sel[-1][2], "peak_mb": max(x[3] for x in sel),
                "replay_peak_mb": max(x[5] for x in sel)}

    return {"hours": hours, "wall_s": wall, "speed_x": hours * 3600.0 / wall,
            "at_1h": at(1.0), "at_end": at(hours), "solutions": s["solutions"],
            "samples": len(samples), "load_end": os.getloadavg()[0],
            "trace": [[round(x, 2) for x in row] for row in samples[:: max(1, len(samples)
                                                                            // 60)]]}


def run() -> list[Row]:
    m = latency()
    return [Row("realtime latency receive→output p50 (200 Hz IMU, UDP)", m["p50_ms"] / 1e3,
                notes={k: f"{v:.4g}" if isinstance(v, float) else str(v) for k, v in m.items()}),
            Row("realtime latency receive→output p99 (200 Hz IMU, UDP)", m["p99_ms"] / 1e3)]


if __name__ == "__main__":
    which = sys.argv[1] if len(sys.argv) > 1 else "latency"
    if which == "latency-all":  # the figures of docs/realtime.md
        res = [latency(gnss=g, max_interval=m, early=e) for g, m, e in (
            ("1 Hz", "50 ms", True), ("10 Hz", "50 ms", True), ("1 Hz", "1 s", True),
            ("1 Hz", "50 ms", False))]
    elif which == "latency":  # the acceptance figures: normal scheduling, then SCHED_FIFO
        res = [latency()]
        print(latency_text(res[0]), file=sys.stderr)
        if not {"NAVLAB_RT_PRIORITY", "NAVLAB_RT_SPIN"} & set(os.environ):
            res.append(latency(priority="0", spin=True))
            print(latency_text(res[-1]), file=sys.stderr)
    else:
        res = memory()
    print(json.dumps(res, indent=1))
