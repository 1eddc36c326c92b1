# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The scene and the run as ROS 2 messages: markers, path, point, metrics and diagnostics.

Every builder here returns a plain nested ``dict`` laid out field by field as
its message type (so this module imports neither rclpy nor any ``*_msgs`` at
import time). The same dict then goes three ways, so that a live view, a bag
and an offline stream carry the same bytes:

- :func:`to_msg`: an rclpy message (for ``publisher.publish``);
- :func:`encode`: CDR bytes with the type's ``ros2msg`` schema (mcap_ros2, as
  :class:`ncs_ltl.ros.bag.BagWriter` writes them; rclpy's ``publish`` also takes
  these bytes, and foxglove-sdk's WebSocket server sends them as they are);
- :class:`ncs_ltl.ros.bag.BagWriter.write` directly.

What a plant publishes every step goes a faster way: :class:`RunEvents` gives
CDR bytes from :class:`CdrTemplate` (the library's encoding of the message
once, its fixed-size fields then written in place: a few microseconds, where
the generic path costs 100 to 400), and the tube of a slot is encoded once and
only restamped after.

The readers (:func:`load_viz`, :func:`scene_from_markers`) take messages as
decoded from a bag by mcap_ros2, or live rclpy ones: anything with the fields.

Topics (relative names: a node started in a namespace publishes
``<ns>/ncs/scene``; ``/diagnostics`` is absolute, where diagnostic_aggregator
and rqt_robot_monitor listen); all RELIABLE, KEEP_LAST (:data:`TOPICS` has the
depths and durabilities). The writers of the run's topics offer TRANSIENT_LOCAL,
as those of the traffic do (:mod:`ncs_ltl.ros.messages`), so that a recorder or
viewer matched late still gets their recent history; ``/diagnostics`` is
VOLATILE, as diagnostic_updater's is:

- ``ncs/scene`` (visualization_msgs/MarkerArray, depth 1; controller): once the
  plan is known, again after a task switch: DELETEALL (its ``text`` = the
  controller, ``ctl_<C>/``), then the outer set, the obstacles, the regions and
  their labels, the plan's tubes (decimated), the nominals, the plan
  (:func:`scene_markers`);
- ``ncs/trajectory`` (visualization_msgs/Marker, depth 1000; plant): every
  :data:`TRAJECTORY_CHUNK` steps and at the last step, a LINE_STRIP of the new
  steps only (id = chunk number; chunks share their ends);
- ``ncs/path`` (nav_msgs/Path, depth 1; plant): at the last step (and every
  ``path_period`` steps if asked), one pose per step ``x_0 .. x_k``;
- ``ncs/transmissions`` (visualization_msgs/MarkerArray, depth 1000; plant):
  every :data:`TRAJECTORY_CHUNK` steps (with the chunk) and at the end, the
  markers of the state messages (resends too) sent since the last one: per
  message a SPHERE at ``x_k``, stamped ``t_k``, id = the message's index, text
  ``k=<k>``. One array per chunk rather than one Marker per message: a
  message costs the plant and every subscriber more than its few markers do
  (bags recorded before hold a Marker per message; the readers take both);
- ``ncs/tube`` (visualization_msgs/Marker, depth 100; plant): the current
  trigger tube ``X*_k`` (id 0, replaced), every chunk, when it changed;
- ``ncs/position`` (geometry_msgs/PointStamped, depth 1000; plant): every step,
  the projected ``x_k``, for x(t) plots;
- ``ncs/metrics`` (sensor_msgs/JointState as a named vector, depth 1000;
  plant): with each accepted packet, ``name`` = :data:`METRICS`, ``position`` =
  their values;
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, depth 10, volatile; every
  node): about 1 Hz, :func:`diagnostic_statuses`.

**The run binding** of the markers is in their ``text``, which viewers show
only on TEXT markers: the plant's markers start with ``run_<R>/plant_<P>/``
(as its joint names do), the scene's DELETEALL holds ``ctl_<C>/``, so that a
reader of a bag can set apart the markers of another plant or controller on
the same topics (:func:`load_viz`). ``nav_msgs/Path`` and ``PointStamped`` have
no field for it. None of these messages is authenticated: they are for the eye;
the report checks the run from its traffic.

Every message is in the frame :data:`ncs_ltl.scene.FRAME` (``map``), stamped
with the step's time ``t_k = k h`` (the scene: the time it is published). In a
2-D projection ``z`` carries only a drawing layer (:data:`LAYERS`), so that lines
show above fills; in a 3-D one it is the third chosen coordinate.
"""

from __future__ import annotations

import importlib
import json
import re
import struct
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import NcsLtlError
from ..scene import FRAME, REGION_COLORS, Nominal, Scene, Shape, hull_outline, parse_projection

TYPE_MARKER = "visualization_msgs/msg/Marker"
TYPE_MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
TYPE_PATH = "nav_msgs/msg/Path"
TYPE_POINT = "geometry_msgs/msg/PointStamped"
TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"

TOPIC_SCENE = "ncs/scene"
TOPIC_TRAJECTORY = "ncs/trajectory"
TOPIC_PATH = "ncs/path"
TOPIC_TRANSMISSIONS = "ncs/transmissions"
TOPIC_TUBE = "ncs/tube"
TOPIC_POSITION = "ncs/position"
TOPIC_METRICS = "ncs/metrics"
TOPIC_DIAGNOSTICS = "/diagnostics"

#: Steps per trajectory chunk (one Marker of the new segment only: O(1) bytes per step, not O(k)).
TRAJECTORY_CHUNK = 10

#: The values of ``ncs/metrics``, in order.
METRICS = ("l_star", "transmissions", "resends", "margin", "lower_bound")

#: Drawing layers (z in a 2-D projection).
LAYERS = {"outer": 0.0, "obstacle": 0.0, "region": 0.0, "tube": 0.002, "nominal": 0.003, "trajectory": 0.004,
          "transmission": 0.005, "current_tube": 0.006, "text": 0.01}

# visualization_msgs/Marker constants
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
TEXT_VIEW_FACING, TRIANGLE_LIST = 9, 11
ADD, DELETE, DELETEALL = 0, 2, 3
# diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass(frozen=True)
class VizTopic:
    """One row of the topic table (module docstring)."""

    name: str
    type_name: str
    depth: int
    transient_local: bool
    publisher: str


TOPICS: dict[str, VizTopic] = {t.name: t for t in (
    VizTopic(TOPIC_SCENE, TYPE_MARKER_ARRAY, 1, True, "controller"),
    VizTopic(TOPIC_TRAJECTORY, TYPE_MARKER, 1000, True, "plant"),
    VizTopic(TOPIC_PATH, TYPE_PATH, 1, True, "plant"),
    VizTopic(TOPIC_TRANSMISSIONS, TYPE_MARKER_ARRAY, 1000, True, "plant"),
    VizTopic(TOPIC_TUBE, TYPE_MARKER, 100, True, "plant"),
    VizTopic(TOPIC_POSITION, TYPE_POINT, 1000, True, "plant"),
    VizTopic(TOPIC_METRICS, TYPE_JOINT_STATE, 1000, True, "plant"),
    VizTopic(TOPIC_DIAGNOSTICS, TYPE_DIAGNOSTICS, 10, False, "every node"),
)}


#: The topics a plant publishes (what its 'visualization' parameter switches on and off).
PLANT_TOPICS = tuple(t for t, spec in TOPICS.items() if spec.publisher == "plant")


def qos_profile(topic: str, depth: int | None = None) -> Any:
    """The :class:`rclpy.qos.QoSProfile` of a topic of :data:`TOPICS` (a writer's; a reader's with its own ``depth``).

    A reader asks for the durability the table gives: transient local where the
    writers offer it (it then gets their history), volatile otherwise (a
    transient-local reader would not match a volatile writer).
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    spec = TOPICS[topic]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or spec.depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                      else DurabilityPolicy.VOLATILE)


