r"""Hybrid simulation: the flow between impacts, events located on the guards, resets applied.

Between events the state follows `bundleimpact.flow`. Every step ends with the
guards evaluated; a guard that went from h > 0 to h <= 0 (the approach side
only) is located by Brent's method on re-integrated steps of the same
integrator, to ``event_tol`` in time, and the earliest event of the step is
applied: its impact map, then its new contact set. Active unilateral contacts
end (lift-off) where their normal force reaches zero. After a reset its guard
is disarmed until it is positive again, so it cannot fire twice at one instant.

Stops (``status``): "finished", "impact_cap", "step_cap", "zeno" (impact times
accumulating; the accumulation time is estimated), "grazing" (an impact with
:math:`dh\,v \approx 0`), "failure" (non-finite state or a step size underflow).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from bundleimpact.bundle import Bundle
from bundleimpact.contacts import Contact
from bundleimpact.errors import InvalidInputError
from bundleimpact.flow import Control, Flow, Step
from bundleimpact.guards import Guard
from bundleimpact.impacts import ContactImpact, ElasticImpact, ImpactMap
from bundleimpact.robot import Robot
from bundleimpact.tolerances import ARM_TOL

_MAX_PER_INSTANT = 50
"""Sequential resets allowed at one instant before the run stops."""



@dataclass
class Reset:
    """What happens when a guard is reached.

    Attributes:
        guard: The surface h(q) = 0, reached from h > 0.
        impact: The impact map. By default: when contacts are added, a plastic
            `ContactImpact` (restitution ``restitution``) over the contact set
            after the reset; otherwise the elastic corner-condition map of ``guard``.
        add: Contacts made at the impact (a foot strike), anchored where they are; with a
            restitution above 0 the frame rebounds and no contact is made.
        remove: Frames whose contacts are released at the impact (the old stance foot).
        restitution: Restitution of the default contact impact.
        when: Optional predicate (q, active contact frames) -> bool: the guard only
            fires while it holds (a swing foot ahead of the stance foot, say).
        terminal: Stop the simulation after this reset.
    """

    guard: Guard
    impact: ImpactMap | None = None
    add: Sequence[Contact] = ()
    remove: Sequence[str] = ()
    restitution: float = 0.0
    when: Callable[[np.ndarray, tuple[str, ...]], bool] | None = None
    terminal: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.guard, Guard):
            raise InvalidInputError(f"Reset needs a Guard, got {type(self.guard).__name__}")
        if self.impact is None and not self.add:
            self.impact = ElasticImpact(self.guard)
        self._impacts: dict[tuple[str, ...], ContactImpact] = {}

    def enabled(self, q: np.ndarray, frames: tuple[str, ...]) -> bool:
        """Whether the guard can fire: ``when`` holds, and the contacts it would make are not all made."""
        if self.add and all(c.frame in frames for c in self.add):
            return False
        return self.when is None or bool(self.when(q, frames))

    def contacts_after(self, active: Sequence[Contact]) -> list[Contact]:
        """The contact set after this reset, given the active one."""
        added = {c.frame for c in self.add}
        kept = [c for c in active if c.frame not in set(self.remove) and c.frame not in added]
        return kept + list(self.add)

    def impact_map(self, active: Sequence[Contact]) -> ImpactMap:
        """The impact map to apply with ``active`` contacts before the reset."""
        if self.impact is not None:
            return self.impact
        after = self.contacts_after(active)
        key = tuple(c.frame for c in after)
        if key not in self._impacts:
            self._impacts[key] = ContactImpact(self.guard.robot, after, restitution=self.restitution)
        return self._impacts[key]


@dataclass(frozen=True)
class ImpactEvent:
    """One reset (an impact) or a lift-off.

    Attributes:
        time: Event time [s].
        kind: "impact" or "lift-off".
        name: The guard's (or the released contact's) name.
        q: Configuration at the event.
        v_minus: Velocity just before.
        v_plus: Velocity just after.
        impulse: The impact's impulses (empty for a lift-off).
        momentum_minus / momentum_plus: The bundle's momentum map before / after (empty without a bundle).
        connection_minus / connection_plus: The bundle's connection before / after.
    """

    time: float
    kind: str
    name: str
    q: np.ndarray
    v_minus: np.ndarray
    v_plus: np.ndarray
    impulse: np.ndarray
    momentum_minus: np.ndarray
    momentum_plus: np.ndarray
    connection_minus: np.ndarray
    connection_plus: np.ndarray

    @property
    def momentum_jump(self) -> np.ndarray:
        """J(v+) - J(v-)."""
        return self.momentum_plus - self.momentum_minus

    @property
    def connection_jump(self) -> np.ndarray:
        """A(v+) - A(v-)."""
        return self.connection_plus - self.connection_minus


@dataclass
class SimulationResult:
    """A hybrid trajectory.

    Attributes:
        robot: The robot simulated.
        t: Step end times (N,) [s], the first being t0; an impact time appears twice
            (before and after the reset).
        q: Configurations at those times (N, nq).
        v: Velocities (N, nv).
        events: Impacts and lift-offs in time order.
        status: "finished", "impact_cap", "step_cap", "zeno", "grazing" or "failure".
        message: A sentence on why the run stopped.
        zeno_time: Estimated accumulation time of the impacts when status is "zeno".
        aba_calls: Dynamics evaluations made.
        steps: The accepted integrator steps (for dense output).
    """

    robot: Robot
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    events: list[ImpactEvent]
    status: str
    message: str
    zeno_time: float = math.nan
    aba_calls: int = 0
    steps: list[Step] = field(default_factory=list, repr=False)

    @property
    def impacts(self) -> list[ImpactEvent]:
        """The impact events (no lift-offs)."""
        return [e for e in self.events if e.kind == "impact"]

    @property
    def t_final(self) -> float:
        """The time the run ended [s]."""
        return float(self.t[-1])

    def sample(self, times: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Dense output: (q (len, nq), v (len, nv)) at the given times, right-continuous at impacts.

        Raises:
            InvalidInputError: a time outside [t0, t_final].
        """
        times = np.asarray(times, dtype=float)
        starts = [s.t0 for s in self.steps]
        qs, vs = [], []
        for t in times:
            if not (self.t[0] - 1e-12 <= t <= self.t_final + 1e-12):
                raise InvalidInputError(f"time {t} is outside the simulated interval [{self.t[0]}, {self.t_final}]")
            if t >= self.t_final:  # the end, after its last reset
                qs.append(self.q[-1])
                vs.append(self.v[-1])
                continue
            if not self.steps:
                qs.append(self.q[0])
                vs.append(self.v[0])
                continue
            i = max(0, bisect.bisect_right(starts, t) - 1)
            while i + 1 < len(self.steps) and self.steps[i].t1 <= t and self.steps[i + 1].t0 <= t:
                i += 1
            q, v = self.steps[i].state(min(max(t, self.steps[i].t0), self.steps[i].t1), self.robot.model)
            qs.append(q)
            vs.append(v)
        return np.array(qs), np.array(vs)

    def resample(self, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times, q, v) on a uniform grid of ``rate`` samples per second, ends included."""
        if not rate > 0:
            raise InvalidInputError(f"rate must be positive, got {rate}")
        n = max(2, int(math.floor((self.t_final - self.t[0]) * rate)) + 1)
        times = np.linspace(self.t[0], self.t_final, n)
        q, v = self.sample(times)
        return times, q, v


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
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = math.inf,
    max_steps: int = 200_000,
    max_impacts: int = 1_000,
    event_tol: float = 1e-12,
    grazing_tol: float = 1e-9,
    zeno_window: int = 6,
    progress: Callable[[float], None] | None = None,
) -> SimulationResult:
    """Simulate the hybrid system from (q0, v0) at t0 to t_final.

    Args:
        robot: The robot.
        q0: Initial configuration (nq,), on the admissible side of every guard.
        v0: Initial velocity (nv,).
        t_final: End time [s].
        guards: Guards (elastic impacts) or `Reset` objects.
        contacts: Contacts active at t0 (anchored where their frames are at q0).
        control: Torques tau(t, q, v), or None.
        bundle: A bundle whose momentum map and connection are logged at each event.
        t0: Start time [s].
        rtol: Relative tolerance of the integrator.
        atol: Absolute tolerance of the integrator.
        max_step: Largest step [s] (keeps fast guard crossings from being skipped).
        max_steps: Cap on integrator steps (accepted or rejected).
        max_impacts: Cap on impacts.
        event_tol: Time tolerance of the event location [s]: an event is placed within
            2 event_tol after the crossing (on the far side of the guard).
        grazing_tol: |dh v| / (|dh| |v|) below which an impact is grazing (not bounced).
        zeno_window: Impacts on one guard whose intervals shrink geometrically
            before the run is declared Zeno.
        progress: Called with the fraction of [t0, t_final] done after each step.

    Returns:
        The `SimulationResult`.

    Raises:
        InvalidInputError: bad arguments, or an initial state on the wrong side of a guard.
    """
    q, v = robot.check_q(q0), robot.check_v(v0)
    for name, value in (("rtol", rtol), ("atol", atol), ("event_tol", event_tol), ("max_step", max_step)):
        if not value > 0.0:
            raise InvalidInputError(f"{name} must be positive, got {value}")
    if not (math.isfinite(t_final) and t_final > t0):
        raise InvalidInputError(f"t_final must be finite and after t0 = {t0}, got {t_final}")
    resets = [g if isinstance(g, Reset) else Reset(g) for g in guards]
    frames = tuple(c.frame for c in contacts)
    for r in resets:
        if r.guard.robot is not robot:
            raise InvalidInputError(f"guard {r.guard.name!r} belongs to another robot")
        if r.enabled(q, frames) and r.guard.value(q) < -1e-9:
            raise InvalidInputError(f"initial state is inside guard {r.guard.name!r}: h(q0) = {r.guard.value(q):.3e}")
    flow = Flow(robot, control)
    flow.set_contacts(contacts, q)
    q, v = flow.project(q, v)
    sim = _Run(robot, flow, resets, bundle, rtol, atol, event_tol, grazing_tol)
    sim.progress = None if progress is None else (lambda t: progress((t - t0) / (t_final - t0)))
    return sim.run(t0, q, v, t_final, max_step, max_steps, max_impacts, zeno_window)


class _Run:
    """The state of one simulation (kept out of the public API)."""

    def __init__(self, robot, flow, resets, bundle, rtol, atol, event_tol, grazing_tol):  # noqa: ANN001
        self.robot, self.flow, self.resets, self.bundle = robot, flow, resets, bundle
        self.rtol, self.atol, self.event_tol, self.grazing_tol = rtol, atol, event_tol, grazing_tol
        self.armed = [True] * len(resets)
        self.penetrated = self.last_fired = -1
        self.progress: Callable[[float], None] | None = None
        self.ts, self.qs, self.vs, self.steps, self.events = [], [], [], [], []
        self.fire_times: dict[int, list[float]] = {}

    def _record(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.ts.append(t)
        self.qs.append(q)
        self.vs.append(v)

    def _result(self, status: str, message: str, zeno: float = math.nan) -> SimulationResult:
        return SimulationResult(self.robot, np.array(self.ts), np.array(self.qs), np.array(self.vs), self.events,
                                status, message, zeno, self.flow.aba_calls, self.steps)

    def run(self, t, q, v, t_final, max_step, max_steps, max_impacts, zeno_window):  # noqa: ANN001, C901
        flow = self.flow
        a = flow.acceleration(t, q, v)
        forces0 = flow.last_normal_forces() if flow.contacts else np.zeros(0)
        self._record(t, q, v)
        h = min(max_step, 1e-3, t_final - t)
        n_impacts = 0
        for _ in range(max_steps):
            h = min(h, max_step, t_final - t)
            step, err = flow.step(t, q, v, a, h, self.rtol, self.atol)
            if not math.isfinite(err):
                if h < 1e-14:
                    return self._result("failure", f"non-finite state at t = {t:.6g} s")
                h *= 0.25
                continue
            if err > 1.0:
                h *= max(0.2, 0.9 * err**-0.2)
                if h < 1e-14 * max(1.0, abs(t)):
                    return self._result("failure", f"step size underflow at t = {t:.6g} s")
                continue
            # the step's last stage was evaluated at its end point: its contact forces are the end's
            forces1 = flow.last_normal_forces() if flow.contacts else np.zeros(0)
            event = self._first_event(step, forces0, forces1)
            if event == "penetration":
                if h > 1e-9:
                    h *= 0.25
                    continue
                name = self.resets[self.penetrated].guard.name
                return self._result("grazing", f"after its impact the state stays on {name!r} and is pushed into it "
                                    f"at t = {t:.9g} s (a resting contact: model it with a Contact)")
            if event is not None:
                tau, kind, index = event
                step, _ = flow.step(t, q, v, a, tau, self.rtol, self.atol)
            self.steps.append(step)
            t, q, v = step.t1, step.q1, step.v1
            if self.progress is not None:
                self.progress(t)
            if event is None:
                q, v = flow.project(q, v)
                a = step.a1 if not flow.contacts else flow.acceleration(t, q, v)
                forces0 = flow.last_normal_forces() if flow.contacts else np.zeros(0)
                self._record(t, q, v)
                for i, r in enumerate(self.resets):  # re-arm guards that are positive again
                    if not self.armed[i] and r.guard.value(q) > 0.0:
                        self.armed[i] = True
                if t >= t_final - 1e-15:
                    return self._result("finished", f"reached t_final = {t_final:g} s")
                h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
                continue
            self._record(t, q, v)
            if kind == "lift-off":
                contact = flow.contacts[index]
                self._log("lift-off", contact.frame, t, q, v, v, np.zeros(0))
                flow.set_contacts([c for j, c in enumerate(flow.contacts) if j != index], q)
            else:
                stop = self._impact(index, t, q, v)
                if stop is not None:
                    return stop
                q, v = self.qs[-1], self.vs[-1]
                index = self.last_fired
                n_impacts += 1
                zeno = self._zeno(index, zeno_window)
                if zeno is not None:
                    return self._result("zeno", f"impacts on {self.resets[index].guard.name!r} accumulate at "
                                        f"t = {zeno:.9g} s (Zeno)", zeno)
                if self.resets[index].terminal:
                    return self._result("finished", f"terminal guard {self.resets[index].guard.name!r} reached")
                if n_impacts >= max_impacts:
                    return self._result("impact_cap", f"impact cap of {max_impacts} reached at t = {t:.6g} s")
            a = flow.acceleration(t, q, v)
            forces0 = flow.last_normal_forces() if flow.contacts else np.zeros(0)
            if t >= t_final - 1e-15:
                return self._result("finished", f"reached t_final = {t_final:g} s")
        return self._result("step_cap", f"step cap of {max_steps} reached at t = {t:.6g} s")

    def _first_event(
        self, step: Step, forces0: np.ndarray, forces1: np.ndarray
    ) -> tuple[float, str, int] | None | str:
        """(step size to the earliest event, kind, index) within the step, None, or "penetration".

        Each guard is sampled at the step's ends and mid-step on the dense output;
        where all samples are positive but h turns from falling to rising within
        the step (dh v < 0 at the start, > 0 at the end), the dense output is
        searched for a dip below zero, so a guard entered and left within one step
        is found. A disarmed guard (just fired) counts only once it is positive;
        a jump of h larger than the guard's ``max_jump`` (a continuous joint's
        angle wrapping at the antipode) is not a crossing.
        """
        flow, best = self.flow, None
        h = step.t1 - step.t0
        fractions = [0.0, 0.5, 1.0]
        q_mid, v_mid = step.state(step.t0 + 0.5 * h, flow.model)
        states = [step.q0, q_mid, step.q1]
        frames = tuple(c.frame for c in flow.contacts)
        for i, r in enumerate(self.resets):
            if not r.enabled(step.q0, frames):
                continue
            guard = r.guard
            values = [guard.value(x) for x in states]
            fr = fractions
            if self.armed[i] and min(values) > 0.0 and guard.rate(step.q0, step.v0) < 0.0 < guard.rate(step.q1,
                                                                                                       step.v1):
                fr = list(np.linspace(0.0, 1.0, 17))
                values = [values[0]] + [guard.value(step.state(step.t0 + f * h, flow.model)[0]) for f in fr[1:-1]] \
                    + [values[-1]]
            positive_seen = self.armed[i] and values[0] >= -ARM_TOL
            bracket = None
            for k in range(1, len(values)):
                if abs(values[k - 1] - values[k]) > guard.max_jump:  # a wrap, not a crossing: start afresh
                    positive_seen = values[k] > 0.0 and (self.armed[i] or positive_seen)
                    continue
                if positive_seen and values[k] < 0.0:
                    bracket = (fr[k - 1] * h, fr[k] * h)
                    break
                positive_seen = positive_seen or values[k] > 0.0
            if bracket is None:
                if not self.armed[i] and not positive_seen and values[-1] < -1e-9:
                    self.penetrated = i
                    return "penetration"
                continue

            def g(tau, guard=guard):  # noqa: ANN001, ANN202
                return guard.value(flow.step(step.t0, step.q0, step.v0, step.a0, tau, self.rtol, self.atol)[0].q1)

            tau = self._root(g, *bracket, values[0], h)
            if tau is not None and (best is None or tau < best[0]):
                best = (tau, "impact", i)
        if flow.contacts and len(forces1) and not np.isnan(forces1).all():
            # normal forces at the ends and mid-step (one dynamics call on the dense output), so that a
            # force dipping below zero and back within one step still releases its contact
            forces_mid = flow.normal_forces(step.t0 + 0.5 * h, q_mid, v_mid)
            for j, (f0, fm, f1) in enumerate(zip(forces0, forces_mid, forces1, strict=True)):
                if math.isnan(f0) or min(f0, fm, f1) > 0.0:
                    continue
                if f0 <= 0.0:  # pulling already where the step starts: release at once
                    best = (0.0, "lift-off", j) if best is None or best[0] > 0.0 else best
                    continue

                def g(tau, j=j):  # noqa: ANN001, ANN202
                    s = flow.step(step.t0, step.q0, step.v0, step.a0, tau, self.rtol, self.atol)[0]
                    return flow.normal_forces(s.t1, s.q1, s.v1)[j]

                tau = self._root(g, 0.0, 0.5 * h if fm <= 0.0 else h, f0, h)
                if tau is not None and (best is None or tau < best[0]):
                    best = (tau, "lift-off", j)
        return best

    def _root(self, g: Callable[[float], float], lo: float, hi: float, g0: float, h: float) -> float | None:
        """The first crossing of g from >= 0 to < 0 in [0, h] near [lo, hi], on re-integrated steps, or None.

        The bracket comes from the dense output; the re-integrated g decides. Where the
        two disagree the bracket moves to [0, lo] or [hi, h]. ``g0`` is g at the step start.
        """
        g_lo = g(lo) if lo > 0.0 else g0
        if g_lo < 0.0:  # already crossed before lo
            if g0 < 0.0:
                return 0.0
            lo, hi, g_lo = 0.0, lo, g0
        elif g(hi) >= 0.0:
            if hi >= h or g(h) >= 0.0:
                return None
            lo, hi = hi, h
            g_lo = g(lo)
        if g_lo <= 0.0:
            return lo
        tau = brentq(g, lo, hi, xtol=self.event_tol, rtol=4 * np.finfo(float).eps, maxiter=200)
        g_tau = g(tau)
        if abs(g_tau) > 1e-6 * (1.0 + abs(g0)):  # converged onto a jump of g (a wrapped angle), not a zero
            return None
        return tau if g_tau < 0.0 else min(hi, tau + self.event_tol)

    def _impact(self, i: int, t: float, q: np.ndarray, v: np.ndarray) -> SimulationResult | None:
        """Apply reset i at (t, q, v-), then every guard struck at the same instant, in turn.

        A guard on S (|h| <= 1e-9) that the new velocity approaches fires next, even one that
        already fired at this instant (sequential impacts in a corner); a velocity that leaves
        it does not, so a reset never re-fires its own guard. At most ``_MAX_PER_INSTANT`` impacts.
        """
        pending, v_now, count = [i], v, 0
        while pending:
            count += 1
            if count > _MAX_PER_INSTANT:
                return self._result("failure", f"impacts at t = {t:.9g} s do not settle after {_MAX_PER_INSTANT} "
                                    "sequential resets")
            j = pending.pop(0)
            r = self.resets[j]
            dh = r.guard.gradient(q)
            rate = float(dh @ v_now)
            scale = float(np.linalg.norm(dh)) * float(np.linalg.norm(v_now)) + 1e-300
            if abs(rate) <= self.grazing_tol * scale:
                return self._result("grazing", f"grazing contact with {r.guard.name!r} at t = {t:.9g} s "
                                    f"(dh v = {rate:.2e}): not bounced")
            out = r.impact_map(self.flow.contacts).apply(q, v_now)
            self.armed[j] = False
            self.fire_times.setdefault(j, []).append(t)
            self._log("impact", r.guard.name, t, q, v_now, out.v_plus, out.impulse)
            if (r.add and r.restitution == 0.0) or r.remove:  # a rebounding strike does not pin the frame
                self.flow.set_contacts(r.contacts_after(self.flow.contacts) if r.restitution == 0.0
                                       else [c for c in self.flow.contacts if c.frame not in set(r.remove)], q)
            v_now = out.v_plus
            frames = tuple(c.frame for c in self.flow.contacts)
            for k, other in enumerate(self.resets):  # simultaneous strikes: on S and approaching
                if k in pending or not other.enabled(q, frames) or abs(other.guard.value(q)) > 1e-9:
                    continue
                dh_k = other.guard.gradient(q)
                scale_k = float(np.linalg.norm(dh_k)) * float(np.linalg.norm(v_now))
                if float(dh_k @ v_now) < -self.grazing_tol * scale_k:
                    pending.append(k)
            self.last_fired = j
        q2, v2 = self.flow.project(q, v_now)
        self._record(t, q2, v2)  # the row before holds the state just before the impact
        return None

    def _log(self, kind, name, t, q, v_minus, v_plus, impulse) -> None:  # noqa: ANN001
        b = self.bundle
        if b is None:
            jm = jp = am = ap = np.zeros(0)
        else:
            jm, jp = b.momentum(q, v_minus), b.momentum(q, v_plus)
            am, ap = b.connection(q, v_minus), b.connection(q, v_plus)
        self.events.append(ImpactEvent(t, kind, name, q.copy(), v_minus.copy(), np.array(v_plus), impulse,
                                       jm, jp, am, ap))

    def _zeno(self, i: int, window: int) -> float | None:
        """Accumulation time if the last impacts on guard i shrink geometrically, else None."""
        times = self.fire_times.get(i, [])
        if len(times) < window + 1:
            return None
        gaps = np.diff(times[-(window + 1):])
        if gaps[-1] <= 0.0:
            return times[-1]
        ratios = gaps[1:] / gaps[:-1]
        r = float(ratios[-1])
        if not (0.0 < r < 1.0) or np.ptp(ratios) > 1e-3 * max(r, 1e-300):
            return None
        remaining = gaps[-1] * r / (1.0 - r)
        if remaining > 1e-3 * max(1.0, times[-1]):
            return None
        return times[-1] + remaining
