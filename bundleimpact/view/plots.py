r"""Pictures of runs, gaits and connections, saved as PNG (needs the ``plot`` extra: matplotlib).

matplotlib is imported only inside these functions and only its Agg canvas is used: no pyplot, no
windows, the caller's backend untouched. Each PNG is written atomically (a temporary file in the same
folder, then ``os.replace``) and its path returned; a missing folder is an `InvalidInputError`.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact._curvature import _field, _shape
from bundleimpact._fiber import Split
from bundleimpact._files import output_path, write_atomically
from bundleimpact._inputs import count, positive, vector
from bundleimpact.bundle import Bundle
from bundleimpact.errors import InvalidInputError
from bundleimpact.gait.cycles import GaitSweep, LimitCycle
from bundleimpact.hybrid.simulate import SimulationResult
from bundleimpact.robot import Robot

PathLike = str | os.PathLike

# Drawing thresholds (what is shown, never what is computed):
_FLAT = 1e-6
"""A curve whose spread is below this fraction of its size is drawn flat (a conserved quantity, not its noise)."""
_FLAT_PAD = 1e-3
"""Half-height of a flat panel, as a fraction of the value's size."""
_TINY = 1e-9
"""Size floor of a flat panel's value, so that a zero curve still gets a visible band."""
_SAME_INSTANT = 1e-12
"""Samples closer than this [s] to an event are the event's own (drawn from its logged states)."""
_FLAT_CURVATURE = 1e-8
"""A curvature field below this fraction of the connection's size is drawn white (zero), not as noise."""


def _figure(rows: int, cols: int, size: tuple[float, float]) -> tuple[Any, list[Any]]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise InvalidInputError("plotting needs matplotlib: pip install bundleimpact[plot]") from exc
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, list(fig.subplots(rows, cols, squeeze=False).ravel())


def _target(path: PathLike) -> Path:
    return output_path(path)


def _save(fig: Any, path: Path) -> Path:
    return write_atomically(path, lambda fh: fig.savefig(fh, format="png", dpi=110, bbox_inches="tight"))


def _check(value: Any, kind: type, what: str) -> None:
    if not isinstance(value, kind):
        raise InvalidInputError(f"{what} must be a {kind.__name__}, got {type(value).__name__}")


def _unit(model: pin.Model, jid: int) -> str:
    return "m" if model.joints[jid].shortname().removeprefix("JointModel").startswith("P") else "rad"


def _coordinates(robot: Robot, Q: np.ndarray) -> tuple[list[str], np.ndarray, list[str]]:
    """(position labels, positions (N, n), velocity labels): unwrapped angles, a root's orientation as rpy."""
    model, labels, cols, vlabels = robot.model, [], [], []
    for jid in range(1, model.njoints):
        j, name = model.joints[jid], model.names[jid]
        iq, nq, nv = j.idx_q, j.nq, j.nv
        pre = "base " if jid == 1 and robot.root != "fixed" else f"{name} "
        if nv == 1 and nq <= 2:  # 1-DoF; a continuous joint is (cos, sin)
            labels.append(name)
            vlabels.append(name)
            cols.append(Q[:, iq] if nq == 1 else np.unwrap(np.arctan2(Q[:, iq + 1], Q[:, iq])))
        elif (nq, nv) == (4, 3) and jid == 1 and robot.root == "planar":  # (x, y, cos, sin)
            labels += [pre + "x", pre + "y", pre + "yaw"]
            cols += [Q[:, iq], Q[:, iq + 1], np.unwrap(np.arctan2(Q[:, iq + 3], Q[:, iq + 2]))]
            vlabels += [pre + c for c in ("vx", "vy", "wz")]
        elif (nq, nv) in ((7, 6), (4, 3)):  # free-flyer or spherical: (position,) quaternion xyzw
            quat = Q[:, iq + nq - 4:iq + nq]
            rpy = np.array([pin.rpy.matrixToRpy(pin.Quaternion(x).normalized().toRotationMatrix()) for x in quat])
            labels += [pre + c for c in ("x", "y", "z")[: nq - 4] + ("roll", "pitch", "yaw")]
            cols += [Q[:, iq + i] for i in range(nq - 4)] + list(np.unwrap(rpy, axis=0).T)
            vlabels += [pre + c for c in ("vx", "vy", "vz")[: nv - 3] + ("wx", "wy", "wz")]
        else:
            labels, cols = labels + [f"{name}[{i}]" for i in range(nq)], cols + [Q[:, iq + i] for i in range(nq)]
            vlabels += [f"{name}.v{i}" for i in range(nv)]
    return labels, np.array(cols).T, vlabels


