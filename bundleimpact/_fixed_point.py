r"""Fixed points of return maps: one Newton, one multiplier computation, one pseudo-arclength continuation.

Every periodic-orbit search of the package runs here: `bundleimpact.find_periodic_orbit` and
`bundleimpact.continue_periodic_orbit` (any hybrid system, section coordinates re-centred at each iterate),
`bundleimpact.gait.find_limit_cycle` and `bundleimpact.gait.continue_gait` (a walker's shape coordinates,
the exact DP of `bundleimpact.gait.poincare_jacobian`). A problem gives its return map through a small
protocol; the algorithms below never see a robot.

**Newton** (`newton`, on a `ReturnMap`): at the iterate's chart :math:`F = P(0) - 0`, stop when
:math:`|F| \le` tol, else solve :math:`(DP - I)\,\delta x = -F` (least squares: a conserved quantity's
exact multiplier 1 leaves a family of orbits, and the minimum-norm step lands on one of them) and lift
:math:`\delta x` to the next iterate. With the exact DP it converges quadratically.

**Multipliers** (`multipliers`): the eigenvalues of DP on the section, by decreasing modulus (a stable sort:
a complex pair keeps numpy's order).

**Continuation** (`continue_family`, on a `Family`): pseudo-arclength in z = (x, p - p_k), x the section
coordinates of the chart of the last point k. The tangent :math:`\tau` is the unit null vector of
:math:`A = [G_x,\ G_p]` oriented along the previous one (the first along ``direction`` in p); the corrector
is Newton on :math:`G(z) = 0,\ \tau\cdot z = s` from :math:`z = s\tau` (`correct`); the step s halves where
it fails and grows by 1.5 (to ``ds_max``) after a corrector of at most three evaluations. Between two points:

- a **fold** where :math:`\tau_p` changes sign, located by Brent's method on the arclength s of
  :math:`\tau_p(s)` (`LOCATE_TOL` in s, so p to its square);
- a **period doubling** where :math:`\prod(1 + \mu_i)` (= det(I + DP) on the section) changes sign, located by
  Brent's method on p (`LOCATE_TOL`), each evaluation a Newton solve at fixed p (regular there);
- a **Neimark-Sacker** point where the number of complex multipliers outside the unit circle changes: Brent's
  method on :math:`|\mu| - 1` of the complex pair, or its secant estimate where the pair turns real in the step.

The family ends when it leaves the window between ``start`` and ``stop`` (with a point at that bound), at the
first period doubling if asked (`bundleimpact.gait.continue_gait` switches branch there), below ``ds_min``,
or after ``max_points`` points.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy.optimize import brentq

from bundleimpact import _inputs as inputs
from bundleimpact.errors import BundleImpactError
from bundleimpact.tolerances import COMPLEX_TOL, LOCATE_TOL

BIFURCATIONS = ("fold", "period-doubling", "neimark-sacker")
"""The kinds of `Bifurcation` a continuation detects."""

CORRECTOR_ITER = 8
"""Evaluations of the pseudo-arclength corrector before the step is halved."""


def multipliers(jacobian: np.ndarray) -> np.ndarray:
    """The eigenvalues of a return map's Jacobian on its section, by decreasing modulus (stable order)."""
    mu = np.linalg.eigvals(jacobian)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def central(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, step: float) -> np.ndarray:
    r"""The Jacobian of f at x by central differences, :math:`(f(x + h e_i) - f(x - h e_i)) / 2h`."""
    cols = []
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = step
        cols.append((f(x + e) - f(x - e)) / (2 * step))
    return np.column_stack(cols) if cols else np.zeros((0, 0))


class ReturnMap(Protocol):
    """A return map P in the section coordinates of a chart centred at a state (x = 0 there)."""

    def residual(self, state: Any) -> np.ndarray:
        """F = P(0) - 0 in the chart centred at ``state``."""

    def derivative(self) -> np.ndarray:
        """DP at the state of the last `residual`, in its chart."""

    def lift(self, dx: np.ndarray) -> Any:
        """The state of coordinates dx in the chart of the last `residual`."""


