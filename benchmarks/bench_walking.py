"""Speed of the hybrid layer: compass gait strides per second against the pinocchio calls it makes.

Prints, in one run: strides per second at the stated tolerance and pair, dynamics calls per
stride, the cost per call inside the stride, the cost of the same pinocchio calls
in a bare loop (the constrained dynamics of a pinned foot: computeAllTerms, frame
Jacobian and drift, forwardDynamics), of one integrator step (its stage calls), and of
a bare ``pin.aba`` loop; and the stride and the step against the pinocchio calls they
made (recorded and replayed, see benchmarks/bench_drake.py), so the overheads of the
integrator and of the whole hybrid layer are visible. CPU times (``time.process_time``).

    python benchmarks/bench_walking.py --strides 20 --method DOP853 [--backend auto]
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import time
import timeit

import numpy as np
import pinocchio as pin
from bench_drake import pinocchio_ratio  # noqa: E402  (benchmarks/ is the script's folder)

import bundleimpact as bi
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid._flow import Flow
from bundleimpact.hybrid._kernels import BACKENDS
from bundleimpact.hybrid.options import GAIT_OPTIONS


def bare_constrained(robot: bi.Robot, q: np.ndarray, v: np.ndarray, frame: str) -> float:
    """Median time [us] of the pinocchio calls of one constrained dynamics evaluation, in a bare loop."""
    model, data = robot.model, robot.model.createData()
    fid, zero = robot.frame_id(frame), np.zeros(model.nv)

    def call() -> None:
        pin.computeAllTerms(model, data, q, v)  # its forward pass at zero joint acceleration gives the drift
        gamma = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector[0:3:2]
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[0:3:2]
        pin.forwardDynamics(model, data, zero, J, gamma, 0.0)

    return min(timeit.repeat(call, number=2000, repeat=7, timer=time.process_time)) / 2000 * 1e6


def main(strides: int, tol: float, method: str, backend: str = "python") -> None:
    robot = bi.load("compass_gait")
    slope = math.radians(3.0)
    walker = Walker(robot, slope, options=GAIT_OPTIONS.replace(rtol=tol, atol=tol, method=method, backend=backend))
    cycle = bi.gait.find_limit_cycle(robot, slope=slope)
    x = cycle.fixed_point
    walker.return_map(x)  # warm up
    times, calls = [], []
    for _ in range(strides):
        t0 = time.process_time()
        _, run = walker.return_map(x)
        times.append(time.process_time() - t0)
        calls.append(run.aba_calls)
    stride = statistics.median(times)
    per_call = stride / statistics.median(calls) * 1e6
    q, v = walker.lift(x)
    bare = bare_constrained(robot, q, v, "left_foot")
    data = robot.model.createData()
    aba = min(timeit.repeat(lambda: pin.aba(robot.model, data, q, v, np.zeros(robot.model.nv)),
                            number=2000, repeat=7, timer=time.process_time)) / 2000 * 1e6
    print(f"machine : {platform.platform()} | {platform.machine()} | Python {platform.python_version()}")
    print(f"versions: numpy {np.__version__} | pinocchio {pin.__version__} | bundleimpact {bi.__version__}")
    print(f"model   : compass_gait on a 3 deg slope, {method}, rtol = atol = {tol:g}, backend {backend}, median of "
          f"{strides} strides")
    print(f"strides per second             {1.0 / stride:10.1f}   ({stride * 1e3:.2f} ms per stride)")
    print(f"dynamics calls per stride      {statistics.median(calls):10.0f}")
    print(f"cost per call inside a stride  {per_call:10.2f} us")
    print(f"bare pinocchio calls per eval  {bare:10.2f} us   (constrained dynamics, pinned foot)")
    print(f"bare pin.aba loop              {aba:10.2f} us")
    flow = Flow(robot, None, method, backend)
    flow.set_contacts([walker.contacts["left_foot"]], q)
    a = flow.acceleration(0.0, q, v)
    n = flow.pair.stages
    step = min(timeit.repeat(lambda: flow.step(0.0, q, v, a, 0.01, tol, tol), number=500, repeat=7,
                             timer=time.process_time)) / 500 * 1e6
    print(f"one integrator step ({n} calls) {step:10.2f} us   = {step / n:.2f} us per call")
    step_total, step_bare, _ = pinocchio_ratio(lambda: flow.step(0.0, q, v, a, 0.01, tol, tol), repeats=50)
    ratio_flow = step_total / step_bare
    verdict = "PASS" if ratio_flow <= 2.0 else "MISS"
    print(f"integrator step / its pinocchio calls {ratio_flow:6.2f} x   {verdict} (aim <= 2)")
    total, pin_calls, count = pinocchio_ratio(lambda: walker.return_map(x))
    ratio = total / pin_calls
    print(f"whole stride / its pinocchio calls    {ratio:6.2f} x   ({count} calls; events, projection, lift-off "
          f"checks included) {'PASS' if ratio <= 1.5 else 'MISS'} (aim <= 1.5)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=20)
    parser.add_argument("--tol", type=float, default=1e-10)
    parser.add_argument("--method", default="DOP853", choices=["RK45", "DOP853"])
    parser.add_argument("--backend", default="python", choices=list(BACKENDS), help="SimulationOptions.backend")
    args = parser.parse_args()
    main(args.strides, args.tol, args.method, args.backend)
