"""Reset: which contacts an impact holds, which it makes, decided once by the impact map."""

from __future__ import annotations

import pinocchio as pin
import pytest

import bundleimpact as bi

TWO = """<robot name="two"><link name="world"/><link name="a"/><link name="b">
<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<link name="c"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
</inertial></link>
<joint name="x" type="prismatic"><parent link="world"/><child link="a"/><axis xyz="1 0 0"/>
<limit lower="-9" upper="9" effort="1" velocity="1"/></joint>
<joint name="z" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="-9" upper="9" effort="1" velocity="1"/></joint>
<joint name="zc" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
<limit lower="-9" upper="9" effort="1" velocity="1"/></joint></robot>"""


@pytest.fixture(scope="module")
def two():
    robot = bi.Robot("two", pin.buildModelFromXML(TWO), "fixed")
    return robot, bi.Contact(robot, "b", "planar"), bi.Contact(robot, "c", "planar")


def test_the_default_strike_holds_the_kept_contacts_and_pins_the_new(two):
    robot, b, c = two
    reset = bi.Reset(bi.FrameGuard(robot, "c", [0, 0, 1], 0.0), add=[c])
    impact = reset.impact_map([b])
    assert isinstance(impact, bi.ContactImpact) and impact.frames == ["b", "c"]
    assert reset.held([b]) == [b]
    assert [k.frame for k in reset.contacts_after([b], impact)] == ["b", "c"]
    released = bi.Reset(bi.FrameGuard(robot, "c", [0, 0, 1], 0.0), add=[c], remove=["b"])
    assert released.held([b]) == [] and released.impact_map([b]).frames == ["c"]
    assert [k.frame for k in released.contacts_after([b], released.impact_map([b]))] == ["c"]


def test_a_rebounding_map_pins_nothing_and_an_elastic_guard_keeps_the_contacts(two):
    robot, b, c = two
    guard = bi.FrameGuard(robot, "c", [0, 0, 1], 0.0)
    bounce = bi.Reset(guard, bi.ContactImpact(robot, [c], restitution=0.3), add=[c])
    assert bounce.impact.pinned_frames == ()
    assert [k.frame for k in bounce.contacts_after([b], bounce.impact)] == ["b"]
    elastic = bi.Reset(guard)
    assert elastic.impact.pinned_frames == () and elastic.contacts_after([b], elastic.impact) == [b]
    assert bi.Reset(guard, restitution=0.0, add=[c]).impact_map([]).pinned_frames == ("c",)


def test_reset_fields_are_validated(two):
    robot, b, c = two
    guard = bi.FrameGuard(robot, "c", [0, 0, 1], 0.0)
    other = bi.Robot("two", pin.buildModelFromXML(TWO), "fixed")
    for bad in ({"impact": "plastic"}, {"add": ["c"]}, {"add": [bi.Contact(other, "c", "planar")]},
                {"remove": [3]}, {"restitution": 1.5}, {"when": True}, {"terminal": "yes"}):
        with pytest.raises(bi.InvalidInputError):
            bi.Reset(guard, **bad)


def test_modes_decide_once_per_contact_set_and_a_reset_outside_them_never_fires(two):
    """``modes`` (a predicate on the active frames) is asked once per contact set (`Reset.live`); a reset not live
    in the run's contact set neither fires nor has its ``when`` asked, one that is live fires as without it."""
    robot, b, c = two
    asked, whens = [], []

    def modes(frames):
        asked.append(frames)
        return "b" not in frames

    def when(q, frames):
        whens.append(frames)
        return True

    reset = bi.Reset(bi.FrameGuard(robot, "c", [0, 0, 1], 0.0), add=[c], modes=modes, when=when)
    assert not reset.live(("b",)) and not reset.live(("b",)) and asked == [("b",)]
    assert reset.live(()) and asked == [("b",), ()]
    assert reset.live(("c",)) is False  # made already: ``modes`` not asked
    q = pin.neutral(robot.model)
    q[1], q[2] = 0.1, 0.1  # b and c up (c above b by 0.1 m), both falling
    held = bi.simulate(robot, q, [0.0, -1.0, 0.0], t_final=0.5, guards=[reset], contacts=[b])
    assert not held.impacts and whens == []  # b held: not live, never watched
    free = bi.simulate(robot, q, [0.0, -1.0, 0.0], t_final=0.5, guards=[reset])
    assert free.impacts and "c" in free.impacts[0].contact_frames and whens
    with pytest.raises(bi.InvalidInputError, match="modes must be a callable"):
        bi.Reset(bi.FrameGuard(robot, "c", [0, 0, 1], 0.0), add=[c], modes=3)
