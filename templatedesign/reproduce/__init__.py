"""The paper's figures and tables, one small module each.

Every module offers ``run(out_dir, *, quick=False, workers=None) -> FigureOutput``: it computes
the data (optimisations, sweeps, simulations), writes the figure as PNG and SVG and the data as
CSV into ``out_dir``, and returns the summary numbers. ``quick`` uses a small grid.
"""

from __future__ import annotations

import importlib

from ..design.formulation import FORMULATION_CHOICES as _SINGLE
from .base import FigureOutput, write_table

__all__ = ["FIGURES", "FORMULATION_CHOICES", "FigureOutput", "reproduce", "write_table"]

#: Every ``formulation`` :func:`reproduce` accepts: each formulation (and alias), and ``both``.
FORMULATION_CHOICES = (*_SINGLE, "both")

#: Figure name -> module (imported on demand).
FIGURES = {
    "fig2": "fig2",
    "fig3": "fig3",
    "fig4c": "fig4c",
    "fig4d": "fig4d",
    "fig5": "fig5",
    "fig6": "fig6",
    "table1": "table1",
    "pareto": "pareto",
    "robobee-envelope": "envelope",  # beyond the paper: hover + climb, robust
}


def reproduce(
    name: str,
    out_dir,
    *,
    quick: bool = False,
    workers: int | None = None,
    formulation: str = "ours",
    sets: tuple[str, ...] = (),
    data_dir=None,
    manifest=None,
) -> FigureOutput:
    """Reproduce one figure or table by name (see :data:`FIGURES`).

    Parameters
    ----------
    name : str
        Figure name.
    out_dir : str or Path
        Output folder (created).
    quick : bool
        Small grid (seconds to a minute) instead of the paper's scale.
    workers : int, optional
        Worker processes for sweeps (default: all cores).
    formulation : {"ours", "authors", "paper", "both"}
        Problem formulation of every design solved (:mod:`templatedesign.design.formulation`;
        ``paper`` is an alias of ``authors``). ``both`` runs the figure under each formulation,
        each into its own subfolder of ``out_dir`` (``ours/``, ``authors/``), and puts every PNG
        of the two side by side in ``out_dir/NAME_both.png`` (:mod:`.both`).
    sets : tuple of str
        ``KEY=VALUE`` config overrides applied to every design the figure solves (a sweep's grid
        keys keep the grid's values).
    data_dir, manifest : str or Path, optional
        Measured data folder and its manifest (Figs. 5 and 6).

    Returns
    -------
    FigureOutput
        Its summary starts with ``formulation``; under ``both`` it is ``{"formulation": "both",
        "ours": {...}, "authors": {...}}``, each formulation's summary as its own run gives it.
    """
    from dataclasses import replace

    from ..design.formulation import canonical_formulation
    from .both import BOTH, reproduce_both
    from .common import use_formulation

    if formulation == BOTH:

        def one(form, folder):
            return reproduce(
                name, folder, quick=quick, workers=workers, formulation=form, sets=sets,
                data_dir=data_dir, manifest=manifest,
            )  # fmt: skip

        return reproduce_both(one, name, out_dir)
    formulation = canonical_formulation(formulation)
    module = importlib.import_module(f".{FIGURES[name]}", __name__)
    data = {"data_dir": data_dir, "manifest": manifest} if name in ("fig5", "fig6") else {}
    with use_formulation(formulation, sets):
        out = module.run(out_dir, quick=quick, workers=workers, **data)
    head = {"formulation": formulation, **({"overrides": list(sets)} if sets else {})}
    return replace(out, summary={**head, **out.summary})
