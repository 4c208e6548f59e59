"""Faults injected into a sweep's results: kills and signals during the export, double Ctrl-C in a
solve, odd file names, a full disk, stale owner records (issue 25: H1, H2, M1, M2, M5)."""

import errno
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from templatedesign.sweep import ResultStore, StoreBusyError, database_path, read_results

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc, sends signals")

RESONATOR = 'preset = "resonator"\n[sweep]\ngrid = {{ "model.k" = [{values}] }}\nchunk = {chunk}\n'


def _resonator_sweep(tmp_path: Path, n: int, chunk: int = 2, name: str = "s.toml") -> Path:
    f = tmp_path / name
    values = ", ".join(f"{1.0 + 0.05 * i:.2f}" for i in range(n))
    f.write_text(RESONATOR.format(values=values, chunk=chunk))
    return f


def _sdab_sweep(tmp_path: Path, n: int) -> Path:
    lifts = ", ".join(str(160.0 + 0.25 * i) for i in range(n))
    f = tmp_path / "sdab.toml"
    f.write_text(
        f'preset = "sdab"\n[sweep]\ngrid = {{ "constraints.min_lift_mg" = [{lifts}] }}\nchunk = 4\n'
    )
    return f


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "templatedesign.cli", *args]


def _db_rows(out: Path) -> pd.DataFrame:
    with sqlite3.connect(database_path(out)) as db:
        return pd.read_sql("SELECT case_id, status, row FROM results", db)


def _assert_parquet_is_the_database(out: Path, n: int) -> None:
    pq = pd.read_parquet(out)
    db = _db_rows(out)
    assert len(pq) == len(db) == n
    assert set(pq["case_id"]) == set(db["case_id"])


# -------------------------------------------------------------------- H1: the export is complete

_EXPORT_FAULT = """
import os, signal, sys, time
import pyarrow.parquet as pq
from templatedesign.sweep import store, worker
from templatedesign.cli import main

SIG = {sig}
real_init, real_close, real_write, real_maybe = (
    store.ResultStore.__init__, store.ResultStore.close, pq.ParquetWriter.write_table,
    store.ResultStore.maybe_export,
)
final = []
periodic = []

def init(self, *a, **kw):
    kw["export_interval_s"] = 0.0  # a periodic export after each of the first three rows
    real_init(self, *a, **kw)

def maybe_export(self):
    periodic.append(1)
    if len(periodic) <= 3:
        real_maybe(self)

def close(self):
    final.append(True)
    return real_close(self)

def write(self, table, *a, **kw):
    real_write(self, table, *a, **kw)
    if final and len(final) == 1:  # in the middle of the final export
        final.append(True)
        os.kill(os.getpid(), SIG)
        time.sleep(0.5)  # a signal handler runs meanwhile

store.ResultStore.__init__, store.ResultStore.close = init, close
worker.WARM_VERIFY_BATCH = 1  # one row at a time: the periodic exports hold the first three
store.ResultStore.maybe_export = maybe_export
pq.ParquetWriter.write_table = write
sys.exit(main(sys.argv[1:]))
"""


def _run_with_export_fault(tmp_path, sig, *args):
    script = tmp_path / "fault.py"
    script.write_text(_EXPORT_FAULT.format(sig=int(sig)))
    return subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=300
    )


