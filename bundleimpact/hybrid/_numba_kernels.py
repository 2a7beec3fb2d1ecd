r"""The numba-compiled arithmetic of `bundleimpact.hybrid._kernels` (imported only where numba is installed).

Module-level functions, so that numba's disk cache (``cache=True``, in ``__pycache__``) is found again by the
next process: each kernel compiles once per machine and argument layout, not once per process (closures made
at run time were compiled anew in every process, about 1.5 s before the first step). The formulas are those
of the numpy reference in `bundleimpact.hybrid._kernels`, which documents them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from bundleimpact.hybrid._hermite import CUBIC, QUINTIC

_jit = numba.njit(cache=True, fastmath=False, nogil=True)


@_jit
def scale_at(j, nv, delta1, v0, v1, rtol, atol):  # noqa: ANN001, ANN202
    if j < nv:
        return atol + rtol * abs(delta1[j])
    return atol + rtol * max(abs(v0[j - nv]), abs(v1[j - nv]))


@_jit
def rk45(h, K, E, delta1, v0, v1, rtol, atol):  # noqa: ANN001, ANN202
    nv = v0.shape[0]
    total = 0.0
    for j in range(2 * nv):
        e = 0.0
        for i in range(K.shape[0]):
            e += (h * E[i]) * K[i, j]
        e /= scale_at(j, nv, delta1, v0, v1, rtol, atol)
        total += e * e
    return math.sqrt(total / (2 * nv))


@_jit
def dop853(h, K, E5, E3, delta1, v0, a0, rate1, v1, a1, rtol, atol, dense):  # noqa: ANN001, ANN202
    nv = v0.shape[0]
    n5 = 0.0
    n3 = 0.0
    for j in range(2 * nv):
        e5 = 0.0
        e3 = 0.0
        for i in range(K.shape[0]):
            e5 += E5[i] * K[i, j]
            e3 += E3[i] * K[i, j]
        s = scale_at(j, nv, delta1, v0, v1, rtol, atol)
        e5 /= s
        e3 /= s
        n5 += e5 * e5
        n3 += e3 * e3
    err = 0.0 if n5 == 0.0 and n3 == 0.0 else abs(h) * n5 / math.sqrt((n5 + 0.01 * n3) * (2 * nv))
    hh = h * h
    dense[:, :] = 0.0
    for j in range(nv):
        c0, c1, c2, c3, c4 = h * v0[j], hh * a0[j], delta1[j], h * rate1[j], hh * a1[j]
        for k in range(5):
            dense[k, j] = (QUINTIC[k, 0] * c0 + QUINTIC[k, 1] * c1 + QUINTIC[k, 2] * c2
                           + QUINTIC[k, 3] * c3 + QUINTIC[k, 4] * c4)
        d0, d1, d2 = h * a0[j], v1[j] - v0[j], h * a1[j]
        for k in range(3):
            dense[k, nv + j] = CUBIC[k, 0] * d0 + CUBIC[k, 1] * d1 + CUBIC[k, 2] * d2
    return err


@_jit
def bordered(M, J):  # noqa: ANN001, ANN202
    nv, m = M.shape[0], J.shape[0]
    K = np.zeros((nv + m, nv + m))
    for i in range(nv):
        for j in range(i, nv):
            K[i, j] = K[j, i] = M[i, j]
    for r in range(m):
        for j in range(nv):
            K[nv + r, j] = K[j, nv + r] = J[r, j]
    return K


@_jit
def eliminate(K, z, a, lam):  # noqa: ANN001, ANN202
    nv, n = a.shape[0], z.shape[0]
    for k in range(n):  # Gaussian elimination with partial pivoting (LAPACK gesv's choice of pivots)
        p = k
        for i in range(k + 1, n):
            if abs(K[i, k]) > abs(K[p, k]):
                p = i
        if p != k:
            for j in range(n):
                K[k, j], K[p, j] = K[p, j], K[k, j]
            z[k], z[p] = z[p], z[k]
        for i in range(k + 1, n):
            f = K[i, k] / K[k, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    K[i, j] -= f * K[k, j]
                z[i] -= f * z[k]
    for k in range(n - 1, -1, -1):
        s = z[k]
        for j in range(k + 1, n):
            s -= K[k, j] * z[j]
        z[k] = s / K[k, k]
    for i in range(nv):
        a[i] = z[i]
    for r in range(n - nv):
        lam[r] = -z[nv + r]


@_jit
def kkt(M, nle, J, gamma, a, lam):  # noqa: ANN001, ANN202
    nv, m = nle.shape[0], gamma.shape[0]
    K = bordered(M, J)
    z = np.empty(nv + m)
    for i in range(nv):
        z[i] = -nle[i]
    for r in range(m):
        z[nv + r] = -gamma[r]
    eliminate(K, z, a, lam)


@_jit
def impulse(M, v, J, v_plus, p):  # noqa: ANN001, ANN202
    nv, m = v.shape[0], J.shape[0]
    K = bordered(M, J)
    z = np.zeros(nv + m)
    for i in range(nv):
        s = 0.0
        for j in range(nv):
            s += K[i, j] * v[j]
        z[i] = s
    eliminate(K, z, v_plus, p)


@_jit
def watch(forces, normals, T, G, mu, shift, zero_tol, cone_tol, out):  # noqa: ANN001, ANN202
    m, rows = forces.shape
    n, k = normals.shape[1], T.shape[1]
    tangent = np.empty(k)
    for s in range(m):
        for j in range(n):
            f = 0.0
            for r in range(rows):
                f += forces[s, r] * normals[r, j]
            out[s, j] = f
            out[s, n + j] = mu[j] * f
        for c in range(k):
            x = 0.0
            for r in range(rows):
                x += forces[s, r] * T[r, c]
            tangent[c] = x * x
        for j in range(n):
            x = 0.0
            for c in range(k):
                x += tangent[c] * G[c, j]
            out[s, n + j] -= math.sqrt(x)
        if shift and rows:
            scale = 1.0
            for r in range(rows):
                scale = max(scale, abs(forces[s, r]))
            for j in range(n):
                out[s, j] += zero_tol * scale
                out[s, n + j] += cone_tol * scale
