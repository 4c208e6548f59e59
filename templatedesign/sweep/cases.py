"""Sweep files and the cases they expand into.

A sweep file is an ``optimize`` config (``preset``, ``[constraints]``, ``[weights]``, ...) plus a
``[sweep]`` table::

    preset = "sdab"
    [sweep]
    grid = { "constraints.min_lift_mg" = [180, 250], "model.k_phi" = [20, 30] }
    cases = [ { "weights.power" = 1.0 }, { "weights.power" = 0.1 } ]
    warm = true        # warm-start each case from the previous one in its chunk
    chunk = 8          # cases per task (default: from the number of cases and workers)
    max_cases = 200000 # most cases run without --yes (default 100000)
    # batch = 64       # with warm = false: cases of a task solved together (default 1)

``grid`` is the Cartesian product over dotted config keys (the last key varies fastest);
``cases`` is an explicit list. Given both, every explicit case is combined with every grid point.
Each case is the base config with its entries set, validated before anything runs. A relative
``model_factory = "file.py:function"`` is read from the sweep file's folder wherever it is
given (top level, grid values, explicit cases), not from the folder the sweep runs in.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config.factories import factory_beside
from ..config.files import check, load_config
from ..config.points import check_scenario_count, scenario_count
from ..config.schema import validate
from ..design.dotted import flatten_dotted, set_dotted
from ..errors import ConfigError, check_work_size

__all__ = [
    "Case",
    "SweepFile",
    "expand_cases",
    "case_id",
    "load_sweep_file",
    "MAX_CASES",
    "check_batch",
]

_SWEEP_KEYS = {"grid", "cases", "warm", "chunk", "max_cases", "batch"}

#: Most cases a sweep expands without ``--yes`` (or ``[sweep] max_cases``): 26 times the largest
#: of the paper's sweeps (the authors' Fig. 4C grid, 3840 cases); a million would take minutes to
#: check before the first case runs and days to solve.
MAX_CASES = 100_000


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes
    ----------
    case_id : str
        Stable identity: a hash of the case's full config (16 hex digits).
    index : int
        Position in the sweep's order.
    inputs : mapping
        The swept entries (dotted key -> value).
    raw : mapping
        The case's whole config (base with the inputs set).
    """

    case_id: str
    index: int
    inputs: Mapping[str, Any]
    raw: Mapping[str, Any]


@dataclass(frozen=True)
class SweepFile:
    """A parsed sweep file: base config, the cases and the sweep options."""

    base: Mapping[str, Any]
    cases: list[Case]
    warm: bool = True
    chunk: int | None = None
    source: str = "sweep"
    keys: list[str] = field(default_factory=list)
    #: cases solved together in a cold-started sweep (``1``: one at a time)
    batch: int = 1


#: The largest ``batch`` of a sweep (a batch's rows wait in memory until it is committed).
MAX_BATCH = 4096


def check_batch(batch: Any, warm: bool, where: str = "sweep.batch") -> int:
    """``batch`` if it is a valid batch size for a sweep with ``warm``, else a ConfigError.

    Parameters
    ----------
    batch : object
        The batch size given: a positive integer (``1``: one case at a time), at most
        :data:`MAX_BATCH`.
    warm : bool
        Whether the sweep warm-starts each case from its predecessor: a batch needs cold
        starts (a warm-started case waits for the case before it).
    where : str
        The key named in the message.
    """
    if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= MAX_BATCH:
        raise ConfigError(
            f"batch = {batch!r}: need a whole number of cases from 1 to {MAX_BATCH}",
            where=where,
            fix="write e.g. batch = 64 (1: one case at a time)",
        )
    if batch > 1 and warm:
        raise ConfigError(
            f"batch = {batch} solves cold-started cases together, but this sweep warm-starts each "
            "case from the one before it (warm = true, the default)",
            where=where,
            fix="add warm = false to solve in batches (each case then starts from the preset's "
            "initial design), or drop batch",
        )
    return batch


