"""The results of a sweep: an SQLite database (the record) exported to a Parquet file (the product).

Every finished case is committed at once as one row of an SQLite database beside the results file
(``.NAME.db``, write-ahead log), so a sweep killed at any moment, even by SIGKILL, loses no
finished case. (The log is not synced to the disk at every commit, ``synchronous=NORMAL``: after
a crash of the operating system or a power cut, the last rows may have to be computed again; the
database stays consistent.) A case run again (``--retry``, or after an infrastructure
failure) gets the next attempt number and its latest attempt is the one kept. The Parquet file
``NAME`` is exported from the database atomically (written to a temporary file, synced, renamed)
at the end of a run, when it is interrupted, and periodically in between; the periodic export is
spaced so that it takes at most a tenth of the run's time, and it streams the rows in batches, so
neither its memory nor its share of the run grows with the number of rows.

A run of a sweep registers as the database's owner (process id, host, a fingerprint of the sweep's
cases); a second, *different* sweep on the same file while the first is alive is refused
(:class:`StoreBusyError`, exit code 2 on the command line), and so is a second run of the same
sweep. An old-style journal (``.NAME.journal.jsonl``, from earlier versions) beside a Parquet file
is imported into the database (journal rows win) and removed.
"""

from __future__ import annotations

import glob
import json
import os
import socket
import sqlite3
import sys
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import DataFormatError, UserInputError
from .owner import Heartbeat, alive, live_owner, process_start
from .rows import arrow_batch, jsonable, merge_kind, read_journal
from .rows import kind as value_kind
from .units import with_units

__all__ = [
    "ResultStore",
    "StoreBusyError",
    "StoreWriteError",
    "read_results",
    "database_path",
    "journal_path",
    "INFRASTRUCTURE_ERROR",
]

#: Status of a case whose worker died or whose cluster was lost (retried by a plain rerun).
INFRASTRUCTURE_ERROR = "infrastructure_error"

_SCHEMA = 1
_BATCH = 2000  # rows per Parquet row group (and per read of the database)


class StoreBusyError(UserInputError):
    """Another live sweep is writing the same results."""


class StoreWriteError(UserInputError):
    """The results database or the Parquet file cannot be written (a full disk, a read-only
    folder); the cases committed before are kept.

    Attributes
    ----------
    result : object or None
        The partial :class:`~templatedesign.sweep.SweepResult` when raised by
        :func:`~templatedesign.sweep.run_sweep` (``None`` otherwise).
    """

    result = None


_WRITE_FAILURES = ("full", "readonly", "read-only", "disk i/o", "unable to open")


def _is_write_failure(exc: BaseException) -> bool:
    text = str(exc).lower()
    return isinstance(exc, sqlite3.OperationalError) and any(w in text for w in _WRITE_FAILURES)


def _ro_uri(path: Path) -> str:
    """The read-only SQLite URI of ``path``: any legal file name (``#``, ``?``, ``%``, spaces,
    non-ASCII) percent-encoded, so that SQLite opens exactly that file."""
    return path.resolve().as_uri() + "?mode=ro"


def journal_path(path: str | Path) -> Path:
    """The old-style journal of the results file ``path`` (read and imported, no longer written)."""
    p = Path(path)
    return p.with_name(f".{p.name}.journal.jsonl")


def database_path(path: str | Path) -> Path:
    """The SQLite database that records the results file ``path``."""
    p = Path(path)
    return p.with_name(f".{p.name}.db")


def _latest(df: pd.DataFrame) -> pd.DataFrame:
    if "case_id" in df.columns:
        df = df.drop_duplicates("case_id", keep="last")
    if "case_index" in df.columns:
        df = df.sort_values("case_index", kind="stable")
    return df.reset_index(drop=True)


