"""Decoded inputs and their time-ordered merge.

An :class:`Input` is one source (:mod:`navlab.realtime.net`) with a decoder per sender (JSON
lines, :class:`~navlab.realtime.protocol.Decoder`, or NMEA,
:class:`~navlab.realtime.nmea.NmeaDecoder`): it collects the streams the headers describe, the
samples with their arrival times, the rejected lines by reason, and knows when its senders
have finished (an ``end`` message from every sender that sent a header, or the end of the
file/connection).

:class:`Inputs` merges several. Live inputs (sockets, pipes) are never held back: their samples
go on in arrival order (a batch read together in time order) — a late sample is the streaming
filter's business (its delayed-measurement handling), holding the IMU back for it would only
add latency. Files are merged exactly by time among themselves (a k-way merge, reading ahead
as needed) and, given together with live inputs, released in step with the live inputs' time.
A live input silent for ``stale`` seconds is reported stopped; the others go on.
"""

from __future__ import annotations

import datetime as _dt
import selectors
import time
from collections import Counter, deque
from collections.abc import Iterable
from typing import Any, NamedTuple

from navlab.realtime.net import Source, Spec, SpecError, open_source, parse_spec
from navlab.realtime.protocol import Decoder, End, Header, Sample, StreamInfo

__all__ = ["Input", "Inputs", "Received"]


class Received(NamedTuple):
    """A decoded sample with its arrival time (``time.perf_counter()``) and its input."""

    sample: Sample
    t_recv: float
    source: str


def _nmea_options(spec: Spec) -> dict[str, Any]:
    """NMEA decoder options from a spec's ``?name=…&date=…&leap=…&geoid=…&heading=…&sigma=…``."""
    def sigma(text: str) -> tuple[float, float, float]:
        v = tuple(float(x) for x in text.split(","))
        if len(v) != 3:
            raise ValueError("three σ north,east,down in metres")
        return v  # type: ignore[return-value]

    known = {"name", "date", "leap", "geoid", "heading", "sigma", "check"}
    extra = set(spec.options) - known - {"wait"}
    if extra:
        raise SpecError(f"{spec.text}: unknown NMEA option(s) {', '.join(sorted(extra))}; "
                        f"known: {', '.join(sorted(known))}")
    return {"name": spec.option("name", "gnss"),
            "date": spec.option("date", None, _dt.date.fromisoformat),
            "leap_seconds_utc": spec.option("leap", None, int),
            "geoid_separation": spec.option("geoid", None, float),
            "heading_kind": spec.option("heading", "gnss_heading"),
            "sigma_p_ES_N": spec.option("sigma", None, sigma),
            "check": spec.option("check", "1") != "0"}


class Input:
    """One source and its decoders (one per sender)."""

    def __init__(self, spec: Spec | str, keep: int = 20) -> None:
        self.spec = parse_spec(spec) if isinstance(spec, str) else spec
        self.source: Source = open_source(self.spec)
        self.live = self.source.live
        self.queue: deque[Received] = deque()
        self.streams: dict[str, StreamInfo] = {}
        self.meta: dict[str, Any] = {}
        self.decoders: dict[str, Any] = {}
        self.ended: set[str] = set()
        self.headed: set[str] = set()
        self.headers = 0
        self.last_recv: float | None = None
        self.last_t: float | None = None
        self.counts: Counter[str] = Counter()
        self.keep = keep
        if self.spec.fmt == "nmea":
            from navlab.realtime.nmea import NmeaDecoder

            opts = _nmea_options(self.spec)
            try:
                self._nmea_proto = NmeaDecoder(**opts)
            except ValueError as exc:
                raise SpecError(f"{self.spec.text}: {exc}") from None
            self.streams.update(self._nmea_proto.streams)
            self._nmea_opts = opts

    @property
    def name(self) -> str:
        return self.spec.text

    @property
    def done(self) -> bool:
        """No more samples will come: the source ended, or every sender that sent a header
        sent ``end``."""
        if self.queue:
            return False
        return self.source.done or (bool(self.headed) and self.headed <= self.ended)

    def _decoder(self, peer: str) -> Any:
        d = self.decoders.get(peer)
        if d is None:
            if self.spec.fmt == "nmea":
                from navlab.realtime.nmea import NmeaDecoder

                d = NmeaDecoder(**self._nmea_opts, keep=self.keep)
            else:
                d = Decoder(peer, keep=self.keep)
            self.decoders[peer] = d
        return d

    def pump(self, key: Any = None) -> int:
        """Read what the source has now and decode it; returns the number of new samples."""
        got = self.source.read(key)
        n = 0
        nmea = self.spec.fmt == "nmea"
        for peer, line, t_recv in got:
            d = self._decoder(peer)
            self.last_recv = t_recv
            if nmea:
                for s in d.feed(line):
                    self.queue.append(Received(s, t_recv, self.name))
                    n += 1
                continue
            msg = d.feed(line)
            if isinstance(msg, Sample):
                self.queue.append(Received(msg, t_recv, self.name))
                n += 1
            elif isinstance(msg, Header):
                self.headers += 1
                self.headed.add(peer)
                self._merge_header(msg, d)
            elif isinstance(msg, End):
                self.ended.add(peer)
        return n

    def _merge_header(self, h: Header, d: Decoder) -> None:
        for name, info in h.streams.items():
            old = self.streams.get(name)
            if old is not None and old.kind != info.kind:
                d.rejected["header conflict"] += 1
                d.errors.append((d.line, f"header conflict: stream {name!r} is {old.kind!r} "
                                 f"from another sender, {info.kind!r} here"))
                continue
            self.streams[name] = info
        self.meta.update(h.meta)

    def rejected(self) -> Counter[str]:
        """Rejected lines by reason, over all senders."""
        out: Counter[str] = Counter()
        for d in self.decoders.values():
            out.update(d.rejected)
        return out

    def errors(self) -> list[tuple[str, int, str]]:
        """The latest rejected lines: (sender, line number, reason)."""
        return [(p, ln, msg) for p, d in self.decoders.items() for ln, msg in d.errors]

    def lost(self) -> int:
        """Messages missing from the senders' numbering (lost datagrams)."""
        return sum(getattr(d, "lost", 0) for d in self.decoders.values())

    def close(self) -> None:
        self.source.close()


