"""The command line, run in-process through its main() and once as the installed console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from bundleimpact import catalog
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
