"""What ``--help`` shows beyond the options: examples (an epilog), option groups, and "did you
mean" for a mistyped subcommand, option or choice; shell completion when argcomplete is there."""

from __future__ import annotations

import argparse
import difflib
import re
from typing import Any

__all__ = ["EXAMPLES", "GROUPS", "Parser", "apply_help", "enable_completion", "suggest"]

#: Examples of each subcommand, shown under its ``--help``.
EXAMPLES: dict[str, list[tuple[str, str]]] = {
    "optimize": [
        ("templatedesign optimize --preset sdab", "the SDAB design, table and figures"),
        ("templatedesign optimize --preset sdab --json > design.json",
         "the JSON document (DesignResult.from_json reads it)"),
        ("templatedesign optimize --config run.toml --set constraints.min_lift_mg=200",
         "a config with one entry changed"),
        ("templatedesign optimize --preset sdab --out D --report --animate",
         "D/report.html and D/motion.gif"),
        ("templatedesign optimize --preset sdab --backend ipopt --out D --ipopt-output D/ipopt.log",
         "IPOPT's own log of the solve in D/ipopt.log"),
    ],
    "simulate": [
        ("templatedesign simulate --preset sdab", "the steady cycle of the preset's design"),
        ("templatedesign simulate --preset sdab --frequency-hz 150 --amplitude 80 --json",
         "another drive, as JSON"),
    ],
    "sweep": [
        ("templatedesign sweep sweep.toml --out results.parquet", "run (or resume) a sweep"),
        ("templatedesign sweep --summary results.parquet", "table and best designs of a file"),
        ("templatedesign sweep --summary results.parquet --by metric.mean_lift_mg --descending",
         "rank by a metric"),
    ],
    "reproduce": [
        ("templatedesign reproduce fig4d --quick --json", "a paper figure on a small grid"),
        ("templatedesign reproduce all --out paper/", "every figure, paper scale"),
    ],
    "mechanism": [
        ("templatedesign mechanism --tau1 1.8 --tau2 3.6 --json", "a linkage for a transmission"),
    ],
    "kinematics": [
        ("templatedesign kinematics tracked.csv --frequency-hz 160 --preset sdab",
         "stroke and hinge angles of a tracked video"),
    ],
    "transmission": [
        ("templatedesign transmission --example", "fit the poke recordings shipped with the package"),
        ("templatedesign transmission poke1.csv poke2.csv poke3.csv --json",
         "tau1, tau2 of your recordings, with file-to-file intervals"),
    ],
    "calibrate": [
        ("templatedesign calibrate sdab1.csv --fit k_phi,force_per_volt --out cal.toml",
         "fit constants to bench data"),
        ("templatedesign optimize --preset sdab --calibration cal.toml",
         "then design with them"),
    ],
}  # fmt: skip

#: Option groups of the subcommands (option destination -> group title); others stay "options".
GROUPS: dict[str, tuple[str, ...]] = {
    "configuration": ("preset", "config", "sets", "calibration", "formulation", "verbose",
                      "manifest", "data_dir"),
    "solver and workers": ("hessian", "backend", "starts", "workers", "scheduler", "dask_local",
                           "wait_workers", "retry", "force_unlock", "max_iterations",
                           "yes"),
    "output": ("json", "out", "no_plots", "trajectory", "report", "animate", "csv",
               "no_progress", "ipopt_output"),
    "summary of a results file": ("summary", "top", "sort", "descending", "columns"),
}  # fmt: skip

_EXAMPLES_TITLE = "examples:\n"


class _Formatter(argparse.HelpFormatter):
    """Wraps descriptions as usual; keeps the examples' lines as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith(_EXAMPLES_TITLE):
            return "\n".join(indent + line for line in text.splitlines())
        return super()._fill_text(text, width, indent)


def _epilog(examples: list[tuple[str, str]]) -> str:
    lines = [_EXAMPLES_TITLE.rstrip("\n")]
    for cmd, what in examples:
        lines += [f"  {cmd}", f"      {what}"]
    return "\n".join(lines)


def apply_help(parser: argparse.ArgumentParser, subparsers: Any) -> None:
    """Give each subcommand its examples (an epilog) and its options in groups.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The top-level parser (its epilog lists one example per subcommand).
    subparsers : argparse._SubParsersAction
        Its subcommands.
    """
    for name, sp in subparsers.choices.items():
        sp.formatter_class = _Formatter
        if name in EXAMPLES:
            sp.epilog = _epilog(EXAMPLES[name])
        _group(sp)
    parser.formatter_class = _Formatter
    parser.epilog = _epilog([EXAMPLES[n][0] for n in subparsers.choices if n in EXAMPLES]) + (
        "\n\n'templatedesign COMMAND --help' shows a command's options and examples."
    )


def _group(sp: argparse.ArgumentParser) -> None:
    """Move the options of ``sp`` into the groups of :data:`GROUPS` (those it has)."""
    optionals = sp._optionals
    for title, dests in GROUPS.items():
        moved = [a for a in optionals._group_actions if a.dest in dests]
        if not moved:
            continue
        group = sp.add_argument_group(title)
        for a in moved:
            optionals._group_actions.remove(a)
            group._group_actions.append(a)


def suggest(word: str, choices) -> str:
    """``" (did you mean X?)"`` for the closest of ``choices`` to ``word`` (else ``""``)."""
    near = difflib.get_close_matches(word, [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {near[0]}?)" if near else ""


_INVALID_CHOICE = re.compile(r"invalid choice: '([^']*)' \(choose from (.*)\)")


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors suggest the closest subcommand, option or choice."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        m = _INVALID_CHOICE.search(message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2))
            message += suggest(m.group(1), choices)
        super().error(message)

    def parse_args(self, args=None, namespace=None):  # noqa: D401 - argparse's signature
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            sub = self._chosen(ns)
            options = [s for a in sub._actions for s in a.option_strings]
            hints = [
                f"{word}{suggest(word.split('=', 1)[0], options)}"
                for word in extras
                if word.startswith("-") and suggest(word.split("=", 1)[0], options)
            ]
            if len(hints) == 1 and extras[0] == hints[0].split(" (")[0]:
                more = hints[0].removeprefix(extras[0])  # " (did you mean --preset?)"
            else:
                more = f"; {'; '.join(hints)}" if hints else ""
            sub.error(f"unrecognized arguments: {' '.join(extras)}{more}")
        return ns

    def _chosen(self, ns) -> argparse.ArgumentParser:
        """The subcommand's parser the arguments chose (this parser if none)."""
        command = getattr(ns, "command", None)
        for a in self._actions:
            if isinstance(a, argparse._SubParsersAction) and command in a.choices:
                return a.choices[command]
        return self


def enable_completion(parser: argparse.ArgumentParser) -> None:
    """Shell completion through argcomplete, when it is installed (``templatedesign[completion]``;
    then ``eval "$(register-python-argcomplete templatedesign)"`` in the shell's startup file)."""
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(parser)
