"""Print every Done-when number of issue 9 (gait analysis at research grade), measured now.

    .venv/bin/python tests/gait_done_when.py

Not a test module (no ``test_`` prefix): the same checks run as tests in tests/test_sensitivity_reference.py,
tests/test_sensitivity_minimal.py, tests/test_walkers.py and tests/test_continuation*.py.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import bundleimpact as bi
from bundleimpact.gait.cycles import rimless_wheel_parameters

sys.path.insert(0, str(Path(__file__).parent))
from test_sensitivity_reference import reference_cycle  # noqa: E402
from test_walkers import GAMMA, THETA, THETA_DOT, garcia_shape  # noqa: E402


def main() -> None:
    compass = bi.load("compass_gait")
    for degrees in (3.0, 4.0):
        slope = math.radians(degrees)
        cycle = bi.gait.find_limit_cycle(compass, slope=slope)
        x, mult = reference_cycle(cycle.fixed_point + 1e-4, slope)
        gap = np.abs(np.sort_complex(cycle.multipliers) - np.sort_complex(mult[:3])).max()
        print(f"compass gait {degrees} deg: {len(cycle.multipliers)} multipliers, |mu - reference| = {gap:.1e}, "
              f"|x* - reference| = {np.abs(cycle.fixed_point - x).max():.1e}, smallest |mu| = "
              f"{np.abs(cycle.multipliers).min():.3f}")
    wheel = bi.load("rimless_wheel")
    for degrees in (4.5, 5.0, 8.0):
        slope = math.radians(degrees)
        closed = bi.gait.rimless_wheel_steady_state(slope=slope, **rimless_wheel_parameters(wheel))
        cycle = bi.gait.find_limit_cycle(wheel, slope=slope)
        print(f"rimless wheel {degrees} deg: {len(cycle.multipliers)} multiplier, |mu - c^2| = "
              f"{abs(cycle.multipliers[0] - closed.multiplier):.1e}, period relative error "
              f"{abs(cycle.period - closed.period) / closed.period:.1e}")
    omega = math.sqrt(9.81)
    simplest = bi.load("simplest_walker")
    cycle = bi.gait.find_limit_cycle(simplest, slope=GAMMA, guess=garcia_shape(THETA + 0.01, THETA_DOT - 0.01, GAMMA,
                                                                                omega))
    gap = np.abs(cycle.fixed_point - garcia_shape(THETA, THETA_DOT, GAMMA, omega)).max()
    print(f"simplest walker 0.009: |x* - Garcia et al.| = {gap:.1e}, multipliers {np.round(cycle.multipliers, 6)}")
    family = bi.gait.continue_gait(compass, start=math.radians(0.5), stop=math.radians(4.6), max_step=0.2)
    pd = family.first("period-doubling")
    two = family.values[family.branch == 2]
    print(f"compass gait family from 0.5 deg: {int((family.branch == 1).sum())} period-1 points, period doubling at "
          f"{math.degrees(pd.parameter):.9f} deg (min |mu + 1| = {np.min(np.abs(pd.multipliers + 1)):.1e}), "
          f"{len(two)} period-2 points up to {math.degrees(two.max()):.3f} deg; {family.message}")


if __name__ == "__main__":
    main()
