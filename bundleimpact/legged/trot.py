r"""A quadruped trot: periodic foot trajectories, tracked by joint PD on their inverse kinematics or by `BalanceQP`.

The diagonal pairs (front-left with hind-right, front-right with hind-left) swing in turn, the second
half a ``period`` after the first, each foot in stance for the fraction ``duty`` of the period (0.5:
one pair always in the air). In the base frame of the standing pose, with stride :math:`L = u\,\beta T`
(speed u, period T, duty :math:`\beta`), a stance foot slides back from :math:`+L/2` to :math:`-L/2` and
a swing foot comes forward along

.. math::
    x(s) = L\,(s - \tfrac12) - \frac{u T}{2\pi} \sin 2\pi s, \qquad z(s) = H \sin^2(\pi s) - d\,s,
    \qquad s \in [0, 1),

(H the step height, d the depth a swinging foot aims below the ground, so it strikes with a downward
speed :math:`d / ((1 - \beta) T)`; the sine term makes the foot's speed relative to the ground zero
where it lifts and where it lands, so it strikes straight down); stance feet aim at :math:`z = -d`.
One period of the reference is solved once, at construction, by pinocchio's inverse kinematics
(Newton steps on the stacked foot Jacobians with the base held at the standing pose) on ``samples``
phases; at run time the joint reference and its rate are interpolated in phase and tracked by a
`JointPD` with gravity feed-forward. The stride and height ramp up linearly over the first period
after ``start``, from the standing pose.

**Unloading.** A foot in the first half of its swing but still among the active contacts (the
4-argument control protocol tells) is unloaded before it lifts (one that strikes in the second half
has landed early and stays): its leg's torques get the increment
:math:`\Delta\tau` that puts that foot's contact force on the path

.. math::
    f_t(w) = \max(0, 1 - 2w)\, f_t^0, \qquad f_n(w) = (1 - w)\, f_n^0 - w\, \epsilon,
    \qquad w = \min(1, s / s_u),

from the force :math:`f^0` the PD torques would give (s the swing fraction, :math:`s_u` the
``unload`` fraction, :math:`\epsilon` the ``pull`` [N]); the force is affine in the torques,
:math:`f(\tau) = -(J M^{-1} J^T)^{-1} (\gamma + J M^{-1} (\tau - b))`, so the increment is one linear
solve on the leg's joints (pinocchio's ``computeAllTerms`` and ``computeMinverse``). The tangential
force is gone before the normal force reaches zero: the foot lifts off inside its friction cone
instead of being torn off sideways.

**On the balance QP** (``balance=BalanceQP(robot, feet)``) the joint PD is not used: the CoM
reference moves forward at the ramped speed (`progress`), free feet track world references
(`foot_reference`: from foothold to foothold, with no speed along the ground at either end), and a
held foot in the first half of its swing gets the upper bound
:math:`u(w) = (1 - w)^2 W - w^2 \epsilon` on its normal force (W the weight, :math:`w` its progress
through the unloading window), which the QP meets inside the cone down to zero and with
:math:`f = (0, 0, u)` below: it crosses zero slowly (:math:`2\sqrt{\epsilon W}` per window), so the
lift-off is located well apart from the cone margin's own crossing. The hind feet's windows are 1.25
times the front's, so the feet of a pair lift one at a time. A duty below 0.5 lifts a pair before
the other lands (a short flight).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.legged.balance import BalanceQP, Target
from bundleimpact.legged.control import JointPD, actuated_dofs
from bundleimpact.robot import Robot
from bundleimpact.tolerances import IK_TOL

__all__ = ["Trot"]

_IK_ITERATIONS = 50
"""Newton steps allowed per phase sample of the inverse kinematics."""


class Trot:
    """Trot controller: ``Trot(robot, feet)(t, q, v)`` are the joint torques (the 3-argument protocol).

    Args:
        robot: A quadruped with a free-flyer root.
        feet: Its four foot frames in the order front-left, front-right, hind-left, hind-right.
        speed: Forward speed of the stance feet relative to the base [m/s].
        period: Gait period T [s] (each diagonal pair swings for T / 2).
        step_height: Swing height H [m].
        depth: How far below the ground a swing foot aims at touchdown d [m] (> 0: it strikes).
        start: Time the trot starts [s] (standing before it).
        kp, kd: Joint PD gains (numbers or per joint, as `JointPD`'s).
        torque_limit: As `JointPD`'s (None: the URDF's).
        samples: Phase samples of the inverse kinematics over one period.
        q_stand: The standing pose (nq,) the feet are placed from; the robot's reference pose by default.
        unload: Fraction of the swing over which a foot still in contact is unloaded (0, 1].
        pull: The upward pull [N] the unloading ends at (> 0, so the normal force crosses zero).
        duty: Fraction of the period each foot is in stance, in (0, 1): above 0.5 both pairs stand
            together between the swings (a walking trot), below it both are in the air (a flying trot).
        balance: A `BalanceQP` on the same robot and feet: the trot then runs on it (the CoM moves forward at
            ``speed``, swing feet track their targets in the world, held swing feet are unloaded by the QP's
            force bound) instead of on the joint PD of the inverse kinematics.
        retraction: On the balance QP, a swing foot lands moving back along the ground at this fraction of its
            downward speed (>= 0; `foot_reference`): it turns the impulse the strike sends to the diagonal
            foot already down towards the normal.

    Raises:
        InvalidInputError: not four feet, a robot without a free-flyer, a non-positive period or count,
            or a foot trajectory the legs cannot reach (inverse kinematics not converged).
        UnknownNameError: an unknown foot frame.
    """

    def __init__(self, robot: Robot, feet: Sequence[str], *, speed: float = 0.2, period: float = 0.4,
                 step_height: float = 0.04, depth: float = 0.01, start: float = 0.5, kp: Any = 10.0,
                 kd: Any = 0.5, torque_limit: Any = None, samples: int = 64, q_stand: Any = None,
                 unload: float = 0.15, pull: float = 1.0, duty: float = 0.5,
                 balance: BalanceQP | None = None, retraction: float = 0.0) -> None:
        if not isinstance(robot, Robot) or not len(actuated_dofs(robot)) < robot.model.nv:
            raise InvalidInputError(f"Trot needs a legged Robot with a free-flyer root, got {robot!r}")
        if isinstance(feet, str) or not isinstance(feet, Sequence) or len(feet) != 4:
            raise InvalidInputError(f"feet must be the four foot frames (FL, FR, HL, HR), got {feet!r}")
        self.robot, self.feet = robot, tuple(feet)
        self._frames = [robot.frame_id(f) for f in self.feet]
        self.speed = inputs.real(speed, "speed")
        self.period = inputs.positive(period, "period")
        self.step_height = inputs.real(step_height, "step_height", low=0.0)
        self.depth = inputs.real(depth, "depth", low=0.0)
        self.start = inputs.real(start, "start")
        n = inputs.count(samples, "samples", minimum=8)
        self.unload = inputs.real(unload, "unload", low=0.0, high=1.0, low_open=True)
        self.pull = inputs.positive(pull, "pull")
        self.duty = inputs.real(duty, "duty", low=0.0, high=1.0, low_open=True, high_open=True)
        q_stand = robot.q0 if q_stand is None else q_stand
        self.pd = JointPD(robot, q_stand, kp, kd, torque_limit=torque_limit, gravity=True)
        self.q_stand = self.pd.q_ref
        self._sway = self.speed * self.period / (2.0 * np.pi)  # a swing foot's world speed is zero at both ends
        self._phases = np.arange(n + 1) / n
        self._offsets = self._solve(n)  # (n + 1, n_actuated): q_ref(phase) - q_stand on the actuated dofs
        self._rates = np.gradient(self._offsets, self._phases, axis=0) / self.period  # d/dt at full amplitude
        self._q = np.array(self.q_stand)
        self._v = np.zeros(robot.model.nv)
        self._data = robot.model.createData()
        self._legs = self._leg_columns()
        if balance is not None and (not isinstance(balance, BalanceQP) or balance.robot is not robot
                                    or balance.feet != self.feet):
            raise InvalidInputError(f"balance must be a BalanceQP on this robot with the feet {list(self.feet)}, "
                                    f"got {balance!r}")
        self.balance = balance
        self.retraction = inputs.real(retraction, "retraction", low=0.0)
        self._weight = pin.computeTotalMass(robot.model) * float(np.linalg.norm(robot.model.gravity.linear))

    def __repr__(self) -> str:
        return (f"Trot({self.robot.name}, feet={list(self.feet)}, speed={self.speed}, period={self.period}, "
                f"step_height={self.step_height}, start={self.start})")

    def _phase(self, k: int, t_or_phase: float, *, is_phase: bool = False) -> float:
        """Foot k's own phase in [0, 1): its swing is [0, 1 - duty), its stance the rest."""
        phase = t_or_phase if is_phase else (t_or_phase - self.start) / self.period
        return (phase - (0.0 if k in (0, 3) else 0.5)) % 1.0

    def swinging(self, t: float) -> tuple[str, ...]:
        """The feet in swing at time t (none before ``start``)."""
        if t < self.start:
            return ()
        return tuple(f for k, f in enumerate(self.feet) if self._phase(k, t) < 1.0 - self.duty)

    def swing_fraction(self, t: float, foot: str) -> float:
        """How far ``foot``'s swing is at time t, in [0, 1) (0 outside the swing)."""
        p = self._phase(self.feet.index(foot), t)
        return p / (1.0 - self.duty) if t >= self.start and p < 1.0 - self.duty else 0.0

    def targets(self, phase: float) -> np.ndarray:
        """The four foot positions (4, 3) [m] in the standing base frame at ``phase`` in [0, 1), full amplitude."""
        stride, out = self.speed * self.period * self.duty, self._stand_feet.copy()
        for k in range(4):
            p = self._phase(k, phase, is_phase=True)
            if p < 1.0 - self.duty:  # swing: forward, up and down to the depth
                s = p / (1.0 - self.duty)
                out[k, 0] += stride * (s - 0.5) - self._sway * np.sin(2.0 * np.pi * s)
                out[k, 2] += self.step_height * np.sin(np.pi * s) ** 2 - self.depth * s
            else:  # stance: back at the speed, pressed to the depth
                s = (p - (1.0 - self.duty)) / self.duty
                out[k, 0] += stride * (0.5 - s)
                out[k, 2] -= self.depth
        return out

    def _solve(self, n: int) -> np.ndarray:
        """Inverse kinematics of one period: the joint offsets from the standing pose at each phase sample."""
        model, data, dofs = self.robot.model, self.robot.model.createData(), self.pd.dofs
        q = np.array(self.q_stand)
        q[:7] = [0, 0, 0, 0, 0, 0, 1]  # the base at the origin: world axes = standing base axes
        pin.framesForwardKinematics(model, data, q)
        self._stand_feet = np.array([data.oMf[f].translation for f in self._frames])
        out = np.empty((n + 1, len(dofs)))
        for i, phase in enumerate(self._phases):
            goal = self.targets(phase % 1.0)
            for _ in range(_IK_ITERATIONS):
                pin.computeJointJacobians(model, data, q)
                pin.updateFramePlacements(model, data)
                r = np.concatenate([data.oMf[f].translation - g for f, g in zip(self._frames, goal, strict=True)])
                if float(np.abs(r).max()) < IK_TOL:
                    break
                J = np.vstack([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3, dofs]
                               for f in self._frames])
                dq = np.zeros(model.nv)
                dq[dofs] = -np.linalg.lstsq(J, r, rcond=None)[0]
                q = pin.integrate(model, q, dq)
            else:
                raise InvalidInputError(f"the legs of {self.robot.name} cannot reach the trot's foot targets at phase "
                                        f"{phase:.3f} (residual {float(np.abs(r).max()):.2e} m): lower the speed "
                                        "or the step height")
            out[i] = pin.difference(model, self.q_stand, q)[dofs]
        return out

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The joint reference (q_ref (nq,), v_ref (nv,)) at time t: standing before ``start``, then ramped."""
        if t <= self.start:
            return self.q_stand, np.zeros(self.robot.model.nv)
        ramp = min(1.0, (t - self.start) / self.period)
        phase = ((t - self.start) / self.period) % 1.0
        i = min(int(phase * (len(self._phases) - 1)), len(self._phases) - 2)
        w = phase * (len(self._phases) - 1) - i
        offset = (1 - w) * self._offsets[i] + w * self._offsets[i + 1]
        rate = (1 - w) * self._rates[i] + w * self._rates[i + 1]
        dofs = self.pd.dofs
        dq = np.zeros(self.robot.model.nv)
        dq[dofs] = ramp * offset
        v = self._v
        v[dofs] = ramp * rate + (offset / self.period if ramp < 1.0 else 0.0)
        return pin.integrate(self.robot.model, self.q_stand, dq), v

    def _leg_columns(self) -> dict[str, np.ndarray]:
        """The actuated tangent columns that move each foot (its leg's joints)."""
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, self.q_stand)
        out = {}
        for foot, fid in zip(self.feet, self._frames, strict=True):
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            out[foot] = np.array([d for d in self.pd.dofs if np.abs(J[:, d]).max() > 0.0])
        return out

    def _unloaded(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, contacts: Sequence[str],
                  unloading: list[str]) -> np.ndarray:
        """``tau`` with the legs of ``unloading`` (feet in swing, still in contact) unloading their feet."""
        model, data = self.robot.model, self._data
        w = np.array([min(1.0, self.swing_fraction(t, f) / self.unload) for f in unloading])[:, None]
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        gamma = np.concatenate([pin.getFrameClassicalAcceleration(model, data, self.robot.frame_id(f),
                                                                  pin.LOCAL_WORLD_ALIGNED).linear for f in contacts])
        pin.computeAllTerms(model, data, q, v)
        J = np.vstack([pin.getFrameJacobian(model, data, self.robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED)[:3]
                       for f in contacts])
        Minv = pin.computeMinverse(model, data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        JMinv = J @ Minv
        A = JMinv @ J.T
        force = -np.linalg.solve(A, gamma + JMinv @ (tau - data.nle))
        gain = -np.linalg.solve(A, JMinv)  # d force / d tau
        rows = np.concatenate([3 * list(contacts).index(f) + np.arange(3) for f in unloading])
        cols = np.concatenate([self._legs[f] for f in unloading])
        f0 = force[rows].reshape(-1, 3)
        target = f0.copy()
        target[:, :2] *= np.maximum(0.0, 1.0 - 2.0 * w)
        target[:, 2] = (1.0 - w[:, 0]) * f0[:, 2] - w[:, 0] * self.pull
        out = tau.copy()
        out[cols] += np.linalg.solve(gain[np.ix_(rows, cols)], (target - f0).ravel())
        return out

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, contacts: Sequence[str] | None = None) -> np.ndarray:
        """The torques (nv,) at (t, q, v) with the active contact frames (the weight's feed-forward rides on them,
        and feet in swing still in contact are unloaded)."""
        if self.balance is not None:
            return self._balanced(t, q, v, () if contacts is None else contacts)
        q_ref, v_ref = self.reference(t)
        tau = self.pd.torque(q, v, q_ref, v_ref, contacts)
        if not contacts:
            return tau
        unloading = [f for f in self.swinging(t) if f in contacts and self.swing_fraction(t, f) < 0.5]  # not landing
        if not unloading or len(unloading) == len(contacts):
            return tau
        return self._unloaded(t, q, v, tau, contacts, unloading)

    def progress(self, t: float) -> tuple[float, float, float]:
        """The reference's forward travel X [m], speed [m/s] and acceleration [m/s^2] at t (ramped over a period)."""
        u, T, s = self.speed, self.period, t - self.start
        if s <= 0.0:
            return 0.0, 0.0, 0.0
        if s < T:
            return u * s * s / (2.0 * T), u * s / T, u / T
        return u * (s - T / 2.0), u, 0.0

    def foot_reference(self, t: float, k: int) -> Target:
        r"""Foot k's world reference (position, velocity, acceleration) at t, the ground at z = 0.

        In stance the foothold :math:`X(t) + p_k + r L (\tfrac12 - s)` (X, r the ramped `progress` and
        amplitude, :math:`p_k` the standing foot, s the stance fraction), fixed in the world once the ramp is
        done, at :math:`z = -d`. In swing the foot rests at its old foothold :math:`x_0` while it is unloaded
        (until the unloading bound of `_balanced` crosses zero, at
        :math:`s_0 = s_u / (1 + \sqrt{\epsilon / W})`, W the weight, :math:`s_u` the foot's unloading window)
        and then, with :math:`\sigma = (s - s_0) / (1 - s_0)`, moves to the next foothold :math:`x_1` along

        .. math::
            x = x_0 + (x_1 - x_0)\,(\sigma - \tfrac{1}{2\pi}\sin 2\pi\sigma) - \rho\,d\,\sigma^2 (\sigma - 1),
            \qquad z = H \sin^3(\pi\sigma) + d\,\sigma (1 - \sigma),

        so it leaves with no speed along the ground and lands moving back at :math:`\rho` times its downward
        speed (``retraction``; 0: straight down), reaching the ground at :math:`\sigma = 1` with the
        downward speed :math:`d\,\dot\sigma` and a downward acceleration (the cube: no upward
        deceleration at the end, so a foot that has just struck is pressed down, not pulled up; one still
        in the air then aims at :math:`z = -d`).
        """
        X, _, _ = self.progress(t)
        stand = self._stand_feet[k] - np.array([0.0, 0.0, float(self._stand_feet[:, 2].min())])
        zero = np.zeros(3)
        if t <= self.start:
            return stand, zero, zero
        L, T, swing = self.speed * self.period * self.duty, self.period, 1.0 - self.duty

        def foothold(t: float, s: float) -> float:  # world x of the stance foot at t, stance fraction s
            return self.progress(t)[0] + stand[0] + min(1.0, max(0.0, t - self.start) / T) * L * (0.5 - s)

        p = self._phase(k, t)
        if p >= swing:
            return np.array([foothold(t, (p - swing) / self.duty), stand[1], -self.depth]), zero, zero
        s = p / swing
        t0 = t - p * T
        x0, x1 = foothold(t0, 1.0), foothold(t0 + swing * T, 0.0)
        root = np.sqrt(self.pull / self._weight)
        s0 = self._unload_window(self.feet[k]) / (1.0 + root)  # where the unloading bound crosses zero
        sigma = max(0.0, (s - s0) / (1.0 - s0))
        rate = 1.0 / ((1.0 - s0) * swing * T)  # also before s0: a foot released early is sent up at d rate
        H, d, w, D = self.step_height, self.depth, 2.0 * np.pi, x1 - x0
        sn, cs = np.sin(np.pi * sigma), np.cos(np.pi * sigma)
        back = self.retraction * d  # x += -back sigma^2 (sigma - 1): the foot lands moving back at back rate
        pos = np.array([x0 + D * (sigma - np.sin(w * sigma) / w) - back * sigma**2 * (sigma - 1.0), stand[1],
                        stand[2] + H * sn**3 + d * sigma * (1.0 - sigma)])
        vel = rate * np.array([D * (1.0 - np.cos(w * sigma)) - back * (3.0 * sigma - 2.0) * sigma, 0.0,
                               3.0 * np.pi * H * sn * sn * cs + d * (1.0 - 2.0 * sigma)])
        acc = rate**2 * np.array([D * w * np.sin(w * sigma) - back * (6.0 * sigma - 2.0), 0.0,
                                  3.0 * np.pi**2 * H * sn * (2.0 * cs * cs - sn * sn) - 2.0 * d])
        return pos, vel, acc

    def _unload_window(self, foot: str) -> float:
        """The swing fraction over which a held ``foot`` is unloaded: ``unload`` for the front feet, 1.25 times it
        for the hind ones (so the two feet of a diagonal pair reach zero force at distinct instants: one lift-off
        at a time, each decided by the force complementarity)."""
        return self.unload * (1.0 if self.feet.index(foot) < 2 else 1.25)

    def _balanced(self, t: float, q: np.ndarray, v: np.ndarray, contacts: Sequence[str]) -> np.ndarray:
        """The torques of the balance QP: CoM carried forward, free feet on their references, held swing feet
        unloaded (the bound on f_n falls from the weight to -pull over the ``unload`` fraction of the swing)."""
        qp = self.balance
        assert qp is not None
        X, V, A = self.progress(t)
        com = (qp.com_ref + np.array([X, 0.0, 0.0]), np.array([V, 0.0, 0.0]), np.array([A, 0.0, 0.0]))
        swing = {f: self.foot_reference(t, k) for k, f in enumerate(self.feet)
                 if f not in contacts and t > self.start}  # before the trot (the drop) the legs hold their posture
        unload = {}
        for f in self.swinging(t):
            s = self.swing_fraction(t, f)
            if f in contacts and s < 0.5:  # one that strikes in the second half has landed early and stays
                w = min(1.0, s / self._unload_window(f))
                unload[f] = (1.0 - w) ** 2 * self._weight - w * w * self.pull
        return qp.solve(q, v, contacts, com=com, swing=swing, unload=unload)
