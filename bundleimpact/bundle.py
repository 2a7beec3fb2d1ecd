r"""The principal bundle Q -> Q/G of a robot and a symmetry group, with its mechanical connection.

For generators :math:`\Xi(q) = [\xi^1_Q, \dots, \xi^k_Q]` (nv, k) and the mass matrix M(q):

.. math::
    \mathbb{I}(q) = \Xi^T M \Xi, \qquad J(q, v) = \Xi^T M v, \qquad
    \mathcal{A}(q) v = \mathbb{I}(q)^{-1} J(q, v),

the vertical part of v is :math:`\Xi\,\mathcal{A} v` and its horizontal part
:math:`v - \Xi\,\mathcal{A} v` (:math:`J = 0`). For a subgroup of SE(3) acting on
a free-flyer every quantity comes from one pinocchio centroidal pass
(``ccrba`` / ``computeCentroidalMomentum``): the locked inertia is the composite
inertia of the whole robot moved to the world origin, J the centroidal momentum
moved there, and :math:`\mathcal{A}v` the average spatial velocity.

Whether the locked inertia is singular is decided by one test on every path
(`bundleimpact._centroidal.is_definite`), in the frame at the CoM when the
group's algebra is invariant under translations: the verdict, and the accuracy
of the solve, do not depend on how far the robot is from the world origin.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from bundleimpact import _inputs as inputs
from bundleimpact import _invariance as invariance
from bundleimpact._centroidal import CentroidalKernel, is_definite, singular_error, solve_locked, translation_action
from bundleimpact.errors import (
    InvalidInputError,
    NotASymmetryError,
    NotASymmetryWarning,
)
from bundleimpact.groups import SymmetryGroup
from bundleimpact.robot import Robot
from bundleimpact.tolerances import NORM_TOL, SYMMETRY_TOL

_CHECK_STREAM = 0x62756E64
"""Mixed into the seed of the symmetry check ("bund"): its samples are independent of discovery's
(`bundleimpact.find_symmetries` draws from ``default_rng(seed)``), so the check can catch what discovery missed."""
_F64 = np.dtype(np.float64)


class Bundle:
    r"""The bundle :math:`\pi: Q \to Q/G` with the mechanical connection of the kinetic metric.

    Construction checks that the locked inertia is regular at the robot's ``q0``
    and, at ``q0`` and ``samples`` random configurations drawn from a stream of
    their own (independent of `bundleimpact.find_symmetries`' samples for the
    same seed), that G is a symmetry: a group that changes the kinetic energy is
    refused (`NotASymmetryError`, unless ``allow_broken``), one that changes only
    the potential energy (gravity) is accepted with a `NotASymmetryWarning`;
    both residuals are kept as attributes. The robot's model is not to be edited
    afterwards: a change of its sizes or masses is refused on the validating path.

    Args:
        robot: The robot.
        group: A `SymmetryGroup` of that robot.
        allow_broken: Accept a group that breaks the kinetic energy (with a warning).
        samples: Random configurations for the symmetry check besides ``q0`` (>= 1): q0 alone can be where a
            group that is no symmetry changes nothing to first order (the pendulum cart's theta at the bottom).
        seed: Seed of those samples.

    Attributes:
        kinetic_residual: Worst normalised |dM[xi_Q]| found by the check.
        potential_residual: Worst normalised |dV xi_Q| found by the check.

    Raises:
        InvalidInputError: ``group`` is not a group of ``robot``, or a bad option.
        NotASymmetryError: the kinetic energy is not G-invariant.
        SingularLockedInertiaError: the locked inertia is singular at ``robot.q0``
            (a robot without mass, a group direction that moves no mass).
    """

    def __init__(
        self,
        robot: Robot,
        group: SymmetryGroup,
        *,
        allow_broken: bool = False,
        samples: int = 8,
        seed: int = 0,
    ) -> None:
        if not isinstance(group, SymmetryGroup) or group.robot is not robot:
            raise InvalidInputError("group must be a SymmetryGroup built on the same robot")
        allow_broken = inputs.flag(allow_broken, "allow_broken")
        samples = inputs.count(samples, "samples")  # >= 1: q0 alone is no check (see the docstring)
        seed = inputs.count(seed, "seed", minimum=0)
        self.robot = robot
        self.group = group
        self.model = model = robot.model
        self.data = model.createData()
        self._nq, self._nv = model.nq, model.nv
        self._qshape, self._vshape = (model.nq,), (model.nv,)
        self._fingerprint = _fingerprint(model)
        B, V = group.base_basis, group.joint_basis
        self._ff = group.is_free_flyer
        self._full_se3 = self._ff and B.shape == (6, 6) and np.array_equal(B, np.eye(6))
        self._kernel = CentroidalKernel(model, B) if self._ff else None
        self._T = translation_action(B, V) if robot.root != "fixed" else None  # None: tested at the origin
        self.locked_inertia(np.array(robot.q0))  # raises if the locked inertia is singular there (no mass, ...)
        rng = np.random.default_rng([seed, _CHECK_STREAM])
        qs = [np.array(robot.q0)] + [robot.random_configuration(rng) for _ in range(samples)]
        self.kinetic_residual, self.potential_residual = invariance.residuals(robot, qs, group.generators)
        names = ", ".join(group.names)
        if not self.kinetic_residual <= SYMMETRY_TOL:
            msg = (
                f"{group!r} is not a symmetry of {robot.name}'s kinetic energy: |dM(xi_Q)|/|M| reaches "
                f"{self.kinetic_residual:.3e} (> {SYMMETRY_TOL:.0e}); use bundleimpact.find_symmetries "
                f"to see which of [{names}] survive"
            )
            if not allow_broken:
                raise NotASymmetryError(msg, self.kinetic_residual, self.potential_residual)
            warnings.warn(msg, NotASymmetryWarning, stacklevel=2)
        if not self.potential_residual <= SYMMETRY_TOL:
            warnings.warn(
                f"{group!r} does not leave {robot.name}'s potential energy invariant (gravity): normalised "
                f"|dV(xi_Q)| reaches {self.potential_residual:.3e}; J is not conserved by the flow",
                NotASymmetryWarning,
                stacklevel=2,
            )

    def __repr__(self) -> str:
        return f"Bundle({self.robot.name!r}, {self.group!r})"

    @property
    def dim(self) -> int:
        """Dimension k of the group (of the fibres)."""
        return self.group.dim

    # ---------------------------------------------------------------- inputs
    def _same_model(self) -> None:
        if _fingerprint(self.model) != self._fingerprint:
            raise InvalidInputError(
                f"{self.robot.name}'s model was edited after this Bundle was built (sizes or masses changed): "
                "build a new Bundle"
            )

    def _q(self, q: Any) -> np.ndarray:
        # fast path: a float64 array of the right shape whose entries are finite (q @ q is NaN or inf otherwise)
        if (type(q) is np.ndarray and q.shape == self._qshape and q.dtype == _F64 and math.isfinite(q.dot(q))
                and pin.isNormalized(self.model, q, NORM_TOL)):
            return q
        self._same_model()
        return self.robot.check_q(q)

    def _v(self, v: Any) -> np.ndarray:
        if type(v) is np.ndarray and v.shape == self._vshape and v.dtype == _F64 and math.isfinite(v.dot(v)):
            return v
        self._same_model()
        return self.robot.check_v(v)

    def _finite(self, out: np.ndarray, q: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
        if np.isfinite(out).all():
            return out
        self.robot.check_q(q)
        if v is not None:
            self.robot.check_v(v)
        raise InvalidInputError("non-finite result from finite inputs")

    def _fast(self, method: str, q: Any, *v: Any) -> np.ndarray:
        """Run a centroidal kernel on float64 arrays of the right shapes (the rest validated first).

        The kernel checks that its result is finite and q on the manifold; when not, the full checks say
        which input is bad.
        """
        if not (type(q) is np.ndarray and q.shape == self._qshape and q.dtype == _F64):
            q = self._q(q)
        if v and not (type(v[0]) is np.ndarray and v[0].shape == self._vshape and v[0].dtype == _F64):
            v = (self._v(v[0]),)
        try:
            return getattr(self._kernel, method)(q, *v)
        except InvalidInputError:
            self._diagnose(q, *v)
            raise

    def _diagnose(self, q: Any, *v: Any) -> None:
        """Raise the full checks' one-line error for a bad q or v (a kernel only knows that its result is bad)."""
        self._same_model()
        self.robot.check_q(q)
        if v:
            self.robot.check_v(v[0])

    def _at_com(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The generators of the algebra moved to the frame at the CoM, and T(c) (`centroidal.translation_action`).

        Without a translation-invariant base part: the generators at q and None.
        """
        if self._T is None:
            return self.group.generators(q), None
        n = 3 if self.robot.root == "free-flyer" else 2
        qc = q.copy()
        qc[:n] = 0.0  # the root at the origin first: the CoM offset is then computed without rounding off ~eps |q|
        c = pin.centerOfMass(self.model, self.data, qc).copy()
        qc[:n] = -c[:n]  # the same robot with its CoM at the origin (a planar root's algebra ignores c_z)
        c[:n] += q[:n]
        return self.group.generators(qc), np.eye(self.dim) + np.tensordot(c, self._T, axes=1)

    def _solve(self, I: np.ndarray, rhs: np.ndarray, at_com: bool) -> np.ndarray:
        return solve_locked(I, rhs, f"the locked inertia of {self.group!r}", at_com=at_com)

    # ----------------------------------------------------------------- maths
    def generators(self, q: np.ndarray) -> np.ndarray:
        r"""Infinitesimal generators :math:`\Xi(q)` (nv, k) in pinocchio's tangent coordinates."""
        return self.group.generators(self._q(q))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Symmetric mass matrix M(q) (nv, nv) from ``pin.crba``."""
        M = pin.crba(self.model, self.data, self._q(q))
        return np.triu(M) + np.triu(M, 1).T

    def locked_inertia(self, q: np.ndarray) -> np.ndarray:
        r"""Locked inertia tensor :math:`\mathbb{I}(q) = \Xi^T M \Xi` (k, k), in [kg], [kg m], [kg m^2].

        Raises:
            SingularLockedInertiaError: the locked inertia is singular at q: `centroidal.is_definite` fails on it
                in the frame at the CoM (at the origin for algebras translations do not act on), the one test
                of every method.
        """
        if self._ff:
            return self._fast("locked_inertia", q)
        q = self._q(q)
        X, T = self._at_com(q)
        I = self._finite(X.T @ self.mass_matrix(q) @ X, q)
        if not is_definite(I):
            raise singular_error(f"the locked inertia of {self.group!r}", I, at_com=T is not None)
        if T is None:
            return I
        Tinv = 2.0 * np.eye(self.dim) - T  # T(-c) = T(c)^-1
        I = Tinv.T @ I @ Tinv
        return 0.5 * (I + I.T)

    def momentum(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Momentum map :math:`J(q, v) = \Xi^T M v` (k,): for SE(3), [linear; angular] momentum at the origin."""
        if self._ff:
            return self._fast("momentum", q, v)
        q, v = self._q(q), self._v(v)
        X = self.group.generators(q)
        return self._finite(X.T @ (self.mass_matrix(q) @ v), q, v)

    def connection(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Mechanical connection :math:`\mathcal{A}(q)v = \mathbb{I}^{-1} J` (k,), an element of the Lie algebra.

        For SE(3) it is the average spatial velocity [lin; ang] as a world twist at the origin.

        Raises:
            SingularLockedInertiaError: the locked inertia is singular at q.
        """
        kernel = self._kernel
        if kernel is not None:  # the hot path: float64 arrays of the right shapes go straight to the kernel
            if (type(q) is np.ndarray and type(v) is np.ndarray and q.dtype is _F64 and v.dtype is _F64
                    and q.shape == self._qshape and v.shape == self._vshape):
                try:
                    return kernel._connection(q, v)
                except InvalidInputError:
                    self._diagnose(q, v)
                    raise
            return self._fast("connection", q, v)
        q, v = self._q(q), self._v(v)
        X, T = self._at_com(q)
        MX = self.mass_matrix(q) @ X
        out = self._solve(self._finite(X.T @ MX, q), MX.T @ v, T is not None)
        return self._finite(out if T is None else T @ out, q, v)

    def connection_form(self, q: np.ndarray) -> np.ndarray:
        r"""Matrix of the connection one-form :math:`\mathcal{A}(q) = \mathbb{I}^{-1}\Xi^T M` (k, nv).

        Raises:
            SingularLockedInertiaError: the locked inertia is singular at q.
        """
        kernel = self._kernel
        if kernel is not None:
            if type(q) is np.ndarray and q.dtype is _F64 and q.shape == self._qshape:
                try:
                    return kernel.connection_form(q)
                except InvalidInputError:
                    self._diagnose(q)
                    raise
            return self._fast("connection_form", q)
        q = self._q(q)
        X, T = self._at_com(q)
        MX = self.mass_matrix(q) @ X
        out = self._solve(self._finite(X.T @ MX, q), np.ascontiguousarray(MX.T), T is not None)
        return self._finite(out if T is None else T @ out, q)

    def vertical(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Vertical part :math:`\Xi\,\mathcal{A}v` of v (nv,): the locked motion."""
        q, v = self._q(q), self._v(v)
        return self.group.generators(q) @ self.connection(q, v)

    def horizontal(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Horizontal part :math:`v - \Xi\,\mathcal{A}v` of v (nv,): zero momentum map."""
        q, v = self._q(q), self._v(v)
        return v - self.vertical(q, v)

    # --------------------------------------------------- local trivialisation
    def fiber_indices(self) -> tuple[int, ...]:
        """Velocity indices that are fibre coordinates in the body frame (see `local_connection_form`).

        Raises:
            InvalidInputError: the group's directions are not velocity coordinates
                (a proper subgroup of SE(3) on a free-flyer, or a mixed basis).
        """
        g = self.group
        B, V = g.base_basis, g.joint_basis
        if not B.any() and np.count_nonzero(V) == g.dim and set(np.abs(V).sum(axis=0)) == {1.0}:
            return tuple(int(np.flatnonzero(V[:, i])[0]) for i in range(g.dim))
        if not V.any() and self.robot.root == "free-flyer" and self._full_se3:
            return (0, 1, 2, 3, 4, 5)
        se2 = B.shape[1] == 3 and np.array_equal(B, np.eye(6)[:, [0, 1, 5]])
        if not V.any() and self.robot.root == "planar" and se2:
            return (0, 1, 2)
        raise InvalidInputError(
            f"{g!r} has no body-frame fibre coordinates: the local form needs a joint group, SE(3) on a "
            "free-flyer root or SE(2) on a planar root"
        )

    def local_connection_form(self, q: np.ndarray) -> np.ndarray:
        r"""Local connection form :math:`A_{loc}(r) = M_{ff}^{-1} M_{fs}` (k, nv - k).

        With f the fibre and s the shape velocity indices (`fiber_indices`),
        :math:`\mathcal{A}(q)v = \mathrm{Ad}_g\,(v_f + A_{loc}\,v_s)`, where
        :math:`\mathrm{Ad}_g` is the identity for joint groups and the adjoint of
        the base placement for SE(3) / SE(2); horizontal motions have
        :math:`v_f = -A_{loc} v_s` (the local connection of geometric locomotion).
        Raises:
            InvalidInputError: the group has no fibre coordinates (`fiber_indices`).
            SingularLockedInertiaError: the locked inertia is singular at q (the test of `locked_inertia`).
        """
        f = list(self.fiber_indices())
        s = [i for i in range(self._nv) if i not in set(f)]
        q = self._q(q)
        self.locked_inertia(q)  # the one singularity test: M_ff is the locked inertia in the fibre coordinates
        M = self.mass_matrix(q)
        _, out, info = dposv(np.ascontiguousarray(M[np.ix_(f, f)]), np.ascontiguousarray(M[np.ix_(f, s)]))
        if info != 0:
            raise singular_error(f"M_ff of {self.group!r}", M[np.ix_(f, f)], at_com=False)
        return out


def _fingerprint(model: pin.Model) -> tuple[int, int, int, float]:
    """Sizes and total mass of a model: cheap, and changed by the edits that would make a Bundle stale."""
    return model.nq, model.nv, model.njoints, float(sum(i.mass for i in model.inertias))
