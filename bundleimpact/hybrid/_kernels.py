r"""The arithmetic of one Runge-Kutta step around its dynamics calls, in numpy and compiled by numba.

After the stages of a step (`bundleimpact.hybrid._flow.Flow.step`) the flow needs the
error norm of the embedded pair and, for DOP853, the coefficients of the Hermite
interpolant (`bundleimpact.hybrid._flow.Step.state`); a pinned stance whose mass matrix may be
singular (the point-mass rimless wheel) needs one KKT solve per stage (`kkt_solve`). In numpy these are some twenty
calls on vectors of 2 nv numbers, each dominated by Python's call overhead; compiled
by numba (the ``fast`` extra: ``pip install 'bundleimpact[fast]'``) they are one call.

Two backends, selected by `SimulationOptions.backend`:

- ``"python"``: numpy, the reference (the default);
- ``"numba"``: the same formulas compiled (``numba.njit``, cached on disk), agreeing
  with the reference to rounding (tests/test_flow_backends.py: 1e-13 on a stride and
  on a talos drop);
- ``"auto"``: numba where it is installed, else numpy.

Error norms (``scale = atol + rtol max(|y_0|, |y_1|)`` per component, :math:`\delta_0 = 0`):

.. math::
    \text{RK45: } \Big\|\frac{h\,E^T K}{\text{scale}}\Big\|_{\mathrm{rms}}, \qquad
    \text{DOP853: } |h|\,\frac{n_5}{\sqrt{(n_5 + 0.01\,n_3)\,2 n_v}},\;
    n_k = \Big\|\frac{E_k^T K}{\text{scale}}\Big\|^2.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable

import numpy as np

from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid._hermite import hermite

BACKENDS = ("auto", "python", "numba")
"""The arithmetic backends of the flow (`SimulationOptions.backend`)."""


def numba_available() -> bool:
    """Whether numba can be imported (the ``fast`` extra is installed)."""
    return importlib.util.find_spec("numba") is not None


def resolve_backend(backend: str) -> str:
    """"python" or "numba" for a validated `BACKENDS` choice ("auto": numba where installed).

    Raises:
        InvalidInputError: "numba" without numba installed (names the extra).
    """
    if backend == "auto":
        return "numba" if numba_available() else "python"
    if backend == "numba" and not numba_available():
        raise InvalidInputError("backend='numba' needs numba: pip install 'bundleimpact[fast]' "
                                "(or backend='python' / 'auto')")
    return backend


# ------------------------------------------------------------------ numpy (the reference)
def _scale(delta1: np.ndarray, v0: np.ndarray, v1: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    nv = len(v0)
    scale = np.empty(2 * nv)
    scale[:nv] = atol + rtol * np.abs(delta1)
    scale[nv:] = atol + rtol * np.maximum(np.abs(v0), np.abs(v1))
    return scale


def rk45_error(h: float, K: np.ndarray, E: np.ndarray, delta1: np.ndarray, v0: np.ndarray, v1: np.ndarray,
               rtol: float, atol: float) -> float:
    """The RMS error norm of a Dormand-Prince 5(4) step (K: the 7 stage derivatives, (7, 2 nv))."""
    e = (h * E).dot(K) / _scale(delta1, v0, v1, rtol, atol)
    return math.sqrt(e.dot(e) / len(e))


def dop853_finish(h: float, K: np.ndarray, E5: np.ndarray, E3: np.ndarray, delta1: np.ndarray, v0: np.ndarray,
                  a0: np.ndarray, rate1: np.ndarray, v1: np.ndarray, a1: np.ndarray, rtol: float, atol: float,
                  dense: np.ndarray) -> float:
    r"""DOP853's error norm; fills ``dense`` (7, 2 nv) with the Hermite coefficients of `Step.state`.

    :math:`\delta(\theta)`: the quintic with :math:`\delta(0) = 0`, :math:`\delta'(0) = h v_0`,
    :math:`\delta''(0) = h^2 a_0`, :math:`\delta(1) = \delta_1`, :math:`\delta'(1) = h\,\dot\delta_1`,
    :math:`\delta''(1) = h^2 a_1`; :math:`v(\theta) - v_0` the cubic with rates :math:`h a_0`,
    :math:`h a_1` and end value :math:`v_1 - v_0`.
    """
    scale = _scale(delta1, v0, v1, rtol, atol)
    e5, e3 = E5.dot(K) / scale, E3.dot(K) / scale
    n5, n3 = e5.dot(e5), e3.dot(e3)
    err = 0.0 if n5 == 0.0 and n3 == 0.0 else abs(h) * n5 / math.sqrt((n5 + 0.01 * n3) * len(scale))
    hermite(h, v0, a0, delta1, rate1, v1, a1, dense)
    return float(err)


def kkt_solve(M: np.ndarray, nle: np.ndarray, J: np.ndarray, gamma: np.ndarray, a: np.ndarray,
              lam: np.ndarray) -> None:
    r"""The pinned stance's KKT system, :math:`[M\ J^T; J\ 0]\,[a; -\lambda] = [-b; -\gamma]`, solved into a (nv,)
    and lam (m,) (no :math:`M^{-1}`: regular wherever M is positive definite on ker J, `bundleimpact.gait._pinned`).

    M is CRBA's (its upper triangle is read), b = ``nle`` the bias forces, J (m, nv) the contact rows and
    gamma (m,) their drift; one LU factorisation with partial pivoting (numpy's LAPACK ``gesv``).
    """
    nv, m = len(nle), len(gamma)
    K = np.zeros((nv + m, nv + m))
    K[:nv, :nv] = np.triu(M)
    K[:nv, :nv] += np.triu(M, 1).T
    K[:nv, nv:] = J.T
    K[nv:, :nv] = J
    z = np.linalg.solve(K, np.concatenate((-nle, -gamma)))
    a[:] = z[:nv]
    lam[:] = -z[nv:]


def kkt_impulse(M: np.ndarray, v: np.ndarray, J: np.ndarray, v_plus: np.ndarray, impulse: np.ndarray) -> None:
    r"""The pinned stance's plastic impulse, :math:`[M\ J^T; J\ 0]\,[v^+; -p] = [M v; 0]`, solved into v_plus (nv,)
    and impulse (m,): the mass-orthogonal projection of v onto :math:`J v = 0` (`kkt_solve` with
    :math:`b = -M v`, :math:`\gamma = 0`; M is CRBA's, its upper triangle is read).
    """
    full = np.triu(M)
    full += np.triu(M, 1).T
    kkt_solve(M, -full.dot(v), J, np.zeros(len(J)), v_plus, impulse)


# ------------------------------------------------------------------ numba
_COMPILED: dict[str, Callable] = {}


def compiled() -> tuple[Callable, Callable]:
    """(rk45_error, dop853_finish) compiled by numba (`bundleimpact.hybrid._numba_kernels`: compiled once per
    machine, cached on disk)."""
    if not _COMPILED:
        from bundleimpact.hybrid import _numba_kernels as nk

        _COMPILED.update(rk45=nk.rk45, dop853=nk.dop853, kkt=nk.kkt, impulse=nk.impulse, watch=nk.watch)
    return _COMPILED["rk45"], _COMPILED["dop853"]


def kernels(backend: str) -> tuple[Callable, Callable]:
    """(rk45_error, dop853_finish) of a resolved backend ("python" or "numba")."""
    return compiled() if backend == "numba" else (rk45_error, dop853_finish)


def kkt_kernel(backend: str) -> Callable:
    """`kkt_solve` of a resolved backend ("python": numpy's LU; "numba": the same elimination compiled)."""
    if backend != "numba":
        return kkt_solve
    compiled()
    return _COMPILED["kkt"]


def watch_kernel(backend: str) -> Callable | None:
    """The contact event functions of `bundleimpact.hybrid._flow.Flow.watch` compiled (``numba``), or None
    (``python``: `Flow.watch`'s numpy products are the reference). Arguments (forces (m, rows), normals (rows, n),
    T, G, mu, shift, FORCE_ZERO_TOL, COMPLEMENTARITY_TOL, out (m, 2 n))."""
    if backend != "numba":
        return None
    compiled()
    return _COMPILED["watch"]


def impulse_kernel(backend: str) -> Callable:
    """`kkt_impulse` of a resolved backend ("python": numpy's LU; "numba": the same elimination compiled)."""
    if backend != "numba":
        return kkt_impulse
    compiled()
    return _COMPILED["impulse"]
