"""Impact maps: corner conditions, restitution, the paper's pendulum-cart maps, plastic contacts."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close

import bundleimpact as bi


def mass_matrix(robot, q):
    M = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


def random_q(robot, rng, spread=0.3):
    model = robot.model
    q = pin.integrate(model, np.array(robot.q0), spread * rng.standard_normal(model.nv))
    if robot.root == "free-flyer":
        q[:3] = rng.uniform(-1.0, 1.0, 3)
    return q


def cart_q(x, th):
    return np.array([x, math.cos(th), math.sin(th)])


def scaled(actual, expected, tol, what=""):
    scale = max(1.0, float(np.abs(expected).max()))
    assert_close(actual, expected, atol=tol * scale, what=what)


def elastic_closed_form(M, dh, v, e):
    Minv_dh = np.linalg.solve(M, dh)
    return v - (1 + e) * (dh @ v) / (dh @ Minv_dh) * Minv_dh


# ----------------------------------------------------- elastic, general
def _on_surface_cases(talos, anymal, rng):
    """(guard, q) pairs with q exactly on the guard (offset chosen from pinocchio's kinematics)."""
    out = []
    for _ in range(2):
        q = random_q(talos, rng)
        d = talos.model.createData()
        pin.framesForwardKinematics(talos.model, d, q)
        z = d.oMf[talos.model.getFrameId("left_sole_link")].translation[2]
        out.append((bi.FrameGuard(talos, "left_sole_link", [0, 0, 1], z), q))
        p = d.oMf[talos.model.getFrameId("right_sole_link")].act(np.array([0.1, 0.0, 0.0]))
        n = np.array([1.0, -0.5, 0.2])
        out.append((bi.FrameGuard(talos, "right_sole_link", n, n @ p / np.linalg.norm(n), point=[0.1, 0, 0]), q))
        jq = talos.model.joints[talos.model.getJointId("leg_left_4_joint")].idx_q
        out.append((bi.JointGuard(talos, "leg_left_4_joint", q[jq], limit="upper"), q))
        qa = random_q(anymal, rng)
        da = anymal.model.createData()
        pin.framesForwardKinematics(anymal.model, da, qa)
        za = da.oMf[anymal.model.getFrameId("RF_FOOT")].translation[2]
        out.append((bi.FrameGuard(anymal, "RF_FOOT", [0, 0, 1], za), qa))
    return out


@pytest.fixture(scope="module")
def surface_cases(talos, anymal):
    return _on_surface_cases(talos, anymal, np.random.default_rng(77))


def test_elastic_corner_conditions(surface_cases):
    rng = np.random.default_rng(5)
    for guard, q in surface_cases:
        robot = guard.robot
        assert abs(guard.value(q)) < 1e-12
        impact = bi.ElasticImpact(guard)
        M = mass_matrix(robot, q)
        dh = guard.gradient(q)
        v = rng.standard_normal(robot.model.nv)
        out = impact.apply(q, v)
        vp = out.v_plus
        dp = M @ (vp - v)
        # p+ - p- = lambda dh: parallel to dh, with the reported impulse
        lam = float(dp @ dh) / float(dh @ dh)
        scaled(dp, lam * dh, 1e-10, f"{guard}: p+ - p- parallel to dh")
        assert out.impulse.shape == (1,)
        assert out.impulse[0] == pytest.approx(lam, rel=1e-9, abs=1e-12)
        assert_close(out.directions, dh[None, :], atol=1e-14)
        # energy kept, normal velocity reversed
        T0, T1 = 0.5 * v @ M @ v, 0.5 * vp @ M @ vp
        assert abs(T1 - T0) <= 1e-12 * T0, f"{guard}: energy {T0} -> {T1}"
        assert float(dh @ vp) == pytest.approx(-float(dh @ v), rel=1e-10, abs=1e-12)
        scaled(vp, elastic_closed_form(M, dh, v, 1.0), 1e-11, "closed form")
        assert_close(impact(q, v), vp, atol=0.0)


def test_elastic_restitution(surface_cases):
    rng = np.random.default_rng(6)
    for guard, q in surface_cases:
        robot = guard.robot
        M = mass_matrix(robot, q)
        dh = guard.gradient(q)
        for e in rng.uniform(0.0, 1.0, 2).tolist() + [0.0]:
            impact = bi.ElasticImpact(guard, restitution=e)
            v = rng.standard_normal(robot.model.nv)
            vp = impact(q, v)
            assert float(dh @ vp) == pytest.approx(-e * float(dh @ v), rel=1e-10, abs=1e-12)
            scaled(vp, elastic_closed_form(M, dh, v, e), 1e-11, f"restitution {e}")
            dp = M @ (vp - v)
            scaled(dp, (dp @ dh) / (dh @ dh) * dh, 1e-10, "p+ - p- parallel to dh")
            # energy lost, never gained
            assert 0.5 * vp @ M @ vp <= 0.5 * v @ M @ v * (1 + 1e-12)


def test_elastic_momenta_form(surface_cases):
    rng = np.random.default_rng(7)
    for guard, q in surface_cases[:4]:
        impact = bi.ElasticImpact(guard, restitution=0.6)
        M = mass_matrix(guard.robot, q)
        v = rng.standard_normal(guard.robot.model.nv)
        scaled(impact.momenta(q, M @ v), M @ impact(q, v), 1e-10, "momenta form = M (velocity form)")


def test_elastic_is_an_involution(surface_cases):
    """e = 1: applying the map twice gives v back."""
    rng = np.random.default_rng(8)
    guard, q = surface_cases[0]
    impact = bi.ElasticImpact(guard)
    v = rng.standard_normal(guard.robot.model.nv)
    scaled(impact(q, impact(q, v)), v, 1e-10)


def test_elastic_errors(cart, talos):
    guard = bi.JointGuard(cart, "theta", 0.4)
    impact = bi.ElasticImpact(guard)
    with pytest.raises(bi.GuardError, match="not on guard"):
        impact(cart_q(0.0, 0.5), np.array([1.0, -1.0]))
    # a q within the tolerance is accepted
    impact(cart_q(0.0, 0.4 + 1e-10), np.array([1.0, -1.0]))
    with pytest.raises(bi.InvalidInputError):
        impact(cart_q(0.0, 0.4), np.array([1.0, np.nan]))
    with pytest.raises(bi.InvalidInputError):
        impact(cart_q(0.0, 0.4), np.array([1.0, 2.0, 3.0]))
    with pytest.raises(bi.InvalidInputError):
        impact(np.array([np.nan, 1.0, 0.0]), np.array([1.0, 2.0]))
    for e in (-0.1, 1.5, math.nan, "1"):
        with pytest.raises(bi.InvalidInputError):
            bi.ElasticImpact(guard, restitution=e)
    with pytest.raises(bi.InvalidInputError):
        bi.ElasticImpact("theta")


# ------------------------------------------------- the paper's pendulum cart
def _cart_cases():
    rng = np.random.default_rng(31)
    out = []
    for _ in range(4):
        M, m, l = (float(p) for p in rng.uniform([0.2, 0.05, 0.1], [5.0, 3.0, 2.5]))  # noqa: E741
        x, th = float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3))
        xdot, thdot = (float(p) for p in rng.standard_normal(2))
        out.append((M, m, l, x, th, xdot, thdot))
    return out


