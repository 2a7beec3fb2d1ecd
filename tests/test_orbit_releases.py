"""Several contacts released at one instant in the exact Jacobian of a return map (issue 11).

The system: two of tests/test_orbit_liftoff.py's hoppers side by side in one model (independent bodies, a metre
apart), started alike: both feet lift off at the same instant (the simulation reports two lift-offs at one time),
only the first lands (the section), the other flies on. A perturbation releases them in either order, but the two
bodies do not interact, so the releases' saltation matrices commute and the return map is differentiable: with
mirrored arms (the whole contact force vanishes with f_n) and with arms 0.05 rad off (a tangential force left at
the release, so each saltation matrix is not the identity), the exact DP against central differences. One event
that releases several contacts is one crossing only where their normal forces vanish on one surface (parallel
gradients); the two feet's do not, and that event is refused by name.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from test_orbit_liftoff import add_hopper

import bundleimpact as bi
from bundleimpact._orbit_jacobian import NotDifferentiable, return_derivative
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the check (measured 1.3e-8 against DP of largest entry 21)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry of DP."""


@pytest.fixture(scope="module")
def twins():
    model = pin.Model()
    add_hopper(model, "a_")
    add_hopper(model, "b_", y=1.0)
    robot = bi.Robot("twins", model, "fixed")
    feet = [bi.Contact(robot, f"{s}_foot", "point", friction=None) for s in "ab"]
    return robot, feet, bi.Reset(bi.FrameGuard(robot, "a_foot"), add=[feet[0]])


def _return(twins, off):
    robot, feet, land = twins
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [land], 0, 0, None, 1, None, feet, 100.0, options)
    one = [0.0, 0.0, 0.05, -1.25 + off, 1.25]
    P.rebase(0.0, np.array(one + one), np.array([0.0, 0.0, 0.0, 15.0, -15.0] * 2))
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    return P, x, run


@pytest.mark.parametrize("off", [0.0, 0.05])
def test_two_releases_at_one_instant_against_central_differences(twins, off):
    P, x, run = _return(twins, off)
    lifts = [e for e in run.events if e.kind == bi.EventKind.LIFT_OFF]
    assert [e.released for e in lifts] == [("a_foot",), ("b_foot",)] and lifts[0].time == lifts[1].time
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()


def test_one_event_releasing_two_feet_on_different_surfaces_is_refused(twins):
    robot, feet, land = twins
    _, _, run = _return(twins, 0.05)
    first, second, *rest = run.events
    merged = dataclasses.replace(first, released=("a_foot", "b_foot"), name="a_foot+b_foot")
    together = dataclasses.replace(run, events=[merged, *rest])
    with pytest.raises(NotDifferentiable, match="vanish on different surfaces") as err:
        return_derivative(robot, [land], [together], feet)
    assert "\n" not in str(err.value)
    assert second.released == ("b_foot",)
