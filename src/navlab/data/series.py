"""Named arrays on one time axis: the truth of a simulated dataset and estimator results."""

from __future__ import annotations

import dataclasses
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np

from navlab.data.checks import (
    check_finite,
    check_name,
    check_params,
    check_rows,
    check_times,
    resolve_units_frames,
)
from navlab.data.errors import DatasetError
from navlab.data.stream import time_rows

__all__ = ["RESERVED_SERIES_NAMES", "Series", "Truth"]

#: Array names a :class:`Series` may not use (they are part of the layout).
RESERVED_SERIES_NAMES = frozenset({"t", "sensor_errors"})


@dataclass(eq=False)
class Series:
    """Arrays ``arrays[name]`` (time as first axis) sampled at the times ``t`` (N,) float64 s.

    Units and frames come from the naming convention (``p_EB_E`` → m in E, ``R_NB`` → "1",
    frames "NB", ``sigma_X`` as ``X``) or must be given for other names. ``attrs`` is free-form
    (e.g. ``{"stream": "dvl"}`` for innovations). NaN is refused unless ``allow_nan``; inf
    always. ``name`` is used in error messages only.
    """

    t: Any
    arrays: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    frames: dict[str, str] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    allow_nan: bool = False
    name: str = "series"
    validate: InitVar[bool] = True

    def __post_init__(self, validate: bool) -> None:
        if validate:
            self.check()

    def check(self) -> Series:
        """Validate and normalise in place; returns ``self``."""
        where = self.name
        self.t = t = check_times(self.t, where)
        if not isinstance(self.arrays, dict):
            raise DatasetError("arrays must be a dict", stream=where)
        arrays = {}
        for k, a in self.arrays.items():
            check_name(k, "array", where)
            if k == "t":
                raise DatasetError("'t' is the time axis: pass it as t, not among the arrays",
                                   stream=where, field=k)
            if k in RESERVED_SERIES_NAMES:
                raise DatasetError(f"{k!r} is a reserved name", stream=where, field=k)
            a = check_rows(a, t.shape[0], k, where)
            check_finite(a, k, where, nan_ok=bool(self.allow_nan))
            arrays[k] = a
        self.arrays = arrays
        self.units, self.frames = resolve_units_frames(
            list(arrays), dict(self.units or {}), dict(self.frames or {}), where
        )
        self.attrs = check_params(self.attrs, "attrs", where)
        self.allow_nan = bool(self.allow_nan)
        return self

    @property
    def n(self) -> int:
        return int(np.shape(self.t)[0])

    def __getattr__(self, name: str) -> Any:
        # arrays as attributes (``truth.p_EB_E``), like navlab.sim's truth objects
        arrays = self.__dict__.get("arrays")
        if not name.startswith("__") and arrays is not None and name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__} has no attribute or array {name!r}")

    def __getitem__(self, key: str) -> Any:
        return self.t if key == "t" else self.arrays[key]

    def __contains__(self, key: str) -> bool:
        return key == "t" or key in self.arrays

    def rows(self, sel: slice | np.ndarray) -> Series:
        """A copy with the samples ``sel``."""
        return dataclasses.replace(
            self, t=self.t[sel], arrays={k: v[sel] for k, v in self.arrays.items()},
            units=dict(self.units), frames=dict(self.frames), validate=False,
        )

    def slice(self, t0: float | None = None, t1: float | None = None) -> Series:
        """The samples with ``t0 <= t < t1``."""
        return self.rows(time_rows(self.t, t0, t1))


@dataclass(eq=False)
class Truth(Series):
    """The true trajectory (``n_EB_E``, ``z_EB``, ``p_EB_E``, ``R_EB``, ``R_NB``, ``v_EB_E``,
    ``omega_IB_B``, ``f_IB_B``, …: whatever is given) plus the true errors of each sensor,
    ``sensor_errors[stream] = Series(...)`` on its own time axis (usually the stream's)."""

    name: str = "truth"
    sensor_errors: dict[str, Series] = field(default_factory=dict)

    def check(self) -> Truth:
        super().check()
        if not isinstance(self.sensor_errors, dict):
            raise DatasetError("sensor_errors must be a dict of Series", stream=self.name)
        for k, s in self.sensor_errors.items():
            check_name(k, "stream", self.name)
            if not isinstance(s, Series):
                raise DatasetError(f"sensor_errors[{k!r}] must be a Series, got "
                                   f"{type(s).__name__}", stream=self.name)
        return self

    def rows(self, sel: slice | np.ndarray) -> Truth:
        out = super().rows(sel)
        return out  # sensor errors are on their own time axes: see slice()

    def slice(self, t0: float | None = None, t1: float | None = None) -> Truth:
        out = self.rows(time_rows(self.t, t0, t1))
        out.sensor_errors = {k: s.slice(t0, t1) for k, s in self.sensor_errors.items()}
        return out
