"""The control protocol of `bundleimpact.simulate`: ``control(t, q, v)`` or ``control(t, q, v, contacts)``.

A control taking a fourth positional argument gets the tuple of the active contacts' frame names
(empty in flight); one taking three gets (t, q, v). Anything else is refused in one line before the run
(`bundleimpact.legged.control` documents the protocol).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable

import numpy as np

from bundleimpact.errors import InvalidInputError

Control = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def _positional(control: Callable) -> tuple[int, float]:
    """(required, accepted) positional parameters of ``control``; (3, 3) when Python cannot tell."""
    try:
        params = inspect.signature(control).parameters.values()
    except (TypeError, ValueError):
        return 3, 3
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = sum(p.kind in kinds and p.default is p.empty for p in params)
    accepted = math.inf if any(p.kind is p.VAR_POSITIONAL for p in params) else sum(p.kind in kinds for p in params)
    if any(p.kind is p.KEYWORD_ONLY and p.default is p.empty for p in params):
        return -1, 0  # a required keyword-only parameter: no call of the protocol fills it
    return required, accepted


def adapt(control: Callable, frames: Callable[[], tuple[str, ...]]) -> Control:
    """``control`` as tau(t, q, v): a 4-argument control gets ``frames()`` (the active contacts) as its 4th.

    Raises:
        InvalidInputError: ``control`` cannot be called as (t, q, v) nor as (t, q, v, contacts).
    """
    if with_contacts(control) is not None:
        return lambda t, q, v: control(t, q, v, frames())
    required, accepted = _positional(control)
    if required <= 3 <= accepted:
        return control
    raise InvalidInputError(f"control must take (t, q, v) or (t, q, v, contacts), got a callable of "
                            f"{_describe(required, accepted)}")


def with_contacts(control: Callable) -> Callable | None:
    """``control`` itself where `adapt` gives it the active contacts (a 4-argument control: tau(t, q, v, contacts)),
    else None (its torques are the same whatever the contacts)."""
    required, accepted = _positional(control)
    return control if required <= 4 <= accepted else None


def _describe(required: int, accepted: float) -> str:
    if required < 0:
        return "a required keyword-only parameter"
    return f"{required} required positional parameter{'s' if required != 1 else ''}" + (
        f" (at most {accepted})" if accepted != required and accepted != math.inf else "")
