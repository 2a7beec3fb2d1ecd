"""What happens when a guard is reached: the impact map, the contacts made and released, when it may fire."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.contacts import Contact
from bundleimpact.hybrid.guards import Guard
from bundleimpact.hybrid.impacts import ContactImpact, ElasticImpact, ImpactMap


@dataclass
class Reset:
    """What happens when a guard is reached.

    Whether the frames of ``add`` are pinned is decided by the impact map alone
    (its ``pinned_frames``): a plastic `ContactImpact` pins them, a rebounding one
    (restitution > 0) does not, and its rebound is kept.

    Attributes:
        guard: The surface h(q) = 0, reached from h > 0.
        impact: The impact map. By default: when contacts are added, a foot strike that
            `bundleimpact.hybrid.simulate` solves with complementarity, together with every
            other strike at that instant and the contacts active through it (not in ``remove``):
            one impulse problem in which a planted contact is pushed or released, never pulled
            (`bundleimpact.hybrid.complementarity.solve_impulses`; `impact_map` gives the
            `ContactImpact` that holds them all); otherwise the elastic corner-condition map of
            ``guard``. An explicit map holds the active contacts (one impulse problem).
        add: Contacts made at the impact (a foot strike), anchored where they are; with a
            restitution above 0 the frame rebounds and no contact is made. An explicit
            ``impact`` must then be a `ContactImpact` over these frames.
        remove: Frames whose contacts are released at the impact (the old stance foot).
        restitution: Restitution of the default contact impact (an explicit impact carries its own).
        when: Optional predicate (q, active contact frames) -> bool: the guard only
            fires while it holds (a swing foot ahead of the stance foot, say).
        terminal: Stop the simulation after this reset.
        modes: Optional predicate (active contact frames) -> bool: the discrete modes (contact sets) in which
            the guard can fire at all, whatever q; asked once per contact set (`live`), so the guard and ``when``
            are not evaluated at every step of a mode where it never fires (a rimless wheel's far spokes).

    Raises:
        InvalidInputError: a field of the wrong type, a restitution outside [0, 1] or given beside an
            explicit impact, or ``add`` with an impact map that cannot pin those frames.
    """

    guard: Guard
    impact: ImpactMap | None = None
    add: Sequence[Contact] = ()
    remove: Sequence[str] = ()
    restitution: float = 0.0
    when: Callable[[np.ndarray, tuple[str, ...]], bool] | None = None
    terminal: bool = False
    modes: Callable[[tuple[str, ...]], bool] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.guard, Guard):
            raise InvalidInputError(f"Reset needs a Guard, got {type(self.guard).__name__}")
        robot = self.guard.robot
        if self.impact is not None and not (isinstance(self.impact, ImpactMap) and self.impact.robot is robot):
            raise InvalidInputError(f"impact must be an ImpactMap of {robot.name}, got {self.impact!r}")
        if isinstance(self.add, Contact):
            self.add = (self.add,)
        if isinstance(self.add, str | bytes) or not isinstance(self.add, Iterable):
            raise InvalidInputError(f"add must be a list of Contacts of {robot.name}, got {type(self.add).__name__}")
        self.add = tuple(self.add)
        if any(not isinstance(c, Contact) or c.robot is not robot for c in self.add):
            raise InvalidInputError(f"add must be Contacts of {robot.name}, got {list(self.add)!r}")
        if isinstance(self.remove, bytes) or not isinstance(self.remove, str | Iterable):
            raise InvalidInputError(f"remove must be a frame name or a list of them, got {type(self.remove).__name__}")
        self.remove = (self.remove,) if isinstance(self.remove, str) else tuple(self.remove)
        for f in self.remove:
            if not isinstance(f, str):
                raise InvalidInputError(f"remove must be frame names, got {f!r}")
            robot.frame_id(f)
        self.restitution = inputs.real(self.restitution, "restitution", low=0.0, high=1.0)
        if self.when is not None and not callable(self.when):
            raise InvalidInputError(f"when must be a callable (q, frames) -> bool, got {self.when!r}")
        self.terminal = inputs.flag(self.terminal, "terminal")
        if self.modes is not None and not callable(self.modes):
            raise InvalidInputError(f"modes must be a callable (frames) -> bool, got {self.modes!r}")
        self._live: dict[tuple[str, ...], bool] = {}
        if self.impact is not None and self.restitution != 0.0:
            raise InvalidInputError("restitution configures the default impact only: give it to the impact map "
                                    f"({self.impact!r}) instead")
        if self.impact is not None and self.add:
            frames = [c.frame for c in self.add]
            if not isinstance(self.impact, ContactImpact) or not set(frames) <= set(self.impact.frames):
                raise InvalidInputError(f"add={frames} needs a ContactImpact over those frames (it decides whether "
                                        f"they are pinned), got {self.impact!r}")
        strike_on_surface = self.impact is None and bool(self.add) and all(  # hybrid/moving_contacts.py: a strike
            getattr(c, "moving", False) for c in self.add)  # making contacts on the moving surface
        if self.guard.moving and not strike_on_surface and (self.add or self.remove or not (
                self.impact is None or getattr(self.impact, "guard", None) is self.guard
                and getattr(self.impact, "moving", False))):
            raise InvalidInputError(f"a moving guard ({self.guard.name!r}) takes its own SurfaceImpact "
                                    "(guard.impact(e)) and makes or releases no contacts, or strikes with "
                                    "MovingContacts")
        if self.impact is None and not self.add:
            self.impact = self.guard.impact() if self.guard.moving else ElasticImpact(self.guard)  # type: ignore
        self._impacts: dict[tuple[str, ...], ContactImpact] = {}
        self._add_frames = tuple(c.frame for c in self.add)

    def made(self, frames: tuple[str, ...]) -> bool:
        """Whether the contacts this reset makes are all made already (then it cannot fire, whatever q)."""
        if not self._add_frames:
            return False
        for f in self._add_frames:  # a for-else, not all(<generator>): called for every reset at every step
            if f not in frames:
                return False
        return True

    def live(self, frames: tuple[str, ...]) -> bool:
        """Whether the guard can fire at all with the contacts of ``frames`` made: the contacts it would make are
        not all made, and ``modes`` holds (kept per contact set)."""
        kept = self._live.get(frames)
        if kept is None:
            if len(self._live) >= 64:
                self._live.clear()
            kept = self._live[frames] = not self.made(frames) and (self.modes is None or bool(self.modes(frames)))
        return kept

    def enabled(self, q: np.ndarray, frames: tuple[str, ...]) -> bool:
        """Whether the guard can fire: it is `live` in this contact set and ``when`` holds."""
        return self.live(frames) and (self.when is None or bool(self.when(q, frames)))

    def held(self, active: Sequence[Contact]) -> list[Contact]:
        """The active contacts kept through the impact (not released by it)."""
        return [c for c in active if c.frame not in self.remove]

    def impact_map(self, active: Sequence[Contact]) -> ImpactMap:
        """The impact map to apply with ``active`` contacts before the reset."""
        if self.impact is not None:
            return self.impact
        added = {c.frame for c in self.add}
        after = [c for c in self.held(active) if c.frame not in added] + list(self.add)
        key = tuple(c.frame for c in after)
        if key not in self._impacts:
            self._impacts[key] = ContactImpact(self.guard.robot, after, restitution=self.restitution)
        return self._impacts[key]

    def contacts_after(self, active: Sequence[Contact], impact: ImpactMap) -> list[Contact]:
        """The contact set after ``impact`` (the map applied): the held contacts, and those of ``add`` it pinned."""
        added = [c for c in self.add if c.frame in impact.pinned_frames]
        frames = {c.frame for c in added}
        return [c for c in self.held(active) if c.frame not in frames] + added
