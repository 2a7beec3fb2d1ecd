"""The bundle: locked inertia, momentum map and mechanical connection against pinocchio and closed forms."""

from __future__ import annotations

import inspect
import math
import warnings
import zlib

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close, random_q
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import bundleimpact as bi
from bundleimpact import _catalog as catalog

ROWS = {"se3": [0, 1, 2, 3, 4, 5], "se2": [0, 1, 5], "translations": [0, 1, 2], "xy": [0, 1], "yaw": [5],
        "x": [0], "y": [1], "z": [2]}
KINDS = tuple(ROWS)
TOL = 1e-10


def quiet_bundle(robot, group, **kw):
    """A Bundle, ignoring the gravity warning (tested on its own below)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bi.NotASymmetryWarning)
        return bi.Bundle(robot, group, **kw)


def seed_of(*labels) -> int:
    return zlib.crc32("/".join(map(str, labels)).encode())


def random_state(robot: bi.Robot, rng: np.random.Generator):
    return random_q(robot, rng), rng.standard_normal(robot.model.nv)


def mass_matrix(robot, q):
    M = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


def close(actual, expected, what=""):
    scale = max(1.0, float(np.abs(expected).max()))
    assert_close(actual, expected, rtol=TOL, atol=TOL * scale, what=what)


def xi_matrix(robot, q):
    """STACK.md: generators of SE(3) on a free-flyer, [oMb.actionInverse; 0]."""
    oMb = pin.XYZQUATToSE3(q[:7])
    return np.vstack([oMb.actionInverse, np.zeros((robot.model.nv - 6, 6))])


def centroidal(robot, q, v):
    """(Ig at the origin 6x6, hg at the origin 6, average spatial velocity at the origin 6) from pinocchio."""
    d = robot.model.createData()
    pin.ccrba(robot.model, d, q, v)
    oMc = pin.SE3(np.eye(3), d.com[0].copy())
    Ig, hg = d.Ig.copy(), d.hg.copy()
    average = np.linalg.solve(Ig.matrix(), hg.vector)  # at the CoM
    return oMc.act(Ig).matrix(), oMc.act(hg).vector, oMc.act(pin.Motion(average)).vector


@pytest.fixture(scope="module")
def talos0():
    return bi.load("talos", gravity=0)


@pytest.fixture(scope="module")
def robots(talos, anymal, cart):
    planar = bi.load(catalog.robots_dir() / "pendulum_cart.urdf", root="planar", validate=False)  # M singular
    # a planar root on the double pendulum: its links are off the yaw axis, so SE(2) acts freely
    planar_dp = bi.load(catalog.erd_path("double_pendulum_description/urdf/double_pendulum.urdf"), root="planar")
    return {"talos": talos, "anymal": anymal, "cart": cart, "planar_cart": planar, "planar_dp": planar_dp,
            "panda": bi.load("panda")}


@pytest.fixture(scope="module")
def ff_bundles(talos, anymal):
    out = {}
    for name, robot in (("talos", talos), ("anymal", anymal)):
        for kind in KINDS:
            out[name, kind] = quiet_bundle(robot, bi.FreeFlyerGroup(robot, kind))
    return out


# ------------------------------------------------------- SE(3) identities
@pytest.mark.parametrize("name", ["talos", "anymal"])
def test_se3_identities(ff_bundles, robots, name):
    robot, bundle = robots[name], ff_bundles[name, "se3"]
    model = robot.model
    rng = np.random.default_rng(seed_of("se3", name))
    for _ in range(3):
        q, v = random_state(robot, rng)
        M = mass_matrix(robot, q)
        Xi = xi_matrix(robot, q)
        I_xi = Xi.T @ M @ Xi
        d = model.createData()
        pin.crba(model, d, q, pin.Convention.WORLD)
        I_crba = d.oYcrb[0].matrix()
        I_g, h_g, average = centroidal(robot, q, v)
        close(I_xi, I_crba, "Xi^T M Xi vs oYcrb[0]")  # pinocchio against itself: the identities hold
        Il = bundle.locked_inertia(q)
        close(Il, I_xi, "locked inertia vs Xi^T M Xi")
        close(Il, I_crba, "locked inertia vs oYcrb[0]")
        close(Il, I_g, "locked inertia vs Ig at the origin")
        assert_close(Il, Il.T, atol=1e-12)
        assert Il[0, 0] == pytest.approx(pin.computeTotalMass(model), rel=1e-12)
        J = bundle.momentum(q, v)
        close(J, Xi.T @ M @ v, "momentum vs Xi^T M v")
        close(J, h_g, "momentum vs hg at the origin")
        A = bundle.connection(q, v)
        close(A, average, "connection vs average spatial velocity")
        close(A, np.linalg.solve(I_xi, Xi.T @ M @ v), "connection vs I^-1 J")
        Aform = bundle.connection_form(q)
        close(Aform, np.linalg.solve(I_xi, Xi.T @ M), "connection form")
        close(Aform @ v, A, "connection form @ v")
        close(bundle.generators(q), Xi, "generators")
        close(bundle.mass_matrix(q), M, "mass matrix")


@pytest.mark.parametrize("name", ["talos", "anymal"])
def test_translation_identities(ff_bundles, robots, name):
    robot, bundle = robots[name], ff_bundles[name, "translations"]
    model = robot.model
    mass = pin.computeTotalMass(model)
    rng = np.random.default_rng(seed_of("translations", name))
    for _ in range(3):
        q, v = random_state(robot, rng)
        close(bundle.locked_inertia(q), mass * np.eye(3), "locked inertia = m I3")
        d = model.createData()
        Jcom = pin.jacobianCenterOfMass(model, d, q)
        close(bundle.connection_form(q), Jcom, "connection form = Jcom")
        pin.centerOfMass(model, d, q, v)
        close(bundle.connection(q, v), d.vcom[0], "connection = vcom")
        close(bundle.momentum(q, v), mass * d.vcom[0], "momentum = m vcom")


@pytest.mark.parametrize("name", ["talos", "anymal"])
@pytest.mark.parametrize("kind", ["se2", "yaw", "xy", "x", "y", "z"])
def test_subgroup_identities(ff_bundles, robots, name, kind):
    robot, bundle = robots[name], ff_bundles[name, kind]
    B = np.eye(6)[:, ROWS[kind]]
    rng = np.random.default_rng(seed_of("sub", name, kind))
    for _ in range(3):
        q, v = random_state(robot, rng)
        M = mass_matrix(robot, q)
        Xi = xi_matrix(robot, q)
        I_g, h_g, _ = centroidal(robot, q, v)
        Il = bundle.locked_inertia(q)
        close(Il, B.T @ I_g @ B, "B^T I B")
        close(Il, (Xi @ B).T @ M @ (Xi @ B), "(Xi B)^T M (Xi B)")
        close(bundle.momentum(q, v), B.T @ h_g, "B^T J")
        close(bundle.connection(q, v), np.linalg.solve(B.T @ I_g @ B, B.T @ h_g), "connection")
        close(bundle.connection_form(q), np.linalg.solve(B.T @ I_g @ B, (Xi @ B).T @ M), "connection form")
        close(bundle.generators(q), Xi @ B, "generators")


@pytest.mark.parametrize("name", ["talos", "anymal"])
@pytest.mark.parametrize("kind", KINDS)
def test_general_path_equals_fast_path(ff_bundles, robots, name, kind):
    robot, fast = robots[name], ff_bundles[name, kind]
    G = fast.group
    general_group = bi.SymmetryGroup(robot, G.base_basis, G.joint_basis, G.names, G.periodic)
    assert general_group.is_free_flyer  # the fast path would be taken
    general_group.is_free_flyer = False
    general = quiet_bundle(robot, general_group)
    rng = np.random.default_rng(seed_of("general", name, kind))
    for _ in range(2):
        q, v = random_state(robot, rng)
        close(general.locked_inertia(q), fast.locked_inertia(q), "locked inertia")
        close(general.momentum(q, v), fast.momentum(q, v), "momentum")
        close(general.connection(q, v), fast.connection(q, v), "connection")
        close(general.connection_form(q), fast.connection_form(q), "connection form")
        close(general.horizontal(q, v), fast.horizontal(q, v), "horizontal")


# ------------------------------------------------ properties of every group
def _group(robots, spec):
    robot_name, kind, joints = spec
    robot = robots[robot_name]
    G = bi.FreeFlyerGroup(robot, kind) if kind else None
    if joints:
        J = bi.JointGroup(robot, joints)
        G = J if G is None else G * J
    return robot, G


def _id(spec):
    r, k, j = spec
    return "-".join([r] + ([k] if k else []) + (j or []))


SPECS = (
    [(r, k, None) for r in ("talos", "anymal") for k in ("se3", "se2", "translations", "yaw", "z")]
    + [
        ("cart", None, ["x"]),
        ("planar_dp", "se2", None),
        ("planar_dp", "yaw", None),
        ("planar_dp", "xy", None),
        ("panda", None, ["panda_joint1"]),
    ]
)


@pytest.fixture(scope="module")
def bundles(robots):
    return {_id(s): quiet_bundle(*_group(robots, s)) for s in SPECS}


@pytest.mark.parametrize("spec", SPECS, ids=_id)
def test_connection_properties(bundles, spec):
    bundle = bundles[_id(spec)]
    robot = bundle.robot
    rng = np.random.default_rng(seed_of("props", _id(spec)))
    k = bundle.dim
    for _ in range(3):
        q, v = random_state(robot, rng)
        X = bundle.generators(q)
        xi = rng.standard_normal(k)
        close(bundle.connection(q, X @ xi), xi, "A(xi_Q) = xi")
        hor = bundle.horizontal(q, v)
        ver = bundle.vertical(q, v)
        J = bundle.momentum(q, v)
        assert np.abs(J).max() > 1e-6, "the sample has momentum"
        scale = max(1.0, float(np.abs(J).max()))
        assert_close(bundle.momentum(q, hor), np.zeros(k), atol=TOL * scale, what="J(horizontal) = 0")
        close(hor + ver, v, "vertical + horizontal = v")
        close(ver, X @ bundle.connection(q, v), "vertical = Xi A v")
        close(bundle.connection(q, ver), bundle.connection(q, v), "A(vertical) = A(v)")
        A = bundle.connection_form(q)
        assert A.shape == (k, robot.model.nv)
        close(A @ v, bundle.connection(q, v), "connection form @ v")
        # against the definition, with pinocchio's own mass matrix
        M = mass_matrix(robot, q)
        Il = X.T @ M @ X
        close(bundle.locked_inertia(q), Il, "Xi^T M Xi")
        close(bundle.momentum(q, v), X.T @ M @ v, "Xi^T M v")
        close(bundle.connection(q, v), np.linalg.solve(Il, X.T @ M @ v), "I^-1 J")


@pytest.mark.parametrize("spec", SPECS, ids=_id)
def test_connection_equivariance(bundles, spec):
    """A(g.q) v = Ad_g A(q) v for the base factor (the tangent lift is the identity), A(g.q) = A(q) for joints."""
    bundle = bundles[_id(spec)]
    robot, G = bundle.robot, bundle.group
    B, V = G.base_basis, G.joint_basis
    rng = np.random.default_rng(seed_of("equi", _id(spec)))
    for _ in range(3):
        q, v = random_state(robot, rng)
        g = rng.standard_normal(G.dim)
        moved = G.act(g, q)
        assert np.linalg.norm(pin.difference(robot.model, q, moved)) > 1e-3
        A0, A1 = bundle.connection(q, v), bundle.connection(q=moved, v=v)
        Ad = pin.exp6(pin.Motion(B @ g)).action
        close(B @ A1, Ad @ (B @ A0), "base part: B A(gq) = Ad_g B A(q)")
        close(V @ A1, V @ A0, "joint part invariant")
        # the adjoint action on the algebra: [B; V] Ad_alg = [Ad_g B; V]
        Ad_alg = np.linalg.lstsq(np.vstack([B, V]), np.vstack([Ad @ B, V]), rcond=None)[0]
        close(np.vstack([B, V]) @ Ad_alg, np.vstack([Ad @ B, V]), "the algebra is Ad-invariant")
        close(A1, Ad_alg @ A0, "A(gq) = Ad_g A(q)")
        close(bundle.momentum(moved, v), np.linalg.solve(Ad_alg.T, bundle.momentum(q, v)), "J(gq) = Ad*_g^-1 J(q)")
        Ad_inv = np.linalg.inv(Ad_alg)
        close(bundle.locked_inertia(moved), Ad_inv.T @ bundle.locked_inertia(q) @ Ad_inv, "I(gq) = Ad^-T I(q) Ad^-1")
        close(v @ mass_matrix(robot, moved) @ v, v @ mass_matrix(robot, q) @ v, "kinetic energy invariant")


def test_equivariance_can_fail(bundles):
    """The same v at a moved q with a non-trivial Ad: the connection does change (the test above is not void)."""
    bundle = bundles["talos-se3"]
    rng = np.random.default_rng(1)
    q, v = random_state(bundle.robot, rng)
    g = np.array([0.3, -0.2, 0.1, 0.4, 0.2, -0.5])
    moved = bundle.group.act(g, q)
    assert np.abs(bundle.connection(moved, v) - bundle.connection(q, v)).max() > 1e-2


@pytest.mark.parametrize("name", ["talos", "anymal"])
def test_local_connection_form_se3(bundles, robots, name):
    bundle = bundles[f"{name}-se3"]
    robot = robots[name]
    assert bundle.fiber_indices() == (0, 1, 2, 3, 4, 5)
    rng = np.random.default_rng(seed_of("local", name))
    for _ in range(3):
        q, v = random_state(robot, rng)
        M = mass_matrix(robot, q)
        A_loc = bundle.local_connection_form(q)
        close(A_loc, np.linalg.solve(M[:6, :6], M[:6, 6:]), "A_loc = M_ff^-1 M_fs")
        oMb = pin.XYZQUATToSE3(q[:7])
        close(bundle.connection(q, v), oMb.action @ (v[:6] + A_loc @ v[6:]), "A v = Ad_oMb (v_f + A_loc v_s)")


@pytest.mark.parametrize("spec", [("cart", None, ["x"]), ("panda", None, ["panda_joint1"])],
                         ids=_id)
def test_local_connection_form_joint_group(bundles, spec):
    bundle = bundles[_id(spec)]
    robot = bundle.robot
    f = list(bundle.fiber_indices())
    s = [i for i in range(robot.model.nv) if i not in f]
    assert f == [int(np.flatnonzero(bundle.group.joint_basis[:, 0])[0])]
    rng = np.random.default_rng(seed_of("local", _id(spec)))
    for _ in range(3):
        q, v = random_state(robot, rng)
        M = mass_matrix(robot, q)
        A_loc = bundle.local_connection_form(q)
        close(A_loc, np.linalg.solve(M[np.ix_(f, f)], M[np.ix_(f, s)]), "A_loc")
        close(bundle.connection(q, v), v[f] + A_loc @ v[s], "A v = v_f + A_loc v_s")


def test_local_connection_form_planar_se2(bundles):
    bundle = bundles["planar_dp-se2"]
    robot = bundle.robot
    assert bundle.fiber_indices() == (0, 1, 2)
    B = np.eye(6)[:, [0, 1, 5]]
    rng = np.random.default_rng(4)
    for _ in range(3):
        q, v = random_state(robot, rng)
        A_loc = bundle.local_connection_form(q)
        d = robot.model.createData()
        pin.forwardKinematics(robot.model, d, q)
        Ad = B.T @ d.oMi[1].action @ B
        close(bundle.connection(q, v), Ad @ (v[:3] + A_loc @ v[3:]), "A v = Ad (v_f + A_loc v_s)")


@pytest.mark.parametrize("kind", ["se2", "translations", "yaw"])
def test_local_connection_form_refused_for_proper_subgroups(ff_bundles, kind):
    with pytest.raises(bi.InvalidInputError):
        ff_bundles["talos", kind].local_connection_form(np.array(ff_bundles["talos", kind].robot.q0))


# ------------------------------------------------------------ pendulum cart
def _cart_params():
    rng = np.random.default_rng(2024)
    return [tuple(float(p) for p in rng.uniform([0.2, 0.05, 0.1], [5.0, 3.0, 2.5])) for _ in range(4)]


@pytest.mark.parametrize("M, m, l", _cart_params())
def test_pendulum_cart_closed_forms(M, m, l):  # noqa: E741
    robot = bi.load("pendulum_cart", M=M, m=m, l=l)
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    rng = np.random.default_rng(seed_of(M, m, l))
    for _ in range(3):
        x, th = rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi)
        xdot, thdot = rng.standard_normal(2)
        q = np.array([x, math.cos(th), math.sin(th)])
        v = np.array([xdot, thdot])
        c = math.cos(th)
        p_x = m * l * thdot * c + (M + m) * xdot
        assert_close(bundle.locked_inertia(q), [[M + m]], rtol=1e-12, atol=1e-12)
        assert_close(bundle.momentum(q, v), [p_x], rtol=1e-12, atol=1e-12)
        assert_close(bundle.connection(q, v), [p_x / (M + m)], rtol=1e-12, atol=1e-12)
        assert_close(bundle.connection_form(q), [[1.0, m * l * c / (M + m)]], rtol=1e-12, atol=1e-12)
        assert_close(bundle.local_connection_form(q), [[m * l * c / (M + m)]], rtol=1e-12, atol=1e-12)
        assert_close(bundle.horizontal(q, v), [-m * l * c / (M + m) * thdot, thdot], rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ errors
def test_theta_shift_is_not_a_symmetry(cart):
    with pytest.raises(bi.NotASymmetryError) as info:
        bi.Bundle(cart, bi.JointGroup(cart, ["theta"]))
    assert info.value.kinetic_residual > 1e-3
    assert info.value.potential_residual > 1e-3  # gravity too
    with pytest.warns(bi.NotASymmetryWarning):
        broken = bi.Bundle(cart, bi.JointGroup(cart, ["theta"]), allow_broken=True)
    assert broken.kinetic_residual > 1e-3


def test_non_symmetric_joint_of_a_floating_robot(anymal):
    with pytest.raises(bi.NotASymmetryError) as info:
        bi.Bundle(anymal, bi.JointGroup(anymal, ["LF_KFE"]))
    assert info.value.kinetic_residual > 1e-6


def test_gravity_warns_for_se3(talos, talos0):
    with pytest.warns(bi.NotASymmetryWarning, match="potential"):
        bundle = bi.Bundle(talos, bi.FreeFlyerGroup(talos, "se3"))
    assert bundle.potential_residual > 1e-3
    assert bundle.kinetic_residual < 1e-10
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet = bi.Bundle(talos0, bi.FreeFlyerGroup(talos0, "se3"))
    assert quiet.potential_residual == 0.0
    assert quiet.kinetic_residual < 1e-10


@pytest.mark.parametrize("kind, warns", [("se2", False), ("xy", False), ("yaw", False), ("z", True),
                                         ("translations", True)])
def test_gravity_warns_only_for_groups_that_lift(anymal, kind, warns):
    if warns:
        with pytest.warns(bi.NotASymmetryWarning):
            bi.Bundle(anymal, bi.FreeFlyerGroup(anymal, kind))
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            bi.Bundle(anymal, bi.FreeFlyerGroup(anymal, kind))


def test_cart_rail_shift_does_not_warn(cart):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bundle = bi.Bundle(cart, bi.JointGroup(cart, ["x"]))
    assert bundle.kinetic_residual < 1e-12 and bundle.potential_residual < 1e-12


MASSLESS_TIP = """<?xml version="1.0"?>
<robot name="massless_tip">
  <link name="world"/>
  <link name="arm">
    <inertial><origin xyz="0.5 0 0"/><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="world"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="arm"/><child link="tip"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
