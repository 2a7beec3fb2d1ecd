"""bundleimpact against Drake on the passive walkers in one run; each simulation against its pinocchio calls.

For the compass gait (3 deg slope) and the rimless wheel (0.08 rad), 50 strides from the limit
cycle: bundleimpact's ``Walker.walk`` (RK45 and DOP853 at several tolerances) and Drake's C++
``CompassGait`` / ``RimlessWheel`` (RK5 and RK3 at several accuracies, run by
``benchmarks/drake_reference.py`` in a Python >= 3.12 environment with Drake), interleaved,
minimum of ``--repeats``. Each run's stride-period error is its largest deviation from a tight
reference of the same simulator (rtol = atol = 1e-13, Drake accuracy 1e-13); at each target
error the cheapest run of each simulator that reaches it is compared (the ratio at matched
accuracy). Times are CPU times of the process (``time.process_time``), so that other work on a
shared machine inflates them less than wall time would. Then the cost of a simulation against the
bare pinocchio calls it made: every pinocchio function call of one run is recorded and replayed in
a bare Python loop, for the two walkers (one stride) and a 1 s drop of talos onto its feet
(flat contacts at the strikes). ``--backend`` picks the step arithmetic (`SimulationOptions.backend`:
"auto" is numba where installed); the compass gait's stride is also timed on the numpy reference. Last, the
floor of any Python-driven Runge-Kutta step (`stage_floor`): one DOP853 step of each walker's stance made by
a bare Python loop of its stage's pinocchio calls and stage arithmetic, against those calls alone and
against `Flow.step`, and the same for an RK45 step of talos standing on both soles under the drop's PD control
(`talos_floor`).

    python benchmarks/bench_drake.py --drake-python /work/drake-venv/bin/python
    (or BUNDLEIMPACT_DRAKE_PYTHON=/work/drake-venv/bin/python python benchmarks/bench_drake.py)

Without Drake the comparison is skipped with one line and the pinocchio ratios are printed alone.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import bundleimpact as bi
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid._kernels import BACKENDS, resolve_backend
from bundleimpact.hybrid.options import GAIT_OPTIONS

SLOPES = {"compass_gait": math.radians(3.0), "rimless_wheel": 0.08}
OURS = [("RK45", 1e-5), ("RK45", 1e-6), ("RK45", 1e-7), ("RK45", 1e-8), ("RK45", 1e-10)] + [
    ("DOP853", 10.0**-k) for k in range(5, 13)]
DRAKE_ACCURACIES = [10.0**-k for k in range(4, 13)]  # every decade, as ours: the cheapest of each that reaches a target
TARGETS = [1e-6, 1e-10, 1e-12]
REFERENCE_TOL = 1e-13


# ------------------------------------------------------------------ ours
def walker_for(name: str, method: str, tol: float, backend: str | None = None) -> tuple[Walker, np.ndarray]:
    """The walker at (method, tol) and its fixed point (found once per walker at the gait tolerance)."""
    robot = bi.load(name)
    if name not in _FIXED:
        _FIXED[name] = bi.gait.find_limit_cycle(robot, slope=SLOPES[name]).fixed_point
    options = GAIT_OPTIONS.replace(rtol=tol, atol=tol, method=method, backend=backend or BACKEND[0])
    return Walker(robot, SLOPES[name], options=options), _FIXED[name]


BACKEND = ["auto"]
"""The step arithmetic of every run (``--backend``)."""


_FIXED: dict[str, np.ndarray] = {}


def ours(name: str, method: str, tol: float, strides: int) -> dict:
    """One timed walk: wall time [s], strike times [s] (the start, t = 0, is just after a strike), calls."""
    walker, x = walker_for(name, method, tol)
    start = time.process_time()
    run = walker.walk(x, steps=strides)
    elapsed = time.process_time() - start
    strikes = [e.time for e in run.impacts]
    return {"time": elapsed, "periods": np.diff([0.0, *strikes]).tolist(), "evaluations": run.aba_calls}


# ------------------------------------------------------------------ Drake
def drake(python: str, strides: int, accuracies: list[float], integrators: list[str]) -> dict:
    """One run of benchmarks/drake_reference.py (each configuration once) in the Drake environment."""
    script = Path(__file__).with_name("drake_reference.py")
    cmd = [python, str(script), "--strides", str(strides + 1), "--repeats", "1", "--accuracies",
           *map(str, accuracies), "--integrators", *integrators, "--compass-slope", repr(SLOPES["compass_gait"]),
           "--wheel-slope", repr(SLOPES["rimless_wheel"])]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, check=True)
    return json.loads(out.stdout)


def drake_python(arg: str | None) -> str | None:
    """The Drake environment's Python, or None (with the reason printed) where there is none."""
    path = arg or os.environ.get("BUNDLEIMPACT_DRAKE_PYTHON")
    if not path:
        print("Drake comparison skipped: no Drake Python given (--drake-python or BUNDLEIMPACT_DRAKE_PYTHON)")
        return None
    probe = subprocess.run([path, "-c", "import pydrake.examples"], capture_output=True, text=True)
    if probe.returncode != 0:
        print(f"Drake comparison skipped: {path} cannot import pydrake ({probe.stderr.strip().splitlines()[-1:]})")
        return None
    return path


