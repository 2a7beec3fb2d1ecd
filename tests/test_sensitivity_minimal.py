r"""Exact sensitivities of the minimal-coordinate stance (`bundleimpact.gait._pinned.PinnedSystem`).

The point-mass rimless wheel (M singular), Garcia's simplest walker (infinitesimal feet, the bordered
limit system) and McGeer's kneed walker (knee latches, a knee strike inside every step): the KKT
solve and its derivatives against central differences, the wheel's return map against its closed form
derived here, Newton's quadratic convergence, and the multipliers on the quotient section.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact.gait._pinned import MassSplit, PinnedFlow, PinnedSystem
from bundleimpact.gait.cycles import default_guess, rimless_wheel_parameters
from bundleimpact.gait.sensitivity import poincare_jacobian
from bundleimpact.gait.walker import Walker

STEP = 1e-6  # central differences of float64 maps: truncation ~1e-12 |f'''|, round-off ~1e-10 |f|


def _central(f, x, h=STEP):
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


@pytest.fixture(scope="module")
def wheel():
    return bi.load("rimless_wheel")


@pytest.fixture(scope="module")
def simplest():
    return bi.load("simplest_walker")


@pytest.fixture(scope="module")
def kneed():
    return bi.load("kneed_walker")


def _systems():
    out = []
    for name in ("rimless_wheel", "simplest_walker", "kneed_walker", "compass_gait"):
        robot = bi.load(name)
        walker = Walker(robot, 0.05)
        split = walker.split or MassSplit(robot)
        sets = [[walker.contacts[walker.spec.feet[0]]]]
        if walker.locks:
            sets.append([walker.contacts[walker.spec.feet[0]], walker.locks[walker.spec.knees[0]]])
        out += [(name, split, s) for s in sets]
    return out


@pytest.mark.parametrize(("name", "split", "contacts"), _systems(), ids=lambda x: x if isinstance(x, str) else "")
def test_kkt_solution_and_its_derivatives_match_central_differences(name, split, contacts):
    """At random unit-size states: the solve satisfies the pinned dynamics; da/dq, da/dv (pinocchio's RNEA and
    frame-acceleration derivatives through -K^-1 dR) and the strike's dv+/dq, dv+/dv- match central differences."""
    rng = np.random.default_rng(5)
    model = split.model
    q0 = rng.uniform(-0.5, 0.5, model.nq)
    system = PinnedSystem(split, contacts, q0)
    for _ in range(2):
        q, v = rng.uniform(-0.5, 0.5, model.nq), rng.uniform(-1.0, 1.0, model.nv)
        a, lam, _ = system.solve(q, v)
        data = model.createData()
        J = system.jacobian(q, data)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        gamma = np.concatenate([c.drift(data) for c in contacts])
        assert np.abs(J @ a + gamma).max() < 1e-12  # the contacts do not accelerate
        if not len(system.E):  # without infinitesimal bodies: M a + b = J^T lambda
            residual = pin.rnea(model, data, q, v, a) - J.T @ lam
            assert np.abs(residual).max() < 1e-10 * max(1.0, np.abs(lam).max())
        _, da_dq, da_dv = system.derivatives(q, v)
        scale = max(1.0, np.abs(da_dq).max())
        assert np.abs(da_dq - _central(lambda y, v=v: system.solve(y, v)[0], q)).max() < 1e-7 * scale
        assert np.abs(da_dv - _central(lambda y, q=q: system.solve(q, y)[0], v)).max() < 1e-7 * scale
        v_plus, dq, dv = system.impact_derivatives(q, v)
        assert np.abs(system.jacobian(q, data) @ v_plus).max() < 1e-12
        assert np.abs(dq - _central(lambda y, v=v: system.impact(y, v)[0], q)).max() < 1e-7 * max(1, np.abs(dq).max())
        linear = _central(lambda y, q=q: system.impact(q, y)[0], v, 1e-2)  # linear in v-: no truncation error
        assert np.abs(dv - linear).max() < 1e-9


