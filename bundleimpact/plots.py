r"""Pictures of runs, gaits and connections, saved as PNG files (needs the ``plot`` extra: matplotlib).

matplotlib is imported only when a function here is called, and only its Agg
canvas is used (no pyplot, no windows, the caller's backend left alone). Every
function writes its PNG atomically (a temporary file in the same folder, then
``os.replace``) and returns the path.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact.bundle import Bundle
from bundleimpact.errors import InvalidInputError
from bundleimpact.robot import Robot
from bundleimpact.simulate import SimulationResult
from bundleimpact.walking import GaitSweep, LimitCycle

FD_STEP = 1e-5
"""Central-difference step [rad or m] of `connection_curvature`."""


# ---------------------------------------------------------------- plumbing
def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (8.0, 5.0)) -> tuple[Any, np.ndarray]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise InvalidInputError("plotting needs matplotlib: pip install bundleimpact[plot]") from exc
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())


def _target(path: str | os.PathLike) -> Path:
    path = Path(path)
    if not path.parent.is_dir():
        raise InvalidInputError(f"folder {str(path.parent)!r} does not exist: cannot write {path.name!r}")
    return path


def _save(fig: Any, path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=110)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path


def _coordinates(robot: Robot, Q: np.ndarray) -> tuple[list[str], np.ndarray, list[str]]:
    """(position labels, positions (N, n), velocity labels): angles unwrapped, root orientation as roll-pitch-yaw."""
    model, labels, cols, vlabels = robot.model, [], [], []
    for jid in range(1, model.njoints):
        j, name = model.joints[jid], model.names[jid]
        iq, nq, nv = j.idx_q, j.nq, j.nv
        pre = "base " if jid == 1 and robot.root != "fixed" else f"{name} "
        if nq == nv == 1:
            labels.append(name), cols.append(Q[:, iq]), vlabels.append(name)
        elif nq == 2 and nv == 1:  # continuous joint: (cos, sin)
            labels.append(name), cols.append(np.unwrap(np.arctan2(Q[:, iq + 1], Q[:, iq]))), vlabels.append(name)
        elif nq == 4 and nv == 3 and robot.root == "planar" and jid == 1:  # (x, y, cos, sin)
            labels += [pre + "x", pre + "y", pre + "yaw"]
            cols += [Q[:, iq], Q[:, iq + 1], np.unwrap(np.arctan2(Q[:, iq + 3], Q[:, iq + 2]))]
            vlabels += [pre + c for c in ("vx", "vy", "wz")]
        elif nq in (4, 7) and nv == nq - 1:  # spherical or free-flyer: (position,) quaternion xyzw
            if nq == 7:
                labels += [pre + c for c in "xyz"]
                cols += [Q[:, iq + i] for i in range(3)]
            rpy = np.array([pin.rpy.matrixToRpy(pin.Quaternion(x[iq + nq - 4:iq + nq]).toRotationMatrix()) for x in Q])
            labels += [pre + c for c in ("roll", "pitch", "yaw")]
            cols += list(np.unwrap(rpy, axis=0).T)
            vlabels += [pre + c for c in (("vx", "vy", "vz") if nq == 7 else ()) + ("wx", "wy", "wz")]
        else:
            labels += [f"{name}[{i}]" for i in range(nq)]
            cols += [Q[:, iq + i] for i in range(nq)]
            vlabels += [f"{name}.v[{i}]" for i in range(nv)]
    return labels, np.array(cols).T, vlabels


def _lines(ax: Any, t: np.ndarray, Y: np.ndarray, labels: Sequence[str], ylabel: str) -> None:
    for i in range(Y.shape[1]):
        ax.plot(t, Y[:, i], lw=1.2, label=labels[i] if i < len(labels) else None)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if 0 < Y.shape[1] <= 12:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))


# ------------------------------------------------------------------ public
def plot_run(result: SimulationResult, path: str | os.PathLike, *, bundle: Bundle | None = None,
             rate: float = 200.0) -> Path:
    """Plot a hybrid run: state, mechanical energy and (with a bundle) its momentum map and connection.

    Samples the dense output ``result.resample(rate)``, with each impact's state just
    before (v-) and after (v+) inserted so that jumps are drawn vertical. Continuous
    joints are shown as unwrapped angles, a free-flyer root as base x, y, z [m] and
    roll, pitch, yaw [rad], its velocity in the base frame. Impacts are marked by
    solid vertical lines, lift-offs by dashed ones.

    Args:
        result: The run (`bundleimpact.simulate`).
        path: The PNG to write; its folder must exist.
        bundle: A `Bundle` of the same robot: adds J(q, v) and A(q)v against time.
        rate: Samples per second [1/s] of the dense output.

    Returns:
        ``path`` as a `Path`.

    Raises:
        InvalidInputError: a missing folder, a bundle of another robot, or no matplotlib.
    """
    path, robot = _target(path), result.robot
    if bundle is not None and bundle.robot is not robot:
        raise InvalidInputError("the bundle belongs to another robot than the run")
    times, Q, V = result.resample(rate)
    keep = np.ones(len(times), dtype=bool)
    for ev in result.events:
        keep &= np.abs(times - ev.time) > 1e-12
    t = list(times[keep])
    qs, vs, rank = list(Q[keep]), list(V[keep]), [1] * len(t)
    for ev in result.events:
        t += [ev.time, ev.time]
        qs += [ev.q, ev.q]
        vs += [ev.v_minus, ev.v_plus]
        rank += [0, 2]
    order = np.lexsort((rank, t))
    t, Q, V = np.asarray(t)[order], np.asarray(qs)[order], np.asarray(vs)[order]
    data = robot.model.createData()
    energy = np.array([pin.computeMechanicalEnergy(robot.model, data, q, v) for q, v in zip(Q, V, strict=True)])
    qlabels, qvals, vlabels = _coordinates(robot, Q)
    fig, axes = _figure(5 if bundle is not None else 3, 1, size=(9.0, 10.0 if bundle is not None else 7.0))
    _lines(axes[0], t, qvals, qlabels, "q [m, rad]")
    _lines(axes[1], t, V, vlabels, "v [m/s, rad/s]")
    _lines(axes[2], t, energy[:, None], ["T + V"], "energy [J]")
    if bundle is not None:
        names = bundle.group.names
        J = np.array([bundle.momentum(q, v) for q, v in zip(Q, V, strict=True)])
        A = np.array([bundle.connection(q, v) for q, v in zip(Q, V, strict=True)])
        _lines(axes[3], t, J, [f"J_{n}" for n in names], "momentum map J")
        _lines(axes[4], t, A, [f"(Av)_{n}" for n in names], "connection A(q)v")
    for ax in axes:
        for ev in result.events:
            ax.axvline(ev.time, color="0.4", lw=0.8, ls="-" if ev.kind == "impact" else "--", zorder=0)
        ax.set_xlim(t[0], t[-1])
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("time [s]")
    n_imp = sum(e.kind == "impact" for e in result.events)
    axes[0].set_title(f"{robot.name}: {n_imp} impacts (solid), {len(result.events) - n_imp} lift-offs (dashed); "
                      f"{result.status}")
    return _save(fig, path)


def plot_limit_cycle(cycle: LimitCycle, path: str | os.PathLike) -> Path:
    """Plot a limit cycle in phase space: each shape angle [rad] against its rate [rad/s] over one step.

    The flow runs from the fixed point x* (post-strike, relabelled) to the pre-strike
    state; the strike with the relabelling (leg swap, spoke turn) is drawn as a
    straight dashed segment from the pre-impact point back to x*.

    Args:
        cycle: From `bundleimpact.find_limit_cycle`.
        path: The PNG to write; its folder must exist.

    Returns:
        ``path`` as a `Path`.
    """
    path, run = _target(path), cycle.run
    robot, model = run.robot, run.robot.model
    joints = [j for j in range(1, model.njoints) if model.names[j] not in ("x", "z") and model.joints[j].nv == 1]
    strike = run.impacts[-1]
    times, Q, V = run.resample(400.0)
    keep = times < strike.time - 1e-12
    Q, V = np.vstack([Q[keep], strike.q]), np.vstack([V[keep], strike.v_minus])
    labels, qvals, _ = _coordinates(robot, Q)
    fig, axes = _figure(1, len(joints), size=(5.0 * len(joints), 4.6))
    nqs = len(cycle.fixed_point) // 2
    for k, (ax, jid) in enumerate(zip(axes, joints, strict=True)):
        col = labels.index(model.names[jid])
        th, w = qvals[:, col], V[:, model.joints[jid].idx_v]
        x_th, x_w = cycle.fixed_point[k], cycle.fixed_point[nqs + k]
        ax.plot(th, w, lw=1.5, label="flow (one step)")
        ax.plot([th[-1], x_th], [w[-1], x_w], "--", color="C3", lw=1.2, label="strike + relabelling")
        ax.plot(th[-1], w[-1], "o", color="C3", label="pre-impact")
        ax.plot(x_th, x_w, "s", color="k", label="fixed point x* (post-impact)")
        ax.set_xlabel(f"{model.names[jid]} [rad]")
        ax.set_ylabel(f"d{model.names[jid]}/dt [rad/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{cycle.robot} limit cycle on a {math.degrees(cycle.slope):.3g} deg slope: period "
                 f"{cycle.period:.4f} s, max |multiplier| {np.abs(cycle.multipliers).max():.3f}")
    return _save(fig, path)


def plot_bifurcation(sweep: GaitSweep, path: str | os.PathLike) -> Path:
    """Plot step period [s] against slope [deg], a dot per recorded step (the period-doubling diagram).

    Args:
        sweep: From `bundleimpact.slope_sweep`; falls are marked by crosses on the slope axis.
        path: The PNG to write; its folder must exist.

    Returns:
        ``path`` as a `Path`.
    """
    path = _target(path)
    fig, (ax,) = _figure(1, 1, size=(7.0, 4.5))
    xs = np.concatenate([np.full(len(p), math.degrees(s)) for s, p in zip(sweep.slopes, sweep.periods, strict=True)])
    ys = np.concatenate([np.asarray(p, dtype=float) for p in sweep.periods]) if sweep.periods else np.zeros(0)
    ax.plot(xs, ys, ".", color="k", ms=4, label="recorded steps")
    if sweep.falls:
        ax.plot(np.degrees(sweep.falls), np.full(len(sweep.falls), ys.min() if len(ys) else 0.0), "x", color="C3",
                ms=8, label="fell")
        ax.legend(fontsize=8)
    if len(xs):
        pad = max(0.05 * np.ptp(xs), 0.1)
        ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_xlabel("slope [deg]")
    ax.set_ylabel("step period [s]")
    ax.set_title(f"{sweep.robot}: step periods against slope")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _shape(bundle: Bundle, shape_joints: Sequence[str]) -> tuple[list[int], list[int], list[int]]:
    """(joint ids, velocity indices, columns of A_loc) of two distinct 1-DoF shape joints."""
    if isinstance(shape_joints, str) or len(shape_joints) != 2 or shape_joints[0] == shape_joints[1]:
        raise InvalidInputError(f"shape_joints must name two distinct joints, got {shape_joints!r}")
    fiber, model = bundle.fiber_indices(), bundle.robot.model
    shape = [i for i in range(model.nv) if i not in fiber]
    jids = [bundle.robot.joint_id(n) for n in shape_joints]
    vidx = [model.joints[j].idx_v for j in jids]
    for n, j, i in zip(shape_joints, jids, vidx, strict=True):
        if model.joints[j].nv != 1 or i in fiber:
            raise InvalidInputError(f"{n!r} is not a 1-DoF shape joint of {bundle!r}")
    return jids, vidx, [shape.index(i) for i in vidx]


def _field(bundle: Bundle, q: np.ndarray, vidx: list[int], cols: list[int], h: float) -> tuple[np.ndarray, ...]:
    """(A_1, A_2, F_12), each (k,): the two shape columns of A_loc at q and the curvature there."""
    model, nv = bundle.robot.model, bundle.robot.model.nv

    def A(i: int, sign: float) -> np.ndarray:
        return bundle.local_connection_form(pin.integrate(model, q, sign * h * np.eye(nv)[vidx[i]]))

    A0 = bundle.local_connection_form(q)
    a1, a2 = A0[:, cols[0]], A0[:, cols[1]]
    F = (A(0, 1.0)[:, cols[1]] - A(0, -1.0)[:, cols[1]] - A(1, 1.0)[:, cols[0]] + A(1, -1.0)[:, cols[0]]) / (2 * h)
    if bundle.group.base_basis.any():  # SE(3) on a free-flyer or SE(2) on a planar root: non-abelian
        rows = list(range(6)) if bundle.dim == 6 else [0, 1, 5]
        e1, e2 = np.zeros(6), np.zeros(6)
        e1[rows], e2[rows] = a1, a2
        F = F - pin.Motion(e1).cross(pin.Motion(e2)).vector[rows]
    return a1, a2, F


def connection_curvature(bundle: Bundle, q: np.ndarray, shape_joints: Sequence[str], row: int = 0,
                         h: float = FD_STEP) -> float:
    r"""One component of the curvature of the local connection over a 2-D shape space.

    With the sign convention of `Bundle.local_connection_form` (horizontal motions
    have fibre velocity :math:`\xi = -A_{loc}\,\dot r`, a body twist for SE(2)/SE(3))
    and :math:`A_i` the column of :math:`A_{loc}` of shape joint i (k,),

    .. math::
        F_{12} = \frac{\partial A_2}{\partial r_1} - \frac{\partial A_1}{\partial r_2} - [A_1, A_2],

    the bracket being zero for a joint group (abelian fibre) and the se(2)/se(3)
    bracket (pinocchio's motion cross product) otherwise. A small counter-clockwise
    loop of area a in (r_1, r_2) moves the fibre by :math:`\exp(-a F_{12})` to second order.
    The derivatives are central differences of step h along the joints' tangent
    directions (``pin.integrate``), error O(h^2) + O(eps / h).

    Args:
        bundle: A bundle with `Bundle.fiber_indices` (joint group, SE(3) / SE(2) on its root).
        q: Configuration (nq,).
        shape_joints: Names of two 1-DoF joints outside the fibre (r_1, r_2).
        row: Which component of the Lie algebra (0 <= row < k, as in ``bundle.group.names``).
        h: Finite-difference step [rad, or m for prismatic joints].

    Returns:
        :math:`F_{12}` at row ``row``, in fibre units per shape unit squared.

    Raises:
        InvalidInputError: bad joints, row or h, or a bundle without fibre coordinates.
    """
    q = bundle.robot.check_q(q)
    if not (isinstance(row, int | np.integer) and 0 <= row < bundle.dim) or not (math.isfinite(h) and h > 0):
        raise InvalidInputError(f"row must be in [0, {bundle.dim}) and h > 0, got row={row!r}, h={h!r}")
    _, vidx, cols = _shape(bundle, shape_joints)
    return float(_field(bundle, q, vidx, cols, h)[2][row])


def _joint_value(model: pin.Model, q: np.ndarray, jid: int) -> float:
    j = model.joints[jid]
    return float(q[j.idx_q]) if j.nq == 1 else math.atan2(q[j.idx_q + 1], q[j.idx_q])


def _set_joint(model: pin.Model, q: np.ndarray, jid: int, r: float) -> None:
    j = model.joints[jid]
    q[j.idx_q:j.idx_q + j.nq] = [r] if j.nq == 1 else [math.cos(r), math.sin(r)]


def plot_connection_field(bundle: Bundle, path: str | os.PathLike, *, shape_joints: Sequence[str],
                          base_q: np.ndarray | None = None, row: int = 0, grid: int = 21,
                          span: float | Sequence[Sequence[float]] | None = None) -> Path:
    r"""Plot one row of the local connection as a vector field over a 2-D shape space, its curvature underneath.

    The arrows are :math:`(A_1, A_2)` at row ``row`` of `Bundle.local_connection_form`
    restricted to the two shape joints (so :math:`\xi_{row} = -(A_1\dot r_1 + A_2\dot r_2)`
    on horizontal motions); the colour map is :math:`F_{12}` of `connection_curvature`
    (step `FD_STEP`). Other joints stay at ``base_q``.

    Args:
        bundle: A bundle with `Bundle.fiber_indices` (joint group, SE(3) / SE(2) on its root).
        path: The PNG to write; its folder must exist.
        shape_joints: Names of two 1-DoF joints outside the fibre (r_1 on x, r_2 on y).
        base_q: Configuration (nq,) the other coordinates are taken from; default ``robot.q0``.
        row: Component of the Lie algebra drawn (as in ``bundle.group.names``).
        grid: Points per shape axis (>= 3).
        span: Half-width [rad or m] of the square around the base values, or two
            (low, high) ranges; default pi/2.

    Returns:
        ``path`` as a `Path`.
    """
    path, robot = _target(path), bundle.robot
    model = robot.model
    q0 = robot.check_q(robot.q0 if base_q is None else base_q).copy()
    if not (isinstance(row, int | np.integer) and 0 <= row < bundle.dim) or not (isinstance(grid, int) and grid >= 3):
        raise InvalidInputError(f"row must be in [0, {bundle.dim}) and grid an int >= 3, got {row!r}, {grid!r}")
    jids, vidx, cols = _shape(bundle, shape_joints)
    centre = [_joint_value(model, q0, j) for j in jids]
    if span is None or np.isscalar(span):
        w = math.pi / 2 if span is None else float(span)
        ranges = [(c - w, c + w) for c in centre]
    else:
        ranges = [tuple(map(float, s)) for s in span]
    if len(ranges) != 2 or not all(math.isfinite(a) and math.isfinite(b) and a < b for a, b in ranges):
        raise InvalidInputError(f"span must be a positive half-width or two (low, high) ranges, got {span!r}")
    r1, r2 = (np.linspace(a, b, grid) for a, b in ranges)
    A1, A2, F = (np.empty((grid, grid)) for _ in range(3))
    for i, y in enumerate(r2):
        for k, x in enumerate(r1):
            q = q0.copy()
            _set_joint(model, q, jids[0], x)
            _set_joint(model, q, jids[1], y)
            a1, a2, f = _field(bundle, q, vidx, cols, FD_STEP)
            A1[i, k], A2[i, k], F[i, k] = a1[row], a2[row], f[row]
    fig, (ax,) = _figure(1, 1, size=(7.0, 6.0))
    top = max(float(np.abs(F).max()), 1e-12)
    mesh = ax.pcolormesh(r1, r2, F, shading="gouraud", cmap="RdBu_r", vmin=-top, vmax=top)
    name = bundle.group.names[row]
    fig.colorbar(mesh, ax=ax, label=f"curvature F_12 (row {name!r}) = dA - [A1, A2]")
    ax.quiver(r1, r2, A1, A2, color="k", pivot="mid", width=0.003)
    ax.plot(*centre, "o", color="C2", ms=6, label="base_q")
    units = ["m" if model.joints[j].shortname().startswith("JointModelP") else "rad" for j in jids]
    ax.set_xlabel(f"r1 = {shape_joints[0]} [{units[0]}]")
    ax.set_ylabel(f"r2 = {shape_joints[1]} [{units[1]}]")
    ax.set_xlim(*ranges[0])
    ax.set_ylim(*ranges[1])
    ax.set_aspect("equal" if units[0] == units[1] else "auto")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"{robot.name}, {bundle.group!r}\nrow {name!r} of A_loc (arrows), xi = -A_loc dr/dt")
    return _save(fig, path)
