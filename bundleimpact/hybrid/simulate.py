r"""Hybrid simulation: the flow between impacts, events located on the guards, resets applied.

Between events the state follows `bundleimpact.hybrid._flow`. Every accepted step ends
with the sign of every armed guard checked (at the step's ends and mid-step, more
densely where h turns within the step, and at least ``_MOVING_SAMPLES`` times per
``time_scale`` of a moving guard, whose surface is read at each sample's time); a guard that went from h >= 0 to h < 0
(the approach side only) is located by Brent's method on re-integrated steps of
the same integrator, to ``event_tol`` in time, and the earliest event of the step
is applied: the located state is put on the guard's surface (and on the active
contacts), then the impact map is applied with the contacts it keeps held, then
the new contact set is made. After a reset its guard is disarmed until it is
positive again, so it cannot fire twice at one instant.

Foot strikes (a `Reset` that adds contacts with its default impact) are decided by
complementarity (`bundleimpact.hybrid.complementarity`): every strike on its surface at
the instant (to SURFACE_TOL + 4 event_tol |dh v|) and every planted contact form one
impact problem (held: normal impulse >= 0; released: post-impact normal velocity >= 0),
logged as one `ImpactEvent` with the impulse of each contact in world axes and the
kinetic energy lost; the force complementarity then says which contacts stay made. An
active unilateral contact is released (lift-off) where its normal force reaches zero,
with any other contact the force complementarity releases (normal force >= 0 or
separation acceleration >= 0); a released foot's guard re-arms once it separates (h > 0,
dh v > 0), so a foot that comes back is a new strike, and one released rising by less
than the event resolution is located as a new strike too.

No crossing goes unseen: an armed guard that starts a step on its surface but below it
(-SURFACE_TOL <= h0 < 0: a projection's rounding, a released foot's anchor) is crossed where h
goes below h0 (a foot rising by less than |h0| and falling back is struck there; one whose rise h
does not resolve at all is struck at once); a foot released rising and back below within the step
is struck at its return, bracketed by the dense samples either side of it (its rise peaking before
the first sample after the start or after it), or looked for closer to the start where it is below
at that first sample already; a released foot that sinks SINK_TOL below min(0, h) where it was
released, never having risen above its surface, has its guard armed and the step retried (its
return located as a strike); and a guard seen going through its surface within a step with no
event located (below -SURFACE_TOL where the accepted step ends) stops the run with
"failure", never a run that goes on inside it.

Contacts carry a Coulomb coefficient, and a held point or planar contact sticks or slides
(`bundleimpact.hybrid._sliding`): a sticking force reaching the edge of its cone (mu f_n - |f_t| = 0,
located like a lift-off) starts a slide in the sliding-consistent direction (`EventKind.SLIP`); a
sliding contact's slip reaching zero (v_t . s = 0, located on re-integrated steps) sticks where the
sticking force is inside the cone (`EventKind.STICK`, a new anchor there), else slides on in a new
direction; its normal force reaching zero releases it. At every release and after every strike the
force complementarity is decided over the modes (a held sticking contact whose force would leave
the cone slides). A strike whose sticking impulse leaves a cone is Moreau's plastic impact with
Coulomb friction (`complementarity.solve_impulses`). Where the sliding dynamics have no solution
(Painlevé's case) the slip is stopped by an impulse inside the cones if one exists (a "jam", logged
as a stick event with its impulses), else the run stops "slipping". Flat contacts do not slide.

Options (tolerances and caps) come in one `SimulationOptions`; stops are a `Status`:
"finished", "impact_cap", "step_cap", "zeno" (impact times accumulating; the
accumulation time is estimated), "grazing" (an impact with :math:`dh\,v \approx 0`),
"slipping" (a flat contact outside its friction cone, a contact with friction=None that would
have to slide, or Painlevé's case: no mode is consistent), "failure" (non-finite state or a step
size underflow).
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Iterable, Sequence
from types import UnionType
from typing import Literal

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.bundle import Bundle
from bundleimpact.errors import BundleImpactError, ImpactEnergyWarning, InvalidInputError
from bundleimpact.hybrid._events import StepControl, ahead, bracketed_root, crossing_bracket, locate, zeno_time
from bundleimpact.hybrid._flow import Control, Flow, Step, check_rank, drift_tol
from bundleimpact.hybrid._hermite import hermite
from bundleimpact.hybrid._sliding import Sliding, can_slide, normal_of, onset_direction, tangential
from bundleimpact.hybrid.complementarity import ForceSolution, solve_forces, solve_impulses, worst_cone
from bundleimpact.hybrid.contacts import Contact, relative_offset, stacked_at, velocities
from bundleimpact.hybrid.guards import FrameGuard, Guard
from bundleimpact.hybrid.options import SimulationOptions, default_event_tol, resolve
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, ImpactEvent, SimulationResult, Status
from bundleimpact.robot import Robot
from bundleimpact.tolerances import (
    ARM_TOL,
    COMPLEMENTARITY_TOL,
    DENSE_ROOT_TOL,
    ENERGY_GAIN_TOL,
    EXTENSION_STEP,
    EXTENSION_TOL,
    PENETRATION_STEP,
    RANK_TOL,
    RUNAWAY_FORCE_TOL,
    SIMULTANEOUS_TOL,
    SINK_TOL,
    SLIP_SPEED_TOL,
    STEP_UNDERFLOW_TOL,
    SURFACE_TOL,
    TIME_TOL,
)

__all__ = ["EventKind", "ImpactEvent", "Reset", "SimulationOptions", "SimulationResult", "Status", "simulate"]

_MAX_PER_INSTANT = 50
"""Sequential resets allowed at one instant before the run stops."""

_FIRST_STEP = 1e-3
"""The first trial step [s] (the error control adapts it from there)."""

_NO_FORCES = np.zeros(0)
"""The normal forces of an empty contact set."""

_DENSE_SAMPLES = 17
"""Samples of a guard along a step where h turns from falling to rising within it."""

_SLIP = "slip"
"""The event of a sticking contact's force leaving its friction cone (it starts to slide)."""

_STOP = "stop"
"""The event of a sliding contact's slip speed reaching zero (it sticks, or slides on in a new direction)."""

_MAX_MODE_CHANGES = 8
"""Friction mode changes (stick, slide) allowed at one instant before the run stops."""

_MOVING_SAMPLES = 16
"""Samples of a moving guard per ``time_scale`` of its motion (a fast table is not stepped over)."""

_AHEAD_MARGIN = 1.1
"""A step whose successor would cross a guard predicted ahead ends this much past the predicted crossing
(`_Run._ahead`): past it, where a walker's stance dynamics run on unphysically, the error control would reject
the longer step."""

_AHEAD_FLOOR = 0.5
"""... but is never cut below this fraction of the size the error control chose (a guard that turns away before
its predicted crossing costs at most that)."""


