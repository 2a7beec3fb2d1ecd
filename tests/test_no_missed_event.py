"""No foot passes through its guard unseen, whatever the rounding of the event times.

The defect: an armed guard that starts a step a little below its surface (a projection's rounding, a released
foot's anchor at h ~ -1e-13) rising by less than that, then falling back, was never seen crossing (the crossing
was sought from h > 0), and a released foot that never rose above its surface sank up to ARM_TOL before it was
struck; the tilted anymal drop then "finished" with a foot 0.17 m below the ground once its event times moved by
~1e-13 s (Newton's iterates aimed half a tolerance early, or another event_tol).
"""

from __future__ import annotations

import functools
import importlib
import re

import numpy as np
import pinocchio as pin
import pytest
from points import load_block

import bundleimpact as bi
from bundleimpact.hybrid import _events
from bundleimpact.legged import scenarios
from bundleimpact.tolerances import COMPLEMENTARITY_TOL, SURFACE_TOL
from tests.conftest import assert_close

G = 9.81


@pytest.fixture(scope="module")
def block(tmp_path_factory: pytest.TempPathFactory) -> bi.Robot:
    return load_block(tmp_path_factory.mktemp("block"))


def _rise(block: bi.Robot, z0: float, vz: float) -> bi.SimulationResult:
    """The point-foot block from z0 (<= 0, within the guard's tolerance) rising at vz, sliding at 0.3 m/s."""
    q = pin.neutral(block.model)
    q[2] = z0
    v = np.zeros(6)
    v[0], v[2] = 0.3, vz
    reset = bi.Reset(bi.FrameGuard(block, "foot", normal=[0, 0, 1], offset=0.0),
                     add=[bi.Contact(block, "foot", friction=0.5)])
    return bi.simulate(block, q, v, t_final=0.2, guards=[reset])


@pytest.mark.parametrize("z0, vz", [(-1e-13, 1e-7), (-1e-10, 1e-5), (-5e-10, 3e-5)])
def test_a_foot_rising_from_just_below_its_surface_strikes_when_it_is_back_there(block: bi.Robot, z0: float,
                                                                                vz: float) -> None:
    """Rising at vz from z0 < 0 by vz^2 / 2g < |z0|, it never reaches h = 0: it is struck where it is back at
    z0, at t = 2 vz / g (the closed form of the ballistic return), then slides and sticks on the ground; it
    used to fall through unseen (finished 0.196 m below)."""
    assert vz**2 / (2 * G) < -z0
    run = _rise(block, z0, vz)
    assert run.status == "finished", run.message
    strike = run.events[0]
    assert strike.kind == bi.EventKind.IMPACT
    assert strike.time == pytest.approx(2 * vz / G, rel=1e-6)
    assert run.q[:, 2].min() >= z0 - SURFACE_TOL
    assert run.events[-1].kind == bi.EventKind.STICK


def test_a_rise_below_what_h_resolves_is_a_strike_at_once(block: bi.Robot) -> None:
    """Rising at 1e-9 m/s from -1e-13 m (a rise of 5e-20 m, below the rounding of h): struck within 2 vz / g,
    never below the ground by more than SURFACE_TOL."""
    run = _rise(block, -1e-13, 1e-9)
    assert run.status == "finished", run.message
    assert run.events[0].kind == bi.EventKind.IMPACT and run.events[0].time <= 2 * 1e-9 / G + 1e-12
    assert run.q[:, 2].min() >= -SURFACE_TOL


def test_a_foot_rising_from_its_surface_and_back_between_the_first_two_dense_samples_is_struck_there(
        block: bi.Robot) -> None:
    """Rising at vz from h = 0, its peak (vz / g) before the first dense sample of its first step and its return
    (2 vz / g) before the second: struck there, at the closed form's time, then slides and sticks (that sample
    up was not counted as up, so the return was missed: "failure")."""
    simulate_module = importlib.import_module("bundleimpact.hybrid.simulate")
    spacing = simulate_module._FIRST_STEP / (simulate_module._DENSE_SAMPLES - 1)  # the first step's dense samples
    vz = 0.75 * G * spacing  # peak at 3/4 of the first sample's time, back at 3/2 of it
    run = _rise(block, 0.0, vz)
    assert run.status == "finished", run.message
    strike = run.events[0]
    assert strike.kind == bi.EventKind.IMPACT
    assert spacing < strike.time < 2 * spacing  # between the first two samples, where it was missed
    assert strike.time == pytest.approx(2 * vz / G, rel=1e-6)
    assert run.q[:, 2].min() >= -SURFACE_TOL
    assert run.events[-1].kind == bi.EventKind.STICK


