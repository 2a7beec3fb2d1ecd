"""Speed of the legged scenarios: cost per simulated second against the pinocchio calls the run made.

For each scenario (a 3 s anymal stand, the 4 s solo12 trot and bolt's 2 s stand by default) prints the CPU time, the
cost per simulated second, the dynamics evaluations the run made (`SimulationResult.aba_calls`:
one constrained-dynamics or ABA call each, with the control), and the ratio of the CPU time to
those calls priced at a bare pinocchio loop measured in the same run (the constrained dynamics on the
four feet: forwardKinematics, computeAllTerms, four frame Jacobians and drifts, forwardDynamics).
The ratio is the whole hybrid layer's overhead (integrator, events, control, projection) over the
physics; a second ratio also prices the control (for the balance QP: one quadprog solve a call). Times are
CPU times of the process (``time.process_time``), so that other work on a shared machine inflates them less
than wall time would.

    python benchmarks/bench_legged.py
    python benchmarks/bench_legged.py --scenario anymal_stand --t-final 3
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
import timeit

import numpy as np
import pinocchio as pin

import bundleimpact as bi


def bare_constrained(robot: bi.Robot, feet: tuple[str, ...], kind: str) -> float:
    """Median time [us] of one constrained dynamics evaluation on ``feet`` at q0, in a bare pinocchio loop."""
    model, data = robot.model, robot.model.createData()
    q, v, zero = np.array(robot.q0), np.full(model.nv, 0.1), np.zeros(model.nv)
    ids, rows = [robot.frame_id(f) for f in feet], slice(0, 6 if kind == "flat" else 3)

    def call() -> None:
        pin.forwardKinematics(model, data, q, v, zero)
        gamma = np.concatenate([pin.getFrameClassicalAcceleration(model, data, i, pin.LOCAL_WORLD_ALIGNED).vector[rows]
                                for i in ids])
        pin.computeAllTerms(model, data, q, v)
        J = np.vstack([pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[rows] for i in ids])
        pin.forwardDynamics(model, data, zero, J, gamma, 0.0)

    return 1e6 * statistics.median(timeit.repeat(call, number=200, repeat=7, timer=time.process_time)) / 200


def controller_cost(robot: bi.Robot, scenario: bi.legged.Scenario) -> float:
    """Median time [us] of one call of the scenario's control at its pose with every foot held, v = 0.1."""
    control = scenario.controller(robot, scenario.feet)
    q = np.array(robot.q0 if scenario.pose is None else scenario.pose(robot, scenario.feet))
    v, feet = np.full(robot.model.nv, 0.1), tuple(scenario.feet)
    return 1e6 * statistics.median(timeit.repeat(lambda: control(1.0, q, v, feet), number=100, repeat=7,
                                                 timer=time.process_time)) / 100


def main(names: list[str], t_final: float | None) -> None:
    print(f"python {platform.python_version()}, pinocchio {pin.__version__}, {platform.machine()}")
    for name in names:
        scenario = bi.legged.SCENARIOS[name]
        start = time.process_time()
        run = bi.legged.run_scenario(name, t_final=t_final)
        wall = time.process_time() - start
        result = run.result
        simulated = result.t_final - float(result.t[0])
        bare = bare_constrained(result.robot, scenario.feet, scenario.kind)
        physics = result.aba_calls * bare * 1e-6
        control = controller_cost(result.robot, scenario)
        print(f"{name}: {result.status} at {result.t_final:g} s, {len(result.events)} events, {len(result.steps)} "
              f"steps, {result.aba_calls} dynamics calls")
        print(f"  CPU {wall:.2f} s = {wall / simulated:.2f} s per simulated second; bare pinocchio constrained "
              f"dynamics {bare:.1f} us/call -> {physics:.2f} s for the run's calls; ratio CPU / bare calls "
              f"{wall / physics:.1f}")
        print(f"  the control alone {control:.1f} us/call -> {result.aba_calls * control * 1e-6:.2f} s; ratio CPU / "
              f"(bare calls + control) {wall / (physics + result.aba_calls * control * 1e-6):.1f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", choices=sorted(bi.legged.SCENARIOS),
                        help="scenario (repeatable; default: anymal_stand, solo12_trot, bolt_stand)")
    parser.add_argument("--t-final", type=float, help="simulated time [s] (each scenario's default)")
    args = parser.parse_args()
    main(args.scenario or ["anymal_stand", "solo12_trot", "bolt_stand"], args.t_final)
