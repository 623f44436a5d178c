"""Perception stage (section 2.2): clustering of LiDAR returns, L-shape box fitting by the
closeness criterion (eqs. 1-4), detection, and tracked objects with velocities."""

from .clustering import ClusterParams, cluster_points, gap_threshold
from .detect import Detection, DetectionParams, FreeSpace, detect
from .lshape import fit_lshape
from .tracking import Track, Tracker, TrackerParams

__all__ = [
    "ClusterParams",
    "Detection",
    "DetectionParams",
    "FreeSpace",
    "Track",
    "Tracker",
    "TrackerParams",
    "cluster_points",
    "detect",
    "fit_lshape",
    "gap_threshold",
]
