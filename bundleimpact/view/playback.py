"""Playback of a hybrid trajectory as one self-contained, offline HTML file (meshcat's viewer).

The page embeds meshcat's viewer script and every mesh: it opens in any browser
with no server and no network. No meshcat server process is started either:
commands go to an in-process window that keeps meshcat's own scene tree.

The page reads its URL fragment: ``t=1.2`` pauses at simulated time 1.2 s,
``hide=robot,planes,impacts`` hides those groups, ``controls=0`` hides meshcat's
control panel, e.g. ``file:///tmp/run.html#t=0.5&controls=0``.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from bundleimpact._files import output_path, write_atomically
from bundleimpact._inputs import flag, positive
from bundleimpact.errors import InvalidInputError
from bundleimpact.hybrid.guards import ComGuard, FrameGuard, Guard, JointGuard
from bundleimpact.hybrid.moving import MovingPlane
from bundleimpact.hybrid.results import EventKind
from bundleimpact.hybrid.rigid_motion import RigidMotionPlane
from bundleimpact.hybrid.simulate import Reset, SimulationResult

MAX_FRAMES = 100_000
"""Most animation frames (fps times duration) a page may hold."""
_FRAME_ROUND = 1e-6
"""Frames: a time within this many frame periods below a frame's time is that frame (float rounding)."""
_SAME_PLANE = 1e-9
"""Two guard planes whose unit normals and offsets [m] agree to this are drawn once."""

_STRIPES = 5
"""A moving plane carries 2 x 5 + 1 stripes each way, so that its motion along itself (a belt) shows."""

_VIEW = np.array([0.55, -1.0, 0.45]) / np.linalg.norm([0.55, -1.0, 0.45])  # camera direction from the target
_FOV = math.radians(75.0)  # vertical field of view of meshcat's default camera


class _Window:
    """meshcat's window protocol, in process: each command packed into meshcat's ``SceneTree``."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree, self.animation = SceneTree(), b""

    def send(self, command: object) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()  # type: ignore[attr-defined]
        packed, kind = umsgpack.packb(data), data["type"]
        if kind == "set_animation":
            self.animation = packed
            return
        node = find_node(self.tree, [p for p in data["path"].split("/") if p])
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_property":
            node.properties.append(packed)
        else:
            raise NotImplementedError(f"the playback window does not record {kind!r}")

    def commands(self) -> list[bytes]:
        """The scene as meshcat's server sends it (objects, properties, transforms), then the animation."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            out += [c for c in (node.object, *node.properties, node.transform) if c is not None]
        return out + [self.animation] if self.animation else out


class _Rigid:
    """An animation frame recording rotations as three.js decomposes the matrix, scale aside.

    meshcat's recorder reads the rotation of a scaled matrix as is: wrong for mirrored
    meshes (scale -1, talos). three.js keeps the static scale (|c0| negated when det < 0,
    |c1|, |c2|), so the rotation to animate is the matrix divided by it.
    """

    def __init__(self, frame: object) -> None:
        self.frame = frame

    def __getitem__(self, path: str) -> _Rigid:
        return _Rigid(self.frame[path])  # type: ignore[index]

    def set_transform(self, matrix: np.ndarray) -> None:
        scale = np.linalg.norm(matrix[:3, :3], axis=0) * [np.sign(np.linalg.det(matrix[:3, :3])) or 1.0, 1.0, 1.0]
        T = np.array(matrix, dtype=float)
        T[:3, :3] /= np.where(scale == 0, 1.0, scale)
        self.frame.set_transform(T)  # type: ignore[attr-defined]


