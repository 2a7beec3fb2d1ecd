"""A robot: pinocchio's model, the files it came from, reference poses, lazy geometry."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact import catalog, inputs, models
from bundleimpact.errors import InvalidInputError, UnknownNameError
from bundleimpact.tolerances import NORM_TOL

_ROOT_JOINTS = {"free-flyer": pin.JointModelFreeFlyer, "planar": pin.JointModelPlanar}


class Robot:
    """A pinocchio model with the bookkeeping bundleimpact needs.

    Geometry (meshes) is loaded only when ``visual_model`` is first read, so a
    robot loaded for analysis costs the model alone (milliseconds).

    Attributes:
        name: The robot's name (catalog name, or the URDF's robot name).
        model: The pinocchio ``Model``.
        data: A pinocchio ``Data`` owned by this robot, for one-off calls.
        root: "fixed", "free-flyer" or "planar".
        reference: Named reference configurations (from the SRDF), each (nq,).
        q0: The default configuration: the catalog's reference pose, else neutral.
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
    ) -> None:
        if root not in catalog.ROOTS:
            raise InvalidInputError(f"root must be one of {catalog.ROOTS}, got {root!r}")
        expected = {"free-flyer": "JointModelFreeFlyer", "planar": "JointModelPlanar"}.get(root)
        if expected is not None:
            if model.njoints < 2 or model.joints[1].shortname() != expected:
                raise InvalidInputError(f"root {root!r} needs joint 1 to be a {expected}")
            if not model.jointPlacements[1].isIdentity():
                raise InvalidInputError(f"the {root} root joint must sit at the world origin (identity placement)")
        for j in range(1, model.njoints):
            sub = list(model.subtrees[j])
            if sub != list(range(j, j + len(sub))):
                raise InvalidInputError(
                    f"joint {model.names[j]!r} has a non-contiguous subtree {sub}: pinocchio's algorithms "
                    "need joints added depth first"
                )
        self.name = name
        self.model = model
        self.data = model.createData()
        self.root = root
        self.urdf_path = urdf_path
        self._urdf_text = urdf_text
        self._package_dirs = package_dirs
        self.reference = dict(reference or {})
        self.default_pose = default_pose if default_pose in self.reference else None
        base = self.reference[self.default_pose] if self.default_pose else pin.neutral(model)
        self.q0 = np.array(base, dtype=float)
        self.q0.setflags(write=False)
        self._visual_model: pin.GeometryModel | None = None
        self.source: dict | None = None  # how `load` built it (robot, root, gravity, params), for saved results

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

        Raises:
            InvalidInputError: wrong shape, a non-finite entry, or a joint off its manifold.
        """
        q = _vector(q, self.model.nq, "q")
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
        """The joint-space mass matrix M(q) (nv, nv), symmetric, from ``pin.crba``."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    # ------------------------------------------------------------- geometry
    @property
    def visual_model(self) -> pin.GeometryModel:
        """The visual geometry, loaded (meshes included) on first access."""
        if self._visual_model is None:
            if self._urdf_text is not None:
                self._visual_model = pin.buildGeomFromUrdfString(
                    self.model, self._urdf_text, pin.GeometryType.VISUAL, package_dirs=list(self._package_dirs)
                )
            elif self.urdf_path is not None:
                self._visual_model = pin.buildGeomFromUrdf(
                    self.model, str(self.urdf_path), pin.GeometryType.VISUAL, package_dirs=list(self._package_dirs)
                )
            else:
                self._visual_model = pin.GeometryModel()
        return self._visual_model


def _vector(x: Any, n: int, what: str) -> np.ndarray:
    return inputs.vector(x, n, what)


def available_robots() -> list[str]:
    """The names `load` accepts."""
    return sorted(catalog.CATALOG)


