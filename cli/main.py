"""The ``osc`` command line: thin Typer wrappers around the library."""

from __future__ import annotations

import typer

app = typer.Typer(name="osc", help="oscdata: robot datasets, beta-VAE latent spaces and latent drives.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


def main() -> None:
    """Console-script entry point."""
    app()
