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
from bundleimpact.tolerances import SURFACE_TOL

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
