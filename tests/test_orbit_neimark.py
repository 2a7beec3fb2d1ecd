r"""A Neimark-Sacker point on a real hybrid system, located by `bi.continue_periodic_orbit` against a closed form.

The system: a pendulum (one hinge, inertia I about it) on a stop at -0.2 rad, restitution e, under the torque
tau = A sin(2 pi t) - F0 - c v (a forcing of period T = 1 s, a constant push onto the stop, and a negative damping
c < 0 that feeds energy in); its stable orbit bounces twice per period (returns=2).

Closed form of det DP: on the section {q = stop} (coordinates (t, v+)) the flow between impacts maps the area
v dt dv to itself times exp(int div F dt) (Liouville for the extended flow F = (1, v, a), div F = da/dv = -c / I),
so a flight from v+ to v- scales dt dv by exp(-c tau / I) v+ / v-; the impact v+ = -e v- scales dv by -e. Over
the two bounces of one period the velocity ratios cancel and det DP = e^4 exp(-c T / I), for every orbit of the
family. The multipliers here are a complex pair, |mu|^2 = det DP, so they leave the unit circle at
e* = exp(c T / (4 I)): a Neimark-Sacker point (a torus is born; the pair is at -0.14 +- 0.99i, no strong resonance).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.hybrid.impacts import ElasticImpact

C, A, F0 = -0.05, 2.0, 1.0


class Forced:
    """tau = A sin(2 pi t) - F0 - c v, with its derivative (the protocol of `bundleimpact._control_jacobian`)."""

    def __call__(self, t, q, v):
        return np.array([A * math.sin(2 * math.pi * t) - F0 - C * v[0]])

    def jacobian(self, t, q, v):
        return np.zeros((1, 1)), np.array([[-C]]), np.array([2 * math.pi * A * math.cos(2 * math.pi * t)])


@pytest.fixture(scope="module")
def pendulum():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hinge")
    model.appendBodyToJoint(j, pin.Inertia(1.0, np.array([0, 0, -0.25]), 0.01 * np.eye(3)), pin.SE3.Identity())
    robot = bi.Robot("pendulum", model, "fixed")
    guard = bi.JointGuard(robot, "hinge", -0.2, limit="lower")
    return robot, guard, float(robot.mass_matrix(np.zeros(1))[0, 0])


def test_the_forced_pendulum_on_a_stop_loses_stability_in_a_neimark_sacker_point(pendulum):
    robot, guard, inertia = pendulum

    def system(e):
        return [bi.Reset(guard, impact=ElasticImpact(guard, restitution=e))]

    control = Forced()
    run = bi.simulate(robot, np.array([-0.2]), np.array([1.0]), t_final=60.0, guards=system(0.8), control=control,
                      max_impacts=400)  # settles on the two-bounce orbit
    last = run.impacts[-1]
    family = bi.continue_periodic_orbit(robot, system, (last.time, last.q, last.v_plus), start=0.8, stop=0.9,
                                        period=1.0, returns=2, control=control, steps=4)
    assert family.message.startswith("reached stop")
    for e, o in zip(family.parameters, family.orbits, strict=True):
        assert o.method == "exact" and abs(o.multipliers[0].imag) > 0.3  # a complex pair all along
        assert np.prod(o.multipliers).real == pytest.approx(e**4 * math.exp(-C / inertia), abs=1e-9)
    closed = math.exp(C / (4 * inertia))
    assert [b.kind for b in family.bifurcations] == ["neimark-sacker"]
    ns = family.bifurcations[0]
    assert abs(ns.parameter - closed) < 1e-9
    assert np.abs(ns.multipliers) == pytest.approx([1.0, 1.0], abs=1e-9)
    assert family.stable.tolist() == [e < closed for e in family.parameters]
