r"""What `bundleimpact.load` checks before a model is used: the file, the physics, the size.

**Always checked** (they protect the process, not the physics):

- *The file*: it exists, is not empty, is XML, has a ``<robot>`` root with a name and
  at least one ``<link>``, and is not a xacro file (``xacro:`` elements or ``${...}``
  expressions: expand it with ``xacro`` first). urdfdom's own complaints, printed on
  the C++ standard error, are captured and folded into the one error line.
- *The size*: pinocchio's ``Data`` holds four dense nv x nv x nv tensors (second-order
  derivatives), so its memory grows as nv^3 (`data_bytes`, measured). A model whose
  estimate times `MEMORY_SAFETY` exceeds the memory available (``/proc/meminfo``,
  a cgroup limit if lower) is refused with the estimate, before ``createData``.

**Validated** unless ``load(..., validate=False)`` or ``Robot(..., validate=False)``
(for users who know what they do; the model is then used exactly as pinocchio reads it).
Each refusal is one `InvalidInputError` line naming the file, the link or joint and the rule:

- *Numbers*: every number of ``<origin>``, ``<mass>``, ``<inertia>``, ``<axis>``,
  ``<limit>``, ``<dynamics>``, ``<mimic>`` and of the geometry parses as a finite float
  (urdfdom turns ``mass="nan"`` or ``"abc"`` into a massless link without failing).
- *Mass*: every ``<mass>`` >= 0 [kg].
- *Rotational inertia*: positive semi-definite: its smallest principal moment is
  >= -``INERTIA_TOL`` times the robot's largest principal moment (the six URDF numbers
  are symmetric by construction; rounding of CAD exports passes).
- *Joints*: the ``<axis>`` of every moving joint is non-zero, limits have lower <= upper,
  joint types are URDF's.
- *A tree*: unique link and joint names, joints between existing links, one parent
  per link, one root link, no loop.
- *A robot that can move*: nv > 0 (a fixed-root model of a floating robot needs
  ``root="free-flyer"``).
- *A mass matrix of float64's scale*: the largest entry of M(q0) is in [1e-60, 1e60]
  (``MASS_SCALE``), so that no norm or kinetic energy overflows or underflows.
- *A regular mass matrix*: M(q0) is positive definite (Cholesky pivot^2 >=
  ``DEFINITE_TOL`` times its largest diagonal entry); otherwise the joints along the
  singular direction are named (a point mass on its own axis, a zero axis, ...).
- Models given to `Robot` directly: finite inertias and placements, masses >= 0,
  positive semi-definite rotational inertias, per joint body.

**Reported** with a `ModelWarning` and loaded as written (the dynamics is well defined,
the body is not realisable; real CAD exports do this):

- principal moments a <= b <= c violating the triangle inequality a + b >= c by more
  than ``INERTIA_TOL`` times the robot's largest principal moment (so thin rods, the
  equality case, and rounding pass);
- a massless link with a rotational inertia above that size;
- what urdfdom printed while still building a model (with ``validate=False``);
- ``<mimic>`` joints: pinocchio's URDF parser loads them as independent joints (the
  coupling is not modelled), as panda's and baxter's fingers and talos_full's grippers.

**Repaired** with a `ModelWarning`: a moving joint whose whole subtree is massless
(no mass, no rotational inertia: e.g. the unmodelled fingers of romeo) makes M
singular; it carries no dynamics, so `bundleimpact.load` locks it (``pin.buildReducedModel``)
at q0 and lists it in ``Robot.locked_joints``. Massless links rigidly attached to a
massive one need nothing: pinocchio merges fixed joints.

**SRDF poses** (always): a pose asked for with ``load(..., pose=...)`` must exist
(`UnknownNameError`); a catalog robot whose SRDF lacks its default pose, or a pose
that sets none of the model's joints, gets a `ModelWarning` (q0 is then neutral).

Of example-robot-data's 69 URDF files (fixed root), 64 load, 13 of them with a
warning (triangle inequality: alex, allegro, anymal_c, pr2, romeo_small; mimic joints
loaded as independent: alex, baxter, panda, pr2, romeo, talos_full_v2, tiago_pro;
romeo's 24 finger joints locked); 5 are refused: ``ur3.urdf`` (a xacro macro file),
``quadrotor_base`` and ``iris_simple`` (nothing moves without ``root="free-flyer"``),
``icub.urdf`` (its head is a point mass on the neck_yaw axis) and
``romeo_laas_small`` (a negative principal moment of -0.021 kg m^2).
"""

