"""Studies: specs refused in one line, cells against the gait functions, and the Dask runner's store equal bit for bit
to a serial run's, through a killed worker and an interrupted run."""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import io
import itertools
import json
import math
import os
import shutil
import signal
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest

pytest.importorskip("distributed", reason="the studies runner needs the 'study' extra (dask[distributed])")
pytest.importorskip("zarr", reason="study stores need the 'study' extra (zarr)")
xarray = pytest.importorskip("xarray", reason="study results load with the 'study' extra (xarray)")

import bundleimpact as bi  # noqa: E402
from bundleimpact.studies import Store, Study, StudyError, load_spec, open_result, run_study  # noqa: E402
from bundleimpact.studies import run as study_run  # noqa: E402
from bundleimpact.studies.cells import atlas_cell, basin_cell, load_robot  # noqa: E402
from bundleimpact.studies.cli import main  # noqa: E402

SLOPE = math.radians(3.0)
SMALL = {  # 4 x 6 cells in 6 chunks of 2 x 2, around the 3-degree gait (0.219, -1.092): most walk 3 strides, a few fall
    "study": {"name": "small_basin", "kind": "basin", "robot": "compass_gait"},
    "fixed": {"slope": SLOPE, "swing_rate": -0.37737},
    "axes": {"stance_angle": {"start": 0.21, "stop": 0.24, "num": 4, "chunk": 2},
             "stance_rate": {"start": -1.3, "stop": -1.05, "num": 6, "chunk": 2}},
    "compute": {"strides": 3},
}
SPECS = Path(bi.__file__).parent / "studies" / "specs"


