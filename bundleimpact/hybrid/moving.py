r"""Moving impact surfaces :math:`S_t = \{q : h(q, t) = 0\}`: a vibrating table, a moving plane, a treadmill belt.

(Planes that turn, carried by a rigid motion, are `bundleimpact.hybrid.rigid_motion`'s; contacts riding a
moving plane `bundleimpact.hybrid.moving_contacts`'.)

The paper's conclusion asks for time-dependent impact surfaces
:math:`\mathcal S \subset E\times\mathbb R`; at each time t the slice
:math:`S_t = \pi_t(\mathcal S)` is an ordinary guard (`MovingGuard.at`), and along a
trajectory

.. math::
    \frac{d}{dt} h(q(t), t) = dh(q, t)\,v + \partial_t h(q, t),

the rate relative to the surface. The corner conditions of a moving surface
(`SurfaceImpact`) jump the momentum along dh, :math:`M(v^+ - v^-) = dh^T\lambda`,
with Newton's restitution on the **relative** normal velocity,

.. math::
    dh\,v^+ + \partial_t h = -e\,(dh\,v^- + \partial_t h),

so :math:`\lambda = -(1+e)\,(dh\,v^- + \partial_t h) / (dh\,M^{-1}dh^T)`. It is
``pin.impulseDynamics`` applied to the velocity seen from the surface, :math:`v - v_s`
for any :math:`v_s` with :math:`dh\,v_s = -\partial_t h` (the minimum-norm one,
also at rest in held contact rows): :math:`v^+ = v_s + \Delta_{pin}(v^- - v_s)`.
The surface works on the system: the kinetic energy jumps by
:math:`W = \tfrac12 v^{+T}Mv^+ - \tfrac12 v^{-T}Mv^- = \lambda\,dh\,(v^+ + v^-)/2`,
which for e = 1 is :math:`W = -\lambda\,\partial_t h` (zero on a fixed surface);
`impact_work` reports it for every impact of a run.

Classification at each t (``bi.classify(bundle, guard, t=...)``): the metric
normal :math:`n = M^{-1}dh^T` of :math:`S_t` decides the verdicts as for a fixed
surface, and :math:`v^+ - v^- \propto n` whatever :math:`\partial_t h`. So if
:math:`S_t` is vertical for every t (n horizontal) the connection is preserved
across every impact (the paper's closing observation); if :math:`S_t` is horizontal
the static consequence :math:`\Delta^*\mathcal A = -\mathcal A` (one-dimensional G)
fails as soon as :math:`\partial_t h \ne 0`: with e = 1,
:math:`\mathcal A(v^+) = -\mathcal A(v^-) - 2\,\partial_t h\,\mathcal A(n) / (dh\,n)`.
"""

from __future__ import annotations

import functools
import math
import threading
from abc import abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from bundleimpact import _inputs as inputs
from bundleimpact.errors import GuardError, InvalidInputError
from bundleimpact.hybrid._checks import (
    MOTION_CHECK_STEP,
    MOTION_CHECK_TIMES,
    check_configurations,
    check_derivative,
    check_gradient,
    extrapolated_difference,
)
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard, shared
from bundleimpact.hybrid.impacts import (
    ImpactMap,
    ImpactOutcome,
    _check_rows,
    _contacts,
    _finite_or_singular,
    _held_jacobian,
)
from bundleimpact.robot import Robot
from bundleimpact.tolerances import SURFACE_TOL

if TYPE_CHECKING:
    from bundleimpact.hybrid.results import SimulationResult



Motion = Callable[[float], tuple[ArrayLike, ...]]
"""t [s] -> (position (3,) [m], velocity (3,) [m/s]) of a point carried by a moving plane, or with its
acceleration (3,) [m/s^2] as a third entry (a `bundleimpact.hybrid.moving_contacts.MovingContact` on the
plane needs it)."""


