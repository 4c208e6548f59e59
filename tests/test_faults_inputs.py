"""Bad inputs on the command line: each exits 2 with a message naming what is wrong and where
(the file, the line, the key) and what to do, before any work where it can (the loaders' fuzzing
is ``test_faults_fuzz.py``).
"""

import json
import math
import subprocess
import sys

import pytest
from helpers import HANG_GUARD_S

from templatedesign.config.schema import validate


def _cli(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "templatedesign.cli", *args],
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
        **kw,
    )


def _bad(res, *needles):
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    for n in needles:
        assert n in res.stderr, res.stderr


class _Run:
    """``main(args)`` in this process (an exception other than exit 2 fails the test)."""

    def __init__(self, capsys):
        self.capsys = capsys

    def __call__(self, *args):
        from templatedesign.cli import main

        code = main([str(a) for a in args])
        out = self.capsys.readouterr()
        return subprocess.CompletedProcess(args, code, out.out, out.err)


@pytest.fixture
def run(capsys):
    return _Run(capsys)


def test_output_folders_are_checked_before_any_work(tmp_path, run):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    sweep = tmp_path / "s.toml"
    sweep.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 1.1] }\n')
    for args in (
        ["optimize", "--preset", "resonator", "--out", str(blocker)],
        ["optimize", "--preset", "resonator", "--out", str(blocker / "sub")],
        ["reproduce", "fig2", "--quick", "--out", str(blocker)],
        ["mechanism", "--tau1", "1.8", "--tau2", "3.6", "--qact-max", "0.3", "--out", str(blocker)],
        ["sweep", str(sweep), "--out", str(tmp_path)],
        ["sweep", str(sweep), "--out", str(blocker / "r.parquet")],
        ["sweep", str(sweep), "--out", str(tmp_path / "r.parquet"), "--csv", str(tmp_path)],
    ):
        _bad(run(*args), "--out" if "--csv" not in args else "--csv")
    assert not (tmp_path / "r.parquet").exists()  # refused before the sweep ran


def test_figures_that_cannot_be_written_do_not_lose_the_result(tmp_path, monkeypatch, capsys):
    from templatedesign.cli import main, optimize

    def broken(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(optimize, "_figures", broken)
    code = main(["optimize", "--preset", "resonator", "--out", str(tmp_path), "--json"])
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert code == 0 and doc["success"] and doc["figures"] == []
    assert "cannot write the figures" in out.err


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["simulate", "--preset", "sdab", "--frequency-hz", "0"], ["--frequency-hz", "positive"]),
        (["simulate", "--preset", "sdab", "--amplitude", "0"], ["--amplitude", "positive"]),
        (["optimize", "--preset", "resonator", "--set", "solver.ipopt.max_itr=5", "--no-plots"],
         ["solver.ipopt.max_itr", "max_iter"]),
        (["optimize", "--preset", "resonator", "--set", "solver.ipopt.max_iter=abc", "--no-plots"],
         ["max_iter", "integer"]),
        (["optimize", "--preset", "resonator", "--set", "solver.ipopt.tol=-1", "--no-plots"],
         ["out of range"]),
        (["optimize", "--preset", "resonator", "--set", 'solver.ipopt.mu_strategy="fast"',
          "--no-plots"], ["monotone, adaptive"]),
    ],
)  # fmt: skip
def test_bad_options_exit_2(args, needles, run):
    _bad(run(*args), *needles)


