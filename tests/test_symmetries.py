"""find_symmetries: the symmetry algebra of L among root twists and joint shifts."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close
from trees import random_tree

import bundleimpact as bi


def test_talos_with_gravity_is_se2(talos):
    alg = bi.find_symmetries(talos)
    assert alg.names == ("x", "y", "yaw")
    assert {k: c for k, (c, _) in alg.broken.items() if k in ("z", "roll", "pitch")} == {
        "z": "gravity", "roll": "gravity", "pitch": "gravity"}
    joints = [n for n in alg.candidates if n.endswith("_joint")]
    assert joints and all(alg.broken[n][0] == "mass distribution" for n in joints)
    assert all(res > 1e-4 for _, res in alg.broken.values())
    bundle = bi.Bundle(talos, alg.group)  # no warning: it is a symmetry
    assert bundle.potential_residual < 1e-10 and bundle.kinetic_residual < 1e-10


def test_talos_without_gravity_is_se3():
    alg = bi.find_symmetries(bi.load("talos", gravity=0))
    assert alg.names == ("x", "y", "z", "roll", "pitch", "yaw")
    assert_close(alg.basis[:6], np.eye(6), atol=1e-12)


@pytest.mark.parametrize("name, first", [("ur5", "shoulder_pan_joint"), ("panda", "panda_joint1"),
                                          ("kinova", "j2s6s200_joint_1"), ("z1", "joint1")])
def test_fixed_arm_first_vertical_joint_is_cyclic(name, first):
    alg = bi.find_symmetries(bi.load(name))
    assert alg.names == (first,)
    assert alg.group is not None and alg.group.joint_basis[0, 0] == 1.0


def test_pendulum_cart(cart):
    alg = bi.find_symmetries(cart)
    assert alg.names == ("x",)
    assert alg.broken["theta"][0] == "mass distribution"


@pytest.mark.parametrize("name", ["anymal", "solo12", "go2", "bolt"])
def test_legged_robots_are_se2(name):
    assert bi.find_symmetries(bi.load(name)).names == ("x", "y", "yaw")


def test_massless_joints_are_left_out():
    romeo = bi.load("romeo", validate=False)  # validation would lock the massless fingers
    alg = bi.find_symmetries(romeo)
    assert alg.names == ("x", "y", "yaw")
    assert "LHand" in alg.massless
    M = romeo.mass_matrix(np.array(romeo.q0))
    for name in alg.massless:
        iv = romeo.model.joints[romeo.joint_id(name)].idx_v
        assert M[iv, iv] == 0.0


def test_planar_root_with_a_rotor():
    """Planar root (x, y, yaw) plus a continuous rotor on the base's vertical axis: all four survive."""
    urdf = """<robot name="rotor"><link name="base"><inertial><mass value="2"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
      <link name="rotor"><inertial><mass value="1"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.07" iyz="0" izz="0.08"/></inertial></link>
      <link name="arm"><inertial><origin xyz="0.3 0 0"/><mass value="0.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial></link>
      <joint name="spin" type="continuous"><parent link="base"/><child link="rotor"/><axis xyz="0 0 1"/></joint>
      <joint name="elbow" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0.2 0 0"/>
      <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    robot = bi.Robot("rotor", pin.buildModelFromXML(urdf, pin.JointModelPlanar()), "planar")
    alg = bi.find_symmetries(robot)
    assert alg.names == ("x", "y", "yaw", "spin")
    assert alg.broken["elbow"][0] == "mass distribution"
    assert bi.Bundle(robot, alg.group).dim == 4


def test_a_symmetry_that_is_only_a_combination():
    """Two prismatic joints on tilted axes: gravity breaks each shift but not p1 + 2 p2.

    p1 moves cart and bob along (1, 0, 1)/sqrt 2, p2 the bob along (1, 0, -1)/sqrt 2;
    V = g ((m_c + m_b) p1 - m_b p2)/sqrt 2 with m_c = m_b = 1 is kept by (p1, p2) = (1, 2) t.
    """
    urdf = """<robot name="tilted"><link name="world"/>
      <link name="cart"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
      </inertial></link>
      <link name="bob"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
      </inertial></link>
      <joint name="p1" type="prismatic"><parent link="world"/><child link="cart"/><axis xyz="1 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="p2" type="prismatic"><parent link="cart"/><child link="bob"/><axis xyz="1 0 -1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    robot = bi.Robot("tilted", pin.buildModelFromXML(urdf), "fixed")
    alg = bi.find_symmetries(robot)
    assert alg.dim == 1
    assert_close(alg.basis[:, 0], [1.0, 2.0], atol=1e-9)
    assert alg.names == ("p1 + 2 p2",)
    assert alg.broken == {"p1": ("gravity", pytest.approx(alg.broken["p1"][1])),
                          "p2": ("gravity", pytest.approx(alg.broken["p2"][1]))}
    bundle = bi.Bundle(robot, alg.group)
    assert bundle.potential_residual < 1e-12


def test_random_trees_zero_gravity_contain_se3():
    for seed in range(3):
        tree = random_tree(np.random.default_rng(seed), n_links=5)
        tree.model.gravity.linear = np.zeros(3)
        alg = bi.find_symmetries(tree)
        assert alg.names[:6] == ("x", "y", "z", "roll", "pitch", "yaw")
        tree.model.gravity.linear = np.array([0.0, 0.0, -9.81])
        assert bi.find_symmetries(tree).names[:3] == ("x", "y", "yaw")
