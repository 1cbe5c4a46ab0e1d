"""The navlab stream protocol: JSON lines for the IMU and every sensor kind (``docs/realtime.md``).

One JSON object per line (UTF-8, ``\\n``-terminated), its ``"type"`` one of:

- ``header`` — what follows: ``{"type": "header", "protocol": "navlab-stream", "version": 1,
  "source": …, "meta": {…}, "streams": {name: description}}``; a description is
  ``{"kind", "R_BS" (3×3), "p_BS_B" (3), "fields": {field: unit}, "sigma_fields",
  "uncertainty" ("sigma", "cov" or null: the samples carry their own), "params"}`` —
  enough to build the estimator (kind and mounting) before the first sample. A sender
  repeats it (UDP receivers may start late); several sources each send their own.
- ``sample`` — one sample of one stream: ``{"type": "sample", "seq": n, "stream": "imu",
  "kind": "imu", "t": 12.005, "fields": {"dt": 0.005, "dtheta": [x, y, z], "dv": [x, y, z]}}``
  plus, where the stream has them, ``"sigma"`` (k σ of the measurement fields concatenated,
  ``sigma_fields`` order), ``"cov"`` (k×k) and ``"quality"`` (integer, 0 = invalid). Values are
  in the dataset's units: SI and radians (``navlab.data.fields``); a float is written with
  Python's shortest round-trip repr, so a replayed sample is bit-identical to the dataset's.
  A missing component (NaN, where the kind allows it) is ``null``.
- ``end`` — the sender has no more samples (``{"type": "end", "seq": n}``).
- ``solution`` — one navigation solution of the streaming filter (its keys, ``t`` first).
- ``status`` — the receiver's status line as data.

``seq`` counts every message of one sender from 0, so a receiver sees lost (UDP) or reordered
datagrams. The fields of a kind come from the sensor registry (:func:`navlab.sensors.get`): a
kind registered by a user is in the protocol too. :class:`Decoder` validates every line
against them and never raises on a malformed one: the line is rejected and counted by reason
(:attr:`Decoder.rejected`), the latest reasons kept with their line numbers.
"""

from __future__ import annotations

import json
import math
from collections import Counter, deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navlab.errors import InputError

__all__ = [
    "PROTOCOL",
    "VERSION",
    "Decoder",
    "Encoder",
    "End",
    "Header",
    "ProtocolError",
    "Sample",
    "StreamInfo",
    "jsonable",
]

PROTOCOL = "navlab-stream"
VERSION = 1


