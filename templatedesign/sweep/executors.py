"""Where sweep chunks run: local worker processes (the default) or a Dask cluster.

An executor takes chunks of cases and yields each chunk's rows as it completes. Plug-ins implement
:class:`Executor`'s two methods.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

from ..errors import ConfigError

__all__ = [
    "Executor",
    "LocalExecutor",
    "DaskExecutor",
    "default_workers",
    "infrastructure_rows",
]

Chunk = Sequence[Mapping[str, Any]]


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


class Executor:
    """Runs chunks of sweep cases somewhere and yields their rows."""

    workers: int = 1

    def map_chunks(
        self,
        chunks: Sequence[Chunk],
        warm: bool,
        stop: Callable[[], bool] = lambda: False,
        batch: int = 1,
    ) -> Iterator[list[dict[str, Any]]]:
        """Yield rows as cases (or chunks) complete, in completion order.

        A chunk lost to the machinery (a dead worker, a lost cluster) yields
        :func:`infrastructure_rows` for its cases without a row; the runner re-queues them.
        Each yielded list is committed in one transaction.

        Parameters
        ----------
        chunks : sequence of sequence of mapping
            Cases (as dicts) in chunks; a chunk's cases run in order on one worker.
        warm : bool
            Warm-start each case from its predecessor in the chunk.
        stop : callable
            Polled while waiting; when it returns True, start no further case, yield the rows of
            the cases in progress as they finish, then return.
        batch : int
            Cold (``warm`` false): cases of a chunk solved together
            (:func:`~templatedesign.sweep.worker.run_chunk`); the runner passes it only when
            above 1, so an executor that runs chunks one case at a time may omit it.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers."""


def infrastructure_rows(
    chunk: Chunk, have: set[str], exc: BaseException, started: set[str] | None = None
) -> list[dict[str, Any]]:
    """Rows for the cases of ``chunk`` lost to a failure of the machinery (not of the case).

    Each row has status ``infrastructure_error`` and a ``_started`` flag (the case had started
    when its worker or cluster was lost; ``started=None``: unknown, taken as started). The runner
    sends such cases back to the queue a bounded number of times before recording them.
    """
    from .store import INFRASTRUCTURE_ERROR
    from .worker import failure_row

    msg = f"worker or cluster lost: {type(exc).__name__}: {exc}"
    return [
        {
            **failure_row(case, INFRASTRUCTURE_ERROR, msg),
            "_started": started is None or case["case_id"] in started,
        }
        for case in chunk
        if case["case_id"] not in have and not case.get("replay")
    ]


def _worker_init(parent: int, queue: Any = None, stop_event: Any = None) -> None:
    """Initialiser of a local worker process.

    The parent decides what an interrupt means (it stops handing out cases, lets the running ones
    finish and commits them), so the worker ignores SIGINT and SIGTERM and stops after its case in
    progress when ``stop_event`` is set; the parent kills it (SIGKILL) to stop at once. A worker
    whose parent has died (e.g. SIGKILL) exits instead of lingering. Each case's start and row go
    to ``queue`` as they happen. When the pool shuts down, the worker leaves without tearing its
    interpreter down (:func:`_leave`).
    """
    import atexit
    import threading

    from .worker import set_reporting

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    set_reporting(queue, stop_event)
    atexit.register(_leave)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _leave() -> None:
    """A local worker's last act: flush its output and exit at once.

    By then the worker has finished its tasks and flushed its queue (multiprocessing does that
    before the interpreter exits); what is left is the teardown of every module and object the
    solves created (SymPy's caches above all), up to a second of the sweep's wall time, which
    :meth:`LocalExecutor.map_chunks` waits for.
    """
    import sys

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)


class LocalExecutor(Executor):
    """Worker processes on this machine (``spawn`` start method: safe with threads and CasADi).

    Each case's row reaches the parent as the case finishes (not when its chunk does). A worker
    that dies (killed by the OS, a crash in compiled code) breaks the pool: the chunks' cases
    without a row come back as ``infrastructure_error`` rows (flagged started or not) and the next
    :meth:`map_chunks` starts a fresh pool.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: all cores). ``1`` runs in this process.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ConfigError(f"workers = {self.workers}: need at least 1", where="--workers")
        self._pool = None

    def map_chunks(self, chunks, warm, stop=lambda: False, batch=1):
        from .worker import iter_groups

        if self.workers == 1:  # in this process: stop between cases, not only between chunks
            for chunk in chunks:
                yield from iter_groups(chunk, warm, stop, batch)
                if stop():
                    return
            return
        yield from self._map_pool(chunks, warm, stop, batch)

    def _map_pool(self, chunks, warm, stop, batch=1):
        import queue as _queue
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        from .worker import run_chunk

        ctx = multiprocessing.get_context("spawn")
        messages = ctx.Queue()
        stop_event = ctx.Event()
        self._pool = ProcessPoolExecutor(
            max_workers=min(self.workers, max(len(chunks), 1)),
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(os.getpid(), messages, stop_event),
        )
        have: set[str] = set()
        started: set[str] = set()

        def drain(timeout: float) -> list[dict[str, Any]]:
            rows = []
            while True:
                try:
                    kind, item = messages.get(timeout=timeout)
                except (_queue.Empty, OSError, EOFError, ValueError):
                    return rows
                timeout = 0.0
                if kind == "start":
                    started.add(item)
                elif kind == "starts":
                    started.update(item)
                else:
                    for row in item if kind == "rows" else [item]:
                        if row["case_id"] not in have:
                            have.add(row["case_id"])
                            rows.append(row)

        extra = {"batch": batch} if batch > 1 else {}
        futures = {self._pool.submit(run_chunk, chunk, warm, **extra): chunk for chunk in chunks}
        pending = set(futures)
        stopping = False
        while pending:
            if stop() and not stopping:  # finish the cases in progress, start no other
                stopping = True
                stop_event.set()
                for fut in pending:
                    fut.cancel()
            if rows := drain(0.05):  # the rows that arrived together: one commit
                yield rows
            done, pending = wait(pending, timeout=0.05, return_when=FIRST_COMPLETED)
            for fut in done:
                if fut.cancelled():
                    continue
                try:
                    rows = fut.result()
                except Exception as exc:  # the pool broke: a worker died
                    if rows := drain(0.2):
                        yield rows
                    lost = infrastructure_rows(futures[fut], have, exc, started)
                    have.update(r["case_id"] for r in lost)
                    if lost:
                        yield lost
                    continue
                fresh = drain(0.0)
                fresh += [r for r in rows if r["case_id"] not in have]
                have.update(r["case_id"] for r in fresh)
                if fresh:
                    yield fresh
        self._pool.shutdown(wait=True)
        self._pool = None
        messages.close()

    def close(self) -> None:
        if self._pool is not None:
            procs = list((getattr(self._pool, "_processes", None) or {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:  # stop at once: the workers ignore SIGTERM
                if proc.is_alive():
                    proc.kill()
            self._pool = None


class DaskExecutor(Executor):
    """A Dask distributed cluster: an existing scheduler or a new ``LocalCluster``.

    A chunk whose task fails (a lost worker beyond Dask's own retries, a lost scheduler) comes back
    as ``infrastructure_error`` rows. While the scheduler has no workers, a notice goes to stderr
    every 30 s.

    Parameters
    ----------
    address : str, optional
        Scheduler address (``tcp://host:8786``) of a running cluster.
    local_workers : int, optional
        Start a ``dask.distributed.LocalCluster`` with this many single-threaded worker processes.
    wait_workers : float, optional
        Give up (:class:`~templatedesign.errors.ConfigError`) when no worker has joined the
        scheduler after this long [s]; default: wait as long as it takes.
    """

    notice_interval_s = 30.0

    def __init__(
        self,
        address: str | None = None,
        local_workers: int | None = None,
        wait_workers: float | None = None,
    ) -> None:
        from distributed import Client, LocalCluster

        self._cluster = None
        self.wait_workers = wait_workers
        if address is not None:
            try:
                self._client = Client(address, timeout="10s")
            except Exception as exc:
                raise ConfigError(
                    f"cannot connect to the Dask scheduler at {address} ({exc})",
                    where="--scheduler",
                    fix="start the scheduler and workers first, or use --dask-local N",
                ) from None
        else:
            n = default_workers() if local_workers is None else int(local_workers)
            if n < 1:
                raise ConfigError(f"--dask-local {n}: need at least 1 worker", where="--dask-local")
            self._cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=40,
            )
            self._client = Client(self._cluster)
        self.address = address or self._cluster.scheduler_address
        self.workers = self._await_workers()

    def _count(self) -> int:
        try:
            return len(self._client.scheduler_info().get("workers", {}))
        except Exception:
            return 0

    def _lost(self) -> bool:
        """The client has given up on the scheduler (it closes itself after failed reconnects)."""
        return getattr(self._client, "status", "running") in ("closing", "closed")

    def _await_workers(self, stop: Callable[[], bool] = lambda: False) -> int:
        """Wait until the scheduler has a worker, saying so on stderr every 30 s (0: lost)."""
        import sys

        t0 = time.monotonic()
        said = -math.inf
        while (n := self._count()) == 0 and not stop():
            if self._lost():
                return 0
            now = time.monotonic()
            if self.wait_workers is not None and now - t0 >= self.wait_workers:
                self.close()
                raise ConfigError(
                    f"no Dask worker joined the scheduler at {self.address} within "
                    f"{self.wait_workers:g} s",
                    where="--scheduler",
                    fix="start workers (dask worker ADDRESS) or raise --wait-workers",
                )
            if now - said >= self.notice_interval_s:
                said = now
                print(
                    f"the Dask scheduler at {self.address} has no workers "
                    f"(waiting {now - t0:.0f} s); start some with `dask worker {self.address}`",
                    file=sys.stderr,
                    flush=True,
                )
            time.sleep(0.2)
        return max(n, 1)

    def map_chunks(self, chunks, warm, stop=lambda: False, batch=1):
        from .worker import run_chunk

        lost = ConnectionError(f"the Dask scheduler at {self.address} was lost")
        if self._lost():
            for c in chunks:
                yield infrastructure_rows(c, set(), lost)
            return
        try:
            extra = {"batch": batch} if batch > 1 else {}
            futures = {
                self._client.submit(run_chunk, list(c), warm, pure=False, **extra): c
                for c in chunks
            }
        except Exception as exc:  # the scheduler is gone
            for c in chunks:
                yield infrastructure_rows(c, set(), exc)
            return
        pending = list(futures)
        last_check = time.monotonic()
        while pending and not stop():
            done = [f for f in pending if f.done()]
            if not done:
                if self._lost():
                    break
                if time.monotonic() - last_check > 5.0:
                    last_check = time.monotonic()
                    if self._count() == 0:
                        self._await_workers(stop)
                time.sleep(0.05)
                continue
            pending = [f for f in pending if f not in done]
            for fut in done:
                try:
                    rows = fut.result()
                except BaseException as exc:  # noqa: BLE001 - run_chunk itself never raises
                    if isinstance(exc, KeyboardInterrupt):
                        raise
                    rows = infrastructure_rows(futures[fut], set(), exc)
                yield rows
        if pending and self._lost() and not stop():
            for fut in pending:
                yield infrastructure_rows(futures[fut], set(), lost)
            return
        for fut in pending:
            with contextlib.suppress(Exception):
                fut.cancel()

    def close(self) -> None:
        try:
            with contextlib.suppress(Exception):
                self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()
