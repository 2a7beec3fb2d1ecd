"""classify: report fields, impact maps other than the default, and bad input."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import bundleimpact as bi


@pytest.fixture(scope="module")
def cart_bundle():
    robot = bi.load("pendulum_cart")
    return bi.Bundle(robot, bi.JointGroup(robot, ["x"]))


def test_report_is_json_ready(cart_bundle):
    rep = bi.classify(cart_bundle, bi.JointGuard(cart_bundle.robot, "theta", 0.3))
    data = json.loads(json.dumps(rep.as_dict()))
    assert data["group"] == ["x"] and data["connection"] == "preserved" and data["samples"] == 8
    assert "ElasticImpact" in data["impact"]


def test_plastic_impact_on_a_vertical_guard_still_preserves_the_connection(cart_bundle):
    """Noether needs only an impulse along dh with Xi^T dh = 0, whatever the restitution."""
    guard = bi.JointGuard(cart_bundle.robot, "theta", -0.4)
    rep = bi.classify(cart_bundle, guard, impact=bi.ElasticImpact(guard, restitution=0.0))
    assert rep.vertical and rep.connection == "preserved"


def test_foot_strike_on_talos_se2(talos):
    """A foot height is SE(2)-invariant: a frictionless strike (impulse along dh) keeps A, while a
    flat plastic contact also stops the foot sliding, a tangential impulse the theorem does not cover."""
    bundle = bi.Bundle(talos, bi.FreeFlyerGroup(talos, "se2"))
    guard = bi.FrameGuard(talos, "left_sole_link", [0, 0, 1], 0.0)
    frictionless = bi.classify(bundle, guard, impact=bi.ElasticImpact(guard, restitution=0.0), samples=4,
                               orbit_samples=4)
    assert frictionless.vertical and frictionless.connection == "preserved" and not frictionless.exterior
    sticking = bi.classify(bundle, guard, impact=bi.ContactImpact(talos, ["left_sole_link"], kind="flat"),
                           samples=4, orbit_samples=4)
    assert sticking.vertical and sticking.connection == "changed" and sticking.preserved_residual > 1e-3


def test_foot_strike_changes_the_se3_connection_in_zero_gravity():
    robot = bi.load("talos", gravity=0)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se3"))
    guard = bi.FrameGuard(robot, "left_sole_link", [0, 0, 1], 0.0)
    rep = bi.classify(bundle, guard, samples=4, orbit_samples=4)
    assert not rep.vertical and rep.exterior and rep.connection == "changed"
    assert math.isnan(rep.connection_factor)


def test_guard_on_another_robot_is_refused(cart_bundle):
    other = bi.load("pendulum_cart")
    with pytest.raises(bi.InvalidInputError, match="same robot"):
        bi.classify(cart_bundle, bi.JointGuard(other, "theta", 0.1))


@pytest.fixture(scope="module")
def solo_se2():
    robot = bi.load("solo12")
    return bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2")), bi.FrameGuard(robot, "FL_FOOT", [0, 0, 1], 0.0)


@pytest.mark.parametrize(("impact", "says"), [
    (lambda r: bi.ContactImpact(r, ["FR_FOOT"]), "strikes 'FR_FOOT', not 'FL_FOOT', the frame of guard"),
    (lambda r: bi.ContactImpact(r, ["FR_FOOT", "HL_FOOT"]), "strikes 'FR_FOOT', 'HL_FOOT', not 'FL_FOOT'"),
    (lambda r: bi.ContactImpact(bi.load("pendulum_cart"), ["cart"]), "built on pendulum_cart, the bundle on solo12"),
    (lambda r: bi.ContactImpact(bi.load("solo12"), ["FL_FOOT"]), "built on another solo12 (loaded again)"),
    (lambda r: bi.ElasticImpact(bi.FrameGuard(bi.load("anymal"), "LF_FOOT")), "built on anymal, the bundle on"),
], ids=["other-frame", "other-frames", "other-robot", "other-load", "elastic-other-robot"])
def test_an_impact_of_another_frame_or_robot_is_refused(solo_se2, impact, says):
    """A strike of FL_FOOT is an impact of FL_FOOT, on the bundle's robot: anything else was answered silently
    (another frame) or refused as a shape error of q (another robot's nv)."""
    bundle, guard = solo_se2
    with pytest.raises(bi.InvalidInputError, match=re.escape(says)) as info:
        bi.classify(bundle, guard, impact=impact(bundle.robot), samples=1, orbit_samples=1)
    assert "\n" not in str(info.value) and "shape" not in str(info.value)


def test_an_impact_of_several_frames_including_the_guards_is_classified(solo_se2):
    """Simultaneous strikes (a trot's diagonal pair) are an impact of the guard's frame too."""
    bundle, guard = solo_se2
    both = bi.classify(bundle, guard, impact=bi.ContactImpact(bundle.robot, ["FR_FOOT", "FL_FOOT"]), samples=2,
                       orbit_samples=1)
    assert both.impact.startswith("ContactImpact(['FR_FOOT', 'FL_FOOT']") and both.samples == 2


def test_unreachable_surface_is_reported(cart_bundle):
    # check=False: the zero gradient is a placeholder of a surface h >= 1 that is never reached (never read)
    guard = bi.FunctionGuard(cart_bundle.robot, lambda q: 1.0 + q[1] ** 2, lambda q: np.zeros(2), name="never",
                             check=False)
    with pytest.raises(bi.GuardError, match="never"):
        bi.classify(cart_bundle, guard)


@pytest.mark.parametrize(("option", "value", "says"), [
    ("samples", 0, "samples must be an integer >= 1"),
    ("samples", 2.5, "samples must be an integer"),
    ("orbit_samples", 0, "orbit_samples must be an integer >= 1"),
    ("seed", -1, "seed must be an integer >= 0"),
    ("tol", math.nan, "tol must be a finite number"),
    ("tol", 0.0, "tol must be > 0"),
    ("tol", 2.0, "tol must be < 1"),
    ("impact", "elastic", "impact must be an ImpactMap"),
])
def test_bad_options_are_refused(cart_bundle, option, value, says):
    guard = bi.JointGuard(cart_bundle.robot, "theta", 0.3)
    with pytest.raises(bi.InvalidInputError, match=says):
        bi.classify(cart_bundle, guard, **{option: value})


@pytest.mark.parametrize("offset", [-1000.0, 5000.0])
def test_a_far_stop_along_a_translation_orbit_is_exterior(offset):
    """Every orbit of the translations of a rail is the whole rail: it meets a stop at any distance."""
    ball = bi.load("bouncing_ball", gravity=0)
    bundle = bi.Bundle(ball, bi.JointGroup(ball, ["z"]))
    report = bi.classify(bundle, bi.FrameGuard(ball, "ball_bottom", [0.0, 0.0, 1.0], offset))
    assert report.exterior and report.exterior_fraction == 1.0
    cart = bi.load("pendulum_cart")
    wall = bi.FrameGuard(cart, "cart", normal=[1.0, 0.0, 0.0], offset=offset)
    assert bi.classify(bi.Bundle(cart, bi.JointGroup(cart, ["x"])), wall).exterior
