"""A simulated 2D LiDAR (section 2.1 of Nantabut & Abel).

The sensor sits on the ego at a mount offset from the rear axle. Its field of view phi_R is
split into angular bins of width dphi_R; one ray is cast through the centre of every bin
against the true geometry of the world at that instant (static obstacle polygons, road
polylines, the other vehicles' current footprints), and only the nearest return within the
range R_R is kept, so a surface hidden behind a nearer one is never seen. Optional Gaussian
range noise and per-bin dropout are drawn from a seeded ``numpy.random.Generator``.

Casting rays against exact segments (instead of the paper's pre-sampled obstacle points)
gives returns at the bin resolution wherever a surface is, and makes occlusion exact.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import FloatArray, Pose, readonly, segments_of

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import SensorSpec

__all__ = ["LidarParams", "Scan", "cast_rays", "scan", "world_segments"]


@dataclass(frozen=True, slots=True)
class LidarParams:
    """Sensor parameters. Paper defaults: R_R = 10 m, phi_R = 360 deg, dphi_R = 1 deg.

    ``mount_x_m`` / ``mount_y_m`` place the sensor ahead of / left of the rear axle and
    ``mount_yaw_deg`` turns it against the vehicle heading; the field of view is centred on
    the sensor heading. ``noise_std_m`` is the std of Gaussian range noise, ``dropout`` the
    probability that a bin which would hit something returns nothing.
    """

    range_m: float = 10.0
    fov_deg: float = 360.0
    resolution_deg: float = 1.0
    noise_std_m: float = 0.0
    dropout: float = 0.0
    mount_x_m: float = 0.0
    mount_y_m: float = 0.0
    mount_yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.range_m) and self.range_m > 0):
            raise ValueError("range_m must be a finite number > 0")
        if not (0 < self.fov_deg <= 360):
            raise ValueError("fov_deg must lie in (0, 360]")
        if not (0 < self.resolution_deg <= self.fov_deg):
            raise ValueError("resolution_deg must lie in (0, fov_deg]")
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0):
            raise ValueError("noise_std_m must be >= 0")
        if not (0 <= self.dropout < 1):
            raise ValueError("dropout must lie in [0, 1)")
        for name in ("mount_x_m", "mount_y_m", "mount_yaw_deg"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")

    @classmethod
    def from_spec(cls, spec: SensorSpec) -> LidarParams:
        """The parameters of a scenario's ``sensor`` section."""
        return cls(
            range_m=float(spec.range_m),
            fov_deg=float(spec.fov_deg),
            resolution_deg=float(spec.resolution_deg),
            noise_std_m=float(spec.noise_std_m),
            dropout=float(spec.dropout),
            mount_x_m=float(spec.mount_x),
            mount_y_m=float(spec.mount_y),
        )

    @property
    def n_bins(self) -> int:
        """Number of angular bins: the field of view divided by the bin width (rounded)."""
        return max(1, round(self.fov_deg / self.resolution_deg))

    @property
    def resolution_rad(self) -> float:
        return math.radians(self.fov_deg / self.n_bins)

    def bin_angles(self) -> FloatArray:
        """Bin-centre angles (rad) in the sensor frame, increasing CCW from -phi_R / 2."""
        n = self.n_bins
        step = math.radians(self.fov_deg) / n
        return np.asarray(-0.5 * math.radians(self.fov_deg) + (np.arange(n) + 0.5) * step, float)


@dataclass(frozen=True, slots=True, eq=False)
class Scan:
    """One LiDAR sweep.

    ``angles`` (N,) are the world headings (rad) of the bin rays, ``ranges`` (N,) the
    measured distances (m, ``inf`` where the bin returned nothing), ``hit`` (N,) which bins
    returned; ``points`` (K, 2) the world-frame hit points of those bins, in bin order, and
    ``bins`` (K,) their bin indices. ``origin`` is the sensor position, ``yaw`` its heading.
    """

    origin: FloatArray
    yaw: float
    angles: FloatArray
    ranges: FloatArray
    hit: NDArray[np.bool_]
    points: FloatArray
    bins: NDArray[np.int64]

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])


_A = TypeVar("_A", bound=np.ndarray)


def _frozen(array: _A) -> _A:
    """A read-only copy of a non-float array (``geometry.readonly`` converts to float)."""
    out = array.copy()
    out.setflags(write=False)
    return out


