"""The IMU, kind ``imu``: datasheet specification (pydantic), presets, the increment simulator,
the estimator's IMU error model and the text importer's rate → increment conversion.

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
such as ``"0.3 deg/sqrt(h)"``/``"40 ug/sqrt(Hz)"``), converted only through ``navlab.units``;
the units of each field are data (:data:`GYRO_UNITS`, :data:`ACCEL_UNITS`).
:class:`ImuErrorModel` is the filter's model of the same figures (``ImuErrorModel.from_spec``).

Text importer (:func:`rates2increments`), with ``dt_k = t_k − t_{k−1}``:

- ``"rectangular"``: ``dθ_k = ω_k·dt_k``, ``dv_k = f_k·dt_k`` — the sample at ``t_k`` stands for
  the mean rate over ``(t_{k−1}, t_k]`` (what an IMU with an internal averaging filter outputs);
- ``"trapezoid"``: ``dθ_k = (ω_{k−1} + ω_k)/2·dt_k`` — the samples are instantaneous rates.

Either way the first row only opens the first interval: the stream starts at row 2 and the
first row's time is kept in ``params['t_start']`` (nothing else is lost: its rate is used by
the trapezoid and reported in ``params['first_sample']``). With a ``dt`` column the increments are
``rate_k·dt_k`` for every row (rectangular only). IMU increments without a ``dt`` column:
``dt_k = t_k − t_{k−1}`` and ``dt_0 = t_1 − t_0`` (recorded as ``params['dt0_assumed'] = True``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from navlab import units
from navlab.data.fields import FieldSpec
from navlab.sensors import SensorKind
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
    "ACCEL_UNITS",
    "GYRO_UNITS",
    "KIND",
    "PRESETS",
    "AccelSpec",
    "GyroSpec",
    "ImuErrorModel",
    "ImuErrorsTruth",
    "ImuOutput",
    "ImuSpec",
    "TriadErrorsSI",
    "imu_error_series",
    "imu_preset",
    "rates2increments",
    "simulate_imu",
]

# The datasheet unit of each spec field, per triad, in field order:
#   field: (dimension in navlab.units, unit of the stored number) for the gyro, for the accel.
# A bare number is in this unit; a string may use any unit of the dimension.
_TRIAD_UNITS: dict[str, tuple[tuple[str, str], tuple[str, str]]] = {
    "white": (("angle_random_walk", "deg/sqrt(h)"), ("velocity_random_walk", "m/s/sqrt(h)")),
    "bias": (("angular_rate", "deg/h"), ("acceleration", "ug")),
    "bias_instability": (("angular_rate", "deg/h"), ("acceleration", "ug")),
    "bias_tau": (("time", "s"), ("time", "s")),
    "bias_random_walk": (
        ("rate_random_walk", "deg/h/sqrt(h)"),
        ("acceleration_random_walk", "ug/sqrt(h)"),
    ),
    "scale_factor": (("ratio", "ppm"), ("ratio", "ppm")),
    "misalignment": (("angle", "arcsec"), ("angle", "arcsec")),
    "quantization": (("angle", "rad"), ("velocity", "m/s")),
}
#: Gyro spec units: field -> (dimension in ``navlab.units``, datasheet unit of the stored number).
GYRO_UNITS: dict[str, tuple[str, str]] = {f: g for f, (g, _) in _TRIAD_UNITS.items()}
#: Accelerometer spec units: field -> (dimension, datasheet unit of the stored number).
ACCEL_UNITS: dict[str, tuple[str, str]] = {f: a for f, (_, a) in _TRIAD_UNITS.items()}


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
    """The fields of a triad; a subclass declares its sensor name and its units as data
    (``UNITS``: field -> (dimension, datasheet unit of the stored number))."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)
    SENSOR: ClassVar[str] = ""
    UNITS: ClassVar[dict[str, tuple[str, str]]] = {}

    white: float = Field(0.0, description="white noise root-PSD (angle/velocity random walk)")
    bias: float = Field(0.0, description="turn-on bias σ (random constant)")
    bias_instability: float = Field(0.0, description="Gauss–Markov bias σ")
    bias_tau: float = Field(3600.0, description="Gauss–Markov correlation time")
    bias_random_walk: float = Field(0.0, description="bias (rate) random walk root-PSD")
    scale_factor: float = Field(0.0, description="scale-factor error σ")
    misalignment: float = Field(0.0, description="σ of each off-diagonal angle")
    quantization: float = Field(0.0, description="increment quantization step")

    @field_validator("*", mode="before")
    @classmethod
    def _convert(cls, value: object, info: ValidationInfo) -> float:
        key = f"{cls.SENSOR}.{info.field_name}"
        dim, unit = cls.UNITS[info.field_name]
        v = units.parse_in_unit(value, dim, unit, key)
        if info.field_name == "bias_tau":
            if v <= 0:
                raise ValueError(f"{key} (Gauss–Markov time constant) must be > 0, got {value!r}")
        elif v < 0:
            raise ValueError(f"{key} must be ≥ 0 (a standard deviation or step), got {value!r}")
        return v

    def to_si(self) -> TriadErrorsSI:
        """The parameters in SI (through ``navlab.units``)."""
        d = {n: units.to_si(getattr(self, n), unit) for n, (_, unit) in self.UNITS.items()}
        return TriadErrorsSI(**d)


