r"""The phases of an exact return-map derivative: dynamics with derivatives, variational equations, saltation.

One implementation for the walkers' `bundleimpact.gait.sensitivity` and any hybrid system's
`bundleimpact._orbit_jacobian`. A phase's flow is :math:`\dot q = v`, :math:`\dot v = a(t, q, v)` (pinocchio's
ABA, or its constrained dynamics with pinned contacts, or a walker's minimal-coordinate stance); a sensitivity
:math:`S = \partial(q, v)/\partial p` (2 nv, m) of the state to m parameters, whose time row
:math:`\tau = \partial t/\partial p` (m,) is constant along the phase, solves

.. math::
    \dot S_q = S_v + K(v)\,S_q, \qquad \dot S_v = \partial_q a\,S_q + \partial_v a\,S_v + \partial_t a\,\tau^T,

integrated with the state by scipy's DOP853; :math:`K(v) = -\mathrm{ad}_v` for variations :math:`q \oplus \delta q`
on joints with nq != nv (`tangent_flow`), zero elsewhere. An event :math:`g = 0` with the jump's derivative
:math:`D\Delta` and the flows :math:`F^\mp` on both sides contributes the saltation matrix
(`saltation`)

.. math::
    \Xi = D\Delta + \frac{(F^+ - D\Delta\,F^-)\,\nabla g^T}{\nabla g^T F^-}.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from bundleimpact._control_jacobian import torque_law
from bundleimpact._surface_drive import SurfaceDrive
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.robot import Robot
from bundleimpact.tolerances import PROXIMAL_TOL, SAGITTAL_TOL


class NotDifferentiable(InvalidInputError):
    """An event of the return that the exact Jacobian does not handle (``jacobian="auto"`` then takes central
    differences)."""


class Dynamics(Protocol):
    """A phase's flow: the acceleration and its derivatives."""

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """a (nv,) at (t, q, v)."""

    def derivatives(self, q: np.ndarray, v: np.ndarray,
                    t: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(a, da/dq, da/dv, da/dt) at (t, q, v), da/dq in pinocchio's tangent space."""


LIE = {"JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical"}
"""Joints with nq != nv whose tangent flow has an ad term (unbounded revolute joints, SO(2), have none)."""


def tangent_flow(model: pin.Model, v: np.ndarray) -> np.ndarray | None:
    r"""K(v) (nv, nv) in :math:`\dot{\delta q} = K(v)\,\delta q + \delta v` for variations :math:`q \oplus \delta q`
    (pinocchio's right-composed integrate :math:`q\exp(v)`): :math:`K = -\mathrm{ad}_v` per joint of `LIE`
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


class PinnedDynamics:
    """Pinocchio's dynamics of a robot with world contacts pinned (ABA without any), with its derivatives (a
    proximal KKT solve), under an optional control with a derivative (`bundleimpact._control_jacobian`); contacts
    on a moving surface (`MovingContact`) are driven by its motion (`bundleimpact._surface_drive`)."""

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
        moving = any(getattr(c, "moving", False) for c in contacts)
        self.drive = SurfaceDrive(robot, contacts) if moving else None  # contacts on moving surfaces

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
            J = pin.getFrameJacobian(self.model, data, c.frame_id, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
            if c.kind == "planar" and np.abs(J[1]).max() > SAGITTAL_TOL:
                raise NotDifferentiable(f"the planar contact {c.frame!r} moves along y: the exact Jacobian pins it "
                                        "with pinocchio's 3D contact, which needs a robot in the x-z plane")
        if self.drive is not None:
            try:
                self.drive.check(q)
            except InvalidInputError as err:
                raise NotDifferentiable(str(err)) from None

    def _driven(self, q: np.ndarray, t: float, order: int) -> tuple[np.ndarray, ...]:
        """(y, mu, dy/dq, dmu/dq, dy/dt, dmu/dt): the response to the moving surfaces' target of ``order`` (1 velocity,
        2 acceleration; its rate the next order; `bundleimpact._surface_drive`)."""
        assert self.drive is not None
        try:
            return self.drive.response(q, self.drive.target(t, order), self.drive.target(t, order + 1))
        except InvalidInputError as err:
            raise NotDifferentiable(str(err)) from None

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        tau = self.torque(t, q, v)
        if not self.contacts:
            return np.array(pin.aba(self.model, self.data, q, v, tau))
        a = np.array(pin.constraintDynamics(self.model, self.data, q, v, tau, self.models, self.datas, self.prox))
        return a if self.drive is None else a + self._driven(q, t, 2)[0]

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
        da_dt = np.zeros(self.model.nv)
        if self.law is not None:
            dq, dv, dt = self.torque_derivative(t, q, v)
            da_dq, da_dv, da_dt = da_dq + da_dtau @ dq, da_dv + da_dtau @ dv, da_dtau @ dt
        if self.drive is not None:  # a = a_world + G(q) c(t): its q- and t-derivatives
            y, _, dy, _, y_t, _ = self._driven(q, t, 2)
            a, da_dq, da_dt = a + y, da_dq + dy, da_dt + y_t
        return a, da_dq, da_dv, da_dt

    def forces(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                            np.ndarray]:
        r"""(:math:`\lambda` (m,), :math:`\partial_q\lambda`, :math:`\partial_v\lambda`, :math:`\partial_t\lambda`):
        the contact forces on the robot (pinocchio's ``lambda_c``, LOCAL_WORLD_ALIGNED rows, a contact's 3 or 6 in
        order) and their derivatives (``dlambda_dq``, ``dlambda_dv``, with a control ``dlambda_dtau``)."""
        self.acceleration(q, v, t)
        pin.computeConstraintDynamicsDerivatives(self.model, self.data, self.models, self.datas, self.prox)
        lam = np.array(self.data.lambda_c)
        nv = self.model.nv  # pinocchio hands a (m, 1) matrix back as an (m,) array
        dq, dv = np.array(self.data.dlambda_dq).reshape(-1, nv), np.array(self.data.dlambda_dv).reshape(-1, nv)
        dt = np.zeros(len(lam))
        if self.law is not None:
            dtau = np.asarray(self.data.dlambda_dtau).reshape(-1, nv)
            tq, tv, tt = self.torque_derivative(t, q, v)
            dq, dv, dt = dq + dtau @ tq, dv + dtau @ tv, dtau @ tt
        if self.drive is not None:  # lambda = lambda_world + mu(q, c(t))
            _, mu, _, dmu, _, mu_t = self._driven(q, t, 2)
            lam, dq, dt = lam + mu, dq + dmu, dt + mu_t
        return lam, dq, dv, dt

    def force_rows(self, frame: str) -> slice:
        """The rows of contact ``frame`` in `forces` (its linear ones: 3)."""
        i = [c.frame for c in self.contacts].index(frame)
        first = sum(6 if c.kind == "flat" else 3 for c in self.contacts[:i])
        return slice(first, first + 3)

    def strike(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""(v+, dv+/dq, dv+/dv-) of the plastic impact that pins these contacts.

        :math:`v^+ = v - M^{-1}J^T(JM^{-1}J^T)^{-1}Jv` is the constrained acceleration at zero velocity
        under the torque :math:`\tau = M v + g = \mathrm{RNEA}(q, 0, v)`, so its derivatives follow from the
        constrained-dynamics ones and RNEA's: :math:`\partial_q v^+ = \partial_q a + \partial_\tau a\,
        \partial_q\mathrm{RNEA}`, :math:`\partial_v v^+ = \partial_\tau a\,M`. (pinocchio 4.1's
        ``computeImpulseDynamicsDerivatives`` disagreed with central differences by O(1) in dv+/dq on the
        compass gait at unit-size angles; this form agrees to 5e-9.)
        """
        model, data, zero = self.model, self.data, self.zero
        tau = pin.rnea(model, data, q, zero, v).copy()
        v_plus = np.array(pin.constraintDynamics(model, data, q, zero, tau, self.models, self.datas, self.prox))
        pin.computeConstraintDynamicsDerivatives(model, data, self.models, self.datas, self.prox)
        da_dq, da_dtau = np.array(data.ddq_dq), np.array(data.ddq_dtau)
        dtau_dq, _, M = pin.computeRNEADerivatives(model, self.rnea_data, q, zero, v)  # own data: see STACK
        M = np.triu(M) + np.triu(M, 1).T
        return v_plus, da_dq + da_dtau @ dtau_dq, da_dtau @ M

    def strike_on_surfaces(self, q: np.ndarray, v: np.ndarray,
                           t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""(v+, dv+/dq, dv+/dv-, dv+/dt) of the plastic strike relative to the contacts' surfaces at t:
        :math:`v^+ = v^+_{world} + G(q)\,w(t)`, :math:`\partial_t v^+ = G\,\dot w` (`bundleimpact._surface_drive`;
        dv+/dt zero without moving contacts)."""
        v_plus, dvq, dvv = self.strike(q, v)
        if self.drive is None:
            return v_plus, dvq, dvv, np.zeros(self.model.nv)
        y, _, dy, _, y_t, _ = self._driven(q, t, 1)
        return v_plus + y, dvq + dy, dvv, y_t


def flow_field(dynamics: Dynamics, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
    """F = (v, a) (2 nv,) of a phase's flow at (t, q, v)."""
    return np.concatenate([v, dynamics.acceleration(q, v, t)])


@dataclass(frozen=True)
class PhaseEnd:
    """Where a phase's integration stopped.

    Attributes:
        t: Time [s].
        q: Configuration (nq,).
        v: Velocity (nv,).
        sensitivity: d(q, v)/dp (2 nv, m) there.
        event: Index of the event function that stopped it, None at the end time (or no event reached).
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    sensitivity: np.ndarray
    event: int | None


Event = Callable[[float, np.ndarray], float]
"""A phase's event function (t, q) -> g, stopping it where g falls through zero."""


def integrate(dynamics: Dynamics, model: pin.Model, t0: float, q: np.ndarray, v: np.ndarray,
              sensitivity: np.ndarray, t1: float, tol: float, *, time_row: np.ndarray | None = None,
              events: Sequence[Event] = ()) -> PhaseEnd:
    """The state and its sensitivity (2 nv, m) integrated from t0 along a phase's flow (see the module) until t1 or
    the first of ``events`` falls through zero; ``time_row`` (m,) is dt/dp (None: zero).

    Raises:
        InvalidInputError: the integration failed.
    """
    nv = model.nv
    m = sensitivity.shape[1]
    chart = model.nq != model.nv  # q = start (+) xi: xi' = dIntegrate(start, xi)^-1 v, and the ad term of K(v)
    start = q.copy()

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x, vv = y[:nv], y[nv:2 * nv]
        qq = pin.integrate(model, start, x) if chart else x
        a, da_dq, da_dv, da_dt = dynamics.derivatives(qq, vv, t)
        S = y[2 * nv:].reshape(2 * nv, m)
        dS = np.empty((2 * nv, m))
        dS[:nv] = S[nv:]
        dS[nv:] = da_dq @ S[:nv] + da_dv @ S[nv:]
        if time_row is not None:
            dS[nv:] += np.outer(da_dt, time_row)
        if chart:
            dS[:nv] += tangent_flow(model, vv) @ S[:nv]  # chart: nq != nv, so K is not None
            dx = np.linalg.solve(pin.dIntegrate(model, start, x, pin.ARG1), vv)
            return np.concatenate([dx, a, dS.ravel()])
        return np.concatenate([vv, a, dS.ravel()])

    def stop(g: Event) -> Callable[[float, np.ndarray], float]:
        def h(t: float, y: np.ndarray) -> float:
            return g(t, pin.integrate(model, start, y[:nv]) if chart else y[:nv])
        h.terminal, h.direction = True, -1  # type: ignore[attr-defined]  # scipy's event attributes
        return h

    x0 = np.zeros(nv) if chart else q
    if t1 <= t0 and not events:
        return PhaseEnd(t0, q, v, sensitivity, None)
    y0 = np.concatenate([x0, v, sensitivity.ravel()])
    sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=tol, atol=tol, events=[stop(g) for g in events] or None)
    if not sol.success:
        raise InvalidInputError(f"the variational equations failed between t = {t0:.9g} and {t1:.9g} s: {sol.message}")
    hits = [(te[0], i) for i, te in enumerate(sol.t_events) if len(te)] if events and sol.status == 1 else []
    t, i = min(hits) if hits else (float(sol.t[-1]), None)
    y = sol.y_events[i][0] if i is not None else sol.y[:, -1]
    qq = pin.integrate(model, start, y[:nv]) if chart else y[:nv]
    return PhaseEnd(float(t), qq, y[nv:2 * nv], y[2 * nv:].reshape(2 * nv, m), i)


def saltation(jump: np.ndarray, f_minus: np.ndarray, f_plus: np.ndarray,
              gradient: np.ndarray) -> tuple[np.ndarray, float]:
    r"""(:math:`\Xi`, :math:`\nabla g^T F^-`): the saltation matrix of an event g = 0 (see the module), in any
    state's coordinates (a walker's (q, v), or (t, q, v) with the time row of :math:`F` equal to 1)."""
    rate = float(gradient @ f_minus)
    return jump + np.outer(f_plus - jump @ f_minus, gradient) / rate, rate
