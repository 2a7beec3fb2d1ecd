"""A redundant contact set is refused with its cause named (`contacts.redundancy_hint`), on real robots.

Each cause has its own fix, so each gets its own line: a kind of more rows than the foot's joints move (a fixed-root
leg's 'flat' foot), a 'point' contact on a robot that moves in a plane, a leg at a singular configuration, several
contacts on one rigid body, a guard the held contacts hold.
"""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._flow import Flow


@pytest.fixture(scope="module")
def a1_fixed() -> bi.Robot:
    return bi.load("a1", root="fixed")


def _refusal(robot: bi.Robot, contacts: list, q: np.ndarray) -> str:
    with pytest.raises(InvalidInputError) as info:
        Flow(robot).set_contacts(contacts, q)
    return str(info.value)


def test_a_flat_foot_on_a_three_joint_leg_names_the_kinds_that_fit(a1_fixed):
    message = _refusal(a1_fixed, [bi.Contact(a1_fixed, "FR_foot", "flat")], np.array(a1_fixed.q0))
    assert "pin 6 rows of rank 3" in message
    assert "the joints that move 'FR_foot' have 3 degrees of freedom, fewer than the 6 rows a 'flat'" in message
    assert "'point' (3 rows) or 'planar' (2 rows)" in message
    assert "planar robot" not in message  # not the planar robot's hint: a1 moves in 3-D
    # the kind it names is accepted at the same q
    Flow(a1_fixed).set_contacts([bi.Contact(a1_fixed, "FR_foot", "point")], np.array(a1_fixed.q0))


def test_a_point_contact_on_a_planar_robot_names_planar():
    robot = bi.load("compass_gait")
    message = _refusal(robot, [bi.Contact(robot, "left_foot", "point")], np.array([0.0, 1.0, 0.2, -0.3]))
    assert "'left_foot' moves in the x-z plane alone: a 'point' contact there needs kind='planar'" in message


def test_a_straight_leg_is_named_a_singular_configuration():
    robot = bi.load("a1", root="fixed")  # its own: a set found of full rank once is not decomposed again
    q = np.array(robot.q0)
    q[robot.model.joints[robot.joint_id("FR_calf_joint")].idx_q] = 0.0  # the knee straight: thigh and calf
    message = _refusal(robot, [bi.Contact(robot, "FR_foot", "point")], q)  # in line, the foot's reach lost
    assert "'FR_foot' is at a singular configuration here (its 3 rows of rank 2" in message
    assert "degrees of freedom" not in message


def test_two_points_of_one_rigid_foot_name_one_flat_contact():
    robot = bi.load("talos")
    frames = ["left_sole_link", "leg_left_6_link"]  # two frames of the same link
    assert len({robot.model.frames[robot.frame_id(f)].parentJoint for f in frames}) == 1
    message = _refusal(robot, [bi.Contact(robot, f, "point") for f in frames], np.array(robot.q0))
    assert "pin 6 rows of rank 5" in message
    assert "several contacts pin the same motion (several points of one rigid foot need one 'flat' contact)" in message


def test_an_impact_on_a_guard_the_contacts_hold_is_refused_as_held(a1_fixed):
    robot = a1_fixed
    q_on = np.array(robot.q0)
    height = bi.FrameGuard(robot, "FR_foot", normal=[0, 0, 1], offset=0.0).value(q_on)
    surface = bi.FrameGuard(robot, "FR_foot", normal=[0, 0, 1], offset=height)  # FR_foot on it at q_on
    impact = bi.ElasticImpact(surface, restitution=0.0)
    with pytest.raises(InvalidInputError) as info:
        impact.apply(q_on, np.zeros(robot.model.nv), held=[bi.Contact(robot, "FR_foot", "point")])
    assert "the guard's gradient is a combination of the contacts' rows: a guard the contacts hold cannot be " \
           "struck" in str(info.value)
    bad_held = [bi.Contact(robot, "FR_foot", "flat")]  # the held rows themselves dependent: their own cause
    with pytest.raises(InvalidInputError, match="fewer than the 6 rows a 'flat' contact pins"):
        impact.apply(q_on, np.zeros(robot.model.nv), held=bad_held)
