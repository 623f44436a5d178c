"""``hybrid-planner simulate FILE``: the whole closed loop on one scenario."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = ("run the closed loop on a scenario; writes result.json, recording.json.gz, figure.png, "
        "replay.html, animation.gif (and drive.mcap with --mcap; solution.xml for CommonRoad)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE",
                        help="scenario file (YAML or JSON), or a CommonRoad XML file (converted "
                             "on the fly; needs the commonroad extra)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default: out/<scenario name>, characters "
                             "unsafe in a folder name replaced by _)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--no-animation", action="store_true", help="skip animation.gif")
    parser.add_argument("--mcap", action="store_true",
                        help="also write DIR/drive.mcap (Foxglove schemas; docs/inspecting.md)")
    parser.add_argument("--planning-problem", type=int, default=None, metavar="ID",
                        help="CommonRoad input: the planning problem (default: the lowest id)")
    parser.add_argument("--commonroad-solution", default=None, metavar="OUT.xml",
                        help="write the ego's driven trajectory as a CommonRoad solution (KS "
                             "model, vehicle type BMW_320i); for a CommonRoad input the default "
                             "is DIR/solution.xml")
    parser.add_argument("--commonroad-scenario", default=None, metavar="FILE.xml",
                        help="with a converted scenario file and --commonroad-solution: the "
                             "CommonRoad file it was converted from")


def _pp_from_name(name: str) -> int | None:
    stem, sep, tail = name.rpartition("-pp")
    return int(tail) if sep and stem and tail.isdigit() else None


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..scenario.io import load_scenario
    from ._checks import nonnegative_int, safe_dirname
    from ._drive import drive, prepare_out_dir

    nonnegative_int("--seed", args.seed)
    cr_file: str | None = None
    pid: int | None = None
    if Path(args.file).suffix.lower() == ".xml":
        from ..convert.commonroad import convert_commonroad

        imported = convert_commonroad(args.file, args.planning_problem)
        for note in imported.notes:
            sys.stderr.write(f"{args.file}: note: {note}\n")
        scenario, cr_file, pid = imported.scenario, args.file, imported.planning_problem_id
    else:
        if args.planning_problem is not None:
            raise InputError(f"{args.file}: --planning-problem: only for a CommonRoad file")
        scenario = load_scenario(args.file)
        if args.commonroad_solution is not None:
            if args.commonroad_scenario is None:
                raise InputError(f"{args.file}: --commonroad-solution: also give "
                                 "--commonroad-scenario FILE.xml (the file it was converted "
                                 "from)")
            cr_file, pid = args.commonroad_scenario, _pp_from_name(scenario.name)
            if pid is None:
                raise InputError(f"{args.file}: name: {scenario.name!r} does not end in -ppID "
                                 "(the planning problem of a converted scenario)")
    # The name is free text from the file: "../x" must not lead the default folder out of out/.
    out = prepare_out_dir(f"out/{safe_dirname(scenario.name)}" if args.out is None else args.out)
    solution = None
    if cr_file is not None:
        solution = Path(args.commonroad_solution) if args.commonroad_solution else \
            out / "solution.xml"
    code, result = drive(scenario, out, args.seed, animation=not args.no_animation,
                         mcap=args.mcap, return_result=True)
    if solution is not None and pid is not None and cr_file is not None:
        from ..convert.commonroad_solution import VEHICLE_MODEL, VEHICLE_TYPE, write_solution

        ego = next(a for a in result.agents if a.id == "ego")
        written = write_solution(cr_file, pid, ego.states, solution)
        for note in written.notes:
            sys.stderr.write(f"{solution}: note: {note}\n")
        sys.stdout.write(f"wrote {solution} (CommonRoad solution, planning problem {pid}, "
                         f"{written.states} states, vehicle model {VEHICLE_MODEL}, vehicle type "
                         f"{VEHICLE_TYPE}); check it with: hybrid-planner check-solution "
                         f"{cr_file} {solution}\n")
    return code
