r"""Continuation of gait families: pseudo-arclength on the fixed points of the return map, with bifurcations.

A family is the curve :math:`H(x, p) = P^k(x; p) - x = 0` (k = 1, or 2 on a
period-2 branch) in (shape, parameter) space, followed by the package's one
pseudo-arclength continuation (`bundleimpact._fixed_point.continue_family`, which
`bundleimpact.continue_periodic_orbit` runs too) in the walker's shape coordinates:
the tangent :math:`\tau` is the null vector of :math:`DH = [DP^k - I,\ \partial_p P^k]`
(the exact DP of `bundleimpact.gait.sensitivity`), the corrector Newton on
:math:`H = 0,\ \tau\cdot(y - y_k) = s`; the step grows by 1.5 after a corrector of
at most three evaluations, halves after a failure (a fall, no convergence), and the
run ends below ``min_step``, or on leaving the window between ``start`` and ``stop``
(with a gait at that bound).

The parameter is the slope (its derivative is exact), or any keyword of a
shipped model's template (``m_hip``, ``a``, ``length``, ``mass``, ...: the
robot is rebuilt at each value; :math:`\partial_p P` by central differences of
relative step ``PARAMETER_STEP``).

Bifurcations, on the section multipliers :math:`\mu`: a **fold** where :math:`\tau_p`
changes sign (located by Brent's method on the arclength), a **period doubling** where
:math:`\prod(1 + \mu_i)` does (a real multiplier through -1; located by Brent's method
on p, the fixed point re-solved at each trial, to ``LOCATE_TOL``), a **Neimark-Sacker**
point where the number of complex multipliers outside the unit circle changes. At the
first period doubling the run switches onto the period-2 family (fixed points of
:math:`P^2` from :math:`x^* \pm \varepsilon w`, w the -1 eigenvector) and continues it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from bundleimpact import _inputs as inputs
from bundleimpact._fixed_point import (
    BIFURCATIONS,
    Bifurcation,
    Branch,
    Coordinates,
    Point,
    continue_family,
    first_of,
    multipliers,
    newton,
    null_vector,
)
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.gait.cycles import default_guess
from bundleimpact.gait.sensitivity import PoincareJacobian, poincare_jacobian
from bundleimpact.gait.walker import Walker
from bundleimpact.robot import Robot
from bundleimpact.tolerances import COLLAPSE_TOL, ORBIT_TOL, PARAMETER_STEP

__all__ = ["BIFURCATIONS", "Bifurcation", "GaitFamily", "continue_gait"]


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
        return first_of(self.bifurcations, kind, self.message)


@dataclass
class _Point:
    """An evaluation of P^k at (x, p): each step's `PoincareJacobian`, D = DP^k, dp = dP^k/dp, and (at a point of
    the family) its section multipliers."""

    x: np.ndarray
    p: float
    jacs: list[PoincareJacobian]
    D: np.ndarray
    dp: np.ndarray
    mult: np.ndarray = field(default_factory=lambda: np.zeros(0))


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
        return multipliers(B.T @ pt.D @ B)

    def fixed(self, x: np.ndarray, p: float, k: int, tol: float) -> _Point:
        """The fixed point of P^k at the fixed parameter p, by Newton from x (the core's, exact DP)."""
        P = Coordinates(lambda y: ((pt := self.evaluate(y, p, k)).jacs[-1].image, pt), lambda y, pt: pt.D)
        newton(P, x, tol=tol, max_iter=30, failure=f"no fixed point at {self.parameter} = {p:.9g}")
        return P.extra


class _Gaits:
    """The fixed points of P^k over the parameter as the core's `bundleimpact._fixed_point.Family`: one global
    chart, the shape coordinates (a point's chart coordinates z are (x - x_k, p - p_k)); its data the `_Point`."""

    def __init__(self, fam: _Family, k: int, tol: float) -> None:
        self.fam, self.k, self.tol = fam, k, tol
        self.last: _Point | None = None

    def _evaluate(self, base: Point, z: np.ndarray) -> _Point:
        x, p = base.state + z[:-1], base.p + float(z[-1])
        if self.last is None or self.last.p != p or not np.array_equal(self.last.x, x):
            self.last = self.fam.evaluate(x, p, self.k)
        return self.last

    def system(self, base: Point, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pt = self._evaluate(base, z)
        return _augmented(pt), pt.jacs[-1].image - pt.x

    def point(self, base: Point, z: np.ndarray, history: list[float]) -> Point:
        return self.wrap(self._evaluate(base, z))

    def wrap(self, pt: _Point) -> Point:
        """The core's point of an evaluation at a fixed point (its tangent unoriented)."""
        pt.mult = self.fam.multipliers(pt)
        tau = null_vector(_augmented(pt))
        return Point(pt.p, tau, tau, pt.mult, pt.x, pt)

    def at(self, a: Point, b: Point, p: float) -> Point:
        near = a if abs(p - a.p) <= abs(p - b.p) else b
        guess = near.state + (b.state - a.state) * (p - near.p) / (b.p - a.p) if b.p != a.p else near.state
        return self.wrap(self.fam.fixed(guess, p, self.k, self.tol))

    def valid(self, point: Point) -> bool:
        return self.k == 1 or float(np.linalg.norm(point.data.jacs[0].image - point.state)) > COLLAPSE_TOL


def _augmented(pt: _Point) -> np.ndarray:
    """DH = [DP^k - I, dP^k/dp] (n, n + 1)."""
    return np.hstack([pt.D - np.eye(len(pt.x)), pt.dp[:, None]])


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
        stop: The family is followed towards it and ends there, with a gait at ``stop`` (on whichever branch is
            being followed), or back at ``start`` after a fold.
        parameter: "slope", or a keyword of the model's template (``bi.load(name, **{parameter: value})``).
        slope: The fixed slope [rad] when continuing a model parameter.
        params: Other template keywords, held fixed.
        guess: Shape near the gait at ``start`` (by default `default_guess`).
        step: First arclength step (in the (shape, parameter) units).
        min_step: The run ends when the step falls below it.
        max_step: Largest arclength step (a step grows by 1.5 after a corrector of at most three evaluations).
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
    first = fam.fixed(x, start, 1, tol)
    got = _branch(fam, first, 1, start, stop, step, min_step, max_step, max_points, tol, progress, period_doubling)
    return _family(fam, [p.data for p in got.points], got.bifurcations, got.message)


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


def _branch(fam: _Family, first: _Point, k: int, start: float, stop: float, ds: float, min_step: float,
            max_step: float, max_points: int, tol: float, progress: Callable | None, switch: bool,
            direction: float | None = None) -> Branch:
    """The branch of P^k from ``first`` (the core's continuation), then, at its first period doubling if
    ``switch``, the period-2 branch (its points and bifurcations appended)."""
    gaits = _Gaits(fam, k, tol)
    got = continue_family(gaits, gaits.wrap(first), start=start, stop=stop, ds=ds, ds_max=max_step, ds_min=min_step,
                          max_points=max_points, tol=tol, branch=k, stop_at_doubling=switch and k == 1,
                          direction=direction, progress=progress)
    last = got.points[-1].p
    got.message = {"stop": f"reached {fam.parameter} = {stop:.9g} (branch {k})",
                   "start": f"came back to {fam.parameter} = {start:.9g} after a fold (branch {k})",
                   "max_points": f"max_points = {max_points} reached (branch {k})",
                   "min_step": f"the step fell below min_step at {fam.parameter} = {last:.9g} (branch {k})",
                   }.get(got.end, f"{got.message} (branch {k})")
    if got.end != "doubling":
        return got
    pd = got.bifurcations[-1]
    dp = got.points[-1].p - got.points[-2].p
    two = _switch(fam, pd, dp, tol)
    if two is None:
        got.message = f"no period-2 family found at the period doubling {fam.parameter} = {pd.parameter:.9g}"
        return got
    more = _branch(fam, two, 2, start, stop, min_step * 100, min_step, max_step, max_points, tol,
                   None if progress is None else lambda n, p: progress(len(got.points) + n, p), False,
                   math.copysign(1.0, dp))
    return Branch(got.points + more.points, got.arclength + more.arclength, got.bifurcations + more.bifurcations,
                  more.message, more.end)


def _switch(fam: _Family, pd: Bifurcation, dp: float, tol: float) -> _Point | None:
    """A period-2 fixed point next to the doubling: Newton on P^2 from x* +- eps w, w the -1 eigenvector."""
    pt = fam.evaluate(pd.fixed_point, pd.parameter, 1)
    vals, vecs = np.linalg.eig(pt.D)
    w = np.real(vecs[:, np.argmin(np.abs(vals + 1.0))])
    for side in (1.0, -1.0):
        for delta in (1e-3, 3e-3, 1e-2):
            p = pd.parameter + side * math.copysign(delta, dp) * max(1.0, abs(pd.parameter))
            try:
                base = fam.fixed(pd.fixed_point, p, 1, tol)
            except (BundleImpactError, np.linalg.LinAlgError):
                continue
            for eps in (0.03, 0.1, 0.3):
                try:
                    two = fam.fixed(base.x + eps * math.sqrt(delta) * 10 * w, p, 2, tol)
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
