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

Output: stream ``<name>`` (kind ``gnss_position``: ``p_EB_E``, ``n_sats``, ``cov``, ``quality``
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

from navlab.data import Stream
from navlab.io.errors import ParseError
from navlab.io.geodetic import R_EN_from_lat_lon, cov_N2E, lat_lon_height2p_EB_E, vec_N2E
from navlab.io.gpstime import WEEK_SECONDS, date2week_day, leap_seconds
from navlab.io.result import ImportResult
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


def _header(lines: list[str], path: Path) -> tuple[str, list[str], int]:
    """(time label, column names without units, 1-based line of the names line)."""
    for i in range(len(lines) - 1, -1, -1):
        tok = lines[i].lstrip("%").split()
        if tok and tok[0] in _TIME_LABELS and len(tok) > 3:
            names = [re.sub(r"\(.*\)$", "", x).lower() for x in tok[1:]]
            return tok[0], names, i + 1
    raise ParseError("no column header ('%  GPST  latitude(deg) …' or '%  GPST  x-ecef(m) …')"
                     " in the '%' header lines", file=path, line=1)


def read_pos(path: str | Path, *, name: str = "gnss", time_policy: str | tuple[str, ...]
             = "error", gap_factor: float = 5.0, leap_seconds_utc: int | None = None
             ) -> ImportResult:
    """Read an RTKLIB ``.pos`` file (see the module doc); errors name file, line and column."""
    path = Path(path)
    try:
        raw = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise ParseError("no such file", file=path) from None
    head = [ln for ln in raw if ln.startswith("%")]
    label, names, names_line = _header(raw[: len(head) + 1] if head else raw, path)
    if label == "JST":
        raise ParseError("JST time is not supported (write GPST or UTC)", file=path,
                         line=names_line)
    if any(n.startswith("latitude(d'") or n == "latitude(d" for n in names):
        raise ParseError("degree-minute-second latitudes are not supported; output decimal "
                         "degrees (RTKLIB option -d off)", file=path, line=names_line)
    geo = all(x in names for x in _LLH)
    ecef = all(x in names for x in _XYZ)
    if not (geo or ecef):
        raise ParseError(f"no position columns {_LLH} or {_XYZ} in the header (got "
                         f"{', '.join(names)}); ENU baseline output is not supported",
                         file=path, line=names_line)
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
    col = {n: j for j, n in enumerate(names)}
    ntime = 2

    def c(*keys: str) -> np.ndarray:
        missing = [k for k in keys if k not in col]
        if missing:
            raise ParseError(f"missing column(s) {', '.join(missing)} in the header",
                             file=path, line=names_line)
        a = v[:, [col[k] for k in keys]]
        bad = ~np.isfinite(a)
        if bad.any():
            r, j = np.argwhere(bad)[0]
            raise ParseError(f"value {a[r, j]} is not a finite number", file=path,
                             line=int(lines[keep[r]]),
                             column=f"{col[keys[j]] + ntime + 1} ({keys[j]})")
        return a

    q = c("q")[:, 0]
    params: dict[str, Any] = {"source": str(path), "format": "rtklib_pos", "gps_week": w0,
                              "time_system": "GPST" if label == "GPST" else
                              f"GPST (converted from {label})",
                              "quality_convention": "RTKLIB Q: 1 fix, 2 float, 3 sbas, "
                                                    "4 dgps, 5 single, 6 ppp"}
    if rep.actions:
        params["time_repair"] = list(rep.actions)
    if geo:
        lat, lon = c("latitude")[:, 0] * DEG, c("longitude")[:, 0] * DEG
        p_EB_E = lat_lon_height2p_EB_E(lat, lon, c("height")[:, 0])
        R_EN = R_EN_from_lat_lon(lat, lon)
    else:
        p_EB_E = c(*_XYZ)
        R_EN = n_E2R_EN(p_EB_E2n_EB_E(p_EB_E)[0])
    fields: dict[str, np.ndarray] = {"p_EB_E": p_EB_E}
    if "ns" in col:
        fields["n_sats"] = c("ns")[:, 0].astype(np.int64)
    cov = None
    if geo and all(k in col for k in ("sdn", "sde", "sdu", "sdne", "sdeu", "sdun")):
        C_ENU = _cov(c("sde", "sdn", "sdu"), c("sdne", "sdun", "sdeu"))
        cov = cov_N2E(R_EN, _enu2ned_cov(C_ENU))
    elif ecef and all(k in col for k in ("sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx")):
        cov = _cov(c("sdx", "sdy", "sdz"), c("sdxy", "sdyz", "sdzx"))
    out = {name: Stream(name, "gnss_position", t, fields, cov=cov,
                        quality=q.astype(np.int64), params=dict(params))}
    vel = ("vn", "ve", "vu") if geo else ("vx", "vy", "vz")
    if all(k in col for k in vel):
        if geo:
            v_enu = c("ve", "vn", "vu")
            v_E = vec_N2E(R_EN, _enu2ned(v_enu))
            vcov = None
            if all(k in col for k in ("sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun")):
                Cv = _cov(c("sdve", "sdvn", "sdvu"), c("sdvne", "sdvun", "sdveu"))
                vcov = cov_N2E(R_EN, _enu2ned_cov(Cv))
        else:
            v_E = c(*vel)
            vcov = None
            if all(k in col for k in ("sdvx", "sdvy", "sdvz", "sdvxy", "sdvyz", "sdvzx")):
                vcov = _cov(c("sdvx", "sdvy", "sdvz"), c("sdvxy", "sdvyz", "sdvzx"))
        vf = {"v_EB_E": v_E}
        if "n_sats" in fields:
            vf["n_sats"] = fields["n_sats"]
        out[f"{name}_velocity"] = Stream(f"{name}_velocity", "gnss_velocity", t, vf, cov=vcov,
                                         quality=q.astype(np.int64), params=dict(params))
    st = {k: c(k)[:, 0] for k in ("age", "ratio") if k in col}
    if st:
        out[f"{name}_status"] = Stream(f"{name}_status", "generic", t, st,
                                       units={"age": "s", "ratio": "1"} if "age" in st else
                                       {"ratio": "1"}, params=dict(params))
    return ImportResult(path, out, rep, lines[keep])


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
                raise ParseError(str(e), file=path, line=ln, column="1 (date)") from None
            sec = int(mt.group(1)) * 3600.0 + int(mt.group(2)) * 60.0 + float(mt.group(3))
            if label == "UTC":
                sec += leap if leap is not None else leap_seconds(_dt.date(y, mo, d))
            week[i], sow[i] = w, dow * 86400.0 + sec
        else:
            try:
                week[i], sow[i] = int(a), float(b)
            except ValueError:
                raise ParseError(f"time {a!r} {b!r} is neither 'yyyy/mm/dd hh:mm:ss' nor "
                                 "'week seconds'", file=path, line=ln, column="1") from None
            if label == "UTC":
                sow[i] += leap if leap is not None else 18
        rest.append(r)
    return week, sow, rest