def _big_inputs(tmp_path):
    """Files of work whose size explodes: 10 values of 7 constants (1e7 scenarios), a grid of
    10 values of 6 keys (1e6 cases)."""
    vals = ", ".join(f"{1.0 + 0.01 * i:.2f}" for i in range(10))
    robust = tmp_path / "robust.toml"
    robust.write_text(
        'preset = "sdab"\n[robust]\n' + "".join(f'"model.c{i}" = [{vals}]\n' for i in range(7))
    )
    grid = ", ".join(f'"constraints.min_lift_mg{i}" = [{vals}]' for i in range(6))
    sweep = tmp_path / "grid.toml"
    sweep.write_text(f'preset = "resonator"\n[sweep]\ngrid = {{ {grid} }}\n')
    return {"robust": robust, "grid": sweep}


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["optimize", "--config", "{robust}", "--no-plots"],
         ["10,000,000 scenarios", "limit of 256", "pass --yes to run it anyway"]),
        (["sweep", "{grid}", "--out", "{tmp}/r.parquet", "--workers", "1"],
         ["1,000,000 cases", "limit of 100,000", "pass --yes to run it anyway"]),
        (["transmission", "--example", "--boot", "1e8"],
         ["--boot", "100,000,000 bootstrap resamples", "limit of 100,000", "--yes"]),
        (["simulate", "--preset", "sdab", "--frequency-hz", "1e-6"],
         ["RK4 steps per period", "1e-06 Hz", "limit of 262,144", "--yes"]),
        # refused before any step count: the drive is far from the preset's
        (["optimize", "--preset", "sdab", "--set", "template.drive_frequency_hz=0.01",
          "--no-plots"], ["template.drive_frequency_hz", "0.01 Hz is implausible", "[1.6, 16000]"]),
    ],
)  # fmt: skip
def test_work_above_its_size_limit_exits_2_with_size_and_limit(args, needles, run, tmp_path):
    files = {k: str(v) for k, v in _big_inputs(tmp_path).items()}
    res = run(*(a.format(tmp=tmp_path, **files) for a in args))
    _bad(res, *needles)
    assert res.stdout == ""
    assert not (tmp_path / "r.parquet").exists()  # refused before any case ran


def test_yes_runs_work_above_the_limit_and_the_size_is_announced(tmp_path, run, monkeypatch):
    import os

    from templatedesign.errors import YES_ENV
    from templatedesign.models.robobee import transmission_data

    monkeypatch.delenv(YES_ENV, raising=False)
    monkeypatch.setattr(transmission_data, "MAX_BOOT", 100)
    _bad(run("transmission", "--example", "--boot", "200", "--json"), "limit of 100", "--yes")
    res = run("transmission", "--example", "--boot", "200", "--json", "--yes")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["n_boot"] == 200
    assert "200 bootstrap resamples (above the limit of 100" in res.stderr  # said before
    assert YES_ENV not in os.environ  # --yes holds for its command only
    res = run("transmission", "--example", "--boot", "50", "--json")  # below: said, not refused
    assert res.returncode == 0 and "--boot: 50 bootstrap resamples" in res.stderr
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        'preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 1.1, 1.2] }\nmax_cases = 2\n'
    )
    out = str(tmp_path / "r.parquet")
    cmd = ["sweep", str(sweep), "--out", out, "--workers", "1", "--no-progress", "--json"]
    _bad(run(*cmd), "3 cases", "limit of 2", "max_cases", "--yes")
    res = run(*cmd, "--yes")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["ran"] == 3
    sweep.write_text(sweep.read_text().replace("max_cases = 2", "max_cases = 0"))
    _bad(run(*cmd), "max_cases", "positive integer")


def test_sizes_are_counted_without_building_the_work(monkeypatch):
    """A grid of 1e12 cases and a [robust] product of 1e12 scenarios are refused at once (their
    lists are multiplied, never expanded)."""
    from templatedesign.config.files import build
    from templatedesign.errors import YES_ENV, WorkTooLargeError
    from templatedesign.sweep import expand_cases

    monkeypatch.delenv(YES_ENV, raising=False)
    values = [float(v) for v in range(100)]
    grid = {f"constraints.c{i}": values for i in range(6)}
    with pytest.raises(WorkTooLargeError) as info:
        expand_cases({"preset": "resonator"}, grid=grid)
    assert info.value.size == 100**6 and info.value.limit == 100_000
    robust = {f"model.c{i}": values for i in range(6)}
    with pytest.raises(WorkTooLargeError) as info:
        expand_cases({"preset": "resonator", "robust": robust}, grid={"model.k": [1.0]})
    assert info.value.size == 100**6 and info.value.limit == 256
    with pytest.raises(WorkTooLargeError, match="scenarios"):
        build(validate({"preset": "resonator", "robust": {"model.k": values * 3}}))


