"""The corpus of real robot descriptions, run as a new user runs them, with a verdict per case.

Every URDF file that example-robot-data ships (found by walking its robots
folder) and every model of ``icub-models`` (when installed: the test extra
installs it), each in three modes: the URDF's own fixed root, a free-flyer root,
and a free-flyer without gravity. A case runs ``bi.load``, ``bi.find_symmetries``,
``bi.analyse`` (the CLI's ``analyse``) and ``bi.Bundle`` on the group found, then
checks what came out:

- the locked inertia at q0 is finite, symmetric and positive definite;
- every reported symmetry conserves its momentum map along a short free
  simulation (``bi.simulate``, no guards) started at a configuration and
  velocity drawn here, independently of the library's own sampler;
- no name is both in ``algebra.names`` and ``algebra.broken``;
- no NaN in the algebra or in a classification.

A case ends "ok" (a plausible result), "refused" (a `BundleImpactError` in one
line that quotes no library internals) or with a defect: "traceback" (any other
exception), "raw message" (a multi-line message, numpy / scipy / pinocchio
internals, or lines printed on stderr by the URDF parser), "wrong symmetry" (a
reported symmetry fails a check above), "bad result" (NaN, a simulation that
cannot start, a locked inertia that is not positive definite) or "hang" (over
`TIMEOUT` s).

BLAS runs on one thread here (``threadpoolctl``, when installed): on a loaded
2-core machine OpenBLAS threads make ``find_symmetries``' SVD up to 100x slower.

Run ``python tests/corpus.py`` for the summary table (``--verbose`` for every case,
``--only SUBSTRING`` to select files).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import math
import os
import signal
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

import bundleimpact as bi

MODES = ("fixed", "free-flyer", "free-flyer-g0")
"""fixed: the URDF as written; free-flyer: a floating base; free-flyer-g0: the same without gravity."""

TIMEOUT = 30.0
"""Seconds a case may take before it counts as a hang."""

T_FINAL = 0.02
"""Length [s] of the free simulation along which the momentum map must be conserved."""

CONSERVATION_TOL = 1e-7
r"""Largest drift of the momentum map, relative to its bound :math:`\sqrt{\lambda_{max}(\mathbb I)}\,|v|_M`."""

RAW_PHRASES = (
    "did not match C++ signature",
    "wrong argument size",
    "SVD did not converge",
    "need at least one array",
    "Traceback",
    "Python argument types",
    "allow_pickle",
    "LinAlgError",
    "object arrays",
    "could not broadcast",
    "operands could not",
    "index out of",
    "Eigen",
)
"""Fragments of numpy, scipy and pinocchio messages that must never reach a user."""

MAX_MESSAGE = 1000
"""Longest readable one-line message, in characters (the issue saw errors of several kilobytes)."""

DEFECTS = ("traceback", "raw message", "wrong symmetry", "bad result", "hang")
"""Kinds of outcome that are defects (ok and refused are not)."""


@dataclass(frozen=True)
class Case:
    """One URDF file in one mode.

    Attributes:
        source: The package it comes from ("erd", "icub").
        relative: Its path inside that package's robots folder.
        path: Its absolute path.
        mode: One of `MODES`.
    """

    source: str
    relative: str
    path: Path
    mode: str

    @property
    def id(self) -> str:
        """A readable test id: source/relative/mode."""
        return f"{self.source}/{self.relative}/{self.mode}"


@dataclass
class Outcome:
    """What one case gave.

    Attributes:
        kind: "ok", "refused" or one of `DEFECTS`.
        stage: Where it ended: load, find_symmetries, analyse, bundle, simulate or check.
        detail: The error message (first 300 characters) or the failed check.
        symmetries: The names of the algebra found (empty before find_symmetries).
        seconds: Wall time of the case.
    """

    kind: str
    stage: str
    detail: str = ""
    symmetries: tuple[str, ...] = ()
    seconds: float = 0.0

    def line(self) -> str:
        """One readable line."""
        sym = short(", ".join(self.symmetries), 50) if self.symmetries else "-"
        return f"{self.kind:<14} {self.stage:<15} {self.seconds:5.2f}s  [{sym}]  {short(self.detail, 240)}"


# ------------------------------------------------------------------ the files
def erd_robots() -> Path | None:
    """example-robot-data's robots folder, or None when the package is missing."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    return root if root.is_dir() else None


