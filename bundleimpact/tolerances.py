"""The package's numerical tolerances, each defined once with one meaning.

Modules import these names; a literal tolerance elsewhere in the package is a
defect (tests/test_tolerances.py searches for them). Relative tolerances are
dimensionless; absolute ones carry their unit in the docstring.
"""

from __future__ import annotations

NORM_TOL = 1e-9
"""Largest deviation from 1 of a quaternion's or a unit complex number's norm accepted in q."""

SURFACE_TOL = 1e-8
"""Largest |h(q)| (in the guard's own unit, [m] or [rad]) at which q counts as on the guard's surface."""

GRADIENT_TOL = 1e-12
"""Smallest |dh(q)| of a guard: below it the surface is singular at q (no normal)."""

SYMMETRY_TOL = 1e-8
"""Normalised invariance residual (|dM[xi_Q]| / |M|, |dV xi_Q| / (m g L)) above which a group is no symmetry."""

NULL_TOL = 1e-9
"""Singular value, relative to the largest, below which a candidate direction is in a null space."""

CLOSURE_TOL = 1e-9
"""Bracket residual of an orthonormalised basis above which its span is not a Lie subalgebra."""

RANK_TOL = 1e-9
"""Singular value, relative to the largest entry, below which rows (of a basis, a contact Jacobian) are dependent."""

DEFINITE_TOL = 1e-12
"""Smallest pivot^2 of a Cholesky factorisation, relative to the largest diagonal entry: below it the matrix is
singular (a locked inertia whose group direction moves no mass)."""

VERDICT_TOL = 1e-8
"""Relative residual below which a verdict of `bundleimpact.classify` (vertical, horizontal, ...) holds."""

ARM_TOL = 1e-9
"""An armed guard counts a state this far inside (h >= -ARM_TOL, the guard's unit) as on its admissible side."""

INERTIA_TOL = 1e-4
"""Size, relative to the robot's largest principal moment of inertia, below which a link's inertia defect (a negative
principal moment, a triangle-inequality excess, the inertia of a massless link) is negligible (CAD rounding, 1 mg
dummy links)."""

MEMORY_SAFETY = 1.5
"""Factor on the estimated memory of pinocchio's Data before it is compared with the available memory (other Data
objects, allocator overhead)."""

BASIN_CONVERGED_TOL = 1e-6
"""Step |P(x) - x| on the Poincare section (shape units, [rad] and [rad/s]) below which a basin cell has converged."""
