"""Walking: the rimless wheel against its closed form, compass gait limit cycles, the period-doubling route."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact.walking import Walker, rimless_wheel_parameters


@pytest.fixture(scope="module")
def wheel():
    return bi.load("rimless_wheel")


@pytest.fixture(scope="module")
def compass():
    return bi.load("compass_gait")


@pytest.mark.parametrize("degrees", [4.5, 5.0])
def test_rimless_wheel_matches_its_closed_form(wheel, degrees):
    slope = math.radians(degrees)
    closed = bi.rimless_wheel_steady_state(slope=slope, **rimless_wheel_parameters(wheel))
    guess = bi.walking.default_guess(wheel, slope) * np.array([1.0, 1.2])  # start 20 % too fast
    cycle = bi.find_limit_cycle(wheel, slope=slope, guess=guess)
    assert cycle.iterations > 1 and cycle.residual < 1e-10
    assert abs(cycle.fixed_point[1]) == pytest.approx(closed.omega_plus, abs=1e-9)
    assert cycle.period == pytest.approx(closed.period, abs=1e-9)
    assert cycle.step_length == pytest.approx(closed.step_length, abs=1e-12)
    assert cycle.speed == pytest.approx(closed.step_length / closed.period, abs=1e-9)
    assert cycle.energy_loss == pytest.approx(closed.energy_loss, rel=1e-9)
    assert abs(cycle.multipliers[0]) == pytest.approx(closed.multiplier, abs=1e-5)  # finite differences, step 1e-6
    assert abs(cycle.multipliers[1]) < 1e-4  # the strike resets the stance angle
    assert cycle.stable


def test_rimless_wheel_closed_form_limits():
    """Point-mass limit: c = cos(2 alpha), multiplier cos^2(2 alpha); small slopes do not roll."""
    s = bi.rimless_wheel_steady_state(1.0, 1.0, 8, 0.0, math.radians(5.0))
    assert s.multiplier == pytest.approx(math.cos(math.pi / 4) ** 2, abs=1e-15)
    assert s.omega_plus == pytest.approx(math.cos(math.pi / 4) * s.omega_minus, abs=1e-15)
    assert s.energy_loss == pytest.approx(9.81 * 2 * math.sin(math.pi / 8) * math.sin(math.radians(5.0)), abs=1e-12)
    assert not bi.rimless_wheel_steady_state(1.0, 1.0, 8, 0.0, math.radians(2.0)).rolls


def test_rimless_wheel_without_a_gait_is_a_clear_error(wheel):
    with pytest.raises(bi.BundleImpactError, match="no rolling gait"):
        bi.find_limit_cycle(wheel, slope=math.radians(2.0))


@pytest.mark.parametrize("degrees", [1.0, 3.0, 5.0])
def test_compass_gait_limit_cycles(compass, degrees):
    slope = math.radians(degrees)
    cycle = bi.find_limit_cycle(compass, slope=slope)
    assert cycle.residual < 1e-10
    # energy balance: the strike loses what one step down the slope releases, M g L sin(slope)
    assert cycle.energy_loss == pytest.approx(20.0 * 9.81 * cycle.step_length * math.sin(slope), rel=1e-8)
    assert cycle.speed == pytest.approx(cycle.step_length / cycle.period, rel=1e-15)
    # post-impact section: both feet on the slope, th_sw = -th_st - 2 slope
    assert cycle.fixed_point[1] == pytest.approx(-cycle.fixed_point[0] - 2 * slope, abs=1e-9)
    assert abs(cycle.multipliers[-1]) < 1e-4  # central differences, step 1e-6, of a map integrated to 1e-11
    # stable up to about 4.3 degrees, then the period-one gait loses stability by period doubling
    assert cycle.stable == (degrees < 4.3)
    if degrees == 5.0:
        assert cycle.multipliers[0].real < -1.0 and abs(cycle.multipliers[0].imag) < 1e-9


def test_compass_gait_sweep_doubles_its_period(compass):
    sweep = bi.slope_sweep(compass, np.radians([4.0, 4.8]), steps=6, transient=40)
    assert sweep.falls == ()
    assert sweep.distinct_periods(0) == 1
    assert sweep.distinct_periods(1, tol=1e-4) == 2
    short, long = np.unique(np.round(sweep.periods[1], 4))
    assert long - short > 0.05


def test_one_step_quotients_the_slope_translation_and_leg_swap(compass):
    """The state after a strike, mapped back, starts the next step: P(x*) = x* with the stance foot at 0."""
    slope = math.radians(3.0)
    walker = Walker(compass, slope)
    cycle = bi.find_limit_cycle(compass, slope=slope)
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
