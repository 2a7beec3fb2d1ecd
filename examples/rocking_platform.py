"""A ball bouncing on a rocking deck: a plane carried by a rigid motion, with the deck's work on the ball.

The deck turns by theta(t) = A sin(w t) about the y axis through a pivot below it (a ship rolling in a swell):
bi.RigidMotion.rotation gives its placement X(t), angular velocity and acceleration (checked against central
differences), bi.RigidMotionPlane the surface h = n(t) . (c - o(t)) - r met by the ball's centre c at its
radius r. Each impact reverses, times e, the normal velocity relative to the deck's material point,
u = n . (c' - o' - omega x (c - o)), and the kinetic energy jumps by the deck's work; between impacts the ball
flies, so the energy at the end minus the energy at the start is the sum of the works. Printed and saved:

    python examples/rocking_platform.py out/rocking_platform.json --plot out/rocking_platform.png \
        --html out/rocking_platform.html
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import bundleimpact as bi

G, PIVOT = 9.81, np.array([0.0, 0.0, -0.5])


def deck_motion(amplitude: float, frequency: float) -> bi.RigidMotion:
    """theta = A sin(w t) about y through PIVOT; the deck's surface passes through the origin at theta = 0."""
    a, w = amplitude, frequency
    return bi.RigidMotion.rotation([0, 1, 0], lambda t: (a * math.sin(w * t), a * w * math.cos(w * t),
                                                         -a * w * w * math.sin(w * t)),
                                   pivot=PIVOT, origin=[0.0, 0.0, 0.0], time_scale=2 * math.pi / w)


def bounce(amplitude: float, frequency: float, e: float, t_final: float) -> tuple[bi.SimulationResult, dict]:
    ball = bi.load("bouncing_ball", root="planar")  # q = (x, y, cos yaw, sin yaw, z): the ball moves in 3-D
    motion = deck_motion(amplitude, frequency)
    deck = bi.RigidMotionPlane(ball, "ball", motion, offset=0.05)  # the ball's centre, at its radius
    run = bi.simulate(ball, [0.2, 0.0, 1.0, 0.0, 0.6], np.zeros(4), t_final=t_final,
                      guards=[bi.Reset(deck, impact=deck.impact(e))], max_impacts=200)
    rows = []
    for ev in run.impacts:
        c, n = ev.q[[0, 1, 4]], deck.normal_at(ev.time)
        v_s = motion.point_velocity(c, ev.time)  # the deck's material point under the centre, along n
        u = [float(n @ (v[[0, 1, 3]] - v_s)) for v in (ev.v_minus, ev.v_plus)]
        rows.append({"t": ev.time, "u_minus": u[0], "u_plus": u[1], "theta": math.asin(float(n[0]))})
    work = bi.impact_work(run)
    energy = [0.5 * float(v[[0, 1, 3]] @ v[[0, 1, 3]]) + G * float(q[4]) for q, v in ((run.q[0], run.v[0]),
                                                                                      (run.q[-1], run.v[-1]))]
    return run, {"status": str(run.status), "impacts": rows, "work": work.tolist(),
                 "restitution_error": max(abs(r["u_plus"] + e * r["u_minus"]) for r in rows),
                 "energy_change": energy[1] - energy[0], "work_sum": float(work.sum())}


def plot(run: bi.SimulationResult, motion: bi.RigidMotion, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    q = run.sample(np.linspace(run.t[0], run.t[-1], 2000))[0]  # the dense output, between the steps
    ax.plot(q[:, 0], q[:, 4], "k-", lw=1, label="ball centre")
    span = (min(-0.5, float(q[:, 0].min())), float(q[:, 0].max()) + 0.2)
    for ev in run.impacts:  # the deck's section y = 0 at each impact
        o, R = motion.pose(ev.time)
        ends = np.array([o + R @ [s, 0.0, 0.0] for s in span])
        ax.plot(ends[:, 0], ends[:, 2], color="tab:brown", alpha=0.3, lw=1)
    ax.plot(*PIVOT[[0, 2]], "o", color="tab:brown", label="pivot")
    ax.set(xlabel="x [m]", ylabel="z [m]", title="a ball on a rocking deck (the deck at each impact)", aspect="equal")
    ax.legend(loc="lower right")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, help="JSON file to write")
    parser.add_argument("--amplitude", type=float, default=0.15, help="rocking amplitude A [rad]")
    parser.add_argument("--frequency", type=float, default=2.0, help="rocking frequency w [rad/s]")
    parser.add_argument("--restitution", type=float, default=0.8)
    parser.add_argument("--t-final", type=float, default=3.0)
    parser.add_argument("--plot", type=Path, help="PNG of the trajectory and the deck at each impact")
    parser.add_argument("--html", type=Path, help="playback page (the deck drawn rocking)")
    args = parser.parse_args()
    run, report = bounce(args.amplitude, args.frequency, args.restitution, args.t_final)
    for row, w in zip(report["impacts"], report["work"], strict=True):
        print(f"t = {row['t']:.6f} s  theta = {math.degrees(row['theta']):+6.2f} deg  "
              f"u- = {row['u_minus']:+.4f}  u+ = {row['u_plus']:+.4f} m/s  deck's work {w:+.5f} J")
    print(f"{run.status}: |u+ + e u-| <= {report['restitution_error']:.1e} m/s; energy change "
          f"{report['energy_change']:+.9f} J = sum of the deck's works {report['work_sum']:+.9f} J")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2))
    if args.plot:
        plot(run, deck_motion(args.amplitude, args.frequency), args.plot)
    if args.html:
        deck = bi.RigidMotionPlane(run.robot, "ball", deck_motion(args.amplitude, args.frequency), offset=0.05)
        bi.view.save_html(run, args.html, guards=[deck])


if __name__ == "__main__":
    main()
