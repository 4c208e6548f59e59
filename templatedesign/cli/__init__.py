# PYTHON_ARGCOMPLETE_OK  (shell completion: templatedesign[completion], README)
"""Command-line interface: ``templatedesign optimize|simulate|sweep|reproduce|mechanism|kinematics|
transmission|calibrate ...``.

Exit codes: 0 success, 1 the solve or its verification failed (the result is still printed),
2 bad input (the message says what, where and what to do). ``--json`` prints one JSON document on
stdout; human text and progress go to stderr.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from ..errors import UserInputError, allow_large_work

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    from .._version import __version__
    from . import (
        calibrate,
        kinematics,
        mechanism,
        optimize,
        reproduce,
        simulate,
        sweep,
        transmission,
    )
    from .help import Parser, apply_help

    parser = Parser(
        prog="templatedesign",
        description="Template-based optimal design of underactuated robots.",
    )
    parser.add_argument("--version", action="version", version=f"templatedesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in (
        optimize,
        simulate,
        sweep,
        reproduce,
        mechanism,
        kinematics,
        transmission,
        calibrate,
    ):
        module.register(sub)
    apply_help(parser, sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``templatedesign`` console script."""
    from .status import status_line

    with status_line() as loaded:  # a terminal sees a line at once, and the slow first-run steps
        from .common import WARNINGS
        from .help import enable_completion

        parser = build_parser()
        enable_completion(parser)
        loaded()
        args = parser.parse_args(argv)
        WARNINGS.clear()
        return _run(args)


def _run(args) -> int:
    """Run the parsed command: its exit code, errors and interruptions as the CLI reports them."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.showwarning = _show_warning(args.command, warnings.showwarning)
            with allow_large_work(getattr(args, "yes", False)):  # --yes
                code = int(args.func(args) or 0)
    except UserInputError as exc:
        print(f"templatedesign {args.command}: error: {exc}", file=sys.stderr)
        detail = getattr(exc, "detail", "")
        if detail and getattr(args, "verbose", False):
            print(detail, file=sys.stderr)
        elif detail and hasattr(args, "verbose"):
            print("  (--verbose prints the whole expression)", file=sys.stderr)
        elif detail:
            print("  (the whole expression: the error's .term in Python)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _ignore_interrupts()  # a further Ctrl-C while exiting: no traceback
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `templatedesign ... --json | head`: the reader has gone
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return code


def _ignore_interrupts() -> None:
    import signal

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        pass


def _show_warning(command: str, default):
    """Print a :class:`~templatedesign.errors.ModelWarning` like an error message (what, where,
    fix) on stderr, other warnings as Python prints them; each is also kept for the ``warnings``
    list of the command's JSON document."""
    from ..errors import ModelWarning
    from .common import record_warning

    def show(message, category, filename, lineno, file=None, line=None):
        code = getattr(category, "code", None) or category.__name__
        record_warning(str(code), str(message))
        if issubclass(category, ModelWarning):
            print(f"templatedesign {command}: warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    return show


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
