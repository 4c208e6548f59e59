"""Pieces shared by the figure modules: base configs, sweeps into the output folder, derived
quantities of the paper's plots (actuator "mass", swept arc, stiffness ratio)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..config.files import build
from ..config.schema import validate

__all__ = [
    "SDAB_180",
    "current_formulation",
    "use_formulation",
    "original_design",
    "solve_config",
    "sweep_table",
    "add_scaling_columns",
    "FD_COLUMN",
    "power_fit",
    "weights_for_ratio",
]

#: The SDAB problem of Fig. 2 and Fig. 4: 180 mg requested, the paper's default weights.
SDAB_180: dict[str, Any] = {"preset": "sdab", "constraints": {"min_lift_mg": 180.0}}


#: The sweep column of the authors' FD∞: the peak aerodynamic part of the actuator force [mN].
FD_COLUMN = "metric.peak_aero_actuator_force_mN"

_SETTINGS: list[tuple[str, tuple[str, ...]]] = [("ours", ())]

#: Cases of a figure's sweep solved together (its cases start cold: the rows are those of one
#: case at a time, but for the timing columns). 128 designs per batch took 10 % less time per
#: design than 64, 256 another 3 % (``benchmarks/batched.py``).
FIGURE_BATCH = 128


def current_formulation() -> str:
    """The formulation the figures' configs are solved under (``ours`` unless set)."""
    return _SETTINGS[-1][0]


@contextmanager
def use_formulation(name: str, sets: Sequence[str] = ()) -> Iterator[None]:
    """Solve every config of the figures computed inside under formulation ``name``, with the
    ``KEY=VALUE`` overrides ``sets`` applied to each (as ``--set`` does)."""
    from ..config.files import apply_overrides
    from ..design.formulation import canonical_formulation

    name = canonical_formulation(name)  # unknown names fail here
    apply_overrides({}, list(sets))  # so do malformed overrides
    _SETTINGS.append((name, tuple(sets)))
    try:
        yield
    finally:
        _SETTINGS.pop()


def current_model_overrides() -> dict[str, Any]:
    """The ``model.*`` entries of the overrides the figures are computed with (``--set``,
    ``--calibration``), name -> value."""
    from ..config.files import apply_overrides

    model = apply_overrides({}, list(_SETTINGS[-1][1])).get("model", {})
    return dict(model) if isinstance(model, Mapping) else {}


def _with_formulation(raw: Mapping[str, Any]) -> dict[str, Any]:
    from ..config.files import apply_overrides

    name, sets = _SETTINGS[-1]
    out = apply_overrides(dict(raw), list(sets)) if sets else dict(raw)
    out.setdefault("formulation", name)
    return out


def original_design(preset: str) -> dict[str, float]:
    """A preset's initial design with the time scale of its template's drive frequency.

    delta = 1 / (knots f_drive) [ms]: the original design flaps at the frequency its template was
    recorded at (SDAB 160 Hz; its preset start delta = 0.0758 ms would be 164.9 Hz).
    """
    from ..models.robobee.wing import PRESETS

    spec = PRESETS[preset]
    delta = 1000.0 / (spec["template"]["knots"] * spec["drive_frequency_hz"])
    return {**spec["initial"], "delta": delta}


def weights_for_ratio(ratio: float) -> dict[str, float]:
    """Objective weights trading power against peak force: power/peak = ``ratio``, sum 1."""
    return {"power": ratio / (1.0 + ratio), "peak": 1.0 / (1.0 + ratio)}


def solve_config(
    raw: Mapping[str, Any],
    *,
    problems: dict | None = None,
    cache: dict | None = None,
    verify: bool = True,
    initial: Mapping[str, float] | None = None,
    evaluate_initial: bool = False,
    warm: bool = False,
):
    """Build and solve one config in this process, re-using compiled problems from ``problems``.

    Returns ``(built, result)``.
    """
    import warnings

    problems = {} if problems is None else problems
    cfg = validate(_with_formulation(raw), source="reproduce")
    built = build(cfg, source="reproduce", cache=cache)
    extra = {} if initial is None else {"initial": initial}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = built.solve(
            built.problem(problems),
            verify=verify,
            evaluate_initial=evaluate_initial,
            warm=warm,
            **extra,
        )
    return built, result


