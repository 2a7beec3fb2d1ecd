"""A point mass for the simulation tests: a 2 kg ball on two prismatic joints x, z (the x-z plane), fixed base."""

from __future__ import annotations

BALL = """<robot name="ball"><link name="world"/><link name="slide"/>
<link name="ball"><inertial><mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
</inertial></link>
<joint name="x" type="prismatic"><parent link="world"/><child link="slide"/><axis xyz="1 0 0"/>
<limit lower="-100" upper="100" effort="1" velocity="1"/></joint>
<joint name="z" type="prismatic"><parent link="slide"/><child link="ball"/><axis xyz="0 0 1"/>
<limit lower="-100" upper="100" effort="1" velocity="1"/></joint></robot>"""
"""URDF of the ball: mass 2 kg, inertia 0.01 kg m^2 about each axis, joints "x" and "z"."""
