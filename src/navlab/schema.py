"""The YAML schemas (scenario, estimator and one-click configurations): reading a YAML file
(:func:`read_yaml_file`: missing, folder, binary, not UTF-8, syntax errors and duplicate keys
each a message naming the file and line), the quantity types every schema uses for physical
values (:func:`Q`, :func:`Q3`, :data:`Intervals`, :data:`Mounting`) and the one message format of
validation errors (a line per problem with its key path, :func:`format_validation_errors`; a
renamed key is named with its new name, :func:`renamed_hint`).

Values and units, the one convention of every schema: a physical value carries its unit —
``"59.5 deg"``, ``"0.05 m"``, ``"0.1 deg/sqrt(h)"``, ``[2 m, 2 m, 0.5 m]``, ``{value: [2, 2,
0.5], unit: m}`` — converted to SI by :func:`navlab.units.parse_quantity` (a unit of another
dimension is an error naming the key); **a bare number is SI** (m, s, rad, m/s, Hz; a bare
angle beyond a full turn, ``yaw: 88``, is refused as degrees written without a unit). The one
exception is an IMU datasheet (``imu.spec`` and a scenario's ``imu.gyro``/``imu.accel``), whose
bare numbers are in the field's datasheet unit (``°/√h``, ``µg``, …; :class:`navlab.sensors.
imu.ImuSpec`). Mounting, in scenarios, estimator configurations and one-click alike:
``lever_arm`` = ``p_BS_B`` (from B to the sensor point S, in B) and ``mounting_rpy`` = [roll,
pitch, yaw] of ``R_BS`` (``x_B = R_BS x_S``, ``R_BS = zyx2R(yaw, pitch, roll)``,
:func:`R_BS_from_rpy`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import yaml
from pydantic import BeforeValidator, ValidationError

from navlab.units import parse_quantity
from navlab.yamlfile import DuplicateKeyError, load_yaml

__all__ = [
    "MOUNTING_RENAMED",
    "Q3",
    "Intervals",
    "Mounting",
    "Q",
    "R_BS_from_rpy",
    "format_validation_errors",
    "parse_yaml",
    "read_yaml_file",
    "renamed_hint",
    "validation_lines",
]


# --------------------------------------------------------------------------------------------
# quantities


def _check_bare_angles(dim: str, value: Any) -> None:
    """A bare number is rad; a bare angle beyond a full turn is degrees written without a unit
    (``yaw: 88``): an error that says how to write it, never 88 rad taken silently."""
    if dim != "angle":
        return
    items = value if isinstance(value, list | tuple) else [value]
    for v in items:
        if isinstance(v, int | float) and not isinstance(v, bool) and abs(v) > 2.0 * np.pi:
            raise ValueError(f"{v!r} is a bare number, so rad, and more than a full turn (2π "
                             f"rad): write '{v} deg' if degrees are meant")


def _q(dim: str, value: Any) -> Any:
    _check_bare_angles(dim, value)
    return parse_quantity(value, dim)


def _q3(dim: str, value: Any) -> Any:
    _check_bare_angles(dim, value)
    out = np.atleast_1d(parse_quantity(value, dim))
    if out.shape == (1,):
        out = np.repeat(out, 3)
    if out.shape != (3,):
        raise ValueError(f"expected 3 components, got {out.size}: {value!r}")
    return tuple(float(x) for x in out)


def _interval_list(value: Any) -> Any:
    if value is None:
        return []
    out = []
    for i, pair in enumerate(value):
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise ValueError(f"item {i}: an interval is a pair [start, end], got {pair!r}")
        a, b = (parse_quantity(x, "time", where=f"item {i}") for x in pair)
        if not b > a:
            raise ValueError(f"item {i}: interval end {b} s must be after its start {a} s")
        out.append((a, b))
    return out


def Q(dim: str):
    """A scalar quantity of dimension ``dim`` (a :mod:`navlab.units` dimension: SI float after
    validation; a bare number is SI)."""
    return Annotated[float, BeforeValidator(partial(_q, dim))]


def Q3(dim: str):
    """A 3-vector quantity of dimension ``dim`` (a scalar is broadcast to 3 components)."""
    return Annotated[tuple[float, float, float], BeforeValidator(partial(_q3, dim))]


#: time intervals ``[[start, end], …]`` [s] (end after start)
Intervals = Annotated[list[tuple[float, float]], BeforeValidator(_interval_list)]

#: ``mounting_rpy``: [roll, pitch, yaw] of ``R_BS`` [rad after validation]
Mounting = Q3("angle")


def R_BS_from_rpy(rpy: Any) -> np.ndarray:
    """``R_BS = zyx2R(yaw, pitch, roll)`` from ``mounting_rpy`` = [roll, pitch, yaw] [rad]."""
    from navlab.rotations import zyx2R

    roll, pitch, yaw = (float(x) for x in rpy)
    return zyx2R(yaw, pitch, roll)


# --------------------------------------------------------------------------------------------
# renamed keys

_SUFFIX_UNITS = {"_deg": "deg", "_dps": "deg/s", "_mps": "m/s", "_hz": "Hz", "_m": "m",
                 "_s": "s"}


def renamed_hint(old: str, new: str, value: Any = None) -> str:
    """The message for a key renamed from ``old`` (a number in the unit of its suffix, e.g.
    ``lat_deg``) to ``new`` (a quantity with a unit): ``renamed to 'lat', which takes a unit:
    write lat: 59.5 deg`` (the value given, with the old key's unit)."""
    unit = next((u for s, u in _SUFFIX_UNITS.items() if old.endswith(s)), None)
    msg = f"renamed to {new!r}"
    if unit is None:
        return msg
    msg += f", which takes a unit (a bare number is SI): write {new}: "

    def one(v: Any) -> str:
        return f"{v:g} {unit}" if isinstance(v, int | float) and not isinstance(v, bool) \
            else f"<number> {unit}"

    if isinstance(value, list | tuple) and value:
        return msg + "[" + ", ".join(one(v) for v in value) + "]"
    return msg + one(value)

# error types whose message does not show the value the user gave
_ECHO = ("literal_error", "enum", "float_parsing", "int_parsing", "bool_parsing",
         "finite_number", "greater_than", "greater_than_equal", "less_than",
         "less_than_equal", "int_from_float", "string_type", "dict_type", "list_type",
         "tuple_type", "model_type", "float_type", "int_type", "bool_type", "value_error")


def _value(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


_BUILTIN_TAGS = {"str", "int", "float", "bool", "list", "dict", "tuple", "none"}


def _merge_unions(errors: list[dict]) -> list[dict]:
    """One problem per union field instead of one per member: pydantic reports each member of
    ``str | Model`` under its own tag (``imu.spec.str``, ``imu.spec.ImuSpec.gyro.white``); keep
    the members whose error goes deeper than a type mismatch (else one merged line), without
    the tags."""
    siblings: dict[tuple, set] = {}
    for e in errors:
        for i in range(len(e["loc"])):
            siblings.setdefault(tuple(e["loc"][:i]), set()).add(str(e["loc"][i]))
    unions = {p for p, nxt in siblings.items()
              if len(nxt) > 1 and (nxt & _BUILTIN_TAGS or any("[" in n for n in nxt))}
    out: list[dict] = []
    groups: dict[tuple, list[dict]] = {}
    for e in errors:
        loc = tuple(e["loc"])
        p = next((loc[:i] for i in range(len(loc)) if loc[:i] in unions), None)
        if p is None:
            out.append(e)
        else:
            if p not in groups:
                groups[p] = []
                out.append({"union": p})
            groups[p].append(e)
    merged: list[dict] = []
    for e in out:
        if "union" not in e:
            merged.append(e)
            continue
        p = e["union"]
        errs = groups[p]
        deep = [x for x in errs if not x["type"].endswith("_type")]
        if deep:
            merged += [{**x, "loc": p + tuple(x["loc"][len(p) + 1:])} for x in deep]
        else:
            msgs = list(dict.fromkeys(x["msg"].removeprefix("Input should be ") for x in errs))
            merged.append({**errs[0], "loc": p, "msg": "Input should be " + " or ".join(msgs)})
    return merged


def _mounting_hint(old: str) -> Any:
    def hint(value: Any) -> str:
        msg = ("renamed: the mounting is 'mounting_rpy', [roll, pitch, yaw] of R_BS with units "
               "(as in scenarios)")
        try:
            a = np.asarray(value, dtype=float)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError
        except (TypeError, ValueError):
            return msg
        from navlab.rotations import R2zyx, zyx2R

        if old == "R_BS_zyx_deg":  # [yaw, pitch, roll] of R_BS: the same angles reversed
            yaw, pitch, roll = a
        else:  # of R_SB = R_BSᵀ
            yaw, pitch, roll = np.degrees(R2zyx(zyx2R(*np.radians(a)).T))
        rpy = ", ".join(f"{float(x) + 0.0:.15g} deg" for x in (roll, pitch, yaw))
        return msg + f": write mounting_rpy: [{rpy}]"
    return hint


#: mounting keys of earlier versions (one-click ``preproc.streams``) → the one way
MOUNTING_RENAMED: dict[str, Any] = {
    "lever_arm_m": "lever_arm",
    "R_BS_zyx_deg": _mounting_hint("R_BS_zyx_deg"),
    "R_SB_zyx_deg": _mounting_hint("R_SB_zyx_deg"),
}


def validation_lines(exc: ValidationError, doc: str, prefix: str = "",
                     renamed: Mapping[str, Any] | None = None) -> list[str]:
    """``  <prefix><key.path>: <message>`` per problem of ``exc``, with the value given when
    the message does not show it; unknown keys point to ``doc`` for the spelling, or, when the
    key is in ``renamed`` (old key name → new name, or → ``f(value) -> message``), say what it
    is called now; no internal class names (union members, ``instance of <Model>``)."""
    lines = []
    for err in _merge_unions(exc.errors()):
        loc = prefix + ".".join(str(p) for p in err["loc"]) if err["loc"] else \
            (prefix.rstrip(".") or "(top level)")
        msg = re.sub(r" or instance of \w+", "", err["msg"].removeprefix("Value error, "))
        old = str(err["loc"][-1]) if err["loc"] else ""
        if err["type"] == "extra_forbidden" and renamed and old in renamed:
            new = renamed[old]
            msg = new(err.get("input")) if callable(new) else \
                renamed_hint(old, new, err.get("input"))
        elif err["type"] == "extra_forbidden":
            msg = f"unknown key (check its spelling against {doc})"
        elif err["type"] == "missing":
            msg = "required key is missing"
        elif (err["type"] in _ECHO and "input" in err and not isinstance(err["input"], dict)
              and not re.search(r"\bgot\b", msg) and str(err["input"]) not in msg):
            msg = f"{msg}, got {_value(err['input'])}"
        lines.append(f"  {loc}: {msg}")
    return lines


def format_validation_errors(exc: ValidationError, source: str, what: str, doc: str,
                             renamed: Mapping[str, Any] | None = None) -> str:
    """``<source>: N problem(s) in the <what>:`` then ``  <key.path>: <message>`` per problem
    (:func:`validation_lines`, ``renamed`` keys named with their new name)."""
    lines = validation_lines(exc, doc, renamed=renamed)
    return "\n".join([f"{source}: {len(lines)} problem(s) in the {what}:", *lines])


def parse_yaml(text: str, source: str) -> Any:
    """The YAML document ``text`` (:func:`navlab.yamlfile.load_yaml`: safe types, no duplicate
    keys); ``ValueError`` naming ``source``, the line and the column of a syntax error or a
    key given twice."""
    try:
        return load_yaml(text)
    except DuplicateKeyError as exc:
        raise ValueError(f"{source}: line {exc.line}, column {exc.column}: {exc.reason}"
                         ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        what = exc.problem or exc.context or "syntax error"
        raise ValueError(f"{source}: not valid YAML{where}: {what}") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{source}: not valid YAML: {exc}") from None


def read_yaml_file(path: str | Path, what: str, error: type[Exception] = ValueError
                   ) -> tuple[Any, str]:
    """``(data, text)`` of the YAML file ``path`` (a ``what``: "scenario", "configuration").

    Raises ``error`` naming the file for a missing file, a folder, an HDF5 or other binary
    file, text that is not UTF-8 (a UTF-8 byte-order mark is accepted), a syntax error or a
    duplicate key (with line and column)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a {what} file") from None
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if raw.startswith(b"\x89HDF"):
        raise error(f"{path}: is an HDF5 file (a navlab dataset or result?), not a YAML "
                    f"{what}")
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error(f"{path}: is UTF-16 text; save the {what} as UTF-8")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start}: {raw[exc.start]:#04x}); a "
                    f"{what} is a YAML text file saved as UTF-8") from None
    if "\x00" in text:
        raise error(f"{path}: is a binary file (NUL bytes), not a YAML {what}")
    try:
        data = parse_yaml(text, str(path))
    except ValueError as exc:
        raise error(str(exc)) from None
    return data, text
