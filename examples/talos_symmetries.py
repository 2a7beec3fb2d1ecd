"""The symmetries of the humanoid Talos, with and without gravity, and what its foot strikes do to them.

Finds the symmetry algebra of Talos' Lagrangian (se(2) under gravity, se(3) in
zero gravity), prints the locked inertia at the half-sitting pose, and
classifies the left foot's height guard under both bundles: interior (the
connection is kept) for SE(2), exterior (it changes) for SE(3). Writes the
analysis as JSON.

    python examples/talos_symmetries.py out/talos_symmetries.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import bundleimpact as bi


def main(output: Path, samples: int = 6) -> dict:
    result = {}
    for label, gravity in (("gravity", None), ("zero gravity", 0)):
        talos = bi.load("talos", gravity=gravity)
        algebra = bi.find_symmetries(talos)
        print(f"talos, {label}: {algebra}")
        causes = sorted({cause for cause, _ in algebra.broken.values()})
        for cause in causes:
            names = [n for n, (c, _) in algebra.broken.items() if c == cause]
            print(f"  broken by {cause}: {len(names)} directions, e.g. {', '.join(names[:4])}")
        bundle = bi.Bundle(talos, algebra.group)
        with np.printoptions(precision=3, suppress=True):
            print(f"  locked inertia at half_sitting:\n{bundle.locked_inertia(np.array(talos.q0))}")
        foot = bi.FrameGuard(talos, "left_sole_link", normal=[0, 0, 1], offset=0.0)
        rep = bi.classify(bundle, foot, samples=samples)
        print(f"  left foot height: vertical={rep.vertical} exterior={rep.exterior} connection={rep.connection} "
              f"(|A+ - A-|/|A-| <= {rep.preserved_residual:.1e})\n")
        result[label] = {"algebra": list(algebra.names), "foot": rep.as_dict()}
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2))
    print(f"wrote {output}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/talos_symmetries.json"))
    parser.add_argument("--samples", type=int, default=6, help="points sampled on the guard")
    args = parser.parse_args()
    main(args.output, args.samples)
