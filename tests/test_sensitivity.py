"""Exact sensitivities of a step: against central differences, the rimless wheel's closed form, saltation identities."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.gait.cycles import default_guess, rimless_wheel_parameters
from bundleimpact.gait.sensitivity import _stance_dynamics, poincare_jacobian
from bundleimpact.gait.walker import Walker

SLOPE = math.radians(3.0)
STEP = 1e-6  # central-difference step; the simulated map is integrated to 1e-11, so differences err by ~1e-5


@pytest.fixture(scope="module")
def compass():
    return bi.load("compass_gait")


@pytest.fixture(scope="module")
def wheel():
    """A hub inertia keeps M regular, so pinocchio's constrained dynamics (and their derivatives) apply."""
    return bi.load("rimless_wheel", hub_inertia=1e-4)


@pytest.fixture(scope="module")
def walker(compass):
    return Walker(compass, SLOPE)


def _central(f, x, h=STEP):
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


OFF = np.array([0.21867, -0.32339, -1.09238, -0.37737]) + np.array([0.01, -0.005, 0.02, 0.01])  # off the cycle


def test_return_map_jacobian_matches_central_differences_of_the_simulator(walker):
    """DP from the variational equations against differences of the hybrid simulator's map (another integrator)."""
    jac = poincare_jacobian(walker, OFF)
    assert np.abs(jac.image - walker.return_map(OFF)[0]).max() < 1e-9
    fd = _central(lambda x: walker.return_map(x)[0], OFF)
    assert np.abs(jac.jacobian - fd).max() < 2e-5
    assert np.abs(jac.jacobian).max() > 1.0  # not a trivially small matrix


def test_slope_derivative_matches_central_differences(compass, walker):
    jac = poincare_jacobian(walker, OFF)
    up, down = Walker(compass, SLOPE + STEP), Walker(compass, SLOPE - STEP)
    fd = (up.return_map(OFF)[0] - down.return_map(OFF)[0]) / (2 * STEP)
    assert np.abs(jac.slope_derivative - fd).max() < 2e-5
    assert np.abs(fd).max() > 0.5


@pytest.mark.parametrize("foot", ["left_foot", "right_foot"])
def test_stance_and_strike_derivatives_match_central_differences(walker, foot):
    """The pieces: pinned-stance acceleration (pinocchio's constraint derivatives) and the strike's own
    derivative, at unit-size random states (steps 1e-6 of float64 maps: errors ~1e-9)."""
    c = _stance_dynamics(walker, foot)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, v = rng.normal(size=4), rng.normal(size=4)
        _, da_dq, da_dv, _ = c.derivatives(q, v)
        assert np.abs(da_dq - _central(lambda y, v=v: c.acceleration(y, v), q)).max() < 1e-7
        assert np.abs(da_dv - _central(lambda y, q=q: c.acceleration(q, y), v)).max() < 1e-7
        v_plus, dvp_dq, dvp_dv = c.strike(q, v)
        assert np.abs(dvp_dq - _central(lambda y, v=v: c.strike(y, v)[0], q)).max() < 1e-7
        assert np.abs(dvp_dv - _central(lambda y, q=q: c.strike(q, y)[0], v)).max() < 1e-7
        # the plastic strike stops the foot: J v+ = 0 (x and z rows)
        J = walker.contacts[foot]
        data = walker.robot.model.createData()
        pin.computeJointJacobians(walker.robot.model, data, q)
        pin.updateFramePlacements(walker.robot.model, data)
        assert np.abs(J.jacobian(data) @ v_plus).max() < 1e-12


def test_saltation_maps_the_flow_before_the_strike_to_the_flow_after(walker):
    """Xi f- = f+ (the saltation matrix's defining identity), and P's image lies on the post-strike section."""
    jac = poincare_jacobian(walker, OFF)
    nv = walker.robot.model.nv
    # f- is the monodromy's flow direction: rebuild it from the strike state through the stance constraint
    c_old, c_new = _stance_dynamics(walker, "left_foot"), _stance_dynamics(walker, "right_foot")
    run = walker.step(*walker.lift(OFF), "left_foot")
    e = run.impacts[-1]
    f_minus = np.concatenate([e.v_minus, c_old.acceleration(e.q, e.v_minus)])
    f_plus = np.concatenate([e.v_plus, c_new.acceleration(e.q, e.v_plus)])
    assert np.abs(jac.saltation @ f_minus - f_plus).max() < 1e-6 * np.abs(f_plus).max()
    assert jac.saltation.shape == (2 * nv, 2 * nv)


