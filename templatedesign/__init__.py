"""templatedesign: template-based optimal design of underactuated robots.

The public surface: write a model with :class:`ModelBuilder` (or take one from
:mod:`templatedesign.models`), give a :class:`Template`, and call :func:`optimize_design` (or build a
:class:`DesignProblem` once and solve it many times).
"""

from ._version import __version__
from .cycle.template import Template, measured_template, sinusoid_template
from .design.operating_points import MultiPointResult
from .design.results import DesignResult, DesignSpec, SolverStats, SolveStatus, Verification
from .design.settings import Structure, Weights
from .design.solve import DesignProblem, optimize_design
from .errors import (
    ConfigError,
    DataFormatError,
    InfeasibleDesignError,
    ModelError,
    ModelWarning,
    NonSeparableTermError,
    UserInputError,
)
from .lumped.form import LumpedForm, lumped_form
from .model.builder import ModelBuilder
from .model.declarations import Actuator, Constant, Coordinate, CubicTransmission, Parameter
from .model.family import ModelFamily, OutputBounds, RatioBounds
from .model.model import Model
from .verify.simulate import (
    PeriodicDrive,
    SimulationResult,
    SteadyState,
    periodic_steady_state,
    simulate,
    simulated_template,
)
from .verify.verification import verify_design

_LAZY = {
    "SweepResult": "sweep",
    "read_results": "sweep",
    "run_sweep": "sweep",
    "CalibrationResult": "reproduce.calibration",
    "calibrate": "reproduce.calibration",
}


def __getattr__(name: str):
    """Sweep and calibration entry points, imported on first use (they bring pandas)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Actuator",
    "CalibrationResult",
    "ConfigError",
    "Constant",
    "Coordinate",
    "CubicTransmission",
    "DataFormatError",
    "DesignProblem",
    "DesignResult",
    "DesignSpec",
    "InfeasibleDesignError",
    "LumpedForm",
    "Model",
    "ModelBuilder",
    "ModelError",
    "ModelFamily",
    "ModelWarning",
    "MultiPointResult",
    "OutputBounds",
    "NonSeparableTermError",
    "Parameter",
    "PeriodicDrive",
    "RatioBounds",
    "SimulationResult",
    "SolveStatus",
    "SolverStats",
    "SteadyState",
    "Structure",
    "SweepResult",
    "Template",
    "UserInputError",
    "Verification",
    "Weights",
    "__version__",
    "calibrate",
    "lumped_form",
    "measured_template",
    "optimize_design",
    "periodic_steady_state",
    "read_results",
    "run_sweep",
    "simulate",
    "simulated_template",
    "sinusoid_template",
    "verify_design",
]
