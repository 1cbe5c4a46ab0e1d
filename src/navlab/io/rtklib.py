"""RTKLIB solution files (``.pos``): position (and velocity) with full covariance.

Format (RTKLIB ``outsol``): header lines start with ``%``; the last of them names the columns
after the time label (``GPST``/``UTC``). Time is ``yyyy/mm/dd hh:mm:ss.sss`` or
``week seconds-of-week``. Position columns are ``latitude(deg) longitude(deg) height(m)`` or
``x-ecef(m) y-ecef(m) z-ecef(m)``, then ``Q ns``, standard deviations, ``age(s) ratio`` and
optionally velocities ``vn ve vu`` (or ``vx vy vz``) with theirs.

Covariance: RTKLIB writes each off-diagonal element ``c`` as ``sign(c)·sqrt(|c|)`` (its
``sqvar``), so ``c = sign(s)·s²``. For geodetic output the matrix is in east-north-up
(``sdn sde sdu sdne sdeu sdun``); navlab rotates it to E: ``C_E = R_EN C_NED R_ENᵀ``. ECEF
output gives ``sdx sdy sdz sdxy sdyz sdzx`` directly in E.

Output: stream ``<name>`` (kind ``gnss_position``: ``p_ES_E``, ``n_sats``, ``cov``, ``quality``
= RTKLIB Q: 1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP), ``<name>_velocity``
(``gnss_velocity``) when velocities are present, and ``<name>_status`` (kind ``generic``:
``age`` [s], ``ratio`` [1]). Time ``t`` = GPST seconds since the start of GPS week
``params['gps_week']`` (the first epoch's week; continues past 604800 over a rollover). UTC
files are converted to GPST with the leap-second table (or ``leap_seconds=``).
"""

from __future__ import annotations

import datetime as _dt
import re
from pathlib import Path
from typing import Any

import numpy as np

from navlab.data import DatasetError, Stream
from navlab.io.checks import check_field
from navlab.io.errors import ParseError, at_line
from navlab.io.geodetic import R_EN_from_lat_lon, cov_N2E, lat_lon_height2p_EB_E, vec_N2E
from navlab.io.gpstime import WEEK_SECONDS, date2week_day, leap_seconds
from navlab.io.result import ImportResult
from navlab.io.source import log, read_source_text
from navlab.io.table import _diagnose
from navlab.nvector import n_E2R_EN, p_EB_E2n_EB_E
from navlab.preproc.timecheck import check_time
from navlab.units import DEG

__all__ = ["Q_FLAGS", "read_pos", "signed_square"]

Q_FLAGS = {1: "fix", 2: "float", 3: "sbas", 4: "dgps", 5: "single", 6: "ppp"}
_TIME_LABELS = ("GPST", "UTC", "JST")
_LLH = ("latitude", "longitude", "height")
_XYZ = ("x-ecef", "y-ecef", "z-ecef")
_RE_DATE = re.compile(r"^(\d{4})/(\d{1,2})/(\d{1,2})$")
_RE_TIME = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2}(?:\.\d*)?)$")


def signed_square(s: np.ndarray) -> np.ndarray:
    """Inverse of RTKLIB's ``sqvar``: ``c = sign(s)·s²``."""
    s = np.asarray(s, dtype=float)
    return np.sign(s) * s * s


def _cov(d: np.ndarray, o: np.ndarray) -> np.ndarray:
    """(N,3,3) covariance from σ (N,3) of axes 1,2,3 and signed-sqrt (N,3) off-diagonals
    (1-2, 2-3, 3-1)."""
    n = d.shape[0]
    C = np.zeros((n, 3, 3))
    for i in range(3):
        C[:, i, i] = d[:, i] ** 2
    c = signed_square(o)
    C[:, 0, 1] = C[:, 1, 0] = c[:, 0]
    C[:, 1, 2] = C[:, 2, 1] = c[:, 1]
    C[:, 2, 0] = C[:, 0, 2] = c[:, 2]
    return C


#: the columns RTKLIB writes (outsolheads), by position type: position, σ (signed-sqrt
#: covariance), velocity, velocity σ; plus the common Q ns age ratio
_GROUPS = {
    "geodetic": {"position": _LLH, "σ": ("sdn", "sde", "sdu", "sdne", "sdeu", "sdun"),
                 "velocity": ("vn", "ve", "vu"),
                 "velocity σ": ("sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun")},
    "ecef": {"position": _XYZ, "σ": ("sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx"),
             "velocity": ("vx", "vy", "vz"),
             "velocity σ": ("sdvx", "sdvy", "sdvz", "sdvxy", "sdvyz", "sdvzx")},
}
_COMMON = ("q", "ns", "age", "ratio")
_NTIME = 2  # a time takes two fields: 'yyyy/mm/dd hh:mm:ss' or 'week seconds'


