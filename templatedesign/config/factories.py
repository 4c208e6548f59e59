"""Model factories of configs: a preset or ``model_factory`` (``module:function`` or
``file.py:function``) called with the config's model keys, its errors made config errors that name
the key, the file and the line of the user's code; relative factory paths resolved against the
folder of the file that gave them."""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError, UserInputError, shorten
from ..model.model import Model
from .schema import PRESETS, Config

__all__ = [
    "call_factory",
    "config_model",
    "factory_beside",
    "factory_beside_config",
    "load_factory",
    "user_frame",
]


def factory_beside_config(raw: dict[str, Any], config: Path) -> dict[str, Any]:
    """``raw`` with a relative ``model_factory`` file path made absolute against ``config``'s
    folder (module paths, absolute and ``~`` paths are kept)."""
    if "model_factory" in raw:
        raw["model_factory"] = factory_beside(raw["model_factory"], config.resolve().parent)
    return raw


def factory_beside(spec: Any, folder: str | Path) -> Any:
    """A ``model_factory`` value with a relative file path made absolute against ``folder``.

    ``"path/to/file.py:function"`` becomes ``"FOLDER/path/to/file.py:function"``; a module path
    (``"package.module:function"``), an absolute or ``~`` path and a value that is not such a
    string are returned as given (they are checked where the factory is loaded).

    Parameters
    ----------
    spec : object
        The ``model_factory`` value as written.
    folder : str or Path
        The folder of the file that gave it (a config or sweep file).

    Returns
    -------
    object
    """
    if isinstance(spec, str) and ":" in spec:
        target, name = spec.rsplit(":", 1)
        if target.endswith(".py") and not Path(target).expanduser().is_absolute():
            return f"{(Path(folder).resolve() / target).as_posix()}:{name}"
    return spec


def load_factory(spec: str, source: str):
    """The function named by ``model_factory`` (``module:function`` or ``file.py:function``)."""
    import importlib
    import importlib.util

    where = f"{source}: model_factory"
    fix = 'write "package.module:function" or "path/to/file.py:function"'
    if ":" not in spec:
        raise ConfigError(f"{spec!r} has no ':function' part", where=where, fix=fix)
    target, name = spec.rsplit(":", 1)
    try:
        if target.endswith(".py"):
            path = Path(target).expanduser().resolve()
            if not path.is_file():
                raise ConfigError(f"model file not found: {path}", where=where, fix=fix)
            mod_name = "templatedesign_user_" + hashlib.sha256(str(path).encode()).hexdigest()[:12]
            module = sys.modules.get(mod_name)
            if module is None:
                loader_spec = importlib.util.spec_from_file_location(mod_name, path)
                module = importlib.util.module_from_spec(loader_spec)
                sys.modules[mod_name] = module
                try:
                    loader_spec.loader.exec_module(module)
                except BaseException:
                    sys.modules.pop(mod_name, None)  # a failed import is not kept half-done
                    raise
        else:
            module = importlib.import_module(target)
    except ConfigError:
        raise
    except (Exception, SystemExit) as exc:  # a module that calls sys.exit() on import, too
        raise ConfigError(
            f"cannot import {target!r} ({type(exc).__name__}: {exc})", where=where, fix=fix
        ) from None
    fn = getattr(module, name, None)
    if not callable(fn):
        raise ConfigError(f"{target!r} has no function {name!r}", where=where, fix=fix)
    return fn


def user_frame(exc: BaseException) -> str:
    """`` (at FILE:LINE)`` of the innermost frame of ``exc`` outside the package (else "")."""
    import traceback

    package = str(Path(__file__).resolve().parents[1])
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if package not in f.filename]
    return f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""


def call_factory(cfg: Config, source: str, overrides: Mapping[str, float], factory):
    """The model ``factory`` (a function, or a ``model_factory`` name) returns for the config's
    model keys ``overrides`` (and its ``knots``, where the factory takes them); whatever goes
    wrong in a user's factory (a bad key or value, an exception, an exit, no model returned)
    becomes a :class:`ConfigError` naming the key, or the file and line of the user's code."""
    import inspect

    fn = factory if callable(factory) else load_factory(factory, source)
    kwargs = dict(overrides)
    try:
        if "knots" in inspect.signature(fn).parameters and "knots" not in kwargs:
            kwargs["knots"] = cfg.template.knots
    except (TypeError, ValueError):
        pass
    try:
        model = fn(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"bad model key: {exc}", where=f"{source}: model") from None
    except UserInputError as exc:
        where = exc.where if exc.where and exc.where.startswith("model") else "model"
        raise ConfigError(exc.what, where=f"{source}: {where}", fix=exc.fix) from None
    except ValueError as exc:  # e.g. a string where the factory takes a number
        bad = sorted(k for k, v in kwargs.items() if isinstance(v, str))
        raise ConfigError(
            f"bad model value: {exc}",
            where=f"{source}: model" + (f".{bad[0]}" if bad else ""),
            fix="give a number (string values only where the model takes a name, such as "
            "model.planform)",
        ) from None
    except Exception as exc:
        if callable(factory):  # a preset of the package: its own error, with its traceback
            raise
        at = user_frame(exc)
        raise ConfigError(
            f"the model factory raised {type(exc).__name__}: {shorten(exc, 300)}{at}",
            where=f"{source}: model_factory",
            fix=f"correct the model code; call {factory} in Python to see the whole traceback",
        ) from None
    except SystemExit as exc:  # model_factory = "sys:exit" would end the command with exit 0
        raise ConfigError(
            f"the model factory {getattr(factory, '__name__', factory)} tried to exit the "
            f"program (SystemExit({exc.code!r})) instead of returning a model",
            where=f"{source}: model_factory",
            fix="name a function that returns builder.build() of a ModelBuilder",
        ) from None
    if not isinstance(model, Model):
        raise ConfigError(
            f"{getattr(factory, '__name__', factory)} returned {type(model).__name__}, not a Model",
            where=f"{source}: model_factory",
            fix="name a function that returns builder.build() of a ModelBuilder",
        )
    return model


def config_model(cfg: Config, source: str, cache: dict):
    """The model of a config (runtime constants left at their defaults), memoised in ``cache``.

    A preset is a named model factory (:data:`PRESETS`), built exactly like ``model_factory``.
    """
    factory = cfg.model_factory or PRESETS[cfg.preset]
    runtime = cache.get(("runtime", factory))
    if runtime is None:
        base = call_factory(cfg, source, {}, factory)
        runtime = cache[("runtime", factory)] = frozenset(base.runtime_constant_names)
        # the model without overrides is this one: not derived a second time below
        cache.setdefault(("model", factory, cfg.template.knots, ()), base)
    overrides = {k: v for k, v in cfg.model.items() if k not in runtime}
    key = ("model", factory, cfg.template.knots, tuple(sorted(overrides.items())))
    if key not in cache:
        cache[key] = call_factory(cfg, source, overrides, factory)
    return cache[key]
