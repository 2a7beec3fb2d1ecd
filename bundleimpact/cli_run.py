"""The ``simulate`` and ``walk`` subcommands: parsing guards and states from the command line."""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from bundleimpact.bundle import Bundle
from bundleimpact.contacts import Contact
from bundleimpact.errors import InvalidInputError, NotASymmetryWarning
from bundleimpact.groups import FREE_FLYER_KINDS, FreeFlyerGroup, JointGroup, one_dof_joints
from bundleimpact.guards import ComGuard, FrameGuard, Guard, JointGuard
from bundleimpact.impacts import ElasticImpact
from bundleimpact.robot import Robot
from bundleimpact.simulate import Reset, SimulationResult

_GUARD = re.compile(r"^\s*(?P<lhs>[^<>=\s]+?)(?:\.(?P<axis>-?[xyz]))?\s*(?P<op>>=|<=)\s*(?P<val>[-+0-9.eE]+)\s*$")
_AXES = {"x": 0, "y": 1, "z": 2}


def parse_guard(robot: Robot, spec: str) -> Guard:
    """A guard from ``JOINT>=VALUE``, ``JOINT<=VALUE``, ``FRAME.z>=VALUE`` (x, y, z, -x, ...) or ``com.x<=VALUE``.

    Raises:
        InvalidInputError: the text is not of one of those forms.
        UnknownNameError: an unknown joint or frame (the valid names are listed).
    """
    m = _GUARD.match(spec)
    if m is None:
        raise InvalidInputError(f"cannot read guard {spec!r}: write JOINT>=VALUE, FRAME.z>=VALUE or com.x<=VALUE")
    lhs, axis, op, value = m["lhs"], m["axis"], m["op"], float(m["val"])
    if axis is None:
        return JointGuard(robot, lhs, value, limit="lower" if op == ">=" else "upper")
    n = np.zeros(3)
    n[_AXES[axis[-1]]] = -1.0 if axis.startswith("-") else 1.0
    sign = 1.0 if op == ">=" else -1.0
    if lhs == "com":
        return ComGuard(robot, sign * n, sign * value)
    return FrameGuard(robot, lhs, sign * n, sign * value)


def parse_slope(text: str) -> float:
    """A slope in [rad] from ``3deg``, ``3°`` or ``0.05`` (radians)."""
    t = text.strip().lower().replace("°", "deg")
    try:
        return math.radians(float(t[:-3])) if t.endswith("deg") else float(t)
    except ValueError as exc:
        raise InvalidInputError(f"cannot read slope {text!r}: write 3deg or 0.05 (radians)") from exc


def initial_state(robot: Robot, args: argparse.Namespace, guards: list[Guard]) -> tuple[np.ndarray, np.ndarray]:
    """q0, v0 from --pose, --set NAME=VALUE, --vel NAME=VALUE and --drop H."""
    q = np.array(robot.q0) if args.pose == "reference" else pin.neutral(robot.model)
    v = np.zeros(robot.model.nv)
    joints = one_dof_joints(robot)
    base = {"vx": 0, "vy": 1, "vz": 2, "wx": 3, "wy": 4, "wz": 5} if robot.root == "free-flyer" else {}
    for item, target in [(s, "q") for s in args.set] + [(s, "v") for s in args.vel]:
        name, _, val = item.partition("=")
        try:
            x = float(val)
        except ValueError as exc:
            raise InvalidInputError(f"cannot read {item!r}: write NAME=VALUE") from exc
        if target == "v" and name in base:
            v[base[name]] = x
        elif name in joints and target == "q":
            q[robot.model.joints[robot.joint_id(name)].idx_q] = x
        elif name in joints:
            v[joints[name][0]] = x
        else:
            robot.joint_id(name)  # raises with the valid names
            raise InvalidInputError(f"{name} is not a 1-DoF joint{' or a base rate vx..wz' if base else ''}")
    if args.drop is not None:
        planes = [g for g in guards if isinstance(g, FrameGuard)]
        if robot.root != "free-flyer" or not planes:
            raise InvalidInputError("--drop needs a free-flyer robot and at least one FRAME.z>=VALUE guard")
        q[2] += args.drop - min(g.value(q) for g in planes)
    return q, v


