"""Scenarios on the catalog's real robots: drop, land, stand under PD or the balance QP; a trotting quadruped.

Each scenario drops its robot from ``drop`` above the ground (its lowest foot), with every foot
guarded by ``<foot>.z >= 0`` and a plastic strike that pins it (``"point"`` feet, ``"flat"`` soles), and
runs its controller to ``t_final``: `JointPD` around the SRDF "standing" pose with gravity feed-forward
for the stands of anymal, go2 and solo12; `BalanceQP` on flat soles for talos (around "half_sitting": it
is at rest to 1e-3 m/s after 2 s); `BalanceQP` for bolt, whose two
point feet make no moment about their line (its LQR across the line balances it, from a pose with the
CoM above the feet: the SRDF's has it 1.9 cm behind); `Trot` on `BalanceQP` for solo12's trot.
``run_scenario(name)`` returns the run with its guards and bundle, from which `touchdown_report` follows.

Every foot carries Coulomb friction (mu = 1: a point foot whose force or impulse reaches the cone's edge
slides and sticks again; a flat sole stops the run "slipping", its friction torque is not modelled). The
balance QP keeps every stance force inside the cone with a margin and unloads a foot to zero force
(tangential first) before it lifts, one foot at a time.
The strikes' impulses are mechanics, not control: a foot landing while its diagonal partner is down
sends that partner a small impulse (a few tenths of a percent of its own) whose direction is set by
the legs' posture and by the striking foot's approach. solo12's trot therefore stands tall (the joint
angles times 0.75, straighter legs), is dropped in that stance (its four feet strike in one impact
problem), lands each swing foot moving back along the ground at 0.2 times its downward speed (swing-leg
retraction), and runs at duty 0.45, which lifts the stance pair before the swing pair lands (a short
flight), so no strike meets the other pair's feet down: the partner's impulse stays at |p_t| / p_n of
0.70 to 0.84 (`examples/legged_scenarios.py` prints the worst). At the reference pose it leaves the cone:
when the second foot of a pair lands, the first one's impulse does, and that foot slips and sticks again
within a millisecond (Coulomb sliding); the tall trot never slips.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.bundle import Bundle
from bundleimpact.errors import InvalidInputError
from bundleimpact.groups import FREE_FLYER_KINDS, FreeFlyerGroup
from bundleimpact.hybrid.contacts import DEFAULT_FRICTION, Contact
from bundleimpact.hybrid.guards import FrameGuard
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import SimulationResult
from bundleimpact.hybrid.simulate import simulate
from bundleimpact.legged.balance import BalanceQP
from bundleimpact.legged.control import JointPD
from bundleimpact.legged.touchdown import TouchdownReport, touchdown_report
from bundleimpact.legged.trot import Trot
from bundleimpact.robot import Robot, load

__all__ = ["SCENARIOS", "Scenario", "ScenarioRun", "run_scenario"]

_MAX_STEP = 0.01
"""Largest integrator step of the scenarios [s] (keeps the PD's fastest mode resolved)."""

_TALOS_SOLE = (0.08, 0.05)
"""Half length and half width [m] of the rectangle talos' centre of pressure is kept in: inside its sole
(TSID's talos model: 0.10 m forward, 0.05 m back, 0.065 m to each side of the sole frame)."""

_IK_STEPS = 8
"""Newton steps of `_balanced_pose` (the offset is smooth in the angle; 8 steps reach rounding)."""

_TALL = 0.75
"""Joint-angle scale of solo12's trotting stance (see the module docstring: the impulse a strike sends to the
diagonal foot already down stays in its cone with straighter legs)."""


@dataclass(frozen=True)
class Scenario:
    """A drop (and a gait) of one catalog robot.

    Attributes:
        name: The scenario's name.
        robot: The catalog robot.
        feet: Its foot frames (for a quadruped: front-left, front-right, hind-left, hind-right).
        kind: Contact kind of the feet: "point" or "flat".
        t_final: Default duration [s].
        drop: Height of the lowest foot above the ground at t = 0 [m].
        description: One line.
        controller: Makes the control from (robot, feet).
        friction: The feet's Coulomb coefficient (`Contact`'s ``friction``); None: they stick.
        pose: Makes the pose (nq,) the robot is dropped in from (robot, feet); None: the robot's reference pose.
    """

    name: str
    robot: str
    feet: tuple[str, ...]
    kind: str
    t_final: float
    drop: float
    description: str
    controller: Callable[[Robot, tuple[str, ...]], Callable]
    friction: float | None = DEFAULT_FRICTION
    pose: Callable[[Robot, tuple[str, ...]], np.ndarray] | None = None


def _stand(kp: float, kd: float, kind: str = "point") -> Callable[[Robot, tuple[str, ...]], Callable]:
    """A `JointPD` around the robot's reference pose with the contact-consistent gravity feed-forward."""
    return lambda robot, feet: JointPD(robot, robot.q0, kp, kd, gravity=True, contact_kind=kind)


def _tall_stance(robot: Robot, scale: float = _TALL) -> np.ndarray:
    """The reference pose with every joint angle times ``scale`` (< 1: straighter legs, a taller stance)."""
    q = np.array(robot.q0)
    q[7:] *= scale
    return q


def _balanced_pose(robot: Robot, feet: tuple[str, ...]) -> np.ndarray:
    r"""The reference pose with its hip pitch joints (``*_HFE``) turned by one angle :math:`\delta` so the CoM is
    above the centroid of ``feet`` (Newton on :math:`\delta`, the base level): bolt's reference pose has its CoM
    1.9 cm behind its feet, where two point feet cannot hold it."""
    model, data = robot.model, robot.model.createData()
    hfe = [model.idx_qs[j] for j in range(1, model.njoints) if model.names[j].endswith("_HFE")]

    def offset(delta: float) -> float:
        q = np.array(robot.q0)
        q[hfe] += delta
        pin.framesForwardKinematics(model, data, q)
        return float(pin.centerOfMass(model, data, q)[0] - np.mean([data.oMf[robot.frame_id(f)].translation[0]
                                                                     for f in feet]))

    delta = 0.0
    for _ in range(_IK_STEPS):
        step = 1e-6
        slope = (offset(delta + step) - offset(delta - step)) / (2.0 * step)
        delta -= offset(delta) / slope
    q = np.array(robot.q0)
    q[hfe] += delta
    return q


def _trot(robot: Robot, feet: tuple[str, ...]) -> Trot:
    """solo12's trot on the balance QP: a tall stance, duty 0.45 (both pairs in the air between the swings)."""
    q = _tall_stance(robot)
    return Trot(robot, feet, speed=0.1, duty=0.45, unload=0.05, pull=1e-3, q_stand=q, retraction=0.2,
                balance=BalanceQP(robot, feet, q_ref=q))


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("anymal_stand", "anymal", ("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"), "point", 3.0, 0.05,
             "anymal dropped from 5 cm lands, settles and stands under joint PD", _stand(200.0, 5.0)),
    Scenario("go2_stand", "go2", ("FL_foot", "FR_foot", "RL_foot", "RR_foot"), "point", 3.0, 0.05,
             "go2 dropped from 5 cm lands, settles and stands under joint PD", _stand(100.0, 6.0)),
    Scenario("solo12_stand", "solo12", ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"), "point", 3.0, 0.05,
             "solo12 dropped from 5 cm lands, settles and stands under joint PD", _stand(100.0, 3.0)),
    Scenario("talos_stand", "talos", ("left_sole_link", "right_sole_link"), "flat", 2.0, 0.05,
             "talos dropped from 5 cm lands on its flat soles and stands on the balance QP",
             lambda robot, feet: BalanceQP(robot, feet, kind="flat", sole=_TALOS_SOLE)),
    Scenario("bolt_stand", "bolt", ("FL_FOOT", "FR_FOOT"), "point", 2.0, 0.05,
             "bolt dropped from 5 cm lands on its two point feet and balances on the balance QP",
             lambda robot, feet: BalanceQP(robot, feet, q_ref=_balanced_pose(robot, feet), line_balance=True,
                                                 weights={"base": 0.01}),
             pose=_balanced_pose),
    Scenario("solo12_trot", "solo12", ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"), "point", 4.0, 0.05,
             "solo12 dropped from 5 cm lands, then trots forward on the balance QP (diagonal pairs, short flights)",
             lambda robot, feet: _trot(robot, feet), pose=lambda robot, feet: _tall_stance(robot)),
)}
"""The scenarios by name."""


