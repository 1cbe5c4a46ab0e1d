"""The ``navlab`` command line: one sub-command per step of the processing chain, and
``oneclick`` for all of them.

Errors (``navlab.errors``, ``docs/cli.md``): an input error — a bad configuration key, scenario
value, data file or path — prints one message naming the file and key and exits with code 2; any
other exception is a bug in navlab and prints its traceback and a request to report it (exit
code 1). User text is printed with rich markup escaped, so ``[nan nan nan]`` stays visible.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperGroup

from navlab.errors import (
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    InputError,
    about,
    input_message,
)


def _stderr() -> Any:
    from rich.console import Console

    return Console(stderr=True, soft_wrap=True, highlight=False)


def print_error(message: str, console: Any = None) -> None:
    """``error: <message>`` on stderr, the message printed literally (markup escaped)."""
    from rich.markup import escape

    (console or _stderr()).print(f"[red]error:[/red] {escape(message)}")


def _internal_error(exc: BaseException) -> None:
    from navlab import __version__

    traceback.print_exception(exc, file=sys.stderr)
    sys.stderr.write(
        f"navlab {__version__}: internal error ({type(exc).__name__}) — this is a bug in "
        "navlab, not a problem with your input. Please report it to the navlab developers "
        "with the command line, the traceback above and, if you can, the input files.\n")


class NavlabGroup(TyperGroup):
    """The command group: input errors (:func:`navlab.errors.input_message`) become one message
    and exit code 2, every other exception (a bug) its traceback, "please report" and exit
    code 1; Ctrl-C exits with 130."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except (typer.Exit, typer.Abort, typer.TyperException):
            raise
        except KeyboardInterrupt:
            _stderr().print("interrupted")
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except Exception as exc:
            message = input_message(exc)
            if message is None:
                _internal_error(exc)
                raise typer.Exit(EXIT_INTERNAL) from None
            print_error(message)
            raise typer.Exit(EXIT_INPUT) from None


def _literal(text: Any) -> str:
    from rich.markup import escape

    return escape(str(text))


@contextmanager
def _progress(console: Any, label: str) -> Iterator[Callable[[str, float], None]]:
    """A transient progress bar on ``console``; yields ``progress(stage, fraction)``."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}", markup=False), BarColumn(),
                  TimeElapsedColumn(), console=console, transient=True) as bar:
        task = bar.add_task(label, total=1.0)

        def progress(stage: str, frac: float) -> None:
            bar.update(task, completed=frac, description=f"{label}: {stage}")

        yield progress


def check_outputs_or_exit(**kw: Any) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input
    (:func:`navlab.outputs.check_outputs`): print why and exit with code 2."""
    from navlab.outputs import OutputPathError, check_outputs

    try:
        check_outputs(**kw)
    except OutputPathError as exc:
        print_error(str(exc))
        raise typer.Exit(EXIT_INPUT) from None


def _scenario_file(scenario: str) -> Path | None:
    """The file a scenario argument names (a path, or a shipped scenario's file)."""
    from navlab.sim.scenario import shipped_scenarios

    return Path(scenario) if Path(scenario).is_file() else shipped_scenarios().get(scenario)


app = typer.Typer(
    name="navlab",
    help="navlab — simulate, filter and optimally smooth inertial navigation.",
    no_args_is_help=True,
    add_completion=False,
    cls=NavlabGroup,
    pretty_exceptions_enable=False,
    epilog="Exit codes: 0 success; 2 usage or input error (the message names the file and "
           "key); 1 internal error (a bug: please report it) or a failed --strict check. "
           "See docs/cli.md.",
)


def _print_version(value: bool) -> None:
    if value:
        from navlab import __version__

        typer.echo(f"navlab {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                 help="Print the navlab version and exit."),
) -> None:
    """navlab — simulate, filter and optimally smooth inertial navigation."""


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

    from navlab.data import info_text
    from navlab.data.summary import styled

    Console(highlight=False, soft_wrap=True).print(styled(info_text(file)))


