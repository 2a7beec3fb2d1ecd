r"""The continuous flow on TQ: pinocchio's forward dynamics, integrated on the configuration manifold.

The state is (q, v), q on the manifold (quaternions and unit complex numbers
stay unit) and v in pinocchio's tangent coordinates. Each step works in the
chart :math:`q = q_0 \oplus \delta` at its start, where the flow reads

.. math::
    \dot\delta = \frac{\partial\, (q_0 \ominus q)}{\partial q}\, v, \qquad \dot v = a(t, q, v),

(``pin.dDifference``; the identity on vector-space joints) and is integrated
by an embedded pair with error control on (delta, v): Dormand-Prince 5(4) or,
for tight tolerances, DOP853 (coefficients as scipy.integrate publishes them,
`SimulationOptions.method`). The acceleration is ``pin.aba`` without contacts;
with them one ``pin.computeAllTerms`` pass (its forward pass at zero joint
acceleration also gives the contacts' drift) and ``pin.forwardDynamics`` with the
active contacts' Jacobian and drift. On a vector space (nq = nv) without a control
and with one contact (the walkers' stance) a stage is one product in second-order
form and one closure over those pinocchio calls; the contact forces of every
stage are kept (`Flow.stage_forces`), so lift-offs are bracketed without extra
dynamics calls.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.integrate import DOP853, RK45

from bundleimpact.errors import GuardError, InvalidInputError
from bundleimpact.hybrid import _sliding
from bundleimpact.hybrid._control import adapt
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard
from bundleimpact.robot import Robot
from bundleimpact.tolerances import CONTACT_TOL, PROJECT_TOL, RANK_TOL, SURFACE_TOL

Control = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

# Dormand-Prince 5(4): nodes, stage matrix, 5th-order weights, error weights (5th - 4th)
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)
_A_MAT = np.array([list(row) + [0.0] * (7 - len(row)) for row in _A])  # (7, 7), row i uses columns < i
_DENSE = np.asarray(RK45.P)  # Dormand-Prince dense-output coefficients (7, 4), as scipy publishes them
_E_ARR = np.array(_E)
_EMPTY = np.zeros(0)
# Hermite interpolation on [0, 1] in monomials theta, theta^2, ...: the quintic's coefficients from
# (p'(0), p''(0), p(1), p'(1), p''(1)) with p(0) = 0, the cubic's from (p'(0), p(1), p'(1))
_QUINTIC = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0, 0.0], [-6.0, -1.5, 10.0, -4.0, 0.5],
                     [8.0, 1.5, -15.0, 7.0, -1.0], [-3.0, -0.5, 6.0, -3.0, 0.5]])
_CUBIC = np.array([[1.0, 0.0, 0.0], [-2.0, 3.0, -1.0], [1.0, -2.0, 1.0]])

METHODS = ("RK45", "DOP853")
"""The embedded Runge-Kutta pairs of the flow (`SimulationOptions.method`)."""


@dataclass(frozen=True)
class _Pair:
    """An embedded explicit Runge-Kutta pair with a first-same-as-last stage.

    Attributes:
        name: "RK45" or "DOP853".
        c: Nodes (S + 1,): stage i is at t + c[i] h; the last stage is f at the step's end.
        A: Stage matrix (S + 1, S + 1), row i uses columns < i; its last row holds the solution weights.
        exponent: The step-size exponent, 1 / (order of the error estimate + 1).
    """

    name: str
    c: np.ndarray
    A: np.ndarray
    exponent: float

    @functools.cached_property
    def second_order(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""(P0, P1, P2), each (S + 1, 2, S + 3): the stages of :math:`\ddot q = a` on a vector space.

        With :math:`v_i = v_0 + h\sum_k A_{ik} a_k` the stage positions are
        :math:`q_i = q_0 + h\,(\textstyle\sum_j A_{ij})\,v_0 + h^2 (A^2)_{ik} a_k`, so
        :math:`[q_i; v_i] = (P_0 + h P_1 + h^2 P_2)_i\,[q_0; v_0; a_0; \dots; a_S]`: one product a stage.
        """
        n = len(self.c)
        P0, P1, P2 = np.zeros((n, 2, n + 2)), np.zeros((n, 2, n + 2)), np.zeros((n, 2, n + 2))
        P0[:, 0, 0] = P0[:, 1, 1] = 1.0
        P1[:, 0, 1] = self.A.sum(axis=1)
        P1[:, 1, 2:] = self.A
        P2[:, 0, 2:] = self.A @ self.A
        return P0, P1, P2

    @property
    def stages(self) -> int:
        """Dynamics evaluations per step (the first stage is the last one of the step before)."""
        return len(self.c) - 1