def _lines(ax: Any, t: np.ndarray, Y: np.ndarray, labels: Sequence[str], ylabel: str, spread: bool = False) -> None:
    """Plot the columns of Y; with ``spread``, label each with its peak-to-peak and keep a flat panel flat."""
    for i in range(Y.shape[1]):
        label = labels[i] + (f" (spread {np.ptp(Y[:, i]):.1e})" if spread else "")
        ax.plot(t, Y[:, i], lw=1.2, ls=("-", "--", ":")[i // 10 % 3], label=label)
    lo, hi = float(Y.min()), float(Y.max())
    if hi - lo < _FLAT * max(abs(lo), abs(hi), _TINY):  # conserved: show it flat, not its rounding noise
        pad = _FLAT_PAD * max(abs(lo), abs(hi), _TINY)
        ax.set_ylim(lo - pad, hi + pad)
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if 0 < Y.shape[1] <= 12:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))


def plot_run(result: SimulationResult, path: PathLike, *, bundle: Bundle | None = None, rate: float = 200.0) -> Path:
    """Plot a hybrid run against time [s]: q, v, mechanical energy [J], and a bundle's J(q, v) and A(q)v.

    Samples ``result.resample(rate)`` plus each event's state before (v-) and after (v+), so jumps are
    vertical. Continuous joints are unwrapped angles, a free-flyer root base x, y, z [m] and roll, pitch,
    yaw [rad] (velocity in the base frame). Impacts are solid vertical lines, lift-offs dashed.

    Args:
        result: The run from `bundleimpact.hybrid.simulate`.
        path: The PNG to write.
        bundle: A `Bundle` of the same robot, for its momentum map and connection.
        rate: Samples per second [1/s] (raised to give at least 400 samples).

    Raises:
        InvalidInputError: a path that cannot be written (missing or unwritable folder, a folder), a rate
            that is not a positive number, a bundle of another robot, or no matplotlib.
    """
    _check(result, SimulationResult, "result")
    rate = positive(rate, "rate (samples per second)")
    if bundle is not None:
        _check(bundle, Bundle, "bundle")
    path, robot = _target(path), result.robot
    if len(result.t) == 0:
        raise InvalidInputError("plot_run needs a result with at least one sample")
    if bundle is not None and bundle.robot is not robot:
        raise InvalidInputError("the bundle belongs to another robot than the run")
    times, Q, V = result.resample(max(rate, 400.0 / max(result.t_final - result.t[0], 1e-300)))
    ev_t = np.array([ev.time for ev in result.events])
    keep = np.abs(times[:, None] - ev_t[None, :]).min(axis=1, initial=np.inf) > _SAME_INSTANT
    t, qs, vs, rank = list(times[keep]), list(Q[keep]), list(V[keep]), [1] * int(keep.sum())
    for ev in result.events:
        t, qs, vs, rank = t + [ev.time] * 2, qs + [ev.q] * 2, vs + [ev.v_minus, ev.v_plus], rank + [0, 2]
    order = np.lexsort((rank, t))
    T, Q, V = np.asarray(t)[order], np.asarray(qs)[order], np.asarray(vs)[order]
    data = robot.model.createData()
    energy = [[pin.computeMechanicalEnergy(robot.model, data, q, v)] for q, v in zip(Q, V, strict=True)]
    qlabels, qvals, vlabels = _coordinates(robot, Q)
    fig, axes = _figure(3 if bundle is None else 5, 1, (9.5, 6.9 if bundle is None else 11.1))
    _lines(axes[0], T, qvals, qlabels, "q [m, rad]")
    _lines(axes[1], T, V, vlabels, "v [m/s, rad/s]")
    _lines(axes[2], T, np.array(energy), ["T + V"], "energy [J]", spread=True)
    if bundle is not None:
        names = bundle.group.names
        J = np.array([bundle.momentum(q, v) for q, v in zip(Q, V, strict=True)])
        A = np.array([bundle.connection(q, v) for q, v in zip(Q, V, strict=True)])
        _lines(axes[3], T, J, [f"J_{c}" for c in names], "momentum map J", spread=True)
        _lines(axes[4], T, A, [f"(Av)_{c}" for c in names], "connection A(q)v", spread=True)
    pad = 0.01 * (T[-1] - T[0]) or 1e-3
    for ax in axes:
        for ev in result.events:
            ax.axvline(ev.time, color="0.35", lw=0.8, ls="-" if ev.kind == "impact" else "--", zorder=0)
        ax.set_xlim(T[0] - pad, T[-1] + pad)
        ax.tick_params(labelbottom=ax is axes[-1])
    axes[-1].set_xlabel("time [s]")
    n = len(result.impacts)
    axes[0].set_title(f"{robot.name}: impacts {n} (solid lines), lift-offs {len(result.events) - n} (dashed), "
                      f"status {result.status}")
    return _save(fig, path)


