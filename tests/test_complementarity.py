"""Contact changes decided by complementarity, simultaneous strikes as one impact problem, Coulomb friction.

Every check is made from pinocchio directly (Jacobians, forward and impulse dynamics, energies), not from
the quantities the simulator logs about itself: complementarity at every strike and release, no penetration
at any stored sample, impulses in their friction cones, kinetic energy never gained, the energy bookkeeping
of the controller's work, and the momentum jump equal to the impulses' wrench moved to the group's frame.
"""

from __future__ import annotations

import functools
import itertools
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.cli import main
from bundleimpact.hybrid.complementarity import solve_forces, solve_impulses
from bundleimpact.hybrid.contacts import DEFAULT_FRICTION
from bundleimpact.tolerances import COMPLEMENTARITY_TOL, INTEGRATOR_TOL, SURFACE_TOL
from tests.conftest import assert_close

FEET = {"anymal": ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"], "solo12": ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"],
        "go2": ["FL_foot", "FR_foot", "RL_foot", "RR_foot"], "talos": ["left_sole_link", "right_sole_link"]}
KP_PER_KG = 10.0
"""Joint stiffness [N m / rad] per kg of robot: stiff enough to stand after a 5 cm drop (damping kp / 10 s)."""


def _pd(robot: bi.Robot, kp: float):  # noqa: ANN202
    """tau = kp (q0 - q) - (kp / 10) v on the joints, none on the base (a user's joint PD)."""
    model, ref = robot.model, np.array(robot.q0)

    def control(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = np.zeros(model.nv)
        tau[6:] = kp * pin.difference(model, q, ref)[6:] - 0.1 * kp * v[6:]
        return tau

    return control


@functools.cache
def _drop(name: str, t_final: float, vx: float = 0.0, friction: float | None = DEFAULT_FRICTION):  # noqa: ANN202
    """``name`` dropped with its lowest foot 5 cm up, joints under `_pd`; (robot, guards, result)."""
    robot = bi.load(name)
    kind = "flat" if name == "talos" else "point"
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in FEET[name]]
    q = np.array(robot.q0)
    q[2] += 0.05 - min(g.value(q) for g in guards)
    v = np.zeros(robot.model.nv)
    v[0] = vx
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, kind, friction=friction)]) for g in guards]
    mass = sum(i.mass for i in robot.model.inertias)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2"))
    result = bi.simulate(robot, q, v, t_final=t_final, guards=resets, control=_pd(robot, KP_PER_KG * mass),
                         bundle=bundle, max_step=0.01)
    return robot, guards, result


DROPS = [("anymal", 1.5), ("solo12", 1.5), ("go2", 1.5), ("talos", 0.25)]


def _jacobians(robot: bi.Robot, q: np.ndarray, frames) -> list[np.ndarray]:
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return [pin.getFrameJacobian(robot.model, data, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED) for f in frames]


@pytest.mark.parametrize(("name", "t_final"), DROPS, ids=[d[0] for d in DROPS])
def test_a_dropped_robot_under_joint_pd_lands_and_stands_to_t_final(name, t_final):
    robot, guards, run = _drop(name, t_final)
    assert run.status == "finished", run.message
    assert run.t_final == pytest.approx(t_final, abs=1e-9)
    strikes = run.impacts
    assert strikes, "no landing"
    # the feet land together: one impact problem for all of them, not sequential resets
    assert sorted(strikes[0].guard_indices) == list(range(len(guards)))
    assert set(strikes[0].contact_frames) == set(FEET[name])
    # stood: every foot on the ground at the end, the base still up
    for g in guards:
        assert abs(g.value(run.q[-1])) < 1e-6
    assert run.q[-1][2] > 0.5 * robot.q0[2]


@pytest.mark.parametrize(("name", "t_final"), DROPS, ids=[d[0] for d in DROPS])
def test_no_stored_sample_penetrates_the_ground(name, t_final):
    _, guards, run = _drop(name, t_final)
    # the located event sits within 2 event_tol after the crossing: |dh v| 2 event_tol below the surface
    allowed = SURFACE_TOL
    worst = min(g.value(q) for g in guards for q in run.q)
    assert worst >= -allowed, f"a foot {worst:.2e} m below the ground"


