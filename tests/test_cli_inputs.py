"""Regression tests of the command line's bad-input handling, one per bug found by the QA pass.

Interface: bad input -> exit 2 with exactly one line on stderr naming the file and the field or
option, no traceback. Each test drives ``hybrid_planner.cli.main`` with one such input and
asserts the code, the single line and what it names (and, where a bug damaged files, that
nothing outside the expected place was touched).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from hybrid_planner.cli import main
from hybrid_planner.commands._checks import safe_dirname

from ._paths import ROOT

FIG10 = ROOT / "examples" / "fig10_unstructured.yaml"
# A TPCAP row (start, goal, one square obstacle), written inline.
TPCAP_ROW = "0,0,0,10,0,0,1,4,4,3,6,3,6,5,4,5\n"


@pytest.fixture
def tpcap_case(tmp_path: Path) -> Path:
    path = tmp_path / "in" / "Case1.csv"
    path.parent.mkdir()
    path.write_text(TPCAP_ROW, encoding="utf-8")
    return path


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    return err.strip()


def _tiny(name: str = "tiny") -> dict[str, Any]:
    """A scenario that drives to its goal in about a second of simulated time."""
    return {
        "version": 1, "name": name, "environment": "unstructured",
        "bounds": [0, 0, 8, 4], "duration_s": 10, "dt_s": 0.1,
        "ego": {"pose": {"x": 1, "y": 2, "yaw_deg": 0}, "speed": 0, "desired_speed": 1.5,
                "path": [[1, 2], [3, 2]]},
    }


def _write(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


# --- simulate / demo ------------------------------------------------------------------------


def test_simulate_default_out_stays_inside_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``name: ../../escape`` made the default folder ``out/../../escape`` (outside).
    Such a name is now refused by the loader (it names output files), one line, exit 2."""
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    scenario = _write(work / "s.yaml", _tiny("../../escape"))
    monkeypatch.chdir(work)
    assert main(["simulate", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "s.yaml: name:" in err
    assert not (tmp_path / "escape").exists() and not (work / "out").exists()


@given(st.text(max_size=60))
def test_safe_dirname_is_one_component(name: str) -> None:
    safe = safe_dirname(name)
    assert safe and "/" not in safe and "\\" not in safe and safe not in (".", "..")
    assert not safe.startswith(".") and len(safe) <= 120


def test_demo_negative_seed(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """Bug: ``demo --seed -3`` was an internal error (exit 1) from numpy."""
    assert main(["demo", "--seed", "-3", "--out", str(tmp_path), "--no-animation"]) == 2
    assert _one_line(capsys) == "--seed: must be >= 0, got -3"


@pytest.mark.parametrize("argv", [
    ["demo", "--out", ""],
    ["simulate", str(FIG10), "--out", " "],
    ["generate", "--environment", "unstructured", "--count", "1", "--seed", "0", "--out", ""],
    ["evaluate", "--environment", "unstructured", "--count", "1", "--seed", "0", "--out", ""],
    ["convert", "tpcap", "Case1.csv", "--out", ""],
], ids=["demo", "simulate", "generate", "evaluate", "convert"])
def test_empty_out_is_refused(argv: list[str], capsys: pytest.CaptureFixture[str],
                              tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Bug: an empty ``--out`` silently wrote into the current folder (convert: a confusing
    ``.: cannot write``)."""
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert _one_line(capsys) == "--out: must not be empty"
    assert list(tmp_path.iterdir()) == []


def test_simulate_output_file_is_a_directory(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: a folder named ``result.json`` failed after the whole drive, naming a ``.tmp``."""
    (tmp_path / "out" / "result.json").mkdir(parents=True)
    scenario = _write(tmp_path / "s.yaml", _tiny())
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "out"),
                 "--no-animation"]) == 2
    blocked = tmp_path / "out" / "result.json"
    assert _one_line(capsys) == f"{blocked}: --out: exists and is not a file"


# --- generate -------------------------------------------------------------------------------


def test_generate_out_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``generate --out FILE`` was an internal error (FileExistsError, exit 1)."""
    target = tmp_path / "afile"
    target.write_text("keep me")
    assert main(["generate", "--environment", "unstructured", "--count", "1", "--seed", "0",
                 "--out", str(target)]) == 2
    assert _one_line(capsys) == f"{target}: --out: exists and is not a directory"
    assert target.read_text() == "keep me"


def test_generate_out_below_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: a ``--out`` that cannot be created was an internal error (exit 1)."""
    (tmp_path / "afile").write_text("")
    target = tmp_path / "afile" / "sub"
    assert main(["generate", "--environment", "unstructured", "--count", "1", "--seed", "0",
                 "--out", str(target)]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"{target}: --out: cannot create the directory")


def test_generate_scenario_path_taken_by_a_directory(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: a folder where a generated file belongs was an internal error (exit 1)."""
    (tmp_path / "unstructured-s0-0000.yaml").mkdir()
    assert main(["generate", "--environment", "unstructured", "--count", "1", "--seed", "0",
                 "--out", str(tmp_path)]) == 2
    assert _one_line(capsys) == (f"{tmp_path / 'unstructured-s0-0000.yaml'}: --out: cannot "
                                 "write (Is a directory)")


# --- evaluate -------------------------------------------------------------------------------

_GEN = ["evaluate", "--environment", "unstructured", "--count", "1", "--seed", "0"]


def test_evaluate_out_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``evaluate --out FILE`` was an internal error (FileExistsError, exit 1)."""
    target = tmp_path / "afile"
    target.write_text("keep me")
    assert main([*_GEN, "--out", str(target)]) == 2
    assert _one_line(capsys) == f"{target}: --out: exists and is not a directory"
    assert target.read_text() == "keep me"


def test_evaluate_negative_sim_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``--sim-seed -1`` was accepted and every scenario became an ``error`` line."""
    assert main([*_GEN, "--out", str(tmp_path / "c"), "--sim-seed", "-1"]) == 2
    assert _one_line(capsys) == "--sim-seed: must be >= 0, got -1"
    assert not (tmp_path / "c").exists()


def test_evaluate_without_dir_or_environment(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: giving neither DIR nor --environment was answered with "..., not both"."""
    assert main(["evaluate", "--out", str(tmp_path)]) == 2
    line = _one_line(capsys)
    assert "not both" not in line and "DIR" in line and "--environment" in line


@pytest.mark.parametrize("name", ["results.jsonl", "summary.json", "report.md"])
def test_evaluate_output_file_is_a_directory(name: str, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: a folder named like an output file was an internal error (IsADirectoryError),
    for ``report.md`` only after the whole campaign had run."""
    (tmp_path / name).mkdir()
    assert main([*_GEN, "--out", str(tmp_path), "--no-progress"]) == 2
    assert _one_line(capsys) == f"{tmp_path / name}: --out: exists and is not a file"


def test_evaluate_interrupt_says_how_to_resume(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """Ctrl-C: exit 130 with one line naming the results file that the re-run resumes from
    (it used to say only "interrupted")."""
    import hybrid_planner.evaluation.campaign as campaign

    def interrupted(*args: Any, **kwargs: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign, "run_campaign", interrupted)
    assert main([*_GEN, "--out", str(tmp_path), "--no-progress"]) == 130
    line = _one_line(capsys)
    assert str(tmp_path / "results.jsonl") in line and "resumes" in line


def test_evaluate_warns_about_unreadable_result_lines(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: lines of results.jsonl that are not JSON objects were dropped silently."""
    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    _write(scenarios / "tiny.yaml", _tiny())
    out = tmp_path / "campaign"
    argv = ["evaluate", str(scenarios), "--out", str(out), "--workers", "1", "--no-progress"]
    assert main(argv) == 0
    capsys.readouterr()
    results = out / "results.jsonl"
    results.write_bytes(b"garbage{{\n" + results.read_bytes())
    assert main(argv) == 0  # the good line is kept: nothing runs again
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{results}: warning: 1 line of results.jsonl is not a result object and "
                   "ignored"]
    assert "1 line of results.jsonl" in (out / "report.md").read_text(encoding="utf-8")
    assert json.loads((out / "summary.json").read_text())["count"] == 1


# --- convert --------------------------------------------------------------------------------


def test_convert_out_is_the_input(tpcap_case: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``convert tpcap CASE.csv --out CASE.csv`` overwrote the input with YAML."""
    case = tpcap_case
    before = hashlib.sha256(case.read_bytes()).hexdigest()
    link = tmp_path / "link.csv"
    link.symlink_to(case)
    for out in (case, link):
        assert main(["convert", "tpcap", str(case), "--out", str(out)]) == 2
        assert _one_line(capsys) == f"{out}: --out: is the input file; write the scenario elsewhere"
    assert hashlib.sha256(case.read_bytes()).hexdigest() == before


@pytest.mark.parametrize("fmt", ["tpcap", "commonroad"])
def test_convert_infinite_margin(fmt: str, tpcap_case: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``--margin inf`` was an internal error (ValueError from the converter params).
    The option is checked before the input is read, so any file will do."""
    assert main(["convert", fmt, str(tpcap_case), "--out", str(tmp_path / "x.yaml"),
                 "--margin", "inf"]) == 2
    assert _one_line(capsys) == "--margin: must be a finite number >= 0, got inf"


def test_convert_out_is_a_directory(tpcap_case: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["convert", "tpcap", str(tpcap_case), "--out", str(tmp_path)]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"{tmp_path}: --out: is a directory")


def test_convert_out_below_a_file(tpcap_case: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: the message named the output with "File exists", not the file in the way."""
    (tmp_path / "afile").write_text("")
    assert main(["convert", "tpcap", str(tpcap_case), "--out",
                 str(tmp_path / "afile" / "x.yaml")]) == 2
    assert _one_line(capsys) == f"{tmp_path / 'afile'}: --out: exists and is not a directory"


# --- evaluate options, the CLI's own error lines ----------------------------------------------


@pytest.mark.parametrize("value", ["inf", "1e308"])
def test_evaluate_time_limit_beyond_timers(value: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``--time-limit inf`` (or 1e308) passed the > 0 check and crashed the timer setup
    (OverflowError, exit 1)."""
    assert main([*_GEN, "--out", str(tmp_path), "--time-limit", value]) == 2
    line = _one_line(capsys)
    assert line.startswith("--time-limit: must be a number of seconds in (0, 604800]")


def test_newline_in_a_message_stays_one_line(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: a file name with a line break split the bad-input message over two lines."""
    odd = tmp_path / "a\nb"
    assert main(["evaluate", str(odd), "--out", str(tmp_path / "c")]) == 2
    assert _one_line(capsys) == f"{tmp_path}/a\\nb: not a directory of scenario files"


@pytest.mark.parametrize("debug", ["", "0", "false"])
def test_internal_error_is_one_line_unless_debug(debug: str, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``HYBRID_PLANNER_DEBUG=0`` counted as set and printed a traceback."""
    import hybrid_planner.scenario.io as io

    def broken(path: Any) -> Any:
        raise RuntimeError("first\nsecond")

    monkeypatch.setattr(io, "load_scenario", broken)
    monkeypatch.setenv("HYBRID_PLANNER_DEBUG", debug)
    assert main(["validate", str(FIG10)]) == 1
    assert _one_line(capsys).startswith("internal error: RuntimeError: first\\nsecond")


@pytest.mark.parametrize("address", ["notanaddress", "tcp://host:abc", "host:99999"])
def test_evaluate_malformed_dask_address(address: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``--dask notanaddress`` was an internal error (ValueError from distributed)."""
    pytest.importorskip("distributed")
    assert main([*_GEN, "--out", str(tmp_path / "c"), "--dask", address]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"--dask: {address!r} is not a scheduler address")
    assert not (tmp_path / "c").exists()


def test_evaluate_refuses_a_folder_in_use(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: two evaluate runs on one --out both ran every scenario and results.jsonl held each
    line twice. The running campaign holds a lock on ``.evaluate.lock`` (held here)."""
    fcntl = pytest.importorskip("fcntl")
    from hybrid_planner.commands.evaluate import LOCK_FILE

    with open(tmp_path / LOCK_FILE, "ab") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert main([*_GEN, "--out", str(tmp_path), "--no-progress"]) == 2
        line = _one_line(capsys)
    assert line.startswith(f"{tmp_path}: --out: another evaluate is running on this folder")
    assert not (tmp_path / "results.jsonl").exists()


def test_convert_out_needs_a_scenario_suffix(tpcap_case: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """Bug: ``--out case.txt`` wrote YAML that ``evaluate DIR`` then silently skipped."""
    out = tmp_path / "case.txt"
    assert main(["convert", "tpcap", str(tpcap_case), "--out", str(out)]) == 2
    assert _one_line(capsys) == (f"{out}: --out: must end in .yaml, .yml or .json (YAML or "
                                 "JSON scenario)")
    assert not out.exists()


def test_convert_failure_leaves_no_folder(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """A refused input must not leave the output's (new) folder behind."""
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n")
    assert main(["convert", "tpcap", str(bad), "--out", str(tmp_path / "new" / "x.yaml")]) == 2
    assert _one_line(capsys).startswith(f"{bad}: ")
    assert not (tmp_path / "new").exists()


def test_convert_tpcap_row_of_these_tests_converts(tpcap_case: Path, tmp_path: Path) -> None:
    """The inline case is valid, so the refusals above are about the options alone."""
    assert main(["convert", "tpcap", str(tpcap_case), "--out", str(tmp_path / "ok.yaml")]) == 0
    assert main(["validate", str(tmp_path / "ok.yaml")]) == 0
