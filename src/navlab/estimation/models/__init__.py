"""Registry of aiding-measurement models: model name → factory ``(stream, **options) -> model``.

The shipped models are registered lazily by ``"module:Class"`` (imported on first use, so a
broken or missing model module only affects that model); the names are the stream kinds they
consume. Other code adds models with :func:`register_model`, e.g.
``register_model("my_sensor", MySensorModel)`` where ``MySensorModel(stream, **options)``
follows :class:`~navlab.estimation.models.base.MeasurementModel`. An unknown name is an error
listing the known names.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from navlab.estimation.models.base import Model, Nominal, Samples

__all__ = [
    "Model",
    "Nominal",
    "Samples",
    "build_model",
    "get_model",
    "model_names",
    "register_model",
]

#: The shipped models: name → "module:Class" inside this package (resolved on first use).
SHIPPED: dict[str, str] = {
    "gnss_position": "gnss:GnssPosition",
    "gnss_velocity": "gnss:GnssVelocity",
    "gnss_heading": "gnss:GnssHeading",
    "dvl": "dvl:DvlBottomTrack",
    "dvl_water": "dvl:DvlWaterTrack",
    "depth": "depth:Depth",
    "compass": "heading:Compass",
    "zupt": "zupt:Zupt",
    "usbl": "position_fix:PositionFix",
    "range": "range:Range",
}

_REGISTRY: dict[str, Callable[..., Any]] = {}


def register_model(name: str, factory: Callable[..., Any], *, replace: bool = False) -> None:
    """Register ``factory(stream, **options) -> MeasurementModel`` under ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"model name must be non-empty text, got {name!r}")
    if not callable(factory):
        raise TypeError(f"model {name!r}: factory must be callable, got {type(factory).__name__}")
    if name in _REGISTRY and not replace and _REGISTRY[name] is not factory:
        raise ValueError(f"model {name!r} is already registered (pass replace=True)")
    _REGISTRY[name] = factory


def model_names() -> list[str]:
    """Names of all registered and shipped models."""
    return sorted(set(_REGISTRY) | set(SHIPPED))


def get_model(name: str) -> Callable[..., Any]:
    """The factory registered as ``name``; ``KeyError`` listing the known names."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name not in SHIPPED:
        raise KeyError(f"unknown measurement model {name!r}; known models: "
                       f"{', '.join(model_names())}")
    mod, attr = SHIPPED[name].split(":")
    module = importlib.import_module(f"{__name__}.{mod}")
    try:
        factory = getattr(module, attr)
    except AttributeError:
        raise KeyError(f"measurement model {name!r}: {module.__name__} has no {attr!r}") from None
    _REGISTRY[name] = factory
    return factory


def build_model(name: str, stream: Any, **options: Any) -> Any:
    """Construct model ``name`` for ``stream`` with ``options``; checks the protocol."""
    model = get_model(name)(stream, **options)
    if not isinstance(model, Model):
        raise TypeError(f"model {name!r} for stream {getattr(stream, 'name', stream)!r} is not a "
                        "navlab.estimation.models.Model (columns, nominals, blocks, kernel)")
    return model
