r"""The exact derivative of an impact map: one impulse problem on the rows of the guard and the held contacts.

An impact on a guard h(q, t) (`ElasticImpact` on a fixed guard, `SurfaceImpact` on a moving plane) with world
contacts held through it (`Contact`, their rows :math:`J_c`) solves one impulse problem on the rows
:math:`R = [dh; J_c]`: restitution e on the relative rates :math:`u = R v + (\partial_t h, 0)`,

.. math::
    v^+ = v - (1+e)\,W C^{-1} u, \qquad W = M^{-1}R^T, \qquad C = R W,

(without held contacts the scalar :math:`v^+ = v - (1+e)\,u\,w/c`). Its derivative in the extended state
(t, q, v) (`impulse_derivative`):

.. math::
    \partial_v v^+ = I - (1+e)\,W C^{-1} R, \qquad \partial_t v^+ = -(1+e)\,W C^{-1}\,(\partial_t^2 h, 0), \\
    \partial_k v^+ = -(1+e)\big(\partial_k W\,C^{-1}u - W C^{-1}\partial_k C\,C^{-1}u + W C^{-1}\partial_k R\,v\big),

:math:`\partial_k W = M^{-1}(\partial_k R^T - \partial_k M\,W)`, :math:`\partial_k C = \partial_k R\,W +
R\,\partial_k W`, :math:`\partial_k M = C(q, e_k) + C(q, e_k)^T` (``pin.computeCoriolisMatrix``, `mass_derivatives`),
and :math:`\partial_k R = [H_{:k}^T; \partial_k J_c]`. Both the guard's Hessian H and :math:`\partial_k J_c` are
derivatives of point velocities :math:`\dot x = J_x v` at :math:`v = e_j`, from one pass of pinocchio's
``computeForwardKinematicsDerivatives`` per direction j (`velocity_derivatives`): in WORLD,
:math:`\partial\dot x = \partial v_O - [x]_\times\partial\omega + [\omega]_\times J_x`, the angular rows
:math:`\partial\omega` (the LOCAL_WORLD_ALIGNED output of ``pin.getFrameVelocityDerivatives`` is not
:math:`\partial(J e_j)/\partial q`: on a base translated along x it gave O(1) terms central differences do not have).
A `JointGuard`'s Hessian is zero; a plane reached by a frame point (`FrameGuard`, `MovingPlane`) has
:math:`H_{jk} = n\cdot\partial_k\dot x|_{v = e_j}`, symmetrised when nq = nv (on a Lie group
:math:`\partial_k(dh\,e_j) - \partial_j(dh\,e_k) = dh\,[e_k, e_j]`: not symmetric).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from bundleimpact.hybrid.contacts import KINDS, Contact
from bundleimpact.hybrid.guards import FrameGuard, Guard, JointGuard
from bundleimpact.hybrid.moving import MovingPlane
from bundleimpact.hybrid.resets import Reset
from bundleimpact.robot import Robot


def point_velocity_derivative(model: pin.Model, data: pin.Data, fid: int, point: np.ndarray) -> np.ndarray:
    r""":math:`\partial_q (\dot x, \omega)` (6, nv) of a point of frame ``fid`` (its world velocity, the frame's angular
    velocity) at the (q, v) of the ``computeForwardKinematicsDerivatives`` and ``updateFramePlacements`` last run
    on ``data``: :math:`\partial\dot x = \partial v_O - [x]_\times\partial\omega + [\omega]_\times J_x` in WORLD."""
    nv = model.nv
    x = data.oMf[fid].act(point)
    dV = np.asarray(pin.getFrameVelocityDerivatives(model, data, fid, pin.WORLD)[0]).reshape(6, nv)
    Jw = pin.getFrameJacobian(model, data, fid, pin.WORLD).reshape(6, nv)
    omega = pin.getFrameVelocity(model, data, fid, pin.WORLD).angular
    return np.vstack([dV[:3] - pin.skew(x) @ dV[3:] + pin.skew(omega) @ (Jw[:3] - pin.skew(x) @ Jw[3:]), dV[3:]])


def velocity_derivatives(robot: Robot, q: np.ndarray, points: Sequence[tuple[int, np.ndarray]]) -> list[np.ndarray]:
    r"""For each (frame id, point in the frame (3,)): A (nv, 6, nv) with :math:`A_{j,:,k} = \partial_k (\dot x,
    \omega)|_{v = e_j}`, the derivative of the point's world velocity and the frame's angular velocity (see the
    module); one ``computeForwardKinematicsDerivatives`` per direction j for all points."""
    model, nv = robot.model, robot.model.nv
    data = model.createData()
    out = [np.zeros((nv, 6, nv)) for _ in points]
    zero = np.zeros(nv)
    for j in range(nv):
        e = np.zeros(nv)
        e[j] = 1.0
        pin.computeForwardKinematicsDerivatives(model, data, q, e, zero)
        pin.updateFramePlacements(model, data)
        for A, (fid, point) in zip(out, points, strict=True):
            A[j] = point_velocity_derivative(model, data, fid, point)
    return out


def _guard_point(guard: Guard) -> tuple[int, np.ndarray] | None:
    """The (frame id, point) whose velocity a supported guard's Hessian needs (None for a joint guard)."""
    if isinstance(guard, JointGuard):
        return None
    assert isinstance(guard, FrameGuard | MovingPlane)
    return guard.frame_index, guard.point


