"""Atomic file writing: a temporary file in the same folder, then rename.
Never a half-written file; an earlier upload is kept, the whole set of its
files together, as one numbered generation."""

from __future__ import annotations

import os

from nsklab.firmware._common import stage_file, write_atomically  # the one writer (firmware imports no other package)


def write_text(path, text: str) -> None:
    """Write `text` to `path`: temporary file, fsync, rename over."""
    write_atomically(path, text)


def write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` the same way: temporary file, fsync, rename."""
    write_atomically(path, data)


def write_generation(members) -> list[str]:
    """Write a set of files as one generation.  `members` is a list of
    (path, data, backup) with backup(n) the name of that file in generation
    n.  Every new content is staged in a temporary file first (if that fails,
    nothing is moved or replaced); then the files of the existing set are
    renamed to the first generation n free for all of them, and the new
    files are renamed into place in the order given.  Returns the backups'
    names."""
    staged = []
    try:
        for path, data, _ in members:
            staged.append(stage_file(path, data))
        n = 1
        while any(os.path.exists(backup(n)) for _, _, backup in members):
            n += 1
        backups = []
        for path, _, backup in members:
            if os.path.exists(path):
                os.replace(path, backup(n))
                backups.append(backup(n))
        for (path, _, _), tmp in zip(members, list(staged)):
            os.replace(tmp, os.fspath(path))
            staged.remove(tmp)
        return backups
    finally:
        for tmp in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