class MovingGuard(Guard):
    r"""A guard h(q, t) = 0 whose surface moves: subclasses give h, dh and :math:`\partial_t h` at (q, t).

    A moving guard has no value without a time: `value` and `gradient` refuse; `at` gives
    the surface at t as an ordinary `Guard` (what `bundleimpact.hybrid.simulate` and
    `bundleimpact.classify` read). ``time_scale`` [s] is the shortest time over which the
    surface's motion turns (a table's period): the simulation samples the guard at least 16
    times per ``time_scale``, so a fast surface is not stepped over.
    """

    moving = True

    @abstractmethod
    def value_at(self, q: np.ndarray, t: float) -> float:
        """h(q, t), positive on the admissible side."""

    @abstractmethod
    def gradient_at(self, q: np.ndarray, t: float) -> np.ndarray:
        """dh(q, t) (nv,) in pinocchio's tangent coordinates."""

    @abstractmethod
    def time_derivative(self, q: np.ndarray, t: float) -> float:
        r""":math:`\partial_t h(q, t)` [unit of h / s]: minus the surface's normal speed, scaled as dh is."""

    def surface_velocity(self, q: np.ndarray, t: float) -> np.ndarray:
        """World velocity (3,) [m/s] of the surface where q meets it (zeros unless the surface is a plane)."""
        return np.zeros(3)

    def value(self, q: np.ndarray) -> float:
        raise GuardError(f"guard {self.name!r} moves: it has a value at a time only (guard.at(t).value(q))")

    def gradient(self, q: np.ndarray) -> np.ndarray:
        raise GuardError(f"guard {self.name!r} moves: it has a gradient at a time only (guard.at(t).gradient(q))")

    def rate_at(self, q: np.ndarray, v: np.ndarray, t: float) -> float:
        r""":math:`\tfrac{d}{dt}h = dh\,v + \partial_t h`, the normal velocity relative to the surface.

        Raises:
            InvalidInputError: a bad q, v or t.
        """
        t = inputs.real(t, "t")
        return float(self.gradient_at(q, t).dot(self._v(v))) + self.time_derivative(q, t)

    def at(self, t: float) -> Guard:
        """The surface at time t [s], a fixed `Guard` whose ``rate`` includes the surface's motion.

        Raises:
            InvalidInputError: t is not a finite real number.
        """
        return _Snapshot(self, inputs.real(t, "t"))

    def impact(self, restitution: float = 1.0) -> SurfaceImpact:
        """The corner-condition map of this moving surface, with restitution e on the relative velocity."""
        return SurfaceImpact(self, restitution=restitution)


class _Snapshot(Guard):
    """A moving guard frozen at time t (its rate relative to the moving surface)."""

    def __init__(self, guard: MovingGuard, t: float) -> None:
        super().__init__(guard.robot, f"{guard.name} at t = {t:.9g} s")
        self.parent, self.t, self.max_jump = guard, t, guard.max_jump

    def value(self, q: np.ndarray) -> float:
        return self.parent.value_at(self._q(q), self.t)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        return self.parent.gradient_at(self._q(q), self.t)

    def time_derivative(self, q: np.ndarray) -> float:
        r""":math:`\partial_t h` at (q, t)."""
        return self.parent.time_derivative(self._q(q), self.t)

    def rate(self, q: np.ndarray, v: np.ndarray) -> float:
        return float(self.gradient(q).dot(self._v(v))) + self.time_derivative(q)


