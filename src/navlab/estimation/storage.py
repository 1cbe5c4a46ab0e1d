"""Per-epoch storage of what the fixed-interval smoother needs.

For each filter epoch k (time ``t_k``) the filter stores

- ``Phi``      Φ_{k−1}: transition from the post-reset error at k−1 to the error at k
               (identity at k = 0),
- ``x_prior``, ``P_prior``  δx⁻_k, P⁻_k before the updates at k,
- ``x_post``, ``P_post``    δx⁺_k, P⁺_k after all updates at k and *before* the feedback reset,
- ``dx_fb``    u_k, the error fed back to the nominal (zero where nothing was fed back),
- ``G``        the reset Jacobian G_k (stored only when it is not the identity),

so that the post-reset error is ``δx^r_k = G_k (δx⁺_k − u_k)`` with covariance ``G_k P⁺_k G_kᵀ``
(see docs/smoother.md). Covariances are stored packed (upper triangle, n(n+1)/2 values).

Memory grows linearly in fixed-size chunks (no copying of old data). With ``path`` the chunks are
streamed to an HDF5 file as they fill, so memory stays bounded by one chunk: a 24-hour mission at
1 Hz with 21 states is ≈ 0.7 GB on disk.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from navlab.estimation.discretize import accumulate, accumulate_steps, discretize

Array = np.ndarray

__all__ = ["EpochStorage", "TransitionSegments", "cov_blocks", "pack_sym",
           "propagated_cov_blocks", "unpack_sym"]

_FORMAT = "navlab.estimation.EpochStorage/1"


@functools.lru_cache(maxsize=32)
def _triu(n: int) -> tuple[Array, Array]:
    return np.triu_indices(n)


def pack_sym(P: Array) -> Array:
    """Upper triangle (row-major) of symmetric ``P`` (..., n, n) → (..., n(n+1)/2)."""
    P = np.asarray(P)
    i, j = _triu(P.shape[-1])
    return P[..., i, j]


def unpack_sym(p: Array, n: int) -> Array:
    """Inverse of ``pack_sym``: (..., n(n+1)/2) → symmetric (..., n, n)."""
    p = np.asarray(p)
    if p.shape[-1] != n * (n + 1) // 2:
        raise ValueError(f"packed covariance has {p.shape[-1]} values, expected "
                         f"{n * (n + 1) // 2} for n={n}")
    i, j = _triu(n)
    out = np.empty((*p.shape[:-1], n, n), dtype=p.dtype)
    out[..., i, j] = p
    out[..., j, i] = p
    return out


class EpochStorage:
    """Growing per-epoch record for the smoother, in memory or streamed to HDF5.

    ``n``: error-state size; ``labels``: state labels (``ErrorState.labels``) kept as metadata;
    ``path``: HDF5 file to stream to (``None`` = memory only); ``chunk``: epochs per chunk.
    ``memory_limit`` [bytes] (memory mode; default :attr:`MEMORY_LIMIT`, ``None`` = never):
    once the in-memory epochs exceed it, the storage spills to an anonymous temporary HDF5 file
    in ``spill_dir`` (default: the system's temporary folder; the file is unlinked at once and
    vanishes with the object) and streams from then on, so long missions keep memory bounded.
    """

    #: default in-memory budget before spilling to a temporary file (≈ 9 h at 1 Hz, 21 states)
    MEMORY_LIMIT = 256 * 2**20

    _VEC = ("x_prior", "x_post", "dx_fb")
    _SYM = ("P_prior", "P_post")

    def __init__(self, n: int, labels: Sequence[str] | None = None,
                 path: str | Path | None = None, chunk: int = 1024,
                 memory_limit: int | str | None = "default",
                 spill_dir: str | Path | None = None) -> None:
        if n <= 0:
            raise ValueError(f"state size must be positive, got {n}")
        if chunk <= 0:
            raise ValueError(f"chunk must be positive, got {chunk}")
        self.n = int(n)
        self.labels = tuple(labels) if labels is not None else tuple(str(i) for i in range(n))
        if len(self.labels) != self.n:
            raise ValueError(f"{len(self.labels)} labels for {self.n} states")
        self.chunk = int(chunk)
        self._np = self.n * (self.n + 1) // 2
        self._len = 0
        self._chunks: list[dict[str, Array]] = []  # in-memory chunks
        self._first_mem = 0  # epoch index of the first in-memory chunk
        self._G: dict[int, Array] = {}  # in-memory reset Jacobians
        self._G_row: dict[int, int] = {}  # epoch -> row of the file's G dataset
        self._file: h5py.File | None = None
        self.path = Path(path) if path is not None else None
        self.readonly = False
        self.last_t = -np.inf
        self.memory_limit = self.MEMORY_LIMIT if memory_limit == "default" else memory_limit
        self.spill_dir = spill_dir
        self.spilled = False
        if self.path is not None:
            self._open_new_file()

    def _memory_bytes(self) -> int:
        """Bytes of the in-memory chunks and reset Jacobians."""
        per_chunk = 8 * self.chunk * (1 + self.n * self.n + 3 * self.n + 2 * self._np)
        return len(self._chunks) * per_chunk + 8 * self.n * self.n * len(self._G)

    def _spill(self) -> None:
        """Move to an anonymous temporary HDF5 file and stream from now on."""
        import os
        import tempfile

        fd, name = tempfile.mkstemp(prefix="navlab_epochs_", suffix=".h5", dir=self.spill_dir)
        os.close(fd)
        self.path = Path(name)
        self._open_new_file()
        try:  # POSIX: the open file lives on without a name and vanishes when closed
            os.unlink(name)
        except OSError:  # pragma: no cover - (Windows) removed by close()
            pass
        self.spilled = True
        self._flush_full_chunks()

    # --- file backend -------------------------------------------------------------------
    def _shapes(self) -> dict[str, tuple[int, ...]]:
        n, p = self.n, self._np
        return {"t": (), "Phi": (n, n), "x_prior": (n,), "P_prior": (p,), "x_post": (n,),
                "P_post": (p,), "dx_fb": (n,)}

    def _open_new_file(self) -> None:
        assert self.path is not None
        f = h5py.File(self.path, "w")
        f.attrs["format"] = _FORMAT
        f.attrs["n"] = self.n
        f.attrs["labels"] = np.array(self.labels, dtype=h5py.string_dtype())
        for name, shp in self._shapes().items():
            f.create_dataset(name, shape=(0, *shp), maxshape=(None, *shp), dtype="f8",
                             chunks=(min(self.chunk, 256), *shp))
        f.create_dataset("G_epoch", shape=(0,), maxshape=(None,), dtype="i8", chunks=(256,))
        f.create_dataset("G", shape=(0, self.n, self.n), maxshape=(None, self.n, self.n),
                         dtype="f8", chunks=(16, self.n, self.n))
        self._file = f

    @classmethod
    def open(cls, path: str | Path) -> EpochStorage:
        """Open a finished storage file read-only (e.g. to smooth in another process)."""
        f = h5py.File(path, "r")
        if f.attrs.get("format") != _FORMAT:
            f.close()
            raise ValueError(f"{path}: not an EpochStorage file (format attribute "
                             f"{f.attrs.get('format')!r}, expected {_FORMAT!r})")
        n = int(f.attrs["n"])
        labels = [s.decode() if isinstance(s, bytes) else str(s) for s in f.attrs["labels"]]
        self = cls.__new__(cls)
        self.n, self.labels, self.chunk, self._np = n, tuple(labels), 1024, n * (n + 1) // 2
        self._len = int(f["t"].shape[0])
        self._chunks, self._first_mem, self._G = [], self._len, {}
        self._file, self.path, self.readonly = f, Path(path), True
        self.memory_limit, self.spill_dir, self.spilled = None, None, False
        self.last_t = float(f["t"][-1]) if self._len else -np.inf
        self._G_row = {int(k): i for i, k in enumerate(f["G_epoch"][:])}
        return self

    def _mem_rows(self, name: str, start: int, stop: int) -> Array:
        parts = []
        lo = start
        while lo < stop:
            ci, row = divmod(lo - self._first_mem, self.chunk)
            m = min(stop - lo, self.chunk - row)
            parts.append(self._chunks[ci][name][row:row + m])
            lo += m
        return np.concatenate(parts, axis=0)

    def _flush_full_chunks(self, all_: bool = False) -> None:
        """Write memory rows not yet in the file (all of them, or those of full chunks), then
        drop the full chunks that are entirely in the file. Memory rows never change."""
        f = self._file
        if f is None or self.readonly:
            return
        f_len = int(f["t"].shape[0])
        n_full = (self._len - self._first_mem) // self.chunk
        target = self._len if all_ else self._first_mem + n_full * self.chunk
        if target > f_len:
            for name in self._shapes():
                ds = f[name]
                ds.resize(target, axis=0)
                ds[f_len:target] = self._mem_rows(name, f_len, target)
            f_len = target
        # reset Jacobians of epochs now in the file
        ge, gd = f["G_epoch"], f["G"]
        new = sorted(k for k in self._G if k < f_len and k not in self._G_row)
        if new:
            s = ge.shape[0]
            ge.resize(s + len(new), axis=0)
            gd.resize(s + len(new), axis=0)
            ge[s:] = new
            gd[s:] = np.stack([self._G[k] for k in new])
            self._G_row.update({k: s + i for i, k in enumerate(new)})
        while self._chunks and self._first_mem + self.chunk <= f_len:
            self._chunks.pop(0)
            self._first_mem += self.chunk
        for k in [k for k in self._G if k < self._first_mem]:
            del self._G[k]

    def flush(self) -> None:
        """Write everything stored so far to the file (no-op in memory mode)."""
        if self._file is not None and not self.readonly:
            self._flush_full_chunks(all_=True)
            self._file.flush()

    def _check_file_open(self) -> None:
        if self._file is None:
            raise RuntimeError("EpochStorage: the epochs asked for are in its file, which is "
                               "closed (a spilled storage is unreadable after close())")

    def close(self) -> None:
        """Flush and close the file. A storage in memory mode stays readable; the file part of
        a spilled one (an anonymous temporary file) is gone: reading it then raises."""
        if self._file is not None:
            if not self.readonly:
                self.flush()
            self._file.close()
            self._file = None
            if self.spilled and self.path is not None and self.path.exists():
                self.path.unlink()  # pragma: no cover - only where open files keep a name

    def __enter__(self) -> EpochStorage:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # --- writing ------------------------------------------------------------------------
    def append(self, t: float, Phi: Array, x_prior: Array, P_prior: Array, x_post: Array,
               P_post: Array, dx_fb: Array | None = None, G: Array | None = None) -> int:
        """Append epoch ``k = len(self)``; returns ``k``. ``G=None`` means identity."""
        if self.readonly:
            raise RuntimeError(f"{self.path}: storage opened read-only")
        n = self.n
        vals = {"t": float(t), "Phi": Phi, "x_prior": x_prior, "P_prior": P_prior,
                "x_post": x_post, "P_post": P_post,
                "dx_fb": np.zeros(n) if dx_fb is None else dx_fb}
        for name in ("Phi", "P_prior", "P_post"):
            if np.shape(vals[name]) != (n, n):
                raise ValueError(f"epoch {self._len}: {name} must be ({n}, {n}), "
                                 f"got {np.shape(vals[name])}")
        for name in self._VEC:
            if np.shape(vals[name]) != (n,):
                raise ValueError(f"epoch {self._len}: {name} must be ({n},), "
                                 f"got {np.shape(vals[name])}")
        if self._len > 0 and not vals["t"] >= self.last_t:
            raise ValueError(f"epoch {self._len}: time {vals['t']} is before the previous "
                             f"epoch time {self.last_t} (times must be non-decreasing)")
        pos = self._len - self._first_mem
        ci, row = divmod(pos, self.chunk)
        if ci == len(self._chunks):
            self._chunks.append({name: np.zeros((self.chunk, *shp))
                                 for name, shp in self._shapes().items()})
        c = self._chunks[ci]
        c["t"][row] = vals["t"]
        c["Phi"][row] = vals["Phi"]
        for name in self._VEC:
            c[name][row] = vals[name]
        for name in self._SYM:
            c[name][row] = pack_sym(np.asarray(vals[name]))
        if G is not None:
            G = np.asarray(G, dtype=float)
            if G.shape != (n, n):
                raise ValueError(f"epoch {self._len}: G must be ({n}, {n}), got {G.shape}")
            self._G[self._len] = G.copy()
        self._len += 1
        self.last_t = vals["t"]
        if self._file is not None and len(self._chunks) > 1:
            self._flush_full_chunks()
        elif (self._file is None and self.memory_limit is not None and row == 0
              and self._memory_bytes() > self.memory_limit):
            self._spill()
        return self._len - 1

    # --- reading ------------------------------------------------------------------------
    def __len__(self) -> int:
        return self._len

    def read(self, name: str, start: int = 0, stop: int | None = None) -> Array:
        """Field ``name`` for epochs ``start:stop``; covariances are returned unpacked."""
        if name not in self._shapes():
            raise KeyError(f"unknown storage field {name!r}; fields are {list(self._shapes())}")
        stop = self._len if stop is None else min(stop, self._len)
        start = max(0, start)
        parts = []
        if start < self._first_mem and start < stop:
            self._check_file_open()
            parts.append(self._file[name][start:min(stop, self._first_mem)])
        lo = max(start, self._first_mem)
        if lo < stop:
            parts.append(self._mem_rows(name, lo, stop))
        if parts:
            out = np.concatenate(parts, axis=0)
        else:
            out = np.zeros((0, *self._shapes()[name]))
        if name in self._SYM:
            out = unpack_sym(out, self.n)
        return out

    @property
    def t(self) -> Array:
        """Epoch times (N,) [s]."""
        return self.read("t")

    def G(self, k: int) -> Array | None:
        """Reset Jacobian of epoch ``k`` (``None`` = identity)."""
        if not 0 <= k < self._len:
            raise IndexError(f"epoch {k} out of range 0..{self._len - 1}")
        if k in self._G:
            return self._G[k]
        if k in self._G_row and self._file is not None:
            return self._file["G"][self._G_row[k]]
        return None

    def G_range(self, start: int, stop: int) -> Array:
        """Reset Jacobians for epochs ``start:stop`` (m, n, n), identity where none."""
        stop = min(stop, self._len)
        out = np.broadcast_to(np.eye(self.n), (max(stop - start, 0), self.n, self.n)).copy()
        if start < self._first_mem and start < stop:
            self._check_file_open()
        if self._G_row and self._file is not None and stop > start:
            ep = np.fromiter(self._G_row.keys(), dtype=np.int64, count=len(self._G_row))
            rows = np.fromiter(self._G_row.values(), dtype=np.int64, count=len(self._G_row))
            sel = (ep >= start) & (ep < stop)
            if sel.any():
                order = np.argsort(rows[sel])
                out[ep[sel][order] - start] = self._file["G"][rows[sel][order]]
        for k, G in self._G.items():
            if start <= k < stop:
                out[k - start] = G
        return out

    def epoch(self, k: int) -> dict[str, Any]:
        """All stored quantities of epoch ``k`` as a dict (covariances unpacked)."""
        if not 0 <= k < self._len:
            raise IndexError(f"epoch {k} out of range 0..{self._len - 1}")
        out: dict[str, Any] = {name: self.read(name, k, k + 1)[0] for name in self._shapes()}
        out["G"] = self.G(k)
        return out

    def nbytes_per_epoch(self) -> int:
        """Bytes stored per epoch (excluding reset Jacobians)."""
        return 8 * (1 + self.n * self.n + 3 * self.n + 2 * self._np)


class TransitionSegments:
    """Piecewise-constant ``(F, Q)`` of the sub-chunks between filter epochs that hold output
    rows, from which the rows' partial transitions ``Φ(t, t_k)``, ``Q_d(t, t_k)`` (from the
    post-reset error at epoch k to the row at t) are rebuilt on demand — by the same
    computation as in the filter, so bit for bit — instead of storing two n×n matrices per
    output row.

    Segment j: ``F_j``, ``Q_j`` (n, n), length ``T_j`` [s], start time ``t_j`` [s] and the first
    segment of its epoch interval. ``begin_interval()`` opens an interval; ``extend`` appends
    its segments in time order (all of them up to the last one with rows). ``method``,
    ``order``: the filter's discretisation.
    """

    def __init__(self, n: int, method: str = "van_loan", order: int = 3) -> None:
        self.n, self.method, self.order = int(n), method, int(order)
        self._F: list[Array] = []
        self._Q: list[Array] = []
        self._T: list[float] = []
        self._t0: list[float] = []
        self._first: list[int] = []
        self._open = -1

    def __len__(self) -> int:
        return len(self._T)

    @property
    def nbytes(self) -> int:
        """Bytes held (the F and Q matrices)."""
        return 16 * self.n * self.n * len(self)

    def begin_interval(self) -> None:
        """The next segments belong to a new epoch interval (Φ, Q_d restart from I, 0)."""
        self._open = -1

    def extend(self, segments: Sequence[tuple[Array, Array, float, float]]) -> int:
        """Append ``(F, Q, T, t_start)`` segments of the open interval; returns the last id."""
        for F, Q, T, t0 in segments:
            if self._open < 0:
                self._open = len(self._T)
            self._F.append(F)
            self._Q.append(Q)
            self._T.append(float(T))
            self._t0.append(float(t0))
            self._first.append(self._open)
        return len(self._T) - 1

    def accumulated(self, j: int) -> tuple[Array, Array]:
        """``(Φ, Q_d)`` from the start of segment j's interval to the start of segment j."""
        Phi, Qd = np.eye(self.n), np.zeros((self.n, self.n))
        for i in range(self._first[j], j):
            Ps, Qs = discretize(self._F[i], self._Q[i], self._T[i], self.method, self.order)
            Phi, Qd = accumulate(Phi, Qd, Ps, Qs)
        return Phi, Qd

    def rows(self, j: int, t_rows: Array, Phi_acc: Array, Qd_acc: Array) -> tuple[Array, Array]:
        """Partial transitions (m, n, n) of rows at ``t_rows`` (all rows of segment j, in
        order) given ``(Φ, Q_d)`` at the segment's start: the steps between consecutive rows
        are discretised once per distinct length and chained."""
        F, Q = self._F[j], self._Q[j]
        gaps = np.diff(np.asarray(t_rows, dtype=float) - self._t0[j], prepend=0.0)
        uniq, inv = np.unique(np.round(gaps, 12), return_inverse=True)
        PQ = [discretize(F, Q, float(u), self.method, self.order) for u in uniq]
        Pp, Qp = accumulate_steps(np.stack([PQ[i][0] for i in inv]),
                                  np.stack([PQ[i][1] for i in inv]), partial=True)
        return Pp @ Phi_acc, Pp @ Qd_acc @ np.swapaxes(Pp, -1, -2) + Qp

    def rebuild(self, j: int, t_rows: Array) -> tuple[Array, Array]:
        """:meth:`rows` of segment j from the stored segments alone."""
        if not 0 <= j < len(self):
            raise IndexError(f"transition segment {j} out of range 0..{len(self) - 1}")
        return self.rows(j, t_rows, *self.accumulated(j))


