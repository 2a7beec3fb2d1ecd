r"""Continuation of the periodic orbits of any hybrid system over a parameter, with its bifurcations.

The system at parameter p is ``system(p)``: its resets (guards or `Reset` objects), as for
`bundleimpact.find_periodic_orbit`, which corrects each point (Newton with the exact Jacobian where the
system allows it). The parameter is stepped from ``start`` towards ``stop`` (natural-parameter
continuation, the step halved where Newton fails), each corrector started from the secant predictor
through the last two orbits' section states :math:`(t, q, v)`. Along the family the multipliers
:math:`\mu` of DP are watched by the test functions

.. math::
    \phi_{pd}(p) = \det(I + DP), \qquad \phi_{fold}(p) = \det(I - DP),

a sign change of :math:`\phi_{pd}` between two points is a **period doubling** (a real multiplier through
-1), located by Brent's method on :math:`\phi_{pd}` to `LOCATE_TOL` in p (each evaluation an orbit found
by Newton from the nearer bracket's); a sign change of :math:`\phi_{fold}` is a **fold** (a multiplier
through +1: the family turns back, which natural-parameter continuation cannot follow, so it stops there
and says so), located the same way; a complex pair crossing the unit circle is a **Neimark-Sacker**
point, at the secant estimate of :math:`|\mu| = 1`. Bifurcations are `bundleimpact.gait.Bifurcation`
records, as for the walkers' families (`bundleimpact.gait.continue_gait`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from bundleimpact import _inputs as inputs
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.gait.continuation import Bifurcation
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.hybrid.resets import Reset
from bundleimpact.orbits import PeriodicOrbit, Symmetry, find_periodic_orbit
from bundleimpact.robot import Robot
from bundleimpact.tolerances import LOCATE_TOL, ORBIT_TOL, REAL_TOL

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
    """

    parameters: np.ndarray
    orbits: tuple[PeriodicOrbit, ...]
    multipliers: np.ndarray
    bifurcations: tuple[Bifurcation, ...]
    message: str

    @property
    def stable(self) -> np.ndarray:
        """Whether each point's orbit is asymptotically stable (n,) bool."""
        return np.array([o.stable for o in self.orbits])


def _state(o: PeriodicOrbit) -> np.ndarray:
    return np.concatenate([[o.t], o.q, o.v])


def _tests(o: PeriodicOrbit) -> tuple[float, float]:
    """(det(I + DP), det(I - DP)) of an orbit."""
    eye = np.eye(len(o.jacobian))
    return float(np.linalg.det(eye + o.jacobian)), float(np.linalg.det(eye - o.jacobian))


def _outside(o: PeriodicOrbit) -> int:
    """Complex multipliers (counted in pairs) outside the unit circle."""
    return int(sum(1 for m in o.multipliers if abs(m.imag) > REAL_TOL and abs(m) > 1.0))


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
    steps: int = 20,
    min_step: float = 1e-6,
    jacobian: str = "auto",
    tol: float = ORBIT_TOL,
    t_max: float = 100.0,
    options: SimulationOptions | None = None,
) -> OrbitFamily:
    """The family of periodic orbits of ``system(p)`` for p from ``start`` to ``stop``, with its bifurcations.

    Args:
        robot: The robot.
        system: Callable p -> the resets of the system at p (guards or `Reset` objects).
        guess: (t, q, v) or (q, v) near the orbit at ``start``, as for `find_periodic_orbit`.
        start: First parameter value.
        stop: Last parameter value (!= start).
        period: The orbits' period [s] for a time-periodic system (as for `find_periodic_orbit`); None if autonomous.
        section: Index of the reset whose impacts form the Poincare section.
        returns: Impacts on the section per period (>= 1).
        arrival: Index of the reset whose impact ends a return (default ``section``).
        contacts: Contacts active just after the section's impact, the same at every p (`find_periodic_orbit`).
        symmetry: A map (q, v) -> (q, v) applied to the returned state, the same at every p.
        symmetry_jacobian: Its Jacobian (q, v) -> (2 nv, 2 nv), for the exact Jacobian.
        steps: Parameter steps from start to stop (>= 1); a step is halved where Newton fails.
        min_step: Smallest step, as a fraction of |stop - start| (> 0): the continuation stops below it.
        jacobian: "auto", "exact" or "central" (`find_periodic_orbit`).
        tol: Newton's tolerance on |P(x) - x|.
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
    steps = inputs.count(steps, "steps")
    min_step = inputs.positive(min_step, "min_step")
    span = stop - start

    def orbit_at(p: float, g: tuple) -> PeriodicOrbit:
        return find_periodic_orbit(robot, system(p), section, g, period=period, returns=returns, arrival=arrival,
                                   contacts=contacts, symmetry=symmetry, symmetry_jacobian=symmetry_jacobian,
                                   jacobian=jacobian, tol=tol, t_max=t_max, options=options)

    def as_guess(x: np.ndarray) -> tuple:
        nq = robot.model.nq
        return (float(x[0]), x[1:1 + nq], x[1 + nq:])

    points = [orbit_at(start, guess)]
    params = [start]
    bifs: list[Bifurcation] = []
    ds = span / steps
    message = f"reached stop = {stop:g}"
    while (params[-1] - stop) * math.copysign(1.0, span) < 0.0:
        p = params[-1] + ds
        if (p - stop) * math.copysign(1.0, span) > 0.0:
            p = stop
        x = _state(points[-1])
        if len(points) > 1:  # secant predictor through the last two section states
            x = x + (p - params[-1]) / (params[-1] - params[-2]) * (x - _state(points[-2]))
        try:
            o = orbit_at(p, as_guess(x))
        except BundleImpactError as err:  # Newton failed or no return: a smaller step
            ds *= 0.5
            if abs(ds) < min_step * abs(span):
                message = f"stopped at p = {params[-1]:.9g}: no orbit within a step of {abs(ds):.1e} ({err})"
                break
            continue
        a, b = points[-1], o
        (pd_a, fold_a), (pd_b, fold_b) = _tests(a), _tests(b)
        if pd_a * pd_b < 0.0:
            bifs.append(_locate(orbit_at, "period-doubling", params[-1], p, a, b, returns, 0))
        if fold_a * fold_b < 0.0:
            bifs.append(_locate(orbit_at, "fold", params[-1], p, a, b, returns, 1))
            message = f"a fold at p = {bifs[-1].parameter:.9g}: the family turns back there"
            break
        if _outside(a) != _outside(b):
            ra = max(abs(m) for m in a.multipliers if abs(m.imag) > REAL_TOL) if _outside(a) or _outside(b) else 1.0
            rb = max(abs(m) for m in b.multipliers if abs(m.imag) > REAL_TOL) if _outside(a) or _outside(b) else 1.0
            pns = params[-1] + (1.0 - ra) / (rb - ra) * (p - params[-1]) if rb != ra else p
            bifs.append(Bifurcation("neimark-sacker", float(pns), returns, _state(b), b.multipliers))
        points.append(o)
        params.append(p)
    mult = np.array([o.multipliers for o in points])
    return OrbitFamily(np.array(params), tuple(points), mult, tuple(bifs), message)


def _locate(orbit_at: Callable[[float, tuple], PeriodicOrbit], kind: str, pa: float, pb: float, a: PeriodicOrbit,
            b: PeriodicOrbit, returns: int, which: int) -> Bifurcation:
    """The parameter in [pa, pb] where test function ``which`` (0: det(I + DP), 1: det(I - DP)) vanishes."""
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
