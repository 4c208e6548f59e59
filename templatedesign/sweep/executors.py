"""Where sweep chunks run: local worker processes (the default) or a Dask cluster.

An executor takes chunks of cases and yields each chunk's rows as it completes. Plug-ins implement
:class:`Executor`'s two methods.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

from ..errors import ConfigError

__all__ = ["Executor", "LocalExecutor", "DaskExecutor", "default_workers"]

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
        self, chunks: Sequence[Chunk], warm: bool, stop: Callable[[], bool] = lambda: False
    ) -> Iterator[list[dict[str, Any]]]:
        """Yield the rows of each chunk as it completes (in completion order).

        Parameters
        ----------
        chunks : sequence of sequence of mapping
            Cases (as dicts) in chunks; a chunk's cases run in order on one worker.
        warm : bool
            Warm-start each case from its predecessor in the chunk.
        stop : callable
            Polled while waiting; when it returns True, stop yielding (the runner then shuts
            the workers down).
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers."""


def _rows(future, chunk: Chunk) -> list[dict[str, Any]]:
    """A finished chunk's rows; a chunk whose worker failed records an error row per case."""
    from .worker import failure_row

    try:
        return future.result()
    except Exception as exc:
        msg = f"worker failed: {type(exc).__name__}: {exc}"
        return [failure_row(case, "error", msg) for case in chunk]


def _worker_init(parent: int) -> None:
    """Initialiser of a local worker process.

    The parent decides what an interrupt means (it stops, flushes and shuts the pool down), so the
    worker ignores SIGINT; and a worker whose parent has died (e.g. SIGKILL) exits instead of
    lingering.
    """
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class LocalExecutor(Executor):
    """Worker processes on this machine (``spawn`` start method: safe with threads and CasADi).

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

    def map_chunks(self, chunks, warm, stop=lambda: False):
        from .worker import run_chunk

        if self.workers == 1:  # in this process: stop between cases, not only between chunks
            for chunk in chunks:
                yield run_chunk(chunk, warm, stop)
                if stop():
                    return
            return
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        self._pool = ProcessPoolExecutor(
            max_workers=min(self.workers, max(len(chunks), 1)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )
        futures = {self._pool.submit(run_chunk, chunk, warm): chunk for chunk in chunks}
        pending = set(futures)
        while pending and not stop():
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for fut in done:
                yield _rows(fut, futures[fut])

    def close(self) -> None:
        if self._pool is not None:
            procs = list((getattr(self._pool, "_processes", None) or {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:  # an interrupted sweep does not wait for running chunks
                if proc.is_alive():
                    proc.terminate()
            self._pool = None


class DaskExecutor(Executor):
    """A Dask distributed cluster: an existing scheduler or a new ``LocalCluster``.

    Parameters
    ----------
    address : str, optional
        Scheduler address (``tcp://host:8786``) of a running cluster.
    local_workers : int, optional
        Start a ``dask.distributed.LocalCluster`` with this many single-threaded worker processes.
    """

    def __init__(self, address: str | None = None, local_workers: int | None = None) -> None:
        from distributed import Client, LocalCluster

        self._cluster = None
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
            n = int(local_workers or default_workers())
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
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})) or 1)

    def map_chunks(self, chunks, warm, stop=lambda: False):
        from .worker import run_chunk

        futures = {self._client.submit(run_chunk, list(c), warm, pure=False): c for c in chunks}
        pending = list(futures)
        while pending and not stop():
            done = [f for f in pending if f.done()]
            if not done:
                time.sleep(0.05)
                continue
            pending = [f for f in pending if f not in done]
            for fut in done:
                yield _rows(fut, futures[fut])
        for fut in pending:
            fut.cancel()

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()
