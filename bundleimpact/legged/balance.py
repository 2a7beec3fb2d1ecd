r"""A whole-body balance controller: one quadratic program a call, over accelerations and contact forces.

At each call ``BalanceQP(robot, feet)(t, q, v, contacts)`` (the 4-argument control protocol) solves,
over the joint accelerations :math:`a` (nv,) and the forces :math:`f` (3 per active foot, world axes),

.. math::
    \min_{a, f}\; \sum_k w_k \lVert A_k a + \dot A_k v - \ddot x_k^{des} \rVert^2 + w_f \lVert f \rVert^2
    \quad\text{s.t.}\quad
    \begin{cases}
    M_{u} a + b_{u} = J_{u}^T f & \text{(the root's rows: no torque on the free-flyer)}\\
    J_c a + \gamma_c = 0 & \text{(held contacts do not move)}\\
    f_n \ge f_{min},\; |f_x|, |f_y| \le \mu (1 - m)\, f_n & \text{(inside the friction pyramid, margin } m)\\
    |M_a a + b_a - J_a^T f| \le \tau_{max} & \text{(URDF torque limits)}
    \end{cases}

and returns :math:`\tau_a = M_a a + b_a - J_a^T f` (zero on the root). The tasks k are the centre of
mass (PD towards a reference), the base orientation (PD towards level), the swing feet (PD on a
reference trajectory, when one is given) and the posture (PD towards ``q_ref``, weak); in flight (no
contact held) only the last two (the CoM falls, and the base's attitude follows the angular momentum).
The rows u / a are the root's and the actuated ones, :math:`\gamma_c` the contacts' drift (their
classical acceleration at a = 0), all from pinocchio (``computeAllTerms``, ``centerOfMass``, frame
Jacobians). The pyramid's half-width :math:`\mu (1 - m)` with the default m = 0.3 puts even its corners
(:math:`\sqrt 2\,\mu (1 - m) < \mu`) inside the round cone the simulator checks.

**Two point feet** make no moment about the line through them: with ``line_balance`` the CoM's PD
across that line is replaced by the LQR of :math:`\ddot x = u,\; I \ddot\theta = m g x - m h u` (x
the CoM across the line, :math:`\theta` the base's turn about it; gravity's moment is the only one
about the line and the centroidal angular momentum takes up the rest), which balances the CoM by
turning the body, as a reaction wheel does.

**Planned forces are the simulator's.** The two equalities are the constrained dynamics the
simulator integrates (pinocchio's ``forwardDynamics(tau, J, gamma)`` on the held contacts, no
stabilisation term): for a full-rank :math:`J_c` its forces are unique given :math:`\tau`, so they are
the QP's :math:`f` (to the solver's rounding) and the friction cone is kept with the margin.

**Unloading.** A foot still held but about to swing gets an upper bound :math:`f_n \le u` instead of
:math:`f_{min}` (``unload={foot: u}``); below `BALANCE_UNLOAD_TOL` (and for u < 0) its force is fixed to
:math:`(0, 0, u)`: the tangential force is gone before the normal force crosses zero, so the foot lifts
off inside its cone.

The QP is solved by quadprog's dense Goldfarb-Idnani method (``pip install 'bundleimpact[legged]'``).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import DEFAULT_FRICTION, Contact
from bundleimpact.legged.control import _per_joint, actuated_dofs
from bundleimpact.robot import Robot
from bundleimpact.tolerances import BALANCE_QP_REG, BALANCE_UNLOAD_TOL

__all__ = ["BalanceQP", "Target"]

Target = tuple[np.ndarray, np.ndarray, np.ndarray]
"""A task-space reference: position [m], velocity [m/s], acceleration [m/s^2], each (3,) in world axes."""


def _quadprog() -> Any:
    try:
        return importlib.import_module("quadprog")
    except ImportError:
        raise InvalidInputError("BalanceQP needs the QP solver quadprog: pip install 'bundleimpact[legged]'") from None


class BalanceQP:
    r"""Whole-body balance QP on point feet: stance forces in the friction cone, torques within limits.

    The ground is horizontal (the feet's normal is the world's z axis, the simulator's ``FrameGuard`` feet
    of `run_scenario`).

    Args:
        robot: A legged robot with a free-flyer root.
        feet: Its foot frames (point contacts).
        q_ref: The posture (nq,) the posture task holds (the robot's reference pose by default); the CoM
            reference ``com_ref`` is above the centroid of its feet, at the height of its CoM over its lowest
            foot (the ground, z = 0).
        friction: Coulomb coefficient mu of the feet (the simulator's, `Contact`'s default 1).
        margin: Fraction of the cone kept free, in [0, 1): the pyramid's half-width is mu (1 - margin).
        min_force: Smallest normal force [N] of a foot in stance (>= 0).
        kp_com, kd_com: CoM PD gains [1/s^2], [1/s].
        kp_base, kd_base: Base orientation PD gains [1/s^2], [1/s].
        kp_foot, kd_foot: Swing-foot PD gains [1/s^2], [1/s].
        kp_posture, kd_posture: Posture PD gains [1/s^2], [1/s].
        weights: Task weights {"com", "base", "foot", "posture", "force"} (> 0), merged over the defaults.
        torque_limit: |tau| bound [N m] per actuated dof (a number, an array, {joint: value}; ``math.inf`` for
            none); None: the URDF's ``effort`` limits.
        line_balance: For a robot on two point feet (``feet`` of length 2: a line of support, about which they
            make no moment): replace the CoM's PD across the line by the LQR of the module's linear model
            (needs gravity).
        kind: "point" feet (3 force rows each) or "flat" soles (6 rows: the force and the torque at the sole
            frame, world axes), whose centre of pressure stays in the sole's rectangle.
        sole: For flat feet, the sole's half length and half width [m] about its frame (x, y axes).

    Raises:
        InvalidInputError: no free-flyer, no feet, a negative gain, a margin out of [0, 1), an unknown
            weight name, or quadprog missing (naming ``pip install 'bundleimpact[legged]'``).
        UnknownNameError: an unknown foot frame.
    """

    WEIGHTS = {"com": 100.0, "base": 10.0, "foot": 1000.0, "posture": 0.1, "force": 1e-4}
    """Default task weights."""

    def __init__(self, robot: Robot, feet: Sequence[str], *, q_ref: Any = None, friction: float = DEFAULT_FRICTION,
                 margin: float = 0.3, min_force: float = 0.5, kp_com: float = 100.0, kd_com: float = 20.0,
                 kp_base: float = 100.0, kd_base: float = 20.0, kp_foot: float = 900.0, kd_foot: float = 60.0,
                 kp_posture: float = 25.0, kd_posture: float = 10.0, weights: Mapping[str, float] | None = None,
                 torque_limit: Any = None, line_balance: bool = False, kind: str = "point",
                 sole: Sequence[float] | None = None) -> None:
        self._qp = _quadprog()
        if not isinstance(robot, Robot) or not len(actuated_dofs(robot)) < robot.model.nv:
            raise InvalidInputError(f"BalanceQP needs a legged Robot with a free-flyer root, got {robot!r}")
        if isinstance(feet, str) or not isinstance(feet, Sequence) or not len(feet):
            raise InvalidInputError(f"feet must be a non-empty sequence of foot frame names, got {feet!r}")
        if len(set(feet)) != len(feet):
            raise InvalidInputError(f"feet must be distinct frames, got {list(feet)!r}")
        self.robot, self.feet = robot, tuple(feet)
        self.friction = inputs.real(friction, "friction", low=0.0, low_open=True)
        self.kind = inputs.choice(kind, ("point", "flat"), "contact kind")
        self._dim = 3 if self.kind == "point" else 6
        if self.kind == "flat":
            if sole is None or isinstance(sole, str) or not isinstance(sole, Sequence) or len(sole) != 2:
                raise InvalidInputError(f"flat feet need sole=(half length, half width) [m], got {sole!r}")
            self.sole = (inputs.positive(sole[0], "sole half length"), inputs.positive(sole[1], "sole half width"))
        self._contacts = {f: Contact(robot, f, self.kind, friction=self.friction) for f in self.feet}
        self.margin = inputs.real(margin, "margin", low=0.0, high=1.0, high_open=True)
        self.min_force = inputs.real(min_force, "min_force", low=0.0)
        self.gains = {k: inputs.real(x, k, low=0.0) for k, x in (
            ("kp_com", kp_com), ("kd_com", kd_com), ("kp_base", kp_base), ("kd_base", kd_base),
            ("kp_foot", kp_foot), ("kd_foot", kd_foot), ("kp_posture", kp_posture), ("kd_posture", kd_posture))}
        if weights is not None and not isinstance(weights, Mapping):
            raise InvalidInputError(f"weights must be a mapping {{task: weight}}, got {type(weights).__name__}")
        unknown = sorted(set(weights or {}) - set(self.WEIGHTS))
        if unknown:
            raise InvalidInputError(f"unknown task weight(s) {unknown}; valid: {sorted(self.WEIGHTS)}")
        merged = {**self.WEIGHTS, **(weights or {})}
        self.weights = {k: inputs.positive(x, f"weights[{k!r}]") for k, x in merged.items()}
        model = robot.model
        self.dofs = actuated_dofs(robot)
        if torque_limit is None:
            urdf = np.array(model.effortLimit)[self.dofs]
            self.torque_limit = np.where((urdf > 0) & np.isfinite(urdf), urdf, np.inf)
        else:
            self.torque_limit = _per_joint(torque_limit, robot, self.dofs, "torque_limit", allow_inf=True)
            if (self.torque_limit == 0).any():
                raise InvalidInputError("torque_limit must be > 0 (math.inf for no limit)")
        self.q_ref = robot.check_q(robot.q0 if q_ref is None else q_ref).copy()
        self.q_ref.setflags(write=False)
        self._data = model.createData()
        pin.framesForwardKinematics(model, self._data, self.q_ref)
        feet_at = np.array([self._data.oMf[robot.frame_id(f)].translation for f in self.feet])
        self.com_ref = np.r_[feet_at[:, :2].mean(axis=0), pin.centerOfMass(model, self._data, self.q_ref)[2]
                             - feet_at[:, 2].min()]
        self._feet_ref_centroid = np.r_[feet_at[:, :2].mean(axis=0), 0.0]
        self.com_ref.setflags(write=False)
        self.line_balance = inputs.flag(line_balance, "line_balance")
        self._gravity = float(np.linalg.norm(model.gravity.linear))
        if self.line_balance and len(self.feet) != 2:
            raise InvalidInputError(f"line_balance is for a robot on two point feet, got {len(self.feet)} feet")
        if self.line_balance and not self._gravity:
            raise InvalidInputError("line_balance balances the CoM against gravity's moment: the robot has no "
                                    "gravity (load it with gravity on, or line_balance=False)")
        self._lqr = self._line_gain() if self.line_balance else np.zeros(4)
        self._zero, self._zero3 = np.zeros(model.nv), np.zeros(3)
        self._R_ref = self.q_ref_rotation()
        mu = self.friction * (1.0 - self.margin)
        self._cone = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, mu], [1.0, 0.0, mu], [0.0, -1.0, mu],
                               [0.0, 1.0, mu]]).T  # columns: f_n >= f_min, mu f_n -+ f_x >= 0, mu f_n -+ f_y >= 0
        self.planned: dict[str, np.ndarray] = {}
        """The forces (3,) [N] of the last solve, per held foot."""

    def __repr__(self) -> str:
        return (f"BalanceQP({self.robot.name}, feet={list(self.feet)}, friction={self.friction:g}, "
                f"margin={self.margin:g}, min_force={self.min_force:g})")

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, contacts: Sequence[str] | None = None) -> np.ndarray:
        """The torques (nv,) that hold the CoM at its reference on the held ``contacts`` (the control protocol)."""
        return self.solve(q, v, () if contacts is None else contacts)

    def solve(self, q: np.ndarray, v: np.ndarray, contacts: Sequence[str], *, com: Target | None = None,
              swing: Mapping[str, Target] | None = None, unload: Mapping[str, float] | None = None) -> np.ndarray:
        """The torques (nv,) at (q, v) with ``contacts`` held.

        Args:
            q, v: The state.
            contacts: The held foot frames (the simulator's active contacts; others of ``feet`` are free).
            com: The CoM reference (position, velocity, acceleration); None: ``com_ref`` at rest.
            swing: References of free feet (frame: Target); a free foot without one is left to the posture.
            unload: Upper bounds u [N] on the normal force of held feet that are to lift (u < 0: f = (0, 0, u)).

        Raises:
            InvalidInputError: a held contact that is not one of ``feet``, or an infeasible QP (the message
                names the held feet).
        """
        model, data, g, w = self.robot.model, self._data, self.gains, self.weights
        nv, dofs = model.nv, self.dofs
        held = [self._contact(f) for f in contacts]
        dim = self._dim
        nf = dim * len(held)
        n = nv + nf
        pin.computeAllTerms(model, data, q, v)
        M = np.triu(data.M)
        M += np.triu(M, 1).T  # computeAllTerms fills the upper triangle
        b = data.nle
        pin.centerOfMass(model, data, q, v, self._zero)  # the drift of the CoM and (FK at a = 0) of the frames
        pin.updateFramePlacements(model, data)
        G = np.zeros((n, n))
        c = np.zeros(n)
        Gaa = G[:nv, :nv]
        ca = c[:nv]

        def task(A: np.ndarray, rhs: np.ndarray, weight: float) -> None:  # weight |A a - rhs|^2
            Gaa[...] += weight * A.T.dot(A)
            ca[...] += weight * A.T.dot(rhs)

        if held:  # in flight the CoM falls and the base turns with the momentum: no task on them
            c_pos, c_vel, c_acc = (self.com_ref, self._zero3, self._zero3) if com is None else com
            R = data.oMi[1].rotation
            acc = g["kp_com"] * (c_pos - data.com[0]) + g["kd_com"] * (c_vel - data.vcom[0]) + c_acc
            if self.line_balance and len(held) == 2:
                acc = self._across_the_line(acc, data, held, R, v)
            task(data.Jcom, acc - data.acom[0], w["com"])
            Jb = pin.getJointJacobian(model, data, 1, pin.LOCAL_WORLD_ALIGNED)[3:]
            task(Jb, g["kp_base"] * pin.log3(self._R_ref.dot(R.T)) - g["kd_base"] * R.dot(v[3:6]), w["base"])
        for foot, (p, pv, pa) in (swing or {}).items():
            if foot in contacts:
                continue
            fid = self._contact(foot).frame_id
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            acc = g["kp_foot"] * (p - data.oMf[fid].translation) + g["kd_foot"] * (pv - J.dot(v)) + pa
            task(J, acc - drift, w["foot"])
        Gaa[dofs, dofs] += w["posture"]  # the posture task: A = the actuated rows of the identity
        ca[dofs] += w["posture"] * (g["kp_posture"] * pin.difference(model, q, self.q_ref)[dofs]
                                    - g["kd_posture"] * v[dofs])
        G[np.arange(n), np.arange(n)] += BALANCE_QP_REG
        G[np.arange(nv, n), np.arange(nv, n)] += w["force"]
        Jc = np.vstack([h.jacobian(data) for h in held]) if held else np.zeros((0, nv))
        gamma = np.concatenate([h.drift(data) for h in held]) if held else np.zeros(0)
        fixed = {i: bound for i, h in enumerate(held) if (bound := (unload or {}).get(h.frame)) is not None
                 and bound < BALANCE_UNLOAD_TOL}
        capped = {i: bound for i, h in enumerate(held) if (bound := (unload or {}).get(h.frame)) is not None
                  and i not in fixed}
        u = dofs[0]
        n_eq = u + nf + dim * len(fixed)
        n_in = (5 + 4 * (dim == 6)) * (len(held) - len(fixed)) + len(capped)
        C = np.zeros((n, n_eq + n_in))
        lo = np.zeros(n_eq + n_in)
        C[:nv, :u] = M[:u].T  # root rows: M_u a - J_u^T f = -b_u
        C[nv:, :u] = -Jc[:, :u]
        lo[:u] = -b[:u]
        C[:nv, u : u + nf] = Jc.T  # held contacts: J a = -gamma
        lo[u : u + nf] = -gamma
        col = u + nf
        for i, bound in fixed.items():  # f = (0, 0, bound) (and no torque)
            C[nv + dim * i : nv + dim * (i + 1), col : col + dim] = np.eye(dim)
            lo[col + 2] = bound
            col += dim
        for i in range(len(held)):
            if i in fixed:
                continue
            o = nv + dim * i
            C[o : o + 3, col : col + 5] = self._cone
            lo[col] = 0.0 if i in capped else self.min_force
            col += 5
            if dim == 6:  # the centre of pressure in the sole: |tau_x| <= ly f_n, |tau_y| <= lx f_n (sole axes)
                axes = data.oMf[held[i].frame_id].rotation
                for half, axis in ((self.sole[1], 0), (self.sole[0], 1)):
                    for sign in (1.0, -1.0):
                        C[o + 2, col] = half
                        C[o + 3 : o + 6, col] = -sign * axes[:, axis]
                        col += 1
            if i in capped:  # -f_n >= -bound
                C[o + 2, col] = -1.0
                lo[col] = -capped[i]
                col += 1
        torque = np.hstack([M[dofs], -Jc[:, dofs].T])
        x = self._qp_solve(G, c, C, lo, n_eq, contacts)
        tau_a = torque.dot(x) + b[dofs]
        if (np.abs(tau_a) > self.torque_limit).any():  # the torque limits bind: solve again with them
            lim = np.isfinite(self.torque_limit)
            C = np.hstack([C, -torque[lim].T, torque[lim].T])
            lo = np.r_[lo, b[dofs][lim] - self.torque_limit[lim], -b[dofs][lim] - self.torque_limit[lim]]
            x = self._qp_solve(G, c, C, lo, n_eq, contacts)
            tau_a = torque.dot(x) + b[dofs]
        self.planned = {h.frame: x[nv + dim * i : nv + dim * (i + 1)] for i, h in enumerate(held)}
        tau = np.zeros(nv)
        tau[dofs] = tau_a
        return tau

    def _qp_solve(self, G: np.ndarray, c: np.ndarray, C: np.ndarray, lo: np.ndarray, n_eq: int,
                  contacts: Sequence[str]) -> np.ndarray:
        """quadprog's minimiser of x^T G x / 2 - c^T x with C^T x = lo on the first n_eq columns, >= on the rest."""
        try:
            return self._qp.solve_qp(G, c, C, lo, n_eq)[0]
        except ValueError as err:
            raise InvalidInputError(f"BalanceQP: no torques keep {sorted(contacts)} in their friction cones within "
                                    f"the torque limits ({err})") from None

    def _line_gain(self) -> np.ndarray:
        r"""The LQR gain K (4,) of :math:`\ddot x = u,\; I \ddot\theta = m g x - m h u` at ``q_ref`` (Q = diag(100,
        1, 10, 1), R = 1): x the CoM across the line of the feet [m], :math:`\theta` the base's turn about it
        [rad], h the CoM's height, I the centroidal inertia about the line (``ccrba``), u = -K (x, x', theta,
        theta') the CoM's acceleration across the line. Gravity's moment :math:`m g x` is the only one about
        the line, and the centroidal angular momentum takes up what the CoM's acceleration does not."""
        from scipy.linalg import solve_continuous_are

        model, data = self.robot.model, self._data
        pin.framesForwardKinematics(model, data, self.q_ref)
        feet = np.array([data.oMf[self._contacts[f].frame_id].translation for f in self.feet[:2]])
        line = feet[1] - feet[0]
        line[2] = 0.0
        line /= np.linalg.norm(line)
        pin.ccrba(model, data, self.q_ref, np.zeros(model.nv))
        mass, h = data.mass[0], data.com[0][2] - feet[:, 2].mean()
        inertia = float(line @ data.Ig.inertia @ line)
        A = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [mass * self._gravity / inertia, 0, 0, 0]])
        B = np.array([[0.0], [1.0], [0.0], [-mass * h / inertia]])
        Q, R = np.diag([100.0, 1.0, 10.0, 1.0]), np.eye(1)
        return (np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))).ravel()

    def _across_the_line(self, acc: np.ndarray, data: pin.Data, held: list[Contact], R: np.ndarray,
                         v: np.ndarray) -> np.ndarray:
        """``acc`` (the CoM's PD) with its component across the held feet's line replaced by the LQR law."""
        p = np.array([data.oMf[h.frame_id].translation for h in held])
        line = p[1] - p[0]
        line[2] = 0.0
        line /= np.linalg.norm(line)
        across = np.cross(line, [0.0, 0.0, 1.0])  # x > 0 along it: gravity turns the robot about +line
        x = float(across @ (data.com[0] - p.mean(axis=0)))
        dx = float(across @ data.vcom[0])
        theta = -float(line @ pin.log3(self._R_ref @ R.T))
        omega = float(line @ (R @ v[3:6]))
        x_ref = float(across @ (self.com_ref - self._feet_ref_centroid))
        u = -float(self._lqr @ [x - x_ref, dx, theta, omega])
        return acc - (across @ acc) * across + u * across

    def q_ref_rotation(self) -> np.ndarray:
        """The base orientation (3, 3) of ``q_ref`` in the world: the base task's reference."""
        return pin.Quaternion(self.q_ref[6], self.q_ref[3], self.q_ref[4], self.q_ref[5]).toRotationMatrix()

    def _contact(self, frame: str) -> Contact:
        try:
            return self._contacts[frame]
        except KeyError:
            raise InvalidInputError(f"contact {frame!r} is not one of the controller's feet {list(self.feet)}") \
                from None
