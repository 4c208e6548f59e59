"""The physics of a robot: declarations, the model, its builder, transmission and family.

The lowest layer above :mod:`templatedesign.errors`: a :class:`Model` is written as energies,
forces and declarations with a :class:`ModelBuilder`; a :class:`ModelFamily` is what a family of
robots adds to the general core.
"""

from .builder import ModelBuilder
from .declarations import (
    Actuator,
    Constant,
    ConstraintData,
    Coordinate,
    CubicTransmission,
    DesignConstraint,
    Output,
    Parameter,
)
from .family import ModelFamily, OutputBounds, RatioBounds
from .model import Model

__all__ = [
    "Actuator",
    "Constant",
    "ConstraintData",
    "Coordinate",
    "CubicTransmission",
    "DesignConstraint",
    "Model",
    "ModelBuilder",
    "ModelFamily",
    "Output",
    "OutputBounds",
    "Parameter",
    "RatioBounds",
]
