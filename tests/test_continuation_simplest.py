"""Bifurcations of a real gait family solved in minimal coordinates: Garcia's simplest walker.

Garcia, Chatterjee, Ruina and Coleman (J. Biomech. Eng. 120, 1998) report that the stable
(short-period) gait of the simplest walking model loses stability by period doubling at slope
0.0151; continued with the exact DP of its infinitesimal limit, the family shows it there, checked
against an independent Jacobian (central differences of the hybrid simulator's map) either side.
"""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi


@pytest.fixture(scope="module")
def simplest():
    return bi.load("simplest_walker")


@pytest.fixture(scope="module")
def family(simplest):
    return bi.gait.continue_gait(simplest, start=0.014, stop=0.0158, step=0.01, max_step=0.02, max_points=12,
                                 period_doubling=False)


def test_simplest_walker_period_doubles_where_garcia_found_it(simplest, family):
    pd = family.first("period-doubling")
    assert pd.branch == 1 and abs(pd.parameter - 0.0151) < 5e-5  # published to three digits
    assert np.min(np.abs(pd.multipliers + 1.0)) < 1e-8
    assert len(pd.multipliers) == 2  # the quotient of a 4-dimensional shape: section 3, planted foot 1
    below = bi.gait.find_limit_cycle(simplest, slope=pd.parameter - 1e-6, guess=pd.fixed_point, jacobian="central")
    above = bi.gait.find_limit_cycle(simplest, slope=pd.parameter + 1e-6, guess=pd.fixed_point, jacobian="central")
    assert below.multipliers[0].real > -1.0 > above.multipliers[0].real
    assert below.stable and not above.stable


def test_simplest_walker_family_is_stable_below_and_unstable_above(family):
    pd = family.first("period-doubling").parameter
    assert family.stable[family.values < pd - 1e-4].all()
    assert not family.stable[family.values > pd + 1e-4].any()
    assert np.isfinite(family.multipliers).all()  # every point has the section's two multipliers
