"""Every JSON the project writes is strict JSON (RFC 8259): no NaN, no Infinity."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from hybrid_planner.cli import main
from hybrid_planner.fileio import dumps_json

# Nothing at all in sensor range (no obstacle, no road, no traffic): the smallest clearance
# has no finite value.
EMPTY = """\
version: 1
name: empty
environment: unstructured
bounds: [0, 0, 40, 40]
duration_s: 20
ego:
  pose: {x: 5, y: 20}
  path: [[5, 20], [12, 20]]
"""


def strict_loads(text: str) -> Any:
    """A parser as strict as a browser's: NaN, Infinity and -Infinity are errors."""
    def refuse(name: str) -> None:
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_a_drive_with_nothing_in_range_writes_strict_json(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]
                                                           ) -> None:
    scenario = tmp_path / "empty.yaml"
    scenario.write_text(EMPTY)
    out = tmp_path / "out"
    assert main(["simulate", str(scenario), "--out", str(out), "--no-animation"]) == 0
    assert "none in range" in capsys.readouterr().out
    result = strict_loads((out / "result.json").read_text())
    assert result["outcome"] == "reached_goal"
    assert result["min_clearance_m"] is None
    assert main(["plan", str(scenario), "--json"]) == 0
    assert strict_loads(capsys.readouterr().out)["found"] is True


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_the_writer_refuses_a_non_finite_number(bad: float) -> None:
    with pytest.raises(ValueError):
        dumps_json({"min_clearance_m": bad})
    assert strict_loads(dumps_json({"min_clearance_m": None})) == {"min_clearance_m": None}
