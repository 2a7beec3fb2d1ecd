"""Exact sensitivities of hybrid return maps and the continuation of periodic orbits (`bi.find_periodic_orbit`
with ``jacobian="exact"``, `bi.continue_periodic_orbit`).

The closed forms are those of a ball on a sinusoidal table (derived in examples/vibrating_table.py): the
period-1 orbit's phase cos(phi) = n pi (1 - e) / (Gamma (1 + e)), its multipliers the roots of
mu^2 - tr mu + e^2 with tr = 1 + e^2 - (1 + e)^2 Gamma sin(phi), and its period doubling at
Gamma_pd^2 = (n pi (1 - e) / (1 + e))^2 + (2 (1 + e^2) / (1 + e)^2)^2. Central differences (step FD_STEP)
check the exact Jacobian where no closed form exists: their error is O(h^2) + O(1e-12 / h) ~ 1e-7 here,
far below the O(1) a missing term makes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap
from bundleimpact.tolerances import ORBIT_TOL

G, W = 9.81, 2 * math.pi

FD_STEP = 1e-5
"""Central-difference step of the check of the exact Jacobian, in the section's coordinates."""

FD_AGREE = 1e-6
"""Agreement of the exact Jacobian with central differences of step FD_STEP, relative to its largest entry."""


@pytest.fixture(scope="module")
def ball():
    return bi.load("bouncing_ball")


def _closed_form(gamma, e, n=1):
    threshold = n * math.pi * (1 - e) / (1 + e)
    phi = math.acos(threshold / gamma)
    trace = 1 + e * e - (1 + e) ** 2 * gamma * math.sin(phi)
    return threshold, phi, np.sort_complex(np.roots([1.0, -trace, e * e]))


def _system(ball, e):
    def system(gamma):
        table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / W**2, frequency=W)
        return [bi.Reset(table, impact=table.impact(e))]
    return system


def _guess(gamma, e, n=1, off=0.004):
    threshold, A, T = n * math.pi * (1 - e) / (1 + e), gamma * G / W**2, 2 * math.pi * n / W
    t0 = math.acos(threshold / gamma) / W + off
    return (t0, [A * math.sin(W * t0) + 10 * off], [G * T / 2 - 10 * off])


@pytest.mark.parametrize(("gamma", "e", "n"), [(1.2, 0.5, 1), (1.45, 0.5, 1), (1.8, 0.5, 1), (3.6, 0.3, 2)])
def test_ball_multipliers_are_the_closed_form(ball, gamma, e, n):
    threshold, phi, closed = _closed_form(gamma, e, n)
    T = 2 * math.pi * n / W
    o = bi.find_periodic_orbit(ball, _system(ball, e)(gamma), 0, _guess(gamma, e, n), period=T, jacobian="exact")
    assert o.method == "exact"
    assert abs(((W * o.t) % (2 * math.pi)) - phi) < 1e-9
    assert abs(gamma * math.cos(W * o.t) - threshold) < 1e-8  # the existence threshold, from the orbit
    assert np.abs(np.sort_complex(o.multipliers) - closed).max() < 1e-9
    assert o.stable == bool(np.all(np.abs(closed) < 1))


def test_newton_with_the_exact_jacobian_converges_quadratically(ball):
    """|P(x_k+1) - x_k+1| <= C |P(x_k) - x_k|^2 with C of order one (the guess is 2 cm/s and 2 ms off)."""
    o = bi.find_periodic_orbit(ball, _system(ball, 0.5)(1.45), 0, _guess(1.45, 0.5, off=0.02), period=1.0,
                               jacobian="exact")
    r = np.array(o.residuals)
    assert len(r) >= 4 and r[-1] <= ORBIT_TOL
    big = r[:-1] > 1e-7  # the steps before rounding takes over
    ratios = r[1:][big] / r[:-1][big] ** 2
    assert big.sum() >= 2 and ratios.max() < 10.0
    assert (r[1:][big] / r[:-1][big]).max() < 0.2  # and much faster than linear


