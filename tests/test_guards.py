"""Guards: values against pinocchio, gradients against central differences on the manifold, projection."""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close

import bundleimpact as bi

EPS = 1e-6


def fd_gradient(guard: bi.Guard, q: np.ndarray) -> np.ndarray:
    """Central differences of guard.value on the manifold, (h(q + e_i) - h(q - e_i)) / 2 eps."""
    model = guard.robot.model
    g = np.empty(model.nv)
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = EPS
        g[i] = (guard.value(pin.integrate(model, q, e)) - guard.value(pin.integrate(model, q, -e))) / (2 * EPS)
    return g


def random_q(robot: bi.Robot, rng: np.random.Generator, spread: float = 0.4) -> np.ndarray:
    model = robot.model
    q = pin.integrate(model, np.array(robot.q0), spread * rng.standard_normal(model.nv))
    if robot.root == "free-flyer":
        q[:3] = rng.uniform(-1.0, 1.0, 3)
    return q


def frame_point(robot: bi.Robot, q: np.ndarray, frame: str, point=(0.0, 0.0, 0.0)) -> np.ndarray:
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    oMf = d.oMf[robot.model.getFrameId(frame)]
    return oMf.rotation @ np.asarray(point, dtype=float) + oMf.translation


def cart_q(x: float, th: float) -> np.ndarray:
    return np.array([x, math.cos(th), math.sin(th)])


# ------------------------------------------------------------- joint guards
@pytest.mark.parametrize("limit", ["lower", "upper"])
@pytest.mark.parametrize("joint", ["leg_left_4_joint", "arm_right_1_joint"])
def test_revolute_joint_guard(talos, joint, limit, rng):
    guard = bi.JointGuard(talos, joint, 0.35, limit=limit)
    jmodel = talos.model.joints[talos.model.getJointId(joint)]
    sign = 1.0 if limit == "lower" else -1.0
    for _ in range(3):
        q = random_q(talos, rng)
        assert guard.value(q) == pytest.approx(sign * (q[jmodel.idx_q] - 0.35), abs=1e-15)
        dh = guard.gradient(q)
        assert_close(dh, fd_gradient(guard, q), atol=1e-7, what="revolute guard gradient")
        expected = np.zeros(talos.model.nv)
        expected[jmodel.idx_v] = sign
        assert_close(dh, expected, atol=0.0)
        v = rng.standard_normal(talos.model.nv)
        assert guard.rate(q, v) == pytest.approx(sign * v[jmodel.idx_v], abs=1e-15)


@pytest.mark.parametrize("limit", ["lower", "upper"])
def test_prismatic_joint_guard(cart, limit, rng):
    guard = bi.JointGuard(cart, "x", -0.4, limit=limit)
    sign = 1.0 if limit == "lower" else -1.0
    for _ in range(3):
        q = cart_q(rng.uniform(-2, 2), rng.uniform(-3, 3))
        assert guard.value(q) == pytest.approx(sign * (q[0] + 0.4), abs=1e-15)
        assert_close(guard.gradient(q), fd_gradient(guard, q), atol=1e-7)
        assert_close(guard.gradient(q), [sign, 0.0], atol=0.0)


@pytest.mark.parametrize("limit", ["lower", "upper"])
@pytest.mark.parametrize(
    "value, angle",
    [(0.3, 1.0), (math.pi - 0.1, -math.pi + 0.05), (-math.pi + 0.1, math.pi - 0.05), (2.0, -2.5), (0.0, math.pi)],
    ids=["plain", "wrap+", "wrap-", "far", "opposite"],
)
def test_continuous_joint_guard_wraps(cart, value, angle, limit):
    guard = bi.JointGuard(cart, "theta", value, limit=limit)
    sign = 1.0 if limit == "lower" else -1.0
    q = cart_q(0.2, angle)
    # the angle difference taken in (-pi, pi]
    d = (angle - value + math.pi) % (2 * math.pi) - math.pi
    if abs(abs(d) - math.pi) > 1e-9:
        assert guard.value(q) == pytest.approx(sign * d, abs=1e-12)
        assert abs(guard.value(q)) <= math.pi
        assert_close(guard.gradient(q), fd_gradient(guard, q), atol=1e-7, what="continuous guard gradient")
    assert_close(guard.gradient(q), [0.0, sign], atol=0.0)
    # on the surface exactly at the limit, also across the branch cut
    assert guard.value(cart_q(0.2, value)) == pytest.approx(0.0, abs=1e-12)
    assert guard.value(cart_q(0.2, value + 2 * math.pi)) == pytest.approx(0.0, abs=1e-12)


