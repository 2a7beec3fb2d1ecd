r"""The paper's classification of an impact surface on a principal bundle (its section 5).

For a bundle :math:`\pi: Q \to Q/G` with vertical space :math:`\mathcal V = \mathrm{span}\,\Xi`
and a guard :math:`S = \{h = 0\}` with metric normal :math:`n = M^{-1} dh^T`
(so :math:`(TS)^\perp = \mathrm{span}\, n`):

- **vertical** (:math:`S = \pi^{-1}(\Sigma)`): :math:`dh(\xi_Q) = 0` for every
  :math:`\xi`, i.e. n is horizontal; residual :math:`|{\rm ver}\,n|_M / |n|_M`;
- **G-invariant**: :math:`h(g\cdot q) = 0` for q on S and sampled g (Lemma 1);
- **horizontal**: :math:`(TS)^\perp \subset \mathcal V`, i.e. n is vertical;
  residual :math:`|{\rm hor}\,n|_M / |n|_M` (the two residuals are the sine and
  cosine of one angle, so a surface is never both);
- **interior** = vertical; **exterior**: :math:`\pi(S) = Q/G`, checked by
  searching the G-orbits of sampled shapes for a zero of h;
- the **connection** across the impact :math:`\Delta` at sampled states of
  :math:`TQ|_S`: preserved (:math:`\mathcal A\circ\Delta = \mathcal A`),
  reversed (:math:`= -\mathcal A`) or changed, and whether
  :math:`T\pi\circ\Delta = T\pi` (:math:`v^+ - v^-` vertical).

Every verdict comes with the residual it was decided on.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from bundleimpact import _inputs as inputs
from bundleimpact.bundle import Bundle
from bundleimpact.errors import GuardError, InvalidInputError
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.impacts import ContactImpact, ElasticImpact, ImpactMap
from bundleimpact.robot import Robot
from bundleimpact.tolerances import GRADIENT_TOL, VERDICT_TOL


@dataclass(frozen=True)
class Classification:
    """The verdicts on one guard of one bundle, with the residuals they rest on.

    Attributes:
        guard: The guard's name.
        group: The group's generator names.
        vertical: S is vertical (dh(xi_Q) = 0): an interior impact surface.
        vertical_residual: max over samples of |ver n|_M / |n|_M.
        invariant: h(g.q) = 0 for sampled q on S and g in G.
        invariance_residual: max |h(exp(xi).q)| / (|n|_M |xi_Q|_M) for sampled q on S and random xi,
            normalised as ``vertical_residual`` is (the first-order term of one is the other).
        horizontal: (TS)^perp lies in the vertical space.
        horizontal_residual: max over samples of |hor n|_M / |n|_M.
        interior: Same as ``vertical`` (the paper's definition).
        exterior: pi(S) is the whole shape space: every sampled G-orbit (robot.q0's first) meets S.
        exterior_fraction: Fraction of sampled orbits found to meet S.
        connection: "preserved", "reversed" or "changed" across the impact.
        preserved_residual: max |A(v+) - A(v-)| / |A(v-)|.
        reversed_residual: max |A(v+) + A(v-)| / |A(v-)|.
        connection_factor: least-squares c in A(v+) = c A(v-) (nan when no single c fits to ``tol``).
        shape_kept: T pi o Delta = T pi: v+ - v- is vertical.
        shape_residual: max |hor(v+ - v-)|_M / |v+ - v-|_M.
        impact: repr of the impact map used.
        samples: Number of points of S sampled.
        tol: The tolerance the verdicts used.
    """

    guard: str
    group: tuple[str, ...]
    vertical: bool
    vertical_residual: float
    invariant: bool
    invariance_residual: float
    horizontal: bool
    horizontal_residual: float
    interior: bool
    exterior: bool
    exterior_fraction: float
    connection: str
    preserved_residual: float
    reversed_residual: float
    connection_factor: float
    shape_kept: bool
    shape_residual: float
    impact: str
    samples: int
    tol: float

    def as_dict(self) -> dict:
        """The report as plain Python types (for JSON)."""
        out = asdict(self)
        out["group"] = list(self.group)
        return out


def classify(
    bundle: Bundle,
    guard: Guard,
    *,
    impact: ImpactMap | None = None,
    samples: int = 8,
    orbit_samples: int = 12,
    seed: int = 0,
    tol: float = VERDICT_TOL,
    t: float | None = None,
) -> Classification:
    """Classify ``guard`` on ``bundle`` at points of S sampled from random configurations.

    Args:
        bundle: The principal bundle (robot and group).
        guard: The impact surface; must be on the same robot.
        impact: The impact map; the elastic corner-condition map on ``guard`` by default. An impact map
            on another robot is refused; for a frame guard (`FrameGuard`, `MovingPlane`) a `ContactImpact`
            must strike the guard's frame (among others, for simultaneous strikes).
        samples: Points of S (random configurations projected onto S) to test at (>= 1).
        orbit_samples: Shapes whose G-orbit is searched for S (exterior test; robot.q0 first, then random) (>= 1).
        seed: Seed of every random draw (>= 0).
        tol: Residual below which a property holds, in (0, 1).
        t: For a moving guard (`bundleimpact.hybrid.moving.MovingGuard`), the time [s] at which its
            surface S_t and its impact (restitution on the relative velocity, ``guard.impact()`` by
            default) are classified: the paper's definitions at that t. Refused for a fixed guard.

    Returns:
        The `Classification`.

    Raises:
        InvalidInputError: guard, impact and bundle are not on one robot, a `ContactImpact` that does not
            strike a frame guard's frame, or an option out of range.
        GuardError: no point of S could be found.
    """
    if not isinstance(bundle, Bundle):
        raise InvalidInputError(f"bundle must be a Bundle, got {type(bundle).__name__}")
    if not isinstance(guard, Guard):
        raise InvalidInputError(f"guard must be a Guard, got {type(guard).__name__}")
    if impact is not None and not callable(impact):
        raise InvalidInputError(f"impact must be an ImpactMap (or None), got {type(impact).__name__}")
    samples = inputs.count(samples, "samples")
    orbit_samples = inputs.count(orbit_samples, "orbit_samples")
    seed = inputs.count(seed, "seed", minimum=0)
    tol = inputs.real(tol, "tol", low=0.0, high=1.0, low_open=True, high_open=True)
    if guard.moving != (t is not None):
        raise InvalidInputError(f"guard {guard.name!r} moves: classify it at a time t" if guard.moving
                                else f"t is for moving guards only; {guard.name!r} is fixed")
    frame = getattr(guard, "frame", None)  # a frame guard's (read before a moving one is frozen at t)
    if guard.moving:  # the slice S_t and the impact map at t
        t = inputs.real(t, "t")
        impact = impact if impact is not None else guard.impact()  # type: ignore[attr-defined]
        impact = impact.at(t) if getattr(impact, "moving", False) else impact  # type: ignore[union-attr]
        guard = guard.at(t)
    robot = bundle.robot
    if guard.robot is not robot:
        raise InvalidInputError("guard and bundle must be built on the same robot")
    if impact is not None:
        _check_impact(impact, guard, frame, bundle)
    impact = impact if impact is not None else ElasticImpact(guard)
    rng = np.random.default_rng(seed)
    points = _points_on(guard, rng, samples)

    ver_res = hor_res = inv_res = pres = rres = shape_res = 0.0
    a_minus, a_plus = [], []
    for q in points:
        dh = guard.checked_gradient(q)
        M = bundle.mass_matrix(q)
        try:
            n = np.linalg.solve(M, dh)
        except np.linalg.LinAlgError as exc:
            why = ("by design (a textbook point-mass limit)" if getattr(robot, "singular_mass", False)
                   else "(massless joints?)")
            raise InvalidInputError(
                f"{robot.name}'s mass matrix is singular {why}: the metric normal M^-1 dh is undefined"
            ) from exc
        n_norm = math.sqrt(float(dh @ n))
        ver_n = bundle.vertical(q, n)
        ver_res = max(ver_res, _mnorm(M, ver_n) / n_norm)
        hor_res = max(hor_res, _mnorm(M, n - ver_n) / n_norm)
        X = bundle.generators(q)
        for _ in range(3):  # |h(exp(xi) q)| / (|n|_M |xi_Q|_M): the finite form of the vertical residual
            xi = rng.normal(size=bundle.dim)
            xi_norm = _mnorm(M, X @ xi)
            if xi_norm > 0.0:
                inv_res = max(inv_res, abs(guard.value(bundle.group.act(xi, q))) / (n_norm * xi_norm))
        v = rng.normal(size=robot.model.nv)
        if dh @ v > 0:
            v = -v
        v_plus = impact(q, v)
        am, ap = bundle.connection(q, v), bundle.connection(q, v_plus)
        scale = max(float(np.linalg.norm(am)), 1e-300)
        pres = max(pres, float(np.linalg.norm(ap - am)) / scale)
        rres = max(rres, float(np.linalg.norm(ap + am)) / scale)
        jump = v_plus - v
        jump_norm = _mnorm(M, jump)
        if jump_norm > 0:
            shape_res = max(shape_res, _mnorm(M, bundle.horizontal(q, jump)) / jump_norm)
        a_minus.append(am)
        a_plus.append(ap)

    verdict = "preserved" if pres <= tol else "reversed" if rres <= tol else "changed"
    am_all, ap_all = np.concatenate(a_minus), np.concatenate(a_plus)
    c = float(am_all @ ap_all / (am_all @ am_all))
    factor = c if np.linalg.norm(ap_all - c * am_all) <= tol * np.linalg.norm(am_all) else math.nan  # as verdicts
    fraction = _exterior_fraction(bundle, guard, rng, orbit_samples)
    vertical = ver_res <= tol
    return Classification(
        guard=guard.name,
        group=bundle.group.names,
        vertical=vertical,
        vertical_residual=ver_res,
        invariant=inv_res <= tol,
        invariance_residual=inv_res,
        horizontal=hor_res <= tol,
        horizontal_residual=hor_res,
        interior=vertical,
        exterior=fraction == 1.0,
        exterior_fraction=fraction,
        connection=verdict,
        preserved_residual=pres,
        reversed_residual=rres,
        connection_factor=factor,
        shape_kept=shape_res <= tol,
        shape_residual=shape_res,
        impact=repr(impact),
        samples=len(points),
        tol=tol,
    )


def _check_impact(impact: ImpactMap, guard: Guard, frame: str | None, bundle: Bundle) -> None:
    """Refuse an impact map of another robot, or a contact impact that does not strike the frame of ``guard``.

    Raises:
        InvalidInputError: the mismatch, named.
    """
    robot, own = bundle.robot, getattr(impact, "robot", None)
    if isinstance(own, Robot) and own is not robot:
        other = own.name if own.name != robot.name else f"another {own.name} (loaded again)"
        raise InvalidInputError(f"impact {impact!r} is built on {other}, the bundle on {robot.name}: build the impact "
                                "on the bundle's robot")
    if frame is not None and isinstance(impact, ContactImpact) and frame not in impact.frames:
        raise InvalidInputError(f"impact {impact!r} strikes {', '.join(map(repr, impact.frames))}, not {frame!r}, the "
                                f"frame of guard {guard.name!r}: the impact of a strike of {frame!r} must include it "
                                f"(ContactImpact(robot, [{frame!r}, ...]))")


def _mnorm(M: np.ndarray, w: np.ndarray) -> float:
    return math.sqrt(max(float(w @ M @ w), 0.0))


def _points_on(guard: Guard, rng: np.random.Generator, samples: int) -> list[np.ndarray]:
    """Random configurations projected onto S (those that converge)."""
    robot = guard.robot
    points: list[np.ndarray] = []
    for _ in range(20 * samples):
        try:
            q = guard.project(robot.random_configuration(rng))
        except GuardError:
            continue
        if np.linalg.norm(guard.gradient(q)) > GRADIENT_TOL:
            points.append(q)
        if len(points) == samples:
            return points
    raise GuardError(f"could not find {samples} points on guard {guard.name!r} from random configurations")


def _exterior_fraction(bundle: Bundle, guard: Guard, rng: np.random.Generator, shapes: int) -> float:
    r"""Fraction of shapes whose G-orbit meets S: the robot's reference configuration ``robot.q0``, then random ones.

    Along rays :math:`t \mapsto h(\exp(t\xi)\cdot q)` for the basis directions and
    random combinations, over :math:`|t| \le \pi` for periodic directions and on
    a geometric grid out to :math:`10^3` otherwise, a sign change or a zero of h
    means the orbit meets S. A non-periodic ray is first tried at the Newton step
    :math:`t_1 = -h / (dh\,\xi_Q)` and just beyond it (1.01 t_1, 2 t_1), so a
    surface that is affine along the orbit is found at any distance (a rail's stop
    a kilometre away).
    """
    group, robot = bundle.group, bundle.robot
    k = group.dim
    periodic = np.array(group.periodic)
    far = np.geomspace(1e-3, 1e3, 40)
    near = np.linspace(-math.pi, math.pi, 73)
    hits = 0
    for n in range(shapes):
        q = robot.check_q(robot.q0) if n == 0 else robot.random_configuration(rng)  # the robot's own pose first: a
        h0 = guard.value(q)  # verdict of sampled orbits never misses the orbit of the configuration it is asked about
        directions = list(np.eye(k)) + [rng.normal(size=k) for _ in range(2 * k + 2)]
        found = h0 == 0.0
        for xi in directions:
            if found:
                break
            xi = xi / np.linalg.norm(xi)
            if periodic[xi != 0].all():  # exp(t xi) has period 2 pi / |rate|: search one period
                rate = float(np.abs(np.concatenate([group.base_basis[3:] @ xi, group.joint_basis @ xi])).max())
                ts = near / rate
            else:
                slope = float(guard.gradient(q) @ (group.generators(q) @ xi))
                newton = -h0 / slope if slope != 0.0 and math.isfinite(slope) else 0.0
                ts = np.concatenate([newton * np.array([1.0, 1.01, 2.0]), -far[::-1], far])
            for t in ts:
                if h0 * guard.value(group.act(t * xi, q)) <= 0.0:
                    found = True
                    break
        hits += found
    return hits / shapes