def test_exact_jacobian_against_central_differences_through_two_guards():
    """A double pendulum whose tip bounces on a moving table (dh/dt, d2h/dt2) and off a wall: the exact DP of
    the return map (ABA variational equations, the impact maps' derivatives with the guards' Hessians, the
    saltation matrices) against central differences of P."""
    robot = bi.load("double_pendulum")
    table = bi.MovingPlane(robot, "link2", lambda t: (np.array([0.0, 0.0, -0.2 + 0.02 * math.sin(5 * t)]),
                                                      np.array([0.0, 0.0, 0.1 * math.cos(5 * t)]),
                                                      np.array([0.0, 0.0, -0.5 * math.sin(5 * t)])),
                           point=[0.0, 0.0, 0.2], time_scale=2 * math.pi / 5)
    wall = bi.FrameGuard(robot, "link2", normal=[0.0, -1.0, 0.0], offset=-0.15, point=[0.0, 0.0, 0.2])
    resets = [bi.Reset(table, impact=table.impact(0.8)), bi.Reset(wall, impact=bi.ElasticImpact(wall, restitution=0.9))]
    q = table.at(0.0).project(np.array([math.pi - 0.3, 0.4]))
    opts = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, resets, 0, 0, 4 * math.pi / 5, 1, None, [], 20.0, opts)
    for v in ([-3.0, 6.0], [-4.0, 14.0]):  # one return straight to the table; one off the wall first
        P.rebase(0.0, q, np.array(v))
        _, _, run = P(np.zeros(P.basis.shape[0]))
        exact = P.exact_jacobian()
        central = P.jacobian(np.zeros(P.basis.shape[0]), FD_STEP)
        assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
    assert [e.guard_index for e in run.impacts] == [1, 0]


def test_exact_jacobian_is_refused_in_one_line_where_it_does_not_exist(ball):
    robot, slope = bi.load("compass_gait"), math.radians(3)
    walker = bi.gait.Walker(robot, slope)
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=slope).fixed_point)
    with pytest.raises(bi.InvalidInputError, match="symmetry_jacobian=.* jacobian='central'") as err:
        bi.find_periodic_orbit(robot, walker.resets(terminal=False), 0, (q, v), arrival=1, symmetry=lambda q, v: (q, v),
                               contacts=[walker.contacts["left_foot"]], jacobian="exact")
    assert "\n" not in str(err.value)
    def sway(t):
        s, c = math.sin(W * t), math.cos(W * t)
        return [0, 0, 0.1 * s], [0, 0, 0.1 * W * c], [0, 0, -0.1 * W * W * s]

    lift = bi.MovingPlane(ball, "ball_bottom", sway, time_scale=1.0)
    rest = bi.MovingContact(lift, "normal")  # its plane's jerk is not known: only a VibratingTable's is
    with pytest.raises(bi.InvalidInputError, match="only world contacts .* VibratingTable"):
        bi.find_periodic_orbit(ball, [bi.Reset(lift, add=[rest])], 0, (0.2, [0.3], [0.0]), period=1.0,
                               contacts=[rest], jacobian="exact")


def test_the_table_family_through_its_period_doubling(ball):
    """Continued from just above the existence threshold to Gamma = 1.8: every orbit on the closed form's phase,
    stable below the doubling, unstable above, and the doubling located to 1e-6 (Brent on det(I + DP))."""
    e = 0.5
    threshold, _, _ = _closed_form(1.2, e)
    doubling = math.hypot(threshold, 2 * (1 + e * e) / (1 + e) ** 2)
    start = threshold + 0.05
    family = bi.continue_periodic_orbit(ball, _system(ball, e), _guess(start, e), start=start, stop=1.8, period=1.0,
                                        steps=10)
    assert family.message.startswith("reached stop")
    assert family.parameters[0] == start and family.parameters[-1] == 1.8
    pds = [b for b in family.bifurcations if b.kind == "period-doubling"]
    assert len(pds) == 1 and abs(pds[0].parameter - doubling) < 1e-9  # asked: 1e-6
    assert np.abs(pds[0].multipliers + 1.0).min() < 1e-6
    for gamma, o in zip(family.parameters, family.orbits, strict=True):
        _, phi, closed = _closed_form(gamma, e)
        assert abs(((W * o.t) % (2 * math.pi)) - phi) < 1e-9
        assert np.abs(np.sort_complex(o.multipliers) - closed).max() < 1e-9
        assert o.stable == (gamma < doubling)


