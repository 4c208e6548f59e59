"""Draw the figures of docs/guide.md into docs/figures/.

Run from the repository root::

    python docs/guide_figures.py

It designs the guide's two-link arm (``examples/arm2link.py``: the same model, template, weights
and frequency band as the guide) once, with its verification, and runs the guide's five-point
frequency sweep (warm-started, without verification); a few seconds in all. It writes

- ``cycle.png``: ``plot_cycle(model, result)`` (section 14, "Plot");
- ``verification.png``: the predicted and the simulated cycle, as the notebook display of
  ``result.verification`` draws it (section 12, "Verify");
- ``notebook.png``: the small figure of the notebook display of ``result`` (section 17);
- ``motion.png``: four phases of the cycle, the frames of ``result.animation()``, by
  ``frame_strip(model, result, frames=4)`` (section 17);
- ``sweep.png``: the design and the peak force against the cycle frequency (section 15, "Sweep").
"""

from __future__ import annotations

import importlib.util
import io
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from templatedesign.present.animate import frame_strip  # noqa: E402
from templatedesign.present.display import draw_verification, plot_coordinates  # noqa: E402
from templatedesign.present.plots import plot_cycle  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "figures"
DPI = 80
FREQUENCIES_HZ = [20.0, 30.0, 40.0, 45.0, 50.0]


def _arm_example():
    """The module ``examples/arm2link.py``."""
    spec = importlib.util.spec_from_file_location("arm2link", ROOT / "examples" / "arm2link.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["arm2link"] = module
    spec.loader.exec_module(module)
    return module


def _save(fig, name: str) -> Path:
    """Save ``fig`` as ``docs/figures/NAME.png``, on a 256-colour palette (small files)."""
    from PIL import Image

    path = OUT / f"{name}.png"
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=DPI, format="png")
    plt.close(fig)
    buffer.seek(0)
    with Image.open(buffer) as image:
        image.convert("RGB").quantize(colors=256).save(path, optimize=True)
    return path


def _sweep_figure(rows: list[dict]):
    f = [r["frequency_hz"] for r in rows]
    fig, (ax_p, ax_f) = plt.subplots(1, 2, figsize=(7.0, 2.8), layout="constrained")
    for key, label in [
        ("tau1", "tau1 [rad/mm]"),
        ("tau2", "tau2 [rad/mm^3]"),
        ("mu2", "mu2 [-]"),
    ]:
        ax_p.plot(f, [r[key] for r in rows], "o-", label=label)
    ax_p.set_xlabel("cycle frequency [Hz]", fontsize=8)
    ax_p.set_ylabel("optimal design", fontsize=8)
    ax_p.legend(fontsize=7)
    ax_f.plot(f, [r["peak_actuator_force_mN"] for r in rows], "o-", color="C3")
    ax_f.set_xlabel("cycle frequency [Hz]", fontsize=8)
    ax_f.set_ylabel("peak actuator force [mN]", fontsize=8)
    for ax in (ax_p, ax_f):
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    return fig


def main() -> int:
    """Write the guide's figures; print each file with its size."""
    arm = _arm_example()
    model = arm.arm_model()
    template = arm.swing_template()
    result = arm.design(model, template)
    if not (result.ok and result.verification is not None and result.verification.ok):
        print(f"the arm's design failed: {result.message}", file=sys.stderr)
        return 1
    OUT.mkdir(parents=True, exist_ok=True)
    paths = [_save(plot_cycle(model, result), "cycle")]

    fig, ax = plt.subplots(figsize=(4.2, 2.4), layout="constrained")
    draw_verification(result.verification, ax)
    ax.tick_params(labelsize=7)
    paths.append(_save(fig, "verification"))

    fig, ax = plt.subplots(figsize=(4.2, 2.4), layout="constrained")
    plot_coordinates(result, ax=ax)
    ax.tick_params(labelsize=7)
    paths.append(_save(fig, "notebook"))

    paths.append(_save(frame_strip(model, result, frames=4), "motion"))

    rows = arm.frequency_sweep(model, template, FREQUENCIES_HZ)
    if not all(r["success"] for r in rows):
        print("a solve of the frequency sweep failed", file=sys.stderr)
        return 1
    paths.append(_save(_sweep_figure(rows), "sweep"))
    for p in paths:
        print(f"{p.relative_to(ROOT)}  {p.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
