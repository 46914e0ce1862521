"""A sweep folder holds one sweep: its files are one generation.

`rpl sweep SPEC --out DIR` writes DIR/results.csv, DIR/sweep.json, the
figures it draws (heatmap.png, distributions.png) and, with --records, one
upload set a row in DIR/records/row-NNNNN/.  A second sweep into the same
DIR replaces results.csv and sweep.json; once they and its figures are
written, whatever an earlier sweep left that this one does not replace is
removed (`retire_stale`): DIR/records when this sweep keeps none, the row
folders past its rows, a figure it did not draw.  Each row's set is written
into a fresh folder and swapped in whole (`write_row`), so a row folder
never mixes two sweeps' files.  Removal is atomic: a rename to a hidden
name in the same folder (``.retired-…``), then the delete; a symlink is
removed as a link, never followed.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

FIGURES = ("heatmap.png", "distributions.png")  # what nsklab.host.batch.figures may draw
RETIRED = ".retired-"
ROW = re.compile(r"row-(\d+)")  # a row record's folder (placement.check_own_records)


def retire(path: Path) -> None:
    """Remove `path` (a file, a folder, or a symlink as a link) atomically:
    renamed to a hidden name beside it, then deleted."""
    path = Path(path)
    if not os.path.lexists(path):
        return
    if path.is_symlink() or not path.is_dir():
        os.unlink(path)
        return
    hidden = path.with_name(f"{RETIRED}{path.name}-{os.getpid()}")
    if os.path.lexists(hidden):
        shutil.rmtree(hidden)
    os.rename(path, hidden)  # the folder is gone from its name at once
    shutil.rmtree(hidden)


LEFTOVER = re.compile(
    r"\.retired-(?:results\.csv|sweep\.json|heatmap\.png|distributions\.png|records|row-\d{5,}|\.row-\d{5,}\.new-\d+)"
    r"-\d+|\.row-\d{5,}\.new-\d+"
)
"""What a sweep cut by kill -9 can leave: retire()'s hidden names and write_row()'s staging folders."""


def clear_leftovers(folder: Path) -> None:
    """Remove what a sweep stopped mid-way (kill -9) left half-removed or half-written in `folder`."""
    if not Path(folder).is_dir() or Path(folder).is_symlink():
        return
    for p in Path(folder).iterdir():
        if LEFTOVER.fullmatch(p.name):  # the names retire() and write_row() give, exactly (the sixth probe: a
            retire(p)  # user's .retired-thesis-drafts/ was removed by its prefix)


def write_row(folder: Path, write) -> None:
    """Row `folder`'s upload set, as one generation: `write(staging)` fills
    a fresh hidden folder beside it, which then replaces `folder` whole."""
    folder = Path(folder)
    staging = folder.with_name(f".{folder.name}.new-{os.getpid()}")
    retire(staging)
    staging.mkdir()
    try:
        write(staging)
        if os.path.lexists(folder):
            old = folder.with_name(f"{RETIRED}{folder.name}-{os.getpid()}")
            retire(old)
            os.rename(folder, old)
            os.rename(staging, folder)
            shutil.rmtree(old)
        else:
            os.rename(staging, folder)
    finally:
        retire(staging)


def earlier_figures(out: Path) -> tuple[str, ...]:
    """The figures the earlier sweep in `out` drew, as its sweep.json lists
    them (none without one): only those are ever removed as its (the sixth
    probe: a user's own heatmap.png in a folder no sweep had drawn into was
    removed as "the earlier sweep's")."""
    from nsklab.traj import LabFileError, safefile

    summary = Path(out) / "sweep.json"
    if not summary.is_file() or summary.is_symlink():
        return ()
    try:
        data = safefile.read_json(summary, 64 * safefile.MIB, 64, out, "a sweep's summary")
    except LabFileError:
        return ()
    if not isinstance(data, dict):
        return ()
    if "figures" not in data:  # a sweep.json of an earlier version (it did not list them): its figures, as then
        return FIGURES
    listed = data["figures"]
    return tuple(name for name in FIGURES if isinstance(listed, list) and name in listed)


def retire_stale(out: Path, rows: int, records: bool, drawn, earlier=FIGURES) -> list[str]:
    """After a sweep of `rows` rows wrote its results into `out`: remove
    what an earlier sweep left there that this one did not replace (of the
    figures, those it drew: `earlier`); returns what was removed, for one
    line to the user."""
    out = Path(out)
    removed = []
    for name in earlier:
        if name not in drawn and os.path.lexists(out / name):
            retire(out / name)
            removed.append(name)
    place = out / "records"
    if not os.path.lexists(place):
        return removed
    if not records or place.is_symlink() or not place.is_dir():
        real = place.is_dir() and not place.is_symlink()  # a link is removed, never listed through
        count = sum(1 for p in place.iterdir() if ROW.fullmatch(p.name)) if real else 0
        retire(place)
        removed.append(f"records/ ({count} row records)")
        return removed
    past = sorted(p for p in place.iterdir() if (m := ROW.fullmatch(p.name)) and int(m.group(1)) >= rows)
    for p in past:
        retire(p)
    if past:
        removed.append(f"records/{past[0].name}-{past[-1].name[4:]} ({len(past)} rows past this sweep's {rows})")
    clear_leftovers(place)
    return removed
