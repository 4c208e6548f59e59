"""Sweeps: case expansion, the results file, local vs Dask, failures, kill and resume."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from templatedesign.errors import ConfigError
from templatedesign.sweep import (
    ResultStore,
    best_designs,
    case_id,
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


def _row(i, **kw):
    return {
        "case_id": f"id{i}",
        "case_index": i,
        "status": "Solve_Succeeded",
        "success": True,
        "ok": True,
        **kw,
    }


def test_store_resumes_and_retries(tmp_path):
    path = tmp_path / "r.parquet"
    store = ResultStore(path, flush_interval_s=0.0)
    store.add([_row(2, x=2.0), _row(0, x=0.0)])
    store.add([{**_row(1), "status": "error", "ok": False, "success": False, "message": "boom"}])
    store.add([_row(0, x=99.0)])  # already recorded: ignored
    store.close()
    df = read_results(path)
    assert list(df["case_id"]) == ["id0", "id1", "id2"]
    assert df["x"].iloc[0] == 0.0
    again = ResultStore(path)
    assert again.done == {"id0", "id1", "id2"}
    retry = ResultStore(path, retry=["error"])
    assert retry.done == {"id0", "id2"}
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind
    assert not journal_path(path).exists()  # emptied by the final flush


def test_journalled_rows_survive_a_crash_before_the_flush(tmp_path):
    path = tmp_path / "r.parquet"
    store = ResultStore(path, flush_interval_s=3600.0)
    store.add([_row(0, x=0.0)])
    store.flush()
    store.add([_row(1, x=1.0), _row(2, x=2.0)])  # journalled, not yet in the Parquet file
    store._journal.close()  # the process dies here: no flush, no close
    with open(journal_path(path), "a") as fh:
        fh.write('{"case_id": "id3", "case_ind')  # a line cut off by a kill
    assert len(pd.read_parquet(path)) == 1
    df = read_results(path)  # a crash now loses nothing: the journal holds rows 1 and 2
    assert list(df["case_id"]) == ["id0", "id1", "id2"]
    again = ResultStore(path)
    assert again.done == {"id0", "id1", "id2"}
    again.close()  # merges the journal into the Parquet file
    assert list(pd.read_parquet(path)["case_id"]) == ["id0", "id1", "id2"]
    assert not journal_path(path).exists()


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
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and len(read_results(out)) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, log.read_text()
    proc.send_signal(sig)
    proc.wait(timeout=60)
    if sig != signal.SIGKILL:
        assert proc.returncode in (130, -sig, 128 + sig)
    partial = read_results(out)  # readable, whole rows only (Parquet file and journal)
    pd.read_parquet(out) if out.exists() else None  # the Parquet file itself is always whole
    assert 2 <= len(partial) < n
    assert partial["case_id"].is_unique and partial["status"].notna().all()
    done = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300)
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
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal_path(out).exists() or out.exists():
            break
        time.sleep(0.05)
    workers = _children(proc.pid)
    assert proc.poll() is None and workers
    proc.kill()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 20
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