def plot_limit_cycle(cycle: LimitCycle, path: PathLike) -> Path:
    """Plot a gait in phase space: each shape angle [rad] against its rate [rad/s] over one step.

    The flow runs from the fixed point x* (the run's start, the lift of ``cycle.fixed_point``) to the
    pre-impact state; the strike with its relabelling (leg swap, spoke turn) is the dashed segment back.

    Args:
        cycle: From `bundleimpact.find_limit_cycle`.
        path: The PNG to write.

    Raises:
        InvalidInputError: not a LimitCycle, a path that cannot be written, or no matplotlib.
    """
    _check(cycle, LimitCycle, "cycle")
    path, run = _target(path), cycle.run
    model = run.robot.model
    joints = [j for j in range(1, model.njoints) if model.names[j] not in ("x", "z") and model.joints[j].nv == 1]
    strike = run.impacts[-1]
    times, Q, V = run.resample(400.0)
    keep = times < strike.time - _SAME_INSTANT
    Q, V = np.vstack([Q[keep], strike.q]), np.vstack([V[keep], strike.v_minus])
    labels, qvals, _ = _coordinates(run.robot, Q)
    fig, axes = _figure(1, len(joints), (4.8 * len(joints), 4.8))
    for ax, jid in zip(axes, joints, strict=True):
        name = model.names[jid]
        th, w = qvals[:, labels.index(name)], V[:, model.joints[jid].idx_v]
        ax.plot(th, w, lw=1.5, label="flow (one step)")
        ax.plot([th[-1], th[0]], [w[-1], w[0]], "--", color="C3", lw=1.2, label="strike + relabelling")
        ax.plot(th[-1], w[-1], "o", color="C3", label="pre-impact")
        ax.plot(th[0], w[0], "s", color="k", label="fixed point x* (post-impact)")
        ax.set(xlabel=f"{name} [rad]", ylabel=f"d{name}/dt [rad/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{cycle.robot} on a {math.degrees(cycle.slope):.3g} deg slope\nperiod {cycle.period:.4f} s, "
                 f"max |Floquet multiplier| {np.abs(cycle.multipliers).max():.3f}", fontsize=11)
    return _save(fig, path)


