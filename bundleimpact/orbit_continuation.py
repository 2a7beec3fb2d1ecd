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
of relative step `PARAMETER_STEP`), oriented along the previous one; each step predicts
:math:`(x, p) = (0, p_k) + s\,\tau` and corrects by Newton on :math:`G = 0,\ \tau\cdot((x, p) - (0, p_k)) = s`,
the step s halved where the corrector fails and grown (to at most ``|stop - start| / steps``) where it
converges fast. The augmented matrix stays regular at a fold, so the family is followed round it onto its
other half. Every point is an orbit of residual <= ``tol`` with its own exact (or central) Jacobian and
multipliers.

Bifurcations, as `bundleimpact.gait.Bifurcation` records:

- a **fold** where :math:`\tau_p` changes sign: p is extremal along the arclength; the arclength s* where
  :math:`\tau_p(s) = 0` is located by Brent's method (`LOCATE_TOL` in s, so p to its square), and one
  multiplier there is 1;
- a **period doubling** where :math:`\det(I + DP)` changes sign, located by Brent's method on p
  (`LOCATE_TOL`, each evaluation an orbit found by Newton at fixed p, regular there);
- a **Neimark-Sacker** point where a complex pair crosses the unit circle, located by Brent's method on
  :math:`|\mu| - 1` (`LOCATE_TOL` in p; the secant estimate where the pair turns real within the step).

The continuation ends when the family leaves the window between ``start`` and ``stop`` (at ``stop``, or back
at ``start`` after a fold), with an orbit at that bound, or after ``max_points`` orbits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from bundleimpact import _inputs as inputs
from bundleimpact._orbit_jacobian import NotDifferentiable
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.gait.continuation import Bifurcation
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.hybrid.resets import Reset
from bundleimpact.orbits import PeriodicOrbit, Symmetry, _orbit, _ReturnMap, _setup, find_periodic_orbit
from bundleimpact.robot import Robot
from bundleimpact.tolerances import LIFT_STEP, LOCATE_TOL, ORBIT_STEP, ORBIT_TOL, PARAMETER_STEP, REAL_TOL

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


def _state(o: PeriodicOrbit) -> np.ndarray:
    return np.concatenate([[o.t], o.q, o.v])


def _tests(o: PeriodicOrbit) -> tuple[float, float, float]:
    """(det(I + DP), det(I - DP), the largest modulus of a complex multiplier - 1 (-1 without one)) of an orbit."""
    eye = np.eye(len(o.jacobian))
    pair = max((abs(m) for m in o.multipliers if abs(m.imag) > REAL_TOL), default=0.0)
    return float(np.linalg.det(eye + o.jacobian)), float(np.linalg.det(eye - o.jacobian)), float(pair - 1.0)


def _outside(o: PeriodicOrbit) -> int:
    """Complex multipliers (counted in pairs) outside the unit circle."""
    return int(sum(1 for m in o.multipliers if abs(m.imag) > REAL_TOL and abs(m) > 1.0))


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
        cols = []
        for i in range(len(x)):
            e = np.zeros(len(x))
            e[i] = LIFT_STEP
            cols.append((P.coordinates(*P.lift(x + e)) - P.coordinates(*P.lift(x - e))) / (2 * LIFT_STEP))
        return np.column_stack(cols)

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
            cols = []
            for i in range(len(x)):
                e = np.zeros(len(x))
                e[i] = self.step
                cols.append((self.residual(x + e, p)[0] - self.residual(x - e, p)[0]) / (2 * self.step))
            Gx = np.column_stack(cols)
        h = PARAMETER_STEP * max(1.0, abs(p))
        Gp = (self.residual(x, p + h)[0] - self.residual(x, p - h)[0]) / (2 * h)
        return np.column_stack([Gx, Gp]), G

    def ambient(self, tau: np.ndarray) -> np.ndarray:
        """The tangent (L tau_x, tau_p) in the unprojected state coordinates, comparable across charts."""
        L = self.lift_jacobian(self.home, np.zeros(len(tau) - 1))
        return np.concatenate([L @ tau[:-1], tau[-1:]])


def _null(A: np.ndarray, along: np.ndarray | None = None) -> np.ndarray:
    """The unit null vector of A (k, k + 1), with a non-negative dot product with ``along``."""
    tau = np.linalg.svd(A)[2][-1]
    return -tau if along is not None and float(tau @ along) < 0.0 else tau


@dataclass
class _Point:
    """A continued point: its orbit, parameter, chart, tangent (chart coordinates) and ambient tangent."""

    orbit: PeriodicOrbit
    p: float
    chart: _Chart
    tau: np.ndarray
    ambient: np.ndarray