def save_html(
    result: SimulationResult,
    path: str | Path,
    *,
    fps: float = 30.0,
    guards: Sequence[Guard | Reset] = (),
    loop: bool = True,
    title: str | None = None,
    planes: Sequence[tuple[Sequence[float], float]] = (),
) -> Path:
    """Write the motion of ``result`` as one HTML page that plays it in any browser, offline.

    The page shows the robot's visual geometry (no collision geometry), the
    guard planes, a red sphere at each impact's contact point (drawn over the
    robot, which would hide it in a foot), a blue one where each lift-off releases
    its foot, and meshcat's play / pause / scrub
    controls. Planes are large thin translucent boxes just below the plane: one
    per `FrameGuard` (n . p = offset), one per entry of ``planes``, and the
    ground z = 0 whenever a FrameGuard's normal is vertical; meshcat's grid is
    hidden when planes are drawn (they are the ground), and each plane is
    drawn once. A `MovingPlane` (a table, a belt) follows its motion, striped both
    ways so that a belt's slide along itself shows. A marker appears at the first frame at or after its impact
    and stays visible to the end (until the animation restarts). Markers need
    the impact's guard in ``guards``, found by the event's ``guard_index`` when it
    has one (so ``guards`` must be the simulation's, in its order), else by its
    name when exactly one guard has it. They sit at the guarded point of a
    FrameGuard, the centre of mass for a ComGuard, the joint's origin for a
    JointGuard. The camera looks at the trajectory's bounding box.

    Args:
        result: The simulation to play; its robot's meshes are loaded here.
        path: The page to write (its folder must exist), written atomically; its mode
            follows the umask.
        fps: Frames per second [1/s] of the animation, which plays in real time.
        guards: The guards (or resets) of the simulation, for planes and markers.
        loop: Play the animation over and over, else once (holding the last frame).
        title: Page title; defaults to "<robot name>: bundleimpact playback".
        planes: More planes to draw, each (normal (3,), offset [m]) for n . p = offset.

    Returns:
        The path written.

    Raises:
        InvalidInputError: fps not a positive finite number (or too many frames), loop
            not a bool, title not a string, an empty result, a bad guard or plane, guards
            that are not the simulation's, or a path that cannot be written (a missing or
            unwritable folder, a folder).
    """
    if not isinstance(result, SimulationResult) or len(result.t) == 0 or len(result.q) == 0:
        raise InvalidInputError("save_html needs a SimulationResult with at least one sample")
    fps = positive(fps, "fps (frames per second)")  # a Python float: numpy scalars do not pack into meshcat's messages
    loop = flag(loop, "loop")
    if title is not None and not isinstance(title, str):
        raise InvalidInputError(f"title must be a string or None, got {type(title).__name__}")
    out = output_path(path)
    if isinstance(guards, Guard | Reset | str) or not isinstance(guards, Sequence):
        raise InvalidInputError(f"guards must be a list of the simulation's Guard or Reset objects, got {guards!r}")
    if not all(isinstance(g, Guard | Reset) for g in guards):
        raise InvalidInputError("guards must be Guard or Reset objects")
    if not isinstance(planes, Sequence) or isinstance(planes, str):
        raise InvalidInputError(f"planes must be a list of (normal (3,), offset) pairs, got {planes!r}")
    t0, duration = float(result.t[0]), float(result.t_final - result.t[0])
    n = int(math.ceil(duration * fps - _FRAME_ROUND)) + 1
    if n > MAX_FRAMES:
        raise InvalidInputError(f"{n} frames ({duration:.3g} s at {fps:g} fps) exceed {MAX_FRAMES}: lower fps")
    qs = result.sample(np.minimum(t0 + np.arange(n) / fps, result.t_final))[0]
    plain = [g.guard if isinstance(g, Reset) else g for g in guards]
    drawn = _planes(plain, planes)
    robot, model = result.robot, result.robot.model
    lo, hi = _bounding_box(model, qs)
    center, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 0.3)
    with warnings.catch_warnings():  # meshcat imports zmq.eventloop.ioloop, deprecated by pyzmq 17
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        from meshcat import geometry as mg
        from meshcat.animation import Animation
        from meshcat.servers.zmqserver import VIEWER_ROOT
        from pinocchio.visualize import MeshcatVisualizer

    window = _Window()
    vis = meshcat.Visualizer(window=window)
    viz = MeshcatVisualizer(model, None, robot.visual_model)
    viz.loadMeshFromFile = lambda g, load=viz.loadMeshFromFile: _fallback_mesh(g) or load(g)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="robot")
    viz.display(qs[0])
    side = 6.0 * radius + 4.0
    moving = [g for g in plain if isinstance(g, MovingPlane | RigidMotionPlane)]  # drawn where they are at each frame
    if drawn or moving:  # the planes are the ground: meshcat's grid (z = 0, 20 m) would cross a slope, or float past
        vis["/Grid"].set_property("visible", False)
    for k in range(len(moving)):
        belt = vis["planes"][f"moving_{k}"]
        belt.set_object(mg.Box([side, side, side / 500]), mg.MeshLambertMaterial(color=0xAA8855, opacity=0.5))
        for j in range(-_STRIPES, _STRIPES + 1):  # stripes both ways: a uniform box would slide invisibly
            for axis, size in (("u", [side / 120, side, side / 250]), ("w", [side, side / 120, side / 250])):
                stripe = belt[f"stripe_{axis}{j + _STRIPES}"]
                stripe.set_object(mg.Box(size), mg.MeshLambertMaterial(color=0x664422, opacity=0.8))
                shift = np.eye(4)
                shift[0 if axis == "u" else 1, 3] = j * side / (2 * _STRIPES + 1)
                stripe.set_transform(shift)
    for i, (normal, offset) in enumerate(drawn):
        node = vis["planes"][f"plane_{i}"]
        node.set_object(mg.Box([side, side, side / 500]), mg.MeshLambertMaterial(color=0x8899AA, opacity=0.35))
        node.set_transform(_plane_pose(normal, offset, center, side / 500))
    anim = Animation(default_framerate=fps)
    for i, q in enumerate(qs):
        viz.viewer = _Rigid(anim.at_frame(vis, i))
        viz.display(q)
        for k, g in enumerate(moving):  # a moving plane's box follows its motion o(t), tangential part included
            anim.at_frame(vis["planes"][f"moving_{k}"], i).set_transform(
                _moving_plane_pose(g, min(t0 + i / fps, result.t_final), t0, center, side / 500))
    viz.viewer = vis
    marks = [(e.time, _contact_point(g, model, e.q)) for e in result.impacts for g in _guards_of(e, plain)]
    for k, (time, point) in enumerate((t, p) for t, p in marks if p is not None):
        node = vis["impacts"][f"impact_{k}"]
        marker = mg.Mesh(mg.Sphere(max(0.015 * radius, 0.01)),
                         mg.MeshLambertMaterial(color=0xDD2222, transparent=True, opacity=0.95, depthTest=False))
        marker.lower = lambda lower=marker.lower: _drawn_last(lower())
        node.set_object(marker)
        node.set_transform(pin.SE3(np.eye(3), point).homogeneous)
        first = min(n - 1, max(0, math.ceil((time - t0) * fps - _FRAME_ROUND)))
        for i, shown in sorted({0: first == 0, first: True, n - 1: True}.items()):
            anim.at_frame(node, i).set_property("visible", "boolean", shown)
    foot_data = model.createData()
    lifts = [(e.time, e.q, f) for e in result.events if e.kind is EventKind.LIFT_OFF
             for f in (getattr(e, "released", ()) or (e.name,))]
    for k, (time, q_lift, frame) in enumerate(lifts):  # lift-offs: blue, where the foot leaves
        node = vis["lift_offs"][f"lift_off_{k}"]
        marker = mg.Mesh(mg.Sphere(max(0.012 * radius, 0.008)),
                         mg.MeshLambertMaterial(color=0x2255DD, transparent=True, opacity=0.95, depthTest=False))
        marker.lower = lambda lower=marker.lower: _drawn_last(lower())
        node.set_object(marker)
        pin.framesForwardKinematics(model, foot_data, q_lift)
        node.set_transform(pin.SE3(np.eye(3), foot_data.oMf[robot.frame_id(frame)].translation).homogeneous)
        first = min(n - 1, max(0, math.ceil((time - t0) * fps - 1e-6)))
        for i, shown in sorted({0: first == 0, first: True, n - 1: True}.items()):
            anim.at_frame(node, i).set_property("visible", "boolean", shown)
    vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", _y_up(center + radius / math.sin(_FOV / 2) * _VIEW))
    camera.set_property("far", max(100.0, 20.0 * radius))

    script = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
    page = _PAGE.format(
        title=html.escape(title if title is not None else f"{robot.name}: bundleimpact playback"),
        script=script.replace("</script", "<\\/script"),
        scene=json.dumps([base64.b64encode(c).decode("ascii") for c in window.commands()]),
        target=json.dumps(_y_up(center)),
        t0=json.dumps(t0),
    )
    return write_atomically(out, lambda f: f.write(page.encode("utf-8")))


