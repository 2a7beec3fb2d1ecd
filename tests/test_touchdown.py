"""The touchdown report against closed forms: impulses' wrenches, plastic energy loss, the paper's verdicts."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pinocchio as pin
import pytest

import bundleimpact as bi
from bundleimpact import cli

FEET = ["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"]
pytestmark = pytest.mark.filterwarnings("ignore::bundleimpact.NotASymmetryWarning")  # gravity breaks z, roll, pitch


@pytest.fixture(scope="module")
def drop():
    """anymal dropped 3 cm with a forward and a yaw velocity: tangential impulses at the strike (four feet at once)."""
    robot = bi.load("anymal")
    guards = [bi.FrameGuard(robot, f, normal=[0, 0, 1], offset=0.0) for f in FEET]
    q = np.array(robot.q0)
    q[2] += 0.03 - min(g.value(q) for g in guards)
    v = np.zeros(18)
    v[0], v[5] = 0.1, 0.1
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame)]) for g in guards]
    pd = bi.JointPD(robot, robot.q0, 200.0, 5.0, gravity=True)
    run = bi.simulate(robot, q, v, t_final=0.15, guards=resets, control=pd, max_step=0.01,
                      bundle=bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2")))
    assert run.status == "finished" and sorted(k for e in run.impacts for k in e.guard_indices) == [0, 1, 2, 3]
    return robot, run, resets


def _foot(robot, q, frame):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.frame_id(frame)].translation


def test_se2_momentum_jumps_by_the_tangential_impulse_and_its_moment(drop):
    robot, run, resets = drop
    report = bi.touchdown_report(run, bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2")), resets)
    strikes = [r for r in report.rows if r.kind == "strike"]
    assert sorted(f for r in strikes for f in r.feet) == sorted(FEET)
    for row in strikes:
        total = sum(row.impulses.values())[:3]
        moment = sum(np.cross(_foot(robot, _q_at(run, row.time), f), lam[:3])[2]
                     for f, lam in row.impulses.items())
        expected = np.array([total[0], total[1], moment])  # x, y, yaw: closed form on flat ground
        np.testing.assert_allclose(row.momentum_jump, expected, rtol=1e-9, atol=1e-12)
        assert row.momentum_residual < 1e-12 * max(1.0, float(np.abs(row.momentum_jump).max()))
        assert abs(total[0]) > 1e-3  # the forward slide is stopped: a real tangential impulse
        assert all(row.impulses[f][2] > 0 for f in row.feet)  # the struck foot is pushed up


def test_no_strike_pulls_a_planted_foot(drop):
    """One impact problem with complementarity on every contact (branch contacts): no normal impulse < 0."""
    robot, run, resets = drop
    report = bi.touchdown_report(run, bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2")), resets)
    assert all(lam[2] >= 0 for row in report.rows for lam in row.impulses.values())


def _q_at(run, t):
    return next(e.q for e in run.impacts if e.time == t)


def test_translation_momentum_jumps_by_the_total_impulse_and_energy_is_lost_as_the_plastic_closed_form(drop):
    robot, run, resets = drop
    report = bi.touchdown_report(run, bi.Bundle(robot, bi.FreeFlyerGroup(robot, "translations")), resets)
    for row, event in zip([r for r in report.rows if r.kind == "strike"], run.impacts, strict=True):
        np.testing.assert_allclose(row.momentum_jump, sum(row.impulses.values())[:3], rtol=1e-9, atol=1e-12)
        dv = event.v_minus - event.v_plus
        M = robot.mass_matrix(event.q)
        assert row.energy_lost == pytest.approx(0.5 * dv @ M @ dv, rel=1e-9)  # plastic: T- - T+ = T(v- - v+)
        assert row.energy_lost > 0


def test_se3_report_matches_the_wrench_and_the_verdicts_are_the_papers(drop):
    robot, run, resets = drop
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2"))
    report = bi.touchdown_report(run, bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se3")), resets)
    for row in report.rows:
        np.testing.assert_allclose(row.momentum_jump, row.wrench, rtol=1e-9, atol=1e-12)
    se2 = bi.touchdown_report(run, bundle, resets)
    for row in se2.rows:
        for foot, verdict in row.verdicts.items():
            c = bi.classify(bundle, resets[FEET.index(foot)].guard,
                            impact=bi.ContactImpact(robot, [foot]), samples=3, orbit_samples=3)
            assert verdict["vertical"] is c.vertical is True  # a foot height is SE(2)-invariant
            assert verdict["connection"] == c.connection == "changed"  # the sticking strike stops the slide
        assert row.predicted == "changed" and 0 < row.prediction_residual <= 2


def test_preserved_verdict_predicts_no_connection_jump():
    """The paper's interior impact: the pendulum's stop on the cart keeps p_x, so the x-connection does not jump."""
    robot = bi.load("pendulum_cart")
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    stops = [bi.JointGuard(robot, "theta", -0.5), bi.JointGuard(robot, "theta", 0.5, limit="upper")]
    run = bi.simulate(robot, [0, 1, 0], [0.3, 3.0], t_final=2.0, guards=stops, bundle=bundle)
    report = bi.touchdown_report(run, bundle, stops)
    assert len(report.rows) == len(run.impacts) >= 2
    for row in report.rows:
        assert row.predicted == "preserved"
        assert row.prediction_residual < 1e-12 and abs(row.momentum_jump[0]) < 1e-12
        assert row.energy_lost == pytest.approx(0.0, abs=1e-10)  # elastic


def test_lift_offs_are_continuous_and_the_report_prints_and_serialises(trot_first_swing, tmp_path):
    run = trot_first_swing  # 0.65 s of the trot, its first lift-offs (tests/conftest.py)
    report = run.report()
    lifts = [r for r in report.rows if r.kind == "lift-off"]
    assert lifts and all(r.prediction_residual == 0 and not np.abs(r.connection_jump).any() for r in lifts)
    text = str(report)
    assert len(text.splitlines()) == len(report.rows) + 3 + 2 and "lift-off" in text and "strike" in text  # 2: legend
    assert json.loads(json.dumps(report.as_dict()))["rows"][0]["kind"] == "strike"
    png = bi.view.plot_touchdowns(report, tmp_path / "touchdowns.png")
    assert png.stat().st_size > 10_000
    page = bi.view.save_html(run.result, tmp_path / "trot.html", fps=20, guards=run.guards)
    import umsgpack

    blobs = json.loads(re.search(r"for \(const b64 of (\[.*?\])\)", page.read_text()).group(1))
    commands = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    marks = [np.array(c["matrix"][12:15]) for c in commands
             if c["type"] == "set_transform" and "/lift_offs/lift_off_" in c["path"]]
    released = [(e, f) for e in run.result.events if e.kind == "lift-off" for f in e.released]
    assert len(marks) == len(released) == 2  # FL and HR, blue, where each foot left the ground
    for point, (e, f) in zip(marks, released, strict=True):
        np.testing.assert_allclose(point, _foot(run.result.robot, e.q, f), atol=1e-9)


def test_guards_that_are_not_the_runs_are_refused(drop):
    robot, run, resets = drop
    bundle = bi.Bundle(robot, bi.FreeFlyerGroup(robot, "se2"))
    with pytest.raises(bi.InvalidInputError, match="not the run's"):
        bi.touchdown_report(run, bundle, resets[::-1])


def test_cli_touchdown_json_and_scenario(capsys):
    assert cli.main(["touchdown", "solo12_stand", "--t-final", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "finished" and out["touchdowns"] == {f: 1 for f in ["FL_FOOT", "FR_FOOT", "HL_FOOT",
                                                                                 "HR_FOOT"]}
    assert len(out["report"]["rows"]) >= 1 and all(r["momentum_residual"] < 1e-12 for r in out["report"]["rows"])
    assert cli.main(["scenario", "anymal_stand", "--t-final", "0.2"]) == 0
    assert "anymal_stand: finished" in capsys.readouterr().out
    assert cli.main(["scenario", "no_such"]) == 1
    assert "valid scenario names" in capsys.readouterr().err


def test_the_printed_report_names_every_foot_of_a_four_foot_strike():
    run = bi.legged.run_scenario("solo12_stand", t_final=0.2)  # the landing: four feet in one strike
    report = run.report()
    strike = next(r for r in report.rows if r.kind == "strike")
    assert len(strike.feet) == 4
    assert ",".join(strike.feet) in str(report)  # whole, not cut to the column's width


def test_the_printed_report_says_what_its_verdict_and_residual_columns_are():
    """A "changed" row's residual is the relative connection jump |dA| / max(|A-|, |A+|) (solo12's landing: the
    whole of its small falling connection, 1), and the printed report says so under its table."""
    run = bi.legged.run_scenario("solo12_stand", t_final=0.2)
    report = run.report()
    strike = next(r for r in report.rows if r.kind == "strike")
    event = next(e for e in run.result.impacts)
    scale = max(float(np.linalg.norm(event.connection_minus)), float(np.linalg.norm(event.connection_plus)))
    assert strike.predicted == "changed"
    assert strike.prediction_residual == pytest.approx(float(np.linalg.norm(strike.connection_jump)) / scale,
                                                       rel=1e-12)
    text = str(report)
    assert "residual: |dA|/s where preserved is predicted (~0), |A+ + A-|/s where reversed (~0)" in text
    assert "under a sticking strike" in text
