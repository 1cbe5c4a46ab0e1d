"""``navlab terrain CONFIG -o RESULT``: terrain-aided post-processing from one YAML file.

The terrain configuration (pydantic, extra keys refused, values with units, paths relative to
the file)::

    estimator: terrain_hills.estimator.yaml   # the estimator configuration (its dataset)
    map: synthetic:hills                      # a .tif/.nc/.xyz map, a folder of tiles, synthetic:
    map_sigma: 0.5 m                          # the map's depth error σ
    map_correlation_length: 50 m              # its correlation along the track (else white)
    stream: altimeter                         # the sounding stream (altimeter or multibeam)
    method: pmf                               # or tercom
    decimate: 2                               # every 2nd ping
    fix_interval: 30 s
    dr: smoothed                              # DR track: the free run smoothed (or filtered)
    fix: likelihood                           # or decorrelated (posterior − shadow prior)
    max_window: 120 s                         # the oldest sounding of a likelihood fix
    velocity_floor: 1 mm/s                    # least DR velocity σ of the process noise
    fixes: fixes.h5                           # optional: the fix stream as a dataset file

It runs :func:`navlab.terrain.aided.run_terrain` (free filter → fixes → aided filter and
smoother) and writes the aided :class:`~navlab.processing.result.Result` (``-o``), with the
fix stream's statistics printed. ``docs/terrain.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from navlab.errors import ConfigError
from navlab.schema import Q, format_validation_errors, read_yaml_file

__all__ = ["TerrainConfig", "load_terrain_config", "run_command"]


class TerrainConfig(BaseModel):
    """The terrain configuration (module docstring)."""

    model_config = ConfigDict(extra="forbid")

    estimator: str
    map: str
    map_sigma: Annotated[Q("length"), Field(ge=0)] = 0.0
    map_correlation_length: Q("length") | None = None
    stream: str = "altimeter"
    method: Literal["pmf", "tercom"] = "pmf"
    decimate: int = Field(1, ge=1)
    fix_interval: Annotated[Q("time"), Field(gt=0)] = 30.0
    velocity_floor: Annotated[Q("velocity"), Field(gt=0)] = 0.001
    vertical_sigma: Annotated[Q("length"), Field(gt=0)] = 1.0
    cells: int = Field(71, ge=3)
    min_spacing: Annotated[Q("length"), Field(gt=0)] = 1.0
    max_fix_sigma: Annotated[Q("length"), Field(gt=0)] = 30.0
    min_gain: float = Field(0.1, ge=0)
    dr: Literal["smoothed", "filtered"] = "smoothed"
    fix: Literal["likelihood", "decorrelated"] = "likelihood"
    max_window: Annotated[Q("time"), Field(gt=0)] = 120.0
    window: Annotated[Q("time"), Field(gt=0)] = 120.0
    radius: Annotated[Q("length"), Field(gt=0)] = 60.0
    step: Annotated[Q("length"), Field(gt=0)] = 2.0
    metric: Literal["msd", "mad"] = "msd"
    fixes: str | None = None

    def options(self) -> Any:
        from .fixes import TerrainOptions
        from .pmf import PmfOptions

        return TerrainOptions(
            method=self.method, decimate=self.decimate, dr=self.dr, fix=self.fix,
            max_window=self.max_window,
            map_correlation_length=self.map_correlation_length,
            velocity_floor=self.velocity_floor, vertical_sigma=self.vertical_sigma,
            window=self.window, radius=self.radius, step=self.step, metric=self.metric,
            max_fix_sigma=self.max_fix_sigma,
            pmf=PmfOptions(cells=self.cells, min_spacing=self.min_spacing,
                           fix_interval=self.fix_interval, max_fix_sigma=self.max_fix_sigma,
                           min_gain=self.min_gain))


def load_terrain_config(path: str | Path) -> tuple[TerrainConfig, str]:
    """The terrain configuration of ``path``; :class:`ConfigError` naming file and key."""
    data, text = read_yaml_file(path, "terrain configuration", ConfigError)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a terrain configuration is a mapping of keys")
    try:
        cfg = TerrainConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_errors(exc, str(path), "terrain configuration",
                                                   "docs/terrain.md")) from None
    try:
        cfg.options()
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return cfg, text


def _map_spec(cfg: TerrainConfig, base: Path) -> str:
    return cfg.map if cfg.map.startswith("synthetic:") else str(base / cfg.map)


def run_command(path: str | Path, output: str | Path) -> tuple[Any, Any]:
    """Run the terrain configuration ``path``; write the aided result to ``output`` (and the
    fix stream to ``fixes``); returns (:class:`~navlab.terrain.aided.TerrainRun`, Result)."""
    from navlab.data import Dataset, read_dataset, write_dataset
    from navlab.processing.config import load_config
    from navlab.processing.result import dataset_hash, make_result

    from .aided import run_terrain
    from .geometry import load_map

    path = Path(path)
    base = path.parent
    cfg, text = load_terrain_config(path)
    est_path = base / cfg.estimator
    est, est_text = load_config(est_path)
    if est.dataset is None:
        raise ConfigError(f"{est_path}: dataset: the estimator configuration names no dataset")
    ds_path = est_path.parent / est.dataset
    ds = read_dataset(ds_path)
    m = load_map(_map_spec(cfg, base), cfg.map_sigma)
    tr = run_terrain(est, ds, m, cfg.stream, cfg.options(), smooth_aided=est.filter.smoother)
    res = make_result(tr.aided, tr.smoothed, config_text=est_text + "\n# terrain\n" + text,
                      dataset_hash=dataset_hash(ds_path))
    res.write(Path(output))
    if cfg.fixes:
        write_dataset(base / cfg.fixes, Dataset(streams={tr.fixes.name: tr.fixes}))
    return tr, res
