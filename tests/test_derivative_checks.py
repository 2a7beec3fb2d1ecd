r"""A user's derivatives are checked where they are given: guard gradients and time derivatives, a symmetry's
Jacobian, a control's Jacobian; and the messages of an orbit search or a gait search that goes wrong.

Each wrong derivative below once gave a wrong number that looked right (the new-user review): a moving stop
h = x - 0.1 sin t with the sign of dh/dt flipped bounced the ball to a relative speed 2.037 instead of 2.426 (e = 1),
a symmetry Jacobian 2I instead of I gave |mu| = 0.929 instead of e = 0.5, a drag's dtau/dv 3x too big gave
|mu| = 0.49884 instead of 0.48765. The checks compare with extrapolated central differences (step 1e-4, error
~1e-12 relative) to MOTION_CHECK_TOL / JACOBIAN_CHECK_TOL = 1e-6 relative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.gait.walker import Walker

G, E, OMEGA = 9.81, 0.5, 2 * math.pi


@pytest.fixture(scope="module")
def ball():
    return bi.load("bouncing_ball")


@pytest.fixture(scope="module")
def bounce(ball):
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=0.3, frequency=OMEGA)
    return bi.Reset(table, impact=table.impact(E))


GUESS = (0.08, [0.2], [4.9])  # near the stable period-1 orbit of the table of Gamma = 0.3 omega^2 / g = 1.21


# ---------------------------------------------------------------- A: guards
def _stop(ball, grad, rate, **kw):
    return bi.MovingFunctionGuard(ball, lambda q, t: q[0] - 0.1 * math.sin(t), grad, rate, **kw)


def test_a_moving_guard_with_a_wrong_time_derivative_is_refused(ball):
    with pytest.raises(bi.InvalidInputError, match=r"the time derivative at q = .* is not the derivative of its "
                                                   r"value h: given \[0.1\], central differences give \[-0.1\] "
                                                   r"\(off by 0.2"):
        _stop(ball, lambda q, t: np.array([1.0]), lambda q, t: 0.1 * math.cos(t))
    with pytest.raises(bi.InvalidInputError, match=r"the gradient at q = .* given \[2.0\], central differences give "
                                                   r"\[1.0\] \(off by 1"):
        _stop(ball, lambda q, t: np.array([2.0]), lambda q, t: -0.1 * math.cos(t))
    _stop(ball, lambda q, t: np.array([2.0]), lambda q, t: 0.1 * math.cos(t), check=False)  # the way out, asked for


def test_a_right_moving_guard_gives_newtons_restitution_on_the_relative_velocity(ball):
    """e = 1 on h = x - 0.1 sin t: dh v+ + dh/dt = -(dh v- + dh/dt), the closed form the wrong dh/dt broke."""
    stop = _stop(ball, lambda q, t: np.array([1.0]), lambda q, t: -0.1 * math.cos(t))
    run = bi.simulate(ball, [0.3], [0.0], t_final=0.4, guards=[bi.Reset(stop, impact=bi.SurfaceImpact(stop))])
    hit = run.impacts[0]
    before, after = (float(v[0]) - 0.1 * math.cos(hit.time) for v in (hit.v_minus, hit.v_plus))
    assert before < -1.0 and after == pytest.approx(-before, abs=1e-12)


def test_a_function_guard_with_a_wrong_gradient_is_refused(ball, cart):
    with pytest.raises(bi.InvalidInputError, match=r"gradient at q = .* given \[2.0\], central differences give "
                                                   r"\[1.0\] \(off by 1"):
        bi.FunctionGuard(ball, lambda q: q[0] - 0.1, lambda q: np.array([2.0]))
    bi.FunctionGuard(ball, lambda q: q[0] - 0.1, lambda q: np.array([1.0]))
    # right at q0 only: the seeded configurations near q0 catch it
    x0 = float(ball.q0[0])
    with pytest.raises(bi.InvalidInputError, match="is not the derivative"):
        bi.FunctionGuard(ball, lambda q: q[0] ** 2, lambda q: np.array([2 * x0]))
    bi.FunctionGuard(ball, lambda q: q[0] ** 2, lambda q: np.array([2 * x0]), check=False)


def test_a_function_guard_gradient_is_checked_in_the_tangent_space(cart):
    """h = x + sin(theta) on the cart-pole (q = (x, cos, sin)): dh = (1, cos theta) in pinocchio's tangent
    coordinates; (1, 1), the derivative along q's own sin entry, is refused."""
    bi.FunctionGuard(cart, lambda q: q[0] + q[2], lambda q: np.array([1.0, q[1]]))
    with pytest.raises(bi.InvalidInputError, match="gradient at q = .* is not the derivative"):
        bi.FunctionGuard(cart, lambda q: q[0] + q[2], lambda q: np.array([1.0, 1.0]))


