"""Every parameter of the public API is documented in its numpydoc docstring.

The public API is ``templatedesign.__all__``: its functions, its classes (constructor parameters,
documented in the class docstring's ``Parameters`` section, or ``Attributes`` for result objects
that users read rather than build) and the public methods of those classes. A parameter missing
from the docstring fails the test with the name of the function and of the parameter.
"""

from __future__ import annotations

import enum
import inspect
import re

import pytest

import templatedesign

_SECTION = re.compile(r"^\s*([A-Z][A-Za-z ]+)\n\s*-{3,}\s*$", re.MULTILINE)
_DOCUMENTED_SECTIONS = ("Parameters", "Other Parameters", "Attributes")


def documented_names(doc: str | None, sections=_DOCUMENTED_SECTIONS) -> set[str]:
    """Names listed in the given numpydoc sections (``a, b : type`` lines; ``*args`` allowed)."""
    if not doc:
        return set()
    doc = inspect.cleandoc(doc)
    heads = list(_SECTION.finditer(doc))
    names: set[str] = set()
    for i, h in enumerate(heads):
        if h.group(1).strip() not in sections:
            continue
        end = heads[i + 1].start() if i + 1 < len(heads) else len(doc)
        body = doc[h.end() : end]
        indent = None
        for line in body.splitlines():
            if not line.strip():
                continue
            ind = len(line) - len(line.lstrip())
            if indent is None:
                indent = ind
            if ind != indent:
                continue  # a description line
            head = line.split(" : ", 1)[0] if " : " in line else line.strip()
            for name in head.split(","):
                names.add(name.strip().lstrip("*"))
    return names


def _params(func) -> list[str]:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [n for n in sig.parameters if n not in ("self", "cls")]


def _class_docs(cls) -> set[str]:
    """Documented names of a class and its bases (an inherited constructor keeps its docs)."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if klass.__module__.startswith("templatedesign"):
            names |= documented_names(klass.__doc__)
    return names


def _public_methods(cls):
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, (staticmethod, classmethod)):
            yield name, member.__func__
        elif inspect.isfunction(member):
            yield name, member


def _targets():
    out = []
    for name in templatedesign.__all__:
        obj = getattr(templatedesign, name)
        if inspect.isclass(obj):
            out.append((name, obj))
        elif inspect.isfunction(obj):
            out.append((name, obj))
    return out


def undocumented(name: str, obj) -> list[str]:
    """``where: parameter`` for every undocumented parameter of ``obj`` (function or class)."""
    missing = []
    if inspect.isclass(obj):
        if issubclass(obj, BaseException) and obj.__init__ is BaseException.__init__:
            params = []
        elif issubclass(obj, enum.Enum):  # members are looked up, not constructed
            params = []
        else:
            params = _params(obj)
        docs = _class_docs(obj)
        missing += [f"{name}: {p}" for p in params if p not in docs]
        for meth_name, meth in _public_methods(obj):
            mdocs = documented_names(meth.__doc__, ("Parameters", "Other Parameters"))
            missing += [f"{name}.{meth_name}: {p}" for p in _params(meth) if p not in mdocs]
    else:
        docs = documented_names(obj.__doc__, ("Parameters", "Other Parameters"))
        missing += [f"{name}: {p}" for p in _params(obj) if p not in docs]
    return missing


@pytest.mark.parametrize("name,obj", _targets(), ids=[n for n, _ in _targets()])
def test_public_parameters_are_documented(name, obj):
    missing = undocumented(name, obj)
    assert not missing, "undocumented parameters (add them to the numpydoc docstring):\n" + (
        "\n".join(missing)
    )


def test_the_checker_finds_an_undocumented_parameter():
    def documented(a, b):
        """Do something.

        Parameters
        ----------
        a, b : float
            Two numbers [mm].
        """

    def half(a, b):
        """Do something.

        Parameters
        ----------
        a : float
            A number [mm]; b is mentioned here but not listed.
        """

    def none(a):
        """No sections at all."""

    assert undocumented("documented", documented) == []
    assert undocumented("half", half) == ["half: b"]
    assert undocumented("none", none) == ["none: a"]


def test_api_reference_generator_covers_the_public_api():
    """docs/build_api.py renders every public name (regenerate docs/api.md with it)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "build_api.py"
    spec = importlib.util.spec_from_file_location("build_api", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = mod.render()
    for name, _obj in _targets():
        assert f"`{name}`" in text, name


def test_api_reference_is_current():
    """docs/api.md is generated from these docstrings; a stale copy fails (regenerate it with
    ``python docs/build_api.py``)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, str(root / "docs" / "build_api.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
