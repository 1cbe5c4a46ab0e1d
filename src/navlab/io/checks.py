"""Physical plausibility of imported values: every number inside the range its quantity can take.

A parser only proves that a field is a number; these checks prove it can be the quantity the
column claims to hold. A value outside its range is a :class:`ParseError` naming the file, line
and column, the value in the file's unit and the range — so ``1e300``, a latitude of 95°, a
negative σ or an ECEF header over geodetic numbers are caught where they are, instead of being
wrapped by the trigonometry into a plausible position thousands of kilometres away.

Ranges (SI, per component) are keyed by source-field name (:data:`DEFAULT_LIMITS`); σ fields
(``sigma_*``) must be > 0 and no larger than their quantity's range; ECEF positions ``p_ES_E``
are checked through their ellipsoidal height. A format overrides any range with ``limits``
(e.g. ``omega_IS_S: "4000 deg/s"`` for a gyro with a wider range, ``height: ["-1 km",
"2000 km"]`` for a spacecraft); see :func:`parse_limit`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from navlab.io.errors import ParseError
from navlab.units import DEG, G0, dimension, from_si, parse_quantity

__all__ = ["DEFAULT_LIMITS", "MAX_ABS_TIME", "check_field", "check_values", "find_problem",
           "limits_for", "parse_limit"]

Limits = tuple[float, float]

#: plausible range [lo, hi] of each source field in SI (per component)
DEFAULT_LIMITS: dict[str, Limits] = {
    "lat": (-90 * DEG, 90 * DEG),
    "lon": (-180 * DEG, 360 * DEG),
    "height": (-12e3, 1e6),              # ellipsoidal [m]: deepest trench … low orbit
    "p_ES_E": (-12e3, 1e6),              # checked as the ellipsoidal height of the point
    "omega_IS_S": (-2000 * DEG, 2000 * DEG),  # gyro range of common MEMS IMUs
    "f_IS_S": (-16 * G0, 16 * G0),       # accelerometer range of common MEMS IMUs
    "dt": (0.0, 1e4),
    "v_ES_N": (-1e4, 1e4),
    "v_ES_E": (-1e4, 1e4),
    "v_ES_S": (-100.0, 100.0),           # DVL: velocity over the bottom
    "v_WS_S": (-100.0, 100.0),           # DVL: velocity through the water
    "altitude": (0.0, 1e4),
    "depth": (-1e3, 12e3),               # positive down [m]
    "pressure": (0.0, 2e8),              # [Pa]
    "temperature": (-100.0, 200.0),      # [degC]
    "heading": (-2 * math.pi, 2 * math.pi),
    "baseline_length": (0.0, 1e5),
    "n_sats": (0.0, 1000.0),
    "hdop": (0.0, 1e4),
    "pdop": (0.0, 1e4),
    "age": (0.0, 1e6),                   # RTKLIB differential age [s]
    "ratio": (0.0, 1e6),                 # RTKLIB ambiguity ratio
}
#: |t| above this [s] is not a time of any clock navlab reads (Unix seconds are ~1.7e9): the
#: time column's unit is wrong (e.g. nanoseconds read as seconds)
MAX_ABS_TIME = 1e10
_POSITIVE = {"dt"}
_FIXED = {"lat", "lon"}  # no override: a latitude beyond ±90° is never right
_SIGMA_OF = {"sigma_p_ES_N": "p", "sigma_p_ES_E": "p", "sigma_v_ES_N": "v_ES_N",
             "sigma_v_ES_E": "v_ES_E", "sigma_v_ES_S": "v_ES_S", "sigma_v_WS_S": "v_WS_S",
             "sigma_depth": "depth", "sigma_heading": "heading"}
_SIGMA_MAX = {"p": 1e7}
#: units the messages show ranges in
_NATURAL = {"angular_rate": "deg/s", "angle": "deg", "acceleration": "g"}


def parse_limit(name: str, value: Any, unit: str) -> Limits:
    """``limits.<name>`` of a format → ``(lo, hi)`` in SI: a magnitude (``"2000 deg/s"``,
    ``± value``) or ``[lo, hi]``; bare numbers are SI (``unit``, of the field's dimension)."""
    dim = dimension(unit)
    where = f"limits.{name}"
    if name in _FIXED:
        raise ValueError(f"{where}: the range of {name} is fixed by geometry")
    if isinstance(value, list | tuple):
        if len(value) != 2:
            raise ValueError(f"{where}: give a magnitude or [lo, hi], got {value!r}")
        lo, hi = (float(parse_quantity(v, dim, where)) for v in value)
    else:
        hi = abs(float(parse_quantity(value, dim, where)))
        lo = -hi
    if not lo < hi:
        raise ValueError(f"{where}: needs lo < hi, got [{lo:g}, {hi:g}] {unit}")
    return lo, hi


def limits_for(name: str, overrides: Mapping[str, Limits] | None = None) -> Limits | None:
    """The range of source field ``name`` (SI): the override, the default, or for a σ field
    (0, its quantity's span]."""
    if overrides and name in overrides:
        return overrides[name]
    if name in DEFAULT_LIMITS:
        return DEFAULT_LIMITS[name]
    if name in _SIGMA_OF:
        of = _SIGMA_OF[name]
        if of in _SIGMA_MAX:
            return 0.0, _SIGMA_MAX[of]
        lo, hi = limits_for(of, overrides)  # type: ignore[misc]
        return 0.0, hi - lo
    return None


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def check_values(a: np.ndarray, lo: float, hi: float, *, positive: bool = False
                 ) -> tuple[int, int] | None:
    """``(row, component)`` of the first value outside ``[lo, hi]`` (or ≤ 0 if ``positive``);
    NaN (a missing value, allowed or refused elsewhere) is not checked."""
    a2 = np.asarray(a, dtype=float).reshape(len(a), -1)
    bad = (a2 < lo) | (a2 > hi)
    if positive:
        bad |= a2 <= 0
    if not bad.any():
        return None
    r, c = np.argwhere(bad)[0]
    return int(r), int(c)


def find_problem(name: str, a_si: np.ndarray, unit: str,
                 overrides: Mapping[str, Limits] | None = None, hint: str = ""
                 ) -> tuple[int, int, str] | None:
    """``(row, component, reason)`` of the first value of source field ``name`` (SI values
    ``a_si``, (n,) or (n, k)) outside its range, or None; ``unit`` is the file's unit of the
    field (the message shows values in it)."""
    lim = limits_for(name, overrides)
    if lim is None or len(a_si) == 0:
        return None
    lo, hi = lim
    if name == "p_ES_E":
        got = _ecef_problem(np.asarray(a_si, dtype=float), lo, hi)
        return None if got is None else (got[0], got[1], got[2] + hint)
    sigma = name in _SIGMA_OF
    hit = check_values(a_si, lo, hi, positive=sigma or name in _POSITIVE)
    if hit is None:
        return None
    r, c = hit
    v = float(np.asarray(a_si, dtype=float).reshape(len(a_si), -1)[r, c])
    u = "" if unit == "1" else unit
    nat = _NATURAL.get(dimension(u), u) if u not in ("", "degC") else u

    def num(x: float, unit: str) -> str:
        return _fmt(x if unit in ("", "degC") else float(from_si(x, unit)))

    def show(x: float, unit: str) -> str:
        return num(x, unit) + (f" {unit}" if unit else "")

    value = show(v, u) + (f" = {show(v, nat)}" if nat != u else "")
    if sigma and v <= 0:
        why = f"σ must be positive, got {value}"
    elif name in _POSITIVE and v <= 0:
        why = f"{name} must be positive, got {value}"
    else:
        why = (f"{value} is outside the plausible range [{num(lo, nat)}, {num(hi, nat)}]"
               f"{' ' + nat if nat else ''} of {name}{hint}")
        if name not in _FIXED and (overrides is None or name not in overrides):
            why += f" (a wider range: limits.{name} in the format)"
    return r, c, why


def check_field(name: str, a_si: np.ndarray, *, unit: str, path: str | Path | None,
                line: Callable[[int], int], column: Callable[[int], str],
                overrides: Mapping[str, Limits] | None = None, hint: str = "") -> None:
    """Raise a :class:`ParseError` at the first value of field ``name`` outside its range
    (:func:`find_problem`); ``line(row)``/``column(component)`` name the place."""
    got = find_problem(name, a_si, unit, overrides, hint)
    if got is not None:
        r, c, why = got
        raise ParseError(why, file=path, line=line(r), column=column(c))


def _ecef_problem(p: np.ndarray, lo: float, hi: float) -> tuple[int, int, str] | None:
    from navlab.nvector import p_EB_E2n_EB_E

    ok = np.isfinite(p).all(axis=1)
    h = np.full(len(p), np.nan)
    if ok.any():
        with np.errstate(all="ignore"):
            h[ok] = -np.asarray(p_EB_E2n_EB_E(p[ok])[1]).reshape(-1)
    bad = ok & ~((h >= lo) & (h <= hi))  # NaN height: too close to the centre to convert
    if not bad.any():
        return None
    r = int(np.argmax(bad))
    norm = float(np.linalg.norm(p[r]))
    at = f"at height {_fmt(h[r])} m" if np.isfinite(h[r]) else "not near the Earth's surface"
    why = (f"ECEF position {np.array2string(p[r], precision=6)} m is {at} "
           f"({_fmt(norm / 1e3)} km from the Earth's centre), outside [{_fmt(lo)}, "
           f"{_fmt(hi)}] m of p_ES_E")
    if norm < 1e6:
        why += "; these look like geodetic lat/lon/height, not ECEF x/y/z"
    return r, 0, why
