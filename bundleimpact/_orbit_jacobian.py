r"""The exact Jacobian of a hybrid return map: variational equations, impact derivatives, saltation matrices.

The state is extended by time, :math:`X = (t, q, v)`, with the flow :math:`F(X) = (1, v, a(q, v))`
(pinocchio's ABA, ``pin.computeABADerivatives`` for :math:`\partial_q a, \partial_v a`) and guards
:math:`H(X) = h(q, t)`. Along each phase between impacts the sensitivity :math:`\Psi` solves

.. math::
    \dot\Psi = DF\,\Psi, \qquad DF = \begin{pmatrix} 0 & 0 & 0 \\ 0 & 0 & I \\ 0 & \partial_q a & \partial_v a
    \end{pmatrix}, \qquad \Psi(t_k) = I,

integrated with the state by scipy's DOP853 (`VARIATIONAL_TOL`); an impact
:math:`\Delta(t, q, v) = (t, q, v^+)` at :math:`H = 0` contributes the saltation matrix

.. math::
    \Xi = D\Delta + \frac{(F^+ - D\Delta\,F^-)\,\nabla H^T}{\nabla H^T F^-}, \qquad
    \nabla H = (\partial_t h, dh, 0),

so that a return through impacts 1..n has :math:`D = \Xi_n\Psi_n \cdots \Xi_1\Psi_1 + F^+_n\,\partial t^*`
with :math:`\partial t^* = -\nabla H_n^T\Psi_n\cdots / (\nabla H_n^T F^-_n)` read at the last impact.
The impact :math:`v^+ = v - (1+e)\,u\,w / c` (`ElasticImpact`, `SurfaceImpact`; :math:`u = dh\,v +
\partial_t h`, :math:`w = M^{-1}dh^T`, :math:`c = dh\,w`) is differentiated exactly: :math:`\partial_k M =
C(q, e_k) + C(q, e_k)^T` (``pin.computeCoriolisMatrix``) and the guard's Hessian, zero for a `JointGuard`
and for a plane reached by a frame point :math:`x(q)` (`FrameGuard`, `MovingPlane`, `VibratingTable`)
:math:`H_{kj} = n\cdot\partial_k \dot x|_{v = e_j}`, :math:`\partial\dot x = \partial v_O - [x]_\times
\partial\omega + [\omega]_\times J_x` (``pin.getFrameVelocityDerivatives`` in WORLD).

With contacts (world `Contact` objects: "point", "flat", and "planar" on a robot that stays in the x-z
plane, where pinocchio's 3D contact has a zero y row) the flow of a phase is pinocchio's constrained
dynamics and its derivatives ``pin.computeConstraintDynamicsDerivatives``; a strike that makes contacts
(a `Reset` adding them, plastic) is :math:`v^+ = a_c(q, 0, \tau = M v + g)`, the constrained acceleration
at rest under the torque ``pin.rnea(q, 0, v)``, so :math:`\partial_q v^+ = \partial_q a_c + \partial_\tau
a_c\,\partial_q \mathrm{RNEA}` and :math:`\partial_v v^+ = \partial_\tau a_c\,M`. A symmetry S applied to the
returned state enters through its Jacobian DS, given by the caller.

An `ElasticImpact` on a fixed guard with world contacts held through it is one impulse problem on the rows
:math:`R = [dh; J_c]` (`held_impact_derivative`): its derivative carries :math:`\partial_q J_c` from pinocchio's
frame velocity derivatives, and the flow on both sides of it is the constrained one.

Joints with nq != nv (a free flyer, spherical, planar, unbounded revolute joints): variations are
:math:`q \oplus \delta q` in pinocchio's tangent space, in which its derivatives are given; the flow's
:math:`\dot{\delta q} = \delta v - \mathrm{ad}_v\,\delta q` (`_tangent_flow`), a phase integrated in the chart
:math:`q_0 \oplus \xi` (:math:`\dot\xi` from ``pin.dIntegrate``), the guard's Hessian not symmetrised.

A lift-off (one contact's normal force :math:`g = n\cdot\lambda` reaching zero, falling) has no jump: its saltation
is :math:`I + (F^+ - F^-)\,\nabla g^T / (\nabla g^T F^-)`, :math:`\nabla g = (0, \partial_q g, \partial_v g)` from
pinocchio's ``dlambda_dq``, ``dlambda_dv``, F^- the constrained flow with the contact, F^+ without it.

A control :math:`\tau(t, q, v)` adds :math:`\partial a/\partial\tau\,(\partial_q\tau, \partial_v\tau, \partial_t\tau)`
to the flow's derivative (and :math:`\partial\lambda/\partial\tau` to a normal force's), its derivative from
`bundleimpact._control_jacobian`.

Supported: vector-space joints and those, controls with a derivative, resets that are impacts on those guards
(with or without world contacts held through them) or plastic strikes making such contacts, single lift-offs
crossing f_n = 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from bundleimpact._control_jacobian import torque_law, why_not
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import KINDS as _KINDS
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import FrameGuard, Guard, JointGuard
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.moving import MovingPlane, SurfaceImpact
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, SimulationResult
from bundleimpact.robot import Robot
from bundleimpact.tolerances import FORCE_EVENT_TOL, PROXIMAL_TOL, SAGITTAL_TOL, VARIATIONAL_TOL


class NotDifferentiable(InvalidInputError):
    """An event of the return that the exact Jacobian does not handle (``jacobian="auto"`` then takes central
    differences)."""


def _plain(c: object) -> bool:
    """A world contact of a kind pinocchio's constraint models pin (a `Contact` itself, not a subclass)."""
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
        return "only world contacts (Contact of kind point, flat or planar) are differentiated exactly"
    if symmetry is not None and symmetry_jacobian is None:
        return "a symmetry needs its Jacobian (symmetry_jacobian=) for the exact Jacobian"
    for r in resets:
        strike = r.impact is None and bool(r.add) and r.restitution == 0.0 and not r.guard.moving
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