def test_continuation_turns_at_the_fold_onto_the_unstable_branch(ball):
    """Continued downwards from Gamma = 1.3, the period-1 family turns at the saddle-node Gamma = pi (1 - e) / (1 + e)
    (no orbit exists below it) and comes back up on its unstable half: every orbit on the closed form of its branch
    (phase +acos(threshold / Gamma) stable, -acos(...) unstable: trace 1 + e^2 - (1 + e)^2 Gamma sin(phi)), speed
    g T / 2, the exact multipliers; the fold located as the extremum of Gamma along the arclength, one multiplier
    1 there (the other e^2)."""
    e = 0.5
    threshold = math.pi * (1 - e) / (1 + e)
    family = bi.continue_periodic_orbit(ball, _system(ball, e), _guess(1.3, e), start=1.3, stop=1.0, period=1.0,
                                        steps=6)
    assert family.message.startswith("came back to start")
    assert family.parameters[0] == family.parameters[-1] == 1.3
    assert np.all(np.diff(family.arclength) > 0.0) and np.all(family.parameters > threshold)
    turn = int(np.argmin(family.parameters))
    assert np.all(np.diff(family.parameters[:turn + 1]) < 0.0) and np.all(np.diff(family.parameters[turn:]) > 0.0)
    halves = set()
    for gamma, o in zip(family.parameters, family.orbits, strict=True):
        phase = math.remainder(W * o.t, 2 * math.pi)
        phi = math.copysign(math.acos(threshold / gamma), phase)  # the branch: the sign of the phase
        trace = 1 + e * e - (1 + e) ** 2 * gamma * math.sin(phi)
        closed = np.sort_complex(np.roots([1.0, -trace, e * e]))
        assert abs(phase - phi) < 1e-9 and abs(o.v[0] - G / 2) < 1e-9 and o.residual <= ORBIT_TOL
        assert o.method == "exact" and np.abs(np.sort_complex(o.multipliers) - closed).max() < 1e-9
        assert o.stable == (phi > 0.0)
        halves.add(phi > 0.0)
    assert halves == {True, False}
    assert [b.kind for b in family.bifurcations] == ["fold"]
    fold = family.bifurcations[0]
    assert abs(fold.parameter - threshold) < 1e-9  # asked: 1e-6
    assert np.sort(np.abs(fold.multipliers)) == pytest.approx([e * e, 1.0], abs=1e-6)


def test_the_fold_with_central_differences_and_the_point_budget(ball):
    """jacobian="central" takes the corrector's G_x by central differences (step ORBIT_STEP): the same fold, to 1e-8
    (measured 3e-11: the differences' noise on the tangent's p component); max_points ends the family where it says."""
    e = 0.5
    threshold = math.pi * (1 - e) / (1 + e)
    family = bi.continue_periodic_orbit(ball, _system(ball, e), _guess(1.2, e), start=1.2, stop=1.0, period=1.0,
                                        steps=4, jacobian="central")
    assert family.orbits[0].method == "central" and family.message.startswith("came back to start")
    folds = [b.parameter for b in family.bifurcations if b.kind == "fold"]
    assert len(folds) == 1 and abs(folds[0] - threshold) < 1e-8
    short = bi.continue_periodic_orbit(ball, _system(ball, e), _guess(1.2, e), start=1.2, stop=1.0, period=1.0,
                                       steps=4, max_points=3)
    assert len(short.orbits) == 3 and short.message == "stopped after max_points = 3 orbits"


def test_two_returns_square_the_multipliers(ball):
    """The period-1 orbit seen as a fixed point of P^2 (returns=2, period 2 T): its multipliers are mu^2, the exact
    Jacobian chained through the two bounces (and the two simulations)."""
    gamma, e = 1.45, 0.5
    _, _, closed = _closed_form(gamma, e)
    o = bi.find_periodic_orbit(ball, _system(ball, e)(gamma), 0, _guess(gamma, e), period=2.0, returns=2,
                               jacobian="exact")
    assert np.abs(np.sort_complex(o.multipliers) - np.sort_complex(closed**2)).max() < 1e-9


