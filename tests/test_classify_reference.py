"""The exterior test samples G-orbits; the robot's own reference pose is always among them, so a verdict never
misses the orbit of the configuration a user starts from (it used to depend on the seed)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import bundleimpact as bi


def test_a_wall_the_reference_orbit_never_reaches_is_not_exterior_whatever_the_seed():
    """solo12 under yaw about the world z axis, a wall x = 0.3 for FL_FOOT: at robot.q0 (base at the origin) the foot
    is 0.258 m from the axis, so its yaw orbit never reaches the wall and pi(S) is not Q/G. Every seed says so now
    (with two shape samples, 3 of 8 seeds used to say exterior)."""
    solo = bi.load("solo12")
    data = solo.model.createData()
    pin.framesForwardKinematics(solo.model, data, solo.q0)
    foot = data.oMf[solo.frame_id("FL_FOOT")].translation
    assert np.hypot(foot[0], foot[1]) < 0.3  # the reference orbit's circle stays inside the wall
    bundle = bi.Bundle(solo, bi.FreeFlyerGroup(solo, "yaw"))
    wall = bi.FrameGuard(solo, "FL_FOOT", normal=[1, 0, 0], offset=0.3)
    reports = [bi.classify(bundle, wall, seed=s, samples=2) for s in range(8)]
    assert not any(r.exterior for r in reports)
    assert all(r.exterior_fraction < 1.0 for r in reports)