def icub_robots() -> Path | None:
    """icub-models' robots folder, or None when the package is missing."""
    try:
        import icub_models
    except ImportError:
        return None
    root = Path(icub_models.get_models_path())
    return root if root.is_dir() else None


SOURCES = {"erd": erd_robots, "icub": icub_robots}
"""Package name in test ids -> function giving its robots folder (None when not installed)."""

INSTALL = {"erd": "pip install example-robot-data", "icub": "pip install icub-models (or '.[test]')"}
"""How to install each source, for skip reasons."""


def files(source: str) -> list[tuple[str, Path]]:
    """(relative path, absolute path) of every ``.urdf`` under the source's folder, sorted; [] when missing."""
    root = SOURCES[source]()
    if root is None:
        return []
    return sorted((p.relative_to(root).as_posix(), p) for p in root.rglob("*.urdf"))


def cases(source: str) -> list[Case]:
    """Every file of ``source`` in every mode."""
    return [Case(source, rel, path, mode) for rel, path in files(source) for mode in MODES]


# --------------------------------------------------------------- the checks
class Hang(Exception):
    """A case ran over `TIMEOUT`."""


class Implausible(Exception):
    """A result that fails a plausibility check; ``kind`` is "wrong symmetry" or "bad result"."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(detail)
        self.kind = kind


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise `Hang` in the main thread after ``seconds`` (SIGALRM; a no-op where signals are unavailable)."""
    if not hasattr(signal, "setitimer"):
        yield
        return

    def _alarm(signum, frame):  # noqa: ANN001, ANN202
        raise Hang(f"over {seconds:g} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def stderr_lines(out: list[str]) -> Iterator[None]:
    """Collect what C++ code (urdfdom) prints on file descriptor 2 meanwhile into ``out``."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.extend(line for line in tmp.read().decode(errors="replace").splitlines() if line.strip())


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run BLAS on one thread meanwhile (when threadpoolctl is installed)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def message_problem(message: str) -> str | None:
    """Why ``message`` is not a clear one-line message, or None when it is."""
    if not message.strip():
        return "empty message"
    if "\n" in message.strip():
        return f"{message.strip().count(chr(10)) + 1} lines"
    if len(message) > MAX_MESSAGE:
        return f"{len(message)} characters"
    for phrase in RAW_PHRASES:
        if phrase in message:
            return f"quotes library internals ({phrase!r})"
    return None


def independent_state(robot: bi.Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A configuration near q0 moving every joint (whatever its URDF limits) and a velocity with |v|_M = 1."""
    model = robot.model
    q = pin.integrate(model, np.array(robot.q0), 0.5 * rng.standard_normal(model.nv))
    if robot.root == "free-flyer":
        q[:3] = rng.uniform(-1.0, 1.0, 3)
        q[3:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.exp3(rng.standard_normal(3)), np.zeros(3)))[3:]
    v = rng.standard_normal(model.nv)
    energy = float(v @ robot.mass_matrix(q) @ v)
    return q, (v / math.sqrt(energy) if energy > 0 else v)


def check_locked_inertia(I: np.ndarray | None, what: str) -> None:
    """Raise `Implausible` unless ``I`` (when given) is finite, symmetric and positive definite."""
    if I is None:
        return
    I = np.asarray(I, dtype=float)
    if not np.isfinite(I).all():
        raise Implausible("bad result", f"{what} has non-finite entries")
    if np.abs(I - I.T).max() > 1e-12 * max(1.0, np.abs(I).max()):
        raise Implausible("bad result", f"{what} is not symmetric")
    w = np.linalg.eigvalsh(I)
    if not w.min() > 0.0:
        raise Implausible("bad result", f"{what} is not positive definite (smallest eigenvalue {w.min():.3e})")


