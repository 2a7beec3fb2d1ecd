"""The continuous flow (bundleimpact.hybrid._flow): both Runge-Kutta pairs at their orders against a closed form,
their dense outputs, the one-pass constrained evaluation against pinocchio's five-call reference, stage forces,
and projection that leaves a state on its constraints untouched."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close
from points import BALL

import bundleimpact as bi
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid._flow import METHODS, Flow, in_xz_plane
from bundleimpact.hybrid.options import GAIT_OPTIONS

G = 9.81
MASS, STIFFNESS = 2.0, 2.0 * (2 * math.pi) ** 2  # omega = 2 pi rad/s
ORDERS = {"RK45": 5, "DOP853": 8}
Q0, V0 = np.array([0.3, 0.2]), np.array([-1.0, 0.5])


@pytest.fixture(scope="module")
def ball() -> bi.Robot:
    return bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")


def spring(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """tau = -k q: a harmonic oscillator in x, the same about z_e = -m g / k in z."""
    return -STIFFNESS * q


def exact(t: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The closed form :math:`q(t) = q_e + (q_0 - q_e)\cos\omega t + (v_0/\omega)\sin\omega t`."""
    w = math.sqrt(STIFFNESS / MASS)
    qe = np.array([0.0, -MASS * G / STIFFNESS])
    q = qe + (Q0 - qe) * math.cos(w * t) + V0 / w * math.sin(w * t)
    v = -(Q0 - qe) * w * math.sin(w * t) + V0 * math.cos(w * t)
    return q, v


def fixed_steps(flow: Flow, n: int, t_end: float = 1.0):  # noqa: ANN201
    q, v, t, h = Q0, V0, 0.0, t_end / n
    a = flow.acceleration(t, q, v)
    steps = []
    for _ in range(n):
        step, _ = flow.step(t, q, v, a, h, 1e-10, 1e-10)
        steps.append(step)
        t, q, v, a = step.t1, step.q1, step.v1, step.a1
    return q, v, steps


@pytest.mark.parametrize("method", METHODS)
def test_each_pair_converges_at_its_order(ball, method):
    """Fixed steps h, h/2: the global error at t = 1 s falls by 2^order (5 for RK45, 8 for DOP853)."""
    flow = Flow(ball, spring, method)
    n0 = {"RK45": 32, "DOP853": 8}[method]
    errors = []
    for n in (n0, 2 * n0):
        q, v, _ = fixed_steps(flow, n)
        qe, ve = exact(1.0)
        errors.append(float(np.abs(np.concatenate([q - qe, v - ve])).max()))
    observed = math.log2(errors[0] / errors[1])
    assert errors[1] > 1e-13  # above round-off, so the ratio measures the truncation error
    assert ORDERS[method] - 0.3 <= observed <= ORDERS[method] + 0.7, (errors, observed)


@pytest.mark.parametrize("method, q_order, v_order", [("RK45", 5, 5), ("DOP853", 6, 4)])
def test_dense_output_within_a_step_at_its_order(ball, method, q_order, v_order):
    """Mid-step error of the dense output falls by 2^(order) per halving of one step from the exact state:
    RK45's continuous extension is 4th order (local O(h^5)); DOP853's Hermite interpolant is quintic in q
    (O(h^6)) and cubic in v (O(h^4)); both are exact at the step's end."""
    flow = Flow(ball, spring, method)
    eq, ev = [], []
    for h in (0.05, 0.025):
        step, _ = flow.step(0.0, Q0, V0, flow.acceleration(0.0, Q0, V0), h, 1e-10, 1e-10)
        q, v = step.state(0.37 * h, ball.model)
        qe, ve = exact(0.37 * h)
        eq.append(float(np.abs(q - qe).max()))
        ev.append(float(np.abs(v - ve).max()))
        q1, v1 = step.state(h, ball.model)
        assert np.array_equal(q1, step.q1) and np.array_equal(v1, step.v1)
    assert q_order - 0.6 <= math.log2(eq[0] / eq[1]) <= q_order + 0.8, eq
    assert v_order - 0.6 <= math.log2(ev[0] / ev[1]) <= v_order + 0.8, ev


