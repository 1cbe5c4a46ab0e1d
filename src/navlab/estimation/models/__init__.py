"""Measurement models by name: a sensor kind's model (:mod:`navlab.sensors`) or a registered one.

A model's name in an estimator configuration is the stream kind it consumes: ``get_model(kind)``
returns the model of that :class:`navlab.sensors.SensorKind` (``"module:Class"``, imported on
first use, so a broken or missing model module only affects that model). Other code adds
models with :func:`register_model`, e.g. ``register_model("my_sensor", MySensorModel)`` where
``MySensorModel(stream, **options)`` follows
:class:`~navlab.estimation.models.base.Model`; a registered name takes precedence
over a kind's model. An unknown name is an error listing the known names.
"""

from __future__ import annotations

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

_REGISTRY: dict[str, Callable[..., Any]] = {}


def register_model(name: str, factory: Callable[..., Any], *, replace: bool = False) -> None:
    """Register ``factory(stream, **options) -> Model`` under ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"model name must be non-empty text, got {name!r}")
    if not callable(factory):
        raise TypeError(f"model {name!r}: factory must be callable, got {type(factory).__name__}")
    if name in _REGISTRY and not replace and _REGISTRY[name] is not factory:
        raise ValueError(f"model {name!r} is already registered (pass replace=True)")
    _REGISTRY[name] = factory


def model_names() -> list[str]:
    """Names of all registered models and of the sensor kinds that have one."""
    from navlab import sensors

    return sorted(set(_REGISTRY) | {k for k, s in sensors.kinds().items() if s.model})


def get_model(name: str) -> Callable[..., Any]:
    """The factory registered as ``name``, else the model of sensor kind ``name``;
    ``KeyError`` listing the known names."""
    from navlab import sensors

    if name in _REGISTRY:
        return _REGISTRY[name]
    known = sensors.kinds()
    if name not in known or known[name].model is None:
        new = sensors.renamed_kind(name)
        if new:
            raise KeyError(f"measurement model {name!r} is now called {new!r}: write model: "
                           f"{new}")
        raise KeyError(f"unknown measurement model {name!r}; known models: "
                       f"{', '.join(model_names())}")
    return known[name].model_factory()


def build_model(name: str, stream: Any, **options: Any) -> Any:
    """Construct model ``name`` for ``stream`` with ``options``; checks the protocol."""
    model = get_model(name)(stream, **options)
    if not isinstance(model, Model):
        raise TypeError(f"model {name!r} for stream {getattr(stream, 'name', stream)!r} is not a "
                        "navlab.estimation.models.Model (columns, nominals, blocks, kernel)")
    return model
