"""Planes carried by a rigid motion (`bi.RigidMotion`, `bi.RigidMotionPlane`): a ball dropped on a plane turning
at a constant rate meets it at the root of the closed-form gap, rebounds by e on the velocity relative to the
plane's material point (omega x r included) and gains the work of the plane's impulse; a block riding a rocking
platform (`bi.MovingContact`) stays on it with the closed-form force m (a_s - g); a deck rolling about the x axis is
vertical for the x translations at every t (the momentum p_x is preserved by every impact) and not for y; and a
contact keeps no clock: two interleaved simulations sharing one contact equal the two run apart, bit for bit."""

from __future__ import annotations

import base64
import importlib
import json
import math
import re

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

import bundleimpact as bi
from bundleimpact.tolerances import CONTACT_TOL, SURFACE_TOL

G, R_BALL = 9.81, 0.05

AGREE = 1e-10
"""Agreement [s] of a located event with the closed-form root (event location at EVENT_TOL = 1e-12 s)."""


@pytest.fixture(scope="module")
def ball():
    """The shipped ball with a planar root: it moves in x, y (and yaws) and along z; q = (x, y, cos, sin, z)."""
    return bi.load("bouncing_ball", root="planar")


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _world_velocity(v: np.ndarray) -> np.ndarray:
    """The ball centre's world velocity from v = (vx, vy, yaw rate, vz) at yaw 0."""
    return np.array([v[0], v[1], v[3]])


def test_a_rotation_about_an_axis_is_its_closed_form_and_its_points_move_as_a_rigid_body():
    """R = R_y(theta), o = c + R (o0 - c); v_s, a_s against central differences (step 1e-5 s, error ~1e-9) of the
    carried point X(t) x_B."""
    th = (lambda t: 0.3 * math.sin(2 * t)), (lambda t: 0.6 * math.cos(2 * t)), (lambda t: -1.2 * math.sin(2 * t))
    c, o0 = np.array([0.1, 0.0, -0.4]), np.array([0.2, 0.3, 0.0])
    m = bi.RigidMotion.rotation([0, 2, 0], lambda t: (th[0](t), th[1](t), th[2](t)), pivot=c, origin=o0)
    x_body = np.array([0.5, -0.2, 0.1])

    def point(t):
        o, R = m.pose(t)
        return o + R @ x_body

    for t in (0.0, 0.4, 1.3):
        o, R = m.pose(t)
        assert np.abs(R - _ry(th[0](t))).max() < 1e-15 and np.abs(o - (c + R @ (o0 - c))).max() < 1e-15
        assert m.velocity(t)[1] == pytest.approx([0.0, th[1](t), 0.0], abs=1e-15)
        assert m.acceleration(t)[1] == pytest.approx([0.0, th[2](t), 0.0], abs=1e-15)
        x, e = point(t), 1e-5
        v_fd = (point(t + e) - point(t - e)) / (2 * e)
        a_fd = (point(t + e) - 2 * x + point(t - e)) / (e * e)
        assert np.abs(m.point_velocity(x, t) - v_fd).max() < 1e-9
        assert np.abs(m.point_acceleration(x, t) - a_fd).max() < 1e-4  # second difference: error ~ 1e-16 / e^2


def test_a_ship_deck_heaving_and_rolling_is_the_composed_closed_form():
    """Roll theta = 0.1 sin(t) about the keel x through a pivot heaving by d = (0, 0, 0.4 sin(1.3 t)): o = c + d + R (o0
    - c), o' = d' + omega x R (o0 - c) (checked against differences at construction); a wrong heave rate is refused."""
    roll = lambda t: (0.1 * math.sin(t), 0.1 * math.cos(t), -0.1 * math.sin(t))  # noqa: E731
    heave = lambda t: ([0, 0, 0.4 * math.sin(1.3 * t)], [0, 0, 0.52 * math.cos(1.3 * t)],  # noqa: E731
                       [0, 0, -0.676 * math.sin(1.3 * t)])
    c, o0 = np.array([0.0, 0.0, -2.0]), np.zeros(3)
    deck = bi.RigidMotion.rotation([1, 0, 0], roll, pivot=c, origin=o0, translation=heave)
    for t in (0.2, 1.1):
        o, R = deck.pose(t)
        assert np.abs(R - pin.exp3(np.array([0.1 * math.sin(t), 0.0, 0.0]))).max() < 1e-15
        assert np.abs(o - (c + [0, 0, 0.4 * math.sin(1.3 * t)] + R @ (o0 - c))).max() < 1e-15
        w = np.array([0.1 * math.cos(t), 0.0, 0.0])
        assert np.abs(deck.velocity(t)[0] - ([0, 0, 0.52 * math.cos(1.3 * t)] + np.cross(w, R @ (o0 - c)))).max() \
            < 1e-15
    with pytest.raises(bi.InvalidInputError, match="velocity at t = .* is not the derivative of its pose"):
        bi.RigidMotion.rotation([1, 0, 0], roll, pivot=c, translation=lambda t: ([0, 0, t], [0, 0, 2.0], [0, 0, 0]))


