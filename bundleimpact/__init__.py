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
from bundleimpact.bundle import Bundle
from bundleimpact.groups import FreeFlyerGroup, JointGroup, SymmetryGroup
from bundleimpact.guards import FrameGuard, FunctionGuard, Guard, JointGuard
from bundleimpact.impacts import ContactImpact, ElasticImpact, ImpactMap, ImpactOutcome
from bundleimpact.robot import Robot, available_robots, load

__version__ = "0.1.0"

__all__ = [
    "Bundle",
    "BundleImpactError",
    "ContactImpact",
    "ElasticImpact",
    "FrameGuard",
    "FreeFlyerGroup",
    "FunctionGuard",
    "Guard",
    "GuardError",
    "ImpactMap",
    "ImpactOutcome",
    "InvalidInputError",
    "JointGroup",
    "JointGuard",
    "NotASymmetryError",
    "NotASymmetryWarning",
    "Robot",
    "SingularLockedInertiaError",
    "SymmetryGroup",
    "UnknownNameError",
    "__version__",
    "available_robots",
    "load",
]
