"""``replay.html``: one self-contained page (script, style and data inline, no network) that
replays a drive: a time slider with play/pause and speed, the figure's layers with toggles,
hover and click details of tracks, vehicles and plans (docs/inspecting.md).

The page's script is ``data/replay.html`` (hand-written canvas drawing, about 300 lines: a
plotting library inlined would weigh several MB per file). The data is one JSON object in a
``<script type="application/json">`` element; coordinates are rounded to 1 cm and each plan's
search tree is thinned to :data:`MAX_TREE_SEGMENTS` branches, so that a 40 s drive stays well
under a few MB.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_text
from ..scenario.model import Scenario
from ..sim.recording import Recording, thin_tree

MAX_TREE_SEGMENTS = 600
DIGITS = 2  # 1 cm


def _r(a: Any, digits: int = DIGITS) -> Any:
    return np.round(np.asarray(a, dtype=float), digits).tolist()


def replay_data(scenario: Scenario, result: Mapping[str, Any],
                recording: Recording | None) -> dict[str, Any]:
    """The page's data object (plain JSON values)."""
    clearance = result.get("min_clearance_m")
    meta = {"scenario": str(result.get("scenario", scenario.name)),
            "outcome": str(result.get("outcome")), "seed": result.get("seed"),
            "sim_time_s": float(result.get("sim_time_s", 0.0)),
            "min_clearance_m": clearance, "stop_reason": result.get("stop_reason"),
            "collision": result.get("collision"), "dt_s": scenario.dt_s}
    world = {"bounds": list(scenario.bounds), "bounds_polygon": _r(scenario.bounds_polygon),
             "obstacles": [_r(p) for p in scenario.obstacle_polygons],
             "road": [_r(b) for b in scenario.road_boundaries],
             "reference": _r(np.asarray(scenario.ego.path, dtype=float))}
    agents = [{"id": str(a["id"]), "length": float(a["length"]), "width": float(a["width"]),
               "rear_overhang": float(a["rear_overhang"]),
               "states": [[round(float(r[0]), 4), *(round(float(v), 3) for v in r[1:5])]
                          for r in a["states"]]}
              for a in result["agents"]]
    behaviour = [{"t": float(b.get("t", 0.0)), "from": b.get("from"), "to": b.get("to"),
                  "reason": b.get("reason")}
                 for b in result.get("behaviour") or [] if isinstance(b, Mapping)]
    data: dict[str, Any] = {"meta": meta, "world": world, "agents": agents,
                            "behaviour": behaviour, "recorded": recording is not None,
                            "steps": [], "scans": [], "paths": [], "plans": []}
    if recording is None:
        return data
    data["steps"] = [[round(f.t, 4), round(f.steer_rad, 4), round(f.accel_mps2, 3),
                      round(f.lateral_error_m, 4), k]
                     for f, k in zip(recording.frames, recording.path_index, strict=True)]
    scans = []
    for i, f in enumerate(recording.frames):
        if not f.sensed:
            continue
        scans.append({
            "step": i,
            "points": np.round(np.asarray(f.points, dtype=float).ravel(), DIGITS).tolist(),
            "detections": [_r(c) for c in f.detections],
            "tracks": [{"id": tr.id, "corners": _r(tr.corners), "speed": round(tr.speed, 3),
                        "velocity": [round(tr.velocity[0], 3), round(tr.velocity[1], 3)],
                        "moving": tr.is_moving, "length": round(tr.length, 2),
                        "width": round(tr.width, 2)} for tr in f.tracks]})
    data["scans"] = scans
    data["paths"] = [_r(np.asarray(p)[:, :2]) for p in recording.paths]
    plans = []
    for p in recording.plans:
        tree = thin_tree(p.tree, MAX_TREE_SEGMENTS)
        total = 0 if p.tree is None else len(np.asarray(p.tree))
        plans.append({"t": round(p.t, 4), "reason": p.reason, "status": p.status,
                      "plan_time_s": round(p.plan_time_s, 5),
                      "expanded_nodes": int(p.expanded_nodes),
                      "start": [round(v, 3) for v in p.start],
                      "goal": [round(v, 3) for v in p.goal],
                      "path": None if p.path is None else _r(np.asarray(p.path)[:, :2]),
                      "tree": None if tree is None else np.round(tree.ravel(), DIGITS).tolist(),
                      "tree_total": total, "tree_shown": 0 if tree is None else len(tree)})
    data["plans"] = plans
    return data


def _json_for_script(data: Any) -> str:
    """JSON safe inside a <script> element: every ``<`` escaped, so that no ``</script>`` or
    ``<!--`` in a name can end or confuse the element."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False, default=lambda v: None)
    return text.replace("<", "\\u003c")


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def replay_html(scenario: Scenario, result: Mapping[str, Any],
                recording: Recording | None) -> str:
    """The page as text."""
    template = files("hybrid_planner").joinpath("data/replay.html").read_text(encoding="utf-8")
    data = _finite(replay_data(scenario, result, recording))
    title = html.escape(f"{data['meta']['scenario']}: {data['meta']['outcome']} (replay)")
    head, rest = template.split("__TITLE__", 1)
    middle, tail = rest.split("__DATA__", 1)
    return head + title + middle + _json_for_script(data) + tail


def save_replay(scenario: Scenario, result: Mapping[str, Any], recording: Recording | None,
                path: str | Path) -> Path:
    """Write the page to ``path`` (atomically)."""
    out = Path(path)
    atomic_write_text(out, replay_html(scenario, result, recording))
    return out
