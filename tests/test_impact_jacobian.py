"""The exact derivative of an impact on a moving surface with contacts held through it (`_impact_jacobian`).

The system: tests/test_orbit_held.py's rocker (a 4 kg body on (x, z, pitch) joints, its foot pinned by a held
planar contact at its centre of mass, carrying a 0.5 kg arm), whose arm's tip bounces (restitution 0.8) off a wall
oscillating along x, o(t) = 0.33 + 0.01 sin(5 t) [m]: each bounce is one impulse problem on the rows [dh; J_c] with
the wall's dh/dt (`SurfaceImpact` with ``held``), the body rocking on its foot between bounces. No closed form: the
impact map's derivative (its t column carries d2h/dt2) against central differences of `SurfaceImpact.apply`, and
the return map's exact DP against central differences of the simulated return map, which the exact Jacobian
refused before (a held impact on a moving guard).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_orbit_held import rocker_robot

import bundleimpact as bi
from bundleimpact._impact_jacobian import impact_derivative
from bundleimpact._orbit_jacobian import unsupported
from bundleimpact.hybrid.moving import SurfaceImpact
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

IMPACT_STEP = 1e-6
"""Central-difference step [s, m, rad, m/s, rad/s] of the impact map's check: it is algebraic (no events), so the
error is O(h^2) ~ 1e-12 plus rounding ~ 1e-16 / h ~ 1e-10."""

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the return map's check (measured 2e-8 against DP of largest
entry 14; 1e-4: 2e-6, 1e-6: 7e-8)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry."""

W = 5.0
"""The wall's angular frequency [rad/s]."""


@pytest.fixture(scope="module")
def rocker():
    robot = rocker_robot(tip=True)
    foot = bi.Contact(robot, "foot", "planar", friction=None)

    def motion(t):
        return (np.array([0.33 + 0.01 * math.sin(W * t), 0.0, 0.0]), np.array([0.01 * W * math.cos(W * t), 0.0, 0.0]),
                np.array([-0.01 * W * W * math.sin(W * t), 0.0, 0.0]))

    wall = bi.MovingPlane(robot, "tip", motion, normal=[-1.0, 0.0, 0.0], time_scale=2 * math.pi / W)
    return robot, foot, bi.Reset(wall, impact=wall.impact(0.8))


def test_the_held_surface_impact_derivative_against_central_differences(rocker):
    robot, foot, bounce = rocker
    t = 0.3
    q = bounce.guard.at(t).project(np.array([0.01, 0.02, 0.05, -0.3]))
    v = np.array([0.0, 0.0, -0.2, -2.0])  # the tip runs into the wall
    v_plus, D = impact_derivative(bounce, t, q, v, [foot])
    loose = SurfaceImpact(bounce.guard, restitution=0.8, surface_tol=1e-3)  # the steps leave the surface by h

    def impact(t, q, v):
        return loose.apply(q, v, held=[foot], t=t).v_plus

    assert np.abs(v_plus - impact(t, q, v)).max() < 1e-13
    h, eye = IMPACT_STEP, np.eye(4) * IMPACT_STEP
    dt = (impact(t + h, q, v) - impact(t - h, q, v)) / (2 * h)
    dq = np.column_stack([(impact(t, q + e, v) - impact(t, q - e, v)) / (2 * h) for e in eye])
    dv = np.column_stack([(impact(t, q, v + e) - impact(t, q, v - e)) / (2 * h) for e in eye])
    central = np.column_stack([dt, dq, dv])
    exact = D[5:]
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
    assert np.abs(dt).max() > 0.01 and np.abs(dq[:, 2:]).max() > 0.1  # the wall's motion and the pitch both matter
    assert np.abs(D[:5] - np.eye(9)[:5]).max() == 0.0  # t and q pass through


def test_the_exact_jacobian_through_held_bounces_on_a_moving_wall(rocker):
    robot, foot, bounce = rocker
    assert unsupported(robot, [bounce], [foot], None) is None  # "auto" takes the exact Jacobian
    options = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)
    P = _ReturnMap(robot, [bounce], 0, 0, 2 * math.pi / W, 1, None, [foot], 100.0, options)
    P.rebase(0.0, bounce.guard.at(0.0).project(np.array([0.0, 0.0, 0.05, -0.3])), np.array([0.0, 0.0, -0.2, 2.0]))
    x = np.zeros(P.basis.shape[0])
    _, time, run = P(x)
    assert [e.kind for e in run.events] == [bi.EventKind.IMPACT] and time > 1.0  # held: one bounce, no lift-off
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
    assert np.abs(exact[:, 0]).max() > 0.1  # the section's time column: the wall's phase matters