</robot>
"""


def test_singular_locked_inertia(tmp_path):
    path = tmp_path / "massless_tip.urdf"
    path.write_text(MASSLESS_TIP)
    robot = bi.load(path, validate=False)  # validation would lock the massless wrist
    assert robot.joint_names == ["shoulder", "wrist"]
    assert robot.model.inertias[robot.joint_id("wrist")].mass == 0.0
    M = mass_matrix(robot, np.array(robot.q0))
    assert_close(M[:, 1], np.zeros(2), atol=0.0)  # the wrist moves no mass
    with pytest.raises(bi.SingularLockedInertiaError):
        bi.Bundle(robot, bi.JointGroup(robot, ["wrist"]))


def test_bundle_refuses_a_group_of_another_robot(talos, anymal):
    with pytest.raises(bi.InvalidInputError):
        bi.Bundle(talos, bi.FreeFlyerGroup(anymal, "se3"))
    with pytest.raises(bi.InvalidInputError):
        bi.Bundle(talos, "se3")


NAN_SPECS = ["talos-se3", "talos-se2", "anymal-translations", "cart-x", "planar_dp-se2", "panda-panda_joint1"]


def _nan_indices(n):
    return sorted({0, n // 2, n - 1})


@pytest.mark.parametrize("spec", NAN_SPECS)
def test_nan_velocity_raises(bundles, spec):
    bundle = bundles[spec]
    q, v = np.array(bundle.robot.q0), np.ones(bundle.robot.model.nv)
    for i in _nan_indices(len(v)):
        bad = v.copy()
        bad[i] = np.nan
        for method in ("momentum", "connection", "vertical", "horizontal"):
            with pytest.raises(bi.InvalidInputError):
                getattr(bundle, method)(q, bad)


@pytest.mark.parametrize("spec", NAN_SPECS)
def test_nan_configuration_raises(bundles, spec):
    bundle = bundles[spec]
    q, v = np.array(bundle.robot.q0), np.ones(bundle.robot.model.nv)
    failures = []
    for i in _nan_indices(len(q)):
        bad = q.copy()
        bad[i] = np.nan
        for method in ("locked_inertia", "connection_form", "momentum", "connection", "vertical", "horizontal"):
            args = (bad,) if method in ("locked_inertia", "connection_form") else (bad, v)
            try:
                getattr(bundle, method)(*args)
            except bi.InvalidInputError:
                continue
            except Exception as exc:  # noqa: BLE001
                failures.append(f"{method}(q[{i}]=nan) raised {type(exc).__name__}")
            else:
                failures.append(f"{method}(q[{i}]=nan) returned without raising")
    assert not failures, f"NaN in q not refused with InvalidInputError on {spec}: {failures}"


@pytest.mark.parametrize("spec", ["talos-se3", "cart-x"])
def test_nan_configuration_raises_in_local_connection_form(bundles, spec):
    bundle = bundles[spec]
    q = np.array(bundle.robot.q0)
    q[-1] = np.nan
    try:
        out = bundle.local_connection_form(q)
    except bi.InvalidInputError:
        return
    shown = np.asarray(out).ravel()[:3]
    pytest.fail(f"local_connection_form accepted NaN in q on {spec} and returned {shown}")


@pytest.mark.parametrize("spec", ["talos-se3", "cart-x"])
def test_wrong_shapes_raise(bundles, spec):
    bundle = bundles[spec]
    nq, nv = bundle.robot.model.nq, bundle.robot.model.nv
    with pytest.raises(bi.InvalidInputError):
        bundle.locked_inertia(np.zeros(nq + 1))
    with pytest.raises(bi.InvalidInputError):
        bundle.connection(np.array(bundle.robot.q0), np.zeros(nv - 1))
    with pytest.raises(bi.InvalidInputError):
        bundle.momentum(list(bundle.robot.q0)[:-1], np.zeros(nv))
    # lists are accepted
    out = bundle.connection(list(bundle.robot.q0), [0.0] * nv)
    assert_close(out, np.zeros(bundle.dim), atol=0.0)


def test_off_manifold_configurations_are_refused():
    """An unnormalised quaternion (or continuous joint) is refused, on the fast centroidal path too."""
    anymal = bi.load("anymal", gravity=0)
    q = np.array(anymal.q0)
    q[3:7] *= 2.0
    v = np.zeros(anymal.model.nv)
    for kind in ("se3", "se2", "translations", "yaw"):
        bundle = bi.Bundle(anymal, bi.FreeFlyerGroup(anymal, kind))
        for method, args in (("connection", (q, v)), ("connection_form", (q,)), ("momentum", (q, v)),
                             ("locked_inertia", (q,))):
            with pytest.raises(bi.InvalidInputError, match="manifold"):
                getattr(bundle, method)(*args)
    cart = bi.load("pendulum_cart")
    with pytest.raises(bi.InvalidInputError, match="manifold"):
        bi.Bundle(cart, bi.JointGroup(cart, ["x"])).connection(np.array([0.0, 2.0, 0.0]), np.zeros(2))


def test_root_models_must_match_their_root():
    cart = bi.load("pendulum_cart")
    with pytest.raises(bi.InvalidInputError, match="JointModelPlanar"):
        bi.Robot("cart", cart.model, "planar")
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0])), "root")
    with pytest.raises(bi.InvalidInputError, match="identity placement"):
        bi.Robot("shifted", model, "free-flyer")


def test_mixed_bases_must_close_under_the_bracket(talos):
    """{x + joint shift, y, yaw}: [yaw, y] = -x lies outside the span once the joint part is counted."""
    B = np.eye(6)[:, [0, 1, 5]]
    V = np.zeros((talos.model.nv, 3))
    V[10, 0] = 1.0
    with pytest.raises(bi.InvalidInputError, match="not a Lie subalgebra"):
        bi.SymmetryGroup(talos, B, V, ["x+j", "y", "yaw"], [False] * 3)
    with pytest.raises(bi.InvalidInputError, match="not a Lie subalgebra"):  # the check is scale-free
        bi.FreeFlyerGroup(talos, 1e-5 * np.eye(6)[:, [0, 5]])
    V = np.zeros((talos.model.nv, 1))
    V[0, 0] = 1.0  # a body-frame (right) translation of the root is not one of these actions
    with pytest.raises(bi.InvalidInputError, match="root"):
        bi.SymmetryGroup(talos, np.zeros((6, 1)), V, ["right x"], [False])


# ------------------------------------------------- far from the world origin
def _general_twin(robot, group):
    """The same group forced onto the general (generators x crba) path."""
    twin = bi.SymmetryGroup(robot, group.base_basis, group.joint_basis, group.names, group.periodic)
    twin.is_free_flyer = False
    return quiet_bundle(robot, twin)


def _moved(q, t):
    out = q.copy()
    out[:3] += t
    return out


def _rel(actual, expected):
    return float(np.abs(actual - expected).max() / max(np.abs(expected).max(), 1e-300))


def _close_moved(actual, moved, reference, what):
    """actual ~ moved = Ad reference componentwise: entries that grow with the distance (the c x w of a velocity
    at the origin) relative to themselves, the others (w) relative to the reference's scale."""
    scale = max(1.0, float(np.abs(reference).max()))
    assert_close(actual, moved, rtol=TOL, atol=TOL * scale, what=what)


