"""The ``bundleimpact`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence

import numpy as np

from bundleimpact import __version__
from bundleimpact.analysis import Analysis, analyse
from bundleimpact.classify import Classification
from bundleimpact.errors import BundleImpactError
from bundleimpact.robot import available_robots, load


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="bundleimpact",
        description="The geometry of impacts on robots with symmetry: symmetry groups, the mechanical "
        "connection of Q -> Q/G, and the classification of impact surfaces.",
    )
    p.add_argument("--version", action="version", version=f"bundleimpact {__version__}")
    p.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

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
    a.add_argument("robot", metavar="ROBOT", help="a name from 'bundleimpact robots' or a URDF path")
    a.add_argument("--root", choices=("fixed", "free-flyer", "planar"), help="root joint (default: the catalog's)")
    a.add_argument("--zero-gravity", action="store_true", help="analyse without gravity")
    a.add_argument("--joints", type=int, default=3, metavar="N", help="joint-limit guards to classify (3)")
    a.add_argument("--frames", type=int, default=4, metavar="N", help="end-frame height guards (4)")
    a.add_argument("--samples", type=int, default=6, metavar="N", help="points sampled on each guard (6)")
    a.add_argument("--seed", type=int, default=0, help="random seed (0)")
    a.add_argument("--json", action="store_true", help="print JSON instead of tables")
    return p


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def format_analysis(res: Analysis) -> str:
    """The analysis as readable text tables."""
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
    if res.locked_inertia is not None:
        pose = r.default_pose or "neutral"
        lines.append(f"\nlocked inertia at {pose} ([kg], [kg m], [kg m^2]; basis {', '.join(alg.names)}):")
        with np.printoptions(precision=4, suppress=True, linewidth=120):
            lines += ["  " + row for row in str(res.locked_inertia).splitlines()]
    header = ("guard", "vertical", "horizontal", "interior", "exterior", "connection", "|ver n|", "|hor n|", "A+ vs A-")
    rows = []
    for guard, rep in zip(res.guards, res.reports, strict=True):
        if isinstance(rep, Classification):
            jump = rep.preserved_residual if rep.connection != "reversed" else rep.reversed_residual
            rows.append((guard.name, _yes(rep.vertical), _yes(rep.horizontal), _yes(rep.interior),
                         f"{_yes(rep.exterior)} ({rep.exterior_fraction:.0%})", rep.connection,
                         f"{rep.vertical_residual:.1e}", f"{rep.horizontal_residual:.1e}", f"{jump:.1e}"))
        else:
            rows.append((guard.name, rep, "", "", "", "", "", "", ""))
    if rows:
        widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
        lines.append("\nguards (elastic impacts; residuals: the metric normal n's vertical and horizontal parts, "
                     "and the jump of the connection):")
        for row in (header, *rows):
            lines.append("  " + "  ".join(str(x).ljust(w) for x, w in zip(row, widths, strict=True)).rstrip())
    return "\n".join(lines)


def _robots(args: argparse.Namespace) -> int:
    rows = []
    for name in available_robots():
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
    robot = load(args.robot, root=args.root, gravity=0 if args.zero_gravity else None)
    res = analyse(robot, max_joints=args.joints, max_frames=args.frames, samples=args.samples, seed=args.seed)
    print(json.dumps(res.as_dict(), indent=2) if args.json else format_analysis(res))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors: one line on stderr, code 1)."""
    args = _parser().parse_args(argv)
    try:
        return {"robots": _robots, "analyse": _analyse, "analyze": _analyse}[args.command](args)
    except (BundleImpactError, FileNotFoundError, OSError, ValueError) as exc:
        if args.debug:
            traceback.print_exc()
        print(f"bundleimpact: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
