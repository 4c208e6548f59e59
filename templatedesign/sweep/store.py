"""The results file of a sweep: one Parquet file, rewritten atomically, plus an append-only journal.

Every row is first appended to a journal beside the results file (``.NAME.journal.jsonl``, one JSON
line per case, flushed to disk as the row arrives), so a computed result is never lost. From time
to time, and at the end, the whole table is written to a temporary file, synced and renamed over the
Parquet file (an atomic replace), and the journal is emptied. A sweep killed at any moment, even by
SIGKILL, leaves a complete Parquet file (the previous or the new one, never a partial row) and a
journal whose complete lines are the rows computed since; :func:`read_results` and a rerun read
both, and a rerun skips every case they hold.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import DataFormatError

__all__ = ["ResultStore", "read_results", "journal_path"]


def journal_path(path: str | Path) -> Path:
    """The journal of the results file ``path``."""
    p = Path(path)
    return p.with_name(f".{p.name}.journal.jsonl")


def _read_journal(path: Path) -> list[dict[str, Any]]:
    rows = []
    if not path.exists():
        return rows
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:  # the line being written when the sweep was killed
                continue
            if isinstance(row, dict) and "case_id" in row:
                rows.append(row)
    return rows


def _sorted(df: pd.DataFrame) -> pd.DataFrame:
    if "case_index" in df.columns:
        df = df.sort_values("case_index", kind="stable")
    return df.reset_index(drop=True)


def _combine(parts: list[pd.DataFrame]) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame(columns=["case_id", "case_index", "status", "success"])
    df = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
    return _sorted(df.drop_duplicates("case_id", keep="first"))


def read_results(path: str | Path) -> pd.DataFrame:
    """Read a sweep's results: the Parquet file and the rows of its journal.

    Parameters
    ----------
    path : str or Path
        A Parquet file written by a sweep.

    Returns
    -------
    pandas.DataFrame
        One row per case, ordered by ``case_index``.
    """
    p = Path(path)
    journal = _read_journal(journal_path(p))
    if not p.is_file():
        if journal:
            return _combine([pd.DataFrame(journal)])
        raise DataFormatError(f"results file not found: {p}", fix="check the path")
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
    return _combine([df, pd.DataFrame(journal)])


def _jsonable(v: Any) -> Any:
    if hasattr(v, "item"):  # NumPy scalars
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else v
    return v


class ResultStore:
    """Rows of a sweep, journalled as they arrive and flushed to ``path`` (when given).

    Parameters
    ----------
    path : str or Path, optional
        The Parquet file; existing rows (and journalled ones) are loaded and their cases count as
        done.
    flush_interval_s : float
        Shortest time between two rewrites of the Parquet file [s] (one always happens on
        :meth:`close`; rows are journalled at once in any case).
    retry : iterable of str
        Statuses whose recorded rows are dropped so that their cases run again.
    """

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        flush_interval_s: float = 1.0,
        retry: Iterable[str] = (),
    ) -> None:
        self.path = None if path is None else Path(path)
        self.flush_interval_s = flush_interval_s
        self._rows: list[dict[str, Any]] = []
        self._existing = pd.DataFrame()
        self._journal = None
        if self.path is not None and (self.path.exists() or journal_path(self.path).exists()):
            self._existing = read_results(self.path)
            retry = set(retry)
            if retry and "status" in self._existing.columns:
                self._existing = self._existing[~self._existing["status"].isin(retry)]
        self.done: set[str] = set(self._existing.get("case_id", pd.Series(dtype=str)))
        self._dirty = bool(
            self.path is not None and journal_path(self.path).exists() and len(self._existing)
        )
        self._last_flush = time.monotonic()

    def add(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Record rows (a case already recorded is not recorded again)."""
        new = []
        for row in rows:
            if row["case_id"] in self.done:
                continue
            self.done.add(row["case_id"])
            self._rows.append(dict(row))
            new.append(row)
        if new and self.path is not None:
            if self._journal is None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._journal = open(journal_path(self.path), "a", encoding="utf-8")  # noqa: SIM115
            for row in new:
                line = json.dumps({k: _jsonable(v) for k, v in row.items()}, default=str)
                self._journal.write(line + "\n")
            self._journal.flush()
            os.fsync(self._journal.fileno())
        if new:
            self._dirty = True
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def table(self) -> pd.DataFrame:
        """All rows, existing and new, ordered by ``case_index``."""
        return _combine([self._existing, pd.DataFrame(self._rows)])

    def flush(self) -> None:
        """Write the whole table atomically and empty the journal (no-op without a path)."""
        self._last_flush = time.monotonic()
        if self.path is None or not self._dirty:
            return
        df = self.table()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        df.to_parquet(tmp, index=False)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)
        # The Parquet file now holds every journalled row: start an empty journal.
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        journal_path(self.path).unlink(missing_ok=True)
        self._dirty = False

    def close(self) -> None:
        """Flush what is left."""
        self.flush()
        if self._journal is not None:
            self._journal.close()
            self._journal = None
