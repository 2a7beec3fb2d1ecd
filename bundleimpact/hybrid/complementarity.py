r"""Which unilateral contacts stay made: the contact LCPs at the acceleration and at the impulse level.

A unilateral contact (one with a normal n) either holds, with a normal force (or impulse)
:math:`\lambda_n \ge 0`, or is released, with a separation acceleration (or post-impact
normal velocity) :math:`\sigma_n \ge 0`; one of the two is zero. Over the candidate
contacts this is a linear complementarity problem,

.. math::
    \lambda_n \ge 0, \qquad \sigma_n = c + G \lambda \ge 0, \qquad \lambda_n\,\sigma_n = 0,

with G the Delassus matrix :math:`J M^{-1} J^T`. The tangential rows of a held contact stick
(equalities) and those of a released one are free, so this is an LCP in the normal rows of the
held set only: with frictionless normal rows alone (G positive definite) it would have exactly
one solution, with sticking rows it may have several or none (a contact that would have to
slide: held, its normal force pulls; released, it sinks). The active sets are tried from the
largest down, each solved exactly by pinocchio (``pin.forwardDynamics`` for forces,
``pin.impulseDynamics`` for impulses), and the first that satisfies every condition to
`COMPLEMENTARITY_TOL` is taken (the most contacts held); None says there is none.
With the few feet of a legged robot (at most `MAX_CANDIDATES`) that is at most a few
thousand small solves and exact to machine precision; pinocchio 4.1's conic solvers
(``pin.PGSConstraintSolver``, ``pin.ADMMConstraintSolver``) are iterative, to a tolerance,
and their Python API is marked as changing upstream, so they are not used.

Restitution is Newton's on the normal row only: a held contact with coefficient e ends
with normal velocity :math:`-e\,\min(n \cdot J v^-, 0)` and its tangential rows stopped.

Friction: held sliding contacts (`bundleimpact.hybrid._sliding.Sliding`) enter the force problem
with their normal row and their Coulomb force (a non-symmetric system, `_sliding.acceleration`).
At an impact, a held set whose sticking impulses leave a friction cone is solved as Moreau's
plastic impact with Coulomb friction (`_sliding.impact_modes`: Alart and Curnier's equations by a
semismooth Newton method): sticking contacts stop, sliding ones keep a tangential velocity
against which their impulse lies on the cone's edge (`ImpulseSolution.directions`).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid import _sliding
from bundleimpact.hybrid._sliding import Sliding
from bundleimpact.hybrid.contacts import Contact, full_rank
from bundleimpact.robot import Robot
from bundleimpact.tolerances import COMPLEMENTARITY_TOL, FORCE_ZERO_TOL

MAX_CANDIDATES = 12
"""Most candidate contacts of one complementarity problem (2**12 active sets at worst)."""


@dataclass(frozen=True)
class ImpulseSolution:
    """The impulse LCP's solution.

    Attributes:
        held: Whether each candidate holds through the impact (its rows pinned), in candidate order.
        v_plus: Velocity after the impact (nv,).
        impulses: Impulse rows (dim,) [N s] of each candidate (zeros for a released one), world-aligned.
        normal_velocity: n . J v+ [m/s] of each candidate with a normal (nan for the others).
        directions: Per candidate, the slip direction (its rows, unit, tangent) of a held contact that slides
            through the impact (its impulse on the cone's edge, p_n (n - mu s)), None for one that sticks or is
            released; () where every held contact sticks.
    """

    held: tuple[bool, ...]
    v_plus: np.ndarray
    impulses: tuple[np.ndarray, ...]
    normal_velocity: np.ndarray
    directions: tuple[np.ndarray | None, ...] = ()

    @property
    def sliding(self) -> tuple[bool, ...]:
        """Whether each candidate slides through the impact."""
        return tuple(d is not None for d in self.directions) if self.directions else (False,) * len(self.held)


def _subsets(n: int, forced_in: Sequence[int] = (), forced_out: Sequence[int] = ()) -> tuple[tuple[bool, ...], ...]:
    """Masks over n candidates, largest first; candidates without a choice are fixed (made once per choice)."""
    if n > MAX_CANDIDATES:
        raise InvalidInputError(f"{n} unilateral contacts at once: at most {MAX_CANDIDATES} are supported")
    return _masks(n, tuple(forced_in), tuple(forced_out))


@functools.lru_cache(maxsize=256)
def _masks(n: int, forced_in: tuple[int, ...], forced_out: tuple[int, ...]) -> tuple[tuple[bool, ...], ...]:
    """`_subsets`' masks."""
    free = [i for i in range(n) if i not in forced_in and i not in forced_out]
    masks = []
    for k in range(len(free), -1, -1):
        for chosen in itertools.combinations(free, k):
            masks.append(tuple(i in chosen or i in forced_in for i in range(n)))
    return tuple(masks)


def _split(contacts: Sequence[Contact], rows: np.ndarray) -> list[np.ndarray]:
    out, i = [], 0
    for c in contacts:
        out.append(rows[i : i + c.dim])
        i += c.dim
    return out


def solve_impulses(robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray, candidates: Sequence[Contact],
                   restitution: Sequence[float], forced_in: Sequence[int] = ()) -> ImpulseSolution | None:
    r"""The impact at (q, v-) of ``candidates`` (struck and resting contacts), with complementarity.

    For the held set H: :math:`M (v^+ - v^-) = J_H^T \Lambda` with :math:`J_H v^+` zero but for the
    normal rebound :math:`-e\,\min(n \cdot J v^-, 0)`; every held contact has :math:`\Lambda_n \ge 0`,
    every released one :math:`n \cdot J v^+ \ge -e \min(n \cdot J v^-, 0)`. Contacts without a
    normal are always held.

    Args:
        robot: The robot.
        data: Work data of ``robot.model``.
        q, v: The state just before the impact.
        candidates: The contacts (at most `MAX_CANDIDATES`).
        restitution: Newton's coefficient of each candidate, in [0, 1].
        forced_in: Candidates held whatever their impulse (contacts no complementarity decides).

    Returns:
        The solution, or None when no active set satisfies the conditions: sticking tangential rows make
        the problem an LCP only in the normal rows of the held set, and with a sticking contact that
        would have to slide (an impulse that pulls once held, a velocity into the ground once
        released) there may be none.

    Raises:
        InvalidInputError: more than `MAX_CANDIDATES` candidates.
    """
    model = robot.model
    candidates = [c.base if isinstance(c, Sliding) else c for c in candidates]  # the impact decides the modes
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    blocks = [c.jacobian(data) for c in candidates]
    before = [b @ v for b in blocks]
    vn_minus = np.array([np.nan if c.normal_row is None else float(c.normal_row @ b)
                         for c, b in zip(candidates, before, strict=True)])
    targets = [np.zeros(c.dim) if c.normal_row is None or e == 0.0
               else -e * c.normal_row * min(float(c.normal_row @ b), 0.0)
               for c, b, e in zip(candidates, before, restitution, strict=True)]
    floor = np.array([0.0 if c.normal_row is None else -e * min(vn, 0.0)
                      for c, e, vn in zip(candidates, restitution, vn_minus, strict=True)])
    always = set(forced_in) | {i for i, c in enumerate(candidates) if c.normal_row is None}
    scale_v = max(1.0, float(np.abs(v).max()))
    Minv = None
    for mask in _subsets(len(candidates), sorted(always)):
        idx = [i for i, m in enumerate(mask) if m]
        if idx:
            J = np.vstack([blocks[i] for i in idx])
            if not full_rank(robot, [candidates[i] for i in idx], J):
                continue
            v_plus = np.array(pin.impulseDynamics(model, data, q, v, J, 0.0, 0.0))
            lam = np.array(data.impulse_c)
            target = np.concatenate([targets[i] for i in idx])
            if target.any():  # Newton's rebound on top of the plastic impact (normal rows only)
                if Minv is None:
                    Minv = pin.computeMinverse(model, data, q)
                    Minv = np.triu(Minv) + np.triu(Minv, 1).T
                dL = np.linalg.solve(J @ Minv @ J.T, target)
                v_plus, lam = v_plus + Minv @ (J.T @ dL), lam + dL
        else:
            v_plus, lam = v.copy(), np.zeros(0)
        held = [candidates[i] for i in idx]
        own = dict(zip(idx, _split(held, lam), strict=True))
        scale_l = COMPLEMENTARITY_TOL * max(1e-3, float(np.abs(lam).max()) if len(lam) else 0.0)
        directions: tuple[np.ndarray | None, ...] = ()
        cone_slack = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(lam).max()) if len(lam) else 0.0)
        if any(_sliding.can_slide(candidates[i]) and candidates[i].cone_margin(own[i]) < -cone_slack for i in idx):
            if Minv is None:
                Minv = pin.computeMinverse(model, data, q)
                Minv = np.triu(Minv) + np.triu(Minv, 1).T
            slid = _sliding.impact_modes(Minv, held, [blocks[i] for i in idx], v, [targets[i] for i in idx],
                                         [own[i] for i in idx], lambda p: COMPLEMENTARITY_TOL * max(
                                             1.0, float(np.abs(p).max())))
            if slid is None:
                continue
            v_plus, impulses_h, dirs = slid
            own = dict(zip(idx, impulses_h, strict=True))
            lam = np.concatenate(impulses_h)
            scale_l = COMPLEMENTARITY_TOL * max(1e-3, float(np.abs(lam).max()))
            by_index = dict(zip(idx, dirs, strict=True))
            directions = tuple(by_index.get(i) for i in range(len(candidates)))
        vn_plus = np.array([np.nan if c.normal_row is None else float(c.normal_row @ (b @ v_plus))
                            for c, b in zip(candidates, blocks, strict=True)])
        if _complementary(candidates, mask, always, own, scale_l, vn_plus, floor - COMPLEMENTARITY_TOL * scale_v):
            impulses = tuple(own.get(i, np.zeros(c.dim)) for i, c in enumerate(candidates))
            return ImpulseSolution(mask, v_plus, impulses, vn_plus, directions)
    return None