# ------------------------------------------------------- B, C: orbit search
def _identity(q, v):
    return q.copy(), v.copy()


def test_a_wrong_symmetry_jacobian_is_refused(ball, bounce):
    with pytest.raises(bi.InvalidInputError, match=r"symmetry_jacobian\(q, v\) is not the derivative of the symmetry "
                                                   r"at the guess .* entry \((0, 0|1, 1)\) is 2, central differences "
                                                   r"give 1 \(off by 1, tolerance JACOBIAN_CHECK_TOL"):
        bi.find_periodic_orbit(ball, [bounce], 0, GUESS, period=1.0, symmetry=_identity,
                               symmetry_jacobian=lambda q, v: 2 * np.eye(2))


def test_the_right_symmetry_jacobian_gives_the_closed_form_multipliers(ball, bounce):
    """The complex pair of the period-1 orbit has |mu|^2 = det DP = e^2: |mu| = e = 0.5."""
    orbit = bi.find_periodic_orbit(ball, [bounce], 0, GUESS, period=1.0, jacobian="exact", symmetry=_identity,
                                   symmetry_jacobian=lambda q, v: np.eye(2))
    assert orbit.method == "exact" and abs(orbit.multipliers[0].imag) > 0.1
    assert np.abs(orbit.multipliers) == pytest.approx([E, E], abs=1e-9)


class Drag:
    """tau = -c m v with a jacobian ``scale`` times the true dtau/dv."""

    def __init__(self, mass: float, scale: float) -> None:
        self.c, self.scale = 0.05 * mass, scale

    def __call__(self, t, q, v):
        return np.array([-self.c * v[0]])

    def jacobian(self, t, q, v):
        return np.zeros((1, 1)), self.scale * np.array([[-self.c]]), np.zeros(1)


def test_a_wrong_control_jacobian_is_refused(ball, bounce):
    mass = float(ball.model.inertias[1].mass)
    with pytest.raises(bi.InvalidInputError, match=r"control.jacobian's dtau/dv is not the derivative of the control "
                                                   r"at t = 0.08 s, q = .*: entry \(0, 0\) is -0.15, central "
                                                   r"differences give -0.05 \(off by 0.1"):
        bi.find_periodic_orbit(ball, [bounce], 0, GUESS, period=1.0, control=Drag(mass, 3.0))


def test_the_right_control_jacobian_agrees_with_central_differences(ball, bounce):
    mass = float(ball.model.inertias[1].mass)
    exact = bi.find_periodic_orbit(ball, [bounce], 0, GUESS, period=1.0, jacobian="exact", control=Drag(mass, 1.0))
    central = bi.find_periodic_orbit(ball, [bounce], 0, GUESS, period=1.0, jacobian="central",
                                     control=Drag(mass, 1.0))
    assert exact.method == "exact" and central.method == "central"
    # central differences of step ORBIT_STEP = 1e-5 on events located to 1e-14 s: DP's entries to ~1e-9
    assert np.abs(np.sort_complex(exact.multipliers) - np.sort_complex(central.multipliers)).max() < 1e-7


