"""``navlab realtime``: inputs → the streaming filter → outputs, with a status line.

:func:`run_realtime` waits until the inputs' headers describe the IMU and every enabled
stream of the configuration (NMEA inputs describe themselves), builds
:class:`navlab.realtime.engine.StreamingFilter` from the configuration and those descriptions
— or, when the configuration names a dataset file that exists (a replay of it), with the
models, initial state and IMU period ``navlab process`` takes from it
(:meth:`~navlab.realtime.engine.StreamingFilter.from_dataset`; ``init.mode`` ``truth`` and
``auto`` need it) — then pushes every sample as the merge
hands it on and writes the new solutions to every output at once: JSON lines
(``solution`` and, with a lag, ``smoothed`` messages) or NMEA GGA/HDT/VTG (first outputs
only: a revision after a delayed sample is in the past for an NMEA listener).

Latency is measured per IMU sample, from its arrival (the socket read) to the moment its
solution row has been written to every output (``time.perf_counter()``), into a histogram of
bounded size (:class:`Latency`), so an unbounded run keeps flat memory.
"""

from __future__ import annotations

import datetime as _dt
import gc
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navlab.errors import InputError
from navlab.realtime.inputs import Inputs
from navlab.realtime.net import Sink, Spec, SpecError, open_sink, parse_spec
from navlab.realtime.protocol import Encoder, StreamInfo

__all__ = ["Latency", "Outputs", "RealtimeRun", "run_realtime"]


class Latency:
    """Latencies [s] in logarithmic bins (``per_decade`` per decade from 0.1 µs to 1000 s):
    quantiles to a bin's width (±2.3 % at 50 per decade) in constant memory."""

    def __init__(self, per_decade: int = 50) -> None:
        self.per_decade = per_decade
        self.lo = 1e-7
        self.counts = [0] * (10 * per_decade + 2)  # (a list: one cheap increment a sample)
        self.n = 0
        self.max = 0.0
        self.sum = 0.0

    def add(self, x: float) -> None:
        k = 0 if x <= self.lo else min(int(math.log10(x / self.lo) * self.per_decade) + 1,
                                       len(self.counts) - 1)
        self.counts[k] += 1
        self.n += 1
        self.sum += x
        self.max = max(self.max, x)

    def quantile(self, q: float) -> float:
        """The ``q`` quantile (0…1): the geometric middle of its bin; NaN when empty."""
        if self.n == 0:
            return math.nan
        k = int(np.searchsorted(np.cumsum(self.counts), q * self.n, "left"))
        if k == 0:
            return self.lo
        return min(self.lo * 10 ** ((k - 0.5) / self.per_decade), self.max)

    def summary(self) -> dict[str, float]:
        return {"n": self.n, "p50": self.quantile(0.5), "p99": self.quantile(0.99),
                "max": self.max if self.n else math.nan,
                "mean": self.sum / self.n if self.n else math.nan}


# --------------------------------------------------------------------------- outputs


def _leap(meta: Mapping[str, Any]) -> float:
    """GPST − UTC for the dataset's GPS week (``meta['gps_week']``), 0 without one."""
    from navlab.io.gpstime import GPS_EPOCH, leap_seconds

    week = meta.get("gps_week")
    if week is None:
        return 0.0
    try:
        return float(leap_seconds(GPS_EPOCH + _dt.timedelta(days=7 * int(week))))
    except (TypeError, ValueError):
        return 0.0


