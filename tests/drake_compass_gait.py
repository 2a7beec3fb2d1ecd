"""Drake's compass gait as a cross-check of the multipliers: its return map, differenced centrally.

Runs in a Python >= 3.12 environment with Drake (``pip install drake``), never in the package's own, and
writes tests/data/drake_compass_gait.json, which tests/test_sensitivity_reference.py reads:

    /work/drake-venv/bin/python tests/drake_compass_gait.py tests/data/drake_compass_gait.json

Drake's C++ ``CompassGait`` (its own equations of motion, witness function and collision dynamics; the
default parameters are Goswami's, the package's ``compass_gait``) on a slope: the return map takes the
continuous state just after a strike (stance angle, swing angle, their rates; Drake swaps the legs at the
strike) to the state just after the next, read by advancing to the isolated strike time and then by 1e-12 s
(RK5 at accuracy 1e-13). The fixed point by walking 150 strides, then Newton on central differences (step
1e-5); the multipliers are the eigenvalues of that Jacobian (coordinate-free), the strike's zero dropped:
good to the differences' accuracy, ~1e-6.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np
from pydrake.examples import CompassGait
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

ACCURACY, STEP = 1e-13, 1e-5


def _step(system, x: np.ndarray, slope: float) -> tuple[np.ndarray, float]:
    """(state just after the next strike, its time) from the post-strike state x."""
    context = system.CreateDefaultContext()
    context.get_mutable_numeric_parameter(0).set_slope(slope)
    context.get_mutable_continuous_state_vector().SetFromVector(x)
    simulator = Simulator(system, context)
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 0.1)
    simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    simulator.get_mutable_context().SetAccuracy(ACCURACY)
    toe0 = context.get_discrete_state_vector().GetAtIndex(0)
    last = {"time": 0.0, "strike": None}

    def monitor(ctx) -> EventStatus:
        if last["strike"] is None and ctx.get_discrete_state_vector().GetAtIndex(0) != toe0:
            last["strike"] = last["time"]  # the strike isolated at the end of the previous step
            return EventStatus.ReachedTermination(system, "struck")
        last["time"] = ctx.get_time()
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(10.0)
    t = last["strike"]
    context = system.CreateDefaultContext()  # again, stopping at the strike, then just past it
    context.get_mutable_numeric_parameter(0).set_slope(slope)
    context.get_mutable_continuous_state_vector().SetFromVector(x)
    simulator = Simulator(system, context)
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 0.1)
    simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    simulator.get_mutable_context().SetAccuracy(ACCURACY)
    simulator.Initialize()
    simulator.AdvanceTo(t)
    simulator.AdvanceTo(t + 1e-12)
    ctx = simulator.get_context()
    assert ctx.get_discrete_state_vector().GetAtIndex(0) != toe0, "the strike was not applied"
    return ctx.get_continuous_state_vector().CopyToVector(), t


def main(path: str, degrees: float = 3.0) -> None:
    import pydrake

    slope = math.radians(degrees)
    system = CompassGait()
    x = np.array([0.0, 0.0, 0.4, -2.0])  # drake/examples/compass_gait/simulate.cc
    for _ in range(150):
        x, _ = _step(system, x, slope)
    for _ in range(4):
        D = np.column_stack([(_step(system, x + STEP * e, slope)[0] - _step(system, x - STEP * e, slope)[0])
                             / (2 * STEP) for e in np.eye(4)])
        px, period = _step(system, x, slope)
        x = x - np.linalg.solve(D - np.eye(4), px - x)
    px, period = _step(system, x, slope)
    mult = np.linalg.eigvals(D)
    mult = mult[np.argsort(-np.abs(mult))][:3]
    doc = {"drake": getattr(pydrake, "__version__", "1.58.0"), "command": " ".join(sys.argv), "slope_deg": degrees,
           "accuracy": ACCURACY, "fd_step": STEP, "fixed_point": x.tolist(), "residual": float(np.abs(px - x).max()),
           "period": period, "multipliers_re": mult.real.tolist(), "multipliers_im": mult.imag.tolist()}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    print(json.dumps(doc))


if __name__ == "__main__":
    main(sys.argv[1])
