"""The column map of the generic text importer (a pydantic model, loadable from YAML/JSON).

A :class:`TextFormat` says how to split the file (delimiter, comment character, header rows),
which column is the time and in which unit, and for each *source field* the column(s), unit and
sign flips. Column numbers are **1-based** (as ``cut``/``awk`` and the error messages count);
a column can also be given by its header name when ``names_row`` is set. Vector fields take
three columns in navlab axis order x, y, z — that order *is* the axis mapping — and ``signs``
flips axes, e.g. ``columns: [5, 4, 6], signs: [1, 1, -1]`` for a y-x-(−z) logger.

Source fields per kind (units default to SI; give the file's unit, conversion is done by
:mod:`navlab.units`):

=================  ==============================================================================
kind               source fields
=================  ==============================================================================
imu                rates ``omega_IS_S`` (3) + ``f_IS_S`` (3), or increments ``dtheta`` (3) +
                   ``dv`` (3); optional ``dt``, ``temperature`` (degC)
gnss_position      ``lat`` ``lon`` ``height`` (geodetic, ellipsoidal height) or ``p_EB_E`` (3);
                   σ ``sigma_p_EB_N`` (3, north/east/down) or ``sigma_p_EB_E`` (3); optional
                   velocity ``v_EB_N``/``v_EB_E`` (3) with ``sigma_v_EB_N``/``sigma_v_EB_E``
                   (adds a ``gnss_velocity`` stream ``<name>_velocity``); ``n_sats``, ``hdop``,
                   ``pdop``, ``quality``
gnss_velocity      ``v_EB_E`` (3), or ``v_EB_N`` (3) with ``lat``/``lon``; σ as above
dvl, dvl_water     ``v_S`` (3), ``sigma_v_S`` (3), ``altitude``, ``quality``
depth              ``depth`` (positive down), ``sigma_depth``, ``pressure``, ``temperature``,
                   ``quality``
compass,           ``heading``, ``sigma_heading``, ``quality``; gnss_heading also
gnss_heading       ``baseline_length``
=================  ==============================================================================
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from navlab.data.kinds import default_unit_frame
from navlab.units import dimension

__all__ = ["SOURCE_FIELDS", "FieldMap", "TextFormat", "TimeMap", "load_format"]

Kind = Literal["imu", "gnss_position", "gnss_velocity", "dvl", "dvl_water", "depth", "compass",
               "gnss_heading"]

_Q = {"quality": 1}
#: kind → {source field: number of columns}
SOURCE_FIELDS: dict[str, dict[str, int]] = {
    "imu": {"omega_IS_S": 3, "f_IS_S": 3, "dtheta": 3, "dv": 3, "dt": 1, "temperature": 1},
    "gnss_position": {"lat": 1, "lon": 1, "height": 1, "p_EB_E": 3, "sigma_p_EB_N": 3,
                      "sigma_p_EB_E": 3, "v_EB_N": 3, "v_EB_E": 3, "sigma_v_EB_N": 3,
                      "sigma_v_EB_E": 3, "n_sats": 1, "hdop": 1, "pdop": 1, **_Q},
    "gnss_velocity": {"lat": 1, "lon": 1, "v_EB_N": 3, "v_EB_E": 3, "sigma_v_EB_N": 3,
                      "sigma_v_EB_E": 3, "n_sats": 1, **_Q},
    "dvl": {"v_S": 3, "sigma_v_S": 3, "altitude": 1, **_Q},
    "dvl_water": {"v_S": 3, "sigma_v_S": 3, "altitude": 1, **_Q},
    "depth": {"depth": 1, "sigma_depth": 1, "pressure": 1, "temperature": 1, **_Q},
    "compass": {"heading": 1, "sigma_heading": 1, **_Q},
    "gnss_heading": {"heading": 1, "sigma_heading": 1, "baseline_length": 1, **_Q},
}
#: kind → alternatives, one of which must be complete
REQUIRED: dict[str, list[tuple[str, ...]]] = {
    "imu": [("omega_IS_S", "f_IS_S"), ("dtheta", "dv")],
    "gnss_position": [("lat", "lon", "height"), ("p_EB_E",)],
    "gnss_velocity": [("v_EB_E",), ("v_EB_N", "lat", "lon")],
    "dvl": [("v_S",)],
    "dvl_water": [("v_S",)],
    "depth": [("depth",)],
    "compass": [("heading",)],
    "gnss_heading": [("heading",)],
}
_UNITLESS = {"quality", "n_sats", "hdop", "pdop"}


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
    """One source field: its column(s) (1-based numbers or header names), unit and signs."""

    model_config = ConfigDict(extra="forbid")
    columns: list[Column] = Field(min_length=1)
    unit: str | None = None
    signs: list[Literal[1, -1]] | None = None

    @field_validator("columns", mode="before")
    @classmethod
    def _one(cls, v: Any) -> Any:
        return [v] if isinstance(v, int | str) else v

    @field_validator("columns")
    @classmethod
    def _positive(cls, v: list[Column]) -> list[Column]:
        for c in v:
            if isinstance(c, int) and c < 1:
                raise ValueError(f"column numbers are 1-based, got {c}")
        return v

    @model_validator(mode="after")
    def _signs(self) -> FieldMap:
        if self.signs is not None and len(self.signs) != len(self.columns):
            raise ValueError(f"{len(self.signs)} signs for {len(self.columns)} columns")
        return self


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
    ``imu_rule`` converts IMU rates to increments (see :func:`navlab.io.text.rates2increments`).
    """

    model_config = ConfigDict(extra="forbid")
    name: str = "stream"
    kind: Kind
    description: str = ""
    delimiter: str | None = ","
    comment: str | None = "#"
    header_rows: int = Field(0, ge=0)
    names_row: int | None = Field(None, ge=0)
    time: TimeMap
    fields: dict[str, FieldMap]
    imu_rule: Literal["rectangular", "trapezoid"] = "rectangular"
    nan_fields: list[str] = Field(default_factory=list)
    R_BS: list[list[float]] | None = None
    p_BS_B: list[float] | None = None
    params: dict[str, Any] = Field(default_factory=dict)

    @field_validator("delimiter")
    @classmethod
    def _ws(cls, v: str | None) -> str | None:
        return None if v in (None, "", "whitespace", "ws") else v

    @model_validator(mode="after")
    def _fields(self) -> TextFormat:
        allowed = SOURCE_FIELDS[self.kind]
        for name, fm in self.fields.items():
            if name not in allowed:
                raise ValueError(f"fields.{name}: not a source field of kind {self.kind!r} "
                                 f"(allowed: {', '.join(allowed)})")
            if len(fm.columns) != allowed[name]:
                raise ValueError(f"fields.{name}: needs {allowed[name]} column(s), got "
                                 f"{len(fm.columns)}")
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
        alts = REQUIRED[self.kind]
        if not any(all(f in self.fields for f in alt) for alt in alts):
            opts = " or ".join("+".join(a) for a in alts)
            raise ValueError(f"kind {self.kind!r} needs the fields {opts}; got "
                             f"{', '.join(self.fields) or 'none'}")
        if self.kind == "imu":
            rates = {"omega_IS_S", "f_IS_S"} & set(self.fields)
            incs = {"dtheta", "dv"} & set(self.fields)
            if rates and incs:
                raise ValueError("give IMU rates (omega_IS_S, f_IS_S) or increments "
                                 "(dtheta, dv), not both")
        if "lat" in self.fields and self.kind == "gnss_position" and "p_EB_E" in self.fields:
            raise ValueError("give lat/lon/height or p_EB_E, not both")
        return self


def load_format(source: str | Path | dict[str, Any]) -> TextFormat:
    """A :class:`TextFormat` from a dict, or a YAML/JSON file (pydantic validation errors name
    the key)."""
    if isinstance(source, dict):
        return TextFormat.model_validate(source)
    path = Path(source)
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a text format must be a mapping")
    return TextFormat.model_validate(data)