class MovingPlane(MovingGuard):
    r"""A plane carried by a given motion, reached by a point of a frame: :math:`h = n\cdot(p(q) - o(t))`.

    The plane keeps its normal n and moves with a point o(t) of it; its velocity
    :math:`\dot o` may have a tangential part (a treadmill belt), which a frictionless
    impact does not feel (:math:`\partial_t h = -n\cdot\dot o`) but `surface_velocity` reports.

    Args:
        robot: The robot.
        frame: Frame name.
        motion: Callable t -> (o(t) (3,) [m], o'(t) (3,) [m/s]), or (o, o', o''(t) (3,) [m/s^2]): the
            acceleration is needed by a contact made on the plane (`MovingContact`), not by impacts.
        normal: Plane normal (3,), normalised here.
        point: Point (3,) in the frame's coordinates [m] (default its origin).
        time_scale: Shortest time [s] over which the motion turns (its period); inf for none.
        name: A label for reports.
        check: Compare o' (and o'') with central differences of o (and o') at ``MOTION_CHECK_TIMES`` x
            time_scale, to MOTION_CHECK_TOL relative (`check_derivative`).

    Raises:
        UnknownNameError: no such frame; lists the valid ones.
        InvalidInputError: a motion that is not callable (or, when called, returns no pair of finite
            3-vectors, or derivatives its differences contradict), a bad normal or point, or a time scale that
            is not a positive number.
    """

    def __init__(self, robot: Robot, frame: str, motion: Motion, normal: ArrayLike = (0.0, 0.0, 1.0), *,
                 point: ArrayLike = (0.0, 0.0, 0.0), time_scale: float = math.inf, name: str | None = None,
                 check: bool = True) -> None:
        fid = robot.frame_id(frame)
        if not callable(motion):
            raise InvalidInputError(f"motion must be a callable t -> (position, velocity), got {type(motion).__name__}")
        self.normal = inputs.unit_vector(normal, 3, "normal")
        self.point = inputs.vector(point, 3, "point").copy()
        self.time_scale = inputs.positive(time_scale, "time_scale", finite=False)
        super().__init__(robot, str(name or f"{frame} on a moving plane"))
        self.frame, self.frame_index, self._motion = frame, fid, motion
        if inputs.flag(check, "check"):
            self._check()

    def _check(self) -> None:
        s = self.time_scale if math.isfinite(self.time_scale) else 1.0
        eps = MOTION_CHECK_STEP * s
        def rate(t: float, h: float, k: int) -> np.ndarray:  # central difference of entry k (o, then o')
            return (self.motion(t + h)[k] - self.motion(t - h)[k]) / (2 * h)

        for t in (k * s for k in MOTION_CHECK_TIMES):
            o, v = self.motion(t)
            fd = extrapolated_difference(lambda t, h: rate(t, h, 0), t, eps)
            check_derivative("velocity", "position", t, fd, v, float(np.abs(o).max()) / s)
            if len(self._motion(t)) == 3:
                fd = extrapolated_difference(lambda t, h: rate(t, h, 1), t, eps)
                check_derivative("acceleration", "velocity", t, fd, self.acceleration(t), float(np.abs(v).max()) / s)

    def motion(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(o(t), o'(t)): a point of the plane and its velocity, checked.

        Raises:
            InvalidInputError: the motion does not return two finite 3-vectors.
        """
        out = self._motion(t)
        if not (isinstance(out, tuple | list) and len(out) in (2, 3)):
            raise InvalidInputError(f"guard {self.name!r}: motion(t) must return (position, velocity), got {out!r}")
        return inputs.vector(out[0], 3, "motion position"), inputs.vector(out[1], 3, "motion velocity")

    def acceleration(self, t: float) -> np.ndarray:
        """o''(t) (3,) [m/s^2], the third entry of ``motion(t)``.

        Raises:
            InvalidInputError: the motion gives no acceleration, or not a finite 3-vector.
        """
        out = self._motion(t)
        if not (isinstance(out, tuple | list) and len(out) == 3):
            raise InvalidInputError(f"guard {self.name!r}: a contact on this plane needs its acceleration: "
                                    "motion(t) must return (position, velocity, acceleration)")
        return inputs.vector(out[2], 3, "motion acceleration")

    def position(self, q: np.ndarray) -> np.ndarray:
        """World position p(q) (3,) [m] of the guarded point."""
        data = shared(self.robot).placements(self._q(q))  # this thread's kinematics of the robot (guards.py)
        return pin.updateFramePlacement(self.robot.model, data, self.frame_index).act(self.point)

    def value_at(self, q: np.ndarray, t: float) -> float:
        return float(self.normal.dot(self.position(q) - self.motion(t)[0]))

    def gradient_at(self, q: np.ndarray, t: float) -> np.ndarray:
        model, data = self.robot.model, shared(self.robot).jacobians(self._q(q))
        pin.updateFramePlacement(model, data, self.frame_index)
        J = pin.getFrameJacobian(model, data, self.frame_index, pin.LOCAL_WORLD_ALIGNED)
        J = J.reshape(6, model.nv)  # pinocchio hands a 6 x 1 Jacobian back as a (6,) array
        r = data.oMf[self.frame_index].rotation @ self.point  # point velocity v_o + w x r: n.J_lin + (r x n).J_ang
        return self.normal.dot(J[:3]) + np.cross(r, self.normal).dot(J[3:])

    def time_derivative(self, q: np.ndarray, t: float) -> float:
        return -float(self.normal.dot(self.motion(t)[1]))

    def surface_velocity(self, q: np.ndarray, t: float) -> np.ndarray:
        return self.motion(t)[1]


class VibratingTable(MovingPlane):
    r"""A horizontal table oscillating vertically, :math:`z_{table}(t) = c + A\sin(\omega t + \phi)`.

    :math:`h = z_{point}(q) - z_{table}(t)`, :math:`\partial_t h = -A\omega\cos(\omega t + \phi)`;
    its dimensionless acceleration is :math:`\Gamma = A\omega^2/g`.

    Args:
        robot: The robot.
        frame: Frame name of the point that lands on the table.
        amplitude: A [m] (>= 0).
        frequency: Angular frequency omega [rad/s] (> 0).
        offset: Mean height c [m].
        phase: phi [rad].
        point: Point (3,) in the frame's coordinates [m].

    Raises:
        UnknownNameError: no such frame.
        InvalidInputError: a negative amplitude, a frequency that is not positive, or a bad offset, phase or point.
    """

    def __init__(self, robot: Robot, frame: str, *, amplitude: float, frequency: float, offset: float = 0.0,
                 phase: float = 0.0, point: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.amplitude = inputs.real(amplitude, "amplitude", low=0.0)
        self.frequency = inputs.positive(frequency, "frequency")
        self.offset, self.phase = inputs.real(offset, "offset"), inputs.real(phase, "phase")
        a, w, c, p = self.amplitude, self.frequency, self.offset, self.phase

        def motion(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            s, k = math.sin(w * t + p), math.cos(w * t + p)
            return (np.array([0.0, 0.0, c + a * s]), np.array([0.0, 0.0, a * w * k]),
                    np.array([0.0, 0.0, -a * w * w * s]))

        super().__init__(robot, frame, motion, point=point, time_scale=2 * math.pi / w,
                         name=f"{frame} on a table {a:g} sin({w:g} t)")

    @property
    def period(self) -> float:
        """The table's period 2 pi / omega [s]."""
        return 2 * math.pi / self.frequency

    def height(self, t: float) -> float:
        """z_table(t) [m]."""
        return self.offset + self.amplitude * math.sin(self.frequency * t + self.phase)


class MovingFunctionGuard(MovingGuard):
    r"""Any moving surface h(q, t) = 0 given by Python functions.

    Args:
        robot: The robot.
        h: Callable (q, t) -> float.
        gradient: Callable (q, t) -> dh (nv,) in pinocchio's tangent coordinates.
        time_derivative: Callable (q, t) -> :math:`\partial_t h`.
        time_scale: Shortest time [s] over which the surface's motion turns; inf for none.
        name: A label for reports.
        check: At construction, compare the gradient with central differences of h in the tangent space
            (`check_gradient`) and the time derivative with extrapolated central differences of h in t (step
            MOTION_CHECK_STEP time scales, 1 s if none), at ``MOTION_CHECK_TIMES`` x time_scale and at the
            configurations of `check_configurations` (robot.q0 and seeded ones near it), to MOTION_CHECK_TOL
            relative (`check_derivative`). False skips it (a surface whose h is not smooth there).

    Raises:
        InvalidInputError: a function that is not callable (or returns the wrong shape or a non-finite
            value when called), a gradient or time derivative its differences contradict (what and by how
            much, named), or a time scale that is not a positive number.
    """

    def __init__(self, robot: Robot, h: Callable[[np.ndarray, float], float],
                 gradient: Callable[[np.ndarray, float], ArrayLike],
                 time_derivative: Callable[[np.ndarray, float], float], *, time_scale: float = math.inf,
                 name: str | None = None, check: bool = True) -> None:
        if not (callable(h) and callable(gradient) and callable(time_derivative)):
            raise InvalidInputError("h, gradient and time_derivative must be callables of (q, t)")
        self.time_scale = inputs.positive(time_scale, "time_scale", finite=False)
        super().__init__(robot, str(name or getattr(h, "__name__", "h")))
        self._h, self._dh, self._ht = h, gradient, time_derivative
        if inputs.flag(check, "check"):
            self._check()

    def _check(self) -> None:
        s = self.time_scale if math.isfinite(self.time_scale) else 1.0
        eps = MOTION_CHECK_STEP * s
        for q in check_configurations(self.robot):
            for t in (k * s for k in MOTION_CHECK_TIMES):
                when = f", t = {t:.6g} s"
                check_gradient(self.name, self.robot, functools.partial(self._value_at_t, t=t), self.gradient_at(q, t),
                               q, when)
                fd = extrapolated_difference(functools.partial(self._time_difference, q), t, eps)
                check_derivative("time derivative", "value h", t, fd, np.array([self.time_derivative(q, t)]),
                                 abs(self.value_at(q, t)) / s, subject=f"guard {self.name!r}: the",
                                 at=f"q = {np.round(q, 6).tolist()}{when}")

    def _value_at_t(self, q: np.ndarray, *, t: float) -> float:
        return self.value_at(q, t)

    def _time_difference(self, q: np.ndarray, t: float, e: float) -> np.ndarray:
        """The central difference (h(q, t + e) - h(q, t - e)) / 2e, as a 1-vector."""
        return np.array([(self.value_at(q, t + e) - self.value_at(q, t - e)) / (2 * e)])

    def value_at(self, q: np.ndarray, t: float) -> float:
        out = self._h(self._q(q), t)
        if isinstance(out, np.ndarray) and out.size == 1:  # h = q[:1] - s(t) and the like: its one entry
            out = out.reshape(())
        return inputs.real(out, f"guard {self.name!r}: h(q, t)")

    def gradient_at(self, q: np.ndarray, t: float) -> np.ndarray:
        return inputs.vector(self._dh(self._q(q), t), self.robot.model.nv, f"guard {self.name!r}: gradient(q, t)")

    def time_derivative(self, q: np.ndarray, t: float) -> float:
        return inputs.real(self._ht(self._q(q), t), f"guard {self.name!r}: time_derivative(q, t)")


@dataclass(frozen=True)
class SurfaceOutcome(ImpactOutcome):
    """An impact on a moving surface: the `ImpactOutcome` and the surface's work.

    Attributes:
        work: Kinetic energy given by the surface [J] (negative: absorbed).
        relative_rates: (before, after) of :math:`dh\\,v + \\partial_t h` [unit of h / s].
    """

    work: float = 0.0
    relative_rates: tuple[float, float] = (0.0, 0.0)


class SurfaceImpact(ImpactMap):
    r"""The corner conditions on a moving surface: restitution e on the relative normal velocity.

    :math:`dh\,v^+ + \partial_t h = -e\,(dh\,v^- + \partial_t h)`, :math:`M(v^+ - v^-) = dh^T\lambda`
    (held contacts stay at rest through it), by ``pin.impulseDynamics`` on the velocity
    relative to the surface (see the module's docstring).

    Args:
        guard: The moving surface.
        restitution: e in [0, 1].
        surface_tol: Largest |h(q, t)| accepted as on the surface.

    Raises:
        InvalidInputError: not a `MovingGuard`, or a restitution outside [0, 1].
    """

    moving = True

    def __init__(self, guard: MovingGuard, *, restitution: float = 1.0, surface_tol: float = SURFACE_TOL) -> None:
        if not isinstance(guard, MovingGuard):
            raise InvalidInputError(f"SurfaceImpact needs a MovingGuard, got {type(guard).__name__}")
        self.guard, self.robot = guard, guard.robot
        self.restitution = inputs.real(restitution, "restitution (in [0, 1])", low=0.0, high=1.0)
        self.surface_tol = inputs.positive(surface_tol, "surface_tol")
        self._local = threading.local()  # a work Data per thread: one map serves simulations in several threads

    def __repr__(self) -> str:
        return f"SurfaceImpact({self.guard!r}, restitution={self.restitution})"

    def apply(self, q: np.ndarray, v: np.ndarray, *, held: Sequence[Contact] = (), t: float = 0.0) -> SurfaceOutcome:
        """The impact at (q, v-) at time t [s]; ``held`` contacts stay pinned.

        Returns:
            The outcome: v+, the impulses [lambda (the surface's), contact impulses...], the rows, the work.

        Raises:
            GuardError: q is off the surface at t, or dh vanishes there.
            InvalidInputError: a bad q, v, t or held list, or dh in the span of the held rows.
        """
        robot, model = self.robot, self.robot.model
        q, v, t = robot.check_q(q), robot.check_v(v), inputs.real(t, "t")
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = model.createData()
        held = _contacts(robot, held, "held")
        surface = self.guard.at(t)
        surface.check_on_surface(q, self.surface_tol)
        dh = surface.checked_gradient(q)
        ht = self.guard.time_derivative(q, t)
        rows, target = dh[None, :], np.array([-ht])
        if held:
            rows = np.vstack([rows, _held_jacobian(robot, data, q, held)])
            _check_rows(rows, f"guard {self.guard.name!r} and the held contacts {[c.frame for c in held]}", held, q,
                        data, 1)
            target = np.concatenate([target, np.zeros(rows.shape[0] - 1)])
        v_s = np.linalg.lstsq(rows, target, rcond=None)[0]  # the surface's velocity, seen in q's coordinates
        w_plus = np.array(pin.impulseDynamics(model, data, q, v - v_s, rows, self.restitution, 0.0))
        _finite_or_singular(w_plus, robot)
        v_plus = v_s + w_plus
        M = robot.mass_matrix(q)
        work = 0.5 * float(v_plus @ M @ v_plus - v @ M @ v)
        rates = (float(dh @ v) + ht, float(dh @ v_plus) + ht)
        return SurfaceOutcome(v_plus, np.array(data.impulse_c), rows, work, rates)

    def at(self, t: float) -> ImpactMap:
        """This map at time t [s], as a map (q, v-) -> v+ (what `bundleimpact.classify` applies)."""
        return _ImpactAt(self, inputs.real(t, "t"))


class _ImpactAt(ImpactMap):
    """A `SurfaceImpact` at a fixed time."""

    def __init__(self, impact: SurfaceImpact, t: float) -> None:
        self.parent, self.t, self.robot = impact, t, impact.robot

    def __repr__(self) -> str:
        return f"{self.parent!r} at t = {self.t:.9g} s"

    def apply(self, q: np.ndarray, v: np.ndarray, *, held: Sequence[Contact] = ()) -> ImpactOutcome:
        return self.parent.apply(q, v, held=held, t=self.t)


def impact_work(result: SimulationResult) -> np.ndarray:
    r"""The kinetic energy each impact of a run gave the robot [J]: :math:`\tfrac12 v^{+T}Mv^+ - \tfrac12 v^{-T}Mv^-`.

    On a moving surface it is the surface's work (the potential does not jump at an impact);
    on a fixed one it is zero for e = 1 and the loss otherwise.

    Raises:
        InvalidInputError: not a `SimulationResult`.
    """
    from bundleimpact.hybrid.results import EventKind, SimulationResult  # results -> _flow -> moving_contacts -> here

    if not isinstance(result, SimulationResult):
        raise InvalidInputError(f"impact_work needs a SimulationResult, got {type(result).__name__}")
    out = []
    for e in result.events:
        if e.kind is EventKind.IMPACT:
            M = result.robot.mass_matrix(e.q)
            out.append(0.5 * float(e.v_plus @ M @ e.v_plus - e.v_minus @ M @ e.v_minus))
    return np.array(out)
