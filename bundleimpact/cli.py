"""The ``bundleimpact`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bundleimpact import __version__
from bundleimpact.analysis import Analysis, analyse
from bundleimpact.classify import Classification
from bundleimpact.errors import BundleImpactError, InvalidInputError
from bundleimpact.robot import available_robots, load


def _robot_arguments(p: argparse.ArgumentParser) -> None:
    """ROBOT, --root and --zero-gravity, shared by the subcommands that load any robot."""
    p.add_argument("robot", metavar="ROBOT", help="a name from 'bundleimpact robots' or a URDF path")
    p.add_argument("--root", choices=("fixed", "free-flyer", "planar"), help="root joint (default: the catalog's)")
    p.add_argument("--zero-gravity", action="store_true", help="without gravity")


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
    _robot_arguments(a)
    a.add_argument("--joints", type=int, default=3, metavar="N", help="joint-limit guards to classify (3)")
    a.add_argument("--frames", type=int, default=4, metavar="N", help="end-frame height guards (4)")
    a.add_argument("--samples", type=int, default=6, metavar="N", help="points sampled on each guard (6)")
    a.add_argument("--seed", type=int, default=0, help="random seed (0)")
    a.add_argument("--json", action="store_true", help="print JSON instead of tables")

    sm = sub.add_parser(
        "simulate",
        help="a hybrid run with guards from the command line, saved as .npz (and --html)",
        description="Simulate ROBOT from its reference pose (or --pose neutral, --set, --vel, --drop) with "
        "impacts on the guards given by --guard, log the momentum map and connection jumps of --group at each "
        "impact, and save the result (a .npz that bundleimpact.io.load_result reads back exactly).",
        epilog="guards: JOINT>=VALUE, JOINT<=VALUE (joint limits), FRAME.z>=VALUE (a frame's point above a plane; "
        "x, y, z, -x, ... name the normal), com.x<=VALUE (the centre of mass). Example: bundleimpact simulate "
        "pendulum_cart --guard 'theta>=-0.5' --guard 'theta<=0.5' --vel theta=3 --t-final 5 --html cart.html",
    )
    _robot_arguments(sm)
    sm.add_argument("--guard", action="append", default=[], metavar="SPEC", help="an impact surface (repeatable)")
    sm.add_argument("--restitution", type=float, metavar="E", help="restitution in [0, 1] (1; strikes: 0)")
    sm.add_argument("--strike", choices=("none", "point", "planar", "flat"), default="none",
                    help="frame guards become plastic strikes that pin the frame (a foot): this contact kind")
    sm.add_argument("--pose", choices=("reference", "neutral"), default="reference", help="initial configuration")
    sm.add_argument("--set", action="append", default=[], metavar="JOINT=VALUE", help="initial joint position")
    sm.add_argument("--vel", action="append", default=[], metavar="NAME=VALUE",
                    help="initial joint rate, or base rate vx, vy, vz, wx, wy, wz (local frame)")
    sm.add_argument("--drop", type=float, metavar="H", help="lift a free-flyer so its lowest guarded frame is H m up")
    sm.add_argument("--group", default="auto", help="bundle logged at impacts: auto, none, se2, se3, translations, "
                    "... or joints:NAME,NAME (auto)")
    sm.add_argument("--t-final", type=float, default=2.0, metavar="T", help="end time [s] (2)")
    sm.add_argument("--rtol", type=float, default=1e-10, help="integrator tolerance (1e-10)")
    sm.add_argument("--max-impacts", type=int, default=1000, help="impact cap (1000)")
    sm.add_argument("-o", "--output", type=Path, metavar="PATH", help="result file (.npz; default out/ROBOT.npz)")
    sm.add_argument("--html", type=Path, metavar="PATH", help="also write the meshcat playback as one HTML file")
    sm.add_argument("--fps", type=float, default=30.0, help="playback frames per second (30)")
    sm.add_argument("--json", action="store_true", help="print the run summary as JSON")

    w = sub.add_parser(
        "walk",
        help="the passive gait of a walker on a slope: limit cycle, stability, --html, --plot",
        description="Find the limit cycle of a sagittal walker (compass_gait, rimless_wheel) on a slope by "
        "Newton's method on the Poincare return map (slope translation and leg swap quotiented out), and print "
        "its period, step length, speed, Floquet multipliers and the energy lost per strike.",
    )
    w.add_argument("robot", metavar="ROBOT", help="compass_gait or rimless_wheel")
    w.add_argument("--slope", default="3deg", help="slope: 3deg or 0.05 (radians) (3deg)")
    w.add_argument("--steps", type=int, default=6, help="steps walked for --html (6)")
    w.add_argument("--html", type=Path, metavar="PATH", help="write the playback of --steps steps as one HTML file")
    w.add_argument("--plot", type=Path, metavar="PATH", help="write the limit cycle in phase space (PNG)")
    w.add_argument("--sweep", metavar="FROM:TO:STEP", help="also sweep the slope [deg], e.g. 4:5.2:0.1")
    w.add_argument("--plot-sweep", type=Path, metavar="PATH", help="write the sweep's period diagram (PNG)")
    w.add_argument("--json", action="store_true", help="print JSON")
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
            rows.append((guard.name, f"not classified: {rep}"))
    if rows:
        table = [header] + [r for r in rows if len(r) == len(header)]
        widths = [max(len(str(x)) for x in col) for col in zip(*table, strict=True)]
        widths[0] = max(widths[0], *(len(r[0]) for r in rows))
        lines.append("\nguards (elastic impacts; residuals: the metric normal n's vertical and horizontal parts, "
                     "and the jump of the connection):")
        for row in (header, *rows):
            if len(row) != len(header):  # an error: the guard, then its one-line reason
                lines.append(f"  {row[0].ljust(widths[0])}  {row[1]}")
                continue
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


def _simulate(args: argparse.Namespace) -> int:
    from bundleimpact import cli_run
    from bundleimpact.io import save_result
    from bundleimpact.simulate import simulate

    robot = load(args.robot, root=args.root, gravity=0 if args.zero_gravity else None)
    guards = [cli_run.parse_guard(robot, g) for g in args.guard]
    q0, v0 = cli_run.initial_state(robot, args, guards)
    result = simulate(robot, q0, v0, t_final=args.t_final, guards=cli_run.resets_for(robot, guards, args),
                      bundle=cli_run.bundle_for(robot, args.group), rtol=args.rtol, atol=args.rtol,
                      max_impacts=args.max_impacts, progress=cli_run.progress_bar("simulating"))
    output = args.output or Path("out") / f"{robot.name}.npz"
    output.parent.mkdir(parents=True, exist_ok=True)
    saved = save_result(result, output)
    html = None
    if args.html:
        from bundleimpact.playback import save_html

        args.html.parent.mkdir(parents=True, exist_ok=True)
        html = save_html(result, args.html, fps=args.fps, guards=guards)
    if args.json:
        print(json.dumps(dict(cli_run.summary(result), output=str(saved), html=str(html) if html else None), indent=2))
    else:
        print(cli_run.format_run(result, saved, html))
    return 0 if result.status not in ("failure",) else 1


def _walk(args: argparse.Namespace) -> int:
    import math

    from bundleimpact import cli_run
    from bundleimpact.gait import find_limit_cycle, slope_sweep
    from bundleimpact.walking import Walker

    robot = load(args.robot)
    slope = cli_run.parse_slope(args.slope)
    cycle = find_limit_cycle(robot, slope=slope)
    out = {
        "robot": robot.name, "slope_deg": math.degrees(slope), "period": cycle.period,
        "step_length": cycle.step_length, "speed": cycle.speed, "energy_loss": cycle.energy_loss,
        "stable": cycle.stable, "multipliers": [[float(m.real), float(m.imag)] for m in cycle.multipliers],
        "fixed_point": cycle.fixed_point.tolist(), "residual": cycle.residual,
    }
    if args.html:
        from bundleimpact.guards import FrameGuard
        from bundleimpact.playback import save_html
        from bundleimpact.walking import slope_frame

        walker = Walker(robot, slope)
        run = walker.walk(cycle.fixed_point, steps=args.steps)
        n, _ = slope_frame(slope)
        feet = [FrameGuard(robot, f, n, 0.0) for f in walker.spec.feet]  # the slope, and markers at footfalls
        args.html.parent.mkdir(parents=True, exist_ok=True)
        out["html"] = str(save_html(run, args.html, guards=feet, title=f"{robot.name} on a "
                                    f"{math.degrees(slope):g} deg slope"))
    if args.plot:
        from bundleimpact.plots import plot_limit_cycle

        args.plot.parent.mkdir(parents=True, exist_ok=True)
        out["plot"] = str(plot_limit_cycle(cycle, args.plot))
    if args.sweep:
        try:
            lo, hi, step = (float(x) for x in args.sweep.split(":"))
        except ValueError as exc:
            raise InvalidInputError(f"cannot read --sweep {args.sweep!r}: write FROM:TO:STEP in degrees") from exc
        slopes = np.radians(np.arange(lo, hi + 0.5 * step, step))
        bar = cli_run.progress_bar("sweeping")
        sweep = slope_sweep(robot, slopes, progress=None if bar is None else (lambda k, n: bar(k / n)))
        out["sweep"] = {"slopes_deg": np.degrees(sweep.slopes).tolist(), "periods": [p.tolist() for p in sweep.periods],
                        "falls_deg": np.degrees(sweep.falls).tolist()}
        if args.plot_sweep:
            from bundleimpact.plots import plot_bifurcation

            args.plot_sweep.parent.mkdir(parents=True, exist_ok=True)
            out["plot_sweep"] = str(plot_bifurcation(sweep, args.plot_sweep))
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        mult = ", ".join(f"{abs(m):.4f}" for m in cycle.multipliers)
        lines = [
            f"{robot.name} on a {out['slope_deg']:g} deg slope: {'stable' if cycle.stable else 'UNSTABLE'} "
            f"period-one gait",
            f"  period       {cycle.period:.6f} s",
            f"  step length  {cycle.step_length:.6f} m",
            f"  speed        {cycle.speed:.6f} m/s",
            f"  energy lost  {cycle.energy_loss:.6f} J per strike",
            f"  |multipliers| {mult}",
        ]
        for key in ("html", "plot", "plot_sweep"):
            if key in out:
                lines.append(f"wrote {out[key]}")
        if "sweep" in out:
            for s_deg, periods in zip(out["sweep"]["slopes_deg"], out["sweep"]["periods"], strict=True):
                distinct = sorted({round(p, 4) for p in periods})
                lines.append(f"  sweep {s_deg:5.2f} deg: {len(distinct)} distinct step periods "
                             f"{', '.join(f'{p:.4f}' for p in distinct[:6])}{' ...' if len(distinct) > 6 else ''}")
        print("\n".join(lines))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors: one line on stderr, code 1)."""
    args = _parser().parse_args(argv)
    try:
        commands = {"robots": _robots, "analyse": _analyse, "analyze": _analyse, "simulate": _simulate, "walk": _walk}
        return commands[args.command](args)
    except (BundleImpactError, FileNotFoundError, OSError, ValueError) as exc:
        if args.debug:
            traceback.print_exc()
        print(f"bundleimpact: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
