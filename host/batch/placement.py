"""Where a sweep may write: checked before it writes, deletes or runs anything.

A sweep's folder holds one sweep (nsklab.host.batch.outputs); so an --out
inside another sweep's folder -- its chunks/, its records/, any folder
below it -- is refused: that sweep's next run would remove or mix with this
one's files.  A folder is a sweep's when it holds sweep.json, or chunks/
with a chunk file (NNNNN.json: a sweep stopped before its sweep.json).  The
ancestors looked at are those up to the working folder (all of them, for an
--out outside it), by the path as given and as it resolves.

In DIR/chunks, a chunk file's place taken by a folder, FIFO, device or
socket is refused at once: --resume would say it recomputes that chunk,
and its write fail after the work.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from nsklab.firmware import InputError
from nsklab.firmware._common import check_replaceable

CHUNK_FILE = re.compile(r"\d{5}\.json")


def sweep_marker(folder: Path) -> str | None:
    """What makes `folder` a sweep's folder (its sweep.json, or a chunk file), or None."""
    if os.path.isfile(folder / "sweep.json"):
        return "sweep.json"
    chunks = folder / "chunks"
    if chunks.is_dir() and not chunks.is_symlink():
        with os.scandir(chunks) as entries:
            for entry in entries:
                if CHUNK_FILE.fullmatch(entry.name):
                    return f"chunks/{entry.name}"
    return None


def _ancestors(path: Path, stop: Path) -> list[Path]:
    """The folders above absolute `path`, up to `stop` (included) if it is one of them, else up to the root."""
    if path == stop:
        return []
    above = list(path.parents)
    return above[: above.index(stop) + 1] if stop in above else above


def sweep_above(path) -> tuple[str, str] | None:
    """(the folder, its marker) of the sweep's folder that `path` lies in --
    its folders up to the working folder (the current one), as the path is
    written and as it resolves through symlinks -- or None.  The one rule for
    a sweep's --out, an upload and `rpl traj -o`."""
    given = os.fspath(path)
    cwd = Path.cwd()
    seen = set()
    for full, stop in ((Path(os.path.abspath(given)), cwd), (Path(os.path.realpath(given)), cwd.resolve())):
        for folder in _ancestors(full, stop):
            if folder in seen:
                continue
            seen.add(folder)
            marker = sweep_marker(folder)
            if marker is not None:
                shown = os.path.relpath(folder) if not os.path.isabs(given) else os.fspath(folder)
                return shown, marker
    return None


def check_not_inside_a_sweep(out) -> None:
    """An InputError if `out` lies inside another sweep's folder."""
    found = sweep_above(out)
    if found is not None:
        shown, marker = found
        raise InputError(
            f"{os.fspath(out)}: inside {shown}, another sweep's folder ({shown}/{marker}), which holds one sweep "
            "(its next run would remove or mix with this one's files): give an --out outside it"
        )


def check_chunk_places(out) -> None:
    """Each NNNNN.json in DIR/chunks is a file (or absent): an InputError
    naming the first that is a folder, FIFO, device or socket."""
    chunks = Path(out) / "chunks"
    if not chunks.is_dir() or chunks.is_symlink():
        return  # absent, or refused as a link where the chunks are opened
    for name in sorted(p.name for p in chunks.iterdir() if p.name.endswith(".json")):
        check_replaceable(chunks / name)


def check_no_sweep_below(out, depth: int = 2) -> None:
    """An InputError if a folder below `out` (up to `depth` levels, links not
    followed) is another sweep's: `out` would then hold it, the rule above
    seen from the other side."""
    root = Path(out)
    level = [root] if root.is_dir() and not root.is_symlink() else []
    for _ in range(depth):
        below = []
        for folder in level:
            with os.scandir(folder) as entries:
                below += [Path(e.path) for e in entries if e.is_dir(follow_symlinks=False) and e.name != "records"]
        for folder in below:
            marker = sweep_marker(folder)
            if marker is not None:
                raise InputError(f"{os.fspath(out)}: holds {os.fspath(folder)}, another sweep's folder "
                                 f"({marker}); a folder holds one sweep: give an --out beside it")  # fmt: skip
        level = below