def _correct(chart: _Chart, tau: np.ndarray, s: float, tol: float,
             max_iter: int) -> tuple[np.ndarray, float, np.ndarray, int, list[float]] | None:
    """Newton on G = 0, tau . z = s from z = s tau in ``chart``: (x, p, the tangent there oriented along tau (chart
    coordinates), iterations, residuals), or None if it did not converge to ``tol`` in ``max_iter`` steps."""
    z = s * tau
    history: list[float] = []
    for it in range(1, max_iter + 1):
        x, p = z[:-1], chart.p + z[-1]
        A, G = chart.jacobian(x, p)
        history.append(float(np.linalg.norm(G)))
        if history[-1] <= tol and abs(float(tau @ z) - s) <= tol:
            return x, p, _null(A, tau), it, history
        M = np.vstack([A, tau])
        z = z + np.linalg.solve(M, -np.concatenate([G, [float(tau @ z) - s]]))
    return None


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
    lo, hi = min(start, stop), max(start, stop)
    kw = dict(period=period, returns=returns, arrival=arrival, contacts=contacts, symmetry=symmetry,
              symmetry_jacobian=symmetry_jacobian, t_max=t_max, options=options, jacobian=jacobian, control=control)

    def orbit_at(p: float, g: tuple) -> PeriodicOrbit:
        return find_periodic_orbit(robot, system(p), section, g, tol=tol, step=step, **kw)  # type: ignore[arg-type]

    first = orbit_at(start, guess)
    _, method, _ = _setup(robot, system(start), section, (first.t, first.q, first.v), **kw)  # type: ignore[arg-type]
    asked = inputs.choice(jacobian, ("auto", "exact", "central"), "jacobian")

    def make(p: float) -> _ReturnMap:
        return _setup(robot, system(p), section, (first.t, first.q, first.v), **kw)[0]  # type: ignore[arg-type]

    def point(chart: _Chart, x: np.ndarray, p: float, iterations: int, history: list[float],
              previous: np.ndarray | None) -> _Point:
        """The point at chart coordinates (x, p): its own chart, orbit (exact Jacobian) and oriented tangent."""
        here = _Chart(make, p, *chart.map(p).lift(x), step, chart.method, asked)
        A, _ = here.jacobian(np.zeros(len(x)), p)
        here.home(np.zeros(len(x)))  # the orbit's run, from the base
        o = _orbit(here.home, step, here.method, asked, iterations, history)
        t_new = _null(A)
        amb = here.ambient(t_new)
        if previous is not None and float(amb @ previous) < 0.0:
            t_new, amb = -t_new, -amb
        elif previous is None and t_new[-1] * span < 0.0:
            t_new, amb = -t_new, -amb
        return _Point(o, p, here, t_new, amb)

    chart0 = _Chart(make, start, first.t, first.q, first.v, step, method, asked)
    pts = [point(chart0, np.zeros(len(chart0.basis)), start, first.iterations, list(first.residuals), None)]
    arc = [0.0]
    bifs: list[Bifurcation] = []
    ds_max = abs(span) / steps
    ds = ds_max
    message = f"stopped after max_points = {max_points} orbits"
    while len(pts) < max_points:
        a = pts[-1]
        try:
            got = _correct(a.chart, a.tau, ds, tol, _CORRECTOR_ITER)
            new = None if got is None else point(a.chart, got[0], got[1], got[3], got[4], a.ambient)
        except BundleImpactError as err:  # no return to the section near the prediction
            got, new, why = None, None, str(err)
        else:
            why = f"the corrector did not converge to {tol:.0e} in {_CORRECTOR_ITER} steps"
        if new is None or new.orbit.residual > tol:
            ds *= 0.5
            if ds < min_step * abs(span):
                message = f"stopped at p = {a.p:.9g}: no orbit within an arclength step of {ds:.1e} ({why})"
                break
            continue
        used = ds
        if got is not None and got[3] <= 3:
            ds = min(1.5 * ds, ds_max)
        bound = hi if new.p > hi else lo if new.p < lo else None
        if bound is not None:  # leaving the window: the orbit at the bound, from the interpolated state
            w = (bound - a.p) / (new.p - a.p)
            try:
                o = orbit_at(bound, (a.orbit.t + w * (new.orbit.t - a.orbit.t),
                                     pin.interpolate(robot.model, a.orbit.q, new.orbit.q, w),
                                     a.orbit.v + w * (new.orbit.v - a.orbit.v)))
            except BundleImpactError as err:
                message = f"left the window at p = {new.p:.9g}, with no orbit found at p = {bound:g} ({err})"
                break
            new, used = _Point(o, bound, a.chart, a.tau, a.ambient), w * used
        fold = a.tau[-1] * new.tau[-1] < 0.0 and bound is None
        if fold:
            bifs.append(_fold(a, used, tol, returns, point))
        else:
            _watch(a, new, returns, orbit_at, bifs)
        pts.append(new)
        arc.append(arc[-1] + used)
        if bound is not None:
            message = f"reached stop = {stop:g}" if bound == stop else f"came back to start = {start:g} after a fold"
            break
    orbits = tuple(p.orbit for p in pts)
    mult = np.array([o.multipliers for o in orbits])
    return OrbitFamily(np.array([p.p for p in pts]), orbits, mult, tuple(bifs), message, np.array(arc))


