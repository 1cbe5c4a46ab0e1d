"""Generic delimited-text importer driven by a :class:`~navlab.io.columns.TextFormat`.

Produces :class:`navlab.data.Stream` objects in SI with the kinds of :mod:`navlab.data.kinds`.

IMU rates → increments (``TextFormat.imu_rule``), with ``dt_k = t_k − t_{k−1}``:

- ``"rectangular"``: ``dθ_k = ω_k·dt_k``, ``dv_k = f_k·dt_k`` — the sample at ``t_k`` stands for
  the mean rate over ``(t_{k−1}, t_k]`` (what an IMU with an internal averaging filter outputs);
- ``"trapezoid"``: ``dθ_k = (ω_{k−1} + ω_k)/2·dt_k`` — the samples are instantaneous rates.

Either way the first row only opens the first interval: the stream starts at row 2 and the
first row's time is kept in ``params['t_start']`` (nothing else is lost: its rate is used by
the trapezoid and reported in ``params['first_sample']``). With a ``dt`` column the increments are
``rate_k·dt_k`` for every row (rectangular only).

IMU increments without a ``dt`` column: ``dt_k = t_k − t_{k−1}`` and ``dt_0 = t_1 − t_0``
(recorded as ``params['dt0_assumed'] = True``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from navlab.data import Stream
from navlab.io.columns import TextFormat, load_format, si_unit
from navlab.io.errors import ParseError
from navlab.io.geodetic import R_EN_from_lat_lon, cov_N2E, lat_lon_height2p_EB_E, vec_N2E
from navlab.io.result import ImportResult
from navlab.io.table import Table, read_table
from navlab.preproc.timecheck import check_time
from navlab.units import to_si

__all__ = ["WEEK_SECONDS", "rates2increments", "read_text"]

WEEK_SECONDS = 604800.0


def rates2increments(t: np.ndarray, omega: np.ndarray, f: np.ndarray, rule: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rates (N,3) at times t (N,) → ``(t[1:], dt, dtheta, dv)`` by ``rule`` (see module doc)."""
    dt = np.diff(t)
    if rule == "rectangular":
        w, a = omega[1:], f[1:]
    elif rule == "trapezoid":
        w, a = 0.5 * (omega[1:] + omega[:-1]), 0.5 * (f[1:] + f[:-1])
    else:
        raise ValueError(f"unknown rate rule {rule!r} (rectangular or trapezoid)")
    return t[1:], dt, w * dt[:, None], a * dt[:, None]


class _Cols:
    """Resolves and extracts the columns of a table, naming file/line/column in errors."""

    def __init__(self, table: Table, fmt: TextFormat) -> None:
        self.table, self.fmt = table, fmt
        self.path = table.path

    def index(self, c: int | str, what: str) -> int:
        tb = self.table
        if isinstance(c, str):
            if tb.names is None:
                raise ParseError(f"{what} is given by name {c!r} but the format has no "
                                 "names_row", file=self.path)
            if c not in tb.names:
                raise ParseError(f"no column named {c!r} for {what}; columns: "
                                 f"{', '.join(tb.names)}", file=self.path,
                                 line=self.fmt.names_row + 1)
            return tb.names.index(c)
        if c > tb.ncols:
            raise ParseError(f"missing: {what} is column {c} but the file has only "
                             f"{tb.ncols} columns", file=self.path, line=int(tb.lines[0]),
                             column=c)
        return c - 1

    def label(self, j: int, what: str) -> str:
        nm = self.table.names
        return f"{j + 1} ({what}{', ' + nm[j] if nm else ''})"

    def get(self, name: str, rows: np.ndarray, *, nan_ok: bool = False) -> np.ndarray:
        """Field ``name`` in SI, (n,) or (n,3), for the table rows ``rows``."""
        fm = self.fmt.fields[name]
        idx = [self.index(c, f"{name}[{i}]" if len(fm.columns) > 1 else name)
               for i, c in enumerate(fm.columns)]
        a = self.table.values[rows][:, idx]
        if fm.signs is not None:
            a = a * np.asarray(fm.signs, dtype=float)
        bad = np.isinf(a) if nan_ok else ~np.isfinite(a)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            what = f"{name}[{c}]" if len(idx) > 1 else name
            raise ParseError(f"value {a[r, c]} is not allowed here (a number is required"
                             f"{'' if nan_ok else '; list the field in nan_fields to accept NaN'}"
                             ")", file=self.path, line=int(self.table.lines[rows[r]]),
                             column=self.label(idx[c], what))
        unit = fm.unit or si_unit(name)
        if unit not in ("1", "degC"):
            a = to_si(a, unit)
        return a[:, 0] if len(idx) == 1 else a

    def get_int(self, name: str, rows: np.ndarray) -> np.ndarray:
        a = self.get(name, rows)
        frac = a != np.round(a)
        if frac.any():
            r = int(np.argmax(frac))
            j = self.index(self.fmt.fields[name].columns[0], name)
            raise ParseError(f"{a[r]} is not an integer", file=self.path,
                             line=int(self.table.lines[rows[r]]), column=self.label(j, name))
        return a.astype(np.int64)


