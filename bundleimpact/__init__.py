"""The geometry of impacts on mechanical systems with symmetry, for real robots."""

from bundleimpact.analysis import Analysis, analyse
from bundleimpact.bundle import Bundle
from bundleimpact.classify import Classification, classify
from bundleimpact.contacts import Contact
from bundleimpact.errors import (
    BundleImpactError,
    GuardError,
    InvalidInputError,
    ModelWarning,
    NotASymmetryError,
    NotASymmetryWarning,
    SingularLockedInertiaError,
    UnknownNameError,
)
from bundleimpact.gait import (
    GaitSweep,
    LimitCycle,
    RimlessWheelSteadyState,
    find_limit_cycle,
    rimless_wheel_steady_state,
    slope_sweep,
)
from bundleimpact.groups import FreeFlyerGroup, JointGroup, SymmetryGroup
from bundleimpact.guards import ComGuard, FrameGuard, FunctionGuard, Guard, JointGuard
from bundleimpact.impacts import ContactImpact, ElasticImpact, ImpactMap, ImpactOutcome
from bundleimpact.io import load_result, save_result
from bundleimpact.options import SimulationOptions
from bundleimpact.playback import save_html
from bundleimpact.plots import (
    connection_curvature,
    plot_bifurcation,
    plot_connection_field,
    plot_limit_cycle,
    plot_run,
)
from bundleimpact.robot import Robot, available_robots, load
from bundleimpact.simulate import EventKind, ImpactEvent, Reset, SimulationResult, Status, simulate
from bundleimpact.studies import study
from bundleimpact.symmetries import SymmetryAlgebra, find_symmetries
from bundleimpact.walking import Walker

__version__ = "0.1.0"

__all__ = [
    "Analysis",
    "Bundle",
    "BundleImpactError",
    "Classification",
    "ComGuard",
    "Contact",
    "ContactImpact",
    "ElasticImpact",
    "EventKind",
    "FrameGuard",
    "FreeFlyerGroup",
    "FunctionGuard",
    "GaitSweep",
    "Guard",
    "GuardError",
    "ImpactEvent",
    "ImpactMap",
    "ImpactOutcome",
    "InvalidInputError",
    "JointGroup",
    "JointGuard",
    "LimitCycle",
    "ModelWarning",
    "NotASymmetryError",
    "NotASymmetryWarning",
    "Reset",
    "RimlessWheelSteadyState",
    "Robot",
    "SimulationOptions",
    "SimulationResult",
    "SingularLockedInertiaError",
    "Status",
    "SymmetryAlgebra",
    "SymmetryGroup",
    "UnknownNameError",
    "Walker",
    "__version__",
    "analyse",
    "available_robots",
    "classify",
    "connection_curvature",
    "find_limit_cycle",
    "find_symmetries",
    "load",
    "load_result",
    "plot_bifurcation",
    "plot_connection_field",
    "plot_limit_cycle",
    "plot_run",
    "rimless_wheel_steady_state",
    "save_html",
    "save_result",
    "simulate",
    "slope_sweep",
    "study",
]