def _dop853() -> _Pair:
    """Dormand-Prince 8(5,3), its coefficients as scipy.integrate.DOP853 publishes them."""
    s = DOP853.n_stages
    A = np.zeros((s + 1, s + 1))
    A[:s, :s] = DOP853.A
    A[s, :s] = DOP853.B
    return _Pair("DOP853", np.append(DOP853.C, 1.0), A, 1.0 / (DOP853.error_estimator_order + 1))


_PAIRS = {"RK45": _Pair("RK45", np.array(_C), _A_MAT, 0.2), "DOP853": _dop853()}
_E3, _E5 = np.asarray(DOP853.E3), np.asarray(DOP853.E5)


@dataclass
class Step:
    """One accepted step from t0 to t1, with its stages for the dense output.

    Attributes:
        K: For ``order`` 5, the 7 stage derivatives [d delta/dt, dv/dt] (7, 2 nv) in the chart at q0;
            for ``order`` 8, the coefficients of theta, ..., theta^7 of the increment [delta, v - v0]
            (7, 2 nv) of the Hermite interpolant (see `Step.state`).
        order: 5 (Dormand-Prince 5(4)) or 8 (DOP853).
    """

    t0: float
    t1: float
    q0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    q1: np.ndarray
    v1: np.ndarray
    a1: np.ndarray
    K: np.ndarray
    order: int = 5

    def state(self, t: float, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
        r"""(q, v) at t in [t0, t1] in the step's chart; at :math:`\theta = 1` it is the step's end exactly.

        Order 5: Dormand-Prince's 4th-order continuous extension,
        :math:`(\delta, v - v_0)(\theta) = h\,K^T P\,[\theta, \theta^2, \theta^3, \theta^4]`
        with scipy's ``RK45.P`` coefficients. Order 8: Hermite interpolation through the step's
        ends, quintic in :math:`\delta` (value, rate and acceleration at both ends; error
        :math:`O(h^6)`) and cubic in v (value and acceleration; :math:`O(h^4)`), so no extra
        dynamics evaluation is spent on it.
        """
        h = self.t1 - self.t0
        if h <= 0 or t >= self.t1:
            return self.q1.copy(), self.v1.copy()
        theta = (t - self.t0) / h
        if self.order == 5:
            incr = (h * _DENSE.dot(np.array([theta, theta**2, theta**3, theta**4]))).dot(self.K)
        else:
            incr = np.cumprod(np.full(7, theta)).dot(self.K)
        nv = len(self.v0)
        return pin.integrate(model, self.q0, incr[:nv]), self.v0 + incr[nv:]


def _hermite(h: float, v0: np.ndarray, a0: np.ndarray, delta1: np.ndarray, rate1: np.ndarray,
             v1: np.ndarray, a1: np.ndarray) -> np.ndarray:
    r"""The (7, 2 nv) monomial coefficients of `Step.state`'s order-8 interpolant.

    :math:`\delta(\theta)` is the quintic with :math:`\delta(0) = 0`, :math:`\delta'(0) = h v_0`,
    :math:`\delta''(0) = h^2 a_0` (the chart's second derivative at its origin), :math:`\delta(1) =
    \delta_1`, :math:`\delta'(1) = h\,\dot\delta_1`, :math:`\delta''(1) = h^2 a_1` (exact on
    vector-space joints, :math:`O(|\delta|\,|v|^2)` off on Lie groups); :math:`v(\theta) - v_0` the cubic
    with rates :math:`h a_0`, :math:`h a_1` and end value :math:`v_1 - v_0`. Both are constant matrices
    (`_QUINTIC`, `_CUBIC`) applied to the end conditions.
    """
    nv = len(v0)
    out = np.zeros((7, 2 * nv))
    hh = h * h
    out[:5, :nv] = _QUINTIC.dot(np.array((h * v0, hh * a0, delta1, h * rate1, hh * a1)))
    out[:3, nv:] = _CUBIC.dot(np.array((h * a0, v1 - v0, h * a1)))
    return out


def _min_norm(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    r"""The minimum-norm solution of :math:`J\,x = r`: :math:`J^T (J J^T)^{-1} r` where J has full row rank
    (the contacts passed `_check_rank`), else least squares (a guard row dependent on the contacts' rows)."""
    try:
        return J.T.dot(np.linalg.solve(J.dot(J.T), r))
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(J, r, rcond=None)[0]


def _check_rank(robot: Robot, contacts: list[Contact], q: np.ndarray) -> None:
    """Refuse a redundant contact set (its stacked Jacobian not of full row rank) with a clear error.

    Raises:
        InvalidInputError: rank below the number of pinned rows (e.g. a "point" contact on a robot that
            only moves in a plane: use "planar"; or several points of one rigid foot).
    """
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    J = np.vstack([c.jacobian(data) for c in contacts])
    rank = int(np.linalg.matrix_rank(J, tol=RANK_TOL * max(1.0, float(np.abs(J).max()))))
    if rank < J.shape[0]:
        raise InvalidInputError(
            f"the contacts {[c.frame for c in contacts]} pin {J.shape[0]} rows of rank {rank}: redundant "
            "(a 'point' contact on a planar robot needs kind='planar'; several points of one foot need 'flat')"
        )


class Flow:
    """The vector field (q, v) -> (v, a) of a robot with optional torques and contacts.

    Args:
        robot: The robot.
        control: Torques tau(t, q, v) or tau(t, q, v, contacts) (nv,) in [N m] / [N] (`bundleimpact.hybrid._control`),
            or None for none.
        method: The Runge-Kutta pair, one of `METHODS`.

    Attributes:
        aba_calls: Number of dynamics evaluations so far (ABA or constrained).
        stage_forces: After `step`, the contact forces (S + 1, rows) at its stages (row 0 unset),
            with contacts; ``stage_nodes`` are their times as fractions of the step.
    """

    def __init__(self, robot: Robot, control: Control | None = None, method: str = "RK45") -> None:
        self.robot, self.model = robot, robot.model
        self.data = robot.model.createData()
        self.contact_frames: tuple[str, ...] = ()  # the active contacts' frames, for a 4-argument control
        self.control = None if control is None else adapt(control, lambda: self.contact_frames)
        self.pair = _PAIRS[method]
        self.contacts: list[Contact] = []
        self.anchors: list[pin.SE3] = []
        self.aba_calls = 0
        self._zero = np.zeros(robot.model.nv)
        self._shape = (robot.model.nv,)
        self._flat = robot.model.nq == robot.model.nv
        self._full_rank: set[tuple[str, ...]] = set()  # contact sets whose Jacobian was of full row rank
        self._at: np.ndarray | None = None  # the q at which ``data`` holds kinematics and Jacobians (identity)
        self._normals = np.zeros((0, 0))
        self._single: tuple[int, slice] | None = None
        self._sliding = False  # a Coulomb-sliding contact is active (bundleimpact.hybrid._sliding)
        self._nodes = tuple(float(x) for x in self.pair.c)
        self.stage_nodes = self.pair.c
        self.stage_forces = np.zeros((len(self.pair.c), 0))
        self.time = 0.0  # moving contacts (hybrid/moving_contacts.py): the time their surfaces are read at
        self._moving: list[Contact] = []

    # ------------------------------------------------------------ contacts
    def set_contacts(self, contacts: Sequence[Contact], q: np.ndarray) -> None:
        """Make ``contacts`` the active set: contacts already active keep their anchors, new ones are
        anchored where their frames are at q."""
        old = {c.frame: a for c, a in zip(self.contacts, self.anchors, strict=True)}
        frames = tuple(c.frame for c in contacts)
        if contacts and frames not in self._full_rank:  # a set is redundant by structure: checked once
            _check_rank(self.robot, list(contacts), q)
            self._full_rank.add(frames)
        self.contacts = list(contacts)
        self._sliding = any(getattr(c, "slides", False) for c in self.contacts)  # hybrid._sliding
        self.contact_frames = tuple(c.frame for c in self.contacts)
        self._at = None
        pin.framesForwardKinematics(self.model, self.data, q)
        self._moving = [c for c in self.contacts if getattr(c, "moving", False)]  # moving contacts: at the
        self.set_time(self.time)  # flow's time, anchored in their surfaces' frames (hybrid/moving_contacts.py)
        self.anchors = [old[c.frame].copy() if c.frame in old else c.anchor(self.data)  # type: ignore[attr-defined]
                        if c in self._moving else self.data.oMf[c.frame_id].copy() for c in self.contacts]
        rows = sum(c.dim for c in self.contacts)
        self._normals = np.full((rows, len(self.contacts)), math.nan)  # force rows -> normal forces
        i = 0
        for j, c in enumerate(self.contacts):
            row = getattr(c, "normal_row", None)  # a subclass (gait._pinned.JointLock) may have none
            if row is not None:
                self._normals[:, j] = 0.0
                self._normals[i : i + c.dim, j] = row
            i += c.dim
        self.stage_forces = np.zeros((len(self.pair.c), rows))
        self._single = None  # one contact: (frame id, its rows of the 6D frame motion) for the fast path
        if len(self.contacts) == 1 and type(self.contacts[0]) is Contact:  # a frame's rows: the inlined calls
            r = self.contacts[0].rows
            step = r[1] - r[0] if len(r) > 1 else 1
            if tuple(range(r[0], r[-1] + 1, step)) == r:
                self._single = (self.contacts[0].frame_id, slice(r[0], r[-1] + 1, step))

    def set_time(self, t: float) -> None:
        """The time [s] at which contacts on moving surfaces read them (`bundleimpact.hybrid.moving_contacts`)."""
        self.time = t
        for c in self._moving:
            c.set_time(t)  # type: ignore[attr-defined]

    def contact_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Stacked Jacobian of the active contacts at q (frame placements updated on the way).

        The kinematics of the last dynamics evaluation are reused when it was at this very q.
        """
        if self._at is not q:
            pin.computeJointJacobians(self.model, self.data, q)
            self._at = q
        pin.updateFramePlacements(self.model, self.data)
        if len(self.contacts) == 1:
            return self.contacts[0].jacobian(self.data)
        return np.vstack([c.jacobian(self.data) for c in self.contacts])

    # ------------------------------------------------------------ dynamics
    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, copy: bool = True) -> np.ndarray:
        """a(t, q, v) (nv,); with contacts the forces are left in ``contact_forces``.

        With contacts: ``computeAllTerms`` (whose forward pass at zero joint acceleration also gives
        the drift) and ``forwardDynamics(tau, J, gamma)`` for the KKT system.
        """
        self.aba_calls += 1
        if self._moving:  # moving contacts read the time (hybrid/moving_contacts.py)
            self.set_time(t)
        if self.control is None:
            tau = self._zero
        else:
            tau = self.control(t, q, v)
            if not (isinstance(tau, np.ndarray) and tau.shape == self._shape and math.isfinite(tau.sum())):
                tau = self._checked_control(tau, t, q, v)
        if not self.contacts:
            a = pin.aba(self.model, self.data, q, v, tau)
            self._at = None
            return a.copy() if copy else a
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        self._at = q
        if self._sliding:  # --- sliding contacts: the non-symmetric system of bundleimpact.hybrid._sliding ---
            a, self.contact_forces, _ = _sliding.acceleration(model, data, self.contacts, tau, v)
            return a
        if self._single is not None:  # Contact.drift and Contact.jacobian, inlined (tests/test_flow.py)
            fid, take = self._single
            gamma = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector[take]
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[take]
        elif len(self.contacts) == 1:
            gamma = self.contacts[0].drift(data)
            J = self.contacts[0].jacobian(data)
        else:
            gamma = np.concatenate([c.drift(data) for c in self.contacts])
            J = np.vstack([c.jacobian(data) for c in self.contacts])
        a = pin.forwardDynamics(model, data, tau, J, gamma, 0.0)
        self.contact_forces = data.lambda_c  # the last evaluation's: read before the next one
        return a.copy() if copy else a

    def _passive_single_contact(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
        """`acceleration` without a control and with one contact, as a closure over its pinocchio calls
        (the same calls; the caller counts them and keeps ``_at`` and ``contact_forces``), or None."""
        if self.control is not None or self._single is None or type(self).acceleration is not Flow.acceleration:
            return None  # a subclass with its own dynamics (gait._pinned.PinnedFlow) keeps them
        model, data, zero = self.model, self.data, self._zero
        fid, take = self._single
        all_terms, frame_acc, frame_jac = pin.computeAllTerms, pin.getFrameClassicalAcceleration, pin.getFrameJacobian
        forward, lwa = pin.forwardDynamics, pin.LOCAL_WORLD_ALIGNED

        def accel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            all_terms(model, data, q, v)
            return forward(model, data, zero, frame_jac(model, data, fid, lwa)[take],
                           frame_acc(model, data, fid, lwa).vector[take], 0.0)

        return accel

    def _checked_control(self, tau: object, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The control's output as a float (nv,) array (the slow path of `acceleration`).

        Raises:
            InvalidInputError: not numbers, the wrong shape, or non-finite at a finite state.
        """
        nv = self.model.nv
        try:
            out = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"control must return {nv} torques, got {type(tau).__name__} at t = {t:.9g} s") \
                from None
        if out.shape != self._shape:
            raise InvalidInputError(f"control must return torques of shape ({nv},), got {out.shape} at t = {t:.9g} s")
        if not np.isfinite(out).all() and math.isfinite(float(np.sum(q)) + float(np.sum(v))):
            raise InvalidInputError(f"control returned non-finite torques {out.tolist()} at t = {t:.9g} s")
        return out

    def normal_forces(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Normal force [N] of each active contact with a normal axis (nan for the others)."""
        self.acceleration(t, q, v)
        return self.last_normal_forces()

    def last_normal_forces(self) -> np.ndarray:
        """The normal forces of the last `acceleration` evaluation (no new dynamics call)."""
        return self.contact_forces.dot(self._normals)

    def stage_normal_forces(self) -> np.ndarray:
        """The normal forces (S + 1, contacts) at the stages of the last `step` (row 0 unset)."""
        return self.stage_forces.dot(self._normals)

    def project(self, q: np.ndarray, v: np.ndarray, guard: Guard | None = None) -> tuple[np.ndarray, np.ndarray]:
        r"""Put (q, v) back on the contact constraints (and on ``guard``'s surface, if given).

        Positions: minimum-norm Newton steps on the stacked residual :math:`[h(q); r(q)]` with
        the rows :math:`[dh; J]` (without contacts, `Guard.project`'s steps), until
        :math:`|h| \le` PROJECT_TOL and :math:`|r| \le` CONTACT_TOL (or no step improves them);
        velocities: the mass-orthogonal projection onto :math:`J v = 0` (a plastic impulse,
        ``pin.impulseDynamics``) where :math:`|J v| >` CONTACT_TOL max(1, |v|). The velocity
        is not projected onto the guard. Returns q and v themselves (the same objects) where
        nothing moved them.

        Raises:
            GuardError: the guard's surface is not reached to SURFACE_TOL (a vanishing gradient, or a
                guard the contacts hold).
        """
        if not self.contacts and guard is None:
            return q, v
        model, data = self.model, self.data
        h, r = 0.0, _EMPTY
        for _ in range(8):
            if self.contacts:
                J = self.contact_jacobian(q)  # its kinematics also place the frames for the residual
                if len(self.contacts) == 1:
                    r = self.contacts[0].residual(data, self.anchors[0])
                else:
                    r = np.concatenate([c.residual(data, a) for c, a in zip(self.contacts, self.anchors,
                                                                            strict=True)])
            if guard is not None:
                h = guard.value(q)
            if (not len(r) or float(np.abs(r).max()) <= CONTACT_TOL) and abs(h) <= PROJECT_TOL:
                break
            if guard is None:
                q = pin.integrate(model, q, -_min_norm(J, r))
            elif not self.contacts:
                dh = guard.checked_gradient(q)
                q = pin.integrate(model, q, -h * dh / float(dh @ dh))
            else:
                rows = np.vstack([guard.checked_gradient(q)[None, :], J])
                q = pin.integrate(model, q, -_min_norm(rows, np.concatenate([[h], r])))
        else:
            worst = max(abs(h), float(np.abs(r).max()) if len(r) else 0.0)
            if guard is not None and worst > SURFACE_TOL:
                raise GuardError(f"could not put the state on guard {guard.name!r}"
                                 + (f" and the contacts {[c.frame for c in self.contacts]}" if self.contacts else "")
                                 + f": residual {worst:.2e} (a guard the contacts hold cannot be struck)")
        w = np.concatenate([c.velocity() if c in self._moving else np.zeros(c.dim)  # type: ignore[attr-defined]
                            for c in self.contacts]) if self._moving else 0.0
        if not self.contacts or float(np.abs(J.dot(v) - w).max()) <= CONTACT_TOL * max(1.0, float(np.abs(v).max())):
            return q, v
        self._at = None  # impulseDynamics overwrites the Jacobians' kinematics
        if self._moving:  # J v = the surfaces' velocity: project v - v_s with J v_s = w (moving_contacts.py)
            v_s = _min_norm(J, w)  # type: ignore[arg-type]
            return q, v_s + np.array(pin.impulseDynamics(model, data, q, v - v_s, J, 0.0, 0.0))
        return q, np.array(pin.impulseDynamics(model, data, q, v, J, 0.0, 0.0))

    # ------------------------------------------------------------ stepping
    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, a: np.ndarray, h: float, rtol: float, atol: float
    ) -> tuple[Step, float]:
        """One step of the flow's pair of size h from (t, q, v) with a = a(t, q, v).

        Returns:
            The step and its error norm (accept when <= 1).
        """
        pair, model, nv = self.pair, self.model, len(v)
        c, n = self._nodes, len(self._nodes)
        K = np.empty((n, 2 * nv))  # rows: stage derivatives [d delta/dt, dv/dt]
        K[0, :nv], K[0, nv:] = v, a
        hA = h * pair.A
        contacts, F = bool(self.contacts), self.stage_forces
        fast = self._passive_single_contact()
        if fast is not None and self._flat:  # the walkers' stance phase: see `_Pair.second_order`
            P0, P1, P2 = pair.second_order
            coef = P0 + h * P1 + (h * h) * P2
            acc = np.zeros((n + 2, nv))  # rows: q0, v0, the stage accelerations
            acc[0], acc[1], acc[2] = q, v, a
            data = self.data
            for i in range(1, n):
                y = coef[i].dot(acc)  # (2, nv): the stage's q and v in one product
                qi, vi = y[0], y[1]
                acc[i + 2] = fast(qi, vi)
                F[i] = data.lambda_c
            self.aba_calls += n - 1
            self._at, self.contact_forces = qi, data.lambda_c
            q1, v1 = qi, vi
            delta1 = q1 - q
            K[:, nv:] = acc[2:]
            K[:, :nv] = hA.dot(acc[2:]) + v  # the stage velocities
        elif self._flat:  # (q, v) as one vector: a stage is one product, one sum and one dynamics call
            y0 = np.concatenate((q, v))
            for i in range(1, n):
                yi = y0 + hA[i, :i].dot(K[:i])
                qi, vi = yi[:nv], yi[nv:]
                K[i, nv:] = self.acceleration(t + c[i] * h, qi, vi, copy=False)
                K[i, :nv] = vi
                if contacts:
                    F[i] = self.contact_forces
            q1, v1 = qi, vi
            delta1 = q1 - q
        else:
            for i in range(1, n):
                incr = hA[i, :i].dot(K[:i])
                dd, vi = incr[:nv], v + incr[nv:]
                qi = pin.integrate(model, q, dd)
                K[i, nv:] = self.acceleration(t + c[i] * h, qi, vi, copy=False)
                K[i, :nv] = pin.dDifference(model, q, qi, pin.ARG1).dot(vi)
                if contacts:
                    F[i] = self.contact_forces
            delta1, q1, v1 = dd, qi, vi
        scale = np.empty(2 * nv)
        scale[:nv] = atol + rtol * np.abs(delta1)
        scale[nv:] = atol + rtol * np.maximum(np.abs(v), np.abs(v1))
        a1 = K[n - 1, nv:].copy()
        if pair.name == "RK45":
            e = (h * _E_ARR).dot(K) / scale
            return Step(t, t + h, q, v, a, q1, v1, a1, K), math.sqrt(e.dot(e) / (2 * nv))
        e5, e3 = _E5.dot(K) / scale, _E3.dot(K) / scale
        n5, n3 = e5.dot(e5), e3.dot(e3)
        err = 0.0 if n5 == 0.0 and n3 == 0.0 else abs(h) * n5 / math.sqrt((n5 + 0.01 * n3) * 2 * nv)
        dense = _hermite(h, v, a, delta1, K[n - 1, :nv], v1, a1)
        return Step(t, t + h, q, v, a, q1, v1, a1, dense, 8), err
