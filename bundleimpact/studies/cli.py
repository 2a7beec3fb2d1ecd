"""``bundleimpact study SPEC.toml``: run a study (resuming its store) from the command line.

The lead wires it as a subcommand with one line: ``main(argv)`` parses the
arguments after ``study`` and returns the exit code.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from bundleimpact._cli_run import progress_bar
from bundleimpact.errors import BundleImpactError


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors in one line (as the other subcommands)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser(prog: str = "bundleimpact study") -> argparse.ArgumentParser:
    """The subcommand's arguments."""
    p = _Parser(
        prog=prog,
        description="Run the study described by SPEC (a TOML file, e.g. one of bundleimpact/studies/specs) on Dask "
        "and write it to a Zarr store chunk by chunk; a rerun resumes, computing only the missing chunks.",
    )
    p.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    p.add_argument("spec", metavar="SPEC", help="a shipped study's name (compass_gait_basin, compass_gait_atlas, "
                   "solo12_drop) or the study's TOML file")
    p.add_argument("--store", metavar="DIR", help="the Zarr store (default: SPEC's name with .zarr, here)")
    p.add_argument("--scheduler", default="local", metavar="ADDRESS",
                   help="'local' (a LocalCluster, the default), 'serial', or a running Dask scheduler's address")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="LocalCluster worker processes (2)")
    p.add_argument("--plot", metavar="PNG", help="then draw the study's picture (basin panels, or the atlas)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the subcommand; returns the exit code, as the other subcommands' (`bundleimpact.cli.main`).

    Errors are one line on stderr: code 1 for a refused input or a refusing file system, 2 for an internal
    error (a bug: the line asks for a report with ``--debug``, which also prints the traceback); Ctrl-C: 130.
    """
    from bundleimpact.studies.run import run_study
    from bundleimpact.studies.spec import load_spec

    args = parser().parse_args(argv)
    store = Path(args.store) if args.store else Path(Path(args.spec).stem + ".zarr")
    bar = progress_bar("study")
    try:
        study = load_spec(args.spec)
        if args.plot:  # a picture that cannot be written is refused before the study runs
            from bundleimpact._files import output_path

            output_path(args.plot, "plot path")
        report = run_study(study, store, scheduler=args.scheduler, n_workers=args.workers,
                           progress=None if bar is None else (lambda k, n: bar(k / n)))
        if args.plot:
            from bundleimpact.studies.plots import plot_study
            from bundleimpact.studies.store import open_result

            plot_study(open_result(store), args.plot)
    except BundleImpactError as exc:
        _traceback(args, exc)
        text = " ".join(str(exc).split()).replace("n_workers must", "--workers must")  # the option's name here
        print(f"bundleimpact: error: {text}", file=sys.stderr)
        return 1
    except OSError as exc:  # a store or picture the system refuses (full disk, read-only, permission)
        _traceback(args, exc)
        where = f": {exc.filename}" if exc.filename else ""
        print(f"bundleimpact: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"bundleimpact: interrupted; the chunks written are kept in {str(store)!r}: rerun to resume",
              file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so, and how to report it (as bundleimpact.cli)
        _traceback(args, exc)
        print(f"bundleimpact: error: internal error ({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); "
              "please report it with the output of the same command run with --debug", file=sys.stderr)
        return 2
    print(f"{study.name}: {report.computed} chunks computed, {report.skipped} already there, of {report.total}, "
          f"in {report.seconds:.1f} s ({report.scheduler}); load with "
          f"xarray.open_zarr({str(store)!r}, mask_and_scale=False)")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def _traceback(args: argparse.Namespace, exc: BaseException) -> None:
    """The full traceback on stderr, with ``--debug``."""
    if args.debug:
        traceback.print_exception(exc)


if __name__ == "__main__":
    sys.exit(main())
