"""Loading robots: the catalog, root joints, gravity, lazy geometry, names, inputs, pendulum_cart."""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact import _catalog as catalog
from bundleimpact import _models as models

CART_URDF = catalog.robots_dir() / "pendulum_cart.urdf"
G = 9.81  # pinocchio's default gravity magnitude


def _own_model(entry: catalog.CatalogEntry, root: str) -> pin.Model:
    """The model of a catalog entry built directly with pinocchio, not through bundleimpact."""
    path = str(catalog.erd_path(entry.urdf))
    if root == "free-flyer":
        return pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    if root == "planar":
        return pin.buildModelFromUrdf(path, pin.JointModelPlanar())
    return pin.buildModelFromUrdf(path)


def _own_reference(model: pin.Model, entry: catalog.CatalogEntry) -> dict[str, np.ndarray]:
    pin.loadReferenceConfigurations(model, str(catalog.erd_path(entry.srdf)), False)
    return {e.key(): np.array(e.data()) for e in model.referenceConfigurations}


def _cart_q(x: float, th: float) -> np.ndarray:
    return np.array([x, math.cos(th), math.sin(th)])


# ------------------------------------------------------------------ catalog
@pytest.mark.parametrize("name", bi.available_robots())
def test_every_catalog_robot_loads(name):
    entry = catalog.CATALOG[name]
    robot = bi.load(name)
    model = robot.model
    assert isinstance(robot, bi.Robot)
    assert robot.name == name
    assert robot.root == entry.root
    assert 1 <= model.nv <= model.nq <= 2 * model.nv + 1, (model.nq, model.nv)
    assert model.nq == sum(j.nq for j in model.joints[1:])
    assert model.nv == sum(j.nv for j in model.joints[1:])
    first = model.joints[1].shortname()
    if entry.root == "free-flyer":
        assert first == "JointModelFreeFlyer"
        assert model.nv >= 6
    else:
        assert first != "JointModelFreeFlyer"
    assert robot.q0.shape == (model.nq,)
    assert np.isfinite(robot.q0).all()
    assert pin.isNormalized(model, robot.q0, 1e-6)
    assert len(robot.data.oMi) == model.njoints


def _by_joint(model: pin.Model, q: np.ndarray) -> dict[str, list[float]]:
    """The coordinates of ``q`` per joint name (the universe and the root excluded)."""
    return {model.names[j]: list(q[model.joints[j].idx_q : model.joints[j].idx_q + model.joints[j].nq])
            for j in range(1, model.njoints)}


@pytest.mark.parametrize(
    "name", [n for n in bi.available_robots() if not catalog.CATALOG[n].shipped and catalog.CATALOG[n].srdf]
)
def test_q0_is_the_srdf_reference_pose(name):
    entry = catalog.CATALOG[name]
    robot = bi.load(name)
    own = _own_model(entry, entry.root)
    reference = _own_reference(own, entry)
    # joints whose whole subtree is massless are locked (bundleimpact._validation); every other joint is kept
    massless = {own.names[j] for j in range(1, own.njoints)
                if all(own.inertias[k].mass == 0 and not own.inertias[k].inertia.any() for k in own.subtrees[j])}
    assert set(robot.joint_names) == set(own.names[1:]) - massless
    assert own.nv - robot.model.nv == sum(own.joints[own.getJointId(n)].nv for n in massless)
    if entry.reference is None:
        assert_close(robot.q0, pin.neutral(robot.model), atol=0.0, what=f"{name} q0 (neutral)")
    else:
        assert entry.reference in reference, f"{name}: SRDF has no pose {entry.reference!r}"
        assert robot.default_pose == entry.reference
        # the SRDF's poses, put on the manifold (some store unit complex numbers to a few digits), joint by joint
        expected = _by_joint(own, pin.normalize(own, reference[entry.reference]))
        for joint, value in _by_joint(robot.model, robot.q0).items():
            assert_close(value, expected[joint], atol=0.0, what=f"{name} q0 at {joint}")
        raw = _by_joint(own, reference[entry.reference])
        for joint, value in _by_joint(robot.model, robot.q0).items():
            assert_close(value, raw[joint], atol=1e-5, what=f"{name} q0 vs the raw SRDF at {joint}")
    assert set(robot.reference) == set(reference)
    for key, value in reference.items():
        expected = _by_joint(own, pin.normalize(own, value))
        for joint, got in _by_joint(robot.model, robot.reference[key]).items():
            assert_close(got, expected[joint], atol=0.0, what=f"{name} reference {key} at {joint}")


