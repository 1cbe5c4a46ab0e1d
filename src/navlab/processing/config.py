"""Estimator configuration (pydantic, YAML): dataset, streams and models, IMU error model,
initialisation, filter settings, outputs.

Physical values carry their unit, as in scenarios (:mod:`navlab.schema`): ``lat: 59.9 deg``,
``sigma_pos: [3 m, 3 m, 5 m]``, ``output_rate: 10 Hz``; **a bare number is SI** (m, s, rad, m/s,
Hz), a unit of the wrong dimension is an error naming the key. The IMU error model uses the
simulator's :class:`navlab.sensors.imu.ImuSpec` (a preset name or a spec in datasheet units:
there a bare number is in the field's datasheet unit, ``°/√h``, ``µg``, …), so the filter's
noise PSDs and bias models come from the same figures that generated the data. Model options
(``streams.<name>.options``) take units too where the model declares the option's dimension.
Mounting as in scenarios: ``streams.<name>.lever_arm`` (``p_BS_B``) and ``mounting_rpy``
(roll, pitch, yaw of ``R_BS``) replace the dataset stream's. Unknown keys are refused, a key
of an earlier version (``lat_deg``) is an error naming its new name; every error names its key
path (:class:`ConfigError`).

Example::

    dataset: car.h5
    imu: {stream: imu, spec: tactical, bias_model: auto}
    streams:
      gnss: {model: gnss_position, lever_arm: [0 m, 0 m, -1.2 m]}
    init: {mode: given, lat: 59.9 deg, lon: 10.7 deg, sigma_pos: [3 m, 3 m, 5 m],
           sigma_vel: 0.1 m/s, sigma_att: [0.5 deg, 0.5 deg, 2 deg]}
    filter: {gate_prob: 0.9999, max_interval: 1 s, output_rate: 10 Hz}
    outputs: {result: car_result.h5, csv: car.csv}
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator

from navlab.errors import ConfigError
from navlab.schema import (
    MOUNTING_RENAMED,
    Q3,
    Mounting,
    Q,
    format_validation_errors,
    read_yaml_file,
)
from navlab.sensors.imu import ImuErrorModel, ImuSpec, imu_preset

__all__ = [
    "RENAMED",
    "ConfigError",
    "EstimatorConfig",
    "FilterConfig",
    "ImuModelConfig",
    "InitConfig",
    "NoImuConfig",
    "OutputConfig",
    "StreamConfig",
    "TimeOffsetConfig",
    "load_config",
    "parse_config",
    "shipped_configs",
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _nonneg(value: tuple[float, ...]) -> tuple[float, ...]:
    if any(v < 0 for v in value):
        raise ValueError(f"expected values >= 0, got {list(value)}")
    return value


def Sigma3(dim: str):
    """σ of 3 components (each ≥ 0) of dimension ``dim``; a scalar is broadcast."""
    return Annotated[Q3(dim), AfterValidator(_nonneg)]


class ImuModelConfig(_Strict):
    """``stream``: the IMU stream name; ``spec``: preset name or :class:`ImuSpec` fields;
    ``bias_model``: ``auto`` | ``random_constant`` | ``random_walk`` | ``gauss_markov``;
    ``scale_factors``: estimate scale-factor errors; ``misalignment``: estimate the six
    misalignment angles per triad (σ from the spec); ``noise_factor``: scales ARW/VRW;
    ``mounting_rpy``: [roll, pitch, yaw] of the IMU's ``R_BS``, in place of the dataset's."""

    stream: str = "imu"
    spec: str | ImuSpec = "tactical"
    bias_model: Literal["auto", "random_constant", "random_walk", "gauss_markov"] = "auto"
    scale_factors: bool = False
    misalignment: bool = False
    noise_factor: float = Field(1.0, gt=0)
    mounting_rpy: Mounting | None = None

    @field_validator("spec", mode="before")
    @classmethod
    def _spec(cls, v: Any) -> Any:
        if isinstance(v, str):
            from navlab.sensors.imu import PRESETS

            if v in PRESETS:
                return imu_preset(v)
            from navlab.sensors.catalogue import imu_entry  # an entry of the sensor catalogue

            try:
                return imu_entry(v).imu_spec()
            except ValueError as exc:
                raise ValueError(f"{v!r} is neither a preset ({', '.join(PRESETS)}) nor in the "
                                 f"catalogue: {exc}") from None
        return v

    def error_model(self) -> ImuErrorModel:
        spec = self.spec if isinstance(self.spec, ImuSpec) else imu_preset(self.spec)
        try:
            return ImuErrorModel.from_spec(spec, self.bias_model, self.scale_factors,
                                           self.noise_factor, self.misalignment)
        except ValueError as exc:  # a bias model the spec cannot give
            raise ConfigError(f"imu.bias_model: {exc}") from None


class TimeOffsetConfig(_Strict):
    """A stream's estimated time offset (:class:`navlab.estimation.models.time_offset.
    TimeOffset`: true time = stamp + offset, on the filter's IMU clock): ``sigma`` its initial
    σ, ``value`` its initial value, ``psd`` a random walk [s/√s] or ``tau`` a Gauss–Markov
    process; ``rate_sigma`` [s/s, or ``ppm``]: also a clock-rate difference (the offset grows
    linearly from the stream's first stamp); ``block`` a shared block name (streams of one
    receiver share one clock), default ``<stream>.time_offset``."""

    sigma: Annotated[Q("time"), Field(gt=0)]
    rate_sigma: Annotated[Q("ratio"), Field(gt=0)] | None = None
    value: Q("time") = 0.0
    psd: float = Field(0.0, ge=0)
    tau: Annotated[Q("time"), Field(gt=0)] | None = None
    block: str | None = None


class StreamConfig(_Strict):
    """One aiding stream: the registered ``model`` name and its keyword ``options`` (values
    with units where the model declares the option's dimension, a bare number SI);
    ``lever_arm`` (``p_BS_B``, from B to the sensor point S, in B) and ``mounting_rpy`` ([roll,
    pitch, yaw] of ``R_BS``), when given, replace the dataset stream's mounting (as in a
    scenario's sensor); ``time_offset`` (:class:`TimeOffsetConfig`) estimates the stream's
    time offset."""

    model: str
    options: dict[str, Any] = Field(default_factory=dict)
    enabled: bool = True
    lever_arm: Q3("length") | None = None
    mounting_rpy: Mounting | None = None
    time_offset: TimeOffsetConfig | None = None


class InitConfig(_Strict):
    """Initial state, values with units (a bare number is SI). ``mode``: ``given`` (the values
    here), ``alignment`` (coarse alignment on the first ``alignment_duration`` of IMU data at
    the given position; the filter starts at the window's end; ``yaw`` and ``sigma_yaw`` are
    used when the gyros cannot find north), ``auto`` (start at the first IMU sample, or
    ``t0``, from a static start: see below) or ``truth`` (the dataset's truth at the start, for
    simulations). ``t0``: start time on the dataset clock [s]. Position ``lat``, ``lon``,
    ``height``; velocity ``v_EB_N`` [north, east, down]; attitude ``roll``, ``pitch``, ``yaw``
    (z-y-x Euler angles of ``R_NB``), ``wander_azimuth``.

    σ: ``sigma_pos`` N-E-D [m], ``sigma_vel`` N-E-D [m/s], ``sigma_att`` the attitude error
    about the **N axes** (tilt about north, tilt about east, heading about down) — the
    filter's error state, not σ of the Euler angles. Near level the two agree (σ_roll ≈
    σ_tilt N, σ_pitch ≈ σ_tilt E, σ_yaw ≈ σ_heading); in general ``ε_N = E [δroll, δpitch,
    δyaw]`` with ``E = [Rz Ry e_x, Rz e_y, e_z]`` (docs/estimator.md §5), and ``E`` is
    singular at pitch ±90°, where roll and yaw are not separately defined: σ of roll and yaw
    (the result's ``sigma_rpy``, the CSV's ``sd_roll_deg``/``sd_yaw_deg``) grow without bound
    there although ``sigma_att`` stays finite. Give ``sigma_att`` as N-axis tilts, never by
    converting Euler σ at a steep pitch.

    ``auto`` (docs/drive_0708.md, "Alignment from the first IMU sample"): the static window
    runs from the start until the GNSS speed (``gnss_velocity_stream``) first reaches
    ``static_max_speed``, at most ``alignment_duration``, at least ``static_min_duration``;
    levelling on it; the heading (``heading``) by gyrocompassing when its σ ≤
    ``max_sigma_yaw``, else the better (smaller σ) of a heading stream (``heading_stream``,
    kind ``compass`` or ``gnss_heading``: its samples in the window, σ
    ``heading_stream_sigma`` or the stream's per-sample σ, which holds only the white part)
    and the first GNSS course with speed ≥ ``course_min_speed`` held for
    ``course_steady_duration`` with a yaw rate ≤ ``course_max_rate`` (side-slip σ
    ``sigma_slip``), carried back to the start through the gyros, else ``yaw`` /
    ``sigma_yaw``. Position from the GNSS fix nearest the start (``gnss_position_stream``)
    unless ``lat``/``lon`` are given; velocity zero. Stream names ``null``: the one stream of
    that kind among the configured streams. Errors name what the data lack (no static start,
    never moving). A typed ``yaw``/``sigma_yaw`` comes before every other heading source.

    Not static (docs/estimator.md §12): any speed stream (DVL, odometer, GNSS velocity) at
    ``static_max_speed``, a ``vehicle_control`` stream's propeller rate at
    ``static_max_prop_rate`` [rev/s], or the IMU's 1 s means off the Earth rate / gravity or
    changing by more than ``static_max_rate`` / ``static_max_accel``, ends the static window. A
    start shorter than ``static_min_duration`` is a moving start: levelled with the DVL's
    acceleration removed, the velocity from the DVL (with ω × l) or GNSS velocity, the heading
    typed or, with ``in_motion``, found by a bank of filters (``in_motion_hypotheses``
    headings, then for each entry of ``in_motion_refine`` as many over
    ``in_motion_refine_span`` of the winner's cells, σ of each its cell's, step/√12; each run
    over ``in_motion_duration``; :mod:`navlab.processing.inmotion`)."""

    mode: Literal["given", "alignment", "auto", "truth"] = "given"
    t0: Q("time") | None = None
    lat: Q("angle") = 0.0
    lon: Q("angle") = 0.0
    height: Q("length") = 0.0
    v_EB_N: Q3("velocity") = (0.0, 0.0, 0.0)
    roll: Q("angle") = 0.0
    pitch: Q("angle") = 0.0
    yaw: Q("angle") | None = None
    wander_azimuth: Q("angle") = 0.0
    sigma_pos: Sigma3("length") = (10.0, 10.0, 10.0)
    sigma_vel: Sigma3("velocity") = (0.1, 0.1, 0.1)
    sigma_att: Sigma3("angle") = tuple(float(np.deg2rad(x)) for x in (1.0, 1.0, 5.0))
    sigma_yaw: Annotated[Q("angle"), Field(gt=0)] | None = None
    alignment_duration: Annotated[Q("time"), Field(gt=0)] = 60.0
    heading: Literal["auto", "gyrocompass", "heading_stream", "gnss_course", "given"] = "auto"
    max_sigma_yaw: Annotated[Q("angle"), Field(gt=0)] = float(np.deg2rad(10.0))
    static_max_speed: Annotated[Q("velocity"), Field(gt=0)] = 0.2
    static_min_duration: Annotated[Q("time"), Field(gt=0)] = 2.0
    static_max_rate: Annotated[Q("angular_rate"), Field(gt=0)] = float(np.deg2rad(0.1))
    static_max_accel: Annotated[Q("acceleration"), Field(gt=0)] = 0.05
    static_max_prop_rate: Annotated[Q("frequency"), Field(gt=0)] = 0.1
    in_motion: bool = True
    in_motion_duration: Annotated[Q("time"), Field(gt=0)] = 240.0
    in_motion_hypotheses: int = Field(12, ge=2, le=72)
    in_motion_refine: Annotated[list[Annotated[int, Field(ge=1, le=36)]],
                                Field(max_length=4)] = [7, 5]
    in_motion_refine_span: float = Field(1.4, ge=1.0, le=5.0)
    course_min_speed: Annotated[Q("velocity"), Field(gt=0)] = 3.0
    course_steady_duration: Annotated[Q("time"), Field(ge=0)] = 2.0
    course_max_rate: Annotated[Q("angular_rate"), Field(gt=0)] = float(np.deg2rad(3.0))
    sigma_slip: Annotated[Q("angle"), Field(ge=0)] = float(np.deg2rad(1.0))
    gnss_position_stream: str | None = None
    gnss_velocity_stream: str | None = None
    heading_stream: str | None = None
    heading_stream_sigma: Annotated[Q("angle"), Field(gt=0)] | None = None

    @field_validator("in_motion_refine", mode="before")
    @classmethod
    def _refine(cls, v: Any) -> Any:
        return [v] if isinstance(v, int) else v

    @field_validator("v_EB_N", mode="before")
    @classmethod
    def _vel(cls, v: Any) -> Any:
        if np.ndim(v) == 0 and not isinstance(v, dict):
            raise ValueError(f"expected 3 values [north, east, down], got {v!r}")
        return v

    @field_validator("lat")
    @classmethod
    def _lat(cls, v: float) -> float:
        if not abs(v) <= np.pi / 2 + 1e-12:
            raise ValueError(f"latitude must be within ±90°, got {np.rad2deg(v):.6g}° "
                             "(a bare number is in radians: write e.g. 59.5 deg)")
        return v

    @field_validator("lon")
    @classmethod
    def _lon(cls, v: float) -> float:
        if not -np.pi - 1e-12 <= v <= 2 * np.pi + 1e-12:
            raise ValueError(f"longitude must be within −180° … 360°, got {np.rad2deg(v):.6g}° "
                             "(a bare number is in radians: write e.g. 10.5 deg)")
        return v


class FilterConfig(_Strict):
    """Filter settings. ``gate_prob``: χ² gate probability (``null``: no gate);
    ``iekf_iterations``: 1 = EKF; ``max_interval``: longest interval over which F is held
    constant (longer gaps are split and Φ, Q_d accumulated) [s]; ``discretization``:
    ``van_loan`` (exact for constant F) or ``series`` (``series_order``); ``output_rate``: rate
    of the navigation output [Hz] (``null``: every IMU sample); ``smoother``: run the RTS
    smoother. Gate recovery (``navlab.estimation.gating``, docs/estimator.md "Outliers and
    gate recovery"): ``gate_confirm``: a run of this many consecutive rejected samples of one
    stream whose innovations agree on a linear trend (the sensor is consistent, the filter is
    wrong) re-admits the stream (``null``: no trend test); ``gate_recovery``: the longest
    lock-out [s] before a re-admission regardless (``null``: none). A re-admitted sample is
    processed with R/λ (the filter drifted: a model over-confident by λ) or after a jump of
    the measured states added as process noise (the sensor stepped). ``mode``: ``ins`` (the
    strapdown INS on the ``imu`` stream) or ``no_imu`` (Paper III: dead reckoning of a DVL in
    an MRU/AHRS attitude, section ``no_imu``; docs/no_imu.md)."""

    mode: Literal["ins", "no_imu"] = "ins"
    gate_prob: float | None = Field(0.9999, gt=0, lt=1)
    iekf_iterations: int = Field(1, ge=1, le=50)
    max_interval: Annotated[Q("time"), Field(gt=0)] = 1.0
    discretization: Literal["van_loan", "series"] = "van_loan"
    series_order: int = Field(3, ge=1, le=8)
    output_rate: Annotated[Q("frequency"), Field(gt=0)] | None = None
    smoother: bool = True
    gate_recovery: Annotated[Q("time"), Field(gt=0)] | None = 10.0
    gate_confirm: int | None = Field(3, ge=2, le=100)


class NoImuConfig(_Strict):
    """The filter without raw IMU (``filter.mode: no_imu``, Paper III; docs/no_imu.md): the
    ``attitude`` stream (kind ``attitude``: roll, pitch, ``omega_IS_S`` of an MRU/AHRS) and the
    ``velocity`` stream (kind ``dvl_bottom_track``) are dead-reckoned; ``velocity_sigma``
    [m/s] the DVL's white error per sample and axis (``null``: the stream's σ);
    ``tilt_sigma``, ``tilt_tau``: the roll/pitch error (a Gauss–Markov process, σ and τ);
    ``rate_arw``: white noise of the heading rate [angle random walk]; ``rate_bias_sigma``,
    ``rate_bias_tau``: the colored heading-rate error (``<attitude>.heading_rate_bias``, a
    Gauss–Markov process; ``null`` τ: a random constant); ``max_gap``: the longest gap
    between valid samples of either stream that the dead reckoning bridges by linear
    interpolation (a longer one is an error naming it)."""

    attitude: str = "attitude"
    velocity: str = "dvl"
    velocity_sigma: Annotated[Q("velocity"), Field(gt=0)] | None = None
    tilt_sigma: Annotated[Q("angle"), Field(gt=0)] = float(np.deg2rad(0.07))
    tilt_tau: Annotated[Q("time"), Field(gt=0)] = 1.0
    rate_arw: Annotated[Q("angle_random_walk"), Field(ge=0)] = 0.0
    rate_bias_sigma: Annotated[Q("angular_rate"), Field(gt=0)] = float(np.deg2rad(10.0) / 3600)
    rate_bias_tau: Annotated[Q("time"), Field(gt=0)] | None = 600.0
    max_gap: Annotated[Q("time"), Field(gt=0)] = 5.0


class OutputConfig(_Strict):
    """Output files (relative paths are relative to the configuration file's folder).
    ``reference_point``: a point fixed in the body other than the IMU (``p_BR_B`` [m], from the
    body origin, in B), stored in the result as the point ``reference``
    (``Result.solution(which, "reference")``) and then the CSV's point unless ``csv_point``
    (``imu``, a stream name or ``reference``) is given."""

    result: str | None = None
    csv: str | None = None
    csv_solution: Literal["filter", "smoother"] = "smoother"
    csv_point: str = "imu"
    reference_point: Q3("length") | None = None


class EstimatorConfig(_Strict):
    """The whole estimator configuration."""

    dataset: str | None = None
    imu: ImuModelConfig = Field(default_factory=ImuModelConfig)
    streams: dict[str, StreamConfig] = Field(default_factory=dict)
    init: InitConfig = Field(default_factory=InitConfig)
    filter: FilterConfig = Field(default_factory=FilterConfig)
    no_imu: NoImuConfig = Field(default_factory=NoImuConfig)
    outputs: OutputConfig = Field(default_factory=OutputConfig)


def shipped_configs() -> dict[str, Path]:
    """The estimator configurations shipped with navlab: name → path. Each shipped scenario
    (:func:`navlab.sim.scenario.shipped_scenarios`) has one of the same name."""
    folder = Path(__file__).resolve().parent.parent / "configs"
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


#: keys of earlier versions → their new names (an old key is an error naming the new one)
RENAMED: dict[str, str] = {
    "t0_s": "t0", "lat_deg": "lat", "lon_deg": "lon", "height_m": "height",
    "v_EB_N_mps": "v_EB_N", "roll_deg": "roll", "pitch_deg": "pitch", "yaw_deg": "yaw",
    "wander_azimuth_deg": "wander_azimuth", "sigma_pos_m": "sigma_pos",
    "sigma_vel_mps": "sigma_vel", "sigma_att_deg": "sigma_att", "sigma_yaw_deg": "sigma_yaw",
    "alignment_s": "alignment_duration", "max_sigma_yaw_deg": "max_sigma_yaw",
    "static_max_speed_mps": "static_max_speed", "static_min_s": "static_min_duration",
    "course_min_speed_mps": "course_min_speed", "course_steady_s": "course_steady_duration",
    "course_max_rate_dps": "course_max_rate", "sigma_slip_deg": "sigma_slip",
    "heading_stream_sigma_deg": "heading_stream_sigma", "max_interval_s": "max_interval",
    "output_rate_hz": "output_rate", "gate_recovery_s": "gate_recovery", **MOUNTING_RENAMED,
}


def parse_config(data: Any, source: str = "<config>") -> EstimatorConfig:
    """Validate a configuration mapping (e.g. parsed YAML); raise :class:`ConfigError`."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a configuration is a mapping of keys, got "
                          f"{type(data).__name__}")
    try:
        return EstimatorConfig.model_validate(data)
    except ValidationError as exc:
        msg = format_validation_errors(exc, source, "estimator configuration", "docs/estimator.md",
                                       renamed=RENAMED)
        raise ConfigError(msg) from None


def read_config_data(path: str | Path, _seen: tuple[Path, ...] = ()) -> dict:
    """The YAML mapping of a configuration file, with ``extends: <file>`` resolved: the named
    file (relative to this one; itself possibly extending another) gives the top-level
    sections, and those this file gives replace them whole."""
    p = Path(path).resolve()
    if p in _seen:
        raise ConfigError(f"{path}: 'extends' loops back to this file "
                          f"({' -> '.join(x.name for x in (*_seen, p))})")
    data, _ = read_yaml_file(path, "configuration", ConfigError)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a configuration is a mapping of keys, got "
                          f"{type(data).__name__}")
    if "extends" in data:
        base_name = data.pop("extends")
        if not isinstance(base_name, str):
            raise ConfigError(f"{path}: extends: expected a file name, got {base_name!r}")
        base = read_config_data(p.parent / base_name, (*_seen, p))
        data = {**base, **data}
    return data


def load_config(path: str | Path) -> tuple[EstimatorConfig, str]:
    """Read and validate a YAML configuration file (``extends`` resolved, see
    :func:`read_config_data`); returns ``(config, text)`` — the text of the resolved
    configuration when the file extends another, else the file's own text."""
    data = read_config_data(path)
    own, text = read_yaml_file(path, "configuration", ConfigError)
    if isinstance(own, dict) and "extends" in own:
        text = yaml.safe_dump(data, sort_keys=False)
    return parse_config(data, str(path)), text
