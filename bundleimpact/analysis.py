"""The `analyse` job: symmetries, the bundle at the reference pose, and natural guards classified."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact.bundle import Bundle
from bundleimpact.classify import Classification, classify
from bundleimpact.errors import BundleImpactError, NotASymmetryWarning
from bundleimpact.groups import one_dof_joints
from bundleimpact.guards import FrameGuard, Guard, JointGuard
from bundleimpact.robot import Robot
from bundleimpact.symmetries import SymmetryAlgebra, find_symmetries


@dataclass(frozen=True)
class Analysis:
    """What `analyse` found for one robot.

    Attributes:
        robot: The robot.
        algebra: The symmetry algebra found.
        locked_inertia: Locked inertia at ``robot.q0`` (k, k), or None when k = 0.
        guards: The natural guards, in order.
        reports: Their classifications (same order), or an error message each.
    """

    robot: Robot
    algebra: SymmetryAlgebra
    locked_inertia: np.ndarray | None
    guards: list[Guard]
    reports: list[Classification | str]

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


def natural_guards(robot: Robot, algebra: SymmetryAlgebra, *, max_joints: int = 3, max_frames: int = 4) -> list[Guard]:
    """Joint-limit guards and the heights of the tree's end frames (feet, end effectors).

    Joint limits: the lower limit of the cyclic joints of the algebra first, then
    of other 1-DoF joints with finite limits, ``max_joints`` in all. End frames:
    the last frame on each leaf joint, guarded by its height through ``q0``.
    """
    model = robot.model
    joints = one_dof_joints(robot)
    cyclic = [n for n in algebra.names if n in joints]
    order = cyclic + [n for n in joints if n not in cyclic and n not in algebra.massless]
    guards: list[Guard] = []
    for name in order:
        lo = model.lowerPositionLimit[model.joints[robot.joint_id(name)].idx_q]
        if len([g for g in guards if isinstance(g, JointGuard)]) >= max_joints:
            break
        if model.joints[robot.joint_id(name)].nq == 1 and math.isfinite(lo) and abs(lo) < 1e6:
            guards.append(JointGuard(robot, name, float(lo)))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array(robot.q0))
    leaves = [j for j in range(1, model.njoints) if len(model.children[j]) == 0]
    for j in leaves[:max_frames]:
        frames = [i for i, f in enumerate(model.frames) if f.parentJoint == j]
        if frames:
            fid = frames[-1]
            height = float(data.oMf[fid].translation[2])
            guards.append(FrameGuard(robot, model.frames[fid].name, [0.0, 0.0, 1.0], height))
    return guards


def analyse(robot: Robot, *, max_joints: int = 3, max_frames: int = 4, samples: int = 6, seed: int = 0) -> Analysis:
    """Find the symmetry algebra, build its bundle and classify the natural guards.

    Args:
        robot: The robot.
        max_joints: Joint-limit guards to classify.
        max_frames: End-frame height guards to classify.
        samples: Points of each guard's surface to sample.
        seed: Seed of every random draw.
    """
    algebra = find_symmetries(robot, seed=seed)
    guards = natural_guards(robot, algebra, max_joints=max_joints, max_frames=max_frames)
    if algebra.group is None:
        return Analysis(robot, algebra, None, guards, ["no symmetry: nothing to classify"] * len(guards))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotASymmetryWarning)
        bundle = Bundle(robot, algebra.group, seed=seed)
    reports: list[Classification | str] = []
    for guard in guards:
        try:
            reports.append(classify(bundle, guard, samples=samples, seed=seed))
        except BundleImpactError as exc:
            reports.append(str(exc))
    return Analysis(robot, algebra, bundle.locked_inertia(np.array(robot.q0)), guards, reports)
