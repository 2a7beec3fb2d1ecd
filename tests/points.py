"""Small bodies for the simulation tests: a 2 kg ball on two prismatic joints x, z (the x-z plane, fixed base), and
a 2 kg block with a foot frame at its centre (for a free-flyer root)."""

from __future__ import annotations

from pathlib import Path

import bundleimpact as bi

BALL = """<robot name="ball"><link name="world"/><link name="slide"/>
<link name="ball"><inertial><mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
</inertial></link>
<joint name="x" type="prismatic"><parent link="world"/><child link="slide"/><axis xyz="1 0 0"/>
<limit lower="-100" upper="100" effort="1" velocity="1"/></joint>
<joint name="z" type="prismatic"><parent link="slide"/><child link="ball"/><axis xyz="0 0 1"/>
<limit lower="-100" upper="100" effort="1" velocity="1"/></joint></robot>"""
"""URDF of the ball: mass 2 kg, inertia 0.01 kg m^2 about each axis, joints "x" and "z"."""

BLOCK_MASS = 2.0
"""Mass [kg] of the block."""

BLOCK = f"""<?xml version="1.0"?>
<robot name="block">
  <link name="block"><inertial><origin xyz="0 0 0"/><mass value="{BLOCK_MASS}"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="foot"/>
  <joint name="foot_joint" type="fixed"><parent link="block"/><child link="foot"/><origin xyz="0 0 0"/></joint>
</robot>
"""
"""URDF of the block: inertia diag(0.01, 0.02, 0.03) kg m^2, a frame "foot" at its centre of mass."""


def load_block(directory: Path) -> bi.Robot:
    """The block with a free-flyer root, loaded from its URDF written into ``directory``."""
    path = directory / "block.urdf"
    path.write_text(BLOCK)
    return bi.load(str(path), root="free-flyer")