@pytest.mark.parametrize("kind", ["se3", "se2", "translations"])
def test_same_verdict_and_numbers_far_from_the_origin(talos0, kind):
    """Issue 13: at 1e3 and 1e6 m every method answers on both paths, with the numbers of the robot at the origin.

    Before, the locked inertia was tested (Cholesky pivots) at the world origin, where its condition number grows
    like m |c|^2 / I_c: at 1e6 m `locked_inertia` and the general path raised where the fast `connection` answered.
    """
    robot = talos0
    fast = quiet_bundle(robot, bi.FreeFlyerGroup(robot, kind))
    general = _general_twin(robot, fast.group)
    B = fast.group.base_basis
    rng = np.random.default_rng(seed_of("far", kind))
    q, v = random_state(robot, rng)
    q[:3] = 0.0
    ref = {"I": fast.locked_inertia(q), "J": fast.momentum(q, v), "A": fast.connection(q, v),
           "F": fast.connection_form(q)}
    for d in (1e3, 1e6):
        t = d * np.array([1.0, -0.7, 0.3])
        Ad = np.linalg.lstsq(B, pin.SE3(np.eye(3), t).action @ B, rcond=None)[0]  # Ad_g on the algebra
        Ad_inv = np.linalg.inv(Ad)
        qd = _moved(q, t)
        for bundle in (fast, general):
            I, J = bundle.locked_inertia(qd), bundle.momentum(qd, v)
            A, F = bundle.connection(qd, v), bundle.connection_form(qd)
            # matrices and covectors at the origin normwise (their entries ~ m d^2 hide the inertia at the CoM)
            assert _rel(I, Ad_inv.T @ ref["I"] @ Ad_inv) < TOL, ("I(gq) = Ad^-T I Ad^-1", d)
            assert _rel(J, Ad_inv.T @ ref["J"]) < TOL, ("J(gq) = Ad^-T J", d)
            _close_moved(A, Ad @ ref["A"], ref["A"], f"A(gq) = Ad A at {d:g} m")
            _close_moved(F, Ad @ ref["F"], ref["F"], f"A(gq) = Ad A (form) at {d:g} m")
            _close_moved(F @ v, A, ref["A"], f"A(q) v at {d:g} m")
        if kind == "se3":
            assert_close(fast.local_connection_form(qd), fast.local_connection_form(q), rtol=TOL, atol=TOL)


