"""Several contacts released at one instant in the exact Jacobian of a return map (issue 11).

The system: two of tests/test_orbit_liftoff.py's hoppers side by side in one model (independent bodies, a metre
apart), started alike: both feet lift off at the same instant (the simulation reports two lift-offs at one time),
only the first lands (the section), the other flies on. A perturbation releases them in either order, but the two
bodies do not interact, so the releases' saltation matrices commute and the return map is differentiable: with
mirrored arms (the whole contact force vanishes with f_n) and with arms 0.05 rad off (a tangential force left at
the release, so each saltation matrix is not the identity), the exact DP against central differences. One event
that releases several contacts is one crossing only where their normal forces vanish on one surface (parallel
gradients); the two feet's do not, and that event is refused by name.

Coupled feet (`_biped`: two legs hinged at one body): where a tangential force is left at the release, releasing one
foot makes the other pull, so the simulator releases both in one event (refused: different surfaces), and the same
release logged foot by foot is refused as coupled by name; where the whole force vanishes the order does not
matter, and the exact DP agrees with central differences. A contact kept on with zero force at a release, and a
strike at the instant of a release, are refused by name.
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
from bundleimpact.orbits import _jacobian, _ReturnMap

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
    # one instant, in either order (the twins' forces vanish together: which is first is rounding's choice)
    assert sorted(e.released for e in lifts) == [("a_foot",), ("b_foot",)] and lifts[0].time == lifts[1].time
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


def _biped(lc: float = 0.1):
    """A body on (x, z) sliders with two legs hinged at it (passive, splayed +-0.4 rad, 0.1 kg each with their centre
    of mass ``lc`` [m] above the hip), point feet 0.2 m down the legs, and the hopper's two arms spinning in the x-z
    plane in opposite senses: mirror-symmetric, so both feet's normal forces vanish at one instant (with lc = 0.1 a
    tangential squeeze is left there; with lc = 0 the whole force vanishes). The feet share the body's inertia (their
    Delassus block is not zero). The section: foot a's plastic landing, or (lc = 0, where that landing releases the
    foot again) the body falling back to its standing height on an elastic stop (restitution 0.5)."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    model.appendBodyToJoint(j, pin.Inertia(0.0, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
    base = model.addJoint(j, pin.JointModelPZ(), pin.SE3.Identity(), "z")
    model.appendBodyToJoint(base, pin.Inertia(0.3, np.zeros(3), 0.01 * np.eye(3)), pin.SE3.Identity())
    for name in "ab":
        leg = model.addJoint(base, pin.JointModelRY(), pin.SE3.Identity(), name + "_hip")
        model.appendBodyToJoint(leg, pin.Inertia(0.1, np.array([0.0, 0.0, lc]), 0.001 * np.eye(3)), pin.SE3.Identity())
        model.addFrame(pin.Frame(name + "_foot", leg, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.2])),
                                 pin.FrameType.OP_FRAME))
    for name, x_arm in (("left", 0.1), ("right", -0.1)):
        arm = model.addJoint(base, pin.JointModelRY(), pin.SE3.Identity(), name)
        model.appendBodyToJoint(arm, pin.Inertia(0.5, np.array([x_arm, 0.0, 0.3]), 0.003 * np.eye(3)),
                                pin.SE3.Identity())
    robot = bi.Robot("biped", model, "fixed")
    feet = [bi.Contact(robot, f"{s}_foot", "planar", friction=None) for s in "ab"]
    s = 0.4
    land = bi.Reset(bi.FrameGuard(robot, "a_foot"), add=[feet[0]])
    if lc == 0.0:
        stop = bi.JointGuard(robot, "z", 0.2 * np.cos(s), limit="lower")
        land = bi.Reset(stop, impact=bi.ElasticImpact(stop, restitution=0.5))
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [land], 0, 0, None, 1, None, feet, 100.0, options)
    P.rebase(0.0, np.array([0.0, 0.2 * np.cos(s), s, -s, -2.5, 2.5]), np.array([0.0, 0.0, 0.0, 0.0, 14.0, -14.0]))
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    return robot, feet, land, P, x, run


