"""Cost of periodic orbits: the exact Jacobian of the return map against central differences, side by side.

Cases, on the ball on a vibrating table (period-1 orbit, Gamma = 1.45, e = 0.5) and on the compass gait at 3 deg
(the full hybrid system with the leg swap, as examples/treadmill_walker.py): one return P(x), the exact DP
(variational equations and saltation matrices along that return), the central-difference DP (2 k returns),
and the whole Newton solve of `bi.find_periodic_orbit` with each; baselines ``pin.aba`` and
``pin.computeABADerivatives`` (ball) / ``pin.computeConstraintDynamicsDerivatives`` (compass gait) per call.

Statistic: the MIN over ``--rounds`` of the MEDIAN over ``--repeat`` calls, cases interleaved.

    .venv/bin/python benchmarks/bench_orbits.py [--repeat 3] [--rounds 2]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import bundleimpact as bi
from bundleimpact.orbits import _ReturnMap
from bundleimpact.tolerances import ORBIT_STEP

G, W = 9.81, 2 * math.pi


def _ball() -> tuple[dict[str, Callable[[], object]], Callable[[str], object]]:
    ball, gamma, e = bi.load("bouncing_ball"), 1.45, 0.5
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / W**2, frequency=W)
    resets = [bi.Reset(table, impact=table.impact(e))]
    t0 = math.acos(math.pi * (1 - e) / (1 + e) / gamma) / W
    guess = (t0 + 0.004, [table.height(t0 + 0.004) + 0.05], [G / 2 - 0.05])
    o = bi.find_periodic_orbit(ball, resets, 0, guess, period=1.0)
    P = _ReturnMap(ball, resets, 0, 0, 1.0, 1, None, [], 100.0, bi.SimulationOptions(rtol=1e-12, atol=1e-12,
                                                                                      event_tol=1e-14))
    P.rebase(o.t, o.q, o.v)
    x = np.zeros(P.basis.shape[0])
    m, d, q, v = ball.model, ball.model.createData(), o.q, o.v
    return ({"pin.aba": lambda: pin.aba(m, d, q, v, np.zeros(1)),
             "pin.computeABADerivatives": lambda: pin.computeABADerivatives(m, d, q, v, np.zeros(1)),
             "one return P(x)": lambda: P(x), "exact DP (after P)": lambda: (P(x), P.exact_jacobian()),
             "central DP": lambda: P.jacobian(x, ORBIT_STEP)},
            lambda how: bi.find_periodic_orbit(ball, resets, 0, guess, period=1.0, jacobian=how))


def _compass() -> tuple[dict[str, Callable[[], object]], Callable[[str], object]]:
    robot, slope = bi.load("compass_gait"), math.radians(3)
    walker = bi.gait.Walker(robot, slope)
    nv, perm = robot.model.nv, np.eye(robot.model.nv)[[0, 1, 3, 2]]  # the hips are coordinates 2 and 3
    base, data = np.eye(nv)[:, walker.base_q], robot.model.createData()

    def swap(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, v = perm @ q, perm @ v
        q[walker.base_q] -= walker.foot(q, "left_foot")[[0, 2]]
        return q, v

    def swap_jacobian(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(robot.model, data, perm @ q)
        pin.updateFramePlacements(robot.model, data)
        J = walker.contacts["left_foot"].jacobian(data)
        return np.block([[perm - base @ J @ perm, np.zeros((nv, nv))], [np.zeros((nv, nv)), perm]])

    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=slope).fixed_point + 1e-3)
    resets, stance = walker.resets(terminal=False), [walker.contacts["left_foot"]]
    P = _ReturnMap(robot, resets, 0, 1, None, 1, swap, stance, 100.0, walker.options, swap_jacobian)
    P.rebase(0.0, resets[0].guard.project(q), v)
    x = np.zeros(P.basis.shape[0])
    return ({"one return P(x)": lambda: P(x), "exact DP (after P)": lambda: (P(x), P.exact_jacobian()),
             "central DP": lambda: P.jacobian(x, ORBIT_STEP)},
            lambda how: bi.find_periodic_orbit(robot, resets, 0, (q, v), symmetry=swap, arrival=1, contacts=stance,
                                               symmetry_jacobian=swap_jacobian, options=walker.options, jacobian=how))


def main(repeat: int, rounds: int) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, (cases, solve) in (("ball", _ball()), ("compass gait", _compass())):
        cases = {**cases, "Newton, exact": lambda solve=solve: solve("exact"),
                 "Newton, central": lambda solve=solve: solve("central")}
        best = {k: math.inf for k in cases}
        for _ in range(rounds):
            for k, f in cases.items():
                times = []
                for _ in range(repeat):
                    t = time.perf_counter()
                    f()
                    times.append(time.perf_counter() - t)
                best[k] = min(best[k], statistics.median(times))
        print(f"{name}:")
        for k, t in best.items():
            out[f"{name}: {k}"] = t
            print(f"  {k:28s} {t * 1e3:10.3f} ms")
        exact = best["exact DP (after P)"] - best["one return P(x)"]
        print(f"  central / exact DP: {best['central DP'] / exact:.1f}x; "
              f"Newton central / exact: {best['Newton, central'] / best['Newton, exact']:.1f}x")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    main(args.repeat, args.rounds)
