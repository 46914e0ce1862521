"""traj.tra, the lab's trajectory file, and loading it into the firmware.

Format (Rpl.c, Download_sin()): 2501 lines, each six numbers and a space,
``fprintf(fn, "%g %g %g %g %g %g \\n", q1, q2, dq1, dq2, ddq1, ddq2)`` --
rad, rad/s, rad/s^2 -- with C's %g (six significant digits).  Rows past the
cycle repeat its last row.

Reading (read_traj_from_file()): up to 2501 rows, each number scanned into a
C float, as fscanf("%f") rounds it: 3.4028235e38 is FLT_MAX and 1e-46 is 0,
as in the lab (a decision: --set judges the double before PutFloat, and
refuses both; here the seed's own reader is the boundary).  Stricter than
the seed's fscanf loop, which ignores line structure and repeats the last
row once at the end of file: here every line must hold six finite numbers,
and a mistake names the file and line.  When the file has
fewer than 2503 rows, the firmware's rows past it are filled with its last row
(the seed left stale values there).

A file must hold the cycle's points: with fewer rows than VI_PTS the DSP
would track rows the file does not hold (the seed's stale values, here its
last row held), so that is refused (cover_points) -- a decision of the
emulator: give a file of that many rows, or the points it holds.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from nsklab.firmware._common import as_float32
from nsklab.traj import safefile
from nsklab.traj.atomic import write_generation
from nsklab.traj.cformat import UNDERFLOW, c_number, g, parse_float32, underflows
from nsklab.traj.generators import FILE_ROWS, FIRMWARE_ROWS, Trajectory
from nsklab.traj.safefile import LabFileError, TooLarge

TABLES = ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")
LINE_BYTES = 512  # a row of six numbers: "%g" writes at most 79 bytes; room for long hand-written digits
TRA_BYTES = FIRMWARE_ROWS * LINE_BYTES  # the most a traj.tra holds (the firmware's PTS rows): read no further
NOTE_BYTES = 64 * safefile.KIB  # traj.tra.json: the points of a cycle and what generated them


def finite_number(text: str, where: str, label: str = "") -> float:
    """The number C's atof() reads from the whole token `text`
    (cformat.c_number: ``1_000``, ``\u0663``, ``\uff15`` are none), finite,
    or a LabFileError naming `where` (``file:line``)."""
    named = f"{label} = " if label else ""
    value = c_number(text)
    if value is None:
        raise LabFileError(f"{where}: {named}{text!r} is not a number (as C's atof() reads it)")
    if not math.isfinite(value):
        raise LabFileError(f"{where}: {named}{text} is not a finite number")
    if underflows(text, value):  # 1e-400: a typo or an edit, no number C printed (the eleventh probe: aaa.c's save
        raise LabFileError(f"{where}: {named}{text} {UNDERFLOW}")  # mode 1e-400 was taken as mode 0)
    return value


def finite_float32(text: str, where: str, label: str = "") -> float:
    """finite_number(text), also finite as the C float the firmware (or the
    lab PC's fscanf "%f") stores, or a LabFileError naming `where`."""
    value = finite_number(text, where, label)
    if not math.isfinite(as_float32(value)):
        named = f"{label} = " if label else ""
        raise LabFileError(f"{where}: {named}{text} is beyond float32 (|x| < 3.4e38): the firmware stores C floats")
    return value


def tra_text(traj: Trajectory, rows: int = FILE_ROWS) -> str:
    """The traj.tra text of `traj` (its rows, then its last row repeated)."""
    cols = traj.columns().astype(np.float32)
    lines = []
    for i in range(rows):
        row = cols[min(i, len(cols) - 1)]
        lines.append(" ".join(g(v) for v in row) + " \n")
    return "".join(lines)


def points_name(path) -> str:
    """The emulator's note beside a traj.tra it wrote: ``traj.tra.json``."""
    return os.fspath(path) + ".json"


def write_tra(path, traj: Trajectory) -> list[str]:
    """Write traj.tra and, beside it, ``traj.tra.json`` (the points of a
    cycle, VI_PTS, and what generated it; the lab format is untouched) as
    one generation: an earlier pair is kept as traj.tra.N, traj.tra.N.json,
    moved only once the new files are on disk.  Returns the backups' names."""
    note = json.dumps({"points": traj.points, "rows": FILE_ROWS, "generator": traj.params}, sort_keys=True) + "\n"
    path = os.fspath(path)
    return write_generation([
        (path, tra_text(traj), lambda n: f"{path}.{n}"),
        (points_name(path), note, lambda n: points_name(f"{path}.{n}")),
    ])  # fmt: skip


def points_beside(path, folder=None) -> int | None:
    """VI_PTS as the emulator's traj.tra.json beside `path` gives it (None
    when there is none: a traj.tra from elsewhere); a regular file, in
    `folder` when given."""
    note = points_name(path)
    if not os.path.lexists(note):
        return None
    try:
        info = safefile.read_json(note, NOTE_BYTES, 4, folder, "a note of the cycle's points")
    except LabFileError as exc:
        raise LabFileError(f"{exc} -- not a readable note of the cycle's points; delete it, or give the "
                           "points") from None  # fmt: skip
    points = info.get("points") if isinstance(info, dict) else None
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= FIRMWARE_ROWS:
        raise LabFileError(f"{note}: 'points' must be a whole number 2-{FIRMWARE_ROWS}; delete it, or give the points")
    return points


def cover_points(rows: np.ndarray, points: int, name: str, source: str) -> None:
    """Refuse a traj.tra of fewer rows than the cycle's `points` (VI_PTS;
    `source` says where they come from): the firmware would track rows the
    file does not hold."""
    if len(rows) < points:
        n = len(rows)
        raise LabFileError(f"{name}: {n} rows, but a cycle is {points} points ({source}): the DSP would track "
                           f"rows the file does not hold; give a file of {points} rows or more, or say {n} points "
                           f"(--points {n}; a sweep spec's points = {n})")  # fmt: skip


def parse_tra(text: str, name: str = "traj.tra") -> np.ndarray:
    """(n, 6) float32 rows of a traj.tra text, n <= 2501."""
    rows, texts = 0, []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        rows += 1
        if rows > FILE_ROWS:
            raise LabFileError(f"{name}:{number}: more than {FILE_ROWS} rows (read_traj_from_file() reads {FILE_ROWS})")
        if len(fields) != 6:
            raise LabFileError(f"{name}:{number}: {len(fields)} columns, need 6 (q1 q2 dq1 dq2 ddq1 ddq2)")
        for field in fields:
            finite_float32(field, f"{name}:{number}")
        texts.extend(fields)
    if rows == 0:
        raise LabFileError(f"{name}: no rows")
    return parse_float32(texts).reshape(rows, 6)


def read_tra(path, folder=None) -> np.ndarray:
    """(n, 6) float32 rows of the traj.tra at `path` (a regular file, in
    `folder` when given).  Reads at most TRA_BYTES: a longer file is refused
    at the row past FILE_ROWS, or by its size, without reading the rest."""
    name = os.fspath(path)
    try:
        text = safefile.read_text(path, TRA_BYTES, folder, f"a traj.tra ({FILE_ROWS} rows)")
    except TooLarge as exc:
        whole = safefile.whole_lines(exc.text)
        if whole.strip():
            parse_tra(whole, name)  # the row past FILE_ROWS, or a bad row, names its line
        raise
    return parse_tra(text, name)


def load_rows(fw, rows: np.ndarray) -> int:
    """Write (n, 6) rows into the firmware's TF_ tables (rows past n get row
    n-1); returns n."""
    n = len(rows)
    padded = np.empty((FIRMWARE_ROWS, 6), dtype=np.float32)
    padded[:n] = rows
    padded[n:] = rows[-1]
    for column, name in enumerate(TABLES):
        fw.table(name)[:] = padded[:, column]
    return n


def as_loaded(traj: Trajectory) -> np.ndarray:
    """The float32 rows the firmware gets for `traj`: through the %g text,
    exactly as writing traj.tra and reading it back gives them."""
    return parse_tra(tra_text(traj, rows=traj.points))
