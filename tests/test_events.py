"""The robot-free pieces of event handling, on synthetic data: crossing brackets, root location, step control, Zeno."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

from bundleimpact.hybrid._events import ahead, crossing_bracket, locate, newton_crossing, next_step, zeno_time
from bundleimpact.tolerances import ARM_TOL

TOL = 1e-12


# ------------------------------------------------------------ crossing brackets
def test_the_first_crossing_is_bracketed():
    assert crossing_bracket([1.0, 0.5, -0.1, -0.3], armed=True) == ((1, 2), True)
    assert crossing_bracket([1.0, 0.5, 0.2], armed=True) == (None, True)


def test_a_start_on_the_surface_counts_only_when_armed():
    assert crossing_bracket([-0.5 * ARM_TOL, -1.0], armed=True) == ((0, 1), True)
    assert crossing_bracket([-2.0 * ARM_TOL, -1.0], armed=True) == (None, False)  # started inside: no crossing
    assert crossing_bracket([0.0, -1.0], armed=False) == (None, False)  # just fired: must be positive first
    assert crossing_bracket([0.0, 0.1, -1.0], armed=False) == ((1, 2), True)


def test_a_wrapped_angle_is_no_crossing():
    """h of a continuous joint jumps from +pi to -pi at the antipode: not a crossing, the search starts afresh."""
    assert crossing_bracket([3.0, 3.1, -3.1, -3.0], armed=True, max_jump=math.pi) == (None, False)
    assert crossing_bracket([3.0, -3.1, 0.2, -0.1], armed=True, max_jump=math.pi) == ((2, 3), True)
    assert crossing_bracket([3.0, 3.1, -3.1], armed=True)[0] == (1, 2)  # without max_jump it is one


# ------------------------------------------------------------ root location
def linear(rate: float, root: float):
    return lambda tau: rate * (root - tau)


@pytest.mark.parametrize("rate", [1.0, 1e4, 1e8, 1e14])
def test_a_crossing_is_located_just_after_the_root_at_any_speed(rate):
    """A fast crossing once leaves |g| ~ rate event_tol at the located time, which was taken for a jump."""
    g = linear(rate, 0.3)
    tau = locate(g, 0.25, 0.5, g(0.0), 1.0, TOL)
    assert tau is not None and g(tau) < 0.0 and 0.3 <= tau <= 0.3 + 2 * TOL


def test_a_wrong_bracket_moves_to_where_the_crossing_is():
    g = linear(1.0, 0.3)
    for lo, hi in ((0.5, 0.75), (0.0, 0.1)):  # the dense output said later / earlier than the re-integration
        tau = locate(g, lo, hi, g(0.0), 1.0, TOL)
        assert tau is not None and 0.3 <= tau <= 0.3 + 2 * TOL


def test_no_crossing_and_a_jump_give_none():
    assert locate(lambda tau: 1.0 + tau, 0.2, 0.4, 1.0, 1.0, TOL) is None

    def wrapped(tau: float) -> float:  # an angle wrapping at tau = 0.5, never zero
        return math.remainder(2.0 + 4.0 * tau, 2 * math.pi)

    assert locate(wrapped, 0.25, 0.75, wrapped(0.0), 1.0, TOL, max_jump=math.pi) is None


def test_a_start_already_past_the_crossing_fires_at_once():
    assert locate(linear(1.0, -0.1), 0.0, 0.5, -0.1, 1.0, TOL) == 0.0


# ------------------------------------------------------------ step control and Zeno
def test_step_control_is_bounded():
    assert next_step(1.0, 0.0) == 5.0
    assert next_step(1.0, 1.0) == pytest.approx(0.9)
    assert next_step(1.0, 1e9) == 0.2
    assert next_step(1.0, 1e-12) == 5.0
    assert next_step(1.0, math.nan) == next_step(1.0, math.inf) == 0.25  # a step that blew up
    assert 0.2 <= next_step(1.0, 2.0) < 0.9  # a rejected step is retried smaller


def test_geometric_impacts_accumulate_where_the_series_says():
    r, t1 = 0.5, 0.3
    times = list(t1 + np.cumsum([0.0] + [2 * t1 * r**k for k in range(1, 30)]))
    assert zeno_time(times, 6) == pytest.approx(t1 * (1 + r) / (1 - r), abs=1e-12)
    assert zeno_time(times[:6], 6) is None  # too few impacts yet
    assert zeno_time([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 6) is None  # periodic: no accumulation
    assert zeno_time([0.0, 1.0, 1.0], 2) == 1.0  # coinciding impacts
    assert zeno_time([0.0, 1.0, 1.0, 1.5, 1.75], 4) is None  # coinciding before the last: no geometric series


# ------------------------------------------------------------ Newton location
def counted(f):
    calls = []

    def g(tau: float) -> float:
        calls.append(tau)
        return f(tau)

    return g, calls


@pytest.mark.parametrize("offset", [1e-6, -1e-6, 1e-9, 0.0])
def test_newton_certifies_a_crossing_in_four_evaluations(offset):
    """g = cos(3 tau) - 0.5 crosses at pi / 9: from a guess within 1e-6, at most four evaluations of g,
    the result with g < 0, half an event_tol after the root (the same offset whatever the guess)."""
    root = math.pi / 9
    g, calls = counted(lambda tau: math.cos(3 * tau) - 0.5)
    tau = newton_crossing(g, lambda tau: -3 * math.sin(3 * tau), root + offset, g(0.0), 1.0, TOL)
    calls.pop(0)  # g(0), the step start's value, is known to the caller
    assert len(calls) <= 4
    assert tau is not None and g(tau) < 0.0 and tau == pytest.approx(root + 0.5 * TOL, abs=1e-15)


def test_newton_gives_up_where_brent_must_decide():
    g = linear(1.0, 0.3)
    assert newton_crossing(lambda tau: 1.0 + tau, lambda tau: 1.0, 0.5, 1.0, 1.0, TOL) is None  # no approach
    assert newton_crossing(g, lambda tau: -1.0, 0.5, -0.3, 1.0, TOL) is None  # started inside
    assert newton_crossing(linear(1.0, 1.5), lambda tau: -1.0, 0.9, 1.5, 1.0, TOL) is None  # root beyond h
    rate = 1e14  # |g| at the iterates far above a jump of 1: a wrapped angle, not a zero
    assert newton_crossing(linear(rate, 0.3), lambda tau: -rate, 0.2, 0.3 * rate, 1.0, TOL, max_jump=1.0) is None


@pytest.mark.parametrize("rate", [1.0, 1e4, 1e8])
def test_locate_with_a_slope_agrees_with_brent(rate):
    g = linear(rate, 0.3)
    plain = locate(g, 0.25, 0.5, g(0.0), 1.0, TOL)
    fast = locate(g, 0.25, 0.5, g(0.0), 1.0, TOL, slope=lambda tau: -rate, guess=0.3 + 1e-7)
    for tau in (plain, fast):
        assert tau is not None and g(tau) < 0.0 and 0.3 <= tau <= 0.3 + 2 * TOL
    fallback = locate(g, 0.25, 0.5, g(0.0), 1.0, TOL, slope=lambda tau: 1.0, guess=0.3)  # a wrong slope: Brent
    assert fallback is not None and 0.3 <= fallback <= 0.3 + 2 * TOL


def test_next_step_uses_the_pairs_exponent():
    assert next_step(1.0, 2.0**8, exponent=1 / 8) == pytest.approx(0.45)
    assert next_step(1.0, 2.0**5) == pytest.approx(0.45)


@pytest.mark.parametrize("offset", [1e-9, -1e-9, 1e-8])
def test_newton_aimed_early_still_returns_half_a_tolerance_after_the_root(offset):
    """``aim`` = 0.5 aims each iterate half an event_tol before the root estimate (the perturbation of event times
    tests/test_no_missed_event.py runs the drops with): the result is still certified after the root of
    g = cos(3 tau) - 0.5, within 2 event_tol of it, with g >= 0 at some evaluated point before it."""
    root = math.pi / 9
    g, calls = counted(lambda tau: math.cos(3 * tau) - 0.5)
    tau = newton_crossing(g, lambda tau: -3 * math.sin(3 * tau), root + offset, g(0.0), 1.0, TOL, aim=0.5)
    assert tau is not None and g(tau) < 0.0 and root <= tau <= root + 2 * TOL
    assert any(x < root and g(x) >= 0.0 for x in calls[1:])


@pytest.mark.parametrize("offset", [1e-8, -1e-8, 1e-9])
def test_newton_with_the_dense_certificate_takes_two_evaluations(offset):
    """With ``near`` (g on the dense output of the last re-integrated step, here g itself) the iterate after the first
    is aimed at the answer: two evaluations of g from a guess within 1e-8 of the root of cos(3 tau) - 0.5 (one
    Newton step then lands within |g''/2g'| 1e-16 of it), the result with g < 0 and g >= 0 an event_tol before it,
    event_tol / 2 after the root. From 1e-6 the first step misses by ~1e-12 and the iteration goes on (at most four
    evaluations, as without ``near``)."""
    root = math.pi / 9
    g, calls = counted(lambda tau: math.cos(3 * tau) - 0.5)
    certified = []

    def near(tau: float, x: float) -> float:
        certified.append((tau, x))
        return math.cos(3 * x) - 0.5

    tau = newton_crossing(g, lambda tau: -3 * math.sin(3 * tau), root + offset, g(0.0), 1.0, TOL, near=near)
    calls.pop(0)
    assert len(calls) == 2
    assert tau is not None and g(tau) < 0.0 and tau == pytest.approx(root + 0.5 * TOL, abs=1e-15)
    assert certified == [(tau, tau - TOL)] and near(tau, tau - TOL) >= 0.0
    g, calls = counted(lambda tau: math.cos(3 * tau) - 0.5)
    far = newton_crossing(g, lambda tau: -3 * math.sin(3 * tau), root + 100 * offset, g(0.0), 1.0, TOL, near=near)
    assert len(calls) - 1 <= 4 and far is not None and g(far) < 0.0 and root <= far <= root + 2 * TOL


def test_newton_with_the_dense_certificate_refuses_a_second_crossing_before_it():
    """A certificate that sees g < 0 an event_tol before the answer (another crossing there) gives None: the caller
    then falls back to Brent's method."""
    root = math.pi / 9
    g = lambda tau: math.cos(3 * tau) - 0.5  # noqa: E731
    tau = newton_crossing(g, lambda tau: -3 * math.sin(3 * tau), root + 1e-7, g(0.0), 1.0, TOL,
                          near=lambda tau, x: -1.0)
    assert tau is None


@pytest.mark.parametrize("f", [lambda x: 0.3 - x, lambda x: math.cos(3.0 * x) - 0.2, lambda x: (0.7 - x) ** 3,
                               lambda x: math.exp(-8.0 * x) - 0.5, lambda x: 0.5 - x - 0.4 * math.sin(9.0 * x)])
def test_the_bracketed_root_agrees_with_brent_without_evaluating_the_ends(f):
    """Illinois' root from the ends' values (never evaluated again) is Brent's to the tolerance asked, in fewer
    evaluations of f than Brent (which evaluates the ends too); even a triple root (the slowest case) is found."""
    from scipy.optimize import brentq

    from bundleimpact.hybrid._events import bracketed_root

    lo, hi, xtol = 0.0, 1.0, 1e-9
    calls = []

    def counted(x: float) -> float:
        assert lo < x < hi  # never an end
        calls.append(x)
        return f(x)

    root = bracketed_root(counted, lo, hi, f(lo), f(hi), xtol)
    ref, info = brentq(f, lo, hi, xtol=1e-13, maxiter=500, full_output=True)
    assert root is not None and abs(root - ref) <= xtol
    assert len(calls) <= info.function_calls


def test_the_bracketed_root_refuses_ends_of_one_sign_and_returns_an_end_on_the_root():
    from bundleimpact.hybrid._events import bracketed_root

    assert bracketed_root(lambda x: 1.0, 0.0, 1.0, 1.0, 2.0, 1e-9) is None
    assert bracketed_root(lambda x: math.nan, 0.0, 1.0, 1.0, -1.0, 1e-9) is None  # a non-finite value: no root
    assert bracketed_root(lambda x: x, 0.0, 1.0, 0.0, 1.0, 1e-9) == 0.0
    assert bracketed_root(lambda x: x - 1.0, 0.0, 1.0, -1.0, 0.0, 1e-9) == 1.0


@pytest.mark.parametrize("name", ["compass_gait", "rimless_wheel"])
def test_events_located_through_short_extensions_are_those_of_full_reintegrations(name, monkeypatch):
    """The walkers' strikes located with Newton's second iterate as a Heun extension of its first, forward or back
    (`_Run._extension`: every strike but where Heun's error refuses it) happen where they do with a re-integration
    from the step's start for every iterate (EXTENSION_STEP = 0): ten strides at 1e-10 agree to 1e-9 s in every
    strike time and 1e-8 in the state after it, and the steps tile the run's time (each forward extension's base
    first, a step cut back from its base alone)."""
    import bundleimpact as bi
    from bundleimpact.gait.walker import Walker
    from bundleimpact.hybrid.options import GAIT_OPTIONS

    sim = importlib.import_module("bundleimpact.hybrid.simulate")  # the module (the package exports a function)

    slope = math.radians(3.0) if name == "compass_gait" else 0.08
    robot = bi.load(name)
    x = bi.gait.find_limit_cycle(robot, slope=slope).fixed_point
    options = GAIT_OPTIONS.replace(rtol=1e-10, atol=1e-10, method="DOP853")
    taken = []
    original = sim._Run._extension

    def counted(self, base, t1):  # noqa: ANN001, ANN202
        out = original(self, base, t1)
        taken.append(out is not None)
        return out

    monkeypatch.setattr(sim._Run, "_extension", counted)
    run = Walker(robot, slope, options=options).walk(x, steps=10)
    assert sum(taken) >= len(run.impacts) - 1  # (nearly) every strike, its first iterate on either side of it
    monkeypatch.setattr(sim, "EXTENSION_STEP", 0.0)
    ref = Walker(robot, slope, options=options).walk(x, steps=10)
    assert len(run.impacts) == len(ref.impacts) == 10
    for e, f in zip(run.impacts, ref.impacts, strict=True):
        assert abs(e.time - f.time) <= 1e-9
        assert np.abs(e.v_plus - f.v_plus).max() <= 1e-8
    ends = np.array([(s.t0, s.t1) for s in run.steps])
    assert np.all(ends[1:, 0] == ends[:-1, 1]) and np.all(ends[:, 1] > ends[:, 0])  # contiguous, forward


def test_an_extension_is_refused_where_heuns_error_exceeds_its_tolerance():
    """`_Run._extension` from a step's end: 3e-5 s on it (its second-order terms 1e-9) equals the full step to
    there to 1e-12; far on (a hundredth of a second of the compass gait's swing) its Euler-Heun difference
    exceeds EXTENSION_TOL of the tolerance and it is refused (None: the caller re-integrates)."""
    import bundleimpact as bi
    from bundleimpact.gait.walker import Walker
    from bundleimpact.hybrid._flow import Flow
    from bundleimpact.hybrid.options import SimulationOptions
    from bundleimpact.hybrid.simulate import _Run

    robot = bi.load("compass_gait")
    walker = Walker(robot, math.radians(3.0))
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=math.radians(3.0)).fixed_point)
    flow = Flow(robot, method="DOP853")
    flow.set_contacts([walker.contacts[walker.spec.feet[0]]], q)
    opts = SimulationOptions(rtol=1e-5, atol=1e-5, method="DOP853")  # the extension's error allowance: ~1e-8
    run = _Run(robot, flow, [], None, opts)
    a = flow.acceleration(0.0, q, v)
    base, _ = flow.step(0.0, q, v, a, 0.05, 1e-12, 1e-12)
    ext = run._extension(base, 0.05 + 3e-5)
    full, _ = flow.step(0.0, q, v, a, 0.05 + 3e-5, 1e-12, 1e-12)
    assert ext is not None and ext.t0 == base.t1 and ext.t1 == 0.05 + 3e-5
    assert np.abs(ext.q1 - full.q1).max() <= 1e-12 and np.abs(ext.v1 - full.v1).max() <= 1e-12
    mid = ext.state(0.05 + 1.5e-5, robot.model)  # its dense output between its ends
    ref = flow.step(0.0, q, v, a, 0.05 + 1.5e-5, 1e-12, 1e-12)[0]
    assert np.abs(mid[0] - ref.q1).max() <= 1e-12 and np.abs(mid[1] - ref.v1).max() <= 1e-12
    assert run._extension(base, 0.06) is None