def test_continuous_joint_guard_near_the_branch_cut(cart):
    guard = bi.JointGuard(cart, "theta", math.pi - 0.01)
    # 0.02 rad past the limit, across +-pi: a small positive value, not ~2 pi
    assert guard.value(cart_q(0.0, -math.pi + 0.01)) == pytest.approx(0.02, abs=1e-12)
    assert guard.value(cart_q(0.0, math.pi - 0.03)) == pytest.approx(-0.02, abs=1e-12)


@pytest.mark.parametrize("value", [4.0, -4.0, 2 * math.pi, 7.0, math.nextafter(math.pi, 4.0)])
def test_a_continuous_joint_guard_outside_the_circle_is_refused(cart, value):
    """theta >= 4 was taken as theta >= 4 - 2 pi without a word: refused, naming the angle on the circle."""
    with pytest.raises(bi.InvalidInputError, match=r"continuous joint 'theta' must be an angle in \[-pi, pi\]") as info:
        bi.JointGuard(cart, "theta", value, limit="upper")
    assert f"write {math.remainder(value, 2 * math.pi):.6g} for that angle" in str(info.value)


def test_the_ends_of_the_circle_and_a_revolute_joint_beyond_pi_are_kept(cart, talos):
    for end in (math.pi, -math.pi):
        assert bi.JointGuard(cart, "theta", end).limit_value == end
    guard = bi.JointGuard(talos, "arm_right_1_joint", 4.0)  # a joint with limits: a coordinate, not an angle
    q = np.array(talos.q0)
    iq = talos.model.joints[talos.joint_id("arm_right_1_joint")].idx_q
    assert guard.value(q) == q[iq] - 4.0


def test_joint_guard_errors(talos, cart):
    with pytest.raises(bi.UnknownNameError) as info:
        bi.JointGuard(talos, "root_joint", 0.0)
    assert "leg_left_4_joint" in str(info.value)
    with pytest.raises(bi.UnknownNameError):
        bi.JointGuard(talos, "no_such_joint", 0.0)
    with pytest.raises(bi.InvalidInputError):
        bi.JointGuard(cart, "x", 0.0, limit="both")
    with pytest.raises(bi.InvalidInputError):
        bi.JointGuard(cart, "x", math.nan)


# ------------------------------------------------------------- frame guards
@pytest.mark.parametrize(("robot", "frame", "normal", "says"), [
    ("pendulum_cart", "universe", [0, 0, 1], "frame 'universe' is fixed to the world, so it cannot move along"),
    ("pendulum_cart", "world", [1, 0, 0], "frame 'world' is fixed to the world, so it cannot move along"),
    ("ur5", "base_link", [0, 0, 1], "frame 'base_link' is fixed to the world"),
    ("solo12", "universe", [0, 0, 1], "frame 'universe' is fixed to the world"),
    ("pendulum_cart", "cart", [0, 0, 1], "frame 'cart' cannot move along the normal [0.0, 0.0, 1.0]: dh = 0 at q0"),
    ("pendulum_cart", "cart", [0, 1, 0], "frame 'cart' cannot move along the normal [0.0, 1.0, 0.0]"),
])
def test_a_frame_that_cannot_move_along_the_normal_is_refused(robot, frame, normal, says):
    """Its h is constant: classify found no point on it ("could not find 8 points") and simulate ran silently."""
    r = bi.load(robot)
    with pytest.raises(bi.InvalidInputError, match=re.escape(says)):
        bi.FrameGuard(r, frame, normal, 0.1)


def test_a_frame_that_moves_along_the_normal_somewhere_is_kept(cart):
    """The cart slides along x only: any normal with an x part is a surface; the bob swings in x-z."""
    for normal in ([1, 0, 0], [1, 0, 1], [0.01, 1, 0]):
        bi.FrameGuard(cart, "cart", normal, 0.1)
    bi.FrameGuard(cart, "bob", [0, 0, 1], -0.5)


