"""The measurement-model interface: how a sensor kind plugs into the estimator.

A model is **stateless**: it turns one sample of its stream and the current nominal state into
a predicted measurement and its Jacobian. Everything it reads that the filter may change —
the navigation, the IMU compensation, its own error blocks (a DVL scale factor) and shared world
states (the ocean current, a transponder position) — is in the one nominal vector ``nom`` of
:mod:`navlab.processing.nominal`, and the one ⊕ there applies the filter's corrections to all
of it. A model only declares:

* ``columns()`` — the error-state blocks its Jacobian has columns for, in its kernel's order
  (blocks the filter does not estimate are dropped by the binding);
* ``nominals()`` — the nominal quantities its kernel reads (own and shared, by name), with
  their initial values; ``blocks()`` — which of them are estimated (:class:`~navlab.
  estimation.blocks.StateBlock` with the same names, their dynamics, ⊕ and truth key);
* ``kernel`` — a compiled function ``kernel(nom, rates, c, ic, z, aux, h, H)`` writing the
  prediction ``h`` (m,) and ``H`` (m, Σ column sizes); ``c`` = :meth:`constants` (lever arm,
  mounting, …), ``ic`` the offsets of its nominals in ``nom`` (set by :meth:`bind`),
  ``rates`` the compensated ``ω_IB_B``, ``f_IB_B`` around the measurement (6,), ``z`` the
  measurement and ``aux`` the sample's auxiliary values (:meth:`aux_fields`).

:meth:`samples` reads the whole stream once (values, R, validity), so the filter loop only
indexes arrays. A model written in plain Python sets ``kernel = None`` and overrides
:meth:`evaluate` (slower; e.g. a toy kind in a test).

Error-state conventions are those of :mod:`navlab.ins.error_model` ("true − estimated",
blocks ``pos``, ``vel``, ``att``, ``gyro_bias``, …): ``H[:, block] = ∂h/∂δx_block`` with the
true state ``nom ⊕ δx``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.data.errors import DatasetError
from navlab.rotations import wrap_angle

from ._geometry import check_gyro_blocks, check_kind, check_uncertainty, read_mounting

Array = NDArray[np.float64]

__all__ = ["Model", "Nominal", "Samples", "stream_samples", "wrap_angle"]




@dataclass(frozen=True)
class Nominal:
    """A nominal quantity a model reads: ``name`` (an error block's name when estimated),
    ``value0`` (n,) or (3, 3) (its initial value), ``oplus`` ``"add"``/``"rotation"``."""

    name: str
    value0: Array
    oplus: str = "add"


@dataclass
class Samples:
    """A stream read once for the filter: ``z`` (N, m), ``R`` (N, m, m), ``valid`` (N,) (quality
    at least ``min_quality``, finite value and σ/covariance), ``aux`` (N, k) per-sample
    auxiliary values of the kernel."""

    z: Array
    R: Array
    valid: NDArray[np.bool_]
    aux: Array


def stream_samples(stream: Any, field: str, m: int, sigma: Array | None = None,
                   min_quality: int = 1) -> Samples:
    """Values ``z`` (N, m) of ``field``, their ``R`` (N, m, m) — ``diag(sigma²)`` with an
    override, else the stream's ``cov`` or ``sigma`` — and validity (quality ≥
    ``min_quality``, finite value and σ/covariance) of every sample at once. A negative
    variance is an error naming the sample; a stream with neither σ nor covariance (and no
    override) is an error saying what to give."""
    n = len(stream.t)
    z = np.asarray(stream.fields[field], dtype=float).reshape(n, m)
    valid = np.isfinite(z).all(axis=1)
    q = getattr(stream, "quality", None)
    if q is not None:
        valid &= np.asarray(q).astype(np.int64).reshape(n) >= min_quality
    if sigma is not None:
        R = np.broadcast_to(np.diag(np.asarray(sigma, dtype=float) ** 2), (n, m, m)).copy()
    elif getattr(stream, "cov", None) is not None:
        R = np.asarray(stream.cov, dtype=float).reshape(n, m, m).copy()
        ok = np.isfinite(R).all(axis=(1, 2))
        neg = ok & valid & (np.diagonal(R, axis1=1, axis2=2) < 0).any(axis=1)
        if neg.any():
            i = int(np.argmax(neg))
            raise DatasetError("negative variance in cov", stream=stream.name, row=i)
        valid &= ok
    elif getattr(stream, "sigma", None) is not None:
        s = np.asarray(stream.sigma, dtype=float).reshape(n, m)
        ok = np.isfinite(s).all(axis=1)
        neg = ok & valid & (s < 0).any(axis=1)
        if neg.any():
            i = int(np.argmax(neg))
            raise DatasetError(f"negative sigma {s[i]}", stream=stream.name, row=i)
        valid &= ok
        R = np.zeros((n, m, m))
        idx = np.arange(m)
        R[:, idx, idx] = np.where(ok[:, None], s * s, 0.0)
    else:
        raise DatasetError("neither sigma nor cov: give the model a 'sigma' option (or the "
                           "importer a constant sigma)", stream=stream.name)
    z = np.where(valid[:, None], z, 0.0)
    R = 0.5 * (R + np.swapaxes(R, 1, 2))  # as the filter's update symmetrises R
    return Samples(np.ascontiguousarray(z), np.ascontiguousarray(R), valid, np.zeros((n, 0)))


class Model:
    """A measurement model bound to one stream (see the module docstring).

    A subclass sets ``kinds`` (accepted stream kinds), ``field`` (the stream field holding
    ``z``), ``size`` (m), the compiled ``kernel`` and :meth:`columns`; optionally
    ``mounted = False`` (no ``R_BS``/``p_BS_B``), ``angle_components`` (residual components
    wrapped to (−π, π]), :meth:`nominals`/:meth:`blocks` for its own or shared states,
    :meth:`constants` and :meth:`aux_fields`.
    """

    kinds: tuple[str, ...] = ()
    field: str = ""
    size: int = 1
    mounted: bool = True
    angle_components: tuple[int, ...] = ()
    kernel: Any = None
    #: dimension (a :mod:`navlab.units` dimension) of the options that take a unit in a
    #: configuration (``sigma: 0.05 m``); merged over the class hierarchy; options not listed
    #: are plain numbers (SI)
    option_dims: ClassVar[dict[str, str]] = {}

    def __init__(self, stream: Any, *, sigma: ArrayLike | None = None, min_quality: int = 1,
                 require_field: bool = True, gyro_blocks: Sequence[str] | None = None) -> None:
        """Checks and reads, in this order: the kind (sets ``name``), the mounting, the field
        (if ``require_field``), ``gyro_blocks`` (if given), the uncertainty (``sigma``
        override (size,) or the stream's σ/cov)."""
        who = type(self).__name__
        self.name = check_kind(stream, self.kinds, who)
        self.R_BS, self.p_BS_B = read_mounting(stream, who) if self.mounted else \
            (np.eye(3), np.zeros(3))
        if require_field and self.field not in stream.fields:
            raise ValueError(f"{who}: stream {self.name!r} has no field {self.field!r}")
        self.gyro_blocks = check_gyro_blocks(gyro_blocks, who) if gyro_blocks is not None \
            else ()
        self._sigma = check_uncertainty(stream, self.size, sigma, who)
        self.min_quality = int(min_quality)
        self.cols: NDArray[np.int64] | None = None
        self.angle_mask = np.array([i in self.angle_components for i in range(self.size)],
                                   dtype=np.bool_)
        self.ic: NDArray[np.int64] | None = None
        self.c: Array = np.ascontiguousarray(self.constants(), dtype=float)

    # --- declarations ------------------------------------------------------------------
    def columns(self) -> list[tuple[str, int]]:
        """``[(block, size), …]``: the Jacobian's column blocks in the kernel's order."""
        raise NotImplementedError(f"{type(self).__name__} does not define columns()")

    def nominals(self) -> list[Nominal]:
        """The nominal quantities the kernel reads, in its ``ic`` order (none by default)."""
        return []

    def blocks(self) -> list:
        """The estimated error-state blocks (a subset of :meth:`nominals` by name)."""
        return []

    def constants(self) -> Array:
        """The kernel's constants ``c``: by default ``R_BS`` (9, row-major) and ``p_BS_B``."""
        return np.concatenate([np.asarray(self.R_BS, dtype=float).ravel(),
                               np.asarray(self.p_BS_B, dtype=float)])

    def aux_fields(self) -> tuple[str, ...]:
        """Stream fields the kernel needs per sample besides ``z`` (none by default)."""
        return ()

    # --- binding and data ----------------------------------------------------------------
    def bind(self, nominal: Any) -> None:
        """Learn where the blocks and nominals live: ``nominal`` is the filter's
        :class:`~navlab.processing.nominal.NominalLayout`. Columns of blocks the filter does not
        estimate get index −1 (dropped)."""
        lay = nominal.layout
        cols = []
        for nm, k in self.columns():
            cols += list(range(lay.slice(nm).start, lay.slice(nm).stop)) if nm in lay \
                else [-1] * k
        self.cols = np.array(cols, dtype=np.int64)
        self.ic = np.array([nominal.offset[q.name] for q in self.nominals()], dtype=np.int64)

    def samples(self, stream: Any) -> Samples:
        """All samples of ``stream`` at once: values, R and validity (:func:`stream_samples`
        with this model's σ override and ``min_quality``) and the kernel's auxiliary values."""
        smp = stream_samples(stream, self.field, self.size, self._sigma, self.min_quality)
        if self.aux_fields():
            n = len(stream.t)
            smp.aux = np.ascontiguousarray(np.column_stack(
                [np.asarray(stream.fields[f], dtype=float).reshape(n, -1)
                 for f in self.aux_fields()]), dtype=float)
        return smp

    # --- evaluation ----------------------------------------------------------------------
    @property
    def ncols(self) -> int:
        return sum(k for _, k in self.columns())

    def evaluate(self, nom: Array, rates: Array, z: Array | None = None,
                 aux: Array | None = None) -> tuple[Array, Array]:
        """The prediction ``h`` (m,) and Jacobian ``H`` (m, Σ column sizes) at ``nom``."""
        if self.ic is None:
            raise RuntimeError(f"{type(self).__name__} for stream {self.name!r}: bind() it to "
                               "a nominal layout first")
        h = np.empty(self.size)
        H = np.zeros((self.size, self.ncols))
        zz = np.zeros(self.size) if z is None else np.ascontiguousarray(z, dtype=float)
        aa = np.zeros(0) if aux is None else np.ascontiguousarray(aux, dtype=float)
        type(self).kernel(nom, rates, self.c, self.ic, zz, aa, h, H)
        return h, H

    def residual(self, z: Array, h: Array) -> Array:
        """``z − h`` with the angle components wrapped to (−π, π]."""
        r = np.asarray(z, dtype=float) - h
        if self.angle_components:
            a = list(self.angle_components)
            r[a] = wrap_angle(r[a])
        return r

    def jacobian(self, nom: Array, rates: Array, z: Array | None = None,
                 aux: Array | None = None) -> dict[str, Array]:
        """``H`` by block name (every column block, estimated or not) — for tests and
        analysis."""
        _, H = self.evaluate(nom, rates, z, aux)
        out, k = {}, 0
        for nm, nb in self.columns():
            out[nm] = H[:, k:k + nb].copy()
            k += nb
        return out