def test_named_reference_poses():
    talos, anymal = bi.load("talos"), bi.load("anymal")
    assert talos.default_pose == "half_sitting"
    assert anymal.default_pose == "standing"
    # not the neutral pose: the knees are bent
    assert np.abs(talos.q0 - pin.neutral(talos.model)).max() > 0.1
    assert np.abs(anymal.q0 - pin.neutral(anymal.model)).max() > 0.1


def test_robot_without_srdf_uses_neutral():
    robot = bi.load("double_pendulum")
    assert robot.reference == {}
    assert_close(robot.q0, pin.neutral(robot.model), atol=0.0)


def test_q0_is_read_only(talos):
    with pytest.raises(ValueError):
        talos.q0[0] = 1.0


# ------------------------------------------------------------------- roots
@pytest.mark.parametrize(
    "root, nq, nv, first",
    [
        (None, 3, 2, "JointModelPX"),
        ("fixed", 3, 2, "JointModelPX"),
        ("planar", 7, 5, "JointModelPlanar"),
        ("free-flyer", 10, 8, "JointModelFreeFlyer"),
    ],
)
def test_root_options_on_a_path(root, nq, nv, first):
    # a planar or free-flyer root repeats the cart's x: M is singular, so only validate=False loads it
    robot = bi.load(CART_URDF, root=root, validate=root in (None, "fixed"))
    assert robot.root == (root or "fixed")
    assert (robot.model.nq, robot.model.nv) == (nq, nv)
    assert robot.model.joints[1].shortname() == first
    assert robot.name == "pendulum_cart"
    assert robot.urdf_path == CART_URDF.resolve()
    assert robot.joint_names[-2:] == ["x", "theta"]
    assert_close(robot.q0, pin.neutral(robot.model), atol=0.0)


def test_path_given_as_string_and_erd_path():
    path = catalog.erd_path("double_pendulum_description/urdf/double_pendulum.urdf")
    assert path.is_file()
    fixed = bi.load(str(path))
    ff = bi.load(path, root="free-flyer")
    own = pin.buildModelFromUrdf(str(path))
    assert (fixed.model.nq, fixed.model.nv) == (own.nq, own.nv)
    assert (ff.model.nq, ff.model.nv) == (own.nq + 7, own.nv + 6)
    assert ff.model.joints[1].shortname() == "JointModelFreeFlyer"
    # same inertias whatever the root
    assert_close(fixed.model.inertias[-1].matrix(), ff.model.inertias[-1].matrix(), atol=1e-14)


@pytest.mark.parametrize("root", ["fixed", "planar"])
def test_root_override_of_a_named_robot_keeps_its_reference_pose(root):
    entry = catalog.CATALOG["anymal"]
    robot = bi.load("anymal", root=root)
    own = _own_model(entry, root)
    reference = _own_reference(own, entry)
    assert robot.root == root
    assert (robot.model.nq, robot.model.nv) == (own.nq, own.nv)
    assert_close(robot.q0, reference["standing"], atol=0.0)


@pytest.mark.parametrize("root", ["planar", "free-flyer"])
def test_redundant_root_is_refused_as_a_singular_mass_matrix(root):
    """The cart's prismatic x repeats the root's x translation: moving both oppositely moves no mass."""
    with pytest.raises(bi.InvalidInputError, match=r"mass matrix is singular.* along joint\(s\) .*x"):
        bi.load(CART_URDF, root=root)


@pytest.mark.parametrize("root", ["floating", "Fixed", "", "freeflyer", 3, ["fixed"]])
def test_bad_root_raises(root):
    for target in ("pendulum_cart", CART_URDF):
        with pytest.raises(bi.UnknownNameError, match="root") as info:
            bi.load(target, root=root)
        assert set(info.value.valid) == {"fixed", "free-flyer", "planar"}


