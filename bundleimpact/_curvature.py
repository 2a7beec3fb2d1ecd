r"""The curvature of the mechanical connection over any two shape directions, from pinocchio's derivatives.

The local form :math:`A_{loc}(r) = M_{ff}^{-1} M_{fs}` of `Bundle.local_connection_form` is a Lie-algebra
valued one-form on the shape space (horizontal motions have body fibre velocity :math:`\xi = -A_{loc}\dot r`).
Its curvature over shape directions i, j, with :math:`A_i` (k,) the column of direction i,

.. math::
    F_{ij} = \partial_i A_j - \partial_j A_i - [A_i, A_j], \qquad
    \partial_i A_{loc} = M_{ff}^{-1}\,(\partial_i M_{fs} - \partial_i M_{ff}\,A_{loc}),

measures how much a small loop of shape changes moves the fibre: a counter-clockwise loop of area a in
(r_i, r_j) moves it by :math:`\exp(-a F_{ij})` to second order (the geometric phase). The derivative of the mass
matrix along a tangent direction e_i is exact, :math:`\partial_i M = C(q, e_i) + C(q, e_i)^T` with pinocchio's
``computeCoriolisMatrix`` (its C satisfies :math:`\dot M = C + C^T`); no finite difference is taken unless asked.

**Multi-DoF shape joints.** The directions of a spherical, planar or free-flyer joint are pinocchio's tangent
directions, the fields :math:`X_i(q) = \frac{d}{ds} q \oplus s e_i` (body angular velocity, body twist), which do
not commute: :math:`[X_i, X_j] = X_{[e_i, e_j]}` with the joint's Lie bracket (so(3): :math:`e_i \times e_j`;
se(2), se(3): pinocchio's motion cross product; left-invariant fields, since :math:`q \oplus v = q \exp(v)`). The
curvature is then the exterior derivative of the form on those fields,

.. math::
    F(X_i, X_j) = X_i(A_j) - X_j(A_i) - A_{loc}[X_i, X_j] - [A_i, A_j],

with :math:`X_i(A_j)` from the same exact :math:`\partial_i M` (:math:`\dot M` along the velocity e_i).
Directions of different joints commute.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from bundleimpact._inputs import count, positive
from bundleimpact.bundle import Bundle
from bundleimpact.errors import InvalidInputError

FD_STEP = 1e-5
"""Central-difference step [rad, or m for prismatic joints] of the finite-difference check of `connection_curvature`."""


def _check(value: object, kind: type, what: str) -> None:
    if not isinstance(value, kind):
        raise InvalidInputError(f"{what} must be a {kind.__name__}, got {type(value).__name__}")


def shape_indices(bundle: Bundle) -> list[int]:
    """Velocity indices of the shape directions (the columns of `Bundle.local_connection_form`), in order."""
    fiber = set(bundle.fiber_indices())
    return [i for i in range(bundle.robot.model.nv) if i not in fiber]


_LIE = {"JointModelSpherical": "so3", "JointModelPlanar": "se2", "JointModelFreeFlyer": "se3"}
"""Multi-DoF joints whose tangent fields are left-invariant fields of a Lie group, by pinocchio's short name."""

_COORDINATE = ("JointModelSphericalZYX", "JointModelTranslation")
"""Multi-DoF joints whose tangent directions are coordinate fields (they commute)."""


def _joint_of(bundle: Bundle, vidx: int) -> int:
    """The joint id whose velocity block holds index vidx."""
    model = bundle.robot.model
    return next(j for j in range(1, model.njoints) if model.joints[j].idx_v <= vidx
                < model.joints[j].idx_v + model.joints[j].nv)


