"""IPOPT's own option list, and a check of ``solver.ipopt.*`` entries against it.

The list is IPOPT's documentation of its registered options (name, type, range, allowed values),
asked of the IPOPT bundled with CasADi once and kept in the cache folder (one file per CasADi
version). :func:`check_ipopt_options` then refuses an unknown option (suggesting near names), a
value of the wrong type, out of range or not among the allowed values, before any solver is built.

A config is code, but IPOPT options are refused where they would reach outside the solve: the
options that write or read files (:data:`REFUSED_OPTIONS`: ``output_file``, ``option_file_name``,
``print_options_documentation``, ...) and any value with a line break or another control
character (IPOPT would take it as more than one line of its options).
"""

from __future__ import annotations

import contextlib
import difflib
import html
import io
import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["ipopt_option_table", "check_ipopt_options", "REFUSED_OPTIONS"]

#: IPOPT options a config may not set: they write files (``output_file``, and the documentation
#: printers), or read an options file, which :func:`~.ipopt.ipopt_solver` turns off.
REFUSED_OPTIONS = {
    "output_file": "it writes a file of IPOPT's choosing",
    "file_print_level": "it only matters for output_file, which is refused",
    "file_append": "it only matters for output_file, which is refused",
    "option_file_name": "it reads an options file (templatedesign never reads one)",
    "print_options_documentation": "it prints IPOPT's whole documentation",
    "print_options_mode": "it only matters for print_options_documentation",
    "print_advanced_options": "it only matters for print_options_documentation",
}
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")

_SCHEMA = 1
_table: dict[str, dict[str, Any]] = {}


def _number(text: str) -> float:
    t = html.unescape(re.sub(r"</?sup>", "", text)).replace("\u00b7", "*").replace(" ", "")
    if t in ("+inf", "inf"):
        return math.inf
    if t == "-inf":
        return -math.inf
    if "*10" in t:  # 1.81899*10-12
        mant, exp = t.split("*10")
        return float(mant) * 10.0 ** float(exp)
    if t.startswith(("10+", "10-", "-10+", "-10-")):
        sign = -1.0 if t.startswith("-") else 1.0
        return sign * 10.0 ** float(t.lstrip("-")[2:])
    return float(t)


def _parse(doc: str) -> dict[str, dict[str, Any]]:
    """Options from IPOPT's doxygen-mode documentation."""
    table: dict[str, dict[str, Any]] = {}
    blocks = re.split(r"^\\anchor OPT_", doc, flags=re.M)[1:]
    for block in blocks:
        name = block.split("\n", 1)[0].strip()
        body = block.split("</blockquote>", 1)[0]
        m = re.search(
            r"The valid range for this (real|integer) option is (.*?) and its default", body
        )
        if m:
            kind, rng = m.group(1), html.unescape(m.group(2))
            spec: dict[str, Any] = {"type": kind, "lower": None, "upper": None}
            if rng.strip() != "unrestricted":
                left, _, right = rng.partition(name)
                if left.strip():
                    lo, op = left.strip().rsplit(" ", 1)
                    spec["lower"], spec["lower_strict"] = _number(lo), op == "<"
                if right.strip():
                    op, hi = right.strip().split(" ", 1)
                    spec["upper"], spec["upper_strict"] = _number(hi), op == "<"
            table[name] = spec
        elif "this string option" in body:
            values = []
            if "Possible values:" in body:
                for line in body.split("Possible values:", 1)[1].splitlines():
                    v = re.match(r"^ - ([^:]+):", line)
                    if v:
                        values.append(v.group(1).strip())
            table[name] = {"type": "string", "values": values}
    return table


@contextlib.contextmanager
def _stdout_into(fh):
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(fh.fileno(), 1)
        yield
    finally:
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL(None).fflush(None)
        os.dup2(saved, 1)
        os.close(saved)