def test_the_limits_leave_the_paper_sweeps_and_presets_alone():
    """Every sweep of the reproduce modules and every preset's simulated drive are below the
    limits (the authors' Fig. 4C grid, 3840 cases, is the largest)."""
    import math

    from templatedesign.models import flapping_wing
    from templatedesign.reproduce import fig3, fig4c
    from templatedesign.sweep.cases import MAX_CASES
    from templatedesign.verify.simulate import (
        MAX_STEPS_PER_PERIOD,
        PeriodicDrive,
        periodic_steady_state,
    )

    sizes = [
        math.prod(len(v) for v in fig3.grid(False).values()),
        math.prod(len(v) for v in fig4c.grid(False).values()) * len(fig4c.ratios(False)),
        math.prod(len(v) for v in fig4c.authors_grid(False).values())
        * len(fig4c.authors_cases(False, force_ref_mN=75.0)),
    ]
    assert sizes == [196, 1600, 3840] and max(sizes) < MAX_CASES / 10  # not even announced
    from templatedesign.cli import build_parser
    from templatedesign.config.points import MAX_SCENARIOS
    from templatedesign.models.robobee.transmission_data import MAX_BOOT

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    for command in ("optimize", "simulate", "sweep", "transmission"):
        text = next(a.help for a in sub[command]._actions if a.dest == "yes")
        for limit in (MAX_SCENARIOS, MAX_CASES, MAX_BOOT, MAX_STEPS_PER_PERIOD):
            assert f"over {limit} " in text  # --help says the limits as they are
    for preset in ("sdab", "bigbee"):
        model = flapping_wing(preset)
        f = model.template_defaults["drive_frequency_hz"]
        drive = PeriodicDrive.sinusoid(model.template_defaults["force_amplitude_mN"], f)
        ss = periodic_steady_state(model, model.initial_params(), drive)
        assert ss.converged and ss.steps <= MAX_STEPS_PER_PERIOD / 100


def test_bad_files_exit_2_with_file_and_line(tmp_path, run):
    import numpy as np

    folder = tmp_path / "folder"
    folder.mkdir()
    deep = tmp_path / "deep.toml"
    deep.write_text('preset = "resonator"\nx = ' + "[" * 5000 + "]" * 5000 + "\n")
    binary = tmp_path / "bin.csv"
    binary.write_bytes(bytes(range(256)) * 10)
    t = np.linspace(0.0, 5.0, 40)
    lines = ["t,phi,psi"] + [f"{x},{math.sin(x)},{math.cos(x)}" for x in t]
    nan = tmp_path / "nan.csv"
    nan.write_text("\n".join(lines[:8] + ["0.9,nan,0.1"] + lines[9:]) + "\n")
    back = tmp_path / "back.csv"
    back.write_text("\n".join(lines[:11] + ["0.1,0.2,0.3"] + lines[11:]) + "\n")
    measured = ["optimize", "--preset", "sdab", "--no-plots", "--set", "template.kind=measured"]
    _bad(run("optimize", "--config", str(folder)), "is a folder")
    _bad(run("optimize", "--config", str(deep)), "deep.toml", "nested too deeply")
    _bad(run(*measured, "--set", f"template.file={binary}"), "bin.csv", "not a text")
    _bad(run(*measured, "--set", f"template.file={folder}"), "is a folder")
    _bad(run(*measured, "--set", f"template.file={nan}"), "nan.csv:9:2", "finite")
    _bad(run(*measured, "--set", f"template.file={back}"), "back.csv:12:1", "backwards")
    _bad(run("kinematics", str(folder), "--frequency-hz", "100"), "is a folder")
    _bad(run("kinematics", str(binary), "--frequency-hz", "100"), "bin.csv")
    _bad(run("sweep", "--summary", str(folder)), "is a folder")
    _bad(run("sweep", "--summary", str(binary)), "not a readable Parquet")