def own_chunk_name(name: str) -> bool:
    """A chunk file's name, or the temporary file of one (left by a kill -9 mid-write: `.*.tmp`)."""
    return bool(CHUNK_FILE.fullmatch(name)) or (name.startswith(".") and name.endswith(".tmp"))


def _is_summary(path: Path) -> bool:
    """`path` is a sweep's sweep.json (a JSON object with its spec), read with a bound."""
    from nsklab.traj import LabFileError, safefile

    try:
        info = safefile.read_json(path, 64 * safefile.MIB, 64, None, "a sweep's sweep.json")
    except (LabFileError, OSError):
        return False
    return isinstance(info, dict) and isinstance(info.get("spec"), dict)


def check_own_files(out) -> None:
    """The files a sweep replaces in `out` are a sweep's: sweep.json a sweep's
    summary, results.csv beside one (or beside chunk files, a sweep cut
    short), chunks/ holding chunk files only -- another writer's file there
    (a trajectory named sweep.json, an upload in chunks/) is refused by name,
    never replaced or deleted."""
    out = Path(out)
    summary = out / "sweep.json"
    if os.path.isfile(summary) and not _is_summary(summary):
        raise InputError(f"{summary}: is no sweep's summary; a sweep never replaces another file (move it, or give "
                         "another --out)")  # fmt: skip
    chunks = out / "chunks"
    others = []
    if chunks.is_dir() and not chunks.is_symlink():
        others = sorted(p.name for p in chunks.iterdir() if not own_chunk_name(p.name))
        if others:
            raise InputError(f"{chunks / others[0]}: is no chunk file; a sweep's chunks folder holds its chunk "
                             "files only (move it, or give another --out)")  # fmt: skip
    check_own_records(out / "records")
    has_chunks = chunks.is_dir() and any(CHUNK_FILE.fullmatch(p.name) for p in chunks.iterdir())
    if os.path.isfile(out / "results.csv") and not (os.path.isfile(summary) or has_chunks):
        raise InputError(f"{out / 'results.csv'}: is no sweep's (no sweep.json or chunk files beside it); a sweep "
                         "never replaces another file (move it, or give another --out)")  # fmt: skip


ROW_FILES = ("aaact.c", "aaaref.c", "aaact.c.json", "aaact.c.rec.npz")  # a row record: one upload set


def check_own_records(records: Path) -> None:
    """DIR/records holds a sweep's row folders only (row-NNNNN, each the
    files of one upload set, ROW_FILES, as regular files) and what a killed
    sweep left half-written: a sweep replaces a row folder whole and removes
    the rows past its own, so another writer's file there (a note in a row
    folder, a folder of one's own in records/, a FIFO in a log's place) is
    refused by name before anything runs, never deleted (the final probe: a
    user's file in row-00007 went with the row)."""
    from nsklab.host.batch.outputs import RETIRED, ROW

    if not records.is_dir() or records.is_symlink():
        return  # absent, or a link: removed as a link, or refused where the records are written
    for entry in sorted(records.iterdir()):
        if entry.name.startswith(RETIRED) or (entry.name.startswith(".row-") and ".new-" in entry.name):
            continue  # a killed sweep's leftovers (outputs.clear_leftovers)
        if not (ROW.fullmatch(entry.name) and entry.is_dir() and not entry.is_symlink()):
            raise InputError(f"{entry}: is no row record of a sweep; a sweep's records folder holds its row folders "
                             "only (move it, or give another --out)")  # fmt: skip
        for member in sorted(entry.iterdir()):
            if member.name not in ROW_FILES or member.is_symlink() or not member.is_file():
                raise InputError(f"{member}: is no file of a sweep's row record ({', '.join(ROW_FILES)}, "
                                 "regular files); a sweep replaces its row folders whole (move it, or give "
                                 "another --out)")  # fmt: skip


def check_out(out) -> None:
    """Before a sweep touches `out`: not inside another sweep's folder, none
    below it, its own files a sweep's, and every chunk file's place in it
    free for a file."""
    check_not_inside_a_sweep(out)
    check_no_sweep_below(out)
    check_own_files(out)
    check_chunk_places(out)
