"""The ``simulate`` and ``walk`` subcommands: parsing guards and states from the command line."""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import re
import secrets
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from bundleimpact import _inputs as inputs
from bundleimpact.bundle import Bundle
from bundleimpact.errors import BundleImpactError, InvalidInputError, NotASymmetryError, NotASymmetryWarning
from bundleimpact.groups import FREE_FLYER_KINDS, FreeFlyerGroup, JointGroup, one_dof_joints
from bundleimpact.hybrid.contacts import DEFAULT_FRICTION, Contact
from bundleimpact.hybrid.guards import ComGuard, FrameGuard, Guard, JointGuard
from bundleimpact.hybrid.impacts import ElasticImpact
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.hybrid.simulate import Reset, SimulationResult
from bundleimpact.robot import Robot, available_robots, load

_GUARD = re.compile(r"^\s*(?P<lhs>[^<>=\s]+?)(?:\.(?P<axis>-?[xyz]))?\s*(?P<op>>=|<=)\s*"
                    r"(?P<val>[-+0-9.eE]+|[-+]?(?i:inf|infinity|nan))\s*$")
_AXES = {"x": 0, "y": 1, "z": 2}
_AXIS_NAMES = ("x", "y", "z", "-x", "-y", "-z")
"""The axes a FRAME.AXIS or com.AXIS guard accepts (the normal of its plane)."""


API_PHRASES = {
    "a floating robot needs root='free-flyer'": "a floating robot needs --root free-flyer",
    "raise friction=, or None to stick": "raise --friction, or --friction none to stick",
    "have friction=None, which sticks whatever the force": "have --friction none, which sticks whatever the force",
    "a point foot takes kind='point'": "a point foot takes --strike point",
    "needs kind='planar'": "needs --strike planar",
    "try load(..., root='free-flyer')": "try --root free-flyer",
    "(root='fixed')": "(--root fixed)",
    "use bundleimpact.find_symmetries to see which of": "'bundleimpact analyse ROBOT' lists the symmetries: see "
                                                         "which of",
    "load(..., validate=False) skips this check": "the command line always checks; the Python API's "
                                                  "bi.load(path, validate=False) skips the check",
    # walk infers the walker from its URDF (bi.gait.walker_spec); the Python API's WalkerSpec has no option here
    "pass a WalkerSpec(feet=...)": "walk finds a walker's feet by these names: name the foot links of the URDF so",
    "pass a WalkerSpec(swap=...)": "walk swaps the legs of a biped whose two legs are alike: make them mirror each "
                                   "other in the URDF",
    "pass a WalkerSpec(spoke_joint=...)": "walk takes a wheel whose spoke tips sit on one joint's link, evenly "
                                          "spaced at one radius",
}
"""Phrases of the library's messages that name its keywords, and the command line's options for them."""


_GROUP_REPR = re.compile(r"\b[A-Z]\w*Group\('[^']*', \[([^\]]*)\]\)")
"""A symmetry group's Python repr (`SymmetryGroup.__repr__`: FreeFlyerGroup('bolt', ['x', 'y', 'z']))."""


def cli_words(message: str) -> str:
    """``message`` with the library's keywords (`API_PHRASES`) said as the command line's options, and a
    symmetry group's Python repr as the group of its directions ("the group of x, y, z")."""
    for api, cli in API_PHRASES.items():
        message = message.replace(api, cli)
    return _GROUP_REPR.sub(lambda m: "the group of " + m.group(1).replace("'", ""), message)


def to_json(data: object, indent: int = 2) -> str:
    """``data`` as standard JSON (RFC 8259, which has no NaN or Infinity: a non-finite number is null), so that
    jq, JavaScript and every strict parser read the output."""

    def clean(x: object) -> object:
        if isinstance(x, float | np.floating):
            return float(x) if math.isfinite(x) else None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, np.ndarray):
            return clean(x.tolist())
        if isinstance(x, np.integer | np.bool_):
            return x.item()
        return x

    return json.dumps(clean(data), indent=indent, allow_nan=False, default=lambda v: None)


def load_robot(args: argparse.Namespace) -> Robot:
    """ROBOT with --root and --zero-gravity; a path that does not exist is named as such.

    Raises:
        FileNotFoundError, IsADirectoryError: ROBOT looks like a path and is not a file.
        InvalidInputError: ROBOT is empty.
        BundleImpactError: what `bundleimpact.load` refuses.
    """
    text = args.robot
    if not text.strip():
        raise InvalidInputError("ROBOT is empty: give a name from 'bundleimpact robots' or the path of a URDF file")
    path = Path(text).expanduser()
    looks_like_path = text.endswith((".urdf", ".xml")) or os.sep in text
    if text not in available_robots() and looks_like_path and not path.is_file():
        if path.is_dir():
            raise IsADirectoryError(errno.EISDIR, "ROBOT is a folder, not a URDF file", text)
        raise FileNotFoundError(errno.ENOENT, "no such URDF file (ROBOT)", text)
    return load(text, root=args.root, gravity=0 if args.zero_gravity else None)


