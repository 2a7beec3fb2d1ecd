"""The walkers' fast paths checked against their references: the KKT kernel (numpy and numba) against the
linear system it solves, the rimless wheel's stance path against `PinnedSystem`, its velocity projection, the
neighbouring-spoke rule and the cached foot positions against the plain computation, and the step control."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact.gait._pinned import MassSplit, PinnedFlow, PinnedSystem
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid import _flow, _kernels
from bundleimpact.hybrid._events import StepControl, next_step
from bundleimpact.hybrid._flow import Flow
from bundleimpact.hybrid.options import GAIT_OPTIONS

AGREE = 1e-13
"""Two summation orders of the same formulas agree to rounding."""

WHEEL_SLOPE = 0.08


@pytest.fixture(scope="module")
def wheel() -> tuple[Walker, np.ndarray]:
    robot = bi.load("rimless_wheel")
    return Walker(robot, WHEEL_SLOPE), bi.gait.find_limit_cycle(robot, slope=WHEEL_SLOPE).fixed_point


def _kkt_reference(M: np.ndarray, nle: np.ndarray, J: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """[a; lambda] from the KKT system with the full symmetric M, written out (no kernel)."""
    nv, m = len(nle), len(gamma)
    full = np.triu(M) + np.triu(M, 1).T
    K = np.block([[full, J.T], [J, np.zeros((m, m))]])
    z = np.linalg.solve(K, np.concatenate([-nle, -gamma]))
    return np.concatenate([z[:nv], -z[nv:]])


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_the_kkt_kernel_solves_the_pinned_stance(backend, rng):
    """Random SPD and singular-but-regular-on-ker-J mass matrices (only the upper triangle is read): the kernel's
    a and lambda satisfy M a + b = J^T lambda and J a = -gamma to 1e-12, and equal the written-out solve."""
    kkt = _kernels.kkt_kernel(backend)
    cases = []
    for nv, m in ((3, 2), (4, 2), (7, 3)):
        A = rng.standard_normal((nv, nv))
        cases.append((A @ A.T + nv * np.eye(nv), rng.standard_normal((m, nv))))
    cases.append((np.diag([1.0, 1.0, 0.0]), np.array([[1.0, 0.0, 0.95], [0.0, 1.0, 0.31]])))  # the point-mass wheel
    for M, J in cases:
        nv, m = M.shape[0], J.shape[0]
        upper = np.triu(M) + np.tril(np.full((nv, nv), 7.0), -1)  # garbage below the diagonal: never read
        nle, gamma = rng.standard_normal(nv), rng.standard_normal(m)
        a, lam = np.full(nv, np.nan), np.full(m, np.nan)
        kkt(upper, nle, J, gamma, a, lam)
        assert_close(M @ a + nle, J.T @ lam, atol=1e-12 * max(1.0, float(np.abs(lam).max())), what="M a + b = J^T l")
        assert_close(J @ a, -gamma, atol=1e-12, what="J a = -gamma")
        assert_close(np.concatenate([a, lam]), _kkt_reference(M, nle, J, gamma), atol=AGREE * 10, what="reference")


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_the_impulse_kernel_is_the_plastic_projection(backend, rng):
    """K [v+; -p] = [M v; 0] from the upper triangle alone: J v+ = 0, M (v+ - v) = J^T p, and v+ equals the
    written-out KKT solve (b = -M v, gamma = 0), on SPD and the point-mass wheel's singular M."""
    impulse = _kernels.impulse_kernel(backend)
    cases = []
    for nv, m in ((3, 2), (5, 2), (7, 3)):
        A = rng.standard_normal((nv, nv))
        cases.append((A @ A.T + nv * np.eye(nv), rng.standard_normal((m, nv))))
    cases.append((np.diag([1.0, 1.0, 0.0]), np.array([[1.0, 0.0, 0.95], [0.0, 1.0, 0.31]])))
    for M, J in cases:
        nv, m = M.shape[0], J.shape[0]
        upper = np.triu(M) + np.tril(np.full((nv, nv), -3.0), -1)  # garbage below the diagonal: never read
        v = rng.standard_normal(nv)
        v_plus, p = np.full(nv, np.nan), np.full(m, np.nan)
        impulse(upper, v, J, v_plus, p)
        assert_close(J @ v_plus, np.zeros(m), atol=1e-13 * max(1.0, float(np.abs(v).max())), what="J v+")
        assert_close(M @ (v_plus - v), J.T @ p, atol=1e-12 * max(1.0, float(np.abs(p).max())), what="M dv = J^T p")
        assert_close(np.concatenate([v_plus, p]), _kkt_reference(M, -M @ v, J, np.zeros(m)), atol=AGREE * 10,
                     what="reference")


