"""A legged robot from example-robot-data dropped onto the ground: plastic foot strikes and what they do
to the momentum map and the connection.

Anymal (or another robot with point feet) falls from a few centimetres with a forward
velocity, its joints held by PD control towards the standing pose; the feet's strike is
one plastic impact problem (complementarity on every foot, Coulomb friction mu = 1) that
pins them. For each strike
the jumps of the SE(2) momentum map (x, y, yaw) and of its connection are printed,
beside the verdict of `bundleimpact.classify` on that foot's height guard: the guard
is SE(2)-invariant (vertical), so a frictionless strike would keep the connection;
the sticking strike also stops the foot sliding and changes it. Saves the playback.

    python examples/robot_drop.py out/anymal_drop.html --robot anymal
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import bundleimpact as bi

FEET = {"anymal": ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"], "solo12": ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"],
        "bolt": ["FL_FOOT", "FR_FOOT"], "go2": ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]}


def main(output: Path, robot_name: str, height: float, t_final: float, fps: float,
         gains: float = 80.0) -> bi.SimulationResult:
    robot = bi.load(robot_name)
    feet = FEET[robot_name]
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in feet]
    q = np.array(robot.q0)
    q[2] += height - min(g.value(q) for g in guards)
    v = np.zeros(robot.model.nv)
    v[0] = 0.4  # forward [m/s], in the base frame: the feet land together, one impact problem (with a yaw
    # rate they land in turn, and the first foot alone would have to stop the turning body: outside its
    # friction cone, mu = 1, it slides: Moreau's plastic impact with Coulomb friction)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2"))
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "point")]) for g in guards]
    posture = np.array(robot.q0)

    def hold(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """PD on the joints towards the standing pose (the base is unactuated)."""
        tau = np.zeros(robot.model.nv)
        tau[6:] = gains * (posture[7:] - q[7:]) - 0.1 * gains * v[6:]
        return tau

    result = bi.simulate(robot, q, v, t_final=t_final, guards=resets, bundle=bundle, control=hold, max_step=0.01)
    print(f"{robot_name} dropped from {height} m: {result.status} ({result.message})")
    print(f"  {'t [s]':>9}  {'foot':<8} {'dJ (x, y, yaw)':>32}  {'dA (vx, vy, wz)':>30}  classify")
    for ev, k in [(e, k) for e in result.impacts for k in e.guard_indices]:  # feet landing together: one
        guard = guards[k]  # event, one impact problem; it points at its guards by index (names round numbers)
        free = bi.classify(bundle, guard, impact=bi.ElasticImpact(guard, restitution=0.0), samples=3,
                           orbit_samples=3)
        stick = bi.classify(bundle, guard, impact=bi.ContactImpact(robot, [guard.frame]), samples=3,
                            orbit_samples=3)
        print(f"  {ev.time:9.5f}  {guard.frame:<8} {np.array2string(ev.momentum_jump, precision=4):>32}  "
              f"{np.array2string(ev.connection_jump, precision=4):>30}  vertical={free.vertical}, "
              f"frictionless: {free.connection}, sticking: {stick.connection}")
    from bundleimpact.view.playback import save_html

    output.parent.mkdir(parents=True, exist_ok=True)
    save_html(result, output, fps=fps, guards=guards)
    print(f"wrote {output}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/anymal_drop.html"))
    parser.add_argument("--robot", choices=sorted(FEET), default="anymal")
    parser.add_argument("--height", type=float, default=0.05, help="drop height of the lowest foot [m]")
    parser.add_argument("--t-final", type=float, default=0.4, help="simulated time [s]")
    parser.add_argument("--fps", type=float, default=30.0, help="playback frames per second")
    args = parser.parse_args()
    main(args.output, args.robot, args.height, args.t_final, args.fps)
