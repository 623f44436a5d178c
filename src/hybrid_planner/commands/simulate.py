"""``hybrid-planner simulate FILE``: the whole closed loop on one scenario."""

from __future__ import annotations

import argparse

HELP = ("run the closed loop on a scenario; writes result.json, recording.json.gz, figure.png, "
        "replay.html, animation.gif (and drive.mcap with --mcap)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="scenario file (YAML or JSON)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default: out/<scenario name>, characters "
                             "unsafe in a folder name replaced by _)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--no-animation", action="store_true", help="skip animation.gif")
    parser.add_argument("--mcap", action="store_true",
                        help="also write DIR/drive.mcap (Foxglove schemas; docs/inspecting.md)")


def run(args: argparse.Namespace) -> int:
    from ..scenario.io import load_scenario
    from ._checks import nonnegative_int, safe_dirname
    from ._drive import drive, prepare_out_dir

    nonnegative_int("--seed", args.seed)
    scenario = load_scenario(args.file)
    # The name is free text from the file: "../x" must not lead the default folder out of out/.
    out = prepare_out_dir(f"out/{safe_dirname(scenario.name)}" if args.out is None else args.out)
    return drive(scenario, out, args.seed, animation=not args.no_animation, mcap=args.mcap)