def test_the_numba_kkt_kernel_equals_numpys_on_non_contiguous_rows(rng):
    """The frame's rows come as a strided view of pinocchio's 6 x nv Jacobian: both kernels read it alike."""
    M = np.diag([1.0, 1.0, 0.0])
    J6 = rng.standard_normal((6, 3))
    J = J6[0:3:2]
    nle, gamma = rng.standard_normal(3), rng.standard_normal(2)
    out = {}
    for backend in ("python", "numba"):
        a, lam = np.empty(3), np.empty(2)
        _kernels.kkt_kernel(backend)(M, nle, J, gamma, a, lam)
        out[backend] = np.concatenate([a, lam])
    assert_close(out["numba"], out["python"], atol=AGREE * max(1.0, float(np.abs(out["python"]).max())),
                 what="numba against numpy")


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_the_wheels_stance_path_is_pinned_systems_solve(wheel, backend, rng):
    """PinnedFlow on the stance path (one pinocchio pass, the kernel) against `PinnedSystem.solve` at random
    states: the same accelerations and contact forces; and a DOP853 and an RK45 step of it against the generic
    stage loop of `Flow.step` (the stance path switched off) to rounding."""
    walker, x = wheel
    for method in ("DOP853", "RK45"):
        flow = PinnedFlow(walker.robot, walker.split, None, method, backend)
        q, v = walker.lift(x)
        flow.set_contacts([walker.contacts[walker.spec.feet[0]]], q)
        assert flow._fast and flow._kkt is not None
        for _ in range(3):
            qs = q + 0.1 * rng.standard_normal(3)
            vs = v + 0.1 * rng.standard_normal(3)
            a = flow.acceleration(0.0, qs, vs)
            a_ref, lam_ref, _ = flow.system.solve(qs, vs)
            assert_close(a, a_ref, atol=AGREE * 10, what="a")
            assert_close(flow.contact_forces, lam_ref, atol=AGREE * 100, what="lambda")
        a = flow.acceleration(0.0, q, v)
        step, err = flow.step(0.0, q, v, a, 0.05, 1e-10, 1e-10)
        forces = flow.stage_forces.copy()
        flow._fast = False
        ref, err_ref = flow.step(0.0, q, v, a, 0.05, 1e-10, 1e-10)
        assert_close(step.q1, ref.q1, atol=AGREE, what="q1")
        assert_close(step.v1, ref.v1, atol=AGREE, what="v1")
        assert_close(forces[1:], flow.stage_forces[1:], atol=AGREE * 100, what="stage forces")
        assert err == pytest.approx(err_ref, rel=1e-6)


