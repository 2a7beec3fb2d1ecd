"""Energy at strikes: Newton's restitution on the normal rows with the tangential rows stopped can gain kinetic
energy where the inertia couples the rows (Kane's example); a run says so (`ImpactEnergyWarning`), a plastic
strike never gains."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi

FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]


def _drop(robot: bi.Robot, restitution: float) -> tuple[bi.SimulationResult, list[warnings.WarningMessage]]:
    """solo12 tilted and tumbling (seed 1), dropped 5 cm onto four point feet struck with ``restitution``."""
    guards = [bi.FrameGuard(robot, f) for f in FEET]
    rng = np.random.default_rng(1)
    q = np.array(robot.q0)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*(0.1 * rng.normal(size=3)))).coeffs()
    q[2] += 0.05 - min(g.value(q) for g in guards)
    v = np.zeros(robot.model.nv)
    v[:6], v[6:] = 0.5 * rng.normal(size=6), rng.normal(size=12)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame, "point")], restitution=restitution) for g in guards]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = bi.simulate(robot, q, v, t_final=0.3, guards=resets, max_impacts=30)
    return run, [w for w in caught if issubclass(w.category, bi.ImpactEnergyWarning)]


def test_an_elastic_strike_that_gains_energy_is_said_once_and_marked_by_its_energy_lost():
    robot = bi.load("solo12")
    run, said = _drop(robot, 1.0)
    gains = [e for e in run.impacts if e.energy_lost < 0.0]
    assert gains and min(e.energy_lost for e in gains) < -1e-3  # millijoules, no rounding
    for e in gains:  # the event's own bookkeeping: T(v-) - T(v+) from pinocchio
        data = robot.model.createData()
        lost = pin.computeKineticEnergy(robot.model, data, e.q, e.v_minus) - \
            pin.computeKineticEnergy(robot.model, data, e.q, e.v_plus)
        assert e.energy_lost == pytest.approx(lost, rel=1e-9, abs=1e-15)
    assert len(said) == 1  # once a run
    first = gains[0]
    assert f"at t = {first.time:.9g} s gains {-first.energy_lost:.3e} J" in str(said[0].message)
    assert "Kane's example" in str(said[0].message)


def test_a_plastic_drop_never_gains_and_says_nothing():
    run, said = _drop(bi.load("solo12"), 0.0)
    assert run.impacts and min(e.energy_lost for e in run.impacts) >= 0.0
    assert not said