def _ask_ipopt() -> dict[str, dict[str, Any]]:
    import casadi as ca

    from .ipopt import ipopt_solver

    x = ca.SX.sym("x")
    opts = {
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.print_options_documentation": "yes",
        "ipopt.print_options_mode": "doxygen",
        "ipopt.print_advanced_options": "yes",
    }
    text = io.StringIO()  # CasADi prints through Python's sys.stdout when it can
    with tempfile.TemporaryFile("w+b") as fh:
        with _stdout_into(fh), contextlib.redirect_stdout(text):
            ipopt_solver("options", {"x": x, "f": x**2}, opts)(x0=1.0)
        fh.seek(0)
        doc = fh.read().decode("utf-8", errors="replace")
    return _parse(doc + "\n" + text.getvalue())


def _valid(table: Any) -> bool:
    return (
        isinstance(table, dict)
        and len(table) > 50
        and all(
            isinstance(v, dict) and v.get("type") in ("real", "integer", "string")
            for v in table.values()
        )
    )


def ipopt_option_table() -> dict[str, dict[str, Any]]:
    """IPOPT's options: name -> ``{"type", "lower", "upper", ...}`` or ``{"type", "values"}``.

    Returns
    -------
    dict
        Read from the cache folder, else asked of IPOPT (and stored there). Empty if IPOPT cannot
        be asked (then nothing is checked).
    """
    if _table:
        return _table
    import casadi as ca

    from ..lumped.cache import cache_dir, untrusted

    path = cache_dir() / f"ipopt-options-{ca.__version__}.json"
    try:
        if untrusted(path) is not None:  # written by someone else: ask IPOPT again
            raise OSError(path)
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("schema") == _SCHEMA and _valid(doc.get("options")):
            _table.update(doc["options"])
            return _table
    except (OSError, ValueError, AttributeError):
        pass
    try:
        table = _ask_ipopt()
    except Exception:  # pragma: no cover - IPOPT unavailable: no check rather than no solve
        return {}
    if not _valid(table):  # pragma: no cover - an IPOPT whose documentation we cannot read
        return {}
    _table.update(table)
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".ipopt-options-")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump({"schema": _SCHEMA, "options": table}, fh)
        os.replace(tmp, path)
    return _table


def _range_text(spec: Mapping[str, Any]) -> str:
    lo, hi = spec.get("lower"), spec.get("upper")
    parts = []
    if lo is not None:
        parts.append(f"{lo:g} {'<' if spec.get('lower_strict') else '<='} value")
    if hi is not None:
        parts.append(f"value {'<' if spec.get('upper_strict') else '<='} {hi:g}")
    return " and ".join(parts) or "any value"


#: IPOPT's linear solvers from the HSL library (not shipped with CasADi: licensed separately).
HSL_SOLVERS = ("ma27", "ma57", "ma77", "ma86", "ma97")


def hsl_available(hsllib: str | None = None) -> bool:
    """Whether IPOPT can load the HSL library (``hsllib``, else ``libhsl`` or ``libcoinhsl`` on
    the library path or beside CasADi's IPOPT)."""
    import ctypes
    import sys

    ext = {"darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")
    names = [hsllib] if hsllib else [f"libhsl{ext}", f"libcoinhsl{ext}"]
    folders = [""]
    try:
        import casadi

        folders.append(str(Path(casadi.__file__).parent))
    except ImportError:  # pragma: no cover - CasADi is a dependency
        pass
    for name in names:
        for folder in folders:
            try:
                ctypes.CDLL(str(Path(folder) / name) if folder else name)
                return True
            except OSError:
                continue
    return False