def test_pinocchio_values_are_accepted_and_wrong_derivatives_refused():
    w = 0.7
    pose = lambda t: pin.SE3(pin.exp3(np.array([0.0, w * t, 0.0])), np.array([0.0, 0.0, 0.1 * t]))  # noqa: E731
    good = bi.RigidMotion(pose, lambda t: pin.Motion(np.array([0, 0, 0.1]), np.array([0, w, 0])),
                          lambda t: pin.Motion.Zero())
    o, R = good.pose(0.5)
    assert np.abs(R - _ry(w * 0.5)).max() < 1e-15 and o == pytest.approx([0, 0, 0.05])
    with pytest.raises(bi.InvalidInputError, match="velocity at t = .* is not the derivative of its pose"):
        bi.RigidMotion(pose, lambda t: pin.Motion(np.array([0, 0, 0.1]), np.array([0, -w, 0])))  # sign slip
    with pytest.raises(bi.InvalidInputError, match="acceleration at t = .* is not the derivative of its velocity"):
        bi.RigidMotion.rotation([1, 0, 0], lambda t: (math.sin(t), math.cos(t), math.sin(t)))  # theta'' = -sin
    with pytest.raises(bi.InvalidInputError, match="not a rotation matrix"):
        bi.RigidMotion(lambda t: (np.zeros(3), 2 * np.eye(3)), lambda t: (np.zeros(3), np.zeros(3)))
    with pytest.raises(bi.InvalidInputError, match="pose must be a callable"):
        bi.RigidMotion(3.0, lambda t: (np.zeros(3), np.zeros(3)))
    with pytest.raises(bi.InvalidInputError, match="no acceleration"):
        bi.RigidMotion(pose, lambda t: pin.Motion(np.array([0, 0, 0.1]), np.array([0, w, 0]))).acceleration(0.0)


def _turning(ball, w=0.8, e=0.7):
    """A plane through the origin turning at rate w about y: n(t) = (sin w t, 0, cos w t), met by the centre at r."""
    plane = bi.RigidMotionPlane(ball, "ball", bi.RigidMotion.rotation([0, 1, 0], lambda t: (w * t, w, 0.0)),
                                offset=R_BALL)
    return plane, bi.Reset(plane, impact=plane.impact(e))


def test_turning_plane_h_dh_and_dh_dt_against_closed_forms_and_differences(ball):
    """h = n(t).(c - 0) - r; dh against differences on the manifold (step 1e-6), dh/dt against a central difference
    in t (step 1e-6 s); dh v + dh/dt = n . (c' - omega x c), the velocity relative to the plane's material point."""
    w = 0.8
    plane, _ = _turning(ball, w)
    rng = np.random.default_rng(3)
    for t in (0.0, 0.5, 1.7):
        n = np.array([math.sin(w * t), 0.0, math.cos(w * t)])
        q = np.array([*rng.uniform(-1, 1, 2), 1.0, 0.0, rng.uniform(0.2, 1.0)])
        v = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0, rng.uniform(-1, 1)])
        c = q[[0, 1, 4]]
        assert plane.value_at(q, t) == pytest.approx(n @ c - R_BALL, abs=1e-15)
        assert np.abs(plane.normal_at(t) - n).max() < 1e-15
        dh = plane.gradient_at(q, t)
        fd = [(plane.value_at(pin.integrate(ball.model, q, 1e-6 * k), t)
               - plane.value_at(pin.integrate(ball.model, q, -1e-6 * k), t)) / 2e-6 for k in np.eye(4)]
        assert np.abs(dh - fd).max() < 1e-9
        ht_fd = (plane.value_at(q, t + 1e-6) - plane.value_at(q, t - 1e-6)) / 2e-6
        assert abs(plane.time_derivative(q, t) - ht_fd) < 1e-9
        relative = n @ (_world_velocity(v) - np.cross([0.0, w, 0.0], c))
        assert plane.rate_at(q, v, t) == pytest.approx(relative, abs=1e-14)
        assert plane.surface_velocity(q, t) == pytest.approx(np.cross([0.0, w, 0.0], c - R_BALL * n), abs=1e-15)


