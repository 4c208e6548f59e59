"""Design sweeps: grids of problems run on local processes or a Dask cluster, results in Parquet.

``run_sweep`` expands a base config over a grid and/or explicit cases, runs them in chunks on
worker processes (each worker compiles one solver per model and re-uses it, warm-started), commits
one row per case to an SQLite database as each case finishes, and exports the table to a Parquet
file. Re-running skips cases already recorded; an interrupted sweep leaves a complete, readable
file.
"""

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
