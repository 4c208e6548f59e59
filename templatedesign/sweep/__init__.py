"""Design sweeps: grids of problems run on local processes or a Dask cluster, results in Parquet.

``run_sweep`` expands a base config over a grid and/or explicit cases, runs them in chunks on
worker processes (each worker compiles one solver per model and re-uses it, warm-started), and
appends one row per case to a Parquet file as results arrive. Re-running skips cases already in
the file; an interrupted sweep leaves a complete, readable file.
"""

from .cases import Case, SweepFile, case_id, expand_cases, load_sweep_file
from .executors import DaskExecutor, Executor, LocalExecutor
from .runner import SweepInterrupted, SweepResult, run_sweep
from .store import ResultStore, journal_path, read_results
from .summary import best_designs, summarise

__all__ = [
    "Case",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "ResultStore",
    "SweepFile",
    "SweepInterrupted",
    "SweepResult",
    "best_designs",
    "case_id",
    "expand_cases",
    "journal_path",
    "load_sweep_file",
    "read_results",
    "run_sweep",
    "summarise",
]