def test_mixed_group_far_from_the_origin(talos0):
    """SE(3) x a joint shift goes the general path: the same numbers at 1e6 m (the kinetic check is not the point)."""
    robot = talos0
    group = bi.FreeFlyerGroup(robot, "se3") * bi.JointGroup(robot, ["arm_left_1_joint"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bi.NotASymmetryWarning)
        bundle = bi.Bundle(robot, group, allow_broken=True)
    assert bundle._kernel is None
    rng = np.random.default_rng(seed_of("far-mixed"))
    q, v = random_state(robot, rng)
    q[:3] = 0.0
    full = np.vstack([group.base_basis, group.joint_basis])
    for d in (1e3, 1e6):
        t = d * np.array([-0.3, 0.9, 0.2])
        target = np.vstack([pin.SE3(np.eye(3), t).action @ group.base_basis, group.joint_basis])
        Ad = np.linalg.lstsq(full, target, rcond=None)[0]
        Ad_inv = np.linalg.inv(Ad)
        qd = _moved(q, t)
        assert _rel(bundle.locked_inertia(qd), Ad_inv.T @ bundle.locked_inertia(q) @ Ad_inv) < TOL
        assert _rel(bundle.momentum(qd, v), Ad_inv.T @ bundle.momentum(q, v)) < TOL
        A, F = bundle.connection(q, v), bundle.connection_form(q)
        _close_moved(bundle.connection(qd, v), Ad @ A, A, f"A(gq) = Ad A at {d:g} m")
        _close_moved(bundle.connection_form(qd), Ad @ F, F, f"A(gq) = Ad A (form) at {d:g} m")


def _unvalidated(name, model, root, **kw):
    """A Robot straight from a model, past the load-time model validation where it exists (validate=False):
    these robots are singular on purpose, and the Bundle must refuse them itself."""
    if "validate" in inspect.signature(bi.Robot).parameters:
        kw["validate"] = False
    return bi.Robot(name, model, root, **kw)


def _three_points():
    """Three point masses: on the base at 0 and (0, 0, 1), and at the end of an arm on an x hinge at (0, 0, 1).

    With the hinge at 0 they lie on the z axis: rotations about it move no mass (SE(3) and SE(2) are singular);
    the default pose bends the hinge by pi/2.
    """
    model = pin.Model()
    point = pin.Inertia(1.0, np.zeros(3), np.zeros((3, 3)))
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.appendBodyToJoint(root, point, pin.SE3.Identity())
    model.appendBodyToJoint(root, point, pin.SE3(np.eye(3), np.array([0.0, 0.0, 1.0])))
    hinge = model.addJoint(root, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 1.0])), "hinge")
    model.appendBodyToJoint(hinge, pin.Inertia(1.0, np.array([0.0, 0.0, 1.0]), np.zeros((3, 3))), pin.SE3.Identity())
    model.gravity.linear = np.zeros(3)
    bent = pin.neutral(model)
    bent[7] = math.pi / 2
    return _unvalidated("three_points", model, "free-flyer", reference={"bent": bent}, default_pose="bent")


