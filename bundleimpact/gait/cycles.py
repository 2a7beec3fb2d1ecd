r"""Passive gaits: limit cycles of the quotient return map, their stability, and slope sweeps.

A gait is a fixed point :math:`x^* = P(x^*)` of the return map of `Walker`
(slope translation and leg swap quotiented out), in the walker's shape
coordinates. It is found by the package's one Newton
(`bundleimpact._fixed_point.newton`, which `bundleimpact.find_periodic_orbit`
runs too) with the exact Jacobian of `bundleimpact.gait.sensitivity`, or central
differences of the simulated map; its Floquet multipliers are the eigenvalues of
:math:`DP(x^*)` on the post-strike section (`bundleimpact._fixed_point.multipliers`).
The rimless wheel's gait also has a closed form.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bundleimpact import _inputs as inputs
from bundleimpact._fixed_point import Coordinates, central, multipliers, newton
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.gait.sensitivity import PoincareJacobian, poincare_jacobian, released_foot, section_basis
from bundleimpact.gait.walker import Walker, walker_spec
from bundleimpact.hybrid.options import GAIT_OPTIONS, SimulationOptions, resolve
from bundleimpact.hybrid.simulate import SimulationResult
from bundleimpact.robot import Robot
from bundleimpact.tolerances import (
    CONTINUATION_TOL,
    ORBIT_TOL,
    PERIOD_TOL,
    QUADRATURE_TOL,
    SETTLE_TOL,
    SPOKE_TOL,
    SWEEP_NEWTON_TOL,
)


@dataclass(frozen=True)
class LimitCycle:
    """A periodic gait (a fixed point of the quotient return map).

    Attributes:
        robot: The walker's name.
        slope: Slope [rad].
        fixed_point: Shape (q_s, v_s) just after a strike, stance foot ``feet[0]`` at the origin.
        multipliers: Floquet multipliers, by decreasing modulus: the eigenvalues of DP restricted to the
            post-strike section (2 n_s - 1 of them; the section's normal direction, which P maps to zero,
            carries no multiplier).
        period: Step duration [s].
        step_length: Distance between the feet at the strike, along the slope [m].
        speed: step_length / period [m/s].
        energy_loss: Kinetic energy lost in the strike [J] (equal to the potential energy
            released by one step on the cycle).
        residual: |P(x*) - x*| at the returned point (of the map Newton solved).
        iterations: Newton iterations used.
        run: The simulation of one step of the cycle.
        residuals: |P(x_k) - x_k| at every Newton iterate, the last one ``residual``.
        jacobian: The exact `PoincareJacobian` at the fixed point (None with ``jacobian="central"``).
        mass: The walker's total mass [kg].
        gravity: Gravity's magnitude [m/s^2].
    """

    robot: str
    slope: float
    fixed_point: np.ndarray
    multipliers: np.ndarray
    period: float
    step_length: float
    speed: float
    energy_loss: float
    residual: float
    iterations: int
    run: SimulationResult
    residuals: tuple[float, ...] = ()
    jacobian: PoincareJacobian | None = None
    mass: float = math.nan
    gravity: float = math.nan

    @property
    def stable(self) -> bool:
        """All multipliers strictly inside the unit circle."""
        return bool(np.abs(self.multipliers).max() < 1.0)

    @property
    def cost_of_transport(self) -> float:
        """Mechanical energy dissipated per weight per distance along the slope, energy_loss / (m g step_length)
        (passive gaits: sin(slope) by the energy balance)."""
        return self.energy_loss / (self.mass * self.gravity * self.step_length)


JACOBIANS = ("auto", "exact", "central")
"""How `find_limit_cycle` differentiates the return map: the variational equations ("exact"), central differences
("central"), or "auto": exact where every joint has one coordinate per rate (nq = nv), else central."""


def find_limit_cycle(
    robot: Robot,
    *,
    slope: float,
    guess: np.ndarray | None = None,
    tol: float = ORBIT_TOL,
    max_iter: int = 25,
    fd_step: float = 1e-6,
    options: SimulationOptions | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    jacobian: str = "auto",
) -> LimitCycle:
    """A passive gait on a slope: Newton's method on the quotient return map, with its Floquet multipliers.

    With ``jacobian="exact"`` (what ``"auto"``, the default, picks for every walker whose joints have nq = nv,
    the shipped ones and those solved in minimal coordinates included) every Newton step uses the exact DP of
    `bundleimpact.gait.sensitivity.poincare_jacobian` (quadratic convergence), and the
    multipliers are those of the exact DP on the post-strike section; with ``"central"``,
    a central-difference DP (step ``fd_step``) of the simulated map at every iterate.

    Args:
        robot: A sagittal walker (``compass_gait``, ``rimless_wheel``).
        slope: Slope angle [rad], downhill: in (0, pi/4) (a passive walker's energy comes from the descent).
        guess: Initial shape (q_s, v_s) after a strike; by default from `default_guess`.
        tol: Newton stops when |P(x) - x| < tol.
        max_iter: Newton iteration cap.
        fd_step: Central-difference step of the Jacobian DP (``jacobian="central"``).
        options: Integrator and event options (``GAIT_OPTIONS`` if None) of the recorded run (and of the
            whole search with ``"central"``).
        rtol: Shorthand replacing ``options.rtol``.
        atol: Shorthand replacing ``options.atol``.
        jacobian: "auto", "exact" or "central".

    Raises:
        BundleImpactError: no gait found from the guess (the walker falls, or Newton does not converge).
        InvalidInputError: a bad slope, guess, tolerance, iteration cap, step, options or jacobian.
    """
    slope = inputs.real(slope, "slope")
    if not 0.0 < slope < math.pi / 4:
        raise InvalidInputError(f"slope must be downhill and below 45 deg, in (0, pi/4) rad (a passive walker's energy "
                                f"comes from the descent), got {slope:g} rad = {math.degrees(slope):g} deg")
    walker = Walker(robot, slope, options=resolve(options, GAIT_OPTIONS, rtol=rtol, atol=atol))
    tol, fd_step = inputs.positive(tol, "tol"), inputs.positive(fd_step, "fd_step")
    max_iter = inputs.count(max_iter, "max_iter")
    method = inputs.choice(jacobian, JACOBIANS, "jacobian")
    if method == "auto":
        method = "exact" if robot.model.nq == robot.model.nv else "central"
    n = len(walker.shape_q) + len(walker.shape_v)
    x = inputs.vector(default_guess(robot, slope) if guess is None else guess, n, "guess")
    if method == "exact":
        P = Coordinates(lambda y: ((j := poincare_jacobian(walker, y)).image, j), lambda y, j: j.jacobian)
        x, history = _newton(P, x, tol, max_iter, slope)
        jac = P.extra
        mult = multipliers(jac.section_jacobian)
        _, run = walker.return_map(x)
    else:
        P = Coordinates(walker.return_map, lambda y, _: central(lambda z: walker.return_map(z)[0], y, fd_step))
        x, history = _newton(P, x, tol, max_iter, slope)
        run, jac = P.extra, None
        B = section_basis(walker, x, released_foot(walker, P.px))
        mult = multipliers(B.T @ P.derivative() @ B)
    return _cycle(walker, x, mult, run, history[-1], history, jac)


def _newton(P: Coordinates, x: np.ndarray, tol: float, max_iter: int, slope: float) -> tuple[np.ndarray, list[float]]:
    """`newton` on the return map, its failures said as no gait found on the slope (the cause kept)."""
    try:
        return newton(P, x, tol=tol, max_iter=max_iter)
    except BundleImpactError as err:
        if isinstance(err, InvalidInputError):
            raise
        raise BundleImpactError(f"no gait found on the {math.degrees(slope):.6g} deg slope from the guess: {err}") \
            from None


def _cycle(walker: Walker, x: np.ndarray, mult: np.ndarray, run: SimulationResult, residual: float,
           history: list[float], jac: PoincareJacobian | None) -> LimitCycle:
    robot = walker.robot
    strike = run.impacts[-1]
    M = robot.mass_matrix(strike.q)
    loss = 0.5 * strike.v_minus @ M @ strike.v_minus - 0.5 * strike.v_plus @ M @ strike.v_plus
    new_foot = walker.strike_foot(strike)
    length = float(walker.tangent @ (walker.foot(strike.q, new_foot) - walker.foot(strike.q, walker.spec.feet[0])))
    period = run.t_final if jac is None else jac.period
    mass = float(sum(i.mass for i in robot.model.inertias))
    return LimitCycle(robot.name, walker.slope, x, mult, period, length, length / period, float(loss),
                      float(residual), len(history), run, tuple(history), jac, mass,
                      float(np.linalg.norm(robot.model.gravity.linear)))


@dataclass(frozen=True)
class RimlessWheelSteadyState:
    r"""The closed-form steady rolling of a rimless wheel (hub mass m, hub inertia I, N spokes of length l).

    With :math:`\alpha = \pi/N`, :math:`I_f = m l^2 + I` (inertia about the foot) and
    the stance spoke at angle :math:`\theta` from the vertical, one step runs from
    :math:`\theta = \gamma - \alpha` to :math:`\gamma + \alpha` with
    :math:`\tfrac12 I_f\dot\theta^2 + m g l\cos\theta` constant, and the strike
    keeps the angular momentum about the new foot:

    .. math::
        \omega_+ = c\,\omega_-,\quad c = \frac{m l^2\cos 2\alpha + I}{m l^2 + I},\qquad
        \omega_-^2 = \omega_+^2 + \frac{4 m g l \sin\gamma\sin\alpha}{I_f}

    so :math:`\omega_-^{*2} = K/(1 - c^2)` with K the last term; the return map of
    :math:`\omega_+` has the multiplier :math:`c^2`, the energy lost per strike is
    :math:`\tfrac12 I_f K = m g\,(2 l\sin\alpha)\sin\gamma`, and the period is
    :math:`\int_{\gamma-\alpha}^{\gamma+\alpha} d\theta/\dot\theta(\theta)` (quadrature).
    The wheel rolls on only if :math:`\omega_+^{*2} > 2 m g l (1 - \cos(\gamma - \alpha))/I_f` (it passes
    over the top) and the stance spoke pushes, :math:`g\cos\theta \ge l\dot\theta^2`, at both ends.

    Attributes:
        omega_minus: Angular rate just before a strike [rad/s].
        omega_plus: Angular rate just after [rad/s].
        multiplier: Nontrivial Floquet multiplier :math:`c^2`.
        period: Step duration [s].
        step_length: :math:`2 l \sin\alpha` [m].
        energy_loss: Kinetic energy lost per strike [J].
        rolls: Whether the steady state passes over the top (exists).
    """

    omega_minus: float
    omega_plus: float
    multiplier: float
    period: float
    step_length: float
    energy_loss: float
    rolls: bool


def rimless_wheel_steady_state(
    mass: float, length: float, spokes: int, hub_inertia: float, slope: float, gravity: float = 9.81
) -> RimlessWheelSteadyState:
    """The closed form of `RimlessWheelSteadyState` for the given parameters.

    Args:
        mass: Hub mass m [kg], > 0.
        length: Spoke length l [m], > 0.
        spokes: Number of spokes N, >= 3.
        hub_inertia: Hub inertia I about its axis [kg m^2], >= 0.
        slope: Slope angle gamma [rad], in [0, pi/2) (downhill rolling).
        gravity: Gravity g [m/s^2], > 0.

    Raises:
        InvalidInputError: a parameter that is not a number in its range, or parameters so far apart in scale
            that the strike loses no energy in float64 (:math:`c^2 = 1`: m l^2 vanishes next to I).
    """
    from scipy.integrate import quad

    mass, length = inputs.positive(mass, "mass"), inputs.positive(length, "length")
    spokes = inputs.count(spokes, "spokes", minimum=3)
    hub_inertia = inputs.real(hub_inertia, "hub_inertia", low=0.0)
    slope = inputs.real(slope, "slope", low=0.0, high=math.pi / 2, high_open=True)
    gravity = inputs.positive(gravity, "gravity")
    alpha = math.pi / spokes  # l * l below: float's ** raises OverflowError where * gives inf
    inertia_foot = mass * length * length + hub_inertia
    c = (mass * length * length * math.cos(2 * alpha) + hub_inertia) / inertia_foot
    K = 4 * mass * gravity * length * math.sin(slope) * math.sin(alpha) / inertia_foot
    if not (math.isfinite(inertia_foot) and math.isfinite(K) and 1 - c**2 > 0):
        raise InvalidInputError(f"the rimless wheel's m l^2 = {mass * length * length:.3g}, hub_inertia = "
                                f"{hub_inertia:.3g} and m g l = {mass * gravity * length:.3g} give no finite steady "
                                "state in float64")
    w_minus = math.sqrt(K / (1 - c**2))
    w_plus = c * w_minus
    over = 2 * mass * gravity * length / inertia_foot

    def rate(theta: float) -> float:
        return math.sqrt(w_plus**2 + over * (math.cos(slope - alpha) - math.cos(theta)))

    # it passes over the top, and the spoke pushes (N = m (g cos(theta) - l w^2) >= 0) at both ends of the step
    rolls = (w_plus**2 > over * (1 - math.cos(slope - alpha))
             and gravity * math.cos(slope + alpha) >= length * w_minus**2
             and gravity * math.cos(slope - alpha) >= length * w_plus**2)
    period = quad(lambda th: 1.0 / rate(th), slope - alpha, slope + alpha, epsabs=QUADRATURE_TOL,
                  epsrel=QUADRATURE_TOL)[0] if rolls else math.inf
    return RimlessWheelSteadyState(w_minus, w_plus, c**2, period, 2 * length * math.sin(alpha),
                                   0.5 * inertia_foot * K, rolls)


def rimless_wheel_parameters(robot: Robot) -> dict[str, float]:
    """mass, length, spokes, hub_inertia and gravity of a rimless wheel model (read from pinocchio's model)."""
    model = robot.model
    spec = walker_spec(robot)
    jid = robot.joint_id(spec.spoke_joint)  # type: ignore[arg-type]  # a wheel has a spoke joint
    tip = model.frames[robot.frame_id(spec.feet[0])].placement.translation
    return {
        "mass": float(sum(i.mass for i in model.inertias)),
        "length": float(np.linalg.norm(tip)),
        "spokes": len(spec.feet),
        "hub_inertia": float(model.inertias[jid].inertia[1, 1]),
        "gravity": float(-model.gravity.linear[2]),
    }


def default_guess(robot: Robot, slope: float) -> np.ndarray:
    """A starting shape for Newton: the closed form for the rimless wheel, a tabulated gait for the compass gait."""
    if robot.name == "rimless_wheel":
        p = rimless_wheel_parameters(robot)
        steady = rimless_wheel_steady_state(slope=slope, **p)  # type: ignore[arg-type]  # spokes is an int
        if not steady.rolls:
            raise BundleImpactError(f"the rimless wheel has no rolling gait on a {math.degrees(slope):.3g} deg slope")
        return _wheel_shape(robot, slope, steady.omega_plus)
    if robot.name == "compass_gait":
        # the gait at 3 degrees (Goswami's walker: m_hip = 10, m_leg = 5, a = b = 0.5), continued in 0.5 degree steps
        known, x = math.radians(3.0), np.array([0.21867, -0.32339, -1.09238, -0.37737])
        steps = int(math.ceil(abs(slope - known) / math.radians(0.5)))
        for s in np.linspace(known, slope, steps + 1)[1:-1]:
            x = find_limit_cycle(robot, slope=float(s), guess=x, tol=SWEEP_NEWTON_TOL, rtol=CONTINUATION_TOL,
                                 atol=CONTINUATION_TOL).fixed_point
        return x
    if robot.name in _PUBLISHED:  # a published state, continued to the slope asked for
        known, x = _PUBLISHED[robot.name]
        steps = int(math.ceil(abs(slope - known) / 0.002))
        for s in np.linspace(known, slope, steps + 1)[1:-1]:
            x = find_limit_cycle(robot, slope=float(s), guess=x, tol=SWEEP_NEWTON_TOL).fixed_point
        return x
    raise InvalidInputError(f"no default guess for {robot.name}: pass guess=")


_PUBLISHED = {
    # Garcia et al. 1998 at 0.009: theta = 0.200311, theta' = -0.199832 in t sqrt(g/l), as our shape (g = 9.81, l = 1)
    "simplest_walker": (0.009, np.array([0.191311, -0.209311, -0.625894, -0.576335])),
    # near Hsu Chen 2007's initial state of McGeer's kneed walker at 0.0504
    "kneed_walker": (0.0504, np.array([0.1877, 0.0, -0.2884, 0.0, -1.1014, 0.0, -0.0399, 0.0])),
}
"""Starting states of shipped walkers at a slope [rad] where the literature gives their gait."""


def _wheel_shape(robot: Robot, slope: float, omega: float) -> np.ndarray:
    """(pitch, pitch rate) with spoke0 just landed: the hub behind it by alpha - slope, rolling at omega."""
    walker = Walker(robot, slope)
    alpha = math.pi / len(walker.spec.feet)
    theta = slope - alpha
    for sign in (1.0, -1.0):
        q, _ = walker.lift(np.array([sign * theta, 0.0]))
        hub_from_foot = walker.foot(q, "hub") - walker.foot(q, walker.spec.feet[0])
        if abs(math.atan2(hub_from_foot[0], hub_from_foot[2]) - theta) < SPOKE_TOL:
            return np.array([sign * theta, sign * omega])
    raise BundleImpactError("could not place the rimless wheel's stance spoke")


@dataclass(frozen=True)
class GaitSweep:
    """Step periods of the attracting gait against slope (the period-doubling route to chaos).

    Attributes:
        robot: The walker's name.
        slopes: Slopes [rad], in the order swept.
        periods: For each slope, the durations [s] of the ``steps`` steps recorded after
            the transient (a period-n gait shows n distinct values); empty where it fell.
        falls: Slopes at which the walker fell (no foot strike within a step).
    """

    robot: str
    slopes: np.ndarray
    periods: list[np.ndarray]
    falls: tuple[float, ...]

    def period_values(self, slope_index: int, tol: float = PERIOD_TOL) -> np.ndarray:
        """The distinct step periods [s] at one slope, sorted: the recorded ones clustered where sorted
        neighbours differ by at most ``tol`` [s], each cluster given by its mean.

        Raises:
            InvalidInputError: a bad slope index or tol.
        """
        i = inputs.count(slope_index, "slope_index", minimum=-len(self.periods))
        if i >= len(self.periods):
            raise InvalidInputError(f"slope_index must be below {len(self.periods)}, got {i}")
        tol = inputs.positive(tol, "tol")
        values = np.sort(self.periods[i])
        if not len(values):
            return values
        cuts = np.flatnonzero(np.diff(values) > tol) + 1
        return np.array([c.mean() for c in np.split(values, cuts)])

    def distinct_periods(self, slope_index: int, tol: float = PERIOD_TOL) -> int:
        """Number of distinct step periods at one slope (1: period-one gait, 2: period two, ...; 0 where it fell
        before recording): ``len(period_values(slope_index, tol))``."""
        return len(self.period_values(slope_index, tol))


def slope_sweep(
    robot: Robot,
    slopes: np.ndarray,
    *,
    steps: int = 16,
    transient: int = 40,
    max_transient: int = 400,
    settle_tol: float = SETTLE_TOL,
    guess: np.ndarray | None = None,
    options: SimulationOptions | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> GaitSweep:
    """Follow the attracting gait as the slope changes, recording its step periods.

    At the first slope it starts from the limit cycle (``guess`` or `find_limit_cycle`);
    at every next slope it starts from where the previous one ended and walks at least
    ``transient`` steps, then on until the gait repeats itself with some period p <= 8
    (|x_{k+p} - x_k| < ``settle_tol``) or ``max_transient`` steps have passed (chaos, or
    slow convergence next to a bifurcation), then records ``steps`` step durations.

    Args:
        robot: A sagittal walker.
        slopes: Slopes [rad].
        steps: Steps recorded per slope.
        transient: Least number of steps walked first at each slope.
        max_transient: Most steps walked before recording.
        settle_tol: Distance on the section under which the gait counts as periodic.
        guess: Starting shape at the first slope.
        options: Integrator and event options (``GAIT_OPTIONS`` if None), for the sweep and its first cycle.
        rtol: Shorthand replacing ``options.rtol``.
        atol: Shorthand replacing ``options.atol``.
        progress: Called with (slopes done, slopes in all) after each slope.

    Raises:
        InvalidInputError: bad slopes, counts, tolerance, guess or options.
    """
    options = resolve(options, GAIT_OPTIONS, rtol=rtol, atol=atol)
    slopes = inputs.array(slopes, (None,), "slopes")
    if not len(slopes):
        raise InvalidInputError("slopes must hold at least one slope")
    steps, transient = inputs.count(steps, "steps"), inputs.count(transient, "transient", minimum=0)
    max_transient = inputs.count(max_transient, "max_transient", minimum=transient)
    settle_tol = inputs.positive(settle_tol, "settle_tol")
    if progress is not None and not callable(progress):
        raise InvalidInputError(f"progress must be a callable (done, total), got {type(progress).__name__}")
    x = guess if guess is not None else find_limit_cycle(robot, slope=float(slopes[0]), options=options).fixed_point
    periods, falls = [], []
    for k, slope in enumerate(slopes):
        walker = Walker(robot, float(slope), options=options)
        record: list[float] = []
        try:
            history = [x]
            for i in range(max_transient):
                x, _ = walker.return_map(x)
                history.append(x)
                if i + 1 >= transient and any(np.linalg.norm(history[-1] - history[-1 - p]) < settle_tol
                                              for p in range(1, min(8, len(history) - 1) + 1)):
                    break
            for _ in range(steps):
                x, run = walker.return_map(x)
                record.append(run.t_final)
        except BundleImpactError:
            falls.append(float(slope))
            periods.append(np.array(record))
            break
        periods.append(np.array(record))
        if progress is not None:
            progress(k + 1, len(slopes))
    return GaitSweep(robot.name, slopes[: len(periods)], periods, tuple(falls))
