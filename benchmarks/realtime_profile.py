"""Where the wall time of one IMU sample goes in ``navlab realtime``, receive → row out:
``python benchmarks/realtime_profile.py [SECONDS]``.

The socket benchmark's run (``bench_realtime.py latency``: a 200 Hz IMU + 1 Hz GNSS drive
replayed at 1× over TCP by ``navlab replay`` in its own process) into :func:`navlab.realtime.
live.run_realtime` in this process, with the loop's pieces wrapped by timers (here, not in the
code): the socket read and decode (``Input.pump``, the read alone ``source.read``), the merge
(``Inputs.ready``), the push, the row conversion (``solutions``), the encode and send
(``Outputs.write``; the ``sendto`` alone), the idle work (``work``) and the garbage
collector's pauses (``gc.callbacks``). For every IMU sample counted by the run's own latency
statistics, the time of each piece inside its window [receive, out] is summed; printed:
p50/p99/max of the window and of each piece, the mean share of each, and the pieces of the
slowest 1 % of the samples (what the p99 is made of). The rest ("other") is the loop's own
Python between the pieces and the scheduler (time the process was not running).
"""

from __future__ import annotations

import bisect
import gc
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_realtime as B
from navlab.processing.config import parse_config
from navlab.realtime import engine as E
from navlab.realtime import inputs as I
from navlab.realtime import live as L
from navlab.realtime import net as N

SPANS: dict[str, list[tuple[float, float]]] = {}
clock = time.perf_counter


def _wrap(cls: type, name: str, label: str) -> None:
    f = getattr(cls, name)
    out = SPANS.setdefault(label, [])

    def w(*a, **k):
        t0 = clock()
        try:
            return f(*a, **k)
        finally:
            out.append((t0, clock()))

    setattr(cls, name, w)


WINDOWS: list[tuple[float, float]] = []


class _Latency(L.Latency):
    count = 0

    def __init__(self, *a, **k) -> None:
        super().__init__(*a, **k)
        self.idx = _Latency.count
        _Latency.count += 1

    def add(self, x: float) -> None:
        if self.idx % 4 == 0:  # lat_out (created first of four)
            now = clock()
            WINDOWS.append((now - x, now))
            CPU_OUT.append(time.thread_time())
        super().add(x)


CPU_OUT: list[float] = []
READS: list[tuple[float, float]] = []  # (perf_counter, thread_time) at each socket read


def _wrap_read(cls: type) -> None:
    f = cls.read

    def w(*a, **k):
        READS.append((clock(), time.thread_time()))
        return f(*a, **k)

    cls.read = w


def _gc_cb(phase: str, info: dict) -> None:
    if phase == "start":
        _gc_cb.t0 = clock()
    else:
        SPANS.setdefault("gc", []).append((_gc_cb.t0, clock()))


def _overlap(spans: list[tuple[float, float]], starts: list[float], a: float, b: float
             ) -> float:
    i = max(bisect.bisect_right(starts, a) - 1, 0)
    s = 0.0
    while i < len(spans) and spans[i][0] < b:
        s0, s1 = spans[i]
        s += max(0.0, min(s1, b) - max(s0, a))
        i += 1
    return s


def main(seconds: float = 40.0) -> dict:
    _wrap(I.Input, "pump", "read+decode")
    for cls in (N.TcpListenSource,):
        _wrap(cls, "read", "socket read")
        _wrap_read(cls)
    _wrap(I.Inputs, "ready", "merge")
    _wrap(E.StreamingFilter, "push", "push")
    _wrap(E.StreamingFilter, "solutions", "rows")
    _wrap(E.StreamingFilter, "work", "idle work")
    _wrap(L.Outputs, "write", "encode+send")
    _wrap(N.UdpSink, "_send", "sendto")
    L.Latency = _Latency
    gc.callbacks.append(_gc_cb)
    warmup = 10.0
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        B._simulate(max(seconds, 100.0), "200 Hz", d / "drive.h5")
        cfg = parse_config(yaml.safe_load(B.CONFIG.format(rate="null", max_interval="50 ms")))
        p_in, p_out = B._free_port(socket.SOCK_STREAM), B._free_port(socket.SOCK_DGRAM)
        sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # bound, never read
        sink.bind(("127.0.0.1", p_out))
        rp: list = []

        def started(_inputs) -> None:
            rp.append(subprocess.Popen(B._navlab(
                "replay", str(d / "drive.h5"), "--speed", "1", "--to",
                f"tcp://127.0.0.1:{p_in}?wait=120", "--stop", str(seconds))))

        loads: list[float] = []
        stop = threading.Event()
        mon = threading.Thread(target=B._load_monitor, args=(stop, loads), daemon=True)
        mon.start()
        run = L.run_realtime(cfg, [f"tcp-listen://127.0.0.1:{p_in}"],
                             [f"udp://127.0.0.1:{p_out}"], warmup=warmup, started=started,
                             priority=int(os.environ.get("NAVLAB_RT_PRIORITY") or 0) or None)
        rp[0].wait()
        stop.set()
        sink.close()
    top = ["read+decode", "merge", "push", "rows", "encode+send", "idle work", "gc"]
    inner = ["socket read", "sendto"]
    starts = {k: [s[0] for s in v] for k, v in SPANS.items()}
    win = np.array([b - a for a, b in WINDOWS])
    parts = {k: np.array([_overlap(SPANS.get(k, []), starts.get(k, []), a, b)
                          for a, b in WINDOWS]) for k in top + inner}
    # gc runs inside the other pieces: "other" is the window minus the top-level pieces
    other = win - sum(parts[k] for k in top if k != "gc")
    parts["other"] = other
    ms = 1e3

    def q(x: np.ndarray) -> dict:
        return {"p50": round(float(np.percentile(x, 50)) * ms, 4),
                "p99": round(float(np.percentile(x, 99)) * ms, 4),
                "max": round(float(x.max()) * ms, 4), "mean": round(float(x.mean()) * ms, 4)}

    # the thread's CPU time in each window: from the read before its receive to its out
    r_t = [x[0] for x in READS]
    cpu = np.array([c - READS[max(bisect.bisect_right(r_t, a) - 1, 0)][1]
                    for (a, _), c in zip(WINDOWS, CPU_OUT, strict=True)])
    parts["cpu (thread time)"] = cpu
    slow = win >= np.percentile(win, 99)
    return {"seconds": seconds, "n": int(win.size), "window_ms": q(win),
            "pieces_ms": {k: q(v) for k, v in parts.items()},
            "slowest_1pc_mean_ms": {k: round(float(v[slow].mean()) * ms, 4)
                                    for k, v in parts.items()},
            "slowest_1pc_window_mean_ms": round(float(win[slow].mean()) * ms, 4),
            "gc_pauses": {"n": len(SPANS.get("gc", [])),
                          "max_ms": round(max((b - a for a, b in SPANS.get("gc", [])),
                                              default=0.0) * ms, 4)},
            "run": run.latency, "load": [min(loads, default=np.nan),
                                         max(loads, default=np.nan)],
            "pid": os.getpid()}


if __name__ == "__main__":
    print(json.dumps(main(float(sys.argv[1]) if len(sys.argv) > 1 else 40.0), indent=1,
                     default=float))
