"""The validation layer of `bundleimpact.load`: hostile URDFs, file errors, memory, meshes, SRDF poses, real robots."""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bundleimpact as bi
from bundleimpact import _catalog as catalog
from bundleimpact import _validation as validation

ROD = 'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"'
LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def one_link(mass="1", inertia=ROD, axis="0 1 0", xyz="0 0 -0.5", kind="revolute", extra="", joint_extra=LIMIT):
    """A pendulum: a world link and one link ``arm`` on joint ``j``, every number replaceable by a hostile one."""
    return f"""<?xml version="1.0"?>
<robot name="hostile">
  <link name="world"/>
  <link name="arm"><inertial><origin xyz="{xyz}"/><mass value="{mass}"/><inertia {inertia}/></inertial></link>
  <joint name="j" type="{kind}"><parent link="world"/><child link="arm"/><axis xyz="{axis}"/>{joint_extra}</joint>
  {extra}
</robot>
"""


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def refused(path: Path, match: str, **kwargs) -> str:
    """Load ``path``, expect one InvalidInputError line matching ``match``; return the message."""
    with pytest.raises(bi.InvalidInputError, match=match) as info:
        bi.load(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message, message
    return message


# ------------------------------------------------------------ hostile physics
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"mass": "-1"}, r"link 'arm': mass must be >= 0"),
        ({"mass": "nan"}, r"link 'arm': <mass value='nan'> must hold a finite number"),
        ({"mass": ""}, r"link 'arm': <mass value=''> must hold a finite number"),
        ({"xyz": "0 0"}, r"link 'arm': <origin xyz='0 0'> must hold 3 finite numbers"),
        ({"mass": "inf"}, r"link 'arm': <mass value='inf'> must hold a finite"),
        ({"mass": "abc"}, r"link 'arm': <mass value='abc'> must hold a finite"),
        ({"inertia": ROD.replace('ixx="0.1"', 'ixx="nan"')}, r"link 'arm': <inertia ixx='nan'>"),
        ({"xyz": "nan 0 0"}, r"link 'arm': <origin xyz='nan 0 0'>"),
        ({"axis": "nan 0 1"}, r"joint 'j': <axis xyz='nan 0 1'>"),
        ({"inertia": ROD.replace('ixx="0.1"', 'ixx="-0.1"')}, r"link 'arm': rotational inertia must be positive semi"),
        ({"inertia": ROD.replace('ixy="0"', 'ixy="0.2"')}, r"link 'arm': rotational inertia must be positive semi"),
        ({"axis": "0 0 0"}, r"joint 'j': its axis must be a non-zero 3-vector"),
        ({"kind": "hinge"}, r"joint 'j': unknown joint type 'hinge'"),
        ({"joint_extra": LIMIT.replace('lower="-1" upper="1"', 'lower="1" upper="-1"')}, r"lower <= upper, got \["),
    ],
    ids=["negative-mass", "nan-mass", "empty-mass", "short-origin", "inf-mass", "text-mass", "nan-inertia",
         "nan-origin", "nan-axis", "negative-moment", "indefinite", "zero-axis", "bad-type", "inverted-limits"],
)
def test_non_physical_links_are_refused(tmp_path, kwargs, match):
    path = write(tmp_path, one_link(**kwargs))
    message = refused(path, match)
    assert message.startswith(f"{path}: ")
    assert "validate=False" in message or "joint type" in message  # urdfdom refuses unknown types anyway


def test_opt_out_loads_the_model_as_pinocchio_reads_it(tmp_path):
    model = bi.load(write(tmp_path, one_link(mass="-1")), validate=False).model
    assert model.inertias[1].mass == -1.0
    with pytest.warns(bi.ModelWarning, match="urdfdom: Inertial: mass \\[nan\\] is not a float"):
        robot = bi.load(write(tmp_path, one_link(mass="nan")), validate=False)
    assert robot.model.inertias[1].mass == 0.0  # what urdfdom makes of it
    assert not robot.validated


