"""Saved results load back exactly, dense output included, or are refused in one line: corrupted, edited,
stale and old-format files, writes interrupted by signals, fields added to the result types."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bundleimpact as bi
from bundleimpact.io import results as bio
from bundleimpact.io.results import load_result, save_result


@pytest.fixture(scope="module")
def run():
    robot = bi.load("pendulum_cart", M=2.0, m=0.3)
    bundle = bi.Bundle(robot, bi.JointGroup(robot, ["x"]))
    stops = [bi.JointGuard(robot, "theta", -0.5), bi.JointGuard(robot, "theta", 0.5, limit="upper")]
    return bi.simulate(robot, [0.0, 1.0, 0.0], [0.3, 3.0], t_final=2.0, guards=stops, bundle=bundle)


class Saved(bytes):
    """A saved file's bytes, shown short in hypothesis' reports."""

    def __repr__(self) -> str:
        return f"Saved(<{len(self)} bytes>)"


@pytest.fixture(scope="module")
def saved(run, tmp_path_factory) -> Saved:
    """The bytes of ``run`` saved (a short run, to keep the property tests fast)."""
    short = dataclasses.replace(run, t=run.t[:40], q=run.q[:40], v=run.v[:40], steps=run.steps[:30],
                                events=run.events[:2])
    return Saved(save_result(short, tmp_path_factory.mktemp("saved") / "short.npz").read_bytes())


def same(a, b) -> bool:
    """Every field of two results (events and steps field by field) equal, arrays exactly."""
    def eq(x, y):
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            return type(x) is type(y) and all(eq(getattr(x, f.name), getattr(y, f.name))
                                              for f in dataclasses.fields(x))
        if isinstance(x, list):
            return isinstance(y, list) and len(x) == len(y) and all(map(eq, x, y))
        if isinstance(x, np.ndarray):
            return isinstance(y, np.ndarray) and x.dtype == y.dtype and np.array_equal(x, y)
        if isinstance(x, float) and math.isnan(x):
            return isinstance(y, float) and math.isnan(y)
        return x == y and type(x) is type(y)
    return all(f.name == "robot" or eq(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


def test_round_trip_is_exact(run, tmp_path):
    back = load_result(save_result(run, tmp_path / "run.npz"))
    assert same(run, back) and len(back.events) == 5
    assert back.robot.model.inertias[1].mass == 2.0 and back.robot.name == "pendulum_cart"
    times = np.linspace(0.0, 2.0, 77)
    assert np.array_equal(back.sample(times)[0], run.sample(times)[0])
    assert np.array_equal(back.sample(times)[1], run.sample(times)[1])


def test_contact_run_round_trip(tmp_path):
    robot = bi.load("bolt")
    # the right foot's ground 5 mm higher: two strikes, the second with the first foot held (ragged impulses)
    guards = [bi.FrameGuard(robot, f, [0, 0, 1], z) for f, z in (("FL_FOOT", 0.0), ("FR_FOOT", 0.005))]
    q = np.array(robot.q0)
    q[2] += 0.03 - min(g.value(q) for g in guards)
    resets = [bi.Reset(g, add=[bi.Contact(robot, g.frame)]) for g in guards]
    ref = np.array(robot.q0)

    def pd(t, q, v):  # noqa: ANN001, ANN202
        tau = np.zeros(robot.model.nv)
        tau[6:] = 20.0 * (ref[7:] - q[7:]) - 2.0 * v[6:]
        return tau

    run = bi.simulate(robot, q, np.zeros(robot.model.nv), t_final=0.15, guards=resets, control=pd)
    back = load_result(save_result(run, tmp_path / "bolt.npz"))
    assert [e.impulse.shape for e in back.events][:2] == [e.impulse.shape for e in run.events][:2] == [(3,), (6,)]
    assert [e.contact_impulses.shape for e in back.events][:2] == [(6,), (12,)]
    assert [e.contact_frames for e in back.events][:2] == [("FR_FOOT",), ("FL_FOOT", "FR_FOOT")]
    assert same(run, back)


def test_a_run_without_events_saves(tmp_path):
    robot = bi.load("pendulum_cart")
    run = bi.simulate(robot, [0.0, 1.0, 0.0], [0.1, 0.2], t_final=0.2)
    back = load_result(save_result(run, tmp_path / "quiet.npz"))
    assert back.events == [] and same(run, back) and np.isnan(back.zeno_time)


def test_refusals(run, tmp_path):
    with pytest.raises(bi.InvalidInputError, match="does not exist"):
        save_result(run, tmp_path / "missing" / "run.npz")
    with pytest.raises(bi.InvalidInputError, match="is a folder"):
        save_result(run, tmp_path)
    with pytest.raises(bi.InvalidInputError, match="cannot write /proc/run.npz"):
        save_result(run, "/proc/run.npz")  # writable for os.access as root, yet no file can be made there
    with pytest.raises(bi.InvalidInputError, match="must be a SimulationResult"):
        save_result("run", tmp_path / "a.npz")
    with pytest.raises(bi.InvalidInputError, match="NUL character"):  # os and pathlib raise ValueError
        save_result(run, str(tmp_path / "a\x00b.npz"))
    with pytest.raises(bi.InvalidInputError, match="the file does not exist"):
        load_result(tmp_path / "nothing.npz")
    with pytest.raises(bi.InvalidInputError, match="is a folder, not a result file"):
        load_result(tmp_path)
    with pytest.raises(bi.InvalidInputError, match="check_model must be True or False"):
        load_result(tmp_path / "nothing.npz", check_model="no")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(bi.InvalidInputError, match="not a bundleimpact.result"):
        load_result(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(bi.InvalidInputError, match="junk.npz: not a readable result archive"):
        load_result(tmp_path / "junk.npz")
    bare = bi.Robot("bare", bi.load("pendulum_cart").model, "fixed")
    res = bi.simulate(bare, [0.0, 1.0, 0.0], [0.0, 0.0], t_final=0.1)
    with pytest.raises(bi.InvalidInputError, match="unknown source"):
        save_result(res, tmp_path / "bare.npz")
    nan = dataclasses.replace(run, v=np.where(np.arange(len(run.v))[:, None] == 3, np.nan, run.v))
    with pytest.raises(bi.InvalidInputError, match="v holds non-finite"):  # would not load back: not written
        save_result(nan, tmp_path / "nan.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.npz", "other.npz"]  # no temporary left


def _arrays(raw: bytes, path: Path) -> dict[str, np.ndarray]:
    path.write_bytes(raw)
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _edit(raw: bytes, path: Path, **changes) -> Path:
    """The saved file rewritten with some arrays replaced (None: removed), as numpy would."""
    arrays = _arrays(raw, path)
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    path.unlink()
    np.savez(path, **arrays)
    return path


def _meta(raw: bytes, path: Path, **fields) -> np.ndarray:
    meta = json.loads(str(_arrays(raw, path)["meta"]))
    meta.update(fields)
    return np.array(json.dumps(meta))


@pytest.mark.parametrize(("change", "message"), [
    (lambda a, m: {"q": a["q"][:, :2]}, r"q has shape \(40, 2\), the robot needs \(40, 3\)"),
    (lambda a, m: {"q": a["q"][:-1]}, r"q has shape \(39, 3\), the robot needs \(40, 3\)"),
    (lambda a, m: {"v": a["v"].astype(np.float32)}, "v must hold float64 numbers, not float32"),
    (lambda a, m: {"t": a["t"][::-1].copy()}, "t must be a non-empty, non-decreasing"),
    (lambda a, m: {"q": a["q"] * [1.0, 1.0, 1.1]}, r"q\[1\] is off the configuration manifold"),
    (lambda a, m: {"step_q1": a["step_q1"] * [1.0, 0.5, 1.0]}, r"step_q1\[0\] is off the configuration"),
    (lambda a, m: {"step_K": np.full_like(a["step_K"], np.inf)}, "step_K holds non-finite"),
    (lambda a, m: {"step_q0": a["step_q0"][:-1]}, r"step_q0 has shape \(29, 3\), expected 30 entries"),
    (lambda a, m: {"event_q": a["event_q"][:, :2]}, r"event_q has shape \(2, 2\), the robot needs \(2, 3\)"),
    (lambda a, m: {"event_time": a["event_time"].astype(str)}, "event_time has dtype <U"),
    (lambda a, m: {"event_impulse": None, "event_impulse_data": np.zeros(3), "event_impulse_len": np.array([3, 1])},
     "event_impulse_len must be 2 non-negative counts summing to 3"),
    (lambda a, m: {"event_impulse": None, "event_impulse_data": np.zeros(2)},
     "needs both event_impulse_data and event_impulse_len"),
    (lambda a, m: {"event_impulse_len": np.array([1, 1])}, "event_impulse is stored twice"),
    (lambda a, m: {"event_kind": None}, "it lacks event_kind"),
    (lambda a, m: {"step_K": None}, "it lacks step_K"),
    (lambda a, m: {"t": None}, "it lacks the result's 't'"),
    (lambda a, m: {"meta": None}, "no meta entry"),
    (lambda a, m: {"meta": np.array("{not json")}, "meta entry is not valid JSON"),
    (lambda a, m: {"meta": m(format="bundleimpact.result/9")}, r"format 'bundleimpact.result/9'"),
    (lambda a, m: {"meta": m(counts={"event": 3, "step": 30})}, "event_time has shape"),
    (lambda a, m: {"meta": m(result={"status": 1, "message": "", "aba_calls": 0})}, r"status 1 is not one of"),
    (lambda a, m: {"meta": m(source={"robot": "no_such_robot", "root": "fixed", "gravity": [0, 0, 0],
                                     "params": {}})}, "cannot load its robot 'no_such_robot' again"),
    (lambda a, m: {"event_q": np.array([{}, {}])}, "holds Python objects"),
])
def test_edited_files_are_refused_in_one_line(saved, tmp_path, change, message):
    path = tmp_path / "edited.npz"
    arrays = _arrays(saved, path)
    edited = _edit(saved, path, **change(arrays, lambda **f: _meta(saved, tmp_path / "m.npz", **f)))
    with pytest.raises(bi.InvalidInputError, match="it was changed since it was saved|meta entry|format|objects"):
        load_result(edited)
    with pytest.raises(bi.InvalidInputError, match=message) as err:
        load_result(edited, check_arrays=False)
    assert "\n" not in str(err.value) and str(err.value).startswith(str(edited))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_damaged_files_load_equal_or_are_refused(saved, run, tmp_path, data):
    """Truncated at any length, random bytes flipped: the same result back, or InvalidInputError."""
    raw = bytearray(saved)
    if data.draw(st.booleans(), "truncate"):
        raw = raw[:data.draw(st.integers(0, len(raw) - 1), "length")]
    else:
        for pos in data.draw(st.lists(st.integers(0, len(raw) - 1), min_size=1, max_size=4), "positions"):
            raw[pos] ^= 1 << data.draw(st.integers(0, 7), "bit")
    (tmp_path / "ok.npz").write_bytes(saved)
    original = load_result(tmp_path / "ok.npz")
    path = tmp_path / "damaged.npz"
    path.write_bytes(bytes(raw))
    try:
        back = load_result(path, original.robot)
    except bi.InvalidInputError as exc:
        assert "\n" not in str(exc)
    else:
        assert same(original, back)


def consistent(result) -> bool:
    """The result's own checks: shapes of the robot's nq and nv, finite floats, ragged lengths per event."""
    nq, nv, n = result.robot.model.nq, result.robot.model.nv, len(result.t)
    ok = result.q.shape == (n, nq) and result.v.shape == (n, nv) and np.isfinite(result.q).all()
    for s in result.steps:
        ok &= s.q0.shape == s.q1.shape == (nq,) and s.v0.shape == s.a1.shape == (nv,) and s.K.shape == (7, 2 * nv)
    for e in result.events:
        ok &= e.q.shape == (nq,) and e.v_minus.shape == e.v_plus.shape == (nv,) and np.isfinite(e.impulse).all()
        ok &= isinstance(e.time, float) and isinstance(e.kind, str)
    return bool(ok)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), check=st.booleans())
def test_rewritten_archives_load_equal_or_are_refused(saved, tmp_path, data, check):
    """Keys dropped or added, arrays reshaped, cut, grown or recast, then saved again by numpy: refused as
    edited; with check_arrays=False, a result passing its own checks or refused."""
    path = tmp_path / "rewritten.npz"
    arrays = _arrays(saved, path)
    (tmp_path / "ok.npz").write_bytes(saved)
    original = load_result(tmp_path / "ok.npz")
    keys = sorted(arrays)
    for _ in range(data.draw(st.integers(1, 3), "edits")):
        key = data.draw(st.sampled_from(keys), "key")
        a = arrays.get(key)
        edit = data.draw(st.sampled_from(["drop", "add", "ravel", "cut", "grow", "float32", "int", "transpose"]))
        if edit == "drop":
            arrays.pop(key, None)
        elif edit == "add":
            arrays[f"extra_{data.draw(st.integers(0, 9))}"] = np.zeros(data.draw(st.integers(0, 3)))
        elif a is None or a.dtype.kind not in "fiu":
            continue
        elif edit == "ravel":
            arrays[key] = a.ravel()
        elif edit == "cut" and a.size:
            arrays[key] = a[:-1]
        elif edit == "grow" and a.ndim:
            arrays[key] = np.concatenate([a, a[-1:]])
        elif edit == "float32":
            arrays[key] = a.astype(np.float32)
        elif edit == "int":
            arrays[key] = a.astype(np.int64)
        elif edit == "transpose":
            arrays[key] = a.T
    path.unlink()
    np.savez(path, **arrays)
    try:
        back = load_result(path, original.robot, check_arrays=check)
    except bi.InvalidInputError as exc:
        assert "\n" not in str(exc)
    else:
        assert same(original, back) if check else consistent(back)


def _save_format_1(result, path: Path) -> None:
    """The writer of bundleimpact.result/1 (0.1.0), as it was: fields stored by position."""
    ev, nq, nv = result.events, result.robot.model.nq, result.robot.model.nv
    meta = {"format": "bundleimpact.result/1", "source": dict(result.robot.source), "status": result.status,
            "message": result.message, "zeno_time": None if math.isnan(result.zeno_time) else result.zeno_time,
            "aba_calls": result.aba_calls}
    arrays = {
        "meta": np.array(json.dumps(meta)), "t": result.t, "q": result.q, "v": result.v,
        "step_t": np.array([[s.t0, s.t1] for s in result.steps]).reshape(-1, 2),
        "event_time": np.array([e.time for e in ev]), "event_kind": np.array([e.kind for e in ev], dtype=str),
        "event_name": np.array([e.name for e in ev], dtype=str),
        "event_q": np.array([e.q for e in ev]).reshape(len(ev), nq),
        "event_v_minus": np.array([e.v_minus for e in ev]).reshape(len(ev), nv),
        "event_v_plus": np.array([e.v_plus for e in ev]).reshape(len(ev), nv),
    }
    widths = {"q0": (nq,), "q1": (nq,), "K": (7, 2 * nv)}
    for name in ("q0", "v0", "a0", "q1", "v1", "a1", "K"):
        shape = (len(result.steps), *widths.get(name, (nv,)))
        arrays[f"step_{name}"] = np.array([getattr(s, name) for s in result.steps]).reshape(shape)
    for name in ("impulse", "momentum_minus", "momentum_plus", "connection_minus", "connection_plus"):
        parts = [np.asarray(getattr(e, name), dtype=float).ravel() for e in ev]
        arrays[f"event_{name}_data"] = np.concatenate(parts) if parts else np.zeros(0)
        arrays[f"event_{name}_len"] = np.array([len(p) for p in parts], dtype=np.int64)
    np.savez(path, **arrays)


def test_files_of_format_1_still_load(run, tmp_path):
    _save_format_1(run, tmp_path / "v1.npz")
    unindexed = [dataclasses.replace(e, guard_index=-1, guard_indices=(), energy_lost=0.0)  # format 1 had no
                 for e in run.events]  # guard index (nor the fields added since: they load as their defaults)
    unordered = [dataclasses.replace(s, order=5) for s in run.steps]  # nor each step's order (all were RK45's)
    assert same(dataclasses.replace(run, events=unindexed, steps=unordered), load_result(tmp_path / "v1.npz"))
    quiet = bi.simulate(run.robot, [0.0, 1.0, 0.0], [0.1, 0.2], t_final=0.2)
    _save_format_1(quiet, tmp_path / "quiet.npz")
    assert same(quiet, load_result(tmp_path / "quiet.npz"))
    _save_format_1(dataclasses.replace(run, q=run.q[:, :2]), tmp_path / "bad.npz")
    with pytest.raises(bi.InvalidInputError, match="q has shape"):
        load_result(tmp_path / "bad.npz")
    v1 = (tmp_path / "v1.npz").read_bytes()
    for change, message in (({"event_time": np.array(1.0)}, "needs step_t .* and event_time"),
                            ({"step_t": None}, "needs step_t"), ({"event_kind": None}, "lacks event_kind")):
        with pytest.raises(bi.InvalidInputError, match=message):
            load_result(_edit(v1, tmp_path / "v1_edited.npz", **change))


@dataclasses.dataclass(frozen=True)
class TaggedEvent(bi.ImpactEvent):
    """An event with one more field (with a default), as another module may add."""

    tag: int | None = None
    guard: object = None  # an object no file can hold: not stored, loaded as the default


def test_fields_round_trip_by_name_and_added_fields_default(run, tmp_path, monkeypatch):
    """Fields are written and read by name: an added field round-trips (ints, None), the status comes back as
    its enum, and a file written before the field existed loads with its default."""
    save_result(run, tmp_path / "before.npz")
    back = load_result(save_result(dataclasses.replace(run, status="zeno"), tmp_path / "zeno.npz"))
    assert back.status is bi.Status.ZENO and back.status == "zeno"
    monkeypatch.setattr(bio, "ImpactEvent", TaggedEvent)
    for tags in ([0, 1, 0, 1, 0], [0, None, 1, None, 0]):  # an int column, then a column with None
        events = [TaggedEvent(**{f.name: getattr(e, f.name) for f in dataclasses.fields(e)}, tag=i)
                  for e, i in zip(run.events, tags, strict=True)]
        tagged = dataclasses.replace(run, events=events)
        with_guards = [dataclasses.replace(e, guard=run.robot) for e in events]
        back = load_result(save_result(dataclasses.replace(run, events=with_guards), tmp_path / "tagged.npz"))
        assert same(tagged, back) and back.status is bi.Status.FINISHED
        assert [e.tag for e in back.events] == tags
        assert [e.guard_index for e in back.events] == [e.guard_index for e in run.events]
    old = load_result(tmp_path / "before.npz")
    assert [e.tag for e in old.events] == [None] * 5 and old.status is bi.Status.FINISHED


def test_a_changed_urdf_is_named_and_can_be_read_anyway(tmp_path):
    urdf = tmp_path / "cart.urdf"
    text = bi.load("pendulum_cart")._urdf_text
    urdf.write_text(text)
    robot = bi.load(urdf)
    run = bi.simulate(robot, [0.0, 1.0, 0.0], [0.3, 3.0], t_final=0.3)
    path = save_result(run, tmp_path / "cart.npz")
    assert same(run, load_result(path))
    urdf.write_text(text.replace('<mass value="1.0"/>', '<mass value="2.0"/>', 1))
    with pytest.raises(bi.InvalidInputError, match=r"URDF changed since the file was saved: mass of link 'cart' "
                                                   r"1.0 -> 2.0; check_model=False reads it anyway"):
        load_result(path)
    assert same(run, load_result(path, check_model=False))
    # a robot passed explicitly is checked too
    with pytest.raises(bi.InvalidInputError, match="robot given is not the file's: mass of link 'cart' 1.0 -> 2.0; "
                                                   "mass of link 'pendulum' 0.5 -> 0.3"):
        load_result(path, bi.load("pendulum_cart", M=2.0, m=0.3))
    urdf.write_text(text.replace('<origin xyz="0 0 -0.7"/>', '<origin xyz="0 0 -0.8"/>', 1))
    with pytest.raises(bi.InvalidInputError, match="centre of mass of link 'pendulum'"):
        load_result(path)
    urdf.unlink()
    with pytest.raises(bi.InvalidInputError, match="cannot load its robot .* again: .*pass robot="):
        load_result(path)
    assert same(run, load_result(path, bi.load("pendulum_cart")))


def test_files_follow_the_umask(run, tmp_path):
    old = os.umask(0o027)
    try:
        path = save_result(run, tmp_path / "run.npz")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o640
    old = os.umask(0o002)
    try:
        path = save_result(run, tmp_path / "run.npz")  # over an existing file
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o664


WRITER = """
import sys
import numpy as np
import bundleimpact as bi
from bundleimpact.io.results import save_result

