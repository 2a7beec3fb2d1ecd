r"""Continuation of the periodic orbits of any hybrid system over a parameter, with its bifurcations.

The system at parameter p is ``system(p)``: its resets (guards or `Reset` objects), as for
`bundleimpact.find_periodic_orbit`. The family is followed by **pseudo-arclength** continuation in the
unknowns (x, p), x the section coordinates of a chart centred at the last orbit found (its base state and
the basis B of the section's tangent space there, `bundleimpact.orbits`), the residual

.. math::
    G(x, p) = B\,\big(d(P_p(X)) - d(X)\big), \qquad X = \mathrm{lift}_p(x),

(d: the chart's unprojected coordinates ([t - t_0,] q \ominus q_0, v - v_0); :math:`\mathrm{lift}_p` puts x
on the section of ``system(p)``). The tangent :math:`\tau` is the null vector of
:math:`[G_x,\ G_p] = [B(D - I)L,\ G_p]` (D the exact derivative of the returned state where the system allows
it, else central differences of G; L the lift's derivative, `LIFT_STEP`; :math:`G_p` by central differences
of relative step `PARAMETER_STEP`). The continuation itself (predictor, corrector, step control, the
fold, period-doubling and Neimark-Sacker tests and their location, the window) is the package's one
pseudo-arclength continuation, `bundleimpact._fixed_point.continue_family`, which
`bundleimpact.gait.continue_gait` runs too; this module gives it the section charts. The augmented matrix
stays regular at a fold, so the family is followed round it onto its other half. Every point is an orbit of
residual <= ``tol`` with its own exact (or central) Jacobian and multipliers; the bifurcations are
`bundleimpact.gait.Bifurcation` records (a fold located as the extremum of p along the arclength, one
multiplier 1 there; period doublings on det(I + DP) and Neimark-Sacker points on |mu| - 1 by Brent's
method on p, each evaluation an orbit found by Newton at fixed p). The continuation ends when the family
leaves the window between ``start`` and ``stop`` (at ``stop``, or back at ``start`` after a fold), with an
orbit at that bound, or after ``max_points`` orbits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact._fixed_point import Bifurcation, Point, central, continue_family, first_of, null_vector
from bundleimpact._orbit_jacobian import NotDifferentiable
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.hybrid.resets import Reset
from bundleimpact.orbits import PeriodicOrbit, Symmetry, _orbit, _ReturnMap, _setup, find_periodic_orbit
from bundleimpact.robot import Robot
from bundleimpact.tolerances import LIFT_STEP, ORBIT_STEP, ORBIT_TOL, PARAMETER_STEP

System = Callable[[float], Sequence[Guard | Reset]]
"""p -> the resets of the hybrid system at parameter p."""


@dataclass(frozen=True)
class OrbitFamily:
    """A family of periodic orbits continued over a parameter.

    Attributes:
        parameters: The parameter at each point (n,).
        orbits: The `PeriodicOrbit` at each point.
        multipliers: Each point's multipliers (n, k), by decreasing modulus.
        bifurcations: Period doublings, folds and Neimark-Sacker points found, in order of the parameter.
        message: Why the continuation stopped.
        arclength: The pseudo-arclength s at each point (n,), in the section's and the parameter's units.
    """

    parameters: np.ndarray
    orbits: tuple[PeriodicOrbit, ...]
    multipliers: np.ndarray
    bifurcations: tuple[Bifurcation, ...]
    message: str
    arclength: np.ndarray | None = None

    @property
    def stable(self) -> np.ndarray:
        """Whether each point's orbit is asymptotically stable (n,) bool."""
        return np.array([o.stable for o in self.orbits])

    def first(self, kind: str) -> Bifurcation:
        """The first bifurcation of a kind ("fold", "period-doubling", "neimark-sacker"), as in a gait family.

        Raises:
            UnknownNameError: an unknown kind.
            BundleImpactError: none of that kind was found.
        """
        return first_of(self.bifurcations, kind, self.message)


def _state(o: PeriodicOrbit) -> np.ndarray:
    return np.concatenate([[o.t], o.q, o.v])