@pytest.fixture(scope="module")
def compass():
    robot, slope = bi.load("compass_gait"), math.radians(3)
    walker = bi.gait.Walker(robot, slope)
    nv = robot.model.nv
    legs = [robot.model.joints[robot.joint_id(n)].idx_v for n in ("left_hip", "right_hip")]
    perm = np.eye(nv)
    perm[legs] = perm[legs[::-1]]
    lift = np.zeros((nv, 2))
    lift[walker.base_q, [0, 1]] = 1.0

    def swap(q, v):
        """The leg swap, then the slope translation that puts the new stance foot at the origin."""
        q, v = perm @ q, perm @ v
        q[walker.base_q] -= walker.foot(q, "left_foot")[[0, 2]]
        return q, v

    def swap_jacobian(q, v):
        """d(swap)/d(q, v): q' = P q - E p(P q), v' = P v, with J the stance foot's (x, z) Jacobian at P q."""
        J = walker._foot_jacobian(perm @ q, "left_foot")
        out = np.zeros((2 * nv, 2 * nv))
        out[:nv, :nv], out[nv:, nv:] = perm - lift @ J @ perm, perm
        return out

    cycle = bi.gait.find_limit_cycle(robot, slope=slope)
    return robot, walker, swap, swap_jacobian, cycle


def test_the_compass_gait_by_find_periodic_orbit_with_the_exact_jacobian(compass):
    """Stance phases (pinocchio's constrained dynamics derivatives), the plastic strike's derivative, the leg swap's
    Jacobian: Newton converges quadratically to find_limit_cycle's gait, and the multipliers are those of the
    quotient's exact Poincare Jacobian (bi.gait.poincare_jacobian), the others zero (the pinned foot, J v = 0)."""
    robot, walker, swap, swap_jacobian, cycle = compass
    q, v = walker.lift(cycle.fixed_point + 1e-3)
    o = bi.find_periodic_orbit(robot, walker.resets(terminal=False), 0, (q, v), symmetry=swap, arrival=1,
                               symmetry_jacobian=swap_jacobian, contacts=[walker.contacts["left_foot"]],
                               options=walker.options, jacobian="exact")
    assert o.method == "exact" and abs(o.period - cycle.period) < 1e-9
    r = np.array(o.residuals)
    big = r[:-1] > 1e-7
    assert big.sum() >= 2 and (r[1:][big] / r[:-1][big] ** 2).max() < 10.0
    quotient = bi.gait.floquet_multipliers(bi.gait.poincare_jacobian(walker, cycle.fixed_point))
    assert np.abs(o.multipliers[:3] - quotient).max() < 1e-8
    assert np.abs(o.multipliers[3:]).max() < 1e-9


def test_the_exact_jacobian_with_contacts_against_central_differences(compass):
    """Away from the fixed point (the guess 1 mm/rad off), the exact DP against central differences of P."""
    robot, walker, swap, swap_jacobian, cycle = compass
    q, v = walker.lift(cycle.fixed_point + 1e-3)
    resets = [r if isinstance(r, bi.Reset) else bi.Reset(r) for r in walker.resets(terminal=False)]
    P = _ReturnMap(robot, resets, 0, 1, None, 1, swap, [walker.contacts["left_foot"]], 100.0, walker.options,
                   swap_jacobian)
    P.rebase(0.0, resets[0].guard.at(0.0).project(q), v)
    P(np.zeros(P.basis.shape[0]))
    exact = P.exact_jacobian()
    central = P.jacobian(np.zeros(P.basis.shape[0]), FD_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()


def test_the_compass_gait_family_doubles_where_the_walkers_continuation_says(compass):
    """bi.continue_periodic_orbit on the full hybrid system over the slope (the walker's resets at each slope, the
    leg swap with its Jacobian) locates the period doubling where bi.gait.continue_gait (the quotient map, exact
    dP/d(slope), pseudo-arclength) does: two different machineries, to 1e-9 rad."""
    robot, walker, swap, swap_jacobian, _ = compass
    start, stop = math.radians(4.0), math.radians(4.6)
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=start).fixed_point)
    family = bi.continue_periodic_orbit(robot, lambda p: bi.gait.Walker(robot, p).resets(terminal=False), (q, v),
                                        start=start, stop=stop, arrival=1, contacts=[walker.contacts["left_foot"]],
                                        symmetry=swap, symmetry_jacobian=swap_jacobian, steps=6, options=walker.options)
    ours = [b.parameter for b in family.bifurcations if b.kind == "period-doubling"]
    theirs = [b.parameter for b in bi.gait.continue_gait(robot, start=start, stop=stop).bifurcations
              if b.kind == "period-doubling"]
    assert family.orbits[0].method == "exact" and len(ours) == len(theirs) == 1
    assert abs(ours[0] - theirs[0]) < 1e-9


