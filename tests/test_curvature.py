"""The curvature of the local connection: exact (pinocchio's Coriolis matrix), against closed forms and differences.

Central differences use the step h = 1e-5 of `curvature.FD_STEP`: their error is O(h^2) + O(eps/h), ~1e-10
on these robots, so 1e-8 separates a right exact value from a wrong one (the curvatures are 1e-3 to 1).
"""

from __future__ import annotations

import importlib
import math

import chains
import numpy as np
import pinocchio as pin
import pytest
from trees import random_tree

import bundleimpact as bi

C = importlib.import_module("bundleimpact._curvature")

FD = 1e-8
"""Agreement [fibre unit / shape unit^2] of the exact curvature with central differences of step FD_STEP."""


@pytest.fixture(scope="module")
def rotor():
    return chains.point_mass_rotor()


@pytest.fixture(scope="module")
def chain():
    return chains.planar_chain()


@pytest.fixture(scope="module")
def talos():
    robot = bi.load("talos", gravity=0)
    return bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se3"))


def _random_q(bundle, seed):
    model = bundle.robot.model
    return pin.integrate(model, np.array(bundle.robot.q0), np.random.default_rng(seed).uniform(-0.8, 0.8, model.nv))


def _fd(bundle, q, a, b):
    model = bundle.robot.model
    vidx = [model.joints[bundle.robot.joint_id(n)].idx_v for n in (a, b)]
    shape = C.shape_indices(bundle)
    return C._curvature_fd(bundle, q, vidx, [shape.index(i) for i in vidx], C.FD_STEP)


@pytest.mark.parametrize("xy", [(0.3, -0.4), (-1.1, 0.2), (0.0, 0.0)])
def test_point_mass_rotor_matches_its_closed_form(rotor, xy):
    x, y = xy
    q = np.array([0.7, x, y])
    inertia = chains.ROTOR_I + chains.POINT_I
    denom = inertia + chains.POINT_M * (x * x + y * y)
    assert rotor.local_connection_form(q)[0] == pytest.approx(chains.POINT_M * np.array([-y, x]) / denom, abs=1e-14)
    F = bi.curvature(rotor, q, "x", "y")
    assert F == pytest.approx([2 * chains.POINT_M * inertia / denom**2], rel=1e-13)


def test_exact_and_central_differences_agree_on_the_chain_and_its_rotor(chain):
    for bundle in (chain, chains.rotor_chain()):
        for seed in range(3):
            q = _random_q(bundle, seed)
            F = bi.curvature(bundle, q, "j1", "j2")
            assert np.abs(F).max() > 1e-4
            assert np.abs(F - _fd(bundle, q, "j1", "j2")).max() < FD


@pytest.mark.parametrize("pair", [("arm_left_1_joint", "arm_left_4_joint"), ("leg_right_1_joint", "torso_2_joint"),
                                  ("arm_right_2_joint", "head_1_joint")])
def test_exact_and_central_differences_agree_on_talos(talos, pair):
    q = _random_q(talos, 7)
    F = bi.curvature(talos, q, *pair)
    assert np.abs(F).max() > 1e-4
    assert np.abs(F - _fd(talos, q, *pair)).max() < FD


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_and_central_differences_agree_on_random_trees(seed):
    """Free-flying trees with SE(3), and fixed trees turning about a joint on the world (abelian)."""
    rng = np.random.default_rng(seed)
    robot = random_tree(rng, 5)
    robot.model.gravity.linear[:] = 0.0
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se3"))
    q = robot.random_configuration(rng)
    for i, j in ((0, 1), (2, 4), (3, 1)):
        F = bi.curvature(bundle, q, i, j)
        vidx = [6 + i, 6 + j]
        assert np.abs(F - C._curvature_fd(bundle, q, vidx, [i, j], C.FD_STEP)).max() < FD
    fixed = random_tree(np.random.default_rng(seed + 10), 5, root="fixed")
    fixed.model.gravity.linear[:] = 0.0
    root = next(fixed.model.names[j] for j in range(1, fixed.model.njoints) if fixed.model.parents[j] == 0)
    ab = bi.Bundle(fixed, bi.JointGroup(fixed, [root]))
    q = fixed.random_configuration(rng)
    shape = C.shape_indices(ab)
    for i, j in ((0, 1), (1, 3)):
        F = bi.curvature(ab, q, i, j)
        assert np.abs(F - C._curvature_fd(ab, q, [shape[i], shape[j]], [i, j], C.FD_STEP)).max() < FD