def load(
    name_or_path: str | Path,
    *,
    root: str | None = None,
    gravity: Any = None,
    **params: float,
) -> Robot:
    """Load a robot by catalog name or URDF path.

    Args:
        name_or_path: A name from `available_robots` (example-robot-data's, or
            one of ours in robots/), or the path of any URDF file.
        root: "fixed" (the URDF as written), "free-flyer" or "planar" root
            joint. Defaults to the catalog's root for names and "fixed" for paths.
        gravity: Gravity vector in [m/s^2] (3,), or 0 for none. Defaults to
            pinocchio's (0, 0, -9.81).
        **params: Parameters of a shipped robot's template (see
            `bundleimpact.models`), e.g. ``load("pendulum_cart", M=2.0)``.

    Returns:
        The loaded `Robot` (geometry not yet loaded).

    Raises:
        UnknownNameError: neither a known name nor an existing file; lists the names.
        InvalidInputError: a bad root or gravity, or parameters for a robot without a template.
    """
    if root is not None and root not in catalog.ROOTS:
        raise InvalidInputError(f"root must be one of {catalog.ROOTS}, got {root!r}")
    key = str(name_or_path)
    entry = catalog.CATALOG.get(key)
    if entry is None:
        path = Path(key).expanduser()
        if not path.is_file():
            raise UnknownNameError("robot", key, available_robots() + ["<path to a .urdf file>"])
        if params:
            raise InvalidInputError(f"parameters {sorted(params)} apply to shipped robots only")
        robot = _from_urdf(path.stem, root or "fixed", urdf_path=path.resolve(), package_dirs=(str(path.parent),))
    elif entry.shipped:
        shipped = catalog.robots_dir() / f"{entry.urdf}.urdf"
        text = models.urdf_text(entry.urdf, **params) if params else shipped.read_text()
        robot = _from_urdf(entry.name, root or entry.root, urdf_text=text)
    else:
        if params:
            raise InvalidInputError(f"parameters {sorted(params)} apply to shipped robots only")
        share = str(catalog.erd_share())
        robot = _from_urdf(
            entry.name,
            root or entry.root,
            urdf_path=catalog.erd_path(entry.urdf),
            srdf_path=catalog.erd_path(entry.srdf) if entry.srdf else None,
            package_dirs=(share,),
            default_pose=entry.reference,
        )
    if gravity is not None:
        g = np.zeros(3) if np.isscalar(gravity) and gravity == 0 else _vector(gravity, 3, "gravity")
        robot.model.gravity.linear = g
        robot.data = robot.model.createData()
    robot.source = {
        "robot": key if entry is not None else str(Path(key).expanduser().resolve()),
        "root": robot.root,
        "gravity": robot.model.gravity.linear.tolist(),
        "params": {k: float(v) for k, v in params.items()},
    }
    return robot


def _from_urdf(
    name: str,
    root: str,
    *,
    urdf_path: Path | None = None,
    urdf_text: str | None = None,
    srdf_path: Path | None = None,
    package_dirs: tuple[str, ...] = (),
    default_pose: str | None = None,
) -> Robot:
    joint = _ROOT_JOINTS[root]() if root in _ROOT_JOINTS else None
    if urdf_text is not None:
        model = pin.buildModelFromXML(urdf_text, joint) if joint else pin.buildModelFromXML(urdf_text)
    else:
        model = pin.buildModelFromUrdf(str(urdf_path), joint) if joint else pin.buildModelFromUrdf(str(urdf_path))
    reference: dict[str, np.ndarray] = {}
    if srdf_path is not None:
        pin.loadReferenceConfigurations(model, str(srdf_path), False)
        reference = {e.key(): pin.normalize(model, np.array(e.data())) for e in model.referenceConfigurations}
        if "rotor_params" in srdf_path.read_text():
            pin.loadRotorParameters(model, str(srdf_path), False)
    return Robot(
        name,
        model,
        root,
        urdf_path=urdf_path,
        urdf_text=urdf_text,
        package_dirs=package_dirs,
        reference=reference,
        default_pose=default_pose,
    )