@pytest.mark.parametrize("kind", ["se3", "se2"])
def test_singular_everywhere_for_every_method(kind):
    """Mass on a line: every method on both paths refuses at 0, 1e3 and 1e6 m; bent, every method answers."""
    robot = _three_points()
    fast = bi.Bundle(robot, bi.FreeFlyerGroup(robot, kind))
    general = _general_twin(robot, fast.group)
    straight = pin.neutral(robot.model)
    v = np.ones(robot.model.nv)
    methods = [("locked_inertia", 1), ("connection", 2), ("connection_form", 1)]
    if kind == "se3":
        methods.append(("local_connection_form", 1))
    for d in (0.0, 1e3, 1e6):
        t = d * np.array([0.6, 0.8, 0.0])
        for bundle in (fast, general):
            for method, n in methods:
                if method == "local_connection_form" and bundle is general:
                    continue  # no fibre coordinates for a group off the fast path
                with pytest.raises(bi.SingularLockedInertiaError):
                    getattr(bundle, method)(*(_moved(straight, t), v)[:n])
                getattr(bundle, method)(*(_moved(np.array(robot.q0), t), v)[:n])


def test_massless_free_body_is_refused_in_one_line():
    """Issue 7: a massless free body without gravity raised ZeroDivisionError from centroidal.py."""
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
    model.gravity.linear = np.zeros(3)
    robot = _unvalidated("massless", model, "free-flyer")
    for kind in ("se3", "se2", "translations", "z"):
        with pytest.raises(bi.SingularLockedInertiaError) as info:
            bi.Bundle(robot, bi.FreeFlyerGroup(robot, kind))
        assert "\n" not in str(info.value) and "moves no mass" in str(info.value)


