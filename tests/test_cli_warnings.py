"""The CLI shows what the library warns about a group the user names: its momentum map's drift under the flow."""

from __future__ import annotations

from bundleimpact.cli import main


def test_a_named_group_broken_by_gravity_warns_in_one_line(capsys, tmp_path):
    """solo12 with gravity: SE(3)'s z and tilts are broken, so J drifts between impacts and its jumps |dJ| are not
    a conserved quantity's: the CLI says so on stderr (one line), as `bi.Bundle` warns in Python."""
    assert main(["simulate", "solo12", "--guard", "FL_FOOT.z>=0", "--drop", "0.05", "--group", "se3",
                 "--t-final", "0.15", "-o", str(tmp_path / "a.npz")]) == 0
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if "warning" in x]
    assert len(lines) == 1 and "J is not conserved by the flow" in lines[0], err
    assert "Group(" not in lines[0] and "the group of x, y, z, roll, pitch, yaw" in lines[0], err  # not its repr


def test_the_words_of_the_command_line_replace_a_groups_python_repr():
    """`cli_words` says a group's repr (`SymmetryGroup.__repr__`) as the group of its directions, for any group."""
    import bundleimpact as bi
    from bundleimpact._cli_run import cli_words

    robot = bi.load("pendulum_cart")
    for group, names in ((bi.JointGroup(robot, ["x"]), "x"), (bi.JointGroup(robot, ["x", "theta"]), "x, theta")):
        said = cli_words(f"{group!r} is no symmetry")
        assert said == f"the group of {names} is no symmetry", said


def test_the_symmetry_algebras_own_group_does_not_warn(capsys, tmp_path):
    """--group auto is the symmetry algebra's group (x, y, yaw for a free-flyer under gravity): no warning."""
    assert main(["simulate", "solo12", "--guard", "FL_FOOT.z>=0", "--drop", "0.05", "--group", "auto",
                 "--t-final", "0.15", "-o", str(tmp_path / "a.npz")]) == 0
    assert "not conserved" not in capsys.readouterr().err
