"""SimulationOptions: one frozen, validated object of integrator and event options, with shorthands."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from points import BALL

import bundleimpact as bi
from bundleimpact.hybrid.options import GAIT_OPTIONS, default_event_tol, resolve


def test_defaults_come_from_the_named_tolerances():
    o = bi.SimulationOptions()
    assert (o.rtol, o.atol, o.event_tol, o.grazing_tol) == (bi.tolerances.INTEGRATOR_TOL, bi.tolerances.INTEGRATOR_TOL,
                                                            bi.tolerances.EVENT_TOL, bi.tolerances.GRAZING_TOL)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.rtol = 1.0
    with pytest.raises(TypeError):
        bi.SimulationOptions(1e-9)  # keyword-only


def test_shorthands_replace_single_fields_and_are_validated():
    base = bi.SimulationOptions(rtol=1e-8, max_impacts=3)
    o = resolve(base, bi.SimulationOptions(), atol=1e-9, rtol=None)
    assert (o.rtol, o.atol, o.max_impacts) == (1e-8, 1e-9, 3)
    assert resolve(None, base) is base
    with pytest.raises(bi.InvalidInputError, match="unknown simulation options"):
        base.replace(tolerance=1e-9)
    with pytest.raises(bi.InvalidInputError, match="options must be a SimulationOptions"):
        resolve({"rtol": 1e-9}, base)
    with pytest.raises(bi.InvalidInputError, match="rtol"):
        base.replace(rtol=2e-3)


def test_the_bounds_are_inclusive():
    lo, hi = bi.tolerances.INTEGRATOR_TOL_MIN, bi.tolerances.INTEGRATOR_TOL_MAX
    assert bi.SimulationOptions(rtol=lo, atol=hi).atol == hi
    assert bi.SimulationOptions(max_impacts=0, zeno_window=3, grazing_tol=0.0).max_impacts == 0
    assert bi.SimulationOptions(event_tol=bi.tolerances.EVENT_TOL_MAX).event_tol == bi.tolerances.EVENT_TOL_MAX


@pytest.mark.parametrize("rtol, expected", [(1e-14, 1e-12), (1e-11, 1e-12), (1e-10, 1e-12), (1e-9, 1e-11),
                                            (1e-8, 1e-10), (1e-7, 1e-9), (1e-5, 1e-9), (1e-3, 1e-9)])
def test_the_default_event_tolerance_follows_the_accuracy_asked_for(rtol, expected):
    """event_tol None (the default): min(1e-9, max(1e-12, 0.01 rtol 1 s)), Drake's witness isolation; 1e-12 at
    the default and gait tolerances. It follows rtol through replace; one given stays as given."""
    assert bi.SimulationOptions(rtol=rtol).event_tol == pytest.approx(expected, rel=1e-12)
    assert bi.SimulationOptions().replace(rtol=rtol).event_tol == pytest.approx(expected, rel=1e-12)
    assert bi.SimulationOptions(rtol=rtol).replace(rtol=1e-10).event_tol == bi.tolerances.EVENT_TOL
    assert bi.SimulationOptions(event_tol=3e-12).replace(rtol=rtol).event_tol == 3e-12
    assert GAIT_OPTIONS.event_tol == bi.tolerances.EVENT_TOL


def test_a_loose_run_is_located_to_its_default_tolerance():
    """A ball dropped from 1 m at rtol = atol = 1e-6 strikes after the closed-form time sqrt(2 / g) by at most
    2 event_tol (the default 1e-9 s) and the integration error (DOP853's, ~1e-12 s here), and it rebounds."""
    robot = bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")
    q = np.array([0.0, 1.0])
    reset = bi.Reset(bi.FrameGuard(robot, "ball", normal=[0, 0, 1], offset=0.0))
    run = bi.simulate(robot, q, np.zeros(2), t_final=0.5, guards=[reset],
                      options=bi.SimulationOptions(rtol=1e-6, atol=1e-6, method="DOP853"))
    g = float(np.linalg.norm(robot.model.gravity.linear))
    assert run.impacts and run.impacts[0].v_plus[1] > 0.0
    assert -1e-11 <= run.impacts[0].time - math.sqrt(2.0 / g) <= 2 * default_event_tol(1e-6) + 1e-11