@app.command()
def simulate(
    scenario: str = typer.Argument(..., help="Scenario YAML file, or the name of a shipped one."),
    output: Path = typer.Option(..., "-o", "--output", help="Dataset file to write (HDF5)."),
    plots: Path | None = typer.Option(None, "--plots", help="Folder for truth/measurement plots."),
) -> None:
    """Simulate a scenario: trajectory, IMU and aiding sensors, written as a navlab dataset."""
    check_outputs_or_exit(files={"-o": output}, dirs={"--plots": plots},
                          inputs={"the scenario": _scenario_file(scenario)})
    from navlab.data import write_dataset
    from navlab.sim.run import simulate as run_simulation
    from navlab.sim.scenario import load_scenario

    console = _stderr()
    scn, text = load_scenario(scenario)
    with _progress(console, f"simulating {scn.name}") as progress:
        with about(scenario):
            result = run_simulation(scn, text, progress=progress)
        progress("writing", 1.0)
        write_dataset(output, result.dataset)
    ds = result.dataset
    console.print(_literal(
        f"wrote {output}: {len(ds.streams)} streams, "
        f"{result.trajectory.duration:g} s of {scn.name!r}"
    ))
    if plots is not None:
        from navlab.plots import save_simulation_plots

        paths = save_simulation_plots(ds.truth, ds.streams, plots, ds.truth.sensor_errors)
        console.print(_literal(f"plots: {', '.join(str(p) for p in paths)}"))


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
    files = make_report(result, output, dataset=dataset, reference=reference, title=title)
    typer.echo(f"wrote {files.index} ({len(files.plots)} plots) and {files.summary_json}")


@app.command()
def process(
    config: Path = typer.Argument(..., help="Estimator configuration (YAML)."),
    output: Path | None = typer.Option(None, "-o", "--output", help="Result file (HDF5)."),
) -> None:
    """Estimate: strapdown INS + Kalman filter + optimal smoother on a dataset."""
    from rich.console import Console

    from navlab.memory import check_estimator_memory
    from navlab.processing.config import ConfigError, load_config
    from navlab.processing.pipeline import run_estimator
    from navlab.report.text import print_summary

    console = _stderr()
    cfg, text = load_config(config)
    if output is not None:
        cfg = cfg.model_copy(update={"outputs": cfg.outputs.model_copy(
            update={"result": str(output.resolve())})})
    if not cfg.outputs.result:
        raise ConfigError(f"{config}: outputs.result: no result file: give -o RESULT or "
                          "outputs.result")
    base = config.parent
    ds_path = base / cfg.dataset if cfg.dataset else None
    check_outputs_or_exit(
        files={"-o" if output is not None else "outputs.result": base / cfg.outputs.result,
               "outputs.csv": base / cfg.outputs.csv if cfg.outputs.csv else None},
        inputs={"the configuration": config, "the dataset": ds_path})
    with _progress(console, "estimating") as progress, about(config):
        check_estimator_memory(cfg, ds_path)  # before the estimator allocates its rows
        result = run_estimator(cfg, text, base_dir=config.parent, progress=progress)
    truth = None
    if cfg.dataset:
        from navlab.data import read_dataset

        truth = read_dataset(config.parent / cfg.dataset, streams=[]).truth
    print_summary(result, truth, console=Console())
    console.print(_literal(f"wrote {cfg.outputs.result}"))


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

    from navlab.export import export_csv, write_geojson, write_kml, write_sbet
    from navlab.processing.result import Result

    writers = {".kml": write_kml, ".geojson": write_geojson, ".json": write_geojson,
               ".sbet": write_sbet}
    suffix = output.suffix.lower()
    if suffix != ".csv" and suffix not in writers:  # before reading anything
        raise InputError(f"{output}: unknown output format {suffix or '(no suffix)'!r}: use "
                         ".csv, .kml, .geojson/.json or .sbet")
    if solution not in ("filter", "smoother"):
        raise InputError(f"--solution must be 'filter' or 'smoother', got {solution!r}")
    res = Result.read(result)
    if suffix == ".csv":
        export_csv(res, output, solution=solution, point=point)
    else:
        if point != "imu" and point not in res.lever_arms:
            raise InputError(f"--point {point!r} is neither 'imu' nor a stream with a lever "
                             f"arm; streams: {', '.join(sorted(res.lever_arms)) or 'none'}")
        lever = None if point == "imu" else res.lever_arms[point]
        writers[suffix](res.solution(solution), output, p_BS_B=lever)
    Console(stderr=True, highlight=False).print(_literal(
        f"wrote {output} ({solution}, point {point})"))


