"""``hybrid-planner demo``: the built-in Fig. 10 situation, closed loop, with figures."""

from __future__ import annotations

import argparse

HELP = ("run the built-in demo (the paper's Fig. 10: parked obstacle, crossing vehicle); "
        "writes result.json, figure.png, replay.html, animation.gif")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/demo", metavar="DIR",
                        help="output directory (default out/demo)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--no-animation", action="store_true", help="skip animation.gif")


def run(args: argparse.Namespace) -> int:
    from importlib.resources import files

    from ..scenario.io import loads_scenario
    from ._checks import nonnegative_int
    from ._drive import drive, prepare_out_dir

    nonnegative_int("--seed", args.seed)
    text = files("hybrid_planner").joinpath("data/demo.yaml").read_text(encoding="utf-8")
    scenario = loads_scenario(text, source="demo.yaml")
    out = prepare_out_dir(args.out)
    return drive(scenario, out, args.seed, animation=not args.no_animation)
