"""Named error-state blocks and the ``ErrorState`` layout that assembles them.

A block is a piece of the error state with its own continuous-time model
``d(δx_b)/dt = F_b δx_b + Σ_c F_bc δx_c + w_b``, ``E[w_b(t) w_b(s)ᵀ] = Q_b δ(t−s)``:
``F_b`` and the PSD ``Q_b`` may be constant arrays or callables of the current navigation
solution ``nav`` (whatever object the navigation equations hand over), and cross terms ``F_bc``
to other blocks are returned by name from ``cross_F(nav)`` as ``{(row_block, col_block): array}``.
Units are those of the block's components (SI); ``Q_b`` is in (unit)²/s.

Every block also says how its **nominal** (the estimate the error is measured from) behaves:
``oplus`` — the ⊕ that applies an error to it (``"add"``: ``x̂ + δx``; ``"rotation"``: the
nominal is a rotation matrix and ``R_true = exp(S(δx)) R̂``), ``nominal0`` its initial value,
``tau`` the correlation times of a Gauss–Markov mean (the nominal decays as ``e^{−Δt/τ}``
between updates; ``None``: constant mean), ``truth`` the key of its true value in a simulated
dataset's truth, and ``shared`` whether it is a world state that several measurement models may
declare (ocean current, a transponder position, a map bias): equal declarations of a shared
block by name are one block.

``ErrorState`` orders the blocks into one vector. Nothing outside this module knows an index:
use ``slice(name)``, ``index(name, component)``, ``split``/``join`` and ``assemble_H``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from navlab.units import gauss_markov_psd

Array = np.ndarray
MatrixSource = Array | Callable[[Any], Array]
CrossSource = Callable[[Any], Mapping[tuple[str, str], Array]] | Mapping[tuple[str, str], Array]

__all__ = [
    "ErrorState",
    "StateBlock",
    "gauss_markov",
    "random_constant",
    "random_walk",
]


def _components(components: int | Sequence[str], name: str) -> tuple[str, ...]:
    if isinstance(components, int | np.integer):
        if components <= 0:
            raise ValueError(f"block {name!r}: size must be positive, got {components}")
        return tuple(str(i) for i in range(int(components)))
    comps = tuple(str(c) for c in components)
    if not comps:
        raise ValueError(f"block {name!r}: no components")
    if len(set(comps)) != len(comps):
        raise ValueError(f"block {name!r}: duplicate component names {comps}")
    return comps


def _per_component(value: Any, n: int, what: str, name: str) -> Array:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"block {name!r}: {what} must be a scalar or have {n} entries, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"block {name!r}: {what} must be finite, got {arr}")
    return arr


def _check_matrix(M: Any, shape: tuple[int, int], what: str, *, finite: bool = True) -> Array:
    A = np.asarray(M, dtype=float)
    if A.shape != shape:
        raise ValueError(f"{what}: expected shape {shape}, got {A.shape}")
    if finite and not np.isfinite(A).all():
        raise ValueError(f"{what}: contains non-finite values")
    return A


@dataclass(frozen=True)
class StateBlock:
    """One named block of the error state.

    ``F`` (n, n) and ``Q`` (n, n) are constant arrays or callables ``f(nav) -> (n, n)``;
    ``cross_F`` is ``None``, a mapping or a callable ``f(nav) -> {(row, col): (n_row, n_col)}``
    giving couplings to other blocks (one of ``row``/``col`` is normally this block).
    ``P0`` is the initial covariance (n, n). Nominal (see the module docstring): ``oplus``
    ``"add"`` or ``"rotation"`` (3 components), ``nominal0`` (n,) or (3, 3) (default zeros /
    identity), ``tau`` (n,) [s] Gauss–Markov mean decay (``None``: constant), ``truth`` (truth
    key), ``shared`` (a world state seen by several models).
    """

    name: str
    components: tuple[str, ...]
    P0: Array
    F: MatrixSource
    Q: MatrixSource
    cross_F: CrossSource | None = None
    description: str = ""
    oplus: str = "add"
    nominal0: Any = None
    tau: Any = None
    truth: str | None = None
    shared: bool = False
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"block name must be a non-empty string, got {self.name!r}")
        comps = _components(self.components, self.name)
        object.__setattr__(self, "components", comps)
        n = len(comps)
        P0 = _check_matrix(self.P0, (n, n), f"block {self.name!r}: P0")
        if not np.allclose(P0, P0.T, rtol=1e-12, atol=0.0):
            raise ValueError(f"block {self.name!r}: P0 is not symmetric")
        if np.any(np.linalg.eigvalsh(P0) < -1e-12 * max(1.0, float(np.abs(P0).max()))):
            raise ValueError(f"block {self.name!r}: P0 is not positive semi-definite")
        object.__setattr__(self, "P0", P0)
        for what in ("F", "Q"):
            M = getattr(self, what)
            if not callable(M):
                object.__setattr__(self, what,
                                   _check_matrix(M, (n, n), f"block {self.name!r}: {what}"))
        if self.oplus not in ("add", "rotation"):
            raise ValueError(f"block {self.name!r}: oplus must be 'add' or 'rotation', got "
                             f"{self.oplus!r}")
        if self.oplus == "rotation" and n != 3:
            raise ValueError(f"block {self.name!r}: a rotation block has 3 components")
        shape = (3, 3) if self.oplus == "rotation" else (n,)
        x0 = (np.eye(3) if self.oplus == "rotation" else np.zeros(n)) \
            if self.nominal0 is None else np.broadcast_to(
                np.asarray(self.nominal0, dtype=float), shape).copy()
        if not np.all(np.isfinite(x0)):
            raise ValueError(f"block {self.name!r}: nominal0 must be finite, got {x0}")
        object.__setattr__(self, "nominal0", x0)
        if self.tau is not None:
            tau = _per_component(self.tau, n, "tau", self.name)
            if np.any(tau <= 0):
                raise ValueError(f"block {self.name!r}: tau must be > 0, got {tau}")
            if self.oplus == "rotation" and not np.all(tau == tau[0]):
                raise ValueError(f"block {self.name!r}: a rotation block decays with one tau")
            object.__setattr__(self, "tau", tau)
        object.__setattr__(self, "_index", {c: i for i, c in enumerate(comps)})

    def same_as(self, other: StateBlock) -> bool:
        """True if ``other`` declares the same block (name, components, P0, dynamics,
        nominal): a shared world state seen by several models."""
        def eq(a: Any, b: Any) -> bool:
            if a is None or b is None:
                return a is b
            if callable(a) or callable(b):
                return a is b
            return bool(np.array_equal(np.asarray(a), np.asarray(b)))
        return (self.name == other.name and self.components == other.components
                and self.oplus == other.oplus and eq(self.P0, other.P0)
                and eq(self.F, other.F) and eq(self.Q, other.Q)
                and eq(self.nominal0, other.nominal0) and eq(self.tau, other.tau)
                and self.cross_F is None and other.cross_F is None)

    @property
    def n(self) -> int:
        """Number of components."""
        return len(self.components)

    def index(self, component: str) -> int:
        """Position of ``component`` inside the block."""
        try:
            return self._index[component]
        except KeyError:
            raise KeyError(f"block {self.name!r} has no component {component!r}; "
                           f"components are {self.components}") from None

    def F_at(self, nav: Any = None) -> Array:
        """Block dynamics matrix at ``nav`` (n, n)."""
        if callable(self.F):
            return _check_matrix(self.F(nav), (self.n, self.n), f"block {self.name!r}: F(nav)")
        return self.F

    def Q_at(self, nav: Any = None) -> Array:
        """Block white-noise PSD at ``nav`` (n, n), units²/s."""
        if callable(self.Q):
            return _check_matrix(self.Q(nav), (self.n, self.n), f"block {self.name!r}: Q(nav)")
        return self.Q

    def cross_at(self, nav: Any = None) -> Mapping[tuple[str, str], Array]:
        """Cross terms ``{(row, col): F_row_col}`` at ``nav``."""
        if self.cross_F is None:
            return {}
        return self.cross_F(nav) if callable(self.cross_F) else self.cross_F

    @property
    def is_constant(self) -> bool:
        """True if F, Q and the cross terms do not depend on the navigation solution."""
        return not (callable(self.F) or callable(self.Q) or callable(self.cross_F))


def _diag_block(name: str, components: int | Sequence[str], sigma0: Any, F_diag: Array,
                Q_diag: Array, description: str) -> StateBlock:
    comps = _components(components, name)
    n = len(comps)
    s0 = _per_component(sigma0, n, "initial sigma", name)
    if np.any(s0 < 0):
        raise ValueError(f"block {name!r}: initial sigma must be >= 0, got {s0}")
    return StateBlock(name, comps, np.diag(s0**2), np.diag(np.broadcast_to(F_diag, (n,))),
                      np.diag(np.broadcast_to(Q_diag, (n,))), description=description)


def random_constant(name: str, components: int | Sequence[str], sigma: Any) -> StateBlock:
    """Random constant per component: ``F = 0``, ``Q = 0``, ``P0 = diag(σ²)``."""
    return _diag_block(name, components, sigma, np.zeros(1), np.zeros(1), "random constant")


def random_walk(name: str, components: int | Sequence[str], sigma0: Any,
                root_psd: Any) -> StateBlock:
    """Random walk per component: ``F = 0``, ``Q = diag(q²)`` with root-PSD ``q`` (unit/√s).

    ``sigma0`` is the initial σ. After time ``t`` the variance has grown by ``q²·t``.
    """
    comps = _components(components, name)
    q = _per_component(root_psd, len(comps), "root_psd", name)
    if np.any(q < 0):
        raise ValueError(f"block {name!r}: root_psd must be >= 0, got {q}")
    return _diag_block(name, comps, sigma0, np.zeros(1), q**2, "random walk")


def gauss_markov(name: str, components: int | Sequence[str], sigma: Any, tau: Any,
                 sigma0: Any = None) -> StateBlock:
    """First-order Gauss–Markov per component: ``F = −1/τ``, ``Q = 2σ²/τ``.

    ``sigma`` is the stationary σ, ``tau`` the correlation time [s]; the initial σ is the
    stationary one unless ``sigma0`` is given.
    """
    comps = _components(components, name)
    n = len(comps)
    s = _per_component(sigma, n, "sigma", name)
    tau_arr = _per_component(tau, n, "tau", name)
    if np.any(s < 0):
        raise ValueError(f"block {name!r}: sigma must be >= 0, got {s}")
    if np.any(tau_arr <= 0):
        raise ValueError(f"block {name!r}: tau must be > 0, got {tau_arr}")
    Q = np.array([gauss_markov_psd(si, ti) for si, ti in zip(s, tau_arr, strict=True)])
    b = _diag_block(name, comps, s if sigma0 is None else sigma0, -1.0 / tau_arr, Q,
                    "first-order Gauss-Markov")
    return replace(b, tau=tau_arr)


TermsSource = Callable[[Any], Mapping[tuple[str, str], Array]]


class ErrorState:
    """Ordered layout of named blocks forming the full error-state vector.

    ``cross_F`` adds layout-level couplings ``{(row, col): array | callable(nav)}`` on top of
    those the blocks supply. Every cross term must name blocks of this layout.
    ``F_terms(nav)`` / ``Q_terms(nav)`` let one model (e.g. the INS error model) supply many
    blocks at once as ``{(row, col): array}``; they are added to ``F`` / the PSD ``Q`` (give
    both ``(a, b)`` and ``(b, a)`` for correlated noise; the assembled ``Q`` must be
    symmetric). With ``ignore_absent=True`` terms naming blocks that are not in this layout
    (states deliberately not estimated) are skipped; otherwise they are an error.
    """

    def __init__(self, blocks: Iterable[StateBlock],
                 cross_F: Mapping[tuple[str, str], MatrixSource] | None = None,
                 F_terms: TermsSource | None = None, Q_terms: TermsSource | None = None,
                 ignore_absent: bool = False) -> None:
        kept: list[StateBlock] = []
        self._slices: dict[str, slice] = {}
        start = 0
        for b in blocks:
            if not isinstance(b, StateBlock):
                raise TypeError(f"ErrorState blocks must be StateBlock, got {type(b).__name__}")
            if b.name in self._slices:
                first = kept[[k.name for k in kept].index(b.name)]
                if b.shared and first.shared and b.same_as(first):
                    continue  # a world state declared again: one block
                if b.shared or first.shared:
                    raise ValueError(f"shared block {b.name!r} is declared twice with different "
                                     "components, uncertainty, dynamics or nominal; declare it "
                                     "the same way everywhere (or once)")
                raise ValueError(f"duplicate block name {b.name!r}")
            kept.append(b)
            self._slices[b.name] = slice(start, start + b.n)
            start += b.n
        self.blocks: tuple[StateBlock, ...] = tuple(kept)
        if not self.blocks:
            raise ValueError("ErrorState needs at least one block")
        self.n: int = start
        self._by_name = {b.name: b for b in self.blocks}
        self._cross = dict(cross_F or {})
        for key in self._cross:
            self._check_pair(key, "layout cross_F")
        self._F_terms, self._Q_terms, self._ignore_absent = F_terms, Q_terms, ignore_absent
        self.is_constant = all(b.is_constant for b in self.blocks) and not any(
            callable(v) for v in self._cross.values()) and F_terms is None and Q_terms is None
        self._F_const: Array | None = None
        self._Q_const: Array | None = None
        self._base: tuple[Array, Array, list] | None = None

    # --- naming -------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """Block names in state order."""
        return tuple(b.name for b in self.blocks)

    @property
    def labels(self) -> tuple[str, ...]:
        """``"block.component"`` label of every state, in order."""
        return tuple(f"{b.name}.{c}" for b in self.blocks for c in b.components)

    def block(self, name: str) -> StateBlock:
        """The block called ``name``."""
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no state block {name!r}; blocks are {self.names}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._slices

    def slice(self, name: str) -> slice:
        """Slice of block ``name`` in the full vector."""
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"no state block {name!r}; blocks are {self.names}") from None

    def index(self, name: str, component: str) -> int:
        """Index of ``component`` of block ``name`` in the full vector."""
        return self.slice(name).start + self.block(name).index(component)

    def indices(self, names: Iterable[str]) -> Array:
        """Concatenated indices of the blocks ``names`` (in the order given)."""
        idx = [np.arange(self.slice(nm).start, self.slice(nm).stop) for nm in names]
        return np.concatenate(idx) if idx else np.zeros(0, dtype=int)

    def _absent(self, key: Any) -> bool:
        return (self._ignore_absent and isinstance(key, tuple) and len(key) == 2
                and not (key[0] in self._slices and key[1] in self._slices))

    def _check_pair(self, key: Any, what: str) -> tuple[str, str]:
        if not (isinstance(key, tuple) and len(key) == 2):
            raise ValueError(f"{what}: key must be a (row_block, col_block) pair, got {key!r}")
        for nm in key:
            if nm not in self._slices:
                raise KeyError(f"{what}: cross term {key!r} names unknown block {nm!r}; "
                               f"blocks are {self.names}")
        return key

    # --- vectors ------------------------------------------------------------------------
    def split(self, x: Array) -> dict[str, Array]:
        """``{name: x[..., slice(name)]}`` (views) of a vector or stacked vectors."""
        x = np.asarray(x)
        if x.shape[-1] != self.n:
            raise ValueError(f"state vector has {x.shape[-1]} entries, layout has {self.n}")
        return {nm: x[..., s] for nm, s in self._slices.items()}

    def join(self, parts: Mapping[str, Any], fill: float = 0.0) -> Array:
        """Full vector from ``{name: block_vector}``; missing blocks are ``fill``."""
        x = np.full(self.n, fill, dtype=float)
        for nm, v in parts.items():
            s = self.slice(nm)
            v = np.asarray(v, dtype=float)
            if v.shape != (s.stop - s.start,):
                raise ValueError(f"block {nm!r}: expected {s.stop - s.start} values, "
                                 f"got shape {v.shape}")
            x[s] = v
        return x

    # --- model --------------------------------------------------------------------------
    def P0(self) -> Array:
        """Initial covariance: block-diagonal of the blocks' ``P0``."""
        P = np.zeros((self.n, self.n))
        for b in self.blocks:
            s = self._slices[b.name]
            P[s, s] = b.P0
        return P

    def F(self, nav: Any = None) -> Array:
        """Full continuous-time dynamics matrix at ``nav`` (n, n), including cross terms.

        For a constant layout the cached matrix is returned read-only (copy it to modify)."""
        if self.is_constant and self._F_const is not None:
            return self._F_const
        F = np.zeros((self.n, self.n))
        for b in self.blocks:
            s = self._slices[b.name]
            F[s, s] = b.F_at(nav)
        terms: list[tuple[Any, Any, str]] = []
        for b in self.blocks:
            terms += [(k, v, f"block {b.name!r} cross_F") for k, v in b.cross_at(nav).items()]
        terms += [(k, v, "layout cross_F") for k, v in self._cross.items()]
        if self._F_terms is not None:
            terms += [(k, v, "F_terms") for k, v in self._F_terms(nav).items()]
        for key, val, what in terms:
            if what == "F_terms" and self._absent(key):
                continue
            r, c = self._check_pair(key, what)
            sr, sc = self._slices[r], self._slices[c]
            M = val(nav) if callable(val) else val
            # shape per term; finiteness once for the whole matrix (hot path), the term named
            F[sr, sc] += _check_matrix(M, (sr.stop - sr.start, sc.stop - sc.start),
                                       f"{what} {key!r}", finite=False)
        if not np.isfinite(F).all():
            for key, val, what in terms:
                M = val(nav) if callable(val) else val
                if not np.isfinite(np.asarray(M, dtype=float)).all():
                    raise ValueError(f"{what} {key!r}: contains non-finite values")
            raise ValueError("F: contains non-finite values")
        if self.is_constant:
            F.setflags(write=False)
            self._F_const = F
        return F

    def Q(self, nav: Any = None) -> Array:
        """Full white-noise PSD at ``nav`` (n, n): block-diagonal plus ``Q_terms``
        (read-only cached matrix for a constant layout)."""
        if self.is_constant and self._Q_const is not None:
            return self._Q_const
        Q = np.zeros((self.n, self.n))
        for b in self.blocks:
            s = self._slices[b.name]
            Q[s, s] = b.Q_at(nav)
        if self._Q_terms is not None:
            for key, val in self._Q_terms(nav).items():
                if self._absent(key):
                    continue
                r, c = self._check_pair(key, "Q_terms")
                sr, sc = self._slices[r], self._slices[c]
                Q[sr, sc] += _check_matrix(val, (sr.stop - sr.start, sc.stop - sc.start),
                                           f"Q_terms {key!r}", finite=False)
            if not np.isfinite(Q).all():
                raise ValueError("Q_terms: the assembled PSD Q contains non-finite values")
            if not np.allclose(Q, Q.T, rtol=1e-10, atol=1e-300):
                raise ValueError("Q_terms: the assembled PSD Q is not symmetric (give both "
                                 "(a, b) and (b, a) for correlated noise)")
        if self.is_constant:
            Q.setflags(write=False)
            self._Q_const = Q
        return Q

    def _split_constant(self) -> tuple[Array, Array, list]:
        """Constant part of (F, Q) — blocks and cross terms that do not depend on ``nav`` —
        and the list of the remaining ``(kind, key, source)`` pieces (cached)."""
        if self._base is not None:
            return self._base
        F = np.zeros((self.n, self.n))
        Q = np.zeros((self.n, self.n))
        dynamic: list = []
        for b in self.blocks:
            s = self._slices[b.name]
            if callable(b.F):
                dynamic.append(("F", b, None))
            else:
                F[s, s] = b.F
            if callable(b.Q):
                dynamic.append(("Q", b, None))
            else:
                Q[s, s] = b.Q
            if callable(b.cross_F):
                dynamic.append(("cross", b, None))
            else:
                for key, val in b.cross_at(None).items():
                    self._add_term(F, key, val, f"block {b.name!r} cross_F")
        for key, val in self._cross.items():
            if callable(val):
                dynamic.append(("layout", key, val))
            else:
                self._add_term(F, key, val, "layout cross_F")
        self._base = (F, Q, dynamic)
        return self._base

    def _add_term(self, M: Array, key: Any, val: Any, what: str) -> None:
        r, c = self._check_pair(key, what)
        sr, sc = self._slices[r], self._slices[c]
        M[sr, sc] += _check_matrix(val, (sr.stop - sr.start, sc.stop - sc.start),
                                   f"{what} {key!r}")

    def F_Q(self, nav: Any = None, dense: Callable[[Any, Array, Array], None] | None = None
            ) -> tuple[Array, Array]:
        """``(F, Q)`` at ``nav`` in one pass (new arrays).

        ``dense(nav, F, Q)``, if given, adds in place exactly what ``F_terms``/``Q_terms`` give
        (a compiled equivalent, e.g. :class:`navlab.ins.error_model.InsFQ`); ``F_terms`` and
        ``Q_terms`` are then not called. Without ``dense`` this is ``(self.F(nav),
        self.Q(nav))``. The constant blocks are assembled once and cached."""
        if dense is None:
            return np.array(self.F(nav)), np.array(self.Q(nav))
        F0, Q0, dynamic = self._split_constant()
        F, Q = F0.copy(), Q0.copy()
        for kind, b, val in dynamic:
            if kind == "F":
                s = self._slices[b.name]
                F[s, s] = b.F_at(nav)
            elif kind == "Q":
                s = self._slices[b.name]
                Q[s, s] = b.Q_at(nav)
            elif kind == "cross":
                for key, v in b.cross_at(nav).items():
                    self._add_term(F, key, v, f"block {b.name!r} cross_F")
            else:
                self._add_term(F, b, val(nav), "layout cross_F")
        dense(nav, F, Q)
        if not (np.isfinite(F).all() and np.isfinite(Q).all()):
            raise ValueError("F_Q: the assembled F or Q contains non-finite values (check the "
                             "navigation state and the blocks' F/Q)")
        if not np.array_equal(Q, Q.T) and not np.allclose(Q, Q.T, rtol=1e-10, atol=1e-300):
            raise ValueError("F_Q: the assembled PSD Q is not symmetric")
        return F, Q

    def assemble_H(self, H: Mapping[str, Any] | Array, m: int | None = None) -> Array:
        """Full measurement matrix (m, n) from ``{block_name: (m, n_block)}`` or a full array."""
        if not isinstance(H, Mapping):
            Hf = np.atleast_2d(np.asarray(H, dtype=float))
            if Hf.shape[-1] != self.n or (m is not None and Hf.shape[0] != m):
                raise ValueError(f"H: expected shape ({m if m is not None else 'm'}, {self.n}),"
                                 f" got {Hf.shape}")
            return Hf
        if not H:
            raise ValueError("H: empty mapping")
        out: Array | None = None
        for nm, Hb in H.items():
            s = self.slice(nm)
            Hb = np.atleast_2d(np.asarray(Hb, dtype=float))
            if out is None:
                m = Hb.shape[0] if m is None else m
                out = np.zeros((m, self.n))
            if Hb.shape != (m, s.stop - s.start):
                raise ValueError(f"H[{nm!r}]: expected shape ({m}, {s.stop - s.start}), "
                                 f"got {Hb.shape}")
            out[:, s] += Hb
        assert out is not None
        return out

    def assemble_G(self, G: Mapping[str, Any] | Array) -> Array:
        """Full reset Jacobian (n, n) from a full array or ``{block: (nb, nb)}`` (identity
        elsewhere)."""
        if not isinstance(G, Mapping):
            return _check_matrix(G, (self.n, self.n), "reset Jacobian G")
        Gf = np.eye(self.n)
        for nm, Gb in G.items():
            s = self.slice(nm)
            Gf[s, s] = _check_matrix(Gb, (s.stop - s.start, s.stop - s.start), f"G[{nm!r}]")
        return Gf

    def __repr__(self) -> str:
        inner = ", ".join(f"{b.name}[{b.n}]" for b in self.blocks)
        return f"ErrorState({inner}; n={self.n})"