@pytest.mark.parametrize("name", ["rimless_wheel", "compass_gait"])
def test_the_pinned_projection_is_the_plastic_strike_and_leaves_a_held_state_alone(name, rng):
    """On the stance path: a state already on J v = 0 comes back as the same objects (so the last stage is
    reused); one off it gets `PinnedSystem.impact`'s v+ (to rounding), which satisfies J v+ = 0; at a step's end
    the same from the last stage's mass matrix, and a configuration off the contact is put back on it first.
    The compass gait (pinned by a `MassSplit` without light bodies) has a mass matrix that changes with q, so a
    stale one would show."""
    robot = bi.load(name)
    slope = WHEEL_SLOPE if name == "rimless_wheel" else math.radians(3.0)
    walker = Walker(robot, slope)
    split = walker.split if walker.split is not None else MassSplit(robot, ())
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=slope).fixed_point)
    nv = robot.model.nv
    for backend in ("python", "numba"):
        flow = PinnedFlow(robot, split, None, "DOP853", backend)
        flow.set_contacts([walker.contacts[walker.spec.feet[0]]], q)
        assert flow._fast
        q1, v1 = flow.project(q, v)
        assert q1 is q and v1 is v
        v_off = v + 0.05 * rng.standard_normal(nv)
        q2, v2 = flow.project(q, v_off)
        assert q2 is q
        assert_close(v2, flow.system.impact(q, v_off)[0], atol=AGREE * 10, what="v+")
        assert_close(flow.contact_jacobian(q) @ v2, np.zeros(2), atol=1e-13, what="J v+")
        # at a step's end the projection reads the last stage's mass matrix (no CRBA of its own): the same v+
        step, _ = flow.step(0.0, q, v, flow.acceleration(0.0, q, v), 0.05, 1e-10, 1e-10)
        assert flow._terms is step.q1 and flow._at is step.q1
        v_end = step.v1 + 0.05 * rng.standard_normal(nv)
        q3, v3 = flow.project(step.q1, v_end)
        assert q3 is step.q1
        assert_close(v3, flow.system.impact(step.q1, v_end)[0], atol=AGREE * 10, what="v+ from the stage's M")
        # a configuration off the contact: put back on it, then v projected at the new q (its own CRBA)
        q_off = step.q1 + 1e-7 * rng.standard_normal(nv)
        q4, v4 = flow.project(q_off, v_end)
        assert_close(flow.contact_jacobian(q4) @ v4, np.zeros(2), atol=1e-13, what="J v+ at the projected q")
        assert_close(v4, flow.system.impact(q4, v_end)[0], atol=AGREE * 10, what="v+ at the projected q")
        residual = flow.contacts[0].residual(flow.data, flow.anchors[0])
        assert float(np.abs(residual).max()) <= 1e-12


@pytest.mark.parametrize("name", ["compass_gait", "rimless_wheel"])
def test_the_stance_path_does_not_read_uninitialised_rows(name, monkeypatch):
    """A step of the stance path with every np.empty array full of nan (as recycled memory may be) equals the
    step with ordinary memory: the stage product reads only rows that were written."""
    robot = bi.load(name)
    slope = math.radians(3.0) if name == "compass_gait" else WHEEL_SLOPE
    walker = Walker(robot, slope)
    x = bi.gait.find_limit_cycle(robot, slope=slope).fixed_point
    flow = Flow(robot, None, "DOP853") if walker.split is None else PinnedFlow(robot, walker.split, None, "DOP853")
    q, v = walker.lift(x)
    flow.set_contacts([walker.contacts[walker.spec.feet[0]]], q)
    assert flow._fast
    a = flow.acceleration(0.0, q, v)
    ref, _ = flow.step(0.0, q, v, a, 0.05, 1e-10, 1e-10)
    empty = np.empty
    monkeypatch.setattr(_flow.np, "empty", lambda shape, *args, **kw: np.full(shape, np.nan))
    poisoned, err = flow.step(0.0, q, v, a, 0.05, 1e-10, 1e-10)
    monkeypatch.setattr(_flow.np, "empty", empty)
    assert math.isfinite(err)
    assert_close(poisoned.q1, ref.q1, atol=0.0, what="q1")
    assert_close(poisoned.v1, ref.v1, atol=0.0, what="v1")


def test_both_backends_walk_the_same_wheel_stride(wheel):
    """A rimless wheel stride from its limit cycle: the same strike time and P(x) to 1e-13 on both backends."""
    walker, x = wheel
    out = {}
    for backend in ("python", "numba"):
        w = Walker(walker.robot, WHEEL_SLOPE, options=GAIT_OPTIONS.replace(method="DOP853", backend=backend))
        out[backend] = w.return_map(x)
    (p_ref, ref), (p_fast, fast) = out["python"], out["numba"]
    assert len(ref.impacts) == len(fast.impacts) == 1
    assert fast.impacts[0].time == pytest.approx(ref.impacts[0].time, abs=AGREE * 10)
    assert_close(p_fast, p_ref, atol=AGREE * 10, what="P(x)")


