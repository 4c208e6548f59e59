"""Summaries of a sweep's results table: counts by status, timings, best designs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

__all__ = ["summarise", "best_designs", "objective_groups", "KEY_METRICS", "OBJECTIVE_KEYS"]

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
        "with_warnings": int(
            _col(df, "warnings").astype(object).fillna("[]").astype(str).ne("[]").sum()
        ),
    }


#: Config keys (prefixes) whose values change what the objective measures: the weights, the
#: objective's form, the template it is computed on, the model and the formulation. Objective
#: values of cases that differ in one of them are not comparable.
OBJECTIVE_KEYS = (
    "weights.",
    "solver.objective",
    "solver.peak",
    "solver.power_smoothing",
    "solver.lse_sharpness",
    "template.",
    "preset",
    "model_factory",
    "formulation",
    "robust.",
    "operating_points",
)


def objective_groups(df: pd.DataFrame) -> pd.Series:
    """Which cases have comparable objective values: a label per row, equal within a group.

    Two cases are in one group when they agree in every input of :data:`OBJECTIVE_KEYS` (equal
    weights, objective form, template, model, formulation). The label names those inputs and
    their values (``"weights.power=0.5"``); it is ``""`` for every row when all cases agree.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results.

    Returns
    -------
    pandas.Series of str
    """
    keys = [
        c
        for c in df.columns
        if c.startswith("input.") and c.removeprefix("input.").startswith(OBJECTIVE_KEYS)
    ]
    if "formulation" in df.columns:
        keys.append("formulation")
    keys = [c for c in keys if df[c].astype(str).nunique(dropna=False) > 1]
    if not keys:
        return pd.Series([""] * len(df), index=df.index, dtype=object)

    def label(row) -> str:
        return ", ".join(f"{c.removeprefix('input.')}={_short(row[c])}" for c in keys)

    return df[keys].apply(label, axis=1).astype(object)


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def best_designs(
    df: pd.DataFrame, k: int = 5, *, by: str = "objective", descending: bool = False
) -> pd.DataFrame:
    """The ``k`` verified designs with the smallest (or largest) ``by`` (a column, or a metric).

    Objective values are comparable only between cases with the same weights, objective form,
    template, model and formulation (:func:`objective_groups`): ranked by ``objective``, the
    ``k`` best of *each* such group are returned, group after group, with the group's label in
    the column ``objective_group`` (present only when there are several groups). A metric
    (``by="metric.mean_lift_mg"``) ranks all cases together.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results.
    k : int
        How many (per group, for the objective).
    by : str
        Column to sort by (``objective``, ``metric.mean_mech_power_mW``, or a bare metric name
        such as ``peak_actuator_force_mN``).
    descending : bool
        Largest first (e.g. for a lift), instead of smallest first.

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
    groups = objective_groups(good) if by == "objective" else None
    several = groups is not None and groups.nunique() > 1
    cols = ["case_id"] + (["objective_group"] if several else [])
    cols += [c for c in df.columns if c.startswith("input.")] + [by]
    cols += [
        f"metric.{m}" for m in KEY_METRICS if f"metric.{m}" in df.columns and f"metric.{m}" != by
    ]
    # the cycle mean of every model output (mean_<output>), whatever the model
    cols += [
        c
        for c in df.columns
        if c.startswith("metric.mean_") and c not in cols and c != "metric.mean_mech_power_mW"
    ]
    ranked = good.sort_values(by, kind="stable", ascending=not descending)
    if not several:
        return ranked.head(k)[cols].reset_index(drop=True)
    ranked = ranked.assign(objective_group=groups)
    order = list(dict.fromkeys(groups.loc[good.sort_values("case_index").index]))
    parts = [ranked[ranked["objective_group"] == g].head(k) for g in order]
    return pd.concat(parts)[cols].reset_index(drop=True)
