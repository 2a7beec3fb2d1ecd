"""The geometry of impacts on mechanical systems with symmetry, for real robots."""

from bundleimpact.bundle import Bundle
from bundleimpact.classify import Classification, classify
from bundleimpact.errors import (
    BundleImpactError,
    GuardError,
    InvalidInputError,
    NotASymmetryError,
    NotASymmetryWarning,
    SingularLockedInertiaError,
    UnknownNameError,
)
from bundleimpact.groups import FreeFlyerGroup, JointGroup, SymmetryGroup
from bundleimpact.guards import ComGuard, FrameGuard, FunctionGuard, Guard, JointGuard
from bundleimpact.impacts import ContactImpact, ElasticImpact, ImpactMap, ImpactOutcome
from bundleimpact.robot import Robot, available_robots, load
from bundleimpact.symmetries import SymmetryAlgebra, find_symmetries

__version__ = "0.1.0"

__all__ = [
    "Bundle",
    "BundleImpactError",
    "Classification",
    "ComGuard",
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
    "SymmetryAlgebra",
    "SymmetryGroup",
    "UnknownNameError",
    "__version__",
    "available_robots",
    "classify",
    "find_symmetries",
    "load",
]
