"""What the closed loop saw and decided, step by step: the data behind ``drive.mcap`` and
``replay.html`` (docs/inspecting.md).

The loop (:class:`~hybrid_planner.sim.loop.ClosedLoop`) takes an optional ``recorder``; when
one is given it hands it one :class:`Frame` per simulation step (after sensing, deciding and
steering, before the world moves) and one :class:`PlanFrame` per planner call. Nothing here
is part of ``result.json``: a :class:`Recording` is saved next to it, compactly
(``recording.json.gz``), for ``hybrid-planner export``.

Frames hold references to the loop's arrays (read-only, never copied per step), so recording
costs a few microseconds a step; thinning and rounding happen once, when the recording is
written (:meth:`Recording.to_dict`).
"""

from __future__ import annotations

import gzip
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..fileio import dumps_json
from ..geometry import FloatArray

RECORDING_FILE = "recording.json.gz"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class TrackView:
    """A tracked object as the ego believed it: id, box corners (4, 2), velocity, moving."""

    id: int
    corners: FloatArray
    velocity: tuple[float, float]
    speed: float
    is_moving: bool
    length: float
    width: float


@dataclass(frozen=True)
class Frame:
    """One step of the loop at time ``t`` (s), as the ego saw it.

    ``sensed`` is True on the steps where the LiDAR swept (``points``, ``detections`` and
    ``tracks`` are new then; on the other steps they repeat the last sweep's). ``path`` (M, 3)
    is the path being followed (the loop's own array: a new array means a new path);
    ``lateral_error_m`` is the rear axle's signed distance to it; ``steer_rad`` and
    ``accel_mps2`` the commands of this step; ``behaviour`` the loop's behaviour state when
    it has one (None otherwise: result.json's ``behaviour`` list then tells the story).
    """

    t: float
    ego: tuple[float, float, float, float]  # x, y, yaw, speed (rear axle)
    steer_rad: float
    accel_mps2: float
    lateral_error_m: float
    sensed: bool
    points: FloatArray  # (N, 2) LiDAR returns of the last sweep (road returns filtered)
    detections: tuple[FloatArray, ...]  # (4, 2) corners of each L-shape box of the last sweep
    tracks: tuple[TrackView, ...]
    path: FloatArray
    behaviour: str | None = None


@dataclass(frozen=True)
class PlanFrame:
    """One planner call: when, why, with what outcome; ``path`` (M, 3) is what the planner
    returned (None when it found nothing), ``tree`` its search tree as (E, 2, 2) chords."""

    t: float
    reason: str
    status: str
    plan_time_s: float
    expanded_nodes: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    path: FloatArray | None
    tree: FloatArray | None


class Recorder(Protocol):
    """What the closed loop calls when it is given a ``recorder``."""

    def on_step(self, frame: Frame) -> None: ...

    def on_plan(self, plan: PlanFrame) -> None: ...


def track_view(track: Any) -> TrackView:
    """A :class:`TrackView` of a perception ``Track``."""
    box = track.box
    return TrackView(int(track.id), box.corners(), (float(track.velocity[0]),
                                                    float(track.velocity[1])),
                     float(track.speed), bool(track.is_moving), float(box.length),
                     float(box.width))


