"""Generic delimited-text importer driven by a :class:`~navlab.io.columns.TextFormat`.

Produces :class:`navlab.data.Stream` objects in SI with the kinds of :mod:`navlab.sensors`: the
file's source fields (SI, :class:`ImportSource`) go to the kind's ``import_stream`` conversion
(e.g. IMU rates → increments, :mod:`navlab.sensors.imu`; geodetic GNSS → ECEF,
:mod:`navlab.sensors.gnss_position`), or, for a kind without one, to the generic conversion:
the kind's fields as given, σ from ``sigma_<measurement field>`` columns, ``quality``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navlab import sensors
from navlab.data import Stream
from navlab.io.checks import MAX_ABS_TIME, check_field
from navlab.io.columns import TextFormat, load_format, si_unit, source_fields
from navlab.io.errors import ParseError
from navlab.io.result import ImportResult
from navlab.io.table import Table, read_table
from navlab.preproc.timecheck import check_time
from navlab.units import to_si

__all__ = ["WEEK_SECONDS", "ImportSource", "default_import", "read_text"]

WEEK_SECONDS = 604800.0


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
        """Field ``name`` in SI, (n,) or (n,3), for the table rows ``rows``; every value
        checked against its plausible range (:mod:`navlab.io.checks`)."""
        fm = self.fmt.fields[name]
        unit = fm.unit or si_unit(name)
        if fm.value is not None:  # a constant (validated with the format)
            width = source_fields(self.fmt.kind)[name]
            v = np.broadcast_to(np.asarray(fm.value, dtype=float), (width,))
            a = np.tile(v if unit in ("1", "degC") else to_si(v, unit), (rows.size, 1))
            return a[:, 0] if width == 1 else a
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
        if unit not in ("1", "degC"):
            a = to_si(a, unit)
        self.check(name, a, rows, idx, unit)
        return a[:, 0] if len(idx) == 1 else a

    def check(self, name: str, a_si: np.ndarray, rows: np.ndarray, idx: list[int],
              unit: str, limit: str | None = None, hint: str = "") -> None:
        """Plausible-range check of field ``name`` (against the range of ``limit``, default
        the field's own) naming file, line and column."""
        vec = len(idx) > 1
        check_field(limit or name, a_si, unit=unit, path=self.path,
                    line=lambda r: int(self.table.lines[rows[r]]),
                    column=lambda c: self.label(idx[c], f"{name}[{c}]" if vec else name),
                    overrides=self.fmt.limit_overrides, hint=hint)

    def columns_of(self, name: str) -> list[int]:
        """0-based table columns of field ``name`` (resolved names)."""
        fm = self.fmt.fields[name]
        return [self.index(c, name) for c in fm.columns or []]

    def get_int(self, name: str, rows: np.ndarray) -> np.ndarray:
        a = self.get(name, rows)
        frac = a != np.round(a)
        if frac.any():
            r = int(np.argmax(frac))
            j = self.columns_of(name)[0]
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
    big = np.abs(t) > MAX_ABS_TIME
    if big.any():
        r = int(np.argmax(big))
        raise ParseError(f"time {tb.values[r, j]:.6g} {fmt.time.unit} = {t[r]:.6g} s is not a "
                         f"time of any clock (|t| ≤ {MAX_ABS_TIME:g} s); is time.unit right?",
                         file=tb.path, line=int(tb.lines[r]), column=cols.label(j, "t"))
    if fmt.time.week_column is not None:
        jw = cols.index(fmt.time.week_column, "GPS week")
        week = tb.values[:, jw]
        wrong = ~np.isfinite(week) | (week != np.round(week)) | (week < 0) | (week > 9999)
        if wrong.any():
            r = int(np.argmax(wrong))
            raise ParseError(f"GPS week {week[r]:g} is not an integer in [0, 9999]",
                             file=tb.path, line=int(tb.lines[r]), column=cols.label(jw, "week"))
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
    if tb.repairs:
        p["import_repairs"] = list(tb.repairs)
    mount: dict[str, Any] = {}
    if fmt.R_BS is not None:
        mount["R_BS"] = np.asarray(fmt.R_BS, dtype=float)
    if fmt.p_BS_B is not None:
        mount["p_BS_B"] = np.asarray(fmt.p_BS_B, dtype=float)
    src = ImportSource(name, fmt.kind, t, p, mount, fmt, cols, keep)
    kind = sensors.get(fmt.kind)
    try:
        streams = (kind.import_stream or default_import)(src)
        if fmt.kind == "imu" and "dtheta" in fmt.fields:  # increments: plausible as rates
            s_imu = streams[name]
            dt = s_imu.fields["dt"][:, None]
            for inc, rate, unit in (("dtheta", "omega_IS_S", "deg/s"), ("dv", "f_IS_S", "g")):
                cols.check(inc, s_imu.fields[inc] / dt, keep, cols.columns_of(inc), unit,
                           limit=rate, hint=f" ({inc} / dt checked as {rate})")
    except ParseError:
        raise
    except ValueError as e:  # DatasetError from Stream validation: add the file
        if hasattr(e, "with_context"):
            raise e.with_context(file=path) from None
        raise
    return ImportResult(path, streams, rep, tb.lines[keep], list(tb.repairs))


@dataclass
class ImportSource:
    """The rows of one text file as source fields, what a kind's ``import_stream`` reads.

    ``name``, ``kind``: of the stream to make; ``t`` (N,) [s] the kept rows' times; ``params``
    the stream parameters so far (``source``, ``format``, time repairs, …); ``mount``:
    ``R_BS``/``p_BS_B`` from the format, if given; ``fmt`` the :class:`TextFormat`.
    """

    name: str
    kind: str
    t: np.ndarray
    params: dict[str, Any]
    mount: dict[str, Any]
    fmt: TextFormat
    _cols: _Cols
    _keep: np.ndarray

    @property
    def lines(self) -> np.ndarray:
        """File line numbers of the rows."""
        return self._cols.table.lines[self._keep]

    def has(self, field: str) -> bool:
        """Whether the format maps the source field ``field``."""
        return field in self.fmt.fields

    def get(self, field: str) -> np.ndarray:
        """Source field ``field`` in SI, (N,) or (N, k); NaN only if listed in ``nan_fields``."""
        return self._cols.get(field, self._keep, nan_ok=field in self.fmt.nan_fields)

    def get_int(self, field: str) -> np.ndarray:
        """An integer source field (N,) (a fraction is an error naming line and column)."""
        return self._cols.get_int(field, self._keep)

    def quality(self) -> np.ndarray | None:
        """The ``quality`` column, if mapped."""
        return self.get_int("quality") if self.has("quality") else None

    def stream(self, fields: dict[str, np.ndarray], *, name: str | None = None,
               kind: str | None = None, t: np.ndarray | None = None, sigma: Any = None,
               cov: Any = None, quality: Any = ..., params: dict[str, Any] | None = None
               ) -> Stream:
        """A stream of these rows (``name``/``kind``/``t`` default to the source's, quality to
        the ``quality`` column, params to a copy of the source's)."""
        return Stream(name or self.name, kind or self.kind, self.t if t is None else t, fields,
                      sigma=sigma, cov=cov,
                      quality=self.quality() if quality is ... else quality,
                      params=dict(self.params) if params is None else params, **self.mount)


def default_import(src: ImportSource) -> dict[str, Stream]:
    """The conversion of a kind without its own: the kind's value fields as mapped; σ from the
    ``sigma_<field>`` columns of its measurement fields (all of them, concatenated), if mapped;
    the ``quality`` column."""
    spec = sensors.get(src.kind).stream
    fields = {k: src.get(k) for k in spec.specs if src.has(k)}
    sig_names = [f"sigma_{m}" for m in spec.measurement]
    sigma = None
    if spec.measurement and all(src.has(k) for k in sig_names):
        sigma = np.column_stack([src.get(k) for k in sig_names])
    return {src.name: src.stream(fields, sigma=sigma, params=src.params)}
