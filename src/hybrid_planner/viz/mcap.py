"""``drive.mcap``: a drive as an MCAP log with Foxglove's well-known schemas (foxglove-sdk).

Topics (all timestamps are simulated time, t = 0 at the start of the drive; frame ``map`` is the
scenario's world frame, ``ego`` the ego's rear axle):

| topic | schema | what |
|---|---|---|
| ``/tf`` | foxglove.FrameTransform | map -> ego, every step |
| ``/world/static`` | foxglove.SceneUpdate | bounds, obstacles, road, reference path (once) |
| ``/world/ego`` | foxglove.SceneUpdate | the ego's footprint, locked to frame ``ego`` (once) |
| ``/world/traffic`` | foxglove.SceneUpdate | every traffic vehicle (id, speed), every step |
| ``/lidar`` | foxglove.PointCloud | the LiDAR returns of each sweep (x, y, z float32) |
| ``/perception/detections`` | foxglove.SceneUpdate | the L-shape boxes of each sweep |
| ``/perception/tracks`` | foxglove.SceneUpdate | tracks (id, box, speed, moving) of each sweep |
| ``/plan/current_path`` | foxglove.PosesInFrame | the path followed, when it changes |
| ``/plan/poses`` | foxglove.PosesInFrame | every new plan's poses (found plans) |
| ``/plan/tree`` | foxglove.SceneUpdate | each plan's search tree (thinned) as a line list |
| ``/plan/events`` | foxglove.Log | each planner call: reason, status, expansions, time |
| ``/behaviour`` | foxglove.Log | behaviour transitions, stop reason, collision, outcome |
| ``/ego/state`` | JSON | speed, steering, acceleration, lateral error per step (Plot panel) |

Without a recording (``export`` of a result saved without one) the perception and plan topics
are left out; the rest comes from result.json and the scenario.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..geometry import FloatArray
from ..scenario.model import Scenario
from ..sim.recording import Recording, thin_tree

MAX_TREE_SEGMENTS = 3000
EGO_STATE_SCHEMA_NAME = "hybrid_planner.EgoState"
EGO_STATE_SCHEMA = {
    "type": "object",
    "properties": {
        "speed_mps": {"type": "number"},
        "steer_rad": {"type": "number"},
        "steer_deg": {"type": "number"},
        "accel_mps2": {"type": "number"},
        "lateral_error_m": {"type": "number"},
        "path_index": {"type": "integer"},
    },
}
TOPICS = ("/tf", "/world/static", "/world/ego", "/world/traffic", "/lidar",
          "/perception/detections", "/perception/tracks", "/plan/current_path", "/plan/poses",
          "/plan/tree", "/plan/events", "/behaviour", "/ego/state")


def _ns(t: float) -> int:
    return round(t * 1e9)


class _Msg:
    """Builders of foxglove messages (the SDK is imported once, lazily)."""

    def __init__(self) -> None:
        import foxglove.messages as fm

        self.fm = fm

    def ts(self, t: float) -> Any:
        sec = math.floor(t)
        return self.fm.Timestamp(sec=sec, nsec=min(999_999_999, round((t - sec) * 1e9)))

    def colour(self, r: float, g: float, b: float, a: float = 1.0) -> Any:
        return self.fm.Color(r=r, g=g, b=b, a=a)

    def quat(self, yaw: float) -> Any:
        return self.fm.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))

    def pose(self, x: float, y: float, yaw: float = 0.0, z: float = 0.0) -> Any:
        return self.fm.Pose(position=self.fm.Vector3(x=float(x), y=float(y), z=z),
                            orientation=self.quat(yaw))

    def pts3(self, xy: Any, z: float = 0.05) -> list[Any]:
        P = self.fm.Point3
        return [P(x=float(p[0]), y=float(p[1]), z=z) for p in np.asarray(xy)]

    def line(self, kind: str, xy: Any, c: Any, thickness: float = 0.06,
             z: float = 0.05) -> Any:
        t = getattr(self.fm.LinePrimitiveLineType, kind)
        return self.fm.LinePrimitive(type=t, points=self.pts3(xy, z), color=c,
                                     thickness=thickness)

    def kv(self, **items: Any) -> list[Any]:
        return [self.fm.KeyValuePair(key=k, value=str(v)) for k, v in items.items()]

    def cube(self, cx: float, cy: float, yaw: float, length: float, width: float, c: Any,
             height: float = 1.5) -> Any:
        return self.fm.CubePrimitive(pose=self.pose(cx, cy, yaw, 0.5 * height),
                                     size=self.fm.Vector3(x=length, y=width, z=height), color=c)

    def label(self, x: float, y: float, z: float, text: str, size: float = 14.0) -> Any:
        return self.fm.TextPrimitive(pose=self.pose(x, y, 0.0, z), billboard=True,
                                     font_size=size, scale_invariant=True,
                                     color=self.colour(1, 1, 1), text=text)

    def poses(self, t: float, poses: FloatArray) -> Any:
        return self.fm.PosesInFrame(timestamp=self.ts(t), frame_id="map",
                                    poses=[self.pose(p[0], p[1], p[2]) for p in
                                           np.asarray(poses)])

    def clear_all(self, t: float) -> list[Any]:
        return [self.fm.SceneEntityDeletion(timestamp=self.ts(t),
                                            type=self.fm.SceneEntityDeletionType.All)]

    def entity(self, t: float, id: str, frame: str = "map", **kw: Any) -> Any:
        return self.fm.SceneEntity(timestamp=self.ts(t), frame_id=frame, id=id, **kw)


def save_mcap(scenario: Scenario, result: Mapping[str, Any], recording: Recording | None,
              path: str | Path) -> Path:
    """Write ``path`` (overwriting it). ``result`` is the result.json object (with
    ``agents``); ``recording`` the drive's :class:`Recording` or None."""
    import foxglove
    import foxglove.channels as ch

    m = _Msg()
    fm = m.fm
    out = Path(path)
    ctx = foxglove.Context()
    kinds = {"/tf": ch.FrameTransformChannel, "/lidar": ch.PointCloudChannel,
             "/plan/current_path": ch.PosesInFrameChannel, "/plan/poses": ch.PosesInFrameChannel,
             "/plan/events": ch.LogChannel, "/behaviour": ch.LogChannel}
    chan: dict[str, Any] = {topic: kinds.get(topic, ch.SceneUpdateChannel)(topic, context=ctx)
                            for topic in TOPICS if topic != "/ego/state"}
    schema = foxglove.Schema(name=EGO_STATE_SCHEMA_NAME, encoding="jsonschema",
                             data=json.dumps(EGO_STATE_SCHEMA).encode())
    chan["/ego/state"] = foxglove.Channel("/ego/state", schema=schema,
                                          message_encoding="json", context=ctx)
    writer = foxglove.open_mcap(out, allow_overwrite=True, context=ctx)
    try:
        agents = result["agents"]
        ego_rows = np.asarray(agents[0]["states"], dtype=float)
        t_end = float(ego_rows[-1, 0])
        # --- static world, once
        ents = [m.entity(0.0, "bounds", lines=[m.line("LineLoop", scenario.bounds_polygon,
                                                      m.colour(.6, .6, .6), 0.04)])]
        for i, poly in enumerate(scenario.obstacle_polygons):
            ents.append(m.entity(0.0, f"static:{i}", metadata=m.kv(kind="static obstacle"),
                                 lines=[m.line("LineLoop", poly, m.colour(0.0, 0.45, 0.1), 0.08)],
                                 triangles=[_triangles(m, poly)]))
        for i, b in enumerate(scenario.road_boundaries):
            ents.append(m.entity(0.0, f"road:{i}", metadata=m.kv(kind="road boundary"),
                                 lines=[m.line("LineStrip", b, m.colour(0.85, 0.65, 0.13),
                                               0.1)]))
        ents.append(m.entity(0.0, "reference", metadata=m.kv(kind="reference path"),
                             lines=[m.line("LineStrip", np.asarray(scenario.ego.path, float),
                                           m.colour(0.35, 0.35, 0.35), 0.04, 0.02)]))
        chan["/world/static"].log(fm.SceneUpdate(entities=ents), log_time=0)
        ego = agents[0]
        off = 0.5 * float(ego["length"]) - float(ego["rear_overhang"])
        chan["/world/ego"].log(fm.SceneUpdate(entities=[m.entity(
            0.0, "ego", frame="ego", frame_locked=True,
            metadata=m.kv(kind="ego", length_m=ego["length"], width_m=ego["width"]),
            cubes=[m.cube(off, 0.0, 0.0, float(ego["length"]), float(ego["width"]),
                          m.colour(0.12, 0.47, 0.71, 0.8))])]), log_time=0)
        # --- ego transform and the traffic, every step
        traffic = [(a, np.asarray(a["states"], dtype=float)) for a in agents[1:]]
        for k, row in enumerate(ego_rows):
            t = float(row[0])
            chan["/tf"].log(fm.FrameTransform(
                timestamp=m.ts(t), parent_frame_id="map", child_frame_id="ego",
                translation=fm.Vector3(x=float(row[1]), y=float(row[2]), z=0.0),
                rotation=m.quat(float(row[3]))), log_time=_ns(t))
            if not traffic:
                continue
            vents = []
            for a, st in traffic:
                if k >= len(st) or abs(st[k, 0] - t) > 1e-6:
                    continue  # left the scene
                x, y, yaw, v = (float(q) for q in st[k, 1:5])
                o = 0.5 * float(a["length"]) - float(a["rear_overhang"])
                cx, cy = x + o * math.cos(yaw), y + o * math.sin(yaw)
                vents.append(m.entity(
                    t, f"vehicle:{a['id']}",
                    metadata=m.kv(kind="traffic vehicle", id=a["id"], speed_mps=f"{v:.2f}"),
                    cubes=[m.cube(cx, cy, yaw, float(a["length"]), float(a["width"]),
                                  m.colour(0.84, 0.15, 0.16, 0.8))],
                    texts=[m.label(cx, cy, 2.0, f"{a['id']} {v:.1f} m/s")]))
            chan["/world/traffic"].log(fm.SceneUpdate(deletions=m.clear_all(t), entities=vents),
                                       log_time=_ns(t))
        if recording is not None:
            _log_recording(m, chan, recording)
        _log_behaviour(m, chan["/behaviour"], result, t_end)
    finally:
        writer.close()
    return out


