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
with point contacts alone one ``pin.constraintDynamics`` call (their KKT system
solved exactly); with others one ``pin.computeAllTerms`` pass (its forward pass at zero joint
acceleration also gives the contacts' drift) and ``pin.forwardDynamics`` with the
active contacts' Jacobian and drift (stacked in preallocated arrays). On a vector
space (nq = nv) without a control and with one contact (the walkers' stance) a
stage is one product in second-order form and those pinocchio calls made inline
(a pinned stance whose M may be singular, `bundleimpact.gait._pinned.PinnedFlow`,
solves the KKT system there instead: `bundleimpact.hybrid._kernels.kkt_solve`);
the contact forces of every stage are kept (`Flow.stage_forces`), so lift-offs are
bracketed without extra dynamics calls, and their event functions (normal forces,
friction-cone margins) are formed for all stages in one pass (`Flow.watch`; a contact on a turning
plane, `bundleimpact.hybrid.moving_contacts`, reads its normal n(t) at each stage's own time). The
error norm and the dense output of a step are one call of
`bundleimpact.hybrid._kernels` (numpy, or compiled by numba: `SimulationOptions.backend`);
each pair names its step control (`bundleimpact.hybrid._events.StepControl`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.integrate import DOP853, RK45
from scipy.linalg.lapack import dposv as _dposv

from bundleimpact.errors import GuardError, InvalidInputError
from bundleimpact.hybrid import _kernels, _sliding
from bundleimpact.hybrid import contacts as stacks
from bundleimpact.hybrid._control import adapt, with_contacts
from bundleimpact.hybrid.contacts import KINDS, Contact, in_xz_plane
from bundleimpact.hybrid.guards import FrameGuard, Guard
from bundleimpact.robot import Robot
from bundleimpact.tolerances import (
    COMPLEMENTARITY_TOL,
    CONTACT_TOL,
    DRIFT_TOL,
    FORCE_ZERO_TOL,
    PROJECT_TOL,
    RANK_TOL,
    SPATIAL_DRIFT_TOL,
    SURFACE_TOL,
)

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

_RIGID = {"point": pin.ContactType.CONTACT_3D, "flat": pin.ContactType.CONTACT_6D,
          "planar": pin.ContactType.CONTACT_3D}
"""Contact kinds pinocchio's constrained dynamics takes in one call: a point's classical acceleration, as `Contact`
holds it; a flat sole's spatial acceleration (the rate of its body twist), the classical one less omega x v in the
linear rows: the same where the sole is at rest, to SPATIAL_DRIFT_TOL, which `Flow.acceleration` checks on the
call's own frame velocities (off it, where the balance QP plans with `Contact.drift`, the classical solve); a
"planar" contact (x and z of three) as a point on a robot that moves in the x-z plane alone (`in_xz_plane`: its
y row is zero), with `_PLANAR_SOLVE`."""

_PLANAR_SOLVE = (1e-10, 3)
"""(mu, iterations) of pinocchio's proximal solve where a planar contact is held as a 3D point: its y row is zero
on a robot in the x-z plane, so the exact KKT system (mu = 0) is singular; three proximal iterations of
mu = 1e-10 give the x and z rows to rounding (2.6e-14 relative on 500 random compass gait states,
tests/test_flow.py), the y multiplier (at most 1e-3 N there, times a zero row) is not reported."""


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
        gains: The proportional-integral gains of its step control (`bundleimpact.hybrid._events.StepControl`),
            or None for the plain rule (`bundleimpact.hybrid._events.next_step`).
    """

    name: str
    c: np.ndarray
    A: np.ndarray
    exponent: float
    gains: tuple[float, float] | None = None  # the step controller's (`bundleimpact.hybrid._events.StepControl`)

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
    return _Pair("DOP853", np.append(DOP853.C, 1.0), A, 1.0 / (DOP853.error_estimator_order + 1), (0.6, 0.2))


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
        powers = [theta]  # theta, theta^2, ... by successive products (as np.cumprod forms them)
        for _ in range(3 if self.order == 5 else 6):
            powers.append(powers[-1] * theta)
        if self.order == 5:
            incr = (h * _DENSE.dot(np.array(powers))).dot(self.K)
        else:
            incr = np.array(powers).dot(self.K)
        nv = len(self.v0)
        return pin.integrate(model, self.q0, incr[:nv]), self.v0 + incr[nv:]

    def truncated(self, t1: float, q1: np.ndarray, v1: np.ndarray, a1: np.ndarray) -> Step:
        r"""This step cut at t1 (t0 < t1 < its end), ending at (q1, v1, a1) (a short step back from its end,
        `bundleimpact.hybrid.simulate`'s extensions), its interpolant restricted to [t0, t1]: the coefficients
        :math:`c_j` of :math:`\theta^j` scaled by :math:`r^j`, :math:`r = (t_1 - t_0) / h` (order 8's form)."""
        h = self.t1 - self.t0
        C = h * _DENSE.T.dot(self.K) if self.order == 5 else self.K  # theta^1.. coefficients, (4 or 7, 2 nv)
        K = np.zeros((7, C.shape[1]))
        K[: len(C)] = C * ((t1 - self.t0) / h) ** np.arange(1, len(C) + 1)[:, None]
        return Step(self.t0, t1, self.q0, self.v0, self.a0, q1, v1, a1, K, 8)


def _min_norm(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    r"""The minimum-norm solution of :math:`J\,x = r`: :math:`J^T (J J^T)^{-1} r` where J has full row rank
    (the contacts passed `check_rank`; LAPACK's Cholesky solve ``dposv``, a microsecond where ``np.linalg.solve``
    takes five), else least squares (a guard row dependent on the contacts' rows)."""
    _, x, info = _dposv(J.dot(J.T), r)
    if info == 0 and math.isfinite(x.dot(x)):
        return J.T.dot(x)
    return np.linalg.lstsq(J, r, rcond=None)[0]


def drift_tol(atol: float) -> float:
    r"""The contact drift (residual [m], [rad]; relative velocity) a run's steps leave alone at absolute tolerance
    ``atol``: :math:`\max(\text{CONTACT_TOL}, \text{DRIFT_TOL} \cdot \text{atol})`.

    The steps keep the contacts' accelerations exactly (index one), so positions and velocities drift off the
    constraints only by the integration error the tolerance allows; projecting every step at a loose tolerance
    (a projection and a fresh dynamics call, more than a step's own cost) buys no accuracy the tolerance asked
    for. At the default and gait tolerances (1e-10, 1e-11) this is CONTACT_TOL itself."""
    return max(CONTACT_TOL, DRIFT_TOL * atol)


def check_rank(robot: Robot, contacts: list[Contact], q: np.ndarray, *, active: bool = True) -> None:
    """Refuse a redundant contact set (its stacked Jacobian not of full row rank) with a clear error.

    A set is redundant by structure, so each set of a robot found of full rank is recorded and not decomposed
    again (`contacts.full_rank`). A set of full rank except at q (a limb stretched straight there) is structurally
    sound: it passes where it is not ``active`` at q (a strike's contacts, made wherever the strike happens), and
    is recorded then; active at q (contacts held from q on, whose forces would not be unique there) it is refused
    and not recorded, so it is refused again at q.
    The structure is decided at configurations near q (`contacts.generic_rows`).

    Raises:
        InvalidInputError: rank below the number of pinned rows, with the cause named
            (`contacts.redundancy_hint`: a kind of more rows than the foot's joints move, a "point" contact on
            a planar robot, several points of one rigid foot; or, active at q, a singular configuration).
    """
    if stacks.known_full_rank(robot, contacts):
        return
    data = robot.model.createData()
    J = stacks.stacked_at(robot, contacts, q, data)
    if stacks.full_rank(robot, contacts, J):
        return
    generic, hint = stacks.redundancy_cause(robot, contacts, q, J, data)
    if generic is not None and not active:
        stacks.full_rank(robot, contacts, generic)  # recorded: of full rank by structure
        return
    rank = int(np.linalg.matrix_rank(J, tol=RANK_TOL * max(1.0, float(np.abs(J).max()))))
    raise InvalidInputError(
        f"the contacts {[c.frame for c in contacts]} pin {J.shape[0]} rows of rank {rank}: redundant; {hint}")


class Flow:
    """The vector field (q, v) -> (v, a) of a robot with optional torques and contacts.

    Args:
        robot: The robot.
        control: Torques tau(t, q, v) or tau(t, q, v, contacts) (nv,) in [N m] / [N] (`bundleimpact.hybrid._control`),
            or None for none.
        method: The Runge-Kutta pair, one of `METHODS`.
        backend: The arithmetic around the dynamics calls, one of `bundleimpact.hybrid._kernels.BACKENDS`
            ("python": numpy, the reference and the default; "numba": compiled; "auto": numba where installed).

    Attributes:
        aba_calls: Number of dynamics evaluations so far (ABA or constrained).
        stage_forces: After `step`, the contact forces (S + 1, rows) at its stages (row 0 unset),
            with contacts; ``stage_nodes`` are their times as fractions of the step.
    """

    _one_call = True
    """Whether plain contacts go to pinocchio's constrained dynamics in one call (a subclass with dynamics of its
    own, gait._pinned.PinnedFlow, whose mass matrix may be singular, does not)."""

    def __init__(self, robot: Robot, control: Control | None = None, method: str = "RK45",
                 backend: str = "python") -> None:
        self.robot, self.model = robot, robot.model
        self.data = robot.model.createData()
        self.contact_frames: tuple[str, ...] = ()  # the active contacts' frames, for a 4-argument control
        self.control = None if control is None else adapt(control, lambda: self.contact_frames)
        self._control_of = None if control is None else with_contacts(control)  # a control of the contacts, or None
        self.pair = _PAIRS[method]
        self.backend = _kernels.resolve_backend(backend)
        self._rk45_error, self._dop853_finish = _kernels.kernels(self.backend)
        self._watch_kernel = _kernels.watch_kernel(self.backend)
        self.contacts: list[Contact] = []
        self.anchors: list[pin.SE3] = []
        self.aba_calls = 0
        self._zero = np.zeros(robot.model.nv)
        self._ones = np.ones(robot.model.nv)  # tau.dot(ones): the finiteness test of the torques (a sum, cheaper)
        self._shape = (robot.model.nv,)
        self._flat = robot.model.nq == robot.model.nv
        self._at: np.ndarray | None = None  # the q at which ``data`` holds kinematics and Jacobians (identity)
        self._terms: np.ndarray | None = None  # ... and computeAllTerms' M, where ``_at`` is it too (the KKT path)
        self._normals = np.zeros((0, 0))
        self._single: tuple[int, slice] | None = None
        self._sliding = False  # a Coulomb-sliding contact is active (bundleimpact.hybrid._sliding)
        self._nodes = tuple(float(x) for x in self.pair.c)
        self.stage_nodes = self.pair.c
        self.stage_forces = np.zeros((len(self.pair.c), 0))
        self._fast = False  # `_passive_single_contact`, decided when the contacts are set
        self._kkt: Callable | None = None  # the fast path's solve: None is pin.forwardDynamics (`_kernels.kkt_solve`)
        self._watch_plan: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._frames: list[tuple[int, slice, slice]] | None = None
        self._layouts: dict[tuple[Contact, ...], tuple] = {}  # `_layout` of each contact set seen
        self._J, self._gamma = np.zeros((0, robot.model.nv)), np.zeros(0)
        self._blocks: list[slice] = []
        self.time = 0.0  # moving contacts (hybrid/moving_contacts.py): the time their surfaces are read at
        self._moving: list[Contact] = []
        self._torques: tuple[float, np.ndarray, np.ndarray] | None = None  # the last control call: (t, q, tau)
        self._timed = False  # `steady_control` found the control depending on t (or cannot tell)
        self._pinned: list[tuple] = []  # plain contacts' rows and anchors, for `_rows`
        # --- turning planes (hybrid/moving_contacts.py): contacts whose normal turns, read at each time ---
        self._turning: list[tuple[int, slice, Contact]] = []  # (index, its force rows' block, the contact): their
        # `_normals` columns are nan (no fixed normal), `watch` fills their event functions at each row's time
        self._forces_at = 0.0  # the time of the last contact forces (`acceleration`)
        self._stage_span = (0.0, 0.0)  # (t, h) of the last `step`: its stages' times, for `stage_watch`
        self._Jp, self._rp = np.zeros((0, robot.model.nv)), np.zeros(0)
        self._rigid: tuple | None = None  # the active set's pinocchio constraint models and datas (`_layout`)
        self._rigid_data = robot.model.createData()  # constraintDynamics' own (its factorisation is per set)
        self._rigid_at: np.ndarray | None = None  # the q of its last call: its kinematics and Jacobians (`placed`)
        self._rigid_rows: np.ndarray | None = None  # the rows of its multipliers the contacts have (planar: x, z)
        self._exact = pin.ProximalSettings(1e-12, 0.0, 1)  # no proximal term: one exact solve of the KKT system
        self._prox = self._exact  # the active set's: `_PLANAR_SOLVE` with a planar contact

    # ------------------------------------------------------------ contacts
    def set_contacts(self, contacts: Sequence[Contact], q: np.ndarray) -> None:
        """Make ``contacts`` the active set: contacts already active keep their anchors, new ones are
        anchored where their frames are at q."""
        old = {c.frame: a for c, a in zip(self.contacts, self.anchors, strict=True)}
        key = tuple(contacts)
        if contacts and key not in self._layouts:  # a set laid out here passed the rank check already
            check_rank(self.robot, list(contacts), q)
        self.contacts = list(contacts)
        self._sliding = any(getattr(c, "slides", False) for c in self.contacts)  # hybrid._sliding
        self.contact_frames = tuple(c.frame for c in self.contacts)
        self._at = self._terms = None
        pin.framesForwardKinematics(self.model, self.data, q)
        self._moving = [c for c in self.contacts if getattr(c, "moving", False)]  # moving contacts: at the
        # flow's time, anchored in their surfaces' frames (hybrid/moving_contacts.py)
        self.anchors = [old[c.frame].copy() if c.frame in old else c.anchor(self.data, t=self.time)  # type: ignore[attr-defined]
                        if c in self._moving else self.data.oMf[c.frame_id].copy() for c in self.contacts]
        layout = self._layouts.get(key)
        if layout is None:
            if len(self._layouts) >= 32:
                self._layouts.clear()
            layout = self._layouts[key] = self._layout()
        (self._normals, self.stage_forces, self._single, self._fast, self._watch_plan, self._J, self._gamma,
         self._blocks, self._frames, self._rigid, self._soles, self._rigid_rows, self._prox, _) = layout
        self._rigid_at = None
        if self._rigid is not None:
            pin.initConstraintDynamics(self.model, self._rigid_data, *self._rigid)
        self._turning = [(j, b, c) for j, (c, b) in enumerate(zip(self.contacts, self._blocks, strict=True))
                         if getattr(c, "turning", False)]  # turning planes (hybrid/moving_contacts.py)
        if self._frames is not None:  # `_rows`: what each plain contact's residual reads of its anchor
            self._pinned = [(fid, take, rows, c.kind == "flat", c._take, a.translation, a.rotation)
                            for (fid, take, rows), c, a in zip(self._frames, self.contacts, self.anchors, strict=True)]
            self._Jp, self._rp = layout[-1]

    def _layout(self) -> tuple:
        """What the active set fixes (kept per set: a walker's stance alternates between two): the normal-force
        matrix, the stage forces, the single frame's rows of the fast path, the event functions' plan, the
        stacked Jacobian and drift, each contact's rows, ..., and `_rows`' arrays."""
        rows = sum(c.dim for c in self.contacts)
        normals = np.full((rows, len(self.contacts)), math.nan)  # force rows -> normal forces
        i = 0
        for j, c in enumerate(self.contacts):
            row = getattr(c, "normal_row", None)  # a subclass (gait._pinned.JointLock) may have none
            if row is not None:
                normals[:, j] = 0.0
                normals[i : i + c.dim, j] = row
            i += c.dim
        self._normals = normals
        self._single = None  # one contact: (frame id, its rows of the 6D frame motion) for the fast path
        if len(self.contacts) == 1 and type(self.contacts[0]) is Contact:  # a frame's rows: the inlined calls
            r = self.contacts[0].rows
            step = r[1] - r[0] if len(r) > 1 else 1
            if tuple(range(r[0], r[-1] + 1, step)) == r:
                self._single = (self.contacts[0].frame_id, slice(r[0], r[-1] + 1, step))
        rows_of = [c.dim for c in self.contacts]
        blocks = [slice(sum(rows_of[:k]), sum(rows_of[: k + 1])) for k in range(len(rows_of))]
        plain = all(type(c) is Contact for c in self.contacts)  # a subclass (JointLock) keeps its own rows
        # rows of the 6D frame motion each contact takes: None for all six (no slicing; nv = 1 always slices)
        frames = [(c.frame_id, None if c.dim == 6 and self.model.nv > 1 else c._take, b)
                  for c, b in zip(self.contacts, blocks, strict=True)] if plain else None
        rigid = None  # plain point, flat and planar contacts: pinocchio's constrained dynamics in one call
        soles: tuple = ()  # the flat ones' frame velocities (views of their constraint datas'), for `_classical`
        rigid_rows, prox = None, self._exact
        planar = any(c.kind == "planar" for c in self.contacts)
        if plain and self.contacts and self._one_call and all(c.kind in _RIGID for c in self.contacts) \
                and (not planar or in_xz_plane(self.model)):
            models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
            for c in self.contacts:
                frame = self.model.frames[c.frame_id]
                models.append(pin.RigidConstraintModel(_RIGID[c.kind], self.model, frame.parentJoint,
                                                       frame.placement, pin.LOCAL_WORLD_ALIGNED))
                datas.append(models[-1].createData())
            rigid = (models, datas)
            soles = tuple(d.contact1_velocity.np for c, d in zip(self.contacts, datas, strict=True) if c.kind == "flat")
            if planar:  # each contact's rows of pinocchio's multipliers: a planar one's x and z of its three
                starts = np.cumsum([0] + [m.residualSize() for m in models])  # pinocchio's own row counts
                rigid_rows = np.concatenate([starts[k] + np.array(KINDS["planar"] if c.kind == "planar" else
                                                                  range(models[k].residualSize()))
                                             for k, c in enumerate(self.contacts)])
                prox = pin.ProximalSettings(1e-15, *_PLANAR_SOLVE)
        return (normals, np.zeros((len(self.pair.c), rows)), self._single, self._passive_single_contact(),
                self._plan_watch(), np.zeros((rows, self.model.nv)), np.zeros(rows), blocks, frames, rigid, soles,
                rigid_rows, prox, (np.zeros((rows, self.model.nv)), np.zeros(rows)))  # the last: `_rows`' (J, r)

    def _watch_turning(self, out: np.ndarray, forces: np.ndarray, times: np.ndarray) -> None:
        r"""Turning planes (hybrid/moving_contacts.py): each turning contact's normal force :math:`n(t_i)\cdot f`
        and cone margin in ``out`` (m, 2 contacts), row i at its own time :math:`t_i` (the tangent plane turns)."""
        n = len(self.contacts)
        for j, block, c in self._turning:
            rows = np.array([c.normal_row_at(t) for t in times])  # type: ignore[attr-defined]  # (m, dim): n(t_i)
            f = forces[:, block]
            out[:, j] = fn = np.einsum("ij,ij->i", rows, f)
            if c.friction is None:
                out[:, n + j] = math.nan  # no cone
                continue
            force = c._force_rows  # the cone as `MovingContact.cone_margin_at`, every row at once
            tangent = f[:, force] - fn[:, None] * rows[:, force]
            out[:, n + j] = c.friction * fn - np.sqrt(np.einsum("ij,ij->i", tangent, tangent))  # `watch` shifts

    def set_time(self, t: float) -> None:
        """The time [s] at which contacts on moving surfaces read them (`bundleimpact.hybrid.moving_contacts`)."""
        self.time = t  # the flow's own clock: the contacts keep none (hybrid/moving_contacts.py)

    def placed(self, q: np.ndarray) -> pin.Data | None:
        """``data`` where its joint placements are those at q (the last dynamics evaluation or projection was at
        this very array), or constraintDynamics' own data where its last call was, else None: a caller's kinematics (and
        joint Jacobians) at q without a pass of its own."""
        if self._at is q:
            return self.data
        return self._rigid_data if self._rigid_at is q else None  # constraintDynamics' pass fills both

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

        With point and flat contacts alone, and planar ones on a robot in the x-z plane: ``constraintDynamics`` (one
        call, in a data of its own; flat soles where it held their classical acceleration, `_classical`); with
        others, or a sole moving: ``computeAllTerms``
        (whose forward pass at zero joint acceleration also gives the drift) and ``forwardDynamics(tau, J, gamma)``
        for the KKT system.
        """
        self.aba_calls += 1
        if self._moving:  # moving contacts read their surfaces at t (hybrid/moving_contacts.py)
            self.time = self._forces_at = t
        if self.control is None:
            tau = self._zero
        else:
            tau = self.control(t, q, v)
            if not (isinstance(tau, np.ndarray) and tau.shape == self._shape and math.isfinite(tau.dot(self._ones))):
                tau = self._checked_control(tau, t, q, v)
            self._torques = (t, q, tau)  # for `steady_control`
        if not self.contacts:
            a = pin.aba(self.model, self.data, q, v, tau)
            self._at = None
            return a.copy() if copy else a
        model, data = self.model, self.data
        if self._rigid is not None:  # point, flat and planar contacts: one call, the KKT system solved exactly (no
            # proximal term; a planar contact's zero y row: `_PLANAR_SOLVE`)
            a = pin.constraintDynamics(model, self._rigid_data, q, v, tau, *self._rigid, self._prox)
            self._rigid_at = q
            if not self._soles or self._classical():
                self._at = None  # its pass is in its own data (`placed` reads it; `_rows` makes its own)
                lam = self._rigid_data.lambda_c
                self.contact_forces = lam if self._rigid_rows is None else lam[self._rigid_rows]
                return a.copy() if copy else a
        pin.computeAllTerms(model, data, q, v)
        self._at = q
        if self._sliding:  # --- sliding contacts: the non-symmetric system of bundleimpact.hybrid._sliding ---
            a, self.contact_forces, _ = _sliding.acceleration(model, data, self.contacts, tau, v)
            return a
        if self._moving:  # contacts on moving surfaces: their rows and drift at t (hybrid/moving_contacts.py)
            J, gamma = stacks.rows(self.contacts, data, t)
        elif self._single is not None:  # Contact.drift and Contact.jacobian, inlined (tests/test_flow.py)
            fid, take = self._single
            gamma = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector[take]
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)[take]  # (6,): nv 1
        elif len(self.contacts) == 1:
            gamma = self.contacts[0].drift(data)
            J = self.contacts[0].jacobian(data)
        elif self._frames is not None:  # frames' rows, stacked in place (Contact.jacobian and drift, inlined)
            J, gamma, lwa = self._J, self._gamma, pin.LOCAL_WORLD_ALIGNED
            jacobian, drift = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
            for fid, take, rows in self._frames:
                if take is None:  # a flat contact: all six rows (a copy saved)
                    J[rows] = jacobian(model, data, fid, lwa)
                    gamma[rows] = drift(model, data, fid, lwa).vector
                else:
                    J[rows] = jacobian(model, data, fid, lwa).reshape(6, -1)[take]
                    gamma[rows] = drift(model, data, fid, lwa).vector[take]
        else:
            J, gamma = self._J, self._gamma
            for c, rows in zip(self.contacts, self._blocks, strict=True):
                J[rows] = c.jacobian(data)
                gamma[rows] = c.drift(data)
        a = pin.forwardDynamics(model, data, tau, J, gamma, 0.0)
        self.contact_forces = data.lambda_c  # the last evaluation's: read before the next one
        return a.copy() if copy else a

    def _classical(self) -> bool:
        r"""Whether the last `constraintDynamics` call held every flat sole's classical acceleration to rounding:
        its 6D constraint holds the spatial one, :math:`\dot J v` less :math:`\omega \times v` in the linear rows,
        and :math:`|\omega \times v| \le |\omega|\,|v| \le \tfrac12 |(v, \omega)|^2` of the sole's frame
        velocity (the call's own, read in place in its constraint data) is at most SPATIAL_DRIFT_TOL [m/s^2]
        here: a sole at rest to rounding, as a stance keeps it."""
        for x in self._soles:
            if x.dot(x) > 2.0 * SPATIAL_DRIFT_TOL:
                return False
        return True

    def _passive_single_contact(self) -> bool:
        """Whether `step` may take the walkers' stance path: no control, one `Contact` of a frame's rows, and
        `acceleration` not overridden (a subclass with its own dynamics, gait._pinned.PinnedFlow, keeps them).
        Its stages make `acceleration`'s pinocchio calls inline (the caller counts them)."""
        return self.control is None and self._single is not None and type(self).acceleration is Flow.acceleration

    def steady_control(self, t_mid: float, t: float, q: np.ndarray, v: np.ndarray) -> bool:
        """Whether the control's torques at (q, v) are the same (bitwise) at t_mid as at t: no explicit time
        dependence shows between the two (where the last evaluation was at (t, q), one more control call).

        A control that returns one array object for every call (a buffer it fills) cannot be compared: False.
        Once False, always False without a call (the flow is then no cheaper than one that always looks
        mid-step, and a control of t is not called once more a step for nothing).
        """
        assert self.control is not None
        if self._timed:
            return False
        last_t, last_q, tau = self._torques if self._torques is not None else (math.nan, None, None)
        if tau is None or last_t != t or last_q is not q:
            tau = self._checked_control(self.control(t, q, v), t, q, v)
        mid = self.control(t_mid, q, v)
        if mid is not tau:
            if not (isinstance(mid, np.ndarray) and mid.shape == self._shape and math.isfinite(mid.dot(self._ones))):
                mid = self._checked_control(mid, t_mid, q, v)
            if mid.tobytes() == tau.tobytes():  # bitwise (a -0.0 against 0.0 counts as a change: the safe side)
                return True
        self._timed = True
        return False

    def torques_with(self, t: float, q: np.ndarray, v: np.ndarray, frames: Sequence[str]) -> np.ndarray:
        """The control's torques (nv,) at (t, q, v) were the contacts of ``frames`` the active ones: a control of the
        contacts (tau(t, q, v, contacts), `bundleimpact.hybrid._control`) is asked with them, any other as always
        (zeros without a control). What a contact mode's complementarity is decided with."""
        if self.control is None:
            return self._zero.copy()
        if self._control_of is None:
            return self._checked_control(self.control(t, q, v), t, q, v)
        return self._checked_control(self._control_of(t, q, v, tuple(frames)), t, q, v)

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
        if self._turning:  # turning planes: n(t) at the forces' time (hybrid/moving_contacts.py)
            return self.watch(np.array(self.contact_forces)[None], shift=False)[0, : len(self.contacts)]
        return self.contact_forces.dot(self._normals)

    def stage_normal_forces(self) -> np.ndarray:
        """The normal forces (S + 1, contacts) at the stages of the last `step` (row 0 unset)."""
        if self._turning:  # turning planes: each stage at its time (hybrid/moving_contacts.py)
            t, h = self._stage_span
            return self.watch(self.stage_forces, t + h * self.stage_nodes, shift=False)[:, : len(self.contacts)]
        return self.stage_forces.dot(self._normals)

    def _plan_watch(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""(T, G, mu) for `watch`: :math:`|f_t|^2` of every contact is :math:`((F T)^{\circ 2}) G`.

        T (rows, k) maps the stacked force rows to the tangential parts :math:`(I - n n^T) f` of the force
        rows of each contact with a cone, G (k, contacts) sums each contact's columns, mu holds the
        Coulomb coefficients (nan for a contact without a normal or a cone).
        """
        rows = sum(c.dim for c in self.contacts)
        blocks, mu, start = [], np.full(len(self.contacts), math.nan), 0
        for j, c in enumerate(self.contacts):
            row, friction = getattr(c, "normal_row", None), getattr(c, "friction", None)
            if row is not None and friction is not None and not getattr(c, "slides", False):  # a sliding
                # contact (hybrid._sliding) is on its cone's edge: no margin (its events are lift-off and stop)
                force = [i for i, r in enumerate(c.rows) if r < 3]  # the force rows (Contact.tangential_force)
                n = row[force]
                block = np.zeros((rows, len(force)))
                block[[start + i for i in force], :] = np.eye(len(force)) - np.outer(n, n)
                blocks.append((j, block))
                mu[j] = friction
            start += c.dim
        k = sum(b.shape[1] for _, b in blocks)
        T, G, col = np.zeros((rows, k)), np.zeros((k, len(self.contacts))), 0
        for j, block in blocks:
            T[:, col : col + block.shape[1]] = block
            G[col : col + block.shape[1], j] = 1.0
            col += block.shape[1]
        return T, G, mu

    def watch(self, forces: np.ndarray, times: np.ndarray | None = None, shift: bool = True) -> np.ndarray:
        r"""The contact event functions of force rows ``forces`` (m, rows): (m, 2 contacts).

        Each contact's normal force plus FORCE_ZERO_TOL max(1, |f|) (the largest force row of that state: a foot
        held at zero force to rounding is not a lift-off), then its cone margin :math:`\mu f_n - |f_t|` plus
        COMPLEMENTARITY_TOL max(1, |f|) (rounding on the cone's boundary is not a slip), nan where a contact has
        no normal (or no cone):
        `bundleimpact.hybrid.complementarity.watched` of every row at once. A contact on a turning plane reads
        its normal at ``times`` (m,) [s], one a row (default: the last forces' time). ``shift`` False: the
        normal forces and margins themselves.
        """
        assert self._watch_plan is not None
        T, G, mu = self._watch_plan
        n = len(mu)
        out = np.empty((len(forces), 2 * n))  # [normal forces, cone margins], filled in place
        if self._watch_kernel is not None and not self._turning:  # the same, compiled (`_kernels.watch_kernel`)
            self._watch_kernel(forces, self._normals, T, G, mu, shift, FORCE_ZERO_TOL, COMPLEMENTARITY_TOL, out)
            return out
        normals, margins = out[:, :n], out[:, n:]
        normals[...] = forces.dot(self._normals)
        np.multiply(mu, normals, out=margins)
        margins -= np.sqrt((forces.dot(T) ** 2).dot(G))
        if self._turning:  # turning planes (hybrid/moving_contacts.py)
            self._watch_turning(out, forces, np.full(len(forces), self._forces_at) if times is None else times)
        if shift and forces.shape[1]:
            scale = np.maximum(1.0, np.maximum.reduce(np.abs(forces), axis=1, keepdims=True))
            normals += FORCE_ZERO_TOL * scale
            margins += COMPLEMENTARITY_TOL * scale
        return out

    def stage_watch(self) -> np.ndarray:
        """`watch` of the forces at the stages of the last `step` (S + 1, 2 contacts; row 0 unset)."""
        if self._turning:  # turning planes: each stage at its own time (hybrid/moving_contacts.py)
            t, h = self._stage_span
            return self.watch(self.stage_forces, t + h * self.stage_nodes)
        return self.watch(self.stage_forces)

    def project(self, q: np.ndarray, v: np.ndarray, guard: Guard | None = None,
                tol: float = CONTACT_TOL) -> tuple[np.ndarray, np.ndarray]:
        r"""Put (q, v) back on the contact constraints (and on ``guard``'s surface, if given).

        Positions: minimum-norm Newton steps on the stacked residual :math:`[h(q); r(q)]` with
        the rows :math:`[dh; J]` (without contacts, `Guard.project`'s steps), until
        :math:`|h| \le` PROJECT_TOL and :math:`|r| \le` tol (or no step improves them);
        velocities: the mass-orthogonal projection onto :math:`J v = 0` (a plastic impulse,
        ``pin.impulseDynamics``) where :math:`|J v| >` tol max(1, |v|). The velocity
        is not projected onto the guard. Returns q and v themselves (the same objects) where
        nothing moved them. ``tol`` (default CONTACT_TOL) is the drift left alone: a run's steps pass
        `drift_tol` of its tolerance.

        Raises:
            GuardError: the guard's surface is not reached to SURFACE_TOL (a vanishing gradient, or a
                guard the contacts hold).
        """
        if not self.contacts and guard is None:
            return q, v
        model, data = self.model, self.data
        if guard is None and self._frames is not None and not self._moving:  # plain contacts: positions alone
            q, J = self._on_contacts(q, tol)
            if float(np.maximum.reduce(np.abs(J.dot(v)))) <= tol * max(1.0, float(np.maximum.reduce(np.abs(v)))):
                return q, v
            self._at = None  # impulseDynamics overwrites the Jacobians' kinematics
            return q, np.array(pin.impulseDynamics(model, data, q, v, J, 0.0, 0.0))
        h, r = 0.0, _EMPTY
        # a frame guard of this robot reads the kinematics `_rows` leaves in ``data`` (no pass of its own)
        inline = self._frames is not None and bool(self.contacts) and type(guard) is FrameGuard and \
            guard.robot is self.robot
        for _ in range(8):
            if self._frames is not None and self.contacts:
                J, r = self._rows(q)
            elif self.contacts:
                J = self.contact_jacobian(q)  # its kinematics also place the frames for the residual
                if self._moving:  # anchors carried by their surfaces to t (hybrid/moving_contacts.py)
                    r = stacks.residuals(self.contacts, data, self.anchors, self.time)
                elif len(self.contacts) == 1:
                    r = self.contacts[0].residual(data, self.anchors[0])
                else:
                    r = np.concatenate([c.residual(data, a) for c, a in zip(self.contacts, self.anchors,
                                                                            strict=True)])
            if guard is not None:
                h = guard._value_in(data) if inline else guard.value(q)  # type: ignore[attr-defined]
            if (not len(r) or float(np.maximum.reduce(np.abs(r))) <= tol) and abs(h) <= PROJECT_TOL:
                break
            if guard is None:
                q = pin.integrate(model, q, -_min_norm(J, r))
            elif not self.contacts:
                dh = guard.checked_gradient(q)
                q = pin.integrate(model, q, -h * dh / float(dh @ dh))
            else:
                dh = guard._checked(guard._gradient_in(data)) if inline else guard.checked_gradient(q)  # type: ignore[attr-defined]
                rows = np.vstack([dh[None, :], J])
                q = pin.integrate(model, q, -_min_norm(rows, np.concatenate([[h], r])))
        else:
            worst = max(abs(h), float(np.abs(r).max()) if len(r) else 0.0)
            if guard is not None and worst > SURFACE_TOL:
                raise GuardError(f"could not put the state on guard {guard.name!r}"
                                 + (f" and the contacts {[c.frame for c in self.contacts]}" if self.contacts else "")
                                 + f": residual {worst:.2e} (a guard the contacts hold cannot be struck)")
        if not self.contacts:
            return q, v
        if self._moving:
            w = stacks.velocities(self.contacts, data, self.time)  # moving_contacts.py
            drift = np.abs(J.dot(v) - w)
        else:
            drift = np.abs(J.dot(v))
        if float(np.maximum.reduce(drift)) <= tol * max(1.0, float(np.maximum.reduce(np.abs(v)))):
            return q, v
        self._at = None  # impulseDynamics overwrites the Jacobians' kinematics
        if self._moving:  # J v = the surfaces' velocity: project v - v_s with J v_s = w (moving_contacts.py)
            v_s = _min_norm(J, w)
            return q, v_s + np.array(pin.impulseDynamics(model, data, q, v - v_s, J, 0.0, 0.0))
        return q, np.array(pin.impulseDynamics(model, data, q, v, J, 0.0, 0.0))

    def _on_contacts(self, q: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """`project`'s positions for plain contacts and no guard: (q on the contacts to ``tol``, their stacked
        Jacobian J there, `_rows`' array: overwritten by its next call); q itself where nothing moved it."""
        model = self.model
        for _ in range(8):
            J, r = self._rows(q)
            if float(np.maximum.reduce(np.abs(r))) <= tol:
                return q, J
            q = pin.integrate(model, q, -_min_norm(J, r))
        return q, self._rows(q)[0]

    def _rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J, r) of plain contacts at q: `contact_jacobian` and the stacked `Contact.residual` in preallocated
        arrays (overwritten by the next call), only the contact frames' placements updated."""
        model, data, lwa = self.model, self.data, pin.LOCAL_WORLD_ALIGNED
        if self._at is not q:
            pin.computeJointJacobians(model, data, q)
            self._at = q
        J, r = self._Jp, self._rp
        for fid, take, rows, flat, part, p, R in self._pinned:
            oMf = pin.updateFramePlacement(model, data, fid)
            if take is None:
                J[rows] = pin.getFrameJacobian(model, data, fid, lwa)
            else:
                J[rows] = pin.getFrameJacobian(model, data, fid, lwa).reshape(6, -1)[take]
            if flat:  # as Contact.residual: position, then the rotation's log
                i = rows.start
                r[i : i + 3] = oMf.translation - p
                r[i + 3 : i + 6] = pin.log3(oMf.rotation @ R.T)
            else:
                r[rows] = (oMf.translation - p)[part]
        return J, r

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
        self._stage_span = (t, h)  # turning planes: the stages' times (hybrid/moving_contacts.py)
        K = np.empty((n, 2 * nv))  # rows: stage derivatives [d delta/dt, dv/dt]
        contacts, F, fast = bool(self.contacts), self.stage_forces, self._fast
        if fast and self._flat:  # the walkers' stance phase: see `_Pair.second_order`
            P0, P1, P2 = pair.second_order
            coef = h * P1
            coef += (h * h) * P2
            coef += P0
            acc = np.zeros((n + 2, nv))  # rows: q0, v0, the stage accelerations (zeros: a stage's product
            # reads the later rows with zero weights, and 0 * nan is nan where np.empty left garbage)
            acc[0], acc[1], acc[2] = q, v, a
            model, data, zero, lwa = self.model, self.data, self._zero, pin.LOCAL_WORLD_ALIGNED
            fid, take = self._single  # type: ignore[misc]  # set with _fast
            lam, kkt, one = _EMPTY, self._kkt, nv == 1
            frame_jacobian, classical = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
            rigid = None if self._soles else self._rigid  # a point or planar contact (a pinned stance has none)
            if rigid is not None:  # `acceleration`'s one call, inlined: its multipliers' rows, its own data
                rigid_data, prox = self._rigid_data, self._prox
                for i, row in enumerate(coef[1:], 1):
                    y = row.dot(acc)
                    qi, vi = y[0], y[1]
                    acc[i + 2] = pin.constraintDynamics(model, rigid_data, qi, vi, zero, *rigid, prox)
                    if i == 1:  # the contact's rows of pinocchio's multipliers (a planar one's x and z of three):
                        lam = rigid_data.lambda_c[take]  # a view, updated in place by each call of the step
                    F[i] = lam
                self.aba_calls += n - 1
                self._at, self._rigid_at, self._terms, self.contact_forces = None, qi, None, F[n - 1].copy()
            else:
                for i, row in enumerate(coef[1:], 1):  # `_passive_single_contact`'s calls, inlined
                    y = row.dot(acc)  # (2, nv): the stage's q and v in one product (indexed: unpacking costs more)
                    qi, vi = y[0], y[1]
                    pin.computeAllTerms(model, data, qi, vi)
                    J = frame_jacobian(model, data, fid, lwa)  # (6, nv), or (6,) for nv = 1
                    J = J.reshape(6, 1)[take] if one else J[take]
                    gamma = classical(model, data, fid, lwa).vector[take]
                    if kkt is not None:  # the KKT system itself (a mass matrix that may be singular: PinnedFlow)
                        kkt(data.M, data.nle, J, gamma, acc[i + 2], F[i])
                        continue
                    acc[i + 2] = pin.forwardDynamics(model, data, zero, J, gamma, 0.0)
                    if i == 1:  # a view of pinocchio's multipliers, updated in place by each call of the step
                        lam = data.lambda_c  # (same contacts: never reallocated within it)
                    F[i] = lam
                self.aba_calls += n - 1
                self._at, self.contact_forces = qi, data.lambda_c if kkt is None else F[n - 1].copy()
                self._terms = None if kkt is None else qi  # the last stage's M: a pinned stance's projection reads it
            q1, v1 = qi, vi
            delta1 = q1 - q
            stages = acc[2:]
            K[:, nv:] = stages
            K[:, :nv] = (h * pair.A).dot(stages)
            K[:, :nv] += v  # the stage velocities
        else:
            K[0, :nv], K[0, nv:] = v, a
            hA = h * pair.A
            if self._flat:  # (q, v) as one vector: a stage is one product, one sum and one dynamics call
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
        a1 = K[n - 1, nv:].copy()
        if pair.name == "RK45":
            return Step(t, t + h, q, v, a, q1, v1, a1, K), self._rk45_error(h, K, _E_ARR, delta1, v, v1, rtol, atol)
        dense = np.empty((7, 2 * nv))
        err = self._dop853_finish(h, K, _E5, _E3, delta1, v, a, K[n - 1, :nv], v1, a1, rtol, atol, dense)
        return Step(t, t + h, q, v, a, q1, v1, a1, dense, 8), err
