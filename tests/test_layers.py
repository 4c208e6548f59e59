"""The import layers of the package: the core knows no application.

The core modules (the top-level modules of the package, except the application-level ones
listed below) may import neither ``templatedesign.models``, ``templatedesign.reproduce`` nor
``templatedesign.cli``, not even inside a function, and none of them dispatches on a model's
``metadata["kind"]``: what a family of models adds reaches the core through
:class:`templatedesign.model.family.ModelFamily` and the constraints a model declares. Presets are
named model factories (strings resolved at run time), like a user's ``model_factory``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "templatedesign"
FORBIDDEN = ("models", "reproduce", "cli")
#: the core subpackages (below the model families and the applications)
CORE_PACKAGES = ("model", "lumped", "cycle", "verify", "solvers", "design", "present", "config")
CORE = sorted(p for d in CORE_PACKAGES for p in (PKG / d).glob("*.py") if p.stem != "__init__")


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in ``path``, at any depth."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative to the module's package
                inside = path.is_relative_to(PKG)
                pkg = (
                    ".".join(path.relative_to(PKG.parent).parent.parts)
                    if inside
                    else "templatedesign"
                ).split(".")
                base = ".".join(pkg[: len(pkg) - node.level + 1])
                base += "." + node.module if node.module else ""
                names = [base] if node.module else [f"{base}.{a.name}" for a in node.names]
            else:
                names = [node.module or ""]
            out += [(node.lineno, n) for n in names]
    return out


def test_core_modules_are_found():
    names = {p.stem for p in CORE}
    assert {"solve", "problem", "constraints", "metrics", "build", "simulate"} <= names
    assert {"form", "template", "model", "family"} <= names


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.stem)
def test_core_imports_no_application_layer(path):
    bad = [
        f"{path.name}:{line}: {mod}"
        for line, mod in _imports(path)
        if any(
            mod == f"templatedesign.{f}" or mod.startswith(f"templatedesign.{f}.")
            for f in FORBIDDEN
        )
    ]
    assert not bad, "the core imports an application layer:\n" + "\n".join(bad)


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.stem)
def test_core_does_not_dispatch_on_a_model_kind(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hits = []
    for node in ast.walk(tree):
        # metadata["kind"] / metadata.get("kind")
        if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
            if node.slice.value == "kind" and "metadata" in ast.unparse(node.value):
                hits.append(node.lineno)
        if isinstance(node, ast.Call) and ast.unparse(node.func).endswith("metadata.get"):
            if (
                node.args
                and isinstance(node.args[0], ast.Constant)
                and node.args[0].value == "kind"
            ):
                hits.append(node.lineno)
    assert not hits, f"{path.name} dispatches on metadata['kind'] at lines {hits}"


def test_the_checker_sees_a_lazy_import(tmp_path):
    """The scan is not vacuous: an import inside a function is found."""
    f = tmp_path / "probe.py"
    f.write_text("def f():\n    from .models import flapping_wing\n    return flapping_wing\n")
    assert (2, "templatedesign.models") in _imports(f)