@pytest.mark.parametrize("M, m, l, x, th, xdot, thdot", _cart_cases())
def test_pendulum_cart_interior_map(M, m, l, x, th, xdot, thdot):  # noqa: E741
    robot = bi.load("pendulum_cart", M=M, m=m, l=l)
    impact = bi.ElasticImpact(bi.JointGuard(robot, "theta", th))
    q, v = cart_q(x, th), np.array([xdot, thdot])
    c = math.cos(th)
    expected = [xdot + 2 * m * l / (M + m) * thdot * c, -thdot]
    assert_close(impact(q, v), expected, rtol=1e-12, atol=1e-12, what="interior map")
    p_x = (M + m) * xdot + m * l * c * thdot
    p_th = m * l * c * xdot + m * l**2 * thdot
    expected_p = [p_x, -p_th + 2 * m * l / (M + m) * p_x * c]
    assert_close(impact.momenta(q, [p_x, p_th]), expected_p, rtol=1e-12, atol=1e-12, what="interior map on momenta")
    # the upper-limit guard has the opposite normal: the same map
    upper = bi.ElasticImpact(bi.JointGuard(robot, "theta", th, limit="upper"))
    assert_close(upper(q, v), expected, rtol=1e-12, atol=1e-12)


def _exterior_guards(robot, x):
    return {
        "frame": bi.FrameGuard(robot, "cart", [1.0, 0.0, 0.0], x),
        "function-user-gradient": bi.FunctionGuard(robot, lambda q: q[0] - x, lambda q: np.array([1.0, 0.0])),
        "function-fd-gradient": bi.FunctionGuard(robot, lambda q: q[0] - x),
        "wall-behind": bi.FrameGuard(robot, "cart", [-1.0, 0.0, 0.0], -x),
    }