class Inputs:
    """Several inputs, merged (see the module doc). ``stale``: seconds of silence after which
    a live input is reported stopped (and no longer paces the files)."""

    def __init__(self, specs: Iterable[Spec | str], *, stale: float = 2.0) -> None:
        self.inputs: list[Input] = []
        try:
            for s in specs:
                self.inputs.append(Input(s))
        except BaseException:
            self.close()
            raise
        if not self.inputs:
            raise SpecError("no input: give at least one --from")
        self.stale = stale
        self.sel = selectors.DefaultSelector()
        for i in self.inputs:
            if i.live:
                i.source.register(self.sel)
        self.emitted = 0

    # ------------------------------------------------------------------ state
    @property
    def streams(self) -> dict[str, StreamInfo]:
        out: dict[str, StreamInfo] = {}
        for i in self.inputs:
            out.update(i.streams)
        return out

    @property
    def meta(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for i in self.inputs:
            out.update(i.meta)
        return out

    @property
    def done(self) -> bool:
        return all(i.done for i in self.inputs)

    def stopped(self, now: float | None = None) -> list[str]:
        """Live inputs that have sent something but nothing for ``stale`` seconds."""
        now = time.perf_counter() if now is None else now
        return [i.name for i in self.inputs if i.live and not i.done and
                i.last_recv is not None and now - i.last_recv > self.stale]

    # ------------------------------------------------------------------ reading
    def poll(self, timeout: float | None) -> int:
        """Wait up to ``timeout`` s for live data (``None``: block) and read it; files are
        read when the merge needs them. Returns the number of new samples."""
        n = 0
        files = [i for i in self.inputs if not i.live and not i.done]
        live = [i for i in self.inputs if i.live and not i.source.done]
        if live:
            if files:
                timeout = 0.0
            for key, _ in self.sel.select(timeout):
                i = next(x for x in live if x.source is key.data)
                n += i.pump(key)
        elif not files and timeout:
            time.sleep(min(timeout, 0.01))
        return n

    def ready(self, limit: int = 4096) -> list[Received]:
        """The samples that can go on now, in merge order (the live ones all, files up to
        ``limit``)."""
        now = time.perf_counter()
        batch = sorted((r for i in self.inputs if i.live for r in _drain(i)),
                       key=lambda r: r.sample.t)
        for r in batch:
            self._seen(r)
        files = [i for i in self.inputs if not i.live]
        if not files:  # live inputs only: in arrival order
            self.emitted += len(batch)
            return batch
        active = [i for i in self.inputs if i.live and not i.done and i.last_t is not None
                  and not (i.last_recv is not None and now - i.last_recv > self.stale)]
        clock = max((i.last_t for i in active), default=None)  # type: ignore[type-var]
        out: list[Received] = []
        k = nf = 0
        while True:
            for f in files:
                if not f.queue and not f.source.done:
                    f.pump()
            heads = [f for f in files if f.queue]
            f = min(heads, key=lambda f: f.queue[0].sample.t) if heads else None
            if f is not None and nf < limit and \
                    (clock is None or f.queue[0].sample.t <= clock) and \
                    (k == len(batch) or f.queue[0].sample.t <= batch[k].sample.t):
                r = f.queue.popleft()
                self._seen(r)
                out.append(r)
                nf += 1
            elif k < len(batch):
                out.append(batch[k])
                k += 1
            else:
                break
        self.emitted += len(out)
        return out

    def _seen(self, r: Received) -> None:
        for i in self.inputs:
            if i.name == r.source:
                i.last_t = r.sample.t if i.last_t is None else max(i.last_t, r.sample.t)
                i.counts[r.sample.stream] += 1
                return

    def wait_streams(self, names: Iterable[str], timeout: float) -> list[str]:
        """Read (keeping the samples) until headers describe every stream of ``names`` or
        ``timeout`` s pass; returns the names still undescribed."""
        names = list(names)
        t_end = time.perf_counter() + timeout
        while True:
            missing = [n for n in names if n not in self.streams]
            if not missing or time.perf_counter() >= t_end or self.done:
                return missing
            n = self.poll(0.05)
            for i in self.inputs:
                if not i.live and not i.done and not i.streams:
                    i.pump()
            if n == 0 and all(i.source.done for i in self.inputs):
                return [n for n in names if n not in self.streams]

    def close(self) -> None:
        for i in self.inputs:
            i.close()


def _drain(i: Input) -> list[Received]:
    out = list(i.queue)
    i.queue.clear()
    return out
