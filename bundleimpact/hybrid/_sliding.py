r"""Coulomb sliding of a held contact: its normal row pinned, its tangential force on the cone's edge.

A held ``"point"`` or ``"planar"`` contact with normal n and Coulomb coefficient :math:`\mu` sticks (all
its rows pinned, its force inside the cone) or slides: then only its normal row is pinned,
:math:`n \cdot (J a + \gamma) = 0` with :math:`f_n \ge 0`, and the world's force on it is

.. math::
    f = f_n\,(n - \mu\,s), \qquad s = v_t / |v_t|,

s the unit slip direction (of the tangential velocity :math:`v_t = J v - (n \cdot J v)\,n`). With a
held set of sticking contacts S (rows :math:`J_S`, drift :math:`\gamma_S`) and sliding ones L,

.. math::
    M a = \tau - b + W \lambda, \qquad C a + c = 0, \qquad
    W = [J_S^T,\; J_i^T (n_i - \mu_i s_i)], \quad C = [J_S;\; n_i^T J_i], \quad c = [\gamma_S;\; n_i \cdot \gamma_i],

so :math:`\lambda = -(C M^{-1} W)^{-1} (C a_0 + c)` and :math:`a = a_0 + M^{-1} W \lambda` with
:math:`a_0 = M^{-1} (\tau - b)`. The force is not along the constraint (:math:`W \ne C^T`): the
Delassus matrix :math:`C M^{-1} W` is not symmetric, and where it is singular or gives a pulling
normal force whatever the mode (Painlevé's paradox) no sliding solution exists. Every rigid-body
quantity is pinocchio's: M, b, J and :math:`\gamma` from one ``pin.computeAllTerms`` pass,
:math:`M^{-1}` applied by its sparse Cholesky factor (``pin.cholesky.decompose`` / ``solve``).

At an impact the same rows hold for the impulse (Moreau's plastic impact law with Coulomb
friction on the post-impact velocity): a sticking contact ends with :math:`J v^+` = its target
(zero but for Newton's normal rebound), a sliding one with its normal row at the target and its
impulse :math:`p_n (n - \mu s)`, s the direction of its post-impact tangential velocity,
:math:`p_n \ge 0`. `impact_modes` finds the modes by an active-set iteration (a sticking impulse
outside the cone slides; a sliding contact whose tangential velocity would reverse sticks; s the
fixed point of the direction) and the caller checks every condition of the result.

Flat contacts (soles: 6 rows, a wrench) do not slide here: a sliding sole's friction is a
distributed force over its area, with a torque about the normal that depends on the pressure
distribution, which a rigid 6D contact does not model. They keep stopping the run ("slipping"), and so
do contacts on moving surfaces (`bundleimpact.hybrid.moving_contacts`): their slip relative to the
surface is not modelled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from bundleimpact.hybrid.contacts import Contact
from bundleimpact.tolerances import COMPLEMENTARITY_TOL, NORM_TOL, SLIP_SPEED_TOL

SLIDING_KINDS = ("point", "planar")
"""The contact kinds that can slide (a flat sole's friction torque is not modelled)."""

_MODE_ITERATIONS = 60
"""Most iterations of the impact's active set on the friction modes and slip directions."""


def can_slide(c: Contact) -> bool:
    """Whether contact c can slide: a point or planar `Contact` with the world (not one on a moving surface, whose
    slip relative to the surface is not modelled) with a unit normal in its rows and a finite mu."""
    return (type(c) is Contact and c.kind in SLIDING_KINDS and c.normal_row is not None and c.friction is not None
            and abs(math.sqrt(float(c.normal_row @ c.normal_row)) - 1.0) <= NORM_TOL)


def normal_of(c: Contact) -> np.ndarray:
    """The normal row (dim,) of a contact with a normal (of a `Sliding`'s base contact)."""
    n = c.base.normal_row if isinstance(c, Sliding) else c.normal_row
    if n is None:
        raise ValueError(f"contact {c.frame!r} has no normal")
    return n


def tangential(c: Contact, u: np.ndarray) -> np.ndarray:
    """The part of rows u (c.dim,) of contact c tangent to its normal."""
    n = normal_of(c)
    return u - float(n @ u) * n


class Sliding(Contact):
    """Contact ``base`` held sliding: its normal row pinned, the force f_n (n - mu s) on its rows.

    To the flow it is a one-row contact (`jacobian`, `drift`, `residual` are the normal row's, its
    "force" the normal force f_n); `full_jacobian` and `force_rows` give the base contact's rows.

    Args:
        base: The contact (``can_slide``).
        direction: The slip direction (base.dim,) in the base's rows, tangent to the normal (normalised here).
    """

    slides = True

    def __init__(self, base: Contact, direction: np.ndarray) -> None:  # noqa: D107 - documented on the class
        base = base.base if isinstance(base, Sliding) else base
        self.base: Contact = base
        self._n = normal_of(base)
        self.robot, self.frame, self.kind, self.frame_id = base.robot, base.frame, base.kind, base.frame_id
        self.friction, self.normal = base.friction, base.normal
        self.rows = base.rows
        self.dim = 1
        self.normal_row = np.ones(1)
        self._force_rows = [0]
        s = tangential(base, np.asarray(direction, dtype=float))
        self.reference = s / float(np.linalg.norm(s))
        """The slip direction held where the slip speed is below SLIP_SPEED_TOL (the onset's, then each step's)."""
        self.underway = False
        """Whether the slip speed exceeded SLIP_SPEED_TOL at a step's start since the contact started to slide."""

    def __repr__(self) -> str:
        return f"Sliding({self.frame!r}, direction={np.round(self.reference, 6).tolist()})"

    @property
    def mu(self) -> float:
        """The Coulomb coefficient."""
        assert self.friction is not None
        return self.friction

    def direction(self, u: np.ndarray) -> np.ndarray:
        """The slip direction s (dim,) at the contact's rows velocity u = J v: v_t / |v_t|, or `reference` where
        |v_t| <= SLIP_SPEED_TOL or v_t turns against `reference` (a slip stopping within a step keeps its force
        direction until the stop is located)."""
        ut = tangential(self.base, u)
        speed = float(np.linalg.norm(ut))
        if speed > SLIP_SPEED_TOL and float(ut @ self.reference) > 0.0:
            return ut / speed
        return self.reference

    def force_direction(self, u: np.ndarray) -> np.ndarray:
        """n - mu s (dim,): the base rows of the force per unit normal force."""
        return self._n - self.mu * self.direction(u)

    def slip(self, u: np.ndarray) -> float:
        """The stop event's function [m/s] (> 0 while sliding on): v_t . reference, plus SLIP_SPEED_TOL until the
        contact is `underway` (below that its slip is at rounding level)."""
        return float(tangential(self.base, u) @ self.reference) + (0.0 if self.underway else SLIP_SPEED_TOL)

    def normal_force(self, force: np.ndarray) -> float:
        """f_n [N] (the one row)."""
        return float(force[0])

    def tangential_force(self, force: np.ndarray) -> float:
        """mu |f_n| [N]: on the cone's edge."""
        return self.mu * abs(float(force[0]))

    def cone_margin(self, force: np.ndarray) -> float:
        """nan: a sliding contact is on its cone's edge by construction (its events are lift-off and stop)."""
        return math.nan

    def cone_ratio(self, force: np.ndarray) -> float:
        """nan (see `cone_margin`)."""
        return math.nan

    def world_wrench(self, force: np.ndarray) -> np.ndarray:
        """The world's force f_n (n - mu s) at the held reference direction, as [linear; angular] (6,)."""
        return self.base.world_wrench(float(force[0]) * (self._n - self.mu * self.reference))

    def full_jacobian(self, data: pin.Data) -> np.ndarray:
        """The base contact's rows of the frame Jacobian (base.dim, nv)."""
        return self.base.jacobian(data)

    def jacobian(self, data: pin.Data) -> np.ndarray:
        """The normal row n^T J (1, nv)."""
        return self._n.dot(self.base.jacobian(data))[None, :]

    def drift(self, data: pin.Data) -> np.ndarray:
        """n . (dJ v) (1,)."""
        return np.array([float(self.base.normal_row @ self.base.drift(data))])

    def residual(self, data: pin.Data, anchor: pin.SE3) -> np.ndarray:
        """The normal distance from the anchor's plane (1,) [m]."""
        return np.array([float(self.base.normal_row @ self.base.residual(data, anchor))])


def is_sliding(c: object) -> bool:
    """Whether c is a `Sliding` contact."""
    return isinstance(c, Sliding)


def _rows(contacts: Sequence[Contact], blocks: Sequence[np.ndarray], v: np.ndarray,
          directions: Sequence[np.ndarray | None] | None = None) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(C, W, d): the constraint rows (m, nv), the force columns (nv, m) and each sliding contact's n - mu s.

    ``blocks`` are the base rows J_i of each contact; a contact slides with direction ``directions[i]`` (or
    its own for a `Sliding` when ``directions`` is None) and sticks where it is None.
    """
    C, W, d = [], [], []
    for i, (c, J) in enumerate(zip(contacts, blocks, strict=True)):
        s = directions[i] if directions is not None else None
        if directions is None and isinstance(c, Sliding):
            s = c.direction(J.dot(v))
        if s is None:
            C.append(J)
            W.append(J)
            d.append(np.zeros(0))
        else:
            base = c.base if isinstance(c, Sliding) else c
            di = normal_of(base) - float(base.friction or 0.0) * s
            C.append(normal_of(base).dot(J)[None, :])
            W.append(di.dot(J)[None, :])
            d.append(di)
    return np.vstack(C), np.vstack(W).T, d


def expand(contacts: Sequence[Contact], lam: np.ndarray, d: Sequence[np.ndarray],
           directions: Sequence[np.ndarray | None] | None = None) -> list[np.ndarray]:
    """Each contact's force (or impulse) in its base rows from the solved multipliers: a sticking contact's rows,
    a sliding one's f_n (n - mu s)."""
    out, i = [], 0
    for k, c in enumerate(contacts):
        slides = isinstance(c, Sliding) if directions is None else directions[k] is not None
        if slides:
            out.append(float(lam[i]) * d[k])
            i += 1
        else:
            out.append(np.array(lam[i : i + c.dim]))
            i += c.dim
    return out


def base_jacobians(contacts: Sequence[Contact], data: pin.Data) -> list[np.ndarray]:
    """The base rows J_i of each contact (a `Sliding`'s full rows); needs its Jacobians on ``data``."""
    return [c.full_jacobian(data) if isinstance(c, Sliding) else c.jacobian(data) for c in contacts]


def base_drifts(contacts: Sequence[Contact], data: pin.Data) -> list[np.ndarray]:
    """The base rows of dJ v of each contact; needs ``forwardKinematics(q, v, 0)`` on ``data``."""
    return [c.base.drift(data) if isinstance(c, Sliding) else c.drift(data) for c in contacts]


def acceleration(model: pin.Model, data: pin.Data, contacts: Sequence[Contact], tau: np.ndarray,
                 v: np.ndarray, directions: Sequence[np.ndarray | None] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(a, lambda, forces) of the held set ``contacts`` (sticking `Contact` and `Sliding`); ``data`` holds
    ``pin.computeAllTerms`` at (q, v). lambda are the flow's rows (a sliding contact's one row: f_n), ``forces``
    each contact's base rows. A singular Delassus matrix (Painlevé) gives nan.

    ``directions`` overrides the modes: None entries stick, vectors slide in that direction.
    """
    blocks = base_jacobians(contacts, data)
    drifts = base_drifts(contacts, data)
    C, W, d = _rows(contacts, blocks, v, directions)
    c = np.concatenate([g if (directions is None and not isinstance(k, Sliding)) or
                        (directions is not None and directions[i] is None)
                        else np.array([float((k.base if isinstance(k, Sliding) else k).normal_row @ g)])
                        for i, (k, g) in enumerate(zip(contacts, drifts, strict=True))])
    pin.cholesky.decompose(model, data)
    a0 = pin.cholesky.solve(model, data, tau - data.nle)
    MW = np.column_stack([pin.cholesky.solve(model, data, w) for w in W.T])
    try:
        lam = np.linalg.solve(C.dot(MW), -(C.dot(a0) + c))
    except np.linalg.LinAlgError:
        lam = np.full(C.shape[0], math.nan)
    return a0 + MW.dot(lam), lam, expand(contacts, lam, d, directions)


def painleve(model: pin.Model, data: pin.Data, contacts: Sequence[Contact], v: np.ndarray) -> float:
    """The smallest real part of the eigenvalues of the sliding Delassus matrix C M^-1 W [1/kg] of the held set
    (``data`` after ``computeAllTerms``): <= 0 is Painlevé's case (no unique sliding motion)."""
    blocks = base_jacobians(contacts, data)
    C, W, _ = _rows(contacts, blocks, v)
    pin.cholesky.decompose(model, data)
    MW = np.column_stack([pin.cholesky.solve(model, data, w) for w in W.T])
    return float(np.linalg.eigvals(C.dot(MW)).real.min())


_ONSET_ANGLES = 48
"""Trial slip directions around a point contact's tangent plane when its onset direction is searched."""


def onset_direction(model: pin.Model, data: pin.Data, contacts: Sequence[Contact], k: int, tau: np.ndarray,
                    q: np.ndarray, v: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    r"""The sliding-consistent slip direction of held contact k starting to slide at (q, v) (slip speed 0).

    The point starts to move along its tangential acceleration :math:`a_t(s)` (with contact k sliding in
    direction s), and friction opposes that motion: s must satisfy :math:`a_t(s) = \alpha s`, :math:`\alpha
    \ge 0`. Where :math:`a_t(\text{guess})` is at rounding level (the onset's instant itself, the sticking
    force on the cone's edge) the guess is kept. Otherwise, on a planar contact's line the two directions are
    tried; on a point contact's plane, s = (cos phi, sin phi) and the roots of :math:`a_t(s) \cdot s_\perp` are
    bracketed on `_ONSET_ANGLES` angles and refined by Brent's method; the root with :math:`\alpha \ge 0`
    nearest the guess is taken.

    Returns:
        (s, the forces of contact k in its base rows, alpha = a_t . s [m/s^2]; alpha < 0: no direction is
        consistent).
    """
    ck = contacts[k]
    base = ck.base if isinstance(ck, Sliding) else ck
    mode = list(contacts)
    pin.computeAllTerms(model, data, q, v)
    J, gamma = base.jacobian(data), base.drift(data)

    def at_of(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        mode[k] = Sliding(base, s)
        a, _lam, forces = acceleration(model, data, mode, tau, v)
        return tangential(base, J.dot(a) + gamma), forces[k], max(1.0, float(np.abs(a).max()))

    guess = tangential(base, np.asarray(guess, dtype=float))
    guess = guess / float(np.linalg.norm(guess))
    at, f, scale = at_of(guess)
    if not np.isfinite(at).all() or float(np.linalg.norm(at)) <= COMPLEMENTARITY_TOL * scale:
        return guess, f, 0.0 if np.isfinite(at).all() else math.nan
    n = np.asarray(base.normal_row, dtype=float)
    found: list[tuple[float, np.ndarray]] = []  # (closeness to the guess, s)
    if len(n) == 2:  # a planar contact: its tangent is a line
        for s in (guess, -guess):
            found.append((float(s @ guess), s))
    else:
        other = np.cross(n, guess)  # s(phi) = cos phi guess + sin phi (n x guess): phi = 0 is the guess

        def direction(phi: float) -> np.ndarray:
            return math.cos(phi) * guess + math.sin(phi) * other

        def perp(phi: float) -> float:
            return float(at_of(direction(phi))[0] @ (-math.sin(phi) * guess + math.cos(phi) * other))

        tol = COMPLEMENTARITY_TOL * scale
        g0 = perp(0.0)
        if abs(g0) <= tol:
            found.append((1.0, guess))
        phis = np.linspace(0.0, 2.0 * math.pi, _ONSET_ANGLES + 1)
        values = [g0] + [perp(float(x)) for x in phis[1:-1]] + [g0]  # the circle closes on the guess
        for lo, hi, g_lo, g_hi in zip(phis[:-1], phis[1:], values[:-1], values[1:], strict=True):
            if abs(g_lo) > tol and abs(g_hi) > tol and g_lo * g_hi < 0.0:
                s = direction(brentq(perp, float(lo), float(hi), xtol=1e-14, maxiter=100))
                found.append((float(s @ guess), s))
            elif abs(g_hi) <= tol and hi < phis[-1]:
                found.append((float(direction(float(hi)) @ guess), direction(float(hi))))
    best: tuple[np.ndarray, np.ndarray, float] | None = None
    for _, s in sorted(found, key=lambda x: -x[0]):
        at, f, scale = at_of(s)
        alpha = float(at @ s)
        if alpha >= -COMPLEMENTARITY_TOL * scale:
            return s, f, alpha
        if best is None or alpha > best[2]:
            best = (s, f, alpha)
    return best if best is not None else (guess, f, -math.inf)


def _disk(z: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The projection of z onto the disk |x| <= radius of its plane (radius clipped at 0), with its derivatives
    in z (a matrix) and in the radius (a vector)."""
    r = max(radius, 0.0)
    norm = float(np.linalg.norm(z))
    if norm <= r:
        return z, np.eye(len(z)), np.zeros(len(z))
    u = z / norm
    return r * u, (r / norm) * (np.eye(len(z)) - np.outer(u, u)), u if radius > 0.0 else np.zeros(len(z))


_SWEEPS = 2000
"""Most projected Gauss-Seidel sweeps of a frictional impact where Newton's method alone does not converge."""


def _newton(residual: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], p: np.ndarray,
            tol: float) -> np.ndarray | None:
    """Semismooth Newton with a backtracking line search on |F| from p: the root (|F| <= tol), or None."""
    F, D = residual(p)
    for _ in range(_MODE_ITERATIONS):
        norm = float(np.linalg.norm(F))
        if norm <= tol:
            return p
        try:
            dp = np.linalg.solve(D, -F)
        except np.linalg.LinAlgError:
            dp = np.linalg.lstsq(D, -F, rcond=None)[0]
        step = 1.0
        while step > 1e-10:
            F_new, D_new = residual(p + step * dp)
            if float(np.linalg.norm(F_new)) < (1.0 - 1e-4 * step) * norm:
                break
            step *= 0.5
        else:
            return None
        p, F, D = p + step * dp, F_new, D_new
    return p if float(np.linalg.norm(F)) <= tol else None


def impact_modes(Minv: np.ndarray, contacts: Sequence[Contact], blocks: Sequence[np.ndarray], v: np.ndarray,
                 targets: Sequence[np.ndarray], stick: Sequence[np.ndarray],
                 slack: Callable[[np.ndarray], float]) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray | None]] \
        | None:
    r"""Moreau's plastic impact with Coulomb friction over a held set: (v+, impulses in base rows, directions).

    The exact nonlinear complementarity problem in Alart and Curnier's form, solved by a semismooth
    Newton method with a backtracking line search from the sticking impulses ``stick``. With
    :math:`V = J v^- + G p` (:math:`G = J M^{-1} J^T`, ``Minv`` = M^-1) each contact that can slide has

    .. math::
        n \cdot V = n \cdot r, \qquad p_t = \Pi_{|x| \le \mu p_n}(p_t - \rho\, V_t),

    (r its target: zero but for Newton's normal rebound; :math:`\rho` = 1 / its Delassus diagonal), which
    holds exactly when :math:`V_t = 0, |p_t| \le \mu p_n` (stick) or :math:`|p_t| = \mu p_n`,
    :math:`p_t = -\mu p_n V_t / |V_t|` (slide); the others keep all rows at their target. The normal
    impulses' signs are the caller's complementarity. Returns None where Newton's method does not converge.

    Returns:
        (v+, each contact's impulse in its rows, each one's slip direction after the impact: v_t+ / |v_t+| for a
        contact sliding at more than SLIP_SPEED_TOL, else None).
    """
    sizes = [c.dim for c in contacts]
    starts = np.cumsum([0] + sizes)
    J = np.vstack(list(blocks))
    MJ = Minv.dot(J.T)
    G = J.dot(MJ)
    V0 = J.dot(v)
    r = np.concatenate(list(targets))
    p = np.concatenate([np.asarray(x, dtype=float) for x in stick])
    m = len(p)
    frictional = [can_slide(c) for c in contacts]
    normals = [np.asarray(c.normal_row, dtype=float) if f else np.zeros(0) for c, f in zip(contacts, frictional,
                                                                                           strict=True)]
    mus = [float(c.friction) if f and c.friction is not None else 0.0 for c, f in zip(contacts, frictional,
                                                                                      strict=True)]
    rho = [1.0 / max(float(np.trace(G[a:b, a:b])) / (b - a), 1e-300) for a, b in zip(starts[:-1], starts[1:],
                                                                                   strict=True)]

    def residual(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        V = V0 + G.dot(p)
        F, D = np.empty(m), np.zeros((m, m))
        for i in range(len(contacts)):
            a, b = starts[i], starts[i + 1]
            if not frictional[i]:
                F[a:b] = V[a:b] - r[a:b]
                D[a:b] = G[a:b]
                continue
            n = normals[i]
            P = np.eye(b - a) - np.outer(n, n)
            pn, pt = float(n @ p[a:b]), P.dot(p[a:b])
            z = pt - rho[i] * P.dot(V[a:b])
            proj, dz, dr = _disk(z, mus[i] * pn)
            F[a:b] = n * float(n @ (V[a:b] - r[a:b])) + pt - proj
            D[a:b] = np.outer(n, n.dot(G[a:b]))  # d(n . V)/dp
            D[a:b, a:b] += P - dz.dot(P) - mus[i] * np.outer(dr, n)
            D[a:b] += rho[i] * dz.dot(P).dot(G[a:b])
        return F, D

    scale = max(1.0, float(np.abs(p).max()), float(np.abs(V0).max()))
    solved = _newton(residual, p, COMPLEMENTARITY_TOL * 1e-3 * scale)
    if solved is None:  # from where projected Gauss-Seidel sweeps lead (robust, linear), then Newton again
        for _ in range(_SWEEPS):
            previous = p.copy()
            for i in range(len(contacts)):
                a, b = starts[i], starts[i + 1]
                Gi = G[a:b, a:b]
                Vi = V0[a:b] + G[a:b].dot(p)
                if not frictional[i]:
                    p[a:b] -= np.linalg.solve(Gi, Vi - r[a:b])
                    continue
                n = normals[i]
                P = np.eye(b - a) - np.outer(n, n)
                p[a:b] -= n * float(n @ (Vi - r[a:b])) / float(n @ Gi @ n)
                Vi = V0[a:b] + G[a:b].dot(p)
                z = P.dot(p[a:b]) - P.dot(Vi) / float(np.linalg.eigvalsh(P @ Gi @ P).max())
                p[a:b] = n * float(n @ p[a:b]) + _disk(z, mus[i] * float(n @ p[a:b]))[0]
            if float(np.abs(p - previous).max()) <= COMPLEMENTARITY_TOL * 1e-3 * scale:
                break
        solved = _newton(residual, p, COMPLEMENTARITY_TOL * 1e-3 * scale)
        if solved is None:
            return None
    p = solved
    v_plus = v + MJ.dot(p)
    impulses = [p[a:b].copy() for a, b in zip(starts[:-1], starts[1:], strict=True)]
    directions: list[np.ndarray | None] = []
    for i, c in enumerate(contacts):
        ut = tangential(c, blocks[i].dot(v_plus)) if frictional[i] else np.zeros(0)
        speed = float(np.linalg.norm(ut)) if len(ut) else 0.0
        directions.append(ut / speed if speed > SLIP_SPEED_TOL else None)
    return v_plus, impulses, directions
