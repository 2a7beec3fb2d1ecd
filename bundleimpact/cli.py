"""The ``bundleimpact`` command line."""

from __future__ import annotations

import argparse
import errno
import functools
import json
import os
import re
import sys
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bundleimpact import __version__
from bundleimpact import _inputs as inputs
from bundleimpact._cli_run import WALKERS, cli_words, load_robot, to_json
from bundleimpact.analysis import Analysis, analyse
from bundleimpact.classify import Classification
from bundleimpact.errors import BundleImpactError
from bundleimpact.hybrid.options import SimulationOptions
from bundleimpact.robot import available_robots, load

EXIT_ERROR = 1
"""Exit code of a refused input or an unusable file (one line on stderr)."""

EXIT_INTERNAL = 2
"""Exit code of a command-line usage error (argparse's) and of an internal error (a bug to report)."""

EXIT_BROKEN_PIPE = 141
"""Exit code when the reader of stdout went away (128 + SIGPIPE, as for other Unix tools)."""

EXIT_INTERRUPTED = 130
"""Exit code on Ctrl-C (128 + SIGINT)."""

OS_ERRORS = {errno.ENOENT, errno.EACCES, errno.EPERM, errno.EISDIR, errno.ENOTDIR, errno.EEXIST, errno.ENOSPC,
             errno.EROFS, errno.EDQUOT}
"""errno values reported as a user's problem with a path (missing, not allowed, a folder, a full or read-only
disk); any other OSError is an internal error."""

MAX_SAMPLES = 1000
"""Most points per guard ``analyse --samples`` accepts (each costs a projection, an impact and an orbit search)."""

