"""``hybrid-planner convert {tpcap,commonroad} FILE --out FILE.yaml``: import an external
benchmark case into our scenario format (docs/benchmarks.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "import an external benchmark case (TPCAP CSV, CommonRoad XML) as a scenario file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="format", metavar="FORMAT", parser_class=type(parser))
    sub.required = True
    tp = sub.add_parser("tpcap", help="a TPCAP parking case (one CSV row)",
                        description="Convert a TPCAP parking case (CSV: start, goal, obstacle "
                        "polygons) with the competition vehicle; reverse is enabled.")
    tp.add_argument("file", metavar="CASE.csv", help="the TPCAP case")
    tp.add_argument("--out", required=True, metavar="FILE.yaml",
                    help="scenario file to write (.yaml, or .json)")
    tp.add_argument("--margin", type=float, default=None, metavar="M",
                    help="bounds margin around obstacles and footprints, metres (default 2)")
    cr = sub.add_parser("commonroad", help="a CommonRoad scenario (XML, needs commonroad-io)",
                        description="Convert one planning problem of a CommonRoad scenario: "
                        "static and dynamic obstacles (recorded trajectories), lane boundaries, "
                        "start and goal, cropped to a window around the planning problem.")
    cr.add_argument("file", metavar="FILE.xml", help="the CommonRoad scenario")
    cr.add_argument("--out", required=True, metavar="FILE.yaml",
                    help="scenario file to write (.yaml, or .json)")
    cr.add_argument("--planning-problem", type=int, default=None, metavar="ID",
                    help="planning problem id (default: the lowest in the file)")
    cr.add_argument("--margin", type=float, default=None, metavar="M",
                    help="window margin around start, goal and path, metres (default 15)")
    cr.add_argument("--road", choices=("auto", "lanelets", "none"), default="auto",
                    help="keep the lanelet boundaries as road boundaries (default auto)")
    cr.add_argument("--replay", choices=("recorded", "reactive"), default=None,
                    help="the scenario's replay mode: the recorded vehicles as recorded, or "
                         "reactive, along their recorded paths at the pace of the IDM "
                         "(docs/closed_loop.md); default: the converter's (recorded, reactive "
                         "for an interactive scenario whose vehicles have only initial states)")


# What load_scenario, validate and ``evaluate DIR`` read as scenario files.
OUT_SUFFIXES = (".yaml", ".yml", ".json")


def _check_out(out: Path, source: Path) -> None:
    """Refuse an --out that would overwrite the input, cannot be a file, or would not be
    picked up as a scenario later, before converting anything."""
    from ..errors import InputError

    if out.is_dir():
        raise InputError(f"{out}: --out: is a directory (give a file name, e.g. case.yaml)")
    if out.exists() and source.exists() and out.samefile(source):
        raise InputError(f"{out}: --out: is the input file; write the scenario elsewhere")
    if out.suffix.lower() not in OUT_SUFFIXES:
        raise InputError(f"{out}: --out: must end in .yaml, .yml or .json (YAML or JSON "
                         "scenario)")


def run(args: argparse.Namespace) -> int:
    from ..scenario.io import load_scenario, write_scenario
    from ._checks import finite_nonnegative, nonempty_path, output_error
    from ._drive import prepare_out_dir

    notes: tuple[str, ...] = ()
    finite_nonnegative("--margin", args.margin)
    out = nonempty_path("--out", args.out)
    _check_out(out, Path(args.file))
    if args.format == "tpcap":
        from ..convert.tpcap import TpcapParams, convert_tpcap

        tparams = TpcapParams() if args.margin is None else TpcapParams(margin_m=args.margin)
        scenario = convert_tpcap(args.file, tparams)
    else:
        from ..convert.commonroad import CommonRoadParams, convert_commonroad

        kw: dict[str, object] = {"road": args.road}
        if args.margin is not None:
            kw["margin_m"] = args.margin
        result = convert_commonroad(args.file, args.planning_problem,
                                    CommonRoadParams(**kw))  # type: ignore[arg-type]
        scenario, notes = result.scenario, result.notes
        if args.replay is not None and args.replay != scenario.replay:
            from dataclasses import replace

            scenario = replace(scenario, replay=args.replay)
    prepare_out_dir(str(out.parent))
    try:
        write_scenario(scenario, out)
    except OSError as exc:
        raise output_error(exc, "--out") from None
    load_scenario(out)  # what we wrote must load (it is the same validation, from the file)
    for note in notes:
        sys.stderr.write(f"{args.file}: note: {note}\n")
    sys.stdout.write(
        f"{out}: {scenario.name} ({scenario.environment}, {len(scenario.static_obstacles)} "
        f"static obstacles, {len(scenario.vehicles)} vehicles)\n"
    )
    return 0
