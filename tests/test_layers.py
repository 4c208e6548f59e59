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
CORE_PACKAGES = ("model", "lumped", "cycle", "verify", "solvers", "design", "present")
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
    assert {"solve", "problem", "constraints", "metrics", "builder", "simulate"} <= names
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


def _string_imports(path: Path) -> list[str]:
    """Lines of ``path`` that import by name or spell a dotted path to a model module.

    Every ``import_module(...)`` / ``__import__(...)`` call counts (a core module has no name to
    import at run time), and every string constant that is a dotted path into the model families
    (``"templatedesign.models.x"``, ``"..models.x:f"``), docstrings excepted.
    """
    import re

    model_path = re.compile(r"(templatedesign\.|\.+)models(\.\w+)*(:\w+)?")
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "__import__"):
                hits.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and id(node) not in docstrings
            and model_path.fullmatch(node.value.strip())
        ):
            hits.append(f"{path.name}:{node.lineno}: {node.value!r}")
    return hits


def test_the_core_imports_no_model_module_by_name():
    """No string registry of model modules below the families (``formulation._PROVIDERS``, the
    presets as import paths): the core reaches a family through the model's ``family``."""
    hits = [h for path in CORE for h in _string_imports(path)]
    assert not hits, "the core imports a model module by name:\n" + "\n".join(hits)


def test_the_string_import_check_sees_the_old_registries(tmp_path):
    f = tmp_path / "probe.py"
    f.write_text(
        '"""Docs may name :mod:`templatedesign.models.robobee.paper`."""\n'
        "import importlib\n"
        '_PROVIDERS = ("templatedesign.models.robobee.paper",)\n'
        'PRESETS = {"sdab": "templatedesign.models.robobee.wing:sdab"}\n'
        "def load(name):\n"
        '    """From templatedesign.models."""\n'
        "    importlib.import_module(name)\n"
        '    return __import__("..models.resonator")\n',
        encoding="utf-8",
    )
    lines = sorted(int(h.split(":")[1]) for h in _string_imports(f))
    assert lines == [3, 4, 7, 8, 8]