from __future__ import annotations

import math
import os
import re
import sys
import tempfile
import threading
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dpotrf

from bundleimpact.errors import InvalidInputError, ModelWarning
from bundleimpact.tolerances import DEFINITE_TOL, INERTIA_TOL, MASS_SCALE, MEMORY_SAFETY

_OPT_OUT = "load(..., validate=False) skips this check"
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_NUMBERS = {  # element tag: {attribute: how many numbers it holds (whitespace-separated)}
    "origin": {"xyz": 3, "rpy": 3},
    "mass": {"value": 1},
    "inertia": {"ixx": 1, "ixy": 1, "ixz": 1, "iyy": 1, "iyz": 1, "izz": 1},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1},
    "mimic": {"multiplier": 1, "offset": 1},
    "box": {"size": 3},
    "cylinder": {"radius": 1, "length": 1},
    "sphere": {"radius": 1},
    "mesh": {"scale": 3},
}
_XACRO = re.compile(r"\$\{|\$\(")
_FD2 = threading.RLock()


# ------------------------------------------------------------------ files
def parse_urdf(text: str, source: str) -> ET.Element:
    """The ``<robot>`` element of URDF ``text``, after the file checks (always on).

    Args:
        text: The URDF text.
        source: The file or robot name used in messages.

    Raises:
        InvalidInputError: empty, not XML, not a URDF, a xacro file, no robot name, no link.
    """
    if not text.strip():
        raise InvalidInputError(f"{source}: the file is empty")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        if "unbound prefix" in str(exc) and "xacro:" in text:
            raise InvalidInputError(_xacro(source)) from None
        raise InvalidInputError(f"{source}: not an XML file ({exc})") from None
    if root.tag != "robot":
        hint = " (an SDFormat file: this pinocchio reads URDF only)" if root.tag == "sdf" else ""
        raise InvalidInputError(f"{source}: not a URDF file: its root element is <{root.tag}>, not <robot>{hint}")
    if any("xacro" in el.tag or any(_XACRO.search(v) for v in el.attrib.values()) for el in root.iter()):
        raise InvalidInputError(_xacro(source))
    if root.find("link") is None:
        raise InvalidInputError(
            f"{source}: the <robot> has no <link>: not a robot description (xacro macro files expand to this; "
            "load the top-level robot file)"
        )
    if not root.get("name"):
        raise InvalidInputError(f"{source}: the <robot> element has no name attribute (URDF requires one)")
    return root


def _xacro(source: str) -> str:
    return f"{source}: a xacro file, not URDF: expand it first (xacro {source} > robot.urdf)"


@contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code (urdfdom, assimp) prints on file descriptor 2; restored always.

    Yields a list that holds the captured text (one string) once the block ends.
    """
    out: list[str] = []
    with _FD2:  # fd 2 belongs to the process: one capture at a time (nested ones in a thread are fine)
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError, AttributeError):  # no fd 2 (a daemon): nothing to capture
            yield out
            return
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield out
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                tmp.seek(0)
                out.append(tmp.read().decode(errors="replace"))


def urdfdom_reason(captured: str) -> str:
    """urdfdom's ``Error:`` lines as one sentence (their "at line N in file.cpp" lines dropped)."""
    reasons = [m.strip() for m in re.findall(r"Error:\s*(.*)", captured)]
    return "; ".join(dict.fromkeys(r for r in reasons if r)) or captured.strip().replace("\n", " ")[:300]