robot = bi.load("pendulum_cart")
save_result(bi.simulate(robot, [0.0, 1.0, 0.0], [0.0, 0.0], t_final=0.01), sys.argv[1])  # the old file
n = int(sys.argv[2])
big = bi.SimulationResult(robot, np.linspace(0.0, 1.0, n), np.tile([0.0, 1.0, 0.0], (n, 1)), np.ones((n, 2)), [],
                          "finished", "large")
while True:  # until the signal: however late it comes, it finds a write under way or between two
    save_result(big, sys.argv[1])
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_write_leaves_the_old_file_and_no_temporary(tmp_path, sig):
    path = tmp_path / "run.npz"
    child = subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(2_000_000)], stderr=subprocess.PIPE)
    try:
        deadline, seen = time.monotonic() + 120, False
        while time.monotonic() < deadline and child.poll() is None and not path.exists():  # the old file first
            time.sleep(0.001)
        while time.monotonic() < deadline and child.poll() is None:
            if any(p.name.endswith(".tmp") for p in tmp_path.iterdir()):
                child.send_signal(sig)
                seen = True
                break
            time.sleep(0.0005)
        child.wait(60)
    finally:
        if child.poll() is None:
            child.kill()
    err = child.stderr.read().decode()
    assert seen, f"no write was seen under way (exit {child.returncode}): {err[-500:]}"
    assert child.returncode == -sig, err[-500:]
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]  # the temporary file is gone
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None
    kept = load_result(path)  # the old file, or a large one written whole before the signal
    assert kept.message == "large" and len(kept.t) == 2_000_000 or kept.t_final == 0.01