def test_symmetry_check_draws_its_own_samples():
    """Issue 7: the check reused discovery's seed and scheme (default_rng(seed), 3 of its 4 samples), so it could
    not catch what discovery got wrong. Its configurations now come from a stream of their own, 8 by default."""
    robot = bi.load("anymal")
    sampler = robot.random_configuration
    drawn = []

    def recording(rng):  # the real sampler, recorded
        q = sampler(rng)
        drawn.append(q)
        return q

    robot.random_configuration = recording
    bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2"), seed=0)
    assert len(drawn) >= 8
    rng = np.random.default_rng(0)  # bundleimpact.find_symmetries(robot, seed=0) draws from this stream
    discovery = [sampler(rng) for _ in range(len(drawn))]
    gaps = [np.abs(a - b).max() for a in drawn for b in discovery]
    assert min(gaps) > 1e-3


def test_the_symmetry_check_takes_random_samples_besides_q0(cart):
    """samples=0 checked q0 alone, where the pendulum hangs at theta = 0 and a shift of theta changes neither the
    mass matrix nor, to first order, the potential: theta passed as a symmetry. At least one random sample."""
    theta = bi.JointGroup(cart, ["theta"])
    with pytest.raises(bi.InvalidInputError, match="samples must be an integer >= 1"):
        bi.Bundle(cart, theta, samples=0)
    with pytest.raises(bi.NotASymmetryError):
        bi.Bundle(cart, theta, samples=1)


