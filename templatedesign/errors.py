"""Exceptions raised for user errors.

Every user-facing error says *what* is wrong, *where* (file, line, column or key) and *what to
do*. The command-line interface turns any :class:`UserInputError` into a message on stderr and exit
code 2, without a traceback.
"""

from __future__ import annotations

__all__ = [
    "UserInputError",
    "ConfigError",
    "DataFormatError",
    "InfeasibleDesignError",
    "ModelError",
    "NonSeparableTermError",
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


class NonSeparableTermError(ModelError):
    """A dynamics term whose design and kinematic factors cannot be separated."""


class InfeasibleDesignError(UserInputError):
    """The linear constraints and bounds admit no design."""
