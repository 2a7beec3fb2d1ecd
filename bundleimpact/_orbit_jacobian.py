r"""The exact Jacobian of a hybrid return map: the phases' variational equations and the events' saltation matrices.

The state is extended by time, :math:`X = (t, q, v)`, with the flow :math:`F(X) = (1, v, a(t, q, v))` and guards
:math:`H(X) = h(q, t)`. Along each phase between events the sensitivity :math:`\Psi` solves the variational
equations from :math:`\Psi(t_k) = I` (`bundleimpact._variational.integrate`, DOP853 at `VARIATIONAL_TOL`, the
time row constant); an impact :math:`\Delta(t, q, v) = (t, q, v^+)` at :math:`H = 0` contributes the saltation
matrix (`bundleimpact._variational.saltation`)

.. math::
    \Xi = D\Delta + \frac{(F^+ - D\Delta\,F^-)\,\nabla H^T}{\nabla H^T F^-}, \qquad
    \nabla H = (\partial_t h, dh, 0),

so that a return through impacts 1..n has :math:`D = \Xi_n\Psi_n \cdots \Xi_1\Psi_1 + F^+_n\,\partial t^*`
with :math:`\partial t^* = -\nabla H_n^T\Psi_n\cdots / (\nabla H_n^T F^-_n)` read at the last impact.
The flow is pinocchio's ABA, or its constrained dynamics with world contacts ("point", "flat", and "planar" on a
robot that stays in the x-z plane, where pinocchio's 3D contact has a zero y row), with their derivatives
(`bundleimpact._variational.PinnedDynamics`: ``computeABADerivatives``,
``computeConstraintDynamicsDerivatives``). An impact (`ElasticImpact` on a fixed guard, `SurfaceImpact` on a
moving plane, with or without world contacts held through it) is one impulse problem on the rows
:math:`[dh; J_c]`, differentiated exactly with the moving guard's :math:`\partial_t h, \partial_t^2 h`
(`bundleimpact._impact_jacobian`); a strike that makes contacts (a `Reset` adding them, plastic) is
:math:`v^+ = a_c(q, 0, \tau = M v + g)`, the constrained acceleration at rest under ``pin.rnea(q, 0, v)``
(`PinnedDynamics.strike`). A symmetry S applied to the returned state enters through its Jacobian DS, given by
the caller.

Joints with nq != nv (a free flyer, spherical, planar, unbounded revolute joints): variations are
:math:`q \oplus \delta q` in pinocchio's tangent space, in which its derivatives are given; the flow's
:math:`\dot{\delta q} = \delta v - \mathrm{ad}_v\,\delta q` (`bundleimpact._variational.tangent_flow`), a phase
integrated in the chart :math:`q_0 \oplus \xi`, the guard's Hessian not symmetrised.

A lift-off (a contact's normal force :math:`g = n\cdot\lambda` reaching zero, falling) has no jump: its saltation
is :math:`I + (F^+ - F^-)\,\nabla g^T / (\nabla g^T F^-)`, :math:`\nabla g = (\partial_t g, \partial_q g,
\partial_v g)` from pinocchio's ``dlambda_dq``, ``dlambda_dv`` (and ``dlambda_dtau`` with a control), F^- the
constrained flow with the contact, F^+ without it. Several contacts released at once are one such event when their
forces vanish on one surface (unit gradients within `RELEASE_TOL`: redundant rows, such as two feet of one
translating body); otherwise a perturbation releases them in turn and the map has no derivative there (refused).

A control :math:`\tau(t, q, v)` adds :math:`\partial a/\partial\tau\,(\partial_q\tau, \partial_v\tau, \partial_t\tau)`
to the flow's derivative (and :math:`\partial\lambda/\partial\tau` to a normal force's), its derivative from
`bundleimpact._control_jacobian`.

Not differentiated (``jacobian="auto"`` takes central differences): contacts on moving surfaces (`MovingContact`),
a control without a derivative, a moving plane without its acceleration, a JointPD's contact-consistent
feed-forward on a floating base, a release with a pulling force or in turn, an impact that changes the contacts
it holds, a strike on several guards at once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from bundleimpact._control_jacobian import why_not
from bundleimpact._impact_jacobian import impact_derivative, time_terms
from bundleimpact._variational import LIE as _LIE
from bundleimpact._variational import NotDifferentiable, PinnedDynamics, flow_field, integrate, saltation
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import FrameGuard, JointGuard
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.moving import MovingPlane, SurfaceImpact, VibratingTable
from bundleimpact.hybrid.moving_contacts import MovingContact
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, ImpactEvent, SimulationResult
from bundleimpact.robot import Robot
from bundleimpact.tolerances import FORCE_EVENT_TOL, RELEASE_TOL, VARIATIONAL_TOL

__all__ = ["NotDifferentiable", "held_impact_derivative", "impact_derivative", "return_derivative", "unsupported"]

_Pinned = PinnedDynamics
"""The flow of a phase (the name the tests use)."""


def _plain(c: object) -> bool:
    """A world contact of a kind pinocchio's constraint models pin (a `Contact` itself, not a subclass), or a
    `MovingContact` on a surface whose jerk is known (`bundleimpact._surface_drive`)."""
    if type(c) is MovingContact:
        return type(c.surface) is VibratingTable
    return type(c) is Contact and c.kind in ("point", "flat", "planar")


def unsupported(robot: Robot, resets: Sequence[Reset], contacts: Sequence[object], symmetry: object,
                symmetry_jacobian: object = None, control: object = None) -> str | None:
    """Why the exact Jacobian cannot be computed for this system (None if it can)."""
    if why_not(control) is not None:
        return why_not(control)
    odd = [j.shortname() for j in robot.model.joints[1:] if j.nq != j.nv and j.shortname() not in _LIE]
    if odd:
        return (f"{robot.name} has joints with nq != nv of kinds {sorted(set(odd))}: the variational flow handles "
                f"{sorted(_LIE)} and unbounded revolute joints")
    if not all(_plain(c) for c in contacts) or not all(_plain(c) for r in resets for c in r.add):
        return ("only world contacts (Contact of kind point, flat or planar) and contacts on a VibratingTable (whose "
                "jerk is known) are differentiated exactly")
    if symmetry is not None and symmetry_jacobian is None:
        return "a symmetry needs its Jacobian (symmetry_jacobian=) for the exact Jacobian"
    for r in resets:
        riding = all(getattr(c, "surface", None) is r.guard for c in r.add)  # a strike making contacts on its plane
        strike = r.impact is None and bool(r.add) and r.restitution == 0.0 and (not r.guard.moving or riding)
        if not (strike or isinstance(r.impact, ElasticImpact | SurfaceImpact)) or not isinstance(
                r.guard, JointGuard | FrameGuard | MovingPlane):
            return (f"reset on {r.guard.name!r}: only ElasticImpact / SurfaceImpact maps and plastic strikes on "
                    "JointGuard, FrameGuard and MovingPlane guards are differentiated exactly")
        if isinstance(r.guard, MovingPlane):
            try:
                r.guard.acceleration(0.0)
            except InvalidInputError:
                return f"the motion of {r.guard.name!r} gives no acceleration (the impact's d2h/dt2 needs it)"
    return None


def held_impact_derivative(reset: Reset, q: np.ndarray, v: np.ndarray,
                           held: Sequence[Contact]) -> tuple[np.ndarray, np.ndarray]:
    """(v+, D Delta) of an `ElasticImpact` on a fixed guard with ``held`` world contacts pinned through it
    (`bundleimpact._impact_jacobian.impact_derivative` at t = 0)."""
    return impact_derivative(reset, 0.0, q, v, held)


def _vector_field(flow: PinnedDynamics, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
    """F = (1, v, a) (2 nv + 1,) of a phase's flow at time t."""
    return np.concatenate([[1.0], flow_field(flow, q, v, t)])