@pytest.mark.parametrize("kind", ["frame", "function-user-gradient", "function-fd-gradient", "wall-behind"])
@pytest.mark.parametrize("M, m, l, x, th, xdot, thdot", _cart_cases())
def test_pendulum_cart_exterior_map(kind, M, m, l, x, th, xdot, thdot):  # noqa: E741
    robot = bi.load("pendulum_cart", M=M, m=m, l=l)
    impact = bi.ElasticImpact(_exterior_guards(robot, x)[kind])
    tol = 1e-8 if kind == "function-fd-gradient" else 1e-12
    q, v = cart_q(x, th), np.array([xdot, thdot])
    c = math.cos(th)
    expected = [-xdot, thdot + 2 / l * xdot * c]
    assert_close(impact(q, v), expected, rtol=tol, atol=tol, what="exterior map")
    p_x = (M + m) * xdot + m * l * c * thdot
    p_th = m * l * c * xdot + m * l**2 * thdot
    expected_p = [-p_x + 2 / l * p_th * c, p_th]
    assert_close(impact.momenta(q, [p_x, p_th]), expected_p, rtol=tol, atol=tol, what="exterior map on momenta")


# ---------------------------------------------------------- contact impacts
def _stacked_jacobian(robot, q, frames, rows):
    d = robot.model.createData()
    return np.vstack([
        pin.computeFrameJacobian(robot.model, d, q, robot.model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:rows]
        for f in frames
    ])


