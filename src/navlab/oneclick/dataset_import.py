"""``navlab import``: raw logs → a navlab dataset, the one-click import step alone.

The source is either one log file with its format (a built-in text format, a column-map YAML
file, ``rtklib_pos`` or ``nmea``; guessed from ``.pos``/``.nmea`` names) or a YAML file whose
``inputs`` (and ``preproc.time_policy``/``gap_factor``) say what to read — a whole one-click
configuration works as it is, its other sections are not used. Nothing is pre-processed
beyond the time policy: the dataset holds the streams as imported, with every repair in its
streams' ``params`` and the notes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, ValidationError

from navlab.data import Dataset, Provenance, write_dataset
from navlab.io import FORMATS, load_format
from navlab.oneclick.config import IMPORTERS, InputConfig, PreprocConfig, _Strict
from navlab.oneclick.importing import import_inputs
from navlab.oneclick.notes import Note, OneClickError
from navlab.outputs import OutputPathError, check_outputs
from navlab.schema import format_validation_errors
from navlab.yamlfile import load_yaml

__all__ = ["ImportConfig", "guess_format", "import_dataset", "load_import"]

_COMPRESSED = (".gz", ".xz", ".bz2")


class ImportConfig(_Strict):
    """What ``navlab import`` reads: ``inputs`` and ``preproc`` as in a one-click configuration
    (docs/oneclick.md); the one-click sections ``init_position``, ``estimator``, ``outputs``,
    ``verdict`` may be present and are not used."""

    name: str = "import"
    description: str = ""
    inputs: dict[str, InputConfig] = Field(min_length=1)
    preproc: PreprocConfig = Field(default_factory=PreprocConfig)
    init_position: Any = None
    estimator: Any = None
    outputs: Any = None
    verdict: Any = None


def guess_format(path: Path) -> str | None:
    """The importer of a log from its name (``.pos`` → ``rtklib_pos``, ``.nmea``/``.nma`` →
    ``nmea``; a compression suffix is looked through), or None."""
    name = path.name.lower()
    for suffix in _COMPRESSED:
        name = name.removesuffix(suffix)
    return {".pos": "rtklib_pos", ".nmea": "nmea", ".nma": "nmea"}.get(Path(name).suffix)


def _validate(data: Any, source: str, base_dir: Path) -> ImportConfig:
    if not isinstance(data, dict):
        raise OneClickError(f"{source}: an import configuration is a mapping of keys, got "
                            f"{type(data).__name__}")
    try:
        return ImportConfig.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise OneClickError(format_validation_errors(exc, source, "import configuration",
                                                     "docs/oneclick.md")) from None


def load_import(source: str | Path, *, fmt: str | None = None, name: str | None = None,
                time_policy: str | list[str] | None = None
                ) -> tuple[ImportConfig, Path, str]:
    """``(configuration, base folder, its text)`` for ``source``: a YAML configuration, or
    one log file read with ``fmt`` (default: guessed from the name) into stream ``name``."""
    path = Path(source)
    is_yaml = path.suffix.lower() in (".yaml", ".yml")
    if is_yaml and fmt is None:
        try:
            text = path.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise OneClickError(f"{path}: cannot read the configuration ({exc.strerror})"
                                ) from None
        try:
            data = load_yaml(text)
        except yaml.YAMLError as exc:
            raise OneClickError(f"{path}: not valid YAML: {exc}") from None
        cfg = _validate(data, str(path), path.parent)
        if time_policy is not None:
            cfg = cfg.model_copy(update={"preproc": cfg.preproc.model_copy(
                update={"time_policy": time_policy})})
        return cfg, path.parent, text
    fmt = fmt or guess_format(path)
    if fmt is None:
        raise OneClickError(f"{path}: cannot tell the format from the name; give --format (a "
                            f"built-in text format: {', '.join(FORMATS)}; {IMPORTERS[0]}; "
                            f"{IMPORTERS[1]}; or a column-map .yaml file)")
    if fmt in FORMATS:
        name = name or FORMATS[fmt]["name"]
    elif fmt in IMPORTERS:
        name = name or "gnss"
    else:  # a column-map file, relative to the current folder
        fmt = str(Path(fmt).resolve())
        if name is None:
            try:
                name = load_format(fmt).name
            except (ValueError, OSError) as exc:
                raise OneClickError(f"--format {fmt}: {exc}") from None
    inp: dict[str, Any] = {"file": path.name, "format": fmt}
    if time_policy is not None:
        inp["time_policy"] = time_policy
    data = {"name": path.name, "inputs": {name: inp}}
    return _validate(data, str(path), path.parent), path.parent, \
        yaml.safe_dump(data, sort_keys=False)


def _refuse_overwrite(output: Path, source: Path, cfg: ImportConfig, base: Path) -> None:
    """Stop before reading anything if the output would replace an input (a log, a
    column-map file or the configuration) or cannot be written
    (:func:`navlab.outputs.check_outputs`)."""
    inputs = {f"inputs.{k}": base / inp.file for k, inp in cfg.inputs.items()}
    inputs |= {f"inputs.{k}.format": base / inp.format for k, inp in cfg.inputs.items()
               if isinstance(inp.format, str) and (base / inp.format).is_file()}
    inputs["the configuration"] = source
    if isinstance(cfg.estimator, str):
        inputs["estimator"] = base / cfg.estimator
    if cfg.preproc.outages is not None and cfg.preproc.outages.file:
        inputs["preproc.outages.file"] = base / cfg.preproc.outages.file
    try:
        check_outputs(files={"-o": output}, inputs=inputs)
    except OutputPathError as e:
        raise OneClickError(str(e)) from None


def import_dataset(source: str | Path, output: str | Path, *, fmt: str | None = None,
                   name: str | None = None, time_policy: str | list[str] | None = None
                   ) -> tuple[Dataset, list[Note]]:
    """Read ``source`` (see :func:`load_import`) and write the streams to the dataset
    ``output`` (atomically); returns the dataset and the notes (repairs)."""
    cfg, base, text = load_import(source, fmt=fmt, name=name, time_policy=time_policy)
    output = Path(output)
    _refuse_overwrite(output, Path(source), cfg, base)
    streams, _, notes = import_inputs(cfg, base)  # type: ignore[arg-type]
    files = [str((base / inp.file).resolve()) for inp in cfg.inputs.values()]
    meta: dict[str, Any] = {"import": cfg.name}
    if notes:
        meta["import_notes"] = [str(n) for n in notes]
    ds = Dataset(streams=streams, meta=meta,
                 provenance=Provenance(config_text=text, source_files=files,
                                       command="navlab import"))
    write_dataset(output, ds)
    return ds, notes