class ProtocolError(InputError):
    """A line that is not a valid message; ``reason`` is its short, countable cause."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


# --------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class StreamInfo:
    """What a receiver knows of a stream before its first sample (a header's description).

    ``R_BS`` (3, 3) and ``p_BS_B`` (3,) m: the sensor's mounting; ``fields``: field → unit;
    ``sigma_fields``: what ``sigma``/``cov`` refer to (``None``: the kind's measurement
    fields); ``params``: the dataset stream's parameters (JSON types); ``uncertainty``:
    ``"sigma"`` or ``"cov"`` when the samples carry their own σ or covariance (a model may
    need to know before the first sample), else ``None``."""

    name: str
    kind: str
    R_BS: np.ndarray = field(default_factory=lambda: np.eye(3))
    p_BS_B: np.ndarray = field(default_factory=lambda: np.zeros(3))
    units: Mapping[str, str] = field(default_factory=dict)
    sigma_fields: tuple[str, ...] | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    uncertainty: str | None = None

    @classmethod
    def from_stream(cls, s: Any) -> StreamInfo:
        """The description of a :class:`navlab.data.Stream` (or a lazily read one)."""
        unc = "cov" if s.cov is not None else "sigma" if s.sigma is not None else None
        return cls(s.name, s.kind, np.asarray(s.R_BS, float), np.asarray(s.p_BS_B, float),
                   dict(s.units), None if s.sigma_fields is None else tuple(s.sigma_fields),
                   jsonable(dict(s.params)), unc)

    def empty_stream(self) -> Any:
        """A zero-sample :class:`navlab.data.Stream` of this kind and mounting (what a model
        or an engine is built from before data arrives)."""
        from navlab.data import Stream
        from navlab.sensors import get

        spec = get(self.kind).stream if self.kind != "generic" else None
        shapes = {} if spec is None else {f.name: f.shape for f in spec.required}
        for name in self.units:
            if spec is not None and name in spec.specs:
                shapes[name] = spec.specs[name].shape
        dtypes = {} if spec is None else {f: spec.specs[f].dtype for f in shapes}
        fields = {f: np.empty((0, *shape), np.int64 if dtypes.get(f) == "i" else float)
                  for f, shape in shapes.items()}
        units = {} if spec is not None else dict(self.units)
        sf = self.sigma_fields if self.sigma_fields is not None else \
            (spec.measurement if spec is not None else ())
        k = sum(int(np.prod(shapes.get(f, ()), dtype=int)) for f in sf)
        unc = {"sigma": np.empty((0, k))} if self.uncertainty == "sigma" else \
            {"cov": np.empty((0, k, k))} if self.uncertainty == "cov" else {}
        return Stream(self.name, self.kind, np.empty(0), fields, R_BS=np.array(self.R_BS),
                      p_BS_B=np.array(self.p_BS_B), params=dict(self.params), units=units,
                      sigma_fields=self.sigma_fields, **unc)

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "R_BS": np.asarray(self.R_BS).tolist(),
                "p_BS_B": np.asarray(self.p_BS_B).tolist(), "fields": dict(self.units),
                "sigma_fields": None if self.sigma_fields is None else list(self.sigma_fields),
                "uncertainty": self.uncertainty, "params": jsonable(dict(self.params))}


@dataclass(frozen=True)
class Header:
    """A ``header`` message: the streams that follow and the dataset's meta (e.g.
    ``gps_week``)."""

    streams: Mapping[str, StreamInfo]
    meta: Mapping[str, Any] = field(default_factory=dict)
    source: str = ""
    seq: int | None = None


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample: ``values`` holds the kind's fields (float or float64 array, integers as
    int) and, when sent, ``sigma`` (k,), ``cov`` (k, k) and ``quality`` (int)."""

    stream: str
    kind: str
    t: float
    values: dict[str, Any]
    seq: int | None = None


@dataclass(frozen=True, slots=True)
class End:
    """An ``end`` message: the sender has finished."""

    seq: int | None = None
    source: str = ""


_EXTRA = ("sigma", "cov", "quality")
_repr, _irepr = float.__repr__, int.__repr__  # json's number text
_str = json.encoder.encode_basestring_ascii  # json's string text (ensure_ascii)
_scan = json.decoder.JSONDecoder().scan_once  # json.loads' scanner


def jsonable(x: Any) -> Any:
    """``x`` with numpy arrays and scalars as JSON types (NaN and ±inf floats → ``None``)."""
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "f" and not np.isfinite(x).all():
            return jsonable(x.tolist())
        return x.tolist() if x.dtype.kind in "fiub" else [jsonable(v) for v in x.tolist()]
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# --------------------------------------------------------------------------- encoding


