"""IMU sensor model: datasheet specification (pydantic), presets, and the increment simulator.

Model, per triad (gyro: ω, accel: f; sensor frame S), applied in increment form over each
interval ``(t − dt, t]``::

    Δθ_meas = Q[ (I + S_g + M_g) Δθ_true + ∫ b_g dt + w_g ]      (same for Δv with S_a, M_a, b_a)

``S`` = diag(scale-factor errors) and ``M`` the off-diagonal misalignment/non-orthogonality
matrix (random constants), ``b(t)`` = turn-on bias (random constant) + bias instability
(first-order Gauss–Markov σ, τ) + bias random walk, integrated exactly over the interval;
``w`` the white noise increment (σ ``q·√Δt``), ``Q`` quantization with residual carry-over.
Rates (``ImuOutput.omega_IS_S``, ``.f_IS_S``) are the increments divided by ``dt``; their white
noise has σ ``q/√Δt``.

Specifications are written in datasheet units (numbers in each field's default unit, or strings
such as ``"0.3 deg/sqrt(h)"``/``"40 ug/sqrt(Hz)"``), converted only through ``navlab.units``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from navlab import units
from navlab.sim.errors import (
    GaussMarkov,
    RandomConstant,
    RandomWalk,
    WhiteNoise,
    check_times,
    misalignment_matrix,
    quantize_increments,
)

Array = NDArray[np.float64]

__all__ = [
    "PRESETS",
    "AccelSpec",
    "GyroSpec",
    "ImuErrorsTruth",
    "ImuOutput",
    "ImuSpec",
    "TriadErrorsSI",
    "imu_preset",
    "simulate_imu",
]

# field kind -> (default unit, allowed units in canonical spelling)
_UNITS: dict[str, tuple[str, tuple[str, ...]]] = {
    "gyro_white": (
        "deg/sqrt(h)",
        ("deg/sqrt(h)", "rad/sqrt(s)", "deg/s/sqrt(Hz)", "deg/h/sqrt(Hz)", "rad/s/sqrt(Hz)"),
    ),
    "gyro_bias": ("deg/h", ("deg/h", "deg/s", "rad/s", "mrad/s")),
    "gyro_rrw": (
        "deg/h/sqrt(h)",
        ("deg/h/sqrt(h)", "rad/s/sqrt(s)", "deg/s/sqrt(s)", "deg/s^2/sqrt(Hz)"),
    ),
    "gyro_quant": ("rad", ("rad", "mrad", "arcsec", "arcmin", "deg")),
    "accel_white": (
        "m/s/sqrt(h)",
        ("m/s/sqrt(h)", "m/s/sqrt(s)", "m/s^2/sqrt(Hz)", "ug/sqrt(Hz)", "mg/sqrt(Hz)"),
    ),
    "accel_bias": ("ug", ("ug", "mg", "g", "m/s^2")),
    "accel_rrw": (
        "ug/sqrt(h)",
        (
            "ug/sqrt(h)",
            "ug/sqrt(s)",
            "ug/sqrt(Hz)*sqrt(s)",
            "m/s^2/sqrt(s)",
            "m/s/h/sqrt(h)",
            "m/s^3/sqrt(Hz)",
        ),
    ),
    "accel_quant": ("m/s", ("m/s", "mm/s", "cm/s")),
    "ratio": ("ppm", ("ppm", "%", "1")),
    "angle": ("arcsec", ("arcsec", "arcmin", "deg", "rad", "mrad")),
    "time": ("s", ("s", "ms", "min", "h")),
}


def _parse_quantity(value: object, kind: str, key: str) -> float:
    """A number (in the default unit of ``kind``) or ``"<number> <unit>"`` → default unit."""
    default, allowed = _UNITS[kind]
    if isinstance(value, bool):
        raise ValueError(f"{key}: expected a number or '<number> <unit>', got {value!r}")
    if isinstance(value, int | float):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"{key}: expected a number or '<number> <unit>', got {value!r}")
    parts = value.strip().split(None, 1)
    try:
        number = float(parts[0])
    except (ValueError, IndexError):
        raise ValueError(f"{key}: cannot read a number from {value!r}") from None
    if len(parts) == 1:
        return number
    unit = units.normalize_unit(parts[1])
    if unit not in allowed:
        raise ValueError(
            f"{key}: unit {parts[1]!r} is not a {kind.replace('_', ' ')} unit; "
            f"use one of {', '.join(allowed)} (default {default})"
        )
    return float(units.from_si(units.to_si(number, unit), default))


@dataclass(frozen=True)
class TriadErrorsSI:
    """Error parameters of one sensor triad in SI (rad or m/s based), per axis.

    ``white`` root-PSD [unit/√s]; ``bias`` turn-on σ, ``bias_instability`` GM σ [unit/s for a
    gyro: rad/s; m/s² for an accel]; ``bias_tau`` [s]; ``bias_random_walk`` root-PSD
    [rad/s/√s or m/s²/√s]; ``scale_factor`` σ [1]; ``misalignment`` σ [rad] of each of the six
    off-diagonal angles; ``quantization`` increment step [rad or m/s].
    """

    white: float
    bias: float
    bias_instability: float
    bias_tau: float
    bias_random_walk: float
    scale_factor: float
    misalignment: float
    quantization: float


class _TriadSpec(BaseModel):
    """Common fields; the subclasses define the units (``_KINDS``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)
    _KINDS: ClassVar[dict[str, str]] = {}
    _SENSOR: ClassVar[str] = ""

    @field_validator("*", mode="before")
    @classmethod
    def _convert(cls, value: object, info: ValidationInfo) -> float:
        key = f"{cls._SENSOR}.{info.field_name}"
        v = _parse_quantity(value, cls._KINDS[info.field_name], key)
        if not np.isfinite(v):
            raise ValueError(f"{key} must be finite, got {value!r}")
        if info.field_name == "bias_tau":
            if v <= 0:
                raise ValueError(f"{key} (Gauss–Markov time constant) must be > 0, got {value!r}")
        elif v < 0:
            raise ValueError(f"{key} must be ≥ 0 (a standard deviation or step), got {value!r}")
        return v

    def to_si(self) -> TriadErrorsSI:
        """The parameters in SI (through ``navlab.units``)."""
        d = {n: units.to_si(getattr(self, n), _UNITS[k][0]) for n, k in self._KINDS.items()}
        return TriadErrorsSI(**d)