def case_id(raw: Mapping[str, Any]) -> str:
    """Stable hash of a case's config (independent of key order)."""
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def expand_cases(
    base: Mapping[str, Any],
    *,
    grid: Mapping[str, Sequence[Any]] | None = None,
    cases: Sequence[Mapping[str, Any]] | None = None,
    source: str = "sweep",
    max_cases: int | None = None,
    folder: str | Path | None = None,
) -> list[Case]:
    """The cases of a grid and/or an explicit list over ``base``, each validated.

    Parameters
    ----------
    base : mapping
        Base config (as for ``optimize``), without a ``sweep`` table.
    grid : mapping, optional
        Dotted config key -> list of values (Cartesian product, last key fastest).
    cases : sequence of mapping, optional
        Explicit cases: dotted config key -> value.
    source : str
        Where the sweep came from (for messages).
    max_cases : int, optional
        Most cases expanded without ``--yes`` (default :data:`MAX_CASES`); counted before the
        grid's product is made.
    folder : str or Path, optional
        The folder of the sweep file: a relative ``model_factory = "file.py:function"`` in a
        grid or an explicit case is read from there, as the top-level one
        (:func:`~templatedesign.config.files.load_config`), not from the working folder. The
        case's ``inputs`` keep the value as written; its ``raw`` (and so its id) hold the
        resolved path. Without ``folder``, such paths are left as given.

    Returns
    -------
    list of Case

    Raises
    ------
    ConfigError
        A grid entry is not a non-empty list, or a case's config is invalid (the message names the
        case and the key).
    WorkTooLargeError
        More cases than ``max_cases`` (or a ``[robust]`` table of more than
        :data:`~templatedesign.config.points.MAX_SCENARIOS` scenarios) and no ``--yes``.
    """
    grid = flatten_dotted(grid or {})
    for key, values in grid.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ConfigError(
                f"grid entry {key!r} must be a non-empty list of values (got {values!r})",
                where=f"{source}: sweep.grid.{key}",
                fix='write e.g. "constraints.min_lift_mg" = [180, 250]',
            )
    if not isinstance(cases or [], Sequence):
        raise ConfigError("sweep.cases must be a list of tables", where=f"{source}: sweep.cases")
    explicit = [flatten_dotted(c) for c in (cases or [{}])]
    # counted before the product is made: a 1e6-case grid is refused at once, not after minutes
    shape = " x ".join(str(len(v)) for v in grid.values()) or "1"
    if len(explicit) > 1:
        shape += f" grid points x {len(explicit)} explicit cases"
    check_work_size(
        f"cases ({shape})",
        len(explicit) * math.prod(len(v) for v in grid.values()),
        MAX_CASES if max_cases is None else max_cases,
        where=f"{source}: sweep.grid" if grid else f"{source}: sweep.cases",
        fix="give fewer values (or raise [sweep] max_cases)",
    )
    scenarios_checked: set[int] = set()  # [robust] products refused here, before any case runs
    grid, explicit = _normalised(grid, explicit)
    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] or [{}]
    out: list[Case] = []
    seen: dict[str, int] = {}
    models: dict = {}  # models built for the checks, shared by the cases
    for extra in explicit:
        for point in points:
            inputs = {**extra, **point}
            raw = copy.deepcopy(dict(base))
            raw.pop("sweep", None)
            where = f"{source}: sweep case {len(out)} ({_describe(inputs)})"
            for key, value in inputs.items():
                if key == "model_factory" and folder is not None:
                    value = factory_beside(value, folder)
                set_dotted(raw, key, value, where=where)
            n = scenario_count(raw.get("robust"))
            if n not in scenarios_checked:
                scenarios_checked.add(n)
                check_scenario_count(raw.get("robust"), f"{where}: robust")
            check(validate(raw, source=where), source=where, cache=models)
            cid = case_id(raw)
            if cid in seen:
                continue  # the same config twice is one case
            seen[cid] = len(out)
            out.append(Case(cid, len(out), inputs, raw))
    return out


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _normalised(
    grid: dict[str, Sequence[Any]], explicit: list[dict[str, Any]]
) -> tuple[dict[str, list[Any]], list[dict[str, Any]]]:
    """Grid and explicit values with one number type per key: where a key's values mix integers
    and floats (``180`` and ``180.0``), its integers become floats, so that equal numbers make one
    case. A key whose values are all integers or all floats keeps them as written (its cases keep
    their ids).
    """
    values: dict[str, list[Any]] = {k: list(v) for k, v in grid.items()}
    for c in explicit:
        for k, v in c.items():
            values.setdefault(k, []).append(v)
    mixed = {
        k
        for k, vs in values.items()
        if any(_is_int(v) for v in vs) and any(isinstance(v, float) for v in vs)
    }

    def fix(k: str, v: Any) -> Any:
        return float(v) if k in mixed and _is_int(v) else v

    grid = {k: [fix(k, v) for v in vs] for k, vs in grid.items()}
    explicit = [{k: fix(k, v) for k, v in c.items()} for c in explicit]
    return grid, explicit