class Encoder:
    """Messages of one sender as ``bytes`` lines; numbers them with ``seq`` from 0.

    ``source``: a name for the sender (shown by the receiver)."""

    def __init__(self, source: str = "") -> None:
        self.source = source
        self.seq = 0
        self._keys: dict[str, str] = {}  # a solution key as its JSON text ',"key":'

    def _line(self, obj: dict[str, Any]) -> bytes:
        obj["seq"] = self.seq
        self.seq += 1
        try:
            text = json.dumps(obj, allow_nan=False, separators=(",", ":"))
        except ValueError:  # a NaN somewhere: missing components are null
            text = json.dumps(jsonable(obj), allow_nan=False, separators=(",", ":"))
        return text.encode() + b"\n"

    def header(self, streams: Iterable[StreamInfo], meta: Mapping[str, Any] | None = None
               ) -> bytes:
        return self._line({"type": "header", "protocol": PROTOCOL, "version": VERSION,
                           "source": self.source, "meta": jsonable(dict(meta or {})),
                           "streams": {s.name: s.to_json() for s in streams}})

    def sample(self, stream: str, kind: str, t: float, fields: Mapping[str, Any],
               sigma: Any = None, cov: Any = None, quality: Any = None) -> bytes:
        """One sample; ``fields`` values are numbers, lists or numpy arrays."""
        obj: dict[str, Any] = {"type": "sample", "stream": stream, "kind": kind, "t": float(t),
                               "fields": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                          for k, v in fields.items()}}
        if sigma is not None:
            obj["sigma"] = np.asarray(sigma, float).tolist()
        if cov is not None:
            obj["cov"] = np.asarray(cov, float).tolist()
        if quality is not None:
            obj["quality"] = int(quality)
        return self._line(obj)

    def sample_of(self, s: Sample) -> bytes:
        """A decoded :class:`Sample` again as a line."""
        extra = {k: s.values[k] for k in _EXTRA if k in s.values}
        fields = {k: v for k, v in s.values.items() if k not in _EXTRA}
        return self.sample(s.stream, s.kind, s.t, fields, **extra)

    def end(self) -> bytes:
        return self._line({"type": "end", "source": self.source})

    def solution(self, sol: Mapping[str, Any]) -> bytes:
        """A solution row (floats, numpy vectors, ints, strings) as a line: the text written
        here (the flat rows of the streaming filter, once per IMU sample, without building a
        JSON tree), the bytes :meth:`_line` writes (``json.dumps``: the shortest round-trip
        float repr, NaN and ±inf as ``null``, ``seq`` last)."""
        keys = self._keys
        parts = ['{"type":"solution"']
        for k, v in sol.items():
            key = keys.get(k)
            if key is None:
                key = keys[k] = "," + json.dumps(str(k)) + ":"
            tv = type(v)
            if tv is float:
                parts.append(key + (_repr(v) if v - v == 0.0 else "null"))
            elif tv is np.ndarray and v.dtype.kind == "f" and v.ndim == 1:
                parts.append(key + "[" + ",".join([_repr(x) if x - x == 0.0 else "null"
                                                   for x in v.tolist()]) + "]")
            elif tv is int:
                parts.append(key + _irepr(v))
            elif tv is str:
                parts.append(key + _str(v))
            elif v is None or tv is bool:
                parts.append(key + ("null" if v is None else "true" if v else "false"))
            else:
                parts.append(key + json.dumps(jsonable(v), allow_nan=False,
                                              separators=(",", ":")))
        parts.append(f',"seq":{self.seq}}}\n')
        self.seq += 1
        return "".join(parts).encode()

    def status(self, status: Mapping[str, Any]) -> bytes:
        return self._line({"type": "status", **jsonable(dict(status))})


# --------------------------------------------------------------------------- decoding