@pytest.mark.parametrize(("name", "t_final"), DROPS, ids=[d[0] for d in DROPS])
def test_every_strike_satisfies_complementarity_cone_and_energy(name, t_final):
    robot, _, run = _drop(name, t_final)
    model = robot.model
    data = model.createData()
    for ev in run.impacts:
        n = len(ev.contact_frames)
        assert ev.contact_impulses.shape == (6 * n,)
        Js = _jacobians(robot, ev.q, ev.contact_frames)
        gen = np.zeros(model.nv)
        for f, J in zip(ev.contact_frames, Js, strict=True):
            p = ev.impulse_of(f)
            lam_n, tang = p[2], math.hypot(p[0], p[1])
            vn = float((J @ ev.v_plus)[2])
            scale = max(1e-3, float(np.abs(ev.contact_impulses).max()))
            assert lam_n >= -COMPLEMENTARITY_TOL * scale, f"{f} pulled by {lam_n:.2e} N s at t = {ev.time}"
            assert vn >= -1e-9, f"{f} enters the ground at {vn:.2e} m/s"
            assert abs(lam_n * vn) <= 1e-9 * scale, f"{f}: lambda_n v_n = {lam_n * vn:.2e}"
            assert tang <= DEFAULT_FRICTION * lam_n * (1 + COMPLEMENTARITY_TOL) + 1e-15, f"{f} outside its cone"
            if f not in ev.released:  # held: the foot is at rest after the strike
                assert_close(J[:3] @ ev.v_plus, np.zeros(3), atol=1e-9, what=f"{f} velocity after")
            gen += J.T @ p
        # M (v+ - v-) = sum J^T p: the logged impulses are the impact's
        M = pin.crba(model, data, ev.q)
        M = np.triu(M) + np.triu(M, 1).T
        assert_close(M @ (ev.v_plus - ev.v_minus), gen, atol=1e-9 * max(1.0, float(np.abs(gen).max())),
                     what="M dv = J^T p")
        lost = 0.5 * ev.v_minus @ M @ ev.v_minus - 0.5 * ev.v_plus @ M @ ev.v_plus
        assert ev.energy_lost == pytest.approx(lost, rel=1e-9, abs=1e-12)
        assert ev.energy_lost > 0.0  # a plastic strike of approaching feet loses energy, never gains it


@pytest.mark.parametrize(("name", "t_final"), DROPS[:3], ids=[d[0] for d in DROPS[:3]])
def test_momentum_jump_is_the_impulse_wrench_in_the_group_frame(name, t_final):
    """se(2) on flat ground: p_x, p_y jump by the tangential impulses, L_z by their moment about the z axis."""
    robot, _, run = _drop(name, t_final, vx=0.4)  # (solo12 slips later, at 0.108 s: the strike is checked)
    data = robot.model.createData()
    assert run.impacts
    for ev in run.impacts:
        pin.framesForwardKinematics(robot.model, data, ev.q)
        expected = np.zeros(3)
        for f in ev.contact_frames:
            p = ev.impulse_of(f)
            r = data.oMf[robot.frame_id(f)].translation
            moment = np.cross(r, p[:3]) + p[3:]
            expected += [p[0], p[1], moment[2]]
        assert np.abs(expected[:2]).max() > 1e-3  # the feet do stop sliding forward: a real check
        assert_close(ev.momentum_jump, expected, atol=1e-9 * max(1.0, float(np.abs(expected).max())),
                     what="se(2) momentum jump")


def test_energy_bookkeeping_work_of_the_controller():
    """E(T) - E(0) = int tau . v dt - sum of the strikes' losses (contacts at rest do no work)."""
    robot, _, run = _drop("anymal", 1.5)
    model, data = robot.model, robot.model.createData()
    mass = sum(i.mass for i in model.inertias)
    control = _pd(robot, KP_PER_KG * mass)
    nodes, weights = np.polynomial.legendre.leggauss(6)
    work = 0.0
    for s in run.steps:
        h = s.t1 - s.t0
        for x, w in zip(nodes, weights, strict=True):
            t = s.t0 + 0.5 * h * (x + 1.0)
            q, v = s.state(t, model)
            work += 0.5 * h * w * float(control(t, q, v) @ v)

    def energy(q, v):  # noqa: ANN001, ANN202
        return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)

    lost = sum(e.energy_lost for e in run.impacts)
    change = energy(run.q[-1], run.v[-1]) - energy(run.q[0], run.v[0])
    scale = energy(run.q[0], run.v[0]) - pin.computePotentialEnergy(model, data, run.q[-1])  # the energy moved
    assert lost > 0.0
    # to the integrator's tolerance (rtol = atol = INTEGRATOR_TOL = 1e-10): measured 9e-11 J of 16 J
    assert abs(change - (work - lost)) <= 10 * INTEGRATOR_TOL * abs(scale), (change, work, lost)


