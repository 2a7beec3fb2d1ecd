"""The compass gait's family of passive gaits, continued over the slope through its first period doubling.

Pseudo-arclength continuation (exact Jacobians of the return map) from FROM deg to TO deg:
the period-1 family loses stability where a Floquet multiplier passes -1; the run locates
that slope by Brent's method on prod(1 + mu), switches onto the period-2 family and
follows it. The located slope is checked against an independent bisection of the
central-difference multipliers (Newton with central differences of the hybrid simulator's map,
no exact Jacobian). Writes the gait table (CSV and JSON) and the bifurcation diagram (PNG).

    python examples/compass_gait_continuation.py out/family --from 0.5 --to 5.5
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import bundleimpact as bi


def bisect_doubling(robot: bi.Robot, lo: float, hi: float, guess, tol: float = 1e-8):  # noqa: ANN001, ANN201
    """Slope [rad] where the central-difference multiplier crosses -1, by bisection between lo and hi."""
    def side(slope: float) -> bool:
        cycle = bi.gait.find_limit_cycle(robot, slope=slope, guess=guess, jacobian="central")
        return bool(cycle.multipliers[0].real < -1.0)

    assert not side(lo) and side(hi)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if side(mid) else (mid, hi)
    return 0.5 * (lo + hi)


def main(output: Path, start_deg: float, stop_deg: float, bisect_tol: float = 1e-8) -> dict:
    robot = bi.load("compass_gait")
    family = bi.gait.continue_gait(robot, start=math.radians(start_deg), stop=math.radians(stop_deg),
                                   max_step=0.1)
    print(f"{len(family.values)} gaits, {family.message}")
    for b in family.bifurcations:
        print(f"  {b.kind:16s} at {math.degrees(b.parameter):.9f} deg on the period-{b.branch} family")
    pd = family.first("period-doubling")
    ones = family.values[family.branch == 1]
    lo, hi = ones[ones < pd.parameter].max(), ones[ones > pd.parameter].min()
    check = bisect_doubling(robot, float(lo), float(hi), pd.fixed_point, bisect_tol)
    print(f"period doubling: continuation {pd.parameter:.10f} rad, central-difference bisection {check:.10f} rad, "
          f"difference {abs(pd.parameter - check):.2e} rad")
    table = bi.gait.gait_table(family)
    output.mkdir(parents=True, exist_ok=True)
    table.to_csv(output / "compass_gait_gaits.csv")
    table.to_json(output / "compass_gait_gaits.json")
    bi.view.plot_gait_family(family, output / "compass_gait_family.png")
    bi.view.plot_gait_table(table, output / "compass_gait_table.png")
    two = family.branch == 2
    report = {
        "points": len(family.values), "period_2_points": int(two.sum()),
        "period_2_slopes_deg": [float(math.degrees(family.values[two].min())),
                                float(math.degrees(family.values[two].max()))] if two.any() else [],
        "period_doubling_rad": pd.parameter, "bisection_rad": check,
        "bifurcations": [(b.kind, b.parameter, b.branch) for b in family.bifurcations],
        "cot_minus_sin_slope": float(max(abs(c - math.sin(s)) for c, s in
                                         zip(table.columns["cost_of_transport"], family.slope, strict=True))),
    }
    (output / "report.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {output}/compass_gait_gaits.csv, .json, compass_gait_family.png, compass_gait_table.png")
    return report


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/family"), help="folder to write")
    parser.add_argument("--from", dest="start", type=float, default=0.5, help="first slope [deg] (0.5)")
    parser.add_argument("--to", dest="stop", type=float, default=5.5, help="last slope [deg] (5.5)")
    parser.add_argument("--bisect-tol", type=float, default=1e-8, help="bisection's bracket [rad] (1e-8)")
    args = parser.parse_args()
    main(args.output, args.start, args.stop, args.bisect_tol)
