"""The library's stops and refusals, printed by the CLI, name the command line's options (`cli_words`)."""

from __future__ import annotations

from bundleimpact.cli import main

FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]


def test_four_flat_point_feet_are_told_to_strike_as_points(capsys, tmp_path):
    """solo12's four point feet struck as flat contacts at once: over-constrained, and the CLI's fix is
    --strike point (the library says kind='point')."""
    guards = [x for f in FEET for x in ("--guard", f"{f}.z>=0")]
    assert main(["simulate", "solo12", *guards, "--strike", "flat", "--drop", "0.05", "--t-final", "0.15",
                 "-o", str(tmp_path / "a.npz")]) == 0
    out = capsys.readouterr().out
    assert "over-constrained" in out and "a point foot takes --strike point" in out, out
    assert "kind=" not in out and "friction=None" not in out, out


def test_a_point_strike_on_a_planar_robot_is_told_to_strike_planar(capsys, tmp_path):
    """The compass gait moves in the x-z plane: a 'point' strike of its foot is redundant, and the CLI says
    --strike planar."""
    assert main(["simulate", "compass_gait", "--guard", "left_foot.z>=-0.01", "--strike", "point",
                 "--t-final", "0.5", "-o", str(tmp_path / "b.npz")]) == 1
    err = capsys.readouterr().err
    assert "needs --strike planar" in err and "kind=" not in err, err


def test_a_named_group_that_is_no_symmetry_is_refused_in_the_command_lines_words(capsys, tmp_path):
    """--group joints:theta on the pendulum cart (theta's shift changes the kinetic energy): the library's refusal
    names the group by its repr and bundleimpact.find_symmetries; the CLI names --group and its analyse command."""
    assert main(["simulate", "pendulum_cart", "--group", "joints:theta", "--t-final", "0.1",
                 "-o", str(tmp_path / "c.npz")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: --group joints:theta is not a symmetry") and err.count("\n") == 1, err
    assert "bundleimpact analyse" in err, err
    assert "JointGroup(" not in err and "find_symmetries" not in err, err
