"""The one unit-aware layer: datasheet units ↔ SI (radians, metres, seconds).

Everything inside navlab is SI with angles in radians. Datasheet figures are converted here, at
the edges (configuration, import, export, plots), and nowhere else. See ``docs/ARCHITECTURE.md``
(noise units) for the meaning of each figure.

Root-PSD conventions: a white noise of root-PSD ``q`` sampled over ``dt`` has per-sample standard
deviation ``q / sqrt(dt)`` for a rate (value averaged over the interval) and ``q * sqrt(dt)`` for
its increment (value integrated over the interval).
"""

from __future__ import annotations

import math
import re

import numpy as np

#: Standard gravity [m/s²] — the conversion factor for g, mg and µg (not local gravity).
G0 = 9.80665
DEG = math.pi / 180.0
HOUR = 3600.0
NMI = 1852.0

# unit name -> factor to SI (rad, m, s and their combinations)
_FACTORS: dict[str, float] = {
    # angles
    "rad": 1.0,
    "deg": DEG,
    "mrad": 1e-3,
    "arcmin": DEG / 60.0,
    "arcsec": DEG / 3600.0,
    # angular rates
    "rad/s": 1.0,
    "deg/s": DEG,
    "deg/h": DEG / HOUR,
    "mrad/s": 1e-3,
    # angle random walk (root-PSD of rate) -> rad/sqrt(s)
    "rad/sqrt(s)": 1.0,
    "deg/sqrt(h)": DEG / 60.0,
    "deg/s/sqrt(Hz)": DEG,
    "deg/h/sqrt(Hz)": DEG / HOUR,
    "rad/s/sqrt(Hz)": 1.0,
    # gyro rate random walk -> rad/s/sqrt(s)
    "rad/s/sqrt(s)": 1.0,
    "deg/h/sqrt(h)": DEG / HOUR / 60.0,
    "deg/s/sqrt(s)": DEG,
    "deg/s^2/sqrt(Hz)": DEG,
    # lengths
    "m": 1.0,
    "cm": 1e-2,
    "mm": 1e-3,
    "km": 1e3,
    "nmi": NMI,
    "ft": 0.3048,
    # velocities
    "m/s": 1.0,
    "cm/s": 1e-2,
    "mm/s": 1e-3,
    "km/h": 1e3 / HOUR,
    "kn": NMI / HOUR,
    "nmi/h": NMI / HOUR,
    # accelerations / specific force
    "m/s^2": 1.0,
    "g": G0,
    "mg": G0 * 1e-3,
    "ug": G0 * 1e-6,
    # velocity random walk (root-PSD of specific force) -> m/s/sqrt(s)
    "m/s/sqrt(s)": 1.0,
    "m/s/sqrt(h)": 1.0 / 60.0,
    "m/s^2/sqrt(Hz)": 1.0,
    "ug/sqrt(Hz)": G0 * 1e-6,
    "mg/sqrt(Hz)": G0 * 1e-3,
    # accelerometer bias random walk -> m/s^2/sqrt(s)
    "m/s^2/sqrt(s)": 1.0,
    "ug/sqrt(Hz)*sqrt(s)": G0 * 1e-6,  # as written in some datasheets: µg/√Hz·√s ≡ µg/√s
    "ug/sqrt(s)": G0 * 1e-6,
    "ug/sqrt(h)": G0 * 1e-6 / 60.0,
    "m/s/h/sqrt(h)": 1.0 / HOUR / 60.0,
    "m/s^3/sqrt(Hz)": 1.0,
    # ratios
    "1": 1.0,
    "%": 1e-2,
    "ppm": 1e-6,
    # time / frequency
    "s": 1.0,
    "ms": 1e-3,
    "us": 1e-6,
    "min": 60.0,
    "h": HOUR,
    "Hz": 1.0,
    "rev/s": 1.0,  # a rotation rate counted in revolutions (a propeller's): 1 rev/s = 1 Hz
    "rpm": 1.0 / 60.0,
    # pressure
    "Pa": 1.0,
    "kPa": 1e3,
    "bar": 1e5,
    "dbar": 1e4,
}