class GyroSpec(_TriadSpec):
    """Gyro triad errors (1σ per axis) in datasheet units; strings with units are accepted."""

    _SENSOR: ClassVar[str] = "gyro"
    _KINDS: ClassVar[dict[str, str]] = {
        "white": "gyro_white",
        "bias": "gyro_bias",
        "bias_instability": "gyro_bias",
        "bias_tau": "time",
        "bias_random_walk": "gyro_rrw",
        "scale_factor": "ratio",
        "misalignment": "angle",
        "quantization": "gyro_quant",
    }
    white: float = Field(0.0, description="angle random walk (white rate noise) [°/√h]")
    bias: float = Field(0.0, description="turn-on bias σ (random constant) [°/h]")
    bias_instability: float = Field(0.0, description="Gauss–Markov bias σ [°/h]")
    bias_tau: float = Field(3600.0, description="Gauss–Markov correlation time [s]")
    bias_random_walk: float = Field(0.0, description="rate random walk [°/h/√h]")
    scale_factor: float = Field(0.0, description="scale-factor error σ [ppm]")
    misalignment: float = Field(0.0, description="σ of each off-diagonal angle [arcsec]")
    quantization: float = Field(0.0, description="angle increment step [rad]")


class AccelSpec(_TriadSpec):
    """Accelerometer triad errors (1σ per axis) in datasheet units; strings with units accepted."""

    _SENSOR: ClassVar[str] = "accel"
    _KINDS: ClassVar[dict[str, str]] = {
        "white": "accel_white",
        "bias": "accel_bias",
        "bias_instability": "accel_bias",
        "bias_tau": "time",
        "bias_random_walk": "accel_rrw",
        "scale_factor": "ratio",
        "misalignment": "angle",
        "quantization": "accel_quant",
    }
    white: float = Field(0.0, description="velocity random walk (white noise) [m/s/√h]")
    bias: float = Field(0.0, description="turn-on bias σ (random constant) [µg]")
    bias_instability: float = Field(0.0, description="Gauss–Markov bias σ [µg]")
    bias_tau: float = Field(3600.0, description="Gauss–Markov correlation time [s]")
    bias_random_walk: float = Field(0.0, description="bias random walk [µg/√h]")
    scale_factor: float = Field(0.0, description="scale-factor error σ [ppm]")
    misalignment: float = Field(0.0, description="σ of each off-diagonal angle [arcsec]")
    quantization: float = Field(0.0, description="velocity increment step [m/s]")