def _aimed_early(monkeypatch: pytest.MonkeyPatch) -> None:
    """Newton's iterates aimed half an event_tol before the root (the perturbation that found the defect)."""
    monkeypatch.setattr(_events, "newton_crossing", functools.partial(_events.newton_crossing, aim=0.5))


@pytest.mark.parametrize("event_tol, aim", [(1e-12, False), (1e-12, True), (3e-12, False), (1e-11, False),
                                            (1e-10, False), (1e-9, False)])
def test_the_tilted_anymal_drop_never_has_a_foot_through_the_ground(monkeypatch: pytest.MonkeyPatch,
                                                                    event_tol: float, aim: bool) -> None:
    """The tilted anymal drop (strikes, slips, lift-offs and sticks within 1e-6 s around t = 0.6248 s) at event
    times moved by the event tolerance or by Newton's aim: at every recorded state every foot is above
    -SURFACE_TOL (3e-12 and 1e-10, and the aimed run, used to finish with RH_FOOT 0.17 m below the ground)."""
    monkeypatch.setattr(scenarios, "simulate", functools.partial(bi.simulate, event_tol=event_tol))
    if aim:
        _aimed_early(monkeypatch)
    drop = scenarios.run_scenario("anymal_stand", t_final=1.0, tilt=0.2)
    assert drop.deepest() >= -SURFACE_TOL, drop.result.message
    assert drop.result.status in ("finished", "slipping"), drop.result.message  # a stop names its cause
    if drop.result.status == "slipping":  # the slide-to-stick defect (event_tol 1e-9: RF's force runs away), by name
        assert re.search(r"no (contact )?mode( \(stick, slide, release\))? is consistent", drop.result.message), \
            drop.result.message
        assert "cannot" not in drop.result.message  # its point feet (mu = 1) can slide: never "they cannot"


def test_a_crossing_the_locator_misses_stops_the_run_instead_of_finishing(block: bi.Robot,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """With a crossing search that finds nothing (a broken locator, injected), a dropped block goes through its
    guard: the run stops with "failure" naming the guard and the missed event, and no recorded state is inside."""
    simulate_module = importlib.import_module("bundleimpact.hybrid.simulate")
    monkeypatch.setattr(simulate_module, "crossing_bracket", lambda values, armed, max_jump=np.inf: (None, True))
    q = pin.neutral(block.model)
    q[2] = 0.1
    reset = bi.Reset(bi.FrameGuard(block, "foot", normal=[0, 0, 1], offset=0.0), add=[bi.Contact(block, "foot")])
    run = bi.simulate(block, q, np.zeros(6), t_final=1.0, guards=[reset])
    assert run.status == "failure"
    assert "'foot.z >= 0'" in run.message and "missed event" in run.message
    assert run.q[:, 2].min() >= -SURFACE_TOL


SOLO_FEET = ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")


@functools.cache
def _tumbling_solo(seed: int) -> tuple[bi.Robot, list[bi.FrameGuard], bi.SimulationResult]:
    """solo12 rolled 0.1 rad about the world x axis, tumbling (base rates 0.5 N(0, 1), joint rates N(0, 1) of
    ``seed``), dropped with its lowest foot 5 cm up onto four plastic point-foot strikes, no control."""
    robot = bi.load("solo12")
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in SOLO_FEET]
    q = np.array(robot.q0)
    base = pin.XYZQUATToSE3(q[:7])
    base.rotation = pin.rpy.rpyToMatrix(0.1, 0.0, 0.0) @ base.rotation
    q[:7] = pin.SE3ToXYZQUAT(base)
    q[2] += 0.05 - min(g.value(q) for g in guards)
    rng = np.random.default_rng(seed)
    nv = robot.model.nv
    v = np.zeros(nv)
    v[:6], v[6:] = 0.5 * rng.normal(size=6), rng.normal(size=nv - 6)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "point")]) for g in guards]
    return robot, guards, bi.simulate(robot, q, v, t_final=0.15, guards=resets)


