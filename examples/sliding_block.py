"""A block tossed onto the ground slides and stops: Coulomb sliding as a contact mode, against closed forms.

A free rigid block (its contact point at its centre of mass, so it moves as a point mass) is launched
at speed v0 from a few millimetres up. The strike is Moreau's plastic impact with Coulomb friction: the
normal velocity v_n stops and the tangential one drops to v0 - mu v_n. The block then slides ("slip")
decelerating at mu g, and sticks ("stick") at t = v0 / (mu g) (the fall's time and the strike's loss of
mu v_n cancel), after v0 t_s + (v0 - mu v_n)^2 / (2 mu g). Each event is printed beside its closed form.

    python examples/sliding_block.py out/ --mu 0.4 --speed 2.0
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

import bundleimpact as bi

URDF = """<?xml version="1.0"?>
<robot name="block">
  <link name="block"><inertial><origin xyz="0 0 0"/><mass value="2.0"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="foot"/>
  <joint name="foot_joint" type="fixed"><parent link="block"/><child link="foot"/></joint>
</robot>
"""


def toss(folder: Path, mu: float, speed: float, height: float) -> bi.SimulationResult:
    """The block from ``height`` [m] at ``speed`` [m/s] along x onto the ground (Coulomb coefficient mu)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "block.urdf"
    path.write_text(URDF)
    block = bi.load(str(path), root="free-flyer")
    guard = bi.FrameGuard(block, "foot", normal=[0, 0, 1], offset=0.0)
    q = pin.neutral(block.model)
    q[2] = height
    v = np.zeros(6)
    v[0] = speed
    reset = bi.Reset(guard, add=[bi.Contact(block, "foot", friction=mu)])
    return bi.simulate(block, q, v, t_final=1.5 * speed / (mu * 9.81), guards=[reset], rtol=1e-11, atol=1e-12)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="where the block's URDF is written")
    parser.add_argument("--mu", type=float, default=0.4, help="Coulomb coefficient (0.4)")
    parser.add_argument("--speed", type=float, default=2.0, help="launch speed v0 [m/s] (2)")
    parser.add_argument("--height", type=float, default=0.002, help="launch height [m] (0.002)")
    args = parser.parse_args()
    g, mu, v0 = 9.81, args.mu, args.speed
    run = toss(args.folder, mu, v0, args.height)
    t_s = math.sqrt(2 * args.height / g)
    v1 = max(v0 - mu * g * t_s, 0.0)
    expected = {"impact": t_s, "slip": t_s, "stick": t_s + v1 / (mu * g)}
    print(f"status: {run.status} ({run.message})")
    for e in run.events:
        print(f"{e.kind!s:>7} at t = {e.time:.9f} s (closed form {expected[str(e.kind)]:.9f} s), "
              f"v_x after = {e.v_plus[0]:.9f} m/s, energy lost {e.energy_lost:.6f} J")
    d = v0 * t_s + v1 * v1 / (2 * mu * g)
    print(f"stopped at x = {run.q[-1][0]:.9f} m (closed form {d:.9f} m), speed {np.abs(run.v[-1]).max():.1e} m/s")


if __name__ == "__main__":
    main()