def _random_impact_problems(name: str, count: int, seed: int):  # noqa: ANN202
    robot = bi.load(name)
    rng = np.random.default_rng(seed)
    contacts = [bi.Contact(robot, f, "point", friction=None) for f in FEET[name]]  # sticking rows: the LCP
    for _ in range(count):
        q = pin.integrate(robot.model, np.array(robot.q0), 0.2 * rng.standard_normal(robot.model.nv))
        v = rng.standard_normal(robot.model.nv)
        yield robot, contacts, q, v


def _conditions(robot, contacts, q, v_plus, impulses, held, vn_minus_floor):  # noqa: ANN001, ANN202
    """Violations of the impact complementarity (independent of the solver)."""
    bad = []
    Js = _jacobians(robot, q, [c.frame for c in contacts])
    for c, J, p, h, floor in zip(contacts, Js, impulses, held, vn_minus_floor, strict=True):
        vn = float((J @ v_plus)[2])
        if h and p[2] < -1e-9 * max(1.0, float(np.abs(p).max())):
            bad.append((c.frame, "pull", p[2]))
        if not h and (vn < floor - 1e-9 or np.abs(p).max() > 0):
            bad.append((c.frame, "sinks", vn))
        if h and abs(vn - floor) > 1e-9:
            bad.append((c.frame, "moves", vn))
    return bad


@pytest.mark.parametrize("restitution", [0.0, 0.5])
def test_impact_lcp_solution_satisfies_the_conditions_and_is_the_only_active_set_that_does(restitution):
    """On random states of solo12 (four candidate feet, random approach): the solution is complementary,
    and it is the largest of the 16 active sets that satisfy the conditions (brute force). Sticking
    tangential rows make the problem an LCP in the held set's normal rows only, so more than one set can
    satisfy them (or none); mostly one does."""
    solved = unique = 0
    for robot, contacts, q, v in _random_impact_problems("solo12", 12, seed=3):
        model, data = robot.model, robot.model.createData()
        sol = solve_impulses(robot, model.createData(), q, v, contacts, [restitution] * 4)
        Js = _jacobians(robot, q, [c.frame for c in contacts])
        vn_minus = [float((J @ v)[2]) for J in Js]
        floors = [-restitution * min(x, 0.0) for x in vn_minus]
        valid = []
        for mask in itertools.product([True, False], repeat=4):
            idx = [i for i in range(4) if mask[i]]
            if idx:
                J = np.vstack([Js[i][:3] for i in idx])
                Minv = np.linalg.inv(np.triu(pin.crba(model, data, q)) + np.triu(pin.crba(model, data, q), 1).T)
                target = np.concatenate([[0.0, 0.0, floors[i]] for i in idx])
                lam = np.linalg.solve(J @ Minv @ J.T, target - J @ v)
                v_plus = v + Minv @ J.T @ lam
                imp = [lam[3 * idx.index(i): 3 * idx.index(i) + 3] if mask[i] else np.zeros(3) for i in range(4)]
            else:
                v_plus, imp = v, [np.zeros(3)] * 4
            if not _conditions(robot, contacts, q, v_plus, imp, mask, floors):
                valid.append((mask, v_plus))
        if sol is None:
            assert not valid
            continue
        solved += 1
        masks = [m for m, _ in valid]
        assert sol.held in masks and sum(sol.held) == max(sum(m) for m in masks)  # the largest valid held set
        assert_close(sol.v_plus, dict(valid)[sol.held], atol=1e-9 * max(1.0, float(np.abs(v).max())), what="v+")
        assert not _conditions(robot, contacts, q, sol.v_plus, sol.impulses, sol.held, floors)
        unique += len(valid) == 1
    assert solved >= 6 and unique >= solved // 2


def test_force_lcp_releases_exactly_the_feet_that_would_pull():
    """At rest on four feet with random torques: held feet push (f_n >= 0), released ones accelerate up."""
    robot = bi.load("solo12")
    model, data = robot.model, robot.model.createData()
    contacts = [bi.Contact(robot, f, "point") for f in FEET["solo12"]]
    rng = np.random.default_rng(5)
    q = np.array(robot.q0)
    v = np.zeros(model.nv)
    released = 0
    for _ in range(10):
        tau = np.zeros(model.nv)
        tau[6:] = 3.0 * rng.standard_normal(model.nv - 6)
        sol = solve_forces(robot, model.createData(), q, v, tau, contacts)
        if sol is None:
            continue
        held = [c for c, h in zip(contacts, sol.held, strict=True) if h]
        Js = _jacobians(robot, q, [c.frame for c in contacts])
        if held:
            J = np.vstack([Js[i][:3] for i in range(4) if sol.held[i]])
            pin.computeAllTerms(model, data, q, v)
            a = pin.forwardDynamics(model, data, tau, J, np.zeros(J.shape[0]), 0.0)  # drift 0 at v = 0
            lam = np.array(data.lambda_c)
        else:
            a, lam = pin.aba(model, data, q, v, tau), np.zeros(0)
        k = 0
        for i in range(len(contacts)):
            if sol.held[i]:
                assert lam[3 * k + 2] >= -1e-9 * max(1.0, float(np.abs(lam).max()))
                k += 1
            else:
                released += 1
                assert float(Js[i][2] @ a) >= -1e-9 * max(1.0, float(np.abs(a).max()))
    assert released > 0


