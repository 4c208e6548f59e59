"""The status line on stderr while a slow step runs (deriving a model, compiling it to C).

Shown when stderr is a terminal: one transient line (a spinner and the step,
:func:`templatedesign.lumped.progress.stage`) that disappears when the step ends, so a run with
a warm cache shows nothing but a brief "loading". When stderr is not a terminal (a log file, a
pipe, CI) nothing is shown, unless ``TEMPLATEDESIGN_PROGRESS=1``: then each step is one plain line
when it starts. ``TEMPLATEDESIGN_PROGRESS=0`` turns the status line off everywhere. Never on
stdout: a ``--json`` document stays the only thing there.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["status_line", "status_mode"]


def status_mode() -> str:
    """``"live"`` (a terminal), ``"lines"`` (``TEMPLATEDESIGN_PROGRESS=1`` elsewhere) or
    ``"off"``."""
    env = os.environ.get("TEMPLATEDESIGN_PROGRESS", "").strip().lower()
    if env in ("0", "no", "off", "false"):
        return "off"
    tty = sys.stderr is not None and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
    if tty:
        return "live"
    return "lines" if env in ("1", "yes", "on", "true") else "off"


class _Live:
    """A transient rich spinner on stderr, started and stopped with the stages."""

    def __init__(self) -> None:
        from rich.console import Console

        self.console = Console(stderr=True)
        self.live = None

    def __call__(self, text: str | None) -> None:
        if text is None:
            if self.live is not None:
                self.live.stop()
                self.live = None
            return
        from rich.spinner import Spinner
        from rich.text import Text

        # one line, cut to the terminal's width: a line that wrapped would not be cleared whole
        line = Text(f"{text}…", no_wrap=True, overflow="ellipsis")
        spinner = Spinner("dots", text=line, style="cyan")
        if self.live is None:
            from rich.live import Live

            self.live = Live(
                spinner,
                console=self.console,
                transient=True,
                refresh_per_second=8,
                redirect_stdout=False,  # stdout is the JSON document's alone
                redirect_stderr=True,  # a notice printed meanwhile goes above the line
            )
            self.live.start()
        else:
            self.live.update(spinner)

    def close(self) -> None:
        self(None)


class _Lines:
    """One plain line per stage started, with the seconds since the command began."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __call__(self, text: str | None) -> None:
        if text is not None:
            dt = time.perf_counter() - self.t0
            print(f"templatedesign: [{dt:6.1f} s] {text}…", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


@contextmanager
def status_line(first: str | None = "loading templatedesign") -> Iterator[Callable[[], None]]:
    """Show the slow steps of the commands run inside this block (see the module docstring).

    Parameters
    ----------
    first : str, optional
        Shown at once, until the function given by the block is called (the command line calls
        it once its imports are done, before it parses the arguments).

    Yields
    ------
    callable
        Ends the ``first`` line.
    """
    mode = status_mode()
    if mode == "off":
        yield lambda: None
        return
    show = _Live() if mode == "live" else _Lines()
    if first:
        show(first)
    try:
        from ..lumped.progress import listening

        with listening(show):
            yield lambda: show(None)
    finally:
        show.close()
