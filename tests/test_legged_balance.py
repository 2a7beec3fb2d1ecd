"""The balance QP (bi.legged.BalanceQP) and the trot it carries: forces, torques, lift-offs, energy."""

from __future__ import annotations

import dataclasses
import importlib
import json

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.hybrid._flow import Flow
from bundleimpact.tolerances import ARM_TOL, COMPLEMENTARITY_TOL

SOLO_FEET = ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
HOLDS = [SOLO_FEET, ("FR_FOOT", "HL_FOOT"), ("FL_FOOT", "HR_FOOT"), ("FL_FOOT", "FR_FOOT", "HL_FOOT")]


@pytest.fixture(scope="module")
def solo():
    return bi.load("solo12")


def _random_state(robot, rng):
    q = pin.integrate(robot.model, np.array(robot.q0), np.r_[rng.normal(0, 0.02, 6), rng.normal(0, 0.1, 12)])
    return q, rng.normal(0, 0.3, robot.model.nv)


def test_planned_forces_are_the_simulators_and_stay_inside_the_cone_with_the_margin(solo):
    """At random states and held sets, pinocchio's constrained dynamics under the QP's torques give the QP's forces."""
    qp = bi.legged.BalanceQP(solo, SOLO_FEET)
    rng = np.random.default_rng(1)
    mu = qp.friction * (1.0 - qp.margin)
    for k in range(40):
        q, v = _random_state(solo, rng)
        held = HOLDS[k % len(HOLDS)]
        flow = Flow(solo, qp)
        flow.set_contacts([bi.Contact(solo, f) for f in held], q)
        flow.acceleration(0.0, q, v)
        measured = np.array(flow.contact_forces).reshape(-1, 3)
        planned = np.array([qp.planned[f] for f in held])
        assert np.abs(measured - planned).max() < 1e-9 * max(1.0, np.abs(planned).max())
        assert (planned[:, 2] >= qp.min_force - 1e-9).all()
        assert (np.abs(planned[:, :2]) <= mu * planned[:, 2:] + 1e-9).all()  # the pyramid
        contact = bi.Contact(solo, held[0])
        assert max(contact.cone_ratio(f) for f in planned) <= np.sqrt(2.0) * (1.0 - qp.margin) + 1e-9 < 1.0


def test_torques_stay_within_their_limits_and_the_root_carries_none(solo):
    limit = 1.5  # N m: tight enough that the bound is active at some of the states
    qp = bi.legged.BalanceQP(solo, SOLO_FEET, torque_limit=limit)
    rng = np.random.default_rng(2)
    worst, solved = 0.0, 0
    for k in range(40):
        q, v = _random_state(solo, rng)
        try:
            tau = qp(0.0, q, v, HOLDS[k % len(HOLDS)])
        except bi.InvalidInputError as err:  # no torques within the limit: said in one line
            assert "friction cones within the torque limits" in str(err) and "\n" not in str(err)
            continue
        solved += 1
        assert not tau[:6].any()
        worst = max(worst, float(np.abs(tau[6:]).max()))
    assert solved >= 30 and limit - 1e-9 <= worst <= limit + 1e-9  # reached, never passed


def test_without_quadprog_the_controller_names_the_extra(solo, monkeypatch):
    real = importlib.import_module

    def missing(name, *args):
        if name == "quadprog":
            raise ImportError("No module named 'quadprog'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", missing)
    with pytest.raises(bi.InvalidInputError, match=r"pip install 'bundleimpact\[legged\]'"):
        bi.legged.BalanceQP(solo, SOLO_FEET)


def test_a_held_foot_that_is_not_the_controllers_is_refused(solo):
    qp = bi.legged.BalanceQP(solo, SOLO_FEET[:2])
    with pytest.raises(bi.InvalidInputError, match="not one of the controller's feet"):
        qp(0.0, np.array(solo.q0), np.zeros(18), ("HL_FOOT",))


def _contact_sets(result):
    """[(t_start, frames)]: the active contacts from each event on (none at the start of a drop)."""
    out, held = [(float(result.t[0]), ())], set()
    for e in result.events:
        if e.kind == "impact":
            held = set(e.contact_frames) - set(e.released)
        else:
            held -= set(e.released)
        out.append((e.time, tuple(sorted(held))))
    return out


def _held_at(sets, t):
    return [frames for start, frames in sets if start <= t][-1]


def test_trot_finishes_with_every_foot_restruck_and_moves_forward(trot_run):
    result, report = trot_run.result, trot_run.report()
    assert result.status == "finished" and result.t_final == pytest.approx(1.5)
    for f in SOLO_FEET:
        assert report.touchdowns(f) >= 3 and report.lift_offs(f) >= 2, (f, report.touchdowns(f))
    assert trot_run.deepest() > -ARM_TOL
    assert result.q[-1][0] - result.q[0][0] > 0.04  # the reference travels 0.1 m/s x (1.5 - 0.5 - 0.2) s = 8 cm


