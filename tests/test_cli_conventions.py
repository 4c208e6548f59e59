"""The CLI's conventions: --version, python -m, examples and option groups in every --help,
"did you mean" for mistyped commands, options, choices and config keys, the sweep's streams, error
locations, its interrupt notice and its resumed progress, shell completion when installed."""

from __future__ import annotations

import shlex
import subprocess
import sys
import types
from pathlib import Path

import pytest
from helpers import HANG_GUARD_S

from templatedesign import __version__
from templatedesign.cli import build_parser, main
from templatedesign.cli.help import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ["optimize", "simulate", "sweep", "reproduce", "mechanism", "kinematics",
            "transmission", "calibrate"]  # fmt: skip


def _subparsers(parser):
    return next(a for a in parser._actions if a.dest == "command").choices


def test_version_and_python_m():
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign", "--version"],
        capture_output=True, text=True, timeout=HANG_GUARD_S, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0 and out.stdout.strip() == f"templatedesign {__version__}"
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign", "--help"],
        capture_output=True, text=True, timeout=HANG_GUARD_S, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0 and "examples:" in out.stdout and "optimize" in out.stdout


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_help_has_examples_that_parse_and_option_groups(command, capsys):
    parser = build_parser()
    assert set(_subparsers(parser)) == set(COMMANDS)  # a new command needs its examples here
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text
    for cmd, what in EXAMPLES[command]:
        assert cmd in text and what in text  # the lines as written, not re-wrapped
        argv = shlex.split(cmd.split(">")[0])[1:]
        ns = build_parser().parse_args(argv)  # every example is a valid command line
        assert ns.command == argv[0]
    assert "output:" in text or command == "transmission"  # options grouped
    if "--preset" in text or "--config" in text:
        assert "configuration:" in text


@pytest.mark.parametrize(
    ("argv", "expect"),
    [
        (["optimize", "--prest", "sdab"], "did you mean --preset?"),
        (["optimse", "--preset", "sdab"], "did you mean optimize?"),
        (["optimize", "--preset", "sdb"], "did you mean sdab?"),
        (["sweep", "--summry", "x.parquet"], "did you mean --summary?"),
    ],
)
def test_mistyped_commands_options_and_choices_get_a_suggestion(argv, expect, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert expect in capsys.readouterr().err


@pytest.mark.parametrize(
    ("key", "expect"),
    [
        ("templat.knots=40", "did you mean 'template'?"),
        ("solver.hesian=exact", "did you mean 'hessian'?"),
        ("constraints.max_force_mn=80", "did you mean 'max_force_mN'?"),
    ],
)
def test_mistyped_config_keys_get_a_suggestion(key, expect, capsys):
    assert main(["optimize", "--preset", "resonator", "--no-plots", "--set", key]) == 2
    err = capsys.readouterr().err
    assert expect in err, err


def test_a_missing_sweep_file_is_named_as_given_not_as_config(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "nosuch.toml"), "--out", str(tmp_path / "r.parquet")]) == 2
    err = capsys.readouterr().err
    assert "sweep file not found" in err and "nosuch.toml" in err and "--config" not in err
    assert main(["optimize", "--config", str(tmp_path / "nosuch.toml")]) == 2
    assert "--config" in capsys.readouterr().err


SWEEP = """
preset = "resonator"
[sweep]
grid = { "model.k" = [1.0, 1.2] }
"""


def test_sweep_summary_goes_to_stdout_and_a_resumed_log_counts_what_was_done(tmp_path, capfd):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP)
    out = tmp_path / "r.parquet"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 0
    cap = capfd.readouterr()
    assert "ran 2, skipped 0" in cap.out and "sweep results (2 cases)" in cap.out
    assert "sweep results" not in cap.err and "2 cases over model.k" in cap.err
    f.write_text(SWEEP.replace("[1.0, 1.2]", "[1.0, 1.2, 1.4]"))
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 0
    cap = capfd.readouterr()
    assert "resuming, 2 of 3 already done" in cap.err  # stderr is not a terminal: a log line
    assert "sweep 3/3" in cap.err and "ran 1, skipped 2" in cap.out


def test_the_interrupt_notices_say_what_is_saved_where_and_how_to_resume(tmp_path, capsys):
    from templatedesign.sweep import runner

    signals = runner._Signals()
    signals.saved = lambda: runner.saved_notice(tmp_path / "r.parquet", 33, 1600)
    signals._handle(2, None)  # the first Ctrl-C: asks to stop, says what is saved
    err = capsys.readouterr().err
    assert "33 of 1600 cases are saved in" in err and ".r.parquet.db" in err
    assert "rerun the same command to resume" in err
    with pytest.raises(runner.SweepInterrupted):
        signals._handle(2, None)

    from templatedesign.cli.sweep import _interrupted

    args = types.SimpleNamespace(sweep_file="s.toml", out=str(tmp_path / "none.parquet"))
    sf = types.SimpleNamespace(cases=[types.SimpleNamespace(case_id=str(i)) for i in range(4)])
    text = _interrupted(args, sf)
    assert "0 of 4 cases are saved" in text or "the finished cases are saved" in text
    assert f"templatedesign sweep s.toml --out {args.out}" in text


def test_a_resumed_bar_starts_at_the_cases_already_done(monkeypatch):
    import rich.console
    import rich.progress

    seen = {}
    real = rich.progress.Progress.add_task

    def add_task(self, description, **kw):
        seen.update(kw)
        return real(self, description, **kw)

    monkeypatch.setattr(rich.progress.Progress, "add_task", add_task)
    monkeypatch.setattr(rich.console.Console, "is_terminal", property(lambda self: True))
    from templatedesign.sweep import runner

    with runner._progress(True, 1600, already=33) as advance:
        advance(1, 0)
    assert seen["total"] == 1600 and seen["completed"] == 33
    assert seen["resumed"] == "33 of 1600 already done"


def test_completion_uses_argcomplete_when_installed(monkeypatch):
    from templatedesign.cli import help as cli_help

    called = []
    fake = types.ModuleType("argcomplete")
    fake.autocomplete = lambda parser: called.append(parser)
    monkeypatch.setitem(sys.modules, "argcomplete", fake)
    parser = build_parser()
    cli_help.enable_completion(parser)
    assert called == [parser]
    monkeypatch.setitem(sys.modules, "argcomplete", None)  # not installed: nothing happens
    cli_help.enable_completion(parser)
    assert called == [parser]
