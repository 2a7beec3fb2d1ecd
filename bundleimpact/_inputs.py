"""One validation path for the arguments of the public API.

Every public function turns its arguments into checked values here, so a bad
argument gets one `InvalidInputError` (or `UnknownNameError`) sentence that names
the argument, what it must be and what it was: never a numpy or pinocchio
message. Hot paths check with a cheap fast test first and call these only when
it fails (see `bundleimpact.bundle.Bundle`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

from bundleimpact.errors import InvalidInputError, UnknownNameError

_FINITE_SCALES: dict[int, np.ndarray] = {}
"""Per length n, the vector (2^-60, ..., 2^-60) that `all_finite` dots with."""


def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of the float64 vector ``x`` is finite, for one dot product: the fast test of the hot paths.

    ``x . x`` would overflow (numpy's "overflow encountered in dot" warning, printed to the user) for any entry
    beyond 1e154; ``x . (2^-60, ...)`` stays finite for every finite ``x`` of fewer than 2^60 entries, and is NaN or
    infinite as soon as one entry is.
    """
    scale = _FINITE_SCALES.get(x.size)
    if scale is None:
        scale = _FINITE_SCALES[x.size] = np.full(x.size, 2.0**-60)
    return math.isfinite(x.dot(scale))


def _is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_)


def _describe(x: Any) -> str:
    text = " ".join(repr(x).split())  # one line, whatever numpy's repr wraps
    return text if len(text) <= 60 else text[:57] + "..."


def real(
    x: Any,
    what: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    finite: bool = True,
) -> float:
    """``x`` as a Python float, checked: a real number (not a bool), not NaN, within the bounds.

    Args:
        x: The value.
        what: Its name in the message ("restitution", "t_final", ...).
        low: Smallest accepted value, or None.
        high: Largest accepted value, or None.
        low_open: Exclude ``low`` itself.
        high_open: Exclude ``high`` itself.
        finite: Refuse +-inf as well as NaN.

    Raises:
        InvalidInputError: not a real number, NaN (or infinite), or out of range.
    """
    if isinstance(x, bool | np.bool_) or not isinstance(x, numbers.Real):
        if isinstance(x, np.ndarray) and x.shape == () and x.dtype.kind in "iuf":
            x = x.item()
        else:
            raise InvalidInputError(f"{what} must be a real number, got {_describe(x)}")
    value = float(x)
    if math.isnan(value) or (finite and math.isinf(value)):
        raise InvalidInputError(f"{what} must be a finite number, got {value}")
    if low is not None and (value < low or (low_open and value == low)):
        raise InvalidInputError(f"{what} must be {'>' if low_open else '>='} {low:g}, got {value:g}")
    if high is not None and (value > high or (high_open and value == high)):
        raise InvalidInputError(f"{what} must be {'<' if high_open else '<='} {high:g}, got {value:g}")
    return value


def positive(x: Any, what: str, *, finite: bool = True) -> float:
    """``x`` as a float > 0 (finite unless ``finite`` is False).

    Raises:
        InvalidInputError: not a positive real number.
    """
    return real(x, what, low=0.0, low_open=True, finite=finite)


def count(x: Any, what: str, *, minimum: int = 1) -> int:
    """``x`` as a Python int >= ``minimum`` (integral floats such as 3.0 are refused too: counts are ints).

    Raises:
        InvalidInputError: not an integer, a bool, or below ``minimum``.
    """
    if isinstance(x, bool | np.bool_) or not isinstance(x, numbers.Integral):
        raise InvalidInputError(f"{what} must be an integer >= {minimum}, got {_describe(x)}")
    value = int(x)
    if value < minimum:
        raise InvalidInputError(f"{what} must be an integer >= {minimum}, got {value}")
    return value


def flag(x: Any, what: str) -> bool:
    """``x`` as a bool (True/False or numpy's).

    Raises:
        InvalidInputError: anything else.
    """
    if not isinstance(x, bool | np.bool_):
        raise InvalidInputError(f"{what} must be True or False, got {_describe(x)}")
    return bool(x)


def choice(x: Any, valid: Iterable[str], what: str) -> str:
    """``x`` as one of the names in ``valid``.

    Raises:
        UnknownNameError: not one of them; the message lists the valid names.
    """
    names = tuple(valid)
    if not isinstance(x, str) or x not in names:
        raise UnknownNameError(what, str(x), names)
    return x


def array(x: Any, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """``x`` as a finite float64 array of ``shape`` (None: any length on that axis), a copy when converted.

    Raises:
        InvalidInputError: not numbers, wrong shape, or a non-finite entry.
    """
    expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    if isinstance(x, str | bytes):
        raise InvalidInputError(f"{what} must be an array of shape {expected} of numbers, got a string")
    try:
        raw = np.asarray(x)  # real numbers only: no bools, complex, strings or objects that float() would convert
        if raw.dtype.kind not in "iuf" and not (raw.dtype == object and all(_is_real(e) for e in raw.flat)):
            raise TypeError
        a = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{what} must be an array of shape {expected} of numbers, got {_describe(x)}") from None
    if a.ndim != len(shape) or any(s is not None and n != s for n, s in zip(a.shape, shape, strict=True)):
        raise InvalidInputError(f"{what} must have shape {expected}, got {a.shape}")
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[:5].tolist()
        raise InvalidInputError(f"{what} has non-finite entries at {bad if a.ndim > 1 else [b[0] for b in bad]}")
    return a


def vector(x: Any, n: int, what: str) -> np.ndarray:
    """``x`` as a finite float64 array of shape (n,).

    Raises:
        InvalidInputError: not numbers, wrong shape, or a non-finite entry.
    """
    return array(x, (n,), what)


def unit_vector(x: Any, n: int, what: str) -> np.ndarray:
    """``x`` (n,) normalised to unit length.

    Raises:
        InvalidInputError: not a finite (n,) array, or of zero length.
    """
    a = vector(x, n, what)
    norm = float(np.linalg.norm(a))
    if not norm > 0.0:
        raise InvalidInputError(f"{what} must be a non-zero vector, got {a.tolist()}")
    return a / norm


def robot(x: Any, what: str = "robot") -> Any:
    """``x`` if it is a `bundleimpact.Robot`, else one `InvalidInputError` naming how to make one."""
    from bundleimpact.robot import Robot  # robot.py imports this module

    if not isinstance(x, Robot):
        raise InvalidInputError(f"{what} must be a bundleimpact Robot (bundleimpact.load(name_or_path)), "
                                f"got {_describe(x)}")
    return x
