r"""Impact surfaces :math:`S = \{q : h(q) = 0\}`, the admissible side being :math:`h \ge 0`.

A guard gives its value h(q) and its differential dh(q), a row of nv numbers
in pinocchio's tangent coordinates (:math:`\tfrac{d}{dt} h(q(t)) = dh\,v`).
An impact happens when h reaches 0 with :math:`dh\,v < 0`.
A moving surface h(q, t) (`bundleimpact.hybrid.moving`) is read at a time
through `Guard.at`, which a fixed guard answers with itself.

``value``, ``gradient`` and ``rate`` run at every integrator step: they accept a
float64 array of the right shape, finite and on the manifold after a few float
operations (`Guard._q`, `Guard._v`) and run the full checks of
`bundleimpact._inputs` only when that test fails. The frame guards of one robot
share one kinematics pass per configuration (`Kinematics`): the placements at a q
(and the joint Jacobians there) are computed once for all of them.
"""

from __future__ import annotations

import math
import threading
import weakref
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from bundleimpact import _inputs as inputs
from bundleimpact.errors import GuardError, InvalidInputError
from bundleimpact.groups import one_dof_joints
from bundleimpact.hybrid._checks import check_configurations, check_gradient
from bundleimpact.robot import Robot
from bundleimpact.tolerances import GRADIENT_TOL, NORM_TOL, PROJECT_TOL, SURFACE_TOL

_F64 = np.dtype(np.float64)

MOVE_SAMPLES = 8
"""Random configurations (after ``robot.q0``) at which a `FrameGuard`'s point is tried for a motion along the normal."""


class Kinematics:
    """One pinocchio Data of a robot shared by its frame guards: one kinematics pass per configuration.

    The pass is redone only when q's values change (its bytes are compared), so every guard sampled at
    one state of a step reads the same placements and Jacobians. One per robot and thread (`shared`).
    """

    def __init__(self, model: pin.Model) -> None:
        self.model, self.data = model, model.createData()
        self._placed = b""  # the bytes of the q of the last forward kinematics ("" none)
        self._jacobians = b""  # ... of the last computeJointJacobians

    def placements(self, q: np.ndarray) -> pin.Data:
        """``data`` with the joint placements at q (``forwardKinematics``, unless already there)."""
        raw = q.tobytes()
        if raw != self._placed:
            pin.forwardKinematics(self.model, self.data, q)
            self._placed = raw
        return self.data

    def jacobians(self, q: np.ndarray) -> pin.Data:
        """``data`` with the joint placements and Jacobians at q (``computeJointJacobians``, unless there)."""
        raw = q.tobytes()
        if raw != self._jacobians:
            pin.computeJointJacobians(self.model, self.data, q)
            self._jacobians = self._placed = raw
        return self.data


_LOCAL = threading.local()


def shared(robot: Robot) -> Kinematics:
    """The `Kinematics` of ``robot`` in this thread (made at the first call)."""
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = weakref.WeakKeyDictionary()
    kin = cache.get(robot)
    if kin is None:
        kin = cache[robot] = Kinematics(robot.model)
    return kin


