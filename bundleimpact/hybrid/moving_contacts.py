r"""Contacts made on a moving surface: a foot on a treadmill belt, a block on a vibrating table or a rocking deck.

A `MovingContact` pins a frame to a material point of a moving plane: a
`bundleimpact.hybrid.moving.MovingPlane` (translating with o(t), its normal fixed) or a
`bundleimpact.hybrid.rigid_motion.RigidMotionPlane` (carried by a rigid motion :math:`X(t) = (o, R)` with
angular velocity :math:`\omega`). Made at time :math:`t_c` with the frame at :math:`X_c`, the anchor is the
placement :math:`X(t_c)^{-1}X_c` in the surface's coordinates, carried to :math:`X(t)\,X(t_c)^{-1}X_c` at t. In
the pinned (world-aligned) rows, with p the frame's origin and :math:`r = p - o`,

.. math::
    J_{lin} v = v_s(p) = \dot o + \omega\times r, \qquad J_{ang} v = \omega, \qquad
    J a + \dot J v = \tfrac{d}{dt}v_s(p) = \ddot o + \dot\omega\times r + \omega\times(\dot p - \dot o),

(on the constraint :math:`\dot p - \dot o = \omega\times r`: the Euler and centripetal terms) so the drift
given to pinocchio's ``forwardDynamics`` (:math:`J a + \gamma = 0`) is :math:`\gamma = \dot J v -
\tfrac{d}{dt}v_s`. The force complementarity sees the acceleration relative to the surface (a block leaves a
table when the table falls faster than gravity), and a strike on the moving plane that makes such a contact
is plastic in the **relative** velocity: `bundleimpact.hybrid.contacts.relative_offset` gives a velocity
:math:`v_s` with :math:`J v_s = w` in every candidate's rows, and the impulse problem is solved on
:math:`v - v_s` (impulses are unchanged by the shift, :math:`M(v^+ - v^-) = J^T\Lambda`).

Besides the kinds of `Contact` ("point", "planar", "flat"), ``kind="normal"`` pins the normal row alone,
:math:`n^T J_{lin}`: a frictionless contact, for a robot that only moves along the normal (a block on a
vertical rail), on a plane that does not turn.

The contact holds no clock: every method that depends on the surface's motion takes the time t [s] as an
argument (``drift(data, t=...)``, ``velocity(data, t)``, ``anchor(data, t=...)``, ``residual(data, anchor,
t=...)``), so one contact object serves any number of simulations at once. Its Jacobian rows do not depend on
t.

On a turning plane (a `RigidMotionPlane`) the contact is unilateral too, its normal turning with the plane: the
normal force is :math:`f_n = n(t)\cdot f` (f the force rows, world axes) and the Coulomb cone is
:math:`|f - f_n n(t)| \le \mu f_n`, the tangent plane turning with the deck (`normal_row_at`,
`normal_force_at`, `cone_margin_at`; the flow watches both at each stage's time: `bundleimpact.hybrid._flow`).
The contact is released (lift-off) where :math:`f_n` reaches zero, and a strike on the plane makes it again
(plastic relative to the plane). Its sticking force leaving the cone stops the run with the status "slipping"
(a slide on a turning plane is not modelled): it never sticks outside its cone. For a quasi-static point block
of mass m on the deck point p, :math:`f_n = m\,(a_s(p) - g)\cdot n(t)`, so it leaves the deck where the deck's
normal acceleration :math:`a_s\cdot n` reaches :math:`g\cdot n` (the deck drops faster than gravity). The force
complementarity (`bundleimpact.hybrid.complementarity.solve_forces`) decides it with n(t); at an impact
(``solve_impulses``, which reads no time) it is held whatever its impulse, and a contact so made that would pull
is released at once by its watched normal force.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import DEFAULT_FRICTION, KINDS, Contact
from bundleimpact.hybrid.moving import MovingPlane
from bundleimpact.hybrid.rigid_motion import RigidMotionPlane
from bundleimpact.tolerances import SURFACE_TOL

MOVING_KINDS = (*KINDS, "normal")
"""The kinds of a `MovingContact`: those of `Contact`, and "normal" (the normal row alone)."""

_ZERO3 = np.zeros(3)
class _Default:
    """Friction not given: `DEFAULT_FRICTION` on a translating plane, None (no cone: it sticks) on a turning one."""

    def __repr__(self) -> str:
        return "DEFAULT_FRICTION (None on a turning plane)"


_DEFAULT = _Default()


def _time(t: object, what: str) -> float:
    """t as a float: the moving contact's methods need the time at which the surface is read."""
    if type(t) is float and math.isfinite(t):
        return t
    if t is None:
        raise InvalidInputError(f"MovingContact.{what} needs the time t [s] at which the surface is read "
                                f"({what}(..., t=...)): the contact keeps no clock")
    return inputs.real(t, "t")


