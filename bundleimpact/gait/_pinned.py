r"""The pinned stance without :math:`M^{-1}`: one KKT solve, exact derivatives, and infinitesimal masses.

Textbook walkers are limits that the usual route cannot take. The point-mass
rimless wheel has three coordinates (x, z, pitch) for two degrees of freedom of
its one point mass, so :math:`M(q)` is singular and ``pin.aba``,
``pin.forwardDynamics`` and ``pin.impulseDynamics`` (which factor M) fail;
Garcia's simplest walker has feet of infinitesimal mass, so M is singular in the
limit and ill-conditioned near it. Yet with the stance foot pinned both are
regular: the KKT matrix

.. math::
    K = \begin{bmatrix} M & J^T \\ J & 0 \end{bmatrix},\qquad
    K \begin{bmatrix} a \\ -\lambda \end{bmatrix} = \begin{bmatrix} \tau - b \\ -\dot J v \end{bmatrix},

is non-singular wherever M is positive definite on ker J (the wheel's :math:`m l^2`),
whatever M is elsewhere. So every evaluation is one LU factorisation of K, with
pinocchio's CRBA, bias, frame Jacobians and drift (one ``computeAllTerms``), and no
SVD, no least squares, no :math:`M^{-1}` (`PinnedSystem`). The derivatives of its
solution z are those of the linear system, :math:`\partial z = -K^{-1}\,\partial R`,
R = K z - rhs at fixed z, whose q- and v-derivatives are pinocchio's:
``computeRNEADerivatives`` for :math:`M a + b - J^T\lambda` (the contact forces as
``fext``) and the frame acceleration derivatives for :math:`J a + \dot J v`; the
plastic strike :math:`K [v^+; -\Lambda] = [M v^-; 0]` likewise. So the variational
equations of a step, and its exact Poincaré Jacobian, need no finite differences.

**Infinitesimal masses.** Bodies declared infinitesimal (`WalkerSpec.infinitesimal`)
carry masses :math:`\varepsilon m_i` with :math:`\varepsilon \to 0`: M and the RNEA
are linear in the inertias, so with the heavy and the light bodies in two copies
of the model, :math:`M = M_h + \varepsilon M_l`, :math:`b = b_h + \varepsilon b_l`.
At order :math:`\varepsilon^0` the heavy KKT matrix is singular along the joints
that move only light bodies and no contact (E: coordinate directions, found once
from the model, :math:`M_h E = 0`, :math:`J E = 0`); the order :math:`\varepsilon^1`
projected on E closes it, and the exact limit is the bordered system

.. math::
    \begin{bmatrix} M_h & J^T & M_l E \\ J & 0 & 0 \\ E^T M_l & 0 & 0 \end{bmatrix}
    \begin{bmatrix} a \\ -\lambda \\ \sigma \end{bmatrix}
    = \begin{bmatrix} \tau_h - b_h \\ -\dot J v \\ -E^T b_l \end{bmatrix},\qquad \sigma = 0,

the heavy bodies unaffected by the light ones, the light ones driven by the
heavy ones (Garcia et al.'s simplest walker). E is constant, so the derivatives
are those of the same linear system. The plastic strike is the same matrix with
right side :math:`[M_h v^-; 0; E^T M_l v^-]` (the mass-orthogonal projection onto
the new contact set in its limit form, :math:`M(v^+ - v^-) = J^T\Lambda`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from bundleimpact.bundle import Bundle
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid import _kernels
from bundleimpact.hybrid._flow import Control, Flow
from bundleimpact.hybrid.contacts import Contact, stacked
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.impacts import ContactImpact, ImpactOutcome
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import SimulationResult
from bundleimpact.robot import Robot
from bundleimpact.tolerances import CONTACT_TOL, INFINITESIMAL_TOL


def _symmetric(M: np.ndarray) -> np.ndarray:
    """CRBA's upper triangle made a full symmetric matrix (a copy)."""
    out = np.array(M)
    i, j = _lower(len(out))
    out[i, j] = out[j, i]
    return out


