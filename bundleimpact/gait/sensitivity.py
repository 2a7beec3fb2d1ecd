r"""Exact sensitivities of a walker's step: variational equations, saltation matrix, Jacobian of the return map.

One step of a `Walker` is the pinned-stance flow :math:`\dot x = f(x)`,
:math:`x = (q, v)`, with pinocchio's constrained dynamics (stance foot's x and z
pinned), until the swing foot's guard :math:`h(q) = n\cdot p_f(q) = 0`; then the
plastic strike :math:`v^+ = \Delta(q, v^-)` (``pin.impulseDynamics``) and the
quotient `Walker.reduce` R. With the lift L from the shape s = (q_s, v_s),

.. math::
    P(s) = R\big(\Delta(\varphi(t^*(s), L(s)))\big), \qquad
    DP = DR\,\big(\Xi\,\Phi\,DL + f^+\,\partial_s t^*\big), \qquad
    \partial_s t^* = -\frac{\nabla h^T \Phi\,DL}{\nabla h^T f^-},

where :math:`\Phi` solves the variational equation :math:`\dot\Phi = \partial_x f\,\Phi`,
:math:`\Phi(0) = I` (``pin.computeConstraintDynamicsDerivatives``), integrated
with the state by scipy's DOP853, and :math:`\Xi` is the saltation matrix

.. math::
    \Xi = D\Delta + \frac{(f^+ - D\Delta\, f^-)\,\nabla h^T}{\nabla h^T f^-},\qquad
    D\Delta = \begin{pmatrix} I & 0 \\ \partial_q v^+ & \partial_{v} v^+ \end{pmatrix}

(the strike as the constrained acceleration at rest, `bundleimpact._variational.PinnedDynamics.strike`; the
phases, their variational equations and the saltation matrices are those of every exact return-map derivative,
`bundleimpact._variational`). The term :math:`f^+\partial_s t^*`
undoes the saltation's flow after the strike, since P is read at the strike.
The slope enters only through the guard's normal, so
:math:`\partial_\gamma P = DR\,D\Delta\,f^-\,\partial_\gamma t^*` with
:math:`\partial_\gamma t^* = -(t_\gamma\cdot p_f)/(\nabla h^T f^-)`, t the downhill tangent.

**Walkers solved in minimal coordinates** (``stance="minimal"``: the point-mass wheel, the simplest and the
kneed walker) take the same route with the derivatives of their KKT solve
(`bundleimpact.gait._pinned.PinnedSystem`: :math:`\partial_x f` and :math:`D\Delta` from pinocchio's RNEA and
frame-acceleration derivatives, no differences); the event loop's start on the contacts (a latched knee put
at its stop, v projected by a plastic strike) is differentiated too, and a kneed walker's knee strike inside
the step enters by its own saltation matrix, :math:`\Phi \leftarrow \Xi_{knee}\Phi`, before the heel strike.

**The section.** After a strike the released foot is on the slope:
:math:`g(s) = n\cdot(p_r - p_0) = 0`. P maps into that hypersurface Σ, so DP
has an exact zero multiplier that belongs to no gait; the Floquet multipliers
are the eigenvalues of :math:`B^T DP\,B` with B an orthonormal basis of
:math:`T\Sigma = \ker dg` (the quotient section, of dimension ``2 n_s - 1``), less the rows every image
of P also satisfies: a kneed walker's knees latched (angle and rate at their stops), an infinitesimal point
foot planted before the strike (its free momentum zero after it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact._fixed_point import multipliers
from bundleimpact._impact_jacobian import point_velocity_derivative
from bundleimpact._variational import Event, PinnedDynamics, flow_field, integrate, saltation
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.gait._pinned import PinnedFlow, PinnedSystem, pinned_system
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.tolerances import REST_MOMENTUM_TOL, SECTION_TOL, VARIATIONAL_TOL


@dataclass(frozen=True)
class PoincareJacobian:
    """The return map of one step and its exact derivatives.

    Attributes:
        shape: The shape s the step started from (2 n_s,).
        image: P(s) (2 n_s,).
        jacobian: DP(s) on the full shape space (2 n_s, 2 n_s).
        slope_derivative: dP/d(slope) [per rad] (2 n_s,).
        section_basis: Orthonormal basis B of the tangent space of the post-strike section at P(s)
            (2 n_s, 2 n_s - 1).
        section_jacobian: B^T DP B, whose eigenvalues are the Floquet multipliers at a fixed point.
        saltation: The saltation matrix of the strike (2 nv, 2 nv).
        monodromy: Phi DL, the flow's sensitivity to the shape just before the strike (2 nv, 2 n_s).
        period: Step duration t* [s].
        released: The foot that lies on the slope after the strike, in reduced labels.
        foot: The foot that struck (world labels).
        strike_q: Configuration at the strike (nv,).
        v_minus: Velocity just before the strike (nv,) [pinocchio's tangent units].
        v_plus: Velocity just after (nv,).
    """

    shape: np.ndarray
    image: np.ndarray
    jacobian: np.ndarray
    slope_derivative: np.ndarray
    section_basis: np.ndarray
    section_jacobian: np.ndarray
    saltation: np.ndarray
    monodromy: np.ndarray
    period: float
    released: str
    foot: str
    strike_q: np.ndarray
    v_minus: np.ndarray
    v_plus: np.ndarray


class _Minimal:
    """A `bundleimpact.gait._pinned.PinnedSystem` (the minimal-coordinate stance) as a phase's dynamics
    (`bundleimpact._variational.Dynamics`)."""

    def __init__(self, system: PinnedSystem) -> None:
        self.system = system

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        return self.system.solve(q, v)[0]

    def derivatives(self, q: np.ndarray, v: np.ndarray,
                    t: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        a, da_dq, da_dv = self.system.derivatives(q, v)
        return a, da_dq, da_dv, np.zeros(len(v))

    def strike(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.system.impact_derivatives(q, v)


def _stance_dynamics(walker: Walker, foot: str) -> PinnedDynamics:
    """The pinned stance of ``foot`` for ``stance="contact"``: pinocchio's constrained dynamics with the foot's x and z
    pinned (CONTACT_3D, world aligned: a sagittal model has no y motion, its y force is zero; the proximal term
    PROXIMAL_TOL keeps the KKT system regular), and the plastic strike that pins it."""
    cache = walker.__dict__.setdefault("_sensitivity_constraints", {})
    if foot not in cache:
        cache[foot] = PinnedDynamics(walker.robot, [walker.contacts[foot]])
    return cache[foot]


def _dynamics(walker: Walker, contacts: list[Contact], q: np.ndarray) -> PinnedDynamics | _Minimal:
    """The pinned dynamics of a contact set: pinocchio's constrained dynamics for ``stance="contact"`` (one foot),
    else the `PinnedSystem` of the set (feet and knee latches)."""
    if walker.split is None:
        return _stance_dynamics(walker, contacts[0].frame)
    cache = walker.__dict__.setdefault("_sensitivity_systems", {})
    return _Minimal(pinned_system(walker.split, cache, contacts, q))


def _check_walker(walker: object) -> Walker:
    if not isinstance(walker, Walker):
        raise InvalidInputError(f"walker must be a bi.gait.Walker, got {type(walker).__name__}")
    model = walker.robot.model
    if model.nq != model.nv:
        raise InvalidInputError(f"exact sensitivities need joints with one coordinate per rate (nq = nv); "
                                f"{walker.robot.name} has nq = {model.nq}, nv = {model.nv}")
    return walker


def _foot_jacobian(walker: Walker, q: np.ndarray, foot: str) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), linear world-aligned Jacobian (3, nv)) of a foot."""
    model, data = walker.robot.model, walker._data
    fid = walker.robot.frame_id(foot)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    return data.oMf[fid].translation.copy(), J.copy()


def _lift_jacobian(walker: Walker, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    r"""DL (2 nv, 2 n_s): q_b = -p_0(q_s) and J_b v_b = -J_s v_s, so J_b dq_b = -J_s dq_s and
    J_b dv_b = -J_s dv_s - \partial_q(J v) dq (the foot's velocity derivative, pinocchio's WORLD one moved to
    the foot: :math:`\partial(\dot p) = \partial v_O - [p]_\times \partial\omega + [\omega]_\times J`)."""
    model, data = walker.robot.model, walker._data
    foot = walker.spec.feet[0]
    fid = walker.robot.frame_id(foot)
    nv, b, s = model.nv, walker.base_v, walker.shape_v
    _, J = _foot_jacobian(walker, q, foot)
    pin.computeForwardKinematicsDerivatives(model, data, q, v, np.zeros(nv))
    pin.updateFramePlacements(model, data)
    dpdot_dq = point_velocity_derivative(model, data, fid, np.zeros(3))[:3]
    rows = [0, 2]
    Jb_inv = np.linalg.inv(J[np.ix_(rows, b)])
    ns = len(s)
    dq = np.zeros((nv, ns))
    dq[s, :] = np.eye(ns)
    dq[b, :] = -Jb_inv @ J[np.ix_(rows, s)]
    DL = np.zeros((2 * nv, 2 * ns))
    DL[:nv, :ns] = dq
    DL[nv + np.array(s), ns:] = np.eye(ns)
    DL[nv + np.array(b), ns:] = -Jb_inv @ J[np.ix_(rows, s)]
    DL[nv + np.array(b), :ns] = -Jb_inv @ (dpdot_dq[rows] @ dq)
    return DL


def _reduce_jacobian(walker: Walker, stance: str) -> np.ndarray:
    """DR (2 n_s, 2 nv): the leg swap permutes coordinates, a spoke turn shifts one; both are affine."""
    model = walker.robot.model
    perm = np.arange(model.nv)
    if walker.spec.swap and stance != walker.spec.feet[0]:
        for a, c in walker.spec.swap:
            ia, ic = model.joints[walker.robot.joint_id(a)].idx_v, model.joints[walker.robot.joint_id(c)].idx_v
            perm[ia], perm[ic] = ic, ia
    P = np.eye(model.nv)[perm]
    s = walker.shape_v
    return np.block([[P[s], np.zeros((len(s), model.nv))], [np.zeros((len(s), model.nv)), P[s]]])


def section_basis(walker: Walker, shape: np.ndarray, released: str) -> np.ndarray:
    """Orthonormal basis of the post-strike section's tangent space: ker dg, g(s) = n . (p_released - p_0), and for
    a kneed walker the knees' angles and rates too (both knees are latched through the heel strike: at rest at
    their stops in every image of P)."""
    q, _ = walker.lift(shape)
    _, Jr = _foot_jacobian(walker, q, released)
    _, J0 = _foot_jacobian(walker, q, walker.spec.feet[0])
    ns = len(walker.shape_v)
    dg = np.zeros(2 * ns)
    dg[:ns] = (walker.normal @ (Jr - J0))[walker.shape_v]
    if np.linalg.norm(dg) < SECTION_TOL:
        raise BundleImpactError(f"the section g = n . (p_{released} - p_0) = 0 is singular here (|dg| = 0)")
    rows = [dg]
    model = walker.robot.model
    for knee in walker.spec.knees:
        j = model.joints[walker.robot.joint_id(knee)]
        for k in (walker.shape_q.index(j.idx_q), ns + walker.shape_v.index(j.idx_v)):
            rows.append(np.eye(2 * ns)[k])
    rows += _resting_light_rows(walker, shape)
    G = np.array(rows)
    _, _, vt = np.linalg.svd(G)
    return vt[len(rows):].T


def _resting_light_rows(walker: Walker, shape: np.ndarray) -> list[np.ndarray]:
    r"""Gradients in the shape of :math:`c(s) = E^T M_l(q) v`, the infinitesimal bodies' momentum along their free
    directions E, where it vanishes at ``shape``: an infinitesimal point foot planted before the strike leaves the
    strike with :math:`E^T M_l v^+ = E^T M_l v^- = 0` (the bordered row of the strike), so every image of P
    lies there (Garcia's :math:`\dot\phi^+ = (1 - \cos 2\theta)\,\dot\theta^+`) and its normal carries no
    multiplier."""
    split = walker.split
    if split is None or split.light_model is None or split.light_data is None:
        return []
    q, v = walker.lift(shape)
    system = pinned_system(split, walker.__dict__.setdefault("_sensitivity_systems", {}),
                           [walker.contacts[walker.spec.feet[0]]], q)
    if not len(system.E):
        return []
    _, Ml = split.mass_matrices(q)
    assert Ml is not None
    c = (Ml @ v)[system.E]
    if np.abs(c).max() > REST_MOMENTUM_TOL * max(1e-300, float(np.abs(Ml).max() * np.abs(v).max())):
        return []
    zero = np.zeros(len(v))
    dq = pin.computeRNEADerivatives(split.light_model, split.light_data, q, zero, v)[0].copy()
    dq -= pin.computeGeneralizedGravityDerivatives(split.light_model, split.light_data, q)
    DL = _lift_jacobian(walker, q, v)
    nv = len(v)
    grad = (dq[system.E] @ DL[:nv] + Ml[system.E] @ DL[nv:])
    return [g / np.linalg.norm(g) for g in grad]


def released_foot(walker: Walker, shape: np.ndarray) -> str:
    """The foot other than ``feet[0]`` that lies closest to the slope at a post-strike shape."""
    q, _ = walker.lift(shape)
    p0 = walker.foot(q, walker.spec.feet[0])
    heights = {f: abs(float(walker.normal @ (walker.foot(q, f) - p0))) for f in walker.spec.feet[1:]}
    return min(heights, key=lambda f: heights[f])


def poincare_jacobian(walker: Walker, shape: np.ndarray, *, t_max: float = 10.0,
                      tol: float = VARIATIONAL_TOL) -> PoincareJacobian:
    """One step from ``shape`` with the exact derivatives of the return map (see the module's formulas).

    Args:
        walker: A `Walker` whose joints have nq = nv (prismatic and revolute joints).
        shape: Post-strike shape (q_s, v_s), ``feet[0]`` in stance.
        t_max: Longest step [s].
        tol: Relative and absolute tolerance of DOP853 on the state and its sensitivity.

    Raises:
        InvalidInputError: a bad walker, shape, t_max or tol.
        BundleImpactError: no foot strikes within t_max, or a strike grazes.
    """
    walker = _check_walker(walker)
    ns = len(walker.shape_v)
    shape = inputs.vector(shape, 2 * ns, "shape")
    t_max, tol = inputs.positive(t_max, "t_max"), inputs.positive(tol, "tol")
    nv = walker.robot.model.nv
    feet = walker.spec.feet
    q, v = walker.lift(shape)
    Phi = _lift_jacobian(walker, q, v)
    contacts = walker.stance_contacts(q, feet[0]) if walker.split is not None else [walker.contacts[feet[0]]]
    stance = _dynamics(walker, contacts, q)
    if isinstance(stance, _Minimal):
        q, v, Phi = _start_on_contacts(walker, contacts, stance, q, v, Phi)
    t = 0.0
    while True:  # phases: knee strikes inside the step, until a foot strikes
        t, event, q, v, Phi = _phase(walker, stance, contacts, t, q, v, Phi, t_max, tol)
        f_minus = flow_field(stance, q, v)
        grad_h = _guard_gradient(walker, q, event)
        hdot = float(grad_h @ f_minus)
        if hdot > 0:
            raise BundleImpactError(f"the strike of {event} at t = {t:.6g} s crosses the guard the wrong way, from "
                                    f"below (dh/dt = {hdot:.3g} > 0): no impact there (a walker that fell through "
                                    "or started under its ground)")
        if not hdot < 0:
            raise BundleImpactError(f"the strike of {event} at t = {t:.6g} s grazes (dh/dt = {hdot:.3g})")
        if event in walker.contacts:
            held = [c for c in contacts if c.frame not in walker.contacts]  # the knee latches stay
            new = _dynamics(walker, [walker.contacts[event], *held], q)
        else:
            held = [*contacts, walker.locks[event]]
            new = _dynamics(walker, held, q)
        v_plus, dvp_dq, dvp_dv = new.strike(q, v)
        DDelta = np.block([[np.eye(nv), np.zeros((nv, nv))], [dvp_dq, dvp_dv]])
        xi, _ = saltation(DDelta, f_minus, flow_field(new, q, v_plus), grad_h)
        if event in walker.contacts:
            break
        Phi, v, stance, contacts = xi @ Phi, v_plus, new, held
    foot = event
    dt_ds = -(grad_h @ Phi) / hdot
    DR = _reduce_jacobian(walker, foot)
    f_plus = flow_field(new, q, v_plus)
    D = DR @ (xi @ Phi + np.outer(f_plus, dt_ds))
    p = walker.foot(q, foot)
    dt_dslope = -float(walker.tangent @ p) / hdot
    dslope = DR @ (DDelta @ f_minus) * dt_dslope
    image = walker.reduce(q, v_plus, foot)
    released = released_foot(walker, image)
    B = section_basis(walker, image, released)
    return PoincareJacobian(shape, image, D, dslope, B, B.T @ D @ B, xi, Phi, float(t), released,
                            foot, q.copy(), v.copy(), v_plus)


def _start_on_contacts(walker: Walker, contacts: list[Contact], stance: _Minimal, q: np.ndarray, v: np.ndarray,
                       Phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The event loop's start (`bundleimpact.gait._pinned.simulate_pinned`) with its derivative: q projected onto
    the latches (a knee at its stop; feet anchored where they are), :math:`\delta q \mapsto (I - J^+ E_k)\,\delta q`
    with :math:`E_k` the latches' rows, then v by a plastic strike onto the contacts."""
    nv = walker.robot.model.nv
    locks = [c for c in contacts if c.frame not in walker.contacts]
    if locks:
        flow = PinnedFlow(walker.robot, walker.split)  # type: ignore[arg-type]  # minimal stance: a split
        flow.set_contacts(contacts, q)
        q, _ = flow.project(q, np.zeros(nv))
        J = stance.system.jacobian(q, stance.system._data)
        rows = np.zeros_like(J)
        i = 0
        for c in contacts:
            if c in locks:
                rows[i:i + c.dim] = c.jacobian(stance.system._data)
            i += c.dim
        Pq = np.eye(nv) - np.linalg.pinv(J) @ rows
        Phi = np.vstack([Pq @ Phi[:nv], Phi[nv:]])
    v, dvq, dvv = stance.strike(q, v)
    return q, v, np.vstack([Phi[:nv], dvq @ Phi[:nv] + dvv @ Phi[nv:]])


def _guard_gradient(walker: Walker, q: np.ndarray, event: str) -> np.ndarray:
    """The gradient (2 nv,) of a foot's guard n . p_f(q) or a knee's q_k - stop, in (q, v)."""
    nv = walker.robot.model.nv
    grad = np.zeros(2 * nv)
    if event in walker.contacts:
        grad[:nv] = walker.normal @ _foot_jacobian(walker, q, event)[1]
    else:
        grad[walker.robot.model.joints[walker.locks[event].joint_id].idx_v] = 1.0
    return grad


def _phase(walker: Walker, stance: PinnedDynamics | _Minimal, contacts: list[Contact], t0: float, q: np.ndarray,
           v: np.ndarray, Phi: np.ndarray, t_max: float, tol: float,
           ) -> tuple[float, str, np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the state and its sensitivity Phi (2 nv, 2 n_s) from t0 with ``contacts`` pinned
    (`bundleimpact._variational.integrate`) until a swing foot strikes or a free knee reaches its stop: (t, the foot
    or knee, q, v, Phi) there.

    Raises:
        BundleImpactError: neither happens by t_max, or the walker falls first (its center of mass reaches the
            slope through the stance foot: the pinned dynamics would run on through it).
    """
    model = walker.robot.model
    active = {c.frame for c in contacts}
    stance_foot = next(c.frame for c in contacts if c.frame in walker.contacts)

    def foot_guard(foot: str) -> Event:
        def h(_t: float, q: np.ndarray) -> float:
            return float(walker.normal @ walker.foot(q, foot)) if walker.strikes(q, (stance_foot,), foot) else 1.0
        return h

    def knee_guard(knee: str) -> Event:
        lock = walker.locks[knee]
        k = model.joints[lock.joint_id].idx_q
        return lambda _t, q: float(q[k] - lock.value)

    work = model.createData()
    pivot = float(walker.normal @ walker.foot(q, stance_foot))  # the stance foot is pinned: its height stays

    def fallen(_t: float, q: np.ndarray) -> float:  # the center of mass's height over the stance foot's slope
        return float(walker.normal @ pin.centerOfMass(model, work, q)) - pivot

    names = [f for f in walker.spec.feet if f != stance_foot] + [k for k in walker.locks if k not in active]
    events = [foot_guard(n) if n in walker.contacts else knee_guard(n) for n in names]
    watch = [fallen] if fallen(t0, q) > 0.0 else []  # a shape that starts down there is left to the strikes' checks
    end = integrate(stance, model, t0, q, v, Phi, t_max, tol, events=[*events, *watch])
    if end.event is None:
        raise BundleImpactError(f"no foot strike within t_max = {t_max} s")
    if end.event == len(events):  # down on the slope: the pinned dynamics would run on through it until t_max
        raise BundleImpactError(f"the walker falls: its center of mass reaches the slope at t = {end.t:.6g} s "
                                "with no foot strike before")
    return end.t, names[end.event], end.q, end.v, end.sensitivity


def floquet_multipliers(jac: PoincareJacobian) -> np.ndarray:
    """Eigenvalues of the section Jacobian B^T DP B, by decreasing modulus."""
    if not isinstance(jac, PoincareJacobian):
        raise InvalidInputError(f"jac must be a PoincareJacobian, got {type(jac).__name__}")
    return multipliers(jac.section_jacobian)
