"""A named measurement stream: times, value fields, per-sample σ/covariance, quality, mounting.

Validation (on construction unless ``validate=False``) raises
:class:`~navlab.data.errors.DatasetError` naming the stream, field and first offending row.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np

from navlab.data.checks import (
    check_finite,
    check_name,
    check_params,
    check_rows,
    check_times,
    first_row,
    resolve_units_frames,
)
from navlab.data.errors import DatasetError
from navlab.data.kinds import get_kind

__all__ = ["ORTHONORMAL_TOL", "Stream", "repair_time"]

log = logging.getLogger("navlab.data")

#: Largest allowed |R_BS R_BSᵀ − I| element.
ORTHONORMAL_TOL = 1e-6
_SYM_TOL = 1e-9


def _width(a: Any) -> int:
    return int(np.prod(np.shape(a)[1:], dtype=np.int64))


@dataclass(eq=False)
class Stream:
    """One sensor's measurements on the dataset clock.

    name, kind: stream name and sensor kind (see :mod:`navlab.data.kinds`).
    t: (N,) float64 s, strictly increasing.
    fields: value arrays with time as the first axis, e.g. ``dtheta`` (N,3) rad in S.
    sigma: (N,k) 1-σ per component, or cov: (N,k,k) covariance, of the measurement vector — the
        concatenation of ``sigma_fields`` (default: the kind's measurement fields), same units.
    quality: (N,) integer: 0 = invalid, > 0 valid with a kind-specific level (GNSS: NMEA fix
        quality); rows are never dropped because of it.
    units, frames: per field; completed from the naming convention (SI only).
    R_BS: (3,3) sensor mounting, orthonormal with det +1 (``x_B = R_BS @ x_S``).
    p_BS_B: (3,) m lever arm from the body origin to the sensor, in B.
    params: free-form parameters (e.g. IMU error model): text, numbers, arrays, nested dicts.
    """

    name: str
    kind: str
    t: Any
    fields: dict[str, Any] = field(default_factory=dict)
    sigma: Any = None
    cov: Any = None
    quality: Any = None
    units: dict[str, str] = field(default_factory=dict)
    frames: dict[str, str] = field(default_factory=dict)
    R_BS: Any = None
    p_BS_B: Any = None
    params: dict[str, Any] = field(default_factory=dict)
    sigma_fields: tuple[str, ...] | None = None
    validate: InitVar[bool] = True

    def __post_init__(self, validate: bool) -> None:
        if self.R_BS is None:
            self.R_BS = np.eye(3)
        if self.p_BS_B is None:
            self.p_BS_B = np.zeros(3)
        if self.sigma_fields is not None:
            self.sigma_fields = tuple(self.sigma_fields)
        if validate:
            self.check()

    # ------------------------------------------------------------------ validation
    def check(self) -> Stream:
        """Validate and normalise in place (arrays, units, frames); returns ``self``."""
        name = check_name(self.name, "stream")
        try:
            spec = get_kind(self.kind)
        except KeyError as e:
            raise DatasetError(str(e.args[0]), stream=name) from None
        self.t = t = check_times(self.t, name)
        n = t.shape[0]
        if not isinstance(self.fields, dict):
            raise DatasetError("fields must be a dict of arrays", stream=name)
        fields: dict[str, np.ndarray] = {}
        for fname, a in self.fields.items():
            check_name(fname, "field", name)
            if fname == "t":
                raise DatasetError("'t' is the time axis, not a field", stream=name, field="t")
            fields[fname] = check_rows(a, n, fname, name)
        self.fields = fields
        old = [f for f in fields if f in spec.renamed and f not in spec.specs]
        if old:
            raise DatasetError(f"field {old[0]!r} of kind '{spec.name}' is now called "
                               f"{spec.renamed[old[0]]!r}", stream=name, field=old[0])
        missing = [f for f in spec.required_names if f not in fields]
        if missing:
            raise DatasetError(
                f"missing required field(s) {', '.join(missing)} for kind '{spec.name}' "
                f"(required: {', '.join(spec.required_names)}; got: {', '.join(fields) or '-'})",
                stream=name, field=missing[0],
            )
        if not spec.open:
            unknown = [f for f in fields if f not in spec.specs]
            if unknown:
                raise DatasetError(
                    f"unknown field for kind '{spec.name}'; allowed: {', '.join(spec.specs)} "
                    "(use kind 'generic' or navlab.data.register_kind)",
                    stream=name, field=unknown[0],
                )
        if self.sigma_fields is not None:
            sf = self.sigma_fields
        elif self.sigma is not None or self.cov is not None:
            sf = spec.measurement
        else:
            sf = ()
        for f in sf:
            if f not in fields:
                raise DatasetError(f"sigma_fields names {f!r}, which is not a field",
                                   stream=name, field=f)
        if (self.sigma is not None or self.cov is not None) and not sf:
            raise DatasetError("sigma/cov given but no sigma_fields say which fields they refer"
                               " to", stream=name, field="sigma")
        self.sigma_fields = tuple(sf) if (sf or self.sigma_fields is not None) else None
        measured = set(sf)
        for fname, a in fields.items():
            fs = spec.specs.get(fname)
            nan_ok = fs.nan_ok if fs is not None else fname in measured
            if fs is not None:
                if a.shape[1:] != fs.shape:
                    want = "(N,)" if not fs.shape else f"(N, {', '.join(map(str, fs.shape))})"
                    raise DatasetError(f"shape {a.shape}, expected {want}", stream=name,
                                       field=fname)
                if fs.dtype == "f" and a.dtype.kind != "f":
                    raise DatasetError(f"must be floating point, got {a.dtype}", stream=name,
                                       field=fname)
                if fs.dtype == "i" and a.dtype.kind not in "iu":
                    raise DatasetError(f"must be integer, got {a.dtype}", stream=name,
                                       field=fname)
            check_finite(a, fname, name, nan_ok=nan_ok)
            if fs is not None and fs.positive:
                bad = ~(a > 0)
                if bad.any():
                    i = first_row(bad)
                    raise DatasetError(f"must be > 0, got {np.ravel(a[i])[0]}", stream=name,
                                       field=fname, row=i)
        self.units, self.frames = resolve_units_frames(
            list(fields), dict(self.units or {}), dict(self.frames or {}), name
        )
        self._check_uncertainty(n, name, sf)
        if self.quality is not None:
            q = check_rows(self.quality, n, "quality", name, kinds="iu")
            if q.ndim != 1:
                raise DatasetError(f"shape {q.shape}, expected (N,)", stream=name, field="quality")
            self.quality = q
        self._check_mounting(name)
        self.params = check_params(self.params, "params", name)
        return self

    def _missing(self, sf: Sequence[str]) -> np.ndarray:
        n = self.t.shape[0]
        cols = [np.isnan(self.fields[f]).reshape(n, _width(self.fields[f]))
                if self.fields[f].dtype.kind == "f"
                else np.zeros((n, _width(self.fields[f])), bool) for f in sf]
        return np.concatenate(cols, axis=1) if cols else np.zeros((n, 0), bool)

    def _check_uncertainty(self, n: int, name: str, sf: Sequence[str]) -> None:
        if self.sigma is not None and self.cov is not None:
            raise DatasetError("give either sigma or cov, not both", stream=name, field="sigma")
        if self.sigma is None and self.cov is None:
            return
        k = sum(_width(self.fields[f]) for f in sf)
        missing = self._missing(sf)
        if self.sigma is not None:
            s = check_rows(self.sigma, n, "sigma", name, kinds="f")
            if s.shape[1:] != (k,):
                raise DatasetError(f"shape {s.shape}, expected (N, {k}) for "
                                   f"{' + '.join(sf)}", stream=name, field="sigma")
            check_finite(s, "sigma", name, nan_mask=missing)
            bad = s < 0
            if bad.any():
                i = first_row(bad)
                raise DatasetError(f"negative σ {s[i][bad[i]][0]}", stream=name, field="sigma",
                                   row=i)
            self.sigma = s
        else:
            c = check_rows(self.cov, n, "cov", name, kinds="f")
            if c.shape[1:] != (k, k):
                raise DatasetError(f"shape {c.shape}, expected (N, {k}, {k}) for "
                                   f"{' + '.join(sf)}", stream=name, field="cov")
            allowed = missing[:, :, None] | missing[:, None, :]
            check_finite(c, "cov", name, nan_mask=allowed)
            if n and k:
                cc = np.where(allowed, 0.0, c)
                idx = np.arange(k)
                cc[:, idx, idx] = np.where(missing, 1.0, cc[:, idx, idx])
                diag = cc[:, idx, idx]
                if (diag < 0).any():
                    i = first_row(diag < 0)
                    raise DatasetError("negative variance on the diagonal", stream=name,
                                       field="cov", row=i)
                scale = np.maximum(diag.max(axis=1), np.finfo(float).tiny)
                asym = np.abs(cc - np.swapaxes(cc, 1, 2)).max(axis=(1, 2)) > _SYM_TOL * scale
                if asym.any():
                    raise DatasetError("covariance is not symmetric", stream=name,
                                       field="cov", row=first_row(asym))
                notpsd = np.linalg.eigvalsh(cc).min(axis=1) < -_SYM_TOL * scale
                if notpsd.any():
                    raise DatasetError("covariance is not positive semi-definite",
                                       stream=name, field="cov", row=first_row(notpsd))
            self.cov = c

    def _check_mounting(self, name: str) -> None:
        R = np.asarray(self.R_BS)
        if R.shape != (3, 3) or R.dtype.kind not in "iuf":
            raise DatasetError(f"R_BS must be a (3, 3) real matrix, got shape {R.shape}",
                               stream=name, field="R_BS")
        R = R.astype(np.float64, copy=False)
        if not np.isfinite(R).all():
            raise DatasetError("R_BS has non-finite elements", stream=name, field="R_BS")
        err = np.abs(R @ R.T - np.eye(3)).max()
        if err > ORTHONORMAL_TOL:
            raise DatasetError(f"R_BS is not orthonormal (max |R Rᵀ − I| = {err:.3g} > "
                               f"{ORTHONORMAL_TOL:g})", stream=name, field="R_BS")
        if np.linalg.det(R) < 0:
            raise DatasetError("R_BS has determinant −1 (a reflection, not a rotation)",
                               stream=name, field="R_BS")
        p = np.asarray(self.p_BS_B)
        if p.shape != (3,) or p.dtype.kind not in "iuf":
            raise DatasetError(f"p_BS_B must have shape (3,) in metres, got shape {p.shape}",
                               stream=name, field="p_BS_B")
        p = p.astype(np.float64, copy=False)
        if not np.isfinite(p).all():
            raise DatasetError("p_BS_B has non-finite elements", stream=name, field="p_BS_B")
        self.R_BS, self.p_BS_B = R, p

    # ------------------------------------------------------------------ access
    @property
    def n(self) -> int:
        """Number of samples."""
        return int(np.shape(self.t)[0])

    @property
    def rate(self) -> float:
        """Mean sample rate [Hz], ``(N − 1)/(t[-1] − t[0])``; NaN for fewer than 2 samples."""
        n = self.n
        if n < 2:
            return float("nan")
        return (n - 1) / float(self.t[n - 1] - self.t[0])

    def per_sample(self) -> dict[str, Any]:
        """All per-sample arrays by storage name (``t``, fields, ``sigma``/``cov``/``quality``)."""
        out: dict[str, Any] = {"t": self.t, **self.fields}
        for k in ("sigma", "cov", "quality"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out

    def rows(self, sel: slice | np.ndarray) -> Stream:
        """A new stream with the samples ``sel`` (a slice or index array) of this one."""
        def take(a: Any) -> Any:
            return None if a is None else a[sel]

        return dataclasses.replace(
            self,
            t=self.t[sel],
            fields={k: v[sel] for k, v in self.fields.items()},
            sigma=take(self.sigma), cov=take(self.cov), quality=take(self.quality),
            units=dict(self.units), frames=dict(self.frames), params=self.params,
            validate=False,
        )

    def index_range(self, t0: float | None = None, t1: float | None = None) -> slice:
        """Rows with ``t0 <= t < t1`` (half-open; ``None`` = unbounded) as a slice."""
        return time_rows(self.t, t0, t1)

    def slice(self, t0: float | None = None, t1: float | None = None) -> Stream:
        """The samples with ``t0 <= t < t1``."""
        return self.rows(self.index_range(t0, t1))


def _search_left(t: Any, value: float) -> int:
    """First index with ``t[i] >= value`` in sorted ``t`` (ndarray or chunked h5py.Dataset).

    On an ``h5py.Dataset`` only O(log(number of chunks)) chunks are read: a binary search over
    the first time of each chunk, then ``searchsorted`` inside one chunk.
    """
    if isinstance(t, np.ndarray):
        return int(np.searchsorted(t, value, side="left"))
    n = int(t.shape[0])
    c = int(t.chunks[0]) if getattr(t, "chunks", None) else n
    if n == 0 or c >= n:
        return int(np.searchsorted(t[()], value, side="left"))
    lo, hi = 0, (n - 1) // c  # find the last chunk whose first time is < value
    if not float(t[0]) < value:
        return 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if float(t[mid * c]) < value:
            lo = mid
        else:
            hi = mid - 1
    block = t[lo * c : min(n, (lo + 1) * c)]
    return lo * c + int(np.searchsorted(block, value, side="left"))


def time_rows(t: Any, t0: float | None, t1: float | None) -> slice:
    """Slice of the sorted times ``t`` with ``t0 <= t < t1`` (``None`` = unbounded).

    ``t`` may be an ndarray or an ``h5py.Dataset`` (then only a few chunks are read).
    """
    n = int(np.shape(t)[0])
    i0 = 0 if t0 is None else _search_left(t, t0)
    i1 = n if t1 is None else _search_left(t, t1)
    return slice(i0, max(i0, i1))


def repair_time(stream: Stream, policy: str | Sequence[str] = "sort") -> Stream:
    """Repair a stream's time axis and return a validated copy; logs what was done.

    policy ``"sort"``: stable sort of all samples by time (duplicates stay, and are an error
    unless ``"drop_duplicates"`` follows). ``"drop_duplicates"``: of consecutive samples with
    the same time keep the first. A sequence applies several in order, e.g.
    ``("sort", "drop_duplicates")``. Build the broken stream with ``Stream(..., validate=False)``.
    Non-finite times cannot be repaired (error naming the row).
    """
    policies = (policy,) if isinstance(policy, str) else tuple(policy)
    name = stream.name
    t = check_times(stream.t, name, monotonic=False)
    s = dataclasses.replace(
        stream,
        t=t,
        fields={k: np.asarray(v) for k, v in stream.fields.items()},
        sigma=None if stream.sigma is None else np.asarray(stream.sigma),
        cov=None if stream.cov is None else np.asarray(stream.cov),
        quality=None if stream.quality is None else np.asarray(stream.quality),
        validate=False,
    )
    for k, a in s.per_sample().items():
        check_rows(a, t.shape[0], k, name)
    for p in policies:
        if p == "sort":
            order = np.argsort(s.t, kind="stable")
            moved = np.flatnonzero(order != np.arange(order.size))
            if moved.size:
                s = s.rows(order)
                log.warning("stream '%s': sorted by time; %d of %d samples moved (first at row "
                            "%d)", name, moved.size, order.size, moved[0])
        elif p == "drop_duplicates":
            dup = np.zeros(s.n, bool)
            if s.n > 1:
                dup[1:] = np.diff(s.t) == 0
            if dup.any():
                rows = np.flatnonzero(dup)
                keep_of = np.flatnonzero(~dup)[np.cumsum(~dup)[rows] - 1]
                differs = np.zeros(rows.size, bool)
                for a in s.per_sample().values():
                    a = np.asarray(a)
                    same = a[rows] == a[keep_of]
                    if a.dtype.kind == "f":
                        same |= np.isnan(a[rows]) & np.isnan(a[keep_of])
                    differs |= ~same.reshape(rows.size, -1).all(axis=1)
                differ = int(differs.sum())
                s = s.rows(np.flatnonzero(~dup))
                log.warning(
                    "stream '%s': dropped %d sample(s) with duplicate times (rows %s%s); %d of "
                    "them had values different from the kept sample",
                    name, rows.size, ", ".join(map(str, rows[:10])),
                    ", …" if rows.size > 10 else "", differ,
                )
        else:
            raise ValueError(f"unknown repair policy {p!r}; use 'sort' or 'drop_duplicates'")
    return s.check()
