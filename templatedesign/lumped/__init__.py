"""Derived forms of a model: the lumped-parameter-linear factorisation, knot-wise derivatives and
the on-disk cache of derived and compiled functions."""

from .cache import c_compiler, cache_dir, compiled_external
from .form import (
    LumpedForm,
    clear_memory_cache,
    compiled_functions,
    factorise,
    forward_dynamics,
    lumped_form,
)

__all__ = [
    "LumpedForm",
    "c_compiler",
    "cache_dir",
    "clear_memory_cache",
    "compiled_external",
    "compiled_functions",
    "factorise",
    "forward_dynamics",
    "lumped_form",
]
