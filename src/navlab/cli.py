"""The ``navlab`` command line: one sub-command per step of the processing chain."""

from __future__ import annotations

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
def version() -> None:
    """Print the navlab version."""
    from navlab import __version__

    typer.echo(__version__)


if __name__ == "__main__":  # pragma: no cover
    app()
