r"""Fast kernels for subgroups of SE(3) acting on a free-flyer, on one ``pin.ccrba`` pass.

After ``ccrba`` pinocchio holds the centroidal map :math:`A_g` and momentum
:math:`h_g` at the CoM c (world-aligned), the composite inertia :math:`I_g`
there, and the composite inertia at the world origin (``oYcrb[0]``). With
:math:`{}^oX_c^*` the force transform from the CoM to the origin, the locked
inertia of a subgroup with twist basis B is :math:`B^T\,{}^oY\,B`, its
momentum map :math:`B^T\,{}^oX_c^* h_g` and its connection the solve of the two.
Three subgroups have closed forms that avoid the solve (m the mass,
:math:`I_{zz}` the vertical inertia at the CoM):

- SE(3): :math:`\mathcal{A}v = {}^oY^{-1}\,{}^oX_c^* h_g`, the average spatial velocity;
- translations: :math:`\mathcal{A}v = h_{g,lin}/m = \dot c`, :math:`\mathcal{A} = A_{g,lin}/m = J_{com}`;
- SE(2) (x, y, yaw): :math:`\omega = h_{g,z}^{ang}/I_{zz}` and
  :math:`(v_x, v_y) = h_{g,xy}^{lin}/m + \omega\,(c_y, -c_x)`.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from bundleimpact.errors import InvalidInputError, SingularLockedInertiaError
from bundleimpact.tolerances import DEFINITE_TOL, NORM_TOL


class CentroidalKernel:
    """The bundle quantities of a free-flyer subgroup with twist basis B (6, k).

    Not thread-safe: it owns one pinocchio Data.
    """

    def __init__(self, model: pin.Model, B: np.ndarray) -> None:
        self.model, self.data = model, model.createData()
        self.B, self.BT = B, np.ascontiguousarray(B.T)
        rows = [int(np.flatnonzero(B[:, i])[0]) for i in range(B.shape[1])] if _is_selection(B) else None
        self.kind = {
            (0, 1, 2, 3, 4, 5): "se3", (0, 1, 5): "se2", (0, 1, 2): "translations", (0, 1): "translations",
            (0,): "translations", (1,): "translations", (2,): "translations",
        }.get(tuple(rows) if rows else (), "general")
        self.rows = rows
        self.mass = float(sum(i.mass for i in model.inertias))  # the model is not to change after this
        self._scale = max(1.0, self.mass)
        self._zero = np.zeros(model.nv)
        self._X = pin.SE3.Identity()
        self._com, self._oY = self.data.com, self.data.oYcrb  # proxies stay valid: fetch them once
        self._T = np.zeros((3, 6))  # the SE(2) map from the centroidal momentum rows to the connection
        self._T[0, 0] = self._T[1, 1] = 1.0 / self.mass

    def _check(self, x: float, q: np.ndarray) -> None:
        if not math.isfinite(x):
            raise InvalidInputError("q or v has non-finite entries")
        if not pin.isNormalized(self.model, q, NORM_TOL):
            raise InvalidInputError("q is off the configuration manifold (a quaternion not of unit norm)")

    def _izz(self, d: pin.Data) -> float:
        """The vertical inertia at the CoM, refused when it vanishes (yaw then moves no mass)."""
        izz = float(d.Ig.inertia[2, 2])
        if not math.isfinite(izz):
            raise InvalidInputError("q or v has non-finite entries")
        if not izz > 1e-12 * self._scale:
            raise SingularLockedInertiaError(f"the locked inertia is singular at this q: I_zz at the CoM = {izz:g}")
        return izz

    def _free_rotations(self, Y: pin.Inertia) -> None:
        """Refuse a rotational inertia at the CoM that is singular (all the mass on a line through it).

        ``Y.inertia`` is the rotational inertia about the CoM whichever point Y is expressed at.
        """
        (a, b, c), (_, e, f), (_, _, i) = Y.inertia.tolist()
        det = a * (e * i - f * f) - b * (b * i - f * c) + c * (b * f - e * c)
        if not math.isfinite(det):
            raise InvalidInputError("q or v has non-finite entries")
        if not det > 1e-12 * ((a + e + i) / 3.0) ** 3:
            raise SingularLockedInertiaError(
                f"the locked inertia is singular at this q: the rotational inertia at the CoM has determinant {det:g}"
            )

    def locked_inertia(self, q: np.ndarray) -> np.ndarray:
        """B^T oY B (k, k)."""
        pin.ccrba(self.model, self.data, q, self._zero)
        Y = self._oY[0].matrix()
        self._check(0.0, q)
        return Y if self.kind == "se3" else self.BT @ Y @ self.B

    def momentum(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """B^T oX_c^* h_g (k,)."""
        pin.computeCentroidalMomentum(self.model, self.data, q, v)
        self._X.translation = self._com[0]
        J = self.data.hg.se3Action(self._X).vector
        self._check(0.0, q)
        return J if self.kind == "se3" else self.BT @ J

    def connection(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The connection A(q) v (k,)."""
        d = self.data
        pin.ccrba(self.model, d, q, v)
        # small products with .dot, checks on Python floats: numpy's @ and sum cost ~0.5 us more here
        if self.kind == "se2":
            h0, h1, _, _, _, h5 = d.hg.vector.tolist()
            cx, cy, _ = self._com[0].tolist()
            w = h5 / self._izz(d)
            out = np.array([h0 / self.mass + w * cy, h1 / self.mass - w * cx, w])
        elif self.kind == "translations":
            out = d.hg.vector[self.rows] / self.mass
        else:
            Y = self._oY[0]
            self._X.translation = Y.lever
            J = d.hg.se3Action(self._X).vector
            if self.kind == "se3":
                self._free_rotations(Y)
            out = Y.inverse().dot(J) if self.kind == "se3" else self._solve(self.BT.dot(Y.matrix()).dot(self.B),
                                                                            self.BT.dot(J))
        self._check(sum(out.tolist()), q)
        return out

    def connection_form(self, q: np.ndarray) -> np.ndarray:
        """The connection's matrix A(q) (k, nv)."""
        d = self.data
        pin.ccrba(self.model, d, q, self._zero)
        if self.kind == "se2":
            cx, cy, _ = self._com[0].tolist()
            inv_izz = 1.0 / self._izz(d)
            T = self._T
            T[0, 5], T[1, 5], T[2, 5] = cy * inv_izz, -cx * inv_izz, inv_izz
            out = T.dot(d.Ag)
            self._check(cx + cy + inv_izz, q)
        elif self.kind == "translations":
            out = d.Ag[self.rows] / self.mass
            self._check(out.sum(), q)
        else:
            Y = self._oY[0]
            self._X.translation = Y.lever
            Ag = self._X.dualAction.dot(d.Ag)
            if self.kind == "se3":
                self._free_rotations(Y)
            out = Y.inverse().dot(Ag) if self.kind == "se3" else self._solve(self.BT.dot(Y.matrix()).dot(self.B),
                                                                             self.BT.dot(Ag))
            self._check(out.sum(), q)
        return out

    def _solve(self, I: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        return solve_locked(I, rhs)


def solve_locked(I: np.ndarray, rhs: np.ndarray, what: str = "the locked inertia") -> np.ndarray:
    """I^-1 rhs by Cholesky (LAPACK dposv) for a locked inertia I.

    Raises:
        SingularLockedInertiaError: I is not positive definite (some group direction moves no mass).
    """
    c, x, info = dposv(I, rhs)
    if info != 0 or min(np.diagonal(c).tolist()) ** 2 <= DEFINITE_TOL * max(1.0, *np.diagonal(I).tolist()):
        raise SingularLockedInertiaError(
            f"{what} is singular at this q (some group direction moves no mass): eigenvalues {np.linalg.eigvalsh(I)}"
        )
    return x


def _is_selection(B: np.ndarray) -> bool:
    return bool(np.all((B == 0) | (B == 1)) and np.all(B.sum(axis=0) == 1) and np.all(B.sum(axis=1) <= 1)
                and all(np.flatnonzero(B[:, i])[0] < np.flatnonzero(B[:, i + 1])[0] for i in range(B.shape[1] - 1)))
