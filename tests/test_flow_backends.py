"""The flow's two arithmetic backends (bundleimpact.hybrid._kernels): numba's compiled step arithmetic against
the numpy reference, kernel by kernel and on whole runs (a compass gait stride, a talos drop onto its feet),
and the backend option's choices."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact.errors import InvalidInputError, UnknownNameError
from bundleimpact.gait.walker import Walker
from bundleimpact.hybrid import _kernels
from bundleimpact.hybrid._flow import _E3, _E5, _E_ARR, METHODS, Flow
from bundleimpact.hybrid.complementarity import watched
from bundleimpact.hybrid.options import GAIT_OPTIONS

AGREE = 1e-13
"""The two backends compute the same formulas in another order of summation: they agree to rounding."""

SLOPE = math.radians(3.0)


@pytest.fixture(scope="module")
def compass() -> tuple[bi.Robot, np.ndarray]:
    robot = bi.load("compass_gait")
    return robot, bi.gait.find_limit_cycle(robot, slope=SLOPE).fixed_point


def test_the_kernels_equal_the_numpy_reference(rng):
    """Error norms and the Hermite coefficients of random stages, compiled against numpy, to 1e-14 relative."""
    rk45_c, dop853_c = _kernels.compiled()
    for nv in (1, 4, 38):
        K7, K13 = rng.standard_normal((7, 2 * nv)), rng.standard_normal((13, 2 * nv))
        d1, v0, v1, a0, a1, rate1 = (rng.standard_normal(nv) for _ in range(6))
        for h, tol in ((1e-3, 1e-10), (0.05, 1e-6), (-0.02, 1e-12)):
            ref = _kernels.rk45_error(h, K7, _E_ARR, d1, v0, v1, tol, tol)
            assert rk45_c(h, K7, _E_ARR, d1, v0, v1, tol, tol) == pytest.approx(ref, rel=1e-14)
            dense_ref, dense_c = np.full((7, 2 * nv), np.nan), np.full((7, 2 * nv), np.nan)
            ref = _kernels.dop853_finish(h, K13, _E5, _E3, d1, v0, a0, rate1, v1, a1, tol, tol, dense_ref)
            out = dop853_c(h, K13, _E5, _E3, d1, v0, a0, rate1, v1, a1, tol, tol, dense_c)
            assert out == pytest.approx(ref, rel=1e-14)
            assert_close(dense_c, dense_ref, atol=1e-14 * float(np.abs(dense_ref).max()), what=f"dense nv={nv}")
    # a step with no error at all (zero stages) has error norm 0, not nan
    zero = np.zeros(3)
    assert dop853_c(0.1, np.zeros((13, 6)), _E5, _E3, zero, zero, zero, zero, zero, zero, 1e-9, 1e-9,
                    np.empty((7, 6))) == 0.0


def test_the_hermite_coefficients_interpolate_the_step_ends(rng):
    """The order-8 interpolant of `Step.state` meets its end conditions: delta(1) = delta_1, delta'(1) = h rate_1,
    delta''(0) = h^2 a_0, v(1) - v_0 = v_1 - v_0 (the formulas both kernels implement)."""
    nv, h = 3, 0.04
    d1, v0, v1, a0, a1, rate1 = (rng.standard_normal(nv) for _ in range(6))
    dense = np.empty((7, 2 * nv))
    _kernels.dop853_finish(h, np.zeros((13, 2 * nv)), _E5, _E3, d1, v0, a0, rate1, v1, a1, 1e-9, 1e-9, dense)
    k = np.arange(1, 8)
    assert_close(dense.sum(axis=0)[:nv], d1, atol=1e-14, what="delta(1)")
    assert_close((k[:, None] * dense).sum(axis=0)[:nv], h * rate1, atol=1e-14, what="delta'(1)")
    assert_close(2.0 * dense[1, :nv], h * h * a0, atol=1e-15, what="delta''(0)")
    assert_close(dense[0, :nv], h * v0, atol=1e-15, what="delta'(0)")
    assert_close(dense.sum(axis=0)[nv:], v1 - v0, atol=1e-14, what="v(1) - v0")
    assert_close((k[:, None] * dense).sum(axis=0)[nv:], h * a1, atol=1e-14, what="v'(1)")


@pytest.mark.parametrize("method", METHODS)
def test_both_backends_walk_the_same_stride(compass, method):
    """A compass gait stride from its limit cycle: the same strike time, post-strike state and P(x) to 1e-13.

    The step sizes themselves may differ at 1e-8 relative: the error estimate is a difference of stages
    (1e-10 of their size here), so the rounding of its sum moves it by ~1e-6 relative; a step that much longer
    or shorter has the same solution at its end to the integrator's accuracy squared, so the physics agrees.
    """
    robot, x = compass
    out = {}
    for backend in ("python", "numba"):
        walker = Walker(robot, SLOPE, options=GAIT_OPTIONS.replace(method=method, backend=backend))
        out[backend] = walker.return_map(x)
    (p_ref, ref), (p_fast, fast) = out["python"], out["numba"]
    assert len(ref.t) == len(fast.t) and len(ref.impacts) == len(fast.impacts) == 1
    assert fast.impacts[0].time == pytest.approx(ref.impacts[0].time, abs=AGREE)
    assert_close(fast.q[-1], ref.q[-1], atol=AGREE, what="q after the strike")
    assert_close(fast.v[-1], ref.v[-1], atol=AGREE, what="v after the strike")
    assert_close(p_fast, p_ref, atol=AGREE, what="P(x)")
    assert_close(fast.t, ref.t, atol=1e-7, what="the step sequence")  # the same steps, to the rounding above


def _talos_drop(talos: bi.Robot, backend: str) -> bi.SimulationResult:
    """talos dropped from 2 cm onto its soles (flat contacts made at the strikes), joints held by PD, 0.12 s."""
    feet = ["left_sole_link", "right_sole_link"]
    guards = [bi.FrameGuard(talos, f, normal=[0, 0, 1], offset=0.0) for f in feet]
    q = np.array(talos.q0)
    q[2] += 0.02 - min(g.value(q) for g in guards)
    posture = np.array(talos.q0)

    def hold(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = np.zeros(talos.model.nv)
        tau[6:] = 400.0 * (posture[7:] - q[7:]) - 40.0 * v[6:]
        return tau

    resets = [bi.Reset(g, add=[bi.Contact(talos, g.frame, "flat")]) for g in guards]
    options = bi.SimulationOptions(rtol=1e-8, atol=1e-8, max_step=0.01, backend=backend)
    return bi.simulate(talos, q, np.zeros(talos.model.nv), t_final=0.12, guards=resets, control=hold,
                       options=options)


def test_both_backends_drop_talos_the_same(talos):
    """The drop with its strike (both soles at once): the same impact (time, impulses) and end state to 1e-13."""
    ref, fast = _talos_drop(talos, "python"), _talos_drop(talos, "numba")
    assert ref.status == fast.status == "finished"
    assert len(ref.impacts) == len(fast.impacts) == 1
    assert ref.impacts[0].time == pytest.approx(fast.impacts[0].time, abs=AGREE)
    # relative to their size: v+ up to 3.4 rad/s, impulses up to 9 N s
    assert_close(fast.impacts[0].v_plus, ref.impacts[0].v_plus, atol=AGREE, rtol=AGREE, what="v+")
    assert_close(fast.impacts[0].contact_impulses, ref.impacts[0].contact_impulses, atol=AGREE, rtol=AGREE,
                 what="impulses")
    assert fast.t[-1] == ref.t[-1]
    assert_close(fast.q[-1], ref.q[-1], atol=AGREE, what="q at the end")
    assert_close(fast.v[-1], ref.v[-1], atol=AGREE, what="v at the end")


def test_the_backend_option_choices(monkeypatch):
    """"auto" is numba where installed, else numpy; "numba" without numba is refused in one line naming the extra."""
    assert bi.SimulationOptions().backend == "python" and Flow(bi.load("pendulum_cart")).backend == "python"
    assert _kernels.resolve_backend("auto") == "numba" and _kernels.resolve_backend("python") == "python"
    assert Flow(bi.load("pendulum_cart"), backend="auto").backend == "numba"
    monkeypatch.setattr(_kernels, "numba_available", lambda: False)
    assert _kernels.resolve_backend("auto") == "python"
    assert Flow(bi.load("pendulum_cart"), backend="auto").backend == "python"
    with pytest.raises(InvalidInputError, match=r"bundleimpact\[fast\]"):
        bi.SimulationOptions(backend="numba")
    with pytest.raises(UnknownNameError, match="auto, python, numba"):
        bi.SimulationOptions(backend="fortran")


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_the_watched_functions_of_one_state_equal_complementaritys(talos, backend, rng):
    """`Flow.watch` of one state's forces (the event loop's `_watch`) is `complementarity.watched`: normal
    forces, then cone margins; nan for a contact with no cone. Compiled (numba) it equals numpy's on the
    stages of a step (13 rows at once), shifted and not, to rounding."""
    q = np.array(talos.q0)
    for contacts in ([bi.Contact(talos, "left_sole_link", "flat"), bi.Contact(talos, "right_sole_link", "point")],
                     [bi.Contact(talos, "left_sole_link", "point", friction=None)],
                     [bi.Contact(talos, "left_sole_link", "point", friction=0.3, normal=[0.0, 0.6, 0.8])],
                     [bi.Contact(talos, "left_sole_link", "point", friction=None),
                      bi.Contact(talos, "right_sole_link", "flat", friction=0.7)]):
        flow, reference = Flow(talos, backend=backend), Flow(talos, backend="python")
        flow.set_contacts(contacts, q)
        reference.set_contacts(contacts, q)
        rows = sum(c.dim for c in contacts)
        for scale in (1e-3, 1.0, 1e4):
            forces = rng.standard_normal(rows) * scale
            ref = watched(contacts, forces)
            out = flow.watch(forces[None])[0]
            assert np.array_equal(np.isnan(out), np.isnan(ref))
            ok = ~np.isnan(ref)
            assert_close(out[ok], ref[ok], atol=1e-12 * max(1.0, scale), what=f"{contacts} x {scale}")
            stages = rng.standard_normal((13, rows)) * scale
            for shift in (True, False):
                out, ref = flow.watch(stages, shift=shift), reference.watch(stages, shift=shift)
                assert np.array_equal(np.isnan(out), np.isnan(ref))
                ok = ~np.isnan(ref)
                assert_close(out[ok], ref[ok], atol=AGREE * max(1.0, scale), what=f"stages, shift={shift}")


_CACHE_PROBE = """
import numpy as np
from bundleimpact.hybrid import _kernels
rk45, dop853 = _kernels.compiled()
kkt, impulse = _kernels.kkt_kernel("numba"), _kernels.impulse_kernel("numba")
M, J, a, lam = np.eye(3), np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.2]]), np.empty(3), np.empty(2)
kkt(M, np.ones(3), J, np.ones(2), a, lam)
impulse(M, np.ones(3), J, a, lam)
K, dense = np.ones((13, 6)), np.empty((7, 6))
dop853(0.1, K, np.ones(13), np.ones(13), *(np.ones(3) for _ in range(6)), 1e-8, 1e-8, dense)
rk45(0.1, np.ones((7, 6)), np.ones(7), *(np.ones(3) for _ in range(3)), 1e-8, 1e-8)
print(sum(sum(k.stats.cache_hits.values()) for k in (rk45, dop853, kkt, impulse)),
      sum(sum(k.stats.cache_misses.values()) for k in (rk45, dop853, kkt, impulse)))
"""


def test_the_compiled_kernels_are_found_in_the_disk_cache_by_the_next_process(tmp_path):
    """The kernels compile once per machine, not once per process: a second process (a cache directory of its
    own, NUMBA_CACHE_DIR) loads all four from the cache the first one wrote, compiling none."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", _CACHE_PROBE], env=env, capture_output=True, text=True,
                           timeout=300, check=True).stdout.split() for _ in range(2)]
    assert runs[0] == ["0", "4"]  # the first compiles every kernel into the empty cache
    assert runs[1] == ["4", "0"]  # the second loads every one of them
