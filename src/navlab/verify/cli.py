"""``navlab montecarlo SCENARIO CONFIG --runs N``: the Monte Carlo check from the command line,
and the plot of the mean NEES against its χ² bounds.

``montecarlo_command`` is a plain typer command function; ``navlab/cli.py`` registers it with
``app.command("montecarlo")(montecarlo_command)``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from navlab.verify.montecarlo import MonteCarloResult

__all__ = ["montecarlo_command", "plot_nees"]


def plot_nees(res: MonteCarloResult, path: str | Path) -> Path:
    """PNG of the mean NEES over the runs vs time, one panel per block (pos, vel, att), filter
    (green) and smoother (red), with the two-sided χ² bounds (black, dashed) and the expected
    value 3 (grey)."""
    import numpy as np

    from navlab.plots.style import COLORS, new_figure, save
    from navlab.verify.montecarlo import BLOCKS, SOLUTIONS

    lo, hi = res.bounds()
    fig, axes = new_figure(3, 1, title=f"Monte Carlo {res.scenario}: mean NEES of {res.runs} "
                           f"runs, {100 * res.prob:g} % bounds")
    for i, (ax, b) in enumerate(zip(axes, BLOCKS, strict=True)):
        for s in SOLUTIONS:
            f = res.inside(s)[i]
            ax.plot(res.t, res.mean_nees(s)[:, i], color=COLORS[s], lw=1.0,
                    label=f"{s} ({100 * f:.0f} % inside)")
        ax.axhline(3.0, color="0.6", lw=0.8)
        for v in (lo, hi):
            ax.axhline(v, color="black", ls="--", lw=0.8)
        if res.t_skip > res.t[0]:
            ax.axvspan(res.t[0], res.t_skip, color="0.9")
        top = max(2.0 * hi, float(np.nanpercentile(
            np.concatenate([res.mean_nees(s)[:, i] for s in SOLUTIONS]), 99)))
        ax.set_ylim(0.0, top)
        ax.set_ylabel(f"{b} NEES")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    out = Path(path)
    save(fig, out)
    return out


def montecarlo_command(
    scenario: str = typer.Argument(..., help="Scenario YAML file, or the name of a shipped one."),
    config: Path = typer.Argument(..., help="Estimator configuration (YAML) for every run."),
    runs: int = typer.Option(50, "--runs", "-n", min=2, help="Number of seeded runs."),
    workers: int | None = typer.Option(None, "--workers", "-j", min=1,
                                       help="Worker processes (default: the machine's cores)."),
    first_seed: int = typer.Option(0, "--first-seed", help="Seed of the first run."),
    t_skip: float = typer.Option(0.0, "--t-skip", help="Leave samples before this time (in "
                                 "seconds) out of the statistics."),
    plot: Path = typer.Option(Path("montecarlo.png"), "--plot",
                              help="PNG of the mean NEES vs time."),
    no_plot: bool = typer.Option(False, "--no-plot", help="Write no plot."),
    summary: Path | None = typer.Option(None, "--json", help="Write the figures as JSON."),
    strict: bool = typer.Option(False, "--strict",
                                help="Exit with code 1 if the acceptance fails, 3 if the runs "
                                     "are too few to decide."),
) -> None:
    """Monte Carlo consistency check: NEES of filter and smoother against the truth."""
    from navlab.cli import _scenario_file, check_outputs_or_exit

    check_outputs_or_exit(files={"--plot": None if no_plot else plot, "--json": summary},
                          inputs={"the scenario": _scenario_file(scenario),
                                  "the configuration": config})
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from navlab.errors import about
    from navlab.outputs import atomic_write_text
    from navlab.processing.config import load_config
    from navlab.sim.scenario import load_scenario
    from navlab.verify.montecarlo import monte_carlo

    console = Console(stderr=True, highlight=False)
    scn, _ = load_scenario(scenario)
    cfg, _ = load_config(config)
    with Progress(TextColumn("{task.description}", markup=False), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True) as bar:
        task = bar.add_task(f"Monte Carlo {scn.name}", total=runs)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        with about(config):
            res = monte_carlo(scn, cfg, runs, workers, first_seed=first_seed, t_skip=t_skip,
                              progress=progress)
    res.config = str(config)
    Console(soft_wrap=True, highlight=False).print(escape(res.table()))
    if not no_plot:
        console.print(escape(f"wrote {plot_nees(res, plot)}"))
    if summary is not None:
        atomic_write_text(summary, json.dumps(res.summary(), indent=1))
        console.print(escape(f"wrote {summary}"))
    if strict:
        result = res.outcome().result
        if result != "pass":
            raise typer.Exit(1 if result == "fail" else 3)
