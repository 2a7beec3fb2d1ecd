"""The exact curvature over tangent directions of multi-DoF shape joints (spherical, planar, free-flyer).

A satellite (a free-flyer or planar base: shape) with an arm on a spherical shoulder (shape) carrying a reaction
wheel (axisymmetric, its centre of mass on its axis: the abelian fibre of `bi.JointGroup`), in zero gravity.
Independent checks: central differences in the exponential chart c -> q0 (+) c, whose coordinate fields
commute (the form there is A_loc(q(c)) dexp(c), ``pin.dIntegrate``), so they test the bracket term
A_loc [X_i, X_j] the exact formula adds; and Stokes for the abelian fibre on a loop in two spherical
directions: the holonomy is minus the flux of the curvature through the disc in the chart, the curvature
pulled back by dexp (Gauss-Legendre in the radius, the trapezoidal rule in the angle).
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi

C = importlib.import_module("bundleimpact._curvature")

H = 1e-5
"""Central-difference step in the chart [rad, m]: error O(H^2) + O(1e-16 / H) ~ 1e-10 on this robot."""

FD = 1e-8
"""Agreement of the exact curvature with the chart's central differences (the curvatures are 1e-2 to 1)."""

STOKES = 1e-9
"""Agreement of the holonomy (RKMK4, 512 steps) with minus the curvature's flux (quadrature to 1e-12)."""


def _satellite(root: str) -> bi.Bundle:
    model = pin.Model()
    joint = pin.JointModelFreeFlyer() if root == "free-flyer" else pin.JointModelPlanar()
    base = model.addJoint(0, joint, pin.SE3.Identity(), "base")
    model.appendBodyToJoint(base, pin.Inertia(3.0, np.array([0.02, -0.01, 0.0]), np.diag([0.3, 0.4, 0.5])),
                            pin.SE3.Identity())
    shoulder = model.addJoint(base, pin.JointModelSpherical(), pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.1])),
                              "shoulder")
    inertia = np.array([[0.05, 0.01, 0.0], [0.01, 0.08, 0.02], [0.0, 0.02, 0.06]])
    model.appendBodyToJoint(shoulder, pin.Inertia(1.2, np.array([0.25, 0.05, -0.1]), inertia), pin.SE3.Identity())
    tilt = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.1), np.array([0.3, 0.05, -0.1]))
    wheel = model.addJoint(shoulder, pin.JointModelRZ(), tilt, "wheel")  # on the arm: the shoulder moves it
    model.appendBodyToJoint(wheel, pin.Inertia(0.5, np.zeros(3), np.diag([0.01, 0.01, 0.04])), pin.SE3.Identity())
    model.gravity.linear[:] = 0.0
    robot = bi.Robot(f"satellite_{root}", model, "free-flyer" if root == "free-flyer" else "planar")
    return bi.Bundle(robot, bi.JointGroup(robot, ["wheel"]))


@pytest.fixture(scope="module", params=["free-flyer", "planar"])
def satellite(request):
    return _satellite(request.param)


def _q(bundle, seed):
    model = bundle.robot.model
    return pin.integrate(model, pin.neutral(model), np.random.default_rng(seed).uniform(-0.9, 0.9, model.nv))


def _chart_fd(bundle, q0, vi, vj):
    """F(X_i, X_j) at q0 by central differences of the form A_loc(q0 (+) c) dexp(c) in the chart."""
    model, shape = bundle.robot.model, C.shape_indices(bundle)

    def form(c):
        D = pin.dIntegrate(model, q0, c, pin.ARG1)
        return bundle.local_connection_form(pin.integrate(model, q0, c)) @ D[np.ix_(shape, shape)]

    E = H * np.eye(model.nv)
    ci, cj = shape.index(vi), shape.index(vj)
    dAi = (form(E[vi]) - form(-E[vi])) / (2 * H)
    dAj = (form(E[vj]) - form(-E[vj])) / (2 * H)
    A0 = bundle.local_connection_form(q0)
    return dAi[:, cj] - dAj[:, ci] - C._bracket(bundle, A0[:, ci], A0[:, cj])