def plot_bifurcation(sweep: GaitSweep, path: PathLike) -> Path:
    """Plot step period [s] against slope [deg], a dot per recorded step (the period-doubling diagram).

    Args:
        sweep: From `bundleimpact.slope_sweep`; its falls are red crosses on the lowest period.
        path: The PNG to write.

    Raises:
        InvalidInputError: not a GaitSweep, a path that cannot be written, or no matplotlib.
    """
    _check(sweep, GaitSweep, "sweep")
    path = _target(path)
    fig, (ax,) = _figure(1, 1, (7.0, 4.5))
    xs = np.concatenate([np.full(len(p), math.degrees(s)) for s, p in zip(sweep.slopes, sweep.periods, strict=True)]
                        + [np.zeros(0)])
    ys = np.concatenate([np.asarray(p, dtype=float) for p in sweep.periods] + [np.zeros(0)])
    ax.plot(xs, ys, ".", color="k", ms=5, label="recorded steps")
    if sweep.falls:
        ax.plot(np.degrees(sweep.falls), np.full(len(sweep.falls), ys.min(initial=1.0)), "x", color="C3", ms=9,
                label="fell")
    if len(xs):
        ax.set_xlim(xs.min() - max(0.05 * np.ptp(xs), 0.1), xs.max() + max(0.05 * np.ptp(xs), 0.1))
    ax.set(xlabel="slope [deg]", ylabel="step period [s]", title=f"{sweep.robot}: step periods against slope")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_connection_field(bundle: Bundle, path: PathLike, *, shape_joints: Sequence[str],
                          base_q: np.ndarray | None = None, row: int = 0, grid: int = 21,
                          span: float | Sequence[Sequence[float]] | None = None) -> Path:
    r"""Plot row ``row`` of the local connection over a 2-D shape space (arrows), its curvature underneath.

    Arrows: :math:`(A_1, A_2)` of `Bundle.local_connection_form` (horizontal motions have
    :math:`\xi_{row} = -A_1\dot r_1 - A_2\dot r_2`); colours: `bundleimpact.curvature` (exact).

    Args:
        bundle: A bundle with `Bundle.fiber_indices` (joint group, SE(3) / SE(2) on its root).
        path: The PNG to write.
        shape_joints: Two 1-DoF joints outside the fibre (r_1 across, r_2 up).
        base_q: Configuration (nq,) holding the other joints; default ``robot.q0``.
        row: Lie algebra component, as in ``bundle.group.names``.
        grid: Points per axis (>= 3).
        span: Half-width [rad or m] around base_q's values, or two (low, high) ranges; default pi/2.

    Raises:
        InvalidInputError: bad joints, row, grid, span or base_q, a path that cannot be written, or no
            matplotlib.
    """
    jids, vidx, cols = _shape(bundle, shape_joints, row)
    grid = count(grid, "grid (points per axis)", minimum=3)
    path, robot = _target(path), bundle.robot
    model = robot.model
    q0 = robot.check_q(robot.q0 if base_q is None else base_q).copy()
    nq = [model.joints[j].nq for j in jids]
    iq = [model.joints[j].idx_q for j in jids]
    centre = [q0[i] if n == 1 else math.atan2(q0[i + 1], q0[i]) for i, n in zip(iq, nq, strict=True)]
    ranges = _ranges(span, centre)
    r1, r2 = (np.linspace(a, b, grid) for a, b in ranges)
    out = np.empty((3, grid, grid))
    for m, y in enumerate(r2):
        for k, x in enumerate(r1):
            q = q0.copy()
            for i, n, r in zip(iq, nq, (x, y), strict=True):
                q[i:i + n] = [r] if n == 1 else [math.cos(r), math.sin(r)]
            out[:, m, k] = [f[row] for f in _field(bundle, q, vidx, cols)]  # exact curvature
    name, units = bundle.group.names[row], [_unit(model, j) for j in jids]
    lin = name in ("x", "y", "z") if bundle.group.base_basis.any() else _unit(model, robot.joint_id(name)) == "m"
    per = f"{units[0]}²" if units[0] == units[1] else f"{units[0]} {units[1]}"
    fig, (ax,) = _figure(1, 1, (7.0, 6.2))
    top = max(float(np.abs(out[2]).max()), _FLAT_CURVATURE * max(1.0, float(np.abs(out[:2]).max())))  # never noise
    mesh = ax.pcolormesh(r1, r2, out[2], shading="gouraud", cmap="RdBu_r", vmin=-top, vmax=top)
    fig.colorbar(mesh, ax=ax, label=rf"curvature $F_{{12}} = dA - [A_1, A_2]$ [{'m' if lin else 'rad'}/{per}]")
    ax.quiver(r1, r2, out[0], out[1], color="k", pivot="mid", width=0.003)
    ax.plot(*centre, "o", color="C2", ms=7, label="base_q")
    ax.set(xlabel=f"$r_1$ = {shape_joints[0]} [{units[0]}]", ylabel=f"$r_2$ = {shape_joints[1]} [{units[1]}]",
           xlim=ranges[0], ylim=ranges[1], aspect="equal" if units[0] == units[1] else "auto")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"{robot.name}, {bundle.group!r}\nrow {name!r} of $A_{{loc}}$ (arrows, "
                 r"$\xi = -A_{loc}\,\dot r$), curvature (colour)", fontsize=10)
    return _save(fig, path)


