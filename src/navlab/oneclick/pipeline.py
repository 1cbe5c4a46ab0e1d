"""``run_oneclick``: import → preproc → process (filter + smoother) → export → report →
verdict, from one configuration (docs/oneclick.md)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from navlab import nvector as nv
from navlab.data import Dataset, Provenance, Stream, write_dataset
from navlab.errors import InputError
from navlab.memory import check_estimator_memory
from navlab.oneclick.config import InitPositionConfig, OneClickConfig, load_oneclick
from navlab.oneclick.importing import import_inputs
from navlab.oneclick.notes import OneClickError
from navlab.oneclick.preprocess import preprocess
from navlab.oneclick.verdict import Verdict, compute_verdict
from navlab.outputs import OutputPathError, atomic_write_text, check_outputs
from navlab.processing.config import ConfigError, EstimatorConfig, load_config
from navlab.rotations import zyx2R

__all__ = ["OneClickRun", "estimator_config", "initial_position", "oneclick_outputs",
           "output_dir", "run_oneclick", "run_oneclick_file"]

Progress = Callable[[str, float], None]


@dataclass
class OneClickRun:
    """What :func:`run_oneclick` produced: the pre-processed ``dataset``, the estimator
    ``result``, the ``verdict``, the files written (by role), the step reports, the
    effective estimator configuration and the wall-clock time per stage [s]."""

    dataset: Dataset
    result: Any
    verdict: Verdict
    files: dict[str, Path] = field(default_factory=dict)
    reports: list[Any] = field(default_factory=list)
    estimator: EstimatorConfig | None = None
    timing: dict[str, float] = field(default_factory=dict)


def _nearest(s: Stream, field_name: str, t0: float, max_dt: float, key: str) -> int:
    t = np.asarray(s.t, dtype=float)
    ok = np.isfinite(np.asarray(s.fields[field_name], dtype=float)).all(axis=1)
    if s.quality is not None:
        ok &= np.asarray(s.quality) != 0
    if not ok.any():
        raise OneClickError(f"{key}: stream {s.name!r} has no valid sample")
    idx = np.flatnonzero(ok)
    i = int(idx[np.argmin(np.abs(t[idx] - t0))])
    if abs(t[i] - t0) > max_dt:
        raise OneClickError(f"{key}: the valid sample of {s.name!r} nearest to the start "
                            f"t0 = {t0:.3f} s is {t[i] - t0:+.3f} s away (init_position.max_dt = "
                            f"{max_dt:g})")
    return i


def initial_position(ip: InitPositionConfig, streams: dict[str, Stream], t0: float,
                     roll: float, pitch: float, yaw: float,
                     imu: Stream | None = None) -> dict[str, Any]:
    """``init`` entries (``lat``, ``lon``, ``height`` and, with a velocity stream, ``v_EB_N``;
    SI) of the body origin from the fix nearest to ``t0`` [s]: the fix is the
    sensor point S, so ``p_EB_E = p_ES_E − R_EN R_NB p_BS_B`` with the attitude (roll, pitch,
    yaw [rad]); the velocity ``v_EB_N = R_ENᵀ v_ES_E − R_NB (ω_EB_B × p_BS_B)`` with the body
    rate ``ω_EB_B = ω_IB_B − R_BN ω_IE_N`` of the ``imu`` increment holding the velocity's time
    (without ``imu``: ω × l neglected)."""
    for key, name in (("init_position.stream", ip.stream),
                      ("init_position.velocity_stream", ip.velocity_stream)):
        if name is not None and name not in streams:
            raise OneClickError(f"{key}: no stream {name!r}; streams: "
                                f"{', '.join(sorted(streams))}")
    g = streams[ip.stream]
    if "p_ES_E" not in g.fields:
        raise OneClickError(f"init_position.stream: {ip.stream!r} (kind {g.kind!r}) has no "
                            "ECEF position p_ES_E")
    i = _nearest(g, "p_ES_E", t0, ip.max_dt, "init_position.stream")
    p_ES_E = np.asarray(g.fields["p_ES_E"][i], dtype=float)
    n_ES_E, _ = nv.p_EB_E2n_EB_E(p_ES_E)
    p_EB_E = p_ES_E - nv.n_E2R_EN(n_ES_E) @ zyx2R(yaw, pitch, roll) @ np.asarray(g.p_BS_B)
    n_EB_E, z_EB = nv.p_EB_E2n_EB_E(p_EB_E)
    lat, lon = nv.n_E2lat_lon(n_EB_E)
    out: dict[str, Any] = {"lat": float(lat), "lon": float(lon), "height": float(-z_EB)}
    if ip.velocity_stream is not None:
        v = streams[ip.velocity_stream]
        j = _nearest(v, "v_ES_E", t0, ip.max_dt, "init_position.velocity_stream")
        R_EN = nv.n_E2R_EN(n_EB_E)
        v_N = R_EN.T @ np.asarray(v.fields["v_ES_E"][j], dtype=float)
        if imu is not None:
            from navlab.processing.initial import lever_arm_velocity_N

            v_N = v_N - lever_arm_velocity_N(imu, float(v.t[j]), zyx2R(yaw, pitch, roll), R_EN,
                                             v.p_BS_B)
        out["v_EB_N"] = tuple(float(x) for x in v_N)
    return out


def estimator_config(cfg: OneClickConfig, base_dir: str | Path, streams: dict[str, Stream]
                     ) -> tuple[EstimatorConfig, str]:
    """The estimator configuration to run: ``cfg.estimator`` (inline or its file) with the
    initial position filled by ``cfg.init_position``; returns it and its YAML text."""
    if isinstance(cfg.estimator, str):
        try:
            est, _ = load_config(Path(base_dir) / cfg.estimator)
        except ConfigError as e:
            raise OneClickError(f"estimator: {e}") from None
    else:
        est = cfg.estimator
    if cfg.init_position is not None:
        ini = est.init
        if ini.mode not in ("given", "alignment"):
            raise OneClickError(f"init_position: only for estimator init.mode 'given' or "
                                f"'alignment', not {ini.mode!r} (it finds its start itself)")
        imu = streams.get(est.imu.stream)
        if imu is None:
            raise OneClickError(f"estimator.imu.stream: no stream {est.imu.stream!r}; streams: "
                                f"{', '.join(sorted(streams))}")
        t0 = ini.t0 if ini.t0 is not None else float(imu.t[0] - imu.fields["dt"][0])
        upd = initial_position(cfg.init_position, streams, t0, ini.roll, ini.pitch,
                               ini.yaw or 0.0, imu)
        if ini.mode != "given":
            upd.pop("v_EB_N", None)
        est = est.model_copy(update={"init": ini.model_copy(update=upd)})
    text = yaml.safe_dump(est.model_dump(mode="json"), sort_keys=False)
    return est, text


def _export(res: Any, cfg: OneClickConfig, out: Path) -> dict[str, Path]:
    from navlab.export import export_csv, write_geojson, write_kml, write_sbet

    o = cfg.outputs
    which = o.solution if res.smoother is not None else "filter"
    lever = None
    if o.point != "imu":
        if o.point not in res.lever_arms:
            raise OneClickError(f"outputs.point: {o.point!r} is neither 'imu' nor a stream "
                                f"with a lever arm ({', '.join(sorted(res.lever_arms))})")
        lever = res.lever_arms[o.point]
    stem = f"{cfg.name}_{which}"
    files = {}
    for fmt in o.formats:
        path = out / f"{stem}.{fmt}"
        if fmt == "csv":
            export_csv(res, path, solution=which, point=o.point)
        else:
            writer = {"kml": write_kml, "geojson": write_geojson, "sbet": write_sbet}[fmt]
            writer(res.solution(which), path, p_BS_B=lever)
        files[fmt] = path
    return files


def output_dir(cfg: OneClickConfig, base_dir: str | Path, outdir: str | Path | None = None
               ) -> Path:
    """The output folder: ``outdir``, else ``outputs.dir`` relative to ``base_dir``, else
    ``<name>_oneclick`` in the current folder (a shipped configuration never writes into the
    package)."""
    if outdir is not None:
        return Path(outdir)
    return Path(base_dir) / cfg.outputs.dir if cfg.outputs.dir else Path(f"{cfg.name}_oneclick")


def oneclick_outputs(cfg: OneClickConfig, base_dir: str | Path, out: str | Path,
                     config: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """What :func:`run_oneclick` writes into ``out`` and reads (relative to ``base_dir``; and
    the ``config`` file), as :func:`navlab.outputs.check_outputs` arguments, labelled by
    configuration key."""
    base, out, o = Path(base_dir), Path(out), cfg.outputs
    inputs: dict[str, Any] = {"the configuration": config}
    for name, inp in cfg.inputs.items():
        inputs[f"inputs.{name}.file"] = base / inp.file
        if isinstance(inp.format, str) and Path(inp.format).suffix.lower() in (".yaml", ".yml",
                                                                              ".json"):
            inputs[f"inputs.{name}.format"] = base / inp.format
    if cfg.preproc.outages is not None and cfg.preproc.outages.file:
        inputs["preproc.outages.file"] = base / cfg.preproc.outages.file
    if isinstance(cfg.estimator, str):
        inputs["estimator"] = base / cfg.estimator
    files: dict[str, Any] = {"outputs.dataset": out / o.dataset if o.dataset else None,
                             "outputs.result": out / o.result, "verdict": out / "verdict.json"}
    for which in dict.fromkeys((o.solution, "filter")):  # the smoother may be off
        files.update({f"outputs.formats ({which} {fmt})": out / f"{cfg.name}_{which}.{fmt}"
                      for fmt in o.formats})
    dirs: dict[str, Any] = {"outputs.dir": out}
    if o.report:
        dirs["outputs.report"] = out / o.report
        files.update({f"outputs.report ({n})": out / o.report / n
                      for n in ("index.html", "summary.json")})
    return {"files": files, "dirs": dirs, "inputs": inputs}


def run_oneclick(cfg: OneClickConfig, config_text: str = "", *, base_dir: str | Path = ".",
                 outdir: str | Path | None = None, progress: Progress | None = None
                 ) -> OneClickRun:
    """Run the whole chain of ``cfg`` (inputs relative to ``base_dir``) and write its outputs
    into ``outdir`` (default: ``outputs.dir`` relative to ``base_dir``, or ``<name>_oneclick``
    in the current folder, so a shipped configuration never writes into the package).
    ``progress(stage, fraction)`` reports the overall progress."""
    from navlab.processing.pipeline import run_estimator
    from navlab.report import make_report

    base = Path(base_dir)
    out = output_dir(cfg, base, outdir)
    try:  # before any work: no output over an input, every output writable
        check_outputs(**oneclick_outputs(cfg, base, out))
    except OutputPathError as e:
        raise OneClickError(str(e)) from None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OneClickError(f"outputs.dir: cannot create {out}: {e.strerror or e}") from None
    timing: dict[str, float] = {}
    tic = time.perf_counter()

    def stage(name: str, frac: float) -> None:
        if progress is not None:
            progress(name, frac)

    def lap(name: str) -> None:
        nonlocal tic
        now = time.perf_counter()
        timing[name] = now - tic
        tic = now

    stage("import", 0.0)
    streams, time_reports, notes = import_inputs(cfg, base)
    lap("import")
    stage("preproc", 0.05)
    streams, reports, more = preprocess(cfg, streams, base)
    notes += more
    reports = [*time_reports.values(), *reports]
    est, est_text = estimator_config(cfg, base, streams)
    ds = Dataset(streams=streams, meta={"oneclick": cfg.name},
                 provenance=Provenance(config_text=config_text))
    files: dict[str, Path] = {}
    if cfg.outputs.dataset:
        files["dataset"] = write_dataset(out / cfg.outputs.dataset, ds)
    lap("preproc")
    est = est.model_copy(update={
        "dataset": str(files["dataset"].resolve()) if "dataset" in files else None,
        "outputs": est.outputs.model_copy(update={"result": None, "csv": None})})
    stage("filter", 0.1)
    try:
        check_estimator_memory(est, ds)
        res = run_estimator(est, f"{config_text}\n# --- estimator configuration as run ---\n"
                                 f"{est_text}", base_dir=out, dataset=ds,
                            progress=lambda s, f: stage(s, 0.1 + 0.6 * f if s == "filter"
                                                        else 0.7))
    except (ValueError, KeyError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        raise OneClickError(f"estimator: {msg}") from None
    lap("estimator")
    verdict = compute_verdict(res, notes, cfg.verdict)  # on the filter's own clock
    if cfg.outputs.clock is not None:
        try:
            res = res.on_clock(cfg.outputs.clock)
        except InputError as e:
            raise OneClickError(f"outputs.{e}") from None
    stage("export", 0.75)
    files["result"] = res.write(out / cfg.outputs.result)
    files.update(_export(res, cfg, out))
    lap("export")
    files["verdict"] = out / "verdict.json"
    atomic_write_text(files["verdict"], json.dumps(verdict.as_dict(), indent=2,
                                                   allow_nan=False) + "\n")
    if cfg.outputs.report:
        stage("report", 0.8)
        ref = cfg.outputs.report_reference
        if ref is not None and ref not in ds.streams:
            raise OneClickError(f"outputs.report_reference: no stream {ref!r}; streams: "
                                f"{', '.join(sorted(ds.streams))}")
        rep = make_report(res, out / cfg.outputs.report, dataset=ds, reference=ref,
                          title=f"navlab one-click: {cfg.name}", verdict=verdict.as_dict())
        files["report"] = rep.index
        files["summary"] = rep.summary_json
        lap("report")
    stage("done", 1.0)
    return OneClickRun(ds, res, verdict, files, reports, est, timing)


def run_oneclick_file(path: str | Path, outdir: str | Path | None = None,
                      progress: Progress | None = None) -> OneClickRun:
    """:func:`run_oneclick` of a configuration file (inputs relative to its folder)."""
    cfg, text = load_oneclick(path)
    return run_oneclick(cfg, text, base_dir=Path(path).parent, outdir=outdir,
                        progress=progress)

