"""The paper's motivating example: the pendulum on a cart and its three kinds of impact.

Builds the cart with its R-symmetry x -> x + s, prints the locked inertia, the
momentum map and the mechanical connection against the paper's formulas, then
classifies the interior impact (pendulum stop theta = alpha), the exterior one
(a wall at x = z) and the horizontal one (f = m l/(M+m) sin theta + x = c), and
writes the three reports as JSON.

    python examples/pendulum_cart.py out/pendulum_cart.json --M 1.0 --m 0.5 --l 0.7
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import bundleimpact as bi


def main(output: Path, M: float, m: float, l: float) -> dict:  # noqa: E741
    robot = bi.load("pendulum_cart", M=M, m=m, l=l)
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    th, x = 0.6, 0.2
    q, v = np.array([x, math.cos(th), math.sin(th)]), np.array([0.4, -1.1])  # [xdot, thdot]
    print(f"pendulum on a cart: M = {M} kg, m = {m} kg, l = {l} m; state theta = {th}, x = {x}, v = {v}")
    print(f"  locked inertia   {bundle.locked_inertia(q)[0, 0]:.12f}   paper: M + m = {M + m:.12f}")
    p_x = m * l * v[1] * math.cos(th) + (M + m) * v[0]
    print(f"  momentum map J   {bundle.momentum(q, v)[0]:.12f}   paper: p_x = {p_x:.12f}")
    print(f"  connection A(v)  {bundle.connection(q, v)[0]:.12f}   paper: p_x/(M+m) = {p_x / (M + m):.12f}")

    k = m * l / (M + m)
    guards = {
        "interior: theta = 0.6": bi.JointGuard(robot, "theta", 0.6),
        "exterior: wall x = 0.2": bi.FrameGuard(robot, "cart", normal=[1, 0, 0], offset=0.2),
        "horizontal: f = 0.2": bi.FunctionGuard(robot, lambda q: k * q[2] + q[0] - 0.2,
                                                lambda q: np.array([1.0, k * q[1]]), name="f"),
    }
    reports = {}
    print(f"\n  {'guard':<24} {'vertical':<9} {'horizontal':<11} {'interior':<9} {'exterior':<9} connection")
    for label, guard in guards.items():
        rep = bi.classify(bundle, guard)
        reports[label] = rep.as_dict()
        factor = "" if math.isnan(rep.connection_factor) else f" (A+ = {rep.connection_factor:.3g} A-)"
        print(f"  {label:<24} {rep.vertical!s:<9} {rep.horizontal!s:<11} {rep.interior!s:<9} "
              f"{rep.exterior!s:<9} {rep.connection}{factor}")

    # the interior map in velocities, eq. (inner_cart), at a state on theta = 0.6
    v_plus = bi.ElasticImpact(guards["interior: theta = 0.6"])(q, v)
    paper = [v[0] + 2 * m * l / (M + m) * v[1] * math.cos(th), -v[1]]
    print(f"\n  interior impact v+ = {v_plus}   paper: {np.array(paper)}")
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_suffix(output.suffix + ".tmp")
    tmp.write_text(json.dumps(reports, indent=2))
    tmp.replace(output)
    print(f"\nwrote {output}")
    return reports


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/pendulum_cart.json"))
    parser.add_argument("--M", type=float, default=1.0, help="cart mass [kg]")
    parser.add_argument("--m", type=float, default=0.5, help="bob mass [kg]")
    parser.add_argument("--l", type=float, default=0.7, help="rod length [m]")
    args = parser.parse_args()
    main(args.output, args.M, args.m, args.l)
