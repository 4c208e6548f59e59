"""``--ipopt-output FILE``: IPOPT's own log in a file under the run's output folder.

A config may not name a file for IPOPT to write (``solver.ipopt.output_file`` is refused:
:data:`~templatedesign.solvers.ipopt_options.REFUSED_OPTIONS`); this option of the command line
may, but only under the folder the run writes to (``--out``, or the working folder when no
``--out`` is given), so that a shared config or command cannot aim IPOPT at another file.

The file holds IPOPT's log of every IPOPT solve of the run (each start, and each fall-back from
the reduced path), at IPOPT's default print level. When IPOPT does not run at all (with the
default ``solver.backend = "auto"`` the reduced path solves the problems it serves, without
IPOPT), the file ends with one line saying so (:data:`REDUCED_NOTE`); what IPOPT logged before
it evaluates the reference design (the "original" column of the tables) or is a fall-back of
the reduced path. A file IPOPT never wrote to holds :data:`NO_IPOPT_NOTE`.
"""

from __future__ import annotations

import argparse
import contextlib
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..solvers.ipopt import ipopt_log
from .common import check_output_file

__all__ = [
    "GivenOut",
    "IPOPT_OUTPUT_HELP",
    "NO_IPOPT_NOTE",
    "REDUCED_NOTE",
    "add_ipopt_output_option",
    "check_ipopt_output",
    "ipopt_output",
]

#: The line that ends the ``--ipopt-output`` file when the reduced path solved the design.
REDUCED_NOTE = (
    "# templatedesign: the design was solved by the reduced path "
    '(solver.backend = "auto" or "reduced"), not by IPOPT; IPOPT solves logged above, if any, '
    "evaluate the reference design for the tables or are fall-backs of the reduced path; run "
    "with --backend ipopt for IPOPT's log of the design solve\n"
)

#: The line written to the ``--ipopt-output`` file when no IPOPT solve ran at all.
NO_IPOPT_NOTE = "# templatedesign: IPOPT did not run in this command, so it wrote no log\n"

IPOPT_OUTPUT_HELP = (
    "write IPOPT's own log (the iteration table of every IPOPT solve) to FILE, which must lie "
    "under the --out folder (or under the working folder when --out is not given); the log "
    "exists only where IPOPT runs: with the default solver.backend = auto the reduced path "
    "solves the design without IPOPT where it serves, and FILE then ends with a line saying so "
    "(use --backend ipopt for IPOPT's log of the design solve)"
)

_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


class GivenOut(argparse.Action):
    """``--out`` that also records that it was given (``args.out_given``)."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: D102
        setattr(namespace, self.dest, values)
        namespace.out_given = True


def add_ipopt_output_option(p: argparse.ArgumentParser) -> None:
    """Add ``--ipopt-output FILE`` (its ``--out`` must use :class:`GivenOut`)."""
    p.add_argument("--ipopt-output", metavar="FILE", help=IPOPT_OUTPUT_HELP)
    p.set_defaults(out_given=False)


def check_ipopt_output(file: str | None, root: str | Path | None) -> Path | None:
    """The ``--ipopt-output`` file, checked before any work (None when not given).

    Parameters
    ----------
    file : str or None
        The path given (relative to the working folder).
    root : str or Path or None
        The run's ``--out`` folder, or None when ``--out`` was not given (then the working
        folder).

    Returns
    -------
    Path or None
        The file, resolved (its folder created).

    Raises
    ------
    ConfigError
        A path with a line break or another control character, a path outside the folder,
        the folder itself, a folder, or a file that cannot be written.
    """
    if file is None:
        return None
    where = "--ipopt-output"
    if _CONTROL.search(file):
        raise ConfigError(
            f"{file!r}: a file name with a line break or another control character",
            where=where,
            fix="give a plain file name, e.g. --ipopt-output ipopt.log",
        )
    if not file.strip():
        raise ConfigError("an empty file name", where=where, fix="give e.g. ipopt.log")
    base = Path.cwd() if root is None else Path(root)
    named = "the working folder" if root is None else f"the --out folder {root}"
    folder = base.resolve()
    path = Path(file).expanduser().resolve()
    example = Path(file).name if root is None else str(Path(root) / Path(file).name)
    if path == folder or not path.is_relative_to(folder):
        raise ConfigError(
            f"{file} ({path}) is not a file under {named} ({folder}): IPOPT's log is written "
            "only where the run writes its results",
            where=where,
            fix=f"give a file under it, e.g. --ipopt-output {example}",
        )
    return check_output_file(path, where).resolve()


@contextlib.contextmanager
def ipopt_output(path: Path | None) -> Iterator[Callable[[str], None]]:
    """IPOPT's log to ``path`` (emptied first) for the solvers built meanwhile.

    Yields a function to call with the backend that solved the design (``"ipopt"`` or
    ``"reduced"``): for ``"reduced"``, :data:`REDUCED_NOTE` ends the file (IPOPT's solves logged
    before it, if any, evaluate the reference design or are fall-backs); a file IPOPT never
    wrote to gets :data:`NO_IPOPT_NOTE`. ``path`` None: nothing is written.
    """
    solved: list[str] = []
    if path is None:
        yield solved.append
        return
    try:
        path.write_text("", encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            f"cannot write {path} ({exc.strerror or exc})", where="--ipopt-output"
        ) from None
    with ipopt_log(path):
        yield solved.append
    with contextlib.suppress(OSError):
        if "reduced" in solved:
            with path.open("a", encoding="utf-8") as fh:
                fh.write(REDUCED_NOTE)
        elif path.stat().st_size == 0:
            path.write_text(NO_IPOPT_NOTE, encoding="utf-8")


def record_of(path: Path | None) -> dict[str, Any]:
    """``{"ipopt_output": FILE}`` for the result's record (empty without the option)."""
    return {} if path is None else {"ipopt_output": str(path)}
