"""The example notebooks execute (nbclient) and the docs site builds with them (mkdocs --strict)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_notebooks_execute(tmp_path):
    """Every notebook runs to its end; the SDAB notebook shows the verification and the motion."""
    pytest.importorskip("nbclient", reason="the docs extra (pip install -e '.[docs]')")
    import nbformat

    env = {**os.environ, "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, str(ROOT / "notebooks" / "execute.py"), str(tmp_path)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    names = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert names == ["own_robot.ipynb", "sdab.ipynb"]
    for name in names:
        nb = nbformat.read(tmp_path / "notebooks" / name, as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        assert all(c.execution_count for c in code), name
        assert not [o for c in code for o in c.outputs if o.output_type == "error"], name
    sdab = nbformat.read(tmp_path / "notebooks" / "sdab.ipynb", as_version=4)
    html = [o["data"].get("text/html", "") for c in sdab.cells if c.cell_type == "code"
            for o in c.outputs if "data" in o]  # fmt: skip
    assert any("Verification" in h for h in html)
    assert any("data:image/gif;base64" in h for h in html)  # result.animation()
    if shutil.which("mkdocs") is not None:
        site = tmp_path / "site"
        build = subprocess.run(
            ["mkdocs", "build", "--strict", "--site-dir", str(site)],
            cwd=ROOT, env={**env, "TEMPLATEDESIGN_NOTEBOOKS": str(tmp_path)},
            capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        assert build.returncode == 0, build.stderr
        assert (site / "notebooks" / "sdab.html").is_file()
