"""The command line, run in-process through its main() and once as the installed console script."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact import _catalog as catalog
from bundleimpact.analysis import natural_guards
from bundleimpact.cli import main


def test_analyse_talos_table(capsys):
    assert main(["analyse", "talos", "--joints", "1", "--frames", "2", "--samples", "3"]) == 0
    out = capsys.readouterr().out
    assert "symmetries dim 3: x, y, yaw" in out
    assert "broken by gravity: z, roll, pitch" in out
    assert "locked inertia at half_sitting" in out
    assert "left_sole_link.z" in out and "preserved" in out


def test_analyse_json_zero_gravity(capsys):
    assert main(["analyse", "talos", "--zero-gravity", "--json", "--joints", "0", "--frames", "1",
                 "--samples", "3"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["symmetry_algebra"]["names"] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert len(data["locked_inertia"]) == 6
    foot = data["guards"][0]
    assert foot["exterior"] and not foot["vertical"] and foot["connection"] == "changed"


def test_analyse_a_urdf_path(capsys):
    path = catalog.robots_dir() / "pendulum_cart.urdf"
    assert main(["analyse", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["symmetry_algebra"]["names"] == ["x"]
    wall = next(g for g in data["guards"] if g["guard"].startswith("x >="))
    assert wall["exterior"] and wall["connection"] == "changed"


def test_robots_lists_names(capsys):
    assert main(["robots", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["talos"]["nv"] == 38 and rows["talos"]["root"] == "free-flyer"
    assert rows["ur5"]["root"] == "fixed"
    for name in ("talos", "anymal", "go2", "solo12", "bolt", "panda", "ur5", "pendulum_cart"):
        assert name in rows


def test_errors_are_one_line(capsys):
    assert main(["analyse", "no_such_robot"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: unknown robot 'no_such_robot'") and err.count("\n") == 1
    assert "talos" in err


def test_console_script_is_installed():
    """The entry point installed beside this interpreter (the venv's bin/) runs."""
    exe = Path(sys.executable).parent / "bundleimpact"
    assert exe.is_file(), f"no console script at {exe}: install the package (pip install -e .)"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, check=True).stdout
    assert "analyse" in out and "robots" in out


