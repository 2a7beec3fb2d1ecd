"""Every example runs as a newcomer would run it, with its output path as an argument."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(name: str, *args: str) -> str:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


_EACH = """
import json, runpy, sys
path = sys.argv[1]
sys.path[0] = str(__import__("pathlib").Path(path).parent)  # as 'python examples/NAME.py' sets it
for args in json.loads(sys.argv[2]):
    sys.argv = [path, *args]
    runpy.run_path(path, run_name="__main__")
"""


def run_each(name: str, arglists: list[list[str]]) -> str:
    """Run example ``name`` once per argument list, one after the other in one fresh interpreter, each run as
    ``python examples/NAME ARGS`` runs it (the script as ``__main__``, its own ``sys.argv``): the interpreter's start
    and imports are paid once."""
    proc = subprocess.run([sys.executable, "-c", _EACH, str(EXAMPLES / name), json.dumps(arglists)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_pendulum_cart(tmp_path):
    out = tmp_path / "cart.json"
    stdout = run("pendulum_cart.py", str(out), "--M", "2.0", "--m", "0.3", "--l", "0.9")
    reports = json.loads(out.read_text())
    assert reports["interior: theta = 0.6"]["connection"] == "preserved"
    assert reports["exterior: wall x = 0.2"]["connection"] == "changed"
    assert reports["horizontal: f = 0.2"]["connection"] == "reversed"
    assert "paper: M + m = 2.300000000000" in stdout


def test_talos_symmetries(tmp_path):
    out = tmp_path / "talos.json"
    run("talos_symmetries.py", str(out), "--samples", "3")
    data = json.loads(out.read_text())
    assert data["gravity"]["algebra"] == ["x", "y", "yaw"]
    assert data["zero gravity"]["algebra"] == ["x", "y", "z", "roll", "pitch", "yaw"]
    assert data["gravity"]["foot"]["connection"] == "preserved"
    assert data["zero gravity"]["foot"]["connection"] == "changed"


def test_examples_are_short_scripts_with_a_main_guard():
    for path in EXAMPLES.glob("*.py"):
        text = path.read_text()
        assert text.startswith('"""'), path
        assert 'if __name__ == "__main__":' in text, path
        assert 30 <= len(text.splitlines()) <= 120, (path, len(text.splitlines()))


def test_rimless_wheel(tmp_path):
    out = tmp_path / "wheel.json"
    run("rimless_wheel.py", str(out), "--slope", "5")
    data = json.loads(out.read_text())
    for row in data.values():
        assert abs(row["simulated"] - row["closed_form"]) < 1e-6


def test_compass_gait_bifurcation(tmp_path):
    out = tmp_path / "bif.png"
    stdout = run("compass_gait_bifurcation.py", str(out), "--from", "4.0", "--to", "4.8", "--step", "0.8",
                 "--transient", "30", "--steps", "4")
    assert out.stat().st_size > 10_000
    assert " 4.00 deg:  1 distinct" in stdout and " 4.80 deg:  2 distinct" in stdout


def test_compass_gait_walk(tmp_path):
    out = tmp_path / "walk.html"
    stdout = run("compass_gait_walk.py", str(out), "--steps", "2", "--fps", "10")
    assert out.stat().st_size > 100_000 and "stable period-one gait" in stdout and "walked 2 steps" in stdout


def test_robot_drop(tmp_path):
    out = tmp_path / "drop.html"
    stdout = run("robot_drop.py", str(out), "--robot", "bolt", "--t-final", "0.15", "--fps", "10")
    assert out.stat().st_size > 100_000
    assert stdout.count("frictionless: preserved, sticking: changed") == 2  # two feet, each a strike


def test_compass_gait_basin(tmp_path):
    out = tmp_path / "basin.png"
    stdout = run("compass_gait_basin.py", str(out))
    assert out.stat().st_size > 10_000 and "4 chunks computed, 0 already" in stdout