@pytest.mark.parametrize("method", METHODS)
def test_adaptive_runs_meet_their_tolerance_and_dop853_is_cheaper_when_tight(ball, method):
    """bi.simulate at rtol = atol = 1e-12 over two periods: the state within 1e-9 of the closed form;
    at that tolerance DOP853 makes fewer dynamics calls than RK45 (the claim of SimulationOptions.method)."""
    runs = {m: bi.simulate(ball, Q0, V0, t_final=2.0, control=spring, rtol=1e-12, atol=1e-12,
                           options=bi.SimulationOptions(method=m)) for m in METHODS}
    qe, ve = exact(2.0)
    run = runs[method]
    assert run.status == "finished"
    assert_close(run.q[-1], qe, atol=1e-9, what=f"{method} q(2 s)")
    assert_close(run.v[-1], ve, atol=1e-9, what=f"{method} v(2 s)")
    times = np.linspace(0.0, 2.0, 23)
    q, _ = run.sample(times)
    assert_close(q, np.array([exact(t)[0] for t in times]), atol=1e-7, what=f"{method} dense output")
    assert runs["DOP853"].aba_calls < 0.7 * runs["RK45"].aba_calls


def five_call_reference(robot: bi.Robot, contacts: list[bi.Contact], q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The constrained acceleration as pinocchio's separate calls give it: kinematics at zero joint
    acceleration for the drift, computeAllTerms, the Jacobian, forwardDynamics."""
    model, data = robot.model, robot.model.createData()
    zero = np.zeros(model.nv)
    pin.forwardKinematics(model, data, q, v, zero)
    gamma = np.concatenate([c.drift(data) for c in contacts])
    pin.computeAllTerms(model, data, q, v)
    J = np.vstack([c.jacobian(data) for c in contacts])
    return pin.forwardDynamics(model, data, zero, J, gamma, 0.0).copy()


@pytest.mark.parametrize("case", ["compass_gait planar", "talos flat", "talos two feet", "talos points"])
def test_one_pass_constrained_evaluation_equals_the_reference(case, talos, rng):
    """A constrained evaluation (computeAllTerms' forward pass at zero joint acceleration for the drift of planar
    contacts, and of flat ones moving; point contacts by pinocchio's constraintDynamics in one call, its KKT system
    solved exactly) equals the separate calls, at random velocities (the contacts moving: the classical drift)."""
    if case.startswith("compass"):
        robot = bi.load("compass_gait")
        contacts = [bi.Contact(robot, "left_foot", "planar")]
    else:
        robot = talos
        feet = ["left_sole_link", "right_sole_link"][: 1 if "flat" in case else 2]
        contacts = [bi.Contact(robot, f, "point" if "points" in case else "flat") for f in feet]
    for _ in range(3):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.model.nq), np.ones(robot.model.nq))
        v = rng.standard_normal(robot.model.nv)
        flow = Flow(robot)
        flow.set_contacts(contacts, q)
        a = flow.acceleration(0.0, q, v)
        ref = five_call_reference(robot, contacts, q, v)
        assert_close(a, ref, atol=1e-9 * max(1.0, float(np.abs(ref).max())), what=case)


@pytest.mark.parametrize("feet", [1, 2])
def test_flat_soles_at_rest_take_pinocchios_one_call_and_moving_ones_the_classical_solve(feet, talos, rng):
    """Flat soles go to pinocchio's 6D constraintDynamics in one call, which holds their spatial acceleration; at
    rest (J v = 0, the stance manifold, to rounding) that is the classical acceleration `Contact.drift` holds, and
    the one call's acceleration and wrenches equal the five separate calls; a sole moving (|v| 1e-6 m/s, and at
    random velocities) is solved with the classical drift (computeAllTerms' pass kept: `_at` is q), equal again."""
    robot = talos
    contacts = [bi.Contact(robot, f, "flat") for f in ["left_sole_link", "right_sole_link"][:feet]]
    model, data = robot.model, robot.model.createData()
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = np.vstack([c.jacobian(data) for c in contacts])
        free = rng.standard_normal(model.nv)
        at_rest = free - np.linalg.pinv(J) @ (J @ free)  # J v = 0 to rounding
        away = at_rest + np.linalg.pinv(J) @ np.full(J.shape[0], 1e-6)  # every sole row moving at 1e-6
        flow = Flow(robot)
        flow.set_contacts(contacts, q)
        for v, one_call in ((at_rest, True), (away, False), (rng.standard_normal(model.nv), False)):
            a = flow.acceleration(0.0, q, v)
            assert (flow._at is None) == one_call, f"one call {one_call} expected at |J v| {np.abs(J @ v).max():.1e}"
            ref = five_call_reference(robot, contacts, q, v)
            assert_close(a, ref, atol=1e-9 * max(1.0, float(np.abs(ref).max())), what=f"{feet} soles")
            wrench = np.array(flow.contact_forces)
            ref_data = model.createData()
            pin.forwardKinematics(model, ref_data, q, v, np.zeros(model.nv))
            gamma = np.concatenate([c.drift(ref_data) for c in contacts])
            pin.computeAllTerms(model, ref_data, q, v)
            pin.forwardDynamics(model, ref_data, np.zeros(model.nv), J, gamma, 0.0)
            assert_close(wrench, ref_data.lambda_c, atol=1e-9 * max(1.0, float(np.abs(ref_data.lambda_c).max())),
                         what=f"{feet} soles' wrenches")


def test_planar_contacts_take_pinocchios_one_call_on_robots_in_the_xz_plane_alone(talos, rng):
    """A planar contact (x and z) is a point contact whose y row is zero on a robot that moves in the x-z plane
    alone (`in_xz_plane`: translations along x, z, rotations about y): there it goes to pinocchio's constrained
    dynamics in one call (proximal, `_PLANAR_SOLVE`) and equals the separate calls at random states, forces too;
    on a robot that leaves the plane (talos) it stays on forwardDynamics. After a step, `placed` at its end hands
    out constraintDynamics' own data, whose frame Jacobian is a fresh pass's."""
    assert in_xz_plane(bi.load("compass_gait").model) and in_xz_plane(bi.load("rimless_wheel").model)
    assert not in_xz_plane(talos.model) and not in_xz_plane(bi.load("double_pendulum").model)
    robot = bi.load("compass_gait")
    model = robot.model
    contact = bi.Contact(robot, "left_foot", "planar")
    flow = Flow(robot, None, "DOP853")
    flow.set_contacts([contact], robot.q0)
    assert flow._rigid is not None and flow._fast
    worst = 0.0
    for _ in range(200):
        q, v = rng.normal(size=model.nq), 3.0 * rng.normal(size=model.nv)
        a = flow.acceleration(0.0, q, v)
        ref = five_call_reference(robot, [contact], q, v)
        data = model.createData()
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        gamma = contact.drift(data)
        pin.computeAllTerms(model, data, q, v)
        pin.forwardDynamics(model, data, np.zeros(model.nv), contact.jacobian(data), gamma, 0.0)
        scale = max(1.0, float(np.abs(ref).max()), float(np.abs(data.lambda_c).max()))
        worst = max(worst, float(np.abs(a - ref).max()) / scale,
                    float(np.abs(flow.contact_forces - data.lambda_c).max()) / scale)
    assert worst <= 1e-12, f"one call against the separate calls: {worst:.1e}"
    q, v = robot.q0, np.zeros(model.nv)
    step, _ = flow.step(0.0, q, v, flow.acceleration(0.0, q, v), 0.01, 1e-10, 1e-10)
    placed = flow.placed(step.q1)
    assert placed is flow._rigid_data
    fresh = model.createData()
    pin.computeJointJacobians(model, fresh, step.q1)
    lwa = pin.LOCAL_WORLD_ALIGNED
    assert_close(pin.getFrameJacobian(model, placed, contact.frame_id, lwa),
                 pin.getFrameJacobian(model, fresh, contact.frame_id, lwa), atol=1e-15, what="placed's Jacobian")
    three_d = Flow(talos)
    three_d.set_contacts([bi.Contact(talos, "left_sole_link", "planar")], talos.q0)
    assert three_d._rigid is None
    biped = bi.load("five_link_biped")  # double support: two planar feet, each its x and z of pinocchio's three rows
    feet = [bi.Contact(biped, f, "planar") for f in ("left_foot", "right_foot")]
    two = Flow(biped)
    q = np.array(biped.q0) + 0.3 * rng.normal(size=biped.model.nq)  # legs apart: the four rows independent
    two.set_contacts(feet, q)
    assert two._rigid is not None and list(two._rigid_rows) == [0, 2, 3, 5]
    for _ in range(20):
        v = 2.0 * rng.normal(size=biped.model.nv)
        a = two.acceleration(0.0, q, v)
        ref = five_call_reference(biped, feet, q, v)
        assert_close(a, ref, atol=1e-12 * max(1.0, float(np.abs(ref).max())), what="double support")
        data = biped.model.createData()
        pin.forwardKinematics(biped.model, data, q, v, np.zeros(biped.model.nv))
        gamma = np.concatenate([c.drift(data) for c in feet])
        pin.computeAllTerms(biped.model, data, q, v)
        J = np.vstack([c.jacobian(data) for c in feet])
        pin.forwardDynamics(biped.model, data, np.zeros(biped.model.nv), J, gamma, 0.0)
        assert_close(two.contact_forces, data.lambda_c, atol=1e-12 * max(1.0, float(np.abs(data.lambda_c).max())),
                     what="double support forces, x and z of each foot")


def test_stage_forces_are_the_forces_at_the_stages():
    """The last stage of a step is f at its end: its forces equal a fresh evaluation there, and the normal
    forces of every stage are n . f of that stage's contact force."""
    robot = bi.load("compass_gait")
    walker = Walker(robot, math.radians(3.0))
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=math.radians(3.0)).fixed_point)
    flow = Flow(robot, None, "DOP853")
    contact = walker.contacts["left_foot"]
    flow.set_contacts([contact], q)
    step, _ = flow.step(0.0, q, v, flow.acceleration(0.0, q, v), 0.02, 1e-10, 1e-10)
    last = flow.stage_forces[-1].copy()
    normals = flow.stage_normal_forces()
    assert normals.shape == (13, 1) and len(flow.stage_nodes) == 13
    assert_close(normals[1:, 0], [contact.normal_force(f) for f in flow.stage_forces[1:]], atol=1e-12)
    fresh = Flow(robot)
    fresh.set_contacts([contact], q)
    fresh.acceleration(0.02, step.q1, step.v1)
    assert_close(last, fresh.contact_forces, atol=1e-9, what="last stage forces")
    assert (normals[1:] > 0).all()  # the stance foot presses on the ground all along