def test_triangle_inequality_is_reported_and_loaded_as_written(tmp_path):
    bad = 'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.5"'
    with pytest.warns(bi.ModelWarning, match=r"link 'arm'.*violate the triangle inequality"):
        robot = bi.load(write(tmp_path, one_link(inertia=bad)))
    assert np.allclose(np.diag(robot.model.inertias[1].inertia), [0.1, 0.1, 0.5], rtol=1e-15, atol=0)


@pytest.mark.parametrize(
    "inertia",
    [
        'ixx="0.0833333" ixy="0" ixz="0" iyy="0.0833334" iyz="0" izz="0"',  # a thin rod, printed to 6 digits
        'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.2"',  # a thin disc: the equality case
        'ixx="0.1" ixy="1e-19" ixz="0" iyy="0.1" iyz="0" izz="-1e-12"',  # CAD rounding below zero
        'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',  # a point mass, off the joint axis
    ],
    ids=["thin-rod", "thin-disc", "rounding", "point-mass"],
)
def test_edge_cases_of_real_bodies_pass_silently(tmp_path, inertia):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = bi.load(write(tmp_path, one_link(inertia=inertia)))
    assert robot.model.nv == 1


def test_massless_leaf_on_a_moving_joint_is_locked(tmp_path):
    tip = ('<link name="tip"/><joint name="wrist" type="revolute"><parent link="arm"/><child link="tip"/>'
           f'<origin xyz="0 0 -1"/><axis xyz="0 1 0"/>{LIMIT}</joint>')
    path = write(tmp_path, one_link(extra=tip))
    assert pin.buildModelFromUrdf(str(path)).nv == 2  # pinocchio keeps it: M has a zero column
    with pytest.warns(bi.ModelWarning, match=r"joints wrist move only massless links.*locked"):
        robot = bi.load(path)
    assert robot.joint_names == ["j"] and robot.locked_joints == ("wrist",)
    assert "tip" in robot.frame_names  # its frame is kept, at the locked configuration
    M = robot.mass_matrix(np.array(robot.q0))
    assert M[0, 0] == pytest.approx(0.1 + 1.0 * 0.5**2, rel=1e-14)  # I_yy + m l^2


def test_massless_link_with_inertia_is_reported(tmp_path):
    ghost = (f'<link name="ghost"><inertial><mass value="0"/><inertia {ROD}/></inertial></link>'
             '<joint name="mount" type="fixed"><parent link="arm"/><child link="ghost"/></joint>')
    with pytest.warns(bi.ModelWarning, match=r"link 'ghost': massless but with a rotational inertia"):
        robot = bi.load(write(tmp_path, one_link(extra=ghost)))
    assert np.allclose(np.diag(robot.model.inertias[1].inertia), 0.2, rtol=1e-15, atol=0)  # merged as written


def test_massless_links_on_fixed_joints_need_nothing(tmp_path):
    sensor = '<link name="imu"/><joint name="mount" type="fixed"><parent link="arm"/><child link="imu"/></joint>'
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = bi.load(write(tmp_path, one_link(extra=sensor)))
    assert robot.joint_names == ["j"]


def test_a_robot_without_mass_or_motion_is_refused(tmp_path):
    refused(write(tmp_path, one_link(mass="0", inertia=ROD.replace("0.1", "0"))), r"no body has mass")
    refused(write(tmp_path, one_link(kind="fixed", joint_extra="")), r"nothing can move \(nv = 0.*root='free-flyer'")


def test_point_mass_on_its_own_axis_is_a_singular_mass_matrix(tmp_path):
    path = write(tmp_path, one_link(inertia=ROD.replace("0.1", "0"), xyz="0 0 0"))
    message = refused(path, r"mass matrix is singular at q0 .* along joint\(s\) j: moving it moves no mass")
    assert message.startswith(f"{path}: ") and "validate=False" in message


