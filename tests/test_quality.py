"""The code stays clean: ruff and mypy with the settings in pyproject.toml."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from ._paths import ROOT


def test_ruff_clean() -> None:
    if shutil.which("ruff") is None:
        pytest.skip("ruff is not installed")
    proc = subprocess.run(["ruff", "check", "src", "tests", "benchmarks"], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:]


def test_mypy_clean() -> None:
    pytest.importorskip("mypy")
    proc = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:]


def test_help_lists_every_command_without_heavy_imports() -> None:
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "hybrid_planner", "--help"],
                          capture_output=True, text=True, check=False, cwd=ROOT)
    assert proc.returncode == 0
    for name in ("demo", "validate", "plan", "simulate", "generate", "evaluate", "convert",
                 "export"):
        assert name in proc.stdout
    # start-up stays light: no heavy library is imported for --help
    imported = {line.split("|")[-1].strip().split(".")[0] for line in proc.stderr.splitlines()
                if "|" in line}
    for heavy in ("matplotlib", "scipy", "shapely", "numba", "yaml", "rich"):
        assert heavy not in imported, heavy
