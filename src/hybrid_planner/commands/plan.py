"""``hybrid-planner plan FILE [--weight W] [--reverse] [--json]``: one-shot Hybrid A*."""

from __future__ import annotations

import argparse
import sys

HELP = "plan once from the ego pose to its goal among the scenario's static obstacles and road"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="scenario file (YAML or JSON)")
    parser.add_argument("--weight", type=float, default=None,
                        help="Weighted A* inflation w >= 1 of f = g + w h (default: the "
                             "scenario's planner.weight, else 1.5)")
    parser.add_argument("--reverse", action="store_true", default=None,
                        help="allow driving backwards (Reeds-Shepp expansion)")
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..fileio import dumps_json
    from ..planning.api import params_for, problem_from_scenario
    from ..planning.planner import plan_path, warm_up
    from ..scenario.io import load_scenario

    scenario = load_scenario(args.file)
    try:
        params = params_for(scenario, weight=args.weight, reverse=args.reverse)
    except ValueError as exc:
        raise InputError(f"{args.file}: --{str(exc).replace('_', '-')}") from None
    problem = problem_from_scenario(scenario)
    warm_up()  # plan_time_s covers the planner call, not loading compiled code
    result = plan_path(problem, params)
    if args.json:
        sys.stdout.write(dumps_json(result.to_dict()))
        sys.stdout.write("\n")
        return 0
    line = (f"{args.file}: {result.status.value} in {result.plan_time_s * 1e3:.1f} ms, "
            f"{result.expanded_nodes} expansions")
    if result.found:
        line += (f", length {result.length_m:.2f} m, {len(result.path)} poses, "
                 f"{result.direction_changes} direction changes"
                 f"{', smoothed' if result.smoothed else ''}")
        if result.fallback_pass:
            cell = params.fallback_levels[result.fallback_pass - 1].cell_size_m
            line += f", by fallback pass {result.fallback_pass} ({cell:g} m cells)"
    elif result.message:
        line += f" ({result.message})"
    sys.stdout.write(line + "\n")
    return 0