def _header(lines: list[str], path: Path) -> tuple[str, list[str], int]:
    """(time label, column names without units, 1-based line of the names line)."""
    for i in range(len(lines) - 1, -1, -1):
        tok = lines[i].lstrip("%").split()
        if tok and tok[0] in _TIME_LABELS and len(tok) > 3:
            names = [re.sub(r"\(.*\)$", "", x).lower() for x in tok[1:]]
            return tok[0], names, i + 1
    raise ParseError("no column header ('%  GPST  latitude(deg) …' or '%  GPST  x-ecef(m) …')"
                     " in the '%' header lines", file=path, line=1)


def _check_header(names: list[str], path: Path, line: int) -> str:
    """The position type of a header (``geodetic``/``ecef``) after checking that it names
    RTKLIB's columns: no unknown or repeated name, no half group (a σ set without all six
    elements cannot form the covariance), Q present."""

    def err(msg: str, j: int | None = None) -> ParseError:
        return ParseError(msg, file=path, line=line,
                          column=None if j is None else f"{j + _NTIME + 1} ({names[j]})")

    for j, n in enumerate(names):
        if names.index(n) != j:
            raise err(f"column {n!r} is named twice in the header", j)
    types = [k for k, g in _GROUPS.items() if any(x in names for x in g["position"])]
    if len(types) != 1:
        raise err("the header names " + ("both geodetic and ECEF position columns" if types
                  else f"no position columns {_LLH} or {_XYZ} (got {', '.join(names)}); ENU "
                  "baseline output is not supported"))
    g = _GROUPS[types[0]]
    known = set(_COMMON).union(*g.values())
    for j, n in enumerate(names):
        if n not in known:
            raise err(f"unknown column {n!r} for an RTKLIB {types[0]} .pos file (its columns: "
                      f"{', '.join(c for grp in g.values() for c in grp)}, "
                      f"{', '.join(_COMMON)}); a renamed or foreign header?", j)
    for what, cols in g.items():
        have = [c for c in cols if c in names]
        if have and len(have) != len(cols):
            missing = [c for c in cols if c not in names]
            raise err(f"incomplete {what} columns: {', '.join(have)} without "
                      f"{', '.join(missing)}")
    if "q" not in names:
        raise err("no Q (quality) column in the header")
    if g["velocity σ"][0] in names and g["velocity"][0] not in names:
        raise err("velocity σ columns without velocity columns")
    return types[0]