def simulate(
    robot: Robot,
    q0: np.ndarray,
    v0: np.ndarray,
    *,
    t_final: float,
    guards: Sequence[Guard | Reset] = (),
    contacts: Sequence[Contact] = (),
    control: Control | None = None,
    bundle: Bundle | None = None,
    t0: float = 0.0,
    options: SimulationOptions | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_step: float | None = None,
    max_steps: int | None = None,
    max_impacts: int | None = None,
    event_tol: float | None = None,
    grazing_tol: float | None = None,
    zeno_window: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimulationResult:
    """Simulate the hybrid system from (q0, v0) at t0 to t_final.

    Args:
        robot: The robot.
        q0: Initial configuration (nq,), on the admissible side of every guard.
        v0: Initial velocity (nv,).
        t_final: End time [s].
        guards: Guards (elastic impacts) or `Reset` objects, a list or one; events point at them by index
            (`ImpactEvent.guard_index`).
        contacts: Contacts active at t0 (anchored where their frames are at q0), a list or one.
        control: Torques tau(t, q, v) (nv,), or None.
        bundle: A bundle of ``robot`` whose momentum map and connection are logged at each event.
        t0: Start time [s].
        options: Tolerances and caps (`SimulationOptions`; its defaults if None).
        rtol, atol, max_step, max_steps, max_impacts, event_tol, grazing_tol, zeno_window:
            Shorthands replacing the field of ``options`` of that name (see `SimulationOptions`).
        progress: Called with the fraction of [t0, t_final] done after each step.

    Returns:
        The `SimulationResult`.

    Raises:
        InvalidInputError: bad arguments or options, a robot whose mass matrix is singular by design (the
            textbook point-mass walkers: `bundleimpact.gait.Walker` solves them), an initial state on the wrong
            side of a guard, or a control returning non-finite torques or the wrong shape (the message gives the time).
        Exception: whatever a function the run calls raises (the control, a guard's or a surface's function, the
            progress callback) passes through as it is, with a note (Python >= 3.11) of the time the run was at.
    """
    robot = inputs.robot(robot)
    opts = resolve(options, SimulationOptions(), rtol=rtol, atol=atol, max_step=max_step, max_steps=max_steps,
                   max_impacts=max_impacts, event_tol=event_tol, grazing_tol=grazing_tol, zeno_window=zeno_window)
    q, v = robot.check_q(q0), robot.check_v(v0)
    if robot.singular_mass:
        raise InvalidInputError(
            f"{robot.name}'s mass matrix is singular by design (a textbook point-mass limit): simulate needs it "
            f"positive definite; walk it with bi.gait.Walker, or load it with a positive inertia (e.g. "
            f"bi.load({robot.name!r}, hub_inertia=1e-4) for the rimless wheel)")
    t0 = inputs.real(t0, "t0")
    t_final = inputs.real(t_final, "t_final")
    if not t_final > t0:
        raise InvalidInputError(f"t_final must be after t0 = {t0}, got {t_final}")
    if control is not None and not callable(control):
        raise InvalidInputError(f"control must be a callable tau(t, q, v), got {type(control).__name__}")
    if progress is not None and not _takes_one(progress):
        raise InvalidInputError("progress must be a callable of one argument (the fraction done), got "
                                + (f"one that cannot take it: {progress!r}" if callable(progress) else
                                   type(progress).__name__))
    if bundle is not None and not (isinstance(bundle, Bundle) and bundle.robot is robot):
        raise InvalidInputError(f"bundle must be a Bundle of this robot ({robot.name}), got {bundle!r}"
                                + (" of another robot" if isinstance(bundle, Bundle) else ""))
    guards = _items(guards, Guard | Reset, "guards", "Guards or Resets")
    contacts = _items(contacts, Contact, "contacts", f"Contacts of this robot ({robot.name})")
    for g in guards:
        if not isinstance(g, Guard | Reset):
            raise InvalidInputError(f"guards must be Guards or Resets, got {type(g).__name__}")
    for c in contacts:
        if not isinstance(c, Contact) or c.robot is not robot:
            raise InvalidInputError(f"contacts must be Contacts of this robot ({robot.name}), got {c!r}")
    resets = [g if isinstance(g, Reset) else Reset(g) for g in guards]
    frames = tuple(c.frame for c in contacts)
    for r in resets:
        if r.guard.robot is not robot:
            raise InvalidInputError(f"guard {r.guard.name!r} belongs to another robot")
        for c in r.add:  # a contact that pins more rows than its frame can move (a point on a 1-DoF slider), by
            check_rank(robot, [c], q, active=False)  # structure: it is made where the strike happens, not at q
        if r.enabled(q, frames) and r.guard.at(t0).value(q) < -ARM_TOL:
            raise InvalidInputError(f"initial state is inside guard {r.guard.name!r}: "
                                    f"h(q0) = {r.guard.at(t0).value(q):.3e}")
    flow = Flow(robot, control, opts.method, opts.backend)
    flow.set_time(t0)  # moving contacts are anchored at t0 (hybrid/moving_contacts.py)
    flow.set_contacts(contacts, q)
    q, v = flow.project(q, v)
    run = _Run(robot, flow, resets, bundle, opts)
    run.progress = None if progress is None else (lambda t: progress((t - t0) / (t_final - t0)))
    try:
        return run.run(t0, q, v, t_final)
    except Exception as exc:  # a user's function raised (or the package did): say where the run was, keep it
        if not isinstance(exc, BundleImpactError) and hasattr(exc, "add_note"):  # PEP 678, Python >= 3.11
            exc.add_note(f"bundleimpact.simulate: raised in the step from t = {run.ts[-1] if run.ts else t0:.9g} s "
                         "(by a function the run calls: the control, a guard's or a surface's function, the "
                         "progress callback, or the package itself)")
        raise


def _takes_one(f: object) -> bool:
    """Whether ``f`` is a callable that accepts one positional argument (a builtin without a signature: yes)."""
    if not callable(f):
        return False
    try:
        inspect.signature(f).bind(0.0)
    except TypeError:
        return False
    except ValueError:  # no signature to read
        return True
    return True


def _items(x: object, kind: type | UnionType, what: str, valid: str) -> list:
    """``x`` as a list: one object of ``kind`` (a list of it), or an iterable of them (checked by the caller).

    Raises:
        InvalidInputError: neither one object of ``kind`` nor an iterable (a string is no list of them).
    """
    if isinstance(x, kind):
        return [x]
    if isinstance(x, str | bytes) or not isinstance(x, Iterable):
        raise InvalidInputError(f"{what} must be a list of {valid}, got {type(x).__name__}")
    return list(x)


_TURN_SPEED = 10.0 * SLIP_SPEED_TOL
"""Slip speed [m/s] above which a located stop (v_t . s = 0, s the held direction) is a slip that turned, not a
stop: ten times the speed below which the slip direction is not resolved (`SLIP_SPEED_TOL`)."""


def _refuse_overflowing(control: Control, t: float, q: np.ndarray, v: np.ndarray) -> None:
    """Refuse ``control``, whose finite torques at (t, q, v) overflow the dynamics within the smallest step.

    Raises:
        InvalidInputError: always (as for non-finite torques: the control, not the model, is at fault).
    """
    tau = np.asarray(control(t, q, v), dtype=float)  # checked finite by Flow.acceleration
    raise InvalidInputError(f"control torques up to {float(np.abs(tau).max()):.3g} at t = {t:.9g} s make the "
                            f"state non-finite in every step down to {STEP_UNDERFLOW_TOL * max(1.0, abs(t)):.1e} s "
                            "(float64 overflow): bound the control")


class _Run:
    """The state of one simulation (kept out of the public API)."""

    def __init__(self, robot: Robot, flow: Flow, resets: list[Reset], bundle: Bundle | None,
                 options: SimulationOptions) -> None:
        self.robot, self.flow, self.resets, self.bundle, self.options = robot, flow, resets, bundle, options
        self.event_tol = options.event_tol if options.event_tol is not None else default_event_tol(options.rtol)
        self.armed = [True] * len(resets)
        self.penetrated = self.last_fired = -1
        self.n_impacts = 0
        self.progress: Callable[[float], None] | None = None
        self.ts: list[float] = []
        self.qs: list[np.ndarray] = []
        self.vs: list[np.ndarray] = []
        self.steps: list[Step] = []
        self.events: list[ImpactEvent] = []
        self.fire_times: dict[int, list[float]] = {}
        self._located: dict[float, Step] = {}  # re-integrated steps of the current step, by size
        self._bases: dict[float, Step] = {}  # ... the base of each that is an `_extension` forward from one
        self._cut: set[float] = set()  # ... and those that are one back from one (`Step.truncated`)
        self.separating = [False] * len(resets)  # a released contact's guard re-arms once h > 0 and dh v > 0
        self._floors: dict[int, float] = {}  # a released contact's guard: min(0, h) where it was released
        self._suspects: list[int] = []  # guards through their surface within the last step with no event located
        self._ahead = math.inf  # from the last step's end, the time [s] to the earliest crossing its samples predict
        self._work = robot.model.createData()
        self._rates: dict[int, tuple] = {}  # guard index -> (t, q, v, their bytes, dh v): `_rate`'s last state
        self._kin = robot.model.createData()  # `_h`'s kinematics, at the configuration ``_kin_at`` (identity)
        self._kin_at: np.ndarray | None = None
        self._jac_at: np.ndarray | None = None  # ... and its joint Jacobians at ``_jac_at`` (`_rate`)
        self._held: dict[tuple[int, tuple[str, ...]], float] = {}  # (guard, contact frames) -> `_held_by`
        self._drift = drift_tol(options.atol)  # the contact drift the steps leave alone
        self._energy_warned = False  # `_gained`: one warning a run

    def _h(self, guard: Guard, t: float, q: np.ndarray) -> float:
        """h of ``guard`` at (t, q), q a configuration of this run's own integration (a step's end, its dense
        output, a re-integrated step's: valid by construction). A fixed frame guard of the robot reads the
        flow's kinematics where the flow's last pass was at this very q (a step's last stage), else one
        ``forwardKinematics`` per configuration shared by every guard sampled there (`FrameGuard._value_in`);
        any other guard is `Guard.value` of ``guard.at(t)``."""
        if type(guard) is not FrameGuard or guard.robot is not self.robot:
            return guard.at(t).value(q)
        return guard._value_in(self._kinematics(q, jacobians=False))

    def _kinematics(self, q: np.ndarray, jacobians: bool) -> pin.Data:
        """A data with the joint placements at q (and the joint Jacobians, with ``jacobians``): the flow's where
        its last pass was at this very q, else ``_kin`` after one pass per configuration (``forwardKinematics``,
        or ``computeJointJacobians``), kept while q is the configuration asked (identity)."""
        data = self.flow.placed(q)  # placed: its kinematics and Jacobians
        if data is not None:
            return data
        if jacobians and self._jac_at is not q:
            pin.computeJointJacobians(self.robot.model, self._kin, q)
            self._kin_at = self._jac_at = q
        elif not jacobians and self._kin_at is not q:
            pin.forwardKinematics(self.robot.model, self._kin, q)
            self._kin_at, self._jac_at = q, None
        return self._kin

    def _watch(self) -> np.ndarray:
        """The event functions of the active contacts at the last dynamics call: normal forces, cone margins."""
        if not self.flow.contacts:
            return _NO_FORCES
        return self.flow.watch(np.array(self.flow.contact_forces)[None])[0]  # complementarity.watched, in one pass

    def _tau(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.flow.control is None:
            return np.zeros(self.robot.model.nv)
        return np.asarray(self.flow.control(t, q, v), dtype=float)

    def _mode_tau(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray | Callable[[tuple[str, ...]], np.ndarray]:
        """The torques a contact mode's complementarity is decided with at (t, q, v): one array where the control
        does not read the contacts, else the function of a mode's held frames that asks it with them
        (`Flow.torques_with`: a foot released or held changes a contact-aware control's torques)."""
        flow = self.flow
        if flow._control_of is None:
            return self._tau(t, q, v)
        kept: dict[tuple[str, ...], np.ndarray] = {}

        def tau(frames: tuple[str, ...]) -> np.ndarray:
            if frames not in kept:
                kept[frames] = flow.torques_with(t, q, v, frames)
            return kept[frames]

        return tau

    def _record(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.ts.append(t)
        self.qs.append(q)
        self.vs.append(v)

    def _result(self, status: Status, message: str, zeno: float = math.nan) -> SimulationResult:
        return SimulationResult(self.robot, np.array(self.ts), np.array(self.qs), np.array(self.vs), self.events,
                                status, message, zeno, self.flow.aba_calls, self.steps)

    def run(self, t: float, q: np.ndarray, v: np.ndarray, t_final: float) -> SimulationResult:
        """Integrate from (t, q, v) to t_final, handling every event on the way."""
        flow, opts = self.flow, self.options
        a = flow.acceleration(t, q, v)
        forces0 = self._watch()
        self._record(t, q, v)
        end = t_final - TIME_TOL * max(1.0, abs(t_final))
        h = min(opts.max_step, _FIRST_STEP, t_final - t)
        next_step = StepControl(flow.pair.exponent, flow.pair.gains)  # walkfast: the pair's step control
        drift = drift_tol(opts.atol)
        free = h  # the last step size the error control chose, before `_ahead` cut it
        for _ in range(opts.max_steps):
            h = min(h, opts.max_step, t_final - t)
            step, err = flow.step(t, q, v, a, h, opts.rtol, opts.atol)
            if not err <= 1.0:  # rejected (or non-finite): retry smaller, or give up
                h = next_step(h, err)
                if h < STEP_UNDERFLOW_TOL * max(1.0, abs(t)):
                    if self._jam(t, q, v) is None:  # sliding dynamics singular (Painlevé): a tangential impact
                        q, v = self.qs[-1], self.vs[-1]
                        a, forces0 = flow.acceleration(t, q, v), self._watch()
                        h = min(opts.max_step, _FIRST_STEP, t_final - t)
                        continue
                    if flow._sliding and math.isfinite(err):  # no jam resolves the sliding contacts' dynamics
                        diverging = self._diverging(t, q, v)
                        if diverging is not None:
                            return diverging
                    if not math.isfinite(err) and flow.control is not None:
                        _refuse_overflowing(flow.control, t, q, v)
                    what = "non-finite state" if not math.isfinite(err) else "step size underflow"
                    return self._result(Status.FAILURE, f"{what} at t = {t:.6g} s")
                continue
            stages = self._stage_watch()
            forces1 = _NO_FORCES if stages is None else stages[-1]  # the step's end: its last stage
            event = self._first_event(step, forces0, forces1, stages)
            if isinstance(event, str):  # "penetration"
                k = self.penetrated
                if self._is_strike(self.resets[k]) and self.separating[k] and \
                        abs(self.resets[k].guard.at(t).value(q)) <= SURFACE_TOL:
                    self.armed[k], self.separating[k] = True, False  # a released foot pushed back: a new strike
                    continue
                if h > PENETRATION_STEP:
                    h *= 0.25
                    continue
                name = self.resets[self.penetrated].guard.name
                return self._result(Status.GRAZING, f"after its impact the state stays on {name!r} and is pushed into "
                                    f"it at t = {t:.9g} s (a resting contact: model it with a Contact)")
            if event is not None:
                tau, kind, index = event
                step = self._located.get(tau) or flow.step(t, q, v, a, tau, opts.rtol, opts.atol)[0]
                h = max(h, free)  # after the event, the step size the error control chose (not the cut one)
            if self._suspects:
                missed = self._missed(step, event)
                if missed is not None:
                    return missed
            if event is not None and tau in self._bases:  # an extension: its base step first
                self.steps.append(self._bases[tau])
            self.steps.append(step)
            t, q, v = step.t1, step.q1, step.v1
            if self.progress is not None:
                self.progress(t)
            if event is None:
                flow.set_time(t)  # moving contacts: projected at the step's end (hybrid/moving_contacts.py)
                qp, vp = flow.project(q, v, tol=drift)  # the drift its tolerance allows is left alone
                if qp is q and vp is v:  # projection changed nothing: the last stage is a(t, q, v)
                    a, forces0 = step.a1, forces1
                else:
                    q, v = qp, vp
                    a = flow.acceleration(t, q, v)
                    forces0 = self._watch()
                self._record(t, q, v)
                self._rearm(t, q, v)
                if self._steer(q, v):  # a sliding contact's held direction turned: its forces with it
                    a = flow.acceleration(t, q, v)
                    forces0 = self._watch()
                if t >= end:
                    return self._result(Status.FINISHED, f"reached t_final = {t_final:g} s")
                h = free = next_step(h, err)
                if self._ahead < h:  # a crossing predicted within the next step: end that step just past it
                    h = max(_AHEAD_FLOOR * h, min(h, _AHEAD_MARGIN * self._ahead))
                continue
            if kind == _SLIP or kind == _STOP:
                self._record(t, q, v)
                stop = (self._slide if kind == _SLIP else self._stop)(index, t, q, v)
                if stop is not None:
                    return stop
                q, v = self.qs[-1], self.vs[-1]
                self._steer(q, v)
                self._rearm_resting(t, q, v)
            elif kind is EventKind.LIFT_OFF:
                self._record(t, q, v)
                stop = self._lift_off(index, t, q, v)
                if stop is not None:
                    return stop
                q, v = self.qs[-1], self.vs[-1]  # a jam (a tangential impact) may have changed v
            else:
                stop = self._impact(index, t, q, v)
                if stop is not None:
                    return stop
                q, v = self.qs[-1], self.vs[-1]
                index = self.last_fired
                zeno = zeno_time(self.fire_times[index], opts.zeno_window)
                if zeno is not None:
                    return self._mode_cycle(index, t) or self._result(
                        Status.ZENO, f"impacts on {self.resets[index].guard.name!r} accumulate at t = {zeno:.9g} s "
                        "(Zeno)", zeno)
                if self.resets[index].terminal:
                    return self._result(Status.FINISHED, f"terminal guard {self.resets[index].guard.name!r} reached")
            a = flow.acceleration(t, q, v)
            forces0 = self._watch()
            if t >= end:
                return self._result(Status.FINISHED, f"reached t_final = {t_final:g} s")
        return self._result(Status.STEP_CAP, f"step cap of {opts.max_steps} reached at t = {t:.6g} s")

    def _mode_cycle(self, i: int, t: float) -> SimulationResult | None:
        """Stop (SLIPPING) where guard i's strikes repeat at one instant (within SIMULTANEOUS_TOL max(1, t) of t)
        with its contact's friction or release events between them: the strike, slip and lift-off of a foot
        going round with no time passing is no contact mode being consistent (Painlevé's case), not Zeno; None
        where the strikes accumulate without such events (`zeno_time` then names the accumulation)."""
        times = self.fire_times[i]
        near = SIMULTANEOUS_TOL * max(1.0, abs(t))
        k = len(times) - 1
        while k > 0 and t - times[k - 1] <= near:
            k -= 1
        if k == len(times) - 1:
            return None
        frames = {c.frame for c in self.resets[i].add}
        kinds = [e.kind for e in self.events if e.time >= times[k] - near and e.kind is not EventKind.IMPACT
                 and frames & set(e.contact_frames or e.released)]
        if not kinds:
            return None
        cycle = ", ".join(dict.fromkeys(str(x) for x in kinds))
        return self._result(Status.SLIPPING, f"the strike of {sorted(frames)} on {self.resets[i].guard.name!r}, then "
                            f"{cycle}, repeat {len(times) - k} times at t = {t:.9g} s with no time passing: no "
                            "contact mode of it is consistent there (Painlevé's case), not Zeno")

    def _rearm(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Re-arm the guards that fired and are positive again (a released contact's: and separating)."""
        data = self.flow.placed(q)  # the flow's kinematics at q, where it has them (no pass of the guards' own)
        for i, r in enumerate(self.resets):
            if self.armed[i]:
                continue
            guard = r.guard.at(t)
            h = guard._value_in(data) if data is not None and type(guard) is FrameGuard and guard.robot is self.robot \
                else guard.value(q)
            if h > 0.0 and (not self.separating[i] or guard.rate(q, v) > 0.0):
                self.armed[i] = True
                self.separating[i] = False

    def _first_event(
        self, step: Step, forces0: np.ndarray, forces1: np.ndarray, stage_forces: np.ndarray | None = None
    ) -> tuple[float, EventKind | str, int] | None | str:
        """(step size to the earliest event, kind, index) within the step, None, or "penetration".

        Each guard enabled at the step's start, or at its end with h < 0 there (then only
        a crossing where it is enabled counts), is sampled at the step's ends and mid-step on the dense output;
        where all samples are positive but h turns from falling to rising within the step
        (dh v < 0 at the start, > 0 at the end), it is sampled densely, so a guard entered
        and left within one step is found. A disarmed guard (just fired) counts only once it
        is positive; a jump of h larger than the guard's ``max_jump`` (a continuous joint's
        angle wrapping at the antipode) is not a crossing. An armed guard starting at -SURFACE_TOL <= h0 < 0
        is sampled as h - h0; a guard through its surface (h0 >= -SURFACE_TOL > h1) with no event
        located goes to ``_suspects`` (`_missed` checks it where the accepted step ends).
        """
        flow, best = self.flow, None
        self._located, self._bases, self._cut = {}, {}, set()
        self._suspects = []
        self._ahead = math.inf
        h = step.t1 - step.t0
        fractions = [0.0, 0.5, 1.0]
        mid: list[np.ndarray] = []  # the dense output mid-step (q, v), formed where a sample needs it
        states = [step.q0, step.q0, step.q1]
        frames = flow.contact_frames
        for i, r in enumerate(self.resets):
            guard = r.guard
            if not r.live(frames):  # made already, or not in this contact mode (`Reset.modes`)
                continue
            late = False  # enabled within the step: the crossing counts only where ``when`` holds
            if r.when is not None and not r.when(step.q0, frames):
                if not (self.armed[i] and r.when(step.q1, frames) and guard.at(step.t1).value(step.q1) < 0.0):
                    # ``when`` first: a wheel's far spokes are refused without a kinematics pass of their guards
                    continue
                late = True
            fr = fractions
            if guard.moving and h > guard.time_scale / _MOVING_SAMPLES:  # a fast surface: sampled densely
                fr = list(np.linspace(0.0, 1.0, 2 + math.ceil(_MOVING_SAMPLES * h / guard.time_scale)))
                values = [guard.at(step.t0 + f * h).value(step.state(step.t0 + f * h, flow.model)[0]) for f in fr]
            else:
                if not mid:  # formed once a guard past its ``when`` gate needs it
                    mid.extend(step.state(step.t0 + 0.5 * h, flow.model))
                    states[1] = mid[0]
                values = [guard.at(step.t0).value(step.q0), self._h(guard, step.t0 + 0.5 * h, mid[0]),
                          self._h(guard, step.t1, step.q1)]  # q0's value kept from the step before (`value`)
            start, end = values[0], values[-1]  # h at the step's ends
            if self.armed[i] and abs(start) <= SURFACE_TOL and \
                    max(abs(x - start) for x in values) <= self._held_by(i, guard, frames, step):
                continue  # on its surface and held there by the contacts, moved by their drift alone: no crossing
            if self.separating[i]:  # a released foot's floor: min(0, h) where it was released (where the first
                self._floors.setdefault(i, min(0.0, start))  # step after its release starts)
            # an armed guard that starts on its surface but below it (a projection's rounding, a released foot's
            # anchor) is crossed where h goes below that start: its samples are measured from there
            level = start if self.armed[i] and -SURFACE_TOL <= start < 0.0 else 0.0
            if level:
                values = [x - level for x in values]

            def dense(fr: list[float], values: list[float], guard: Guard = guard, level: float = level) -> list[float]:
                return [values[0]] + [self._h(guard, step.t0 + f * h, step.state(step.t0 + f * h, flow.model)[0])
                                      - level for f in fr[1:-1]] + [values[-1]]

            if self.armed[i] and min(values) > 0.0 and self._rate(i, guard, step.t0, step.q0, step.v0) < 0.0 \
                    < self._rate(i, guard, step.t1, step.q1, step.v1):
                fr = list(np.linspace(0.0, 1.0, max(_DENSE_SAMPLES, len(fr))))
                values = dense(fr, values)
            leaving = self.armed[i] and abs(values[0]) <= ARM_TOL and min(values[1:]) < 0.0 \
                and guard.at(step.t0).rate(step.q0, step.v0) > 0.0
            at_once = False
            if leaving:  # a foot released rising, on its surface, back within the step: a new strike
                fr = list(np.linspace(0.0, 1.0, max(_DENSE_SAMPLES, len(fr))))
                values = dense(fr, values)
                bracket, seen = None, True  # armed: seen on its admissible side at the start
                if values[1] < 0.0:  # up and back before the first sample: look closer
                    found = self._brief_rise(guard, step, fr[1], level)
                    if found is not None:
                        fr, values, bracket = [0.0, found[0], 2.0 * found[0]], [values[0], found[1], found[2]], (1, 2)
                    else:  # a rise below what h resolves, and back below its start: a strike where it is
                        at_once = True
                else:  # up at the first sample: the first sample below after it (the next one, for a rise that
                    # peaks before it) brackets the return; counted from there as armed, it is seen up already
                    bracket, seen = crossing_bracket(values[1:], True, guard.max_jump)
                    bracket = None if bracket is None else (bracket[0] + 1, bracket[1] + 1)
            else:
                bracket, seen = crossing_bracket(values, self.armed[i], guard.max_jump)
            tau: float | None = None
            if at_once:
                tau = 0.0
            elif bracket is None:
                if not self.armed[i] and not seen and (end < -ARM_TOL or (
                        self.separating[i] and end < self._floors[i] - SINK_TOL)):
                    self.penetrated = i  # inside, or a released foot back below where it was released
                    return "penetration"
            else:

                def g(tau: float, guard: Guard = guard, level: float = level) -> float:
                    return self._h(guard, step.t0 + tau, self._reintegrated(step, tau).q1) - level

                def slope(tau: float, guard: Guard = guard) -> float:
                    s = self._reintegrated(step, tau)
                    return self._dh_v(guard, step.t0 + tau, s.q1, s.v1)  # a moving surface's: relative to it

                def near(tau: float, x: float, guard: Guard = guard, level: float = level) -> float:
                    s = self._reintegrated(step, tau)  # its dense output at x, just before its end
                    if step.t0 + x < s.t0:  # an extension shorter than x: its base's
                        s = self._bases[tau]
                    return self._h(guard, step.t0 + x, s.state(step.t0 + x, flow.model)[0]) - level

                lo, hi = fr[bracket[0]] * h, fr[bracket[1]] * h
                guess = self._dense_root(guard, step, lo, hi, values[bracket[0]], values[bracket[1]], level)
                # Newton from the dense root: its second iterate, aimed just past the crossing, is an `_extension`
                # of its first (forward or back), not a re-integration
                tau = locate(g, lo, hi, values[bracket[0]] if leaving else values[0], h, self.event_tol,
                             guard.max_jump, slope=slope, near=near, guess=guess)
            if tau is not None and late:
                tau = tau if r.enabled(self._reintegrated(step, tau).q1, frames) else None
            if tau is None:
                if not late and start >= -SURFACE_TOL > end and max(np.abs(np.diff(values))) <= guard.max_jump:
                    self._suspects.append(i)  # through its surface with no event: checked where the step ends
                elif self.armed[i] and len(values) == 3 and values[2] > 0.0:  # (measured from ``level``)
                    self._ahead = min(self._ahead, ahead(values[0], values[1], values[2], h))
                continue
            if tau is not None and (best is None or tau < best[0]):
                best = (tau, EventKind.IMPACT, i)
        if flow.contacts and len(forces1) and len(forces0) and not math.isnan(np.fmax.reduce(forces1)) \
                and not math.isnan(np.fmax.reduce(forces0)):  # some function not nan (fmax skips nan)
            nodes = flow.stage_nodes
            if stage_forces is None or (flow.control is not None
                                        and not flow.steady_control(step.t0 + 0.5 * h, step.t1, step.q1, step.v1)):
                if not mid:  # torques of t may pull between the stages
                    mid.extend(step.state(step.t0 + 0.5 * h, flow.model))
                flow.acceleration(step.t0 + 0.5 * h, mid[0], mid[1])
                watched = self._watch()
                stage_forces = np.vstack([forces0, watched, forces1] if stage_forces is None
                                         else [stage_forces, watched])
                nodes = np.array([0.0, 0.5, 1.0]) if len(stage_forces) == 3 else np.append(nodes, 0.5)
            best = self._first_lift_off(step, forces0, stage_forces, nodes, best)
        if flow._sliding:  # a Sliding contact is active
            best = self._first_stop(step, best)
        return best

    def _held_by(self, i: int, guard: Guard, frames: tuple[str, ...], step: Step) -> float:
        """How far the active contacts' drift can move guard i where they hold it, else -1: held where its gradient
        is a combination of the rows of their stacked Jacobian, dh = J^T w (to RANK_TOL |dh|: a ball held on the
        floor its guard z >= 0 watches), so that along the stance h moves by w . r, r the contact residual the steps
        leave below `drift_tol`: that drift times max(1, |w|). Decided once per guard and contact set, at the step's
        start; a moving guard, or a run without contacts, is never held."""
        key = (i, frames)
        band = self._held.get(key)
        if band is None:
            band = -1.0
            if frames and not guard.moving:
                dh = guard.gradient(step.q0)
                J = self.flow.contact_jacobian(step.q0)
                w = np.linalg.lstsq(J.T, dh, rcond=None)[0]
                if float(np.linalg.norm(dh - J.T @ w)) <= RANK_TOL * max(1e-300, float(np.linalg.norm(dh))):
                    band = self._drift * max(1.0, float(np.linalg.norm(w)))
            self._held[key] = band
        return band

    def _missed(self, step: Step, event: tuple[float, EventKind | str, int] | None) -> SimulationResult | None:
        """Stop (FAILURE) where a guard that `_first_event` saw go through its surface with no event located
        (`_suspects`) is inside beyond SURFACE_TOL where the accepted ``step`` ends, enabled there and not the
        guard of its event: a missed event is an error, never a run that goes on (and "finishes") inside."""
        frames = tuple(c.frame for c in self.flow.contacts)
        for i in self._suspects:
            r = self.resets[i]
            if event is not None and event[1] is EventKind.IMPACT and event[2] == i:
                continue
            value = r.guard.at(step.t1).value(step.q1)
            if value < -SURFACE_TOL and r.enabled(step.q1, frames):
                return self._result(Status.FAILURE, f"guard {r.guard.name!r} went through its surface within the "
                                    f"step [{step.t0:.9g}, {step.t1:.9g}] s with no event located (h = {value:.3e} "
                                    "at its end): a missed event; the run stops rather than go on inside it")
        return None

    def _rate(self, i: int, guard: Guard, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """dh v of guard i at (t, q, v) (`Guard.rate` of ``guard.at(t)``), kept for the last state it was asked at:
        the end of one accepted step is the start of the next (the same arrays, unchanged: bytes compared)."""
        kept = self._rates.get(i)
        if kept is not None and kept[0] == t and kept[1] is q and kept[2] is v and kept[3] == q.tobytes() \
                and kept[4] == v.tobytes():
            return kept[5]
        rate = self._dh_v(guard, t, q, v)
        self._rates[i] = (t, q, v, q.tobytes(), v.tobytes(), rate)
        return rate

    def _dh_v(self, guard: Guard, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """dh v of ``guard`` at (t, q, v) of this run's own integration, as `_h` reads h: a fixed frame guard of
        the robot from the flow's Jacobians where its last pass was at this very q, else from one
        ``computeJointJacobians`` per configuration; any other guard is `Guard.rate` of ``guard.at(t)``."""
        if type(guard) is not FrameGuard or guard.robot is not self.robot:
            return guard.at(t).rate(q, v)
        return float(guard._gradient_in(self._kinematics(q, jacobians=True)).dot(v))

    def _brief_rise(self, guard: Guard, step: Step, first: float,
                    level: float = 0.0) -> tuple[float, float, float] | None:
        """A foot released rising that is below its surface (h < ``level``) again at fraction ``first`` of the step:
        the fraction f (halving from ``first``) where it is still up on the dense output, with h - level there and
        at 2 f; None where no such f is seen (a rise below what h resolves)."""
        h, model = step.t1 - step.t0, self.flow.model
        f = first
        below = guard.at(step.t0 + f * h).value(step.state(step.t0 + f * h, model)[0]) - level
        for _ in range(40):
            f *= 0.5
            value = guard.at(step.t0 + f * h).value(step.state(step.t0 + f * h, model)[0]) - level
            if value > 0.0:
                return f, value, below
            below = value
        return None

    def _slips(self, q: np.ndarray, v: np.ndarray) -> list[float]:
        """`Sliding.slip` of each active contact at (q, v) (nan for a sticking one)."""
        model, data = self.robot.model, self._work
        pin.computeJointJacobians(model, data, q)
        return [c.slip(c.full_jacobian(data).dot(v)) if isinstance(c, Sliding) else math.nan
                for c in self.flow.contacts]

    def _steer(self, q: np.ndarray, v: np.ndarray) -> bool:
        """Hold each sliding contact's slip direction at (q, v): v_t / |v_t| where |v_t| > SLIP_SPEED_TOL (the
        direction the stop event of the next step is measured along). Whether the dynamics at (q, v) changed with
        it: a slip turned against its held direction, whose force `Sliding.direction` kept along the old one."""
        if not self.flow._sliding:  # no Sliding contact active
            return False
        contacts = [c for c in self.flow.contacts if isinstance(c, Sliding)]
        if not contacts:
            return False
        pin.computeJointJacobians(self.robot.model, self._work, q)
        changed = False
        for c in contacts:
            ut = tangential(c.base, c.full_jacobian(self._work).dot(v))
            speed = float(np.linalg.norm(ut))
            if speed > SLIP_SPEED_TOL:
                changed = changed or float(ut @ c.reference) <= 0.0  # its force was along the old one here
                c.reference, c.underway = ut / speed, True
        return changed

    def _first_stop(self, step: Step, best: tuple[float, EventKind | str, int] | None):
        """``best``, or an earlier stop of a sliding contact: its slip v_t . s (s its direction at the step's
        start) reaching zero, sampled at the step's start, quarter points and end on the dense output and
        located on re-integrated steps. A contact that has not moved at all within the step (the slip never
        above zero: its onset was on the cone's edge) stops at once."""
        flow = self.flow
        h = step.t1 - step.t0
        fractions = (0.0, 0.25, 0.5, 0.75, 1.0)
        samples = np.array([self._slips(*step.state(step.t0 + f * h, flow.model)) for f in fractions])
        for j, c in enumerate(flow.contacts):
            if not isinstance(c, Sliding):
                continue
            g = samples[:, j]
            if g.min() > 0.0:
                continue
            if g.max() <= 0.0:
                tau: float | None = 0.0
            else:
                first = int(np.argmax(g > 0.0))
                below = [i for i in range(first + 1, len(g)) if g[i] <= 0.0]
                if not below:
                    continue
                k = below[0]

                def slip(tau: float, j: int = j) -> float:
                    s = self._reintegrated(step, tau)
                    return self._slips(s.q1, s.v1)[j]

                tau = locate(slip, fractions[k - 1] * h, fractions[k] * h, float(max(g[0], 0.0)), h, self.event_tol)
            if tau is not None and (best is None or tau < best[0]):
                best = (tau, _STOP, j)
        return best

    def _stage_watch(self) -> np.ndarray | None:
        """The event functions (`_watch`) at the stages of the last step (S + 1, 2 n; row 0 unset), or None
        without contacts: `complementarity.watched` of each stage's forces, for all stages at once."""
        return self.flow.stage_watch() if self.flow.contacts else None

    def _reintegrated(self, step: Step, tau: float) -> Step:
        """The state at ``step``'s start plus tau, as a step ending there (kept: location, the `when` check and
        the event step itself reuse it): the step of size tau from ``step``'s start, or, within EXTENSION_STEP of
        the step from the end of the nearest one already re-integrated, `_extension` from there (forward: its
        base precedes it in ``_bases``; back: ``_cut``, the base cut short)."""
        s = self._located.get(tau)
        if s is None:
            opts = self.options
            base = min((x for x in self._located if x not in self._bases and x not in self._cut),
                       key=lambda x: abs(x - tau), default=None)  # the nearest re-integrated step
            if base is not None and abs(tau - base) <= EXTENSION_STEP * (step.t1 - step.t0):
                s = self._extension(self._located[base], step.t0 + tau)
                if s is not None and base < tau:
                    self._bases[tau] = self._located[base]
                elif s is not None:
                    self._cut.add(tau)
            if s is None:
                s = self.flow.step(step.t0, step.q0, step.v0, step.a0, tau, opts.rtol, opts.atol)[0]
            self._located[tau] = s
        return s

    def _extension(self, base: Step, t1: float) -> Step | None:
        r"""Heun's step from ``base``'s end to t1 (a short way past it, or back from it), or None where it is not
        accurate enough.

        With :math:`d = t_1 - t_b` and the base's end state and acceleration :math:`(q_b, v_b, a_b)`:
        :math:`q_1 = q_b \oplus (d\,v_b + \frac{d^2}{2} a_b)`, the predictor :math:`v_p = v_b + d\,a_b`,
        :math:`a_p = a(t_1, q_1, v_p)` (one dynamics call), :math:`v_1 = v_b + \frac d2 (a_b + a_p)`; the
        error :math:`O(|d|^3)` is bounded by :math:`|v_1 - v_p| \approx \frac{d^2}{2}|\dot a|`, accepted where at
        most EXTENSION_TOL (atol + rtol max|v_1|). Forward (d > 0), a step from the base's end whose dense output
        is `bundleimpact.hybrid._hermite.hermite` of its ends; back (d < 0), the base cut at t1
        (`bundleimpact.hybrid._flow.Step.truncated`: its start, its interpolant). A located event a step's
        re-integration missed by ``d``, on either side, costs one call instead of a step.
        """
        flow, opts, model = self.flow, self.options, self.flow.model
        d = t1 - base.t1
        q0, v0, a0 = base.q1, base.v1, base.a1
        delta = d * v0 + (0.5 * d * d) * a0
        q1 = q0 + delta if flow._flat else pin.integrate(model, q0, delta)
        v_p = v0 + d * a0
        a_p = flow.acceleration(t1, q1, v_p)
        v1 = v0 + (0.5 * d) * (a0 + a_p)
        if not float(np.abs(v1 - v_p).max()) <= EXTENSION_TOL * (opts.atol + opts.rtol * float(np.abs(v1).max())):
            return None
        if d < 0.0:
            return base.truncated(t1, q1, v1, a_p)
        rate1 = v1 if flow._flat else pin.dDifference(model, q0, q1, pin.ARG1).dot(v1)
        dense = np.empty((7, 2 * len(v0)))
        hermite(d, v0, a0, delta, rate1, v1, a_p, dense)
        return Step(base.t1, t1, q0, v0, a0, q1, v1, a_p, dense, 8)

    def _dense_root(self, guard: Guard, step: Step, lo: float, hi: float, g_lo: float, g_hi: float,
                    level: float = 0.0) -> float | None:
        """The crossing of h = ``level`` by ``guard`` on the step's dense output within [lo, hi] (no dynamics call),
        or None (g_lo, g_hi: h - level at lo and hi)."""
        if not (g_lo >= 0.0 > g_hi) or abs(g_lo - g_hi) > guard.max_jump:
            return None
        model, t0 = self.flow.model, step.t0
        return bracketed_root(lambda tau: self._h(guard, t0 + tau, step.state(t0 + tau, model)[0]) - level, lo, hi,
                              g_lo, g_hi, DENSE_ROOT_TOL * (step.t1 - t0))

    def _first_lift_off(self, step: Step, forces0: np.ndarray, stage_forces: np.ndarray, nodes: np.ndarray,
                        best: tuple[float, EventKind | str, int] | None):
        """``best``, or an earlier contact event: a normal force (lift-off) or a cone margin (slip) reaching zero.

        The event functions (`complementarity.watched`: the normal forces, then the friction-cone
        margins mu f_n - |f_t|) are sampled at the step's start and at its stages (``nodes``,
        fractions of the step, whose dynamics were evaluated anyway: the 5 interior nodes of
        Dormand-Prince 5(4), 11 of DOP853), and mid-step on the dense output when a control acts
        whose torques depend on t explicitly (they may pull between the stages: `Flow.steady_control`,
        the torques at the step's end state at mid-step and at its end differ), so that one dipping
        below zero and back within one step is still found; the first sample at or below zero brackets the
        event, located on re-integrated steps. Index j < n is a lift-off of contact j, j >= n a slip
        of contact j - n.
        """
        flow, opts = self.flow, self.options
        h = step.t1 - step.t0
        n = len(flow.contacts)
        if float(np.minimum.reduce(forces0)) > 0.0 and float(np.minimum.reduce(stage_forces[1:], axis=None)) > 0.0:
            # no sample at or below zero (nor nan: the minimum propagates it)
            return best
        order = np.argsort(nodes[1:], kind="stable") + 1
        for j, f0 in enumerate(forces0):
            samples = stage_forces[order, j]
            if math.isnan(f0) or (f0 > 0.0 and samples.min() > 0.0):
                continue
            kind = EventKind.LIFT_OFF if j < n else _SLIP
            if f0 <= 0.0:  # pulling (or outside the cone) already where the step starts: at once
                best = (0.0, kind, j) if best is None or best[0] > 0.0 else best
                continue

            def g(tau: float, j: int = j) -> float:
                s = flow.step(step.t0, step.q0, step.v0, step.a0, tau, opts.rtol, opts.atol)[0]
                flow.acceleration(s.t1, s.q1, s.v1)
                return float(self._watch()[j])

            k = int(np.argmax(samples <= 0.0))
            lo = 0.0 if k == 0 else float(nodes[order[k - 1]]) * h
            tau = locate(g, lo, float(nodes[order[k]]) * h, f0, h, self.event_tol)
            if tau is not None and (best is None or tau < best[0]):
                best = (tau, kind, j)
        return best

    def _forces_of(self, t: float, q: np.ndarray, v: np.ndarray) -> list[np.ndarray]:
        """Each active contact's force rows at (t, q, v) (a sliding contact's one row: f_n)."""
        contacts = self.flow.contacts
        self.flow.acceleration(t, q, v)
        rows, out, i = np.array(self.flow.contact_forces), [], 0
        for c in contacts:
            out.append(rows[i : i + c.dim])
            i += c.dim
        return out

    def _diverging(self, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Stop (`Status.SLIPPING`) where the steps underflow at (t, q, v) with contacts sliding, no tangential
        impact (`_jam`) applies and their normal forces run away (above RUNAWAY_FORCE_TOL times the robot's weight:
        Painlevé's case, no contact mode is consistent); None where they do not (a plain step size underflow)."""
        self.flow.acceleration(t, q, v)
        forces = self.flow.last_normal_forces()
        weight = pin.computeTotalMass(self.robot.model) * float(np.linalg.norm(self.robot.model.gravity.linear))
        if not float(np.nanmax(np.abs(forces), initial=0.0)) > RUNAWAY_FORCE_TOL * max(weight, 1.0):
            return None
        sliding = [c.frame for c in self.flow.contacts if isinstance(c, Sliding)]
        return self._result(Status.SLIPPING, f"the steps underflow at t = {t:.9g} s with {sliding} sliding and normal "
                            f"forces {np.array2string(forces, precision=4)} N running away; no tangential impact "
                            "stops the slip consistently: no contact mode is consistent (Painlevé's case)")

    def _jam(self, t: float, q: np.ndarray, v: np.ndarray) -> Literal[False] | None:
        """A tangential impact of the held contacts at (t, q, v) where their sliding dynamics have no solution.

        Painlevé's paradox: with sliding contacts the Delassus matrix C M^-1 W can lose its invertibility
        (the normal force grows without bound, or no mode is consistent). The resolution of Génot and
        Brogliato (1999) is an impulsive stop of the slip ("dynamic jam", an impact without collision): here
        the plastic impulse that stops every held row (``pin.impulseDynamics``) where each impulse pushes and
        lies in its friction cone, else Moreau's impact with Coulomb friction at this velocity
        (`complementarity.solve_impulses`: no impulse where nothing approaches, the sliding contacts then
        taking fresh sliding-consistent directions), logged as an `EventKind.STICK` event with the impulses
        and the energy lost; the force complementarity then decides the new modes. False where no contact
        slides or no mode is consistent after it (the caller stops), None after the jam was applied (the run
        goes on from the last record).

        Returns:
            False (not applied) or None (applied).
        """
        flow = self.flow
        active = list(flow.contacts)
        if not any(isinstance(c, Sliding) for c in active) or not self._mode_change(t):
            return False
        bases = [c.base if isinstance(c, Sliding) else c for c in active]
        model, data = self.robot.model, self._work
        pin.computeJointJacobians(model, data, q)
        J = np.vstack([c.jacobian(data) for c in bases])
        v_plus = np.array(pin.impulseDynamics(model, data, q, v, J, 0.0, 0.0))  # every held row stops
        impulses, i = [], 0
        for c in bases:
            impulses.append(np.array(data.impulse_c[i : i + c.dim]))
            i += c.dim
        slack = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(np.concatenate(impulses)).max()))
        modes: list[Contact] = bases
        if any(c.normal_row is not None and (c.normal_force(p) < -slack or (
                c.friction is not None and c.cone_margin(p) < -slack)) for c, p in zip(bases, impulses, strict=True)):
            # the slip cannot be stopped inside the cones: Moreau's impact with friction at this velocity, and
            # the modes decided anew (sliding ones in fresh sliding-consistent directions)
            sol = solve_impulses(self.robot, self._work, q, v, bases, [0.0] * len(bases))
            if sol is None:
                return False
            v_plus, impulses = sol.v_plus, list(sol.impulses)
            slide = dict(zip([c.frame for c in bases], sol.directions, strict=True)) if sol.directions else {}
            modes = [Sliding(c, d) if (d := slide.get(c.frame)) is not None else c
                     for c, h in zip(bases, sol.held, strict=True) if h]
        settled = self._settle(t, q, v_plus, modes)
        if settled is None:
            return False
        after = [c for c, h in zip(settled[0], settled[1].held, strict=True) if h]
        released = tuple(c.frame for c in bases if c.frame not in {x.frame for x in after})
        wrenches = np.concatenate([c.world_wrench(p) for c, p in zip(bases, impulses, strict=True)])
        self._log(EventKind.STICK, "+".join(c.frame for c in active if isinstance(c, Sliding)), -1, t, q, v,
                  v_plus, np.concatenate(impulses), frames=tuple(c.frame for c in bases), wrenches=wrenches,
                  released=released)
        self._release(released)
        self._make(after, q)
        q2, v2 = flow.project(q, v_plus)
        self._record(t, q2, v2)
        self._rearm_resting(t, q2, v2)
        return None

    def _rearm_resting(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Re-arm the guards of released feet still on their surface (|h| <= SURFACE_TOL) and not rising: a
        friction mode change alters the accelerations their release was decided with, so one that now sinks is
        a new strike rather than a penetration."""
        for k, r in enumerate(self.resets):
            if self.armed[k] or not self.separating[k] or not self._is_strike(r):
                continue
            guard = r.guard.at(t)
            if abs(guard.value(q)) <= SURFACE_TOL and guard.rate(q, v) <= 0.0:
                self.armed[k], self.separating[k] = True, False

    def _make(self, contacts: list[Contact], q: np.ndarray) -> None:
        """Make ``contacts`` the active set; a contact that slid and now sticks is anchored anew where it is."""
        sticking = {c.frame for c in contacts if not isinstance(c, Sliding)}
        stale = [c for c in self.flow.contacts if isinstance(c, Sliding) and c.frame in sticking]
        if stale:
            self.flow.set_contacts([c for c in self.flow.contacts if c not in stale], q)
        self.flow.set_contacts(contacts, q)

    def _mode_change(self, t: float) -> bool:
        """Count a friction mode change at t; False once more than `_MAX_MODE_CHANGES` happened at this instant."""
        at, count = getattr(self, "_modes_at", (math.nan, 0))
        count = count + 1 if at == t else 1
        self._modes_at = (t, count)
        return count <= _MAX_MODE_CHANGES

    def _slide(self, index: int, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Contact ``index - n``'s force reaches the edge of its friction cone at (t, q, v): it starts to slide.

        The slip direction is the sliding-consistent one (`_sliding.onset_direction`: the contact point
        accelerates along s, friction opposes it), from the sticking force's tangential direction. A contact
        that cannot slide (a flat sole), a sliding solution whose normal force pulls while releasing the contact
        is no solution either (Painlevé's case), or modes that do not settle at this instant stop the run with
        `Status.SLIPPING`, naming the contact and |f_t| / (mu f_n).
        """
        flow = self.flow
        contacts = list(flow.contacts)
        k = index - len(contacts)
        c = contacts[k]
        f = self._forces_of(t, q, v)[k]
        ratio = c.cone_ratio_at(f, t) if getattr(c, "turning", False) else c.cone_ratio(f)  # a turning plane's
        # cone turns with it (hybrid/moving_contacts.py)
        what = (f"the force of contact {c.frame!r} leaves its friction cone at t = {t:.9g} s: |f_t| / (mu f_n) = "
                f"{ratio:.6g} with mu = {c.friction:g}")
        if not can_slide(c):
            why = ("a contact on a moving surface does not slide (its slip relative to the surface is not modelled)"
                   if type(c) is not Contact else f"a {c.kind} contact does not slide (the friction torque of a "
                   "sliding sole over its area is not modelled)")
            return self._result(Status.SLIPPING, f"{what}; {why}: raise friction=, or None to stick")
        if not self._mode_change(t):
            return self._result(Status.SLIPPING, f"{what}; its friction mode (stick or slide) does not settle at "
                                f"this instant after {_MAX_MODE_CHANGES} changes")
        ft = tangential(c, f[: c.dim])
        norm = float(np.linalg.norm(ft))
        if norm == 0.0:
            return self._result(Status.SLIPPING, f"{what} with no tangential force: no slip direction")
        tau = self._tau(t, q, v)
        s, fk, along = onset_direction(self.robot.model, self._work, contacts, k, tau, q, v, -ft / norm)
        slack = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(f).max()))
        if not along >= -COMPLEMENTARITY_TOL * max(1.0, float(np.abs(self.flow.acceleration(t, q, v)).max())):
            return self._result(Status.SLIPPING, f"{what}; no slip direction is consistent (sliding in any "
                                "direction, the contact would accelerate against its friction)")
        if c.normal_force(fk) < -slack:  # held sliding it would pull: released (if that is complementary)
            trial = contacts[:k] + [Sliding(c, s)] + contacts[k + 1 :]
            sol = solve_forces(self.robot, self._work, q, v, self._mode_tau(t, q, v), trial, forced_out=[k],
                               t=t)  # t: moving contacts
            if sol is None:
                return self._result(Status.SLIPPING, f"{what}; sliding, its normal force would pull "
                                    f"({c.normal_force(fk):.6g} N), and released it would sink: no contact mode is "
                                    "consistent (Painlevé's case)")
            flow.set_contacts(trial, q)
            return self._lift_off(k, t, q, v)
        flow.set_contacts(contacts[:k] + [Sliding(c, s)] + contacts[k + 1 :], q)
        self._log(EventKind.SLIP, c.frame, -1, t, q, v, v, np.zeros(0), frames=(c.frame,))
        return None

    def _stop(self, k: int, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Sliding contact k's slip speed reaches zero at (t, q, v): it sticks where its sticking force lies in
        the cone (a new anchor where it stopped, the residual slip projected out), else it slides on in the
        sliding-consistent direction (logged as a new slip). Where its stop function v_t . s crossed zero with the
        foot sliding on (faster than `_TURN_SPEED` and than half its slip speed at the located step's start: its
        slip turned a right angle from the direction s held at the step's start), it has not stopped: s becomes
        the slip's direction and it slides on, no event logged."""
        flow = self.flow
        contacts = list(flow.contacts)
        c = contacts[k]
        assert isinstance(c, Sliding)
        speed, ut = self._slip_speed(c, q, v)
        start = self._slip_speed(c, self.steps[-1].q0, self.steps[-1].v0)[0] if self.steps else 0.0
        if speed > max(_TURN_SPEED, 0.5 * start):  # v_t . s reached zero with the foot sliding on, as fast as at
            c.reference, c.underway = ut / speed, True  # the step's start or more: its slip turned away from the
            return None  # direction held then, it did not stop (sticking would take its speed, no impulse logged)
        if not self._mode_change(t):
            return self._result(Status.SLIPPING, f"the friction mode of contact {c.frame!r} (stick or slide) does "
                                f"not settle at t = {t:.9g} s after {_MAX_MODE_CHANGES} changes")
        base = c.base
        sticking = contacts[:k] + [base] + contacts[k + 1 :]
        tau = self._tau(t, q, v)
        sol = solve_forces(self.robot, self._work, q, v, self._mode_tau(t, q, v), sticking, forced_in=[k],
                           t=t)  # t: moving contacts
        f = None if sol is None else sol.forces[k]
        scale = 1.0 if sol is None else max(1.0, float(np.abs(np.concatenate(sol.forces)).max()))
        if f is not None and sol is not None and sol.held[k] and \
                base.cone_margin(f) >= -COMPLEMENTARITY_TOL * scale:
            self._make(sticking, q)  # a new anchor where the contact stopped
            q2, v2 = flow.project(q, v)
            frames, impulses, wrenches = self._projected(k, q2, v, v2)
            self._log(EventKind.STICK, c.frame, -1, t, q, v, v2, impulses, frames=frames, wrenches=wrenches)
            self._record(t, q2, v2)
            return None
        ft = tangential(base, f) if f is not None else c.reference
        guess = -ft / float(np.linalg.norm(ft)) if float(np.linalg.norm(ft)) > 0.0 else c.reference
        s, fk, _ = onset_direction(self.robot.model, self._work, sticking, k, tau, q, v, guess)
        flow.set_contacts(contacts[:k] + [Sliding(base, s)] + contacts[k + 1 :], q)
        self._log(EventKind.SLIP, c.frame, -1, t, q, v, v, np.zeros(0), frames=(c.frame,))
        return None

    def _projected(self, first: int, q: np.ndarray, v: np.ndarray,
                   v_plus: np.ndarray) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        r"""(frames, impulses, world wrench impulses) of the active contacts at q for `Flow.project`'s velocity step
        from v to ``v_plus`` (the residual slip a stop leaves, taken out by a plastic impulse):
        :math:`M (v^+ - v) = J^T p`, p by least squares on :math:`J^T` (exact where J has full row rank, as
        `check_rank` keeps the contacts); contact ``first`` (the one that sticks) first, zeros where nothing moved.
        A sliding contact's impulse is along its one row, the normal (the projection is frictionless)."""
        contacts = list(self.flow.contacts)
        if v_plus is v:
            p = np.zeros(sum(c.dim for c in contacts))
        else:
            J = self.flow.contact_jacobian(q)
            p = np.linalg.lstsq(J.T, self.robot.mass_matrix(q).dot(np.asarray(v_plus) - v), rcond=None)[0]
        blocks, i = [], 0
        for c in contacts:
            blocks.append(p[i : i + c.dim])
            i += c.dim
        order = [first] + [j for j in range(len(contacts)) if j != first]
        frames = tuple(contacts[j].frame for j in order)
        impulses = np.concatenate([blocks[j] for j in order])

        def wrench(c: Contact, b: np.ndarray) -> np.ndarray:  # a sliding contact's row is its normal: no friction
            return c.base.world_wrench(float(b[0]) * normal_of(c)) if isinstance(c, Sliding) else c.world_wrench(b)

        wrenches = np.concatenate([wrench(contacts[j], blocks[j]) for j in order])
        return frames, impulses, wrenches

    def _slip_speed(self, c: Sliding, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray]:
        """(|v_t| [m/s], v_t) of sliding contact c at (q, v)."""
        pin.computeJointJacobians(self.robot.model, self._work, q)
        ut = tangential(c.base, c.full_jacobian(self._work).dot(v))
        return float(np.linalg.norm(ut)), ut

    def _release(self, frames: Sequence[str], leaving: Sequence[str] = ()) -> None:
        """Disarm the guards that would make the contacts of ``frames`` until they separate (h > 0, dh v > 0).

        Those of ``leaving`` (released by an impact with a normal velocity > 0) stay armed: a foot that
        rises by less than the event resolution and falls back is located as a new strike.
        """
        for k, r in enumerate(self.resets):
            if any(c.frame in leaving for c in r.add):
                self.armed[k], self.separating[k] = True, False
            elif any(c.frame in frames for c in r.add):
                self.armed[k], self.separating[k] = False, True
                self._floors.pop(k, None)  # set where the next step starts: the release state

    def _lift_off(self, index: int, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Release active contact ``index`` at (t, q, v), and every other the force complementarity releases.

        Contact ``index``'s normal force has just reached zero (falling): it is released, and the
        remaining set is decided by `complementarity.solve_forces` (held: f_n >= 0; released: separation
        acceleration >= 0). One lift-off event names all the released contacts; their guards re-arm once
        separated.
        """
        self.flow.set_time(t)  # moving contacts at t (hybrid/moving_contacts.py)
        settled = self._settle(t, q, v, list(self.flow.contacts), forced_out=[index])
        if settled is None:
            return self._inconsistent(t, q, list(self.flow.contacts), "forces") if self._jam(t, q, v) is False \
                else None
        active, sol = settled
        c = active[index]
        if c.normal_row is not None and sol.separation[index] < -COMPLEMENTARITY_TOL * max(1.0, float(
                np.abs(sol.separation[np.isfinite(sol.separation)]).max())):
            if can_slide(c) and not isinstance(c, Sliding) and c in self.flow.contacts:  # released it sinks: slide
                return self._slide(self.flow.contacts.index(c) + len(self.flow.contacts), t, q, v)
            if self._jam(t, q, v) is None:
                return None
            self.flow.acceleration(t, q, v)
            start = sum(k.dim for k in active[:index])
            f_t = c.tangential_force(np.array(self.flow.contact_forces)[start : start + c.dim])
            return self._result(Status.SLIPPING, f"the normal force of contact {c.frame!r} reaches zero at "
                                f"t = {t:.9g} s with a tangential force of {f_t:.6g} N (|f_t| / (mu f_n) is "
                                f"unbounded): released, it would sink at {-sol.separation[index]:.3g} m/s^2, and "
                                "held it pulls: no contact mode is consistent" + (
                                    " (the control reads the contacts: held and released, the foot gets the "
                                    "torques of each set)" if self.flow._control_of is not None else ""))
        released = tuple(c.frame for c, held in zip(active, sol.held, strict=True) if not held)
        self._log(EventKind.LIFT_OFF, "+".join(released), -1, t, q, v, v, np.zeros(0), released=released)
        self._log_modes(t, q, v, list(self.flow.contacts), [c for c, h in zip(active, sol.held, strict=True) if h])
        self._make([c for c, held in zip(active, sol.held, strict=True) if held], q)
        self._release(released)
        return None

    def _resting(self, t: float, q: np.ndarray, v: np.ndarray, made: list[Contact],
                 released: list[Contact]) -> list[Contact]:
        """The contacts of ``released`` (by an impact, rising at n . J v >= 0) that fall back at once.

        With the ``made`` contacts held, a released foot of normal velocity u >= 0 and separation
        acceleration s < 0 rises by u^2 / (2 |s|): at most SURFACE_TOL (the guard's surface tolerance),
        the flight is below the event resolution and the foot counts as resting; the force complementarity
        then decides whether it stays (its normal velocity removed by the flow's projection).
        """
        released = [c for c in released if c.normal_row is not None]
        if not released:
            return []
        both = made + released
        out = list(range(len(made), len(both)))
        sol = solve_forces(self.robot, self._work, q, v, self._mode_tau(t, q, v), both, forced_out=out,
                           t=t)  # t: moving
        if sol is None:
            return []
        pin.computeJointJacobians(self.robot.model, self._work, q)
        resting = []
        for c, k in zip(released, out, strict=True):
            u = float(c.normal_row @ (c.jacobian(self._work) @ v - velocities([c], self._work, t)))  # moving: at t
            s = float(sol.separation[k])
            if s < 0.0 and u * u <= 2.0 * SURFACE_TOL * -s:
                resting.append(c)
        return resting

    def _inconsistent(self, t: float, q: np.ndarray, contacts: Sequence[Contact], what: str) -> SimulationResult:
        """Stop: no set of ``contacts`` in any mode satisfies the complementarity of their ``what`` at (t, q).

        The message names why the contacts that cannot slide cannot (a flat contact never slides; friction=None
        sticks whatever the force), and where flat contacts pin more rows together than their stacked Jacobian's rank
        (flat contacts on point feet weld each lower leg: the set is over-constrained), says so."""
        rigid = [c for c in contacts if c.normal_row is not None  # a sliding contact's base can slide
                 and not can_slide(c.base if isinstance(c, Sliding) else c)]
        flat = [c.frame for c in rigid if c.kind == "flat"]
        stuck = [c.frame for c in rigid if c.kind != "flat" and c.friction is None]
        causes = ([f"{flat} are flat contacts, which do not slide"] if flat else []) + \
            ([f"{stuck} have friction=None, which sticks whatever the force"] if stuck else [])
        why = (f"no stick or release mode is consistent, and these cannot slide: {'; '.join(causes)}"
               if rigid else "no mode (stick, slide, release) is consistent: Painlevé's case")
        if any(c.kind == "flat" for c in contacts):
            J = stacked_at(self.robot, contacts, q, self._work)
            rank = int(np.linalg.matrix_rank(J, tol=RANK_TOL * max(1.0, float(np.abs(J).max()))))
            if rank < J.shape[0]:
                why += (f" (together they pin {J.shape[0]} rows of rank {rank}: over-constrained; a flat contact "
                        "welds its frame, and a point foot takes kind='point')")
        return self._result(Status.SLIPPING, f"no set of the contacts {[c.frame for c in contacts]} satisfies the "
                            f"complementarity of their {what} at t = {t:.9g} s (held, a normal force would pull; "
                            f"released, a foot would sink): {why}")

    def _log_modes(self, t: float, q: np.ndarray, v: np.ndarray, before: Sequence[Contact],
                   after: Sequence[Contact]) -> None:
        """Log a slip event for each contact of ``after`` that slides and did not before, and a stick event for each
        that slid before and sticks now (a strike's impact problem decides the modes of the contacts it holds; the
        strike's impulse is on its impact event, a stick's own is zero)."""
        was = {c.frame for c in before if isinstance(c, Sliding)}
        for c in after:
            if isinstance(c, Sliding) and c.frame not in was:
                self._log(EventKind.SLIP, c.frame, -1, t, q, v, v, np.zeros(0), frames=(c.frame,))
            elif not isinstance(c, Sliding) and c.frame in was:  # no impulse of its own: the strike's is logged
                self._log(EventKind.STICK, c.frame, -1, t, q, v, v, np.zeros(c.dim), frames=(c.frame,),
                          wrenches=np.zeros(6))

    def _settle(self, t: float, q: np.ndarray, v: np.ndarray, contacts: list[Contact],
                forced_out: Sequence[int] = ()) -> tuple[list[Contact], ForceSolution] | None:
        """The force complementarity over the contacts' modes: (the contacts in their modes, the solution).

        `complementarity.solve_forces` decides which contacts are held in their present modes; a held
        sticking contact that can slide with its force outside the cone (or, where no held set is
        complementary, with the force it would need held) starts to slide in its sliding-consistent
        direction, and the held set is decided again; None where no set is complementary in any mode.
        """
        tau, robot, work = self._mode_tau(t, q, v), self.robot, self._work
        current = list(contacts)
        for _ in range(len(current) + 1):
            sol = solve_forces(robot, work, q, v, tau, current, forced_out=forced_out, t=t)  # t: moving contacts
            trial = sol if sol is not None else solve_forces(
                robot, work, q, v, tau, current, forced_in=[i for i in range(len(current)) if i not in forced_out],
                forced_out=forced_out, t=t)
            if trial is None:
                return None
            scale = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(np.concatenate(trial.forces)).max()))
            bad = [i for i, (c, h) in enumerate(zip(current, trial.held, strict=True))
                   if h and not isinstance(c, Sliding) and can_slide(c) and c.cone_margin(trial.forces[i]) < -scale]
            if not bad:
                return None if sol is None else (current, sol)
            for i in bad:
                ft = tangential(current[i], trial.forces[i])
                norm = float(np.linalg.norm(ft))
                if norm == 0.0:
                    return None
                held = self.flow.torques_with(t, q, v, [c.frame for c in current])  # the set it slides in
                s, _, along = onset_direction(robot.model, work, current, i, held, q, v, -ft / norm)
                current[i] = Sliding(current[i], s)
        return None

    def _off_surface(self, r: Reset, surface: Guard, t: float, q: np.ndarray, v: np.ndarray,
                     rate: float) -> SimulationResult | None:
        """Stop (FAILURE) if the event of reset r was located farther from its surface than the event tolerance
        allows: SURFACE_TOL + 4 event_tol |rate| (dh v, plus dh/dt on a moving surface), at least ARM_TOL."""
        bound = SURFACE_TOL + 4.0 * self.event_tol * abs(rate)
        if abs(self._h(r.guard, t, q)) <= max(bound, ARM_TOL):
            return None
        self._record(t, q, v)
        return self._result(Status.FAILURE, f"the event on {r.guard.name!r} at t = {t:.9g} s was located "
                            f"{abs(surface.value(q)):.2e} off its surface (allowed {bound:.1e})")

    @staticmethod
    def _is_strike(r: Reset) -> bool:
        """Whether reset r is a foot strike decided by complementarity (contacts made by its default impact)."""
        return r.impact is None and bool(r.add)

    def _strike(self, i: int, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Apply the strike of reset i at (t, q, v-) with every other strike on its surface at this instant.

        One impact problem (`complementarity.solve_impulses`) over the struck contacts and the resting
        ones: held contacts have lambda_n >= 0, released ones a post-impact normal velocity >= 0 (or
        Newton's rebound). The held impulses must lie in their friction cones (else the run stops with
        `Status.SLIPPING`). After the impact, the contacts that stay made are decided by the force
        complementarity (`complementarity.solve_forces`); released contacts' guards re-arm once separated.
        """
        opts, flow, robot = self.options, self.flow, self.robot
        r = self.resets[i]
        flow.set_time(t)  # moving surfaces: their guards and contacts at t (hybrid/moving_contacts.py)
        surface = r.guard.at(t)
        off = self._off_surface(r, surface, t, q, v, self._dh_v(r.guard, t, q, v))
        if off is not None:
            return off
        q, v = flow.project(q, v, guard=surface)
        self._record(t, q, v)  # the state just before the impact, on the surface
        if self.n_impacts >= opts.max_impacts:
            return self._result(Status.IMPACT_CAP, f"impact cap of {opts.max_impacts} reached at t = {t:.6g} s "
                                f"(the impact on {r.guard.name!r} there is not applied)")
        active = list(flow.contacts)
        frames = tuple(c.frame for c in active)
        struck = [i]
        for k, other in enumerate(self.resets):  # simultaneous strikes: on their surface and approaching
            if k == i or not self._is_strike(other) or not self.armed[k] or not other.enabled(q, frames):
                continue
            other_surface = other.guard.at(t)  # moving surfaces: at t, the rate relative to them
            dh_k = other_surface.gradient(q)
            rate_k = other_surface.rate(q, v)
            if abs(other_surface.value(q)) <= max(SURFACE_TOL + 4.0 * self.event_tol * abs(rate_k), ARM_TOL) \
                    and rate_k < -opts.grazing_tol * float(np.linalg.norm(dh_k)) * float(np.linalg.norm(v)):
                struck.append(k)
        removed = {f for k in struck for f in self.resets[k].remove}
        new: list[Contact] = []
        restitution: list[float] = []
        for k in struck:
            for c in self.resets[k].add:
                if c.frame not in frames and c.frame not in {x.frame for x in new}:
                    new.append(c)
                    restitution.append(self.resets[k].restitution)
        held_old = [c.base if isinstance(c, Sliding) else c for c in active  # the impact decides their modes
                    if c.frame not in removed and c.frame not in {x.frame for x in new}]
        candidates = new + held_old
        v_s = relative_offset(robot, self._work, q, candidates, t)  # moving contacts: plastic relative to them
        sol = solve_impulses(robot, self._work, q, v - v_s, candidates, restitution + [0.0] * len(held_old))
        if sol is None:
            return self._inconsistent(t, q, candidates, "impulses")
        worst, ratio = worst_cone(candidates, [p if h else np.zeros(c.dim)
                                               for c, p, h in zip(candidates, sol.impulses, sol.held, strict=True)])
        slack = COMPLEMENTARITY_TOL * max(1.0, float(np.abs(np.concatenate(sol.impulses)).max()))
        if ratio > 1.0 and candidates[worst].cone_margin(sol.impulses[worst]) < -slack:
            c = candidates[worst]
            return self._result(Status.SLIPPING, f"the impulse of contact {c.frame!r} at t = {t:.9g} s leaves its "
                                f"friction cone: |p_t| / (mu p_n) = {ratio:.6g} with mu = {c.friction:g} (the "
                                f"strike is not applied; a {c.kind} contact does not slide: raise friction=, or None "
                                "to stick)")
        v_plus = sol.v_plus + v_s
        made = [c for c, h, e in zip(candidates, sol.held, restitution + [0.0] * len(held_old), strict=True)
                if h and e == 0.0]
        slide = {c.frame: d for c, d in zip(candidates, sol.directions, strict=True) if d is not None} \
            if sol.directions else {}

        def moded(c: Contact) -> Contact:  # a made contact in the mode the impact leaves it in
            return Sliding(c, slide[c.frame]) if c.frame in slide and c in made else c

        resting = self._resting(t, q, v_plus, [moded(c) for c in made],
                                [c for c, h, vn in zip(candidates, sol.held, sol.normal_velocity, strict=True)
                                 if not h and vn >= 0.0])
        after = [moded(c) for c in held_old if c in made or c in resting] \
            + [moded(c) for c in new if c in made or c in resting]
        if after:
            settled = self._settle(t, q, v_plus, after)
            if settled is None:
                return self._inconsistent(t, q, after, "forces")
            after = [c for c, h in zip(settled[0], settled[1].held, strict=True) if h]
        after_frames = {c.frame for c in after}
        released = tuple(c.frame for c in active if c.frame not in after_frames) \
            + tuple(c.frame for c in new if c in made and c.frame not in after_frames)
        for k in struck:
            self.armed[k] = False
            self.fire_times.setdefault(k, []).append(t)
        self.n_impacts += 1
        leaving = [c.frame for c, h, vn in zip(candidates, sol.held, sol.normal_velocity, strict=True)
                   if not h and c.frame in released and vn > 0.0 and c not in resting]
        self._release(released, leaving)
        name = " + ".join(self.resets[k].guard.name for k in struck)
        wrenches = np.concatenate([c.world_wrench(p) for c, p in zip(candidates, sol.impulses, strict=True)])
        self._log(EventKind.IMPACT, name, i, t, q, v, v_plus, np.concatenate(sol.impulses), guards=tuple(struck),
                  frames=tuple(c.frame for c in candidates), wrenches=wrenches, released=released)
        if any(restitution) and not any(self.resets[k].guard.moving for k in struck):
            self._gained(name, t, q, v)
        self._log_modes(t, q, v_plus, active, after)  # the impact's (Moreau's law) and the forces' new modes
        self._make(after, q)
        q2, v2 = flow.project(q, v_plus)
        self._record(t, q2, v2)  # the row before holds the state just before the impact
        self.last_fired = i
        return None

    def _impact(self, i: int, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Apply reset i at (t, q, v-), then every guard struck at the same instant, in turn.

        The located state is first put on the guard's surface and on the active contacts
        (`Flow.project` with the guard): location leaves it within 2 event_tol |dh v| of it.
        A guard on S (|h| <= ARM_TOL) that the new velocity approaches fires next, even one
        that already fired at this instant (sequential impacts in a corner); a velocity that
        leaves it does not, so a reset never re-fires its own guard. At most
        ``_MAX_PER_INSTANT`` impacts; the impact cap stops the run before an impact beyond it.
        """
        if self._is_strike(self.resets[i]):
            return self._strike(i, t, q, v)
        opts, flow = self.options, self.flow
        flow.set_time(t)  # moving contacts at t (hybrid/moving_contacts.py)
        pending, v_now, applied = [i], v, 0

        def stop(status: Status, message: str) -> SimulationResult:
            if applied:  # the last row: the state after the impacts applied at this instant
                self._record(t, q, v_now)
            return self._result(status, message)

        while pending:
            if applied >= _MAX_PER_INSTANT:
                return stop(Status.FAILURE, f"impacts at t = {t:.9g} s do not settle after "
                            f"{_MAX_PER_INSTANT} sequential resets")
            j = pending.pop(0)
            r = self.resets[j]
            surface = r.guard.at(t)  # the guard itself, or a moving guard's surface at t
            dh = surface.gradient(q)
            rate = surface.rate(q, v_now)  # dh v, plus dh/dt on a moving surface (the relative normal rate)
            off = self._off_surface(r, surface, t, q, v_now, rate)
            if off is not None:
                return off
            q, v_now = flow.project(q, v_now, guard=surface)
            if applied == 0:
                self._record(t, q, v_now)  # the state just before the impact(s), on the surface
            if self.n_impacts >= opts.max_impacts:
                return stop(Status.IMPACT_CAP, f"impact cap of {opts.max_impacts} reached at t = {t:.6g} s "
                            f"(the impact on {r.guard.name!r} there is not applied)")
            if abs(rate) <= opts.grazing_tol * math.sqrt(float(dh.dot(dh)) * float(v_now.dot(v_now))):
                return stop(Status.GRAZING, f"grazing contact with {r.guard.name!r} at t = {t:.9g} s "
                            f"(dh v = {rate:.2e}): not bounced")
            active = flow.contacts
            impact = r.impact_map(active)
            if r.guard.moving:  # a `SurfaceImpact`: restitution on the velocity relative to the surface at t
                out = impact.apply(q, v_now, held=r.held(active), t=t)  # type: ignore[call-arg]
            else:
                out = impact.apply(q, v_now, held=r.held(active))
            self.armed[j] = False
            self.fire_times.setdefault(j, []).append(t)
            self.n_impacts += 1
            applied += 1
            self._log(EventKind.IMPACT, r.guard.name, j, t, q, v_now, out.v_plus, out.impulse)
            after = r.contacts_after(active, impact)
            if [c.frame for c in after] != [c.frame for c in active]:
                flow.set_contacts(after, q)
            v_now = out.v_plus
            frames = tuple(c.frame for c in flow.contacts)
            for k, other in enumerate(self.resets):  # simultaneous strikes: on S and approaching
                if k in pending or not other.live(frames):  # `live` first: kept per contact set, no kinematics
                    continue
                other_surface = other.guard.at(t)
                if not other.enabled(q, frames) or abs(other_surface.value(q)) > ARM_TOL:
                    continue
                dh_k = other_surface.gradient(q)
                scale_k = float(np.linalg.norm(dh_k)) * float(np.linalg.norm(v_now))
                if other_surface.rate(q, v_now) < -opts.grazing_tol * scale_k:
                    pending.append(k)
            self.last_fired = j
        q2, v2 = flow.project(q, v_now)
        self._record(t, q2, v2)  # the row before holds the state just before the impact
        return None

    def _gained(self, name: str, t: float, q: np.ndarray, v_minus: np.ndarray) -> None:
        """Warn (`ImpactEnergyWarning`, once a run) where the strike just logged gained kinetic energy beyond
        rounding (ENERGY_GAIN_TOL of T(v-)) on fixed surfaces: Newton's restitution on the normal rows with the
        tangential rows stopped is not energy-consistent where the inertia couples them (Kane's example); a plastic
        strike, or Moreau's impact with friction, never gains."""
        lost = self.events[-1].energy_lost
        if self._energy_warned or lost >= 0.0:
            return
        before = float(pin.computeKineticEnergy(self.robot.model, self._work, q, v_minus))
        if -lost <= ENERGY_GAIN_TOL * before:
            return
        self._energy_warned = True
        warnings.warn(ImpactEnergyWarning(
            f"the strike {name!r} at t = {t:.9g} s gains {-lost:.3e} J of kinetic energy (of {before:.3e} J): "
            "Newton's restitution on the contacts' normal rows, their tangential rows stopped, is not "
            "energy-consistent where the inertia couples the rows (Kane's example); ImpactEvent.energy_lost < 0 "
            "marks such strikes (restitution=0 never gains)"), stacklevel=2)

    def _log(self, kind: EventKind, name: str, index: int, t: float, q: np.ndarray, v_minus: np.ndarray,
             v_plus: np.ndarray, impulse: np.ndarray, *, guards: tuple[int, ...] = (), frames: tuple[str, ...] = (),
             wrenches: np.ndarray | None = None, released: tuple[str, ...] = ()) -> None:
        b, model, data = self.bundle, self.robot.model, self._work
        if b is None:
            jm = jp = am = ap = np.zeros(0)
        else:
            jm, jp = b.momentum(q, v_minus), b.momentum(q, v_plus)
            am, ap = b.connection(q, v_minus), b.connection(q, v_plus)
        lost = 0.0
        if kind is EventKind.IMPACT or v_plus is not v_minus:  # a strike, or a jam's impulse
            lost = float(pin.computeKineticEnergy(model, data, q, v_minus)
                         - pin.computeKineticEnergy(model, data, q, np.asarray(v_plus)))
        self.events.append(ImpactEvent(t, kind, name, q.copy(), v_minus.copy(), np.array(v_plus), impulse,
                                       jm, jp, am, ap, index, guard_indices=guards or ((index,) if index >= 0 else ()),
                                       contact_frames=frames or released,
                                       contact_impulses=np.zeros(0) if wrenches is None else wrenches,
                                       released=released, energy_lost=lost))
