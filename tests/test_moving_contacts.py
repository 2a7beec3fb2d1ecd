"""Contacts on a moving surface (`bi.MovingContact`): a block resting on a vibrating table leaves it where the
table falls faster than gravity and lands back plastically (relative velocity zero), against the closed forms;
the compass gait walking on a treadmill simulated in the lab frame is the belt-frame gait moved by -u t (the
exact Galilean boost of a constant belt speed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import bundleimpact as bi

G, W = 9.81, 2 * math.pi

AGREE = 1e-9
"""Agreement [s, rad, m, m/s] of the simulation with a closed form or with an exact symmetry (integrator at 1e-12)."""


@pytest.fixture(scope="module")
def ball():
    return bi.load("bouncing_ball")


def _block_run(ball, gamma, t_final, impacts=20):
    """The block at rest on a table z = A sin(w t), Gamma = A w^2 / g, from t = 0 (table at its mean height)."""
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / W**2, frequency=W)
    rest = bi.MovingContact(table, "normal")
    q0 = np.array([0.0]) - table.at(0.0).value(np.array([0.0]))
    run = bi.simulate(ball, q0, np.array([table.amplitude * W]), t_final=t_final, guards=[bi.Reset(table, add=[rest])],
                      contacts=[rest], max_impacts=impacts, rtol=1e-12, atol=1e-12)
    return table, run


@pytest.mark.parametrize("gamma", [1.5, 2.2])
def test_a_block_leaves_the_table_where_it_falls_faster_than_gravity_and_lands_back(ball, gamma):
    """Lift-off at A w^2 sin(phase) = g (the normal force m (g + z'') reaches zero), the free flight's landing
    (root of z_l + u_l s - g s^2 / 2 = A sin(w (t_l + s)), by Brent's method) and v+ = the table's velocity."""
    table, run = _block_run(ball, gamma, 2.0)
    assert run.status == "finished", run.message
    kinds = [e.kind for e in run.events]
    assert kinds[:4] == ["lift-off", "impact", "lift-off", "impact"]
    A = table.amplitude
    phase = math.asin(1.0 / gamma)
    for e in run.events:
        if e.kind == "lift-off":
            assert abs(((W * e.time) % (2 * math.pi)) - phase) < AGREE
            assert abs(e.v_plus[0] - A * W * math.cos(W * e.time)) < AGREE  # it leaves with the table's velocity
            t_l, z_l, u_l = e.time, table.height(e.time), A * W * math.cos(W * e.time)
        else:
            def gap(s: float, t_l: float = t_l, z_l: float = z_l, u_l: float = u_l) -> float:
                return z_l + u_l * s - 0.5 * G * s * s - table.height(t_l + s)

            s = brentq(gap, 1e-3, 2.0, xtol=1e-15)
            assert abs(e.time - (t_l + s)) < AGREE
            assert abs(e.v_plus[0] - A * W * math.cos(W * e.time)) < AGREE  # plastic: at rest on the table
            assert abs(e.v_minus[0] - (u_l - G * s)) < AGREE
            assert e.v_minus[0] < e.v_plus[0]  # it was approaching the table
    on = np.array([table.at(t).value(q) for t, q in zip(run.t, run.q, strict=True)])
    assert on.min() > -AGREE  # never below the table


def test_a_block_on_a_table_below_one_g_never_leaves(ball):
    """Gamma = 0.8 < 1: the normal force m (g - A w^2 sin(w t)) stays positive; the block rides the table."""
    table, run = _block_run(ball, 0.8, 2.0)
    assert run.status == "finished" and not run.events, run.message
    for t, q, v in zip(run.t, run.q, run.v, strict=True):
        assert abs(table.at(t).value(q)) < AGREE
        assert abs(v[0] - table.amplitude * W * math.cos(W * t)) < AGREE


def test_the_treadmill_walker_in_the_lab_is_the_belt_gait_boosted():
    """Belt speed u constant: the lab run (contacts and strikes on the moving belt) equals the belt-frame run
    (fixed contacts) with every point moved by -u t along the slope: event times and states to 1e-9."""
    robot, slope, u = bi.load("compass_gait"), math.radians(3), 0.4
    walker = bi.gait.Walker(robot, slope)
    shape = bi.gait.find_limit_cycle(robot, slope=slope).fixed_point
    belt = walker.walk(shape, steps=3)
    tan = walker.tangent
    planes = {f: bi.MovingPlane(robot, f, lambda t: (-u * t * tan, -u * tan, np.zeros(3)), walker.normal)
              for f in walker.spec.feet}
    rides = {f: bi.MovingContact(planes[f], "planar") for f in walker.spec.feet}
    resets = [bi.Reset(planes[f], add=[rides[f]], remove=[g for g in walker.spec.feet if g != f],
                       when=lambda q, frames, f=f: walker.strikes(q, frames, f)) for f in walker.spec.feet]
    q0, v0 = walker.lift(shape)
    v0[walker.base_v] -= u * tan[[0, 2]]
    lab = bi.simulate(robot, q0, v0, t_final=belt.t[-1] + 1.0, guards=resets, contacts=[rides[walker.spec.feet[0]]],
                      options=walker.options.replace(max_impacts=3))
    assert lab.status == belt.status == "impact_cap"
    assert len(lab.impacts) == len(belt.impacts) == 3
    for b, e in zip(belt.impacts, lab.impacts, strict=True):
        assert abs(b.time - e.time) < AGREE
        q, v_minus, v_plus = b.q.copy(), b.v_minus.copy(), b.v_plus.copy()
        q[walker.base_q] -= u * b.time * tan[[0, 2]]
        v_minus[walker.base_v] -= u * tan[[0, 2]]
        v_plus[walker.base_v] -= u * tan[[0, 2]]
        assert np.abs(q - e.q).max() < AGREE
        assert np.abs(v_minus - e.v_minus).max() < AGREE and np.abs(v_plus - e.v_plus).max() < AGREE
        stance = walker.spec.feet[e.guard_index]  # the struck foot rides the belt: its velocity is the belt's
        assert np.abs(walker._foot_jacobian(e.q, stance) @ e.v_plus + u * tan[[0, 2]]).max() < AGREE


def test_moving_contacts_refuse_what_they_cannot_ride(ball):
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=0.1, frequency=W)
    with pytest.raises(bi.InvalidInputError, match="MovingPlane"):
        bi.MovingContact(bi.FrameGuard(ball, "ball_bottom"))
    with pytest.raises(bi.InvalidInputError, match="acceleration"):
        bi.MovingContact(bi.MovingPlane(ball, "ball_bottom", lambda t: ([0, 0, 0.1 * t], [0, 0, 0.1])))
    with pytest.raises(bi.UnknownNameError, match="normal"):
        bi.MovingContact(table, "rolling")
    with pytest.raises(bi.InvalidInputError, match="frame origin"):
        bi.MovingContact(bi.VibratingTable(ball, "ball", amplitude=0.1, frequency=W, point=[0, 0, -0.05]))
    assert "normal" in repr(bi.MovingContact(table, "normal"))


def test_the_readme_moving_surfaces_example_runs_and_says_what_the_readme_says():
    readme = (__import__("pathlib").Path(__file__).parents[1] / "README.md").read_text()
    code = readme.split("## Moving impact surfaces and periodic orbits", 1)[1].split("```python", 1)[1]
    scope: dict = {}
    exec(compile("import numpy as np\nimport bundleimpact as bi\n" + code.split("```", 1)[0], "README", "exec"), scope)
    pd = [b.parameter for b in scope["family"].bifurcations if b.kind == "period-doubling"]
    e = 0.5
    assert len(pd) == 1 and abs(pd[0] - math.hypot(math.pi * (1 - e) / (1 + e), 2 * (1 + e * e) / (1 + e) ** 2)) < 1e-9
    assert f"{pd[0]:.10f}".startswith("1.5268237005")
    run, table = scope["run"], scope["table"]
    gamma = table.amplitude * W**2 / G
    lift = [ev for ev in run.events if ev.kind == "lift-off"]
    assert run.status == "finished" and lift and [ev.kind for ev in run.events][1] == "impact"
    assert abs((W * lift[0].time) % (2 * math.pi) - math.asin(1 / gamma)) < AGREE


def test_the_table_contact_keeps_no_clock_interleaved_runs_equal_the_runs_apart(ball):
    """The block on the table (Gamma = 0.8) run inside another run's control, every 100th dynamics evaluation,
    with the same MovingContact: both equal their solo runs bit for bit. (With the contact's old clock, set by
    each simulation, the outer run read the inner run's time and drifted off: 126 states instead of the solo's.)"""
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=0.8 * G / W**2, frequency=W)
    rest = bi.MovingContact(table, "normal")
    zero = np.zeros(1)

    def ride(t0, t1, control=None):
        return bi.simulate(ball, [table.height(t0) + 0.05], [table.amplitude * W * math.cos(W * t0)], t0=t0,
                           t_final=t1, contacts=[rest], control=control, rtol=1e-12, atol=1e-12)

    solo_outer, solo_inner = ride(0.0, 0.6, lambda t, q, v: zero), ride(0.37, 0.45)
    inner, calls = [], [0]

    def control(t, q, v):
        calls[0] += 1
        if calls[0] % 100 == 1:
            inner.append(ride(0.37, 0.45))
        return zero

    outer = ride(0.0, 0.6, control)
    assert len(inner) >= 3
    for run, solo in [(outer, solo_outer)] + [(b, solo_inner) for b in inner]:
        assert np.array_equal(run.t, solo.t) and np.array_equal(run.q, solo.q) and np.array_equal(run.v, solo.v)