CONTACTS = [
    ("talos", ["left_sole_link", "right_sole_link"], "flat"),
    ("talos", ["left_sole_link", "right_sole_link"], "point"),
    ("talos", ["right_sole_link"], "flat"),
    ("anymal", ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"], "point"),
    ("anymal", ["LF_FOOT", "RH_FOOT"], "point"),
]


@pytest.mark.parametrize("restitution", [0.0, 0.35, 1.0])
@pytest.mark.parametrize("name, frames, contact", CONTACTS, ids=[f"{n}-{len(f)}x{c}" for n, f, c in CONTACTS])
def test_contact_impact(talos, anymal, name, frames, contact, restitution):
    robot = {"talos": talos, "anymal": anymal}[name]
    rows = 3 if contact == "point" else 6
    impact = bi.ContactImpact(robot, frames, restitution=restitution, kind=contact)
    rng = np.random.default_rng(len(frames) * 10 + rows + int(restitution * 100))
    for _ in range(3):
        q = random_q(robot, rng)
        v = rng.standard_normal(robot.model.nv)
        out = impact.apply(q, v)
        vp = out.v_plus
        J = _stacked_jacobian(robot, q, frames, rows)
        assert J.shape == (rows * len(frames), robot.model.nv)
        assert_close(out.directions, J, atol=1e-12, what="reported contact Jacobian")
        assert_close(impact.jacobian(q), J, atol=1e-12)
        # Newton's restitution on the normal (world z) rows only; tangential rows and torques stop
        normal = np.zeros(J.shape[0])
        normal[2::rows] = 1.0
        target = -restitution * normal * np.minimum(J @ v, 0.0)  # approaching contacts rebound
        scaled(J @ vp, target, 1e-12, "J v+ = -e (n . J v-) n")
        M = mass_matrix(robot, q)
        assert out.impulse.shape == (rows * len(frames),)
        scaled(M @ (vp - v), J.T @ out.impulse, 1e-10, "M (v+ - v-) = J^T impulse")
        Minv_JT = np.linalg.solve(M, J.T)
        closed = v + Minv_JT @ np.linalg.solve(J @ Minv_JT, target - J @ v)
        scaled(vp, closed, 1e-10, "closed form")
        if restitution == 0.0:  # the plastic impact is a mass-orthogonal projection: it never gains energy
            assert 0.5 * vp @ M @ vp <= 0.5 * v @ M @ v * (1 + 1e-12)
        assert_close(impact(q, v), vp, atol=0.0)


def test_contact_momenta_form(anymal):
    impact = bi.ContactImpact(anymal, ["LF_FOOT", "RH_FOOT"], restitution=0.2)
    rng = np.random.default_rng(12)
    q = random_q(anymal, rng)
    v = rng.standard_normal(anymal.model.nv)
    M = mass_matrix(anymal, q)
    scaled(impact.momenta(q, M @ v), M @ impact(q, v), 1e-10)


def test_contact_single_frame_name(talos):
    impact = bi.ContactImpact(talos, "left_sole_link", kind="flat")
    assert impact.frames == ["left_sole_link"]


def test_contact_errors(talos):
    with pytest.raises(bi.UnknownNameError) as info:
        bi.ContactImpact(talos, ["left_foot"])
    assert "left_sole_link" in str(info.value)
    with pytest.raises(bi.InvalidInputError):
        bi.ContactImpact(talos, [])
    with pytest.raises(bi.UnknownNameError, match="point, planar, flat"):  # an unknown name lists the valid ones
        bi.ContactImpact(talos, ["left_sole_link"], kind="2d")
    with pytest.raises(bi.InvalidInputError):
        bi.ContactImpact(talos, ["left_sole_link"], restitution=2.0)
    impact = bi.ContactImpact(talos, ["left_sole_link"])
    v = np.zeros(talos.model.nv)
    v[3] = np.nan
    with pytest.raises(bi.InvalidInputError):
        impact(np.array(talos.q0), v)
    with pytest.raises(bi.InvalidInputError):
        impact(np.array(talos.q0)[:-1], np.zeros(talos.model.nv))


@pytest.mark.parametrize("e", [True, False, np.True_, 1j, None, np.array([0.5, 0.5])])
def test_restitution_is_a_real_number(cart, e):
    """A bool was read as e = 1 or 0 (isinstance(True, int)): refused, like the other non-numbers."""
    with pytest.raises(bi.InvalidInputError, match="restitution"):
        bi.ElasticImpact(bi.JointGuard(cart, "theta", 0.4), restitution=e)
    with pytest.raises(bi.InvalidInputError, match="restitution"):
        bi.ContactImpact(cart, ["cart"], restitution=e, kind="planar")


def test_contact_arguments_are_refused_in_one_line(talos, anymal):
    foot = "left_sole_link"
    for kind in (["point"], None, 3):  # unhashable kinds raised TypeError
        with pytest.raises(bi.UnknownNameError, match="valid contact kind names: point, planar, flat"):
            bi.Contact(talos, foot, kind)
        with pytest.raises(bi.UnknownNameError, match="valid contact kind names"):
            bi.ContactImpact(talos, [foot], kind=kind)
    for normal in (["a", "b", "c"], np.zeros((3, 1)), np.zeros(3), [0.0, 0.0, np.nan]):
        with pytest.raises(bi.InvalidInputError, match="^normal ") as info:
            bi.Contact(talos, foot, normal=normal)
        assert "\n" not in str(info.value)  # an (3, 1) array was printed on three lines
    for frames in (1.5, None, b"x", {foot}):  # a float raised "not iterable"
        with pytest.raises(bi.InvalidInputError, match="^frames must be a non-empty list"):
            bi.ContactImpact(talos, frames)
    with pytest.raises(bi.InvalidInputError, match="anymal"):  # a Contact of another robot
        bi.ContactImpact(talos, [bi.Contact(anymal, "LF_FOOT")])
    with pytest.raises(bi.InvalidInputError, match="each frame once"):
        bi.ContactImpact(talos, [foot, foot])


def test_impact_state_arguments_are_refused_in_one_line(talos):
    impact = bi.ContactImpact(talos, ["left_sole_link"])
    q, v = np.array(talos.q0), np.zeros(talos.model.nv)
    for held in (5, [1], [None], "right_sole_link"):  # raised TypeError / AttributeError
        with pytest.raises(bi.InvalidInputError, match="^held must be a list of Contacts"):
            impact.apply(q, v, held=held)
    for p in (None, ["a"] * talos.model.nv, np.zeros(3), np.full(talos.model.nv, np.nan)):  # np.asarray(p) only
        with pytest.raises(bi.InvalidInputError, match="^p "):
            impact.momenta(q, p)
    for bad_q in (q[:-1], q[:, None], np.full_like(q, np.nan), None):  # jacobian passed q to pinocchio unchecked
        with pytest.raises(bi.InvalidInputError, match="^q "):
            impact.jacobian(bad_q)
    guard = bi.FrameGuard(talos, "left_sole_link", [0, 0, 1], 0.0)
    on = guard.project(q)
    with pytest.raises(bi.InvalidInputError, match="^held must be a list of Contacts"):
        bi.ElasticImpact(guard).apply(on, v, held=[object()])