@functools.lru_cache(maxsize=32)
def _lower(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the strict lower triangle of an n x n matrix."""
    return np.tril_indices(n, -1)


class MassSplit:
    """The robot's model as a heavy and a light copy (inertias split by joint body), with their datas.

    Args:
        robot: The robot.
        light: Joint names whose bodies are infinitesimal (empty: no split, the model as it is).
    """

    def __init__(self, robot: Robot, light: Sequence[str] = ()) -> None:
        model = robot.model
        self.robot, self.model = robot, model
        self.light = tuple(light)
        ids = {robot.joint_id(n) for n in self.light}
        self.heavy_model = model.copy()
        self.light_model = model.copy() if ids else None
        for j in range(model.njoints):
            if j in ids:
                self.heavy_model.inertias[j] = pin.Inertia.Zero()
            elif self.light_model is not None:
                self.light_model.inertias[j] = pin.Inertia.Zero()
        self.heavy_data = self.heavy_model.createData()
        self.light_data = self.light_model.createData() if self.light_model is not None else None
        self.systems: dict[tuple, PinnedSystem] = {}  # `pinned_system`'s, shared by the flows and strikes of runs

    def mass_matrices(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(M_h, M_l) at q, symmetric (M_l None without light bodies)."""
        heavy = _symmetric(pin.crba(self.heavy_model, self.heavy_data, q))
        if self.light_model is None:
            return heavy, None
        return heavy, _symmetric(pin.crba(self.light_model, self.light_data, q))

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(tau_h, tau_l): the inverse dynamics of each copy at (q, v, a), gravity included."""
        th = np.array(pin.rnea(self.heavy_model, self.heavy_data, q, v, a))
        tl = None if self.light_model is None else np.array(pin.rnea(self.light_model, self.light_data, q, v, a))
        return th, tl


class JointLock(Contact):
    r"""A knee latch: joint ``joint`` held at ``value`` (its row :math:`e_k^T`), a bilateral constraint.

    It behaves as a `Contact` in the event loop: a plastic `PinnedStrike` over it latches the joint,
    and it holds whatever its torque (McGeer's latched knees; no normal, so no lift-off), until a
    reset releases it. Its frame is the joint's own frame (for the names of resets and events).

    Args:
        robot: The robot.
        joint: A 1-DoF joint.
        value: The stop [rad].
    """

    def __init__(self, robot: Robot, joint: str, value: float = 0.0) -> None:
        jid = robot.joint_id(joint)
        if robot.model.joints[jid].nv != 1 or robot.model.joints[jid].nq != 1:
            raise InvalidInputError(f"a joint lock needs a 1-DoF joint with one coordinate, got {joint!r}")
        self.robot, self.frame, self.kind = robot, joint, "lock"
        self.frame_id = robot.frame_id(joint)
        self.rows = (0,)
        self.dim = 1
        self.normal = None
        self.normal_row, self.friction, self._force_rows = None, None, []  # no normal, no cone: never slips
        self.joint_id = jid
        self.value = float(value)
        self._row = np.zeros((1, robot.model.nv))
        self._row[0, robot.model.joints[jid].idx_v] = 1.0
        self._placement = robot.model.jointPlacements[jid]

    def __repr__(self) -> str:
        return f"JointLock({self.frame!r}, {self.value:g})"

    def normal_force(self, force: np.ndarray) -> float:
        """nan: a latch has no normal (it is never released by its torque)."""
        return math.nan

    def jacobian(self, data: pin.Data) -> np.ndarray:
        """The lock's row e_k^T (1, nv)."""
        return self._row

    def drift(self, data: pin.Data) -> np.ndarray:
        """Zero: the row is constant."""
        return np.zeros(1)

    def angle(self, data: pin.Data) -> float:
        """The joint's angle [rad] read from the kinematics on ``data`` (placement relative to its parent)."""
        rel = self._placement.actInv(data.oMi[self.robot.model.parents[self.joint_id]].actInv(
            data.oMi[self.joint_id]))
        return float(pin.log3(rel.rotation) @ self._axis_vector())

    def _axis_vector(self) -> np.ndarray:
        name = self.robot.model.joints[self.joint_id].shortname()
        axis = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
        if name in axis:
            return np.array(axis[name])
        return np.asarray(self.robot.model.joints[self.joint_id].extract().axis, dtype=float)

    def placement(self, data: pin.Data) -> pin.SE3:
        """The joint frame's placement (for anchors)."""
        return data.oMi[self.joint_id]

    def residual(self, data: pin.Data, anchor: pin.SE3) -> np.ndarray:
        """angle - value (1,) [rad]."""
        return np.array([self.angle(data) - self.value])


class PinnedSystem:
    r"""The pinned stance of a contact set as one KKT system, its solution and its exact derivatives.

    With the heavy and light copies of `MassSplit` (:math:`M = M_h + \varepsilon M_l`), the contact rows J
    and drift :math:`\gamma = \dot J v`, and E the light joints' coordinate directions that move neither a
    heavy body nor a contact (:math:`M_h E = 0`, :math:`J E = 0`, found once from the model's structure),

    .. math::
        K = \begin{bmatrix} M_h & J^T & M_l E \\ J & 0 & 0 \\ E^T M_l & 0 & 0 \end{bmatrix},\qquad
        K \begin{bmatrix} a \\ -\lambda \\ \sigma \end{bmatrix}
        = \begin{bmatrix} \tau_h - b_h \\ -\gamma \\ -E^T b_l \end{bmatrix}

    is the exact limit :math:`\varepsilon \to 0` (orders :math:`\varepsilon^0`, and :math:`\varepsilon^1` on E;
    :math:`\sigma = 0` at the solution, :math:`\tau_h` the torque without its entries on E). Without light
    bodies it is :math:`[M\ J^T; J\ 0]`, regular wherever M is positive definite on ker J, even where M is
    singular (the point-mass wheel). One LU factorisation per evaluation; the derivatives of the solution
    z are :math:`\partial z = -K^{-1}\,\partial R` with R the residual at fixed z, whose q- and
    v-derivatives come from ``pin.computeRNEADerivatives`` (the contact forces as ``fext``, plus the turn
    of a world-aligned force in the joint frame) and ``pin.getFrameAccelerationDerivatives``. The plastic
    strike is the same K with right side :math:`[M_h v^-; 0; E^T M_l v^-]` and unknowns
    :math:`[v^+; -\Lambda; \sigma]`.

    Args:
        split: The robot's `MassSplit`.
        contacts: The active contacts and joint locks.
        q: A configuration at which the structure and the regularity of K are checked.

    Raises:
        InvalidInputError: K is singular: the pinned motions move no mass in some direction (and no
            infinitesimal body resolves it).
    """

    def __init__(self, split: MassSplit, contacts: Sequence[Contact], q: np.ndarray) -> None:
        self.split, self.contacts = split, list(contacts)
        model = split.model
        self.model, self.nv = model, model.nv
        self.m = sum(c.dim for c in self.contacts)
        self._data, self._dd, self._hd, self._ld = (model.createData() for _ in range(4))
        Mh, Ml = split.mass_matrices(q)
        J = self.jacobian(q, self._data)
        light = [k for n in split.light for k in _coordinates(model, split.robot.joint_id(n))]
        self.E = np.array([k for k in light if not Mh[:, k].any() and not J[:, k].any()], dtype=int)
        K = self._matrix(Mh, Ml, J)
        s = np.linalg.svd(K, compute_uv=False)
        if s[-1] <= INFINITESIMAL_TOL * s[0]:
            n = int(np.sum(s <= INFINITESIMAL_TOL * s[0]))
            raise InvalidInputError(
                f"{model.name}: with {[c.frame for c in self.contacts]} pinned, {n} direction(s) move no mass (the "
                "kinetic energy on the pinned motions is singular): give the bodies mass, or declare them "
                "infinitesimal (WalkerSpec.infinitesimal)"
            )

    # ------------------------------------------------------------ pieces
    def jacobian(self, q: np.ndarray, data: pin.Data) -> np.ndarray:
        """The stacked contact rows J (m, nv) at q (kinematics computed on ``data``)."""
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        return stacked(self.contacts, data)

    def _matrix(self, Mh: np.ndarray, Ml: np.ndarray | None, J: np.ndarray) -> np.ndarray:
        """K filled in place (its zero blocks stay zero): valid until the next evaluation."""
        nv, m, k = self.nv, self.m, len(self.E)
        K = self.__dict__.get("_K")
        if K is None:
            K = self._K = np.zeros((nv + m + k, nv + m + k))
        K[:nv, :nv] = Mh
        K[:nv, nv:nv + m] = J.T
        K[nv:nv + m, :nv] = J
        if k:
            assert Ml is not None  # E holds light joints only
            K[:nv, nv + m:] = Ml[:, self.E]
            K[nv + m:, :nv] = Ml[self.E]
        return K

    def _forces(self, force: np.ndarray, data: pin.Data) -> tuple[pin.StdVec_Force, np.ndarray]:
        r"""The contact forces as pinocchio's ``fext`` (joint frames), and the q-derivative (nv, nv) of
        :math:`-\sum_i J_i^T F_i(q)` that holding ``fext`` fixed misses: a world-aligned force turns in its joint's
        frame, :math:`\delta f_i = [f_i]_\times J_{i,\omega}\,\delta q` (needs joint Jacobians on ``data``)."""
        model = self.model
        fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            fext.append(pin.Force.Zero())
        turn = np.zeros((self.nv, self.nv))
        i = 0
        for c in self.contacts:
            f = force[i:i + c.dim]
            i += c.dim
            if isinstance(c, JointLock):  # a joint torque on a constant row: no fext, no derivative
                continue
            frame = model.frames[c.frame_id]
            jid = frame.parentJoint
            w = c.world_wrench(f)
            R = data.oMi[jid].rotation
            fl, ml = R.T @ w[:3], R.T @ w[3:]
            t = frame.placement.translation
            fext[jid] = fext[jid] + pin.Force(fl, ml + np.cross(t, fl))
            Ji = pin.getJointJacobian(model, data, jid, pin.LOCAL)
            dF = np.vstack([pin.skew(fl), pin.skew(ml) + pin.skew(t) @ pin.skew(fl)]) @ Ji[3:]
            turn -= Ji.T @ dF
        return fext, turn

    def _row_derivatives(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, order: int = 2,
                         ) -> tuple[np.ndarray, np.ndarray]:
        r"""q- and v-derivatives (m, nv) of the contact rows' classical acceleration :math:`J a + \dot J v` at fixed
        a (``order`` 2), or of their velocity J v (``order`` 1, then a = 0).

        From pinocchio's LOCAL frame derivatives (its LOCAL_WORLD_ALIGNED ones differ from differences of
        ``getFrameAcceleration`` in pinocchio 4.1), turned to world axes: for a local vector x,
        :math:`\delta(R x) = R\,(\delta x - [x]_\times J_\omega \delta q)`, J_omega the frame's local angular rows.
        """
        model, data = self.model, self._dd
        pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
        dq, dv = np.zeros((self.m, self.nv)), np.zeros((self.m, self.nv))
        i = 0
        for c in self.contacts:
            if not isinstance(c, JointLock):
                dV_dq, dA_dq, dA_dv, dA_da = pin.getFrameAccelerationDerivatives(model, data, c.frame_id, pin.LOCAL)
                vel = pin.getFrameVelocity(model, data, c.frame_id, pin.LOCAL)
                lin, ang = vel.linear, vel.angular
                R = pin.updateFramePlacement(model, data, c.frame_id).rotation
                Jw = pin.getFrameJacobian(model, data, c.frame_id, pin.LOCAL)[3:]
                if order == 1:
                    x = np.concatenate([lin, ang])
                    xq, xv = dV_dq, dA_da
                else:  # classical acceleration a_lin + w x v_lin: d(w x v) = -[v] dw + [w] dv
                    acc = pin.getFrameAcceleration(model, data, c.frame_id, pin.LOCAL)
                    x = np.concatenate([acc.linear + np.cross(ang, lin), acc.angular])
                    xq = np.vstack([dA_dq[:3] - pin.skew(lin) @ dV_dq[3:] + pin.skew(ang) @ dV_dq[:3], dA_dq[3:]])
                    xv = np.vstack([dA_dv[:3] - pin.skew(lin) @ dA_da[3:] + pin.skew(ang) @ dA_da[:3], dA_dv[3:]])
                wq = np.vstack([R @ (xq[:3] - pin.skew(x[:3]) @ Jw), R @ (xq[3:] - pin.skew(x[3:]) @ Jw)])
                wv = np.vstack([R @ xv[:3], R @ xv[3:]])
                dq[i:i + c.dim], dv[i:i + c.dim] = wq[list(c.rows)], wv[list(c.rows)]
            i += c.dim
        return dq, dv

    # ------------------------------------------------------------ the flow
    def solve(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray | None = None,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a (nv,), contact forces lambda (m,), K) at (q, v) under torques tau: one LU solve (numpy's, which is
        much cheaper than scipy's ``lu_solve`` at these sizes)."""
        split, nv, m = self.split, self.nv, self.m
        model, hd = split.heavy_model, self._hd
        pin.computeAllTerms(model, hd, q, v)  # M, b, Jacobians, and the kinematics at zero acceleration (drift)
        Mh = _symmetric(hd.M)
        J = stacked(self.contacts, hd)
        gamma = np.concatenate([c.drift(hd) for c in self.contacts])
        rhs = np.zeros(nv + m + len(self.E))
        rhs[:nv] = -hd.nle
        if tau is not None:
            rhs[:nv] += tau
        rhs[nv:nv + m] = -gamma
        Ml = None
        if len(self.E):
            assert split.light_model is not None and split.light_data is not None
            Ml = _symmetric(pin.crba(split.light_model, split.light_data, q))
            rhs[self.E] = -hd.nle[self.E]  # no torque on an infinitesimal body's coordinate
            rhs[nv + m:] = -pin.nonLinearEffects(split.light_model, split.light_data, q, v)[self.E]
        K = self._matrix(Mh, Ml, J)
        z = np.linalg.solve(K, rhs)
        return z[:nv], -z[nv:nv + m], K

    def derivatives(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, da/dq, da/dv) of the passive pinned stance (exact)."""
        a, lam, K = self.solve(q, v)
        dq, dv = self._residual_derivatives(q, v, a, lam)
        dz = np.linalg.solve(K, -np.hstack([dq, dv]))
        return a, dz[:self.nv, :self.nv], dz[:self.nv, self.nv:]

    def _residual_derivatives(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, lam: np.ndarray,
                              ) -> tuple[np.ndarray, np.ndarray]:
        split, nv, m = self.split, self.nv, self.m
        data = self._data
        pin.computeJointJacobians(self.model, data, q)
        fext, turn = self._forces(lam, data)
        tq, tv, _ = pin.computeRNEADerivatives(split.heavy_model, split.heavy_data, q, v, a, fext)
        cq, cv = self._row_derivatives(q, v, a)
        rows = nv + m + len(self.E)
        dq, dv = np.zeros((rows, nv)), np.zeros((rows, nv))
        dq[:nv], dv[:nv] = tq + turn, tv
        dq[nv:nv + m], dv[nv:nv + m] = cq, cv
        if len(self.E):
            assert split.light_model is not None and split.light_data is not None
            lq, lv, _ = pin.computeRNEADerivatives(split.light_model, split.light_data, q, v, a)
            dq[nv + m:], dv[nv + m:] = lq[self.E], lv[self.E]
        return dq, dv

    # ------------------------------------------------------------ the strike
    def impact(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                            np.ndarray | None]:
        """(v+ (nv,), impulses Lambda (m,), K, M_h, M_l) of the plastic strike onto J v+ = 0."""
        split, nv, m = self.split, self.nv, self.m
        Mh, Ml = split.mass_matrices(q)
        J = self.jacobian(q, self._data)
        rhs = np.zeros(nv + m + len(self.E))
        rhs[:nv] = Mh @ v
        if len(self.E):
            assert Ml is not None
            rhs[nv + m:] = (Ml @ v)[self.E]
        K = self._matrix(Mh, Ml, J)
        z = np.linalg.solve(K, rhs)
        return z[:nv], -z[nv:nv + m], K, Mh, Ml

    def strike(self, q: np.ndarray, v: np.ndarray, kernel: Callable) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v+, Lambda, J) of `impact` without the KKT matrix: with no light bodies, CRBA's upper triangle and J
        in one solve of ``kernel`` (`bundleimpact.hybrid._kernels.kkt_impulse` or its compiled twin); else
        `impact`'s."""
        J = self.jacobian(q, self._data)
        if len(self.E):
            v_plus, impulse = self.impact(q, v)[:2]
            return v_plus, impulse, J
        M = pin.crba(self.split.heavy_model, self.split.heavy_data, q)
        v_plus, impulse = np.empty(self.nv), np.empty(self.m)
        kernel(M, v, J, v_plus, impulse)
        return v_plus, impulse, J

    def impact_derivatives(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""(v+, dv+/dq, dv+/dv-) of the plastic strike (exact): :math:`\partial_q (M \Delta v)` from RNEA's
        derivatives at zero velocity minus gravity's, :math:`\partial_q (J v^+)` from the frame velocity's."""
        split, nv, m = self.split, self.nv, self.m
        v_plus, imp, K, Mh, Ml = self.impact(q, v)
        dv = v_plus - v
        zero = np.zeros(nv)
        fext, turn = self._forces(imp, self._data)
        tq = pin.computeRNEADerivatives(split.heavy_model, split.heavy_data, q, zero, dv, fext)[0].copy()
        tq -= pin.computeGeneralizedGravityDerivatives(split.heavy_model, split.heavy_data, q)
        rows = nv + m + len(self.E)
        dq, dvm = np.zeros((rows, nv)), np.zeros((rows, nv))
        dq[:nv], dvm[:nv] = tq + turn, -Mh
        dq[nv:nv + m] = self._row_derivatives(q, v_plus, zero, order=1)[0]
        if len(self.E):
            assert split.light_model is not None and split.light_data is not None and Ml is not None
            lq = pin.computeRNEADerivatives(split.light_model, split.light_data, q, zero, dv)[0].copy()
            lq -= pin.computeGeneralizedGravityDerivatives(split.light_model, split.light_data, q)
            dq[nv + m:], dvm[nv + m:] = lq[self.E], -Ml[self.E]
        dz = np.linalg.solve(K, -np.hstack([dq, dvm]))
        return v_plus, dz[:nv, :nv], dz[:nv, nv:]


def _coordinates(model: pin.Model, jid: int) -> range:
    """The velocity coordinates of joint ``jid``."""
    return range(model.joints[jid].idx_v, model.joints[jid].idx_v + model.joints[jid].nv)


class PinnedFlow(Flow):
    """`Flow` whose contact dynamics and velocity projection are one `PinnedSystem` solve (no M^-1).

    Without contacts it is pinocchio's ABA as in `Flow` (needs a regular M). Control torques act on the
    heavy bodies' equations (an infinitesimal body cannot take a finite torque).

    Args:
        robot: The robot.
        split: Its `MassSplit` (heavy and infinitesimal bodies).
        control: Torques tau(t, q, v) (nv,), or None.
    """

    _one_call = False  # its stance is its own KKT system (a mass matrix that may be singular), not pinocchio's

    def __init__(self, robot: Robot, split: MassSplit, control: Control | None = None, method: str = "RK45",
                 backend: str = "python") -> None:
        super().__init__(robot, control, method, backend)
        self.split = split
        self.system: PinnedSystem | None = None
        self._systems = split.systems  # built and checked once per contact set and split, kept across runs
        self._kkt: Callable = _kernels.kkt_kernel(self.backend)  # the stance path's solve (`Flow.step`)
        self._impulse: Callable = _kernels.impulse_kernel(self.backend)  # ... and its projection's (`project`)

    def _passive_single_contact(self) -> bool:
        """`Flow.step`'s stance path: no control, one `Contact` of a frame's rows, no infinitesimal body (the
        model is its heavy copy); its stages solve the KKT system (`bundleimpact.hybrid._kernels.kkt_solve`)
        from the same pinocchio pass as `PinnedSystem.solve`."""
        return self.control is None and self._single is not None and self.split.light_model is None

    def set_contacts(self, contacts: Sequence[Contact], q: np.ndarray) -> None:
        """`Flow.set_contacts`, and the `PinnedSystem` of the set (built and checked once per set)."""
        super().set_contacts(contacts, q)
        self.system = pinned_system(self.split, self._systems, self.contacts, q) if self.contacts else None

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, copy: bool = True) -> np.ndarray:
        """a(t, q, v) (nv,) with the active contacts pinned; the contact forces go to ``contact_forces``."""
        if self.system is None:
            return super().acceleration(t, q, v, copy)
        self.aba_calls += 1
        if self._fast:  # the stance path of `Flow.step`: one pinocchio pass, the frame's rows, one KKT solve
            model, data, lwa = self.model, self.data, pin.LOCAL_WORLD_ALIGNED
            fid, take = self._single  # type: ignore[misc]  # set with _fast
            pin.computeAllTerms(model, data, q, v)
            self._at = self._terms = q
            a, self.contact_forces = np.empty(model.nv), np.empty(self.system.m)
            self._kkt(data.M, data.nle, pin.getFrameJacobian(model, data, fid, lwa).reshape(6, -1)[take],
                      pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector[take], a, self.contact_forces)
            return a
        tau = None if self.control is None else self._checked_control(self.control(t, q, v), t, q, v)
        a, self.contact_forces, _ = self.system.solve(q, v, tau)
        return a

    def project(self, q: np.ndarray, v: np.ndarray, guard: Guard | None = None,
                tol: float = CONTACT_TOL) -> tuple[np.ndarray, np.ndarray]:
        """`Flow.project`'s positions, and the velocity projection onto J v = 0 as a plastic `PinnedSystem` strike
        where :math:`|J v| >` tol max(1, |v|) (or onto a guard); q and v themselves where nothing moved them."""
        if self._fast and guard is None:
            return self._drift(q, v, tol)
        q_in = q
        q, _ = super().project(q, self._zero, guard, tol)
        if self.system is None:
            return q, v
        if not self._fast:
            if q is q_in and guard is None and float(np.abs(self.contact_jacobian(q).dot(v)).max()) <= \
                    tol * max(1.0, float(np.abs(v).max())):
                return q, v
            return q, self.system.impact(q, v)[0]
        J = self.contact_jacobian(q)  # `PinnedSystem.impact` on the stance path: K [v+; -p] = [M v; 0], one solve
        if q is q_in and guard is None and \
                float(np.abs(J.dot(v)).max()) <= tol * max(1.0, float(np.abs(v).max())):
            return q, v
        return q, self._impulse_at(q, v, J, False)

    def _drift(self, q: np.ndarray, v: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """`project` on the stance path with no guard (a step's end): the positions by `Flow._on_contacts`, the
        velocity by one KKT solve where :math:`|J v| >` tol max(1, |v|), with the mass matrix of the step's last
        stage where q is its configuration and did not move (its ``computeAllTerms``: no CRBA of its own)."""
        terms = self._terms is q and self._at is q  # data holds computeAllTerms at this very q
        q1, J = self._on_contacts(q, tol)
        if float(np.maximum.reduce(np.abs(J.dot(v)))) <= tol * max(1.0, float(np.maximum.reduce(np.abs(v)))):
            return q1, v
        return q1, self._impulse_at(q1, v, J, terms and q1 is q)

    def _impulse_at(self, q: np.ndarray, v: np.ndarray, J: np.ndarray, terms: bool) -> np.ndarray:
        """`PinnedSystem.impact` on the stance path, :math:`K [v^+; -p] = [M v; 0]` in one solve
        (`bundleimpact.hybrid._kernels.kkt_impulse`); ``terms``: ``data.M`` is already M(q)."""
        if terms:
            M = self.data.M
        else:
            M = pin.crba(self.model, self.data, q)
            self._at = self._terms = None  # crba's pass: the Jacobians' kinematics are not promised to survive it
        v_plus, impulse = np.empty(self.model.nv), np.empty(self.system.m)  # type: ignore[union-attr]
        self._impulse(M, v, J, v_plus, impulse)
        return v_plus


def pinned_system(split: MassSplit, cache: dict[tuple, PinnedSystem], contacts: Sequence[Contact],
                  q: np.ndarray) -> PinnedSystem:
    """The `PinnedSystem` of a contact set, from ``cache`` or built there; keyed by what the system depends on,
    each contact's type, frame and pinned rows (the split's cache is shared by its flows and strikes)."""
    key = tuple((type(c).__name__, c.frame, c.rows) for c in contacts)
    if key not in cache:
        cache[key] = PinnedSystem(split, contacts, q)
    return cache[key]


class PinnedStrike(ContactImpact):
    """A plastic strike of frames on the world, solved as a `PinnedSystem` (no M^-1)."""

    def __init__(self, robot: Robot, contacts: Sequence[Contact], split: MassSplit, backend: str = "python") -> None:
        super().__init__(robot, list(contacts))
        self.split = split
        self._systems = split.systems  # shared with the split's flows (`pinned_system`: struck contacts first)
        self._impulse = _kernels.impulse_kernel(_kernels.resolve_backend(backend))  # `PinnedSystem.strike`'s

    def system(self, q: np.ndarray, held: Sequence[Contact] = ()) -> PinnedSystem:
        """The `PinnedSystem` of the struck frames and the ``held`` contacts."""
        contacts = self.contacts + [c for c in held if c.frame not in self.frames]
        return pinned_system(self.split, self._systems, contacts, q)

    def apply(self, q: np.ndarray, v: np.ndarray, *, held: Sequence[Contact] = ()) -> ImpactOutcome:
        """The plastic impact at (q, v-) with ``held`` contacts kept at rest; impulses from the same solve."""
        q, v = self.robot.check_q(q), self.robot.check_v(v)
        system = self.system(q, held)
        v_plus, impulse, J = system.strike(q, v, self._impulse)
        if not math.isfinite(float(v_plus.sum())):
            raise InvalidInputError(f"the strike of {self.frames} gave non-finite velocities")
        return ImpactOutcome(v_plus, impulse, J)


def simulate_pinned(robot: Robot, split: MassSplit, q: np.ndarray, v: np.ndarray, *, t_final: float,
                    resets: list[Reset], contacts: Sequence[Contact], options: SimulationOptions,
                    bundle: Bundle | None = None, control: Control | None = None,
                    t0: float = 0.0) -> SimulationResult:
    """`bundleimpact.hybrid.simulate`'s event loop on a `PinnedFlow` from (q, v) at t0 (arguments checked by
    the caller)."""
    from bundleimpact.hybrid.simulate import _Run  # the package's own event loop, on this flow

    flow = PinnedFlow(robot, split, control, options.method, options.backend)
    flow.set_contacts(list(contacts), q)
    q, v = flow.project(q, v)
    return _Run(robot, flow, resets, bundle, options).run(t0, q, v, t_final)