def test_connection_derivative_matches_central_differences(talos):
    q = _random_q(talos, 3)
    model, h = talos.robot.model, 1e-6
    for name in ("arm_left_2_joint", "leg_left_4_joint"):
        i = model.joints[talos.robot.joint_id(name)].idx_v
        e = np.zeros(model.nv)
        e[i] = h
        fd = (talos.local_connection_form(pin.integrate(model, q, e))
              - talos.local_connection_form(pin.integrate(model, q, -e))) / (2 * h)
        assert np.abs(C.connection_derivative(talos, q, i) - fd).max() < 1e-8


def test_curvature_is_antisymmetric_and_connection_curvature_is_a_view(chain, talos):
    q = _random_q(talos, 5)
    F = bi.curvature(talos, q, "arm_left_1_joint", "arm_left_4_joint")
    assert np.array_equal(bi.curvature(talos, q, "arm_left_4_joint", "arm_left_1_joint"), -F)
    assert not bi.curvature(talos, q, "arm_left_1_joint", "arm_left_1_joint").any()
    by_index = bi.curvature(talos, q, C.shape_indices(talos).index(
        talos.robot.model.joints[talos.robot.joint_id("arm_left_1_joint")].idx_v), "arm_left_4_joint")
    assert np.array_equal(by_index, F)
    for row in range(6):
        assert bi.connection_curvature(talos, q, ("arm_left_1_joint", "arm_left_4_joint"), row) == F[row]
    qc = _random_q(chain, 1)
    fd = [bi.connection_curvature(chain, qc, ("j1", "j2"), r, h=C.FD_STEP) for r in range(3)]
    assert np.abs(np.array(fd) - bi.curvature(chain, qc, "j1", "j2")).max() < FD


def test_the_bracket_matters_on_se2(chain):
    """[A_1, A_2] is of the size of dA here: a curvature without it (or of the other sign) differs by > 1e-2."""
    q = _random_q(chain, 0)
    A = chain.local_connection_form(q)
    bracket = C._bracket(chain, A[:, 0], A[:, 1])
    assert np.abs(bracket).max() > 1e-2
    w = np.zeros(6), np.zeros(6)
    w[0][[0, 1, 5]], w[1][[0, 1, 5]] = A[:, 0], A[:, 1]
    # se(2): [(v1, w1), (v2, w2)] = (w1 J v2 - w2 J v1, 0), J the rotation by +90 degrees
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    expected = np.r_[A[2, 0] * J @ A[:2, 1] - A[2, 1] * J @ A[:2, 0], 0.0]
    assert bracket == pytest.approx(expected, abs=1e-15)


def test_small_loops_move_the_fibre_by_minus_area_times_curvature(chain):
    """Independent of the formula: a circle of radius eps moves the fibre by -pi eps^2 F + O(eps^3) (Richardson)."""
    q = _random_q(chain, 2)
    c = [math.atan2(q[3 + 2 * k + 1 + 1], q[3 + 2 * k + 1]) for k in range(2)]
    F = bi.curvature(chain, q, "j1", "j2")

    def scaled(eps):
        loop = chains.ellipse_loop(chain, ("j1", "j2"), [c[0] - eps, c[1]], [eps, eps], base=q)
        return bi.holonomy(chain, loop, period=1.0, steps=200) / (math.pi * eps**2)

    assert np.abs(2 * scaled(5e-3) - scaled(1e-2) + F).max() < 1e-5


def test_bad_directions_are_refused_in_one_line(chain, talos):
    q = np.array(talos.robot.q0)
    for d, msg in ((-1, "integer in"), (38, "integer in"), ("root_joint", "not a 1-DoF shape joint"),
                   ("nope", "nope"), (1.0, "integer in"), (True, "integer in")):
        with pytest.raises(bi.BundleImpactError, match=msg) as err:
            bi.curvature(talos, q, d, 1)
        assert "\n" not in str(err.value)
    with pytest.raises(bi.InvalidInputError, match="no body-frame fibre"):
        ff = talos.robot
        bi.curvature(bi.Bundle(ff, bi.FreeFlyerGroup(ff, "se2"), allow_broken=True), q, 0, 1)
    ff = bi.load("solo12", gravity=0)
    with pytest.warns(bi.NotASymmetryWarning):  # a group of a joint on a free-flyer: its shape holds the base
        joint = bi.Bundle(ff, bi.JointGroup(ff, [ff.joint_names[1]]), allow_broken=True)
    assert np.isfinite(bi.curvature(joint, np.array(ff.q0), 0, 7)).all()  # the base's directions: multi-DoF
    with pytest.raises(bi.InvalidInputError, match=r"direction 6 of joint 'root_joint' must be an integer"):
        bi.curvature(joint, np.array(ff.q0), ("root_joint", 6), 7)
