"""Stream kinds by name: those of the sensor registry (:mod:`navlab.sensors`, one module per
sensor kind) plus ``generic``, which accepts any field.

The field specifications (:class:`~navlab.data.fields.KindSpec`,
:class:`~navlab.data.fields.FieldSpec`) and the units implied by field names are in
:mod:`navlab.data.fields`, which the registry builds on; this module is the data layer's way in
to the registry (stream validation asks :func:`get_kind`).
"""

from __future__ import annotations

from navlab import sensors
from navlab.data.fields import GENERIC, KindSpec

__all__ = [
    "get_kind",
    "kinds",
    "register_kind",
]


def register_kind(spec: KindSpec, *, replace: bool = False) -> KindSpec:
    """Add a stream kind without simulator or model (``replace=True`` to redefine one): a
    :class:`navlab.sensors.SensorKind` with ``spec``'s fields. Register a whole sensor kind
    with :func:`navlab.sensors.register`."""
    if spec.name == GENERIC.name or spec.open:
        raise ValueError("the open kind is 'generic'; a registered kind lists its fields")
    sensors.register(sensors.SensorKind(spec.name, spec.description, spec.required,
                                        spec.optional, spec.measurement), replace=replace)
    return spec


def get_kind(name: str) -> KindSpec:
    """The :class:`KindSpec` called ``name``; ``KeyError`` listing the known kinds."""
    if name == GENERIC.name:
        return GENERIC
    try:
        return sensors.get(name).stream
    except KeyError as e:
        if sensors.renamed_kind(name):
            raise KeyError(e.args[0]) from None
        raise KeyError(
            f"unknown stream kind {name!r}; known kinds: {', '.join(sorted(kinds()))} "
            "(use 'generic' or navlab.sensors.register)"
        ) from None


def kinds() -> dict[str, KindSpec]:
    """Every stream kind: name → :class:`KindSpec` (the sensor kinds and ``generic``)."""
    return {n: k.stream for n, k in sensors.kinds().items()} | {GENERIC.name: GENERIC}
