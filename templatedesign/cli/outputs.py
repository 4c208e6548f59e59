"""Files the commands write on request: the HTML report (``--report``) and the animation
(``--animate``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["add_report_option", "add_animate_option", "design_outputs", "ANIMATION_NAME"]

#: File name of the animation in the output folder.
ANIMATION_NAME = "motion.gif"


def add_report_option(p, where: str = "in --out") -> None:
    """``--report``: a self-contained HTML report."""
    p.add_argument(
        "--report",
        action="store_true",
        help=f"write a self-contained report.html {where} (tables, inline figures, config)",
    )


def add_animate_option(p) -> None:
    """``--animate``: an animated GIF of the motion."""
    p.add_argument(
        "--animate",
        action="store_true",
        help=f"write {ANIMATION_NAME} in --out: the original and the optimised motion",
    )


def design_outputs(args, model, result, doc: dict[str, Any], config, timings) -> dict[str, str]:
    """Write the report and/or animation of ``optimize``; returns name -> path.

    ``doc`` is the run's JSON document (JSON-ready): the report takes its numbers from it, and
    the paths written are added to it under ``report`` and ``animation``.
    """
    import matplotlib

    matplotlib.use("Agg")
    out: dict[str, str] = {}
    folder = Path(args.out)
    if getattr(args, "animate", False):
        from ..present.animate import write_gif

        out["animation"] = str(write_gif(model, result, folder / ANIMATION_NAME))
        doc["animation"] = out["animation"]
    if getattr(args, "report", False):
        from ..config.toml_out import dumps
        from ..present.report import REPORT_NAME, design_report, write_report

        path = folder / REPORT_NAME
        doc["report"] = str(path)
        text = design_report(
            doc,
            model=model,
            result=result,
            config_toml=dumps(config.model_dump()),
            timings=timings,
        )
        out["report"] = str(write_report(text, path))
    return out