class MovingContact(Contact):
    r"""A frame pinned to a material point of a moving plane: :math:`J v = (v_s(p), \omega)` in its rows.

    Args:
        surface: The `MovingPlane` or `RigidMotionPlane`; its motion must give the acceleration
            (``motion(t) -> (o, o', o'')``, `VibratingTable` does; a `RigidMotion` with ``acceleration``).
            Its frame is the contact's unless ``frame`` is given.
        kind: "point", "planar", "flat" or "normal" (``MOVING_KINDS``; "normal" on a translating plane only).
        frame: The frame pinned (default the plane's own frame); its origin is the contact point.
        friction: Coulomb coefficient mu >= 0, or None to stick (unused for "normal": it has no tangent rows).
            On a turning plane None is the default, and a cone exceeded stops the run "slipping".

    Raises:
        UnknownNameError: no such frame, or an unknown kind; lists the valid ones.
        InvalidInputError: not a moving plane (or one whose motion gives no acceleration), a plane whose guarded
            point is not its frame's origin (the contact pins a frame origin: put a frame there), a bad friction
            coefficient, or on a turning plane the kind "normal".
    """

    moving = True

    def __init__(self, surface: MovingPlane | RigidMotionPlane, kind: str = "point", *, frame: str | None = None,
                 friction: float | None | object = _DEFAULT) -> None:
        if not isinstance(surface, MovingPlane | RigidMotionPlane):
            raise InvalidInputError(f"MovingContact needs a MovingPlane (or VibratingTable, RigidMotionPlane), got "
                                    f"{type(surface).__name__}")
        kind = inputs.choice(kind, MOVING_KINDS, "contact kind")
        frame = surface.frame if frame is None else frame
        if not isinstance(frame, str):
            raise InvalidInputError(f"frame must be a frame name, got {type(frame).__name__}")
        if frame == surface.frame and np.any(surface.point != 0.0):
            raise InvalidInputError(f"the plane guards the point {surface.point} of frame {frame!r}, a contact pins a "
                                    "frame origin: add a frame at that point")
        self.turning = isinstance(surface, RigidMotionPlane)
        if isinstance(surface, RigidMotionPlane):
            if kind == "normal":
                raise InvalidInputError("kind 'normal' pins the normal row of a plane that does not turn: on a "
                                        "RigidMotionPlane use 'point', 'planar' or 'flat'")
            coefficient = None if friction is _DEFAULT or friction is None else \
                inputs.real(friction, "friction (mu >= 0, or None)", low=0.0, finite=False)  # as `Contact`'s
            if not surface.rigid_motion.has_acceleration:
                raise InvalidInputError(f"guard {surface.name!r}: a contact on this plane needs its acceleration: "
                                        "RigidMotion(pose, velocity, acceleration)")
            # no fixed normal row (`Contact.normal_row` None): the normal turns, `normal_row_at(t)` gives it
            super().__init__(surface.robot, frame, kind, normal=None, friction=None)
            self.friction = None if coefficient is None or math.isinf(coefficient) else coefficient  # inf sticks
        else:
            mu = DEFAULT_FRICTION if friction is _DEFAULT else friction
            super().__init__(surface.robot, frame, "point" if kind == "normal" else kind, normal=surface.normal,
                             friction=mu)  # type: ignore[arg-type]
            surface.acceleration(0.0)  # a plane without an acceleration is refused here, not mid-run
            self._n = surface.normal
        self.surface: MovingPlane | RigidMotionPlane = surface
        if kind == "normal":  # one row, n . (linear velocity): a frictionless contact
            self.kind, self.rows, self.dim = "normal", (0,), 1
            self.normal_row, self.friction = np.ones(1), None  # no tangent rows: no cone
            self._force_rows = [0]

    def __repr__(self) -> str:
        return f"MovingContact({self.frame!r}, {self.kind!r}, on {self.surface.name!r})"

    # ------------------------------------------------------------ turning planes: the normal at t
    def normal_row_at(self, t: float) -> np.ndarray:
        r"""The normal row (dim,) at t: :math:`f_n = \text{row}\cdot f`, n(t) in the force rows (zeros elsewhere).

        On a translating plane the fixed ``normal_row``; on a turning one :math:`n(t) = R(t)\,n_B` in the rows
        of the linear force (the contact's force rows are in world axes).
        """
        if not self.turning:
            return np.asarray(self.normal_row, dtype=float)
        n = self.surface.normal_at(_time(t, "normal_row_at"))  # type: ignore[union-attr]
        return np.array([n[r] if r < 3 else 0.0 for r in self.rows])

    def normal_force_at(self, force: np.ndarray, t: float) -> float:
        r""":math:`f_n = n(t)\cdot f` [N] of force rows ``force`` (dim,) at t."""
        return float(self.normal_row_at(t) @ np.asarray(force, dtype=float)[: self.dim])

    def tangential_force_at(self, force: np.ndarray, t: float) -> float:
        r""":math:`|f - f_n n(t)|` [N]: the force rows' part in the plane's tangent plane at t."""
        f = np.asarray(force, dtype=float)[self._force_rows]
        n = self.normal_row_at(t)[self._force_rows]
        return float(np.linalg.norm(f - float(n @ f) * n))

    def cone_margin_at(self, force: np.ndarray, t: float) -> float:
        r""":math:`\mu f_n - |f_t|` [N] at t (nan without a cone: friction None)."""
        if self.friction is None:
            return math.nan
        return self.friction * self.normal_force_at(force, t) - self.tangential_force_at(force, t)

    def cone_ratio_at(self, force: np.ndarray, t: float) -> float:
        r""":math:`|f_t| / (\mu f_n)` at t (inf where :math:`\mu f_n \le 0`; nan without a cone)."""
        if self.friction is None:
            return math.nan
        bound = self.friction * self.normal_force_at(force, t)
        return self.tangential_force_at(force, t) / bound if bound > 0.0 else math.inf

    def _motion(self, t: float, order: int) -> tuple[np.ndarray, ...]:
        """(o, R, o', omega) and, for order 2, (o'', omega') of the surface at t."""
        s = self.surface
        if isinstance(s, RigidMotionPlane):
            m = s.rigid_motion
            out = (*m.pose(t), *m.velocity(t))
            return (*out, *m.acceleration(t)) if order == 2 else out
        o, vo = s.motion(t)
        out = (o, np.eye(3), vo, _ZERO3)
        return (*out, s.acceleration(t), _ZERO3) if order == 2 else out

    def _rows(self, linear: np.ndarray, angular: np.ndarray) -> np.ndarray:
        """A world (linear, angular) pair in this contact's rows."""
        if self.kind == "normal":
            return np.array([self._n.dot(linear)])
        return np.concatenate([linear, angular])[self._take]

    def _origin(self, data: pin.Data) -> np.ndarray:
        return pin.updateFramePlacement(self.robot.model, data, self.frame_id).translation

    def velocity(self, data: pin.Data, t: float | None = None) -> np.ndarray:
        r""":math:`J v` (dim,) of the contact at rest on the surface at t: :math:`(v_s(p), \omega)` in its rows.

        Needs the joint placements on ``data``.
        """
        o, _, vo, w = self._motion(_time(t, "velocity"), 1)
        return self._rows(vo + np.cross(w, self._origin(data) - o), w)

    def jacobian(self, data: pin.Data) -> np.ndarray:
        if self.kind != "normal":
            return super().jacobian(data)
        J = pin.getFrameJacobian(self.robot.model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        return self._n.dot(J.reshape(6, self.robot.model.nv)[:3])[None, :]  # a (6,) array when nv = 1

    def drift(self, data: pin.Data, t: float | None = None) -> np.ndarray:
        r""":math:`\dot J v - \tfrac{d}{dt}(v_s(p), \omega)` (dim,) at t; needs ``forwardKinematics(q, v, 0)``."""
        o, _, vo, w, ao, al = self._motion(_time(t, "drift"), 2)
        model, fid, lwa = self.robot.model, self.frame_id, pin.LOCAL_WORLD_ALIGNED
        a = pin.getFrameClassicalAcceleration(model, data, fid, lwa)
        target = ao if not w.any() and not al.any() else \
            ao + np.cross(al, self._origin(data) - o) + np.cross(w, pin.getFrameVelocity(model, data, fid, lwa).linear
                                                                 - vo)
        if self.kind == "normal":
            return self._rows(a.linear - target, _ZERO3)
        return a.vector[self._take] - self._rows(target, al)

    def anchor(self, data: pin.Data, t: float | None = None) -> pin.SE3:
        """The anchor in the surface's coordinates at t: :math:`X(t)^{-1}` times the frame's placement on ``data``.

        Raises:
            InvalidInputError: the contact pins the plane's own frame and that frame is off the plane at t
                (:math:`|h| >` SURFACE_TOL): a contact on a surface starts on it (or a strike makes it there).
        """
        t = _time(t, "anchor")
        if self.frame == self.surface.frame:
            p = data.oMf[self.frame_id].translation
            if isinstance(self.surface, RigidMotionPlane):
                o, R = self.surface.rigid_motion.pose(t)
                gap = float((R @ self.surface.body_normal).dot(p - o)) - self.surface.offset
            else:
                gap = float(self.surface.normal.dot(p - self.surface.motion(t)[0]))
            if abs(gap) > SURFACE_TOL:
                raise InvalidInputError(f"the contact on {self.surface.name!r} starts {gap:.3g} m off its plane at "
                                        f"t = {t:.9g} s: put {self.frame!r} on the plane (|h| <= {SURFACE_TOL:g}) or "
                                        "let a strike on the plane make the contact")
        o, R, _, _ = self._motion(t, 1)
        return pin.SE3(R, o).actInv(data.oMf[self.frame_id])

    def residual(self, data: pin.Data, anchor: pin.SE3, t: float | None = None) -> np.ndarray:
        """How far the frame is from its anchor carried to t (``anchor`` as the method ``anchor`` gives it)."""
        o, R, _, _ = self._motion(_time(t, "residual"), 1)
        moved = pin.SE3(R, o) * anchor
        if self.kind == "normal":
            return np.array([self._n.dot(data.oMf[self.frame_id].translation - moved.translation)])
        return super().residual(data, moved)

    def world_wrench(self, force: np.ndarray) -> np.ndarray:
        if self.kind != "normal":
            return super().world_wrench(force)
        return np.concatenate([float(np.asarray(force).reshape(-1)[0]) * self._n, np.zeros(3)])
