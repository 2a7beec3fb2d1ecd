r"""Controls in the exact Jacobian of a return map: the torque law :math:`\tau(t, q, v)` and its derivatives.

A control enters the flow as :math:`a = \mathrm{FD}(q, v, \tau(t, q, v))`, so the variational equations need
:math:`\partial_q\tau, \partial_v\tau, \partial_t\tau` (pinocchio's tangent space for q); pinocchio gives
:math:`\partial a / \partial\tau` (``Minv`` of ``computeABADerivatives``, ``ddq_dtau`` of the constrained
dynamics). Where they come from:

- `bundleimpact.legged.JointPD`: analytic, :math:`\tau_a = K_p (q_{ref} \ominus q)_a - K_d v_a + g_a(q)`
  unclipped, so :math:`\partial_q\tau_a = K_p\,\partial_q(q_{ref} \ominus q)_a + \partial_q g_a` (``pin.dDifference``,
  ``pin.computeGeneralizedGravityDerivatives``), :math:`\partial_v\tau_a = -K_d`; rows at their torque limit are
  zero; the contact-consistent feed-forward of a floating base on contacts is not differentiated.
- any control with a ``jacobian`` attribute: a callable taking the control's own arguments ((t, q, v) or
  (t, q, v, contacts)) and returning (:math:`\partial_q\tau` (nv, nv), :math:`\partial_v\tau` (nv, nv),
  :math:`\partial_t\tau` (nv,)), the protocol of a user's control;
- anything else: no exact Jacobian (``jacobian="auto"`` takes central differences, naming the reason).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._control import adapt
from bundleimpact.robot import Robot

Derivative = Callable[[float, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def why_not(control: object) -> str | None:
    """Why a control has no exact derivative (None if it has one)."""
    if control is None or _is_joint_pd(control) or callable(getattr(control, "jacobian", None)):
        return None
    return ("the control has no derivative: give it a jacobian(t, q, v) -> (dtau/dq, dtau/dv, dtau/dt) attribute "
            "(bundleimpact._control_jacobian), or use a bundleimpact.legged.JointPD")


def _is_joint_pd(control: object) -> bool:
    from bundleimpact.legged.control import JointPD  # the legged layer imports the hybrid one: import here
    return isinstance(control, JointPD)


def torque_law(robot: Robot, control: object, frames: tuple[str, ...]) -> tuple[Callable, Derivative]:
    """(tau(t, q, v), its derivative (t, q, v) -> (dq, dv, dt)) of ``control`` with the contacts ``frames`` active.

    Raises:
        InvalidInputError: a control without a derivative (see `why_not`); its derivative's call, a bad return.
    """
    assert callable(control)
    tau = adapt(control, lambda: frames)
    nv = robot.model.nv
    if _is_joint_pd(control):
        return tau, lambda t, q, v: _joint_pd(control, q, v, frames)
    jac = getattr(control, "jacobian", None)
    if not callable(jac):
        raise InvalidInputError(str(why_not(control)))
    law = adapt(jac, lambda: frames)

    def derivative(t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = law(t, q, v)
        if not isinstance(out, tuple | list) or len(out) != 3:
            raise InvalidInputError("control.jacobian(t, q, v) must return (dtau/dq, dtau/dv, dtau/dt)")
        return (inputs.array(out[0], (nv, nv), "control.jacobian dtau/dq"),
                inputs.array(out[1], (nv, nv), "control.jacobian dtau/dv"),
                inputs.array(out[2], (nv,), "control.jacobian dtau/dt"))

    return tau, derivative


def _joint_pd(pd: Any, q: np.ndarray, v: np.ndarray,
              frames: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dtau/dq, dtau/dv, dtau/dt) of a `JointPD` at (q, v) (see the module)."""
    model = pd.robot.model
    a, kp, kd = pd.dofs, pd.kp, pd.kd
    nv = model.nv
    err = pin.difference(model, q, pd.q_ref)[a]
    raw = kp * err - kd * v[a]
    dq = kp[:, None] * pin.dDifference(model, q, pd.q_ref, pin.ARG0)[a]
    floating = bool(a[0])  # unactuated root dofs first
    if pd.gravity and not (floating and not frames):
        if floating:
            raise InvalidInputError("a JointPD's contact-consistent gravity feed-forward (a floating base on "
                                    "contacts) is not differentiated")
        raw = raw + pd.feed_forward(q, frames)
        dq = dq + np.asarray(pin.computeGeneralizedGravityDerivatives(model, model.createData(), q))[a]
    free = np.abs(raw) < pd.torque_limit
    dtau_dq, dtau_dv = np.zeros((nv, nv)), np.zeros((nv, nv))
    dtau_dq[a] = np.where(free[:, None], dq, 0.0)
    dtau_dv[np.asarray(a)[free], np.asarray(a)[free]] = -kd[free]
    return dtau_dq, dtau_dv, np.zeros(nv)
