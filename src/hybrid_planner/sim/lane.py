"""The other lane: may the ego enter it, and must it give way there? (paper Fig. 11)

In a semistructured scene the ego's own lane is the strip of ``lane_width`` around its
reference path, widened where the ego's footprint on the reference itself reaches further (a
tight turn: following its own reference is never a lane change). A planned detour whose
swept footprint leaves it borrows the other lane. Before entering it, and at every planning
period while in it, the ego asks two things, as a driver would:

* **conflict**: does a tracked vehicle (moving, or standing after it once moved), predicted
  at constant velocity, meet the ego on the stretch of the other lane it will still use,
  before it is back in its own lane? The ego is assumed to cover the stretch at
  ``ego_speed_factor`` times its desired speed; a vehicle may be up to ``slack_s`` earlier or
  later than predicted; "meet" means the discs that cover the two footprints come closer
  than ``clearance_m``. A vehicle following the ego in its own lane is not asked about: it
  meets the ego only by driving into it from behind.
* **visible**: could a vehicle stand unseen in the other lane along that stretch (and a
  look-out beyond its end that an unseen vehicle at ``lookout_speed_mps`` could cover
  meanwhile)? A candidate car (``unseen_length_m`` x ``unseen_width_m``) on the lane's centre
  line is unseen when less than ``seen_outline_m`` of its outline facing the sensor is in view
  (a point is hidden when a return lies in front of it within one angular bin); a place that a
  tracked object's box takes holds no car. What lies beyond the sensor's range cannot be
  known; that is what giving way (below) is for.

Pure geometry on values, no simulation: :func:`lane_view` gives the
:class:`~hybrid_planner.sim.behaviour.LaneView` the behaviour layer decides on, and
:func:`give_way_goals` the poses in the own lane the ego may go back to (behind the obstacle it
is passing, or ahead of it once past)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np

from ..control import TrackPath
from ..geometry import FloatArray, Pose, convex_polygons_intersect_many, rectangle_corners
from ..perception import Track
from ..vehicle import VehicleGeometry
from .behaviour import LaneView


@dataclass(frozen=True)
class LaneParams:
    """How the ego judges the other lane (defaults: docs/closed_loop.md)."""

    enabled: bool = True
    lane_tolerance_m: float = 0.1  # a footprint corner this far beyond the own lane's edge
    ego_speed_factor: float = 0.6  # the ego covers the stretch at this share of its speed
    clearance_m: float = 0.4  # disc clearance between the ego and a predicted vehicle
    slack_s: float = 1.5  # a vehicle may come this much earlier (or later) than predicted
    lookout_speed_mps: float = 2.0  # an unseen oncoming vehicle's speed (look-out length)
    occlusion_margin_m: float = 0.5  # a return this much in front of a point hides it
    unseen_length_m: float = 3.0  # the smallest vehicle the other lane is looked at for
    unseen_width_m: float = 1.5  # (the generator's vehicles; a CommonRoad car is larger)
    seen_outline_m: float = 1.0  # this much of its outline facing the sensor in view: seen
    sample_step_m: float = 0.5  # spacing of the candidates (and of their outline samples)
    give_way_horizon_s: float = 2.0  # a give-way plan keeps out of traffic's next 2 s
    give_way_step_m: float = 1.5  # spacing of the give-way goals along the own lane
    traffic_gives_way: bool = False  # B-ORCA traffic gives way to the ego on a road (off:
    # with it a car and the ego at the lane-entry gate can wait for each other)

    def __post_init__(self) -> None:
        for name in ("ego_speed_factor", "sample_step_m", "give_way_step_m",
                     "lookout_speed_mps", "unseen_length_m", "unseen_width_m",
                     "seen_outline_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("lane_tolerance_m", "clearance_m", "slack_s", "occlusion_margin_m",
                     "give_way_horizon_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.ego_speed_factor > 1:
            raise ValueError(f"ego_speed_factor: must be <= 1, got {self.ego_speed_factor!r}")


_DISCS = 4  # discs along each footprint's axis


def _corners_many(poses: FloatArray, geom: VehicleGeometry) -> FloatArray:
    """(N, 4, 2) footprint corners of (N, 3) rear-axle poses."""
    u = np.array([-geom.rear_overhang, geom.length - geom.rear_overhang])[[0, 1, 1, 0]]
    v = 0.5 * geom.width * np.array([-1.0, -1.0, 1.0, 1.0])
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = poses[:, 0:1] + c * u - s * v
    y = poses[:, 1:2] + s * u + c * v
    return np.stack([x, y], axis=2)


def _discs(centre: FloatArray, yaw: FloatArray, length: float, width: float
           ) -> tuple[FloatArray, float]:
    """(N, m, 2) centres of m discs covering boxes of (length, width) centred at (N, 2)
    ``centre`` with heading ``yaw`` (N,), and their radius."""
    off = (np.arange(_DISCS) + 0.5) / _DISCS * length - 0.5 * length
    head = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    return (centre[:, None, :] + off[None, :, None] * head[:, None, :],
            math.hypot(0.5 * width, 0.5 * length / _DISCS))


def _side_distance(reference: TrackPath, points: FloatArray
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(K,) arc length of each point's foot on the reference, its distance from there, and
    its side (+1 left of the direction of travel, -1 right)."""
    s_c, dist = reference.project_points(points)
    n_seg = len(reference.points) - 1
    i = np.clip(np.searchsorted(reference.s, s_c, side="right") - 1, 0, n_seg - 1)
    a, b = reference.points[i], reference.points[i + 1]
    u = b - a
    cross = u[:, 0] * (points[:, 1] - a[:, 1]) - u[:, 1] * (points[:, 0] - a[:, 0])
    return s_c, dist, np.where(cross >= 0.0, 1.0, -1.0)


