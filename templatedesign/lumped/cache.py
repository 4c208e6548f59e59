"""The on-disk cache: derived model functions and compiled shared libraries, checked before use.

Three kinds of entries live under :func:`cache_dir` (``$TEMPLATEDESIGN_CACHE``, default
``~/.cache/templatedesign``):

* ``templatedesign-KEY/`` — a model's derived CasADi functions (``NAME.casadi``) and ``meta.json``
  (the function names, the lumped vectors' printed factors, and the size and SHA-256 of every
  file);
* ``compiled/TAG.so`` with ``compiled/TAG.meta.json`` — a shared library made from the generated
  C code of one function, and the record of its size and SHA-256 (and of the flags and the time
  its compilation took).
* ``compiled/TAG.compile-error.json`` — the record of a compilation that failed or ran out of
  time: it is not tried again for the same code, compiler and flags (a notice names the record;
  delete it to retry). A timeout is retried once the time limit is raised above the recorded one.

Every record is validated against its schema and every file against its recorded size and hash
*before* it is used: a truncated library is never handed to the dynamic loader (that would kill
the process with SIGBUS). Anything damaged, truncated, foreign or unreadable is rebuilt and
replaced; when the cache folder is not writable, libraries are compiled into a temporary folder
for this process and a notice says so. A library that cannot be compiled at all leaves the caller
with the interpreted functions, with a notice on stderr (once per process). Each library's record
holds the tag it is filed under and the SHA-256 of the C source it was compiled from: a library
and record copied or swapped from another entry are rebuilt, never loaded.

The cache is only trusted when only its user can write it, as ssh does with its keys: a cache
folder owned by another user, or writable by group or others, is refused for a private temporary
cache of this process (with a notice on stderr), and a file or entry folder inside it that is
not owned by the user or writable by others is rebuilt and replaced, never read.

Compile knobs (environment variables, :func:`compile_settings`): ``TEMPLATEDESIGN_COMPILE=0``
never compiles, ``TEMPLATEDESIGN_CC`` names the compiler, ``TEMPLATEDESIGN_COMPILE_TIMEOUT`` is
the longest compilation of one library [s] (default 300), ``TEMPLATEDESIGN_COMPILE_JOBS`` the
number of compilers run at once (default 2), ``TEMPLATEDESIGN_COMPILE_OPT`` the optimisation
level (``auto``: ``-O2``, ``-O0`` for functions of more than 400 kB of C).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca

from ..errors import ConfigError
from .progress import stage
from .trust import untrusted

__all__ = [
    "cache_dir",
    "c_compiler",
    "compiled_external",
    "load_functions",
    "store_functions",
    "file_record",
    "file_tag",
    "untrusted",
    "compile_settings",
    "CompileSettings",
    "COMPILE_FLAGS",
    "LARGE_FLAGS",
    "LARGE_SOURCE_BYTES",
]

COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")
#: Flags for a function of more C than :data:`LARGE_SOURCE_BYTES`: gcc's optimising passes grow
#: faster than linearly with the size of one C function (benchmarks/first_build.py).
LARGE_FLAGS = ("-O0", "-fPIC", "-shared")
LARGE_SOURCE_BYTES = 400_000
DEFAULT_TIMEOUT_S = 300.0
_SCHEMA = 2
_externals: dict[str, dict[str, ca.Function]] = {}
_compile_failed: set[str] = set()
_noticed: set[str] = set()
_scratch: list[Path] = []
_private: list[Path] = []
_checked: dict[str, Path] = {}
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def file_tag(text: str) -> str:
    """``text`` made safe as part of a file name (runs of other characters become ``_``).

    Parameters
    ----------
    text : str
        E.g. a model name (``flapping_wing[sdab]`` -> ``flapping_wing_sdab_``).
    """
    return _UNSAFE.sub("_", text)


def cache_dir() -> Path:
    """Directory of the on-disk cache (``$TEMPLATEDESIGN_CACHE``, else
    ``~/.cache/templatedesign``), checked once per process.

    A folder that is not owned by this user, or that group or others may write, is not used: a
    private temporary folder of this process takes its place, and a notice on stderr says why
    (anyone who can write the cache could put code there that this process would load).
    """
    env = os.environ.get("TEMPLATEDESIGN_CACHE")
    want = Path(env) if env else Path.home() / ".cache" / "templatedesign"
    got = _checked.get(str(want))
    if got is not None:
        return got
    if not want.exists():
        try:
            want.mkdir(parents=True, mode=0o700)
        except OSError:  # cannot be created: the writers find out and say so
            return want
    why = untrusted(want)
    if why is None:
        _checked[str(want)] = want
        return want
    if not _private:
        _private.append(Path(tempfile.mkdtemp(prefix="templatedesign-cache-")))
    _notice(
        f"untrusted:{want}",
        f"not using the cache folder {want}: it is {why} (anyone who can write it could put "
        f"code there); using a private temporary cache {_private[0]} for this run. Use a folder "
        "of your own that only you can write (chmod go-w), or set TEMPLATEDESIGN_CACHE.",
    )
    _checked[str(want)] = _private[0]
    return _private[0]


def _notice(key: str, text: str) -> None:
    if key not in _noticed:
        _noticed.add(key)
        print(f"templatedesign: {text}", file=sys.stderr, flush=True)


def file_record(path: Path) -> dict[str, Any]:
    """``{"size": bytes, "sha256": hex}`` of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return {"size": size, "sha256": h.hexdigest()}