def test_robot_from_a_pinocchio_model_is_validated():
    model = pin.buildModelFromXML(one_link())
    body = pin.Inertia(2.0, np.zeros(3), np.eye(3))
    body.mass = -2.0
    model.inertias[1] = body
    with pytest.raises(bi.InvalidInputError, match=r"joint 'j': its body mass must be >= 0"):
        bi.Robot("coded", model, "fixed")
    body = pin.Inertia(2.0, np.zeros(3), np.eye(3))
    body.inertia = np.diag([1.0, 1.0, -1.0])  # pinocchio's constructor refuses this, the attribute does not
    model.inertias[1] = body
    with pytest.raises(bi.InvalidInputError, match=r"joint 'j'.*positive semi-definite"):
        bi.Robot("coded", model, "fixed")
    assert bi.Robot("coded", model, "fixed", validate=False).model.nv == 1


# ------------------------------------------------------------------- trees
def test_loops_and_forests_are_refused_with_the_links_named(tmp_path):
    back = '<joint name="k" type="fixed"><parent link="arm"/><child link="world"/></joint>'
    refused(write(tmp_path, one_link(extra=back)), r"joints form a loop through links (world -> arm -> world|arm -> w)")
    two = ('<link name="arm2"/><joint name="k" type="fixed"><parent link="world"/><child link="arm2"/></joint>'
           '<joint name="k2" type="fixed"><parent link="arm2"/><child link="arm"/></joint>')
    refused(write(tmp_path, one_link(extra=two)), r"link 'arm' has two parent joints, 'j' and 'k2'")
    refused(write(tmp_path, one_link(extra='<link name="lost"/>')), r"2 root links \['world', 'lost'\]")
    dangling = '<joint name="k" type="fixed"><parent link="arm"/><child link="ghost"/></joint>'
    refused(write(tmp_path, one_link(extra=dangling)), r"joint 'k': its child link 'ghost' is not a <link>")
    refused(write(tmp_path, one_link(extra='<link name="arm"/>')), r"link names must be unique.*\['arm'\]")


# ------------------------------------------------------------------- files
def test_missing_file_says_so_and_a_name_lists_the_robots(tmp_path):
    message = refused(tmp_path / "x.urdf", r"robot file .*x.urdf' does not exist")
    assert "talos" not in message
    with pytest.raises(bi.UnknownNameError, match="valid robot names: .*talos"):
        bi.load("talo")
    refused(tmp_path, r"is not a file")


@pytest.mark.parametrize(
    "text, match",
    [
        ("", r"the file is empty"),
        ("   \n", r"the file is empty"),
        ("solid cube\nendsolid cube\n", r"not an XML file"),
        ('<sdf version="1.6"><model name="m"/></sdf>', r"root element is <sdf>.*SDFormat"),
        ('<robot name="r"><xacro:macro name="m"/></robot>', r"a xacro file, not URDF: expand it first"),
        ('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="${prefix}base"/></robot>',
         r"a xacro file"),
        ('<robot xmlns:xacro="http://wiki.ros.org/xacro"></robot>', r"has no <link>: not a robot description"),
        ('<robot><link name="a"/></robot>', r"has no name attribute"),
    ],
    ids=["empty", "blank", "stl", "sdf", "xacro", "xacro-expr", "macro-file", "no-name"],
)
def test_bad_files_get_one_line(tmp_path, text, match):
    refused(write(tmp_path, text), match)


def test_binary_file(tmp_path):
    path = tmp_path / "mesh.urdf"
    path.write_bytes(bytes(range(256)))
    refused(path, r"not a text file")


def test_urdfdom_reason_is_folded_into_the_line_and_stderr_stays_clean(tmp_path, capfd):
    path = write(tmp_path, one_link(joint_extra=""))  # a revolute joint without <limit>: urdfdom refuses it
    refused(path, r"not a valid URDF: .*does not specify limits")
    assert "Error" not in capfd.readouterr().err
    os.write(2, b"fd 2 restored\n")
    assert "fd 2 restored" in capfd.readouterr().err