_SWEEP_STEP_M = 0.25  # spacing of the reference poses whose footprints widen the own lane


@functools.lru_cache(maxsize=8)
def _own_lane_halves(reference: TrackPath, half_lane_m: float, geom: VehicleGeometry
                     ) -> tuple[FloatArray, FloatArray]:
    """The own lane's half widths (left, right) on bins of ``_SWEEP_STEP_M`` of arc length
    along the reference: ``half_lane_m``, or wider where the ego's footprint on the reference
    itself reaches further (the outer front corner in a tight turn): following its own
    reference never leaves the own lane. Computed once per reference (a TrackPath does not
    change; the cache keeps the last few drives' references)."""
    n_bins = max(math.ceil(reference.length / _SWEEP_STEP_M) + 1, 1)
    left = np.full(n_bins, half_lane_m)
    right = np.full(n_bins, half_lane_m)
    ss = np.append(np.arange(0.0, reference.length, _SWEEP_STEP_M), reference.length)
    xs = np.interp(ss, reference.s, reference.points[:, 0])
    ys = np.interp(ss, reference.s, reference.points[:, 1])
    yaws = np.interp(ss, reference.s, np.unwrap(reference.yaw))
    corners = _corners_many(np.column_stack([xs, ys, yaws]), geom).reshape(-1, 2)
    s_c, dist, side = _side_distance(reference, corners)
    k = np.floor(s_c / _SWEEP_STEP_M).astype(int)
    # (a corner's foot moves continuously with the pose: one bin either side fills the
    # gaps between the sampled poses)
    kk = np.clip(np.concatenate([k - 1, k, k + 1]), 0, n_bins - 1)
    dd, sd = np.tile(dist, 3), np.tile(side, 3)
    np.maximum.at(left, kk[sd > 0], dd[sd > 0])
    np.maximum.at(right, kk[sd < 0], dd[sd < 0])
    for arr in (left, right):
        arr.setflags(write=False)
    return left, right