@pytest.mark.parametrize("option, value", [("samples", -1), ("samples", 2.5), ("seed", -1), ("seed", "0"),
                                           ("allow_broken", 1)])
def test_bundle_options_are_checked(cart, option, value):
    with pytest.raises(bi.InvalidInputError, match=option):
        bi.Bundle(cart, bi.JointGroup(cart, ["x"]), **{option: value})


# ------------------------------------------------------------- bad inputs
def _garbage(good: np.ndarray) -> dict[str, object]:
    """Bad stand-ins for a good (n,) float array: each must be refused in one line."""
    n = len(good)
    nan, inf = good.copy(), good.copy()
    nan[n // 2], inf[-1] = np.nan, np.inf
    return {
        "column": good[:, None], "row": good[None, :], "matrix": np.stack([good, good], axis=1),
        "longer": np.append(good, 0.0), "shorter": good[:-1], "scalar": 1.0, "int": 3, "none": None,
        "string": "0 " * n, "bytes": b"\x00" * 8 * n, "dict": {}, "strings": [str(x) for x in good],
        "string array": good.astype(str), "complex": good.astype(complex), "complex imag": good + 1j,
        "objects": np.array(list(good[:-1]) + [None], dtype=object), "bools": np.ones(n, dtype=bool),
        "ragged": [list(good[:2]), list(good[2:])], "nan": nan, "inf": inf, "-inf": -inf,
    }


BAD_SPECS = ["talos-se3", "talos-se2", "anymal-translations", "cart-x", "planar_dp-se2", "panda-panda_joint1"]
_PINOCCHIO_WORDS = ("C++", "argument", "signature", "could not convert", "Traceback")


def _refused(method, *args) -> str | None:
    """None when method(*args) raises a one-line InvalidInputError in bundleimpact's words; else what happened."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a ComplexWarning is a silent truncation: not allowed either
            out = method(*args)
    except bi.InvalidInputError as exc:
        text = str(exc)
        if "\n" in text or any(w in text for w in _PINOCCHIO_WORDS):
            return f"unclear message {text!r}"
        return None
    except Exception as exc:  # noqa: BLE001
        return f"{type(exc).__name__}: {str(exc)[:80]}"
    return f"accepted, returned shape {np.shape(out)}"


@pytest.mark.parametrize("spec", BAD_SPECS)
def test_every_method_refuses_garbage_in_one_line(bundles, spec):
    """Issue 7: (n, 1) columns, complex, strings, objects reached pinocchio or were silently converted."""
    bundle = bundles[spec]
    q, v = np.array(bundle.robot.q0), np.ones(bundle.robot.model.nv)
    off = q.copy()
    unit = {"free-flyer": slice(3, 7), "planar": slice(2, 4)}.get(bundle.robot.root, slice(1, 3))  # cart: theta
    off[unit] *= 2.0
    q_only = ["generators", "mass_matrix", "locked_inertia", "connection_form"]
    qv = ["momentum", "connection", "vertical", "horizontal"]
    if spec in ("talos-se3", "cart-x", "panda-panda_joint1"):
        q_only.append("local_connection_form")
    failures = []
    bad_q = _garbage(q)
    if bundle.robot.root != "fixed" or spec == "cart-x":
        bad_q["off manifold"] = off
    for label, bad in bad_q.items():
        failures += [f"{m}(q={label}): {r}" for m in q_only if (r := _refused(getattr(bundle, m), bad))]
        failures += [f"{m}(q={label}): {r}" for m in qv if (r := _refused(getattr(bundle, m), bad, v))]
    for label, bad in _garbage(v).items():
        failures += [f"{m}(v={label}): {r}" for m in qv if (r := _refused(getattr(bundle, m), q, bad))]
    assert not failures, failures


def test_lists_and_integer_velocities_are_numbers(bundles):
    bundle = bundles["talos-se3"]
    q = np.array(bundle.robot.q0)
    v = np.arange(bundle.robot.model.nv) % 3 - 1
    expected = bundle.connection(q, v.astype(float))
    for qq, vv in ((list(q), v), (q, v.tolist()), (tuple(q), v.astype(np.int32)), (q[::-1][::-1], v)):
        assert_close(bundle.connection(qq, vv), expected, atol=0.0)
        assert_close(bundle.horizontal(qq, vv), bundle.horizontal(q, v.astype(float)), atol=0.0)
    strided = np.repeat(q, 2)[::2]  # a non-contiguous view reaches pinocchio as it is
    assert_close(bundle.connection(strided, v.astype(float)), expected, atol=0.0)


@pytest.mark.parametrize("kind", ["translations", "se3"])
def test_edited_models_give_no_stale_numbers(kind):
    """The kernel cached the total mass: after an edit the fast connection divided by the old one. Nothing is
    cached now (the numbers are the edited model's), and the validating path refuses the edited model."""
    robot = bi.load("anymal", gravity=0)
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, kind))
    q, v = np.array(robot.q0), np.ones(robot.model.nv)
    robot.model.inertias[2].mass *= 3.0  # the model is edited after the bundle was built
    general = _general_twin(robot, bundle.group)
    assert_close(bundle.connection(q, v), general.connection(q, v), rtol=TOL, atol=TOL)
    if kind == "translations":
        d = robot.model.createData()
        pin.centerOfMass(robot.model, d, q, v)
        assert_close(bundle.connection(q, v), d.vcom[0], rtol=TOL, atol=TOL)
    with pytest.raises(bi.InvalidInputError, match="edited after this Bundle was built"):
        bundle.connection(list(q), v)



# ------------------------------------------------- property tests (hypothesis)
# Strategies live here, not in tests/strategies.py (another suite's): states on the manifold from a tangent draw,
# and garbage that must be refused.
PROPERTY_SPECS = ["talos-se3", "anymal-se2", "anymal-translations", "cart-x", "planar_dp-se2", "panda-panda_joint1"]
PROPERTIES = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
_finite_floats = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