def _times(cols: _Cols, fmt: TextFormat) -> tuple[np.ndarray, dict[str, Any]]:
    tb = cols.table
    j = cols.index(fmt.time.column, "time")
    t = to_si(tb.values[:, j], fmt.time.unit)
    extra: dict[str, Any] = {}
    bad = ~np.isfinite(t)
    if bad.any():
        r = int(np.argmax(bad))
        raise ParseError(f"time is {t[r]} (must be a finite number)", file=tb.path,
                         line=int(tb.lines[r]), column=cols.label(j, "t"))
    if fmt.time.week_column is not None:
        jw = cols.index(fmt.time.week_column, "GPS week")
        week = tb.values[:, jw]
        if not np.isfinite(week).all() or (week != np.round(week)).any():
            r = int(np.argmax(~np.isfinite(week) | (week != np.round(week))))
            raise ParseError(f"GPS week {week[r]} is not an integer", file=tb.path,
                             line=int(tb.lines[r]), column=cols.label(jw, "week"))
        w0 = int(week[0])
        t = t + (week - w0) * WEEK_SECONDS
        extra["gps_week"] = w0
    return t, extra


def read_text(
    path: str | Path,
    fmt: TextFormat | dict[str, Any] | str | Path,
    *,
    name: str | None = None,
    time_policy: str | tuple[str, ...] = "error",
    gap_factor: float = 5.0,
    params: dict[str, Any] | None = None,
) -> ImportResult:
    """Read the text log ``path`` described by ``fmt`` (a TextFormat, dict, YAML file or the
    name of a built-in format, see :data:`navlab.io.formats.FORMATS`).

    ``time_policy`` is the repair of :func:`navlab.preproc.timecheck.check_time` (default:
    error on any non-increasing time, naming file, line and column). Returns an
    :class:`ImportResult` with the stream ``name`` (default ``fmt.name``) and, for GNSS files
    with velocity columns, ``<name>_velocity``.
    """
    fmt_id = "custom"
    if isinstance(fmt, str) and not Path(fmt).suffix:
        from navlab.io.formats import get_format

        fmt_id, fmt = fmt, get_format(fmt)
    elif not isinstance(fmt, TextFormat):
        fmt = load_format(fmt)
    path = Path(path)
    name = name or fmt.name
    tb = read_table(path, delimiter=fmt.delimiter, comment=fmt.comment,
                    header_rows=fmt.header_rows, names_row=fmt.names_row)
    cols = _Cols(tb, fmt)
    t_all, extra = _times(cols, fmt)
    keep, rep = check_time(t_all, policy=time_policy, gap_factor=gap_factor, values=tb.values,
                           lines=tb.lines, source=path, stream=name)
    t = t_all[keep]
    p: dict[str, Any] = {"source": str(path), "format": fmt_id, **extra, **fmt.params,
                         **(params or {})}
    if rep.actions:
        p["time_repair"] = list(rep.actions)
    mount: dict[str, Any] = {}
    if fmt.R_BS is not None:
        mount["R_BS"] = np.asarray(fmt.R_BS, dtype=float)
    if fmt.p_BS_B is not None:
        mount["p_BS_B"] = np.asarray(fmt.p_BS_B, dtype=float)
    F = fmt.fields

    def has(k: str) -> bool:
        return k in F

    def get(k: str) -> np.ndarray:
        return cols.get(k, keep, nan_ok=k in fmt.nan_fields)

    def quality() -> np.ndarray | None:
        return cols.get_int("quality", keep) if has("quality") else None

    streams: dict[str, Stream] = {}
    kind = fmt.kind
    try:
        if kind == "imu":
            streams[name] = _imu(t, get, has, fmt, p, mount, name, tb.lines[keep])
        elif kind in ("gnss_position", "gnss_velocity"):
            streams.update(_gnss(t, get, has, cols, keep, p, mount, name, kind, quality()))
        elif kind in ("dvl", "dvl_water"):
            fields = {"v_S": get("v_S")}
            if has("altitude"):
                fields["altitude"] = get("altitude")
            streams[name] = Stream(name, kind, t, fields,
                                   sigma=get("sigma_v_S") if has("sigma_v_S") else None,
                                   quality=quality(), params=p, **mount)
        elif kind == "depth":
            fields = {k: get(k) for k in ("depth", "pressure", "temperature") if has(k)}
            sig = get("sigma_depth")[:, None] if has("sigma_depth") else None
            streams[name] = Stream(name, kind, t, fields, sigma=sig, quality=quality(),
                                   params=p, **mount)
        else:  # compass, gnss_heading
            fields = {k: get(k) for k in ("heading", "baseline_length") if has(k)}
            sig = get("sigma_heading")[:, None] if has("sigma_heading") else None
            streams[name] = Stream(name, kind, t, fields, sigma=sig, quality=quality(),
                                   params=p, **mount)
    except ParseError:
        raise
    except ValueError as e:  # DatasetError from Stream validation: add the file
        if hasattr(e, "with_context"):
            raise e.with_context(file=path) from None
        raise
    return ImportResult(path, streams, rep, tb.lines[keep])