def test_projection_leaves_a_state_on_its_contacts_untouched_and_reuses_the_kinematics():
    robot = bi.load("compass_gait")
    walker = Walker(robot, math.radians(3.0))
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=math.radians(3.0)).fixed_point)
    flow = Flow(robot)
    flow.set_contacts([walker.contacts["left_foot"]], q)
    flow.acceleration(0.0, q, v)
    qp, vp = flow.project(q, v)
    assert qp is q and vp is v
    J_reused = flow.contact_jacobian(q).copy()
    flow.acceleration(0.0, q + 0.1, v)  # kinematics elsewhere: recomputed at q
    assert_close(flow.contact_jacobian(q), J_reused, atol=1e-15)
    moved = q.copy()
    moved[0] += 1e-6  # off its anchor: projected back
    qp, _ = flow.project(moved, v)
    assert qp is not moved
    flow.contact_jacobian(qp)  # places the frames at qp
    assert float(np.abs(walker.contacts["left_foot"].residual(flow.data, flow.anchors[0])).max()) <= 1e-12


def test_both_pairs_walk_the_same_gait():
    """The compass gait's step from its fixed point: period and post-strike shape agree between the pairs."""
    robot = bi.load("compass_gait")
    x = bi.gait.find_limit_cycle(robot, slope=math.radians(3.0)).fixed_point
    out = {}
    for method in METHODS:
        walker = Walker(robot, math.radians(3.0), options=GAIT_OPTIONS.replace(method=method))
        px, run = walker.return_map(x)
        out[method] = (run.impacts[-1].time, px)
    assert out["RK45"][0] == pytest.approx(out["DOP853"][0], abs=1e-10)
    assert_close(out["RK45"][1], out["DOP853"][1], atol=1e-9, what="P(x)")


