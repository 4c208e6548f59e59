"""Summaries of a sweep's results table: counts by status, timings, best designs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

__all__ = ["summarise", "best_designs", "KEY_METRICS"]

#: Metrics shown in the summary tables.
KEY_METRICS = (
    "frequency_hz",
    "mean_lift_mg",
    "peak_actuator_force_mN",
    "mean_mech_power_mW",
    "specific_lift",
)


def _col(df: pd.DataFrame, name: str) -> pd.Series:
    return df[name] if name in df.columns else pd.Series([np.nan] * len(df), index=df.index)


def summarise(df: pd.DataFrame) -> dict[str, Any]:
    """Counts and timings of a results table.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results (see :func:`~templatedesign.sweep.read_results`).

    Returns
    -------
    dict
        ``cases``, ``by_status``, ``succeeded`` (solver success), ``verified`` (success and
        verification ok), ``failed``, ``median_solve_s``, ``median_verify_s``, ``inputs``,
        ``with_warnings`` (cases whose ``warnings`` column lists any: a requested bound missed,
        two spellings of one quantity).
    """
    ok = _col(df, "ok").fillna(False).astype(bool)
    success = _col(df, "success").fillna(False).astype(bool)
    by_status = {str(k): int(v) for k, v in _col(df, "status").value_counts().items()}
    return {
        "cases": int(len(df)),
        "by_status": by_status,
        "succeeded": int(success.sum()),
        "verified": int(ok.sum()),
        "failed": int(len(df) - ok.sum()),
        "median_solve_s": float(_col(df, "time.solve_s").median()),
        "median_verify_s": float(_col(df, "time.verify_s").median()),
        "inputs": [c.removeprefix("input.") for c in df.columns if c.startswith("input.")],
        "with_warnings": int(_col(df, "warnings").fillna("[]").astype(str).ne("[]").sum()),
    }


def best_designs(df: pd.DataFrame, k: int = 5, *, by: str = "objective") -> pd.DataFrame:
    """The ``k`` verified designs with the smallest ``by`` (a column, or a metric name).

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results.
    k : int
        How many.
    by : str
        Column to sort by, ascending (``objective``, ``metric.mean_mech_power_mW``, or a bare
        metric name such as ``peak_actuator_force_mN``).

    Returns
    -------
    pandas.DataFrame
        Case id, inputs, the sort column and the key metrics.
    """
    if by not in df.columns and f"metric.{by}" in df.columns:
        by = f"metric.{by}"
    ok = _col(df, "ok").fillna(False).astype(bool)
    good = df[ok]
    if by not in good.columns:
        return good.head(0)
    cols = ["case_id"] + [c for c in df.columns if c.startswith("input.")] + [by]
    cols += [
        f"metric.{m}" for m in KEY_METRICS if f"metric.{m}" in df.columns and f"metric.{m}" != by
    ]
    # the cycle mean of every model output (mean_<output>), whatever the model
    cols += [
        c
        for c in df.columns
        if c.startswith("metric.mean_") and c not in cols and c != "metric.mean_mech_power_mW"
    ]
    return good.sort_values(by, kind="stable").head(k)[cols].reset_index(drop=True)
