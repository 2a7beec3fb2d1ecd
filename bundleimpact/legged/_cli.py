"""The ``bundleimpact scenario`` and ``bundleimpact touchdown`` subcommands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bundleimpact import _inputs as inputs
from bundleimpact._cli_run import output_path, writing
from bundleimpact.errors import InvalidInputError
from bundleimpact.groups import FREE_FLYER_KINDS
from bundleimpact.legged.scenarios import SCENARIOS, run_scenario


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``scenario`` and ``touchdown`` to the subcommands ``sub``."""
    names = ", ".join(SCENARIOS)
    for command, text in (("scenario", "run a scenario on a catalog robot (drop, land, stand, trot)"),
                          ("touchdown", "the touchdown report of a scenario: impulses, energy, momentum and "
                                        "connection jumps, the paper's verdicts")):
        p = sub.add_parser(command, help=text, description=f"{text}. Scenarios: {names}.")
        p.add_argument("name", metavar="NAME", help=f"one of: {names}")
        p.add_argument("--t-final", type=float, metavar="T", help="simulated time [s] (the scenario's default)")
        p.add_argument("--group", default="se2", help="free-flyer group of the report: se2, yaw, translations, se3")
        p.add_argument("--json", action="store_true", help="print JSON")
        p.add_argument("--html", metavar="PATH", help="write the playback as one HTML file (.html)")
        p.add_argument("--plot", metavar="PATH", help="write the touchdown report over time (.png)")


def _common(args: argparse.Namespace, summary_only: bool) -> int:
    t_final = None if args.t_final is None else inputs.positive(args.t_final, "--t-final")
    if args.group not in FREE_FLYER_KINDS:
        raise InvalidInputError(f"--group must be one of {', '.join(FREE_FLYER_KINDS)}, got {args.group!r}")
    html = output_path(Path(args.html), "--html", "html") if args.html else None  # refused before the run, not after
    plot = output_path(Path(args.plot), "--plot", "png") if args.plot else None
    run = run_scenario(args.name, t_final=t_final, group=args.group)
    report = run.report()
    result = run.result
    if html:
        from bundleimpact.view.playback import save_html

        with writing(html):
            args.written.append(str(save_html(result, html, guards=run.guards)))
    if plot:
        from bundleimpact.view.touchdown import plot_touchdowns

        with writing(plot):
            args.written.append(str(plot_touchdowns(report, plot)))
    feet = run.scenario.feet
    summary = {"scenario": args.name, "robot": run.scenario.robot, "status": str(result.status),
               "message": result.message, "t_final": result.t_final, "dynamics_calls": result.aba_calls,
               "touchdowns": {f: report.touchdowns(f) for f in feet},
               "lift_offs": {f: report.lift_offs(f) for f in feet}, "deepest_foot": run.deepest()}
    if args.json:
        out = summary if summary_only else {**summary, "report": report.as_dict()}
        print(json.dumps(out, indent=1))
        return 0
    print(f"{args.name}: {result.status} at t = {result.t_final:g} s ({result.message})")
    print(f"  touchdowns {summary['touchdowns']}, lift-offs {summary['lift_offs']}, "
          f"deepest foot {summary['deepest_foot']:.2e} m, {result.aba_calls} dynamics calls")
    if not summary_only:
        print(report)
    for path in args.written:
        print(f"wrote {path}")
    return 0


def scenario_command(args: argparse.Namespace) -> int:
    """``bundleimpact scenario NAME``: run it, print its status and touchdown counts."""
    return _common(args, summary_only=True)


def touchdown_command(args: argparse.Namespace) -> int:
    """``bundleimpact touchdown NAME``: run it and print its touchdown report."""
    return _common(args, summary_only=False)