def test_real_xacro_macro_file_of_example_robot_data():
    refused(catalog.erd_path("ur_description/urdf/ur3.urdf"), r"ur3.urdf: the <robot> has no <link>")


# ------------------------------------------------------------------ memory
def chain(n: int) -> str:
    body = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, n + 1):
        body.append(f'<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="1"/>'
                    f'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
                    f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
                    f'<origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>{LIMIT}</joint>')
    return "".join(body) + "</robot>"


def test_a_1500_link_chain_is_refused_before_its_data_is_built(tmp_path):
    need = validation.MEMORY_SAFETY * validation.data_bytes(1500)
    free = validation.available_memory()
    if free is None or free >= need:
        pytest.skip(f"this machine could hold {need / 1e9:.0f} GB")
    message = refused(write(tmp_path, chain(1500)), r"too large for this machine: nv = 1500, .* GB .* available")
    assert f"{validation.data_bytes(1500) / 1e9:.3g} GB" in message
    model = pin.buildModelFromXML(chain(1500))
    with pytest.raises(bi.InvalidInputError, match="too large"):
        validation.check_memory(model, "chain", available=10**9)
    validation.check_memory(model, "chain", available=10**12)  # the same estimate fits a 1 TB machine


_MEASURE = """
import json, os, sys, pinocchio as pin
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
model = pin.buildModelFromXML(sys.stdin.read())
before = rss()
data = model.createData()
print(json.dumps({"nv": model.nv, "bytes": rss() - before}))
"""


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs /proc to measure memory")
def test_memory_estimate_bounds_the_measured_growth():
    """The estimate is an upper bound of what createData really takes, and not a loose one (fresh process)."""
    out = subprocess.run([sys.executable, "-c", _MEASURE], input=chain(150), capture_output=True, text=True,
                         check=True, timeout=120)
    measured = json.loads(out.stdout)
    assert measured["nv"] == 150
    estimate = validation.data_bytes(150)
    assert measured["bytes"] <= estimate <= 1.5 * measured["bytes"], (measured, estimate)


# ------------------------------------------------------------------ meshes
STL = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n"


def with_mesh(uri: str) -> str:
    visual = f'<visual><geometry><mesh filename="{uri}"/></geometry></visual>'
    return one_link().replace("</inertial></link>", f"</inertial>{visual}</link>")


def test_example_robot_data_file_by_path_finds_its_meshes():
    path = catalog.erd_path("solo_description/robots/solo12.urdf")
    robot = bi.load(path)
    meshes = [g.meshPath for g in robot.visual_model.geometryObjects]
    assert meshes and all(os.path.isfile(m) for m in meshes)


def test_missing_package_names_the_package_and_the_fix(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    path = write(tmp_path, with_mesh("package://my_meshes/arm.stl"))
    robot = bi.load(path)
    with pytest.raises(bi.InvalidInputError, match=r"no package directory holds my_meshes/.*package_dirs=") as info:
        _ = robot.visual_model
    assert "\n" not in str(info.value)
    share = tmp_path / "share"
    (share / "my_meshes").mkdir(parents=True)
    (share / "my_meshes" / "arm.stl").write_text(STL)
    assert bi.load(path, package_dirs=[share]).visual_model.ngeoms == 1
    assert bi.load(path, package_dirs=str(share)).visual_model.ngeoms == 1
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(share))
    assert bi.load(path).visual_model.ngeoms == 1
    with pytest.raises(bi.InvalidInputError, match="package_dirs: .* is not an existing folder"):
        bi.load(path, package_dirs=[tmp_path / "nowhere"])


def test_missing_collision_meshes_do_not_stop_the_visual_model(tmp_path):
    (tmp_path / "arm.stl").write_text(STL)
    text = with_mesh("arm.stl").replace(
        "</link>", '<collision><geometry><mesh filename="package://gone/arm.stl"/></geometry></collision></link>', 1
    )
    assert bi.load(write(tmp_path, text)).visual_model.ngeoms == 1