def files(path: Path) -> dict[str, bytes]:
    """Every file of a store by relative path, with its bytes."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def small() -> Study:
    return Study.from_dict(SMALL)


@pytest.fixture(scope="module")
def serial(small, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("serial") / "basin.zarr"
    report = run_study(small, path, scheduler="serial")
    assert (report.computed, report.skipped, report.total) == (6, 0, 6)
    return path


# --------------------------------------------------------------------------- specs
def test_store_is_made_whole_or_not_at_all(small, tmp_path):
    empty = tmp_path / "empty.zarr"
    empty.mkdir()  # an empty folder is taken
    Store(small, empty)
    assert (empty / ".zmetadata").is_file() and [p.name for p in tmp_path.iterdir()] == ["empty.zarr"]
    half = tmp_path / "half.zarr"
    shutil.copytree(empty, half)
    (half / ".zmetadata").unlink()  # a store made by hand (or by an older version) without its last file
    with pytest.raises(StudyError, match="is incomplete"):
        Store(small, half)


def test_spec_round_trips_and_digest_names_the_study(small):
    again = Study.from_dict(small.to_dict())
    assert again == small and again.digest == small.digest
    changed = Study.from_dict({**SMALL, "compute": {"strides": 4}})
    assert changed.digest != small.digest
    assert small.shape == (4, 6) and small.chunk_grid == (2, 3) and len(small.chunks()) == 6
    assert small.axis_values("stance_angle") == tuple(np.linspace(0.21, 0.24, 4).tolist())


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.pop("study"), "needs a [study] table"),
    (lambda d: d["study"].update(kind="sweep"), "kind must be one of basin, atlas"),
    (lambda d: d["study"].update(robot="talos"), "robot of a basin study must be one of compass_gait"),
    (lambda d: d["study"].update(name="a b"), "name must be letters"),
    (lambda d: d.update(extra={}), "unknown key 'extra'"),
    (lambda d: d["fixed"].pop("swing_rate"), "needs swing_rate"),
    (lambda d: d["fixed"].update(stance_angle=0.2), "stance_angle both fixed and an axis"),
    (lambda d: d["fixed"].update(mass_ratio=2.0), "variable of a basin study must be one of"),
    (lambda d: d["fixed"].update(slope="steep"), "slope must be a real number"),
    (lambda d: d["fixed"].update(slope=1.0), "slope must be an angle"),
    (lambda d: d["axes"]["stance_rate"].update(num=0), "num must be an integer >= 1"),
    (lambda d: d["axes"]["stance_rate"].update(chunk=0), "chunk must be an integer >= 1"),
    (lambda d: d["axes"].update(stance_rate={"values": [1.0, 1.0]}), "repeated values"),
    (lambda d: d["axes"].update(stance_rate={"values": [1.0, float("nan")]}), "non-finite"),
    (lambda d: d["axes"].update(stance_rate={"start": 1.0}), "missing 'stop'"),
    (lambda d: d["compute"].update(strides=2.5), "strides must be an integer"),
    (lambda d: d["compute"].update(max_time=2), "option of a basin study must be one of strides, converge_tol"),
    (lambda d: d.update(robot_parameters={"m_hip": -1.0}), "m_hip must be > 0"),
    (lambda d: d.update(robot_parameters={"wings": 2.0}), "[robot_parameters]"),
])
def test_bad_specs_are_one_line(edit, words):
    import copy

    spec = copy.deepcopy(SMALL)
    edit(spec)
    with pytest.raises(StudyError) as info:
        Study.from_dict(spec)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_spec_files(tmp_path):
    shipped = {p.stem: load_spec(p) for p in SPECS.glob("*.toml")}
    assert shipped["compass_gait_basin"].dims == ("slope", "stance_angle", "stance_rate")
    assert shipped["compass_gait_atlas"].dims == ("slope", "mass_ratio")
    bad = tmp_path / "bad.toml"
    bad.write_text("[study\nname = 1")
    for path, words in ((bad, "not valid TOML"), (tmp_path / "none.toml", "does not exist"), (tmp_path, "directory")):
        with pytest.raises(StudyError, match=words):
            load_spec(path)


# --------------------------------------------------------------------------- cells
def test_basin_cell_converges_on_the_limit_cycle_and_falls_backwards():
    robot = load_robot("compass_gait", ())
    x = bi.gait.find_limit_cycle(robot, slope=SLOPE).fixed_point
    assert abs(x[1] - (-2 * SLOPE - x[0])) < 1e-9  # the section: both feet on the slope
    cycle = {"slope": SLOPE, "stance_angle": x[0], "stance_rate": x[2], "swing_rate": x[3]}
    assert basin_cell(robot, cycle, strides=5, converge_tol=1e-6)[:2] == (1, 1)
    backwards = {**cycle, "stance_rate": 0.5}  # rocking back uphill: the swing foot never gets ahead
    strides, outcome, period = basin_cell(robot, backwards, strides=5, converge_tol=1e-6)
    assert (strides, outcome) == (0, 0) and math.isnan(period)


def test_atlas_at_mass_ratio_two_is_the_default_walker_gait(tmp_path):
    cycle = bi.gait.find_limit_cycle(bi.load("compass_gait"), slope=SLOPE)  # m_hip = 10 = 2 m_leg
    atlas = Study.from_dict({"study": {"name": "one_gait", "kind": "atlas", "robot": "compass_gait"},
                             "robot_parameters": {"m_leg": 5.0},
                             "axes": {"slope": {"values": [SLOPE]}, "mass_ratio": {"values": [2.0]}}})
    run_study(atlas, tmp_path / "atlas.zarr", scheduler="serial")
    ds = open_result(tmp_path / "atlas.zarr").isel(slope=0, mass_ratio=0)
    assert int(ds["found"]) == 1 and float(ds["period"]) == cycle.period and float(ds["speed"]) == cycle.speed
    assert float(ds["step_length"]) == cycle.step_length
    assert float(ds["max_multiplier"]) == float(np.abs(cycle.multipliers).max()) < 1.0
    assert atlas_cell((("m_leg", 5.0),), "compass_gait", {"slope": SLOPE, "mass_ratio": 2.0})[1] == cycle.period
    matplotlib = pytest.importorskip("matplotlib", reason="plots need the 'plot' extra (matplotlib)")
    matplotlib.use("Agg")
    from bundleimpact.studies.plots import plot_atlas

    ax = plot_atlas(open_result(tmp_path / "atlas.zarr"), output="period")
    assert np.asarray(ax.collections[0].get_array()).ravel().tolist() == [cycle.period]
    matplotlib.pyplot.close("all")
    with pytest.raises(StudyError, match="remove m_hip"):
        Study.from_dict({**atlas.to_dict(), "robot_parameters": {"m_hip": 10.0}})


# --------------------------------------------------------------------------- store and runner
def test_store_loads_with_xarray(small, serial):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plain = xarray.open_zarr(serial)
    ds = open_result(serial)
    assert ds["strides"].dims == ("stance_angle", "stance_rate") and ds["strides"].dtype == np.int32
    assert tuple(ds["stance_rate"].values) == small.axis_values("stance_rate")
    assert ds.attrs["study_digest"] == small.digest and ds.attrs["study"] == small.to_dict()
    assert ds.attrs["versions"]["pin"] == importlib.metadata.version("pin")
    assert int(ds["chunk_done"].sum()) == 6 and np.array_equal(plain["outcome"].values, ds["outcome"].values)
    assert set(np.unique(ds["outcome"].values)) <= {0, 1, 2} and (ds["strides"].values >= 0).all()
    assert 0 < int((ds["outcome"] == 0).sum()) < small.shape[0] * small.shape[1]  # both falls and walks


def test_an_axis_through_zero_reads_back_as_zero_with_plain_xarray(tmp_path):
    """A study axis holding 0.0 (solo12_drop's roll and speed start there) reads back exactly with a plain
    ``xarray.open_zarr``: its coordinate has no fill value that xarray would decode as missing (zarr's default 0.0
    made the first roll and speed nan)."""
    spec = {**SMALL, "axes": {"stance_angle": {"start": 0.0, "stop": 0.24, "num": 4, "chunk": 2},
                              "stance_rate": SMALL["axes"]["stance_rate"]}}
    study = Study.from_dict(spec)
    Store(study, tmp_path / "zero.zarr")
    plain = xarray.open_zarr(tmp_path / "zero.zarr")
    assert tuple(plain["stance_angle"].values) == study.axis_values("stance_angle") and plain["stance_angle"][0] == 0.0
    assert tuple(plain["stance_rate"].values) == study.axis_values("stance_rate")


def test_basin_plot(serial):
    matplotlib = pytest.importorskip("matplotlib", reason="plots need the 'plot' extra (matplotlib)")
    matplotlib.use("Agg")
    from bundleimpact.studies.plots import plot_atlas, plot_basin

    ds = open_result(serial)
    ax = plot_basin(ds)
    mesh = ax.collections[0].get_array()
    expected = np.where(ds["outcome"].values == 0, ds["strides"].values, 3).T  # rows: stance rate; 3: the cap
    assert np.array_equal(np.asarray(mesh).reshape(6, 4), expected)
    assert "3.00 deg" in ax.get_title()
    with pytest.raises(StudyError, match="needs a study of kind .atlas."):
        plot_atlas(ds)
    matplotlib.pyplot.close("all")


class CliRun(NamedTuple):
    """One run of the package CLI: its exit code, what it printed, the spec file it read and what it wrote."""

    code: int
    out: str
    err: str
    spec: Path
    store: Path
    png: Path


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory) -> CliRun:
    """SMALL from its TOML file by ``bundleimpact study`` (which hands its arguments to
    `bundleimpact.studies.cli.main`), serially, then its picture drawn (when matplotlib is there): run once, its
    exit code, output, store and picture checked by the three CLI tests below."""
    from bundleimpact.cli import main as package_main

    tmp = tmp_path_factory.mktemp("cli")
    spec, store, png = tmp / "small.toml", tmp / "cli.zarr", tmp / "basin.png"
    spec.write_text(_toml(SMALL))
    plot = ["--plot", str(png)] if importlib.util.find_spec("matplotlib") else []
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = package_main(["study", str(spec), "--store", str(store), "--scheduler", "serial", *plot])
    return CliRun(code, out.getvalue(), err.getvalue(), spec, store, png)


def test_study_picture_from_the_cli(cli_run, tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="plots need the 'plot' extra (matplotlib)")
    from bundleimpact.studies.plots import plot_study

    spec, png = cli_run.spec, cli_run.png
    assert cli_run.code == 0 and f"wrote {png}" in cli_run.out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    with pytest.raises(StudyError, match="draws basin, atlas and drop studies"):
        plot_study(xarray.Dataset(), tmp_path / "x.png")
    assert main([str(spec), "--store", str(tmp_path / "q.zarr"), "--plot", str(tmp_path / "no" / "x.png")]) == 1
    assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "q.zarr").exists()  # refused before the study ran


def test_local_cluster_equals_serial_bit_for_bit(small, serial, tmp_path):
    seen = []
    report = run_study(small, tmp_path / "dask.zarr", n_workers=2, progress=lambda k, n: seen.append((k, n)))
    assert (report.computed, report.scheduler) == (6, "local") and seen == [(k, 6) for k in range(1, 7)]
    assert files(tmp_path / "dask.zarr") == files(serial)
    again = run_study(small, tmp_path / "dask.zarr")  # complete: nothing to compute, no cluster started
    assert (again.computed, again.skipped) == (0, 6)


def test_killed_worker_mid_run_gives_the_serial_store(small, serial, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)
        killed: list[str] = []
        seen: list[int] = []

        def kill_once(done: int, total: int) -> None:
            seen.append(done)
            busy = {w: keys for w, keys in client.processing().items() if keys} if not killed else {}
            for worker, keys in list(busy.items())[:1]:  # the first worker seen computing a chunk
                killed.extend(str(k) for k in keys)
                os.kill(pids[worker], signal.SIGKILL)

        report = run_study(small, tmp_path / "killed.zarr", scheduler=cluster.scheduler_address, progress=kill_once)
        story = cluster.scheduler.story(*killed)
        assert set(client.run(os.getpid).values()) != set(pids.values())  # the nanny started a new worker
    assert killed and seen[0] < 6  # a chunk was in flight on the killed worker
    for key in killed:  # ... and was given to a worker again
        assert sum(1 for t in story if str(t[0]) == key and t[2] == "processing") >= 2, key
    assert seen == list(range(1, 7)) and report.computed == 6  # every chunk written once
    assert files(tmp_path / "killed.zarr") == files(serial)


def test_rerun_after_interrupt_computes_only_missing_chunks(small, serial, tmp_path):
    path = tmp_path / "resume.zarr"

    def interrupt(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(small, path, scheduler="serial", progress=interrupt)
    store = Store(small, path)
    assert len(store.missing()) == 4
    # a run killed between a chunk's data and its marker: the data is there, the marker is not
    index = store.missing()[0]
    store.group["strides"][small.chunk_slices(index)] = 99
    report = run_study(small, path, scheduler="serial")
    assert (report.computed, report.skipped) == (4, 2)
    assert files(path) == files(serial)


def test_changed_or_corrupted_store_is_refused(small, serial, tmp_path):
    other = Study.from_dict({**SMALL, "compute": {"strides": 4}})
    with pytest.raises(StudyError, match=r"holds another study \('small_basin', differing in compute\)"):
        run_study(other, serial, scheduler="serial")
    broken = tmp_path / "broken.zarr"
    broken.mkdir()
    (broken / ".zattrs").write_text("{not json")
    (tmp_path / "file.zarr").write_text("")
    for path, words in ((broken, "is not the store of a study"), (tmp_path / "file.zarr", "is a file")):
        with pytest.raises(StudyError, match=words):
            run_study(small, path, scheduler="serial")
    older = tmp_path / "older.zarr"
    shutil.copytree(serial, older)
    attrs = json.loads((older / ".zattrs").read_text())
    attrs["versions"]["pin"] = "3.0.0"
    (older / ".zattrs").write_text(json.dumps(attrs))
    with pytest.raises(StudyError, match=r"was made with pin 3.0.0 \(here "):
        run_study(small, older, scheduler="serial")
    for kwargs, words in (({"n_workers": 0}, "n_workers must be an integer >= 1"),
                          ({"scheduler": 3}, "scheduler must be")):
        with pytest.raises(StudyError, match=words):
            run_study(small, tmp_path / "x.zarr", **kwargs)


def test_cli_main_runs_and_errors_in_one_line(cli_run, serial, tmp_path, capsys):
    assert cli_run.code == 0 and "6 chunks computed, 0 already there, of 6" in cli_run.out
    assert files(cli_run.store) == files(serial)
    assert main([str(tmp_path / "none.toml")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("bundleimpact: error: study file") and err.count("\n") == 1


def test_the_package_cli_runs_a_study_and_shipped_studies_load_by_name(cli_run, serial, capsys):
    from bundleimpact.cli import main as package_main
    from bundleimpact.studies.spec import SPECS, load_spec, shipped_specs

    assert cli_run.code == 0 and files(cli_run.store) == files(serial)
    assert bi.study is not None and "study" in bi.__all__
    assert shipped_specs() == ["compass_gait_atlas", "compass_gait_basin", "solo12_drop"]
    for name in shipped_specs():
        assert load_spec(name).digest == load_spec(SPECS / f"{name}.toml").digest
    assert package_main(["study", "no_such_study"]) == 1
    assert "shipped studies: compass_gait_atlas, compass_gait_basin, solo12_drop" in capsys.readouterr().err


def _toml(spec: dict) -> str:
    """A study's tables as TOML (floats in repr: exact)."""
    def value(v: object) -> str:
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return f'"{v}"' if isinstance(v, str) else repr(v)

    return "\n".join(f"[{table}]\n" + "\n".join(f"{k} = {value(v)}" for k, v in body.items()) + "\n"
                     for table, body in spec.items())


_WRITER = """
import json, sys, time
from pathlib import Path
from typing import Any
from bundleimpact.studies import Study, run_study
spec, path, ready, go = json.loads(sys.argv[1]), sys.argv[2], Path(sys.argv[3]), Path(sys.argv[4])
def hold(done, total):
    if done == 1:
        ready.write_text("1")
        for _ in range(1200):
            if go.exists():
                return
            time.sleep(0.05)
run_study(Study.from_dict(spec), path, scheduler="serial", progress=hold)
"""


def _writer(path: Path, tmp_path: Path) -> tuple[Any, Path, Path]:
    """A second process running SMALL into ``path``, paused after its first chunk until ``go`` exists."""
    import subprocess
    import sys
    import time

    ready, go = tmp_path / "ready", tmp_path / "go"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, json.dumps(SMALL), str(path), str(ready), str(go)])
    for _ in range(1200):
        if ready.exists() or proc.poll() is not None:
            break
        time.sleep(0.05)
    assert ready.exists(), "the writer process never reached its first chunk"
    return proc, ready, go


