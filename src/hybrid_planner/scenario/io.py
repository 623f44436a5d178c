"""Reading and writing scenario files (YAML or JSON, same structure), strictly.

Every problem is reported as one :class:`~hybrid_planner.errors.ScenarioError` naming the file
and the dotted field, e.g. ``lot.yaml: ego.path: needs at least 2 waypoints``. Unknown keys,
duplicate keys, wrong types, NaN/infinity, sizes <= 0 and geometry that starts in collision are
errors, never ignored: a scenario that loads is one the simulator can run as written.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import ScenarioError
from ..fileio import atomic_write_text, dumps_json
from ..geometry import (
    FloatArray,
    Pose,
    convex_polygons_intersect,
    polygon_signed_area,
    readonly,
    wrap_angle,
)
from ..planning.params import PlannerParams
from ..vehicle import VehicleGeometry, VehicleLimits
from .model import (
    ENVIRONMENTS,
    FORMAT_VERSION,
    MAX_SPEED_MPS,
    REPLAY_MODES,
    BoxObstacle,
    Crossing,
    Ego,
    GoalRegion,
    PolygonObstacle,
    Road,
    Scenario,
    SensorSpec,
    StaticObstacle,
    TrafficVehicle,
    Uncertainty,
    field_default,
)

MAX_WORLD_M = 500.0  # the planner's 0.1 m distance field of a larger world would not fit
MIN_DT_S = 1e-3
MAX_STEPS = 1_000_000
# Upper limits of what a scenario may hold (docs/scenarios.md, "Limits"): past them a file is
# refused (exit 2) before any costly work, so that any file is read or refused within seconds
# and well under 1 GB (benchmarks/input_limits.py measures it).
MAX_FILE_BYTES = 10 * 1024 * 1024  # a JSON scenario file
MAX_YAML_BYTES = 1024 * 1024  # YAML parses ~30x slower than JSON: larger scenes as JSON
MAX_NAME_CHARS = 200
MAX_POLYGON_VERTICES = 20_000  # one polygon
MAX_STATIC_VERTICES = 50_000  # all obstacle polygons and road boundaries together
MAX_OBSTACLES = 5_000
MAX_PATH_WAYPOINTS = 10_000  # one path (ego or vehicle)
MAX_VEHICLES = 100
MAX_TRAJECTORY_STATES = 50_000  # all recorded trajectories together


# libyaml's parser when PyYAML has it (about 10x faster than the pure-Python one on big files)
_SafeLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _StrictLoader(_SafeLoader):
    """SafeLoader that refuses duplicate mapping keys (PyYAML silently keeps the last)."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> Any:
    loader.flatten_mapping(node)
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            line = key_node.start_mark.line + 1
            raise _DuplicateKey(f"duplicate key {key!r} (line {line})")
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


class _DuplicateKey(Exception):
    pass


_StrictLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
    _construct_mapping,
)


def _json_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(f"duplicate key {k!r}")
        out[k] = v
    return out


def parse_text(text: str, source: str, as_json: bool = False) -> Any:
    """Parse YAML (or JSON) text into plain Python values, strictly."""
    try:
        if as_json:
            return json.loads(text, object_pairs_hook=_json_pairs)
        return yaml.load(text, Loader=_StrictLoader)
    except _DuplicateKey as exc:
        raise ScenarioError(source, None, str(exc)) from None
    except json.JSONDecodeError as exc:
        message = f"not valid JSON: {exc.msg} (line {exc.lineno})"
        raise ScenarioError(source, None, message) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ScenarioError(source, None, f"not valid YAML: {problem}{where}") from None
    except RecursionError:
        raise ScenarioError(source, None, "nesting too deep") from None


