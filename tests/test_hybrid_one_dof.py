"""The hybrid layer on a 1-DoF robot (the bouncing ball: one prismatic z joint), where pinocchio hands a
6 x 1 Jacobian back as a (6,) array: guards, contacts and simulate keep their shapes or refuse in one line."""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi


@pytest.fixture(scope="module")
def ball():
    return bi.load("bouncing_ball")


def test_a_com_guard_gradient_has_the_robots_velocity_shape(ball):
    guard = bi.ComGuard(ball, [0, 0, 1], 0.3)
    q = np.array(ball.q0)
    grad = guard.gradient(q)
    assert grad.shape == (ball.model.nv,)
    eps = 1e-6  # central difference of h along the z joint
    fd = (guard.value(q + eps) - guard.value(q - eps)) / (2 * eps)
    assert grad[0] == pytest.approx(fd, abs=1e-9)


def test_a_com_guard_on_a_one_dof_robot_simulates_and_classifies(ball):
    floor = bi.ComGuard(ball, [0, 0, 1], -0.3)
    run = bi.simulate(ball, [0.0], [0.0], t_final=0.5, guards=[bi.Reset(floor, restitution=0.5)])
    assert run.status == "finished" and run.impacts
    assert min(floor.value(q) for q in run.q) > -1e-9
    with pytest.warns(bi.NotASymmetryWarning, match="gravity"):  # z shifts are no symmetry under gravity
        report = bi.classify(bi.Bundle(ball, bi.JointGroup(ball, ["z"])), floor)
    assert report.vertical is not None


def test_a_point_contact_on_a_one_dof_slider_is_refused_in_one_line(ball):
    bottom = bi.FrameGuard(ball, "ball_bottom", [0, 0, 1], -0.3)
    with pytest.raises(bi.InvalidInputError, match="pin 3 rows of rank 1"):
        bi.simulate(ball, [0.0], [0.0], t_final=1.0,
                    guards=[bi.Reset(bottom, add=[bi.Contact(ball, "ball_bottom")])])