# ------------------------------------------------------------------ which spokes may strike
def test_a_wheels_spokes_neighbour_the_ones_beside_them_around_the_hub():
    """The neighbours are the spokes 2 pi / N away on either side (tips on one circle: a convex polygon)."""
    for spokes in (5, 8):
        robot = bi.load("rimless_wheel", spokes=spokes)
        walker = Walker(robot, WHEEL_SLOPE)
        model = robot.model
        assert walker._neighbours is not None
        angle = {f: math.atan2(*model.frames[robot.frame_id(f)].placement.translation[[0, 2]] * [1, -1])
                 for f in walker.spec.feet}
        for f, pair in walker._neighbours.items():
            for g in pair:
                gap = abs(math.remainder(angle[f] - angle[g], 2 * math.pi))
                assert gap == pytest.approx(2 * math.pi / spokes, abs=1e-12)
    assert Walker(bi.load("compass_gait"), 0.05)._neighbours is None


def test_watching_only_the_neighbouring_spokes_changes_no_stride(wheel):
    """Ten strides with the non-neighbouring spokes' guards watched too (the rule off) and without them: the
    same strikes by the same spokes at the same times, the same states (bit for bit: those guards never fire)."""
    walker, x = wheel
    fast = walker.walk(x, steps=10)
    every = Walker(walker.robot, WHEEL_SLOPE)
    every._neighbours = None
    slow = every.walk(x, steps=10)
    assert [e.guard_index for e in fast.impacts] == [e.guard_index for e in slow.impacts]
    assert [e.time for e in fast.impacts] == [e.time for e in slow.impacts]
    assert_close(fast.q, slow.q, atol=0.0, what="q")
    assert_close(fast.v, slow.v, atol=0.0, what="v")


@pytest.mark.parametrize("name", ["compass_gait", "rimless_wheel"])
def test_strikes_reads_fresh_foot_positions_at_every_configuration(name, rng):
    """`Walker.strikes` (one cached pass per configuration) against the plain rule t . (p_foot - p_stance) >
    clearance from fresh kinematics, at states that alternate, repeat and are changed in place."""
    robot = bi.load(name)
    walker = Walker(robot, 0.05)
    model, data = robot.model, robot.model.createData()
    feet = walker.spec.feet
    q = np.array(robot.q0, dtype=float)
    states = [q + 0.3 * rng.standard_normal(model.nq) for _ in range(3)]
    for k in (0, 1, 0, 0, 2, 1):
        q[:] = states[k]  # in place: the same array, new values
        for stance in feet[:2]:
            for foot in feet:
                pin.framesForwardKinematics(model, data, q)
                p = {f: data.oMf[robot.frame_id(f)].translation.copy() for f in (foot, stance)}
                plain = foot != stance and walker.tangent @ (p[foot] - p[stance]) > walker.spec.clearance
                if walker._neighbours is not None and foot not in walker._neighbours[stance]:
                    plain = False
                assert walker.strikes(q, (stance,), foot) == plain


# ------------------------------------------------------------------ step control
def test_step_control_without_gains_is_next_steps_rule():
    control = StepControl(0.2)
    for h, err in ((1.0, 0.3), (0.5, 2.0), (0.1, 0.0), (0.2, math.inf), (0.3, 1e-9)):
        assert control(h, err) == next_step(h, err, 0.2)


