"""Write docs/api.md, the reference of the public API, from the numpydoc docstrings.

The public API is ``templatedesign.__all__``, and the entry points of other modules that the README
and the guide use (:data:`MODULES`). For every function: its signature and docstring;
for every class: its constructor signature, docstring, properties and public methods. Numpydoc
sections with entries (Parameters, Attributes, Returns, Raises) become lists; free text (Notes,
Examples, the extended summary) is kept as written.

Run ``python docs/build_api.py`` after changing a public docstring (``--check`` exits with 1 when
docs/api.md is out of date, without writing it).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import re
import sys
from pathlib import Path

import templatedesign

OUT = Path(__file__).resolve().parent / "api.md"

GROUPS = [
    (
        "Writing a model",
        ["ModelBuilder", "Model", "Coordinate", "Parameter", "Constant", "Actuator",
         "CubicTransmission", "lumped_form", "LumpedForm"],
    ),
    (
        "Templates",
        ["Template", "sinusoid_template", "simulated_template", "measured_template"],
    ),
    (
        "Designing",
        ["optimize_design", "DesignProblem", "DesignSpec", "Structure", "Weights",
         "DesignResult", "verify_design", "Verification"],
    ),
    (
        "Simulating",
        ["simulate", "periodic_steady_state", "PeriodicDrive", "SteadyState"],
    ),
    (
        "Errors",
        ["UserInputError", "ConfigError", "DataFormatError", "ModelError",
         "NonSeparableTermError", "InfeasibleDesignError"],
    ),
]  # fmt: skip

#: Public entry points outside ``templatedesign.__all__`` that the README and the guide use, by
#: the module they are imported from.
MODULES = [
    (
        "Models, plots, reports and more",
        [("templatedesign.models", "flapping_wing"), ("templatedesign.models", "resonator"),
         ("templatedesign.present.plots", "plot_cycle"),
         ("templatedesign.present.animate", "write_gif"),
         ("templatedesign.present.animate", "MotionAnimation"),
         ("templatedesign.design.result_warnings", "ResultWarning"),
         ("templatedesign.present.report", "design_report"),
         ("templatedesign.present.report", "write_report"),
         ("templatedesign.design.multipoint", "MultiPointProblem"),
         ("templatedesign.design.multipoint", "OperatingPoint"),
         ("templatedesign.config", "load")],
    ),
]  # fmt: skip

_SECTION = re.compile(r"^([A-Z][A-Za-z ]+)\n-{3,}\s*$", re.MULTILINE)
_LISTED = {"Parameters", "Other Parameters", "Attributes", "Returns", "Yields", "Raises"}


def _sections(doc: str) -> list[tuple[str, str]]:
    """(title, body) pairs; the text before the first heading has the title ``""``."""
    heads = list(_SECTION.finditer(doc))
    out = [("", doc[: heads[0].start()] if heads else doc)]
    for i, h in enumerate(heads):
        end = heads[i + 1].start() if i + 1 < len(heads) else len(doc)
        out.append((h.group(1).strip(), doc[h.end() : end]))
    return out


def _entries(body: str) -> list[tuple[str, str]]:
    """(head, description) of each ``name : type`` entry of a listed section."""
    entries: list[tuple[str, list[str]]] = []
    for line in body.strip("\n").splitlines():
        if not line.strip():
            if entries:
                entries[-1][1].append("")
            continue
        if not line.startswith(" "):
            entries.append((line.strip(), []))
        elif entries:
            entries[-1][1].append(line.strip())
    return [(h, " ".join(x for x in d if x).strip()) for h, d in entries]


def _entry_md(head: str, desc: str) -> str:
    if " : " in head:
        name, typ = head.split(" : ", 1)
        head_md = f"**{name.strip()}** (*{typ.strip()}*)"
    else:
        head_md = f"*{head}*"
    return f"- {head_md}" + (f": {desc}" if desc else "")


def _doc_md(obj, level: int) -> str:
    doc = inspect.getdoc(obj) or "(undocumented)"
    parts = []
    for title, body in _sections(doc):
        body = body.strip("\n")
        if not title:
            parts.append(_text(body))
        elif title in _LISTED:
            items = "\n".join(_entry_md(h, d) for h, d in _entries(body))
            parts.append(f"{'#' * (level + 1)} {title}\n\n{items}")
        else:
            parts.append(f"{'#' * (level + 1)} {title}\n\n```text\n{body.strip()}\n```")
    return "\n\n".join(p for p in parts if p.strip())


def _text(body: str) -> str:
    """Free text: indented or ``::`` blocks are kept verbatim, paragraphs as they are."""
    out, block = [], []
    for line in body.splitlines():
        if line.startswith("    ") or (block and not line.strip()):
            block.append(line[4:] if line.startswith("    ") else line)
            continue
        if block:
            out.append("```text\n" + "\n".join(block).rstrip() + "\n```")
            block = []
        out.append(line.replace("::", ":") if line.rstrip().endswith("::") else line)
    if block:
        out.append("```text\n" + "\n".join(block).rstrip() + "\n```")
    return "\n".join(out)


def _signature(name: str, obj) -> str:
    try:
        sig = str(inspect.signature(obj))
    except (TypeError, ValueError):
        sig = "(...)"
    sig = re.sub(r" at 0x[0-9a-f]+", "", sig)
    return f"```python\n{name}{sig}\n```"


def _class_md(name: str, cls) -> str:
    kind = "exception" if issubclass(cls, BaseException) else "class"
    parts = [f"### `{name}`", f"*{kind}*", _signature(name, cls), _doc_md(cls, 3)]
    props = [
        (n, m) for n, m in vars(cls).items() if not n.startswith("_") and isinstance(m, property)
    ]
    if props:
        lines = [
            f"- `{n}`: {(inspect.getdoc(m) or '').splitlines()[0] if inspect.getdoc(m) else ''}"
            for n, m in props
        ]
        parts.append("#### Properties\n\n" + "\n".join(lines))
    for n, m in vars(cls).items():
        if n.startswith("_") or isinstance(m, property):
            continue
        func = m.__func__ if isinstance(m, (staticmethod, classmethod)) else m
        if not inspect.isfunction(func):
            continue
        parts.append(f"#### `{name}.{n}`\n\n{_signature(n, func)}\n\n{_doc_md(func, 4)}")
    return "\n\n".join(parts)


def _function_md(name: str, func) -> str:
    return "\n\n".join([f"### `{name}`", _signature(name, func), _doc_md(func, 3)])


def render() -> str:
    """The markdown text of docs/api.md."""
    public = [n for n in templatedesign.__all__ if not n.startswith("__")]
    grouped = [n for _, names in GROUPS for n in names]
    rest = [n for n in public if n not in grouped]
    groups = [(t, [n for n in names if n in public]) for t, names in GROUPS]
    if rest:
        groups.append(("Other", rest))
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings by `python docs/build_api.py`; do not edit by hand.",
        "Everything up to the last section is importable from `templatedesign`",
        "(`templatedesign.__all__`); the last section names the module of each entry. Units are",
        "in brackets: mm, mg, ms, mN (1 mN = 1 mg mm / ms^2), rad. The guide is",
        "[guide.md](guide.md).",
        "",
    ]
    for title, names in groups:
        lines.append(f"- {title}: " + ", ".join(f"[`{n}`](#{n.lower()})" for n in names))
    for title, entries in MODULES:
        lines.append(f"- {title}: " + ", ".join(f"[`{n}`](#{n.lower()})" for _, n in entries))
    for title, names in groups:
        lines += ["", f"## {title}", ""]
        for n in names:
            obj = getattr(templatedesign, n)
            md = _class_md(n, obj) if inspect.isclass(obj) else _function_md(n, obj)
            lines += [md, ""]
    for title, entries in MODULES:
        lines += ["", f"## {title}", ""]
        for module, n in entries:
            obj = getattr(importlib.import_module(module), n)
            md = _class_md(n, obj) if inspect.isclass(obj) else _function_md(n, obj)
            head, _, body = md.partition("\n\n")
            lines += [f"{head}\n\n`from {module} import {n}`\n\n{body}", ""]
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) docs/api.md."""
    parser = argparse.ArgumentParser(description="Write docs/api.md from the docstrings.")
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/api.md is stale")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = OUT.read_text() if OUT.exists() else ""
        if current != text:
            print(f"{OUT} is out of date: run python docs/build_api.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
