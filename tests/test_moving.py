"""Moving impact surfaces: h(q, t) and its derivatives, the corner conditions on a moving surface (restitution on
the relative normal velocity, the surface's work), event location on a fast table, and the paper's verdicts at
each time (vertical for every t preserves the connection; horizontal does not reverse it once the surface moves)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

import bundleimpact as bi

G = 9.81


@pytest.fixture(scope="module")
def ball():
    return bi.load("bouncing_ball")


@pytest.fixture(scope="module")
def cart():
    return bi.load("pendulum_cart")


def _table(robot, amplitude=0.02, frequency=5.0, **kw):
    return bi.VibratingTable(robot, "ball_bottom", amplitude=amplitude, frequency=frequency, **kw)


def test_table_value_gradient_and_time_derivative_against_closed_form_and_differences(ball):
    """h = z - r - A sin(w t + p); dh/dt against a central difference of step 1e-6 s (error ~ A w^3 1e-12)."""
    A, w, p, r = 0.02, 5.0, 0.3, 0.05
    table = _table(ball, A, w, phase=p, offset=0.01)
    q = np.array([0.4])
    for t in (0.0, 0.37, 1.9):
        assert table.at(t).value(q) == pytest.approx(0.4 - r - 0.01 - A * math.sin(w * t + p), abs=1e-15)
        assert table.at(t).gradient(q) == pytest.approx([1.0], abs=1e-15)
        fd = (table.value_at(q, t + 1e-6) - table.value_at(q, t - 1e-6)) / 2e-6
        assert table.time_derivative(q, t) == pytest.approx(-A * w * math.cos(w * t + p), abs=1e-15)
        assert abs(fd - table.time_derivative(q, t)) < 1e-9
        assert table.rate_at(q, np.array([-1.0]), t) == pytest.approx(-1.0 - A * w * math.cos(w * t + p), abs=1e-15)
    assert table.period == pytest.approx(2 * math.pi / w) and table.time_scale == table.period


@pytest.mark.filterwarnings("ignore::bundleimpact.NotASymmetryWarning")  # gravity breaks z: not the point here
def test_a_moving_guard_has_no_value_without_a_time(ball):
    table = _table(ball)
    with pytest.raises(bi.GuardError, match="moves"):
        table.value(np.array([0.3]))
    with pytest.raises(bi.InvalidInputError, match="moving guard"):
        bi.Reset(table, impact=bi.ElasticImpact(bi.FrameGuard(ball, "ball_bottom")))
    with pytest.raises(bi.InvalidInputError, match="at a time t"):
        bi.classify(bi.Bundle(ball, bi.JointGroup(ball, ["z"]), allow_broken=True), table)


def _plane_on_the_bob(cart, speed):
    """A wall x = 0.3 + speed t reached by the bob (its normal -x: admissible on the left)."""
    return bi.MovingPlane(cart, "bob", lambda t: ([0.3 + speed * t, 0.0, 0.0], [speed, 0.0, 0.0]), [-1.0, 0.0, 0.0])


@pytest.mark.parametrize("e", [0.0, 0.4, 1.0])
def test_surface_impact_is_restitution_on_the_relative_normal_velocity(cart, e):
    """v+ = v- - (1+e)(dh v- + h_t)/(dh M^-1 dh^T) M^-1 dh^T, the closed form, and the work lambda dh (v+ + v-)/2."""
    wall = _plane_on_the_bob(cart, -0.8)
    t = 0.25
    q = wall.at(t).project(np.array([0.0, math.cos(0.4), math.sin(0.4)]))
    v = np.array([0.3, 1.2])
    out = bi.SurfaceImpact(wall, restitution=e).apply(q, v, t=t)
    dh, ht = wall.gradient_at(q, t), wall.time_derivative(q, t)
    assert ht == pytest.approx(-0.8)  # h = -(x_bob - 0.3 - s t): dh/dt = s = -0.8 (the wall closes in)
    M = cart.mass_matrix(q)
    n = np.linalg.solve(M, dh)
    expected = v - (1 + e) * (dh @ v + ht) / (dh @ n) * n
    assert np.abs(out.v_plus - expected).max() < 1e-12
    assert dh @ out.v_plus + ht == pytest.approx(-e * (dh @ v + ht), abs=1e-12)
    assert np.abs(M @ (out.v_plus - v) - dh * out.impulse[0]).max() < 1e-12
    assert out.work == pytest.approx(out.impulse[0] * dh @ (out.v_plus + v) / 2, abs=1e-12)
    if e == 1.0:
        assert out.work == pytest.approx(-out.impulse[0] * ht, abs=1e-12)
        assert abs(out.work) > 0.1  # a moving wall does work; the same wall at rest does none
        still_wall = _plane_on_the_bob(cart, 0.0)
        still = bi.SurfaceImpact(still_wall).apply(still_wall.at(t).project(q), v, t=t)
        assert abs(still.work) < 1e-12


def test_ball_on_a_table_bounces_by_the_relative_law_and_energy_is_the_tables_work(ball):
    """Flight is the parabola; each impact obeys z'+ - s' = -e (z'- - s'); E_end - E_0 = sum of the works."""
    e, w, gamma = 0.6, 4 * math.pi, 1.1  # near its stable period-1 orbit (test_orbits): bouncing, no sticking
    A = gamma * G / w**2
    table = _table(ball, A, w)
    phi, T = math.acos(math.pi * (1 - e) / (1 + e) / gamma), 2 * math.pi / w
    run = bi.simulate(ball, [A * math.sin(phi) + 0.05], [1.05 * G * T / 2], t0=phi / w, t_final=3.0,
                      guards=[bi.Reset(table, impact=table.impact(e))])
    impacts = run.impacts
    assert run.status == "finished" and len(impacts) >= 5
    for ev in impacts:
        s_dot = A * w * math.cos(w * ev.time)
        assert ev.q[0] - 0.05 == pytest.approx(A * math.sin(w * ev.time), abs=1e-9)
        assert ev.v_plus[0] - s_dot == pytest.approx(-e * (ev.v_minus[0] - s_dot), abs=1e-9)
    # between the first two impacts the ball flies on the parabola
    t0, t1 = impacts[0].time, impacts[1].time
    z0, u0 = impacts[0].q[0], impacts[0].v_plus[0]
    assert t1 > t0
    assert impacts[1].q[0] == pytest.approx(z0 + u0 * (t1 - t0) - G * (t1 - t0) ** 2 / 2, abs=1e-9)
    work = bi.impact_work(run)
    assert work == pytest.approx([0.5 * (ev.v_plus[0] ** 2 - ev.v_minus[0] ** 2) for ev in impacts], abs=1e-12)
    energy = [0.5 * v[0] ** 2 + G * q[0] for q, v in zip(run.q[[0, -1]], run.v[[0, -1]], strict=True)]
    assert energy[1] - energy[0] == pytest.approx(work.sum(), abs=1e-8)


def test_no_missed_event_on_a_fast_table(ball):
    """A 50 Hz table under a ball tossed 5 mm above it: the first contact is the first root of z - r - s(t), found
    by a dense scan (1e-6 s) and Brent's method. Sampled only at the steps' ends and middles (as a fixed guard is),
    the free flight's long steps pass over it and the impact is found 14 ms late."""
    A, w, z0, u0 = 0.004, 2 * math.pi * 50, 0.055, 0.3
    ts = np.arange(0.0, 0.2, 1e-6)
    k = int(np.argmax(z0 - 0.05 + u0 * ts - G * ts**2 / 2 - A * np.sin(w * ts) < 0))
    first = brentq(lambda t: z0 - 0.05 + u0 * t - G * t * t / 2 - A * math.sin(w * t), ts[k - 1], ts[k], xtol=1e-14)
    found = []
    for dense in (True, False):
        table = _table(ball, A, w)
        if not dense:
            table.time_scale = math.inf
        run = bi.simulate(ball, [z0], [u0], t_final=1.0, guards=[bi.Reset(table, impact=table.impact(0.5))],
                          max_impacts=1)
        found.append(run.impacts[0].time)
        if dense:  # every recorded state is above the table (no penetration)
            assert min(table.at(t).value(q) for t, q in zip(run.t, run.q, strict=True)) > -1e-9
    assert abs(found[0] - first) < 1e-9
    assert found[1] - first > 1e-3  # the test can fail: without the table's time scale the event is missed