def _guards_of(event: object, guards: Sequence[Guard]) -> list[Guard | None]:
    """The guards of an impact: every one a simultaneous strike names (``guard_indices``), else `_guard_of`'s.

    Raises:
        InvalidInputError: indices outside ``guards`` or at guards of other names.
    """
    indices = tuple(getattr(event, "guard_indices", ()) or ())
    if len(indices) < 2 or not guards:
        return [_guard_of(event, guards)]
    name = getattr(event, "name", None)
    if not all(isinstance(k, int | np.integer) and 0 <= k < len(guards) for k in indices) or \
            " + ".join(guards[int(k)].name for k in indices) != name:
        raise InvalidInputError(f"guards must be the simulation's, in its order: the impact at "
                                f"t = {getattr(event, 'time', math.nan):.6g} s is on guards {list(indices)} ({name!r})")
    return [guards[int(k)] for k in indices]


def _guard_of(event: object, guards: Sequence[Guard]) -> Guard | None:
    """The guard of an impact: ``guards[event.guard_index]`` when the event has an index, else the one
    guard of the event's name (None when no guard or several guards have it: names round numbers).

    Raises:
        InvalidInputError: an index outside ``guards`` or at a guard of another name (not the
            simulation's guards, or not in its order).
    """
    index, name = getattr(event, "guard_index", None), getattr(event, "name", None)
    if index is not None and guards:
        first = str(name).split(" + ")[0]  # a simultaneous strike is named by all its guards, its index the first's
        if not (isinstance(index, int | np.integer) and 0 <= index < len(guards)) or guards[int(index)].name not in (
                name, first):
            raise InvalidInputError(f"guards must be the simulation's, in its order: the impact at "
                                    f"t = {getattr(event, 'time', math.nan):.6g} s is on guard {index} ({name!r})")
        return guards[int(index)]
    named = [g for g in guards if g.name == name]
    return named[0] if len(named) == 1 else None


