r"""The pieces of event handling that need no robot: crossing brackets, root location, step control, Zeno.

Each works on plain numbers (samples of a guard along a step, a scalar function
of the step size), so it is tested alone with synthetic data; `bundleimpact.hybrid.simulate`
composes them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from bundleimpact.tolerances import ARM_TOL, ZENO_RATIO_TOL, ZENO_TIME_TOL


def crossing_bracket(
    values: Sequence[float], armed: bool, max_jump: float = math.inf
) -> tuple[tuple[int, int] | None, bool]:
    """The first pair of samples (k - 1, k) where h crosses from the admissible side to h < 0.

    Args:
        values: h at increasing sample times along a step, values[0] at its start.
        armed: The guard may fire from the start (values[0] >= -ARM_TOL counts as admissible);
            a disarmed guard (just fired) must first be seen positive.
        max_jump: A change of h between neighbours larger than this is a wrap (a continuous
            joint's angle at its antipode), not a crossing: the search starts afresh after it.

    Returns:
        (bracket or None, whether an admissible sample was seen).
    """
    seen = armed and values[0] >= -ARM_TOL
    for k in range(1, len(values)):
        if abs(values[k - 1] - values[k]) > max_jump:
            seen = values[k] > 0.0 and (armed or seen)
            continue
        if seen and values[k] < 0.0:
            return (k - 1, k), True
        seen = seen or values[k] > 0.0
    return None, seen


def locate(
    g: Callable[[float], float], lo: float, hi: float, g0: float, h: float, event_tol: float,
    max_jump: float = math.inf,
    *,
    slope: Callable[[float], float] | None = None,
    guess: float | None = None,
    near: Callable[[float, float], float] | None = None,
) -> float | None:
    """The first crossing of g from >= 0 to < 0 in [0, h] near the bracket [lo, hi], or None.

    g is evaluated on re-integrated steps (g(tau): the guard after a step of size tau);
    the bracket comes from the dense output, and where the two disagree it moves to
    [0, lo] or [hi, h]. The result tau has g(tau) < 0 and lies within 2 ``event_tol``
    after the crossing (Brent's method). None where g does not cross, or where Brent
    converged onto a jump of g larger than ``max_jump`` / 2 (a wrapped angle, not a zero).

    Args:
        g: The function of the step size.
        lo: Bracket start [s] (g(lo) >= 0 expected).
        hi: Bracket end [s] (g(hi) < 0 expected).
        g0: g(0), the value at the step start.
        h: The step size [s].
        event_tol: Time tolerance [s].
        max_jump: Largest jump of g that is continuous motion (inf: g is continuous).
        slope: dg/dtau at the tau of the last call of g (the guard's rate at the re-integrated
            step's end), with ``guess``: then Newton's method is tried first (`newton_crossing`),
            and Brent's only where it does not certify a crossing.
        guess: A first estimate of the crossing [s] (the dense output's root).
        near: g at x on the dense output of the re-integrated step of size tau, ``near(tau, x)``, for x within
            an ``event_tol`` before tau: Newton's certificate before the crossing then costs no step
            (`newton_crossing`).
    """
    if slope is not None and guess is not None and 0.0 < guess < h:
        tau = newton_crossing(g, slope, guess, g0, h, event_tol, max_jump, near=near)
        if tau is not None:
            return tau
    g_lo = g(lo) if lo > 0.0 else g0
    if g_lo < 0.0:  # already crossed before lo
        if g0 < 0.0:
            return 0.0
        lo, hi, g_lo, g_hi = 0.0, lo, g0, g_lo
    else:
        g_hi = g(hi)
        if g_hi >= 0.0:
            if hi >= h:
                return None
            lo, hi, g_lo, g_hi = hi, h, g_hi, g(h)
            if g_hi >= 0.0:
                return None
    if g_lo <= 0.0:
        return lo
    ends = {lo: g_lo, hi: g_hi}  # Brent from the values the bracket was decided on (not evaluated again)
    tau = brentq(lambda x: ends[x] if x in ends else g(x), lo, hi, xtol=event_tol, rtol=4 * np.finfo(float).eps,
                 maxiter=200)
    g_tau = ends[tau] if tau in ends else g(tau)
    if abs(g_tau) > 0.5 * max_jump:
        return None
    return tau if g_tau < 0.0 else min(hi, tau + event_tol)


def newton_crossing(
    g: Callable[[float], float], slope: Callable[[float], float], guess: float, g0: float, h: float,
    event_tol: float, max_jump: float = math.inf, max_iter: int = 6, aim: float = 0.0,
    near: Callable[[float, float], float] | None = None,
) -> float | None:
    r"""A crossing of g from >= 0 to < 0 by Newton's method from ``guess``, certified, or None.

    Newton steps :math:`\tau \leftarrow \tau - g(\tau) / g'(\tau)` (``slope`` gives :math:`g'` at
    the last evaluated :math:`\tau`) until a step, or its predicted error :math:`|g''/2g'|\,\delta^2`
    (:math:`g''` from the last two slopes, ten times over), is below ``event_tol`` / 4. The last evaluated
    iterate :math:`\tau_k` is within 1.5 event_tol of the root estimate :math:`r` as a rule, and then
    the result is always :math:`r + \epsilon/2` (:math:`\epsilon` = event_tol; the same offset from the
    root in every run, so return maps differenced at small perturbations see no jitter of location),
    certified by g < 0 there and a point with g >= 0 within 2 event_tol before it: :math:`\tau_k` itself
    where :math:`g(\tau_k) \ge 0` (one evaluation), else :math:`r - \epsilon/2` (two). Three or four
    evaluations of g from a guess within about 1e-6 h.
    None (the caller falls back to Brent's method) where an iterate leaves (0, h], the slope is not
    negative (no approach), the iteration does not settle, or the certificate fails (another crossing
    nearby, a jump of g); the crossing found need not be the first in [0, h] if g has several, so
    callers give a guess within the first bracket. ``aim`` > 0 aims each iterate ``aim`` event_tol before the
    root estimate (at most halfway to 0): the event times then move by about that much, which the tests use to
    perturb a run's events (tests/test_no_missed_event.py).

    With ``near`` (g on the dense output of the step re-integrated to tau, at a point x just before tau), each
    iterate after the first is aimed at the answer itself, :math:`\tau_{k+1} = r_k + \epsilon/2`: where its own
    root estimate :math:`r_{k+1}` agrees with :math:`r_k` to :math:`\epsilon/4` and g < 0 there, it is the result,
    certified before the crossing by ``near`` >= 0 an event_tol earlier (no step more). Two evaluations of g from a
    guess whose Newton step converges at once (the walkers' strikes at tight tolerances), three from one a step
    short of it (their long steps at loose ones), instead of three or four and four.
    """
    if not g0 >= 0.0:
        return None
    tau, previous, aimed = guess, None, math.nan  # aimed: the root estimate the iterate tau was placed after
    for _ in range(max_iter):
        value = g(tau)
        rate = slope(tau)
        if not (math.isfinite(value) and rate < 0.0) or abs(value) > 0.5 * max_jump:
            return None
        step = value / rate
        root = tau - step
        if not 0.0 < root <= h:
            return None
        if near is not None:  # every iterate aimed at the answer: accepted where its root estimate holds
            if value < 0.0 and abs(root - aimed) <= 0.25 * event_tol:
                lo = tau - event_tol
                return tau if lo <= 0.0 or near(tau, lo) >= 0.0 else None
            if root + 0.5 * event_tol >= h:
                return None
            aimed = root
            tau = root + (0.5 - aim) * event_tol
            continue
        # Newton's error after this step: |g'' / 2 g'| step^2, g'' from the last two slopes (10x margin)
        miss = abs(step) if previous is None else 5.0 * abs((rate - previous[1]) / (tau - previous[0]) / rate) * step**2
        if abs(step) <= 0.25 * event_tol or miss <= 0.25 * event_tol:
            break
        previous, tau = (tau, rate), (max(0.5 * root, root - aim * event_tol) if aim else root)
    else:
        return None
    if abs(step) > 1.5 * event_tol:  # the last iterate is too far to bound the crossing: both sides of the root
        hi = min(h, root + 0.5 * event_tol)
        lo = hi - event_tol
        return hi if g(hi) < 0.0 and (lo <= 0.0 or g(lo) >= 0.0) else None
    hi = min(h, root + 0.5 * event_tol)  # always half a tolerance after the root: no jitter between runs
    if value >= 0.0:  # tau is before the crossing (root >= tau): certify the point just after it
        return hi if hi > tau and g(hi) < 0.0 else None
    lo = root - 0.5 * event_tol  # tau is after it: certify a point just before it, and hi
    return hi if (lo <= 0.0 or g(lo) >= 0.0) and g(hi) < 0.0 else None


def bracketed_root(f: Callable[[float], float], lo: float, hi: float, f_lo: float, f_hi: float, xtol: float,
                   max_iter: int = 60) -> float | None:
    r"""A root of f in [lo, hi] from the values at its ends (f_lo and f_hi of opposite signs, not evaluated
    again), by the Illinois method (regula falsi that halves the stale end's value when the same end moves
    twice: superlinear, order about 1.44, and always bracketed), to a bracket of at most xtol (after
    ``max_iter`` evaluations, the last iterate); None where the ends' signs do not differ or f is not finite.
    `bundleimpact.hybrid.simulate`'s first guess of a crossing on a step's dense output, where the ends are
    the samples already taken (Brent's method evaluates them again)."""
    if f_lo == 0.0:
        return lo
    if f_hi == 0.0:
        return hi
    if not (f_lo > 0.0) != (f_hi > 0.0):
        return None
    side, x = 0, lo
    for _ in range(max_iter):
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        if not lo < x < hi:  # rounding at a flat end: bisect
            x = 0.5 * (lo + hi)
        fx = f(x)
        if fx == 0.0 or not math.isfinite(fx):
            return x if fx == 0.0 else None
        if (fx > 0.0) == (f_lo > 0.0):
            lo, f_lo = x, fx
            if side < 0:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = x, fx
            if side > 0:
                f_lo *= 0.5
            side = 1
        if hi - lo <= xtol:
            return x
    return x


def ahead(g0: float, g_mid: float, g1: float, h: float) -> float:
    r"""The time [s] from a step's end to the crossing of h = 0 that its three samples predict, or inf.

    The parabola through a guard's values at the step's start, middle and end (g0, g_mid, g1 > 0; step size h),
    :math:`p(s) = g_0 + b s + c s^2` in the fraction s of the step with :math:`c = 2 (g_0 - 2 g_{mid} + g_1)` and
    :math:`b = g_1 - g_0 - c`, has its first root past the end at :math:`s^* > 1`; the answer is
    :math:`(s^* - 1) h`, inf where the parabola does not come back to zero ahead (rising, or turning away).
    """
    c = 2.0 * (g0 - 2.0 * g_mid + g1)
    b = g1 - g0 - c
    slope = b + 2.0 * c  # p'(1)
    if not slope < 0.0:  # rising at the end (or turning there): no crossing predicted
        return math.inf
    # p(1 + u) = g1 + slope u + c u^2 = 0 for the smallest u > 0
    disc = slope * slope - 4.0 * c * g1
    if disc < 0.0:  # falling but turning back up before it reaches zero
        return math.inf
    u = 2.0 * g1 / (-slope + math.sqrt(disc))  # the stable form of the smaller positive root
    return u * h if u > 0.0 else math.inf


def next_step(h: float, err: float, exponent: float = 0.2) -> float:
    """The next step size after a step of size h with error norm err: 0.9 err^(-exponent) h, within [0.2, 5] h.

    ``exponent`` is 1 / (order of the error estimate + 1): 1/5 for Dormand-Prince 5(4), 1/8 for DOP853.

    The same rule retries a rejected step (err > 1: at most 0.9 h) and grows an accepted one;
    a non-finite err (the step blew up) quarters h, a zero err grows it fivefold.
    """
    if not math.isfinite(err):
        return 0.25 * h
    if not err > 0.0:
        return 5.0 * h
    return h * min(5.0, max(0.2, 0.9 * err**-exponent))


class StepControl:
    r"""The step sizes of one run: `next_step`'s rule, or proportional-integral control of the accepted steps.

    With ``gains`` :math:`(\alpha, \beta)` and e = ``exponent``, an accepted step with error norm
    :math:`\epsilon_n` (the one before it :math:`\epsilon_{n-1}`) is followed by

    .. math::
        h_{n+1} = h_n \min\big(5, \max\big(0.2,\ 0.9\,\epsilon_n^{-\alpha e}\,\epsilon_{n-1}^{\beta e}\big)\big)

    (Gustafsson's PI controller, Hairer, Norsett and Wanner, *Solving ODEs I*, II.4: the memory of the last
    error damps the growth after a step whose estimate was small by cancellation, which the next one pays with a
    rejection); a rejected or non-finite step, the first accepted one, an error so small that `next_step` grows
    h fivefold (an estimate at rounding level, whose digits must not steer h: it is not remembered either), and
    ``gains`` None are `next_step`'s rule. DOP853's estimate (a difference of its 8th- and 5th/3rd-order
    solutions) passes through small values step to step on the walkers, so its pair uses (0.6, 0.2)
    (`bundleimpact.hybrid._flow`): measured on 50 compass gait strides at 1e-10, one rejected step in 16
    instead of six in 20 and 12039 dynamics evaluations instead of 14587 (benchmarks/bench_drake.py prints
    the evaluations; tests/test_kernels_stance.py checks fewer rejections and evaluations on ten strides).

    Args:
        exponent: 1 / (order of the error estimate + 1).
        gains: (alpha, beta), or None for `next_step`'s rule throughout.
    """

    def __init__(self, exponent: float, gains: tuple[float, float] | None = None) -> None:
        self.exponent, self.gains = exponent, gains
        self.previous: float | None = None  # the error norm of the last accepted step

    def __call__(self, h: float, err: float) -> float:
        """The next step size after a step of size h with error norm err (accepted when err <= 1)."""
        if self.gains is None or not 0.0 < err <= 1.0:
            if err == 0.0:
                self.previous = None
            return next_step(h, err, self.exponent)
        if 0.9 * err ** -self.exponent >= 5.0:  # an error at rounding level (a tiny step): the largest growth,
            self.previous = None  # and no memory of its digits
            return 5.0 * h
        previous, self.previous = self.previous, err
        if previous is None:
            return next_step(h, err, self.exponent)
        alpha, beta = self.gains
        factor = 0.9 * err ** (-alpha * self.exponent) * previous ** (beta * self.exponent)
        return h * min(5.0, max(0.2, factor))


def zeno_time(times: Sequence[float], window: int) -> float | None:
    r"""The accumulation time of impact times that shrink geometrically, else None.

    With the last ``window`` + 1 times, gaps :math:`d_k` and ratios :math:`r_k = d_k / d_{k-1}`:
    Zeno when the ratios agree to ZENO_RATIO_TOL, r < 1, and the time left,
    :math:`d\,r / (1 - r)`, is below ZENO_TIME_TOL max(1, t); the estimate is t plus it.
    Coinciding last times (a zero gap) are Zeno at once.
    """
    if len(times) < window + 1:
        return None
    last = [float(x) for x in times[-(window + 1):]]  # a few floats: plain arithmetic (numpy costs more here)
    gaps = [last[k + 1] - last[k] for k in range(len(last) - 1)]
    if gaps[-1] <= 0.0:
        return last[-1]
    if any(g <= 0.0 for g in gaps[:-1]):
        return None  # a repeated time before the last: no geometric series (r = 0 or undefined)
    ratios = [gaps[k + 1] / gaps[k] for k in range(len(gaps) - 1)]
    r = ratios[-1]
    if not (0.0 < r < 1.0) or max(ratios) - min(ratios) > ZENO_RATIO_TOL * r:
        return None
    remaining = gaps[-1] * r / (1.0 - r)
    if remaining > ZENO_TIME_TOL * max(1.0, times[-1]):
        return None
    return float(times[-1]) + remaining