def test_talos_arm_loops(tmp_path):
    """The geometric phase of zero-gravity arm loops: speed-free, the same by reconstruction and Newton-Euler."""
    out = tmp_path / "talos_loops.json"
    run("talos_arm_loops.py", str(out), "--loops", "2")
    data = json.loads(out.read_text())
    assert abs(data["per_loop_deg"][2]) > 10.0  # turns about its vertical axis
    assert abs(data["per_loop_deg"][2] - data["slower_yaw_deg"]) < 1e-9
    assert abs(data["torque_ratio_3x_slower"] - 1 / 9) < 1e-6  # zero gravity: every torque scales as speed^2
    assert data["agreement"] < 1e-9
    assert data["landing"]["exterior"] and data["landing"]["connection"] == "changed"


def test_solo12_righting(tmp_path):
    """Four leg loops turn the tossed robot upright in the air (gravity on); it lands on its four feet."""
    out = tmp_path / "solo12.json"
    run("solo12_righting.py", str(out))
    data = json.loads(out.read_text())
    assert data["up_axis"][2] > 0.999 and data["feet_above_floor"]
    assert data["landing"] == "finished"
    assert {s["foot"] for s in data["strikes"]} == {"FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"}  # some strike again
    assert all(s["vertical"] for s in data["strikes"])


def test_connection_pictures(tmp_path):
    """The two pictures are drawn; a small circle's yaw is -area x curvature to within the curvature's variation."""
    field, loops = tmp_path / "field.png", tmp_path / "loops.png"
    stdout = run("connection_pictures.py", str(field), str(loops), "--grid", "5", "--radius", "0.05")
    assert field.stat().st_size > 10_000 and loops.stat().st_size > 10_000
    import re

    found = re.search(r"turns talos by (-?[0-9.]+) deg of yaw \(-area F_12 at the pose: (-?[0-9.]+) deg\)", stdout)
    yaw, small = float(found.group(1)), float(found.group(2))
    assert abs(small) > 0.01 and abs(yaw - small) < 0.05 * abs(small)


def test_legged_scenarios_stand_and_trot(tmp_path):
    """Each scenario of bi.legged, shortened (the full runs: the example's default durations)."""
    runs = (("anymal_stand", "0.5"), ("go2_stand", "0.4"), ("solo12_stand", "0.4"), ("talos_stand", "0.3"),
            ("bolt_stand", "0.5"), ("solo12_trot", "0.65"))
    stdout = run_each("legged_scenarios.py", [[str(tmp_path / f"{name}.json"), "--scenario", name, "--t-final", t]
                                              for name, t in runs])
    for name, _ in runs:
        data = json.loads((tmp_path / f"{name}.json").read_text())
        assert data["status"] == "finished" and f"{name}: finished" in stdout
        assert min(data["touchdowns"].values()) >= 1 and data["deepest_foot"] > -1e-9
        assert data["worst_momentum_residual"] < 1e-12
def test_compass_gait_continuation(tmp_path):
    """Through the first period doubling: located by the continuation, and within 1e-6 rad of an independent
    bisection of the central-difference multipliers; the period-2 family follows; every gait balances its energy."""
    stdout = run("compass_gait_continuation.py", str(tmp_path), "--from", "4.3", "--to", "4.45", "--bisect-tol", "1e-7")
    report = json.loads((tmp_path / "report.json").read_text())
    assert abs(report["period_doubling_rad"] - report["bisection_rad"]) < 1e-6
    assert report["period_2_points"] >= 1 and report["cot_minus_sin_slope"] < 1e-9
    assert (tmp_path / "compass_gait_family.png").stat().st_size > 10_000
    assert "period-doubling" in stdout and (tmp_path / "compass_gait_gaits.csv").read_text().startswith("parameter,")


def test_simplest_walker(tmp_path):
    out = tmp_path / "simplest.json"
    run("simplest_walker.py", str(out))
    data = json.loads(out.read_text())
    for key in ("theta", "theta_dot"):
        assert abs(data[key]["computed"] - data[key]["published"]) < 1e-8


