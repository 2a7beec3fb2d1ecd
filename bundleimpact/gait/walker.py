r"""Passive walking: one step as a hybrid run, the Poincare return map, limit cycles and their stability.

A walker stands on a slope of angle :math:`\gamma` (the plane through the
origin with normal :math:`n = (\sin\gamma, 0, \cos\gamma)`, descending towards
+x). A step starts just after a foot strike with that foot pinned (a planar
contact) and ends at the next strike, a plastic impact that pins the new foot
and releases the old one.

Two symmetries of the hybrid system are quotiented out of the return map:

- **slope translation**: moving the walker along the slope's tangent
  :math:`t = (\cos\gamma, 0, -\sin\gamma)` maps solutions to solutions (gravity
  changes the potential by a constant, the slope is invariant), so every step
  is started with its stance foot at the origin;
- **leg swap / spoke relabelling**: exchanging the legs of a biped (or turning
  a rimless wheel by one spoke) maps solutions to solutions, so every step is
  started with the same foot (spoke) in stance.

The return map P acts on the shape (q_s, v_s): the joint coordinates and rates
other than the sagittal base (x, z), which the stance contact determines.

A walker is described by a `WalkerSpec` (feet, the relabelling, the strike
clearance, the base joints, how the stance is solved, infinitesimal bodies,
knee latches), checked when built; `walker_spec` infers it from any URDF with a
sagittal base, and the shipped walkers are inferred like any other (there is
no registry of names).

**How the pinned stance is solved.** With a regular mass matrix (the compass
gait, the five-link biped) by pinocchio's constrained and impulse dynamics
(``stance="contact"``, the fast route). The textbook limits have none: the
point-mass rimless wheel's M is singular, the simplest walker's is in the limit
of its infinitesimal feet. For them (``stance="minimal"``) the stance is one
solve of the KKT system :math:`[M\ J^T; J\ 0]` (`bundleimpact.gait._pinned`),
regular wherever M is positive definite on the pinned motions (m l^2 for the
wheel), with infinitesimal bodies entering by the two leading orders of their
mass, exactly (a bordered KKT system). Its derivatives are exact too (pinocchio's
RNEA and frame-acceleration derivatives), so these walkers' return maps have
exact Jacobians like the others'. Knee latches (McGeer's kneed walker) are constraint rows of the
same solve.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.bundle import Bundle
from bundleimpact.errors import BundleImpactError, InvalidInputError, NotASymmetryWarning
from bundleimpact.gait._pinned import JointLock, MassSplit, PinnedStrike, simulate_pinned
from bundleimpact.groups import SymmetryGroup
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import FrameGuard, JointGuard, shared
from bundleimpact.hybrid.options import GAIT_OPTIONS, SimulationOptions, resolve
from bundleimpact.hybrid.simulate import ImpactEvent, Reset, SimulationResult, simulate
from bundleimpact.robot import Robot
from bundleimpact.tolerances import DEFINITE_TOL, INFINITESIMAL_MASS_TOL, KNEE_LOCK_TOL, SPOKE_TOL


def slope_frame(slope: float) -> tuple[np.ndarray, np.ndarray]:
    """(normal, downhill tangent) of a slope of ``slope`` [rad] descending towards +x."""
    return np.array([math.sin(slope), 0.0, math.cos(slope)]), np.array([math.cos(slope), 0.0, -math.sin(slope)])


STANCES = ("contact", "minimal")
"""How the pinned stance is solved: "contact" is pinocchio's constrained dynamics and impulse dynamics (a regular
mass matrix), "minimal" the null-space dynamics of `bundleimpact.gait._pinned` (no M^-1; infinitesimal bodies)."""

_FOOTLIKE = re.compile(r"(^|[_\W])(foot|feet|toe|toes|sole|heel|pied|fuss)([_\W]|\d|$)|^spoke\d+$|_tip$", re.IGNORECASE)
"""Frame names taken for feet by `walker_spec`: a word foot / feet / toe / sole / heel, spoke<k>, or ..._tip."""


def _names(x: object, what: str, *, pairs: bool = False) -> tuple:
    """``x`` as a tuple of names (or of name pairs), refusing anything else in one line."""
    if isinstance(x, str) or not isinstance(x, list | tuple):
        raise InvalidInputError(f"{what} must be a tuple of {'(joint, joint) pairs' if pairs else 'names'}, "
                                f"got {type(x).__name__}")
    out: list = []
    for item in x:
        if pairs:
            if not (isinstance(item, list | tuple) and len(item) == 2 and all(isinstance(n, str) for n in item)):
                raise InvalidInputError(f"{what} must hold (joint, joint) pairs of names, got {item!r}")
            if item[0] == item[1]:
                raise InvalidInputError(f"{what}: a joint cannot be swapped with itself ({item[0]!r})")
            out.append((item[0], item[1]))
        else:
            if not isinstance(item, str) or not item:
                raise InvalidInputError(f"{what} must hold non-empty names, got {item!r}")
            out.append(item)
    flat = [n for p in out for n in p] if pairs else out
    if len(set(flat)) < len(flat):
        raise InvalidInputError(f"{what}: each name once, got {list(x)!r}")
    return tuple(out)


@dataclass(frozen=True)
class WalkerSpec:
    """How a sagittal walker touches the ground and which relabelling maps its steps onto each other.

    Every field is checked here (types, counts, ranges, choices); the names are checked against the
    robot by `Walker`, which lists the valid ones.

    Attributes:
        feet: The contact frames (two or more); ``feet[0]`` is in stance at the section.
        swap: For a biped (two feet), the pairs of joints the leg swap exchanges (mirrored legs).
        spoke_joint: For a rimless wheel (three or more feet), the joint turned by whole spokes to relabel.
        clearance: A foot strikes only once it is this far [m] (>= 0) ahead of the stance foot along
            the slope (rigid legs scuff the ground at mid-stance); the stance rule of every strike.
        base: The sagittal base: the prismatic joints along world x and z, in that order.
        stance: How the pinned stance is solved, one of `STANCES`.
        infinitesimal: Joints whose bodies have infinitesimal mass: the walker follows the exact limit
            of their masses -> 0 (their values set only their ratios); needs ``stance="minimal"``.
        knees: One knee joint per foot (in ``feet`` order), or none: McGeer's latches. The swing knee
            is free from the start of a step until it reaches its stop (angle 0, flexion positive), where
            a plastic knee strike latches it; the stance knee is latched (if within KNEE_LOCK_TOL of its
            stop at the start of the step), and both stay latched through the heel strike, so that is the
            compass gait's strike. Needs ``stance="minimal"``.

    Raises:
        InvalidInputError: a field of the wrong type, fewer than two feet, a biped without ``swap`` or a
            wheel without ``spoke_joint`` (or both), a negative clearance.
        UnknownNameError: an unknown stance (the valid ones listed).
    """

    feet: tuple[str, ...]
    swap: tuple[tuple[str, str], ...] = ()
    spoke_joint: str | None = None
    clearance: float = 0.05
    base: tuple[str, str] = ("x", "z")
    stance: str = "contact"
    infinitesimal: tuple[str, ...] = ()
    knees: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        feet = _names(self.feet, "feet")
        if len(feet) < 2:
            raise InvalidInputError(f"feet must name two or more contact frames (a biped's two, a wheel's spokes), "
                                    f"got {list(feet)}")
        swap = _names(self.swap, "swap", pairs=True)
        if self.spoke_joint is not None and not (isinstance(self.spoke_joint, str) and self.spoke_joint):
            raise InvalidInputError(f"spoke_joint must be a joint name or None, got {self.spoke_joint!r}")
        if bool(swap) == (self.spoke_joint is not None):
            raise InvalidInputError("give exactly one relabelling: swap=((joint, joint), ...) for a biped, or "
                                    f"spoke_joint=<joint> for a wheel (got swap={list(swap)}, "
                                    f"spoke_joint={self.spoke_joint!r})")
        if swap and len(feet) != 2:
            raise InvalidInputError(f"swap relabels two legs: a biped has two feet, got {len(feet)}")
        clearance = inputs.real(self.clearance, "clearance", low=0.0)
        base = _names(self.base, "base")
        if len(base) != 2:
            raise InvalidInputError(f"base must name the two prismatic joints (x, z), got {list(base)}")
        stance = inputs.choice(self.stance, STANCES, "stance")
        light = _names(self.infinitesimal, "infinitesimal")
        if light and stance != "minimal":
            raise InvalidInputError("infinitesimal bodies need stance='minimal' (the exact limit is solved there)")
        knees = _names(self.knees, "knees")
        if knees and len(knees) != len(feet):
            raise InvalidInputError(f"knees must name one knee per foot ({len(feet)}), got {list(knees)}")
        if knees and stance != "minimal":
            raise InvalidInputError("knee locks need stance='minimal' (the locks are solved there)")
        for name, value in (("feet", feet), ("swap", swap), ("clearance", clearance), ("base", base),
                            ("stance", stance), ("infinitesimal", light), ("knees", knees)):
            object.__setattr__(self, name, value)


def walker_spec(robot: Robot) -> WalkerSpec:
    """The `WalkerSpec` of a sagittal walker, inferred from its model.

    - base: joints 1 and 2 prismatic along world x and then z;
    - feet: the body frames named like feet (`_FOOTLIKE`), in model order;
    - two feet: the leg swap pairs the joints of the two legs (the chains from the base to each foot,
      their common part left out) that mirror each other: same joint type, placement and body inertia;
    - three or more: spokes on one joint's body, at one radius and evenly spaced, relabelled by that joint;
    - stance "minimal" where M(q0) is singular or bodies are infinitesimal (of mass at most
      INFINITESIMAL_MASS_TOL times the total, a textbook limit), else "contact";
    - clearance: 0 for a wheel, the `WalkerSpec` default for a biped;
    - knees: on each leg of a biped, a joint named like a knee whose URDF lower limit is 0 (the stop).

    Raises:
        InvalidInputError: not a `Robot`, or one line saying what is missing (the sagittal base, feet,
            mirrored legs, evenly spaced spokes): then build the `WalkerSpec` yourself.
    """
    if not isinstance(robot, Robot):
        raise InvalidInputError(f"robot must be a Robot (bi.load(\"compass_gait\")), got {type(robot).__name__}")
    model = robot.model
    kinds = [model.joints[j].shortname() for j in range(1, min(3, model.njoints))]
    if kinds != ["JointModelPX", "JointModelPZ"] or model.parents[2] != 1 or any(
            not np.allclose(model.jointPlacements[j].rotation, np.eye(3)) for j in (1, 2)):
        raise InvalidInputError(f"{robot.name} is not a sagittal walker: joints 1 and 2 must be prismatic along "
                                f"world x then z (a URDF with a world link, then x, z), got {kinds}")
    base = (model.names[1], model.names[2])
    feet = tuple(f.name for f in model.frames if f.type == pin.FrameType.BODY and _FOOTLIKE.search(f.name))
    if len(feet) < 2:
        raise InvalidInputError(f"{robot.name}: no feet found (frames named like foot, toe, sole, heel, spoke<k> or "
                                f"..._tip; found {list(feet)}): pass a WalkerSpec(feet=...)")
    total = sum(I.mass for I in model.inertias)
    light = tuple(model.names[j] for j in range(3, model.njoints)
                  if 0.0 < model.inertias[j].mass <= INFINITESIMAL_MASS_TOL * total)
    M = robot.mass_matrix(robot.q0)
    values = np.linalg.eigvalsh(M)
    stance = "minimal" if light or values[0] <= DEFINITE_TOL * values[-1] else "contact"
    if len(feet) == 2:
        swap = _mirrored(robot, feet)
        knees = _knees(robot, feet)
        return WalkerSpec(feet, swap=swap, base=base, stance="minimal" if knees else stance, infinitesimal=light,
                          knees=knees)
    return WalkerSpec(feet, spoke_joint=_spoke_joint(robot, feet), clearance=0.0, base=base, stance=stance,
                      infinitesimal=light)


def _chain(model: pin.Model, joint: int) -> list[int]:
    """Joints from the root to ``joint`` (universe excluded)."""
    out = []
    while joint > 0:
        out.append(joint)
        joint = model.parents[joint]
    return out[::-1]


def _mirrored(robot: Robot, feet: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """The leg swap of a biped: the joint pairs of its two legs that mirror each other.

    Raises:
        InvalidInputError: the legs do not mirror each other (different joints, placements or inertias).
    """
    model = robot.model
    a, b = (_chain(model, model.frames[robot.frame_id(f)].parentJoint) for f in feet)
    common = 0
    while common < min(len(a), len(b)) and a[common] == b[common]:
        common += 1
    a, b = a[common:], b[common:]
    fa, fb = (model.frames[robot.frame_id(f)].placement for f in feet)
    problem = None
    if not a or len(a) != len(b):
        problem = f"legs of {len(a)} and {len(b)} joints"
    elif not fa.isApprox(fb):
        problem = "the feet sit differently on their legs"
    for ja, jb in zip(a, b, strict=False):
        if problem:
            break
        if model.joints[ja].shortname() != model.joints[jb].shortname() or model.joints[ja].nv != 1:
            problem = f"joints {model.names[ja]!r} and {model.names[jb]!r} differ in type"
        elif not model.jointPlacements[ja].isApprox(model.jointPlacements[jb]):
            problem = f"joints {model.names[ja]!r} and {model.names[jb]!r} sit differently"
        elif not model.inertias[ja].isApprox(model.inertias[jb]):
            problem = f"the bodies of {model.names[ja]!r} and {model.names[jb]!r} differ"
    if problem:
        raise InvalidInputError(f"{robot.name}: the legs of {feet[0]!r} and {feet[1]!r} do not mirror each other "
                                f"({problem}): pass a WalkerSpec(swap=...)")
    return tuple((model.names[ja], model.names[jb]) for ja, jb in zip(a, b, strict=True))


def _knees(robot: Robot, feet: tuple[str, ...]) -> tuple[str, ...]:
    """One knee per leg (a joint named like a knee on the foot's chain with its lower limit at 0), or none."""
    model, out = robot.model, []
    for f in feet:
        found = [model.names[j] for j in _chain(model, model.frames[robot.frame_id(f)].parentJoint)
                 if "knee" in model.names[j].lower() and model.joints[j].nq == 1
                 and model.lowerPositionLimit[model.joints[j].idx_q] == 0.0]
        if len(found) != 1:
            return ()
        out.append(found[0])
    return tuple(out)


def _spoke_joint(robot: Robot, feet: tuple[str, ...]) -> str:
    """The joint whose body carries every spoke tip, at one radius and 2 pi / N apart.

    Raises:
        InvalidInputError: the tips are not on one revolute joint's body, evenly spaced at one radius.
    """
    model = robot.model
    frames = [model.frames[robot.frame_id(f)] for f in feet]
    joints = {f.parentJoint for f in frames}
    tips = np.array([f.placement.translation for f in frames])
    radius = np.linalg.norm(tips, axis=1)
    n = len(feet)
    ok = len(joints) == 1 and model.joints[next(iter(joints))].nv == 1 and np.ptp(radius) <= SPOKE_TOL * radius.max()
    if ok:
        gaps = np.sort(np.mod(np.arctan2(tips[:, 0], -tips[:, 2]), 2 * math.pi))
        ok = bool(np.allclose(np.diff(np.concatenate([gaps, [gaps[0] + 2 * math.pi]])), 2 * math.pi / n,
                              atol=SPOKE_TOL))
    if not ok:
        raise InvalidInputError(f"{robot.name}: {n} feet but not the evenly spaced spokes of one wheel joint: pass "
                                "a WalkerSpec(spoke_joint=...)")
    return str(model.names[next(iter(joints))])


def _neighbours(robot: Robot, spec: WalkerSpec) -> dict[str, tuple[str, str]] | None:
    """Each spoke's two neighbours around the wheel, where every tip is on the spoke joint's body at one radius
    (then the tips are the vertices of a convex polygon, in the order of their angle about the joint), else None."""
    model = robot.model
    frames = [model.frames[robot.frame_id(f)] for f in spec.feet]
    tips = np.array([f.placement.translation for f in frames])
    radius = np.linalg.norm(tips, axis=1)
    joint = robot.joint_id(str(spec.spoke_joint))
    if any(f.parentJoint != joint for f in frames) or np.ptp(radius) > SPOKE_TOL * radius.max() \
            or model.joints[joint].shortname() != "JointModelRY":
        return None
    order = [spec.feet[k] for k in np.argsort(np.arctan2(tips[:, 0], -tips[:, 2]), kind="stable")]
    n = len(order)
    return {f: (order[k - 1], order[(k + 1) % n]) for k, f in enumerate(order)}


class Walker:
    """A sagittal walker on a slope: one-step simulation and the quotient return map.

    Args:
        robot: A walker with a sagittal base (prismatic joints along world x and z, ``spec.base``).
        slope: Slope angle in [rad], below pi/4 in size.
        spec: Its `WalkerSpec` (by default inferred by `walker_spec`).
        options: Integrator and event options (`SimulationOptions`; ``GAIT_OPTIONS`` if None).
        rtol: Shorthand replacing ``options.rtol``.
        atol: Shorthand replacing ``options.atol``.

    Raises:
        InvalidInputError: a bad slope, spec or options, or a robot whose walker cannot be inferred.
        UnknownNameError: a joint of ``spec`` the robot does not have.
    """

    def __init__(self, robot: Robot, slope: float, spec: WalkerSpec | None = None, *,
                 options: SimulationOptions | None = None, rtol: float | None = None,
                 atol: float | None = None) -> None:
        slope = inputs.real(slope, "slope", low=-math.pi / 4, high=math.pi / 4, low_open=True, high_open=True)
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a Robot, got {type(robot).__name__}")
        if spec is not None and not isinstance(spec, WalkerSpec):
            raise InvalidInputError(f"spec must be a WalkerSpec (bi.gait.walker_spec(robot)), "
                                    f"got {type(spec).__name__}")
        self.robot, self.slope, self.spec = robot, slope, spec or walker_spec(robot)
        self.options = resolve(options, GAIT_OPTIONS, rtol=rtol, atol=atol)
        self.normal, self.tangent = slope_frame(self.slope)
        model, spec = robot.model, self.spec
        for name in (*spec.base, *(n for pair in spec.swap for n in pair), *spec.infinitesimal,
                     *([spec.spoke_joint] if spec.spoke_joint else [])):
            robot.joint_id(name)  # UnknownNameError listing the joints
        for j, axis in zip(spec.base, ("PX", "PZ"), strict=True):
            if model.joints[robot.joint_id(j)].shortname() != f"JointModel{axis}":
                raise InvalidInputError(f"base joint {j!r} must be prismatic along world {axis[1].lower()}")
        self.base_v = [model.joints[robot.joint_id(n)].idx_v for n in spec.base]
        self.base_q = [model.joints[robot.joint_id(n)].idx_q for n in spec.base]
        self.shape_v = [i for i in range(model.nv) if i not in self.base_v]
        self.shape_q = [i for i in range(model.nq) if i not in self.base_q]
        self.contacts = {f: Contact(robot, f, "planar", normal=self.normal) for f in spec.feet}
        self.split = MassSplit(robot, spec.infinitesimal) if spec.stance == "minimal" else None
        self.locks = {k: JointLock(robot, k) for k in spec.knees}
        self._data = model.createData()
        self._frame_ids: dict[str, int] = {}
        self._fids = {f: robot.frame_id(f) for f in spec.feet}
        self._along_memo: list[tuple[bytes, dict[str, float]]] = []  # `_along` at the last two configurations
        self._stances: dict[tuple[str, ...], str | None] = {}  # `strikes`: the stance foot of each contact set
        self._neighbours = _neighbours(robot, spec) if spec.spoke_joint else None
        self._resets: dict[bool, tuple[Reset, ...]] = {}  # `resets`, by ``terminal``

    @property
    def rtol(self) -> float:
        """The integrator's relative tolerance (``options.rtol``)."""
        return self.options.rtol

    @property
    def atol(self) -> float:
        """The integrator's absolute tolerance (``options.atol``)."""
        return self.options.atol

    # --------------------------------------------------------------- geometry
    def foot(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position of a foot (3,) [m]."""
        fid = self._frame_ids.get(frame)
        if fid is None:
            fid = self._frame_ids[frame] = self.robot.frame_id(frame)
        pin.forwardKinematics(self.robot.model, self._data, q)
        return pin.updateFramePlacement(self.robot.model, self._data, fid).translation.copy()

    def lift(self, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full (q, v) from the shape (q_s, v_s) with ``feet[0]`` pinned at the origin (a continuous joint's
        (cos, sin) is normalised, so Newton's steps off its circle land back on it)."""
        nqs = len(self.shape_q)
        q = np.zeros(self.robot.model.nq)
        q[self.shape_q] = shape[:nqs]
        if self.robot.model.nq != self.robot.model.nv:
            q = pin.normalize(self.robot.model, q)
        p = self.foot(q, self.spec.feet[0])
        q[self.base_q] -= p[[0, 2]]
        v = np.zeros(self.robot.model.nv)
        v[self.shape_v] = shape[nqs:]
        J = self._foot_jacobian(q, self.spec.feet[0])
        v[self.base_v] = -np.linalg.solve(J[:, self.base_v], J[:, self.shape_v] @ v[self.shape_v])
        return q, v

    def reduce(self, q: np.ndarray, v: np.ndarray, stance: str) -> np.ndarray:
        """The shape of (q, v) after the symmetries map ``stance`` to ``feet[0]`` (slope translation implied)."""
        q, v = q.copy(), v.copy()
        model = self.robot.model
        if self.spec.swap and stance != self.spec.feet[0]:
            for a, b in self.spec.swap:
                ja, jb = model.joints[self.robot.joint_id(a)], model.joints[self.robot.joint_id(b)]
                q[ja.idx_q], q[jb.idx_q] = q[jb.idx_q], q[ja.idx_q]
                v[ja.idx_v], v[jb.idx_v] = v[jb.idx_v], v[ja.idx_v]
        if self.spec.spoke_joint and stance != self.spec.feet[0]:
            # turn the wheel by whole spokes so that feet[0] lies where ``stance`` is (the least such turn)
            iq = model.joints[self.robot.joint_id(self.spec.spoke_joint)].idx_q
            n, target = len(self.spec.feet), self.foot(q, stance)
            best = None
            for m in range(-(n // 2), n - n // 2):
                trial = q.copy()
                trial[iq] += 2 * math.pi * m / n
                miss = float(np.linalg.norm(self.foot(trial, self.spec.feet[0]) - target))
                if best is None or miss < best[0]:
                    best = (miss, trial)
            q = best[1] if best is not None else q
        return np.concatenate([q[self.shape_q], v[self.shape_v]])

    def _foot_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return self.contacts[frame].jacobian(data)

    # --------------------------------------------------------------- one step
    def strikes(self, q: np.ndarray, frames: tuple[str, ...], foot: str) -> bool:
        """Whether ``foot`` may strike at q with ``frames`` in contact: it is not in contact, and it is
        ``clearance`` ahead of the stance foot along the slope (in flight, with no stance foot, it always may).

        On a wheel whose spoke tips lie on one circle about the spoke joint (a convex polygon) only the two
        spokes next to the stance spoke can: the polygon pivoting on one vertex meets the slope first along an
        edge from it, so the other spokes' guards are not watched (`_neighbours`).
        """
        if not self.may_strike(frames, foot):
            return False
        stance = self._stances[frames]
        if stance is None:
            return True
        kept = self._along_at(q)
        return self._along(q, foot, kept) - self._along(q, stance, kept) > self.spec.clearance

    def may_strike(self, frames: tuple[str, ...], foot: str) -> bool:
        """The part of `strikes` that ``frames`` alone decides (its strike's `Reset.modes`): ``foot`` is not in
        contact, and on a wheel it is a spoke next to the stance spoke."""
        if foot in frames:
            return False
        if frames not in self._stances:  # the contact set's stance foot, kept per set
            self._stances[frames] = next((f for f in frames if f in self.contacts), None)
        stance = self._stances[frames]
        return stance is None or self._neighbours is None or foot in self._neighbours[stance]

    def _along_at(self, q: np.ndarray) -> dict[str, float]:
        """The feet's positions along the slope kept for q (by its bytes; the last two configurations are kept:
        `strikes` is asked at a step's start and end, in turn), an empty dict for a new q."""
        raw = q.tobytes()
        for seen, kept in self._along_memo:
            if seen == raw:
                return kept
        kept = {}
        self._along_memo = [(raw, kept), *self._along_memo[:1]]
        return kept

    def _along(self, q: np.ndarray, foot: str, kept: dict[str, float]) -> float:
        """``foot``'s position along the slope, t . p(q) [m], from the guards' shared kinematics pass at q
        (`bundleimpact.hybrid.guards.shared`), kept in ``kept`` (`_along_at`): only the feet asked for computed."""
        x = kept.get(foot)
        if x is None:
            data = shared(self.robot).placements(q)
            p = pin.updateFramePlacement(self.robot.model, data, self._fids[foot]).translation
            x = kept[foot] = float(self.tangent[0]) * float(p[0]) + float(self.tangent[2]) * float(p[2])
        return x  # t = (cos, 0, -sin): no y component

    def resets(self, *, terminal: bool = True) -> list[Reset]:
        """One plastic strike per foot, in ``spec.feet`` order (so an event's ``guard_index`` is its foot's
        index there): it pins the foot, releases the others, and fires while `strikes` holds. Built once per
        ``terminal`` and kept (a walker's strikes do not change; every `step` asks for them)."""
        kept = self._resets.get(bool(terminal))
        if kept is not None:
            return list(kept)
        out = []
        for f in self.spec.feet:
            guard = FrameGuard(self.robot, f, self.normal, 0.0)
            others = [g for g in self.spec.feet if g != f]

            def when(q: np.ndarray, frames: tuple[str, ...], f: str = f) -> bool:
                return self.strikes(q, frames, f)

            def modes(frames: tuple[str, ...], f: str = f) -> bool:
                return self.may_strike(frames, f)

            impact = None if self.split is None else \
                PinnedStrike(self.robot, [self.contacts[f]], self.split, self.options.backend)
            out.append(Reset(guard, impact=impact, add=[self.contacts[f]], remove=others, when=when,
                             terminal=terminal, modes=modes))
        for knee, lock in self.locks.items():  # knee strikes, after the feet (guard_index >= len(feet))
            assert self.split is not None  # knees need stance="minimal" (WalkerSpec)
            out.append(Reset(JointGuard(self.robot, knee, lock.value),
                             impact=PinnedStrike(self.robot, [lock], self.split, self.options.backend), add=[lock]))
        self._resets[bool(terminal)] = tuple(out)
        return list(out)

    def stance_contacts(self, q: np.ndarray, stance: str) -> list[Contact]:
        """The contacts at the start of a step: the stance foot, and its knee's latch if that knee is within
        KNEE_LOCK_TOL of its stop (the swing knee starts free)."""
        out: list[Contact] = [self.contacts[stance]]
        if self.locks:
            lock = self.locks[self.spec.knees[self.spec.feet.index(stance)]]
            if q[self.robot.model.joints[lock.joint_id].idx_q] - lock.value <= KNEE_LOCK_TOL:
                out.append(lock)
        return out

    def strike_foot(self, event: ImpactEvent) -> str:
        """The foot that struck in ``event`` (an impact of a run of `step` or `walk`).

        Raises:
            InvalidInputError: not a strike (a lift-off).
        """
        if not 0 <= event.guard_index < len(self.spec.feet) or event.kind != "impact":
            raise InvalidInputError(f"event {event.kind} on {event.name!r} at t = {event.time:.6g} s is not a foot "
                                    "strike")
        return self.spec.feet[event.guard_index]

    def step(self, q: np.ndarray, v: np.ndarray, stance: str, *, t_max: float = 10.0,
             control: Callable | None = None, bundle: Bundle | None = None) -> SimulationResult:
        """Simulate from (q, v) with ``stance`` pinned until the next foot strike (or t_max).

        Raises:
            UnknownNameError: ``stance`` is not one of the feet.
        """
        stance = inputs.choice(stance, self.spec.feet, "foot")
        q = self.robot.check_q(q)
        return self._simulate(q, v, t_max, self.stance_contacts(q, stance), self.resets(), control, bundle,
                              self.options)

    def walk(self, shape: np.ndarray, *, steps: int, control: Callable | None = None,
             bundle: Bundle | None = None, t_max: float | None = None) -> SimulationResult:
        """Walk ``steps`` steps in world coordinates (no quotient) from the shape, ``feet[0]`` in stance.

        Every foot has a strike reset that pins it and releases the stance foot, so the run
        is one hybrid trajectory (for playback and plots); it stops at the strike after the
        ``steps``-th (not applied: the impact cap). A kneed walker's latches change at the steps'
        boundaries (the old stance knee is released just after the heel strike), so its walk is
        ``steps`` runs of `step` joined end to end, each strike applied (status "finished").

        Raises:
            InvalidInputError: ``steps`` is not a positive integer.
        """
        steps = inputs.count(steps, "steps")
        q, v = self.lift(shape)
        if not self.locks:
            return self._simulate(q, v, t_max or 10.0 * steps, self.stance_contacts(q, self.spec.feet[0]),
                                  self.resets(terminal=False), control, bundle, self.options.replace(max_impacts=steps))
        return self._walk_in_steps(q, v, steps, control, bundle, t_max or 10.0 * steps)

    def _walk_in_steps(self, q: np.ndarray, v: np.ndarray, steps: int, control: Callable | None,
                       bundle: Bundle | None, t_max: float) -> SimulationResult:
        """`walk` for a kneed walker: `step` after `step` in world coordinates, the runs joined."""
        stance, t0, parts = self.spec.feet[0], 0.0, []
        for _ in range(steps):
            run = self._simulate(q, v, t_max - t0, self.stance_contacts(q, stance), self.resets(), control, bundle,
                                 self.options, t0=t0)
            parts.append(run)
            strikes = [e for e in run.impacts if 0 <= e.guard_index < len(self.spec.feet)]
            if run.status != "finished" or not strikes or run.t_final >= t_max:
                break
            stance, t0, q, v = self.strike_foot(strikes[-1]), run.t_final, run.q[-1], run.v[-1]
        last = parts[-1]
        return SimulationResult(self.robot, np.concatenate([p.t for p in parts]),
                                np.concatenate([p.q for p in parts]), np.concatenate([p.v for p in parts]),
                                [e for p in parts for e in p.events], last.status, last.message, last.zeno_time,
                                sum(p.aba_calls for p in parts), [s for p in parts for s in p.steps])

    def _simulate(self, q: np.ndarray, v: np.ndarray, t_final: float, contacts: list[Contact], resets: list[Reset],
                  control: Callable | None, bundle: Bundle | None, options: SimulationOptions,
                  t0: float = 0.0) -> SimulationResult:
        """`bundleimpact.hybrid.simulate` over ``t_final`` from t0, or its event loop on the null-space flow for
        ``stance="minimal"``."""
        if self.split is None:
            return simulate(self.robot, q, v, t_final=t0 + t_final, contacts=contacts, guards=resets,
                            control=control, bundle=bundle, options=options, t0=t0)
        q, v = self.robot.check_q(q), self.robot.check_v(v)
        t_final = inputs.positive(t_final, "t_max")
        if control is not None and not callable(control):
            raise InvalidInputError(f"control must be a callable tau(t, q, v), got {type(control).__name__}")
        if bundle is not None and not (isinstance(bundle, Bundle) and bundle.robot is self.robot):
            raise InvalidInputError(f"bundle must be a Bundle of this robot ({self.robot.name}), got {bundle!r}")
        return simulate_pinned(self.robot, self.split, q, v, t_final=t0 + t_final, resets=resets, contacts=contacts,
                               options=options, bundle=bundle, control=control, t0=t0)

    def slope_group(self) -> SymmetryGroup:
        r"""The slope translation :math:`s \mapsto (x, z) + s\,(\cos\gamma, -\sin\gamma)` as a joint group.

        It leaves the kinetic energy and the slope invariant; gravity changes the
        potential by :math:`-M g s \sin\gamma`, so its momentum (along the slope) is
        not conserved by the flow, yet the hybrid system is equivariant under it.
        """
        V = np.zeros((self.robot.model.nv, 1))
        V[self.base_v, 0] = (self.tangent[0], self.tangent[2])
        return SymmetryGroup(self.robot, np.zeros((6, 1)), V, ["slope"], [False])

    def slope_bundle(self) -> Bundle:
        """The bundle of `slope_group` (its gravity warning silenced: the break is the slope's, by design)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotASymmetryWarning)
            return Bundle(self.robot, self.slope_group())

    def return_map(self, shape: np.ndarray) -> tuple[np.ndarray, SimulationResult]:
        """P(shape) and the step's run.

        Raises:
            BundleImpactError: the step did not end with a foot strike (fall, lift-off or slip of the stance foot,
                timeout).
        """
        q, v = self.lift(shape)
        run = self.step(q, v, self.spec.feet[0])
        strikes = run.impacts
        n = len(self.spec.feet)
        if (run.status != "finished" or not strikes or not 0 <= strikes[-1].guard_index < n
                or any(e.kind in ("lift-off", "slip") and e.name in self.contacts for e in run.events)):  # the map
            # is the pinned stance's: a stance foot that lifts or slides (Coulomb sliding, hybrid._sliding) left it
            raise BundleImpactError(f"the step did not end in a foot strike: {run.status}: {run.message}")
        return self.reduce(run.q[-1], run.v[-1], self.strike_foot(strikes[-1])), run
