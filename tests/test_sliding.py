"""Coulomb sliding as a contact mode: closed forms of a block on planes, a frictional strike, quadruped drops.

The block is a free-flying rigid body with its contact frame at its centre of mass, so a contact force has
no moment about it and the block moves as a point mass m (its rotation is not excited): every number below
is Newtonian mechanics of a point mass with Coulomb friction, not the package's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from points import BLOCK, BLOCK_MASS
from scipy.integrate import quad

import bundleimpact as bi
from bundleimpact.hybrid import _sliding

MASS, G = BLOCK_MASS, 9.81
TIGHT = dict(rtol=1e-11, atol=1e-12)


@pytest.fixture(scope="module")
def block(tmp_path_factory: pytest.TempPathFactory) -> bi.Robot:
    path = tmp_path_factory.mktemp("block") / "block.urdf"
    path.write_text(BLOCK)
    return bi.load(str(path), root="free-flyer")


def _incline(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """(normal, downhill unit vector) of a plane tilted by theta about the world y axis."""
    return np.array([-math.sin(theta), 0.0, math.cos(theta)]), np.array([-math.cos(theta), 0.0, -math.sin(theta)])


def test_a_block_on_an_incline_sticks_below_the_friction_angle(block: bi.Robot) -> None:
    """tan(theta) < mu: the block stays put (no slip event, no motion)."""
    theta, mu = 0.3, 0.5
    assert math.tan(theta) < mu
    n, _ = _incline(theta)
    run = bi.simulate(block, pin.neutral(block.model), np.zeros(6), t_final=1.0,
                      contacts=[bi.Contact(block, "foot", normal=n, friction=mu)], **TIGHT)
    assert run.status == "finished" and run.events == []
    assert np.abs(run.q[-1][:3]).max() < 1e-12 and np.abs(run.v[-1]).max() < 1e-12


@pytest.mark.parametrize("theta, mu", [(0.5, 0.3), (0.7, 0.1), (0.4, 0.0)])
def test_a_block_on_an_incline_slides_with_the_closed_form_acceleration(block: bi.Robot, theta: float,
                                                                        mu: float) -> None:
    """tan(theta) > mu: it slides at once (a slip event at t = 0) with a = g (sin theta - mu cos theta)."""
    n, down = _incline(theta)
    run = bi.simulate(block, pin.neutral(block.model), np.zeros(6), t_final=1.0,
                      contacts=[bi.Contact(block, "foot", normal=n, friction=mu)], **TIGHT)
    assert run.status == "finished", run.message
    assert [(e.kind, e.time, e.contact_frames) for e in run.events] == [(bi.EventKind.SLIP, 0.0, ("foot",))]
    a = G * (math.sin(theta) - mu * math.cos(theta))
    for t, q, v in zip(run.t, run.q, run.v, strict=True):
        assert q[:3] @ down == pytest.approx(0.5 * a * t * t, rel=1e-9, abs=1e-12)
        assert abs(q[:3] @ n) < 1e-12  # on the plane
        world_v = pin.XYZQUATToSE3(q[:7]).rotation @ v[:3]
        assert world_v @ down == pytest.approx(a * t, rel=1e-9, abs=1e-12)


def test_the_sliding_force_is_on_the_cone_edge_and_opposes_the_slip(block: bi.Robot) -> None:
    """The sliding contact's force is f_n (n - mu s) with f_n = m g cos(theta) and s the slip direction."""
    theta, mu = 0.5, 0.3
    n, down = _incline(theta)
    c = bi.Contact(block, "foot", normal=n, friction=mu)
    model, data = block.model, block.model.createData()
    q, v = pin.neutral(model), np.zeros(6)
    v[:3] = 0.7 * down
    pin.computeAllTerms(model, data, q, v)
    sliding = _sliding.Sliding(c, down)
    _, lam, forces = _sliding.acceleration(model, data, [sliding], np.zeros(6), v)
    f_n = MASS * G * math.cos(theta)
    assert lam[0] == pytest.approx(f_n, rel=1e-12)
    np.testing.assert_allclose(forces[0], f_n * (n - mu * down), rtol=1e-12, atol=1e-12)
    assert c.cone_margin(forces[0]) == pytest.approx(0.0, abs=1e-12)


