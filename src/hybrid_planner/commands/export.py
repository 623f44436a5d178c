"""``hybrid-planner export RESULT.json --scenario FILE --mcap OUT.mcap``: the MCAP log (and,
with ``--html``, the replay page) of a saved drive, without running it again."""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path
from typing import Any

HELP = ("write drive.mcap (and/or replay.html) from a saved result.json and its scenario; "
        "uses recording.json.gz beside the result when it is there")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("result", metavar="RESULT.json",
                        help="a result.json (or a .json.gz of evaluate --save-results)")
    parser.add_argument("--scenario", required=True, metavar="FILE",
                        help="the scenario file the result was driven on")
    parser.add_argument("--mcap", metavar="OUT.mcap", help="write the MCAP log here")
    parser.add_argument("--html", metavar="OUT.html", help="write the replay page here")
    parser.add_argument("--recording", metavar="FILE",
                        help="the drive's recording (default: recording.json.gz beside "
                             "RESULT.json, if there)")


def _load_result(path: Path) -> dict[str, Any]:
    from ..errors import InputError

    try:
        raw = path.read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        data = json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except (ValueError, EOFError) as exc:  # JSON, UTF-8 and gzip errors
        raise InputError(f"{path}: not a result file ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a result object")
    agents = data.get("agents")
    if not isinstance(agents, list) or not agents:
        raise InputError(f"{path}: agents: missing (the result was saved without its states)")
    for i, a in enumerate(agents):
        if not isinstance(a, dict):
            raise InputError(f"{path}: agents[{i}]: not an object")
        for key in ("id", "length", "width", "rear_overhang"):
            if key not in a:
                raise InputError(f"{path}: agents[{i}].{key}: missing")
        st = a.get("states")
        if not isinstance(st, list) or not st or not all(
                isinstance(r, list) and len(r) == 5
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in r)
                for r in st):
            raise InputError(f"{path}: agents[{i}].states: expected rows [t, x, y, yaw, speed]")
    return data


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..scenario.io import load_scenario
    from ..sim.recording import RECORDING_FILE, Recording
    from ._checks import nonempty_path

    if args.mcap is None and args.html is None:
        raise InputError("export: give --mcap OUT.mcap and/or --html OUT.html")
    result_path = Path(args.result)
    result = _load_result(result_path)
    scenario = load_scenario(args.scenario)
    if result.get("scenario") not in (None, scenario.name):
        raise InputError(f"{result_path}: scenario: is {result.get('scenario')!r}, but "
                         f"{args.scenario} is {scenario.name!r}")
    rec_path = (Path(args.recording) if args.recording is not None
                else result_path.with_name(RECORDING_FILE))
    recording = None
    if args.recording is not None or rec_path.is_file():
        try:
            recording = Recording.load(rec_path)
        except FileNotFoundError:
            raise InputError(f"{rec_path}: --recording: no such file") from None
        except (OSError, ValueError, KeyError, TypeError, EOFError) as exc:
            raise InputError(f"{rec_path}: --recording: not a recording "
                             f"({type(exc).__name__}: {exc})") from None
        n_states = len(result["agents"][0]["states"])
        if len(recording.frames) != n_states - 1:
            raise InputError(f"{rec_path}: --recording: {len(recording.frames)} steps, but "
                             f"{result_path} has {n_states} states (another drive?)")
    else:
        sys.stderr.write(f"{rec_path}: not found; the export holds the world, the vehicles and "
                         "the ego's states only (simulate writes the recording)\n")
    written = []
    for option, value in (("--mcap", args.mcap), ("--html", args.html)):
        if value is None:
            continue
        target = nonempty_path(option, value)
        try:
            if option == "--mcap":
                from ..viz.mcap import save_mcap

                written.append(save_mcap(scenario, result, recording, target))
            else:
                from ..viz.replay import save_replay

                written.append(save_replay(scenario, result, recording, target))
        except OSError as exc:
            raise InputError(f"{target}: {option}: cannot write ({exc.strerror or exc})"
                             ) from None
    for w in written:
        sys.stdout.write(f"wrote {w}\n")
    return 0