@pytest.mark.parametrize("method", ["RK45", "DOP853"])
def test_an_extension_back_from_a_steps_end_is_that_step_cut_short(method):
    """`_Run._extension` 3e-5 s back from a step's end (a first iterate past the crossing): the full step to there
    to 1e-12 in its end state, and a step from the same start (`Step.truncated`) whose dense output is the base's
    own interpolant (to 1e-15 at three points inside), for either pair's interpolant."""
    import bundleimpact as bi
    from bundleimpact.gait.walker import Walker
    from bundleimpact.hybrid._flow import Flow
    from bundleimpact.hybrid.options import SimulationOptions
    from bundleimpact.hybrid.simulate import _Run

    robot = bi.load("compass_gait")
    walker = Walker(robot, math.radians(3.0))
    q, v = walker.lift(bi.gait.find_limit_cycle(robot, slope=math.radians(3.0)).fixed_point)
    flow = Flow(robot, method=method)
    flow.set_contacts([walker.contacts[walker.spec.feet[0]]], q)
    run = _Run(robot, flow, [], None, SimulationOptions(rtol=1e-5, atol=1e-5, method=method))
    a = flow.acceleration(0.0, q, v)
    base, _ = flow.step(0.0, q, v, a, 0.01, 1e-12, 1e-12)  # short: RK45's own error ~1e-14
    cut = run._extension(base, 0.01 - 3e-5)
    full, _ = flow.step(0.0, q, v, a, 0.01 - 3e-5, 1e-12, 1e-12)
    assert cut is not None and cut.t0 == 0.0 and cut.t1 == 0.01 - 3e-5 and cut.q0 is base.q0
    assert np.abs(cut.q1 - full.q1).max() <= 1e-12 and np.abs(cut.v1 - full.v1).max() <= 1e-12
    for t in (0.001, 0.005, 0.0099):
        for x, y in zip(cut.state(t, robot.model), base.state(t, robot.model), strict=True):
            assert np.abs(x - y).max() <= 1e-15