def test_a_ball_dropped_on_a_turning_plane_meets_it_at_the_closed_form_root_and_rebounds_relative_to_it(ball):
    """Dropped from rest at (x0, 0, z0): h(t) = sin(w t) x0 + cos(w t)(z0 - g t^2 / 2) - r = 0 (Brent's method to
    1e-15 s) is the first impact, to 1e-10 s; u+ = -e u- for u = n . (c' - omega x c) to 1e-12; the kinetic energy
    jumps by the work of the plane's impulse, lambda ((1 - e) u- / 2 + n . v_s); flight conserves energy, so over
    the run E_end - E_0 = the sum of the works."""
    w, e, x0, z0 = 0.8, 0.7, 0.3, 0.6
    plane, reset = _turning(ball, w, e)
    run = bi.simulate(ball, [x0, 0.0, 1.0, 0.0, z0], np.zeros(4), t_final=1.5, guards=[reset], max_impacts=4,
                      rtol=1e-12, atol=1e-12)
    assert run.status == "finished", run.message
    assert len(run.impacts) >= 2

    def gap(t):
        return math.sin(w * t) * x0 + math.cos(w * t) * (z0 - G * t * t / 2) - R_BALL

    first = brentq(gap, 0.0, 1.0, xtol=1e-15)
    assert abs(run.impacts[0].time - first) < AGREE
    for ev in run.impacts:
        n = np.array([math.sin(w * ev.time), 0.0, math.cos(w * ev.time)])
        c = ev.q[[0, 1, 4]]
        v_s = np.cross([0.0, w, 0.0], c)
        u_minus = n @ (_world_velocity(ev.v_minus) - v_s)
        u_plus = n @ (_world_velocity(ev.v_plus) - v_s)
        assert u_minus < 0.0 and abs(u_plus + e * u_minus) < 1e-12
        lam = -(1 + e) * u_minus  # the ball's mass is 1 kg: the impulse along n
        assert np.abs(_world_velocity(ev.v_plus - ev.v_minus) - lam * n).max() < 1e-12
        kinetic = 0.5 * (_world_velocity(ev.v_plus) @ _world_velocity(ev.v_plus)
                         - _world_velocity(ev.v_minus) @ _world_velocity(ev.v_minus))
        assert kinetic == pytest.approx(lam * ((1 - e) * u_minus / 2 + n @ v_s), abs=1e-12)
    work = bi.impact_work(run)
    assert abs(work).min() > 1e-3  # the turning plane does work (its material point moves along n)
    energy = [0.5 * _world_velocity(v) @ _world_velocity(v) + G * q[4] for q, v in zip(run.q[[0, -1]], run.v[[0, -1]],
                                                                                       strict=True)]
    assert energy[1] - energy[0] == pytest.approx(work.sum(), abs=1e-8)
    assert min(plane.value_at(q, t) for t, q in zip(run.t, run.q, strict=True)) > -1e-9  # no penetration


def _rocking(ball, amplitude=0.2, frequency=math.pi):
    """A deck rocking by theta = A sin(W t) about the y axis through the pivot (0, 0, -0.3), its surface through the
    origin at theta = 0, and the ball's lowest point held on it."""
    A, W = amplitude, frequency
    motion = bi.RigidMotion.rotation([0, 1, 0], lambda t: (A * math.sin(W * t), A * W * math.cos(W * t),
                                                           -A * W * W * math.sin(W * t)),
                                     pivot=[0.0, 0.0, -0.3], origin=[0.0, 0.0, 0.0], time_scale=2 * math.pi / W)
    deck = bi.RigidMotionPlane(ball, "ball_bottom", motion)
    return motion, deck, bi.MovingContact(deck, "point")


def _block_run(ball, rest, t0, t_final, control=None):
    """The ball's lowest point on the deck at (0.4, 0, 0) at t0 = 0 (the deck level there), or carried to t0."""
    motion = rest.surface.rigid_motion
    o, R = motion.pose(t0)
    p = o + R @ np.array([0.4, 0.0, 0.0])  # the deck point the block sits on, at t0
    v = motion.point_velocity(p, t0)
    return bi.simulate(ball, [p[0], p[1], 1.0, 0.0, p[2] + R_BALL], [v[0], v[1], 0.0, v[2]], t0=t0, t_final=t_final,
                       contacts=[rest], control=control, rtol=1e-12, atol=1e-12)


def test_a_block_rides_a_rocking_platform_with_the_closed_form_force(ball):
    """Over 2 s the lowest point stays on the deck point it was put on, X(t) X(0)^-1 p0 (closed form), to
    CONTACT_TOL; the contact force is m (a_s(p) - g), a_s = Euler + centripetal terms of the rocking, to 1e-9 N,
    pressing on the deck (n . f > 0 throughout: held bilaterally, the block would not leave it)."""
    motion, deck, rest = _rocking(ball)
    run = _block_run(ball, rest, 0.0, 2.0)
    assert run.status == "finished" and not run.events, run.message
    model, data = ball.model, ball.model.createData()
    p0, worst, forces = np.array([0.4, 0.0, 0.0]), 0.0, []
    for t, q, v in zip(run.t, run.q, run.v, strict=True):
        o, R = motion.pose(t)
        p = deck.position(q)
        worst = max(worst, float(np.abs(p - (o + R @ p0)).max()))
        pin.computeAllTerms(model, data, q, v)
        J, gamma = rest.jacobian(data), rest.drift(data, t=t)
        pin.forwardDynamics(model, data, np.zeros(4), J, gamma, 0.0)
        f = np.array(data.lambda_c)
        expected = motion.point_acceleration(p, t) - np.array([0.0, 0.0, -G])  # m = 1 kg
        assert np.abs(f - expected).max() < 1e-9
        forces.append(deck.normal_at(t) @ f)
    assert worst <= CONTACT_TOL
    assert min(forces) > 0.5 * G
    theta = [math.asin(deck.normal_at(t)[0]) for t in run.t]
    assert max(theta) > 0.19 and min(theta) < -0.19  # the deck did rock by +-0.2 rad


