"""Hybrid simulation: accuracy of the flow, event location, resets, Zeno, grazing, contacts and lift-off."""

from __future__ import annotations

import dataclasses
import json
import math
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close
from points import BALL
from trees import random_tree

import bundleimpact as bi

G = 9.81


@pytest.fixture(scope="module")
def ball():
    return bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")


def test_free_flight_is_exact_on_a_parabola(ball):
    res = bi.simulate(ball, [0.0, 1.0], [1.0, 2.0], t_final=0.7)
    assert res.status == "finished" and res.t_final == pytest.approx(0.7, abs=1e-15)
    times = np.linspace(0, 0.7, 15)
    q, v = res.sample(times)
    assert_close(q[:, 1], 1.0 + 2.0 * times - 0.5 * G * times**2, atol=1e-11, what="dense output z")
    assert_close(v[:, 1], 2.0 - G * times, atol=1e-11, what="dense output vz")



def test_sample_takes_a_list_of_times_only(ball):
    res = bi.simulate(ball, [0.0, 1.0], [1.0, 2.0], t_final=0.1)
    q, v = res.sample([])
    assert q.shape == (0, 2) and v.shape == (0, 2)  # no times: empty rows of the state's width
    for bad in ([True], ["a"], [1j], [[0.0]], "abc", [math.nan]):
        with pytest.raises(bi.InvalidInputError, match="times"):
            res.sample(bad)


def test_bouncing_ball_event_times_and_zeno(ball):
    """Restitution 0.5 from 1 m: impacts at t1 (1 + 2e + 2e^2 + ...), accumulating at t1 (1 + e)/(1 - e)."""
    e, H = 0.5, 1.0
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(
        ball, [0.0, H], [0.0, 0.0], t_final=5.0, guards=[bi.Reset(floor, bi.ElasticImpact(floor, restitution=e))]
    )
    t1 = math.sqrt(2 * H / G)
    expected = t1 + np.cumsum([0.0] + [2 * t1 * e**k for k in range(1, len(res.impacts))])
    times = [ev.time for ev in res.impacts]
    assert abs(times[0] - t1) < 2e-12  # within 2 event_tol (1e-12 s); later bounces carry earlier errors
    assert_close(times, expected, atol=1e-10, what="impact times")
    assert res.status == "zeno"
    assert abs(res.zeno_time - t1 * (1 + e) / (1 - e)) < 1e-6
    assert "Zeno" in res.message
    for ev in res.impacts:  # dh v+ = -e dh v-
        assert ev.v_plus[1] == pytest.approx(-e * ev.v_minus[1], rel=1e-12)


def test_elastic_ball_never_fires_twice_at_one_instant(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=3.0, guards=[floor])
    gaps = np.diff([ev.time for ev in res.impacts])
    assert len(res.impacts) == 5 and res.status == "finished"  # at t1 (1, 3, 5, 7, 9), t1 = 0.319 s
    assert_close(gaps, np.full(len(gaps), 2 * math.sqrt(2 * 0.5 / G)), atol=1e-11)


def test_grazing_is_reported_not_bounced(ball):
    """On the floor at rest, gravity pulls in: dh v = 0 at the impact."""
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.0], [1.0, 0.0], t_final=1.0, guards=[floor])
    assert res.status == "grazing" and not res.impacts
    assert res.t_final == pytest.approx(0.0, abs=1e-12)


def test_plastic_impact_on_a_guard_becomes_a_resting_contact(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(
        ball, [0.0, 0.2], [0.0, 0.0], t_final=1.0, guards=[bi.Reset(floor, bi.ElasticImpact(floor, restitution=0.0))]
    )
    assert len(res.impacts) == 1 and res.status == "grazing" and "resting contact" in res.message
    assert res.impacts[0].time == pytest.approx(math.sqrt(0.4 / G), abs=2e-12)  # within 2 event_tol
    assert res.t_final - res.impacts[0].time < 1e-4  # stopped once it sinks 1e-9 m below the floor


def test_leaving_a_guard_does_not_fire(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.0], [0.0, 1.0], t_final=0.15, guards=[floor])
    assert res.status == "finished" and not res.impacts


def test_initial_state_inside_a_guard_is_refused(ball):
    with pytest.raises(bi.InvalidInputError, match="inside guard"):
        bi.simulate(ball, [0.0, -0.1], [0.0, 0.0], t_final=1.0, guards=[bi.JointGuard(ball, "z", 0.0)])
    with pytest.raises(bi.InvalidInputError):
        bi.simulate(ball, [0.0, 1.0], [0.0, math.nan], t_final=1.0)
    with pytest.raises(bi.InvalidInputError):
        bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=-1.0)