# ----------------------------------------------------------------- gravity
def test_gravity_default_zero_and_vector():
    q = _cart_q(0.1, 0.8)
    default = bi.load("pendulum_cart")
    assert_close(default.model.gravity.linear, [0.0, 0.0, -G], atol=1e-15)
    for zero in (0, 0.0):
        robot = bi.load("pendulum_cart", gravity=zero)
        assert_close(robot.model.gravity.linear, np.zeros(3), atol=0.0)
        assert_close(robot.model.gravity.angular, np.zeros(3), atol=0.0)
        # the robot's own data follows the new model
        assert_close(pin.computeGeneralizedGravity(robot.model, robot.data, q), np.zeros(2), atol=0.0)
    moon = bi.load("pendulum_cart", gravity=[0.0, 0.0, -1.62])
    assert_close(moon.model.gravity.linear, [0.0, 0.0, -1.62], atol=0.0)
    m, rod = 0.5, 0.7
    moon_g = pin.computeGeneralizedGravity(moon.model, moon.data, q)
    assert_close(moon_g, [0.0, m * 1.62 * rod * math.sin(0.8)], atol=1e-12)
    side = bi.load("talos", gravity=np.array([1.0, 2.0, 3.0]))
    assert_close(side.model.gravity.linear, [1.0, 2.0, 3.0], atol=0.0)
    # the session fixtures are untouched
    assert_close(bi.load("talos").model.gravity.linear, [0.0, 0.0, -G], atol=1e-15)


@pytest.mark.parametrize(
    "gravity",
    [[0.0, -9.81], [0.0, 0.0, np.nan], [0.0, np.inf, 0.0], 9.81, "down", [[0, 0, -9.81]], False, math.nan, "0",
     [[0.0], [0.0, 1.0]], {"z": -9.81}],
)
def test_bad_gravity_raises(gravity):
    with pytest.raises(bi.InvalidInputError):
        bi.load("pendulum_cart", gravity=gravity)


# -------------------------------------------------------------- geometry
@pytest.mark.parametrize("name", ["talos", "solo12"])
def test_visual_model_is_lazy_and_loads_meshes(name):
    robot = bi.load(name)
    assert robot._visual_model is None, "geometry must not be built by load()"
    # analysis does not build it either
    robot.mass_matrix(np.array(robot.q0))
    robot.random_configuration(np.random.default_rng(0))
    assert robot._visual_model is None
    vm = robot.visual_model
    assert isinstance(vm, pin.GeometryModel)
    assert vm.ngeoms > 0
    meshes = [g for g in vm.geometryObjects if "BVH" in type(g.geometry).__name__]
    assert meshes, f"{name}: no mesh geometry"
    for g in meshes:
        assert os.path.isfile(g.meshPath), f"{name}: mesh {g.meshPath} of {g.name} does not exist"
    for g in vm.geometryObjects:
        assert 0 <= g.parentJoint < robot.model.njoints
    assert robot.visual_model is vm, "visual_model must be cached"


def test_visual_model_from_template_text():
    robot = bi.load("pendulum_cart", l=2.0)
    assert robot._visual_model is None
    vm = robot.visual_model
    kinds = sorted(type(g.geometry).__name__ for g in vm.geometryObjects)
    assert kinds == ["Box", "Cylinder", "Sphere"]
    box = next(g for g in vm.geometryObjects if type(g.geometry).__name__ == "Box")
    # box size 0.4 l x 0.25 l x 0.15 l, coal stores half sides
    assert_close(box.geometry.halfSide, [0.4, 0.25, 0.15], atol=1e-12)


# ---------------------------------------------------------------- names
def test_unknown_robot_lists_valid_names():
    with pytest.raises(bi.UnknownNameError) as info:
        bi.load("no_such_robot")
    err = info.value
    assert isinstance(err, KeyError)
    assert err.kind == "robot" and err.name == "no_such_robot"
    msg = str(err)
    assert "no_such_robot" in msg
    for name in ("talos", "anymal", "pendulum_cart", "solo12"):
        assert name in msg
        assert name in err.valid