def _read_parquet(p: Path) -> pd.DataFrame:
    if p.is_dir():
        raise DataFormatError(
            "is a folder, not a results file", where=str(p), fix="give the .parquet file"
        )
    try:
        df = pd.read_parquet(p)
    except Exception as exc:
        raise DataFormatError(
            f"not a readable Parquet file ({type(exc).__name__}: {exc})",
            where=str(p),
            fix="give a file written by `templatedesign sweep --out`",
        ) from None
    if "case_id" not in df.columns:
        raise DataFormatError(
            "no case_id column: not a sweep results file",
            where=str(p),
            fix="give a file written by `templatedesign sweep --out`",
        )
    return df


def read_results(path: str | Path) -> pd.DataFrame:
    """Read a sweep's results, including rows not yet exported to the Parquet file.

    Parameters
    ----------
    path : str or Path
        A Parquet file written by a sweep. When its database (``.NAME.db``) is beside it, the rows
        are read from the database (it holds every finished case); an old-style journal is merged.

    Returns
    -------
    pandas.DataFrame
        One row per case (its latest attempt), ordered by ``case_index``.
    """
    p = Path(path)
    if database_path(p).exists():
        with ResultStore(p, readonly=True) as store:
            if not store.exported():
                return store.table()
        return _read_parquet(p)  # up to date: the fast path
    journal = read_journal(journal_path(p))
    if not p.exists():
        if journal:
            return _latest(pd.DataFrame(journal))
        raise DataFormatError(f"results file not found: {p}", fix="check the path")
    df = _read_parquet(p)
    return _latest(pd.concat([df, pd.DataFrame(journal)], ignore_index=True)) if journal else df


