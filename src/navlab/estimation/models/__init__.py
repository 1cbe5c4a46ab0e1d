"""Measurement models by name: a sensor kind's model (:mod:`navlab.sensors`) or a registered one.

A model's name in an estimator configuration is the stream kind it consumes: ``get_model(kind)``
returns the model of that :class:`navlab.sensors.SensorKind` (``"module:Class"``, imported on
first use, so a broken or missing model module only affects that model). Other code adds
models with :func:`register_model`, e.g. ``register_model("my_sensor", MySensorModel)`` where
``MySensorModel(stream, **options)`` follows
:class:`~navlab.estimation.models.base.Model`; a registered name takes precedence
over a kind's model. An unknown name is an error listing the known names.

:func:`configured_model` is the boundary between a configuration and the models: it builds a
model from the ``streams.<name>`` section and reports every problem with the options under
their configuration key (``streams.dvl.options.lever_arm: unknown option …``,
``streams.dvl.options.scale_sigma: expected a number or 3 numbers, got [1, 2]``), learning the
option names from the model's signature and the accepted shapes from the model itself. An
option whose dimension the model declares (``Model.option_dims``) takes a unit, as scenario
values do (``sigma: 0.05 m``, ``bias_sigma: [2 mm/s, 2 mm/s, 2 mm/s]``; a bare number is SI);
the other options (PSDs, counts, names) are plain numbers in SI.
"""

from __future__ import annotations

import difflib
import inspect
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from navlab.estimation.models.base import Model, Nominal, Samples