def test_a_passive_collapse_starts_to_slide_on_the_cone_edge_and_names_the_contact():
    """The passive anymal lands on four feet; its first slip event is where a foot's sticking force reaches the
    edge of the mu = 0.8 cone (|f_t| / (mu f_n) = 1 by pinocchio's constrained dynamics there), and the run goes
    on sliding past where it used to stop (0.207 s); if it stops, "slipping" names a contact."""
    robot = bi.load("anymal")
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in FEET["anymal"]]
    q = np.array(robot.q0)
    q[2] += 0.05 - min(g.value(q) for g in guards)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "point", friction=0.8)]) for g in guards]
    run = bi.simulate(robot, q, np.zeros(robot.model.nv), t_final=0.6, guards=resets)
    (strike,) = [e for e in run.events if e.time < 0.15]
    assert strike.kind == "impact" and set(strike.contact_frames) == set(FEET["anymal"]) and not strike.released
    slip = run.events[1]
    assert slip.kind == bi.EventKind.SLIP == "slip"
    (frame,) = slip.contact_frames
    held = list(FEET["anymal"])
    J = np.vstack([j[:3] for j in _jacobians(robot, slip.q, held)])
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, slip.q, slip.v_minus, np.zeros(robot.model.nv))
    gamma = np.concatenate([pin.getFrameClassicalAcceleration(robot.model, data, robot.frame_id(f),
                                                              pin.LOCAL_WORLD_ALIGNED).linear for f in held])
    pin.computeAllTerms(robot.model, data, slip.q, slip.v_minus)
    pin.forwardDynamics(robot.model, data, np.zeros(robot.model.nv), J, gamma, 0.0)
    f = np.array(data.lambda_c)[3 * held.index(frame): 3 * held.index(frame) + 3]
    assert math.hypot(f[0], f[1]) / (0.8 * f[2]) == pytest.approx(1.0, abs=1e-6)
    assert run.t_final > 0.4
    assert run.status in (bi.Status.FINISHED, bi.Status.SLIPPING)
    if run.status == bi.Status.SLIPPING:
        assert re.search(r"contact '(\w+)'", run.message), run.message


def test_contact_friction_is_validated_and_documented():
    robot = bi.load("solo12")
    assert bi.Contact(robot, "FL_FOOT").friction == DEFAULT_FRICTION
    assert bi.Contact(robot, "FL_FOOT", friction=None).friction is None
    assert bi.Contact(robot, "FL_FOOT", friction=math.inf).friction is None
    assert bi.Contact(robot, "FL_FOOT", friction=0.3).cone_ratio(np.array([0.3, 0.4, 5.0])) == pytest.approx(
        0.5 / 1.5)
    for bad in (-0.1, math.nan, "high"):
        with pytest.raises(bi.InvalidInputError, match="friction"):
            bi.Contact(robot, "FL_FOOT", friction=bad)


README = Path(__file__).parent.parent / "README.md"


def test_the_readme_anymal_drop_runs_to_its_end(tmp_path, capsys):
    text = README.read_text()
    block = re.search(r"(bundleimpact simulate anymal .*?)\n(?!\s)", text, re.S)
    assert block, "the README's anymal drop command"
    command = block[1].replace("\\\n", " ").split()
    command = [c.strip("'") for c in command if c != "\\"]
    args = command[1:]
    if "--html" in args:  # the playback page (44 MB of meshes) is not what is tested here
        i = args.index("--html")
        del args[i : i + 2]
    args += ["--json", "-o", str(tmp_path / "anymal.npz")]
    t_final = float(args[args.index("--t-final") + 1])
    assert t_final >= 0.6  # past the 0.29 s where a released foot used to stop it
    assert main(args) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "finished" and out["t_final"] == pytest.approx(t_final)
    described = re.search(r"The anymal drop above .*?(\d+) impact problem", text, re.S)
    assert described, "the README describes the anymal drop's run"
    assert out["impacts"] == int(described[1])
    numbers = re.search(r"(-?\d+\.\d+) N s along x; (\d+\.\d+) J of kinetic energy lost", text)
    assert numbers, "the README gives the strike's momentum jump and energy loss"
    strike = out["events"][0]
    assert strike["momentum_jump"][0] == pytest.approx(float(numbers[1]), abs=0.005)
    assert strike["energy_lost"] == pytest.approx(float(numbers[2]), abs=0.05)