class _Chart:
    """Section coordinates centred at a point of the family: the base state and the basis at its parameter."""

    def __init__(self, make: Callable[[float], _ReturnMap], p: float, t: float, q: np.ndarray, v: np.ndarray,
                 step: float, method: str, asked: str) -> None:
        self.make, self.p, self.step, self.method, self.asked = make, p, step, method, asked
        self.home = make(p)
        self.home.rebase(t, q, v)
        self.base, self.basis = (t, q, v), self.home.basis

    def map(self, p: float) -> _ReturnMap:
        """The return map of ``system(p)`` in this chart's coordinates."""
        P = self.make(p)
        P.t0, P.q0, P.v0 = self.base
        P.basis = self.basis
        return P

    def residual(self, x: np.ndarray, p: float) -> tuple[np.ndarray, _ReturnMap]:
        """(G(x, p), the map just evaluated at x)."""
        P = self.map(p)
        X = P.lift(x)
        F, _, _ = P(x)
        return F - self.basis @ P.coordinates(*X), P

    def lift_jacobian(self, P: _ReturnMap, x: np.ndarray) -> np.ndarray:
        """L = d coordinates(lift(x)) / dx by central differences of step LIFT_STEP (geometry only)."""
        return central(lambda y: P.coordinates(*P.lift(y)), x, LIFT_STEP)

    def jacobian(self, x: np.ndarray, p: float) -> tuple[np.ndarray, np.ndarray]:
        """([G_x, G_p] (k, k + 1), G) at (x, p)."""
        G, P = self.residual(x, p)
        Gx = None
        if self.method == "exact":
            try:
                D = P.state_jacobian()
                Gx = self.basis @ (D - np.eye(len(D))) @ self.lift_jacobian(P, x)
            except NotDifferentiable as err:
                if self.asked == "exact":
                    raise InvalidInputError(f"no exact Jacobian for this return: {err} (use jacobian='central')") \
                        from None
                self.method = "central"
        if Gx is None:
            Gx = central(lambda y: self.residual(y, p)[0], x, self.step)
        h = PARAMETER_STEP * max(1.0, abs(p))
        Gp = (self.residual(x, p + h)[0] - self.residual(x, p - h)[0]) / (2 * h)
        return np.column_stack([Gx, Gp]), G

    def ambient(self, tau: np.ndarray) -> np.ndarray:
        """The tangent (L tau_x, tau_p) in the unprojected state coordinates, comparable across charts."""
        L = self.lift_jacobian(self.home, np.zeros(len(tau) - 1))
        return np.concatenate([L @ tau[:-1], tau[-1:]])


