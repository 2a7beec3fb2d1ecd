"""Saving and loading simulation results: one ``.npz`` file that loads back losslessly.

The file is a NumPy archive (``numpy.load`` reads it without bundleimpact) holding:

- ``meta``: a JSON string: format version, robot source (catalog name or URDF path,
  root, gravity, template parameters), status, message, zeno_time, aba_calls;
- ``t``, ``q``, ``v``: the recorded states (N,), (N, nq), (N, nv);
- ``step_t`` (S, 2) and ``step_q0``, ``step_v0``, ``step_a0``, ``step_q1``, ``step_v1``,
  ``step_a1`` and ``step_K`` (S, 7, 2 nv): the integrator steps and stages, so the dense
  output (`SimulationResult.sample`) is the same after loading;
- ``event_time``, ``event_kind``, ``event_name``, ``event_q``, ``event_v_minus``,
  ``event_v_plus``, and the ragged ``event_impulse``, ``event_momentum_minus``, ...
  stored as ``<name>_data`` (concatenated) with ``<name>_len`` per event.

Every float is stored as float64, so a save and load round trip is exact.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from bundleimpact.errors import InvalidInputError
from bundleimpact.flow import Step
from bundleimpact.robot import Robot, load
from bundleimpact.simulate import ImpactEvent, SimulationResult

FORMAT = "bundleimpact.result/1"
_RAGGED = ("impulse", "momentum_minus", "momentum_plus", "connection_minus", "connection_plus")
_STEP = ("q0", "v0", "a0", "q1", "v1", "a1", "K")


def save_result(result: SimulationResult, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (``.npz``), atomically.

    Raises:
        InvalidInputError: the robot was not made by `bundleimpact.load` (its source is
            unknown), or the folder does not exist.
    """
    path = Path(path)
    if result.robot.source is None:
        raise InvalidInputError("only results of robots made by bundleimpact.load can be saved (unknown source)")
    if not path.parent.is_dir():
        raise InvalidInputError(f"folder {path.parent} does not exist")
    source = dict(result.robot.source, gravity=result.robot.model.gravity.linear.tolist())  # as it is now
    meta = {
        "format": FORMAT, "source": source, "status": result.status, "message": result.message,
        "zeno_time": None if math.isnan(result.zeno_time) else result.zeno_time, "aba_calls": result.aba_calls,
    }
    ev = result.events
    nq, nv = result.robot.model.nq, result.robot.model.nv
    arrays: dict[str, np.ndarray] = {
        "meta": np.array(json.dumps(meta)), "t": result.t, "q": result.q, "v": result.v,
        "step_t": np.array([[s.t0, s.t1] for s in result.steps]).reshape(-1, 2),
        "event_time": np.array([e.time for e in ev]), "event_kind": np.array([e.kind for e in ev], dtype=str),
        "event_name": np.array([e.name for e in ev], dtype=str),
        "event_q": np.array([e.q for e in ev]).reshape(len(ev), nq),
        "event_v_minus": np.array([e.v_minus for e in ev]).reshape(len(ev), nv),
        "event_v_plus": np.array([e.v_plus for e in ev]).reshape(len(ev), nv),
    }
    widths = {"q0": (nq,), "q1": (nq,), "K": (7, 2 * nv)}
    for name in _STEP:
        shape = (len(result.steps), *widths.get(name, (nv,)))
        arrays[f"step_{name}"] = np.array([getattr(s, name) for s in result.steps]).reshape(shape)
    for name in _RAGGED:
        parts = [np.asarray(getattr(e, name), dtype=float).ravel() for e in ev]
        arrays[f"event_{name}_data"] = np.concatenate(parts) if parts else np.zeros(0)
        arrays[f"event_{name}_len"] = np.array([len(p) for p in parts], dtype=np.int64)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    os.close(fd)
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def load_result(path: str | Path, robot: Robot | None = None) -> SimulationResult:
    """Read a result written by `save_result` (the robot is loaded again from its source unless given).

    Raises:
        InvalidInputError: not a bundleimpact result file, or of another format version.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"{path} is not a readable .npz result: {exc}") from exc
    meta = json.loads(str(data["meta"])) if "meta" in data else {}
    if meta.get("format") != FORMAT:
        raise InvalidInputError(f"{path} is not a {FORMAT} file (format {meta.get('format')!r})")
    src = meta["source"]
    if robot is None:
        robot = load(src["robot"], root=src["root"], gravity=src["gravity"], **src["params"])
    steps = [Step(float(t0), float(t1), *(data[f"step_{n}"][i] for n in _STEP))
             for i, (t0, t1) in enumerate(data["step_t"])]
    ragged = {}
    for name in _RAGGED:
        cuts = np.cumsum(data[f"event_{name}_len"])[:-1]
        ragged[name] = np.split(data[f"event_{name}_data"], cuts) if len(data["event_time"]) else []
    events = [
        ImpactEvent(float(data["event_time"][i]), str(data["event_kind"][i]), str(data["event_name"][i]),
                    data["event_q"][i], data["event_v_minus"][i], data["event_v_plus"][i],
                    *(ragged[n][i] for n in _RAGGED))
        for i in range(len(data["event_time"]))
    ]
    zeno = math.nan if meta["zeno_time"] is None else float(meta["zeno_time"])
    return SimulationResult(robot, data["t"], data["q"], data["v"], events, meta["status"], meta["message"],
                            zeno, int(meta["aba_calls"]), steps)
