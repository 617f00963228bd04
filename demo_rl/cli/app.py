"""The top-level typer application and the entry point that turns user errors into one line."""

from __future__ import annotations

import inspect
import sys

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
    for optional in ("evaluate", "demos", "record", "watch", "pretrain", "finetune", "ensemble", "ablate", "train"):
        try:
            module = __import__(f"demo_rl.cli.{optional}", fromlist=["register"])
        except ModuleNotFoundError as exc:
            if exc.name == f"demo_rl.cli.{optional}":
                continue
            raise
        module.register(app)


def _reflow(text: str) -> str:
    """``text`` with every paragraph on one line (typer's rich help keeps a docstring's single line breaks)."""
    return "\n\n".join(" ".join(p.split()) for p in inspect.cleandoc(text).split("\n\n"))


def _reflow_help(typer_app: typer.Typer) -> None:
    """Reflow the help text of every command of ``typer_app`` and of its sub-apps (for ``--help`` at any width)."""
    for info in typer_app.registered_commands:
        text = info.help if isinstance(info.help, str) else inspect.getdoc(info.callback) if info.callback else None
        if text:
            info.help = _reflow(text)
    for group in typer_app.registered_groups:
        if group.typer_instance is not None:
            _reflow_help(group.typer_instance)


_register_commands()
_reflow_help(app)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code.

    A :class:`DemoRLError` becomes ``error: <message>`` on stderr and exit code 1, and so does a write that
    found the disk full (or a file-size limit) where no command turned it into one; usage errors are typer's
    (a short message and exit code 2). Typer handles ``--help``, ``typer.Exit`` and Ctrl-C (standalone mode).
    """
    from demo_rl.damage import skipping_damaged
    from demo_rl.policies.loader import trusted_pickles

    try:
        with trusted_pickles(False), skipping_damaged(False):  # --trust-model, --skip-damaged: one command only
            app(args=argv, standalone_mode=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except DemoRLError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"error: {msg}", file=sys.stderr)
        return 1
    except OSError as exc:
        import os

        from demo_rl.runinfo import disk_full_errno

        code = disk_full_errno(exc)
        if code is None:
            raise
        # A write the commands do not handle themselves (e.g. numba's JIT cache, a library's temporary file).
        where = f" writing {exc.filename}" if exc.filename else ""
        print(f"error: no space left{where} ({os.strerror(code)}); the files written before are kept", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    run()
