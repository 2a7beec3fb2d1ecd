"""The contact drift a run leaves alone (`drift_tol`): the tolerance's, never more, and no accuracy lost for it."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid._flow import drift_tol
from bundleimpact.hybrid.options import GAIT_OPTIONS
from bundleimpact.tolerances import CONTACT_TOL, DRIFT_TOL, GAIT_TOL, INTEGRATOR_TOL

SLOPE = math.radians(3.0)


def test_the_drift_left_alone_is_a_fraction_of_atol_and_contact_tol_at_the_defaults():
    assert drift_tol(INTEGRATOR_TOL) == CONTACT_TOL and drift_tol(GAIT_TOL) == CONTACT_TOL
    assert drift_tol(1e-5) == pytest.approx(DRIFT_TOL * 1e-5) and drift_tol(1e-5) > CONTACT_TOL


@pytest.fixture(scope="module")
def compass():
    robot = bi.load("compass_gait")
    return robot, bi.gait.find_limit_cycle(robot, slope=SLOPE).fixed_point


def _drift(robot: bi.Robot, run: bi.SimulationResult, contact: bi.Contact, anchor: np.ndarray, k0: int,
           k1: int) -> tuple[float, float]:
    """The largest residual [m] and relative velocity (over max(1, |v|)) of ``contact`` at records k0..k1 - 1."""
    data = robot.model.createData()
    worst_r = worst_v = 0.0
    for q, v in zip(run.q[k0:k1], run.v[k0:k1], strict=True):
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        worst_r = max(worst_r, float(np.abs(contact.residual(data, anchor)).max()))
        worst_v = max(worst_v, float(np.abs(contact.jacobian(data) @ v).max()) / max(1.0, float(np.abs(v).max())))
    return worst_r, worst_v


@pytest.mark.parametrize("tol", [1e-5, 1e-7])
def test_a_loose_walk_keeps_its_stance_foot_within_the_drift_and_its_period(compass, tol):
    """50 compass strides at rtol = atol = tol: at every recorded state of the first stance the pinned foot is off
    its anchor by at most drift_tol(tol) (and its velocity likewise), and the period is the tight run's to 10 tol
    (the accuracy the tolerance asks for, not lost to the drift left alone)."""
    robot, x = compass
    loose = Walker(robot, SLOPE, options=GAIT_OPTIONS.replace(rtol=tol, atol=tol, method="DOP853"))
    tight = Walker(robot, SLOPE, options=GAIT_OPTIONS.replace(method="DOP853"))
    run = loose.walk(x, steps=3)
    strike = run.impacts[0]
    first = int(np.searchsorted(run.t, strike.time))  # the records before the first strike: one stance
    stance = loose.spec.feet[0]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, run.q[0])
    contact = loose.contacts[stance]
    anchor = data.oMf[contact.frame_id].copy()
    worst_r, worst_v = _drift(robot, run, contact, anchor, 0, first)
    assert worst_r <= drift_tol(tol) and worst_v <= drift_tol(tol)
    assert worst_r > CONTACT_TOL  # the drift is there, and left alone: the test sees what it tests
    periods = np.diff([0.0, *[e.time for e in run.impacts]])
    reference = np.diff([0.0, *[e.time for e in tight.walk(x, steps=3).impacts]])
    assert np.abs(periods - reference).max() <= 10 * tol