def _check_hsl(options: Mapping[str, Any], where: str) -> None:
    """Refuse an HSL linear solver when the HSL library cannot be loaded (IPOPT would stop with
    Invalid_Option at the first solve)."""
    from ..errors import ConfigError

    solver = options.get("linear_solver")
    if not isinstance(solver, str) or solver.lower() not in HSL_SOLVERS:
        return
    hsllib = options.get("hsllib")
    if hsl_available(hsllib if isinstance(hsllib, str) else None):
        return
    lib = f"the HSL library {hsllib}" if isinstance(hsllib, str) else "HSL's library (libhsl)"
    raise ConfigError(
        f"linear solver {solver!r} is from HSL, which is not available here: {lib} cannot be "
        "loaded (CasADi ships IPOPT with MUMPS only)",
        where=f"{where}.linear_solver",
        fix='drop linear_solver to use "mumps" (the default), or install HSL '
        "(https://licences.stfc.ac.uk/product/coin-hsl) and give solver.ipopt.hsllib its path",
    )


def check_ipopt_options(options: Mapping[str, Any], where: str = "solver.ipopt") -> None:
    """Refuse unknown options and values IPOPT would reject.

    Parameters
    ----------
    options : mapping
        IPOPT option name -> value (``solver.ipopt`` of a config).
    where : str
        Where the options came from (prefix of the message's location).

    Raises
    ------
    ConfigError
        An unknown option, or a value of the wrong type, out of range or not allowed.
    """
    from ..errors import ConfigError

    if not options:
        return
    for name, value in options.items():
        at = f"{where}.{name}"
        bare = str(name).removeprefix("ipopt.")
        if bare in REFUSED_OPTIONS:
            raise ConfigError(
                f"IPOPT option {bare!r} cannot be set from a config: {REFUSED_OPTIONS[bare]}",
                where=at,
                fix="drop it (the solver's log goes to the terminal with print_level)",
            )
        if _CONTROL.search(str(name)) or (isinstance(value, str) and _CONTROL.search(value)):
            raise ConfigError(
                f"{value!r}: an IPOPT option or value may not hold a line break or another "
                "control character",
                where=at,
                fix="give the value on one line",
            )
    _check_hsl(options, where)
    table = ipopt_option_table()
    if not table:
        return
    for name, value in options.items():
        at = f"{where}.{name}"
        spec = table.get(name)
        if spec is None:
            near = difflib.get_close_matches(name, table, n=3, cutoff=0.6)
            raise ConfigError(
                f"IPOPT has no option {name!r}",
                where=at,
                fix=f"did you mean {', '.join(near)}?" if near else "see IPOPT's option list",
            )
        kind = spec["type"]
        if kind == "string":
            values = [v for v in spec.get("values") or [] if v != "*"]  # "*": any string
            if not isinstance(value, str):
                raise ConfigError(
                    f"{value!r}: IPOPT option {name!r} takes a string",
                    where=at,
                    fix=f"one of {', '.join(values)}" if values else "give a quoted string",
                )
            if values and value not in values:
                raise ConfigError(
                    f"{value!r} is not a value of IPOPT option {name!r}",
                    where=at,
                    fix=f"use one of {', '.join(values)}",
                )
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            shown = str(value).lower() if isinstance(value, bool) else repr(value)
            raise ConfigError(
                f"{shown}: IPOPT option {name!r} takes a{'n integer' if kind == 'integer' else ' number'}"
                + (" (a boolean is not a number)" if isinstance(value, bool) else ""),
                where=at,
                fix=f"give a number ({_range_text(spec)})",
            )
        if kind == "integer" and not (isinstance(value, int) or float(value).is_integer()):
            raise ConfigError(
                f"{value!r}: IPOPT option {name!r} takes an integer",
                where=at,
                fix="drop the fraction",
            )
        v = float(value)
        lo, hi = spec.get("lower"), spec.get("upper")
        bad = not math.isfinite(v) and kind == "integer"
        if lo is not None and (v < lo or (spec.get("lower_strict") and v == lo)):
            bad = True
        if hi is not None and (v > hi or (spec.get("upper_strict") and v == hi)):
            bad = True
        if bad or math.isnan(v):
            raise ConfigError(
                f"{value!r} is out of range for IPOPT option {name!r}",
                where=at,
                fix=f"give {_range_text(spec)}",
            )
