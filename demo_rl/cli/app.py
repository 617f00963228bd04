"""The top-level typer application and the entry point that turns user errors into one line."""

from __future__ import annotations

import sys

import click
import typer

from demo_rl.errors import DemoRLError

app = typer.Typer(
    name="demo-rl",
    help="Teach vehicles to drive obstacle mazes from keyboard demonstrations, then make them fast with PPO.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _register_commands() -> None:
    from demo_rl.cli import bench, maps

    app.add_typer(maps.app, name="maps")
    app.add_typer(bench.app, name="bench")
    for optional in ("evaluate", "demos", "record", "pretrain", "finetune", "ablate"):
        try:
            module = __import__(f"demo_rl.cli.{optional}", fromlist=["register"])
        except ModuleNotFoundError as exc:
            if exc.name == f"demo_rl.cli.{optional}":
                continue
            raise
        module.register(app)


_register_commands()


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; a :class:`DemoRLError` becomes ``error: <message>`` on stderr and exit code 1."""
    try:
        app(args=argv, standalone_mode=False)
    except DemoRLError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"error: {msg}", file=sys.stderr)
        return 1
    except click.exceptions.Exit as exc:
        return int(exc.exit_code or 0)
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Abort:
        print("aborted", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    run()
