"""NMEA 0183 logs (GGA, RMC, HDT) via ``pynmea2``.

- GGA → ``gnss_position`` stream ``<name>``: ``p_ES_E`` from latitude, longitude and ellipsoidal
  height = altitude above MSL + geoid separation (field 11; ``geoid_separation=`` if the
  receiver leaves it empty), ``n_sats``, ``hdop``, ``quality`` = the NMEA fix quality (0 invalid,
  1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, …). Epochs without a fix are kept with NaN position
  and quality 0. GGA has no σ: ``sigma_p_ES_N=(σN, σE, σD)`` [m] gives every fix that constant
  north/east/down σ (a covariance in E).
- RMC → ``generic`` stream ``<name>_rmc``: ``speed_over_ground`` [m/s] and ``course`` [rad]
  (true); its date also dates the GGA times.
- HDT → ``gnss_heading`` stream ``<name>_heading`` (``heading_kind="compass"`` for a gyro
  compass). HDT has no time: it takes the time of the latest timed sentence before it; HDT
  lines before any timed sentence are counted in ``params['untimed_hdt_lines']``.

Times are UTC time of day; with the date (RMC, or ``date=``; midnight rollovers are followed)
they become GPST seconds of week ``t`` = UTC + leap seconds (table, or ``leap_seconds=``) in GPS
week ``params['gps_week']``. Other sentence types are counted in
``params['ignored_sentences']``.

Garbage — lines that are not sentences, bad checksums (``check=False`` skips the checksum
test), unparsable sentences, binary bytes — is skipped and counted: a logged repair listing the
count per reason and the first lines (``params['import_repairs']``), as long as it is at most
``max_bad_fraction`` of the non-blank lines; beyond that (not an NMEA log, or a badly damaged
one), or with ``bad_lines="error"``, the first bad line is a :class:`ParseError`. A sentence
that passes its checksum but holds impossible values (a time ``25:99:99``, a latitude of 95°,
minutes ≥ 60, a height of 1e300 m) is a :class:`ParseError` naming line and field.
"""

from __future__ import annotations

import datetime as _dt
import re
from collections import Counter
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pynmea2

from navlab.data import DatasetError, Stream
from navlab.io.checks import find_problem
from navlab.io.errors import ParseError, at_line
from navlab.io.geodetic import R_EN_from_lat_lon, cov_N2E, lat_lon_height2p_EB_E
from navlab.io.gpstime import GPS_EPOCH, WEEK_SECONDS, leap_seconds
from navlab.io.result import ImportResult
from navlab.io.source import log, read_source_text
from navlab.preproc.timecheck import check_time
from navlab.units import DEG, to_si

__all__ = ["read_nmea"]

_RE_DM = re.compile(r"^(\d{1,3})(\d{2}(?:\.\d*)?)$")
_TEXT = re.compile(r"^[\x20-\x7e]*$")


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


class _Bad(ValueError):
    """An impossible value in a sentence: ``column`` names the NMEA field."""

    def __init__(self, reason: str, column: str) -> None:
        super().__init__(reason)
        self.column = column


def _degrees(text: str, hemi: str, field: int, what: str, hemis: str, max_deg: float) -> float:
    """NMEA ``[d]ddmm.mmmm`` + hemisphere → signed degrees; NaN when both are empty."""
    if not text and not hemi:
        return float("nan")
    m = _RE_DM.match(text or "")
    if m is None:
        raise _Bad(f"{what} {text!r} is not [d]ddmm.mmmm", f"{field} ({what})")
    deg, minutes = int(m.group(1)), float(m.group(2))
    value = deg + minutes / 60.0
    if minutes >= 60.0 or value > max_deg:
        raise _Bad(f"{what} {text} = {value:.6f}° is impossible (minutes < 60, at most "
                   f"{max_deg:g}°)", f"{field} ({what})")
    if hemi not in hemis:
        raise _Bad(f"{what} hemisphere {hemi!r} is not {' or '.join(hemis)}",
                   f"{field + 1} ({what} hemisphere)")
    return -value if hemi in "SW" else value


