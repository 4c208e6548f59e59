"""Sweeps solved in batches (``sweep.batch``): the same rows as one case at a time, the batch
handed to one batched solve per compiled structure, the setting checked, interrupts and resumes."""

import json
import signal
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pandas as pd
import pytest

from templatedesign.design.solve import DesignProblem
from templatedesign.errors import ConfigError
from templatedesign.sweep import (
    database_path,
    expand_cases,
    load_sweep_file,
    read_results,
    run_sweep,
    worker,
)

BASE = {"preset": "sdab"}
GRID = {"model.k_phi": [25.0, 30.0, 35.0, 40.0]}
EXPLICIT = [
    {},
    {"constraints.min_lift_mg": 5000.0},  # no design lifts this much: the solver fails
    {"template.kind": "measured", "template.file": "does-not-exist.csv"},  # invalid at build
]
#: columns that differ between two runs of the same cases however they are run
VOLATILE = ("worker", "finished_at")


def _fresh_worker() -> None:
    """Forget this process's compiled problems (``solver_compiled`` then means the same)."""
    state = worker._state()
    state["cache"].clear()
    state["problems"].clear()


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in df.columns if not c.startswith("time.") and c not in VOLATILE]
    return df[sorted(cols)].reset_index(drop=True)


@pytest.fixture(scope="module")
def unbatched() -> pd.DataFrame:
    _fresh_worker()
    return run_sweep(BASE, grid=GRID, explicit=EXPLICIT, workers=1, warm=False).table


def test_batched_rows_equal_the_unbatched_rows_but_for_timings(unbatched, monkeypatch):
    calls = []

    def solve_batch(self, specs, *, verify, evaluate_initial, return_exceptions, with_warnings):
        assert verify is False and evaluate_initial is False and return_exceptions is True
        assert with_warnings is False  # the worker finds them once the designs are verified
        calls.append(len(specs))
        return [self.solve(s, verify=False, evaluate_initial=False) for s in specs]

    monkeypatch.setattr(DesignProblem, "solve_batch", solve_batch, raising=False)
    _fresh_worker()
    batched = run_sweep(BASE, grid=GRID, explicit=EXPLICIT, workers=1, warm=False, batch=5)
    assert len(unbatched) == 12 and batched.ran == 12
    assert set(unbatched["status"]) >= {"Solve_Succeeded", "invalid"}
    assert unbatched["ok"].sum() == 4  # the four plain cases verify
    pd.testing.assert_frame_equal(_comparable(unbatched), _comparable(batched.table))
    # chunks of 5 cases (12 cases, 1 worker): 4 plain + 1 heavy, 3 heavy + 2 invalid, 2 invalid;
    # in each, the cases that build go to one call (the invalid ones fail at build)
    assert calls == [5, 3]


def test_batched_rows_equal_with_the_library_batched_solve(unbatched):
    """The library's own batched solve: on IPOPT (the problem's backend) design by design, so
    the rows are the unbatched ones."""
    _fresh_worker()
    batched = run_sweep(BASE, grid=GRID, explicit=EXPLICIT, workers=1, warm=False, batch=64)
    pd.testing.assert_frame_equal(_comparable(unbatched), _comparable(batched.table))


def test_batched_reduced_rows_equal_the_unbatched_reduced_rows():
    """On the reduced path the batch is solved by the batched interior point (and verified
    together): the rows equal those of one case at a time but for timings."""
    base = {"preset": "sdab", "solver": {"backend": "reduced"}}
    _fresh_worker()
    one = run_sweep(base, grid=GRID, explicit=EXPLICIT[:2], workers=1, warm=False).table
    _fresh_worker()
    batched = run_sweep(base, grid=GRID, explicit=EXPLICIT[:2], workers=1, warm=False, batch=8)
    assert batched.ran == 8 and one["ok"].sum() == 4
    pd.testing.assert_frame_equal(_comparable(one), _comparable(batched.table))


def test_a_failing_batched_solve_is_solved_again_case_by_case(unbatched, monkeypatch):
    def broken(self, specs, **kw):
        raise RuntimeError("the batch fails as a whole")

    monkeypatch.setattr(DesignProblem, "solve_batch", broken, raising=False)
    _fresh_worker()
    batched = run_sweep(BASE, grid=GRID, explicit=EXPLICIT, workers=1, warm=False, batch=12)
    pd.testing.assert_frame_equal(_comparable(unbatched), _comparable(batched.table))


