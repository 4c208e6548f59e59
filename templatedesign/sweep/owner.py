"""Who writes a sweep's results: the owner record's liveness and its heartbeat.

A run of a sweep records itself as the owner of its results database (process id, host, the
process's start time, a heartbeat). The record is *live* while its process runs (on this
machine: the process of that number started when the owner's did, so a reused process id is
not taken for the owner) and its heartbeat, renewed every :data:`HEARTBEAT_S` by a thread, is
younger than :data:`STALE_OWNER_S`; on another machine the heartbeat alone decides.
"""

from __future__ import annotations

import os
import socket
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["STALE_OWNER_S", "HEARTBEAT_S", "process_start", "alive", "live_owner", "Heartbeat"]

#: An owner whose heartbeat is older than this is gone [s] (a live sweep beats every 30 s).
STALE_OWNER_S = 600.0
#: Interval of the owner's heartbeat [s].
HEARTBEAT_S = 30.0


def process_start(pid: int) -> str | None:
    """When process ``pid`` of this machine started (boot id and clock ticks), or ``None``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        ticks = stat.rsplit(")", 1)[1].split()[19]
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except (OSError, IndexError):
        return None
    return f"{boot}:{ticks}"


def alive(pid: int, host: str) -> bool:
    """Whether process ``pid`` runs (on another ``host``: cannot tell, so yes)."""
    if host != socket.gethostname():
        return True  # cannot tell: the heartbeat decides
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def live_owner(pid: Any, host: Any, heartbeat: Any, started: Any) -> bool:
    """Whether an owner record (its pid, host, heartbeat [s since the epoch] and start) names a
    sweep that is still running."""
    if not isinstance(pid, int) or not isinstance(host, str):
        return False
    if time.time() - float(heartbeat or 0.0) >= STALE_OWNER_S:
        return False  # a live sweep beats every 30 s
    if host != socket.gethostname():
        return True  # cannot look at its process: the heartbeat decides
    if not alive(pid, host):
        return False
    now = process_start(pid)
    return started is None or now is None or now == started  # else a reused process id


class Heartbeat:
    """Renew this process's heartbeat in the owner record of ``database`` every
    :data:`HEARTBEAT_S`, from a daemon thread with its own connection, until :meth:`stop`."""

    def __init__(self, database: Path) -> None:
        self._stop = threading.Event()
        self._target = str(database)
        self._thread = threading.Thread(target=self._run, name="sweep-heartbeat", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        db = None
        while not self._stop.wait(HEARTBEAT_S):
            try:
                db = db or sqlite3.connect(self._target, timeout=5)
                with db:
                    db.execute(
                        "UPDATE owner SET heartbeat = ? WHERE pid = ? AND host = ?",
                        (time.time(), os.getpid(), socket.gethostname()),
                    )
            except sqlite3.Error:
                pass  # busy or full: the next beat tries again
        if db is not None:
            db.close()

    def stop(self) -> None:
        """End the heartbeat."""
        self._stop.set()