def test_caps_stop_the_run(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=100.0, guards=[floor], max_impacts=3)
    assert res.status == "impact_cap" and len(res.impacts) == 3
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=100.0, guards=[floor], max_steps=5)
    assert res.status == "step_cap"


def test_pendulum_cart_between_two_stops_keeps_energy_and_cart_momentum():
    """100 elastic impacts on the pole stops: energy to 1e-9 relative, p_x across each impact to 1e-10."""
    robot = bi.load("pendulum_cart")
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    stops = [bi.JointGuard(robot, "theta", -0.5), bi.JointGuard(robot, "theta", 0.5, limit="upper")]
    res = bi.simulate(
        robot,
        [0.0, 1.0, 0.0],
        [0.3, 3.0],
        t_final=1000.0,
        guards=stops,
        bundle=bundle,
        max_impacts=100,
        rtol=1e-12,
        atol=1e-12,
    )
    assert res.status == "impact_cap" and len(res.impacts) == 100
    data = robot.model.createData()
    energy = np.array([pin.computeMechanicalEnergy(robot.model, data, q, v) for q, v in zip(res.q, res.v, strict=True)])
    assert np.ptp(energy) / abs(energy[0]) < 1e-9
    p_x = bundle.momentum(res.q[0], res.v[0])[0]
    for ev in res.impacts:
        assert abs(ev.momentum_jump[0]) < 1e-10 * abs(p_x)
        assert abs(stops[0].value(ev.q) * stops[1].value(ev.q)) < 1e-11  # on one of the stops
    # the rail shift is a symmetry of L, so the flow keeps p_x too (Noether), to the integrator's tolerance
    traj = np.array([bundle.momentum(q, v)[0] for q, v in zip(res.q, res.v, strict=True)])
    assert np.ptp(traj) < 1e-9 * abs(p_x)


def test_free_floating_tree_keeps_se3_momentum_across_joint_limit_impacts():
    """Zero gravity, a random free-floating tree hitting its own joint limits: hybrid Noether for SE(3)."""
    rng = np.random.default_rng(4)
    robot = random_tree(rng, n_links=5)
    robot.model.gravity.linear = np.zeros(3)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se3"))
    joints = [n for n, j in zip(robot.model.names[2:], robot.model.joints[2:], strict=True) if j.nq == 1][:3]
    guards = [bi.JointGuard(robot, n, -0.3) for n in joints] + [
        bi.JointGuard(robot, n, 0.3, limit="upper") for n in joints
    ]
    q0 = pin.neutral(robot.model)
    v0 = rng.normal(size=robot.model.nv) * 2.0
    res = bi.simulate(robot, q0, v0, t_final=5.0, guards=guards, bundle=bundle, max_impacts=40, rtol=1e-11, atol=1e-11)
    assert len(res.impacts) >= 10
    J0 = bundle.momentum(q0, v0)
    for ev in res.impacts:
        assert np.linalg.norm(ev.momentum_jump) < 1e-10 * np.linalg.norm(J0)
    # the quaternion stays unit, and J is kept by the flow too
    assert_close(np.linalg.norm(res.q[:, 3:7], axis=1), np.ones(len(res.q)), atol=1e-12)
    J = np.array([bundle.momentum(q, v) for q, v in zip(res.q, res.v, strict=True)])
    assert np.abs(J - J0).max() < 1e-8 * np.linalg.norm(J0)


def test_lift_off_when_the_normal_force_vanishes(ball):
    """A ball pinned to the floor, pulled up by F = k t: it lifts off at t = m g / k."""
    k = 50.0
    contact = bi.Contact(ball, "ball", "planar")
    res = bi.simulate(
        ball, [0.0, 0.0], [0.0, 0.0], t_final=1.0, contacts=[contact], control=lambda t, q, v: np.array([0.0, k * t])
    )
    lift = [e for e in res.events if e.kind == "lift-off"]
    assert len(lift) == 1 and lift[0].name == "ball"
    assert lift[0].time == pytest.approx(2.0 * G / k, abs=1e-9)
    # held on the floor until t*, then it flies from rest at z = 0 under k t / m - g:
    # z(t) = k (t^3 - t*^3) / (6 m) - k t*^2 (t - t*) / (2 m) - g (t - t*)^2 / 2
    m, ts = pin.computeTotalMass(ball.model), 2.0 * G / k
    q, _ = res.sample([0.1, 0.3, 0.39])
    assert_close(q[:, 1], np.zeros(3), atol=1e-15, what="z held on the floor before lift-off")
    times = np.array([0.4, 0.5, 0.8, 1.0])
    q, _ = res.sample(times)
    z = k * (times**3 - ts**3) / (6 * m) - k * ts**2 * (times - ts) / (2 * m) - G * (times - ts) ** 2 / 2
    assert (z > 0).all()
    assert_close(q[:, 1], z, atol=1e-8, what="z in flight after lift-off")


