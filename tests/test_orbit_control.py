"""The exact Jacobian of a controlled return map (issue 11, item 4, gap 2d).

The system: a two-link arm (revolute shoulder and elbow about y) whose shoulder bounces on a stop (restitution 0.7)
under a control: a `JointPD` towards a posture beyond the stop with its gravity feed-forward (derivatives analytic:
pin.dDifference and pin.computeGeneralizedGravityDerivatives), or a user's time-forced law with a ``jacobian``
attribute (dtau/dq, dtau/dv, dtau/dt), whose dtau/dt enters through the section's time coordinate. No closed form:
DP against central differences of the simulated return map (step stated); a control without a derivative makes
"auto" take central differences and "exact" refuse, naming why.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact._orbit_jacobian import unsupported
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.orbits import _ReturnMap

RETURN_STEP = 1e-5
"""Central-difference step (section coordinates) of the check (measured 3e-10 against DP of largest entry 4.4;
1e-4: 7e-9, 1e-6: 5e-9)."""

FD_AGREE = 1e-6
"""Agreement with central differences relative to the largest entry of DP."""

OPTIONS = SimulationOptions(rtol=1e-12, atol=1e-12, event_tol=1e-14)


@pytest.fixture(scope="module")
def arm():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "shoulder")
    model.appendBodyToJoint(j1, pin.Inertia(1.0, np.array([0, 0, -0.25]), 0.01 * np.eye(3)), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, -0.5])), "elbow")
    model.appendBodyToJoint(j2, pin.Inertia(0.7, np.array([0, 0, -0.2]), 0.008 * np.eye(3)), pin.SE3.Identity())
    robot = bi.Robot("arm", model, "fixed")
    guard = bi.JointGuard(robot, "shoulder", -0.2, limit="lower")
    return robot, bi.Reset(guard, impact=ElasticImpact(guard, restitution=0.7))


class Forced:
    """tau = (A sin(w t) - k q_shoulder - c v_shoulder, -k q_elbow): a user's control with its derivative."""

    def __init__(self, amplitude=1.5, w=2 * math.pi, k=6.0, c=0.4):
        self.A, self.w, self.k, self.c = amplitude, w, k, c

    def __call__(self, t, q, v):
        return np.array([self.A * math.sin(self.w * t) - self.k * (q[0] + 0.5) - self.c * v[0], -self.k * q[1]])

    def jacobian(self, t, q, v):
        return (-self.k * np.eye(2), np.diag([-self.c, 0.0]),
                np.array([self.A * self.w * math.cos(self.w * t), 0.0]))


def _check(robot, stop, control, period):
    P = _ReturnMap(robot, [stop], 0, 0, period, 1, None, [], 100.0, OPTIONS, None, control)
    P.rebase(0.1, np.array([-0.2, 0.1]), np.array([2.0, -1.0]))
    x = np.zeros(P.basis.shape[0])
    _, _, run = P(x)
    assert [e.kind for e in run.events] == [bi.EventKind.IMPACT]
    exact = P.exact_jacobian()
    central = P.jacobian(x, RETURN_STEP)
    assert np.abs(exact - central).max() < FD_AGREE * np.abs(exact).max()
    return exact


def test_a_joint_pd_with_gravity_feed_forward_is_differentiated_exactly(arm):
    robot, stop = arm
    pd = bi.JointPD(robot, [-0.5, 0.3], kp=[8.0, 5.0], kd=[0.5, 0.3], torque_limit=math.inf, gravity=True)
    assert unsupported(robot, [stop], [], None, control=pd) is None
    _check(robot, stop, pd, None)


def test_a_user_control_with_a_jacobian_attribute_and_its_time_derivative(arm):
    robot, stop = arm
    forced = Forced()
    exact = _check(robot, stop, forced, 1.0)  # a timed section: the t column carries dtau/dt
    assert np.abs(exact[:, 0]).max() > 0.1


def test_a_control_without_a_derivative_falls_back_or_is_refused(arm):
    robot, stop = arm
    forced = Forced()

    def plain(t, q, v):
        return forced(t, q, v)

    assert "jacobian" in unsupported(robot, [stop], [], None, control=plain)
    with pytest.raises(bi.InvalidInputError, match="the control has no derivative") as err:
        bi.find_periodic_orbit(robot, [stop], 0, (0.1, [-0.2, 0.1], [2.0, -1.0]), period=1.0, control=plain,
                               jacobian="exact")
    assert "\n" not in str(err.value)
