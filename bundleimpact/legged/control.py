r"""Controllers as an input of `bundleimpact.simulate`: the control protocol and a joint PD around a posture.

**The protocol.** A control is a callable returning the generalized torques :math:`\tau` (nv,) in
[N m] / [N], in pinocchio's tangent coordinates (zero on the unactuated root joint is the caller's
promise; `JointPD` keeps it). It takes either

- ``control(t, q, v)``: time [s], configuration (nq,), velocity (nv,); or
- ``control(t, q, v, contacts)``: the same and the tuple of the frame names of the contacts active
  at that evaluation (empty in flight), so a controller can switch on its stance set.

`simulate` decides which form by the number of required positional parameters (3 or 4) once, at the
start, and refuses any other signature, or an output that is not nv finite numbers, in one line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError, UnknownNameError
from bundleimpact.hybrid.contacts import KINDS, Contact
from bundleimpact.robot import Robot

__all__ = ["JointPD", "actuated_dofs"]


def actuated_dofs(robot: Robot) -> np.ndarray:
    """Indices of the tangent coordinates driven by motors: every one but a free-flyer root's six."""
    model = robot.model
    start = 6 if model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer" else 0
    return np.arange(start, model.nv)


def _per_joint(x: Any, robot: Robot, dofs: np.ndarray, what: str, *, allow_inf: bool = False) -> np.ndarray:
    """A gain (or limit) as one value >= 0 per actuated dof: a number, an array (n_actuated,), or {joint: value}.

    Raises:
        InvalidInputError: negative, non-finite (``math.inf`` is accepted where ``allow_inf``), the wrong
            shape, a root or missing joint in the mapping.
        UnknownNameError: a joint name of the mapping that does not exist.
    """
    model, n = robot.model, len(dofs)
    if isinstance(x, Mapping):
        out = np.full(n, math.nan)
        actuated = [model.names[j] for j in range(1, model.njoints)
                    if ((dofs >= model.idx_vs[j]) & (dofs < model.idx_vs[j] + model.nvs[j])).any()]
        for name, value in x.items():
            if not (isinstance(name, str) and model.existJointName(name)):  # the names a mapping takes: actuated
                raise UnknownNameError("actuated joint", str(name), actuated)
            j = robot.joint_id(name)
            cols = np.flatnonzero((dofs >= model.idx_vs[j]) & (dofs < model.idx_vs[j] + model.nvs[j]))
            if not len(cols):
                raise InvalidInputError(f"{what}: joint {name!r} is not actuated (the root joint carries no torque)")
            out[cols] = inputs.real(value, f"{what}[{name!r}]", low=0.0, finite=not allow_inf)
        if np.isnan(out).any():
            missing = sorted({model.names[j] for j in range(1, model.njoints) for k in np.flatnonzero(np.isnan(out))
                              if model.idx_vs[j] <= dofs[k] < model.idx_vs[j] + model.nvs[j]})
            raise InvalidInputError(f"{what} as a mapping must give every actuated joint; missing {missing}")
        return out
    if not isinstance(x, np.ndarray | list | tuple):
        return np.full(n, inputs.real(x, what, low=0.0, finite=not allow_inf))
    finite = np.where(np.isposinf(np.asarray(x, dtype=float)), 0.0, x) if allow_inf and _floats(x) else x
    try:
        inputs.vector(finite, n, what)
    except InvalidInputError as err:
        raise InvalidInputError(f"{err} (one value per actuated dof, a number, or {{joint: value}})") from None
    a = np.asarray(x, dtype=float)
    if (a < 0).any():
        raise InvalidInputError(f"{what} must be >= 0, got {a.min():g} at actuated dof {int(a.argmin())}")
    return a


def _floats(x: Any) -> bool:
    """Whether ``x`` converts to a float array (so +inf entries can be told apart)."""
    try:
        return np.asarray(x).dtype.kind in "iuf"
    except (TypeError, ValueError):
        return False


