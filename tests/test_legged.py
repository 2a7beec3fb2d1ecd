"""Controllers (JointPD, the control protocol, the trot) and the scenarios on the catalog's real robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.hybrid._flow import Flow
from bundleimpact.tolerances import ARM_TOL

ANYMAL_FEET = ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"]
SOLO_FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]


@pytest.fixture(scope="module")
def ur5():
    return bi.load("ur5")


@pytest.fixture(scope="module")
def anymal():
    return bi.load("anymal")


def test_joint_pd_is_the_pd_law_with_gravity_on_a_fixed_arm(ur5):
    rng = np.random.default_rng(0)
    q, v, q_ref = rng.uniform(-1, 1, 6), rng.normal(size=6), rng.uniform(-1, 1, 6)
    kp, kd = rng.uniform(1, 50, 6), rng.uniform(0.1, 5, 6)
    pd = bi.JointPD(ur5, q_ref, kp, kd, torque_limit=np.inf, gravity=True)
    gravity = pin.rnea(ur5.model, ur5.model.createData(), q, np.zeros(6), np.zeros(6))  # tau at rest, no a
    np.testing.assert_allclose(pd(0.0, q, v), kp * (q_ref - q) - kd * v + gravity, rtol=1e-12, atol=1e-12)
    named = bi.JointPD(ur5, q_ref, dict(zip(ur5.joint_names, kp, strict=True)), kd, torque_limit=np.inf,
                       gravity=True)
    np.testing.assert_array_equal(named(0.0, q, v), pd(0.0, q, v))


def test_joint_pd_clips_at_the_urdf_effort_limits_and_leaves_the_root_alone(anymal):
    pd = bi.JointPD(anymal, anymal.q0, 1e6, 0.0)
    q = pin.integrate(anymal.model, np.array(anymal.q0), np.r_[np.zeros(6), 0.1 * np.ones(12)])
    tau = pd(0.0, q, np.zeros(18))
    assert not tau[:6].any()
    np.testing.assert_array_equal(np.abs(tau[6:]), anymal.model.effortLimit[6:])  # 80 N m on every joint
    assert np.all(tau[6:] < 0)  # pushed back towards the posture
    loose = bi.JointPD(anymal, anymal.q0, 1.0, 0.0, torque_limit=0.05)
    assert np.abs(loose(0.0, q, np.zeros(18))).max() == pytest.approx(0.05)


def test_a_gain_mapping_of_an_unknown_joint_lists_the_actuated_joints_alone(anymal):
    """A {joint: gain} with a name that is no joint: the refusal lists the names a mapping takes, the actuated
    joints, not the root joint it would then refuse as carrying no torque."""
    with pytest.raises(bi.errors.UnknownNameError) as info:
        bi.JointPD(anymal, anymal.q0, {"nope": 1.0}, 0.0)
    assert info.value.valid == tuple(anymal.model.names[2:])  # every joint after the root (all actuated)
    with pytest.raises(bi.errors.InvalidInputError, match="not actuated"):
        bi.JointPD(anymal, anymal.q0, {anymal.model.names[1]: 1.0}, 0.0)


def test_contact_consistent_gravity_holds_a_standing_robot_in_static_equilibrium(anymal):
    """With the four feet pinned and v = 0, the feed-forward alone gives zero acceleration (S^T tau + J^T f = g)."""
    pd = bi.JointPD(anymal, anymal.q0, 0.0, 0.0, gravity=True)
    flow = Flow(anymal, pd)
    q = np.array(anymal.q0)
    flow.set_contacts([bi.Contact(anymal, f) for f in ANYMAL_FEET], q)
    a = flow.acceleration(0.0, q, np.zeros(18))
    assert np.abs(a).max() < 1e-9
    forces = flow.last_normal_forces()
    assert np.all(forces > 0) and forces.sum() == pytest.approx(
        pin.computeTotalMass(anymal.model) * 9.81, rel=1e-3)
    free = Flow(anymal, lambda t, q, v: pd(t, q, v))  # the 3-argument form: no contacts, plain g_a(q)
    free.set_contacts([bi.Contact(anymal, f) for f in ANYMAL_FEET], q)
    assert np.abs(free.acceleration(0.0, q, np.zeros(18))).max() > 1e-3


def test_a_four_argument_control_sees_the_active_contacts(anymal):
    guards = [bi.FrameGuard(anymal, f, normal=[0, 0, 1], offset=0.0) for f in ANYMAL_FEET]
    q = np.array(anymal.q0)
    q[2] += 0.02 - min(g.value(q) for g in guards)
    seen: list[tuple[float, tuple[str, ...]]] = []
    pd = bi.JointPD(anymal, anymal.q0, 200.0, 5.0, gravity=True)

    def control(t, q, v, contacts):
        seen.append((t, contacts))
        return pd(t, q, v, contacts)

    run = bi.simulate(anymal, q, np.zeros(18), t_final=0.15, control=control, max_step=0.01,
                      guards=[bi.Reset(g, add=[bi.Contact(anymal, g.frame)]) for g in guards])
    assert run.status == "finished" and sorted(k for e in run.impacts for k in e.guard_indices) == [0, 1, 2, 3]
    strike = run.impacts[0].time
    assert all(c == () for t, c in seen if t < strike - 1e-6)
    assert sorted(seen[-1][1]) == sorted(ANYMAL_FEET)


def test_trot_unloads_a_swing_foot_before_it_lifts(trot_first_swing):
    """The first swing of the trot: FL and HR lift off one at a time from the stance, inside the cone (no slip)."""
    run = trot_first_swing  # 0.65 s (tests/conftest.py)
    trot = run.scenario.controller(run.result.robot, run.scenario.feet)
    assert run.result.status == "finished"
    lifts = [e for e in run.result.events if e.kind == "lift-off"]
    assert [e.released for e in lifts] == [("FL_FOOT",), ("HR_FOOT",)]  # the hind foot's window is 1.25 times longer
    window = trot.unload * (1.0 - trot.duty) * trot.period
    assert trot.start < lifts[0].time <= trot.start + window < lifts[1].time <= trot.start + 1.25 * window
    assert run.deepest() > -ARM_TOL


def test_trot_reference_follows_its_foot_targets():
    robot = bi.load("solo12")
    trot = bi.legged.Trot(robot, SOLO_FEET, start=0.0)
    model, data = robot.model, robot.model.createData()
    for phase in (0.1, 0.25, 0.6, 0.9):
        q, _ = trot.reference((1.0 + phase) * trot.period)  # after the ramp
        q = np.array(q)
        q[:7] = [0, 0, 0, 0, 0, 0, 1]
        pin.framesForwardKinematics(model, data, q)
        feet = np.array([data.oMf[robot.frame_id(f)].translation for f in SOLO_FEET])
        assert np.abs(feet - trot.targets(phase)).max() < 2e-3  # linear interpolation between 64 IK samples
    assert trot.swinging(0.1 * trot.period) == ("FL_FOOT", "HR_FOOT")
    assert trot.swinging(0.6 * trot.period) == ("FR_FOOT", "HL_FOOT")


@pytest.mark.parametrize(("name", "t_final"), [("anymal_stand", 1.0), ("go2_stand", 0.6), ("solo12_stand", 0.6),
                                               ("talos_stand", 0.4), ("bolt_stand", 0.6)])
def test_stand_scenarios_land_every_foot_once_and_stand(name, t_final):
    run = bi.legged.run_scenario(name, t_final=t_final)
    result, feet = run.result, run.scenario.feet
    assert result.status == "finished" and result.t_final == pytest.approx(t_final)
    report = run.report()
    assert all(report.touchdowns(f) == 1 and report.lift_offs(f) == 0 for f in feet)
    assert run.deepest() > -ARM_TOL  # no stored sample below the ground
    q_stand = np.array(run.result.robot.q0)
    assert abs(result.q[-1][2] - (q_stand[2] - min(r.guard.value(q_stand) for r in run.guards))) < 0.05


def test_trot_scenario_lifts_and_restrikes_every_foot_and_moves_forward(trot_run):
    """The balance QP's trot (tests/test_legged_balance.py checks its forces, lift-offs and energy over the same
    1.5 s)."""
    run = trot_run  # 1.5 s (tests/conftest.py); the full 4 s run is the example's
    result, report = run.result, run.report()
    assert result.status == "finished"
    for f in run.scenario.feet:
        assert report.touchdowns(f) >= 3 and report.lift_offs(f) >= 2, (f, report.touchdowns(f))
    assert run.deepest() > -ARM_TOL
    assert result.q[-1][0] - result.q[0][0] > 0.04
    assert not [e for e in result.events if e.kind in ("slip", "stick")]  # every strike inside the cones


def test_readme_legged_example_runs():
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    code = readme.split("## Legged robots", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile("import bundleimpact as bi\n" + code, "README", "exec"), scope)
    report = scope["report"]
    assert scope["run"].result.status == "finished" and [r.kind for r in report.rows] == ["strike"]
    assert report.rows[0].momentum_residual < 1e-12 and report.rows[0].energy_lost > 0


def test_energy_bookkeeping_of_a_stand_work_of_the_controller_minus_strike_losses():
    """E(t) - E(0) = int tau . v dt - sum of the strikes' kinetic energy losses (pinned contacts do no work).

    The work is integrated step by step with 5-point Gauss-Legendre quadrature on the dense output, so the
    balance holds to the integrator's accuracy (rtol = atol = 1e-10), not to a quadrature error.
    """
    run = bi.legged.run_scenario("anymal_stand", t_final=0.6)
    result, robot = run.result, run.result.robot
    control = run.scenario.controller(robot, run.scenario.feet)
    strikes = [e for e in result.events if e.kind == "impact"]
    assert len(strikes) == 1 and not [e for e in result.events if e.kind == "lift-off"]
    strike = strikes[0].time
    nodes, weights = np.polynomial.legendre.leggauss(5)
    work = 0.0
    for step in result.steps:
        h = step.t1 - step.t0
        contacts = tuple(run.scenario.feet) if step.t0 >= strike else ()
        for x, w in zip(nodes, weights, strict=True):
            t = step.t0 + 0.5 * h * (x + 1.0)
            q, v = step.state(t, robot.model)
            work += 0.5 * h * w * float(control(t, q, v, contacts) @ v)
    data = robot.model.createData()
    energy = [pin.computeMechanicalEnergy(robot.model, data, q, v) for q, v in ((result.q[0], result.v[0]),
                                                                               (result.q[-1], result.v[-1]))]
    lost = sum(e.energy_lost for e in strikes)
    assert lost > 0.1 and abs(work) > 0.1  # both terms matter
    assert energy[1] - energy[0] == pytest.approx(work - lost, abs=1e-8 * max(1.0, abs(work)))  # 1.2e-9 J of 12 J


def test_trot_world_references_are_consistent_with_their_derivatives_and_land_as_documented():
    """foot_reference's velocity and acceleration against central differences of its position (step 1e-5 s:
    truncation ~1e-10 relative; rounding ~4e-17 m / h^2 = 4e-7 m/s^2 on the acceleration); the swing leaves and lands
    as its docstring says."""
    robot = bi.load("solo12")
    scenario = bi.legged.SCENARIOS["solo12_trot"]
    trot = scenario.controller(robot, scenario.feet)
    swing, h = (1.0 - trot.duty) * trot.period, 1e-5
    for k in range(4):
        for t in np.linspace(trot.start + 1.05 * trot.period, trot.start + 3 * trot.period, 157):
            s = trot._phase(k, t)
            if s / (1.0 - trot.duty) < 0.08 or min(abs(s - b) for b in (1.0 - trot.duty, 1.0)) < 0.02:
                continue  # held until s0 (~0.05 of the swing; its velocity is then the lift's start), the landing
            (p0, _, _), (p, v, a), (p1, _, _) = (trot.foot_reference(t + d, k) for d in (-h, 0.0, h))
            np.testing.assert_allclose(v, (p1 - p0) / (2 * h), atol=1e-6)
            np.testing.assert_allclose(a, (p1 - 2 * p + p0) / h**2, atol=1e-5 * max(1.0, np.abs(a).max()))
    t_land = trot.start + 2 * trot.period + swing  # FL's swing (phase 0 at start + n T) ends here
    p, v, a = trot.foot_reference(t_land - 1e-12, 0)
    rate = 1.0 / ((1.0 - 0.05 / (1.0 + np.sqrt(trot.pull / trot._weight))) * swing)
    np.testing.assert_allclose(v, [-trot.retraction * trot.depth * rate, 0.0, -trot.depth * rate], rtol=1e-6)
    assert abs(p[2]) < 1e-9 and a[2] < 0  # on the ground, pressing down
    stance, _, _ = trot.foot_reference(t_land + 1e-12, 0)
    assert abs(stance[0] - p[0]) < 1e-9 and stance[2] == pytest.approx(-trot.depth)  # the foothold it landed on
