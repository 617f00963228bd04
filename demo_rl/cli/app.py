"""The top-level typer application and the entry point that turns user errors into one line."""

from __future__ import annotations

import inspect
import sys
from typing import Any

import typer
from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError
from typer.core import TyperOption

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


def _flag_display_type(self: TyperOption, ctx: Any) -> str | None:
    """``TyperOption.display_type_rich`` without the ``<bool>`` typer shows beside a flag that takes no value."""
    if self.is_flag and self.metavar is None:
        return None
    return _typer_display_type(self, ctx)


_typer_display_type = TyperOption.display_type_rich
TyperOption.display_type_rich = _flag_display_type  # type: ignore[method-assign]
_register_commands()
_reflow_help(app)


def usage_error_line(exc: ClickException) -> str:
    """The one line a usage or range error of typer's parser becomes: ``error: …`` and where to get help.

    Args:
        exc: The parser's error (an unknown option, a missing or out-of-range value, a bad choice).

    Returns:
        The line, without a trailing newline.
    """
    message = " ".join(exc.format_message().split()).replace(": Value error, ", ": ").rstrip(".")
    message = message[:1].lower() + message[1:]
    ctx = getattr(exc, "ctx", None)
    if isinstance(exc, UsageError) and ctx is not None:
        return f"error: {message} (see {ctx.command_path} --help)"
    return f"error: {message}"


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code.

    Every user error is one line on stderr and exit code 1: a :class:`DemoRLError` becomes ``error: <message>``,
    and so do typer's own usage and range errors (an unknown option, a value out of range, a bad choice) and a
    write that found the disk full (or a file-size limit) where no command turned it into one. ``--help`` and
    ``typer.Exit`` return their own code; Ctrl-C returns 130.
    """
    from demo_rl.damage import skipping_damaged
    from demo_rl.policies.loader import trusted_pickles

    try:
        with trusted_pickles(False), skipping_damaged(False):  # --trust-model, --skip-damaged: one command only
            code = app(args=argv, standalone_mode=False)
    except NoArgsIsHelpError as exc:  # ``demo-rl`` or ``demo-rl maps`` alone: the help, as before
        exc.show()
        return 2
    except ClickException as exc:
        print(usage_error_line(exc), file=sys.stderr)
        return 1
    except typer.Abort:
        print("interrupted", file=sys.stderr)
        return 130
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

        errno_code = disk_full_errno(exc)
        if errno_code is None:
            raise
        # A write the commands do not handle themselves (e.g. numba's JIT cache, a library's temporary file).
        where = f" writing {exc.filename}" if exc.filename else ""
        print(
            f"error: no space left{where} ({os.strerror(errno_code)}); the files written before are kept",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return code if isinstance(code, int) else 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    run()