def test_the_simplest_walkers_limit_system_borders_the_swing_leg(simplest):
    """The infinitesimal swing leg moves no heavy body and no contact: it is the border E of the KKT system,
    whose multiplier sigma vanishes; the stance leg is not (it carries the hip)."""
    walker = Walker(simplest, 0.009)
    system = PinnedSystem(walker.split, [walker.contacts["left_foot"]], simplest.q0)
    right = simplest.model.joints[simplest.joint_id("right_hip")].idx_v
    assert list(system.E) == [right]


def test_one_factorisation_per_evaluation_and_no_svd(monkeypatch, wheel):
    """PinnedFlow.acceleration is one LU solve of the KKT matrix: no SVD, no least squares, no M^-1."""
    walker = Walker(wheel, 0.05)
    flow = PinnedFlow(wheel, walker.split)
    q, v = walker.lift(np.array([-0.3, 1.0]))
    flow.set_contacts([walker.contacts["spoke0"]], q)
    calls = []
    real = np.linalg.solve
    monkeypatch.setattr(np.linalg, "solve", lambda *a, **k: calls.append(a[0].shape) or real(*a, **k))

    def refuse(*a, **k):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError("no SVD or least squares in an evaluation")

    for name in ("svd", "lstsq", "pinv", "inv", "eigh"):
        monkeypatch.setattr(np.linalg, name, refuse)
    flow.acceleration(0.0, q, v)
    assert calls == [(5, 5)]  # nv + 2 contact rows


@pytest.mark.parametrize("degrees", [4.5, 6.0])
def test_point_mass_wheel_map_is_linear_in_the_squared_speed(wheel, degrees):
    r"""The closed form, derived: on a stance the hub swings as a pendulum of length l about the spoke's foot,
    :math:`\tfrac12 l^2\omega^2 + g l \cos\theta` constant from :math:`\theta = \gamma - \alpha` to
    :math:`\gamma + \alpha` (:math:`\alpha = \pi/N`), so :math:`\omega_-^2 = \omega_+^2 + K`,
    :math:`K = 4 (g/l)\sin\gamma\sin\alpha`; the plastic strike keeps the point mass's angular momentum about the
    new foot, :math:`\omega_+' = \cos(2\alpha)\,\omega_-`. So :math:`u = \omega_+^2` maps by
    :math:`u' = c^2 (u + K)`, :math:`c = \cos 2\alpha`: linear, of slope :math:`c^2`, and in
    :math:`\omega`: :math:`\partial\omega'/\partial\omega = c\,\omega / \sqrt{\omega^2 + K}`,
    and at a fixed start (the slope moves only the next strike, at :math:`\theta = \gamma + \alpha`)
    :math:`\partial\omega'/\partial\gamma = c\,(g/l)\sin(\gamma + \alpha) / \sqrt{\omega^2 + K}`; the fixed
    point's multiplier is :math:`c^2` (Done-when of issue 9: to 1e-9)."""
    slope = math.radians(degrees)
    p = rimless_wheel_parameters(wheel)
    alpha, g, length = math.pi / p["spokes"], p["gravity"], p["length"]
    c, K = math.cos(2 * alpha), 4 * (g / length) * math.sin(slope) * math.sin(alpha)
    walker = Walker(wheel, slope)
    x = default_guess(wheel, slope) * np.array([1.0, 1.3])  # 30 % faster than the steady state
    jac = poincare_jacobian(walker, x)
    w = abs(x[1])
    assert jac.section_jacobian.shape == (1, 1)
    assert abs(jac.image[1]) == pytest.approx(c * math.sqrt(w * w + K), abs=1e-10)
    assert jac.section_jacobian[0, 0] == pytest.approx(c * w / math.sqrt(w * w + K), abs=1e-10)
    dw_dslope = c * (g / length) * math.sin(slope + alpha) / math.sqrt(w * w + K)
    assert abs(jac.slope_derivative[1]) == pytest.approx(dw_dslope, abs=1e-9)
    cycle = bi.gait.find_limit_cycle(wheel, slope=slope)
    assert len(cycle.multipliers) == 1
    assert cycle.multipliers[0] == pytest.approx(c * c, abs=1e-9)
    closed = bi.gait.rimless_wheel_steady_state(slope=slope, **p)
    assert abs(cycle.period - closed.period) <= 1e-10 * closed.period


