"""The danger check of the closed loop: is the path ahead free of what the ego has seen?

Pure geometry on values: the path's poses ahead, the LiDAR returns, the tracks. Static things
are judged by their returns (as the velocity planner judges them: a static track's box, grown
from several views, would outgrow the object); returns near a moving track's box belong to
that track and count as traffic."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray
from ..perception import Track
from ..vehicle import VehicleGeometry
from .behaviour import Danger


@dataclass(frozen=True)
class DangerParams:
    """``lookahead_m``: how far along the path danger is checked (a bit beyond the 10 m
    sensor). ``block_margin_m``: footprint margin of the check (below the planner's R_coll, so
    a fresh detour is not blocked at once). ``hard_margin_m``: inside this the path is blocked
    for real (the velocity planner's d_y). ``path_step_m``: resolution of sampled paths."""

    lookahead_m: float = 12.0
    block_margin_m: float = 0.05
    hard_margin_m: float = 0.02
    path_step_m: float = 0.25

    def __post_init__(self) -> None:
        for name in ("lookahead_m", "path_step_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if not 0 <= self.hard_margin_m < self.block_margin_m:
            raise ValueError("hard_margin_m/block_margin_m: need 0 <= hard < block margin")


def points_in_swept_footprint(poses: FloatArray, points: FloatArray, length: float,
                              width: float, rear: float, margin: float) -> bool:
    """Whether any point lies inside the footprint (grown by ``margin``) at any of ``poses``."""
    if len(points) == 0 or len(poses) == 0:
        return False
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    u = c * dx + s * dy
    v = -s * dx + c * dy
    inside = (u >= -rear - margin) & (u <= length - rear + margin) & (np.abs(v) <= 0.5 * width
                                                                        + margin)
    return bool(inside.any())


def moving_returns(points: FloatArray, tracks: Sequence[Track], track_margin_m: float
                   ) -> np.ndarray:
    """Mask of the returns that belong to a moving track (within ``track_margin_m`` of its box)."""
    moving = np.zeros(len(points), dtype=bool)
    for tr in tracks:
        if tr.is_moving:
            moving |= tr.box.contains(points, tol=track_margin_m)
    return moving


def assess(ahead: FloatArray, points: FloatArray, tracks: Sequence[Track],
           geom: VehicleGeometry, p: DangerParams, track_margin_m: float) -> Danger:
    """The :class:`Danger` of following the poses ``ahead`` among ``points`` and ``tracks``."""
    moving = moving_returns(points, tracks, track_margin_m)
    static_pts = points[~moving]
    g = geom
    blocked = points_in_swept_footprint(ahead, static_pts, g.length, g.width, g.rear_overhang,
                                        p.block_margin_m)
    # Blocked only within the margin (not inside the footprint itself): the path is still
    # free, just tighter than wanted.
    hard = blocked and points_in_swept_footprint(ahead, static_pts, g.length, g.width,
                                                 g.rear_overhang, p.hard_margin_m)
    by_traffic = not blocked and points_in_swept_footprint(
        ahead, points[moving], g.length, g.width, g.rear_overhang, p.block_margin_m)
    return Danger(blocked=blocked, hard=hard, by_traffic=by_traffic)
