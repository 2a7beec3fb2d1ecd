r"""Continuation of gait families: pseudo-arclength on the fixed points of the return map, with bifurcations.

A family is the curve :math:`H(x, p) = P^k(x; p) - x = 0` (k = 1, or 2 on a
period-2 branch) in (shape, parameter) space. From a point, the predictor steps
ds along the unit tangent :math:`\tau` (the null vector of
:math:`DH = [DP^k - I,\ \partial_p P^k]`, oriented like the last one); the
corrector solves :math:`H = 0,\ \tau\cdot(y - y_{pred}) = 0` by Newton with
the exact Jacobian of `bundleimpact.gait.sensitivity`. The step grows by 1.5
after a corrector of at most three iterations, halves after a failure (a fall,
no convergence), and the run ends below ``min_step``.

The parameter is the slope (its derivative is exact), or any keyword of a
shipped model's template (``m_hip``, ``a``, ``length``, ``mass``, ...: the
robot is rebuilt at each value; :math:`\partial_p P` by central differences of
relative step ``PARAMETER_STEP``).

Bifurcations are sign changes between neighbouring points, on the section
multipliers :math:`\mu`: a **fold** where :math:`\tau_p` changes sign (placed at the vertex of the parabola
p(s) through the last three points), a
**period doubling** where :math:`\prod(1 + \mu_i)` does (a real multiplier through
-1; then located by Brent's method on p, fixed point re-solved at each trial,
to ``LOCATE_TOL``), a **Neimark-Sacker** point where the number of complex
multipliers outside the unit circle changes. At the first period doubling the
run switches onto the period-2 family (fixed points of :math:`P^2` from
:math:`x^* \pm \varepsilon w`, w the -1 eigenvector) and continues it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from bundleimpact import _inputs as inputs
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.gait.cycles import default_guess
from bundleimpact.gait.sensitivity import PoincareJacobian, poincare_jacobian
from bundleimpact.gait.walker import Walker
from bundleimpact.robot import Robot
from bundleimpact.tolerances import COLLAPSE_TOL, COMPLEX_TOL, LOCATE_TOL, ORBIT_TOL, PARAMETER_STEP

BIFURCATIONS = ("fold", "period-doubling", "neimark-sacker")
"""The kinds of `Bifurcation` that `continue_gait` detects."""


@dataclass(frozen=True)
class Bifurcation:
    """A bifurcation point of a gait family.

    Attributes:
        kind: "fold", "period-doubling" or "neimark-sacker".
        parameter: Its parameter value: located to LOCATE_TOL for a period doubling; for a fold the vertex
            of the parabola through the last three points; for a Neimark-Sacker point the secant estimate
            of |mu| = 1 between the neighbouring points.
        branch: Steps per period of the family it lies on (1 or 2).
        fixed_point: The (nearest) fixed point.
        multipliers: Its multipliers.
    """

    kind: str
    parameter: float
    branch: int
    fixed_point: np.ndarray
    multipliers: np.ndarray


@dataclass(frozen=True)
class GaitFamily:
    """A continued family of gaits (period-1 points, then period-2 points after a switch).

    Attributes:
        robot: The walker's name.
        parameter: The continued parameter's name ("slope" [rad], or a model keyword in its unit).
        values: Parameter at each point (k,).
        points: Fixed points (shapes) (k, 2 n_s).
        multipliers: Section multipliers of the point's map P^branch (k, the section's dimension: 2 n_s - 1, less
            the latched knees' and planted infinitesimal feet's rows), by decreasing modulus.
        branch: Steps per period at each point (k,) (1 or 2).
        step_periods: Duration of each step of the cycle [s] (k, 2) (the second nan on period-1 points).
        step_lengths: Length of each step along the slope [m] (k, 2).
        energy_losses: Kinetic energy lost at each strike [J] (k, 2).
        mass: Total mass [kg] (k,) (it may be the parameter).
        gravity: Gravity's magnitude [m/s^2].
        slope: Slope [rad] at each point (k,).
        bifurcations: Detected bifurcations, in the order met.
        message: Why the continuation stopped.
    """

    robot: str
    parameter: str
    values: np.ndarray
    points: np.ndarray
    multipliers: np.ndarray
    branch: np.ndarray
    step_periods: np.ndarray
    step_lengths: np.ndarray
    energy_losses: np.ndarray
    mass: np.ndarray
    gravity: float
    slope: np.ndarray
    bifurcations: tuple[Bifurcation, ...]
    message: str

    @property
    def stable(self) -> np.ndarray:
        """Whether each point is stable (all multipliers inside the unit circle) (k,)."""
        return np.nanmax(np.abs(self.multipliers), axis=1) < 1.0

    def first(self, kind: str) -> Bifurcation:
        """The first bifurcation of a kind.

        Raises:
            UnknownNameError: an unknown kind.
            BundleImpactError: none of that kind was found.
        """
        kind = inputs.choice(kind, BIFURCATIONS, "bifurcation kind")
        for b in self.bifurcations:
            if b.kind == kind:
                return b
        raise BundleImpactError(f"the family has no {kind} point ({self.message})")


@dataclass
class _Point:
    x: np.ndarray
    p: float
    jacs: list[PoincareJacobian]
    D: np.ndarray
    dp: np.ndarray
    mult: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tangent: np.ndarray = field(default_factory=lambda: np.zeros(0))


class _Family:
    """The map P^k(x; p) with its exact x-derivative and its p-derivative."""

    def __init__(self, robot: Robot | str, parameter: str, slope: float | None, params: dict) -> None:
        self.parameter, self.params, self.fixed_slope = parameter, params, slope
        self.name = robot if isinstance(robot, str) else robot.name
        self.robot = robot if isinstance(robot, Robot) else None
        self._walkers: dict[float, Walker] = {}

    def walker(self, p: float) -> Walker:
        if p not in self._walkers:
            if len(self._walkers) > 64:
                self._walkers.clear()
            if self.parameter == "slope":
                assert self.robot is not None  # continue_gait checked it
                self._walkers[p] = Walker(self.robot, p)
            else:
                from bundleimpact.robot import load
                assert self.fixed_slope is not None  # continue_gait checked it
                self._walkers[p] = Walker(load(self.name, **{**self.params, self.parameter: p}), self.fixed_slope)
        return self._walkers[p]

    def evaluate(self, x: np.ndarray, p: float, k: int) -> _Point:
        jacs, y, D = [], x, np.eye(len(x))
        dp = np.zeros(len(x))
        h = PARAMETER_STEP * max(1.0, abs(p))
        for _ in range(k):
            jac = poincare_jacobian(self.walker(p), y)
            if self.parameter == "slope":
                own = jac.slope_derivative
            else:
                own = (poincare_jacobian(self.walker(p + h), y).image
                       - poincare_jacobian(self.walker(p - h), y).image) / (2 * h)
            dp = jac.jacobian @ dp + own
            D = jac.jacobian @ D
            jacs.append(jac)
            y = jac.image
        return _Point(x, p, jacs, D, dp)

    def multipliers(self, pt: _Point) -> np.ndarray:
        B = pt.jacs[-1].section_basis
        mult = np.linalg.eigvals(B.T @ pt.D @ B)
        return mult[np.argsort(-np.abs(mult), kind="stable")]


def _tangent(pt: _Point, previous: np.ndarray | None, direction: float) -> np.ndarray:
    n = len(pt.x)
    DH = np.hstack([pt.D - np.eye(n), pt.dp[:, None]])
    t = np.linalg.svd(DH)[2][-1]
    ref = previous if previous is not None else np.r_[np.zeros(n), direction]
    return t if t @ ref >= 0 else -t


def _correct(fam: _Family, y: np.ndarray, t: np.ndarray, k: int, tol: float, max_iter: int) -> _Point | None:
    y_pred = y.copy()
    n = len(y) - 1
    for _ in range(max_iter):
        pt = fam.evaluate(y[:n], float(y[n]), k)
        F = np.r_[pt.jacs[-1].image - y[:n], t @ (y - y_pred)]
        if np.linalg.norm(F) < tol:
            return pt
        A = np.vstack([np.hstack([pt.D - np.eye(n), pt.dp[:, None]]), t])
        y = y - np.linalg.solve(A, F)
    return None


def _fixed_at(fam: _Family, x: np.ndarray, p: float, k: int, tol: float) -> _Point:
    """Newton at a fixed parameter."""
    for _ in range(30):
        pt = fam.evaluate(x, p, k)
        F = pt.jacs[-1].image - x
        if np.linalg.norm(F) < tol:
            return pt
        x = x - np.linalg.solve(pt.D - np.eye(len(x)), F)
    raise BundleImpactError(f"no fixed point at {fam.parameter} = {p:.9g}")


def _pd_test(mult: np.ndarray) -> float:
    return float(np.prod(1.0 + mult).real)


def _ns_count(mult: np.ndarray) -> int:
    return int(np.sum((np.abs(mult.imag) > COMPLEX_TOL) & (np.abs(mult) > 1.0)))


def continue_gait(
    robot: Robot | str,
    *,
    start: float,
    stop: float,
    parameter: str = "slope",
    slope: float | None = None,
    params: dict | None = None,
    guess: np.ndarray | None = None,
    step: float = 0.02,
    min_step: float = 1e-5,
    max_step: float = 0.2,
    max_points: int = 200,
    tol: float = ORBIT_TOL,
    period_doubling: bool = True,
    progress: Callable[[int, float], None] | None = None,
) -> GaitFamily:
    """Continue the passive gait from ``start`` towards ``stop`` of ``parameter``, through its bifurcations.

    Args:
        robot: A walker (`Robot`) for the slope; the shipped model's name for a model parameter. Its joints must
            have nq = nv (exact sensitivities, either stance: pinocchio's constrained dynamics or the minimal one).
        start: Parameter value of the first point (slope in [rad]).
        stop: The run ends once the parameter passes it (on whichever branch is being followed).
        parameter: "slope", or a keyword of the model's template (``bi.load(name, **{parameter: value})``).
        slope: The fixed slope [rad] when continuing a model parameter.
        params: Other template keywords, held fixed.
        guess: Shape near the gait at ``start`` (by default `default_guess`).
        step: First arclength step (in the (shape, parameter) units).
        min_step: The run ends when the step falls below it.
        max_step: Largest arclength step.
        max_points: Most points per branch.
        tol: Corrector tolerance on |H| (and of the located bifurcations' fixed points).
        period_doubling: Switch onto the period-2 family at the first period doubling.
        progress: Called with (points so far, parameter) after each point.

    Raises:
        InvalidInputError: bad numbers, a parameter the model does not take, a robot of the wrong kind.
        BundleImpactError: no gait at ``start``.
    """
    if isinstance(parameter, str) and parameter == "slope":
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a Robot to continue the slope, got {type(robot).__name__}")
    else:
        parameter = inputs.choice(parameter, _parameters(robot), "parameter")
        slope = inputs.real(slope, "slope", low=-math.pi / 4, high=math.pi / 4, low_open=True, high_open=True)
    start, stop = inputs.real(start, "start"), inputs.real(stop, "stop")
    if start == stop:
        raise InvalidInputError(f"start and stop must differ, both are {start}")
    step, min_step = inputs.positive(step, "step"), inputs.positive(min_step, "min_step")
    max_step = inputs.positive(max_step, "max_step")
    if not min_step <= step <= max_step:
        raise InvalidInputError(f"need min_step <= step <= max_step, got {min_step}, {step}, {max_step}")
    max_points, tol = inputs.count(max_points, "max_points", minimum=2), inputs.positive(tol, "tol")
    period_doubling = inputs.flag(period_doubling, "period_doubling")
    if params is not None and not isinstance(params, dict):
        raise InvalidInputError(f"params must be a dict of template keywords, got {type(params).__name__}")
    if progress is not None and not callable(progress):
        raise InvalidInputError(f"progress must be a callable (points, parameter), got {type(progress).__name__}")
    fam = _Family(robot, parameter, slope, dict(params or {}))
    w0 = fam.walker(start)
    n = 2 * len(w0.shape_v)
    if guess is None:
        guess = default_guess(w0.robot, w0.slope)
    x = inputs.vector(guess, n, "guess")
    direction = math.copysign(1.0, stop - start)
    points: list[_Point] = []
    bifs: list[Bifurcation] = []
    first = _fixed_at(fam, x, start, 1, tol)
    message = _branch(fam, first, 1, direction, stop, step, min_step, max_step, max_points, tol, points, bifs,
                      progress, period_doubling)
    return _family(fam, points, bifs, message)


def _parameters(robot: Robot | str) -> list[str]:
    import inspect

    from bundleimpact._models import TEMPLATES
    if not isinstance(robot, Robot | str):
        raise InvalidInputError(f"robot must be a Robot or a shipped model's name, got {type(robot).__name__}")
    name = robot if isinstance(robot, str) else robot.name
    if name not in TEMPLATES:
        raise InvalidInputError(f"a model parameter needs a shipped model's name, one of {sorted(TEMPLATES)}; "
                                f"got {name!r}")
    return ["slope", *inspect.signature(TEMPLATES[name]).parameters]


def _branch(fam: _Family, pt: _Point, k: int, direction: float, stop: float, ds: float, min_step: float,
            max_step: float, max_points: int, tol: float, points: list[_Point], bifs: list[Bifurcation],
            progress: Callable | None, switch: bool) -> str:
    pt.mult = fam.multipliers(pt)
    pt.tangent = _tangent(pt, None, direction)
    points.append(pt)
    n = len(pt.x)
    for _ in range(max_points - 1):
        prev = points[-1]
        y = np.r_[prev.x, prev.p]
        new = None
        while ds >= min_step:
            try:
                new = _correct(fam, y + ds * prev.tangent, prev.tangent, k, tol, 6)
            except (BundleImpactError, np.linalg.LinAlgError):
                new = None
            if new is not None and np.linalg.norm(np.r_[new.x, new.p] - y) < 3 * ds \
                    and (k == 1 or np.linalg.norm(new.jacs[0].image - new.x) > COLLAPSE_TOL):
                break
            new, ds = None, ds / 2
        if new is None:
            return f"the step fell below min_step at {fam.parameter} = {prev.p:.9g} (branch {k})"
        new.mult = fam.multipliers(new)
        new.tangent = _tangent(new, prev.tangent, direction)
        points.append(new)
        ds = min(1.5 * ds, max_step)
        if progress is not None:
            progress(len(points), new.p)
        if np.sign(new.tangent[n]) != np.sign(prev.tangent[n]):
            bifs.append(Bifurcation("fold", _vertex(points[-3:]), k, new.x, new.mult))
        if _ns_count(new.mult) != _ns_count(prev.mult) and np.abs(new.mult.imag).max() > COMPLEX_TOL \
                and np.abs(prev.mult.imag).max() > COMPLEX_TOL:
            a, b = np.abs(prev.mult).max() - 1, np.abs(new.mult).max() - 1
            bifs.append(Bifurcation("neimark-sacker", _secant(prev.p, new.p, a, b), k, new.x, new.mult))
        if np.sign(_pd_test(new.mult)) != np.sign(_pd_test(prev.mult)):
            pd = _locate_pd(fam, prev, new, k, tol)
            bifs.append(pd)
            if switch and k == 1:
                two = _switch(fam, pd, new.p - prev.p, tol)
                if two is None:
                    return f"no period-2 family found at the period doubling {fam.parameter} = {pd.parameter:.9g}"
                return _branch(fam, two, 2, math.copysign(1.0, new.p - prev.p), stop, min_step * 100, min_step,
                               max_step, max_points, tol, points, bifs, progress, False)
        if (new.p - stop) * direction > 0:
            return f"passed {fam.parameter} = {stop:.9g} (branch {k})"
    return f"max_points = {max_points} reached (branch {k})"


def _vertex(pts: list[_Point]) -> float:
    """The fold's parameter: the extremum of the parabola p(s) through the last three points (s: chord length)."""
    if len(pts) < 3:
        return float(pts[-1].p)
    y = [np.r_[q.x, q.p] for q in pts]
    s = np.cumsum([0.0, np.linalg.norm(y[1] - y[0]), np.linalg.norm(y[2] - y[1])])
    a, b, c = np.polyfit(s, [q.p for q in pts], 2)
    return float(c - b * b / (4 * a)) if a != 0 else float(pts[-1].p)


def _secant(p0: float, p1: float, f0: float, f1: float) -> float:
    return float(p0 - f0 * (p1 - p0) / (f1 - f0)) if f1 != f0 else float(p1)


def _locate_pd(fam: _Family, a: _Point, b: _Point, k: int, tol: float) -> Bifurcation:
    """Brent's method on p of prod(1 + mu), the fixed point re-solved from the nearer neighbour at each trial."""
    cache: dict[float, _Point] = {}

    def test(p: float) -> float:
        near = a if abs(p - a.p) < abs(p - b.p) else b
        guess = near.x + (b.x - a.x) * (p - near.p) / (b.p - a.p)
        pt = _fixed_at(fam, guess, p, k, tol)
        cache[p] = pt
        return _pd_test(fam.multipliers(pt))

    p = brentq(test, a.p, b.p, xtol=LOCATE_TOL, rtol=4 * np.finfo(float).eps)
    pt = cache.get(p) or _fixed_at(fam, a.x, p, k, tol)
    return Bifurcation("period-doubling", float(p), k, pt.x, fam.multipliers(pt))


def _switch(fam: _Family, pd: Bifurcation, dp: float, tol: float) -> _Point | None:
    """A period-2 fixed point next to the doubling: Newton on P^2 from x* +- eps w, w the -1 eigenvector."""
    pt = fam.evaluate(pd.fixed_point, pd.parameter, 1)
    vals, vecs = np.linalg.eig(pt.D)
    w = np.real(vecs[:, np.argmin(np.abs(vals + 1.0))])
    for side in (1.0, -1.0):
        for delta in (1e-3, 3e-3, 1e-2):
            p = pd.parameter + side * math.copysign(delta, dp) * max(1.0, abs(pd.parameter))
            try:
                base = _fixed_at(fam, pd.fixed_point, p, 1, tol)
            except (BundleImpactError, np.linalg.LinAlgError):
                continue
            for eps in (0.03, 0.1, 0.3):
                try:
                    two = _fixed_at(fam, base.x + eps * math.sqrt(delta) * 10 * w, p, 2, tol)
                except (BundleImpactError, np.linalg.LinAlgError):
                    continue
                if np.linalg.norm(two.jacs[0].image - two.x) > COLLAPSE_TOL:
                    return two
    return None


def _family(fam: _Family, points: list[_Point], bifs: list[Bifurcation], message: str) -> GaitFamily:
    k = len(points)
    periods, lengths, losses = (np.full((k, 2), np.nan) for _ in range(3))
    mass = np.empty(k)
    slope = np.empty(k)
    mult = np.full((k, max(len(pt.mult) for pt in points)), np.nan + 0j)
    for i, pt in enumerate(points):
        w = fam.walker(pt.p)
        model = w.robot.model
        mass[i], slope[i] = sum(m.mass for m in model.inertias), w.slope
        mult[i, :len(pt.mult)] = pt.mult
        for j, jac in enumerate(pt.jacs):
            q, vm, vp = jac.strike_q, jac.v_minus, jac.v_plus
            M = w.robot.mass_matrix(q)
            periods[i, j] = jac.period
            lengths[i, j] = w.tangent @ (w.foot(q, jac.foot) - w.foot(q, w.spec.feet[0]))
            losses[i, j] = 0.5 * vm @ M @ vm - 0.5 * vp @ M @ vp
    gravity = float(np.linalg.norm(fam.walker(points[0].p).robot.model.gravity.linear))
    return GaitFamily(fam.name, fam.parameter, np.array([p.p for p in points]), np.array([p.x for p in points]),
                      mult, np.array([len(p.jacs) for p in points]), periods, lengths, losses, mass, gravity, slope,
                      tuple(bifs), message)
