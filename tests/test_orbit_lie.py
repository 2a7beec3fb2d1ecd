"""The exact Jacobian of a return map on a Lie group (issue 11, item 4, gap 2b): a free-flying box bouncing on a
plane on one corner.

The free flyer has nq = 7, nv = 6: variations are q (+) dq in pinocchio's tangent space, the flow's
d(dq)/dt = dv - ad_v dq, each phase integrated in the chart q0 (+) xi, the section's coordinates q (-) q0 carried
by pin.dDifference. No closed form: DP against central differences of the simulated return map (step stated);
dropping the ad term or the dDifference makes them disagree by O(1) and O(0.1) (measured 15 and 0.2), so the
check can fail.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact._orbit_jacobian import unsupported
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

RETURN_STEP = 1e-4
"""Central-difference step (section coordinates) of the check: measured error 5e-8 against the exact DP here
(1e-5: 3e-7, 1e-6: 1.4e-6, the noise of event times located to 1e-14 over the step)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry of DP (measured 7e-9)."""


@pytest.fixture(scope="module")
def box():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.appendBodyToJoint(j, pin.Inertia(1.0, np.zeros(3), np.diag([0.02, 0.05, 0.08])), pin.SE3.Identity())
    corner = pin.SE3(np.eye(3), np.array([0.1, 0.05, -0.15]))
    model.addFrame(pin.Frame("corner", j, 0, corner, pin.FrameType.OP_FRAME))
    robot = bi.Robot("box", model, "free-flyer")
    guard = bi.FrameGuard(robot, "corner")
    return robot, bi.Reset(guard, impact=ElasticImpact(guard, restitution=0.9))


def test_a_free_flyer_is_differentiated_exactly(box):
    robot, bounce = box
    assert robot.model.nq == 7 and robot.model.nv == 6
    assert unsupported(robot, [bounce], [], None) is None  # "auto" takes the exact Jacobian


@pytest.mark.parametrize("spin", [(1.0, 0.5, -0.7), (-2.0, 1.5, 0.4)])
def test_the_exact_jacobian_of_a_tumbling_box_against_central_differences(box, spin):
    robot, bounce = box
    model = robot.model
    q0 = bounce.guard.at(0.0).project(pin.integrate(model, pin.neutral(model), np.array([0, 0, 0.3, 0.2, -0.1, 0.3])))
    v0 = np.array([0.2, -0.1, 2.0, *spin])
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [bounce], 0, 0, None, 1, None, [], 100.0, options)
    P.rebase(0.0, q0, v0)
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    assert [e.kind for e in run.events] == [bi.EventKind.IMPACT]
    assert np.abs(pin.difference(model, q0, P.compared)[3:]).max() > 0.1  # it turned: dDifference is not I
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