@app.command()
def oneclick(
    config: Path = typer.Argument(..., help="One-click configuration (YAML, docs/oneclick.md)."),
    outdir: Path | None = typer.Option(None, "-o", "--output",
                                       help="Output folder (default: outputs.dir)."),
    strict: bool = typer.Option(False, "--strict", help="Exit with code 1 on a RED verdict."),
) -> None:
    """Import → preproc → process → export → report, ending with a GREEN/RED verdict."""
    from rich.console import Console

    from navlab.oneclick import load_oneclick, run_oneclick

    console = _stderr()
    cfg, text = load_oneclick(config)
    from navlab.oneclick.pipeline import oneclick_outputs, output_dir

    check_outputs_or_exit(**oneclick_outputs(cfg, config.parent, output_dir(
        cfg, config.parent, outdir), config=config))
    with _progress(console, f"one-click {cfg.name}") as progress, about(config):
        run = run_oneclick(cfg, text, base_dir=config.parent, outdir=outdir, progress=progress)
    out = Console(soft_wrap=True, highlight=False)
    out.print(_literal(f"one-click {cfg.name}: verdict criteria"))
    for line in run.verdict.lines():
        out.print(line)
    for note in run.verdict.notes:
        out.print(f"[yellow]warning[/yellow] {_literal(note)}")
    for role, path in run.files.items():
        out.print(_literal(f"{role:>8}: {path}"))
    v = run.verdict
    colour = "green" if v.green else "red"
    why = "" if v.green else " — failed: " + "; ".join(c.name for c in v.failed)
    out.print(f"[bold {colour}]verdict: {v.light}[/]{_literal(why)}")
    if strict and not v.green:
        raise typer.Exit(1)


@app.command("terrain")
def terrain_command(
    config: Path = typer.Argument(..., help="Terrain configuration (YAML, docs/terrain.md)."),
    output: Path = typer.Option(..., "-o", "--output", help="Aided result file (HDF5)."),
) -> None:
    """Terrain-aided navigation: free INS → point-mass filter / TERCOM fixes → aided INS."""
    check_outputs_or_exit(files={"-o": output}, inputs={"the configuration": config})
    from navlab.terrain.command import run_command

    console = _stderr()
    with about(config):
        tr, _ = run_command(config, output)
    n = tr.fixes.t.size
    console.print(_literal(f"{n} terrain fixes from {tr.fixes.params.get('source', '')}; "
                           f"wrote {output}"))


