"""Trajectory simulator: exact vehicle kinematics on the rotating WGS-84 ellipsoid (NavLab).

A trajectory is an initial state followed by segments, each with a duration and the inputs
``omega_LB_B`` (angular velocity of the body B relative to the wander-azimuth frame L, in B)
[rad/s] and ``dv_EB_B_dt`` (time derivative of the body-frame velocity components v_EB_B)
[m/s²], constant or functions of the time since the segment started. With both zero the vehicle
keeps its attitude relative to the local level and travels along the ellipsoid at constant
height ("flies level around the Earth"), as in Gade's NavLab.

Internally ``R_EL``, depth ``z_EB``, ``R_LB`` and ``v_EB_B`` are integrated (classical RK4 with
steps that land on every requested time and segment boundary, re-orthonormalised) — never
latitude/longitude or Euler angles, so poles, ±180° and vertical attitudes are regular. The IMU
increments ∫ω_IB_B dt and ∫f_IB_B dt are integrated as augmented states by the same scheme.
Derivation: ``docs/trajectory.md``. WGS-84 ellipsoid and normal gravity, E axes z to the North
Pole and x to latitude = longitude = 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab import nvector as nv
from navlab.rotations import R2zyx, orthonormalize, rot_z, zyx2R
from navlab.sim import _kernels as K

Array = NDArray[np.float64]
Input = ArrayLike | Callable[[float], ArrayLike]

__all__ = ["ImuIncrements", "InitialState", "Segment", "Trajectory", "Truth"]

_CHUNK = 1 << 17  # RK4 steps per kernel call (bounds the memory of callable-input nodes)
_MAX_SUB = 4096  # longer knot intervals are split (only the recorded knots are output)


# ----------------------------------------------------------------------------------------------
# truth


@dataclass
class Truth:
    """True trajectory sampled at times ``t``; every array has time as its first axis.

    Frames: E Earth-fixed (z to the North Pole, x to lat = lon = 0), N north-east-down, L
    wander-azimuth (z down, ``R_EL = R_EN @ Rz(wander_azimuth)``), B body, I inertial. SI units.

    Attributes:
        t: (N,) time [s].
        n_EB_E: (N, 3) n-vector of B (unit normal to the ellipsoid), in E.
        z_EB: (N,) depth of B below the ellipsoid [m] (height = −depth).
        p_EB_E: (N, 3) ECEF position of B [m].
        R_EB, R_NB, R_LB, R_EL: (N, 3, 3) orientations (``x_E = R_EB @ x_B`` etc.).
        wander_azimuth: (N,) azimuth of L's x-axis from north, positive towards east [rad].
        v_EB_E, v_EB_N, v_EB_B: (N, 3) velocity of B relative to E in E, N and B [m/s].
        omega_IB_B, omega_EB_B: (N, 3) angular velocity of B relative to I and E, in B [rad/s].
        f_IB_B: (N, 3) specific force (what ideal accelerometers measure), in B [m/s²].
        a_EB_E: (N, 3) acceleration of B relative to E (d/dt v_EB_E, differentiated in E), in E.

    Rates (ω, f, a) at a segment boundary belong to the segment that starts there.
    """

    t: Array
    n_EB_E: Array
    z_EB: Array
    p_EB_E: Array
    R_EB: Array
    R_NB: Array
    R_LB: Array
    R_EL: Array
    wander_azimuth: Array
    v_EB_E: Array
    v_EB_N: Array
    v_EB_B: Array
    omega_IB_B: Array
    omega_EB_B: Array
    f_IB_B: Array
    a_EB_E: Array

    @property
    def lat(self) -> Array:
        """Geodetic latitude [rad]."""
        return nv.n_E2lat_lon(self.n_EB_E)[0]

    @property
    def lon(self) -> Array:
        """Longitude [rad] in (−π, π]."""
        return nv.n_E2lat_lon(self.n_EB_E)[1]

    @property
    def height(self) -> Array:
        """Height above the ellipsoid [m]."""
        return -self.z_EB

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def as_dict(self) -> dict[str, Array]:
        """All fields (not the derived properties) as a name → array dict."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


class ImuIncrements(NamedTuple):
    """Exact ideal IMU increments over ``(t[k-1], t[k]]``, k = 1..N−1 (body axes)."""

    dt: Array
    """(N−1,) interval lengths [s]."""
    dtheta_IB_B: Array
    """(N−1, 3) ∫ ω_IB_B dt [rad]."""
    dv_IB_B: Array
    """(N−1, 3) ∫ f_IB_B dt [m/s]."""


