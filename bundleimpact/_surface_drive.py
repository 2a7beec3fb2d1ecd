r"""Contacts on moving surfaces in the exact Jacobian: the surfaces' motion drives the pinned rows.

A `MovingContact` pins its rows to a translating plane: :math:`J v = w(t)`, :math:`J a + \dot J v = c(t)`, with
w and c the plane's velocity :math:`\dot o` and acceleration :math:`\ddot o` (`bundleimpact.hybrid.moving_contacts`).
The KKT system is linear in its right side, so the constrained acceleration and forces are those of the world
contacts (pinocchio's ``constraintDynamics``, its derivatives) plus the response to the target

.. math::
    y = G(q)\,c, \quad \mu = C^{-1} c, \qquad G = M^{-1}J^T C^{-1},\ C = J M^{-1} J^T,

i.e. :math:`a = a_{world}(q, v) + G(q)\,c(t)`, :math:`\lambda = \lambda_{world} + \mu`, and likewise the plastic
strike relative to the surfaces, :math:`v^+ = v - G\,(J v - w) = v^+_{world} + G(q)\,w(t)` (`SurfaceDrive`).
Their derivatives: :math:`\partial_t a = G\,\dot c` (the surface's jerk, known in closed form for a
`VibratingTable`), :math:`\partial_t v^+ = G\,\dot w`, and with :math:`r_k = \partial_k J^T\mu - \partial_k M\,y`,
:math:`s_k = -\partial_k J\,y` (differentiating :math:`M y = J^T\mu`, :math:`J y = c`)

.. math::
    \partial_k y = (I - W C^{-1} J)\,M^{-1} r_k + W C^{-1} s_k, \qquad
    \partial_k\mu = C^{-1}(s_k - J M^{-1} r_k), \qquad W = M^{-1} J^T,

:math:`\partial_k M` from the Coriolis matrix and :math:`\partial_k J` from the point velocity derivatives
(`bundleimpact._impact_jacobian`). The rows are pinocchio's (3 linear per contact, 6 for "flat"); rows of J that
vanish (a sagittal robot's y, the tangent rows of a "normal" contact on a robot that moves only along the normal)
carry no target and are left out of C.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from bundleimpact._impact_jacobian import mass_derivatives, velocity_derivatives
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.moving import VibratingTable
from bundleimpact.robot import Robot
from bundleimpact.tolerances import SAGITTAL_TOL


class NoJerk(InvalidInputError):
    """A moving surface whose jerk (the time derivative of its acceleration) is not known in closed form."""


def jerk(contact: Contact, t: float) -> np.ndarray:
    """d(o'')/dt (3,) [m/s^3] of a moving contact's surface at t: closed form for a `VibratingTable`.

    Raises:
        NoJerk: any other surface.
    """
    surface = contact.surface  # type: ignore[attr-defined]  # a MovingContact
    if type(surface) is not VibratingTable:
        raise NoJerk(f"the surface {surface.name!r} of the moving contact {contact.frame!r} gives no jerk (only a "
                     "VibratingTable's is known in closed form): its contact's dynamics have no exact time derivative")
    a, w, p = surface.amplitude, surface.frequency, surface.phase
    return np.array([0.0, 0.0, -a * w**3 * math.cos(w * t + p)])


def _rows(contacts: Sequence[Contact]) -> list[tuple[Contact, slice]]:
    """Each contact's rows in pinocchio's stacked constraint rows (3 linear, 6 for "flat")."""
    out, i = [], 0
    for c in contacts:
        n = 6 if c.kind == "flat" else 3
        out.append((c, slice(i, i + n)))
        i += n
    return out


class SurfaceDrive:
    """The response of pinned contacts to their surfaces' motion (see the module)."""

    def __init__(self, robot: Robot, contacts: Sequence[Contact]) -> None:
        self.robot = robot
        self.rows = _rows(contacts)
        self.m = sum(s.stop - s.start for _, s in self.rows)
        self.moving = [(c, s) for c, s in self.rows if getattr(c, "moving", False)]

    def target(self, t: float, order: int) -> np.ndarray:
        """The stacked row targets (m,) at t: the surfaces' velocity (order 1), acceleration (2) or jerk (3)."""
        out = np.zeros(self.m)
        for c, s in self.moving:
            surface = c.surface  # type: ignore[attr-defined]  # a MovingContact
            lin = surface.motion(t)[1] if order == 1 else surface.acceleration(t) if order == 2 else jerk(c, t)
            out[s.start:s.start + 3] = lin
        return out

    def check(self, q: np.ndarray) -> None:
        """Refuse a "normal" moving contact whose tangent rows move (pinocchio's 3D contact would pin them).

        Raises:
            InvalidInputError: such a contact.
        """
        data = self.robot.model.createData()
        pin.computeJointJacobians(self.robot.model, data, q)
        pin.updateFramePlacements(self.robot.model, data)
        for c, _ in self.moving:
            if c.kind != "normal":
                continue
            J = pin.getFrameJacobian(self.robot.model, data, c.frame_id, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)[:3]
            n = np.asarray(c.normal, dtype=float)
            if np.abs(J - np.outer(n, n @ J)).max() > SAGITTAL_TOL:
                raise InvalidInputError(f"the normal moving contact {c.frame!r} moves along its surface: the exact "
                                        "Jacobian pins it with pinocchio's 3D contact, which needs normal motion only")

    def response(self, q: np.ndarray, target: np.ndarray, rate: np.ndarray,
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(y (nv,), mu (m,), dy/dq (nv, nv), dmu/dq (m, nv), dy/dt, dmu/dt) for the row target (m,) and its rate of
        change (m,) (see the module)."""
        robot, model = self.robot, self.robot.model
        nv = model.nv
        data = model.createData()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = np.vstack([pin.getFrameJacobian(model, data, c.frame_id, pin.LOCAL_WORLD_ALIGNED).reshape(6, nv)[:s.stop
                       - s.start] for c, s in self.rows])
        keep = np.abs(J).max(axis=1) > SAGITTAL_TOL
        if max(np.abs(target[~keep]).max(initial=0.0), np.abs(rate[~keep]).max(initial=0.0)) > SAGITTAL_TOL:
            raise InvalidInputError("a moving surface drives a contact row the robot cannot move along")
        Jk = J[keep]
        M = robot.mass_matrix(q)
        W = np.linalg.solve(M, Jk.T)
        C = Jk @ W
        mu, mu_t = np.zeros(self.m), np.zeros(self.m)
        mu[keep], mu_t[keep] = np.linalg.solve(C, np.column_stack([target[keep], rate[keep]])).T
        y = W @ mu[keep]
        A = velocity_derivatives(robot, q, [(c.frame_id, np.zeros(3)) for c, _ in self.rows])
        dJ = np.concatenate([Ac[:, :s.stop - s.start].transpose(2, 1, 0)
                             for (_, s), Ac in zip(self.rows, A, strict=True)], axis=1)[:, keep]  # dJ[k] = d_k J
        dM = mass_derivatives(robot, q)
        dy, dmu = np.zeros((nv, nv)), np.zeros((self.m, nv))
        for k in range(nv):
            r = dJ[k].T @ mu[keep] - dM[k] @ y
            s = -dJ[k] @ y
            Minv_r = np.linalg.solve(M, r)
            dmu_k = np.linalg.solve(C, s - Jk @ Minv_r)
            dy[:, k] = Minv_r + W @ dmu_k
            dmu[keep, k] = dmu_k
        return y, mu, dy, dmu, W @ mu_t[keep], mu_t