def qos_dict(topic: str) -> dict[str, Any]:
    """The offered QoS of a topic as rosbag2 records it (``offered_qos_profiles`` entry)."""
    spec = TOPICS[topic]
    return offered_qos(spec.depth, spec.transient_local)


def offered_qos(depth: int, transient_local: bool) -> dict[str, Any]:
    """A RELIABLE KEEP_LAST ``offered_qos_profiles`` entry as rosbag2 writes it."""
    infinite = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" duration, as rosbag2 prints it
    return {"history": "keep_last", "depth": int(depth), "reliability": "reliable",
            "durability": "transient_local" if transient_local else "volatile",
            "deadline": dict(infinite), "lifespan": dict(infinite), "liveliness": "automatic",
            "liveliness_lease_duration": dict(infinite), "avoid_ros_namespace_conventions": False}


# ---------------------------------------------------------------- small pieces
def stamp(t_ns: int) -> dict[str, int]:
    t = int(t_ns)
    return {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}


def header(t_ns: int) -> dict[str, Any]:
    return {"stamp": stamp(t_ns), "frame_id": FRAME}


def _rgba(hex_color: str, alpha: float) -> dict[str, float]:
    h = hex_color.lstrip("#")
    return {"r": int(h[0:2], 16) / 255, "g": int(h[2:4], 16) / 255, "b": int(h[4:6], 16) / 255, "a": float(alpha)}


def point(p: ArrayLike, layer: str = "text") -> dict[str, float]:
    """A ``geometry_msgs/Point`` of a projected point (1 to 3 coordinates; z = the layer in 2-D)."""
    v = np.asarray(p, dtype=float).ravel()
    return {"x": float(v[0]), "y": float(v[1]) if v.size > 1 else 0.0,
            "z": float(v[2]) if v.size > 2 else LAYERS[layer]}


