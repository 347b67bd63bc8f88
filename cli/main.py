"""The ``osc`` command line: thin Typer wrappers around the library."""

from __future__ import annotations

import sys

import typer

from . import dataset, demo, deploy, deploy_reach, generate, importer, models, replay, train, windows

app = typer.Typer(name="osc", help="oscdata: robot datasets, beta-VAE latent spaces and latent drives.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
app.add_typer(dataset.app, name="dataset")
app.add_typer(generate.app, name="generate")
app.add_typer(importer.app, name="import")
app.add_typer(windows.app, name="windows")
app.command(name="train")(train.train)
app.add_typer(models.app, name="models")
deploy.app.command(name="reach")(deploy_reach.reach)
app.add_typer(deploy.app, name="deploy")
app.command(name="replay")(replay.replay)
app.command(name="demo")(demo.demo)


def main() -> None:
    """Console-script entry point: usage errors are one line, like every other error."""
    try:
        code = app(standalone_mode=False)
    except typer.Abort:
        print("aborted", file=sys.stderr)
        sys.exit(130)
    except typer.TyperException as exc:  # click's usage and parameter errors
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            print(ctx.get_help())
            sys.exit(0)
        hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        print(f"error: {exc.format_message()}{hint}", file=sys.stderr)  # type: ignore[attr-defined]
        sys.exit(getattr(exc, "exit_code", 2))
    sys.exit(code if isinstance(code, int) else 0)