def test_unknown_joint_and_frame_list_valid_names(talos):
    with pytest.raises(bi.UnknownNameError) as info:
        talos.joint_id("leg_left_7_joint")
    msg = str(info.value)
    assert "leg_left_7_joint" in msg and "leg_left_1_joint" in msg and "arm_right_4_joint" in msg
    assert set(info.value.valid) == set(talos.joint_names)
    with pytest.raises(bi.UnknownNameError):
        talos.joint_id("universe")
    with pytest.raises(bi.UnknownNameError):
        talos.joint_id(3)
    with pytest.raises(bi.UnknownNameError) as info:
        talos.frame_id("left_foot")
    assert "left_sole_link" in str(info.value)
    assert set(info.value.valid) == {f.name for f in talos.model.frames}


def test_joint_and_frame_ids(talos):
    assert talos.joint_names == list(talos.model.names)[1:]
    assert talos.joint_names[0] == "root_joint"
    jid = talos.joint_id("leg_left_4_joint")
    assert talos.model.names[jid] == "leg_left_4_joint"
    fid = talos.frame_id("left_sole_link")
    assert talos.model.frames[fid].name == "left_sole_link"
    assert len(talos.frame_names) == len(talos.model.frames)


# ---------------------------------------------------------------- inputs
def test_check_q_and_v_accept_good_input(anymal):
    q = anymal.check_q(list(anymal.q0))
    assert q.dtype == np.float64 and q.shape == (19,)
    assert_close(q, anymal.q0, atol=0.0)
    v = anymal.check_v(range(18))
    assert_close(v, np.arange(18.0), atol=0.0)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(18),
        np.zeros(20),
        np.zeros((19, 1)),
        np.zeros((1, 19)),
        1.0,
        "q",
        [None] * 19,
        np.r_[np.zeros(18), np.nan],
        np.r_[np.inf, np.zeros(18)],
    ],
    ids=["short", "long", "column", "row", "scalar", "string", "none", "nan", "inf"],
)
def test_bad_q_raises(anymal, bad):
    with pytest.raises(bi.InvalidInputError):
        anymal.check_q(bad)


@pytest.mark.parametrize("bad", [np.zeros(19), np.zeros(17), np.r_[np.zeros(17), np.nan]], ids=["long", "short", "nan"])
def test_bad_v_raises(anymal, bad):
    with pytest.raises(bi.InvalidInputError):
        anymal.check_v(bad)


def test_random_configuration_is_seeded_and_valid(talos):
    a = talos.random_configuration(np.random.default_rng(5))
    b = talos.random_configuration(np.random.default_rng(5))
    assert_close(a, b, atol=0.0)
    assert pin.isNormalized(talos.model, a, 1e-12)
    lo, hi = talos.model.lowerPositionLimit[7:], talos.model.upperPositionLimit[7:]
    assert (a[7:] >= lo - 1e-12).all() and (a[7:] <= hi + 1e-12).all()


def test_mass_matrix_symmetric_and_equal_to_crba(talos, rng):
    q = pin.integrate(talos.model, np.array(talos.q0), 0.3 * rng.standard_normal(talos.model.nv))
    M = talos.mass_matrix(q)
    d = talos.model.createData()
    full = pin.crba(talos.model, d, q)
    assert_close(M, M.T, atol=0.0)
    assert_close(np.triu(M), np.triu(full), atol=1e-14)
    # armature from the SRDF's rotor parameters sits on the diagonal
    assert talos.model.armature.max() > 0


@pytest.mark.parametrize(
    "bad",
    [np.zeros(19), np.zeros(18), [[0.0] * 19] * 2, None, np.r_[np.zeros(18), np.nan]],
    ids=["zero-quaternion", "short", "matrix", "none", "nan"],
)
def test_mass_matrix_refuses_what_is_not_a_configuration(anymal, bad):
    """crba used to get any array: pinocchio's C++ size message, or M at a zero quaternion."""
    with pytest.raises(bi.InvalidInputError, match="^q "):
        anymal.mass_matrix(bad)