@pytest.mark.parametrize("method", METHODS)
def test_the_walkers_fast_path_equals_the_reference_path(method):
    """A passive flat robot on one contact takes `_Pair.second_order`'s stages and one closure over the
    pinocchio calls; a zero control takes the reference path (`Flow.acceleration` at each stage). Same step."""
    robot = bi.load("compass_gait")
    walker = Walker(robot, math.radians(3.0))
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=math.radians(3.0)).fixed_point)
    steps, calls = [], []
    for control in (None, lambda t, q, v: np.zeros(4)):
        flow = Flow(robot, control, method)
        flow.set_contacts([walker.contacts["left_foot"]], q)
        a = flow.acceleration(0.0, q, v)
        step, err = flow.step(0.0, q, v, a, 0.03, 1e-10, 1e-10)
        steps.append((step, err, flow.stage_forces.copy()))
        calls.append(flow.aba_calls)
    (fast, e_fast, f_fast), (ref, e_ref, f_ref) = steps
    assert calls[0] == calls[1]
    for name in ("q1", "v1", "a1", "K"):
        assert_close(getattr(fast, name), getattr(ref, name), atol=1e-12, rtol=1e-12, what=name)
    # the error estimate h sum_i E_i K_i / (atol + rtol |y|) is a difference of stages (~1e-14 in state units
    # here): the two paths' stages agree to rounding, dK, which moves it by at most h (S + 1) dK / atol (|E_i| <= 1)
    dK = float(np.abs(fast.K - ref.K).max())
    assert abs(e_fast - e_ref) <= 0.03 * fast.K.shape[0] * dK / 1e-10 + 1e-12 * e_ref
    assert_close(f_fast[1:], f_ref[1:], atol=1e-10, what="stage forces")