__all__ = [
    "Model",
    "Nominal",
    "Samples",
    "build_model",
    "configured_model",
    "get_model",
    "model_names",
    "option_dims",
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


# --------------------------------------------------------------------------- configured models


def _option_parameters(factory: Callable[..., Any]) -> dict[str, inspect.Parameter] | None:
    """The keyword options of ``factory(stream, **options)`` by name (a class: its ``__init__``
    and, through ``**kwargs``, those of its bases), or ``None`` if it takes any keyword."""
    if isinstance(factory, type):
        inits = [c.__dict__["__init__"] for c in factory.__mro__
                 if "__init__" in c.__dict__ and c is not object]
        skip = 2  # self, stream
    else:
        inits, skip = [factory], 1
    out: dict[str, inspect.Parameter] = {}
    for init in inits:
        try:
            params = list(inspect.signature(init).parameters.values())[skip:]
        except (TypeError, ValueError):  # no signature: cannot check
            return None
        for p in params:
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
                out.setdefault(p.name, p)
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            return out
    return None


def option_dims(factory: Callable[..., Any]) -> dict[str, str]:
    """The dimension of each option of ``factory`` that takes a unit (``Model.option_dims``
    merged over the class hierarchy, subclasses last)."""
    out: dict[str, str] = {}
    for c in reversed(getattr(factory, "__mro__", (factory,))):
        out.update(vars(c).get("option_dims", {}) if hasattr(c, "__dict__") else {})
    return out


def _has_text(value: Any) -> bool:
    if isinstance(value, str):
        return True
    if isinstance(value, Mapping):
        return any(_has_text(v) for v in value.values())
    return isinstance(value, list | tuple) and any(_has_text(v) for v in value)


def _with_units(value: Any, dim: str, where: str) -> Any:
    """An option value with units → SI (a mapping of ids to values: each value)."""
    from navlab.units import parse_quantity

    if value is None or isinstance(value, bool) or not _has_text(value):
        return value  # a bare number is SI: passed on as written
    if isinstance(value, Mapping) and set(value) != {"value", "unit"}:
        return {k: _with_units(v, dim, f"{where}.{k}") for k, v in value.items()}
    out = parse_quantity(value, dim, where=where)
    return out.tolist() if isinstance(out, np.ndarray) else out


def _numeric(v: Any) -> bool:
    if isinstance(v, bool):
        return False
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return False
    return a.dtype.kind == "f"


_CANDIDATES = (1.0, *(np.ones(k) for k in range(1, 7)))  # values tried for a shape

def _describe(shapes: list[tuple[int, ...]]) -> str:
    words = []
    for sh in shapes:
        if sh == () or (sh == (1,) and () in shapes):
            w = "a number"
        elif len(sh) == 1:
            w = f"{sh[0]} numbers"
        else:
            w = f"a {'x'.join(map(str, sh))} matrix"
        if w not in words:
            words.append(w)
    return " or ".join(words)


def _clean(msg: str, factory: Callable[..., Any], option: str | None = None) -> str:
    """A model's message without the internals it starts with (class name, block name)."""
    names = [c.__name__ for c in getattr(factory, "__mro__", [factory])] + \
        [getattr(factory, "__name__", "")]
    for n in filter(None, names):
        msg = re.sub(rf"^{re.escape(n)}(\.{re.escape(option or '')}\b)?[:.]?\s*", "", msg)
    msg = re.sub(r"^block '[^']*':\s*", "", msg)
    return msg


def _try(factory: Callable[..., Any], stream: Any, options: Mapping[str, Any]
         ) -> Exception | None:
    try:
        factory(stream, **options)
    except (ValueError, TypeError, IndexError, KeyError) as exc:
        return exc
    return None


def _shape_problem(factory: Callable[..., Any], stream: Any, options: Mapping[str, Any],
                   key: str, k: str) -> str | None:
    """``<key>.<k>: expected …`` if option ``k`` has a shape (or type) the model refuses but
    another shape would do (found by trying numbers of each shape), else ``None``."""
    v = options[k]
    if not (_numeric(v) or isinstance(v, str | dict)):
        return None
    ok = [np.shape(c) for c in _CANDIDATES if _try(factory, stream, {**options, k: c}) is None]
    if not ok or (_numeric(v) and np.shape(v) in ok):
        return None
    hint = ""
    if isinstance(v, str) and re.match(r"^\s*[-+.\d]", v):
        hint = " (this option is a plain number in SI units)"
    return f"{key}.{k}: expected {_describe(ok)}, got {v!r}{hint}"


def _option_problem(factory: Callable[..., Any], stream: Any, options: Mapping[str, Any],
                    key: str, exc: Exception) -> str:
    """Why ``factory(stream, **options)`` failed with ``exc``, as ``<key>[.<option>]: …``: the
    option that fails alone (or the one to leave out), by its shape or the model's message."""
    culprit = [k for k in options if _try(factory, stream, {k: options[k]}) is not None]
    if len(culprit) != 1:  # an option wrong only with the others: the one to leave out
        culprit = [k for k in options
                   if _try(factory, stream, {j: v for j, v in options.items() if j != k}) is None]
    for k in culprit:
        msg = _shape_problem(factory, stream, options, key, k)
        if msg is not None:
            return msg
    if len(culprit) == 1:
        k = culprit[0]
        err = _try(factory, stream, {k: options[k]}) or exc
        return f"{key}.{k}: {_clean(str(err), factory, k)}"
    return f"{key}: {_clean(str(exc), factory)}"


def configured_model(name: str, stream: Any, options: Mapping[str, Any], key: str) -> Any:
    """Model ``name`` for ``stream`` built from a configuration's ``options``; ``key`` is the
    configuration key of the stream section (``streams.dvl``).

    Raises :class:`~navlab.errors.ConfigError` naming the key: ``<key>.model`` for
    an unknown model, ``<key>`` when the model does not fit the stream (its kind), and
    ``<key>.options.<option>`` for an unknown option (the known ones listed), a value of the
    wrong shape or type (the accepted shapes, learnt by trying them on the model) or a value
    the model refuses (its own message). An error the options do not cause is not caught."""
    from navlab.earth import ELLIPSOIDS
    from navlab.errors import ConfigError

    try:
        factory = get_model(name)
    except KeyError as exc:
        raise ConfigError(f"{key}.model: {exc.args[0]}") from None
    where = f"{key}.options"
    if not isinstance(options, Mapping):
        raise ConfigError(f"{where}: expected a mapping of option names to values, got "
                          f"{options!r}")
    params = _option_parameters(factory)
    opts = dict(options)
    if params is not None:
        unknown = [k for k in opts if k not in params]
        if unknown:
            lines = []
            for k in unknown:
                close = difflib.get_close_matches(k, params, n=1)
                maybe = f" — did you mean {close[0]!r}?" if close else ""
                lines.append(f"{where}.{k}: unknown option of model {name!r}{maybe}")
            raise ConfigError("\n".join(lines) + f"\n  options of {name!r}: "
                              f"{', '.join(params) or 'none'}")
        for k, v in opts.items():
            ann = str(params[k].annotation)
            if "Ellipsoid" in ann and isinstance(v, str):
                if v.upper() not in ELLIPSOIDS:
                    raise ConfigError(f"{where}.{k}: unknown ellipsoid {v!r}; known: "
                                      "WGS84, GRS80, WGS72")
                opts[k] = ELLIPSOIDS[v.upper()]
            elif "Sequence[str]" in ann and isinstance(v, str):
                raise ConfigError(f"{where}.{k}: expected a list of names, e.g. [{v}], got "
                                  f"{v!r}")
    dims = option_dims(factory)
    for k, v in opts.items():
        if k in dims:
            try:
                opts[k] = _with_units(v, dims[k], f"{where}.{k}")
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
        elif params is not None and k in params and _has_text(v) and re.search(
                r"float|int|ArrayLike", str(params[k].annotation)) and \
                "str" not in str(params[k].annotation):
            raise ConfigError(f"{where}.{k}: got {v!r}; this option is a plain number in SI "
                              "units (it takes no unit)")
    try:
        return build_model(name, stream, **opts)
    except (ValueError, TypeError, IndexError, KeyError) as exc:
        if _try(factory, stream, opts) is None:  # not the construction: the protocol check
            raise
        bare = _try(factory, stream, {})
        if type(bare) is type(exc) and str(bare) == str(exc):  # not the options' fault
            if not isinstance(exc, ValueError):
                raise
            raise ConfigError(f"{key}: model {name!r}: {_clean(str(exc), factory)}") from None
        raise ConfigError(_option_problem(factory, stream, opts, where, exc)) from None
