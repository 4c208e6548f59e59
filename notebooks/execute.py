"""Execute the example notebooks with nbclient and write the executed copies.

Run ``python notebooks/execute.py OUT`` (from the repository root): each ``notebooks/*.ipynb`` is
executed in a fresh kernel (a cell that raises stops it with exit code 1) and written with its
outputs to ``OUT/notebooks/``, where the site build picks them up
(``TEMPLATEDESIGN_NOTEBOOKS=OUT mkdocs build``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
#: Longest time one cell may run [s] (a cold cache derives and compiles the SDAB model).
CELL_TIMEOUT_S = 600


def execute(path: Path, out_dir: Path) -> Path:
    """Execute one notebook in its own folder; return the path of the executed copy."""
    nb = nbformat.read(path, as_version=4)
    resources = {"metadata": {"path": str(path.parent)}}
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", resources=resources)
    client.execute()
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / path.name
    nbformat.write(nb, out)
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out_dir = Path(args[0] if args else ".ci-notebooks") / "notebooks"
    for path in sorted(HERE.glob("*.ipynb")):
        t0 = time.perf_counter()
        execute(path, out_dir)
        print(f"{path.name}: executed in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
