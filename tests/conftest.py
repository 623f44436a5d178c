"""Shared fixtures and the hypothesis profile."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from ._paths import ROOT

# No per-example deadline: the first example of a test may pay for a lazy import or a numba
# cache load, and a busy 2-core CI machine must not turn that into a failure. Speed is measured
# in benchmarks/, never in tests.
# In CI (CI=true) the examples are derandomized: a run of the same commit draws the same
# examples, so a landing that passed cannot fail by chance afterwards. Local runs keep exploring
# new examples (and hypothesis's database replays every failure found).
settings.register_profile(
    "hybrid-planner", deadline=None, print_blob=True,
    derandomize=os.environ.get("CI", "").lower() in ("1", "true", "yes"),
)
settings.load_profile("hybrid-planner")


@pytest.fixture
def fig10_path() -> Path:
    return ROOT / "examples" / "fig10_unstructured.yaml"