def test_your_walker(tmp_path):
    import math

    import bundleimpact as bi

    out = tmp_path / "yours.json"
    stdout = run("your_walker.py", str(out), "--slope", "3")
    assert "do not mirror each other" in stdout
    reference = bi.gait.find_limit_cycle(bi.load("compass_gait"), slope=math.radians(3.0))
    data = json.loads(out.read_text())
    assert abs(data["period"] - reference.period) < 1e-9  # the same walker under other names
def test_vibrating_table(tmp_path):
    out = tmp_path / "table.json"
    run("vibrating_table.py", str(out))
    data = json.loads(out.read_text())
    assert abs(data["doubling_found"] - data["doubling_closed_form"]) < 1e-6
    for row in data["orbits"].values():
        assert abs(row["threshold_from_orbit"] - data["threshold"]) < 1e-8
        assert abs(row["phase"] - row["phase_closed_form"]) < 1e-9 and row["multiplier_error"] < 1e-9


def test_treadmill_walker(tmp_path):
    out, page = tmp_path / "treadmill.json", tmp_path / "treadmill.html"
    run("treadmill_walker.py", str(out), "--slope", "3", "--belt", "0.4", "--html", str(page))
    data = json.loads(out.read_text())
    assert abs(data["period"] - data["period_find_limit_cycle"]) < 1e-9
    assert abs(data["drift_per_step"] - (data["step_length"] - 0.4 * data["period"])) < 1e-12
    assert data["holding_speed"] > 0.4 and page.stat().st_size > 100_000
    assert data["lab_vs_boost"] < 1e-9  # the lab-frame walk on the moving belt is the boosted belt-frame walk


def test_sliding_block(tmp_path):
    """The tossed block's strike, slip and stick times and its stopping point equal their closed forms."""
    import re

    stdout = run("sliding_block.py", str(tmp_path), "--mu", "0.3", "--speed", "1.5")
    pairs = re.findall(r"t = ([0-9.]+) s \(closed form ([0-9.]+) s\)", stdout)
    assert [k for k in re.findall(r"^\s*(\w+) at t", stdout, re.M)] == ["impact", "slip", "stick"]
    assert len(pairs) == 3 and all(a == b for a, b in pairs), stdout
    x = re.search(r"stopped at x = ([0-9.]+) m \(closed form ([0-9.]+) m\)", stdout)
    assert x and x[1] == x[2], stdout


def test_rocking_platform(tmp_path):
    """The ball on the rocking deck: restitution on the velocity relative to the deck's material point, and the
    energy change of the run equal to the sum of the deck's works (flight conserves energy)."""
    out, picture, page = tmp_path / "rocking.json", tmp_path / "rocking.png", tmp_path / "rocking.html"
    run("rocking_platform.py", str(out), "--t-final", "2.0", "--plot", str(picture), "--html", str(page))
    data = json.loads(out.read_text())
    assert data["status"] == "finished" and len(data["impacts"]) >= 4
    assert data["restitution_error"] < 1e-12 and all(r["u_minus"] < 0.0 for r in data["impacts"])
    assert abs(data["energy_change"] - data["work_sum"]) < 1e-8 and max(map(abs, data["work"])) > 0.1
    assert picture.stat().st_size > 10_000 and page.stat().st_size > 100_000


def test_deck_lift_off(tmp_path):
    """The block on the deck rocking ever harder lifts off at the closed-form root of m (a_s - g) . n(t) (to 1e-8 s)
    and lands back on the deck (an impact after the lift-off)."""
    out = tmp_path / "lift.json"
    run("deck_lift_off.py", str(out))
    data = json.loads(out.read_text())
    assert data["status"] == "finished" and [e["kind"] for e in data["events"]][:2] == ["lift-off", "impact"]
    assert data["lift_off_error"] < 1e-8 and 1.6 < data["closed_form_lift_off"] < 1.8