def test_simulate_cart_between_stops(capsys, tmp_path):
    out = tmp_path / "cart.npz"
    code = main(["simulate", "pendulum_cart", "--guard", "theta>=-0.5", "--guard", "theta<=0.5", "--vel", "theta=3",
                 "--t-final", "2", "-o", str(out), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "finished" and data["impacts"] == 5 and data["output"] == str(out)
    assert all(abs(e["momentum_jump"][0]) < 1e-12 for e in data["events"])  # the rail momentum is kept
    from bundleimpact.io.results import load_result

    assert len(load_result(out).impacts) == 5


def test_simulate_drop_with_strikes(capsys, tmp_path):
    code = main(["simulate", "bolt", "--guard", "FL_FOOT.z>=0", "--guard", "FR_FOOT.z>=0", "--strike", "point",
                 "--drop", "0.05", "--group", "translations", "--t-final", "0.15", "-o", str(tmp_path / "b.npz")])
    assert code == 0
    out = capsys.readouterr().out
    assert "FL_FOOT.z >= 0" in out and "FR_FOOT.z >= 0" in out and "1 impacts" in out  # together: one problem


def test_simulate_bad_guard_is_one_line(capsys):
    assert main(["simulate", "pendulum_cart", "--guard", "theta=>1"]) == 1
    err = capsys.readouterr().err
    assert "cannot read guard 'theta=>1'" in err and err.count("\n") == 1
    assert main(["simulate", "pendulum_cart", "--guard", "thta>=0"]) == 1
    assert "valid 1-DoF joint names: x, theta" in capsys.readouterr().err



@pytest.mark.parametrize(("spec", "says"), [
    ("tool0.w>=0", "unknown axis 'w' of frame 'tool0' in guard 'tool0.w>=0'; valid axes: x, y, z, -x, -y, -z"),
    ("com.q<=0", "unknown axis 'q' of the centre of mass in guard 'com.q<=0'; valid axes: x, y, z, -x, -y, -z"),
])
def test_a_guard_with_a_bad_axis_names_the_axis(capsys, spec, says):
    """A frame (or com) before the dot: the axis is what is unknown, not a joint 'tool0.w'."""
    ur5 = catalog.erd_path("ur_description/urdf/ur5_robot.urdf")
    assert main(["simulate", str(ur5), "--guard", spec]) == 1
    err = capsys.readouterr().err
    assert err == f"bundleimpact: error: {says}\n"


@pytest.mark.parametrize(("argv", "says"), [
    (["analyse", str(catalog.erd_path("hector_description/robots/quadrotor_base.urdf")), "--root", "fixed"],
     "nothing can move (nv = 0: every joint is fixed); a floating robot needs --root free-flyer"),
    (["simulate", "ur5", "--group", "se3"], "--group se3 needs a moving root, and ur5's is fixed: load it with --root "
     "free-flyer or planar, or log --group auto, none or joints:NAME,..."),
    (["simulate", "ur5", "--root", "planar", "--group", "se3"], "--group se3: a planar root only carries se(2)"),
    (["scenario", "solo12_stand", "--t-final", "-1"], "--t-final must be > 0, got -1"),
    (["scenario", "solo12_stand", "--group", "se4"], "--group must be one of se3, se2, translations, "),
    (["walk", "talos"], "talos is not a sagittal walker (its root is a free-flyer joint, not two prismatic joints "
     "along world x then z): walk takes compass_gait, rimless_wheel, simplest_walker, kneed_walker, five_link_biped"),
    (["walk", "ur5", "--continue", "slope=1:2deg"], "its joints 1 and 2 are shoulder_pan_joint and "
     "shoulder_lift_joint, not two prismatic joints"),
])
def test_errors_speak_the_options_of_the_command_line(capsys, argv, says):
    """Not the library's keywords (root='free-flyer', load(...), t_final) nor pinocchio's class names."""
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: ") and err.count("\n") == 1 and says in err, err
    assert "='" not in err and "load(" not in err and "t_final" not in err and "JointModel" not in err, err


def _edited_walker(tmp_path: Path, name: str, edits: dict[str, str]) -> Path:
    """A shipped walker's URDF with each key of ``edits`` replaced by its value (a walker walk cannot infer)."""
    text = (catalog.robots_dir() / f"{name}.urdf").read_text()
    for old, new in edits.items():
        assert old in text
        text = text.replace(old, new) if old.startswith("_") else text.replace(old, new, 1)  # "_foot": every one
    path = tmp_path / f"{name}_edited.urdf"
    path.write_text(text)
    return path


_HUB = 'ixx="0.0" ixy="0" ixz="0" iyy="0.0" iyz="0" izz="0.0"'
"""The rimless wheel's point-mass hub (a singular mass matrix, which load refuses by path): given an inertia."""


@pytest.mark.parametrize(("name", "edits", "says"), [
    ("compass_gait", {"_foot": "_end"}, "walk finds a walker's feet by these names: name the foot links of the URDF "
     "so"),
    ("compass_gait", {'origin xyz="0 0 -1.0"': 'origin xyz="0 0 -0.9"'}, "walk swaps the legs of a biped whose two "
     "legs are alike: make them mirror each other in the URDF"),
    ("rimless_wheel", {'origin xyz="0.0 0 -1.0"': 'origin xyz="0.0 0 -0.9"', _HUB: _HUB.replace("0.0", "0.1")},
     "walk takes a wheel whose spoke tips sit on one joint's link, evenly spaced at one radius"),
], ids=["no-feet", "unlike-legs", "uneven-spokes"])
def test_a_walker_walk_cannot_infer_is_refused_in_the_command_lines_words(capsys, tmp_path, name, edits, says):
    """The refusal told command-line users to pass a WalkerSpec, a class of the Python API they cannot reach."""
    path = _edited_walker(tmp_path, name, edits)
    with pytest.raises(bi.InvalidInputError, match=r"pass a WalkerSpec\("):  # the library's words, for its users
        bi.gait.walker_spec(bi.load(path))
    assert main(["walk", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: ") and err.count("\n") == 1 and says in err, err
    assert "WalkerSpec" not in err, err


def test_walk_takes_the_walkers_it_names():
    """WALKERS, which the refusal lists, are the shipped robots that are sagittal walkers."""
    from bundleimpact._cli_run import WALKERS, load_walker

    shipped = [e.name for e in catalog.CATALOG.values() if e.shipped]
    for name in shipped:
        if name in WALKERS:
            assert load_walker(name).name == name
        else:
            with pytest.raises(bi.InvalidInputError, match="is not a sagittal walker"):
                load_walker(name)


def test_a_strike_that_cannot_slide_says_raise_friction_as_an_option(capsys, tmp_path):
    assert main(["simulate", "bolt", "--guard", "FL_FOOT.z>=0", "--guard", "FR_FOOT.z>=0", "--strike", "flat",
                 "--friction", "0.05", "--drop", "0.05", "--t-final", "0.3", "-o", str(tmp_path / "b.npz")]) == 0
    out = capsys.readouterr().out
    assert "a flat contact does not slide: raise --friction, or --friction none to stick" in out, out
    assert "friction=" not in out and "None" not in out


@pytest.mark.parametrize(("guards", "says"), [
    (["elbow_joint>=-3", "elbow_joint>=-3"], "--guard 'elbow_joint >= -3' is given twice: give each guard once"),
    (["elbow_joint>=-3", "elbow_joint >= -3.0"], "--guard 'elbow_joint >= -3' is given twice (as 'elbow_joint>=-3' "
     "and 'elbow_joint >= -3.0'): give each guard once"),
    (["tool0.z<=0", "elbow_joint>=-3", "tool0.-z>=0"], "is given twice (as 'tool0.z<=0' and 'tool0.-z>=0')"),
    (["elbow_joint>=0"], "--strike point applies to frame guards (FRAME.z>=VALUE) only, and the guards given are "
     "joint or com guards: add a frame guard, or leave --strike out"),
    (["com.z>=-0.2"], "--strike point applies to frame guards (FRAME.z>=VALUE) only"),
])
def test_a_guard_given_twice_or_a_strike_without_frame_guards_is_refused(capsys, tmp_path, guards, says):
    """A duplicate was run as two guards struck together ('A + A'); --strike on joint guards was left unsaid."""
    argv = ["simulate", "ur5", "--t-final", "0.01", "-o", str(tmp_path / "u.npz")]
    argv += [x for g in guards for x in ("--guard", g)]
    assert main([*argv, "--strike", "point"] if "--strike" in says else argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: ") and err.count("\n") == 1 and says in err, err


def test_guards_are_echoed_as_written(capsys, tmp_path):
    """com.z >= -0.2, not [0.0, 0.0, 1.0] . com >= -0.2; tool0.z <= 0, not tool0.-z >= -0 (a negative zero)."""
    assert main(["simulate", "ur5", "--guard", "com.z>=-0.2", "--guard", "tool0.z<=0", "--t-final", "0.5",
                 "-o", str(tmp_path / "u.npz"), "--json"]) == 0
    events = json.loads(capsys.readouterr().out)["events"]
    assert [e["name"] for e in events] == ["com.z >= -0.2", "tool0.z <= 0"]
    ur5 = bi.load("ur5")
    names = [bi.FrameGuard(ur5, "tool0", [0, 0, -1], -0.0).name, bi.ComGuard(ur5, [0, 0, 1], -0.2).name,
             bi.JointGuard(ur5, "elbow_joint", -0.0, limit="upper").name, bi.ComGuard(ur5, [1, 0, 1], 0.1).name]
    assert names == ["tool0.-z >= 0", "com.z >= -0.2", "elbow_joint <= 0", "[0.707, 0.0, 0.707] . com >= 0.1"]

def test_walk_compass_gait(capsys):
    """The limit cycle at 3 deg, and the period doubling between 4 and 4.8 deg counted by
    GaitSweep.distinct_periods (the CLI used to count by rounding on its own)."""
    assert main(["walk", "compass_gait", "--slope", "3deg", "--sweep", "4:4.8:0.8", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["stable"] and abs(data["period"] - 0.7343) < 1e-3 and data["residual"] < 1e-10
    assert data["sweep"]["distinct_periods"] == [1, 2] and data["sweep"]["falls_deg"] == []
    from bundleimpact._cli_run import format_walk

    text = format_walk(bi.gait.find_limit_cycle(bi.load("compass_gait"), slope=math.radians(3)), data)
    assert "stable period-one gait" in text and "sweep  4.00 deg: 1 distinct step period (" in text
    assert "sweep  4.80 deg: 2 distinct step periods (" in text


def test_walk_writes_playback_and_plot(capsys, tmp_path):
    html, png = tmp_path / "walk.html", tmp_path / "cycle.png"
    assert main(["walk", "rimless_wheel", "--slope", "5deg", "--steps", "2", "--html", str(html),
                 "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "stable period-one gait" in out and f"wrote {html}" in out and f"wrote {png}" in out
    assert html.stat().st_size > 100_000 and png.stat().st_size > 10_000


def test_simulate_writes_playback(capsys, tmp_path):
    html = tmp_path / "cart.html"
    assert main(["simulate", "pendulum_cart", "--guard", "theta>=-0.5", "--guard", "theta<=0.5", "--vel", "theta=3",
                 "--t-final", "1", "-o", str(tmp_path / "cart.npz"), "--html", str(html), "--fps", "10"]) == 0
    assert html.stat().st_size > 100_000 and f"wrote {html}" in capsys.readouterr().out


def test_help_reads_well(capsys):
    for command in ("simulate", "walk", "analyse", "robots"):
        with pytest.raises(SystemExit) as info:
            main([command, "--help"])
        assert info.value.code == 0
    text = capsys.readouterr().out
    assert "JOINT>=VALUE" in text and "--slope" in text and "--zero-gravity" in text


def test_analyse_romeo_whose_massless_fingers_load_locked(capsys):
    """romeo's massless finger joints made M singular; load now locks them (bundleimpact._validation)."""
    assert main(["analyse", "romeo", "--joints", "1", "--frames", "1", "--samples", "2"]) == 0
    out, err = capsys.readouterr()
    assert "symmetries dim 3: x, y, yaw" in out and "not classified" not in out
    assert err.startswith("bundleimpact: warning: romeo: joints LFinger21") and err.count("\n") == 1  # no source line


# ---------------------------------------------------------------- a Unix tool: pipes, Ctrl-C, one-line errors
EXE = Path(sys.executable).parent / "bundleimpact"

CART_POLE = """<robot name="cart_pole">
  <link name="world"/>
  <link name="cart"><inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="pole"><inertial><origin xyz="0 0 0.5"/><mass value="0.2"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="cart"/><axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
  <joint name="theta" type="continuous"><parent link="cart"/><child link="pole"/><axis xyz="0 1 0"/></joint>
</robot>"""


def test_closed_stdout_pipe_is_quiet():
    """`bundleimpact robots | head -1`: the reader goes away; no message, exit 141 (128 + SIGPIPE)."""
    proc = subprocess.Popen([str(EXE), "robots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # before the command writes anything
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141 and err == ""


def test_ctrl_c_is_one_line_and_keeps_what_was_written(tmp_path):
    png = tmp_path / "cycle.png"
    proc = subprocess.Popen([str(EXE), "walk", "compass_gait", "--plot", str(png), "--sweep", "4:4.6:0.01"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:  # until the PNG is whole (its IEND chunk)
        if png.exists() and png.read_bytes().endswith(b"IEND\xaeB`\x82"):
            break
        time.sleep(0.05)
    time.sleep(0.3)  # into the 61-slope sweep
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err == f"bundleimpact: interrupted; kept {png}\n"
    assert png.read_bytes().startswith(b"\x89PNG") and png.stat().st_size > 10_000


@pytest.mark.parametrize(("argv", "says"), [
    (["walk", "compass_gait", "--slope", "-3deg"], "--slope must be downhill"),
    (["walk", "compass_gait", "--sweep", "-5:-4:0.5"], "--sweep '-5:-4:0.5': slopes must be downhill"),
    (["simulate", "pendulum_cart", "--restitution", "-1e-3"], "--restitution must be >= 0"),
    (["simulate", "pendulum_cart", "--drop", "-inf"], "--drop must be a finite number"),
    (["simulate", "pendulum_cart", "--t-final", "-.5"], "--t-final must be > 0"),
    (["analyse", "pendulum_cart", "--seed", "-1"], "--seed must be an integer >= 0"),
])
def test_negative_numbers_are_option_values(capsys, argv, says):
    """`--slope -3deg` is read as the slope (and refused for being uphill), not as an unknown option."""
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err == f"bundleimpact: error: {err.split('error: ', 1)[1]}" and err.count("\n") == 1 and says in err


@pytest.mark.parametrize(("argv", "says"), [
    (["walk", "compass_gait", "--sweep", "5:4:0.1"], "TO = 4 is below FROM = 5"),
    (["walk", "compass_gait", "--sweep", "4:5:0"], "--sweep STEP must be > 0"),
    (["walk", "compass_gait", "--sweep", "nan:5:1"], "--sweep FROM must be a finite number"),
    (["walk", "compass_gait", "--sweep", "4:inf:1"], "--sweep TO must be a finite number"),
    (["walk", "compass_gait", "--sweep", "4:5:1e-6"], "more than 1000"),
    (["walk", "compass_gait", "--sweep", "4:5"], "cannot read --sweep '4:5'"),
    (["walk", "compass_gait", "--slope", "nan"], "--slope must be a finite number"),
    (["walk", "compass_gait", "--slope", "89deg"], "--slope must be downhill and below 45 deg, in (0, 45) deg"),
    (["walk", "compass_gait", "--sweep", "40:50:1"], "slopes must be downhill and below 45 deg"),
    (["walk", "compass_gait", "--continue", "slope=0.5:5.5"], "'slope=0.5:5.5': TO = 5.5 rad = 315.1 deg (values "
     "without 'deg' are radians); a passive gait needs a downhill slope below 45 deg"),
    (["walk", "compass_gait", "--continue", "slope=0:5.5deg"], "'slope=0:5.5deg': FROM = 0 deg; a passive gait"),
    (["analyse", ""], "ROBOT is empty: give a name from 'bundleimpact robots' or the path of a URDF file"),
    (["analyse", "  "], "ROBOT is empty"),
    (["walk", "compass_gait", "--steps", "0"], "--steps must be an integer >= 1"),
    (["walk", "compass_gait", "--steps", "100000000"], "--steps must be <= 10000"),
    (["walk", "compass_gait", "--plot-sweep", "x.png"], "--plot-sweep needs --sweep"),
    (["analyse", "pendulum_cart", "--joints", "-1"], "--joints must be an integer >= 0"),
    (["analyse", "pendulum_cart", "--frames", "-2"], "--frames must be an integer >= 0"),
    (["analyse", "pendulum_cart", "--samples", "0"], "--samples must be an integer >= 1"),
    (["analyse", "pendulum_cart", "--samples", "1000000"], "--samples must be <= 1000"),
    (["simulate", "pendulum_cart", "--t-final", "0"], "--t-final must be > 0"),
    (["simulate", "pendulum_cart", "--t-final", "nan"], "--t-final must be a finite number"),
    (["simulate", "pendulum_cart", "--rtol", "10"], "--rtol must be <= 0.001"),
    (["simulate", "pendulum_cart", "--rtol", "0"], "--rtol must be >= 1e-14"),
    (["simulate", "pendulum_cart", "--atol", "inf"], "--atol must be a finite number"),
    (["simulate", "pendulum_cart", "--max-impacts", "-1"], "--max-impacts must be an integer >= 0"),
    (["simulate", "pendulum_cart", "--fps", "0"], "--fps must be > 0"),
    (["simulate", "pendulum_cart", "--fps", "1e9", "--html", "x.html"], "--html frames"),
    (["simulate", "pendulum_cart", "--restitution", "2"], "--restitution must be <= 1"),
    (["simulate", "pendulum_cart", "--set", "theta=nan"], "--set theta must be a finite number"),
    (["simulate", "pendulum_cart", "--vel", "theta=inf"], "--vel theta must be a finite number"),
    (["simulate", "pendulum_cart", "--set", "x=20"], "--set x (the URDF's limits) must be <= 10, got 20"),
    (["simulate", "pendulum_cart", "--guard", "theta>=1e999"], "must be a finite number, got inf"),
    (["simulate", "pendulum_cart", "--guard", "theta>=1.2.3"], "cannot read the number '1.2.3'"),
    (["simulate", "pendulum_cart", "--guard", "theta>=nan"], "the value of guard 'theta>=nan' must be a finite "
     "number, got nan"),
    (["simulate", "pendulum_cart", "--guard", "theta>=inf"], "guard 'theta>=inf' must be a finite number, got inf"),
    (["simulate", "pendulum_cart", "--guard", "theta<=-Infinity"], "must be a finite number, got -inf"),
    (["simulate", "bolt", "--guard", "FL_FOOT.z>=0", "--strike", "point", "--friction", "inf"],
     "--friction must be a finite number >= 0, or none to stick whatever the force, got 'inf'"),
    (["simulate", "bolt", "--guard", "FL_FOOT.z>=0", "--strike", "point", "--friction", "nan"],
     "--friction must be a finite number >= 0, or none to stick whatever the force, got 'nan'"),
])
def test_bad_numbers_are_one_line(capsys, argv, says):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: ") and err.count("\n") == 1 and says in err, err


def test_usage_errors_are_one_line(capsys):
    for argv in (["analyse"], ["walk", "compass_gait", "--slope"], ["simulate", "pendulum_cart", "--bogus"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error:" in err and "--help" in err, err


def test_bugs_are_reported_as_internal_errors(capsys, monkeypatch):
    """Only BundleImpactError and path errors are the user's; anything else is a bug to report."""
    from bundleimpact import cli

    def broken(args):
        raise ValueError("an internal slip")

    monkeypatch.setattr(cli, "_robots", broken)
    assert main(["robots"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (ValueError: an internal slip)" in err and "--debug" in err
    assert main(["robots", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.rstrip().endswith("with --debug")


def test_path_errors_name_the_path(capsys, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cases = [
        (["analyse", str(tmp_path / "missing.urdf")], f"no such URDF file (ROBOT): {tmp_path / 'missing.urdf'}"),
        (["analyse", str(tmp_path) + "/"], "ROBOT is a folder"),
        (["simulate", "pendulum_cart", "-o", str(tmp_path)], f"--output is a folder, not a file: {tmp_path}"),
        (["simulate", "pendulum_cart", "-o", str(blocker / "x.npz")], f"a file is in the way: {blocker}"),
    ]
    for argv, says in cases:
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and says in err, err



@pytest.mark.parametrize(("argv", "option", "name", "valid"), [
    (["simulate", "pendulum_cart", "-o"], "--output", "x.txt", ".npz"),
    (["simulate", "pendulum_cart", "-o"], "--output", "result", ".npz"),
    (["simulate", "pendulum_cart", "--html"], "--html", "page.txt", ".html, .htm"),
    (["walk", "compass_gait", "--plot"], "--plot", "cycle.svg", ".png"),
    (["walk", "compass_gait", "--sweep", "3:3.1:0.1", "--plot-sweep"], "--plot-sweep", "sweep.pdf", ".png"),
    (["walk", "compass_gait", "--continue", "slope=3:3.1deg", "--table"], "--table", "gaits.txt", ".csv, .json"),
    (["walk", "compass_gait", "--continue", "slope=3:3.1deg", "--plot-family"], "--plot-family", "f.jpg", ".png"),
    (["scenario", "solo12_stand", "--plot"], "--plot", "s.html", ".png"),
    (["scenario", "solo12_stand", "--html"], "--html", "s.npz", ".html, .htm"),
], ids=["output-txt", "output-none", "html", "plot", "plot-sweep", "table", "plot-family", "scenario-plot",
        "scenario-html"])
def test_an_output_with_an_unknown_suffix_is_refused_before_the_run(capsys, tmp_path, argv, option, name, valid):
    """-o x.txt wrote a .npz archive into x.txt without a word: the suffix says what is written, so it must be one
    the option writes."""
    path = tmp_path / "new" / name
    assert main([*argv, str(path)]) == 1
    err = capsys.readouterr().err
    suffix = f"the unknown suffix {path.suffix!r}" if path.suffix else "no suffix"
    assert err == f"bundleimpact: error: {option} {str(path)!r} has {suffix}; valid suffixes: {valid}\n"
    assert list(tmp_path.iterdir()) == []  # refused before anything is made, its folder included


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc, where no file can be made")
def test_an_output_that_cannot_be_written_is_refused_before_the_run(capsys, tmp_path):
    """--html in /proc was refused after the run, the .npz already written; -o's missing folder named no option."""
    npz = tmp_path / "y.npz"
    assert main(["simulate", "ur5", "--t-final", "0.1", "-o", str(npz), "--html", "/proc/nope.html"]) == 1
    assert capsys.readouterr().err == "bundleimpact: error: cannot write --html: no such file or directory: " \
        "/proc/nope.html\n"
    assert list(tmp_path.iterdir()) == []  # nothing run, nothing written (no probe left behind)
    assert main(["simulate", "ur5", "--t-final", "0.1", "-o", "/proc/nope/x.npz"]) == 1
    assert capsys.readouterr().err == "bundleimpact: error: cannot make the folder of --output: no such file or " \
        "directory: /proc/nope\n"
    assert main(["scenario", "solo12_stand", "--html", str(tmp_path / "s.html"), "--plot", "/proc/s.png"]) == 1
    assert capsys.readouterr().err == "bundleimpact: error: cannot write --plot: no such file or directory: " \
        "/proc/s.png\n"
    assert list(tmp_path.iterdir()) == []

# ---------------------------------------------------------------- simulate: initial state and tolerances
@pytest.mark.parametrize("angle", [1.0, -1.0, 2.5])
def test_set_and_vel_on_a_continuous_joint(tmp_path, capsys, angle):
    """A continuous joint stores (cos, sin): --set theta=a must give the angle a, not cos = a."""
    urdf = tmp_path / "cart_pole.urdf"
    urdf.write_text(CART_POLE)
    out = tmp_path / "run.npz"
    assert main(["simulate", str(urdf), "--set", f"theta={angle}", "--vel", "theta=-3", "--vel", "x=0.5",
                 "--group", "none", "--t-final", "1e-3", "-o", str(out), "--json"]) == 0, capsys.readouterr().err
    from bundleimpact.io.results import load_result

    run = load_result(out)
    assert run.robot.model.joints[2].nq == 2  # the joint is continuous here
    q, v = run.q[0], run.v[0]
    assert abs(math.atan2(q[2], q[1]) - angle) < 1e-12 and abs(math.hypot(q[1], q[2]) - 1) < 1e-12
    assert v.tolist() == [0.5, -3.0]



def test_vel_takes_the_base_rates_of_a_planar_root(capsys, tmp_path):
    """pinocchio's planar joint has nv = 3, ordered vx, vy, wz: --vel takes those and refuses vz, wx, wy."""
    out = tmp_path / "planar.npz"
    assert main(["simulate", "ur5", "--root", "planar", "--vel", "vx=1", "--vel", "wz=2", "--vel", "elbow_joint=0.5",
                 "--group", "none", "--t-final", "1e-3", "-o", str(out)]) == 0, capsys.readouterr().err
    from bundleimpact.io.results import load_result

    run = load_result(out)
    assert run.robot.model.joints[1].shortname() == "JointModelPlanar"
    assert run.v[0].tolist() == [1.0, 0.0, 2.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    capsys.readouterr()
    cases = [
        (["--root", "planar", "--vel", "vz=1"], "--vel vz: a planar root has the base rates vx, vy, wz"),
        (["--root", "planar", "--vel", "root_joint=1"], "--vel root_joint: the root joint moves by its base rates: "
                                                         "a planar root has the base rates vx, vy, wz"),
        (["--vel", "vx=1"], "--vel vx: a fixed root has no base rates"),
        (["--root", "planar", "--vel", "nope=1"], "--vel nope: unknown name; valid --vel names: shoulder_pan_joint, "),
    ]
    for extra, says in cases:
        assert main(["simulate", "ur5", *extra, "-o", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.startswith("bundleimpact: error: ") and err.count("\n") == 1 and says in err, err
    assert "vx, vy, wz" in err
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    assert "planar (pinocchio's planar joint: x, y and yaw" in " ".join(capsys.readouterr().out.split())


def test_a_free_flyer_starting_below_a_frame_guard_is_told_about_drop(capsys, tmp_path):
    """solo12 from its URDF starts at the neutral pose, its feet 0.32 m under the ground: lift it with --drop."""
    solo = str(catalog.erd_path("solo_description/robots/solo12.urdf"))
    argv = ["simulate", solo, "--root", "free-flyer", "--guard", "FL_FOOT.z>=0", "--t-final", "0.05", "-o",
            str(tmp_path / "s.npz")]
    assert main(argv) == 1
    assert capsys.readouterr().err == ("bundleimpact: error: initial state is inside guard 'FL_FOOT.z >= 0': FL_FOOT "
                                       "starts 0.32 m below its surface; lift the robot with --drop H (its lowest "
                                       "guarded frame H m up)\n")
    assert main([*argv, "--drop", "0.01"]) == 0 and "1 impacts" in capsys.readouterr().out

def test_atol_is_its_own_option(capsys, tmp_path):
    """A loose --atol with a tight --rtol takes fewer steps: atol reaches the integrator (it was rtol)."""
    calls = []
    for atol in ("1e-10", "1e-3"):
        assert main(["simulate", "pendulum_cart", "--vel", "theta=3", "--rtol", "1e-10", "--atol", atol,
                     "--group", "none", "--t-final", "1", "-o", str(tmp_path / "c.npz"), "--json"]) == 0
        calls.append(json.loads(capsys.readouterr().out)["aba_calls"])
    assert calls[1] < calls[0]


# ---------------------------------------------------------------- analyse: the hint and the guard table
def test_floating_base_path_gets_the_free_flyer_hint(capsys):
    path = catalog.erd_path("anymal_b_simple_description/robots/anymal.urdf")
    assert main(["analyse", str(path), "--joints", "2", "--frames", "2"]) == 0
    out = capsys.readouterr().out
    assert "symmetries dim 0" in out and "try --root free-flyer" in out
    assert out.count("nothing to classify") == 1
    assert main(["analyse", str(path), "--joints", "0", "--frames", "1", "--json"]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    assert len(notes) == 1 and "'base' is not attached to a world link" in notes[0]
    for robot in ("panda", str(catalog.robots_dir() / "pendulum_cart.urdf")):  # an arm; a URDF with a world link
        assert main(["analyse", robot, "--joints", "0", "--frames", "0", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["notes"] == []


@pytest.mark.parametrize(("argv", "api", "cli"), [
    ([str(catalog.erd_path("anymal_b_simple_description/robots/anymal.urdf"))], "try load(..., root='free-flyer')",
     "try --root free-flyer"),
    (["anymal", "--root", "fixed"], "fixed as asked (root='fixed')", "fixed as asked (--root fixed)"),
])
def test_analyse_notes_speak_the_options_of_the_command_line(capsys, argv, api, cli):
    """The note said load(..., root=...) to command-line users: the library's note keeps the API's words, the
    command line says them as its options (API_PHRASES), in its table and in its JSON."""
    robot = bi.load(argv[0], root=argv[2] if len(argv) > 1 else None)
    assert any(api in n for n in bi.analyse(robot, max_joints=0, max_frames=0).notes)
    for json_flag in ([], ["--json"]):
        assert main(["analyse", *argv, "--joints", "0", "--frames", "0", *json_flag]) == 0
        out = capsys.readouterr().out
        notes = json.loads(out)["notes"] if json_flag else [x for x in out.splitlines() if x.startswith("note: ")]
        assert len(notes) == 1 and cli in notes[0], notes
        assert "load(" not in notes[0] and "='" not in notes[0], notes


def test_foot_guards_stand_on_the_ground():
    """Guards at heights from the standing pose: the lowest foot at z = 0, none below the ground."""
    for name, feet in (("a1", 4), ("talos", 2)):
        robot = bi.load(name)
        guards = [g for g in natural_guards(robot, bi.find_symmetries(robot), max_joints=0, max_frames=8)
                  if isinstance(g, bi.FrameGuard)]
        offsets = sorted(g.offset for g in guards)
        assert offsets[0] == 0.0 and all(o >= 0.0 for o in offsets)
        assert all(abs(o) <= 1e-6 for o in offsets[:feet])  # the standing pose stands on all its feet
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, np.array(robot.q0))
        z = {g.frame: data.oMf[robot.frame_id(g.frame)].translation[2] for g in guards}
        ground = min(z.values())
        assert all(abs(g.offset - (z[g.frame] - ground)) <= 5e-7 for g in guards)


WHEELED = """<robot name="wheeled_arm">
  <link name="base"><inertial><mass value="5.0"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="wheel"><inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="arm"><inertial><origin xyz="0 0 0.2"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hand"/>
  <joint name="wheel_joint" type="continuous"><parent link="base"/><child link="wheel"/>
    <origin xyz="0 0.2 -0.1"/><axis xyz="0 1 0"/></joint>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="0" velocity="0"/></joint>
  <joint name="hand_joint" type="fixed"><parent link="arm"/><child link="hand"/><origin xyz="0 0 0.4"/></joint>
</robot>"""


def test_guards_are_on_frames_that_move(tmp_path):
    """A wheel spins about its own centre: its frames do not move along any joint, so get no height guard."""
    path = tmp_path / "wheeled_arm.urdf"
    path.write_text(WHEELED)
    robot = bi.load(path, root="free-flyer")
    names = [g.name for g in natural_guards(robot, bi.find_symmetries(robot), max_joints=0, max_frames=8)]
    assert names == ["hand.z >= 0"]  # the hand is the only end frame, so it is the lowest
    from bundleimpact.analysis import end_frames

    romeo = bi.load("romeo", validate=False)  # validated, load locks the massless fingers: keep them here
    algebra = bi.find_symmetries(romeo)
    frames = [romeo.model.frames[f] for f in end_frames(romeo, algebra.massless)]
    assert "RFinger23" in algebra.massless and frames
    assert all(romeo.model.names[f.parentJoint] not in algebra.massless for f in frames)
    assert {"l_sole", "r_sole"} <= {f.name for f in frames}


TURNTABLE = """<robot name="turntable">
  <link name="world"/>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="turn" type="revolute"><parent link="world"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="0" velocity="0"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/></joint>
</robot>"""


def test_an_end_frame_that_never_changes_height_gets_no_height_guard(tmp_path):
    """An arm turning in the horizontal plane: its tip moves, never up or down; FrameGuard refuses its height, and
    analyse goes on with the joint guard instead of failing."""
    path = tmp_path / "turntable.urdf"
    path.write_text(TURNTABLE)
    robot = bi.load(path)
    assert [g.name for g in natural_guards(robot, bi.find_symmetries(robot), max_joints=1, max_frames=4)] == \
        ["turn >= -3"]
    assert [g.name for g in bi.analyse(robot, samples=2).guards] == ["turn >= -3"]


def test_analyse_without_a_bundle_says_why_once():
    """compass_gait on a free-flyer (unvalidated: load refuses it): yaw moves no mass (point masses in a plane),
    so there is no bundle; the table gives that one reason once."""
    from bundleimpact.cli import format_analysis

    robot = bi.load("compass_gait", root="free-flyer", validate=False)
    text = format_analysis(bi.analyse(robot, max_joints=1, max_frames=2, samples=2))
    assert "symmetries dim 3" in text and text.count("not classified: no bundle: ") == 1
    assert "locked inertia is singular" in text



@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_full_disk_names_the_file(capsys, monkeypatch, tmp_path):
    """write() on a full disk raises ENOSPC without a file name: the CLI names the file it was writing."""
    import os

    from bundleimpact import _cli_run as cli_run
    from bundleimpact import cli

    target = tmp_path / "result.npz"

    def fill_the_disk(args):
        with cli_run.writing(target), open("/dev/full", "wb", buffering=0) as full:
            full.write(b"x")  # a real ENOSPC from the kernel
        return 0

    monkeypatch.setattr(cli, "_robots", fill_the_disk)
    assert main(["robots"]) == 1
    assert capsys.readouterr().err == f"bundleimpact: error: no space left on device: {target}\n"
    assert not os.path.exists(target)


def test_analyse_a_one_dof_robot(capsys):
    """pinocchio returns a 1-DoF robot's 6 x 1 frame Jacobian as a (6,) array: the guards are still found."""
    assert main(["analyse", "bouncing_ball", "--zero-gravity", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["symmetry_algebra"]["names"] == ["z"]
    stops = {g["guard"]: g for g in data["guards"]}
    assert set(stops) == {"z >= -1000", "ball_bottom.z >= -0.05"}
    for guard in stops.values():  # h = z - c on the rail: horizontal and exterior, the connection reversed
        assert guard["horizontal"] and guard["exterior"] and guard["connection"] == "reversed"
    assert main(["analyse", "bouncing_ball"]) == 0
    assert "no symmetry: nothing to classify" in capsys.readouterr().out


def test_a_small_locked_inertia_is_printed_as_its_value(capsys, tmp_path):
    """A 2e-6 kg m^2 rotor is not rounded to 0 in the table (numpy's fixed-point printing would)."""
    rotor = ('<robot name="rotor"><link name="base"/><link name="disc"><inertial><mass value="0.01"/><inertia '
             'ixx="1e-6" iyy="1e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="spin" '
             'type="continuous"><parent link="base"/><child link="disc"/><axis xyz="0 0 1"/></joint></robot>')
    path = tmp_path / "rotor.urdf"
    path.write_text(rotor)
    assert main(["analyse", str(path)]) == 0
    out = capsys.readouterr().out
    robot = bi.load(path)
    izz = pin.crba(robot.model, robot.model.createData(), robot.q0)[0, 0]  # the disc about its axis
    assert "locked inertia" in out and f"[{izz:.6g}]" in out and izz == pytest.approx(2e-6)


def test_a_catalog_robot_fixed_on_purpose_is_not_told_about_urdf_paths(capsys):
    """--root fixed on a legged robot of the catalog was asked for: the note says so, not 'the default for paths'."""
    assert main(["analyse", "anymal", "--root", "fixed", "--joints", "0", "--frames", "0", "--json"]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    assert len(notes) == 1 and "fixed as asked" in notes[0] and "catalog root is free-flyer" in notes[0]
    assert "URDF paths" not in notes[0]


def _strict_json(text: str):  # noqa: ANN202
    """JSON as RFC 8259 has it (no NaN, no Infinity), as jq and JavaScript read it."""
    def refuse(token: str) -> None:
        raise AssertionError(f"not JSON: {token}")

    return json.loads(text, parse_constant=refuse)


def test_json_output_is_standard_json(capsys, tmp_path):
    """A connection factor that is not defined (the connection changed) is null, not the NaN strict parsers refuse."""
    assert main(["analyse", "ur5", "--json", "--frames", "0", "--samples", "2"]) == 0
    guards = _strict_json(capsys.readouterr().out)["guards"]
    changed = [g for g in guards if g["connection"] == "changed"]
    assert changed and all(g["connection_factor"] is None for g in changed)
    assert main(["simulate", "pendulum_cart", "--t-final", "0.05", "--json", "-o", str(tmp_path / "r.npz")]) == 0
    assert _strict_json(capsys.readouterr().out)["zeno_time"] is None


def test_the_default_result_path_stays_in_out_whatever_the_urdfs_name(capsys, tmp_path, monkeypatch):
    """A robot named '../../escape' by its URDF writes out/escape.npz, not two folders up."""
    path = tmp_path / "cart.urdf"
    path.write_text(CART_POLE.replace('<robot name="cart_pole">', '<robot name="../../escape me">'))
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    assert main(["simulate", str(path), "--t-final", "0.01", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["output"] == str(Path("out") / "escape_me.npz")
    assert (work / "out" / "escape_me.npz").is_file() and not list(tmp_path.glob("*.npz"))


def test_a_long_event_name_is_cut_with_an_ellipsis(capsys, tmp_path):
    """anymal's four feet strike together: the table cuts the event's name visibly, not mid-'+'."""
    feet = [a for f in ("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT") for a in ("--guard", f"{f}.z>=0")]
    assert main(["simulate", "anymal", *feet, "--strike", "point", "--drop", "0.02", "--t-final", "0.08",
                 "--group", "none", "-o", str(tmp_path / "a.npz")]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if " impact " in line]
    assert rows and all("..." in row and not row.split("...")[0].rstrip().endswith("+") for row in rows), rows


def test_missing_meshes_are_refused_before_the_run(capsys, tmp_path):
    """--html with a mesh that cannot be found: refused at once, and no result file left behind as if it worked."""
    path = tmp_path / "meshless.urdf"
    visual = '<visual><geometry><mesh filename="package://nopkg/meshes/x.stl"/></geometry></visual>'
    path.write_text(CART_POLE.replace('<link name="cart">', f'<link name="cart">{visual}', 1))
    out = tmp_path / "r.npz"
    assert main(["simulate", str(path), "--t-final", "0.05", "-o", str(out), "--html", str(tmp_path / "r.html")]) == 1
    err = capsys.readouterr().err
    assert "mesh 'package://nopkg/meshes/x.stl' not found" in err and err.count("\n") == 1
    assert not out.exists() and not (tmp_path / "r.html").exists()


def test_a_floating_joint_inside_the_tree_is_said_to_be_outside_the_search(capsys, tmp_path):
    """find_symmetries searches root twists and 1-DoF shifts: a free body below the root is named, not ignored."""
    body = ('<link name="ball"><inertial><mass value="0.3"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" '
            'ixz="0" iyz="0"/></inertial></link><joint name="loose" type="floating"><parent link="pole"/>'
            '<child link="ball"/><origin xyz="0 0 1"/></joint></robot>')
    path = tmp_path / "loose.urdf"
    path.write_text(CART_POLE.replace("</robot>", body))
    assert main(["analyse", str(path), "--joints", "0", "--frames", "0", "--json"]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    assert any("joint(s) loose move several DoFs inside the tree" in n for n in notes), notes


def test_the_readme_passive_anymal_collapses_sliding_and_its_hind_feet_stick_again(tmp_path, capsys):
    """The README's anymal drop without --hold, to 0.55 s: LH slips at 0.207 s, RH after it, the front feet slip
    and lift off near 0.40 s while the unguarded body pitches forward through the ground, and the hind feet stick
    again near 0.51 s; the run finishes."""
    feet = [a for f in ("LF", "RF", "LH", "RH") for a in ("--guard", f"{f}_FOOT.z>=0")]
    out = tmp_path / "passive.npz"
    assert main(["simulate", "anymal", *feet, "--strike", "point", "--drop", "0.05", "--vel", "vx=0.4", "--group",
                 "se2", "--t-final", "0.55", "-o", str(out)]) == 0
    assert "finished" in capsys.readouterr().out.splitlines()[0]
    run = bi.io.load_result(out)
    slips = [e for e in run.events if e.kind == bi.EventKind.SLIP]
    assert slips[0].name == "LH_FOOT" and abs(slips[0].time - 0.207) < 1e-3 and slips[1].name == "RH_FOOT"
    lifts = {e.name: e.time for e in run.events if e.kind == bi.EventKind.LIFT_OFF}
    assert set(lifts) == {"LF_FOOT", "RF_FOOT"} and all(abs(t - 0.40) < 0.02 for t in lifts.values())
    sticks = {e.name: e.time for e in run.events if e.kind == bi.EventKind.STICK}
    assert {"LH_FOOT", "RH_FOOT"} <= set(sticks) and all(abs(t - 0.51) < 0.01 for t in sticks.values())
    assert run.q[np.searchsorted(run.t, 0.4), 2] < 0.0 < run.q[0, 2]  # the body, unguarded, below the ground at 0.4 s


def test_a_refused_urdf_names_no_option_the_command_line_lacks(tmp_path, capsys):
    """A URDF the validation refuses (a joint's limits with lower > upper): the library's message names
    load(..., validate=False); the command line, which has no such option, says it always checks and where the
    Python API skips it."""
    bad = tmp_path / "bad_limits.urdf"
    bad.write_text(CART_POLE.replace('lower="-10" upper="10"', 'lower="1" upper="-1"'))
    with pytest.raises(bi.errors.InvalidInputError, match=r"load\(\.\.\., validate=False\) skips this check"):
        bi.load(str(bad))
    assert main(["analyse", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "lower <= upper" in err
    assert "load(..., validate=False)" not in err and "the command line always checks" in err


UNLIMITED_WHEEL = """<robot name="unlimited_wheel">
  <link name="world"/>
  <link name="wheel"><inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="spin" type="revolute"><parent link="world"/><child link="wheel"/><axis xyz="0 0 1"/>
    <limit effort="1" velocity="1"/></joint>
  <joint name="lift" type="revolute"><parent link="wheel"/><child link="arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/></joint>
</robot>"""


def test_a_joint_without_limits_gets_no_joint_limit_guard(tmp_path):
    """A revolute joint whose URDF gives no lower and upper (centauro's wheels) has the empty range [0, 0], which
    means unlimited: it has no stop, so analyse classifies no 'spin >= 0' as if it were a joint limit."""
    path = tmp_path / "unlimited_wheel.urdf"
    path.write_text(UNLIMITED_WHEEL)
    robot = bi.load(path)
    joint = robot.model.joints[robot.joint_id("spin")]
    assert robot.model.lowerPositionLimit[joint.idx_q] == robot.model.upperPositionLimit[joint.idx_q]
    algebra = bi.find_symmetries(robot)
    assert "spin" in algebra.names  # the cyclic joint comes first in the order of joint guards
    names = [g.name for g in natural_guards(robot, algebra, max_joints=2, max_frames=0)]
    lift = robot.model.lowerPositionLimit[robot.model.joints[robot.joint_id("lift")].idx_q]
    assert names == [bi.JointGuard(robot, "lift", float(lift)).name]