# --------------------------------------------------------------------------- per-row covariance


def cov_blocks(P: Array, blocks: dict[str, slice]) -> dict[str, Array]:
    """The compact per-row covariance kept for output rows: ``var`` (m, n), the diagonal of
    ``P`` (m, n, n), and the diagonal blocks ``P[:, s, s]`` of ``blocks`` (name → slice; the
    navigation blocks pos, vel, att). O(n + Σ nb²) values per row instead of n²."""
    P = np.asarray(P, dtype=float)
    out = {"var": np.diagonal(P, axis1=-2, axis2=-1).copy()}
    for nm, s in blocks.items():
        out[nm] = P[:, s, s].copy()
    return out


def propagated_cov_blocks(Phi: Array, P0: Array, Qd: Array,
                          blocks: dict[str, slice]) -> dict[str, Array]:
    """:func:`cov_blocks` of ``P = Φ P0 Φᵀ + Q_d`` (rows (m, n, n) of ``Phi``, ``Qd``; ``P0``
    (n, n) symmetric) without forming the n×n products: ``var = Σ_j (Φ P0)_ij Φ_ij + Q_d,ii``
    and each block ``(Φ P0)[s] Φ[s]ᵀ + Q_d[s, s]`` (symmetrised)."""
    A = Phi @ P0
    out = {"var": np.einsum("kij,kij->ki", A, Phi) + np.diagonal(Qd, axis1=-2, axis2=-1)}
    for nm, s in blocks.items():
        B = A[:, s, :] @ np.swapaxes(Phi[:, s, :], -1, -2) + Qd[:, s, s]
        out[nm] = 0.5 * (B + np.swapaxes(B, -1, -2))
    return out