# ----------------------------------------------------------------- physics
def check_urdf(root: ET.Element, source: str) -> None:
    """Validate the physics a URDF declares (see the module docstring for the rules).

    Args:
        root: The ``<robot>`` element (from `parse_urdf`).
        source: The file or robot name used in messages.

    Raises:
        InvalidInputError: a rule is broken; the message names the link or joint.

    Warns:
        ModelWarning: an inertia that is not physically realisable but keeps the dynamics well defined.
    """
    links = root.findall("link")
    joints = root.findall("joint")
    _check_tree(links, joints, source)
    for kind, elements in (("link", links), ("joint", joints)):
        for el in elements:
            _check_numbers(el, f"{source}: {kind} {el.get('name')!r}")
    for joint in joints:
        where = f"{source}: joint {joint.get('name')!r}"
        jtype = joint.get("type")
        if jtype not in _JOINT_TYPES:
            raise InvalidInputError(f"{where}: unknown joint type {jtype!r}; URDF types: {', '.join(_JOINT_TYPES)}")
        axis = joint.find("axis")
        if jtype not in ("fixed", "floating") and axis is not None:
            xyz = [float(x) for x in axis.get("xyz", "1 0 0").split()]
            if len(xyz) != 3 or not any(xyz):
                got = axis.get("xyz")
                raise InvalidInputError(f"{where}: its axis must be a non-zero 3-vector, got {got!r}; {_OPT_OUT}")
        limit = joint.find("limit")
        if jtype in ("revolute", "prismatic") and limit is not None:
            low, high = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
            if low > high:
                raise InvalidInputError(f"{where}: its limits must have lower <= upper, got [{low:g}, {high:g}]; "
                                        f"{_OPT_OUT}")
    _check_inertias(links, source)


def _check_tree(links: list[ET.Element], joints: list[ET.Element], source: str) -> None:
    names = [link.get("name", "") for link in links]
    for kind, seen in (("link", names), ("joint", [j.get("name", "") for j in joints])):
        dup = sorted({n for n in seen if seen.count(n) > 1 or not n})
        if dup:
            raise InvalidInputError(f"{source}: {kind} names must be unique and present, repeated or missing: {dup}")
    parent_of: dict[str, tuple[str, str]] = {}
    known = set(names)
    for joint in joints:
        name = joint.get("name")
        ends = [e.get("link", "") if e is not None else "" for e in (joint.find("parent"), joint.find("child"))]
        for end, link in zip(("parent", "child"), ends, strict=True):
            if link not in known:
                raise InvalidInputError(f"{source}: joint {name!r}: its {end} link {link!r} is not a <link> here")
        parent, child = ends
        if child in parent_of:
            raise InvalidInputError(
                f"{source}: link {child!r} has two parent joints, {parent_of[child][1]!r} and {name!r}: "
                "a URDF is a tree (closed chains are not supported)"
            )
        parent_of[child] = (parent, str(name))
    roots = [n for n in names if n not in parent_of]
    if len(roots) > 1:
        raise InvalidInputError(f"{source}: {len(roots)} root links {roots[:5]}: a URDF is one tree with one root link")
    if not roots:
        link, loop = names[0], []
        while link not in loop:
            loop.append(link)
            link = parent_of[link][0]
        cycle = loop[loop.index(link):]
        raise InvalidInputError(
            f"{source}: the joints form a loop through links {' -> '.join(cycle + [link])}: a URDF is a tree"
        )


def _check_numbers(element: ET.Element, where: str) -> None:
    for el in element.iter():
        for attr, count in _NUMBERS.get(el.tag, {}).items():
            raw = el.get(attr)
            if raw is None:
                continue
            words = raw.split()
            try:
                ok = len(words) == count and all(math.isfinite(float(x)) for x in words)
            except ValueError:
                ok = False
            if not ok:
                what = "a finite number" if count == 1 else f"{count} finite numbers"
                raise InvalidInputError(f"{where}: <{el.tag} {attr}={raw!r}> must hold {what}; {_OPT_OUT}")


