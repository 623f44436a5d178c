"""``hybrid-planner check-solution SCENARIO.xml SOLUTION.xml``: CommonRoad's own checker."""

from __future__ import annotations

import argparse
import sys

HELP = ("check a CommonRoad solution with the official checker (valid_solution); exit 0 valid, "
        "1 invalid, 2 bad input")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO.xml", help="the CommonRoad scenario")
    parser.add_argument("solution", metavar="SOLUTION.xml", help="the CommonRoad solution")


def run(args: argparse.Namespace) -> int:
    from ..convert.commonroad_solution import check_solution

    v = check_solution(args.scenario, args.solution)
    which = ", ".join(map(str, v.checked))
    scope = (f"planning problem {which}" if len(v.checked) == 1 else
             f"planning problems {which}")
    if len(v.checked) < v.problems_in_file:
        scope += f" (of the file's {v.problems_in_file}; the others are not checked)"
    if v.valid:
        sys.stdout.write(f"{args.solution}: valid ({scope})\n")
        return 0
    sys.stdout.write(f"{args.solution}: invalid ({scope}): {v.reason}\n")
    for name, ok in v.checks:
        sys.stdout.write(f"  {'passed' if ok else 'FAILED' if ok is False else 'could not run'}"
                         f": {name}\n")
    return 1
