"""The gait family's picture names the family each bifurcation lies on (a period-2 family doubles too)."""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.gait.continuation import Bifurcation, GaitFamily
from bundleimpact.view import plots

pytest.importorskip("matplotlib")


def test_each_bifurcation_is_labelled_with_its_family(tmp_path, monkeypatch):
    slopes = np.radians([4.0, 4.39, 4.6, 4.914])
    branch = np.array([1, 1, 2, 2])
    periods = np.array([[0.75, np.nan], [0.753, np.nan], [0.73, 0.78], [0.70, 0.80]])
    mult = np.array([[0.9, 0.1, 0.0], [1.0, 0.1, 0.0], [0.5, 0.1, 0.0], [1.0, 0.1, 0.0]])
    doublings = tuple(Bifurcation("period-doubling", float(slopes[i]), int(branch[i]), np.zeros(4), mult[i])
                      for i in (1, 3))
    family = GaitFamily(robot="compass_gait", parameter="slope", values=slopes, points=np.zeros((4, 4)),
                        multipliers=mult, branch=branch, step_periods=periods, step_lengths=periods,
                        energy_losses=periods, mass=np.full(4, 20.0), gravity=9.81, slope=slopes,
                        bifurcations=doublings, message="reached the stop")
    figures = []
    save = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or save(fig, path))
    assert bi.view.plot_gait_family(family, tmp_path / "family.png").stat().st_size > 10_000
    labels = [t.get_text() for t in figures[0].axes[0].texts]
    assert labels == ["period-doubling of period 1, 4.39 deg", "period-doubling of period 2, 4.914 deg"], labels
