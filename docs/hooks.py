"""mkdocs hook: the notebooks and the changelog, which live outside docs/, become site pages.

The notebooks are taken from ``$TEMPLATEDESIGN_NOTEBOOKS/notebooks/`` when that variable is set
(the executed copies the CI step writes, ``.ci-notebooks``), else from ``notebooks/`` (stored
without outputs); mkdocs-jupyter renders them without executing them.
"""

from __future__ import annotations

import os
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]


@event_priority(100)  # before mkdocs-jupyter turns .ipynb files into pages
def on_files(files, config):
    """Add ``notebooks/*.ipynb`` and ``CHANGELOG.md`` to the site's files."""
    root = Path(os.environ.get("TEMPLATEDESIGN_NOTEBOOKS") or ROOT)
    site, urls = config["site_dir"], config["use_directory_urls"]
    for path in sorted((root / "notebooks").glob("*.ipynb")):
        files.append(File(f"notebooks/{path.name}", str(root), site, urls))
    files.append(File("CHANGELOG.md", str(ROOT), site, urls))
    return files