def test_section_removes_exactly_the_strikes_zero_multiplier(walker):
    """P maps into the section g = 0, so DP has one zero eigenvalue; B^T DP B keeps the other three."""
    cycle = bi.gait.find_limit_cycle(walker.robot, slope=SLOPE)
    jac = cycle.jacobian
    full = np.linalg.eigvals(jac.jacobian)
    full = full[np.argsort(np.abs(full))]
    assert abs(full[0]) < 1e-9
    assert np.allclose(np.sort_complex(full[1:]), np.sort_complex(cycle.multipliers), atol=1e-10)
    assert jac.section_basis.shape == (4, 3)
    # DP's columns lie in the section's tangent space: the normal component vanishes
    normal = np.linalg.svd(jac.section_basis.T)[2][-1]
    assert np.abs(normal @ jac.jacobian).max() < 1e-8


def test_exact_multipliers_agree_with_central_differences(compass):
    exact = bi.gait.find_limit_cycle(compass, slope=SLOPE)
    central = bi.gait.find_limit_cycle(compass, slope=SLOPE, jacobian="central")
    assert np.abs(exact.fixed_point - central.fixed_point).max() < 1e-9
    assert np.abs(exact.multipliers - central.multipliers).max() < 1e-6  # central differences, step 1e-6


@pytest.mark.parametrize("degrees", [4.5, 6.0])
def test_rimless_wheel_map_derivative_matches_its_closed_form(wheel, degrees):
    r"""The wheel's 1-D map w+ -> c sqrt(w+^2 + K) has derivative c w+ / sqrt(w+^2 + K): at the fixed point c^2."""
    slope = math.radians(degrees)
    p = rimless_wheel_parameters(wheel)
    closed = bi.gait.rimless_wheel_steady_state(slope=slope, **p)
    alpha = math.pi / p["spokes"]
    inertia = p["mass"] * p["length"] ** 2 + p["hub_inertia"]
    c = (p["mass"] * p["length"] ** 2 * math.cos(2 * alpha) + p["hub_inertia"]) / inertia
    K = 4 * p["mass"] * p["gravity"] * p["length"] * math.sin(slope) * math.sin(alpha) / inertia
    x = default_guess(wheel, slope) * np.array([1.0, 1.3])  # 30 % faster than the steady state
    jac = poincare_jacobian(Walker(wheel, slope), x)
    w = abs(x[1])
    assert jac.section_jacobian.shape == (1, 1)
    assert jac.section_jacobian[0, 0] == pytest.approx(c * w / math.sqrt(w * w + K), abs=1e-9)
    assert abs(jac.image[1]) == pytest.approx(c * math.sqrt(w * w + K), abs=1e-9)
    cycle = bi.gait.find_limit_cycle(wheel, slope=slope)
    assert cycle.multipliers[0] == pytest.approx(closed.multiplier, abs=1e-9)


def test_newton_with_the_exact_jacobian_converges_quadratically(wheel, compass):
    """The residuals' last order log(e_{k+1}/e_k) / log(e_k/e_{k-1}) (down to tol = 1e-10) is near 2,
    and e_{k+1} <= e_k^2 on the last two steps (central differences would limit it to their own error)."""
    slope = math.radians(4.5)
    for robot, guess in ((wheel, default_guess(wheel, slope) * np.array([1.0, 1.2])),
                         (compass, np.array([0.21867, -0.32339, -1.09238, -0.37737]) + [0.02, -0.02, 0.05, 0.03])):
        cycle = bi.gait.find_limit_cycle(robot, slope=slope if robot is wheel else SLOPE, guess=guess)
        e = list(cycle.residuals[-3:])  # Newton stops below tol = 1e-10, above the noise
        assert len(e) == 3 and e[0] > 1e-4, (robot.name, cycle.residuals)
        assert math.log(e[2] / e[1]) / math.log(e[1] / e[0]) > 1.8, (robot.name, cycle.residuals)
        assert e[1] < e[0] ** 2 and e[2] < e[1] ** 2, (robot.name, cycle.residuals)


def test_sensitivity_refuses_bad_input(walker):
    with pytest.raises(bi.InvalidInputError, match="walker must be a bi.gait.Walker"):
        poincare_jacobian("compass_gait", OFF)
    with pytest.raises(bi.InvalidInputError, match="shape"):
        poincare_jacobian(walker, OFF[:3])
    with pytest.raises(bi.InvalidInputError, match="t_max"):
        poincare_jacobian(walker, OFF, t_max=-1.0)
    with pytest.raises(bi.BundleImpactError, match="no foot strike"):
        poincare_jacobian(walker, OFF, t_max=0.05)
    with pytest.raises(bi.UnknownNameError, match="central"):
        bi.gait.find_limit_cycle(walker.robot, slope=SLOPE, jacobian="forward")
