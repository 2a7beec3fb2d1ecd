"""``bundleimpact analyse --joints 0 --frames 0``: the reason for "guards: none" is the request, not the robot.

ur5 has joint limits and end frames that move, so "no joint limits and no end frame that moves" would be
false there; a robot with neither (hector, a free body) still gets that reason.
"""

from __future__ import annotations

import pytest

from bundleimpact.cli import main


@pytest.mark.parametrize(("argv", "line"), [
    (["analyse", "ur5", "--joints", "0", "--frames", "0", "--samples", "1"],
     "guards: none (--joints 0 and --frames 0)"),
    (["analyse", "hector", "--samples", "1"], "guards: none (no joint limits and no end frame that moves)"),
    (["analyse", "hector", "--joints", "0", "--samples", "1"], "guards: none (--joints 0 and no end frame that moves)"),
])
def test_the_reason_for_no_guards(capsys, argv, line):
    assert main(argv) == 0
    assert capsys.readouterr().out.rstrip().splitlines()[-1] == line


def test_ur5_with_guards_asked_has_a_table(capsys):
    assert main(["analyse", "ur5", "--joints", "1", "--frames", "0", "--samples", "1"]) == 0
    out = capsys.readouterr().out
    assert "guards: none" not in out and "guards (elastic impacts" in out