def test_contact_drop_of_bolt_logs_momentum_jumps_equal_to_impulses():
    """Plastic point-foot strikes: the jump of the linear momentum equals the summed contact impulses."""
    robot = bi.load("bolt")
    feet = ["FL_FOOT", "FR_FOOT"]
    q = np.array(robot.q0)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    q[2] += 0.05 - min(data.oMf[robot.frame_id(f)].translation[2] for f in feet)
    v = np.zeros(robot.model.nv)
    v[0] = 0.3  # sliding forward: the plastic strikes also stop the feet sliding
    with pytest.warns(bi.NotASymmetryWarning):  # gravity breaks the vertical translation
        bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "translations"))
    resets = [bi.Reset(bi.FrameGuard(robot, f, [0, 0, 1], 0.0), add=[bi.Contact(robot, f, "point")]) for f in feet]
    res = bi.simulate(robot, q, v, t_final=0.15, guards=resets, bundle=bundle, max_step=0.01)
    assert res.status == "finished" and len(res.impacts) == 1  # both feet at once: one impact problem
    assert res.impacts[0].guard_indices == (0, 1) and set(res.impacts[0].contact_frames) == set(feet)
    assert res.impacts[0].time == pytest.approx(math.sqrt(2 * 0.05 / G), abs=1e-9)  # free fall first
    for ev in res.impacts:
        linear = ev.impulse.reshape(-1, 3).sum(axis=0)
        assert_close(ev.momentum_jump, linear, atol=1e-10, what="momentum jump vs impulse")
        mass = bundle.locked_inertia(ev.q)[0, 0]
        assert_close(ev.connection_jump, linear / mass, atol=1e-10, what="CoM velocity jump")


def test_solo12_in_zero_gravity_keeps_se3_momentum_across_its_joint_limits():
    """A real robot (example-robot-data's solo12), floating, its knees hitting their limits."""
    robot = bi.load("solo12", gravity=0)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se3"))
    q0 = np.array(robot.q0)
    knees = [n for n in robot.joint_names if n.endswith("KFE")]
    guards = []
    for name in knees:
        angle = q0[robot.model.joints[robot.joint_id(name)].idx_q]
        guards += [bi.JointGuard(robot, name, angle - 0.3), bi.JointGuard(robot, name, angle + 0.3, limit="upper")]
    v0 = np.random.default_rng(12).normal(size=robot.model.nv) * 3.0
    res = bi.simulate(robot, q0, v0, t_final=1.0, guards=guards, bundle=bundle, max_impacts=30)
    assert len(res.impacts) >= 5
    J0 = np.linalg.norm(bundle.momentum(q0, v0))
    assert max(np.linalg.norm(ev.momentum_jump) for ev in res.impacts) < 1e-10 * J0


def test_lift_off_inside_a_long_step_is_found(ball):
    """F = 22 sin^8(pi t) exceeds m g = 19.62 N only near t = 0.5 s, inside what would be one long step."""
    contact = bi.Contact(ball, "ball", "planar")
    res = bi.simulate(ball, [0.0, 0.0], [0.0, 0.0], t_final=1.0, contacts=[contact],
                      control=lambda t, q, v: np.array([0.0, 22.0 * math.sin(math.pi * t) ** 8]),
                      guards=[bi.JointGuard(ball, "z", 0.0)])
    lift = [e for e in res.events if e.kind == "lift-off"]
    # 22 sin^8(pi t) = 2 g  at  t* = asin((2 g / 22)^(1/8)) / pi
    assert len(lift) == 1 and lift[0].time == pytest.approx(math.asin((2 * G / 22.0) ** 0.125) / math.pi, abs=1e-9)
    assert res.impacts and res.impacts[0].time > lift[0].time  # it comes down and bounces on the floor guard


