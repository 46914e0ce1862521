"""`rpl replay --lab LOG`: verify a log as the lab wrote it, with no sidecar
and no record -- aaact.c written by Rpl.c's Upload_Table1() after the lab's
procedure (test(), F2, F12 during a PD cycle), aaaref.c, and the aaa.c and
addresss.c of the run in the same folder.

What is found from the files themselves, and how:
  - the save mode: --save-mode, else aaa.c's ``save``, else the number of
    columns when only one save mode has it (a log is never read as another
    mode: two values a record fit modes 1, 3, 5 and 8-18); aaa.c is the
    folder's and may be older than the log (`rpl run --save N` leaves it as
    it is): when its mode's column count is not the log's and only one mode
    has the log's, the columns decide;
  - the controller: --controller, else aaa.c's ``ctr`` (the one F12 switches
    to);
  - where the saved data ends: the DSP saves only while k < 0x7ff0 (at most
    ceil(0x7ff0 / width) records), and Upload_Table1() writes 6*(nPts-1)
    records whatever was saved, reading on through a cleared buffer: records
    past the guard, and a run of all-zero records at the end, are reported
    as not from the buffer, not compared;
  - the table row of the first record: a log saved from F12 starts at the
    last row of the cycle before (the save begins on the cycle-end tick), a
    log of `rpl run` at row 0; the row is the one offset for which
    err + q_d is a whole number of resolver counts on every record (the
    firmware's err is c2r * counts - q_d), so no guess is needed;
  - dq at the first record: from the logged dq (modes 0, 6), else from the
    previous table row.

The joint positions are then rebuilt, q = err + q_d rounded to counts, and
drive a fresh firmware with the folder's parameters.  The errors and the
velocities follow from the positions alone and must come back to within the
%g text's six digits; a difference is named by record and time.  The
outputs and the adaptive estimates depend on the adaptive state when saving
began, which was not logged: they are reported, not judged.  For the save
modes that log no errors the positions cannot be rebuilt: the tool says so,
checks what it can (the format, the record count, where the data ends) and
does not re-run the firmware.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nsklab.firmware import C2R, SAVE_GUARD, TS
from nsklab.host.core.controllers import flag_name
from nsklab.host.core.recording import HostInput, apply_input
from nsklab.host.core.session import make_firmware
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import RecordError
from nsklab.traj.cformat import parse_float32

ERROR_MODES = (0, 5, 6)
"""The save modes that log err1, err2: the only ones whose positions can be rebuilt."""

TOLERANCES = {"err1": 5e-6, "err2": 5e-6, "dq1": 5e-4, "dq2": 5e-4}
"""Judged columns and their tolerances: err within the %g text's six digits,
dq within the same digits of a velocity (rad/s)."""

FIT_COUNTS = 0.1
"""The first row fits when err + q_d is within this many counts of a whole count."""


@dataclass
class ColumnCheck:
    max_diff: float
    tolerance: float | None  # None: reported, not judged
    first_record: int | None  # the first record over tolerance
    first_time: float | None

    @property
    def ok(self) -> bool:
        return self.tolerance is None or self.first_record is None


@dataclass
class LabResult:
    mode: int
    records: int  # in the file
    compared: int  # from the buffer, compared
    first_row: int | None
    replayed: bool
    columns: dict = field(default_factory=dict)  # column -> ColumnCheck
    notes: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.columns.values())

    def describe(self, log) -> str:
        how = (f"{self.compared} records replayed from table row {self.first_row}" if self.replayed
               else "not replayed")  # fmt: skip
        lines = [f"{log}: lab log, save mode {self.mode}, {self.records} records, {how}"]
        for name, c in self.columns.items():
            if c.tolerance is None:
                verdict = "reported, not judged (depends on the unlogged adaptive state)"
            elif c.first_record is None:
                verdict = f"within {c.tolerance:g}: ok"
            else:
                verdict = f"DIFFERS beyond {c.tolerance:g}, first at record {c.first_record} (t = {c.first_time:g} s)"
            lines.append(f"  {name}: largest difference {c.max_diff:.6g} -- {verdict}")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _mode_of(log: Path, width: int, mode: int | None, experiment) -> tuple[int, str]:
    if mode is not None:
        return mode, "given"
    fits = [m for m in labfiles.SAVE_MODES if len(labfiles.upload_columns(m)) == width]
    if experiment is not None:
        save = experiment.save
        if not (save == int(save) and int(save) in labfiles.SAVE_MODES):
            raise RecordError(f"{log.parent / 'aaa.c'}: save {save:g} is no save mode (0-18): give --save-mode")
        if int(save) in fits or len(fits) != 1:
            return int(save), "from aaa.c"
        # aaa.c is the folder's, not necessarily the log's (`rpl run --save N` leaves it as it is): the
        # columns decide when only one save mode has their number
        return fits[0], (f"aaa.c says save {int(save)} ({len(labfiles.upload_columns(int(save)))} columns), the "
                         f"log has {width}: the only save mode with {width} columns")  # fmt: skip
    if len(fits) == 1:
        return fits[0], f"the only save mode with {width} columns"
    listed = ", ".join(str(m) for m in fits) or "none"
    raise RecordError(f"{log}: {width} columns fit save modes {listed}: give --save-mode, or put the run's aaa.c "
                      "beside the log")  # fmt: skip


def _saved_end(values: np.ndarray, width: int) -> tuple[int, str]:
    """Records from the buffer: at most the guard's, and not a trailing run of
    all-zero records (a cleared buffer read on)."""
    n = len(values)
    guard = math.ceil(SAVE_GUARD / width)
    nonzero = np.flatnonzero(np.any(values != 0.0, axis=1))
    last = int(nonzero[-1]) + 1 if len(nonzero) else 0
    if guard < n and guard <= last:
        return guard, f"the DSP saves only while k < 0x{SAVE_GUARD:x}: at most {guard} records of {width} values"
    if last < n:
        return last, "all zero from there on: a cleared buffer read on past what was saved"
    return n, ""


def _first_row(err: np.ndarray, q_d: np.ndarray, c2r: float) -> int | None:
    """The table row of record 0: the offset for which err + q_d is a whole
    count on every one of the first records (None when none fits)."""
    points, k = len(q_d), min(len(err), 64)
    offsets = np.arange(points)
    rows = (offsets[:, None] + np.arange(k)[None, :]) % points  # (points, k)
    counts = (err[None, :k, :] + q_d[rows]) / c2r  # (points, k, 2)
    worst = np.abs(counts - np.round(counts)).max(axis=(1, 2))
    fits = np.flatnonzero(worst < FIT_COUNTS)
    if not len(fits):
        return None
    for natural in (0, points - 1):  # a run's row 0, or F12's last row of the cycle before
        if natural in fits:
            return natural
    return int(fits[np.argmin(worst[fits])])


@dataclass
class RebuiltLog:
    """A lab log's records as the DSP saved them, the joint positions rebuilt.

    mode: the save mode; columns: the upload's columns (t and the saved
    values), all records of the file; end: the records from the DSP's buffer
    (0..end-1); counts: (end, 2) resolver counts, round((err + q_d) / c2r),
    None for a save mode that logs no errors; tables: the reference table
    (rows, 6) as float32; first_row: its row of record 0; experiment: the
    folder's aaa.c (or None); notes: how each of these was found.
    """

    log: Path
    mode: int
    columns: dict
    end: int
    counts: np.ndarray | None = None
    tables: np.ndarray | None = None
    first_row: int | None = None
    experiment: object = None
    notes: list = field(default_factory=list)

    @property
    def records(self) -> int:
        return len(self.columns["t"])


def rebuild_positions(log, mode: int | None = None) -> RebuiltLog:
    """Read a lab log that has no record (aaact.c, with aaaref.c and, when
    they are there, aaa.c beside it) and rebuild its joint positions (see the
    module docstring).  Raises RecordError naming the file for a log that
    cannot be read this way."""
    log = Path(log)
    folder = log.parent
    text = labfiles._read(log)  # universal newlines: CRLF files read as LF ones
    experiment = labfiles.read_experiment(folder / "aaa.c") if (folder / "aaa.c").exists() else None
    lines = [line.split() for line in text.splitlines() if line.split()]
    if not lines:
        seed6 = " (Rpl.c's Upload_Table1() has no branch for save mode 6: it writes an empty file)"
        saving = mode if mode is not None else (experiment.save if experiment else None)
        raise RecordError(f"{log}: empty: no record was uploaded{seed6 if saving == 6 else ''}; nothing to replay")
    mode, mode_source = _mode_of(log, len(lines[0]), mode, experiment)
    cols = labfiles.parse_upload(text, mode, os.fspath(log))
    names = labfiles.upload_columns(mode)[1:]
    values = np.column_stack([cols[c] for c in names])
    n = len(values)
    width = len(labfiles.SAVE_MODES[mode])
    end, why = _saved_end(values, width)
    notes = [f"save mode {mode} ({mode_source})"]
    if end < n:
        notes.append(f"records {end}-{n - 1} (t = {cols['t'][end]:g} s on) are not from the DSP's buffer ({why}): "
                     "not compared")  # fmt: skip
    rebuilt = RebuiltLog(log, mode, cols, end, experiment=experiment, notes=notes)
    if mode not in ERROR_MODES:
        return rebuilt
    if end == 0:
        raise RecordError(f"{log}: every record is zero: nothing the DSP saved to replay")
    ref = labfiles.read_reference(labfiles.reference_of(log))  # the set's own table (aaaref.c for aaact.c)
    tables = parse_float32([repr(float(v)) for v in np.column_stack(
        [ref[c] for c in ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2")]).ravel()]).reshape(-1, 6)  # fmt: skip
    points = len(tables)
    err = np.column_stack([cols["err1"], cols["err2"]])[:end]
    q_d = tables[:, :2].astype(np.float64)
    first_row = _first_row(err, q_d, C2R)
    if first_row is None:
        raise RecordError(f"{log}: no row of aaaref.c makes err + q_d whole resolver counts: the reference table is "
                          "not this log's (or the log was edited in its first records)")  # fmt: skip
    rows = (first_row + np.arange(end)) % points
    rebuilt.counts = np.round((err + q_d[rows]) / C2R).astype(np.int64)  # q = err + q_d
    rebuilt.tables, rebuilt.first_row = tables, first_row
    return rebuilt


def check_lab(log, mode: int | None = None, controller: float | None = None, impl: str = "c") -> LabResult:
    """Verify a lab log that has no record (see the module docstring)."""
    rebuilt = rebuild_positions(log, mode)
    log, mode, cols, end, notes = rebuilt.log, rebuilt.mode, rebuilt.columns, rebuilt.end, rebuilt.notes
    folder, experiment, n = log.parent, rebuilt.experiment, rebuilt.records
    names = labfiles.upload_columns(mode)[1:]
    width = len(labfiles.SAVE_MODES[mode])
    if rebuilt.counts is None:
        notes.append(
            f"save mode {mode} logs {', '.join(names)}, not err1, err2: the joint positions cannot be "
            "rebuilt, so the firmware is not re-run; checked: the format, the records, where the data ends"
        )
        return LabResult(mode, n, 0, None, False, {}, notes)  # fmt: skip
    tables, first_row, counts = rebuilt.tables, rebuilt.first_row, rebuilt.counts
    points = len(tables)
    err = np.column_stack([cols["err1"], cols["err2"]])[:end]
    q_d = tables[:, :2].astype(np.float64)
    fw = make_firmware(impl)
    params = folder / "addresss.c"
    if params.exists():
        labfiles.load_parameters(fw, labfiles.read_addresses(params), "addresss.c")
    else:
        notes.append("no addresss.c beside the log: the firmware's defaults were used")
    if controller is None and experiment is not None:
        controller, source = experiment.controller, "aaa.c's ctr"
    elif controller is None:
        controller, source = 2.0, "assumed: no aaa.c beside the log and none given (--controller)"
    else:
        source = "given"
    notes.append(f"controller {flag_name(float(controller))} ({source})")
    apply_input(fw, HostInput.tables(tables))
    fw["VI_PTS"] = points
    fw["VF_CYCNUM"] = float(end // points + 2)
    fw["VF_controlflag"] = float(controller)
    fw["iSave"] = mode
    fw["VF_csaveflag"] = float(mode)
    fw["Host_Trigger"] = 1.0
    fw["i"] = first_row
    fw["k"] = 0
    if "dq1" in cols:  # dq at record 0 is c2r (q0 - q_-1) / Ts: the count before it follows
        before = counts[0] - np.round(np.array([cols["dq1"][0], cols["dq2"][0]]) * TS / C2R).astype(np.int64)
    else:  # from the previous table row
        before = np.round((err[0] + q_d[(first_row - 1) % points]) / C2R).astype(np.int64)
    fw["oldq1"], fw["oldq2"] = float(before[0]), float(before[1])
    fw["olderr1"], fw["olderr2"] = float(err[0, 0]), float(err[0, 1])
    fw.run(counts.astype(np.int32))
    saved = fw.table("TF_output")[: end * width].reshape(-1, width)
    replayed = labfiles.parse_upload(labfiles.upload_text(mode, saved), mode)
    columns = {}
    for c in names:
        a, b = cols[c][:end], replayed[c]
        delta = np.abs(a - b)
        tol = TOLERANCES.get(c)
        bad = np.flatnonzero(delta > tol) if tol is not None else []
        first = int(bad[0]) if len(bad) else None
        columns[c] = ColumnCheck(float(delta.max()), tol, first, None if first is None else float(cols["t"][first]))
    notes.append(
        "positions rebuilt as round((err + q_d) / c2r): exact to the %g text's six digits, not to the bit; "
        "the adaptive state when saving began was not logged: estimates start from the parameter file"
    )
    return LabResult(mode, n, end, first_row, True, columns, notes)