def _jacobian(robot: bi.Robot, q: np.ndarray, frame: str) -> np.ndarray:
    """The world-aligned Jacobian (6, nv) of ``frame`` at q, from pinocchio."""
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return pin.getFrameJacobian(robot.model, data, robot.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)


def _normal_velocity(robot: bi.Robot, q: np.ndarray, v: np.ndarray, frame: str) -> float:
    """The world z velocity [m/s] of ``frame`` at (q, v)."""
    return float((_jacobian(robot, q, frame) @ v)[2])


@pytest.mark.parametrize("seed", [0, 2])
def test_a_foot_released_rising_at_a_strike_and_back_within_the_next_step_is_struck_again(seed: int) -> None:
    """A foot released at its neighbour's strike (held, its impulse would pull) leaves at a few mm/s and is back
    on the ground within the next step, its dense samples up at the first and below at the second: that return is
    a new strike, located, and the drop goes on (it stopped "failure", a missed event). Every foot stays above
    -SURFACE_TOL at every recorded state and on every step's dense output; every strike is complementary
    (pinocchio's Jacobians and mass matrix) and, plastic, loses kinetic energy."""
    robot, guards, run = _tumbling_solo(seed)
    assert run.status == "finished", run.message
    model = robot.model
    index = {g.frame: k for k, g in enumerate(guards)}
    leaving = [(e, f) for e in run.impacts for f in e.released
               if _normal_velocity(robot, e.q, e.v_plus, f) > 0.0]
    assert leaving, "no foot released rising at a strike: the run no longer shows the defect's event"
    for e, f in leaving:  # each is struck again later, approaching the ground
        again = [x for x in run.impacts if x.time > e.time and index[f] in x.guard_indices]
        assert again, f"{f}, released at t = {e.time:.9g} s, is never struck again"
        assert _normal_velocity(robot, again[0].q, again[0].v_minus, f) < 0.0
    worst = min(g.value(q) for g in guards for q in run.q)
    assert worst >= -SURFACE_TOL, f"a foot {worst:.2e} m below the ground at a recorded state"
    for step in run.steps:
        for t in np.linspace(step.t0, step.t1, 9)[1:-1]:
            q = step.state(t, model)[0]
            depth = min(g.value(q) for g in guards)
            assert depth >= -SURFACE_TOL, f"a foot {depth:.2e} m below the ground at t = {t:.9g} s (dense output)"
    data = model.createData()
    for e in run.impacts:
        M = pin.crba(model, data, e.q)
        M = np.triu(M) + np.triu(M, 1).T
        generalized = np.zeros(model.nv)
        scale = max(1e-3, float(np.abs(e.contact_impulses).max()))
        for f in e.contact_frames:
            p, J = e.impulse_of(f), _jacobian(robot, e.q, f)
            vn = float((J @ e.v_plus)[2])
            assert p[2] >= -COMPLEMENTARITY_TOL * scale, f"{f} pulled by {p[2]:.2e} N s at t = {e.time:.9g} s"
            assert vn >= -COMPLEMENTARITY_TOL, f"{f} enters the ground at {vn:.2e} m/s after t = {e.time:.9g} s"
            assert abs(p[2] * vn) <= COMPLEMENTARITY_TOL * scale, f"{f}: lambda_n v_n = {p[2] * vn:.2e}"
            generalized += J.T @ p
        assert_close(M @ (e.v_plus - e.v_minus), generalized, atol=1e-9 * max(1.0, float(np.abs(generalized).max())),
                     what="M dv = J^T p")  # the logged impulses are the impact's
        lost = 0.5 * e.v_minus @ M @ e.v_minus - 0.5 * e.v_plus @ M @ e.v_plus
        assert lost >= 0.0 and e.energy_lost >= 0.0, f"the strike at t = {e.time:.9g} s gains {-lost:.2e} J"