def out_of_lane(poses: FloatArray, reference: TrackPath, half_lane_m: float,
                geom: VehicleGeometry, p: LaneParams) -> np.ndarray:
    """(N,) whether the footprint at each pose leaves the own lane: a corner more than
    ``lane_tolerance_m`` beyond the lane's side, half the lane width from the reference path,
    or wider where the footprint on the reference itself reaches further (a tight turn,
    ``_own_lane_halves``)."""
    if len(poses) == 0:
        return np.zeros(0, dtype=bool)
    corners = _corners_many(poses, geom).reshape(-1, 2)
    s_c, dist, side = _side_distance(reference, corners)
    left, right = _own_lane_halves(reference, float(half_lane_m), geom)
    k = np.clip(np.floor(s_c / _SWEEP_STEP_M).astype(int), 0, len(left) - 1)
    limit = np.where(side > 0, left[k], right[k]) + p.lane_tolerance_m
    return np.asarray((dist > limit).reshape(-1, 4).any(axis=1))


def _hidden(points_q: FloatArray, origin: tuple[float, float], returns: FloatArray,
            resolution_rad: float, margin_m: float) -> np.ndarray:
    """(K,) whether each lane point has a return in front of it within one angular bin."""
    if len(returns) == 0 or len(points_q) == 0:
        return np.zeros(len(points_q), dtype=bool)
    dq = points_q - np.asarray(origin)
    dr = returns - np.asarray(origin)
    aq, rq = np.arctan2(dq[:, 1], dq[:, 0]), np.hypot(dq[:, 0], dq[:, 1])
    ar, rr = np.arctan2(dr[:, 1], dr[:, 0]), np.hypot(dr[:, 0], dr[:, 1])
    da = np.abs((aq[:, None] - ar[None, :] + math.pi) % (2 * math.pi) - math.pi)
    return np.asarray(((da <= resolution_rad) & (rr[None, :] < rq[:, None] - margin_m))
                      .any(axis=1))


def lane_view(poses: FloatArray, s_values: FloatArray, ego_pose: tuple[float, float, float],
              ego_s: float, reference: TrackPath, half_lane_m: float, geom: VehicleGeometry,
              tracks: Sequence[Track], ever_moved: Collection[int], desired_speed_mps: float,
              origin: tuple[float, float], range_m: float, resolution_rad: float,
              returns: FloatArray, p: LaneParams) -> LaneView:
    """The other lane along the path ahead (``poses`` at arc lengths ``s_values``; the ego
    at ``ego_pose``, ``ego_s`` on it): where the path enters and leaves it, whether a
    vehicle meets the ego there, and whether the stretch is in view (module docstring)."""
    ref_s = reference.project(ego_pose[0], ego_pose[1]).s  # (ego_s is on the path followed)
    ahead = _traffic_ahead(reference, ref_s, half_lane_m, tracks, ever_moved)
    front = s_values >= ego_s
    poses, s_values = poses[front], s_values[front]
    # the ego now and the path ahead in one go
    both = out_of_lane(np.concatenate([np.asarray([ego_pose], dtype=float), poses[:, :3]]),
                       reference, half_lane_m, geom, p)
    in_other, out = bool(both[0]), both[1:]
    close = standing_close(ego_pose, geom, tracks, ever_moved, p)
    if not in_other and not out.any():
        return LaneView(traffic_ahead=ahead, standing_close=close)
    first = 0 if in_other else int(np.argmax(out))
    back = np.flatnonzero(~out[first:])
    last = first + int(back[0]) if len(back) else len(out)
    entry_ahead = 0.0 if in_other else float(s_values[first] - ego_s)
    exit_ahead = float(s_values[last] - ego_s) if last < len(out) else (
        float(s_values[-1] - ego_s) if len(s_values) else 0.0)
    exposed = poses[first:last]
    if in_other:
        exposed = np.concatenate([np.asarray([ego_pose], dtype=float), exposed])
    v_e = max(p.ego_speed_factor * desired_speed_mps, 0.1)
    # the ego at each exposed pose: when it gets there
    ex_s = np.concatenate([[ego_s], s_values[first:last]]) if in_other else s_values[first:last]
    t_at = np.maximum(ex_s - ego_s, 0.0) / v_e
    others = [tr for tr, behind in zip(tracks, _following(
        reference, ref_s - geom.rear_overhang, half_lane_m, tracks, p), strict=True)
        if not behind]
    conflict, standing_conflict = _meets(exposed, t_at, geom, others, ever_moved, p)
    visible = _visible(exposed, reference, half_lane_m, exit_ahead / v_e, origin, range_m,
                       resolution_rad, returns, tracks, p)
    return LaneView(leaves_lane=True, in_other_lane=in_other, entry_ahead_m=entry_ahead,
                    exit_ahead_m=exit_ahead, conflict=conflict, visible=visible,
                    traffic_ahead=ahead, conflict_standing=standing_conflict,
                    standing_close=close)