def _triangles(m: _Msg, poly: Any) -> Any:
    """A filled polygon as a triangle list (constrained Delaunay, shapely)."""
    import shapely
    from shapely.geometry import Polygon

    shape = Polygon(np.asarray(poly, dtype=float))
    if not shape.is_valid:
        shape = shape.buffer(0)
    tris = shapely.constrained_delaunay_triangles(shape)
    points = []
    for tri in getattr(tris, "geoms", []):
        for x, y in list(tri.exterior.coords)[:3]:
            points.append(m.fm.Point3(x=float(x), y=float(y), z=0.02))
    return m.fm.TriangleListPrimitive(points=points, color=m.colour(0.17, 0.63, 0.17, 0.55))


def _log_recording(m: _Msg, chan: dict[str, Any], rec: Recording) -> None:
    fm = m.fm
    fields = [fm.PackedElementField(name=n, offset=4 * i,
                                    type=fm.PackedElementFieldNumericType.Float32)
              for i, n in enumerate(("x", "y", "z"))]
    last_path = -1
    for k, f in enumerate(rec.frames):
        t, lt = f.t, _ns(f.t)
        pidx = rec.path_index[k]
        if pidx != last_path:
            chan["/plan/current_path"].log(m.poses(t, rec.paths[pidx]), log_time=lt)
            last_path = pidx
        chan["/ego/state"].log({"speed_mps": f.ego[3], "steer_rad": f.steer_rad,
                                "steer_deg": math.degrees(f.steer_rad),
                                "accel_mps2": f.accel_mps2,
                                "lateral_error_m": f.lateral_error_m, "path_index": pidx},
                               log_time=lt)
        if not f.sensed:
            continue
        xyz = np.zeros((len(f.points), 3), dtype=np.float32)
        if len(f.points):
            xyz[:, :2] = f.points
            xyz[:, 2] = 0.3
        chan["/lidar"].log(fm.PointCloud(timestamp=m.ts(t), frame_id="map", pose=m.pose(0, 0),
                                         point_stride=12, fields=fields, data=xyz.tobytes()),
                           log_time=lt)
        dets = [m.entity(t, f"det:{i}", metadata=m.kv(kind="detection"),
                         lines=[m.line("LineLoop", c, m.colour(0.12, 0.47, 0.71), 0.05, 0.1)])
                for i, c in enumerate(f.detections)]
        chan["/perception/detections"].log(fm.SceneUpdate(deletions=m.clear_all(t),
                                                          entities=dets), log_time=lt)
        tracks = []
        for tr in f.tracks:
            cx, cy = (float(v) for v in tr.corners.mean(axis=0))
            e0, e1 = tr.corners[1] - tr.corners[0], tr.corners[2] - tr.corners[1]
            yaw = math.atan2(float(e0[1]), float(e0[0]))
            c = (m.colour(0.58, 0.4, 0.74, 0.6) if tr.is_moving
                 else m.colour(0.5, 0.5, 0.5, 0.4))
            tracks.append(m.entity(
                t, f"track:{tr.id}",
                metadata=m.kv(kind="track", id=tr.id, speed_mps=f"{tr.speed:.2f}",
                              moving=tr.is_moving, length_m=f"{tr.length:.2f}",
                              width_m=f"{tr.width:.2f}"),
                cubes=[m.cube(cx, cy, yaw, float(np.linalg.norm(e0)),
                              float(np.linalg.norm(e1)), c, 0.6)],
                texts=[m.label(cx, cy, 1.2, f"#{tr.id} {tr.speed:.1f} m/s", 12.0)]))
        chan["/perception/tracks"].log(fm.SceneUpdate(deletions=m.clear_all(t),
                                                      entities=tracks), log_time=lt)
    for i, p in enumerate(rec.plans):
        t, lt = p.t, _ns(p.t)
        level = fm.LogLevel.Info if p.status == "FOUND" else fm.LogLevel.Warning
        chan["/plan/events"].log(fm.Log(
            timestamp=m.ts(t), level=level, name="planner",
            message=f"plan {i}: reason {p.reason}, {p.status}, {p.expanded_nodes} expansions, "
                    f"{p.plan_time_s * 1e3:.1f} ms, start ({p.start[0]:.2f}, {p.start[1]:.2f}), "
                    f"goal ({p.goal[0]:.2f}, {p.goal[1]:.2f})"), log_time=lt)
        if p.path is not None and len(p.path):
            chan["/plan/poses"].log(m.poses(t, p.path), log_time=lt)
        tree = thin_tree(p.tree, MAX_TREE_SEGMENTS)
        if tree is not None:
            chan["/plan/tree"].log(fm.SceneUpdate(deletions=m.clear_all(t), entities=[m.entity(
                t, f"tree:{i}", metadata=m.kv(kind="search tree", plan=i, status=p.status,
                                              expansions=p.expanded_nodes,
                                              segments_shown=len(tree)),
                lines=[m.line("LineList", tree.reshape(-1, 2),
                              m.colour(0.09, 0.75, 0.81, 0.6), 0.02, 0.03)])]), log_time=lt)