def bundle_for(robot: Robot, spec: str) -> Bundle | None:
    """The bundle named on the command line: a free-flyer kind, ``joints:a,b``, ``auto`` or ``none``."""
    import warnings

    from bundleimpact.symmetries import find_symmetries

    if spec == "none":
        return None
    if spec == "auto":
        group = find_symmetries(robot).group
        if group is None:
            return None
    elif spec.startswith("joints:"):
        group = JointGroup(robot, spec[len("joints:"):].split(","))
    elif spec in FREE_FLYER_KINDS:
        group = FreeFlyerGroup(robot, spec)
    else:
        raise InvalidInputError(f"--group must be auto, none, joints:NAME,... or one of {sorted(FREE_FLYER_KINDS)}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotASymmetryWarning)
        return Bundle(robot, group)


def progress_bar(label: str):  # noqa: ANN201
    """A callback drawing ``label [#####     ] 50%`` on stderr when it is a terminal (else nothing)."""
    if not sys.stderr.isatty():
        return None
    state = {"last": -1}

    def show(fraction: float) -> None:
        pct = int(100 * min(max(fraction, 0.0), 1.0))
        if pct != state["last"]:
            state["last"] = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{label} [{bar:<25}] {pct:3d}%" + ("\n" if pct == 100 else ""))
            sys.stderr.flush()

    return show


def summary(result: SimulationResult) -> dict:
    """The run as plain data (for --json)."""
    return {
        "robot": result.robot.name, "status": result.status, "message": result.message,
        "t_final": result.t_final, "impacts": len(result.impacts), "aba_calls": result.aba_calls,
        "zeno_time": None if math.isnan(result.zeno_time) else result.zeno_time,
        "events": [{"time": e.time, "kind": e.kind, "name": e.name, "impulse": e.impulse.tolist(),
                    "momentum_jump": e.momentum_jump.tolist(), "connection_jump": e.connection_jump.tolist()}
                   for e in result.events],
    }


def format_run(result: SimulationResult, saved: Path | None, html: Path | None) -> str:
    """The run as a short text report."""
    lines = [f"{result.robot.name}: {result.status} ({result.message}); {len(result.impacts)} impacts, "
             f"{result.aba_calls} dynamics calls"]
    if result.events:
        lines.append(f"  {'time [s]':>12}  {'event':<8} {'guard':<34} {'|dJ|':>10} {'|dA|':>10}")
    for e in result.events[:40]:
        dj = f"{np.linalg.norm(e.momentum_jump):.3e}" if e.momentum_jump.size else "-"
        da = f"{np.linalg.norm(e.connection_jump):.3e}" if e.connection_jump.size else "-"
        lines.append(f"  {e.time:12.6f}  {e.kind:<8} {e.name[:34]:<34} {dj:>10} {da:>10}")
    if len(result.events) > 40:
        lines.append(f"  ... {len(result.events) - 40} more events (see --json)")
    if saved:
        lines.append(f"wrote {saved}")
    if html:
        lines.append(f"wrote {html}")
    return "\n".join(lines)


def resets_for(robot: Robot, guards: list[Guard], args: argparse.Namespace) -> list[Reset]:
    """Elastic impacts (restitution --restitution), or plastic strikes making a --strike contact on frame guards."""
    out = []
    for g in guards:
        if args.strike != "none" and isinstance(g, FrameGuard):
            out.append(Reset(g, add=[Contact(robot, g.frame, args.strike, normal=g.normal)],
                             restitution=args.restitution if args.restitution is not None else 0.0))
        else:
            e = args.restitution if args.restitution is not None else 1.0
            out.append(Reset(g, ElasticImpact(g, restitution=e)))
    return out
