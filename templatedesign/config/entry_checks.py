"""Checks of a config's entries against its model: entries the model would not read, and one
bound given in two spellings. Each wrong entry is a :class:`~templatedesign.errors.ConfigError`
naming the key (:func:`~templatedesign.config.files.check` runs them)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import ConfigError

if TYPE_CHECKING:
    from .schema import Config

__all__ = ["OWN_MODEL_TEMPLATE_KEYS", "refuse_two_spellings", "refuse_unused_template_keys"]

#: entries that only a model of one's own (a sinusoidal template) uses
OWN_MODEL_TEMPLATE_KEYS = ("amplitudes", "phases_deg")


def refuse_two_spellings(cfg: Config, model, source: str) -> None:
    """Refuse a config that gives one bound in two spellings (the family's
    :attr:`~templatedesign.model.ModelFamily.bound_spellings`, as the user wrote them: a floor a
    formulation or a preset adds is not the user's and is left to the result's warning)."""
    for data_key, output_key in model.family.bound_spellings:
        name, _, field_name = output_key.partition(".")
        out = cfg.outputs.get(name)
        first = cfg.constraints.get(data_key)
        second = getattr(out, field_name, None) if out is not None else None
        if first is None or second is None:
            continue
        unit = model.output_unit(name) if name in model.output_exprs else ""
        raise ConfigError(
            f"constraints.{data_key} = {first:g} and outputs.{output_key} = {second:g}"
            f"{' ' + unit if unit else ''} are two spellings of one bound",
            where=f"{source}: outputs.{output_key}",
            fix=f"give only one of them: constraints.{data_key} or outputs.{output_key}",
        )


def refuse_unused_template_keys(cfg: Config, model, source: str) -> None:
    """Refuse, before any template is made, ``[template]`` keys the chosen kind does not read:
    a sinusoid's amplitudes and phases beside a measured cycle or the family's recipe, a recipe's
    keys beside a measured cycle, a file beside a recipe or a sinusoid."""
    from ..model.family import ModelFamily

    t = cfg.template
    has_recipe = type(model.family).template is not ModelFamily.template
    reads_sinusoid = t.kind == "sinusoid" or (t.kind == "simulated" and not has_recipe)
    unused = (
        [] if reads_sinusoid else [k for k in OWN_MODEL_TEMPLATE_KEYS if getattr(t, k) is not None]
    )
    if t.kind == "measured":
        unused += sorted(t.family)
    else:
        unused += [k for k in ("file", "frequency_hz") if getattr(t, k) is not None]
    if not unused:
        return
    key = unused[0]
    if key in ("file", "frequency_hz"):
        fix = 'set template.kind = "measured" to design to the file\'s cycle, or drop it'
    elif t.kind == "measured":
        fix = "drop it: the measured cycle of template.file is the template"
    else:
        fix = 'set template.kind = "sinusoid" to use the amplitudes and phases, or drop them'
    takes = {
        "measured": "the measured cycle of template.file",
        "sinusoid": "a sinusoid",
        "simulated": f"the template recipe of model {model.name!r}",
    }[t.kind]
    raise ConfigError(
        f"template.{key} is not used: template.kind = {t.kind!r} takes {takes}",
        where=f"{source}: template.{key}",
        fix=fix,
    )
