"""The corpus of real robots (tests/corpus.py): every case ends in a plausible result or a clear refusal.

Cases with a known defect are marked ``xfail(strict=True)`` with the defect in one
line, so the suite passes today and fails (XPASS) the moment the defect is fixed:
then delete the entry from `KNOWN`.
"""

from __future__ import annotations

import corpus
import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact import catalog

_ILL_BASIS = "find_symmetries gives an ill-conditioned basis (coefficients ~1e8-1e9): SingularLockedInertiaError"
_MASSLESS = "massless finger links make M singular: a free simulation ends 'failure: non-finite state', cause unnamed"
KNOWN: dict[str, str] = {
    # wrong symmetries
    "erd/double_pendulum_description/urdf/double_pendulum_simple.urdf/fixed":
        "limits lower = upper = 0 are never sampled: joint1, joint2 reported as symmetries under gravity",
    "erd/quadruped_description/urdf/quadruped.urdf/fixed":
        "limits lower = upper = 0 are never sampled: HFE/KFE combinations reported, momentum not conserved",
    "erd/tiago_description/robots/tiago.urdf/free-flyer-g0":
        "1e-8 wheel terms in the basis fail the closure check: an algebra of dim 9 with group None",
    "erd/tiago_description/robots/tiago_no_hand.urdf/free-flyer-g0":
        "1e-8 wheel terms in the basis fail the closure check: an algebra of dim 6 with group None",
    # raw messages
    "erd/centauro_description/urdf/centauro.urdf/fixed": _ILL_BASIS + " of several lines",
    "erd/centauro_description/urdf/centauro.urdf/free-flyer": _ILL_BASIS + " of several lines",
    "erd/centauro_description/urdf/centauro.urdf/free-flyer-g0": _ILL_BASIS + " of several lines",
    "erd/tiago_description/robots/tiago.urdf/free-flyer": _ILL_BASIS + " of several lines",
    "erd/tiago_description/robots/tiago_no_hand.urdf/free-flyer": _ILL_BASIS + " of several lines",
    "erd/tiago_description/robots/tiago_dual.urdf/free-flyer":
        "ill-conditioned basis: a false 'not linearly independent' InvalidInputError of several kilobytes",
    "erd/tiago_description/robots/tiago_dual.urdf/free-flyer-g0":
        "ill-conditioned basis: a false 'not linearly independent' InvalidInputError of several kilobytes",
    # tracebacks
    "erd/hector_description/robots/quadrotor_base.urdf/fixed":
        "nothing moves: find_symmetries raises numpy's 'need at least one array to concatenate'",
    "erd/iris_description/robots/iris_simple.urdf/fixed":
        "nothing moves: find_symmetries raises numpy's 'need at least one array to concatenate'",
    "erd/ur_description/urdf/ur3.urdf/fixed": "a xacro macro with no robot name: pinocchio's raw ValueError",
    "erd/ur_description/urdf/ur3.urdf/free-flyer": "a xacro macro with no robot name: pinocchio's raw ValueError",
    "erd/ur_description/urdf/ur3.urdf/free-flyer-g0": "a xacro macro with no robot name: pinocchio's raw ValueError",
    # bad results
    **{f"erd/romeo_description/urdf/{f}/{m}": _MASSLESS
       for f in ("romeo.urdf", "romeo_laas_small.urdf") for m in corpus.MODES},
}
"""Case id -> the defect it shows today (one line), for the cases that fail."""


def _params(source: str) -> list:
    found = corpus.cases(source)
    if not found:
        reason = f"{source} robots not installed: {corpus.INSTALL[source]}"
        return [pytest.param(None, id=f"{source}-missing", marks=pytest.mark.skip(reason=reason))]
    return [
        pytest.param(c, id=c.id, marks=[pytest.mark.xfail(strict=True, reason=KNOWN[c.id])] if c.id in KNOWN else [])
        for c in found
    ]


@pytest.mark.parametrize("case", _params("erd") + _params("icub"))
def test_case_ends_plausibly_or_in_one_clear_line(case):
    out = corpus.run(case, analyse=corpus.QUICK)
    assert out.kind in ("ok", "refused"), f"{out.kind} at {out.stage}: {out.detail}"


def test_known_defects_name_existing_cases():
    ids = {c.id for s in corpus.SOURCES for c in corpus.cases(s)}
    if not corpus.files("erd"):
        pytest.skip(f"example-robot-data not installed: {corpus.INSTALL['erd']}")
    stale = sorted(k for k in KNOWN if k.startswith("erd/") and k not in ids)
    assert not stale, f"KNOWN lists cases that do not exist: {stale}"


def test_corpus_walks_every_file_not_only_the_catalog():
    if not corpus.files("erd"):
        pytest.skip(f"example-robot-data not installed: {corpus.INSTALL['erd']}")
    found = {rel for rel, _ in corpus.files("erd")}
    named = {e.urdf for e in catalog.CATALOG.values() if not e.shipped}
    assert named <= found
    assert len(found) > len(named)  # files the catalog does not name are in the corpus too


# ------------------------------------------------ the checks can fail (not vacuous)
def test_conservation_check_catches_a_false_symmetry(cart):
    """A pendulum's joint under gravity is no symmetry: the check must say so from the simulation alone."""
    group = bi.JointGroup(cart, ["theta"])
    with pytest.warns(bi.NotASymmetryWarning):
        bundle = bi.Bundle(cart, group, allow_broken=True)
    with pytest.raises(corpus.Implausible, match="drifts"):
        corpus.check_conservation(cart, bundle, seed=0)


def test_conservation_check_passes_a_true_symmetry(cart):
    alg = bi.find_symmetries(cart)
    corpus.check_conservation(cart, bi.Bundle(cart, alg.group), seed=0)


@pytest.mark.parametrize("message, problem", [
    ("unknown joint 'x'; valid joint names: a, b", None),
    ("first line\nsecond line", "2 lines"),
    ("Python argument types in\n    pinocchio.crba(...) did not match C++ signature", "lines"),
    ("need at least one array to concatenate", "library internals"),
    ("x" * (corpus.MAX_MESSAGE + 1), "characters"),
    ("", "empty"),
])
def test_message_check(message, problem):
    found = corpus.message_problem(message)
    assert (found is None) if problem is None else (problem in found)


def test_locked_inertia_check_refuses_indefinite_and_nan():
    corpus.check_locked_inertia(np.eye(3), "I")
    for bad in (np.diag([1.0, -1.0]), np.array([[1.0, 2.0], [0.0, 1.0]]), np.full((2, 2), np.nan)):
        with pytest.raises(corpus.Implausible):
            corpus.check_locked_inertia(bad, "I")


def test_a_hang_is_caught():
    with pytest.raises(corpus.Hang), corpus.time_limit(0.05):
        while True:
            pass