def _check_inertias(links: list[ET.Element], source: str) -> None:
    named, masses, tensors = [], [], []
    for link in links:
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        m = float(mass.get("value", "0")) if mass is not None else 0.0
        if m < 0:
            where = f"{source}: link {link.get('name')!r}"
            raise InvalidInputError(f"{where}: mass must be >= 0 [kg], got {m:g}; {_OPT_OUT}")
        tensor = inertial.find("inertia")
        i = {k: float(tensor.get(k, "0")) if tensor is not None else 0.0 for k in _NUMBERS["inertia"]}
        named.append(link.get("name"))
        masses.append(m)
        tensors.append([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]])
    if not named:
        return
    moments = np.linalg.eigvalsh(np.array(tensors))  # (n, 3), ascending
    tol = INERTIA_TOL * max(float(moments[:, 2].max()), 0.0)
    triangle: list[tuple[float, str, list[float]]] = []
    massless: list[str] = []
    for name, m, (a, b, c) in zip(named, masses, moments.tolist(), strict=True):
        if a < -tol:
            raise InvalidInputError(
                f"{source}: link {name!r}: rotational inertia must be positive semi-definite, principal moments "
                f"[{a:.4g}, {b:.4g}, {c:.4g}] kg m^2; {_OPT_OUT}"
            )
        if c - a - b > tol:
            triangle.append((c - a - b, name, [a, b, c]))  # type: ignore[arg-type]  # a link without a name is named None
        elif m == 0 and c > tol:
            massless.append(name)  # type: ignore[arg-type]
    if triangle:  # one warning per file: CAD exports repeat the same quirk on many links
        _, name, (a, b, c) = max(triangle)
        warnings.warn(
            f"{source}: {_links([t[1] for t in triangle])}: principal moments violate the triangle inequality "
            f"a + b >= c (worst {name!r}: [{a:.4g}, {b:.4g}, {c:.4g}] kg m^2): no rigid body has this inertia; "
            "loaded as written",
            ModelWarning,
            stacklevel=5,
        )
    if massless:
        warnings.warn(f"{source}: {_links(massless)}: massless but with a rotational inertia; loaded as written",
                      ModelWarning, stacklevel=5)


def _links(names: list[str]) -> str:
    shown = ", ".join(repr(n) for n in names[:4]) + (f", ... ({len(names)} links)" if len(names) > 4 else "")
    return f"link{'s' if len(names) > 1 else ''} {shown}"


def report_mimic(root: ET.Element, model: pin.Model, source: str) -> None:
    """Warn about the ``<mimic>`` joints ``model`` keeps: pinocchio's URDF parser loads them as independent joints.

    Joints locked or merged away (romeo's massless fingers) are not reported.

    Warns:
        ModelWarning: one per file, naming the joints and the joint each mimics.
    """
    mimics = [(j.get("name"), j.find("mimic").get("joint")) for j in root.findall("joint")  # type: ignore[union-attr]
              if j.find("mimic") is not None and model.existJointName(str(j.get("name")))]
    if not mimics:
        return
    shown = ", ".join(f"{a!r} (of {b!r})" for a, b in mimics[:4]) + (f", ... ({len(mimics)} joints)"
                                                                     if len(mimics) > 4 else "")
    warnings.warn(
        f"{source}: mimic joint{'s' if len(mimics) > 1 else ''} {shown} loaded as "
        f"{'independent joints' if len(mimics) > 1 else 'an independent joint'}, as pinocchio's URDF parser does by "
        "default: the coupling is not modelled (each has its own coordinate, velocity, limits and symmetry verdict)",
        ModelWarning,
        stacklevel=4,
    )