def _matches(path: Path, record: Any) -> bool:
    """``path`` exists and has the recorded size and hash (any error: no)."""
    try:
        if not isinstance(record, dict) or path.stat().st_size != record.get("size"):
            return False
        if untrusted(path) is not None:
            return False
        return file_record(path)["sha256"] == record.get("sha256")
    except OSError:
        return False


def _read_meta(path: Path, check: Callable[[dict[str, Any]], bool]) -> dict[str, Any] | None:
    """A JSON record that passes ``check`` (its schema), else ``None`` (also when the file may be
    written by others: :func:`untrusted`)."""
    if untrusted(path) is not None:
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    try:
        return (
            meta
            if isinstance(meta, dict) and meta.get("schema") == _SCHEMA and check(meta)
            else None
        )
    except Exception:
        return None


def _is_str_list(v: Any) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _functions_schema(meta: dict[str, Any]) -> bool:
    fns, names, files = meta.get("functions"), meta.get("f_names"), meta.get("files")
    return (
        _is_str_list(fns)
        and bool(fns)
        and isinstance(names, dict)
        and all(isinstance(k, str) and _is_str_list(v) for k, v in names.items())
        and isinstance(files, dict)
        and set(files) == {f"{n}.casadi" for n in fns}
        and all(isinstance(r, dict) and isinstance(r.get("size"), int) for r in files.values())
    )


def _replace_dir(tmp: Path, path: Path) -> None:
    """Move the folder ``tmp`` to ``path``, replacing a (damaged) folder already there."""
    try:
        tmp.rename(path)
        return
    except OSError:
        pass
    trash = Path(tempfile.mkdtemp(dir=path.parent, prefix=".trash-"))
    try:
        path.rename(trash / "old")
    except OSError:  # another process replaced it meanwhile: keep theirs
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        try:
            tmp.rename(path)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    shutil.rmtree(trash, ignore_errors=True)


def load_functions(
    path: Path, key: str | None = None
) -> tuple[dict[str, ca.Function], dict[str, list[str]]] | None:
    """The functions stored in the cache folder ``path``, or ``None`` (missing, damaged, or
    recorded under another ``key``: a folder copied or swapped from another model's entry)."""
    if untrusted(path) is not None:
        return None
    meta = _read_meta(path / "meta.json", _functions_schema)
    if meta is None or (key is not None and meta.get("key") != key):
        return None
    files = meta["files"]
    if not all(_matches(path / name, rec) for name, rec in files.items()):
        return None
    try:
        fns = {name: ca.Function.load(str(path / f"{name}.casadi")) for name in meta["functions"]}
    except Exception:
        return None
    return fns, meta["f_names"]


