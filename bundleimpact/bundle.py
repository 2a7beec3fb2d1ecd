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
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dpotrf

from bundleimpact import invariance
from bundleimpact.centroidal import CentroidalKernel, solve_locked
from bundleimpact.errors import (
    InvalidInputError,
    NotASymmetryError,
    NotASymmetryWarning,
    SingularLockedInertiaError,
)
from bundleimpact.groups import SymmetryGroup
from bundleimpact.robot import Robot
from bundleimpact.tolerances import DEFINITE_TOL, NORM_TOL, SYMMETRY_TOL


class Bundle:
    r"""The bundle :math:`\pi: Q \to Q/G` with the mechanical connection of the kinetic metric.

    Construction checks, at ``samples`` random configurations and the robot's
    ``q0``, that G is a symmetry: a group that changes the kinetic energy is
    refused (`NotASymmetryError`, unless ``allow_broken``), one that changes only
    the potential energy (gravity) is accepted with a `NotASymmetryWarning`;
    both residuals are kept as attributes.

    Args:
        robot: The robot.
        group: A `SymmetryGroup` of that robot.
        allow_broken: Accept a group that breaks the kinetic energy (with a warning).
        samples: Random configurations for the symmetry check.
        seed: Seed of those samples.

    Attributes:
        kinetic_residual: Worst normalised |dM[xi_Q]| found by the check.
        potential_residual: Worst normalised |dV xi_Q| found by the check.

    Raises:
        NotASymmetryError: the kinetic energy is not G-invariant.
        SingularLockedInertiaError: the locked inertia is singular at ``robot.q0``.
    """

    def __init__(
        self,
        robot: Robot,
        group: SymmetryGroup,
        *,
        allow_broken: bool = False,
        samples: int = 3,
        seed: int = 0,
    ) -> None:
        if not isinstance(group, SymmetryGroup) or group.robot is not robot:
            raise InvalidInputError("group must be a SymmetryGroup built on the same robot")
        self.robot = robot
        self.group = group
        self.model = robot.model
        self.data = robot.model.createData()
        self._nq, self._nv = robot.model.nq, robot.model.nv
        B = group.base_basis
        self._ff = group.is_free_flyer
        self._full_se3 = self._ff and B.shape == (6, 6) and np.array_equal(B, np.eye(6))
        self._kernel = CentroidalKernel(robot.model, B) if self._ff else None
        rng = np.random.default_rng(seed)
        qs = [np.array(robot.q0)] + [robot.random_configuration(rng) for _ in range(samples)]
        self.kinetic_residual, self.potential_residual = invariance.residuals(robot, qs, group.generators)
        names = ", ".join(group.names)
        if self.kinetic_residual > SYMMETRY_TOL:
            msg = (
                f"{group!r} is not a symmetry of {robot.name}'s kinetic energy: |dM(xi_Q)|/|M| reaches "
                f"{self.kinetic_residual:.3e} (> {SYMMETRY_TOL:.0e}); use bundleimpact.find_symmetries "
                f"to see which of [{names}] survive"
            )
            if not allow_broken:
                raise NotASymmetryError(msg, self.kinetic_residual, self.potential_residual)
            warnings.warn(msg, NotASymmetryWarning, stacklevel=2)
        if self.potential_residual > SYMMETRY_TOL:
            warnings.warn(
                f"{group!r} does not leave {robot.name}'s potential energy invariant (gravity): normalised "
                f"|dV(xi_Q)| reaches {self.potential_residual:.3e}; J is not conserved by the flow",
                NotASymmetryWarning,
                stacklevel=2,
            )
        self.locked_inertia(np.array(robot.q0))  # raises if the locked inertia is singular there

    def __repr__(self) -> str:
        return f"Bundle({self.robot.name!r}, {self.group!r})"

    @property
    def dim(self) -> int:
        """Dimension k of the group (of the fibres)."""
        return self.group.dim

    # ---------------------------------------------------------------- inputs
    def _q(self, q: np.ndarray) -> np.ndarray:
        # fast path: a float64 array of the right shape whose entries are finite (q @ q is NaN or inf otherwise)
        if (type(q) is np.ndarray and q.shape == (self._nq,) and q.dtype == np.float64 and math.isfinite(q.dot(q))
                and pin.isNormalized(self.model, q, NORM_TOL)):
            return q
        return self.robot.check_q(q)

    def _v(self, v: np.ndarray) -> np.ndarray:
        if type(v) is np.ndarray and v.shape == (self._nv,) and v.dtype == np.float64 and math.isfinite(v @ v):
            return v
        return self.robot.check_v(v)

    def _finite(self, out: np.ndarray, q: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
        if math.isfinite(out.sum()):
            return out
        self.robot.check_q(q)
        if v is not None:
            self.robot.check_v(v)
        raise InvalidInputError("non-finite result from finite inputs")

    def _solve(self, I: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        return solve_locked(I, rhs, f"the locked inertia of {self.group!r}")

    def _fast(self, method: str, *args: np.ndarray) -> np.ndarray:
        """Run a centroidal kernel; on a pinocchio argument error or a non-finite result, say which input is bad."""
        try:
            return getattr(self._kernel, method)(*args)
        except (TypeError, ValueError) as exc:
            checked = [self.robot.check_q(args[0])] + ([self.robot.check_v(args[1])] if len(args) > 1 else [])
            if isinstance(exc, InvalidInputError):
                raise
            return getattr(self._kernel, method)(*checked)  # lists and other array-likes, now converted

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
            SingularLockedInertiaError: the locked inertia is singular at q.
        """
        q = self._q(q)
        if self._ff:
            I = self._fast("locked_inertia", q)
        else:
            X = self.group.generators(q)
            I = X.T @ self.mass_matrix(q) @ X
        I = self._finite(I, q)
        factor, info = dpotrf(I, lower=1)  # Cholesky: the action is free iff I is positive definite
        # for a positive semi-definite I the largest entry is on the diagonal
        if info != 0 or min(factor.diagonal().tolist()) ** 2 <= DEFINITE_TOL * max(1.0, *I.diagonal().tolist()):
            raise SingularLockedInertiaError(
                f"the locked inertia of {self.group!r} is singular at this q (some group direction moves no mass): "
                f"eigenvalues {np.linalg.eigvalsh(I)}"
            )
        return I

    def momentum(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Momentum map :math:`J(q, v) = \Xi^T M v` (k,): for SE(3), [linear; angular] momentum at the origin."""
        if self._ff:
            return self._finite(self._fast("momentum", q, v), q, v)
        q, v = self._q(q), self._v(v)
        X = self.group.generators(q)
        return self._finite(X.T @ (self.mass_matrix(q) @ v), q, v)

    def connection(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Mechanical connection :math:`\mathcal{A}(q)v = \mathbb{I}^{-1} J` (k,), an element of the Lie algebra.

        For SE(3) it is the average spatial velocity [lin; ang] as a world twist at the origin.

        Raises:
            SingularLockedInertiaError: the locked inertia is singular at q.
        """
        if self._ff:
            try:
                return self._kernel.connection(q, v)
            except (TypeError, ValueError):
                return self._fast("connection", q, v)
        q, v = self._q(q), self._v(v)
        X = self.group.generators(q)
        MX = self.mass_matrix(q) @ X
        return self._finite(self._solve(X.T @ MX, MX.T @ v), q, v)

    def connection_form(self, q: np.ndarray) -> np.ndarray:
        r"""Matrix of the connection one-form :math:`\mathcal{A}(q) = \mathbb{I}^{-1}\Xi^T M` (k, nv).

        Raises:
            SingularLockedInertiaError: the locked inertia is singular at q.
        """
        if self._ff:
            try:
                return self._kernel.connection_form(q)
            except (TypeError, ValueError):
                return self._fast("connection_form", q)
        q = self._q(q)
        X = self.group.generators(q)
        MX = self.mass_matrix(q) @ X
        return self._finite(self._solve(X.T @ MX, np.ascontiguousarray(MX.T)), q)

    def vertical(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Vertical part :math:`\Xi\,\mathcal{A}v` of v (nv,): the locked motion."""
        return self.generators(q) @ self.connection(q, v)

    def horizontal(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Horizontal part :math:`v - \Xi\,\mathcal{A}v` of v (nv,): zero momentum map."""
        return np.asarray(v, dtype=float) - self.vertical(q, v)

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
        """
        f = list(self.fiber_indices())
        s = [i for i in range(self._nv) if i not in set(f)]
        q = self._q(q)
        M = self.mass_matrix(q)
        return self._solve(np.ascontiguousarray(M[np.ix_(f, f)]), np.ascontiguousarray(M[np.ix_(f, s)]))