@pytest.mark.parametrize("push", ["along and down", "along, pressed and let go"])
@pytest.mark.parametrize("z0", [0.0, -1e-16])
def test_a_guard_the_contacts_hold_does_not_fire_on_their_drift(ball, push, z0):
    """A ball held on the floor by a planar contact, the floor's guard z >= 0 watched: the contact keeps z at its
    anchor, where the steps' rounding may take it either side of zero, so the guard (its gradient in the contact's
    rows: held) does not fire while the contact holds (a located "crossing" there stopped the run grazing, or raised
    that a held guard cannot be struck); once the contact lets go, it catches the fall."""
    if push == "along and down":
        def control(t, q, v):
            return np.array([3.0 * math.cos(5.0 * t), -10.0 * (1.0 + t)])
    else:
        def control(t, q, v):
            return np.array([2.0, 22.0 * math.sin(math.pi * t) ** 8])
    res = bi.simulate(ball, [0.0, z0], [0.5, 0.0], t_final=1.0, contacts=[bi.Contact(ball, "ball", "planar")],
                      control=control, guards=[bi.JointGuard(ball, "z", 0.0)])
    assert res.status == "finished", res.message
    lift = [e.time for e in res.events if e.kind == "lift-off"]
    held_until = lift[0] if lift else 1.0
    times = np.linspace(0.0, held_until, 9)[:-1]
    assert_close(res.sample(times)[0][:, 1], np.full(len(times), z0), atol=1e-12, what="z while held")
    if push == "along and down":
        assert not lift and not res.impacts
    else:  # 22 sin^8(pi t) > m g near t = 0.5 s: it lifts off there and lands on the floor guard
        assert len(lift) == 1 and res.impacts and res.impacts[0].time > lift[0]


def test_a_contact_pulled_from_the_start_lifts_off_at_once(ball):
    contact = bi.Contact(ball, "ball", "planar")
    res = bi.simulate(ball, [0.0, 0.0], [0.0, 0.0], t_final=0.3, contacts=[contact],
                      control=lambda t, q, v: np.array([0.0, 30.0]))  # 30 N up > m g = 19.6 N
    lift = [e for e in res.events if e.kind == "lift-off"]
    assert len(lift) == 1 and lift[0].time == 0.0
    assert res.q[-1, 1] == pytest.approx(0.5 * (30.0 / 2.0 - G) * 0.3**2, abs=1e-9)


@pytest.mark.parametrize("v0", [3.5, 4.0, 6.0])
def test_a_guard_entered_and_left_within_one_step_still_fires(ball, v0):
    """A ceiling 1 cm below the apex of a parabola the integrator crosses in very few steps."""
    apex = v0**2 / (2 * G)
    ceiling = bi.JointGuard(ball, "z", apex - 0.01, limit="upper")
    res = bi.simulate(ball, [0.0, 0.0], [0.0, v0], t_final=2 * v0 / G, guards=[ceiling])
    assert len(res.impacts) == 1
    t_hit = (v0 - math.sqrt(v0**2 - 2 * G * (apex - 0.01))) / G
    assert res.impacts[0].time == pytest.approx(t_hit, abs=1e-9)


def test_a_start_just_inside_an_approached_guard_fires_at_once(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, -1e-16], [0.0, -1.0], t_final=0.5, guards=[floor])
    assert res.impacts and res.impacts[0].time == 0.0 and res.impacts[0].v_plus[1] == pytest.approx(1.0)


def test_a_continuous_joint_guard_ignores_the_antipode():
    """h = wrap(theta + 0.5) jumps from +pi to -pi at theta = pi - 0.5: spinning forward past it is no
    impact (the stop is then met from its inadmissible side, h rising through 0, which is not one either);
    spinning backward, the stop is hit."""
    robot = bi.load("pendulum_cart", gravity=0)
    stop = bi.JointGuard(robot, "theta", -0.5)
    forward = bi.simulate(robot, [0.0, 1.0, 0.0], [0.0, 12.0], t_final=1.0, guards=[stop])
    assert forward.status == "finished" and not forward.impacts
    backward = bi.simulate(robot, [0.0, 1.0, 0.0], [0.0, -12.0], t_final=1.0, guards=[stop])
    assert backward.status == "finished" and backward.impacts
    for ev in backward.impacts:
        assert abs(stop.value(ev.q)) < 1e-9


def test_both_sides_of_an_impact_are_recorded(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=0.4, guards=[floor])
    ev = res.impacts[0]
    rows = np.flatnonzero(res.t == ev.time)
    assert len(rows) == 2
    assert_close(res.v[rows[0]], ev.v_minus, atol=0.0) and assert_close(res.v[rows[1]], ev.v_plus, atol=0.0)


def test_bad_options_are_refused(ball):
    for option in ({"rtol": 0.0}, {"atol": -1.0}, {"event_tol": 0.0}, {"max_step": 0.0}):
        with pytest.raises(bi.InvalidInputError):
            bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=1.0, **option)
    with pytest.raises(bi.InvalidInputError, match="redundant"):  # a 3-D point contact on an x-z robot
        bi.simulate(ball, [0.0, 0.0], [0.0, 0.0], t_final=1.0, contacts=[bi.Contact(ball, "ball", "point")])


