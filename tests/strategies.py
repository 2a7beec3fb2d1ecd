"""Shared hypothesis strategies: garbage that every public function must refuse, and valid random inputs.

"Garbage" strategies draw values that are invalid for the slot they are named
after, whatever the function: a function given one must raise a
`bundleimpact.BundleImpactError` in one clear line (see `refused`). "Valid"
strategies draw inputs a function must accept and answer correctly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import corpus
import numpy as np
import pinocchio as pin
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

import bundleimpact as bi

SETTINGS = settings(
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=25,
    phases=(Phase.explicit, Phase.generate),  # no shrinking: a failure is reported as drawn, and fast
    suppress_health_check=list(HealthCheck),
)
"""Seeded, database-free, bounded: every run draws the same examples."""

NON_FINITE = (math.nan, math.inf, -math.inf)

_scalar_junk = st.sampled_from(
    [None, "1.0", "abc", b"1", True, False, np.True_, 1 + 2j, np.complex128(1j), [], {}, (), object(), [1.0], {"x": 1}]
)


def bad_reals() -> st.SearchStrategy:
    """Not a finite real number: NaN, +-inf, None, strings, bools, complex, containers, arrays."""
    return st.one_of(
        st.sampled_from(NON_FINITE), _scalar_junk,
        st.just(np.array([1.0, 2.0])), st.just(np.array([[1.0]])),
    )


def bad_positives() -> st.SearchStrategy:
    """Not a positive finite real: everything of `bad_reals`, zero, negative numbers, -1e-300, -1e300."""
    return st.one_of(bad_reals(), st.sampled_from([0.0, -0.0, 0, -1, -1e-300, -1e300]),
                     st.floats(max_value=-1e-12, allow_nan=False, allow_infinity=False))


def bad_counts(minimum: int = 1) -> st.SearchStrategy:
    """Not an integer >= minimum: smaller integers, floats (also integral ones), bools, NaN, junk."""
    return st.one_of(
        st.sampled_from([minimum - 1, -1, -(10**9)]), st.integers(max_value=minimum - 1).filter(lambda n: n > -10**6),
        st.sampled_from([2.5, 3.0, math.nan]),
        _scalar_junk.filter(lambda x: not isinstance(x, bool | np.bool_) or minimum > 1),
    )


def bad_names(valid: list[str]) -> st.SearchStrategy:
    """Not one of ``valid``: other strings, None, numbers, lists."""
    return st.one_of(
        st.text(min_size=0, max_size=12).filter(lambda s: s not in valid),
        st.sampled_from([None, 0, 1.5, ["no such name"], b"x"]),
    )


def bad_vectors(n: int) -> st.SearchStrategy:
    """Not a finite float vector (n,): wrong lengths and ranks, NaN / inf entries, strings, complex, objects."""

    def with_entry(bad: float) -> Callable[[int], np.ndarray]:
        def make(i: int) -> np.ndarray:
            a = np.ones(n)
            a[i % n] = bad
            return a
        return make

    shapes = [(n - 1,), (n + 1,), (n, 1), (1, n), (0,), (), (n, n)]
    return st.one_of(
        st.sampled_from(shapes).filter(lambda s: s != (n,) and (n > 1 or s != (1, n)) and (n > 1 or s != (n, 1)))
        .map(lambda s: np.zeros(s)),
        st.sampled_from([with_entry(bad)(0) for bad in NON_FINITE]),
        st.tuples(st.sampled_from(NON_FINITE), st.integers(0, 100)).map(lambda t: with_entry(t[0])(t[1])),
        st.just(["a"] * n), st.just(None), st.just("0" * n), st.just([[0.0] * n] * 2), st.just(1.0),
    )


def exotic_vectors(n: int) -> st.SearchStrategy:
    """Arrays (n,) numpy converts to float without complaint or prints on several lines: complex, object."""
    return st.sampled_from([np.ones(n, dtype=complex) * 1j, np.array([object()] * n, dtype=object),
                            np.array([1.0] * n, dtype=object)])


def off_manifold(robot: bi.Robot) -> st.SearchStrategy:
    """Configurations of the right shape whose quaternion or (cos, sin) pair is not of unit norm."""
    slots = _unit_slots(robot)
    if not slots:
        return st.nothing()

    def make(args: tuple[int, float]) -> np.ndarray:
        i, scale = args
        q = np.array(robot.q0, dtype=float)
        start, size = slots[i % len(slots)]
        q[start : start + size] *= scale
        return q

    return st.tuples(st.integers(0, 100), st.sampled_from([0.0, 0.5, 1.01, 2.0, 1e6])).map(make)


def bad_configurations(robot: bi.Robot) -> st.SearchStrategy:
    """Anything that is not a configuration of ``robot``: `bad_vectors` (nq) and `off_manifold`."""
    return st.one_of(bad_vectors(robot.model.nq), off_manifold(robot))


def _unit_slots(robot: bi.Robot) -> list[tuple[int, int]]:
    slots = []
    for j in robot.model.joints[1:]:
        kind = j.shortname()
        if kind in ("JointModelFreeFlyer",):
            slots.append((j.idx_q + 3, 4))
        elif kind == "JointModelSpherical":
            slots.append((j.idx_q, 4))
        elif kind == "JointModelPlanar":
            slots.append((j.idx_q + 2, 2))
        elif j.nq == 2 and j.nv == 1:
            slots.append((j.idx_q, 2))
    return slots


# ------------------------------------------------------------------- valid
def configurations(robot: bi.Robot) -> st.SearchStrategy:
    """Valid configurations near q0, moving every joint, with a random root placement."""

    def make(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        model = robot.model
        q = pin.integrate(model, np.array(robot.q0), 0.5 * rng.standard_normal(model.nv))
        if robot.root == "free-flyer":
            q[:3] = rng.uniform(-2.0, 2.0, 3)
            q[3:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.exp3(rng.standard_normal(3)), np.zeros(3)))[3:]
        return q

    return st.integers(0, 2**32 - 1).map(make)


def velocities(robot: bi.Robot, scale: float = 3.0) -> st.SearchStrategy:
    """Valid velocities (nv,), entries of size ~scale, some of them zero or tiny."""
    nv = robot.model.nv
    return st.one_of(
        st.integers(0, 2**32 - 1).map(lambda s: scale * np.random.default_rng(s).standard_normal(nv)),
        st.just(np.zeros(nv)), st.just(np.full(nv, 1e-9)),
    )


def fixed_values(strategy: st.SearchStrategy, limit: int = 64) -> list:
    """The values of the ``sampled_from`` / ``just`` leaves of ``strategy`` (maps and filters applied), in order.

    Tests run these first, outside hypothesis, so a failure on one of them does not depend on
    the hypothesis version's choice of examples (the ``xfail(strict=True)`` marks rely on it).
    Leaves drawn at random (integers, floats, text) give nothing here.
    """
    lazy = strategy
    s = getattr(strategy, "wrapped_strategy", strategy)
    if hasattr(s, "original_strategies"):
        out = [v for x in s.original_strategies for v in fixed_values(x, limit)]
    elif hasattr(s, "filtered_strategy"):
        out = [v for v in fixed_values(s.filtered_strategy, limit) if all(c(v) for c in s.flat_conditions)]
    elif hasattr(s, "mapped_strategy"):
        out = [s.pack(v) for v in fixed_values(s.mapped_strategy, limit)]
    elif hasattr(s, "element_strategies"):  # tuples: the first fixed value of each element, with each other's
        parts = [fixed_values(x, limit) for x in s.element_strategies]
        out = [tuple(p[min(i, len(p) - 1)] for p in parts) for i in range(max(map(len, parts)))] if all(parts) else []
    elif isinstance(getattr(s, "elements", None), list | tuple):
        out = _transformed(list(s.elements), getattr(s, "_transformations", ()))
    else:
        out = []
    if lazy is not s:
        out = _transformed(out, getattr(lazy, "_transformations", ()))
    return out[:limit]


def _transformed(values: list, transformations: Any) -> list:
    out = []
    for v in values:
        keep = True
        for step in transformations:  # (kind, function, ...) across hypothesis versions
            kind, f = step[0], step[1]
            if kind == "map":
                v = f(v)
            elif not f(v):
                keep = False
                break
        if keep:
            out.append(v)
    return out


# -------------------------------------------------------------------- checks
def refused(call: Callable[[], Any]) -> str:
    """Run ``call``, which must raise a `BundleImpactError` with a clear one-line message; return the message.

    Raises:
        AssertionError: it returned (the garbage was accepted silently), raised anything
            else, or raised a message of several lines or quoting library internals.
    """
    try:
        result = call()
    except bi.BundleImpactError as exc:
        message = str(exc)
        problem = corpus.message_problem(message)
        assert problem is None, f"{type(exc).__name__} message {problem}: {message[:300]!r}"
        return message
    except Exception as exc:  # noqa: BLE001 - the defect under test
        raise AssertionError(f"raised {type(exc).__name__} instead of a BundleImpactError: {str(exc)[:300]}") from exc
    raise AssertionError(f"accepted garbage silently, returned {corpus.short(repr(result), 120)}")


def answered(call: Callable[[], Any]) -> Any:
    """Run ``call`` on valid input: it returns (its result), or refuses with a clean `BundleImpactError` (None)."""
    try:
        return call()
    except bi.BundleImpactError as exc:
        problem = corpus.message_problem(str(exc))
        assert problem is None, f"{type(exc).__name__} message {problem}: {str(exc)[:300]!r}"
        return None
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"valid input raised {type(exc).__name__}: {str(exc)[:300]}") from exc


def finite(x: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``x`` as a float array, asserted finite (and of ``shape``)."""
    a = np.asarray(x, dtype=float)
    assert np.isfinite(a).all(), f"non-finite result {a}"
    if shape is not None:
        assert a.shape == shape, f"shape {a.shape}, expected {shape}"
    return a
