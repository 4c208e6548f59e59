"""Faults injected into sweeps: killed workers, signals with several workers, concurrent sweeps."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import HANG_GUARD_S

from templatedesign.sweep import INFRASTRUCTURE_ERROR, database_path, read_results

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc, sends signals")


def _sweep_file(
    tmp_path: Path, n: int, name: str = "s.toml", first: float = 160.0, step: float = 2.0
) -> Path:
    lifts = ", ".join(str(first + step * i) for i in range(n))
    f = tmp_path / name
    f.write_text(
        f'preset = "sdab"\n[sweep]\ngrid = {{ "constraints.min_lift_mg" = [{lifts}] }}\nchunk = 4\n'
    )
    return f


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "templatedesign.cli", *args]


def _workers(pid: int) -> list[int]:
    """The pool's worker processes among the children of ``pid``."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd:
            out.append(int(stat.parent.name))
    return sorted(out)


def _wait_rows(out: Path, k: int, proc: subprocess.Popen, timeout: float = HANG_GUARD_S) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if database_path(out).exists():
            n = len(read_results(out))
            if n >= k:
                return n
        time.sleep(0.05)
    raise AssertionError(f"the sweep did not record {k} rows (exit {proc.poll()})")


def _clean_run(tmp_path: Path, f: Path):
    out = tmp_path / "clean.parquet"
    done = subprocess.run(
        _cli("sweep", str(f), "--out", str(out), "--workers", "1", "--no-progress", "--json"),
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
    )
    assert done.returncode == 0, done.stderr
    return read_results(out)


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_is_replaced_and_every_case_is_solved(tmp_path):
    n = 24
    f = _sweep_file(tmp_path, n)
    out = tmp_path / "r.parquet"
    log = tmp_path / "err.txt"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress", "--json")
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True)
    _wait_rows(out, 3, proc)
    victims = _workers(proc.pid)
    assert victims, "no worker processes found"
    os.kill(victims[0], signal.SIGKILL)  # e.g. the OOM killer
    stdout, _ = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 0, log.read_text()
    doc = json.loads(stdout)
    assert doc["requeued"] >= 1 and doc["infrastructure_errors"] == 0
    df = read_results(out)
    assert len(df) == n and df["case_id"].is_unique
    assert INFRASTRUCTURE_ERROR not in set(df["status"]) and df["ok"].all()
    assert not df["message"].fillna("").str.contains("BrokenProcessPool").any()
    clean = _clean_run(tmp_path, f)
    np.testing.assert_allclose(
        df.sort_values("case_index")["objective"], clean["objective"], rtol=1e-8
    )


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_first_signal_with_two_workers_lets_running_cases_finish(tmp_path, sig):
    n = 40
    f = _sweep_file(tmp_path, n)
    out = tmp_path / "r.parquet"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress")
    log = tmp_path / "err.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    _wait_rows(out, 2, proc)
    before = len(read_results(out))
    if sig == signal.SIGINT:  # Ctrl-C: the whole process group, workers included
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    proc.wait(timeout=HANG_GUARD_S)
    text = log.read_text()
    assert proc.returncode == 130, text
    assert "stopping" in text and "Traceback" not in text
    df = read_results(out)
    # The cases in progress finished and were recorded (each worker had one running).
    assert before < len(df) < n
    assert df["ok"].all() and df["case_id"].is_unique
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))
    assert (out).exists() and len(read_results(out)) == len(df)