def _log_behaviour(m: _Msg, channel: Any, result: Mapping[str, Any], t_end: float) -> None:
    """Behaviour transitions (result.json's ``behaviour`` when present), then how it ended."""
    fm = m.fm
    events: list[tuple[float, Any, str]] = []
    for b in result.get("behaviour") or []:
        if isinstance(b, Mapping):
            t = float(b.get("t", 0.0))
            events.append((t, fm.LogLevel.Info,
                           f"{b.get('from')} -> {b.get('to')}: {b.get('reason')}"))
    coll = result.get("collision")
    if isinstance(coll, Mapping):
        events.append((float(coll.get("time_s", t_end)), fm.LogLevel.Error,
                       f"collision with {coll.get('with')}"))
    end = f"outcome {result.get('outcome')}"
    if result.get("stop_reason"):
        end += f": {result.get('stop_reason')}"
    events.append((t_end, fm.LogLevel.Info if result.get("outcome") == "reached_goal"
                   else fm.LogLevel.Warning, end))
    for t, level, msg in sorted(events, key=lambda e: e[0]):
        channel.log(fm.Log(timestamp=m.ts(t), level=level, name="behaviour", message=msg),
                    log_time=_ns(t))


def topic_counts(path: str | Path) -> dict[str, tuple[str, int]]:
    """{topic: (schema name, message count)} of an MCAP file, from its summary (mcap reader)."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    out: dict[str, tuple[str, int]] = {}
    for cid, c in summary.channels.items():
        schema = summary.schemas.get(c.schema_id)
        out[c.topic] = (schema.name if schema else "",
                        summary.statistics.channel_message_counts.get(cid, 0))
    return out


def foxglove_layout() -> str:
    """The Foxglove layout (JSON) of docs/foxglove_layout.json: a 3D view of the map from above
    with every scene topic, the ego's speed, steering and lateral error plotted, and the
    behaviour and planner logs (built with foxglove-sdk's layout types)."""
    import foxglove.layouts as fl

    topics: dict[str, Any] = {t: fl.BaseRendererSceneUpdateTopicSettings(visible=True)
              for t in ("/world/static", "/world/ego", "/world/traffic",
                        "/perception/detections", "/perception/tracks", "/plan/tree")}
    scene_3d = fl.ThreeDeePanel(config=fl.ThreeDeeConfig(
        follow_tf="map", fixed_frame="map",
        camera_state=fl.ThreeDeeCameraState(distance=30.0, perspective=False, phi=0.0,
                                            target=(10.0, 10.0, 0.0)),
        topics={**topics, "/lidar": fl.BaseRendererPointCloudTopicSettings(visible=True),
                "/plan/current_path": fl.BaseRendererPosesTopicSettings(visible=True),
                "/plan/poses": fl.BaseRendererPosesTopicSettings(visible=True)}))

    def plot(paths: list[tuple[str, str]]) -> Any:
        return fl.PlotPanel(config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=label, enabled=True) for v, label in paths],
            show_legend=True, x_axis_val="timestamp"))

    speed = plot([("/ego/state.speed_mps", "speed (m/s)"),
                  ("/ego/state.accel_mps2", "acceleration (m/s2)")])
    steer = plot([("/ego/state.steer_deg", "steering (deg)")])
    lateral = plot([("/ego/state.lateral_error_m", "lateral error (m)")])
    logs = fl.LogPanel(config=fl.LogConfig(topic_to_render="/behaviour", show_name=True))
    plans = fl.LogPanel(config=fl.LogConfig(topic_to_render="/plan/events", show_name=True))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=speed), fl.SplitItem(content=steer),
        fl.SplitItem(content=lateral), fl.SplitItem(content=logs),
        fl.SplitItem(content=plans)])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=scene_3d), fl.SplitItem(proportion=1, content=right)]))
    return json.dumps(json.loads(layout.to_json()), indent=1) + "\n"