def _launch(block: bi.Robot, n: np.ndarray, height: float, v: np.ndarray, mu: float, t_final: float,
            control=None) -> bi.SimulationResult:  # noqa: ANN001
    """The block from ``height`` above the plane through the origin of normal n, velocity v (world = base axes
    at the identity orientation), struck plastically onto the plane with friction mu."""
    guard = bi.FrameGuard(block, "foot", normal=n, offset=0.0)
    q = pin.neutral(block.model)
    q[:3] = height * n
    reset = bi.Reset(guard, add=[bi.Contact(block, "foot", normal=n, friction=mu)])
    return bi.simulate(block, q, v, t_final=t_final, guards=[reset], control=control, **TIGHT)


@pytest.mark.parametrize("vx, vy, mu", [(2.0, 0.0, 0.4), (2.0, 0.5, 0.4), (-0.3, 1.1, 0.9)])
def test_a_sliding_block_stops_at_the_closed_form_time_and_distance_then_sticks(block: bi.Robot, vx: float,
                                                                               vy: float, mu: float) -> None:
    """Launched at speed v0 from height h onto flat ground, the block strikes at t_s = sqrt(2 h / g) with
    v_n = g t_s, leaves the plastic Coulomb strike at v0 - mu v_n, decelerates at mu g and stops at
    t_s + (v0 - mu v_n) / (mu g) = v0 / (mu g), after v0 t_s + (v0 - mu v_n)^2 / (2 mu g) along its initial
    direction; it sticks there."""
    v0, h = math.hypot(vx, vy), 0.002
    v = np.zeros(6)
    v[:2] = vx, vy
    run = _launch(block, np.array([0.0, 0.0, 1.0]), h, v, mu, 1.5 * v0 / (mu * G))
    assert run.status == "finished", run.message
    assert [e.kind for e in run.events] == [bi.EventKind.IMPACT, bi.EventKind.SLIP, bi.EventKind.STICK]
    stick = run.events[-1]
    assert stick.contact_frames == ("foot",)
    t_s = math.sqrt(2 * h / G)
    assert run.events[0].time == pytest.approx(t_s, rel=1e-9)
    assert stick.time == pytest.approx(v0 / (mu * G), rel=1e-9)
    d = v0 * t_s + (v0 - mu * G * t_s) ** 2 / (2.0 * mu * G)
    np.testing.assert_allclose(run.q[-1][:3], [d * vx / v0, d * vy / v0, 0.0], rtol=1e-9, atol=1e-12)
    assert np.abs(run.v[-1]).max() < 1e-12
    assert stick.energy_lost == pytest.approx(0.0, abs=1e-12)  # the slip has already stopped


