r"""Bilateral contacts of frames with the world, for the constrained flow and plastic impacts.

A contact pins some coordinates of a frame at an anchor: ``"point"`` its
origin's position (3 rows), ``"planar"`` its x and z (2 rows, for walkers in
the x-z plane), ``"flat"`` its whole placement (6 rows). With the contact
Jacobian J (rows of the LOCAL_WORLD_ALIGNED frame Jacobian) and the drift
:math:`\gamma = \dot J v` (the frame's classical acceleration at zero joint
acceleration) the constrained dynamics are pinocchio's
``forwardDynamics(q, v, tau, J, gamma)``:

.. math::
    M a = \tau - b(q, v) + J^T \lambda, \qquad J a + \gamma = 0,

where :math:`\lambda` is the force (and torque) the world exerts on the frame,
world-aligned; its z component is the normal force of a horizontal ground.

Friction is Coulomb's: a contact with a normal carries a coefficient :math:`\mu`
(``friction=``, `DEFAULT_FRICTION` unless given; None for a contact that sticks
whatever its force), and its force must stay in the cone
:math:`|f_t| \le \mu f_n`, :math:`f_t = f - (n \cdot f) n` over the force
(linear) rows it pins; `cone_ratio` is :math:`|f_t| / (\mu f_n)`. A held point or planar contact
whose force reaches the cone's edge slides (`bundleimpact.hybrid._sliding`: its normal row held,
its force :math:`f_n (n - \mu s)` against the slip direction s) until its slip stops; a flat
contact does not slide (the run stops "slipping" there).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.robot import Robot
from bundleimpact.tolerances import RANK_TOL

KINDS: dict[str, tuple[int, ...]] = {"point": (0, 1, 2), "planar": (0, 2), "flat": (0, 1, 2, 3, 4, 5)}
"""Rows of the 6D (linear, angular) frame motion each kind of contact pins."""

DEFAULT_FRICTION = 1.0
"""Default Coulomb coefficient of a contact with a normal (rubber feet on a hard floor: 0.7 to 1.2)."""


class Contact:
    """A frame pinned to the world at an anchor (set when the contact is made).

    Args:
        robot: The robot.
        frame: Frame name.
        kind: "point", "planar" (x and z only) or "flat".
        normal: The ground's unit normal (3,) in the world: the contact is
            unilateral and lifts off when the normal force n . f reaches zero.
            None for a contact that never releases.
        friction: Coulomb coefficient mu >= 0 (dimensionless) of the force rows tangent to the normal:
            `DEFAULT_FRICTION` by default; None (or inf) for a contact that sticks whatever its force
            (no cone is checked). Unused without a normal.

    Raises:
        UnknownNameError: no such frame, or an unknown kind; lists the valid ones.
        InvalidInputError: a normal that is not a finite non-zero 3-vector, or has no component in the pinned rows;
            a friction coefficient that is not a number >= 0, None or inf.
    """

    def __init__(
        self, robot: Robot, frame: str, kind: str = "point", *, normal: ArrayLike | None = (0.0, 0.0, 1.0),
        friction: float | None = DEFAULT_FRICTION,
    ) -> None:
        robot = inputs.robot(robot)
        kind = inputs.choice(kind, KINDS, "contact kind")
        mu = None if friction is None else inputs.real(friction, "friction (mu >= 0, or None)", low=0.0, finite=False)
        self.friction = None if mu is None or math.isinf(mu) else mu
        self.robot, self.frame, self.kind = robot, frame, kind
        self.frame_id = robot.frame_id(frame)
        self.rows = KINDS[kind]
        self.dim = len(self.rows)
        self._take = {"point": slice(0, 3), "planar": slice(0, 3, 2), "flat": slice(0, 6)}[kind]  # views, no copies
        self.normal = None
        self.normal_row = None
        if normal is not None:
            self.normal = inputs.unit_vector(normal, 3, "normal")
            row = np.zeros(self.dim)
            for i, r in enumerate(self.rows):
                if r < 3:
                    row[i] = self.normal[r]
            if np.linalg.norm(row) < 0.99:
                raise InvalidInputError(f"the normal {self.normal} does not lie in the rows a {kind} contact pins")
            self.normal_row = row
        self._force_rows = [i for i, r in enumerate(self.rows) if r < 3]

    def normal_force(self, force: np.ndarray) -> float:
        """n . f [N] from this contact's force components (dim,), nan if it has no normal."""
        return math.nan if self.normal_row is None else float(self.normal_row @ force)

    def tangential_force(self, force: np.ndarray) -> float:
        """|f_t| [N]: the norm of the force rows' part tangent to the normal (nan without a normal)."""
        if self.normal_row is None:
            return math.nan
        f = np.asarray(force, dtype=float)[self._force_rows]
        n = self.normal_row[self._force_rows]
        t = f - float(n @ f) * n
        return math.sqrt(float(t @ t))

    def cone_margin(self, force: np.ndarray) -> float:
        """mu f_n - |f_t| [N] (>= 0 inside the friction cone); nan without a normal or a cone (mu None)."""
        if self.normal_row is None or self.friction is None:
            return math.nan
        return self.friction * self.normal_force(force) - self.tangential_force(force)

    def cone_ratio(self, force: np.ndarray) -> float:
        """|f_t| / (mu f_n) (<= 1 inside the cone; inf for f_n <= 0 with f_t != 0); nan without a cone."""
        if self.normal_row is None or self.friction is None:
            return math.nan
        ft, fn = self.tangential_force(force), self.normal_force(force)
        if ft == 0.0:
            return 0.0
        return ft / (self.friction * fn) if self.friction * fn > 0.0 else math.inf

    def world_wrench(self, force: np.ndarray) -> np.ndarray:
        """The (dim,) force (or impulse) rows as a 6D [linear; angular] vector in world axes, at the frame origin."""
        out = np.zeros(6)
        out[list(self.rows)] = force
        return out

    def __repr__(self) -> str:
        mu = "" if self.friction == DEFAULT_FRICTION or self.normal is None else f", friction={self.friction}"
        return f"Contact({self.frame!r}, {self.kind!r}{mu})"

    def jacobian(self, data: pin.Data) -> np.ndarray:
        """Contact rows of the frame Jacobian (dim, nv); needs ``computeJointJacobians`` on ``data``."""
        J = pin.getFrameJacobian(self.robot.model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        return J.reshape(6, -1)[self._take]  # pinocchio hands a 6 x 1 Jacobian back as a (6,) array (nv = 1)

    def drift(self, data: pin.Data) -> np.ndarray:
        r""":math:`\dot J v` (dim,); needs ``forwardKinematics(q, v, 0)`` on ``data``."""
        a = pin.getFrameClassicalAcceleration(self.robot.model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        return a.vector[self._take]

    def placement(self, data: pin.Data) -> pin.SE3:
        """World placement of the frame; needs kinematics and frame placements on ``data``."""
        return data.oMf[self.frame_id]

    def residual(self, data: pin.Data, anchor: pin.SE3) -> np.ndarray:
        """How far the frame is from its anchor in the pinned rows (dim,): position [m], orientation [rad]."""
        oMf = data.oMf[self.frame_id]
        if self.kind != "flat":
            return (oMf.translation - anchor.translation)[self._take]
        return np.concatenate([oMf.translation - anchor.translation, pin.log3(oMf.rotation @ anchor.rotation.T)])


def stacked(contacts: list[Contact], data: pin.Data) -> np.ndarray:
    """The stacked Jacobian of several contacts (sum of dims, nv)."""
    return np.vstack([c.jacobian(data) for c in contacts])


def in_xz_plane(model: pin.Model) -> bool:
    """Whether every body of ``model`` moves in the x-z plane alone: each joint a translation along x or z (or an
    axis in that plane) or a rotation about y, each joint placement turning y into +-y (to 1e-12). Then every frame's
    y velocity and y classical acceleration are zero in the world, and a planar contact is a point contact whose
    y row is zero."""
    for j in range(1, model.njoints):
        if abs(model.jointPlacements[j].rotation[1, 1]) < 1.0 - 1e-12:
            return False
        joint = model.joints[j]
        kind = joint.shortname()
        if kind in ("JointModelPX", "JointModelPZ", "JointModelRY", "JointModelRUBY"):
            continue
        if kind not in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
            return False
        axis = joint.extract().axis  # a rotation's about y, a translation's in the x-z plane
        if (abs(axis[0]) + abs(axis[2]) if kind == "JointModelRevoluteUnaligned" else abs(axis[1])) > 1e-12:
            return False
    return True

def stacked_at(robot: Robot, contacts: Sequence[Contact], q: np.ndarray, data: pin.Data) -> np.ndarray:
    """The stacked Jacobian of ``contacts`` at q (rows per contact), the kinematics computed on ``data``."""
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return stacked(list(contacts), data)


GENERIC_TRIES = 3
"""Configurations near q at which `generic_rows` looks for independent rows of a set dependent at q (a structure
is redundant at all of them; a singular configuration at q alone)."""


def generic_rows(robot: Robot, contacts: Sequence[Contact], q: np.ndarray, data: pin.Data) -> tuple[bool, np.ndarray]:
    """(whether the stacked rows of ``contacts`` are independent at some configuration near q, the Jacobian there or
    at the last one tried): GENERIC_TRIES configurations q (+) dv, dv ~ N(0, 0.5^2) of fixed seeds."""
    J = np.zeros((0, robot.model.nv))
    for seed in range(GENERIC_TRIES):
        dv = np.random.default_rng(seed).normal(0.0, 0.5, robot.model.nv)
        J = stacked_at(robot, contacts, pin.integrate(robot.model, q, dv), data)
        if independent(J):
            return True, J
    return False, J


def redundancy_cause(robot: Robot, contacts: Sequence[Contact], q: np.ndarray, J: np.ndarray,
                     data: pin.Data) -> tuple[np.ndarray | None, str]:
    """For ``contacts`` whose stacked Jacobian J at q has dependent rows: (a Jacobian of independent rows near q,
    where only q is singular, else None; `redundancy_hint` for that case or for the structure)."""
    sound, trial = generic_rows(robot, contacts, q, data)
    if sound:
        return trial, redundancy_hint(contacts, J, singular_here=True)
    return None, redundancy_hint(contacts, trial, planar_robot=in_xz_plane(robot.model))


def redundancy_hint(contacts: Sequence[Contact], J: np.ndarray, *, planar_robot: bool = False,
                    singular_here: bool = False) -> str:
    """Why the stacked Jacobian J (rows of ``contacts`` in order) is not of full row rank, as a hint naming the fix.

    With ``singular_here`` (J is the one at the configuration asked, the set of full rank at others) the first
    contact whose own rows are dependent there is named at a singular configuration (a limb stretched straight).
    Else J is generic (the set is redundant at every configuration tried) and the first contact whose own rows are
    dependent is named: its joints have fewer degrees of freedom than the rows its kind pins (a fixed-root leg's
    'flat' foot: a kind of fewer rows), or it is a 'point' contact on a robot that moves in the x-z plane alone
    (``planar_robot``: 'planar'), or its joints cannot move it along every pinned row; where each contact alone is
    of full rank, several pin the same motion (points of one rigid foot: one 'flat' contact)."""
    start = 0
    for c in contacts:
        block = J[start : start + c.dim]
        start += c.dim
        kind = getattr(c, "kind", "")
        tol = RANK_TOL * max(1.0, float(np.abs(block).max(initial=0.0)))
        rank = int(np.linalg.matrix_rank(block, tol=tol))
        if rank == len(block):
            continue
        if singular_here:
            return (f"{c.frame!r} is at a singular configuration here (its {len(block)} rows have rank {rank} at "
                    "this q and full rank elsewhere: a limb stretched straight?): start it off that configuration, "
                    "or pin fewer rows")
        dofs = int(np.count_nonzero(np.abs(block).max(axis=0) > tol))
        if dofs < len(block):
            fewer = [f"{k!r} ({len(rows)} rows)" for k, rows in KINDS.items() if len(rows) <= dofs]
            return (f"the joints that move {c.frame!r} have {dofs} degrees of freedom, fewer than the {len(block)} "
                    f"rows a {kind!r} contact pins" + (f": use {' or '.join(fewer)}" if fewer else ""))
        if kind == "point" and planar_robot:
            return f"the robot moves in the x-z plane alone: a 'point' contact on {c.frame!r} needs kind='planar'"
        return (f"the joints that move {c.frame!r} cannot move it along all {len(block)} rows a {kind!r} contact "
                f"pins (rank {rank} at every configuration tried): pin fewer rows")
    if singular_here:
        return "the contacts pin dependent motions at this q (and independent ones elsewhere): start off it"
    return "several contacts pin the same motion (several points of one rigid foot need one 'flat' contact)"


def _moving(c: Contact) -> bool:
    """A contact on a moving surface (`bundleimpact.hybrid.moving_contacts.MovingContact`): it reads the time."""
    return getattr(c, "moving", False)


def rows(contacts: Sequence[Contact], data: pin.Data, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The stacked Jacobian and drift of ``contacts`` at t (moving ones read their surfaces there)."""
    J = np.vstack([c.jacobian(data) for c in contacts])
    gamma = np.concatenate([c.drift(data, t=t) if _moving(c) else c.drift(data) for c in contacts])  # type: ignore
    return J, gamma


def velocities(contacts: Sequence[Contact], data: pin.Data, t: float) -> np.ndarray:
    """The stacked :math:`J v` of contacts at rest on their surfaces at t (zeros for world contacts)."""
    return np.concatenate([c.velocity(data, t) if _moving(c) else np.zeros(c.dim)  # type: ignore[attr-defined]
                           for c in contacts]) if contacts else np.zeros(0)


def residuals(contacts: Sequence[Contact], data: pin.Data, anchors: Sequence[pin.SE3], t: float) -> np.ndarray:
    """The stacked residuals of ``contacts`` from their ``anchors``, the moving ones' carried to t."""
    return np.concatenate([c.residual(data, a, t=t) if _moving(c) else c.residual(data, a)  # type: ignore[call-arg]
                           for c, a in zip(contacts, anchors, strict=True)])


def relative_offset(robot: Robot, data: pin.Data, q: np.ndarray, contacts: Sequence[Contact], t: float) -> np.ndarray:
    r"""A velocity :math:`v_s` (nv,) with :math:`J_c v_s = w_c(t)` for every contact (minimum norm; zeros without
    moving ones): the impulse problem solved on :math:`v - v_s` is plastic relative to the surfaces."""
    if not any(_moving(c) for c in contacts):
        return np.zeros(robot.model.nv)
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    J = np.vstack([c.jacobian(data) for c in contacts])
    return np.linalg.lstsq(J, velocities(contacts, data, t), rcond=None)[0]


_FULL_RANK: weakref.WeakKeyDictionary[Robot, set[tuple]] = weakref.WeakKeyDictionary()
"""Per robot, the contact sets (type, frame, rows of each) whose stacked Jacobian was found of full row rank."""


def _rank_key(contacts: Sequence[Contact]) -> tuple:
    return tuple((type(c).__name__, c.frame, c.rows) for c in contacts)


def known_full_rank(robot: Robot, contacts: Sequence[Contact]) -> bool:
    """Whether ``contacts``' stacked Jacobian was found of full row rank on ``robot`` before (`full_rank`)."""
    known = _FULL_RANK.get(robot)
    return known is not None and _rank_key(contacts) in known


def full_rank(robot: Robot, contacts: Sequence[Contact], J: np.ndarray) -> bool:
    """Whether the stacked Jacobian J (m, nv) of ``contacts`` has rank m: m singular values above
    RANK_TOL max(1, max |J|). A set is redundant by structure (several points of one rigid foot, a point contact
    on a planar robot), so a set once found of full rank is recorded per robot and not decomposed again."""
    key = _rank_key(contacts)
    known = _FULL_RANK.setdefault(robot, set())
    if key in known:
        return True
    if not independent(J):
        return False
    known.add(key)
    return True


def independent(J: np.ndarray) -> bool:
    """Whether the rows of J (m, nv) are independent: m singular values above RANK_TOL max(1, max |J|) (nothing
    recorded; `full_rank` records a set found so)."""
    if not J.shape[0]:
        return True
    singular = np.linalg.svd(J, compute_uv=False)
    return int(np.count_nonzero(singular > RANK_TOL * max(1.0, float(np.abs(J).max())))) == J.shape[0]