# ------------------------------------------------------------ D: messages
def test_a_guess_going_into_the_section_is_refused(ball, bounce):
    with pytest.raises(bi.InvalidInputError, match=r"velocity goes into the guard \(dh/dt = -6.55\d* < 0"):
        bi.find_periodic_orbit(ball, [bounce], 0, (0.08, [0.2], [-4.9]), period=1.0)


def test_newton_running_away_in_time_is_named(ball):
    """Below the existence threshold Gamma cos(phi) = pi (1-e)/(1+e) there is no orbit: Newton's time runs off."""
    gamma = math.pi * (1 - E) / (1 + E) * (1 - 1e-8)
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / OMEGA ** 2, frequency=OMEGA)
    guess = (0.0, [0.05], [G / 2])
    with pytest.raises(bi.BundleImpactError, match=r"no periodic orbit found from this guess: Newton diverged: its "
                                                   r"step moved the iterate's time from t = .* \(q = \[.*\], v = "):
        bi.find_periodic_orbit(ball, [bi.Reset(table, impact=table.impact(E))], 0, guess, period=1.0, max_iter=8)


def test_a_q_v_guess_means_t_0_and_the_orbit_time_is_a_phase_in_one_period(ball, bounce):
    """From (q, v) the search once ended at t = -5.08 s, five periods back; the phase obeys the closed form."""
    orbit = bi.find_periodic_orbit(ball, [bounce], 0, ([0.2], [4.9]), period=1.0)
    assert 0.0 <= orbit.t < 1.0 and orbit.run.t[0] == orbit.t
    gamma = 0.3 * OMEGA ** 2 / G
    assert gamma * math.cos(OMEGA * orbit.t) == pytest.approx(math.pi * (1 - E) / (1 + E), abs=1e-8)
    assert orbit.v[0] == pytest.approx(G / 2, abs=1e-9)


@pytest.mark.parametrize("slope", [0.0, -0.05, math.pi / 4, 1.0])
def test_find_limit_cycle_refuses_a_slope_that_is_not_downhill(slope):
    with pytest.raises(bi.InvalidInputError, match=r"slope must be downhill and below 45 deg, in \(0, pi/4\) rad"):
        bi.gait.find_limit_cycle(bi.load("compass_gait"), slope=slope)


def test_a_strike_crossing_the_guard_from_below_is_not_called_grazing(monkeypatch):
    """A strike met with the foot moving up (dh/dt > 0) is no impact: the step says it crossed from below, never
    that it grazes. The phase is made to end at once on the trailing foot, which the strike just released and which
    rises. The shape a diverging Newton reached on a level floor (rates of 1e7 rad/s) is said to fall: its center of
    mass reaches the floor 2e-8 s in, before that foot's guard."""
    from bundleimpact.gait import sensitivity

    robot = bi.load("compass_gait")
    walker = Walker(robot, 0.0)
    shape = [-3381.3712057223784, -3488.7023735477096, -24900086.77101876, 5321675.873417528]
    with pytest.raises(bi.BundleImpactError, match="the walker falls"):
        bi.gait.poincare_jacobian(walker, shape)
    walker = Walker(robot, math.radians(3.0))
    gait = bi.gait.find_limit_cycle(robot, slope=math.radians(3.0))
    trailing = walker.spec.feet[1]

    def at_once(walker, stance, contacts, t, q, v, Phi, t_max, tol):  # noqa: ANN001, ANN202
        return t, trailing, q, v, Phi

    monkeypatch.setattr(sensitivity, "_phase", at_once)
    with pytest.raises(bi.BundleImpactError, match=r"crosses the guard the wrong way, from below \(dh/dt = .* > 0\)"):
        bi.gait.poincare_jacobian(walker, gait.fixed_point)