def store_functions(
    path: Path,
    fns: dict[str, ca.Function],
    f_names: dict[str, list[str]],
    key: str | None = None,
) -> None:
    """Store functions in the cache folder ``path`` atomically (replacing a damaged entry); the
    record holds ``key`` (the model's content hash), which :func:`load_functions` checks."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=".tmp-"))
    try:
        for name, fn in fns.items():
            fn.save(str(tmp / f"{name}.casadi"))
        files = {f"{n}.casadi": file_record(tmp / f"{n}.casadi") for n in fns}
        meta = {
            "schema": _SCHEMA,
            "key": key,
            "functions": list(fns),
            "f_names": f_names,
            "files": files,
        }
        (tmp / "meta.json").write_text(json.dumps(meta), encoding="utf-8")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _replace_dir(tmp, path)


# ------------------------------------------------------------------ compiled libraries


def c_compiler() -> str | None:
    """Path of the C compiler used for generated code (``$TEMPLATEDESIGN_CC``, else gcc or cc);
    ``None`` when there is none or compilation is disabled with ``TEMPLATEDESIGN_COMPILE=0``."""
    if os.environ.get("TEMPLATEDESIGN_COMPILE", "1").strip().lower() in ("0", "no", "false", "off"):
        return None
    want = os.environ.get("TEMPLATEDESIGN_CC")
    if want:
        return shutil.which(want)
    return shutil.which("gcc") or shutil.which("cc")


def _lib_schema(meta: dict[str, Any]) -> bool:
    return (
        isinstance(meta.get("library"), dict)
        and isinstance(meta["library"].get("size"), int)
        and isinstance(meta["library"].get("sha256"), str)
        and _is_str_list(meta.get("functions"))
    )


def _lib_ok(lib: Path, names: list[str], source: str) -> bool:
    """The library ``lib`` and its record are whole, filed under their own tag and made from
    ``source`` (else missing, damaged, or another entry's: rebuild)."""
    meta = _read_meta(lib.with_suffix(".meta.json"), _lib_schema)
    return (
        meta is not None
        and meta["functions"] == names
        and meta.get("tag") == lib.stem
        and meta.get("source_sha256") == _sha256(source)
        and _matches(lib, meta["library"])
    )


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-check-")
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def _scratch_dir() -> Path:
    if not _scratch:
        _scratch.append(Path(tempfile.mkdtemp(prefix="templatedesign-compiled-")))
    return _scratch[0]


@dataclass(frozen=True)
class CompileSettings:
    """How generated C code is compiled.

    Attributes
    ----------
    timeout_s : float
        Longest compilation of one library [s] (``TEMPLATEDESIGN_COMPILE_TIMEOUT``).
    jobs : int
        Libraries compiled at the same time (``TEMPLATEDESIGN_COMPILE_JOBS``, default 2 or the
        number of processors if smaller).
    opt : str
        ``auto`` (``-O2``, and ``-O0`` for a function of more than :data:`LARGE_SOURCE_BYTES` of
        C, which ``-O2`` would take minutes over) or a level ``0``-``3`` for every library
        (``TEMPLATEDESIGN_COMPILE_OPT``).
    """

    timeout_s: float = DEFAULT_TIMEOUT_S
    jobs: int = 2
    opt: str = "auto"

    def flags(self, source_bytes: int) -> tuple[str, ...]:
        """Compiler flags for a library of ``source_bytes`` of C."""
        if self.opt != "auto":
            return (f"-O{self.opt}", *COMPILE_FLAGS[1:])
        return LARGE_FLAGS if source_bytes > LARGE_SOURCE_BYTES else COMPILE_FLAGS


def compile_settings() -> CompileSettings:
    """The compile knobs as the environment sets them (see :class:`CompileSettings`).

    Raises
    ------
    ConfigError
        When a knob has a value that is not understood.
    """
    timeout = _env_number("TEMPLATEDESIGN_COMPILE_TIMEOUT", DEFAULT_TIMEOUT_S)
    jobs = int(_env_number("TEMPLATEDESIGN_COMPILE_JOBS", min(2, os.cpu_count() or 1)))
    opt = os.environ.get("TEMPLATEDESIGN_COMPILE_OPT", "auto").strip().lower() or "auto"
    if opt not in ("auto", "0", "1", "2", "3"):
        raise ConfigError(
            f"TEMPLATEDESIGN_COMPILE_OPT={opt!r} is not an optimisation level",
            where="environment variable TEMPLATEDESIGN_COMPILE_OPT",
            fix="use auto (the default), 0, 1, 2 or 3",
        )
    return CompileSettings(timeout_s=timeout, jobs=max(1, jobs), opt=opt)


def _env_number(name: str, default: float) -> float:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0 or math.isinf(value):
        raise ConfigError(
            f"{name}={text!r} is not a positive number",
            where=f"environment variable {name}",
            fix=f"give a positive number or unset it (default {default:g})",
        )
    return value


def compiled_external(
    name: str,
    functions: list[ca.Function],
    *,
    key: str | None = None,
    flags: tuple[str, ...] | None = None,
    timeout_s: float | None = None,
) -> dict[str, ca.Function] | None:
    """Compile ``functions`` to shared libraries (cached on disk, checked) and load them.

    Every function gets its own library, made from its own C file; libraries not in the cache
    are compiled in parallel (:class:`CompileSettings`). A compilation that fails (or exceeds
    the time limit) is recorded in the cache next to where its library would be, and is not
    tried again for the same code, compiler and flags: later runs use the interpreted function
    at once, with a notice naming the record (delete it to try again).

    Parameters
    ----------
    name : str
        Prefix of the libraries' file names (made safe with :func:`file_tag`).
    functions : list of casadi.Function
        Functions to compile (their names become the loaded functions' names).
    key : str, optional
        Cache key; by default the hash of each function's generated C source (so any change of
        the function makes a new library).
    flags : tuple of str, optional
        Compiler flags for every library (default: by size, :meth:`CompileSettings.flags`).
    timeout_s : float, optional
        Longest compilation of one library [s] (default ``TEMPLATEDESIGN_COMPILE_TIMEOUT``).

    Returns
    -------
    dict or None
        Function name -> the compiled function (or, where its compilation failed, the original);
        ``None`` when no compiler is available (silently) or no function compiled (with a notice
        on stderr): the caller keeps the originals.
    """
    cc = c_compiler()
    if cc is None:
        return None
    label = name
    name = file_tag(name)
    settings = compile_settings()
    if timeout_s is not None:
        settings = CompileSettings(timeout_s=timeout_s, jobs=settings.jobs, opt=settings.opt)
    folder = cache_dir() / "compiled"
    why = untrusted(folder)
    if why is not None:
        _notice(
            f"untrusted:{folder}",
            f"not using {folder}: it is {why}; compiling into a private temporary folder for "
            "this run (chmod go-w it, or remove it: it is made again)",
        )
        folder = _scratch_dir()
    jobs: list[_Job] = []
    for f in functions:
        source = _c_source([f])
        fl = flags if flags is not None else settings.flags(len(source))
        base = source if key is None else f"{key}\n{f.name()}"
        digest = hashlib.sha256("\n".join([base, " ".join(fl), ca.__version__, cc]).encode())
        jobs.append(_Job(f, f"{name}-{digest.hexdigest()[:20]}", source, fl))
    todo = [job for job in jobs if _needs_compiling(job, folder, settings)]
    if todo:
        if not _writable(folder):
            _notice(
                f"ro:{folder}",
                f"the cache folder {folder} is not writable: compiling into a temporary folder "
                "for this run (set TEMPLATEDESIGN_CACHE to a writable folder to keep the result)",
            )
            for job in todo:
                job.lib = _scratch_dir() / f"{job.tag}.so"
            todo = [job for job in todo if not _lib_ok(job.lib, [job.fn.name()], job.source)]
        what = f"{len(todo)} function{'s' if len(todo) > 1 else ''} of {label} to C"
        with (
            stage(f"compiling {what} (first run only, cached in {folder})"),
            ThreadPoolExecutor(max_workers=min(settings.jobs, max(1, len(todo)))) as pool,
        ):
            list(pool.map(lambda job: _compile_job(cc, job, settings.timeout_s), todo))
    out: dict[str, ca.Function] = {}
    compiled = 0
    for job in jobs:
        fn = _load(job)
        compiled += fn is not None
        out[job.fn.name()] = job.fn if fn is None else fn
    return out if compiled else None


@dataclass
class _Job:
    fn: ca.Function
    tag: str
    source: str
    flags: tuple[str, ...]
    lib: Path = Path()
    done: bool = False


def _failure_record(lib: Path) -> Path:
    return lib.with_suffix(".compile-error.json")


def _needs_compiling(job: _Job, folder: Path, settings: CompileSettings) -> bool:
    """Whether ``job`` must be compiled now (not loaded, not known to fail)."""
    job.lib = folder / f"{job.tag}.so"
    if job.tag in _externals or job.tag in _compile_failed:
        return False
    if _lib_ok(job.lib, [job.fn.name()], job.source):  # else missing, damaged, foreign: rebuild
        return False
    record = _failure_record(job.lib)
    meta = _read_meta(record, lambda m: isinstance(m.get("reason"), str))
    if meta is None:
        return True
    retry = meta.get("timed_out") is True and settings.timeout_s > float(
        meta.get("timeout_s", math.inf)
    )
    if retry:
        return True
    _compile_failed.add(job.tag)
    _notice(
        f"rec:{job.tag}",
        f"compiling {job.lib.name} ({job.fn.name()}) failed in an earlier run ({meta['reason']}); "
        f"using the interpreted functions (slower), not compiling it again. To retry, delete "
        f"{record}" + (" or raise TEMPLATEDESIGN_COMPILE_TIMEOUT [s]" if meta.get("timed_out")
                       else "") + "; TEMPLATEDESIGN_COMPILE=0 never compiles.",
    )  # fmt: skip
    return False


def _compile_job(cc: str, job: _Job, timeout_s: float) -> None:
    try:
        _compile(cc, job.source, job.lib, job.flags, timeout_s, [job.fn.name()])
    except Exception as exc:
        _compile_failed.add(job.tag)
        timed_out = isinstance(exc, subprocess.TimeoutExpired)
        detail = (getattr(exc, "stderr", b"") or b"").decode(errors="replace").strip()[:200]
        reason = (
            f"no result within {timeout_s:g} s"
            if timed_out
            else f"{type(exc).__name__}{': ' + detail if detail else ''}"
        )
        record = _failure_record(job.lib)
        meta = {
            "schema": _SCHEMA,
            "reason": reason,
            "timed_out": timed_out,
            "timeout_s": timeout_s,
            "compiler": cc,
            "flags": list(job.flags),
            "function": job.fn.name(),
            "source_bytes": len(job.source),
        }
        with contextlib.suppress(OSError):
            _write_atomic(record, json.dumps(meta))
        _notice(
            f"cc:{job.tag}",
            f"compiling {job.lib.name} ({job.fn.name()}, {len(job.source) / 1e3:.0f} kB of C, "
            f"{' '.join(job.flags[:1])}) failed ({reason}); using the interpreted functions "
            f"(slower). Not tried again for this code: the record is {record} (delete it to "
            "retry); TEMPLATEDESIGN_COMPILE_TIMEOUT sets the time limit [s], "
            "TEMPLATEDESIGN_COMPILE_OPT the optimisation level, TEMPLATEDESIGN_COMPILE=0 never "
            "compiles.",
        )


def _load(job: _Job) -> ca.Function | None:
    if job.tag in _externals:
        return _externals[job.tag]
    if job.tag in _compile_failed:
        return None
    try:
        fn = ca.external(job.fn.name(), str(job.lib))
    except Exception as exc:  # a checked library that still does not load
        _compile_failed.add(job.tag)
        _notice(f"load:{job.tag}", f"cannot load {job.lib} ({exc}); using the interpreted function")
        return None
    _externals[job.tag] = fn
    return fn


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _c_source(functions: list[ca.Function]) -> str:
    cg = ca.CodeGenerator("generated.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    return cg.dump()


def _compile(
    cc: str, source: str, lib: Path, flags: tuple[str, ...], timeout_s: float, names: list[str]
) -> None:
    """Compile to a temporary folder, record size and hash, then move both into place.

    The compiler runs in its own process group, so that on a timeout its subprocesses (``cc1``)
    are stopped with it.
    """
    lib.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        src = Path(tmp) / "generated.c"
        src.write_text(source)
        out = Path(tmp) / lib.name
        cmd = [cc, *flags, str(src), "-o", str(out), "-lm"]
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
        )
        try:
            stdout, stderr = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise
        if proc.returncode != 0:
            raise subprocess.CalledProcessError(proc.returncode, cmd, stdout, stderr)
        meta = {
            "schema": _SCHEMA,
            "tag": lib.stem,  # the entry this library belongs to, and what it was made from
            "source_sha256": _sha256(source),
            "library": file_record(out),
            "functions": names,
            "flags": list(flags),
            "source_bytes": len(source),
            "compile_s": time.perf_counter() - t0,
        }
        meta_tmp = Path(tmp) / "meta.json"
        meta_tmp.write_text(json.dumps(meta), encoding="utf-8")
        # Library first, record second: a reader between the two sees a mismatch and rebuilds;
        # it never sees a record that vouches for a file that is not there yet.
        os.replace(out, lib)
        os.replace(meta_tmp, lib.with_suffix(".meta.json"))
        with contextlib.suppress(OSError):
            _failure_record(lib).unlink()
    with contextlib.suppress(OSError):
        os.chmod(lib, 0o755)