class ResultStore:
    """The rows of a sweep, committed one by one and exported to ``path`` (when given).

    Parameters
    ----------
    path : str or Path, optional
        The Parquet results file (its database is ``.NAME.db`` beside it). Without a path, the
        rows live in an in-memory database.
    export_interval_s : float
        Shortest time between two periodic exports of the Parquet file [s] (there is always one
        on :meth:`close`; each row is committed to the database at once in any case).
    retry : iterable of str
        Statuses whose recorded cases count as not done, so that they run again.
    owner : str, optional
        Fingerprint of the sweep that writes: registers this process as the database's owner
        (see :meth:`claim`).
    readonly : bool
        Only read (no owner, no export, no import of an old journal).
    synchronous : {"NORMAL", "FULL"}
        SQLite's ``synchronous`` setting: ``"NORMAL"`` (a commit survives a killed process) or
        ``"FULL"`` (it also survives a crash of the operating system; about 20x slower commits).
    force_unlock : bool
        With ``owner``: take the results over even from an owner that looks alive (a warning on
        stderr).

    Raises
    ------
    StoreBusyError
        ``owner`` is given and another live process owns the database.
    StoreWriteError
        The database cannot be written (a full disk, a read-only folder).
    DataFormatError
        The database or an old journal is damaged.
    """

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        export_interval_s: float = 10.0,
        retry: Iterable[str] = (),
        owner: str | None = None,
        readonly: bool = False,
        synchronous: str = "NORMAL",
        force_unlock: bool = False,
    ) -> None:
        if synchronous not in ("NORMAL", "FULL"):
            raise ValueError(f"synchronous = {synchronous!r}: use 'NORMAL' or 'FULL'")
        self._synchronous = synchronous
        self.path = None if path is None else Path(path)
        self.export_interval_s = float(export_interval_s)
        self.retry = set(retry) | {INFRASTRUCTURE_ERROR}
        self._owner = owner
        self._readonly = readonly
        self._dirty = False
        self._last_export = time.monotonic()
        self._export_cost = 0.0
        self._columns: dict[str, str | None] = {}
        #: units of columns that their names do not tell (:func:`~.units.case_units`)
        self.units: dict[str, str] = {}
        self._empty = False
        self._beat: Heartbeat | None = None
        self._export_failed: str | None = None
        self._db = self._connect()
        try:
            self._load_columns()
            if owner is not None:
                self.claim(owner, force=force_unlock)
            if not readonly and self.path is not None:
                self._remove_stale_temporaries()
                self._migrate()
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise self._db_error(exc) from None
        if not readonly and self.path is not None and len(self) and not self.exported():
            self._dirty = True  # an earlier run stopped before its export: bring it up to date

    # -- database -------------------------------------------------------------------------------

    def _db_error(self, exc: Exception) -> UserInputError:
        return self._write_error(exc) if _is_write_failure(exc) else self._damaged(exc)

    def _write_error(self, exc: BaseException, *, export: bool = False) -> StoreWriteError:
        db = database_path(self.path) if self.path else ":memory:"
        why = getattr(exc, "strerror", None) or str(exc)
        if export:
            return StoreWriteError(
                f"cannot write the results file ({why})",
                where=str(self.path),
                fix=f"free some space or make the folder writable, then rerun the same command: "
                f"every finished case is in the database {db} and is exported then",
            )
        return StoreWriteError(
            f"cannot write the sweep's results database ({why})",
            where=str(db),
            fix="free some space or make the folder writable (or choose another --out), then "
            "rerun the same command: the cases recorded so far are kept",
        )

    def _damaged(self, exc: Exception) -> DataFormatError:
        db = database_path(self.path) if self.path else ":memory:"
        return DataFormatError(
            f"the sweep's results database is damaged or not a database ({exc})",
            where=str(db),
            fix=f"move it away: a rerun rebuilds it from {self.path} (rows not yet exported "
            "there are computed again)",
        )

    def _connect(self) -> sqlite3.Connection:
        if self.path is None:
            target = ":memory:"
        else:
            target = str(database_path(self.path))
            if self.path.is_dir():
                raise DataFormatError(
                    "is a folder", where=str(self.path), fix="give a .parquet file name"
                )
        try:
            if self._readonly and self.path is not None:
                db = sqlite3.connect(_ro_uri(Path(target)), uri=True, timeout=30)
            else:
                if self.path is not None:
                    try:
                        self.path.parent.mkdir(parents=True, exist_ok=True)
                    except OSError as exc:
                        raise UserInputError(
                            f"cannot create the folder of the results ({exc.strerror or exc})",
                            where=str(self.path),
                            fix="choose an --out in a folder you can write",
                        ) from None
                db = sqlite3.connect(target, timeout=30)
            if not self._readonly:
                db.execute("PRAGMA journal_mode=WAL")
                db.execute(f"PRAGMA synchronous={self._synchronous}")
                db.executescript(
                    "BEGIN;"
                    "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);"
                    "CREATE TABLE IF NOT EXISTS results (case_id TEXT PRIMARY KEY,"
                    " case_index INTEGER NOT NULL, attempt INTEGER NOT NULL, status TEXT,"
                    " row TEXT NOT NULL);"
                    "CREATE TABLE IF NOT EXISTS columns (name TEXT PRIMARY KEY,"
                    " seq INTEGER NOT NULL, kind TEXT);"
                    "CREATE TABLE IF NOT EXISTS owner (id INTEGER PRIMARY KEY CHECK (id = 1),"
                    " sweep TEXT, pid INTEGER, host TEXT, heartbeat REAL);"
                    f"INSERT OR IGNORE INTO meta VALUES ('schema', '{_SCHEMA}');"
                    "COMMIT;"
                )
                cols = {r[1] for r in db.execute("PRAGMA table_info(owner)")}
                if "started" not in cols:  # the owner's process start (a reused pid is stale)
                    db.execute("ALTER TABLE owner ADD COLUMN started TEXT")
            elif db.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0] == 0:
                self._empty = True  # being created by its writer right now: no rows yet
                return db
            (schema,) = db.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone() or (
                None,
            )
        except sqlite3.OperationalError as exc:
            if _is_write_failure(exc):
                raise self._write_error(exc) from None
            raise self._damaged(exc) from None
        except sqlite3.DatabaseError as exc:
            raise self._damaged(exc) from None
        if schema != str(_SCHEMA):
            db.close()
            raise self._damaged(RuntimeError(f"schema {schema!r}, expected {_SCHEMA}"))
        return db

    def _load_columns(self) -> None:
        if self._empty:
            return
        for name, kind in self._db.execute("SELECT name, kind FROM columns ORDER BY seq"):
            self._columns[name] = kind

    def _remove_stale_temporaries(self) -> None:
        """Remove export files left by a process killed while exporting (``.NAME.PID.tmp``)."""
        assert self.path is not None
        for tmp in self.path.parent.glob(f".{glob.escape(self.path.name)}.*.tmp"):
            pid = tmp.name[len(self.path.name) + 2 : -4]
            if pid.isdigit() and not alive(int(pid), socket.gethostname()):
                tmp.unlink(missing_ok=True)

    def _migrate(self) -> None:
        """Import an existing Parquet file (into a new database) and an old-style journal."""
        assert self.path is not None
        journal = journal_path(self.path)
        (n,) = self._db.execute("SELECT COUNT(*) FROM results").fetchone()
        rows: list[dict[str, Any]] = []
        if n == 0 and self.path.exists():
            rows += _read_parquet(self.path).to_dict("records")
        rows += read_journal(journal)
        if rows:
            self.add(rows, _attempt=False)
            self._dirty = True
        if journal.exists():
            self.export()
            journal.unlink(missing_ok=True)

    def claim(self, sweep: str, *, force: bool = False) -> None:
        """Register this process as the writer of ``sweep``; refuse if another live one is.

        An owner record is live when its process runs (on this machine: the process of that
        number started when the owner's did) and its heartbeat is younger than
        :data:`~templatedesign.sweep.owner.STALE_OWNER_S`; on another machine the heartbeat alone decides.

        Parameters
        ----------
        sweep : str
            Fingerprint of the sweep.
        force : bool
            Take the results over from a live owner too, with a warning on stderr.

        Raises
        ------
        StoreBusyError
            The owner record names another process that is live (and ``force`` is false).
        """
        me = (os.getpid(), socket.gethostname())
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            cur = self._db.execute(
                "SELECT sweep, pid, host, heartbeat, started FROM owner"
            ).fetchone()
            if cur is not None and (cur[1], cur[2]) != me and live_owner(*cur[1:]):
                other, pid, host = cur[:3]
                if force:
                    print(
                        f"templatedesign: warning: taking over {self.path} from process {pid} on "
                        f"{host} (--force-unlock); if that sweep is still running, two sweeps "
                        "now write these results",
                        file=sys.stderr,
                        flush=True,
                    )
                else:
                    what = (
                        "this sweep is already running"
                        if other == sweep
                        else "another sweep is writing these results"
                    )
                    raise StoreBusyError(
                        f"{what} (process {pid} on {host})",
                        where=str(self.path),
                        fix="wait for it to finish, or give this sweep another --out; if that "
                        "process is not a sweep of these results, rerun with --force-unlock",
                    )
            self._db.execute(
                "INSERT OR REPLACE INTO owner (id, sweep, pid, host, heartbeat, started)"
                " VALUES (1, ?, ?, ?, ?, ?)",
                (sweep, *me, time.time(), process_start(me[0])),
            )
        self._owner = sweep
        if self.path is not None and self._beat is None:
            self._beat = Heartbeat(database_path(self.path))

    def _release(self) -> None:
        if self._beat is not None:
            self._beat.stop()
            self._beat = None
        try:
            with self._db:
                self._db.execute(
                    "DELETE FROM owner WHERE pid = ? AND host = ?",
                    (os.getpid(), socket.gethostname()),
                )
        except sqlite3.Error:
            pass  # e.g. a full disk: the next run finds this process gone

    def chain_length(self, sweep: str, default: int) -> int:
        """The warm-start chain length of ``sweep``: the one recorded by its first run, else
        ``default`` (then recorded)."""
        key = f"chain:{sweep}"
        try:
            with self._db:
                self._db.execute("INSERT OR IGNORE INTO meta VALUES (?, ?)", (key, str(default)))
            got = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        except sqlite3.DatabaseError as exc:
            raise self._db_error(exc) from None
        try:
            return max(1, int(got[0]))
        except (TypeError, ValueError):
            return default

    # -- rows -----------------------------------------------------------------------------------

    @property
    def done(self) -> set[str]:
        """Case ids with a recorded row whose status is not to be retried."""
        marks = ",".join("?" * len(self.retry))
        q = f"SELECT case_id FROM results WHERE status IS NULL OR status NOT IN ({marks})"
        return {cid for (cid,) in self._db.execute(q, tuple(self.retry))}

    def attempts(self, case_id: str) -> int:
        """How many times ``case_id`` has been recorded (0: never)."""
        r = self._db.execute("SELECT attempt FROM results WHERE case_id = ?", (case_id,))
        got = r.fetchone()
        return 0 if got is None else int(got[0])

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0])

    def add(self, rows: Iterable[Mapping[str, Any]], *, _attempt: bool = True) -> None:
        """Commit rows (a case recorded before gets its next attempt, and this row wins)."""
        new_cols: dict[str, str | None] = {}
        values = []
        for row in rows:
            clean = {str(k): jsonable(v) for k, v in row.items()}
            cid, idx = clean.get("case_id"), clean.get("case_index")
            if not isinstance(cid, str) or not isinstance(idx, int):
                raise DataFormatError(
                    f"a result row needs a string case_id and an integer case_index "
                    f"(got {cid!r}, {idx!r})",
                    where=str(self.path or "sweep results"),
                    fix="this row is not from a sweep; remove it",
                )
            for k, v in clean.items():
                kind = value_kind(v)
                old = self._columns.get(k, "?")
                merged = kind if old == "?" else merge_kind(old, kind)
                if old != merged:
                    self._columns[k] = merged
                    new_cols[k] = merged
            values.append(
                (cid, idx, clean.get("status"), json.dumps(clean, default=str, allow_nan=True))
            )
        if not values:
            return
        step = "attempt + 1" if _attempt else "attempt"
        try:
            with self._db:
                self._db.executemany(
                    "INSERT INTO results VALUES (?, ?, 1, ?, ?) ON CONFLICT(case_id) DO UPDATE SET"
                    f" case_index = excluded.case_index, attempt = {step},"
                    " status = excluded.status, row = excluded.row",
                    values,
                )
                if new_cols:
                    base = len(self._columns)
                    self._db.executemany(
                        "INSERT INTO columns VALUES (?, ?, ?) ON CONFLICT(name) DO UPDATE SET"
                        " kind = excluded.kind",
                        [(k, base + i, kind) for i, (k, kind) in enumerate(new_cols.items())],
                    )
                self._db.execute(
                    "INSERT INTO meta VALUES ('changes', '1') ON CONFLICT(key) DO UPDATE SET"
                    " value = CAST(value AS INTEGER) + 1"
                )
                if self._owner is not None:
                    self._db.execute("UPDATE owner SET heartbeat = ?", (time.time(),))
        except sqlite3.DatabaseError as exc:
            raise self._db_error(exc) from None
        self._dirty = True
        self.maybe_export()

    def _iter_rows(self) -> Iterator[list[dict[str, Any]]]:
        if self._empty:
            return
        cur = self._db.execute("SELECT case_id, row FROM results ORDER BY case_index, case_id")
        while batch := cur.fetchmany(_BATCH):
            yield [self._decode(cid, r) for (cid, r) in batch]

    def _decode(self, case_id: str, text: Any) -> dict[str, Any]:
        """A row of the database as recorded (a row that is not a JSON object: damaged)."""
        try:
            row = json.loads(text)
        except (TypeError, ValueError) as exc:
            row = exc
        if isinstance(row, dict):
            return row
        db = database_path(self.path) if self.path else ":memory:"
        raise DataFormatError(
            f"the row of case {case_id!r} in the sweep's results database is damaged (not a "
            f"JSON object: {str(text)[:60]!r})",
            where=str(db),
            fix=f'delete that row (sqlite3 {db} "DELETE FROM results WHERE case_id = '
            f"'{case_id}'\") and rerun the sweep, which computes the case again; or move the "
            f"database away: a rerun rebuilds it from {self.path}",
        )

    def table(self) -> pd.DataFrame:
        """All rows (latest attempts), ordered by ``case_index``."""
        cols = list(self._columns)
        parts = [pd.DataFrame(b) for b in self._iter_rows()]
        if not parts:
            return pd.DataFrame(columns=cols or ["case_id", "case_index", "status", "success"])
        df = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
        return df.reindex(columns=[c for c in cols if c in df.columns] or df.columns)

    # -- export ---------------------------------------------------------------------------------

    def maybe_export(self) -> None:
        """Export if the last export is long enough ago (at most ~10 % of the time exporting)."""
        wait = max(self.export_interval_s, 10.0 * self._export_cost)
        if self._dirty and time.monotonic() - self._last_export >= wait:
            try:
                self.export()
            except Exception as exc:  # a full disk, a read-only folder: the database holds all
                why = getattr(exc, "strerror", None) or str(exc)
                if self._export_failed != why:
                    print(
                        f"templatedesign: cannot update {self.path} now ({why}); every finished "
                        "case is in its database, the export is tried again later",
                        file=sys.stderr,
                        flush=True,
                    )
                self._export_failed = why

    def _changes(self) -> int:
        got = self._db.execute("SELECT value FROM meta WHERE key = 'changes'").fetchone()
        return int(got[0]) if got else 0

    def exported(self) -> bool:
        """Whether the Parquet file holds exactly the rows of the database."""
        if self._empty or self.path is None or not self.path.is_file():
            return False
        got = self._db.execute("SELECT value FROM meta WHERE key = 'exported'").fetchone()
        if got is None or int(got[0]) != self._changes():
            return False
        try:  # a file replaced or copied over since: its row count tells (from its footer)
            import pyarrow.parquet as pq

            return pq.read_metadata(self.path).num_rows == len(self)
        except Exception:
            return False

    def _schema(self):
        import pyarrow as pa

        types = {"bool": pa.bool_(), "int": pa.int64(), "float": pa.float64(), None: pa.null()}
        return pa.schema([(k, types.get(kind, pa.string())) for k, kind in self._columns.items()])

    def export(self) -> None:
        """Write every row to the Parquet file atomically, streaming in batches (needs a path)."""
        self._last_export = time.monotonic()
        if self.path is None or self._readonly or not self._dirty:
            return
        import pyarrow.parquet as pq

        t0 = time.perf_counter()
        schema = with_units(self._schema(), self.units)
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            self._db.execute("BEGIN")  # one snapshot: the rows and the change count agree
            try:
                changes = self._changes()
                with pq.ParquetWriter(tmp, schema) as writer:
                    for batch in self._iter_rows():
                        writer.write_table(arrow_batch(batch, schema))
            finally:
                self._db.execute("COMMIT")
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
            with self._db:
                self._db.execute(
                    "INSERT OR REPLACE INTO meta VALUES ('exported', ?)", (str(changes),)
                )
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self._dirty = False
        self._last_export = time.monotonic()
        self._export_cost = time.perf_counter() - t0

    def close(self) -> None:
        """Export what is left and release ownership (an in-memory store stays readable).

        Raises
        ------
        StoreWriteError
            The final export failed (the database, which holds every row, is closed all the
            same; a rerun exports).
        """
        try:
            if not self._readonly:
                try:
                    self.export()
                except (OSError, sqlite3.Error) as exc:
                    raise self._write_error(exc, export=True) from None
                except Exception as exc:  # pyarrow's own errors of a failed write
                    if type(exc).__module__.startswith("pyarrow"):
                        raise self._write_error(exc, export=True) from None
                    raise
        finally:
            try:
                if not self._readonly and self._owner is not None:
                    self._release()
            finally:
                if self.path is not None:
                    self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