def test_a_contact_keeps_no_clock_two_interleaved_simulations_equal_the_two_apart(ball):
    """One MovingContact in two runs: run B (from t0 = 0.37 s) inside the control of run A, every 100th dynamics
    evaluation of A; both equal their solo runs bit for bit (a contact that kept its time would read B's in A)."""
    _, _, rest = _rocking(ball)
    zero = np.zeros(4)
    solo_a = _block_run(ball, rest, 0.0, 0.6, control=lambda t, q, v: zero)
    solo_b = _block_run(ball, rest, 0.37, 0.45)
    inner = []
    calls = [0]

    def control(t, q, v):
        calls[0] += 1
        if calls[0] % 100 == 1:
            inner.append(_block_run(ball, rest, 0.37, 0.45))
        return zero

    a = _block_run(ball, rest, 0.0, 0.6, control=control)
    assert len(inner) >= 3
    assert np.array_equal(a.t, solo_a.t) and np.array_equal(a.q, solo_a.q) and np.array_equal(a.v, solo_a.v)
    for b in inner:
        assert np.array_equal(b.t, solo_b.t) and np.array_equal(b.q, solo_b.q) and np.array_equal(b.v, solo_b.v)
    with pytest.raises(bi.InvalidInputError, match="needs the time t"):
        rest.drift(ball.model.createData())


def _rolling_deck(ball):
    """A ship's deck rolling about the x axis (its keel), theta = 0.3 sin(2 t), met by the ball's centre at r."""
    roll = bi.RigidMotion.rotation([1, 0, 0], lambda t: (0.3 * math.sin(2 * t), 0.6 * math.cos(2 * t),
                                                         -1.2 * math.sin(2 * t)), time_scale=math.pi)
    return bi.RigidMotionPlane(ball, "ball", roll, offset=R_BALL)


@pytest.mark.parametrize("t", [0.0, 0.7, 2.1])
def test_a_deck_rolling_about_the_keel_is_vertical_for_the_keel_translations_at_every_t(ball, t):
    """S_t is invariant under x translations at every t (its normal (0, -sin, cos) has no x part): vertical, the
    connection preserved, however the deck rolls; for y translations it is so only where the deck is level."""
    deck = _rolling_deck(ball)
    along = bi.classify(bi.Bundle(ball, bi.FreeFlyerGroup(ball, "x")), deck, t=t, samples=4, orbit_samples=2)
    assert along.vertical and along.connection == "preserved" and along.preserved_residual < 1e-12
    across = bi.classify(bi.Bundle(ball, bi.FreeFlyerGroup(ball, "y")), deck, t=t, samples=4, orbit_samples=2)
    level = t == 0.0  # theta(0) = 0: the deck is level, S_0 the plane z = r
    assert across.vertical is level and (across.connection == "preserved") is level


def test_on_the_rolling_deck_every_impact_keeps_p_x_and_changes_p_y(ball):
    deck = _rolling_deck(ball)
    bundle = bi.Bundle(ball, bi.FreeFlyerGroup(ball, "x"))
    run = bi.simulate(ball, [0.0, 0.3, 1.0, 0.0, 0.5], [0.4, 0.0, 0.0, 0.0], t_final=2.0,
                      guards=[bi.Reset(deck, impact=deck.impact(0.8))], bundle=bundle, max_impacts=6)
    assert len(run.impacts) >= 3, run.message
    assert max(abs(ev.momentum_plus[0] - ev.momentum_minus[0]) for ev in run.impacts) < 1e-12
    assert min(abs(ev.v_plus[1] - ev.v_minus[1]) for ev in run.impacts) > 1e-3  # p_y jumps: the deck is tilted


def test_moving_contacts_on_a_turning_plane_refuse_what_they_do_not_model(ball):
    motion, deck, _ = _rocking(ball)
    with pytest.raises(bi.InvalidInputError, match=r"friction \(mu >= 0, or None\)"):
        bi.MovingContact(deck, friction=-0.5)
    with pytest.raises(bi.InvalidInputError, match="friction"):
        bi.MovingContact(deck, friction="high")
    assert bi.MovingContact(deck, friction=0.5).friction == 0.5 and bi.MovingContact(deck).friction is None
    assert bi.MovingContact(deck, friction=math.inf).friction is None  # an infinite cone: it sticks, as None
    with pytest.raises(bi.InvalidInputError, match="does not turn"):
        bi.MovingContact(deck, "normal")
    bare = bi.RigidMotion(motion.pose, motion.velocity, time_scale=2.0)
    with pytest.raises(bi.InvalidInputError, match="needs its acceleration"):
        bi.MovingContact(bi.RigidMotionPlane(ball, "ball_bottom", bare))
    with pytest.raises(bi.InvalidInputError, match="RigidMotion"):
        bi.RigidMotionPlane(ball, "ball", lambda t: (np.zeros(3), np.eye(3)))
    assert bi.MovingContact(deck).normal is None and "turning" in repr(bi.MovingContact(deck))


_BOX = """<?xml version="1.0"?>
<robot name="box"><link name="box"><inertial><origin xyz="0 0 0"/><mass value="2.0"/>
<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link></robot>
"""