_LIE = {"JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical"}
"""Joints with nq != nv whose tangent flow has an ad term (unbounded revolute joints, SO(2), have none)."""


def _tangent_flow(model: pin.Model, v: np.ndarray) -> np.ndarray | None:
    r"""K(v) (nv, nv) in :math:`\dot{\delta q} = K(v)\,\delta q + \delta v` for variations :math:`q \oplus \delta q`
    (pinocchio's right-composed integrate :math:`q\exp(v)`): :math:`K = -\mathrm{ad}_v` per joint of `_LIE`
    (``pin.Motion(v).action`` for a free flyer, :math:`[\omega]_\times` for a spherical joint, se(2)'s ad for a
    planar one), zero elsewhere; None when every joint has nq = nv."""
    if model.nq == model.nv:
        return None
    K = np.zeros((model.nv, model.nv))
    for j in model.joints[1:]:
        i, kind, w = j.idx_v, j.shortname(), v[j.idx_v:j.idx_v + j.nv]
        if kind == "JointModelFreeFlyer":
            K[i:i + 6, i:i + 6] = -pin.Motion(w).action
        elif kind == "JointModelSpherical":
            K[i:i + 3, i:i + 3] = -pin.skew(w)
        elif kind == "JointModelPlanar":
            K[i:i + 3, i:i + 3] = -np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [0.0, 0.0, 0.0]])
    return K