def test_energy_bookkeeping_includes_the_friction_work(block: bi.Robot) -> None:
    """Struck onto an incline moving across it, the block slides down and along: from the strike on, T + V
    falls by the friction work int mu f_n |v_t| dt, f_n = m g cos(theta), |v_t| read from the run's dense output
    (the slip direction turns as the block speeds up downhill)."""
    theta, mu = 0.6, 0.35
    n, _ = _incline(theta)
    v = np.zeros(6)
    v[1] = 0.4
    run = _launch(block, n, 1e-3, v, mu, 0.8)
    assert run.status == "finished", run.message
    strike = run.events[0]
    assert strike.kind == bi.EventKind.IMPACT and run.events[1].kind == bi.EventKind.SLIP

    def speed(t: float, step) -> float:  # noqa: ANN001 - a Step
        q, v = step.state(t, block.model)
        w = pin.XYZQUATToSE3(q[:7]).rotation @ v[:3]
        return float(np.linalg.norm(w - (w @ n) * n))

    def energy(q: np.ndarray, v: np.ndarray) -> float:
        return float(pin.computeKineticEnergy(block.model, block.model.createData(), q, v)) + MASS * G * q[2]

    after = [s for s in run.steps if s.t0 >= strike.time]
    work = sum(quad(speed, s.t0, s.t1, args=(s,), epsabs=1e-13, epsrel=1e-12)[0] for s in after) * mu * MASS * G \
        * math.cos(theta)
    assert energy(strike.q, strike.v_plus) - energy(run.q[-1], run.v[-1]) == pytest.approx(work, rel=1e-8)
    assert energy(strike.q, strike.v_minus) - energy(strike.q, strike.v_plus) == pytest.approx(
        strike.energy_lost, rel=1e-12)


def _ball_drop(block: bi.Robot, vt: float, mu: float, restitution: float = 0.0) -> bi.SimulationResult:
    guard = bi.FrameGuard(block, "foot", normal=[0, 0, 1], offset=0.0)
    q = pin.neutral(block.model)
    q[2] = 0.1
    v = np.zeros(6)
    v[0], v[2] = vt, -1.0
    reset = bi.Reset(guard, add=[bi.Contact(block, "foot", friction=mu)], restitution=restitution)
    return bi.simulate(block, q, v, t_final=0.12, guards=[reset], **TIGHT)


@pytest.mark.parametrize("vt, mu", [(2.0, 0.3), (1.0, 0.8), (0.5, 0.05), (1.2, 0.0)])
def test_an_oblique_drop_follows_the_plastic_coulomb_impact(block: bi.Robot, vt: float, mu: float) -> None:
    """Plastic Coulomb impact of a point mass: v_n+ = 0, v_t+ = v_t- - mu |v_n-| if that stays positive, else 0;
    the impulse lies in the cone (on its edge while sliding), and the energy lost is T(v-) - T(v+) >= 0."""
    run = _ball_drop(block, vt, mu)
    assert run.status == "finished", run.message
    strike = run.impacts[0]
    vn = strike.v_minus[2]
    expected = max(vt - mu * abs(vn), 0.0)
    assert strike.v_plus[0] == pytest.approx(expected, abs=1e-12)
    assert abs(strike.v_plus[2]) < 1e-12 and abs(strike.v_plus[1]) < 1e-12
    p = strike.impulse_of("foot")[:3]
    assert p[2] == pytest.approx(MASS * abs(vn), rel=1e-12)
    assert math.hypot(p[0], p[1]) <= mu * p[2] * (1 + 1e-12) + 1e-12
    if expected > 0.0:
        assert p[0] == pytest.approx(-mu * p[2], rel=1e-12)  # on the edge, against the slip
        assert [e.kind for e in run.events][:2] == [bi.EventKind.IMPACT, bi.EventKind.SLIP]
    assert strike.energy_lost == pytest.approx(0.5 * MASS * (vn**2 + vt**2 - expected**2), rel=1e-10)
    assert strike.energy_lost >= 0.0


def test_a_bouncing_oblique_strike_keeps_newtons_normal_rebound_with_friction(block: bi.Robot) -> None:
    """With restitution e the normal velocity is reversed to -e v_n-, the normal impulse is (1 + e) m |v_n-| and
    the tangential velocity loses mu (1 + e) |v_n-| (the impulse on the cone's edge); no energy is gained."""
    e, mu, vt = 0.5, 0.2, 2.0
    run = _ball_drop(block, vt, mu, restitution=e)
    strike = run.impacts[0]
    vn = strike.v_minus[2]
    assert strike.v_plus[2] == pytest.approx(-e * vn, rel=1e-12)
    assert strike.v_plus[0] == pytest.approx(vt - mu * (1 + e) * abs(vn), rel=1e-12)
    assert strike.energy_lost > 0.0


