"""Playing the SDAB motion in a notebook: the rendered GIF against matplotlib's ``to_jshtml``.

Usage::

    python benchmarks/animation.py [--repeats 2] [--json]

The SDAB design is solved as a user solves it (``optimize --preset sdab``: the original design
evaluated too, so both motions are drawn), then the HTML a notebook shows is made both ways,
alternated so that load from other processes affects both alike (medians reported):

- ``result.animation()._repr_html_()`` (:func:`templatedesign.present.animate.notebook_animation`:
  the figure's static parts drawn once, the moving artists per frame, one GIF, base64 in an
  ``<img>``);
- ``IPython.display.HTML(result.animate().to_jshtml())``, the route the README gave before: the
  whole figure redrawn and saved as a PNG per frame, in matplotlib's JavaScript player.

Both draw the default 40 frames at the default resolution. Keys:

``notebook_animation_s``, ``notebook_animation_bytes``
    Median time [s] and size of the HTML [bytes] of ``result.animation()``.
``jshtml_animation_s``, ``jshtml_animation_bytes``
    The same for ``result.animate().to_jshtml()``.
``jshtml_vs_notebook_animation``
    ``jshtml_animation_s / notebook_animation_s``.
``animation_figures_left_open``
    ``len(matplotlib.pyplot.get_fignums())`` after both routes (0: nothing left for a notebook to
    show a second time).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def sdab_result():
    """The SDAB design as ``optimize --preset sdab`` solves it (verified, original evaluated)."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    built = build(validate({"preset": "sdab"}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return built.solve()


def bench_animation(result, repeats: int = 2) -> dict:
    """Time both notebook routes on ``result``, alternated; see the module docstring."""
    import matplotlib.pyplot as plt

    fast_t, fast_n, slow_t, slow_n = [], [], [], []
    for _ in range(repeats):
        t = time.perf_counter()
        text = result.animation()._repr_html_()
        fast_t.append(time.perf_counter() - t)
        fast_n.append(len(text.encode()))
        t = time.perf_counter()
        text = result.animate().to_jshtml()
        slow_t.append(time.perf_counter() - t)
        slow_n.append(len(text.encode()))
    fast, slow = statistics.median(fast_t), statistics.median(slow_t)
    return {
        "notebook_animation_s": fast,
        "notebook_animation_bytes": int(statistics.median(fast_n)),
        "jshtml_animation_s": slow,
        "jshtml_animation_bytes": int(statistics.median(slow_n)),
        "jshtml_vs_notebook_animation": slow / fast,
        "animation_figures_left_open": len(plt.get_fignums()),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    args = ap.parse_args(argv)
    doc = bench_animation(sdab_result(), args.repeats)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        for k, v in doc.items():
            print(f"{k:32s} {v:.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