_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors in one line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_INTERNAL, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _robot_arguments(p: argparse.ArgumentParser) -> None:
    """ROBOT, --root and --zero-gravity, shared by the subcommands that load any robot."""
    p.add_argument("robot", metavar="ROBOT", help="a name from 'bundleimpact robots' or a URDF path")
    p.add_argument("--root", choices=("fixed", "free-flyer", "planar"),
                   help="root joint: fixed, free-flyer (6 DoF) or planar (pinocchio's planar joint: x, y and yaw, "
                   "the horizontal plane) (default: the catalog's for names, fixed for URDF paths)")
    p.add_argument("--zero-gravity", action="store_true", help="without gravity")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="bundleimpact",
        description="The geometry of impacts on robots with symmetry: symmetry groups, the mechanical "
        "connection of Q -> Q/G, and the classification of impact surfaces.",
    )
    p.add_argument("--version", action="version", version=f"bundleimpact {__version__}")
    p.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    debug = _Parser(add_help=False)  # --debug after the command too; only set when given (no default overwrite)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show the full traceback")
    sub.add_parser = functools.partial(sub.add_parser, parents=[debug])  # type: ignore[method-assign]

    sub.add_parser("study", help="run a study (a basin or an atlas: bundleimpact/studies/specs/*.toml) on Dask into a "
                   "resumable Zarr store; 'bundleimpact study --help' for its options", add_help=False)
    r = sub.add_parser("robots", help="list the robots loadable by name, with nq, nv and root")
    r.add_argument("--json", action="store_true", help="print JSON instead of a table")

    a = sub.add_parser(
        "analyse",
        aliases=["analyze"],
        help="symmetry algebra, locked inertia and classification of natural guards",
        description="Find the symmetry algebra of ROBOT's Lagrangian, print its locked inertia at the "
        "reference pose, and classify joint-limit and end-frame-height guards (vertical, horizontal, "
        "interior, exterior, connection preserved / reversed / changed).",
    )
    _robot_arguments(a)
    a.add_argument("--joints", type=int, default=3, metavar="N", help="joint-limit guards to classify, 0 for none (3)")
    a.add_argument("--frames", type=int, default=4, metavar="N",
                   help="height guards of end frames (feet first, from the standing pose), 0 for none (4)")
    a.add_argument("--samples", type=int, default=6, metavar="N", help=f"points sampled on each guard, 1 to "
                   f"{MAX_SAMPLES} (6)")
    a.add_argument("--seed", type=int, default=0, help="random seed (0)")
    a.add_argument("--json", action="store_true", help="print JSON instead of tables")

    sm = sub.add_parser(
        "simulate",
        help="a hybrid run with guards from the command line, saved as .npz (and --html)",
        description="Simulate ROBOT from its reference pose (or --pose neutral, --set, --vel, --drop) with "
        "impacts on the guards given by --guard, log the momentum map and connection jumps of --group at each "
        "impact, and save the result (a .npz that bundleimpact.io.results.load_result reads back exactly).",
        epilog="guards: JOINT>=VALUE, JOINT<=VALUE (joint limits), FRAME.z>=VALUE (a frame's point above a plane; "
        "x, y, z, -x, ... name the normal), com.x<=VALUE (the centre of mass). Example: bundleimpact simulate "
        "pendulum_cart --guard 'theta>=-0.5' --guard 'theta<=0.5' --vel theta=3 --t-final 5 --html cart.html",
    )
    _robot_arguments(sm)
    sm.add_argument("--guard", action="append", default=[], metavar="SPEC", help="an impact surface (repeatable)")
    sm.add_argument("--restitution", type=float, metavar="E", help="restitution in [0, 1] (1; strikes: 0)")
    sm.add_argument("--strike", choices=("none", "point", "planar", "flat"), default="none",
                    help="frame guards become plastic strikes that pin the frame (a foot): this contact kind")
    sm.add_argument("--hold", type=float, default=None, metavar="KP",
                    help="hold the joints at the initial pose by a PD, tau = KP (q0 - q) - (KP / 10) v, "
                    "KP in [N m / rad] per kg of the robot's mass (none: no torques)")
    sm.add_argument("--friction", default=None, metavar="MU",
                    help="Coulomb coefficient of --strike contacts, a finite number >= 0, or 'none' to stick "
                    "whatever the force (1; point feet slide where their force reaches the cone's edge)")
    sm.add_argument("--pose", choices=("reference", "neutral"), default="reference", help="initial configuration")
    sm.add_argument("--set", action="append", default=[], metavar="JOINT=VALUE", help="initial joint position")
    sm.add_argument("--vel", action="append", default=[], metavar="NAME=VALUE",
                    help="initial joint rate, or base rate (local frame): vx, vy, vz, wx, wy, wz of a free-flyer "
                    "root, vx, vy, wz of a planar one")
    sm.add_argument("--drop", type=float, metavar="H", help="lift a free-flyer so its lowest guarded frame is H m up")
    sm.add_argument("--group", default="auto", help="bundle logged at impacts: auto, none, se2, se3, translations, "
                    "... or joints:NAME,NAME (auto)")
    sm.add_argument("--t-final", type=float, default=2.0, metavar="T", help="end time [s] (2)")
    defaults = SimulationOptions()
    sm.add_argument("--rtol", type=float, default=defaults.rtol,
                    help=f"integrator relative tolerance ({defaults.rtol:g})")
    sm.add_argument("--atol", type=float, default=defaults.atol,
                    help=f"integrator absolute tolerance [m, rad, m/s, rad/s] ({defaults.atol:g})")
    sm.add_argument("--max-impacts", type=int, default=defaults.max_impacts, metavar="N",
                    help=f"impact cap, >= 0 ({defaults.max_impacts})")
    sm.add_argument("-o", "--output", type=Path, metavar="PATH", help="result file (.npz; default out/ROBOT.npz)")
    sm.add_argument("--html", type=Path, metavar="PATH",
                    help="also write the meshcat playback as one HTML file (.html)")
    sm.add_argument("--fps", type=float, default=30.0, help="playback frames per second (30)")
    sm.add_argument("--json", action="store_true", help="print the run summary as JSON")

    w = sub.add_parser(
        "walk",
        help="the passive gait of a walker on a slope: limit cycle, stability, --html, --plot",
        description=f"Find the limit cycle of a sagittal walker ({', '.join(WALKERS)}, "
        "or a URDF whose joints 1 and 2 slide along x then z) on a slope by "
        "Newton's method on the Poincare return map (slope translation and leg swap quotiented out), and print "
        "its period, step length, speed, Floquet multipliers and the energy lost per strike.",
    )
    w.add_argument("robot", metavar="ROBOT", help=f"a walker: {', '.join(WALKERS)}, or a sagittal walker's URDF "
                   "path")
    w.add_argument("--slope", default="3deg", help="downhill slope: 3deg or 0.05 (radians) (3deg)")
    w.add_argument("--steps", type=int, default=6, metavar="N", help="steps walked for --html, 1 to 10000 (6)")
    w.add_argument("--html", type=Path, metavar="PATH",
                   help="write the playback of --steps steps as one HTML file (.html)")
    w.add_argument("--plot", type=Path, metavar="PATH", help="write the limit cycle in phase space (.png)")
    w.add_argument("--sweep", metavar="FROM:TO:STEP",
                   help="also sweep the slope [deg], e.g. 4:5.2:0.1 (at most 1000 slopes)")
    w.add_argument("--plot-sweep", type=Path, metavar="PATH", help="write the sweep's period diagram (.png)")
    w.add_argument("--continue", dest="continue_", metavar="NAME=FROM:TO",
                   help="continue the gait family over a parameter through its bifurcations instead: slope=0.5:5.5deg "
                   "(deg or radians), or a model keyword, m_hip=8:12 (at --slope)")
    w.add_argument("--table", type=Path, metavar="PATH",
                   help="with --continue: write the gait table (.csv, or .json for JSON)")
    w.add_argument("--plot-family", type=Path, metavar="PATH",
                   help="with --continue: write the bifurcation diagram (.png)")
    w.add_argument("--json", action="store_true", help="print JSON")
    from bundleimpact.legged._cli import add_parsers

    add_parsers(sub)
    return p


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _guard_table(res: Analysis, asked: tuple[int, int] | None = None) -> list[str]:
    """The guards' verdicts, one row each; a reason shared by every guard is said once.

    ``asked`` is (joints, frames) as requested: where none were found, a count of 0 is the reason given.
    """
    names = [g.name for g in res.guards]
    if not names:
        joints, frames = (None, None) if asked is None else asked
        why = ["--joints 0" if joints == 0 else "no joint limits", "--frames 0" if frames == 0 else
               "no end frame that moves"]
        return [f"\nguards: none ({' and '.join(why)})"]
    shown = ", ".join(names[:8]) + (f", ... ({len(names)} in all)" if len(names) > 8 else "")
    reasons = {cli_words(rep) for rep in res.reports if isinstance(rep, str)}
    if len(reasons) == 1 and len(res.reports) == len(names) and all(isinstance(r, str) for r in res.reports):
        reason = reasons.pop()
        return [f"\nguards ({shown}): not classified: {reason}"]
    header = ("guard", "vertical", "horizontal", "interior", "exterior", "connection", "|ver n|", "|hor n|", "A+ vs A-")
    rows: list[tuple[str, ...]] = []
    for guard, rep in zip(res.guards, res.reports, strict=True):
        if isinstance(rep, Classification):
            jump = rep.preserved_residual if rep.connection != "reversed" else rep.reversed_residual
            rows.append((guard.name, _yes(rep.vertical), _yes(rep.horizontal), _yes(rep.interior),
                         f"{_yes(rep.exterior)} ({rep.exterior_fraction:.0%})", rep.connection,
                         f"{rep.vertical_residual:.1e}", f"{rep.horizontal_residual:.1e}", f"{jump:.1e}"))
        else:
            rows.append((guard.name, f"not classified: {cli_words(rep)}"))
    table = [header] + [r for r in rows if len(r) == len(header)]
    widths = [max(len(str(x)) for x in col) for col in zip(*table, strict=True)]
    widths[0] = max(widths[0], *(len(r[0]) for r in rows))
    lines = ["\nguards (elastic impacts; residuals: the metric normal n's vertical and horizontal parts, "
             "and the jump of the connection):"]
    for row in (header, *rows):
        if len(row) != len(header):  # an error: the guard, then its one-line reason
            lines.append(f"  {row[0].ljust(widths[0])}  {row[1]}")
            continue
        lines.append("  " + "  ".join(str(x).ljust(w) for x, w in zip(row, widths, strict=True)).rstrip())
    return lines


