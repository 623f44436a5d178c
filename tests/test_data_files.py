"""The repository carries its own benchmark data: nothing reads outside the clone."""

from __future__ import annotations

import hashlib
import re

import pytest

from ._paths import DATA, ROOT

SOURCES = ("commonroad", "highway_env", "peer", "tpcap")


@pytest.mark.parametrize("source", SOURCES)
def test_each_source_has_its_licence_note_and_checksums(source: str) -> None:
    folder = DATA / source
    assert (folder / "SOURCE.md").is_file()
    assert any(p.name.upper().startswith("LICENSE") for p in folder.iterdir()) or (
        "licence" in (folder / "SOURCE.md").read_text().lower()
    )
    lines = (folder / "SHA256SUMS").read_text().split("\n")
    sums = dict(reversed(line.split(maxsplit=1)) for line in lines if line.strip())
    assert sums, "empty SHA256SUMS"
    for name, digest in sums.items():
        data = (folder / name.strip().lstrip("*")).read_bytes()
        assert hashlib.sha256(data).hexdigest() == digest, f"{source}/{name}: checksum differs"


def test_every_data_file_is_in_its_checksum_list() -> None:
    for source in SOURCES:
        folder = DATA / source
        listed = {
            line.split(maxsplit=1)[1].strip().lstrip("*")
            for line in (folder / "SHA256SUMS").read_text().splitlines()
            if line.strip()
        }
        data = {
            p.name for p in folder.iterdir()
            if p.suffix in (".xml", ".csv", ".yaml", ".json")
        }
        assert data <= listed, f"{source}: not in SHA256SUMS: {sorted(data - listed)}"


# The parent folder of a developer's checkout holds a `shared` folder that a user's clone does
# not have. Built from pieces so that this file does not match itself.
_NAME = "sha" + "red"
_PARENT_SHARED = re.compile(r"\.\./" + _NAME + r"|parent\s*/\s*[\"']" + _NAME + r"[\"']")


def test_no_test_or_benchmark_reads_outside_the_repository() -> None:
    offenders = []
    for folder in ("tests", "benchmarks", "src", "examples"):
        for path in (ROOT / folder).rglob("*"):
            if path.suffix not in (".py", ".yaml", ".md", ".sh", ".toml") or "data" in path.parts:
                continue
            if _PARENT_SHARED.search(path.read_text(errors="replace")):
                offenders.append(str(path.relative_to(ROOT)))
    assert offenders == []
    for doc in (ROOT / "docs").glob("*.md"):
        assert not _PARENT_SHARED.search(doc.read_text()), doc.name


def test_an_empty_parametrize_list_fails_collection() -> None:
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'empty_parameter_set_mark\s*=\s*"fail_at_collect"', text)
