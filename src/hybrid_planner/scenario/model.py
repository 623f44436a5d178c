"""The scenario data model: typed, immutable values mirroring the scenario file.

Angles are radians here (the file says ``yaw_deg``). Arrays are read-only copies. Readers and
writers (``scenario.io``) and generators live around this model; no stage reads files.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal

import numpy as np

from ..geometry import (
    FloatArray,
    Pose,
    points_in_polygon,
    polygon_signed_area,
    readonly,
    rectangle_corners,
)
from ..sensing.lidar import LidarParams
from ..vehicle import ModelNoise, VehicleGeometry

Environment = Literal["unstructured", "semistructured"]
ENVIRONMENTS: tuple[str, ...] = ("unstructured", "semistructured")
#: how replayed vehicles (with a ``trajectory``) move: as recorded, or reactive (sim/replay.py)
REPLAY_MODES: tuple[str, ...] = ("recorded", "reactive")
FORMAT_VERSION = 1
MAX_SPEED_MPS = 30.0  # the file format's limit on every speed (m/s); converters clip to it

_LIDAR = LidarParams()  # the sensor's defaults, for SensorSpec's


def field_default(cls: type, name: str) -> Any:
    """The default of dataclass field ``name`` of ``cls``: the one place a scenario default is
    written (the reader fills a missing key with it)."""
    f = cls.__dataclass_fields__[name]  # type: ignore[attr-defined]
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise KeyError(f"{cls.__name__}.{name} has no default")


def _r(value: float) -> float:
    """Round for writing, so that a write -> load cycle reproduces the same numbers."""
    return float(round(value, 10))


def pose_to_dict(pose: Pose) -> dict[str, float]:
    return {"x": _r(pose.x), "y": _r(pose.y), "yaw_deg": _r(math.degrees(pose.yaw))}


def points_to_list(points: FloatArray) -> list[list[float]]:
    return [[_r(float(x)), _r(float(y))] for x, y in np.asarray(points)]


@dataclass(frozen=True, eq=False)
class BoxObstacle:
    """A rectangle: centre (x, y), ``length`` along ``yaw`` (rad), ``width`` across."""

    x: float
    y: float
    length: float
    width: float
    yaw: float = 0.0

    @property
    def polygon(self) -> FloatArray:
        """Vertices (4, 2), counter-clockwise."""
        return readonly(rectangle_corners(self.x, self.y, self.length, self.width, self.yaw))

    def to_dict(self) -> dict[str, Any]:
        return {"type": "box", "x": _r(self.x), "y": _r(self.y), "length": _r(self.length),
                "width": _r(self.width), "yaw_deg": _r(math.degrees(self.yaw))}


@dataclass(frozen=True, eq=False)
class PolygonObstacle:
    """A simple polygon, convex or not, as given in the file (any vertex order)."""

    points: FloatArray

    @property
    def polygon(self) -> FloatArray:
        """Vertices (N, 2), counter-clockwise."""
        if polygon_signed_area(self.points) < 0:
            return readonly(self.points[::-1])
        return self.points

    def to_dict(self) -> dict[str, Any]:
        return {"type": "polygon", "points": points_to_list(self.points)}


StaticObstacle = BoxObstacle | PolygonObstacle


@dataclass(frozen=True, eq=False)
class Road:
    """A road of lanes of ``lane_width`` metres, bounded by polylines no vehicle may cross."""

    lane_width: float
    boundaries: tuple[FloatArray, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"lane_width": _r(self.lane_width),
                "boundaries": [points_to_list(b) for b in self.boundaries]}


@dataclass(frozen=True, eq=False)
class GoalRegion:
    """A goal as a region, as CommonRoad states goals: the drive has reached it when the
    centre of the ego's footprint lies in ``polygon`` (N, 2) and, where given, its heading
    lies in ``yaw`` [lo, hi] (rad, compared modulo 2 pi), its speed in ``speed`` [lo, hi]
    (m/s, signed: negative when reversing) and the time in ``time_s`` [lo, hi] (s from the
    start). ``check_every_s``: checked only at the multiples of it (a CommonRoad file's time
    step: its solutions have states only there); none: every step."""

    polygon: FloatArray
    yaw: tuple[float, float] | None = None
    speed: tuple[float, float] | None = None
    time_s: tuple[float, float] | None = None
    check_every_s: float | None = None

    def holds(self, t: float, x: float, y: float, yaw: float, speed: float,
              vehicle: VehicleGeometry) -> bool:
        """Whether a rear-axle state (x, y, yaw, signed speed) at time ``t`` meets it."""
        if self.check_every_s is not None:
            k = t / self.check_every_s
            if abs(k - round(k)) > 1e-6:
                return False
        if self.time_s is not None and not self.time_s[0] - 1e-9 <= t <= self.time_s[1] + 1e-9:
            return False
        if self.speed is not None and not self.speed[0] <= speed <= self.speed[1]:
            return False
        if self.yaw is not None and (yaw - self.yaw[0]) % (2.0 * math.pi) > (
                self.yaw[1] - self.yaw[0]):
            return False
        c = vehicle.center_offset
        return bool(points_in_polygon([[x + c * math.cos(yaw), y + c * math.sin(yaw)]],
                                      self.polygon)[0])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"polygon": points_to_list(self.polygon)}
        if self.yaw is not None:
            out["yaw_deg"] = [_r(math.degrees(a)) for a in self.yaw]
        if self.speed is not None:
            out["speed"] = [_r(v) for v in self.speed]
        if self.time_s is not None:
            out["time_s"] = [_r(v) for v in self.time_s]
        if self.check_every_s is not None:
            out["check_every_s"] = _r(self.check_every_s)
        return out


@dataclass(frozen=True, eq=False)
class Crossing:
    """Where the ego's route crosses another lane (in a junction): ``zone`` (N, 2), the part
    of that lane the ego's corridor covers, and ``lanes``, centrelines (each (M, 2), in the
    direction of travel) that lead into the zone and end where the lane leaves it. The ego
    yields there to vehicles on those lanes (sim/junction.py). ``right_of_way``: that lane's
    traffic goes first (oncoming traffic the ego turns left across, or a yield or stop sign
    on the ego's lane): the ego stops and looks before it crosses, even with nothing in view."""

    zone: FloatArray
    lanes: tuple[FloatArray, ...] = ()
    right_of_way: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"zone": points_to_list(self.zone),
                "lanes": [points_to_list(ln) for ln in self.lanes],
                "right_of_way": self.right_of_way}


