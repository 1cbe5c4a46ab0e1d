"""Python-side helpers shared by the measurement models of :mod:`navlab.estimation.models`.

* Streams: the kind check (:func:`check_kind`), the mounting ``(R_BS, p_BS_B)``
  (:func:`read_mounting`), the uncertainty check (:func:`check_uncertainty`) and one sample
  ``(z, R)`` (:func:`read_sample`, the per-sample rule that ``Model.samples`` applies to a
  whole stream at once).
* Options and blocks: :func:`make_block` (an own or shared error block with its nominal),
  :func:`check_gyro_blocks`, :func:`vec3`, and :func:`column_offsets` (where a kernel writes
  an optional column block).

The compiled geometry of the sensor point is in :mod:`._geo`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab.estimation.blocks import StateBlock, gauss_markov, random_constant, random_walk

Array = NDArray[np.float64]

__all__ = [
    "GYRO_BLOCKS",
    "check_gyro_blocks",
    "check_kind",
    "check_uncertainty",
    "column_offsets",
    "gyro_columns",
    "make_block",
    "read_mounting",
    "read_sample",
    "vec3",
]

#: IMU blocks a lever-arm velocity term may couple to (``gyro_blocks`` options), in the order
#: of the kernels' column-offset constants
GYRO_BLOCKS = ("gyro_bias", "gyro_scale", "gyro_misalignment")


# ---------------------------------------------------------------------------------------------
# streams


def check_kind(stream: Any, kinds: Sequence[str], who: str) -> str:
    """The stream's name, after checking its kind is one of ``kinds``."""
    kind = getattr(stream, "kind", None)
    name = getattr(stream, "name", None)
    if kind not in kinds:
        raise ValueError(f"{who}: stream {name!r} has kind {kind!r}, expected {' or '.join(kinds)}")
    if not isinstance(name, str) or not name:
        raise ValueError(f"{who}: stream name must be non-empty text, got {name!r}")
    return name


def read_mounting(stream: Any, who: str) -> tuple[Array, Array]:
    """``(R_BS, p_BS_B)`` of a stream, validated (identity / zero when absent)."""
    R = np.eye(3) if getattr(stream, "R_BS", None) is None else np.asarray(stream.R_BS, float)
    p = np.zeros(3) if getattr(stream, "p_BS_B", None) is None else np.asarray(stream.p_BS_B,
                                                                                float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or np.abs(R.T @ R - np.eye(3)).max() > 1e-9 \
            or np.linalg.det(R) <= 0:
        raise ValueError(f"{who}: stream {stream.name!r}: R_BS must be a (3, 3) rotation matrix")
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{who}: stream {stream.name!r}: p_BS_B must be 3 finite values [m]")
    return R.copy(), p.copy()


def check_uncertainty(stream: Any, k: int, sigma: ArrayLike | None, who: str) -> Array | None:
    """The σ override (k,) or ``None``; checks the stream has σ (N, k) or cov (N, k, k)."""
    if sigma is not None:
        s = np.broadcast_to(np.asarray(sigma, dtype=float), (k,)).copy()
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"{who}: sigma override must be {k} finite values > 0, got {s}")
        return s
    n = len(stream.t)
    if getattr(stream, "cov", None) is not None:
        if np.shape(stream.cov) != (n, k, k):
            raise ValueError(f"{who}: stream {stream.name!r}: cov must have shape {(n, k, k)}, "
                             f"got {np.shape(stream.cov)}")
    elif getattr(stream, "sigma", None) is not None:
        if np.shape(stream.sigma) != (n, k):
            raise ValueError(f"{who}: stream {stream.name!r}: sigma must have shape {(n, k)}, "
                             f"got {np.shape(stream.sigma)}")
    else:
        raise ValueError(f"{who}: stream {stream.name!r} has neither sigma nor cov; give the "
                         "model a sigma override")
    return None


