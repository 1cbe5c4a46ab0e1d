"""How an estimated block or an innovation is shown: its name, component names and datasheet
display unit (converted from SI only here, with :mod:`navlab.units`).

Two small tables a sensor registry can later supply per kind: :data:`BLOCK_DISPLAY` (block
name or ``<stream>.<suffix>`` → what it is and its unit) and :data:`INNOVATION_AXES` (stream
kind → frame, component names, unit). Other registered kinds are shown in the SI unit of
their measurement field (from its name); unknown blocks in SI with the result's component
names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from navlab import units

__all__ = ["BLOCK_DISPLAY", "INNOVATION_AXES", "Display", "block_display", "innovation_display",
           "pretty_unit", "stream_kinds"]

_PRETTY = {"deg": "°", "deg/h": "°/h", "deg/s": "°/s", "ug": "µg", "1": "-"}


def pretty_unit(unit: str) -> str:
    """A unit as printed on an axis: ``deg/h`` → ``°/h``, ``ug`` → ``µg``."""
    return _PRETTY.get(unit, unit)


#: Block name (IMU) or ``<stream>.<suffix>`` → (what, display unit; per kind for ``bias``).
BLOCK_DISPLAY: dict[str, tuple[str, str | Mapping[str | None, str]]] = {
    "gyro_bias": ("gyro bias", "deg/h"),
    "accel_bias": ("accel bias", "ug"),
    "gyro_scale": ("gyro scale factor", "ppm"),
    "accel_scale": ("accel scale factor", "ppm"),
    "gyro_misalignment": ("gyro misalignment", "arcsec"),
    "accel_misalignment": ("accel misalignment", "arcsec"),
    ".scale": ("scale factor", "%"),
    ".bias": ("bias", {None: "1", "dvl_bottom_track": "mm/s", "dvl_water_track": "mm/s",
                       "depth": "m", "compass": "deg", "gnss_heading": "deg",
                       "gnss_velocity": "m/s", "gnss_position": "m", "usbl": "m",
                       "range": "m"}),
    ".misalignment": ("misalignment", "deg"),
    ".v_EW_N": ("sea current", "m/s"),
    ".transponder": ("transponder position error", "m"),
}

#: Stream kind → (frame the residual is shown in, component names, display unit). ``"N"``:
#: the residual and S are in E and are rotated to north-east-down at the filter position.
INNOVATION_AXES: dict[str, tuple[str | None, tuple[str, ...], str]] = {
    "gnss_position": ("N", ("north", "east", "down"), "m"),
    "usbl": ("N", ("north", "east", "down"), "m"),
    "gnss_velocity": ("N", ("v north", "v east", "v down"), "m/s"),
    "zupt": ("N", ("v north", "v east", "v down"), "m/s"),
    "dvl_bottom_track": (None, ("v_ES_S x", "v_ES_S y", "v_ES_S z"), "mm/s"),
    "dvl_water_track": (None, ("v_WS_S x", "v_WS_S y", "v_WS_S z"), "mm/s"),
    "depth": (None, ("depth",), "m"),
    "compass": (None, ("heading",), "deg"),
    "gnss_heading": (None, ("heading",), "deg"),
    "range": (None, ("range",), "m"),
}


@dataclass(frozen=True)
class Display:
    """``title`` of the figure, one axis ``labels`` per component (with the unit) and the
    factor ``scale`` from SI to the display unit."""

    title: str
    labels: tuple[str, ...]
    unit: str
    scale: float

    def __call__(self, x: Any) -> Any:
        return np.asarray(x, dtype=float) * self.scale


def _measurement(kind: str | None) -> tuple[str, str] | None:
    """(field, SI unit) of a registered kind's first measurement field (unit from its name)."""
    if not kind:
        return None
    from navlab.data.fields import default_unit_frame
    from navlab.data.kinds import get_kind

    try:
        spec = get_kind(kind)
    except KeyError:
        return None
    if not spec.measurement:
        return None
    uf = default_unit_frame(spec.measurement[0])
    return spec.measurement[0], (uf[0] if uf else "SI")


def _factor(unit: str) -> float:
    return 1.0 if unit in ("1", "SI") else 1.0 / units.unit_factor(unit)


def _labels(what: str, comps: Sequence[str], unit: str) -> tuple[str, ...]:
    u = pretty_unit(unit)
    if len(comps) == 1:
        return (f"{what} [{u}]",)
    return tuple(f"{what} {c} [{u}]" for c in comps)


def block_display(block: str, components: Sequence[str] | None, n: int,
                  kind: str | None = None) -> Display:
    """Display of estimator block ``block`` with ``n`` components (names from the result's
    ``blocks`` or x, y, z …) for a stream of ``kind`` (``None``: unknown)."""
    comps = list(components or [])
    if len(comps) != n:
        comps = list("xyz") if n == 3 else [str(i) for i in range(n)]
    stream, _, suffix = block.rpartition(".")
    key = block if block in BLOCK_DISPLAY else next(
        (k for k in BLOCK_DISPLAY if k.startswith(".") and suffix.startswith(k[1:])), None)
    if key is None:
        return Display(block, _labels(block, comps, "SI"), "SI", 1.0)
    what, unit = BLOCK_DISPLAY[key]
    if not isinstance(unit, str):  # per kind; another kind: its measurement's SI unit
        meas = _measurement(kind)
        unit = unit.get(kind) or (meas[1] if meas else unit[None])
    if stream:
        what = f"{stream} {what}"
        if suffix.startswith("transponder"):
            what = f"{stream} {suffix} position error"
    return Display(what, _labels(what, comps, unit), unit, _factor(unit))


def innovation_display(stream: str, kind: str | None, m: int) -> tuple[str | None, Display]:
    """Frame (``"N"`` or ``None``) and display of the innovations of ``stream``."""
    spec = INNOVATION_AXES.get(kind or "")
    if spec is None or len(spec[1]) != m:  # another kind: named after its measurement field
        meas = _measurement(kind)
        name, unit = (meas[0], meas[1]) if meas else ("residual", "SI")
        comps = (name,) if m == 1 else tuple(f"{name} {c}" for c in (
            "xyz" if m == 3 else [str(i) for i in range(m)]))
        return None, Display(stream, _labels(stream, comps, unit), unit, 1.0)
    frame, comps, unit = spec
    return frame, Display(stream, _labels(f"{stream}", comps, unit), unit, _factor(unit))


def stream_kinds(result: Any, dataset: Any = None) -> dict[str, str]:
    """Stream name → kind: from the dataset when given, else the model names of the result's
    configuration (shipped models are named after their kind)."""
    out: dict[str, str] = {}
    text = getattr(result, "config_text", "") or ""
    if text:
        import yaml

        try:
            cfg = yaml.safe_load(text) or {}
        except yaml.YAMLError:
            cfg = {}
        streams = cfg.get("streams") if isinstance(cfg, dict) else None
        for name, sc in (streams or {}).items():
            if isinstance(sc, dict) and isinstance(sc.get("model"), str):
                out[str(name)] = sc["model"]
    for name, s in (getattr(dataset, "streams", None) or {}).items():
        out[name] = s.kind
    return out
