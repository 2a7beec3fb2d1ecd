"""The compass gait walking on an inclined treadmill: its gait by find_periodic_orbit, the belt speed as parameter.

The belt (a plane of slope gamma whose surface slides uphill at speed u) is an inertial frame while u is
constant, and in it the walker is the passive walker on a slope: its gait is found by
bi.find_periodic_orbit on the full hybrid system (stance contact, strikes of either foot, the leg swap
and the slope translation as the symmetry, with its Jacobian for Newton's exact Jacobian), from a guess
1 mm/rad off the quotient map's fixed point.
In the lab, every point moves by -u t along the slope's downhill tangent besides, so the hip advances
step_length - u * period per step: the walker holds its place for u = step_length / period.

The walk is then simulated in the LAB frame: the belt under each foot is a bi.MovingPlane sliding
uphill, each stance foot a bi.MovingContact riding it (J v = the belt's velocity) and each strike
plastic relative to the belt. It agrees with the belt-frame walk moved by -u t (the exact Galilean
boost) at every strike; the largest difference is printed, and the lab run is replayed.

    python examples/treadmill_walker.py out/treadmill.json --slope 3 --belt 0.4 --html out/treadmill.html
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

import bundleimpact as bi


def lab_walk(walker: bi.gait.Walker, shape: np.ndarray, u: float, steps: int) -> tuple[bi.SimulationResult, float]:
    """The walk in the lab (contacts and strikes on the belt moving at -u along the tangent), and its largest
    difference at the strikes from the belt-frame walk moved by -u t."""
    tan, robot = walker.tangent, walker.robot
    belts = {f: bi.MovingPlane(robot, f, lambda t: (-u * t * tan, -u * tan, np.zeros(3)), walker.normal,
                               name=f"belt under {f}") for f in walker.spec.feet}
    rides = {f: bi.MovingContact(belts[f], "planar") for f in walker.spec.feet}
    resets = [bi.Reset(belts[f], add=[rides[f]], remove=[g for g in walker.spec.feet if g != f],
                       when=lambda q, frames, f=f: walker.strikes(q, frames, f)) for f in walker.spec.feet]
    q, v = walker.lift(shape)
    v[walker.base_v] -= u * tan[[0, 2]]
    belt = walker.walk(shape, steps=steps)
    lab = bi.simulate(robot, q, v, t_final=belt.t[-1] + 1.0, guards=resets, contacts=[rides[walker.spec.feet[0]]],
                      options=walker.options.replace(max_impacts=steps))
    error = 0.0
    for b, e in zip(belt.impacts, lab.impacts, strict=True):
        q_b, v_b = b.q.copy(), b.v_plus.copy()
        q_b[walker.base_q] -= u * b.time * tan[[0, 2]]
        v_b[walker.base_v] -= u * tan[[0, 2]]
        error = max(error, abs(b.time - e.time), float(np.abs(q_b - e.q).max()), float(np.abs(v_b - e.v_plus).max()))
    return lab, error


def main(output: Path, slope_deg: float, belt: float | None, html: Path | None) -> dict:
    robot, slope = bi.load("compass_gait"), math.radians(slope_deg)
    walker = bi.gait.Walker(robot, slope)
    legs = [robot.model.joints[robot.joint_id(n)].idx_q for n in ("left_hip", "right_hip")]

    def swap(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leg swap, then the slope translation that puts the new stance foot at the origin."""
        q, v = q.copy(), v.copy()
        q[legs], v[legs] = q[legs[::-1]], v[legs[::-1]]
        q[walker.base_q] -= walker.foot(q, "left_foot")[[0, 2]]
        return q, v

    perm, nv, data = np.eye(robot.model.nv)[[0, 1, 3, 2]], robot.model.nv, robot.model.createData()  # hips: 2, 3
    base = np.eye(nv)[:, walker.base_q]  # E: (x, z) of the new stance foot into the base coordinates

    def swap_jacobian(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Its Jacobian: q' = P q - E p(P q), v' = P v (for find_periodic_orbit's exact Jacobian)."""
        pin.computeJointJacobians(robot.model, data, perm @ q)
        pin.updateFramePlacements(robot.model, data)
        J = walker.contacts["left_foot"].jacobian(data)
        return np.block([[perm - base @ J @ perm, np.zeros((nv, nv))], [np.zeros((nv, nv)), perm]])

    reference = bi.gait.find_limit_cycle(robot, slope=slope)
    q, v = walker.lift(reference.fixed_point + 1e-3)
    orbit = bi.find_periodic_orbit(robot, walker.resets(terminal=False), 0, (q, v), symmetry=swap, arrival=1,
                                   symmetry_jacobian=swap_jacobian, contacts=[walker.contacts["left_foot"]],
                                   options=walker.options)
    strike = orbit.run.impacts[-1]
    step = float(walker.tangent @ (walker.foot(strike.q, "right_foot") - walker.foot(strike.q, "left_foot")))
    hold = step / orbit.period
    u = hold if belt is None else belt
    drift = step - u * orbit.period
    print(f"compass gait on a {slope_deg} deg treadmill: period {orbit.period:.12f} s "
          f"(find_limit_cycle {reference.period:.12f}), step {step:.12f} m")
    print(f"  multipliers {np.round(orbit.multipliers[:3], 9)} ({orbit.method} Jacobian, Newton residuals "
          f"{', '.join(f'{r:.1e}' for r in orbit.residuals)}); stable: {orbit.stable}")
    print(f"  the walker holds its place at a belt speed of {hold:.9f} m/s; at {u:.6f} m/s it drifts "
          f"{drift:+.6f} m per step ({drift / orbit.period:+.6f} m/s) in the lab")
    result = {"slope_deg": slope_deg, "period": orbit.period, "period_find_limit_cycle": reference.period,
              "step_length": step, "belt_speed": u, "holding_speed": hold, "drift_per_step": drift,
              "multipliers": [str(m) for m in orbit.multipliers[:3]], "iterations": orbit.iterations}
    lab, error = lab_walk(walker, walker.reduce(orbit.q, orbit.v, "left_foot"), u, steps=6)
    print(f"  lab-frame walk on the moving belt: {len(lab.impacts)} strikes, {lab.status}; against the belt-frame "
          f"walk boosted by -u t: {error:.1e}")
    result["lab_vs_boost"] = error
    if html is not None:
        belt_plane = bi.MovingPlane(robot, "left_foot", lambda t: (-u * t * walker.tangent, -u * walker.tangent),
                                    walker.normal, name="belt")
        page = bi.view.save_html(replace(lab, events=[]), html, guards=[belt_plane],
                                 title="compass gait on a treadmill")
        print(f"wrote {page}")
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2))
    print(f"wrote {output}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/treadmill.json"))
    parser.add_argument("--slope", type=float, default=3.0, help="treadmill incline [deg]")
    parser.add_argument("--belt", type=float, default=None, help="belt speed [m/s] (default: the holding speed)")
    parser.add_argument("--html", type=Path, default=None, help="write the lab-frame playback here")
    args = parser.parse_args()
    main(args.output, args.slope, args.belt, args.html)
