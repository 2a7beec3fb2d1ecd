"""The geometry of impacts on mechanical systems with symmetry, for real robots."""

from bundleimpact.errors import (
    BundleImpactError,
    GuardError,
    InvalidInputError,
    NotASymmetryError,
    NotASymmetryWarning,
    SingularLockedInertiaError,
    UnknownNameError,
)
from bundleimpact.robot import Robot, available_robots, load

__version__ = "0.1.0"

__all__ = [
    "BundleImpactError",
    "GuardError",
    "InvalidInputError",
    "NotASymmetryError",
    "NotASymmetryWarning",
    "Robot",
    "SingularLockedInertiaError",
    "UnknownNameError",
    "__version__",
    "available_robots",
    "load",
]