def test_a_sliding_block_lifted_off_is_released_when_its_normal_force_reaches_zero(block: bi.Robot) -> None:
    """A block struck at t ~ 0 (v_n = -0.5, v_x = 3: it leaves the plastic Coulomb strike at 3 - mu 0.5) and
    pulled up by F(t) = k t slides until f_n = m g - k t = 0, t = m g / k, where it is released; until then
    x = v1 t - mu/2 (g t^2 - k t^3 / (3 m))."""
    k, mu = 40.0, 0.3

    def pull(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = np.zeros(6)
        tau[:3] = pin.XYZQUATToSE3(q[:7]).rotation.T @ np.array([0.0, 0.0, k * t])  # the base frame's force
        return tau

    v = np.zeros(6)
    v[0], v[2] = 3.0, -0.5
    run = _launch(block, np.array([0.0, 0.0, 1.0]), 0.0, v, mu, 0.7, control=pull)
    assert run.status == "finished", run.message
    strike, slip, lift = run.events
    assert strike.time < 1e-11 and slip.kind == bi.EventKind.SLIP
    assert lift.kind == bi.EventKind.LIFT_OFF and lift.released == ("foot",)
    assert lift.time == pytest.approx(MASS * G / k, rel=1e-9)
    t, v1 = lift.time, 3.0 - mu * 0.5
    assert lift.q[0] == pytest.approx(v1 * t - 0.5 * mu * (G * t * t - k * t**3 / (3 * MASS)), rel=1e-9)
    after = run.q[run.t > t + 0.05]
    assert len(after) and (after[:, 2] > 0).all()  # released: it flies


def test_a_flat_contact_outside_its_cone_still_stops_naming_the_contact_and_the_ratio(block: bi.Robot) -> None:
    """A flat contact (a sole) does not slide: leaving its cone stops the run with "slipping"."""
    theta, mu = 0.5, 0.3
    n, _ = _incline(theta)
    run = bi.simulate(block, pin.neutral(block.model), np.zeros(6), t_final=0.5,
                      contacts=[bi.Contact(block, "foot", "flat", normal=n, friction=mu)])
    assert run.status == bi.Status.SLIPPING
    assert "'foot'" in run.message and "flat contact does not slide" in run.message
    ratio = math.tan(theta) / mu
    assert f"{ratio:.6g}" in run.message


def test_random_frictional_strikes_satisfy_every_condition_of_the_coulomb_impact() -> None:
    """solo12, random states and approaches, mu = 0.5: each solution (checked here without the solver) has
    held feet at their normal target with lambda_n >= 0 and the impulse in the cone; a sticking foot stops
    (v_t+ = 0), a sliding one has its impulse on the edge opposite its slip (p_t = -mu p_n v_t+ / |v_t+|);
    released feet leave with zero impulse; and the plastic strike does not gain kinetic energy."""
    from bundleimpact.hybrid.complementarity import solve_impulses

    robot = bi.load("solo12")
    feet = ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
    contacts = [bi.Contact(robot, f, friction=0.5) for f in feet]
    rng = np.random.default_rng(7)
    model, data = robot.model, robot.model.createData()
    slid = 0
    for _ in range(12):
        q = pin.integrate(model, np.array(robot.q0), 0.2 * rng.standard_normal(model.nv))
        v = rng.standard_normal(model.nv)
        sol = solve_impulses(robot, model.createData(), q, v, contacts, [0.0] * 4)
        if sol is None:
            continue
        pin.computeJointJacobians(model, data, q)
        scale = 1e-9 * max(1.0, float(np.abs(np.concatenate(sol.impulses)).max()), float(np.abs(v).max()))
        for c, p, held, slides in zip(contacts, sol.impulses, sol.held, sol.sliding, strict=True):
            u = c.jacobian(data) @ sol.v_plus
            if not held:
                assert np.abs(p).max() == 0.0 and u[2] >= -scale
                continue
            assert abs(u[2]) <= scale and p[2] >= -scale
            pt, ut = p[:2], u[:2]
            assert np.linalg.norm(pt) <= 0.5 * p[2] + scale
            if slides:
                slid += 1
                assert np.linalg.norm(pt) == pytest.approx(0.5 * p[2], rel=1e-9)
                np.testing.assert_allclose(pt, -0.5 * p[2] * ut / np.linalg.norm(ut), atol=scale)
            else:
                assert np.abs(ut).max() <= scale
        T = [float(pin.computeKineticEnergy(model, data, q, x)) for x in (v, sol.v_plus)]
        assert T[1] <= T[0] * (1 + 1e-12)
    assert slid >= 3  # the frictional branch is exercised


DROPS = [("solo12_stand", dict(tilt=0.2)), ("solo12_stand", dict(velocity=0.3)),
         ("anymal_stand", dict(tilt=0.2)), ("anymal_stand", dict(velocity=0.3))]


@pytest.fixture(scope="module", params=DROPS, ids=[f"{n}-{k}" for n, kw in DROPS for k in kw])
def drop(request: pytest.FixtureRequest):  # noqa: ANN201
    name, kw = request.param
    return bi.legged.run_scenario(name, t_final=1.0, **kw)


def test_tilted_and_moving_quadruped_drops_finish_with_their_feet_sliding_then_sticking(drop) -> None:  # noqa: ANN001
    """The drops that used to stop "slipping" run to the end: feet slide (slip events) and stick again (a stick
    event after each foot's last slip, or it is released; a strike that makes a sliding foot stick logs it), and
    nothing penetrates the ground. (anymal tilted 0.2 rad stopped "slipping" at t = 0.6586 s while its modes were
    decided with the torques of the set in force, and once it finished, its hind right foot stuck at a strike with
    no stick event.)"""
    run = drop.result
    assert run.status == "finished", run.message
    kinds = [e.kind for e in run.events]
    assert bi.EventKind.SLIP in kinds and bi.EventKind.STICK in kinds
    for foot in drop.scenario.feet:
        mine = [e for e in run.events if foot in e.contact_frames or foot in e.released]
        slips = [i for i, e in enumerate(mine) if e.kind == bi.EventKind.SLIP]
        if slips:
            assert any(e.kind in (bi.EventKind.STICK, bi.EventKind.LIFT_OFF) or (
                e.kind == bi.EventKind.IMPACT and foot in e.released) for e in mine[slips[-1] + 1:]), foot
    assert drop.deepest() >= -1e-9


def test_every_strike_of_the_drops_is_in_the_cone_and_loses_energy(drop) -> None:  # noqa: ANN001
    """Each strike's impulse of each held foot: lambda_n >= 0, |lambda_t| <= mu lambda_n; T(v+) <= T(v-)."""
    run = drop.result
    for e in run.impacts:
        for frame in e.contact_frames:
            p = e.impulse_of(frame)[:3]
            slack = 1e-9 * max(1.0, float(np.abs(e.contact_impulses).max()))
            assert p[2] >= -slack
            assert math.hypot(p[0], p[1]) <= 1.0 * p[2] + slack
        assert e.energy_lost >= -1e-12


def test_every_stick_logs_the_impulse_that_takes_out_the_residual_slip(drop) -> None:  # noqa: ANN001
    """A contact that stops sliding sticks with the slip left at the located stop projected out (a plastic
    impulse on the contacts held there): its stick event logs that impulse, the sticking contact first, so that
    M (v+ - v-) = sum_c J_c^T w_c with pinocchio's own mass matrix and frame Jacobians (world-aligned, at the
    frames' origins) and the logged world wrench impulses w_c, to 1e-9 of the impulse's own size."""
    run = drop.result
    model = drop.bundle.robot.model
    data = model.createData()
    sticks = [e for e in run.events if e.kind == bi.EventKind.STICK]
    assert sticks
    moved = 0
    for e in sticks:
        n = len(e.contact_frames)
        assert n and e.contact_impulses.shape == (6 * n,)
        assert e.contact_frames[0] in e.name.split("+")  # the sticking contact first
        pin.computeJointJacobians(model, data, e.q)
        gen = np.zeros(model.nv)
        for f in e.contact_frames:
            J = pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)
            gen += J.T @ e.impulse_of(f)
        M = pin.crba(model, data, e.q)
        M = np.triu(M) + np.triu(M, 1).T
        dv = M @ (e.v_plus - e.v_minus)
        moved += float(np.abs(dv).max()) > 0.0
        assert np.abs(dv - gen).max() <= 1e-9 * max(1e-6, float(np.abs(gen).max())), e
    assert moved  # some stick took a residual slip out (the identity is not 0 = 0 throughout)