@pytest.mark.parametrize(
    "normal, offset, point",
    [
        ([0, 0, 1], 0.0, [0, 0, 0]),
        ([0, 0, 1], 0.05, [0.1, -0.05, 0.02]),
        ([1, 2, 0], -0.3, [0, 0, 0]),
        ([0.3, -1.0, 0.5], 0.2, [0.12, 0.07, -0.03]),
    ],
    ids=["height", "height-point", "wall", "slope-point"],
)
def test_frame_guard_talos_sole(talos, normal, offset, point, rng):
    guard = bi.FrameGuard(talos, "left_sole_link", normal, offset, point=point)
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    assert_close(guard.normal, n, atol=1e-15)
    for _ in range(3):
        q = random_q(talos, rng)
        p = frame_point(talos, q, "left_sole_link", point)
        assert_close(guard.position(q), p, atol=1e-12, what="guarded point")
        assert guard.value(q) == pytest.approx(n @ p - offset, abs=1e-12)
        assert_close(guard.gradient(q), fd_gradient(guard, q), atol=1e-7, what="frame guard gradient")


@pytest.mark.parametrize("frame", ["LF_FOOT", "RH_FOOT"])
def test_frame_guard_anymal_foot(anymal, frame, rng):
    guard = bi.FrameGuard(anymal, frame, [0, 0, 1], point=[0.0, 0.0, -0.02])
    for _ in range(3):
        q = random_q(anymal, rng)
        assert guard.value(q) == pytest.approx(frame_point(anymal, q, frame, [0, 0, -0.02])[2], abs=1e-12)
        assert_close(guard.gradient(q), fd_gradient(guard, q), atol=1e-7)


def test_frame_guard_on_the_cart(cart, rng):
    guard = bi.FrameGuard(cart, "cart", [1, 0, 0], 0.5)
    bob = bi.FrameGuard(cart, "bob", [0, 0, 1])
    for _ in range(3):
        x, th = rng.uniform(-2, 2), rng.uniform(-3, 3)
        q = cart_q(x, th)
        assert guard.value(q) == pytest.approx(x - 0.5, abs=1e-14)
        assert_close(guard.gradient(q), [1.0, 0.0], atol=1e-14)
        # bob height -l cos th, l = 0.7
        assert bob.value(q) == pytest.approx(-0.7 * math.cos(th), abs=1e-14)
        assert_close(bob.gradient(q), [0.0, 0.7 * math.sin(th)], atol=1e-14)


def test_frame_guard_errors(talos):
    with pytest.raises(bi.UnknownNameError) as info:
        bi.FrameGuard(talos, "left_foot")
    assert "left_sole_link" in str(info.value)
    for normal in ([0, 0, 0], [0, 1], [np.nan, 0, 1]):
        with pytest.raises(bi.InvalidInputError):
            bi.FrameGuard(talos, "left_sole_link", normal)
    with pytest.raises(bi.InvalidInputError):
        bi.FrameGuard(talos, "left_sole_link", point=[0, 0])
    with pytest.raises(bi.InvalidInputError):
        bi.FrameGuard(talos, "left_sole_link", offset=math.inf)


# ---------------------------------------------------------- function guards
def _com_height(robot):
    data = robot.model.createData()

    def h(q):
        return float(pin.centerOfMass(robot.model, data, q)[2]) - 0.8

    def dh(q):
        return pin.jacobianCenterOfMass(robot.model, data, q)[2].copy()

    return h, dh


def test_function_guard_default_gradient(talos, rng):
    h, dh = _com_height(talos)
    guard = bi.FunctionGuard(talos, h)
    assert guard.name == "h"
    for _ in range(3):
        q = random_q(talos, rng)
        assert guard.value(q) == h(q)
        assert_close(guard.gradient(q), dh(q), atol=1e-7, what="default gradient vs jacobianCenterOfMass")


def test_function_guard_user_gradient(talos, rng):
    h, dh = _com_height(talos)
    calls = []

    def counted(q):
        calls.append(1)
        return dh(q)

    guard = bi.FunctionGuard(talos, h, counted, name="com height")
    assert guard.name == "com height"
    q = random_q(talos, rng)
    assert_close(guard.gradient(q), dh(q), atol=0.0)
    assert calls, "the user gradient is used"
    assert_close(guard.gradient(q), fd_gradient(guard, q), atol=1e-7)
    v = rng.standard_normal(talos.model.nv)
    assert guard.rate(q, v) == pytest.approx(float(dh(q) @ v), abs=1e-12)