@pytest.mark.parametrize("seed", [0, 1])
def test_curvature_over_multi_dof_directions_against_the_chart(satellite, seed):
    q = _q(satellite, seed)
    shape = C.shape_indices(satellite)
    brackets = 0.0
    for a in range(len(shape)):
        for b in range(a + 1, len(shape)):
            exact = bi.curvature(satellite, q, a, b)
            assert np.abs(exact - _chart_fd(satellite, q, shape[a], shape[b])).max() < FD, (a, b)
            lie = C._field_bracket(satellite, shape[a], shape[b])[shape]
            brackets = max(brackets, float(np.abs(satellite.local_connection_form(q) @ lie).max()))
    assert brackets > 1e-2  # the bracket term is not negligible: without it the check above would fail


def test_named_directions_of_a_joint_are_its_tangent_directions(satellite):
    q = _q(satellite, 3)
    shape = C.shape_indices(satellite)
    model = satellite.robot.model
    s = model.joints[satellite.robot.joint_id("shoulder")].idx_v
    assert np.array_equal(bi.curvature(satellite, q, ("shoulder", 0), ("shoulder", 2)),
                          bi.curvature(satellite, q, shape.index(s), shape.index(s + 2)))
    assert np.array_equal(bi.curvature(satellite, q, ("shoulder", 1), ("base", 2)),
                          -bi.curvature(satellite, q, ("base", 2), ("shoulder", 1)))
    with pytest.raises(bi.InvalidInputError, match=r"integer in \[0, 3\)"):
        bi.curvature(satellite, q, ("shoulder", 3), 0)
    with pytest.raises(bi.InvalidInputError, match="not a shape direction"):
        bi.curvature(satellite, q, ("wheel", 0), 0)


def test_stokes_on_a_loop_of_the_shoulder():
    """Holonomy of a circle of radius 0.35 rad about c = (0.2, -0.1) in the shoulder's (x, y) chart directions."""
    bundle = _satellite("free-flyer")
    model, shape = bundle.robot.model, C.shape_indices(bundle)
    fq = model.joints[bundle.robot.joint_id("wheel")].idx_q
    sq = [i for i in range(model.nq) if i != fq]
    q0 = _q(bundle, 5)
    s = model.joints[bundle.robot.joint_id("shoulder")].idx_v
    centre, rho, w = np.array([0.2, -0.1]), 0.35, 2 * math.pi

    def chart(c2):
        c = np.zeros(model.nv)
        c[s:s + 2] = c2
        return c

    def loop(t):
        c2 = centre + rho * np.array([math.cos(w * t), math.sin(w * t)])
        dc = rho * w * np.array([-math.sin(w * t), math.cos(w * t)])
        c = chart(c2)
        D = pin.dIntegrate(model, q0, c, pin.ARG1)
        return pin.integrate(model, q0, c)[sq], (D @ chart(dc))[shape]

    holonomy = bi.holonomy(bundle, loop, period=1.0, steps=512)
    x, wx = np.polynomial.legendre.leggauss(16)
    n_phi, flux = 48, 0.0
    for k in range(n_phi):
        phi = 2 * math.pi * k / n_phi
        for u, wu in zip((x + 1) / 2, wx / 2, strict=True):
            c = chart(centre + u * rho * np.array([math.cos(phi), math.sin(phi)]))
            q = pin.integrate(model, q0, c)
            D = pin.dIntegrate(model, q0, c, pin.ARG1)[s:s + 3, s:s + 3]
            F = np.zeros((3, 3))
            for a in range(3):
                for b in range(a + 1, 3):
                    F[a, b] = bi.curvature(bundle, q, ("shoulder", a), ("shoulder", b))[0]
                    F[b, a] = -F[a, b]
            pulled = D[:, 0] @ F @ D[:, 1]  # F(dexp e_x, dexp e_y)
            flux += pulled * wu * u * rho * rho * 2 * math.pi / n_phi
    assert abs(flux) > 1e-3
    assert abs(holonomy[0] + flux) < STOKES
