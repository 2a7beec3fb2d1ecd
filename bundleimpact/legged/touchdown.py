r"""The touchdown report: what every foot strike and lift-off of a run does to the bundle's momentum and connection.

For the events of a `SimulationResult` (strikes at one instant are one row, lift-offs at one instant
another), with M the mass matrix at the event, :math:`\Xi` the bundle's generators and
:math:`\Lambda_c` the impulse of contact c (world axes, at the contact frame's origin :math:`p_c`):

- the kinetic energy lost :math:`\tfrac12 v^{-T} M v^- - \tfrac12 v^{+T} M v^+` [J];
- the jump of the momentum map :math:`\Delta J = \Xi^T M (v^+ - v^-)` and of the connection
  :math:`\Delta\mathcal A`;
- the impulse's wrench at the world origin :math:`W = \sum_c [\Lambda_c; p_c \times \Lambda_c]` (a flat
  contact adds its torque impulse), and the momentum jump it predicts, :math:`B^T W` for a free-flyer
  group of twist basis B (else :math:`\Xi^T J^T \Lambda`); ``momentum_residual`` is
  :math:`|\Delta J - B^T W|` (for se(2) on flat ground: the horizontal momentum jumps by the tangential
  impulse, its yaw by the impulse's moment about z);
- the paper's verdicts of each struck foot's guard for a sticking strike of that foot
  (`bundleimpact.classify`: vertical, horizontal, connection preserved / reversed / changed) and how
  close the measured connection jump comes to the prediction: ``prediction_residual`` is
  :math:`|\Delta\mathcal A| / s` when preserved is predicted (should be ~0),
  :math:`|\mathcal A^+ + \mathcal A^-| / s` when reversed, and the measured :math:`|\Delta\mathcal A| / s`
  when changed (no prediction), with :math:`s = \max(|\mathcal A^-|, |\mathcal A^+|)`. A lift-off keeps the velocity, so
  its jumps are zero ("continuous").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from bundleimpact.bundle import Bundle
from bundleimpact.classify import Classification, classify
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.impacts import ContactImpact
from bundleimpact.hybrid.resets import Reset
from bundleimpact.hybrid.results import EventKind, ImpactEvent, SimulationResult
from bundleimpact.tolerances import TIME_TOL

__all__ = ["Touchdown", "TouchdownReport", "touchdown_report"]

_SAMPLES = 3
"""Points of each guard `classify` samples for the verdicts (the verdicts are exact on vertical guards)."""


@dataclass(frozen=True)
class Touchdown:
    """One row of the report: the strikes (or the lift-offs) at one instant.

    Attributes:
        time: Event time [s].
        kind: "strike" or "lift-off".
        feet: The frames struck (made) or released.
        impulses: Impulse of each contact of the impact problem (struck and resting), [linear; angular] (6,)
            in world axes at the frame's origin [N s], [N m s] (`ImpactEvent.impulse_of`); empty for a lift-off.
        energy_lost: Kinetic energy lost [J] (>= 0 for a physical strike).
        momentum_jump: J(v+) - J(v-) of the bundle's group (k,).
        connection_jump: A(v+) - A(v-) (k,).
        wrench: The impulses' wrench at the world origin [lin; ang] (6,) [N s], [N m s].
        predicted_momentum_jump: The jump that wrench gives the group's momentum (k,).
        momentum_residual: |momentum_jump - predicted_momentum_jump| (the momentum's unit).
        verdicts: Per struck foot: {"vertical", "horizontal", "connection"} of its guard (empty for lift-offs).
        predicted: "preserved", "reversed", "changed" (all feet's verdicts combined) or "continuous".
        prediction_residual: How far the measured connection jump is from the prediction (see the module).
    """

    time: float
    kind: str
    feet: tuple[str, ...]
    impulses: dict[str, np.ndarray]
    energy_lost: float
    momentum_jump: np.ndarray
    connection_jump: np.ndarray
    wrench: np.ndarray
    predicted_momentum_jump: np.ndarray
    momentum_residual: float
    verdicts: dict[str, dict[str, object]]
    predicted: str
    prediction_residual: float

    def as_dict(self) -> dict:
        """The row as plain Python types (for JSON)."""
        return {"time": self.time, "kind": self.kind, "feet": list(self.feet),
                "impulses": {k: v.tolist() for k, v in self.impulses.items()}, "energy_lost": self.energy_lost,
                "momentum_jump": self.momentum_jump.tolist(), "connection_jump": self.connection_jump.tolist(),
                "wrench": self.wrench.tolist(), "predicted_momentum_jump": self.predicted_momentum_jump.tolist(),
                "momentum_residual": self.momentum_residual, "verdicts": self.verdicts,
                "predicted": self.predicted, "prediction_residual": _json(self.prediction_residual)}


@dataclass(frozen=True)
class TouchdownReport:
    """Every strike and lift-off of a run, in time order (`touchdown_report`).

    Attributes:
        robot: The robot's name.
        group: The group's generator names.
        rows: The `Touchdown` rows.
        status: The run's status.
    """

    robot: str
    group: tuple[str, ...]
    rows: tuple[Touchdown, ...]
    status: str
    classifications: dict[str, Classification] = field(default_factory=dict, repr=False)

    def touchdowns(self, foot: str) -> int:
        """Number of strikes of ``foot``."""
        return sum(foot in r.feet for r in self.rows if r.kind == "strike")

    def lift_offs(self, foot: str) -> int:
        """Number of lift-offs of ``foot``."""
        return sum(foot in r.feet for r in self.rows if r.kind == "lift-off")

    def as_dict(self) -> dict:
        """The report as plain Python types (for JSON)."""
        return {"robot": self.robot, "group": list(self.group), "status": self.status,
                "rows": [r.as_dict() for r in self.rows]}

    def __str__(self) -> str:
        width = max([24] + [len(",".join(r.feet)) for r in self.rows])  # every foot named, none cut
        head = (f"{'t [s]':>9}  {'event':<8} {'feet':<{width}} {'|impulse| [N s]':>15} {'dE [J]':>9} "
                f"{'|dJ|':>9} {'|dJ-BtW|':>9} {'|dA|':>9}  {'predicted':<10} {'residual':>9}")
        lines = [f"{self.robot}: {len(self.rows)} events, group ({', '.join(self.group)}), run {self.status}",
                 head, "-" * len(head)]
        for r in self.rows:
            total = float(np.linalg.norm(r.wrench[:3]))
            lines.append(f"{r.time:9.5f}  {r.kind:<8} {','.join(r.feet):<{width}} {total:15.4g} {r.energy_lost:9.3g} "
                         f"{np.linalg.norm(r.momentum_jump):9.3g} {r.momentum_residual:9.2g} "
                         f"{np.linalg.norm(r.connection_jump):9.3g}  {r.predicted:<10} {r.prediction_residual:9.2g}")
        if any(r.kind == "strike" for r in self.rows):
            lines += ["predicted: the paper's verdict on the connection for each struck foot's guard under a sticking "
                      "strike (an elastic impact on the same guard may be classified otherwise);",
                      "residual: |dA|/s where preserved is predicted (~0), |A+ + A-|/s where reversed (~0), and where "
                      "changed the relative jump |dA|/s (no value to meet); s = max(|A-|, |A+|)"]
        return "\n".join(lines)


def _json(x: float) -> float | None:
    return None if not math.isfinite(x) else x


def touchdown_report(result: SimulationResult, bundle: Bundle, guards: Sequence[Guard | Reset] = ()) -> TouchdownReport:
    """The report on every strike and lift-off of ``result``.

    Args:
        result: The run (its events carry the contact impulses and the states before and after).
        bundle: A bundle of the run's robot: the group whose momentum and connection are followed.
        guards: The ``guards`` given to `bundleimpact.simulate`, in order (the events point at them by
            index): they give each strike's feet and the verdicts. Without them a strike's feet are its
            guards' names and it has no verdicts.

    Returns:
        The `TouchdownReport`.

    Raises:
        InvalidInputError: not a SimulationResult, a bundle of another robot, guards that are not the run's.
    """
    if not isinstance(result, SimulationResult):
        raise InvalidInputError(f"touchdown_report needs a SimulationResult, got {type(result).__name__}")
    if not isinstance(bundle, Bundle) or bundle.robot is not result.robot:
        raise InvalidInputError(f"bundle must be a Bundle of the run's robot ({result.robot.name}), got {bundle!r}")
    if isinstance(guards, Guard | Reset) or not isinstance(guards, Sequence) or \
            not all(isinstance(g, Guard | Reset) and g.robot is result.robot if isinstance(g, Guard)
                    else isinstance(g, Reset) and g.guard.robot is result.robot for g in guards):
        raise InvalidInputError(f"guards must be the run's list of Guards or Resets of {result.robot.name}")
    resets = [g if isinstance(g, Reset) else Reset(g) for g in guards]
    for e in result.impacts if resets else ():
        indices = e.guard_indices or (e.guard_index,)
        if not all(0 <= k < len(resets) for k in indices):
            raise InvalidInputError(f"guards are not the run's: an impact points at guards {list(indices)} of "
                                    f"{len(resets)}")
        names = " + ".join(resets[k].guard.name for k in indices)
        if names != e.name:
            raise InvalidInputError(f"guards are not the run's (or not in its order): guards {list(indices)} are "
                                    f"{names!r}, the impact's {e.name!r}")
    return _Builder(result, bundle, resets).report()


class _Builder:
    """Walks the events and makes the rows."""

    def __init__(self, result: SimulationResult, bundle: Bundle, resets: list[Reset]) -> None:
        self.result, self.bundle, self.resets = result, bundle, resets
        self.robot = result.robot
        self.model, self.data = self.robot.model, self.robot.model.createData()
        self.verdicts: dict[str, Classification] = {}

    def report(self) -> TouchdownReport:
        rows, events = [], [e for e in self.result.events if e.kind in (EventKind.IMPACT, EventKind.LIFT_OFF)]
        i = 0
        while i < len(events):
            j = i + 1
            slack = TIME_TOL * max(1.0, abs(events[i].time))
            while j < len(events) and events[j].kind is events[i].kind and events[j].time - events[i].time <= slack:
                j += 1
            rows.append(self._row(events[i:j]))
            i = j
        return TouchdownReport(self.robot.name, self.bundle.group.names, tuple(rows), str(self.result.status),
                               dict(self.verdicts))

    def _row(self, group: list[ImpactEvent]) -> Touchdown:
        first, last = group[0], group[-1]
        q, vm, vp = first.q, first.v_minus, last.v_plus
        M = self.robot.mass_matrix(q)
        b = self.bundle
        dJ, dA = b.momentum(q, vp) - b.momentum(q, vm), b.connection(q, vp) - b.connection(q, vm)
        a_minus, a_plus = b.connection(q, vm), b.connection(q, vp)
        scale = max(float(np.linalg.norm(a_minus)), float(np.linalg.norm(a_plus)))
        wrench = np.zeros(6)
        if first.kind is EventKind.LIFT_OFF:
            feet = tuple(f for e in group for f in (e.released or tuple(e.name.split("+"))))
            return Touchdown(first.time, "lift-off", feet, {}, 0.0, dJ, dA, wrench, np.zeros(b.dim),
                             float(np.linalg.norm(dJ)), {}, "continuous", _ratio(float(np.linalg.norm(dA)), scale))
        impulses: dict[str, np.ndarray] = {}
        feet: list[str] = []
        verdicts: dict[str, dict[str, object]] = {}
        for e in group:
            for frame in e.contact_frames if len(e.contact_impulses) else ():
                lam = e.impulse_of(frame)
                impulses[frame] = impulses.get(frame, np.zeros(6)) + lam
                wrench += self._wrench(frame, e.q, lam)
            for k in e.guard_indices or (e.guard_index,):
                if not self.resets:
                    feet.extend(n for n in e.name.split(" + ") if n not in feet)
                    continue
                r = self.resets[k]
                made = [c.frame for c in r.add] or [r.guard.name]
                feet.extend(f for f in made if f not in feet)
                for f in made:
                    verdicts[f] = self._verdict(r)
        if impulses and b.group.is_free_flyer:
            predicted_jump = b.group.base_basis.T @ wrench
        else:  # plain guards, or a group that shifts joints: the generalized impulse M dv along the generators
            predicted_jump = b.generators(q).T @ (M @ (vp - vm))
        kinds = {v["connection"] for v in verdicts.values()}
        predicted = kinds.pop() if len(kinds) == 1 else ("changed" if kinds else "unknown")
        if predicted == "reversed":
            residual = _ratio(float(np.linalg.norm(a_plus + a_minus)), scale)
        else:
            residual = _ratio(float(np.linalg.norm(dA)), scale)
        lost = 0.5 * float(vm @ M @ vm) - 0.5 * float(vp @ M @ vp)
        return Touchdown(first.time, "strike", tuple(feet), impulses, lost, dJ, dA, wrench, predicted_jump,
                         float(np.linalg.norm(dJ - predicted_jump)), verdicts, predicted, residual)

    def _wrench(self, frame: str, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """[f; p x f + torque] at the world origin of an impulse lam = [f; torque] (6,) at ``frame``'s origin."""
        pin.framesForwardKinematics(self.model, self.data, q)
        p = self.data.oMf[self.robot.frame_id(frame)].translation
        return np.concatenate([lam[:3], np.cross(p, lam[:3]) + lam[3:]])

    def _verdict(self, r: Reset) -> dict[str, object]:
        name = r.guard.name
        if name not in self.verdicts:
            impact = ContactImpact(self.robot, list(r.add)) if r.add else r.impact
            self.verdicts[name] = classify(self.bundle, r.guard, impact=impact, samples=_SAMPLES,
                                           orbit_samples=_SAMPLES)
        c = self.verdicts[name]
        return {"guard": name, "vertical": c.vertical, "horizontal": c.horizontal, "connection": c.connection}


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else (0.0 if a == 0 else math.inf)
