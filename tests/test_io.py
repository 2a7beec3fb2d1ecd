"""Saved results load back exactly, dense output included; bad files are refused."""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.io import load_result, save_result


@pytest.fixture(scope="module")
def run():
    robot = bi.load("pendulum_cart", M=2.0, m=0.3)
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    stops = [bi.JointGuard(robot, "theta", -0.5), bi.JointGuard(robot, "theta", 0.5, limit="upper")]
    return bi.simulate(robot, [0.0, 1.0, 0.0], [0.3, 3.0], t_final=2.0, guards=stops, bundle=bundle)


def test_round_trip_is_exact(run, tmp_path):
    back = load_result(save_result(run, tmp_path / "run.npz"))
    assert back.status == run.status and back.message == run.message and back.aba_calls == run.aba_calls
    assert back.robot.model.inertias[1].mass == 2.0 and back.robot.name == "pendulum_cart"
    for name in ("t", "q", "v"):
        assert np.array_equal(getattr(back, name), getattr(run, name))
    assert len(back.events) == len(run.events) == 5
    for a, b in zip(run.events, back.events, strict=True):
        assert a.time == b.time and a.name == b.name and a.kind == b.kind
        for field in ("q", "v_minus", "v_plus", "impulse", "momentum_minus", "momentum_plus",
                      "connection_minus", "connection_plus"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
    times = np.linspace(0.0, 2.0, 77)
    assert np.array_equal(back.sample(times)[0], run.sample(times)[0])
    assert np.array_equal(back.sample(times)[1], run.sample(times)[1])


def test_contact_run_round_trip(tmp_path):
    robot = bi.load("bolt")
    guards = [bi.FrameGuard(robot, f, [0, 0, 1], 0.0) for f in ("FL_FOOT", "FR_FOOT")]
    q = np.array(robot.q0)
    q[2] += 0.03 - min(g.value(q) for g in guards)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame)]) for g in guards]
    run = bi.simulate(robot, q, np.zeros(robot.model.nv), t_final=0.1, guards=resets)
    back = load_result(save_result(run, tmp_path / "bolt.npz"))
    assert [e.impulse.shape for e in back.events] == [e.impulse.shape for e in run.events] == [(3,), (6,)]
    assert np.array_equal(back.q, run.q)


def test_refusals(run, tmp_path):
    with pytest.raises(bi.InvalidInputError, match="does not exist"):
        save_result(run, tmp_path / "missing" / "run.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(bi.InvalidInputError, match="not a bundleimpact.result"):
        load_result(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(bi.InvalidInputError):
        load_result(tmp_path / "junk.npz")
    bare = bi.Robot("bare", bi.load("pendulum_cart").model, "fixed")
    res = bi.simulate(bare, [0.0, 1.0, 0.0], [0.0, 0.0], t_final=0.1)
    with pytest.raises(bi.InvalidInputError, match="unknown source"):
        save_result(res, tmp_path / "bare.npz")
    assert not list(tmp_path.glob("*.tmp"))


def test_a_run_without_events_saves(tmp_path):
    robot = bi.load("pendulum_cart")
    run = bi.simulate(robot, [0.0, 1.0, 0.0], [0.1, 0.2], t_final=0.2)
    back = load_result(save_result(run, tmp_path / "quiet.npz"))
    assert back.events == [] and np.array_equal(back.q, run.q) and np.isnan(back.zeno_time)
