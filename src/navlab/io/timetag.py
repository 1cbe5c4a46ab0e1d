"""RTKLIB time-tag files (``<log>.tag``) and the drive_0708 raw IMU log with its counter.

Time-tag file layout (RTKLIB ``stream.c``, little-endian): a 64-byte header — text
``"TIMETAG RTKLIB <version>"`` zero-padded, its last 4 bytes the ``uint32`` tick (ms) of the
logger when the file was opened — then the start time as ``uint32`` seconds since 1970 (GPST,
as RTKLIB's ``gtime_t.time``) and a ``float64`` fraction of a second, then pairs
``(uint32 tick, uint32 file position)``: the bytes of the log up to that position had arrived
``tick`` ms after the start.

Raw IMU log ``imu_1934.csv`` (no header): ``acc_x, acc_y, acc_z [g], gyr_x, gyr_y, gyr_z [deg/s],
counter [ms]``, sensor frame, rates. Time rule (the one the recording's README states for its
convenience file, reproduced here to < 1 µs): the first and last lines are dropped (they can
be partial), then ``t = t_start + (counter − counter_first)·1e-3·(tag_span/counter_span)`` with
``tag_span`` = the last tick of the tag file [s] and ``counter_span`` the kept rows' counter
span [s] — the IMU counter is scaled so its span equals the tag file's.
"""

from __future__ import annotations

import datetime as _dt
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navlab.io.columns import TextFormat
from navlab.io.errors import ParseError
from navlab.io.gpstime import datetime2week_sow
from navlab.io.result import ImportResult
from navlab.io.source import read_source_bytes
from navlab.io.table import read_table
from navlab.io.text import ImportSource, _Cols
from navlab.preproc.timecheck import check_time
from navlab.sensors.imu import import_imu

__all__ = ["TimeTag", "read_counter_imu", "read_timetag"]

_HEAD = 64


@dataclass
class TimeTag:
    """Decoded time-tag file: start GPST (week, seconds of week), ticks [ms] and positions."""

    path: Path
    version: str
    tick_open: int
    start_week: int
    start_sow: float
    ticks: np.ndarray
    fpos: np.ndarray

    @property
    def span(self) -> float:
        """Seconds from the start to the last tag."""
        return float(self.ticks[-1]) * 1e-3 if self.ticks.size else 0.0


def read_timetag(path: str | Path) -> TimeTag:
    """Decode an RTKLIB time-tag file (see the module doc); errors name the file."""
    path = Path(path)
    b, _ = read_source_bytes(path)
    if len(b) < _HEAD + 12 or not b.startswith(b"TIMETAG RTKLIB"):
        raise ParseError("not an RTKLIB time-tag file (no 'TIMETAG RTKLIB' header)", file=path)
    version = b[15:_HEAD - 4].split(b"\0", 1)[0].decode("ascii", "replace").strip()
    (tick_open,) = struct.unpack("<I", b[_HEAD - 4:_HEAD])
    secs, frac = struct.unpack("<Id", b[_HEAD:_HEAD + 12])
    body = b[_HEAD + 12:]
    if len(body) % 8:
        raise ParseError(f"{len(body) % 8} trailing bytes after the tick/position pairs "
                         "(truncated file?)", file=path)
    pairs = np.frombuffer(body, dtype="<u4").reshape(-1, 2).astype(np.int64)
    if pairs.size and (np.diff(pairs[:, 0]) < 0).any():
        i = int(np.argmax(np.diff(pairs[:, 0]) < 0)) + 1
        raise ParseError(f"tick decreases at pair {i}", file=path)
    t = _dt.datetime(1970, 1, 1) + _dt.timedelta(seconds=int(secs))
    week, sow = datetime2week_sow(t.year, t.month, t.day, t.hour, t.minute,
                                  t.second + float(frac))
    return TimeTag(path, version, int(tick_open), week, sow, pairs[:, 0], pairs[:, 1])


_RAW = TextFormat.model_validate({
    "name": "imu", "kind": "imu", "delimiter": ",", "comment": "#",
    "time": {"column": 7, "unit": "ms"},
    "fields": {"f_IS_S": {"columns": [1, 2, 3], "unit": "g"},
               "omega_IS_S": {"columns": [4, 5, 6], "unit": "deg/s"}},
})


def read_counter_imu(path: str | Path, tag: str | Path | None = None, *, name: str = "imu",
                     drop_ends: bool = True, rule: str = "rectangular",
                     fmt: TextFormat | None = None,
                     time_policy: str | tuple[str, ...] = "error") -> ImportResult:
    """The raw counter IMU log + its tag file (default ``<path>.tag``; for a compressed
    ``imu.csv.gz`` also ``imu.csv.tag`` and ``imu.csv.tag.gz``) → IMU stream on GPST seconds of
    week (rule in the module doc; rates → increments by ``rule``)."""
    path = Path(path)
    tt = read_timetag(tag if tag is not None else _default_tag(path))
    fmt = (fmt or _RAW).model_copy(update={"imu_rule": rule})
    tb = read_table(path, delimiter=fmt.delimiter, comment=fmt.comment)
    cols = _Cols(tb, fmt)
    rows = np.arange(tb.values.shape[0])
    if drop_ends:
        if rows.size < 4:
            raise ParseError("fewer than 4 lines", file=path)
        rows = rows[1:-1]
    jc = cols.index(fmt.time.column, "counter")
    counter = tb.values[rows, jc]
    bad = ~np.isfinite(counter)
    if bad.any():
        r = int(np.argmax(bad))
        raise ParseError("counter is not a finite number", file=path,
                         line=int(tb.lines[rows[r]]), column=cols.label(jc, "counter"))
    span_c = (counter[-1] - counter[0]) * 1e-3
    if span_c <= 0:
        raise ParseError("the counter does not increase over the file", file=path,
                         line=int(tb.lines[rows[-1]]), column=cols.label(jc, "counter"))
    scale = tt.span / span_c
    t_all = tt.start_sow + (counter - counter[0]) * 1e-3 * scale
    keep, rep = check_time(t_all, policy=time_policy, values=tb.values[rows],
                           lines=tb.lines[rows], source=path, stream=name)
    sel = rows[keep]
    t = t_all[keep]
    p: dict[str, Any] = {"source": str(path), "format": "rtklib_counter_imu",
                         "time_tag": str(tt.path), "gps_week": tt.start_week,
                         "time_system": "GPST seconds of week", "counter_scale": scale,
                         "dropped_end_lines": ([int(tb.lines[0]), int(tb.lines[-1])]
                                               if drop_ends else [])}
    if rep.actions:
        p["time_repair"] = list(rep.actions)
    if tb.repairs:
        p["import_repairs"] = list(tb.repairs)
    streams = import_imu(ImportSource(name, "imu", t, p, {}, fmt, cols, sel))
    return ImportResult(path, streams, rep, tb.lines[sel], list(tb.repairs))


def _default_tag(path: Path) -> Path:
    """``<log>.tag`` beside the log; for a compressed log the first existing of
    ``<log without .gz/.xz/.bz2>.tag`` and that with the same compression suffix."""
    cands = [path.with_name(path.name + ".tag")]
    if path.suffix.lower() in (".gz", ".xz", ".bz2"):
        stem = path.with_suffix("")
        cands += [stem.with_name(stem.name + ".tag"),
                  stem.with_name(stem.name + ".tag" + path.suffix)]
    return next((c for c in cands if c.exists()), cands[0])
