"""Walking: the rimless wheel against its closed form, compass gait limit cycles, the period-doubling route."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact.gait.cycles import default_guess, rimless_wheel_parameters
from bundleimpact.gait.walker import Walker, WalkerSpec


@pytest.fixture(scope="module")
def wheel():
    return bi.load("rimless_wheel")


@pytest.fixture(scope="module")
def compass():
    return bi.load("compass_gait")


# hub inertia -> tolerance of the multiplier: both wheels have the exact DP (the point-mass wheel's stance by the
# minimal-coordinate KKT system and its derivatives, the hub wheel's by pinocchio's constrained dynamics)
MULTIPLIER_TOL = {0.0: 1e-9, 1e-4: 1e-9}


@pytest.mark.parametrize("hub_inertia", sorted(MULTIPLIER_TOL))
@pytest.mark.parametrize("degrees", [4.5, 5.0])
def test_rimless_wheel_matches_its_closed_form(hub_inertia, degrees):
    wheel = bi.load("rimless_wheel", hub_inertia=hub_inertia)
    slope = math.radians(degrees)
    closed = bi.gait.rimless_wheel_steady_state(slope=slope, **rimless_wheel_parameters(wheel))
    guess = default_guess(wheel, slope) * np.array([1.0, 1.2])  # start 20 % too fast
    cycle = bi.gait.find_limit_cycle(wheel, slope=slope, guess=guess)
    assert cycle.iterations > 1 and cycle.residual < 1e-10
    assert abs(cycle.fixed_point[1]) == pytest.approx(closed.omega_plus, abs=1e-9)
    assert cycle.period == pytest.approx(closed.period, abs=1e-9)
    assert cycle.step_length == pytest.approx(closed.step_length, abs=1e-12)
    assert cycle.speed == pytest.approx(closed.step_length / closed.period, abs=1e-9)
    assert cycle.energy_loss == pytest.approx(closed.energy_loss, rel=1e-9)
    # DP on the 1-D section (the strike resets the stance angle: no second multiplier)
    assert len(cycle.multipliers) == 1
    assert cycle.multipliers[0] == pytest.approx(closed.multiplier, abs=MULTIPLIER_TOL[hub_inertia])
    assert cycle.jacobian is not None
    assert cycle.stable


def test_rimless_wheel_closed_form_limits():
    """Point-mass limit: c = cos(2 alpha), multiplier cos^2(2 alpha); small slopes do not roll."""
    s = bi.gait.rimless_wheel_steady_state(1.0, 1.0, 8, 0.0, math.radians(5.0))
    assert s.multiplier == pytest.approx(math.cos(math.pi / 4) ** 2, abs=1e-15)
    assert s.omega_plus == pytest.approx(math.cos(math.pi / 4) * s.omega_minus, abs=1e-15)
    assert s.energy_loss == pytest.approx(9.81 * 2 * math.sin(math.pi / 8) * math.sin(math.radians(5.0)), abs=1e-12)
    assert not bi.gait.rimless_wheel_steady_state(1.0, 1.0, 8, 0.0, math.radians(2.0)).rolls



@pytest.mark.parametrize(("args", "message"), [
    ((0.0, 1.0, 8, 0.1, 0.1), "mass must be > 0"),
    ((1.0, -1.0, 8, 0.1, 0.1), "length must be > 0"),
    ((1.0, 1.0, 2, 0.1, 0.1), "spokes must be an integer >= 3"),
    ((1.0, 1.0, 8.0, 0.1, 0.1), "spokes must be an integer"),
    ((1.0, 1.0, 8, -0.1, 0.1), "hub_inertia must be >= 0"),
    ((1.0, 1.0, 8, 0.1, -0.1), "slope must be >= 0"),  # uphill: sqrt of a negative K
    ((1.0, 1.0, 8, 0.1, math.nan), "slope must be a finite number"),
    ((1e-300, 1e-10, 8, 1.0, 0.1), "no finite steady state"),  # m l^2 underflows: c = 1, 1 / (1 - c^2)
    ((1e300, 1e300, 8, 0.1, 0.1), "no finite steady state"),
])
def test_rimless_wheel_closed_form_refuses_bad_parameters(args, message):
    with pytest.raises(bi.InvalidInputError, match=message):
        bi.gait.rimless_wheel_steady_state(*args)


@pytest.mark.parametrize("robot", [None, 1, "compass_gait"])
def test_gait_functions_refuse_what_is_no_robot(robot):
    with pytest.raises(bi.InvalidInputError, match="robot must be a Robot"):
        bi.gait.find_limit_cycle(robot, slope=0.05)
    with pytest.raises(bi.InvalidInputError, match="robot must be a Robot"):
        bi.gait.Walker(robot, 0.05, WalkerSpec(("left_foot", "right_foot"), swap=(("left_hip", "right_hip"),)))


def test_rimless_wheel_without_a_gait_is_a_clear_error(wheel):
    with pytest.raises(bi.BundleImpactError, match="no rolling gait"):
        bi.gait.find_limit_cycle(wheel, slope=math.radians(2.0))


@pytest.mark.parametrize("degrees", [1.0, 3.0, 5.0])
def test_compass_gait_limit_cycles(compass, degrees):
    slope = math.radians(degrees)
    cycle = bi.gait.find_limit_cycle(compass, slope=slope)
    assert cycle.residual < 1e-10
    # energy balance: the strike loses what one step down the slope releases, M g L sin(slope)
    assert cycle.energy_loss == pytest.approx(20.0 * 9.81 * cycle.step_length * math.sin(slope), rel=1e-8)
    assert cycle.speed == pytest.approx(cycle.step_length / cycle.period, rel=1e-15)
    # post-impact section: both feet on the slope, th_sw = -th_st - 2 slope
    assert cycle.fixed_point[1] == pytest.approx(-cycle.fixed_point[0] - 2 * slope, abs=1e-9)
    assert len(cycle.multipliers) == 3  # the section's dimension: no zero multiplier from the strike
    # stable up to about 4.39 degrees, then the period-one gait loses stability by period doubling
    assert cycle.stable == (degrees < 4.3)
    if degrees == 5.0:
        assert cycle.multipliers[0].real < -1.0 and abs(cycle.multipliers[0].imag) < 1e-9


def test_compass_gait_sweep_doubles_its_period(compass):
    sweep = bi.gait.slope_sweep(compass, np.radians([4.0, 4.8]), steps=6, transient=40)
    assert sweep.falls == ()
    assert sweep.distinct_periods(0) == 1
    assert sweep.distinct_periods(1, tol=1e-4) == 2
    short, long = np.unique(np.round(sweep.periods[1], 4))
    assert long - short > 0.05


def test_one_step_quotients_the_slope_translation_and_leg_swap(compass):
    """The state after a strike, mapped back, starts the next step: P(x*) = x* with the stance foot at 0."""
    slope = math.radians(3.0)
    walker = Walker(compass, slope)
    cycle = bi.gait.find_limit_cycle(compass, slope=slope)
    q, v = walker.lift(cycle.fixed_point)
    assert_close(walker.foot(q, "left_foot"), np.zeros(3), atol=1e-14)
    assert abs(walker.normal @ walker.foot(q, "right_foot")) < 1e-9  # both feet on the slope
    run = walker.step(q, v, "left_foot")
    strike = run.impacts[-1]
    assert "right_foot" in strike.name and run.status == "finished"
    new_foot = walker.foot(run.q[-1], "right_foot")
    assert abs(walker.normal @ new_foot) < 1e-9  # struck on the slope, a step down it
    assert walker.tangent @ new_foot == pytest.approx(cycle.step_length, abs=1e-12)
    assert_close(walker.reduce(run.q[-1], run.v[-1], "right_foot"), cycle.fixed_point, atol=1e-9)


def test_walker_errors(compass):
    with pytest.raises(bi.InvalidInputError, match="not a sagittal walker"):
        Walker(bi.load("pendulum_cart"), 0.05)
    with pytest.raises(bi.InvalidInputError):
        Walker(compass, math.nan)


def test_slope_momentum_jump_at_a_strike_matches_classify(compass):
    """The slope translation's momentum jumps by the tangential impulse of the strike; classify agrees:
    the foot-height guard is vertical (slope-invariant), so a frictionless strike keeps the connection
    while the sticking (planar plastic) strike changes it."""
    slope = math.radians(3.0)
    walker = Walker(compass, slope)
    bundle = walker.slope_bundle()
    cycle = bi.gait.find_limit_cycle(compass, slope=slope)
    q, v = walker.lift(cycle.fixed_point)
    strike = walker.step(q, v, "left_foot", bundle=bundle).impacts[-1]
    tangential = walker.tangent[[0, 2]] @ strike.impulse
    assert strike.momentum_jump[0] == pytest.approx(tangential, abs=1e-10)
    assert strike.connection_jump[0] == pytest.approx(tangential / 20.0, abs=1e-10)  # total mass 20 kg
    guard = bi.FrameGuard(compass, "right_foot", walker.normal, 0.0)
    sticking = bi.classify(bundle, guard, impact=bi.ContactImpact(compass, [walker.contacts["right_foot"]]))
    frictionless = bi.classify(bundle, guard, impact=bi.ElasticImpact(guard, restitution=0.0))
    assert sticking.vertical and frictionless.vertical
    assert sticking.connection == "changed" and frictionless.connection == "preserved"
    assert abs(strike.momentum_jump[0]) > 1e-3  # the gait's strikes do change it


def test_five_link_biped_takes_a_controlled_step():
    """The same machinery on a torque-controlled five-link biped: stance pinned, a plastic strike ahead."""
    robot = bi.load("five_link_biped")
    walker = Walker(robot, 0.0)
    q, v = walker.lift(np.array([0.0, -0.25, 0.0, 0.35, -0.9] + [0.0] * 5))
    target = q.copy()
    target[6] = -0.6  # extend the swing knee (gently: stiffer gains pull the stance foot off the ground)

    def pd(t, q, v):
        tau = np.zeros(robot.model.nv)
        tau[3:] = 60.0 * (target[3:] - q[3:]) - 6.0 * v[3:]  # hips and knees; torso and base are passive
        return tau

    run = walker.step(q, v, "left_foot", control=pd, t_max=2.0)
    assert run.status == "finished" and len(run.impacts) == 1
    assert not [e for e in run.events if e.kind == "lift-off"]  # the stance foot pushes throughout
    strike = run.impacts[0]
    assert strike.time > 0.05 and "right_foot" in strike.name
    assert strike.impulse[1] > 0.0  # the ground pushes up
    for qq in run.q:  # the stance foot stays pinned at the origin
        assert np.linalg.norm(walker.foot(qq, "left_foot")) < 1e-9
    J = walker.contacts["right_foot"].jacobian
    import pinocchio as pin

    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, strike.q)
    assert_close(J(data) @ strike.v_plus, np.zeros(2), atol=1e-12, what="struck foot at rest")


def test_rimless_wheel_needs_the_spoke_to_push():
    """A heavy-hub six-spoke wheel on a steep slope passes over the top but would need the ground to pull."""
    s = bi.gait.rimless_wheel_steady_state(1.0, 1.0, 6, 0.05, math.radians(25.0))
    assert s.omega_plus**2 > 2 * 9.81 / 1.05 * (1 - math.cos(math.radians(25.0) - math.pi / 6))  # over the top
    assert 9.81 * math.cos(math.radians(25.0) + math.pi / 6) < s.omega_minus**2  # N < 0 at the strike
    assert not s.rolls


def test_walk_and_step_share_one_strike_rule(compass):
    """The first strike of a walk is the step's (same reset, same foot by guard index), the feet alternate,
    and the walk stops at the strike after its last step, not applied (the impact cap)."""
    slope = math.radians(3.0)
    walker = Walker(compass, slope)
    x = default_guess(compass, slope)
    q, v = walker.lift(x)
    one = walker.step(q, v, "left_foot")
    run = walker.walk(x, steps=2)
    assert [walker.strike_foot(e) for e in run.impacts] == ["right_foot", "left_foot"]
    assert run.status == "impact_cap" and run.impacts[0].guard_index == 1
    assert run.impacts[0].time == pytest.approx(one.impacts[0].time, abs=1e-12)
    assert_close(run.impacts[0].v_plus, one.impacts[0].v_plus, atol=1e-12)
    assert abs(walker.normal @ walker.foot(run.q[-1], "right_foot")) < 1e-9  # stopped on the third strike
    with pytest.raises(bi.InvalidInputError, match="steps"):
        walker.walk(x, steps=0)


def test_walker_options_are_one_validated_object(compass):
    assert Walker(compass, 0.05).options == bi.SimulationOptions(rtol=1e-11, atol=1e-11)
    walker = Walker(compass, 0.05, options=bi.SimulationOptions(rtol=1e-9, atol=1e-8), rtol=1e-10)
    assert (walker.rtol, walker.atol) == (1e-10, 1e-8)
    for bad in ({"rtol": 10.0}, {"atol": 0.0}, {"options": "tight"}):
        with pytest.raises(bi.InvalidInputError):
            Walker(compass, 0.05, **bad)
    with pytest.raises(bi.InvalidInputError, match="rtol"):
        bi.gait.find_limit_cycle(compass, slope=0.05, rtol=1.0)


def test_distinct_periods_cluster_the_recorded_periods():
    sweep = bi.gait.GaitSweep("compass_gait", np.array([0.07, 0.08, 0.09]),
                         [np.array([0.7, 0.5, 0.5 + 1e-7, 0.7 - 2e-7]), np.array([0.6] * 4), np.array([])], (0.09,))
    assert_close(sweep.period_values(0), [0.5 + 5e-8, 0.7 - 1e-7], atol=1e-15)
    assert [sweep.distinct_periods(i) for i in range(3)] == [2, 1, 0]
    assert sweep.distinct_periods(0, tol=0.3) == 1
    with pytest.raises(bi.InvalidInputError):
        sweep.distinct_periods(3)


def test_gait_options_are_validated(compass, wheel):
    """fd_step = 0 once divided by zero in DP (nan multipliers); a bad stance was a raw KeyError."""
    slope = math.radians(4.5)
    guess = default_guess(wheel, slope)
    for bad in ({"fd_step": 0.0}, {"tol": -1.0}, {"max_iter": 0}, {"guess": [1.0, 2.0, 3.0]},
                {"guess": [0.0, math.nan]}):
        with pytest.raises(bi.InvalidInputError):
            bi.gait.find_limit_cycle(wheel, slope=slope, **{"guess": guess, **bad})
    for bad in ({"steps": 0}, {"transient": -1}, {"max_transient": 3}, {"settle_tol": 0.0}, {"slopes": []},
                {"progress": "bar"}):
        with pytest.raises(bi.InvalidInputError):
            bi.gait.slope_sweep(wheel, **{"slopes": [slope], "guess": guess, **bad})
    walker = Walker(compass, 0.05)
    q, v = walker.lift(default_guess(compass, math.radians(3.0)))
    with pytest.raises(bi.UnknownNameError, match="left_foot"):
        walker.step(q, v, "left_toe")
