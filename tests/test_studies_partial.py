"""A study whose run was interrupted is drawn as what it is: a picture that says it is incomplete."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("zarr", reason="study stores need the 'study' extra (zarr)")
pytest.importorskip("xarray", reason="study results load with the 'study' extra (xarray)")
pytest.importorskip("matplotlib")

from bundleimpact.studies import Store, Study, open_result, run_study  # noqa: E402
from bundleimpact.studies import plots as study_plots  # noqa: E402

TINY = {  # 2 x 2 cells in 2 chunks of 1 x 2, one stride each
    "study": {"name": "tiny_basin", "kind": "basin", "robot": "compass_gait"},
    "fixed": {"slope": 0.05236, "swing_rate": -0.37737},
    "axes": {"stance_angle": {"start": 0.2, "stop": 0.25, "num": 2, "chunk": 1},
             "stance_rate": {"start": -1.2, "stop": -1.0, "num": 2, "chunk": 2}},
    "compute": {"strides": 1},
}


def _titles(ds, tmp_path, monkeypatch) -> str:
    shown = []
    close = study_plots._pyplot().close
    monkeypatch.setattr(study_plots._pyplot(), "close", lambda fig: shown.append(fig) or close(fig))
    study_plots.plot_study(ds, tmp_path / "study.png")
    fig = shown[0]
    return fig._suptitle.get_text() if fig._suptitle is not None else ""


def test_an_unfinished_store_is_titled_incomplete_and_a_finished_one_is_not(tmp_path, monkeypatch):
    study = Study.from_dict(TINY)
    Store(study, tmp_path / "empty.zarr")  # what a run killed before its first chunk leaves
    title = _titles(open_result(tmp_path / "empty.zarr"), tmp_path, monkeypatch)
    assert "incomplete study: 0 of 2 chunks computed" in title and "rerun" in title
    run_study(study, tmp_path / "full.zarr", scheduler="serial")
    assert _titles(open_result(tmp_path / "full.zarr"), tmp_path, monkeypatch) == ""


DROP = {  # solo12 at rest and at 0.1 m/s, from 5 cm: each lands (its strike applied), each losing its own energy
    "study": {"name": "tiny_drop", "kind": "drop", "robot": "solo12"},
    "fixed": {"height": 0.05},
    "axes": {"tilt": {"start": 0.0, "stop": 0.0, "num": 1, "chunk": 1},
             "velocity": {"start": 0.0, "stop": 0.1, "num": 2, "chunk": 2}},
    "compute": {"t_final": 0.15},
}


def _energy_panel(ds, tmp_path, monkeypatch):
    figures = []
    close = study_plots._pyplot().close
    monkeypatch.setattr(study_plots._pyplot(), "close", lambda fig: figures.append(fig) or close(fig))
    study_plots.plot_study(ds, tmp_path / "drop.png")
    energy = figures[0].axes[1]  # stood, energy_lost, then their colorbars
    from matplotlib.collections import QuadMesh

    return energy, np.ma.masked_invalid(next(c for c in energy.collections if isinstance(c, QuadMesh)).get_array())


def test_a_drop_that_applied_no_strike_has_no_energy_number(tmp_path, monkeypatch):
    """0 J would read as a free landing: a run that applied no strike (here: it ends before the feet land) has
    its energy cell blank and marked; the runs that land show their losses."""
    landing = Study.from_dict(DROP)
    run_study(landing, tmp_path / "drop.zarr", scheduler="serial")
    ds = open_result(tmp_path / "drop.zarr")
    assert ds["strikes"].values.min() >= 1 and (ds["energy_lost"].values > 0).all()
    energy, shown = _energy_panel(ds, tmp_path, monkeypatch)
    assert not np.ma.getmaskarray(shown).any() and not energy.texts
    np.testing.assert_allclose(np.asarray(shown).ravel(), ds["energy_lost"].values.T.ravel())

    early = Study.from_dict({**DROP, "study": {**DROP["study"], "name": "early_drop"}, "fixed": {"height": 0.3},
                             "compute": {"t_final": 0.1}})  # a 30 cm fall takes 0.25 s
    run_study(early, tmp_path / "early.zarr", scheduler="serial")
    ds = open_result(tmp_path / "early.zarr")
    assert ds["strikes"].values.tolist() == [[0, 0]] and (ds["energy_lost"].values == 0.0).all()
    energy, shown = _energy_panel(ds, tmp_path, monkeypatch)
    assert np.ma.getmaskarray(shown).all()
    assert [t.get_text() for t in energy.texts] == ["-", "-"] and "no strike applied" in energy.get_title()