def test_function_guard_on_the_manifold(cart, rng):
    """h in terms of the angle: the tangent gradient is d/dtheta, not d/dcos or d/dsin."""
    guard = bi.FunctionGuard(cart, lambda q: q[0] + math.atan2(q[2], q[1]) ** 2)
    for _ in range(3):
        x, th = rng.uniform(-1, 1), rng.uniform(-3, 3)
        assert_close(guard.gradient(cart_q(x, th)), [1.0, 2 * th], atol=1e-7)


def test_function_guard_errors(cart):
    q = cart_q(0.0, 0.3)
    with pytest.raises(bi.InvalidInputError):
        bi.FunctionGuard(cart, 3.0)
    with pytest.raises(bi.InvalidInputError):
        bi.FunctionGuard(cart, lambda q: q[0], gradient="no")
    with pytest.raises(bi.InvalidInputError):
        bi.FunctionGuard(cart, lambda q: q[:2]).value(q)
    with pytest.raises(bi.InvalidInputError):
        bi.FunctionGuard(cart, lambda q: math.nan).value(q)
    with pytest.raises(bi.InvalidInputError):
        bi.FunctionGuard(cart, lambda q: q[0], lambda q: np.ones(3)).gradient(q)


@pytest.mark.parametrize("h_out, dh_out", [("x", "ab"), (True, ["a", "b"]), (1j, [1j, 0.0]), ([0.0, 1.0], np.ones(3)),
                                           (None, None)])
def test_function_guard_refuses_what_its_functions_return(cart, h_out, dh_out):
    """Strings or lists from h or dh raised numpy's ValueError, a bool passed as 1.0, complex lost its imaginary."""
    q = cart_q(0.1, 0.2)
    with pytest.raises(bi.InvalidInputError, match=r"h\(q\) must be a real number"):
        bi.FunctionGuard(cart, lambda q: h_out).value(q)
    with pytest.raises(bi.InvalidInputError, match=r"gradient\(q\) must be a real array of shape \(2,\)"):
        bi.FunctionGuard(cart, lambda q: q[0], lambda q: dh_out).gradient(q)
    assert bi.FunctionGuard(cart, lambda q: q[:1]).value(q) == 0.1  # a one-entry array is its entry


@pytest.mark.parametrize("step", [0.0, -1e-6, math.nan, math.inf, "1e-6", None])
def test_function_guard_refuses_a_bad_difference_step(cart, step):
    """step = 0 once divided by zero in the central differences (a silent nan gradient)."""
    with pytest.raises(bi.InvalidInputError, match="step"):
        bi.FunctionGuard(cart, lambda q: q[0], step=step)


def test_project_refuses_bad_options(cart):
    guard = bi.JointGuard(cart, "x", 0.0)
    for option in ({"tol": 0.0}, {"tol": math.nan}, {"max_iter": 0}, {"max_iter": 2.5}):
        with pytest.raises(bi.InvalidInputError):
            guard.project(cart_q(0.3, 0.1), **option)
    assert abs(guard.value(guard.project(cart_q(0.3, 0.1)))) <= bi.tolerances.PROJECT_TOL


def test_com_guard_gradient(anymal, rng):
    guard = bi.ComGuard(anymal, [0.0, 1.0, 1.0], 0.1)
    n = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    d = anymal.model.createData()
    for _ in range(2):
        q = random_q(anymal, rng)
        assert guard.value(q) == pytest.approx(n @ pin.centerOfMass(anymal.model, d, q) - 0.1, abs=1e-12)
        assert_close(guard.gradient(q), fd_gradient(guard, q), atol=1e-7)


_GUARDS = {
    "joint": lambda cart: bi.JointGuard(cart, "theta", 0.3),
    "frame": lambda cart: bi.FrameGuard(cart, "cart", [1, 0, 0], 0.2, point=[0.0, 0.0, 0.1]),
    "com": lambda cart: bi.ComGuard(cart, [0, 0, 1], -0.1),
    "function": lambda cart: bi.FunctionGuard(cart, lambda q: q[0] - 0.1),
}
_BAD_Q = {
    "column": cart_q(0.1, 0.2)[:, None],  # pinocchio reads an (nq, 1) array as q: once a silent number
    "short": np.zeros(2),  # JointGuard read past it (IndexError), pinocchio dumped its C++ check
    "nan": np.array([0.1, np.nan, 0.0]),
    "off the circle": np.array([0.1, 2.0, 0.0]),  # atan2 gives an angle anyway: once a silent number
    "strings": ["a", "b", "c"],
    "none": None,
}


