"""Writing files so that an interrupted writer never leaves half a file (used at the edges)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def dumps_json(data: Any, **kwargs: Any) -> str:
    """``json.dumps`` that writes strict JSON (RFC 8259) only: a NaN or an infinity raises
    ``ValueError`` instead of becoming ``NaN`` / ``Infinity``, which most parsers reject. Every
    JSON the project writes goes through here; a quantity without a finite value is ``null``
    in the data (e.g. ``min_clearance_m`` with nothing in range)."""
    return json.dumps(data, allow_nan=False, **kwargs)


TMP_SUFFIX = ".tmp"


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` beside ``path`` (``.NAME.PID.tmp``) and rename it into place; on any
    failure no temporary file is left behind and the error propagates. Only a killed process
    can leave its temporary file; the next writer of that folder may remove it."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.{os.getpid()}{TMP_SUFFIX}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, p)
    finally:
        if tmp.exists():
            tmp.unlink()
