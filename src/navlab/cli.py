"""The ``navlab`` command line: one sub-command per step of the processing chain, and
``oneclick`` for all of them."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import typer

from navlab.verify.cli import montecarlo_command


@contextmanager
def _progress(console: Any, label: str) -> Iterator[Callable[[str, float], None]]:
    """A transient progress bar on ``console``; yields ``progress(stage, fraction)``."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task(label, total=1.0)

        def progress(stage: str, frac: float) -> None:
            bar.update(task, completed=frac, description=f"{label}: {stage}")

        yield progress


def check_outputs_or_exit(**kw: Any) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input
    (:func:`navlab.outputs.check_outputs`): print why and exit with code 2."""
    from rich.markup import escape

    from navlab.outputs import OutputPathError, check_outputs

    try:
        check_outputs(**kw)
    except OutputPathError as exc:
        from rich.console import Console

        Console(stderr=True).print(f"[red]error:[/red] {escape(str(exc))}", highlight=False)
        raise typer.Exit(2) from None


def _scenario_file(scenario: str) -> Path | None:
    """The file a scenario argument names (a path, or a shipped scenario's file)."""
    from navlab.sim.scenario import shipped_scenarios

    return Path(scenario) if Path(scenario).is_file() else shipped_scenarios().get(scenario)


app = typer.Typer(
    name="navlab",
    help="navlab — simulate, filter and optimally smooth inertial navigation.",
    no_args_is_help=True,
    add_completion=False,
)


@app.command()
def demo(
    output: Path = typer.Option(Path("navlab-demo"), "-o", "--output",
                                help="Folder for the demo's files."),
) -> None:
    """Run the built-in demonstration on data navlab generates itself."""
    from navlab.demo import run_demo

    check_outputs_or_exit(dirs={"--output": output})
    run_demo(outdir=output)


@app.command()
def info(
    file: Path = typer.Argument(..., help="navlab dataset or result file (HDF5)."),
) -> None:
    """Summarise a dataset/result file: streams, kinds, counts, spans, rates, fields, truth."""
    from rich.console import Console

    from navlab.data import DatasetError, info_text
    from navlab.data.summary import styled

    try:
        text = info_text(file)
    except DatasetError as e:
        typer.echo(f"navlab info: {e}", err=True)
        raise typer.Exit(code=1) from None
    Console(highlight=False, soft_wrap=True).print(styled(text))


@app.command()
def simulate(
    scenario: str = typer.Argument(..., help="Scenario YAML file, or the name of a shipped one."),
    output: Path = typer.Option(..., "-o", "--output", help="Dataset file to write (HDF5)."),
    plots: Path | None = typer.Option(None, "--plots", help="Folder for truth/measurement plots."),
) -> None:
    """Simulate a scenario: trajectory, IMU and aiding sensors, written as a navlab dataset."""
    check_outputs_or_exit(files={"-o": output}, dirs={"--plots": plots},
                          inputs={"the scenario": _scenario_file(scenario)})
    from rich.console import Console

    from navlab.data import write_dataset
    from navlab.sim.run import simulate as run_simulation
    from navlab.sim.scenario import ScenarioError, load_scenario

    console = Console(stderr=True)
    try:
        scn, text = load_scenario(scenario)
    except ScenarioError as exc:
        console.print(f"[red]error:[/red] {exc}", markup=True, highlight=False)
        raise typer.Exit(2) from None
    with _progress(console, f"simulating {scn.name}") as progress:
        try:
            result = run_simulation(scn, text, progress=progress)
        except ValueError as exc:
            console.print(f"[red]error:[/red] {scenario}: {exc}", highlight=False)
            raise typer.Exit(2) from None
        progress("writing", 1.0)
        write_dataset(output, result.dataset)
    ds = result.dataset
    console.print(
        f"wrote {output}: {len(ds.streams)} streams, "
        f"{result.trajectory.duration:g} s of {scn.name!r}"
    )
    if plots is not None:
        from navlab.plots import save_simulation_plots

        paths = save_simulation_plots(ds.truth, ds.streams, plots, ds.truth.sensor_errors)
        console.print(f"plots: {', '.join(str(p) for p in paths)}")


@app.command()
def report(
    result: Path = typer.Argument(..., help="Estimator result file (HDF5, kind 'result')."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder for index.html and plots."),
    dataset: Path | None = typer.Option(None, "--dataset", help="Dataset: measurements, truth."),
    reference: str | None = typer.Option(
        None, "--reference", help="Dataset stream with positions to score against."
    ),
    title: str | None = typer.Option(None, "--title", help="Page title."),
) -> None:
    """HTML report of a result: NavLab plots, innovation and error statistics, summary.json."""
    from navlab.report import make_report, report_outputs

    check_outputs_or_exit(**report_outputs(output, result, dataset))
    from navlab.data import DatasetError

    try:
        files = make_report(result, output, dataset=dataset, reference=reference, title=title)
    except (DatasetError, OSError, KeyError, ValueError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        typer.echo(f"navlab report: {msg}", err=True)
        raise typer.Exit(code=1) from None
    typer.echo(f"wrote {files.index} ({len(files.plots)} plots) and {files.summary_json}")


@app.command()
def process(
    config: Path = typer.Argument(..., help="Estimator configuration (YAML)."),
    output: Path | None = typer.Option(None, "-o", "--output", help="Result file (HDF5)."),
) -> None:
    """Estimate: strapdown INS + Kalman filter + optimal smoother on a dataset."""
    from rich.console import Console

    from navlab.estimation.config import ConfigError, load_config
    from navlab.memory import check_estimator_memory
    from navlab.processing.pipeline import run_estimator
    from navlab.report.text import print_summary

    console = Console(stderr=True)
    try:
        cfg, text = load_config(config)
    except ConfigError as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    if output is not None:
        cfg = cfg.model_copy(update={"outputs": cfg.outputs.model_copy(
            update={"result": str(output.resolve())})})
    if not cfg.outputs.result:
        console.print("[red]error:[/red] no result file: give -o RESULT or outputs.result")
        raise typer.Exit(2)
    base = config.parent
    ds_path = base / cfg.dataset if cfg.dataset else None
    check_outputs_or_exit(
        files={"-o" if output is not None else "outputs.result": base / cfg.outputs.result,
               "outputs.csv": base / cfg.outputs.csv if cfg.outputs.csv else None},
        inputs={"the configuration": config, "the dataset": ds_path})
    with _progress(console, "estimating") as progress:
        try:
            check_estimator_memory(cfg, ds_path)  # before the estimator allocates its rows
            result = run_estimator(cfg, text, base_dir=config.parent, progress=progress)
        except (ValueError, KeyError, OSError) as exc:
            console.print(f"[red]error:[/red] {config}: {exc}", highlight=False)
            raise typer.Exit(2) from None
    truth = None
    if cfg.dataset:
        from navlab.data import read_dataset

        truth = read_dataset(config.parent / cfg.dataset, streams=[]).truth
    print_summary(result, truth, console=Console())
    console.print(f"wrote {cfg.outputs.result}")


@app.command()
def export(
    result: Path = typer.Argument(..., help="Result file (HDF5) from `navlab process`."),
    output: Path = typer.Option(..., "-o", "--output",
                                help="Output file: .csv, .kml, .geojson/.json or .sbet"),
    solution: str = typer.Option("smoother", "--solution", help="filter or smoother"),
    point: str = typer.Option("imu", "--point", help="imu, or a stream name (its lever arm)"),
) -> None:
    """Export a solution as CSV (fixed header), KML, GeoJSON or SBET."""
    check_outputs_or_exit(files={"-o": output}, inputs={"the result": result})
    from rich.console import Console

    from navlab.estimation.result import Result, export_csv
    from navlab.export import write_geojson, write_kml, write_sbet

    console = Console(stderr=True)
    writers = {".kml": write_kml, ".geojson": write_geojson, ".json": write_geojson,
               ".sbet": write_sbet}
    try:
        suffix = output.suffix.lower()
        if suffix != ".csv" and suffix not in writers:  # before reading anything
            raise ValueError(f"unknown output format {suffix!r}: use .csv, .kml, "
                             ".geojson/.json or .sbet")
        res = Result.read(result)
        if suffix == ".csv":
            export_csv(res, output, solution=solution, point=point)
        else:
            if point != "imu" and point not in res.lever_arms:
                raise KeyError(f"point {point!r} is neither 'imu' nor a lever-arm name; "
                               f"lever arms: {sorted(res.lever_arms)}")
            lever = None if point == "imu" else res.lever_arms[point]
            sol = res.solution(solution)
            writers[suffix](sol, output, p_BS_B=lever)
    except (ValueError, KeyError, OSError) as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    console.print(f"wrote {output} ({solution}, point {point})")


@app.command()
def oneclick(
    config: Path = typer.Argument(..., help="One-click configuration (YAML, docs/oneclick.md)."),
    outdir: Path | None = typer.Option(None, "-o", "--output",
                                       help="Output folder (default: outputs.dir)."),
    strict: bool = typer.Option(False, "--strict", help="Exit with code 1 on a RED verdict."),
) -> None:
    """Import → preproc → process → export → report, ending with a GREEN/RED verdict."""
    from rich.console import Console

    from navlab.oneclick import OneClickConfigError, OneClickError, load_oneclick, run_oneclick

    console = Console(stderr=True)
    try:
        cfg, text = load_oneclick(config)
    except OneClickConfigError as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    from navlab.oneclick.pipeline import oneclick_outputs, output_dir

    check_outputs_or_exit(**oneclick_outputs(cfg, config.parent, output_dir(
        cfg, config.parent, outdir), config=config))
    with _progress(console, f"one-click {cfg.name}") as progress:
        try:
            run = run_oneclick(cfg, text, base_dir=config.parent, outdir=outdir,
                               progress=progress)
        except (OneClickError, OSError) as exc:
            console.print(f"[red]error:[/red] {config}: {exc}", highlight=False)
            raise typer.Exit(2) from None
    out = Console(soft_wrap=True)
    out.print(f"one-click {cfg.name}: verdict criteria", highlight=False)
    for line in run.verdict.lines():
        out.print(line, highlight=False)
    for note in run.verdict.notes:
        out.print(f"[yellow]warning[/yellow] {note}", highlight=False)
    for role, path in run.files.items():
        out.print(f"{role:>8}: {path}", highlight=False)
    v = run.verdict
    colour = "green" if v.green else "red"
    why = "" if v.green else " — failed: " + "; ".join(c.name for c in v.failed)
    out.print(f"[bold {colour}]verdict: {v.light}[/]{why}", highlight=False)
    if strict and not v.green:
        raise typer.Exit(1)


app.command("montecarlo")(montecarlo_command)


@app.command("import")
def import_logs(
    source: Path = typer.Argument(..., help="A log file, or a YAML file with `inputs` (a "
                                  "one-click configuration works as it is)."),
    output: Path = typer.Option(..., "-o", "--output", help="Dataset file to write (HDF5)."),
    fmt: str | None = typer.Option(None, "--format", help="Format of a single log: a built-in "
                                   "text format, a column-map .yaml, rtklib_pos or nmea "
                                   "(default: from the name, .pos/.nmea)."),
    name: str | None = typer.Option(None, "--name", help="Stream name for a single log."),
    time_policy: list[str] | None = typer.Option(None, "--time-policy", help="Time repair "
                                                 "(repeatable): sort, drop_duplicates, …"),
) -> None:
    """Import raw logs into a navlab dataset: the one-click import step alone."""
    from rich.console import Console
    from rich.markup import escape

    from navlab.oneclick.dataset_import import import_dataset
    from navlab.oneclick.notes import OneClickError

    console = Console(stderr=True, soft_wrap=True)
    try:
        ds, notes = import_dataset(source, output, fmt=fmt, name=name,
                                   time_policy=time_policy or None)
    except (OneClickError, OSError, ValueError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False)
        raise typer.Exit(2) from None
    for note in notes:
        console.print(f"[yellow]warning[/yellow] {escape(str(note))}", highlight=False)
    for s in ds.streams.values():
        t0, t1 = (float(s.t[0]), float(s.t[-1])) if len(s.t) else (float("nan"),) * 2
        console.print(escape(f"{s.name:>18}  {s.kind:<14} {len(s.t):>8} samples  "
                             f"t {t0:.3f} … {t1:.3f} s"), highlight=False)
    console.print(escape(f"wrote {output}: {len(ds.streams)} stream(s)"), highlight=False)


@app.command()
def version() -> None:
    """Print the navlab version."""
    from navlab import __version__

    typer.echo(__version__)


if __name__ == "__main__":  # pragma: no cover
    app()