def _tod(m: Any, field: int = 1) -> float:
    """UTC time of day [s] of a GGA/RMC sentence."""
    ts = m.timestamp
    if ts is None:
        raise _Bad(f"{m.sentence_type} sentence without a time", f"{field} (time)")
    if not isinstance(ts, _dt.time):  # pynmea2 hands back the text it could not convert
        raise _Bad(f"time {ts!r} is not a time of day hhmmss.ss (hh ≤ 23, mm ≤ 59, ss ≤ 59)",
                   f"{field} (time)")
    return ts.hour * 3600.0 + ts.minute * 60.0 + ts.second + ts.microsecond * 1e-6


def _check(name: str, value: float, unit: str, column: str) -> None:
    got = find_problem(name, np.array([value * (DEG if unit == "deg" else 1.0)]), unit)
    if got is not None:
        raise _Bad(got[2], column)


def _gga(m: Any) -> tuple[float, float, float, float, int, int, float]:
    """lat, lon [deg], altitude, geoid separation [m], quality, n_sats, hdop of a GGA."""
    lat = _degrees(m.lat, m.lat_dir, 2, "latitude", "NS", 90.0)
    lon = _degrees(m.lon, m.lon_dir, 4, "longitude", "EW", 180.0)
    q, ns = _num(m.gps_qual), _num(m.num_sats)
    if m.gps_qual and not (np.isfinite(q) and q == round(q) and 0 <= q <= 9):
        raise _Bad(f"fix quality {m.gps_qual!r} is not 0…9", "6 (fix quality)")
    if m.num_sats and not (np.isfinite(ns) and ns == round(ns) and 0 <= ns <= 1000):
        raise _Bad(f"number of satellites {m.num_sats!r} is not a count", "7 (satellites)")
    hdop, alt, sep = _num(m.horizontal_dil), _num(m.altitude), _num(m.geo_sep)
    for v, text, nm, col in ((hdop, m.horizontal_dil, "hdop", "8 (HDOP)"),
                             (alt, m.altitude, "height", "9 (altitude)")):
        if text and not np.isfinite(v):
            raise _Bad(f"{nm} {text!r} is not a number", col)
        if np.isfinite(v):
            _check(nm, v, "m" if nm == "height" else "1", col)
    if m.geo_sep and not (np.isfinite(sep) and abs(sep) <= 200.0):
        raise _Bad(f"geoid separation {m.geo_sep!r} is not within ±200 m",
                   "11 (geoid separation)")
    return lat, lon, alt, sep, int(q) if np.isfinite(q) else 0, \
        int(ns) if np.isfinite(ns) else 0, hdop


def read_nmea(path: str | Path, *, name: str = "gnss", date: _dt.date | None = None,
              leap_seconds_utc: int | None = None, geoid_separation: float | None = None,
              heading_kind: str = "gnss_heading", check: bool = True,
              time_policy: str | tuple[str, ...] = "error",
              bad_lines: Literal["skip", "error"] = "skip", max_bad_fraction: float = 0.05,
              sigma_p_ES_N: tuple[float, float, float] | None = None) -> ImportResult:
    """Read an NMEA log (see the module doc)."""
    path = Path(path)
    src = read_source_text(path, strict=False)
    repairs = list(src.repairs)
    msgs: list[tuple[int, Any]] = []
    ignored: Counter[str] = Counter()
    bad: list[tuple[int, str]] = []
    total = 0
    for i, ln in enumerate(src.lines):
        s = ln.strip()
        if not s:
            continue
        total += 1
        if not _TEXT.match(s):
            bad.append((i + 1, "binary or non-ASCII bytes, not an NMEA sentence"))
            continue
        if not s.startswith(("$", "!")):
            bad.append((i + 1, "not an NMEA sentence (no leading '$')"))
            continue
        try:
            m = pynmea2.parse(s, check=check)
        except pynmea2.ChecksumError as e:
            bad.append((i + 1, f"bad checksum ({e.args[0]})"))
            continue
        except pynmea2.ParseError as e:
            bad.append((i + 1, f"cannot parse the sentence ({e.args[0]})"))
            continue
        st = getattr(m, "sentence_type", "")
        if st in ("GGA", "RMC", "HDT"):
            msgs.append((i + 1, m))
        else:
            ignored[st or "?"] += 1
    if bad:
        ln, why = bad[0]
        if bad_lines == "error":
            raise ParseError(why, file=path, line=ln)
        if len(bad) > max_bad_fraction * total:
            raise ParseError(f"{why}; {len(bad)} of {total} lines are not valid NMEA sentences "
                             f"(more than max_bad_fraction = {max_bad_fraction:g}): not an "
                             "NMEA log, or a damaged one", file=path, line=ln)
        kinds = Counter(w.split(" (")[0].split(",")[0] for _, w in bad)
        msg = (f"skipped {len(bad)} garbage line(s) of {total} ("
               + ", ".join(f"{k}: {n}" for k, n in kinds.items()) + "), lines "
               + ", ".join(str(b[0]) for b in bad[:10]) + (" …" if len(bad) > 10 else ""))
        repairs.append(msg)
        log.warning("%s: %s", path, msg)
    return _streams(path, msgs, ignored, repairs, name=name, date=date,
                    leap_seconds_utc=leap_seconds_utc, geoid_separation=geoid_separation,
                    heading_kind=heading_kind, time_policy=time_policy,
                    sigma_p_ES_N=sigma_p_ES_N)


