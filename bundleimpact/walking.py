r"""Passive walking: one step as a hybrid run, the Poincare return map, limit cycles and their stability.

A walker stands on a slope of angle :math:`\gamma` (the plane through the
origin with normal :math:`n = (\sin\gamma, 0, \cos\gamma)`, descending towards
+x). A step starts just after a foot strike with that foot pinned (a planar
contact) and ends at the next strike, a plastic impact that pins the new foot
and releases the old one.

Two symmetries of the hybrid system are quotiented out of the return map:

- **slope translation**: moving the walker along the slope's tangent
  :math:`t = (\cos\gamma, 0, -\sin\gamma)` maps solutions to solutions (gravity
  changes the potential by a constant, the slope is invariant), so every step
  is started with its stance foot at the origin;
- **leg swap / spoke relabelling**: exchanging the legs of a biped (or turning
  a rimless wheel by one spoke) maps solutions to solutions, so every step is
  started with the same foot (spoke) in stance.

The return map P acts on the shape (q_s, v_s): the joint coordinates and rates
other than the sagittal base (x, z), which the stance contact determines.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bundleimpact.bundle import Bundle
from bundleimpact.contacts import Contact
from bundleimpact.errors import BundleImpactError, InvalidInputError, NotASymmetryWarning
from bundleimpact.groups import SymmetryGroup
from bundleimpact.guards import FrameGuard
from bundleimpact.robot import Robot
from bundleimpact.simulate import Reset, SimulationResult, simulate


def slope_frame(slope: float) -> tuple[np.ndarray, np.ndarray]:
    """(normal, downhill tangent) of a slope of ``slope`` [rad] descending towards +x."""
    return np.array([math.sin(slope), 0.0, math.cos(slope)]), np.array([math.cos(slope), 0.0, -math.sin(slope)])


@dataclass(frozen=True)
class WalkerSpec:
    """How a sagittal walker's feet and symmetries are named.

    Attributes:
        feet: The contact frames; ``feet[0]`` is in stance at the section.
        swap: For a biped, pairs of joints exchanged by the leg swap.
        spoke_joint: For a rimless wheel, the joint turned by one spoke per step.
        clearance: A foot strikes only once it is this far [m] ahead of the stance
            foot along the slope (rigid legs scuff the ground at mid-stance).
    """

    feet: tuple[str, ...]
    swap: tuple[tuple[str, str], ...] = ()
    spoke_joint: str | None = None
    clearance: float = 0.05


WALKERS: dict[str, WalkerSpec] = {
    "compass_gait": WalkerSpec(("left_foot", "right_foot"), swap=(("left_hip", "right_hip"),)),
    "five_link_biped": WalkerSpec(("left_foot", "right_foot"),
                                  swap=(("left_hip", "right_hip"), ("left_knee", "right_knee"))),
}


def walker_spec(robot: Robot) -> WalkerSpec:
    """The `WalkerSpec` of a shipped walker (the rimless wheel's from its spoke frames).

    Raises:
        InvalidInputError: the robot is not a known sagittal walker.
    """
    if robot.name in WALKERS:
        return WALKERS[robot.name]
    spokes = tuple(f for f in robot.frame_names if f.startswith("spoke") and f[5:].isdigit())
    if robot.name == "rimless_wheel" and spokes:
        return WalkerSpec(spokes, spoke_joint="pitch", clearance=0.0)
    raise InvalidInputError(f"{robot.name} is not a sagittal walker; walkers: {sorted(WALKERS) + ['rimless_wheel']}")


class Walker:
    """A sagittal walker on a slope: one-step simulation and the quotient return map.

    Args:
        robot: A walker with a sagittal base (joints ``x`` and ``z``).
        slope: Slope angle in [rad].
        spec: Its `WalkerSpec` (by default from the robot's name).
        rtol: Integrator relative tolerance.
        atol: Integrator absolute tolerance.
    """

    def __init__(self, robot: Robot, slope: float, spec: WalkerSpec | None = None, *,
                 rtol: float = 1e-11, atol: float = 1e-11) -> None:
        if not (isinstance(slope, int | float) and math.isfinite(slope) and abs(slope) < math.pi / 4):
            raise InvalidInputError(f"slope must be an angle in [rad] below pi/4, got {slope!r}")
        self.robot, self.slope, self.spec = robot, float(slope), spec or walker_spec(robot)
        self.normal, self.tangent = slope_frame(self.slope)
        model = robot.model
        self.base_v = [model.joints[robot.joint_id(n)].idx_v for n in ("x", "z")]
        self.base_q = [model.joints[robot.joint_id(n)].idx_q for n in ("x", "z")]
        self.shape_v = [i for i in range(model.nv) if i not in self.base_v]
        self.shape_q = [i for i in range(model.nq) if i not in self.base_q]
        self.contacts = {f: Contact(robot, f, "planar", normal=self.normal) for f in self.spec.feet}
        self.rtol, self.atol = rtol, atol
        self._data = model.createData()
        self.guard_feet: dict[str, str] = {}

    # --------------------------------------------------------------- geometry
    def foot(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position of a foot (3,) [m]."""
        pin.framesForwardKinematics(self.robot.model, self._data, q)
        return self._data.oMf[self.robot.frame_id(frame)].translation.copy()

    def lift(self, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full (q, v) from the shape (q_s, v_s) with ``feet[0]`` pinned at the origin."""
        nqs = len(self.shape_q)
        q = np.zeros(self.robot.model.nq)
        q[self.shape_q] = shape[:nqs]
        p = self.foot(q, self.spec.feet[0])
        q[self.base_q] -= p[[0, 2]]
        v = np.zeros(self.robot.model.nv)
        v[self.shape_v] = shape[nqs:]
        J = self._foot_jacobian(q, self.spec.feet[0])
        v[self.base_v] = -np.linalg.solve(J[:, self.base_v], J[:, self.shape_v] @ v[self.shape_v])
        return q, v

    def reduce(self, q: np.ndarray, v: np.ndarray, stance: str) -> np.ndarray:
        """The shape of (q, v) after the symmetries map ``stance`` to ``feet[0]`` (slope translation implied)."""
        q, v = q.copy(), v.copy()
        model = self.robot.model
        if self.spec.swap and stance != self.spec.feet[0]:
            for a, b in self.spec.swap:
                ja, jb = model.joints[self.robot.joint_id(a)], model.joints[self.robot.joint_id(b)]
                q[ja.idx_q], q[jb.idx_q] = q[jb.idx_q], q[ja.idx_q]
                v[ja.idx_v], v[jb.idx_v] = v[jb.idx_v], v[ja.idx_v]
        if self.spec.spoke_joint and stance != self.spec.feet[0]:
            # turn the wheel by whole spokes so that feet[0] lies where ``stance`` is (the least such turn)
            iq = model.joints[self.robot.joint_id(self.spec.spoke_joint)].idx_q
            n, target = len(self.spec.feet), self.foot(q, stance)
            best = None
            for m in range(-(n // 2), n - n // 2):
                trial = q.copy()
                trial[iq] += 2 * math.pi * m / n
                miss = float(np.linalg.norm(self.foot(trial, self.spec.feet[0]) - target))
                if best is None or miss < best[0]:
                    best = (miss, trial)
            q = best[1]
        return np.concatenate([q[self.shape_q], v[self.shape_v]])

    def _foot_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return self.contacts[frame].jacobian(data)

    # --------------------------------------------------------------- one step
    def resets(self, stance: str) -> list[Reset]:
        """A plastic strike for every other foot, armed once it is ``clearance`` ahead of ``stance``."""
        out = []
        for f in self.spec.feet:
            if f == stance:
                continue
            guard = FrameGuard(self.robot, f, self.normal, 0.0)
            self.guard_feet[guard.name] = f

            def when(q: np.ndarray, frames: tuple[str, ...], f: str = f) -> bool:
                ahead = self.tangent @ (self.foot(q, f) - self.foot(q, frames[0] if frames else stance))
                return f not in frames and ahead > self.spec.clearance

            out.append(Reset(guard, add=[self.contacts[f]], remove=[stance], when=when, terminal=True))
        return out

    def step(self, q: np.ndarray, v: np.ndarray, stance: str, *, t_max: float = 10.0,
             control: Callable | None = None, bundle: Bundle | None = None) -> SimulationResult:
        """Simulate from (q, v) with ``stance`` pinned until the next foot strike (or t_max)."""
        return simulate(self.robot, q, v, t_final=t_max, contacts=[self.contacts[stance]],
                        guards=self.resets(stance), control=control, bundle=bundle, rtol=self.rtol, atol=self.atol)

    def walk(self, shape: np.ndarray, *, steps: int, control: Callable | None = None,
             bundle: Bundle | None = None, t_max: float | None = None) -> SimulationResult:
        """Walk ``steps`` steps in world coordinates (no quotient) from the shape, ``feet[0]`` in stance.

        Every foot has a strike reset that pins it and releases the stance foot, so
        the run is one hybrid trajectory (for playback and plots).
        """
        q, v = self.lift(shape)
        resets = []
        for f in self.spec.feet:
            guard = FrameGuard(self.robot, f, self.normal, 0.0)
            self.guard_feet[guard.name] = f

            def when(q: np.ndarray, frames: tuple[str, ...], f: str = f) -> bool:
                return bool(frames) and f not in frames and \
                    self.tangent @ (self.foot(q, f) - self.foot(q, frames[0])) > self.spec.clearance

            resets.append(Reset(guard, add=[self.contacts[f]], remove=list(self.spec.feet), when=when))
        return simulate(self.robot, q, v, t_final=t_max or 10.0 * steps, contacts=[self.contacts[self.spec.feet[0]]],
                        guards=resets, control=control, bundle=bundle, rtol=self.rtol, atol=self.atol,
                        max_impacts=steps)

    def slope_group(self) -> SymmetryGroup:
        r"""The slope translation :math:`s \mapsto (x, z) + s\,(\cos\gamma, -\sin\gamma)` as a joint group.

        It leaves the kinetic energy and the slope invariant; gravity changes the
        potential by :math:`-M g s \sin\gamma`, so its momentum (along the slope) is
        not conserved by the flow, yet the hybrid system is equivariant under it.
        """
        V = np.zeros((self.robot.model.nv, 1))
        V[self.base_v, 0] = (self.tangent[0], self.tangent[2])
        return SymmetryGroup(self.robot, np.zeros((6, 1)), V, ["slope"], [False])

    def slope_bundle(self) -> Bundle:
        """The bundle of `slope_group` (its gravity warning silenced: the break is the slope's, by design)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotASymmetryWarning)
            return Bundle(self.robot, self.slope_group())

    def return_map(self, shape: np.ndarray) -> tuple[np.ndarray, SimulationResult]:
        """P(shape) and the step's run.

        Raises:
            BundleImpactError: the step did not end with a foot strike (fall, lift-off, timeout).
        """
        q, v = self.lift(shape)
        run = self.step(q, v, self.spec.feet[0])
        strikes = run.impacts
        if run.status != "finished" or not strikes or any(e.kind == "lift-off" for e in run.events):
            raise BundleImpactError(f"the step did not end in a foot strike: {run.status}: {run.message}")
        return self.reduce(run.q[-1], run.v[-1], self.guard_feet[strikes[-1].name]), run


@dataclass(frozen=True)
class LimitCycle:
    """A periodic gait (a fixed point of the quotient return map).

    Attributes:
        robot: The walker's name.
        slope: Slope [rad].
        fixed_point: Shape (q_s, v_s) just after a strike, stance foot ``feet[0]`` at the origin.
        multipliers: Floquet multipliers (eigenvalues of DP at the fixed point), by decreasing modulus.
        period: Step duration [s].
        step_length: Distance between the feet at the strike, along the slope [m].
        speed: step_length / period [m/s].
        energy_loss: Kinetic energy lost in the strike [J] (equal to the potential energy
            released by one step on the cycle).
        residual: |P(x*) - x*| at the returned point.
        iterations: Newton iterations used.
        run: The simulation of one step of the cycle.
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

    @property
    def stable(self) -> bool:
        """All multipliers strictly inside the unit circle."""
        return bool(np.abs(self.multipliers).max() < 1.0)


def find_limit_cycle(
    robot: Robot,
    *,
    slope: float,
    guess: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 25,
    fd_step: float = 1e-6,
    rtol: float = 1e-11,
    atol: float = 1e-11,
) -> LimitCycle:
    """A passive gait on a slope: Newton's method on the quotient return map, with its Floquet multipliers.

    Args:
        robot: A sagittal walker (``compass_gait``, ``rimless_wheel``).
        slope: Slope angle [rad].
        guess: Initial shape (q_s, v_s) after a strike; by default from `default_guess`.
        tol: Newton stops when |P(x) - x| < tol.
        max_iter: Newton iteration cap.
        fd_step: Central-difference step of the Jacobian DP.
        rtol: Integrator relative tolerance.
        atol: Integrator absolute tolerance.

    Raises:
        BundleImpactError: no gait found from the guess (the walker falls, or Newton does not converge).
    """
    walker = Walker(robot, slope, rtol=rtol, atol=atol)
    x = np.array(default_guess(robot, slope) if guess is None else guess, dtype=float)
    x, px, run, it = _fixed_point(walker, x, tol, max_iter, fd_step)
    D = _jacobian(walker, x, fd_step)
    mult = np.linalg.eigvals(D)
    mult = mult[np.argsort(-np.abs(mult))]
    strike = run.impacts[-1]
    M = robot.mass_matrix(strike.q)
    loss = 0.5 * strike.v_minus @ M @ strike.v_minus - 0.5 * strike.v_plus @ M @ strike.v_plus
    new_foot = walker.guard_feet[strike.name]
    length = float(walker.tangent @ (walker.foot(strike.q, new_foot) - walker.foot(strike.q, walker.spec.feet[0])))
    period = run.t_final
    return LimitCycle(robot.name, float(slope), x, mult, period, length, length / period, float(loss),
                      float(np.linalg.norm(px - x)), it, run)


def _fixed_point(walker: Walker, x: np.ndarray, tol: float, max_iter: int, fd_step: float):  # noqa: ANN202
    """Quasi-Newton on F(x) = P(x) - x: a central-difference Jacobian first, then Broyden's updates."""
    n = len(x)
    px, run = walker.return_map(x)
    F = px - x
    K = None
    for it in range(1, max_iter + 1):
        if np.linalg.norm(F) < tol:
            return x, px, run, it
        if K is None:
            K = _jacobian(walker, x, fd_step) - np.eye(n)
        dx = -np.linalg.solve(K, F)
        x = x + dx
        px, run = walker.return_map(x)
        F_new = px - x
        K = K + np.outer(F_new - F - K @ dx, dx) / float(dx @ dx)  # Broyden's good update
        F = F_new
    if np.linalg.norm(F) < tol:
        return x, px, run, max_iter
    raise BundleImpactError(f"no fixed point in {max_iter} iterations (|P(x) - x| = {np.linalg.norm(F):.2e})")


def _jacobian(walker: Walker, x: np.ndarray, eps: float) -> np.ndarray:
    n = len(x)
    D = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        D[:, i] = (walker.return_map(x + e)[0] - walker.return_map(x - e)[0]) / (2 * eps)
    return D


@dataclass(frozen=True)
class RimlessWheelSteadyState:
    r"""The closed-form steady rolling of a rimless wheel (hub mass m, hub inertia I, N spokes of length l).

    With :math:`lpha = \pi/N`, :math:`I_f = m l^2 + I` (inertia about the foot) and
    the stance spoke at angle :math:`	heta` from the vertical, one step runs from
    :math:`	heta = \gamma - lpha` to :math:`\gamma + lpha` with
    :math:`	frac12 I_f\dot	heta^2 + m g l\cos	heta` constant, and the strike
    keeps the angular momentum about the new foot:

    .. math::
        \omega_+ = c\,\omega_-,\quad c = rac{m l^2\cos 2lpha + I}{m l^2 + I},\qquad
        \omega_-^2 = \omega_+^2 + rac{4 m g l \sin\gamma\sinlpha}{I_f}

    so :math:`\omega_-^{*2} = K/(1 - c^2)` with K the last term; the return map of
    :math:`\omega_+` has the multiplier :math:`c^2`, the energy lost per strike is
    :math:`	frac12 I_f K = m g\,(2 l\sinlpha)\sin\gamma`, and the period is
    :math:`\int_{\gamma-lpha}^{\gamma+lpha} d	heta/\dot	heta(	heta)` (quadrature).
    The wheel rolls on only if :math:`\omega_+^{*2} > 2 m g l (1 - \cos(\gamma - lpha))/I_f`.

    Attributes:
        omega_minus: Angular rate just before a strike [rad/s].
        omega_plus: Angular rate just after [rad/s].
        multiplier: Nontrivial Floquet multiplier :math:`c^2`.
        period: Step duration [s].
        step_length: :math:`2 l \sinlpha` [m].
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
    """The closed form of `RimlessWheelSteadyState` for the given parameters (SI units, slope in [rad])."""
    from scipy.integrate import quad

    alpha = math.pi / spokes
    inertia_foot = mass * length**2 + hub_inertia
    c = (mass * length**2 * math.cos(2 * alpha) + hub_inertia) / inertia_foot
    K = 4 * mass * gravity * length * math.sin(slope) * math.sin(alpha) / inertia_foot
    w_minus = math.sqrt(K / (1 - c**2))
    w_plus = c * w_minus
    over = 2 * mass * gravity * length / inertia_foot

    def rate(theta: float) -> float:
        return math.sqrt(w_plus**2 + over * (math.cos(slope - alpha) - math.cos(theta)))

    rolls = w_plus**2 > over * (1 - math.cos(slope - alpha))
    period = quad(lambda th: 1.0 / rate(th), slope - alpha, slope + alpha, epsabs=1e-13, epsrel=1e-13)[0] if rolls \
        else math.inf
    return RimlessWheelSteadyState(w_minus, w_plus, c**2, period, 2 * length * math.sin(alpha),
                                   0.5 * inertia_foot * K, rolls)


def rimless_wheel_parameters(robot: Robot) -> dict[str, float]:
    """mass, length, spokes, hub_inertia and gravity of a rimless wheel model (read from pinocchio's model)."""
    model = robot.model
    spec = walker_spec(robot)
    jid = robot.joint_id(spec.spoke_joint)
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
        steady = rimless_wheel_steady_state(slope=slope, **p)
        if not steady.rolls:
            raise BundleImpactError(f"the rimless wheel has no rolling gait on a {math.degrees(slope):.3g} deg slope")
        return _wheel_shape(robot, slope, steady.omega_plus)
    if robot.name == "compass_gait":
        # the gait at 3 degrees (Goswami's walker: m_hip = 10, m_leg = 5, a = b = 0.5), continued in 0.5 degree steps
        known, x = math.radians(3.0), np.array([0.21867, -0.32339, -1.09238, -0.37737])
        steps = int(math.ceil(abs(slope - known) / math.radians(0.5)))
        for s in np.linspace(known, slope, steps + 1)[1:-1]:
            x = find_limit_cycle(robot, slope=float(s), guess=x, tol=1e-8, rtol=1e-9, atol=1e-9).fixed_point
        return x
    raise InvalidInputError(f"no default guess for {robot.name}: pass guess=")


def _wheel_shape(robot: Robot, slope: float, omega: float) -> np.ndarray:
    """(pitch, pitch rate) with spoke0 just landed: the hub behind it by alpha - slope, rolling at omega."""
    walker = Walker(robot, slope)
    alpha = math.pi / len(walker.spec.feet)
    theta = slope - alpha
    for sign in (1.0, -1.0):
        q, _ = walker.lift(np.array([sign * theta, 0.0]))
        hub_from_foot = walker.foot(q, "hub") - walker.foot(q, walker.spec.feet[0])
        if abs(math.atan2(hub_from_foot[0], hub_from_foot[2]) - theta) < 1e-9:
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

    def distinct_periods(self, slope_index: int, tol: float = 1e-6) -> int:
        """Number of distinct step periods at one slope (1: period-one gait, 2: period two, ...)."""
        values = np.sort(self.periods[slope_index])
        return int(len(values) and 1 + np.count_nonzero(np.diff(values) > tol))


def slope_sweep(
    robot: Robot,
    slopes: np.ndarray,
    *,
    steps: int = 16,
    transient: int = 40,
    guess: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    progress: Callable[[int, int], None] | None = None,
) -> GaitSweep:
    """Follow the attracting gait as the slope changes, recording its step periods.

    At the first slope it starts from the limit cycle (``guess`` or `find_limit_cycle`);
    at every next slope it starts from where the previous one ended, walks ``transient``
    steps, then records ``steps`` step durations.

    Args:
        robot: A sagittal walker.
        slopes: Slopes [rad].
        steps: Steps recorded per slope.
        transient: Steps walked first at each slope.
        guess: Starting shape at the first slope.
        rtol: Integrator relative tolerance.
        atol: Integrator absolute tolerance.
        progress: Called with (slopes done, slopes in all) after each slope.
    """
    slopes = np.asarray(slopes, dtype=float)
    x = guess if guess is not None else find_limit_cycle(robot, slope=float(slopes[0])).fixed_point
    periods, falls = [], []
    for k, slope in enumerate(slopes):
        walker = Walker(robot, float(slope), rtol=rtol, atol=atol)
        record = []
        try:
            for i in range(transient + steps):
                x, run = walker.return_map(x)
                if i >= transient:
                    record.append(run.t_final)
        except BundleImpactError:
            falls.append(float(slope))
            periods.append(np.array(record))
            break
        periods.append(np.array(record))
        if progress is not None:
            progress(k + 1, len(slopes))
    return GaitSweep(robot.name, slopes[: len(periods)], periods, tuple(falls))
