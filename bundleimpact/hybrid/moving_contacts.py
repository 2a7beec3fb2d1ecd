r"""Contacts made on a moving surface: a foot on a treadmill belt, a block resting on a vibrating table.

A `MovingContact` pins a frame to a point of a `bundleimpact.hybrid.moving.MovingPlane`, which
translates with o(t) (its normal fixed). The anchor rides the surface: made at time :math:`t_c` where
the frame is at :math:`p_c`, it is at :math:`p_c + o(t) - o(t_c)` at t, so in the pinned rows

.. math::
    J v = w(t) := \dot o(t), \qquad J a + \dot J v = \ddot o(t),

i.e. the drift given to pinocchio's ``forwardDynamics`` (:math:`J a + \gamma = 0`) is
:math:`\gamma = \dot J v - \ddot o`. The force complementarity sees the acceleration relative to the
surface (a block leaves a table when the table falls faster than gravity), and a strike on the moving
plane that makes such a contact is plastic in the **relative** velocity: `relative_offset` gives a
velocity :math:`v_s` with :math:`J v_s = w` in every candidate's rows, and the impulse problem is solved
on :math:`v - v_s` (impulses are unchanged by the shift, :math:`M(v^+ - v^-) = J^T\Lambda`).

Besides the kinds of `Contact` ("point", "planar", "flat"; the angular rows of a "flat" contact are at
rest, the plane does not turn), ``kind="normal"`` pins the normal row alone, :math:`n^T J_{lin}`: a
frictionless contact, for a robot that only moves along the normal (a block on a vertical rail).

The contact reads the time from ``time`` (`set_time`), which the hybrid simulation sets at each
dynamics evaluation and each event.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import DEFAULT_FRICTION, KINDS, Contact
from bundleimpact.hybrid.moving import MovingPlane
from bundleimpact.robot import Robot

MOVING_KINDS = (*KINDS, "normal")
"""The kinds of a `MovingContact`: those of `Contact`, and "normal" (the normal row alone)."""


class MovingContact(Contact):
    r"""A frame pinned to a point of a moving plane: :math:`J v = \dot o(t)` in its rows.

    Args:
        surface: The `MovingPlane` (its motion must give the acceleration: ``motion(t) -> (o, o', o'')``;
            `VibratingTable` does). Its frame is the contact's unless ``frame`` is given.
        kind: "point", "planar", "flat" or "normal" (``MOVING_KINDS``).
        frame: The frame pinned (default the plane's own frame); its origin is the contact point.
        friction: Coulomb coefficient mu >= 0, or None to stick (unused for "normal": it has no tangent rows).

    Attributes:
        time: The time [s] at which the surface is read (set by the simulation).

    Raises:
        UnknownNameError: no such frame, or an unknown kind; lists the valid ones.
        InvalidInputError: not a `MovingPlane` (or one whose motion gives no acceleration), a plane whose guarded
            point is not its frame's origin (the contact pins a frame origin: put a frame there), or a bad
            friction coefficient.
    """

    moving = True

    def __init__(self, surface: MovingPlane, kind: str = "point", *, frame: str | None = None,
                 friction: float | None = DEFAULT_FRICTION) -> None:
        if not isinstance(surface, MovingPlane):
            raise InvalidInputError(f"MovingContact needs a MovingPlane (or VibratingTable), got "
                                    f"{type(surface).__name__}")
        kind = inputs.choice(kind, MOVING_KINDS, "contact kind")
        frame = surface.frame if frame is None else frame
        if not isinstance(frame, str):
            raise InvalidInputError(f"frame must be a frame name, got {type(frame).__name__}")
        if frame == surface.frame and np.any(surface.point != 0.0):
            raise InvalidInputError(f"the plane guards the point {surface.point} of frame {frame!r}, a contact pins a "
                                    "frame origin: add a frame at that point")
        super().__init__(surface.robot, frame, "point" if kind == "normal" else kind, normal=surface.normal,
                         friction=friction)
        surface.acceleration(0.0)  # a plane without an acceleration is refused here, not mid-run
        self.surface, self.time = surface, 0.0
        if kind == "normal":  # one row, n . (linear velocity): a frictionless contact
            self.kind, self.rows, self.dim = "normal", (0,), 1
            self.normal_row, self.friction = np.ones(1), None  # no tangent rows: no cone
            self._force_rows = [0]
        self._n = surface.normal

    def __repr__(self) -> str:
        return f"MovingContact({self.frame!r}, {self.kind!r}, on {self.surface.name!r})"

    def set_time(self, t: float) -> None:
        """Read the surface at time t [s] from now on."""
        self.time = t

    def _rows(self, linear: np.ndarray) -> np.ndarray:
        """A world linear vector (3,) in this contact's rows (the angular ones zero)."""
        if self.kind == "normal":
            return np.array([self._n.dot(linear)])
        return np.concatenate([linear, np.zeros(3)])[self._take]

    def velocity(self) -> np.ndarray:
        r""":math:`J v` of a contact at rest on the surface at ``time`` (dim,): the plane's velocity in the rows."""
        return self._rows(self.surface.motion(self.time)[1])

    def jacobian(self, data: pin.Data) -> np.ndarray:
        if self.kind != "normal":
            return super().jacobian(data)
        J = pin.getFrameJacobian(self.robot.model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        return self._n.dot(J.reshape(6, self.robot.model.nv)[:3])[None, :]  # a (6,) array when nv = 1

    def drift(self, data: pin.Data) -> np.ndarray:
        r""":math:`\dot J v - \ddot o(t)` (dim,); needs ``forwardKinematics(q, v, 0)`` on ``data``."""
        a = pin.getFrameClassicalAcceleration(self.robot.model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        acc = self.surface.acceleration(self.time)
        return self._rows(a.linear - acc) if self.kind == "normal" else a.vector[self._take] - self._rows(acc)

    def anchor(self, data: pin.Data) -> pin.SE3:
        """The anchor in the surface's coordinates: the frame's placement on ``data`` moved by -o(time)."""
        oMf = data.oMf[self.frame_id].copy()
        oMf.translation = oMf.translation - self.surface.motion(self.time)[0]
        return oMf

    def residual(self, data: pin.Data, anchor: pin.SE3) -> np.ndarray:
        """How far the frame is from its anchor carried to ``time`` (``anchor`` as the method ``anchor`` gives it)."""
        moved = anchor.copy()
        moved.translation = anchor.translation + self.surface.motion(self.time)[0]
        if self.kind == "normal":
            return np.array([self._n.dot(data.oMf[self.frame_id].translation - moved.translation)])
        return super().residual(data, moved)

    def world_wrench(self, force: np.ndarray) -> np.ndarray:
        if self.kind != "normal":
            return super().world_wrench(force)
        return np.concatenate([float(np.asarray(force).reshape(-1)[0]) * self._n, np.zeros(3)])


def set_time(contacts: Sequence[Contact], t: float) -> None:
    """Set the time of every `MovingContact` among ``contacts``."""
    for c in contacts:
        if getattr(c, "moving", False):
            c.set_time(t)  # type: ignore[attr-defined]


def velocities(contacts: Sequence[Contact]) -> np.ndarray:
    """The stacked :math:`J v` of contacts at rest on their surfaces (zeros for world contacts)."""
    return np.concatenate([c.velocity() if getattr(c, "moving", False) else np.zeros(c.dim)  # type: ignore[attr-defined]
                           for c in contacts]) if contacts else np.zeros(0)


def relative_offset(robot: Robot, data: pin.Data, q: np.ndarray, contacts: Sequence[Contact], t: float) -> np.ndarray:
    r"""A velocity :math:`v_s` (nv,) with :math:`J_c v_s = w_c(t)` for every contact (minimum norm; zeros without
    moving ones): the impulse problem solved on :math:`v - v_s` is plastic relative to the surfaces.

    Sets the time of the moving contacts among ``contacts`` to t.
    """
    if not any(getattr(c, "moving", False) for c in contacts):
        return np.zeros(robot.model.nv)
    set_time(contacts, t)
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    J = np.vstack([c.jacobian(data) for c in contacts])
    return np.linalg.lstsq(J, velocities(contacts), rcond=None)[0]