class Coordinates:
    """A `ReturnMap` in fixed coordinates (a walker's shape): the state is x itself and lift(dx) = x + dx.

    Args:
        image: x -> (P(x), anything the Jacobian reuses), e.g. the `PoincareJacobian` of the step.
        derivative: (x, what ``image`` returned beside P(x)) -> DP(x).
    """

    def __init__(self, image: Callable[[np.ndarray], tuple[np.ndarray, Any]],
                 derivative: Callable[[np.ndarray, Any], np.ndarray]) -> None:
        self.image, self._derivative = image, derivative

    def residual(self, state: np.ndarray) -> np.ndarray:
        self.x = np.asarray(state, dtype=float)
        self.px, self.extra = self.image(self.x)
        return self.px - self.x

    def derivative(self) -> np.ndarray:
        return self._derivative(self.x, self.extra)

    def lift(self, dx: np.ndarray) -> np.ndarray:
        return self.x + dx


def newton(P: ReturnMap, state: Any, *, tol: float, max_iter: int,
           failure: str = "no fixed point from this guess") -> tuple[Any, list[float]]:
    """Newton on F = P(x) - x from ``state``: (the fixed point, |F| at every iterate, the last one <= tol).

    ``P`` is left evaluated at the fixed point (its `derivative` is DP there).

    Raises:
        BundleImpactError: no convergence in ``max_iter`` steps: ``failure``, the last residual, and a fold named
            where DP - I was singular.
    """
    history: list[float] = []
    singular = False
    for k in range(max_iter + 1):
        F = P.residual(state)
        history.append(float(np.linalg.norm(F)))
        if history[-1] <= tol:
            return state, history
        if k == max_iter:
            break
        K = P.derivative() - np.eye(len(F))
        dx, _, rank, _ = np.linalg.lstsq(K, -F, rcond=None)
        singular = rank < len(F)
        state = P.lift(dx)
    fold = "; DP - I is singular there: a multiplier at 1 (a fold)" if singular else ""
    raise BundleImpactError(f"{failure}: |P(x) - x| = {history[-1]:.2e} after {max_iter} "
                            f"Newton steps (tolerance {tol:.0e}){fold}")


@dataclass(frozen=True)
class Bifurcation:
    """A bifurcation point of a continued family (of gaits or periodic orbits).

    Attributes:
        kind: "fold", "period-doubling" or "neimark-sacker".
        parameter: Its parameter value: located by Brent's method to LOCATE_TOL (in the arclength for a fold,
            so the parameter to its square); a Neimark-Sacker point whose pair turns real within the step by
            the secant estimate of |mu| = 1.
        branch: Returns per period of the family it lies on (a gait's steps: 1, or 2 after a switch).
        fixed_point: The fixed point there (a walker's shape; an orbit's state (t, q, v)).
        multipliers: Its multipliers.
    """

    kind: str
    parameter: float
    branch: int
    fixed_point: np.ndarray
    multipliers: np.ndarray


@dataclass
class Point:
    """A point of a continued family: its parameter, tangent, multipliers and the problem's own data.

    Attributes:
        p: The parameter.
        tau: Unit tangent in the coordinates z = (x, p - p_k) of its own chart (centred at this point, p_k = p).
        ambient: The tangent in coordinates shared by every chart (orients the next one).
        multipliers: Its multipliers, by decreasing modulus.
        state: The fixed point (`Bifurcation.fixed_point`).
        data: What the problem keeps (its orbit, its chart, its evaluation).
    """

    p: float
    tau: np.ndarray
    ambient: np.ndarray
    multipliers: np.ndarray
    state: np.ndarray
    data: Any = None