def _phase(flow: PinnedDynamics, t0: float, q: np.ndarray, v: np.ndarray, t1: float, tol: float) -> np.ndarray:
    """Psi (2 nv + 1, 2 nv + 1) of a phase's flow from (t0, q, v) over [t0, t1] (`bundleimpact._variational`)."""
    eye = np.eye(2 * flow.model.nv + 1)
    end = integrate(flow, flow.model, t0, q, v, eye[1:], t1, tol, time_row=eye[0])
    return np.vstack([eye[:1], end.sensitivity])


def _normal_force(flow: PinnedDynamics, ev: ImpactEvent, frame: str) -> tuple[float, np.ndarray]:
    """(f_n, its gradient (t, q, v) (2 nv + 1,)) of contact ``frame`` just before the lift-off ``ev``: n . lambda (the
    force on the robot) and its derivatives."""
    contact = flow.contacts[[c.frame for c in flow.contacts].index(frame)]
    if contact.normal is None:
        raise NotDifferentiable(f"the contact {frame!r} has no normal: its release is no force event")
    n = np.asarray(contact.normal, dtype=float)
    lam, dq, dv, dt = flow.forces(ev.q, ev.v_minus, ev.time)
    rows = flow.force_rows(frame)
    return float(n @ lam[rows]), np.concatenate([[n @ dt[rows]], n @ dq[rows], n @ dv[rows]])


