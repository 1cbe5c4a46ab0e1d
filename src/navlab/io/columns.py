"""The column map of the generic text importer (a pydantic model, loadable from YAML/JSON).

A :class:`TextFormat` says how to split the file (delimiter, comment character, header rows),
which column is the time and in which unit, and for each *source field* the column(s), unit and
sign flips. Column numbers are **1-based** (as ``cut``/``awk`` and the error messages count);
a column can also be given by its header name when ``names_row`` is set. Vector fields take
three columns in navlab axis order x, y, z — that order *is* the axis mapping — and ``signs``
flips axes, e.g. ``columns: [5, 4, 6], signs: [1, 1, -1]`` for a y-x-(−z) logger.

Source fields per kind are the kind's ``import_fields`` (:mod:`navlab.sensors`, one module per
sensor kind; units default to SI; give the file's unit, conversion is done by
:mod:`navlab.units`); ``docs/importers.md`` lists them. A kind without import fields cannot be
read from text.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

from navlab.data.fields import default_unit_frame
from navlab.io.checks import find_problem, parse_limit
from navlab.io.errors import ParseError
from navlab.io.source import read_source_text
from navlab.units import dimension, to_si
from navlab.yamlfile import DuplicateKeyError, load_yaml

__all__ = ["FieldMap", "TextFormat", "TimeMap", "load_format", "source_fields"]

_UNITLESS = {"quality", "n_sats", "hdop", "pdop"}


def source_fields(kind: str) -> dict[str, int]:
    """The text importer's source fields of ``kind``: name → number of columns (``ValueError``
    for a kind that has none)."""
    from navlab import sensors

    try:
        fields = dict(sensors.get(kind).import_fields)
    except KeyError as e:
        raise ValueError(str(e.args[0])) from None
    if not fields:
        readable = sorted(k for k, s in sensors.kinds().items() if s.import_fields)
        raise ValueError(f"kind {kind!r} has no text-importer source fields; kinds that have: "
                         f"{', '.join(readable)}")
    return fields


def si_unit(name: str) -> str:
    """SI unit of a source field (``"1"`` for counts and flags, ``"degC"`` for temperature)."""
    if name in _UNITLESS:
        return "1"
    d = default_unit_frame(name)
    if d is None:  # pragma: no cover - every source field name has a default
        raise KeyError(name)
    return d[0]


Column = int | str


class FieldMap(BaseModel):
    """One source field: its column(s) (1-based numbers or header names), unit and signs — or,
    for a quantity the file does not hold (typically a σ), a constant ``value`` (a number, or
    one per component; a single number is used for every component)."""

    model_config = ConfigDict(extra="forbid")
    columns: list[Column] | None = Field(None, min_length=1)
    value: float | list[float] | None = None
    unit: str | None = None
    signs: list[Literal[1, -1]] | None = None

    @field_validator("columns", mode="before")
    @classmethod
    def _one(cls, v: Any) -> Any:
        return [v] if isinstance(v, int | str) else v

    @field_validator("columns")
    @classmethod
    def _positive(cls, v: list[Column] | None) -> list[Column] | None:
        for c in v or []:
            if isinstance(c, int) and c < 1:
                raise ValueError(f"column numbers are 1-based, got {c}")
        return v

    @model_validator(mode="after")
    def _signs(self) -> FieldMap:
        if (self.columns is None) == (self.value is None):
            raise ValueError("give either columns or a constant value")
        if self.signs is not None:
            if self.columns is None:
                raise ValueError("signs only with columns")
            if len(self.signs) != len(self.columns):
                raise ValueError(f"{len(self.signs)} signs for {len(self.columns)} columns")
        return self

    @property
    def size(self) -> int:
        """Number of columns (or of constant values; 0 for a single constant for all)."""
        if self.columns is not None:
            return len(self.columns)
        return len(self.value) if isinstance(self.value, list) else 0


class TimeMap(BaseModel):
    """The time column and its unit; optional GPS week column.

    With ``week_column`` the time is ``(week − first week)·604800 s + seconds of week``
    (continuous over a week rollover; the first week goes to ``params['gps_week']``).
    """

    model_config = ConfigDict(extra="forbid")
    column: Column
    unit: str = "s"
    week_column: Column | None = None

    @field_validator("unit")
    @classmethod
    def _time_unit(cls, v: str) -> str:
        if dimension(v) != "time":
            raise ValueError(f"time unit {v!r} is not a unit of time")
        return v


class TextFormat(BaseModel):
    """A delimited text log format: how to split it and which column holds what.

    ``delimiter`` ``None`` or ``"whitespace"`` splits on any run of blanks. ``header_rows``
    lines are skipped at the top (``names_row``, 0-based within them, gives column names);
    blank lines and lines starting with ``comment`` are skipped anywhere. ``nan_fields`` lists
    source fields where a NaN (a missing value) is accepted; anywhere else it is an error.
    ``imu_rule`` converts IMU rates to increments (see :func:`navlab.sensors.imu.rates2increments`).
    ``limits`` overrides the plausible range of a source field (:mod:`navlab.io.checks`: a
    magnitude like ``"4000 deg/s"`` or ``[lo, hi]``; bare numbers SI); IMU increments are
    checked as rates against ``omega_IS_S``/``f_IS_S``.
    """

    model_config = ConfigDict(extra="forbid")
    name: str = "stream"
    kind: str
    description: str = ""
    delimiter: str | None = ","
    comment: str | None = "#"
    header_rows: int = Field(0, ge=0)
    names_row: int | None = Field(None, ge=0)
    time: TimeMap
    fields: dict[str, FieldMap]
    imu_rule: Literal["rectangular", "trapezoid"] = "rectangular"
    nan_fields: list[str] = Field(default_factory=list)
    limits: dict[str, Any] = Field(default_factory=dict)
    R_BS: list[list[float]] | None = None
    p_BS_B: list[float] | None = None
    params: dict[str, Any] = Field(default_factory=dict)
    _limits: dict[str, tuple[float, float]] = PrivateAttr(default_factory=dict)

    @property
    def limit_overrides(self) -> dict[str, tuple[float, float]]:
        """``limits`` in SI: source field → (lo, hi)."""
        return self._limits

    @field_validator("delimiter")
    @classmethod
    def _ws(cls, v: str | None) -> str | None:
        return None if v in (None, "", "whitespace", "ws") else v

    @field_validator("kind")
    @classmethod
    def _kind(cls, v: str) -> str:
        source_fields(v)
        return v

    @model_validator(mode="after")
    def _fields(self) -> TextFormat:
        from navlab import sensors

        allowed = source_fields(self.kind)
        renamed = sensors.get(self.kind).renamed
        for name, fm in self.fields.items():
            if name not in allowed and name in renamed:
                raise ValueError(f"fields.{name}: this source field of kind {self.kind!r} is now "
                                 f"called {renamed[name]!r}")
            if name not in allowed:
                raise ValueError(f"fields.{name}: not a source field of kind {self.kind!r} "
                                 f"(allowed: {', '.join(allowed)})")
            if fm.size not in ((0, allowed[name]) if fm.value is not None else
                               (allowed[name],)):
                what = "column(s)" if fm.columns is not None else "value(s)"
                raise ValueError(f"fields.{name}: needs {allowed[name]} {what}, got {fm.size}")
            if fm.unit is not None and name != "temperature":
                want, got = dimension(si_unit(name)), dimension(fm.unit)
                if want != got:
                    raise ValueError(f"fields.{name}: unit {fm.unit!r} is a {got} unit, "
                                     f"expected a {want} unit such as {si_unit(name)!r}")
            if name == "temperature" and fm.unit not in (None, "degC"):
                raise ValueError("fields.temperature: unit must be 'degC'")
        for name in self.nan_fields:
            if name not in self.fields:
                raise ValueError(f"nan_fields: {name!r} is not in fields")
        self._limits = {}
        for name, v in self.limits.items():
            if name not in allowed:
                raise ValueError(f"limits.{name}: not a source field of kind {self.kind!r} "
                                 f"(allowed: {', '.join(allowed)})")
            self._limits[name] = parse_limit(name, v, si_unit(name))
        for name, fm in self.fields.items():
            if fm.value is not None:
                unit = fm.unit or si_unit(name)
                a = np.atleast_1d(np.asarray(fm.value, dtype=float))[None, :]
                got = find_problem(name, a if unit in ("1", "degC") else to_si(a, unit), unit,
                                   self._limits)
                if got is not None:
                    raise ValueError(f"fields.{name}.value: {got[2]}")
        alts = sensors.get(self.kind).import_required
        if alts and not any(all(f in self.fields for f in alt) for alt in alts):
            opts = " or ".join("+".join(a) for a in alts)
            raise ValueError(f"kind {self.kind!r} needs the fields {opts}; got "
                             f"{', '.join(self.fields) or 'none'}")
        # the alternatives exclude each other: fields of one alternative only, from two
        own = [set(a) - set().union(*(set(b) for b in alts if b is not a)) for a in alts]
        given = [a for a, o in zip(alts, own, strict=True) if o & set(self.fields)]
        if len(given) > 1:
            raise ValueError(f"kind {self.kind!r}: give {' or '.join('+'.join(a) for a in given)}"
                             ", not both")
        return self


def load_format(source: str | Path | dict[str, Any]) -> TextFormat:
    """A :class:`TextFormat` from a dict, or a YAML/JSON file (pydantic validation errors name
    the key; YAML errors, duplicate keys included, are :class:`ParseError` naming the line)."""
    if isinstance(source, dict):
        return TextFormat.model_validate(source)
    path = Path(source)
    src = read_source_text(path)
    try:
        data = load_yaml("\n".join(src.lines))
    except DuplicateKeyError as e:
        raise ParseError(e.reason, file=path, line=e.line, column=e.column) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        raise ParseError(f"not valid YAML: {e}", file=path,
                         line=None if mark is None else mark.line + 1) from None
    if not isinstance(data, dict):
        raise ParseError("a text format must be a mapping of keys", file=path)
    return TextFormat.model_validate(data)
