"""Contacts on a moving surface in the exact Jacobian (`bundleimpact._surface_drive`, issue 11).

The system: a 1 kg block on a vertical slider carrying a 0.5 kg pendulum (a metronome), resting on a
`VibratingTable` of dimensionless acceleration Gamma = 1.6 through a "normal" `MovingContact`: the table's
acceleration drives the pinned row (J a + Jdot v = o''(t)), the block leaves the table where its normal force
falls through zero, flies and lands plastically relative to the table (J v+ = o'(t)), which is the section. No
closed form: the constrained flow's derivatives (its t-derivative carries the table's jerk) against central
differences of `PinnedDynamics.acceleration`, and the return map's exact DP against central differences of the
simulated return map; without the jerk, or without the landing's dv+/dt = G o'', DP is off by O(100) (measured).
And a closed form: a ball resting on the table leaves it at the phase sin(w t) = 1 / Gamma whatever its landing, a
superstable orbit (both multipliers 0).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact._orbit_jacobian import unsupported
from bundleimpact._variational import PinnedDynamics
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

FLOW_STEP = 1e-6
"""Central-difference step [s, m, rad, m/s, rad/s] of the flow's check (algebraic: error O(h^2) + 1e-16 / h)."""

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the return map's check (measured 2e-8 against DP of largest
entry 61; 1e-4: 2.5e-6, 1e-6: 2.8e-7)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry."""

W, G, GAMMA = 2 * math.pi, 9.81, 1.6


@pytest.fixture(scope="module")
def metronome():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "lift")
    model.appendBodyToJoint(j, pin.Inertia(1.0, np.zeros(3), 0.01 * np.eye(3)), pin.SE3.Identity())
    model.addFrame(pin.Frame("bottom", j, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.05])), pin.FrameType.OP_FRAME))
    p = model.addJoint(j, pin.JointModelRY(), pin.SE3.Identity(), "swing")
    model.appendBodyToJoint(p, pin.Inertia(0.5, np.array([0.0, 0.0, 0.3]), 0.002 * np.eye(3)), pin.SE3.Identity())
    robot = bi.Robot("metronome", model, "fixed")
    table = bi.VibratingTable(robot, "bottom", amplitude=GAMMA * G / W**2, frequency=W)
    rest = bi.MovingContact(table, "normal")
    return robot, table, rest, bi.Reset(table, add=[rest])


def test_the_driven_flow_and_its_derivatives_against_central_differences(metronome):
    robot, table, rest, _ = metronome
    flow = PinnedDynamics(robot, [rest])
    t, q, v = 0.6, np.array([0.1, 0.4]), np.array([table.motion(0.6)[1][2], 1.0])
    a, da_dq, da_dv, da_dt = flow.derivatives(q, v, t)
    assert abs(a[0] - table.acceleration(t)[2]) < 1e-9  # the block rides the table: z'' = o''(t)
    h, eye = FLOW_STEP, np.eye(2) * FLOW_STEP
    dq = np.column_stack([(flow.acceleration(q + e, v, t) - flow.acceleration(q - e, v, t)) / (2 * h) for e in eye])
    dv = np.column_stack([(flow.acceleration(q, v + e, t) - flow.acceleration(q, v - e, t)) / (2 * h) for e in eye])
    dt = (flow.acceleration(q, v, t + h) - flow.acceleration(q, v, t - h)) / (2 * h)
    exact, central = np.column_stack([da_dq, da_dv, da_dt]), np.column_stack([dq, dv, dt])
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
    assert np.abs(dt).max() > 1.0  # the table's jerk drives the block and the pendulum
    lam, lq, lv, lt = flow.forces(q, v, t)
    force = [flow.forces(q, v, t + s)[0][2] for s in (h, -h)]
    assert abs(lt[2] - (force[0] - force[1]) / (2 * h)) < FD_AGREE * abs(lt[2])


def test_the_exact_jacobian_through_rest_lift_off_and_landing_on_the_table(metronome):
    robot, table, rest, land = metronome
    assert unsupported(robot, [land], [rest], None) is None  # "auto" takes the exact Jacobian
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [land], 0, 0, 1.0, 1, None, [rest], 10.0, options)
    t0 = 0.6
    P.rebase(t0, table.at(t0).project(np.array([0.3, 0.4])), np.array([table.motion(t0)[1][2], 1.0]))
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    assert [e.kind for e in run.events] == [bi.EventKind.LIFT_OFF, bi.EventKind.IMPACT]
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
    assert np.abs(exact).max() > 10.0


def test_a_contact_on_a_surface_without_a_known_jerk_is_refused_by_name(metronome):
    robot, table, _, _ = metronome
    belt = bi.MovingPlane(robot, "bottom", lambda t: ([0.0, 0.0, 0.1 * t], [0.0, 0.0, 0.1], [0.0, 0.0, 0.0]))
    ride = bi.MovingContact(belt, "normal")
    why = unsupported(robot, [bi.Reset(belt, add=[ride])], [ride], None)
    assert why is not None and "VibratingTable" in why and "\n" not in why


def test_a_ball_resting_on_the_table_is_a_superstable_orbit():
    """The closed form: a ball resting on the table leaves it where the table's acceleration reaches -g,
    sin(w t1) = 1 / Gamma, whatever its landing, so its return map is constant and both multipliers are exactly 0;
    it flies ballistically from the table's (z, z') at t1 and lands at rest on the table (v+ = the table's
    velocity). find_periodic_orbit with the exact Jacobian (rest, lift-off, flight, relative landing)."""
    ball = bi.load("bouncing_ball")
    A = GAMMA * G / W**2
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=A, frequency=W)
    rest = bi.MovingContact(table, "normal")
    guess = (0.6, table.at(0.6).project(np.array([0.3])), [table.motion(0.6)[1][2]])
    o = bi.find_periodic_orbit(ball, [bi.Reset(table, add=[rest])], 0, guess, period=1.0, contacts=[rest],
                               jacobian="exact")
    assert o.method == "exact" and np.abs(o.multipliers).max() < 1e-9
    t1 = math.asin(1 / GAMMA) / W
    flight = (o.t - t1) % 1.0
    z1, v1 = A * math.sin(W * t1), A * W * math.cos(W * t1)
    assert abs(z1 + v1 * flight - G * flight**2 / 2 - table.height(o.t)) < 1e-9  # ballistic from lift-off to landing
    assert abs(o.v[0] - table.motion(o.t)[1][2]) < 1e-9  # at rest on the table after the landing
    assert abs(table.at(o.t).value(o.q)) < 1e-9
