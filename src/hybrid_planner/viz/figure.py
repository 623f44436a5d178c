"""Figures of a closed-loop run, like the paper's Fig. 10 and 11 (the only matplotlib user).

Layers: bounds, static obstacles, road boundaries, the reference path, the LiDAR points and
the detected L-shape boxes at the last replan, that plan's tree branches and closed-list leaves,
its start and goal stars, the driven trajectory coloured by speed with footprints along it, and
the other vehicles' tracks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..geometry import FloatArray, footprint_corners
from ..scenario.model import Scenario
from ..sim.result import SimResult


def _mpl() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


TRAFFIC_COLOURS = ("tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


def draw_world(ax: Any, scenario: Scenario) -> None:
    """Bounds, static obstacles, road boundaries and the reference path."""
    from matplotlib.patches import Polygon as MplPolygon

    x0, y0, x1, y1 = scenario.bounds
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.6", lw=0.8)
    for poly in scenario.obstacle_polygons:
        ax.add_patch(MplPolygon(poly, closed=True, facecolor="tab:green", edgecolor="darkgreen",
                                alpha=0.55, lw=1.0, zorder=2))
    for b in scenario.road_boundaries:
        ax.plot(b[:, 0], b[:, 1], color="goldenrod", lw=2.0, zorder=2)
    path = np.asarray(scenario.ego.path)
    ax.plot(path[:, 0], path[:, 1], "--", color="0.35", lw=1.0, label="reference path", zorder=3)
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _draw_tree(ax: Any, tree: Any) -> None:
    from matplotlib.collections import LineCollection

    if tree is None:
        return
    if isinstance(tree, np.ndarray) and tree.ndim == 3 and tree.shape[1:] == (2, 2):
        segs: list[FloatArray] = [np.asarray(seg) for seg in tree]
    else:
        segs = [np.asarray(t)[:, :2] for t in tree if len(t) >= 2]
    if segs:
        ax.add_collection(LineCollection(segs, colors="tab:cyan", linewidths=0.5, alpha=0.6,
                                         zorder=3, label="search tree"))


def _footprint_patch(state: FloatArray, length: float, width: float, rear: float,
                     **kw: Any) -> Any:
    from matplotlib.patches import Polygon as MplPolygon

    c = footprint_corners(state[1], state[2], state[3], length, width, rear)
    return MplPolygon(c, closed=True, **kw)


def draw_result(ax: Any, scenario: Scenario, result: SimResult, upto: int | None = None,
                show_plan: bool = True) -> None:
    """Everything of ``result`` up to state index ``upto`` (all when None)."""
    from matplotlib.collections import LineCollection

    ego = result.agents[0]
    states = ego.states if upto is None else ego.states[: upto + 1]
    # The plan and the sensor view at the last replan before `upto`.
    t_now = states[-1, 0]
    plan = None
    for rec in result.plans:
        if rec.t <= t_now + 1e-9:
            plan = rec
    frame = None
    if result.frames:
        idx = len(result.frames) - 1 if upto is None else min(max(upto - 1, 0),
                                                               len(result.frames) - 1)
        if upto is None and plan is not None:
            # the first frame after the last plan: what the ego saw when it planned
            idx = next((i for i, f in enumerate(result.frames) if f.t > plan.t), idx)
        frame = result.frames[idx]
    if show_plan and plan is not None:
        _draw_tree(ax, plan.tree)
        if plan.closed is not None and len(plan.closed):
            closed = np.asarray(plan.closed)
            ax.plot(closed[:, 0], closed[:, 1], ".", ms=2, color="tab:blue", alpha=0.5,
                    zorder=3, label="closed list")
        ax.plot(*plan.start[:2], marker="*", ms=13, color="magenta", mec="k", zorder=7,
                label="start")
        ax.plot(*plan.goal[:2], marker="*", ms=13, color="red", mec="k", zorder=7,
                label="goal")
    if frame is not None:
        if len(frame.scan_points):
            ax.plot(frame.scan_points[:, 0], frame.scan_points[:, 1], ".", ms=3,
                    color="crimson", zorder=5, label="LiDAR points")
        for i, box in enumerate(frame.boxes):
            closed_box = np.vstack([box, box[:1]])
            ax.plot(closed_box[:, 0], closed_box[:, 1], color="tab:blue", lw=1.2, zorder=6,
                    label="L-shape boxes" if i == 0 else None)
        if result.paths and 0 <= frame.path_index < len(result.paths):
            cur = result.paths[frame.path_index]
            ax.plot(cur[:, 0], cur[:, 1], color="darkorange", lw=1.8, zorder=4,
                    label="planned path")
    # Driven trajectory coloured by speed.
    if len(states) >= 2:
        pts = states[:, 1:3]
        segs = list(np.stack([pts[:-1], pts[1:]], axis=1))
        lc = LineCollection(segs, cmap="viridis", linewidths=2.5, zorder=6)
        lc.set_array(states[1:, 4])
        lc.set_clim(0.0, max(scenario.ego.desired_speed, 0.1))
        ax.add_collection(lc)
        if upto is None:
            ax.figure.colorbar(lc, ax=ax, fraction=0.04, pad=0.02, label="ego speed [m/s]")
    every = max(1, round(2.0 / scenario.dt_s))
    for row in states[::every]:
        ax.add_patch(_footprint_patch(row, ego.length, ego.width, ego.rear_overhang,
                                      fill=False, edgecolor="tab:blue", lw=0.6, alpha=0.5,
                                      zorder=5))
    ax.add_patch(_footprint_patch(states[-1], ego.length, ego.width, ego.rear_overhang,
                                  facecolor="tab:blue", edgecolor="navy", alpha=0.8, zorder=8))
    for i, agent in enumerate(result.agents[1:]):
        colour = TRAFFIC_COLOURS[i % len(TRAFFIC_COLOURS)]
        st = agent.states if upto is None else agent.states[: upto + 1]
        ax.plot(st[:, 1], st[:, 2], color=colour, lw=1.2, alpha=0.8, zorder=5,
                label=f"vehicle {agent.id}")
        if st[-1, 0] < t_now - 1e-6:
            continue  # the vehicle has left the scene
        ax.add_patch(_footprint_patch(st[-1], agent.length, agent.width, agent.rear_overhang,
                                      facecolor=colour, edgecolor="k", alpha=0.8, zorder=8))
    if result.collision is not None and upto is None:
        last = ego.states[-1]
        ax.plot(last[1], last[2], "x", ms=16, mew=3, color="red", zorder=9, label="collision")
    if result.outcome == "stopped" and upto is None:
        # where the ego stopped, and why (the behaviour layer's stop reason)
        last = ego.states[-1]
        why = result.stop_reason.value.replace("_", " ") if result.stop_reason else "stopped"
        ax.plot(last[1], last[2], "o", ms=14, mfc="none", mew=2.5, color="gold", zorder=9,
                label=f"stopped: {why}")
        ax.annotate(f"stopped: {why}", (last[1], last[2]), xytext=(8, 8),
                    textcoords="offset points", fontsize=8, zorder=9,
                    bbox={"boxstyle": "round", "fc": "lightyellow", "alpha": 0.9})


def title_of(result: SimResult, t: float | None = None) -> str:
    head = f"{result.scenario}: {result.outcome.replace('_', ' ')}"
    if result.stop_reason is not None:
        head += f" ({result.stop_reason.value.replace('_', ' ')})"
    if t is not None:
        return f"{result.scenario}  t = {t:5.1f} s"
    return f"{head}  ({result.sim_time_s:.1f} s, {result.replans} plans, " \
           f"min clearance {result.min_clearance_m:.2f} m)"


def save_figure(scenario: Scenario, result: SimResult, path: str | Path, dpi: int = 120) -> Path:
    """Write the run's figure (PNG) to ``path``."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(8, 7))
    try:
        draw_world(ax, scenario)
        draw_result(ax, scenario, result)
        ax.set_title(title_of(result), fontsize=10)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles, strict=False))
        ax.legend(uniq.values(), uniq.keys(), loc="upper left", fontsize=7, framealpha=0.8)
        fig.tight_layout()
        out = Path(path)
        fig.savefig(out, dpi=dpi)
    finally:
        plt.close(fig)
    return out
