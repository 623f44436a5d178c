"""What inputs cost: ``hybrid-planner validate`` on large scenario files, time and peak memory.

Writes scenario files that are large in each way a file can be (one polygon of many vertices,
many obstacles, long paths and trajectories, and files of up to 50 MB of every kind), runs
``validate`` on each in a fresh process, and prints one JSON object: per file its size, exit
code, first line of stderr, wall time and peak RSS. The goal (docs/scenarios.md, "Limits"):
every file up to 50 MB is validated, or refused with exit 2, within 5 s and 1 GB.

    python benchmarks/input_limits.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
from hybrid_planner.scenario.io import MAX_FILE_BYTES  # noqa: E402

MB = 1024 * 1024


def _base(n_text: str = "") -> dict[str, Any]:
    return {"version": 1, "name": "big", "environment": "unstructured",
            "bounds": [0, 0, 200, 200],
            "ego": {"pose": {"x": 5, "y": 5}, "path": [[5, 5], [60, 5]]}}


def star_polygon(n: int, cx: float = 100.0, cy: float = 100.0, r: float = 40.0
                 ) -> list[list[float]]:
    """A simple (star-shaped) polygon of ``n`` vertices: radius jittered deterministically."""
    return [[round(cx + r * (1 + 0.075 * math.sin(7.3 * k)) * math.cos(2 * math.pi * k / n), 6),
             round(cy + r * (1 + 0.075 * math.sin(7.3 * k)) * math.sin(2 * math.pi * k / n), 6)]
            for k in range(n)]


def one_polygon(n: int) -> dict[str, Any]:
    d = _base()
    d["static_obstacles"] = [{"type": "polygon", "points": star_polygon(n)}]
    return d


def many_boxes(n: int) -> dict[str, Any]:
    d = _base()
    side = math.ceil(math.sqrt(n))
    d["static_obstacles"] = [{"type": "box", "x": 70 + 120 * (k % side) / side,
                              "y": 70 + 120 * (k // side) / side, "length": 0.05, "width": 0.05}
                             for k in range(n)]
    return d


def long_path(n: int) -> dict[str, Any]:
    d = _base()
    d["ego"]["path"] = [[5 + 190 * k / n, 5 + 0.5 * math.sin(k)] for k in range(n)]
    return d


def long_trajectory(n: int) -> dict[str, Any]:
    d = _base()
    d["vehicles"] = [{"id": "r", "pose": {"x": 100, "y": 100}, "path": [[100, 100], [150, 100]],
                      "trajectory": [[0.01 * k, 100 + 1e-3 * k, 100, 0] for k in range(n)]}]
    return d


def many_polygons(n: int, vertices: int) -> dict[str, Any]:
    d = _base()
    side = math.ceil(math.sqrt(n))
    d["static_obstacles"] = [{"type": "polygon", "points": star_polygon(
        vertices, 70 + 120 * (k % side) / side, 70 + 120 * (k // side) / side, 0.02)}
        for k in range(n)]
    return d


# The child reports its own peak RSS (VmHWM) on exit: a fork's rusage would count this
# parent's memory (the generated documents) as the child's.
_CHILD = """
import atexit, sys
def peak():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            sys.stdout.write("PEAK_KB " + line.split()[1] + "\\n")
atexit.register(peak)
from hybrid_planner.cli import main
sys.exit(main(sys.argv[1:]))
"""


def many_vehicle_paths(n: int, waypoints: int) -> dict[str, Any]:
    """``n`` vehicles on a grid, each with a long wiggly path (the densest file of allowed
    content: every path point is checked)."""
    d = _base()
    d["vehicles"] = [{"id": f"v{k}", "pose": {"x": 20 + 15 * (k % 10), "y": 20 + 15 * (k // 10)},
                      "path": [[round(20 + 15 * (k % 10) + 10 * j / waypoints, 6),
                                round(20 + 15 * (k // 10) + 0.3 * math.sin(j), 6)]
                               for j in range(waypoints)]}
                     for k in range(n)]
    return d


def run_validate(path: Path) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, "validate", "-q", str(path)],
                          capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    peak_kb = next((int(x.split()[1]) for x in proc.stdout.splitlines()
                    if x.startswith("PEAK_KB")), 0)
    err = proc.stderr.strip()
    return {"bytes": path.stat().st_size, "exit": proc.returncode,
            "stderr": err.splitlines()[0][:160] if err else "",
            "wall_s": round(wall, 2), "peak_rss_mb": round(peak_kb / 1024, 1)}


def cases(quick: bool) -> list[tuple[str, dict[str, Any], str]]:
    out: list[tuple[str, dict[str, Any], str]] = []
    for n in ((3_000, 20_000) if quick else (3_000, 20_000, 100_000, 1_000_000)):
        out.append((f"polygon-{n}-vertices", one_polygon(n), "json"))
    out.append(("polygon-20000-vertices-yaml", one_polygon(20_000), "yaml"))
    for n in ((1_000,) if quick else (1_000, 10_000, 300_000)):
        out.append((f"boxes-{n}", many_boxes(n), "json"))
    for n in ((10_000,) if quick else (10_000, 1_000_000)):
        out.append((f"path-{n}-waypoints", long_path(n), "json"))
    for n in ((10_000,) if quick else (50_000, 1_000_000)):
        out.append((f"trajectory-{n}-states", long_trajectory(n), "json"))
    if not quick:
        out.append(("polygons-500x100", many_polygons(500, 100), "json"))
        out.append(("vehicles-100x4000-waypoints", many_vehicle_paths(100, 4_000), "json"))
    return out


def padded_to(doc: dict[str, Any], size: int, fmt: str) -> str:
    """The document as text of about ``size`` bytes: a valid file padded with spaces (a size
    a parser must read through) -- the 50 MB case of each kind."""
    text = json.dumps(doc) if fmt == "json" else _yaml(doc)
    return text + " " * max(0, size - len(text) - 1) + "\n"


def _yaml(doc: dict[str, Any]) -> str:
    import yaml

    return yaml.safe_dump(doc, default_flow_style=None, width=100)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small cases only")
    args = ap.parse_args()
    rows: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, doc, fmt in cases(args.quick):
            path = Path(tmp) / f"{name}.{fmt}"
            path.write_text(json.dumps(doc) if fmt == "json" else _yaml(doc))
            rows[name] = run_validate(path)
        if not args.quick:
            # Just under the JSON limit (parsed, then validated), and 50 MB of either kind.
            for label, size, fmt in (("padded-10mb-json", MAX_FILE_BYTES - 64, "json"),
                                     ("padded-50mb-json", 50 * MB, "json"),
                                     ("padded-50mb-yaml", 50 * MB, "yaml")):
                path = Path(tmp) / f"{label}.{fmt}"
                path.write_text(padded_to(one_polygon(100), size, fmt))
                rows[label] = run_validate(path)
    worst = max(rows.values(), key=lambda r: r["wall_s"])
    print(json.dumps({"cases": rows, "load_average_1min": round(os.getloadavg()[0], 1),
                      "max_wall_s": worst["wall_s"],
                      "max_peak_rss_mb": max(r["peak_rss_mb"] for r in rows.values())},
                     indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