def test_kinematics_infinite_frequency_exits_2(run):
    from pathlib import Path

    data = Path(__file__).parent / "data" / "mod1_a1_redo.csv"
    _bad(run("kinematics", str(data), "--frequency-hz", "inf"), "--frequency-hz", "finite")


def test_json_stdout_parses_with_ipopt_printing(tmp_path):
    res = _cli(
        "optimize", "--preset", "resonator", "--json", "--no-plots",
        "--set", "solver.ipopt.print_level=5",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)  # IPOPT's log went to stderr
    assert doc["success"] and "EXIT: Optimal Solution Found" in res.stderr


def test_sweep_option_checks(tmp_path, run):
    sweep = tmp_path / "s.toml"
    sweep.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 1.1] }\n')
    out = str(tmp_path / "r.parquet")
    _bad(run("sweep", str(sweep), "--out", out, "--dask-local", "0"), "--dask-local")
    _bad(run("sweep", str(sweep), "--out", out, "--workers", "0"), "--workers")
    _bad(run("sweep", str(sweep), "--out", out, "--wait-workers", "5"), "--scheduler")
    done = run("sweep", str(sweep), "--out", out, "--workers", "1", "--json", "--no-progress")
    assert done.returncode == 0, done.stderr
    json.loads(done.stdout)
    _bad(run("sweep", "--summary", out, "--sort", "nosuchcol"), "--sort", "objective")


# -- the second campaign's bad inputs (issue 25, M4 and M6): exit 2 or a named warning ----------


def _poke_zeroed(tmp_path):
    """poke1.csv with every coordinate 0 (the tracker's header kept)."""
    from pathlib import Path

    lines = (Path(__file__).parent / "data" / "poke1.csv").read_text().splitlines()
    rows = [lines[0], lines[1]]
    for line in lines[2:]:
        cells = line.split(",")
        rows.append(",".join([cells[0]] + ["0"] * (len(cells) - 1)))
    f = tmp_path / "zero.csv"
    f.write_text("\n".join(rows) + "\n")
    return f


_KIN = (
    '[kinematics.k]\nfiles = ["a.csv"]\nmodel = "sdab"\nfrequency_hz = 155.0\nvoltage_V = 180.0\n'
)
_MANIFESTS = {
    "tables = 1": ("tables = 1\n", ["tables", "[tables.ID]"]),
    "[tables] x = 1": ("[tables]\nx = 1\n", ["tables.x", "expected a table"]),
    "spar text": (_KIN + 'spar_distances_mm = "abc"\n', ["spar_distances_mm", "[0.2, 50] mm"]),
    "spar number": (_KIN + "spar_distances_mm = 5\n", ["spar_distances_mm", "[0.2, 50] mm"]),
    "[pairs] p = 5": ("[pairs]\np = 5\n", ["pairs.p", "expected a table"]),
    "empty": ("", ["no pair", "fig6"]),
}


@pytest.fixture
def robobee_env(monkeypatch):
    """``reproduce --data-dir`` and ``--manifest`` set these for the process: restored after."""
    for name in ("TEMPLATEDESIGN_ROBOBEE_DATA", "TEMPLATEDESIGN_ROBOBEE_MANIFEST"):
        monkeypatch.setenv(name, "")  # recorded, so that the value after the test is undone
        monkeypatch.delenv(name)


