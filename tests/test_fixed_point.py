"""The one Newton, multiplier computation and continuation (`bundleimpact._fixed_point`) behind every
periodic-orbit search: on maps with closed-form fixed points, then on the four walkers and the table ball.

The small maps below are built so that their fixed points, multipliers and bifurcation parameters are known
in closed form; on the walkers the references are independent of the core (the hybrid simulator's return
map, `bi.gait.poincare_jacobian`'s exact DP).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact._fixed_point import Coordinates, central, multipliers, newton
from bundleimpact.gait.walker import Walker

SLOPES = {"compass_gait": math.radians(3.0), "rimless_wheel": math.radians(5.0), "kneed_walker": 0.0504,
          "simplest_walker": 0.009}


def _exact(image, jacobian):  # noqa: ANN001, ANN202
    return Coordinates(lambda x: (image(x), None), lambda x, _: jacobian(x))


def test_newton_converges_quadratically_to_a_closed_form_fixed_point():
    """P(x) = (cos x1, x0 / 2 + 0.3): the fixed point solves x0 = cos(x0 / 2 + 0.3); e_{k+1} <= e_k^2 (the
    constant of P'' is below 1 here) until the residual reaches the tolerance."""
    P = _exact(lambda x: np.array([math.cos(x[1]), x[0] / 2 + 0.3]),
               lambda x: np.array([[0.0, -math.sin(x[1])], [0.5, 0.0]]))
    x, history = newton(P, np.array([0.5, 0.5]), tol=1e-14, max_iter=20)
    assert x[0] == pytest.approx(math.cos(x[0] / 2 + 0.3), abs=1e-15) and x[1] == pytest.approx(x[0] / 2 + 0.3)
    e = np.array(history)
    assert e[-1] <= 1e-14 and len(e) >= 4
    big = e[:-1] > 1e-7
    assert big.sum() >= 2 and (e[1:][big] <= e[:-1][big] ** 2).all(), e


def test_newton_lands_on_a_family_where_a_multiplier_is_one_and_names_a_fold_where_there_is_no_fixed_point():
    """P(x) = (x0, x1 / 2 + 1): every (x0, 2) is fixed (a conserved x0, DP - I singular): the least-squares step
    keeps x0 and reaches x1 = 2 in one step. P(x) = x + x^2 + 1 has no fixed point, and DP - I = 2x is singular
    at x = 0, where Newton cannot move: the one error line says so."""
    P = _exact(lambda x: np.array([x[0], x[1] / 2 + 1]), lambda x: np.diag([1.0, 0.5]))
    x, history = newton(P, np.array([0.7, -3.0]), tol=1e-14, max_iter=5)
    assert x == pytest.approx([0.7, 2.0], abs=1e-15) and len(history) == 2
    Q = _exact(lambda x: x + x**2 + 1, lambda x: np.diag(1 + 2 * x))
    with pytest.raises(bi.BundleImpactError, match=r"^no fixed point from this guess: .* after 4 Newton steps .*"
                                                   r"a multiplier at 1 \(a fold\)$"):
        newton(Q, np.zeros(1), tol=1e-12, max_iter=4)


def test_multipliers_are_the_eigenvalues_by_decreasing_modulus():
    """A rotation by 1 rad scaled by 0.9, beside 0.95 and -0.2: (0.95, the pair 0.9 e^{-+i} in numpy's order,
    -0.2); equal moduli keep numpy's order (a stable sort)."""
    R = 0.9 * np.array([[math.cos(1.0), -math.sin(1.0)], [math.sin(1.0), math.cos(1.0)]])
    J = np.zeros((4, 4))
    J[:2, :2], J[2, 2], J[3, 3] = R, -0.2, 0.95
    mu = multipliers(J)
    assert mu[0] == pytest.approx(0.95) and mu[3] == pytest.approx(-0.2)
    assert np.abs(mu[1:3]) == pytest.approx([0.9, 0.9]) and mu[1] == np.conj(mu[2])
    pair = np.linalg.eigvals(R)
    assert mu[1] == pair[0] and mu[2] == pair[1]


def test_central_differences_against_the_closed_form_jacobian():
    """f(x) = (x0^3 x1, sin x1): the error of step h is h^2 f''' / 6 = h^2 x1 (entry (0, 0)) and h^2 cos(x1) / 6."""
    x, h = np.array([0.4, 1.3]), 1e-4
    J = central(lambda y: np.array([y[0] ** 3 * y[1], math.sin(y[1])]), x, h)
    exact = np.array([[3 * x[0] ** 2 * x[1], x[0] ** 3], [0.0, math.cos(x[1])]])
    assert np.abs(J - exact).max() < 2 * h**2 * x[1]


@pytest.fixture(scope="module", params=sorted(SLOPES))
def walker_cycle(request):
    robot = bi.load(request.param)
    walker = Walker(robot, SLOPES[request.param])
    return walker, bi.gait.find_limit_cycle(robot, slope=SLOPES[request.param])


def test_every_walkers_gait_is_a_fixed_point_of_the_simulator_with_the_exact_multipliers(walker_cycle):
    """The compass gait, the point-mass wheel (KKT stance), the kneed walker (knee strike, latches) and the
    simplest walker (infinitesimal feet), all through the one Newton on the walker's shape coordinates: the gait is
    a fixed point of the hybrid simulator's return map (an independent integration, DOP853 at the walker's
    tolerances) and its multipliers are those of poincare_jacobian's exact DP there, on the post-strike section."""
    walker, cycle = walker_cycle
    image, run = walker.return_map(cycle.fixed_point)
    assert np.abs(image - cycle.fixed_point).max() < 1e-9
    assert cycle.period == pytest.approx(run.t_final, abs=1e-9)
    exact = bi.gait.floquet_multipliers(bi.gait.poincare_jacobian(walker, cycle.fixed_point))
    assert np.abs(cycle.multipliers - exact).max() < 1e-12