# ----------------------------------------------------------------------------------------------
# specification


def _vec3(value: ArrayLike, name: str) -> Array:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a}")
    return a


@dataclass(frozen=True)
class Segment:
    """One piece of a trajectory: ``duration`` [s] with inputs constant or functions of ``t_rel``.

    ``omega_LB_B`` [rad/s] and ``dv_EB_B_dt`` [m/s²] are each a 3-vector or a callable
    ``f(t_rel) -> (3,)`` of the time since the segment's start. A callable that also accepts an
    array ``t_rel`` of shape (M,) and returns (M, 3) is evaluated vectorised (checked against
    scalar calls); otherwise it is called once per integration node (slower). ``name`` is a
    label for messages and plots.
    """

    duration: float
    omega_LB_B: Input = (0.0, 0.0, 0.0)
    dv_EB_B_dt: Input = (0.0, 0.0, 0.0)
    name: str = ""

    def __post_init__(self) -> None:
        d = float(self.duration)
        if not (math.isfinite(d) and d > 0.0):
            raise ValueError(f"Segment{' ' + self.name if self.name else ''}: duration must be "
                             f"positive and finite, got {self.duration!r}")
        object.__setattr__(self, "duration", d)
        for key in ("omega_LB_B", "dv_EB_B_dt"):
            v = getattr(self, key)
            if not callable(v):
                object.__setattr__(self, key, _vec3(v, f"Segment.{key}"))

    @property
    def is_constant(self) -> bool:
        """True when both inputs are constant vectors."""
        return not (callable(self.omega_LB_B) or callable(self.dv_EB_B_dt))

    def inputs(self, t_rel: ArrayLike) -> Array:
        """Inputs ``[omega_LB_B, dv_EB_B_dt]`` at times ``t_rel`` (M,) → (M, 6)."""
        t_rel = np.atleast_1d(np.asarray(t_rel, dtype=float))
        return np.concatenate(
            [_evaluate(self.omega_LB_B, t_rel, "omega_LB_B"),
             _evaluate(self.dv_EB_B_dt, t_rel, "dv_EB_B_dt")], axis=1)


