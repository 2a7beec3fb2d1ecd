"""Continuation of gait families: the compass gait's period doubling, its period-2 branch, tables, the CLI."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.cli import main
from bundleimpact.gait.walker import Walker


@pytest.fixture(scope="module")
def compass():
    return bi.load("compass_gait")


@pytest.fixture(scope="module")
def family(compass):
    """4.2 -> 4.6 deg: through the first period doubling and onto the period-2 family."""
    return bi.gait.continue_gait(compass, start=math.radians(4.2), stop=math.radians(4.6))


def test_period_doubling_is_located_and_bracketed_by_central_differences(compass, family):
    """At the located slope a multiplier is -1 (exact DP, Brent to 1e-10 rad); 1e-6 rad either side, the
    central-difference multipliers (an independent Jacobian, accurate to ~1e-6) lie on either side of -1."""
    pd = family.first("period-doubling")
    assert pd.branch == 1
    assert np.min(np.abs(pd.multipliers + 1.0)) < 1e-8
    below = bi.gait.find_limit_cycle(compass, slope=pd.parameter - 1e-6, guess=pd.fixed_point, jacobian="central")
    above = bi.gait.find_limit_cycle(compass, slope=pd.parameter + 1e-6, guess=pd.fixed_point, jacobian="central")
    assert below.multipliers[0].real > -1.0 > above.multipliers[0].real
    assert below.stable and not above.stable


def test_period_two_branch_is_a_true_two_step_cycle(compass, family):
    """Past the doubling the family switches to fixed points of P^2 that the hybrid simulator confirms:
    P(P(x)) = x with P(x) != x, two different step durations, and the period-2 gait is stable (supercritical)."""
    two = np.flatnonzero(family.branch == 2)
    assert len(two) >= 2
    pd = family.first("period-doubling").parameter
    assert (family.values[two] > pd).all()
    i = two[-1]
    walker = Walker(compass, float(family.values[i]))
    x1, run1 = walker.return_map(family.points[i])
    x2, run2 = walker.return_map(x1)
    assert np.abs(x2 - family.points[i]).max() < 1e-9
    assert np.abs(x1 - family.points[i]).max() > 1e-3
    assert abs(run1.t_final - run2.t_final) > 0.01
    assert family.step_periods[i] == pytest.approx([run1.t_final, run2.t_final], abs=1e-9)
    assert family.stable[i]
    assert not family.stable[np.flatnonzero((family.branch == 1) & (family.values > pd))].any()


def test_every_point_balances_its_energy(family):
    """Passive gaits: energy lost in the strikes = potential energy released, so CoT = sin(slope)."""
    table = bi.gait.gait_table(family)
    assert np.abs(table.columns["cost_of_transport"] - np.sin(family.slope)).max() < 1e-9
    assert np.allclose(table.columns["speed"] * table.columns["period"], table.columns["step_length"], rtol=1e-14)


def test_model_parameter_continuation_matches_rebuilt_models():
    """Continuing the hip mass through the model template: each point is the gait of the model built there."""
    slope = math.radians(3.0)
    fam = bi.gait.continue_gait("compass_gait", parameter="m_hip", start=10.0, stop=10.6, slope=slope, step=0.2,
                                max_step=0.3, max_points=6)
    assert (fam.values[-1] == 10.6 and fam.message.startswith("reached m_hip = 10.6")) or len(fam.values) == 6
    i = len(fam.values) - 1
    robot = bi.load("compass_gait", m_hip=float(fam.values[i]))
    cycle = bi.gait.find_limit_cycle(robot, slope=slope, guess=fam.points[i])
    assert np.abs(cycle.fixed_point - fam.points[i]).max() < 1e-9
    assert fam.mass[i] == pytest.approx(float(fam.values[i]) + 10.0, abs=1e-9)


def test_gait_table_files_round_trip(family, tmp_path):
    table = bi.gait.gait_table(family)
    rows = list(csv.DictReader(table.to_csv(tmp_path / "t.csv").open()))
    assert len(rows) == len(table) == len(family.values)
    assert [float(r["period"]) for r in rows] == list(table.columns["period"])  # full precision (repr)
    assert [int(r["steps"]) for r in rows] == list(family.branch)
    doc = json.loads(table.to_json(tmp_path / "t.json").read_text())
    assert doc["robot"] == "compass_gait" and doc["bifurcations"][0]["kind"] == "period-doubling"
    assert [r["stable"] for r in doc["rows"]] == list(family.stable)
    cycles = [bi.gait.find_limit_cycle(bi.load("compass_gait"), slope=math.radians(d)) for d in (2.0, 3.0)]
    t2 = bi.gait.gait_table(cycles)
    assert t2.columns["period"] == pytest.approx([c.period for c in cycles], abs=0)


def test_plots_of_a_family_and_a_table(family, tmp_path):
    a = bi.view.plot_gait_family(family, tmp_path / "f.png")
    b = bi.view.plot_gait_table(bi.gait.gait_table(family), tmp_path / "t.png")
    assert a.stat().st_size > 10_000 and b.stat().st_size > 10_000


def test_cli_walk_continue(tmp_path, capsys):
    table = tmp_path / "gaits.json"
    assert main(["walk", "compass_gait", "--continue", "slope=4.3:4.45deg", "--table", str(table), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    kinds = [b["kind"] for b in out["bifurcations"]]
    assert kinds[0] == "period-doubling" and 4.3 < math.degrees(out["bifurcations"][0]["parameter"]) < 4.45
    assert json.loads(table.read_text())["rows"] == out["rows"]


def test_cli_walk_continue_speaks_degrees_where_it_was_given_degrees(capsys):
    assert main(["walk", "compass_gait", "--continue", "slope=2:2.2deg"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    stop = re.search(r"reached slope = ([0-9.]+) deg", first)
    assert stop and float(stop[1]) == pytest.approx(2.2, abs=1e-7), first  # the end in degrees, not 0.038 (radians)


@pytest.mark.parametrize(("argv", "message"), [
    (["--continue", "slope=0:5.5deg"], "a passive gait needs a downhill slope"),
    (["--continue", "slope=1:1deg"], "FROM and TO must differ"),
    (["--continue", "slope"], "cannot read --continue"),
    (["--continue", "m_hipp=1:2"], "m_hip"),
    (["--table", "x.csv"], "need --continue"),
])
def test_cli_walk_continue_refuses_bad_input_in_one_line(argv, message, capsys):
    assert main(["walk", "compass_gait", *argv]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_continue_gait_refuses_bad_input(compass):
    with pytest.raises(bi.InvalidInputError, match="start and stop must differ"):
        bi.gait.continue_gait(compass, start=0.05, stop=0.05)
    with pytest.raises(bi.InvalidInputError, match="robot must be a Robot"):
        bi.gait.continue_gait("compass_gait", start=0.05, stop=0.06)
    with pytest.raises(bi.UnknownNameError, match="m_hip"):
        bi.gait.continue_gait("compass_gait", parameter="hip_mass", start=1.0, stop=2.0, slope=0.05)
    with pytest.raises(bi.InvalidInputError, match="robot must be a Robot or a shipped model's name"):
        bi.gait.continue_gait(compass.model, parameter="m_hip", start=1.0, stop=2.0, slope=0.05)
    with pytest.raises(bi.InvalidInputError, match="shipped model"):
        bi.gait.continue_gait("pendulum", parameter="m_hip", start=1.0, stop=2.0, slope=0.05)
    with pytest.raises(bi.InvalidInputError, match="min_step <= step <= max_step"):
        bi.gait.continue_gait(compass, start=0.05, stop=0.06, step=1.0)
    with pytest.raises(bi.UnknownNameError, match="period-doubling"):
        bi.gait.GaitFamily.first(bi.gait.continue_gait(compass, start=0.05, stop=0.052, max_points=2), "hopf")


class _FoldMap:
    """P(x; p) = (x0 + x0^2 + p, x1 / 2): the fixed points x0 = -+sqrt(-p) meet in a fold at p = 0 (the
    multiplier 1 + 2 x0 passes +1); the section is the x0 axis. A `_Family` stand-in: the gait's one
    continuation (`_branch`, on the package's `bundleimpact._fixed_point.continue_family`) runs on it."""

    parameter = "p"

    def evaluate(self, x, p, k):  # noqa: ANN001, ANN201
        from types import SimpleNamespace

        from bundleimpact.gait.continuation import _Point

        image = np.array([x[0] + x[0] ** 2 + p, 0.5 * x[1]])
        D = np.array([[1.0 + 2.0 * x[0], 0.0], [0.0, 0.5]])
        jac = SimpleNamespace(image=image, section_basis=np.array([[1.0], [0.0]]))
        return _Point(np.asarray(x, float), float(p), [jac], D, np.array([1.0, 0.0]))

    def multipliers(self, pt):  # noqa: ANN001, ANN201
        from bundleimpact.gait.continuation import _Family

        return _Family.multipliers(self, pt)

    def fixed(self, x, p, k, tol):  # noqa: ANN001, ANN201
        from bundleimpact.gait.continuation import _Family

        return _Family.fixed(self, x, p, k, tol)


def test_pseudo_arclength_turns_round_a_fold_and_reports_it():
    """Natural continuation in p stops at a fold; pseudo-arclength goes round it onto the other half of the
    family (x0 > 0, unstable) back to the window's start, and reports the fold where the tangent's p component
    changes sign (p = 0), located by Brent's method on the arclength (LOCATE_TOL in s: p = -x0^2 to its square)."""
    from bundleimpact.gait.continuation import _branch

    fam = _FoldMap()
    start = fam.evaluate(np.array([-0.5, 0.0]), -0.25, 1)
    got = _branch(fam, start, 1, -0.25, 1.0, 0.05, 1e-6, 0.1, 40, 1e-12, None, False)
    points, bifs, message = [p.data for p in got.points], got.bifurcations, got.message
    xs, ps = np.array([p.x[0] for p in points]), np.array([p.p for p in points])
    assert np.abs(xs + xs**2 + ps - xs).max() < 1e-12  # every point a fixed point
    assert xs.min() < -0.4 and xs.max() > 0.4  # both halves of the family
    folds = [b for b in bifs if b.kind == "fold"]
    assert len(folds) == 1 and abs(folds[0].parameter) < 1e-12
    assert abs(folds[0].multipliers[0] - 1.0) < 1e-9  # 1 + 2 x0, x0 located to LOCATE_TOL in the arclength
    assert [b.kind for b in bifs] == ["fold"] and message == "came back to p = -0.25 after a fold (branch 1)"
    assert ps[-1] == -0.25 and xs[-1] == pytest.approx(0.5, abs=1e-12)  # the window's bound, on the other half
    assert all(abs(p.mult[0]) < 1.0 for p in points if p.x[0] < -0.01)  # the x0 < 0 half is stable
    assert all(abs(p.mult[0]) > 1.0 for p in points if p.x[0] > 0.01)  # the x0 > 0 half is not


class _RotationMap(_FoldMap):
    """P(x; p) = ((1 + p) R(1 rad) (x0, x1), x2 / 2): the fixed point 0 has the multipliers (1 + p) e^{+-i},
    which leave the unit circle at p = 0 (a Neimark-Sacker point); the section is the (x0, x1) plane."""

    def evaluate(self, x, p, k):  # noqa: ANN001, ANN201
        from types import SimpleNamespace

        from bundleimpact.gait.continuation import _Point

        R = (1.0 + p) * np.array([[math.cos(1.0), -math.sin(1.0)], [math.sin(1.0), math.cos(1.0)]])
        D = np.zeros((3, 3))
        D[:2, :2], D[2, 2] = R, 0.5
        dp = np.r_[R @ x[:2] / (1.0 + p), 0.0]
        jac = SimpleNamespace(image=D @ x, section_basis=np.eye(3)[:, :2])
        return _Point(np.asarray(x, float), float(p), [jac], D, dp)


def test_neimark_sacker_point_is_detected_where_a_complex_pair_leaves_the_unit_circle():
    """Brent's method on |mu| - 1 = p of the complex pair, each trial a Newton solve at fixed p: the point to
    LOCATE_TOL, its multipliers the pair on the unit circle at angle +-1 rad."""
    from bundleimpact.gait.continuation import _branch

    fam = _RotationMap()
    got = _branch(fam, fam.evaluate(np.zeros(3), -0.2, 1), 1, -0.2, 0.2, 0.05, 1e-6, 0.1, 40, 1e-12, None, False)
    assert got.message == "reached p = 0.2 (branch 1)" and got.points[-1].p == 0.2
    assert [b.kind for b in got.bifurcations] == ["neimark-sacker"]
    ns = got.bifurcations[0]
    assert abs(ns.parameter) < 1e-10  # LOCATE_TOL
    assert np.allclose(np.abs(np.angle(ns.multipliers)), 1.0) and ns.multipliers[0] == pytest.approx(
        np.conj(ns.multipliers[1]))
    assert np.abs(np.abs(ns.multipliers) - 1.0).max() < 1e-10