def _streams(path: Path, msgs: list[tuple[int, Any]], ignored: Counter[str],
             repairs: list[str], *, name: str, date: _dt.date | None,
             leap_seconds_utc: int | None, geoid_separation: float | None, heading_kind: str,
             time_policy: str | tuple[str, ...],
             sigma_p_ES_N: tuple[float, float, float] | None) -> ImportResult:
    day = date
    if day is None:
        for ln, m in msgs:
            if m.sentence_type == "RMC" and m.datestamp is not None:
                if not isinstance(m.datestamp, _dt.date):
                    raise ParseError(f"date {m.datestamp!r} is not a date ddmmyy", file=path,
                                     line=ln, column="9 (date)")
                day = m.datestamp
                break
    gga: list[tuple[int, float, tuple]] = []
    rmc: list[tuple[int, float, Any]] = []
    hdt: list[tuple[int, float, float]] = []
    untimed = 0
    last_t: float | None = None
    last_tod: float | None = None
    week0: int | None = None
    for ln, m in msgs:
        st = m.sentence_type
        try:
            if st == "HDT":
                h = _num(m.heading)
                if m.heading and not (np.isfinite(h) and 0.0 <= h <= 360.0):
                    raise _Bad(f"heading {m.heading!r} is not within [0, 360]°", "1 (heading)")
                if last_t is None:
                    untimed += 1
                else:
                    hdt.append((ln, last_t, h))
                continue
            if st == "RMC" and m.datestamp is not None:
                if not isinstance(m.datestamp, _dt.date):
                    raise _Bad(f"date {m.datestamp!r} is not a date ddmmyy", "9 (date)")
                day = m.datestamp
            tod = _tod(m)
            values = _gga(m) if st == "GGA" else m
        except _Bad as e:
            raise ParseError(str(e), file=path, line=ln, column=e.column) from None
        if day is None:
            raise ParseError("no date: the log has no RMC sentence before this one; pass "
                             "date=", file=path, line=ln)
        if last_tod is not None and tod < last_tod - 43200.0 and not (st == "RMC"):
            day = day + _dt.timedelta(days=1)  # midnight rollover without an RMC
        last_tod = tod
        leap = leap_seconds_utc if leap_seconds_utc is not None else leap_seconds(day)
        days = (day - GPS_EPOCH).days
        week, dow = divmod(days, 7)
        if week0 is None:
            week0 = week
        t = (week - week0) * WEEK_SECONDS + dow * 86400.0 + tod + leap
        last_t = t
        (gga if st == "GGA" else rmc).append((ln, t, values))
    params: dict[str, Any] = {"source": str(path), "format": "nmea", "gps_week": week0 or 0,
                              "time_system": "GPST (from NMEA UTC)",
                              "quality_convention": "NMEA GGA fix quality",
                              "ignored_sentences": dict(ignored), "untimed_hdt_lines": untimed}
    streams: dict[str, Stream] = {}
    reports = []
    all_lines: list[int] = []

    def add(s_name: str, kind: str, t: np.ndarray, fields: dict, lines: np.ndarray,
            **kw: Any) -> None:
        keep, rep = check_time(t, policy=time_policy, lines=lines, source=path, stream=s_name)
        reports.append(rep)
        all_lines.extend(lines[keep])
        sel = {k: v[keep] for k, v in fields.items()}
        kw = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in kw.items()}
        p = {**params, **({"import_repairs": list(repairs)} if repairs else {})}
        try:
            streams[s_name] = Stream(s_name, kind, t[keep], sel, params=p, **kw)
        except DatasetError as e:
            raise at_line(e, path, lines[keep]) from None

    if gga:
        lines = np.array([g[0] for g in gga])
        t = np.array([g[1] for g in gga])
        lat, lon, alt, sep, q, ns, hd = (np.array(x) for x in zip(*[g[2] for g in gga],
                                                                    strict=True))
        q = q.astype(np.int64)
        if np.isnan(sep).any():
            if geoid_separation is None:
                k = int(np.argmax(np.isnan(sep)))
                if np.isfinite(alt[k]):
                    raise ParseError("no geoid separation (GGA field 11) to form the "
                                     "ellipsoidal height; pass geoid_separation=", file=path,
                                     line=int(lines[k]), column="11 (geoid separation)")
            sep = np.where(np.isnan(sep), geoid_separation or 0.0, sep)
        p = lat_lon_height2p_EB_E(lat * DEG, lon * DEG, alt + sep)
        nofix = ~np.isfinite(p).all(axis=1)
        p[nofix] = np.nan
        lost = nofix & (q > 0)
        if lost.any():
            msg = (f"{int(lost.sum())} GGA sentence(s) with fix quality > 0 but no position "
                   f"get quality 0, first at line {int(lines[int(np.argmax(lost))])}")
            repairs.append(msg)
            log.warning("%s: %s", path, msg)
        q[nofix] = 0
        fields = {"p_ES_E": p, "n_sats": ns.astype(np.int64)}
        if np.isfinite(hd).all():
            fields["hdop"] = hd
        cov = None
        if sigma_p_ES_N is not None:
            s = np.asarray(sigma_p_ES_N, dtype=float)
            if s.shape != (3,) or not (np.isfinite(s).all() and (s > 0).all()):
                raise ValueError(f"sigma_p_ES_N: expected 3 positive σ [m], got "
                                 f"{sigma_p_ES_N!r}")
            with np.errstate(invalid="ignore"):
                cov = cov_N2E(R_EN_from_lat_lon(lat * DEG, lon * DEG),
                              np.broadcast_to(np.diag(s**2), (len(t), 3, 3)))
            cov[nofix] = np.nan
        add(name, "gnss_position", t, fields, lines, quality=q, cov=cov)
    if rmc:
        lines = np.array([r[0] for r in rmc])
        t = np.array([r[1] for r in rmc])
        for ln, _, r in rmc:
            for text, what, col, hi in ((r.spd_over_grnd, "speed", "7 (speed)", 2e4),
                                        (r.true_course, "course", "8 (course)", 360.0)):
                v = _num(text)
                if text and not (np.isfinite(v) and 0.0 <= v <= hi):
                    raise ParseError(f"{what} {text!r} is not within [0, {hi:g}]", file=path,
                                     line=ln, column=col)
        sog = to_si(np.array([_num(r[2].spd_over_grnd) for r in rmc]), "kn")
        cog = np.array([_num(r[2].true_course) for r in rmc]) * DEG
        add(f"{name}_rmc", "generic", t, {"speed_over_ground": sog, "course": cog}, lines,
            units={"speed_over_ground": "m/s", "course": "rad"},
            quality=np.array([1 if r[2].status == "A" else 0 for r in rmc]), sigma_fields=())
    if hdt:
        lines = np.array([x[0] for x in hdt])
        t = np.array([x[1] for x in hdt])
        add(f"{name}_heading", heading_kind, t, {"heading": np.array([x[2] for x in hdt]) * DEG},
            lines)
    if not streams:
        raise ParseError("no GGA, RMC or HDT sentences", file=path)
    first = reports[0] if reports else None
    return ImportResult(path, streams, first, np.asarray(all_lines, dtype=np.int64), repairs)
