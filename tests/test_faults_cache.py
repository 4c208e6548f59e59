"""Faults injected into the on-disk cache: truncated, garbage, foreign and unwritable entries.

Each load runs in a fresh subprocess: a truncated shared library handed to the dynamic loader kills
the process (SIGBUS), which a test in this process could not survive.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import HANG_GUARD_S

from templatedesign.lumped import cache

needs_cc = pytest.mark.skipif(cache.c_compiler() is None, reason="no C compiler")

_SCRIPT = """
import casadi as ca
from templatedesign.lumped.cache import compiled_external
x = ca.SX.sym("x")
out = compiled_external("fault", [ca.Function("poly", [x], [3 * x**2 + 1])])
print("compiled" if out is not None else "interpreted", float(out["poly"](2.0)) if out else 13.0)
"""


def _run(cache_path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(cache_path)}
    return subprocess.run(
        [sys.executable, "-c", _SCRIPT],
        capture_output=True,
        text=True,
        env=env,
        timeout=HANG_GUARD_S,
    )


def _lib(cache_path: Path) -> Path:
    (lib,) = (cache_path / "compiled").glob("fault-*.so")
    return lib


@pytest.fixture
def populated(tmp_path):
    first = _run(tmp_path)
    assert first.returncode == 0 and first.stdout.split() == ["compiled", "13.0"], first.stderr
    return tmp_path


def _assert_rebuilt(cache_path: Path) -> None:
    res = _run(cache_path)
    assert res.returncode == 0, (res.returncode, res.stderr)
    assert res.stdout.split() == ["compiled", "13.0"], res.stderr
    lib = _lib(cache_path)
    meta = json.loads(lib.with_suffix(".meta.json").read_text())
    assert meta["library"] == cache.file_record(lib)  # the record matches the new library


@needs_cc
@pytest.mark.parametrize(
    "damage",
    [
        "truncate",
        "empty-record",
        *(
            pytest.param(d, marks=pytest.mark.slow)
            for d in ("garbage", "foreign", "no-record", "bad-record", "record-for-another-file")
        ),
    ],
)
def test_damaged_library_is_rebuilt_and_the_run_succeeds(populated, damage):
    lib = _lib(populated)
    meta = lib.with_suffix(".meta.json")
    data = lib.read_bytes()
    if damage == "truncate":  # dlopen of this used to be SIGBUS
        lib.write_bytes(data[: len(data) // 3])
    elif damage == "garbage":
        lib.write_bytes(os.urandom(len(data)))
    elif damage == "foreign":  # a valid library of other functions under this name
        other = populated / "other"
        env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(other)}
        subprocess.run(
            [sys.executable, "-c", _SCRIPT.replace("3 * x**2", "5 * x**2")], env=env, check=True
        )
        lib.write_bytes(next((other / "compiled").glob("fault-*.so")).read_bytes())
    elif damage == "no-record":
        meta.unlink()
    elif damage == "bad-record":
        meta.write_bytes(b"\x00\xff not json")
    elif damage == "empty-record":
        meta.write_text('{"functions": []}')
    elif damage == "record-for-another-file":
        rec = json.loads(meta.read_text())
        rec["library"]["sha256"] = "0" * 64
        meta.write_text(json.dumps(rec))
    _assert_rebuilt(populated)


@needs_cc
def test_unwritable_cache_compiles_into_a_temporary_folder_with_a_notice(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    res = _run(blocker / "cache")  # cannot be created: under a file
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["compiled", "13.0"]
    assert "not writable" in res.stderr and "temporary folder" in res.stderr


def test_failing_compiler_says_so_once(tmp_path):
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(tmp_path), "TEMPLATEDESIGN_CC": "false"}
    script = _SCRIPT + "\nprint(compiled_external('fault', [ca.Function('p', [x], [x])]))\n"
    res = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=env,
        timeout=HANG_GUARD_S,
    )
    assert res.returncode == 0 and res.stdout.split()[:2] == ["interpreted", "13.0"]
    assert res.stderr.count("failed") == 2 and "interpreted functions" in res.stderr


@pytest.mark.parametrize(
    "damage", ["no-meta", "garbage-meta", "empty-functions", "truncated-function", "bad-hash"]
)
def test_damaged_derivation_entry_is_rebuilt_and_replaced(tmp_path, monkeypatch, damage):
    import casadi as ca

    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    fns = {"f": ca.Function("f", [x], [x**2]), "g": ca.Function("g", [x], [x + 1])}
    entry = tmp_path / "templatedesign-test"
    cache.store_functions(entry, fns, {"effort": ["a"]})
    loaded = cache.load_functions(entry)
    assert loaded is not None and float(loaded[0]["f"](3.0)) == 9.0
    meta = entry / "meta.json"
    if damage == "no-meta":
        meta.unlink()
    elif damage == "garbage-meta":
        meta.write_bytes(b"\x89PNG garbage")
    elif damage == "empty-functions":
        meta.write_text('{"functions": []}')
    elif damage == "truncated-function":
        f = entry / "f.casadi"
        f.write_bytes(f.read_bytes()[:20])
    elif damage == "bad-hash":
        rec = json.loads(meta.read_text())
        rec["files"]["g.casadi"]["sha256"] = "f" * 64
        meta.write_text(json.dumps(rec))
    assert cache.load_functions(entry) is None  # never trusted
    cache.store_functions(entry, fns, {"effort": ["a"]})  # what lumped_form does next
    again = cache.load_functions(entry)
    assert again is not None and float(again[0]["g"](3.0)) == 4.0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".tmp-", ".trash-"))]


def test_lumped_form_heals_a_damaged_entry(tmp_path, monkeypatch):
    from templatedesign.lumped import form as lumped
    from templatedesign.models import resonator

    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path))
    model = resonator()
    lumped.clear_memory_cache()
    first = lumped.lumped_form(model)
    (entry,) = tmp_path.glob("templatedesign-*")
    (entry / "meta.json").write_text('{"functions": []}')
    lumped.clear_memory_cache()
    second = lumped.lumped_form(model)  # derived again and the entry replaced
    assert second.f_names == first.f_names
    assert cache.load_functions(entry) is not None
    lumped.clear_memory_cache()


@needs_cc
@pytest.mark.slow
def test_optimize_succeeds_after_its_compiled_library_is_truncated(tmp_path):
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(tmp_path), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "templatedesign.cli", "optimize", "--preset", "resonator",
           "--json", "--no-plots"]  # fmt: skip
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=HANG_GUARD_S)
    assert first.returncode == 0, first.stderr
    libs = sorted((tmp_path / "compiled").glob("*.so"))
    assert libs
    for lib in libs:  # every compiled library cut to a third (dlopen of these was SIGBUS)
        lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 3])
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=HANG_GUARD_S)
    assert again.returncode == 0, (again.returncode, again.stderr[-2000:])
    a, b = json.loads(first.stdout), json.loads(again.stdout)
    assert a["params"] == pytest.approx(b["params"], rel=1e-9)
    for lib in libs:  # rebuilt and recorded
        rec = json.loads(lib.with_suffix(".meta.json").read_text())["library"]
        assert rec == cache.file_record(lib)


_FAILING_CC = """#!/bin/sh
# a compiler that counts its invocations and always fails
echo call >> "{count}"
echo "cc1: out of memory" >&2
exit 1
"""


def _optimize_resonator(cache_path: Path, cc: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(cache_path), "TEMPLATEDESIGN_CC": str(cc)}
    env.pop("TEMPLATEDESIGN_COMPILE", None)
    return subprocess.run(
        [sys.executable, "-m", "templatedesign.cli", "optimize", "--preset", "resonator",
         "--json", "--no-plots"],
        capture_output=True, text=True, env=env, timeout=HANG_GUARD_S,
    )  # fmt: skip


def test_a_failed_compile_is_recorded_and_not_retried_in_the_next_run(tmp_path):
    count = tmp_path / "calls.txt"
    cc = tmp_path / "failing-cc"
    cc.write_text(_FAILING_CC.format(count=count))
    cc.chmod(0o755)
    cache_path = tmp_path / "cache"
    first = _optimize_resonator(cache_path, cc)
    assert first.returncode == 0, first.stderr
    calls = len(count.read_text().splitlines())
    assert calls >= 1  # the design problem's derivatives and the simulator's step
    records = sorted((cache_path / "compiled").glob("*.compile-error.json"))
    assert len(records) == calls and not list((cache_path / "compiled").glob("*.so"))
    rec = json.loads(records[0].read_text())
    assert rec["compiler"] == str(cc) and "out of memory" in rec["reason"]
    assert "failed (CalledProcessError: cc1: out of memory)" in first.stderr
    assert "TEMPLATEDESIGN_COMPILE=0" in first.stderr
    assert "TEMPLATEDESIGN_COMPILE_TIMEOUT" in first.stderr

    second = _optimize_resonator(cache_path, cc)
    assert second.returncode == 0, second.stderr
    assert len(count.read_text().splitlines()) == calls  # not invoked again for the same keys
    assert "failed in an earlier run" in second.stderr and str(records[0]) in second.stderr
    # the solve works interpreted, and gives the same design both times
    one, two = json.loads(first.stdout), json.loads(second.stdout)
    assert one["success"] and two["success"] and two["verification"]["ok"]
    assert one["params"] == two["params"]

    # deleting the records retries
    for r in records:
        r.unlink()
    third = _optimize_resonator(cache_path, cc)
    assert third.returncode == 0
    assert len(count.read_text().splitlines()) == 2 * calls


def test_compile_knobs_are_checked(monkeypatch):
    from templatedesign.errors import ConfigError

    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE_TIMEOUT", "soon")
    with pytest.raises(ConfigError, match="TEMPLATEDESIGN_COMPILE_TIMEOUT"):
        cache.compile_settings()
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE_TIMEOUT", "30")
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE_OPT", "fast")
    with pytest.raises(ConfigError, match="TEMPLATEDESIGN_COMPILE_OPT"):
        cache.compile_settings()
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE_OPT", "1")
    s = cache.compile_settings()
    assert s.timeout_s == 30.0 and s.flags(10**7)[0] == "-O1" and s.flags(10)[0] == "-O1"
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE_OPT", "auto")
    s = cache.compile_settings()
    assert s.flags(cache.LARGE_SOURCE_BYTES + 1) == cache.LARGE_FLAGS
    assert s.flags(cache.LARGE_SOURCE_BYTES) == cache.COMPILE_FLAGS


def test_a_compile_timeout_is_recorded_and_retried_only_with_a_longer_limit(tmp_path, monkeypatch):
    import casadi as ca

    count = tmp_path / "calls.txt"
    cc = tmp_path / "slow-cc"
    cc.write_text(f'#!/bin/sh\necho call >> "{count}"\nsleep 20\nexit 1\n')
    cc.chmod(0o755)
    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("TEMPLATEDESIGN_CC", str(cc))
    monkeypatch.delenv("TEMPLATEDESIGN_COMPILE", raising=False)
    x = ca.SX.sym("x")
    f = ca.Function("slow", [x], [x**3])

    def attempt(timeout: str) -> int:
        monkeypatch.setenv("TEMPLATEDESIGN_COMPILE_TIMEOUT", timeout)
        monkeypatch.setattr(cache, "_compile_failed", set())  # as a new process starts
        monkeypatch.setattr(cache, "_noticed", set())
        assert cache.compiled_external("slow", [f]) is None
        return len(count.read_text().splitlines()) if count.exists() else 0

    assert attempt("0.5") == 1
    (record,) = (tmp_path / "cache" / "compiled").glob("slow-*.compile-error.json")
    meta = json.loads(record.read_text())
    assert meta["timed_out"] is True and meta["timeout_s"] == 0.5
    assert attempt("0.5") == 1  # the same limit: not tried again
    assert attempt("0.25") == 1
    assert attempt("1") == 2  # a longer limit: tried once more


_TWO = """
import casadi as ca
from templatedesign.lumped.cache import compiled_external
x = ca.SX.sym("x")
a = compiled_external("fault", [ca.Function("poly", [x], [3 * x**2 + 1])])
b = compiled_external("fault", [ca.Function("poly", [x], [5 * x + 2])])
print(float(a["poly"](2.0)), float(b["poly"](2.0)))
"""


def _run_two(cache_path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(cache_path)}
    return subprocess.run(
        [sys.executable, "-c", _TWO], capture_output=True, text=True, env=env, timeout=300
    )


@needs_cc
def test_two_entries_swapped_with_their_records_are_rebuilt(tmp_path):
    """A foreign but self-consistent entry (library and record of another function) is not
    loaded: each record names the entry it belongs to and the source it was made from."""
    first = _run_two(tmp_path)
    assert first.returncode == 0 and first.stdout.split() == ["13.0", "12.0"], first.stderr
    one, two = sorted((tmp_path / "compiled").glob("fault-*.so"))
    for suffix in (".so", ".meta.json"):  # swap both files of the two entries
        a, b = one.with_suffix(suffix), two.with_suffix(suffix)
        tmp = a.with_name("swap")
        a.rename(tmp)
        b.rename(a)
        tmp.rename(b)
    again = _run_two(tmp_path)
    assert again.returncode == 0 and again.stdout.split() == ["13.0", "12.0"], again.stderr
    for lib in (one, two):
        meta = json.loads(lib.with_suffix(".meta.json").read_text())
        assert meta["tag"] == lib.stem and meta["library"] == cache.file_record(lib)


@needs_cc
@pytest.mark.parametrize("how", ["other-owner", "mode-0777", "group-writable"])
def test_a_cache_folder_others_can_write_is_refused_for_a_private_one(tmp_path, how):
    shared = tmp_path / "shared"
    shared.mkdir()
    if how == "other-owner":
        if os.getuid() != 0:
            pytest.skip("needs root to give the folder to another user")
        os.chown(shared, 12345, 12345)
        os.chmod(shared, 0o777)
    else:
        os.chmod(shared, 0o777 if how == "mode-0777" else 0o775)
    res = _run(shared)
    assert res.returncode == 0 and res.stdout.split() == ["compiled", "13.0"], res.stderr
    assert f"not using the cache folder {shared}" in res.stderr
    assert "private temporary cache" in res.stderr
    assert list(shared.iterdir()) == []  # nothing written to, or read from, the shared folder


@needs_cc
def test_a_cached_library_owned_by_another_user_is_rebuilt_not_loaded(populated):
    if os.getuid() != 0:
        pytest.skip("needs root to give the file to another user")
    lib = _lib(populated)
    os.chown(lib, 12345, 12345)
    _assert_rebuilt(populated)
    assert lib.stat().st_uid == os.getuid()  # replaced by this user's library


def test_cache_entries_made_here_are_private(tmp_path, monkeypatch):
    import stat

    import casadi as ca

    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path / "new"))
    monkeypatch.setattr(cache, "_checked", {})
    folder = cache.cache_dir()
    assert folder == tmp_path / "new" and cache.untrusted(folder) is None
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    x = ca.SX.sym("x")
    entry = folder / "templatedesign-test"
    cache.store_functions(entry, {"f": ca.Function("f", [x], [x**2])}, {}, key="k")
    assert cache.untrusted(entry) is None and cache.load_functions(entry, "k") is not None
    os.chmod(entry / "meta.json", 0o666)  # anyone may rewrite the record now
    assert cache.load_functions(entry, "k") is None
