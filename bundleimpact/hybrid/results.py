"""What a hybrid run returns: its status, its events (impacts and lift-offs) and its trajectory with dense output."""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from bundleimpact._inputs import array, positive
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._flow import Step
from bundleimpact.robot import Robot
from bundleimpact.tolerances import TIME_TOL


class Status(str, Enum):
    """Why a run stopped. A `str`: ``run.status == "finished"`` and JSON keep working."""

    FINISHED = "finished"
    """t_final, or a terminal guard, was reached."""
    IMPACT_CAP = "impact_cap"
    """An impact beyond ``max_impacts`` was reached (and not applied)."""
    STEP_CAP = "step_cap"
    """``max_steps`` integrator steps were taken."""
    ZENO = "zeno"
    """Impact times accumulate; ``zeno_time`` estimates the accumulation point."""
    GRAZING = "grazing"
    """An impact with dh v ~ 0, or a state pushed into the guard it just left (a resting contact)."""
    FAILURE = "failure"
    """A non-finite state, a step size underflow, or impacts that do not settle."""
    SLIPPING = "slipping"
    """A contact's friction cannot be continued (the message names the contact and ``|f_t| / (mu f_n)``): a flat
    contact (a sole) whose force or impulse leaves its cone (sliding soles are not modelled), Painlevé's case (no
    stick, slide or release mode is consistent), or friction modes that do not settle at one instant. Point and
    planar contacts slide (`EventKind.SLIP`, `EventKind.STICK`)."""

    def __str__(self) -> str:
        return self.value


class EventKind(str, Enum):
    """What an `ImpactEvent` is. A `str`: ``event.kind == "impact"`` keeps working."""

    IMPACT = "impact"
    """A reset on a guard (an impact map applied)."""
    LIFT_OFF = "lift-off"
    """A unilateral contact released where its normal force reached zero."""
    SLIP = "slip"
    """A held contact starts to slide (its force reached the friction cone's edge), or slides on in a new
    direction after its slip stopped with the sticking force outside the cone; ``contact_frames`` names it."""
    STICK = "stick"
    """A sliding contact sticks (its slip speed reached zero with the sticking force inside the cone)."""

    def __str__(self) -> str:
        return self.value


def _enum(kind: type[Enum], value: object, what: str):  # noqa: ANN202
    """``kind(value)``, refusing an unknown value in one line that lists the valid ones."""
    try:
        return kind(value)
    except ValueError:
        raise InvalidInputError(f"{what} must be one of {[m.value for m in kind]}, got {value!r}") from None