def test_every_walkers_newton_converges_quadratically(walker_cycle):
    """From the gait's shape scaled by 1.03: the residual sequence of the exact Newton has e_{k+1} <= 10 e_k^2
    (measured 0.1 .. 6 e_k^2) while e_k is above 1e-7, and it ends on the same gait."""
    walker, cycle = walker_cycle
    again = bi.gait.find_limit_cycle(walker.robot, slope=walker.slope, guess=1.03 * cycle.fixed_point)
    e = np.array(again.residuals)
    assert e[-1] <= 1e-10 and again.iterations == len(e)
    big = e[:-1] > 1e-7
    assert big.sum() >= 2 and (e[1:][big] <= 10 * e[:-1][big] ** 2).all(), e
    assert np.abs(again.fixed_point - cycle.fixed_point).max() < 1e-10


def test_the_table_balls_newton_converges_quadratically():
    """find_periodic_orbit on the ball and a table of Gamma = 1.45 (the exact Jacobian), from 4 ms and 5 cm/s off
    the closed form: the same one Newton, e_{k+1} <= 10 e_k^2."""
    ball = bi.load("bouncing_ball")
    g, w, e, gamma = 9.81, 2 * math.pi, 0.5, 1.45
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * g / w**2, frequency=w)
    t0 = math.acos(math.pi * (1 - e) / (1 + e) / gamma) / w + 0.004
    orbit = bi.find_periodic_orbit(ball, [bi.Reset(table, impact=table.impact(e))], 0,
                                   (t0, [table.height(t0) + 0.01], [g / 2 - 0.05]), period=1.0)
    r = np.array(orbit.residuals)
    assert orbit.method == "exact" and r[-1] <= 1e-10 and len(r) >= 3
    big = r[:-1] > 1e-6
    assert big.sum() >= 1 and (r[1:][big] <= 10 * r[:-1][big] ** 2).all(), r


class _Doubling:
    """P(x; p) = (-(1 + p) x0 + x0^3, x1 / 2): the fixed point 0 has the multiplier -(1 + p), through -1 at
    p = 0 (a period doubling); a `bundleimpact.gait.continuation._Family` stand-in."""

    parameter = "p"

    def evaluate(self, x, p, k):  # noqa: ANN001, ANN201
        from types import SimpleNamespace

        from bundleimpact.gait.continuation import _Point

        image = np.array([-(1 + p) * x[0] + x[0] ** 3, 0.5 * x[1]])
        D = np.array([[-(1 + p) + 3 * x[0] ** 2, 0.0], [0.0, 0.5]])
        jac = SimpleNamespace(image=image, section_basis=np.eye(2))
        return _Point(np.asarray(x, float), float(p), [jac], D, np.array([-x[0], 0.0]))

    def multipliers(self, pt):  # noqa: ANN001, ANN201
        from bundleimpact.gait.continuation import _Family

        return _Family.multipliers(self, pt)

    def fixed(self, x, p, k, tol):  # noqa: ANN001, ANN201
        from bundleimpact.gait.continuation import _Family

        return _Family.fixed(self, x, p, k, tol)


def test_the_continuation_locates_a_period_doubling_and_ends_at_the_window():
    """From p = -0.5 to 0.4 along x = 0: one period doubling, at p = 0 to LOCATE_TOL (Brent's method on
    prod(1 + mu) = -p (1/2 + 1)), its multiplier -1; the family ends with a point at p = 0.4 exactly."""
    from bundleimpact.gait.continuation import _branch

    fam = _Doubling()
    got = _branch(fam, fam.evaluate(np.zeros(2), -0.5, 1), 1, -0.5, 0.4, 0.05, 1e-6, 0.1, 60, 1e-12, None, False)
    assert [b.kind for b in got.bifurcations] == ["period-doubling"]
    pd = got.bifurcations[0]
    assert abs(pd.parameter) < 1e-10 and np.abs(pd.multipliers + 1.0).min() < 1e-10
    assert got.points[-1].p == 0.4 and got.message == "reached p = 0.4 (branch 1)"
    assert np.abs([p.state for p in got.points]).max() < 1e-12


def test_both_families_name_their_first_bifurcation_of_a_kind():
    """OrbitFamily.first and GaitFamily.first share one lookup: the first record of a kind, an unknown kind
    refused with the valid ones, a kind not met refused with the family's message."""
    fold = bi.gait.Bifurcation("fold", 0.5, 1, np.zeros(2), np.ones(2))
    doubling = bi.gait.Bifurcation("period-doubling", 0.7, 1, np.zeros(2), -np.ones(2))
    family = bi.OrbitFamily(np.array([0.0]), (), np.zeros((1, 2)), (fold, doubling, fold), "reached stop = 1")
    assert family.first("fold") is fold and family.first("period-doubling") is doubling
    with pytest.raises(bi.UnknownNameError, match="neimark-sacker"):
        family.first("hopf")
    with pytest.raises(bi.BundleImpactError, match=r"no neimark-sacker point \(reached stop = 1\)"):
        family.first("neimark-sacker")