def test_check_q_and_v_return_a_valid_float_array_itself(anymal):
    q, v = np.array(anymal.q0), np.zeros(anymal.model.nv)
    assert anymal.check_q(q) is q and anymal.check_v(v) is v
    assert anymal.mass_matrix(list(q)).shape == (18, 18)


def test_huge_finite_input_passes_the_fast_checks_without_a_numpy_warning(anymal):
    """The fast test of q and v (a robot's, a guard's) was q.q finite: a finite entry beyond 1e154 overflowed it, and
    numpy's "overflow encountered in dot" reached the user (the command line printed it as a warning) before the
    full check accepted the input; a NaN or an infinity is still refused."""
    import warnings

    q, v = np.array(anymal.q0), np.zeros(anymal.model.nv)
    q[0], v[0] = 1e200, -1e300
    guard = bi.JointGuard(anymal, "LF_KFE", 0.0)  # its h and dh do not involve the huge base entries
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert anymal.check_q(q) is q and anymal.check_v(v) is v
        assert math.isfinite(guard.value(q)) and guard.rate(q, v) == 0.0
    for bad in (np.nan, np.inf):
        q[0] = v[0] = bad
        with pytest.raises(bi.InvalidInputError):
            anymal.check_q(q)
        with pytest.raises(bi.InvalidInputError):
            anymal.check_v(v)


# ------------------------------------------------------------ pendulum_cart
def test_shipped_urdf_equals_template():
    assert CART_URDF.read_text() == models.pendulum_cart()
    assert models.urdf_text("pendulum_cart") == models.pendulum_cart()


def test_default_parameters_give_the_shipped_model():
    a = bi.load("pendulum_cart")
    b = bi.load("pendulum_cart", M=1.0, m=0.5, l=0.7)
    for ia, ib in zip(a.model.inertias, b.model.inertias, strict=True):
        assert_close(ia.matrix(), ib.matrix(), atol=0.0)


def test_parameters_change_the_model():
    robot = bi.load("pendulum_cart", M=2.5, m=0.4, l=1.1)
    assert robot.joint_names == ["x", "theta"]
    assert robot.model.inertias[1].mass == pytest.approx(2.5, abs=1e-15)
    assert robot.model.inertias[2].mass == pytest.approx(0.4, abs=1e-15)
    assert_close(robot.model.inertias[2].lever, [0.0, 0.0, -1.1], atol=1e-15)
    assert pin.computeTotalMass(robot.model) == pytest.approx(2.9, abs=1e-14)
    assert "M=" not in robot.name and robot.name == "pendulum_cart"


@pytest.mark.parametrize(
    "params",
    [{"M": 0.0}, {"m": -1.0}, {"l": math.nan}, {"l": math.inf}, {"M": "1"}, {"m": None}],
    ids=["zero", "negative", "nan", "inf", "string", "none"],
)
def test_bad_parameters_raise(params):
    with pytest.raises(bi.InvalidInputError):
        bi.load("pendulum_cart", **params)
    with pytest.raises(bi.InvalidInputError):
        models.pendulum_cart(**params)


def test_unknown_parameter_and_misplaced_parameters():
    with pytest.raises(bi.UnknownNameError) as info:
        bi.load("pendulum_cart", k=3.0)
    assert "M" in info.value.valid and "l" in info.value.valid
    with pytest.raises(bi.InvalidInputError):
        bi.load("talos", M=1.0)
    with pytest.raises(bi.InvalidInputError):
        bi.load(CART_URDF, M=1.0)
    with pytest.raises(bi.UnknownNameError):
        models.urdf_text("no_such_template")


