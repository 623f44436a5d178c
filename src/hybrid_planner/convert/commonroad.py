"""CommonRoad scenarios (XML, read with the optional ``commonroad-io``) as our scenarios.

What is imported, for one planning problem of the file:

* **Ego**: the planning problem's initial state and one goal pose. CommonRoad positions are
  the centre of the vehicle's rectangle; ours are rear-axle poses, so a position is moved back
  by ``length / 2 - rear_overhang`` along the heading. The ego vehicle is not in the file; the
  default is CommonRoad's vehicle type 2 (BMW 320i, 4.508 m x 1.61 m, wheelbase 2.578 m, rear
  axle 1.423 m behind the centre). The goal pose lies in the first goal state's position
  region (its centroid, or the point nearest it whose footprint keeps 0.5 m from the static
  obstacles) with the middle of its orientation interval; a goal without a position
  (a time-only goal, as on highways) becomes the point ``goal_ahead_m`` ahead along the start
  lanelet and its successors. The reference path follows the lanelet centrelines from the
  start towards the goal when both lie on one chain of successors, else it is the straight
  segment start -> goal.
  (Since round 2: the route of commonroad-route-planner, resampled every 0.25 m and joined
  smoothly to the start and goal poses; see :class:`CommonRoadParams`.)
  The goal itself, when every goal state has a position, is the CommonRoad goal: its states
  become ``ego.goal_regions`` (vehicle centre in the position, orientation, velocity and
  time-step intervals, checked at the file's time steps), so the closed loop ends a drive
  where CommonRoad's goal test would; the goal pose is where the ego aims, inside it.
* **Static obstacles**: their shapes at the initial time as polygons (circles become polygons
  from shapely's buffer), clipped to the window.
* **Dynamic obstacles**: vehicles (rectangles; other shapes by their bounding square) with the
  recorded trajectory ``[t, x, y, yaw]`` (rear axle, t from the ego's initial time step),
  replayed by the closed loop. A trajectory is cut where the footprint first leaves the
  window; an obstacle that starts outside the window, or on the ego, a static obstacle or
  another vehicle, is left out; one that never moves becomes a static box. Each of these
  choices is reported in :attr:`CommonRoadImport.notes`.
* **Road**: the outer boundaries of the lanelet network (a side with no adjacent lanelet)
  become road boundaries and the environment ``semistructured``; see :class:`CommonRoadParams`
  ``road`` for when they are kept. A boundary piece that crosses a kept agent's start footprint
  or the goal footprint is dropped (the loader would refuse the first, the planner the second).
* **Window** (bounds): maps can be kilometres wide, our planner grids the whole bounds. The
  bounds are the box around the start and goal footprints and the reference path, grown by
  ``margin_m``; everything is clipped to it.

Only the documented attributes of commonroad-io's states, shapes and lanelets are used
(``position``, ``orientation``, ``velocity``, ``time_step``, ``shapely_object``,
``left_vertices`` ...), so releases with the older shape classes and the newer occupancy
classes both read the same way (tested with 2024.3; 2026.1 read the same files).
"""

from __future__ import annotations

import contextlib
import logging
import math
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..errors import InputError
from ..geometry import FloatArray, Pose, convex_polygons_intersect, readonly, wrap_angle
from ..scenario.model import (
    MAX_SPEED_MPS,  # the format's limit: faster recorded speeds are clipped
    BoxObstacle,
    Crossing,
    Ego,
    GoalRegion,
    PolygonObstacle,
    Road,
    Scenario,
    TrafficVehicle,
)
from ..vehicle import VehicleGeometry

#: CommonRoad vehicle type 2 (BMW 320i): l = 4.508, w = 1.61, a = 1.1562, b = 1.4227 (m), the
#: rear axle b behind the centre, so rear_overhang = l / 2 - b.
COMMONROAD_EGO = VehicleGeometry(length=4.508, width=1.61, wheelbase=2.5789,
                                 rear_overhang=4.508 / 2 - 1.4227)



def _default_planner() -> dict[str, Any]:
    # Loading bays are entered backwards; reverse costs nothing where it is not needed.
    return {"reverse": True}


@dataclass(frozen=True)
class CommonRoadParams:
    """How a CommonRoad planning problem becomes a scenario.

    ``road``: ``"auto"`` keeps the lanelet boundaries unless the file models the drivable area
    with ROAD_BOUNDARY obstacles (a loading bay) or the start or goal lies off the lanelets;
    ``"lanelets"`` always keeps them, ``"none"`` never. ``margin_m`` grows the window around
    the planning problem; ``goal_ahead_m`` places a position-less goal along the lane;
    ``max_duration_s`` caps the scenario's duration, which is otherwise the end of the goal's
    time interval (at least ``min_duration_s``). The reference path joins the start pose to
    the route over ``max(join_min_m, join_time_s x start speed)`` and the route to the goal
    pose over the last ``join_goal_m`` (cubic Hermite curves), waypoints every 0.25 m.
    Without a route to the goal (a loading bay: no lanelet leads to it) and with static
    obstacles, ``plan_reference`` plans the reference with our Hybrid A* on the static
    obstacles (margin ``reference_margin_m``, at most ``reference_expansions``): its forward
    part up to the first change of direction (the loop plans the manoeuvre into the goal at
    the path's end), and the duration from the plan's forward and reverse lengths (at the
    desired and the reverse speed) with slack, plus ``cusp_extra_s`` per change of
    direction.

    ``sensor_range_m`` is the ego's LiDAR (written as ``sensor.range_m``). When a goal
    region's time window needs more speed than the ego can stop from within it, the scene
    states a longer one: the shortest from which the closed loop's own stopping rule (its
    danger check) stops the ego from the needed speed, at most ``max_sensor_range_m`` (a
    sensor given longer than that is kept). A drive so raised above ``ease_above_mps`` follows
    the route eased by a Gaussian of ``ease_time_s`` of driving (a lane change the route
    planner makes over a few metres would otherwise slow it to a crawl from far ahead), when
    the car centred on the eased route leaves the lanelets nowhere the route does not.

    With a recorded vehicle moving (at ``min_speed_mps`` or more) close behind the ego
    (``keep_up``) and a junction passage whose traffic goes first, the scene states the sensor
    from which the loop's junction gate looks along those lanes while the ego rolls on
    (``sim.junction.look_range_m``, at most ``max_sensor_range_m``): the follower does not
    slow for a stop to look that the recorded car did not make.
    """

    margin_m: float = 15.0
    goal_ahead_m: float = 40.0
    min_goal_ahead_m: float = 10.0
    sensor_range_m: float = 10.0
    max_sensor_range_m: float = 100.0
    keep_up: bool = True  # keep up with recorded vehicles behind the ego (a longer sensor)
    follower_behind_m: float = 30.0
    follower_lateral_lanes: float = 1.5
    follower_heading_deg: float = 30.0
    follower_horizon_s: float = 3.0
    ease_above_mps: float = 10.0
    ease_time_s: float = 0.5
    time_goal_stop: bool = True
    min_speed_mps: float = 2.0
    stop_margin_m: float = 1.0
    join_min_m: float = 6.0
    join_time_s: float = 1.0
    join_goal_m: float = 3.0
    goal_depth_m: float = 2.0
    duration_slack: float = 1.5
    duration_extra_s: float = 10.0
    plan_reference: bool = True
    reference_margin_m: float = 0.3
    reference_expansions: int = 400_000
    cusp_extra_s: float = 10.0
    road: Literal["auto", "lanelets", "none"] = "auto"
    ego_vehicle: VehicleGeometry = COMMONROAD_EGO
    dt_s: float = 0.05
    min_duration_s: float = 20.0
    max_duration_s: float = 300.0
    planner: Mapping[str, Any] = field(default_factory=_default_planner)
    crossings: bool = True  # the lanes the route crosses (junctions), for the ego to yield
    crossing_corridor_m: float = 0.3  # the corridor: the car's half width + this either side
    crossing_min_area_m2: float = 0.5  # a lane overlapping the corridor by less is not crossed
    crossing_approach_m: float = 40.0  # each crossed lane reaches back this far before its zone
    drive_on: bool = True  # a vehicle with only an initial state drives on along its lane
    drive_on_min_speed_mps: float = 0.5  # ... when its initial speed is at least this

    def __post_init__(self) -> None:
        for name in ("crossing_corridor_m", "crossing_min_area_m2", "crossing_approach_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0")
        if not (math.isfinite(self.drive_on_min_speed_mps) and self.drive_on_min_speed_mps > 0):
            raise ValueError("drive_on_min_speed_mps: must be a finite number > 0")
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0.0):
            raise ValueError("margin_m: must be a finite number >= 0")
        if not self.goal_ahead_m > 0.0:
            raise ValueError("goal_ahead_m: must be > 0")
        if self.road not in ("auto", "lanelets", "none"):
            raise ValueError("road: must be 'auto', 'lanelets' or 'none'")
        if not 0.0 < self.dt_s <= 1.0:
            raise ValueError("dt_s: must lie in (0, 1]")
        for name in ("sensor_range_m", "max_sensor_range_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"{name}: must be a finite number > 0")
        if not self.ease_time_s >= 0.0:
            raise ValueError("ease_time_s: must be >= 0")
        if not 0.0 < self.min_duration_s <= self.max_duration_s:
            raise ValueError("min_duration_s: must lie in (0, max_duration_s]")


@dataclass(frozen=True, eq=False)
class CommonRoadImport:
    """The converted scenario, the planning problem it came from, and what the import left
    out or changed (one sentence each)."""

    scenario: Scenario
    planning_problem_id: int
    notes: tuple[str, ...] = ()


def _fail(source: str, message: str) -> InputError:
    return InputError(" ".join(f"{source}: {message}".split()))


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """commonroad-io logs a warning for every deprecated element and warns on odd scenario ids;
    a converter reports through its notes instead."""
    logger = logging.getLogger("commonroad")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def _require_commonroad(source: str) -> Any:
    try:
        from commonroad.common.file_reader import CommonRoadFileReader
    except ImportError:
        raise _fail(source, "reading CommonRoad files needs the optional package commonroad-io "
                    "(pip install 'hybrid-planner[commonroad]')") from None
    return CommonRoadFileReader


def read_commonroad(path: str | Path) -> tuple[Any, Any]:
    """The commonroad-io ``(Scenario, PlanningProblemSet)`` of a file; any problem reading it is
    an :class:`InputError` naming the file."""
    source = str(path)
    p = Path(path)
    if p.is_dir():
        raise _fail(source, "is a directory, not a CommonRoad file")
    if not p.exists():
        raise _fail(source, "no such file")
    reader = _require_commonroad(source)
    try:
        with _quiet():
            cr_scenario, problems = reader(str(p)).open()
    except Exception as exc:  # the reader raises anything from ParseError to AssertionError
        text = str(exc).splitlines()[0][:160] if str(exc) else ""
        raise _fail(source, f"not a readable CommonRoad file ({type(exc).__name__}"
                    f"{': ' + text if text else ''})") from None
    return cr_scenario, problems


def planning_problem_ids(path: str | Path) -> list[int]:
    """The ids of the planning problems in a file, sorted."""
    _, problems = read_commonroad(path)
    return sorted(int(k) for k in problems.planning_problem_dict)


# ---------------------------------------------------------------------------------------------
# Helpers on plain values


def _centre_to_rear(x: float, y: float, yaw: float, v: VehicleGeometry) -> tuple[float, float]:
    shift = v.center_offset
    return x - shift * math.cos(yaw), y - shift * math.sin(yaw)


def _shapely(shape: Any) -> Any:
    """The shapely geometry of a commonroad-io shape; a ShapeGroup (2024.x has no
    ``shapely_object`` on it) is the union of its members. A circle is built here from its
    centre and radius: commonroad-io 2024.3's ``Circle.shapely_object`` has half the radius
    (its ``contains_point`` the right one); 256 vertices, within 0.02 % of the radius."""
    radius, centre = getattr(shape, "radius", None), getattr(shape, "center", None)
    if radius is not None and centre is not None:
        from shapely.geometry import Point

        return Point(float(centre[0]), float(centre[1])).buffer(float(radius), quad_segs=64)
    geom = getattr(shape, "shapely_object", None)
    if geom is not None:
        return geom
    from shapely.ops import unary_union

    return unary_union([_shapely(s) for s in getattr(shape, "shapes", [])])


def _mid_angle(a: float, b: float) -> float:
    return math.atan2(math.sin(a) + math.sin(b), math.cos(a) + math.cos(b))


def _polygons_of(geom: Any) -> list[FloatArray]:
    """Exterior rings (without the closing vertex) of every polygon in a shapely geometry."""
    if geom.is_empty:
        return []
    kind = geom.geom_type
    if kind == "Polygon":
        ring = np.asarray(geom.exterior.coords, dtype=float)[:-1]
        return [ring] if len(ring) >= 3 and geom.area > 1e-6 else []
    if kind in ("MultiPolygon", "GeometryCollection"):
        return [r for g in geom.geoms for r in _polygons_of(g)]
    return []


def _lines_of(geom: Any) -> list[FloatArray]:
    if geom.is_empty:
        return []
    if geom.geom_type == "LineString":
        pts = np.asarray(geom.coords, dtype=float)
        return [pts] if len(pts) >= 2 and geom.length > 1e-6 else []
    if geom.geom_type in ("MultiLineString", "GeometryCollection"):
        return [p for g in geom.geoms for p in _lines_of(g)]
    return []


def _dedupe(points: FloatArray, tol: float = 1e-3) -> FloatArray:
    out = [points[0]]
    for p in points[1:]:
        if math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) > tol:
            out.append(p)
    return np.asarray(out, dtype=float)


