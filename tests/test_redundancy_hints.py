"""A redundant contact set is refused with its cause named (`contacts.redundancy_hint`), on real robots.

Each cause has its own fix, so each gets its own line: a kind of more rows than the foot's joints move (a fixed-root
leg's 'flat' foot), a 'point' contact on a robot that moves in a plane, a leg at a singular configuration, several
contacts on one rigid body, a guard the held contacts hold.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._flow import Flow
from tests.corpus import erd_robots

ERD = erd_robots()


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
    assert "the robot moves in the x-z plane alone: a 'point' contact on 'left_foot' needs kind='planar'" in message


def test_a_straight_leg_is_named_a_singular_configuration():
    robot = bi.load("a1", root="fixed")  # its own: a set found of full rank once is not decomposed again
    q = np.array(robot.q0)
    q[robot.model.joints[robot.joint_id("FR_calf_joint")].idx_q] = 0.0  # the knee straight: thigh and calf
    message = _refusal(robot, [bi.Contact(robot, "FR_foot", "point")], q)  # in line, the foot's reach lost
    assert "'FR_foot' is at a singular configuration here (its 3 rows have rank 2 at this q and full rank " \
           "elsewhere" in message
    assert "degrees of freedom" not in message
    Flow(robot).set_contacts([bi.Contact(robot, "FR_foot", "point")], np.array(robot.q0))  # off it: accepted


def test_a_straight_finger_is_singular_not_planar_and_its_strike_is_accepted():
    """allegro's fingers are straight at q = 0 (a fingertip's rows of rank 1 there): held from there the contact
    is refused as a singular configuration (never as a planar robot's: the hand moves in 3-D), while a strike of it,
    made wherever the finger strikes, is not refused at the start."""
    robot = bi.load(str(ERD / "allegro_hand_description" / "urdf" / "allegro_right_hand.urdf"))
    tip = bi.Contact(robot, "link_3.0_tip", "point")
    message = _refusal(robot, [tip], np.array(robot.q0))
    assert "'link_3.0_tip' is at a singular configuration here" in message and "x-z plane" not in message
    guard = bi.FrameGuard(robot, "link_3.0_tip", normal=[0, 0, 1], offset=0.12)
    run = bi.simulate(robot, robot.q0, np.zeros(robot.model.nv), t_final=0.05, guards=[bi.Reset(guard, add=[tip])])
    assert run.status == "finished", run.message


def test_a_flat_strike_of_an_arm_straight_at_the_start_is_not_refused_there():
    """panda stands straight up at q = 0 (its hand's 6 rows of rank 5 there): a flat strike of the hand is made
    where the hand strikes, after the arm has fallen away from it, so the run starts and strikes."""
    robot = bi.load("panda")
    q0 = pin.neutral(robot.model)
    guard = bi.FrameGuard(robot, "panda_hand", normal=[0, 0, 1], offset=0.3)
    reset = bi.Reset(guard, add=[bi.Contact(robot, "panda_hand", "flat", friction=None)])  # sticks whatever the force
    run = bi.simulate(robot, q0, np.zeros(robot.model.nv), t_final=0.5, guards=[reset])
    assert run.impacts and run.impacts[0].contact_frames == ("panda_hand",), run.message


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


def test_four_flat_point_feet_at_once_are_named_over_constrained_not_unable_to_slide_by_friction():
    """solo12's point feet as four flat contacts struck at once pin 24 rows on 18 degrees of freedom: the stop names
    the flat contacts and the over-constrained set (a point foot takes kind='point'), not friction=None, which no
    contact has; the same drop with point contacts lands."""
    robot = bi.load("solo12")
    feet = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
    q = np.array(robot.q0)
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in feet]
    q[2] += 0.05 - min(g.value(q) for g in guards)

    def drop(kind: str) -> bi.SimulationResult:
        resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, kind)]) for g in guards]
        return bi.simulate(robot, q, np.zeros(robot.model.nv), t_final=0.15, guards=resets)

    run = drop("flat")
    assert run.status == "slipping"
    assert "are flat contacts, which do not slide" in run.message, run.message
    assert "together they pin 24 rows of rank 18: over-constrained" in run.message, run.message
    assert "friction=None" not in run.message, run.message
    landed = drop("point")
    assert landed.status == "finished" and len(landed.impacts) >= 1, landed.message


def test_contacts_held_at_a_singular_configuration_are_refused_every_time():
    """A refusal at a singular q records nothing: asked again at the same q (the same robot), it is refused again."""
    robot = bi.load("a1", root="fixed")
    q = np.array(robot.q0)
    q[robot.model.joints[robot.joint_id("FR_calf_joint")].idx_q] = 0.0
    for _ in range(2):
        assert "singular configuration" in _refusal(robot, [bi.Contact(robot, "FR_foot", "point")], q)


def test_an_impact_at_a_singular_configuration_is_named_singular_not_redundant_by_structure():
    """`ContactImpact` on a1's FR foot with the knee straight: its rows are dependent at this q only, and the
    refusal says so (it used to give the structure's hint for the Jacobian at q)."""
    robot = bi.load("a1", root="fixed")
    q = np.array(robot.q0)
    q[robot.model.joints[robot.joint_id("FR_calf_joint")].idx_q] = 0.0
    with pytest.raises(InvalidInputError, match="'FR_foot' is at a singular configuration here") as info:
        bi.ContactImpact(robot, ["FR_foot"]).apply(q, np.zeros(robot.model.nv))
    assert "every configuration tried" not in str(info.value)
