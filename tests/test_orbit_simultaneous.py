"""Events at one instant, and grazing ones, in the exact Jacobian of a return map (`return_derivative`).

The system: two pendulums (1 kg at 0.5 m) hinged 1 m apart, mirror images of each other, each bouncing on a stop at
the vertical (restitution 0.8), the first also on an elastic wall at 0.3 rad (the section): both strike their stops
at one instant (the simulator logs two impacts at one time). On fixed hinges their guards are decoupled
(dh_1 M^-1 dh_2^T = 0): either order gives the same motion, and the exact DP agrees with central differences (1e-10
measured, entries up to 3.3). Hung from a free 1 kg cart they are coupled through it (dh_1 M^-1 dh_2^T = -3.43): an
impulse on one changes the other's approach, the order changes the motion, and the return map jumps there (central
differences of step 1e-5 reach 3e4). The code before this check multiplied the two saltation matrices through
in the simulator's order and printed a plausible DP of largest entry 4.2 (measured: DP[3, 1] = 4.199); it is now
refused by name, "exact" refuses the return in one line and "auto" takes central differences.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact._orbit_jacobian import NotDifferentiable, return_derivative
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _jacobian, _ReturnMap

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the check (measured error 1.3e-10 against DP of largest entry
3.3)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry of DP."""


def _pendulums(cart: float):
    """(robot, resets, the return map at the mirrored start, x = 0, its run); ``cart`` the cart's mass (0: fixed
    hinges)."""
    model = pin.Model()
    parent = 0
    if cart > 0.0:
        parent = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "cart")
        model.appendBodyToJoint(parent, pin.Inertia(cart, np.zeros(3), 0.01 * np.eye(3)), pin.SE3.Identity())
    for name, x in (("p1", -0.5), ("p2", 0.5)):
        j = model.addJoint(parent, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([x, 0.0, 0.0])), name)
        model.appendBodyToJoint(j, pin.Inertia(1.0, np.array([0.0, 0.0, -0.5]), 0.01 * np.eye(3)), pin.SE3.Identity())
    robot = bi.Robot("pendulums", model, "fixed")
    stop1 = bi.JointGuard(robot, "p1", 0.0, limit="lower")
    stop2 = bi.JointGuard(robot, "p2", 0.0, limit="upper")
    wall = bi.JointGuard(robot, "p1", 0.3, limit="upper")
    resets = [bi.Reset(g, impact=bi.ElasticImpact(g, restitution=e)) for g, e in ((stop2, 0.8), (stop1, 0.8),
                                                                                   (wall, 1.0))]
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, resets, 2, 2, None, 1, None, [], 20.0, options)
    k = 1 if cart > 0.0 else 0
    q0, v0 = np.zeros(model.nq), np.zeros(model.nv)
    q0[k], q0[k + 1], v0[k], v0[k + 1] = 0.3, -0.3, -2.0, 2.0
    P.rebase(0.0, q0, v0)
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    return robot, resets, P, x, run


def test_decoupled_impacts_at_one_instant_against_central_differences():
    _, _, P, x, run = _pendulums(0.0)
    first, second, _ = run.events
    assert {first.name, second.name} == {"p1 >= 0", "p2 <= 0"} and first.time == second.time
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()


def test_coupled_impacts_at_one_instant_are_refused_and_auto_takes_central_differences():
    _, _, P, x, run = _pendulums(1.0)
    assert run.events[0].time == run.events[1].time and run.events[0].name != run.events[1].name
    with pytest.raises(NotDifferentiable, match="coupled through the inertia") as err:
        P.exact_jacobian()
    message = str(err.value)
    assert "'p1 >= 0'" in message and "'p2 <= 0'" in message and f"{run.events[0].time:.9g}" in message
    assert "\n" not in message
    with pytest.raises(bi.InvalidInputError, match="no exact Jacobian for this return"):
        _jacobian(P, x, RETURN_STEP, "exact", "exact")
    auto, method = _jacobian(P, x, RETURN_STEP, "exact", "auto")
    central = P.jacobian(x, RETURN_STEP)
    assert method == "central" and np.array_equal(auto, central)
    assert np.abs(central).max() > 1e3  # the map jumps: no derivative to report


def test_a_grazing_impact_is_refused():
    """The wall's impact logged with the velocity along the wall (dh v = 0): no transversal crossing."""
    robot, resets, P, x, run = _pendulums(0.0)
    *rest, wall = run.events
    v = wall.v_minus.copy()
    v[0] = 0.0
    grazing = dataclasses.replace(wall, v_minus=v)
    with pytest.raises(NotDifferentiable, match="grazing") as err:
        return_derivative(robot, resets, [dataclasses.replace(run, events=[*rest, grazing])])
    assert "'p1 <= 0.3'" in str(err.value)