def _ranges(span: Any, centre: Sequence[float]) -> list[tuple[float, float]]:
    """The two (low, high) ranges of `plot_connection_field`'s ``span``, checked."""
    if span is None or isinstance(span, numbers.Real):
        w = math.pi / 2 if span is None else positive(span, "span (half-width)")
        return [(c - w, c + w) for c in centre]
    bad = f"span must be a positive half-width or two (low, high) ranges, got {span!r}"
    if isinstance(span, str) or not isinstance(span, Sequence | np.ndarray) or len(span) != 2:
        raise InvalidInputError(bad)
    ranges = [tuple(vector(s, 2, "a span range")) for s in span]
    if not all(a < b for a, b in ranges):
        raise InvalidInputError(bad)
    return [(float(a), float(b)) for a, b in ranges]


def _circle(bundle: Bundle, split: Split, q0: np.ndarray, jids: list[int], radius: float) -> Any:
    """t -> (r, r', r'') on [0, 1]: a counter-clockwise circle of ``radius`` through q0 in two 1-DoF joints.

    It starts at q0 and is centred at q0 - radius along the first joint (so every loop of a family shares q0).
    """
    model, w = bundle.robot.model, 2 * math.pi
    joints = [model.joints[j] for j in jids]

    def loop(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, s = math.cos(w * t), math.sin(w * t)
        dv, d, dd = np.zeros(model.nv), np.zeros(model.nv), np.zeros(model.nv)
        for jm, (x, dx, ddx) in zip(joints, ((radius * (c - 1), -radius * w * s, -radius * w * w * c),
                                            (radius * s, radius * w * c, -radius * w * w * s)), strict=True):
            dv[jm.idx_v], d[jm.idx_v], dd[jm.idx_v] = x, dx, ddx
        return pin.integrate(model, q0, dv)[split.sq], d[split.sv], dd[split.sv]

    return loop


def plot_holonomy(bundle: Bundle, path: PathLike, *, shape_joints: Sequence[str], base_q: np.ndarray | None = None,
                  radius: float = 0.5, loops: int = 8, steps: int = 128) -> Path:
    r"""Plot the holonomy of a family of circular shape loops against the area they enclose (the geometric phase).

    Circles of radii up to ``radius`` through ``base_q`` (`bundleimpact.holonomy` at zero momentum, every
    component of the fibre), with the small-loop slope :math:`-a\,F_{12}(q_0)` of `bundleimpact.curvature`
    dashed: the loops leave that line as the curvature varies over them.

    Args:
        bundle: A bundle with `Bundle.fiber_indices`.
        path: The PNG to write.
        shape_joints: Two distinct 1-DoF shape joints (r_1, r_2).
        base_q: The configuration every loop passes through; default ``robot.q0``.
        radius: Largest radius [rad or m].
        loops: Number of loops (>= 2), radii evenly spaced in (0, radius].
        steps: RKMK4 steps per loop.

    Raises:
        InvalidInputError: bad joints, base_q, radius, loops or steps, a path that cannot be written, or no
            matplotlib.
    """
    from bundleimpact._curvature import curvature
    from bundleimpact.reconstruction import holonomy

    jids, _, _ = _shape(bundle, shape_joints, 0)
    radius = positive(radius, "radius [rad or m]")
    loops = count(loops, "loops (number of circles)", minimum=2)
    steps = count(steps, "steps (RKMK4 steps per loop)")
    path, robot = _target(path), bundle.robot
    q0 = robot.check_q(robot.q0 if base_q is None else base_q).copy()
    split = Split.of(bundle)
    radii = radius * np.arange(1, loops + 1) / loops
    hol = np.array([holonomy(bundle, _circle(bundle, split, q0, jids, r), period=1.0, steps=steps) for r in radii])
    area = math.pi * radii**2
    F = curvature(bundle, q0, *shape_joints)  # holonomy / area -> -F(q0) as the circles shrink onto q0
    fig, (ax,) = _figure(1, 1, (7.0, 4.8))
    for k, name in enumerate(bundle.group.names):
        line, = ax.plot(area, hol[:, k], "o-", ms=4, label=name)
        ax.plot([0.0, area[-1]], [0.0, -area[-1] * F[k]], "--", color=line.get_color(), lw=1)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set(xlabel=f"area enclosed in ({shape_joints[0]}, {shape_joints[1]})",
           ylabel="holonomy log(g(0)^-1 g(T)) (body)",
           title=f"{robot.name}, {bundle.group!r}: holonomy of circles through base_q\n"
                 "(dashed: -area x curvature at base_q)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return _save(fig, path)


def plot_gait_family(family: Any, path: PathLike) -> Path:
    """The bifurcation diagram of a continued family: step periods and the largest |multiplier| against the
    parameter, stable points solid, unstable ones hollow, period-2 points in a second colour, bifurcations marked.

    Args:
        family: From `bundleimpact.gait.continue_gait`.
        path: The PNG to write.

    Raises:
        InvalidInputError: not a GaitFamily, a path that cannot be written, or no matplotlib.
    """
    from bundleimpact.gait.continuation import GaitFamily

    _check(family, GaitFamily, "family")
    path = _target(path)
    fig, (top, bottom) = _figure(2, 1, (7.0, 6.5))
    deg = family.parameter == "slope"
    x = np.degrees(family.values) if deg else family.values
    stable = family.stable
    for k, color in ((1, "k"), (2, "C0")):
        on = family.branch == k
        for j in range(k):
            for mask, face in ((on & stable, color), (on & ~stable, "none")):
                top.plot(x[mask], family.step_periods[mask, j], "o", ms=4, mec=color, mfc=face,
                         label=f"period {k}{'' if face == 'none' else ', stable'}" if j == 0 else None)
        bottom.plot(x[on], np.abs(family.multipliers[on]).max(axis=1), "o-" if k == 1 else "s-", color=color,
                    ms=3, label=f"period-{k} family")
    for b in family.bifurcations:
        xb = math.degrees(b.parameter) if deg else b.parameter
        for ax in (top, bottom):
            ax.axvline(xb, color="C3", lw=0.8, ls="--")
        top.annotate(f"{b.kind} of period {b.branch}, {xb:.6g}{' deg' if deg else ''}", (xb, top.get_ylim()[1]),
                     fontsize=7, rotation=90, va="top", ha="right")  # which family: a period-2 one doubles too
    bottom.axhline(1.0, color="0.5", lw=0.8)
    label = f"{family.parameter} [deg]" if deg else family.parameter
    top.set(ylabel="step period [s]", title=f"{family.robot}: gait family against {family.parameter}")
    bottom.set(xlabel=label, ylabel="max |multiplier|")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, path)


def plot_gait_table(table: Any, path: PathLike) -> Path:
    """Period, speed, cost of transport and largest |multiplier| of a `GaitTable` against its parameter.

    Args:
        table: From `bundleimpact.gait.gait_table`.
        path: The PNG to write.

    Raises:
        InvalidInputError: not a GaitTable, a path that cannot be written, or no matplotlib.
    """
    from bundleimpact.gait.tables import GaitTable

    _check(table, GaitTable, "table")
    path = _target(path)
    fig, axes = _figure(2, 2, (9.0, 6.0))
    c = table.columns
    x = c["slope_deg"] if table.parameter == "slope" else c["parameter"]
    for ax, key, unit in zip(axes, ("period", "speed", "cost_of_transport", "max_multiplier"),
                             ("[s]", "[m/s]", "[-]", "[-]"), strict=True):
        for k, marker in ((1, "o"), (2, "s")):
            on = c["steps"] == k
            ax.plot(x[on], c[key][on], marker, ms=3, label=f"period {k}" if on.any() else None)
        ax.set(ylabel=f"{key.replace('_', ' ')} {unit}",
               xlabel="slope [deg]" if table.parameter == "slope" else table.parameter)
        ax.grid(alpha=0.3)
    axes[3].axhline(1.0, color="0.5", lw=0.8)
    axes[0].set_title(f"{table.robot}: gait table")
    axes[0].legend(fontsize=7)
    return _save(fig, path)