@st.composite
def states(draw, robot: bi.Robot):
    """(q, v): q = q0 moved along a drawn tangent vector (so on the manifold), the root anywhere within 5 m."""
    nv = robot.model.nv
    dq = draw(hnp.arrays(np.float64, nv, elements=_finite_floats))
    q = pin.integrate(robot.model, np.array(robot.q0), dq)
    if robot.root != "fixed":
        q[:2] = draw(hnp.arrays(np.float64, 2, elements=st.floats(-5.0, 5.0)))
    v = draw(hnp.arrays(np.float64, nv, elements=st.floats(-10.0, 10.0)))
    return q, v


def garbage(n: int):
    """Anything but a finite float array of shape (n,)."""
    wrong_shape = st.integers(0, n + 3).filter(lambda m: m != n).flatmap(
        lambda m: hnp.arrays(np.float64, m, elements=_finite_floats))
    two_d = hnp.arrays(np.float64, st.sampled_from([(n, 1), (1, n), (n, 2), (2, n)]), elements=_finite_floats)
    non_finite = st.tuples(hnp.arrays(np.float64, n, elements=_finite_floats), st.integers(0, n - 1),
                           st.sampled_from([np.nan, np.inf, -np.inf])).map(lambda t: _poke(*t))
    wrong_kind = hnp.arrays(st.sampled_from([np.complex128, np.bool_, np.dtype("U4"), np.dtype("S4")]), n)
    objects = st.lists(st.one_of(st.none(), st.text(max_size=3), _finite_floats), min_size=n, max_size=n).filter(
        lambda xs: any(not isinstance(x, float) for x in xs))
    scalars = st.one_of(st.none(), st.integers(), st.floats(), st.text(), st.booleans())
    return st.one_of(wrong_shape, two_d, non_finite, wrong_kind, objects, scalars)


def _poke(a, i, x):
    a = a.copy()
    a[i] = x
    return a


@pytest.mark.parametrize("spec", PROPERTY_SPECS)
def test_property_identities_on_random_states(bundles, spec):
    """I = Xi^T M Xi, J = Xi^T M v = I A v, J(horizontal) = 0, vertical + horizontal = v, A(Xi xi) = xi."""
    bundle = bundles[spec]

    @PROPERTIES
    @given(states(bundle.robot))
    def check(state):
        q, v = state
        X, M = bundle.generators(q), mass_matrix(bundle.robot, q)
        I = bundle.locked_inertia(q)
        close(I, X.T @ M @ X, "I = Xi^T M Xi")
        J, A = bundle.momentum(q, v), bundle.connection(q, v)
        close(J, X.T @ M @ v, "J = Xi^T M v")
        close(I @ A, J, "J = I A v")
        hor, ver = bundle.horizontal(q, v), bundle.vertical(q, v)
        assert_close(bundle.momentum(q, hor), np.zeros(bundle.dim), atol=TOL * max(1.0, float(np.abs(J).max())),
                     what="J(horizontal) = 0")
        close(ver + hor, v, "vertical + horizontal = v")
        close(bundle.connection_form(q) @ v, A, "A(q) v")
        xi = v[: bundle.dim]
        close(bundle.connection(q, X @ xi), xi, "A(xi_Q) = xi")

    check()


@pytest.mark.parametrize("spec", ["talos-se3", "anymal-translations", "cart-x", "planar_dp-se2"])
def test_property_garbage_is_refused(bundles, spec):
    bundle = bundles[spec]
    q, v = np.array(bundle.robot.q0), np.ones(bundle.robot.model.nv)

    @PROPERTIES
    @given(garbage(len(q)), garbage(len(v)))
    def check(bad_q, bad_v):
        for method, args in (("locked_inertia", (bad_q,)), ("connection_form", (bad_q,)), ("connection", (bad_q, v)),
                             ("momentum", (bad_q, v)), ("connection", (q, bad_v)), ("horizontal", (q, bad_v))):
            problem = _refused(getattr(bundle, method), *args)
            assert problem is None, f"{method}: {problem}"

    check()


@pytest.mark.parametrize("d", [0.0, 1e6])
def test_general_kernel_kinds(talos0, d):
    """Twist bases that are no row selection take the kernel's general branch: at the CoM when the span is
    translation invariant (a scaled and mixed se(3) basis), at the origin when not (yaw about an off-centre axis)."""
    robot = talos0
    se3 = quiet_bundle(robot, bi.FreeFlyerGroup(robot, "se3"))
    P = np.random.default_rng(7).standard_normal((6, 6)) + 3.0 * np.eye(6)  # a well-conditioned change of basis
    mixed = quiet_bundle(robot, bi.FreeFlyerGroup(robot, P))
    assert mixed._kernel.kind == "general" and mixed._kernel.T is not None
    rng = np.random.default_rng(seed_of("general-kinds", d))
    q, v = random_state(robot, rng)
    q = _moved(q, d * np.array([0.8, 0.0, -0.6]))
    tol = TOL
    assert _rel(P @ mixed.connection(q, v), se3.connection(q, v)) < tol
    assert _rel(P @ mixed.connection_form(q), se3.connection_form(q)) < tol
    assert _rel(mixed.locked_inertia(q), P.T @ se3.locked_inertia(q) @ P) < tol
    assert _rel(mixed.momentum(q, v), P.T @ se3.momentum(q, v)) < tol
    if d:
        return  # a rotation about an axis 1e6 m away: J is a difference of ~1e6 |h| terms, ill-conditioned by nature
    axis = np.array([[0.0], [-1.0], [0.0], [0.0], [0.0], [1.0]])  # rotation about the vertical line x = 1
    off = quiet_bundle(robot, bi.FreeFlyerGroup(robot, axis))
    assert off._kernel.kind == "general" and off._kernel.T is None
    general = _general_twin(robot, off.group)
    for method, args in (("locked_inertia", (q,)), ("connection", (q, v)), ("connection_form", (q,)),
                         ("momentum", (q, v))):
        assert _rel(getattr(off, method)(*args), getattr(general, method)(*args)) < tol, method