class _Pinned:
    """Pinocchio's constrained dynamics of a contact set, with its derivatives (a proximal KKT solve)."""

    def __init__(self, robot: Robot, contacts: Sequence[Contact], control: object = None) -> None:
        model = robot.model
        self.model, self.robot = model, robot
        self.data, self.rnea_data = model.createData(), model.createData()
        self.models = pin.StdVec_RigidConstraintModel()
        self.contacts = list(contacts)
        for c in contacts:
            frame = model.frames[c.frame_id]
            kind = pin.ContactType.CONTACT_6D if c.kind == "flat" else pin.ContactType.CONTACT_3D
            self.models.append(pin.RigidConstraintModel(kind, model, frame.parentJoint, frame.placement,
                                                        pin.LOCAL_WORLD_ALIGNED))
        self.datas = pin.StdVec_RigidConstraintData()
        for cm in self.models:
            self.datas.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.models, self.datas)
        self.prox = pin.ProximalSettings(PROXIMAL_TOL, PROXIMAL_TOL, 100)
        self.zero = np.zeros(model.nv)
        self.law = None if control is None else torque_law(robot, control, tuple(c.frame for c in contacts))

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The control's torques (zero without one)."""
        return self.zero if self.law is None else np.asarray(self.law[0](t, q, v), dtype=float)

    def torque_derivative(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(dtau/dq, dtau/dv, dtau/dt) of the control (`bundleimpact._control_jacobian`)."""
        assert self.law is not None
        try:
            return self.law[1](t, q, v)
        except InvalidInputError as err:
            raise NotDifferentiable(str(err)) from None

    def check(self, q: np.ndarray) -> None:
        """Refuse a planar contact on a robot that moves out of the x-z plane (its y row is not zero)."""
        data = self.robot.model.createData()
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        for c in self.contacts:
            J = pin.getFrameJacobian(self.model, data, c.frame_id, pin.LOCAL_WORLD_ALIGNED)
            if c.kind == "planar" and np.abs(J[1]).max() > SAGITTAL_TOL:
                raise NotDifferentiable(f"the planar contact {c.frame!r} moves along y: the exact Jacobian pins it "
                                        "with pinocchio's 3D contact, which needs a robot in the x-z plane")

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        tau = self.torque(t, q, v)
        if not self.contacts:
            return np.array(pin.aba(self.model, self.data, q, v, tau))
        return np.array(pin.constraintDynamics(self.model, self.data, q, v, tau, self.models, self.datas, self.prox))

    def derivatives(self, q: np.ndarray, v: np.ndarray,
                    t: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(a, da/dq, da/dv, da/dt): with a control, da/dx + da/dtau dtau/dx."""
        tau = self.torque(t, q, v)
        if not self.contacts:
            da_dq, da_dv, minv = pin.computeABADerivatives(self.model, self.data, q, v, tau)
            a, da_dq, da_dv = np.array(self.data.ddq), np.array(da_dq), np.array(da_dv)
            da_dtau = np.triu(minv) + np.triu(minv, 1).T
        else:
            a = np.array(pin.constraintDynamics(self.model, self.data, q, v, tau, self.models, self.datas,
                                                self.prox))
            pin.computeConstraintDynamicsDerivatives(self.model, self.data, self.models, self.datas, self.prox)
            da_dq, da_dv, da_dtau = np.array(self.data.ddq_dq), np.array(self.data.ddq_dv), np.array(self.data.ddq_dtau)
        if self.law is None:
            return a, da_dq, da_dv, np.zeros(self.model.nv)
        dq, dv, dt = self.torque_derivative(t, q, v)
        return a, da_dq + da_dtau @ dq, da_dv + da_dtau @ dv, da_dtau @ dt

    def normal_force(self, q: np.ndarray, v: np.ndarray, frame: str,
                     t: float = 0.0) -> tuple[float, np.ndarray, np.ndarray, float]:
        """(f_n, df_n/dq, df_n/dv) of contact ``frame``: its normal n . lambda (the force on the robot, pinocchio's
        ``lambda_c`` rows in LOCAL_WORLD_ALIGNED), and its derivatives (``dlambda_dq``, ``dlambda_dv``)."""
        i = [c.frame for c in self.contacts].index(frame)
        if self.contacts[i].normal is None:
            raise NotDifferentiable(f"the contact {frame!r} has no normal: its release is no force event")
        first = sum(6 if c.kind == "flat" else 3 for c in self.contacts[:i])
        n = np.asarray(self.contacts[i].normal, dtype=float)
        self.acceleration(q, v, t)
        pin.computeConstraintDynamicsDerivatives(self.model, self.data, self.models, self.datas, self.prox)
        rows = slice(first, first + 3)
        dq, dv = n @ np.asarray(self.data.dlambda_dq)[rows], n @ np.asarray(self.data.dlambda_dv)[rows]
        dt = 0.0
        if self.law is not None:
            dtau = n @ np.asarray(self.data.dlambda_dtau)[rows]
            tq, tv, tt = self.torque_derivative(t, q, v)
            dq, dv, dt = dq + dtau @ tq, dv + dtau @ tv, float(dtau @ tt)
        return float(n @ np.asarray(self.data.lambda_c)[rows]), dq, dv, dt

    def strike(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v+, dv+/dq, dv+/dv-) of the plastic impact that pins these contacts (see the module)."""
        model, data, zero = self.model, self.data, self.zero
        tau = pin.rnea(model, data, q, zero, v).copy()
        v_plus = np.array(pin.constraintDynamics(model, data, q, zero, tau, self.models, self.datas, self.prox))
        pin.computeConstraintDynamicsDerivatives(model, data, self.models, self.datas, self.prox)
        da_dq, da_dtau = np.array(data.ddq_dq), np.array(data.ddq_dtau)
        dtau_dq, _, M = pin.computeRNEADerivatives(model, self.rnea_data, q, zero, v)
        M = np.triu(M) + np.triu(M, 1).T
        return v_plus, da_dq + da_dtau @ dtau_dq, da_dtau @ M


def _hessian(guard: Guard, q: np.ndarray) -> np.ndarray:
    """d^2 h / dq^2 (nv, nv) of a supported guard (zero for a joint guard), from pinocchio's velocity derivatives."""
    model = guard.robot.model
    nv = model.nv
    if isinstance(guard, JointGuard):
        return np.zeros((nv, nv))
    assert isinstance(guard, FrameGuard | MovingPlane)
    data, fid = model.createData(), guard.frame_index
    H = np.zeros((nv, nv))
    zero = np.zeros(nv)
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = 1.0
        pin.computeForwardKinematicsDerivatives(model, data, q, e, zero)
        pin.updateFramePlacements(model, data)
        x = data.oMf[fid].act(guard.point)
        dV, _ = pin.getFrameVelocityDerivatives(model, data, fid, pin.WORLD)
        Jw = pin.getFrameJacobian(model, data, fid, pin.WORLD).reshape(6, nv)
        omega = pin.getFrameVelocity(model, data, fid, pin.WORLD).angular
        Jx = Jw[:3] - pin.skew(x) @ Jw[3:]
        dV = np.asarray(dV).reshape(6, nv)
        H[j] = guard.normal @ (dV[:3] - pin.skew(x) @ dV[3:] + pin.skew(omega) @ Jx)
    if model.nq != model.nv:  # on a Lie group d_k (dh e_j) - d_j (dh e_k) = dh [e_k, e_j]: not symmetric
        return H
    return 0.5 * (H + H.T)  # H[j, k] = d/dq_k (dh e_j): symmetric up to rounding


def _time_terms(guard: Guard, q: np.ndarray, t: float) -> tuple[float, float]:
    r"""(:math:`\partial_t h`, :math:`\partial_t^2 h`) at (q, t): zero for a fixed guard, :math:`-n\cdot o'`,
    :math:`-n\cdot o''` for a moving plane."""
    if not isinstance(guard, MovingPlane):
        return 0.0, 0.0
    _, vel = guard.motion(t)
    return -float(guard.normal @ vel), -float(guard.normal @ guard.acceleration(t))


def impact_derivative(reset: Reset, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""(v+, D Delta) at (t, q, v-): D Delta (2 nv + 1, 2 nv + 1) in the extended state (t, q, v).

    .. math::
        \partial_v v^+ = I - (1+e)\,w\,dh / c, \quad
        \partial_t v^+ = -(1+e)\,\partial_t^2 h\,w / c, \quad
        \partial_k v^+ = -(1+e)\big(u_k\,w / c + u\,(\partial_k w / c - w\,\partial_k c / c^2)\big),

    :math:`u_k = (H v)_k`, :math:`\partial_k w = M^{-1}(H_{:k} - \partial_k M\,w)`,
    :math:`\partial_k c = 2 H_{:k}^T w - w^T\partial_k M\,w`.
    """
    robot, guard = reset.guard.robot, reset.guard
    model, nv = robot.model, robot.model.nv
    impact = reset.impact
    e = float(impact.restitution)  # type: ignore[union-attr]
    surface = guard.at(t)
    dh = surface.gradient(q)
    ht, htt = _time_terms(guard, q, t)
    M = robot.mass_matrix(q)
    w = np.linalg.solve(M, dh)
    c = float(dh @ w)
    u = float(dh @ v) + ht
    v_plus = v - (1 + e) * u * w / c
    H = _hessian(guard, q)
    data = model.createData()
    dvq = np.zeros((nv, nv))
    Hv = H.T @ v  # d_k (dh v) = sum_j H[j, k] v_j
    for k in range(nv):
        ek = np.zeros(nv)
        ek[k] = 1.0
        C = pin.computeCoriolisMatrix(model, data, q, ek)
        dM = C + C.T
        dw = np.linalg.solve(M, H[:, k] - dM @ w)
        dc = 2 * float(H[:, k] @ w) - float(w @ dM @ w)
        dvq[:, k] = -(1 + e) * (Hv[k] * w / c + u * (dw / c - w * dc / c**2))
    D = np.eye(2 * nv + 1)
    D[1 + nv:, 0] = -(1 + e) * htt * w / c
    D[1 + nv:, 1:1 + nv] = dvq
    D[1 + nv:, 1 + nv:] = np.eye(nv) - (1 + e) * np.outer(w, dh) / c
    return v_plus, D


def _rows_derivative(robot: Robot, q: np.ndarray, held: Sequence[Contact]) -> tuple[np.ndarray, np.ndarray]:
    r"""(J_c (m, nv), T (nv, m, nv)): the held contacts' stacked LOCAL_WORLD_ALIGNED Jacobian and its derivative
    :math:`T_k = \partial_k J_c`, column j of which is :math:`\partial_k (J_c e_j)`: the frame origin's velocity
    :math:`v_O - [x]_\times\omega` differentiated at v = e_j from pinocchio's WORLD frame velocity derivatives
    (``pin.getFrameVelocityDerivatives``), as in `_hessian`; the angular rows are the WORLD ones. (Its
    LOCAL_WORLD_ALIGNED output is not d(J e_j)/dq: on a base translated along x it gave O(1) terms that central
    differences of the impact map do not have.)"""
    model, nv = robot.model, robot.model.nv
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = np.vstack([c.jacobian(data) for c in held])
    T = np.zeros((nv, J.shape[0], nv))
    zero = np.zeros(nv)
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = 1.0
        pin.computeForwardKinematicsDerivatives(model, data, q, e, zero)
        pin.updateFramePlacements(model, data)
        rows = []
        for c in held:  # the origin's velocity x' = v_O - [x] w in WORLD, differentiated as in `_hessian`
            x = data.oMf[c.frame_id].translation
            dV = np.asarray(pin.getFrameVelocityDerivatives(model, data, c.frame_id, pin.WORLD)[0]).reshape(6, nv)
            Jw = pin.getFrameJacobian(model, data, c.frame_id, pin.WORLD).reshape(6, nv)
            omega = pin.getFrameVelocity(model, data, c.frame_id, pin.WORLD).angular
            d = np.vstack([dV[:3] - pin.skew(x) @ dV[3:] + pin.skew(omega) @ (Jw[:3] - pin.skew(x) @ Jw[3:]), dV[3:]])
            rows.append(d[list(_KINDS[c.kind])])
        T[:, :, j] = np.vstack(rows).T
    return J, T


def held_impact_derivative(reset: Reset, q: np.ndarray, v: np.ndarray,
                           held: Sequence[Contact]) -> tuple[np.ndarray, np.ndarray]:
    r"""(v+, D Delta (2 nv + 1, 2 nv + 1)) of an `ElasticImpact` on a fixed guard with ``held`` contacts pinned
    through it (`ElasticImpact.apply`): rows :math:`R = [dh; J_c]`, :math:`v^+ = v - (1+e)\,W C^{-1} u`,
    :math:`W = M^{-1}R^T`, :math:`C = R W`, :math:`u = R v`, so

    .. math::
        \partial_v v^+ = I - (1+e)\,W C^{-1} R, \quad
        \partial_k v^+ = -(1+e)\big(\partial_k W\,C^{-1}u - W C^{-1}\partial_k C\,C^{-1}u
            + W C^{-1}\partial_k R\,v\big),

    :math:`\partial_k W = M^{-1}(\partial_k R^T - \partial_k M\,W)`, :math:`\partial_k C = \partial_k R\,W +
    R\,\partial_k W`, :math:`\partial_k R = [H_{:k}^T; \partial_k J_c]` (H the guard's Hessian).
    """
    robot, guard = reset.guard.robot, reset.guard
    model, nv = robot.model, robot.model.nv
    e = float(reset.impact.restitution)  # type: ignore[union-attr]
    dh = guard.at(0.0).gradient(q)
    Jc, Tc = _rows_derivative(robot, q, held)
    R = np.vstack([dh, Jc])
    H = _hessian(guard, q)
    M = robot.mass_matrix(q)
    W = np.linalg.solve(M, R.T)
    C = R @ W
    u = R @ v
    lam = np.linalg.solve(C, u)
    v_plus = v - (1 + e) * W @ lam
    data = model.createData()
    dvq = np.zeros((nv, nv))
    for k in range(nv):
        ek = np.zeros(nv)
        ek[k] = 1.0
        Cor = pin.computeCoriolisMatrix(model, data, q, ek)
        dM = Cor + Cor.T
        dR = np.vstack([H[:, k], Tc[k]])
        dW = np.linalg.solve(M, dR.T - dM @ W)
        dC = dR @ W + R @ dW
        dvq[:, k] = -(1 + e) * (dW @ lam - W @ np.linalg.solve(C, dC @ lam) + W @ np.linalg.solve(C, dR @ v))
    D = np.eye(2 * nv + 1)
    D[1 + nv:, 1:1 + nv] = dvq
    D[1 + nv:, 1 + nv:] = np.eye(nv) - (1 + e) * W @ np.linalg.solve(C, R)
    return v_plus, D


def _vector_field(flow: _Pinned, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
    """F = (1, v, a) (2 nv + 1,) of a phase's flow at time t."""
    return np.concatenate([[1.0], v, flow.acceleration(q, v, t)])


def _phase(flow: _Pinned, t0: float, q: np.ndarray, v: np.ndarray, t1: float, tol: float) -> np.ndarray:
    """Psi (2 nv + 1, 2 nv + 1) of a phase's flow from (t0, q, v) over [t0, t1]."""
    nv = flow.model.nv
    n = 2 * nv + 1

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        qq, vv = y[:nv], y[nv:2 * nv]
        a, da_dq, da_dv, da_dt = flow.derivatives(qq, vv, t)
        P = y[2 * nv:].reshape(n, n)
        dP = np.zeros((n, n))
        dP[1:1 + nv] = P[1 + nv:]
        dP[1 + nv:] = da_dq @ P[1:1 + nv] + da_dv @ P[1 + nv:] + np.outer(da_dt, P[0])
        return np.concatenate([vv, a, dP.ravel()])

    model = flow.model
    if model.nq != model.nv:  # q = q_start (+) xi: xi' = dIntegrate(q_start, xi)^-1 v, and the ad term of K(v)
        start = q.copy()

        def rhs(t: float, y: np.ndarray) -> np.ndarray:  # noqa: F811 - the Lie-group flow
            xi, vv = y[:nv], y[nv:2 * nv]
            qq = pin.integrate(model, start, xi)
            a, da_dq, da_dv, da_dt = flow.derivatives(qq, vv, t)
            P = y[2 * nv:].reshape(n, n)
            dP = np.zeros((n, n))
            dP[1:1 + nv] = _tangent_flow(model, vv) @ P[1:1 + nv] + P[1 + nv:]
            dP[1 + nv:] = da_dq @ P[1:1 + nv] + da_dv @ P[1 + nv:] + np.outer(da_dt, P[0])
            dxi = np.linalg.solve(pin.dIntegrate(model, start, xi, pin.ARG1), vv)
            return np.concatenate([dxi, a, dP.ravel()])

        q = np.zeros(nv)
    if t1 <= t0:
        return np.eye(n)
    y0 = np.concatenate([q, v, np.eye(n).ravel()])
    sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=tol, atol=tol)
    if not sol.success:
        raise InvalidInputError(f"the variational equations failed between t = {t0:.9g} and {t1:.9g} s: {sol.message}")
    return sol.y[2 * nv:, -1].reshape(n, n)


def return_derivative(robot: Robot, resets: Sequence[Reset], runs: Sequence[SimulationResult],
                      contacts: Sequence[Contact] = (), start: tuple[np.ndarray, np.ndarray] | None = None,
                      tol: float = VARIATIONAL_TOL, control: object = None) -> np.ndarray:
    """D (2 nv + 1, 2 nv + 1): the derivative of the state (t', q', v') just after the last impact of ``runs``
    (consecutive runs of one return, each from the state just after the previous one's last impact; the first
    with ``contacts`` active) with respect to the extended state at the first run's start, or, given ``start``
    = (q, v) before the simulation put v on the contacts (J v = 0, a plastic projection), with respect to it.

    Raises:
        InvalidInputError: an event the exact Jacobian does not handle (a lift-off, an impact with contacts held
            through it, a contact made and released at one strike), or failed variational equations.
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
            if ev.kind is not EventKind.IMPACT and (ev.kind is not EventKind.LIFT_OFF or len(ev.released) != 1):
                raise NotDifferentiable(f"the exact Jacobian handles impacts, strikes and single lift-offs only, got "
                                        f"a {ev.kind} of {list(ev.released)} at t = {ev.time:.9g} s")
            flow = pinned(active, q)
            Psi = _phase(flow, t, q, v, ev.time, tol)
            if ev.kind is EventKind.LIFT_OFF:  # no jump; the event f_n(q, v) = 0 switches the flow
                after = [c for c in active if c.frame not in ev.released]
                fn, dfq, dfv, dft = flow.normal_force(ev.q, ev.v_minus, ev.released[0], ev.time)
                grad = np.concatenate([[dft], dfq, dfv])
                f_minus = _vector_field(flow, ev.q, ev.v_minus, ev.time)
                f_plus = _vector_field(pinned(after, ev.q), ev.q, ev.v_minus, ev.time)
                rate = float(grad @ f_minus)
                weight = pin.computeTotalMass(robot.model) * float(np.linalg.norm(robot.model.gravity.linear))
                if rate >= 0.0 or abs(fn) > FORCE_EVENT_TOL * max(weight, 1.0):
                    raise NotDifferentiable(f"the lift-off of {ev.released[0]!r} at t = {ev.time:.9g} s is not a "
                                            "transversal crossing of f_n = 0 (released at once, or grazing)")
                D = (np.eye(2 * nv + 1) + np.outer(f_plus - f_minus, grad) / rate) @ Psi @ D
                t, q, v, active = ev.time, ev.q, ev.v_plus, after
                continue
            r = resets[ev.guard_index]
            if r.impact is None and r.add:  # a strike: plastic, pinning the contacts that stay made
                made = {c.frame for c in r.add}
                if any(f in made for f in ev.released) or len(ev.guard_indices) > 1:
                    raise NotDifferentiable(f"the strike at t = {ev.time:.9g} s releases what it makes, or strikes "
                                            "several guards at once: not differentiated exactly")
                after = [pool[f] for f in ev.contact_frames if f not in ev.released]
                v_plus, dvq, dvv = pinned(after, ev.q).strike(ev.q, ev.v_minus)
                DDelta = np.eye(2 * nv + 1)
                DDelta[1 + nv:, 1:1 + nv], DDelta[1 + nv:, 1 + nv:] = dvq, dvv
            elif active:  # an impact with contacts held through it: one impulse problem on [dh; J_c]
                after = [pool[f] for f in ev.contact_frames if f not in ev.released] if ev.contact_frames else active
                if [c.frame for c in after] != [c.frame for c in active] or not isinstance(r.impact, ElasticImpact) \
                        or r.guard.moving or r.remove:
                    raise NotDifferentiable(f"the impact on {r.guard.name!r} at t = {ev.time:.9g} s changes the "
                                            "contacts it holds, or is on a moving guard: not differentiated exactly")
                v_plus, DDelta = held_impact_derivative(r, ev.q, ev.v_minus, active)
            else:
                after = []
                v_plus, DDelta = impact_derivative(r, ev.time, ev.q, ev.v_minus)
            f_minus = _vector_field(flow, ev.q, ev.v_minus, ev.time)
            f_plus = _vector_field(pinned(after, ev.q), ev.q, v_plus, ev.time)
            ht, _ = _time_terms(r.guard, ev.q, ev.time)
            grad = np.concatenate([[ht], r.guard.at(ev.time).gradient(ev.q), np.zeros(nv)])
            rate = float(grad @ f_minus)
            saltation = DDelta + np.outer(f_plus - DDelta @ f_minus, grad) / rate
            before = Psi @ D
            D = saltation @ before
            last = (f_plus, grad, rate, before)
            t, q, v, active = ev.time, ev.q, ev.v_plus, after
    if last is None:
        raise InvalidInputError("the return has no impact: no saltation to apply")
    f_plus, grad, rate, before = last
    D = D + np.outer(f_plus, -(grad @ before) / rate)
    if contacts and start is not None:  # the simulation's first velocity projection onto J v = 0
        _, dvq, dvv = pinned(list(contacts), start[0]).strike(*start)
        Pi = np.eye(2 * nv + 1)
        Pi[1 + nv:, 1:1 + nv], Pi[1 + nv:, 1 + nv:] = dvq, dvv
        D = D @ Pi
    return D
