"""The `analyse` job: symmetries, the bundle at the reference pose, and natural guards classified."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact import _catalog as catalog
from bundleimpact import _inputs as inputs
from bundleimpact.bundle import Bundle
from bundleimpact.classify import Classification, classify
from bundleimpact.errors import BundleImpactError, InvalidInputError, NotASymmetryWarning, SingularLockedInertiaError
from bundleimpact.groups import one_dof_joints
from bundleimpact.hybrid.guards import FrameGuard, Guard, JointGuard
from bundleimpact.robot import Robot
from bundleimpact.symmetries import SymmetryAlgebra, find_symmetries
from bundleimpact.tolerances import GRADIENT_TOL

WORLD_LINKS = ("world", "world_link", "map", "odom", "ground")
"""Root link names that mean "this URDF attaches the robot to the world" (a fixed root is intended)."""

NO_SYMMETRY = "no symmetry: nothing to classify"
"""The reason given for every guard when the symmetry algebra is zero-dimensional."""


@dataclass(frozen=True)
class Analysis:
    """What `analyse` found for one robot.

    Attributes:
        robot: The robot.
        algebra: The symmetry algebra found.
        locked_inertia: Locked inertia at ``robot.q0`` (k, k), or None when k = 0 (or it is singular).
        guards: The natural guards, in order.
        reports: Their classifications (same order), or an error message each.
        notes: Hints for the reader, each one sentence (e.g. a fixed root on a robot that looks free), in the
            API's words (``load(..., root=...)``; the command line says them with its options, ``cli_words``).
    """

    robot: Robot
    algebra: SymmetryAlgebra
    locked_inertia: np.ndarray | None
    guards: list[Guard]
    reports: list[Classification | str]
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        """Plain Python types, for JSON."""
        r = self.robot
        return {
            "robot": r.name,
            "root": r.root,
            "nq": r.model.nq,
            "nv": r.model.nv,
            "reference_pose": r.default_pose or "neutral",
            "gravity": r.model.gravity.linear.tolist(),
            "notes": list(self.notes),
            "symmetry_algebra": {
                "dim": self.algebra.dim,
                "names": list(self.algebra.names),
                "candidates": list(self.algebra.candidates),
                "basis": self.algebra.basis.tolist(),
                "broken": {k: {"cause": c, "residual": v} for k, (c, v) in self.algebra.broken.items()},
                "massless_joints": list(self.algebra.massless),
            },
            "locked_inertia": None if self.locked_inertia is None else self.locked_inertia.tolist(),
            "guards": [
                rep.as_dict() if isinstance(rep, Classification) else {"guard": g.name, "error": rep}
                for g, rep in zip(self.guards, self.reports, strict=True)
            ],
        }


def floating_base_note(robot: Robot) -> str | None:
    """A hint when a fixed root was probably not meant: the URDF's root link is not a world link.

    A legged robot or a drone loaded from its URDF path gets a fixed root by default,
    which welds its base to the world (no symmetry can survive). Robots whose catalog
    entry is fixed (arms) get no hint.
    """
    if robot.root != "fixed" or robot.model.nframes < 2:
        return None
    source = (robot.source or {}).get("robot")
    entry = catalog.CATALOG.get(source) if isinstance(source, str) else None
    if entry is not None and entry.root == "fixed":
        return None
    root_link = robot.model.frames[1].name  # the root link's BODY frame, on the universe joint
    if root_link.lower() in WORLD_LINKS:
        return None
    if entry is not None:  # a catalog robot whose root is free, loaded fixed on purpose
        return (f"the root is fixed as asked (root='fixed'): {robot.name}'s base link {root_link!r} is "
                f"welded to the world; its catalog root is {entry.root}")
    return (f"the root link {root_link!r} is not attached to a world link, yet the root is fixed (welded to the "
            "world; the default for URDF paths): if the base is free (legged robot, humanoid, drone), try "
            "load(..., root='free-flyer')")


def inner_joints_note(robot: Robot) -> str | None:
    """A hint when joints of several DoFs sit inside the tree (a floating or planar joint below the root, a
    spherical joint): `find_symmetries` searches base twists and 1-DoF joint shifts only, so their symmetries
    (a free body's translations) are not in the algebra."""
    model = robot.model
    first = 1 if robot.root == "fixed" else 2
    inner = [model.names[j] for j in range(first, model.njoints) if model.joints[j].nv > 1]
    if not inner:
        return None
    shown = ", ".join(inner[:4]) + (f", ... ({len(inner)} joints)" if len(inner) > 4 else "")
    return (f"joint(s) {shown} move several DoFs inside the tree: their own symmetries are not searched (only the "
            "root's twists and 1-DoF joint shifts are), so the algebra may miss some")


def _moving_columns(robot: Robot, massless: tuple[str, ...]) -> np.ndarray:
    """Velocity indices of the joints that move mass, the free root excluded."""
    model, cols = robot.model, list[int]()
    for j in range(1, model.njoints):
        if (j == 1 and robot.root != "fixed") or model.names[j] in massless:
            continue
        cols += range(model.joints[j].idx_v, model.joints[j].idx_v + model.joints[j].nv)
    return np.array(cols, dtype=int)


def end_frames(robot: Robot, massless: tuple[str, ...] = ()) -> list[int]:
    """The frames ending the kinematic tree that move: feet, hands, end effectors.

    From each leaf joint, the last frame whose position changes along some joint (the
    free root excluded, massless joints excluded) at ``q0`` or at a random configuration;
    when none on that joint does (a wheel or a rotor spinning about its own origin, a
    massless finger), its parent joint's frames, and so on up to the root.

    Args:
        robot: The robot.
        massless: Names of joints that move no mass (`SymmetryAlgebra.massless`).

    Returns:
        Frame indices, each once, in tree order.
    """
    model, data = robot.model, robot.model.createData()
    cols = _moving_columns(robot, massless)
    if cols.size == 0:
        return []
    configurations = [np.array(robot.q0), robot.random_configuration(np.random.default_rng(0))]

    def moves(fid: int) -> bool:
        for q in configurations:
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, model.nv)
            if np.linalg.norm(J[:3, cols]) > GRADIENT_TOL:
                return True
        return False

    top = 1 if robot.root != "fixed" else 0
    out: list[int] = []
    for leaf in (j for j in range(1, model.njoints) if len(model.children[j]) == 0):
        j = leaf
        while j > top:
            found = None if model.names[j] in massless else next(
                (f for f in reversed(range(model.nframes)) if model.frames[f].parentJoint == j and moves(f)), None)
            if found is not None:
                if found not in out:
                    out.append(found)
                break
            j = model.parents[j]
    return out


