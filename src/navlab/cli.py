"""The ``navlab`` command line: one sub-command per step of the processing chain."""

from __future__ import annotations

from pathlib import Path

import typer

app = typer.Typer(
    name="navlab",
    help="navlab — simulate, filter and optimally smooth inertial navigation.",
    no_args_is_help=True,
    add_completion=False,
)


@app.command()
def demo() -> None:
    """Run the built-in demonstration on data navlab generates itself."""
    from navlab.demo import run_demo

    run_demo()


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
def version() -> None:
    """Print the navlab version."""
    from navlab import __version__

    typer.echo(__version__)


if __name__ == "__main__":  # pragma: no cover
    app()
