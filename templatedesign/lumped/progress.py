"""What a slow step is doing, for a front end to show (the command line's status line).

The steps that take seconds on a model's first run — deriving its lumped form, compiling the
derivative functions to C — announce themselves with :func:`stage`; nothing is printed here.
A front end subscribes with :func:`listening` and is told the text of the innermost stage in
progress each time it changes (``None`` when no stage is). Without a listener a stage costs a
list look-up.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["stage", "listening"]

_LISTENERS: list[Callable[[str | None], None]] = []
_STACK: list[str] = []
_LOCK = threading.Lock()


def _tell() -> None:
    text = _STACK[-1] if _STACK else None
    for listener in list(_LISTENERS):
        try:
            listener(text)
        except Exception:  # a display that fails must not fail the work
            pass


@contextmanager
def stage(text: str) -> Iterator[None]:
    """Announce a step for its duration (listeners get ``text``, then the outer stage's text).

    Parameters
    ----------
    text : str
        What is being done, e.g. ``"deriving the lumped form of flapping_wing[sdab]"``.
    """
    if not _LISTENERS:
        yield
        return
    with _LOCK:
        _STACK.append(text)
        _tell()
    try:
        yield
    finally:
        with _LOCK:
            if text in _STACK:
                _STACK.reverse()
                _STACK.remove(text)  # the innermost copy
                _STACK.reverse()
            _tell()


@contextmanager
def listening(callback: Callable[[str | None], None]) -> Iterator[None]:
    """Call ``callback(text)`` whenever the stage in progress changes, within this block.

    Parameters
    ----------
    callback : callable
        Gets the innermost stage's text, or ``None`` when no stage is in progress.
    """
    _LISTENERS.append(callback)
    try:
        yield
    finally:
        _LISTENERS.remove(callback)