def _drawn_last(data: dict) -> dict:
    """A lowered meshcat object drawn after the others (three.js ``renderOrder``): with ``depthTest`` off, an
    impact marker shows through the foot that hides it and through the translucent planes."""
    data["object"]["renderOrder"] = 1
    return data


def _fallback_mesh(geometry: pin.GeometryObject) -> object | None:
    """The triangles of a Collada mesh meshcat's viewer cannot show, else None.

    The viewer merges a .dae file's parts into one geometry and drops the mesh when
    they differ in vertex attributes (some with texture coordinates: anymal's base).
    Such a mesh is drawn from the triangles pinocchio loaded, in its URDF colour,
    unscaled (the transform carries the scale).
    """
    from pinocchio.visualize.meshcat_visualizer import loadMesh

    if not geometry.meshPath.lower().endswith(".dae"):
        return None
    parts = re.findall(r"<geometry\b.*?</geometry>", Path(geometry.meshPath).read_text(errors="replace"), re.S)
    if len({frozenset(re.findall(r'semantic="(NORMAL|TEXCOORD|COLOR)"', p)) for p in parts}) <= 1:
        return None
    mesh = loadMesh(geometry.geometry)
    mesh.vertices = (mesh.vertices / np.where(geometry.meshScale == 0, 1.0, geometry.meshScale)).astype(np.float32)
    return mesh