def format_analysis(res: Analysis, *, asked: tuple[int, int] | None = None) -> str:
    """The analysis as readable text tables, in the command line's words; ``asked``: the (joints, frames) guard
    counts requested."""
    r, alg = res.robot, res.algebra
    g = r.model.gravity.linear
    lines = [
        f"robot      {r.name}  (root {r.root}, nq {r.model.nq}, nv {r.model.nv}, "
        f"pose {r.default_pose or 'neutral'}, gravity [{g[0]:g} {g[1]:g} {g[2]:g}] m/s^2)",
        f"symmetries dim {alg.dim}: {', '.join(alg.names) if alg.names else 'none'}",
    ]
    by_cause: dict[str, list[str]] = {}
    for name, (cause, _) in alg.broken.items():
        by_cause.setdefault(cause, []).append(name)
    for cause, names in by_cause.items():
        shown = ", ".join(names[:8]) + (f", ... ({len(names)} in all)" if len(names) > 8 else "")
        lines.append(f"broken by {cause}: {shown}")
    if alg.massless:
        lines.append(f"massless joints (left out): {', '.join(alg.massless)}")
    lines += [f"note: {cli_words(n)}" for n in res.notes if not any(n == rep for rep in res.reports)]
    if res.locked_inertia is not None:
        pose = r.default_pose or "neutral"
        lines.append(f"\nlocked inertia at {pose} ([kg], [kg m], [kg m^2]; basis {', '.join(alg.names)}):")
        lines += _matrix_rows(res.locked_inertia)
    return "\n".join(lines + _guard_table(res, asked))


