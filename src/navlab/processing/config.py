"""Estimator configuration (pydantic, YAML): dataset, streams and models, IMU error model,
initialisation, filter settings, outputs.

Numbers are in the unit named by the key (``_deg``, ``_m``, ``_s`` …); the IMU error model uses
the simulator's :class:`navlab.sensors.imu.ImuSpec` (a preset name or a spec in datasheet units), so
the filter's noise PSDs and bias models come from the same figures that generated the data.
Unknown keys are refused; every error names its key path (:class:`ConfigError`).

Example::

    dataset: car.h5
    imu: {stream: imu, spec: tactical, bias_model: auto}
    streams:
      gnss: {model: gnss_position}
    init: {mode: given, lat_deg: 59.9, lon_deg: 10.7, sigma_pos_m: [3, 3, 5],
           sigma_vel_mps: 0.1, sigma_att_deg: [0.5, 0.5, 2]}
    filter: {gate_prob: 0.9999, max_interval_s: 1.0, output_rate_hz: 10}
    outputs: {result: car_result.h5, csv: car.csv}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from navlab.errors import ConfigError
from navlab.schema import format_validation_errors, read_yaml_file
from navlab.sensors.imu import ImuErrorModel, ImuSpec, imu_preset

__all__ = [
    "ConfigError",
    "EstimatorConfig",
    "FilterConfig",
    "ImuModelConfig",
    "InitConfig",
    "OutputConfig",
    "StreamConfig",
    "load_config",
    "parse_config",
    "shipped_configs",
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _vec3(value: Any, nonneg: bool = True) -> tuple[float, float, float]:
    try:
        a = np.broadcast_to(np.asarray(value, dtype=float), (3,)) if np.ndim(value) == 0 \
            else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"expected a number or 3 numbers, got {value!r}") from None
    if a.shape != (3,):
        raise ValueError(f"expected a number or 3 numbers, got {value!r}")
    if not np.all(np.isfinite(a)) or (nonneg and np.any(a < 0)):
        raise ValueError(f"expected finite values{' >= 0' if nonneg else ''}, got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


class ImuModelConfig(_Strict):
    """``stream``: the IMU stream name; ``spec``: preset name or :class:`ImuSpec` fields;
    ``bias_model``: ``auto`` | ``random_constant`` | ``random_walk`` | ``gauss_markov``;
    ``scale_factors``: estimate scale-factor errors; ``misalignment``: estimate the six
    misalignment angles per triad (σ from the spec); ``noise_factor``: scales ARW/VRW."""

    stream: str = "imu"
    spec: str | ImuSpec = "tactical"
    bias_model: Literal["auto", "random_constant", "random_walk", "gauss_markov"] = "auto"
    scale_factors: bool = False
    misalignment: bool = False
    noise_factor: float = Field(1.0, gt=0)

    @field_validator("spec", mode="before")
    @classmethod
    def _spec(cls, v: Any) -> Any:
        if isinstance(v, str):
            return imu_preset(v)
        return v

    def error_model(self) -> ImuErrorModel:
        spec = self.spec if isinstance(self.spec, ImuSpec) else imu_preset(self.spec)
        try:
            return ImuErrorModel.from_spec(spec, self.bias_model, self.scale_factors,
                                           self.noise_factor, self.misalignment)
        except ValueError as exc:  # a bias model the spec cannot give
            raise ConfigError(f"imu.bias_model: {exc}") from None


class StreamConfig(_Strict):
    """One aiding stream: the registered ``model`` name and its keyword ``options``."""

    model: str
    options: dict[str, Any] = Field(default_factory=dict)
    enabled: bool = True


class InitConfig(_Strict):
    """Initial state. ``mode``: ``given`` (the values here), ``alignment`` (coarse alignment on
    the first ``alignment_s`` seconds of IMU data at the given position; the filter starts at
    the window's end; ``yaw_deg`` and ``sigma_yaw_deg`` are used when the gyros cannot find
    north), ``auto`` (start at the first IMU sample, or ``t0_s``, from a static start: see
    below) or ``truth`` (the dataset's truth at the start, for simulations). σ: position N-E-D
    [m], velocity N-E-D [m/s], attitude about the N axes (tilt x, tilt y, heading) [deg].

    ``auto`` (docs/drive_0708.md, "Alignment from the first IMU sample"): the static window
    runs from the start until the GNSS speed (``gnss_velocity_stream``) first reaches
    ``static_max_speed_mps``, at most ``alignment_s``, at least ``static_min_s``; levelling on
    it; the heading (``heading``) by gyrocompassing when its σ ≤ ``max_sigma_yaw_deg``, else
    the better (smaller σ) of a heading stream (``heading_stream``, kind ``compass`` or
    ``gnss_heading``: its samples in the window, σ ``heading_stream_sigma_deg`` or the
    stream's per-sample σ, which holds only the white part) and the first GNSS course with speed ≥
    ``course_min_speed_mps`` held for ``course_steady_s`` with a yaw rate ≤
    ``course_max_rate_dps`` (side-slip σ ``sigma_slip_deg``), carried back to the start
    through the gyros, else ``yaw_deg`` / ``sigma_yaw_deg``. Position from the GNSS fix
    nearest the start (``gnss_position_stream``) unless ``lat_deg``/``lon_deg`` are given;
    velocity zero. Stream names ``null``: the one stream of that kind among the configured
    streams. Errors name what the data lack (no static start, never moving)."""

    mode: Literal["given", "alignment", "auto", "truth"] = "given"
    t0_s: float | None = None
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    height_m: float = 0.0
    v_EB_N_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float | None = None
    wander_azimuth_deg: float = 0.0
    sigma_pos_m: tuple[float, float, float] = (10.0, 10.0, 10.0)
    sigma_vel_mps: tuple[float, float, float] = (0.1, 0.1, 0.1)
    sigma_att_deg: tuple[float, float, float] = (1.0, 1.0, 5.0)
    sigma_yaw_deg: float | None = Field(None, gt=0)
    alignment_s: float = Field(60.0, gt=0)
    heading: Literal["auto", "gyrocompass", "heading_stream", "gnss_course", "given"] = "auto"
    max_sigma_yaw_deg: float = Field(10.0, gt=0)
    static_max_speed_mps: float = Field(0.2, gt=0)
    static_min_s: float = Field(2.0, gt=0)
    course_min_speed_mps: float = Field(3.0, gt=0)
    course_steady_s: float = Field(2.0, ge=0)
    course_max_rate_dps: float = Field(3.0, gt=0)
    sigma_slip_deg: float = Field(1.0, ge=0)
    gnss_position_stream: str | None = None
    gnss_velocity_stream: str | None = None
    heading_stream: str | None = None
    heading_stream_sigma_deg: float | None = Field(None, gt=0)

    @field_validator("sigma_pos_m", "sigma_vel_mps", "sigma_att_deg", mode="before")
    @classmethod
    def _sig(cls, v: Any) -> Any:
        return _vec3(v)

    @field_validator("v_EB_N_mps", mode="before")
    @classmethod
    def _vel(cls, v: Any) -> Any:
        if np.ndim(v) == 0:
            raise ValueError(f"expected 3 numbers [north, east, down], got {v!r}")
        return _vec3(v, nonneg=False)

    @field_validator("lat_deg")
    @classmethod
    def _lat(cls, v: float) -> float:
        if not -90.0 <= v <= 90.0:
            raise ValueError(f"latitude must be within ±90°, got {v}")
        return v

    @field_validator("lon_deg")
    @classmethod
    def _lon(cls, v: float) -> float:
        if not -180.0 <= v <= 360.0:
            raise ValueError(f"longitude must be within −180° … 360°, got {v}")
        return v


class FilterConfig(_Strict):
    """Filter settings. ``gate_prob``: χ² gate probability (``null``: no gate);
    ``iekf_iterations``: 1 = EKF; ``max_interval_s``: longest interval over which F is held
    constant (longer gaps are split and Φ, Q_d accumulated); ``discretization``: ``van_loan``
    (exact for constant F) or ``series`` (``series_order``); ``output_rate_hz``: rate of the
    navigation output (``null``: every IMU sample); ``smoother``: run the RTS smoother.
    Gate recovery (``navlab.estimation.gating``, docs/estimator.md "Outliers and gate
    recovery"): ``gate_confirm``: a run of this many consecutive rejected samples of one stream
    whose innovations agree on a linear trend (the sensor is consistent, the filter is wrong)
    re-admits the stream (``null``: no trend test); ``gate_recovery_s``: the longest lock-out
    [s] before a re-admission regardless (``null``: none). A re-admitted sample is processed
    with R/λ (the filter drifted: a model over-confident by λ) or after a jump of the measured
    states added as process noise (the sensor stepped)."""

    gate_prob: float | None = Field(0.9999, gt=0, lt=1)
    iekf_iterations: int = Field(1, ge=1, le=50)
    max_interval_s: float = Field(1.0, gt=0)
    discretization: Literal["van_loan", "series"] = "van_loan"
    series_order: int = Field(3, ge=1, le=8)
    output_rate_hz: float | None = Field(None, gt=0)
    smoother: bool = True
    gate_recovery_s: float | None = Field(10.0, gt=0)
    gate_confirm: int | None = Field(3, ge=2, le=100)


class OutputConfig(_Strict):
    """Output files (relative paths are relative to the configuration file's folder)."""

    result: str | None = None
    csv: str | None = None
    csv_solution: Literal["filter", "smoother"] = "smoother"
    csv_point: str = "imu"


class EstimatorConfig(_Strict):
    """The whole estimator configuration."""

    dataset: str | None = None
    imu: ImuModelConfig = Field(default_factory=ImuModelConfig)
    streams: dict[str, StreamConfig] = Field(default_factory=dict)
    init: InitConfig = Field(default_factory=InitConfig)
    filter: FilterConfig = Field(default_factory=FilterConfig)
    outputs: OutputConfig = Field(default_factory=OutputConfig)


def shipped_configs() -> dict[str, Path]:
    """The estimator configurations shipped with navlab: name → path. Each shipped scenario
    (:func:`navlab.sim.scenario.shipped_scenarios`) has one of the same name."""
    folder = Path(__file__).resolve().parent.parent / "configs"
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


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
        msg = format_validation_errors(exc, source, "estimator configuration", "docs/estimator.md")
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