@dataclass(frozen=True)
class ForceSolution:
    """The force LCP's solution.

    Attributes:
        held: Whether each candidate stays made, in candidate order.
        forces: Force rows (dim,) [N] of each candidate (zeros for a released one), world-aligned.
        separation: n . (J a + J' v) [m/s^2] of each candidate with a normal (nan for the others).
    """

    held: tuple[bool, ...]
    forces: tuple[np.ndarray, ...]
    separation: np.ndarray


def solve_forces(robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray,
                 tau: np.ndarray | Callable[[tuple[str, ...]], np.ndarray],
                 candidates: Sequence[Contact], forced_out: Sequence[int] = (),
                 forced_in: Sequence[int] = (), t: float | None = None) -> ForceSolution | None:
    r"""The contacts that stay made at (q, v) under torques tau: complementarity of force and acceleration.

    Held contacts: :math:`J a + \dot J v = 0` (pinocchio's ``forwardDynamics``) with
    :math:`\lambda_n \ge 0`; released ones: :math:`n \cdot (J a + \dot J v) \ge 0`.

    Args:
        robot: The robot.
        data: Work data of ``robot.model``.
        q, v: The state.
        tau: The torques (nv,), or a function of the held contacts' frames giving them (a control of the
            contacts: each set is decided with the torques that act while it is held).
        candidates: The contacts (at most `MAX_CANDIDATES`), all at rest in their rows.
        forced_out: Candidates released whatever their acceleration (a force that just crossed zero).
        forced_in: Candidates held whatever their force.
        t: The time [s] at which contacts on moving surfaces read them (`bundleimpact.hybrid.moving_contacts`).

    Returns:
        The solution, or None when no active set satisfies the conditions (a sticking contact that would
        have to slide: its normal force pulls once held, it sinks once released).

    Raises:
        InvalidInputError: more than `MAX_CANDIDATES` candidates.
    """
    model = robot.model
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    gammas = [c.drift(data, t=t) if getattr(c, "moving", False) else c.drift(data)  # type: ignore[call-arg]
              for c in candidates]  # a contact on a moving surface reads it at t (hybrid/moving_contacts.py)
    blocks = [c.jacobian(data) for c in candidates]
    pin.computeAllTerms(model, data, q, v)
    sliding = any(isinstance(c, Sliding) for c in candidates)
    normals = [_normal_row(c, t) for c in candidates]  # a turning plane's at t (hybrid/moving_contacts.py)
    always = set(forced_in) | {i for i, n in enumerate(normals) if n is None}
    scale_a = None
    for mask in _subsets(len(candidates), sorted(always - set(forced_out)), forced_out):
        idx = [i for i, m in enumerate(mask) if m]
        tau_m = tau(tuple(candidates[i].frame for i in idx)) if callable(tau) else tau
        if idx:
            J = np.vstack([blocks[i] for i in idx])
            if not full_rank(robot, [candidates[i] for i in idx], J):
                continue
            if sliding:  # Coulomb sliding rows: the non-symmetric system (`bundleimpact.hybrid._sliding`)
                a, lam, _ = _sliding.acceleration(model, data, [candidates[i] for i in idx], tau_m, v)
            else:
                a = np.array(pin.forwardDynamics(model, data, tau_m, J, np.concatenate([gammas[i] for i in idx]),
                                                 0.0))
                lam = np.array(data.lambda_c)
        else:
            a, lam = np.array(pin.aba(model, data, q, v, tau_m)), np.zeros(0)
            pin.computeAllTerms(model, data, q, v)  # aba leaves data.M incomplete for the next forwardDynamics
        held = [candidates[i] for i in idx]
        own = dict(zip(idx, _split(held, lam), strict=True))
        sep = np.array([np.nan if n is None else float(n @ (b @ a + g))
                        for n, b, g in zip(normals, blocks, gammas, strict=True)])
        if scale_a is None:
            scale_a = max(1.0, float(np.abs(a).max()))
        scale_l = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(lam).max()) if len(lam) else 0.0)
        limits = np.array([-math.inf if i in forced_out else -COMPLEMENTARITY_TOL * scale_a
                           for i in range(len(candidates))])
        if _complementary(candidates, mask, always, own, scale_l, sep, limits, normals):
            return ForceSolution(mask, tuple(own.get(i, np.zeros(c.dim)) for i, c in enumerate(candidates)), sep)
    return None


