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

A user's ``jacobian`` is checked once, when an orbit search is set up (`check_control`): against extrapolated
central differences of the control at the guess (`extrapolated_columns`), to JACOBIAN_CHECK_TOL; a symmetry's
Jacobian the same way (`bundleimpact.orbits`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._checks import extrapolated_difference
from bundleimpact.hybrid._control import adapt
from bundleimpact.robot import Robot
from bundleimpact.tolerances import JACOBIAN_CHECK_TOL

JACOBIAN_CHECK_STEP = 1e-4
"""Central-difference step of the set-up check of a user's Jacobian [tangent units of q, m/s-like units of v, s]."""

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


def extrapolated_columns(f: Callable[[int, float], np.ndarray], n: int,
                         step: float = JACOBIAN_CHECK_STEP) -> np.ndarray:
    """The n columns (f(i, h) - f(i, -h)) / 2h of a map displaced by h along its i-th input direction, Richardson
    extrapolated (`bundleimpact.hybrid._checks.extrapolated_difference`, error O(step^4))."""
    def diff(_: float, h: float) -> np.ndarray:
        return np.column_stack([(f(i, h) - f(i, -h)) / (2 * h) for i in range(n)])

    return extrapolated_difference(diff, 0.0, step)


def check_jacobian(name: str, of: str, given: np.ndarray, fd: np.ndarray, size: float, where: str) -> None:
    """Refuse a user's Jacobian ``given`` that the central differences ``fd`` of its map contradict.

    Raises:
        InvalidInputError: |fd - given| > JACOBIAN_CHECK_TOL (1 + |given| + ``size``) entrywise, ``size`` the map's
            output magnitude; names the worst entry and by how much.
    """
    err = np.abs(fd - given)
    worst = np.unravel_index(int(np.argmax(err)), err.shape)
    if not float(err.max()) <= JACOBIAN_CHECK_TOL * (1.0 + float(np.abs(given).max()) + size):
        raise InvalidInputError(f"{name} is not the derivative of {of} at {where}: entry {tuple(map(int, worst))} "
                                f"is {given[worst]:.9g}, central differences give {fd[worst]:.9g} (off by "
                                f"{float(err.max()):.3g}, tolerance JACOBIAN_CHECK_TOL = {JACOBIAN_CHECK_TOL:g} "
                                "relative)")


def check_control(robot: Robot, control: object, frames: tuple[str, ...], t: float, q: np.ndarray,
                  v: np.ndarray) -> None:
    r"""Check a user control's ``jacobian`` at (t, q, v) against central differences of the control:
    :math:`\partial_q\tau` along ``pin.integrate(q, h e_i)``, :math:`\partial_v\tau`, :math:`\partial_t\tau`
    (`extrapolated_columns`, `check_jacobian`). Nothing to check for no control, a `JointPD` (analytic) or a
    control without a ``jacobian``.

    Raises:
        InvalidInputError: the control or its jacobian fails when called or returns a bad shape, or a block of
            the jacobian disagrees with the differences (named, with by how much).
    """
    if control is None or _is_joint_pd(control) or not callable(getattr(control, "jacobian", None)):
        return
    tau, derivative = torque_law(robot, control, frames)
    model, nv = robot.model, robot.model.nv

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return inputs.vector(tau(t, q, v), nv, "control(t, q, v)")

    dq, dv, dt = derivative(t, q, v)
    size = float(np.abs(torque(t, q, v)).max())
    unit = np.eye(nv)
    where = f"t = {t:.6g} s, q = {np.round(q, 6).tolist()}, v = {np.round(v, 6).tolist()}"
    fd = extrapolated_columns(lambda i, h: torque(t, pin.integrate(model, q, h * unit[i]), v), nv)
    check_jacobian("control.jacobian's dtau/dq", "the control", dq, fd, size, where)
    fd = extrapolated_columns(lambda i, h: torque(t, q, v + h * unit[i]), nv)
    check_jacobian("control.jacobian's dtau/dv", "the control", dv, fd, size, where)
    fd = extrapolated_columns(lambda i, h: torque(t + h, q, v), 1)[:, 0]
    check_jacobian("control.jacobian's dtau/dt", "the control", dt, fd, size, where)
