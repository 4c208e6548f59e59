"""Configuration files (TOML), ``--set`` overrides and their validation.

A config is validated at the boundary with pydantic: unknown keys, wrong types, NaN, non-positive
values where positivity is physical and inverted bounds are reported with the file and the dotted
key, and what to do. :func:`build` turns a validated config into a model, a solver structure and a
design specification.

Example::

    preset = "sdab"
    [constraints]
    min_lift_mg = 180
    tau2_max_ratio = 2.0
    [template]
    stroke_pp_deg = 90
    hinge_pp_deg = 140
    [weights]
    power = 1.0
    peak = 1.0
    [model]
    k_phi = 30
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..cycle.template import sinusoid_template
from ..cycle.template_io import load_template_file
from ..design.dotted import copy_tables, flatten_dotted, set_dotted
from ..design.formulation import formulation_overrides
from ..design.multipoint import OperatingPoint, Scenario
from ..design.results import DesignSpec
from ..design.settings import Structure, Weights
from ..design.solve import DesignProblem
from ..design.spec_inputs import check_data, check_ratios
from ..errors import ConfigError, ModelError, did_you_mean
from ..model.checks import warn_unit
from ..model.family import OutputBounds, RatioBounds
from ..solvers.ipopt_options import check_ipopt_options
from ..verify.verification import verify_design
from .entry_checks import OWN_MODEL_TEMPLATE_KEYS as _OWN_MODEL_TEMPLATE_KEYS
from .entry_checks import refuse_two_spellings, refuse_unused_template_keys
from .factories import config_model, factory_beside, factory_beside_config
from .points import build_points, build_scenarios
from .schema import PRESET_NAMES, PRESETS, TEMPLATE_KEYS, Config, validate, with_defaults

__all__ = [
    "Config",
    "load",
    "load_config",
    "apply_overrides",
    "set_dotted",
    "build",
    "factory_beside",
    "check",
    "flatten_dotted",
    "formulation_record",
    "Built",
    "PRESETS",
    "PRESET_NAMES",
    "validate",
]


#: The largest config file read [bytes]: a bigger one is refused before TOML parses it (a
#: five-million-element array takes minutes to read, and no config needs one).
MAX_CONFIG_BYTES = 16 * 2**20


def load_config(
    path: str | Path | None,
    *,
    what: str = "config file",
    given: str = "the path given to --config",
) -> dict[str, Any]:
    """Read a TOML file into a raw mapping (an empty mapping when ``path`` is None).

    ``what`` names the file and ``given`` the path the user gave, in the messages (a
    sweep file is the ``sweep`` command's argument, not ``--config``).

    A relative ``model_factory = "path/to/file.py:function"`` is made absolute against the
    folder of the config file (not the folder the command runs in), so that a config names the
    same model file wherever it is run from. (A config is code: its model factory is imported
    and run. Run only configs from sources you trust.)
    """
    if path is None:
        return {}
    p = Path(path)
    if p.is_dir():
        raise ConfigError("is a folder, not a config file", where=str(p), fix="give a .toml file")
    if not p.is_file():
        raise ConfigError(f"{what} not found: {p}", fix=f"check {given}")
    try:
        size = p.stat().st_size
    except OSError:
        size = 0
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(
            f"{size / 2**20:.0f} MiB: larger than a {what} can be ({MAX_CONFIG_BYTES >> 20} MiB); "
            "not read",
            where=str(p),
            fix="check that it is the right file; long lists of values (a sweep's points, a "
            "template's knots) belong in a CSV file (template.file) or a grid",
        )
    try:
        return factory_beside_config(tomllib.loads(p.read_text(encoding="utf-8")), p)
    except OSError as exc:
        raise ConfigError(
            f"cannot read the file ({exc.strerror or exc})", where=str(p), fix="check it"
        ) from None
    except RecursionError:
        raise ConfigError(
            "arrays or tables nested too deeply to read", where=str(p), fix="flatten them"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(
            f"malformed TOML: {exc}",
            where=str(p),
            fix="fix the syntax at the line and column shown",
        ) from None
    except UnicodeDecodeError:
        raise ConfigError("not a UTF-8 text file", where=str(p)) from None


def load(
    path: str | Path,
    *,
    sets: Sequence[str] = (),
    cache: dict | None = None,
) -> Built:
    """Read, override, validate and build a TOML config: the problem, ready to solve.

    What ``templatedesign optimize --config PATH --set ...`` does before it solves.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    sets : sequence of str
        ``dotted.key=value`` overrides, as ``--set`` (values parsed as TOML).
    cache : dict, optional
        Memo of models and templates shared by several loads.

    Returns
    -------
    Built
        ``.solve()`` solves and verifies it with the config's settings (``.solve_points()``
        for operating points and robust scenarios); ``.model``, ``.spec`` and ``.problem()``
        give the parts.

    Examples
    --------
    ::

        from templatedesign.config import load

        built = load("examples/fishtail.toml", sets=["outputs.thrust.min_mean=20"])
        result = built.solve()
        print(result.metrics["mean_thrust"], result.verification.ok)
    """
    source = str(path)
    raw = apply_overrides(load_config(path), sets)
    return build(validate(raw, source=source), source=source, cache=cache)


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


def apply_overrides(raw: Mapping[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    """Apply ``--set dotted.key=value`` overrides (values parsed as TOML, else strings)."""
    out: dict[str, Any] = copy_tables(raw)
    for item in sets:
        if "=" not in item:
            raise ConfigError(
                f"--set {item!r} is not of the form dotted.key=value",
                where="--set",
                fix="write e.g. --set constraints.min_lift_mg=200",
            )
        key, text = item.split("=", 1)
        set_dotted(out, key, _parse_value(text.strip()), where=f"--set {item}")
    return out


@dataclass(frozen=True)
class Built:
    """What a validated config turns into, and the one way to solve and verify it.

    Attributes
    ----------
    config : Config
    model : Model
    structure : Structure
    spec : DesignSpec
    """

    config: Config
    model: Any
    structure: Any
    spec: Any
    #: operating points (name, weight, DesignSpec) when the config has ``[[operating_points]]``
    points: tuple = ()
    #: robust design: (values, Built) of each scenario besides the nominal model
    scenarios: tuple = ()

    def problem(self, problems: dict | None = None):
        """The compiled problem of this config, taken from (and stored in) ``problems``.

        Parameters
        ----------
        problems : dict, optional
            Compiled problems by (model content hash, structure), shared by the configs of a
            sweep worker or a figure.
        """

        problems = {} if problems is None else problems
        key = (self.model.content_hash, self.structure)
        if key not in problems:
            problems[key] = DesignProblem(self.model, self.structure)
        return problems[key]

    def solve(self, problem=None, *, verify: bool | None = None, **options: Any):
        """Solve with the config's settings (``solver.starts``, ``verify.*``).

        Parameters
        ----------
        problem : DesignProblem, optional
            A compiled problem of this model and structure (default: compiled here).
        verify : bool, optional
            Verify by simulation (default: ``verify.enabled`` of the config).
        **options : Any
            ``warm``, ``seed``, ``evaluate_initial``, or ``initial`` (parameter name -> start
            value, replacing the config's).

        Returns
        -------
        DesignResult
        """
        from dataclasses import replace

        problem = problem or self.problem()
        cfg = self.config
        spec = self.spec
        if "initial" in options:
            spec = replace(spec, initial=dict(options.pop("initial")))
        return problem.solve(
            spec,
            starts=cfg.solver.starts,
            verify=cfg.verify.enabled if verify is None else verify,
            verify_tolerance=cfg.verify.tolerance,
            phase_tolerance_deg=cfg.verify.phase_tolerance_deg,
            **options,
        )

    def solve_points(self, problem=None, **options: Any):
        """Solve the config's operating points together (one shared hardware design).

        Parameters
        ----------
        problem : DesignProblem, optional
            A compiled problem of this model and structure (default: compiled here).
        **options : Any
            ``evaluate_initial``, ``verify``.

        Returns
        -------
        MultiPointResult
        """

        cfg = self.config
        problems: dict = {}
        problem = problem or self.problem(problems)
        problems.setdefault((self.model.content_hash, self.structure), problem)
        points = self.points or (("nominal", 1.0, self.spec),)
        pts = [OperatingPoint(n, spec, w) for n, w, spec in points]
        scenarios = []
        for values, built in self.scenarios:
            same = built.model.content_hash == self.model.content_hash
            scenarios.append(
                Scenario(
                    dict(values),
                    problem=None if same else built.problem(problems),
                    constants=dict(built.spec.constants),
                )
            )
        options.setdefault("verify", cfg.verify.enabled)
        return problem.multipoint().solve(
            pts,
            scenarios=scenarios,
            objective=str((cfg.robust or {}).get("objective", "nominal")),
            share=tuple((cfg.robust or {}).get("share", ())),
            verify_tolerance=cfg.verify.tolerance,
            phase_tolerance_deg=cfg.verify.phase_tolerance_deg,
            **options,
        )

    def verify(self, result):
        """Verify ``result`` by simulation with the config's tolerances.

        Parameters
        ----------
        result : DesignResult
        """

        return verify_design(
            self.model,
            result,
            tolerance=self.config.verify.tolerance,
            phase_tolerance_deg=self.config.verify.phase_tolerance_deg,
        )


def check(cfg: Config, *, source: str = "config", cache: dict | None = None):
    """The checks of a config that need its model; returns (model, structure).

    Constraint data keys and values, output names, the family's template keys and solver options,
    runtime constants: each wrong entry is a :class:`ConfigError` naming the key. A sweep runs it
    on every case before any case starts.
    """
    _, model, structure = _checked(cfg, source=source, cache=cache)
    return model, structure


def _checked(cfg: Config, *, source: str, cache: dict | None):
    """:func:`check`, returning (config under its formulation, model, structure)."""
    if {"preset", "model_factory"} & cfg.model_fields_set:
        return _check(cfg, source=source, cache=cache)
    _check_own_model_entries(cfg, source)
    try:
        return _check(cfg, source=source, cache=cache)
    except ConfigError as exc:  # an entry the default preset does not know: say which model ran
        raise ConfigError(
            f"{exc.what} (this config names no model_factory and no preset, so it is checked "
            f"against the default preset {cfg.preset!r})",
            where=exc.where,
            fix=(f"{exc.fix}; " if exc.fix else "")
            + 'if the entry is for a model of your own, add model_factory = "file.py:function"',
        ) from None


def _check_own_model_entries(cfg: Config, source: str) -> None:
    """A config without ``preset`` and ``model_factory`` that gives a sinusoid's amplitudes or
    phases was meant for a model of the user's own: refuse it rather than run the default."""
    for key in _OWN_MODEL_TEMPLATE_KEYS:
        if getattr(cfg.template, key) is not None:
            raise ConfigError(
                f"template.{key} is given but the config names no model_factory (and no preset): "
                f"it would run the default preset {cfg.preset!r}, not the model it was meant for",
                where=f"{source}: template.{key}",
                fix='name your model with model_factory = "path/to/model.py:function" (see '
                f'docs/guide.md), or write preset = "{cfg.preset}" with template.kind = '
                '"sinusoid" to give the preset a sinusoidal template',
            )


def _formulated(cfg: Config, source: str, cache: dict) -> Config:
    """The config under its formulation: the generic overrides and those of the model's family
    (:meth:`~templatedesign.model.ModelFamily.formulation`), where the config sets nothing.

    The family is asked with the model of the config as given; a ``model.*`` override (the wing's
    ``model.r_cp``, ``model.frozen_aero_arms``) lands in the returned config's ``[model]`` table,
    so the model the problem is built on (:func:`~.factories.config_model` of the returned
    config) has it.
    """

    overrides = formulation_overrides(cfg.formulation, config_model(cfg, source, cache))
    return with_defaults(cfg, overrides, source=source) if overrides else cfg


def formulation_record(built: Built) -> dict[str, Any]:
    """What the JSON document records of a built config's formulation (DESIGN §8).

    Returns
    -------
    dict
        ``name`` (canonical: ``ours`` or ``authors``), ``settings`` (each dotted key the
        formulation sets -> the value the solve used) and ``kept`` (the keys among them whose
        value the config or ``--set`` gave otherwise, so the formulation's was not applied).
    """
    cfg = built.config
    overrides = formulation_overrides(cfg.formulation, built.model)
    used = flatten_dotted(cfg.model_dump())
    settings, kept = {}, []
    for key, value in overrides.items():
        alt = ".".join(["solver", "options", *key.split(".")[1:]])
        name = key if key in used else alt if alt in used else key
        settings[key] = used.get(name, value)
        if settings[key] != value:
            kept.append(key)
    return {"name": cfg.formulation, "settings": settings, "kept": sorted(kept)}


def _check(cfg: Config, *, source: str, cache: dict | None):

    cache = {} if cache is None else cache
    given = cfg
    cfg = _formulated(cfg, source, cache)
    t = cfg.template
    if cfg.constraints.get("max_force_mN") is not None and cfg.solver.peak != "epigraph":
        raise ConfigError(
            "constraints.max_force_mN needs the epigraph peak form",
            where=f"{source}: solver.peak",
            fix='set solver.peak = "epigraph" (the default) or drop max_force_mN',
        )

    check_ipopt_options(cfg.solver.ipopt, where=f"{source}: solver.ipopt")
    model = config_model(cfg, source, cache)
    refuse_two_spellings(given, model, source)
    runtime = {c.name: c for c in model.constants if c.runtime}
    for name, v in cfg.model.items():
        if name in runtime and isinstance(v, str):
            raise ConfigError(
                f"model.{name} = {v!r} is not a number",
                where=f"{source}: model.{name}",
                fix="give a number",
            )
        if name in runtime:
            _as_config_error(
                lambda c=runtime[name], v=v, n=name: c.check(v, f"{source}: model.{n}")
            )
            warn_unit(model, runtime[name], v, where=f"{source}: model.{name}")
    structure = Structure(
        knots=t.knots,
        hessian=cfg.solver.hessian,
        peak=cfg.solver.peak,
        displacement=cfg.solver.displacement,
        perturb=cfg.solver.perturb,
        backend=cfg.solver.backend,
        options=tuple(cfg.solver.options.items()),
        dy_step_max=cfg.solver.dy_step_max,
        dy_max=cfg.solver.dy_max,
        lse_sharpness=cfg.solver.lse_sharpness,
        objective=cfg.solver.objective,
        power_smoothing=cfg.solver.power_smoothing,
        underactuation_tol=cfg.solver.underactuation_tol,
        ipopt=tuple(sorted(cfg.solver.ipopt.items())),
    )
    _as_config_error(
        lambda: check_data(model, structure, cfg.constraints, where=f"{source}: constraints")
    )
    for table in ("bounds", "fixed", "initial"):
        for name in getattr(cfg, table):
            if name not in model.param_names:
                raise ConfigError(
                    f"unknown design parameter {name!r}",
                    where=f"{source}: {table}.{name}",
                    fix=f"use one of {list(model.param_names)}",
                )
    for name in cfg.weights.pull:
        if name not in model.param_names:
            raise ConfigError(
                f"unknown design parameter {name!r}",
                where=f"{source}: weights.pull.{name}",
                fix=f"use one of {list(model.param_names)}",
            )
    fam = model.family
    bad = sorted(set(t.family) - set(fam.template_keys))
    if bad:
        raise ConfigError(
            f"unknown template key(s) {bad} for model {model.name!r}",
            where=f"{source}: template",
            fix=f"this model's template takes {sorted(TEMPLATE_KEYS | set(fam.template_keys))}",
        )
    for key, names in (("outputs", cfg.outputs), ("weights.outputs", cfg.weights.outputs)):
        for name in names:
            if name not in model.output_exprs:
                raise ConfigError(
                    f"model {model.name!r} has no output {name!r}",
                    where=f"{source}: {key}.{name}",
                    fix=did_you_mean(name, model.output_exprs)
                    + f"use one of {list(model.output_exprs) or 'none (declare one with builder.output)'}",
                )

    check_ratios(model, cfg.ratios, cfg.weights.ratios, where=source)
    return cfg, model, structure


def build(cfg: Config, *, source: str = "config", cache: dict | None = None) -> Built:
    """Build the model, solver structure and design specification of a config.

    Parameters
    ----------
    cfg : Config
        A validated config.
    source : str
        Where the config came from (for messages).
    cache : dict, optional
        Memo of models and templates shared by calls (a sweep worker passes one dict for all its
        cases, so a model is derived and a template simulated once).

    Returns
    -------
    Built
        Its ``config`` is ``cfg`` under its formulation (:func:`with_defaults`).

    Notes
    -----
    Runtime constants (``k_phi`` of the flapping wing) given under ``[model]`` go to the
    specification only: the model, its compiled solver and the template (the target behaviour,
    from the preset's original design) do not depend on them.
    """

    cache = {} if cache is None else cache
    t = cfg.template
    cfg, model, structure = _checked(cfg, source=source, cache=cache)
    key = ("template", model.content_hash, t.model_dump_json())
    if key not in cache:
        cache[key] = _template(cfg, model, source)
    template = cache[key]
    w = cfg.weights
    pulls = {k: (v.target, v.weight) for k, v in w.pull.items()}
    if w.frequency_target_hz is not None and w.frequency_weight > 0:
        pulls[model.time_scale] = (1000.0 / (t.knots * w.frequency_target_hz), w.frequency_weight)
    weights = Weights(
        power=w.power,
        force=w.force,
        rms=w.rms,
        peak=w.peak,
        dy=w.dy,
        pulls=pulls,
        outputs=dict(w.outputs),
        ratios=dict(w.ratios),
    )
    outputs = {k: OutputBounds(**v.model_dump()) for k, v in cfg.outputs.items()}
    constants = {k: v for k, v in cfg.model.items() if k in model.runtime_constant_names}
    spec = DesignSpec(
        template=template,
        weights=weights,
        data=dict(cfg.constraints),
        bounds=dict(cfg.bounds),
        fixed=dict(cfg.fixed),
        constants=constants,
        initial=dict(cfg.initial),
        outputs=outputs,
        ratios={k: RatioBounds(**v.model_dump()) for k, v in cfg.ratios.items()},
        prefit=cfg.template.prefit,
    )

    if structure.backend == "reduced" and (cfg.operating_points is not None or cfg.robust):
        raise ConfigError(
            f"solver.backend = {structure.backend!r} solves single-point problems; operating "
            "points and robust scenarios are solved by IPOPT on one joint NLP",
            where=f"{source}: solver.backend",
            fix='use solver.backend = "auto" or "ipopt" for this config',
        )
    points = (
        build_points(cfg, source, cache, structure, build)
        if cfg.operating_points is not None
        else ()
    )
    scenarios = (
        build_scenarios(cfg, source, cache, structure, build, config_model)
        if cfg.robust is not None
        else ()
    )
    return Built(cfg, model, structure, spec, points, scenarios)


def _as_config_error(fn):
    """Run ``fn``, turning a :class:`~.errors.ModelError` into a :class:`ConfigError`."""

    try:
        return fn()
    except ModelError as exc:
        raise ConfigError(exc.what, where=exc.where, fix=exc.fix) from None


def _template(cfg: Config, model, source: str):
    """The template of a config: measured, a sinusoid, or the model family's recipe."""

    t = cfg.template
    fam = model.family
    refuse_unused_template_keys(cfg, model, source)
    if t.kind == "measured":
        if not t.file:
            raise ConfigError(
                "template.kind = 'measured' needs template.file", where=f"{source}: template"
            )

        return load_template_file(t.file, model, knots=t.knots, frequency_hz=t.frequency_hz)
    if t.kind != "sinusoid":
        recipe = fam.template(model, dict(t.family), knots=t.knots)
        if recipe is not None:
            return recipe
    defaults = fam.sinusoid_defaults(model, dict(t.family))
    amps = t.amplitudes
    if amps is None:
        if defaults is None:
            raise ConfigError(
                f"model {model.name!r} has no template recipe: it needs template.amplitudes "
                "(one per coordinate)",
                where=f"{source}: template",
                fix=f"give template.amplitudes = [...] for {list(model.coordinate_names)}",
            )
        amps = defaults[0]
    if t.phases_deg is not None:
        phases = [math.radians(x) for x in t.phases_deg]
    elif defaults is not None:
        phases = defaults[1]
    else:
        phases = [0.0] * model.n
    for name, vals in (("amplitudes", amps), ("phases_deg", phases)):
        if len(vals) != model.n:
            raise ConfigError(
                f"{len(vals)} {name} for {model.n} coordinates {list(model.coordinate_names)}",
                where=f"{source}: template.{name}",
                fix="give one value per coordinate, in the model's order",
            )
    return sinusoid_template(model.coordinate_names, amps, phases, knots=t.knots)