_CORRECTOR_ITER = 8
"""Newton steps of the pseudo-arclength corrector before the step is halved."""


def _watch(a: _Point, b: _Point, returns: int, orbit_at: Callable[[float, tuple], PeriodicOrbit],
           bifs: list[Bifurcation]) -> None:
    """Period doublings (located) and Neimark-Sacker points (secant) between two points without a fold."""
    oa, ob = a.orbit, b.orbit
    if _tests(oa)[0] * _tests(ob)[0] < 0.0:
        bifs.append(_locate(orbit_at, "period-doubling", a.p, b.p, oa, ob, returns, 0))
    if _outside(oa) != _outside(ob):
        if _tests(oa)[2] * _tests(ob)[2] < 0.0:  # a complex pair on both sides: Brent on |mu| - 1
            bifs.append(_locate(orbit_at, "neimark-sacker", a.p, b.p, oa, ob, returns, 2))
        else:  # the pair turns real in the step: the secant estimate of |mu| = 1
            ra = max((abs(m) for m in oa.multipliers if abs(m.imag) > REAL_TOL), default=1.0)
            rb = max((abs(m) for m in ob.multipliers if abs(m.imag) > REAL_TOL), default=1.0)
            pns = a.p + (1.0 - ra) / (rb - ra) * (b.p - a.p) if rb != ra else b.p
            bifs.append(Bifurcation("neimark-sacker", float(pns), returns, _state(ob), ob.multipliers))


def _fold(a: _Point, ds: float, tol: float, returns: int,
          point: Callable[[_Chart, np.ndarray, float, int, list[float], np.ndarray | None], _Point]) -> Bifurcation:
    """The fold between a and the point an arclength ds further: tau_p(s) = 0 by Brent's method on s."""
    found: dict[float, tuple[float, np.ndarray, np.ndarray, int, list[float]]] = {}

    def tau_p(s: float) -> float:
        got = _correct(a.chart, a.tau, s, tol, 2 * _CORRECTOR_ITER)
        if got is None:
            raise BundleImpactError(f"the corrector failed at arclength {s:.3e} while locating a fold")
        x, p, tau, it, hist = got
        found[s] = (p, x, tau, it, hist)
        return float(tau[-1])

    s = float(brentq(tau_p, 0.0, ds, xtol=LOCATE_TOL, rtol=4 * np.finfo(float).eps))
    if s not in found:
        tau_p(s)
    p, x, _, it, hist = found[s]
    o = point(a.chart, x, p, it, hist, a.ambient).orbit
    return Bifurcation("fold", p, returns, _state(o), o.multipliers)


def _locate(orbit_at: Callable[[float, tuple], PeriodicOrbit], kind: str, pa: float, pb: float, a: PeriodicOrbit,
            b: PeriodicOrbit, returns: int, which: int) -> Bifurcation:
    """The parameter in [pa, pb] where test function ``which`` of `_tests` (0: det(I + DP), 1: det(I - DP), 2: a
    complex pair's |mu| - 1) vanishes."""
    found: dict[float, PeriodicOrbit] = {pa: a, pb: b}

    def phi(p: float) -> float:
        near = min(found, key=lambda k: abs(k - p))
        o = found.get(p) or orbit_at(p, (found[near].t, found[near].q, found[near].v))
        found[p] = o
        return _tests(o)[which]

    p = float(brentq(phi, min(pa, pb), max(pa, pb), xtol=LOCATE_TOL, rtol=4 * np.finfo(float).eps))
    near = found[min(found, key=lambda k: abs(k - p))]
    o = found.get(p) or orbit_at(p, (near.t, near.q, near.v))
    return Bifurcation(kind, p, returns, _state(o), o.multipliers)
