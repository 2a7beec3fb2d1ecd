r"""Checks of the derivatives a user gives: a motion's velocity and acceleration, a guard's gradient and dh/dt.

A given derivative is compared at construction with Richardson-extrapolated central differences of what it
claims to differentiate (`extrapolated_difference`, error :math:`O(\epsilon^4)`), at a few times
(MOTION_CHECK_TIMES, relative to the motion's time scale) or configurations (`check_configurations`: robot.q0
and seeded ones near it); a disagreement beyond MOTION_CHECK_TOL is refused in one line naming what, where and
by how much (`check_derivative`). Used by `MovingPlane`, `RigidMotion`, `FunctionGuard`, `MovingFunctionGuard`
and the control checks of `bundleimpact._control_jacobian`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from bundleimpact.errors import InvalidInputError
from bundleimpact.robot import Robot
from bundleimpact.tolerances import MOTION_CHECK_TOL

MOTION_CHECK_STEP = 1e-4
"""Central-difference step of the construction check of a given motion, relative to its time scale (1 s if none);
extrapolated (Richardson), the difference's error is ~(step w)^4 / 30 relative for a motion of frequency w."""

MOTION_CHECK_TIMES = (0.0, 0.29, 0.71)
"""Times of the construction check of a given motion, relative to its time scale [s]."""


def extrapolated_difference(diff: Callable[[float, float], np.ndarray], t: float, eps: float) -> np.ndarray:
    """Richardson's extrapolation (4 D(t, eps / 2) - D(t, eps)) / 3 of a central difference D(t, h): error O(eps^4)."""
    return (4.0 * diff(t, eps / 2) - diff(t, eps)) / 3.0


def check_derivative(name: str, of: str, t: float, fd: np.ndarray, given: np.ndarray, size: float, *,
                     subject: str = "the motion's", at: str | None = None) -> None:
    """Refuse a given derivative ``given`` (of a motion, or of a guard: ``subject``) that its central difference
    ``fd`` contradicts; ``at`` names where (default the time t [s]).

    Raises:
        InvalidInputError: |fd - given| > MOTION_CHECK_TOL (1 + |given| + ``size``), ``size`` the differentiated
            quantity's magnitude over the difference's scale (the time scale; 1 in tangent units of q).
    """
    err = float(np.abs(fd - given).max())
    if not err <= MOTION_CHECK_TOL * (1.0 + float(np.abs(given).max()) + size):
        where = f"t = {t:.6g} s" if at is None else at
        raise InvalidInputError(f"{subject} {name} at {where} is not the derivative of its {of}: given "
                                f"{np.round(given, 9).tolist()}, central differences give "
                                f"{np.round(fd, 9).tolist()} (off by {err:.3g}; check=False skips this check)")


GUARD_CHECK_STEP = 1e-4
"""Central-difference step [tangent units of q] of the construction check of a user's guard gradient
(extrapolated: truncation ~ step^4 |h^(5)| / 30, roundoff ~ 1e-16 |h| / step)."""

GUARD_CHECK_SEED, GUARD_CHECK_SPREAD, GUARD_CHECK_SAMPLES = 0, 0.3, 3
"""The check's configurations: robot.q0 and GUARD_CHECK_SAMPLES others q0 (+) (GUARD_CHECK_SPREAD x a standard
normal tangent vector), drawn from numpy's generator seeded GUARD_CHECK_SEED (the same at every construction)."""


def check_configurations(robot: Robot) -> list[np.ndarray]:
    """robot.q0 and GUARD_CHECK_SAMPLES seeded configurations near it, where a user's guard is checked."""
    rng = np.random.default_rng(GUARD_CHECK_SEED)
    model = robot.model
    return [robot.q0.copy()] + [pin.integrate(model, robot.q0, GUARD_CHECK_SPREAD * rng.standard_normal(model.nv))
                                for _ in range(GUARD_CHECK_SAMPLES)]


def check_gradient(name: str, robot: Robot, h: Callable[[np.ndarray], float], given: np.ndarray, q: np.ndarray,
                   when: str = "") -> None:
    r"""Refuse a guard's given gradient dh(q) that extrapolated central differences of h in the tangent space at q,
    :math:`(h(q\oplus\epsilon e_i) - h(q\oplus -\epsilon e_i)) / 2\epsilon` (``pin.integrate``), contradict
    (`check_derivative`, step GUARD_CHECK_STEP); ``when`` is appended to the place named.

    Raises:
        InvalidInputError: the gradient disagrees (by how much, named).
    """
    model, nv = robot.model, robot.model.nv

    def diff(_: float, eps: float) -> np.ndarray:
        out = np.empty(nv)
        for i in range(nv):
            e = np.zeros(nv)
            e[i] = eps
            out[i] = (h(pin.integrate(model, q, e)) - h(pin.integrate(model, q, -e))) / (2 * eps)
        return out

    fd = extrapolated_difference(diff, 0.0, GUARD_CHECK_STEP)
    check_derivative("gradient", "value h", 0.0, fd, given, abs(h(q)), subject=f"guard {name!r}: the",
                     at=f"q = {np.round(q, 6).tolist()}{when}")
