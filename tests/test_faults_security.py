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


def _factory(m: float) -> str:
    return f"from templatedesign.models.resonator import resonator\n\n\ndef build(**kw):\n    return resonator(m={m}, **kw)\n"


def _sweep_project(tmp_path, sweep_table: str):
    """A sweep file beside two model files (light.py, heavy.py), and a working folder elsewhere
    whose look-alike model files would stop the run if they were read."""
    project = tmp_path / "project"
    project.mkdir()
    (project / "light.py").write_text(_factory(10.0))
    (project / "heavy.py").write_text(_factory(14.0))
    sweep = project / "s.toml"
    sweep.write_text(f"[sweep]\n{sweep_table}\nwarm = false\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for name in ("light.py", "heavy.py"):
        (elsewhere / name).write_text("raise SystemExit('the wrong file ran')\n")
    return project, sweep, elsewhere


@pytest.mark.parametrize(
    "table",
    [
        'grid = { model_factory = ["light.py:build", "heavy.py:build"] }',
        'cases = [{ model_factory = "light.py:build" }, { model_factory = "heavy.py:build" }]',
    ],
)
def test_model_factories_of_a_sweep_grid_or_cases_are_read_beside_the_sweep_file(
    tmp_path, capsys, monkeypatch, table
):
    import pandas as pd

    project, sweep, elsewhere = _sweep_project(tmp_path, table)
    monkeypatch.chdir(elsewhere)
    out = tmp_path / "r.parquet"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    df = pd.read_parquet(out).set_index("input.model_factory")
    assert sorted(df.index) == ["heavy.py:build", "light.py:build"]  # as written in the file
    assert df["ok"].all()
    # each case is the design optimize gives for a config naming that model file
    for name in ("light", "heavy"):
        cfg = project / f"{name}.toml"
        cfg.write_text(f'model_factory = "{name}.py:build"\n')
        argv = ["optimize", "--config", str(cfg), "--json", "--no-plots"]
        assert main([*argv, "--out", str(tmp_path / "o")]) == 0
        doc = json.loads(capsys.readouterr().out)
        row = df.loc[f"{name}.py:build"]
        assert row["objective"] == pytest.approx(doc["solver"]["objective"], rel=1e-8)
        for p, v in doc["params"].items():
            assert row[f"param.{p}"] == pytest.approx(v, rel=1e-6)
    light, heavy = df.loc["light.py:build"], df.loc["heavy.py:build"]
    assert abs(light["objective"] - heavy["objective"]) > 1e-3  # two models, not one twice


def test_sweeps_without_a_relative_model_file_keep_their_case_ids(tmp_path, capsys, monkeypatch):
    """The case id is the hash of the case's config as before: a sweep recorded earlier is
    skipped, not run again."""
    import hashlib
    import tomllib

    import pandas as pd

    sweep = tmp_path / "s.toml"
    sweep.write_text(
        'model_factory = "templatedesign.models.resonator:resonator"\n'
        '[sweep]\ngrid = { "model.m" = [10.0, 12.0] }\n'
        'cases = [{ model_factory = "templatedesign.models.resonator:resonator" }]\n'
        "warm = false\n"
    )
    base = tomllib.loads(sweep.read_text())
    del base["sweep"]
    expected = set()
    for m in (10.0, 12.0):  # the old recipe, written out: sha256 of the sorted JSON
        raw = {**base, "model": {"m": m}}
        text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
        expected.add(hashlib.sha256(text.encode()).hexdigest()[:16])
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "r.parquet"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 2
    assert set(pd.read_parquet(out)["case_id"]) == expected
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["ran"], again["skipped"]) == (0, 2)


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def test_ipopt_output_holds_ipopts_log_of_the_solve(tmp_path, capsys, monkeypatch):
    import re

    monkeypatch.chdir(tmp_path)
    argv = ["optimize", "--preset", "resonator", "--backend", "ipopt", "--json", "--no-plots"]
    assert main([*argv, "--out", "plain"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*argv, "--out", "o", "--ipopt-output", "o/logs/ipopt.log"]) == 0
    doc = json.loads(capsys.readouterr().out)
    log = tmp_path / "o" / "logs" / "ipopt.log"
    assert doc["ipopt_output"] == str(log)
    assert _files(tmp_path) == {"o/logs/ipopt.log"}  # nothing written anywhere else
    text = log.read_text()
    assert "iter    objective    inf_pr" in text and "EXIT: Optimal Solution Found." in text
    # the design solve's own lines: its iteration count and objective, as the result has them
    iterations = [int(n) for n in re.findall(r"Number of Iterations\.+: (\d+)", text)]
    assert doc["solver"]["iterations"] in iterations
    objectives = [float(v) for v in re.findall(r"Objective\.+:\s+\S+\s+(\S+)", text)]
    assert any(v == pytest.approx(doc["solver"]["objective"], rel=1e-12) for v in objectives)
    # the log changes nothing of the solve
    assert doc["solver"]["objective"] == plain["solver"]["objective"]
    assert doc["params"] == plain["params"]
    # a second run empties the file first
    assert main([*argv, "--out", "o", "--ipopt-output", "o/logs/ipopt.log"]) == 0
    capsys.readouterr()
    assert log.read_text().count("This is Ipopt version") == text.count("This is Ipopt version")


def test_ipopt_output_says_so_when_the_reduced_path_solved(tmp_path, capsys, monkeypatch):
    from templatedesign.cli.ipopt_output import REDUCED_NOTE

    monkeypatch.chdir(tmp_path)
    argv = ["optimize", "--preset", "sdab", "--json", "--no-plots", "--ipopt-output", "ipopt.log"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["solver"]["backend"] == "reduced"  # the default auto: the reduced path solved
    text = (tmp_path / "ipopt.log").read_text()
    assert text.endswith(REDUCED_NOTE) and text.count(REDUCED_NOTE) == 1
    assert _files(tmp_path) == {"ipopt.log"}