def test_cases_of_two_structures_go_to_two_batched_solves(monkeypatch):
    seen = []

    def solve_batch(self, specs, **kw):
        seen.append((self.structure.peak, len(specs)))
        return [self.solve(s, verify=False, evaluate_initial=False) for s in specs]

    monkeypatch.setattr(DesignProblem, "solve_batch", solve_batch, raising=False)
    cases = expand_cases(
        {"preset": "resonator"},
        grid={"weights.power": [1.0, 0.5, 0.25]},  # the same model: one compiled structure
        cases=[{"solver.peak": "epigraph"}, {"solver.peak": "logsumexp"}],
    )
    rows = worker.run_batch([asdict(c) for c in cases])
    assert [r["case_id"] for r in rows] == [c.case_id for c in cases]  # in the cases' order
    assert sorted(seen) == [("epigraph", 3), ("logsumexp", 3)]
    one_by_one = [worker.run_case(asdict(c)) for c in cases]
    pd.testing.assert_frame_equal(
        _comparable(pd.DataFrame(rows).drop(columns="solver_compiled")),
        _comparable(pd.DataFrame(one_by_one).drop(columns="solver_compiled")),
    )


def test_batched_sweep_on_two_workers_equals_one_worker(tmp_path):
    base = {"preset": "resonator"}
    grid = {"model.k": [1.0, 1.1, 1.2], "weights.power": [1.0, 0.5, 0.25, 0.1]}
    one = run_sweep(base, grid=grid, workers=1, warm=False)
    two = run_sweep(base, grid=grid, workers=2, warm=False, batch=4, out=tmp_path / "r.parquet")
    assert two.ran == 12 and two.workers == 2
    a = _comparable(one.table).drop(columns="solver_compiled")
    pd.testing.assert_frame_equal(a, _comparable(two.table).drop(columns="solver_compiled"))
    pd.testing.assert_frame_equal(
        a, _comparable(read_results(tmp_path / "r.parquet")).drop(columns="solver_compiled")
    )


@pytest.mark.parametrize(
    ("batch", "warm", "expect"),
    [
        (0, False, "from 1 to"),
        (True, False, "whole number"),
        ("8", False, "whole number"),
        (2.0, False, "whole number"),
        (10**6, False, "from 1 to"),
        (8, True, "warm = false"),
    ],
)
def test_bad_batch_is_refused_with_what_to_do(batch, warm, expect):
    with pytest.raises(ConfigError, match=expect) as err:
        run_sweep({"preset": "resonator"}, grid={"model.k": [1.0]}, warm=warm, batch=batch)
    assert "sweep.batch" in str(err.value)


def test_sweep_file_batch(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 1.1] }\nwarm = false\n'
        "batch = 16\n"
    )
    assert load_sweep_file(f).batch == 16
    f.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0] }\nbatch = 16\n')
    with pytest.raises(ConfigError, match="warm = false") as err:
        load_sweep_file(f)
    assert f"{f}: sweep.batch" in str(err.value)
    f.write_text(
        'preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0] }\nwarm = false\nbatch = -1\n'
    )
    with pytest.raises(ConfigError, match="from 1 to"):
        load_sweep_file(f)
    f.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0] }\n')
    assert load_sweep_file(f).batch == 1  # one case at a time, as before


_SWALLOWED = """
import os, signal, sys
from templatedesign.sweep import worker
from templatedesign.cli import main

real = worker.run_batch
count = [0]

def run_batch(cases):
    count[0] += 1
    if count[0] == 2:  # a batch in progress when Ctrl-C is pressed twice
        os.kill(os.getpid(), signal.SIGINT)
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt as exc:  # what a solver that catches the interrupt reports
            return [worker.failure_row(c, "NonIpopt_Exception_Thrown", repr(exc)) for c in cases]
    return real(cases)

worker.run_batch = run_batch
sys.exit(main(sys.argv[1:]))
"""


def _batched_sweep_file(tmp_path: Path, n: int) -> Path:
    f = tmp_path / "s.toml"
    values = ", ".join(f"{1.0 + 0.05 * i:.2f}" for i in range(n))
    f.write_text(
        f'preset = "resonator"\n[sweep]\ngrid = {{ "model.k" = [{values}] }}\nwarm = false\n'
        "batch = 3\nchunk = 6\n"
    )
    return f


