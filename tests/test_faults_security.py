"""Configs that reach outside the solve: IPOPT options that write or read files, a stray
``ipopt.opt``, model factory paths (issue 25, security)."""

import json
import os
from pathlib import Path

import pytest

from templatedesign.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "entry, needle",
    [
        ('output_file = "x"', "'output_file' cannot be set from a config"),
        ('option_file_name = "my.opt"', "'option_file_name' cannot be set from a config"),
        ('print_options_documentation = "yes"', "cannot be set from a config"),
        ("file_print_level = 12", "cannot be set from a config"),
        ('hsllib = "libhsl.so\\nprint_user_options yes"', "line break"),
        ('linear_solver = "mumps\\u0000"', "control character"),
    ],
)
def test_ipopt_options_that_reach_outside_the_solve_are_refused(
    tmp_path, capsys, monkeypatch, entry, needle
):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'preset = "resonator"\n[solver.ipopt]\n{entry}\n')
    code = main(["optimize", "--config", str(cfg), "--no-plots", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and "Traceback" not in err
    assert "solver.ipopt." in err  # where
    assert not (tmp_path / "x").exists()


def test_ipopt_output_file_from_set_is_refused_too(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["optimize", "--preset", "resonator", "--set", 'solver.ipopt.output_file="x"']
    assert main([*argv, "--no-plots", "--out", str(tmp_path / "o")]) == 2
    assert "cannot be set from a config" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def _solve_json(capsys, tmp_path) -> dict:
    code = main(
        ["optimize", "--preset", "resonator", "--json", "--no-plots", "--out", str(tmp_path / "o")]
    )
    assert code == 0
    return json.loads(capsys.readouterr().out)


def test_an_ipopt_opt_in_the_working_folder_changes_nothing(tmp_path, capsys, monkeypatch):
    clean = tmp_path / "clean"
    clean.mkdir()
    monkeypatch.chdir(clean)
    before = _solve_json(capsys, clean)
    trap = tmp_path / "trap"
    trap.mkdir()
    (trap / "ipopt.opt").write_text(
        "max_iter 1\nprint_user_options yes\noutput_file written-by-ipopt.txt\n"
    )
    monkeypatch.chdir(trap)
    after = _solve_json(capsys, trap)
    assert after["solver"]["iterations"] == before["solver"]["iterations"] > 1
    assert after["solver"]["objective"] == before["solver"]["objective"]
    assert after["params"] == before["params"]
    assert [p.name for p in trap.iterdir() if p.name != "o"] == ["ipopt.opt"]  # nothing written


_FACTORY = """
from templatedesign.models.resonator import resonator

def build(**kw):
    return resonator(**kw)
"""


def test_a_relative_model_factory_path_is_read_beside_the_config(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "project" / "configs"
    (folder / "models").mkdir(parents=True)
    (folder / "models" / "mine.py").write_text(_FACTORY)
    cfg = folder / "c.toml"
    cfg.write_text('model_factory = "models/mine.py:build"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "models").mkdir()  # a look-alike in the working folder is not what runs
    (elsewhere / "models" / "mine.py").write_text("raise SystemExit('the wrong file ran')\n")
    monkeypatch.chdir(elsewhere)
    argv = ["optimize", "--config", str(cfg), "--json", "--no-plots", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["success"]


@pytest.mark.parametrize("how", ["absolute", "module", "home"])
def test_absolute_module_and_home_model_factory_paths_still_work(tmp_path, monkeypatch, how):
    from templatedesign.config.files import load_config

    (tmp_path / "mine.py").write_text(_FACTORY)
    spec = {
        "absolute": f"{tmp_path / 'mine.py'}:build",
        "module": "templatedesign.models.resonator:resonator",
        "home": "~/mine.py:build",
    }[how]
    cfg = tmp_path / "sub" / "c.toml"
    cfg.parent.mkdir()
    cfg.write_text(f'model_factory = "{spec}"\n')
    assert load_config(cfg)["model_factory"] == spec  # kept as written
    if how != "home":
        from templatedesign.config import load

        monkeypatch.chdir(cfg.parent)
        assert load(cfg).model.name


def test_the_examples_run_from_any_folder(tmp_path, monkeypatch):
    from templatedesign.config import load

    monkeypatch.chdir(tmp_path)
    for name in ("fishtail.toml", "swimmer.toml"):
        built = load(ROOT / "examples" / name)
        assert built.model.name
    assert os.getcwd() == str(tmp_path)