def check_model(model: pin.Model, source: str) -> None:
    """Validate a pinocchio model per joint body: finite, masses >= 0, PSD inertias, nv > 0.

    Raises:
        InvalidInputError: a rule is broken; the message names the joint.
    """
    if model.nv == 0:
        raise InvalidInputError(
            f"{source}: nothing can move (nv = 0: every joint is fixed); a floating robot needs root='free-flyer'"
        )
    bodies = np.array([[I.mass, *I.lever, *I.inertia.ravel()] for I in model.inertias[1:]])
    places = np.array([M.homogeneous.ravel() for M in model.jointPlacements[1:]])
    bad = ~(np.isfinite(bodies).all(axis=1) & np.isfinite(places).all(axis=1))
    moments = np.linalg.eigvalsh(np.where(bad[:, None], 0.0, bodies[:, 4:]).reshape(-1, 3, 3))
    tol = INERTIA_TOL * max(float(moments[:, 2].max()), 0.0)
    broken = bad | (bodies[:, 0] < 0) | (moments[:, 0] < -tol)
    for k in np.flatnonzero(broken)[:1].tolist():
        where = f"{source}: joint {model.names[k + 1]!r}"
        if bad[k]:
            raise InvalidInputError(f"{where}: its body inertia or placement has non-finite entries; {_OPT_OUT}")
        if bodies[k, 0] < 0:
            raise InvalidInputError(f"{where}: its body mass must be >= 0 [kg], got {bodies[k, 0]:g}; {_OPT_OUT}")
        raise InvalidInputError(
            f"{where}: its body's rotational inertia must be positive semi-definite (smallest principal moment "
            f"{moments[k, 0]:.4g} kg m^2); {_OPT_OUT}"
        )


def massless_joints(model: pin.Model) -> list[int]:
    """Moving joints whose whole subtree carries no mass and no rotational inertia (M is singular along them)."""
    empty = [I.mass == 0 and not I.inertia.any() for I in model.inertias]
    return [j for j in range(1, model.njoints) if model.joints[j].nv > 0 and all(empty[k] for k in model.subtrees[j])]


def check_mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray, source: str) -> None:
    """Refuse a mass matrix M(q) that is not positive definite, naming the joints along its null direction.

    Raises:
        InvalidInputError: M(q) is singular or indefinite.
    """
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    size = float(np.abs(M).max())
    if size != 0.0 and not 1.0 / MASS_SCALE <= size <= MASS_SCALE:  # (NaN too; M = 0 is singular, below)
        raise InvalidInputError(
            f"{source}: the mass matrix's largest entry at q0 is {size:.3g} (kg, kg m, kg m^2): outside "
            f"[{1 / MASS_SCALE:g}, {MASS_SCALE:g}], where float64 arithmetic on it (its square, v^T M v) overflows "
            f"or underflows; write the model in other units (g, mm, t, km); {_OPT_OUT}"
        )
    factor, info = dpotrf(M, lower=1)
    if info == 0 and min(factor.diagonal().tolist()) ** 2 > DEFINITE_TOL * max(M.diagonal().tolist()):
        return
    values, vectors = np.linalg.eigh(M)
    direction = np.abs(vectors[:, 0])
    owner = {model.joints[j].idx_v + k: model.names[j] for j in range(1, model.njoints)
             for k in range(model.joints[j].nv)}
    top = list(dict.fromkeys(owner[i] for i in np.argsort(-direction)[:3].tolist() if direction[i] > 0.1))
    why = ("moving it moves no mass (a zero axis, a point mass on its axis, a massless body?)" if len(top) == 1 else
           "moving them together this way moves no mass: two of them make the same motion (a root joint added over "
           "the URDF's own base joints, such as a rail or a planar base: keep the URDF's root) or a point mass sits "
           "on their axis")
    raise InvalidInputError(
        f"{source}: the mass matrix is singular at q0 (smallest eigenvalue {values[0]:.3g}, largest {values[-1]:.3g}) "
        f"along joint(s) {', '.join(top)}: {why}; {_OPT_OUT}"
    )