class GyroSpec(_TriadSpec):
    """Gyro triad errors (1σ per axis) in datasheet units (:data:`GYRO_UNITS`: white °/√h,
    biases °/h, random walk °/h/√h, τ s, scale factor ppm, misalignment arcsec, quantization
    rad); strings with units are accepted."""

    SENSOR: ClassVar[str] = "gyro"
    UNITS: ClassVar[dict[str, tuple[str, str]]] = GYRO_UNITS


class AccelSpec(_TriadSpec):
    """Accelerometer triad errors (1σ per axis) in datasheet units (:data:`ACCEL_UNITS`: white
    m/s/√h, biases µg, random walk µg/√h, τ s, scale factor ppm, misalignment arcsec,
    quantization m/s); strings with units are accepted."""

    SENSOR: ClassVar[str] = "accel"
    UNITS: ClassVar[dict[str, tuple[str, str]]] = ACCEL_UNITS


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


#: Preset figures in the default units, one row per triad in the field order of the spec
#: (white, bias, bias_instability, bias_tau, bias_random_walk, scale_factor, misalignment,
#: quantization); their basis is in ``docs/sensor_errors.md`` (§3.2).
_PRESET_FIELDS = tuple(_TRIAD_UNITS)
_PRESET_ROWS: dict[str, dict[str, tuple[float, ...]]] = {
    # ≈ 1 nmi/h, RLG/FOG; biases from Gade's thesis (Paper V, Table 1)
    "navigation": {
        "gyro": (0.002, 0.005, 0.002, 3600.0, 0.0, 5.0, 5.0, 0.0),
        "accel": (0.0025, 30.0, 10.0, 3600.0, 0.0, 100.0, 10.0, 0.0),
    },
    # ≈ 10 nmi/h class, 1 °/h and 1 mg (thesis Table 1, > 10 nmi/h row)
    "tactical": {
        "gyro": (0.1, 1.0, 0.3, 600.0, 0.0, 150.0, 100.0, 1e-6),
        "accel": (0.03, 1000.0, 100.0, 600.0, 0.0, 300.0, 100.0, 1e-5),
    },
    # MEMS
    "consumer": {
        "gyro": (0.3, 30.0, 10.0, 300.0, 1.0, 5000.0, 360.0, 6.6e-7),
        "accel": (0.05, 5000.0, 100.0, 300.0, 10.0, 1000.0, 360.0, 6e-6),
    },
}