def test_steering_reports_where_the_slip_turned_against_its_held_direction(block: bi.Robot) -> None:
    """`_Run._steer` at a step's end: a slip along the held direction keeps the dynamics (False: the start's
    acceleration stands); one turned against it (v_t . s < 0, where `Sliding.direction` kept s) changes the
    force's direction (True: the run evaluates the start again), and the held direction is then the slip's."""
    from bundleimpact.hybrid._flow import Flow
    from bundleimpact.hybrid.options import SimulationOptions
    from bundleimpact.hybrid.simulate import _Run

    theta, mu = 0.5, 0.3
    n, down = _incline(theta)
    sliding = _sliding.Sliding(bi.Contact(block, "foot", normal=n, friction=mu), down)
    q = pin.neutral(block.model)
    flow = Flow(block)
    flow.set_contacts([sliding], q)
    run = _Run(block, flow, [], None, SimulationOptions())
    v = np.zeros(6)
    v[:3] = 0.7 * down
    before = flow.acceleration(0.0, q, v)
    assert run._steer(q, v) is False
    np.testing.assert_array_equal(flow.acceleration(0.0, q, v), before)
    v[:3] = -0.7 * down  # turned: the force along the held direction until steered
    held = flow.acceleration(0.0, q, v)
    assert run._steer(q, v) is True
    np.testing.assert_allclose(sliding.reference, -down, atol=1e-15)
    after = flow.acceleration(0.0, q, v)
    assert np.abs(after - held).max() > 1.0  # mu g cos(theta) 2 along the slope: the friction turned with it


