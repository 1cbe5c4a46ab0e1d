"""NMEA 0183 logs (GGA, RMC, HDT) via ``pynmea2``.

- GGA → ``gnss_position`` stream ``<name>``: ``p_EB_E`` from latitude, longitude and ellipsoidal
  height = altitude above MSL + geoid separation (field 11; ``geoid_separation=`` if the
  receiver leaves it empty), ``n_sats``, ``hdop``, ``quality`` = the NMEA fix quality (0 invalid,
  1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, …). Epochs without a fix are kept with NaN position
  and quality 0.
- RMC → ``generic`` stream ``<name>_rmc``: ``speed_over_ground`` [m/s] and ``course`` [rad]
  (true); its date also dates the GGA times.
- HDT → ``gnss_heading`` stream ``<name>_heading`` (``heading_kind="compass"`` for a gyro
  compass). HDT has no time: it takes the time of the latest timed sentence before it; HDT
  lines before any timed sentence are counted in ``params['untimed_hdt_lines']``.

Times are UTC time of day; with the date (RMC, or ``date=``; midnight rollovers are followed)
they become GPST seconds of week ``t`` = UTC + leap seconds (table, or ``leap_seconds=``) in GPS
week ``params['gps_week']``. Bad checksums and unparsable sentences raise :class:`ParseError`
naming the file and line (``check=False`` skips checksum verification); other sentence types
are counted in ``params['ignored_sentences']``.
"""

from __future__ import annotations

import datetime as _dt
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pynmea2

from navlab.data import Stream
from navlab.io.errors import ParseError
from navlab.io.geodetic import lat_lon_height2p_EB_E
from navlab.io.gpstime import GPS_EPOCH, WEEK_SECONDS, leap_seconds
from navlab.io.result import ImportResult
from navlab.preproc.timecheck import check_time
from navlab.units import DEG, to_si