def _marker(ns: str, mid: int, mtype: int, t_ns: int, *, points: Sequence[dict] = (),
            scale: Sequence[float] = (1, 1, 1),
            color: Mapping[str, float] | None = None, text: str = "", position: dict | None = None,
            action: int = ADD) -> dict[str, Any]:
    return {
        "header": header(t_ns), "ns": ns, "id": int(mid), "type": mtype, "action": action,
        "pose": {"position": position or {"x": 0.0, "y": 0.0, "z": 0.0},
                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "scale": {"x": float(scale[0]), "y": float(scale[1]), "z": float(scale[2])},
        "color": dict(color or {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}),
        "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False, "points": list(points), "colors": [],
        "texture_resource": "", "uv_coordinates": [], "text": text, "mesh_resource": "",
        "mesh_use_embedded_materials": False,  # texture and mesh_file: left at their defaults
    }


def _outline_points(shape: Shape, layer: str) -> tuple[int, list[dict]]:
    """``(marker type, points)`` of a shape's outline: a closed LINE_STRIP in 2-D, a LINE_LIST otherwise."""
    P = shape.points
    if P.shape[1] == 2 and shape.edges.shape[0] >= 3:
        loop = list(range(P.shape[0])) + [0]
        return LINE_STRIP, [point(P[i], layer) for i in loop]
    return LINE_LIST, [point(P[i], layer) for e in shape.edges for i in e]


def _fill_points(shape: Shape, layer: str) -> list[dict]:
    return [point(shape.points[i], layer) for t in shape.triangles for i in t]


def _width(scene: Scene) -> float:
    lo, hi = scene.bounds()
    return float(np.max(hi - lo)) if hi.size else 1.0


# ---------------------------------------------------------------- the scene
def scene_markers(scene: Scene, t_ns: int = 0, source: str = "") -> dict[str, Any]:
    """The ``visualization_msgs/MarkerArray`` of a scene (see the module docstring for the layout).

    Namespaces (and what ``text`` holds where the marker draws no text): the
    first marker is a DELETEALL whose text is ``source`` (a controller's
    ``ctl_<C>/``); ``outer``; ``obstacles`` (text = name); ``regions`` (text =
    ``name:proposition``, a filled TRIANGLE_LIST) and ``labels``;
    ``tubes/<i->j>/<sample>`` with ``id`` = the tube's index ``l``;
    ``nominal/<i->j>`` with ``id`` = the sample; ``plan`` (the plan, then the
    projection, as text).
    """
    w = _width(scene)
    line = 0.004 * w
    ms: list[dict] = [_marker("", 0, CUBE, t_ns, action=DELETEALL, text=source)]
    if scene.outer is not None:
        kind, pts = _outline_points(scene.outer, "outer")
        ms.append(_marker("outer", 0, kind, t_ns, points=pts, scale=(2 * line, 0, 0), text=scene.outer.name,
                          color={"r": 0.0, "g": 0.0, "b": 0.0, "a": 1.0}))
    for i, o in enumerate(scene.obstacles):
        if o.triangles.shape[0]:
            ms.append(_marker("obstacles", i, TRIANGLE_LIST, t_ns, points=_fill_points(o, "obstacle"), text=o.name,
                              color={"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0}))
        else:
            kind, pts = _outline_points(o, "obstacle")
            ms.append(_marker("obstacles", i, kind, t_ns, points=pts, scale=(3 * line, 0, 0), text=o.name,
                              color={"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0}))
    for i, r in enumerate(scene.regions):
        color = _rgba(REGION_COLORS[i % len(REGION_COLORS)], 0.45)
        if r.triangles.shape[0]:
            ms.append(_marker("regions", i, TRIANGLE_LIST, t_ns, points=_fill_points(r, "region"),
                              text=f"{r.name}:{r.label}", color=color))
        else:
            kind, pts = _outline_points(r, "region")
            ms.append(_marker("regions", i, kind, t_ns, points=pts, scale=(3 * line, 0, 0),
                              text=f"{r.name}:{r.label}", color=color))
        ms.append(_marker("labels", i, TEXT_VIEW_FACING, t_ns, scale=(0, 0, 0.03 * w), text=f"{r.name} ({r.label})",
                          position=point(r.centroid, "text"), color={"r": 0.0, "g": 0.0, "b": 0.0, "a": 1.0}))
    for s in scene.tubes:
        kind, pts = _outline_points(s, "tube")
        ms.append(_marker(f"tubes/{s.name}/{s.sample}", s.step, kind, t_ns, points=pts, scale=(line, 0, 0),
                          color={"r": 0.12, "g": 0.47, "b": 0.71, "a": 0.8}))
    for nom in scene.nominals:
        ms.append(_marker(f"nominal/{nom.name}", nom.sample, LINE_STRIP, t_ns,
                          points=[point(p, "nominal") for p in nom.points], scale=(0.5 * line, 0, 0),
                          color={"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.6}))
    lo, hi = scene.bounds()
    corner = np.array([lo[0], hi[1] + 0.05 * w] + ([hi[2]] if scene.dim > 2 else []), dtype=float) \
        if scene.dim > 1 else np.array([lo[0]])
    ms.append(_marker("plan", 0, TEXT_VIEW_FACING, t_ns, scale=(0, 0, 0.03 * w),
                      text=f"{scene.plan_text}\nprojection: {','.join(scene.axis_names)}",
                      position=point(corner, "text"), color={"r": 0.0, "g": 0.0, "b": 0.0, "a": 1.0}))
    return {"markers": ms}


_TUBE_NS = re.compile(r"^tubes/(.+)/(\d+)$")


def scene_from_markers(msg: Any) -> Scene | None:
    """The :class:`Scene` a ``MarkerArray`` of :func:`scene_markers` describes (None without a plan marker).

    Shapes are recovered from the marker points as the hull of the distinct
    points (which :func:`scene_markers` took from the shapes' vertices).
    """
    markers = list(getattr(msg, "markers", ()) or ())
    plan = next((m for m in markers if m.ns == "plan"), None)
    if plan is None:
        return None
    text = str(plan.text)
    proj = re.search(r"projection: (\S+)\s*$", text)
    names = proj.group(1).split(",") if proj else ["x1", "x2"]
    n_hint = max(int(a[1:]) for a in names)
    axes = parse_projection(",".join(names), n_hint)
    d = len(axes)

    def pts(m: Any) -> np.ndarray:
        P = np.array([[p.x, p.y, p.z] for p in m.points], dtype=float)[:, :d] if len(m.points) else np.zeros((0, d))
        return np.unique(P, axis=0)

    def shape(kind: str, name: str, m: Any, **kw: Any) -> Shape:
        p, tri, edges = hull_outline(pts(m))
        return Shape(kind, name, p, tri, edges, **kw)

    outer = None
    obstacles, regions, tubes, nominals = [], [], [], []
    steps: dict[tuple[str, int], list[int]] = {}
    for m in markers:
        if m.action == DELETEALL:
            continue
        if m.ns == "outer":
            outer = shape("outer", str(m.text) or "outer", m)
        elif m.ns == "obstacles":
            obstacles.append((m.id, shape("obstacle", str(m.text), m)))
        elif m.ns == "regions":
            name, _, label = str(m.text).partition(":")
            regions.append((m.id, shape("region", name, m, label=label)))
        elif m.ns.startswith("nominal/"):
            P = np.array([[p.x, p.y, p.z] for p in m.points], dtype=float)[:, :d]
            nominals.append(Nominal(m.ns[len("nominal/"):], int(m.id), P))
        else:
            match = _TUBE_NS.match(str(m.ns))
            if match:
                name, sample = match.group(1), int(match.group(2))
                tubes.append(shape("tube", name, m, sample=sample, step=int(m.id)))
                steps.setdefault((name, sample), []).append(int(m.id))
    plan_line = text.splitlines()[0] if text else ""
    return Scene(FRAME, axes, outer, tuple(s for _, s in sorted(obstacles, key=lambda t: t[0])),
                 tuple(s for _, s in sorted(regions, key=lambda t: t[0])), tuple(tubes), tuple(nominals), plan_line,
                 {k: tuple(v) for k, v in steps.items()})


# ---------------------------------------------------------------- the run
def trajectory_marker(chunk: int, points: ArrayLike, t_ns: int, width: float = 0.02, tag: str = "") -> dict[str, Any]:
    """One chunk of the true trajectory: a LINE_STRIP of projected states (the chunk's steps, its ends shared).

    ``tag`` (the text) is the plant's run binding, ``run_<R>/plant_<P>/``.
    """
    P = np.atleast_2d(np.asarray(points, dtype=float))
    return _marker("trajectory", chunk, LINE_STRIP, t_ns, points=[point(p, "trajectory") for p in P],
                   scale=(width, 0, 0), color={"r": 0.12, "g": 0.47, "b": 0.71, "a": 1.0}, text=tag)


def path_msg(points: ArrayLike, period_ns: int, t_ns: int | None = None) -> dict[str, Any]:
    """``nav_msgs/Path`` with one pose per step ``x_0 .. x_k`` (pose ``k`` stamped ``k h``)."""
    P = np.atleast_2d(np.asarray(points, dtype=float))
    last = (P.shape[0] - 1) * int(period_ns)
    ident = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    poses = [{"header": header(k * int(period_ns)), "pose": {"position": point(p, "trajectory"), "orientation": ident}}
             for k, p in enumerate(P)]
    return {"header": header(last if t_ns is None else t_ns), "poses": poses}


def transmission_marker(index: int, k: int, x: ArrayLike, t_ns: int, size: float = 0.12,
                        tag: str = "") -> dict[str, Any]:
    """A SPHERE at the projected ``x_k`` of one state message (``index``: its number, resends included).

    Its text is ``<tag>k=<k>`` (``tag``: the plant's run binding).
    """
    return _marker("transmissions", index, SPHERE, t_ns, scale=(size, size, size), text=f"{tag}k={int(k)}",
                   position=point(x, "transmission"), color={"r": 0.89, "g": 0.10, "b": 0.11, "a": 1.0})


def tube_marker(shape: Shape, t_ns: int, width: float = 0.03, tag: str = "") -> dict[str, Any]:
    """The current tube ``X*_k`` (id 0, replaced by each new one); text = ``<tag><its label>``."""
    kind, pts = _outline_points(shape, "current_tube")
    return _marker("current_tube", 0, kind, t_ns, points=pts, scale=(width, 0, 0), text=tag + shape.name,
                   color={"r": 1.0, "g": 0.5, "b": 0.0, "a": 1.0})


def position_msg(x: ArrayLike, t_ns: int) -> dict[str, Any]:
    """``geometry_msgs/PointStamped`` of the projected true state (plot x(t) from ``point.x`` ...)."""
    v = np.asarray(x, dtype=float).ravel()
    return {"header": header(t_ns), "point": {"x": float(v[0]), "y": float(v[1]) if v.size > 1 else 0.0,
                                              "z": float(v[2]) if v.size > 2 else 0.0}}


def metrics_msg(t_ns: int, values: Mapping[str, float]) -> dict[str, Any]:
    """``sensor_msgs/JointState`` used as a named vector with a header: ``name`` = keys, ``position`` = values."""
    return {"header": header(t_ns), "name": [str(k) for k in values],
            "position": [float(v) for v in values.values()], "velocity": [], "effort": []}


# ---------------------------------------------------------------- diagnostics
def _count(counters: Mapping[str, Any], key: str) -> int:
    v = counters.get(key, 0)
    if isinstance(v, Mapping):
        return int(sum(int(x) for x in v.values()))
    try:
        return int(v)
    except (TypeError, ValueError):
        return 0


def diagnostic_statuses(node: str, counters: Mapping[str, Any], hardware_id: str = "", phase: str = "",
                        extra: Iterable[tuple[str, int, str]] = ()) -> list[dict[str, Any]]:
    """The ``diagnostic_msgs/DiagnosticStatus`` entries of a node, named ``ncs_ltl/<node>: <what>``.

    ``node`` is the node's name, with its namespace when it has one
    (``robot1/plant``), so that systems side by side stay apart on the one
    ``/diagnostics``. Levels, from the node's counters (keys absent count as 0):

    - ``run``: ``phase`` as its message (only when a phase is given), ERROR
      when it starts with ``failed`` (the plant gave up), else OK;
    - ``tube``: ERROR when ``outside_tube`` > 0 (a state left its tube: the
      guarantee no longer holds), else OK;
    - ``timing``: WARN when ``late_steps`` > 0 (steps ran without their packet,
      not certified), else OK;
    - ``link``: WARN when ``resends`` or ``timeouts`` > 0 (a lossy or slow link), else OK;
    - ``messages``: WARN when any ``rejected`` (a dict reason -> count) > 0, else OK;
    - ``sources``: WARN when ``foreign`` (a dict source -> count) > 0: someone
      else speaks on the run's topics, refused;
    - then ``extra``, ``(what, level, message)`` each (the recorder's bag).

    Only the statuses whose counters the node keeps are reported (a plant
    has all of them, a controller ``tube`` and ``messages``). Every counter goes
    into ``values`` as a key-value (JSON for structures).
    """
    values = [{"key": str(k), "value": v if isinstance(v, str) else json.dumps(v, default=str)}
              for k, v in counters.items()]
    out: list[dict[str, Any]] = []

    def status(what: str, level: int, message: str) -> None:
        out.append({"level": level, "name": f"ncs_ltl/{node}: {what}", "message": message,
                    "hardware_id": hardware_id, "values": values})

    if phase:
        status("run", ERROR if phase.startswith("failed") else OK, phase)
    if "outside_tube" in counters:
        n = _count(counters, "outside_tube")
        status("tube", ERROR if n else OK, f"{n} states outside their tube" if n else "every state in its tube")
    if "late_steps" in counters:
        n = _count(counters, "late_steps")
        status("timing", WARN if n else OK, f"{n} steps without their packet: not certified" if n else "on time")
    if "resends" in counters or "timeouts" in counters:
        r, t = _count(counters, "resends"), _count(counters, "timeouts")
        status("link", WARN if r or t else OK, f"{r} resends, {t} timeouts" if r or t else "no resends")
    if "rejected" in counters:
        rej = counters.get("rejected") or {}
        n = _count(counters, "rejected")
        bad = ", ".join(f"{v} {k}" for k, v in dict(rej).items() if v) if isinstance(rej, Mapping) else str(n)
        status("messages", WARN if n else OK, f"{n} rejected ({bad})" if n else "no rejections")
    if "foreign" in counters:
        n = _count(counters, "foreign")
        sources = len(counters["foreign"]) if isinstance(counters["foreign"], Mapping) else 0
        status("sources", WARN if n else OK, f"{n} foreign messages refused ({sources} sources)" if n
               else "no foreign messages")
    for what, level, message in extra:
        status(what, level, message)
    if not out:
        status("run", OK, "running")
    return out


def diagnostics_msg(t_ns: int, statuses: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """``diagnostic_msgs/DiagnosticArray`` of some statuses (:func:`diagnostic_statuses`)."""
    return {"header": header(t_ns), "status": [dict(s) for s in statuses]}


# ---------------------------------------------------------------- to rclpy, to CDR
_SEQ = re.compile(r"^sequence<([\w]+)/([\w]+)(?:, \d+)?>$|^([\w]+)/([\w]+)\[\d+\]$")


def _message_class(type_name: str) -> type:
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise NcsLtlError(f"{type_name}: message type not available (is ROS 2 installed?)") from None


_FIELDS: dict[type, dict[str, tuple[str, type | None]]] = {}


def _fields(cls: type) -> dict[str, tuple[str, type | None]]:
    """Field name -> (kind, element class) of an rclpy message class, cached.

    The kind is ``msg``, ``seq``, ``octet``, ``bytes`` or ``plain``.
    """
    out = _FIELDS.get(cls)
    if out is None:
        out = {}
        for key, ftype in cls.get_fields_and_field_types().items():
            match = _SEQ.match(ftype)
            if match:
                pkg, name = (match.group(1), match.group(2)) if match.group(1) else (match.group(3), match.group(4))
                out[key] = ("seq", _message_class(f"{pkg}/msg/{name}"))
            elif "/" in ftype and not ftype.startswith("sequence<"):
                out[key] = ("msg", None)
            elif ftype == "octet":
                out[key] = ("octet", None)
            elif ftype.startswith("sequence<uint8"):
                out[key] = ("bytes", None)
            else:
                out[key] = ("plain", None)
        _FIELDS[cls] = out
    return out


def _fill(msg: Any, data: Mapping[str, Any]) -> Any:
    fields = _fields(type(msg))
    for key, value in data.items():
        kind, elem = fields[key]
        if kind == "msg":
            _fill(getattr(msg, key), value)
        elif kind == "seq":
            setattr(msg, key, [_fill(elem(), v) for v in value])  # type: ignore[misc]
        elif kind == "octet" and isinstance(value, int):
            setattr(msg, key, bytes([value]))
        elif kind == "bytes" and isinstance(value, (bytes, bytearray)):
            setattr(msg, key, list(value))
        else:
            setattr(msg, key, value)
    return msg


def to_msg(type_name: str, data: Mapping[str, Any]) -> Any:
    """The rclpy message of a dict built here (needs the ``*_msgs`` packages; no node, no context)."""
    return _fill(_message_class(type_name)(), data)


_ENCODERS: dict[str, Any] = {}


def encode(type_name: str, data: Mapping[str, Any]) -> bytes:
    """CDR bytes of a dict built here, with the type's ``ros2msg`` schema (the bytes a bag stores)."""
    enc = _ENCODERS.get(type_name)
    if enc is None:
        from mcap_ros2._dynamic import serialize_dynamic

        from .bag import message_definition

        enc = serialize_dynamic(type_name, message_definition(type_name))[type_name]
        _ENCODERS[type_name] = enc
    return enc(data)


# ---------------------------------------------------------------- reading a bag
@dataclass(frozen=True, eq=False)
class VizRecord:
    """What a bag holds of the visualisation topics (:func:`load_viz`).

    Attributes
    ----------
    scene : Scene or None
        From the last ``ncs/scene`` message of the run's controller (None in a bag recorded
        before the scene was published, or with the visualisation off).
    path : ndarray (N + 1, d) or None
        From the last ``ncs/path`` message.
    trajectory : ndarray or None
        The ``ncs/trajectory`` chunks of the run's plant joined (their shared ends once).
    transmissions : list of (index, k, point)
        The ``ncs/transmissions`` markers of the run's plant in bag order.
    topics : dict
        Relative topic -> the resolved name found in the bag.
    foreign : dict
        Relative topic -> markers set apart as another plant's or controller's (their binding).
    """

    scene: Scene | None
    path: np.ndarray | None
    trajectory: np.ndarray | None
    transmissions: list[tuple[int, int, np.ndarray]] = field(default_factory=list)
    topics: dict[str, str] = field(default_factory=dict)
    foreign: dict[str, int] = field(default_factory=dict)


def find_topic(topics: Iterable[str], relative: str) -> str | None:
    """The resolved name of a relative topic in a bag (``/ncs/scene`` or ``/<ns>/ncs/scene``)."""
    if relative.startswith("/"):
        return relative if relative in topics else None
    found = sorted(t for t in topics if t == "/" + relative or t.endswith("/" + relative))
    return found[0] if found else None


_PLANT_TAG = re.compile(r"^run_([0-9a-f]{16})/plant_([0-9a-f]{16})/")
_CTL_TAG = re.compile(r"^ctl_([0-9a-f]{16})/")


def _own(text: str, pattern: re.Pattern, group: int, instances: set[str] | None) -> tuple[bool, str]:
    """Whether a marker's text binds it to one of ``instances``, and the rest of the text.

    No instances given (or none known: an offline stream's bag): every marker is
    taken. Given: only those bound to one of them, so that a stranger on the
    run's topics (bound to another instance, or unbound) cannot draw into the
    run's figure.
    """
    m = pattern.match(str(text))
    if m is None:
        return not instances, str(text)
    return not instances or m.group(group) in instances, str(text)[m.end():]


def load_viz(bag: Any, plants: Iterable[str] | None = None, controllers: Iterable[str] | None = None) -> VizRecord:
    """Read the visualisation topics of a :class:`ncs_ltl.ros.bag.Bag`.

    With ``plants`` and ``controllers`` (the run's instances, from
    :func:`ncs_ltl.ros.bag.load_run`) the markers bound to another plant or
    controller, and unbound ones, are set apart (counted in
    :attr:`VizRecord.foreign`); without (or an offline stream's bag, which
    knows no instances) every marker is taken. ``nav_msgs/Path`` has no field
    for a binding: with instances, the last path is taken only if it is what
    the run's plant drew in its bound trajectory chunks.
    """
    recorded = bag.metadata.get("ncs_ltl.topics", {}) if hasattr(bag, "metadata") else {}
    resolved = {}
    for rel in TOPICS:
        t = recorded.get(rel) if recorded.get(rel) in bag.topics else find_topic(bag.topics, rel)
        if t is not None:
            resolved[rel] = t
    plant_set = {p for p in plants if p} if plants is not None else None
    ctl_set = {c for c in controllers if c} if controllers is not None else None
    foreign: dict[str, int] = {}

    def apart(topic: str) -> None:
        foreign[topic] = foreign.get(topic, 0) + 1

    def decoded(rel: str) -> list[Any]:
        """The messages of a topic; undecodable ones (raw bytes someone published) set apart, not fatal."""
        msgs = bag.decoded(resolved[rel], skip_bad=True)
        for _ in range(sum(m is None for m in msgs)):
            apart(rel)
        return [m for m in msgs if m is not None]

    scene = None
    if TOPIC_SCENE in resolved:
        for msg in reversed(decoded(TOPIC_SCENE)):
            first = msg.markers[0] if len(msg.markers) else None
            bound = first is not None and first.action == DELETEALL
            if not _own(first.text if bound else "", _CTL_TAG, 1, ctl_set)[0]:
                apart(TOPIC_SCENE)
                continue
            try:
                scene = scene_from_markers(msg)
            except Exception:  # noqa: BLE001 - markers that are not a scene (too few points for a hull...)
                scene = None
            if scene is not None:
                break
            apart(TOPIC_SCENE)
    d = scene.dim if scene is not None else 2
    trajectory = None
    if TOPIC_TRAJECTORY in resolved:
        chunks = {}
        for m in decoded(TOPIC_TRAJECTORY):
            if m.ns != "trajectory":
                continue
            if not _own(m.text, _PLANT_TAG, 2, plant_set)[0]:
                apart(TOPIC_TRAJECTORY)
                continue
            chunks[int(m.id)] = np.array([[p.x, p.y, p.z] for p in m.points], dtype=float).reshape(-1, 3)[:, :d]
        if chunks:
            parts = [chunks[c] if i == 0 else chunks[c][1:] for i, c in enumerate(sorted(chunks))]
            trajectory = np.vstack(parts)
    path = None
    if TOPIC_PATH in resolved:
        for msg in reversed(decoded(TOPIC_PATH)):  # the last, or with instances the last the plant's chunks confirm
            path = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses],
                            dtype=float).reshape(-1, 3)[:, :d]
            if not plant_set or trajectory is None or (
                    path.shape == trajectory.shape and np.allclose(path, trajectory, rtol=0, atol=1e-9)):
                break
            apart(TOPIC_PATH)  # unbound, and not what the run's plant drew in its (bound) chunks: someone else's
            path = None
    tx: list[tuple[int, int, np.ndarray]] = []
    if TOPIC_TRANSMISSIONS in resolved:
        # A MarkerArray per chunk; a Marker per message in bags recorded before.
        for m in (mk for msg in decoded(TOPIC_TRANSMISSIONS) for mk in getattr(msg, "markers", [msg])):
            if getattr(m, "ns", None) != "transmissions" or m.action != ADD:
                continue
            mine, rest = _own(m.text, _PLANT_TAG, 2, plant_set)
            if not mine:
                apart(TOPIC_TRANSMISSIONS)
                continue
            k = re.fullmatch(r"k=(\d+)", rest)
            pos = m.pose.position
            tx.append((int(m.id), int(k.group(1)) if k else -1, np.array([pos.x, pos.y, pos.z])[:d]))
    return VizRecord(scene, path, trajectory, tx, resolved, foreign)


# ---------------------------------------------------------------- the run, step by step
TYPE_STATE = "sensor_msgs/msg/JointState"
TYPE_PACKET = "trajectory_msgs/msg/JointTrajectory"


def joint_state_msg(t_ns: int, names: Sequence[str], position: ArrayLike, effort: ArrayLike = ()) -> dict[str, Any]:
    """``sensor_msgs/JointState``: the layout of the run's state and ground-truth messages (frame ``map``)."""
    return {"header": header(t_ns), "name": list(names), "position": [float(v) for v in np.ravel(position)],
            "velocity": [], "effort": [float(v) for v in np.ravel(effort)]}


def packet_msg(t_ns: int, names: Sequence[str], inputs: ArrayLike, period_ns: int) -> dict[str, Any]:
    """``trajectory_msgs/JointTrajectory``: a point per step, ``effort`` = the input, ``time_from_start`` = ``l h``."""
    U = np.atleast_2d(np.asarray(inputs, dtype=float))
    points = [{"positions": [], "velocities": [], "accelerations": [], "effort": [float(v) for v in u],
               "time_from_start": {"sec": (l * period_ns) // 1_000_000_000, "nanosec": (l * period_ns) % 1_000_000_000}}
              for l, u in enumerate(U)]
    return {"header": header(t_ns), "joint_names": list(names), "points": points}


Event = tuple[str, str, bytes]


# ---------------------------------------------------------------- CDR templates
def _sentinel_doubles(count: int, first: int = 0) -> tuple[float, ...]:
    """Distinct doubles near 1e300 (bit patterns 0x7E5A...), which no field of a drawn message holds."""
    return tuple(struct.unpack("<d", struct.pack("<Q", 0x7E5A_0000_0000_0000 + first + i))[0] for i in range(count))


_S_SEC, _S_NSEC, _S_ID = 0x5A5A_0A01, 0x1A5A_0A02, 0x5A5A_0A03  # int32 / uint32 sentinels (nanosec < 1e9)
_TEXT_SENTINEL = b"\x7f"
_CDR_LE = b"\x00\x01\x00\x00"  # the encapsulation header of little-endian plain CDR, as mcap_ros2 writes it


class CdrTemplate:
    """The CDR bytes of one message layout, encoded once by mcap_ros2, fixed-size fields then written in place.

    Why by hand: a plant publishes some of these messages every step, and the
    generic ways cost 100 to 400 us each (mcap_ros2's encoder is pure Python;
    rclpy converts a Marker field by field, about 40 us even for a reused
    object), where writing a few fields into a copy of the bytes costs 2 or 3.
    The layout (alignment, padding, lengths) stays the library's: the template
    is mcap_ros2's encoding of a message whose patched fields hold sentinel
    values, and each field's offset is where its sentinel's bytes occur, exactly
    once (anything else is refused). So a field of variable size (a string, a
    sequence) can be patched only at the size it had in the template: a text of
    another length, or another number of points, needs a template of its own.

    Parameters
    ----------
    type_name : str
    data : mapping
        The message as a dict (the builders of this module), the sentinels in place.
    fields : mapping
        Name -> ``(struct format, sentinel)``: ``("iI", (sec, nanosec))`` for a stamp,
        ``("3d", (x, y, z))`` for a point, ``("5s", _TEXT_SENTINEL * 5)`` for a 5-byte text.
    raw : bytes, optional
        The encoded bytes to patch, when they are not ``encode(type_name, data)`` (an
        element of a sequence: :meth:`RunEvents.transmissions_bytes`).
    """

    __slots__ = ("raw", "fields")

    def __init__(self, type_name: str, data: Mapping[str, Any], fields: Mapping[str, tuple[str, Any]],
                 raw: bytes | None = None) -> None:
        self.raw = encode(type_name, data) if raw is None else raw
        self.fields: dict[str, tuple[struct.Struct, int]] = {}
        for name, (fmt, sentinel) in fields.items():
            st = struct.Struct("<" + fmt)
            pattern = st.pack(*sentinel) if isinstance(sentinel, tuple) else st.pack(sentinel)
            if self.raw.count(pattern) != 1:
                raise NcsLtlError(f"{type_name}: field {name!r} is not found once in the template's bytes")
            self.fields[name] = (st, self.raw.index(pattern))

    def render(self, **values: Any) -> bytes:
        """The message with these field values (each given as its format packs it: a tuple for several)."""
        buf = bytearray(self.raw)
        for name, v in values.items():
            st, off = self.fields[name]
            if isinstance(v, tuple):
                st.pack_into(buf, off, *v)
            else:
                st.pack_into(buf, off, v)
        return bytes(buf)


def _stamp_fields(data: dict[str, Any]) -> dict[str, tuple[str, Any]]:
    """Put the stamp sentinel into ``data['header']`` and return its template field."""
    data["header"]["stamp"] = {"sec": _S_SEC, "nanosec": _S_NSEC}
    return {"stamp": ("iI", (_S_SEC, _S_NSEC))}


def _points_fields(data: dict[str, Any], q: int) -> dict[str, tuple[str, Any]]:
    """Put ``q`` sentinel points into ``data['points']`` and return their template field."""
    s = _sentinel_doubles(3 * q)
    data["points"] = [{"x": s[3 * i], "y": s[3 * i + 1], "z": s[3 * i + 2]} for i in range(q)]
    return {"points": (f"{3 * q}d", s)}


def _text_fields(data: dict[str, Any], size: int) -> dict[str, tuple[str, Any]]:
    """Put a sentinel text of ``size`` bytes into ``data['text']`` and return its template field."""
    data["text"] = (_TEXT_SENTINEL * size).decode()
    return {"text": (f"{size}s", _TEXT_SENTINEL * size)}


def _split(t_ns: int) -> tuple[int, int]:
    return divmod(int(t_ns), 1_000_000_000)


def _xyz(d: Mapping[str, float]) -> tuple[float, float, float]:
    return d["x"], d["y"], d["z"]


class RunEvents:
    """The visualisation messages of a run, as the plant publishes them (the offline stream does the same).

    Each method returns the ``(topic, type, CDR bytes)`` to publish now, so that
    a node and an offline stream emit the same messages at the same steps (the
    module docstring's table says when each topic is published):

    - :meth:`step` at every step ``k`` with the true ``x_k``: ``ncs/position``;
      every ``chunk`` steps (and at the last step) the trajectory chunk, the
      transmission markers since the last chunk and, if it changed, the current
      tube; at the last step the whole ``ncs/path``;
    - :meth:`transmission` with every state message: its marker, which goes out
      with the next chunk (one ``ncs/transmissions`` array per chunk);
    - :meth:`packet` with every accepted packet: ``ncs/metrics``;
    - :meth:`diagnostics` about once a second: ``/diagnostics``.

    The bytes are those :func:`encode` gives for the builders' dicts (the tests
    check it), made from :class:`CdrTemplate` s: a step costs a few
    microseconds. :attr:`sent` counts the messages per topic.

    Parameters
    ----------
    axes : sequence of int
        The projection (:func:`ncs_ltl.scene.parse_projection`).
    period_ns : int
        The step period ``h`` in ns (stamps are ``k h``).
    tracker : TubeTracker, optional
        Gives the current tube and the margin (no tube, margin NaN, without it).
    chunk : int
        Steps per trajectory chunk.
    path_period : int
        Also publish the whole path every ``path_period`` steps (0: at the last step only; each
        such message is O(k) bytes).
    tag : str
        The run binding that starts the markers' text (``run_<R>/plant_<P>/``; '' offline).
    history : array (K, n), optional
        The true states ``x_0 .. x_{K-1}`` of a run resumed at ``K`` (the path and
        the chunks then cover the whole run); the first :meth:`step` is ``K``.
    transmissions : int
        State messages sent before (a resumed run): the first marker's id.
    """

    def __init__(self, axes: Sequence[int], period_ns: int, tracker: Any = None, *, chunk: int = TRAJECTORY_CHUNK,
                 path_period: int = 0, tag: str = "", history: ArrayLike | None = None,
                 transmissions: int = 0) -> None:
        if chunk < 1:
            raise NcsLtlError(f"trajectory chunk: must be at least 1 step, got {chunk}")
        self.axes = list(axes)
        self.period_ns = int(period_ns)
        self.tracker = tracker
        self.chunk = int(chunk)
        self.path_period = int(path_period)
        self.tag = str(tag)
        self.points: list[np.ndarray] = []
        if history is not None and len(history):
            H = np.atleast_2d(np.asarray(history, dtype=float))
            self.points = [row[self.axes] for row in H]
        self.n_transmissions = int(transmissions)
        self._tube_sent: int | None = None
        self._tube_now: Any = None
        self.margin = float("nan")
        self.sent: dict[str, int] = {}
        self._templates: dict[tuple, CdrTemplate] = {}
        self.ended = False  # the last step's chunk and path were given
        self._tx_pending: list[tuple[int, int, np.ndarray, int]] = []  # markers for the next ncs/transmissions

    def _t(self, k: int) -> int:
        return int(k) * self.period_ns

    def _count(self, out: list[Event]) -> list[Event]:
        for topic, _, _ in out:
            self.sent[topic] = self.sent.get(topic, 0) + 1
        return out

    # ------------------------------------------------------------ templates
    def _template(self, key: tuple, make: Any) -> CdrTemplate:
        tpl = self._templates.get(key)
        if tpl is None:
            tpl = self._templates[key] = make()
        return tpl

    def position_bytes(self, p: np.ndarray, t_ns: int) -> bytes:
        def make() -> CdrTemplate:
            s = _sentinel_doubles(3)
            data = position_msg([0.0], 0)
            data["point"] = {"x": s[0], "y": s[1], "z": s[2]}
            return CdrTemplate(TYPE_POINT, data, {**_stamp_fields(data), "point": ("3d", s)})

        return self._template(("position",), make).render(stamp=_split(t_ns), point=_xyz(position_msg(p, 0)["point"]))

    def transmission_bytes(self, index: int, k: int, p: np.ndarray, t_ns: int, offset: int = 0) -> bytes:
        """One transmission marker's CDR body, for a payload offset ``offset`` (mod 8: 0 or 4).

        CDR aligns each field on the offset from the start of the payload (after the 4-byte
        encapsulation header), and a Marker's widest fields are doubles: so its bytes depend only
        on where it starts, mod 8, and an element of a MarkerArray starting at ``4 mod 8`` is the
        body of a one-marker array, one at ``0 mod 8`` the body of a Marker alone.
        """
        text = f"{self.tag}k={int(k)}".encode()
        at4 = offset % 8 == 4

        def make() -> CdrTemplate:
            s = _sentinel_doubles(3)
            data = transmission_marker(_S_ID, 0, [0.0, 0.0], 0)
            data["pose"]["position"] = {"x": s[0], "y": s[1], "z": s[2]}
            fields = {**_stamp_fields(data), "id": ("i", _S_ID), "position": ("3d", s), **_text_fields(data, len(text))}
            raw = encode(TYPE_MARKER_ARRAY, {"markers": [data]})[8:] if at4 else encode(TYPE_MARKER, data)[4:]
            return CdrTemplate(TYPE_MARKER, data, fields, raw=raw)

        return self._template(("transmission", len(text), at4), make).render(
            stamp=_split(t_ns), id=int(index), position=_xyz(point(p, "transmission")), text=text)

    def transmissions_bytes(self, batch: Sequence[tuple[int, int, np.ndarray, int]]) -> bytes:
        """The MarkerArray of the transmission markers ``(index, k, projected x_k, t_ns)``, in order."""
        out = bytearray(_CDR_LE)
        out += struct.pack("<I", len(batch))
        for index, k, p, t_ns in batch:
            out += b"\x00" * (-len(out) % 4)  # each Marker starts 4-aligned (its first field is an int32)
            out += self.transmission_bytes(index, k, p, t_ns, offset=len(out) - len(_CDR_LE))
        return bytes(out)

    def trajectory_bytes(self, chunk: int, P: np.ndarray, t_ns: int) -> bytes:
        q = P.shape[0]

        def make() -> CdrTemplate:
            data = trajectory_marker(_S_ID, np.zeros((q, 2)), 0, tag=self.tag)
            return CdrTemplate(TYPE_MARKER, data, {**_stamp_fields(data), "id": ("i", _S_ID),
                                                   **_points_fields(data, q)})

        coords = tuple(v for row in P for v in _xyz(point(row, "trajectory")))
        return self._template(("trajectory", q), make).render(stamp=_split(t_ns), id=int(chunk), points=coords)

    def tube_bytes(self, slot: Any, t_ns: int) -> bytes:
        """The current tube's marker, from a template per outline size and text length (points written in place).

        A tube per chunk: encoding each anew cost about 0.7 ms (mcap_ros2's encoder), most of the view's
        per-step cost in a lockstep run.
        """
        shape = self.tracker.shape(slot)
        kind, pts = _outline_points(shape, "current_tube")
        text = (self.tag + shape.name).encode()
        q = len(pts)

        def make() -> CdrTemplate:
            data = tube_marker(shape, 0, tag=self.tag)
            return CdrTemplate(TYPE_MARKER, data, {**_stamp_fields(data), **_points_fields(data, q),
                                                   **_text_fields(data, len(text))})

        coords = tuple(v for d in pts for v in _xyz(d))
        return self._template(("tube", kind, q, len(text)), make).render(stamp=_split(t_ns), points=coords,
                                                                         text=text)

    def metrics_bytes(self, values: Mapping[str, float], t_ns: int) -> bytes:
        names = tuple(str(k) for k in values)

        def make() -> CdrTemplate:
            s = _sentinel_doubles(len(names))
            data = metrics_msg(0, dict(zip(names, s)))
            return CdrTemplate(TYPE_JOINT_STATE, data, {**_stamp_fields(data), "values": (f"{len(names)}d", s)})

        return self._template(("metrics", names), make).render(
            stamp=_split(t_ns), values=tuple(float(v) for v in values.values()))

    def warm_up(self, x: ArrayLike, k: int = 0) -> None:
        """Pay the first-use costs before the run: every encoder, template and the first tube's shape.

        mcap_ros2 parses a type's definition the first time it encodes it, scipy's hull is imported with the
        first tube, and each template is encoded once: about 100 ms in all, which would otherwise fall on the
        run's first steps (measured on the lockstep run: the view's per-step work cost 4 times its steady
        cost). Nothing is emitted or counted; ``x`` is the state at step ``k`` (for the first tube).
        """
        xv = np.asarray(x, dtype=float)
        p = xv[self.axes]
        self.position_bytes(p, 0)
        self.metrics_bytes(dict.fromkeys(METRICS, 0.0), 0)
        self.trajectory_bytes(0, np.zeros((self.chunk + 1, len(self.axes))), 0)
        self.transmissions_bytes([(self.n_transmissions, k, p, 0)])
        encode(TYPE_PATH, path_msg(np.zeros((2, len(self.axes))), self.period_ns, 0))
        if self.tracker is not None:
            self.tube_bytes(self.tracker.at(k, xv)[0], 0)

    # ------------------------------------------------------------ the events
    def _tube(self, k: int) -> list[Event]:
        slot = self._tube_now
        if slot is None or id(slot) == self._tube_sent:
            return []
        self._tube_sent = id(slot)
        return [(TOPIC_TUBE, TYPE_MARKER, self.tube_bytes(slot, self._t(k)))]

    def step(self, k: int, x: ArrayLike, *, last: bool = False) -> list[Event]:
        """Messages of step ``k`` (call once per step, ``k = 0, 1, ...``)."""
        xv = np.asarray(x, dtype=float)
        if k != len(self.points):
            raise NcsLtlError(f"run view: step {k} after {len(self.points) - 1} (steps come once each, in order)")
        p = xv[self.axes]
        self.points.append(p)
        if self.tracker is not None:
            self._tube_now, self.margin, _ = self.tracker.at(k, xv)
        else:  # no plan to draw (or a plan it cannot follow): no current tube, rather than a stale one
            self._tube_now, self.margin = None, float("nan")
        t = self._t(k)
        out: list[Event] = [(TOPIC_POSITION, TYPE_POINT, self.position_bytes(p, t))]
        out += self._chunk_and_path(k, last)
        return self._count(out)

    def _chunk_and_path(self, k: int, last: bool) -> list[Event]:
        t = self._t(k)
        out: list[Event] = []
        if (k > 0 and k % self.chunk == 0) or (last and k % self.chunk):
            first = (k - 1) // self.chunk * self.chunk
            out.append((TOPIC_TRAJECTORY, TYPE_MARKER,
                        self.trajectory_bytes(first // self.chunk, np.vstack(self.points[first:k + 1]), t)))
        if k % self.chunk == 0 or last:
            out += self._transmissions()
            out += self._tube(k)
        if last or (self.path_period and k > 0 and k % self.path_period == 0):
            out.append((TOPIC_PATH, TYPE_PATH, encode(TYPE_PATH, path_msg(np.vstack(self.points), self.period_ns, t))))
        self.ended = self.ended or last
        return out

    def finish(self, k: int) -> list[Event]:
        """The last chunk and the path so far, at the end of a run that stopped before its last step.

        As :meth:`step` gives them at a last step (a plant that gave up); nothing
        when that step was already ``last``.
        """
        if self.ended or not self.points:
            return self._count(self._transmissions())
        return self._count(self._chunk_and_path(len(self.points) - 1, True))

    def _transmissions(self) -> list[Event]:
        batch, self._tx_pending = self._tx_pending, []
        return [(TOPIC_TRANSMISSIONS, TYPE_MARKER_ARRAY, self.transmissions_bytes(batch))] if batch else []

    def transmission(self, k: int, x: ArrayLike) -> list[Event]:
        """Note the marker of one state message (after :meth:`step` of the same ``k``).

        It goes out with the next chunk, in one ``ncs/transmissions`` array with
        the others of the chunk; at once after the last step.
        """
        p = np.asarray(x, dtype=float)[self.axes]
        self._tx_pending.append((self.n_transmissions, int(k), p, self._t(k)))
        self.n_transmissions += 1
        return self._count(self._transmissions()) if self.ended else []

    def packet(self, k: int, values: Mapping[str, float]) -> list[Event]:
        """``ncs/metrics`` of an accepted packet (values keyed as :data:`METRICS`)."""
        return self._count([(TOPIC_METRICS, TYPE_JOINT_STATE, self.metrics_bytes(values, self._t(k)))])

    def diagnostics(self, k: int, statuses: Iterable[Mapping[str, Any]]) -> list[Event]:
        return [(TOPIC_DIAGNOSTICS, TYPE_DIAGNOSTICS, encode(TYPE_DIAGNOSTICS, diagnostics_msg(self._t(k), statuses)))]


# ---------------------------------------------------------------- for the nodes
def publisher(node: Any, topic: str) -> Any:
    """An rclpy publisher of a topic of :data:`TOPICS`, with its QoS (it publishes CDR bytes or messages).

    Without rclpy's default event handlers (a warning on a subscriber with incompatible QoS or type): each
    adds a waitable to every wait of the node's executor, and the plant's eight viz writers made its every
    step slower, publishing or not (measured: with every viz message dropped, the 800-step lockstep run was
    as slow as with all published). A viewer whose QoS does not match is still told so, on its own side.
    """
    from rclpy.event_handler import PublisherEventCallbacks

    return node.create_publisher(_message_class(TOPICS[topic].type_name), topic, qos_profile(topic),
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


def scene_bytes(scenario: Any, abstraction: Any, prefix: Sequence[str], cycle: Sequence[str], axes: Sequence[int],
                formula: str, t_ns: int, source: str) -> bytes:
    """The CDR bytes of the ``ncs/scene`` MarkerArray of a plan (:func:`scene_markers` of :func:`build_scene`)."""
    from ..scene import build_scene

    scene = build_scene(scenario, abstraction, prefix, cycle, axes=axes, formula=formula)
    return encode(TYPE_MARKER_ARRAY, scene_markers(scene, t_ns, source=source))


def diagnostics_bytes(node: Any, counters: Mapping[str, Any], phase: str, t_ns: int,
                      extra: Iterable[tuple[str, int, str]] = ()) -> bytes:
    """The ``/diagnostics`` message of a node (its name with its namespace, its instance as hardware id)."""
    statuses = diagnostic_statuses(node.get_fully_qualified_name().lstrip("/"), counters, node.instance, phase,
                                   extra)
    return encode(TYPE_DIAGNOSTICS, diagnostics_msg(t_ns, statuses))


# ---------------------------------------------------------------- the report's figure from a bag
#: Said by the report (and under the figure) when a bag holds no scene markers.
NO_SCENE = ("the bag holds no scene markers (recorded by a version that did not publish ncs/scene, or with the "
            "visualisation off): the workspace and tubes are drawn from the stored abstraction")


def bag_figure_data(record: VizRecord, scenario: Any, controller: Any, ground_truth: ArrayLike,
                    comm_steps: ArrayLike, l_star: ArrayLike | None = None, *, title: str = "") -> Any:
    """The report's :class:`ncs_ltl.plotting.RunFigureData`, drawn from what the bag's markers and path say.

    The workspace and the tubes come from the ``ncs/scene`` markers, the
    trajectory from ``ncs/path`` (else the trajectory chunks), the transmissions
    from the ``ncs/transmissions`` markers: so the figure shows what a viewer
    of the bag sees, and is a visual check of the markers. A bag without them
    (an older recording) falls back to the stored abstraction, the ground truth
    and the state messages, and the note says so (:data:`NO_SCENE`). The time
    series (``l*``, margins, lower bound) come from the run's traffic and tubes
    (:func:`ncs_ltl.scene.run_series` over the ground truth).
    """
    from ..plotting import RunFigureData
    from ..scene import build_scene, project, run_series

    X = np.asarray(ground_truth, dtype=float)
    ks = np.asarray(comm_steps, dtype=int)
    notes = []
    scene = record.scene
    if scene is None:
        sch = controller.schedule
        scene = build_scene(scenario, controller.abstraction, sch.prefix, sch.cycle)
        notes.append(NO_SCENE)
    path = record.path if record.path is not None else record.trajectory
    if path is None:
        path = project(X, scene.axes)
        if record.scene is not None:
            notes.append("no ncs/path in the bag: the trajectory is the ground truth")
    if record.transmissions:
        tx_k = np.array([k for _, k, _ in record.transmissions], dtype=int)
        tx_p = np.vstack([p for _, _, p in record.transmissions])
    else:
        tx_k, tx_p = ks, project(X[ks], scene.axes) if ks.size else np.zeros((0, scene.dim))
        if record.scene is not None:
            notes.append("no ncs/transmissions markers in the bag: the transmissions are the state messages")
    ls = None if l_star is None else np.asarray(l_star, dtype=int)
    series = run_series(controller, X, ks, ls if ls is not None and ls.shape == np.unique(ks).shape else None)
    return RunFigureData(scene, np.asarray(path, dtype=float), tx_k, tx_p, series, title, "; ".join(notes))


def describe_scene(record: VizRecord) -> str:
    """One line on the bag's scene markers (or that they are missing), for the report."""
    sc = record.scene
    if sc is None:
        return "missing: " + NO_SCENE
    n_tx = len(record.transmissions)
    path = f"path of {record.path.shape[0]} poses" if record.path is not None else "no path"
    apart = sum(record.foreign.values())
    return (f"markers of {len(sc.regions)} regions, {len(sc.obstacles)} obstacles, {len(sc.tubes)} tubes, "
            f"{len(sc.nominals)} nominals (projection {','.join(sc.axis_names)}); {path}; {n_tx} transmission markers"
            + (f"; {apart} markers of other plants or controllers set apart" if apart else ""))