def test_missing_absolute_mesh_file(tmp_path):
    robot = bi.load(write(tmp_path, with_mesh(f"file://{tmp_path}/gone.stl")))
    with pytest.raises(bi.InvalidInputError, match=r"mesh file .*gone.stl' not found"):
        _ = robot.visual_model


# --------------------------------------------------------------- SRDF poses
SRDF = """<?xml version="1.0"?>
<robot name="{name}"><group_state name="{pose}" group="all">{joints}</group_state></robot>
"""


def test_missing_reference_pose_is_reported(tmp_path):
    anymal = bi.load("anymal", root="fixed")
    joints = "".join(f'<joint name="{n}" value="0.3"/>' for n in anymal.joint_names)
    srdf = write(tmp_path, SRDF.format(name="anymal", pose="crouch", joints=joints), "anymal.srdf")
    with pytest.warns(bi.ModelWarning, match=r"anymal.srdf' has no reference pose 'standing'.*neutral"):
        robot = bi.load("anymal", root="fixed", srdf=srdf)
    assert robot.default_pose is None
    assert np.array_equal(robot.q0, pin.neutral(robot.model))
    crouch = bi.load("anymal", root="fixed", srdf=srdf, pose="crouch")
    assert np.allclose(crouch.q0, 0.3, rtol=0, atol=1e-15)
    with pytest.raises(bi.UnknownNameError, match=r"reference pose of anymal.srdf 'standing'.*crouch"):
        bi.load("anymal", root="fixed", srdf=srdf, pose="standing")
    with pytest.raises(bi.UnknownNameError, match=r"'kneel'.*half_sitting"):
        bi.load("talos", pose="kneel")
    other = write(tmp_path, SRDF.format(name="talos", pose="up", joints='<joint name="torso_1_joint" value="1"/>'),
                  "other.srdf")
    with pytest.warns(bi.ModelWarning, match=r"reference pose 'up' sets none of the model's joints"):
        bi.load("anymal", root="fixed", srdf=other, pose="up")
    with pytest.raises(bi.InvalidInputError, match="needs an SRDF"):
        bi.load(catalog.robots_dir() / "pendulum_cart.urdf", pose="up")


# ------------------------------------------------------------- real robots
ERD = catalog.erd_share() / "example-robot-data" / "robots"
REFUSED = {  # example-robot-data files that break a rule (fixed root), with the reason
    "ur_description/urdf/ur3.urdf": r"has no <link>",  # a xacro macro file
    "hector_description/robots/quadrotor_base.urdf": r"nothing can move",  # floating robots: root="free-flyer"
    "iris_description/robots/iris_simple.urdf": r"nothing can move",
    "icub_description/robots/icub.urdf": r"mass matrix is singular .* neck_yaw",  # the head: a point mass on its axis
    "romeo_description/urdf/romeo_laas_small.urdf": r"link 'body': rotational inertia must be positive semi",
}
FILES = sorted(os.path.relpath(f, ERD) for f in glob.glob(str(ERD / "**" / "*.urdf"), recursive=True))


def test_the_corpus_is_example_robot_datas():
    assert len(FILES) >= 60 and set(REFUSED) <= set(FILES)


@pytest.mark.parametrize("relative", FILES)
def test_every_example_robot_data_file_loads_or_is_refused_for_its_reason(relative):
    path = ERD / relative
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bi.ModelWarning)  # quirks loaded as written are fine here
        if relative in REFUSED:
            refused(path, REFUSED[relative])
            return
        robot = bi.load(path)
    assert robot.model.nv >= 1
    assert np.isfinite(robot.mass_matrix(np.array(robot.q0))).all()


@pytest.mark.parametrize("name", bi.available_robots())
def test_catalog_robots_load_validated(name):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = bi.load(name)
    assert robot.validated
    quirks = [str(w.message) for w in caught if issubclass(w.category, bi.ModelWarning)]
    # only these catalog robots ship quirks: anymal_c's cameras and hatch (triangle inequality), romeo's fingers
    # (massless: locked; mimic joints), panda's fingers and talos_full's grippers (mimic joints, loaded independent)
    assert bool(quirks) == (name in ("anymal_c", "romeo", "panda", "talos_full")), quirks