def _matrix_rows(a: np.ndarray, digits: int = 6) -> list[str]:
    """A matrix as aligned rows of ``digits`` significant figures, whatever its scale (a 2e-5 kg m^2 inertia
    is not printed as 0); entries below 1e-12 of the largest are rounding and print as 0."""
    scale = float(np.abs(a).max()) if a.size else 0.0
    cells = [[("0" if abs(x) <= 1e-12 * scale else f"{x:.{digits}g}") for x in row] for row in a.tolist()]
    width = max((len(c) for row in cells for c in row), default=1)
    return ["  [" + "  ".join(c.rjust(width) for c in row) + "]" for row in cells]


def _robots(args: argparse.Namespace) -> int:
    rows = []
    for name in available_robots():
        with warnings.catch_warnings():  # a listing: what load warns about is for the commands that use the robot
            warnings.simplefilter("ignore")
            r = load(name)
        rows.append({"name": name, "nq": r.model.nq, "nv": r.model.nv, "root": r.root,
                     "pose": r.default_pose or "neutral"})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'name':<16} {'nq':>3} {'nv':>3}  {'root':<10} pose")
        for row in rows:
            print(f"{row['name']:<16} {row['nq']:>3} {row['nv']:>3}  {row['root']:<10} {row['pose']}")
    return 0


def _analyse(args: argparse.Namespace) -> int:
    joints = inputs.count(args.joints, "--joints", minimum=0)
    frames = inputs.count(args.frames, "--frames", minimum=0)
    samples = int(inputs.real(inputs.count(args.samples, "--samples"), "--samples", high=MAX_SAMPLES))
    seed = inputs.count(args.seed, "--seed", minimum=0)
    robot = load_robot(args)
    res = analyse(robot, max_joints=joints, max_frames=frames, samples=samples, seed=seed)
    print(to_json(analysis_dict(res)) if args.json else format_analysis(res, asked=(joints, frames)))
    return 0


def analysis_dict(res: Analysis) -> dict:
    """`Analysis.as_dict` with its notes and refusals in the command line's words (`cli_words`)."""
    out = res.as_dict()
    out["notes"] = [cli_words(n) for n in out["notes"]]
    for guard in out["guards"]:
        if "error" in guard:
            guard["error"] = cli_words(guard["error"])
    return out


