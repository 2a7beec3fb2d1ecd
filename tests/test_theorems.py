"""The paper's theorems on random trees and real robots.

- Lemma 1 / Theorem 2: S vertical <=> S G-invariant <=> connection preserved
  (and the momentum map is kept: hybrid Noether).
- Theorem 1: S horizontal <=> T pi o Delta = T pi.
- Proposition: dim G = 1 and S horizontal => Delta*A = -A.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import assert_close
from trees import random_tree

import bundleimpact as bi


def _bundle(robot, group):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bi.NotASymmetryWarning)
        return bi.Bundle(robot, group)


def cases():
    """(label, bundle, guards) with vertical and non-vertical, horizontal and non-horizontal guards."""
    out = []
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        tree = random_tree(rng, n_links=6)
        tree.model.gravity.linear = np.zeros(3)
        link = f"link{int(rng.integers(6))}"
        normal = rng.normal(size=3)
        out.append((f"tree{seed}-se3", _bundle(tree, bi.FreeFlyerGroup(tree, "se3")), [
            bi.JointGuard(tree, "j0", 0.2),
            bi.FrameGuard(tree, link, normal, 0.1),
            bi.ComGuard(tree, normal, 0.05),
        ]))
        out.append((f"tree{seed}-translations", _bundle(tree, bi.FreeFlyerGroup(tree, "translations")), [
            bi.JointGuard(tree, "j1", -0.1),
            bi.FrameGuard(tree, link, [0, 0, 1], 0.0),
            bi.ComGuard(tree, normal, 0.05),
        ]))
        out.append((f"tree{seed}-x", _bundle(tree, bi.FreeFlyerGroup(tree, "x")), [
            bi.FrameGuard(tree, link, [0, 1, 0], 0.1),
            bi.FrameGuard(tree, link, [1, 0, 0], 0.1),
            bi.ComGuard(tree, [1, 0, 0], 0.05),
        ]))
    talos = bi.load("talos")
    out.append(("talos-se2", _bundle(talos, bi.FreeFlyerGroup(talos, "se2")), [
        bi.FrameGuard(talos, "left_sole_link", [0, 0, 1], 0.0),
        bi.FrameGuard(talos, "right_sole_link", [1, 0, 0], 0.3),
        bi.JointGuard(talos, "leg_left_4_joint", 0.1),
        bi.ComGuard(talos, [0, 1, 0], 0.0),
    ]))
    anymal = bi.load("anymal", gravity=0)
    out.append(("anymal-translations", _bundle(anymal, bi.FreeFlyerGroup(anymal, "translations")), [
        bi.FrameGuard(anymal, "LF_FOOT", [0, 0, 1], 0.0),
        bi.JointGuard(anymal, "RH_KFE", -0.5),
        bi.ComGuard(anymal, [0, 0, 1], 0.2),
    ]))
    ur5 = bi.load("ur5")
    out.append(("ur5-pan", _bundle(ur5, bi.JointGroup(ur5, ["shoulder_pan_joint"])), [
        bi.FrameGuard(ur5, "tool0", [0, 0, 1], 0.2),
        bi.FrameGuard(ur5, "tool0", [1, 0, 0], 0.2),
        bi.JointGuard(ur5, "elbow_joint", 0.5),
        bi.JointGuard(ur5, "shoulder_pan_joint", 0.5),
    ]))
    return out


CASES = cases()


@pytest.fixture(scope="module")
def reports():
    return [(label, b, g, bi.classify(b, g, samples=5, orbit_samples=6)) for label, b, guards in CASES for g in guards]


def test_vertical_iff_invariant_iff_connection_preserved(reports):
    seen = set()
    for label, _, guard, rep in reports:
        preserved = rep.connection == "preserved"
        assert rep.vertical == rep.invariant == preserved, (label, guard.name, rep)
        assert rep.interior == rep.vertical
        seen.add(rep.vertical)
    assert seen == {True, False}, "the cases must contain vertical and non-vertical guards"


def test_vertical_guards_keep_the_momentum_map(reports):
    """Hybrid Noether: J(q, v+) = J(q, v-) on a G-invariant guard; it jumps otherwise."""
    rng = np.random.default_rng(3)
    jumps = {True: [], False: []}
    for _, bundle, guard, rep in reports:
        q = guard.project(bundle.robot.random_configuration(rng))
        v = rng.normal(size=bundle.robot.model.nv)
        v_plus = bi.ElasticImpact(guard)(q, v)
        J0 = bundle.momentum(q, v)
        jumps[rep.vertical].append(np.linalg.norm(bundle.momentum(q, v_plus) - J0) / np.linalg.norm(J0))
    assert max(jumps[True]) < 1e-12
    assert min(jumps[False]) > 1e-6


def test_horizontal_iff_shape_velocity_kept(reports):
    seen = set()
    for label, _, guard, rep in reports:
        assert rep.horizontal == rep.shape_kept, (label, guard.name, rep)
        # the jump is along the metric normal, so the two residuals are one number
        assert abs(rep.horizontal_residual - rep.shape_residual) < 1e-9
        seen.add(rep.horizontal)
    assert seen == {True, False}


def test_vertical_and_horizontal_residuals_are_sine_and_cosine(reports):
    for _, _, _, rep in reports:
        if rep.samples and rep.vertical:
            assert rep.horizontal_residual == pytest.approx(1.0, abs=1e-9)
        if rep.horizontal:
            assert rep.vertical_residual == pytest.approx(1.0, abs=1e-9)


def test_one_dimensional_horizontal_impacts_reverse_the_connection(reports):
    count = 0
    for label, bundle, guard, rep in reports:
        if bundle.dim == 1 and rep.horizontal:
            assert rep.connection == "reversed", (label, guard.name, rep)
            assert_close(rep.connection_factor, -1.0, atol=1e-9)
            count += 1
    assert count >= 3


def test_higher_dimensional_horizontal_impacts_need_not_reverse(reports):
    """The proposition needs dim G = 1: with translations (dim 3) a CoM plane is horizontal, A changes."""
    found = [rep for _, b, _, rep in reports if b.dim == 3 and rep.horizontal]
    assert found and all(rep.connection == "changed" for rep in found)


def test_horizontal_guard_jump_is_vertical_on_talos(talos):
    """T pi o Delta = T pi at a point: the shape velocity (horizontal part) is unchanged by the impact."""
    bundle = _bundle(talos, bi.FreeFlyerGroup(talos, "se2"))
    guard = bi.ComGuard(talos, [1, 0, 0], 0.0)
    rng = np.random.default_rng(5)
    q = guard.project(talos.random_configuration(rng))
    v = rng.normal(size=talos.model.nv)
    v_plus = bi.ElasticImpact(guard)(q, v)
    assert_close(bundle.horizontal(q, v_plus), bundle.horizontal(q, v), atol=1e-12)
    assert np.linalg.norm(v_plus - v) > 1e-3


def test_vertical_surfaces_are_not_exterior_and_horizontal_ones_are(reports):
    """The paper: interior (vertical) and exterior impacts are distinct kinds; horizontal implies exterior."""
    for label, _, guard, rep in reports:
        if rep.vertical:
            assert not rep.exterior and rep.exterior_fraction == 0.0, (label, guard.name)
        if rep.horizontal:
            assert rep.exterior, (label, guard.name)