def check_conservation(robot: bi.Robot, bundle: bi.Bundle, seed: int) -> None:
    r"""Simulate freely for `T_FINAL`; raise `Implausible` unless every momentum of the group is conserved.

    The drift is measured against :math:`\sqrt{\lambda_{max}(\mathbb I(q_0))}\,|v_0|_M`, a bound of |J|
    (Cauchy-Schwarz in the kinetic metric), so a true symmetry drifts by integrator error only.
    """
    rng = np.random.default_rng(seed)
    q0, v0 = independent_state(robot, rng)
    run = bi.simulate(robot, q0, v0, t_final=T_FINAL)
    if run.status != "finished" or not (np.isfinite(run.q).all() and np.isfinite(run.v).all()):
        raise Implausible("bad result", f"a free simulation of {T_FINAL:g} s ended {run.status!r}: {run.message}")
    I = bundle.locked_inertia(q0)
    scale = math.sqrt(float(np.linalg.eigvalsh(I).max()) * float(v0 @ robot.mass_matrix(q0) @ v0))
    J0 = bundle.momentum(q0, v0)
    worst, where = 0.0, ""
    for q, v in zip(run.q, run.v, strict=True):
        drift = np.abs(bundle.momentum(q, v) - J0) / scale
        if drift.max() > worst:
            worst, where = float(drift.max()), bundle.group.names[int(drift.argmax())]
    if not worst <= CONSERVATION_TOL:
        raise Implausible("wrong symmetry", f"momentum of {short(where)!r} drifts by {worst:.2e} of its scale "
                          f"in {T_FINAL:g} s: not a symmetry")


def check_analysis(res: bi.Analysis, alg: bi.SymmetryAlgebra) -> None:
    """Raise `Implausible` for an implausible `Analysis` (or a `find_symmetries` result that disagrees)."""
    if res.algebra.names != alg.names:
        raise Implausible("wrong symmetry", f"analyse found {res.algebra.names}, find_symmetries {alg.names}")
    both = sorted(set(alg.names) & set(alg.broken))
    if both:
        raise Implausible("wrong symmetry", f"{both} both in the algebra and broken")
    if not np.isfinite(alg.basis).all():
        raise Implausible("bad result", "algebra basis has non-finite entries")
    if alg.dim and alg.group is None:
        raise Implausible("wrong symmetry", f"an algebra of dim {alg.dim} but no group (analyse: no symmetry)")
    check_locked_inertia(res.locked_inertia, "analyse's locked inertia")
    for guard, rep in zip(res.guards, res.reports, strict=True):
        if isinstance(rep, str):
            why = message_problem(rep)
            if why:
                raise Implausible("raw message", f"guard {guard.name!r} not classified, {why}: {rep[:160]!r}")
            continue
        values = {k: v for k, v in rep.as_dict().items() if isinstance(v, float) and k != "connection_factor"}
        bad = sorted(k for k, v in values.items() if not math.isfinite(v))
        if bad:
            raise Implausible("bad result", f"guard {guard.name!r}: NaN in {bad}")


def short(text: str, n: int = 60) -> str:
    """``text`` cut to ``n`` characters."""
    return text if len(text) <= n else text[: n - 3] + "..."


# -------------------------------------------------------------------- a case
def load(case: Case) -> bi.Robot:
    """The robot of a case, loaded as a user loads it."""
    if case.mode == "fixed":
        return bi.load(case.path)
    return bi.load(case.path, root="free-flyer", gravity=0 if case.mode == "free-flyer-g0" else None)


QUICK = {"max_joints": 1, "max_frames": 2, "samples": 3}
"""``analyse`` options of the test suite's run: the same pipeline on fewer guards, to fit its time budget."""