class Family(Protocol):
    """A family of fixed points P_p(x) = x for `continue_family`."""

    def system(self, base: Point, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """([G_x, G_p] (k, k + 1), G (k,)) at z = (x, p - base.p) in the chart of ``base``."""

    def point(self, base: Point, z: np.ndarray, history: list[float]) -> Point:
        """The point at z of base's chart (just corrected), in a chart of its own; tau and ambient unoriented."""

    def at(self, a: Point, b: Point, p: float) -> Point:
        """The point at the fixed parameter p between a and b (Newton from their interpolation)."""

    def valid(self, point: Point) -> bool:
        """Whether a corrected point belongs to the family (its residual, no collapse onto another branch)."""


def null_vector(A: np.ndarray, along: np.ndarray | None = None) -> np.ndarray:
    """The unit null vector of A (k, k + 1), with a non-negative dot product with ``along``."""
    tau = np.linalg.svd(A)[2][-1]
    return -tau if along is not None and float(tau @ along) < 0.0 else tau


def _orient(pt: Point, previous: Point | None, direction: float) -> Point:
    """pt with its tangent along the previous point's (ambient coordinates), the first one along ``direction``."""
    flip = float(pt.ambient @ previous.ambient) < 0.0 if previous is not None else pt.tau[-1] * direction < 0.0
    if flip:
        pt.tau, pt.ambient = -pt.tau, -pt.ambient
    return pt


def correct(F: Family, base: Point, s: float, tol: float,
            max_iter: int) -> tuple[np.ndarray, np.ndarray, list[float]] | None:
    """Newton on G(z) = 0, tau . z = s from z = s tau in base's chart: (z, the tangent there oriented along tau,
    |G| at each evaluation), or None if it did not converge to ``tol`` in ``max_iter`` evaluations."""
    tau = base.tau
    z = s * tau
    history: list[float] = []
    for _ in range(max_iter):
        A, G = F.system(base, z)
        history.append(float(np.linalg.norm(G)))
        if history[-1] <= tol and abs(float(tau @ z) - s) <= tol:
            return z, null_vector(A, tau), history
        z = z + np.linalg.solve(np.vstack([A, tau]), -np.concatenate([G, [float(tau @ z) - s]]))
    return None


def _pd_test(pt: Point) -> float:
    return float(np.prod(1.0 + pt.multipliers).real)


def _complex(pt: Point) -> list[float]:
    return [abs(m) for m in pt.multipliers if abs(m.imag) > COMPLEX_TOL]


def _ns_test(pt: Point) -> float:
    return max(_complex(pt), default=0.0) - 1.0


def _outside(pt: Point) -> int:
    return sum(1 for r in _complex(pt) if r > 1.0)


@dataclass
class Branch:
    """What `continue_family` followed: its points, the arclength at each, the bifurcations, why it stopped
    (``message``, and ``end``: "stop", "start" (back there after a fold), "doubling", "max_points", "min_step"
    or "window" (no point found at the bound))."""

    points: list[Point]
    arclength: list[float]
    bifurcations: list[Bifurcation]
    message: str
    end: str = "max_points"


def continue_family(F: Family, first: Point, *, start: float, stop: float, ds: float, ds_max: float,
                    ds_min: float, max_points: int, tol: float, branch: int = 1,
                    stop_at_doubling: bool = False, direction: float | None = None,
                    progress: Callable[[int, float], None] | None = None) -> Branch:
    """Pseudo-arclength continuation from ``first`` (its tangent unoriented) towards ``stop`` (see the module).

    Args:
        F: The family.
        first: Its point at p = ``start``.
        start: The window's first bound; the family ends on leaving [start, stop] (at either bound).
        stop: The bound the family is followed towards.
        ds: First arclength step.
        ds_max: Largest arclength step.
        ds_min: The continuation stops when the step falls below it.
        max_points: Most points.
        tol: The corrector's tolerance on |G| and on the arclength condition.
        branch: Returns per period of the family (the `Bifurcation` records' ``branch``).
        stop_at_doubling: End the branch at its first period doubling.
        direction: The sign of the first tangent's p component (default that of stop - start).
        progress: Called with (points so far, parameter) after each point.
    """
    direction = float(np.sign(stop - start)) if direction is None else direction
    lo, hi = min(start, stop), max(start, stop)
    out = Branch([_orient(first, None, direction)], [0.0], [], f"stopped after max_points = {max_points} orbits")
    while len(out.points) < max_points:
        a = out.points[-1]
        try:
            got = correct(F, a, ds, tol, CORRECTOR_ITER)
            new = None if got is None else F.point(a, got[0], got[2])
            why = f"the corrector did not converge to {tol:.0e} in {CORRECTOR_ITER} steps"
        except (BundleImpactError, np.linalg.LinAlgError) as err:  # no return near the prediction
            got, new, why = None, None, str(err)
        if got is None or new is None or not F.valid(new) or np.linalg.norm(got[0]) > 3 * ds:
            ds *= 0.5
            if ds < ds_min:
                out.message = f"stopped at p = {a.p:.9g}: no orbit within an arclength step of {ds:.1e} ({why})"
                out.end = "min_step"
                break
            continue
        used = ds
        if len(got[2]) <= 3:
            ds = min(1.5 * ds, ds_max)
        new = _orient(new, a, direction)
        bound = hi if new.p > hi else lo if new.p < lo else None
        if bound is not None:  # leaving the window: the point at the bound
            w = (bound - a.p) / (new.p - a.p)
            try:
                at = F.at(a, new, bound)
            except BundleImpactError as err:
                out.message = f"left the window at p = {new.p:.9g}, with no orbit found at p = {bound:g} ({err})"
                out.end = "window"
                break
            at.tau, at.ambient = a.tau, a.ambient
            new, used = at, w * used
        if a.tau[-1] * new.tau[-1] < 0.0 and bound is None:
            out.bifurcations.append(_fold(F, a, used, tol, branch))
        else:
            _watch(F, a, new, branch, out.bifurcations)
        out.points.append(new)
        out.arclength.append(out.arclength[-1] + used)
        if progress is not None:
            progress(len(out.points), new.p)
        if bound is not None:
            out.message = f"reached stop = {stop:g}" if bound == stop else \
                f"came back to start = {start:g} after a fold"
            out.end = "stop" if bound == stop else "start"
            break
        if stop_at_doubling and any(b.kind == "period-doubling" for b in out.bifurcations):
            out.message, out.end = f"period doubling at p = {out.bifurcations[-1].parameter:.9g}", "doubling"
            break
    return out


def _watch(F: Family, a: Point, b: Point, branch: int, bifs: list[Bifurcation]) -> None:
    """Period doublings (located) and Neimark-Sacker points between two points without a fold."""
    if _pd_test(a) * _pd_test(b) < 0.0:
        bifs.append(_locate(F, "period-doubling", _pd_test, a, b, branch))
    if _outside(a) != _outside(b):
        if _complex(a) and _complex(b):  # a complex pair on both sides: Brent on |mu| - 1
            bifs.append(_locate(F, "neimark-sacker", _ns_test, a, b, branch))
        else:  # the pair turns real in the step: the secant estimate of |mu| = 1
            ra, rb = max(_complex(a), default=1.0), max(_complex(b), default=1.0)
            p = a.p + (1.0 - ra) / (rb - ra) * (b.p - a.p) if rb != ra else b.p
            bifs.append(Bifurcation("neimark-sacker", float(p), branch, b.state, b.multipliers))


def _fold(F: Family, a: Point, ds: float, tol: float, branch: int) -> Bifurcation:
    """The fold between a and the point an arclength ds further: tau_p(s) = 0 by Brent's method on s."""
    found: dict[float, tuple[np.ndarray, list[float]]] = {}

    def tau_p(s: float) -> float:
        got = correct(F, a, s, tol, 2 * CORRECTOR_ITER)
        if got is None:
            raise BundleImpactError(f"the corrector failed at arclength {s:.3e} while locating a fold")
        found[s] = (got[0], got[2])
        return float(got[1][-1])

    s = float(brentq(tau_p, 0.0, ds, xtol=LOCATE_TOL, rtol=4 * np.finfo(float).eps))
    if s not in found:
        tau_p(s)
    z, history = found[s]
    pt = F.point(a, z, history)
    return Bifurcation("fold", pt.p, branch, pt.state, pt.multipliers)


def _locate(F: Family, kind: str, test: Callable[[Point], float], a: Point, b: Point, branch: int) -> Bifurcation:
    """The parameter between a and b where ``test`` vanishes, by Brent's method on p (LOCATE_TOL); each trial
    a Newton solve at fixed p from the nearest points found on either side."""
    found: dict[float, Point] = {a.p: a, b.p: b}

    def at(p: float) -> Point:
        if p not in found:
            below = max((k for k in found if k <= p), default=min(found))
            above = min((k for k in found if k >= p), default=max(found))
            found[p] = F.at(found[below], found[above], p)
        return found[p]

    p = float(brentq(lambda p: test(at(p)), min(a.p, b.p), max(a.p, b.p), xtol=LOCATE_TOL,
                     rtol=4 * np.finfo(float).eps))
    pt = at(p)
    return Bifurcation(kind, p, branch, pt.state, pt.multipliers)


def first_of(bifurcations: tuple[Bifurcation, ...], kind: str, message: str) -> Bifurcation:
    """The first bifurcation of a kind.

    Raises:
        UnknownNameError: an unknown kind.
        BundleImpactError: none of that kind was found.
    """
    kind = inputs.choice(kind, BIFURCATIONS, "bifurcation kind")
    for b in bifurcations:
        if b.kind == kind:
            return b
    raise BundleImpactError(f"the family has no {kind} point ({message})")