@pytest.mark.parametrize("bad", list(_BAD_Q), ids=list(_BAD_Q))
@pytest.mark.parametrize("kind", list(_GUARDS))
def test_every_guard_refuses_a_bad_state_in_one_line(cart, kind, bad):
    """value, gradient and rate check q (and v) cheaply, then fully: one InvalidInputError naming q or v."""
    guard = _GUARDS[kind](cart)
    q, v = cart_q(0.1, 0.2), np.array([0.5, -1.0])
    for call in (guard.value, guard.gradient, lambda x: guard.rate(x, v)):
        with pytest.raises(bi.InvalidInputError, match=r"^q ") as info:
            call(_BAD_Q[bad])
        assert "\n" not in str(info.value)
    for bad_v in (np.array([0.5, np.inf]), np.zeros(3), np.zeros((2, 1)), None):
        with pytest.raises(bi.InvalidInputError, match=r"^v "):
            guard.rate(q, bad_v)
    assert guard.rate(q, v) == pytest.approx(float(guard.gradient(q) @ v), abs=0.0)


@pytest.mark.parametrize("value", [True, None, "0.1", 1j, np.array([0.1, 0.2])])
def test_guard_numbers_must_be_real(cart, value):
    """Bools and 0-d junk were once read as numbers (True as 1.0), arrays raised numpy's TypeError."""
    with pytest.raises(bi.InvalidInputError, match="value"):
        bi.JointGuard(cart, "theta", value)
    with pytest.raises(bi.InvalidInputError, match="offset"):
        bi.FrameGuard(cart, "cart", [1, 0, 0], value)
    with pytest.raises(bi.InvalidInputError, match="offset"):
        bi.ComGuard(cart, [0, 0, 1], value)
    for bad in (["a", "b", "c"], np.zeros((3, 1)), [value] * 3):
        with pytest.raises(bi.InvalidInputError, match="normal"):
            bi.ComGuard(cart, bad)
        with pytest.raises(bi.InvalidInputError, match="point"):
            bi.FrameGuard(cart, "cart", point=bad)


# --------------------------------------------------------------- projection
@pytest.mark.parametrize(
    "make",
    [
        lambda r: bi.FrameGuard(r["talos"], "left_sole_link", [0, 0, 1], 0.02),
        lambda r: bi.FrameGuard(r["talos"], "right_sole_link", [1, 1, 0], 0.1, point=[0.05, 0, 0]),
        lambda r: bi.FrameGuard(r["anymal"], "LF_FOOT", [0, 0, 1], 0.0),
        lambda r: bi.JointGuard(r["talos"], "leg_left_4_joint", 0.5, limit="upper"),
        lambda r: bi.JointGuard(r["cart"], "theta", math.pi - 0.05),
        lambda r: bi.FunctionGuard(r["cart"], lambda q: q[0] - q[2]),
    ],
    ids=["sole-height", "sole-wall", "foot", "revolute", "continuous", "function"],
)
def test_project_lands_on_the_surface(talos, anymal, cart, make, rng):
    guard = make({"talos": talos, "anymal": anymal, "cart": cart})
    robot = guard.robot
    for _ in range(3):
        q = random_q(robot, rng, spread=0.2) if robot is not cart else cart_q(rng.uniform(-1, 1), rng.uniform(-3, 3))
        out = guard.project(q)
        assert out.shape == q.shape
        assert pin.isNormalized(robot.model, out, 1e-12)
        assert abs(guard.value(out)) < 1e-12
        if isinstance(guard, bi.FrameGuard):
            p = frame_point(robot, out, guard.frame, guard.point)
            assert abs(guard.normal @ p - guard.offset) < 1e-12, "independent check of h on the projection"
        # nearby: a few Newton steps, not a jump across the space
        assert np.linalg.norm(pin.difference(robot.model, q, out)) < 2.0


def test_project_keeps_a_point_already_on_the_surface(cart):
    guard = bi.JointGuard(cart, "x", 0.3)
    q = cart_q(0.3, 1.0)
    assert_close(guard.project(q), q, atol=0.0)