def test_a_box_held_flat_on_the_rocking_deck_turns_with_it_under_the_newton_euler_wrench(tmp_path):
    """A free box (2 kg, diagonal inertia) held by a "flat" MovingContact at its centre c: its placement is the
    deck's X(t) times its initial one (closed form, to 1e-10), and the contact wrench at c is Newton-Euler's,
    f = m (a_s(c) - g), tau = I_w omega' + omega x I_w omega, I_w = R I R^T (to 1e-8)."""
    path = tmp_path / "box.urdf"
    path.write_text(_BOX)
    box = bi.load(str(path), root="free-flyer")
    A, W = 0.2, math.pi
    motion = bi.RigidMotion.rotation([0, 1, 0], lambda t: (A * math.sin(W * t), A * W * math.cos(W * t),
                                                           -A * W * W * math.sin(W * t)),
                                     pivot=[0.0, 0.0, -0.3], origin=[0.0, 0.0, 0.0], time_scale=2.0)
    deck = bi.RigidMotionPlane(box, "box", motion, offset=0.05)
    held = bi.MovingContact(deck, "flat")
    c0 = np.array([0.4, 0.0, 0.05])
    v_c = motion.point_velocity(c0, 0.0)
    run = bi.simulate(box, [*c0, 0.0, 0.0, 0.0, 1.0], [*v_c, 0.0, A * W, 0.0], t_final=1.0, contacts=[held],
                      rtol=1e-12, atol=1e-12)
    assert run.status == "finished" and not run.events, run.message
    model, data = box.model, box.model.createData()
    inertia = np.diag([0.02, 0.03, 0.04])
    for t, q, v in zip(run.t, run.q, run.v, strict=True):
        o, R = motion.pose(t)
        placed = pin.XYZQUATToSE3(q)
        assert np.abs(placed.translation - (o + R @ c0)).max() < 1e-10 and np.abs(placed.rotation - R).max() < 1e-10
        pin.computeAllTerms(model, data, q, v)
        pin.forwardDynamics(model, data, np.zeros(6), held.jacobian(data), held.drift(data, t=t), 0.0)
        _, w = motion.velocity(t)
        _, alpha = motion.acceleration(t)
        I_w = R @ inertia @ R.T
        f = 2.0 * (motion.point_acceleration(placed.translation, t) - np.array([0.0, 0.0, -G]))
        assert np.abs(np.array(data.lambda_c) - np.concatenate([f, I_w @ alpha + np.cross(w, I_w @ w)])).max() < 1e-8
        assert held.normal_force_at(np.array(data.lambda_c), t) > 0.0  # n(t) . f: it presses on the deck


def test_a_ball_dropped_on_the_rocking_deck_lands_plastically_and_rides_it(ball):
    """A strike making the contact (Reset(deck, add=[contact])) at the closed-form root of the gap
    n(t) . (p(t) - o(t)), p the falling lowest point: v+ is the deck point's velocity (the relative velocity
    zero, to 1e-12) and then the point rides the deck point it landed on, to CONTACT_TOL."""
    motion, deck, rest = _rocking(ball)
    run = bi.simulate(ball, [0.4, 0.0, 1.0, 0.0, 0.3], np.zeros(4), t_final=1.5, guards=[bi.Reset(deck, add=[rest])],
                      rtol=1e-12, atol=1e-12)
    assert run.status == "finished" and [e.kind for e in run.events] == ["impact"], run.message

    def gap(t):
        o, R = motion.pose(t)
        return float((R @ [0.0, 0.0, 1.0]) @ (np.array([0.4, 0.0, 0.25 - G * t * t / 2]) - o))

    landing = run.events[0]
    assert abs(landing.time - brentq(gap, 0.0, 1.0, xtol=1e-15)) < AGREE
    p = deck.position(landing.q)
    assert np.abs(_world_velocity(landing.v_plus) - motion.point_velocity(p, landing.time)).max() < 1e-12
    o, R = motion.pose(landing.time)
    on_deck = R.T @ (p - o)  # the deck point it landed on, in the deck's coordinates
    for t, q, v in zip(run.t, run.q, run.v, strict=True):
        if t > landing.time:
            o, R = motion.pose(t)
            assert np.abs(deck.position(q) - (o + R @ on_deck)).max() <= CONTACT_TOL
            assert _normal_force(ball, rest, t, q, v) > 0.0  # unilateral: it presses on the deck (n(t) . f)


def test_one_contact_plane_and_impact_serve_simulations_in_two_threads(ball):
    """Two threads run the rocking block and the ball on the turning plane, each three times, all on one contact,
    one plane and one SurfaceImpact per system: every run equals its solo run bit for bit (the guards read this
    thread's kinematics, the impact its own work data, the contact no clock)."""
    from concurrent.futures import ThreadPoolExecutor

    _, _, rest = _rocking(ball)
    _, reset = _turning(ball)

    def block():
        return _block_run(ball, rest, 0.1, 0.8)

    def drop():
        return bi.simulate(ball, [0.3, 0.0, 1.0, 0.0, 0.6], np.zeros(4), t_final=1.0, guards=[reset], max_impacts=3)

    solo = {"block": block(), "drop": drop()}
    with ThreadPoolExecutor(2) as pool:
        futures = [(k, pool.submit(f)) for _ in range(3) for k, f in (("block", block), ("drop", drop))]
        for k, fut in futures:
            run = fut.result()
            assert np.array_equal(run.t, solo[k].t) and np.array_equal(run.q, solo[k].q), k
            assert np.array_equal(run.v, solo[k].v) and len(run.events) == len(solo[k].events), k