__all__ = ["read_nmea"]


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def read_nmea(path: str | Path, *, name: str = "gnss", date: _dt.date | None = None,
              leap_seconds_utc: int | None = None, geoid_separation: float | None = None,
              heading_kind: str = "gnss_heading", check: bool = True,
              time_policy: str | tuple[str, ...] = "error") -> ImportResult:
    """Read an NMEA log (see the module doc)."""
    path = Path(path)
    try:
        raw = path.read_text(encoding="ascii", errors="replace").splitlines()
    except FileNotFoundError:
        raise ParseError("no such file", file=path) from None
    msgs: list[tuple[int, Any]] = []
    ignored: Counter[str] = Counter()
    for i, ln in enumerate(raw):
        s = ln.strip()
        if not s or not s.startswith(("$", "!")):
            continue
        try:
            m = pynmea2.parse(s, check=check)
        except pynmea2.ChecksumError as e:
            raise ParseError(f"bad checksum ({e.args[0]})", file=path, line=i + 1) from None
        except pynmea2.ParseError as e:
            raise ParseError(f"cannot parse the sentence ({e.args[0]})", file=path,
                             line=i + 1) from None
        st = getattr(m, "sentence_type", "")
        if st in ("GGA", "RMC", "HDT"):
            msgs.append((i + 1, m))
        else:
            ignored[st or "?"] += 1
    day = date
    if day is None:
        for _, m in msgs:
            if m.sentence_type == "RMC" and m.datestamp is not None:
                day = m.datestamp
                break
    gga: list[tuple[int, float, Any]] = []
    rmc: list[tuple[int, float, Any]] = []
    hdt: list[tuple[int, float, float]] = []
    untimed = 0
    last_t: float | None = None
    last_tod: float | None = None
    week0: int | None = None
    for ln, m in msgs:
        st = m.sentence_type
        if st == "HDT":
            if last_t is None:
                untimed += 1
            else:
                hdt.append((ln, last_t, _num(m.heading)))
            continue
        if st == "RMC" and m.datestamp is not None:
            day = m.datestamp
        ts = m.timestamp
        if ts is None:
            raise ParseError(f"{st} sentence without a time", file=path, line=ln, column="1")
        if day is None:
            raise ParseError("no date: the log has no RMC sentence before this one; pass "
                             "date=", file=path, line=ln)
        tod = ts.hour * 3600.0 + ts.minute * 60.0 + ts.second + ts.microsecond * 1e-6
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
        (gga if st == "GGA" else rmc).append((ln, t, m))
    params: dict[str, Any] = {"source": str(path), "format": "nmea", "gps_week": week0 or 0,
                              "time_system": "GPST (from NMEA UTC)",
                              "quality_convention": "NMEA GGA fix quality",
                              "ignored_sentences": dict(ignored), "untimed_hdt_lines": untimed}
    streams: dict[str, Stream] = {}
    reports = []
    all_lines: list[int] = []
    if gga:
        lines = np.array([g[0] for g in gga])
        t = np.array([g[1] for g in gga])
        lat = np.array([_num(g[2].lat and g[2].latitude) for g in gga])
        lon = np.array([_num(g[2].lon and g[2].longitude) for g in gga])
        alt = np.array([_num(g[2].altitude) for g in gga])
        sep = np.array([_num(g[2].geo_sep) for g in gga])
        if np.isnan(sep).any():
            if geoid_separation is None:
                k = int(np.argmax(np.isnan(sep)))
                if np.isfinite(alt[k]):
                    raise ParseError("no geoid separation (GGA field 11) to form the "
                                     "ellipsoidal height; pass geoid_separation=", file=path,
                                     line=int(lines[k]), column="11 (geoid separation)")
            sep = np.where(np.isnan(sep), geoid_separation or 0.0, sep)
        q = np.array([int(_num(g[2].gps_qual)) if np.isfinite(_num(g[2].gps_qual)) else 0
                      for g in gga], dtype=np.int64)
        h = alt + sep
        p = lat_lon_height2p_EB_E(lat * DEG, lon * DEG, h)
        bad = ~np.isfinite(p).all(axis=1)
        p[bad] = np.nan
        q[bad] = 0
        ns = np.array([int(_num(g[2].num_sats)) if np.isfinite(_num(g[2].num_sats)) else 0
                       for g in gga], dtype=np.int64)
        hd = np.array([_num(g[2].horizontal_dil) for g in gga])
        keep, rep = check_time(t, policy=time_policy, lines=lines, source=path, stream=name)
        reports.append(rep)
        all_lines += list(lines[keep])
        fields = {"p_EB_E": p[keep], "n_sats": ns[keep]}
        if np.isfinite(hd).all():
            fields["hdop"] = hd[keep]
        streams[name] = Stream(name, "gnss_position", t[keep], fields, quality=q[keep],
                               params=dict(params))
    if rmc:
        lines = np.array([r[0] for r in rmc])
        t = np.array([r[1] for r in rmc])
        sog = to_si(np.array([_num(r[2].spd_over_grnd) for r in rmc]), "kn")
        cog = np.array([_num(r[2].true_course) for r in rmc]) * DEG
        keep, rep = check_time(t, policy=time_policy, lines=lines, source=path,
                               stream=f"{name}_rmc")
        reports.append(rep)
        streams[f"{name}_rmc"] = Stream(
            f"{name}_rmc", "generic", t[keep],
            {"speed_over_ground": sog[keep], "course": cog[keep]},
            units={"speed_over_ground": "m/s", "course": "rad"},
            quality=np.array([1 if r[2].status == "A" else 0 for r in rmc])[keep],
            sigma_fields=(), params=dict(params))
    if hdt:
        lines = np.array([x[0] for x in hdt])
        t = np.array([x[1] for x in hdt])
        hd = np.array([x[2] for x in hdt]) * DEG
        keep, rep = check_time(t, policy=time_policy, lines=lines, source=path,
                               stream=f"{name}_heading")
        reports.append(rep)
        streams[f"{name}_heading"] = Stream(f"{name}_heading", heading_kind, t[keep],
                                            {"heading": hd[keep]}, params=dict(params))
    if not streams:
        raise ParseError("no GGA, RMC or HDT sentences", file=path)
    first = reports[0] if reports else None
    return ImportResult(path, streams, first, np.asarray(all_lines, dtype=np.int64))
