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
import sys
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
    "HUNG",
    "HANG_TIMEOUT_ENV",
]

Chunk = Sequence[Mapping[str, Any]]

#: Status of a case whose local worker stopped answering (no heartbeat) on two of its runs.
HUNG = "hung"
#: Environment variable: the shortest silence [s] after which a local worker is taken as stopped
#: or hung (default :data:`HANG_TIMEOUT_S`).
HANG_TIMEOUT_ENV = "TEMPLATEDESIGN_HANG_TIMEOUT_S"
#: Shortest silence of a local worker taken as a hang [s]; the timeout is the larger of this and
#: :data:`HANG_FACTOR` times the longest case so far.
HANG_TIMEOUT_S = 60.0
HANG_FACTOR = 5.0
#: Silence allowed before a worker's first heartbeat (it is starting: imports) [s].
STARTUP_S = 300.0
#: Runs of a case that hang before it is recorded as :data:`HUNG`.
HANG_ATTEMPTS = 2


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


class _Reporter:
    """The queue a local worker reports on, remembering the case in progress (for the
    heartbeat); every message goes through unchanged."""

    def __init__(self, queue: Any) -> None:
        self.queue = queue
        self.case: str | None = None

    def put(self, message: Any) -> None:
        kind, item = (*message, None, None)[:2] if isinstance(message, tuple) else (None, None)
        if kind == "start":
            self.case = item
        elif kind == "starts" and item:  # a batch: its first case stands for it
            self.case = next(iter(item))
        elif kind == "row" and isinstance(item, Mapping) and item.get("case_id") == self.case:
            self.case = None
        elif kind == "rows" and any(
            isinstance(r, Mapping) and r.get("case_id") == self.case for r in item or ()
        ):
            self.case = None
        self.queue.put(message)


def _die_with_parent(parent: int) -> None:
    """Ask Linux to SIGKILL this process when its parent dies (``PR_SET_PDEATHSIG``)."""
    import ctypes

    with contextlib.suppress(Exception):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent died before the request: go now
            os._exit(1)