def test_trot_forces_in_the_cone_at_every_stored_sample_and_complementary_at_every_lift_off(trot_run):
    result, robot = trot_run.result, trot_run.result.robot
    control = trot_run.scenario.controller(robot, trot_run.scenario.feet)
    sets, events = _contact_sets(result), [e.time for e in result.events]
    flow = Flow(robot, control)
    checked = 0
    for t, q, v in zip(result.t, result.q, result.v, strict=True):
        held = _held_at(sets, t)
        if not held or min(abs(t - te) for te in events) < 1e-9:  # at an event the set changes
            continue
        flow.set_contacts([bi.Contact(robot, f) for f in held], q)
        flow.acceleration(t, q, v)
        forces = np.array(flow.contact_forces).reshape(-1, 3)
        slack = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(forces).max()))  # the simulator's own
        for f, x in zip(held, forces, strict=True):  # pushing, inside the cone (a foot unloaded to zero: both 0)
            contact = bi.Contact(robot, f)
            assert contact.normal_force(x) >= -slack and contact.cone_margin(x) >= -slack, (t, f, x)
        checked += 1
    assert checked > 500
    lifts = [e for e in result.events if e.kind == "lift-off"]
    assert len(lifts) >= 8
    for e in lifts:
        before = _held_at(sets, e.time - 1e-12)
        after = [f for f in before if f not in e.released]
        flow.set_contacts([bi.Contact(robot, f) for f in before], e.q)
        flow.acceleration(e.time, e.q, e.v_plus)
        forces = dict(zip(before, np.array(flow.contact_forces).reshape(-1, 3), strict=True))
        for f in e.released:  # force complementarity: the normal force is zero, and so the whole force
            assert np.abs(forces[f]).max() < 1e-6
        if after:
            flow.set_contacts([bi.Contact(robot, f) for f in after], e.q)
        a = flow.acceleration(e.time, e.q, e.v_plus) if after else pin.aba(
            robot.model, robot.model.createData(), e.q, e.v_plus, control(e.time, e.q, e.v_plus, ()))
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, e.q, e.v_plus, a)
        for f in e.released:  # ... and the released foot does not accelerate into the ground
            acc = pin.getFrameClassicalAcceleration(robot.model, data, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED)
            assert acc.linear[2] > -1e-6


def test_trot_energy_bookkeeping_work_of_the_controller_minus_strike_losses(trot_run):
    """E(t) - E(0) = int tau . v dt - sum of the strikes' kinetic energy losses, over strikes and lift-offs.

    Held contacts do no work (they do not move); each strike removes its kinetic energy loss. The work is
    integrated step by step with 5-point Gauss-Legendre quadrature on the dense output with the contacts held
    on each step, so the balance holds to the integrator's accuracy (rtol = atol = 1e-10).
    """
    result, robot = trot_run.result, trot_run.result.robot
    control = trot_run.scenario.controller(robot, trot_run.scenario.feet)
    sets = _contact_sets(result)
    nodes, weights = np.polynomial.legendre.leggauss(5)
    work = 0.0
    for step in result.steps:
        h = step.t1 - step.t0
        held = _held_at(sets, step.t0 + 0.5 * h)
        for x, w in zip(nodes, weights, strict=True):
            t = step.t0 + 0.5 * h * (x + 1.0)
            q, v = step.state(t, robot.model)
            work += 0.5 * h * w * float(control(t, q, v, held) @ v)
    data = robot.model.createData()
    energy = [pin.computeMechanicalEnergy(robot.model, data, q, v) for q, v in ((result.q[0], result.v[0]),
                                                                               (result.q[-1], result.v[-1]))]
    lost = sum(e.energy_lost for e in result.events if e.kind == "impact")
    assert lost > 0.01 and abs(work) > 0.1  # both terms matter
    assert energy[1] - energy[0] == pytest.approx(work - lost, abs=1e-8 * max(1.0, abs(work)))  # 4.6e-10 J of 1.3 J


@pytest.mark.parametrize("velocity", [0.0, 0.05])
def test_bolt_balances_on_two_point_feet(velocity):
    """Its feet make no moment about their line: the LQR across it holds the CoM above them, after a push too."""
    run = bi.legged.run_scenario("bolt_stand", t_final=2.0, velocity=velocity)
    result, robot = run.result, run.result.robot
    assert result.status == "finished" and run.deepest() > -ARM_TOL
    report = run.report()
    assert all(report.touchdowns(f) == 1 and report.lift_offs(f) == 0 for f in run.scenario.feet)
    data = robot.model.createData()

    def state(q):
        pin.framesForwardKinematics(robot.model, data, q)
        feet = np.mean([data.oMf[robot.frame_id(f)].translation for f in run.scenario.feet], axis=0)
        pitch = pin.rpy.matrixToRpy(pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix())[1]
        return pin.centerOfMass(robot.model, data, q)[0] - feet[0], pitch

    across, pitch = state(result.q[-1])
    assert abs(across) < 2e-3 and abs(pitch) < 0.1  # 0.2 mm and 0.003 rad (at rest), 0.043 rad after the push
    worst = max(abs(state(q)[1]) for q in result.q)
    assert worst < 0.6 and (velocity == 0.0 or abs(pitch) < 0.25 * worst)  # the push tilts it 0.47 rad; it comes back