@app.command("montecarlo")
def montecarlo_command(
    scenario: str = typer.Argument(..., help="Scenario YAML file, or the name of a shipped one."),
    config: Path = typer.Argument(..., help="Estimator configuration (YAML) for every run."),
    runs: int = typer.Option(50, "--runs", "-n", min=2, help="Number of seeded runs."),
    workers: int | None = typer.Option(None, "--workers", "-j", min=1,
                                       help="Worker processes of the local Dask cluster "
                                            "(default: the machine's cores; 1: in this "
                                            "process, no cluster)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run on an existing Dask "
                                         "cluster: its scheduler's address, tcp://host:port."),
    first_seed: int = typer.Option(0, "--first-seed", help="Seed of the first run."),
    t_skip: float = typer.Option(0.0, "--t-skip", help="Leave samples before this time (in "
                                 "seconds) out of the statistics."),
    output: Path = typer.Option(Path("montecarlo.h5"), "--output", "-o",
                                help="HDF5 file of every run, written as the runs arrive (to "
                                     "OUTPUT.partial until all are in)."),
    resume: bool = typer.Option(False, "--resume", help="Continue OUTPUT.partial of an "
                                "interrupted run of the same inputs: only missing seeds run."),
    retries: int = typer.Option(1, "--retries", min=0, help="Times a failed run is retried."),
    plot: Path = typer.Option(Path("montecarlo.png"), "--plot",
                              help="PNG of the mean NEES vs time."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Write no plot."),
    summary: Path | None = typer.Option(None, "--json", help="Write the figures as JSON."),
    strict: bool = typer.Option(False, "--strict",
                                help="Exit with code 1 if the acceptance fails, 3 if the runs "
                                     "are too few to decide."),
) -> None:
    """Monte Carlo consistency check: NEES of filter and smoother against the truth, the runs
    on Dask (a local cluster, or --scheduler)."""
    from navlab.verify.store import partial_path

    check_outputs_or_exit(files={"--plot": None if no_plot else plot, "--json": summary,
                                 "--output": output, "the partial output": partial_path(output)},
                          inputs={"the scenario": _scenario_file(scenario),
                                  "the configuration": config})
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from navlab.cluster import TasksFailed
    from navlab.errors import about
    from navlab.outputs import atomic_write_text
    from navlab.processing.config import load_config
    from navlab.sim.scenario import load_scenario
    from navlab.verify.montecarlo import monte_carlo
    from navlab.verify.plot import plot_nees

    console = Console(stderr=True, highlight=False)
    scn, _ = load_scenario(scenario)
    cfg, _ = load_config(config)
    where = f"on {scheduler}" if scheduler else \
        ("in this process" if workers == 1 else f"{workers or 'all'} local workers")
    # no refresh thread (auto_refresh off, redrawn at each run): the local workers are forked
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True, auto_refresh=False) as bar:
        task = bar.add_task(f"Monte Carlo {scn.name} ({where})", total=runs)
        bar.refresh()

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, refresh=True)

        try:
            with about(config):
                res = monte_carlo(scn, cfg, runs, workers, scheduler=scheduler,
                                  first_seed=first_seed, t_skip=t_skip, progress=progress,
                                  store=output, resume=resume, retries=retries)
        except TasksFailed as exc:
            bar.stop()
            print_error(f"{exc}\nthe finished runs are kept in {partial_path(output)}; "
                        "--resume runs only the missing ones", console)
            raise typer.Exit(EXIT_INTERNAL) from None
        except KeyboardInterrupt:
            bar.stop()
            console.print(escape(f"the finished runs are kept in {partial_path(output)}; "
                                 "--resume runs only the missing ones"))
            raise
    res.config = str(config)
    Console(soft_wrap=True, highlight=False).print(escape(res.table()))
    console.print(escape(f"wrote {output} ({res.runs} runs)"))
    if not no_plot:
        console.print(escape(f"wrote {plot_nees(res, plot)}"))
    if summary is not None:
        import json

        atomic_write_text(summary, json.dumps(res.summary(), indent=1))
        console.print(escape(f"wrote {summary}"))
    if strict:
        result = res.outcome().result
        if result != "pass":
            raise typer.Exit(1 if result == "fail" else 3)