def _normal_row(c: Contact, t: float | None) -> np.ndarray | None:
    """The contact's normal row; a contact on a turning plane reads it at t (hybrid/moving_contacts.py), None
    without t."""
    if getattr(c, "turning", False):
        return None if t is None else c.normal_row_at(t)  # type: ignore[attr-defined]
    return c.normal_row


def _complementary(candidates: Sequence[Contact], mask: Sequence[bool], always: Any, own: dict[int, np.ndarray],
                   scale_l: float, gaps: np.ndarray, limits: np.ndarray,
                   normals: Sequence[np.ndarray | None] | None = None) -> bool:
    """Whether a held set is complementary: every held contact pushes (n . lambda >= -scale_l), every released
    one separates (its normal velocity or acceleration ``gaps[i] >= limits[i]``); contacts without a normal and
    those in ``always`` are not checked. ``normals``: each candidate's normal row (default its ``normal_row``;
    a turning plane's at the time, `_normal_row`)."""
    for i, c in enumerate(candidates):
        n = c.normal_row if normals is None else normals[i]
        if n is None or i in always:
            continue
        if mask[i]:
            if float(n @ own[i]) < -scale_l:
                return False
        elif gaps[i] < limits[i]:
            return False
    return True


def watched(contacts: Sequence[Contact], forces: np.ndarray) -> np.ndarray:
    """The event functions of an active contact set: each normal force, then each cone margin [N].

    From the stacked force rows ``forces``; nan where a contact has no normal (or no cone). With
    s = max(1, |f|): the normal force plus `FORCE_ZERO_TOL` s (a foot held at zero force to rounding is not a
    lift-off), the margins mu f_n - |f_t| plus `COMPLEMENTARITY_TOL` s (rounding on the cone's boundary is not a
    slip).
    """
    forces = np.asarray(forces)
    parts = _split(contacts, forces)
    scale = max(1.0, float(np.abs(forces).max()) if len(forces) else 0.0)
    return np.array([c.normal_force(f) + FORCE_ZERO_TOL * scale for c, f in zip(contacts, parts, strict=True)]
                    + [c.cone_margin(f) + COMPLEMENTARITY_TOL * scale for c, f in zip(contacts, parts, strict=True)])


def worst_cone(contacts: Sequence[Contact], forces: Sequence[np.ndarray]) -> tuple[int, float]:
    """(index, ratio) of the contact whose |f_t| / (mu f_n) is largest (-1, 0.0 when none has a cone)."""
    best, ratio = -1, 0.0
    for i, (c, f) in enumerate(zip(contacts, forces, strict=True)):
        r = c.cone_ratio(f)
        if r == r and r > ratio:  # not nan
            best, ratio = i, r
    return best, ratio