class _Orbits:
    """The periodic orbits of ``system(p)`` as the core's `bundleimpact._fixed_point.Family`: each point in a chart
    of its own (`_Chart`), its `PeriodicOrbit` its data."""

    def __init__(self, make: Callable[[float], _ReturnMap], orbit_at: Callable[[float, tuple], PeriodicOrbit],
                 robot: Robot, step: float, asked: str, tol: float) -> None:
        self.make, self.orbit_at, self.robot = make, orbit_at, robot
        self.step, self.asked, self.tol = step, asked, tol

    def system(self, base: Point, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        chart = base.data[1]
        return chart.jacobian(z[:-1], base.p + z[-1])

    def start(self, orbit: PeriodicOrbit, p: float, method: str) -> Point:
        """The first point, at the orbit found at p."""
        chart = _Chart(self.make, p, orbit.t, orbit.q, orbit.v, self.step, method, self.asked)
        return self._point(chart, np.zeros(len(chart.basis)), p, list(orbit.residuals))

    def point(self, base: Point, z: np.ndarray, history: list[float]) -> Point:
        chart = base.data[1]
        p = base.p + float(z[-1])
        t, q, v = chart.map(p).lift(z[:-1])
        return self._point(_Chart(self.make, p, t, q, v, self.step, chart.method, self.asked), np.zeros(len(z) - 1),
                           p, history)

    def _point(self, here: _Chart, x: np.ndarray, p: float, history: list[float]) -> Point:
        """The point at the base of ``here``: its orbit (exact Jacobian), tangent and ambient tangent."""
        A, _ = here.jacobian(x, p)
        here.home(x)  # the orbit's run, from the base
        o = _orbit(here.home, self.step, here.method, self.asked, len(history), history)
        tau = null_vector(A)
        return Point(p, tau, here.ambient(tau), o.multipliers, _state(o), (o, here))

    def at(self, a: Point, b: Point, p: float) -> Point:
        oa, ob = a.data[0], b.data[0]
        w = (p - a.p) / (b.p - a.p) if b.p != a.p else 0.0
        o = self.orbit_at(p, (oa.t + w * (ob.t - oa.t), pin.interpolate(self.robot.model, oa.q, ob.q, w),
                              oa.v + w * (ob.v - oa.v)))
        return Point(p, a.tau, a.ambient, o.multipliers, _state(o), (o, a.data[1]))

    def valid(self, point: Point) -> bool:
        return point.data[0].residual <= self.tol


def continue_periodic_orbit(
    robot: Robot,
    system: System,
    guess: tuple,
    *,
    start: float,
    stop: float,
    period: float | None = None,
    section: int = 0,
    returns: int = 1,
    arrival: int | None = None,
    contacts: Sequence[Contact] = (),
    symmetry: Symmetry | None = None,
    symmetry_jacobian: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    control: Callable | None = None,
    steps: int = 20,
    min_step: float = 1e-6,
    max_points: int = 500,
    jacobian: str = "auto",
    tol: float = ORBIT_TOL,
    step: float = ORBIT_STEP,
    t_max: float = 100.0,
    options: SimulationOptions | None = None,
) -> OrbitFamily:
    """The family of periodic orbits of ``system(p)`` from p = ``start`` towards ``stop``, round its folds.

    Args:
        robot: The robot.
        system: Callable p -> the resets of the system at p (guards or `Reset` objects).
        guess: (t, q, v) or (q, v) near the orbit at ``start``, as for `find_periodic_orbit`.
        start: First parameter value.
        stop: The parameter the family is followed towards (!= start); it ends on leaving [start, stop].
        period: The orbits' period [s] for a time-periodic system (as for `find_periodic_orbit`); None if autonomous.
        section: Index of the reset whose impacts form the Poincare section.
        returns: Impacts on the section per period (>= 1).
        arrival: Index of the reset whose impact ends a return (default ``section``).
        contacts: Contacts active just after the section's impact, the same at every p (`find_periodic_orbit`).
        symmetry: A map (q, v) -> (q, v) applied to the returned state, the same at every p.
        symmetry_jacobian: Its Jacobian (q, v) -> (2 nv, 2 nv), for the exact Jacobian.
        control: Torques tau(t, q, v), the same at every p (`find_periodic_orbit`), or None.
        steps: The largest arclength step is |stop - start| / steps (>= 1); a step is halved where the corrector
            fails.
        min_step: Smallest arclength step, as a fraction of |stop - start| (> 0): the continuation stops below it.
        max_points: Most orbits on the family (>= 1).
        jacobian: "auto", "exact" or "central" (`find_periodic_orbit`).
        tol: Newton's tolerance on |P(x) - x| (> 0).
        step: Central-difference step in the section's coordinates where the Jacobian is not exact (> 0).
        t_max: Longest time [s] for one return.
        options: Simulation options.

    Returns:
        The `OrbitFamily`.

    Raises:
        InvalidInputError: bad arguments, or ``system`` not callable or returning no resets of ``robot``.
        BundleImpactError: no orbit at ``start`` from ``guess``.
    """
    if not callable(system):
        raise InvalidInputError(f"system must be a callable p -> resets, got {type(system).__name__}")
    start, stop = inputs.real(start, "start"), inputs.real(stop, "stop")
    if start == stop:
        raise InvalidInputError(f"stop must differ from start = {start}")
    steps, max_points = inputs.count(steps, "steps"), inputs.count(max_points, "max_points")
    min_step, tol = inputs.positive(min_step, "min_step"), inputs.positive(tol, "tol")
    step = inputs.positive(step, "step")
    span = stop - start
    kw = dict(period=period, returns=returns, arrival=arrival, contacts=contacts, symmetry=symmetry,
              symmetry_jacobian=symmetry_jacobian, t_max=t_max, options=options, jacobian=jacobian, control=control)

    def orbit_at(p: float, g: tuple) -> PeriodicOrbit:
        return find_periodic_orbit(robot, system(p), section, g, tol=tol, step=step, **kw)  # type: ignore[arg-type]

    first = orbit_at(start, guess)
    _, method, _ = _setup(robot, system(start), section, (first.t, first.q, first.v), **kw)  # type: ignore[arg-type]
    asked = inputs.choice(jacobian, ("auto", "exact", "central"), "jacobian")

    def make(p: float) -> _ReturnMap:
        return _setup(robot, system(p), section, (first.t, first.q, first.v), **kw)[0]  # type: ignore[arg-type]

    family = _Orbits(make, orbit_at, robot, step, asked, tol)
    got = continue_family(family, family.start(first, start, method), start=start, stop=stop, ds=abs(span) / steps,
                          ds_max=abs(span) / steps, ds_min=min_step * abs(span), max_points=max_points, tol=tol,
                          branch=returns)
    pts, arc, bifs, message = got.points, got.arclength, got.bifurcations, got.message
    orbits = tuple(p.data[0] for p in pts)
    mult = np.array([o.multipliers for o in orbits])
    return OrbitFamily(np.array([p.p for p in pts]), orbits, mult, tuple(bifs), message, np.array(arc))