def _join_negative_values(argv: list[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--slope -3deg`` as ``--slope=-3deg``: argparse takes a value starting with '-' for an option.

    Only values that start like a number (``-3``, ``-.5``, ``-1e-3``, ``-inf``, ``-nan``) and follow an
    option that takes a value are joined, so a forgotten value still reads as a missing one.
    """
    takes_value: set[str] = set()
    parsers = [parser]
    while parsers:
        for action in parsers.pop()._actions:
            if isinstance(action, argparse._SubParsersAction):
                parsers += list(action.choices.values())
            elif action.option_strings and action.nargs is None:
                takes_value.update(action.option_strings)
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in takes_value and i + 1 < len(argv) and _NEGATIVE_NUMBER.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _one_line(text: object, limit: int | None = None) -> str:
    """``text`` on one line (whitespace collapsed), cut to ``limit`` characters if given."""
    line = " ".join(str(text).split())
    return line if limit is None or len(line) <= limit else line[: limit - 3] + "..."


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's last flush cannot fail on a closed pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # not a real file (captured in tests): nothing will be flushed to a pipe
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Exit codes: 0 success; 1 (`EXIT_ERROR`) a refused input (a `BundleImpactError`) or a path
    that cannot be read or written (`OS_ERRORS`), one line on stderr; 2 a usage error or an
    internal error (a bug: one line asking for a report with ``--debug``, which shows the
    traceback); 130 Ctrl-C, one line naming the files already written (they are kept); 141 a
    closed stdout pipe (``| head``), silently.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["study"] or argv[:2] == ["--debug", "study"]:  # its own parser and runner
        from bundleimpact.studies.cli import main as study_main

        return study_main(argv[1:] if argv[0] == "study" else ["--debug", *argv[2:]])
    parser = _parser()
    args = parser.parse_args(_join_negative_values(argv, parser))
    args.written = []  # files the command finished writing, named if it is interrupted
    from bundleimpact import _cli_run as cli_run

    commands = {"robots": _robots, "analyse": _analyse, "analyze": _analyse, "simulate": cli_run.simulate_command,
                "walk": cli_run.walk_command}
    from bundleimpact.legged import _cli as legged_cli

    commands.update(scenario=legged_cli.scenario_command, touchdown=legged_cli.touchdown_command)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _run(commands[args.command], args)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """A warning as one line on stderr in the command line's words (`cli_words`), without the source line Python
    adds."""
    print(f"bundleimpact: warning: {cli_words(_one_line(message))}", file=sys.stderr)


def _run(command, args: argparse.Namespace) -> int:  # noqa: ANN001, C901
    """``command(args)`` with the errors turned into one line and an exit code (see `main`)."""
    error: BaseException
    try:
        code = command(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        kept = f"; kept {', '.join(str(p) for p in args.written)}" if args.written else ""
        print(f"{chr(10) if sys.stderr.isatty() else ''}bundleimpact: interrupted{kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BundleImpactError as exc:
        error, message, code = exc, cli_words(_one_line(exc)), EXIT_ERROR
    except OSError as exc:
        error = exc
        if exc.errno not in OS_ERRORS and not isinstance(exc, FileNotFoundError | PermissionError):
            message, code = _internal(exc), EXIT_INTERNAL
        elif exc.filename:
            why = exc.strerror or "cannot use"
            if why == os.strerror(exc.errno or 0):  # the system's sentence: lower case inside ours
                why = why[:1].lower() + why[1:]
            message, code = f"{why}: {exc.filename}", EXIT_ERROR
        else:
            message, code = _one_line(exc), EXIT_ERROR
    except Exception as exc:  # a bug: say so, and how to report it
        error, message, code = exc, _internal(exc), EXIT_INTERNAL
    if getattr(args, "debug", False):
        traceback.print_exception(error)
    print(f"bundleimpact: error: {message}", file=sys.stderr)
    return code


def _internal(exc: BaseException) -> str:
    return (f"internal error ({type(exc).__name__}: {_one_line(exc, 200)}); please report it with the output "
            "of the same command run with --debug")


if __name__ == "__main__":
    sys.exit(main())
