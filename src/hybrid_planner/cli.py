"""The ``hybrid-planner`` command line.

Each command lives in ``hybrid_planner.commands.<name>`` with ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int``; the modules import their heavy dependencies inside ``run`` so that
``hybrid-planner --help`` stays fast. Exit codes (interface): 0 the command did its job,
2 bad input (one line on stderr naming the file and the field), 1 internal error.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from . import __version__
from .errors import InputError, ScenarioError

COMMANDS = ("demo", "validate", "plan", "simulate", "generate", "evaluate", "convert", "export",
            "check-solution")
EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hybrid-planner",
        description="Closed-loop local trajectory planning with a modified Hybrid A*.",
    )
    parser.add_argument("--version", action="version", version=f"hybrid-planner {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        module_name = f"hybrid_planner.commands.{name.replace('-', '_')}"
        if importlib.util.find_spec(module_name) is None:
            continue  # a command arrives with the stage that makes it work
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _one_line(text: object) -> str:
    """The interface promises one stderr line; messages may carry newlines (a file name with
    one, a library's multi-line error), so line breaks are shown escaped."""
    return str(text).replace("\r", "\\r").replace("\n", "\\n")


def _debug() -> bool:
    """``HYBRID_PLANNER_DEBUG=1`` (any value but empty, 0, false, no) shows tracebacks."""
    return os.environ.get("HYBRID_PLANNER_DEBUG", "").strip().lower() not in ("", "0", "false",
                                                                                "no")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args))
    except (ScenarioError, InputError) as exc:
        sys.stderr.write(f"{_one_line(exc)}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # an internal error: say so in one line, traceback on request
        if _debug():
            raise
        sys.stderr.write(
            f"internal error: {type(exc).__name__}: {_one_line(exc)} (set "
            "HYBRID_PLANNER_DEBUG=1 for the traceback)\n"
        )
        return EXIT_INTERNAL