def test_no_missed_event_on_a_fast_rocking_deck(ball, monkeypatch):
    """A deck rocking at 50 Hz by 0.02 rad about y, the ball tossed 2 mm above it at x = 0.3: the first contact is
    the first root of the gap, found by a dense scan (1e-6 s) and Brent's method, to 1e-9 s. Without the motion's
    time scale (and without the steps cut at the crossing their samples predict, `_AHEAD_FLOOR` = 1, which here
    happens to catch it) the free flight's long steps pass over it and the impact is found late."""
    sim = importlib.import_module("bundleimpact.hybrid.simulate")
    A, W, x0, z0, u0 = 0.02, 2 * math.pi * 50, 0.3, 0.052, 0.3

    def gap(t):
        th = A * math.sin(W * t)
        return math.sin(th) * x0 + math.cos(th) * (z0 + u0 * t - G * t * t / 2) - R_BALL

    ts = np.arange(0.0, 0.2, 1e-6)
    k = int(np.argmax(np.array([gap(t) for t in ts]) < 0))
    first = brentq(gap, ts[k - 1], ts[k], xtol=1e-14)
    found = []
    for scale in (2 * math.pi / W, math.inf):
        if not math.isfinite(scale):
            monkeypatch.setattr(sim, "_AHEAD_FLOOR", 1.0)
        motion = bi.RigidMotion.rotation([0, 1, 0], lambda t: (A * math.sin(W * t), A * W * math.cos(W * t),
                                                               -A * W * W * math.sin(W * t)), time_scale=scale)
        deck = bi.RigidMotionPlane(ball, "ball", motion, offset=R_BALL)
        run = bi.simulate(ball, [x0, 0.0, 1.0, 0.0, z0], [0.0, 0.0, 0.0, u0], t_final=1.0,
                          guards=[bi.Reset(deck, impact=deck.impact(0.5))], max_impacts=1)
        found.append(run.impacts[0].time)
        if math.isfinite(scale):  # every recorded state is above the deck (no penetration)
            assert min(deck.value_at(q, t) for t, q in zip(run.t, run.q, strict=True)) > -1e-9
    assert abs(found[0] - first) < 1e-9
    assert found[1] - first > 1e-3  # the test can fail: without the deck's time scale the event is missed


def test_the_playback_carries_a_turning_plane_with_its_motion(ball, tmp_path):
    """The page draws the rocking deck as a striped box whose placement at t is X(t) X(t0)^-1 times the one at t0:
    its top face keeps the deck's normal n(t) and passes through the deck's points (closed form)."""
    from bundleimpact.view import playback

    motion, deck, _ = _rocking(ball)
    run = bi.simulate(ball, [0.4, 0.0, 1.0, 0.0, 0.3], np.zeros(4), t_final=0.6,
                      guards=[bi.Reset(deck, impact=deck.impact(0.5))])
    page = bi.view.save_html(run, tmp_path / "deck.html", fps=10, guards=[deck])
    umsgpack = pytest.importorskip("umsgpack")
    blobs = json.loads(re.search(r"for \(const b64 of (\[.*?\])\)", page.read_text()).group(1))
    paths = [c.get("path", "") for c in (umsgpack.unpackb(base64.b64decode(b)) for b in blobs) if isinstance(c, dict)]
    assert any("/planes/moving_0/stripe_" in p for p in paths)  # the deck is drawn, striped
    center, thick = np.array([0.4, 0.0, 0.2]), 0.01
    for t in (0.0, 0.25, 0.5):
        T = playback._moving_plane_pose(deck, t, 0.0, center, thick)
        o, R = motion.pose(t)
        n = deck.normal_at(t)
        assert np.abs(T[:3, 2] - n).max() < 1e-12  # the box's z axis is the deck's normal
        top = T[:3, 3] + 0.5 * thick * n  # the top face is thick / 2 under the deck
        assert abs(n @ (top - o) + 0.5 * thick) < 1e-12


LIFT_AGREE = 1e-8
"""Agreement [s] of a located lift-off, landing or cone exit with its closed-form root (event_tol 1e-12 s; the
flight's closed form starts from the closed-form lift-off state)."""

_GROWING = (0.02, 0.15, 2 * math.pi)
"""The deck's rocking theta = (A0 + k t) sin(W t): (A0 [rad], k [rad/s], W [rad/s]); its amplitude grows, so the
deck point at 1 m from the axis first drops faster than gravity (along the deck's normal) near t = 1.69 s."""


def _growing_deck(ball, friction=None):
    a0, k, W = _GROWING

    def angle(t):
        A, s, c = a0 + k * t, math.sin(W * t), math.cos(W * t)
        return A * s, k * s + A * W * c, 2 * k * W * c - A * W * W * s

    motion = bi.RigidMotion.rotation([0, 1, 0], angle, pivot=[0.0, 0.0, -0.3], origin=[0.0, 0.0, 0.0],
                                     time_scale=2 * math.pi / W)
    deck = bi.RigidMotionPlane(ball, "ball_bottom", motion)
    return motion, deck, bi.MovingContact(deck, "point", friction=friction)


_P0 = np.array([1.0, 0.0, 0.0])
"""The deck point the block is put on at t = 0 (the deck level there), in the deck's coordinates [m]."""


