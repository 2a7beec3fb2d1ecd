r"""Periodic orbits of any hybrid system: Newton on a Poincare section at a guard, with multipliers.

The section is the set of states just after an impact on one guard (``section``,
an index into ``resets``). The return map P runs `bundleimpact.simulate` from such a
state to just after the ``returns``-th next impact on that guard. The section's
coordinates are the tangent space of :math:`\{h = 0\}` at the current point:

- an **autonomous** system (``period=None``): :math:`x = (\delta q, \delta v)` with
  :math:`dh\,\delta q = 0`, 2 nv - 1 coordinates; the orbit's period is free;
- a **time-periodic** one (a moving guard, a forcing of period T; ``period`` = the
  orbit's period, a multiple of T): :math:`x = (\delta t, \delta q, \delta v)` with
  :math:`\partial_t h\,\delta t + dh\,\delta q = 0`, 2 nv coordinates, and the return
  is compared one ``period`` later.

An orthonormal basis B of that tangent space (the null space of the constraint row,
by SVD) carries x to the state :math:`(t_0 + \delta t,\ \mathrm{proj}(q_0 \oplus \delta q),\ v_0 + \delta v)`,
projected back onto the surface, and the return back to
:math:`B^T (t' - T - t_0,\ q' \ominus q_0,\ v' - v_0)`. Newton (`bundleimpact._fixed_point.newton`, the one
every periodic-orbit search of the package runs) solves :math:`P(x) = x` with the Jacobian
:math:`DP = B\,D\,B^T`, re-centred at each iterate, where D is the exact derivative of
the returned state (`bundleimpact._orbit_jacobian`: the variational equations of each phase from
pinocchio's ABA derivatives, the saltation matrix of each impact with the moving guard's
:math:`\partial_t h` and the impact map's own derivative), so Newton converges quadratically; where
that is not available (a symmetry without its Jacobian, a control without one) ``jacobian="auto"`` falls back to
central differences of step ``step``, :math:`(P(x + \epsilon e_i) - P(x - \epsilon e_i)) / 2\epsilon`
(``jacobian="central"`` asks for them, ``"exact"`` refuses the system instead, naming why).
The **multipliers** are the eigenvalues of DP at the fixed point (`bundleimpact._fixed_point.multipliers`): the
orbit is asymptotically stable when all lie inside the unit circle.

A ``symmetry`` (q, v) -> (q, v) maps the returned state before it is compared (a
walker's leg swap and slope translation): a fixed point of the map modulo it.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact._control_jacobian import check_control, check_jacobian, extrapolated_columns
from bundleimpact._fixed_point import central, multipliers, newton
from bundleimpact._orbit_jacobian import NotDifferentiable, return_derivative, unsupported
from bundleimpact.errors import BundleImpactError, GuardError, InvalidInputError
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.options import SimulationOptions, resolve
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, SimulationResult
from bundleimpact.hybrid.simulate import simulate
from bundleimpact.robot import Robot
from bundleimpact.tolerances import LEAVING_TOL, ORBIT_STEP, ORBIT_TOL

Symmetry = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit through the Poincare section at a guard.

    Attributes:
        t: Time [s] of the impact on the section the orbit starts from: for a time-periodic system its phase, in
            [0, period) (the search's iterate time modulo the period).
        q: Configuration (nq,) on the section guard at t.
        v: Velocity (nv,) just after the impact.
        period: Time [s] from that impact to the ``returns``-th next one.
        multipliers: Eigenvalues of the return map's Jacobian (complex array, by decreasing modulus).
        jacobian: DP in the section's coordinates (k, k).
        basis: The section coordinates' basis B (rows: [t,] tangent of q, v), at the fixed point.
        residual: |P(x) - x| at the fixed point.
        iterations: Newton iterations taken.
        step: The central-difference step of the Jacobian (used only when ``method`` is "central").
        run: The simulation of one period from the fixed point.
        method: How the Jacobian was computed: "exact" or "central".
        residuals: |P(x) - x| at each Newton iterate, the last one the fixed point's.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    period: float
    multipliers: np.ndarray
    jacobian: np.ndarray
    basis: np.ndarray
    residual: float
    iterations: int
    step: float
    run: SimulationResult
    method: str = "central"
    residuals: tuple[float, ...] = ()

    @property
    def stable(self) -> bool:
        """All multipliers strictly inside the unit circle."""
        return bool(np.all(np.abs(self.multipliers) < 1.0))


class _ReturnMap:
    """P on the section at the guard of ``resets[section]``, in the coordinates of a base point."""

    def __init__(self, robot: Robot, resets: list[Reset], section: int, arrival: int, period: float | None,
                 returns: int, symmetry: Symmetry | None, contacts: list[Contact], t_max: float,
                 options: SimulationOptions, symmetry_jacobian: Callable | None = None,
                 control: Callable | None = None) -> None:
        self.robot, self.resets, self.section, self.arrival, self.period = robot, resets, section, arrival, period
        self.returns, self.symmetry, self.t_max, self.options = returns, symmetry, t_max, options
        self.contacts = contacts
        self.symmetry_jacobian = symmetry_jacobian
        self.control = control
        self.guard = resets[section].guard
        stop = copy.copy(resets[arrival])
        stop.terminal = True
        self.stopping = [stop if i == arrival else r for i, r in enumerate(resets)]
        self.timed = period is not None
        self.nv = robot.model.nv
        self.step, self.method, self.asked = ORBIT_STEP, "central", "central"  # how `derivative` takes DP

    def residual(self, state: tuple[float, np.ndarray, np.ndarray]) -> np.ndarray:
        """F = P(0) in the chart re-centred at ``state`` (the core's `ReturnMap` protocol); a time-periodic system's
        iterate time taken modulo the period (P is invariant under a shift by it).

        Raises:
            BundleImpactError: Newton diverged: its step moved the iterate's time by more than t_max.
            GuardError: no return to the section from the iterate.
        """
        t, q, v = state
        if self.timed:
            previous = getattr(self, "t0", t)
            if not abs(t - previous) <= self.t_max:
                raise BundleImpactError(f"no periodic orbit found from this guess: Newton diverged: its step moved "
                                        f"the iterate's time from t = {previous:.9g} s to t = {t:.6g} s (q = "
                                        f"{np.round(q, 6).tolist()}, v = {np.round(v, 6).tolist()}): try a guess "
                                        "closer to the orbit")
            assert self.period is not None
            t = t % self.period
            state = (t, self.guard.at(t).project(q), v)
        self.rebase(*state)
        return self(np.zeros(self.basis.shape[0]))[0]

    def derivative(self) -> np.ndarray:
        """DP at the last `residual`'s state: exact where it can be, else (asked "auto") central differences."""
        J, self.method = _jacobian(self, np.zeros(self.basis.shape[0]), self.step, self.method, self.asked)
        return J

    def rebase(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Centre the coordinates at (t, q, v) (q on the guard at t)."""
        self.t0, self.q0, self.v0 = t, q, v
        surface = self.guard.at(t)
        dh = surface.checked_gradient(q)
        ht = surface.time_derivative(q) if self.guard.moving else 0.0  # type: ignore[attr-defined]
        row = np.concatenate([[ht] if self.timed else [], dh, np.zeros(self.nv)])
        _, _, vt = np.linalg.svd(row[None, :])
        self.basis = vt[1:]  # orthonormal rows spanning {x : row . x = 0}

    def lift(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """The state (t, q, v) on the section of coordinates x."""
        d = x @ self.basis
        k = 1 if self.timed else 0
        t = self.t0 + (d[0] if self.timed else 0.0)
        q = pin.integrate(self.robot.model, self.q0, d[k:k + self.nv])
        return t, self.guard.at(t).project(q), self.v0 + d[k + self.nv:]

    def flow(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, SimulationResult]:
        """The state just after the ``returns``-th next impact on the section, and the last return's run
        (all of them in ``self.runs``)."""
        self.runs: list[SimulationResult] = []
        for _ in range(self.returns):
            run = simulate(self.robot, q, v, t0=t, t_final=t + self.t_max, guards=self.stopping,
                           contacts=self.contacts, options=self.options, control=self.control)
            last = run.events[-1] if run.events else None
            if last is None or last.kind is not EventKind.IMPACT or last.guard_index != self.arrival \
                    or run.status != "finished" or run.t[-1] >= t + self.t_max:
                raise GuardError(f"no return to the section {self.guard.name!r} within t_max = {self.t_max:g} s "
                                 f"from t = {t:.9g} s ({run.status}: {run.message})")
            t, q, v = float(run.t[-1]), run.q[-1], run.v[-1]
            self.runs.append(run)
        return t, q, v, run

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, float, SimulationResult]:
        """(P(x) in the base coordinates, the return time, the run)."""
        t, q, v = self.lift(x)
        self.lifted = (q, v)  # before the simulation projects v onto the contacts
        t1, q1, v1, run = self.flow(t, q, v)
        self.returned = (q1, v1)  # before the symmetry: where its Jacobian is taken
        if self.symmetry is not None:
            q1, v1 = self.symmetry(q1, v1)
            q1, v1 = self.robot.check_q(q1), self.robot.check_v(v1)
        self.compared = q1
        d = np.concatenate([[t1 - self.period - self.t0] if self.period is not None else [],
                            pin.difference(self.robot.model, self.q0, q1), v1 - self.v0])
        self.last = (self.basis @ d, t1 - t, run)
        return self.last

    def state_jacobian(self) -> np.ndarray:
        """D: the derivative of the compared returned state ([t,] q, v), symmetry included, with respect to the
        lifted one, from the runs of the last evaluation of P (see the module)."""
        D = return_derivative(self.robot, self.resets, self.runs, self.contacts, self.lifted, control=self.control)
        if self.symmetry_jacobian is not None:
            n = 2 * self.nv
            DS = inputs.array(self.symmetry_jacobian(*self.returned), (n, n), "symmetry_jacobian(q, v)")
            D[1:] = DS @ D[1:]
        model = self.robot.model
        if model.nq != model.nv:  # tangent at q -> the chart's q (-) q0: pin.dDifference on both sides
            nv = self.nv
            out = pin.dDifference(model, self.q0, self.compared, pin.ARG1)
            into = pin.dDifference(model, self.q0, self.lifted[0], pin.ARG1)
            D[1:1 + nv] = out @ D[1:1 + nv]
            D[:, 1:1 + nv] = np.linalg.solve(into.T, D[:, 1:1 + nv].T).T
        return D if self.timed else D[1:, 1:]

    def exact_jacobian(self) -> np.ndarray:
        """DP at x = 0 from the runs of the last evaluation of P at x = 0: B D B^T (see the module)."""
        return self.basis @ self.state_jacobian() @ self.basis.T

    def coordinates(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The unprojected section coordinates ([t - t0,] q - q0, v - v0) of a state (``basis`` @ them: x)."""
        return np.concatenate([[t - self.t0] if self.timed else [], pin.difference(self.robot.model, self.q0, q),
                               v - self.v0])

    def jacobian(self, x: np.ndarray, eps: float) -> np.ndarray:
        """DP at x by central differences of step eps."""
        return central(lambda y: self(y)[0], x, eps)


def _jacobian(P: _ReturnMap, x: np.ndarray, step: float, method: str, asked: str) -> tuple[np.ndarray, str]:
    """(DP at x, the method used): exact where it can be, else (asked "auto") central differences.

    Raises:
        InvalidInputError: ``asked`` is "exact" and an event of the return is not differentiated (named).
    """
    if method == "exact":
        try:
            return P.exact_jacobian(), "exact"
        except NotDifferentiable as err:
            if asked == "exact":
                raise InvalidInputError(f"no exact Jacobian for this return: {err} (use jacobian='central')") from None
    return P.jacobian(x, step), "central"


def find_periodic_orbit(
    robot: Robot,
    resets: Sequence[Guard | Reset],
    section: int,
    guess: tuple,
    *,
    period: float | None = None,
    returns: int = 1,
    symmetry: Symmetry | None = None,
    symmetry_jacobian: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    contacts: Sequence[Contact] = (),
    arrival: int | None = None,
    control: Callable | None = None,
    tol: float = ORBIT_TOL,
    max_iter: int = 30,
    step: float = ORBIT_STEP,
    jacobian: str = "auto",
    t_max: float = 100.0,
    options: SimulationOptions | None = None,
) -> PeriodicOrbit:
    """A periodic orbit of the hybrid system (robot, resets) through the section at ``resets[section]``.

    Args:
        robot: The robot.
        resets: Guards (elastic impacts) or `Reset` objects, as for `bundleimpact.simulate`.
        section: Index of the reset whose impacts form the Poincare section.
        guess: (t, q, v) or (q, v) (then t = 0): a state just after an impact on the section (q is projected onto
            it), its velocity leaving the section's guard (dh/dt >= 0 there).
        period: The orbit's period [s] for a time-periodic system (a multiple of its forcing period);
            None for an autonomous one (then the period is found).
        returns: Impacts on the section per period (>= 1).
        symmetry: Optional map (q, v) -> (q, v) applied to the returned state before comparing.
        symmetry_jacobian: Its Jacobian (q, v) -> d(q', v') / d(q, v) (2 nv, 2 nv) in tangent coordinates, for the
            exact Jacobian of a system with a symmetry.
        contacts: Contacts active just after the section's impact (a stance foot), as for `simulate`;
            with contacts, ``returns`` must be 1 (the contact set after an intermediate impact is not carried).
        arrival: Index of the reset whose impact ends a return (default ``section``); with a ``symmetry``
            that maps its guard onto the section's (a walker's other foot).
        control: Torques tau(t, q, v) (or (t, q, v, contacts)) as for `simulate`, or None; differentiated
            exactly for a `bundleimpact.legged.JointPD` or a control with a ``jacobian`` attribute returning
            (dtau/dq, dtau/dv, dtau/dt) (`bundleimpact._control_jacobian`), else by central differences.
        tol: Newton stops when |P(x) - x| <= tol (> 0).
        max_iter: Newton steps (>= 1; P is evaluated at most max_iter + 1 times).
        step: Central-difference step of the Jacobian (> 0), in the section's coordinates.
        jacobian: "auto" (exact where the system allows it, else central differences), "exact" or "central".
            "auto" falls back (named in `bundleimpact._orbit_jacobian`) for symmetries or controls without a Jacobian,
            contacts on moving surfaces but a VibratingTable, pulling or coupled releases, strikes on several guards.
        t_max: Longest time [s] allowed for one return (> 0).
        options: Simulation options (`SimulationOptions`; tolerances 1e-12 by default).

    Returns:
        The `PeriodicOrbit`.

    Raises:
        InvalidInputError: bad arguments (a guess whose velocity goes into the section's guard, a
            ``symmetry_jacobian`` or a control's ``jacobian`` that central differences contradict at the guess:
            what and by how much, named), or ``jacobian="exact"`` for a system it cannot differentiate (the
            reason is named).
        GuardError: no return to the section from an iterate.
        BundleImpactError: Newton did not converge within ``max_iter`` (the last residual is given), or diverged
            (its step moved the iterate's time by more than ``t_max``; the iterate is given).
    """
    P, method, guess = _setup(robot, resets, section, guess, period=period, returns=returns, symmetry=symmetry,
                              symmetry_jacobian=symmetry_jacobian, contacts=contacts, arrival=arrival, t_max=t_max,
                              options=options, jacobian=jacobian, control=control)
    tol, P.step = inputs.positive(tol, "tol"), inputs.positive(step, "step")
    P.method, P.asked = method, jacobian
    max_iter = inputs.count(max_iter, "max_iter")
    _, history = newton(P, guess, tol=tol, max_iter=max_iter, failure="no periodic orbit found from this guess")
    return _orbit(P, P.step, P.method, jacobian, len(history), history)


def _orbit(P: _ReturnMap, step: float, method: str, asked: str, iterations: int, history: list[float]) -> PeriodicOrbit:
    """The `PeriodicOrbit` at P's base point, P having just been evaluated at x = 0 there."""
    x = np.zeros(P.basis.shape[0])
    F, time, run = P.last
    J, method = _jacobian(P, x, step, method, asked)
    if method == "central":
        F, time, run = P(x)
    return PeriodicOrbit(P.t0, P.q0.copy(), P.v0.copy(), time, multipliers(J), J, P.basis.copy(),
                         float(np.linalg.norm(F)), iterations, step, run, method, tuple(history))


def _setup(robot: Robot, resets: Sequence[Guard | Reset], section: int, guess: tuple, *, period: float | None,
           returns: int, symmetry: Symmetry | None, symmetry_jacobian: Callable | None, contacts: Sequence[Contact],
           arrival: int | None, t_max: float, options: SimulationOptions | None,
           jacobian: str,
           control: Callable | None = None) -> tuple[_ReturnMap, str, tuple[float, np.ndarray, np.ndarray]]:
    """The checked return map of find_periodic_orbit's arguments, the Jacobian method it takes ("exact" or
    "central") and the guess (t, q, v) with q projected onto the section.

    Raises:
        InvalidInputError: bad arguments (see `find_periodic_orbit`).
    """
    if not isinstance(robot, Robot):
        raise InvalidInputError(f"robot must be a Robot, got {type(robot).__name__}")
    items = [resets] if isinstance(resets, Guard | Reset) else resets
    if isinstance(items, str | bytes) or not isinstance(items, Sequence) or not items:
        raise InvalidInputError(f"resets must be a non-empty list of Guards or Resets, got {type(resets).__name__}")
    if not all(isinstance(r, Guard | Reset) and (r.guard if isinstance(r, Reset) else r).robot is robot
               for r in items):
        raise InvalidInputError(f"resets must be Guards or Resets of {robot.name}")
    rs = [r if isinstance(r, Reset) else Reset(r) for r in items]
    section = inputs.count(section, "section", minimum=0)
    if section >= len(rs):
        raise InvalidInputError(f"section must index the resets (0 .. {len(rs) - 1}), got {section}")
    if not isinstance(guess, tuple | list) or len(guess) not in (2, 3):
        raise InvalidInputError("guess must be (t, q, v) or (q, v)")
    t0 = inputs.real(guess[0], "guess t") if len(guess) == 3 else 0.0
    q0, v0 = robot.check_q(guess[-2]), robot.check_v(guess[-1])
    if period is not None:
        period = inputs.positive(period, "period")
    returns = inputs.count(returns, "returns")
    arrival = section if arrival is None else inputs.count(arrival, "arrival", minimum=0)
    if arrival >= len(rs):
        raise InvalidInputError(f"arrival must index the resets (0 .. {len(rs) - 1}), got {arrival}")
    if isinstance(contacts, Contact):
        contacts = [contacts]
    if isinstance(contacts, str | bytes) or not isinstance(contacts, Sequence) or not all(
            isinstance(c, Contact) and c.robot is robot for c in contacts):
        raise InvalidInputError(f"contacts must be a list of Contacts of {robot.name}")
    if contacts and returns > 1:
        raise InvalidInputError("with contacts, returns must be 1 (the contact set after an intermediate impact "
                                "is not carried over)")
    if symmetry is not None and not callable(symmetry):
        raise InvalidInputError(f"symmetry must be a callable (q, v) -> (q, v), got {type(symmetry).__name__}")
    t_max = inputs.positive(t_max, "t_max")
    opts = resolve(options, SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14))
    jacobian = inputs.choice(jacobian, ("auto", "exact", "central"), "jacobian")
    if symmetry_jacobian is not None and not callable(symmetry_jacobian):
        raise InvalidInputError(f"symmetry_jacobian must be a callable (q, v) -> (2 nv, 2 nv) array, got "
                                f"{type(symmetry_jacobian).__name__}")
    if control is not None and not callable(control):
        raise InvalidInputError(f"control must be a callable tau(t, q, v), got {type(control).__name__}")
    why = unsupported(robot, rs, list(contacts), symmetry, symmetry_jacobian, control)
    if jacobian == "exact" and why is not None:
        raise InvalidInputError(f"no exact Jacobian for this system: {why} (use jacobian='central')")
    method = "exact" if jacobian == "exact" or (jacobian == "auto" and why is None) else "central"
    if rs[section].guard.moving and period is None:
        raise InvalidInputError("a section on a moving guard needs the orbit's period (a multiple of the forcing's)")
    P = _ReturnMap(robot, rs, section, arrival, period, returns, symmetry, list(contacts), t_max, opts,
                   symmetry_jacobian, control)
    surface = rs[section].guard.at(t0)
    q0 = surface.project(q0)
    rate = surface.rate(q0, v0)
    if not rate >= -LEAVING_TOL * (1.0 + float(np.abs(surface.checked_gradient(q0)).max() * np.abs(v0).max())):
        raise InvalidInputError(f"the guess is not a state just after an impact on the section {surface.name!r}: its "
                                f"velocity goes into the guard (dh/dt = {rate:.6g} < 0 at t = {t0:.6g} s); give the "
                                "velocity after the impact (leaving the guard)")
    if symmetry is not None and symmetry_jacobian is not None:
        _check_symmetry(robot, symmetry, symmetry_jacobian, q0, v0)
    check_control(robot, control, tuple(c.frame for c in contacts), t0, q0, v0)
    return P, method, (t0, q0, v0)


def _check_symmetry(robot: Robot, symmetry: Symmetry, symmetry_jacobian: Callable, q: np.ndarray,
                    v: np.ndarray) -> None:
    r"""Refuse a ``symmetry_jacobian`` that central differences of ``symmetry`` contradict at the guess (q, v):
    column i of d(q', v')/d(q, v) is :math:`(S(x \oplus h e_i) \ominus S(x) - S(x \oplus -h e_i) \ominus S(x)) / 2h`
    in tangent coordinates (``pin.integrate`` / ``pin.difference``), extrapolated (`extrapolated_columns`).

    Raises:
        InvalidInputError: the symmetry or its Jacobian fails or has a bad shape, or they disagree beyond
            JACOBIAN_CHECK_TOL (the entry and by how much, named).
    """
    model, nv = robot.model, robot.model.nv

    def image(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = symmetry(q, v)
        if not isinstance(out, tuple | list) or len(out) != 2:
            raise InvalidInputError("symmetry(q, v) must return (q, v)")
        return robot.check_q(out[0]), robot.check_v(out[1])

    qs, vs = image(q, v)
    unit = np.eye(2 * nv)

    def moved(i: int, h: float) -> np.ndarray:
        d = h * unit[i]
        q1, v1 = image(pin.integrate(model, q, d[:nv]), v + d[nv:])
        return np.concatenate([pin.difference(model, qs, q1), v1 - vs])

    fd = extrapolated_columns(moved, 2 * nv)
    given = inputs.array(symmetry_jacobian(q, v), (2 * nv, 2 * nv), "symmetry_jacobian(q, v)")
    size = float(np.abs(vs).max())  # the image's velocity (its configuration enters through differences only)
    check_jacobian("symmetry_jacobian(q, v)", "the symmetry", given, fd, size,
                   f"the guess q = {np.round(q, 6).tolist()}, v = {np.round(v, 6).tolist()}")