def _imu(t, get, has, fmt: TextFormat, p, mount, name, lines) -> Stream:
    drop_first = False
    if has("omega_IS_S"):
        w, f = get("omega_IS_S"), get("f_IS_S")
        p["imu_input"] = "rates"
        if has("dt"):
            if fmt.imu_rule != "rectangular":
                raise ParseError("a dt column is only supported with imu_rule 'rectangular'",
                                 file=p["source"])
            dt = get("dt")
            dtheta, dv = w * dt[:, None], f * dt[:, None]
            p["rate_rule"] = "rectangular (rate·dt column)"
        else:
            if t.size < 2:
                raise ParseError("at least two IMU rows are needed to form increments",
                                 file=p["source"])
            p["t_start"] = float(t[0])
            p["rate_rule"] = fmt.imu_rule
            p["first_sample"] = {"line": int(lines[0]), "omega_IS_S": w[0], "f_IS_S": f[0]}
            t, dt, dtheta, dv = rates2increments(t, w, f, fmt.imu_rule)
            drop_first = True
    else:
        dtheta, dv = get("dtheta"), get("dv")
        p["imu_input"] = "increments"
        if has("dt"):
            dt = get("dt")
        else:
            if t.size < 2:
                raise ParseError("at least two IMU rows are needed to know dt", file=p["source"])
            dt = np.diff(t, prepend=2 * t[0] - t[1])
            p["dt0_assumed"] = True
    fields = {"dt": dt, "dtheta": dtheta, "dv": dv}
    if has("temperature"):
        temp = get("temperature")
        fields["temperature"] = temp[1:] if drop_first else temp
    return Stream(name, "imu", t, fields, params=p, **mount)


def _gnss(t, get, has, cols: _Cols, keep, p, mount, name, kind, quality):
    out: dict[str, Stream] = {}
    geo = has("lat") and has("lon")
    R_EN = R_EN_from_lat_lon(get("lat"), get("lon")) if geo else None
    extras = {k: (cols.get_int(k, keep) if k == "n_sats" else get(k))
              for k in ("n_sats", "hdop", "pdop") if has(k)}
    if kind == "gnss_position":
        p_EB_E = (lat_lon_height2p_EB_E(get("lat"), get("lon"), get("height")) if geo
                  else get("p_EB_E"))
        sigma = cov = None
        if has("sigma_p_EB_N"):
            if R_EN is None:
                R_EN = _R_EN_from_p(p_EB_E)
            s = get("sigma_p_EB_N")
            cov = cov_N2E(R_EN, np.einsum("ni,ij->nij", s**2, np.eye(3)))
        elif has("sigma_p_EB_E"):
            sigma = get("sigma_p_EB_E")
        out[name] = Stream(name, "gnss_position", t, {"p_EB_E": p_EB_E, **extras},
                           sigma=sigma, cov=cov, quality=quality, params=dict(p), **mount)
        vname = f"{name}_velocity"
    else:
        vname = name
        extras = {k: v for k, v in extras.items() if k == "n_sats"}
    if has("v_EB_N") or has("v_EB_E"):
        if has("v_EB_N"):
            if R_EN is None:
                R_EN = _R_EN_from_p(out[name].fields["p_EB_E"])
            v = vec_N2E(R_EN, get("v_EB_N"))
        else:
            v = get("v_EB_E")
        sigma = cov = None
        if has("sigma_v_EB_N"):
            s = get("sigma_v_EB_N")
            cov = cov_N2E(R_EN, np.einsum("ni,ij->nij", s**2, np.eye(3)))
        elif has("sigma_v_EB_E"):
            sigma = get("sigma_v_EB_E")
        vx = {"n_sats": extras["n_sats"]} if "n_sats" in extras else {}
        out[vname] = Stream(vname, "gnss_velocity", t, {"v_EB_E": v, **vx}, sigma=sigma,
                            cov=cov, quality=quality, params=dict(p), **mount)
    return out


def _R_EN_from_p(p_EB_E: np.ndarray) -> np.ndarray:
    from navlab.nvector import n_E2R_EN, p_EB_E2n_EB_E

    return n_E2R_EN(p_EB_E2n_EB_E(p_EB_E)[0])