def _polyline_cut(line: FloatArray, s0: float, s1: float) -> FloatArray:
    """The piece of a polyline between arc lengths s0 < s1 (m), end points interpolated."""
    seg = np.hypot(*np.diff(line, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    inner = line[(s > s0) & (s < s1)]
    start = np.array([np.interp(s0, s, line[:, 0]), np.interp(s0, s, line[:, 1])])
    end = np.array([np.interp(s1, s, line[:, 0]), np.interp(s1, s, line[:, 1])])
    return _dedupe(np.vstack([start, inner, end]))


def _heading_at(line: FloatArray, s_at: float) -> float:
    seg = np.hypot(*np.diff(line, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    i = int(np.clip(np.searchsorted(s, s_at) - 1, 0, len(seg) - 1))
    d = line[i + 1] - line[i]
    return math.atan2(d[1], d[0])


# ---------------------------------------------------------------------------------------------
# Lanelets


@dataclass(frozen=True, eq=False)
class _Lanes:
    """The lanelet network as plain arrays: centre, left, right polylines, successors, adjacency
    (None when the side has no neighbour in the network) and polygons."""

    ids: tuple[int, ...]
    centre: dict[int, FloatArray]
    left: dict[int, FloatArray]
    right: dict[int, FloatArray]
    successors: dict[int, tuple[int, ...]]
    outer_left: dict[int, bool]
    outer_right: dict[int, bool]
    polygons: dict[int, Any]

    @classmethod
    def of(cls, network: Any) -> _Lanes:
        from shapely.geometry import Polygon

        lanelets = list(network.lanelets)
        known = {int(lt.lanelet_id) for lt in lanelets}
        c, le, ri, su, ol, orr, po = {}, {}, {}, {}, {}, {}, {}
        for lt in lanelets:
            i = int(lt.lanelet_id)
            c[i] = np.asarray(lt.center_vertices, dtype=float)
            le[i] = np.asarray(lt.left_vertices, dtype=float)
            ri[i] = np.asarray(lt.right_vertices, dtype=float)
            su[i] = tuple(int(s) for s in (lt.successor or []) if int(s) in known)
            ol[i] = lt.adj_left is None or int(lt.adj_left) not in known
            orr[i] = lt.adj_right is None or int(lt.adj_right) not in known
            poly = Polygon(np.vstack([le[i], ri[i][::-1]]))
            po[i] = poly if poly.is_valid else poly.buffer(0)
        return cls(tuple(sorted(known)), c, le, ri, su, ol, orr, po)

    def containing(self, x: float, y: float, yaw: float | None = None) -> int | None:
        """The lanelet holding the point, best aligned with ``yaw`` when several do."""
        from shapely.geometry import Point

        pt = Point(x, y)
        best, best_err = None, math.inf
        for i in self.ids:
            if not self.polygons[i].buffer(1e-6).contains(pt):
                continue
            line = self.centre[i]
            if yaw is None or len(line) < 2:
                return i
            from shapely.geometry import LineString

            s = LineString(line).project(pt)
            err = abs(wrap_angle(_heading_at(line, s) - yaw))
            if err < best_err:
                best, best_err = i, err
        return best

    def lane_width(self) -> float:
        from shapely.geometry import LineString, Point

        widths = []
        for i in self.ids:
            right = LineString(self.right[i])
            widths.append(float(np.mean([right.distance(Point(p)) for p in self.left[i]])))
        return float(np.median(widths)) if widths else 3.5

    def chain(self, first: int, toward: tuple[float, float] | None, max_length_m: float
              ) -> FloatArray:
        """Centreline of ``first`` and greedily chosen successors (the one ending nearest to
        ``toward``, else the first listed) until ``max_length_m`` or a dead end."""
        line = self.centre[first]
        length = float(np.hypot(*np.diff(line, axis=0).T).sum())
        seen = {first}
        cur = first
        while length < max_length_m:
            nxt = [s for s in self.successors[cur] if s not in seen]
            if not nxt:
                break
            if toward is not None:
                nxt.sort(key=lambda s: math.hypot(*(self.centre[s][-1] - np.asarray(toward))))
            cur = nxt[0]
            seen.add(cur)
            piece = self.centre[cur]
            line = np.vstack([line, piece[1:] if np.allclose(piece[0], line[-1]) else piece])
            length += float(np.hypot(*np.diff(piece, axis=0).T).sum())
        return _dedupe(line)

    def outer_boundaries(self) -> list[FloatArray]:
        out = [self.left[i] for i in self.ids if self.outer_left[i]]
        out += [self.right[i] for i in self.ids if self.outer_right[i]]
        return out


# ---------------------------------------------------------------------------------------------
# The conversion


def _attr(state: Any, name: str) -> Any:
    return getattr(state, name, None) if name in (getattr(state, "attributes", None) or
                                                   [name]) else None


def _interval(value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    if hasattr(value, "start") and hasattr(value, "end"):
        return float(value.start), float(value.end)
    return float(value), float(value)


def _route(cr: Any, problem: Any) -> FloatArray | None:
    """The reference path (a vehicle-centre polyline) of commonroad-route-planner: the
    shortest route with the fewest lane changes, or the survival route (the longest one ahead)
    when the goal names no lanelet; None when the planner is missing or finds no route."""
    try:
        from commonroad_route_planner.reference_path_planner import ReferencePathPlanner
        from commonroad_route_planner.route_planner import RoutePlanner
    except ImportError:
        return None
    try:
        with _quiet():
            routes = RoutePlanner(cr.lanelet_network, problem,
                                  logging_level=logging.ERROR).plan_routes()
            ref = ReferencePathPlanner(cr.lanelet_network, problem, routes,
                                       logging_level=logging.ERROR
                                       ).plan_shortest_reference_path()
    except Exception:  # the planner raises ValueError (and worse) when it finds no route
        return None
    line = _dedupe(np.asarray(ref.reference_path, dtype=float))
    return line if len(line) >= 2 else None


def drivable_area(network: Any) -> Any:
    """The union of the lanelet polygons of a commonroad-io lanelet network (shapely; seams
    between neighbours closed by a 5 cm buffer and unbuffer): its outline is the road
    boundary, which therefore never crosses a junction."""
    return _drivable_area(_Lanes.of(network))


def _route_piece(line: FloatArray, s_begin: float, region: Any) -> tuple[float, float] | None:
    """Arc lengths (along ``line``) where the route ahead of ``s_begin`` first enters and
    leaves the goal region (vehicle-centre points), or None."""
    from shapely.geometry import LineString, Point

    ls = LineString(line)
    ahead = LineString(_polyline_cut(line, s_begin, ls.length)) if ls.length > s_begin + 0.1 \
        else None
    if ahead is None:
        return None
    pieces = _lines_of(ahead.intersection(region.buffer(-0.05) if region.area > 1.0 else region))
    if not pieces:
        return None
    first = min(pieces, key=lambda q: ahead.project(Point(q[0])))
    a, b = (s_begin + ahead.project(Point(q)) for q in (first[0], first[-1]))
    return (a, b) if a <= b else (b, a)


def _drivable_area(lanes: _Lanes) -> Any:
    from shapely.ops import unary_union

    eps = 0.05
    return unary_union([lanes.polygons[i].buffer(eps) for i in lanes.ids]).buffer(-eps)


def _off_road(line: FloatArray, area: Any, v: VehicleGeometry, step_m: float = 1.0
              ) -> tuple[int, int, float]:
    """Footprints of the car centred on the polyline every ``step_m``, heading along it:
    how many leave ``area``, of how many, and the largest distance (m) a corner lies
    outside."""
    from shapely.geometry import LineString, Point, Polygon

    ls = LineString(line)
    n = max(2, int(ls.length / step_m) + 1)
    off, worst = 0, 0.0
    for s in np.linspace(0.0, ls.length, n):
        pt = ls.interpolate(s)
        yaw = _heading_at(line, min(float(s), ls.length - 1e-6))
        rx, ry = _centre_to_rear(pt.x, pt.y, yaw, v)
        corners = v.corners(rx, ry, yaw)
        if not area.buffer(0.01).contains(Polygon(corners)):
            off += 1
            worst = max(worst, *(area.distance(Point(c)) for c in corners))
    return off, n, worst


def _hermite(a: tuple[float, float, float], b: tuple[float, float, float], step_m: float
             ) -> FloatArray:
    """Points every about ``step_m`` on the cubic Hermite curve from pose ``a`` to pose ``b``
    (tangent lengths the chord), both ends included."""
    chord = math.hypot(b[0] - a[0], b[1] - a[1])
    n = max(2, math.ceil(chord / step_m) + 1)
    u = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, \
        u**3 - u**2
    pa, pb = np.array(a[:2]), np.array(b[:2])
    ta = chord * np.array([math.cos(a[2]), math.sin(a[2])])
    tb = chord * np.array([math.cos(b[2]), math.sin(b[2])])
    return np.asarray(h00 * pa + h10 * ta + h01 * pb + h11 * tb, dtype=float)


def _stop_speed(v: VehicleGeometry, sensor_range_m: float, decel_mps2: float,
                margin_m: float) -> float:
    """The fastest speed (m/s) at which the ego stops, braking at ``decel_mps2``, before
    anything its sensor (at the rear axle) first sees ``sensor_range_m`` away: the range
    left ahead of the front bumper, less ``margin_m``."""
    ahead = sensor_range_m - (v.length - v.rear_overhang) - margin_m
    return math.sqrt(2.0 * decel_mps2 * ahead) if ahead > 0 else 0.5


def _sensor_for(v: VehicleGeometry, speed_mps: float, max_range_m: float) -> float:
    """The shortest LiDAR range (m, at most ``max_range_m``) from whose reach along the path
    the closed loop's own rule stops the ego from ``speed_mps``: its danger check's braking,
    reaction and buffer (``sim.danger.stopping_speed``), the sensor at the rear axle."""
    from ..sim.danger import DangerParams

    d = DangerParams()
    reach = (speed_mps * d.reaction_s + speed_mps**2 / (2.0 * d.braking_mps2)
             + d.stop_buffer_m)
    return min(math.ceil(reach + (v.length - v.rear_overhang)), max_range_m)


def _followers(cr: Any, t0: int, dt: float, ego: tuple[float, float, float], lateral_m: float,
               p: CommonRoadParams) -> list[tuple[int, float]]:
    """The recorded vehicles that follow the ego at the start: centre at most
    ``p.follower_behind_m`` behind the ego's centre along its heading and ``lateral_m`` beside
    it, heading within ``p.follower_heading_deg`` of it. Each with the fastest speed of its
    recording over the first ``p.follower_horizon_s``."""
    x0, y0, h0 = ego
    ux, uy = math.cos(h0), math.sin(h0)
    out: list[tuple[int, float]] = []
    for ob in cr.dynamic_obstacles:
        states = [ob.initial_state]
        traj = getattr(getattr(ob, "prediction", None), "trajectory", None)
        if traj is not None:
            states += list(traj.state_list)
        rows = [(int(st.time_step), *(float(v) for v in st.position),
                 float(getattr(st, "orientation", 0.0) or 0.0))
                for st in states if t0 <= int(st.time_step) <= t0 + p.follower_horizon_s / dt]
        if len(rows) < 2 or rows[0][0] != t0:
            continue
        arr = np.asarray(rows, dtype=float)
        dx, dy = arr[0, 1] - x0, arr[0, 2] - y0
        lon, lat = dx * ux + dy * uy, -dx * uy + dy * ux
        turn = abs(math.remainder(arr[0, 3] - h0, math.tau))
        if not (-p.follower_behind_m <= lon < 0.0 and abs(lat) <= lateral_m
                and turn <= math.radians(p.follower_heading_deg)):
            continue
        speeds = np.hypot(*np.diff(arr[:, 1:3], axis=0).T) / (np.diff(arr[:, 0]) * dt)
        out.append((int(ob.obstacle_id), round(float(speeds.max()), 2)))
    return out


def _longer_sensor(v: VehicleGeometry, speed_mps: float, sensor_range_m: float,
                   v_stop: float, p: CommonRoadParams, notes: list[str], why: str
                   ) -> tuple[float, float]:
    """The sensor range and the speed the loop stops from within it, once the scene states
    the shortest sensor from which the loop stops the ego from ``speed_mps`` (at most
    ``p.max_sensor_range_m``; a longer one already stated is kept), with a note saying
    ``why``."""
    if p.max_sensor_range_m <= sensor_range_m:
        return sensor_range_m, v_stop
    longer = _sensor_for(v, speed_mps, p.max_sensor_range_m)
    if longer <= sensor_range_m:
        return sensor_range_m, v_stop
    notes.append(f"sensor: range {longer:g} m instead of {p.sensor_range_m:g}: {why}, and the "
                 f"ego must stop within what it sees (at most {p.max_sensor_range_m:g} m; "
                 "automotive LiDARs reach 100 m and more)")
    return longer, max(v_stop, _loop_stop_speed(v, longer))


def _junction_look_m(path: FloatArray, goal: Pose, crossings: list[Crossing],
                     v: VehicleGeometry, speed0: float, desired: float) -> float:
    """The sensor range (m) from which the closed loop's junction gate (its default
    ``JunctionParams``) crosses every passage of the route whose traffic goes first without a
    stop to look (``sim.junction.look_range_m``): the first passage ahead decided at the
    start speed ``speed0``, the later ones at ``desired``."""
    from ..sim.danger import DangerParams
    from ..sim.junction import JunctionParams, look_range_m, passages
    from ..sim.loop import reference_to_goal

    ref = reference_to_goal(np.asarray(path, dtype=float), goal, DangerParams().path_step_m)
    jp = JunctionParams()
    ahead = [q for q in passages(ref, crossings, v, jp) if q.stop_s >= 0.0]
    return max((look_range_m(q, speed0 if k == 0 else desired, desired, jp)
                for k, q in enumerate(ahead)), default=0.0)


def _loop_stop_speed(v: VehicleGeometry, sensor_range_m: float) -> float:
    """The speed the closed loop's danger check allows with a ``sensor_range_m`` LiDAR at the
    rear axle (``sim.danger.stopping_speed`` of its reach along the path)."""
    from ..sim.danger import DangerParams, stopping_speed

    return stopping_speed(sensor_range_m - (v.length - v.rear_overhang), DangerParams())


def _ease(line: FloatArray, sigma_m: float, step_m: float = 0.25) -> FloatArray:
    """``line`` resampled every ``step_m`` and smoothed along its length by a Gaussian of
    ``sigma_m`` (its ends mirrored, so they stay where they are)."""
    d = np.hypot(*np.diff(line, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(d)])
    t = np.arange(0.0, s[-1], step_m)
    q = np.column_stack([np.interp(t, s, line[:, 0]), np.interp(t, s, line[:, 1])])
    n = min(int(3.0 * sigma_m / step_m), len(q) - 1)
    if n < 1:
        return np.asarray(line, dtype=float)
    k = np.exp(-0.5 * (np.arange(-n, n + 1) * step_m / sigma_m) ** 2)
    k /= k.sum()
    pad = np.vstack([2.0 * q[0] - q[n:0:-1], q, 2.0 * q[-1] - q[-2:-n - 2:-1]])
    return np.column_stack([np.convolve(pad[:, 0], k, "valid"),
                            np.convolve(pad[:, 1], k, "valid")])


def convert_commonroad(path: str | Path, planning_problem_id: int | None = None,
                       params: CommonRoadParams | None = None) -> CommonRoadImport:
    """Import one planning problem of a CommonRoad file (the lowest id when none is given).

    Raises :class:`InputError` naming the file for an unreadable file, a missing planning
    problem, or a start in collision; the returned scenario is validated exactly as
    ``load_scenario`` validates the written file.
    """
    from shapely.geometry import LineString, Point, Polygon, box

    from ..control.velocity import VelocityParams
    from ..scenario.io import scenario_from_dict
    from ..scenario.model import SensorSpec
    from ..sim.danger import DangerParams
    from ..vehicle import VehicleLimits

    p = params or CommonRoadParams()
    source = str(path)
    cr, problems = read_commonroad(path)
    table = problems.planning_problem_dict
    ids = sorted(int(k) for k in table)
    if not ids:
        raise _fail(source, "has no planning problem (the ego's start and goal)")
    if planning_problem_id is None:
        pid = ids[0]
    elif planning_problem_id in ids:
        pid = planning_problem_id
    else:
        raise _fail(source, f"has no planning problem {planning_problem_id} (it has "
                    f"{', '.join(map(str, ids))})")
    problem = table[pid]
    dt = float(cr.dt)
    notes: list[str] = []
    lanes = _Lanes.of(cr.lanelet_network)
    drivable = _drivable_area(lanes) if lanes.ids else None
    ev = p.ego_vehicle

    # Start (centre -> rear axle).
    init = problem.initial_state
    sx_c, sy_c = (float(v) for v in init.position)
    syaw = float(wrap_angle(float(init.orientation)))
    sx, sy = _centre_to_rear(sx_c, sy_c, syaw, ev)
    t0 = int(getattr(init, "time_step", 0) or 0)
    speed0 = abs(float(getattr(init, "velocity", 0.0) or 0.0))

    # Goal state, its time and speed intervals.
    goal_states = list(problem.goal.state_list)
    gstate = next((s for s in goal_states if _attr(s, "position") is not None),
                  goal_states[0] if goal_states else None)
    tgoal = _interval(_attr(gstate, "time_step")) if gstate is not None else None
    vgoal = _interval(_attr(gstate, "velocity")) if gstate is not None else None

    # Desired speed: the recorded start speed, inside the goal's speed interval, capped by
    # what the sensor lets the ego stop within.
    limits = VehicleLimits()
    v_stop = _stop_speed(ev, p.sensor_range_m, limits.max_decel_mps2, p.stop_margin_m)
    sensor_range = p.sensor_range_m
    wish = speed0 if speed0 >= p.min_speed_mps else p.min_speed_mps
    if vgoal is not None and vgoal[1] > 0.0:
        wish = min(max(wish, vgoal[0]), vgoal[1])
    desired = round(max(min(wish, v_stop, MAX_SPEED_MPS), 0.5), 2)
    if desired < wish - 0.005:
        notes.append(f"ego: desired speed {desired:.1f} m/s instead of {wish:.1f} (the recorded "
                     f"start speed{' in the goal speed interval' if vgoal else ''}): the "
                     f"fastest at which it stops within its {p.sensor_range_m:g} m sensor "
                     f"range braking at {limits.max_decel_mps2:g} m/s^2")
    if speed0 > MAX_SPEED_MPS:
        notes.append(f"ego: start speed {speed0:.1f} m/s clipped to the format's "
                     f"{MAX_SPEED_MPS:g} m/s")
    followers = _followers(cr, t0, dt, (sx_c, sy_c, syaw),
                           p.follower_lateral_lanes * lanes.lane_width() if lanes.ids else 5.0,
                           p) if p.keep_up else []
    follower: tuple[int, float] | None = None  # a recorded vehicle driving behind the ego
    if followers:
        # Recorded vehicles close behind the ego, heading its way, do not slow for it: the
        # ego keeps up with them (and with its own recorded start speed), and the scene
        # states the sensor from which the loop stops it from that speed.
        fid, fspeed = max(followers, key=lambda f: f[1])
        if fspeed >= p.min_speed_mps:
            follower = fid, fspeed
        keep = min(max(speed0, fspeed), MAX_SPEED_MPS)
        if vgoal is not None and vgoal[1] > 0.0:
            keep = min(keep, vgoal[1])
        if keep > desired + 0.005:
            if keep > v_stop:
                sensor_range, v_stop = _longer_sensor(
                    ev, keep, sensor_range, v_stop, p, notes,
                    f"recorded vehicle {fid} follows the ego at up to {fspeed:.1f} m/s and does "
                    f"not slow for it; the ego keeps up at {keep:.1f} m/s")
            faster = round(min(keep, v_stop), 2)
            if faster > desired:
                notes.append(f"ego: desired speed {faster:.1f} m/s instead of {desired:.1f}: "
                             f"it keeps up with recorded vehicle {fid} behind it (up to "
                             f"{fspeed:.1f} m/s) and its own recorded start speed "
                             f"({speed0:.1f} m/s)")
                desired = faster

    # Route (vehicle centres) from the route planner, cut at the start.
    start_lane = lanes.containing(sx_c, sy_c, syaw) if lanes.ids else None
    full = _route(cr, problem) if start_lane is not None else None
    if full is None and start_lane is not None:
        full = lanes.chain(start_lane, None, 500.0)
        notes.append("reference path: the route planner found no route; the lanelet "
                     "centrelines ahead of the start")
    s_begin = LineString(full).project(Point(sx_c, sy_c)) if full is not None else 0.0

    gpos = _attr(gstate, "position") if gstate is not None else None
    gyaw: float | None = None
    orient = _interval(_attr(gstate, "orientation")) if gstate is not None else None
    if orient is not None:
        gyaw = _mid_angle(*orient)
    route: FloatArray | None = None
    timed = False  # the goal point was chosen for the goal's time window
    if gpos is not None:
        region = _shapely(gpos)
        through = _route_piece(full, s_begin, region) if full is not None else None
        if through is not None and full is not None and (not cr.static_obstacles or _piece_clear(
                full, through, ev, cr.static_obstacles, t0)):
            assert full is not None
            s_in, s_out = through
            depth = min(p.goal_depth_m, 0.5 * (s_out - s_in))
            s_goal = 0.5 * (s_in + s_out)  # the middle of the route's piece in the region
            if tgoal is not None and tgoal[1] > t0:
                # The goal has a time window: the ego must be inside the region then. Fast
                # enough to be ``depth`` inside it before the window closes.
                timed = True
                t_open, t_close = ((tgoal[0] - t0) * dt, (tgoal[1] - t0) * dt)
                needed = round(1.2 * (s_in + depth - s_begin) / t_close, 2)
                if vgoal is not None and vgoal[1] > 0.0:
                    needed = min(needed, vgoal[1])
                if needed > desired:
                    faster = round(min(needed, v_stop, MAX_SPEED_MPS), 2)
                    if faster < needed:
                        # The goal's time window asks for more speed than the sensor lets
                        # the ego stop from: the scene states a longer sensor.
                        want = min(needed, MAX_SPEED_MPS)
                        sensor_range, v_stop = _longer_sensor(
                            ev, want, sensor_range, v_stop, p, notes,
                            f"the goal's time window needs {want:.1f} m/s")
                        faster = round(min(needed, v_stop, MAX_SPEED_MPS), 2)
                    if faster > desired:
                        notes.append(f"ego: desired speed {faster:.1f} m/s instead of "
                                     f"{desired:.1f}: the goal region lies "
                                     f"{s_in - s_begin:.0f} m ahead, to be reached by its time "
                                     f"step {tgoal[1]:g}")
                    if faster < needed:
                        notes.append(f"ego: the goal region {s_in - s_begin:.0f} m ahead by "
                                     f"its time step {tgoal[1]:g} needs 1.2 x "
                                     f"{needed / 1.2:.1f} m/s, more than the ego can stop "
                                     "within its sensor range or drive")
                    desired = max(faster, desired)
                    if desired > p.ease_above_mps and p.ease_time_s > 0.0:
                        # Faster than the paper's sensor allows: a route's kinks (a lane change
                        # of the route planner over a few metres) would slow the ego to a
                        # crawl from far ahead; eased over ease_time_s of driving, where the
                        # car centred on it stays on the lanelets as on the route.
                        eased = _ease(full, p.ease_time_s * desired)
                        if drivable is None or _off_road(eased, drivable, ev)[0] <= \
                                _off_road(full, drivable, ev)[0]:
                            dev = max(LineString(eased).distance(Point(q)) for q in full)
                            full = eased
                            s_begin = LineString(full).project(Point(sx_c, sy_c))
                            through = _route_piece(full, s_begin, region) or through
                            s_in, s_out = through
                            depth = min(p.goal_depth_m, 0.5 * (s_out - s_in))
                            s_goal = 0.5 * (s_in + s_out)
                            notes.append(f"reference path: the route eased over "
                                         f"{p.ease_time_s * desired:.1f} m (a Gaussian of "
                                         f"{p.ease_time_s:g} s at {desired:.1f} m/s; at most "
                                         f"{dev:.2f} m from the route): the ego drives faster "
                                         f"than {p.ease_above_mps:g} m/s")

                def s_at(t: float) -> float:  # along the route at desired speed, from speed0
                    a = limits.max_accel_mps2 if desired > speed0 else -limits.max_decel_mps2
                    t_ramp = min(t, (desired - speed0) / a)
                    return s_begin + speed0 * t_ramp + 0.5 * a * t_ramp**2 + desired * (
                        t - t_ramp)

                def t_at(s_: float) -> float:
                    lo, hi = 0.0, 1.0
                    while s_at(hi) < s_ and hi < 1e4:
                        hi *= 2.0
                    for _ in range(60):
                        lo, hi = ((lo + hi) / 2, hi) if s_at((lo + hi) / 2) < s_ else \
                            (lo, (lo + hi) / 2)
                    return hi

                if t_at(s_in + depth) >= t_open and 1.2 * t_at(s_goal) <= t_close:
                    timed = False  # the window is open on arrival: the middle is fine
                else:
                    # where the ego is when the window closes, plus its stop: still driving
                    # (in the region) while the window is open
                    stop = desired**2 / (2.0 * VelocityParams().goal_decel_mps2)
                    s_goal = min(max(s_at(t_close) + stop, s_in + depth), s_out - depth)
                    notes.append(f"goal: {s_goal - s_begin:.1f} m along the route, "
                                 f"{s_goal - s_in:.1f} m inside the goal region: where the ego "
                                 f"at {desired:.1f} m/s is at time step {tgoal[1]:g}, plus its "
                                 f"stop ({stop:.1f} m), within the region")
            q = LineString(full).interpolate(s_goal)
            gx_c, gy_c = float(q.x), float(q.y)  # where the route runs through the region
        else:
            gx_c, gy_c = _goal_point(region, gyaw if gyaw is not None else syaw, ev,
                                     cr.static_obstacles, t0)
    elif full is not None:
        # A time-only goal: where the ego driving at its desired speed is at the goal time.
        # Past the goal time at cruise, then the stop: the ego is still driving with the
        # traffic (which follows it) when the goal time comes.
        t_end = (tgoal[1] - t0) * dt if tgoal is not None else p.goal_ahead_m / desired
        length = LineString(full).length
        stop = desired**2 / (2.0 * VelocityParams().goal_decel_mps2) if p.time_goal_stop \
            else 0.0
        ahead = min(max(desired * t_end + stop, p.min_goal_ahead_m), length - s_begin - 0.5)
        route = _polyline_cut(full, s_begin, s_begin + ahead)
        gx_c, gy_c = (float(v) for v in route[-1])
        gyaw = gyaw if gyaw is not None else _heading_at(full, s_begin + ahead - 1e-3)
        notes.append(f"goal: time-only (time step {tgoal[1]:g}); placed {ahead:.1f} m along the "
                     f"route: where the ego at {desired:.1f} m/s is at that time, plus its "
                     f"stop ({stop:.1f} m)" if tgoal
                     else f"goal: none; placed {ahead:.1f} m along the route")
    else:
        gx_c = sx_c + p.goal_ahead_m * math.cos(syaw)
        gy_c = sy_c + p.goal_ahead_m * math.sin(syaw)
        notes.append(f"goal: no position and no lane; placed {p.goal_ahead_m:g} m straight "
                     "ahead")
    if orient is not None and full is not None and gyaw is not None \
            and LineString(full).distance(Point(gx_c, gy_c)) < 2.0:
        # A wide orientation interval (a lane's +-1 rad): the lane's own heading at the goal
        # when the interval holds it, not the interval's middle, which would end the path in
        # a kink that a fast ego slows for from far ahead.
        lane_yaw = _heading_at(full, LineString(full).project(Point(gx_c, gy_c)))
        if math.remainder(lane_yaw - orient[0], math.tau) % math.tau <= orient[1] - orient[0] \
                and abs(math.remainder(lane_yaw - gyaw, math.tau)) > 1e-3:
            notes.append(f"goal: heading {math.degrees(lane_yaw):.1f} deg, the lane's at the "
                         f"goal, inside the goal's orientation interval (its middle: "
                         f"{math.degrees(gyaw):.1f} deg)")
            gyaw = lane_yaw
    if gyaw is None:
        line = None
        if full is not None and LineString(full).distance(Point(gx_c, gy_c)) < 2.0:
            line = full
        else:
            lane = lanes.containing(gx_c, gy_c) if lanes.ids else None
            line = lanes.centre[lane] if lane is not None else None
        if line is not None:
            gyaw = _heading_at(line, LineString(line).project(Point(gx_c, gy_c)))
            notes.append("goal: no orientation; the heading of the lane at the goal")
        else:
            gyaw = math.atan2(gy_c - sy_c, gx_c - sx_c)
            notes.append("goal: no orientation and no lane; heading from the start to the goal")
    gyaw = float(wrap_angle(gyaw))
    gx, gy = _centre_to_rear(gx_c, gy_c, gyaw, ev)

    # Reference path: the route between start and goal, else the straight segment.
    if route is None and full is not None:
        cl = LineString(full)
        if cl.distance(Point(gx_c, gy_c)) < lanes.lane_width():
            s1 = cl.project(Point(gx_c, gy_c))
            if s1 > s_begin + 1.0:
                route = _polyline_cut(full, s_begin, s1)
        if route is None:
            notes.append("reference path: the goal is not on the route; the straight segment")
    straight = route is None
    if route is not None and len(route) >= 2:
        if drivable is not None:
            off, n, worst = _off_road(route, drivable, ev)
            if off:
                notes.append(f"reference path: the car centred on it leaves the lanelets at "
                             f"{off} of {n} points (up to {worst:.2f} m); the planner in the "
                             "loop finds its way around")
        # The rear axle runs b behind the centre along the route: the inner waypoints are the
        # route's points from the start's rear axle to the goal's, resampled every
        # path_step_m (the loop's pose spacing). Uniform spacing matters: the loop gives each
        # waypoint segment one heading, so a thinned polyline (a kink of 0.1-0.2 rad every
        # few metres) makes the front-axle reference jump sideways by wheelbase x kink at
        # every vertex, and Stanley steer to full lock at 9 m/s. The start rarely lies on
        # the lane's centre (0.5 m off is common): the first ``join`` metres are a cubic
        # Hermite curve from the start pose into the route, so that no kink at the start asks
        # for a steering jump either.
        b = ev.center_offset
        rl = LineString(route)
        step = DangerParams().path_step_m
        # ... and the last ``join_goal_m`` another one into the goal pose (whose heading, from
        # the goal state, may differ from the lane's by a few degrees).
        s_end = rl.length - b - p.join_goal_m  # the goal's rear axle is at length - b
        join = min(max(p.join_min_m, p.join_time_s * speed0), max(s_end, 0.0))
        if join > step:
            jp = rl.interpolate(join)
            head = _heading_at(route, min(join, rl.length - 1e-6))
            inner = [tuple(q) for q in _hermite((sx, sy, syaw), (jp.x, jp.y, head), step)[1:]]
        else:
            inner, join = [], 1.0 - b
        along = np.arange(join + step, s_end, step)
        inner += [(p_.x, p_.y) for p_ in (rl.interpolate(float(s_)) for s_ in along)]
        if len(along) and s_end > join:
            last = float(along[-1])
            inner += [tuple(q) for q in _hermite(
                (inner[-1][0], inner[-1][1], _heading_at(route, last)), (gx, gy, gyaw),
                step)[1:-1]]
        path_pts = _dedupe(np.array([[sx, sy], *inner, [gx, gy]], dtype=float))
    else:
        path_pts = np.array([[sx, sy], [gx, gy]], dtype=float)
    if len(path_pts) < 2:
        raise _fail(source, f"planning problem {pid}: start and goal coincide")
    route_length = float(np.hypot(*np.diff(path_pts, axis=0).T).sum())
    if gpos is not None and tgoal is not None and tgoal[1] > t0 and not timed:
        # fast enough to be in the goal region before its time window closes
        needed = round(1.2 * route_length / ((tgoal[1] - t0) * dt), 2)
        if vgoal is not None and vgoal[1] > 0.0:
            needed = min(needed, vgoal[1])  # the goal's speed interval comes first
        faster = round(min(needed, v_stop, MAX_SPEED_MPS), 2)
        if needed > desired and faster > desired + 0.005:
            notes.append(f"ego: desired speed {faster:.1f} m/s instead of {desired:.1f}: "
                         f"{route_length:.0f} m to the goal before its time step {tgoal[1]:g}"
                         + (" needs 1.2 x " f"{route_length / ((tgoal[1] - t0) * dt):.1f} m/s, "
                            "more than it can stop within its sensor range or drive"
                            if faster < needed else ""))
            desired = faster

    # Duration: the route at the desired speed, with slack (and the goal's time if later).
    duration_s = p.duration_slack * route_length / desired + p.duration_extra_s
    why = (f"{route_length:.0f} m at {desired:.1f} m/s x {p.duration_slack:g} + "
           f"{p.duration_extra_s:g} s")
    if tgoal is not None and (tgoal[0] - t0) * dt + p.duration_extra_s > duration_s \
            and gpos is not None:
        duration_s = (tgoal[0] - t0) * dt + p.duration_extra_s
        why = f"the goal's earliest time step {tgoal[0]:g} + {p.duration_extra_s:g} s"
    duration_s = min(duration_s, p.max_duration_s)
    duration_s = round(duration_s, 1)
    notes.append(f"duration: {duration_s:g} s ({why})")

    # Window around the planning problem.
    start_fp = ev.corners(sx, sy, syaw)
    goal_fp = ev.corners(gx, gy, gyaw)
    pts = np.vstack([start_fp, goal_fp, path_pts])
    lo = pts.min(axis=0) - p.margin_m
    hi = pts.max(axis=0) + p.margin_m
    window = box(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    start_poly = Polygon(start_fp)

    # Static obstacles.
    statics: list[PolygonObstacle | BoxObstacle] = []
    static_ids: list[int] = []
    static_polys: list[Any] = []
    has_road_boundary_obstacles = False
    for ob in cr.static_obstacles:
        kind = getattr(getattr(ob, "obstacle_type", None), "name", "")
        has_road_boundary_obstacles |= kind == "ROAD_BOUNDARY"
        occ = ob.occupancy_at_time(t0) or ob.occupancy_at_time(ob.initial_state.time_step)
        geom = _shapely(getattr(occ, "shape", occ))
        for ring in _polygons_of(geom.intersection(window)):
            if Polygon(ring).intersects(start_poly):
                raise _fail(source, f"planning problem {pid}: the ego's start footprint touches "
                            f"static obstacle {ob.obstacle_id}")
            statics.append(PolygonObstacle(readonly(ring)))
            static_ids.append(int(ob.obstacle_id))
            static_polys.append(Polygon(ring))

    # Dynamic obstacles over the whole drive: from where they first are inside the window
    # (appear_s) to where they leave it.
    t_last = duration_s
    candidates: list[tuple[int, VehicleGeometry, FloatArray, float]] = []
    never_inside = 0
    driven_on: list[int] = []
    recorded_any = False  # a dynamic obstacle with a recorded trajectory
    # What stands in an interactive scenario's lanes (static obstacles, and vehicles with only
    # an initial state slower than drive_on_min_speed_mps: a queue, parked cars): a vehicle
    # that drives on stops behind it.
    standing: list[Any] = list(static_polys)
    for ob in cr.dynamic_obstacles:
        if getattr(getattr(ob, "prediction", None), "trajectory", None) is None and abs(float(
                getattr(ob.initial_state, "velocity", 0.0) or 0.0)) < p.drive_on_min_speed_mps:
            g0 = _traffic_geometry(ob)
            yaw0 = float(getattr(ob.initial_state, "orientation", 0.0) or 0.0)
            px, py = (float(c) for c in ob.initial_state.position)
            standing.append(Polygon(g0.corners(*_centre_to_rear(px, py, yaw0, g0), yaw0)))
    for ob in cr.dynamic_obstacles:
        oid = int(ob.obstacle_id)
        geometry = _traffic_geometry(ob)
        origin_shift = float(getattr(ob.obstacle_shape, "origin_x_shift", 0.0) or 0.0)
        states = [ob.initial_state]
        traj = getattr(getattr(ob, "prediction", None), "trajectory", None)
        if traj is not None:
            states += list(traj.state_list)
            recorded_any = True
        elif p.drive_on and lanes.ids:
            # An interactive scenario's vehicle (only its initial state: a traffic simulation
            # moves it) drives on along its lane at its initial speed, not parked there.
            ahead = _drive_on(lanes, ob.initial_state, geometry, standing, t0, dt,
                              t_last + dt, p.drive_on_min_speed_mps)
            if ahead:
                states += ahead
                driven_on.append(oid)
        rows: list[list[float]] = []
        for st in states:
            ts = int(st.time_step)
            if ts < t0:
                continue
            t = (ts - t0) * dt
            if t > t_last + dt:
                break
            yaw = float(getattr(st, "orientation", 0.0) or 0.0)
            cx, cy = (float(v) for v in st.position)
            # commonroad-io >= 2025 may put the state's reference point off the rectangle's
            # centre (origin_x_shift, along the heading); older shapes are centred.
            cx -= origin_shift * math.cos(yaw)
            cy -= origin_shift * math.sin(yaw)
            rx, ry = _centre_to_rear(cx, cy, yaw, geometry)
            if not window.contains(Polygon(geometry.corners(rx, ry, yaw))):
                if rows:
                    break  # it left the window
                continue  # not yet in it
            rows.append([t, rx, ry, yaw])
        if not rows:
            never_inside += 1
            continue
        arr = np.asarray(rows, dtype=float)
        arr[:, 3] = np.unwrap(arr[:, 3])  # continuous yaw, so replay interpolates correctly
        v0 = abs(float(getattr(ob.initial_state, "velocity", 0.0) or 0.0))
        candidates.append((oid, geometry, arr, v0))
    # An interactive scenario (no recorded trajectory: CommonRoad's interactive benchmark has
    # a traffic simulation move its vehicles, reacting to the ego): the vehicles driven on
    # react as well (the reactive replay's IDM along their lanes); nothing is recorded that a
    # recorded replay could stay true to.
    interactive = "reactive" if driven_on and not recorded_any else "recorded"
    if driven_on:
        notes.append(f"{len(driven_on)} dynamic obstacle(s) with only an initial state and a "
                     f"speed of {p.drive_on_min_speed_mps:g} m/s or more (an interactive "
                     "scenario's traffic, which a simulation moves) drive on along their lanes "
                     "at that speed (lanelet successors, the first listed; stopping 2 m "
                     "behind what stands in the way), replayed"
                     + (" reactive (no vehicle of the file has a recorded trajectory)"
                        if interactive == "reactive" else "")
                     + ": " + ", ".join(map(str, driven_on)))
    if never_inside:
        notes.append(f"{never_inside} dynamic obstacle(s) never inside the window during the "
                     "drive left out")

    # Which recorded vehicles stand still (static boxes), and which collide in the recording.
    def moves(arr: FloatArray) -> bool:
        return len(arr) >= 2 and len(_dedupe(arr[:, 1:3])) >= 2

    def fp_at(geometry: VehicleGeometry, arr: FloatArray, k: int) -> FloatArray:
        return geometry.corners(arr[k, 1], arr[k, 2], arr[k, 3])

    parked = [c for c in candidates if not moves(c[2])]
    moving = [c for c in candidates if moves(c[2])]
    blocked = [*static_polys, *(Polygon(fp_at(g, a, 0)) for _, g, a, _ in parked)]
    blocked_ids = [*static_ids, *(oid for oid, *_ in parked)]
    left_out: dict[int, str] = {}
    from shapely import STRtree

    tree = STRtree(blocked) if blocked else None
    for oid, g, arr, _ in moving:
        for k in range(len(arr) if tree is not None else 0):
            fpp = Polygon(fp_at(g, arr, k))
            near = tree.query(fpp, predicate="intersects") if tree is not None else []
            if len(near):
                how = "driving on along its lane it" if oid in driven_on else \
                    "its recorded trajectory"
                left_out[oid] = (f"{how} runs into static obstacle "
                                 f"{blocked_ids[int(min(near))]} at {arr[k, 0]:.1f} s")
                break

    def reach(g: VehicleGeometry, arr: FloatArray) -> tuple[float, float, float, float]:
        r = math.hypot(g.length, g.width)
        return (float(arr[:, 1].min()) - r, float(arr[:, 2].min()) - r,
                float(arr[:, 1].max()) + r, float(arr[:, 2].max()) + r)

    boxes = [reach(g, arr) for _, g, arr, _ in moving]
    for a in range(len(moving)):
        for b in range(a + 1, len(moving)):
            ba, bb = boxes[a], boxes[b]
            if ba[0] > bb[2] or bb[0] > ba[2] or ba[1] > bb[3] or bb[1] > ba[3]:
                continue  # never near each other
            (ia, ga, aa, _), (ib, gb, ab, _) = moving[a], moving[b]
            tb = {round(t / dt): k for k, t in enumerate(ab[:, 0])}
            for k, t in enumerate(aa[:, 0]):
                j = tb.get(round(t / dt))
                if j is not None and convex_polygons_intersect(fp_at(ga, aa, k),
                                                               fp_at(gb, ab, j)):
                    where = "driving on along their lanes" if ia in driven_on \
                        or ib in driven_on else "in the recording"
                    for me, other in ((ia, ib), (ib, ia)):
                        left_out.setdefault(me, f"it collides with dynamic obstacle {other} "
                                                f"{where} at {t:.1f} s")
                    break
    agent_fps: list[FloatArray] = [start_fp]
    vehicles: list[TrafficVehicle] = []
    for oid, geometry, arr, v0 in candidates:
        if oid in left_out:
            notes.append(f"dynamic obstacle {oid} left out: {left_out[oid]}")
            continue
        fp = fp_at(geometry, arr, 0)
        appear = float(arr[0, 0])
        if appear == 0.0:
            fpp = Polygon(fp)
            clash = next((f"static obstacle {static_ids[k]}" for k, s in enumerate(static_polys)
                          if fpp.intersects(s)), None)
            if clash is None and any(convex_polygons_intersect(fp, a) for a in agent_fps):
                clash = "the ego or another vehicle"
            if clash is not None:
                notes.append(f"dynamic obstacle {oid} left out: it starts on {clash}")
                continue
        if not moves(arr):
            yaw0 = float(wrap_angle(arr[0, 3]))
            c = geometry.center_offset
            statics.append(BoxObstacle(arr[0, 1] + c * math.cos(yaw0),
                                       arr[0, 2] + c * math.sin(yaw0),
                                       geometry.length, geometry.width, yaw0))
            static_ids.append(oid)
            notes.append(f"dynamic obstacle {oid} does not move in the window: a static box")
            agent_fps.append(fp)
            continue
        vpath = _dedupe(arr[:, 1:3])
        duration = float(arr[-1, 0] - arr[0, 0])
        travelled = float(np.hypot(*np.diff(vpath, axis=0).T).sum())
        if v0 > MAX_SPEED_MPS:
            notes.append(f"dynamic obstacle {oid}: start speed {v0:.1f} m/s clipped to the "
                         f"format's {MAX_SPEED_MPS:g} m/s (its trajectory is replayed "
                         "unchanged)")
        if appear > 0.0:
            notes.append(f"dynamic obstacle {oid} enters the window at {appear:.1f} s")
        vehicles.append(TrafficVehicle(
            id=f"cr{oid}",
            pose=Pose(float(arr[0, 1]), float(arr[0, 2]), float(wrap_angle(arr[0, 3]))),
            path=readonly(vpath),
            speed=min(v0, MAX_SPEED_MPS),
            desired_speed=min(travelled / duration, MAX_SPEED_MPS) if duration > 0 else 0.0,
            vehicle=geometry,
            trajectory=readonly(arr),
            appear_s=appear,
        ))
        if appear == 0.0:
            agent_fps.append(fp)

    # Road boundaries: the outline of the drivable area (the union of the lanelets).
    boundaries: list[FloatArray] = []
    goal_lane = lanes.containing(gx_c, gy_c) if lanes.ids else None
    keep_road = p.road == "lanelets" or (
        p.road == "auto" and bool(lanes.ids) and not has_road_boundary_obstacles
        and start_lane is not None and goal_lane is not None)
    if p.road == "auto" and lanes.ids and not keep_road:
        notes.append("road: lanelet boundaries not kept (the drivable area is modelled by "
                     "ROAD_BOUNDARY obstacles, or the start or goal lies off the lanelets)")
    if keep_road and drivable is not None:
        from shapely.ops import unary_union

        blockers = unary_union([Polygon(f).buffer(0.05) for f in [*agent_fps, goal_fp]])
        outline = drivable.boundary.intersection(window)
        kept = outline.difference(blockers)
        if kept.length < outline.length - 1e-6:
            notes.append(f"road: {outline.length - kept.length:.1f} m of road boundary under a "
                         "start or goal footprint dropped")
        for piece in _lines_of(kept):
            line = _dedupe(piece)
            if len(line) >= 2:
                boundaries.append(readonly(line))
    road = Road(lane_width=lanes.lane_width(), boundaries=tuple(boundaries)) if boundaries \
        else None

    regions = _goal_regions(goal_states, t0, dt)
    if regions:
        notes.append(f"goal: reached in the CommonRoad goal ({len(regions)} region(s): the "
                     "vehicle centre in the position, and the orientation, velocity and time "
                     "intervals where given, at the file's time steps); the goal pose lies "
                     "in it")
    elif gpos is not None:
        notes.append("goal: some goal states have no position; reached at the goal pose")

    crossings: list[Crossing] = []
    if p.crossings and route is not None and len(route) >= 2 and lanes.ids:
        crossings = _crossings(cr.lanelet_network, lanes, route, ev, p)
        if crossings:
            notes.append(f"junction: the route crosses {len(crossings)} other lane(s); the ego "
                         "yields there to vehicles on the lanes leading in (ego.crossings)")
    if follower is not None and crossings and sensor_range < p.max_sensor_range_m:
        # The recorded follower does not slow for the ego either where a junction's lanes go
        # first: a stop to look that the recorded car did not make has it drive into the ego.
        # The scene states the sensor from which the loop's junction gate looks while the
        # ego rolls on (sim.junction.look_range_m).
        from ..sim.junction import JunctionParams

        look = _junction_look_m(path_pts, Pose(gx, gy, gyaw), crossings, ev,
                                min(speed0, desired), desired)
        if look > sensor_range:
            longer = min(float(math.ceil(look)), p.max_sensor_range_m)
            kmh = 3.6 * JunctionParams().crossing_speed_mps
            capped = f"; at most {p.max_sensor_range_m:g} m: it stops to look" \
                if longer < look else ""
            notes.append(
                f"sensor: range {longer:g} m instead of {sensor_range:g}: the ego keeps up with "
                f"recorded vehicle {follower[0]}, which does not slow for it, so it looks along "
                f"the junction's lanes that go first while it rolls on: as far as a vehicle at "
                f"{kmh:.0f} km/h drives while it crosses ({look:.0f} m{capped})")
            sensor_range = longer
    ego = Ego(
        pose=Pose(sx, sy, syaw),
        path=readonly(path_pts),
        goal=Pose(gx, gy, gyaw),
        speed=min(speed0, MAX_SPEED_MPS),
        desired_speed=round(min(desired, MAX_SPEED_MPS), 2),
        vehicle=ev,
        goal_regions=regions,
        crossings=tuple(crossings),
    )
    scenario = Scenario(
        name=f"{Path(path).stem}-pp{pid}",
        environment="semistructured" if road is not None else "unstructured",
        bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
        ego=ego,
        duration_s=duration_s,
        dt_s=p.dt_s,
        static_obstacles=tuple(statics),
        road=road,
        vehicles=tuple(vehicles),
        planner=tuple(sorted(dict(p.planner).items())),
        sensor=replace(SensorSpec(), range_m=sensor_range),
        replay=interactive,
    )
    if straight and p.plan_reference and statics:
        scenario = _planned_reference(scenario, p, notes)
    checked = scenario_from_dict(scenario.to_dict(), source)
    return CommonRoadImport(checked, pid, tuple(notes))


def _planned_reference(scenario: Scenario, p: CommonRoadParams, notes: list[str]) -> Scenario:
    """The scenario with its reference planned on the static obstacles (see
    :class:`CommonRoadParams` ``plan_reference``); unchanged, with a note, when no plan is
    found."""
    from ..control.velocity import VelocityParams
    from ..planning.api import plan

    res = plan(scenario, reverse=True, safety_margin_m=p.reference_margin_m,
               time_limit_s=60.0, max_expansions=p.reference_expansions)
    if not res.found or len(res.path) < 2:
        notes.append(f"reference path: no plan on the static obstacles ({res.status.value}); "
                     "the straight segment")
        return scenario
    path = np.asarray(res.path, dtype=float)
    dirs = np.asarray(res.directions, dtype=float)
    steps = np.hypot(*np.diff(path[:, :2], axis=0).T)
    backwards = float(steps[dirs[1:] < 0].sum())
    cusps = int(np.count_nonzero(dirs[1:] != dirs[:-1]))
    # directions[i]: the motion into pose i; the first pose reached the other way follows
    # the cusp
    first = next((i for i in range(2, len(dirs)) if dirs[i] != dirs[i - 1]), len(dirs))
    ahead = _dedupe(path[:first, :2])
    if len(ahead) < 2 or dirs[min(1, len(dirs) - 1)] < 0:
        notes.append("reference path: the plan on the static obstacles starts backwards; "
                     "the straight segment")
        return scenario
    e = scenario.ego
    duration = round(min(p.duration_slack * ((float(res.length_m) - backwards)
                                             / e.desired_speed + backwards
                                             / VelocityParams().max_reverse_speed_mps)
                         + p.duration_extra_s + p.cusp_extra_s * cusps, p.max_duration_s), 1)
    notes[:] = [n for n in notes if not n.startswith(("reference path: the goal is not on",
                                                      "duration: "))]
    notes.append(f"reference path: no route to the goal; planned on the static obstacles "
                 f"({res.length_m:.1f} m, {cusps} change(s) of direction, margin "
                 f"{p.reference_margin_m:g} m): its first {len(ahead)} points, up to the first "
                 "change of direction")
    notes.append(f"duration: {duration:g} s ({res.length_m - backwards:.0f} m ahead at "
                 f"{e.desired_speed:.1f} m/s and {backwards:.0f} m backwards at "
                 f"{VelocityParams().max_reverse_speed_mps:g} m/s, x {p.duration_slack:g}, + "
                 f"{p.duration_extra_s:g} s + {p.cusp_extra_s:g} s per change of direction)")
    return replace(scenario, ego=replace(e, path=readonly(ahead)), duration_s=duration)


def _goal_regions(goal_states: list[Any], t0: int, dt: float) -> tuple[GoalRegion, ...]:
    """The CommonRoad goal as our goal regions, one per polygon of each goal state's position
    (any of them; a circle is shapely's inscribed polygon), with its orientation, velocity
    (clipped to the format's speed limit) and time-step intervals (as seconds from the
    initial time step), checked at the file's time steps. None when a goal state has no
    position (a time-only goal: the ego then aims at its goal pose)."""
    if not goal_states or any(_attr(g, "position") is None for g in goal_states):
        return ()
    out = []
    for g in goal_states:
        orient = _interval(_attr(g, "orientation"))
        speed = _interval(_attr(g, "velocity"))
        time = _interval(_attr(g, "time_step"))
        yaw = None
        if orient is not None and orient[1] - orient[0] < 2.0 * math.pi:
            yaw = (orient[0], orient[1])
        if speed is not None:
            speed = (min(max(speed[0], -MAX_SPEED_MPS), MAX_SPEED_MPS),
                     min(max(speed[1], -MAX_SPEED_MPS), MAX_SPEED_MPS))
        t_s = None if time is None else (max(time[0] - t0, 0.0) * dt,
                                         max(time[1] - t0, 0.0) * dt)
        for ring in _polygons_of(_shapely(_attr(g, "position"))):
            out.append(GoalRegion(readonly(ring), yaw, speed, t_s, dt))
    return tuple(out)


GOAL_CLEARANCE_M = 0.5  # clearance that makes a goal point in a region "good enough"


def _piece_clear(line: FloatArray, piece: tuple[float, float], vehicle: VehicleGeometry,
                 static_obstacles: Any, t0: int, step_m: float = 1.0) -> bool:
    """Whether the car centred on ``line`` every ``step_m`` over the arc lengths ``piece``
    (the route through a goal region) keeps GOAL_CLEARANCE_M to every static obstacle: then
    the goal is placed on the route as without obstacles (a parked car in the next lane of a
    long lane-shaped region does not move the goal to the region's centroid)."""
    from shapely.geometry import LineString, Polygon
    from shapely.ops import unary_union

    geoms = []
    for ob in static_obstacles:
        occ = ob.occupancy_at_time(t0) or ob.occupancy_at_time(ob.initial_state.time_step)
        geoms.append(_shapely(getattr(occ, "shape", occ)))
    blocked = unary_union(geoms).buffer(GOAL_CLEARANCE_M)
    ls = LineString(line)
    shift = vehicle.center_offset
    for s_ in np.arange(piece[0], piece[1] + 1e-9, step_m):
        q = ls.interpolate(float(s_))
        yaw = _heading_at(line, min(float(s_), ls.length - 1e-6))
        fp = Polygon(vehicle.corners(q.x - shift * math.cos(yaw), q.y - shift * math.sin(yaw),
                                     yaw))
        if fp.intersects(blocked):
            return False
    return True


def _goal_point(region: Any, yaw: float, vehicle: VehicleGeometry, static_obstacles: Any,
                t0: int) -> tuple[float, float]:
    """The vehicle-centre point of a goal region (m): the centroid when the footprint there has
    at least GOAL_CLEARANCE_M to every static obstacle, else the point of the region (0.25 m
    grid) nearest the centroid that has it, else the one with the most clearance. Any point
    of the region satisfies the CommonRoad goal; a tight one needlessly fails the planner's
    safety margin (the loading bay's problem 105 has 0.06 m at the centroid)."""
    from shapely import STRtree
    from shapely.geometry import Point, Polygon

    c = region.centroid
    geoms = []
    for ob in static_obstacles:
        occ = ob.occupancy_at_time(t0) or ob.occupancy_at_time(ob.initial_state.time_step)
        geoms.append(_shapely(getattr(occ, "shape", occ)))
    if not geoms:
        return float(c.x), float(c.y)
    tree = STRtree(geoms)
    shift = vehicle.center_offset

    def clearance(x: float, y: float) -> float:
        fp = Polygon(vehicle.corners(x - shift * math.cos(yaw), y - shift * math.sin(yaw), yaw))
        near = tree.query(fp.buffer(GOAL_CLEARANCE_M))
        return min((fp.distance(geoms[i]) for i in near), default=math.inf)

    if clearance(c.x, c.y) >= GOAL_CLEARANCE_M:
        return float(c.x), float(c.y)
    x0, y0, x1, y1 = region.bounds
    xs = np.arange(x0, x1 + 1e-9, 0.25)
    ys = np.arange(y0, y1 + 1e-9, 0.25)
    cands = [(float(x), float(y)) for x in xs for y in ys if region.buffer(1e-9).contains(
        Point(x, y))] or [(float(c.x), float(c.y))]
    cands.sort(key=lambda q: math.hypot(q[0] - c.x, q[1] - c.y))
    best, best_clear = cands[0], -math.inf
    for q in cands:
        cl = clearance(*q)
        if cl >= GOAL_CLEARANCE_M:
            return q
        if cl > best_clear:
            best, best_clear = q, cl
    return best


def _drive_on(lanes: _Lanes, init: Any, g: VehicleGeometry, standing: list[Any], t0: int,
              dt: float, horizon_s: float, min_speed_mps: float,
              decel_mps2: float = 1.5, gap_m: float = 2.0) -> list[Any]:
    """The states (every time step after ``init`` up to ``horizon_s`` after ``t0``) of a
    vehicle (geometry ``g``) with only an initial state that drives on at its initial speed
    along the centreline of the lanelet it stands on and the successors after it (the first
    listed), its offset from the centreline kept, its heading the centreline's. It stops
    ``gap_m`` behind the first of the ``standing`` polygons its footprint would touch on the
    way, braking at ``decel_mps2`` (the comfortable deceleration of ``sim.replay``'s IDM),
    and stands there. Empty when it is slower than ``min_speed_mps`` or on no lanelet heading
    its way; it leaves where the lanes end (a dead end of the network)."""
    from types import SimpleNamespace

    from shapely import STRtree
    from shapely.geometry import LineString, Point, Polygon

    v = abs(float(getattr(init, "velocity", 0.0) or 0.0))
    if v < min_speed_mps or getattr(init, "position", None) is None:
        return []
    x, y = (float(c) for c in init.position)
    yaw = float(getattr(init, "orientation", 0.0) or 0.0)
    lane = lanes.containing(x, y, yaw)
    if lane is None:
        return []
    k0 = int(getattr(init, "time_step", t0) or 0)
    steps = math.floor((horizon_s - (k0 - t0) * dt) / dt + 1e-9)
    own = float(np.hypot(*np.diff(lanes.centre[lane], axis=0).T).sum())
    line = LineString(lanes.chain(lane, None, own + v * steps * dt + 50.0))
    coords = np.asarray(line.coords)
    s0 = line.project(Point(x, y))
    h0 = _heading_at(coords, s0)
    if abs(wrap_angle(h0 - yaw)) > math.pi / 4:
        return []  # not driving along its lane
    q0 = line.interpolate(s0)
    off = -(x - q0.x) * math.sin(h0) + (y - q0.y) * math.cos(h0)

    def centre(s: float) -> tuple[float, float, float]:
        q, h = line.interpolate(s), _heading_at(coords, s)
        return q.x - off * math.sin(h), q.y + off * math.cos(h), h

    # where it would first touch something standing (its own footprint now excluded)
    s_end = min(line.length, s0 + v * steps * dt)
    here = Polygon(g.corners(*_centre_to_rear(x, y, yaw, g), yaw))
    others = [poly for poly in standing if not poly.intersects(here)]
    tree = STRtree(others) if others else None
    s_stop = math.inf
    s = s0
    while tree is not None and s <= s_end:
        cx, cy, h = centre(s)
        if len(tree.query(Polygon(g.corners(*_centre_to_rear(cx, cy, h, g), h)),
                          predicate="intersects")):
            s_stop = max(s - gap_m, s0)
            break
        s += 0.25
    # at v until the braking point, then at -decel_mps2 to stand at s_stop (or at once, harder,
    # when it is already closer than its braking distance)
    a = max(decel_mps2, v * v / (2.0 * max(s_stop - s0, 1e-6))) if math.isfinite(s_stop) \
        else decel_mps2
    t_brake = max(s_stop - v * v / (2.0 * a) - s0, 0.0) / v if math.isfinite(s_stop) \
        else math.inf
    out = []
    for k in range(1, steps + 1):
        t = k * dt
        if t <= t_brake:
            pos, speed = s0 + v * t, v
        else:
            tau = min(t - t_brake, v / a)
            pos, speed = s0 + v * t_brake + v * tau - 0.5 * a * tau * tau, max(v - a * tau, 0.0)
        if pos > line.length:
            break  # the lane ends (a dead end of the network): the vehicle leaves
        cx, cy, h = centre(pos)
        out.append(SimpleNamespace(time_step=k0 + k, position=(cx, cy), orientation=h,
                                   velocity=speed))
    return out


def _traffic_geometry(ob: Any) -> VehicleGeometry:
    """Footprint of a dynamic obstacle: its rectangle, or the bounding square of another shape;
    rear axle 0.3 length behind the centre, wheelbase 0.6 length (only B-ORCA uses these, a
    replayed trajectory does not)."""
    shape = ob.obstacle_shape
    length = getattr(shape, "length", None)
    width = getattr(shape, "width", None)
    if length is None or width is None:
        occ = ob.occupancy_at_time(ob.initial_state.time_step)
        geom = _shapely(getattr(occ, "shape", occ))
        cx, cy = (float(v) for v in ob.initial_state.position)
        x0, y0, x1, y1 = geom.bounds
        half = max(abs(x0 - cx), abs(x1 - cx), abs(y0 - cy), abs(y1 - cy), 0.05)
        length = width = 2.0 * half
    length, width = float(length), float(width)
    return VehicleGeometry(length=length, width=width, wheelbase=0.6 * length,
                           rear_overhang=0.2 * length)


def _crossings(network: Any, lanes: _Lanes, route: FloatArray, v: VehicleGeometry,
               p: CommonRoadParams) -> list[Crossing]:
    """Where the ego's route crosses other lanes (a junction): for every lanelet that the
    car's corridor along ``route`` (vehicle centres; the car's half width plus
    ``crossing_corridor_m`` either side) overlaps by more than ``crossing_min_area_m2``,
    and that is none of the route's own lanelets, their left and right neighbours, or a
    lanelet that leaves the same predecessor (a turn off the same lane: traffic there is ahead
    of or behind the ego, not across its way), the zone (that lanelet within the corridor)
    and the lanes that lead into it: the lanelet's centreline up to where it leaves the zone,
    with its predecessors back to ``crossing_approach_m`` before the zone."""
    from shapely.geometry import LineString, Point

    line = LineString(route)
    corridor = line.buffer(0.5 * v.width + p.crossing_corridor_m, cap_style="flat")
    own: set[int] = set()
    for q in np.linspace(0.0, line.length, max(2, int(line.length / 0.5) + 1)):
        pt = line.interpolate(float(q))
        i = lanes.containing(pt.x, pt.y, _heading_at(route, min(float(q), line.length - 1e-6)))
        if i is not None:
            own.add(i)
    by_id = {int(lt.lanelet_id): lt for lt in network.lanelets}
    skip = set(own)
    for i in own:
        lt = by_id[i]
        for adj in (lt.adj_left, lt.adj_right):
            if adj is not None:
                skip.add(int(adj))
        for pred in {int(q) for q in lt.predecessor or [] if int(q) in by_id} | {
                k for k, succ in lanes.successors.items() if i in succ}:
            skip.update(lanes.successors[pred])
    # a yield or stop sign on the ego's own lanes: every crossed lane goes first
    signed = False
    for i in own:
        for sid in by_id[i].traffic_signs or ():
            sign = network.find_traffic_sign_by_id(sid)
            for el in getattr(sign, "traffic_sign_elements", None) or ():
                name = getattr(getattr(el, "traffic_sign_element_id", None), "name", "")
                signed |= name in ("YIELD", "STOP")
    out: list[Crossing] = []
    for i in lanes.ids:
        if i in skip:
            continue
        zone = lanes.polygons[i].intersection(corridor)
        if zone.is_empty or zone.area < p.crossing_min_area_m2:
            continue
        rings = _polygons_of(zone)
        if not rings:
            continue
        ring = max(rings, key=lambda r: abs(_ring_area(r)))
        centre = LineString(lanes.centre[i])
        s_out = max(centre.project(Point(q)) for q in ring)
        s_in = min(centre.project(Point(q)) for q in ring)
        lane_lines = _approaches(by_id, lanes, i, s_out, p.crossing_approach_m + s_in)
        # oncoming traffic that the ego turns left across goes first
        e_in = min(line.project(Point(q)) for q in ring)
        e_out = max(line.project(Point(q)) for q in ring)
        h_before = _heading_at(route, max(e_in - 5.0, 0.0))
        h_after = _heading_at(route, min(e_out + 5.0, line.length - 1e-6))
        left_turn = wrap_angle(h_after - h_before) > math.radians(30.0)
        oncoming = math.cos(_heading_at(lanes.centre[i], s_in) - h_before) < -0.5
        out.append(Crossing(zone=readonly(_dedupe(ring)), lanes=tuple(
            readonly(ln) for ln in lane_lines if len(ln) >= 2),
            right_of_way=bool(signed or (left_turn and oncoming))))
    return out


def _ring_area(ring: FloatArray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _approaches(by_id: dict[int, Any], lanes: _Lanes, first: int, s_end: float,
                back_m: float) -> list[FloatArray]:
    """Centrelines that end ``s_end`` along lanelet ``first`` and reach back through its
    predecessors (each branch its own polyline) at least ``back_m`` before its start, or to
    where the network ends."""
    head = _polyline_cut(lanes.centre[first], 0.0, s_end)
    out: list[FloatArray] = []
    stack: list[tuple[int, FloatArray, float, frozenset[int]]] = [
        (first, head, s_end, frozenset({first}))]
    while stack and len(out) < 16:
        cur, line, length, seen = stack.pop()
        # (predecessors from the successor lists: some files name only one side)
        preds = sorted({int(q) for q in by_id[cur].predecessor or [] if int(q) in lanes.centre}
                       | {k for k, succ in lanes.successors.items() if cur in succ})
        preds = [q for q in preds if q not in seen]
        if length >= back_m or not preds:
            out.append(_dedupe(line))
            continue
        for q in preds:
            piece = lanes.centre[q]
            joined = np.vstack([piece, line[1:] if np.allclose(piece[-1], line[0]) else line])
            stack.append((q, joined, length + float(np.hypot(*np.diff(piece, axis=0).T).sum()),
                          seen | {q}))
    return out
