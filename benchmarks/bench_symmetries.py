"""Wall time of `bundleimpact.find_symmetries` with a free-flyer root, per robot.

Each robot is loaded once and discovery runs ``--repeat`` times in this process;
the times, their median and the algebra found are printed. Run it with the
default OpenBLAS threads and with ``OPENBLAS_NUM_THREADS=1`` to compare: discovery
pins BLAS to one thread itself, so on a loaded machine the two should agree.

    .venv/bin/python benchmarks/bench_symmetries.py [--repeat 3] [anymal talos tiago_dual ...]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import statistics
import time

import bundleimpact as bi

_ERD = "cmeel.prefix/share/example-robot-data/robots"
PATHS = {"tiago_dual": "tiago_description/robots/tiago_dual.urdf"}
"""Robots outside the catalog, by their path in example-robot-data."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["anymal", "talos", "tiago_dual"])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    erd = importlib.metadata.distribution("example-robot-data").locate_file(_ERD)
    for name in args.robots:
        robot = bi.load(str(erd / PATHS[name]) if name in PATHS else name, root="free-flyer")
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            algebra = bi.find_symmetries(robot)
            times.append(time.perf_counter() - start)
        shown = " ".join(f"{t:.3f}" for t in times)
        print(f"{name:12s} nv {robot.model.nv:3d}  {shown} s  median {statistics.median(times):.3f} s  "
              f"dim {algebra.dim} ({algebra.samples} samples)")


if __name__ == "__main__":
    main()