def test_vanishing_gradient_raises(cart):
    flat = bi.FunctionGuard(cart, lambda q: 1.0)
    q = cart_q(0.1, 0.2)
    with pytest.raises(bi.GuardError, match="vanishing"):
        flat.checked_gradient(q)
    with pytest.raises(bi.GuardError):
        flat.project(q)
    # a double root: h = x^2, dh = 2x vanishes on S
    square = bi.FunctionGuard(cart, lambda q: q[0] ** 2, lambda q: np.array([2 * q[0], 0.0]))
    with pytest.raises(bi.GuardError):
        square.checked_gradient(cart_q(0.0, 0.2))
    with pytest.raises(bi.GuardError):
        bi.ElasticImpact(square)(cart_q(0.0, 0.2), np.array([1.0, 0.0]))
    # check=False: the non-finite gradient is what this test hands checked_gradient (the construction check refuses it)
    nan = bi.FunctionGuard(cart, lambda q: q[0], lambda q: np.array([np.nan, 0.0]), check=False)
    with pytest.raises(bi.GuardError):
        nan.checked_gradient(q)


def test_project_gives_up(cart):
    # h = x^2 + 1 never vanishes: Newton runs into the minimum, where dh = 0, or out of steps
    guard = bi.FunctionGuard(cart, lambda q: q[0] ** 2 + 1.0, lambda q: np.array([2 * q[0], 0.0]))
    with pytest.raises(bi.GuardError):
        guard.project(cart_q(0.7, 0.0))


def test_check_on_surface(cart):
    guard = bi.JointGuard(cart, "x", 0.3)
    guard.check_on_surface(cart_q(0.3, 1.0))
    guard.check_on_surface(cart_q(0.3 + 5e-9, 1.0))
    with pytest.raises(bi.GuardError, match="not on guard"):
        guard.check_on_surface(cart_q(0.31, 1.0))
    with pytest.raises(bi.GuardError):
        guard.check_on_surface(cart_q(0.3 + 1e-6, 1.0), tol=1e-7)
    for tol in ("1e-7", None, math.nan, 0.0):  # a string raised numpy's TypeError, NaN refused every q as off S
        with pytest.raises(bi.InvalidInputError, match="tol"):
            guard.check_on_surface(cart_q(0.3, 1.0), tol=tol)


def test_the_runs_guard_samples_equal_guard_value(rng):
    """The event loop's sampling (`_Run._h`, `_Run._rate`) of frame guards reads the flow's kinematics at a step's
    end and one kinematics pass per other configuration: the values of `Guard.value` and `Guard.rate` to
    rounding, for every guard at every configuration in turn (a pass for one never stands for another), and a
    guard of another robot goes through its own `value`."""
    from bundleimpact.hybrid._flow import Flow
    from bundleimpact.hybrid.options import SimulationOptions
    from bundleimpact.hybrid.simulate import _Run

    robot = bi.load("compass_gait")
    other = bi.load("compass_gait")
    guards = [bi.FrameGuard(robot, "left_foot", normal=[0, 0, 1]), bi.FrameGuard(robot, "right_foot", normal=[0, 0, 1]),
              bi.FrameGuard(robot, "right_foot", normal=[0.6, 0, 0.8], offset=0.1, point=[0.0, 0.0, 0.05]),
              bi.FrameGuard(other, "left_foot", normal=[0, 0, 1])]
    flow = Flow(robot)
    run = _Run(robot, flow, [], None, SimulationOptions())
    q0 = np.array(robot.q0)
    flow.set_contacts([bi.Contact(robot, "left_foot", "planar")], q0)
    for _ in range(5):
        qs = [q0 + 0.3 * rng.standard_normal(robot.model.nq) for _ in range(3)]
        flow.acceleration(0.0, qs[2], np.zeros(robot.model.nv))  # the flow's last pass: at qs[2]
        v = rng.standard_normal(robot.model.nv)
        for q in qs + qs[::-1]:
            for i, g in enumerate(guards):
                assert abs(run._h(g, 0.0, q) - g.value(q)) <= 1e-15, (g, q)
                run._rates.clear()  # `_rate` keeps the last state's: asked afresh
                assert abs(run._rate(i, g, 0.0, q, v) - g.rate(q, v)) <= 1e-14, (g, q)