def test_treadmill_belt_moves_tangentially_and_a_frictionless_impact_does_not_feel_it(cart):
    belt = bi.MovingPlane(cart, "bob", lambda t: ([1.5 * t, 0.0, -0.6], [1.5, 0.0, 0.0]), [0.0, 0.0, 1.0])
    still = bi.FrameGuard(cart, "bob", [0, 0, 1], -0.6)
    q = still.project(np.array([0.0, math.cos(0.3), math.sin(0.3)]))
    v = np.array([0.2, -0.7])
    assert belt.time_derivative(q, 0.4) == 0.0 and belt.surface_velocity(q, 0.4) == pytest.approx([1.5, 0, 0])
    assert np.abs(belt.impact(0.5).apply(q, v, t=0.4).v_plus - bi.ElasticImpact(still, restitution=0.5)(q, v)).max() \
        < 1e-12


def _cart_guards(cart):
    """The paper's pendulum-cart surfaces, moving: a joint stop theta = a(t) (vertical for every t), and the level
    set of f = m l sin(theta) / (M + m) + x (horizontal, its eq. (hor_cart)) at c(t)."""
    a, c = (lambda t: 0.3 + 0.2 * math.sin(t)), (lambda t: 0.5 * math.sin(2 * t))
    da, dc = (lambda t: 0.2 * math.cos(t)), (lambda t: math.cos(2 * t))
    k = 0.5 * 0.7 / 1.5  # m l / (M + m) at the defaults M = 1, m = 0.5, l = 0.7

    def theta(q):
        return math.atan2(q[2], q[1])

    stop = bi.MovingFunctionGuard(cart, lambda q, t: theta(q) - a(t), lambda q, t: np.array([0.0, 1.0]),
                                  lambda q, t: -da(t), name="theta = a(t)")
    level = bi.MovingFunctionGuard(cart, lambda q, t: k * math.sin(theta(q)) + q[0] - c(t),
                                   lambda q, t: np.array([1.0, k * math.cos(theta(q))]), lambda q, t: -dc(t),
                                   name="f = c(t)")
    return stop, level