class Outputs:
    """The sinks with their formats: JSON lines (``solution``, ``smoothed``) or NMEA."""

    def __init__(self, specs: Sequence[Spec | str], meta: Mapping[str, Any] | None = None
                 ) -> None:
        from navlab.realtime.nmea import NmeaWriter

        self.sinks: list[Sink] = []
        self.writers: list[Any] = []
        try:
            for s in specs:
                spec = parse_spec(s) if isinstance(s, str) else s
                if spec.fmt == "nmea":
                    known = {"talker", "leap", "quality", "decimals", "sentences", "wait",
                             "max", "timeout"}
                    extra = set(spec.options) - known
                    if extra:
                        raise SpecError(f"{spec.text}: unknown NMEA output option(s) "
                                        f"{', '.join(sorted(extra))}; known: "
                                        f"{', '.join(sorted(known))}")
                    try:
                        w: Any = NmeaWriter(
                            spec.option("talker", "IN"),
                            spec.option("sentences", "GGA,HDT,VTG").split(","),
                            leap_seconds=spec.option("leap", _leap(meta or {}), float),
                            quality=spec.option("quality", 1, int),
                            decimals=spec.option("decimals", 7, int))
                    except ValueError as exc:
                        raise SpecError(f"{spec.text}: {exc}") from None
                else:
                    w = Encoder("navlab realtime")
                self.sinks.append(open_sink(spec))
                self.writers.append(w)
        except BaseException:
            self.close()
            raise
        self.solutions = 0
        self.smoothed = 0

    def write(self, sols: list[dict], smoothed: list[dict] = ()) -> None:  # type: ignore[assignment]
        for sink, w in zip(self.sinks, self.writers, strict=True):
            if isinstance(w, Encoder):
                lines = [w.solution(s) for s in sols]
                lines += [w._line({"type": "smoothed", **_plain(s)}) for s in smoothed]
            else:
                lines = [ln for s in sols if _first(s) for ln in w.lines(s)]
            if lines:
                sink.write(lines)
        self.solutions += len(sols)
        self.smoothed += len(smoothed)

    def close(self) -> None:
        """Send ``end`` on the JSON outputs and close them all."""
        for sink, w in zip(self.sinks, self.writers, strict=False):
            if isinstance(w, Encoder):
                sink.write([w.end()])
        for s in self.sinks:
            s.close()


class _Scheduler:
    """The calling thread under ``SCHED_FIFO`` at ``priority`` (``None``: unchanged) until
    :meth:`restore`: a woken real-time thread runs at once instead of waiting for the other
    processes' time slices (on a loaded machine most of a sample's latency)."""

    def __init__(self, priority: int | None) -> None:
        self.old: tuple[int, Any] | None = None
        if priority is None:
            return
        import os

        if not hasattr(os, "sched_setscheduler"):
            raise InputError("--priority: this system has no real-time scheduler "
                             "(os.sched_setscheduler)")
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(
            os.SCHED_FIFO)
        if not lo <= priority <= hi:
            raise InputError(f"--priority {priority}: SCHED_FIFO priorities are {lo}…{hi}")
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            raise InputError(f"--priority {priority}: not permitted (SCHED_FIFO needs root or "
                             "CAP_SYS_NICE, or an rtprio limit: ulimit -r)") from None
        self.old = old

    def restore(self) -> None:
        if self.old is not None:
            import os

            os.sched_setscheduler(0, *self.old)
            self.old = None


class _IdleGC:
    """Python's garbage collector out of the samples' way. Made once the kernels are loaded:
    the objects alive then (modules, kernels) are collected and frozen (``gc.freeze``: never
    scanned again); :meth:`start` (the loop begins) freezes the filter too and turns
    automatic collection off; :meth:`idle` (between samples) runs the collection the
    interpreter would have run — generation 0 when the allocations since the last reach its
    threshold, the older ones by their counts — and :meth:`busy` (samples waiting) only at 20
    times the threshold, so a loop that is never idle (a replay at maximum speed) keeps flat
    memory. :meth:`restore` undoes it all (the freeze only when nothing was frozen before:
    a caller's own frozen objects stay frozen, with ours)."""

    def __init__(self) -> None:
        self.was_frozen = gc.get_freeze_count() > 0
        self.enabled = gc.isenabled()
        self.thresholds = gc.get_threshold()
        gc.collect()
        gc.freeze()

    def start(self) -> None:
        gc.collect()
        gc.freeze()
        gc.disable()

    def idle(self, factor: int = 1) -> None:
        t0, t1, t2 = self.thresholds
        c0, c1, c2 = gc.get_count()
        if t0 > 0 and c0 >= factor * t0:
            gc.collect(0 if c1 < t1 else 1 if c2 < t2 else 2)

    def busy(self) -> None:
        self.idle(20)

    def restore(self) -> None:
        if not self.was_frozen:
            gc.unfreeze()
        if self.enabled:
            gc.enable()