# unit -> physical dimension, so a value in a unit of the wrong kind is rejected by name
_DIMENSION_UNITS: dict[str, tuple[str, ...]] = {
    "angle": ("rad", "deg", "mrad", "arcmin", "arcsec"),
    "angular_rate": ("rad/s", "deg/s", "deg/h", "mrad/s"),
    "angle_random_walk": (
        "rad/sqrt(s)",
        "deg/sqrt(h)",
        "deg/s/sqrt(Hz)",
        "deg/h/sqrt(Hz)",
        "rad/s/sqrt(Hz)",
    ),
    "rate_random_walk": ("rad/s/sqrt(s)", "deg/h/sqrt(h)", "deg/s/sqrt(s)", "deg/s^2/sqrt(Hz)"),
    "length": ("m", "cm", "mm", "km", "nmi", "ft"),
    "velocity": ("m/s", "cm/s", "mm/s", "km/h", "kn", "nmi/h"),
    "acceleration": ("m/s^2", "g", "mg", "ug"),
    "velocity_random_walk": (
        "m/s/sqrt(s)",
        "m/s/sqrt(h)",
        "m/s^2/sqrt(Hz)",
        "ug/sqrt(Hz)",
        "mg/sqrt(Hz)",
    ),
    "acceleration_random_walk": (
        "m/s^2/sqrt(s)",
        "ug/sqrt(Hz)*sqrt(s)",
        "ug/sqrt(s)",
        "ug/sqrt(h)",
        "m/s/h/sqrt(h)",
        "m/s^3/sqrt(Hz)",
    ),
    "ratio": ("1", "%", "ppm"),
    "time": ("s", "ms", "us", "min", "h"),
    "frequency": ("Hz", "rev/s", "rpm"),
    "pressure": ("Pa", "kPa", "bar", "dbar"),
}
_DIMENSION: dict[str, str] = {u: d for d, us in _DIMENSION_UNITS.items() for u in us}
# the SI unit a bare number is taken to be in, per dimension
SI_UNIT = {d: us[0] for d, us in _DIMENSION_UNITS.items()}

_ALIASES = {
    "°": "deg",
    "µ": "u",
    "μ": "u",
    "√": "sqrt",
    "²": "^2",
    "³": "^3",
    "degrees": "deg",
    "radians": "rad",
    "knots": "kn",
    "hr": "h",
}


def normalize_unit(unit: str) -> str:
    """Canonical spelling of a unit string: ``'°/√h'`` → ``'deg/sqrt(h)'``, ``'µg'`` → ``'ug'``."""
    u = unit.strip().replace(" ", "")
    for k, v in _ALIASES.items():
        u = u.replace(k, v)
    # sqrtX -> sqrt(X)
    u = re.sub(r"sqrt([A-Za-z]+)", r"sqrt(\1)", u)
    u = u.replace("sqrt((", "sqrt(").replace("))", ")")
    u = u.replace("·", "*")
    return u


def known_units() -> list[str]:
    """All unit spellings :func:`to_si` understands (canonical form)."""
    return sorted(_FACTORS)


def unit_factor(unit: str) -> float:
    """Factor that converts a value in ``unit`` to SI.

    Raises ``ValueError`` naming the unit and listing the known ones when it is not understood.
    """
    u = normalize_unit(unit)
    try:
        return _FACTORS[u]
    except KeyError:
        raise ValueError(
            f"unknown unit {unit!r}; known units: {', '.join(known_units())}"
        ) from None


def to_si(value, unit: str):
    """Convert ``value`` given in ``unit`` to SI (radians, metres, seconds)."""
    out = np.asarray(value, dtype=float) * unit_factor(unit)
    return float(out) if out.ndim == 0 else out


def from_si(value, unit: str):
    """Convert an SI ``value`` to ``unit``."""
    out = np.asarray(value, dtype=float) / unit_factor(unit)
    return float(out) if out.ndim == 0 else out


def white_noise_sigma(root_psd: float, dt: float, *, increment: bool = False) -> float:
    """Per-sample σ of a white noise with root-PSD ``root_psd`` (SI) sampled every ``dt`` s.

    ``increment=False``: σ of the interval-averaged rate, ``q/√dt``;
    ``increment=True``: σ of the interval-integrated increment, ``q·√dt``.
    """
    if dt <= 0:
        raise ValueError(f"sample interval must be positive, got {dt}")
    return root_psd * math.sqrt(dt) if increment else root_psd / math.sqrt(dt)


def gauss_markov_psd(sigma: float, tau: float) -> float:
    """Driving white-noise PSD ``2σ²/τ`` of a first-order Gauss–Markov process (σ, τ)."""
    if tau <= 0:
        raise ValueError(f"correlation time must be positive, got {tau}")
    return 2.0 * sigma * sigma / tau