@dataclass(frozen=True, eq=False)
class Ego:
    """The automated vehicle: its start state, reference path (N, 2), goal and geometry."""

    pose: Pose
    path: FloatArray
    goal: Pose
    speed: float = 0.0
    desired_speed: float = 2.0
    vehicle: VehicleGeometry = field(default_factory=VehicleGeometry)
    #: the fastest the steering angle turns (deg/s); None: it follows its command at once
    max_steer_rate_deg_s: float | None = None
    #: the goal as regions (any one of them): the drive reaches its goal in one of them, not
    #: at ``goal`` (which then lies in one: where the ego aims); empty: at ``goal``
    goal_regions: tuple[GoalRegion, ...] = ()
    #: where the route crosses other lanes (a converted CommonRoad junction): the ego yields
    #: there to vehicles on the lanes leading in (sim/junction.py); empty: none known
    crossings: tuple[Crossing, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        out = {
            "pose": pose_to_dict(self.pose),
            "speed": _r(self.speed),
            "desired_speed": _r(self.desired_speed),
            "path": points_to_list(self.path),
            "goal": pose_to_dict(self.goal),
            "vehicle": vehicle_to_dict(self.vehicle),
        }
        if self.max_steer_rate_deg_s is not None:  # not written when unset: files unchanged
            out["max_steer_rate_deg_s"] = _r(self.max_steer_rate_deg_s)
        if self.goal_regions:  # likewise
            out["goal_regions"] = [g.to_dict() for g in self.goal_regions]
        if self.crossings:  # likewise
            out["crossings"] = [c.to_dict() for c in self.crossings]
        return out


@dataclass(frozen=True, eq=False)
class TrafficVehicle:
    """A dynamic vehicle driven by B-ORCA along its own path, or replayed from a recorded
    ``trajectory`` ((K, 4) rows of t, x, y, yaw in s, m, m, rad) when one is given. A replayed
    vehicle may enter the scene later: it takes part from ``appear_s`` (s; its trajectory
    starts at or before then) until its last recorded state."""

    id: str
    pose: Pose
    path: FloatArray
    speed: float = 0.0
    desired_speed: float = 1.5
    vehicle: VehicleGeometry = field(default_factory=VehicleGeometry)
    trajectory: FloatArray | None = None
    appear_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "id": self.id,
            "pose": pose_to_dict(self.pose),
            "speed": _r(self.speed),
            "desired_speed": _r(self.desired_speed),
            "path": points_to_list(self.path),
            "vehicle": vehicle_to_dict(self.vehicle),
        }
        if self.trajectory is not None:
            out["trajectory"] = [
                [_r(t), _r(x), _r(y), _r(math.degrees(yaw))] for t, x, y, yaw in self.trajectory
            ]
        if self.appear_s > 0.0:
            out["appear_s"] = _r(self.appear_s)
        return out


