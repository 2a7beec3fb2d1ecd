r"""Planes carried by a given rigid motion: a rocking platform, a ship's deck, a tilting table.

A `RigidMotion` is a placement of a body in the world, :math:`X(t) = (o(t), R(t))` (world <- body), with its
velocity :math:`(\dot o, \omega)` and acceleration :math:`(\ddot o, \dot\omega)`, all in world axes
(pinocchio's LOCAL_WORLD_ALIGNED convention at o: :math:`\dot R = [\omega]_\times R`). The material point
of the body at x moves with

.. math::
    v_s(x) = \dot o + \omega\times(x - o), \qquad
    a_s(x) = \ddot o + \dot\omega\times(x - o) + \omega\times(\omega\times(x - o)),

(the Euler and centripetal terms). A `RigidMotionPlane` is the plane of that body through o with the body
normal :math:`n_B`, reached by a point p(q) of a robot frame at a distance d (a sphere's radius):

.. math::
    h(q, t) = n(t)\cdot(p(q) - o(t)) - d, \quad n = R\,n_B, \qquad
    dh = n^T J_p, \qquad \partial_t h = -n\cdot v_s(p),

since :math:`\dot n = \omega\times n` and :math:`(\omega\times n)\cdot r = -n\cdot(\omega\times r)`. So
:math:`dh\,v + \partial_t h = n\cdot(\dot p - v_s(p))`, the normal velocity relative to the plane's material
point: `bundleimpact.hybrid.moving.SurfaceImpact` puts Newton's restitution on it and reports the plane's work.

The derivatives given are checked at construction against central differences of the pose (and of the
velocity) at a few times: a motion whose velocity is not the derivative of its pose is refused, not
simulated.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._checks import MOTION_CHECK_STEP, MOTION_CHECK_TIMES, check_derivative, extrapolated_difference
from bundleimpact.hybrid.guards import shared
from bundleimpact.hybrid.moving import MovingGuard
from bundleimpact.robot import Robot
from bundleimpact.tolerances import ROTATION_TOL

Pair = tuple[np.ndarray, np.ndarray]
_ZERO3 = np.zeros(3)


def _pair(out: Any, what: str, kind: str) -> Pair:
    """A pose (o, R) from a `pin.SE3` or a pair; a velocity or acceleration (linear, angular) from a `pin.Motion`."""
    if kind == "pose" and isinstance(out, pin.SE3):
        out = (out.translation, out.rotation)
    elif kind != "pose" and isinstance(out, pin.Motion):
        out = (out.linear, out.angular)
    if not (isinstance(out, tuple | list) and len(out) == 2):
        names = "pin.SE3 or (position (3,), rotation (3, 3))" if kind == "pose" else \
            "pin.Motion or (linear (3,), angular (3,))"
        raise InvalidInputError(f"{what} must return a {names}, got {inputs._describe(out)}")
    first = inputs.vector(out[0], 3, f"{what}'s {'position' if kind == 'pose' else 'linear part'}")
    if kind != "pose":
        return first, inputs.vector(out[1], 3, f"{what}'s angular part")
    R = inputs.array(out[1], (3, 3), f"{what}'s rotation")
    if not (float(np.abs(R.T @ R - np.eye(3)).max()) <= ROTATION_TOL and np.linalg.det(R) > 0.0):
        raise InvalidInputError(f"{what}'s rotation is not a rotation matrix (R^T R = I to {ROTATION_TOL:g}, "
                                f"det R = 1), got {R.tolist()}")
    return first, R


class RigidMotion:
    r"""A given rigid motion :math:`t \mapsto X(t) = (o(t), R(t))`, with its velocity and acceleration.

    Args:
        pose: Callable t [s] -> `pin.SE3`, or (o (3,) [m], R (3, 3)): the body's placement in the world.
        velocity: Callable t -> `pin.Motion`, or (o' (3,) [m/s], omega (3,) [rad/s]), world axes.
        acceleration: Callable t -> `pin.Motion`, or (o'' (3,) [m/s^2], omega' (3,) [rad/s^2]), world axes;
            None for none (impacts do not need it, a contact made on the plane does).
        time_scale: Shortest time [s] over which the motion turns (its period); inf for none.
        check: Compare velocity (and acceleration) with central differences of the pose (and velocity) at
            ``MOTION_CHECK_TIMES`` x time_scale, to MOTION_CHECK_TOL relative.

    Raises:
        InvalidInputError: a pose, velocity or acceleration that is not callable or, called, returns no finite
            pose (a rotation matrix) or pair of 3-vectors; a derivative that disagrees with the differences;
            a time scale that is not a positive number.
    """

    def __init__(self, pose: Callable[[float], Any], velocity: Callable[[float], Any],
                 acceleration: Callable[[float], Any] | None = None, *, time_scale: float = math.inf,
                 check: bool = True) -> None:
        for name, f in (("pose", pose), ("velocity", velocity)):
            if not callable(f):
                raise InvalidInputError(f"{name} must be a callable of t, got {inputs._describe(f)}")
        if acceleration is not None and not callable(acceleration):
            raise InvalidInputError(f"acceleration must be a callable of t or None, got "
                                    f"{inputs._describe(acceleration)}")
        self.time_scale = inputs.positive(time_scale, "time_scale", finite=False)
        self._pose, self._velocity, self._acceleration = pose, velocity, acceleration
        if inputs.flag(check, "check"):
            self.check()

    def __repr__(self) -> str:
        acc = "" if self._acceleration is None else ", with its acceleration"
        return f"RigidMotion(time_scale={self.time_scale:g}{acc})"

    @classmethod
    def rotation(cls, axis: ArrayLike, angle: Callable[[float], tuple[float, float, float]], *,
                 pivot: ArrayLike = (0.0, 0.0, 0.0), origin: ArrayLike | None = None,
                 translation: Callable[[float], tuple[ArrayLike, ArrayLike, ArrayLike]] | None = None,
                 time_scale: float = math.inf) -> RigidMotion:
        r"""A body turning by :math:`\theta(t)` about an axis through ``pivot``: a rocking platform, a rolling deck.

        :math:`R = \exp(\theta\,\hat a)`, :math:`o = c + d(t) + R\,(o_0 - c)`, :math:`\omega = \dot\theta\,\hat a`,
        :math:`\dot\omega = \ddot\theta\,\hat a`; the pivot carried by the translation d(t) (a ship's heave), if given.

        Args:
            axis: The axis (3,), normalised here.
            angle: Callable t -> (theta [rad], theta' [rad/s], theta'' [rad/s^2]).
            pivot: A point c (3,) [m] of the axis.
            origin: Where o is at theta = 0 and d = 0 (3,) [m]; the pivot by default.
            translation: Callable t -> (d (3,) [m], d' [m/s], d'' [m/s^2]) moving the pivot (and the axis
                with it, its direction fixed), or None.
            time_scale: As for `RigidMotion`.

        Raises:
            InvalidInputError: a bad axis, pivot or origin, an angle that is not callable (or returns no three
                finite numbers, or derivatives that disagree with its differences).
        """
        a = inputs.unit_vector(axis, 3, "axis")
        c = inputs.vector(pivot, 3, "pivot").copy()
        arm = (c if origin is None else inputs.vector(origin, 3, "origin")) - c
        if not callable(angle):
            raise InvalidInputError(f"angle must be a callable t -> (theta, theta', theta''), got "
                                    f"{inputs._describe(angle)}")
        if translation is not None and not callable(translation):
            raise InvalidInputError(f"translation must be a callable t -> (d, d', d'') or None, got "
                                    f"{inputs._describe(translation)}")

        def shift(t: float, k: int) -> np.ndarray:  # d(t) and its derivatives (k = 0, 1, 2)
            if translation is None:
                return _ZERO3
            out = translation(t)
            if not (isinstance(out, tuple | list) and len(out) == 3):
                raise InvalidInputError(f"translation(t) must return (d, d', d''), got {inputs._describe(out)}")
            return inputs.vector(out[k], 3, f"translation(t)[{k}]")

        def theta(t: float) -> tuple[float, float, float]:
            out = angle(t)
            if not (isinstance(out, tuple | list) and len(out) == 3):
                raise InvalidInputError(f"angle(t) must return (theta, theta', theta''), got {inputs._describe(out)}")
            return tuple(inputs.real(x, f"angle(t)[{i}]") for i, x in enumerate(out))  # type: ignore[return-value]

        def pose(t: float) -> Pair:
            R = pin.exp3(theta(t)[0] * a)
            return c + shift(t, 0) + R @ arm, R

        def velocity(t: float) -> Pair:
            th, dth, _ = theta(t)
            w = dth * a
            return shift(t, 1) + np.cross(w, pin.exp3(th * a) @ arm), w

        def acceleration(t: float) -> Pair:
            th, dth, ddth = theta(t)
            r, w, al = pin.exp3(th * a) @ arm, dth * a, ddth * a
            return shift(t, 2) + np.cross(al, r) + np.cross(w, np.cross(w, r)), al

        return cls(pose, velocity, acceleration, time_scale=time_scale)

    # ------------------------------------------------------------ evaluation
    def pose(self, t: float) -> Pair:
        """(o(t) (3,) [m], R(t) (3, 3)), checked."""
        return _pair(self._pose(t), "pose(t)", "pose")

    def velocity(self, t: float) -> Pair:
        """(o'(t) (3,) [m/s], omega(t) (3,) [rad/s]) in world axes, checked."""
        return _pair(self._velocity(t), "velocity(t)", "motion")

    @property
    def has_acceleration(self) -> bool:
        """Whether the motion gives its acceleration."""
        return self._acceleration is not None

    def acceleration(self, t: float) -> Pair:
        """(o''(t) (3,) [m/s^2], omega'(t) (3,) [rad/s^2]) in world axes, checked.

        Raises:
            InvalidInputError: the motion gives no acceleration, or not a pair of finite 3-vectors.
        """
        if self._acceleration is None:
            raise InvalidInputError("this RigidMotion gives no acceleration: a contact on its plane needs one "
                                    "(RigidMotion(pose, velocity, acceleration))")
        return _pair(self._acceleration(t), "acceleration(t)", "motion")

    def point_velocity(self, x: np.ndarray, t: float) -> np.ndarray:
        r""":math:`v_s(x) = \dot o + \omega\times(x - o)` (3,) [m/s]: the body's material point at x."""
        o, _ = self.pose(t)
        vo, w = self.velocity(t)
        return vo + np.cross(w, x - o)

    def point_acceleration(self, x: np.ndarray, t: float) -> np.ndarray:
        r""":math:`a_s(x) = \ddot o + \dot\omega\times r + \omega\times(\omega\times r)`, r = x - o (3,) [m/s^2]."""
        o, _ = self.pose(t)
        _, w = self.velocity(t)
        ao, al = self.acceleration(t)
        r = x - o
        return ao + np.cross(al, r) + np.cross(w, np.cross(w, r))

    def check(self) -> None:
        r"""Compare the derivatives with central differences: :math:`\dot o`, :math:`\omega` from
        :math:`\log_3(R(t+\epsilon)R(t-\epsilon)^T) / 2\epsilon`, and the acceleration from the velocity (each
        extrapolated, `bundleimpact.hybrid._checks.extrapolated_difference`).

        Raises:
            InvalidInputError: a derivative off by more than MOTION_CHECK_TOL (1 + its size + the size of what
                it differentiates / time scale), or a bad value.
        """
        s = self.time_scale if math.isfinite(self.time_scale) else 1.0
        eps = MOTION_CHECK_STEP * s
        def pose_rate(t: float, h: float) -> np.ndarray:
            (o1, R1), (o0, R0) = self.pose(t + h), self.pose(t - h)
            return np.concatenate([o1 - o0, pin.log3(R1 @ R0.T)]) / (2 * h)

        def velocity_rate(t: float, h: float) -> np.ndarray:
            (v1, w1), (v0, w0) = self.velocity(t + h), self.velocity(t - h)
            return np.concatenate([v1 - v0, w1 - w0]) / (2 * h)

        for t in (k * s for k in MOTION_CHECK_TIMES):
            velocity = np.concatenate(self.velocity(t))
            check_derivative("velocity", "pose", t, extrapolated_difference(pose_rate, t, eps), velocity,
                             float(np.abs(self.pose(t)[0]).max()) / s)
            if self._acceleration is not None:
                check_derivative("acceleration", "velocity", t,
                                 extrapolated_difference(velocity_rate, t, eps),
                                 np.concatenate(self.acceleration(t)), float(np.abs(velocity).max()) / s)


class RigidMotionPlane(MovingGuard):
    r"""The plane of a moving body through o with body normal :math:`n_B`: :math:`h = n(t)\cdot(p(q) - o(t)) - d`.

    Args:
        robot: The robot.
        frame: Frame name of the point that meets the plane.
        motion: The body's `RigidMotion`.
        normal: :math:`n_B` (3,) in the body's axes (the world's where R = I), normalised here.
        point: Point (3,) in the frame's coordinates [m] (default its origin).
        offset: d [m]: the point is on the surface at this distance above the plane (a sphere's radius, the
            point its centre); 0 for a point on the plane.
        name: A label for reports.

    Raises:
        UnknownNameError: no such frame; lists the valid ones.
        InvalidInputError: not a `RigidMotion`, a bad normal, point or offset.
    """

    def __init__(self, robot: Robot, frame: str, motion: RigidMotion, normal: ArrayLike = (0.0, 0.0, 1.0), *,
                 point: ArrayLike = (0.0, 0.0, 0.0), offset: float = 0.0, name: str | None = None) -> None:
        fid = inputs.robot(robot).frame_id(frame)
        if not isinstance(motion, RigidMotion):
            raise InvalidInputError(f"motion must be a RigidMotion (RigidMotion(pose, velocity, acceleration) or "
                                    f"RigidMotion.rotation(...)), got {inputs._describe(motion)}")
        self.body_normal = inputs.unit_vector(normal, 3, "normal")
        self.point = inputs.vector(point, 3, "point").copy()
        self.offset = inputs.real(offset, "offset")
        self.rigid_motion, self.time_scale = motion, motion.time_scale
        super().__init__(robot, str(name or f"{frame} on a turning plane"))
        self.frame, self.frame_index = frame, fid
        self._has_point = bool(self.point.any())

    def normal_at(self, t: float) -> np.ndarray:
        """n(t) = R(t) n_B (3,), the plane's unit normal in the world."""
        return self.rigid_motion.pose(t)[1] @ self.body_normal

    def position(self, q: np.ndarray) -> np.ndarray:
        """World position p(q) (3,) [m] of the guarded point."""
        data = shared(self.robot).placements(self._q(q))
        oMf = pin.updateFramePlacement(self.robot.model, data, self.frame_index)
        return oMf.act(self.point) if self._has_point else oMf.translation.copy()

    def value_at(self, q: np.ndarray, t: float) -> float:
        o, R = self.rigid_motion.pose(t)
        return float((R @ self.body_normal).dot(self.position(q) - o)) - self.offset

    def gradient_at(self, q: np.ndarray, t: float) -> np.ndarray:
        model = self.robot.model
        data = shared(self.robot).jacobians(self._q(q))
        oMf = pin.updateFramePlacement(model, data, self.frame_index)
        J = pin.getFrameJacobian(model, data, self.frame_index, pin.LOCAL_WORLD_ALIGNED).reshape(6, model.nv)
        n = self.normal_at(t)
        grad = n.dot(J[:3])
        if self._has_point:  # the point's velocity v_origin + w x r: n.J_lin + (r x n).J_ang
            grad = grad + np.cross(oMf.rotation @ self.point, n).dot(J[3:])
        return grad

    def time_derivative(self, q: np.ndarray, t: float) -> float:
        return -float(self.normal_at(t).dot(self.rigid_motion.point_velocity(self.position(q), t)))

    def surface_velocity(self, q: np.ndarray, t: float) -> np.ndarray:
        """World velocity (3,) [m/s] of the plane's material point under p(q) (at p - d n)."""
        p = self.position(q)
        return self.rigid_motion.point_velocity(p - self.offset * self.normal_at(t), t)
