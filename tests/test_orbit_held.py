"""The exact Jacobian of a return through impacts with contacts held through them (issue 11, item 4, gap 2a).

The system: a 4 kg body on (x, z, pitch) joints, its foot pinned by a held planar contact at its centre of mass,
carrying a 0.5 kg arm that swings under gravity against a joint stop (restitution 0.8): each bounce is one
impulse problem on the rows [dh; J_c] (`ElasticImpact` with ``held``), and the body rocks on its foot between them.
No closed form: the impact map's derivative is checked against central differences of the impact map itself, and
the return map's exact DP against central differences of the simulated return map.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact._orbit_jacobian import held_impact_derivative
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

IMPACT_STEP = 1e-6
"""Central-difference step [m, rad, m/s, rad/s] of the impact map's check: it is algebraic (no events), so the
error is O(h^2) ~ 1e-12 plus rounding ~ 1e-16 / h ~ 1e-10."""

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the return map's check (as in tests/test_orbits_exact.py)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry (measured: 1e-10 for the return map)."""


def rocker_robot(tip: bool = False) -> bi.Robot:
    """The rocker (see the module); with ``tip``, a frame "tip" 0.4 m down the arm."""
    model = pin.Model()
    j = 0
    for name, jm in (("x", pin.JointModelPX()), ("z", pin.JointModelPZ()), ("pitch", pin.JointModelRY())):
        j = model.addJoint(j, jm, pin.SE3.Identity(), name)
        body = (4.0, np.diag([0.05, 0.08, 0.05])) if name == "pitch" else (0.0, np.zeros((3, 3)))
        model.appendBodyToJoint(j, pin.Inertia(body[0], np.zeros(3), body[1]), pin.SE3.Identity())
    model.addFrame(pin.Frame("foot", j, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    arm = model.addJoint(j, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.1])), "arm")
    model.appendBodyToJoint(arm, pin.Inertia(0.5, np.array([0.0, 0.0, -0.3]), 0.004 * np.eye(3)), pin.SE3.Identity())
    if tip:
        model.addFrame(pin.Frame("tip", arm, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.4])), pin.FrameType.OP_FRAME))
    return bi.Robot("rocker", model, "fixed")


@pytest.fixture(scope="module")
def rocker():
    robot = rocker_robot()
    foot = bi.Contact(robot, "foot", "planar", friction=None)
    guard = bi.JointGuard(robot, "arm", -0.3, limit="lower")
    return robot, foot, bi.Reset(guard, impact=ElasticImpact(guard, restitution=0.8))


def test_the_held_impact_derivative_against_central_differences_of_the_impact_map(rocker):
    robot, foot, stop = rocker
    q, v = np.array([0.01, 0.02, 0.05, -0.3]), np.array([0.0, 0.0, -0.2, -2.0])
    v_plus, D = held_impact_derivative(stop, q, v, [foot])
    loose = ElasticImpact(stop.guard, restitution=0.8, surface_tol=1e-3)  # the q-steps leave the surface by h

    def impact(q, v):
        return loose.apply(q, v, held=[foot]).v_plus

    assert np.abs(v_plus - impact(q, v)).max() < 1e-14
    eye = np.eye(4) * IMPACT_STEP
    dq = np.column_stack([(impact(q + h, v) - impact(q - h, v)) / (2 * IMPACT_STEP) for h in eye])
    dv = np.column_stack([(impact(q, v + h) - impact(q, v - h)) / (2 * IMPACT_STEP) for h in eye])
    exact = D[5:, 1:]
    assert np.abs(exact - np.hstack([dq, dv])).max() < FD_AGREE * np.abs(exact).max()
    assert np.abs(dq[:, :2]).max() < 1e-9  # translating the pinned body changes nothing
    assert np.abs(dq[:, 2:]).max() > 0.1  # ... but its pitch does: the test can fail


def test_the_exact_jacobian_through_held_impacts_against_central_differences(rocker):
    robot, foot, stop = rocker
    q0, v0 = np.array([0.0, 0.0, 0.05, -0.3]), np.array([0.0, 0.0, -0.2, 2.0])
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [stop], 0, 0, None, 1, None, [foot], 100.0, options)
    P.rebase(0.0, stop.guard.at(0.0).project(q0), v0)
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    assert [e.kind for e in run.events] == [bi.EventKind.IMPACT]  # held: no lift-off, one bounce
    assert np.abs(run.q[:, 2]).max() > 0.01  # the body rocks on its foot
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
