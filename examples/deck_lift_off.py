"""A block on a ship's deck rocking ever harder: it leaves the deck where the deck drops faster than gravity.

The deck turns by theta(t) = (A0 + k t) sin(W t) about the y axis through a pivot below it (bi.RigidMotion.rotation);
the block (the shipped ball's lowest point, 1 kg) is held on it by a unilateral bi.MovingContact, its normal force
f_n = n(t) . f read with the deck's current normal. A point block sticking to the deck point p has the force
m (a_s(p) - g), so it lifts off at the first root of m (a_s - g) . n(t) = 0: the deck's normal acceleration reaching
g . n. The run (a Reset on the deck makes the contact again) lifts off there, flies, and lands back plastically
relative to the deck point. Printed and saved:

    python examples/deck_lift_off.py out/deck_lift_off.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

import bundleimpact as bi

G, P0 = 9.81, np.array([1.0, 0.0, 0.0])  # the deck point the block is put on (deck coordinates) [m]


def deck_motion(a0: float, k: float, w: float) -> bi.RigidMotion:
    """theta = (a0 + k t) sin(w t) about y through (0, 0, -0.3); the deck passes through the origin at theta = 0."""
    def angle(t: float) -> tuple[float, float, float]:
        a, s, c = a0 + k * t, math.sin(w * t), math.cos(w * t)
        return a * s, k * s + a * w * c, 2 * k * w * c - a * w * w * s

    return bi.RigidMotion.rotation([0, 1, 0], angle, pivot=[0.0, 0.0, -0.3], origin=[0.0, 0.0, 0.0],
                                   time_scale=2 * math.pi / w)


def closed_form_lift_off(motion: bi.RigidMotion, t_final: float) -> float:
    """The first root of (a_s(X(t) p0) - g) . n(t): the sticking point block's normal force per unit mass."""
    def normal(t: float) -> float:
        o, R = motion.pose(t)
        return float((motion.point_acceleration(o + R @ P0, t) - [0.0, 0.0, -G]) @ (R @ [0.0, 0.0, 1.0]))

    ts = np.linspace(0.0, t_final, 2001)
    i = next(i for i, t in enumerate(ts) if normal(t) <= 0.0)
    return float(brentq(normal, ts[i - 1], ts[i], xtol=1e-15))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, help="JSON file to write")
    parser.add_argument("--growth", type=float, default=0.15, help="amplitude growth k [rad/s]")
    parser.add_argument("--t-final", type=float, default=2.1)
    args = parser.parse_args()
    ball = bi.load("bouncing_ball", root="planar")  # q = (x, y, cos yaw, sin yaw, z)
    motion = deck_motion(0.02, args.growth, 2 * math.pi)
    deck = bi.RigidMotionPlane(ball, "ball_bottom", motion)
    block = bi.MovingContact(deck, "point")  # unilateral; friction None: it sticks (no cone)
    v = motion.point_velocity(P0, 0.0)
    run = bi.simulate(ball, [P0[0], P0[1], 1.0, 0.0, 0.05], [v[0], v[1], 0.0, v[2]], t_final=args.t_final,
                      contacts=[block], guards=[bi.Reset(deck, add=[block])], rtol=1e-12, atol=1e-12)
    expected = closed_form_lift_off(motion, args.t_final)
    events = [{"kind": str(e.kind), "t": e.time} for e in run.events]
    for e in events:
        print(f"{e['kind']:>8} at t = {e['t']:.12f} s")
    lift = next((e["t"] for e in events if e["kind"] == "lift-off"), math.nan)
    print(f"{run.status}: lift-off {lift:.12f} s, closed form {expected:.12f} s (difference {lift - expected:+.1e} s)")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps({"status": str(run.status), "events": events, "closed_form_lift_off": expected,
                                       "lift_off_error": abs(lift - expected)}, indent=2))


if __name__ == "__main__":
    main()
