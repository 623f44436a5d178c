"""Paths to the examples and the benchmark data kept in the repository, for tests.

Everything a test reads lives inside the repository (`benchmarks/data/<source>/`, with each
source's licence and SOURCE note); a user's clone has nothing beside it. `data_files` fails
loudly when a glob finds fewer files than expected, so that a parametrize list can never
come out empty and silently drop its tests.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").rglob("*.yaml"))
DATA = ROOT / "benchmarks" / "data"


def data_files(source: str, pattern: str, *, at_least: int = 1) -> list[Path]:
    """The files of `benchmarks/data/<source>/` matching `pattern`, sorted; raises if too few."""
    found = sorted((DATA / source).glob(pattern))
    if len(found) < at_least:
        raise FileNotFoundError(
            f"{DATA / source}: expected at least {at_least} files matching {pattern!r}, "
            f"found {len(found)}"
        )
    return found


def data_file(source: str, name: str) -> Path:
    """One file of `benchmarks/data/<source>/`; raises if it is missing."""
    path = DATA / source / name
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing benchmark data file")
    return path


if len(EXAMPLES) < 10:
    raise FileNotFoundError(f"{ROOT / 'examples'}: expected at least 10 example scenarios")