def sweep_table(
    name: str,
    out_dir: str | Path,
    base: Mapping[str, Any],
    grid: Mapping[str, Sequence[Any]],
    *,
    workers: int | None,
    cases: Sequence[Mapping[str, Any]] | None = None,
    progress: bool = True,
    batch: int | None = None,
) -> pd.DataFrame:
    """Run (or resume) a sweep whose results live in ``out_dir/name.parquet``; return its rows.

    ``cases`` (explicit entries, each combined with every grid point) may set several keys
    together. Every case starts cold from the preset's initial design, so a figure's numbers do
    not depend on the number of workers or on how a resumed sweep is cut into chunks; the cases
    are solved in batches of ``batch`` (default :data:`FIGURE_BATCH`; ``1``: one at a time). Under
    the ``authors`` formulation the file is ``name_authors.parquet``.
    """
    from ..sweep import expand_cases, run_sweep

    form = current_formulation()
    cases = expand_cases(_with_formulation(base), grid=grid, cases=cases, source=name)
    res = run_sweep(
        cases=cases,
        out=Path(out_dir) / (f"{name}.parquet" if form == "ours" else f"{name}_{form}.parquet"),
        workers=workers,
        progress=progress,
        warm=False,
        batch=FIGURE_BATCH if batch is None else batch,
    )
    ids = {c.case_id for c in cases}
    return res.table[res.table["case_id"].isin(ids)].reset_index(drop=True)


def add_scaling_columns(
    df: pd.DataFrame,
    *,
    force_ref_mN: float,
    qact_max_mm: float,
    k_act: float,
    k_phi: float | None = None,
) -> pd.DataFrame:
    """Columns of the paper's scaling analysis (IV-A.2, eq. 27-29).

    ``m_act``: peak actuator force x peak actuator displacement relative to the reference
    actuator (``force_ref_mN`` x ``qact_max_mm``; proportional to the piezo volume);
    ``arc_mm``: swept arc l = L_w x stroke amplitude [mm]; ``lift_per_mact``: F_L / m_act [mg];
    ``nonlinearity``: attained tau2 / tau1; ``k_tilde``: k_phi / (k_phi + k_act / tau1^2) (29).

    The authors' metrics (their code, ``useFDasFact``: the peak of the aerodynamic part of the
    actuator force, FD∞ = ``metric.peak_aero_actuator_force_mN``, in place of the peak force):
    ``m_act_authors`` = FD∞ x peak displacement relative to the same reference,
    ``lift_per_mact_authors`` = F_L / m_act_authors [mg] and ``specific_lift_authors`` = mean lift
    / FD∞ [mg/mN] (their Fig. 4C). NaN where a row has no FD∞ (a table written before the metric
    existed).
    """
    out = df.copy()
    F = out["metric.peak_actuator_force_mN"]
    x = out["metric.peak_actuator_displacement_mm"]
    out["m_act"] = F * x / (force_ref_mN * qact_max_mm)
    out["arc_mm"] = out["metric.wing_length_mm"] * np.radians(out["metric.stroke_amplitude_deg"])
    out["lift_per_mact"] = out["metric.mean_lift_mg"] / out["m_act"]
    fd = out[FD_COLUMN] if FD_COLUMN in out else pd.Series(np.nan, index=out.index)
    out["m_act_authors"] = fd * x / (force_ref_mN * qact_max_mm)
    out["lift_per_mact_authors"] = out["metric.mean_lift_mg"] / out["m_act_authors"]
    out["specific_lift_authors"] = out["metric.mean_lift_mg"] / fd
    out["nonlinearity"] = out["param.tau2"] / out["param.tau1"]
    kp = out["input.model.k_phi"] if "input.model.k_phi" in out else k_phi
    out["k_tilde"] = kp / (kp + k_act / out["param.tau1"] ** 2)
    return out


def power_fit(y: np.ndarray, x: np.ndarray, groups: np.ndarray | None = None) -> dict[str, Any]:
    """Least-squares exponent b of y ~ c_g x^b (one intercept per group), with a 95 % interval.

    Returns ``exponent``, ``ci`` ([low, high], Student t), ``stderr``, ``n``, ``r2``.
    """
    from scipy import stats

    y, x = np.log(np.asarray(y, float)), np.log(np.asarray(x, float))
    g = np.zeros(len(x), int) if groups is None else pd.factorize(np.asarray(groups))[0]
    ok = np.isfinite(y) & np.isfinite(x)
    y, x, g = y[ok], x[ok], g[ok]
    levels = np.unique(g)
    A = np.column_stack([x] + [(g == k).astype(float) for k in levels])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    dof = len(y) - A.shape[1]
    if dof <= 0:
        return {
            "exponent": float(coef[0]),
            "ci": [math.nan, math.nan],
            "stderr": math.nan,
            "n": int(len(y)),
            "r2": math.nan,
        }
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.pinv(A.T @ A)
    se = math.sqrt(cov[0, 0])
    t = float(stats.t.ppf(0.975, dof))
    ss_tot = float(((y - y.mean()) ** 2).sum())
    return {
        "exponent": float(coef[0]),
        "ci": [float(coef[0] - t * se), float(coef[0] + t * se)],
        "stderr": se,
        "n": int(len(y)),
        "r2": 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else math.nan,
    }