def test_fingerprint_ignores_rounding_names_changes_and_survives_malformed_summaries():
    from bundleimpact._fingerprint import changes, fingerprint

    model = bi.load("pendulum_cart").model
    saved = fingerprint(model)
    model.inertias[2].mass = np.nextafter(0.5, 1.0)  # a rebuild rounding differently: no change
    assert fingerprint(model)["sha256"] != saved["sha256"] and changes(saved, fingerprint(model)) == []
    model.inertias[2].mass = 0.5 + 1e-6
    assert changes(saved, fingerprint(model)) == ["mass of link 'pendulum' 0.5 -> 0.500001"]
    for bad in ({}, {"joints": 5}, {"joints": [1, {"name": 3}]}, {"nq": "x", "gravity": "g"}, dict(saved, sha256="0")):
        assert changes(bad, saved)  # reported as changes, never raised


def test_a_signal_for_a_handler_of_the_callers_is_delivered_to_it_after_the_cleanup(tmp_path):
    """A SIGTERM handler that returns (a server logging it): the write is undone, the handler runs once, and
    write_atomically says the write was interrupted."""
    from bundleimpact._files import write_atomically

    path, seen = tmp_path / "kept.bin", []
    path.write_bytes(b"old")

    def write(f):
        f.write(b"new, partly")
        os.kill(os.getpid(), signal.SIGTERM)
        f.write(b" written")

    def handler(signum, frame):
        seen.append(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        with pytest.raises(InterruptedError, match="interrupted by signal 15"):
            write_atomically(path, write)
        assert signal.getsignal(signal.SIGTERM) is handler
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert seen == [signal.SIGTERM] and path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == [
        "kept.bin"]