def test_simplest_walker_jacobian_matches_fourth_order_differences(simplest):
    """DP of the exact infinitesimal limit against fourth-order central differences of the same map, step 1e-4
    (truncation ~3e-6 of |DP| ~ 40 here, the step 3e-4 gives 3e-4: fourth order; integration noise ~1e-12 / 1e-4)."""
    walker = Walker(simplest, 0.009)
    x = default_guess(simplest, 0.009) + 0.003
    jac = poincare_jacobian(walker, x)
    assert np.abs(jac.image - walker.return_map(x)[0]).max() < 1e-10

    def image(y):  # noqa: ANN001, ANN202
        return poincare_jacobian(walker, y).image

    h = 1e-4
    fd = np.column_stack([(8 * (image(x + h * e) - image(x - h * e)) - (image(x + 2 * h * e) - image(x - 2 * h * e)))
                          / (12 * h) for e in np.eye(4)])
    assert np.abs(jac.jacobian - fd).max() < 2e-6 * np.abs(fd).max()


def test_kneed_walker_jacobian_through_its_knee_strike(kneed):
    """Two impacts a step (the knee strike inside it, then the heel strike): DP against central differences of
    the hybrid simulator's map (step 2e-6, below KNEE_LOCK_TOL so a perturbed latched knee stays latched), and
    exactly the three multipliers of the quotient (both knees are latched at the section: angle and rate)."""
    slope = 0.0504
    cycle = bi.gait.find_limit_cycle(kneed, slope=slope)
    assert cycle.jacobian is not None and len(cycle.multipliers) == 3
    walker = Walker(kneed, slope, rtol=1e-13, atol=1e-13)
    x = cycle.fixed_point
    jac = poincare_jacobian(walker, x, tol=1e-13)
    fd = _central(lambda y: walker.return_map(y)[0], x, 2e-6)
    assert np.abs(jac.jacobian - fd).max() < 1e-7 * np.abs(fd).max()
    B = jac.section_basis
    central = np.linalg.eigvals(B.T @ fd @ B)
    assert np.abs(np.sort_complex(central) - np.sort_complex(cycle.multipliers)).max() < 1e-7
    assert np.abs(cycle.multipliers).min() > 1e-3  # no zero left from the latches or the strike


@pytest.mark.parametrize("name", ["rimless_wheel", "simplest_walker"])
def test_newton_on_the_minimal_stance_converges_quadratically(name):
    """e_{k+1} <= C e_k^2 with one constant C = 50 at every step (a linear rate r would need C > r / e_k, which
    grows without bound), and the last order of convergence log(e_{k+1}/e_k) / log(e_k/e_{k-1}) is above 1.8."""
    robot = bi.load(name)
    slope = math.radians(5.0) if name == "rimless_wheel" else 0.009
    guess = default_guess(robot, slope) * (np.array([1.0, 1.2]) if name == "rimless_wheel" else 1.02)
    cycle = bi.gait.find_limit_cycle(robot, slope=slope, guess=guess)
    e = list(cycle.residuals)
    assert cycle.jacobian is not None and len(e) >= 3 and e[0] > 1e-3, e
    assert math.log(e[-1] / e[-2]) / math.log(e[-2] / e[-3]) > 1.8, e
    assert all(e[k + 1] < 50 * e[k] ** 2 for k in range(len(e) - 1)), e
