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


def _wait_rows(out: Path, k: int, proc: subprocess.Popen, timeout: float = 180) -> int:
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
        timeout=600,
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
    stdout, _ = proc.communicate(timeout=600)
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
    proc.wait(timeout=300)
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
            timeout=120,
        )
        assert proc.poll() is None  # the first sweep is still running
        assert second.returncode == 2, second.stderr
        assert "another sweep is writing these results" in second.stderr
        assert "Traceback" not in second.stderr and second.stdout == ""
        again = subprocess.run(cmd_a, capture_output=True, text=True, timeout=120)
        assert again.returncode == 2 and "already running" in again.stderr
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    rows = len(read_results(out))
    assert rows >= 1  # nothing the first sweep committed was lost