def read_sample(stream: Any, i: int, field: str, k: int, sigma: Array | None = None,
                min_quality: int = 1) -> tuple[Array, Array] | None:
    """``(z (k,), R (k, k))`` of sample ``i``, or ``None`` if it is invalid (quality below
    ``min_quality``, NaN value or NaN σ/covariance). A negative variance is an error; a zero
    one (a noise-free simulation) is passed on."""
    n = len(stream.t)
    if not -n <= i < n:
        raise IndexError(f"stream {stream.name!r}: sample {i} out of range (N = {n})")
    q = getattr(stream, "quality", None)
    if q is not None and int(np.asarray(q)[i]) < min_quality:
        return None
    z = np.asarray(stream.fields[field][i], dtype=float).reshape(k)
    if not np.all(np.isfinite(z)):
        return None
    if sigma is not None:
        return z, np.diag(sigma**2)
    if getattr(stream, "cov", None) is not None:
        R = np.asarray(stream.cov[i], dtype=float).reshape(k, k)
        if not np.all(np.isfinite(R)):
            return None
        if np.any(np.diag(R) < 0):
            raise ValueError(f"stream {stream.name!r}: sample {i}: negative variance in cov")
        return z, R
    s = np.asarray(stream.sigma[i], dtype=float).reshape(k)
    if not np.all(np.isfinite(s)):
        return None
    if np.any(s < 0):
        raise ValueError(f"stream {stream.name!r}: sample {i}: negative sigma {s}")
    return z, np.diag(s * s)


# ---------------------------------------------------------------------------------------------
# options and blocks


def make_block(name: str, components: int | Sequence[str], sigma: ArrayLike,
               psd: ArrayLike = 0.0, tau: float | None = None, *, nominal0: Any = None,
               oplus: str = "add", truth: str | None = None, shared: bool = False
               ) -> StateBlock:
    """Random constant (``psd = 0``), random walk (root-PSD ``psd``) or first-order Gauss–Markov
    (``tau`` [s], stationary σ ``sigma``; its nominal decays with ``tau``) block, with its
    nominal: ``nominal0`` (default zeros / identity), ``oplus`` (``"add"`` or ``"rotation"``),
    ``truth`` key and ``shared`` (a world state several models may declare)."""
    if tau is not None:
        b = gauss_markov(name, components, sigma, tau)
    elif np.any(np.asarray(psd, dtype=float) > 0):
        b = random_walk(name, components, sigma, psd)
    else:
        b = random_constant(name, components, sigma)
    return replace(b, nominal0=nominal0, oplus=oplus, truth=truth, shared=shared)


def check_tau(tau: Any, sigma: Any, psd: ArrayLike, who: str, what: str) -> float | None:
    """A Gauss–Markov option ``<what>_tau`` [s] checked against its ``<what>_sigma`` and
    ``<what>_psd`` (``None``: not Gauss–Markov): a finite time > 0, not with a random-walk PSD,
    and with the stationary σ given."""
    if tau is None:
        return None
    t = float(tau)
    if not np.isfinite(t) or t <= 0:
        raise ValueError(f"{who}.{what}_tau must be a finite time > 0 s, got {tau}")
    if np.any(np.asarray(psd, dtype=float) != 0):
        raise ValueError(f"{who}: give {what}_tau (Gauss–Markov) or {what}_psd (random walk), "
                         "not both")
    if sigma is None:
        raise ValueError(f"{who}: {what}_tau needs {what}_sigma (the stationary σ)")
    return t


def check_gyro_blocks(blocks: Sequence[str], who: str) -> tuple[str, ...]:
    """``blocks`` as a tuple after checking each is one of :data:`GYRO_BLOCKS`."""
    if isinstance(blocks, str):
        blocks = (blocks,)
    out = tuple(blocks)
    bad = [b for b in out if b not in GYRO_BLOCKS]
    if bad:
        raise ValueError(f"{who}: gyro_blocks may contain {GYRO_BLOCKS}, got {bad}")
    if len(set(out)) != len(out):
        raise ValueError(f"{who}: gyro_blocks names a block twice: {out}")
    return out


def gyro_columns(gyro_blocks: Sequence[str]) -> list[tuple[str, int]]:
    """The column blocks ``[(block, size), …]`` of ``gyro_blocks`` (misalignment: 6 angles)."""
    return [(b, 6 if b == "gyro_misalignment" else 3) for b in gyro_blocks]


def vec3(x: ArrayLike, what: str) -> Array:
    """``x`` as 3 finite floats (a scalar is broadcast); an error naming ``what`` otherwise."""
    try:
        a = np.broadcast_to(np.asarray(x, dtype=float), (3,)).copy()
    except ValueError:
        raise ValueError(f"{what} must be a scalar or 3 values, got {x!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a}")
    return a


def column_offsets(columns: Sequence[tuple[str, int]], names: Sequence[str]) -> Array:
    """The column offset of each of ``names`` in ``columns`` (``[(block, size), …]``, a model's
    :meth:`~.base.Model.columns`), −1 for a name that is not a column: constants telling a
    kernel where (and whether) to write an optional block."""
    off, k = {}, 0
    for nm, n in columns:
        off[nm] = k
        k += n
    return np.array([float(off.get(nm, -1)) for nm in names])
