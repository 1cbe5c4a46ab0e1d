"""``make_report``: the HTML result report (``index.html``, PNG plots, ``summary.json``)."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navlab.errors import InputError
from navlab.outputs import atomic_write_text, check_outputs
from navlab.plots import results as rp
from navlab.plots.ins import free_inertial
from navlab.plots.lines import time_axis
from navlab.plots.quantities import stream_kinds
from navlab.plots.style import reused_figures
from navlab.plots.truth import BlockTruth, block_truth
from navlab.report.errors import NavErrors, reference_errors, truth_errors
from navlab.report.html import render_html
from navlab.report.summary import summarize


@dataclass
class ReportFiles:
    """What :func:`make_report` wrote: the page, the summary and every plot (in page order)."""

    index: Path
    summary_json: Path
    plots: list[Path] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)


def _key(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def sensor_truth(block: str, dataset: Any) -> BlockTruth | None:
    """The true value of an estimated block in ``dataset``'s truth (``None``: none);
    :func:`navlab.plots.truth.block_truth`."""
    return block_truth(block, dataset)


def _load(result: Any, dataset: Any) -> tuple[Any, Any, bool | None]:
    """Read what was given as paths; the third value says whether the dataset file is the one
    the result was computed from (``None``: not known)."""
    from navlab.data import FormatError, read_dataset
    from navlab.processing.result import Result, dataset_hash

    if isinstance(result, (str, Path)):
        result = Result.read(result)
    match = None
    if isinstance(dataset, (str, Path)):
        if result.dataset_hash:
            match = dataset_hash(dataset) == result.dataset_hash
        path, dataset = dataset, read_dataset(dataset)
        if dataset.kind != "dataset":
            raise FormatError(f"is a {dataset.kind!r} file, not a dataset (the dataset goes "
                              "with --dataset, the result first)", file=path)
    return result, dataset, match


def report_outputs(out_dir: str | Path, result: Any = None, dataset: Any = None
                   ) -> dict[str, dict[str, Any]]:
    """What :func:`make_report` writes and reads, as :func:`navlab.outputs.check_outputs`
    arguments (``result``/``dataset`` count as inputs when they are paths)."""
    out = Path(out_dir)
    return {"dirs": {"report folder": out},
            "files": {f"report {n}": out / n for n in ("index.html", "summary.json")},
            "inputs": {k: v for k, v in (("the result", result), ("the --dataset", dataset))
                       if isinstance(v, str | Path)}}


def _plots(result: Any, dataset: Any, truth: Any, streams: dict[str, Any],
           errors: dict[str, NavErrors], out: Path
           ) -> tuple[list[tuple[str, str, str]], list[Path]]:
    """Write the report's plots into ``out``: ([(section, file name, caption)], paths), in
    page order."""
    figs: list[tuple[str, str, str]] = []
    plots: list[Path] = []

    def add(section: str, fname: str, caption: str, fn, *a, **kw) -> None:
        plots.append(fn(*a, path=out / fname, **kw))
        figs.append((section, fname, caption))

    time = time_axis(float(result.filter.t[0]), streams)
    kinds = stream_kinds(result, dataset)
    ins = free_inertial(result, dataset) if dataset is not None else None
    nav = "Navigation solution"
    ins_cap = "; magenta: the navigation equations alone from the start" if ins else ""
    add(nav, "track.png", f"Horizontal track over the position measurements{ins_cap}",
        rp.plot_track, result, truth, streams, ins=ins)
    add(nav, "position.png", f"North/east from the start and height vs time{ins_cap}",
        rp.plot_position, result, truth, streams=streams, ins=ins, time=time)
    add(nav, "velocity.png", f"Velocity north/east/down{ins_cap}", rp.plot_velocity, result,
        truth, streams=streams, ins=ins, time=time)
    add(nav, "attitude.png", f"Roll, pitch, yaw (unwrapped){ins_cap}", rp.plot_attitude,
        result, truth, streams=streams, ins=ins, time=time)
    add("Uncertainty", "sigma.png", "σ of position, velocity and attitude (filter, smoother)",
        rp.plot_sigma, result, time=time)
    if errors:
        ref = next(iter(errors.values())).reference
        sec = f"Errors vs {ref}"
        add(sec, "error_position.png", "Position error N/E/D with ±σ", rp.plot_errors, errors,
            "position", time=time)
        if all(e.dv_N is not None for e in errors.values()):
            add(sec, "error_velocity.png", "Velocity error N/E/D with ±σ", rp.plot_errors,
                errors, "velocity", time=time)
            add(sec, "error_attitude.png", "Attitude error with ±σ", rp.plot_errors, errors,
                "attitude", time=time)
    for block in sorted(result.filter.sensors):
        tr = block_truth(block, dataset) if truth is not None else None
        stream = block.rpartition(".")[0]
        cap = f"Estimated {block} with ±σ" + (" and its true value" if tr else "")
        add("Sensor errors", f"sensor_{_key(block)}.png", cap, rp.plot_sensor_errors, result,
            block, tr, kind=kinds.get(stream), time=time)
    for stream in sorted(result.innovations):
        add("Innovations", f"innovations_{_key(stream)}.png",
            f"Innovations of {stream} with ±3σ from S; rejected marked ×",
            rp.plot_innovations, result, stream, kind=kinds.get(stream), time=time)
    return figs, plots


def make_report(result: Any, out_dir: str | Path, dataset: Any = None,
                reference: str | None = None, title: str | None = None,
                verdict: dict[str, Any] | None = None) -> ReportFiles:
    """Write the report of ``result`` (a ``Result`` or its file) into ``out_dir``.

    ``dataset`` (a ``Dataset`` or its file, optional) supplies the position measurements for
    the track, the truth (error-vs-σ plots and statistics, true sensor errors) and reference
    streams. ``reference``: name of a dataset stream with ECEF positions to score against
    instead of the truth (position errors only, at the stream's lever arm). ``verdict``: a
    one-click verdict (``navlab.oneclick.Verdict.as_dict()``), shown first on the page and
    stored as ``summary["verdict"]``. Output paths are checked first
    (:func:`report_outputs`); every file is written atomically."""
    check_outputs(**report_outputs(out_dir, result, dataset))
    result, dataset, match = _load(result, dataset)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OSError(f"{out}: cannot create the report folder: {e.strerror or e}") from None
    truth = getattr(dataset, "truth", None) if dataset is not None else None
    streams = dict(getattr(dataset, "streams", {}) or {}) if dataset is not None else {}
    sols = {"filter": result.filter}
    if result.smoother is not None:
        sols["smoother"] = result.smoother

    errors: dict[str, NavErrors] = {}
    if reference is not None:
        if dataset is None:
            raise InputError(f"reference {reference!r}: the reference stream is read from the "
                             "dataset; give it (--dataset)")
        if reference not in streams:
            raise InputError(f"reference: no stream {reference!r} in the dataset; streams are "
                             f"{sorted(streams)}")
        for k, s in sols.items():
            errors[k] = reference_errors(s, streams[reference], name=reference)
    elif truth is not None:
        for k, s in sols.items():
            e = truth_errors(s, truth)
            if e.t.size:
                errors[k] = e

    with reused_figures():  # one figure per layout, cleared and drawn again
        figs, plots = _plots(result, dataset, truth, streams, errors, out)

    summary = summarize(result, errors, title=title or "navlab result report")
    summary["dataset_matches_result"] = match
    summary["plots"] = [f for _, f, _ in figs]
    if verdict is not None:
        summary["verdict"] = verdict
    js = atomic_write_text(out / "summary.json",
                           json.dumps(summary, indent=2, allow_nan=False) + "\n")
    index = atomic_write_text(out / "index.html", render_html(summary, figs))
    return ReportFiles(index, js, plots, summary)