def test_two_different_sweeps_on_one_file_one_is_refused(tmp_path):
    a = _sweep_file(tmp_path, 400, "a.toml", step=0.1)
    b = _sweep_file(tmp_path, 2, "b.toml", first=171.0)
    out = tmp_path / "r.parquet"
    cmd_a = _cli("sweep", str(a), "--out", str(out), "--workers", "1", "--no-progress")
    proc = subprocess.Popen(cmd_a, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_rows(out, 1, proc)
        second = subprocess.run(
            _cli("sweep", str(b), "--out", str(out), "--workers", "1", "--no-progress", "--json"),
            capture_output=True,
            text=True,
            timeout=HANG_GUARD_S,
        )
        assert proc.poll() is None  # the first sweep is still running
        assert second.returncode == 2, second.stderr
        assert "another sweep is writing these results" in second.stderr
        assert "Traceback" not in second.stderr and second.stdout == ""
        # (the same sweep run twice is refused too: test_sweep.py, in one process)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    rows = len(read_results(out))
    assert rows >= 1  # nothing the first sweep committed was lost


def test_a_scheduler_without_workers_is_reported_and_wait_workers_gives_up(tmp_path):
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    f = _sweep_file(tmp_path, 2)
    with LocalCluster(n_workers=0, dashboard_address=":0") as cluster:
        t0 = time.monotonic()
        res = subprocess.run(
            _cli(
                "sweep", str(f), "--out", str(tmp_path / "r.parquet"), "--json",
                "--scheduler", cluster.scheduler_address, "--wait-workers", "3",
            ),
            capture_output=True,
            text=True,
            timeout=HANG_GUARD_S,
        )  # fmt: skip
        waited = time.monotonic() - t0
    assert res.returncode == 2, res.stderr
    assert "has no workers" in res.stderr  # said at once, not after the wait
    assert "no Dask worker joined" in res.stderr and "--wait-workers" in res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert waited >= 3  # it gave the workers the seconds asked for (a lower bound: load-proof)


@pytest.mark.slow
def test_the_sweep_goes_on_when_a_worker_joins_the_empty_scheduler(tmp_path, capfd):
    pytest.importorskip("distributed")
    import threading

    from distributed import LocalCluster

    from templatedesign.sweep import DaskExecutor, run_sweep

    with LocalCluster(n_workers=0, threads_per_worker=1, dashboard_address=":0") as cluster:
        DaskExecutor.notice_interval_s = 0.5
        threading.Timer(2.0, lambda: cluster.scale(1)).start()
        try:
            res = run_sweep(
                {"preset": "resonator"},
                grid={"model.k": [1.0, 1.2]},
                scheduler=cluster.scheduler_address,
            )
        finally:
            DaskExecutor.notice_interval_s = 30.0
    err = capfd.readouterr().err
    assert err.count("has no workers") >= 2  # repeated while waiting
    assert res.ran == 2 and res.table["ok"].all()


def _dask_process(*args: str, log: Path) -> subprocess.Popen:
    fh = open(log, "w")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen([sys.executable, "-m", *args], stdout=fh, stderr=subprocess.STDOUT)
    proc.log = fh
    return proc


@pytest.mark.slow
def test_a_lost_scheduler_records_infrastructure_errors_that_a_plain_rerun_solves(tmp_path):
    pytest.importorskip("distributed")
    import re

    sched = _dask_process(
        "distributed.cli.dask_scheduler", "--port", "0", "--dashboard-address", ":0",
        log=tmp_path / "scheduler.log",
    )  # fmt: skip
    procs = [sched]
    try:
        deadline = time.monotonic() + HANG_GUARD_S
        address = None
        while address is None and time.monotonic() < deadline:
            m = re.search(r"Scheduler at:\s+(tcp://\S+)", (tmp_path / "scheduler.log").read_text())
            address = m.group(1) if m else None
            time.sleep(0.2)
        assert address, (tmp_path / "scheduler.log").read_text()
        procs.append(
            _dask_process(
                "distributed.cli.dask_worker", address, "--nthreads", "1",
                log=tmp_path / "worker.log",
            )
        )  # fmt: skip
        n = 300  # long enough that the scheduler goes away mid-sweep on a fast machine too
        f = _sweep_file(tmp_path, n, step=0.05)
        out = tmp_path / "r.parquet"
        cmd = _cli("sweep", str(f), "--out", str(out), "--no-progress", "--json")
        sweep = subprocess.Popen(
            cmd + ["--scheduler", address], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        db = None
        deadline = time.monotonic() + HANG_GUARD_S
        while db is None and time.monotonic() < deadline and sweep.poll() is None:
            db = next(iter(tmp_path.glob(".*.db")), None)  # the store exists: cases are running
            time.sleep(0.2)
        time.sleep(2)
        assert sweep.poll() is None, "the sweep ended before the scheduler could be stopped"
        sched.kill()  # the scheduler's machine goes away
        stdout, stderr = sweep.communicate(timeout=HANG_GUARD_S)
        assert sweep.returncode == 1, stderr.decode()
        doc = json.loads(stdout)
        assert doc["infrastructure_errors"] >= 1
        assert set(doc["by_status"]) <= {INFRASTRUCTURE_ERROR, "Solve_Succeeded"}
    finally:
        for p in procs:
            p.kill()
            p.wait()
            p.log.close()
    rerun = subprocess.run(
        cmd + ["--workers", "1"], capture_output=True, text=True, timeout=HANG_GUARD_S
    )
    assert rerun.returncode == 0, rerun.stderr
    doc = json.loads(rerun.stdout)
    assert doc["by_status"] == {"Solve_Succeeded": n} and doc["infrastructure_errors"] == 0
