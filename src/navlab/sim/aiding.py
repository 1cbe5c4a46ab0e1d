"""Aiding-sensor simulators: GNSS, DVL, depth, compass, ZUPT, GNSS heading, USBL, acoustic range.

Each simulator is ``simulate_<kind>(truth, params, rng, t_stamp=None) -> SensorOutput``:

- ``truth``: any object with the attributes below, sampled at the true measurement times
  ``truth.t`` (N,) (strictly increasing) — a ``navlab.sim.Truth`` or a test double. Used:
  ``t`` (N,), ``p_EB_E`` (N,3) [m], ``n_EB_E`` (N,3), ``z_EB`` (N,) [m], ``R_EB`` (N,3,3),
  ``v_EB_E`` (N,3) [m/s], ``omega_EB_B`` (N,3) [rad/s]. Everything else (``R_NB``, ``v_EB_B``,
  the sensor's position/velocity) is derived from these, so the truth only has to be consistent
  in them.
- ``params``: the sensor's parameter dataclass (SI units and radians; the scenario layer converts
  datasheet units with :mod:`navlab.units`). Every sensor has ``name``, lever arm ``p_BS_B``
  (from B to the sensor point S, in B) [m], mounting ``R_BS`` (3,3), ``outages`` (half-open
  intervals ``[t0, t1)`` of ``truth.t`` with no valid output) and ``invalid`` (``"drop"``:
  invalid samples are removed, ``"nan"``: kept with NaN values and quality 0).
- ``rng``: a master seed (int; then the process sub-streams are
  ``sensor_rng(seed, params.name, "<process>")``) or a factory ``process -> Generator``
  (:func:`rng_factory`). Every error process draws from its own sub-stream, so adding a sensor or
  a process never changes the numbers of the others.
- ``t_stamp`` (N,): the logged times (:class:`navlab.sim.timing.MeasurementTimes`); default
  ``truth.t``.

The result :class:`SensorOutput` holds exactly what a dataset stream holds (field names of
:mod:`navlab.data.kinds`; SI) plus ``t_true`` and ``true_errors`` (measured − true per output
field, and the realisation of each error process). Derivations and conventions:
``docs/aiding_sensors.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navlab import nvector as nv
from navlab.data.kinds import KINDS, FieldSpec, KindSpec, register_kind
from navlab.rotations import R2zyx, rotvec2R
from navlab.sim.errors import GaussMarkov, RandomConstant, WhiteNoise
from navlab.sim.seeding import sensor_rng

Array = NDArray[np.float64]
RngFactory = Callable[[str], np.random.Generator]

__all__ = [
    "CompassParams",
    "DepthParams",
    "DvlParams",
    "DvlWaterParams",
    "GnssHeadingParams",
    "GnssPositionParams",
    "GnssVelocityParams",
    "RangeParams",
    "SensorOutput",
    "SensorParams",
    "UsblParams",
    "ZuptParams",
    "rng_factory",
    "simulate",
    "simulate_compass",
    "simulate_depth",
    "simulate_dvl",
    "simulate_dvl_water",
    "simulate_gnss_heading",
    "simulate_gnss_position",
    "simulate_gnss_velocity",
    "simulate_range",
    "simulate_usbl",
    "simulate_zupt",
    "two_way_travel_time",
    "wrap_angle",
]

# Water-track DVL: velocity of S relative to the water W, in S. Registered here until the kind
# registry (navlab.data.kinds) carries it; a kind already registered there takes precedence.
if "dvl_water" not in KINDS:
    register_kind(
        KindSpec(
            "dvl_water",
            "Doppler velocity log, water track: velocity of the sensor relative to the water, "
            "in S (v_WS_S)",
            required=(FieldSpec("v_S", (3,), nan_ok=True),),
            optional=(FieldSpec("altitude", nan_ok=True),),
            measurement=("v_S",),
        )
    )


# ---------------------------------------------------------------------------------------------
# output and random streams


@dataclass(eq=False)
class SensorOutput:
    """One simulated measurement stream (what a dataset stream holds, plus the truth behind it).

    ``t`` (N,) stamped times [s]; ``t_true`` (N,) when the world was sampled; ``fields`` the
    value arrays named as in :mod:`navlab.data.kinds`; ``sigma`` (N, k) or ``cov`` (N, k, k)
    of the kind's measurement fields (the white part, as a device reports it); ``quality`` (N,)
    int (1 = valid, 0 = invalid/NaN row, GNSS: the configured fix type); ``R_BS``, ``p_BS_B``
    the mounting and lever arm; ``params`` the sensor parameters (SI, JSON-friendly);
    ``true_errors``: for each output field the total error (measured − true) and the realisation
    of each error process (per-sample arrays (N, …) or constants).
    """

    name: str
    kind: str
    t: Array
    fields: dict[str, Array]
    quality: NDArray[np.int64]
    R_BS: Array
    p_BS_B: Array
    params: dict[str, Any]
    true_errors: dict[str, Array]
    t_true: Array
    sigma: Array | None = None
    cov: Array | None = None

    def __len__(self) -> int:
        return int(self.t.size)

    def to_stream(self) -> Any:
        """The dataset stream (``navlab.data.stream.Stream``, validated) of this output."""
        from navlab.data.stream import Stream

        return Stream(
            name=self.name,
            kind=self.kind,
            t=self.t,
            fields=self.fields,
            sigma=self.sigma,
            cov=self.cov,
            quality=self.quality,
            R_BS=self.R_BS,
            p_BS_B=self.p_BS_B,
            params=self.params,
        )


def rng_factory(master_seed: int, sensor_name: str) -> RngFactory:
    """``process -> sensor_rng(master_seed, sensor_name, process)``."""
    return lambda process: sensor_rng(master_seed, sensor_name, process)


def _factory(rng: int | RngFactory, name: str) -> RngFactory:
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return rng_factory(int(rng), name)
    if callable(rng):
        return rng
    raise ValueError(
        f"rng must be a master seed (int) or a factory process -> Generator, got {rng!r}"
    )


# ---------------------------------------------------------------------------------------------
# parameter validation


def _vec(x: Any, what: str, k: int = 3, *, nonneg: bool = False) -> Array:
    try:
        a = np.broadcast_to(np.asarray(x, dtype=float), (k,)).copy()
    except (ValueError, TypeError):
        raise ValueError(f"{what} must be a scalar or a ({k},) vector, got {x!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a}")
    if nonneg and np.any(a < 0):
        raise ValueError(f"{what} must be ≥ 0, got {a}")
    return a


def _scalar(x: Any, what: str, *, nonneg: bool = False, positive: bool = False) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {x!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{what} must be finite, got {v}")
    if positive and v <= 0:
        raise ValueError(f"{what} must be > 0, got {v}")
    if nonneg and v < 0:
        raise ValueError(f"{what} must be ≥ 0, got {v}")
    return v


def _rotation(R: Any, what: str) -> Array:
    a = np.asarray(R, dtype=float)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be a finite (3, 3) rotation matrix, got shape {a.shape}")
    if np.max(np.abs(a @ a.T - np.eye(3))) > 1e-9 or np.linalg.det(a) <= 0:
        raise ValueError(f"{what} must be a rotation matrix (orthonormal, det +1)")
    return a.copy()


def _intervals(iv: Any, what: str) -> tuple[tuple[float, float], ...]:
    out = []
    for i, pair in enumerate(iv):
        try:
            t0, t1 = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"{what}[{i}] must be a (t0, t1) pair, got {pair!r}") from None
        if math.isnan(t0) or math.isnan(t1) or not t0 < t1:
            raise ValueError(f"{what}[{i}] = ({t0}, {t1}): need t0 < t1 (half-open [t0, t1))")
        out.append((t0, t1))
    return tuple(out)


def _in_intervals(t: Array, iv: tuple[tuple[float, float], ...]) -> NDArray[np.bool_]:
    m = np.zeros(t.shape, dtype=bool)
    for t0, t1 in iv:
        m |= (t >= t0) & (t < t1)
    return m


@dataclass(frozen=True, kw_only=True, eq=False)
class SensorParams:
    """Common sensor parameters (SI).

    ``name`` stream name (also selects the random sub-streams); ``p_BS_B`` (3,) lever arm [m];
    ``R_BS`` (3,3) mounting (default identity); ``outages`` half-open ``[t0, t1)`` intervals of
    true time without valid output; ``invalid`` ``"drop"`` or ``"nan"`` (see module docstring).
    """

    name: str = "sensor"
    p_BS_B: Any = (0.0, 0.0, 0.0)
    R_BS: Any = None
    outages: Any = ()
    invalid: str = "drop"

    def _q(self, f: str) -> str:
        return f"{type(self).__name__}.{f}"

    def _set(self, f: str, v: Any) -> None:
        object.__setattr__(self, f, v)

    def _scalars(
        self, *names: str, nonneg: bool = False, positive: bool = False, optional: bool = False
    ) -> None:
        """Check each named field with :func:`_scalar` and store it as a float; with
        ``optional``, a field that is ``None`` is left as it is (otherwise ``None`` fails)."""
        for f in names:
            v = getattr(self, f)
            if not (optional and v is None):
                self._set(f, _scalar(v, self._q(f), nonneg=nonneg, positive=positive))

    def _vectors(self, *names: str, nonneg: bool = False) -> None:
        """Check each named field with :func:`_vec` and store it as a (3,) array."""
        for f in names:
            self._set(f, _vec(getattr(self, f), self._q(f), nonneg=nonneg))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ValueError(
                f"{self._q('name')} must be non-empty text without '/', got {self.name!r}"
            )
        self._vectors("p_BS_B")
        self._set("R_BS", np.eye(3) if self.R_BS is None else _rotation(self.R_BS, self._q("R_BS")))
        self._set("outages", _intervals(self.outages, self._q("outages")))
        if self.invalid not in ("drop", "nan"):
            raise ValueError(f"{self._q('invalid')} must be 'drop' or 'nan', got {self.invalid!r}")
        self._validate()

    def _validate(self) -> None:  # per-sensor checks
        pass

    def as_dict(self) -> dict[str, Any]:
        """The parameters as JSON-friendly values (arrays as lists, callables as their repr)."""
        out: dict[str, Any] = {"type": type(self).__name__}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif callable(v):
                v = f"callable {getattr(v, '__name__', repr(v))}"
            elif isinstance(v, tuple):
                v = [list(x) if isinstance(x, tuple) else x for x in v]
            out[f.name] = v
        return out


@dataclass(frozen=True, kw_only=True, eq=False)
class GnssPositionParams(SensorParams):
    """GNSS antenna position: white NED noise σ ``sigma_N`` (3,) [m] + first-order Gauss–Markov
    (``gm_sigma_N`` (3,) [m], ``gm_tau`` [s]). The reported covariance is the white part,
    ``R_EN diag(σ²) R_NE``, with σ multiplied by ``report_factor`` (≥ 0; > 1 inflates);
    ``quality`` is the fix flag of valid samples (e.g. 1 = fix)."""

    name: str = "gnss"
    sigma_N: Any = (1.0, 1.0, 2.0)
    gm_sigma_N: Any = (0.0, 0.0, 0.0)
    gm_tau: float = 300.0
    report_factor: float = 1.0
    quality: int = 1

    def _validate(self) -> None:
        self._vectors("sigma_N", "gm_sigma_N", nonneg=True)
        self._scalars("gm_tau", positive=True)
        self._scalars("report_factor", nonneg=True)
        if not isinstance(self.quality, int | np.integer) or self.quality < 1:
            raise ValueError(f"{self._q('quality')} must be an integer ≥ 1, got {self.quality!r}")


@dataclass(frozen=True, kw_only=True, eq=False)
class GnssVelocityParams(SensorParams):
    """GNSS antenna velocity v_ES_E: white NED noise σ ``sigma_N`` (3,) [m/s]; the reported
    covariance is ``R_EN diag(σ²) R_NE`` with σ multiplied by ``report_factor``."""

    name: str = "gnss_velocity"
    sigma_N: Any = (0.05, 0.05, 0.1)
    report_factor: float = 1.0

    def _validate(self) -> None:
        self._vectors("sigma_N", nonneg=True)
        self._scalars("report_factor", nonneg=True)


Seabed = float | Callable[[Array], Array] | None
Current = ArrayLike | Callable[[Array, Array, Array], Array]


@dataclass(frozen=True, kw_only=True, eq=False)
class DvlParams(SensorParams):
    """DVL bottom track, ``v_meas = (I + diag(s)) R_mis v_ES_S + b + w`` in S.

    ``scale_sigma`` (3,) σ of the scale-factor errors s [1]; ``bias_sigma`` (3,) σ of the bias b
    [m/s]; ``misalignment_sigma`` (3,) σ of the rotation vector θ of ``R_mis = rotvec2R(θ)``
    [rad]; each a random constant, or with ``scale_tau``/``bias_tau``/``misalignment_tau`` [s]
    a stationary first-order Gauss–Markov process per component (σ = its stationary σ, τ its
    correlation time: the slowly varying sound-speed, absorption, terrain and beam terms of a
    DVL error budget); ``sigma`` (3,) white noise w [m/s] (the reported σ). Altitude:
    ``seabed`` is the depth of a flat seabed below the ellipsoid [m], or a callable ``n_E (N,3)
    -> seabed depth (N,)``, or ``None`` (no altitude output, no range limit); the altitude is
    ``seabed depth − z_ES`` (vertical) plus white noise ``altitude_sigma`` [m]. Bottom lock
    needs ``min_range ≤ true altitude ≤ max_range`` [m] and is otherwise lost at random with
    probability ``lock_loss_prob`` per sample: a number in [0, 1], or a callable ``true altitude
    (N,) -> probability (N,)`` (altitude-dependent loss, e.g. rising towards ``max_range``;
    needs ``seabed``).
    """

    name: str = "dvl"
    scale_sigma: Any = (0.0, 0.0, 0.0)
    bias_sigma: Any = (0.0, 0.0, 0.0)
    misalignment_sigma: Any = (0.0, 0.0, 0.0)
    sigma: Any = (0.003, 0.003, 0.003)
    scale_tau: float | None = None
    bias_tau: float | None = None
    misalignment_tau: float | None = None
    seabed: Seabed = None
    altitude_sigma: float = 0.0
    min_range: float = 0.0
    max_range: float = math.inf
    lock_loss_prob: float | Callable[[Array], Array] = 0.0

    def _validate(self) -> None:
        self._vectors("scale_sigma", "bias_sigma", "misalignment_sigma", "sigma", nonneg=True)
        self._scalars("scale_tau", "bias_tau", "misalignment_tau", positive=True, optional=True)
        if not callable(self.seabed):
            self._scalars("seabed", optional=True)
        self._scalars("altitude_sigma", "min_range", nonneg=True)
        mr = float(self.max_range)
        if math.isnan(mr) or mr <= self.min_range:
            raise ValueError(
                f"{self._q('max_range')} must be > min_range = {self.min_range}, got {mr}"
            )
        self._set("max_range", mr)
        if callable(self.lock_loss_prob):
            if self.seabed is None:
                raise ValueError(
                    f"{self._q('lock_loss_prob')}: an altitude-dependent probability needs a seabed"
                )
            return
        p = _scalar(self.lock_loss_prob, self._q("lock_loss_prob"), nonneg=True)
        if p > 1:
            raise ValueError(f"{self._q('lock_loss_prob')} must be in [0, 1], got {p}")
        self._set("lock_loss_prob", p)


@dataclass(frozen=True, kw_only=True, eq=False)
class DvlWaterParams(DvlParams):
    """DVL water track: velocity of S relative to the water W, ``v_WS_S``, with the error model
    of :class:`DvlParams`. ``current_N``: the sea current ``v_EW_N`` [m/s] (3,), or a callable
    ``(t (N,), n_EB_E (N,3), z_EB (N,)) -> v_EW_N (N,3)`` evaluated at the vehicle B. The altitude
    (if ``seabed`` is given) is output but the range limits do not apply."""

    name: str = "dvl_water"
    current_N: Current = (0.0, 0.0, 0.0)

    def _validate(self) -> None:
        super()._validate()
        if not callable(self.current_N):
            self._vectors("current_N")


@dataclass(frozen=True, kw_only=True, eq=False)
class DepthParams(SensorParams):
    """Pressure depth of S: ``(1 + s) z_ES + b + w``; ``sigma`` white [m], ``bias_sigma``
    random-constant bias [m], ``bias`` known constant bias [m], ``scale_sigma``
    random-constant scale factor [1]."""

    name: str = "depth"
    sigma: float = 0.05
    bias_sigma: float = 0.0
    bias: float = 0.0
    scale_sigma: float = 0.0

    def _validate(self) -> None:
        self._scalars("sigma", "bias_sigma", "scale_sigma", nonneg=True)
        self._scalars("bias")


@dataclass(frozen=True, kw_only=True, eq=False)
class CompassParams(SensorParams):
    """Magnetic compass: yaw of ``R_NS`` + white σ ``sigma`` [rad] + Gauss–Markov
    (``gm_sigma`` [rad], ``gm_tau`` [s]) + random-constant bias (``bias_sigma`` [rad], e.g. a
    declination error); wrapped to (−π, π]."""

    name: str = "compass"
    sigma: float = 0.01
    gm_sigma: float = 0.0
    gm_tau: float = 600.0
    bias_sigma: float = 0.0

    def _validate(self) -> None:
        self._scalars("sigma", "bias_sigma", "gm_sigma", nonneg=True)
        self._scalars("gm_tau", positive=True)


@dataclass(frozen=True, kw_only=True, eq=False)
class ZuptParams(SensorParams):
    """Zero-velocity pseudo-measurement ``v_EB_E = 0`` with σ ``sigma`` (3,) [m/s], emitted at
    the candidate times where ``|v_EB_E| < speed_threshold`` [m/s] and (if not ``None``)
    ``|ω_EB_B| < rate_threshold`` [rad/s]."""

    name: str = "zupt"
    sigma: Any = (0.01, 0.01, 0.01)
    speed_threshold: float = 1e-3
    rate_threshold: float | None = 1e-3

    def _validate(self) -> None:
        self._vectors("sigma", nonneg=True)
        self._scalars("speed_threshold", positive=True)
        self._scalars("rate_threshold", positive=True, optional=True)


@dataclass(frozen=True, kw_only=True, eq=False)
class GnssHeadingParams(SensorParams):
    """Multi-antenna GNSS heading of the baseline (S x-axis) in N, ``baseline_length`` [m].

    White noise σ: ``sigma`` [rad], or ``sigma_angle_per_m`` [rad·m] giving
    ``σ = sigma_angle_per_m / baseline_length`` (give exactly one)."""

    name: str = "gnss_heading"
    baseline_length: float = 1.0
    sigma: float | None = None
    sigma_angle_per_m: float | None = None

    def _validate(self) -> None:
        self._scalars("baseline_length", positive=True)
        if (self.sigma is None) == (self.sigma_angle_per_m is None):
            raise ValueError(
                f"{type(self).__name__}: give exactly one of sigma and sigma_angle_per_m"
            )
        self._scalars("sigma", "sigma_angle_per_m", nonneg=True, optional=True)  # one is None

    @property
    def sigma_heading(self) -> float:
        """The white heading σ [rad]."""
        if self.sigma is not None:
            return float(self.sigma)
        return float(self.sigma_angle_per_m) / float(self.baseline_length)


@dataclass(frozen=True, kw_only=True, eq=False)
class UsblParams(SensorParams):
    """USBL fix of the vehicle transponder S from a surface ship.

    ``ship``: ``(lat, lon)`` [rad] of a stationary ship, or a callable ``t (N,) -> n_EShip_E
    (N,3)``; ``ship_depth`` depth of the ship's transducer below the ellipsoid [m]. σ grows with
    the slant range r: ``σ_h = √(sigma0_h² + (k_h·r)²)`` (north and east), ``σ_v = √(sigma0_v² +
    (k_v·r)²)`` (down) [m]; white NED noise with these σ, plus an optional Gauss–Markov
    (``gm_sigma_N`` (3,) [m], ``gm_tau`` [s]). Reported covariance: ``R_EN diag(σ²) R_NE`` times
    ``report_factor²``."""

    name: str = "usbl"
    ship: Any = (0.0, 0.0)
    ship_depth: float = 0.0
    sigma0_h: float = 0.1
    k_h: float = 0.002
    sigma0_v: float = 0.1
    k_v: float = 0.002
    gm_sigma_N: Any = (0.0, 0.0, 0.0)
    gm_tau: float = 60.0
    report_factor: float = 1.0

    def _validate(self) -> None:
        if not callable(self.ship):
            a = np.asarray(self.ship, dtype=float)
            if a.shape != (2,) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"{self._q('ship')} must be (lat, lon) [rad] or a callable, got {self.ship!r}"
                )
            self._set("ship", (float(a[0]), float(a[1])))
        self._scalars("ship_depth")
        self._scalars("sigma0_h", "k_h", "sigma0_v", "k_v", "report_factor", nonneg=True)
        self._vectors("gm_sigma_N", nonneg=True)
        self._scalars("gm_tau", positive=True)

    def ship_n_E(self, t: Array) -> Array:
        """n-vector of the ship (N, 3) at times ``t``."""
        if callable(self.ship):
            n = np.asarray(self.ship(t), dtype=float)
            n = np.broadcast_to(n, (t.size, 3))
            if not np.all(np.isfinite(n)):
                raise ValueError(f"{self._q('ship')}: the callable returned non-finite n-vectors")
            return nv.unit(n)
        return np.broadcast_to(nv.lat_lon2n_E(*self.ship), (t.size, 3))


@dataclass(frozen=True, kw_only=True, eq=False)
class RangeParams(SensorParams):
    """Two-way-travel-time range from the transducer S to a seabed transponder O at ``p_EO_E``.

    ``TWTT = (|p_O − p_S(t_tx)| + |p_O − p_S(t_rx)|)/c_true + turnaround`` and the measured range
    is ``c_assumed/2 · (TWTT − turnaround) + w``, w white with σ ``sigma`` [m]; ``c_true``,
    ``c_assumed`` sound speeds [m/s]; ``turnaround`` the transponder's reply delay [s];
    ``transponder_id`` its integer id."""

    name: str = "range"
    p_EO_E: Any = (0.0, 0.0, 0.0)
    transponder_id: int = 0
    c_true: float = 1500.0
    c_assumed: float = 1500.0
    turnaround: float = 0.0
    sigma: float = 0.1

    def _validate(self) -> None:
        self._vectors("p_EO_E")
        if not isinstance(self.transponder_id, int | np.integer) or isinstance(
            self.transponder_id, bool
        ):
            raise ValueError(
                f"{self._q('transponder_id')} must be an integer, got {self.transponder_id!r}"
            )
        self._scalars("c_true", "c_assumed", positive=True)
        self._scalars("turnaround", "sigma", nonneg=True)


# ---------------------------------------------------------------------------------------------
# truth access and kinematics

_SHAPES = {
    "t": (),
    "p_EB_E": (3,),
    "n_EB_E": (3,),
    "z_EB": (),
    "R_EB": (3, 3),
    "v_EB_E": (3,),
    "omega_EB_B": (3,),
}


def _truth(truth: Any, names: tuple[str, ...], who: str) -> dict[str, Array]:
    """The truth arrays ``names`` (plus ``t``), checked for shape, finiteness and time order."""
    out: dict[str, Array] = {}
    for nm in ("t", *names):
        if not hasattr(truth, nm):
            raise ValueError(f"{who}: truth has no attribute {nm!r} (needs {', '.join(names)})")
        a = np.asarray(getattr(truth, nm), dtype=float)
        out[nm] = a
    n = out["t"].shape[0] if out["t"].ndim == 1 else -1
    for nm, a in out.items():
        if a.shape != (n, *_SHAPES[nm]):
            raise ValueError(
                f"{who}: truth.{nm} has shape {a.shape}, expected {(n, *_SHAPES[nm])} "
                "(time first, N from truth.t)"
            )
        bad = ~np.isfinite(a.reshape(n, math.prod(_SHAPES[nm]))).all(axis=1)
        if bad.any():
            raise ValueError(f"{who}: truth.{nm} row {int(np.argmax(bad))} is not finite")
    d = np.diff(out["t"])
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        raise ValueError(
            f"{who}: truth.t must be strictly increasing; t[{i}] = {out['t'][i]} ≤ "
            f"t[{i - 1}] = {out['t'][i - 1]}"
        )
    return out


def _stamps(t_stamp: ArrayLike | None, t_true: Array, who: str) -> Array:
    if t_stamp is None:
        return t_true.copy()
    s = np.asarray(t_stamp, dtype=float)
    if s.shape != t_true.shape:
        raise ValueError(f"{who}: t_stamp has shape {s.shape}, truth.t has {t_true.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError(f"{who}: t_stamp row {int(np.argmax(~np.isfinite(s)))} is not finite")
    return s


def _mv(R: Array, v: Array) -> Array:
    """Per-sample matrix-vector product (N,3,3)·(N,3) → (N,3)."""
    return (R @ v[..., None])[..., 0]


def _sensor_position(tr: dict[str, Array], p_BS_B: Array) -> Array:
    """``p_ES_E = p_EB_E + R_EB p_BS_B`` (N,3)."""
    return tr["p_EB_E"] + tr["R_EB"] @ p_BS_B


def _sensor_velocity(tr: dict[str, Array], p_BS_B: Array) -> Array:
    """``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)`` (N,3)."""
    return tr["v_EB_E"] + _mv(tr["R_EB"], np.cross(tr["omega_EB_B"], p_BS_B))


def _R_NB(tr: dict[str, Array]) -> Array:
    """``R_NB = R_EN(n_EB_E)ᵀ R_EB`` (N,3,3)."""
    return np.swapaxes(nv.n_E2R_EN(tr["n_EB_E"]), -1, -2) @ tr["R_EB"]


def _cov_N_to_E(R_EN: Array, sigma_N: Array) -> Array:
    """``R_EN diag(σ²) R_NE`` (N,3,3) from σ (N,3) or (3,)."""
    s2 = np.broadcast_to(np.asarray(sigma_N, dtype=float) ** 2, (R_EN.shape[0], 3))
    return (R_EN * s2[:, None, :]) @ np.swapaxes(R_EN, -1, -2)


def wrap_angle(x: ArrayLike) -> Array:
    """Angle wrapped to (−π, π] [rad]."""
    x = np.asarray(x, dtype=float)
    return x - 2.0 * np.pi * np.ceil((x - np.pi) / (2.0 * np.pi))


# ---------------------------------------------------------------------------------------------
# error processes on (possibly empty) sample sets


def _white(sigma: Any, t: Array, rng: np.random.Generator, k: int) -> Array:
    """White noise (N, k) with per-sample σ ``sigma`` (scalar or (k,))."""
    if t.size == 0:
        return np.zeros((0, k))
    dt = np.ones(1) if t.size == 1 else None
    return WhiteNoise(sigma=np.broadcast_to(np.asarray(sigma, dtype=float), (k,))).sample(
        t, rng, k, dt
    )


def _gm(sigma: Any, tau: float, t: Array, rng: np.random.Generator, k: int) -> Array:
    """Stationary first-order Gauss–Markov (N, k) at ``t``; zeros (no draw) when σ = 0."""
    s = np.broadcast_to(np.asarray(sigma, dtype=float), (k,))
    if t.size == 0 or not np.any(s > 0):
        return np.zeros((t.size, k))
    return GaussMarkov(sigma=s.copy(), tau=tau).sample(t, rng, k)


def _constant(sigma: Any, rng: np.random.Generator, k: int) -> Array:
    """A random constant (k,) with σ ``sigma``."""
    return RandomConstant(sigma=np.broadcast_to(np.asarray(sigma, dtype=float), (k,)).copy()).draw(
        rng, k
    )[0]


# ---------------------------------------------------------------------------------------------
# assembling the output


def _output(
    p: SensorParams,
    kind: str,
    t_true: Array,
    t_stamp: Array,
    values: dict[str, Array],
    valid: NDArray[np.bool_],
    *,
    errors: dict[str, Array],
    constants: Mapping[str, Array] | None = None,
    sigma: Array | None = None,
    cov: Array | None = None,
    quality: int = 1,
) -> SensorOutput:
    """Apply outages and the ``invalid`` policy; per-sample arrays have N rows."""
    valid = valid & ~_in_intervals(t_true, p.outages)
    q = np.where(valid, quality, 0).astype(np.int64)
    if p.invalid == "drop":
        keep = valid
    else:
        keep = np.ones_like(valid)
        values = {
            k: (
                np.where(valid.reshape(-1, *[1] * (v.ndim - 1)), v, np.nan)
                if v.dtype.kind == "f"
                else v
            )
            for k, v in values.items()
        }
    te = {k: v[keep] for k, v in errors.items()}
    te.update({k: np.asarray(v) for k, v in (constants or {}).items()})
    return SensorOutput(
        name=p.name,
        kind=kind,
        t=t_stamp[keep],
        fields={k: v[keep] for k, v in values.items()},
        quality=q[keep],
        R_BS=p.R_BS.copy(),
        p_BS_B=p.p_BS_B.copy(),
        params=p.as_dict(),
        true_errors=te,
        t_true=t_true[keep],
        sigma=None if sigma is None else sigma[keep],
        cov=None if cov is None else cov[keep],
    )


def _rows(x: Any, n: int, k: int) -> Array:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, k)))


def _check(params: Any, cls: type, who: str) -> None:
    if not isinstance(params, cls):
        raise ValueError(f"{who}: params must be a {cls.__name__}, got {type(params).__name__}")


# ---------------------------------------------------------------------------------------------
# simulators


def simulate_gnss_position(
    truth: Any, params: GnssPositionParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """GNSS antenna position ``p_ES_E = p_EB_E + R_EB p_BS_B`` + NED errors (white + GM).

    Kind ``gnss_position``, field ``p_EB_E`` (the antenna position, ECEF) [m]; ``cov`` (N,3,3)
    in E of the white part (× ``report_factor²``). Sub-streams ``white``, ``gauss_markov``.
    """
    who = "simulate_gnss_position"
    _check(params, GnssPositionParams, who)
    tr = _truth(truth, ("p_EB_E", "R_EB"), who)
    t = tr["t"]
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    p_ES_E = _sensor_position(tr, params.p_BS_B)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(p_ES_E)
    R_EN = nv.n_E2R_EN(n_ES_E)
    e_w = _white(params.sigma_N, t, rf("white"), 3)
    e_gm = _gm(params.gm_sigma_N, params.gm_tau, t, rf("gauss_markov"), 3)
    err_E = _mv(R_EN, e_w + e_gm)
    cov = _cov_N_to_E(R_EN, params.sigma_N * params.report_factor)
    return _output(
        params,
        "gnss_position",
        t,
        ts,
        {"p_EB_E": p_ES_E + err_E},
        np.ones(t.size, bool),
        errors={"p_EB_E": err_E, "white_N": e_w, "gauss_markov_N": e_gm},
        cov=cov,
        quality=int(params.quality),
    )


def simulate_gnss_velocity(
    truth: Any, params: GnssVelocityParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """GNSS antenna velocity ``v_ES_E = v_EB_E + R_EB (ω_EB_B × p_BS_B)`` + white NED noise.

    Kind ``gnss_velocity``, field ``v_EB_E`` (the antenna's velocity, in E) [m/s]; ``cov``
    (N,3,3) in E. Sub-stream ``white``.
    """
    who = "simulate_gnss_velocity"
    _check(params, GnssVelocityParams, who)
    tr = _truth(truth, ("p_EB_E", "R_EB", "v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    v_ES_E = _sensor_velocity(tr, params.p_BS_B)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(_sensor_position(tr, params.p_BS_B))
    R_EN = nv.n_E2R_EN(n_ES_E)
    e_w = _white(params.sigma_N, t, rf("white"), 3)
    err_E = _mv(R_EN, e_w)
    cov = _cov_N_to_E(R_EN, params.sigma_N * params.report_factor)
    return _output(
        params,
        "gnss_velocity",
        t,
        ts,
        {"v_EB_E": v_ES_E + err_E},
        np.ones(t.size, bool),
        errors={"v_EB_E": err_E, "white_N": e_w},
        cov=cov,
    )


def _dvl_common(
    truth: Any,
    params: DvlParams,
    rng: int | RngFactory,
    t_stamp: ArrayLike | None,
    who: str,
    water: bool,
) -> SensorOutput:
    tr = _truth(truth, ("p_EB_E", "n_EB_E", "z_EB", "R_EB", "v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    n = t.size
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    R_SB = params.R_BS.T
    v_ES_E = _sensor_velocity(tr, params.p_BS_B)
    if water:
        cur = params.current_N
        if callable(cur):
            v_EW_N = np.asarray(cur(t, tr["n_EB_E"], tr["z_EB"]), dtype=float)
            try:
                v_EW_N = _rows(v_EW_N, n, 3)
            except ValueError:
                raise ValueError(
                    f"{who}: current_N returned shape {v_EW_N.shape}, expected ({n}, 3) or (3,)"
                ) from None
        else:
            v_EW_N = _rows(cur, n, 3)
        v_rel_E = v_ES_E - _mv(nv.n_E2R_EN(tr["n_EB_E"]), v_EW_N)  # v_WS_E
    else:
        v_rel_E = v_ES_E
    R_SE = R_SB @ np.swapaxes(tr["R_EB"], -1, -2)
    v_true_S = _mv(R_SE, v_rel_E)
    constants: dict[str, Array] = {}
    errors: dict[str, Array] = {}
    sbm = []  # scale factor, bias, misalignment: (3,) constants or (N, 3) Gauss–Markov series
    for key, sig, tau in (("scale_factor", params.scale_sigma, params.scale_tau),
                          ("bias", params.bias_sigma, params.bias_tau),
                          ("misalignment", params.misalignment_sigma, params.misalignment_tau)):
        if tau is None:
            sbm.append(_constant(sig, rf(key), 3))
            constants[key] = sbm[-1]
        else:
            sbm.append(_gm(sig, tau, t, rf(key), 3))
            errors[key] = sbm[-1]
    s, b, theta = sbm
    w = _white(params.sigma, t, rf("white"), 3)
    if s.ndim == 1 and theta.ndim == 1:  # constants: one matrix (bit-identical to before)
        v_meas = v_true_S @ ((np.eye(3) + np.diag(s)) @ rotvec2R(theta)).T + b + w
    else:
        R_mis = rotvec2R(theta)
        v_mis = v_true_S @ R_mis.T if theta.ndim == 1 else np.einsum("nij,nj->ni", R_mis, v_true_S)
        v_meas = (1.0 + s) * v_mis + b + w
    values = {"v_S": v_meas}
    errors |= {"v_S": v_meas - v_true_S, "white": w}
    valid = np.ones(n, dtype=bool)
    p_loss: Any = params.lock_loss_prob
    if params.seabed is not None:
        p_ES_E = _sensor_position(tr, params.p_BS_B)
        n_ES_E, z_ES = nv.p_EB_E2n_EB_E(p_ES_E)
        if callable(params.seabed):
            zb = np.asarray(params.seabed(n_ES_E), dtype=float)
            if zb.shape not in ((n,), ()):
                raise ValueError(f"{who}: seabed returned shape {zb.shape}, expected ({n},)")
            zb = np.broadcast_to(zb, (n,))
        else:
            zb = np.full(n, params.seabed)
        alt_true = zb - np.asarray(z_ES).reshape(n)
        e_alt = _white(params.altitude_sigma, t, rf("altitude_white"), 1)[:, 0]
        values["altitude"] = alt_true + e_alt
        errors["altitude"] = e_alt
        if not water:
            valid &= (alt_true >= params.min_range) & (alt_true <= params.max_range)
        if callable(p_loss):
            p_loss = np.broadcast_to(np.asarray(p_loss(alt_true), dtype=float), (n,))
            if not np.all((p_loss >= 0) & (p_loss <= 1)):
                raise ValueError(f"{who}: lock_loss_prob(altitude) must return values in [0, 1]")
    if np.any(np.asarray(p_loss) > 0) and n:
        valid &= rf("lock_loss").random(n) >= p_loss
    return _output(
        params,
        "dvl_water" if water else "dvl",
        t,
        ts,
        values,
        valid,
        errors=errors,
        constants=constants,
        sigma=_rows(params.sigma, n, 3),
    )


def simulate_dvl(
    truth: Any, params: DvlParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """DVL bottom track ``v_ES_S = R_SB (v_EB_B + ω_EB_B × p_BS_B)`` with scale factor, bias,
    misalignment and white noise; altitude and bottom-lock dropouts (see :class:`DvlParams`).

    Kind ``dvl``, fields ``v_S`` [m/s] and (with ``seabed``) ``altitude`` [m]; ``sigma`` (N,3).
    Sub-streams ``scale_factor``, ``bias``, ``misalignment``, ``white``, ``altitude_white``,
    ``lock_loss``. ``true_errors``: ``v_S``, ``white``, ``altitude`` (N,…) and the constants
    ``scale_factor``, ``bias``, ``misalignment`` (3,).
    """
    _check(params, DvlParams, "simulate_dvl")
    if isinstance(params, DvlWaterParams):
        raise ValueError("simulate_dvl: got DvlWaterParams; use simulate_dvl_water")
    return _dvl_common(truth, params, rng, t_stamp, "simulate_dvl", water=False)


def simulate_dvl_water(
    truth: Any, params: DvlWaterParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """DVL water track ``v_WS_S = R_SB R_BE (v_ES_E − R_EN v_EW_N)`` with the DVL error model.

    Kind ``dvl_water``, field ``v_S`` (= v_WS_S) [m/s] (+ ``altitude``); ``sigma`` (N,3).
    """
    _check(params, DvlWaterParams, "simulate_dvl_water")
    return _dvl_common(truth, params, rng, t_stamp, "simulate_dvl_water", water=True)


def simulate_depth(
    truth: Any, params: DepthParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Pressure depth of S, ``(1 + s) z_ES + bias + b + w``; ``z_ES`` is the exact n-vector depth
    of ``p_ES_E`` (≈ ``z_EB + [R_NB p_BS_B]_down``).

    Kind ``depth``, field ``depth`` [m]; ``sigma`` (N,1). Sub-streams ``white``, ``bias``,
    ``scale_factor``.
    """
    who = "simulate_depth"
    _check(params, DepthParams, who)
    tr = _truth(truth, ("p_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    _, z_ES = nv.p_EB_E2n_EB_E(_sensor_position(tr, params.p_BS_B))
    z_ES = np.asarray(z_ES, dtype=float).reshape(n)
    w = _white(params.sigma, t, rf("white"), 1)[:, 0]
    b = float(_constant(params.bias_sigma, rf("bias"), 1)[0])
    s = float(_constant(params.scale_sigma, rf("scale_factor"), 1)[0])
    d = (1.0 + s) * z_ES + params.bias + b + w
    return _output(
        params,
        "depth",
        t,
        ts,
        {"depth": d},
        np.ones(n, bool),
        errors={"depth": d - z_ES, "white": w},
        constants={"bias": np.array(params.bias + b), "scale_factor": np.array(s)},
        sigma=np.full((n, 1), params.sigma),
    )


def simulate_compass(
    truth: Any, params: CompassParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Magnetic heading: yaw of ``R_NS = R_NB R_BS`` + white + Gauss–Markov, wrapped (−π, π].

    Kind ``compass``, field ``heading`` [rad]; ``sigma`` (N,1) (white part). Sub-streams
    ``white``, ``gauss_markov``, ``bias``. N is the north-east-down frame at B.
    """
    who = "simulate_compass"
    _check(params, CompassParams, who)
    tr = _truth(truth, ("n_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    yaw = R2zyx(_R_NB(tr) @ params.R_BS)[0]
    w = _white(params.sigma, t, rf("white"), 1)[:, 0]
    g = _gm(params.gm_sigma, params.gm_tau, t, rf("gauss_markov"), 1)[:, 0]
    b = float(_constant(params.bias_sigma, rf("bias"), 1)[0])
    h = wrap_angle(yaw + b + w + g)
    return _output(
        params,
        "compass",
        t,
        ts,
        {"heading": h},
        np.ones(n, bool),
        errors={"heading": wrap_angle(h - yaw), "white": w, "gauss_markov": g},
        constants={"bias": np.array(b)},
        sigma=np.full((n, 1), params.sigma),
    )


def simulate_zupt(
    truth: Any,
    params: ZuptParams,
    rng: int | RngFactory | None = None,
    t_stamp: ArrayLike | None = None,
) -> SensorOutput:
    """Zero-velocity pseudo-measurements ``v_EB_E = 0`` at the standstill candidate times.

    A candidate time is emitted when ``|v_EB_E| < speed_threshold`` and (unless ``None``)
    ``|ω_EB_B| < rate_threshold``; other candidates give no row. Kind ``zupt``, field
    ``v_EB_E`` (zeros) [m/s]; ``sigma`` (N,3). ``true_errors["v_EB_E"]`` = −true velocity. No
    random numbers (``rng`` unused).
    """
    who = "simulate_zupt"
    _check(params, ZuptParams, who)
    tr = _truth(truth, ("v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    ts = _stamps(t_stamp, t, who)
    still = np.linalg.norm(tr["v_EB_E"], axis=-1) < params.speed_threshold
    if params.rate_threshold is not None:
        still &= np.linalg.norm(tr["omega_EB_B"], axis=-1) < params.rate_threshold
    # candidates that are not standstill are never output, whatever the invalid policy
    m = int(still.sum())
    return _output(
        params,
        "zupt",
        t[still],
        ts[still],
        {"v_EB_E": np.zeros((m, 3))},
        np.ones(m, bool),
        errors={"v_EB_E": -tr["v_EB_E"][still]},
        sigma=_rows(params.sigma, m, 3),
    )


def simulate_gnss_heading(
    truth: Any, params: GnssHeadingParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Heading of the antenna baseline (S x-axis) in N: ``atan2(x_N[1], x_N[0])`` with
    ``x_N = R_NB R_BS e_x`` (= yaw of ``R_NS``), + white noise, wrapped to (−π, π].

    Kind ``gnss_heading``, fields ``heading`` [rad], ``baseline_length`` [m]; ``sigma`` (N,1).
    Sub-stream ``white``.
    """
    who = "simulate_gnss_heading"
    _check(params, GnssHeadingParams, who)
    tr = _truth(truth, ("n_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    x_N = (_R_NB(tr) @ params.R_BS)[:, :, 0]
    hd = np.arctan2(x_N[:, 1], x_N[:, 0])
    sig = params.sigma_heading
    w = _white(sig, t, rf("white"), 1)[:, 0]
    h = wrap_angle(hd + w)
    return _output(
        params,
        "gnss_heading",
        t,
        ts,
        {"heading": h, "baseline_length": np.full(n, params.baseline_length)},
        np.ones(n, bool),
        errors={"heading": wrap_angle(h - hd), "white": w},
        sigma=np.full((n, 1), sig),
    )


def simulate_usbl(
    truth: Any, params: UsblParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """USBL position of the transponder S, ``p_ES_E`` + NED errors with slant-range-dependent σ.

    Kind ``usbl``, field ``p_EB_E`` (the transponder position, ECEF) [m]; ``cov`` (N,3,3) in E
    (white part, × ``report_factor²``). ``true_errors`` also holds ``slant_range`` (N,) [m].
    Sub-streams ``white``, ``gauss_markov``.
    """
    who = "simulate_usbl"
    _check(params, UsblParams, who)
    tr = _truth(truth, ("p_EB_E", "R_EB"), who)
    t = tr["t"]
    n = t.size
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    p_ES_E = _sensor_position(tr, params.p_BS_B)
    p_EShip_E = nv.n_EB_E2p_EB_E(params.ship_n_E(t), params.ship_depth)
    r = np.linalg.norm(p_ES_E - p_EShip_E, axis=-1)
    s_h = np.hypot(params.sigma0_h, params.k_h * r)
    s_v = np.hypot(params.sigma0_v, params.k_v * r)
    sig_N = np.stack([s_h, s_h, s_v], axis=-1)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(p_ES_E)
    R_EN = nv.n_E2R_EN(n_ES_E)
    e_w = sig_N * _white(1.0, t, rf("white"), 3)
    e_gm = _gm(params.gm_sigma_N, params.gm_tau, t, rf("gauss_markov"), 3)
    err_E = _mv(R_EN, e_w + e_gm)
    return _output(
        params,
        "usbl",
        t,
        ts,
        {"p_EB_E": p_ES_E + err_E},
        np.ones(n, bool),
        errors={"p_EB_E": err_E, "white_N": e_w, "gauss_markov_N": e_gm, "slant_range": r},
        cov=_cov_N_to_E(R_EN, sig_N * params.report_factor),
    )


def two_way_travel_time(
    p_ES_E: Array, v_ES_E: Array, p_EO_E: Array, c: float, turnaround: float = 0.0
) -> Array:
    """Two-way travel time (N,) [s] of a ping sent from S at ``p_ES_E`` (N,3) to O and back.

    Out: ``d1 = |p_O − p_S|``. Back: S moves with constant ``v_ES_E`` (N,3) over the travel time,
    so the return time τ solves ``|q + v τ| = c τ`` with ``q = p_S + v (d1/c + turnaround) − p_O``:
    ``(c² − v²) τ² − 2 (q·v) τ − |q|² = 0``, whose positive root (for |v| < c) is taken in the
    cancellation-free form. Returns ``d1/c + turnaround + τ``.
    """
    d1 = np.linalg.norm(p_EO_E - p_ES_E, axis=-1)
    t_out = d1 / c + turnaround
    q = p_ES_E + v_ES_E * t_out[:, None] - p_EO_E
    qv = np.einsum("ni,ni->n", q, v_ES_E)
    qq = np.einsum("ni,ni->n", q, q)
    a = c * c - np.einsum("ni,ni->n", v_ES_E, v_ES_E)
    if np.any(a <= 0):
        raise ValueError("two_way_travel_time: the transducer moves faster than sound")
    root = np.sqrt(qv * qv + a * qq)
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(qv >= 0, (qv + root) / a, qq / (root - qv))
    tau = np.where(qq == 0, 0.0, tau)
    return t_out + tau


def simulate_range(
    truth: Any, params: RangeParams, rng: int | RngFactory, t_stamp: ArrayLike | None = None
) -> SensorOutput:
    """Acoustic two-way-travel-time range from S (pinging at ``truth.t``) to transponder O.

    ``range = c_assumed/2 · (TWTT − turnaround) + w`` (see :func:`two_way_travel_time`; the
    receive position uses the velocity ``v_ES_E`` at the transmit time). Kind ``range``, fields
    ``range`` [m], ``transponder_id`` (int), ``p_EO_E`` [m]; ``sigma`` (N,1).
    ``true_errors["range"]`` = measured − ``|p_EO_E − p_ES_E(t_tx)|``; ``true_errors["twtt"]``
    the true travel time [s]. Sub-stream ``white``.
    """
    who = "simulate_range"
    _check(params, RangeParams, who)
    tr = _truth(truth, ("p_EB_E", "R_EB", "v_EB_E", "omega_EB_B"), who)
    t = tr["t"]
    n = t.size
    ts = _stamps(t_stamp, t, who)
    rf = _factory(rng, params.name)
    p_ES_E = _sensor_position(tr, params.p_BS_B)
    v_ES_E = _sensor_velocity(tr, params.p_BS_B)
    twtt = two_way_travel_time(p_ES_E, v_ES_E, params.p_EO_E, params.c_true, params.turnaround)
    w = _white(params.sigma, t, rf("white"), 1)[:, 0]
    rng_m = 0.5 * params.c_assumed * (twtt - params.turnaround) + w
    geo = np.linalg.norm(params.p_EO_E - p_ES_E, axis=-1)
    return _output(
        params,
        "range",
        t,
        ts,
        {
            "range": rng_m,
            "transponder_id": np.full(n, int(params.transponder_id)),
            "p_EO_E": _rows(params.p_EO_E, n, 3),
        },
        np.ones(n, bool),
        errors={"range": rng_m - geo, "white": w, "twtt": twtt},
        sigma=np.full((n, 1), params.sigma),
    )


# ---------------------------------------------------------------------------------------------
# dispatch

_SIMULATORS: dict[type, Callable[..., SensorOutput]] = {
    GnssPositionParams: simulate_gnss_position,
    GnssVelocityParams: simulate_gnss_velocity,
    DvlWaterParams: simulate_dvl_water,
    DvlParams: simulate_dvl,
    DepthParams: simulate_depth,
    CompassParams: simulate_compass,
    ZuptParams: simulate_zupt,
    GnssHeadingParams: simulate_gnss_heading,
    UsblParams: simulate_usbl,
    RangeParams: simulate_range,
}


def simulate(
    params: SensorParams,
    trajectory: Any,
    times: Any,
    master_seed: int,
    t_start: float,
    t_end: float,
) -> SensorOutput:
    """Sample ``times`` (a ``MeasurementTimes``) in ``[t_start, t_end]`` with the jitter stream
    ``sensor_rng(master_seed, params.name, "timing")``, evaluate ``trajectory.truth(t_true)`` and
    run the simulator of ``params``' type with the master seed."""
    sim = next((_SIMULATORS[c] for c in type(params).__mro__ if c in _SIMULATORS), None)
    if sim is None:
        raise ValueError(f"simulate: no simulator for {type(params).__name__}")
    t_true, t_stamp = times.times(t_start, t_end, sensor_rng(master_seed, params.name, "timing"))
    return sim(trajectory.truth(t_true), params, master_seed, t_stamp)
