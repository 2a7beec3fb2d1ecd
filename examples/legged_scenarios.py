"""The catalog's legged robots through their contact changes: drop, land, stand, trot, and the touchdown report.

Runs one scenario of `bundleimpact.legged.SCENARIOS` (anymal, go2 and solo12 dropped from 5 cm
stand for 3 s under joint PD; talos lands on its flat soles and stands; bolt balances on two point
feet and solo12 trots forward 4 s on the balance QP), then
prints what every strike and lift-off did to the SE(2) momentum map and connection, beside the
paper's verdicts of that foot's guard. Writes the summary and the report as JSON, and optionally the
playback (HTML) and the report over time (PNG).

    python examples/legged_scenarios.py out/trot.json --scenario solo12_trot --html out/trot.html
    python examples/legged_scenarios.py out/anymal.json --scenario anymal_stand --t-final 3
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import bundleimpact as bi


def main(output: Path, name: str, t_final: float | None, group: str, html: Path | None, plot: Path | None,
         fps: float) -> dict:
    start = time.perf_counter()
    run = bi.legged.run_scenario(name, t_final=t_final, group=group)
    seconds = time.perf_counter() - start
    result, scenario = run.result, run.scenario
    report = run.report()
    q0, q1 = result.q[0], result.q[-1]
    summary = {
        "scenario": name, "robot": scenario.robot, "status": str(result.status), "t_final": result.t_final,
        "touchdowns": {f: report.touchdowns(f) for f in scenario.feet},
        "lift_offs": {f: report.lift_offs(f) for f in scenario.feet},
        "deepest_foot": run.deepest(), "base_travel": float(q1[0] - q0[0]), "base_height": float(q1[2]),
        "final_speed": float(np.abs(result.v[-1]).max()), "wall_seconds": seconds,
        "dynamics_calls": result.aba_calls,
        "worst_momentum_residual": max((r.momentum_residual for r in report.rows), default=0.0),
        "worst_impulse_ratio": worst_impulse_ratio(result),
        "report": report.as_dict(),
    }
    print(f"{name}: {result.status} at t = {result.t_final:g} s in {seconds:.1f} s ({result.aba_calls} dynamics "
          f"calls); touchdowns {summary['touchdowns']}")
    print(f"  base moved {summary['base_travel']:+.3f} m, ends at height {summary['base_height']:.3f} m, "
          f"deepest foot {summary['deepest_foot']:.1e} m, |dJ - B^T W| <= {summary['worst_momentum_residual']:.1e}")
    print(f"  worst strike impulse |p_t| / (mu p_n) = {summary['worst_impulse_ratio']:.3f} (1: the cone's edge)")
    print(report)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(summary, indent=1))
    if html is not None:
        bi.view.save_html(result, html, fps=fps, guards=run.guards)
        print(f"wrote {html}")
    if plot is not None:
        bi.view.plot_touchdowns(report, plot)
        print(f"wrote {plot}")
    return summary


def worst_impulse_ratio(result: bi.SimulationResult) -> float:
    """The largest |p_t| / (mu p_n) over the held contacts of every strike (mu = 1, the scenarios' feet)."""
    worst = 0.0
    for e in result.impacts:
        for p in e.contact_impulses.reshape(-1, 6)[:, :3]:
            if p[2] > 0.0:
                worst = max(worst, float(np.hypot(p[0], p[1]) / p[2]))
    return worst


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/scenario.json"))
    parser.add_argument("--scenario", choices=sorted(bi.legged.SCENARIOS), default="solo12_trot")
    parser.add_argument("--t-final", type=float, help="simulated time [s] (the scenario's default)")
    parser.add_argument("--group", default="se2", help="free-flyer group of the report (se2, yaw, translations, se3)")
    parser.add_argument("--html", type=Path, help="write the playback here")
    parser.add_argument("--plot", type=Path, help="write the touchdown report over time here (PNG)")
    parser.add_argument("--fps", type=float, default=30.0, help="playback frames per second")
    args = parser.parse_args()
    main(args.output, args.scenario, args.t_final, args.group, args.html, args.plot, args.fps)
