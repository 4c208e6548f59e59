"""The results file of a sweep: one Parquet file, rewritten atomically as results arrive.

Every flush writes the whole table to a temporary file beside the target, syncs it to disk and
renames it over the target (an atomic replace on POSIX and Windows). A sweep killed at any moment,
even by SIGKILL, leaves either the previous or the new complete file — never a partial row — and
a rerun skips the cases the file already holds.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import DataFormatError

__all__ = ["ResultStore", "read_results"]


def read_results(path: str | Path) -> pd.DataFrame:
    """Read a sweep's results file.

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
    if not p.is_file():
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
    if "case_index" in df.columns:
        df = df.sort_values("case_index", kind="stable").reset_index(drop=True)
    return df


class ResultStore:
    """Rows of a sweep, kept in memory and flushed to ``path`` (when given).

    Parameters
    ----------
    path : str or Path, optional
        The Parquet file; existing rows are loaded and their cases count as done.
    flush_interval_s : float
        Shortest time between two flushes [s] (a flush always happens on :meth:`close`).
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
        if self.path is not None and self.path.exists():
            self._existing = read_results(self.path)
            retry = set(retry)
            if retry and "status" in self._existing.columns:
                self._existing = self._existing[~self._existing["status"].isin(retry)]
        self.done: set[str] = set(self._existing.get("case_id", pd.Series(dtype=str)))
        self._dirty = False
        self._last_flush = time.monotonic()

    def add(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Record rows (a case already recorded is not recorded again)."""
        for row in rows:
            if row["case_id"] in self.done:
                continue
            self.done.add(row["case_id"])
            self._rows.append(dict(row))
            self._dirty = True
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def table(self) -> pd.DataFrame:
        """All rows, existing and new, ordered by ``case_index``."""
        new = pd.DataFrame(self._rows)
        parts = [df for df in (self._existing, new) if len(df)]
        if not parts:
            return pd.DataFrame(columns=["case_id", "case_index", "status", "success"])
        df = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
        return df.sort_values("case_index", kind="stable").reset_index(drop=True)

    def flush(self) -> None:
        """Write the whole table atomically (no-op without a path or new rows)."""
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
        self._dirty = False

    def close(self) -> None:
        """Flush what is left."""
        self.flush()