def _lift_off(robot: Robot, flow: PinnedDynamics, after: PinnedDynamics, ev: ImpactEvent) -> np.ndarray:
    r"""The saltation matrix of a lift-off (no jump): the event :math:`f_n = 0` switches the flow. Several contacts
    released at once are one event when their normal forces vanish on one surface to first order (parallel
    gradients, so a perturbation releases them within a second-order time of each other)."""
    weight = pin.computeTotalMass(robot.model) * float(np.linalg.norm(robot.model.gravity.linear))
    grads = []
    for frame in ev.released:
        fn, grad = _normal_force(flow, ev, frame)
        if abs(fn) > FORCE_EVENT_TOL * max(weight, 1.0):
            raise NotDifferentiable(f"the lift-off of {frame!r} at t = {ev.time:.9g} s is not a transversal crossing "
                                    "of f_n = 0 (released at once, with a pulling force)")
        grads.append(grad / np.linalg.norm(grad))
    if any(np.linalg.norm(g - grads[0]) > RELEASE_TOL for g in grads[1:]):
        raise NotDifferentiable(f"the contacts {list(ev.released)} released together at t = {ev.time:.9g} s vanish "
                                "on different surfaces (a perturbation releases them in turn): not differentiable")
    f_minus = _vector_field(flow, ev.q, ev.v_minus, ev.time)
    f_plus = _vector_field(after, ev.q, ev.v_minus, ev.time)
    xi, rate = saltation(np.eye(len(f_minus)), f_minus, f_plus, grads[0])
    if rate >= 0.0:
        raise NotDifferentiable(f"the lift-off of {list(ev.released)} at t = {ev.time:.9g} s is not a transversal "
                                "crossing of f_n = 0 (grazing)")
    return xi


