"""Random kinematic trees for property tests: random joints, placements and inertias."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import bundleimpact as bi

_JOINTS = (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ, pin.JointModelPX, pin.JointModelRUBZ,
           pin.JointModelPY)


def random_tree(rng: np.random.Generator, n_links: int = 6, root: str = "free-flyer") -> bi.Robot:
    """A robot with ``n_links`` bodies on random 1-DoF joints, each attached to a random earlier body.

    Inertias are random and positive definite (``pin.Inertia.Random`` is not
    seeded by numpy, so the inertia is built from numpy draws instead).
    """
    model = pin.Model()
    parents = [0]
    if root == "free-flyer":
        jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
        model.appendBodyToJoint(jid, _inertia(rng), pin.SE3.Identity())
        model.addJointFrame(jid)
        parents = [jid]
    # a random tree (parent of body i among bodies < i, -1 the root), then added depth first:
    # pinocchio's algorithms expect every subtree to be a contiguous range of joint indices
    tree_parent = [int(rng.integers(-1, i)) for i in range(n_links)]
    children: dict[int, list[int]] = {}
    for i, p in enumerate(tree_parent):
        children.setdefault(p, []).append(i)
    stack = [(c, parents[0]) for c in reversed(children.get(-1, []))]
    while stack:
        i, parent = stack.pop()
        joint = _JOINTS[int(rng.integers(len(_JOINTS)))]()
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.5, 0.5, size=3))
        jid = model.addJoint(parent, joint, placement, f"j{i}")
        model.appendBodyToJoint(jid, _inertia(rng), pin.SE3.Identity())
        model.addJointFrame(jid)
        model.addBodyFrame(f"link{i}", jid, pin.SE3.Identity(), len(model.frames) - 1)
        stack.extend((c, jid) for c in reversed(children.get(i, [])))
    model.lowerPositionLimit[:] = np.where(np.isinf(model.lowerPositionLimit), -1.0, model.lowerPositionLimit)
    model.upperPositionLimit[:] = np.where(np.isinf(model.upperPositionLimit), 1.0, model.upperPositionLimit)
    return bi.Robot(f"tree{n_links}", model, root)


def _inertia(rng: np.random.Generator) -> pin.Inertia:
    mass = float(rng.uniform(0.5, 3.0))
    lever = rng.uniform(-0.2, 0.2, size=3)
    A = rng.normal(size=(3, 3))
    return pin.Inertia(mass, lever, A @ A.T * 0.05 + 0.01 * np.eye(3))