def _field_bracket(bundle: Bundle, vi: int, vj: int) -> np.ndarray:
    """[X_i, X_j] (nv,) of two tangent directions: zero across joints and for coordinate fields."""
    model = bundle.robot.model
    out = np.zeros(model.nv)
    ji, jj = _joint_of(bundle, vi), _joint_of(bundle, vj)
    if ji != jj or model.joints[ji].nv == 1:
        return out
    kind, start = _LIE.get(model.joints[ji].shortname()), model.joints[ji].idx_v
    a, b = np.zeros(6), np.zeros(6)
    if kind == "so3":
        out[start:start + 3] = np.cross(np.eye(3)[vi - start], np.eye(3)[vj - start])
    elif kind == "se3":
        a[vi - start], b[vj - start] = 1.0, 1.0
        out[start:start + 6] = pin.Motion(a).cross(pin.Motion(b)).vector
    elif kind == "se2":  # pinocchio's planar velocity (v_x, v_y, w_z) in se(3)'s rows 0, 1, 5
        rows = [0, 1, 5]
        a[rows[vi - start]], b[rows[vj - start]] = 1.0, 1.0
        out[start:start + 3] = pin.Motion(a).cross(pin.Motion(b)).vector[rows]
    return out


def direction(bundle: Bundle, d: Any, what: str) -> tuple[int, int]:
    """(velocity index, column of A_loc) of a shape direction: a 1-DoF joint's name, a column index, or a
    (joint name, k) pair for the k-th tangent direction of a multi-DoF joint.

    Raises:
        InvalidInputError: not a shape direction (a fibre joint, an index out of range, a joint whose tangent
            fields' brackets are not known).
    """
    shape = shape_indices(bundle)
    model = bundle.robot.model
    if isinstance(d, tuple) and len(d) == 2 and isinstance(d[0], str):
        jm = model.joints[bundle.robot.joint_id(d[0])]
        k = d[1]
        if isinstance(k, bool | np.bool_) or not isinstance(k, numbers.Integral) or not 0 <= int(k) < jm.nv:
            raise InvalidInputError(f"{what}: direction {k!r} of joint {d[0]!r} must be an integer in [0, {jm.nv})")
        if jm.idx_v + int(k) not in shape:
            raise InvalidInputError(f"{what} {d!r} is not a shape direction of {bundle!r}")
        d = shape.index(jm.idx_v + int(k))
    if isinstance(d, str):
        j = bundle.robot.joint_id(d)
        i = bundle.robot.model.joints[j].idx_v
        if bundle.robot.model.joints[j].nv != 1 or i not in shape:
            raise InvalidInputError(f"{what} {d!r} is not a 1-DoF shape joint of {bundle!r}")
        return i, shape.index(i)
    if isinstance(d, bool | np.bool_) or not isinstance(d, numbers.Integral) or not 0 <= int(d) < len(shape):
        raise InvalidInputError(f"{what} must be a shape joint name, a (joint name, k) pair or an integer in "
                                f"[0, {len(shape)}), got {d!r}")
    i = shape[int(d)]
    jm = model.joints[_joint_of(bundle, i)]
    if jm.nv > 1 and jm.shortname() not in _LIE and jm.shortname() not in _COORDINATE:
        raise InvalidInputError(f"{what} {d!r} is a direction of a {jm.shortname()} joint, whose tangent fields' "
                                f"brackets are not known here (known: {sorted(_LIE) + sorted(_COORDINATE)})")
    return i, int(d)


