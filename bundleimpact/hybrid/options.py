"""The options of a hybrid simulation: integrator tolerances, caps, event and grazing tolerances, in one object.

Like diffrax's step-size controller, one frozen, validated value is built once
and passed down through `bundleimpact.hybrid.simulate`, `bundleimpact.gait.walker.Walker`,
`bundleimpact.find_limit_cycle` and `bundleimpact.slope_sweep`; the keyword
arguments of those functions (``rtol=``, ``max_impacts=``, ...) are shorthands
that replace single fields (`SimulationOptions.replace`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._flow import METHODS
from bundleimpact.hybrid._kernels import BACKENDS, resolve_backend
from bundleimpact.tolerances import (
    EVENT_TOL,
    EVENT_TOL_DEFAULT_MAX,
    EVENT_TOL_MAX,
    EVENT_TOL_SCALE,
    GAIT_TOL,
    GRAZING_TOL,
    INTEGRATOR_TOL,
    INTEGRATOR_TOL_MAX,
    INTEGRATOR_TOL_MIN,
)


@dataclass(frozen=True, kw_only=True)
class SimulationOptions:
    r"""How a hybrid run is integrated, how its events are located and when it stops.

    Attributes:
        rtol: Relative tolerance of the Dormand-Prince error control, in
            [INTEGRATOR_TOL_MIN, INTEGRATOR_TOL_MAX] = [1e-14, 1e-3]: looser, the error
            estimate no longer bounds the error (rtol = 10 once gave a cart 90 m from
            where its conserved momentum allows).
        atol: Absolute tolerance, in the state's units ([m], [rad], [m/s], [rad/s]),
            in the same range.
        max_step: Largest step [s] (> 0, may be inf).
        max_steps: Cap on integrator steps, accepted or rejected (>= 1).
        max_impacts: Cap on impacts (>= 0): the run stops at the first impact beyond
            it, before applying it (the last row is the state just before).
        event_tol: Time tolerance [s] of event location, in (0, 1e-6]: an event is
            placed within 2 event_tol after the crossing, then projected onto its guard. None (the
            default) ties it to the accuracy asked for, as Drake isolates its witness functions:
            :math:`\min(10^{-9}, \max(10^{-12}, 10^{-2}\,\mathrm{rtol}\cdot 1\,\mathrm{s}))` (`default_event_tol`;
            1e-12 at the default and gait tolerances), and follows rtol through `replace`.
        grazing_tol: In [0, 1): an impact with :math:`|dh\,v| \le` grazing_tol
            :math:`|dh|\,|v|` is grazing (not bounced).
        zeno_window: Impacts on one guard whose intervals shrink geometrically
            before the run is declared Zeno (>= 3: two ratios to compare).
        method: The embedded Runge-Kutta pair: "RK45" (Dormand-Prince 5(4), 6 dynamics calls a
            step) or "DOP853" (Dormand-Prince 8(5,3), 12 a step, far longer steps at tight
            tolerances: the better choice below rtol ~ 1e-9).
        backend: The arithmetic of each step around its dynamics calls (error norm, dense output, and a
            pinned stance's KKT solve):
            "python" (numpy, the reference and the default), "numba" (compiled; the ``fast`` extra,
            ``pip install 'bundleimpact[fast]'``) or "auto" (numba where installed). Both agree to rounding,
            so the step sizes differ at ~1e-8 relative (the error estimate is a difference of stages) and a
            decision taken at an exact zero can fall either way: a contact a controller unloads to 0 +- 1e-15 N
            lifts off at the first sample or at a later one.
    """

    rtol: float = INTEGRATOR_TOL
    atol: float = INTEGRATOR_TOL
    max_step: float = math.inf
    max_steps: int = 200_000
    max_impacts: int = 1_000
    event_tol: float | None = None
    grazing_tol: float = GRAZING_TOL
    zeno_window: int = 6
    method: str = "RK45"
    backend: str = "python"
    _derived: bool = dataclasses.field(default=False, init=False, repr=False, compare=False)  # event_tol from rtol

    def __post_init__(self) -> None:
        object.__setattr__(self, "_derived", self.event_tol is None)
        if self.event_tol is None:
            object.__setattr__(self, "event_tol", default_event_tol(
                inputs.real(self.rtol, "rtol", low=INTEGRATOR_TOL_MIN, high=INTEGRATOR_TOL_MAX)))
        checked = {
            "rtol": inputs.real(self.rtol, "rtol", low=INTEGRATOR_TOL_MIN, high=INTEGRATOR_TOL_MAX),
            "atol": inputs.real(self.atol, "atol", low=INTEGRATOR_TOL_MIN, high=INTEGRATOR_TOL_MAX),
            "max_step": inputs.positive(self.max_step, "max_step", finite=False),
            "max_steps": inputs.count(self.max_steps, "max_steps"),
            "max_impacts": inputs.count(self.max_impacts, "max_impacts", minimum=0),
            "event_tol": inputs.real(self.event_tol, "event_tol", low=0.0, low_open=True, high=EVENT_TOL_MAX),
            "grazing_tol": inputs.real(self.grazing_tol, "grazing_tol", low=0.0, high=1.0, high_open=True),
            "zeno_window": inputs.count(self.zeno_window, "zeno_window", minimum=3),
            "method": inputs.choice(self.method, METHODS, "integration method"),
            "backend": inputs.choice(self.backend, BACKENDS, "arithmetic backend"),
        }
        resolve_backend(str(checked["backend"]))  # "numba" without numba: refused here, naming the extra
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def replace(self, **changes: Any) -> SimulationOptions:
        """A copy with the given fields changed (None values are ignored: unset shorthands), validated again.

        Raises:
            InvalidInputError: an unknown field, or a value out of its range.
        """
        changes = {k: v for k, v in changes.items() if v is not None}
        fields = [f.name for f in dataclasses.fields(self) if f.init]
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise InvalidInputError(f"unknown simulation options {unknown}; valid: {fields}")
        if not changes:
            return self
        if self._derived and "event_tol" not in changes:  # a default event_tol follows the new rtol
            changes["event_tol"] = None
        return dataclasses.replace(self, **changes)


def default_event_tol(rtol: float) -> float:
    """The event tolerance [s] of a run at relative tolerance ``rtol`` where none is given:
    min(EVENT_TOL_DEFAULT_MAX, max(EVENT_TOL, EVENT_TOL_SCALE rtol 1 s)) (`SimulationOptions.event_tol`)."""
    return min(EVENT_TOL_DEFAULT_MAX, max(EVENT_TOL, EVENT_TOL_SCALE * rtol))


GAIT_OPTIONS = SimulationOptions(rtol=GAIT_TOL, atol=GAIT_TOL)
"""The default options of walkers, gait searches and sweeps (tighter: Newton differences the return map)."""


def resolve(options: SimulationOptions | None, default: SimulationOptions, **shorthands: Any) -> SimulationOptions:
    """``options`` (or ``default``) with the shorthand keyword arguments that were given (not None) applied.

    Raises:
        InvalidInputError: ``options`` is not a `SimulationOptions`, or a shorthand is out of range.
    """
    if options is None:
        options = default
    elif not isinstance(options, SimulationOptions):
        raise InvalidInputError(f"options must be a SimulationOptions, got {type(options).__name__}")
    return options.replace(**shorthands)