def test_killed_during_the_final_export_a_rerun_with_nothing_to_do_exports(tmp_path):
    n = 6
    f = _resonator_sweep(tmp_path, n)
    out = tmp_path / "r.parquet"
    args = ["sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    first = _run_with_export_fault(tmp_path, signal.SIGKILL, *args)
    assert first.returncode == -signal.SIGKILL, first.stderr
    assert len(_db_rows(out)) == n  # every case was committed before the export began
    assert len(pd.read_parquet(out)) == 3  # the periodic exports
    rerun = subprocess.run(_cli(*args), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    doc = json.loads(rerun.stdout)
    assert doc["ran"] == 0 and doc["skipped"] == n
    _assert_parquet_is_the_database(out, n)
    assert not list(tmp_path.glob(".*.tmp"))  # the killed export's temporary file is gone


def test_a_first_sigterm_during_the_final_export_lets_it_finish(tmp_path):
    n = 4
    f = _resonator_sweep(tmp_path, n)
    out = tmp_path / "r.parquet"
    args = ["sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    res = _run_with_export_fault(tmp_path, signal.SIGTERM, *args)
    assert res.returncode == 0, res.stderr  # every case is recorded and exported
    assert "writing the results file" in res.stderr and "Traceback" not in res.stderr
    assert json.loads(res.stdout)["cases"] == n
    _assert_parquet_is_the_database(out, n)


def test_an_exported_file_replaced_by_an_older_copy_is_exported_again(tmp_path):
    out = tmp_path / "r.parquet"
    with ResultStore(out, export_interval_s=0.0) as store:
        store.add([{"case_id": "a", "case_index": 0, "status": "ok"}])
        old = out.read_bytes()
        store.add([{"case_id": "b", "case_index": 1, "status": "ok"}])
    out.write_bytes(old)  # e.g. restored from a backup
    assert len(read_results(out)) == 2  # the database is read: the file is behind
    with ResultStore(out):
        pass  # nothing added: the export is brought up to date all the same
    assert len(pd.read_parquet(out)) == 2


# ------------------------------------------------------------ H2: no made-up failure on Ctrl-C

_SWALLOWED = """
import os, signal, sys
from templatedesign.sweep import worker
from templatedesign.cli import main

real = worker._solve_case  # a case's solve, in a warm chain
count = [0]

def solve_case(case, warm=False):
    count[0] += 1
    if count[0] == 3:  # a solve in progress when Ctrl-C is pressed twice
        os.kill(os.getpid(), signal.SIGINT)
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt as exc:  # what a solver that catches the interrupt reports
            return worker.failure_row(case, "NonIpopt_Exception_Thrown", repr(exc))
    return real(case, warm=warm)

worker._solve_case = solve_case
worker.WARM_VERIFY_BATCH = 1  # each case's row as it is solved: the two before the interrupt
sys.exit(main(sys.argv[1:]))
"""


def test_a_solve_cut_short_by_a_second_ctrl_c_is_not_recorded(tmp_path):
    """The solver swallows the interrupt and returns a failure: it must not reach the results."""
    n = 6
    f = _resonator_sweep(tmp_path, n, chunk=6)
    out = tmp_path / "r.parquet"
    script = tmp_path / "swallow.py"
    script.write_text(_SWALLOWED)
    args = ["sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    res = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 130, res.stderr
    rows = _db_rows(out)
    assert len(rows) == 2 and set(rows["status"]) == {"Solve_Succeeded"}
    _assert_parquet_is_the_database(out, 2)  # the export after the interrupt is whole
    rerun = subprocess.run(_cli(*args), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert json.loads(rerun.stdout)["by_status"] == {"Solve_Succeeded": n}
    _assert_parquet_is_the_database(out, n)


def _double_ctrl_c(tmp_path: Path, f: Path, out: Path, rows: int, gap: float) -> None:
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress")
    with open(tmp_path / "err.txt", "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if database_path(out).exists() and len(read_results(out)) >= rows:
            break
        time.sleep(0.01)
    assert proc.poll() is None, (tmp_path / "err.txt").read_text()
    proc.send_signal(signal.SIGINT)
    time.sleep(gap)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    text = (tmp_path / "err.txt").read_text()
    assert proc.returncode == 130 and "Traceback" not in text, text
    assert "interrupted" in text


def _double_ctrl_c_recipe(tmp_path: Path, repetitions: int) -> None:
    """``kill -INT; sleep 0.1; kill -INT`` (and shorter gaps, which land inside a solve more
    often), repeated on one results file, then a plain rerun."""
    n = 20 + 10 * repetitions  # enough cases that no interrupted run reaches the end
    f = _sdab_sweep(tmp_path, n)
    out = tmp_path / "r.parquet"
    for k in range(repetitions):
        before = len(read_results(out)) if database_path(out).exists() else 0
        _double_ctrl_c(tmp_path, f, out, before + 2, gap=(0.1, 0.02, 0.005)[k % 3])
        df = read_results(out)
        # every case of this grid solves: any other status is a made-up failure
        assert set(df["status"]) == {"Solve_Succeeded"}, (k, df["status"].value_counts())
        assert df["ok"].all() and df["case_id"].is_unique
        assert len(df) < n
    done = subprocess.run(
        _cli("sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress", "--json"),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["by_status"] == {"Solve_Succeeded": n}
    _assert_parquet_is_the_database(out, n)


def test_double_ctrl_c_in_a_real_solve_records_no_failure(tmp_path):
    _double_ctrl_c_recipe(tmp_path, repetitions=1)


@pytest.mark.slow
def test_double_ctrl_c_twenty_times_records_no_failure(tmp_path):
    _double_ctrl_c_recipe(tmp_path, repetitions=20)


# ---------------------------------------------------------------------- M1: any legal file name


@pytest.mark.parametrize(
    "name", ["res#1.parquet", "a?b.parquet", "p%41.parquet", "with space.parquet", "ünï ☃.parquet"]
)
def test_any_legal_file_name_holds_the_results(tmp_path, capsys, name):
    from templatedesign.cli import main

    f = _resonator_sweep(tmp_path, 2)
    out = tmp_path / "o" / name
    csv = tmp_path / "o" / "r.csv"
    argv = ["sweep", str(f), "--out", str(out), "--workers", "1", "--json", "--csv", str(csv)]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cases"] == 2 and doc["by_status"] == {"Solve_Succeeded": 2}
    assert len(pd.read_csv(csv)) == 2 and len(read_results(out)) == 2
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(
        [name, f".{name}.db", f".{name}.db-wal", f".{name}.db-shm", "r.csv"]
    )  # no stray file from a cut-off URI
    assert main(["sweep", "--summary", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cases"] == 2


# ------------------------------------------------------------- M2: a full disk, a failing export


def _enospc(*a, **kw):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_failing_periodic_export_does_not_stop_the_sweep(tmp_path, monkeypatch, capfd):
    import pyarrow.parquet as pq

    from templatedesign.sweep import run_sweep

    real = pq.ParquetWriter.__init__
    calls = []

    def flaky(self, *a, **kw):
        calls.append(1)
        if len(calls) <= 2:  # the disk is full for a while
            _enospc()
        real(self, *a, **kw)

    monkeypatch.setattr(pq.ParquetWriter, "__init__", flaky)
    out = tmp_path / "r.parquet"
    res = run_sweep(
        {"preset": "resonator"},
        grid={"model.k": [1.0, 1.1, 1.2, 1.3]},
        out=out,
        workers=1,
        export_interval_s=0.0,
    )
    err = capfd.readouterr().err
    assert res.ran == 4 and res.table["ok"].all()
    assert err.count("No space left on device") == 1  # said once, not at every row
    _assert_parquet_is_the_database(out, 4)


def test_a_full_disk_at_the_final_export_gives_exit_1_a_message_and_the_summary(
    tmp_path, monkeypatch, capsys
):
    import pyarrow.parquet as pq

    from templatedesign.cli import main

    f = _resonator_sweep(tmp_path, 3)
    out = tmp_path / "r.parquet"
    argv = ["sweep", str(f), "--out", str(out), "--workers", "1", "--json"]
    with monkeypatch.context() as m:
        m.setattr(pq.ParquetWriter, "__init__", _enospc)
        code = main(argv)
    cap = capsys.readouterr()
    assert code == 1, cap.err
    assert cap.err.count("error: ") == 1 and "Traceback" not in cap.err
    assert "cannot write the results file (No space left on device)" in cap.err
    doc = json.loads(cap.out)
    assert doc["cases"] == 3 and doc["ran"] == 3 and "No space left" in doc["error"]
    assert not out.exists() and len(read_results(out)) == 3  # every case is in the database
    assert main(argv) == 0  # space again: the rerun has nothing to do and exports
    json.loads(capsys.readouterr().out)
    _assert_parquet_is_the_database(out, 3)


def test_a_full_database_mid_run_gives_exit_1_and_keeps_the_cases(tmp_path, monkeypatch, capsys):
    from templatedesign.cli import main

    real = ResultStore._connect

    def small(self):
        db = real(self)
        if not self._readonly:  # the disk fills up after a few rows
            (pages,) = db.execute("PRAGMA page_count").fetchone()
            db.execute(f"PRAGMA max_page_count = {pages + 2}")
        return db

    f = _resonator_sweep(tmp_path, 30)
    out = tmp_path / "r.parquet"
    argv = ["sweep", str(f), "--out", str(out), "--workers", "1", "--json"]
    with monkeypatch.context() as m:
        m.setattr(ResultStore, "_connect", small)
        code = main(argv)
    cap = capsys.readouterr()
    assert code == 1, cap.err
    assert "cannot write the sweep's results database (database or disk is full)" in cap.err
    assert "damaged" not in cap.err and "Traceback" not in cap.err
    doc = json.loads(cap.out)
    kept = len(read_results(out))
    assert 0 < kept < 30 and doc["cases"] == kept
    assert main(argv) == 0  # room again: the rerun completes
    assert json.loads(capsys.readouterr().out)["cases"] == 30
    _assert_parquet_is_the_database(out, 30)


# -------------------------------------------------------------------- M5: stale owner records


def _owner(out: Path, pid: int, started: str | None, heartbeat: float) -> None:
    with ResultStore(out) as store:
        store.add([{"case_id": "a", "case_index": 0, "status": "ok"}])
    with sqlite3.connect(database_path(out)) as db:
        db.execute(
            "INSERT OR REPLACE INTO owner (id, sweep, pid, host, heartbeat, started)"
            " VALUES (1, 'other', ?, ?, ?, ?)",
            (pid, os.uname().nodename, heartbeat, started),
        )


@pytest.fixture
def live_pid():
    proc = subprocess.Popen(["sleep", "120"])
    yield proc.pid
    proc.kill()
    proc.wait()


def test_a_live_pid_that_started_after_the_owner_is_a_stale_owner(tmp_path, live_pid):
    from templatedesign.sweep.owner import process_start as _process_start

    out = tmp_path / "r.parquet"
    _owner(out, live_pid, _process_start(live_pid), time.time())
    with pytest.raises(StoreBusyError, match="another sweep"):
        ResultStore(out, owner="mine")  # that very process, beating: alive
    _owner(out, live_pid, "another-boot:12345", time.time())  # the pid was reused since
    ResultStore(out, owner="mine").close()


def test_a_day_old_heartbeat_on_this_host_is_a_stale_owner(tmp_path, live_pid):
    from templatedesign.sweep.owner import process_start as _process_start

    out = tmp_path / "r.parquet"
    _owner(out, live_pid, _process_start(live_pid), time.time() - 86400)
    ResultStore(out, owner="mine").close()


_HOLDER = """
import sys, time
from templatedesign.sweep import ResultStore, sweep_fingerprint, load_sweep_file
s = ResultStore({out!r}, owner=sweep_fingerprint(load_sweep_file({f!r}).cases))
print("owned", flush=True)
time.sleep(120)
"""


def test_force_unlock_takes_over_with_a_warning(tmp_path):
    f = _resonator_sweep(tmp_path, 2)
    out = tmp_path / "r.parquet"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER.format(out=str(out), f=str(f))],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "owned"
        cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "1", "--json")
        refused = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert refused.returncode == 2 and "--force-unlock" in refused.stderr
        forced = subprocess.run(
            [*cmd, "--force-unlock"], capture_output=True, text=True, timeout=300
        )
        assert forced.returncode == 0, forced.stderr
        assert "warning: taking over" in forced.stderr and f"process {holder.pid}" in forced.stderr
        assert json.loads(forced.stdout)["cases"] == 2
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()


# ------------------------------------------------- L2: a resumed warm sweep, the same results


def _kill_after(cmd: list[str], out: Path, rows: int) -> None:
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if database_path(out).exists() and len(read_results(out)) >= rows:
            break
        time.sleep(0.02)
    proc.kill()
    proc.wait()


@pytest.mark.slow
def test_a_warm_sweep_killed_three_times_resumes_to_the_uninterrupted_results(tmp_path):
    """Each case is warm-started from the same predecessor however the sweep was interrupted:
    the results are bit-identical to one run through (warm starts change the last bits: the
    iteration counts differ from cold starts by a factor of two)."""
    n = 16
    lifts = ", ".join(str(160.0 + 2 * i) for i in range(n))
    f = tmp_path / "warm.toml"
    f.write_text(f'preset = "sdab"\n[sweep]\ngrid = {{ "constraints.min_lift_mg" = [{lifts}] }}\n')

    def cmd(out: Path, workers: int) -> list[str]:
        return _cli("sweep", str(f), "--out", str(out), "--workers", str(workers), "--no-progress")

    clean = tmp_path / "clean.parquet"
    assert subprocess.run(cmd(clean, 1), capture_output=True, timeout=600).returncode == 0
    out = tmp_path / "r.parquet"
    for rows in (3, 6, 10):  # SIGKILL inside the first, second and third chain of four cases
        _kill_after(cmd(out, 1), out, rows)
    partial = len(read_results(out))
    assert 10 <= partial < n
    done = subprocess.run(cmd(out, 2), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr  # two workers now: the chains stay those of the first
    a = read_results(clean).set_index("case_id").sort_index()
    b = read_results(out).set_index("case_id").sort_index()
    cols = ["objective", "iterations"] + [c for c in a.columns if c.startswith("param.")]
    assert len(b) == n and list(a.index) == list(b.index)
    pd.testing.assert_frame_equal(a[cols], b[cols], check_exact=True)
    assert (a["iterations"] < 10).sum() >= n // 2  # most cases were warm-started