def test_a_second_writer_of_one_store_is_refused_and_the_first_finishes(small, serial, tmp_path):
    path = tmp_path / "shared.zarr"
    proc, _, go = _writer(path, tmp_path)
    try:
        with pytest.raises(StudyError, match=rf"being written by another run \(process {proc.pid}\)"):
            run_study(small, path, scheduler="serial")
    finally:
        go.write_text("1")
        assert proc.wait(timeout=300) == 0
    assert files(path) == files(serial)  # nothing written twice or half: the first writer's store, whole
    assert run_study(small, path, scheduler="serial").computed == 0


def test_a_killed_writer_leaves_no_stale_lock(small, serial, tmp_path):
    path = tmp_path / "killed.zarr"
    proc, _, _ = _writer(path, tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    report = run_study(small, path, scheduler="serial")  # the kernel dropped the lock with its process
    assert (report.computed, report.skipped) == (5, 1)
    assert files(path) == files(serial)


DROP = {"study": {"name": "tiny_drop", "kind": "drop", "robot": "solo12"},
        "fixed": {"height": 0.05},
        "axes": {"tilt": {"values": [0.0, 0.2], "chunk": 1}, "velocity": {"values": [0.0, 0.3], "chunk": 2}},
        "compute": {"t_final": 0.3}}


def test_drop_study_cells_are_their_scenario_runs(tmp_path, monkeypatch):
    """Every cell is its scenario run: the runs the study makes are recorded (one per cell, with the user's
    arguments) and each cell's outputs checked against its run; the level drop at rest is run again by hand from
    the scenario's own robot, equal to the study's run to the bit (no state carried, the study's robot the same)."""
    import bundleimpact.legged as legged
    from bundleimpact.hybrid.results import EventKind, Status
    from bundleimpact.legged import run_scenario
    from bundleimpact.studies.plots import plot_study

    runs: dict[tuple[float, float], tuple[str, dict, Any]] = {}

    def recorded(name: str, **kwargs: Any) -> Any:
        run = run_scenario(name, **kwargs)
        runs[kwargs["tilt"], kwargs["velocity"]] = (name, kwargs, run)
        return run

    monkeypatch.setattr(legged, "run_scenario", recorded)  # drop_cell imports it from bundleimpact.legged per cell
    study = Study.from_dict(DROP)
    assert run_study(study, tmp_path / "drop.zarr", scheduler="serial").computed == 2  # chunks
    monkeypatch.undo()
    ds = open_result(tmp_path / "drop.zarr")
    cells = list(itertools.product(*(enumerate(study.axis_values(a)) for a in ("tilt", "velocity"))))
    assert sorted(runs) == sorted((tilt, speed) for (_, tilt), (_, speed) in cells)  # one run per cell
    by_hand = run_scenario("solo12_stand", t_final=0.3, drop=0.05, tilt=0.0, velocity=0.0)
    study_run = runs[0.0, 0.0][2].result
    assert np.array_equal(by_hand.result.t, study_run.t) and np.array_equal(by_hand.result.q, study_run.q)
    assert np.array_equal(by_hand.result.v, study_run.v) and by_hand.result.status is study_run.status
    assert [(e.kind, e.name, e.time, e.energy_lost) for e in by_hand.result.events] == \
        [(e.kind, e.name, e.time, e.energy_lost) for e in study_run.events]
    for (i, tilt), (j, speed) in cells:
        name, kwargs, run = runs[tilt, speed]
        robot = kwargs.pop("robot")
        assert name == "solo12_stand" and kwargs == {"t_final": 0.3, "drop": 0.05, "tilt": tilt, "velocity": speed}
        assert isinstance(robot, bi.Robot) and robot.name == "solo12"
        cell = ds.isel(tilt=i, velocity=j)
        strikes = [e for e in run.result.events if e.kind is EventKind.IMPACT]
        assert Status(list(Status)[int(cell["status"])]) is run.result.status
        assert int(cell["strikes"]) == len(strikes) and float(cell["end_time"]) == run.result.t_final
        assert float(cell["energy_lost"]) == sum(e.energy_lost for e in strikes) >= 0
        assert int(cell["stood"]) in (0, 1) and (not int(cell["stood"]) or run.result.status is Status.FINISHED)
        assert 0 < float(cell["first_strike"]) < 0.3 if strikes else math.isnan(float(cell["first_strike"]))
    if importlib.util.find_spec("matplotlib"):
        png = plot_study(ds, tmp_path / "drop.png")
        assert png.stat().st_size > 10_000


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["study"].update(robot="compass_gait"), "robot of a drop study must be one of anymal, go2, solo12"),
    (lambda d: d["fixed"].update(height=-0.1), "height must be a drop height"),
    (lambda d: d["axes"].update(tilt={"values": [0.0, 2.0]}), "tilt must be an angle"),
    (lambda d: d["compute"].update(t_final=100.0), "t_final of a drop must be in"),
    (lambda d: d["fixed"].pop("height"), "needs height"),
])
def test_bad_drop_specs_are_one_line(edit, words):
    import copy

    spec = copy.deepcopy(DROP)
    edit(spec)
    with pytest.raises(StudyError, match=words):
        Study.from_dict(spec)