def _bounding_box(model: pin.Model, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corners (3,), (3,) [m] of the box of every frame origin along the trajectory (200 samples at most)."""
    data, points = model.createData(), []
    for q in qs[np.unique(np.linspace(0, len(qs) - 1, min(len(qs), 200)).astype(int))]:
        pin.framesForwardKinematics(model, data, q)
        points.append(np.array([f.translation for f in data.oMf]))  # a copy: oMf changes with the next q
    p = np.concatenate(points)
    return p.min(axis=0), p.max(axis=0)


def _planes(guards: Sequence[Guard], extra: Sequence[tuple[Sequence[float], float]]) -> list[tuple[np.ndarray, float]]:
    """The distinct planes (unit normal (3,), offset [m]) to draw."""
    found = [(g.normal, g.offset) for g in guards if isinstance(g, FrameGuard)]
    found += [(np.array([0.0, 0.0, 1.0]), 0.0)] if any(abs(abs(n[2]) - 1) < _SAME_PLANE for n, _ in found) else []
    for item in extra:
        try:
            normal, offset = np.asarray(item[0], dtype=float).reshape(3), float(item[1])
        except (TypeError, ValueError, IndexError) as exc:
            raise InvalidInputError(f"a plane is (normal (3,), offset [m]), got {item!r}") from exc
        if not (np.isfinite(normal).all() and math.isfinite(offset) and np.linalg.norm(normal) > 0):
            raise InvalidInputError(f"a plane needs a finite non-zero normal and a finite offset, got {item!r}")
        found.append((normal / np.linalg.norm(normal), offset))
    distinct: list[tuple[np.ndarray, float]] = []
    for normal, offset in found:
        if not any(np.allclose(normal, m, atol=_SAME_PLANE) and abs(offset - c) < _SAME_PLANE for m, c in distinct):
            distinct.append((np.array(normal, dtype=float), float(offset)))
    return distinct


def _plane_pose(normal: np.ndarray, offset: float, center: np.ndarray, thick: float) -> np.ndarray:
    """Pose (4, 4) of a box ``thick`` [m] thick, its top face thick / 2 under the plane n . p = offset.

    (On the plane, the box would hide meshcat's grid: same depth.) It is centred below ``center``.
    """
    u = np.cross(normal, np.eye(3)[int(np.argmin(np.abs(normal)))])
    u /= np.linalg.norm(u)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([u, np.cross(normal, u), normal])
    T[:3, 3] = center - (normal @ center - offset + thick) * normal
    return T


def _moving_plane_pose(guard: MovingPlane | RigidMotionPlane, t: float, t0: float, center: np.ndarray,
                       thick: float) -> np.ndarray:
    """`_plane_pose` of a moving plane at time t [s], slid along the plane by its motion since t0 (a belt); a
    turning plane's (`RigidMotionPlane`) box placed at t0 and carried by its motion, X(t) X(t0)^-1."""
    if isinstance(guard, RigidMotionPlane):
        X = [pin.SE3(R, o).homogeneous for o, R in (guard.rigid_motion.pose(t), guard.rigid_motion.pose(t0))]
        n0, o0 = guard.normal_at(t0), guard.rigid_motion.pose(t0)[0]
        return X[0] @ np.linalg.inv(X[1]) @ _plane_pose(n0, float(n0 @ o0), center, thick)
    o, o0 = guard.motion(t)[0], guard.motion(t0)[0]
    T = _plane_pose(guard.normal, float(guard.normal @ o), center, thick)
    d = o - o0
    T[:3, 3] += d - (guard.normal @ d) * guard.normal
    return T


def _contact_point(guard: Guard | None, model: pin.Model, q: np.ndarray) -> np.ndarray | None:
    """The world point (3,) [m] to mark for an impact on ``guard`` at q, or None."""
    if isinstance(guard, FrameGuard | MovingPlane | RigidMotionPlane):
        return guard.position(q)
    data = model.createData()
    if isinstance(guard, ComGuard):
        return pin.centerOfMass(model, data, q)
    if isinstance(guard, JointGuard):
        pin.forwardKinematics(model, data, q)
        return data.oMi[model.getJointId(guard.joint)].translation.copy()
    return None


def _y_up(p: np.ndarray) -> list[float]:
    """A world (z up) point in the coordinates of meshcat's camera (three.js's, y up)."""
    return [float(p[0]), float(p[2]), float(-p[1])]


_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>body {{margin: 0;}} #meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}</style></head>
<body><div id="meshcat-pane"></div>
<script>{script}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane")), failed = [];
for (const b64 of {scene}) {{  // in order, synchronously: the camera and the seek below need the whole scene
  const s = atob(b64), bytes = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
  try {{ viewer.handle_command_bytearray(bytes); }}
  catch (err) {{ failed.push(err); console.error("bundleimpact playback: a command failed:", err); }}
}}
if (failed.length) document.body.insertAdjacentHTML("beforeend", '<div style="position:absolute;left:8px;' +
  'bottom:8px;color:#fff;background:#a00;padding:4px;font:13px sans-serif">' + failed.length +
  ' object(s) failed to load (see the console)</div>');
document.body.dataset.failed = failed.length;
viewer.controls.target.set(...{target});
viewer.gui.open();
viewer.gui.__folders["Scene"].close();
function applyHash() {{
  const args = new URLSearchParams(location.hash.slice(1)), hidden = (args.get("hide") || "").split(",");
  for (const name of ["robot", "planes", "impacts"])
    viewer.scene_tree.find(["meshcat", name]).object.visible = !hidden.includes(name);
  viewer.gui.domElement.style.display = args.get("controls") === "0" ? "none" : "";
  const t = parseFloat(args.get("t")) - {t0};
  if (isFinite(t)) {{
    viewer.animator.pause();
    viewer.animator.seek(t);
    viewer.animator.display_progress(t);
  }}
  viewer.set_dirty();
}}
applyHash();
window.addEventListener("hashchange", applyHash);
</script></body></html>
"""
