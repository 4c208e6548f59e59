"""The status line of slow first-run steps: on stderr only, a terminal's or on request."""

from __future__ import annotations

import io
import json
import os
import select
import subprocess
import sys

import pytest
from helpers import HANG_GUARD_S

from templatedesign.cli.status import status_mode
from templatedesign.lumped.cache import c_compiler
from templatedesign.lumped.progress import listening, stage


def test_listeners_see_the_innermost_stage_and_then_the_outer_one():
    seen = []
    with stage("unheard"):  # no listener: nothing to tell
        pass
    with listening(seen.append):
        with stage("deriving"):
            with stage("compiling"):
                pass
            seen.append("-")
        with stage("deriving"), stage("deriving"):  # the same text twice, nested
            pass
    assert seen == ["deriving", "compiling", "deriving", "-", None,
                    "deriving", "deriving", "deriving", None]  # fmt: skip
    with stage("after"):
        pass
    assert seen[-1] is None and "after" not in seen


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("tty", "env", "mode"),
    [(True, None, "live"), (False, None, "off"), (False, "1", "lines"), (True, "0", "off"),
     (False, "0", "off"), (True, "1", "live")],
)  # fmt: skip
def test_the_status_line_shows_on_a_terminal_or_on_request(monkeypatch, tty, env, mode):
    monkeypatch.setattr(sys, "stderr", _Terminal() if tty else io.StringIO())
    if env is None:
        monkeypatch.delenv("TEMPLATEDESIGN_PROGRESS", raising=False)
    else:
        monkeypatch.setenv("TEMPLATEDESIGN_PROGRESS", env)
    assert status_mode() == mode


def _optimize(env, *, stderr=subprocess.PIPE):
    cmd = [sys.executable, "-m", "templatedesign.cli", "optimize", "--preset", "resonator",
           "--json", "--no-plots"]  # fmt: skip
    return subprocess.run(
        cmd, stdout=subprocess.PIPE, stderr=stderr, text=True, env=env, timeout=HANG_GUARD_S
    )


def test_a_first_run_says_what_it_derives_and_compiles_and_a_second_says_nothing(tmp_path):
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(tmp_path), "TEMPLATEDESIGN_PROGRESS": "1"}
    first = _optimize(env)
    assert first.returncode == 0, first.stderr
    json.loads(first.stdout)  # stdout is the JSON document alone
    lines = [ln for ln in first.stderr.splitlines() if ln.startswith("templatedesign: [")]
    assert "loading templatedesign" in lines[0]
    assert any(f"deriving the lumped form of resonator (first run only, cached in {tmp_path})"
               in ln for ln in lines)  # fmt: skip
    if c_compiler() is not None:
        assert any("compiling" in ln and "first run only" in ln for ln in lines)
    again = _optimize(env)
    assert again.returncode == 0
    params = json.loads(again.stdout)["params"]
    assert params == pytest.approx(json.loads(first.stdout)["params"], rel=1e-9)
    assert "deriving" not in again.stderr and "compiling" not in again.stderr
    quiet = _optimize({**env, "TEMPLATEDESIGN_PROGRESS": ""})  # not a terminal: nothing
    assert "templatedesign: [" not in quiet.stderr and "loading" not in quiet.stderr


@pytest.mark.skipif(sys.platform != "linux", reason="a pseudo-terminal for stderr")
def test_on_a_terminal_the_line_is_drawn_on_stderr_and_cleared(tmp_path):
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(tmp_path)}
    env.pop("TEMPLATEDESIGN_PROGRESS", None)
    master, slave = os.openpty()
    try:
        proc = _optimize(env, stderr=slave)
        os.close(slave)
        slave = -1
        chunks = []
        while select.select([master], [], [], 0.5)[0]:
            try:
                data = os.read(master, 65536)
            except OSError:  # the terminal's other end is closed and drained
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave >= 0:
            os.close(slave)
        os.close(master)
    assert proc.returncode == 0
    json.loads(proc.stdout)
    shown = b"".join(chunks).decode("utf-8", "replace")
    assert "loading templatedesign" in shown and "deriving the lumped form of resonator" in shown
    assert "\x1b[2K" in shown  # each line is erased again (a transient status)