def _evaluate(spec: Input, t_rel: Array, name: str) -> Array:
    """Evaluate a constant or callable input at ``t_rel`` (M,) → (M, 3)."""
    m = t_rel.shape[0]
    if not callable(spec):
        return np.broadcast_to(spec, (m, 3))
    out = None
    try:
        with np.errstate(all="ignore"):
            vec = np.asarray(spec(t_rel), dtype=float)
        if vec.shape == (m, 3):
            idx = np.unique([0, m // 2, m - 1])
            ref = np.array([_vec3(spec(float(t_rel[i])), name) for i in idx])
            if np.allclose(vec[idx], ref, rtol=1e-13, atol=1e-15):
                out = vec
    except (TypeError, ValueError):
        out = None
    if out is None:
        out = np.empty((m, 3))
        for i in range(m):
            out[i] = _vec3(spec(float(t_rel[i])), f"{name}(t_rel={t_rel[i]:g})")
    if not np.all(np.isfinite(out)):
        bad = int(np.argmax(~np.all(np.isfinite(out), axis=1)))
        raise ValueError(f"{name} returned a non-finite value at t_rel={t_rel[bad]:g}")
    return out


@dataclass(frozen=True)
class InitialState:
    """Initial position, attitude and velocity.

    ``lat``, ``lon`` geodetic [rad]; ``height`` above the ellipsoid [m]; ``roll``, ``pitch``,
    ``yaw`` of B relative to N (``R_NB = zyx2R(yaw, pitch, roll)``) [rad]; ``v_EB_B`` [m/s];
    ``wander_azimuth`` of L at the start [rad]. Use :meth:`from_nvector` for a non-singular
    specification (exact at the poles and at vertical attitude).
    """

    lat: float
    lon: float
    height: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    v_EB_B: ArrayLike = (0.0, 0.0, 0.0)
    wander_azimuth: float = 0.0
    _n_EB_E: Array | None = field(default=None, repr=False, compare=False)
    _R_NB: Array | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        for key in ("lat", "lon", "height", "roll", "pitch", "yaw", "wander_azimuth"):
            v = float(getattr(self, key))
            if not math.isfinite(v):
                raise ValueError(f"InitialState.{key} must be finite, got {v!r}")
            object.__setattr__(self, key, v)
        if abs(self.lat) > math.pi / 2 + 1e-12:
            raise ValueError(f"InitialState.lat must be in [-π/2, π/2] rad, got {self.lat!r} "
                             "(radians, not degrees?)")
        object.__setattr__(self, "v_EB_B", _vec3(self.v_EB_B, "InitialState.v_EB_B"))

    @classmethod
    def from_nvector(
        cls,
        n_EB_E: ArrayLike,
        z_EB: float,
        R_NB: ArrayLike,
        v_EB_B: ArrayLike = (0.0, 0.0, 0.0),
        wander_azimuth: float = 0.0,
    ) -> InitialState:
        """From n-vector, depth [m] and ``R_NB`` (N as :func:`navlab.nvector.n_E2R_EN`)."""
        n = _vec3(n_EB_E, "InitialState.n_EB_E")
        if abs(np.linalg.norm(n) - 1.0) > 1e-6:
            raise ValueError(f"InitialState.n_EB_E must be a unit vector, |n| = "
                             f"{np.linalg.norm(n)}")
        n = nv.unit(n)
        R = np.asarray(R_NB, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) \
                or np.linalg.det(R) <= 0:
            raise ValueError("InitialState.R_NB must be a (3, 3) rotation matrix")
        R = orthonormalize(R)
        lat, lon = nv.n_E2lat_lon(n)
        yaw, pitch, roll = R2zyx(R)
        return cls(float(lat), float(lon), -float(z_EB), float(roll), float(pitch), float(yaw),
                   v_EB_B, float(wander_azimuth), _n_EB_E=n, _R_NB=R)

    @property
    def n_EB_E(self) -> Array:
        """Initial n-vector in E."""
        if self._n_EB_E is not None:
            return self._n_EB_E.copy()
        return nv.lat_lon2n_E(self.lat, self.lon)

    @property
    def z_EB(self) -> float:
        """Initial depth [m]."""
        return -self.height

    @property
    def R_NB(self) -> Array:
        """Initial orientation of B relative to N."""
        if self._R_NB is not None:
            return self._R_NB.copy()
        return zyx2R(self.yaw, self.pitch, self.roll)

    @property
    def R_EL(self) -> Array:
        """Initial orientation of L relative to E."""
        return nv.n_E_and_wa2R_EL(self.n_EB_E, self.wander_azimuth)

    @property
    def R_LB(self) -> Array:
        """Initial orientation of B relative to L (``Rz(wander)ᵀ R_NB``)."""
        return rot_z(self.wander_azimuth).T @ self.R_NB

    def state_vector(self) -> Array:
        """The simulator's internal state vector (see :mod:`navlab.sim._kernels`)."""
        x = np.zeros(K.NX)
        x[0:9] = self.R_EL.ravel()
        x[9] = self.z_EB
        x[10:19] = self.R_LB.ravel()
        x[19:22] = self.v_EB_B
        return x


# ----------------------------------------------------------------------------------------------
# trajectory


class Trajectory:
    """An initial state and a sequence of segments, starting at time ``t0`` [s].

    ``max_step`` [s] is the largest internal RK4 step (steps also land on every requested time
    and segment boundary). The default suits manoeuvres with rates varying over ≳ 1 s; use a
    smaller one for fast callable inputs (vibration).
    """

    def __init__(
        self,
        initial: InitialState,
        segments: Sequence[Segment],
        t0: float = 0.0,
        max_step: float = 0.01,
    ) -> None:
        if not isinstance(initial, InitialState):
            raise TypeError(f"initial must be an InitialState, got {type(initial).__name__}")
        segments = list(segments)
        if not segments:
            raise ValueError("a Trajectory needs at least one Segment")
        for i, s in enumerate(segments):
            if not isinstance(s, Segment):
                raise TypeError(f"segments[{i}] must be a Segment, got {type(s).__name__}")
        if not (math.isfinite(float(t0))):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        if not (float(max_step) > 0.0 and math.isfinite(float(max_step))):
            raise ValueError(f"max_step must be positive, got {max_step!r}")
        self.initial = initial
        self.segments = segments
        self.t0 = float(t0)
        self.max_step = float(max_step)
        self._bounds = np.concatenate([[0.0], np.cumsum([s.duration for s in segments])])

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(self._bounds[-1])

    @property
    def t_end(self) -> float:
        """End time ``t0 + duration`` [s]."""
        return self.t0 + self.duration

    @property
    def boundaries(self) -> Array:
        """Segment start times and the end time, absolute [s] (S+1,)."""
        return self.t0 + self._bounds

    def __repr__(self) -> str:
        return (f"Trajectory({len(self.segments)} segments, duration={self.duration:g} s, "
                f"t0={self.t0:g})")

    # -- public API -----------------------------------------------------------------------------

    def truth(self, t: ArrayLike) -> Truth:
        """True state at times ``t`` [s] (any order, within ``[t0, t0 + duration]``)."""
        t = self._check_times(t, "t")
        if t.size == 1 or np.all(np.diff(t) > 0.0):  # fast path: strictly increasing
            states, _ = self._integrate(t - self.t0)
            return self._assemble(t, states)
        order = np.argsort(t, kind="stable")
        ts = t[order]
        uniq, inv = np.unique(ts, return_inverse=True)
        states, _ = self._integrate(uniq - self.t0)
        truth = self._assemble(uniq, states)
        out = {k: v[inv] for k, v in truth.as_dict().items()}
        back = np.empty_like(order)
        back[order] = np.arange(order.size)
        return Truth(**{k: v[back] for k, v in out.items()})

    def imu_increments(self, t: ArrayLike) -> ImuIncrements:
        """Exact ideal IMU increments over ``(t[k-1], t[k]]`` for strictly increasing ``t``.

        ``dtheta_IB_B = ∫ω_IB_B dt`` and ``dv_IB_B = ∫f_IB_B dt`` (body components integrated
        over the interval, so coning and sculling are present), from augmented states.
        """
        t = self._increasing_times(t)
        _, incs = self._integrate(t - self.t0)
        return self._increments(t, incs)

    def simulate(self, t: ArrayLike) -> tuple[Truth, ImuIncrements]:
        """Truth at strictly increasing ``t`` and the increments between them, in one pass."""
        t = self._increasing_times(t)
        states, incs = self._integrate(t - self.t0)
        return self._assemble(t, states), self._increments(t, incs)

    # -- internals ------------------------------------------------------------------------------

    def _increasing_times(self, t: ArrayLike) -> Array:
        t = self._check_times(t, "t")
        if t.size < 2 or np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(np.diff(t) <= 0.0)) + 1 if t.size >= 2 else 0
            raise ValueError(f"t must be strictly increasing with at least 2 samples "
                             f"(first offending index {k})")
        return t

    @staticmethod
    def _increments(t: Array, incs: Array) -> ImuIncrements:
        return ImuIncrements(np.diff(t), np.ascontiguousarray(incs[:, 0:3]),
                             np.ascontiguousarray(incs[:, 3:6]))

    def _check_times(self, t: ArrayLike, name: str) -> Array:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f"{name} must be a non-empty 1-D array of times, shape {t.shape}")
        bad = ~np.isfinite(t)
        tol = 1e-12 * max(1.0, abs(self.t0), abs(self.t_end))
        bad |= (t < self.t0 - tol) | (t > self.t_end + tol)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ValueError(f"{name}[{k}] = {float(t[k])!r} is outside the trajectory's time span "
                             f"[{self.t0:g}, {self.t_end:g}] s")
        return np.clip(t, self.t0, self.t_end)

    def _integrate(self, tau: Array) -> tuple[tuple[Array, Array, Array, Array], Array]:
        """States at sorted unique relative times ``tau`` and the increments between them.

        Returns ``(R_EL, z_EB, R_LB, v_EB_B)`` at ``tau`` and ``incs (N−1, 6)`` (∫ω_IB_B,
        ∫f_IB_B over each interval).
        """
        bounds = self._bounds
        knots = np.union1d(tau, bounds[bounds < tau[-1]])
        n_int = knots.size - 1
        n = tau.size
        R_EL = np.empty((n, 3, 3))
        z = np.empty(n)
        R_LB = np.empty((n, 3, 3))
        v = np.empty((n, 3))
        incs = np.empty((n, 6))
        x = self.initial.state_vector()
        row = 0
        if tau[0] == 0.0:  # the initial state is requested
            R_EL[0], z[0], R_LB[0], v[0] = (x[0:9].reshape(3, 3), x[9],
                                            x[10:19].reshape(3, 3), x[19:22])
            row = 1
        if n_int > 0:
            if knots.size == tau.size + (tau[0] > 0.0):  # no extra knots: record them all
                record = np.ones(n_int, dtype=bool)
            else:
                record = np.isin(knots[1:], tau, assume_unique=True)
            nsub = np.maximum(1, np.ceil(np.diff(knots) / self.max_step - 1e-9)).astype(np.int64)
            if nsub.max() > _MAX_SUB:  # split long intervals (bounds the input-node memory)
                m = -(-nsub // _MAX_SUB)
                first = np.repeat(np.cumsum(m) - m, m)
                j = np.arange(first.size) - first
                left = np.repeat(knots[:-1], m) + j * np.repeat(np.diff(knots) / m, m)
                knots = np.r_[left, knots[-1]]
                record = np.repeat(record, m) & (j == np.repeat(m, m) - 1)
                nsub = np.maximum(1, np.ceil(np.diff(knots) / self.max_step - 1e-9)
                                  ).astype(np.int64)
                n_int = knots.size - 1
            seg = np.clip(np.searchsorted(bounds, knots[:-1], side="right") - 1, 0,
                          len(self.segments) - 1)
            # chunks: never across a segment boundary, at most ~_CHUNK steps each
            budget = np.cumsum(nsub) // _CHUNK
            cut = np.flatnonzero(np.r_[True, (seg[1:] != seg[:-1]) | (budget[1:] != budget[:-1])])
            for a, b in zip(cut, np.r_[cut[1:], n_int], strict=True):
                s = self.segments[seg[a]]
                row = self._run_chunk(x, knots[a:b + 1], nsub[a:b], record[a:b], row, s,
                                      bounds[seg[a]], (R_EL, z, R_LB, v, incs))
        if row != n:  # pragma: no cover - internal consistency
            raise RuntimeError(f"trajectory integration recorded {row} of {n} samples")
        return (R_EL, z, R_LB, v), incs[1:]

    def _run_chunk(self, x: Array, knots: Array, nsub: Array, record: Array, row: int,
                   seg: Segment, t_seg: float, outs: tuple[Array, ...]) -> int:
        if seg.is_constant:
            u_const = np.concatenate([seg.omega_LB_B, seg.dv_EB_B_dt])
            return K.integrate_chunk(x, knots, nsub, record, row, u_const, np.zeros((1, 6)),
                                     False, *outs)
        # stage nodes: start and midpoint of every RK4 step, then the final end point
        h = np.diff(knots) / nsub
        step_h = np.repeat(h, nsub)
        j = np.arange(step_h.size) - np.repeat(np.cumsum(nsub) - nsub, nsub)
        t_start = np.repeat(knots[:-1], nsub) + j * step_h
        nodes = np.empty(2 * step_h.size + 1)
        nodes[0:-1:2] = t_start
        nodes[1:-1:2] = t_start + 0.5 * step_h
        nodes[-1] = knots[-1]
        u_nodes = np.ascontiguousarray(seg.inputs(nodes - t_seg))
        return K.integrate_chunk(x, knots, nsub, record, row, np.zeros(6), u_nodes, True,
                                 *outs)

    def _inputs_at(self, tau: Array) -> Array:
        """Inputs (N, 6) at relative times ``tau``, half-open segments [start, end)."""
        seg = np.clip(np.searchsorted(self._bounds, tau, side="right") - 1, 0,
                      len(self.segments) - 1)
        u = np.empty((tau.size, 6))
        for s in np.unique(seg):
            m = seg == s
            u[m] = self.segments[s].inputs(tau[m] - self._bounds[s])
        return u

    def _assemble(self, t: Array, states: tuple[Array, Array, Array, Array]) -> Truth:
        R_EL, z, R_LB, v_B = states
        R_EB, v_E, der = K.derived_many(R_EL, z, R_LB, v_B, self._inputs_at(t - self.t0))
        n_E = -R_EL[:, :, 2]
        R_NE = np.swapaxes(nv.n_E2R_EN(n_E), -1, -2)
        R_NB = R_NE @ R_EB
        R_NL = R_NE @ R_EL
        return Truth(
            t=t.copy(), n_EB_E=n_E, z_EB=z, p_EB_E=nv.n_EB_E2p_EB_E(n_E, z), R_EB=R_EB,
            R_NB=R_NB, R_LB=R_LB, R_EL=R_EL,
            wander_azimuth=np.arctan2(R_NL[:, 1, 0], R_NL[:, 0, 0]), v_EB_E=v_E,
            v_EB_N=np.einsum("nij,nj->ni", R_NE, v_E), v_EB_B=v_B,
            omega_IB_B=np.ascontiguousarray(der[:, 0:3]),
            omega_EB_B=np.ascontiguousarray(der[:, 3:6]),
            f_IB_B=np.ascontiguousarray(der[:, 6:9]), a_EB_E=np.ascontiguousarray(der[:, 9:12]),
        )
