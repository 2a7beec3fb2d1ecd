"""The exact Jacobian of a return through a lift-off (issue 11, item 4, gap 2c).

The system: a 0.3 kg body on (x, y, z) joints standing on a point foot (no friction limit), carrying two 0.5 kg arms
that spin about x in opposite senses; their pull lifts the foot off where its normal force falls through zero, the
body flies and lands plastically on its foot (the section). The lift-off has no jump: its saltation is
I + (F+ - F-) grad(f_n)^T / (grad(f_n) . F-), grad(f_n) from pinocchio's dlambda_dq and dlambda_dv. With mirrored
arms the whole contact force vanishes with f_n (F+ = F-); an arm 0.05 rad off leaves a tangential force there,
and the gradient term matters (without it DP is off by 0.014, measured). DP against central differences of the
simulated return map (step stated).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact._orbit_jacobian import _Pinned, _vector_field
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the check (measured error 5e-9 against DP of largest entry 21;
1e-4: 1.3e-7, 1e-6: 7e-8)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry of DP."""


def add_hopper(model: pin.Model, prefix: str = "", y: float = 0.0) -> None:
    """The hopper (see the module) added to ``model``, its joints and frames named with ``prefix``, its x slider
    placed at y [m] (several independent hoppers in one model)."""
    j = 0
    for name, jm in (("x", pin.JointModelPX()), ("y", pin.JointModelPY()), ("z", pin.JointModelPZ())):
        place = pin.SE3(np.eye(3), np.array([0.0, y, 0.0])) if name == "x" else pin.SE3.Identity()
        j = model.addJoint(j, jm, place, prefix + name)
        body = (0.3, 0.01 * np.eye(3)) if name == "z" else (0.0, np.zeros((3, 3)))
        model.appendBodyToJoint(j, pin.Inertia(body[0], np.zeros(3), body[1]), pin.SE3.Identity())
    foot = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.05]))
    model.addFrame(pin.Frame(prefix + "foot", j, 0, foot, pin.FrameType.OP_FRAME))
    for name, y_arm in (("left", 0.1), ("right", -0.1)):
        arm = model.addJoint(j, pin.JointModelRX(), pin.SE3.Identity(), prefix + name)
        model.appendBodyToJoint(arm, pin.Inertia(0.5, np.array([0.0, y_arm, 0.3]), 0.003 * np.eye(3)),
                                pin.SE3.Identity())


@pytest.fixture(scope="module")
def hopper():
    model = pin.Model()
    add_hopper(model)
    robot = bi.Robot("hopper", model, "fixed")
    foot = bi.Contact(robot, "foot", "point", friction=None)
    return robot, foot, bi.Reset(bi.FrameGuard(robot, "foot"), add=[foot])


@pytest.mark.parametrize("off", [0.0, 0.05])
def test_the_exact_jacobian_through_a_lift_off_against_central_differences(hopper, off):
    robot, foot, strike = hopper
    q0, v0 = np.array([0.0, 0.0, 0.05, -1.25 + off, 1.25]), np.array([0.0, 0.0, 0.0, 15.0, -15.0])
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [strike], 0, 0, None, 1, None, [foot], 100.0, options)
    P.rebase(0.0, q0, v0)
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    assert [e.kind for e in run.events] == [bi.EventKind.LIFT_OFF, bi.EventKind.IMPACT]
    lift = run.events[0]
    state = (lift.q, lift.v_minus, lift.time)
    jump = _vector_field(_Pinned(robot, []), *state) - _vector_field(_Pinned(robot, [foot]), *state)
    assert (np.abs(jump).max() < 1e-9) if off == 0.0 else (np.abs(jump).max() > 0.1)
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
