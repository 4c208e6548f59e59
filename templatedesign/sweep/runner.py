"""``run_sweep``: cases -> chunks -> executor -> results store, resumable and interruptible."""

from __future__ import annotations

import hashlib
import math
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .cases import Case, check_batch, expand_cases
from .executors import DaskExecutor, Executor, LocalExecutor
from .store import (
    INFRASTRUCTURE_ERROR,
    ResultStore,
    StoreWriteError,
    database_path,
    read_results,
)
from .units import case_units
from .worker import warm_verify_batch

__all__ = ["SweepResult", "run_sweep", "SweepInterrupted", "sweep_fingerprint"]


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
    infrastructure_errors : int
        Cases recorded as ``infrastructure_error`` now (their worker or cluster was lost on every
        attempt); a plain rerun runs them again.
    requeued : int
        Times a case was sent back to the queue after an infrastructure failure.
    """

    table: pd.DataFrame
    ran: int
    skipped: int
    failed: int
    wall_s: float
    workers: int
    path: Path | None = None
    infrastructure_errors: int = 0
    requeued: int = 0

    @property
    def designs_per_s(self) -> float:
        """Throughput of this run [1/s]."""
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")

    def __repr__(self) -> str:
        from ..present.display import sweep_repr

        return sweep_repr(self)

    def plot_grid(
        self,
        x: str | None = None,
        y: str | None = None,
        metric: str | None = None,
        *,
        where: Mapping[str, Any] | None = None,
        axes: Any = None,
    ):
        """Heat maps of the objective and a metric over two swept keys (a 2-D grid).

        Parameters
        ----------
        x, y : str, optional
            Swept keys across and up (``"constraints.min_lift_mg"``); default: the grid's two.
        metric : str, optional
            Metric beside the objective (``"mean_lift_mg"``); default the mean lift, else the
            specific lift, the power or the peak force.
        where : mapping, optional
            Values of further inputs that vary (key -> value): the cases drawn.
        axes : sequence of two matplotlib Axes, optional

        Returns
        -------
        matplotlib.figure.Figure

        See Also
        --------
        templatedesign.present.sweep_plots.plot_grid
        """
        from ..present.sweep_plots import plot_grid
        from .units import column_units, read_units

        known = read_units(self.path) if self.path is not None and self.path.is_file() else {}
        units = column_units(self.table.columns, known)
        return plot_grid(self.table, x, y, metric, where=where, units=units, axes=axes)

    def _repr_html_(self) -> str:
        from ..present.display import sweep_html
        from .summary import best_designs, summarise

        return sweep_html(self, summarise(self.table), best_designs(self.table, 5))


def _chains(
    cases: Sequence[Case],
    store: ResultStore,
    warm: bool,
    chunk: int | None,
    workers: int,
    batch: int = 1,
) -> list[list[Case]]:
    """The sweep's warm-start chains: consecutive cases of the whole sweep (not of the cases left
    to run), each case warm-started from its predecessor in its chain.

    Their length is ``chunk``, else about four chains per worker (at most 16 cases), as the
    sweep's first run chose it (recorded in the results): a resumed sweep has the same chains, so
    each case has the same predecessor however often the sweep was interrupted. A cold sweep
    solved in batches (``batch > 1``) has chunks of ``batch`` cases by default (fewer when that
    would leave a worker without two chunks), their count a multiple of the workers and their
    sizes as equal as that allows (so that no worker runs one chunk alone at the end of the
    sweep while the others wait); its results do not depend on them.
    """
    ordered = sorted(cases, key=lambda c: c.index)
    if batch > 1 and not warm:
        size = chunk or max(1, min(batch, math.ceil(len(ordered) / (2 * workers))))
        if chunk is not None or workers == 1 or len(ordered) <= size:
            return [ordered[i : i + size] for i in range(0, len(ordered), size)]
        count = math.ceil(len(ordered) / size)
        count = min(len(ordered), workers * math.ceil(count / workers))
        small, more = divmod(len(ordered), count)  # `more` chunks of small + 1, then small
        cuts = [k * small + min(k, more) for k in range(count + 1)]
        return [ordered[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    size = chunk or max(1, min(16, math.ceil(len(ordered) / (4 * workers))))
    if warm and chunk is None:
        size = store.chain_length(sweep_fingerprint(cases), size)
    return [ordered[i : i + size] for i in range(0, len(ordered), size)]


def _tasks(chains: list[list[Case]], queue: Sequence[Case], warm: bool) -> list[list[dict]]:
    """The tasks that run the cases of ``queue``: per chain, with ``warm``, from the chain's first
    case to its last case to run, the cases already recorded among them re-solved only to
    warm-start the next (``replay``: their rows are not kept)."""
    where = {c.case_id: k for k, chain in enumerate(chains) for c in chain}
    wanted: dict[int, set[str]] = {}
    for c in queue:
        wanted.setdefault(where[c.case_id], set()).add(c.case_id)
    tasks = []
    for k in sorted(wanted):
        ids = wanted[k]
        chain = chains[k] if warm else [c for c in chains[k] if c.case_id in ids]
        last = max(i for i, c in enumerate(chain) if c.case_id in ids)
        tasks.append(
            [
                {**asdict(c), **({} if c.case_id in ids else {"replay": True})}
                for c in chain[: last + 1]
            ]
        )
    return tasks


class _Signals:
    """SIGINT/SIGTERM while a sweep runs and until its final export is written.

    While cases run, the first signal only asks the sweep to stop after the cases in progress (a
    flag the runner polls: raising at once could interrupt the solver inside a case, which would
    then report a bogus failure); a second one raises :class:`SweepInterrupted` and marks the
    sweep *aborted*, so that no row finished from then on is committed (its solve may have been
    cut short). During the final export a first signal is noted and the export finishes; a
    second one stops it (the database holds every row; a rerun exports). The previous handlers
    come back only when the export is done.
    """

    def __init__(self) -> None:
        #: What the first signal's notice says is saved and how to resume (set by the runner).
        self.saved: Any = None
        self.stopped = False
        self.aborted = False
        self._exporting = 0  # signals seen since the final export began, plus one
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Signals:
        try:
            self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        except ValueError:  # not the main thread: leave signals alone
            self._old = {}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)

    def exporting(self) -> None:
        """The cases are over: what follows is the final export."""
        self._exporting = 1

    def _handle(self, signum, frame) -> None:
        if self._exporting:
            self._exporting += 1
            if self._exporting > 2:
                raise SweepInterrupted(f"signal {signum} during the export")
            print(
                "writing the results file: a moment (again to stop at once; every case is in "
                "the database and a rerun exports it)",
                file=sys.stderr,
                flush=True,
            )
            return
        if self.stopped:
            self.aborted = True
            raise SweepInterrupted(f"signal {signum}")
        self.stopped = True
        saved = f"; {self.saved()}" if self.saved is not None else ""
        print(
            f"stopping: the cases in progress finish and are recorded{saved} "
            "(again to stop at once)",
            file=sys.stderr,
            flush=True,
        )


def sweep_fingerprint(cases: Sequence[Case]) -> str:
    """Identity of a sweep: a hash of its case ids (order and duplicates do not matter)."""
    text = "\n".join(sorted({c.case_id for c in cases}))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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
    export_interval_s: float = 10.0,
    max_attempts: int = 3,
    wait_workers: float | None = None,
    force_unlock: bool = False,
    batch: int = 1,
) -> SweepResult:
    """Solve many design problems, locally or on Dask, committing one row per case to ``out``.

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
        Parquet results file (its database ``.NAME.db`` beside it records every finished case at
        once); cases already recorded are skipped (resume).
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask scheduler to send the cases to.
    dask_local : int, optional
        Start a Dask ``LocalCluster`` with this many workers.
    executor : Executor, optional
        A ready executor (overrides ``workers``, ``scheduler`` and ``dask_local``).
    warm : bool
        Warm-start each case from the previous case of its chunk. The chunks are consecutive
        cases of the whole sweep, the same in a resumed run (the cases of a chunk already
        recorded are solved again, not recorded, to warm-start the next): a sweep interrupted
        and resumed gives the same results as one run through.
    chunk : int, optional
        Cases per task (default: about four tasks per worker, at most 16 cases each, as chosen
        by the sweep's first run).
    retry : sequence of str
        Statuses (e.g. ``"error"``) of recorded cases to run again (``infrastructure_error`` is
        always run again).
    progress : bool
        Show a progress bar with rate and ETA on stderr.
    export_interval_s : float
        Shortest time between two periodic exports of the Parquet file [s].
    max_attempts : int
        Runs of a case whose worker or cluster is lost while it runs before it is recorded as
        ``infrastructure_error``.
    wait_workers : float, optional
        With a Dask scheduler: give up when no worker has joined after this long [s].
    force_unlock : bool
        Take ``out`` over even when its owner record names a sweep that looks alive (a warning
        on stderr; see :class:`~templatedesign.sweep.ResultStore`).
    batch : int
        Cold-started sweeps (``warm=False``) only: up to this many consecutive cases of a chunk
        that share one compiled structure are solved together in one batched solve, verified
        together and committed together (``1``: one case at a time). The rows are those of the
        unbatched sweep except the timing columns; a case counts as finished once its batch is
        committed (an interrupted batch is run again by a rerun).

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepInterrupted
        On SIGINT/SIGTERM, after committing the rows finished so far.
    StoreBusyError
        Another live process is writing ``out``.
    StoreWriteError
        The database or the final export could not be written (a full disk, a read-only folder);
        its ``result`` is the partial :class:`SweepResult` (the cases committed before are kept;
        a failing *periodic* export only prints a notice and the sweep goes on).
    """
    if cases is None:
        cases = expand_cases(base or {}, grid=grid, cases=explicit)
    if max_attempts < 1:
        raise ValueError(f"max_attempts = {max_attempts}: need at least 1")
    check_batch(batch, warm)
    warm_verify_batch()  # a bad override is refused before any case runs
    with _Signals() as signals:
        store = ResultStore(
            out,
            export_interval_s=export_interval_s,
            retry=retry,
            owner=None if out is None else sweep_fingerprint(cases),
            force_unlock=force_unlock,
        )
        try:
            if out is not None:
                store.units = case_units(cases)  # the Parquet schema's per-column units
            done = store.done
            todo = [c for c in cases if c.case_id not in done]
        except BaseException:
            with suppress(StoreWriteError):
                store.close()
            raise
        skipped = len(cases) - len(todo)
        t0 = time.perf_counter()
        counts = {"ran": 0, "failed": 0, "infra": 0, "requeued": 0}
        signals.saved = lambda: saved_notice(out, skipped + counts["ran"], len(cases))
        own = executor is None
        failure: StoreWriteError | None = None
        try:
            if executor is None and not todo:  # nothing to run: no workers to start
                executor = LocalExecutor(1)
            elif executor is None:
                if scheduler is not None or dask_local is not None:
                    executor = DaskExecutor(
                        address=scheduler, local_workers=dask_local, wait_workers=wait_workers
                    )
                else:
                    executor = LocalExecutor(workers)
            if todo:
                with _progress(progress, len(cases), already=skipped) as advance:
                    try:
                        chains = _chains(cases, store, warm, chunk, executor.workers, batch)
                        _run(store, executor, todo, warm, chains, signals, advance, max_attempts,
                             counts, batch)  # fmt: skip
                    except StoreWriteError as exc:  # the database cannot be written any more
                        failure = exc
                if signals.stopped and failure is None:
                    raise SweepInterrupted(f"stopped after {counts['ran']} of {len(todo)} cases")
        finally:
            leaving = sys.exc_info()[1]  # an exception on its way out (an interrupt)
            try:
                if own and executor is not None:
                    executor.close()
            finally:
                signals.exporting()
                try:
                    store.close()
                except StoreWriteError as exc:
                    if leaving is not None:  # say it, and let the interrupt go on
                        print(f"templatedesign: {exc}", file=sys.stderr, flush=True)
                    else:
                        failure = failure or exc
    result = SweepResult(
        _table(out, store),
        counts["ran"],
        skipped,
        counts["failed"],
        time.perf_counter() - t0,
        executor.workers,
        None if out is None else Path(out),
        counts["infra"],
        counts["requeued"],
    )
    if failure is not None:
        failure.result = result
        raise failure
    return result


def _table(out, store: ResultStore) -> pd.DataFrame:
    if out is None:
        return store.table()
    try:
        return read_results(out)
    except StoreWriteError:  # cannot even open the database to read: nothing to show
        return pd.DataFrame(columns=["case_id", "case_index", "status", "success"])


def _run(
    store, executor, todo, warm, chains, signals, advance, max_attempts, counts, batch=1
) -> None:
    """Hand out the cases; re-queue those lost to the machinery, at most ``max_attempts`` runs.

    Once the sweep is aborted (a second signal), no row is committed: the solve of a case in
    progress may have been cut short by the signal, and a made-up failure must not be recorded.
    """

    def stop() -> bool:
        return signals.stopped

    def add(rows) -> None:
        if signals.aborted:
            raise SweepInterrupted("stopped at once")
        store.add(rows)

    by_id = {c.case_id: c for c in todo}
    charged: dict[str, int] = {}
    queue = list(todo)
    while queue and not stop():
        requeue: list[tuple[str, bool]] = []
        progressed = False
        extra = {"batch": batch} if batch > 1 and not warm else {}
        for rows in executor.map_chunks(_tasks(chains, queue, warm), warm, stop, **extra):
            keep = []
            for row in rows:
                started = row.pop("_started", True)
                if row.get("status") == INFRASTRUCTURE_ERROR and not stop():
                    cid = row["case_id"]
                    if started:
                        charged[cid] = charged.get(cid, 0) + 1
                        progressed = True
                    if charged.get(cid, 0) < max_attempts:
                        requeue.append((cid, started))
                        continue
                    row["message"] += f" ({charged[cid]} attempts)"
                keep.append(row)
            if keep:
                progressed = True
                add(keep)
                bad = sum(1 for r in keep if not r.get("ok", False))
                counts["ran"] += len(keep)
                counts["failed"] += bad
                counts["infra"] += sum(r.get("status") == INFRASTRUCTURE_ERROR for r in keep)
                advance(len(keep), bad)
        if not progressed:  # nothing finished and nothing known to have started: charge all
            for cid, _ in requeue:
                charged[cid] = charged.get(cid, 0) + 1
            give_up = [cid for cid, _ in requeue if charged[cid] >= max_attempts]
            if give_up:
                from .worker import failure_row

                rows = [
                    failure_row(
                        asdict(by_id[cid]),
                        INFRASTRUCTURE_ERROR,
                        f"worker or cluster lost ({charged[cid]} attempts)",
                    )
                    for cid in give_up
                ]
                add(rows)
                counts["ran"] += len(rows)
                counts["failed"] += len(rows)
                counts["infra"] += len(rows)
                advance(len(rows), len(rows))
                requeue = [(cid, s) for cid, s in requeue if cid not in set(give_up)]
        counts["requeued"] += len(requeue)
        queue = sorted((by_id[cid] for cid, _ in requeue), key=lambda c: c.index)
    if queue and stop():  # interrupted while cases waited for another attempt: record them
        from .worker import failure_row

        add(
            [
                failure_row(
                    asdict(by_id[c.case_id]), INFRASTRUCTURE_ERROR, "worker or cluster lost"
                )
                for c in queue
            ]
        )


def saved_notice(out: str | Path | None, saved: int, total: int) -> str:
    """What an interrupted sweep has saved and how to resume it, in a sentence.

    Parameters
    ----------
    out : str or Path or None
        The results file (None: the sweep keeps its results in memory only).
    saved : int
        Cases recorded so far (those of earlier runs included).
    total : int
        Cases of the sweep.
    """
    if out is None:
        return f"{saved} of {total} cases done, kept in memory only (no results file to resume)"
    db = database_path(out)
    return (
        f"{saved} of {total} cases are saved in {db} (exported to {out}); rerun the same "
        "command to resume: the saved cases are skipped"
    )


@contextmanager
def _progress(enabled: bool, total: int, already: int = 0):
    """A progress bar over ``total`` cases of which ``already`` were done by an earlier run."""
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
        TextColumn("{task.fields[resumed]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    t0 = time.perf_counter()
    console = Console(stderr=True)
    resumed = f"{already} of {total} already done" if already else ""
    if not console.is_terminal:  # a log, not a terminal: a plain line every 10 % or 15 s
        if already:
            print(f"sweep: resuming, {resumed}", file=sys.stderr, flush=True)
        todo = total - already
        done = [0, 0, 0.0]

        def log(n: int, bad: int) -> None:
            done[0] += n
            done[1] += bad
            now = time.perf_counter() - t0
            if (
                done[0] == todo
                or done[0] * 10 // todo > (done[0] - n) * 10 // todo
                or now - done[2] > 15
            ):
                done[2] = now
                rate = done[0] / max(now, 1e-9)
                eta = (todo - done[0]) / rate if rate > 0 else float("nan")
                print(
                    f"sweep {already + done[0]}/{total} ({done[1]} failed) {rate:.1f} designs/s, "
                    f"elapsed {now:.0f} s, ETA {eta:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )

        yield log
        return
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(
            "sweep", total=total, completed=already, rate="-", failed=0, resumed=resumed
        )
        done = [0, 0]

        def advance(n: int, bad: int) -> None:
            done[0] += n
            done[1] += bad
            rate = done[0] / max(time.perf_counter() - t0, 1e-9)
            bar.update(task, advance=n, rate=f"{rate:.1f}", failed=done[1])

        yield advance
