r"""An independent reference for the compass gait's return map, written here without pinocchio.

The compass gait (Goswami, Thuilot and Espiau 1998; Garcia et al.'s notation for the strike) in the
package's coordinates: stance-leg and swing-leg angles :math:`\theta_1, \theta_2` from the downward
vertical, positive with the foot towards +x, the stance foot at the origin, the hip at
:math:`l(-\sin\theta_1, \cos\theta_1)`, leg masses m at b = l - a below the hip, hip mass m_h. From the
Lagrangian (kinetic energy of three point masses, plus the legs' rotational inertia I that the model
gives its point masses):

.. math::
    \begin{bmatrix} (m_h + m) l^2 + m a^2 + I & -m l b \cos(\theta_1 - \theta_2) \\
    -m l b \cos(\theta_1 - \theta_2) & m b^2 + I \end{bmatrix} \ddot\theta
    = \begin{bmatrix} m l b \sin(\theta_1 - \theta_2)\,\dot\theta_2^2 + (m_h l + m a + m l)\,g \sin\theta_1 \\
    -m l b \sin(\theta_1 - \theta_2)\,\dot\theta_1^2 - m b\,g \sin\theta_2 \end{bmatrix}.

The swing foot strikes the slope where :math:`h = \cos(\theta_1 + \gamma) - \cos(\theta_2 + \gamma) = 0`
(once it is ahead of the stance foot), a plastic impact of the four-coordinate system (x, z, theta_1, theta_2)
onto the swing foot at rest, :math:`M(v^+ - v^-) = J^T\Lambda`, :math:`J v^+ = 0`, then the legs swap. The
variational equations use the exact Jacobian of this closed form by complex-step differentiation
(:math:`\partial f/\partial x_i = \mathrm{Im}\, f(x + i\,\varepsilon e_i)/\varepsilon`, no cancellation), are
integrated by scipy's DOP853 at rtol = atol = 1e-13, and the strike enters through its saltation matrix,
read at the strike: :math:`DP = D\Delta\,(I - f^- \nabla h^T / \nabla h^T f^-)\,\Phi`. Its own Newton
finds the fixed point; its multipliers are DP's eigenvalues without the strike's exact zero.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import bundleimpact as bi
from bundleimpact.gait.walker import Walker

M_HIP, M_LEG, A, L, G = 10.0, 5.0, 0.5, 1.0, 9.81
B = L - A
INERTIA = 1e-12 * M_LEG * L**2  # the model's point masses carry this rotational inertia (pinocchio wants one)
CLEARANCE = 0.05  # the walker's strike rule: the swing foot this far ahead along the slope
CS = 1e-30  # complex step


def _f(x: np.ndarray) -> np.ndarray:
    """The stance flow (theta_1, theta_2, theta_1', theta_2') -> its rate; complex-analytic."""
    t1, t2, w1, w2 = x
    c, s = np.cos(t1 - t2), np.sin(t1 - t2)
    m11 = (M_HIP + M_LEG) * L**2 + M_LEG * A**2 + INERTIA
    m12 = -M_LEG * L * B * c
    m22 = M_LEG * B**2 + INERTIA
    r1 = M_LEG * L * B * s * w2**2 + (M_HIP * L + M_LEG * A + M_LEG * L) * G * np.sin(t1)
    r2 = -M_LEG * L * B * s * w1**2 - M_LEG * B * G * np.sin(t2)
    det = m11 * m22 - m12 * m12
    return np.array([w1, w2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det])


def _jac(fun, x: np.ndarray) -> np.ndarray:
    """Exact Jacobian by complex steps."""
    return np.column_stack([np.imag(fun(x + 1j * CS * e)) / CS for e in np.eye(len(x))])


def _strike(x: np.ndarray) -> np.ndarray:
    """The plastic heel strike and the leg swap: (theta_1, theta_2, w_1, w_2)^- -> the new stance leg first."""
    t1, t2, w1, w2 = x
    # the four coordinates (x, z, theta_1, theta_2), hip at (x, z): masses' Jacobians
    jh = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=complex)
    j1 = np.array([[1, 0, B * np.cos(t1), 0], [0, 1, B * np.sin(t1), 0]])
    j2 = np.array([[1, 0, 0, B * np.cos(t2)], [0, 1, 0, B * np.sin(t2)]])
    M = M_HIP * jh.T @ jh + M_LEG * (j1.T @ j1 + j2.T @ j2) + np.diag([0, 0, INERTIA, INERTIA])
    J = np.array([[1, 0, 0, L * np.cos(t2)], [0, 1, 0, L * np.sin(t2)]])  # the swing foot
    v = np.array([-L * np.cos(t1) * w1, -L * np.sin(t1) * w1, w1, w2])  # the stance foot at rest
    K = np.block([[M, J.T], [J, np.zeros((2, 2))]])
    vp = np.linalg.solve(K, np.concatenate([M @ v, np.zeros(2)]))[:4]
    return np.array([t2, t1, vp[3], vp[2]])


def _guard_gradient(x: np.ndarray, slope: float) -> np.ndarray:
    return np.array([-math.sin(x[0] + slope), math.sin(x[1] + slope), 0.0, 0.0])


def reference_step(x0: np.ndarray, slope: float) -> tuple[np.ndarray, np.ndarray]:
    """(P(x0), DP(x0)) of the closed-form compass gait."""

    def rhs(_t, y):  # noqa: ANN001, ANN202
        x, Phi = y[:4], y[4:].reshape(4, 4)
        return np.concatenate([_f(x).real, (_jac(_f, x) @ Phi).ravel()])

    def hit(_t, y):  # noqa: ANN001, ANN202
        t1, t2 = y[0], y[1]
        ahead = L * (math.sin(t2) - math.sin(t1)) * math.cos(slope) + L * (math.cos(t1) - math.cos(t2)) * \
            math.sin(slope)  # (p_swing - p_stance) . downhill tangent
        return math.cos(t1 + slope) - math.cos(t2 + slope) if ahead > CLEARANCE else 1.0

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 10.0), np.concatenate([x0, np.eye(4).ravel()]), method="DOP853", rtol=1e-13,
                    atol=1e-13, events=[hit])
    y = sol.y_events[0][0]
    x, Phi = y[:4], y[4:].reshape(4, 4)
    f_minus, dh = _f(x).real, _guard_gradient(x, slope)
    D = _jac(_strike, x) @ (np.eye(4) - np.outer(f_minus, dh) / (dh @ f_minus)) @ Phi
    return _strike(x).real, D


def reference_cycle(guess: np.ndarray, slope: float) -> tuple[np.ndarray, np.ndarray]:
    """The fixed point by Newton on the reference map, and its multipliers (the strike's zero dropped)."""
    x = guess
    for _ in range(20):
        px, D = reference_step(x, slope)
        if np.linalg.norm(px - x) < 1e-12:
            break
        x = x - np.linalg.solve(D - np.eye(4), px - x)
    mult = np.linalg.eigvals(D)
    mult = mult[np.argsort(-np.abs(mult))]
    return x, mult


@pytest.fixture(scope="module")
def compass():
    return bi.load("compass_gait")


def test_reference_flow_is_the_models_flow(compass):
    """The closed form and pinocchio's pinned stance agree at random states (sanity of the reference's conventions)."""
    from bundleimpact.gait.sensitivity import _stance_dynamics

    walker = Walker(compass, math.radians(3.0))
    stance = _stance_dynamics(walker, "left_foot")
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = rng.uniform(-0.6, 0.6, 4)
        q, v = walker.lift(x)
        assert np.abs(stance.acceleration(q, v)[2:] - _f(x)[2:].real).max() < 1e-9


@pytest.mark.parametrize("degrees", [3.0, 4.0])
def test_compass_gait_multipliers_agree_with_the_independent_reference(compass, degrees):
    """Done-when of issue 9: the fixed point and the multipliers of the package (pinocchio's constraint-dynamics
    derivatives, saltation, the quotient section) against the closed-form reference to 1e-9, and the
    package reports exactly the three multipliers of the quotient (the strike's zero is not one of them)."""
    slope = math.radians(degrees)
    cycle = bi.gait.find_limit_cycle(compass, slope=slope)
    x, mult = reference_cycle(cycle.fixed_point + 1e-4, slope)
    assert abs(mult[-1]) < 1e-10  # the reference's own DP: the strike's zero
    assert np.abs(cycle.fixed_point - x).max() < 1e-9
    assert len(cycle.multipliers) == 3
    assert np.abs(np.sort_complex(cycle.multipliers) - np.sort_complex(mult[:3])).max() < 1e-9
    assert np.abs(mult[:3]).min() > 1e-3  # nothing small left among them


def test_compass_gait_return_map_jacobian_agrees_off_the_cycle(compass):
    """DP at a state off the cycle, entry by entry, against the reference (both exact: 1e-9)."""
    slope = math.radians(3.0)
    x = np.array([0.21867, -0.32339, -1.09238, -0.37737]) + np.array([0.01, -0.005, 0.02, 0.01])
    jac = bi.gait.poincare_jacobian(Walker(compass, slope), x)
    px, D = reference_step(x, slope)
    assert np.abs(jac.image - px).max() < 1e-10
    assert np.abs(jac.jacobian - D).max() < 1e-9 * max(1.0, np.abs(D).max())


def test_compass_gait_agrees_with_drake(compass):
    """Drake 1.58's CompassGait (its own C++ dynamics, witness and collision dynamics; numbers written by
    ``/work/drake-venv/bin/python tests/drake_compass_gait.py tests/data/drake_compass_gait.json``, which the
    suite cannot run): the fixed point (Drake's angles are the negatives of ours), the step period, and the
    multipliers, which Drake gives only through central differences (step 1e-5 at accuracy 1e-13: ~1e-7)."""
    doc = json.loads((Path(__file__).parent / "data" / "drake_compass_gait.json").read_text())
    assert doc["drake"] == "1.58.0" and doc["residual"] < 1e-12
    cycle = bi.gait.find_limit_cycle(compass, slope=math.radians(doc["slope_deg"]))
    assert np.abs(cycle.fixed_point + np.array(doc["fixed_point"])).max() < 1e-9
    assert abs(cycle.period - doc["period"]) < 1e-9
    drake = np.array(doc["multipliers_re"]) + 1j * np.array(doc["multipliers_im"])
    assert np.abs(np.sort_complex(cycle.multipliers) - np.sort_complex(drake)).max() < 1e-6
