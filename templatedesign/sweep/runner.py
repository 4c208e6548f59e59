"""``run_sweep``: cases -> chunks -> executor -> results file, resumable and interruptible."""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .cases import Case, expand_cases
from .executors import DaskExecutor, Executor, LocalExecutor
from .store import ResultStore

__all__ = ["SweepResult", "run_sweep", "SweepInterrupted"]


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was stopped by SIGINT or SIGTERM; the results so far are in the file."""


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    table : pandas.DataFrame
        Every row of the results (earlier runs included), ordered by ``case_index``.
    ran : int
        Cases run now.
    skipped : int
        Cases already in the results file.
    failed : int
        Cases run now that produced no verified design.
    wall_s : float
        Wall time of this run [s].
    workers : int
        Worker count.
    path : Path or None
        The results file.
    """

    table: pd.DataFrame
    ran: int
    skipped: int
    failed: int
    wall_s: float
    workers: int
    path: Path | None = None

    @property
    def designs_per_s(self) -> float:
        """Throughput of this run [1/s]."""
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")

    def __repr__(self) -> str:
        from ..display import sweep_repr

        return sweep_repr(self)

    def _repr_html_(self) -> str:
        from ..display import sweep_html

        return sweep_html(self)


def _chunks(cases: Sequence[Case], size: int) -> list[list[dict[str, Any]]]:
    plain = [asdict(c) for c in cases]
    return [plain[i : i + size] for i in range(0, len(plain), size)]


@contextmanager
def _stop_on_signals():
    """SIGINT/SIGTERM ask the sweep to stop after the cases in progress; a second one raises.

    Raising from the handler at once could interrupt the solver inside a case (which would then
    report a bogus failure), so the first signal only sets a flag that the runner polls.
    """
    flag = {"stop": False}

    def handler(signum, frame):
        if flag["stop"]:
            raise SweepInterrupted(f"signal {signum}")
        flag["stop"] = True

    try:
        old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: leave signals alone
        yield lambda: False
        return
    try:
        yield lambda: flag["stop"]
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def run_sweep(
    base: Mapping[str, Any] | None = None,
    *,
    cases: Sequence[Case] | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    explicit: Sequence[Mapping[str, Any]] | None = None,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    dask_local: int | None = None,
    executor: Executor | None = None,
    warm: bool = True,
    chunk: int | None = None,
    retry: Sequence[str] = (),
    progress: bool = False,
    flush_interval_s: float = 1.0,
) -> SweepResult:
    """Solve many design problems, locally or on Dask, appending one row per case to ``out``.

    Parameters
    ----------
    base : mapping, optional
        Base config (as for ``optimize``); with ``grid`` and/or ``explicit``.
    cases : sequence of Case, optional
        Ready cases (from :func:`~templatedesign.sweep.load_sweep_file`), instead of ``base``.
    grid : mapping, optional
        Dotted config key -> values (Cartesian product).
    explicit : sequence of mapping, optional
        Explicit cases (dotted config key -> value).
    out : str or Path, optional
        Parquet results file; cases already in it are skipped (resume).
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask scheduler to send the cases to.
    dask_local : int, optional
        Start a Dask ``LocalCluster`` with this many workers.
    executor : Executor, optional
        A ready executor (overrides ``workers``, ``scheduler`` and ``dask_local``).
    warm : bool
        Warm-start each case from the previous case of its chunk.
    chunk : int, optional
        Cases per task (default: about four tasks per worker, at most 16 cases each).
    retry : sequence of str
        Statuses (e.g. ``"error"``) of recorded cases to run again.
    progress : bool
        Show a progress bar with rate and ETA on stderr.
    flush_interval_s : float
        Shortest time between two writes of the results file [s].

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepInterrupted
        On SIGINT/SIGTERM, after writing the rows finished so far.
    """
    if cases is None:
        cases = expand_cases(base or {}, grid=grid, cases=explicit)
    store = ResultStore(out, flush_interval_s=flush_interval_s, retry=retry)
    todo = [c for c in cases if c.case_id not in store.done]
    skipped = len(cases) - len(todo)
    t0 = time.perf_counter()
    ran = failed = 0
    own = executor is None
    if executor is None and not todo:  # nothing to run: no workers to start
        executor = LocalExecutor(1)
    elif executor is None:
        if scheduler is not None or dask_local is not None:
            executor = DaskExecutor(address=scheduler, local_workers=dask_local)
        else:
            executor = LocalExecutor(workers)
    try:
        if todo:
            size = chunk or max(1, min(16, math.ceil(len(todo) / (4 * executor.workers))))
            chunks = _chunks(todo, size)
            with _stop_on_signals() as stop, _progress(progress, len(todo)) as advance:
                for rows in executor.map_chunks(chunks, warm, stop):
                    store.add(rows)
                    ran += len(rows)
                    bad = sum(1 for r in rows if not r.get("ok", False))
                    failed += bad
                    advance(len(rows), bad)
                if stop():
                    raise SweepInterrupted(f"stopped after {ran} of {len(todo)} cases")
    finally:
        store.close()
        if own:
            executor.close()
    return SweepResult(
        store.table(),
        ran,
        skipped,
        failed,
        time.perf_counter() - t0,
        executor.workers,
        None if out is None else Path(out),
    )


@contextmanager
def _progress(enabled: bool, total: int):
    if not enabled:
        yield lambda n, bad: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("[bold]sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]} designs/s"),
        TextColumn("[red]{task.fields[failed]} failed"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    t0 = time.perf_counter()
    console = Console(stderr=True)
    if not console.is_terminal:  # a log, not a terminal: a plain line every 10 % or 15 s
        done = [0, 0, 0.0]

        def log(n: int, bad: int) -> None:
            done[0] += n
            done[1] += bad
            now = time.perf_counter() - t0
            if (
                done[0] == total
                or done[0] * 10 // total > (done[0] - n) * 10 // total
                or now - done[2] > 15
            ):
                done[2] = now
                rate = done[0] / max(now, 1e-9)
                eta = (total - done[0]) / rate if rate > 0 else float("nan")
                print(
                    f"sweep {done[0]}/{total} ({done[1]} failed) {rate:.1f} designs/s, "
                    f"elapsed {now:.0f} s, ETA {eta:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )

        yield log
        return
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task("sweep", total=total, rate="-", failed=0)
        done = [0, 0]

        def advance(n: int, bad: int) -> None:
            done[0] += n
            done[1] += bad
            rate = done[0] / max(time.perf_counter() - t0, 1e-9)
            bar.update(task, advance=n, rate=f"{rate:.1f}", failed=done[1])

        yield advance
