"""Design sweeps: grids of problems run on local processes or a Dask cluster, results in Parquet.

``run_sweep`` expands a base config over a grid and/or explicit cases, runs them in chunks on
worker processes (each worker compiles one solver per model and re-uses it, warm-started), commits
one row per case to an SQLite database as each case finishes, and exports the table to a Parquet
file. Re-running skips cases already recorded; an interrupted sweep leaves a complete, readable
file.
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .cases import Case, SweepFile, case_id, expand_cases, load_sweep_file
    from .executors import DaskExecutor, Executor, LocalExecutor
    from .runner import SweepInterrupted, SweepResult, run_sweep, sweep_fingerprint
    from .store import (
        INFRASTRUCTURE_ERROR,
        ResultStore,
        StoreBusyError,
        StoreWriteError,
        database_path,
        journal_path,
        read_results,
    )
    from .summary import best_designs, summarise

#: Where each public name lives: imported on first use, so that a worker process, which needs
#: only :mod:`.worker`, does not import pandas and pyarrow (a large part of its start-up).
_WHERE = {
    "Case": "cases",
    "SweepFile": "cases",
    "case_id": "cases",
    "expand_cases": "cases",
    "load_sweep_file": "cases",
    "DaskExecutor": "executors",
    "Executor": "executors",
    "LocalExecutor": "executors",
    "SweepInterrupted": "runner",
    "SweepResult": "runner",
    "run_sweep": "runner",
    "sweep_fingerprint": "runner",
    "INFRASTRUCTURE_ERROR": "store",
    "ResultStore": "store",
    "StoreBusyError": "store",
    "StoreWriteError": "store",
    "database_path": "store",
    "journal_path": "store",
    "read_results": "store",
    "best_designs": "summary",
    "summarise": "summary",
}


def __getattr__(name: str):
    """The public names, imported from their module on first use."""
    if name in _WHERE:
        import importlib

        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


__all__ = [
    "INFRASTRUCTURE_ERROR",
    "Case",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "ResultStore",
    "SweepFile",
    "StoreBusyError",
    "StoreWriteError",
    "SweepInterrupted",
    "SweepResult",
    "best_designs",
    "case_id",
    "expand_cases",
    "database_path",
    "journal_path",
    "load_sweep_file",
    "read_results",
    "run_sweep",
    "summarise",
    "sweep_fingerprint",
]