@app.command("study")
def study_command(
    study: str = typer.Argument(..., help="Study YAML file (docs/planning.md), or the name of "
                                "a shipped one."),
    output: Path = typer.Option(Path("study"), "--output", "-o",
                                help="Output folder: study.csv (+ .parquet), answer.csv, "
                                     "index.html and the trade-off plots."),
    scheduler: str | None = typer.Option(None, "--scheduler",
                                         help="A running Dask scheduler (tcp://host:port) for "
                                              "the points (default: local)."),
    workers: int | None = typer.Option(None, "--workers", "-j", min=1,
                                       help="Local worker processes."),
) -> None:
    """Sweep sensors and mission parameters by covariance analysis (or Monte Carlo) and answer
    the study's question (longest interval / cheapest sensor meeting the requirement)."""
    from navlab.planning.study import load_study, shipped_studies

    path = Path(study) if Path(study).is_file() else shipped_studies().get(study)
    check_outputs_or_exit(dirs={"--output": output}, inputs={"the study": path})
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from navlab.planning.study import run_study, write_outputs

    console = _stderr()
    spec, folder = load_study(study)
    n = 1
    for v in spec.sweep.values():
        n *= len(v)
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True, auto_refresh=False) as bar, about(path or study):
        task = bar.add_task(f"study {spec.name} ({spec.method})", total=n)
        bar.refresh()  # no refresh thread: the local workers are forked
        res = run_study(spec, folder, scheduler=scheduler, workers=workers,
                        progress=lambda done, total: bar.update(task, completed=done,
                                                                total=total, refresh=True))
    files = write_outputs(res, output)
    out = Console(soft_wrap=True, highlight=False)
    req = spec.requirement
    out.print(_literal(f"study {spec.name}: {req.statistic} {req.solution} {req.quantity} "
                       f"(t ≥ {req.t_from:g} s) ≤ {req.limit:g} (SI)"))
    for a in res.answer:
        out.print(_literal("  " + ", ".join(f"{k} {v}" for k, v in a.items())))
    for f in files:
        console.print(_literal(f"wrote {f}"))