def _first(sol: Mapping[str, Any]) -> bool:
    """The first output of its time: not a revision, not the covariance completing an earlier
    navigation row (``part`` "cov")."""
    return not sol.get("revision") and sol.get("part") != "cov"


def _plain(d: Mapping[str, Any]) -> dict[str, Any]:
    from navlab.realtime.protocol import jsonable

    return jsonable(dict(d))


# --------------------------------------------------------------------------- the run


@dataclass
class RealtimeRun:
    """What a run did (the final status): inputs, streams (the engine's status), latency
    (receive → solution out, per IMU sample, and per push), counts, wall time."""

    inputs: dict[str, Any] = field(default_factory=dict)
    engine: dict[str, Any] = field(default_factory=dict)
    latency: dict[str, float] = field(default_factory=dict)
    solutions: int = 0
    smoothed: int = 0
    ignored: dict[str, int] = field(default_factory=dict)
    wall: float = 0.0
    reason: str = ""
    warm_up: float = math.nan
    checkpoints: int = 0

    def to_json(self) -> dict[str, Any]:
        from navlab.realtime.protocol import jsonable

        return jsonable({"inputs": self.inputs, "engine": self.engine,
                         "latency": self.latency, "solutions": self.solutions,
                         "smoothed": self.smoothed, "ignored": self.ignored,
                         "wall": self.wall, "reason": self.reason, "warm_up": self.warm_up,
                         "checkpoints": self.checkpoints})


def build_engine(config: Any, streams: Mapping[str, StreamInfo], *, base_dir: Any = None,
                 lag: float | None = None, history: float = 30.0, hold: float = 0.0,
                 early: bool = True) -> Any:
    """The streaming filter for ``config`` and the described ``streams`` (see the module doc);
    ``early``: each IMU sample's navigation row at once, its covariance in idle time
    (``StreamingFilter(early=True, defer=True)``)."""
    from pathlib import Path

    from navlab.realtime.engine import StreamingFilter

    kw = {"lag": lag, "history": history, "hold": hold, "early": early, "defer": early}
    path = Path(base_dir or ".") / config.dataset if config.dataset else None
    if path is not None and path.is_file():  # a replay: start as navlab process does
        from navlab.data import read_dataset

        ds = read_dataset(path)
        for name, info in streams.items():
            s = ds.streams.get(name)
            if s is not None and s.kind != info.kind:
                raise InputError(f"stream {name!r} is {info.kind!r} in the input but "
                                 f"{s.kind!r} in {path}")
        return StreamingFilter.from_dataset(config, ds, **kw)
    if config.init.mode in ("truth", "auto"):
        raise InputError(f"init.mode: {config.init.mode!r} needs the recorded data: give "
                         "the configuration its dataset, or use init.mode 'given' or "
                         "'alignment' for a live run")
    return StreamingFilter(config, {n: i.empty_stream() for n, i in streams.items()}, **kw)