def _quasi_static_force(motion, t):
    """The sticking force of the 1 kg point block on the deck point X(t) p0: m (a_s - g), and the normal n(t)."""
    o, R = motion.pose(t)
    return motion.point_acceleration(o + R @ _P0, t) - np.array([0.0, 0.0, -G]), R @ [0.0, 0.0, 1.0]


def _first_root(g, t0, t1, samples=3000):
    ts = np.linspace(t0, t1, samples + 1)
    values = [g(t) for t in ts]
    i = next(i for i, x in enumerate(values) if x <= 0.0)
    return brentq(g, ts[i - 1], ts[i], xtol=1e-15)


def _on_deck_run(ball, rest, deck, t_final):
    v = rest.surface.rigid_motion.point_velocity(_P0, 0.0)
    return bi.simulate(ball, [_P0[0], _P0[1], 1.0, 0.0, _P0[2] + R_BALL], [v[0], v[1], 0.0, v[2]], t_final=t_final,
                       contacts=[rest], guards=[bi.Reset(deck, add=[rest])], rtol=1e-12, atol=1e-12)


def _normal_force(ball, rest, t, q, v):
    """n(t) . f of the contact held at (t, q, v): pinocchio's constrained dynamics with its rows at t."""
    data = ball.model.createData()
    pin.computeAllTerms(ball.model, data, q, v)
    pin.forwardDynamics(ball.model, data, np.zeros(4), rest.jacobian(data), rest.drift(data, t=t), 0.0)
    return rest.normal_force_at(np.array(data.lambda_c), t)


def test_a_block_on_a_deck_rocking_ever_harder_lifts_off_where_the_closed_form_says_and_lands_back(ball):
    """theta = (A0 + k t) sin(W t): the block (a 1 kg point, sticking) leaves the deck at the first root of
    f_n(t) = m (a_s(X(t) p0) - g) . n(t) (the deck's normal acceleration reaching g . n), to LIFT_AGREE; it then flies
    (above the deck: h >= -SURFACE_TOL) and lands at the first root of the ballistic gap n(t) . (p(t) - o(t)) from the
    closed-form lift-off state, to LIFT_AGREE, plastically relative to the deck point, which it then rides; the normal
    force n(t) . f is >= 0 at every record where the contact is held (complementarity), and at lift-off it is 0."""
    motion, deck, rest = _growing_deck(ball)
    run = _on_deck_run(ball, rest, deck, 2.1)
    assert run.status == "finished", run.message
    assert [e.kind for e in run.events] == ["lift-off", "impact"], [(e.kind, e.time) for e in run.events]
    off, landing = run.events

    def normal(t):
        f, n = _quasi_static_force(motion, t)
        return float(f @ n)

    t_off = _first_root(normal, 0.0, 2.0)
    assert abs(off.time - t_off) < LIFT_AGREE
    assert 1.6 < t_off < 1.8 and normal(0.5) > 0.5 * G  # it pressed on the deck, then the deck dropped away
    o, R = motion.pose(t_off)
    p_off = o + R @ _P0
    v_off = motion.point_velocity(p_off, t_off)

    def gap(t):  # the ballistic lowest point against the deck
        s = t - t_off
        o, R = motion.pose(t)
        return float((R @ [0.0, 0.0, 1.0]) @ (p_off + v_off * s + np.array([0.0, 0.0, -G * s * s / 2]) - o))

    assert gap(t_off + 1e-3) > 0.0  # the block leaves the deck (the gap grows), it is not pulled into it
    t_land = _first_root(gap, t_off + 1e-3, 2.1)
    assert abs(landing.time - t_land) < LIFT_AGREE
    p = deck.position(landing.q)
    assert np.abs(_world_velocity(landing.v_plus) - motion.point_velocity(p, landing.time)).max() < 1e-12
    held = [(t, q, v) for t, q, v in zip(run.t, run.q, run.v, strict=True) if t <= off.time or t > landing.time]
    forces = [_normal_force(ball, rest, t, q, v) for t, q, v in held]
    assert min(forces) >= -1e-9 and len(forces) > 100
    assert abs(_normal_force(ball, rest, off.time, off.q, off.v_minus)) < 1e-6  # zero there (the event, to 1e-12 s)
    times = np.linspace(off.time, landing.time, 201)  # the flight, on the dense output
    heights = [deck.at(t).value(q) for t, q in zip(times, run.sample(times)[0], strict=True)]
    assert min(heights) >= -SURFACE_TOL and max(heights) > 1e-3  # it did fly, above the deck


def test_a_block_on_the_turning_deck_stops_slipping_where_its_force_leaves_the_turning_cone(ball):
    """With mu = 0.3 the sticking force m (a_s - g) leaves the cone |f - (f . n) n| <= mu f . n, its tangent plane
    turning with the deck, at the closed-form root (to LIFT_AGREE): the run stops "slipping" there, naming the
    contact and |f_t| / (mu f_n) = 1, rather than sticking outside the cone (a slide on a turning plane is not
    modelled); up to there n(t) . f > 0."""
    mu = 0.3
    motion, deck, rest = _growing_deck(ball, friction=mu)
    run = _on_deck_run(ball, rest, deck, 2.1)

    def margin(t):
        f, n = _quasi_static_force(motion, t)
        return float(mu * (f @ n) - np.linalg.norm(f - (f @ n) * n))

    t_slip = _first_root(margin, 0.0, 2.0)
    assert run.status == "slipping" and "'ball_bottom' leaves its friction cone" in run.message, run.message
    assert "mu f_n) = 1 " in run.message and "\n" not in run.message
    assert abs(run.t[-1] - t_slip) < LIFT_AGREE and not run.events
    assert min(_normal_force(ball, rest, t, q, v) for t, q, v in zip(run.t, run.q, run.v, strict=True)) > 0.5 * G


