"""Pictures of study results: a basin of attraction, a gait atlas, and a study's picture by kind (``plot`` extra)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bundleimpact.hybrid.results import Status
from bundleimpact.studies.spec import StudyError


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise StudyError("plots need matplotlib: pip install 'bundleimpact[plot]'") from None
    return plt


def _grid(ds: Any, kind: str, x: str, y: str, extra: dict[str, int]) -> dict[str, Any]:
    """The 2-D slice (x, y) of a study dataset of ``kind``; other axes at the indices in ``extra`` (default 0)."""
    study = ds.attrs.get("study", {})
    if study.get("study", {}).get("kind") != kind:
        raise StudyError(f"this plot needs a study of kind {kind!r}, got {study.get('study', {}).get('kind')!r}")
    for name in (x, y):
        if name not in ds.dims:
            raise StudyError(f"the {kind} plot needs {name!r} as an axis of the study; axes: {', '.join(ds.dims)}")
    others = {d: extra.get(d, 0) for d in study["axes"] if d not in (x, y)}
    return {"sel": others, "fixed": dict(study.get("fixed", {})), "study": study}


def plot_basin(ds: Any, *, ax: Any = None, at: dict[str, int] | None = None) -> Any:
    """The basin of attraction: strides before falling over (stance angle, stance rate), the stride cap where the
    walker did not fall, the cells that converged to the gait outlined in white.

    Args:
        ds: A basin study's dataset (`bundleimpact.studies.open_result`).
        ax: Axes to draw in (a new figure by default).
        at: Index along each other axis (e.g. ``{"slope": 2}``); 0 by default.

    Returns:
        The matplotlib Axes.
    """
    plt = _pyplot()
    g = _grid(ds, "basin", "stance_angle", "stance_rate", at or {})
    sub = ds[["strides", "outcome"]].isel(g["sel"]).transpose("stance_rate", "stance_angle")
    cap = g["study"]["compute"]["strides"]
    outcome = np.asarray(sub["outcome"].values)
    strides = np.where(outcome == 0, np.asarray(sub["strides"].values, dtype=float), float(cap))
    strides[outcome < 0] = np.nan  # not computed yet
    ax = ax or plt.subplots(figsize=(6, 4.5))[1]
    x, y = np.asarray(sub["stance_angle"]), np.asarray(sub["stance_rate"])
    mesh = ax.pcolormesh(x, y, strides, shading="nearest", cmap="viridis",
                         vmin=0, vmax=cap)
    if (outcome == 1).any() and len(x) > 1 and len(y) > 1:
        ax.contour(x, y, (outcome == 1).astype(float), levels=[0.5], colors="w", linewidths=1.5)
    ax.figure.colorbar(mesh, ax=ax, label=f"strides before falling ({cap}: did not fall)")
    slope = float(sub["slope"]) if "slope" in sub.coords else g["fixed"].get("slope", math.nan)
    ax.set(xlabel="stance angle [rad]", ylabel="stance rate [rad/s]",
           title=f"{g['study']['study']['robot']} basin of attraction, slope {math.degrees(slope):.2f} deg")
    return ax


def plot_atlas(ds: Any, *, ax: Any = None, output: str = "period") -> Any:
    """The gait atlas: an output (``period``, ``step_length``, ``speed``, ``max_multiplier``) over slope x mass ratio,
    unstable gaits hatched.

    Returns:
        The matplotlib Axes.
    """
    plt = _pyplot()
    g = _grid(ds, "atlas", "slope", "mass_ratio", {})
    if output not in ("period", "step_length", "speed", "max_multiplier"):
        raise StudyError(f"output must be one of period, step_length, speed, max_multiplier, got {output!r}")
    sub = ds[[output, "max_multiplier"]].isel(g["sel"]).transpose("mass_ratio", "slope")
    values = np.asarray(sub[output].values, dtype=float)
    ax = ax or plt.subplots(figsize=(6, 4.5))[1]
    x, y = np.degrees(np.asarray(sub["slope"])), np.asarray(sub["mass_ratio"])
    mesh = ax.pcolormesh(x, y, values, shading="nearest", cmap="magma")
    unstable = np.asarray(sub["max_multiplier"].values, dtype=float) >= 1.0
    if unstable.any():
        ax.contourf(x, y, unstable.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
    ax.figure.colorbar(mesh, ax=ax, label=ds[output].attrs.get("description", output))
    what = {"period": "step period", "step_length": "step length", "speed": "speed",
            "max_multiplier": "largest |multiplier|"}[output]  # short: three panels share a row
    ax.set(xlabel="slope [deg]", ylabel="hip-to-leg mass ratio",
           title=f"{g['study']['study']['robot']}: {what} (hatched: unstable)")
    return ax


STATUS_LETTERS = {Status.FINISHED: "F", Status.IMPACT_CAP: "I", Status.STEP_CAP: "C", Status.ZENO: "Z",
                  Status.GRAZING: "G", Status.FAILURE: "X", Status.SLIPPING: "S"}
"""The letter `plot_drop` writes in each cell for how its run ended (one per `Status`)."""


def plot_drop(ds: Any, *, ax: Any = None, output: str = "stood") -> Any:
    """A drop study over tilt x velocity: ``stood`` (and how each run ended, as letters), or a number
    (``energy_lost``, ``strikes``, ``lift_offs``, ``first_strike``, ``base_height``).

    Returns:
        The matplotlib Axes.
    """
    plt = _pyplot()
    g = _grid(ds, "drop", "tilt", "velocity", {})
    numbers = ("energy_lost", "strikes", "lift_offs", "first_strike", "base_height", "end_time")
    if output not in ("stood", *numbers):
        raise StudyError(f"output must be one of stood, {', '.join(numbers)}, got {output!r}")
    sub = ds[[output, "status", "strikes"]].isel(g["sel"]).transpose("velocity", "tilt")
    values = np.asarray(sub[output].values, dtype=float)
    values[np.asarray(sub["status"].values) < 0] = np.nan  # not computed yet
    unstruck = (np.asarray(sub["strikes"].values) == 0) & (np.asarray(sub["status"].values) >= 0)
    if output in ("energy_lost", "first_strike"):  # a run that applied no strike: no number
        values[unstruck] = np.nan
    ax = ax or plt.subplots(figsize=(6, 4.5))[1]
    x, y = np.degrees(np.asarray(sub["tilt"])), np.asarray(sub["velocity"])
    cmap, lim = ("RdYlGn", {"vmin": 0, "vmax": 1}) if output == "stood" else ("viridis", {})
    mesh = ax.pcolormesh(x, y, values, shading="nearest", cmap=cmap, **lim)
    if output == "stood":
        statuses = list(Status)
        codes = np.asarray(sub["status"].values)
        for (j, i), code in np.ndenumerate(codes):
            if code >= 0:
                ax.text(x[i], y[j], STATUS_LETTERS[statuses[code]], ha="center", va="center", fontsize=8)
        seen = ", ".join(f"{STATUS_LETTERS[statuses[c]]} {statuses[c].value}" for c in sorted(set(codes.flat))
                         if c >= 0)
        ax.set_title(f"{g['study']['study']['robot']} drop: stood (green)\nhow each run ended: {seen}", fontsize=10)
    else:
        ax.set_title(f"{g['study']['study']['robot']} drop: {output}")
        if output in ("energy_lost", "first_strike") and unstruck.any():
            for j, i in zip(*np.nonzero(unstruck), strict=True):
                ax.text(x[i], y[j], "-", ha="center", va="center", fontsize=10)
            ax.set_title(f"{g['study']['study']['robot']} drop: {output}\n-: no strike applied (stopped at its "
                         "first, or ended before landing)", fontsize=10)
    label = "stood at t_final (1) or not (0)" if output == "stood" else ds[output].attrs.get("description", output)
    ax.figure.colorbar(mesh, ax=ax, label=label)
    ax.set(xlabel="initial roll of the base [deg]", ylabel="initial forward speed [m/s]")
    return ax


ATLAS_PANELS = ("period", "step_length", "max_multiplier")
"""The outputs `plot_study` draws side by side for an atlas."""


def plot_study(ds: Any, path: Any) -> Any:
    """The picture of a study by its kind, written atomically as a PNG: a basin panel per slope, the atlas's
    period, step length and largest multiplier side by side, or a drop's stood map and energy lost. A store
    whose run was interrupted is drawn with what it holds, titled in red with the chunks computed.

    Args:
        ds: A study's dataset (`bundleimpact.studies.open_result`).
        path: The PNG to write (its folder must exist).

    Returns:
        The path written.

    Raises:
        StudyError: a dataset that is not a study's, or no matplotlib.
        InvalidInputError: a bad path.
    """
    from bundleimpact._files import output_path, write_atomically

    target = output_path(path, "plot path")
    kind = ds.attrs.get("study", {}).get("study", {}).get("kind") if hasattr(ds, "attrs") else None
    if kind not in ("basin", "atlas", "drop"):
        raise StudyError(f"plot_study draws basin, atlas and drop studies, got a dataset of kind {kind!r}")
    plt = _pyplot()
    panels = {"basin": len(ds["slope"]) if "slope" in ds.dims else 1, "atlas": len(ATLAS_PANELS), "drop": 2}[kind]
    fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4.5), squeeze=False)
    try:
        for i, ax in enumerate(axes[0]):
            if kind == "basin":
                plot_basin(ds, ax=ax, at={"slope": i})
            elif kind == "drop":
                plot_drop(ds, ax=ax, output=("stood", "energy_lost")[i])
            else:
                plot_atlas(ds, ax=ax, output=ATLAS_PANELS[i])
        done = np.asarray(ds["chunk_done"].values) if "chunk_done" in ds else None
        if done is not None and not done.all():  # an interrupted run: its blank cells are not results
            fig.suptitle(f"incomplete study: {int(np.count_nonzero(done))} of {done.size} chunks computed (blank "
                         "cells: not computed yet); rerun the study to finish it", color="tab:red", fontsize=11)
        fig.tight_layout()
        return write_atomically(target, lambda fh: fig.savefig(fh, format="png", dpi=120))
    finally:
        plt.close(fig)