def _bracket(bundle: Bundle, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[a, b] in the fibre's Lie algebra (k,): zero for joint groups, se(3) / se(2) via pinocchio's cross product."""
    if not bundle.group.base_basis.any():
        return np.zeros(bundle.dim)
    rows = list(range(6)) if bundle.dim == 6 else [0, 1, 5]
    e1, e2 = np.zeros(6), np.zeros(6)
    e1[rows], e2[rows] = a, b
    return pin.Motion(e1).cross(pin.Motion(e2)).vector[rows]


def connection_derivative(bundle: Bundle, q: np.ndarray, vidx: int,
                          _at: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    r"""Exact :math:`\partial A_{loc} / \partial r` (k, nv - k) along the shape velocity index ``vidx`` at a checked q.

    .. math:: \partial A_{loc} = M_{ff}^{-1}(\partial M_{fs} - \partial M_{ff} A_{loc}), \quad \partial M = C + C^T

    ``_at`` passes (M_ff, A_loc) at q when the caller has them.
    """
    model, data = bundle.robot.model, bundle.data
    f, s = list(bundle.fiber_indices()), shape_indices(bundle)
    if _at is None:
        A = bundle.local_connection_form(q)
        Mff = bundle.mass_matrix(q)[np.ix_(f, f)]
    else:
        Mff, A = _at
    e = np.zeros(model.nv)
    e[vidx] = 1.0
    C = pin.computeCoriolisMatrix(model, data, q, e)
    dM = C + C.T
    rhs = dM[np.ix_(f, s)] - dM[np.ix_(f, f)] @ A
    return np.linalg.solve(Mff, rhs)


def _derivatives(bundle: Bundle, q: np.ndarray, vidx: list[int]) -> tuple[np.ndarray, list[np.ndarray]]:
    """A_loc at q and its exact derivatives along each of ``vidx`` (one crba, one Coriolis matrix each)."""
    f = list(bundle.fiber_indices())
    A = bundle.local_connection_form(q)
    at = (bundle.mass_matrix(q)[np.ix_(f, f)], A)
    return A, [connection_derivative(bundle, q, i, at) for i in vidx]


def curvature(bundle: Bundle, q: np.ndarray, i: Any, j: Any) -> np.ndarray:
    r"""Curvature :math:`F_{ij} = \partial_i A_j - \partial_j A_i - A_{loc}[X_i, X_j] - [A_i, A_j]` (k,) at q.

    Derivatives are exact (`connection_derivative`: pinocchio's Coriolis matrix gives dM/dr); the bracket is
    zero for a joint group (abelian) and the se(3) / se(2) one (pinocchio's motion cross product) otherwise, in
    the body frame of `Bundle.local_connection_form`; :math:`[X_i, X_j]` is zero but for two directions of one
    spherical, planar or free-flyer joint (see the module). :math:`F_{ji} = -F_{ij}`, :math:`F_{ii} = 0`.

    Args:
        bundle: A bundle with `Bundle.fiber_indices` (joint group, SE(3) on a free-flyer, SE(2) on a planar root).
        q: Configuration (nq,).
        i: First shape direction: a 1-DoF shape joint's name, a column index of ``local_connection_form``
            (any tangent direction, also of a spherical, planar or free-flyer shape joint), or a pair
            (joint name, k) for the k-th tangent direction of a multi-DoF joint.
        j: Second shape direction, the same way.

    Returns:
        F_ij (k,), in the order of ``bundle.group.names`` [fibre unit / (r_i unit * r_j unit)].

    Raises:
        InvalidInputError: a bad q or direction (a fibre joint, out of range, a joint whose brackets are not
            known), or a bundle without fibre coordinates.
        SingularLockedInertiaError: the locked inertia is singular at q.
    """
    _check(bundle, Bundle, "bundle")
    q = bundle.robot.check_q(q)
    (vi, ci), (vj, cj) = direction(bundle, i, "i"), direction(bundle, j, "j")
    if vi == vj:
        bundle.local_connection_form(q)  # the singularity test of every other pair
        return np.zeros(bundle.dim)
    A, (dAi, dAj) = _derivatives(bundle, q, [vi, vj])
    lie = _field_bracket(bundle, vi, vj)[shape_indices(bundle)]  # [X_i, X_j] of a multi-DoF joint's directions
    return dAi[:, cj] - dAj[:, ci] - A @ lie - _bracket(bundle, A[:, ci], A[:, cj])


def _curvature_fd(bundle: Bundle, q: np.ndarray, vidx: list[int], cols: list[int], h: float) -> np.ndarray:
    """F_12 (k,) by central differences of step h along the two joints (``pin.integrate``): O(h^2) + O(eps/h)."""
    model, E = bundle.robot.model, h * np.eye(bundle.robot.model.nv)
    A0 = bundle.local_connection_form(q)
    Ap, Am = ([bundle.local_connection_form(pin.integrate(model, q, s * E[i])) for i in vidx] for s in (1, -1))
    dF = (Ap[0][:, cols[1]] - Am[0][:, cols[1]] - Ap[1][:, cols[0]] + Am[1][:, cols[0]]) / (2 * h)
    return dF - _bracket(bundle, A0[:, cols[0]], A0[:, cols[1]])


def _shape(bundle: Bundle, shape_joints: Sequence[str], row: int) -> tuple[list[int], list[int], list[int]]:
    """(joint ids, velocity indices, columns of A_loc) of two distinct 1-DoF shape joints; checks ``row``."""
    _check(bundle, Bundle, "bundle")
    if count(row, "row", minimum=0) >= bundle.dim:
        raise InvalidInputError(f"row must be an integer in [0, {bundle.dim}), got {row!r}")
    if (isinstance(shape_joints, str | bytes) or not isinstance(shape_joints, Sequence | np.ndarray)
            or len(shape_joints) != 2 or shape_joints[0] == shape_joints[1]):  # a list (ordered: r_1, r_2)
        raise InvalidInputError(f"shape_joints must name two distinct joints, got {shape_joints!r}")
    fiber, model = bundle.fiber_indices(), bundle.robot.model
    jids = [bundle.robot.joint_id(n) for n in shape_joints]
    vidx = [model.joints[j].idx_v for j in jids]
    for n, j, i in zip(shape_joints, jids, vidx, strict=True):
        if model.joints[j].nv != 1 or i in fiber:
            raise InvalidInputError(f"{n!r} is not a 1-DoF shape joint of {bundle!r}")
    shape = shape_indices(bundle)
    return jids, vidx, [shape.index(i) for i in vidx]


def _field(bundle: Bundle, q: np.ndarray, vidx: list[int], cols: list[int],
           h: float | None = None) -> tuple[np.ndarray, ...]:
    """(A_1, A_2, F_12), each (k,): the two shape columns of A_loc at q and the curvature (exact if h is None)."""
    if h is None:
        A0, (dA1, dA2) = _derivatives(bundle, q, vidx)
        F = dA1[:, cols[1]] - dA2[:, cols[0]] - _bracket(bundle, A0[:, cols[0]], A0[:, cols[1]])
    else:
        A0 = bundle.local_connection_form(q)
        F = _curvature_fd(bundle, q, vidx, cols, h)
    return A0[:, cols[0]], A0[:, cols[1]], F


def connection_curvature(bundle: Bundle, q: np.ndarray, shape_joints: Sequence[str], row: int = 0,
                         h: float | None = None) -> float:
    r"""Component ``row`` of `curvature` over two shape joints (r_1, r_2): a view of it, exact by default.

    With ``h`` given, the derivatives are central differences of that step along the joints instead
    (``pin.integrate``; error O(h^2) + O(eps/h)): the independent check of the exact value.

    Args:
        bundle: A bundle with `Bundle.fiber_indices` (joint group, SE(3) / SE(2) on its root).
        q: Configuration (nq,).
        shape_joints: Two distinct 1-DoF joints outside the fibre (r_1, r_2).
        row: Lie algebra component, as in ``bundle.group.names``.
        h: None (exact), or a finite-difference step [rad, or m for prismatic joints].

    Returns:
        F_12 at ``row`` [fibre unit / (r_1 unit * r_2 unit)].

    Raises:
        InvalidInputError: bad joints, row or h, or a bundle without fibre coordinates.
    """
    _, vidx, cols = _shape(bundle, shape_joints, row)
    q = bundle.robot.check_q(q)
    step = None if h is None else positive(h, "h (finite-difference step)")
    return float(_field(bundle, q, vidx, cols, step)[2][row])