def test_step_control_is_proportional_integral_on_accepted_steps():
    """The first accepted step and every rejected one follow next_step; an accepted step after an accepted one
    grows by 0.9 err^(-alpha e) err_prev^(beta e), within [0.2, 5]."""
    e, (alpha, beta) = 1 / 8, (0.6, 0.2)
    control = StepControl(e, (alpha, beta))
    assert control(1.0, 0.5) == next_step(1.0, 0.5, e)
    assert control(1.0, 0.1) == pytest.approx(0.9 * 0.1 ** (-alpha * e) * 0.5 ** (beta * e))
    assert control(1.0, 3.0) == next_step(1.0, 3.0, e)  # rejected: the plain rule, the memory kept
    assert control(1.0, 0.2) == pytest.approx(0.9 * 0.2 ** (-alpha * e) * 0.1 ** (beta * e))
    assert control(1.0, 1e-300) == 5.0 and control(1.0, 1.0) >= 0.2


def test_the_pi_control_rejects_fewer_dop853_steps_on_the_compass_gait(monkeypatch):
    """Ten compass gait strides at rtol = atol = 1e-10: DOP853's PI gains reject fewer steps and spend fewer
    dynamics evaluations than the plain rule, with the strike times within 1e-9 of each other."""
    robot, slope = bi.load("compass_gait"), math.radians(3.0)
    x = bi.gait.find_limit_cycle(robot, slope=slope).fixed_point
    options = GAIT_OPTIONS.replace(method="DOP853", rtol=1e-10, atol=1e-10)

    def count(gains: tuple[float, float] | None) -> tuple[bi.SimulationResult, int]:
        pair = _flow._PAIRS["DOP853"]
        monkeypatch.setitem(_flow._PAIRS, "DOP853", _flow._Pair(pair.name, pair.c, pair.A, pair.exponent, gains))
        rejected = [0]
        step = Flow.step

        def counted(self, t, q, v, a, h, rtol, atol):  # noqa: ANN001, ANN202
            out = step(self, t, q, v, a, h, rtol, atol)
            rejected[0] += out[1] > 1.0
            return out

        monkeypatch.setattr(Flow, "step", counted)
        run = Walker(robot, slope, options=options).walk(x, steps=10)
        monkeypatch.setattr(Flow, "step", step)
        monkeypatch.setitem(_flow._PAIRS, "DOP853", pair)
        return run, rejected[0]

    (pi, rejected_pi), (plain, rejected_plain) = count((0.6, 0.2)), count(None)
    calls = (pi.aba_calls, plain.aba_calls)
    assert rejected_pi < rejected_plain and calls[0] < calls[1]
    assert_close(np.array([e.time for e in pi.impacts]), np.array([e.time for e in plain.impacts]), atol=1e-9,
                 what="strike times")


@pytest.mark.parametrize("name", ["rimless_wheel", "compass_gait", "simplest_walker"])
@pytest.mark.parametrize("backend", ["python", "numba"])
def test_the_pinned_strike_is_pinned_systems_impact(name, backend, rng):
    """`PinnedSystem.strike` (CRBA's upper triangle and one kernel solve; the bordered system where light bodies
    are) gives `PinnedSystem.impact`'s v+ and impulses to rounding, and the contact rows it was solved with."""
    robot = bi.load(name)
    walker = Walker(robot, 0.05)
    split = walker.split if walker.split is not None else MassSplit(robot, ())
    q0 = np.array(robot.q0, dtype=float)
    system = PinnedSystem(split, [walker.contacts[walker.spec.feet[0]]], q0)
    kernel = _kernels.impulse_kernel(backend)
    for _ in range(3):
        q = q0 + 0.2 * rng.standard_normal(robot.model.nq)
        v = rng.standard_normal(robot.model.nv)
        v_plus, impulse, J = system.strike(q, v, kernel)
        v_ref, impulse_ref = system.impact(q, v)[:2]
        assert_close(v_plus, v_ref, atol=AGREE * 10 * max(1.0, float(np.abs(v_ref).max())), what="v+")
        assert_close(impulse, impulse_ref, atol=AGREE * 100 * max(1.0, float(np.abs(impulse_ref).max())),
                     what="impulse")
        assert_close(J, system.jacobian(q, system._data), atol=0.0, what="J")
