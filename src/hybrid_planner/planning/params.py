"""Parameters of the modified Hybrid A* planner and its smoother, paper values as defaults.

Every default is written once, here. Where the paper (section 2.3) gives a value it is used:
n_alpha = 5 steering values in [-45, +45] deg, primitive length d = sqrt(2) + 0.01 m, 1 m cells,
all cost weights 1. Where it gives none (w, R_coll, R_Acc, theta_Acc, the heading bins, the
smoother's weights) the default is our choice; docs/planner.md gives the reason for each and the
benchmark that backs it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

from ..vehicle import VehicleLimits


@dataclass(frozen=True)
class SearchLevel:
    """One finer search pass: its closed-set cell, primitive arc length and number of steering
    values (all else as the first pass), and the most of ``max_expansions`` it may use."""

    cell_size_m: float
    step_m: float
    n_steer: int
    expansion_share: float = 1.0  # at most this share of max_expansions (1: all that is left)

    def __post_init__(self) -> None:
        for name in ("cell_size_m", "step_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0")
        if self.cell_size_m < 0.05:
            raise ValueError("cell_size_m: must be >= 0.05")
        if self.step_m <= self.cell_size_m * math.sqrt(2.0):
            # A shorter primitive could end in its parent's cell and be closed at once.
            raise ValueError("step_m: must exceed the cell diagonal sqrt(2) * cell_size_m")
        if isinstance(self.n_steer, bool) or not isinstance(self.n_steer, int) \
                or self.n_steer < 1 or self.n_steer % 2 == 0 or self.n_steer > 101:
            raise ValueError("n_steer: must be an odd integer in [1, 101]")
        share = self.expansion_share
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 < share <= 1:
            raise ValueError("expansion_share: must lie in (0, 1]")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# The default finer passes. 0.5 m cells with 0.75 m arcs (the chord exceeds the cell's
# diagonal) and 9 steering values (not 7: they solve TPCAP Case 20 at its 0.1 m margin).
FINE_LEVEL = SearchLevel(cell_size_m=0.5, step_m=0.75, n_steer=9)
# The finest, tried when the fine pass exhausts its closed set: back in a 2 m lane the car may
# point only a few degrees across it (its nose swings out), which needs 6.4 deg steering steps
# and small cells. In a lane it finds its paths within ~1,800 expansions; in open space its
# 16x finer grid would eat the whole budget (a partly seen wall: 260 ms), so it gets at most
# 5 % of max_expansions (3 % loses one lane of 40).
FINEST_LEVEL = SearchLevel(cell_size_m=0.25, step_m=0.5, n_steer=15, expansion_share=0.05)

# Scenario files written before the levels were a tuple name them by flat keys; each maps onto
# one field of one level (docs/planner.md). ``fallback_passes: N`` keeps the first N levels.
LEGACY_LEVEL_KEYS: dict[str, tuple[int, str]] = {
    "fallback_cell_size_m": (0, "cell_size_m"), "fallback_step_m": (0, "step_m"),
    "fallback_n_steer": (0, "n_steer"), "fallback2_cell_size_m": (1, "cell_size_m"),
    "fallback2_step_m": (1, "step_m"), "fallback2_n_steer": (1, "n_steer"),
    "fallback2_share": (1, "expansion_share"),
}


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
    # When no drivable motion ends exactly at the goal from a node inside the goal region
    # (R_Acc, theta_Acc), end the path at that node (true) or search on (false).
    goal_region_end: bool = True
    # --- costs (paper: all weights 1, i.e. g is the path length) ---
    reverse_cost: float = 2.0  # factor on the length driven backwards (reverse only)
    direction_change_cost_m: float = 2.0  # added per change of direction (reverse only)
    steer_cost_m: float = 0.0  # added per primitive per unit of |steer| / max_steer
    steer_change_cost_m: float = 0.0  # added per unit of |steer change| / max_steer
    # --- real-time behaviour ---
    time_limit_s: float = 1.0
    max_expansions: int = 50_000
    analytic_interval_max: int = 10  # n_I,max: longest gap between analytic expansions
    # --- fallback: finer primitive sets when the paper's one fails (docs/planner.md) ---
    fallback: bool = True
    fallback_share: float = 0.5  # of time_limit_s and max_expansions for the first pass
    # The finer passes, tried in turn while the path is not found and budget is left.
    fallback_levels: tuple[SearchLevel, ...] = (FINE_LEVEL, FINEST_LEVEL)
    # When the car's centre reaches the goal only through gaps at most this much wider than
    # the car and its margins (probably impassable, not provably so), the search gets only
    # narrow_gap_share of max_expansions: a fast NO_PATH in the closed loop (docs/planner.md).
    narrow_gap_tolerance_m: float = 0.3
    narrow_gap_share: float = 0.04
    # When every pass fails with reverse allowed: leave the goal's pocket by a holonomic path
    # refined into Reeds-Shepp pieces, then search to its outer end (planning/manoeuvre.py).
    # Budgets: settled cells of the holonomic grid, curves tried by the refinement.
    goal_manoeuvre: bool = False
    manoeuvre_cells: int = 400_000
    manoeuvre_curves: int = 20_000
    # --- collision checking and heuristic grids ---
    distance_resolution_m: float = 0.1  # cells of the obstacle distance field
    heuristic_cell_m: float = 0.5  # cells of the holonomic Dijkstra heuristic
    footprint_circles: int = 4  # circles covering the footprint in the fast check
    collision_step_m: float = 0.25  # spacing of the poses checked along a motion (and output)
    # Clearance the swept footprint may give up between two checked poses (every pose of a
    # motion keeps R_coll minus this, Euclidean: _kernels.interval_free, docs/planner.md).
    sweep_tolerance_m: float = 0.02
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
        positive = ("cell_size_m", "step_m", "time_limit_s", "distance_resolution_m",
                    "heuristic_cell_m", "collision_step_m", "smooth_voronoi_reach_m",
                    "smooth_voronoi_falloff", "smooth_grid_m", "sweep_tolerance_m")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0")
        # Grids finer than these, or budgets beyond these, only exhaust memory or time: a
        # scenario file must not be able to hang or kill the planner.
        smallest = {"cell_size_m": 0.05, "distance_resolution_m": 0.02,
                    "heuristic_cell_m": 0.05, "collision_step_m": 0.01, "smooth_grid_m": 0.02,
                    "sweep_tolerance_m": 0.001}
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
        if not isinstance(self.fallback_levels, tuple) \
                or not all(isinstance(lv, SearchLevel) for lv in self.fallback_levels):
            raise ValueError("fallback_levels: must be a tuple of SearchLevel")
        if len(self.fallback_levels) > 8:
            raise ValueError("fallback_levels: at most 8 levels")
        if not 0 < self.narrow_gap_share <= 1:
            raise ValueError("narrow_gap_share: must lie in (0, 1]")
        if self.max_expansions < 1:
            raise ValueError("max_expansions: must be >= 1")
        for name in ("manoeuvre_cells", "manoeuvre_curves"):
            if not 1 <= getattr(self, name) <= 10_000_000:
                raise ValueError(f"{name}: must lie in [1, 10000000]")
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

    def level_params(self, level: SearchLevel) -> PlannerParams:
        """The settings of one finer pass: its primitive set, all else unchanged."""
        return self.replace(cell_size_m=level.cell_size_m, step_m=level.step_m,
                            n_steer=level.n_steer, fallback=False)

    def path_spacing_m(self, wheelbase_m: float) -> float:
        """Spacing of the returned path's poses: ``collision_step_m`` divided into equal parts
        fine enough that where the curvature flips (+kappa_max to -kappa_max) between two
        poses their chord stays within 0.9 deg of their mean heading (the deviation is
        (delta kappa) s / 8; docs/planner.md, "Kinematic consistency")."""
        widest = 8.0 * math.radians(0.9) / (2.0 * self.max_curvature(wheelbase_m))
        return self.collision_step_m / max(1, math.ceil(self.collision_step_m / widest - 1e-9))

    def fallback_params(self, level: int = 1) -> PlannerParams:
        """The settings of fallback pass ``level`` (1: the second pass, 2: the third ...)."""
        if not 1 <= level <= len(self.fallback_levels):
            raise ValueError(f"level: must lie in [1, {len(self.fallback_levels)}]")
        return self.level_params(self.fallback_levels[level - 1])

    def search_levels(self) -> tuple[PlannerParams, ...]:
        """The passes tried in turn: these settings, then (with ``fallback``) the finer ones
        (kept per parameter set: building and validating them cost ~0.1 ms a plan)."""
        return _search_levels(self)

    @classmethod
    def field_names(cls) -> set[str]:
        return {f.name for f in dataclasses.fields(cls)}

    @classmethod
    def from_overrides(cls, overrides: dict[str, Any]) -> PlannerParams:
        """Defaults replaced by ``overrides`` (a scenario's ``planner:`` mapping); raises
        ``ValueError('KEY: message')``. ``fallback_levels`` is a list of mappings with the
        fields of :class:`SearchLevel`; the flat keys of older files (``LEGACY_LEVEL_KEYS``,
        ``fallback_passes``) edit the levels they name."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kw: dict[str, Any] = {}
        legacy: dict[str, Any] = {}
        for key, value in overrides.items():
            if key in LEGACY_LEVEL_KEYS or key == "fallback_passes":
                legacy[key] = value
                continue
            if key not in fields:
                allowed = sorted({*fields, *LEGACY_LEVEL_KEYS, "fallback_passes"})
                raise ValueError(f"{key}: unknown planner parameter (allowed: "
                                 f"{', '.join(allowed)})")
            if key == "fallback_levels":
                kw[key] = _levels_from(value)
                continue
            kw[key] = _typed(key, value, fields[key].default)
        if legacy:
            kw["fallback_levels"] = _apply_legacy(
                kw.get("fallback_levels", fields["fallback_levels"].default), legacy)
        return cls(**kw)

    def replace(self, **changes: Any) -> PlannerParams:
        """A copy with ``changes`` applied (validated like the constructor)."""
        return dataclasses.replace(self, **changes)


@functools.lru_cache(maxsize=64)
def _search_levels(params: PlannerParams) -> tuple[PlannerParams, ...]:
    if not params.fallback:
        return (params,)
    return (params, *(params.level_params(lv) for lv in params.fallback_levels))


def _typed(key: str, value: Any, default: Any) -> Any:
    """``value`` checked against the type of ``default`` (bool, int or float)."""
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
    return value


_LEVEL_DEFAULTS = {"cell_size_m": 1.0, "step_m": 1.0, "n_steer": 1, "expansion_share": 1.0}


def _level(where: str, fields: dict[str, Any]) -> SearchLevel:
    try:
        return SearchLevel(**fields)
    except ValueError as exc:
        raise ValueError(f"{where}.{exc}") from None


def _levels_from(value: Any) -> tuple[SearchLevel, ...]:
    """``fallback_levels`` of a scenario file: a list of {cell_size_m, step_m, n_steer,
    expansion_share (optional)} mappings."""
    if isinstance(value, tuple) and all(isinstance(v, SearchLevel) for v in value):
        return value
    if not isinstance(value, (list, tuple)):
        raise ValueError("fallback_levels: must be a list of levels")
    if len(value) > 8:
        raise ValueError("fallback_levels: at most 8 levels")
    out = []
    for i, item in enumerate(value):
        where = f"fallback_levels[{i}]"
        if isinstance(item, SearchLevel):
            out.append(item)
            continue
        if not isinstance(item, dict):
            raise ValueError(f"{where}: must be a mapping")
        unknown = set(item) - set(_LEVEL_DEFAULTS)
        if unknown:
            raise ValueError(f"{where}.{sorted(unknown)[0]}: unknown field (allowed: "
                             f"{', '.join(_LEVEL_DEFAULTS)})")
        missing = {"cell_size_m", "step_m", "n_steer"} - set(item)
        if missing:
            raise ValueError(f"{where}.{sorted(missing)[0]}: required")
        typed = {k: _typed(f"{where}.{k}", v, _LEVEL_DEFAULTS[k]) for k, v in item.items()}
        out.append(_level(where, typed))
    return tuple(out)


def _apply_legacy(levels: tuple[SearchLevel, ...], legacy: dict[str, Any]) -> tuple[
        SearchLevel, ...]:
    """The flat keys of older scenario files applied to ``levels``; errors name those keys."""
    out = list(levels)
    edits: dict[int, dict[str, Any]] = {}
    for key, value in legacy.items():
        if key == "fallback_passes":
            continue
        index, name = LEGACY_LEVEL_KEYS[key]
        if index >= len(out):
            raise ValueError(f"{key}: there is no fallback level {index + 1}")
        edits.setdefault(index, {})[name] = (key, _typed(key, value, _LEVEL_DEFAULTS[name]))
    names = {v: k for k, v in LEGACY_LEVEL_KEYS.items()}  # (level, field) -> legacy key
    for index, changes in edits.items():
        try:
            out[index] = dataclasses.replace(out[index],
                                             **{name: v for name, (_, v) in changes.items()})
        except ValueError as exc:
            field_name, _, text = str(exc).partition(": ")
            raise ValueError(f"{names.get((index, field_name), field_name)}: {text}") from None
    if "fallback_passes" in legacy:
        n = legacy["fallback_passes"]
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= len(out):
            raise ValueError(f"fallback_passes: must be an integer in [0, {len(out)}]")
        out = out[:n]
    return tuple(out)
