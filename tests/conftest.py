"""Shared fixtures and the one closeness helper of the suite."""

from __future__ import annotations

import numpy as np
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


@pytest.fixture(scope="session")
def talos() -> bi.Robot:
    return bi.load("talos")


@pytest.fixture(scope="session")
def anymal() -> bi.Robot:
    return bi.load("anymal")


@pytest.fixture(scope="session")
def cart() -> bi.Robot:
    return bi.load("pendulum_cart")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