def run(case: Case, *, seed: int = 0, timeout: float = TIMEOUT, analyse: dict | None = None) -> Outcome:
    """Run one case to its `Outcome` (never raises).

    Args:
        case: The case.
        seed: Seed of the independent state of the conservation check.
        timeout: Seconds before the case counts as a hang.
        analyse: Options of ``bi.analyse``; None for the CLI's defaults.
    """
    start = time.perf_counter()
    stage, names = "load", ()
    printed: list[str] = []

    def outcome(kind: str, detail: str = "") -> Outcome:
        return Outcome(kind, stage, " ".join(detail.split()), names, time.perf_counter() - start)

    try:
        with time_limit(timeout), warnings.catch_warnings(record=True) as caught, one_blas_thread():
            warnings.simplefilter("always")
            with stderr_lines(printed):
                robot = load(case)
            stage = "find_symmetries"
            alg = bi.find_symmetries(robot)
            names = alg.names
            stage = "analyse"
            res = bi.analyse(robot, **(analyse or {}))
            stage = "check"
            check_analysis(res, alg)
            if alg.group is not None:
                stage = "bundle"
                caught.clear()
                bundle = bi.Bundle(robot, alg.group)
                disputed = [w for w in caught if issubclass(w.category, bi.NotASymmetryWarning)]
                if disputed:
                    raise Implausible("wrong symmetry", f"Bundle disputes the algebra: {disputed[0].message}")
                check_locked_inertia(bundle.locked_inertia(np.array(robot.q0)), "Bundle's locked inertia")
                stage = "simulate"
                check_conservation(robot, bundle, seed)
    except Hang as exc:
        return outcome("hang", str(exc))
    except Implausible as exc:
        return outcome(exc.kind, str(exc))
    except bi.BundleImpactError as exc:
        message = str(exc)
        why = message_problem(message)
        if why is None and printed:
            why = f"the URDF parser printed {len(printed)} lines on stderr first ({printed[0][:80]!r})"
        detail = f"{type(exc).__name__}: {short(message, 300)}" + (f"  <- {why}" if why else "")
        return outcome("raw message" if why else "refused", detail)
    except Exception as exc:  # noqa: BLE001 - anything else is the defect this corpus looks for
        return outcome("traceback", f"{type(exc).__name__}: {short(str(exc), 300)}")
    stage = "done"
    return outcome("ok")


# ---------------------------------------------------------------- standalone
def main(argv: list[str] | None = None) -> int:
    """Run the corpus and print a summary table; exit 1 when a case has a defect."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--verbose", action="store_true", help="print every case")
    p.add_argument("--only", default="", help="run only cases whose id contains this")
    p.add_argument("--quick", action="store_true", help="analyse fewer guards, as the test suite does (QUICK)")
    args = p.parse_args(argv)
    kinds = ("ok", "refused", *DEFECTS)
    table: dict[str, Counter] = {}
    files_seen: set[str] = set()
    total = 0.0
    for source in SOURCES:
        if SOURCES[source]() is None:
            print(f"skipped {source}: not installed ({INSTALL[source]})")
            continue
        for case in (c for c in cases(source) if args.only in c.id):
            out = run(case, analyse=QUICK if args.quick else None)
            total += out.seconds
            files_seen.add(f"{source}/{case.relative}")
            table.setdefault(f"{source} {case.mode}", Counter())[out.kind] += 1
            if args.verbose or out.kind in DEFECTS:
                print(f"{case.id:<76} {out.line()}", flush=True)
    print(f"\n{'source mode':<20} {'cases':>5} " + " ".join(f"{k:>14}" for k in kinds))
    sums: Counter = Counter()
    for key, counts in table.items():
        sums.update(counts)
        print(f"{key:<20} {sum(counts.values()):>5} " + " ".join(f"{counts[k]:>14}" for k in kinds))
    print(f"{'all':<20} {sum(sums.values()):>5} " + " ".join(f"{sums[k]:>14}" for k in kinds))
    print(f"\n{len(files_seen)} files x {len(MODES)} modes = {sum(sums.values())} cases in {total:.1f} s")
    return 1 if any(sums[k] for k in DEFECTS) else 0


if __name__ == "__main__":
    sys.exit(main())