@dataclass
class ScenarioRun:
    """A scenario's run.

    Attributes:
        scenario: The scenario.
        result: The simulation.
        guards: The feet's resets, in the order given to `simulate` (events point at them).
        bundle: The bundle whose momentum and connection the events log.
    """

    scenario: Scenario
    result: SimulationResult
    guards: list[Reset]
    bundle: Bundle

    def report(self, bundle: Bundle | None = None) -> TouchdownReport:
        """The touchdown report for ``bundle`` (the run's own by default)."""
        return touchdown_report(self.result, self.bundle if bundle is None else bundle, self.guards)

    def deepest(self) -> float:
        """min over the stored samples and the feet of the foot height h(q) [m] (< 0 would be penetration)."""
        return float(min(r.guard.value(q) for q in self.result.q for r in self.guards))


def run_scenario(name: str, *, t_final: float | None = None, group: str = "se2", drop: float | None = None,
                 tilt: float = 0.0, velocity: float = 0.0, robot: Robot | None = None) -> ScenarioRun:
    """Run scenario ``name`` (one of `SCENARIOS`) to ``t_final`` (its default if None).

    Args:
        name: The scenario.
        t_final: Duration [s] (> 0).
        group: The free-flyer group of the bundle the events log ("se2", "yaw", "translations", "se3", ...).
        drop: Height [m] of the lowest foot at t = 0 (> 0; the scenario's own if None).
        tilt: Roll [rad] of the base about the world x axis at t = 0, in (-pi/2, pi/2) (the lowest foot is
            then at ``drop``).
        velocity: Forward (world x) speed [m/s] of the whole robot at t = 0.
        robot: The scenario's robot already loaded (``bi.load(scenario.robot)``), to save loading it again.

    Returns:
        The `ScenarioRun`.

    Raises:
        UnknownNameError: an unknown scenario or group; lists the valid names.
        InvalidInputError: a non-positive duration or drop, a tilt out of range, a robot of another name.
    """
    s = SCENARIOS[inputs.choice(name, SCENARIOS, "scenario")]
    group = inputs.choice(group, FREE_FLYER_KINDS, "free-flyer group")
    t_final = s.t_final if t_final is None else inputs.positive(t_final, "t_final")
    drop = s.drop if drop is None else inputs.positive(drop, "drop")
    tilt = inputs.real(tilt, "tilt", low=-math.pi / 2, high=math.pi / 2, low_open=True, high_open=True)
    velocity = inputs.real(velocity, "velocity")
    if robot is None:
        robot = load(s.robot)
    elif not isinstance(robot, Robot) or robot.name != s.robot:
        raise InvalidInputError(f"robot must be the scenario's {s.robot!r} (bi.load({s.robot!r})), got {robot!r}")
    guards = [FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in s.feet]
    q = np.array(robot.q0 if s.pose is None else s.pose(robot, s.feet))
    if tilt:
        base = pin.XYZQUATToSE3(q[:7])
        base.rotation = pin.rpy.rpyToMatrix(tilt, 0.0, 0.0) @ base.rotation
        q[:7] = pin.SE3ToXYZQUAT(base)
    q[2] += drop - min(g.value(q) for g in guards)
    v = np.zeros(robot.model.nv)
    v[:3] = base_velocity(q, velocity)
    resets = [Reset(g, add=[Contact(robot, f, s.kind, friction=s.friction)]) for g, f in zip(guards, s.feet,
                                                                                           strict=True)]
    bundle = Bundle(robot, FreeFlyerGroup(robot, group))
    result = simulate(robot, q, v, t_final=t_final, guards=resets, bundle=bundle,
                      control=s.controller(robot, s.feet), max_step=_MAX_STEP)
    return ScenarioRun(s, result, resets, bundle)


def base_velocity(q: np.ndarray, forward: float) -> np.ndarray:
    """The free-flyer's linear velocity (3,) in its local frame (pinocchio's convention) for a world velocity
    ``(forward, 0, 0)`` [m/s]."""
    return pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix().T @ np.array([forward, 0.0, 0.0])