def test_the_turning_contact_reads_its_normal_at_t(ball):
    """normal_row_at(t) puts n(t) = R(t) n_B in the linear force rows; normal and tangential parts of a force
    recompose it; the cone margin is mu f_n - |f_t| (nan without friction)."""
    motion, deck, rest = _growing_deck(ball, friction=0.4)
    f = np.array([0.3, -0.2, 9.0])
    for t in (0.0, 0.8, 1.7):
        n = motion.pose(t)[1] @ [0.0, 0.0, 1.0]
        assert np.array_equal(rest.normal_row_at(t), n)
        fn, ft = rest.normal_force_at(f, t), rest.tangential_force_at(f, t)
        assert fn == pytest.approx(f @ n, abs=1e-15) and ft == pytest.approx(np.linalg.norm(np.cross(n, f)), abs=1e-12)
        assert rest.cone_margin_at(f, t) == pytest.approx(0.4 * fn - ft, abs=1e-15)
        assert rest.cone_ratio_at(f, t) == pytest.approx(ft / (0.4 * fn), abs=1e-15)
    assert math.isnan(_growing_deck(ball)[2].cone_margin_at(f, 0.3))
    with pytest.raises(bi.InvalidInputError, match="needs the time t"):
        rest.normal_row_at(None)


def test_the_force_complementarity_reads_the_turning_normal_at_t(ball):
    """solve_forces at the block's state on the deck point X(t) p0, moving with it: held with the closed-form force
    f = m (a_s - g) where n(t) . f > 0, released where the deck drops faster than gravity, with the normal acceleration
    relative to the deck n(t) . (g - a_s) = -n . f / m > 0 (to 1e-9): the turning contact is decided at t by its normal
    n(t), not held whatever its force."""
    from bundleimpact.hybrid.complementarity import solve_forces

    motion, _, rest = _growing_deck(ball)
    data = ball.model.createData()
    for t in (0.5, 1.70, 1.75):
        o, R = motion.pose(t)
        p = o + R @ _P0
        w = motion.point_velocity(p, t)
        q, v = np.array([p[0], p[1], 1.0, 0.0, p[2] + R_BALL]), np.array([w[0], w[1], 0.0, w[2]])
        f, n = _quasi_static_force(motion, t)
        sol = solve_forces(ball, data, q, v, np.zeros(4), [rest], t=t)
        assert sol is not None
        if f @ n > 0.0:
            assert sol.held == (True,) and np.abs(sol.forces[0] - f).max() < 1e-9
        else:  # free fall: the relative normal acceleration n . (g - a_s) = -(f . n) > 0
            assert sol.held == (False,) and sol.separation[0] == pytest.approx(-(f @ n), abs=1e-9)
    assert _quasi_static_force(motion, 1.75)[0] @ _quasi_static_force(motion, 1.75)[1] < 0.0  # both cases met


def test_a_strike_while_the_deck_drops_faster_than_gravity_does_not_make_the_contact(ball):
    """Thrown at the deck (0.5 m/s into it, 0.1 mm above) at t = 1.70 s, where the deck point drops faster than
    gravity along n(t) (closed-form n . (a_s - g) < 0): the plastic strike stops the relative normal velocity, and
    the force complementarity at n(t) releases the contact at once (held it would pull); the ball stays above the
    deck (h >= -SURFACE_TOL on the dense output) and makes the contact at its next strike, pressing on the deck."""
    motion, deck, rest = _growing_deck(ball)
    t0 = 1.70
    f, n = _quasi_static_force(motion, t0)
    assert f @ n < 0.0
    o, R = motion.pose(t0)
    p = o + R @ _P0 + 1e-4 * n
    w = motion.point_velocity(p, t0) - 0.5 * n
    run = bi.simulate(ball, [p[0], p[1], 1.0, 0.0, p[2] + R_BALL], [w[0], w[1], 0.0, w[2]], t0=t0, t_final=2.1,
                      guards=[bi.Reset(deck, add=[rest])], rtol=1e-12, atol=1e-12)
    assert run.status == "finished" and [e.kind for e in run.events] == ["impact", "impact"], run.message
    first, second = run.events
    assert first.released == ("ball_bottom",) and second.released == ()
    u_plus = float(n @ (_world_velocity(first.v_plus) - motion.point_velocity(deck.position(first.q), first.time)))
    assert abs(u_plus) < 1e-9 and first.time - t0 < 1e-3
    times = np.linspace(first.time, second.time, 201)
    assert min(deck.at(t).value(q) for t, q in zip(times, run.sample(times)[0], strict=True)) >= -SURFACE_TOL
    after = [(t, q, v) for t, q, v in zip(run.t, run.q, run.v, strict=True) if t > second.time]
    assert after and min(_normal_force(ball, rest, t, q, v) for t, q, v in after) > 0.0