def _worker_init(
    parent: int,
    queue: Any = None,
    stop_event: Any = None,
    beat_s: float = 2.0,
    death_signal: bool = False,
) -> None:
    """Initialiser of a local worker process.

    The parent decides what an interrupt means (it stops handing out cases, lets the running ones
    finish and commits them), so the worker ignores SIGINT and SIGTERM and stops after its case in
    progress when ``stop_event`` is set; the parent kills it (SIGKILL) to stop at once. A worker
    whose parent has died (e.g. SIGKILL) exits instead of lingering: at once on Linux with
    ``death_signal`` (``PR_SET_PDEATHSIG``; only when the parent's thread that starts the
    workers lives as long as the parent), else within half a second (a thread watches the
    parent's process id). Each case's start and row go to ``queue`` as they happen, and that
    thread sends a heartbeat ``("beat", (pid, case in progress))`` every ``beat_s`` seconds, by
    which the parent tells a stopped or hung worker (all its threads silent) from a slow case. When the pool shuts down, the worker leaves
    without tearing its interpreter down (:func:`_leave`).
    """
    import atexit
    import threading

    from .worker import set_reporting

    if death_signal and sys.platform.startswith("linux"):
        _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    reporter = _Reporter(queue) if queue is not None else None
    set_reporting(reporter, stop_event)
    pid = os.getpid()
    atexit.register(_leave)

    def watch() -> None:
        last = -math.inf
        while True:
            if os.getppid() != parent:
                os._exit(1)
            now = time.monotonic()
            if reporter is not None and now - last >= beat_s:
                last = now
                with contextlib.suppress(Exception):
                    reporter.queue.put(("beat", (pid, reporter.case)))
            time.sleep(min(0.5, beat_s))

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def hang_timeout_default() -> float:
    """The shortest silence [s] taken as a hung worker: :data:`HANG_TIMEOUT_ENV` if set, else
    :data:`HANG_TIMEOUT_S`."""
    text = os.environ.get(HANG_TIMEOUT_ENV, "").strip()
    if not text:
        return HANG_TIMEOUT_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(
            f"{HANG_TIMEOUT_ENV}={text!r}: need a positive number of seconds",
            where=HANG_TIMEOUT_ENV,
            fix=f"unset it for the default {HANG_TIMEOUT_S:g} s",
        )
    return value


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

    A worker that sends no heartbeat (every 2 s, from a thread) for longer than the hang timeout
    (the larger of ``hang_timeout_s`` and :data:`HANG_FACTOR` times the longest case so far) is
    stopped (SIGSTOP) or hung: it is killed, and its case comes back to be run on a new worker
    (the other cases in progress too, without being charged an attempt); a case whose worker
    goes silent on :data:`HANG_ATTEMPTS` runs is recorded with status :data:`HUNG`. Workers die
    with the parent (``PR_SET_PDEATHSIG`` on Linux, and a thread watching the parent).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: all cores). ``1`` runs in this process.
    hang_timeout_s : float, optional
        Shortest silence of a worker taken as a hang [s] (default: :data:`HANG_TIMEOUT_ENV` if
        set, else :data:`HANG_TIMEOUT_S`).
    """

    def __init__(self, workers: int | None = None, hang_timeout_s: float | None = None) -> None:
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ConfigError(f"workers = {self.workers}: need at least 1", where="--workers")
        timeout = hang_timeout_default() if hang_timeout_s is None else float(hang_timeout_s)
        if not (math.isfinite(timeout) and timeout > 0):
            raise ConfigError(
                f"hang_timeout_s = {hang_timeout_s!r}: need a positive number of seconds",
                where="hang_timeout_s",
            )
        self.hang_timeout_s = timeout
        self._pool = None
        self._longest = 0.0  # the longest case so far [s]
        self._hangs: dict[str, int] = {}  # case id -> runs on which its worker went silent

    def hang_timeout(self) -> float:
        """The silence [s] after which a worker is taken as stopped or hung now."""
        return max(self.hang_timeout_s, HANG_FACTOR * self._longest)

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
        import threading
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        from .worker import failure_row, run_chunk

        ctx = multiprocessing.get_context("spawn")
        messages = ctx.Queue()
        stop_event = ctx.Event()
        beat_s = min(2.0, self.hang_timeout_s / 5)
        # PR_SET_PDEATHSIG fires when the *thread* that started the worker ends: only from the
        # main thread, which lives as long as the process
        death_signal = threading.current_thread() is threading.main_thread()
        self._pool = ProcessPoolExecutor(
            max_workers=min(self.workers, max(len(chunks), 1)),
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(os.getpid(), messages, stop_event, beat_s, death_signal),
        )
        have: set[str] = set()
        started: set[str] = set()
        cases = {c["case_id"]: c for chunk in chunks for c in chunk}
        heard: dict[int, float] = {}  # worker pid -> when it was last heard (or first seen)
        beating: set[int] = set()  # workers that have sent a heartbeat
        running: dict[int, str | None] = {}  # worker pid -> its case in progress
        hung: list[dict[str, Any]] = []  # the workers killed for their silence
        tick = [time.monotonic()]

        def drain(timeout: float) -> list[dict[str, Any]]:
            rows = []
            while True:
                try:
                    kind, item = messages.get(timeout=timeout)
                except (_queue.Empty, OSError, EOFError, ValueError):
                    return rows
                timeout = 0.0
                if kind == "beat":
                    pid, cid = item
                    heard[pid] = time.monotonic()
                    beating.add(pid)
                    running[pid] = cid
                elif kind == "start":
                    started.add(item)
                elif kind == "starts":
                    started.update(item)
                else:
                    for row in item if kind == "rows" else [item]:
                        if row["case_id"] not in have:
                            have.add(row["case_id"])
                            rows.append(row)
                            took = row.get("time.total_s")
                            if isinstance(took, (int, float)) and math.isfinite(took):
                                self._longest = max(self._longest, float(took))

        def silent_workers() -> list[dict[str, Any]]:
            now = time.monotonic()
            if now - tick[0] > 1.0:  # this process was not running (suspended): not their fault
                for pid in heard:
                    heard[pid] += now - tick[0]
            tick[0] = now
            limit = self.hang_timeout()
            out = []
            for pid in list(getattr(self._pool, "_processes", None) or {}):
                silence = now - heard.setdefault(pid, now)
                if silence > (limit if pid in beating else max(limit, STARTUP_S)):
                    out.append({"pid": pid, "case": running.get(pid), "silence": silence})
            return out

        extra = {"batch": batch} if batch > 1 else {}
        futures = {self._pool.submit(run_chunk, chunk, warm, **extra): chunk for chunk in chunks}
        pending = set(futures)
        stopping = False
        killed = False
        while pending:
            if stop() and not stopping:  # finish the cases in progress, start no other
                stopping = True
                stop_event.set()
                for fut in pending:
                    fut.cancel()
            if rows := drain(0.05):  # the rows that arrived together: one commit
                yield rows
            if not (hung or killed) and (hung := silent_workers()):
                self._kill_workers(first=[h["pid"] for h in hung])  # the pool breaks: all go
                killed = True
                for h in hung:
                    row = self._hung(h, cases, have, failure_row)
                    if row is not None:
                        have.add(row["case_id"])
                        yield [row]
            done, pending = wait(pending, timeout=0.05, return_when=FIRST_COMPLETED)
            for fut in done:
                if fut.cancelled():
                    continue
                try:
                    rows = fut.result()
                except Exception as exc:  # the pool broke: a worker died (or was killed)
                    if rows := drain(0.2):
                        yield rows
                    if not killed:  # the others' rows would be dropped: stop them now
                        self._kill_workers()
                        killed = True
                    cause, blame = exc, started
                    if hung:  # only the silent workers' cases are charged a run
                        cause = TimeoutError("; ".join(h["message"] for h in hung))
                        blame = {h["case"] for h in hung} - {None}
                    lost = infrastructure_rows(futures[fut], have, cause, blame)
                    have.update(r["case_id"] for r in lost)
                    if lost:
                        yield lost
                    continue
                fresh = drain(0.0)
                fresh += [r for r in rows if r["case_id"] not in have]
                have.update(r["case_id"] for r in fresh)
                if fresh:
                    yield fresh
        self._shutdown()
        messages.close()

    def _shutdown(self) -> None:
        """End the pool once its tasks are done; a worker that does not exit (a stopped one,
        idle) is killed: every row is in by now."""
        from multiprocessing.connection import wait as wait_exit

        procs = list((getattr(self._pool, "_processes", None) or {}).values())
        manager = getattr(self._pool, "_executor_manager_thread", None)
        self._pool.shutdown(wait=False)
        deadline = time.monotonic() + min(30.0, self.hang_timeout())
        left = [p.sentinel for p in procs]
        while left and time.monotonic() < deadline:
            gone = wait_exit(left, timeout=max(0.0, deadline - time.monotonic()))
            left = [s for s in left if s not in gone]
        for proc in procs:
            if proc.sentinel in left:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(proc.pid, signal.SIGKILL)
        if manager is not None:  # the pool's own thread, which joins the workers
            manager.join(timeout=60.0)
        self._pool = None

    def _hung(self, hung, cases, have, failure_row) -> dict[str, Any] | None:
        """Say that a worker went silent; the row of its case if this was the case's last run
        (:data:`HANG_ATTEMPTS`), else ``None`` (the case goes back to the queue)."""
        cid = hung["case"]
        case = cases.get(cid) if cid is not None else None
        what = (
            f"a sweep worker (process {hung['pid']}) sent no heartbeat for "
            f"{hung['silence']:.0f} s (stopped or hung; timeout {self.hang_timeout():.0f} s)"
        )
        hung["message"] = f"{what}: killed"
        row = None
        if case is None or case.get("replay") or cid in have:
            fate = "its cases go back to the queue"
        else:
            runs = self._hangs[cid] = self._hangs.get(cid, 0) + 1
            if runs >= HANG_ATTEMPTS:
                msg = f"{what} on {runs} runs of this case: recorded as {HUNG}"
                row = failure_row(case, HUNG, msg)
                fate = f"case {case['index']} hung on {runs} runs: recorded as {HUNG!r}"
            else:
                fate = f"case {case['index']} goes back to the queue, on a new worker"
        print(f"templatedesign: {what}: killed; {fate}", file=sys.stderr, flush=True)
        return row

    def _kill_workers(self, first: Sequence[int] = ()) -> None:
        """SIGKILL the pool's workers (those of ``first`` before the others): they ignore
        SIGTERM, and a stopped one would never finish."""
        pids = list((getattr(self._pool, "_processes", None) or {}) if self._pool else ())
        for pid in [*first, *(p for p in pids if p not in first)]:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)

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
