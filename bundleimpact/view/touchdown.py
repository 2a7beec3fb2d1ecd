"""The touchdown report over time, as a PNG (matplotlib's Agg canvas, like `bundleimpact.view.plots`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bundleimpact.legged.touchdown import TouchdownReport
from bundleimpact.view.plots import PathLike, _check, _figure, _save, _target

__all__ = ["plot_touchdowns"]


def plot_touchdowns(report: TouchdownReport, path: PathLike) -> Path:
    """Plot every strike and lift-off of ``report`` against time [s], in four panels.

    Panels: the normal (z) impulse of each foot [N s]; the kinetic energy lost [J]; the momentum map's
    jump per group direction, with the jump the impulses' wrench predicts (crosses); the connection's
    jump |dA| with the prediction residual of the paper's verdicts (see `bundleimpact.legged.touchdown`).
    Strikes are solid vertical lines, lift-offs dashed.

    Args:
        report: The `TouchdownReport`.
        path: The PNG to write (its folder must exist), atomically.

    Returns:
        The path written.

    Raises:
        InvalidInputError: not a report, a path that cannot be written, or no matplotlib.
    """
    _check(report, TouchdownReport, "report")
    path = _target(path)
    fig, axes = _figure(4, 1, (9.5, 9.0))
    strikes = [r for r in report.rows if r.kind == "strike"]
    feet = sorted({f for r in strikes for f in r.impulses})
    for f in feet:
        t = [r.time for r in strikes if f in r.impulses]
        axes[0].plot(t, [r.impulses[f][2] for r in strikes if f in r.impulses], "o", ms=4, label=f)
    normal = [r.impulses[f][2] for r in strikes for f in r.impulses]
    if normal and min(normal) >= 0.0:  # from 0: four equal feet are not spread over the axis by their rounding
        axes[0].set_ylim(0.0, 1.1 * max(max(normal), 1e-300))
    axes[0].set_ylabel("normal impulse [N s]")
    t = np.array([r.time for r in strikes])
    energy = [r.energy_lost for r in strikes]
    axes[1].vlines(t, 0.0, energy, lw=2)  # stems at the instants (a bar's width would read as a duration)
    axes[1].plot(t, energy, "o", ms=4, color="C0")
    axes[1].set_ylabel("kinetic energy lost [J]")
    for k, name in enumerate(report.group):
        line = axes[2].plot(t, [r.momentum_jump[k] for r in strikes], "o", ms=4, label=f"dJ {name}")[0]
        axes[2].plot(t, [r.predicted_momentum_jump[k] for r in strikes], "x", ms=6, color=line.get_color())
    axes[2].set_ylabel("momentum jump (o), wrench (x)")
    axes[3].semilogy(t, [max(float(np.linalg.norm(r.connection_jump)), 1e-17) for r in strikes], "o", ms=4,
                     label="|dA|")
    axes[3].semilogy(t, [max(r.prediction_residual, 1e-17) for r in strikes], "x", ms=6, label="residual vs verdict")
    axes[3].set_ylabel("connection jump")
    axes[3].set_xlabel("t [s]")
    times = [r.time for r in report.rows]
    lo, hi = (min(times), max(times)) if times else (0.0, 1.0)
    pad = max(0.05 * (hi - lo), 0.005)
    for ax in axes:
        ax.set_xlim(lo - pad, hi + pad)  # one time axis for the four panels
        for r in report.rows:
            ax.axvline(r.time, color="0.6", lw=0.5, ls="-" if r.kind == "strike" else "--", zorder=0)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    plural = "" if len(strikes) == 1 else "s"
    axes[0].set_title(f"{report.robot}: {len(strikes)} strike{plural}, group ({', '.join(report.group)})")
    return _save(fig, path)