def natural_guards(robot: Robot, algebra: SymmetryAlgebra, *, max_joints: int = 3, max_frames: int = 4) -> list[Guard]:
    """Joint-limit guards and the heights of the tree's end frames (feet, end effectors).

    Joint limits: the lower limit of the cyclic joints of the algebra first, then
    of other 1-DoF joints with finite limits (massless ones left out), ``max_joints``
    in all; a joint whose range is empty (``lower = upper``, a URDF's way of writing
    "no limits") has no limit to guard. End frames (see `end_frames`), lowest first, ``max_frames`` in all, each
    guarded by its height z in the standing pose: ``q0``, with a free-flyer's base
    lifted so that the lowest end frame stands at z = 0 (heights rounded to 1 um);
    a frame whose height no joint changes (an arm turning in the horizontal plane) has
    no height guard (`FrameGuard` refuses it).

    Raises:
        InvalidInputError: ``max_joints`` or ``max_frames`` not an integer >= 0.
    """
    max_joints = inputs.count(max_joints, "max_joints", minimum=0)
    max_frames = inputs.count(max_frames, "max_frames", minimum=0)
    model = robot.model
    joints = one_dof_joints(robot)
    cyclic = [n for n in algebra.names if n in joints]
    order = cyclic + [n for n in joints if n not in cyclic and n not in algebra.massless]
    guards: list[Guard] = []
    for name in order:
        if len(guards) >= max_joints:
            break
        joint = model.joints[robot.joint_id(name)]
        lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        # an empty range (lower = upper, a URDF's "no limits") has no stop: `Robot.random_configuration`
        if joint.nq == 1 and math.isfinite(lo) and abs(lo) < 1e6 and hi > lo:
            guards.append(JointGuard(robot, name, float(lo)))
    frames = end_frames(robot, algebra.massless) if max_frames else []
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array(robot.q0))
    heights = {f: float(data.oMf[f].translation[2]) for f in frames}
    ground = min(heights.values()) if heights and robot.root == "free-flyer" else 0.0
    joint_guards = len(guards)
    for f in sorted(frames, key=heights.__getitem__):
        if len(guards) - joint_guards >= max_frames:
            break
        height = round(heights[f] - ground, 6) + 0.0  # + 0.0: no "-0" in the name
        try:
            guards.append(FrameGuard(robot, model.frames[f].name, np.array([0.0, 0.0, 1.0]), height))
        except InvalidInputError:  # it moves, but never up or down: no surface of its height to classify
            continue
    return guards


def analyse(robot: Robot, *, max_joints: int = 3, max_frames: int = 4, samples: int = 6, seed: int = 0) -> Analysis:
    """Find the symmetry algebra, build its bundle and classify the natural guards.

    Args:
        robot: The robot.
        max_joints: Joint-limit guards to classify (>= 0).
        max_frames: End-frame height guards to classify (>= 0).
        samples: Points of each guard's surface to sample (>= 1).
        seed: Seed of every random draw (>= 0).

    Raises:
        InvalidInputError: an option of the wrong type or out of range.
    """
    samples = inputs.count(samples, "samples")
    seed = inputs.count(seed, "seed", minimum=0)
    algebra = find_symmetries(robot, seed=seed)
    guards = natural_guards(robot, algebra, max_joints=max_joints, max_frames=max_frames)
    notes = tuple(n for n in (floating_base_note(robot), inner_joints_note(robot)) if n)
    if algebra.group is None:
        return Analysis(robot, algebra, None, guards, [NO_SYMMETRY] * len(guards), notes)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotASymmetryWarning)
            bundle = Bundle(robot, algebra.group, seed=seed)
        locked = bundle.locked_inertia(np.array(robot.q0))
    except SingularLockedInertiaError:
        reason = ("no bundle: the locked inertia is singular at the reference pose (a direction of the algebra moves "
                  "no mass)")
        return Analysis(robot, algebra, None, guards, [reason] * len(guards), (*notes, reason))
    except BundleImpactError as exc:
        reason = f"no bundle: {_sentence(exc)}"
        return Analysis(robot, algebra, None, guards, [reason] * len(guards), (*notes, reason))
    reports: list[Classification | str] = []
    for guard in guards:
        try:
            reports.append(classify(bundle, guard, samples=samples, seed=seed))
        except BundleImpactError as exc:
            reports.append(_sentence(exc))
    return Analysis(robot, algebra, locked, guards, reports, notes)


def _sentence(exc: BaseException, limit: int = 240) -> str:
    """An error as one line of at most ``limit`` characters (its whitespace collapsed)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