class ImuSpec(BaseModel):
    """IMU error specification: a gyro and an accelerometer triad (datasheet units)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = "custom"
    gyro: GyroSpec = Field(default_factory=GyroSpec)
    accel: AccelSpec = Field(default_factory=AccelSpec)

    @classmethod
    def preset(cls, name: str) -> ImuSpec:
        """One of :data:`PRESETS` (``navigation``, ``tactical``, ``consumer``, ``perfect``)."""
        return imu_preset(name)


#: Preset specifications; figures and their basis in ``docs/sensor_errors.md``.
PRESETS: dict[str, dict] = {
    "perfect": {},
    "navigation": {  # ≈ 1 nmi/h, RLG/FOG; biases from Gade's thesis (Paper V, Table 1)
        "gyro": dict(
            white=0.002,
            bias=0.005,
            bias_instability=0.002,
            bias_tau=3600.0,
            bias_random_walk=0.0,
            scale_factor=5.0,
            misalignment=5.0,
            quantization=0.0,
        ),
        "accel": dict(
            white=0.0025,
            bias=30.0,
            bias_instability=10.0,
            bias_tau=3600.0,
            bias_random_walk=0.0,
            scale_factor=100.0,
            misalignment=10.0,
            quantization=0.0,
        ),
    },
    "tactical": {  # ≈ 10 nmi/h class, 1 °/h and 1 mg (thesis Table 1, > 10 nmi/h row)
        "gyro": dict(
            white=0.1,
            bias=1.0,
            bias_instability=0.3,
            bias_tau=600.0,
            bias_random_walk=0.0,
            scale_factor=150.0,
            misalignment=100.0,
            quantization=1e-6,
        ),
        "accel": dict(
            white=0.03,
            bias=1000.0,
            bias_instability=100.0,
            bias_tau=600.0,
            bias_random_walk=0.0,
            scale_factor=300.0,
            misalignment=100.0,
            quantization=1e-5,
        ),
    },
    "consumer": {  # MEMS
        "gyro": dict(
            white=0.3,
            bias=30.0,
            bias_instability=10.0,
            bias_tau=300.0,
            bias_random_walk=1.0,
            scale_factor=5000.0,
            misalignment=360.0,
            quantization=6.6e-7,
        ),
        "accel": dict(
            white=0.05,
            bias=5000.0,
            bias_instability=100.0,
            bias_tau=300.0,
            bias_random_walk=10.0,
            scale_factor=1000.0,
            misalignment=360.0,
            quantization=6e-6,
        ),
    },
}


def imu_preset(name: str) -> ImuSpec:
    """The preset ``name`` as a validated :class:`ImuSpec`."""
    if name not in PRESETS:
        raise ValueError(f"unknown IMU preset {name!r}; presets: {', '.join(PRESETS)}")
    return ImuSpec(name=name, **PRESETS[name])


# ---------------------------------------------------------------------------------------------
# simulation


@dataclass(frozen=True)
class ImuErrorsTruth:
    """The true IMU errors of one simulated run (SI; sensor frame S).

    ``gyro_bias`` (N, 3) [rad/s] and ``accel_bias`` (N, 3) [m/s²]: the total bias at each sample
    time ``t`` (turn-on + Gauss–Markov + random walk); ``*_scale_factor`` (3,) the errors s;
    ``*_misalignment`` (3, 3) the matrices M; ``details`` (with ``keep_details``) the
    components: ``{g|a}_bias_turn_on`` (3,), ``{g|a}_bias_gm``, ``{g|a}_bias_rw`` (N, 3) at t,
    ``{g|a}_bias_integral`` (N, 3) ∫b over each interval, ``{g|a}_white`` (N, 3) increments,
    ``{g|a}_quantization`` (N, 3) quantization error of the increments.
    """

    gyro_bias: Array
    accel_bias: Array
    gyro_scale_factor: Array
    accel_scale_factor: Array
    gyro_misalignment: Array
    accel_misalignment: Array
    details: dict[str, Array] | None = None

    @property
    def gyro_matrix(self) -> Array:
        """``I + S_g + M_g``: measured ω = this @ true ω (+ bias, noise)."""
        return np.eye(3) + np.diag(self.gyro_scale_factor) + self.gyro_misalignment

    @property
    def accel_matrix(self) -> Array:
        """``I + S_a + M_a``: measured f = this @ true f (+ bias, noise)."""
        return np.eye(3) + np.diag(self.accel_scale_factor) + self.accel_misalignment


@dataclass(frozen=True)
class ImuOutput:
    """Measured IMU stream: increments ``dtheta`` [rad] and ``dv`` [m/s] over ``(t − dt, t]``."""

    t: Array
    dt: Array
    dtheta: Array
    dv: Array
    truth: ImuErrorsTruth

    @property
    def omega_IS_S(self) -> Array:
        """Measured angular rate (interval average) [rad/s], (N, 3)."""
        return self.dtheta / self.dt[:, None]

    @property
    def f_IS_S(self) -> Array:
        """Measured specific force (interval average) [m/s²], (N, 3)."""
        return self.dv / self.dt[:, None]


#: Order in which child streams are spawned from the caller's generator (never reorder: adding
#: a process appends to the end so the existing streams keep their numbers).
_STREAMS = (
    "bias_turn_on",
    "bias_gm",
    "bias_rw",
    "white",
    "scale_factor",
    "misalignment",
    "quantization",
)


def _check_increments(x: ArrayLike, name: str, n: int) -> Array:
    x = np.ascontiguousarray(x, dtype=float)
    if x.shape != (n, 3):
        raise ValueError(f"{name} must have shape (N, 3) = ({n}, 3), got {x.shape}")
    bad = ~np.all(np.isfinite(x), axis=1)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: row {i} is not finite: {x[i]}")
    return x


@numba.njit(cache=True)
def _affine(x, A, c):  # pragma: no cover - compiled
    """``x @ A.T + c`` for x, c (N, 3): one pass, no BLAS threads (3×3 is too small for BLAS)."""
    n = x.shape[0]
    y = np.empty((n, 3))
    for i in range(n):
        for r in range(3):
            y[i, r] = A[r, 0] * x[i, 0] + A[r, 1] * x[i, 1] + A[r, 2] * x[i, 2] + c[i, r]
    return y


def _simulate_triad(
    p: TriadErrorsSI,
    t: Array,
    dt: Array,
    x_true: Array,
    rngs: dict[str, np.random.Generator],
    prefix: str,
    details: dict[str, Array] | None,
) -> tuple[Array, Array, Array, Array]:
    """Measured increments, bias at t, scale factors (3,), misalignment matrix (3, 3)."""
    n = t.size
    b_const = RandomConstant(p.bias).draw(rngs["bias_turn_on"], 3)[0]
    bias = np.broadcast_to(b_const, (n, 3)).copy()
    integral = b_const[None, :] * dt[:, None]
    comps: dict[str, Array] = {}
    if p.bias_instability > 0:
        gm_v, gm_i = GaussMarkov(p.bias_instability, p.bias_tau).sample_integrated(
            t, dt, rngs["bias_gm"], 3
        )
        bias += gm_v
        integral += gm_i
        comps["bias_gm"] = gm_v
    if p.bias_random_walk > 0:
        rw_v, rw_i = RandomWalk(p.bias_random_walk).sample_integrated(t, dt, rngs["bias_rw"], 3)
        bias += rw_v
        integral += rw_i
        comps["bias_rw"] = rw_v
    s = RandomConstant(p.scale_factor).draw(rngs["scale_factor"], 3)[0]
    M = misalignment_matrix(RandomConstant(p.misalignment).draw(rngs["misalignment"], 6)[0])
    A = np.eye(3) + np.diag(s) + M
    y = _affine(x_true, A, integral)
    if p.white > 0:
        w = WhiteNoise(root_psd=p.white).sample(t, rngs["white"], 3, dt, increment=True)
        y += w
        comps["white"] = w
    if p.quantization > 0:
        yq = quantize_increments(y, p.quantization, rngs["quantization"])
        comps["quantization"] = yq - y
        y = yq
    if details is not None:
        details[f"{prefix}_bias_turn_on"] = b_const
        details[f"{prefix}_bias_integral"] = integral
        for key in ("bias_gm", "bias_rw", "white", "quantization"):
            details[f"{prefix}_{key}"] = comps.get(key, np.zeros((n, 3)))
    return y, bias, s, M


def simulate_imu(
    spec: ImuSpec,
    t: ArrayLike,
    dt: ArrayLike,
    dtheta: ArrayLike,
    dv: ArrayLike,
    rng: np.random.Generator,
    *,
    keep_details: bool = False,
) -> ImuOutput:
    """Measured IMU increments and the true errors from ideal increments.

    ``t`` (N,) interval end times [s], ``dt`` (N,) interval lengths [s] (intervals must not
    overlap; gaps are allowed), ``dtheta`` (N, 3) = ∫ω_IS_S dt [rad], ``dv`` (N, 3) = ∫f_IS_S dt
    [m/s]. ``rng`` seeds everything: 14 child streams are spawned from it in a fixed order
    (gyro then accel, each ``bias_turn_on, bias_gm, bias_rw, white, scale_factor, misalignment,
    quantization``), so a process's numbers do not depend on which other processes are enabled.
    Use ``navlab.sim.seeding.sensor_rng(master_seed, "imu")`` for a reproducible stream.
    """
    t, dt = check_times(t, dt)
    n = t.size
    dtheta = _check_increments(dtheta, "dtheta", n)
    dv = _check_increments(dv, "dv", n)
    children = rng.spawn(2 * len(_STREAMS))
    rg = dict(zip(_STREAMS, children[: len(_STREAMS)], strict=True))
    ra = dict(zip(_STREAMS, children[len(_STREAMS) :], strict=True))
    details: dict[str, Array] | None = {} if keep_details else None
    g = spec.gyro.to_si()
    a = spec.accel.to_si()
    dth_m, b_g, s_g, M_g = _simulate_triad(g, t, dt, dtheta, rg, "g", details)
    dv_m, b_a, s_a, M_a = _simulate_triad(a, t, dt, dv, ra, "a", details)
    truth = ImuErrorsTruth(b_g, b_a, s_g, s_a, M_g, M_a, details)
    return ImuOutput(t, dt, dth_m, dv_m, truth)