class JointPD:
    r"""Joint-space PD towards a posture, with torque limits and an optional gravity feed-forward.

    .. math::
        \tau_a = \mathrm{clip}\big(K_p\,(q_{ref} \ominus q)_a - K_d\,(v - v_{ref})_a + g_a(q),\;
        -\tau_{max}, \tau_{max}\big), \qquad \tau_{root} = 0,

    with :math:`q_{ref} \ominus q` = ``pin.difference(q, q_ref)`` (so continuous joints and the
    free-flyer wrap correctly), :math:`g(q)` pinocchio's generalized gravity (when ``gravity``) and
    the actuated rows a (every dof but a free-flyer root's).

    Called with the active contacts (the 4-argument protocol, which `simulate` uses since ``__call__``
    accepts them), the gravity feed-forward of a free-flyer robot is contact-consistent: the weight is
    carried by the active contacts with the least-norm forces :math:`f` solving the root rows
    :math:`J_{c,root}^T f = g_{root}(q)`, and :math:`\tau_{ff} = g_a(q) - J_{c,a}^T f` (the static
    torques of a robot standing on those contacts). In flight (no active contact) it is zero: a falling
    robot holds its posture without torque. Called with three arguments (contacts unknown) it is
    :math:`g_a(q)`, the torques that hold the limbs of a fixed base.

    Args:
        robot: The robot.
        q_ref: The posture (nq,), e.g. ``robot.q0`` (the SRDF "standing" pose of the catalog's robots).
        kp: Stiffness [N m / rad]: a number, one per actuated dof, or {joint name: value}, each >= 0.
        kd: Damping [N m s / rad], in the same forms.
        torque_limit: |tau| bound [N m] per actuated dof (a number, an array, a mapping; ``math.inf``
            for none); None takes the URDF's ``effort`` limits (``model.effortLimit``; a zero or
            missing limit means none).
        gravity: Add the gravity torques (feed-forward; contact-consistent when the contacts are known).
        contact_kind: Contact kind ("point", "planar", "flat") of the frames the simulation reports active.

    Raises:
        InvalidInputError: q_ref off the manifold, a negative or non-finite gain, the wrong shape.
        UnknownNameError: a joint name in a mapping that does not exist.
    """

    def __init__(self, robot: Robot, q_ref: Any, kp: Any, kd: Any, *, torque_limit: Any = None,
                 gravity: bool = False, contact_kind: str = "point") -> None:
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a bundleimpact Robot (bi.load), got {type(robot).__name__}")
        self.robot = robot
        self.q_ref = robot.check_q(q_ref).copy()
        self.q_ref.setflags(write=False)
        self.dofs = actuated_dofs(robot)
        self.kp = _per_joint(kp, robot, self.dofs, "kp")
        self.kd = _per_joint(kd, robot, self.dofs, "kd")
        if torque_limit is None:
            urdf = np.array(robot.model.effortLimit)[self.dofs]
            self.torque_limit = np.where((urdf > 0) & np.isfinite(urdf), urdf, math.inf)
        else:
            self.torque_limit = _per_joint(torque_limit, robot, self.dofs, "torque_limit", allow_inf=True)
            if (self.torque_limit == 0).any():
                raise InvalidInputError("torque_limit must be > 0 (math.inf for no limit)")
        self.gravity = inputs.flag(gravity, "gravity")
        self.contact_kind = inputs.choice(contact_kind, KINDS, "contact kind")
        self._contacts: dict[str, Contact] = {}
        self._data = robot.model.createData()
        self._tau = np.zeros(robot.model.nv)

    def __repr__(self) -> str:
        return (f"JointPD({self.robot.name}, kp={_short(self.kp)}, kd={_short(self.kd)}, "
                f"torque_limit={_short(self.torque_limit)}, gravity={self.gravity})")

    def torque(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray | None = None,
               contacts: Sequence[str] | None = None) -> np.ndarray:
        """The PD law towards (q_ref, v_ref) at (q, v) (nv,), clipped; ``v_ref`` None is zero; ``contacts`` the
        active contact frames (for the contact-consistent gravity feed-forward)."""
        model, a = self.robot.model, self.dofs
        err = pin.difference(model, q, q_ref)[a]
        dv = v[a] if v_ref is None else v[a] - v_ref[a]
        t = self.kp * err - self.kd * dv
        if self.gravity:
            t = t + self.feed_forward(q, contacts)
        tau = np.zeros(model.nv)
        tau[a] = np.clip(t, -self.torque_limit, self.torque_limit)
        return tau

    def feed_forward(self, q: np.ndarray, contacts: Sequence[str] | None = None) -> np.ndarray:
        """The gravity feed-forward on the actuated dofs at q, carried by ``contacts`` (frame names; none: in
        flight, zero for a free-flyer) or, with contacts None (unknown), g_a(q)."""
        model, data, a = self.robot.model, self._data, self.dofs
        if contacts is not None and not len(contacts) and a[0]:
            return np.zeros(len(a))
        g = pin.computeGeneralizedGravity(model, data, q)
        if not contacts or not a[0]:
            return g[a]
        for f in contacts:
            if f not in self._contacts:
                self._contacts[f] = Contact(self.robot, f, self.contact_kind)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = np.vstack([self._contacts[f].jacobian(data) for f in contacts])
        force = np.linalg.lstsq(J[:, : a[0]].T, g[: a[0]], rcond=None)[0]
        return g[a] - J[:, a].T @ force

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, contacts: Sequence[str] | None = None) -> np.ndarray:
        """The torques (nv,) at (t, q, v) with the active contact frames: the control protocol."""
        return self.torque(q, v, self.q_ref, contacts=contacts)


def _short(x: np.ndarray) -> str:
    return f"{x[0]:g}" if len(x) and (x == x[0]).all() else np.array2string(x, precision=3)