@app.command("heading-advisor")
def heading_advisor_command(
    example: str | None = typer.Option(None, "--example", help="Start from one of the four "
                                       "platforms of docs/heading_advisor.md: auv, ship, car, "
                                       "tripod (the options below change it)."),
    platform: str | None = typer.Option(None, "--platform",
                                        help="land, sea, air or underwater."),
    moving: bool | None = typer.Option(None, "--moving/--static", help="Moving or static."),
    lat: float | None = typer.Option(None, "--lat", help="Latitude [deg]."),
    speed: float | None = typer.Option(None, "--speed", help="Horizontal speed [m/s]."),
    acceleration: float | None = typer.Option(None, "--acceleration", help="Horizontal "
                                              "acceleration of the manoeuvres [m/s²]."),
    magnetic: str | None = typer.Option(None, "--magnetic", help="Magnetic environment: "
                                        "clean, calibrated, disturbed, unusable."),
    imu: str | None = typer.Option(None, "--imu", help="IMU preset: navigation, tactical, "
                                   "consumer (gyro and accelerometer figures)."),
    gyro_bias: float | None = typer.Option(None, "--gyro-bias", help="Gyro bias [deg/h]."),
    gyro_arw: float | None = typer.Option(None, "--gyro-arw", help="Gyro ARW [deg/√h]."),
    accel_bias: float | None = typer.Option(None, "--accel-bias",
                                            help="Accelerometer bias [µg]."),
    compass: float | None = typer.Option(None, "--compass", help="Compass σ [deg]."),
    gnss_position: float | None = typer.Option(None, "--gnss-position",
                                               help="GNSS position σ [m] (GNSS available)."),
    gnss_velocity: float | None = typer.Option(None, "--gnss-velocity",
                                               help="GNSS velocity σ [m/s]."),
    gnss_baseline: float | None = typer.Option(None, "--gnss-baseline", help="Baseline of "
                                               "a second GNSS antenna [m]."),
    gnss_carrier: float | None = typer.Option(None, "--gnss-carrier", help="Carrier-phase "
                                              "relative position σ per antenna [m]."),
    dvl: float | None = typer.Option(None, "--dvl", help="DVL velocity σ [m/s]."),
    fixes: float | None = typer.Option(None, "--fixes", help="Position-fix σ without GNSS "
                                       "(USBL, LBL, …) [m]."),
    object_bearing: float | None = typer.Option(None, "--object-bearing", help="σ of the "
                                                "direction to a known object [deg]."),
    object_distance: float | None = typer.Option(None, "--object-distance",
                                                 help="Distance to that object [m]."),
    object_position: float | None = typer.Option(None, "--object-position", help="σ of the "
                                                 "object's and the vehicle's positions [m]."),
    objects_relative: float | None = typer.Option(None, "--objects-relative", help="σ of two "
                                                  "known objects' measured positions [m]."),
    objects_separation: float | None = typer.Option(None, "--objects-separation",
                                                    help="Their separation [m]."),
    nonholonomic: bool | None = typer.Option(None, "--nonholonomic/--holonomic", help="Wheels "
                                             "that do not slide sideways."),
    required: float | None = typer.Option(None, "--required", help="Required heading σ [deg] "
                                          "(default 1)."),
    duration: float | None = typer.Option(None, "--duration", help="Averaging time: "
                                          "alignment or straight leg [s] (default 600)."),
    manoeuvre: float | None = typer.Option(None, "--manoeuvre", help="Length of one "
                                           "manoeuvre [s] (default 10)."),
    drift: float | None = typer.Option(None, "--drift", help="σ of the angle between body "
                                       "axis and velocity when nothing measures it [deg]."),
    field: float | None = typer.Option(None, "--field", help="Horizontal magnetic field [µT] "
                                       "(default: a dipole model)."),
    summary: Path | None = typer.Option(None, "--json", help="Write the advice as JSON."),
) -> None:
    """Which of Gade's seven ways to find heading (Paper II) work on a platform, and the
    heading σ of each with its formula; the system's category A1/A2/B1/B2."""
    import dataclasses
    import math

    from rich.markup import escape

    from navlab.heading_advisor import (
        AdvisorError,
        Sensors,
        Situation,
        advise_heading,
        imu_sensors,
    )
    from navlab.heading_advisor import example as example_situation
    from navlab.outputs import atomic_write_text
    from navlab.units import to_si

    check_outputs_or_exit(files={"--json": summary})
    if example is not None:
        base = example_situation(example)
    elif platform is None or moving is None or lat is None:
        raise AdvisorError("heading-advisor: give --example, or --platform, --moving/--static "
                           "and --lat")
    else:
        base = Situation(platform, moving, 0.0, Sensors())  # type: ignore[arg-type]
    sensors = base.sensors
    if imu is not None:
        try:
            grade = imu_sensors(imu)
            sensors = dataclasses.replace(sensors, **{k: getattr(grade, k) for k in
                                                      ("gyro_bias", "gyro_arw", "accel_bias")})
        except ValueError as exc:
            raise AdvisorError(f"--imu: {exc}") from None
    given = {"gyro_bias": (gyro_bias, "deg/h"), "gyro_arw": (gyro_arw, "deg/sqrt(h)"),
             "accel_bias": (accel_bias, "ug"), "compass": (compass, "deg"),
             "gnss_position": (gnss_position, "m"), "gnss_velocity": (gnss_velocity, "m/s"),
             "gnss_baseline": (gnss_baseline, "m"), "gnss_carrier": (gnss_carrier, "m"),
             "dvl": (dvl, "m/s"), "fixes": (fixes, "m"),
             "object_bearing": (object_bearing, "deg"),
             "object_distance": (object_distance, "m"),
             "object_position": (object_position, "m"),
             "objects_relative": (objects_relative, "m"),
             "objects_separation": (objects_separation, "m")}
    sensors = dataclasses.replace(sensors, **{k: float(to_si(v, u)) for k, (v, u) in
                                              given.items() if v is not None})
    if nonholonomic is not None:
        sensors = dataclasses.replace(sensors, nonholonomic=nonholonomic)
    sit: dict[str, Any] = {"domain": platform, "moving": moving,
                           "lat": None if lat is None else math.radians(lat), "speed": speed,
                           "acceleration": acceleration, "magnetic": magnetic,
                           "required": None if required is None else math.radians(required),
                           "duration": duration, "manoeuvre": manoeuvre,
                           "drift": None if drift is None else math.radians(drift),
                           "field": None if field is None else field * 1e-6}
    if platform is not None and platform not in ("land", "sea", "air", "underwater"):
        raise AdvisorError(f"--platform: {platform!r} is not land, sea, air or underwater")
    if magnetic is not None and magnetic not in ("clean", "calibrated", "disturbed",
                                                 "unusable"):
        raise AdvisorError(f"--magnetic: {magnetic!r} is not clean, calibrated, disturbed or "
                           "unusable")
    s = dataclasses.replace(base, sensors=sensors,
                            **{k: v for k, v in sit.items() if v is not None})
    adv = advise_heading(s)
    console = _stderr()
    from rich.console import Console

    Console(soft_wrap=True, highlight=False, width=200).print(escape(adv.table()))
    if summary is not None:
        import json

        atomic_write_text(summary, json.dumps(adv.to_dict(), indent=1))
        console.print(escape(f"wrote {summary}"))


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

    console = Console(stderr=True, soft_wrap=True)
    ds, notes = import_dataset(source, output, fmt=fmt, name=name,
                               time_policy=time_policy or None)
    for note in notes:
        console.print(f"[yellow]warning[/yellow] {escape(str(note))}", highlight=False)
    for s in ds.streams.values():
        t0, t1 = (float(s.t[0]), float(s.t[-1])) if len(s.t) else (float("nan"),) * 2
        console.print(escape(f"{s.name:>18}  {s.kind:<14} {len(s.t):>8} samples  "
                             f"t {t0:.3f} … {t1:.3f} s"), highlight=False)
    console.print(escape(f"wrote {output}: {len(ds.streams)} stream(s)"), highlight=False)


