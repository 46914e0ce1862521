"""Atomic file writing: a temporary file in the same folder, then rename.
Never a half-written file; an earlier upload is kept as a numbered backup."""

from __future__ import annotations

import os

from nsklab.firmware._common import write_atomically  # the one writer (firmware imports no other package)


def write_text(path, text: str) -> None:
    """Write `text` to `path`: temporary file, fsync, rename over."""
    write_atomically(path, text)


def write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` the same way: temporary file, fsync, rename."""
    write_atomically(path, data)


def backup_existing(path) -> str | None:
    """Rename an existing `path` to the first free `path.N` (N = 1, 2, ...);
    returns the backup's name, or None when there was nothing to keep."""
    path = os.fspath(path)
    if not os.path.exists(path):
        return None
    n = 1
    while os.path.exists(f"{path}.{n}"):
        n += 1
    os.replace(path, f"{path}.{n}")
    return f"{path}.{n}"