@pytest.mark.skipif(sys.platform != "linux", reason="sends signals")
def test_a_batch_cut_short_by_a_second_ctrl_c_is_not_recorded(tmp_path):
    n = 9
    f = _batched_sweep_file(tmp_path, n)
    out = tmp_path / "r.parquet"
    script = tmp_path / "swallow.py"
    script.write_text(_SWALLOWED)
    args = ["sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    res = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 130, res.stderr
    df = read_results(out)
    assert len(df) == 3 and set(df["status"]) == {"Solve_Succeeded"}  # the first batch only
    assert len(pd.read_parquet(out)) == 3
    rerun = subprocess.run(
        [sys.executable, "-m", "templatedesign.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert rerun.returncode == 0, rerun.stderr
    doc = json.loads(rerun.stdout)
    assert doc["ran"] == n - 3 and doc["by_status"] == {"Solve_Succeeded": n}


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="sends signals")
def test_a_killed_batched_sweep_resumes_to_the_uninterrupted_rows(tmp_path):
    import time

    n = 30
    lifts = ", ".join(str(160.0 + 0.5 * i) for i in range(n))
    f = tmp_path / "sdab.toml"
    f.write_text(
        f'preset = "sdab"\n[sweep]\ngrid = {{ "constraints.min_lift_mg" = [{lifts}] }}\n'
        "warm = false\nbatch = 4\n"
    )
    whole = tmp_path / "whole.parquet"
    cmd = [sys.executable, "-m", "templatedesign.cli", "sweep", str(f), "--no-progress"]
    subprocess.run([*cmd, "--out", str(whole), "--workers", "1"], check=True, timeout=600,
                   capture_output=True)  # fmt: skip
    out = tmp_path / "r.parquet"
    for at in (4, 12):  # killed twice, at different points, on two workers
        proc = subprocess.Popen([*cmd, "--out", str(out), "--workers", "2"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if database_path(out).exists() and len(read_results(out)) >= at:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        assert len(read_results(out)) < n
    subprocess.run([*cmd, "--out", str(out), "--workers", "2"], check=True, timeout=600,
                   capture_output=True)  # fmt: skip
    a, b = read_results(whole), read_results(out)
    drop = ["solver_compiled"]
    pd.testing.assert_frame_equal(
        _comparable(a).drop(columns=drop), _comparable(b).drop(columns=drop)
    )


def test_a_warm_chain_verifies_its_cases_together_with_the_rows_of_one_at_a_time(monkeypatch):
    """Warm-started cases of one model (k_phi is a runtime constant of the SDAB) are solved one
    after the other and verified together (up to WARM_VERIFY_BATCH); the rows are run_case's,
    in order; a replayed case is not verified; a stop yields the cases solved by then."""
    from templatedesign.verify import batch as vbatch

    cases = [asdict(c) for c in expand_cases(BASE, grid={"model.k_phi": [28.0, 29.0, 30.0, 31.0]})]
    _fresh_worker()
    alone = []
    for i, case in enumerate(cases):  # the chain one case at a time, as before
        ok = bool(alone and alone[-1]["success"])
        alone.append(worker.run_case(case, warm=i > 0 and ok))
    sizes = []
    real = vbatch.verify_designs

    def counted(model, results, **kw):
        sizes.append(len(results))
        return real(model, results, **kw)

    monkeypatch.setattr(vbatch, "verify_designs", counted)
    monkeypatch.setattr(worker, "WARM_VERIFY_WAIT_S", 60.0)
    _fresh_worker()
    groups = list(worker.iter_groups(cases, warm=True))
    assert [len(g) for g in groups] == [4] and sizes == [4]
    pd.testing.assert_frame_equal(
        _comparable(pd.DataFrame(groups[0])), _comparable(pd.DataFrame(alone))
    )
    sizes.clear()
    _fresh_worker()
    replayed = [{**cases[0], "replay": True}, *cases[1:]]
    rows = [r for g in worker.iter_groups(replayed, warm=True) for r in g]
    assert [r["case_id"] for r in rows] == [c["case_id"] for c in cases[1:]]
    assert sizes == [3]
    _fresh_worker()
    asked = []
    rows = [r for g in worker.iter_groups(cases, True, lambda: len(asked) >= 2,
                                          on_start=asked.extend) for r in g]  # fmt: skip
    assert [r["case_id"] for r in rows] == [c["case_id"] for c in cases[:2]]
    assert all(r["ok"] for r in rows)
    monkeypatch.setenv("TEMPLATEDESIGN_WARM_VERIFY_BATCH", "1")  # each case verified alone
    _fresh_worker()
    assert [len(g) for g in worker.iter_groups(cases, warm=True)] == [1, 1, 1, 1]
    for bad in ("0", "-3", "lots", "1.5"):  # refused before any case runs, naming the variable
        monkeypatch.setenv("TEMPLATEDESIGN_WARM_VERIFY_BATCH", bad)
        with pytest.raises(ConfigError, match="TEMPLATEDESIGN_WARM_VERIFY_BATCH"):
            run_sweep(BASE, grid={"model.k_phi": [30.0]}, workers=1)


def test_rows_say_where_the_reduced_path_fell_back_to_ipopt():
    """The ``fallback`` column: the reduced solve's status where IPOPT solved the case instead
    (as the JSON ``solver.fallback``), empty where the reduced path solved it; the same one
    at a time and batched."""
    base = {"preset": "sdab", "solver": {"backend": "reduced"}}
    grid = {"constraints.min_lift_mg": [180.0, 5000.0]}  # no design lifts 5000 mg
    cases = [asdict(c) for c in expand_cases(base, grid=grid)]
    _fresh_worker()
    one = [worker.run_case(c, warm=False) for c in cases]
    assert [(r["backend"], r["success"]) for r in one] == [("reduced", True), ("ipopt", False)]
    assert one[0]["fallback"] == "" and one[1]["fallback"].startswith("IPM_")
    assert [r["fallback"] for r in worker.run_batch(cases)] == [r["fallback"] for r in one]