def test_a_foot_released_under_a_contact_aware_control_is_decided_with_the_torques_it_gets_released() -> None:
    """solo12's stand scenario dropped level at 0.6 m/s: its joint PD's gravity feed-forward is carried by the
    feet in contact, so releasing a foot changes the torques. Its hind right foot, sliding, unloads at
    t = 0.16467974 s; decided with the torques of the set it was in, releasing it looked consistent, and under the
    torques of the set without it the foot fell back at once: struck, slid, released, over and over at that instant
    (the run stopped "zeno"). Each mode is now decided with its own torques (`Flow.torques_with`), and the drop
    runs to the end and stands."""
    run = bi.legged.run_scenario("solo12_stand", t_final=1.0, drop=0.05, tilt=0.0, velocity=0.6)
    result = run.result
    assert result.status == bi.Status.FINISHED, result.message
    assert max(r.guard.value(result.q[-1]) for r in run.guards) < 0.01  # every foot on the ground
    at = [e for e in result.events if abs(e.time - 0.16467974) <= 1e-6]
    assert len(at) <= 4  # no strike, slip and release going round there


def test_strikes_going_round_at_one_instant_with_mode_events_between_are_no_mode_not_zeno(block: bi.Robot) -> None:
    """`_Run._mode_cycle` where `zeno_time` fires: a guard struck again and again within SIMULTANEOUS_TOL with its
    contact's slip and lift-off events between is reported "slipping" (the cycle, the foot, the count); the same
    strikes with no such event between, or spread over time, are left to the Zeno verdict (None)."""
    from bundleimpact.hybrid._flow import Flow
    from bundleimpact.hybrid.options import SimulationOptions
    from bundleimpact.hybrid.simulate import _Run

    guard = bi.FrameGuard(block, "foot", normal=[0, 0, 1], offset=0.0)
    reset = bi.Reset(guard, add=[bi.Contact(block, "foot", "point")])
    q, v = pin.neutral(block.model), np.zeros(block.model.nv)

    def run_with(times: list[float], modes: bool) -> bi.SimulationResult | None:
        run = _Run(block, Flow(block), [reset], None, SimulationOptions())
        run.fire_times[0] = list(times)
        for t in times:
            run._log(bi.EventKind.IMPACT, guard.name, 0, t, q, v, v, np.zeros(3), frames=("foot",))
            if modes:
                run._log(bi.EventKind.SLIP, "foot", -1, t, q, v, v, np.zeros(0), frames=("foot",))
                run._log(bi.EventKind.LIFT_OFF, "foot", -1, t, q, v, v, np.zeros(0), released=("foot",))
        return run._mode_cycle(0, times[-1])

    t = 0.3
    out = run_with([0.1, 0.2, t, t + 1e-12, t + 2e-12, t + 2e-12], modes=True)
    assert out is not None and out.status == bi.Status.SLIPPING
    assert out.message.startswith("the strike of ['foot'] on 'foot.z >= 0', then slip, lift-off, repeat 4 times")
    assert "not Zeno" in out.message
    assert run_with([0.1, 0.2, t, t + 1e-12, t + 2e-12], modes=False) is None  # strikes alone: Zeno decides
    assert run_with([0.1, 0.2, t, t + 1e-6, t + 1.5e-6], modes=True) is None  # spread over time: not one instant


