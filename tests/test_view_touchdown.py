"""The touchdown plot: one time axis for its four panels, impulses from zero, energies at their instants."""

from __future__ import annotations

import numpy as np
import pytest

import bundleimpact as bi
from bundleimpact.legged.touchdown import Touchdown, TouchdownReport
from bundleimpact.view import touchdown as view_touchdown

pytest.importorskip("matplotlib")


def _row(time: float, impulses: dict[str, float], energy: float) -> Touchdown:
    zero = np.zeros(3)
    return Touchdown(time=time, kind="strike", feet=tuple(impulses),
                     impulses={f: np.array([0.0, 0.0, z]) for f, z in impulses.items()}, energy_lost=energy,
                     momentum_jump=zero, connection_jump=zero, wrench=np.zeros(6), predicted_momentum_jump=zero,
                     momentum_residual=0.0, verdicts={}, predicted="changed", prediction_residual=1.0)


@pytest.mark.parametrize("times", [[0.10096], [0.1, 0.4, 0.45]], ids=["one-strike", "three-strikes"])
def test_panels_share_time_and_impulses_start_at_zero(tmp_path, monkeypatch, times):
    feet = {"FL": 0.0534675, "FR": 0.0534675, "HL": 0.0534557, "HR": 0.0534557}  # solo12's landing, to 1e-5
    report = TouchdownReport(robot="solo12", group=("x", "y", "yaw"), status="finished",
                             rows=tuple(_row(t, feet, 0.106) for t in times))
    figures = []
    save = view_touchdown._save
    monkeypatch.setattr(view_touchdown, "_save", lambda fig, path: figures.append(fig) or save(fig, path))
    png = bi.view.plot_touchdowns(report, tmp_path / "td.png")
    assert png.stat().st_size > 10_000
    axes = figures[0].axes
    limits = {ax.get_xlim() for ax in axes}
    assert len(limits) == 1, limits  # the energy panel's bar once set its own axis
    lo, hi = limits.pop()
    assert lo < min(times) and max(times) < hi
    bottom, top = axes[0].get_ylim()
    assert bottom == 0.0 and top > max(feet.values())
    assert not axes[1].patches  # no bars: stems, which have no width to be read as a duration