@dataclass
class Recording:
    """A :class:`Recorder` that keeps everything, and its compact file form."""

    frames: list[Frame] = field(default_factory=list)
    plans: list[PlanFrame] = field(default_factory=list)
    paths: list[FloatArray] = field(default_factory=list)  # every path followed, in order
    path_index: list[int] = field(default_factory=list)  # per frame, into ``paths``

    # ------------------------------------------------------------------ Recorder
    def on_step(self, frame: Frame) -> None:
        if not self.paths or frame.path is not self.paths[-1]:
            self.paths.append(frame.path)
        self.path_index.append(len(self.paths) - 1)
        self.frames.append(frame)

    def on_plan(self, plan: PlanFrame) -> None:
        self.plans.append(plan)

    # ------------------------------------------------------------------ queries
    def sensed_frames(self) -> list[Frame]:
        return [f for f in self.frames if f.sensed]

    # ------------------------------------------------------------------ file form
    def to_dict(self, max_tree_segments: int = 1500, digits: int = 3) -> dict[str, Any]:
        """Plain values: per-step scalars for every step, the scene (points, boxes, tracks)
        only for sensed steps, each plan's tree thinned to at most ``max_tree_segments``
        chords (evenly), coordinates rounded to ``digits`` decimals (1 mm)."""

        def arr(a: Any) -> Any:
            if a is None:
                return None
            return np.round(np.asarray(a, dtype=float), digits).tolist()

        steps = [[round(f.t, 6), *(round(v, 5) for v in f.ego), round(f.steer_rad, 5),
                  round(f.accel_mps2, 5), round(f.lateral_error_m, 5), k]
                 for f, k in zip(self.frames, self.path_index, strict=True)]
        scans = []
        for i, f in enumerate(self.frames):
            if not f.sensed:
                continue
            scans.append({
                "step": i, "points": arr(f.points),
                "detections": [arr(c) for c in f.detections],
                "tracks": [{"id": tr.id, "corners": arr(tr.corners),
                            "velocity": [round(tr.velocity[0], 4), round(tr.velocity[1], 4)],
                            "speed": round(tr.speed, 4), "moving": tr.is_moving,
                            "length": round(tr.length, 3), "width": round(tr.width, 3)}
                           for tr in f.tracks]})
        behaviour = [[i, f.behaviour] for i, f in enumerate(self.frames)
                     if f.behaviour is not None
                     and (i == 0 or self.frames[i - 1].behaviour != f.behaviour)]
        return {
            "version": FORMAT_VERSION,
            "steps_columns": ["t", "x", "y", "yaw", "speed", "steer", "accel", "lateral_error",
                              "path_index"],
            "steps": steps,
            "scans": scans,
            "behaviour": behaviour,
            "paths": [arr(p) for p in self.paths],
            "plans": [{"t": round(p.t, 6), "reason": p.reason, "status": p.status,
                       "plan_time_s": round(p.plan_time_s, 6),
                       "expanded_nodes": int(p.expanded_nodes),
                       "start": [round(v, 4) for v in p.start],
                       "goal": [round(v, 4) for v in p.goal],
                       "path": arr(p.path), "tree": arr(thin_tree(p.tree, max_tree_segments))}
                      for p in self.plans],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Recording:
        """The inverse of :meth:`to_dict` (thinned and rounded); raises ValueError or
        KeyError on a malformed object."""
        if data.get("version") != FORMAT_VERSION:
            raise ValueError(f"version: expected {FORMAT_VERSION}, got {data.get('version')!r}")

        def a2(v: Any, cols: int) -> FloatArray:
            out = np.asarray(v if v is not None else [], dtype=float)
            return out.reshape(-1, cols) if out.size else np.zeros((0, cols))

        scans = {int(s["step"]): s for s in data["scans"]}
        behaviour = {int(i): str(b) for i, b in data.get("behaviour", [])}
        paths = [a2(p, 3) for p in data["paths"]]
        frames: list[Frame] = []
        index: list[int] = []
        last: dict[str, Any] = {"points": np.zeros((0, 2)), "detections": (), "tracks": ()}
        state: str | None = None
        for i, row in enumerate(data["steps"]):
            t, x, y, yaw, v, steer, accel, lat, pidx = row
            s = scans.get(i)
            if s is not None:
                last = {"points": a2(s["points"], 2),
                        "detections": tuple(a2(c, 2) for c in s["detections"]),
                        "tracks": tuple(TrackView(int(tr["id"]), a2(tr["corners"], 2),
                                                  (float(tr["velocity"][0]),
                                                   float(tr["velocity"][1])),
                                                  float(tr["speed"]), bool(tr["moving"]),
                                                  float(tr["length"]), float(tr["width"]))
                                        for tr in s["tracks"])}
            state = behaviour.get(i, state)
            frames.append(Frame(float(t), (float(x), float(y), float(yaw), float(v)),
                                float(steer), float(accel), float(lat), s is not None,
                                last["points"], last["detections"], last["tracks"],
                                paths[int(pidx)], state))
            index.append(int(pidx))
        plans = [PlanFrame(float(p["t"]), str(p["reason"]), str(p["status"]),
                           float(p["plan_time_s"]), int(p["expanded_nodes"]),
                           (float(p["start"][0]), float(p["start"][1]), float(p["start"][2])),
                           (float(p["goal"][0]), float(p["goal"][1]), float(p["goal"][2])),
                           None if p["path"] is None else a2(p["path"], 3),
                           None if p["tree"] is None else
                           np.asarray(p["tree"], dtype=float).reshape(-1, 2, 2))
                 for p in data["plans"]]
        return cls(frames, plans, paths, index)

    def save(self, path: str | Path) -> Path:
        """Write the compact form, gzip-compressed JSON."""
        out = Path(path)
        text = dumps_json(self.to_dict(), separators=(",", ":"))
        with gzip.open(out, "wt", encoding="utf-8", compresslevel=5) as fh:
            fh.write(text)
        return out

    @classmethod
    def load(cls, path: str | Path) -> Recording:
        with gzip.open(Path(path), "rt", encoding="utf-8") as fh:
            return cls.from_dict(json.load(fh))


def thin_tree(tree: Any, max_segments: int) -> FloatArray | None:
    """At most ``max_segments`` chords of a search tree (E, 2, 2), taken evenly in expansion
    order (so that the thinned tree still shows how far the search spread)."""
    if tree is None:
        return None
    a = np.asarray(tree, dtype=float)
    if a.ndim != 3 or a.shape[1:] != (2, 2):
        return None
    if len(a) <= max_segments:
        return a
    idx = np.linspace(0, len(a) - 1, max_segments).round().astype(int)
    return a[np.unique(idx)]


def frame_at(frames: list[Frame], t: float) -> Frame | None:
    """The last frame at or before time ``t`` (None before the first)."""
    if not frames:
        return None
    ts = np.fromiter((f.t for f in frames), dtype=float, count=len(frames))
    i = int(np.searchsorted(ts, t + 1e-9, side="right")) - 1
    return frames[i] if i >= 0 else None


def finite(value: float) -> float | None:
    return value if math.isfinite(value) else None