def test_the_force_complementarity_decides_each_mode_with_the_torques_that_act_in_it(block: bi.Robot) -> None:
    """`solve_forces` with torques that depend on the contacts: a block on the ground pushed up by 2 m g while its
    foot is held and by nothing once released. Held, its normal force would pull (m g - 2 m g); released, it
    falls (-g): no mode is consistent (None), each decided with its own torques, asked once per set. With the held
    set's torques for both (a single array, as before), release looked consistent: separating at +g."""
    from bundleimpact.hybrid.complementarity import solve_forces

    contact = bi.Contact(block, "foot", "point", friction=None)
    q, v = pin.neutral(block.model), np.zeros(block.model.nv)
    push = np.zeros(block.model.nv)
    push[2] = 2.0 * MASS * G  # the base's z force (the block's frame: world axes at the identity)
    asked: list[tuple[str, ...]] = []

    def tau(frames: tuple[str, ...]) -> np.ndarray:
        asked.append(frames)
        return push if frames else np.zeros(block.model.nv)

    data = block.model.createData()
    assert solve_forces(block, data, q, v, tau, [contact]) is None
    assert sorted(asked) == [(), ("foot",)]
    held_torques = solve_forces(block, data, q, v, push, [contact])
    assert held_torques is not None and held_torques.held == (False,)
    assert held_torques.separation[0] == pytest.approx(G, rel=1e-12)


