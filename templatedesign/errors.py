"""Exceptions raised for user errors.

Every user-facing error says *what* is wrong, *where* (file, line, column or key) and *what to
do*. The command-line interface turns any :class:`UserInputError` into a message on stderr and exit
code 2, without a traceback.
"""

from __future__ import annotations

import difflib
import os
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

__all__ = [
    "UserInputError",
    "ConfigError",
    "DataFormatError",
    "InfeasibleDesignError",
    "ModelError",
    "ModelWarning",
    "NonSeparableTermError",
    "did_you_mean",
    "shorten",
    "WorkTooLargeError",
    "YES_ENV",
    "allow_large_work",
    "large_work_allowed",
    "check_work_size",
]


class UserInputError(ValueError):
    """Bad input supplied by the user (exit code 2 on the command line).

    Parameters
    ----------
    what : str
        What is wrong.
    where : str, optional
        Where it is wrong: a file, ``file:line:column``, a config key.
    fix : str, optional
        What to do about it.
    """

    def __init__(self, what: str, *, where: str | None = None, fix: str | None = None) -> None:
        self.what = what
        self.where = where
        self.fix = fix
        parts = [f"{where}: {what}" if where else what]
        if fix:
            parts.append(f"  -> {fix}")
        super().__init__("\n".join(parts))


class ConfigError(UserInputError):
    """An invalid configuration file, ``--set`` override or option."""


class DataFormatError(UserInputError):
    """A malformed measurement data file."""


class ModelError(UserInputError):
    """A model that cannot be used as written."""


class ModelWarning(UserWarning):
    """A model that can be used as written but is probably not what was meant (a constant far
    outside its unit's typical range, a passive coordinate that nothing restores).

    ``code`` names the kind in the ``warnings`` list of a command's JSON document.
    """

    code = "model"


class SuspiciousUnitWarning(ModelWarning):
    """A constant far outside the typical range of its declared unit."""

    code = "suspicious_unit"


class UnrestoredCoordinateWarning(ModelWarning):
    """A passive coordinate that no potential or force restores at rest."""

    code = "unrestored_coordinate"


class NonSeparableTermError(ModelError):
    """A dynamics term whose design and kinematic factors cannot be separated.

    The message shows the offending term shortened (:func:`shorten`); the whole of it is kept in
    :attr:`term` (and the function of the motion it sits in, in :attr:`kinematic_factor`), and
    the command line prints them with ``--verbose``.

    Parameters
    ----------
    what, where, fix : str
        As for :class:`UserInputError`.
    term : str, optional
        The whole offending term.
    kinematic_factor : str, optional
        The whole function of the motion that holds design symbols.
    """

    def __init__(
        self,
        what: str,
        *,
        where: str | None = None,
        fix: str | None = None,
        term: str = "",
        kinematic_factor: str = "",
    ) -> None:
        super().__init__(what, where=where, fix=fix)
        self.term = term
        self.kinematic_factor = kinematic_factor

    @property
    def detail(self) -> str:
        """The full term and kinematic factor (printed by the command line with ``--verbose``)."""
        return f"full term: {self.term}\nfunction of the motion: {self.kinematic_factor}"


class InfeasibleDesignError(UserInputError):
    """The linear constraints and bounds admit no design."""


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """``"did you mean 'x'? "`` for the choices closest to a mistyped ``name`` (else ``""``).

    Parameters
    ----------
    name : str
        The name as written.
    choices : iterable of str
        The valid names.
    """
    near = difflib.get_close_matches(name, [str(c) for c in choices], n=3, cutoff=0.6)
    if not near:
        return ""
    return "did you mean " + " or ".join(repr(n) for n in near) + "? "


def shorten(text: object, limit: int = 300) -> str:
    """``text`` cut to about ``limit`` characters: its head and tail around ``...``.

    Parameters
    ----------
    text : object
        Anything printable (a long SymPy expression).
    limit : int
        Characters kept.
    """
    s = str(text)
    if len(s) <= limit:
        return s
    head = (2 * limit) // 3
    tail = limit - head
    return f"{s[:head]} ... [{len(s) - limit} characters left out] ... {s[-tail:]}"


#: Environment variable that lets work above its size limit run (``1``): what ``--yes`` sets
#: while a command runs; worker processes started meanwhile inherit it.
YES_ENV = "TEMPLATEDESIGN_YES"


class WorkTooLargeError(ConfigError):
    """Work whose size (scenarios, cases, resamples, steps) is above its limit: refused unless
    ``--yes`` (:func:`allow_large_work`).

    Attributes
    ----------
    size, limit : float
        The work's size and its limit [the unit the message names].
    """

    def __init__(
        self,
        what: str,
        *,
        size: float,
        limit: float,
        where: str | None = None,
        fix: str | None = None,
    ) -> None:
        super().__init__(what, where=where, fix=fix)
        self.size = size
        self.limit = limit


def large_work_allowed() -> bool:
    """Whether work above its size limit may run (``--yes``, or :data:`YES_ENV` set to ``1``)."""
    return os.environ.get(YES_ENV, "").strip().lower() in ("1", "true", "yes")


@contextmanager
def allow_large_work(allow: bool = True) -> Iterator[None]:
    """Let work above its size limit run inside the block (the previous setting comes back).

    Parameters
    ----------
    allow : bool
        ``False`` changes nothing (for ``with allow_large_work(args.yes):``).
    """
    if not allow:
        yield
        return
    old = os.environ.get(YES_ENV)
    os.environ[YES_ENV] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(YES_ENV, None)
        else:
            os.environ[YES_ENV] = old


def _count(n: float) -> str:
    return f"{n:,.0f}" if n < 1e15 else f"{n:.3g}"


def check_work_size(
    what: str,
    size: float,
    limit: float,
    *,
    where: str,
    announce_above: float | None = None,
    fix: str | None = None,
) -> None:
    """Announce work of a large size on stderr and refuse it above ``limit`` unless allowed.

    Parameters
    ----------
    what : str
        What is counted, in the plural (``"cases"``, ``"RK4 steps per period"``).
    size : float
        How many (``inf`` for more than can be counted).
    limit : float
        The most that runs without ``--yes``.
    where : str
        The option or config key that sets the size.
    announce_above : float, optional
        Say the size on stderr before the work starts when it is above this (default: a tenth of
        ``limit``).
    fix : str, optional
        What to do besides ``--yes`` (e.g. "give fewer values").

    Raises
    ------
    WorkTooLargeError
        ``size > limit`` and :func:`large_work_allowed` is false: the message gives the size, the
        limit and "pass --yes to run it anyway".
    """
    if announce_above is None:
        announce_above = limit / 10
    if size > limit and not large_work_allowed():
        raise WorkTooLargeError(
            f"{_count(size)} {what}, above the limit of {_count(limit)}",
            size=size,
            limit=limit,
            where=where,
            fix=(f"{fix}, or " if fix else "") + "pass --yes to run it anyway",
        )
    if size > announce_above:
        above = f" (above the limit of {_count(limit)}: --yes)" if size > limit else ""
        print(f"templatedesign: {where}: {_count(size)} {what}{above}", file=sys.stderr, flush=True)