def _float(v: Any, name: str, nan_ok: bool) -> float:
    if v is None:
        if nan_ok:
            return math.nan
        raise ProtocolError("missing value", f"field {name!r} is null (the kind needs a value)")
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ProtocolError("not a number", f"field {name!r}: {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ProtocolError("not finite", f"field {name!r}: {v!r}")
    return x


def _array(v: Any, name: str, shape: tuple[int, ...], nan_ok: bool) -> np.ndarray:
    if type(v) is list and len(shape) == 1 and len(v) == shape[0]:  # the fast path
        for x in v:
            tx = type(x)
            if tx is float:
                if x - x != 0.0:  # NaN or ±inf
                    break
            elif tx is not int:
                break
        else:
            return np.array(v, dtype=float)
    if not isinstance(v, list):
        raise ProtocolError("wrong shape", f"field {name!r}: expected {list(shape)} numbers, "
                            f"got {v!r}")
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        if nan_ok:  # nulls for missing components
            try:
                a = np.array([[math.nan if x is None else x for x in r] if isinstance(r, list)
                              else (math.nan if r is None else r) for r in v], dtype=float)
            except (TypeError, ValueError):
                raise ProtocolError("not a number", f"field {name!r}: {v!r}") from None
        else:
            raise ProtocolError("not a number", f"field {name!r}: {v!r}") from None
    if a.shape != shape:
        raise ProtocolError("wrong shape", f"field {name!r}: shape {list(a.shape)}, expected "
                            f"{list(shape)}")
    if not np.isfinite(a).all():
        if not nan_ok or np.isinf(a).any():
            raise ProtocolError("not finite", f"field {name!r}: {v!r}")
    if any(isinstance(x, bool) for x in v):
        raise ProtocolError("not a number", f"field {name!r}: {v!r}")
    return a


class _KindCheck:
    """The registry's field specification of one kind, ready for per-sample checks."""

    def __init__(self, kind: str) -> None:
        from navlab.data.kinds import get_kind

        self.spec = spec = get_kind(kind)
        self.required = spec.required_names
        #: field → (integer?, shape, NaN allowed?, positive?)
        self.fields = {f.name: (f.dtype == "i", f.shape, f.nan_ok, f.positive)
                       for f in (*spec.required, *spec.optional)}

    def values(self, fields: dict[str, Any]) -> dict[str, Any]:
        spec = self.spec
        for f in self.required:
            if f not in fields:
                missing = [f for f in self.required if f not in fields]
                raise ProtocolError("missing field", f"kind {spec.name!r} needs "
                                    f"{', '.join(missing)} (got {', '.join(fields) or 'none'})")
        out: dict[str, Any] = {}
        known = self.fields
        for name, v in fields.items():
            fs = known.get(name)
            if fs is None:
                if not spec.open:
                    hint = (f"; it is now called {spec.renamed[name]!r}"
                            if name in spec.renamed else "")
                    raise ProtocolError("unknown field", f"{name!r} is not a field of kind "
                                        f"{spec.name!r} (fields: {', '.join(spec.specs)}){hint}")
                out[name] = (_array(v, name, np.shape(v), True) if isinstance(v, list)
                             else _float(v, name, True))
                continue
            integer, shape, nan_ok, positive = fs
            if integer:
                if isinstance(v, bool) or not isinstance(v, int):
                    raise ProtocolError("not an integer", f"field {name!r}: {v!r}")
                out[name] = v
                continue
            if shape:
                x = _array(v, name, shape, nan_ok)
                bad = positive and not (x > 0).all()
            else:
                x = _float(v, name, nan_ok)
                bad = positive and not x > 0
            if bad:
                raise ProtocolError("not positive", f"field {name!r}: {v!r} (must be > 0)")
            out[name] = x
        return out


class Decoder:
    """Lines of one sender → messages, with every bad line rejected and counted.

    :meth:`feed` returns a :class:`Header`, :class:`Sample`, :class:`End` or ``None`` (a blank,
    rejected or other line: ``solution``/``status`` are returned as plain dicts). A sample of a
    stream the header described must have the header's kind. :attr:`rejected` counts the
    reasons; :attr:`errors` keeps the latest ``keep`` (line number, message); :attr:`lost` the
    messages missing from the ``seq`` numbering, :attr:`reordered` those arriving after a
    later one."""

    def __init__(self, name: str = "", keep: int = 20) -> None:
        self.name = name
        self.line = 0
        self.accepted = 0
        self.rejected: Counter[str] = Counter()
        self.errors: deque[tuple[int, str]] = deque(maxlen=keep)
        self.streams: dict[str, StreamInfo] = {}
        self.lost = 0
        self.reordered = 0
        self._next_seq: int | None = None
        self._kinds: dict[str, _KindCheck] = {}

    def feed(self, line: bytes | str) -> Header | Sample | End | dict[str, Any] | None:
        """The message on ``line``, or ``None`` (a blank or rejected line); never raises for a
        malformed line."""
        self.line += 1
        try:
            msg = self.decode(line)
        except ProtocolError as exc:
            self.rejected[exc.reason] += 1
            self.errors.append((self.line, str(exc)))
            return None
        if msg is not None:
            self.accepted += 1
        return msg

    def _seq(self, obj: dict[str, Any]) -> int | None:
        seq = obj.get("seq")
        if seq is None:
            return None
        if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
            raise ProtocolError("bad seq", f"seq {seq!r} is not a count")
        if self._next_seq is not None:
            if seq < self._next_seq:
                self.reordered += 1
            elif seq > self._next_seq:
                self.lost += seq - self._next_seq
        if self._next_seq is None or seq >= self._next_seq:
            self._next_seq = seq + 1
        elif self.lost:  # a late one was counted lost before
            self.lost -= 1
        return seq

    def decode(self, line: bytes | str) -> Header | Sample | End | dict[str, Any] | None:
        """As :meth:`feed`, but a malformed line raises :class:`ProtocolError`."""
        if isinstance(line, bytes | bytearray):
            try:
                line = line.decode()
            except UnicodeDecodeError:
                raise ProtocolError("not UTF-8", repr(bytes(line[:60]))) from None
        line = line.strip()
        if not line:
            return None
        try:
            obj, end = _scan(line, 0)  # (json.loads' scanner without its wrapping)
            if end != len(line):
                raise ValueError("extra data")
        except (ValueError, StopIteration):
            try:  # json.loads' own message
                obj = json.loads(line)
            except ValueError as exc:
                raise ProtocolError("not JSON", f"{exc.args[0]} in {line[:60]!r}") from None
        if not isinstance(obj, dict):
            raise ProtocolError("not an object", f"a message is a JSON object, got "
                                f"{line[:60]!r}")
        typ = obj.get("type")
        if typ == "sample":
            return self._sample(obj)
        if typ == "header":
            return self._header(obj)
        if typ == "end":
            return End(self._seq(obj), str(obj.get("source", "")))
        if typ in ("solution", "status"):
            self._seq(obj)
            return obj
        raise ProtocolError("unknown type", f"type {typ!r} (expected sample, header, end, "
                            "solution or status)")

    def _sample(self, obj: dict[str, Any]) -> Sample:
        stream, kind, t, fields = obj.get("stream"), obj.get("kind"), obj.get("t"), \
            obj.get("fields")
        if not isinstance(stream, str) or not stream:
            raise ProtocolError("no stream", f"'stream' must be a name, got {stream!r}")
        if not isinstance(kind, str) or not kind:
            raise ProtocolError("no kind", f"stream {stream!r}: 'kind' must be a kind name, "
                                f"got {kind!r}")
        info = self.streams.get(stream)
        if info is not None and info.kind != kind:
            raise ProtocolError("kind mismatch", f"stream {stream!r} is {info.kind!r} in the "
                                f"header, the sample says {kind!r}")
        check = self._kinds.get(kind)
        if check is None:
            try:
                check = self._kinds[kind] = _KindCheck(kind)
            except KeyError as exc:
                raise ProtocolError("unknown kind", f"stream {stream!r}: {exc.args[0]}"
                                    ) from None
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise ProtocolError("bad time", f"stream {stream!r}: t = {t!r} is not a finite "
                                "number of seconds")
        if not isinstance(fields, dict):
            raise ProtocolError("no fields", f"stream {stream!r}: 'fields' must be an object")
        values = check.values(fields)
        if "sigma" in obj:
            s = obj["sigma"]
            a = _array(s, "sigma", (len(s),) if isinstance(s, list) else (), True)
            if (a < 0).any():
                raise ProtocolError("negative sigma", f"stream {stream!r}: sigma {s!r}")
            values["sigma"] = a
        if "cov" in obj:
            c = obj["cov"]
            n = len(c) if isinstance(c, list) else 0
            a = _array(c, "cov", (n, n), True)
            ok = np.isfinite(a)
            if ok.any():  # the dataset's rule (navlab.data.stream): symmetric to 1e-9 relative
                d = np.diag(a)[np.isfinite(np.diag(a))]
                if (d < 0).any():
                    raise ProtocolError("negative variance", f"stream {stream!r}: cov {c!r}")
                scale = max(float(d.max(initial=0.0)), np.finfo(float).tiny)
                asym = np.abs(np.where(ok & ok.T, a - a.T, 0.0)).max()
                if asym > 1e-9 * scale:
                    raise ProtocolError("cov not symmetric", f"stream {stream!r}: cov {c!r}")
            values["cov"] = a
        if "quality" in obj:
            q = obj["quality"]
            if isinstance(q, bool) or not isinstance(q, int):
                raise ProtocolError("not an integer", f"quality {q!r}")
            values["quality"] = q
        seq = self._seq(obj)
        return Sample(stream, kind, float(t), values, seq)

    def _header(self, obj: dict[str, Any]) -> Header:
        if obj.get("protocol") != PROTOCOL:
            raise ProtocolError("bad header", f"protocol {obj.get('protocol')!r}, expected "
                                f"{PROTOCOL!r}")
        if obj.get("version") != VERSION:
            raise ProtocolError("bad header", f"protocol version {obj.get('version')!r}; this "
                                f"navlab reads version {VERSION}")
        streams = obj.get("streams")
        if not isinstance(streams, dict):
            raise ProtocolError("bad header", "'streams' must be an object")
        infos: dict[str, StreamInfo] = {}
        for name, d in streams.items():
            infos[name] = _info(name, d)
        meta = obj.get("meta") or {}
        if not isinstance(meta, dict):
            raise ProtocolError("bad header", "'meta' must be an object")
        for name, info in infos.items():
            old = self.streams.get(name)
            if old is not None and old.kind != info.kind:
                raise ProtocolError("bad header", f"stream {name!r} changed kind from "
                                    f"{old.kind!r} to {info.kind!r}")
        self.streams.update(infos)
        return Header(infos, meta, str(obj.get("source", "")), self._seq(obj))


def _info(name: str, d: Any) -> StreamInfo:
    where = f"stream {name!r}"
    if not isinstance(d, dict) or not isinstance(d.get("kind"), str):
        raise ProtocolError("bad header", f"{where}: a description with a 'kind'")
    try:
        from navlab.data.kinds import get_kind

        get_kind(d["kind"])
    except KeyError as exc:
        raise ProtocolError("bad header", f"{where}: {exc.args[0]}") from None
    R = np.array(d.get("R_BS", np.eye(3).tolist()), dtype=float) \
        if isinstance(d.get("R_BS", []), list) else None
    p = np.array(d.get("p_BS_B", [0.0, 0.0, 0.0]), dtype=float) \
        if isinstance(d.get("p_BS_B", []), list) else None
    if R is None or R.shape != (3, 3) or not np.isfinite(R).all() \
            or np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ProtocolError("bad header", f"{where}: R_BS must be a 3×3 rotation matrix")
    if p is None or p.shape != (3,) or not np.isfinite(p).all():
        raise ProtocolError("bad header", f"{where}: p_BS_B must be 3 finite numbers [m]")
    units = d.get("fields") or {}
    sf = d.get("sigma_fields")
    params = d.get("params") or {}
    if not isinstance(units, dict) or not isinstance(params, dict) or \
            not (sf is None or (isinstance(sf, list) and all(isinstance(x, str) for x in sf))):
        raise ProtocolError("bad header", f"{where}: 'fields' and 'params' are objects, "
                            "'sigma_fields' a list of names")
    unc = d.get("uncertainty")
    if unc not in (None, "sigma", "cov"):
        raise ProtocolError("bad header", f"{where}: uncertainty is sigma, cov or null, got "
                            f"{unc!r}")
    return StreamInfo(name, d["kind"], R, p, {str(k): str(v) for k, v in units.items()},
                      None if sf is None else tuple(sf), params, unc)