def test_brents_fallback_starts_from_the_brackets_values_and_never_evaluates_them_again():
    """`locate` without Newton: g(0) is the caller's g0 and the bracket's ends are evaluated once, so a caller's start
    value that a re-evaluation would not reproduce (g(0) < 0 < g0 here) gives a crossing, not scipy's raw sign
    error, and the root of g(tau) = 0.3 - tau is found to event_tol with no evaluation at 0 or twice at an end."""
    calls: list[float] = []

    def g(tau: float) -> float:
        calls.append(tau)
        return -1.0 if tau == 0.0 else 0.3 - tau

    tau = locate(g, 0.5, 0.8, 1.0, 1.0, 1e-10)  # g(lo) < 0: the crossing is before lo, from g0 at 0
    assert tau is not None and 0.3 <= tau <= 0.3 + 2e-10
    assert 0.0 not in calls and calls.count(0.5) == 1
    calls.clear()
    tau = locate(g, 0.1, 0.2, 1.0, 1.0, 1e-10)  # g(hi) > 0: on to the step's end
    assert tau is not None and 0.3 <= tau <= 0.3 + 2e-10
    assert calls.count(0.2) == 1 and calls.count(1.0) == 1 and 0.0 not in calls


# ------------------------------------------------------------ the crossing a step's samples predict
@pytest.mark.parametrize("k, r1, r2", [(1.0, 1.3, 4.0), (-2.0, 1.7, -3.0), (0.5, 1.05, 1.05 + 1e-9)])
def test_the_predicted_crossing_is_the_parabolas_first_root_past_the_step(k, r1, r2):
    """`ahead` on the samples at s = 0, 1/2, 1 of p(s) = k (s - r1)(s - r2), positive on [0, 1] with its first
    root past the step's end at r1 (convex, concave, a double root): (r1 - 1) h, for any step size h."""
    def p(s: float) -> float:
        return k * (s - r1) * (s - r2)

    for h in (1e-3, 0.3, 2.0):
        assert math.isclose(ahead(p(0.0), p(0.5), p(1.0), h), (r1 - 1.0) * h, rel_tol=1e-6 if r2 - r1 < 1e-6 else 1e-12)


