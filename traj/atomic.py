"""Atomic file writing: a temporary file in the same folder, then rename.
Never a half-written file; an earlier upload is kept as a numbered backup."""

from __future__ import annotations

import os
import tempfile


def write_text(path, text: str) -> None:
    """Write `text` to `path`: temporary file, fsync, rename over."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` the same way: temporary file, fsync, rename."""
    path = os.fspath(path)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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
