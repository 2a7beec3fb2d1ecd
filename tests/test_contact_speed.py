"""The contact flow's shortcuts give what the long way gives, bit for bit (issue 10: the talos drop's speed).

`Flow._rows` (the projection's stacked Jacobian and residual of plain contacts in preallocated rows) equals
`Flow.contact_jacobian` and `Contact.residual`; a frame guard read from the flow's kinematics
(`FrameGuard._value_in` on `Flow.placed`) equals its own pass; the mid-step dynamics call of the
lift-off watch is made for a control that depends on t explicitly and only for it (`Flow.steady_control`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from points import BALL

import bundleimpact as bi
from bundleimpact.hybrid._flow import Flow

FEET = ("left_sole_link", "right_sole_link")


def _ball() -> bi.Robot:
    return bi.Robot("ball", pin.buildModelFromXML(BALL), "fixed")


def _moved(talos: bi.Robot, rng: np.random.Generator) -> np.ndarray:
    return pin.integrate(talos.model, np.array(talos.q0), 0.05 * rng.standard_normal(talos.model.nv))


def test_the_projection_rows_equal_the_contacts_own(talos, rng):
    """Flat, point and planar contacts (each alone and stacked): the same Jacobian and residual, exactly."""
    sets = [[bi.Contact(talos, FEET[0], "flat"), bi.Contact(talos, FEET[1], "flat")],
            [bi.Contact(talos, FEET[0], "flat"), bi.Contact(talos, FEET[1], "point")],
            [bi.Contact(talos, FEET[0], "planar")], [bi.Contact(talos, FEET[1], "point")]]
    for contacts in sets:
        flow = Flow(talos)
        flow.set_contacts(contacts, np.array(talos.q0))  # anchored at q0, evaluated elsewhere
        for _ in range(3):
            q = _moved(talos, rng)
            J, r = flow._rows(q)
            J, r = J.copy(), r.copy()
            reference = Flow(talos)
            reference.set_contacts(contacts, np.array(talos.q0))
            J_ref = reference.contact_jacobian(q)
            r_ref = np.concatenate([c.residual(reference.data, a) for c, a in zip(contacts, reference.anchors,
                                                                                 strict=True)])
            assert np.array_equal(J, J_ref), [c.kind for c in contacts]
            assert np.array_equal(r, r_ref), [c.kind for c in contacts]
            assert np.abs(r).max() > 1e-4  # moved off the anchors: a residual that is not zero by accident


def test_a_frame_guard_reads_the_flows_kinematics_exactly(talos, rng):
    """After a dynamics evaluation at q the flow's data holds q's placements: h equals the guard's own pass."""
    flow = Flow(talos)
    flow.set_contacts([bi.Contact(talos, f, "flat") for f in FEET], np.array(talos.q0))
    guards = [bi.FrameGuard(talos, FEET[0]), bi.FrameGuard(talos, FEET[1], [0.0, 0.6, 0.8], 0.1,
                                                                    point=[0.1, -0.02, 0.03])]
    for _ in range(3):
        q, v = _moved(talos, rng), rng.standard_normal(talos.model.nv)
        flow.acceleration(0.0, q, v)
        data = flow.placed(q)
        assert data is not None and flow.placed(q.copy()) is None  # known at this very array only
        for g in guards:
            assert g._value_in(data) == g.value(q.copy())


def _held_ball(control) -> bi.SimulationResult:  # noqa: ANN001
    ball = _ball()
    return bi.simulate(ball, [0.0, 0.0], [0.0, 0.0], t_final=1.0, contacts=[bi.Contact(ball, "ball", "planar")],
                       control=control, max_step=0.01)


def test_the_mid_step_call_is_made_for_a_control_of_t_only():
    """A ball held on the floor and pushed down (by 1 N, or by 1 + sin^2(pi t) N): RK45's six stages a step
    without an explicit t, one more call mid-step with it (the lift-off watch between the stages)."""
    steady = _held_ball(lambda t, q, v: np.array([0.0, -1.0]))
    timed = _held_ball(lambda t, q, v: np.array([0.0, -1.0 - math.sin(math.pi * t) ** 2]))
    assert steady.status == timed.status == "finished"
    for run, per_step in ((steady, 6), (timed, 7)):
        assert run.aba_calls == 1 + per_step * len(run.steps), (run.aba_calls, len(run.steps))


def test_steady_control_tells_a_control_of_t_and_a_reused_buffer():
    ball = _ball()
    q, v = np.zeros(2), np.zeros(2)
    buffer = np.zeros(2)

    def in_place(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        buffer[1] = -1.0
        return buffer

    calls = []

    def timed(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        calls.append(t)
        return np.array([0.0, -1.0 - t])

    for control, steady in ((lambda t, q, v: np.array([0.0, -1.0]), True), (timed, False), (in_place, False)):
        flow = Flow(ball, control)
        flow.acceleration(1.0, q, v)
        assert flow.steady_control(0.5, 1.0, q, v) is steady
        assert flow.steady_control(0.5, 1.0, q, v) is steady  # a control of t: told once, not called again
    assert calls == [1.0, 0.5]