@dataclass(frozen=True)
class ImpactEvent:
    """One reset (an impact) or a lift-off.

    Attributes:
        time: Event time [s].
        kind: `EventKind.IMPACT`, `EventKind.LIFT_OFF`, `EventKind.SLIP` or `EventKind.STICK` (equal to
            "impact" / "lift-off" / "slip" / "stick").
        name: The guard's (or the released contact's frame) name, for reports: names round
            numbers and can collide, so find the guard by ``guard_index``.
        q: Configuration at the event.
        v_minus: Velocity just before.
        v_plus: Velocity just after.
        impulse: The impact's impulses (empty for a lift-off).
        momentum_minus / momentum_plus: The bundle's momentum map before / after (empty without a bundle).
        connection_minus / connection_plus: The bundle's connection before / after.
        guard_index: For an impact, the index of its guard in the ``guards`` given to
            `bundleimpact.hybrid.simulate` (the first one of a simultaneous strike); -1 for a lift-off.
        guard_indices: Every guard struck in this one impact problem (a simultaneous strike), or ().
        contact_frames: The contacts of the impact problem (struck, then resting), those released at a
            lift-off, or at a stick the contact that sticks, then the others held there (the plastic impulse that
            takes the located stop's residual slip out acts on all of them); for each, 6 entries of
            ``contact_impulses``.
        contact_impulses: Per contact of ``contact_frames``, the impulse [N s] (a wrench impulse [N s, N m s]
            for a flat contact) the world applied, as [linear; angular] in world axes at the frame's origin,
            flattened (6 k,); zeros for a contact the complementarity released, and for a stick decided at a
            strike (the strike's impulse is on its impact event). Empty for a lift-off, a slip and impacts on
            plain guards.
        released: Contacts released at this event: by the impact's complementarity (an impulse that would
            pull), or at a lift-off (a normal force reaching zero, with the acceleration complementarity).
        energy_lost: Kinetic energy lost T(v-) - T(v+) [J] (>= 0 for a plastic strike, Moreau's impact with
            friction and a guard's corner-condition impact with e <= 1; 0 for a lift-off; Newton's restitution on
            contacts' normal rows with their tangential rows stopped can gain, where the inertia couples the
            rows: < 0 then, and the run warns, `ImpactEnergyWarning`).
    """

    time: float
    kind: EventKind
    name: str
    q: np.ndarray
    v_minus: np.ndarray
    v_plus: np.ndarray
    impulse: np.ndarray
    momentum_minus: np.ndarray
    momentum_plus: np.ndarray
    connection_minus: np.ndarray
    connection_plus: np.ndarray
    guard_index: int = -1
    guard_indices: tuple[int, ...] = ()
    contact_frames: tuple[str, ...] = ()
    contact_impulses: np.ndarray = field(default_factory=lambda: np.zeros(0))
    released: tuple[str, ...] = ()
    energy_lost: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, EventKind):
            object.__setattr__(self, "kind", _enum(EventKind, self.kind, "event kind"))
        for name in ("guard_indices", "contact_frames", "released"):  # a file gives lists
            object.__setattr__(self, name, tuple(getattr(self, name)))

    def impulse_of(self, frame: str) -> np.ndarray:
        """The (6,) [linear; angular] world-axes impulse of contact ``frame`` (see ``contact_impulses``).

        Raises:
            InvalidInputError: ``frame`` is not one of ``contact_frames`` (they are listed).
        """
        if frame not in self.contact_frames:
            raise InvalidInputError(f"no contact {frame!r} in this event; its contacts: {list(self.contact_frames)}")
        i = self.contact_frames.index(frame)
        return self.contact_impulses[6 * i : 6 * i + 6].copy()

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
        status: A `Status` (equal to "finished", "impact_cap", "step_cap", "zeno", "grazing" or "failure").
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
    status: Status
    message: str
    zeno_time: float = math.nan
    aba_calls: int = 0
    steps: list[Step] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.status, Status):
            self.status = _enum(Status, self.status, "status")

    @property
    def impacts(self) -> list[ImpactEvent]:
        """The impact events (no lift-offs)."""
        return [e for e in self.events if e.kind is EventKind.IMPACT]

    @property
    def t_final(self) -> float:
        """The time the run ended [s]."""
        return float(self.t[-1])

    def sample(self, times: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Dense output: (q (len, nq), v (len, nv)) at the given times, right-continuous at impacts.

        Args:
            times: Times [s] (n,) in [t0, t_final]; none gives arrays (0, nq), (0, nv).

        Raises:
            InvalidInputError: not a list of finite real numbers, or a time outside [t0, t_final].
        """
        grid = array(times, (None,), "times")
        starts = [s.t0 for s in self.steps]
        slack = TIME_TOL * max(1.0, abs(self.t_final), abs(float(self.t[0])))
        qs, vs = [], []
        for t in grid:
            if not (self.t[0] - slack <= t <= self.t_final + slack):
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
        model = self.robot.model
        return np.array(qs).reshape(-1, model.nq), np.array(vs).reshape(-1, model.nv)

    def resample(self, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times, q, v) on a uniform grid of ``rate`` samples per second, ends included.

        Raises:
            InvalidInputError: ``rate`` is not a positive number.
        """
        rate = positive(rate, "rate")
        n = max(2, int(math.floor((self.t_final - self.t[0]) * rate)) + 1)
        times = np.linspace(self.t[0], self.t_final, n)
        q, v = self.sample(times)
        return times, q, v
