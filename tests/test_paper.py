"""The paper's motivating example, the pendulum on a cart, reproduced formula by formula.

Velocity order is pinocchio's, [x, theta]; parameters are drawn at random.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_close

import bundleimpact as bi

SEEDS = range(5)


def cart_case(seed: int):
    rng = np.random.default_rng(seed)
    M, m, l = rng.uniform(0.5, 3.0), rng.uniform(0.1, 2.0), rng.uniform(0.3, 1.5)  # noqa: E741
    robot = bi.load("pendulum_cart", M=M, m=m, l=l)
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    return rng, (M, m, l), robot, bundle


def state(rng, x=None, th=None):
    x = rng.uniform(-1, 1) if x is None else x
    th = rng.uniform(-math.pi, math.pi) if th is None else th
    return np.array([x, math.cos(th), math.sin(th)]), th, rng.normal(size=2)


def momenta(M, m, l, th, v):  # noqa: E741
    xd, thd = v
    return m * l * thd * math.cos(th) + (M + m) * xd, m * l**2 * thd + m * l * xd * math.cos(th)


@pytest.mark.parametrize("seed", SEEDS)
def test_metric_connection_and_horizontal_space(seed):
    rng, (M, m, l), robot, bundle = cart_case(seed)
    q, th, v = state(rng)
    # g = m l^2 dth^2 + m l cos th (dx dth + dth dx) + (M + m) dx^2
    assert_close(bundle.mass_matrix(q), [[M + m, m * l * math.cos(th)], [m * l * math.cos(th), m * l**2]], atol=1e-12)
    assert_close(bundle.locked_inertia(q), [[M + m]], atol=1e-12)
    p_x, p_th = momenta(M, m, l, th, v)
    assert_close(bundle.momentum(q, v), [p_x], atol=1e-12)
    assert_close(bundle.mass_matrix(q) @ v, [p_x, p_th], atol=1e-12)
    alpha = ((M + m) * v[0] + m * l * v[1] * math.cos(th)) / (M + m)
    assert_close(bundle.connection(q, v), [alpha], atol=1e-12)
    assert_close(bundle.connection_form(q), [[1.0, m * l * math.cos(th) / (M + m)]], atol=1e-12)
    # horizontal space: span(d/dth - m l cos th / (M+m) d/dx)
    w = np.array([-m * l * math.cos(th) / (M + m), 1.0])
    assert_close(bundle.connection(q, w), [0.0], atol=1e-12)
    assert_close(bundle.horizontal(q, w), w, atol=1e-12)
    assert_close(bundle.vertical(q, np.array([1.0, 0.0])), [1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_interior_impact(seed):
    """S = {alpha} x R: eq. (inner_cart) in velocities, eq. (outer_cart_first) in momenta, A preserved."""
    rng, (M, m, l), robot, bundle = cart_case(seed)
    alpha = rng.uniform(-2.5, 2.5)
    guard = bi.JointGuard(robot, "theta", alpha)
    impact = bi.ElasticImpact(guard)
    q, th, v = state(rng, th=alpha)
    xd, thd = v
    assert_close(impact(q, v), [xd + 2 * m * l / (M + m) * thd * math.cos(th), -thd], atol=1e-12)
    p_x, p_th = momenta(M, m, l, th, v)
    p_plus = impact.momenta(q, np.array([p_x, p_th]))
    assert_close(p_plus, [p_x, -p_th + 2 * m * l / (M + m) * p_x * math.cos(th)], atol=1e-11)
    report = bi.classify(bundle, guard, seed=seed)
    assert report.vertical and report.invariant and report.interior
    assert not report.exterior and not report.horizontal
    assert report.connection == "preserved"
    assert report.preserved_residual < 1e-12


@pytest.mark.parametrize("seed", SEEDS)
def test_exterior_impact(seed):
    """S = S^1 x {z}: eq. (outer_cart) in velocities and its momenta form; A changed, not horizontal."""
    rng, (M, m, l), robot, bundle = cart_case(seed)
    z = rng.uniform(-1, 1)
    wall = bi.FrameGuard(robot, "cart", normal=[1.0, 0.0, 0.0], offset=z)
    impact = bi.ElasticImpact(wall)
    q, th, v = state(rng, x=z)
    xd, thd = v
    assert_close(impact(q, v), [-xd, thd + 2 / l * xd * math.cos(th)], atol=1e-12)
    p_x, p_th = momenta(M, m, l, th, v)
    assert_close(impact.momenta(q, np.array([p_x, p_th])), [-p_x + 2 / l * p_th * math.cos(th), p_th], atol=1e-11)
    report = bi.classify(bundle, wall, seed=seed)
    assert report.exterior and not report.interior and not report.vertical and not report.invariant
    assert not report.horizontal and not report.shape_kept  # not the identity on thdot (Theorem 1)
    assert report.connection == "changed"


@pytest.mark.parametrize("seed", SEEDS)
def test_horizontal_impact_reverses_the_connection(seed):
    """f = m l/(M+m) sin th + x: p -> p + eps (m l cos th/(M+m), 1), eps = -2 p_x; alpha -> -alpha."""
    rng, (M, m, l), robot, bundle = cart_case(seed)
    c = rng.uniform(-0.5, 0.5)
    k = m * l / (M + m)

    def f(q):
        return k * q[2] + q[0] - c

    def df(q):  # [x, theta] order; d(sin th)/dth = cos th
        return np.array([1.0, k * q[1]])

    guard = bi.FunctionGuard(robot, f, df, name="f")
    impact = bi.ElasticImpact(guard)
    q, th, v = guard.project(state(rng)[0]), None, rng.normal(size=2)
    th = math.atan2(q[2], q[1])
    p_x, p_th = momenta(M, m, l, th, v)
    eps = -2 * p_x
    assert_close(impact.momenta(q, np.array([p_x, p_th])), [p_x + eps, p_th + eps * k * math.cos(th)], atol=1e-11)
    alpha = bundle.connection(q, v)[0]
    assert_close(impact(q, v), [v[0] - 2 * alpha, v[1]], atol=1e-12)  # thdot kept, xdot - 2 alpha
    assert_close(bundle.connection(q, impact(q, v)), [-alpha], atol=1e-12)
    report = bi.classify(bundle, guard, seed=seed)
    assert report.horizontal and report.shape_kept and report.exterior and not report.vertical
    assert report.connection == "reversed" and report.reversed_residual < 1e-12
    assert report.connection_factor == pytest.approx(-1.0, abs=1e-12)
    # f is the integral of the connection: A = 0 keeps f constant (f is the x of the centre of mass)
    com = bi.ComGuard(robot, [1.0, 0.0, 0.0], c)
    assert_close(com.value(q), 0.0, atol=1e-12)
    assert_close(com.gradient(q), df(q), atol=1e-12)


def test_restitution_scales_the_reversal():
    """With restitution e the horizontal impact maps A to -e A (the paper's proof with 2 -> 1 + e)."""
    rng, (M, m, l), robot, bundle = cart_case(7)
    guard = bi.ComGuard(robot, [1.0, 0.0, 0.0], 0.1)
    for e in (0.0, 0.3, 0.8, 1.0):
        report = bi.classify(bundle, guard, impact=bi.ElasticImpact(guard, restitution=e))
        assert report.connection_factor == pytest.approx(-e, abs=1e-12)
        assert report.shape_kept
        assert report.connection == ("reversed" if e == 1.0 else "changed")
