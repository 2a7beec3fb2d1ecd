"""Record, then compare, what the periodic-orbit machinery finds: a check that a change to it changes nothing.

    python tests/orbit_snapshot.py record OUT.pkl          # with the code under test
    PYTHONPATH=/path/to/old/checkout python tests/orbit_snapshot.py record OLD.pkl
    python tests/orbit_snapshot.py compare OLD.pkl OUT.pkl  # the largest difference of every recorded number

Recorded: the gaits of the compass gait (3 deg), the point-mass rimless wheel (5 deg), the kneed walker (slope
0.0504) and the simplest walker (0.009) by `bi.gait.find_limit_cycle` (exact, and the compass gait's central);
the table ball's period-1 orbit at Gamma = 1.45 (`bi.find_periodic_orbit`, exact and central) and its
continued families (through the period doubling; round the fold, exact and central); the gait families of
tests/test_continuation*.py (`bi.gait.continue_gait`: the compass gait's period doubling and period-2 branch, the
simplest walker's doubling, the kneed walker's fold). About a minute.
"""

from __future__ import annotations

import math
import pickle
import sys

import numpy as np

G, W, E = 9.81, 2 * math.pi, 0.5


def _bifurcations(family) -> list:  # noqa: ANN001
    return [(b.kind, b.parameter, b.branch, b.fixed_point, b.multipliers) for b in family.bifurcations]


def record(out: str) -> None:
    import bundleimpact as bi

    res: dict = {}
    for name, slope in [("compass_gait", math.radians(3)), ("rimless_wheel", math.radians(5)),
                        ("kneed_walker", 0.0504), ("simplest_walker", 0.009)]:
        for how in ("exact", "central") if name == "compass_gait" else ("exact",):
            c = bi.gait.find_limit_cycle(bi.load(name), slope=slope, jacobian=how)
            res[f"{how} {name}"] = dict(x=c.fixed_point, multipliers=c.multipliers, period=c.period,
                                        residuals=c.residuals, step_length=c.step_length, loss=c.energy_loss)
    ball = bi.load("bouncing_ball")

    def system(gamma: float) -> list:
        table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / W**2, frequency=W)
        return [bi.Reset(table, impact=table.impact(E))]

    def guess(gamma: float, off: float = 0.004) -> tuple:
        t0 = math.acos(math.pi * (1 - E) / (1 + E) / gamma) / W + off
        return (t0, [gamma * G / W**2 * math.sin(W * t0) + 10 * off], [G / 2 - 10 * off])

    for how in ("exact", "central"):
        o = bi.find_periodic_orbit(ball, system(1.45), 0, guess(1.45), period=1.0, jacobian=how)
        res[f"ball {how}"] = dict(state=np.r_[o.t, o.q, o.v], multipliers=o.multipliers, residuals=o.residuals)
    start = math.pi * (1 - E) / (1 + E) + 0.05
    for key, kw in [("table doubling", dict(start=start, stop=1.8, steps=10, g=start)),
                    ("table fold", dict(start=1.3, stop=1.0, steps=6, g=1.3)),
                    ("table fold central", dict(start=1.2, stop=1.0, steps=4, g=1.2, jacobian="central"))]:
        f = bi.continue_periodic_orbit(ball, system, guess(kw.pop("g")), period=1.0, **kw)
        res[key] = dict(parameters=f.parameters, arclength=f.arclength, multipliers=f.multipliers,
                        message=f.message, bifurcations=_bifurcations(f),
                        states=np.array([np.r_[o.t, o.q, o.v] for o in f.orbits]))
    for key, name, kw in [("compass family", "compass_gait", dict(start=math.radians(4.2), stop=math.radians(4.6))),
                          ("simplest family", "simplest_walker", dict(start=0.014, stop=0.0158, step=0.01,
                                                                      max_step=0.02, max_points=12,
                                                                      period_doubling=False)),
                          ("kneed family", "kneed_walker", dict(start=0.0504, stop=0.02, step=0.02, max_step=0.05,
                                                                max_points=14, period_doubling=False))]:
        f = bi.gait.continue_gait(bi.load(name), **kw)
        res[key] = dict(values=f.values, points=f.points, multipliers=f.multipliers, branch=f.branch,
                        message=f.message, bifurcations=_bifurcations(f))
    with open(out, "wb") as fh:
        pickle.dump(res, fh)


def _difference(a, b) -> object:  # noqa: ANN001
    """The largest absolute difference of two recorded values ("same"/"a -> b" for text, shapes where they differ)."""
    if isinstance(a, dict):
        return {k: _difference(a[k], b[k]) for k in a}
    if isinstance(a, str):
        return "same" if a == b else f"{a!r} -> {b!r}"
    if isinstance(a, list | tuple) and a and isinstance(a[0], tuple):
        out = [_difference(list(x), list(y)) for x, y in zip(a, b, strict=False)]
        return out + ([f"{len(a)} -> {len(b)} records"] if len(a) != len(b) else [])
    if isinstance(a, list | tuple) and a and isinstance(a[0], str):
        return [_difference(x, y) for x, y in zip(a, b, strict=False)]
    x, y = np.asarray(a), np.asarray(b)
    if x.shape != y.shape:
        return f"shape {x.shape} -> {y.shape}"
    return float(np.abs(x - y).max(initial=0.0))


def compare(old: str, new: str) -> None:
    with open(old, "rb") as fa, open(new, "rb") as fb:
        a, b = pickle.load(fa), pickle.load(fb)  # noqa: S301 - files this script wrote
    for key in a:
        print(f"{key}: {_difference(a[key], b[key])}")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "record":
        record(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
