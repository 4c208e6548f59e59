"""The import layers of the package: rooms named after their layer, no circles, the core blind to
the families.

The layer order itself is the import-linter contract in ``pyproject.toml`` (``lint-imports``,
run by ``.ci/run`` and by :func:`test_the_layers_contract_holds`). Here: the contract names every
subpackage, the package root holds only its public surface, no import circle exists anywhere
(imports inside functions count; imports under ``if TYPE_CHECKING:`` are annotations only), and
the core does not dispatch on a model's ``metadata["kind"]``: what a family of models adds
reaches the core through :class:`templatedesign.model.family.ModelFamily`.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "templatedesign"
#: the core subpackages (below the model families and the applications)
CORE_PACKAGES = ("model", "lumped", "cycle", "verify", "solvers", "design", "present")
CORE = sorted(p for d in CORE_PACKAGES for p in (PKG / d).rglob("*.py"))


def _module_of(path: Path) -> tuple[str, bool]:
    """(dotted module name, is a package) of a file of the package."""
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _imports(path: Path, module: str | None = None) -> list[tuple[int, str]]:
    """(line, absolute module or module.name) of every runtime import in ``path``, at any depth.

    Imports under ``if TYPE_CHECKING:`` are left out. ``module`` is the file's dotted name
    (default: from its place in the package).
    """
    if module is None:
        module, is_pkg = _module_of(path)
    else:
        is_pkg = path.name == "__init__.py"
    package = module if is_pkg else module.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    typing_only = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for stmt in node.body
        for inner in ast.walk(stmt)
    }
    out = []
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base += "." + node.module if node.module else ""
            else:
                base = node.module or ""
            out += [(node.lineno, base)] + [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def _graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (at any depth)."""
    modules = {_module_of(p)[0]: p for p in PKG.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for m, path in modules.items():
        for _, target in _imports(path):
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != m:
                graph[m].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def _contract_layers() -> list[str]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (layers,) = [
        c["layers"] for c in cfg["tool"]["importlinter"]["contracts"] if c["type"] == "layers"
    ]
    return [name.strip() for layer in layers for name in layer.split("|")]


def test_no_import_circle_anywhere():
    cycles = _cycles(_graph())
    assert not cycles, "import circles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_circle_finder_sees_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_root_holds_only_the_public_surface():
    modules = sorted(p.name for p in PKG.glob("*.py"))
    assert len(modules) <= 6, modules
    assert set(modules) <= {"__init__.py", "__main__.py", "errors.py", "_version.py"}


def test_the_layers_contract_names_every_subpackage():
    named = set(_contract_layers())
    subpackages = {f"templatedesign.{p.parent.name}" for p in PKG.glob("*/__init__.py")}
    modules = {f"templatedesign.{p.stem}" for p in PKG.glob("*.py") if not p.stem.startswith("__")}
    assert subpackages | modules == named


@pytest.mark.skipif(shutil.which("lint-imports") is None, reason="import-linter not installed")
def test_the_layers_contract_holds():
    exe = Path(shutil.which("lint-imports"))
    proc = subprocess.run(
        [str(exe), "--config", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(ROOT), "PATH": str(Path(sys.executable).parent)},
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(PKG)))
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


def test_the_scan_sees_lazy_and_skips_typing_imports(tmp_path):
    """The scan is not vacuous: an import inside a function is found, a type-only one is not."""
    f = tmp_path / "probe.py"
    f.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .cli import main\n"
        "def f():\n    from ..models import flapping_wing\n    return flapping_wing\n"
    )
    found = _imports(f, "templatedesign.design.probe")
    assert (5, "templatedesign.models") in found
    assert not [m for _, m in found if m.startswith("templatedesign.design.cli")]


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