def test_the_end_of_a_run_samples_after_its_last_reset(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=5.0, guards=[bi.Reset(floor, terminal=True)])
    _, v = res.sample([res.t_final])
    assert_close(v[0], res.impacts[-1].v_plus, atol=0.0)


def test_a_ball_in_a_wedge_settles_its_sequential_impacts():
    """Zero gravity, a point mass in the x-z plane thrown into the corner of two walls at right angles:
    one reflection per wall at that instant, and it comes back the way it came (a corner reflector)."""
    robot = bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")
    robot.model.gravity.linear = np.zeros(3)
    a = math.radians(45.0)
    n1, n2 = np.array([math.sin(a), 0.0, math.cos(a)]), np.array([-math.sin(a), 0.0, math.cos(a)])
    walls = [bi.FunctionGuard(robot, lambda q, n=n: n[0] * q[0] + n[2] * q[1], lambda q, n=n: n[[0, 2]], name=f"w{i}")
             for i, n in enumerate((n1, n2))]
    res = bi.simulate(robot, [0.0, 0.5], [0.0, -1.0], t_final=1.0, guards=walls)
    hits = [e for e in res.impacts if abs(e.time - 0.5) < 1e-9]
    assert res.status == "finished" and len(hits) == 2 and hits[0].name != hits[1].name
    v_out = hits[-1].v_plus
    assert_close(v_out, [0.0, 1.0], atol=1e-12)
    assert n1[[0, 2]] @ v_out >= -1e-12 and n2[[0, 2]] @ v_out >= -1e-12  # leaves both walls
    assert np.linalg.norm(v_out) == pytest.approx(1.0, abs=1e-12)  # elastic: speed kept


# ------------------------------------------------------------ faults of the hybrid layer (issue 7)
@pytest.mark.parametrize("speed", [1e4, 1e6])
def test_a_fast_impact_lands_on_the_surface(ball, speed):
    """1e4 and 1e6 m/s into the floor: the event is placed on the floor and the bounce is exact (e = 1)."""
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 1.0], [0.0, -speed], t_final=0.01, guards=[floor])
    assert res.status == "finished" and len(res.impacts) == 1
    ev = res.impacts[0]
    assert abs(floor.value(ev.q)) < bi.tolerances.SURFACE_TOL
    assert ev.v_plus[1] == pytest.approx(-ev.v_minus[1], rel=1e-14)
    t_hit = 2.0 / (speed + math.sqrt(speed**2 + 2 * G))  # root of 1 - speed t - g t^2 / 2
    assert abs(ev.time - t_hit) < 2e-12  # within 2 event_tol


def test_a_fast_pendulum_lands_on_its_stop():
    """3e4 rad/s into the stop at 0.5 rad: every impact on the stop, |theta rate| kept (elastic)."""
    robot = bi.load("pendulum_cart")
    stop = bi.JointGuard(robot, "theta", 0.5, limit="upper")
    res = bi.simulate(robot, [0.0, 1.0, 0.0], [0.0, 3e4], t_final=1e-4, guards=[stop], max_impacts=3)
    assert res.impacts
    for ev in res.impacts:
        assert abs(stop.value(ev.q)) < bi.tolerances.SURFACE_TOL
        assert ev.v_minus[1] > 0.0 > ev.v_plus[1]


def test_a_huge_control_force_never_carries_the_state_through_the_floor(ball):
    """-1e14 N: the ball bounces on the floor every few steps and is never found below it."""
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=1e-5, guards=[floor], max_impacts=50,
                      control=lambda t, q, v: np.array([0.0, -1e14]))
    assert res.impacts
    assert res.q[:, 1].min() > -bi.tolerances.SURFACE_TOL


@pytest.mark.parametrize("tau", [lambda t, q, v: np.array([0.0, math.nan]), lambda t, q, v: np.array([0.0, math.inf]),
                                 lambda t, q, v: np.zeros(3), lambda t, q, v: "up"])
def test_a_bad_control_is_refused_with_its_time(ball, tau):
    with pytest.raises(bi.InvalidInputError, match=r"control .* at t = "):
        bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=1.0, control=tau)



