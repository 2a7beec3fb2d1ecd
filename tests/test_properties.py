"""Property tests of the whole public API: garbage is refused in one clear line, valid input answered right.

Every argument slot of every public function in `GARBAGE` gets values drawn by
tests/strategies.py that are invalid for that slot: the call must raise a
`bundleimpact.BundleImpactError` whose message is one line and quotes no library
internals (`strategies.refused`). Random valid inputs must give finite results of
the right shape that satisfy the identities of the maths (momentum map, connection,
impact law, conservation laws, round trips). Slots with a known defect are
``xfail(strict=True)`` with the defect in one line (`KNOWN`).
"""

from __future__ import annotations

import atexit
import functools
import math
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import corpus
import numpy as np
import pinocchio as pin
import pytest
import strategies as S
from hypothesis import given, settings
from hypothesis import strategies as st
from trees import random_tree

import bundleimpact as bi
from bundleimpact.groups import FREE_FLYER_KINDS

HANG = 5.0
"""Seconds one call may take before it counts as a hang."""


@functools.cache
def env() -> SimpleNamespace:
    """Robots, groups, bundles, guards and a short run, built once (hypothesis draws many examples)."""
    e = SimpleNamespace()
    e.cart = bi.load("pendulum_cart")
    e.ff = bi.load("solo12", gravity=0)
    e.cart_bundle = bi.Bundle(e.cart, bi.JointGroup(e.cart, ["x"]))
    e.ff_bundle = bi.Bundle(e.ff, bi.FreeFlyerGroup(e.ff, "se3"))
    e.cart_guard = bi.JointGuard(e.cart, "theta", -0.5)
    e.ff_foot = e.ff.frame_names[-1]
    e.frame_guard = bi.FrameGuard(e.ff, e.ff_foot, [0.0, 0.0, 1.0], -1.0)
    e.q_cart = np.array(e.cart.q0)
    e.v_cart = np.array([0.3, -1.0])
    e.q_ff = np.array(e.ff.q0)
    e.run = bi.simulate(e.cart, e.q_cart, e.v_cart, t_final=0.05)
    e.tmp = Path(tempfile.mkdtemp(prefix="bi-props-"))
    atexit.register(shutil.rmtree, e.tmp, True)
    e.saved = bi.io.save_result(e.run, e.tmp / "run.npz")
    e.on_guard = e.cart_guard.project(e.q_cart)
    return e


_JUNK_OBJECTS = st.sampled_from([None, 1, "x", 1.5, [1, 2], object(), np.zeros(3)])
_NO_DIR = st.sampled_from(["/no/such/dir/x.npz", "/no/such/dir/x.html", "/no/such/dir/x.png"])


def _bad_paths() -> st.SearchStrategy:
    return st.one_of(_NO_DIR, st.sampled_from([None, 1, 2.5, b"\x00", "/", "", "\x00"]))