def run_realtime(config: Any, sources: Sequence[str | Spec], sinks: Sequence[str | Spec], *,
                 base_dir: Any = None, lag: float | None = None, history: float = 30.0,
                 hold: float = 0.0, wait: float = 30.0, stale: float = 2.0,
                 duration: float | None = None, idle_exit: float | None = None,
                 status: Callable[[dict[str, Any]], None] | None = None,
                 status_every: float = 0.5, warmup: float = 0.0,
                 started: Callable[[Inputs], None] | None = None, early: bool = True,
                 checkpoint: Any = None, checkpoint_every: float = 10.0,
                 resume: Any = None, priority: int | None = None,
                 spin: bool = False) -> RealtimeRun:
    """Run until every input has ended (``end`` from every sender, or end of file/connection),
    ``duration`` s of wall time, ``idle_exit`` s without data, or Ctrl-C; then flush the
    filter (the remaining epochs) and return the final status. ``status(dict)`` is called
    every ``status_every`` s with the status; ``started(inputs)`` once the inputs are open
    (their sockets bound). ``warmup``: seconds of IMU data before the latency statistics start
    (the first pushes load the compiled kernels, and the samples queued meanwhile wait).
    ``early``: every IMU sample's navigation row written when the sample is pushed, its
    covariance (``part`` "cov") when the filter is idle. ``checkpoint``: a file the filter's
    state is written to every ``checkpoint_every`` s (wall time, while idle) and at the end
    (before the final flush); ``resume``: such a file to continue from (a filter built with
    the same configuration and streams; outputs up to the saved run's are not repeated).
    ``priority``: run the calling thread under the real-time scheduler (``SCHED_FIFO``) at
    this priority (1–99) while inputs are read, restored at the end; an
    :class:`~navlab.errors.InputError` if the system does not permit it. ``spin``: poll the
    inputs without blocking between samples (one core busy at 100 %): no wake-up from a
    sleep per sample, so a lower, steadier latency where a core can be given to navlab
    (refused with ``priority``: a real-time thread that never sleeps holds its core).

    The compiled kernels are loaded before the inputs are opened (:func:`~navlab.realtime.
    engine.warm_up`), so the first samples meet a ready filter; the status says ``ready``."""
    from navlab.realtime.engine import warm_up

    if spin and priority is not None:
        raise InputError("--spin with --priority: a loop that never sleeps under the real-time "
                         "scheduler would hold its core from every other process; use one")
    t_start = time.perf_counter()
    ready = {"ready": False, "warm_up_s": math.nan}
    if status is not None:
        status({"wall": 0.0, "ready": ready})
    ready.update(ready=True, warm_up_s=warm_up(config))
    if status is not None:
        status({"wall": time.perf_counter() - t_start, "ready": ready})
    sched = _Scheduler(priority)
    collector = _IdleGC()
    try:
        inputs = Inputs(sources, stale=stale)
    except BaseException:
        collector.restore()
        sched.restore()
        raise
    outputs: Outputs | None = None
    run = RealtimeRun()
    try:
        if started is not None:
            started(inputs)
        imu = config.imu.stream
        needed = [imu, *(n for n, sc in config.streams.items() if sc.enabled)]
        missing = inputs.wait_streams(needed, wait)
        if missing:
            have = ", ".join(f"{n} ({i.kind})" for n, i in inputs.streams.items()) or "none"
            raise InputError(f"no input describes the stream(s) {', '.join(missing)} of the "
                             f"configuration within {wait:g} s (described: {have}); check "
                             "--from and that the sender is running")
        streams = {n: inputs.streams[n] for n in needed}
        engine = build_engine(config, streams, base_dir=base_dir, lag=lag, history=history,
                              hold=hold, early=early)
        if resume is not None:
            from pathlib import Path

            if not Path(resume).is_file():
                raise InputError(f"--resume: no checkpoint file {resume}")
            engine.load_checkpoint(resume)
        saved = {"n": 0, "last": time.perf_counter()}

        def save() -> None:
            if checkpoint is not None and engine.loop is not None and engine.checkpoints:
                engine.save_checkpoint(checkpoint)
                saved["n"] += 1
            saved["last"] = time.perf_counter()
        outputs = Outputs(sinks, inputs.meta)
        recv: OrderedDict[float, tuple[float, bool]] = OrderedDict()
        lat_out, lat_push, lat_epoch, lat_imu = Latency(), Latency(), Latency(), Latency()
        ignored: dict[str, int] = {}
        wanted = set(needed)
        last_status = time.perf_counter()
        last_data = time.perf_counter()

        def write(sols: list[dict], lagged: list[dict]) -> None:
            if not (sols or lagged):
                return
            outputs.write(sols, lagged)
            out = time.perf_counter()
            for sol in sols:
                if _first(sol):
                    got = recv.pop(sol["t"], None)
                    if got is not None:
                        t_in, epoch = got
                        lat_out.add(out - t_in)
                        # a sample whose push ran an epoch (its update) / the others
                        (lat_epoch if epoch else lat_imu).add(out - t_in)
        t_imu0: float | None = None
        reason = "inputs ended"

        def snapshot() -> dict[str, Any]:
            now = time.perf_counter()
            stopped = set(inputs.stopped(now))
            ins = {}
            for i in inputs.inputs:
                ins[i.name] = {"lines": i.source.lines_in, "headers": i.headers,
                               "rejected": dict(i.rejected()), "lost": i.lost(),
                               "errors": [f"{p} line {ln}: {m}" for p, ln, m in
                                          i.errors()[-3:]],
                               "age": math.nan if i.last_recv is None else now - i.last_recv,
                               "stopped": i.name in stopped, "done": i.done}
            return {"wall": now - t_start, "ready": ready, "checkpoints": saved["n"],
                    "inputs": ins, "engine": engine.status(),
                    "latency": lat_out.summary(), "push": lat_push.summary(),
                    "latency_epoch": lat_epoch.summary(), "latency_imu": lat_imu.summary(),
                    "solutions": outputs.solutions, "smoothed": outputs.smoothed,
                    "ignored": dict(ignored)}

        work = False  # the filter has deferred work (covariance rows) to do when idle
        try:
            collector.start()
            while True:
                now = time.perf_counter()
                if duration is not None and now - t_start >= duration:
                    reason = f"--duration {duration:g} s"
                    break
                if idle_exit is not None and now - last_data >= idle_exit:
                    reason = f"no data for {idle_exit:g} s"
                    break
                if inputs.done:
                    break
                got = inputs.poll(0.0 if work or spin else 0.05)  # (blocking when idle)
                batch = inputs.ready()
                for r in batch:
                    s = r.sample
                    if s.stream not in wanted:
                        ignored[s.stream] = ignored.get(s.stream, 0) + 1
                        continue
                    tic = time.perf_counter()
                    n_epochs = engine.epochs_run
                    engine.push(s.stream, s.t, s.values)
                    if s.stream == imu:
                        if t_imu0 is None:
                            t_imu0 = s.t
                        if s.t - t_imu0 >= warmup:
                            lat_push.add(time.perf_counter() - tic)
                            recv[s.t] = (r.t_recv, engine.epochs_run != n_epochs)
                            if len(recv) > 100_000:
                                recv.popitem(last=False)
                    write(engine.solutions(urgent=True), engine.smoothed())
                    work = True
                if batch:
                    collector.busy()
                else:  # idle: the deferred work, one piece at a time, then the rest
                    if work:
                        work = engine.work()
                        write(engine.solutions(), engine.smoothed())
                    if not work:
                        collector.idle()
                        if checkpoint is not None and \
                                time.perf_counter() - saved["last"] >= checkpoint_every:
                            save()
                if got or batch:  # idle is measured from the end of the last work
                    last_data = time.perf_counter()
                if status is not None:  # when idle (or, never idle, late)
                    late = time.perf_counter() - last_status
                    if late >= status_every and (late >= 4 * status_every or
                                                 not (batch or work)):
                        status(snapshot())
                        last_status = time.perf_counter()
        except KeyboardInterrupt:
            reason = "interrupted"
        save()
        engine.flush()
        sols, lagged = engine.solutions(), engine.smoothed()
        if sols or lagged:
            outputs.write(sols, lagged)
        snap = snapshot()
        if status is not None:
            status(snap)
        run = RealtimeRun(snap["inputs"], snap["engine"],
                          {"receive_to_output": snap["latency"], "push": snap["push"],
                           "receive_to_output_epoch": snap["latency_epoch"],
                           "receive_to_output_no_epoch": snap["latency_imu"]},
                          outputs.solutions, outputs.smoothed, dict(ignored),
                          time.perf_counter() - t_start, reason, ready["warm_up_s"], saved["n"])
        return run
    finally:
        collector.restore()
        sched.restore()
        inputs.close()
        if outputs is not None:
            outputs.close()