def standing_close(ego_pose: tuple[float, float, float], geom: VehicleGeometry,
                   tracks: Sequence[Track], ever_moved: Collection[int], p: LaneParams
                   ) -> bool:
    """Whether a vehicle that once moved stands close beside (or before) the ego where it
    stands (within ``clearance_m`` of its discs): waiting for the ego, as the ego may be
    waiting for it. On a road and in an open area alike (``LaneView.standing_close``)."""
    standing = [tr for tr in tracks if not tr.is_moving and tr.id in ever_moved]
    close, _ = _meets(np.asarray([ego_pose], dtype=float), np.zeros(1), geom, standing,
                      ever_moved, p)
    return close


def _following(reference: TrackPath, rear_s: float, half_lane_m: float,
               tracks: Sequence[Track], p: LaneParams) -> list[bool]:
    """Per track: whether it follows the ego: its whole box in the own lane, behind the ego's
    rear edge (at ``rear_s`` on the reference), not driving against the lane. Such a vehicle
    meets the ego only by driving into it from behind, its own driver's business: it is no
    reason to wait at the gate (waiting with a car behind is what gets the ego rear-ended)
    nor to back out of the other lane towards it."""
    if not tracks:
        return []
    pts = np.array([tr.box.corners() for tr in tracks]).reshape(-1, 2)
    s_c, dist = reference.project_points(pts)
    # behind the reference's start (where the ego set off; a follower is there): the
    # offset from its first segment continued backwards
    p0, p1 = reference.points[0], reference.points[1]
    u = (p1 - p0) / float(np.hypot(*(p1 - p0)))
    before = s_c <= 0.0
    rel = pts[before] - p0
    s_c[before] = rel @ u
    dist[before] = np.abs(u[0] * rel[:, 1] - u[1] * rel[:, 0])
    s_c, dist = s_c.reshape(-1, 4), dist.reshape(-1, 4)
    out = []
    for k, tr in enumerate(tracks):
        behind = bool(np.all(s_c[k] <= rear_s)) and bool(
            np.all(dist[k] <= half_lane_m + p.lane_tolerance_m))
        if behind and tr.is_moving:
            yaw = reference.yaw_at(float(s_c[k].mean()))
            along = tr.velocity[0] * math.cos(yaw) + tr.velocity[1] * math.sin(yaw)
            behind = along >= 0.0
        out.append(behind)
    return out


def _traffic_ahead(reference: TrackPath, ego_s: float, half_lane_m: float,
                   tracks: Sequence[Track], ever_moved: Collection[int]) -> bool:
    """Whether a vehicle track (moving, or once moved) lies ahead of the ego on the road
    (within two lanes of its reference path; ``ego_s`` on the reference): not passed yet."""
    centres = np.asarray([tr.box.center for tr in tracks
                          if tr.is_moving or tr.id in ever_moved], dtype=float).reshape(-1, 2)
    if len(centres) == 0:
        return False
    s_c, dist = reference.project_points(centres)
    return bool(np.any((s_c >= ego_s - 1.0) & (dist <= 3.0 * half_lane_m)))