@pytest.mark.parametrize("slot", ["guards", "contacts"])
def test_guards_and_contacts_that_are_no_list_are_refused(ball, slot):
    for bad in (5, 2.5, "theta>=0"):
        with pytest.raises(bi.InvalidInputError, match=f"{slot} must be"):
            bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=0.1, **{slot: bad})
    floor = bi.JointGuard(ball, "z", 0.0)
    one = bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=0.5, guards=floor)  # one guard: a list of it
    assert one.impacts and one.impacts[0].guard_index == 0


def test_a_finite_control_that_overflows_the_dynamics_is_refused():
    """1e300 N on a cart-pole: v ~ 1e297 within a step, its Coriolis terms ~ v^2 overflow (not a 'failure' status)."""
    cart = bi.load("pendulum_cart")
    with pytest.raises(bi.InvalidInputError, match=r"control torques up to 1e\+300 at t = 0 s .* overflow"):
        bi.simulate(cart, cart.q0, [0.3, -1.0], t_final=0.01, control=lambda t, q, v: np.array([1e300, 1e300]))
    res = bi.simulate(cart, cart.q0, [0.3, -1.0], t_final=0.01, control=lambda t, q, v: np.array([1e3, 1e3]))
    assert res.status == "finished"


def test_max_impacts_zero_applies_none(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=3.0, guards=[floor], max_impacts=0)
    assert res.status == "impact_cap" and not res.impacts
    assert res.t_final == pytest.approx(math.sqrt(1.0 / G), abs=2e-12)  # stopped at the first impact, not applied
    assert res.v[-1, 1] < 0.0


def test_a_bundle_of_another_robot_is_refused(ball):
    other = bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")
    bundle = bi.Bundle(other, bi.JointGroup(other, ["x"]))
    with pytest.raises(bi.InvalidInputError, match="bundle"):
        bi.simulate(ball, [0.0, 1.0], [1.0, 0.0], t_final=1.0, bundle=bundle)


@pytest.mark.parametrize("option", [{"rtol": 10.0}, {"atol": 10.0}, {"rtol": 1e-2}, {"rtol": 1e-20},
                                    {"rtol": math.nan}, {"event_tol": 1.0}, {"grazing_tol": -1.0},
                                    {"grazing_tol": 1.0}, {"zeno_window": 0}, {"zeno_window": 2.0},
                                    {"max_steps": 0}, {"max_steps": 1.5}, {"max_impacts": -1},
                                    {"max_impacts": True}, {"max_step": -1.0}, {"max_step": "1"}])
def test_every_option_is_validated(ball, option):
    with pytest.raises(bi.InvalidInputError, match=next(iter(option))):
        bi.simulate(ball, [0.0, 1.0], [0.0, 0.0], t_final=1.0, guards=[bi.JointGuard(ball, "z", 0.0)], **option)


def test_the_loosest_accepted_tolerance_keeps_the_cart_momentum():
    """rtol = atol = 1e-3 (the loosest accepted): the cart's momentum, a symmetry's, is kept to 1e-2."""
    robot = bi.load("pendulum_cart")
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    q0, v0 = np.array([0.0, 1.0, 0.0]), np.array([0.3, 3.0])
    res = bi.simulate(robot, q0, v0, t_final=20.0, bundle=bundle, rtol=1e-3, atol=1e-3,
                      guards=[bi.JointGuard(robot, "theta", -0.5), bi.JointGuard(robot, "theta", 0.5, limit="upper")])
    p0 = bundle.momentum(q0, v0)[0]
    drift = max(abs(bundle.momentum(q, v)[0] - p0) for q, v in zip(res.q, res.v, strict=True))
    assert drift < 1e-2 * abs(p0)


# ------------------------------------------------------------ one impulse problem with contacts (issue 13)
@pytest.fixture(scope="module")
def stance():
    """The compass gait just after a strike, its left foot pinned (planar contact on a 3 degree slope)."""
    from bundleimpact.gait.walker import Walker

    robot = bi.load("compass_gait")
    walker = Walker(robot, math.radians(3.0))
    q, v = walker.lift(np.array([0.2186688, -0.32338856, -1.09238359, -0.37737395]))
    return robot, walker, q, v