def status_text(snap: Mapping[str, Any]) -> str:
    """The status as a few lines of text: per input (lines, rejected, lost, stopped), per
    stream (received, rate, NIS, rejected, stale), latency."""
    ready = snap.get("ready", {"ready": True})
    if not ready.get("ready"):
        return "loading the compiled kernels…"
    if "engine" not in snap:
        return (f"ready (kernels loaded in {ready.get('warm_up_s', math.nan):.1f} s); "
                "waiting for the inputs' headers…")
    lines = []
    eng = snap.get("engine", {})
    lat = snap.get("latency", {})
    push = snap.get("push", {})
    lines.append(f"t {eng.get('t', math.nan):.3f} s  wall {snap.get('wall', 0):.1f} s  "
                 f"solutions {snap.get('solutions', 0)}  revisions {eng.get('revisions', 0)}"
                 f"  pending {eng.get('pending', 0)}  latency p50 "
                 f"{lat.get('p50', math.nan) * 1e3:.3f} ms p99 {lat.get('p99', math.nan) * 1e3:.3f}"
                 f" ms (push p99 {push.get('p99', math.nan) * 1e3:.3f} ms)  ready (kernels "
                 f"loaded in {ready.get('warm_up_s', math.nan):.1f} s)"
                 f"{f'  checkpoints {ck}' if (ck := snap.get('checkpoints')) else ''}")
    for name, i in snap.get("inputs", {}).items():
        rej = sum(i["rejected"].values())
        state = "done" if i["done"] else ("STOPPED" if i["stopped"] else "live")
        why = ", ".join(f"{k} {v}" for k, v in i["rejected"].items())
        lines.append(f"  {name}: {state}, {i['lines']} lines, rejected {rej}"
                     f"{f' ({why})' if why else ''}, lost {i['lost']}")
    for name, s in eng.get("streams", {}).items():
        rej = s.get("rejected", {})
        why = ", ".join(f"{k} {v}" for k, v in rej.items())
        lines.append(f"  {name:>12}: {s.get('received', 0):>8} rx {s.get('rate', math.nan):8.2f}"
                     f" Hz  NIS {s.get('last_nis', math.nan):7.2f}  rejected "
                     f"{sum(rej.values())}{f' ({why})' if why else ''}"
                     f"{'  STALE' if s.get('stale') else ''}")
    for name, n in snap.get("ignored", {}).items():
        lines.append(f"  {name:>12}: {n} samples not in the configuration (ignored)")
    return "\n".join(lines)