@dataclass(frozen=True)
class SensorSpec:
    """The 2D LiDAR: range R_R (m), field of view phi_R and bin width dphi_R (deg), Gaussian
    range noise (m), the chance that a bin returns nothing, and the mount position in the
    vehicle frame (m ahead of and left of the rear axle). The defaults are the sensor's own
    (``LidarParams``, the paper's 10 m, 360, 1 deg), written once there."""

    range_m: float = _LIDAR.range_m
    fov_deg: float = _LIDAR.fov_deg
    resolution_deg: float = _LIDAR.resolution_deg
    noise_std_m: float = _LIDAR.noise_std_m
    dropout: float = _LIDAR.dropout
    mount_x: float = _LIDAR.mount_x_m
    mount_y: float = _LIDAR.mount_y_m

    def to_dict(self) -> dict[str, Any]:
        return {k: _r(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Uncertainty:
    """Model uncertainty: steering (deg) and speed (m/s) noise std, and the noise seed."""

    steering_noise_deg: float = 0.0
    speed_noise_mps: float = 0.0
    seed: int = 0

    @property
    def model_noise(self) -> ModelNoise:
        return ModelNoise(self.steering_noise_deg, self.speed_noise_mps)

    def to_dict(self) -> dict[str, Any]:
        return {"steering_noise_deg": _r(self.steering_noise_deg),
                "speed_noise_mps": _r(self.speed_noise_mps), "seed": int(self.seed)}


def vehicle_to_dict(v: VehicleGeometry) -> dict[str, float]:
    return {"length": _r(v.length), "width": _r(v.width), "wheelbase": _r(v.wheelbase),
            "rear_overhang": _r(v.rear_overhang)}


@dataclass(frozen=True, eq=False)
class Scenario:
    """One scenario file as a value. ``bounds`` is (xmin, ymin, xmax, ymax) in metres."""

    name: str
    environment: str
    bounds: tuple[float, float, float, float]
    ego: Ego
    duration_s: float = 60.0
    dt_s: float = 0.05
    static_obstacles: tuple[StaticObstacle, ...] = ()
    road: Road | None = None
    vehicles: tuple[TrafficVehicle, ...] = ()
    sensor: SensorSpec = field(default_factory=SensorSpec)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    planner: tuple[tuple[str, Any], ...] = ()
    version: int = FORMAT_VERSION
    #: replayed vehicles: "recorded" (their recorded states) or "reactive" (their recorded
    #: path, progress by the IDM w.r.t. what is ahead on it: sim/replay.py)
    replay: str = REPLAY_MODES[0]

    @property
    def planner_overrides(self) -> dict[str, Any]:
        return dict(self.planner)

    @property
    def obstacle_polygons(self) -> list[FloatArray]:
        """Every static obstacle as a counter-clockwise vertex array."""
        return [o.polygon for o in self.static_obstacles]

    @property
    def road_boundaries(self) -> tuple[FloatArray, ...]:
        return self.road.boundaries if self.road is not None else ()

    @property
    def bounds_polygon(self) -> FloatArray:
        x0, y0, x1, y1 = self.bounds
        return readonly([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])

    def to_dict(self) -> dict[str, Any]:
        """The scenario in file form (plain types, degrees), as ``scenario.io`` writes it."""
        out: dict[str, Any] = {
            "version": self.version,
            "name": self.name,
            "environment": self.environment,
            "bounds": [_r(b) for b in self.bounds],
            "duration_s": _r(self.duration_s),
            "dt_s": _r(self.dt_s),
            "ego": self.ego.to_dict(),
        }
        if self.static_obstacles:
            out["static_obstacles"] = [o.to_dict() for o in self.static_obstacles]
        if self.road is not None:
            out["road"] = self.road.to_dict()
        if self.vehicles:
            out["vehicles"] = [v.to_dict() for v in self.vehicles]
        out["sensor"] = self.sensor.to_dict()
        out["uncertainty"] = self.uncertainty.to_dict()
        out["planner"] = dict(self.planner)
        if self.replay != REPLAY_MODES[0]:  # not written when unset: files unchanged
            out["replay"] = self.replay
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(self.name)