def test_bolt_falls_without_the_line_balance(monkeypatch):
    """The same QP with the CoM's PD alone (line_balance off) does not hold bolt after the same push: it tips over
    the line of its feet until no torques keep them in their cones (the controller says so in one line)."""
    scenario = bi.legged.SCENARIOS["bolt_stand"]
    plain = dataclasses.replace(scenario, controller=lambda robot, feet: bi.legged.BalanceQP(
        robot, feet, q_ref=scenario.pose(robot, feet), weights={"base": 0.01}))
    monkeypatch.setitem(bi.legged.SCENARIOS, "bolt_stand", plain)
    with pytest.raises(bi.InvalidInputError, match="no torques keep"):
        bi.legged.run_scenario("bolt_stand", t_final=2.0, velocity=0.05)


def test_the_same_trot_at_the_reference_pose_slips_at_a_strike_onto_the_diagonal_partner(monkeypatch):
    """Why the trot stands tall: at solo12's reference pose (bent legs) the impulse a landing foot sends to the
    feet already down leaves their friction cones: they slip at the strike (Coulomb sliding) and stick again
    within a millisecond; the tall stance keeps every strike inside the cones (no slip at all)."""
    scenario = bi.legged.SCENARIOS["solo12_trot"]
    tall = scenario.controller(bi.load("solo12"), scenario.feet)

    def bent(robot, feet):
        return bi.legged.Trot(robot, feet, speed=tall.speed, duty=tall.duty, unload=tall.unload, pull=tall.pull,
                              retraction=tall.retraction, balance=bi.legged.BalanceQP(robot, feet))

    monkeypatch.setitem(bi.legged.SCENARIOS, "solo12_trot", dataclasses.replace(scenario, controller=bent, pose=None))
    result = bi.legged.run_scenario("solo12_trot", t_final=1.2).result
    assert result.status == "finished"
    slips = [e for e in result.events if e.kind == "slip"]
    sticks = [e for e in result.events if e.kind == "stick"]
    strikes = [e.time for e in result.impacts]
    assert slips, "the bent stance's strikes leave the cones"
    for e in slips:
        assert min(abs(e.time - t) for t in strikes) < 1e-3  # at a strike
        again = [k.time for k in sticks if e.name in k.name.split("+") and k.time >= e.time]  # the foot's stick
        assert again and again[0] - e.time < 1e-3  # and sticks again at once



def test_cli_runs_the_bolt_stand(capsys):
    from bundleimpact import cli

    assert cli.main(["scenario", "bolt_stand", "--t-final", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "finished" and out["touchdowns"] == {"FL_FOOT": 1, "FR_FOOT": 1}


def test_flat_soles_planned_wrenches_are_the_simulators_with_the_pressure_centre_in_the_sole():
    robot = bi.load("talos")
    feet = ("left_sole_link", "right_sole_link")
    qp = bi.legged.BalanceQP(robot, feet, kind="flat", sole=(0.08, 0.05))
    rng = np.random.default_rng(3)
    model, data = robot.model, robot.model.createData()
    for k in range(12):
        q = pin.integrate(model, np.array(robot.q0), np.r_[rng.normal(0, 0.01, 6), rng.normal(0, 0.05, model.nv - 6)])
        v = rng.normal(0, 0.2, model.nv)
        held = feet if k % 3 else feet[:1]
        flow = Flow(robot, qp)
        flow.set_contacts([bi.Contact(robot, f, "flat") for f in held], q)
        flow.acceleration(0.0, q, v)
        measured = np.array(flow.contact_forces).reshape(-1, 6)
        planned = np.array([qp.planned[f] for f in held])
        assert np.abs(measured - planned).max() < 1e-9 * max(1.0, np.abs(planned).max())
        pin.framesForwardKinematics(model, data, q)
        for f, w in zip(held, planned, strict=True):
            torque = data.oMf[robot.frame_id(f)].rotation.T @ w[3:]  # in the sole's axes
            assert w[2] >= qp.min_force - 1e-9
            assert abs(torque[0]) <= 0.05 * w[2] + 1e-9 and abs(torque[1]) <= 0.08 * w[2] + 1e-9


def test_talos_comes_to_rest_on_its_soles():
    run = bi.legged.run_scenario("talos_stand")
    assert run.result.status == "finished" and run.result.t_final == pytest.approx(2.0)
    assert np.abs(run.result.v[-1]).max() < 1e-3  # 4e-4 m/s (rad/s) measured