def _meets(exposed: FloatArray, t_at: FloatArray, geom: VehicleGeometry,
           tracks: Sequence[Track], ever_moved: Collection[int], p: LaneParams
           ) -> tuple[bool, bool]:
    """Whether a vehicle track, predicted at constant velocity, comes within ``clearance_m``
    of the ego at one of its ``exposed`` poses at the times ``t_at`` (+- ``slack_s``), and
    whether every vehicle that does stands (once moved, not moving now)."""
    vehicles = [tr for tr in tracks if tr.is_moving or tr.id in ever_moved]
    if not vehicles or len(exposed) == 0:
        return False, False
    meets, standing = False, True
    shift = 0.5 * geom.length - geom.rear_overhang
    centre = exposed[:, :2] + shift * np.stack([np.cos(exposed[:, 2]),
                                                np.sin(exposed[:, 2])], axis=1)
    ego_d, ego_r = _discs(centre, exposed[:, 2], geom.length, geom.width)  # (N, m, 2)
    t0 = np.maximum(t_at - p.slack_s, 0.0)
    t1 = t_at + p.slack_s
    for tr in vehicles:
        b = tr.box
        vel = np.asarray(tr.velocity if tr.is_moving else (0.0, 0.0), dtype=float)
        c = np.asarray(b.center, dtype=float)
        tr_d, tr_r = _discs(c[None, :], np.array([b.yaw]), b.length, b.width)  # (1, m, 2)
        a = tr_d[0][None, :, :] + t0[:, None, None] * vel  # (N, m, 2): at t0
        d = (t1 - t0)[:, None, None] * vel  # the motion over the window
        # distance of every ego disc to every segment a -> a + d
        rel = ego_d[:, :, None, :] - a[:, None, :, :]  # (N, m, m, 2)
        dd = float(vel @ vel)
        if dd > 1e-12:
            seg = d[:, None, :, :]
            frac = np.clip(np.einsum("...j,...j->...", rel, seg)
                           / np.maximum(np.einsum("...j,...j->...", seg, seg), 1e-12), 0, 1)
            rel = rel - frac[..., None] * seg
        dist = np.hypot(rel[..., 0], rel[..., 1])
        if float(dist.min()) < ego_r + tr_r + p.clearance_m:
            meets, standing = True, standing and not tr.is_moving
    return meets, meets and standing


@functools.lru_cache(maxsize=8)
def _outline(length: float, width: float, step: float) -> tuple[FloatArray, FloatArray,
                                                               FloatArray]:
    """Samples of a box's outline in its own frame (centre at 0, heading +x): (S, 2) points,
    (S, 2) outward normals, (S,) the outline length each stands for (read-only: cached)."""
    pts, normals, weights = [], [], []
    for (x0, y0), (x1, y1), n in (((-1, -1), (1, -1), (0, -1)), ((1, -1), (1, 1), (1, 0)),
                                  ((1, 1), (-1, 1), (0, 1)), ((-1, 1), (-1, -1), (-1, 0))):
        a = np.array([0.5 * length * x0, 0.5 * width * y0])
        b = np.array([0.5 * length * x1, 0.5 * width * y1])
        edge = float(np.hypot(*(b - a)))
        k = max(math.ceil(edge / step), 1)
        frac = (np.arange(k) + 0.5) / k
        pts.append(a + frac[:, None] * (b - a))
        normals.append(np.tile(np.asarray(n, dtype=float), (k, 1)))
        weights.append(np.full(k, edge / k))
    out = np.concatenate(pts), np.concatenate(normals), np.concatenate(weights)
    for arr in out:
        arr.setflags(write=False)
    return out