def test_vertical_for_every_t_preserves_the_connection(cart):
    """The paper's closing observation: S_t vertical for all t => A(v+) = A(v-), however the stop moves."""
    bundle = bi.Bundle(cart, bi.JointGroup(cart, ["x"]))
    stop, _ = _cart_guards(cart)
    for t in (0.0, 0.7, 2.1):
        rep = bi.classify(bundle, stop, t=t, samples=4, orbit_samples=2)
        assert rep.vertical and rep.connection == "preserved" and rep.preserved_residual < 1e-12
    # and along a simulated run: the momentum p_x never jumps at an impact on the moving stop
    run = bi.simulate(cart, [0.0, math.cos(0.8), math.sin(0.8)], [0.0, -2.5], t_final=3.0,
                      guards=[bi.Reset(stop, impact=stop.impact())], bundle=bundle)
    assert len(run.impacts) >= 2
    assert max(abs(e.momentum_plus[0] - e.momentum_minus[0]) for e in run.impacts) < 1e-12
    assert abs(bi.impact_work(run)).max() > 1e-3  # the moving stop does work, yet the momentum is kept


def test_horizontal_is_not_preserved_once_the_surface_moves(cart):
    """S_t horizontal at every t, yet the connection is no longer reversed (dim G = 1): for e = 1,
    A(v+) = -A(v-) - 2 h_t A(n) / (dh n); still reversed where the surface is momentarily at rest."""
    bundle = bi.Bundle(cart, bi.JointGroup(cart, ["x"]))
    _, level = _cart_guards(cart)
    at_rest = bi.classify(bundle, level, t=math.pi / 4, samples=4, orbit_samples=2)  # c'(pi/4) = 0
    assert at_rest.horizontal and at_rest.connection == "reversed"
    moving = bi.classify(bundle, level, t=0.0, samples=4, orbit_samples=2)
    assert moving.horizontal and moving.connection == "changed" and moving.reversed_residual > 1e-3
    assert moving.shape_kept  # T pi o Delta = T pi still holds: the jump is vertical
    t = 0.0
    q = level.at(t).project(np.array([0.1, math.cos(0.5), math.sin(0.5)]))
    v = np.array([-0.9, 0.4])
    v_plus = level.impact(1.0).apply(q, v, t=t).v_plus
    dh = level.gradient_at(q, t)
    n = np.linalg.solve(cart.mass_matrix(q), dh)
    A = bundle.connection
    assert A(q, v_plus) == pytest.approx(-A(q, v) - 2 * level.time_derivative(q, t) * A(q, n) / (dh @ n), abs=1e-12)


