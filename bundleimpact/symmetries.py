r"""Discovery of the symmetry algebra of a robot's Lagrangian.

Candidates are the six world twists of the root (free-flyer or planar) and the
shift of every 1-DoF joint, in any linear combination :math:`c`. A combination
is a symmetry iff its vector field :math:`\xi_Q = \Xi_{cand}(q)\,c` satisfies
:math:`dM[\xi_Q] = 0` and :math:`dV\,\xi_Q = 0` (`bundleimpact.invariance`) at
every q; both are linear in c, so the symmetry algebra is the common null
space of these maps stacked over sampled configurations. Brackets of
symmetries are symmetries, so the null space is a subalgebra (checked).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bundleimpact import invariance
from bundleimpact.groups import TWIST_NAMES, SymmetryGroup, _closure_residual, one_dof_joints
from bundleimpact.robot import Robot
from bundleimpact.tolerances import NULL_TOL


@dataclass(frozen=True)
class SymmetryAlgebra:
    """The symmetry algebra found among the candidates, and what breaks the rest.

    Attributes:
        robot: The robot's name.
        candidates: Names of the candidate directions (twists, then joints).
        basis: (len(candidates), k) basis of the algebra in candidate coordinates,
            in reduced echelon form (so named directions show as unit columns).
        names: k readable names of the basis elements ("x", "yaw", "0.5 yaw + theta").
        kinetic_basis: Basis of the algebra of the kinetic energy alone.
        broken: Candidate name -> (cause, residual) for each candidate direction
            outside the algebra; cause is "gravity" when only the potential
            energy breaks it, "mass distribution" when the kinetic energy does.
        massless: 1-DoF joints that move no mass (M_jj = 0): their shifts leave L
            invariant but act with zero locked inertia, so they are left out.
        group: The `SymmetryGroup` of the algebra (None when k = 0).
    """

    robot: str
    candidates: tuple[str, ...]
    basis: np.ndarray
    names: tuple[str, ...]
    kinetic_basis: np.ndarray
    broken: dict[str, tuple[str, float]] = field(default_factory=dict)
    massless: tuple[str, ...] = ()
    group: SymmetryGroup | None = None

    @property
    def dim(self) -> int:
        """Dimension of the symmetry algebra."""
        return self.basis.shape[1]

    def __str__(self) -> str:
        found = ", ".join(self.names) if self.names else "none"
        return f"symmetry algebra of {self.robot} (dim {self.dim}): {found}"


def find_symmetries(robot: Robot, *, samples: int = 4, seed: int = 0, tol: float = NULL_TOL) -> SymmetryAlgebra:
    """The largest symmetry subalgebra of L among root twists and 1-DoF joint shifts.

    Args:
        robot: The robot (its gravity decides which twists survive).
        samples: Random configurations the invariance is tested at (plus ``q0``).
        seed: Seed of the samples.
        tol: Relative singular value below which a direction is a symmetry.

    Returns:
        The `SymmetryAlgebra`, with a `SymmetryGroup` ready for `Bundle`.
    """
    nv = robot.model.nv
    joints = one_dof_joints(robot)
    M0 = robot.mass_matrix(np.array(robot.q0))
    massless = tuple(n for n, (iv, _) in joints.items() if M0[iv, iv] <= 1e-12 * np.abs(M0).max())
    joints = {n: j for n, j in joints.items() if n not in massless}
    twist_rows = {"free-flyer": range(6), "planar": (0, 1, 5)}.get(robot.root, ())
    names = [TWIST_NAMES[i] for i in twist_rows] + list(joints)
    N = len(names)
    base_cols = np.zeros((6, N))
    for c, row in enumerate(twist_rows):
        base_cols[row, c] = 1.0
    joint_cols = np.zeros((nv, N))
    for c, (iv, _) in enumerate(joints.values(), start=len(twist_rows)):
        joint_cols[iv, c] = 1.0
    candidates = SymmetryGroup.__new__(SymmetryGroup)  # the candidate space itself, not a subalgebra
    _init_unchecked(candidates, robot, base_cols, joint_cols, names)

    rng = np.random.default_rng(seed)
    qs = [np.array(robot.q0)] + [robot.random_configuration(rng) for _ in range(samples)]
    K_rows, P_rows = [], []
    for q in qs:
        K, P = invariance.candidate_rows(robot, q, candidates.generators(q))
        K_rows.append(K)
        P_rows.append(P)
    K_all, P_all = np.vstack(K_rows), np.vstack(P_rows)
    kinetic = _null_space(K_all, tol)
    full = _null_space(np.vstack([K_all, P_all]), tol)
    broken = {}
    for c, name in enumerate(names):
        e = np.zeros(N)
        e[c] = 1.0
        if np.linalg.norm(e - full @ (full.T @ e)) < 1e-6:
            continue
        rk = float(np.linalg.norm(K_all[:, c]))
        rp = float(np.linalg.norm(P_all[:, c]))
        in_kinetic = np.linalg.norm(e - kinetic @ (kinetic.T @ e)) < 1e-6
        broken[name] = ("gravity", rp) if in_kinetic else ("mass distribution", rk)
    basis = _echelon(full)
    kinetic_basis = _echelon(kinetic)
    labels = tuple(_label(basis[:, i], names) for i in range(basis.shape[1]))
    group = None
    if basis.shape[1]:
        B, V = base_cols @ basis, joint_cols @ basis
        joint_names = names[len(twist_rows) :]
        periodic = [
            not B[:3, i].any() and all(joints[n][1] for n, x in zip(joint_names, V_i, strict=True) if x)
            for i, V_i in enumerate(basis[len(twist_rows) :].T)
        ]
        if _closure_residual(B, V) <= 1e-7:
            group = SymmetryGroup(robot, B, V, labels, periodic)
    return SymmetryAlgebra(robot.name, tuple(names), basis, labels, kinetic_basis, broken, massless, group)


def _init_unchecked(g: SymmetryGroup, robot: Robot, B: np.ndarray, V: np.ndarray, names: list[str]) -> None:
    from bundleimpact.groups import _root_rows

    g.robot, g.base_basis, g.joint_basis = robot, B, V
    g.names, g.periodic = tuple(names), tuple(False for _ in names)
    g._root_rows = _root_rows(robot, B) if B.any() else None
    g.is_free_flyer = False


def _null_space(A: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis (N, k) of the null space of A, relative tolerance."""
    N = A.shape[1]
    if N == 0:
        return np.zeros((0, 0))
    _, s, Vt = np.linalg.svd(A, full_matrices=A.shape[0] < N)
    scale = max(float(s[0]) if s.size else 0.0, 1.0)
    rank = int((s > tol * scale).sum())
    return Vt[rank:].T.copy()


def _echelon(Z: np.ndarray) -> np.ndarray:
    """A basis of span(Z) in reduced column echelon form, entries below 1e-9 cleared."""
    if Z.shape[1] == 0:
        return Z
    R = Z.T.copy()
    rows, cols = R.shape
    r = 0
    for c in range(cols):
        if r == rows:
            break
        p = r + int(np.argmax(np.abs(R[r:, c])))
        if abs(R[p, c]) < 1e-9:
            continue
        R[[r, p]] = R[[p, r]]
        R[r] /= R[r, c]
        for i in range(rows):
            if i != r:
                R[i] -= R[i, c] * R[r]
        r += 1
    R[np.abs(R) < 1e-9] = 0.0
    return R.T


def _label(col: np.ndarray, names: list[str]) -> str:
    terms = [(x, n) for x, n in zip(col, names, strict=True) if x != 0]
    if len(terms) == 1 and terms[0][0] == 1.0:
        return terms[0][1]
    return " + ".join(f"{x:.6g} {n}" if x != 1.0 else n for x, n in terms)
