"""Per-call cost of the mechanical connection against pinocchio's crba, side by side in one run.

Times, on one robot (default talos), a bare ``pin.crba`` loop (the baseline),
``pin.ccrba``, ``pin.computeCentroidalMap`` and the `Bundle` methods of the SE(3)
and SE(2) free-flyer groups, plus a `JointGroup` bundle on pendulum_cart (whose
ratio is to pendulum_cart's own crba). Bundles are built outside the timed region.

Statistic: the cases are timed in interleaved rounds; in each round each case
gets ``--repeat`` timeit repeats of ``number`` calls (``number`` calibrated to
about ``--target-ms`` per repeat). The per-call time is the MIN over rounds of
the MEDIAN over repeats; the ratio divides it by the same statistic of crba.

Targets: se3 ``connection(q, v)`` and se2 ``connection_form(q)`` <= 1.5 x crba.

    /work/venv/bin/python benchmarks/bench_connection.py [--repeat 40] [--rounds 15] [--robot talos]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import timeit
import warnings

import numpy as np
import pinocchio as pin

import bundleimpact as bi

TARGET = 1.5


def _state(robot: bi.Robot, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    q = np.array(robot.q0, dtype=float)  # writable copy of the reference pose
    return q, np.random.default_rng(seed).standard_normal(robot.model.nv)


def build_cases(robot_name: str) -> tuple[list[tuple[str, object, str, bool]], str]:
    """(label, zero-arg callable, baseline label, is a target) for every case, and a robot summary."""
    r = bi.load(robot_name)
    m, d = r.model, r.model.createData()
    q, v = _state(r)
    pc = bi.load("pendulum_cart")
    pm, pd = pc.model, pc.model.createData()
    pq, pv = _state(pc)
    with warnings.catch_warnings():  # se3 breaks the potential energy (gravity): expected here
        warnings.simplefilter("ignore", bi.NotASymmetryWarning)
        b3 = bi.Bundle(r, bi.FreeFlyerGroup(r, "se3"))
        b2 = bi.Bundle(r, bi.FreeFlyerGroup(r, "se2"))
        bj = bi.Bundle(pc, bi.JointGroup(pc, ["x"]))
    base, pbase = "pin.crba (baseline)", "pin.crba pendulum_cart (baseline)"
    cases = [
        (base, lambda: pin.crba(m, d, q), base, False),
        ("pin.ccrba(q, v)", lambda: pin.ccrba(m, d, q, v), base, False),
        ("pin.computeCentroidalMap(q)", lambda: pin.computeCentroidalMap(m, d, q), base, False),
        ("se3 connection(q, v)", lambda: b3.connection(q, v), base, True),
        ("se3 momentum(q, v)", lambda: b3.momentum(q, v), base, False),
        ("se3 locked_inertia(q)", lambda: b3.locked_inertia(q), base, False),
        ("se2 connection_form(q)", lambda: b2.connection_form(q), base, True),
        ("se2 connection(q, v)", lambda: b2.connection(q, v), base, False),
        (pbase, lambda: pin.crba(pm, pd, pq), pbase, False),
        ("pendulum_cart JointGroup[x] connection", lambda: bj.connection(pq, pv), pbase, False),
    ]
    summary = f"{r.name} (nq={m.nq}, nv={m.nv}, root {r.root}); pendulum_cart (nq={pm.nq}, nv={pm.nv})"
    return cases, summary


def calibrate(fn, target_s: float) -> int:
    """Number of calls per repeat so that one repeat lasts about ``target_s``."""
    timer, n = timeit.Timer(fn), 1
    while (t := timer.timeit(n)) < target_s / 10:
        n *= 10
    return max(1, round(n * target_s / max(t, 1e-9)))


def run(robot_name: str, repeat: int, rounds: int, target_ms: float) -> None:
    print(f"machine : {platform.platform()} | {platform.machine()} | {os.cpu_count()} cpus | "
          f"Python {platform.python_version()}")
    print(f"versions: numpy {np.__version__} | pinocchio {pin.__version__} | bundleimpact {bi.__version__}")
    cases, summary = build_cases(robot_name)
    print(f"robots  : {summary}; q = reference pose, v ~ N(0, 1) seed 0")
    for _, fn, _, _ in cases:  # warm up; also fail early
        fn()
    numbers = [calibrate(fn, target_ms / 1e3) for _, fn, _, _ in cases]
    medians: list[list[float]] = [[] for _ in cases]
    for _ in range(rounds):  # interleaved so every case sees the same machine state
        for i, (_, fn, _, _) in enumerate(cases):
            ts = timeit.Timer(fn).repeat(repeat=repeat, number=numbers[i])
            medians[i].append(statistics.median(ts) / numbers[i] * 1e6)
    best = {label: min(meds) for (label, *_), meds in zip(cases, medians, strict=False)}
    by_label = {label: meds for (label, *_), meds in zip(cases, medians, strict=False)}
    print(f"stat    : per call = MIN over {rounds} rounds of the MEDIAN of {repeat} timeit repeats "
          f"(~{target_ms:g} ms each); ratio = that / same stat of pin.crba on the same robot")
    print("          per round = the ratio within each round: its median and [min, max] over the rounds show the noise")
    print()
    print(f"{'case':<40} {'us/call':>9} {'spread':>8} {'x crba':>7} {'per round':>20}  target")
    for (label, _, baseline, is_target), meds in zip(cases, medians, strict=False):
        ratio = best[label] / best[baseline]
        mark = (f"{'PASS' if ratio <= TARGET else 'MISS'} (<= {TARGET:g})") if is_target else ""
        spread = f"{(max(meds) / min(meds) - 1) * 100:.0f}%"  # how far the rounds disagree
        per_round = [m / b for m, b in zip(meds, by_label[baseline], strict=True)]
        rounds_text = f"{statistics.median(per_round):.2f} [{min(per_round):.2f}, {max(per_round):.2f}]"
        print(f"{label:<40} {best[label]:9.2f} {spread:>8} {ratio:7.2f} {rounds_text:>20}  {mark}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="talos", help="free-flyer robot name for bundleimpact.load (default talos)")
    p.add_argument("--repeat", type=int, default=40, help="timeit repeats per case per round (default 40)")
    p.add_argument("--rounds", type=int, default=15,
                   help="interleaved rounds; more rounds ride out load bursts (default 15)")
    p.add_argument("--target-ms", type=float, default=1.0, help="duration of one repeat in ms (default 1)")
    a = p.parse_args()
    run(a.robot, a.repeat, a.rounds, a.target_ms)


if __name__ == "__main__":
    main()
