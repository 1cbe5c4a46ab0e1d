"""Shared validation helpers: times, per-sample arrays, units/frames and free-form parameters.

All raise :class:`~navlab.data.errors.DatasetError` naming the stream, field and first row.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from navlab.data.errors import DatasetError
from navlab.data.fields import default_unit_frame, same_unit

__all__ = ["check_name", "check_params", "check_times", "first_row", "resolve_units_frames"]


def check_name(name: Any, what: str, stream: str | None = None) -> str:
    """A group/array name: non-empty string without '/'."""
    if not isinstance(name, str) or not name or "/" in name or name in (".", ".."):
        raise DatasetError(f"invalid {what} name {name!r} (non-empty text without '/')",
                           stream=stream)
    return name


def first_row(bad: np.ndarray) -> int:
    """Index of the first row (first axis) where the boolean array ``bad`` has any True."""
    if bad.ndim > 1:
        bad = bad.reshape(bad.shape[0], -1).any(axis=1)
    return int(np.argmax(bad))


def check_times(t: Any, stream: str | None, *, monotonic: bool = True) -> np.ndarray:
    """``t`` as a float64 (N,) array of finite, strictly increasing seconds."""
    t = np.asarray(t)
    if t.ndim != 1:
        raise DatasetError(f"times must have shape (N,), got {t.shape}", stream=stream, field="t")
    if t.dtype.kind not in "iuf":
        raise DatasetError(f"times must be real numbers, got dtype {t.dtype}", stream=stream,
                           field="t")
    if t.dtype != np.float64:
        t = t.astype(np.float64)
    bad = ~np.isfinite(t)
    if bad.any():
        i = first_row(bad)
        raise DatasetError(f"time is {t[i]} (times must be finite)", stream=stream, field="t",
                           row=i)
    if monotonic and t.size > 1:
        d = np.diff(t)
        if (d <= 0).any():
            i = int(np.argmax(d <= 0)) + 1
            what = "duplicates" if d[i - 1] == 0 else "is before"
            raise DatasetError(
                f"t={t[i]!r} {what} row {i - 1} (t={t[i - 1]!r}); times must be strictly "
                "increasing — fix with navlab.data.repair_time(stream, policy='sort' or "
                "'drop_duplicates')",
                stream=stream, field="t", row=i,
            )
    return t


def check_rows(a: Any, n: int, name: str, stream: str | None, kinds: str = "biuf") -> np.ndarray:
    """``a`` as an ndarray with ``n`` rows on its first axis and a numeric dtype."""
    a = np.asarray(a)
    if a.ndim == 0:
        raise DatasetError("must have a time axis (shape (N, ...)), got a scalar",
                           stream=stream, field=name)
    if a.dtype.kind not in kinds:
        raise DatasetError(f"dtype {a.dtype} is not allowed here (allowed kinds: {kinds})",
                           stream=stream, field=name)
    if a.shape[0] != n:
        raise DatasetError(f"has {a.shape[0]} rows but t has {n}", stream=stream, field=name)
    return a


def check_finite(a: np.ndarray, name: str, stream: str | None, *, nan_ok: bool = False,
                 nan_mask: np.ndarray | None = None) -> None:
    """No inf anywhere; NaN only if ``nan_ok`` or where ``nan_mask`` is True."""
    if a.dtype.kind != "f":
        return
    bad = np.isinf(a)
    if not nan_ok:
        nan = np.isnan(a)
        if nan_mask is not None:
            nan &= ~nan_mask
        bad |= nan
    if bad.any():
        i = first_row(bad)
        v = a[i][bad[i]] if a.ndim > 1 else a[i]
        v = np.ravel(v)[0]
        allowed = "inf is never allowed" if nan_ok or np.isinf(v) else (
            "NaN is allowed only in measurement fields of aiding streams (a missing component)"
        )
        raise DatasetError(f"non-finite value {v} ({allowed})", stream=stream, field=name, row=i)


def resolve_units_frames(
    names: list[str],
    units: Mapping[str, str],
    frames: Mapping[str, str],
    stream: str | None,
) -> tuple[dict[str, str], dict[str, str]]:
    """Complete units and frames for ``names`` from the naming convention; check given ones.

    A name with a known SI unit must not be given another unit (navlab stores SI); a name with
    no implied unit must have one given.
    """
    for which, d in (("units", units), ("frames", frames)):
        for k in d:
            if k not in names:
                raise DatasetError(f"{which} given for {k!r}, which is not a field "
                                   f"(fields: {', '.join(names)})", stream=stream, field=k)
    out_u: dict[str, str] = {}
    out_f: dict[str, str] = {}
    for name in names:
        default = default_unit_frame(name)
        u, fr = units.get(name), frames.get(name)
        if u is not None and not isinstance(u, str):
            raise DatasetError(f"unit must be text, got {u!r}", stream=stream, field=name)
        if fr is not None and not isinstance(fr, str):
            raise DatasetError(f"frame must be text, got {fr!r}", stream=stream, field=name)
        if default is not None:
            du, df = default
            if u is not None and not same_unit(u, du):
                raise DatasetError(
                    f"unit {u!r}, but navlab stores this field in {du!r} (SI); convert at "
                    "import with navlab.units.to_si",
                    stream=stream, field=name,
                )
            if fr is not None and df and fr != df:
                raise DatasetError(f"frame {fr!r}, but the name implies frame {df!r}",
                                   stream=stream, field=name)
            out_u[name] = du
            out_f[name] = fr if fr is not None else df
        else:
            if u is None:
                raise DatasetError(
                    f"no unit known for this name; give it, e.g. units={{{name!r}: 'm'}}",
                    stream=stream, field=name,
                )
            out_u[name] = u
            out_f[name] = fr or ""
    return out_u, out_f


_SCALARS = (str, bool, int, float, np.bool_, np.integer, np.floating)


def check_params(params: Any, where: str, stream: str | None = None) -> dict[str, Any]:
    """Free-form parameters: None, str/int/float/bool, lists of them, numeric arrays, dicts.

    Lists of numbers (also nested, e.g. a 3×3 list) become numpy arrays; lists of text stay.
    """
    if not isinstance(params, Mapping):
        raise DatasetError(f"must be a dict, got {type(params).__name__}", stream=stream,
                           field=where)
    out: dict[str, Any] = {}
    for k, v in params.items():
        key = f"{where}.{k}"
        if not isinstance(k, str) or not k or "/" in k:
            raise DatasetError(f"invalid key {k!r} (non-empty text without '/')", stream=stream,
                               field=where)
        if v is None:
            out[k] = None
        elif isinstance(v, Mapping):
            out[k] = check_params(v, key, stream)
        elif isinstance(v, _SCALARS):
            if isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_) and \
                    not -(2**63) <= int(v) < 2**63:
                raise DatasetError(f"integer {v} does not fit int64; store it as text",
                                   stream=stream, field=key)
            out[k] = v
        elif isinstance(v, list | tuple | np.ndarray):
            if isinstance(v, list | tuple) and v and all(isinstance(x, str) for x in v):
                out[k] = list(v)
                continue
            try:
                a = np.asarray(v)
            except ValueError:
                raise DatasetError("ragged lists are not storable", stream=stream,
                                   field=key) from None
            if a.dtype.kind not in "biuf":
                raise DatasetError(f"array of dtype {a.dtype} is not storable (numbers or a "
                                   "list of text only)", stream=stream, field=key)
            out[k] = a
        else:
            raise DatasetError(f"value of type {type(v).__name__} is not storable (None, "
                               "text, numbers, bools, lists, numeric arrays or dicts)",
                               stream=stream, field=key)
    return out