@pytest.mark.parametrize("name", list(_MANIFESTS))
def test_bad_manifests_exit_2(tmp_path, run, robobee_env, name):
    text, needles = _MANIFESTS[name]
    man = tmp_path / "m.toml"
    man.write_text(text)
    _bad(run("reproduce", "fig6", "--manifest", man, "--out", tmp_path / "o"), "m.toml", *needles)


def test_fig6_without_its_data_or_with_a_folder_as_manifest_exits_2(tmp_path, run, robobee_env):
    empty = tmp_path / "empty"
    empty.mkdir()
    _bad(run("reproduce", "fig6", "--manifest", empty, "--out", tmp_path / "o"), "is a folder")
    _bad(
        run("reproduce", "fig6", "--data-dir", empty, "--out", tmp_path / "o"),
        "pairs.sdab_lift", "sdab1.csv", "--data-dir",
    )  # fmt: skip


_SDAB = ["optimize", "--preset", "sdab", "--no-plots", "--set"]


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["simulate", "--preset", "sdab", "--param", "tau1=0"],
         ["--param tau1", "[0.3, 15] rad/mm"]),
        (["simulate", "--preset", "sdab", "--param", "Aw=-50"],
         ["--param Aw", "[5, 600] mm^2"]),
        (["mechanism", "--links", "1e300,1e300,1e300"], ["--links", "[0.001, 1000] mm"]),
        (["mechanism", "--links", "inf,1,1"], ["--links", "[0.001, 1000] mm"]),
        ([*_SDAB, "template.drive_frequency_hz=1e-300"],
         ["template.drive_frequency_hz", "[1.6, 16000] Hz"]),
        ([*_SDAB, "template.force_amplitude_mN=1e300"], ["template.force_amplitude_mN", "mN"]),
        ([*_SDAB, "template.stroke_pp_deg=1000"], ["template.stroke_pp_deg", "(0, 360]"]),
        ([*_SDAB, "constraints.min_lift_mg=300", "--set", "outputs.lift.min_mean=1.0"],
         ["outputs.lift.min_mean", "two spellings", "give only one"]),
        ([*_SDAB, "template.phases_deg=[0,90]"],
         ["template.phases_deg", "not used", "sinusoid"]),
        ([*_SDAB, "template.kind=measured", "--set", "template.file=x.csv",
          "--set", "template.amplitudes=[1,2]"], ["template.amplitudes", "not used"]),
        ([*_SDAB, "template.kind=measured", "--set", "template.file=x.csv",
          "--set", "template.stroke_pp_deg=90"], ["template.stroke_pp_deg", "not used"]),
        ([*_SDAB, "template.file=x.csv"], ["template.file", "not used", "measured"]),
        (["optimize", "--preset", "resonator", "--no-plots", "--set", "solver.ipopt.max_iter=true"],
         ["solver.ipopt.max_iter", "boolean"]),
        (["optimize", "--preset", "resonator", "--no-plots", "--set", "solver.starts=true"],
         ["solver.starts", "boolean"]),
        ([*_SDAB, "constraints.min_lift_mg=true"], ["constraints.min_lift_mg", "boolean"]),
        ([*_SDAB, "template.stroke_pp_deg=false"], ["template.stroke_pp_deg", "boolean"]),
        (["transmission", "--example", "--seed", "-1"], ["--seed", "0 or more"]),
        (["kinematics", "tests/data/mod1_static_155hz_180v.csv", "--frequency-hz", "155",
          "--spar-distances-mm", "1e6,1e6"], ["--spar-distances-mm", "[0.2, 50] mm"]),
    ],
)  # fmt: skip
def test_second_campaign_bad_values_exit_2(args, needles, run):
    from pathlib import Path

    root = Path(__file__).parents[1]
    args = [str(root / a) if a.startswith("tests/data/") else a for a in args]
    _bad(run(*args), *needles)