class Guard(ABC):
    """An impact surface h(q) = 0 on a robot's configuration space.

    Subclasses implement `value` and `gradient`, passing q through `_q` first; the rest is shared.

    Attributes:
        robot: The robot.
        name: A label for reports.
    """

    max_jump: float = math.inf
    """Largest change of h between two nearby samples that is a crossing (a continuous joint's
    wrapped angle jumps by 2 pi at its antipode, which is not one)."""

    moving: bool = False
    """Whether h depends on time too (a `bundleimpact.hybrid.moving.MovingGuard`): the simulation then reads
    the surface at each time through `at`, and ``time_scale`` [s] bounds how fast it moves."""

    time_scale: float = math.inf

    def __init__(self, robot: Robot, name: str) -> None:
        self.robot = robot
        self.name = name
        self._qshape, self._vshape = (robot.model.nq,), (robot.model.nv,)
        self._flat = robot.model.nq == robot.model.nv  # no quaternion, no (cos, sin): every q is on the manifold

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

    def _q(self, q: np.ndarray) -> np.ndarray:
        """q itself when it is a float64 (nq,) array, finite (q.q is) and on the manifold; else `Robot.check_q`.

        Raises:
            InvalidInputError: not a configuration of the robot (shape, type, non-finite entry, off the manifold).
        """
        if (type(q) is np.ndarray and q.shape == self._qshape and q.dtype == _F64 and inputs.all_finite(q)
                and (self._flat or pin.isNormalized(self.robot.model, q, NORM_TOL))):
            return q
        return self.robot.check_q(q)

    def _v(self, v: np.ndarray) -> np.ndarray:
        """v itself when it is a finite float64 (nv,) array; else `Robot.check_v`.

        Raises:
            InvalidInputError: not a velocity of the robot (shape, type, non-finite entry).
        """
        if type(v) is np.ndarray and v.shape == self._vshape and v.dtype == _F64 and inputs.all_finite(v):
            return v
        return self.robot.check_v(v)

    @abstractmethod
    def value(self, q: np.ndarray) -> float:
        """h(q), a float (positive on the admissible side)."""

    @abstractmethod
    def gradient(self, q: np.ndarray) -> np.ndarray:
        """dh(q) (nv,), the differential in pinocchio's tangent coordinates."""

    def at(self, t: float) -> Guard:
        """The surface at time t [s]: a fixed surface is itself (a moving one returns its snapshot)."""
        return self

    def rate(self, q: np.ndarray, v: np.ndarray) -> float:
        r""":math:`\dot h = dh(q)\,v`: negative while approaching S from the admissible side.

        Raises:
            InvalidInputError: a bad q or v.
        """
        return float(self.gradient(q).dot(self._v(v)))

    def checked_gradient(self, q: np.ndarray) -> np.ndarray:
        """dh(q), refusing a vanishing gradient (S is not a smooth surface there).

        Raises:
            GuardError: |dh(q)| is below GRADIENT_TOL.
        """
        return self._checked(self.gradient(q))

    def _checked(self, dh: np.ndarray) -> np.ndarray:
        """dh itself, refused where it vanishes or is not finite (`checked_gradient`)."""
        if not math.isfinite(dh.dot(dh)) or math.sqrt(dh.dot(dh)) < GRADIENT_TOL:
            raise GuardError(f"guard {self.name!r} has a vanishing or non-finite gradient at this q: {dh}")
        return dh

    def check_on_surface(self, q: np.ndarray, tol: float = SURFACE_TOL) -> None:
        """Raise unless |h(q)| <= tol.

        Raises:
            GuardError: q is off the surface.
            InvalidInputError: a bad q, or a tol that is not a positive number.
        """
        tol = inputs.positive(tol, "tol")
        h = self.value(q)
        if not abs(h) <= tol:
            raise GuardError(f"state is not on guard {self.name!r}: h(q) = {h:.3e} (tolerance {tol:.0e})")

    def project(self, q: np.ndarray, *, tol: float = PROJECT_TOL, max_iter: int = 50) -> np.ndarray:
        r"""A nearby point of S by Newton steps :math:`q \leftarrow q \oplus (-h\,dh^T/|dh|^2)`, to :math:`|h| \le` tol.

        Raises:
            GuardError: no convergence within ``max_iter`` steps, or a vanishing gradient.
            InvalidInputError: a bad q, tol or max_iter.
        """
        q = self.robot.check_q(q)
        tol = inputs.positive(tol, "tol")
        max_iter = inputs.count(max_iter, "max_iter")
        for _ in range(max_iter):
            h = self.value(q)
            if abs(h) <= tol:
                return q
            dh = self.checked_gradient(q)
            q = pin.integrate(self.robot.model, q, -h * dh / float(dh @ dh))
        raise GuardError(f"could not project onto guard {self.name!r}: |h| = {abs(self.value(q)):.2e}")


def _plane_label(what: str, unit: np.ndarray, offset: float) -> str:
    """``tool0.z >= 0.1`` (an axis-aligned normal, x, y, z, -x, ...) or ``[0.6, 0.0, 0.8] . tool0 >= 0.1``.

    The offset is shown to 4 significant figures, a zero without its sign.
    """
    axes = [f"{'-' if unit[i] < 0 else ''}{'xyz'[i]}" for i in range(3) if abs(abs(unit[i]) - 1) < 1e-12]
    where = f"{what}.{axes[0]}" if axes else f"{np.round(unit, 3).tolist()} . {what}"
    return f"{where} >= {offset + 0.0:.4g}"