def read_pos(path: str | Path, *, name: str = "gnss", time_policy: str | tuple[str, ...]
             = "error", gap_factor: float = 5.0, leap_seconds_utc: int | None = None
             ) -> ImportResult:
    """Read an RTKLIB ``.pos`` file (see the module doc); errors name file, line and column."""
    path = Path(path)
    src = read_source_text(path)
    raw = src.lines
    head = [ln for ln in raw if ln.startswith("%")]
    label, names, names_line = _header(raw[: len(head) + 1] if head else raw, path)
    if label == "JST":
        raise ParseError("JST time is not supported (write GPST or UTC)", file=path,
                         line=names_line)
    if any(n.startswith("latitude(d'") or n == "latitude(d" for n in names):
        raise ParseError("degree-minute-second latitudes are not supported; output decimal "
                         "degrees (RTKLIB option -d off)", file=path, line=names_line)
    geo = _check_header(names, path, names_line) == "geodetic"
    data, nums = [], []
    for i, ln in enumerate(raw):
        s = ln.strip()
        if s and not s.startswith("%"):
            data.append(s)
            nums.append(i + 1)
    if not data:
        raise ParseError("no solution lines", file=path, line=len(raw) + 1)
    week, sow, rest = _times(data, nums, path, label, leap_seconds_utc)
    ncol = len(names)
    try:
        values = np.loadtxt(rest, dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        _diagnose(path, rest, nums, None, names, col_offset=2)
    if values.shape[1] != ncol:
        raise ParseError(f"{values.shape[1]} value columns after the time but the header "
                         f"names {ncol}", file=path, line=nums[0])
    lines = np.asarray(nums, dtype=np.int64)
    w0 = int(week[0])
    t_all = sow + (week - w0) * WEEK_SECONDS
    keep, rep = check_time(t_all, policy=time_policy, gap_factor=gap_factor, values=values,
                           lines=lines, source=path, stream=name)
    v = values[keep]
    t = t_all[keep]
    kept_lines = lines[keep]
    col = {n: j for j, n in enumerate(names)}
    repairs = list(src.repairs)

    def where(k: str) -> str:
        return f"{col[k] + _NTIME + 1} ({k})"

    def line_of(r: int) -> int:
        return int(kept_lines[r])

    def c(*keys: str, check: str | None = None, unit: str = "m") -> np.ndarray:
        a = v[:, [col[k] for k in keys]]
        bad = ~np.isfinite(a)
        if bad.any():
            r, j = np.argwhere(bad)[0]
            raise ParseError(f"value {a[r, j]} is not a finite number", file=path,
                             line=line_of(r), column=where(keys[j]))
        if check is not None:
            si = a * DEG if unit == "deg" else a
            check_field(check, si, unit=unit, path=path, line=line_of,
                        column=lambda j: where(keys[j]))
        return a

    def counts(k: str, hi: int, what: str) -> np.ndarray:
        a = c(k)[:, 0]
        bad = (a != np.round(a)) | (a < 0) | (a > hi)
        if bad.any():
            r = int(np.argmax(bad))
            raise ParseError(f"{what} {a[r]:g} is not an integer in [0, {hi}]", file=path,
                             line=line_of(r), column=where(k))
        return a.astype(np.int64)

    q = counts("q", 6, "Q (RTKLIB quality: 1 fix … 6 ppp)")
    params: dict[str, Any] = {"source": str(path), "format": "rtklib_pos", "gps_week": w0,
                              "time_system": "GPST" if label == "GPST" else
                              f"GPST (converted from {label})",
                              "quality_convention": "RTKLIB Q: 1 fix, 2 float, 3 sbas, "
                                                    "4 dgps, 5 single, 6 ppp"}
    if rep.actions:
        params["time_repair"] = list(rep.actions)
    if geo:
        lat = c("latitude", check="lat", unit="deg")[:, 0] * DEG
        lon = c("longitude", check="lon", unit="deg")[:, 0] * DEG
        p_EB_E = lat_lon_height2p_EB_E(lat, lon, c("height", check="height")[:, 0])
        R_EN = R_EN_from_lat_lon(lat, lon)
    else:
        p_EB_E = c(*_XYZ, check="p_ES_E")
        R_EN = n_E2R_EN(p_EB_E2n_EB_E(p_EB_E)[0])
    fields: dict[str, np.ndarray] = {"p_ES_E": p_EB_E}
    if "ns" in col:
        fields["n_sats"] = counts("ns", 1000, "ns (number of satellites)")
    cov = None
    if geo and "sdn" in col:
        C_ENU = _cov(c("sde", "sdn", "sdu", check="sigma_p_ES_N"), c("sdne", "sdun", "sdeu"))
        _check_psd(C_ENU, ("sdn", "sde", "sdu", "sdne", "sdeu", "sdun"), path, line_of, where)
        cov = cov_N2E(R_EN, _enu2ned_cov(C_ENU))
    elif not geo and "sdx" in col:
        cov = _cov(c("sdx", "sdy", "sdz", check="sigma_p_ES_E"), c("sdxy", "sdyz", "sdzx"))
        _check_psd(cov, ("sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx"), path, line_of, where)
    vel = _velocity(c, v, col, geo, R_EN, q, path, kept_lines, repairs)
    st = {k: c(k, check="age" if k == "age" else "ratio", unit="s" if k == "age" else "1")[:, 0]
          for k in ("age", "ratio") if k in col}
    if repairs:
        params["import_repairs"] = repairs
    streams: dict[str, Stream] = {}

    def add(s_name: str, kind: str, *a: Any, **kw: Any) -> None:
        try:
            streams[s_name] = Stream(s_name, kind, *a, params=dict(params), **kw)
        except DatasetError as e:
            raise at_line(e, path, kept_lines) from None

    add(name, "gnss_position", t, fields, cov=cov, quality=q)
    if vel is not None:
        vf = {"v_ES_E": vel[0], **({"n_sats": fields["n_sats"]} if "n_sats" in fields else {})}
        add(f"{name}_velocity", "gnss_velocity", t, vf, cov=vel[1], quality=vel[2])
    if st:
        add(f"{name}_status", "generic", t, st, units={k: "s" if k == "age" else "1" for k in st})
    return ImportResult(path, streams, rep, kept_lines, repairs)


def _velocity(c: Any, v: np.ndarray, col: dict[str, int], geo: bool, R_EN: np.ndarray,
              q: np.ndarray, path: Path, lines: np.ndarray, repairs: list[str]
              ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray] | None:
    """``(v_ES_E, cov or None, quality)`` of the velocity columns, or None without them.

    RTKLIB writes velocity σ 0 where it did not estimate a velocity (no dynamics model): such
    epochs keep their row with quality 0 (unusable) — a logged repair; any other σ ≤ 0 is an
    error."""
    vel = ("vn", "ve", "vu") if geo else ("vx", "vy", "vz")
    if vel[0] not in col:
        return None
    v_E = (vec_N2E(R_EN, _enu2ned(c("ve", "vn", "vu", check="v_ES_N", unit="m/s"))) if geo
           else c(*vel, check="v_ES_E", unit="m/s"))
    sd = ("sdve", "sdvn", "sdvu") if geo else ("sdvx", "sdvy", "sdvz")
    off = ("sdvne", "sdvun", "sdveu") if geo else ("sdvxy", "sdvyz", "sdvzx")
    quality = q.copy()
    if sd[0] not in col:
        return v_E, None, quality
    d, o = c(*sd), c(*off)
    none = (d == 0).all(axis=1) & (o == 0).all(axis=1)
    if none.any():
        quality[none] = 0
        msg = (f"{int(none.sum())} epoch(s) with velocity σ 0 (not estimated by RTKLIB) get "
               f"velocity quality 0, first at line {int(lines[int(np.argmax(none))])}")
        repairs.append(msg)
        log.warning("%s: %s", path, msg)
        d = np.where(none[:, None], 1.0, d)  # a placeholder, never used (quality 0)
    check_field("sigma_v_ES_N", d, unit="m/s", path=path, line=lambda r: int(lines[r]),
                column=lambda j: f"{col[sd[j]] + _NTIME + 1} ({sd[j]})")
    C = _cov(d, o)
    keys = (*sd, *off)
    _check_psd(C, keys, path, lambda r: int(lines[r]),
               lambda k: f"{col[k] + _NTIME + 1} ({k})")
    return v_E, cov_N2E(R_EN, _enu2ned_cov(C)) if geo else C, quality


def _check_psd(C: np.ndarray, keys: tuple[str, ...], path: Path, line_of: Any,
               where: Any) -> None:
    """A covariance that is not positive semi-definite names its line and σ columns."""
    tol = 1e-9 * np.maximum(np.trace(C, axis1=1, axis2=2), 1e-300)
    bad = np.linalg.eigvalsh(C)[:, 0] < -tol
    if bad.any():
        r = int(np.argmax(bad))
        raise ParseError(f"the covariance from {', '.join(keys)} is not positive semi-definite "
                         "(an off-diagonal element is too large for its σ; RTKLIB writes them "
                         "as sign(c)·√|c|)", file=path, line=line_of(r),
                         column=", ".join(where(k) for k in keys[3:]))


_P = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # x_NED = _P x_ENU


def _enu2ned(x: np.ndarray) -> np.ndarray:
    return x @ _P.T


def _enu2ned_cov(C: np.ndarray) -> np.ndarray:
    return _P @ C @ _P.T


def _times(data: list[str], nums: list[int], path: Path, label: str,
           leap: int | None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """GPS week (N,), seconds of week (N,) and the remaining text of each line."""
    n = len(data)
    week = np.empty(n)
    sow = np.empty(n)
    rest: list[str] = []
    for i, (s, ln) in enumerate(zip(data, nums, strict=True)):
        parts = s.split(None, 2)
        if len(parts) < 3:
            raise ParseError(f"has {len(parts)} fields; expected a time and the solution",
                             file=path, line=ln)
        a, b, r = parts
        m = _RE_DATE.match(a)
        if m:
            mt = _RE_TIME.match(b)
            if not mt:
                raise ParseError(f"time {b!r} is not hh:mm:ss.sss", file=path, line=ln,
                                 column="2 (time)")
            y, mo, d = (int(x) for x in m.groups())
            try:
                w, dow = date2week_day(y, mo, d)
            except ValueError as e:
                raise ParseError(f"date {a!r}: {e}", file=path, line=ln,
                                 column="1 (date)") from None
            hh, mm, ss = int(mt.group(1)), int(mt.group(2)), float(mt.group(3))
            max_s = 61.0 if label == "UTC" else 60.0  # UTC may show a leap second 60.x
            if hh > 23 or mm > 59 or ss >= max_s:
                raise ParseError(f"time {b!r} is not a time of day (hh ≤ 23, mm ≤ 59, "
                                 f"ss < {max_s:g})", file=path, line=ln, column="2 (time)")
            sec = hh * 3600.0 + mm * 60.0 + ss
            if label == "UTC":
                sec += leap if leap is not None else leap_seconds(_dt.date(y, mo, d))
            week[i], sow[i] = w, dow * 86400.0 + sec
        else:
            try:
                week[i], sow[i] = int(a), float(b)
            except ValueError:
                raise ParseError(f"time {a!r} {b!r} is neither 'yyyy/mm/dd hh:mm:ss' nor "
                                 "'week seconds'", file=path, line=ln, column="1") from None
            if not 0 <= week[i] <= 9999:
                raise ParseError(f"GPS week {a} is not in [0, 9999]", file=path, line=ln,
                                 column="1 (week)")
            if not 0 <= sow[i] < WEEK_SECONDS:
                raise ParseError(f"seconds of week {b} are not in [0, 604800)", file=path,
                                 line=ln, column="2 (seconds of week)")
            if label == "UTC":
                sow[i] += leap if leap is not None else 18
        rest.append(r)
    return week, sow, rest
