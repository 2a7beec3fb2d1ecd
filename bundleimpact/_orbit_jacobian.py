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

Supported: vector-space joints (nq = nv), no contacts, no control, resets that are impacts on those guards.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.guards import FrameGuard, Guard, JointGuard
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.moving import MovingPlane, SurfaceImpact
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, SimulationResult
from bundleimpact.robot import Robot
from bundleimpact.tolerances import VARIATIONAL_TOL


def unsupported(robot: Robot, resets: Sequence[Reset], contacts: Sequence[object], symmetry: object) -> str | None:
    """Why the exact Jacobian cannot be computed for this system (None if it can)."""
    if robot.model.nq != robot.model.nv:
        return f"{robot.name} has joints with nq != nv (quaternions, (cos, sin)): the variational flow needs nq = nv"
    if contacts or any(r.add for r in resets):
        return "contacts (stance phases, strikes that make contacts) are not differentiated exactly yet"
    if symmetry is not None:
        return "a symmetry map has no derivative here"
    for r in resets:
        if not isinstance(r.impact, ElasticImpact | SurfaceImpact) or not isinstance(
                r.guard, JointGuard | FrameGuard | MovingPlane):
            return (f"reset on {r.guard.name!r}: only ElasticImpact / SurfaceImpact maps on JointGuard, FrameGuard "
                    "and MovingPlane guards are differentiated exactly")
    return None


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
    Hv = H @ v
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


def _vector_field(robot: Robot, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """F = (1, v, a) (2 nv + 1,) of the free flow."""
    a = pin.aba(robot.model, robot.model.createData(), q, v, np.zeros(robot.model.nv))
    return np.concatenate([[1.0], v, a])


def _phase(robot: Robot, t0: float, q: np.ndarray, v: np.ndarray, t1: float, tol: float) -> np.ndarray:
    """Psi (2 nv + 1, 2 nv + 1) of the free flow from (t0, q, v) over [t0, t1]."""
    model, nv = robot.model, robot.model.nv
    n = 2 * nv + 1
    data, zero = model.createData(), np.zeros(nv)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        qq, vv = y[:nv], y[nv:2 * nv]
        da_dq, da_dv, _ = pin.computeABADerivatives(model, data, qq, vv, zero)
        a = np.array(data.ddq)
        P = y[2 * nv:].reshape(n, n)
        dP = np.zeros((n, n))
        dP[1:1 + nv] = P[1 + nv:]
        dP[1 + nv:] = da_dq @ P[1:1 + nv] + da_dv @ P[1 + nv:]
        return np.concatenate([vv, a, dP.ravel()])

    if t1 <= t0:
        return np.eye(n)
    y0 = np.concatenate([q, v, np.eye(n).ravel()])
    sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=tol, atol=tol)
    if not sol.success:
        raise InvalidInputError(f"the variational equations failed between t = {t0:.9g} and {t1:.9g} s: {sol.message}")
    return sol.y[2 * nv:, -1].reshape(n, n)


def return_derivative(robot: Robot, resets: Sequence[Reset], runs: Sequence[SimulationResult],
                      tol: float = VARIATIONAL_TOL) -> np.ndarray:
    """D (2 nv + 1, 2 nv + 1): the derivative of the state (t', q', v') just after the last impact of ``runs``
    (consecutive runs of one return, each from the state just after the previous one's last impact) with respect
    to the extended state at the first run's start."""
    nv = robot.model.nv
    D = np.eye(2 * nv + 1)
    last = None
    for run in runs:
        t, q, v = float(run.t[0]), run.q[0], run.v[0]
        for ev in run.events:
            if ev.kind is not EventKind.IMPACT:
                raise InvalidInputError(f"the exact Jacobian handles impacts only, got a {ev.kind} at "
                                        f"t = {ev.time:.9g} s")
            Psi = _phase(robot, t, q, v, ev.time, tol)
            r = resets[ev.guard_index]
            v_plus, DDelta = impact_derivative(r, ev.time, ev.q, ev.v_minus)
            f_minus, f_plus = _vector_field(robot, ev.q, ev.v_minus), _vector_field(robot, ev.q, v_plus)
            ht, _ = _time_terms(r.guard, ev.q, ev.time)
            grad = np.concatenate([[ht], r.guard.at(ev.time).gradient(ev.q), np.zeros(nv)])
            rate = float(grad @ f_minus)
            saltation = DDelta + np.outer(f_plus - DDelta @ f_minus, grad) / rate
            before = Psi @ D
            D = saltation @ before
            last = (f_plus, grad, rate, before)
            t, q, v = ev.time, ev.q, ev.v_plus
    if last is None:
        raise InvalidInputError("the return has no impact: no saltation to apply")
    f_plus, grad, rate, before = last
    return D + np.outer(f_plus, -(grad @ before) / rate)