def _cart_samples(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        M, m, l = rng.uniform(0.2, 5.0), rng.uniform(0.05, 3.0), rng.uniform(0.1, 2.5)  # noqa: E741
        yield M, m, l, rng.uniform(-3.0, 3.0), rng.uniform(-math.pi, math.pi)


@pytest.mark.parametrize("M, m, l, x, th", list(_cart_samples(5, 11)))
def test_pendulum_cart_closed_forms(M, m, l, x, th):  # noqa: E741
    robot = bi.load("pendulum_cart", M=M, m=m, l=l)
    model = robot.model
    assert model.joints[robot.joint_id("x")].idx_v == 0
    assert model.joints[robot.joint_id("theta")].idx_v == 1
    q = _cart_q(x, th)
    c, s = math.cos(th), math.sin(th)
    expected = np.array([[M + m, m * l * c], [m * l * c, m * l**2]])
    assert_close(robot.mass_matrix(q), expected, rtol=1e-12, atol=1e-12, what="mass matrix")
    d = model.createData()
    assert_close(pin.computeGeneralizedGravity(model, d, q), [0.0, m * G * l * s], atol=1e-12, what="gravity")
    pin.framesForwardKinematics(model, d, q)
    bob = d.oMf[robot.frame_id("bob")].translation
    assert_close(bob, [x + l * s, 0.0, -l * c], atol=1e-12, what="bob position")
    cart = d.oMf[robot.frame_id("cart")].translation
    assert_close(cart, [x, 0.0, 0.0], atol=1e-12, what="cart position")
    # potential energy V = -m g l cos th (+ const)
    assert pin.computePotentialEnergy(model, d, q) == pytest.approx(-m * G * l * c, abs=1e-12)


@pytest.mark.parametrize("param", ["M", "m", "l"])
def test_numpy_scalar_parameters(param):
    """Parameters drawn with numpy (np.float64) must build the same model as Python floats."""
    value = 1.7
    expected = bi.load("pendulum_cart", **{param: value})
    try:
        robot = bi.load("pendulum_cart", **{param: np.float64(value)})
    except ValueError as exc:
        pytest.fail(
            f"load('pendulum_cart', {param}=np.float64({value})) raised {type(exc).__name__}: {exc}"
        )
    masses = [inertia.mass for inertia in robot.model.inertias]
    expected_masses = [inertia.mass for inertia in expected.model.inertias]
    assert masses == expected_masses, (
        f"load('pendulum_cart', {param}=np.float64({value})) builds masses {masses}, "
        f"expected {expected_masses} (models.pendulum_cart writes repr(np.float64) = 'np.float64(...)' into the URDF)"
    )
    q = _cart_q(0.1, 0.6)
    assert_close(robot.mass_matrix(q), expected.mass_matrix(q), atol=1e-14)


def test_source_reloads_the_same_template():
    """``Robot.source`` holds what `load` needs to rebuild it (integer parameters stay integers)."""
    robot = bi.load("rimless_wheel", spokes=5, length=0.8)
    src = robot.source
    again = bi.load(src["robot"], root=src["root"], gravity=src["gravity"], validate=src["validate"],
                    pose=src["pose"], srdf=src["srdf"], **src["params"])
    assert again.frame_names == robot.frame_names and "spoke4" in again.frame_names
    assert_close(again.mass_matrix(np.array(again.q0)), robot.mass_matrix(np.array(robot.q0)), atol=0.0)


def test_a_urdf_path_is_named_by_its_robot_element(tmp_path):
    """icub-models names every file model.urdf: the robot is the <robot name=...>, as the docstring says."""
    folder = tmp_path / "iCubSomewhere01"
    folder.mkdir()
    path = folder / "model.urdf"
    path.write_text(CART_URDF.read_text().replace('<robot name="pendulum_cart"', '<robot name="my cart"', 1))
    robot = bi.load(path)
    assert robot.name == "my cart" and robot.urdf_path == path.resolve()


def test_an_srdf_root_pose_that_does_not_fit_the_root_asked_for_is_said_in_our_words():
    """anymal's SRDF poses a free-flyer's 7 numbers: with root='planar' the root stays neutral, the legs stand."""
    with pytest.warns(bi.ModelWarning, match=r"joint\(s\) root_joint values that do not fit this model's "
                                             r"\(root='planar'") as caught:
        planar = bi.load("anymal", root="planar")
    assert not any("Could not read" in str(w.message) for w in caught)  # pinocchio's own words stay out
    standing = bi.load("anymal")
    assert planar.q0[:4].tolist() == [0.0, 0.0, 1.0, 0.0] and np.allclose(planar.q0[4:], standing.q0[7:])