@app.command()
def replay(
    dataset: Path = typer.Argument(..., help="navlab dataset (HDF5), or a log / import "
                                   "configuration that `navlab import` reads."),
    to: list[str] = typer.Option(["-"], "--to", help="Where to send (repeatable): "
                                 "udp://HOST:PORT, tcp://HOST:PORT, tcp-listen://HOST:PORT, "
                                 "file:PATH or - (stdout)."),
    speed: str = typer.Option("1", "--speed", help="Multiple of real time, or max."),
    delay: list[str] | None = typer.Option(None, "--delay", help="Per-stream delivery delay "
                                           "(repeatable): STREAM=LO..HI (uniform, e.g. "
                                           "usbl=2..5s) or STREAM=D (constant, e.g. dvl=200ms)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the random delays."),
    start: float | None = typer.Option(None, "--start", help="Dataset time to start at [s]."),
    stop: float | None = typer.Option(None, "--stop", help="Dataset time to stop at [s]."),
    streams: str | None = typer.Option(None, "--streams", help="Comma-separated streams to "
                                       "send (default: all)."),
    header_every: float = typer.Option(5.0, "--header-every", help="Repeat the header every "
                                       "this many seconds of wall time."),
    fmt: str | None = typer.Option(None, "--format", help="Format of a log (as `navlab "
                                   "import --format`)."),
    name: str | None = typer.Option(None, "--name", help="Stream name for a single log."),
) -> None:
    """Replay a dataset or log as the JSON-lines stream protocol at N× real time."""
    from rich.markup import escape

    from navlab.realtime.replay import run_replay_command

    stats, sinks = run_replay_command(dataset, to, speed=speed, delays=delay or [], seed=seed,
                                      start=start, stop=stop, streams=streams,
                                      header_every=header_every, fmt=fmt, name=name)
    n = sum(stats.samples.values())
    _stderr().print(escape(
        f"replayed {n} samples ({', '.join(f'{k} {v}' for k, v in stats.samples.items())}) "
        f"of {stats.t_last - stats.t_first:.3f} s in {stats.wall:.3f} s "
        f"({stats.speed:.1f}x real time) to {', '.join(sinks)}"))