def guard_hessian(guard: Guard, q: np.ndarray, A: np.ndarray | None = None) -> np.ndarray:
    """d^2 h / dq^2 (nv, nv) of a supported guard (see the module), from its point's `velocity_derivatives` A (computed
    here if not given)."""
    model = guard.robot.model
    point = _guard_point(guard)
    if point is None:
        return np.zeros((model.nv, model.nv))
    if A is None:
        A = velocity_derivatives(guard.robot, q, [point])[0]
    H = np.einsum("i,jik->jk", guard.normal, A[:, :3])  # type: ignore[attr-defined]  # a plane's normal
    if model.nq != model.nv:  # on a Lie group not symmetric (see the module)
        return H
    return 0.5 * (H + H.T)  # H[j, k] = d/dq_k (dh e_j): symmetric up to rounding


def time_terms(guard: Guard, t: float) -> tuple[float, float]:
    r"""(:math:`\partial_t h`, :math:`\partial_t^2 h`) at t: zero for a fixed guard, :math:`-n\cdot o'`,
    :math:`-n\cdot o''` for a moving plane."""
    if not isinstance(guard, MovingPlane):
        return 0.0, 0.0
    _, vel = guard.motion(t)
    return -float(guard.normal @ vel), -float(guard.normal @ guard.acceleration(t))


def mass_derivatives(robot: Robot, q: np.ndarray) -> np.ndarray:
    r"""dM (nv, nv, nv): :math:`dM_k = \partial_k M = C(q, e_k) + C(q, e_k)^T` (``pin.computeCoriolisMatrix``)."""
    model, nv = robot.model, robot.model.nv
    data = model.createData()
    dM = np.empty((nv, nv, nv))
    for k in range(nv):
        ek = np.zeros(nv)
        ek[k] = 1.0
        C = pin.computeCoriolisMatrix(model, data, q, ek)
        dM[k] = C + C.T
    return dM


def impulse_derivative(robot: Robot, q: np.ndarray, v: np.ndarray, R: np.ndarray, dR: np.ndarray, u: np.ndarray,
                       du_dt: np.ndarray, restitution: float) -> tuple[np.ndarray, np.ndarray]:
    """(v+, D Delta (2 nv + 1, 2 nv + 1)) of the impulse problem on the rows R (r, nv) with rates u (r,), their
    derivatives dR (nv, r, nv) (dR[k] = d_k R) and du/dt (r,) (see the module)."""
    nv = robot.model.nv
    e = float(restitution)
    M = robot.mass_matrix(q)
    W = np.linalg.solve(M, R.T)
    C = R @ W
    lam = np.linalg.solve(C, u)
    v_plus = v - (1 + e) * W @ lam
    dM = mass_derivatives(robot, q)
    dvq = np.zeros((nv, nv))
    for k in range(nv):
        dW = np.linalg.solve(M, dR[k].T - dM[k] @ W)
        dC = dR[k] @ W + R @ dW
        dvq[:, k] = -(1 + e) * (dW @ lam - W @ np.linalg.solve(C, dC @ lam) + W @ np.linalg.solve(C, dR[k] @ v))
    D = np.eye(2 * nv + 1)
    D[1 + nv:, 0] = -(1 + e) * W @ np.linalg.solve(C, du_dt)
    D[1 + nv:, 1:1 + nv] = dvq
    D[1 + nv:, 1 + nv:] = np.eye(nv) - (1 + e) * W @ np.linalg.solve(C, R)
    return v_plus, D


def impact_derivative(reset: Reset, t: float, q: np.ndarray, v: np.ndarray,
                      held: Sequence[Contact] = ()) -> tuple[np.ndarray, np.ndarray]:
    """(v+, D Delta (2 nv + 1, 2 nv + 1)) at (t, q, v-) of an `ElasticImpact` or `SurfaceImpact` on a supported guard
    with world contacts ``held`` through it: rows [dh; J_c] (see the module)."""
    guard, robot = reset.guard, reset.guard.robot
    model = robot.model
    dh = guard.at(t).gradient(q)
    ht, htt = time_terms(guard, t)
    point = _guard_point(guard)
    points = ([point] if point is not None else []) + [(c.frame_id, np.zeros(3)) for c in held]
    A = velocity_derivatives(robot, q, points) if points else []
    H = guard_hessian(guard, q, A[0] if point is not None else None)
    R, dR = dh[None, :], H.T[:, None, :]  # dR[k] = d_k dh = H[:, k]^T
    if held:
        data = model.createData()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        rows = [Ac[:, list(KINDS[c.kind])].transpose(2, 1, 0) for c, Ac in zip(held, A[-len(held):], strict=True)]
        R = np.vstack([R, *(c.jacobian(data) for c in held)])
        dR = np.concatenate([dR, *rows], axis=1)  # (nv_k, r, nv_j): d_k (J_c e_j)
    u = R @ v
    u[0] += ht
    du_dt = np.zeros(R.shape[0])
    du_dt[0] = htt
    return impulse_derivative(robot, q, v, R, dR, u, du_dt, reset.impact.restitution)  # type: ignore[union-attr]
