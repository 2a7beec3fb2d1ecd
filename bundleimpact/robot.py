"""A robot: pinocchio's model, the files it came from, reference poses, lazy geometry."""

from __future__ import annotations

import math
import numbers
import os
import re
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import _catalog as catalog
from bundleimpact import _inputs as inputs
from bundleimpact import _models as models
from bundleimpact import _validation as validation
from bundleimpact.errors import InvalidInputError, ModelWarning, UnknownNameError
from bundleimpact.tolerances import NORM_TOL

_F64 = np.dtype(np.float64)
_ROOT_JOINTS = {"free-flyer": pin.JointModelFreeFlyer, "planar": pin.JointModelPlanar}


class Robot:
    """A pinocchio model with the bookkeeping bundleimpact needs.

    Geometry (meshes) is loaded only when ``visual_model`` is first read, so a
    robot loaded for analysis costs the model alone (milliseconds).

    Attributes:
        name: The robot's name (its catalog name, or for a URDF path the ``<robot name=...>`` of the file).
        model: The pinocchio ``Model``.
        data: A pinocchio ``Data`` owned by this robot, for one-off calls.
        root: "fixed", "free-flyer" or "planar".
        reference: Named reference configurations (from the SRDF), each (nq,).
        q0: The default configuration: the catalog's reference pose, else neutral.
        validated: Whether the model passed `bundleimpact._validation` (False with ``validate=False``).
        locked_joints: Joints of the URDF that `load` locked at q0 because they move only massless links.

    Args (constructor, beyond the attributes):
        validate: Check the model (`bundleimpact._validation.check_model`) and that M(q0) is positive definite.
        singular_mass: Skip the positive-definite M(q0) rule only (the catalog's textbook point-mass limits).

    Raises (constructor):
        InvalidInputError: a bad root joint, joints not depth first, a model that breaks a rule, too large.
        UnknownNameError: ``default_pose`` is not in ``reference``.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        root: str,
        *,
        urdf_path: Path | None = None,
        urdf_text: str | None = None,
        package_dirs: tuple[str, ...] = (),
        reference: dict[str, np.ndarray] | None = None,
        default_pose: str | None = None,
        validate: bool = True,
        singular_mass: bool = False,
    ) -> None:
        root = inputs.choice(root, catalog.ROOTS, "root")
        validate = inputs.flag(validate, "validate")
        expected = {"free-flyer": "JointModelFreeFlyer", "planar": "JointModelPlanar"}.get(root)
        if expected is not None:
            if model.njoints < 2 or model.joints[1].shortname() != expected:
                raise InvalidInputError(f"root {root!r} needs joint 1 to be a {expected}")
            if not model.jointPlacements[1].isIdentity():
                raise InvalidInputError(f"the {root} root joint must sit at the world origin (identity placement)")
        for j in range(1, model.njoints):
            sub = model.subtrees[j]
            if len(sub) and (sub[0] != j or sub[len(sub) - 1] != j + len(sub) - 1):
                raise InvalidInputError(
                    f"joint {model.names[j]!r} has a non-contiguous subtree {list(sub)}: pinocchio's algorithms "
                    "need joints added depth first"
                )
        source = name if name in catalog.CATALOG or urdf_path is None else str(urdf_path)  # for messages
        if validate:
            validation.check_model(model, source)
        self.reference = dict(reference or {})
        if default_pose is not None and default_pose not in self.reference:
            raise UnknownNameError("reference pose", default_pose, sorted(self.reference))
        validation.check_memory(model, source)
        self.name = name
        self.model = model
        self.data = model.createData()
        self.root = root
        self.urdf_path = urdf_path
        self._urdf_text = urdf_text
        self._package_dirs = package_dirs
        self.default_pose = default_pose
        base = self.reference[self.default_pose] if self.default_pose else pin.neutral(model)
        self.q0 = np.array(base, dtype=float)
        self.q0.setflags(write=False)
        if validate and not singular_mass:  # a catalog's textbook point-mass limit is singular by design
            validation.check_mass_matrix(model, self.data, self.q0, source)
        # M(q0) singular by design (a textbook point-mass limit): `simulate` refuses it, the walkers solve it
        self.singular_mass = bool(singular_mass) and not _cholesky_ok(pin.crba(model, self.data, self.q0))
        self.validated = validate
        self.locked_joints: tuple[str, ...] = ()  # set by `load` (massless subtrees)
        self._visual_model: pin.GeometryModel | None = None
        self.source: dict | None = None  # how `load` built it (its arguments), for saved results

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, root={self.root!r}, nq={self.model.nq}, nv={self.model.nv})"

    # ------------------------------------------------------------------ names
    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints, the universe excluded."""
        return list(self.model.names)[1:]

    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model."""
        return [f.name for f in self.model.frames]

    def joint_id(self, name: str) -> int:
        """Index of joint ``name`` in ``model.joints``.

        Raises:
            UnknownNameError: no such joint; the message lists the valid names.
        """
        if not isinstance(name, str) or not self.model.existJointName(name) or name == "universe":
            raise UnknownNameError("joint", str(name), self.joint_names)
        return int(self.model.getJointId(name))

    def frame_id(self, name: str) -> int:
        """Index of frame ``name`` in ``model.frames``.

        Raises:
            UnknownNameError: no such frame; the message lists the valid names.
        """
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise UnknownNameError("frame", str(name), self.frame_names)
        return int(self.model.getFrameId(name))

    # ---------------------------------------------------------- configurations
    def check_q(self, q: Any) -> np.ndarray:
        """``q`` as a float array of shape (nq,), finite, with unit quaternions and unit complex numbers.

        A float64 array that passes is returned as it is (no copy); anything else is converted (a copy).

        Raises:
            InvalidInputError: wrong shape, a non-finite entry, or a joint off its manifold.
        """
        model = self.model
        if (type(q) is np.ndarray and q.shape == (model.nq,) and q.dtype == _F64 and inputs.all_finite(q)
                and pin.isNormalized(model, q, NORM_TOL)):
            return q  # fast path (about 1 us): a float64 (nq,) array, finite, on Q
        q = _vector(q, model.nq, "q")
        if not pin.isNormalized(self.model, q, NORM_TOL):
            raise InvalidInputError(
                "q is off the configuration manifold: a quaternion or a continuous joint's (cos, sin) is not of "
                f"unit norm (tolerance {NORM_TOL:g}); use pinocchio.normalize(model, q)"
            )
        return q

    def check_v(self, v: Any) -> np.ndarray:
        """``v`` as a float array of shape (nv,), finite.

        Raises:
            InvalidInputError: wrong shape or a non-finite entry.
        """
        if type(v) is np.ndarray and v.shape == (self.model.nv,) and v.dtype == _F64 and inputs.all_finite(v):
            return v
        return _vector(v, self.model.nv, "v")

    def random_configuration(self, rng: np.random.Generator, *, length: float = 1.0) -> np.ndarray:
        """A random configuration that moves every joint over a meaningful range.

        Each coordinate is uniform over its URDF limits, narrowed to one full turn
        (2 pi) for an angle and to ``2 length`` for a length when they are wider. An
        empty, inverted or non-finite range (``lower = upper = 0`` is a common way to
        write "no limits") means unlimited: [-pi, pi] for an angle, [-length, length]
        for a length, the root's translation included. Continuous joints and the
        planar root draw a uniform angle, quaternions (free-flyer, spherical) a
        uniform rotation.

        Args:
            rng: The random generator (seeded by the caller for reproducibility).
            length: Half-width in [m] of the range of an unlimited length.

        Returns:
            q (nq,) on the configuration manifold.

        Raises:
            InvalidInputError: ``rng`` is not a ``numpy.random.Generator``, or ``length`` is not positive.
        """
        if not isinstance(rng, np.random.Generator):
            raise InvalidInputError(f"rng must be a numpy.random.Generator (numpy.random.default_rng), got {rng!r}")
        length = inputs.positive(length, "length")
        model = self.model
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        plan = self.__dict__.get("_sampling")  # how each coordinate is drawn, for this model, length and limits
        if plan is None or plan[0] is not model or plan[1] != length or not (
                np.array_equal(plan[2], lo) and np.array_equal(plan[3], hi)):
            linear, angular = np.zeros(model.nq, dtype=bool), np.zeros(model.nq, dtype=bool)
            pairs: list[int] = []  # first slot of a (cos, sin) pair
            quats: list[int] = []  # first slot of an (x, y, z, w) quaternion
            other = np.zeros(model.nv, dtype=bool)  # joints of other kinds move along a random tangent
            for joint in model.joints[1:]:
                kind, i = joint.shortname().removeprefix("JointModel"), joint.idx_q
                if kind in ("FreeFlyer", "Spherical"):
                    t = 3 if kind == "FreeFlyer" else 0
                    linear[i : i + t] = True
                    quats.append(i + t)
                elif kind == "Planar":
                    linear[i : i + 2] = True
                    pairs.append(i + 2)
                elif joint.nq == 2 and joint.nv == 1:  # continuous: (cos, sin)
                    pairs.append(i)
                elif joint.nq == joint.nv:
                    is_linear = kind in ("PX", "PY", "PZ", "PrismaticUnaligned", "Translation")
                    (linear if is_linear else angular)[i : i + joint.nq] = True
                else:
                    other[joint.idx_v : joint.idx_v + joint.nv] = True
            half = np.where(linear, length, np.where(angular, math.pi, 0.0))  # half-width of the range drawn
            with np.errstate(over="ignore", invalid="ignore"):
                width = hi - lo
                limited = np.isfinite(width) & (width > 0)
                inside = limited & (width <= 2 * half)
                centre = np.where(limited & ~inside, np.clip(0.0, lo + half, hi - half), 0.0)
                low = np.where(inside, lo, centre - half)
                span = np.where(half > 0, np.where(inside, width, 2 * half), 0.0)
            slots = np.add.outer(np.array(quats, dtype=int), np.arange(4)).reshape(-1, 4)
            plan = self._sampling = (model, length, lo.copy(), hi.copy(), low, span, np.array(pairs, dtype=int),
                                     slots, other)
        low, span, angles, quaternions, other = plan[4:]
        q = pin.neutral(model)
        drawn = span > 0
        q[drawn] = low[drawn] + rng.uniform(size=int(drawn.sum())) * span[drawn]
        theta = rng.uniform(-math.pi, math.pi, angles.size)
        q[angles], q[angles + 1] = np.cos(theta), np.sin(theta)
        x = rng.standard_normal(quaternions.shape)
        q[quaternions] = x / np.linalg.norm(x, axis=1, keepdims=True)
        if other.any():
            q = pin.integrate(model, q, np.where(other, rng.uniform(-math.pi, math.pi, model.nv), 0.0))
        return q

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The joint-space mass matrix M(q) (nv, nv) in [kg], [kg m], [kg m^2], symmetric, from ``pin.crba``.

        ``pin.crba`` fills the upper triangle; the strict lower one is copied from it.

        Raises:
            InvalidInputError: ``q`` is not a configuration (`check_q`).
        """
        q = self.check_q(q)
        M = pin.crba(self.model, self.data, q)
        if not M.flags.c_contiguous:
            M = np.ascontiguousarray(M)
        nv = M.shape[0]
        mirror = self.__dict__.get("_mirror")  # flat indices of the strict lower triangle and of its transpose
        if mirror is None or mirror[0] != nv:
            lower = np.tril_indices(nv, -1)
            mirror = self._mirror = (nv, np.ravel_multi_index(lower, (nv, nv)),
                                     np.ravel_multi_index(lower[::-1], (nv, nv)))
        flat = M.reshape(-1)  # a view (C-contiguous): about 0.5 us, where np.triu twice costs 25 us (nv 18)
        flat[mirror[1]] = flat[mirror[2]]
        return M

    def tree_entries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""The entries :math:`a \le b` of M(q) a kinematic tree can make non-zero, as flat indices.

        :math:`M_{ab}` couples dofs a and b through the bodies both move, so it vanishes
        for every q (and so do all its derivatives) unless the joint of one dof supports
        the other's: b's joint in the subtree of a's (joints are depth first, checked by
        the constructor). On a branching robot that keeps a fraction of the nv (nv + 1) / 2
        entries (tiago_dual: 1557 of 5778).

        Returns:
            (upper, lower, weight), each (E,): flat indices ``a nv + b`` and ``b nv + a`` of
            the E entries, and 1 on the diagonal, sqrt 2 off it, so that for a symmetric S
            with this sparsity :math:`\|S\|_F = |w \odot S_{flat}[upper]|`.
        """
        model = self.model
        cached = self.__dict__.get("_tree_entries")
        if cached is not None and cached[0] is model and cached[1] == model.nv:
            return cached[2]
        nv = model.nv
        end = np.empty(nv, dtype=np.intp)  # one past the last dof of the subtree of each dof's joint
        for j in range(1, model.njoints):
            sub = model.subtrees[j]
            last = sub[len(sub) - 1]
            end[model.idx_vs[j] : model.idx_vs[j] + model.nvs[j]] = model.idx_vs[last] + model.nvs[last]
        a = np.arange(nv)
        counts = end - a
        rows = np.repeat(a, counts)
        cols = rows + np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
        out = (rows * nv + cols, cols * nv + rows, np.where(rows == cols, 1.0, math.sqrt(2.0)))
        for x in out:
            x.setflags(write=False)
        self._tree_entries = (model, nv, out)
        return out

    # ------------------------------------------------------------- geometry
    @property
    def visual_model(self) -> pin.GeometryModel:
        """The visual geometry, loaded (meshes included) on first access.

        Raises:
            InvalidInputError: a mesh cannot be found (the message names the package and the fix) or read.
        """
        if self._visual_model is None:
            if self._urdf_text is None and self.urdf_path is None:
                self._visual_model = pin.GeometryModel()
                return self._visual_model
            source = str(self.urdf_path or self.name)
            text = self._urdf_text if self._urdf_text is not None else catalog.read_text(self.urdf_path, source)
            problem = catalog.missing_mesh(self.urdf_path, text, self._package_dirs)
            if problem is not None:
                raise InvalidInputError(f"{source}: {problem}")
            dirs = list(self._package_dirs)
            with validation.captured_stderr() as err:
                try:
                    if self.urdf_path is not None:
                        geom = pin.buildGeomFromUrdf(self.model, str(self.urdf_path), pin.GeometryType.VISUAL,
                                                     package_dirs=dirs)
                    else:
                        geom = pin.buildGeomFromUrdfString(self.model, text, pin.GeometryType.VISUAL, package_dirs=dirs)
                except (ValueError, RuntimeError) as exc:
                    failure: Exception | None = exc
                else:
                    failure = None
            if failure is not None:
                reason = validation.urdfdom_reason(err[0]) if err and err[0].strip() else str(failure)
                raise InvalidInputError(f"{source}: its visual geometry cannot be loaded: {reason}") from None
            self._visual_model = geom
        return self._visual_model


def _vector(x: Any, n: int, what: str) -> np.ndarray:
    return inputs.vector(x, n, what)


def available_robots(*args: object, **kwargs: object) -> list[str]:
    """The names `load` accepts, sorted. It takes no arguments (any is refused in one line, not Python's TypeError).

    Raises:
        InvalidInputError: an argument was given.
    """
    if args or kwargs:
        given = ", ".join([*(inputs._describe(a) for a in args), *(f"{k}=..." for k in kwargs)])
        raise InvalidInputError(f"available_robots takes no arguments, got {given}: it lists every name "
                                "bundleimpact.load accepts")
    return sorted(catalog.CATALOG)


def load(
    name_or_path: str | os.PathLike,
    *,
    root: str | None = None,
    gravity: Any = None,
    package_dirs: str | os.PathLike | Iterable[str | os.PathLike] | None = None,
    srdf: str | os.PathLike | None = None,
    pose: str | None = None,
    validate: bool = True,
    **params: float,
) -> Robot:
    """Load a robot by catalog name or URDF path, checked as `bundleimpact._validation` describes.

    Args:
        name_or_path: A name from `available_robots` (example-robot-data's, or
            one of ours in robots/), or the path of any URDF file.
        root: "fixed" (the URDF as written), "free-flyer" or "planar" root
            joint. Defaults to the catalog's root for names and "fixed" for paths.
        gravity: Gravity vector in [m/s^2] (3,), or 0 for none. Defaults to
            pinocchio's (0, 0, -9.81).
        package_dirs: Folders that hold the packages of ``package://`` mesh URIs
            (searched first; then ``ROS_PACKAGE_PATH``, then the URDF's ancestors,
            which finds example-robot-data's files by path).
        srdf: An SRDF file with reference poses (catalog robots have theirs).
        pose: The SRDF reference pose used as ``q0``; defaults to the catalog's
            (a warning if its SRDF lacks it), else the neutral configuration.
        validate: Check the physics (masses, inertias, axes, tree, a regular mass
            matrix) and lock joints that move only massless links. False uses the
            model exactly as pinocchio reads it. File and memory checks always apply.
        **params: Parameters of a shipped robot's template (see
            `bundleimpact._models`), e.g. ``load("pendulum_cart", M=2.0)``.

    Returns:
        The loaded `Robot` (geometry not yet loaded).

    Raises:
        UnknownNameError: an unknown robot name (the names are listed), root, or
            reference pose.
        InvalidInputError: a missing or bad file (urdfdom's reason included), a
            model that breaks a rule of `bundleimpact._validation`, or too large for
            the memory; a bad gravity, package directory or template parameter.

    Warns:
        ModelWarning: a quirk loaded as written or repaired (see `bundleimpact._validation`).
    """
    root = None if root is None else inputs.choice(root, catalog.ROOTS, "root")
    validate = inputs.flag(validate, "validate")
    g = _gravity(gravity)
    if pose is not None and not isinstance(pose, str):
        raise InvalidInputError(f"pose must be the name of an SRDF reference pose, got {pose!r}")
    if not isinstance(name_or_path, str | os.PathLike):
        raise InvalidInputError(f"name_or_path must be a robot name or a URDF path, got {name_or_path!r}")
    key = os.fspath(name_or_path)
    entry = catalog.CATALOG.get(key) if isinstance(name_or_path, str) else None
    srdf_path = catalog.find_file(srdf, "srdf") if srdf is not None else None
    dirs = catalog.check_package_dirs(package_dirs)
    urdf_path: Path | None = None
    default_pose = pose
    if entry is None:
        path = catalog.find_file(key, "robot")
        if params:
            raise InvalidInputError(f"parameters {sorted(params)} apply to shipped robots only")
        source, urdf_path = key, path.resolve()
        text = catalog.read_text(urdf_path, key)
        name = ""  # the URDF's <robot name=...> (icub-models names every file model.urdf), set by _from_urdf
        dirs = catalog.package_dirs(urdf_path, text, dirs)
    elif entry.shipped:
        name = source = entry.name
        shipped = catalog.robots_dir() / f"{entry.urdf}.urdf"
        text = models.urdf_text(entry.urdf, **params) if params else shipped.read_text()
    else:
        if params:
            raise InvalidInputError(f"parameters {sorted(params)} apply to shipped robots only")
        name = source = entry.name
        urdf_path = catalog.erd_path(entry.urdf)
        text = catalog.read_text(urdf_path, entry.name)
        dirs = dirs + (str(catalog.erd_share()),)
        if srdf_path is None and entry.srdf:
            srdf_path = catalog.erd_path(entry.srdf)
        if pose is None:
            default_pose = entry.reference
    robot = _from_urdf(
        name,
        root or (entry.root if entry is not None else "fixed"),
        text,
        source=source,
        gravity=g,
        validate=validate,
        urdf_path=urdf_path,
        srdf_path=srdf_path,
        package_dirs=dirs,
        pose=default_pose,
        explicit_pose=pose is not None,
        singular_mass=entry is not None and entry.singular_mass,
    )
    robot.source = {
        "robot": key if entry is not None else str(Path(key).expanduser().resolve()),
        "root": robot.root,
        "gravity": robot.model.gravity.linear.tolist(),
        "params": {k: int(v) if isinstance(v, numbers.Integral) else float(v) for k, v in params.items()},
        "validate": validate,
        "pose": pose,
        "srdf": None if srdf is None else str(Path(os.fspath(srdf)).expanduser().resolve()),
    }
    return robot


def _gravity(gravity: Any) -> np.ndarray | None:
    if gravity is None:
        return None
    if isinstance(gravity, numbers.Number | np.generic) or (isinstance(gravity, np.ndarray) and gravity.ndim == 0):
        if inputs.real(gravity, "gravity") != 0:
            raise InvalidInputError(f"gravity must be a (3,) vector in m/s^2 or 0, got {gravity!r}")
        return np.zeros(3)
    return _vector(gravity, 3, "gravity")


def _from_urdf(
    name: str,
    root: str,
    text: str,
    *,
    source: str,
    gravity: np.ndarray | None,
    validate: bool,
    urdf_path: Path | None = None,
    srdf_path: Path | None = None,
    package_dirs: tuple[str, ...] = (),
    pose: str | None = None,
    explicit_pose: bool = False,
    singular_mass: bool = False,
) -> Robot:
    tree = validation.parse_urdf(text, source)
    name = name or str(tree.get("name"))  # parse_urdf refuses a <robot> without a name
    if validate:
        validation.check_urdf(tree, source)
    joint = _ROOT_JOINTS[root]() if root in _ROOT_JOINTS else None
    with validation.captured_stderr() as err:
        try:
            model = pin.buildModelFromXML(text, joint) if joint else pin.buildModelFromXML(text)
        except (ValueError, RuntimeError) as exc:
            model, failure = None, exc
    if model is None:
        reason = validation.urdfdom_reason(err[0]) if err and err[0].strip() else str(failure)
        raise InvalidInputError(f"{source}: not a valid URDF: {reason}")
    if err and err[0].strip():
        warnings.warn(f"{source}: urdfdom: {validation.urdfdom_reason(err[0])}", ModelWarning, stacklevel=3)
    if gravity is not None:
        model.gravity.linear = gravity
    reference: dict[str, np.ndarray] = {}
    if srdf_path is not None:
        with validation.captured_stderr() as err:
            try:
                pin.loadReferenceConfigurations(model, str(srdf_path), False)
                if "rotor_params" in srdf_path.read_text():
                    pin.loadRotorParameters(model, str(srdf_path), False)
            except (ValueError, RuntimeError, OSError) as exc:
                problem: Exception | None = exc
            else:
                problem = None
        if problem is not None:
            raise InvalidInputError(f"SRDF {str(srdf_path)!r} cannot be read: {problem}")
        unread = sorted(set(re.findall(r"Could not read joint config \((\S+?)\s*,", err[0]))) if err else []
        if unread:  # the SRDF's root_joint is a free-flyer's 7 numbers: they do not fit a planar root
            warnings.warn(f"SRDF {str(srdf_path)!r}: its reference poses give joint(s) {', '.join(unread)} values "
                          f"that do not fit this model's (root={root!r}, not the SRDF's root): left at neutral",
                          ModelWarning, stacklevel=3)
        elif err and err[0].strip():
            warnings.warn(f"SRDF {str(srdf_path)!r}: {' '.join(err[0].split())}", ModelWarning, stacklevel=3)
        validation.check_srdf_poses(srdf_path, model)
        reference = {e.key(): pin.normalize(model, np.array(e.data())) for e in model.referenceConfigurations}
    elif explicit_pose:
        raise InvalidInputError(f"pose={pose!r} needs an SRDF with reference poses: load(..., srdf=<file>)")
    if pose is not None and pose not in reference:
        if explicit_pose:
            where = srdf_path.name if srdf_path else source
            raise UnknownNameError(f"reference pose of {where}", pose, sorted(reference))
        warnings.warn(f"SRDF {str(srdf_path)!r} has no reference pose {pose!r} (it has {sorted(reference)}): "
                      "q0 is the neutral configuration", ModelWarning, stacklevel=3)
        pose = None
    locked = validation.massless_joints(model) if validate else []
    if locked:
        full = model
        model = validation.lock_massless(full, locked, reference[pose] if pose else pin.neutral(full), source)
        reference = {k: _restrict(full, model, q) for k, q in reference.items()}
    robot = Robot(
        name,
        model,
        root,
        urdf_path=urdf_path,
        urdf_text=text if urdf_path is None else None,
        package_dirs=package_dirs,
        reference=reference,
        default_pose=pose,
        validate=validate,
        singular_mass=singular_mass,
    )
    robot.locked_joints = tuple(full.names[j] for j in locked) if locked else ()
    if validate:
        validation.report_mimic(tree, model, source)
    return robot


def _restrict(full: pin.Model, reduced: pin.Model, q: np.ndarray) -> np.ndarray:
    """The coordinates of ``q`` (of ``full``) that belong to the joints kept in ``reduced``."""
    out = pin.neutral(reduced)
    for j in range(1, reduced.njoints):
        a, b = reduced.joints[j], full.joints[full.getJointId(reduced.names[j])]
        out[a.idx_q : a.idx_q + a.nq] = q[b.idx_q : b.idx_q + b.nq]
    return out


def _cholesky_ok(M: np.ndarray) -> bool:
    """Whether the symmetric matrix M (upper triangle, as pinocchio's CRBA fills it) has a Cholesky factor."""
    try:
        np.linalg.cholesky(np.triu(M) + np.triu(M, 1).T)
    except np.linalg.LinAlgError:
        return False
    return True