def test_moving_guard_arguments_are_refused_in_one_line(ball):
    with pytest.raises(bi.InvalidInputError, match="frequency"):
        _table(ball, frequency=0.0)
    with pytest.raises(bi.InvalidInputError, match="amplitude"):
        _table(ball, amplitude=-1.0)
    with pytest.raises(bi.InvalidInputError, match="motion"):
        bi.MovingPlane(ball, "ball", 3.0)
    with pytest.raises(bi.InvalidInputError, match="motion position"):  # its motion is read at construction
        bi.MovingPlane(ball, "ball", lambda t: (1.0, 2.0))
    bad = bi.MovingPlane(ball, "ball", lambda t: (1.0, 2.0), check=False)
    with pytest.raises(bi.InvalidInputError, match="motion position"):
        bad.at(0.0).value(np.array([0.1]))
    with pytest.raises(bi.InvalidInputError, match="velocity at t = 0 s is not the derivative of its position"):
        bi.MovingPlane(ball, "ball", lambda t: ([0, 0, 0.1 * math.sin(5 * t)], [0, 0, 0.1 * math.cos(5 * t)]))
    with pytest.raises(bi.InvalidInputError, match="acceleration at t = .* is not the derivative of its velocity"):
        bi.MovingPlane(ball, "ball", lambda t: ([0, 0, 0.1 * t * t], [0, 0, 0.2 * t], [0, 0, 0.1]))
    with pytest.raises(bi.InvalidInputError, match="SurfaceImpact needs a MovingGuard"):
        bi.SurfaceImpact(bi.FrameGuard(ball, "ball"))
    with pytest.raises(bi.InvalidInputError, match="SimulationResult"):
        bi.impact_work("run")


def test_readme_example_runs_and_says_what_the_closed_forms_say():
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    code = readme.split("## Moving impact surfaces and periodic orbits", 1)[1].split("```python", 1)[1]
    scope: dict = {}
    exec(compile("import numpy as np\nimport bundleimpact as bi\n" + code.split("```", 1)[0], "README", "exec"),
         scope)
    orbit, verdict = scope["orbit"], scope["verdict"]
    gamma, e = 0.3 * (2 * math.pi) ** 2 / G, 0.5
    phi = math.acos(math.pi * (1 - e) / (1 + e) / gamma)
    assert orbit.t % 1.0 == pytest.approx(phi / (2 * math.pi), abs=1e-9) and orbit.stable
    assert orbit.v[0] == pytest.approx(G / 2, abs=1e-9)
    assert verdict.vertical and verdict.connection == "preserved"


def test_the_shipped_ball_is_its_template():
    from bundleimpact import _catalog, _models

    assert (_catalog.robots_dir() / "bouncing_ball.urdf").read_text() == _models.bouncing_ball()
    heavy = bi.load("bouncing_ball", mass=2.0, radius=0.1)
    assert heavy.mass_matrix(np.array([0.3]))[0, 0] == pytest.approx(2.0)
    assert bi.FrameGuard(heavy, "ball_bottom").value(np.array([0.3])) == pytest.approx(0.2)


def test_frame_guard_on_a_one_dof_robot_has_a_gradient_row():
    """pinocchio returns a 1-DoF robot's 6 x 1 frame Jacobian as a (6,) array: the gradient is still (nv,)."""
    floor = bi.FrameGuard(bi.load("bouncing_ball"), "ball_bottom")
    assert floor.gradient(np.array([0.3])).shape == (1,) and floor.rate(np.array([0.3]), np.array([-2.0])) == -2.0


def test_surface_impact_keeps_held_contacts_at_rest():
    """A compass gait's swing foot strikes a rising plate while the stance foot is held: J_c v+ = 0 for the held
    rows, dh v+ + h_t = -e (dh v- + h_t) for the struck one, M (v+ - v-) = [dh; J_c]^T Lambda."""
    robot = bi.load("compass_gait")
    walker = bi.gait.Walker(robot, 0.0)
    plate = bi.MovingPlane(robot, "right_foot", lambda t: ([0.0, 0.0, -0.2 + 0.3 * t], [0.0, 0.0, 0.3]))
    stance = walker.contacts["left_foot"]
    q, v = walker.lift(np.array([0.25, -0.25, -1.0, -0.4]))  # left foot pinned at the origin, at rest
    t = float((walker.foot(q, "right_foot")[2] + 0.2) / 0.3)  # the plate reaches the swing foot at t
    out = plate.impact(0.3).apply(q, v, held=[stance], t=t)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    Jc = stance.jacobian(data)
    dh, ht = plate.gradient_at(q, t), plate.time_derivative(q, t)
    assert np.abs(Jc @ v).max() < 1e-12 and np.abs(Jc @ out.v_plus).max() < 1e-12
    assert dh @ out.v_plus + ht == pytest.approx(-0.3 * (dh @ v + ht), abs=1e-12)
    rows = np.vstack([dh, Jc])
    assert np.abs(robot.mass_matrix(q) @ (out.v_plus - v) - rows.T @ out.impulse).max() < 1e-10
