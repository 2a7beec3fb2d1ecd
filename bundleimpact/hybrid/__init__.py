"""The hybrid layer: guards, impact maps, contacts, resets and the simulation that strings them together.

Every name here is also at the top level (``bi.simulate`` is ``bi.hybrid.simulate``): a hybrid system
is half of what the paper is about. Internal pieces (the flow `_flow`, the event location `_events`)
are private.
"""

from bundleimpact.hybrid._flow import Control
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import ComGuard, FrameGuard, FunctionGuard, Guard, JointGuard
from bundleimpact.hybrid.impacts import ContactImpact, ElasticImpact, ImpactMap, ImpactOutcome
from bundleimpact.hybrid.moving import (
    MovingFunctionGuard,
    MovingGuard,
    MovingPlane,
    SurfaceImpact,
    SurfaceOutcome,
    VibratingTable,
    impact_work,
)
from bundleimpact.hybrid.moving_contacts import MovingContact
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, ImpactEvent, SimulationResult, Status
from bundleimpact.hybrid.rigid_motion import RigidMotion, RigidMotionPlane
from bundleimpact.hybrid.simulate import simulate

__all__ = [
    "ComGuard",
    "Contact",
    "ContactImpact",
    "Control",
    "ElasticImpact",
    "EventKind",
    "FrameGuard",
    "FunctionGuard",
    "Guard",
    "ImpactEvent",
    "ImpactMap",
    "ImpactOutcome",
    "JointGuard",
    "MovingContact",
    "MovingFunctionGuard",
    "MovingGuard",
    "MovingPlane",
    "Reset",
    "RigidMotion",
    "RigidMotionPlane",
    "SimulationOptions",
    "SimulationResult",
    "Status",
    "SurfaceImpact",
    "SurfaceOutcome",
    "VibratingTable",
    "impact_work",
    "simulate",
]