@app.command()
def realtime(
    config: Path = typer.Argument(..., help="Estimator configuration (YAML), as for "
                                  "`navlab process`."),
    sources: list[str] = typer.Option(..., "--from", help="Input (repeatable): "
                                      "udp://HOST:PORT, tcp://…, tcp-listen://…, file:PATH, "
                                      "- (stdin); nmea+… for NMEA 0183."),
    sinks: list[str] = typer.Option(["-"], "--to", help="Output (repeatable): JSON-lines "
                                    "solutions, or nmea+udp://… etc. for GGA/HDT/VTG."),
    lag: float | None = typer.Option(None, "--lag", help="Fixed-lag smoother output with "
                                     "this lag [s]."),
    history: float = typer.Option(30.0, "--history", help="How far back [s] a delayed "
                                  "sample is still applied at its own time."),
    hold: float = typer.Option(0.0, "--hold", help="Hold each epoch this long [s] for "
                               "slightly late samples."),
    wait: float = typer.Option(30.0, "--wait", help="Seconds to wait for the inputs' "
                               "headers."),
    stale: float = typer.Option(2.0, "--stale", help="An input silent this long [s] is "
                                "reported stopped."),
    duration: float | None = typer.Option(None, "--duration", help="Stop after this many "
                                          "seconds of wall time."),
    idle_exit: float | None = typer.Option(None, "--idle-exit", help="Stop after this many "
                                           "seconds without data."),
    warmup: float = typer.Option(0.0, "--warmup", help="Seconds of IMU data before the "
                                 "latency statistics start."),
    early: bool = typer.Option(True, "--early/--complete", help="Each IMU sample's "
                               "navigation row at once, its covariance when idle (part "
                               "nav/cov); --complete: rows with their covariance only."),
    checkpoint: Path | None = typer.Option(None, "--checkpoint", help="Write the filter's "
                                           "state to this file periodically and at the end."),
    checkpoint_every: float = typer.Option(10.0, "--checkpoint-every", help="Seconds of wall "
                                           "time between checkpoint writes."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue from a checkpoint "
                                       "file of an earlier run (same configuration)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No status line."),
    summary: Path | None = typer.Option(None, "--summary", help="Write the final status as "
                                        "JSON."),
    priority: int | None = typer.Option(None, "--priority", help="Run the loop under the "
                                        "real-time scheduler (SCHED_FIFO) at this priority "
                                        "(1-99; needs CAP_SYS_NICE or root)."),
    spin: bool = typer.Option(False, "--spin", help="Poll the inputs without sleeping "
                              "between samples: lower, steadier latency, one core at 100 %."),
) -> None:
    """Run the streaming filter on live inputs: sources → filter → sinks, with a status line."""
    check_outputs_or_exit(files={"--summary": summary, "--checkpoint": checkpoint},
                          inputs={"the configuration": config})  # (--resume may be --checkpoint)
    from navlab.processing.config import load_config
    from navlab.realtime.live import run_realtime_command

    cfg, _ = load_config(config)
    with about(config):
        run_realtime_command(cfg, sources, sinks, base_dir=config.parent, lag=lag,
                             history=history, hold=hold, wait=wait, stale=stale,
                             duration=duration, idle_exit=idle_exit, warmup=warmup,
                             early=early, checkpoint=checkpoint,
                             checkpoint_every=checkpoint_every, resume=resume, quiet=quiet,
                             summary=summary, console=_stderr(), priority=priority,
                             spin=spin)


@app.command()
def version() -> None:
    """Print the navlab version."""
    from navlab import __version__

    typer.echo(__version__)


if __name__ == "__main__":  # pragma: no cover
    app()
