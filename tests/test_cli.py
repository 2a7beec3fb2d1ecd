"""The command line, run in-process through its main() and once as the installed console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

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


def test_simulate_cart_between_stops(capsys, tmp_path):
    out = tmp_path / "cart.npz"
    code = main(["simulate", "pendulum_cart", "--guard", "theta>=-0.5", "--guard", "theta<=0.5", "--vel", "theta=3",
                 "--t-final", "2", "-o", str(out), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "finished" and data["impacts"] == 5 and data["output"] == str(out)
    assert all(abs(e["momentum_jump"][0]) < 1e-12 for e in data["events"])  # the rail momentum is kept
    from bundleimpact.io import load_result

    assert len(load_result(out).impacts) == 5


def test_simulate_drop_with_strikes(capsys, tmp_path):
    code = main(["simulate", "bolt", "--guard", "FL_FOOT.z>=0", "--guard", "FR_FOOT.z>=0", "--strike", "point",
                 "--drop", "0.05", "--group", "translations", "--t-final", "0.15", "-o", str(tmp_path / "b.npz")])
    assert code == 0
    out = capsys.readouterr().out
    assert "FL_FOOT.z >= 0" in out and "FR_FOOT.z >= 0" in out and "2 impacts" in out


def test_simulate_bad_guard_is_one_line(capsys):
    assert main(["simulate", "pendulum_cart", "--guard", "theta=>1"]) == 1
    err = capsys.readouterr().err
    assert "cannot read guard 'theta=>1'" in err and err.count("\n") == 1
    assert main(["simulate", "pendulum_cart", "--guard", "thta>=0"]) == 1
    assert "valid 1-DoF joint names: x, theta" in capsys.readouterr().err


def test_walk_compass_gait(capsys):
    assert main(["walk", "compass_gait", "--slope", "3deg", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["stable"] and abs(data["period"] - 0.7343) < 1e-3 and data["residual"] < 1e-10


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
    """romeo's massless finger joints made M singular; load now locks them (bundleimpact.validation)."""
    assert main(["analyse", "romeo", "--joints", "1", "--frames", "1", "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "symmetries dim 3: x, y, yaw" in out and "not classified" not in out