def test_torques_with_asks_a_control_of_the_contacts_with_the_frames_given_and_any_other_as_always(block) -> None:
    """`Flow.torques_with(t, q, v, frames)`: a 4-argument control gets those frames (not the flow's active set); a
    3-argument one is called as always; no control gives zeros; torques of the wrong shape are refused in one line."""
    from bundleimpact.hybrid._flow import Flow

    q, v, nv = pin.neutral(block.model), np.zeros(block.model.nv), block.model.nv
    seen: list[tuple[str, ...]] = []

    def aware(t: float, q: np.ndarray, v: np.ndarray, contacts: tuple[str, ...]) -> np.ndarray:
        seen.append(contacts)
        return np.full(nv, float(len(contacts)))

    flow = Flow(block, control=aware)
    flow.set_contacts([bi.Contact(block, "foot", "point")], q)
    np.testing.assert_array_equal(flow.torques_with(0.0, q, v, []), np.zeros(nv))
    np.testing.assert_array_equal(flow.torques_with(0.0, q, v, ["foot"]), np.ones(nv))
    assert seen == [(), ("foot",)]
    plain = Flow(block, control=lambda t, q, v: np.full(nv, 3.0))
    np.testing.assert_array_equal(plain.torques_with(0.0, q, v, ["foot"]), np.full(nv, 3.0))
    np.testing.assert_array_equal(Flow(block).torques_with(0.0, q, v, ["foot"]), np.zeros(nv))
    with pytest.raises(bi.InvalidInputError, match="control must return"):
        Flow(block, control=lambda t, q, v, contacts: np.zeros(2)).torques_with(0.0, q, v, ["foot"])


def test_a_slip_that_turns_a_right_angle_within_a_step_slides_on_instead_of_sticking() -> None:
    """anymal dropped tilted and turning under a soft PD: RF's slip turns ~90 degrees within one step, so its stop
    function v_t . s (s held from the step's start) crosses zero while the foot slides at 3.9 cm/s. That used to be
    a stick with no impulse logged (0.5 mJ and 0.027 N s of SE(2) momentum gone with it); now the foot slides on
    along v_t (its sliding dynamics then jam: a tangential impact, its impulses logged, in their cones), and every
    stick whose logged impulse is below 1e-3 N s (the residual slip of a located stop projected out) is of a foot
    that had stopped (below 1 mm/s, its momentum change below 1e-3 N s)."""
    robot = bi.load("anymal")
    model, data = robot.model, robot.model.createData()
    feet = ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"]
    guards = [bi.FrameGuard(robot, f) for f in feet]
    q = np.array(robot.q0)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.15, 0.05, 0.3)).coeffs()
    q[2] += 0.06 - min(g.value(q) for g in guards)
    v = np.zeros(model.nv)
    v[0], v[1], v[5] = 0.3, -0.2, 0.8
    v[6:] = 0.3 * np.random.default_rng(0).normal(size=model.nv - 6)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2"))
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "point")]) for g in guards]
    run = bi.simulate(robot, q, v, t_final=0.16, guards=resets, bundle=bundle,
                      control=bi.JointPD(robot, robot.q0, kp=40.0, kd=0.2))
    assert run.status == "finished", run.message
    sticks = [e for e in run.events if e.kind == "stick"]
    quiet = [e for e in sticks if float(np.abs(e.contact_impulses).max(initial=0.0)) < 1e-3]
    assert quiet and len(quiet) < len(sticks)
    for e in sticks:
        if any(e is x for x in quiet):
            continue
        for f in e.contact_frames:  # a tangential impact: each contact's impulse in its (unit) Coulomb cone
            p = e.impulse_of(f)[:3]
            assert p[2] >= -1e-12 and math.hypot(p[0], p[1]) <= p[2] * (1 + 1e-9) + 1e-12, (e.time, f, p)
    for e in quiet:
        pin.forwardKinematics(model, data, e.q, e.v_minus)
        pin.updateFramePlacements(model, data)
        slip = pin.getFrameVelocity(model, data, robot.frame_id(e.name), pin.LOCAL_WORLD_ALIGNED).linear[:2]
        assert float(np.linalg.norm(slip)) < 1e-3, (e.time, e.name, slip)  # it had stopped (the old stick: 3.9 cm/s)
        assert float(np.linalg.norm(e.momentum_plus - e.momentum_minus)) < 1e-3, (e.time, e.name)  # was 0.027 N s
