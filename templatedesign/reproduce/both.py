"""``--formulation both``: a figure reproduced under every formulation, its PNGs side by side.

Each formulation's run writes into its own subfolder of the output folder (``ours/``,
``authors/``), so nothing is overwritten; every PNG the runs have in common is composed into one
figure with a titled column per formulation, ``NAME_both.png`` in the output folder. The summary
holds each run's own summary under its formulation's name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from ..design.formulation import FORMULATIONS
from ..present.compose import side_by_side
from .base import FigureOutput

__all__ = ["BOTH", "compose_outputs", "reproduce_both"]

#: The name of the choice that runs every formulation.
BOTH = "both"

#: Column titles of the composed figures.
_TITLES = {"ours": "formulation: ours", "authors": "formulation: authors (their code's)"}


def reproduce_both(
    run: Callable[[str, Path], FigureOutput], name: str, out_dir: str | Path
) -> FigureOutput:
    """Run a figure under each formulation and compose the results.

    Parameters
    ----------
    run : callable
        ``run(formulation, out_dir) -> FigureOutput``: the figure under one formulation.
    name : str
        Figure name.
    out_dir : str or Path
        Output folder; each formulation's files go into ``out_dir/FORMULATION/``.

    Returns
    -------
    FigureOutput
        Summary ``{"formulation": "both", "ours": {...}, "authors": {...}}``; files: every
        run's, then the composed PNGs.
    """
    out_dir = Path(out_dir)
    outputs = {form: run(form, out_dir / form) for form in FORMULATIONS}
    return compose_outputs(name, outputs, out_dir)


def compose_outputs(
    name: str, outputs: Mapping[str, FigureOutput], out_dir: str | Path
) -> FigureOutput:
    """One :class:`FigureOutput` of the runs ``outputs`` (formulation -> output), with the PNGs
    they share (by file name) put side by side in ``out_dir/STEM_both.png``."""
    out_dir = Path(out_dir)
    forms = list(outputs)
    pngs = [
        {Path(p).name: Path(p) for p in o.files if Path(p).suffix == ".png"}
        for o in outputs.values()
    ]
    shared = [n for n in pngs[0] if all(n in d for d in pngs[1:])]
    composed = [
        side_by_side(
            [d[n] for d in pngs],
            [_TITLES.get(f, f) for f in forms],
            out_dir / f"{Path(n).stem}_both.png",
        )
        for n in shared
    ]
    files = [p for o in outputs.values() for p in o.files] + composed
    notes = [f"{f}: {note}" for f, o in outputs.items() for note in o.notes]
    summary = {"formulation": BOTH, **{f: dict(o.summary) for f, o in outputs.items()}}
    return FigureOutput(name, summary, files, notes)
