"""The Hermite interpolant of a step from its ends (`bundleimpact.hybrid._flow.Step.state`, order 8), shared by the
numpy kernels (`bundleimpact.hybrid._kernels`) and the compiled ones (`bundleimpact.hybrid._numba_kernels`)."""

from __future__ import annotations

import numpy as np

# Hermite interpolation on [0, 1] in monomials theta, theta^2, ...: the quintic's coefficients from
# (p'(0), p''(0), p(1), p'(1), p''(1)) with p(0) = 0, the cubic's from (p'(0), p(1), p'(1))
QUINTIC = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0, 0.0], [-6.0, -1.5, 10.0, -4.0, 0.5],
                    [8.0, 1.5, -15.0, 7.0, -1.0], [-3.0, -0.5, 6.0, -3.0, 0.5]])
CUBIC = np.array([[1.0, 0.0, 0.0], [-2.0, 3.0, -1.0], [1.0, -2.0, 1.0]])


def hermite(h: float, v0: np.ndarray, a0: np.ndarray, delta1: np.ndarray, rate1: np.ndarray, v1: np.ndarray,
            a1: np.ndarray, dense: np.ndarray) -> None:
    """`bundleimpact.hybrid._kernels.dop853_finish`'s Hermite coefficients of a step of size h into ``dense``
    (7, 2 nv), from its ends alone."""
    nv, hh = len(v0), h * h
    dense[:] = 0.0
    dense[:5, :nv] = QUINTIC.dot(np.array((h * v0, hh * a0, delta1, h * rate1, hh * a1)))
    dense[:3, nv:] = CUBIC.dot(np.array((h * a0, v1 - v0, h * a1)))