def test_an_hsl_linear_solver_without_hsl_exits_2(run, monkeypatch):
    from templatedesign.solvers import ipopt_options

    monkeypatch.setattr(ipopt_options, "hsl_available", lambda hsllib=None: False)
    res = run("optimize", "--preset", "resonator", "--no-plots",
              "--set", 'solver.ipopt.linear_solver="ma57"')  # fmt: skip
    _bad(res, "solver.ipopt.linear_solver", "HSL", "mumps")


def test_huge_sinusoid_lists_and_config_files_are_refused_unread(tmp_path, run):
    big = tmp_path / "big.toml"
    big.write_text('preset = "sdab"\n[template]\namplitudes = [' + "1.0," * 5000 + "]\n")
    res = run("optimize", "--config", big, "--no-plots")
    _bad(res, "template.amplitudes", "at most 1000")
    assert len(res.stderr) < 2000  # the value is shortened in the message
    huge = tmp_path / "huge.toml"
    with huge.open("w") as fh:
        fh.write('preset = "sdab"\n[template]\namplitudes = [')
        fh.write("1.0," * (5 * 2**20))
        fh.write("]\n")
    _bad(run("optimize", "--config", huge, "--no-plots"), "huge.toml", "16 MiB")


def test_duplicate_and_all_zero_poke_recordings(tmp_path, run):
    from pathlib import Path

    data = Path(__file__).parent / "data"
    p1 = data / "poke1.csv"
    _bad(run("transmission", p1, p1, p1), "poke1.csv", "given twice")
    copy = tmp_path / "copy.csv"
    copy.write_bytes(p1.read_bytes())
    _bad(run("transmission", p1, copy), "copy.csv", "a copy of")
    zero = _poke_zeroed(tmp_path)
    _bad(run("transmission", zero), "zero.csv", "does not move")
    res = run("transmission", zero, data / "poke2.csv", data / "poke3.csv", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["excluded"] == [str(zero)]
    (w,) = [w for w in doc["warnings"] if w["code"] == "recording_left_out"]
    assert "zero.csv" in w["message"] and "[recording_left_out]" in res.stderr


_NOISY = """print("import-time print")
from templatedesign.models.resonator import resonator


def model(**kw):
    print("build-time print")
    return resonator(**kw)
"""


def test_model_factories_that_print_exit_or_return_no_model(tmp_path, run):
    (tmp_path / "noisy.py").write_text(_NOISY)
    cfg = tmp_path / "c.toml"
    cfg.write_text('model_factory = "noisy.py:model"\n')
    res = run("optimize", "--config", cfg, "--json", "--no-plots")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["success"]  # stdout is the JSON document alone
    assert "import-time print" in res.stderr and "build-time print" in res.stderr
    res = run("simulate", "--config", cfg, "--json")
    assert json.loads(res.stdout)["converged"]
    for factory, needles in (
        ("sys:exit", ["model_factory", "SystemExit"]),
        ("os:getcwd", ["model_factory", "not a Model"]),
    ):
        cfg.write_text(f'model_factory = "{factory}"\n')
        _bad(run("optimize", "--config", cfg, "--json", "--no-plots"), *needles)
    (tmp_path / "div.py").write_text("def model(**kw):\n    return 1 / 0\n")
    cfg.write_text('model_factory = "div.py:model"\n')
    _bad(run("optimize", "--config", cfg, "--no-plots"), "ZeroDivisionError", "div.py:2")
    (tmp_path / "exits.py").write_text("import sys\nsys.exit(0)\n")
    cfg.write_text('model_factory = "exits.py:model"\n')
    _bad(run("optimize", "--config", cfg, "--no-plots"), "model_factory", "SystemExit")


def test_sweep_bad_chunk_retry_and_a_damaged_row(tmp_path, run):
    import sqlite3

    sweep = tmp_path / "s.toml"
    sweep.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 1.1] }\n')
    out = tmp_path / "r.parquet"
    _bad(run("sweep", sweep, "--out", out, "--retry", "bogus"), "--retry", "Solve_Succeeded")
    _bad(run("sweep", sweep, "--out", out, "--retry", "Solve_Succeded"), "did you mean")
    chunky = tmp_path / "c.toml"
    chunky.write_text(sweep.read_text() + "chunk = true\n")
    _bad(run("sweep", chunky, "--out", out), "sweep.chunk", "boolean")
    done = run("sweep", sweep, "--out", out, "--workers", "1", "--no-progress", "--json")
    assert done.returncode == 0, done.stderr
    again = run("sweep", sweep, "--out", out, "--workers", "1", "--no-progress",
                "--retry", "Solve_Succeeded", "--json")  # fmt: skip
    assert again.returncode == 0, again.stderr
    from templatedesign.sweep import database_path

    with sqlite3.connect(database_path(out)) as db:
        (cid,) = db.execute("SELECT case_id FROM results WHERE case_index = 1").fetchone()
        db.execute("UPDATE results SET row = 'not json{' WHERE case_id = ?", (cid,))
        db.execute("UPDATE meta SET value = CAST(value AS INTEGER) + 1 WHERE key = 'changes'")
    _bad(run("sweep", "--summary", out), cid, "damaged", "DELETE FROM results")


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["--out", "o", "--ipopt-output", "x.log"], ["--ipopt-output", "not a file under the --out"]),
        (["--out", "o", "--ipopt-output", "o/../x.log"], ["not a file under the --out folder o"]),
        (["--out", "o", "--ipopt-output", "o"], ["not a file under the --out folder o"]),
        (["--ipopt-output", "{elsewhere}/x.log"], ["not a file under the working folder"]),
        (["--ipopt-output", "../x.log"], ["not a file under the working folder"]),
        (["--ipopt-output", "link/x.log"], ["not a file under the working folder"]),
        (["--ipopt-output", "a\nprint_user_options yes"], ["--ipopt-output", "line break"]),
        (["--ipopt-output", "x\u0000.log"], ["--ipopt-output", "control character"]),
        (["--ipopt-output", "sub"], ["--ipopt-output", "is a folder"]),
        (["--ipopt-output", ""], ["--ipopt-output", "empty file name"]),
    ],
)  # fmt: skip
def test_ipopt_output_outside_the_run_folder_exits_2(tmp_path, monkeypatch, run, args, needles):
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    (work / "sub").mkdir(parents=True)
    elsewhere.mkdir()
    (work / "link").symlink_to(elsewhere)  # a link out of the folder leads out of it
    monkeypatch.chdir(work)
    before = sorted(tmp_path.rglob("*"))
    args = [a.replace("{elsewhere}", str(elsewhere)) for a in args]
    _bad(run("optimize", "--preset", "resonator", "--no-plots", *args), *needles)
    assert sorted(tmp_path.rglob("*")) == before  # refused before anything was written


@pytest.mark.parametrize(
    "table",
    ['cases = [{ model_factory = "nowhere.py:build" }]',
     'grid = { model_factory = ["templatedesign.models.resonator:resonator", "nowhere.py:build"] }'],
)  # fmt: skip
def test_a_sweep_case_naming_a_missing_model_file_exits_2(tmp_path, monkeypatch, run, table):
    (tmp_path / "sweeps").mkdir()
    sweep = tmp_path / "sweeps" / "s.toml"
    sweep.write_text(f"[sweep]\n{table}\n")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "nowhere.py").write_text("raise SystemExit('the wrong file ran')\n")
    case = 0 if table.startswith("cases") else 1
    res = run("sweep", sweep, "--out", tmp_path / "r.parquet")
    _bad(res, f"sweep case {case} (model_factory=nowhere.py:build): model_factory",
         f"model file not found: {tmp_path.resolve() / 'sweeps' / 'nowhere.py'}")  # fmt: skip
    assert not (tmp_path / "r.parquet").exists()