def _corrupted_file(kind: str) -> Path:
    """A result file that was truncated, filled with junk, or is no .npz at all."""
    e = env()
    data = e.saved.read_bytes()
    out = e.tmp / f"bad-{kind}.npz"
    out.write_bytes({"truncated": data[: len(data) // 2], "junk": b"PK\x03\x04" + b"\x00" * 200, "empty": b"",
                     "text": b"hello"}[kind])
    return out


_CG_SHAPE = np.array([0.21867, -0.32339, -1.09238, -0.37737])
"""Near the compass gait's gait at 3 deg (a valid shape for the other slots)."""


@functools.cache
def _compass() -> bi.Robot:
    return bi.load("compass_gait")


@functools.cache
def _walker() -> bi.gait.Walker:
    return bi.gait.Walker(_compass(), math.radians(3.0))


def _continue(**kw: Any) -> Any:
    args = {"robot": _compass(), "start": 0.05, "stop": 0.06, "guess": _CG_SHAPE, **kw}
    return bi.gait.continue_gait(args.pop("robot"), **args)


@functools.cache
def _family() -> Any:
    return _continue(stop=0.052, max_points=2)


@functools.cache
def _table() -> Any:
    cycle = bi.gait.find_limit_cycle(_compass(), slope=math.radians(3.0), guess=_CG_SHAPE)
    return bi.gait.gait_table([cycle])


# slot id -> (strategy of garbage, the call with that garbage in the slot)
Slot = tuple[Callable[[], st.SearchStrategy], Callable[[Any], Any]]
GARBAGE: dict[str, Slot] = {
    # load and Robot
    "load.name": (lambda: st.one_of(S.bad_names(bi.available_robots()).filter(lambda s: not Path(str(s)).is_file()),
                                    st.just("/no/such/robot.urdf")), lambda x: bi.load(x)),
    "load.root": (lambda: S.bad_names(["fixed", "free-flyer", "planar"]).filter(lambda x: x is not None),
                  lambda x: bi.load("pendulum_cart", root=x)),
    "load.gravity": (lambda: S.bad_vectors(3).filter(lambda x: x is not None and np.shape(x) != ()),  # () = 0: none
                     lambda x: bi.load("pendulum_cart", gravity=x)),
    "load.params": (lambda: S.bad_positives(), lambda x: bi.load("pendulum_cart", M=x)),
    "available_robots": (lambda: st.one_of(_JUNK_OBJECTS, st.just("pendulum_cart")),  # it takes no arguments
                         lambda x: bi.available_robots(x)),
    "available_robots.keyword": (lambda: _JUNK_OBJECTS, lambda x: bi.available_robots(root=x)),
    "Robot.check_q": (lambda: S.bad_configurations(env().ff), lambda x: env().ff.check_q(x)),
    "Robot.check_v": (lambda: S.bad_vectors(env().ff.model.nv), lambda x: env().ff.check_v(x)),
    "Robot.joint_id": (lambda: S.bad_names(env().ff.joint_names), lambda x: env().ff.joint_id(x)),
    "Robot.frame_id": (lambda: S.bad_names(env().ff.frame_names), lambda x: env().ff.frame_id(x)),
    "Robot.mass_matrix": (lambda: S.bad_configurations(env().ff), lambda x: env().ff.mass_matrix(x)),
    "Robot.random_configuration": (lambda: _JUNK_OBJECTS, lambda x: env().ff.random_configuration(x)),
    # groups
    "FreeFlyerGroup.kind": (lambda: st.one_of(S.bad_names(list(FREE_FLYER_KINDS)).filter(lambda x: not isinstance(
        x, list | np.ndarray)), st.just(np.zeros((5, 2))), st.just(np.full((6, 1), np.nan)), st.just(np.zeros((6, 1)))),
        lambda x: bi.FreeFlyerGroup(env().ff, x)),
    "JointGroup.joints": (lambda: st.one_of(S.bad_names(list(bi.JointGroup(env().cart, ["x"]).names) + ["theta"]),
                                            st.just(["x", "x"]), st.just([])),
                          lambda x: bi.JointGroup(env().cart, x)),
    "SymmetryGroup.base_basis": (lambda: S.bad_vectors(6), lambda x: bi.SymmetryGroup(
        env().ff, x, np.zeros((env().ff.model.nv, 1)), ["a"], [False])),
    "group.act.xi": (lambda: S.bad_vectors(6), lambda x: env().ff_bundle.group.act(x, env().q_ff)),
    "group.act.q": (lambda: S.bad_configurations(env().ff), lambda x: env().ff_bundle.group.act(np.zeros(6), x)),
    "group.generators.q": (lambda: S.bad_configurations(env().ff), lambda x: env().ff_bundle.group.generators(x)),
    # Bundle
    "Bundle.group": (lambda: _JUNK_OBJECTS, lambda x: bi.Bundle(env().cart, x)),
    "Bundle.samples": (lambda: S.bad_counts(1), lambda x: bi.Bundle(env().cart, env().cart_bundle.group, samples=x)),
    "Bundle.seed": (lambda: S.bad_counts(0).filter(lambda x: x is not None),
                    lambda x: bi.Bundle(env().cart, env().cart_bundle.group, seed=x)),
    **{f"Bundle.{m}.q[{b}]": (lambda b=b: S.bad_configurations(getattr(env(), b).robot),
                              lambda x, m=m, b=b: _bundle_call(getattr(env(), b), m, q=x))
       for m in ("generators", "mass_matrix", "locked_inertia", "momentum", "connection", "connection_form",
                 "vertical", "horizontal", "local_connection_form")
       for b in ("cart_bundle", "ff_bundle")},
    **{f"Bundle.{m}.v[{b}]": (lambda b=b: S.bad_vectors(getattr(env(), b).robot.model.nv),
                              lambda x, m=m, b=b: _bundle_call(getattr(env(), b), m, v=x))
       for m in ("momentum", "connection", "vertical", "horizontal") for b in ("cart_bundle", "ff_bundle")},
    # guards
    "JointGuard.joint": (lambda: S.bad_names(["x", "theta"]), lambda x: bi.JointGuard(env().cart, x, 0.0)),
    "JointGuard.value": (lambda: S.bad_reals(), lambda x: bi.JointGuard(env().cart, "theta", x)),
    "JointGuard.limit": (lambda: S.bad_names(["lower", "upper"]), lambda x: bi.JointGuard(env().cart, "theta", 0.0,
                                                                                           limit=x)),
    "FrameGuard.frame": (lambda: S.bad_names(env().ff.frame_names), lambda x: bi.FrameGuard(env().ff, x)),
    "FrameGuard.normal": (lambda: st.one_of(S.bad_vectors(3), st.just(np.zeros(3))),
                          lambda x: bi.FrameGuard(env().ff, env().ff_foot, x)),
    "FrameGuard.offset": (lambda: S.bad_reals(), lambda x: bi.FrameGuard(env().ff, env().ff_foot, [0, 0, 1], x)),
    "FrameGuard.point": (lambda: S.bad_vectors(3), lambda x: bi.FrameGuard(env().ff, env().ff_foot, point=x)),
    "ComGuard.normal": (lambda: st.one_of(S.bad_vectors(3), st.just(np.zeros(3))), lambda x: bi.ComGuard(env().ff, x)),
    "ComGuard.offset": (lambda: S.bad_reals(), lambda x: bi.ComGuard(env().ff, [0, 0, 1], x)),
    "FunctionGuard.h": (lambda: _JUNK_OBJECTS, lambda x: bi.FunctionGuard(env().cart, x)),
    "FunctionGuard.step": (lambda: S.bad_positives(), lambda x: bi.FunctionGuard(env().cart, lambda q: q[0], step=x)),
    "FunctionGuard.check": (lambda: _NOT_A_FLAG, lambda x: bi.FunctionGuard(env().cart, lambda q: q[0],
                                                                            lambda q: np.array([1.0, 0.0]), check=x)),
    "Guard.value.q": (lambda: S.bad_configurations(env().ff), lambda x: env().frame_guard.value(x)),
    "Guard.gradient.q": (lambda: S.bad_configurations(env().ff), lambda x: env().frame_guard.gradient(x)),
    "Guard.rate.v": (lambda: S.bad_vectors(env().ff.model.nv), lambda x: env().frame_guard.rate(env().q_ff, x)),
    "Guard.project.q": (lambda: S.bad_configurations(env().ff), lambda x: env().frame_guard.project(x)),
    "JointGuard.value.q": (lambda: S.bad_configurations(env().cart), lambda x: env().cart_guard.value(x)),
    # impacts and contacts
    "ElasticImpact.guard": (lambda: _JUNK_OBJECTS, lambda x: bi.ElasticImpact(x)),
    "ElasticImpact.restitution": (lambda: st.one_of(S.bad_reals(), st.sampled_from([-0.5, 1.5, 1e300])),
                                  lambda x: bi.ElasticImpact(env().cart_guard, restitution=x)),
    "ElasticImpact.surface_tol": (lambda: S.bad_positives(),
                                  lambda x: bi.ElasticImpact(env().cart_guard, surface_tol=x)),
    "ElasticImpact.apply.q": (lambda: S.bad_configurations(env().cart),
                              lambda x: bi.ElasticImpact(env().cart_guard).apply(x, env().v_cart)),
    "ElasticImpact.apply.v": (lambda: S.bad_vectors(2),
                              lambda x: bi.ElasticImpact(env().cart_guard).apply(env().on_guard, x)),
    "ContactImpact.frames": (lambda: st.one_of(S.bad_names(env().ff.frame_names), st.just([])),
                             lambda x: bi.ContactImpact(env().ff, x)),
    "ContactImpact.restitution": (lambda: st.one_of(S.bad_reals(), st.sampled_from([-0.5, 1.5])),
                                  lambda x: bi.ContactImpact(env().ff, [env().ff_foot], restitution=x)),
    "ContactImpact.kind": (lambda: S.bad_names(["point", "planar", "flat"]),
                           lambda x: bi.ContactImpact(env().ff, [env().ff_foot], kind=x)),
    "ContactImpact.apply.v": (lambda: S.bad_vectors(env().ff.model.nv),
                              lambda x: bi.ContactImpact(env().ff, [env().ff_foot]).apply(env().q_ff, x)),
    "Contact.frame": (lambda: S.bad_names(env().ff.frame_names), lambda x: bi.Contact(env().ff, x)),
    "Contact.kind": (lambda: S.bad_names(["point", "planar", "flat"]),
                     lambda x: bi.Contact(env().ff, env().ff_foot, x)),
    "Contact.normal": (lambda: st.one_of(S.bad_vectors(3).filter(lambda x: x is not None), st.just(np.zeros(3))),
                       lambda x: bi.Contact(env().ff, env().ff_foot, normal=x)),
    "Contact.friction": (lambda: st.one_of(S.bad_reals().filter(lambda x: x is not None and not (
        isinstance(x, float) and x == math.inf)), st.sampled_from([-0.1, -1e-300, -math.inf])),
                         lambda x: bi.Contact(env().ff, env().ff_foot, friction=x)),
    "Reset.guard": (lambda: _JUNK_OBJECTS, lambda x: bi.Reset(x)),
    # discovery, analysis, classification
    "find_symmetries.robot": (lambda: _JUNK_OBJECTS, lambda x: bi.find_symmetries(x)),
    "find_symmetries.samples": (lambda: S.bad_counts(0), lambda x: bi.find_symmetries(env().cart, samples=x)),
    "find_symmetries.seed": (lambda: S.bad_counts(0).filter(lambda x: x is not None),
                             lambda x: bi.find_symmetries(env().cart, seed=x)),
    "find_symmetries.tol": (lambda: S.bad_positives(), lambda x: bi.find_symmetries(env().cart, tol=x)),
    "analyse.robot": (lambda: _JUNK_OBJECTS, lambda x: bi.analyse(x)),
    "analyse.max_joints": (lambda: S.bad_counts(0), lambda x: bi.analyse(env().cart, max_joints=x, max_frames=0)),
    "analyse.samples": (lambda: S.bad_counts(1), lambda x: bi.analyse(env().cart, samples=x, max_frames=0)),
    "classify.bundle": (lambda: _JUNK_OBJECTS, lambda x: bi.classify(x, env().cart_guard)),
    "classify.guard": (lambda: _JUNK_OBJECTS, lambda x: bi.classify(env().cart_bundle, x)),
    "classify.samples": (lambda: S.bad_counts(1), lambda x: bi.classify(env().cart_bundle, env().cart_guard,
                                                                        samples=x)),
    "classify.orbit_samples": (lambda: S.bad_counts(1), lambda x: bi.classify(
        env().cart_bundle, env().cart_guard, samples=1, orbit_samples=x)),
    "classify.tol": (lambda: S.bad_positives(), lambda x: bi.classify(env().cart_bundle, env().cart_guard, samples=1,
                                                                      orbit_samples=1, tol=x)),
    "classify.impact": (lambda: _JUNK_OBJECTS.filter(lambda x: x is not None),
                        lambda x: bi.classify(env().cart_bundle, env().cart_guard, impact=x, samples=1)),
    # simulation
    "simulate.q0": (lambda: S.bad_configurations(env().cart), lambda x: _sim(q0=x)),
    "simulate.v0": (lambda: S.bad_vectors(2), lambda x: _sim(v0=x)),
    "simulate.t_final": (lambda: st.one_of(S.bad_reals(), st.sampled_from([0.0, -1.0])), lambda x: _sim(t_final=x)),
    "simulate.t0": (lambda: S.bad_reals(), lambda x: _sim(t0=x)),
    # simulate's shorthands are SimulationOptions fields with None = not given (the options' value is kept), so
    # None is valid there; max_step = inf (no cap) and grazing_tol = 0 (never grazing) are valid as in the options
    **{f"simulate.{k}": (lambda: S.bad_positives().filter(lambda x: x is not None), lambda x, k=k: _sim(**{k: x}))
       for k in ("rtol", "atol", "event_tol")},
    "simulate.max_step": (lambda: S.bad_positives().filter(lambda x: x is not None and not (
        type(x) is float and x == math.inf)), lambda x: _sim(max_step=x)),
    "simulate.grazing_tol": (lambda: S.bad_positives().filter(lambda x: x is not None and not (
        type(x) in (int, float) and x == 0)), lambda x: _sim(grazing_tol=x)),
    **{f"simulate.{k}": (lambda: S.bad_counts(1).filter(lambda x: x is not None), lambda x, k=k: _sim(**{k: x}))
       for k in ("max_steps", "zeno_window")},
    "simulate.max_impacts": (lambda: S.bad_counts(0).filter(lambda x: x is not None),
                             lambda x: _sim(max_impacts=x, guards=[env().cart_guard])),
    **{f"SimulationOptions.{k}": (lambda: S.bad_positives(), lambda x, k=k: bi.SimulationOptions(**{k: x}))
       for k in ("rtol", "atol")},
    # event_tol None is its default (the accuracy's: SimulationOptions.event_tol)
    "SimulationOptions.event_tol": (lambda: S.bad_positives().filter(lambda x: x is not None),
                                    lambda x: bi.SimulationOptions(event_tol=x)),
    # max_step = inf (no cap) and grazing_tol = 0 (never grazing) are valid
    "SimulationOptions.max_step": (lambda: S.bad_positives().filter(lambda x: not (type(x) is float and x == math.inf)),
                                   lambda x: bi.SimulationOptions(max_step=x)),
    "SimulationOptions.grazing_tol": (lambda: S.bad_positives().filter(lambda x: not (type(x) in (int, float)
                                                                                        and x == 0)),
                                      lambda x: bi.SimulationOptions(grazing_tol=x)),
    **{f"SimulationOptions.{k}": (lambda: S.bad_counts(1), lambda x, k=k: bi.SimulationOptions(**{k: x}))
       for k in ("max_steps", "zeno_window")},
    "SimulationOptions.max_impacts": (lambda: S.bad_counts(0), lambda x: bi.SimulationOptions(max_impacts=x)),
    "SimulationOptions.method": (lambda: S.bad_names(["RK45", "DOP853"]), lambda x: bi.SimulationOptions(method=x)),
    "SimulationOptions.backend": (lambda: S.bad_names(["auto", "python", "numba"]),
                                  lambda x: bi.SimulationOptions(backend=x)),
    "simulate.guards": (lambda: st.sampled_from([[1], ["x"], [None], 5, "theta>=0"]), lambda x: _sim(guards=x)),
    "simulate.contacts": (lambda: st.sampled_from([[1], ["x"], [None], 5]), lambda x: _sim(contacts=x)),
    "simulate.control": (lambda: st.sampled_from([1, "x", [1.0, 2.0]]), lambda x: _sim(control=x)),
    "simulate.control_output": (lambda: st.sampled_from([lambda t, q, v: np.array([np.nan, 0.0]),
                                                         lambda t, q, v: np.zeros(5), lambda t, q, v: "x",
                                                         lambda t, q, v: np.array([1e300, 1e300])]),
                                lambda x: _sim(control=x)),
    "simulate.bundle": (lambda: st.sampled_from([1, "x", object()]), lambda x: _sim(bundle=x)),
    "simulate.bundle_of_another_robot": (lambda: st.just(None), lambda x: _sim(bundle=env().ff_bundle)),
    # [] is valid: no times, arrays (0, nq) and (0, nv)
    "SimulationResult.sample": (lambda: st.one_of(S.bad_reals().filter(lambda x: not (isinstance(x, list) and not x)),
                                                  st.sampled_from([[-1.0], [1e9], ["a"]])),
                                lambda x: env().run.sample(x if isinstance(x, list) else [x])),
    "SimulationResult.resample": (lambda: S.bad_positives(), lambda x: env().run.resample(x)),
    # files
    "save_result.path": (lambda: _bad_paths(), lambda x: bi.io.save_result(env().run, x)),
    "save_result.result": (lambda: _JUNK_OBJECTS, lambda x: bi.io.save_result(x, env().tmp / "junk.npz")),
    "load_result.path": (lambda: st.one_of(_bad_paths(), st.sampled_from(["truncated", "junk", "empty", "text"])
                                           .map(_corrupted_file)), lambda x: bi.io.load_result(x)),
    "load_result.robot": (lambda: st.sampled_from([1, "x", "ff"]),
                          lambda x: bi.io.load_result(env().saved, robot=env().ff if x == "ff" else x)),
    "save_html.path": (lambda: _bad_paths(), lambda x: bi.view.save_html(env().run, x)),
    "save_html.fps": (lambda: S.bad_positives(), lambda x: bi.view.save_html(env().run, env().tmp / "p.html", fps=x)),
    "save_html.result": (lambda: _JUNK_OBJECTS, lambda x: bi.view.save_html(x, env().tmp / "p.html")),
    "save_html.guards": (lambda: st.sampled_from([[1], ["x"], 5]), lambda x: bi.view.save_html(env().run, env().tmp /
                                                                                          "p.html", guards=x)),
    # plots and gaits
    "plot_run.path": (lambda: _bad_paths(), lambda x: bi.view.plot_run(env().run, x)),
    "plot_run.rate": (lambda: S.bad_positives(), lambda x: bi.view.plot_run(env().run, env().tmp / "r.png", rate=x)),
    "plot_run.result": (lambda: _JUNK_OBJECTS, lambda x: bi.view.plot_run(x, env().tmp / "r.png")),
    "plot_limit_cycle.cycle": (lambda: _JUNK_OBJECTS, lambda x: bi.view.plot_limit_cycle(x, env().tmp / "c.png")),
    "plot_bifurcation.sweep": (lambda: _JUNK_OBJECTS, lambda x: bi.view.plot_bifurcation(x, env().tmp / "b.png")),
    "connection_curvature.q": (lambda: S.bad_configurations(env().ff), lambda x: bi.connection_curvature(
        env().ff_bundle, x, env().ff.joint_names[1:3])),
    "connection_curvature.shape_joints": (lambda: st.sampled_from([None, "x", ["x"], ["nope", "nada"], [1, 2]]),
                                          lambda x: bi.connection_curvature(env().ff_bundle, env().q_ff, x)),
    "connection_curvature.row": (lambda: st.one_of(S.bad_counts(0), st.just(6), st.just(10**9)),
                                 lambda x: bi.connection_curvature(env().ff_bundle, env().q_ff,
                                                                   env().ff.joint_names[1:3], row=x)),
    "connection_curvature.h": (lambda: S.bad_positives().filter(lambda x: x is not None),  # None: exact
                               lambda x: bi.connection_curvature(
        env().ff_bundle, env().q_ff, env().ff.joint_names[1:3], h=x)),
    "curvature.bundle": (lambda: _JUNK_OBJECTS, lambda x: bi.curvature(x, env().q_ff, 0, 1)),
    "curvature.q": (lambda: S.bad_configurations(env().ff), lambda x: bi.curvature(env().ff_bundle, x, 0, 1)),
    "curvature.i": (lambda: _bad_directions(), lambda x: bi.curvature(env().ff_bundle, env().q_ff, x, 1)),
    "curvature.j": (lambda: _bad_directions(), lambda x: bi.curvature(env().ff_bundle, env().q_ff, 0, x)),
    "reconstruct.bundle": (lambda: st.one_of(_JUNK_OBJECTS, st.just("se2")), lambda x: bi.reconstruct(
        _se2_on_free_flyer() if isinstance(x, str) and x == "se2" else x, _still, times=[0.0, 0.01])),
    "reconstruct.shape_path": (lambda: _bad_paths_of_shape(), lambda x: bi.reconstruct(
        env().ff_bundle, x, times=None if isinstance(x, tuple) else [0.0, 0.01], steps=1)),
    "reconstruct.momentum": (lambda: S.bad_vectors(6).filter(lambda x: x is not None),
                             lambda x: bi.reconstruct(env().ff_bundle, _still, times=[0.0, 0.01], momentum=x)),
    "reconstruct.times": (lambda: st.one_of(S.bad_vectors(2), st.sampled_from([[0.0], [1.0, 0.0], [0.0, 0.0]])),
                          lambda x: bi.reconstruct(env().ff_bundle, _still, times=x, steps=1)),
    "reconstruct.fiber0": (lambda: st.one_of(S.bad_vectors(7).filter(lambda x: x is not None),
                                             st.just([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0])),
                           lambda x: bi.reconstruct(env().ff_bundle, _still, times=[0.0, 0.01], fiber0=x)),
    "reconstruct.steps": (lambda: S.bad_counts(1), lambda x: bi.reconstruct(env().ff_bundle, _still,
                                                                             times=[0.0, 0.01], steps=x)),
    "Reconstruction.fiber": (lambda: _bad_tables(), lambda x: bi.Reconstruction(
        np.zeros(2), np.zeros((2, 3)), np.zeros((2, 2)), x, np.zeros(1))),
    "holonomy.loop": (lambda: st.sampled_from([None, 1, "loop", _open_path]),
                      lambda x: bi.holonomy(env().ff_bundle, x, period=0.01, steps=1)),
    "holonomy.period": (lambda: S.bad_positives(), lambda x: bi.holonomy(env().ff_bundle, _still, period=x, steps=1)),
    "holonomy.momentum": (lambda: S.bad_vectors(6).filter(lambda x: x is not None),
                          lambda x: bi.holonomy(env().ff_bundle, _still, period=0.01, momentum=x, steps=1)),
    "holonomy.steps": (lambda: S.bad_counts(1).filter(lambda x: x is not None),  # None: the default
                       lambda x: bi.holonomy(env().ff_bundle, _still, period=0.01, steps=x)),
    "simulate_prescribed.bundle": (lambda: _JUNK_OBJECTS, lambda x: bi.simulate_prescribed(
        x, _still, times=[0.0, 0.01])),
    "simulate_prescribed.shape_path": (lambda: st.one_of(_bad_paths_of_shape(), st.just(_no_acceleration)),
                                       lambda x: bi.simulate_prescribed(
        env().ff_bundle, x, times=None if isinstance(x, tuple) else [0.0, 0.01], steps=1)),
    "simulate_prescribed.times": (lambda: st.one_of(S.bad_vectors(2), st.sampled_from([[0.0], [1.0, 0.0]])),
                                  lambda x: bi.simulate_prescribed(env().ff_bundle, _still, times=x, steps=1)),
    "simulate_prescribed.momentum": (lambda: S.bad_vectors(6).filter(lambda x: x is not None),
                                     lambda x: bi.simulate_prescribed(env().ff_bundle, _still, times=[0.0, 0.01],
                                                                      momentum=x, steps=1)),
    "simulate_prescribed.fiber0": (lambda: S.bad_vectors(7).filter(lambda x: x is not None),
                                   lambda x: bi.simulate_prescribed(env().ff_bundle, _still, times=[0.0, 0.01],
                                                                    fiber0=x, steps=1)),
    "simulate_prescribed.steps": (lambda: S.bad_counts(1), lambda x: bi.simulate_prescribed(
        env().ff_bundle, _still, times=[0.0, 0.01], steps=x)),
    "PrescribedMotion.tau": (lambda: _bad_tables(), lambda x: bi.PrescribedMotion(
        np.zeros(2), np.zeros((2, 3)), np.zeros((2, 2)), np.zeros((2, 2)), x, np.zeros((2, 1)))),
    "plot_connection_field.grid": (lambda: S.bad_counts(3), lambda x: bi.view.plot_connection_field(
        env().ff_bundle, env().tmp / "f.png", shape_joints=env().ff.joint_names[1:3], grid=x)),
    "plot_holonomy.radius": (lambda: S.bad_positives(), lambda x: bi.view.plot_holonomy(
        env().ff_bundle, env().tmp / "h.png", shape_joints=env().ff.joint_names[1:3], radius=x)),
    "plot_holonomy.loops": (lambda: S.bad_counts(2), lambda x: bi.view.plot_holonomy(
        env().ff_bundle, env().tmp / "h.png", shape_joints=env().ff.joint_names[1:3], loops=x)),
    "plot_holonomy.shape_joints": (lambda: st.sampled_from([None, "x", ["x"], ["nope", "nada"], [1, 2]]),
                                   lambda x: bi.view.plot_holonomy(env().ff_bundle, env().tmp / "h.png",
                                                                   shape_joints=x)),
    "find_limit_cycle.slope": (lambda: st.one_of(S.bad_reals(), st.sampled_from([1.0, -1.0, 1e9])),
                               lambda x: bi.gait.find_limit_cycle(bi.load("compass_gait"), slope=x)),
    "find_limit_cycle.robot": (lambda: st.sampled_from([None, 1, "pendulum_cart"]),
                               lambda x: bi.gait.find_limit_cycle(env().cart if x == "pendulum_cart" else x,
                                                                  slope=0.05)),
    "rimless_wheel_steady_state": (lambda: S.bad_positives(), lambda x: bi.gait.rimless_wheel_steady_state(
        x, 1.0, 8, 0.1, 0.1)),
    "rimless_wheel_steady_state.spokes": (lambda: S.bad_counts(3), lambda x: bi.gait.rimless_wheel_steady_state(
        1.0, 1.0, x, 0.1, 0.1)),
    "slope_sweep.slopes": (lambda: st.sampled_from([None, "x", [], [np.nan], [1.0], np.zeros((2, 2))]),
                           lambda x: bi.gait.slope_sweep(bi.load("compass_gait"), x)),
    "slope_sweep.steps": (lambda: S.bad_counts(1), lambda x: bi.gait.slope_sweep(bi.load("compass_gait"), [0.05],
                                                                            steps=x)),
    "study.spec": (lambda: st.one_of(st.sampled_from([None, 1, "no_such_study", [1], {"study": 1}, {}]),
                                     S.bad_names([])),
                   lambda x: bi.study(x, Path(tempfile.gettempdir()) / "bundleimpact-never-written.zarr")),
    "study.scheduler": (lambda: st.sampled_from([None, 1, "", b"local"]),  # refused before the store is made
                        lambda x: bi.study("compass_gait_basin", Path(tempfile.gettempdir()) / "bi-never.zarr",
                                           scheduler=x)),
    "Walker.slope": (lambda: st.one_of(S.bad_reals(), st.sampled_from([1.0, -1.0])),
                     lambda x: bi.gait.Walker(bi.load("compass_gait"), x)),
    "Walker.robot": (lambda: st.sampled_from(["pendulum_cart", "solo12"]),
                     lambda x: bi.gait.Walker(env().cart if x == "pendulum_cart" else env().ff, 0.05)),
    "WalkerSpec.feet": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(
        ["left_foot", (), ("left_foot",), ("a", "a"), ("a", 1), ("a", ""), [None, "b"]])),
                        lambda x: bi.gait.WalkerSpec(x, swap=(("left_hip", "right_hip"),))),
    "WalkerSpec.swap": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(
        ["left_hip", (), ("a", "b"), (("a",),), (("a", "a"),), (("a", "b"), ("b", "c")), ((1, 2),)])),
                        lambda x: bi.gait.WalkerSpec(("l", "r"), swap=x)),
    "WalkerSpec.spoke_joint": (lambda: st.one_of(_JUNK_OBJECTS.filter(lambda x: not isinstance(x, str)),
                                                 st.sampled_from(["", 1, b"pitch", ["pitch"]])),
                               lambda x: bi.gait.WalkerSpec(("s0", "s1", "s2"), spoke_joint=x)),
    "WalkerSpec.clearance": (lambda: st.one_of(S.bad_reals(), st.sampled_from([-0.01, -1e300])),
                             lambda x: bi.gait.WalkerSpec(("l", "r"), swap=(("a", "b"),), clearance=x)),
    "WalkerSpec.base": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(["x", ("x",), ("x", "x"), ("x", "y", "z")])),
                        lambda x: bi.gait.WalkerSpec(("l", "r"), swap=(("a", "b"),), base=x)),
    "WalkerSpec.stance": (lambda: st.one_of(_JUNK_OBJECTS, S.bad_names(["contact", "minimal"])),
                          lambda x: bi.gait.WalkerSpec(("l", "r"), swap=(("a", "b"),), stance=x)),
    "WalkerSpec.infinitesimal": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(["a", ("a", "a"), (1,), ("a",)])),
                                 lambda x: bi.gait.WalkerSpec(("l", "r"), swap=(("a", "b"),), infinitesimal=x)),
    "WalkerSpec.knees": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(["knee", ("k",), ("k", "k"), (1, 2)])),
                         lambda x: bi.gait.WalkerSpec(("l", "r"), swap=(("a", "b"),), stance="minimal", knees=x)),
    "Walker.spec": (lambda: st.one_of(_JUNK_OBJECTS.filter(lambda x: x is not None), st.sampled_from(
        ["compass_gait", bi.gait.WalkerSpec(("a", "b"), swap=(("left_hip", "right_hip"),)),
         bi.gait.WalkerSpec(("left_foot", "right_foot"), swap=(("left_hip", "no_hip"),)),
         bi.gait.WalkerSpec(("left_foot", "right_foot"), swap=(("left_hip", "right_hip"),), base=("z", "x")),
         bi.gait.WalkerSpec(("left_foot", "right_foot"), swap=(("left_hip", "right_hip"),), stance="minimal",
                            infinitesimal=("hip",))])),
                    lambda x: bi.gait.Walker(bi.load("compass_gait"), 0.05, x)),
    "walker_spec.robot": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(["pendulum_cart", "solo12"])),
                          lambda x: bi.gait.walker_spec({"pendulum_cart": env().cart, "solo12": env().ff}.get(x, x))
                          if isinstance(x, str) else bi.gait.walker_spec(x)),
    # legged robots: the controllers, the control protocol, the touchdown report, the scenarios
    "JointPD.robot": (lambda: _JUNK_OBJECTS, lambda x: bi.JointPD(x, env().q_ff, 1.0, 0.1)),
    "JointPD.q_ref": (lambda: S.bad_configurations(env().ff), lambda x: bi.JointPD(env().ff, x, 1.0, 0.1)),
    **{f"JointPD.{gain}": (lambda: st.one_of(S.bad_reals(), st.sampled_from([-1.0, -1e-300, {"nope": 1.0}]),
                                             S.bad_vectors(12).filter(lambda x: not isinstance(x, float))),
                           lambda x, gain=gain: bi.JointPD(env().ff, env().q_ff, **{"kp": 1.0, "kd": 0.1, gain: x}))
       for gain in ("kp", "kd")},
    "JointPD.torque_limit": (lambda: S.bad_positives().filter(lambda x: x is not None and not (
        isinstance(x, float) and x == math.inf)), lambda x: bi.JointPD(env().ff, env().q_ff, 1.0, 0.1, torque_limit=x)),
    "JointPD.gravity": (lambda: st.sampled_from([None, 1, 0.0, "yes", [True]]),
                        lambda x: bi.JointPD(env().ff, env().q_ff, 1.0, 0.1, gravity=x)),
    "JointPD.contact_kind": (lambda: S.bad_names(["point", "planar", "flat"]),
                             lambda x: bi.JointPD(env().ff, env().q_ff, 1.0, 0.1, contact_kind=x)),
    "simulate.control_signature": (lambda: st.sampled_from([lambda: 0, lambda t: 0, lambda t, q: 0,
                                                            lambda t, q, v, c, e: 0, lambda t, q, v, *, k: 0,
                                                            lambda t, q, v: "x", lambda t, q, v, c: np.zeros(3)]),
                                   lambda x: _sim(control=x)),
    "Trot.robot": (lambda: st.sampled_from([None, 1, "cart"]),
                   lambda x: bi.legged.Trot(env().cart if isinstance(x, str) and x == "cart" else x,
                                            ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"])),
    "Trot.feet": (lambda: st.one_of(S.bad_names([]), st.sampled_from([["FL_FOOT"], ["FL_FOOT"] * 3, list("abcd")])),
                  lambda x: bi.legged.Trot(env().ff, x)),
    **{f"Trot.{arg}": (strategy, lambda x, arg=arg: bi.legged.Trot(env().ff, ["FL_FOOT", "FR_FOOT", "HL_FOOT",
                                                                             "HR_FOOT"], **{arg: x}))
       for arg, strategy in (("period", S.bad_positives), ("speed", S.bad_reals), ("start", S.bad_reals),
                             ("samples", lambda: S.bad_counts(8)),
                             ("step_height", lambda: st.one_of(S.bad_reals(), st.just(-0.01))))},
    "Trot.balance": (lambda: st.sampled_from([1, "qp", object(), "other feet"]),
                     lambda x: bi.legged.Trot(env().ff, ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"], balance=(
                         bi.legged.BalanceQP(env().ff, ["FL_FOOT", "FR_FOOT"]) if x == "other feet" else x))),
    "BalanceQP.robot": (lambda: st.one_of(_JUNK_OBJECTS, st.just("cart")),
                        lambda x: bi.legged.BalanceQP(env().cart if isinstance(x, str) and x == "cart" else x,
                                                      ["FL_FOOT"])),
    "BalanceQP.feet": (lambda: st.one_of(S.bad_names([]), st.sampled_from([[], ["FL_FOOT"] * 2, [1], "FL_FOOT"])),
                       lambda x: bi.legged.BalanceQP(env().ff, x)),
    "BalanceQP.q_ref": (lambda: S.bad_configurations(env().ff).filter(lambda x: x is not None),  # None: robot.q0
                        lambda x: bi.legged.BalanceQP(env().ff, ["FL_FOOT"], q_ref=x)),
    **{f"BalanceQP.{arg}": (strategy, lambda x, arg=arg: bi.legged.BalanceQP(env().ff, ["FL_FOOT"], **{arg: x}))
       for arg, strategy in (
           ("friction", S.bad_positives), ("min_force", lambda: st.one_of(S.bad_reals(), st.just(-1.0))),
           ("margin", lambda: st.one_of(S.bad_reals(), st.sampled_from([-0.1, 1.0, 2.0]))),
           *((gain, lambda: st.one_of(S.bad_reals(), st.just(-1.0))) for gain in (
               "kp_com", "kd_com", "kp_base", "kd_base", "kp_foot", "kd_foot", "kp_posture", "kd_posture")),
           ("weights", lambda: st.sampled_from([1, "x", [1.0], {"nope": 1.0}, {"com": 0.0}, {"com": -1.0},
                                                {"com": math.nan}, {"foot": "x"}])),
           ("torque_limit", lambda: S.bad_positives().filter(lambda x: x is not None and not (
               isinstance(x, float) and x == math.inf))),
           ("line_balance", lambda: st.sampled_from([None, 1, 0.0, "yes", [True], True])))},  # True: no gravity
    "BalanceQP.kind": (lambda: S.bad_names(["point", "flat"]),
                       lambda x: bi.legged.BalanceQP(env().ff, ["FL_FOOT"], kind=x)),
    "BalanceQP.sole": (lambda: st.sampled_from([None, 1, "x", [0.1], [0.0, 0.1], [-1.0, 0.1], [math.nan, 0.1],
                                                [0.1, "y"], [0.1, 0.1, 0.1]]),
                       lambda x: bi.legged.BalanceQP(env().ff, ["FL_FOOT"], kind="flat", sole=x)),
    "BalanceQP.contacts": (lambda: st.sampled_from([("HR_FOOT",), ("nope",), (1,)]),
                           lambda x: bi.legged.BalanceQP(env().ff, ["FL_FOOT"])(0.0, env().q_ff,
                                                                               np.zeros(18), x)),
    "touchdown_report.result": (lambda: _JUNK_OBJECTS, lambda x: bi.touchdown_report(x, env().cart_bundle)),
    "touchdown_report.bundle": (lambda: st.one_of(_JUNK_OBJECTS, st.just("ff")),
                                lambda x: bi.touchdown_report(
                                    env().run, env().ff_bundle if isinstance(x, str) and x == "ff" else x)),
    "touchdown_report.guards": (lambda: st.sampled_from([None, 1, "x", [1], "other robot", env().cart_guard]),
                                lambda x: bi.touchdown_report(env().run, env().cart_bundle, [env().frame_guard]
                                                              if isinstance(x, str) and x == "other robot" else x)),
    "run_scenario.name": (lambda: S.bad_names(list(bi.legged.SCENARIOS)), lambda x: bi.legged.run_scenario(x)),
    "run_scenario.t_final": (lambda: S.bad_positives().filter(lambda x: x is not None),
                             lambda x: bi.legged.run_scenario("solo12_stand", t_final=x)),
    "run_scenario.group": (lambda: S.bad_names(list(FREE_FLYER_KINDS)),
                           lambda x: bi.legged.run_scenario("solo12_stand", group=x)),
    "plot_touchdowns.report": (lambda: _JUNK_OBJECTS, lambda x: bi.view.plot_touchdowns(x, env().tmp / "t.png")),
    "plot_touchdowns.path": (lambda: _bad_paths(), lambda x: bi.view.plot_touchdowns(
        bi.touchdown_report(env().run, env().cart_bundle), x)),
    "find_limit_cycle.jacobian": (lambda: S.bad_names(["exact", "central"]),
                                  lambda x: bi.gait.find_limit_cycle(_compass(), slope=0.05, jacobian=x)),
    "poincare_jacobian.walker": (lambda: st.one_of(_JUNK_OBJECTS, st.just(_compass)),
                                 lambda x: bi.gait.poincare_jacobian(x, _CG_SHAPE)),
    "poincare_jacobian.shape": (lambda: S.bad_vectors(4), lambda x: bi.gait.poincare_jacobian(_walker(), x)),
    "poincare_jacobian.t_max": (lambda: S.bad_positives(),
                                lambda x: bi.gait.poincare_jacobian(_walker(), _CG_SHAPE, t_max=x)),
    "poincare_jacobian.tol": (lambda: S.bad_positives(),
                              lambda x: bi.gait.poincare_jacobian(_walker(), _CG_SHAPE, tol=x)),
    "floquet_multipliers.jac": (lambda: _JUNK_OBJECTS, lambda x: bi.gait.floquet_multipliers(x)),
    "continue_gait.robot": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from(["pendulum_cart", "compass_gait"])),
                            lambda x: _continue(robot=env().cart if isinstance(x, str) and x == "pendulum_cart"
                                                else x)),
    "continue_gait.start": (lambda: S.bad_reals(), lambda x: _continue(start=x)),
    "continue_gait.stop": (lambda: S.bad_reals(), lambda x: _continue(stop=x)),
    "continue_gait.parameter": (lambda: S.bad_names(["slope", "m_hip", "m_leg", "a", "length"]),
                                lambda x: _continue(parameter=x, slope=0.05)),
    "continue_gait.slope": (lambda: st.one_of(S.bad_reals(), st.sampled_from([1.0, -1.0])),
                            lambda x: _continue(robot="compass_gait", parameter="m_hip", start=10.0, stop=11.0,
                                                slope=x)),
    "continue_gait.params": (lambda: st.sampled_from([1, "x", [1], (("a", 1),)]),
                             lambda x: _continue(robot="compass_gait", parameter="m_hip", start=10.0, stop=11.0,
                                                 slope=0.05, params=x)),
    "continue_gait.guess": (lambda: S.bad_vectors(4).filter(lambda x: x is not None),  # None: the default guess
                            lambda x: _continue(guess=x)),
    "continue_gait.step": (lambda: S.bad_positives(), lambda x: _continue(step=x)),
    "continue_gait.min_step": (lambda: S.bad_positives(), lambda x: _continue(min_step=x)),
    "continue_gait.max_step": (lambda: S.bad_positives(), lambda x: _continue(max_step=x)),
    "continue_gait.max_points": (lambda: S.bad_counts(2), lambda x: _continue(max_points=x)),
    "continue_gait.tol": (lambda: S.bad_positives(), lambda x: _continue(tol=x)),
    "continue_gait.period_doubling": (lambda: st.sampled_from([None, 2, "yes", 1.5, [True]]),
                                      lambda x: _continue(period_doubling=x)),
    "continue_gait.progress": (lambda: st.sampled_from([1, "x", 2.5]), lambda x: _continue(progress=x)),
    "gait_table.gaits": (lambda: st.one_of(_JUNK_OBJECTS, st.sampled_from([[], [1, 2], "cycles"])),
                         lambda x: bi.gait.gait_table(x)),
    "GaitTable.to_csv": (lambda: _bad_paths(), lambda x: _table().to_csv(x)),
    "GaitTable.to_json": (lambda: _bad_paths(), lambda x: _table().to_json(x)),
    "plot_gait_family.family": (lambda: _JUNK_OBJECTS,
                                lambda x: bi.view.plot_gait_family(x, env().tmp / "f.png")),
    "plot_gait_family.path": (lambda: _bad_paths(), lambda x: bi.view.plot_gait_family(_family(), x)),
    "plot_gait_table.table": (lambda: _JUNK_OBJECTS, lambda x: bi.view.plot_gait_table(x, env().tmp / "t.png")),
    "plot_gait_table.path": (lambda: _bad_paths(), lambda x: bi.view.plot_gait_table(_table(), x)),
}