def _rotated(moments, rng) -> str:
    """URDF inertia attributes of principal ``moments`` turned by a random rotation (R diag(m) R^T)."""
    R = pin.exp3(rng.standard_normal(3))
    I = R @ np.diag(moments) @ R.T
    keys = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}
    return " ".join(f'{k}="{float(I[i, j])!r}"' for k, (i, j) in keys.items())


@pytest.mark.parametrize("seed", range(8))
def test_verdicts_follow_the_principal_moments_of_rotated_tensors(tmp_path, seed):
    """Whatever the orientation, the verdict is that of the principal moments the tensor was built from."""
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(0.1, 1.0, 2)
    cases = {
        "physical": sorted([a, b, rng.uniform(abs(a - b), a + b)]),  # a triangle: loads silently
        "impossible": [a, b, (a + b) * rng.uniform(1.2, 2.0)],  # no rigid body: a warning
        "negative": [-rng.uniform(0.05, 0.5) * a, a, b],  # indefinite: refused
    }
    for kind, moments in cases.items():
        path = write(tmp_path, one_link(inertia=_rotated(moments, rng)), f"{kind}.urdf")
        if kind == "negative":
            refused(path, r"link 'arm': rotational inertia must be positive semi-definite")
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            robot = bi.load(path)
        found = [str(w.message) for w in caught if issubclass(w.category, bi.ModelWarning)]
        assert bool(found) == (kind == "impossible"), (kind, moments, found)
        got = np.linalg.eigvalsh(robot.model.inertias[1].inertia)
        assert np.allclose(got, sorted(moments), rtol=0, atol=1e-14)


# ------------------------------------------------------------------ garbage
TOKENS = st.sampled_from(["1", "0", "-1", "0.5", "nan", "inf", "-inf", "1e400", "", "abc", "1 2", "0 0 0", "1,0,0",
                          "0x10", "1e-300", "+2", " 3 "])
SLOTS = st.fixed_dictionaries({"mass": TOKENS, "axis": TOKENS, "xyz": TOKENS,
                               "kind": st.sampled_from(["revolute", "continuous", "prismatic", "fixed", "floating",
                                                        "planar", "ball", ""]),
                               "ixx": TOKENS, "ixy": TOKENS})


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(slots=SLOTS, validate=st.booleans())
def test_garbage_numbers_give_a_robot_or_one_line(tmp_path, capfd, slots, validate):
    inertia = ROD.replace('ixx="0.1"', f'ixx="{slots["ixx"]}"').replace('ixy="0"', f'ixy="{slots["ixy"]}"')
    text = one_link(mass=slots["mass"], inertia=inertia, axis=slots["axis"], xyz=slots["xyz"], kind=slots["kind"])
    path = write(tmp_path, text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bi.ModelWarning)
        try:
            robot = bi.load(path, validate=validate)
        except bi.BundleImpactError as exc:
            assert "\n" not in str(exc) and str(exc)
        else:
            if validate:
                assert np.isfinite(robot.mass_matrix(np.array(robot.q0))).all()
    assert "Error" not in capfd.readouterr().err  # urdfdom's lines never reach the terminal


MUTATIONS = [
    ('<parent link="world"/>', ""), ('<child link="arm"/>', ""), ('name="arm"', ""), ('name="j"', ""),
    ('<robot name="hostile">', "<robot>"), ("</robot>", ""), ('link="world"', 'link="arm"'), ("<inertial>", ""),
    ('<mass value="1"/>', ""), ("<inertia ", "<inertia ixx='1' "), ('type="revolute"', ""),
    ("<axis", "<axis xyz='1 0 0'"),
    ('<link name="world"/>', '<link name="world"/><link name="world"/>'), ("<?xml", "<?xml?"), ("<", "&lt;"),
]


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(picks=st.lists(st.sampled_from(range(len(MUTATIONS))), min_size=1, max_size=3, unique=True))
def test_broken_structure_gives_a_robot_or_one_line(tmp_path, capfd, picks):
    text = one_link()
    for k in picks:
        old, new = MUTATIONS[k]
        text = text.replace(old, new, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bi.ModelWarning)
        try:
            bi.load(write(tmp_path, text))
        except bi.BundleImpactError as exc:
            assert "\n" not in str(exc) and str(exc)
    assert "Error" not in capfd.readouterr().err


