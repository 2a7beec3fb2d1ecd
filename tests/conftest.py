"""Shared fixtures and the one closeness helper of the suite."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi


def assert_close(actual, expected, rtol: float = 0.0, atol: float = 1e-10, what: str = "") -> None:
    """Assert |actual - expected| <= atol + rtol |expected| elementwise; NaN anywhere fails."""
    a = np.asarray(actual, dtype=float)
    b = np.asarray(expected, dtype=float)
    assert a.shape == b.shape, f"{what}: shapes differ {a.shape} vs {b.shape}"
    assert np.isfinite(a).all(), f"{what}: actual has non-finite entries"
    assert np.isfinite(b).all(), f"{what}: expected has non-finite entries"
    err = np.abs(a - b)
    bound = atol + rtol * np.abs(b)
    worst = float((err - bound).max()) if err.size else 0.0
    assert worst <= 0.0, f"{what}: max error {err.max():.3e} exceeds atol={atol:.0e}, rtol={rtol:.0e}"


def random_q(robot: bi.Robot, rng: np.random.Generator) -> np.ndarray:
    """A configuration near q0 with a random root placement (independent of the library's sampler)."""
    model = robot.model
    q = pin.integrate(model, np.array(robot.q0), 0.4 * rng.standard_normal(model.nv))
    if robot.root == "free-flyer":
        q[:3] = rng.uniform(-1.5, 1.5, 3)
        q[3:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.exp3(rng.standard_normal(3)), np.zeros(3)))[3:]
    elif robot.root == "planar":
        a = rng.uniform(-math.pi, math.pi)
        q[:4] = [rng.uniform(-2, 2), rng.uniform(-2, 2), math.cos(a), math.sin(a)]
    return q


@pytest.fixture(scope="session")
def talos() -> bi.Robot:
    return bi.load("talos")


@pytest.fixture(scope="session")
def anymal() -> bi.Robot:
    return bi.load("anymal")


@pytest.fixture(scope="session")
def cart() -> bi.Robot:
    return bi.load("pendulum_cart")


@pytest.fixture(scope="session")
def trot_first_swing() -> bi.legged.ScenarioRun:
    """0.65 s of solo12's trot: the landing and the first lift-offs (tests/test_legged.py, tests/test_touchdown.py;
    read it, never change it)."""
    return bi.legged.run_scenario("solo12_trot", t_final=0.65)


@pytest.fixture(scope="session")
def trot_run() -> bi.legged.ScenarioRun:
    """1.5 s of the trot: the landing, the stand, two swings of each diagonal pair (tests/test_legged.py,
    tests/test_legged_balance.py; read it, never change it)."""
    return bi.legged.run_scenario("solo12_trot", t_final=1.5)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