def dimension(unit: str) -> str:
    """Physical dimension of ``unit`` (``'angular_rate'`` for ``'°/h'``, ...)."""
    u = normalize_unit(unit)
    unit_factor(u)  # raises for unknown units
    return _DIMENSION[u]


def parse_quantity(value, dim: str, where: str = ""):
    """A configuration value → SI float or array, checking its dimension.

    Accepted: a bare number or list of numbers (taken as SI: ``SI_UNIT[dim]``), a string
    ``"0.005 deg/h"``, a mapping ``{"value": [0.1, 0, 0], "unit": "m"}``, or a list of strings
    (and bare SI numbers: ``["90 deg", 0, 0]``).
    Raises ``ValueError`` naming ``where`` for unknown units, wrong dimensions or non-numbers.
    """
    if dim not in _DIMENSION_UNITS:
        raise ValueError(f"unknown dimension {dim!r}")
    try:
        if isinstance(value, dict):
            if set(value) != {"value", "unit"}:
                raise ValueError("a quantity mapping needs exactly the keys 'value' and 'unit'")
            return _convert(value["value"], str(value["unit"]), dim)
        if isinstance(value, str):
            num, _, unit = value.strip().partition(" ")
            try:
                float(num)
            except ValueError:
                raise ValueError(f"expected '<number> <unit>', e.g. '1 {SI_UNIT[dim]}', got "
                                 f"{value!r}") from None
            if not unit:
                raise ValueError(f"{value!r} has no unit; write e.g. '{num} {SI_UNIT[dim]}'")
            return _convert(float(num), unit, dim)
        if isinstance(value, list | tuple) and value and any(isinstance(v, str) for v in value):
            return np.array([parse_quantity(v, dim) for v in value])
        if isinstance(value, bool):
            raise ValueError(f"expected a number, got {value!r}")
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("must be finite")
        return float(arr) if arr.ndim == 0 else arr
    except (TypeError, ValueError) as exc:
        msg = str(exc) if repr(value) in str(exc) else f"{exc} (got {value!r})"
        raise ValueError(f"{where}: {msg}" if where else msg) from None


def parse_in_unit(value, dim: str, unit: str, where: str = "") -> float:
    """A scalar datasheet figure → float expressed in ``unit`` (a unit of dimension ``dim``).

    For fields stored in a datasheet unit (the IMU spec: ``°/√h``, ``µg``, ...): a bare number,
    or a string holding only a number, is taken to be in ``unit`` already and returned unchanged;
    ``"<number> <unit2>"`` is checked to be of dimension ``dim`` and converted (through SI) to
    ``unit`` (a string in ``unit`` itself: the number exactly as written). Raises
    ``ValueError`` starting with ``where`` for booleans, non-numbers, non-finite values,
    unknown units and units of another dimension.
    """
    if dim not in _DIMENSION_UNITS:
        raise ValueError(f"unknown dimension {dim!r}")
    if _DIMENSION.get(normalize_unit(unit)) != dim:
        raise ValueError(f"unit {unit!r} is not a unit of {dim.replace('_', ' ')}")
    try:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ValueError(f"expected a number or '<number> <unit>', got {value!r}")
        if isinstance(value, str):
            parts = value.strip().split(None, 1)
            try:
                number = float(parts[0])
            except (ValueError, IndexError):
                raise ValueError(f"cannot read a number from {value!r}") from None
            if len(parts) == 2 and normalize_unit(parts[1]) == normalize_unit(unit):
                parts = parts[:1]  # already in the stored unit: the number as written
            if len(parts) == 2:
                try:
                    si = _convert(number, parts[1], dim)
                except ValueError as exc:
                    raise ValueError(f"{exc}; a bare number is in {unit}") from None
                return float(from_si(si, unit))
            value = number
        out = float(value)
        if not math.isfinite(out):
            raise ValueError(f"must be finite, got {value!r}")
        return out
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}" if where else str(exc)) from None


def _convert(value, unit: str, dim: str):
    u = normalize_unit(unit)
    allowed = ", ".join(_DIMENSION_UNITS[dim])
    if u not in _FACTORS:
        raise ValueError(f"unknown unit {unit!r}; units for {dim.replace('_', ' ')}: {allowed}")
    got = _DIMENSION[u]
    if got != dim:
        raise ValueError(
            f"unit {unit!r} is for {got.replace('_', ' ')}, but this is "
            f"{dim.replace('_', ' ')} (units: {allowed})"
        )
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("must be finite")
    return to_si(arr, u)
