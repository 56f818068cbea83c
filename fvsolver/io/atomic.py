"""Atomic file writes: write a temporary file beside the target, then rename it.

A crash (or an exception) never leaves a half-written output, and an existing file is
replaced only by a complete one.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write(path: str | Path, writer, binary: bool = False) -> Path:
    """Open a temporary file, call ``writer(fh)``, then rename it onto ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if binary:
            with tmp.open("wb") as fh:
                writer(fh)
        else:
            with tmp.open("w", encoding="utf-8", newline="") as fh:
                writer(fh)
    return path