ANYTHING = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True, allow_infinity=True),
                     st.text(max_size=8), st.lists(st.floats(-20, 20), max_size=4), st.just(["/nonexistent"]))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(root=ANYTHING, gravity=ANYTHING, package_dirs=ANYTHING, pose=ANYTHING, validate=ANYTHING)
def test_load_arguments_give_a_robot_or_one_line(root, gravity, package_dirs, pose, validate):
    try:
        robot = bi.load("pendulum_cart", root=root, gravity=gravity, package_dirs=package_dirs, pose=pose,
                        validate=validate)
    except bi.BundleImpactError as exc:
        assert "\n" not in str(exc) and str(exc)
    else:
        assert robot.model.nv >= 2 and np.isfinite(robot.model.gravity.linear).all()


@pytest.mark.parametrize(("mass", "moment"), [("1e300", "1e300"), ("1e-300", "1e-300"), ("1e70", "1e70")],
                         ids=["huge", "tiny", "astronomical"])
def test_masses_beyond_float64s_scale_are_refused(tmp_path, mass, moment):
    """A 1e300 kg link overflows every norm, a 1e-300 one underflows to 0: refused in one line, not analysed."""
    inertia = ROD.replace('"0.1"', f'"{moment}"')
    message = refused(write(tmp_path, one_link(mass=mass, inertia=inertia)), r"mass matrix's largest entry at q0 is")
    assert "other units" in message and "validate=False" in message
    bi.load(write(tmp_path, one_link(mass="1e-9", inertia=ROD.replace('"0.1"', '"1e-12"')), "nano.urdf"))
    bi.load(write(tmp_path, one_link(mass="1e9", inertia=ROD.replace('"0.1"', '"1e12"')), "ship.urdf"))


def test_mimic_joints_are_reported_as_loaded_independent(tmp_path):
    """pinocchio's URDF parser ignores <mimic> by default: the user is told the coupling is not modelled."""
    finger = ('<link name="finger"><inertial><mass value="0.1"/><inertia ' + ROD + '/></inertial></link>'
              '<joint name="k" type="revolute"><parent link="arm"/><child link="finger"/><axis xyz="0 1 0"/>'
              + LIMIT + '{mimic}</joint>')
    path = write(tmp_path, one_link(extra=finger.format(mimic='<mimic joint="j" multiplier="-1"/>')))
    with pytest.warns(bi.ModelWarning, match=r"mimic joint 'k' \(of 'j'\) loaded as an independent joint"):
        robot = bi.load(path)
    assert robot.model.nv == 2  # as pinocchio reads it
    with warnings.catch_warnings():
        warnings.simplefilter("error", bi.ModelWarning)
        bi.load(write(tmp_path, one_link(extra=finger.format(mimic="")), "plain.urdf"))
        fixed = finger.replace('type="revolute"', 'type="fixed"').format(mimic='<mimic joint="j"/>')
        bi.load(write(tmp_path, one_link(extra=fixed), "fixed.urdf"))  # talos_reduced's grippers: nothing moves


def test_a_root_over_the_urdfs_own_base_is_named_as_a_redundant_motion():
    """compass_gait has its x, z rails: a free-flyer on top moves the same way twice, which is not 'no mass'."""
    path = catalog.robots_dir() / "compass_gait.urdf"
    message = refused(path, r"two of them make the same motion", root="free-flyer")
    assert "root_joint" in message and "keep the URDF's root" in message and "a zero axis" not in message
