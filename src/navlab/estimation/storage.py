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

Array = np.ndarray

__all__ = ["EpochStorage", "pack_sym", "unpack_sym"]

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
    """

    _VEC = ("x_prior", "x_post", "dx_fb")
    _SYM = ("P_prior", "P_post")

    def __init__(self, n: int, labels: Sequence[str] | None = None,
                 path: str | Path | None = None, chunk: int = 1024) -> None:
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
        if self.path is not None:
            self._open_new_file()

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

    def close(self) -> None:
        """Flush and close the file (the in-memory data stays readable for memory mode)."""
        if self._file is not None:
            if not self.readonly:
                self.flush()
            self._file.close()
            self._file = None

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
        if self._file is not None and start < self._first_mem:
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
        for k in set(self._G) | set(self._G_row):
            if start <= k < stop:
                G = self.G(k)
                assert G is not None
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