def test_an_elastic_stop_with_a_pinned_foot_is_one_impulse_problem(stance):
    """An elastic stop on the swing hip while the stance foot is pinned: the logged v+ is the recorded state,
    keeps the foot at rest and the energy (e = 1 on the stacked rows is a reflection in the mass metric), and the
    logged momentum jump is the bundle's on the recorded states."""
    robot, walker, q, v = stance
    stop = bi.JointGuard(robot, "right_hip", -0.35)
    bundle = walker.slope_bundle()
    res = bi.simulate(robot, q, v, t_final=1.0, contacts=[walker.contacts["left_foot"]], bundle=bundle,
                      guards=[bi.Reset(stop, terminal=True)])
    assert res.status == "finished" and len(res.impacts) == 1
    ev = res.impacts[0]
    assert_close(res.v[-1], ev.v_plus, atol=0.0, what="logged v+ = recorded state after the impact")
    assert_close(res.v[-2], ev.v_minus, atol=0.0, what="logged v- = recorded state before")
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, ev.q)
    assert_close(walker.contacts["left_foot"].jacobian(data) @ ev.v_plus, np.zeros(2), atol=1e-11)
    M = robot.mass_matrix(ev.q)
    assert ev.v_plus @ M @ ev.v_plus == pytest.approx(ev.v_minus @ M @ ev.v_minus, rel=1e-12)
    assert ev.v_plus[3] == pytest.approx(-ev.v_minus[3], rel=1e-12)  # the stop's row reversed
    assert_close(ev.momentum_jump, bundle.momentum(res.q[-1], res.v[-1]) - bundle.momentum(res.q[-2], res.v[-2]),
                 atol=1e-12, what="momentum jump on the recorded states")
    assert len(ev.impulse) == 3  # lambda on the stop, then the held foot's two impulse components


def test_a_rebounding_contact_impact_does_not_pin_its_frame(ball):
    """Reset(add=...) with a ContactImpact of restitution 0.5: the ball rebounds at half its speed and flies on
    (the map decides; no contact is made and no plastic projection removes the rebound)."""
    contact = bi.Contact(ball, "ball", "planar")
    floor = bi.JointGuard(ball, "z", 0.0)
    bounce = bi.Reset(floor, bi.ContactImpact(ball, [contact], restitution=0.5), add=[contact])
    res = bi.simulate(ball, [0.0, 0.5], [1.0, 0.0], t_final=0.5, guards=[bounce])
    ev = res.impacts[0]
    assert ev.v_plus[1] == pytest.approx(-0.5 * ev.v_minus[1], rel=1e-12)
    assert ev.v_plus[0] == pytest.approx(0.0, abs=1e-12)  # the tangential row is stopped (Newton on the normal)
    assert res.q[-1, 1] > 0.0 and not [e for e in res.events if e.kind == "lift-off"]  # it flies
    rows = np.flatnonzero(res.t == ev.time)
    assert_close(res.v[rows[1]], ev.v_plus, atol=0.0)


def test_a_plastic_contact_impact_pins_its_frame(ball):
    contact = bi.Contact(ball, "ball", "planar")
    floor = bi.JointGuard(ball, "z", 0.0)
    res = bi.simulate(ball, [0.0, 0.5], [1.0, 0.0], t_final=0.5, guards=[bi.Reset(floor, add=[contact])])
    assert len(res.impacts) == 1 and res.status == "finished"
    assert_close(res.q[-1], res.impacts[0].q, atol=1e-12, what="pinned where it struck")


def test_reset_refuses_a_second_source_of_restitution(ball):
    floor = bi.JointGuard(ball, "z", 0.0)
    contact = bi.Contact(ball, "ball", "planar")
    with pytest.raises(bi.InvalidInputError, match="restitution"):
        bi.Reset(floor, bi.ContactImpact(ball, [contact]), add=[contact], restitution=0.5)
    with pytest.raises(bi.InvalidInputError, match="ContactImpact"):
        bi.Reset(floor, bi.ElasticImpact(floor), add=[contact])
    with pytest.raises(bi.UnknownNameError):
        bi.Reset(floor, remove=["nope"])


def test_events_point_at_their_guard_by_index(ball):
    """Two guards whose display names collide (rounded offsets): the events tell them apart by index."""
    low, high = bi.FrameGuard(ball, "ball", [0, 0, 1], 0.1), bi.FrameGuard(ball, "ball", [0, 0, 1], 0.1 + 1e-6)
    assert low.name == high.name
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=2.0, guards=[low, high], max_impacts=1)
    assert res.impacts[0].guard_index == 1  # the higher floor is met first
    assert res.impacts[0].kind == "impact" and res.impacts[0].kind is bi.EventKind.IMPACT
    assert res.status == "impact_cap" and res.status is bi.Status.IMPACT_CAP
    assert f"{res.status}" == "impact_cap" and json.dumps(res.status) == '"impact_cap"'