def _visible(exposed: FloatArray, reference: TrackPath, half_lane_m: float, exposure_s: float,
             origin: tuple[float, float], range_m: float, resolution_rad: float,
             returns: FloatArray, tracks: Sequence[Track], p: LaneParams) -> bool:
    """Whether no vehicle could stand unseen in the other lane along the exposed stretch and
    the look-out beyond it. Candidates: boxes of the smallest vehicle looked for
    (``unseen_length_m`` x ``unseen_width_m``) on the other lane's centre line every
    ``sample_step_m``, except where one would overlap a tracked object's box (that place is
    taken). A candidate is in view when at least ``seen_outline_m`` of its outline that faces
    the sensor is: within range, and no return in front of it within one angular bin (what a
    LiDAR would see of a real vehicle there: its near side and the end towards the sensor).
    A candidate with an end facing the sensor not wholly within range, or with less than
    ``seen_outline_m`` of its facing outline within range, cannot be known from here: what
    comes from beyond the sensor's range is what giving way is for."""
    if len(exposed) == 0:
        return True
    s_ex, _ = reference.project_points(exposed[:, :2])
    s0, s1 = float(np.min(s_ex)), float(np.max(s_ex)) + p.lookout_speed_mps * exposure_s
    s1 = min(s1, reference.length)
    # which side: the exposed pose farthest from the reference
    k = int(np.argmax(reference.project_points(exposed[:, :2])[1]))
    proj = reference.project(float(exposed[k, 0]), float(exposed[k, 1]))
    side = 1.0 if proj.lateral >= 0 else -1.0
    ss = np.arange(s0, s1 + 1e-9, p.sample_step_m)
    if len(ss) == 0:
        return True
    pts = np.column_stack([np.interp(ss, reference.s, reference.points[:, 0]),
                           np.interp(ss, reference.s, reference.points[:, 1])])
    yaw = np.interp(ss, reference.s, np.unwrap(reference.yaw))
    normal = np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    centre = pts + side * 2.0 * half_lane_m * normal
    if tracks:
        cand = rectangle_corners(centre[:, 0], centre[:, 1], p.unseen_length_m,
                                 p.unseen_width_m, yaw)
        taken = convex_polygons_intersect_many(cand, [tr.box.corners() for tr in tracks])
        keep = ~taken.any(axis=1)
        centre, yaw = centre[keep], yaw[keep]
    if len(centre) == 0:
        return True
    loc, loc_n, weight = _outline(p.unseen_length_m, p.unseen_width_m, p.sample_step_m)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    q = np.stack([centre[:, 0:1] + c * loc[:, 0] - s * loc[:, 1],
                  centre[:, 1:2] + s * loc[:, 0] + c * loc[:, 1]], axis=2)  # (K, S, 2)
    n = np.stack([c * loc_n[:, 0] - s * loc_n[:, 1], s * loc_n[:, 0] + c * loc_n[:, 1]],
                 axis=2)
    to_origin = np.asarray(origin, dtype=float) - q
    facing = np.einsum("ksd,ksd->ks", n, to_origin) > 0.0
    in_range = np.hypot(to_origin[..., 0], to_origin[..., 1]) <= range_m - p.occlusion_margin_m
    known = facing & in_range
    hidden = np.zeros(known.shape, dtype=bool)
    hidden[known] = _hidden(q[known], origin, returns, resolution_rad, p.occlusion_margin_m)
    known_m = (known * weight).sum(axis=1)
    seen_m = ((known & ~hidden) * weight).sum(axis=1)
    # an end facing the sensor partly beyond its range: the car reaches out of range, what
    # comes from there is for giving way (and judging it by the sliver in range flickered)
    end_in_range = ~(facing & (loc_n[:, 0] != 0.0) & ~in_range).any(axis=1)
    unseen = end_in_range & (known_m >= p.seen_outline_m) & (seen_m < p.seen_outline_m)
    return not bool(unseen.any())