def test_a_lift_off_within_a_return_is_not_differentiated():
    """A body on three prismatic joints with a heavy spinning arm: the arm's pull lifts its foot off at once, with a
    pulling force, not a crossing of f_n = 0. The exact Jacobian refuses that lift-off by name (a crossing is
    differentiated: tests/test_orbit_liftoff.py)."""
    import pinocchio as pin

    from bundleimpact._orbit_jacobian import NotDifferentiable, return_derivative

    model = pin.Model()
    j = 0
    for name, jm in (("x", pin.JointModelPX()), ("y", pin.JointModelPY()), ("z", pin.JointModelPZ())):
        j = model.addJoint(j, jm, pin.SE3.Identity(), name)
        body = (0.3, 0.01 * np.eye(3)) if name == "z" else (0.0, np.zeros((3, 3)))  # the body rides on z
        model.appendBodyToJoint(j, pin.Inertia(body[0], np.zeros(3), body[1]), pin.SE3.Identity())
    model.addFrame(pin.Frame("foot", j, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.05])), pin.FrameType.OP_FRAME))
    arm = model.addJoint(j, pin.JointModelRX(), pin.SE3.Identity(), "arm")
    model.appendBodyToJoint(arm, pin.Inertia(1.0, np.array([0.0, 0.1, 0.3]), 0.003 * np.eye(3)), pin.SE3.Identity())
    robot = bi.Robot("hopper", model, "fixed")
    foot = bi.Contact(robot, "foot", "point", friction=None)
    strike = bi.Reset(bi.FrameGuard(robot, "foot"), add=[foot])
    run = bi.simulate(robot, np.array([0.0, 0.0, 0.05, 0.3]), np.array([0.0, 0.0, 0.0, 9.0]), t_final=2.0,
                      guards=[strike], contacts=[foot], max_impacts=1)
    assert [e.kind for e in run.events][:2] == ["lift-off", "impact"]
    with pytest.raises(NotDifferentiable, match="lift-off"):
        return_derivative(robot, [strike], [run], [foot])


def test_a_moving_plane_without_its_acceleration_falls_back_to_central_differences(ball):
    """The table as a MovingPlane whose motion gives (o, o') only: "auto" takes central differences (of the same
    orbit and multipliers, to their accuracy), "exact" refuses naming the missing acceleration."""
    gamma, e, A = 1.45, 0.5, 1.45 * G / W**2
    def motion(t):
        return [0, 0, A * math.sin(W * t)], [0, 0, A * W * math.cos(W * t)]

    plane = bi.MovingPlane(ball, "ball_bottom", motion, time_scale=1.0)
    resets = [bi.Reset(plane, impact=plane.impact(e))]
    o = bi.find_periodic_orbit(ball, resets, 0, _guess(gamma, e), period=1.0)
    _, phi, closed = _closed_form(gamma, e)
    assert o.method == "central" and abs(((W * o.t) % (2 * math.pi)) - phi) < 1e-9
    assert np.abs(np.sort_complex(o.multipliers) - closed).max() < 1e-6
    with pytest.raises(bi.InvalidInputError, match="no acceleration"):
        bi.find_periodic_orbit(ball, resets, 0, _guess(gamma, e), period=1.0, jacobian="exact")
