"""Sweeps: case expansion, the results file, local vs Dask, failures, kill and resume."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from helpers import HANG_GUARD_S

from templatedesign.errors import ConfigError
from templatedesign.sweep import (
    INFRASTRUCTURE_ERROR,
    ResultStore,
    StoreBusyError,
    best_designs,
    case_id,
    database_path,
    expand_cases,
    journal_path,
    load_sweep_file,
    read_results,
    run_sweep,
    summarise,
)

BASE = {"preset": "sdab"}
GRID = {"constraints.min_lift_mg": [170.0, 190.0], "model.k_phi": [25.0, 35.0]}


def test_grid_is_the_cartesian_product_last_key_fastest():
    cases = expand_cases(BASE, grid=GRID)
    assert [c.inputs for c in cases] == [
        {"constraints.min_lift_mg": 170.0, "model.k_phi": 25.0},
        {"constraints.min_lift_mg": 170.0, "model.k_phi": 35.0},
        {"constraints.min_lift_mg": 190.0, "model.k_phi": 25.0},
        {"constraints.min_lift_mg": 190.0, "model.k_phi": 35.0},
    ]
    assert [c.index for c in cases] == [0, 1, 2, 3]
    assert cases[3].raw == {
        "preset": "sdab",
        "constraints": {"min_lift_mg": 190.0},
        "model": {"k_phi": 35.0},
    }
    assert len({c.case_id for c in cases}) == 4


def test_explicit_cases_cross_the_grid_and_duplicates_are_one_case():
    cases = expand_cases(
        BASE,
        grid={"model.k_phi": [25.0, 35.0]},
        cases=[{"weights": {"power": 1.0}}, {"weights.power": 0.5}, {"weights.power": 1.0}],
    )
    assert len(cases) == 4  # the third explicit case repeats the first
    assert cases[2].inputs == {"weights.power": 0.5, "model.k_phi": 25.0}


def test_case_id_does_not_depend_on_key_order():
    a = {"preset": "sdab", "model": {"k_phi": 30.0}, "constraints": {"min_lift_mg": 200.0}}
    b = {"constraints": {"min_lift_mg": 200.0}, "model": {"k_phi": 30.0}, "preset": "sdab"}
    assert case_id(a) == case_id(b)
    assert case_id(a) != case_id({**a, "preset": "bigbee"})


def _old_id(raw):
    """The case id as sweeps recorded it before grid values were normalised."""
    import hashlib

    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def test_equal_grid_numbers_are_one_case_and_normal_values_keep_their_ids():
    mixed = expand_cases(BASE, grid={"constraints.min_lift_mg": [180, 180.0, 250]})
    assert [c.inputs["constraints.min_lift_mg"] for c in mixed] == [180.0, 250.0]
    assert all(isinstance(c.inputs["constraints.min_lift_mg"], float) for c in mixed)
    crossed = expand_cases(
        BASE, grid={"model.k_phi": [25.0]}, cases=[{"weights.power": 1}, {"weights.power": 1.0}]
    )
    assert len(crossed) == 1
    for grid in ({"constraints.min_lift_mg": [180, 250]}, GRID):  # all ints, all floats
        cases = expand_cases(BASE, grid=grid)
        expected = []
        for combo in __import__("itertools").product(*grid.values()):
            raw = {"preset": "sdab"}
            for key, value in zip(grid, combo, strict=True):
                top, sub = key.split(".")
                raw.setdefault(top, {})[sub] = value
            expected.append(_old_id(raw))
        assert [c.case_id for c in cases] == expected


def test_a_sweep_recorded_before_skips_its_cases_when_resumed(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 1.1] }\n')
    out = tmp_path / "r.parquet"
    ids = [_old_id({"preset": "resonator", "model": {"k": k}}) for k in (1.0, 1.1)]
    with ResultStore(out) as store:  # rows recorded under the ids of the earlier version
        store.add([_row(i, case_id=cid) for i, cid in enumerate(ids)])
    sf = load_sweep_file(sweep)
    assert [c.case_id for c in sf.cases] == ids
    with ResultStore(out) as store:
        assert {c.case_id for c in sf.cases} <= store.done


@pytest.mark.parametrize(
    ("grid", "expect"),
    [
        ({"constraints.min_lift": [180]}, "unknown key"),
        ({"constraints.min_lift_mg": [-5]}, "not admissible"),
        ({"constraints.min_lift_mg": 180}, "non-empty list"),
        ({"constraints.min_lift_mg": []}, "non-empty list"),
    ],
)
def test_bad_grid_is_reported_with_the_case_and_key(grid, expect):
    with pytest.raises(ConfigError) as err:
        expand_cases(BASE, grid=grid)
    assert expect in str(err.value)
    assert "constraints.min_lift" in str(err.value)


def test_sweep_file_errors_name_the_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('preset = "sdab"\n[sweep]\ngird = { "model.k_phi" = [20] }\n')
    with pytest.raises(ConfigError, match="gird"):
        load_sweep_file(f)
    f.write_text('preset = "sdab"\n')
    with pytest.raises(ConfigError, match=r"no \[sweep\] table"):
        load_sweep_file(f)
    f.write_text('preset = "sdab"\n[sweep]\ngrid = { "model.k_phi" = [20, 30] }\nchunk = 0\n')
    with pytest.raises(ConfigError, match="chunk"):
        load_sweep_file(f)
    f.write_text('preset = "sdab"\n[sweep]\ngrid = { "model.k_phi" = [20, 30] }\nchunk = true\n')
    with pytest.raises(ConfigError, match="boolean"):
        load_sweep_file(f)


def _row(i, **kw):
    return {
        "case_id": f"id{i}",
        "case_index": i,
        "status": "Solve_Succeeded",
        "success": True,
        "ok": True,
        **kw,
    }


def test_store_resumes_retries_and_the_latest_attempt_wins(tmp_path):
    path = tmp_path / "r.parquet"
    store = ResultStore(path, export_interval_s=0.0)
    store.add([_row(2, x=2.0), _row(0, x=0.0)])
    store.add([{**_row(1), "status": "error", "ok": False, "success": False, "message": "boom"}])
    store.close()
    df = read_results(path)
    assert list(df["case_id"]) == ["id0", "id1", "id2"]
    assert list(pd.read_parquet(path)["case_id"]) == ["id0", "id1", "id2"]
    assert df["x"].iloc[0] == 0.0
    again = ResultStore(path)
    assert again.done == {"id0", "id1", "id2"}
    again.close()
    retry = ResultStore(path, retry=["error"])
    assert retry.done == {"id0", "id2"}
    retry.add([_row(1, x=1.0)])  # the retried case succeeds: its second attempt wins
    assert retry.attempts("id1") == 2 and retry.attempts("id0") == 1
    # The retry run dies here (no close, no export): the database already has the new row.
    df = read_results(path)
    assert df.set_index("case_id").loc["id1", "status"] == "Solve_Succeeded"
    assert ResultStore(path).done == {"id0", "id1", "id2"}
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind


def test_infrastructure_errors_are_not_done(tmp_path):
    store = ResultStore(tmp_path / "r.parquet")
    store.add([_row(0), {**_row(1), "status": INFRASTRUCTURE_ERROR, "ok": False}])
    assert store.done == {"id0"}  # a plain rerun runs case 1 again
    store.close()


def test_export_is_periodic_and_types_survive(tmp_path):
    path = tmp_path / "r.parquet"
    store = ResultStore(path, export_interval_s=3600.0)
    store.add([_row(0, x=1, flag=True, note=None)])
    store.add([_row(1, x=2.5, flag=None, note="n")])
    assert not path.exists()  # not yet exported; the database has both rows
    assert len(read_results(path)) == 2
    store.close()
    df = pd.read_parquet(path)
    assert df["x"].tolist() == [1.0, 2.5]
    assert df["note"].isna().tolist() == [True, False] and df["note"].iloc[1] == "n"
    assert df["flag"].iloc[0] == True and df["case_index"].dtype == np.int64  # noqa: E712
    pd.testing.assert_frame_equal(df, read_results(path), check_dtype=False)


def test_old_journal_beside_a_parquet_is_imported_and_its_rows_win(tmp_path):
    path = tmp_path / "r.parquet"
    old = pd.DataFrame([{**_row(0), "status": "error", "ok": False}, _row(1, x=1.0)])
    old.to_parquet(path, index=False)
    with open(journal_path(path), "w") as fh:  # an earlier version's journal
        fh.write(json.dumps(_row(0, x=5.0)) + "\n" + json.dumps(_row(2, x=2.0)) + "\n")
        fh.write('{"case_id": "id3", "case_ind')  # a line cut off by a kill
    df = read_results(path)  # read without converting
    assert list(df["case_id"]) == ["id0", "id1", "id2"] and df["status"].iloc[0] != "error"
    store = ResultStore(path)  # imports both, removes the journal, exports
    assert store.done == {"id0", "id1", "id2"}
    store.close()
    assert not journal_path(path).exists() and database_path(path).exists()
    assert pd.read_parquet(path)["x"].tolist() == [5.0, 1.0, 2.0]


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        (
            b'{"case_id": "a", "case_index": 0}\n\xff\xfe\x00junk\n{"case_id": "b", "case_index": 1}\n',
            ":2",
        ),
        (b'{"case_id": 7, "case_index": 0}\n', "string case_id"),
    ],
)
def test_damaged_journal_is_reported_with_its_line(tmp_path, text, expect):
    from templatedesign.errors import DataFormatError

    path = tmp_path / "r.parquet"
    journal_path(path).write_bytes(text)
    with pytest.raises(DataFormatError, match=expect):
        read_results(path)
    with pytest.raises(DataFormatError, match="journal"):
        ResultStore(path)


def test_damaged_database_is_reported(tmp_path):
    from templatedesign.errors import DataFormatError

    path = tmp_path / "r.parquet"
    database_path(path).write_bytes(b"this is not a database" * 100)
    with pytest.raises(DataFormatError, match="damaged") as err:
        read_results(path)
    assert "move it away" in str(err.value)
    with pytest.raises(DataFormatError, match="damaged"):
        ResultStore(path)


def test_a_different_sweep_on_the_same_file_is_refused(tmp_path):
    path = tmp_path / "r.parquet"
    first = subprocess.Popen(
        [sys.executable, "-c", _HOLDER.format(path=str(path))],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert first.stdout.readline().strip() == "owned"
        with pytest.raises(StoreBusyError, match="another sweep"):
            ResultStore(path, owner="sweep-B")
        with pytest.raises(StoreBusyError, match="already running"):
            ResultStore(path, owner="sweep-A")
    finally:
        first.kill()
        first.wait()
        first.stdin.close()
        first.stdout.close()
    store = ResultStore(path, owner="sweep-B")  # the owner died: its record is stale
    store.add([_row(1)])
    store.close()
    assert set(read_results(path)["case_id"]) == {"id0", "id1"}


_HOLDER = """
import sys, time
from templatedesign.sweep import ResultStore
s = ResultStore({path!r}, owner="sweep-A")
s.add([{{"case_id": "id0", "case_index": 0, "status": "ok"}}])
print("owned", flush=True)
sys.stdin.read()  # hold the file until the test closes the pipe or kills this process
"""


def test_results_file_errors(tmp_path):
    from templatedesign.errors import DataFormatError

    bad = tmp_path / "bad.parquet"
    bad.write_text("not parquet")
    with pytest.raises(DataFormatError, match="not a readable Parquet"):
        read_results(bad)
    with pytest.raises(DataFormatError, match="not found"):
        read_results(tmp_path / "missing.parquet")


_FAILING = [
    {},
    {"constraints.min_lift_mg": 5000.0},  # no design lifts this much: the solver fails
    {"template.kind": "measured", "template.file": "does-not-exist.csv"},  # bad input at build
]


def _compare(a: pd.DataFrame, b: pd.DataFrame):
    assert list(a["case_id"]) == list(b["case_id"])
    assert list(a["status"]) == list(b["status"])
    cols = [c for c in a.columns if c.startswith(("param.", "metric.")) or c == "objective"]
    np.testing.assert_allclose(
        a[cols].to_numpy(float), b[cols].to_numpy(float), rtol=1e-5, atol=1e-8
    )


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local.parquet"
    return run_sweep(
        BASE, grid={"model.k_phi": [25.0, 35.0]}, explicit=_FAILING, out=out, workers=2, chunk=2
    )


def test_failing_cases_are_recorded_and_the_sweep_goes_on(local_sweep):
    df = local_sweep.table
    assert local_sweep.ran == 6 and len(df) == 6
    by_input = {
        (r.get("input.constraints.min_lift_mg"), r.get("input.template.kind")): r
        for r in df.to_dict("records")
    }
    ok = df[df["ok"].astype(bool)]
    assert len(ok) == 2  # the two plain cases
    assert np.all(ok["verify.ok"].astype(bool))
    heavy = df[df["input.constraints.min_lift_mg"] == 5000.0]
    assert not heavy["success"].any()
    invalid = df[df["status"] == "invalid"]
    assert len(invalid) == 2 and invalid["message"].str.contains("does-not-exist.csv").all()
    assert by_input and summarise(df)["verified"] == 2
    # Each worker compiled its solver once and re-used it for its later cases.
    solved = df[df["solver_compiled"].notna()]
    assert solved.groupby("worker")["solver_compiled"].sum().max() == 1
    # Versions are recorded on every row.
    assert df["version.casadi"].notna().all() and df["version.templatedesign"].notna().all()
    best = best_designs(df, 1)
    assert best["objective"].iloc[0] == ok["objective"].min()
    # every output's cycle mean is in the summary of the best designs
    assert {"metric.mean_lift", "metric.mean_drag"} <= set(best.columns)


def test_in_process_and_dask_local_cluster_give_the_same_table(local_sweep, tmp_path):
    pytest.importorskip("distributed")
    cases = local_sweep.table
    serial = run_sweep(
        BASE, grid={"model.k_phi": [25.0, 35.0]}, explicit=_FAILING, workers=1, chunk=2
    )
    _compare(cases, serial.table)
    dask = run_sweep(
        BASE,
        grid={"model.k_phi": [25.0, 35.0]},
        explicit=_FAILING,
        dask_local=2,
        chunk=2,
        out=tmp_path / "dask.parquet",
    )
    _compare(cases, dask.table)
    _compare(cases, read_results(tmp_path / "dask.parquet"))
    # An existing cluster, reached by its scheduler address.
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0") as cluster:
        remote = run_sweep(
            BASE,
            grid={"model.k_phi": [25.0, 35.0]},
            explicit=_FAILING,
            scheduler=cluster.scheduler_address,
            chunk=2,
        )
    _compare(cases, remote.table)


def _sweep_file(tmp_path, n):
    lifts = ", ".join(str(160.0 + 2 * i) for i in range(n))
    f = tmp_path / "kill.toml"
    f.write_text(
        f'preset = "sdab"\n[sweep]\ngrid = {{ "constraints.min_lift_mg" = [{lifts}] }}\nchunk = 1\n'
    )
    return f


def _cli(*args):
    return [sys.executable, "-m", "templatedesign.cli", *args]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_killed_sweep_resumes_without_duplicates_or_losses(tmp_path, sig):
    n = 60
    f = _sweep_file(tmp_path, n)
    out = tmp_path / "r.parquet"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress")
    log = tmp_path / "stderr.txt"
    with open(log, "wb") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + HANG_GUARD_S
    while time.monotonic() < deadline and proc.poll() is None:
        if database_path(out).exists() and len(read_results(out)) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, log.read_text()
    proc.send_signal(sig)
    proc.wait(timeout=HANG_GUARD_S)
    if sig != signal.SIGKILL:
        assert proc.returncode in (130, -sig, 128 + sig)
    partial = read_results(out)  # readable, whole rows only (from the database)
    pd.read_parquet(out) if out.exists() else None  # the Parquet file itself is always whole
    assert 2 <= len(partial) < n
    assert partial["case_id"].is_unique and partial["status"].notna().all()
    done = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=HANG_GUARD_S)
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["skipped"] == len(partial) and doc["ran"] == n - len(partial)
    final = read_results(out)
    assert len(final) == n and final["case_id"].is_unique
    assert sorted(final["case_index"]) == list(range(n))
    kept = final.set_index("case_id").loc[partial["case_id"], "objective"].to_numpy()
    np.testing.assert_array_equal(kept, partial["objective"].to_numpy())  # nothing recomputed


def test_summary_command(local_sweep, capsys):
    from templatedesign.cli import main

    assert main(["sweep", "--summary", str(local_sweep.path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cases"] == 6 and doc["verified"] == 2
    assert doc["by_status"]["invalid"] == 2
    assert len(doc["best"]) == 2


def test_sweep_cli_bad_input_exits_2(tmp_path, capsys):
    from templatedesign.cli import main

    f = tmp_path / "s.toml"
    f.write_text('preset = "sdab"\n[sweep]\ngrid = { "constraints.min_lift_mgg" = [180] }\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "r.parquet")]) == 2
    err = capsys.readouterr().err
    assert "min_lift_mgg" in err and "unknown key" in err
    assert main(["sweep", "--summary", str(tmp_path / "nothing.parquet")]) == 2
    assert main(["sweep"]) == 2


def _children(pid: int) -> set[int]:
    from pathlib import Path

    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc to find the worker processes")
def test_workers_exit_when_the_sweep_is_killed(tmp_path):
    from pathlib import Path

    f = _sweep_file(tmp_path, 40)
    out = tmp_path / "r.parquet"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + HANG_GUARD_S
    while time.monotonic() < deadline and proc.poll() is None:
        if database_path(out).exists() and len(read_results(out)) >= 1:  # workers are running
            break
        time.sleep(0.05)
    workers = _children(proc.pid)
    assert proc.poll() is None and workers
    proc.kill()
    proc.wait(timeout=HANG_GUARD_S)
    deadline = time.monotonic() + HANG_GUARD_S
    while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.1)
    alive = [w for w in workers if Path(f"/proc/{w}").exists() and "zombie" not in _state(w)]
    assert not alive, f"worker processes outlived the killed sweep: {alive}"


def _state(pid: int) -> str:
    from pathlib import Path

    try:
        return (
            "zombie"
            if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
            else "alive"
        )
    except OSError:
        return "gone"


def test_the_statuses_a_sweep_records_come_from_where_they_are_made():
    """``--retry`` takes the statuses a sweep records: every status the solvers, the energy
    check and the sweep itself give a row (and that ``SolveStatus`` advises on), each once."""
    from templatedesign.cli.sweep import recorded_statuses
    from templatedesign.design.results import _STATUS_TABLE
    from templatedesign.solvers import ipm, reduced
    from templatedesign.solvers.ipopt import RETURN_STATUSES
    from templatedesign.sweep import worker
    from templatedesign.sweep.executors import HUNG

    found = recorded_statuses()
    assert len(found) == len(set(found))
    made = {*RETURN_STATUSES, *ipm.STATUSES, *reduced.STATUSES, *_STATUS_TABLE}
    made |= {worker.ERROR, worker.INVALID, worker.INFEASIBLE, INFRASTRUCTURE_ERROR, HUNG}
    assert set(found) == made
    assert "interrupted" not in found  # a sweep never recorded it