def read_document(path: str | Path) -> Any:
    """Read a YAML or JSON file into plain values; any read or syntax problem is a ScenarioError."""
    p = Path(path)
    source = str(path)
    try:
        if p.is_file():  # refuse a huge file before reading it
            _check_size(source, p.stat().st_size, p.suffix.lower() == ".json")
        data = p.read_bytes()
    except IsADirectoryError:
        raise ScenarioError(source, None, "is a directory, not a scenario file") from None
    except FileNotFoundError:
        raise ScenarioError(source, None, "no such file") from None
    except OSError as exc:
        raise ScenarioError(source, None, f"cannot read: {exc.strerror}") from None
    if not data.strip():
        raise ScenarioError(source, None, "file is empty")
    _check_size(source, len(data), p.suffix.lower() == ".json")
    if b"\x00" in data:
        raise ScenarioError(source, None, "not a text file (binary content)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ScenarioError(source, None, "not a text file (not UTF-8)") from None
    return parse_text(text, source, as_json=p.suffix.lower() == ".json")


def _check_size(source: str, size: int, as_json: bool) -> None:
    limit = MAX_FILE_BYTES if as_json else MAX_YAML_BYTES
    if size > limit:
        hint = "" if as_json else " (write larger scenes as JSON, same structure)"
        raise ScenarioError(source, None, f"file is {size / 2**20:.1f} MB; a "
                            f"{'JSON' if as_json else 'YAML'} scenario file may have at most "
                            f"{limit / 2**20:g} MB{hint}")


_PLAIN = (int, float)  # exact types: bool (a subclass of int) is not a number here


class _Reader:
    """Typed access to a parsed document with errors that name the file and the field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, message: str) -> ScenarioError:
        return ScenarioError(self.source, where or None, message)

    def mapping(self, value: Any, where: str, allowed: set[str],
                required: frozenset[str] | set[str] = frozenset()) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(where, f"must be a mapping, got {_kind(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.fail(where, f"key {key!r} must be a string")
            if key not in allowed:
                known = ", ".join(sorted(allowed))
                raise self.fail(_join(where, key), f"unknown key (allowed: {known})")
        for key in sorted(required):
            if key not in value:
                raise self.fail(_join(where, key), "missing required field")
        return dict(value)

    def number(self, value: Any, where: str, *, gt: float | None = None, ge: float | None = None,
               le: float | None = None, lt: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"must be a number, got {_kind(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer too large for a float
            raise self.fail(where, "must be a finite number (this one is too large)") from None
        if not math.isfinite(x):
            raise self.fail(where, "must be a finite number (no NaN or infinity)")
        if gt is not None and not x > gt:
            raise self.fail(where, f"must be > {gt:g}, got {x:g}")
        if ge is not None and not x >= ge:
            raise self.fail(where, f"must be >= {ge:g}, got {x:g}")
        if le is not None and not x <= le:
            raise self.fail(where, f"must be <= {le:g}, got {x:g}")
        if lt is not None and not x < lt:
            raise self.fail(where, f"must be < {lt:g}, got {x:g}")
        return x

    def field(self, d: Mapping[str, Any], cls: type, key: str, where: str,
              **bounds: float) -> float:
        """The number ``d[key]``, or the model's default for ``cls.key`` when it is missing
        (the defaults are written once, as the dataclass field defaults)."""
        return self.number(d.get(key, field_default(cls, key)), _join(where, key), **bounds)

    def integer(self, value: Any, where: str, ge: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, f"must be an integer, got {_kind(value)}")
        if ge is not None and value < ge:
            raise self.fail(where, f"must be >= {ge}, got {value}")
        return int(value)

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(where, f"must be a non-empty string, got {_kind(value)}")
        return value

    def sequence(self, value: Any, where: str, max_count: int | None = None,
                 what: str = "entries") -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"must be a list, got {_kind(value)}")
        if max_count is not None and len(value) > max_count:
            raise self.fail(where, f"has {len(value):,} {what}; at most {max_count:,} are "
                            "allowed")
        return value

    def points(self, value: Any, where: str, min_count: int, what: str = "points",
               max_count: int = MAX_PATH_WAYPOINTS) -> FloatArray:
        items = self.sequence(value, where, max_count, what)
        if len(items) < min_count:
            raise self.fail(where, f"needs at least {min_count} {what}, got {len(items)}")
        # Fast path for the common case (pairs of plain finite numbers), checked in bulk; any
        # other input takes the item-by-item path, which names the first bad entry.
        if all(type(item) is list and len(item) == 2 and type(item[0]) in _PLAIN
               and type(item[1]) in _PLAIN for item in items):
            try:
                arr = np.array(items, dtype=float)
            except OverflowError:  # an integer too large for a float: reported below
                arr = np.full((1, 2), np.inf)
            if np.isfinite(arr).all():
                return readonly(arr)
        out = []
        for i, item in enumerate(items):
            w = f"{where}[{i}]"
            if not isinstance(item, list) or len(item) != 2:
                raise self.fail(w, f"must be a pair [x, y], got {_kind(item)}")
            out.append([self.number(item[0], w + "[0]"), self.number(item[1], w + "[1]")])
        return readonly(out)

    def pose(self, value: Any, where: str) -> Pose:
        d = self.mapping(value, where, {"x", "y", "yaw_deg"}, {"x", "y"})
        yaw_deg = self.number(d.get("yaw_deg", 0.0), _join(where, "yaw_deg"))
        return Pose(self.number(d["x"], _join(where, "x")), self.number(d["y"], _join(where, "y")),
                    float(wrap_angle(math.radians(yaw_deg))))

    def vehicle(self, value: Any, where: str) -> VehicleGeometry:
        if value is None:
            return VehicleGeometry()
        keys = {"length", "width", "wheelbase", "rear_overhang"}
        d = self.mapping(value, where, keys)
        default = VehicleGeometry()
        kw = {k: self.number(d.get(k, getattr(default, k)), _join(where, k),
                             **({"ge": 0.0} if k == "rear_overhang" else {"gt": 0.0}))
              for k in keys}
        if kw["rear_overhang"] >= kw["length"]:
            raise self.fail(_join(where, "rear_overhang"), "must be smaller than length")
        if kw["wheelbase"] > kw["length"]:
            raise self.fail(_join(where, "wheelbase"), "must not exceed length")
        return VehicleGeometry(**kw)


def _interval(r: _Reader, value: Any, where: str, **bounds: float) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise r.fail(where, f"must be an interval [lo, hi], got {_kind(value)}")
    lo, hi = (r.number(v, f"{where}[{k}]", **bounds) for k, v in enumerate(value))
    if lo > hi:
        raise r.fail(where, f"must have lo <= hi, got [{lo:g}, {hi:g}]")
    return lo, hi


def _goal_region(r: _Reader, value: Any, where: str) -> GoalRegion:
    d = r.mapping(value, where, {"polygon", "yaw_deg", "speed", "time_s", "check_every_s"},
                  {"polygon"})
    pts = r.points(d["polygon"], where + ".polygon", 3, "vertices", MAX_POLYGON_VERTICES)
    _check_simple_polygon(r, pts, where + ".polygon")
    yaw = None
    if d.get("yaw_deg") is not None:
        lo, hi = _interval(r, d["yaw_deg"], where + ".yaw_deg")
        if hi - lo >= 360.0:
            yaw = None  # every heading
        else:
            yaw = (math.radians(lo), math.radians(hi))
    return GoalRegion(
        polygon=pts, yaw=yaw,
        speed=None if d.get("speed") is None else _interval(
            r, d["speed"], where + ".speed", ge=-MAX_SPEED_MPS, le=MAX_SPEED_MPS),
        time_s=None if d.get("time_s") is None else _interval(r, d["time_s"],
                                                                where + ".time_s", ge=0.0),
        check_every_s=None if d.get("check_every_s") is None else r.number(
            d["check_every_s"], where + ".check_every_s", gt=0.0),
    )


def _crossing(r: _Reader, value: Any, where: str) -> Crossing:
    d = r.mapping(value, where, {"zone", "lanes", "right_of_way"}, {"zone"})
    zone = r.points(d["zone"], where + ".zone", 3, "vertices", MAX_POLYGON_VERTICES)
    _check_simple_polygon(r, zone, where + ".zone")
    lanes = tuple(r.points(ln, f"{where}.lanes[{k}]", 2) for k, ln in enumerate(
        r.sequence(d.get("lanes") or [], where + ".lanes", MAX_OBSTACLES, "lanes")))
    right = d.get("right_of_way", False)
    if not isinstance(right, bool):
        raise r.fail(where + ".right_of_way", f"must be true or false, got {_kind(right)}")
    return Crossing(zone=zone, lanes=lanes, right_of_way=right)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, str):
        return f"string {value!r}" if len(value) < 30 else "a string"
    if isinstance(value, (int, float)):
        return f"number {value}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return type(value).__name__


_TOP_KEYS = {"version", "name", "environment", "bounds", "duration_s", "dt_s", "ego",
             "static_obstacles", "road", "vehicles", "sensor", "uncertainty", "planner",
             "replay"}


def scenario_from_dict(doc: Any, source: str = "<scenario>", name_default: str = "scenario"
                       ) -> Scenario:
    """Build and validate a :class:`Scenario` from parsed file content."""
    r = _Reader(source)
    d = r.mapping(doc, "", _TOP_KEYS, {"version"})
    version = r.integer(d["version"], "version")
    if version != FORMAT_VERSION:
        raise r.fail("version",
                     f"unsupported version {version} (this release reads {FORMAT_VERSION})")
    d = r.mapping(d, "", _TOP_KEYS, {"environment", "bounds", "ego"})
    name = r.string(d.get("name", name_default), "name")
    if len(name) > MAX_NAME_CHARS:
        raise r.fail("name", f"at most {MAX_NAME_CHARS} characters (it names output files)")
    if any(c in name for c in "/\\\0\n") or name.startswith("."):
        raise r.fail("name", "must not contain '/', '\\' or line breaks, nor start with '.' "
                     "(it names output files)")
    environment = d["environment"]
    if environment not in ENVIRONMENTS:
        raise r.fail("environment",
                     f"must be one of {', '.join(ENVIRONMENTS)}, got {_kind(environment)}")

    b = r.sequence(d["bounds"], "bounds")
    if len(b) != 4:
        raise r.fail("bounds", f"must be [xmin, ymin, xmax, ymax], got {len(b)} values")
    bounds = tuple(r.number(v, f"bounds[{i}]") for i, v in enumerate(b))
    if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
        raise r.fail("bounds", "inverted or empty: needs xmin < xmax and ymin < ymax")
    if max(bounds[2] - bounds[0], bounds[3] - bounds[1]) > MAX_WORLD_M:
        raise r.fail("bounds", f"a local planner's world spans at most {MAX_WORLD_M:g} m a side")
    duration_s = r.field(d, Scenario, "duration_s", "", gt=0.0, le=86400.0)
    dt_s = r.field(d, Scenario, "dt_s", "", ge=MIN_DT_S, le=1.0)
    if dt_s > duration_s:
        raise r.fail("dt_s", "must not exceed duration_s")
    if duration_s / dt_s > MAX_STEPS:
        raise r.fail("duration_s", f"needs more than {MAX_STEPS:,} steps of dt_s; shorten it "
                     "or take a larger dt_s")

    def inside(pt: tuple[float, float] | FloatArray, where: str) -> None:
        x, y = float(pt[0]), float(pt[1])
        if not (bounds[0] <= x <= bounds[2] and bounds[1] <= y <= bounds[3]):
            raise r.fail(where, f"({x:g}, {y:g}) lies outside the bounds {list(bounds)}")

    def path(value: Any, where: str) -> FloatArray:
        pts = r.points(value, where, 2, "waypoints")
        outside = ((pts[:, 0] < bounds[0]) | (pts[:, 0] > bounds[2])
                   | (pts[:, 1] < bounds[1]) | (pts[:, 1] > bounds[3]))
        if outside.any():
            i = int(np.argmax(outside))
            inside(pts[i], f"{where}[{i}]")
        steps = np.hypot(*np.diff(pts, axis=0).T)
        if np.any(steps < 1e-6):
            i = int(np.argmax(steps < 1e-6)) + 1
            raise r.fail(f"{where}[{i}]", "repeats the previous waypoint")
        return pts

    # Ego
    e = r.mapping(d["ego"], "ego", {"pose", "speed", "desired_speed", "path", "goal", "vehicle",
                                    "max_steer_rate_deg_s", "goal_regions", "crossings"},
                  {"pose", "path"})
    ego_pose = r.pose(e["pose"], "ego.pose")
    inside(ego_pose.xy, "ego.pose")
    ego_path = path(e["path"], "ego.path")
    if "goal" in e and e["goal"] is not None:
        goal = r.pose(e["goal"], "ego.goal")
        inside(goal.xy, "ego.goal")
    else:
        last = ego_path[-1] - ego_path[-2]
        goal = Pose(float(ego_path[-1, 0]), float(ego_path[-1, 1]), math.atan2(last[1], last[0]))
    ego = Ego(
        pose=ego_pose,
        path=ego_path,
        goal=goal,
        speed=r.field(e, Ego, "speed", "ego", ge=0.0, le=MAX_SPEED_MPS),
        desired_speed=r.field(e, Ego, "desired_speed", "ego", gt=0.0, le=MAX_SPEED_MPS),
        vehicle=r.vehicle(e.get("vehicle"), "ego.vehicle"),
        max_steer_rate_deg_s=None if e.get("max_steer_rate_deg_s") is None else r.number(
            e["max_steer_rate_deg_s"], "ego.max_steer_rate_deg_s", gt=0.0),
        goal_regions=tuple(_goal_region(r, g, f"ego.goal_regions[{i}]") for i, g in enumerate(
            r.sequence(e.get("goal_regions") or [], "ego.goal_regions", MAX_OBSTACLES,
                       "regions"))),
        crossings=tuple(_crossing(r, c, f"ego.crossings[{i}]") for i, c in enumerate(
            r.sequence(e.get("crossings") or [], "ego.crossings", MAX_OBSTACLES, "crossings"))),
    )

    # Static obstacles
    obstacles: list[StaticObstacle] = []
    static_vertices = 0

    def count_vertices(n: int, where: str) -> None:
        nonlocal static_vertices
        static_vertices += n
        if static_vertices > MAX_STATIC_VERTICES:
            raise r.fail(where, f"obstacle polygons and road boundaries may have at most "
                         f"{MAX_STATIC_VERTICES:,} vertices together")

    for i, o in enumerate(r.sequence(d.get("static_obstacles") or [], "static_obstacles",
                                     MAX_OBSTACLES, "obstacles")):
        where = f"static_obstacles[{i}]"
        if not isinstance(o, Mapping):
            raise r.fail(where, f"must be a mapping, got {_kind(o)}")
        kind = o.get("type")
        if kind == "box":
            od = r.mapping(o, where, {"type", "x", "y", "length", "width", "yaw_deg"},
                           {"x", "y", "length", "width"})
            box = BoxObstacle(
                x=r.number(od["x"], where + ".x"), y=r.number(od["y"], where + ".y"),
                length=r.number(od["length"], where + ".length", gt=0.0),
                width=r.number(od["width"], where + ".width", gt=0.0),
                yaw=float(wrap_angle(math.radians(
                    r.number(od.get("yaw_deg", 0.0), where + ".yaw_deg")))),
            )
            obstacles.append(box)
        elif kind == "polygon":
            od = r.mapping(o, where, {"type", "points"}, {"points"})
            pts = r.points(od["points"], where + ".points", 3, "vertices", MAX_POLYGON_VERTICES)
            count_vertices(len(pts), where + ".points")
            _check_simple_polygon(r, pts, where + ".points")
            obstacles.append(PolygonObstacle(pts))
        else:
            raise r.fail(where + ".type", f"must be 'box' or 'polygon', got {_kind(kind)}")

    # Road
    road = None
    if d.get("road") is not None:
        if environment != "semistructured":
            raise r.fail("road",
                         "is only for semistructured scenarios (environment is unstructured)")
        road_keys = {"lane_width", "boundaries"}
        rd = r.mapping(d["road"], "road", road_keys, road_keys)
        lines = r.sequence(rd["boundaries"], "road.boundaries")
        if not lines:
            raise r.fail("road.boundaries", "needs at least 1 polyline")
        road = Road(
            lane_width=r.number(rd["lane_width"], "road.lane_width", gt=0.0),
            boundaries=tuple(_counted(r.points(line, f"road.boundaries[{j}]", 2, "points",
                                               MAX_STATIC_VERTICES), count_vertices,
                                      f"road.boundaries[{j}]")
                             for j, line in enumerate(lines)),
        )
    elif environment == "semistructured":
        raise r.fail("road", "missing required field (semistructured scenarios need a road)")

    # Vehicles
    vehicles: list[TrafficVehicle] = []
    seen_ids: set[str] = set()
    vkeys = {"id", "pose", "speed", "desired_speed", "path", "vehicle", "trajectory",
             "appear_s"}
    trajectory_states = 0
    for i, v in enumerate(r.sequence(d.get("vehicles") or [], "vehicles", MAX_VEHICLES,
                                     "vehicles")):
        where = f"vehicles[{i}]"
        vd = r.mapping(v, where, vkeys, {"id", "pose", "path"})
        vid = vd["id"]
        if isinstance(vid, bool) or not isinstance(vid, (str, int)) or str(vid).strip() == "":
            raise r.fail(where + ".id", f"must be a non-empty string, got {_kind(vid)}")
        vid = str(vid)
        if vid in seen_ids or vid == "ego":
            raise r.fail(where + ".id", f"duplicate vehicle id {vid!r}" if vid != "ego"
                         else "'ego' is reserved for the automated vehicle")
        seen_ids.add(vid)
        pose = r.pose(vd["pose"], where + ".pose")
        inside(pose.xy, where + ".pose")
        trajectory = _trajectory(r, vd.get("trajectory"), where + ".trajectory",
                                 MAX_TRAJECTORY_STATES - trajectory_states)
        trajectory_states += 0 if trajectory is None else len(trajectory)
        appear_s = r.number(vd.get("appear_s", 0.0), where + ".appear_s", ge=0.0)
        if appear_s > 0.0 and trajectory is None:
            raise r.fail(where + ".appear_s", "only a replayed vehicle (one with a trajectory) "
                         "can appear later")
        if trajectory is not None and not trajectory[0, 0] <= appear_s <= trajectory[-1, 0]:
            raise r.fail(where + ".appear_s", f"must lie within the trajectory's times "
                         f"[{trajectory[0, 0]:g}, {trajectory[-1, 0]:g}], got {appear_s:g}")
        vehicles.append(TrafficVehicle(
            id=vid, pose=pose, path=path(vd["path"], where + ".path"),
            speed=r.field(vd, TrafficVehicle, "speed", where, ge=0.0, le=MAX_SPEED_MPS),
            desired_speed=r.field(vd, TrafficVehicle, "desired_speed", where, ge=0.0,
                                  le=MAX_SPEED_MPS),
            vehicle=r.vehicle(vd.get("vehicle"), where + ".vehicle"),
            trajectory=trajectory, appear_s=appear_s,
        ))

    # Sensor and uncertainty
    sd = r.mapping(d.get("sensor") or {}, "sensor", set(SensorSpec.__dataclass_fields__))
    sensor = SensorSpec(
        range_m=r.field(sd, SensorSpec, "range_m", "sensor", gt=0.0, le=1000.0),
        fov_deg=r.field(sd, SensorSpec, "fov_deg", "sensor", gt=0.0, le=360.0),
        resolution_deg=r.field(sd, SensorSpec, "resolution_deg", "sensor", ge=0.01, le=90.0),
        noise_std_m=r.field(sd, SensorSpec, "noise_std_m", "sensor", ge=0.0, le=10.0),
        dropout=r.field(sd, SensorSpec, "dropout", "sensor", ge=0.0, lt=1.0),
        mount_x=r.field(sd, SensorSpec, "mount_x", "sensor"),
        mount_y=r.field(sd, SensorSpec, "mount_y", "sensor"),
    )
    if sensor.resolution_deg > sensor.fov_deg:
        raise r.fail("sensor.resolution_deg", "must not exceed fov_deg")
    ud = r.mapping(d.get("uncertainty") or {}, "uncertainty",
                   set(Uncertainty.__dataclass_fields__))
    uncertainty = Uncertainty(
        steering_noise_deg=r.field(ud, Uncertainty, "steering_noise_deg", "uncertainty",
                                   ge=0.0, le=45.0),
        speed_noise_mps=r.field(ud, Uncertainty, "speed_noise_mps", "uncertainty",
                                ge=0.0, le=MAX_SPEED_MPS),
        seed=r.integer(ud.get("seed", field_default(Uncertainty, "seed")), "uncertainty.seed",
                       ge=0),
    )
    planner = _planner_overrides(r, d.get("planner") or {})
    replay = d.get("replay", field_default(Scenario, "replay"))
    if replay not in REPLAY_MODES:
        raise r.fail("replay", f"must be one of {', '.join(REPLAY_MODES)}, got {_kind(replay)}")

    scenario = Scenario(
        name=name, environment=environment, bounds=bounds,  # type: ignore[arg-type]
        ego=ego, duration_s=duration_s, dt_s=dt_s, static_obstacles=tuple(obstacles),
        road=road, vehicles=tuple(vehicles), sensor=sensor, uncertainty=uncertainty,
        planner=planner, version=version, replay=replay,
    )
    _check_start_collisions(r, scenario)
    return scenario


def _counted(points: FloatArray, count: Any, where: str) -> FloatArray:
    count(len(points), where)
    return points


def _trajectory(r: _Reader, value: Any, where: str, room: int) -> FloatArray | None:
    """``room``: how many states the file's trajectories may still have together."""
    if value is None:
        return None
    rows = r.sequence(value, where)
    if len(rows) > room:
        raise r.fail(where, f"recorded trajectories may have at most "
                     f"{MAX_TRAJECTORY_STATES:,} states together")
    if len(rows) < 2:
        raise r.fail(where, f"needs at least 2 states [t, x, y, yaw_deg], got {len(rows)}")
    out: list[list[float]] = []
    for i, row in enumerate(rows):
        w = f"{where}[{i}]"
        if not isinstance(row, list) or len(row) != 4:
            raise r.fail(w, "must be [t, x, y, yaw_deg]")
        t, x, y, yaw = (r.number(v, f"{w}[{j}]") for j, v in enumerate(row))
        if out and t <= out[-1][0]:
            raise r.fail(w + "[0]", "times must increase")
        out.append([t, x, y, math.radians(yaw)])
    return readonly(out)


def _planner_overrides(r: _Reader, value: Any) -> tuple[tuple[str, Any], ...]:
    d = r.mapping(value, "planner", set(value) if isinstance(value, Mapping) else set())
    if not d:
        return ()
    try:
        params = PlannerParams.from_overrides(d)
    except (TypeError, ValueError) as exc:
        text = str(exc)
        key, _, msg = text.partition(": ")
        raise r.fail(f"planner.{key}" if msg else "planner", msg or text) from None
    # The simulated vehicle steers at most VehicleLimits().max_steer_deg: a plan with sharper
    # curves could not be followed.
    vehicle_limit = VehicleLimits().max_steer_deg
    if params.max_steer_deg > vehicle_limit:
        raise r.fail("planner.max_steer_deg", f"must not exceed the vehicle's steering limit "
                     f"{vehicle_limit:g} deg, got {params.max_steer_deg:g}")
    return tuple(sorted(d.items()))


def _check_simple_polygon(r: _Reader, pts: FloatArray, where: str) -> None:
    """Refuse a polygon of zero area or with crossing edges. GEOS (shapely) decides simplicity
    in O(n log n) time and O(n) memory; a pairwise edge test would need n^2 of both."""
    import shapely

    if abs(polygon_signed_area(pts)) < 1e-9:
        raise r.fail(where, "polygon has zero area")
    ring = shapely.LinearRing(pts)
    if not ring.is_simple:
        reason = shapely.is_valid_reason(shapely.Polygon(ring))
        at = reason.partition("[")[2].rstrip("]").split()
        near = f" near ({float(at[0]):g}, {float(at[1]):g})" if len(at) == 2 else ""
        raise r.fail(where, f"polygon edges cross{near} (not a simple polygon)")


def _check_start_collisions(r: _Reader, s: Scenario) -> None:
    """An agent whose footprint starts in an obstacle, across a road boundary, outside the
    bounds, or on another agent makes the run meaningless: refuse it."""
    from shapely.geometry import LineString, Polygon

    x0, y0, x1, y1 = s.bounds
    obstacles = [Polygon(p) for p in s.obstacle_polygons]
    boundaries = [LineString(b) for b in s.road_boundaries]
    agents: list[tuple[str, FloatArray]] = [
        ("ego", s.ego.vehicle.corners(s.ego.pose.x, s.ego.pose.y, s.ego.pose.yaw))
    ]
    agents += [(f"vehicles[{i}]", v.vehicle.corners(v.pose.x, v.pose.y, v.pose.yaw))
               for i, v in enumerate(s.vehicles) if v.appear_s == 0.0]  # the others come later
    for where, corners in agents:
        field = f"{where}.pose"
        if corners[:, 0].min() < x0 or corners[:, 0].max() > x1 or corners[:, 1].min() < y0 \
                or corners[:, 1].max() > y1:
            raise r.fail(field, "footprint starts partly outside the bounds")
        fp = Polygon(corners)
        for k, ob in enumerate(obstacles):
            if fp.intersects(ob):
                raise r.fail(field, f"footprint starts in collision with static_obstacles[{k}]")
        for k, line in enumerate(boundaries):
            if fp.intersects(line):
                raise r.fail(field, f"footprint starts across road.boundaries[{k}]")
    g = s.ego.goal
    gc = s.ego.vehicle.corners(g.x, g.y, g.yaw)
    if gc[:, 0].min() < x0 or gc[:, 0].max() > x1 or gc[:, 1].min() < y0 or gc[:, 1].max() > y1:
        raise r.fail("ego.goal", "the footprint at the goal leaves the bounds (move the goal "
                     "or the last waypoint inwards)")
    for i in range(len(agents)):
        for j in range(i + 1, len(agents)):
            if convex_polygons_intersect(agents[i][1], agents[j][1]):
                raise r.fail(f"{agents[j][0]}.pose", f"footprint starts on {agents[i][0]}")


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (YAML or JSON). Raises :class:`ScenarioError`."""
    doc = read_document(path)
    return scenario_from_dict(doc, str(path), name_default=Path(path).stem)


def scenario_to_text(scenario: Scenario, as_json: bool = False) -> str:
    data = scenario.to_dict()
    if as_json:
        return dumps_json(data, indent=2) + "\n"
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def write_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write a scenario as YAML (or JSON for a ``.json`` path); ``load_scenario`` reads it back
    to an equal scenario."""
    p = Path(path)
    atomic_write_text(p, scenario_to_text(scenario, as_json=p.suffix.lower() == ".json"))


def loads_scenario(text: str, source: str = "<string>", as_json: bool = False) -> Scenario:
    """Parse and validate scenario text (for tests and generators)."""
    return scenario_from_dict(parse_text(text, source, as_json), source)