@functools.cache
def _lift_diagonal(t_final: float):  # noqa: ANN202
    """solo12 standing on sticking feet (friction=None) bends two diagonal knees over t in [0.4, 0.8] s: those feet
    lift off, swing and come back down."""
    robot = bi.load("solo12")
    model = robot.model
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in FEET["solo12"]]
    q = np.array(robot.q0)
    q[2] += 0.05 - min(g.value(q) for g in guards)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "point", friction=None)]) for g in guards]
    kp = KP_PER_KG * sum(i.mass for i in model.inertias)
    knees = [model.joints[robot.joint_id(k)].idx_q for k in ("FL_KFE", "HR_KFE")]
    posture = np.array(robot.q0)

    def control(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        ref = posture.copy()
        s = math.sin(math.pi * (t - 0.4) / 0.4) ** 2 if 0.4 < t < 0.8 else 0.0
        for i in knees:
            ref[i] += math.copysign(0.3, posture[i]) * s
        tau = np.zeros(model.nv)
        tau[6:] = kp * (ref[7:] - q[7:]) - 0.1 * kp * v[6:]
        return tau

    run = bi.simulate(robot, q, np.zeros(model.nv), t_final=t_final, guards=resets, control=control, max_step=0.01)
    return robot, guards, control, run


def test_feet_lift_off_by_complementarity_and_are_not_stopped_at_release():
    robot, guards, control, run = _lift_diagonal(0.8)
    model, data = robot.model, robot.model.createData()
    assert run.status == "finished", run.message
    lifts = [e for e in run.events if e.kind == "lift-off"]
    assert lifts and {f for e in lifts for f in e.released} == {"FL_FOOT", "HR_FOOT"}
    assert min(g.value(q) for g in guards for q in run.q) >= -SURFACE_TOL
    lifted = run.sample([0.6])[0][0]
    assert min(g.value(lifted) for g in guards if g.frame in ("FL_FOOT", "HR_FOOT")) > 1e-3  # separated
    active = list(FEET["solo12"])
    for ev in lifts:
        held = [f for f in active if f not in ev.released]
        tau = control(ev.time, ev.q, ev.v_plus)
        Js = dict(zip(active, _jacobians(robot, ev.q, active), strict=True))
        pin.forwardKinematics(model, data, ev.q, ev.v_plus, np.zeros(model.nv))
        drift = {f: pin.getFrameClassicalAcceleration(model, data, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED).linear
                 for f in active}
        pin.computeAllTerms(model, data, ev.q, ev.v_plus)
        J = np.vstack([Js[f][:3] for f in held])
        a = pin.forwardDynamics(model, data, tau, J, np.concatenate([drift[f] for f in held]), 0.0)
        lam = np.array(data.lambda_c).reshape(-1, 3)
        assert lam[:, 2].min() >= -1e-6 * np.abs(lam).max(), "a held foot pulls after the release"
        for f in ev.released:
            sep = float(Js[f][2] @ a + drift[f][2])
            assert sep >= -1e-6 * max(1.0, float(np.abs(a).max())), f"{f} released into the ground: {sep:.3e}"
        active = held


def test_a_foot_that_comes_back_is_a_new_strike():
    _, _, _, run = _lift_diagonal(1.0)
    lift = next(e for e in run.events if e.kind == "lift-off")
    back = [e for e in run.impacts if e.time > lift.time]
    assert back and back[0].name == "HR_FOOT.z >= 0" and back[0].contact_frames[0] == "HR_FOOT"
    for f in back[0].contact_frames:  # complementary: the planted feet are pushed (or released), never pulled
        assert back[0].impulse_of(f)[2] >= -COMPLEMENTARITY_TOL * float(np.abs(back[0].contact_impulses).max())
    assert back[0].energy_lost > 0.0
    # FL comes down next; with three feet planted no sticking set is complementary: it would slide, and these
    # feet stick whatever their force (friction=None); named as such, not as flat contacts
    assert run.status == "slipping" and "no stick or release mode is consistent, and these cannot slide" in \
        run.message and "have friction=None, which sticks whatever the force" in run.message, run.message
    assert "flat" not in run.message, run.message