def test_the_readme_drop_result_holds_at_its_corners():
    """README: with Coulomb sliding the tilted and moving drops run to their end (their feet slide and stick):
    the level drop at rest, a tilted one and a moving one all finish and stand."""
    from bundleimpact.studies.cells import drop_cell

    robot = load_robot("solo12", ())
    for tilt, speed in ((0.0, 0.0), (0.1, 0.0), (0.0, 0.2)):
        cell = drop_cell(robot, {"height": 0.05, "tilt": tilt, "velocity": speed}, t_final=1.0)
        assert cell[:2] == (list(bi.Status).index(bi.Status.FINISHED), 1), (tilt, speed, cell)


def test_a_run_that_fails_before_its_first_chunk_leaves_no_store(small, tmp_path, monkeypatch):
    """No scheduler at the address given: the run fails in one line and the store it had just made, with no chunk
    in it, is gone (an empty store left behind would look like a study begun); a store that held chunks before a
    failing run keeps them."""
    monkeypatch.setattr(study_run, "CONNECT_TIMEOUT", 0.5)  # the wait for a scheduler: shortened, not skipped
    path = tmp_path / "nowhere.zarr"
    with pytest.raises(StudyError, match="no Dask scheduler at 'tcp://127.0.0.1:1'"):
        run_study(small, path, scheduler="tcp://127.0.0.1:1")
    assert not path.exists()
    kept = tmp_path / "kept.zarr"

    def interrupt(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # two chunks written, then stopped: kept (a resumable store)
        run_study(small, kept, scheduler="serial", progress=interrupt)
    assert len(Store(small, kept).missing()) == 4
    with pytest.raises(StudyError, match="no Dask scheduler"):
        run_study(small, kept, scheduler="tcp://127.0.0.1:1")
    assert len(Store(small, kept).missing()) == 4