def _still(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """solo12's shape held at q0 (a closed loop of any period)."""
    return np.array(env().q_ff[7:]), np.zeros(12), np.zeros(12)


def _open_path(t: float) -> tuple[np.ndarray, np.ndarray]:
    r = np.array(env().q_ff[7:])
    r[0] += t
    return r, np.eye(12)[0]


def _no_acceleration(t: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array(env().q_ff[7:]), np.zeros(12)


def _bad_tables() -> st.SearchStrategy:
    """Not a finite (2, 1) table: junk, wrong rows or columns, non-finite entries."""
    return st.sampled_from([None, "x", np.zeros(2), np.zeros((3, 1)), np.zeros((2, 2)), np.full((2, 1), np.nan)])


def _bad_directions() -> st.SearchStrategy:
    return st.sampled_from([None, -1, 12, 10**9, 1.5, True, "nope", "root_joint", [0], env().ff.joint_names[0],
                            ("nope", 0), ("root_joint", 0), (env().ff.joint_names[1], 1),
                            (env().ff.joint_names[1], 1.5), (env().ff.joint_names[1], True)])


def _bad_paths_of_shape() -> st.SearchStrategy:
    """Shape paths of solo12 that are not: junk, callables returning junk or raising, samples of bad shapes."""
    n = np.linspace(0.0, 0.01, 3)
    r = np.tile(env().q_ff[7:], (3, 1))
    return st.sampled_from([
        None, 1, "path", (n,), (n, r), (n, r[:, :5], np.zeros((3, 12))), (n[::-1], r, np.zeros((3, 12))),
        (n, r, np.full((3, 12), np.nan)), (n[:1], r[:1], np.zeros((1, 12))),
        lambda t: None, lambda t: (np.zeros(3), np.zeros(12)), lambda t: 1 / 0, lambda t: (r[0], np.full(12, np.inf)),
        lambda t: (r[0],), lambda t: "r",
        lambda t: (np.zeros(19), np.zeros(18)), lambda t: (np.r_[env().q_ff[:7], r[0]], np.zeros(17)),  # sections
    ])


@functools.cache
def _se2_on_free_flyer() -> bi.Bundle:
    """A bundle with no body-frame fibre coordinates (SE(2) of a free-flyer)."""
    return bi.Bundle(env().ff, bi.FreeFlyerGroup(env().ff, "se2"))

@functools.cache
def moving_env() -> SimpleNamespace:
    """A ball over a vibrating table, its reset and a state on the table (for the moving-surface slots)."""
    m = SimpleNamespace()
    m.ball = bi.load("bouncing_ball")
    m.table = bi.VibratingTable(m.ball, "ball_bottom", amplitude=0.05, frequency=2 * math.pi)
    m.resets = [bi.Reset(m.table, impact=m.table.impact(0.5))]
    m.q = m.table.at(0.3).project(np.array([0.2]))
    m.guess = (0.3, m.q, np.array([3.0]))
    return m


def _orbit(**kw: Any) -> bi.PeriodicOrbit:
    m = moving_env()
    args = {"robot": m.ball, "resets": m.resets, "section": 0, "guess": m.guess, "period": 1.0, **kw}
    return bi.find_periodic_orbit(args.pop("robot"), args.pop("resets"), args.pop("section"), args.pop("guess"),
                                  **args)


def _family(**kw: Any) -> bi.OrbitFamily:
    m = moving_env()
    args = {"robot": m.ball, "system": lambda p: m.resets, "guess": m.guess, "start": 1.0, "stop": 1.1,
            "period": 1.0, **kw}
    return bi.continue_periodic_orbit(args.pop("robot"), args.pop("system"), args.pop("guess"), **args)


_NO_INF = S.bad_positives().filter(lambda x: not (type(x) is float and x == math.inf))  # inf: a surface at rest
_RIGID = {"pose": lambda t: (np.zeros(3), pin.exp3(np.array([0.0, t, 0.0]))),  # turning at 1 rad/s about y
          "velocity": lambda t: (np.zeros(3), np.array([0.0, 1.0, 0.0]))}
_ANGLE = lambda t: (t, 1.0, 0.0)  # noqa: E731


def _deck() -> bi.RigidMotion:
    return bi.RigidMotion(**_RIGID, acceleration=lambda t: (np.zeros(3), np.zeros(3)))


GARBAGE.update({
    "MovingPlane.frame": (lambda: S.bad_names(moving_env().ball.frame_names),
                          lambda x: bi.MovingPlane(moving_env().ball, x, lambda t: ([0, 0, 0], [0, 0, 0]))),
    "MovingPlane.motion": (lambda: _JUNK_OBJECTS, lambda x: bi.MovingPlane(moving_env().ball, "ball", x)),
    "MovingPlane.motion_output": (lambda: st.one_of(_JUNK_OBJECTS, st.just(([0, 0, math.nan], [0, 0, 0]))),
                                  lambda x: bi.MovingPlane(moving_env().ball, "ball", lambda t: x).at(0.0).value(
                                      moving_env().q)),
    "MovingPlane.normal": (lambda: st.one_of(S.bad_vectors(3), st.just(np.zeros(3))),
                           lambda x: bi.MovingPlane(moving_env().ball, "ball", lambda t: ([0, 0, 0], [0, 0, 0]), x)),
    "MovingPlane.point": (lambda: S.bad_vectors(3), lambda x: bi.MovingPlane(
        moving_env().ball, "ball", lambda t: ([0, 0, 0], [0, 0, 0]), point=x)),
    "MovingPlane.check": (lambda: _NOT_A_FLAG, lambda x: bi.MovingPlane(
        moving_env().ball, "ball", lambda t: ([0, 0, 0], [0, 0, 0]), check=x)),
    "MovingPlane.motion_rate": (lambda: st.sampled_from([-1.0, 0.0, 2.0, 1.1]),  # o' of o = (0, 0, t) is 1, not x
                                lambda x: bi.MovingPlane(moving_env().ball, "ball", lambda t: ([0, 0, t], [0, 0, x]))),
    "MovingPlane.time_scale": (lambda: _NO_INF, lambda x: bi.MovingPlane(
        moving_env().ball, "ball", lambda t: ([0, 0, 0], [0, 0, 0]), time_scale=x)),
    "VibratingTable.frame": (lambda: S.bad_names(moving_env().ball.frame_names),
                             lambda x: bi.VibratingTable(moving_env().ball, x, amplitude=0.1, frequency=1.0)),
    "VibratingTable.amplitude": (lambda: st.one_of(S.bad_reals(), st.sampled_from([-0.1, -1e300])),
                                 lambda x: bi.VibratingTable(moving_env().ball, "ball", amplitude=x, frequency=1.0)),
    "VibratingTable.frequency": (lambda: S.bad_positives(),
                                 lambda x: bi.VibratingTable(moving_env().ball, "ball", amplitude=0.1, frequency=x)),
    **{f"VibratingTable.{k}": (lambda: S.bad_reals(), lambda x, k=k: bi.VibratingTable(
        moving_env().ball, "ball", amplitude=0.1, frequency=1.0, **{k: x})) for k in ("offset", "phase")},
    "VibratingTable.point": (lambda: S.bad_vectors(3), lambda x: bi.VibratingTable(
        moving_env().ball, "ball", amplitude=0.1, frequency=1.0, point=x)),
    "MovingContact.surface": (lambda: _JUNK_OBJECTS, lambda x: bi.MovingContact(x)),
    "MovingContact.kind": (lambda: S.bad_names(["point", "planar", "flat", "normal"]),
                           lambda x: bi.MovingContact(moving_env().table, x)),
    "MovingContact.frame": (lambda: S.bad_names(moving_env().ball.frame_names).filter(lambda x: x is not None),
                            lambda x: bi.MovingContact(moving_env().table, "normal", frame=x)),
    "MovingContact.friction": (lambda: st.one_of(S.bad_reals().filter(lambda x: x is not None and not (
        isinstance(x, float) and x == math.inf)), st.sampled_from([-0.1, -1e-300, -math.inf])),
                               lambda x: bi.MovingContact(moving_env().table, friction=x)),
    "MovingGuard.at.t": (lambda: S.bad_reals(), lambda x: moving_env().table.at(x)),
    "MovingGuard.rate_at.t": (lambda: S.bad_reals(), lambda x: moving_env().table.rate_at(moving_env().q, [1.0], x)),
    # planes carried by a rigid motion (hybrid/rigid_motion.py)
    **{f"RigidMotion.{k}": (lambda: _JUNK_OBJECTS, lambda x, k=k: bi.RigidMotion(**{**_RIGID, k: x}))
       for k in ("pose", "velocity")},
    "RigidMotion.acceleration": (lambda: _JUNK_OBJECTS.filter(lambda x: x is not None),
                                 lambda x: bi.RigidMotion(**_RIGID, acceleration=x)),
    "RigidMotion.pose_output": (lambda: st.one_of(_JUNK_OBJECTS, st.just((np.zeros(3), 2 * np.eye(3))),
                                                  st.just((np.zeros(3), np.diag([1.0, 1.0, -1.0]))),
                                                  st.just((np.zeros(3), np.full((3, 3), math.nan)))),
                                lambda x: bi.RigidMotion(lambda t: x, _RIGID["velocity"])),
    "RigidMotion.velocity_output": (lambda: st.one_of(_JUNK_OBJECTS, st.just((np.zeros(3), [0, math.inf, 0])),
                                                      st.just((np.zeros(3), np.ones(3)))),  # not the pose's rate
                                    lambda x: bi.RigidMotion(_RIGID["pose"], lambda t: x)),
    "RigidMotion.time_scale": (lambda: _NO_INF, lambda x: bi.RigidMotion(**_RIGID, time_scale=x)),
    "RigidMotion.check": (lambda: _NOT_A_FLAG, lambda x: bi.RigidMotion(**_RIGID, check=x)),
    "RigidMotion.rotation.axis": (lambda: st.one_of(S.bad_vectors(3), st.just(np.zeros(3))),
                                  lambda x: bi.RigidMotion.rotation(x, _ANGLE)),
    "RigidMotion.rotation.angle": (lambda: st.one_of(_JUNK_OBJECTS, st.just(lambda t: (0.0, 1.0)),
                                                     st.just(lambda t: (math.nan, 0.0, 0.0))),
                                   lambda x: bi.RigidMotion.rotation([0, 1, 0], x)),
    **{f"RigidMotion.rotation.{k}": (lambda: S.bad_vectors(3).filter(lambda x: x is not None),  # origin None: c
                                     lambda x, k=k: bi.RigidMotion.rotation([0, 1, 0], _ANGLE, **{k: x}))
       for k in ("pivot", "origin")},
    "RigidMotion.rotation.translation": (lambda: st.one_of(_JUNK_OBJECTS.filter(lambda x: x is not None),
                                                           st.just(lambda t: ([0, 0, 0], [0, 0, 0]))),
                                         lambda x: bi.RigidMotion.rotation([0, 1, 0], _ANGLE, translation=x)),
    "RigidMotion.rotation.time_scale": (lambda: _NO_INF, lambda x: bi.RigidMotion.rotation([0, 1, 0], _ANGLE,
                                                                                           time_scale=x)),
    "RigidMotionPlane.robot": (lambda: _JUNK_OBJECTS, lambda x: bi.RigidMotionPlane(x, "ball", _deck())),
    "RigidMotionPlane.frame": (lambda: S.bad_names(moving_env().ball.frame_names),
                               lambda x: bi.RigidMotionPlane(moving_env().ball, x, _deck())),
    "RigidMotionPlane.motion": (lambda: _JUNK_OBJECTS, lambda x: bi.RigidMotionPlane(moving_env().ball, "ball", x)),
    "RigidMotionPlane.normal": (lambda: st.one_of(S.bad_vectors(3), st.just(np.zeros(3))),
                                lambda x: bi.RigidMotionPlane(moving_env().ball, "ball", _deck(), x)),
    "RigidMotionPlane.point": (lambda: S.bad_vectors(3),
                               lambda x: bi.RigidMotionPlane(moving_env().ball, "ball", _deck(), point=x)),
    "RigidMotionPlane.offset": (lambda: S.bad_reals(),
                                lambda x: bi.RigidMotionPlane(moving_env().ball, "ball", _deck(), offset=x)),
    "RigidMotionPlane.at.t": (lambda: S.bad_reals(),
                              lambda x: bi.RigidMotionPlane(moving_env().ball, "ball", _deck()).at(x)),
    "MovingContact.turning_friction": (lambda: st.one_of(S.bad_reals().filter(lambda x: x is not None and not (
        isinstance(x, float) and x == math.inf)), st.sampled_from([-0.1, -1e-300, -math.inf, -1.0, "x"])),
                                       lambda x: bi.MovingContact(bi.RigidMotionPlane(
                                           moving_env().ball, "ball_bottom", _deck()), friction=x)),
    "MovingContact.drift.t": (lambda: st.one_of(S.bad_reals(), st.just(None)), lambda x: bi.MovingContact(
        moving_env().table, "normal").drift(moving_env().ball.model.createData(), t=x)),
    "MovingGuard.rate_at.v": (lambda: S.bad_vectors(1), lambda x: moving_env().table.rate_at(moving_env().q, x, 0.3)),
    "MovingGuard.at.value.q": (lambda: S.bad_configurations(moving_env().ball),
                               lambda x: moving_env().table.at(0.3).value(x)),
    **{f"MovingFunctionGuard.{k}": (lambda: _JUNK_OBJECTS, lambda x, k=k: bi.MovingFunctionGuard(moving_env().ball, **{
        "h": lambda q, t: q[0], "gradient": lambda q, t: [1.0], "time_derivative": lambda q, t: 0.0, k: x}))
       for k in ("h", "gradient", "time_derivative")},
    **{f"MovingFunctionGuard.{k}_output": (lambda: st.sampled_from([None, "x", [1, 2], object(), np.zeros(3),
                                                                     math.nan, math.inf]),
                                           lambda x, k=k, f=f: getattr(bi.MovingFunctionGuard(moving_env().ball, **{
                                               "h": lambda q, t: q[0], "gradient": lambda q, t: [1.0],
                                               "time_derivative": lambda q, t: 0.0, k: lambda q, t: x}), f)(
                                               moving_env().q, 0.0))
       for k, f in (("h", "value_at"), ("gradient", "gradient_at"), ("time_derivative", "time_derivative"))},
    "MovingFunctionGuard.time_scale": (lambda: _NO_INF, lambda x: bi.MovingFunctionGuard(
        moving_env().ball, lambda q, t: q[0], lambda q, t: [1.0], lambda q, t: 0.0, time_scale=x)),
    "MovingFunctionGuard.check": (lambda: _NOT_A_FLAG, lambda x: bi.MovingFunctionGuard(
        moving_env().ball, lambda q, t: q[0], lambda q, t: [1.0], lambda q, t: 0.0, check=x)),
    "SurfaceImpact.guard": (lambda: st.one_of(_JUNK_OBJECTS, st.just("cart_guard")),
                            lambda x: bi.SurfaceImpact(env().cart_guard if isinstance(x, str) and x == "cart_guard"
                                                       else x)),
    "SurfaceImpact.restitution": (lambda: st.one_of(S.bad_reals(), st.sampled_from([-0.5, 1.5])),
                                  lambda x: bi.SurfaceImpact(moving_env().table, restitution=x)),
    "SurfaceImpact.surface_tol": (lambda: S.bad_positives(),
                                  lambda x: bi.SurfaceImpact(moving_env().table, surface_tol=x)),
    "SurfaceImpact.apply.q": (lambda: S.bad_configurations(moving_env().ball),
                              lambda x: moving_env().table.impact().apply(x, [-1.0], t=0.3)),
    "SurfaceImpact.apply.v": (lambda: S.bad_vectors(1),
                              lambda x: moving_env().table.impact().apply(moving_env().q, x, t=0.3)),
    "SurfaceImpact.apply.t": (lambda: S.bad_reals(),
                              lambda x: moving_env().table.impact().apply(moving_env().q, [-1.0], t=x)),
    "SurfaceImpact.at.t": (lambda: S.bad_reals(), lambda x: moving_env().table.impact().at(x)),
    "impact_work.result": (lambda: _JUNK_OBJECTS, lambda x: bi.impact_work(x)),
    "classify.t": (lambda: S.bad_reals().filter(lambda x: x is not None),
                   lambda x: bi.classify(env().cart_bundle, env().cart_guard, samples=1, t=x)),
    "find_periodic_orbit.robot": (lambda: _JUNK_OBJECTS, lambda x: _orbit(robot=x)),
    "find_periodic_orbit.resets": (lambda: st.one_of(_JUNK_OBJECTS, st.just([]), st.just([env().cart_guard])),
                                   lambda x: _orbit(resets=x)),
    "find_periodic_orbit.section": (lambda: st.one_of(S.bad_counts(0), st.just(1)), lambda x: _orbit(section=x)),
    "find_periodic_orbit.guess": (lambda: st.one_of(_JUNK_OBJECTS, st.just((0.3, [math.nan], [1.0])),
                                                    st.just((math.inf, [0.1], [1.0])), st.just(([0.1],))),
                                  lambda x: _orbit(guess=x)),
    "find_periodic_orbit.period": (lambda: S.bad_positives().filter(lambda x: x is not None),
                                   lambda x: _orbit(period=x)),
    "find_periodic_orbit.returns": (lambda: S.bad_counts(1), lambda x: _orbit(returns=x)),
    "find_periodic_orbit.symmetry": (lambda: st.sampled_from([1, "x", [1.0]]), lambda x: _orbit(symmetry=x)),
    "find_periodic_orbit.control": (lambda: st.sampled_from([1, "x", [1.0]]), lambda x: _orbit(control=x)),
    "find_periodic_orbit.contacts": (lambda: st.sampled_from([1, "x", [None], [1.0]]), lambda x: _orbit(contacts=x)),
    "find_periodic_orbit.arrival": (lambda: st.one_of(S.bad_counts(0).filter(lambda x: x is not None), st.just(1)),
                                    lambda x: _orbit(arrival=x)),
    **{f"find_periodic_orbit.{k}": (lambda: S.bad_positives(), lambda x, k=k: _orbit(**{k: x}))
       for k in ("tol", "step", "t_max")},
    "find_periodic_orbit.max_iter": (lambda: S.bad_counts(1), lambda x: _orbit(max_iter=x)),
    "find_periodic_orbit.options": (lambda: st.sampled_from([1, "x", object()]), lambda x: _orbit(options=x)),
    "find_periodic_orbit.symmetry_jacobian": (lambda: st.sampled_from([1, "x", [1.0]]),
                                              lambda x: _orbit(symmetry_jacobian=x)),
    "find_periodic_orbit.symmetry_jacobian_output": (lambda: st.sampled_from([None, "x", np.zeros((3, 3)),
                                                                             np.full((2, 2), math.nan)]),
                                                     lambda x: _orbit(symmetry=lambda q, v: (q, v),
                                                                      symmetry_jacobian=lambda q, v: x)),
    "find_periodic_orbit.jacobian": (lambda: S.bad_names(["auto", "exact", "central"]), lambda x: _orbit(jacobian=x)),
    "find_periodic_orbit.jacobian_unsupported": (lambda: st.just("exact"), lambda x: bi.find_periodic_orbit(
        moving_env().ball, moving_env().resets, 0, moving_env().guess, period=1.0, jacobian=x,
        symmetry=lambda q, v: (q, v))),
    "continue_periodic_orbit.robot": (lambda: _JUNK_OBJECTS, lambda x: _family(robot=x)),
    "continue_periodic_orbit.system": (lambda: st.one_of(_JUNK_OBJECTS, st.just(lambda p: 1), st.just(lambda p: [])),
                                       lambda x: _family(system=x)),
    "continue_periodic_orbit.guess": (lambda: st.one_of(_JUNK_OBJECTS, st.just((0.3, [math.nan], [1.0]))),
                                      lambda x: _family(guess=x)),
    **{f"continue_periodic_orbit.{k}": (lambda: S.bad_reals(), lambda x, k=k: _family(**{k: x}))
       for k in ("start", "stop")},
    "continue_periodic_orbit.stop_equal": (lambda: st.just(1.0), lambda x: _family(start=x, stop=x)),
    "continue_periodic_orbit.period": (lambda: S.bad_positives().filter(lambda x: x is not None),
                                       lambda x: _family(period=x)),
    "continue_periodic_orbit.section": (lambda: st.one_of(S.bad_counts(0), st.just(1)), lambda x: _family(section=x)),
    "continue_periodic_orbit.returns": (lambda: S.bad_counts(1), lambda x: _family(returns=x)),
    "continue_periodic_orbit.arrival": (lambda: st.one_of(S.bad_counts(0).filter(lambda x: x is not None),
                                                          st.just(1)), lambda x: _family(arrival=x)),
    "continue_periodic_orbit.contacts": (lambda: st.sampled_from([1, "x", [None], [1.0]]),
                                         lambda x: _family(contacts=x)),
    "continue_periodic_orbit.symmetry": (lambda: st.sampled_from([1, "x", [1.0]]), lambda x: _family(symmetry=x)),
    "continue_periodic_orbit.control": (lambda: st.sampled_from([1, "x", [1.0]]), lambda x: _family(control=x)),
    "continue_periodic_orbit.symmetry_jacobian": (lambda: st.sampled_from([1, "x", [1.0]]),
                                                  lambda x: _family(symmetry_jacobian=x)),
    "continue_periodic_orbit.steps": (lambda: S.bad_counts(1), lambda x: _family(steps=x)),
    "continue_periodic_orbit.max_points": (lambda: S.bad_counts(1), lambda x: _family(max_points=x)),
    **{f"continue_periodic_orbit.{k}": (lambda: S.bad_positives(), lambda x, k=k: _family(**{k: x}))
       for k in ("min_step", "tol", "step", "t_max")},
    "continue_periodic_orbit.jacobian": (lambda: S.bad_names(["auto", "exact", "central"]),
                                         lambda x: _family(jacobian=x)),
    "continue_periodic_orbit.options": (lambda: st.sampled_from([1, "x", object()]), lambda x: _family(options=x)),
})


# every argument of the robot-facing calls has its slot: robots, flags, seeds, paths, callbacks
_NOT_A_ROBOT = st.sampled_from([None, 1, "pendulum_cart", 1.5, object(), np.zeros(3)])
_NOT_A_FLAG = st.sampled_from([None, 1, 0, "yes", 1.5, np.zeros(2), []])
GARBAGE.update({
    "load.package_dirs": (lambda: st.sampled_from([1, 2.5, [1], "/no/such/dir", ["/no/such/dir"], object()]),
                          lambda x: bi.load("pendulum_cart", package_dirs=x)),
    "load.srdf": (lambda: st.sampled_from([1, "/no/such.srdf", "/etc/passwd", object(), ""]),
                  lambda x: bi.load("pendulum_cart", srdf=x)),
    "load.pose": (lambda: st.sampled_from([1, "nosuch", object(), ""]), lambda x: bi.load("talos", pose=x)),
    "load.validate": (lambda: _NOT_A_FLAG, lambda x: bi.load("pendulum_cart", validate=x)),
    "Bundle.robot": (lambda: _NOT_A_ROBOT, lambda x: bi.Bundle(x, env().cart_bundle.group)),
    "Bundle.allow_broken": (lambda: _NOT_A_FLAG, lambda x: bi.Bundle(env().cart, env().cart_bundle.group,
                                                                      allow_broken=x)),
    "analyse.max_frames": (lambda: S.bad_counts(0), lambda x: bi.analyse(env().cart, max_joints=0, max_frames=x)),
    "analyse.seed": (lambda: S.bad_counts(0), lambda x: bi.analyse(env().cart, max_joints=0, max_frames=0, seed=x)),
    "classify.seed": (lambda: S.bad_counts(0), lambda x: bi.classify(env().cart_bundle, env().cart_guard, samples=1,
                                                                     seed=x)),
    "load_result.check_model": (lambda: _NOT_A_FLAG, lambda x: bi.io.load_result(env().saved, env().cart,
                                                                                 check_model=x)),
    "load_result.check_arrays": (lambda: _NOT_A_FLAG, lambda x: bi.io.load_result(env().saved, env().cart,
                                                                                  check_arrays=x)),
    "save_html.loop": (lambda: _NOT_A_FLAG, lambda x: bi.view.save_html(env().run, env().tmp / "loop.html", loop=x)),
    "save_html.title": (lambda: st.sampled_from([1, object(), b"x", ["t"]]),
                        lambda x: bi.view.save_html(env().run, env().tmp / "title.html", title=x)),
    "save_html.planes": (lambda: st.sampled_from([1, "x", [1], [object()], [(np.zeros(3), np.zeros(3))],
                                                  [(np.full(3, np.nan), np.array([0.0, 0.0, 1.0]))]]),
                         lambda x: bi.view.save_html(env().run, env().tmp / "planes.html", planes=x)),
    "study.store": (lambda: st.sampled_from([None, 1, object(), ""]),
                    lambda x: bi.study("solo12_drop", x, scheduler="serial")),
    "study.n_workers": (lambda: S.bad_counts(1), lambda x: bi.study("solo12_drop", env().tmp / "w.zarr", n_workers=x)),
    "study.progress": (lambda: st.sampled_from([1, "x", object()]),
                       lambda x: bi.study("solo12_drop", env().tmp / "p.zarr", scheduler="serial", progress=x)),
    **{f"{name}.robot": (lambda: _NOT_A_ROBOT, call) for name, call in {
        "JointGuard": lambda x: bi.JointGuard(x, "theta", 0.1),
        "FrameGuard": lambda x: bi.FrameGuard(x, "cart", [1.0, 0.0, 0.0], 0.1),
        "ComGuard": lambda x: bi.ComGuard(x, [1.0, 0.0, 0.0], 0.1),
        "FunctionGuard": lambda x: bi.FunctionGuard(x, lambda q: q[0]),
        "JointGroup": lambda x: bi.JointGroup(x, ["x"]),
        "FreeFlyerGroup": lambda x: bi.FreeFlyerGroup(x, "se3"),
        "Contact": lambda x: bi.Contact(x, "cart"),
        "ContactImpact": lambda x: bi.ContactImpact(x, ["cart"]),
        "simulate": lambda x: bi.simulate(x, env().q_cart, env().v_cart, t_final=0.01),
    }.items()},
    "FunctionGuard.name": (lambda: st.sampled_from([1, object(), b"x"]),
                           lambda x: bi.FunctionGuard(env().cart, lambda q: q[0], name=x)),
    "simulate.progress": (lambda: st.sampled_from([1, "x", object(), lambda: None]), lambda x: _sim(progress=x)),
    "Reset.add": (lambda: st.sampled_from([1, 1.5, object(), [1], "cart"]),
                  lambda x: bi.Reset(env().cart_guard, add=x)),
    "Reset.remove": (lambda: st.sampled_from([1, 1.5, object(), [1], "no_such_frame", b"cart"]),
                     lambda x: bi.Reset(env().cart_guard, remove=x)),
})


_DEFAULT = object()


def _bundle_call(bundle: bi.Bundle, method: str, *, q: Any = _DEFAULT, v: Any = _DEFAULT) -> Any:
    robot = bundle.robot
    q = np.array(robot.q0) if q is _DEFAULT else q
    fn = getattr(bundle, method)
    if method in ("momentum", "connection", "vertical", "horizontal"):
        return fn(q, np.zeros(robot.model.nv) if v is _DEFAULT else v)
    return fn(q)


def _sim(**kw: Any) -> bi.SimulationResult:
    e = env()
    args = {"q0": e.q_cart, "v0": e.v_cart, "t_final": 0.01, **kw}
    q0, v0 = args.pop("q0"), args.pop("v0")
    return bi.simulate(e.cart, q0, v0, **args)


KNOWN: dict[str, str] = {
}
"""Slot id -> the defect it shows today (one line)."""


@pytest.mark.parametrize("slot", [
    pytest.param(k, id=k, marks=[pytest.mark.xfail(strict=True, reason=KNOWN[k])] if k in KNOWN else [])
    for k in GARBAGE
])
def test_garbage_is_refused_in_one_line(slot):
    strategy, call = GARBAGE[slot]

    def check(x: Any) -> None:
        with corpus.time_limit(HANG):
            S.refused(lambda: call(x))

    for x in S.fixed_values(strategy()):  # the same on every hypothesis version
        check(x)
    S.SETTINGS(given(strategy())(check))()


EXOTIC: dict[str, Callable[[Any], Any]] = {
    "Robot.check_q": lambda x: env().cart.check_q(x),
    "Robot.check_v": lambda x: env().cart.check_v(np.asarray(x)[:2]),
    "Bundle.connection.v": lambda x: env().ff_bundle.connection(env().q_ff, np.resize(x, 18)),
    "load.gravity": lambda x: bi.load("pendulum_cart", gravity=np.asarray(x)[:3]),
}
"""Array arguments given complex or object arrays (one test each: they share the checks of inputs.py)."""

_OBJ = "an object array gets numpy's multi-line repr in the message (inputs._describe)"
_CPLX = "complex arrays are accepted, their imaginary part dropped with a ComplexWarning"
KNOWN_EXOTIC: dict[str, str] = {
}


@pytest.mark.parametrize("slot", [
    pytest.param(k, id=k, marks=[pytest.mark.xfail(strict=True, reason=KNOWN_EXOTIC[k])] if k in KNOWN_EXOTIC else [])
    for k in EXOTIC
])
def test_complex_and_object_arrays_are_refused_in_one_line(slot):
    for x in (np.ones(3, dtype=complex) * 1j, np.array([object()] * 3, dtype=object)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
            S.refused(lambda x=x: EXOTIC[slot](x))


def test_every_public_function_has_a_garbage_slot():
    """Each callable of ``bi.__all__`` (exceptions and plain records aside) is exercised above."""
    exercised = {k.split(".")[0].split("[")[0] for k in GARBAGE}
    records = {"Analysis", "Classification", "GaitSweep", "ImpactEvent", "ImpactMap", "ImpactOutcome", "Guard",
               "LimitCycle", "RimlessWheelSteadyState", "SymmetryAlgebra",
               "Status", "EventKind",  # str enums: Status("bogus") is Python's own ValueError, as for any Enum
               "Control",  # a type alias: Callable[[t, q, v], tau]
               "Scenario", "ScenarioRun", "Touchdown", "TouchdownReport",  # records of bi.legged
               "Bifurcation", "GaitFamily", "GaitTable", "PoincareJacobian",  # results of continue_gait and co.
               "MovingGuard", "SurfaceOutcome", "PeriodicOrbit", "OrbitFamily"}  # a base class and plain records
    exercised |= {"Robot", "SimulationResult", "SymmetryGroup"}
    def is_error(x: Any) -> bool:
        return isinstance(x, type) and issubclass(x, Exception | Warning)

    members = [(n, getattr(bi, n)) for n in bi.__all__]
    members += [(n, getattr(getattr(bi, ns), n)) for ns in ("gait", "view", "io", "legged")
                for n in getattr(bi, ns).__all__]
    public = {n for n, x in members if callable(x) and not is_error(x) and not isinstance(x, ModuleType)}
    missing = sorted(public - exercised - records)
    assert not missing, f"public callables with no garbage test: {missing}"


# ------------------------------------------------------------ valid inputs
@pytest.mark.parametrize("which", ["cart_bundle", "ff_bundle"])
def test_bundle_identities_on_random_states(which):
    bundle = getattr(env(), which)
    robot = bundle.robot

    @S.SETTINGS
    @given(S.configurations(robot), S.velocities(robot))
    def check(q: np.ndarray, v: np.ndarray) -> None:
        k, nv = bundle.dim, robot.model.nv
        I = S.finite(bundle.locked_inertia(q), (k, k))
        assert np.allclose(I, I.T, rtol=0, atol=1e-12 * np.abs(I).max()) and np.linalg.eigvalsh(I).min() > 0
        J = S.finite(bundle.momentum(q, v), (k,))
        A = S.finite(bundle.connection(q, v), (k,))
        scale = 1.0 + np.abs(J).max()
        assert np.abs(I @ A - J).max() <= 1e-9 * scale  # J = I A v
        assert np.abs(S.finite(bundle.connection_form(q), (k, nv)) @ v - A).max() <= 1e-9 * (1 + np.abs(A).max())
        hor, ver = S.finite(bundle.horizontal(q, v), (nv,)), S.finite(bundle.vertical(q, v), (nv,))
        assert np.abs(hor + ver - v).max() <= 1e-12 * (1 + np.abs(v).max())
        assert np.abs(bundle.momentum(q, hor)).max() <= 1e-9 * scale  # horizontal: zero momentum
        X = S.finite(bundle.generators(q), (nv, k))
        assert np.abs(X.T @ bundle.mass_matrix(q) @ X - I).max() <= 1e-9 * (1 + np.abs(I).max())

    check()


def test_group_action_is_a_left_action_on_the_manifold():
    group, robot = env().ff_bundle.group, env().ff

    @S.SETTINGS
    @given(S.configurations(robot), st.integers(0, 2**32 - 1))
    def check(q: np.ndarray, seed: int) -> None:
        xi = np.random.default_rng(seed).standard_normal(group.dim)
        moved = S.finite(group.act(xi, q), (robot.model.nq,))
        assert pin.isNormalized(robot.model, moved, 1e-12)
        back = group.act(-xi, moved)
        assert np.abs(pin.difference(robot.model, q, back)).max() <= 1e-10
        # the locked inertia is Ad-covariant, the kinetic energy of the same motion invariant: |Xi^T M Xi|
        # eigenvalues of the translation block (total mass) do not change
        m0 = np.linalg.eigvalsh(env().ff_bundle.locked_inertia(q)[:3, :3])
        m1 = np.linalg.eigvalsh(env().ff_bundle.locked_inertia(moved)[:3, :3])
        assert np.allclose(m0, m1, rtol=1e-12)

    check()


def test_guard_gradients_match_finite_differences_and_projection_lands():
    e = env()

    @S.SETTINGS
    @given(S.configurations(e.ff), S.velocities(e.ff, 1.0))
    def check(q: np.ndarray, v: np.ndarray) -> None:
        for guard in (e.frame_guard, bi.ComGuard(e.ff, [0.3, 0.0, 1.0], 0.1)):
            eps = 1e-6
            ahead, behind = pin.integrate(e.ff.model, q, eps * v), pin.integrate(e.ff.model, q, -eps * v)
            fd = (guard.value(ahead) - guard.value(behind)) / (2 * eps)
            assert abs(fd - guard.rate(q, v)) <= 1e-6 * (1 + np.linalg.norm(v))
            on = S.answered(lambda g=guard: g.project(q))
            if on is not None:
                assert abs(guard.value(on)) <= 1e-12 * 10

    check()


def test_elastic_impact_obeys_newtons_law_and_moves_along_the_normal():
    e = env()
    guard, model = e.cart_guard, e.cart.model

    @S.SETTINGS
    @given(S.configurations(e.cart), S.velocities(e.cart), st.floats(0.0, 1.0))
    def check(q: np.ndarray, v: np.ndarray, restitution: float) -> None:
        on = guard.project(q)
        out = bi.ElasticImpact(guard, restitution=restitution).apply(on, v)
        dh = guard.gradient(on)
        v_plus = S.finite(out.v_plus, (model.nv,))
        assert abs(dh @ v_plus + restitution * dh @ v) <= 1e-10 * (1 + np.abs(v).max())  # dh v+ = -e dh v-
        jump = e.cart.mass_matrix(on) @ (v_plus - v)  # M (v+ - v-) = dh^T lambda
        assert np.linalg.norm(jump - dh * (dh @ jump) / (dh @ dh)) <= 1e-10 * (1 + np.linalg.norm(jump))

    check()


def test_free_cart_conserves_energy_and_round_trips_through_a_file():
    e = env()

    @settings(S.SETTINGS, max_examples=8)
    @given(S.configurations(e.cart), S.velocities(e.cart, 1.0))
    def check(q: np.ndarray, v: np.ndarray) -> None:
        run = bi.simulate(e.cart, q, v, t_final=0.05)
        assert run.status == "finished"
        S.finite(run.q, (len(run.t), e.cart.model.nq))
        energy = [0.5 * v_ @ e.cart.mass_matrix(q_) @ v_ + pin.computePotentialEnergy(e.cart.model, e.cart.data, q_)
                  for q_, v_ in zip(run.q, run.v, strict=True)]
        assert np.ptp(energy) <= 1e-7 * (1 + abs(energy[0]))
        back = bi.io.load_result(bi.io.save_result(run, e.tmp / "round.npz"))
        assert np.array_equal(back.q, run.q) and np.array_equal(back.v, run.v) and back.status == run.status

    check()


def test_discovered_symmetries_of_random_trees_conserve_their_momentum():
    """On random kinematic trees, every symmetry find_symmetries reports is conserved by a free simulation."""

    @settings(S.SETTINGS, max_examples=10)
    @given(st.integers(0, 2**32 - 1), st.sampled_from(["free-flyer", "fixed"]), st.booleans())
    def check(seed: int, root: str, gravity: bool) -> None:
        robot = random_tree(np.random.default_rng(seed), n_links=4, root=root)
        if not gravity:
            robot.model.gravity.linear = np.zeros(3)
            robot.data = robot.model.createData()
        alg = S.answered(lambda: bi.find_symmetries(robot))
        if alg is None or alg.group is None:
            return
        corpus.check_conservation(robot, bi.Bundle(robot, alg.group), seed)

    check()


def test_refused_catches_what_it_must():
    """The checker itself: silence, foreign exceptions and multi-line messages all fail it."""
    with pytest.raises(AssertionError, match="silently"):
        S.refused(lambda: 1.0)
    with pytest.raises(AssertionError, match="ValueError"):
        S.refused(lambda: math.sqrt(-1))
    with pytest.raises(AssertionError, match="lines"):
        S.refused(lambda: (_ for _ in ()).throw(bi.InvalidInputError("a\nb")))
    assert S.refused(lambda: bi.load("no such robot")).startswith("unknown robot")
