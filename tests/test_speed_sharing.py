"""What the hybrid layer shares to save pinocchio passes, checked never to go stale: the frame guards' one
kinematics pass per configuration (bundleimpact.hybrid.guards.Kinematics) and the contact sets' rank check
kept per robot (bundleimpact.hybrid._flow.check_rank)."""

from __future__ import annotations

import threading

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._flow import Flow
from bundleimpact.hybrid.guards import shared


def _alone(robot: bi.Robot, frame: str, normal: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray]:
    """h(q) = n . p(q) and dh(q) = n . J_lin(q) from a fresh pinocchio Data (no sharing)."""
    model = robot.model
    data = model.createData()
    fid = robot.frame_id(frame)
    pin.framesForwardKinematics(model, data, q)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return float(normal @ data.oMf[fid].translation), normal @ J[:3]


def test_frame_guards_sharing_a_pass_read_their_own_frames_at_every_state(talos, rng):
    """Guards of two frames, sampled in turn at states that alternate, repeat and are changed in place, each
    equal a fresh pinocchio evaluation (value and gradient) at every call."""
    n = np.array([0.0, 0.0, 1.0])
    guards = {f: bi.FrameGuard(talos, f, normal=n) for f in ("left_sole_link", "right_sole_link")}
    base = np.array(talos.q0)
    states = [pin.integrate(talos.model, base, 0.2 * rng.standard_normal(talos.model.nv)) for _ in range(3)]
    q = states[0].copy()
    order = [0, 1, 0, 0, 2, 1]
    for k, i in enumerate(order):
        if k == 3:
            q[7:] += 0.05  # the same array, moved in place
            x = q
        else:
            x = states[i]
        for f, g in guards.items():
            h, dh = _alone(talos, f, n, x)
            assert g.value(x) == pytest.approx(h, abs=1e-14)
            assert_close(g.gradient(x), dh, atol=1e-13, what=f"{f} at state {k}")
            assert g.value(x) == pytest.approx(h, abs=1e-14)  # after the Jacobian pass too


def test_the_shared_pass_is_one_per_robot_and_thread(talos):
    kin = shared(talos)
    assert shared(talos) is kin and shared(bi.load("compass_gait")) is not kin
    other: list = []
    worker = threading.Thread(target=lambda: other.append(shared(talos)))
    worker.start()
    worker.join()
    assert other[0] is not kin  # another thread has its own Data


def test_a_redundant_contact_set_is_refused_by_every_flow():
    """The rank check keeps only full-rank sets: a redundant one is refused again by a second flow, and a set
    checked once is accepted by later flows of the same robot."""
    robot = bi.load("compass_gait")
    q = np.array([0.0, 1.0, 0.2, -0.3])
    for _ in range(2):
        with pytest.raises(InvalidInputError, match="redundant"):
            Flow(robot).set_contacts([bi.Contact(robot, "left_foot", "point")], q)
    for _ in range(2):
        flow = Flow(robot)
        flow.set_contacts([bi.Contact(robot, "left_foot", "planar")], q)
        assert flow.contact_frames == ("left_foot",)