# ------------------------------------------------------------------ pinocchio calls
class Recorder:
    """Records every call of a pinocchio module function (function, arguments) while active."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self._saved: dict[str, object] = {}

    def __enter__(self) -> Recorder:
        for name in dir(pin):
            f = getattr(pin, name)
            if callable(f) and type(f).__name__ == "function" and not isinstance(f, type) and name[0].islower():
                self._saved[name] = f
                setattr(pin, name, self._wrap(f))
        return self

    def _wrap(self, f):  # noqa: ANN202
        calls = self.calls

        def wrapped(*args, **kwargs):  # noqa: ANN202
            calls.append((f, args, kwargs))
            return f(*args, **kwargs)

        return wrapped

    def __exit__(self, *exc: object) -> None:
        for name, f in self._saved.items():
            setattr(pin, name, f)

    def replay(self, repeats: int = 5) -> float:
        """The minimum over ``repeats`` of the time [s] to make the recorded calls again, in a bare loop."""
        best = math.inf
        for _ in range(repeats):
            start = time.process_time()
            for f, args, kwargs in self.calls:
                f(*args, **kwargs)
            best = min(best, time.process_time() - start)
        return best


def pinocchio_ratio(simulate, repeats: int = 5) -> tuple[float, float, int]:  # noqa: ANN001
    """(time of one simulation [s], time of its pinocchio calls replayed [s], their number)."""
    simulate()  # warm up
    with Recorder() as rec:
        simulate()
    best = min(_timed(simulate) for _ in range(repeats))
    return best, rec.replay(repeats), len(rec.calls)


def _timed(f) -> float:  # noqa: ANN001
    start = time.process_time()
    f()
    return time.process_time() - start


def talos_drop(method: str, tol: float, backend: str | None = None, spent: list[float] | None = None):  # noqa: ANN201
    """A 1 s drop of talos from 2 cm onto its soles (flat contacts made at the strikes), joints held by PD;
    ``spent`` (a one-element list): the time [s] of the PD control's own calls is added to it."""
    robot = bi.load("talos")
    feet = ["left_sole_link", "right_sole_link"]
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in feet]
    q = np.array(robot.q0)
    q[2] += 0.02 - min(g.value(q) for g in guards)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "flat")]) for g in guards]
    posture = np.array(robot.q0)

    def hold(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = np.zeros(robot.model.nv)
        tau[6:] = 400.0 * (posture[7:] - q[7:]) - 40.0 * v[6:]
        return tau

    if spent is not None:
        plain = hold

        def hold(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # type: ignore[no-redef]
            start = time.perf_counter()
            tau = plain(t, q, v)
            spent[0] += time.perf_counter() - start
            return tau

    options = bi.SimulationOptions(rtol=tol, atol=tol, method=method, max_step=0.01, backend=backend or BACKEND[0])
    return lambda: bi.simulate(robot, q, np.zeros(robot.model.nv), t_final=1.0, guards=resets, control=hold,
                               options=options)


def control_share(repeats: int = 3) -> str:
    """The talos drop's PD control (the benchmark's own Python function, called at every dynamics evaluation):
    its time in the run, against the run's pinocchio calls, as one line."""
    sim = talos_drop("RK45", 1e-8)
    total, bare, _ = pinocchio_ratio(sim, repeats)
    spent = [math.inf]
    for _ in range(repeats):
        acc = [0.0]
        talos_drop("RK45", 1e-8, spent=acc)()
        spent[0] = min(spent[0], acc[0])
    return (f"of the talos drop, its PD control (a Python function of the benchmark) takes {spent[0] * 1e3:.1f} ms, "
            f"{spent[0] / bare:.2f}x the pinocchio calls alone; without it the run costs "
            f"{(total - spent[0]) / bare:.2f}x them")


# ------------------------------------------------------------------ the floor of a Python-driven step
def stage_floor(name: str, steps: int = 200, repeats: int = 5) -> dict[str, float]:
    """What any Runge-Kutta step driven from Python costs over its pinocchio calls, on a walker's stance.

    Three loops over ``steps`` DOP853 steps of 12 stages from a stance state (min of ``repeats``, CPU time):
    ``pinocchio``: the stage's pinocchio calls alone, the ones `Flow.step` makes (constraintDynamics where the
    contact takes it in one call; else computeAllTerms, the frame Jacobian and drift, and forwardDynamics, or for a
    KKT stance the compiled KKT solve); ``bare``: a bare Python loop that makes those
    calls and the stage arithmetic (one product per stage for the stage state, the error norm and dense output by
    the compiled kernel), nothing else; ``flow``: `Flow.step` itself. Times per step [s].
    """
    from bundleimpact.gait._pinned import PinnedFlow
    from bundleimpact.hybrid import _kernels
    from bundleimpact.hybrid._flow import _E3, _E5, _PAIRS, Flow

    walker, x = walker_for(name, "DOP853", 1e-10)
    robot, model = walker.robot, walker.robot.model
    flow = Flow(robot, None, "DOP853", BACKEND[0]) if walker.split is None else \
        PinnedFlow(robot, walker.split, None, "DOP853", BACKEND[0])
    q, v = walker.lift(x)
    flow.set_contacts([walker.contacts[walker.spec.feet[0]]], q)
    a = flow.acceleration(0.0, q, v)
    h, tol = 0.05, 1e-10
    data, nv = model.createData(), model.nv
    fid, take = flow._single  # type: ignore[misc]
    lwa, zero = pin.LOCAL_WORLD_ALIGNED, np.zeros(nv)
    pair = _PAIRS["DOP853"]
    P0, P1, P2 = pair.second_order
    coef = P0 + h * P1 + h * h * P2
    n = len(pair.c)
    kkt = _kernels.kkt_kernel(flow.backend) if walker.split is not None else None
    _, finish = _kernels.kernels(flow.backend)
    F = np.zeros((n, 2))
    rigid = flow._rigid if kkt is None else None  # the one call `Flow.step` makes where it has one
    rigid_data = model.createData()
    if rigid is not None:
        pin.initConstraintDynamics(model, rigid_data, *rigid)

    def stage_calls(qi: np.ndarray, vi: np.ndarray, out: np.ndarray, i: int) -> None:
        if rigid is not None:
            out[:] = pin.constraintDynamics(model, rigid_data, qi, vi, zero, *rigid, flow._prox)
            F[i] = rigid_data.lambda_c[take]
            return
        pin.computeAllTerms(model, data, qi, vi)
        J = pin.getFrameJacobian(model, data, fid, lwa).reshape(6, -1)[take]
        gamma = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector[take]
        if kkt is not None:
            kkt(data.M, data.nle, J, gamma, out, F[i])
        else:
            out[:] = pin.forwardDynamics(model, data, zero, J, gamma, 0.0)

    def pinocchio_only() -> None:
        out = np.empty(nv)
        for _ in range(steps):
            for i in range(1, n):
                stage_calls(q, v, out, i)

    def bare() -> None:
        K, dense = np.empty((n, 2 * nv)), np.empty((7, 2 * nv))
        for _ in range(steps):
            acc = np.zeros((n + 2, nv))
            acc[0], acc[1], acc[2] = q, v, a
            for i in range(1, n):
                y = coef[i].dot(acc)
                stage_calls(y[0], y[1], acc[i + 2], i)
            K[:, nv:] = acc[2:]
            K[:, :nv] = (h * pair.A).dot(acc[2:]) + v
            finish(h, K, _E5, _E3, y[0] - q, v, a, K[n - 1, :nv], y[1], K[n - 1, nv:], tol, tol, dense)

    def flow_step() -> None:
        for _ in range(steps):
            flow.step(0.0, q, v, a, h, tol, tol)

    best = {"pinocchio": math.inf, "bare": math.inf, "flow": math.inf}
    loops = {"pinocchio": pinocchio_only, "bare": bare, "flow": flow_step}
    for _ in range(repeats):
        for key, loop in loops.items():
            best[key] = min(best[key], _timed(loop) / steps)
    return best


def talos_floor(steps: int = 200, repeats: int = 5) -> dict[str, float]:
    """`stage_floor` for the talos drop's stance: RK45 steps (6 stages) with both soles flat on the floor, the
    joints held by the drop's PD control, per step [s] (min of ``repeats``, CPU time).

    ``pinocchio``: each stage's pinocchio calls alone (``integrate`` of the stage's increment, ``constraintDynamics``
    of the two soles, ``dDifference`` for the stage's rate); ``control``: the PD control's own calls; ``bare``: a
    bare Python loop making the calls, the control and the stage arithmetic (one product per stage, the error norm by
    the compiled kernel), nothing else; ``flow``: `Flow.step` itself.
    """
    from bundleimpact.hybrid import _kernels
    from bundleimpact.hybrid._flow import _E_ARR, _PAIRS, Flow

    robot = bi.load("talos")
    model, nv = robot.model, robot.model.nv
    feet = ["left_sole_link", "right_sole_link"]
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in feet]
    q = np.array(robot.q0)
    q[2] -= min(g.value(q) for g in guards)  # standing on the floor
    v = np.zeros(nv)
    posture = np.array(robot.q0)

    def hold(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # talos_drop's control
        tau = np.zeros(nv)
        tau[6:] = 400.0 * (posture[7:] - q[7:]) - 40.0 * v[6:]
        return tau

    flow = Flow(robot, hold, "RK45", BACKEND[0])
    flow.set_contacts([bi.Contact(robot, f, "flat") for f in feet], q)
    a = flow.acceleration(0.0, q, v)
    h, tol = 1e-3, 1e-8
    pair = _PAIRS["RK45"]
    n, hA = len(pair.c), h * pair.A
    rigid_data = model.createData()
    pin.initConstraintDynamics(model, rigid_data, *flow._rigid)
    rk45, _ = _kernels.kernels(flow.backend)
    dd = np.zeros(nv)

    def pinocchio_only() -> None:
        for _ in range(steps):
            for _i in range(1, n):
                qi = pin.integrate(model, q, dd)
                pin.constraintDynamics(model, rigid_data, qi, v, a, *flow._rigid, flow._prox)
                pin.dDifference(model, q, qi, pin.ARG1)

    def control_only() -> None:
        for _ in range(steps):
            for _i in range(1, n):
                hold(0.0, q, v)

    def bare() -> None:
        K = np.empty((n, 2 * nv))
        for _ in range(steps):
            K[0, :nv], K[0, nv:] = v, a
            for i in range(1, n):
                incr = hA[i, :i].dot(K[:i])
                step, vi = incr[:nv], v + incr[nv:]
                qi = pin.integrate(model, q, step)
                K[i, nv:] = pin.constraintDynamics(model, rigid_data, qi, vi, hold(0.0, qi, vi), *flow._rigid,
                                                   flow._prox)
                K[i, :nv] = pin.dDifference(model, q, qi, pin.ARG1).dot(vi)
            rk45(h, K, _E_ARR, step, v, vi, tol, tol)

    def flow_step() -> None:
        for _ in range(steps):
            flow.step(0.0, q, v, a, h, tol, tol)

    best = {"pinocchio": math.inf, "control": math.inf, "bare": math.inf, "flow": math.inf}
    loops = {"pinocchio": pinocchio_only, "control": control_only, "bare": bare, "flow": flow_step}
    for _ in range(repeats):
        for key, loop in loops.items():
            best[key] = min(best[key], _timed(loop) / steps)
    return best


def stride_split(name: str, repeats: int = 5) -> tuple[float, float, int]:
    """(a stride's time [s], the part of it spent in `Flow.step` [s], its Flow.step calls): DOP853 1e-10, the
    fastest of ``repeats``, each call of Flow.step timed (CPU time) inside the stride; the rest is the event loop
    (guards sampled and located, contact forces watched, projections, the strike)."""
    from bundleimpact.hybrid._flow import Flow

    walker, x = walker_for(name, "DOP853", 1e-10)
    step = Flow.step
    spent = [0.0, 0]

    def timed_step(self, *args):  # noqa: ANN001, ANN002, ANN202
        start = time.process_time()
        out = step(self, *args)
        spent[0] += time.process_time() - start
        spent[1] += 1
        return out

    best = (math.inf, 0.0, 0)
    Flow.step = timed_step  # type: ignore[method-assign]
    try:
        walker.return_map(x)
        for _ in range(repeats):
            spent[:] = [0.0, 0]
            total = _timed(lambda: walker.return_map(x))
            if total < best[0]:
                best = (total, spent[0], int(spent[1]))
    finally:
        Flow.step = step  # type: ignore[method-assign]
    return best


# ------------------------------------------------------------------ report
def error(periods: list[float], reference: list[float]) -> float:
    n = min(len(periods), len(reference))
    return float(np.max(np.abs(np.array(periods[:n]) - np.array(reference[:n]))))


def main(strides: int, repeats: int, python: str | None, integrators: list[str]) -> None:
    print(f"machine : {platform.platform()} | {platform.machine()} | Python {platform.python_version()} | "
          f"{os.cpu_count()} cores | load {os.getloadavg()[0]:.2f}")
    print(f"versions: numpy {np.__version__} | pinocchio {pin.__version__} | bundleimpact {bi.__version__}")
    print(f"backend : {BACKEND[0]} -> {resolve_backend(BACKEND[0])} (SimulationOptions.backend)")
    walkers = list(SLOPES)
    best: dict[tuple, dict] = {}
    drake_best: dict[tuple, dict] = {}
    for name in walkers:
        walker_for(name, "RK45", 1e-10)  # find the fixed points before timing
    for r in range(repeats):
        if python is not None:
            out = drake(python, strides, DRAKE_ACCURACIES + ([REFERENCE_TOL] if r == 0 else []), integrators)
            for run in out["runs"]:
                key = (run["walker"], run["integrator"], run["accuracy"])
                run["periods"] = np.diff(run["strikes"]).tolist()
                if key not in drake_best or run["time"] < drake_best[key]["time"]:
                    drake_best[key] = run
        for name in walkers:
            for method, tol in OURS + ([("DOP853", REFERENCE_TOL)] if r == 0 else []):
                run = ours(name, method, tol, strides)
                key = (name, method, tol)
                if key not in best or run["time"] < best[key]["time"]:
                    best[key] = run
    for name in walkers:
        ref = best[(name, "DOP853", REFERENCE_TOL)]["periods"]
        print(f"\n{name}, {strides} strides from the limit cycle (period {np.mean(ref):.9f} s), min of {repeats}")
        print(f"  {'simulator':<22} {'tolerance':>9} {'time [s]':>10} {'evals':>8} {'period error [s]':>17}")
        rows = []
        for method, tol in OURS:
            run = best[(name, method, tol)]
            rows.append(("bundleimpact " + method, tol, run["time"], run["evaluations"], error(run["periods"], ref)))
        if drake_best:
            dref = drake_best[(name, "RK5", REFERENCE_TOL)]["periods"]
            for integ in integrators:
                for acc in DRAKE_ACCURACIES:
                    run = drake_best[(name, integ, acc)]
                    rows.append(("Drake " + integ, acc, run["time"], run["evaluations"], error(run["periods"], dref)))
        for row in rows:
            print(f"  {row[0]:<22} {row[1]:9.0e} {row[2]:10.4f} {row[3]:8d} {row[4]:17.2e}")
        if not drake_best:
            continue
        for target in TARGETS:
            def cheapest(prefix: str, target: float = target, rows: list = rows) -> tuple | None:
                ok = [row for row in rows if row[0].startswith(prefix) and row[4] <= target]
                return min(ok, key=lambda row: row[2]) if ok else None

            mine, rk5 = cheapest("bundleimpact"), cheapest("Drake RK5")
            if mine is None or rk5 is None:
                print(f"  period error <= {target:.0e}: not reached by "
                      + ("bundleimpact" if mine is None else "Drake RK5"))
                continue
            aim = 2.0 if target >= 1e-6 else 3.0
            ratio = mine[2] / rk5[2]
            print(f"  period error <= {target:.0e}: bundleimpact {mine[0][13:]} {mine[1]:.0e} {mine[2]:.4f} s, "
                  f"Drake RK5 {rk5[1]:.0e} {rk5[2]:.4f} s: {ratio:.2f}x "
                  + ("" if target < 1e-10 else f"{'PASS' if ratio <= aim else 'MISS'} (aim <= {aim:g})"))
    print("\ncost of a simulation against the bare pinocchio calls it made (recorded, replayed in a bare loop)")
    cases = []
    for name in walkers:
        walker, x = walker_for(name, "DOP853", 1e-10)
        cases.append((f"{name} stride, DOP853 1e-10", lambda w=walker, x=x: w.return_map(x), 1.5))
        walker, x = walker_for(name, "RK45", 1e-10)
        cases.append((f"{name} stride, RK45 1e-10", lambda w=walker, x=x: w.return_map(x), 1.5))
    walker, x = walker_for("compass_gait", "DOP853", 1e-10, "python")
    cases.append(("compass_gait stride, DOP853 1e-10, numpy", lambda w=walker, x=x: w.return_map(x), 1.5))
    cases.append(("talos 1 s drop, RK45 1e-8", talos_drop("RK45", 1e-8), 1.3))
    for label, sim, aim in cases:
        total, bare, n = pinocchio_ratio(sim, repeats)
        ratio = total / bare
        print(f"  {label:<40} {total * 1e3:9.2f} ms  pinocchio {bare * 1e3:8.2f} ms ({n} calls)  {ratio:5.2f}x  "
              f"{'PASS' if ratio <= aim else 'MISS'} (aim <= {aim:g})")
    print("  " + control_share(repeats))
    print("\nthe floor of a Python-driven step: one DOP853 step (12 stages) of the stance, per step (talos: RK45) "
          "(stage_floor: the stage's pinocchio calls alone, a bare Python loop making them with the stage "
          "arithmetic, Flow.step)")
    for name in walkers:
        f = stage_floor(name)
        print(f"  {name:<14} pinocchio {f['pinocchio'] * 1e6:7.1f} us  bare Python loop {f['bare'] * 1e6:7.1f} us "
              f"({f['bare'] / f['pinocchio']:4.2f}x)  Flow.step {f['flow'] * 1e6:7.1f} us "
              f"({f['flow'] / f['pinocchio']:4.2f}x)")
    f = talos_floor()
    print(f"  {'talos (RK45)':<14} pinocchio {f['pinocchio'] * 1e6:7.1f} us  "
          f"its PD control {f['control'] * 1e6:5.1f} us "
          f"({f['control'] / f['pinocchio']:4.2f}x)  bare Python loop {f['bare'] * 1e6:7.1f} us "
          f"({f['bare'] / f['pinocchio']:4.2f}x)  Flow.step {f['flow'] * 1e6:7.1f} us "
          f"({f['flow'] / f['pinocchio']:4.2f}x)")
    print("\nwhere a stride's time goes (DOP853 1e-10, Flow.step timed inside the stride)")
    for name in walkers:
        total, stepping, calls = stride_split(name)
        print(f"  {name:<14} stride {total * 1e3:6.2f} ms: Flow.step {stepping * 1e3:6.2f} ms ({calls} steps, "
              f"{stepping / total:4.0%}), the event loop around it {(total - stepping) * 1e3:6.2f} ms "
              f"({1 - stepping / total:4.0%})")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--drake-python", default=None, help="Python of an environment with Drake (>= 3.12)")
    parser.add_argument("--integrators", nargs="+", default=["RK5", "RK3"])
    parser.add_argument("--backend", default="auto", choices=list(BACKENDS))
    parser.add_argument("--only", choices=["talos"], help="only the talos drop against its pinocchio calls")
    args = parser.parse_args()
    BACKEND[0] = args.backend
    if args.only == "talos":
        total, bare, n = pinocchio_ratio(talos_drop("RK45", 1e-8), args.repeats)
        print(f"talos 1 s drop, RK45 1e-8 ({args.backend}): {total * 1e3:.2f} ms, pinocchio {bare * 1e3:.2f} ms "
              f"({n} calls): {total / bare:.2f}x (aim <= 1.3)")
        print(control_share(args.repeats))
        f = talos_floor(repeats=args.repeats)
        print(f"the floor of its stance step (RK45, per step): pinocchio {f['pinocchio'] * 1e6:.1f} us, its PD control "
              f"{f['control'] * 1e6:.1f} us ({f['control'] / f['pinocchio']:.2f}x), a bare Python loop of both "
              f"{f['bare'] * 1e6:.1f} us ({f['bare'] / f['pinocchio']:.2f}x), Flow.step {f['flow'] * 1e6:.1f} us "
              f"({f['flow'] / f['pinocchio']:.2f}x)")
        sys.exit(0)
    main(args.strides, args.repeats, drake_python(args.drake_python), args.integrators)
    sys.exit(0)