def world_segments(
    polygons: Iterable[ArrayLike] = (),
    polylines: Iterable[ArrayLike] = (),
    footprints: Iterable[ArrayLike] = (),
) -> FloatArray:
    """The world's surfaces as one (M, 2, 2) segment array: closed polygons (static
    obstacles), open polylines (road boundaries) and closed footprints (other vehicles)."""
    return segments_of(polygons=[*polygons, *footprints], polylines=polylines)


def cast_rays(
    origin: ArrayLike,
    start_angle: float,
    step: float,
    n_bins: int,
    segments: ArrayLike,
    max_range: float,
) -> FloatArray:
    """Distance (m) along each of ``n_bins`` rays at the world angles
    ``start_angle + (i + 0.5) * step`` (rad) from ``origin`` to the nearest segment of
    ``segments`` (M, 2, 2); ``inf`` where nothing lies within ``max_range``.

    Specialised version of :func:`hybrid_planner.geometry.ray_cast` for the sensor. Instead
    of testing all N x M ray/segment pairs, each segment is tested only against the rays
    whose directions fall inside the angle it subtends from the sensor (plus one bin either
    side against rounding), and segments wholly out of range are dropped first. A box at
    5 m spans a few dozen bins, so the work is a few thousand pairs instead of tens of
    thousands. With the segment a + u e and the ray t d: D = cross(e, d),
    t = cross(e, a) / D, u = cross(d, a) / D; a hit needs t >= 0 and 0 <= u <= 1.
    """
    # Compiled (sensing/_kernels.py; tests/test_lidar.py holds the numpy original and checks
    # that both give the same bits), imported here: reading a scenario (scenario.model uses
    # LidarParams) must not load numba. A writable C-ordered copy: one compiled variant.
    from . import _kernels

    ox, oy = float(np.asarray(origin)[0]), float(np.asarray(origin)[1])
    seg = np.array(segments, dtype=float, copy=True).reshape(-1, 2, 2)
    return _kernels.cast_rays_kernel(ox, oy, float(start_angle), float(step), int(n_bins), seg,
                            float(max_range))


def scan(
    pose: Pose,
    segments: ArrayLike,
    params: LidarParams | None = None,
    rng: np.random.Generator | None = None,
) -> Scan:
    """Simulate one sweep of the LiDAR on the ego at the rear-axle ``pose``.

    ``segments`` (M, 2, 2) are the world's surfaces at this instant (see
    :func:`world_segments`); the ego's own footprint must not be among them. ``rng`` is
    required when the parameters ask for range noise or dropout. The noisy range of a
    return is clipped at 0; a return whose true range exceeds R_R is never reported.
    """
    p = params if params is not None else LidarParams()
    noisy = p.noise_std_m > 0 or p.dropout > 0
    if noisy and rng is None:
        raise ValueError("a numpy.random.Generator is needed for range noise or dropout")
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    ox = pose.x + c * p.mount_x_m - s * p.mount_y_m
    oy = pose.y + s * p.mount_x_m + c * p.mount_y_m
    yaw = pose.yaw + math.radians(p.mount_yaw_deg)
    angles = yaw + p.bin_angles()
    cos_a, sin_a = np.cos(angles), np.sin(angles)
    start = yaw - 0.5 * math.radians(p.fov_deg)
    ranges = cast_rays((ox, oy), start, p.resolution_rad, p.n_bins, segments, p.range_m)
    hit = np.isfinite(ranges)
    if noisy and rng is not None:
        # Draw for every bin (not only the hits) so that the random stream, and hence a
        # run, does not depend on how many bins happen to hit something.
        if p.noise_std_m > 0:
            noise = rng.normal(0.0, p.noise_std_m, size=ranges.shape)
            ranges = np.where(hit, np.maximum(ranges + noise, 0.0), ranges)
        if p.dropout > 0:
            dropped = rng.random(ranges.shape) < p.dropout
            hit &= ~dropped
            ranges = np.where(hit, ranges, math.inf)
    bins = np.flatnonzero(hit)
    r = ranges[bins]
    points = np.stack([ox + r * cos_a[bins], oy + r * sin_a[bins]], axis=1)
    return Scan(
        origin=readonly([ox, oy]),
        yaw=float(yaw),
        angles=readonly(angles),
        ranges=readonly(ranges),
        hit=_frozen(hit),
        points=readonly(points),
        bins=_frozen(bins.astype(np.int64)),
    )