def give_way_goals(reference: TrackPath, ego_s: float, static_points: FloatArray,
                   half_lane_m: float, geom: VehicleGeometry, lookahead_m: float,
                   p: LaneParams, count: int = 3, in_lane: bool = False
                   ) -> list[tuple[Pose, float]]:
    """Poses in the own lane (on the reference, with their arc lengths) the ego may give way
    to: behind the nearest obstacle in the own lane that is beside or ahead of the ego, or, if
    the ego's rear axle is already past that obstacle, ahead of it first. ``static_points``:
    the returns of objects that never moved (not the traffic's). ``in_lane``: the ego is
    still in its own lane (waiting at the lane-entry gate, its nose near the other lane, for
    a vehicle that stands there): the goals are one and two ``give_way_step_m`` behind it,
    straight on the reference (a goal within the planner's goal tolerance of where it
    stands would be no move at all)."""
    if in_lane:
        out = []
        for k in range(1, count):
            s = ego_s - k * p.give_way_step_m
            if s >= 0.0:
                x, y = reference.point_at(s)
                out.append((Pose(x, y, reference.yaw_at(s)), s))
        return out
    if len(static_points):
        s_pts, dist = reference.project_points(static_points, ego_s - geom.length,
                                               ego_s + lookahead_m)
        sel = dist <= half_lane_m
        s_pts = s_pts[sel]
    else:
        s_pts = np.zeros(0)
    front = geom.length - geom.rear_overhang
    if len(s_pts) == 0:
        behind_s, ahead_s = ego_s - front, None
    else:
        near = float(s_pts.min())
        # the obstacle: the points within one car length of each other from the nearest one
        srt = np.sort(s_pts)
        gaps = np.flatnonzero(np.diff(srt) > geom.length)
        far = float(srt[gaps[0]]) if len(gaps) else float(srt[-1])
        behind_s, ahead_s = near - front - 0.5, far + geom.rear_overhang + 0.5
    step = p.give_way_step_m
    # a little further back first: room for a smooth S into the lane (a goal right behind
    # the obstacle is an abrupt turn that the tracker ends with the nose still out)
    back = [behind_s - k * step for k in (1, 2, 0)][:count]
    fwd = [ahead_s + k * step for k in range(count)] if ahead_s is not None else []
    past = ahead_s is not None and ego_s >= ahead_s - geom.rear_overhang - 0.5  # beyond it
    order = (fwd + back) if past else (back + fwd)
    out = []
    for s in order:
        if 0.0 <= s <= reference.length:
            x, y = reference.point_at(s)
            out.append((Pose(x, y, reference.yaw_at(s)), s))
    return out


def plan_give_way(reference: TrackPath, start: Pose, goals: Sequence[tuple[Pose, float]],
                  obstacles: list[FloatArray], points: FloatArray,
                  planner: Callable[[Pose, Pose, list[FloatArray], FloatArray],
                                    tuple[FloatArray, FloatArray] | None],
                  ) -> tuple[FloatArray, float] | None:
    """The first of ``goals`` that ``planner`` (start, goal, obstacles, points) ->
    (path (N, 3), directions (N,)) or None reaches, joined to the reference path beyond it:
    (M, 4) poses with their directions, and the arc length where the give-way piece ends."""
    ref_poses = np.column_stack([reference.points, reference.yaw])
    for goal, s_goal in goals:
        got = planner(start, goal, obstacles, points)
        if got is None:
            continue
        path, dirs = got
        end = path[-1]
        suffix = ref_poses[reference.s > s_goal]
        ahead = ((suffix[:, 0] - end[0]) * math.cos(end[2])
                 + (suffix[:, 1] - end[1]) * math.sin(end[2]))
        suffix = suffix[ahead > 0.1]
        piece_len = float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum())
        out = np.concatenate([np.column_stack([path, dirs]),
                              np.column_stack([suffix, np.ones(len(suffix))])], axis=0)
        return out, piece_len
    return None