def test_coupled_feet_released_at_one_instant_are_refused_and_auto_takes_central_differences():
    """The coupled biped (`_biped`, lc = 0.1): with a's foot let go, b's normal force is -0.13 N (and a's with b's let
    go), so the simulator releases both in one event; their force gradients are mirror images (different surfaces),
    and a perturbation releases both at the earlier of two crossings (a kink). Logged one by one at one instant, the
    pair is refused as coupled by name, and "exact" refuses the return in one line, "auto" takes central differences.
    (The code before this change refused both too: the merged event as here, the split one by the pulling-force
    check on b_foot. The coupled case it did multiply through silently is two impacts at one instant:
    tests/test_orbit_simultaneous.py.)"""
    robot, feet, land, P, x, run = _biped()
    lift = run.events[0]
    assert lift.kind == bi.EventKind.LIFT_OFF and lift.released == ("a_foot", "b_foot")
    with pytest.raises(NotDifferentiable, match="vanish on different surfaces"):
        P.exact_jacobian()
    one = dataclasses.replace(lift, released=("a_foot",), name="a_foot")
    other = dataclasses.replace(lift, released=("b_foot",), name="b_foot")
    split = dataclasses.replace(run, events=[one, other, *run.events[1:]])
    with pytest.raises(NotDifferentiable, match="are coupled") as err:
        return_derivative(robot, [land], [split], feet)
    message = str(err.value)
    assert "'a_foot'" in message and "'b_foot'" in message and f"{lift.time:.9g}" in message and "\n" not in message
    with pytest.raises(bi.InvalidInputError, match="no exact Jacobian for this return"):
        _jacobian(P, x, RETURN_STEP, "exact", "exact")
    auto, method = _jacobian(P, x, RETURN_STEP, "exact", "auto")
    assert method == "central"
    assert np.array_equal(auto, P.jacobian(x, RETURN_STEP))


def test_an_impact_at_the_instant_of_a_release_is_refused(twins):
    """A strike logged at the instant of a lift-off: a perturbation takes them in either order (refused by name)."""
    robot, feet, land = twins
    _, _, run = _return(twins, 0.05)
    first, second, strike = run.events
    early = dataclasses.replace(strike, time=second.time)
    with pytest.raises(NotDifferentiable, match="happen at one instant") as err:
        return_derivative(robot, [land], [dataclasses.replace(run, events=[first, second, early])], feet)
    assert "\n" not in str(err.value)


def test_a_contact_kept_with_zero_force_at_a_release_is_refused(twins):
    """The twins' run with b's release dropped: b is held on through a's lift-off although its force is zero there
    too, so a perturbation releases either first (refused by name)."""
    robot, feet, land = twins
    _, _, run = _return(twins, 0.05)
    first, _, *rest = run.events
    kept = dataclasses.replace(run, events=[first, *rest])
    with pytest.raises(NotDifferentiable, match="'b_foot' is zero") as err:
        return_derivative(robot, [land], [kept], feet)
    assert "held on" in str(err.value) and "\n" not in str(err.value)


COUPLED_STEP = 1e-6
"""Central-difference step of the coupled release whose whole force vanishes: the pieces of the map differ at second
order (flows O(step) apart over O(step) times), so central differences converge to DP at first order (measured error
7.9e-5, 7.9e-6, 7.9e-7 at steps 1e-4, 1e-5, 1e-6 against DP of largest entry 23)."""


def test_coupled_feet_whose_whole_force_vanishes_are_exact():
    """The biped with lc = 0: both feet released at one instant in separate events, their forces zero in every
    flow; coupled (J_a M^-1 J_b^T is not zero) but each saltation matrix is the identity (F+ = F-), so the order
    does not matter: the exact DP against central differences."""
    robot, feet, _, P, x, run = _biped(0.0)
    a, b, *_ = run.events
    assert (a.kind, b.kind) == (bi.EventKind.LIFT_OFF,) * 2 and {a.released, b.released} == {("a_foot",), ("b_foot",)}
    assert abs(b.time - a.time) < 1e-12
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, a.q)
    pin.updateFramePlacements(robot.model, data)
    Ja, Jb = (feet[i].jacobian(data) for i in (0, 1))
    assert np.abs(Ja @ np.linalg.solve(robot.mass_matrix(a.q), Jb.T)).max() > 0.1
    exact = P.exact_jacobian()
    central = P.jacobian(x, COUPLED_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
