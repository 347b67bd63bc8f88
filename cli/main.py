"""The ``osc`` command line: thin Typer wrappers around the library."""

from __future__ import annotations

import typer

from . import dataset, demo, generate, importer, windows

app = typer.Typer(name="osc", help="oscdata: robot datasets, beta-VAE latent spaces and latent drives.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
app.add_typer(dataset.app, name="dataset")
app.add_typer(importer.app, name="import")
app.add_typer(windows.app, name="windows")
app.add_typer(generate.app, name="generate")
app.command(name="demo")(demo.demo)


def main() -> None:
    """Console-script entry point."""
    app()