def _describe(inputs: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in inputs.items()) or "base"


def load_sweep_file(path: str | Path, sets: Sequence[str] = ()) -> SweepFile:
    """Read a sweep file (TOML) and expand its cases.

    Parameters
    ----------
    path : str or Path
        The sweep file.
    sets : sequence of str
        ``dotted.key=value`` overrides of the base config.

    Returns
    -------
    SweepFile
    """
    from ..config.files import apply_overrides

    raw = load_config(path, what="sweep file", given="the path of the sweep file (SWEEP.toml)")
    source = str(path)
    sweep = raw.pop("sweep", None)
    unknown = set(sweep) - _SWEEP_KEYS if isinstance(sweep, Mapping) else set()
    if unknown:
        raise ConfigError(
            f"unknown key(s) {sorted(unknown)} in [sweep]",
            where=f"{source}: sweep",
            fix=f"use {sorted(_SWEEP_KEYS)}",
        )
    if not isinstance(sweep, Mapping) or not ({"grid", "cases"} & set(sweep)):
        raise ConfigError(
            "no [sweep] table with a grid or cases",
            where=source,
            fix='add e.g. [sweep] grid = { "constraints.min_lift_mg" = [180, 250] }',
        )
    base = apply_overrides(raw, sets)
    validate(base, source=source)
    chunk = sweep.get("chunk")
    if chunk is not None and (not _is_int(chunk) or chunk < 1):
        raise ConfigError(
            f"chunk = {str(chunk).lower() if isinstance(chunk, bool) else repr(chunk)}: need a "
            "positive integer (a boolean is not a number of cases)",
            where=f"{source}: sweep.chunk",
            fix="write e.g. chunk = 8, or leave it out for the default",
        )
    warm = sweep.get("warm", True)
    if not isinstance(warm, bool):
        raise ConfigError(f"warm = {warm!r}: need true or false", where=f"{source}: sweep.warm")
    batch = check_batch(sweep.get("batch", 1), warm, where=f"{source}: sweep.batch")
    cases = sweep.get("cases")
    if cases is not None and (
        not isinstance(cases, list) or not all(isinstance(c, Mapping) for c in cases)
    ):
        raise ConfigError(
            "cases must be a list of tables",
            where=f"{source}: sweep.cases",
            fix='write e.g. cases = [ { "weights.power" = 1.0 } ]',
        )
    grid = sweep.get("grid")
    if grid is not None and not isinstance(grid, Mapping):
        raise ConfigError("grid must be a table", where=f"{source}: sweep.grid")
    max_cases = sweep.get("max_cases")
    if max_cases is not None and (
        isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1
    ):
        raise ConfigError(
            f"max_cases = {max_cases!r}: need a positive integer",
            where=f"{source}: sweep.max_cases",
            fix=f"write e.g. max_cases = {2 * MAX_CASES} (default {MAX_CASES})",
        )
    expanded = expand_cases(
        base,
        grid=grid,
        cases=cases,
        source=source,
        max_cases=max_cases,
        folder=Path(path).resolve().parent,
    )
    keys = list(dict.fromkeys(k for c in expanded for k in c.inputs))
    return SweepFile(base, expanded, warm=warm, chunk=chunk, source=source, keys=keys, batch=batch)