OUTPUT_SUFFIXES = {"npz": (".npz",), "html": (".html", ".htm"), "png": (".png",), "table": (".csv", ".json")}
"""The suffixes each kind of output file of the command line takes (any case): the suffix says what is written."""


def output_path(path: Path, what: str, kind: str) -> Path:
    """Check an output path before the work starts: not a folder, a suffix of ``kind`` (`OUTPUT_SUFFIXES`); its
    folder made if missing, and written to.

    Raises:
        IsADirectoryError: ``path`` is a folder.
        InvalidInputError: its suffix is not one of ``kind``'s (a result written as .npz into x.txt was silent).
        OSError: the folder cannot be made (a file in the way, no permission, ...), or no file can be made in it.
    """
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, f"{what} is a folder, not a file", str(path))
    valid = OUTPUT_SUFFIXES[kind]
    if path.suffix.lower() not in valid:
        got = f"the unknown suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise InvalidInputError(f"{what} {str(path)!r} has {got}; valid suffixes: {', '.join(valid)}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise NotADirectoryError(errno.ENOTDIR, f"cannot make the folder of {what}: a file is in the way",
                                 str(path.parent)) from None
    except OSError as exc:
        raise OSError(exc.errno, f"cannot make the folder of {what}: {_reason(exc)}", str(path.parent)) from None
    probe = path.parent / f".{path.name}.{secrets.token_hex(4)}.probe"  # an empty file made beside it, then removed
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {what}: {_reason(exc)}", str(path)) from None
    with contextlib.suppress(OSError):
        probe.unlink()
    return path


def _reason(exc: OSError) -> str:
    """The system's reason for ``exc``, in lower case (inside a sentence of ours)."""
    why = exc.strerror or str(exc)
    return why[:1].lower() + why[1:]


