"""Faults of local sweep workers: a stopped (SIGSTOP) or hung worker is found by its silent
heartbeat, killed and its case run again on a new worker (recorded ``hung`` when it hangs twice);
workers die with their parent (SIGKILL of the sweep), a stopped one too."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import HANG_GUARD_S

from templatedesign.sweep import database_path, read_results
from templatedesign.sweep.executors import HANG_TIMEOUT_ENV, HUNG, LocalExecutor

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc, sends signals")

#: A short hang timeout for these tests [s] (the default is a minute at least).
TIMEOUT_S = "5"


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "templatedesign.cli", *args]


def _env() -> dict[str, str]:
    return {**os.environ, HANG_TIMEOUT_ENV: TIMEOUT_S}


def _sweep_file(tmp_path: Path, n: int, extra: str = "", chunk: int = 2) -> Path:
    ks = ", ".join(f"{1.0 + 0.02 * i:.2f}" for i in range(n))
    f = tmp_path / "s.toml"
    f.write_text(
        f'preset = "resonator"\n{extra}[sweep]\ngrid = {{ "model.k" = [{ks}] }}\nchunk = {chunk}\n'
    )
    return f


def _children(pid: int) -> list[int]:
    """The worker processes (multiprocessing's spawn) among the children of ``pid``."""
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


def _gone(pid: int) -> bool:
    """The process has ended (it no longer exists, or only as a zombie not yet reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ("Z", "X")


def _wait_rows(out: Path, k: int, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + HANG_GUARD_S
    while time.monotonic() < deadline and proc.poll() is None:
        if database_path(out).exists() and len(read_results(out)) >= k:
            return
        time.sleep(0.1)
    raise AssertionError(f"the sweep did not record {k} rows (exit {proc.poll()})")


def test_the_hang_timeout_is_a_setting_with_a_generous_default(monkeypatch):
    monkeypatch.delenv(HANG_TIMEOUT_ENV, raising=False)
    ex = LocalExecutor(2)
    assert ex.hang_timeout() >= 60.0
    ex._longest = 100.0  # several times the longest case so far
    assert ex.hang_timeout() >= 300.0
    monkeypatch.setenv(HANG_TIMEOUT_ENV, "2.5")
    assert LocalExecutor(2).hang_timeout_s == 2.5
    assert LocalExecutor(2, hang_timeout_s=7).hang_timeout_s == 7.0
    from templatedesign.errors import ConfigError

    monkeypatch.setenv(HANG_TIMEOUT_ENV, "soon")
    with pytest.raises(ConfigError, match=HANG_TIMEOUT_ENV):
        LocalExecutor(2)


@pytest.mark.slow
def test_a_stopped_worker_is_killed_and_its_case_run_on_a_new_worker(tmp_path):
    n = 40
    f = _sweep_file(tmp_path, n)
    out = tmp_path / "r.parquet"
    log = tmp_path / "err.txt"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress", "--json")
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, env=_env())
    try:
        _wait_rows(out, 3, proc)
        workers = _children(proc.pid)
        assert workers, "no worker processes found"
        victim = workers[0]
        os.kill(victim, signal.SIGSTOP)  # silent from now on: every thread is stopped
        stdout, _ = proc.communicate(timeout=HANG_GUARD_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert proc.returncode == 0, text
    assert f"process {victim}) sent no heartbeat" in text and "killed" in text
    assert "Traceback" not in text
    assert _gone(victim)  # the stopped worker was killed, not left behind
    doc = json.loads(stdout)
    assert doc["infrastructure_errors"] == 0
    df = read_results(out)
    assert len(df) == n and df["case_id"].is_unique  # every case recorded once
    assert df["ok"].all() and HUNG not in set(df["status"])  # the stopped case ran again


FACTORY = """
import multiprocessing, os, signal, time

from templatedesign.models.resonator import resonator


def model(hang=0.0, slow=0.0, **kw):
    if hang and multiprocessing.parent_process() is not None:  # in a sweep worker only
        time.sleep(2.0)  # a heartbeat names this case first
        os.kill(os.getpid(), signal.SIGSTOP)
    if slow and multiprocessing.parent_process() is not None:
        time.sleep(slow)  # a slow case: its worker's heartbeat goes on
    return resonator(**kw)
"""


@pytest.mark.slow
def test_a_case_slower_than_the_timeout_is_not_taken_for_a_hang(tmp_path):
    (tmp_path / "hanging.py").write_text(FACTORY)
    f = tmp_path / "s.toml"
    slow = 3 * float(TIMEOUT_S)
    f.write_text(
        'model_factory = "hanging.py:model"\n[sweep]\n'
        f'grid = {{ "model.slow" = [0.0, {slow}], "model.k" = [1.0, 1.1] }}\n'
        "chunk = 1\nwarm = false\n"
    )
    out = tmp_path / "r.parquet"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress", "--json")
    res = subprocess.run(
        cmd, capture_output=True, text=True, timeout=HANG_GUARD_S, env=_env(), cwd=tmp_path
    )
    assert res.returncode == 0, res.stderr
    assert "no heartbeat" not in res.stderr
    doc = json.loads(res.stdout)
    assert doc["requeued"] == 0 and doc["infrastructure_errors"] == 0
    df = read_results(out)
    assert len(df) == 4 and df["ok"].all()


@pytest.mark.slow
def test_a_case_that_hangs_twice_is_recorded_hung_and_the_sweep_goes_on(tmp_path):
    (tmp_path / "hanging.py").write_text(FACTORY)
    f = tmp_path / "s.toml"
    f.write_text(
        'model_factory = "hanging.py:model"\n[sweep]\n'
        'grid = { "model.hang" = [0.0, 1.0], "model.k" = [1.0, 1.1] }\n'
        "chunk = 1\nwarm = false\n"
    )
    out = tmp_path / "r.parquet"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress", "--json")
    res = subprocess.run(
        cmd, capture_output=True, text=True, timeout=HANG_GUARD_S, env=_env(), cwd=tmp_path
    )
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    doc = json.loads(res.stdout)
    df = read_results(out)
    assert len(df) == 4 and df["case_id"].is_unique, df[["status", "message"]]
    hung = df[df["input.model.hang"] == 1.0]
    assert len(hung) == 2 and set(hung["status"]) == {HUNG}, hung[["status", "message"]]
    assert hung["message"].str.contains("no heartbeat").all()
    assert hung["message"].str.contains("2 runs").all()
    rest = df[df["input.model.hang"] == 0.0]
    assert len(rest) == 2 and rest["ok"].all()  # the sweep went on
    assert doc["infrastructure_errors"] == 0
    assert res.stderr.count("recorded as 'hung'") == 2


@pytest.mark.slow
def test_workers_die_with_their_parent_a_stopped_one_too(tmp_path):
    f = _sweep_file(tmp_path, 60)
    out = tmp_path / "r.parquet"
    cmd = _cli("sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress", "--json")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_rows(out, 2, proc)
        workers = _children(proc.pid)
        assert len(workers) == 2, workers
        # a stopped worker cannot run its thread that watches the parent: only the kernel's
        # parent-death signal (PR_SET_PDEATHSIG) ends it
        os.kill(workers[0], signal.SIGSTOP)
    finally:
        proc.kill()  # SIGKILL: the parent has no chance to stop its workers
        proc.wait()
    deadline = time.monotonic() + HANG_GUARD_S  # a guard against a hang, not a speed limit
    while time.monotonic() < deadline and not all(_gone(w) for w in workers):
        time.sleep(0.2)
    survivors = [w for w in workers if not _gone(w)]
    for w in survivors:  # leave nothing behind, then fail
        os.kill(w, signal.SIGKILL)
    assert not survivors
