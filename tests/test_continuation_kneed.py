"""A fold on a real gait family: McGeer's kneed walker, continued down the slope in minimal coordinates.

From Hsu Chen's slope 0.0504 the stable period-one gait of the kneed walker (exact DP through its
knee strike and heel strike) is continued towards shallower slopes: its complex pair of multipliers
turns real and one of them passes +1 where the family turns back (a fold, near slope 0.032), and
pseudo-arclength carries on round it onto the unstable half of the family. The hybrid simulator
confirms both halves (a fixed point of its own return map, an unstable one with a central-difference
multiplier above 1) and that two gaits coexist at one slope.
"""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.gait.walker import Walker


@pytest.fixture(scope="module")
def kneed():
    return bi.load("kneed_walker")


@pytest.fixture(scope="module")
def family(kneed):
    return bi.gait.continue_gait(kneed, start=0.0504, stop=0.02, step=0.02, max_step=0.05, max_points=14,
                                 period_doubling=False)


def test_kneed_walker_family_turns_round_a_fold(family):
    folds = [b for b in family.bifurcations if b.kind == "fold"]
    assert len(folds) == 1 and 0.030 < folds[0].parameter < 0.0335
    # located by Brent's method on the tangent's slope component along the arclength: a multiplier is 1 there
    assert np.abs(folds[0].multipliers - 1.0).min() < 1e-6
    assert folds[0].parameter <= family.values.min()  # the extremum of the slope along the family
    i = int(np.argmin(family.values))  # the turning point of the family
    assert 0 < i < len(family.values) - 2  # points on both sides of it
    before, after = family.multipliers[:i], family.multipliers[i + 1:]
    assert (np.abs(before).max(axis=1) < 1.0).all()  # the stable half
    assert (after[:, 0].real > 1.0).all() and (np.abs(after[:, 0].imag) < 1e-12).all()  # through +1: unstable
    # the multiplier nearest +1 at the two points either side of the turn brackets it
    assert np.abs(family.multipliers[i - 1: i + 2] - 1.0).min() < 0.1


def test_both_halves_are_gaits_of_the_simulator(kneed, family):
    i = int(np.argmin(family.values))
    j = len(family.values) - 1  # on the unstable half, at a slope the stable half also walks
    walker = Walker(kneed, float(family.values[j]))
    x = family.points[j]
    assert np.abs(walker.return_map(x)[0] - x).max() < 1e-9
    central = bi.gait.find_limit_cycle(kneed, slope=float(family.values[j]), guess=x, jacobian="central")
    assert np.abs(central.fixed_point - x).max() < 1e-9 and abs(central.multipliers[0]) > 1.0
    k = int(np.argmin(np.abs(family.values[:i] - family.values[j])))  # the stable gait nearest that slope
    stable = bi.gait.find_limit_cycle(kneed, slope=float(family.values[j]), guess=family.points[k])
    assert stable.stable and np.abs(stable.fixed_point - x).max() > 1e-2  # two gaits at one slope