class JointGuard(Guard):
    """A joint-limit surface: h(q) = q_joint - value (``limit="lower"``) or value - q_joint.

    Args:
        robot: The robot.
        joint: Name of a 1-DoF joint (revolute, continuous or prismatic).
        value: The limit in [rad] or [m]. For a continuous joint (an unbounded revolute joint, which pinocchio
            keeps on the circle as (cos, sin)) an angle in [-pi, pi]: h is the angle to it wrapped to
            [-pi, pi], so 4.0 would be the same surface as 4.0 - 2 pi; a value outside is refused, the
            message naming that angle. A revolute joint with limits is a coordinate on the line, never wrapped.
        limit: "lower" (admissible above the value) or "upper" (admissible below).

    Raises:
        UnknownNameError: ``joint`` is not a 1-DoF joint; lists the valid ones.
        InvalidInputError: ``value`` is not a finite real number (in [-pi, pi] for a continuous joint), or
            ``limit`` is neither "lower" nor "upper".
    """

    def __init__(self, robot: Robot, joint: str, value: float, *, limit: str = "lower") -> None:
        robot = inputs.robot(robot)
        joint = inputs.choice(joint, one_dof_joints(robot), "1-DoF joint")
        if limit not in ("lower", "upper"):
            raise InvalidInputError(f"limit must be 'lower' or 'upper', got {limit!r}")
        value = inputs.real(value, "value (the joint limit)")
        if robot.model.joints[robot.joint_id(joint)].nq == 2 and not abs(value) <= math.pi:
            raise InvalidInputError(
                f"value {value:g} of continuous joint {joint!r} must be an angle in [-pi, pi] (pinocchio keeps the "
                f"joint on the circle, as cos and sin): write {math.remainder(value, 2 * math.pi):.6g} for that angle")
        super().__init__(robot, f"{joint} {'>=' if limit == 'lower' else '<='} {value + 0.0:g}")  # no "-0"
        jmodel = robot.model.joints[robot.joint_id(joint)]
        self.joint, self.limit_value, self.limit = joint, float(value), limit
        self._iq, self._iv = jmodel.idx_q, jmodel.idx_v
        self._continuous = jmodel.nq == 2
        if self._continuous:
            self.max_jump = math.pi
        self._sign = 1.0 if limit == "lower" else -1.0
        self._grad = np.zeros(robot.model.nv)
        self._grad[self._iv] = self._sign
        self._grad.setflags(write=False)

    def value(self, q: np.ndarray) -> float:
        q = self._q(q)
        if self._continuous:
            angle = math.atan2(q[self._iq + 1], q[self._iq])
            d = math.remainder(angle - self.limit_value, 2 * math.pi)
        else:
            d = q[self._iq] - self.limit_value
        return self._sign * float(d)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        self._q(q)
        return self._grad.copy()


