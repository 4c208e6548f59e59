"""The on-disk cache: derived model functions and compiled shared libraries, checked before use.

Two kinds of entries live under :func:`cache_dir` (``$TEMPLATEDESIGN_CACHE``, default
``~/.cache/templatedesign``):

* ``templatedesign-KEY/`` — a model's derived CasADi functions (``NAME.casadi``) and ``meta.json``
  (the function names, the lumped vectors' printed factors, and the size and SHA-256 of every
  file);
* ``compiled/TAG.so`` with ``compiled/TAG.meta.json`` — a shared library made from generated C code
  and the record of its size and SHA-256.

Every record is validated against its schema and every file against its recorded size and hash
*before* it is used: a truncated library is never handed to the dynamic loader (that would kill
the process with SIGBUS). Anything damaged, truncated, foreign or unreadable is rebuilt and
replaced; when the cache folder is not writable, libraries are compiled into a temporary folder
for this process and a notice says so. A library that cannot be compiled at all leaves the caller
with the interpreted functions, with a notice on stderr (once per process).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca

__all__ = [
    "cache_dir",
    "c_compiler",
    "compiled_external",
    "load_functions",
    "store_functions",
    "file_record",
    "COMPILE_FLAGS",
]

COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")
_SCHEMA = 2
_externals: dict[str, dict[str, ca.Function]] = {}
_compile_failed: set[str] = set()
_noticed: set[str] = set()
_scratch: list[Path] = []


def cache_dir() -> Path:
    """Directory of the on-disk cache."""
    env = os.environ.get("TEMPLATEDESIGN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "templatedesign"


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
        return file_record(path)["sha256"] == record.get("sha256")
    except OSError:
        return False


def _read_meta(path: Path, check: Callable[[dict[str, Any]], bool]) -> dict[str, Any] | None:
    """A JSON record that passes ``check`` (its schema), else ``None``."""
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
    path.parent.mkdir(parents=True, exist_ok=True)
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


def _lib_ok(lib: Path, names: list[str]) -> bool:
    meta = _read_meta(lib.with_suffix(".meta.json"), _lib_schema)
    return meta is not None and meta["functions"] == names and _matches(lib, meta["library"])


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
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


def compiled_external(
    name: str,
    functions: list[ca.Function],
    *,
    key: str | None = None,
    source: str | None = None,
    flags: tuple[str, ...] = COMPILE_FLAGS,
    timeout_s: float = 300.0,
) -> dict[str, ca.Function] | None:
    """Compile ``functions`` to one shared library (cached on disk, checked) and load them.

    Parameters
    ----------
    name : str
        Prefix of the library's file name.
    functions : list of casadi.Function
        Functions to compile (their names become the loaded functions' names).
    key : str, optional
        Cache key; by default the hash of the generated C source (so any change of the functions
        makes a new library). Give one when generating the source is itself expensive.
    source : str, optional
        Ready C source of ``functions`` (else generated here).
    flags : tuple of str
        Compiler flags.
    timeout_s : float
        Longest compilation allowed [s].

    Returns
    -------
    dict or None
        Function name -> compiled function with the same inputs and outputs; ``None`` when no
        compiler is available (silently) or compilation failed (with a notice on stderr): the
        caller keeps the originals.
    """
    cc = c_compiler()
    if cc is None:
        return None
    if source is None and key is None:
        source = _c_source(functions)
    base = (source or "") if key is None else key
    key = hashlib.sha256("\n".join([base, " ".join(flags), ca.__version__, cc]).encode())
    tag = f"{name}-{key.hexdigest()[:20]}"
    if tag in _externals:
        return _externals[tag]
    if tag in _compile_failed:
        return None
    names = [f.name() for f in functions]
    folder = cache_dir() / "compiled"
    lib = folder / f"{tag}.so"
    if not _lib_ok(lib, names):  # missing, truncated, damaged, foreign or unrecorded: rebuild
        if not _writable(folder):
            _notice(
                f"ro:{folder}",
                f"the cache folder {folder} is not writable: compiling into a temporary folder "
                "for this run (set TEMPLATEDESIGN_CACHE to a writable folder to keep the result)",
            )
            lib = _scratch_dir() / f"{tag}.so"
        if not _lib_ok(lib, names):
            try:
                _compile(cc, source or _c_source(functions), lib, flags, timeout_s, names)
            except Exception as exc:
                _compile_failed.add(tag)
                detail = getattr(exc, "stderr", b"") or b""
                _notice(
                    f"cc:{tag}",
                    f"compiling {lib.name} failed ({type(exc).__name__}"
                    f"{': ' + detail.decode(errors='replace')[:200] if detail else ''}); "
                    "using the interpreted functions (slower). Set TEMPLATEDESIGN_COMPILE=0 to "
                    "silence this.",
                )
                return None
    try:
        loaded = {n: ca.external(n, str(lib)) for n in names}
    except Exception as exc:  # a checked library that still does not load
        _compile_failed.add(tag)
        _notice(f"load:{tag}", f"cannot load {lib} ({exc}); using the interpreted functions")
        return None
    _externals[tag] = loaded
    return loaded


def _c_source(functions: list[ca.Function]) -> str:
    cg = ca.CodeGenerator("generated.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    return cg.dump()


def _compile(
    cc: str, source: str, lib: Path, flags: tuple[str, ...], timeout_s: float, names: list[str]
) -> None:
    """Compile to a temporary folder, record size and hash, then move both into place."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        src = Path(tmp) / "generated.c"
        src.write_text(source)
        out = Path(tmp) / lib.name
        subprocess.run(
            [cc, *flags, str(src), "-o", str(out), "-lm"],
            check=True,
            capture_output=True,
            timeout=timeout_s,
        )
        meta = {"schema": _SCHEMA, "library": file_record(out), "functions": names}
        meta_tmp = Path(tmp) / "meta.json"
        meta_tmp.write_text(json.dumps(meta), encoding="utf-8")
        # Library first, record second: a reader between the two sees a mismatch and rebuilds;
        # it never sees a record that vouches for a file that is not there yet.
        os.replace(out, lib)
        os.replace(meta_tmp, lib.with_suffix(".meta.json"))
    with contextlib.suppress(OSError):
        os.chmod(lib, 0o755)