def lock_massless(model: pin.Model, locked: list[int], q: np.ndarray, source: str) -> pin.Model:
    """``model`` with the joints ``locked`` (from `massless_joints`) fixed at ``q``, with a `ModelWarning`.

    Raises:
        InvalidInputError: every moving joint is massless (the robot has no mass).
    """
    names = [model.names[j] for j in locked]
    if sum(model.joints[j].nv for j in locked) == model.nv:
        raise InvalidInputError(f"{source}: no body has mass: nothing to simulate; {_OPT_OUT}")
    shown = ", ".join(names) if len(names) <= 6 else f"{', '.join(names[:4])}, ... {names[-1]} ({len(names)} joints)"
    warnings.warn(
        f"{source}: joints {shown} move only massless links (M would be singular): locked at q0 "
        "(Robot.locked_joints lists them)",
        ModelWarning,
        stacklevel=4,
    )
    return pin.buildReducedModel(model, locked, q)


def check_srdf_poses(srdf_path: Path, model: pin.Model) -> None:
    """Warn about reference poses that set none of the model's joints (an SRDF of another robot: pinocchio
    silently makes them the neutral configuration). Poses that skip some joints (grippers) or name extra
    ones (SRDFs shared by robot variants) are common and fine."""
    try:
        states = ET.parse(srdf_path).getroot().findall("group_state")
    except (ET.ParseError, OSError):
        return
    known = set(model.names)
    for state in states:
        named = [j.get("name", "") for j in state.findall("joint")]
        if named and not known.intersection(named):
            warnings.warn(
                f"SRDF {str(srdf_path)!r}: reference pose {state.get('name')!r} sets none of the model's joints "
                f"(it names {', '.join(named[:3])}{', ...' if len(named) > 3 else ''}): it is neutral",
                ModelWarning,
                stacklevel=4,
            )


# ------------------------------------------------------------------- size
def data_bytes(nv: int) -> int:
    r"""Upper estimate of the memory of one pinocchio ``Data`` in [bytes] for a model with ``nv`` dofs.

    .. math:: b(n_v) = 32 n_v^3 + 400 n_v^2 + 5\cdot10^4 n_v + 10^6

    The cubic term is exact: four dense nv x nv x nv tensors of doubles (the
    second-order derivatives of RNEA). The rest bounds the measured growth of the
    resident memory by ``createData`` on revolute chains (pin 4.1, nv = 25 ... 400:
    2.3 MB ... 2.11 GB; tests/test_validation.py re-measures it).
    """
    return int(32 * nv**3 + 400 * nv**2 + 50_000 * nv + 1_000_000)


def available_memory() -> int | None:
    """Memory this process may still allocate in [bytes]: ``MemAvailable``, capped by a cgroup limit, or None."""
    found: list[int] = []
    try:
        with open("/proc/meminfo") as f:
            found += [int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (OSError, ValueError, AttributeError):
            pass
    try:
        with open("/sys/fs/cgroup/memory.max") as f, open("/sys/fs/cgroup/memory.current") as g:
            limit = f.read().strip()
            if limit != "max":
                found.append(int(limit) - int(g.read().strip()))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def check_memory(model: pin.Model, source: str, *, available: int | None = None) -> None:
    """Refuse a model whose ``Data`` (`data_bytes`, times ``MEMORY_SAFETY``) cannot fit in memory.

    Args:
        model: The model, before ``createData``.
        source: The file or robot name used in messages.
        available: Free memory in [bytes]; defaults to `available_memory` (no check if unknown).

    Raises:
        InvalidInputError: the estimate exceeds the available memory.
    """
    need = MEMORY_SAFETY * data_bytes(model.nv)
    free = available_memory() if available is None else available
    if free is not None and need > free:
        raise InvalidInputError(
            f"{source}: too large for this machine: nv = {model.nv}, pinocchio's data needs about "
            f"{data_bytes(model.nv) / 1e9:.3g} GB (x{MEMORY_SAFETY:g} margin: {need / 1e9:.3g} GB; it grows as nv^3), "
            f"{free / 1e9:.3g} GB available"
        )
