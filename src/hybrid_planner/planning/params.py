"""Parameters of the modified Hybrid A* planner and its smoother, paper values as defaults.

Every default is written once, here. Where the paper (section 2.3) gives a value it is used:
n_alpha = 5 steering values in [-45, +45] deg, primitive length d = sqrt(2) + 0.01 m, 1 m cells,
all cost weights 1. Where it gives none (w, R_coll, R_Acc, theta_Acc, the heading bins, the
smoother's weights) the default is our choice; docs/planner.md gives the reason for each and the
benchmark that backs it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ..vehicle import VehicleLimits


@dataclass(frozen=True)
class PlannerParams:
    """Hybrid A* settings (paper section 2.3) and the smoother's (eq. 9).

    Search: ``weight`` is w of eq. 5 (f = g + w h, w >= 1). ``step_m`` is the arc length d of a
    motion primitive (eqs. 6-8); it must exceed the cell diagonal so that every successor leaves
    its parent's cell. ``safety_margin_m`` is R_coll, grown around the whole footprint;
    ``goal_tolerance_m`` / ``goal_tolerance_deg`` are R_Acc / theta_Acc.
    """

    # --- search (eqs. 5-8) ---
    weight: float = 1.5  # w of eq. 5, >= 1
    cell_size_m: float = 1.0
    heading_bins: int = 72
    n_steer: int = 5  # n_alpha, odd so that straight ahead is one of them
    # alpha_max: the vehicle's steering limit, written once in VehicleLimits.
    max_steer_deg: float = VehicleLimits().max_steer_deg
    step_m: float = math.sqrt(2.0) + 0.01  # d
    safety_margin_m: float = 0.2  # R_coll, towards obstacles (polygons, points)
    boundary_margin_m: float = 0.05  # towards road boundaries and the bounds
    goal_tolerance_m: float = 0.5  # R_Acc
    goal_tolerance_deg: float = 10.0  # theta_Acc
    reverse: bool = False
    # --- costs (paper: all weights 1, i.e. g is the path length) ---
    reverse_cost: float = 2.0  # factor on the length driven backwards (reverse only)
    direction_change_cost_m: float = 2.0  # added per change of direction (reverse only)
    steer_cost_m: float = 0.0  # added per primitive per unit of |steer| / max_steer
    steer_change_cost_m: float = 0.0  # added per unit of |steer change| / max_steer
    # --- real-time behaviour ---
    time_limit_s: float = 1.0
    max_expansions: int = 50_000
    analytic_interval_max: int = 10  # n_I,max: longest gap between analytic expansions
    # --- fallback: a finer primitive set when the paper's one fails (docs/planner.md) ---
    fallback: bool = True
    fallback_share: float = 0.5  # of time_limit_s and max_expansions for the first pass
    fallback_cell_size_m: float = 0.5
    fallback_step_m: float = 0.75  # chord > the fine cell's diagonal 0.707 m
    fallback_n_steer: int = 9  # 9 (not 7) solves TPCAP Case 20 with its 0.1 m margin
    # A third, finest pass when the second one exhausts its closed set (not its budget): in a
    # 2 m lane the car may turn only a few degrees near the goal (its nose swings out), which
    # needs small steering steps and cells; each exhausted pass costs only a few ms there.
    fallback_passes: int = 2  # finer passes after the first: 1 (0.5 m) or 2 (also 0.25 m)
    fallback2_cell_size_m: float = 0.25
    fallback2_step_m: float = 0.5  # chord > the finest cell's diagonal 0.354 m
    fallback2_n_steer: int = 15  # 6.4 deg steps of the steering angle
    # In a lane the finest pass finds its path within ~1,800 expansions; in open space its 16x
    # finer grid would eat the whole budget (a partly seen wall: 260 ms), so it gets at most
    # this share of max_expansions (2,500 of 50,000; 3 % loses one lane of 40).
    fallback2_share: float = 0.05
    # When the car's centre reaches the goal only through gaps at most this much wider than
    # the car and its margins (probably impassable, not provably so), the search gets only
    # narrow_gap_share of max_expansions: a fast NO_PATH in the closed loop (docs/planner.md).
    narrow_gap_tolerance_m: float = 0.3
    narrow_gap_share: float = 0.04
    # --- collision checking and heuristic grids ---
    distance_resolution_m: float = 0.1  # cells of the obstacle distance field
    heuristic_cell_m: float = 0.5  # cells of the holonomic Dijkstra heuristic
    footprint_circles: int = 4  # circles covering the footprint in the fast check
    collision_step_m: float = 0.25  # spacing of the poses checked along a motion (and output)
    # --- smoothing (eq. 9, Dolgov et al. 2008/2010) ---
    smoothing: bool = True
    smooth_weight_voronoi: float = 1.0  # w_p
    smooth_weight_obstacle: float = 1.0  # w_o
    smooth_weight_curvature: float = 1.0  # w_kappa
    smooth_weight_smoothness: float = 1.0  # w_s
    smooth_obstacle_distance_m: float = 1.0  # d_max of the obstacle term
    smooth_voronoi_reach_m: float = 3.0  # d_O_max of the Voronoi field
    smooth_voronoi_falloff: float = 1.0  # alpha of the Voronoi field
    smooth_kappa_fraction: float = 0.9  # the curvature term pulls below this * kappa_max
    smooth_iterations: int = 10  # CG iterations per pass (time: see docs/planner.md)
    smooth_grid_m: float = 0.25  # cells of the smoother's Voronoi / distance fields

    def __post_init__(self) -> None:
        if not self.weight >= 1.0:
            raise ValueError("weight: must be >= 1")
        positive = ("cell_size_m", "step_m", "time_limit_s", "fallback_cell_size_m",
                    "fallback_step_m", "fallback2_cell_size_m", "fallback2_step_m",
                    "distance_resolution_m",
                    "heuristic_cell_m", "collision_step_m", "smooth_voronoi_reach_m",
                    "smooth_voronoi_falloff", "smooth_grid_m")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0")
        # Grids finer than these, or budgets beyond these, only exhaust memory or time: a
        # scenario file must not be able to hang or kill the planner.
        smallest = {"cell_size_m": 0.05, "fallback_cell_size_m": 0.05,
                    "fallback2_cell_size_m": 0.05, "distance_resolution_m": 0.02,
                    "heuristic_cell_m": 0.05, "collision_step_m": 0.01, "smooth_grid_m": 0.02}
        for name, low in smallest.items():
            if getattr(self, name) < low:
                raise ValueError(f"{name}: must be >= {low:g}")
        largest = {"time_limit_s": 3600.0, "max_expansions": 10_000_000,
                   "heading_bins": 3600, "n_steer": 101, "smooth_iterations": 10_000}
        for name, high in largest.items():
            if getattr(self, name) > high:
                raise ValueError(f"{name}: must be <= {high:g}")
        non_negative = ("safety_margin_m", "boundary_margin_m", "goal_tolerance_m",
                        "goal_tolerance_deg",
                        "direction_change_cost_m", "steer_cost_m", "steer_change_cost_m",
                        "smooth_weight_voronoi", "smooth_weight_obstacle",
                        "smooth_weight_curvature", "smooth_weight_smoothness",
                        "smooth_obstacle_distance_m", "narrow_gap_tolerance_m")
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0")
        if self.heading_bins < 4:
            raise ValueError("heading_bins: must be >= 4")
        if self.n_steer < 1 or self.n_steer % 2 == 0:
            raise ValueError("n_steer: must be an odd number >= 1")
        if not 0 < self.max_steer_deg < 90:
            raise ValueError("max_steer_deg: must lie in (0, 90)")
        if self.step_m <= self.cell_size_m * math.sqrt(2.0):
            # A shorter primitive could end in its parent's cell and be closed at once.
            raise ValueError("step_m: must exceed the cell diagonal sqrt(2) * cell_size_m")
        if not self.reverse_cost >= 1.0:
            raise ValueError("reverse_cost: must be >= 1 (the heuristics assume it)")
        if self.goal_tolerance_deg >= 180:
            raise ValueError("goal_tolerance_deg: must be < 180")
        if not 0 < self.fallback_share < 1:
            raise ValueError("fallback_share: must lie in (0, 1)")
        if self.fallback_n_steer < 1 or self.fallback_n_steer % 2 == 0:
            raise ValueError("fallback_n_steer: must be an odd number >= 1")
        if self.fallback_step_m <= self.fallback_cell_size_m * math.sqrt(2.0):
            raise ValueError("fallback_step_m: must exceed the cell diagonal "
                             "sqrt(2) * fallback_cell_size_m")
        if self.fallback_passes not in (1, 2):
            raise ValueError("fallback_passes: must be 1 or 2")
        if self.fallback2_n_steer < 1 or self.fallback2_n_steer % 2 == 0:
            raise ValueError("fallback2_n_steer: must be an odd number >= 1")
        if self.fallback2_step_m <= self.fallback2_cell_size_m * math.sqrt(2.0):
            raise ValueError("fallback2_step_m: must exceed the cell diagonal "
                             "sqrt(2) * fallback2_cell_size_m")
        if not 0 < self.fallback2_share <= 1:
            raise ValueError("fallback2_share: must lie in (0, 1]")
        if not 0 < self.narrow_gap_share <= 1:
            raise ValueError("narrow_gap_share: must lie in (0, 1]")
        if self.max_expansions < 1:
            raise ValueError("max_expansions: must be >= 1")
        if self.analytic_interval_max < 1:
            raise ValueError("analytic_interval_max: must be >= 1")
        if self.footprint_circles < 1:
            raise ValueError("footprint_circles: must be >= 1")
        if self.smooth_iterations < 0:
            raise ValueError("smooth_iterations: must be >= 0")
        if not 0 < self.smooth_kappa_fraction <= 1:
            raise ValueError("smooth_kappa_fraction: must lie in (0, 1]")

    @property
    def max_steer(self) -> float:
        """alpha_max in radians."""
        return math.radians(self.max_steer_deg)

    @property
    def goal_tolerance(self) -> float:
        """theta_Acc in radians."""
        return math.radians(self.goal_tolerance_deg)

    def min_turning_radius(self, wheelbase_m: float) -> float:
        """R = L / tan(alpha_max) (eqs. 6-7 with d / beta), metres."""
        return wheelbase_m / math.tan(self.max_steer)

    def max_curvature(self, wheelbase_m: float) -> float:
        """kappa_max = tan(alpha_max) / L, 1/m."""
        return math.tan(self.max_steer) / wheelbase_m

    def fallback_params(self, level: int = 1) -> PlannerParams:
        """The settings of fallback pass ``level`` (1: the second pass, 2: the third): its
        finer primitive set, all else unchanged."""
        if level == 1:
            return self.replace(cell_size_m=self.fallback_cell_size_m,
                                step_m=self.fallback_step_m, n_steer=self.fallback_n_steer,
                                fallback=False)
        if level == 2:
            return self.replace(cell_size_m=self.fallback2_cell_size_m,
                                step_m=self.fallback2_step_m, n_steer=self.fallback2_n_steer,
                                fallback=False)
        raise ValueError("level: must be 1 or 2")

    def search_levels(self) -> tuple[PlannerParams, ...]:
        """The passes tried in turn: these settings, then (with ``fallback``) the finer ones."""
        if not self.fallback:
            return (self,)
        return (self, *(self.fallback_params(k) for k in range(1, self.fallback_passes + 1)))

    @classmethod
    def field_names(cls) -> set[str]:
        return {f.name for f in dataclasses.fields(cls)}

    @classmethod
    def from_overrides(cls, overrides: dict[str, Any]) -> PlannerParams:
        """Defaults replaced by ``overrides``; raises ``ValueError('KEY: message')``."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kw: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in fields:
                raise ValueError(f"{key}: unknown planner parameter (allowed: "
                                 f"{', '.join(sorted(fields))})")
            default = fields[key].default
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    raise ValueError(f"{key}: must be true or false")
            elif isinstance(default, int):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ValueError(f"{key}: must be an integer")
            elif isinstance(default, float):
                if isinstance(value, bool) or not isinstance(value, (int, float)) \
                        or not math.isfinite(value):
                    raise ValueError(f"{key}: must be a finite number")
                value = float(value)
            kw[key] = value
        return cls(**kw)

    def replace(self, **changes: Any) -> PlannerParams:
        """A copy with ``changes`` applied (validated like the constructor)."""
        return dataclasses.replace(self, **changes)