def run_realtime_command(config: Any, sources: Sequence[str], sinks: Sequence[str], *,
                         quiet: bool = False, summary: Any = None, console: Any = None,
                         **kw: Any) -> RealtimeRun:
    """``navlab realtime``: :func:`run_realtime` with a live status on ``console`` (rich)
    unless ``quiet``, the final status printed, and written as JSON to ``summary``."""
    import json

    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    from navlab.outputs import atomic_write_text

    console = console or Console(stderr=True, highlight=False)
    specs = [parse_spec(s) for s in sources]
    outs = [parse_spec(s) for s in sinks]
    if quiet:
        run = run_realtime(config, specs, outs, **kw)
    else:
        with Live(Text("waiting for the inputs' headers…"), console=console,
                  refresh_per_second=4, transient=True) as live:
            run = run_realtime(config, specs, outs,
                               status=lambda snap: live.update(Text(status_text(snap))), **kw)
    final = {"wall": run.wall, "ready": {"ready": True, "warm_up_s": run.warm_up},
             "inputs": run.inputs, "engine": run.engine,
             "latency": run.latency["receive_to_output"], "push": run.latency["push"],
             "solutions": run.solutions, "smoothed": run.smoothed, "ignored": run.ignored}
    console.print(Text(f"navlab realtime: {run.reason}\n{status_text(final)}"))
    if summary is not None:
        atomic_write_text(summary, json.dumps(run.to_json(), indent=1))
    return run