def test_statuses_and_kinds_read_back_from_strings(ball):
    """Results rebuilt from files carry plain strings: they become the enums, and unknown ones are refused."""
    res = bi.simulate(ball, [0.0, 0.5], [0.0, 0.0], t_final=0.4, guards=[bi.JointGuard(ball, "z", 0.0)])
    again = bi.SimulationResult(ball, res.t, res.q, res.v, res.events, "finished", res.message)
    assert again.status is bi.Status.FINISHED
    ev = res.impacts[0]
    assert dataclasses.replace(ev, kind="lift-off").kind is bi.EventKind.LIFT_OFF
    with pytest.raises(bi.InvalidInputError, match="status must be one of"):
        bi.SimulationResult(ball, res.t, res.q, res.v, res.events, "done", res.message)
    with pytest.raises(bi.InvalidInputError, match="event kind"):
        dataclasses.replace(ev, kind="bounce")


def test_the_impact_cap_counts_each_impact_of_a_corner():
    """Two sequential impacts at one instant (the wedge) are two impacts: a cap of 1 stops between them,
    the last row being the state after the first."""
    robot = bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")
    robot.model.gravity.linear = np.zeros(3)
    a = math.radians(45.0)
    walls = [bi.FunctionGuard(robot, lambda q, n=n: n[0] * q[0] + n[1] * q[1], lambda q, n=n: n, name=f"w{i}")
             for i, n in enumerate((np.array([math.sin(a), math.cos(a)]), np.array([-math.sin(a), math.cos(a)])))]
    res = bi.simulate(robot, [0.0, 0.5], [0.0, -1.0], t_final=1.0, guards=walls, max_impacts=1)
    assert res.status == "impact_cap" and len(res.impacts) == 1
    assert_close(res.v[-1], res.impacts[0].v_plus, atol=0.0)


def test_a_fast_stop_with_a_pinned_foot_lands_on_the_stop_and_the_contact(stance):
    """The elastic hip stop at 1e4 times the gait's speed, the foot held bilaterally (a unilateral one lifts off
    at such speeds): the located state is put on the stop and on the contact at once, and the one impulse problem
    keeps the foot at rest."""
    robot, walker, q, v = stance
    stop = bi.JointGuard(robot, "right_hip", -0.35)
    foot = bi.Contact(robot, "left_foot", "planar", normal=None)
    res = bi.simulate(robot, q, 1e4 * v, t_final=1e-4, contacts=[foot], guards=[bi.Reset(stop, terminal=True)])
    assert res.status == "finished" and len(res.impacts) == 1
    ev = res.impacts[0]
    assert abs(stop.value(ev.q)) <= bi.tolerances.PROJECT_TOL
    assert np.linalg.norm(walker.foot(ev.q, "left_foot")) < 1e-12
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, ev.q)
    assert np.abs(foot.jacobian(data) @ ev.v_plus).max() < 1e-11 * np.abs(ev.v_plus).max()
    assert_close(res.v[-1], ev.v_plus, atol=0.0)


@pytest.mark.parametrize("enable_at, fires", [(0.4, True), (0.5, False)])
def test_a_guard_enabled_within_a_step_still_fires(ball, enable_at, fires):
    """A floor armed only for x > enable_at, met at x = t* = sqrt(2 / g) = 0.4515 in free flight (whose steps grow
    large: the flow is a polynomial): enabled before the crossing it fires there, even inside the step that enables
    it; enabled after, the crossing happened while disabled and does not fire."""
    floor = bi.Reset(bi.JointGuard(ball, "z", 0.0), when=lambda q, frames: q[0] > enable_at)
    res = bi.simulate(ball, [0.0, 1.0], [1.0, 0.0], t_final=0.6, guards=[floor])
    assert [abs(e.time - math.sqrt(2.0 / G)) < 2e-12 for e in res.impacts] == ([True] if fires else [])


@pytest.mark.skipif(sys.version_info < (3, 11), reason="exception notes (PEP 678) are Python >= 3.11")
def test_a_users_control_that_raises_passes_through_with_the_time_of_the_run(cart):
    """A control that raises its own error after 0.2 s: the error passes through as it is (its type, its message,
    the user's frame in its traceback), with a note of the step's start time, within one step of 0.2 s."""
    def control(t, q, v):
        if t > 0.2:
            raise ZeroDivisionError("the user's own bug")
        return np.zeros(cart.model.nv)

    with pytest.raises(ZeroDivisionError, match="the user's own bug") as info:
        bi.simulate(cart, cart.q0, np.zeros(cart.model.nv), t_final=1.0, control=control, max_step=0.01)
    (note,) = info.value.__notes__
    started = float(note.split("from t = ")[1].split(" s")[0])
    assert 0.19 <= started <= 0.2 and "the control" in note
    assert info.traceback[-1].name == "control"  # the user's own frame is where it was raised
