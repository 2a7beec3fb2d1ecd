"""The geometry of impacts on mechanical systems with symmetry, for real robots.

The top level holds the geometry (robots, symmetry groups, the bundle Q -> Q/G and its connection, the
paper's verdicts) and the hybrid layer (guards, impact maps, contacts, `simulate`). Walking, pictures,
files, studies and legged robots are namespaces: ``bi.gait``, ``bi.view``, ``bi.io``, ``bi.study``,
``bi.legged``. Modules whose name starts with an underscore are internal.
"""

from bundleimpact import gait, io, legged, view
from bundleimpact._curvature import connection_curvature, curvature
from bundleimpact.analysis import Analysis, analyse
from bundleimpact.bundle import Bundle
from bundleimpact.classify import Classification, classify
from bundleimpact.errors import (
    BundleImpactError,
    GuardError,
    ImpactEnergyWarning,
    InvalidInputError,
    ModelWarning,
    NotASymmetryError,
    NotASymmetryWarning,
    SingularLockedInertiaError,
    UnknownNameError,
)
from bundleimpact.groups import FreeFlyerGroup, JointGroup, SymmetryGroup
from bundleimpact.hybrid import (
    ComGuard,
    Contact,
    ContactImpact,
    Control,
    ElasticImpact,
    EventKind,
    FrameGuard,
    FunctionGuard,
    Guard,
    ImpactEvent,
    ImpactMap,
    ImpactOutcome,
    JointGuard,
    MovingContact,
    MovingFunctionGuard,
    MovingGuard,
    MovingPlane,
    Reset,
    RigidMotion,
    RigidMotionPlane,
    SimulationOptions,
    SimulationResult,
    Status,
    SurfaceImpact,
    SurfaceOutcome,
    VibratingTable,
    impact_work,
    simulate,
)
from bundleimpact.legged.control import JointPD
from bundleimpact.legged.touchdown import touchdown_report
from bundleimpact.orbit_continuation import OrbitFamily, continue_periodic_orbit
from bundleimpact.orbits import PeriodicOrbit, find_periodic_orbit
from bundleimpact.prescribed import PrescribedMotion, simulate_prescribed
from bundleimpact.reconstruction import Reconstruction, holonomy, reconstruct
from bundleimpact.robot import Robot, available_robots, load
from bundleimpact.studies import study
from bundleimpact.symmetries import SymmetryAlgebra, find_symmetries

__version__ = "0.1.0"

__all__ = [
    "Analysis",
    "Bundle",
    "BundleImpactError",
    "Classification",
    "ComGuard",
    "Contact",
    "ContactImpact",
    "Control",
    "ElasticImpact",
    "EventKind",
    "FrameGuard",
    "FreeFlyerGroup",
    "FunctionGuard",
    "Guard",
    "GuardError",
    "ImpactEnergyWarning",
    "ImpactEvent",
    "ImpactMap",
    "ImpactOutcome",
    "InvalidInputError",
    "JointGroup",
    "JointGuard",
    "JointPD",
    "ModelWarning",
    "MovingContact",
    "MovingFunctionGuard",
    "MovingGuard",
    "MovingPlane",
    "NotASymmetryError",
    "NotASymmetryWarning",
    "OrbitFamily",
    "PeriodicOrbit",
    "PrescribedMotion",
    "Reconstruction",
    "Reset",
    "RigidMotion",
    "RigidMotionPlane",
    "Robot",
    "SimulationOptions",
    "SimulationResult",
    "SingularLockedInertiaError",
    "Status",
    "SurfaceImpact",
    "SurfaceOutcome",
    "SymmetryAlgebra",
    "SymmetryGroup",
    "UnknownNameError",
    "VibratingTable",
    "__version__",
    "analyse",
    "available_robots",
    "classify",
    "connection_curvature",
    "continue_periodic_orbit",
    "curvature",
    "find_periodic_orbit",
    "find_symmetries",
    "gait",
    "holonomy",
    "impact_work",
    "io",
    "legged",
    "load",
    "reconstruct",
    "simulate",
    "simulate_prescribed",
    "study",
    "touchdown_report",
    "view",
]