def return_derivative(robot: Robot, resets: Sequence[Reset], runs: Sequence[SimulationResult],
                      contacts: Sequence[Contact] = (), start: tuple[np.ndarray, np.ndarray] | None = None,
                      tol: float = VARIATIONAL_TOL, control: object = None) -> np.ndarray:
    """D (2 nv + 1, 2 nv + 1): the derivative of the state (t', q', v') just after the last impact of ``runs``
    (consecutive runs of one return, each from the state just after the previous one's last impact; the first
    with ``contacts`` active) with respect to the extended state at the first run's start, or, given ``start``
    = (q, v) before the simulation put v on the contacts (J v = 0, or the surfaces' velocity for contacts on moving
    ones: a plastic projection), with respect to it.

    Raises:
        NotDifferentiable: an event the exact Jacobian does not handle (a lift-off that is no crossing of f_n = 0,
            an impact that changes the contacts it holds, a contact made and released at one strike).
        InvalidInputError: failed variational equations, or a return without an impact.
    """
    nv = robot.model.nv
    pool = {c.frame: c for c in [*contacts, *(c for r in resets for c in r.add)]}
    flows: dict[tuple[str, ...], _Pinned] = {}

    def pinned(active: Sequence[Contact], q: np.ndarray) -> _Pinned:
        key = tuple(c.frame for c in active)
        if key not in flows:
            flows[key] = _Pinned(robot, active, control)
            flows[key].check(q)
        return flows[key]

    D = np.eye(2 * nv + 1)
    last = None
    active = list(contacts)
    for run in runs:
        t, q, v = float(run.t[0]), run.q[0], run.v[0]
        for ev in run.events:
            if ev.kind not in (EventKind.IMPACT, EventKind.LIFT_OFF):
                raise NotDifferentiable(f"the exact Jacobian handles impacts, strikes and lift-offs only, got a "
                                        f"{ev.kind} of {list(ev.released)} at t = {ev.time:.9g} s")
            flow = pinned(active, q)
            Psi = _phase(flow, t, q, v, ev.time, tol)
            if ev.kind is EventKind.LIFT_OFF:  # no jump; the event f_n(q, v) = 0 switches the flow
                after = [c for c in active if c.frame not in ev.released]
                D = _lift_off(robot, flow, pinned(after, ev.q), ev) @ Psi @ D
                t, q, v, active = ev.time, ev.q, ev.v_plus, after
                continue
            r = resets[ev.guard_index]
            if r.impact is None and r.add:  # a strike: plastic, pinning the contacts that stay made
                made = {c.frame for c in r.add}
                if any(f in made for f in ev.released) or len(ev.guard_indices) > 1:
                    raise NotDifferentiable(f"the strike at t = {ev.time:.9g} s releases what it makes, or strikes "
                                            "several guards at once: not differentiated exactly")
                after = [pool[f] for f in ev.contact_frames if f not in ev.released]
                v_plus, dvq, dvv, dvt = pinned(after, ev.q).strike_on_surfaces(ev.q, ev.v_minus, ev.time)
                DDelta = np.eye(2 * nv + 1)
                DDelta[1 + nv:, 0], DDelta[1 + nv:, 1:1 + nv], DDelta[1 + nv:, 1 + nv:] = dvt, dvq, dvv
            else:  # an impact, with the contacts held through it: one impulse problem on [dh; J_c]
                after = [pool[f] for f in ev.contact_frames if f not in ev.released] if active and ev.contact_frames \
                    else active
                if [c.frame for c in after] != [c.frame for c in active] or (active and r.remove):
                    raise NotDifferentiable(f"the impact on {r.guard.name!r} at t = {ev.time:.9g} s changes the "
                                            "contacts it holds: not differentiated exactly")
                if any(getattr(c, "moving", False) for c in active):
                    raise NotDifferentiable(f"the impact on {r.guard.name!r} at t = {ev.time:.9g} s holds contacts on "
                                            "moving surfaces through it: not differentiated exactly")
                v_plus, DDelta = impact_derivative(r, ev.time, ev.q, ev.v_minus, active)
            f_minus = _vector_field(flow, ev.q, ev.v_minus, ev.time)
            f_plus = _vector_field(pinned(after, ev.q), ev.q, v_plus, ev.time)
            ht, _ = time_terms(r.guard, ev.time)
            grad = np.concatenate([[ht], r.guard.at(ev.time).gradient(ev.q), np.zeros(nv)])
            xi, rate = saltation(DDelta, f_minus, f_plus, grad)
            before = Psi @ D
            D = xi @ before
            last = (f_plus, grad, rate, before)
            t, q, v, active = ev.time, ev.q, ev.v_plus, after
    if last is None:
        raise InvalidInputError("the return has no impact: no saltation to apply")
    f_plus, grad, rate, before = last
    D = D + np.outer(f_plus, -(grad @ before) / rate)
    if contacts and start is not None:  # the simulation's first velocity projection onto J v = 0
        _, dvq, dvv, dvt = pinned(list(contacts), start[0]).strike_on_surfaces(*start, float(runs[0].t[0]))
        Pi = np.eye(2 * nv + 1)
        Pi[1 + nv:, 0], Pi[1 + nv:, 1:1 + nv], Pi[1 + nv:, 1 + nv:] = dvt, dvq, dvv
        D = D @ Pi
    return D