#: Preset specifications (``name -> {"gyro": {field: value}, "accel": {...}}``, default units).
PRESETS: dict[str, dict] = {"perfect": {}} | {
    name: {tri: dict(zip(_PRESET_FIELDS, row, strict=True)) for tri, row in rows.items()}
    for name, rows in _PRESET_ROWS.items()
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


def imu_error_series(imu: ImuOutput, rows: slice | NDArray[np.int64]) -> Any:
    """The true IMU errors of the samples ``rows`` as the dataset's ``errors.imu`` Series: the
    biases (S frame) per sample, the scale factors (3,) and the matrices ``I + S + M`` (3, 3)
    as attributes. The keys are the IMU's :data:`KIND` ``truth_keys``."""
    from navlab.data import Series

    tr = imu.truth
    return Series(
        imu.t[rows],
        {"gyro_bias": tr.gyro_bias[rows], "accel_bias": tr.accel_bias[rows]},
        attrs={
            "gyro_scale": tr.gyro_scale_factor,
            "accel_scale": tr.accel_scale_factor,
            "gyro_matrix": tr.gyro_matrix,
            "accel_matrix": tr.accel_matrix,
        },
        units={"gyro_bias": "rad/s", "accel_bias": "m/s^2"},
        frames={"gyro_bias": "S", "accel_bias": "S"},
        name="errors.imu",
    )


# ---------------------------------------------------------------------------------------------
# the estimator's model of the same figures


@dataclass(frozen=True)
class ImuErrorModel:
    """The filter's IMU error model in SI, per axis.

    ``gyro_arw`` [rad/√s], ``accel_vrw`` [m/s/√s] white-noise root-PSDs; ``*_bias_sigma`` initial
    σ of the bias states [rad/s], [m/s²]; ``*_bias_model`` ``random_constant``,
    ``random_walk`` (driving root-PSD ``*_bias_q``) or ``gauss_markov`` (``*_bias_tau`` [s],
    driving root-PSD ``*_bias_q = √(2σ²/τ)``); ``*_scale_sigma`` [-] initial σ of the
    scale-factor states (estimated when ``scale_factors``); ``*_mis_sigma`` [rad] initial σ
    of each of the six misalignment angles per triad (estimated when ``misalignment``).
    """

    gyro_arw: float
    accel_vrw: float
    gyro_bias_sigma: float
    accel_bias_sigma: float
    gyro_bias_model: str = "random_constant"
    accel_bias_model: str = "random_constant"
    gyro_bias_q: float = 0.0
    accel_bias_q: float = 0.0
    gyro_bias_tau: float | None = None
    accel_bias_tau: float | None = None
    scale_factors: bool = False
    gyro_scale_sigma: float = 0.0
    accel_scale_sigma: float = 0.0
    misalignment: bool = False
    gyro_mis_sigma: float = 0.0
    accel_mis_sigma: float = 0.0

    @classmethod
    def from_spec(cls, spec: ImuSpec, bias_model: str = "auto", scale_factors: bool = False,
                  noise_factor: float = 1.0, misalignment: bool = False) -> ImuErrorModel:
        """Filter model from a datasheet spec.

        The true bias of :func:`simulate_imu` is turn-on (random constant σ_c)
        + Gauss–Markov (σ_m, τ) + random walk (q_r). ``auto`` models it as a random walk with
        ``q² = 2σ_m²/τ + q_r²`` and initial σ² = σ_c² + σ_m² (exact over t ≪ τ, conservative
        beyond), or a random constant when there is no instability or random walk.
        ``gauss_markov`` uses the GM part only (τ, σ² = σ_c² + σ_m² initially);
        ``random_constant`` ignores the driving noise. ``noise_factor`` scales the white noises.
        """
        g, a = spec.gyro.to_si(), spec.accel.to_si()
        out: dict[str, Any] = {"gyro_arw": g.white * noise_factor,
                               "accel_vrw": a.white * noise_factor,
                               "scale_factors": scale_factors,
                               "gyro_scale_sigma": g.scale_factor,
                               "accel_scale_sigma": a.scale_factor,
                               "misalignment": misalignment,
                               "gyro_mis_sigma": g.misalignment,
                               "accel_mis_sigma": a.misalignment}
        for key, tr in (("gyro", g), ("accel", a)):
            out[f"{key}_bias_sigma"] = math.hypot(tr.bias, tr.bias_instability)
            gm_q2 = units.gauss_markov_psd(tr.bias_instability, tr.bias_tau) \
                if tr.bias_instability > 0 else 0.0
            model = bias_model
            if model == "auto":
                model = "random_walk" if gm_q2 > 0 or tr.bias_random_walk > 0 else \
                    "random_constant"
            if model == "random_walk":
                out[f"{key}_bias_q"] = math.sqrt(gm_q2 + tr.bias_random_walk**2)
            elif model == "gauss_markov":
                if tr.bias_instability <= 0:
                    raise ValueError(f"bias_model gauss_markov: the {key} spec has no "
                                     "bias_instability")
                out[f"{key}_bias_q"] = math.sqrt(gm_q2)
                out[f"{key}_bias_tau"] = tr.bias_tau
            elif model != "random_constant":
                raise ValueError(f"unknown bias_model {bias_model!r}")
            out[f"{key}_bias_model"] = model
        return cls(**out)


# ---------------------------------------------------------------------------------------------
# text importer


def rates2increments(t: np.ndarray, omega: np.ndarray, f: np.ndarray, rule: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rates (N,3) at times t (N,) → ``(t[1:], dt, dtheta, dv)`` by ``rule`` (see module doc)."""
    dt = np.diff(t)
    if rule == "rectangular":
        w, a = omega[1:], f[1:]
    elif rule == "trapezoid":
        w, a = 0.5 * (omega[1:] + omega[:-1]), 0.5 * (f[1:] + f[:-1])
    else:
        raise ValueError(f"unknown rate rule {rule!r} (rectangular or trapezoid)")
    return t[1:], dt, w * dt[:, None], a * dt[:, None]


def import_imu(src: Any) -> dict[str, Any]:
    """Text-importer conversion: rates (by ``src.fmt.imu_rule``) or increments → the IMU
    stream. ``src``: :class:`navlab.io.text.ImportSource`."""
    from navlab.io.errors import ParseError

    t, p = src.t, src.params
    drop_first = False
    if src.has("omega_IS_S"):
        w, f = src.get("omega_IS_S"), src.get("f_IS_S")
        p["imu_input"] = "rates"
        if src.has("dt"):
            if src.fmt.imu_rule != "rectangular":
                raise ParseError("a dt column is only supported with imu_rule 'rectangular'",
                                 file=p["source"])
            dt = src.get("dt")
            dtheta, dv = w * dt[:, None], f * dt[:, None]
            p["rate_rule"] = "rectangular (rate·dt column)"
        else:
            if t.size < 2:
                raise ParseError("at least two IMU rows are needed to form increments",
                                 file=p["source"])
            p["t_start"] = float(t[0])
            p["rate_rule"] = src.fmt.imu_rule
            p["first_sample"] = {"line": int(src.lines[0]), "omega_IS_S": w[0], "f_IS_S": f[0]}
            t, dt, dtheta, dv = rates2increments(t, w, f, src.fmt.imu_rule)
            drop_first = True
    else:
        dtheta, dv = src.get("dtheta"), src.get("dv")
        p["imu_input"] = "increments"
        if src.has("dt"):
            dt = src.get("dt")
        else:
            if t.size < 2:
                raise ParseError("at least two IMU rows are needed to know dt", file=p["source"])
            dt = np.diff(t, prepend=2 * t[0] - t[1])
            p["dt0_assumed"] = True
    fields = {"dt": dt, "dtheta": dtheta, "dv": dv}
    if src.has("temperature"):
        temp = src.get("temperature")
        fields["temperature"] = temp[1:] if drop_first else temp
    return {src.name: src.stream(fields, t=t, quality=None, params=p)}


KIND = SensorKind(
    "imu",
    "strapdown IMU increments over (t-dt, t]: dtheta = ∫ω_IS_S dt, dv = ∫f_IS_S dt",
    required=(FieldSpec("dt", positive=True), FieldSpec("dtheta", (3,)),
              FieldSpec("dv", (3,))),
    optional=(FieldSpec("temperature"),),
    measurement=("dtheta", "dv"),
    params=ImuSpec,
    simulate=simulate_imu,
    import_fields={"omega_IS_S": 3, "f_IS_S": 3, "dtheta": 3, "dv": 3, "dt": 1,
                   "temperature": 1},
    import_required=(("omega_IS_S", "f_IS_S"), ("dtheta", "dv")),
    import_stream=import_imu,
    truth_keys={"gyro_bias": "gyro_bias", "accel_bias": "accel_bias", "gyro_scale": "gyro_scale",
                "accel_scale": "accel_scale"},
)