class FrameGuard(Guard):
    r"""A plane in the world reached by a point of a frame: :math:`h = n\cdot p(q) - c`.

    p is the world position of ``point`` (in the frame's coordinates, default its
    origin): a foot's height (n = z), a wall (n = its inward normal), a slope.

    Args:
        robot: The robot.
        frame: Frame name (a link, joint or fixed frame of the URDF).
        normal: Plane normal (3,) in the world, normalised here.
        offset: c in [m]: the plane is :math:`n\cdot p = c`.
        point: Point (3,) in the frame's coordinates, in [m].

    Raises:
        UnknownNameError: no such frame; lists the valid ones.
        InvalidInputError: a normal that is not a finite non-zero 3-vector, a point that is not a finite
            3-vector, or an offset that is not a finite real number; a point that cannot move along the
            normal (a frame fixed to the world, or dh = 0 at ``robot.q0`` and `MOVE_SAMPLES` random
            configurations): h would be constant, its surface all of Q or nothing.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        normal: ArrayLike = (0.0, 0.0, 1.0),
        offset: float = 0.0,
        *,
        point: ArrayLike = (0.0, 0.0, 0.0),
    ) -> None:
        fid = inputs.robot(robot).frame_id(frame)
        unit = inputs.unit_vector(normal, 3, "normal")
        offset = inputs.real(offset, "offset")
        p = inputs.vector(point, 3, "point").copy()
        super().__init__(robot, _plane_label(frame, unit, offset))
        self.frame, self.frame_index = frame, fid
        self.normal = unit
        self.offset, self.point = offset, p
        self._has_point = bool(p.any())
        self._normal_list = self.normal.tolist()
        self._memo: list[tuple[np.ndarray, bytes, float]] = []  # the last two (q, its bytes, h(q))
        self._check_moves()

    def _check_moves(self) -> None:
        """Refuse a guarded point that cannot move along the normal: a frame on the universe joint, or dh = 0 at
        ``robot.q0`` and at `MOVE_SAMPLES` random configurations (seeded; one Jacobian where q0 already moves it).

        Raises:
            InvalidInputError: it cannot move along the normal.
        """
        robot, normal = self.robot, np.round(self.normal, 3).tolist()
        if robot.model.frames[self.frame_index].parentJoint == 0:
            raise InvalidInputError(f"frame {self.frame!r} is fixed to the world, so it cannot move along the normal "
                                    f"{normal} (h is constant): guard a frame of a moving link")
        rng = np.random.default_rng(0)
        for k in range(1 + MOVE_SAMPLES):
            q = np.array(robot.q0) if k == 0 else robot.random_configuration(rng)
            dh = self.gradient(q)
            if math.sqrt(dh.dot(dh)) >= GRADIENT_TOL:
                return
        raise InvalidInputError(f"frame {self.frame!r} cannot move along the normal {normal}: dh = 0 at q0 and "
                                f"{MOVE_SAMPLES} random configurations (h is constant); choose a normal the frame "
                                "moves along")

    def position(self, q: np.ndarray) -> np.ndarray:
        """World position p(q) of the guarded point (3,), in [m].

        Raises:
            InvalidInputError: a bad q.
        """
        data = shared(self.robot).placements(self._q(q))
        oMf = pin.updateFramePlacement(self.robot.model, data, self.frame_index)
        return oMf.act(self.point) if self._has_point else oMf.translation

    def value(self, q: np.ndarray) -> float:
        """h(q); the last two values are kept, so the end of one integrator step is not evaluated again at the
        start of the next (the same array, unchanged: its bytes are compared)."""
        for q_seen, raw, h in self._memo:
            if q is q_seen and q.tobytes() == raw:
                return h
        h = float(self.normal.dot(self.position(q))) - self.offset
        if type(q) is np.ndarray:
            self._memo = [(q, q.tobytes(), h), *self._memo[:1]]
        return h

    def _value_in(self, data: pin.Data) -> float:
        """h at the configuration whose joint placements ``data`` holds (after ``forwardKinematics`` or a pass
        that includes it, such as ``computeAllTerms``, on this robot's model): `value` without its own pass."""
        oMf = pin.updateFramePlacement(self.robot.model, data, self.frame_index)
        return float(self.normal.dot(oMf.act(self.point) if self._has_point else oMf.translation)) - self.offset

    def gradient(self, q: np.ndarray) -> np.ndarray:
        return self._gradient_in(shared(self.robot).jacobians(self._q(q)))

    def _gradient_in(self, data: pin.Data) -> np.ndarray:
        """dh at the configuration whose joint placements and Jacobians ``data`` holds (after
        ``computeJointJacobians``, or a pass that includes it such as ``computeAllTerms``, on this robot's model):
        `gradient` without its own pass."""
        model = self.robot.model
        pin.updateFramePlacement(model, data, self.frame_index)
        J = pin.getFrameJacobian(model, data, self.frame_index, pin.LOCAL_WORLD_ALIGNED)
        J = J.reshape(6, model.nv)  # pinocchio hands a 6 x 1 Jacobian back as a (6,) array (a 1-DoF robot)
        # velocity of the point: v_origin + w x r  =>  n.(J_lin - [r]x J_ang) = n.J_lin + (r x n).J_ang
        grad = self.normal.dot(J[:3])
        if self._has_point:
            rx, ry, rz = (data.oMf[self.frame_index].rotation @ self.point).tolist()
            nx, ny, nz = self._normal_list  # np.cross costs ~40 us on 3-vectors: plain floats instead
            grad = grad + np.array([ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx]).dot(J[3:])
        return grad


class ComGuard(Guard):
    r"""A plane reached by the centre of mass: :math:`h = n\cdot c(q) - c_0`.

    For the translation group the connection is the CoM velocity
    (:math:`\mathcal{A} = J_{com}`), so these surfaces are the horizontal ones:
    :math:`M^{-1} dh^T = \Xi\,\mathbb{I}^{-1} n` is vertical.

    Args:
        robot: The robot.
        normal: Plane normal (3,) in the world, normalised here.
        offset: :math:`c_0` in [m].

    Raises:
        InvalidInputError: a normal that is not a finite non-zero 3-vector, or an offset that is not a finite
            real number.
    """

    def __init__(self, robot: Robot, normal: ArrayLike = (0.0, 0.0, 1.0), offset: float = 0.0) -> None:
        robot = inputs.robot(robot)
        self.normal, self.offset = inputs.unit_vector(normal, 3, "normal"), inputs.real(offset, "offset")
        super().__init__(robot, _plane_label("com", self.normal, offset))
        self._data = robot.model.createData()

    def value(self, q: np.ndarray) -> float:
        return float(self.normal.dot(pin.centerOfMass(self.robot.model, self._data, self._q(q)))) - self.offset

    def gradient(self, q: np.ndarray) -> np.ndarray:
        J = pin.jacobianCenterOfMass(self.robot.model, self._data, self._q(q))
        return self.normal.dot(np.reshape(J, (3, self.robot.model.nv)))  # pinocchio gives (3,) for nv = 1


class FunctionGuard(Guard):
    r"""Any surface h(q) = 0 given by a Python function.

    Args:
        robot: The robot.
        h: Callable q (nq,) -> float.
        gradient: Callable q -> dh (nv,) in pinocchio's tangent coordinates; if
            None, central differences on the manifold,
            :math:`(h(q\oplus\epsilon e_i) - h(q\oplus -\epsilon e_i)) / 2\epsilon`.
        name: A label for reports.
        step: The difference step :math:`\epsilon` (> 0, in q's tangent units).
        check: With a given gradient, compare it at construction with extrapolated central differences of h
            in the tangent space (``pin.integrate``) at robot.q0 and seeded configurations near it
            (`bundleimpact.hybrid._checks.check_gradient`, to MOTION_CHECK_TOL relative). False skips it (an h
            that is not smooth there).

    Raises:
        InvalidInputError: h is not callable, a step that is not a positive number, a given gradient its
            differences contradict (by how much, named), or (when evaluated) h returning a non-scalar or
            non-finite value.
    """

    def __init__(
        self,
        robot: Robot,
        h: Callable[[np.ndarray], float],
        gradient: Callable[[np.ndarray], np.ndarray] | None = None,
        *,
        name: str | None = None,
        step: float = 1e-6,
        check: bool = True,
    ) -> None:
        robot = inputs.robot(robot)
        if not callable(h) or (gradient is not None and not callable(gradient)):
            raise InvalidInputError("h and gradient must be callables of q")
        if name is not None and not isinstance(name, str):
            raise InvalidInputError(f"name must be a string (or None: h's own name), got {type(name).__name__}")
        super().__init__(robot, name or str(getattr(h, "__name__", "h")))
        self._h, self._dh, self.step = h, gradient, inputs.positive(step, "step")
        if inputs.flag(check, "check") and gradient is not None:

            for q in check_configurations(robot):
                check_gradient(self.name, robot, self.value, self.gradient(q), q)

    def value(self, q: np.ndarray) -> float:
        out = self._h(self._q(q))
        if type(out) is float and math.isfinite(out):
            return out
        if isinstance(out, np.ndarray) and out.size == 1:  # h = q[:1] and the like: its one entry
            out = out.reshape(())
        return inputs.real(out, f"guard {self.name!r}: h(q)")

    def gradient(self, q: np.ndarray) -> np.ndarray:
        nv, q = self.robot.model.nv, self._q(q)
        if self._dh is not None:
            out = self._dh(q)
            try:  # non-finite entries pass: checked_gradient refuses them as a singular surface (GuardError)
                g = None if isinstance(out, str | bytes) or np.iscomplexobj(out) else np.asarray(out, dtype=float)
            except (TypeError, ValueError):
                g = None
            if g is None or g.shape != (nv,):
                shape = f"shape {g.shape}" if g is not None else f"a {type(out).__name__}"
                raise InvalidInputError(f"guard {self.name!r}: gradient(q) must be a real array of shape ({nv},), "
                                        f"got {shape}")
            return g
        model, eps = self.robot.model, self.step
        g = np.empty(nv)
        for i in range(nv):
            e = np.zeros(nv)
            e[i] = eps
            g[i] = (self.value(pin.integrate(model, q, e)) - self.value(pin.integrate(model, q, -e))) / (2 * eps)
        return g