@contextlib.contextmanager
def writing(path: Path):  # noqa: ANN201
    """Name ``path`` in an OSError raised without a file name (a full disk fails in ``write``, not ``open``)."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


def parse_guard(robot: Robot, spec: str) -> Guard:
    """A guard from ``JOINT>=VALUE``, ``JOINT<=VALUE``, ``FRAME.z>=VALUE`` (x, y, z, -x, ...) or ``com.x<=VALUE``.

    Raises:
        InvalidInputError: the text is not of one of those forms.
        UnknownNameError: an unknown joint or frame (the valid names are listed).
    """
    m = _GUARD.match(spec)
    if m is None:
        raise InvalidInputError(f"cannot read guard {spec!r}: write JOINT>=VALUE, FRAME.z>=VALUE or com.x<=VALUE")
    lhs, axis, op = m["lhs"], m["axis"], m["op"]
    try:
        value = inputs.real(float(m["val"]), f"the value of guard {spec!r}")
    except ValueError as exc:  # "1.2.3", "e5": the pattern lets them through
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(f"cannot read the number {m['val']!r} of guard {spec!r}") from None
    if axis is None:
        _check_axis(robot, lhs, spec)
        return JointGuard(robot, lhs, value, limit="lower" if op == ">=" else "upper")
    n = np.zeros(3)
    n[_AXES[axis[-1]]] = -1.0 if axis.startswith("-") else 1.0
    sign = 1.0 if op == ">=" else -1.0
    guard = ComGuard(robot, sign * n, sign * value) if lhs == "com" else FrameGuard(robot, lhs, sign * n, sign * value)
    guard.name = f"{lhs}.{axis} {op} {value + 0.0:.4g}"  # as written: tool0.z <= 0, not tool0.-z >= -0
    return guard


def _surface(guard: Guard) -> tuple:
    """What makes two guards of the command line the same surface (``tool0.z<=0`` is ``tool0.-z>=0``)."""
    if isinstance(guard, JointGuard):
        return ("joint", guard.joint, guard.limit, guard.limit_value)
    if isinstance(guard, FrameGuard):
        return ("frame", guard.frame, *guard.normal.tolist(), guard.offset + 0.0, *guard.point.tolist())
    assert isinstance(guard, ComGuard)
    return ("com", *guard.normal.tolist(), guard.offset + 0.0)


def parse_guards(robot: Robot, specs: list[str]) -> list[Guard]:
    """The guards of the --guard specs, each surface once.

    Raises:
        InvalidInputError: a spec `parse_guard` refuses, or one giving the surface of an earlier spec again.
        UnknownNameError: an unknown joint or frame.
    """
    seen: dict[tuple, str] = {}
    guards = []
    for spec in specs:
        guard = parse_guard(robot, spec)
        key = _surface(guard)
        if key in seen:
            again = "" if seen[key] == spec else f" (as {seen[key]!r} and {spec!r})"
            raise InvalidInputError(f"--guard {guard.name!r} is given twice{again}: give each guard once")
        seen[key] = spec
        guards.append(guard)
    return guards


def _check_axis(robot: Robot, lhs: str, spec: str) -> None:
    """Refuse ``FRAME.w`` or ``com.q`` (a frame or ``com`` before the dot, no axis after it) as an unknown axis.

    Raises:
        InvalidInputError: ``lhs`` is no 1-DoF joint and the part before its last dot is a frame or ``com``.
    """
    head, dot, tail = lhs.rpartition(".")
    if not dot or lhs in one_dof_joints(robot) or not (head == "com" or robot.model.existFrame(head)):
        return
    what = "the centre of mass" if head == "com" else f"frame {head!r}"
    raise InvalidInputError(f"unknown axis {tail!r} of {what} in guard {spec!r}; valid axes: {', '.join(_AXIS_NAMES)}")


def parse_slope(text: str) -> float:
    """A downhill slope in [rad], in (0, pi/2), from ``3deg``, ``3°`` or ``0.05`` (radians).

    Raises:
        InvalidInputError: not a number, not finite, or not in (0, 45) deg (`bundleimpact.gait.Walker`'s range).
    """
    t = text.strip().lower().replace("°", "deg")
    try:
        slope = math.radians(float(t[:-3])) if t.endswith("deg") else float(t)
    except ValueError:
        raise InvalidInputError(f"cannot read --slope {text!r}: write 3deg or 0.05 (radians)") from None
    inputs.real(slope, "--slope")
    if not 0.0 < slope < math.pi / 4:
        raise InvalidInputError(f"--slope must be downhill and below 45 deg, in (0, 45) deg (a passive walker's energy "
                                f"comes from the descent), got {math.degrees(slope):g} deg")
    return slope


MAX_SWEEP = 1000
"""Most slopes a ``walk --sweep`` may visit."""


def parse_sweep(text: str) -> np.ndarray:
    """Slopes [rad] from ``FROM:TO:STEP`` in degrees, both ends included (FROM <= TO, STEP > 0, in (0, 45)).

    Raises:
        InvalidInputError: not three numbers, not finite, an empty or reversed range, or too many slopes.
    """
    try:
        lo, hi, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise InvalidInputError(f"cannot read --sweep {text!r}: write FROM:TO:STEP in degrees, e.g. 4:5.2:0.1"
                                ) from None
    for value, what in ((lo, "FROM"), (hi, "TO"), (step, "STEP")):
        inputs.real(value, f"--sweep {what}")
    inputs.positive(step, "--sweep STEP")
    if hi < lo:
        raise InvalidInputError(f"--sweep {text!r}: TO = {hi:g} is below FROM = {lo:g}")
    if not (0.0 < lo and hi < 45.0):
        raise InvalidInputError(f"--sweep {text!r}: slopes must be downhill and below 45 deg, in (0, 45) deg")
    n = math.floor((hi - lo) / step + 0.5) + 1
    if n > MAX_SWEEP:
        raise InvalidInputError(f"--sweep {text!r} visits {n} slopes, more than {MAX_SWEEP}: take a larger STEP")
    return np.radians(lo + step * np.arange(n))


BASE_RATES = {"free-flyer": ("vx", "vy", "vz", "wx", "wy", "wz"), "planar": ("vx", "vy", "wz"), "fixed": ()}
"""The --vel base rates of each --root, in the order of the root joint's velocity (local frame): pinocchio's
planar joint moves in the horizontal plane, x, y and the yaw rate."""


def _base_rate_refusal(robot: Robot, option: str, name: str) -> str:
    """Why ``option name`` (a base rate this root lacks, or the root joint itself) is refused: the valid rates."""
    rates = BASE_RATES[robot.root]
    has = (f"a {robot.root} root has the base rates {', '.join(rates)}" if rates else
           "a fixed root has no base rates (--root free-flyer or planar for a moving base)")
    if name in BASE_RATES["free-flyer"]:
        return f"--vel {name}: {has}" + (" (x, y and yaw in the horizontal plane)" if robot.root == "planar" else "")
    if option == "--vel":
        return f"--vel {name}: the root joint moves by its base rates: {has}"
    return f"--set {name}: the root joint is placed by --pose and --drop, not --set"


def initial_state(robot: Robot, args: argparse.Namespace, guards: list[Guard]) -> tuple[np.ndarray, np.ndarray]:
    """q0, v0 from --pose, --set NAME=VALUE, --vel NAME=VALUE and --drop H."""
    q = np.array(robot.q0) if args.pose == "reference" else pin.neutral(robot.model)
    v = np.zeros(robot.model.nv)
    joints = one_dof_joints(robot)
    base = {name: i for i, name in enumerate(BASE_RATES[robot.root])}
    root_joint = robot.model.names[1] if robot.root != "fixed" else None
    for item, target in [(s, "q") for s in args.set] + [(s, "v") for s in args.vel]:
        name, _, val = item.partition("=")
        option = "--set" if target == "q" else "--vel"
        try:
            x = float(val)
        except ValueError:
            raise InvalidInputError(f"cannot read {option} {item!r}: write NAME=VALUE") from None
        inputs.real(x, f"{option} {name}")
        if target == "v" and name in base:
            v[base[name]] = x
        elif name not in joints and (target == "v" and name in BASE_RATES["free-flyer"] or name == root_joint):
            raise InvalidInputError(_base_rate_refusal(robot, option, name))
        elif name in joints and target == "q":
            joint = robot.model.joints[robot.joint_id(name)]
            if joint.nq == 2:  # a continuous joint stores the angle as (cos, sin)
                q[joint.idx_q : joint.idx_q + 2] = math.cos(x), math.sin(x)
            else:  # within the URDF's limits: outside them the robot is not one that can be built
                lo, hi = robot.model.lowerPositionLimit[joint.idx_q], robot.model.upperPositionLimit[joint.idx_q]
                q[joint.idx_q] = inputs.real(x, f"--set {name} (the URDF's limits)", low=lo if lo < hi else None,
                                             high=hi if lo < hi else None)
        elif name in joints:
            v[joints[name][0]] = x
        else:
            valid = [*joints, *(base if target == "v" else ())]
            known = "not a 1-DoF joint" if robot.model.existJointName(name) else "unknown name"
            raise InvalidInputError(f"{option} {name}: {known}; valid {option} names: {', '.join(valid) or '(none)'}")
    if args.drop is not None:
        inputs.real(args.drop, "--drop", low=0.0)
        planes = [g for g in guards if isinstance(g, FrameGuard)]
        if robot.root != "free-flyer" or not planes:
            raise InvalidInputError("--drop needs a free-flyer robot and at least one FRAME.z>=VALUE guard")
        q[2] += args.drop - min(g.value(q) for g in planes)
    return q, v


def check_above(robot: Robot, q0: np.ndarray, guards: list[Guard]) -> None:
    """Refuse a free-flyer whose frame starts below a frame guard's plane, with the hint of --drop.

    Raises:
        InvalidInputError: a `FrameGuard` that lifting clears (its normal points up) with h(q0) < 0 on a
            free-flyer robot (other guards: the run says).
    """
    if robot.root != "free-flyer":
        return
    for g in guards:
        if isinstance(g, FrameGuard) and g.normal[2] > 0 and (h := g.value(q0)) < 0:
            raise InvalidInputError(f"initial state is inside guard {g.name!r}: {g.frame} starts {-h:.3g} m below "
                                    "its surface; lift the robot with --drop H (its lowest guarded frame H m up)")


def bundle_for(robot: Robot, spec: str) -> Bundle | None:
    """The bundle named on the command line: a free-flyer kind, ``joints:a,b``, ``auto`` or ``none``.

    ``auto`` is the symmetry algebra's bundle, or none (with a note on stderr) when it has no bundle.

    Raises:
        InvalidInputError: an unknown spec; BundleImpactError: the named group has no bundle.
    """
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
        if robot.root == "fixed":
            raise InvalidInputError(f"--group {spec} needs a moving root, and {robot.name}'s is fixed: load it with "
                                    "--root free-flyer or planar, or log --group auto, none or joints:NAME,...")
        try:
            group = FreeFlyerGroup(robot, spec)
        except InvalidInputError as exc:  # a planar root and a group out of se(2)
            raise InvalidInputError(f"--group {spec}: {exc}") from None
    else:
        raise InvalidInputError(f"--group must be auto, none, joints:NAME,... or one of {sorted(FREE_FLYER_KINDS)}")
    with warnings.catch_warnings():
        if spec == "auto":  # the symmetry algebra's own group; a group the user names warns where it is broken
            warnings.simplefilter("ignore", NotASymmetryWarning)  # (gravity, a joint's limits): its J drifts
        try:
            return Bundle(robot, group)
        except BundleImpactError as exc:
            if isinstance(exc, NotASymmetryError) and spec != "auto":  # the library names the group by its repr
                raise NotASymmetryError(str(exc).replace(repr(group), f"--group {spec}", 1),
                                        exc.kinetic_residual, exc.potential_residual) from None
            if spec != "auto":
                raise
            print(f"bundleimpact: note: no momentum or connection logged (--group auto): {exc}", file=sys.stderr)
            return None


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
                    "momentum_jump": e.momentum_jump.tolist(), "connection_jump": e.connection_jump.tolist(),
                    "energy_lost": e.energy_lost, "contact_frames": list(e.contact_frames),
                    "contact_impulses": e.contact_impulses.tolist(), "released": list(e.released)}
                   for e in result.events],
    }


def format_run(result: SimulationResult, saved: Path | None, html: Path | None) -> str:
    """The run as a short text report."""
    lines = [f"{result.robot.name}: {result.status} ({cli_words(result.message)}); {len(result.impacts)} impacts, "
             f"{result.aba_calls} dynamics calls"]
    if result.events:
        lines.append(f"  {'time [s]':>12}  {'event':<8} {'guard':<34} {'|dJ|':>10} {'|dA|':>10}")
    for e in result.events[:40]:
        dj = f"{np.linalg.norm(e.momentum_jump):.3e}" if e.momentum_jump.size else "-"
        da = f"{np.linalg.norm(e.connection_jump):.3e}" if e.connection_jump.size else "-"
        name = e.name if len(e.name) <= 34 else e.name[:31] + "..."  # four feet struck together: see --json
        lines.append(f"  {e.time:12.6f}  {e.kind:<8} {name:<34} {dj:>10} {da:>10}")
    if len(result.events) > 40:
        lines.append(f"  ... {len(result.events) - 40} more events (see --json)")
    if saved:
        lines.append(f"wrote {saved}")
    if html:
        lines.append(f"wrote {html}")
    return "\n".join(lines)


def hold_control(robot: Robot, q_ref: np.ndarray, kp_per_kg: float):  # noqa: ANN201
    """--hold: tau = kp (q_ref - q) - (kp / 10) v on the actuated joints (kp = KP x mass), zero on a free-flyer's base.

    Raises:
        InvalidInputError: KP is not a number > 0.
    """
    kp = inputs.positive(kp_per_kg, "--hold") * float(sum(i.mass for i in robot.model.inertias))
    model, first = robot.model, 6 if robot.root == "free-flyer" else 0
    ref = np.array(q_ref)

    def hold(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = -0.1 * kp * v
        tau[:first] = 0.0
        tau[first:] += kp * pin.difference(model, q, ref)[first:]
        return tau

    return hold


def parse_friction(text: str | None) -> float | None:
    """The --friction coefficient: a finite number >= 0, ``none`` (sticking, no cone), or the default when not given.

    Raises:
        InvalidInputError: not a finite number >= 0 or ``none`` (``inf`` too: ``none`` is the contact that sticks).
    """
    if text is None:
        return DEFAULT_FRICTION
    if str(text).strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise InvalidInputError(f"cannot read --friction {text!r}: write a number >= 0 or none") from None
    if not math.isfinite(value):  # inf is no coefficient: none is the contact that sticks whatever the force
        raise InvalidInputError(f"--friction must be a finite number >= 0, or none to stick whatever the force, "
                                f"got {text.strip()!r}")
    return inputs.real(value, "--friction", low=0.0)


def resets_for(robot: Robot, guards: list[Guard], args: argparse.Namespace) -> list[Reset]:
    """Elastic impacts (restitution --restitution), or plastic strikes making a --strike contact on frame guards."""
    if args.restitution is not None:
        inputs.real(args.restitution, "--restitution", low=0.0, high=1.0)
    friction = parse_friction(getattr(args, "friction", None))
    if args.strike != "none" and not any(isinstance(g, FrameGuard) for g in guards):
        raise InvalidInputError(f"--strike {args.strike} applies to frame guards (FRAME.z>=VALUE) only, and "
                                f"{'no --guard is given' if not guards else 'the guards given are joint or com guards'}"
                                ": add a frame guard, or leave --strike out")
    out = []
    for g in guards:
        if args.strike != "none" and isinstance(g, FrameGuard):
            out.append(Reset(g, add=[Contact(robot, g.frame, args.strike, normal=g.normal, friction=friction)],
                             restitution=args.restitution if args.restitution is not None else 0.0))
        else:
            e = args.restitution if args.restitution is not None else 1.0
            out.append(Reset(g, ElasticImpact(g, restitution=e)))
    return out


def simulation_options(args: argparse.Namespace) -> SimulationOptions:
    """The integrator options of --rtol, --atol and --max-impacts, checked once by `SimulationOptions`.

    Raises:
        InvalidInputError: a value out of its range (the message names the option).
    """
    try:
        return SimulationOptions(rtol=args.rtol, atol=args.atol, max_impacts=args.max_impacts)
    except InvalidInputError as exc:
        name, _, rest = str(exc).partition(" ")
        raise InvalidInputError(f"--{name.replace('_', '-')} {rest}") from None


MAX_STEPS = 10_000
"""Most steps ``walk --steps`` walks for its playback."""


def simulate_command(args: argparse.Namespace) -> int:
    """``bundleimpact simulate``: run, save the .npz (then --html), print the summary."""
    from bundleimpact.hybrid.simulate import simulate
    from bundleimpact.io.results import save_result
    from bundleimpact.view.playback import MAX_FRAMES, save_html

    t_final = inputs.positive(args.t_final, "--t-final")
    options = simulation_options(args)
    fps = inputs.positive(args.fps, "--fps")
    if args.html:
        inputs.real(t_final * fps, "--html frames (--t-final x --fps)", high=MAX_FRAMES)
    robot = load_robot(args)
    guards = parse_guards(robot, args.guard)
    resets = resets_for(robot, guards, args)
    q0, v0 = initial_state(robot, args, guards)
    check_above(robot, q0, guards)
    bundle = bundle_for(robot, args.group)
    safe = re.sub(r"[^\w.-]+", "_", robot.name).strip("._") or "robot"  # a URDF's name is no path: "../x" stays here
    output = output_path(args.output or Path("out") / f"{safe}.npz", "--output", "npz")
    html = output_path(args.html, "--html", "html") if args.html else None
    if html is not None:
        robot.visual_model  # noqa: B018 - its meshes are found (or refused in one line) before the run, not after
    control = hold_control(robot, q0, args.hold) if getattr(args, "hold", None) is not None else None
    result = simulate(robot, q0, v0, t_final=t_final, guards=resets, bundle=bundle, options=options,
                      control=control, progress=progress_bar("simulating"))
    with writing(output):
        saved = save_result(result, output)
    args.written.append(saved)
    if html is not None:
        with writing(html):
            html = save_html(result, html, fps=fps, guards=guards)
        args.written.append(html)
    if args.json:
        print(to_json(dict(summary(result), output=str(saved), html=str(html) if html else None)))
    else:
        print(format_run(result, saved, html))
    return 0 if result.status not in ("failure",) else 1


WALKERS = ("compass_gait", "rimless_wheel", "simplest_walker", "kneed_walker", "five_link_biped")
"""The catalog robots ``walk`` takes (sagittal walkers: joints 1 and 2 slide along world x, then z)."""


def load_walker(name: str) -> Robot:
    """The walker ROBOT of ``walk``; one that is no sagittal walker is refused naming the walkers.

    Raises:
        InvalidInputError: joints 1 and 2 do not slide along world x then z (or what `walker_spec` refuses).
        BundleImpactError: what `bundleimpact.load` refuses.
    """
    from bundleimpact.gait.walker import walker_spec

    robot = load(name)
    try:
        walker_spec(robot)
    except InvalidInputError as exc:
        if "is not a sagittal walker" not in str(exc):
            raise
        joints = " and ".join(robot.model.names[j] for j in range(1, min(3, robot.model.njoints)))
        why = f"its root is a {robot.root} joint" if robot.root != "fixed" else f"its joints 1 and 2 are {joints}"
        raise InvalidInputError(f"{robot.name} is not a sagittal walker ({why}, not two prismatic joints along world "
                                f"x then z): walk takes {', '.join(WALKERS)}, or the URDF of such a walker") from None
    return robot


def walk_command(args: argparse.Namespace) -> int:
    """``bundleimpact walk``: the limit cycle, then --html, --plot and --sweep in that order."""
    from bundleimpact.gait.cycles import find_limit_cycle, slope_sweep
    from bundleimpact.gait.walker import Walker

    if getattr(args, "continue_", None):
        return continue_command(args)
    if getattr(args, "table", None) or getattr(args, "plot_family", None):
        raise InvalidInputError("--table and --plot-family need --continue NAME=FROM:TO")
    slope = parse_slope(args.slope)
    steps = int(inputs.real(inputs.count(args.steps, "--steps"), "--steps", high=MAX_STEPS))
    slopes = parse_sweep(args.sweep) if args.sweep else None
    if args.plot_sweep and slopes is None:
        raise InvalidInputError("--plot-sweep needs --sweep FROM:TO:STEP")
    paths = {key: output_path(getattr(args, key), f"--{key.replace('_', '-')}", "html" if key == "html" else "png")
             for key in ("html", "plot", "plot_sweep") if getattr(args, key)}
    robot = load_walker(args.robot)
    if "html" in paths:
        robot.visual_model  # noqa: B018 - meshes found (or refused in one line) before the search, not after it
    cycle = find_limit_cycle(robot, slope=slope)
    out = {
        "robot": robot.name, "slope_deg": math.degrees(slope), "period": cycle.period,
        "step_length": cycle.step_length, "speed": cycle.speed, "energy_loss": cycle.energy_loss,
        "stable": cycle.stable, "multipliers": [[float(m.real), float(m.imag)] for m in cycle.multipliers],
        "fixed_point": cycle.fixed_point.tolist(), "residual": cycle.residual,
    }
    if "html" in paths:
        from bundleimpact.gait.walker import slope_frame
        from bundleimpact.hybrid.guards import FrameGuard
        from bundleimpact.view.playback import save_html

        walker = Walker(robot, slope)
        run = walker.walk(cycle.fixed_point, steps=steps)
        n, _ = slope_frame(slope)
        feet: list[Guard] = [FrameGuard(robot, f, n, 0.0) for f in walker.spec.feet]  # the slope; footfalls
        feet += [r.guard for r in walker.resets()[len(feet):]]  # a kneed walker's knee guards, in the run's order
        with writing(paths["html"]):
            out["html"] = str(save_html(run, paths["html"], guards=feet,
                                        title=f"{robot.name} on a {math.degrees(slope):g} deg slope"))
        args.written.append(out["html"])
    if "plot" in paths:
        from bundleimpact.view.plots import plot_limit_cycle

        with writing(paths["plot"]):
            out["plot"] = str(plot_limit_cycle(cycle, paths["plot"]))
        args.written.append(out["plot"])
    if slopes is not None:
        bar = progress_bar("sweeping")
        sweep = slope_sweep(robot, slopes, progress=None if bar is None else (lambda k, n: bar(k / n)))
        out["sweep"] = {"slopes_deg": np.degrees(sweep.slopes).tolist(), "periods": [p.tolist() for p in sweep.periods],
                        "distinct_periods": [sweep.distinct_periods(i) for i in range(len(sweep.slopes))],
                        "falls_deg": np.degrees(sweep.falls).tolist()}
        if "plot_sweep" in paths:
            from bundleimpact.view.plots import plot_bifurcation

            with writing(paths["plot_sweep"]):
                out["plot_sweep"] = str(plot_bifurcation(sweep, paths["plot_sweep"]))
            args.written.append(out["plot_sweep"])
    print(to_json(out) if args.json else format_walk(cycle, out))
    return 0


def format_walk(cycle, out: dict) -> str:  # noqa: ANN001
    """The gait (and its sweep) as a short text report."""
    mult = ", ".join(f"{abs(m):.4f}" for m in cycle.multipliers)
    lines = [
        f"{out['robot']} on a {out['slope_deg']:g} deg slope: {'stable' if cycle.stable else 'UNSTABLE'} "
        "period-one gait",
        f"  period       {cycle.period:.6f} s",
        f"  step length  {cycle.step_length:.6f} m",
        f"  speed        {cycle.speed:.6f} m/s",
        f"  energy lost  {cycle.energy_loss:.6f} J per strike",
        f"  |multipliers| {mult}",
    ]
    lines += [f"wrote {out[key]}" for key in ("html", "plot", "plot_sweep") if key in out]
    if "sweep" in out:
        sweep = out["sweep"]
        falls = set(sweep["falls_deg"])
        for s_deg, periods, n in zip(sweep["slopes_deg"], sweep["periods"], sweep["distinct_periods"], strict=True):
            if s_deg in falls:
                lines.append(f"  sweep {s_deg:5.2f} deg: fell (no foot strike within a step); the sweep stops here")
            else:
                lines.append(f"  sweep {s_deg:5.2f} deg: {n} distinct step period{'s' if n != 1 else ''} "
                             f"({min(periods):.4f} to {max(periods):.4f} s)")
    return "\n".join(lines)


def parse_continue(text: str) -> tuple[str, float, float]:
    """(parameter, from, to) from ``slope=0.5:5.5deg`` (degrees with ``deg``, else radians) or ``m_hip=8:12``.

    Raises:
        InvalidInputError: not NAME=FROM:TO with two finite numbers that differ.
    """
    name, eq, span = text.partition("=")
    name = name.strip()
    deg = span.strip().lower().endswith("deg")
    try:
        lo, hi = (float(v) for v in (span.strip()[:-3] if deg else span).split(":"))
    except ValueError:
        raise InvalidInputError(f"cannot read --continue {text!r}: write slope=0.5:5.5deg or m_hip=8:12") from None
    if not eq or not name:
        raise InvalidInputError(f"cannot read --continue {text!r}: write slope=0.5:5.5deg or m_hip=8:12")
    lo, hi = inputs.real(lo, "--continue FROM"), inputs.real(hi, "--continue TO")
    if deg:
        lo, hi = math.radians(lo), math.radians(hi)
    if lo == hi:
        raise InvalidInputError(f"--continue {text!r}: FROM and TO must differ")
    bad = [(end, v) for end, v in (("FROM", lo), ("TO", hi)) if name == "slope" and not 0.0 < v < math.pi / 4]
    if bad:
        ends = " and ".join(f"{end} = {'' if deg else f'{v:g} rad = '}{math.degrees(v):.4g} deg" for end, v in bad)
        unit = "" if deg else " (values without 'deg' are radians)"
        raise InvalidInputError(f"--continue {text!r}: {ends}{unit}; a passive gait needs a downhill slope below "
                                "45 deg, in (0, 45) deg, at both ends (at 0 deg it has no speed)")
    return name, lo, hi


def continue_command(args: argparse.Namespace) -> int:
    """``bundleimpact walk ROBOT --continue NAME=FROM:TO [--table PATH] [--plot-family PATH]``."""
    from bundleimpact.gait.continuation import continue_gait
    from bundleimpact.gait.tables import gait_table

    name, lo, hi = parse_continue(args.continue_)
    paths = {key: output_path(getattr(args, key), f"--{key.replace('_', '-')}", "table" if key == "table" else "png")
             for key in ("table", "plot_family") if getattr(args, key, None)}
    robot = load_walker(args.robot)
    if name == "slope":
        family = continue_gait(robot, start=lo, stop=hi)
    else:
        family = continue_gait(args.robot, parameter=name, start=lo, stop=hi, slope=parse_slope(args.slope))
    table = gait_table(family)
    out = {"robot": family.robot, "parameter": family.parameter, "points": len(table), "message": family.message,
           "bifurcations": [{"kind": b.kind, "parameter": b.parameter, "branch": b.branch,
                             "multipliers": [[float(m.real), float(m.imag)] for m in b.multipliers]}
                            for b in family.bifurcations],
           "rows": table.rows()}
    if "table" in paths:
        with writing(paths["table"]):
            write = table.to_json if paths["table"].suffix.lower() == ".json" else table.to_csv
            out["table"] = str(write(paths["table"]))
        args.written.append(out["table"])
    if "plot_family" in paths:
        from bundleimpact.view.plots import plot_gait_family

        with writing(paths["plot_family"]):
            out["plot_family"] = str(plot_gait_family(family, paths["plot_family"]))
        args.written.append(out["plot_family"])
    if args.json:
        print(to_json(out, indent=1))
        return 0
    deg = family.parameter == "slope"
    unit = " deg" if deg else ""
    show = (lambda v: f"{math.degrees(v):.9g}") if deg else (lambda v: f"{v:.9g}")
    message = family.message
    if deg:  # the library speaks radians; the command line was given degrees
        message = re.sub(r"slope = (-?[0-9.]+(?:e[-+]?[0-9]+)?)", lambda m: f"slope = {show(float(m[1]))} deg", message)
    lines = [f"{family.robot}: {len(table)} gaits continued over {family.parameter} "
             f"from {show(family.values[0])}{unit}; {message}"]
    for b in family.bifurcations:
        lines.append(f"  {b.kind:16s} at {family.parameter} = {show(b.parameter)}{unit} (period-{b.branch} family)")
    lines += [f"wrote {out[key]}" for key in ("table", "plot_family") if key in out]
    print("\n".join(lines))
    return 0
