r"""Impact maps: the Weierstrass-Erdmann corner conditions, restitution, plastic contact.

Elastic impact on a guard h (the paper's eq. (pH)): the momentum jumps along dh
and the energy is kept,

.. math::
    p^+ = p^- + \lambda\, dh^T, \qquad H^+ = H^- ,

whose non-trivial root in velocities is
:math:`v^+ = v^- - (1+e)\,\dfrac{dh\,v^-}{dh\,M^{-1}dh^T}\,M^{-1}dh^T` with
restitution e = 1; e in [0, 1] scales the normal rebound (:math:`dh\,v^+ = -e\,dh\,v^-`).
Both maps are computed by ``pin.impulseDynamics``.

With contacts active through the impact (a stance foot), the impact map solves
one impulse problem over the stacked rows: its own (the guard's dh with its
restitution, or the struck frames' contact rows) and the held contacts' rows,
which stay at rest (:math:`J_c v^+ = -e\,J_c v^- = 0`), so no second impulse is
needed afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import cho_factor, cho_solve

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import KINDS, Contact, independent, redundancy_cause, stacked
from bundleimpact.hybrid.guards import Guard
from bundleimpact.robot import Robot
from bundleimpact.tolerances import SURFACE_TOL


@dataclass(frozen=True)
class ImpactOutcome:
    """The result of an impact.

    Attributes:
        v_plus: Velocity after the impact (nv,).
        impulse: Impulse magnitudes (m,): [N s] on contacts, lambda on a guard.
        directions: Constraint rows (m, nv): dh for a guard, contact Jacobians otherwise.
    """

    v_plus: np.ndarray
    impulse: np.ndarray
    directions: np.ndarray


def _finite_or_singular(v_plus: np.ndarray, robot: Robot, why: str = "") -> None:
    if not math.isfinite(v_plus.sum()):
        raise InvalidInputError(
            f"impulse dynamics gave non-finite velocities: {why or 'the mass matrix is singular'}"
            " (massless joints make M singular; lock them or give their links inertia)"
        )


class ImpactMap:
    """Base class: a map v- -> v+ at a configuration q of the impact surface."""

    robot: Robot

    pinned_frames: tuple[str, ...] = ()
    """Frames the map leaves at rest in their contact rows (a plastic `ContactImpact`'s): a `Reset` that
    adds contacts pins these, and only these, after the impact."""

    def apply(self, q: np.ndarray, v: np.ndarray, *, held: Sequence[Contact] = ()) -> ImpactOutcome:
        """The impact at (q, v-), with impulses; ``held`` contacts stay pinned through it."""
        raise NotImplementedError  # pragma: no cover - abstract

    def __call__(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v+ (nv,) for the state (q, v-) just before the impact."""
        return self.apply(q, v).v_plus

    def momenta(self, q: np.ndarray, p: np.ndarray) -> np.ndarray:
        r"""The same map on momenta, :math:`\tilde\Delta: p^- \mapsto p^+` with p = M(q) v.

        Raises:
            InvalidInputError: q or p of the wrong shape or non-finite.
        """
        q = self.robot.check_q(q)
        p = inputs.vector(p, self.robot.model.nv, "p")
        M = self.robot.mass_matrix(q)
        v_minus = cho_solve(cho_factor(M), p)
        return M @ self(q, v_minus)


def _contacts(robot: Robot, contacts: object, what: str) -> list[Contact]:
    """``contacts`` as a list of `Contact` objects of ``robot``.

    Raises:
        InvalidInputError: not a list or tuple of Contacts of ``robot``.
    """
    if not isinstance(contacts, list | tuple) or not all(
            isinstance(c, Contact) and c.robot is robot for c in contacts):
        bad = next((c for c in contacts if not isinstance(c, Contact) or c.robot is not robot), contacts) \
            if isinstance(contacts, list | tuple) else contacts
        raise InvalidInputError(f"{what} must be a list of Contacts of {robot.name}, got a {type(bad).__name__}"
                                + (f" of {bad.robot.name}" if isinstance(bad, Contact) else ""))
    return list(contacts)


def _held_jacobian(robot: Robot, data: pin.Data, q: np.ndarray, held: Sequence[Contact]) -> np.ndarray:
    """The stacked Jacobian (rows, nv) of the held contacts (checked by `_contacts`) at q, computed on ``data``."""
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return stacked(list(held), data)


def _check_rows(J: np.ndarray, what: str, contacts: Sequence[Contact], q: np.ndarray, data: pin.Data,
                guard_rows: int = 0) -> None:
    """Refuse dependent impulse rows (the impulse problem would be singular): J is ``guard_rows`` guard
    gradients, then the stacked rows of ``contacts`` at q (``data``: a work data of their robot, used only to
    name the cause of a refusal).

    Raises:
        InvalidInputError: the rows are not of full rank, with the cause named (`contacts.redundancy_cause` where
            the contacts' own rows are dependent, else the guard held by the contacts).
    """
    if independent(J):
        return
    own = J[guard_rows:]
    hint = redundancy_cause(contacts[0].robot, contacts, q, own, data)[1] if not independent(own) else \
        "the guard's gradient is a combination of the contacts' rows: a guard the contacts hold cannot be struck"
    raise InvalidInputError(f"{what} are redundant at this q (rows not of full rank): {hint}")


def _restitution(e: float) -> float:
    return inputs.real(e, "restitution (in [0, 1])", low=0.0, high=1.0)


class ElasticImpact(ImpactMap):
    """The corner-condition impact on a guard, with restitution e (1: elastic).

    Like the paper's :math:`\\Delta: TQ|_S \to TQ`, the map is defined for every
    velocity on S; only approaching states (dh v < 0) are impacts, and
    `bundleimpact.hybrid.simulate` applies it to those alone (``rate`` tells which).

    Args:
        guard: The impact surface.
        restitution: e in [0, 1]: dh v+ = -e dh v-.
        surface_tol: Largest |h(q)| accepted as on the surface.

    Raises:
        InvalidInputError: restitution outside [0, 1].
    """

    def __init__(self, guard: Guard, *, restitution: float = 1.0, surface_tol: float = SURFACE_TOL) -> None:
        if not isinstance(guard, Guard):
            raise InvalidInputError("ElasticImpact needs a Guard")
        self.guard = guard
        self.robot = guard.robot
        self.restitution = _restitution(restitution)
        self.surface_tol = inputs.positive(surface_tol, "surface_tol")
        self._data = self.robot.model.createData()

    def __repr__(self) -> str:
        return f"ElasticImpact({self.guard!r}, restitution={self.restitution})"

    def apply(self, q: np.ndarray, v: np.ndarray, *, held: Sequence[Contact] = ()) -> ImpactOutcome:
        r"""The impact at (q, v-), the ``held`` contacts kept pinned: one impulse problem on the rows
        :math:`[dh; J_c]`, :math:`dh\,v^+ = -e\,dh\,v^-` and :math:`J_c v^+ = -e\,J_c v^-` (zero for
        contacts at rest), :math:`M (v^+ - v^-) = [dh; J_c]^T \Lambda`.

        Returns:
            The outcome; its impulse is [lambda (the guard's), contact impulses...].

        Raises:
            GuardError: q is off the surface, or dh vanishes there.
            InvalidInputError: q or v of the wrong shape or non-finite, or dh in the span of the held rows.
        """
        q, v = self.robot.check_q(q), self.robot.check_v(v)
        held = _contacts(self.robot, held, "held")
        self.guard.check_on_surface(q, self.surface_tol)
        rows = self.guard.checked_gradient(q)[None, :]
        if held:
            rows = np.vstack([rows, _held_jacobian(self.robot, self._data, q, held)])
            _check_rows(rows, f"guard {self.guard.name!r} and the held contacts {[c.frame for c in held]}", held, q,
                        self._data, 1)
        v_plus = np.array(pin.impulseDynamics(self.robot.model, self._data, q, v, rows, self.restitution, 0.0))
        _finite_or_singular(v_plus, self.robot)
        return ImpactOutcome(v_plus, np.array(self._data.impulse_c), rows)


class ContactImpact(ImpactMap):
    r"""Plastic (or partly elastic) impact of several frames on the world, by ``pin.impulseDynamics``.

    Each frame becomes a `Contact`: ``kind="point"`` (three impulse components
    in the world frame), ``"planar"`` (x and z, for walkers in the x-z plane)
    or ``"flat"`` (a wrench). With J the stacked contact Jacobian, the plastic
    impact (``pin.impulseDynamics``) stops every pinned row,

    .. math::
        v^+ = v^- - M^{-1}J^T (J M^{-1} J^T)^{-1} J v^-, \qquad M(v^+ - v^-) = J^T \Lambda ,

    and a restitution e > 0 is Newton's, on the normal row only: the normal
    velocity rebounds to :math:`-e\,n\cdot J v^-`, the tangential rows stay stopped
    (contacts without a normal rebound on every row). With several rows coupled by the inertia this can gain
    kinetic energy (Kane's example: solo12's feet at e = 1, a few mJ); a rebound on every row never does.

    Args:
        robot: The robot.
        frames: Frame names, or `Contact` objects.
        restitution: e in [0, 1]; 0 is plastic.
        kind: Contact kind for frames given by name.

    Raises:
        UnknownNameError: a frame does not exist, or an unknown kind; lists the valid ones.
        InvalidInputError: bad restitution, frames that are not a non-empty list of names and Contacts
            of ``robot``, or the same frame twice.
    """

    def __init__(
        self, robot: Robot, frames: Sequence[str | Contact], *, restitution: float = 0.0, kind: str = "point"
    ) -> None:
        robot = inputs.robot(robot)
        kind = inputs.choice(kind, KINDS, "contact kind")
        if isinstance(frames, str | Contact):
            frames = [frames]
        if not isinstance(frames, list | tuple) or not frames:
            got = "an empty one" if isinstance(frames, list | tuple) else f"a {type(frames).__name__}"
            raise InvalidInputError(f"frames must be a non-empty list of frame names or Contacts, got {got}")
        for f in frames:
            if isinstance(f, Contact) and f.robot is not robot:
                raise InvalidInputError(f"frames: {f!r} is a Contact of {f.robot.name}, not of {robot.name}")
        self.robot = robot
        self.contacts = [f if isinstance(f, Contact) else Contact(robot, f, kind) for f in frames]
        if len({c.frame for c in self.contacts}) < len(self.contacts):
            raise InvalidInputError(f"frames: each frame once, got {[c.frame for c in self.contacts]}")
        self.frames = [c.frame for c in self.contacts]
        self.restitution = _restitution(restitution)
        self.pinned_frames = tuple(self.frames) if self.restitution == 0.0 else ()
        self._data = robot.model.createData()

    def __repr__(self) -> str:
        kinds = sorted({c.kind for c in self.contacts})
        return f"ContactImpact({self.frames}, restitution={self.restitution}, kind={'/'.join(kinds)})"

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Stacked contact Jacobian (rows per contact, LOCAL_WORLD_ALIGNED) at q.

        Raises:
            InvalidInputError: q of the wrong shape, non-finite or off the manifold.
        """
        return self._jacobian(self.robot.check_q(q))

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return stacked(self.contacts, data)

    def apply(self, q: np.ndarray, v: np.ndarray, *, held: Sequence[Contact] = ()) -> ImpactOutcome:
        """The impact at (q, v-); ``held`` contacts on other frames stay pinned (plastic rows appended).

        Returns:
            The outcome; impulses and directions are the own contacts' rows, then the held ones'.

        Raises:
            InvalidInputError: q or v of the wrong shape or non-finite, or a singular contact set.
        """
        q, v = self.robot.check_q(q), self.robot.check_v(v)
        extra = [c for c in _contacts(self.robot, held, "held") if c.frame not in self.frames]
        contacts = self.contacts + extra
        J = self._jacobian(q) if not extra else _held_jacobian(self.robot, self._data, q, contacts)
        _check_rows(J, f"the contacts {[c.frame for c in contacts]}", contacts, q, self._data)
        v_plus = np.array(pin.impulseDynamics(self.robot.model, self._data, q, v, J, 0.0, 0.0))
        _finite_or_singular(v_plus, self.robot, f"the contact set {self.frames} is redundant or singular")
        impulse = np.array(self._data.impulse_c)
        if self.restitution > 0.0:
            v_plus, rebound = self._rebound(q, v, J, v_plus)
            impulse = impulse + rebound
        return ImpactOutcome(v_plus, impulse, J)

    def _rebound(self, q: np.ndarray, v: np.ndarray, J: np.ndarray, v_plastic: np.ndarray):  # noqa: ANN202
        """Newton's restitution on the normal rows only: J_n v+ = -e J_n v-, the tangential rows stopped.

        On top of the plastic impact, the impulse dL with (J M^-1 J^T) dL = b, b = -e (J_n v-) on the
        normal rows and 0 elsewhere; M^-1 from ``pin.computeMinverse``.
        """
        target = np.zeros(J.shape[0])  # held rows (after the own contacts') stay at rest
        row = 0
        for c in self.contacts:
            rows = J[row : row + c.dim] @ v
            if c.normal_row is not None:  # only an approaching contact rebounds
                target[row : row + c.dim] = -self.restitution * c.normal_row * min(float(c.normal_row @ rows), 0.0)
            else:  # no normal: every pinned row rebounds
                target[row : row + c.dim] = -self.restitution * rows
            row += c.dim
        Minv = pin.computeMinverse(self.robot.model, self._data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        dL = np.linalg.solve(J @ Minv @ J.T, target)
        return v_plastic + Minv @ (J.T @ dL), dL