def test_a_frame_guards_kept_values_never_go_stale():
    """FrameGuard keeps its last two values by array: an array changed in place is evaluated afresh."""
    robot = bi.load("compass_gait")
    guard = bi.FrameGuard(robot, "right_foot", normal=[0, 0, 1], offset=0.0)
    fresh = bi.FrameGuard(robot, "right_foot", normal=[0, 0, 1], offset=0.0)
    q = np.array([0.0, 1.0, 0.2, -0.3])
    h0 = guard.value(q)
    assert guard.value(q) == h0
    q[1] = 0.5  # 0.5 m lower
    assert guard.value(q) == pytest.approx(fresh.value(q.copy()), abs=1e-15) == pytest.approx(h0 - 0.5, abs=1e-12)


def test_stage_event_functions_equal_the_watched_ones_stage_by_stage(talos, rng):
    """`_Run._stage_watch` (all stages at once) is `complementarity.watched` of each stage's forces."""
    from bundleimpact.hybrid.complementarity import watched
    from bundleimpact.hybrid.options import SimulationOptions
    from bundleimpact.hybrid.simulate import _Run

    contacts = [bi.Contact(talos, "left_sole_link", "flat"), bi.Contact(talos, "right_sole_link", "point"),
                bi.Contact(talos, "left_sole_link", "point", friction=None)]
    q = np.array(talos.q0)
    flow = Flow(talos)
    flow.set_contacts(contacts[:2], q)
    flow.stage_forces[:] = rng.standard_normal(flow.stage_forces.shape) * 100.0
    run = _Run(talos, flow, [], None, SimulationOptions())
    out = run._stage_watch()
    for i in range(1, len(out)):
        assert_close(out[i], watched(flow.contacts, flow.stage_forces[i]), atol=1e-10, what=f"stage {i}")
    flow.set_contacts(contacts[2:], q)  # no cone: margins nan
    flow.stage_forces[:] = 1.0
    assert np.isnan(run._stage_watch()[1:, 1]).all()
