"""Shared by ``simulate`` and ``demo``: run the closed loop, write the outputs, summarise."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..fileio import atomic_write_text, dumps_json


def prepare_out_dir(out: str, option: str = "--out") -> Path:
    """Create the output folder (and its parents); any problem is one InputError line."""
    from ._checks import nonempty_path

    path = nonempty_path(option, out)
    if path.exists() and not path.is_dir():
        raise InputError(f"{out}: {option}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: {option}: cannot create the directory ({exc.strerror})"
                         ) from None
    if not os.access(path, os.W_OK):
        raise InputError(f"{out}: {option}: the directory is not writable")
    return path


def write_json_atomic(path: Path, data: Any) -> None:
    atomic_write_text(path, dumps_json(data, indent=1) + "\n")


def drive(scenario: Any, out_dir: Path, seed: int, animation: bool, mcap: bool = False,
          return_result: bool = False) -> Any:
    """Run the closed loop with a recorder and write result.json, recording.json.gz (for
    ``export``), figure.png, replay.html, and animation.gif / drive.mcap on request. Returns
    the exit code, or (exit code, SimResult) with ``return_result``."""
    from ..sim.loop import simulate
    from ..sim.recording import RECORDING_FILE, Recording
    from ..viz.figure import save_figure
    from ..viz.replay import save_replay

    names = ["result.json", RECORDING_FILE, "figure.png", "replay.html"]
    names += (["animation.gif"] if animation else []) + (["drive.mcap"] if mcap else [])
    # A folder where an output file belongs would fail only after the whole drive: refuse now.
    for name in names:
        if (out_dir / name).exists() and not (out_dir / name).is_file():
            raise InputError(f"{out_dir / name}: --out: exists and is not a file")
    recording = Recording()
    result = simulate(scenario, seed=seed, recorder=recording)
    try:
        data = result.to_dict()
        write_json_atomic(out_dir / "result.json", data)
        files = [out_dir / "result.json", recording.save(out_dir / RECORDING_FILE),
                 save_figure(scenario, result, out_dir / "figure.png"),
                 save_replay(scenario, data, recording, out_dir / "replay.html")]
        if mcap:
            from ..viz.mcap import save_mcap

            files.append(save_mcap(scenario, data, recording, out_dir / "drive.mcap"))
        if animation:
            from ..viz.animation import save_animation

            files.append(save_animation(scenario, result, out_dir / "animation.gif"))
    except OSError as exc:  # e.g. result.json is a folder, the disk is full
        from ._checks import output_error

        raise output_error(exc, "--out") from None
    summarise(result, files)
    return (0, result) if return_result else 0


def summarise(result: Any, files: list[Path]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(file=sys.stdout, highlight=False)
    colour = {"reached_goal": "green", "collision": "red", "timeout": "yellow",
              "stopped": "yellow"}.get(result.outcome, "white")
    table = Table(title=f"{result.scenario} ({result.environment}, seed {result.seed})",
                  show_header=False, title_justify="left")
    table.add_column("what", style="bold")
    table.add_column("value")
    table.add_row("outcome", f"[{colour}]{result.outcome.replace('_', ' ')}[/{colour}]")
    if result.collision:
        table.add_row("collision", f"with {result.collision['with']} at "
                                   f"{result.collision['time_s']:.2f} s")
    table.add_row("simulated time", f"{result.sim_time_s:.2f} s")
    rtf = result.sim_time_s / result.wall_time_s if result.wall_time_s > 0 else float("inf")
    table.add_row("wall time", f"{result.wall_time_s:.2f} s ({rtf:.0f}x real time)")
    table.add_row("driven", f"{result.path_length_m:.2f} m")
    clear = result.min_clearance_m
    table.add_row("min clearance", f"{clear:.2f} m" if math.isfinite(clear) else "none in range")
    table.add_row("max lateral error", f"{result.max_lateral_error_m:.2f} m")
    pt = result.to_dict(include_states=False)["plan_time_s"]
    table.add_row("plans", f"{result.replans} (p50 {pt['p50'] * 1e3:.1f} ms, "
                           f"p95 {pt['p95'] * 1e3:.1f} ms, max {pt['max'] * 1e3:.1f} ms)")
    for f in files:
        table.add_row("wrote", str(f))
    console.print(table)