def test_a_straight_fall_is_predicted_and_a_rise_or_a_turn_away_is_not():
    assert math.isclose(ahead(3.0, 2.0, 1.0, 0.5), 0.25)  # linear: g1 / |dg/dt| = 1 / (2 / 0.5 s)
    assert ahead(1.0, 2.0, 3.0, 0.5) == math.inf  # rising
    assert ahead(1.0, 0.5, 0.5, 0.5) == math.inf  # turning up within the step: p'(1) = 0.5 > 0

    def p(s: float) -> float:  # falling at the end, but its minimum (at s = 1.2) is above zero
        return (s - 1.2) ** 2 + 0.1

    assert ahead(p(0.0), p(0.5), p(1.0), 0.5) == math.inf


def test_a_strike_predicted_within_the_next_step_is_reached_without_a_rejected_step(monkeypatch):
    """The rimless wheel at 1e-6: its stance dynamics run on past the strike, where the error control rejected
    the long step that would have crossed it (one a stride); ending that step just past the crossing its samples
    predict (`_Run._ahead`) takes fewer evaluations for the same strikes, to 1e-6 s (the tolerance's own), and
    every step still tiles the run. Without the cut (`_AHEAD_FLOOR` = 1: never below the error control's size)
    the rejections come back."""
    import bundleimpact as bi
    from bundleimpact.gait.walker import Walker
    from bundleimpact.hybrid.options import GAIT_OPTIONS

    sim = importlib.import_module("bundleimpact.hybrid.simulate")
    robot = bi.load("rimless_wheel")
    x = bi.gait.find_limit_cycle(robot, slope=0.08).fixed_point
    options = GAIT_OPTIONS.replace(rtol=1e-6, atol=1e-6, method="DOP853")
    run = Walker(robot, 0.08, options=options).walk(x, steps=10)
    monkeypatch.setattr(sim, "_AHEAD_FLOOR", 1.0)
    ref = Walker(robot, 0.08, options=options).walk(x, steps=10)
    assert len(run.impacts) == len(ref.impacts) == 10
    assert run.aba_calls < ref.aba_calls - 5 * 12  # at least five rejected DOP853 steps (12 stages) fewer
    for e, f in zip(run.impacts, ref.impacts, strict=True):
        assert abs(e.time - f.time) <= 1e-6
    ends = np.array([(s.t0, s.t1) for s in run.steps])
    assert np.all(ends[1:, 0] == ends[:-1, 1]) and np.all(ends[:, 1] > ends[:, 0])
