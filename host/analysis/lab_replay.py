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
drive a fresh firmware with the folder's parameters.  Nothing beside the
log is trusted:
  - every column is judged at the precision it was written with
    (nsklab.host.analysis.precision): a %g value matches when the replayed
    float32 printed with %g gives the same text; D/A counts are exact;
  - the torque and the logged estimates are judged where the state that
    produces them is known: a save that began on a cycle-end tick (F12) is
    replayed through the firmware's own switch, record 0 under the
    controller of the cycles before; the estimates start from addresss.c's
    values (the lab's test() and `rpl run` without warm-up start them there);
    where that does not explain the log, what is unknown is named and why no
    later record determines it;
  - the controller (aaa.c's ctr, or --controller) is proven by the log:
    when it does not give the torque back, every controller is tried and the
    one that does is named (exit 1; --infer judges under it).
For the save modes that log no errors the positions cannot be rebuilt: the
tool says so, checks what it can (the format, the record count, where the
data ends) and does not re-run the firmware.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nsklab.firmware import C2R, SAVE_GUARD, TS
from nsklab.host.analysis.controller_proof import Candidates, Verdict, fit_pd_gains, prove_controller
from nsklab.host.analysis.divergence import (
    STATE_COLUMNS,
    ColumnStats,
    DiffReport,
    First,
    capture_state,
    column_stats,
    record_time,
)
from nsklab.host.analysis.precision import ERROR_MODES, ESTIMATES, lab_class
from nsklab.host.core.controllers import controller_flag, flag_name
from nsklab.host.core.recording import HostInput, apply_input
from nsklab.host.core.session import make_firmware
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import RecordError
from nsklab.traj import LabFileError
from nsklab.traj.cformat import g, parse_float32

FIT_COUNTS = 0.1
"""The first row fits when err + q_d is within this many counts of a whole count."""


def _mode_of(log: Path, width: int, mode: int | None, experiment) -> tuple[int, str]:
    if mode is not None:
        return mode, "given"
    fits = [m for m in labfiles.SAVE_MODES if len(labfiles.upload_columns(m)) == width]
    if experiment is not None:
        save = experiment.save
        if not (save == int(save) and int(save) in labfiles.SAVE_MODES):
            last = len(labfiles.SAVE_MODES) - 1
            raise RecordError(f"{log.parent / 'aaa.c'}: save {save:g} is no save mode (0-{last}): give --save-mode")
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
    count on every one of the first records and, when several fit those,
    on every record (None when none fits)."""
    points, k = len(q_d), min(len(err), 64)
    offsets = np.arange(points)
    rows = (offsets[:, None] + np.arange(k)[None, :]) % points  # (points, k)
    counts = (err[None, :k, :] + q_d[rows]) / c2r  # (points, k, 2)
    worst = np.abs(counts - np.round(counts)).max(axis=(1, 2))
    fits = np.flatnonzero(worst < FIT_COUNTS)
    if len(fits) > 1:  # a trajectory that starts at rest (the circle) fits several rows at first: every record decides
        rows_all = np.arange(len(err))
        whole = [np.abs((c := (err + q_d[(row + rows_all) % points]) / c2r) - np.round(c)).max() for row in fits]
        worst = np.full(points, np.inf)
        worst[fits] = whole
        fits = fits[np.asarray(whole) < FIT_COUNTS]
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
    experiment = labfiles.read_experiment(folder / "aaa.c", folder) if (folder / "aaa.c").exists() else None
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
    ref = labfiles.read_reference(labfiles.reference_of(log), folder)  # the set's own table (aaaref.c for aaact.c)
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
    counts = np.round((err + q_d[rows]) / C2R)  # q = err + q_d
    beyond = ~(np.abs(counts) <= 2**31 - 1)  # the resolver's 32-bit register (the tenth probe: err near FLT_MAX
    if beyond.any():  # went on to numpy's cast warning)
        record = int(np.flatnonzero(beyond.any(axis=1))[0])
        raise RecordError(f"{log}: record {record} (t = {cols['t'][record]:g} s): err + q_d is beyond the resolver's "
                          "32-bit counts, no position the DSP read: the log was edited there")  # fmt: skip
    rebuilt.counts = counts.astype(np.int64)
    rebuilt.tables, rebuilt.first_row = tables, first_row
    return rebuilt


# -- the replay and its verdict --------------------------------------------------------------------


@dataclass
class LabResult:
    mode: int
    records: int  # in the file
    compared: int  # from the buffer, compared
    first_row: int | None
    replayed: bool
    report: DiffReport = field(default_factory=lambda: DiffReport(None))
    controller: int | None = None  # the controller the report judges under
    controller_line: str = ""  # the verdict on the controller
    controller_ok: bool = True
    notes: list = field(default_factory=list)
    setup: object = None  # (snapshot, counts, impl): what a --before window re-runs

    @property
    def columns(self) -> dict:
        return self.report.columns

    @property
    def ok(self) -> bool:
        return self.controller_ok and not self.report.differs

    def describe(self, log) -> str:
        how = (f"{self.compared} records replayed from table row {self.first_row}" if self.replayed
               else "not replayed")  # fmt: skip
        lines = [f"{log}: lab log, save mode {self.mode}, {self.records} records, {how}"]
        if self.controller_line:
            lines.append(f"  {self.controller_line}")
        for name, c in self.columns.items():
            if not c.judged:
                lines.append(f"  {name}: not judged -- {c.why}")
            elif c.differing:
                lines.append(f"  {name} [{c.cls}]: DIFFERS in {c.differing} records, first at {self._first_of(name)}; "
                             f"largest distance {c.max_ulp} ULP, {c.max_abs:.6g} absolute")  # fmt: skip
            else:
                extra = f" ({c.why})" if c.why else ""
                lines.append(f"  {name} [{c.cls}]: agrees on every judged record{extra}; largest distance "
                             f"{c.max_ulp} ULP, {c.max_abs:.6g} absolute")  # fmt: skip
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)

    def _first_of(self, name: str) -> str:
        record = self.first_differing.get(name)
        return "?" if record is None else f"record {record} (t = {record_time(record):g} s)"

    first_differing: dict = field(default_factory=dict)  # column -> first differing record


def _parameters(folder: Path, fw, notes: list) -> None:
    params = folder / "addresss.c"
    if params.exists():
        labfiles.load_parameters(fw, labfiles.read_addresses(params, folder), "addresss.c")
    else:
        notes.append("no addresss.c beside the log: the firmware's defaults were used")


def _prepare(rebuilt: RebuiltLog, controller: int, impl: str, notes: list, gains: dict | None = None) -> tuple:
    """A firmware ready to tick record 0, and the first record whose torque
    it determines (0 or 1).

    A save that began on a cycle-end tick (F12: the first record sits at the
    table's last row) is replayed through the firmware's own switch: the
    controller of the cycles before (the parameter file's, PD when that is
    homing, as test() selects) computes record 0, end_of_cycle() then turns to
    `controller` and the save mode; the error of the tick before follows from
    the count before (from the logged dq) and the row before, so record 0's
    torque is known.  Otherwise the controller and save mode are set directly
    and the tick before saving began is not in the log: torque from record 1."""
    cols, counts, tables, mode = rebuilt.columns, rebuilt.counts, rebuilt.tables, rebuilt.mode
    points, first_row, end = len(tables), rebuilt.first_row, rebuilt.end
    fw = make_firmware(impl)
    _parameters(rebuilt.log.parent, fw, notes)
    for name, value in (gains or {}).items():
        fw[name] = value
    apply_input(fw, HostInput.tables(tables))
    fw["VI_PTS"] = points
    fw["Host_Trigger"] = 1.0
    fw["i"] = first_row
    fw["k"] = 0
    err0 = np.array([cols["err1"][0], cols["err2"][0]])
    q_d = tables[:, :2].astype(np.float64)
    if "dq1" in cols:  # dq at record 0 is c2r (q0 - q_-1) / Ts: the count before it follows
        before = counts[0] - np.round(np.array([cols["dq1"][0], cols["dq2"][0]]) * TS / C2R).astype(np.int64)
    else:  # from the previous table row
        before = np.round((err0 + q_d[(first_row - 1) % points]) / C2R).astype(np.int64)
    fw["oldq1"], fw["oldq2"] = float(before[0]), float(before[1])
    cycle_end = first_row == points - 1 and points > 1
    if cycle_end:
        c2r = np.float32(fw["c2r"])
        for n in (0, 1):  # err of the tick before, as track_row() computed it: c2r * q - q_d
            fw[f"err{n + 1}"] = float(c2r * np.float32(before[n]) - tables[first_row - 1, n])
        pre = fw["VF_controlflag"]
        if pre == 7.0:
            pre = 10.0  # test(): PD after homing (H2)
        fw["VF_controlflag"] = pre
        fw["VF_controlflag1"] = float(controller)
        fw["VF_csaveflag1"] = float(mode)
        fw["VF_csaveflag"] = 100.0  # F12
        fw["VF_CYCNUM"] = 1.0
        fw["iSave"] = -1
        return fw, (0 if "dq1" in cols else 1), pre
    fw["VF_CYCNUM"] = float(end // points + 2)
    fw["VF_controlflag"] = float(controller)
    fw["iSave"] = mode
    fw["VF_csaveflag"] = float(mode)
    return fw, 1, None


def _printed(mode: int, saved: np.ndarray) -> tuple[dict, dict]:
    """The columns as the upload prints them: float64 of the %g text, and
    the float32 each one prints."""
    names = labfiles.upload_columns(mode)[1:]
    text = labfiles.parse_upload(labfiles.upload_text(mode, saved), mode)
    values = {}
    for n, name in enumerate(names):
        v = saved[:, n]
        if name == "VF_z01/t2c_1":
            v = v / labfiles.T2C_F32[0]
        elif name == "VF_z02/t2c_2":
            v = v / labfiles.T2C_F32[1]
        values[name] = v.astype(np.float32)
    return {c: text[c] for c in names}, values


def _misses(mode: int, logged: dict, saved: np.ndarray, columns, start: int) -> np.ndarray:
    text, _ = _printed(mode, saved)
    bad = np.zeros(len(saved), bool)
    for c in columns:
        bad |= logged[c][: len(saved)] != text[c]
    bad[:start] = False
    return np.flatnonzero(bad)


def _whole_counts_a_tick(values: np.ndarray) -> bool:
    """dq as the firmware logs it, c2r (q - oldq) / Ts: whole counts a tick on every record."""
    steps = values * TS / C2R
    return bool(np.any(values != 0.0)) and bool(np.all(np.abs(steps - np.round(steps)) < 0.01))


def _proven_mode(log, mode: int | None, infer: bool) -> tuple[RebuiltLog, str, bool]:
    """The log rebuilt in the save mode its values prove, and (line, ok): a
    two-value log is save mode 5's when err + q_d gives whole resolver
    counts from some row of aaaref.c on every record, save mode 1's when its
    values are whole counts a tick (dq); when that is not the mode aaa.c or
    --save-mode names, the line says which explains it (ok only with infer)."""
    log = Path(log)
    try:
        rebuilt = rebuild_positions(log, mode)
    except RecordError as exc:
        if "no row of aaaref.c" not in str(exc):
            raise
        try:
            cols = labfiles.parse_upload(labfiles._read(log), 5, os.fspath(log))
        except LabFileError:
            raise exc from None
        values = np.column_stack([cols["err1"], cols["err2"]])
        if not _whole_counts_a_tick(values[: _saved_end(values, 2)[0]]):
            raise
        said = "given" if mode is not None else "as aaa.c says"
        line = ("the log is explained by save mode 1 (dq1 dq2: whole resolver counts a tick), not by save mode 5 "
                f"{said} (no row of aaaref.c makes err + q_d whole counts)")  # fmt: skip
        return rebuild_positions(log, 1), line, infer
    if len(labfiles.SAVE_MODES[rebuilt.mode]) != 2 or rebuilt.mode == 5 or not (log.parent / "aaaref.c").exists():
        return rebuilt, "", True
    try:
        as_errors = rebuild_positions(log, 5)
    except (RecordError, LabFileError):
        return rebuilt, "", True
    said = "given" if mode is not None else "as aaa.c says"
    line = (f"the log is explained by save mode 5 (err1 err2: err + q_d is whole resolver counts from aaaref.c's "
            f"row {as_errors.first_row} on every record), not by save mode {rebuilt.mode} {said}")  # fmt: skip
    return (as_errors, line + " (--infer: judged as it)", True) if infer else (rebuilt, line, False)


def check_lab(log, mode: int | None = None, controller=None, impl: str = "c", infer: bool = False) -> LabResult:
    """Verify a lab log that has no record (see the module docstring).
    `controller`: a name or flag (controller_flag), default aaa.c's ctr."""
    rebuilt, mode_line, mode_ok = _proven_mode(log, mode, infer)
    log, mode, cols, end, notes = rebuilt.log, rebuilt.mode, rebuilt.columns, rebuilt.end, rebuilt.notes
    if mode_line:
        notes.insert(0, mode_line)
    experiment, n = rebuilt.experiment, rebuilt.records
    names = labfiles.upload_columns(mode)[1:]
    if not mode_ok:
        report = DiffReport(None, {c: ColumnStats(False, lab_class(mode, c)[0], why="the save mode is not the log's")
                                   for c in names})  # fmt: skip
        return LabResult(mode, n, 0, None, False, report, controller_line=mode_line, controller_ok=False, notes=notes)
    if rebuilt.counts is None:
        notes.append(
            f"save mode {mode} logs {', '.join(names)}, not err1, err2: the joint positions cannot be "
            "rebuilt, so the firmware is not re-run; checked: the format, the records, where the data ends"
        )
        report = DiffReport(None, {c: ColumnStats(False, lab_class(mode, c)[0], why=lab_class(mode, c)[1])
                                   for c in names})  # fmt: skip
        return LabResult(mode, n, 0, None, False, report, notes=notes)
    if controller is not None:
        claimed, source = controller_flag(controller), "given"
    elif experiment is not None:
        claimed, source = controller_flag(experiment.controller), "as aaa.c says"
    else:
        claimed, source = 2, "assumed: no aaa.c beside the log and none given (--controller)"
    width = len(labfiles.SAVE_MODES[mode])
    counts = rebuilt.counts.astype(np.int32)
    logged = {c: cols[c][:end] for c in names}

    def attempt(flag: int, notes_sink: list, gains: dict | None = None):
        fw, u_from, pre = _prepare(rebuilt, flag, impl, notes_sink, gains)
        start = fw.snapshot()
        fw.run(counts)
        saved = fw.table("TF_output")[: end * width].reshape(-1, width).copy()
        return saved, u_from, pre, start, fw

    setup_notes: list = []
    saved, u_from, pre, start, fw = attempt(claimed, setup_notes)
    notes += setup_notes
    lamai = (fw["VF_lamai1"], fw["VF_lamai2"])
    dependent = [c for c in names if c in ("u1", "u2") or c in ESTIMATES]
    result = LabResult(mode, n, end, rebuilt.first_row, True, notes=notes)
    if not dependent:
        verdict = Verdict(claimed, f"controller {flag_name(claimed)} ({source}): not checked -- save mode {mode} logs "
                          "no torque and no estimate, and err, dq follow from the positions alone")  # fmt: skip
    else:
        verdict = prove_controller(
            Candidates(claimed, source, lambda flag, gains=None: attempt(flag, [], gains)[0],
                       lambda out: _misses(mode, logged, out, dependent, u_from), end - u_from, u_from, lamai,
                       lambda misses: fit_pd_gains(logged, u_from, fw, misses, end - u_from),
                       {k: fw[k] for k in ("VF_kp1", "VF_kd1", "VF_kp2", "VF_kd2")}),
            infer,
        )  # fmt: skip
    result.controller_line, result.controller_ok = verdict.line, verdict.ok
    judged_as, state_known = verdict.flag, verdict.state_known
    if (verdict.flag, verdict.gains) != (claimed, None):
        saved, u_from, pre, start, fw = attempt(verdict.flag, [], verdict.gains)
    result.controller = judged_as
    result.setup = (start, counts, impl)
    result.report = _judge(mode, logged, saved, u_from, state_known, result, pre, judged_as)
    notes.append(
        "positions rebuilt as round((err + q_d) / c2r): the counts the firmware saw, exact when the text's six "
        "digits resolve a count; estimates start from addresss.c's values on the firmware's defaults (test() "
        "resets them with controlflag 99 and loads addresss.c; PD adapts nothing before F12)"
    )
    return result


def _judge(mode, logged, saved, u_from, state_known, result, pre, controller) -> DiffReport:
    names = labfiles.upload_columns(mode)[1:]
    text, printed = _printed(mode, saved)
    end = len(saved)
    columns, firsts = {}, []
    for c in names:
        cls, condition = lab_class(mode, c)
        judged = np.ones(end, bool)
        why = ""
        if c in ("dq1", "dq2"):
            judged[:1] = False
            why = "record 0's dq gives the count before it"
        elif c in ("u1", "u2") or c in ESTIMATES:
            if not state_known:
                columns[c] = ColumnStats(False, cls, why="the controller's state when saving began is not known "
                                         "(see the controller line)")  # fmt: skip
                continue
            judged[:u_from] = False
            if u_from and c in ("u1", "u2"):
                why = "record 0's torque needs the error of the tick before saving began, not in the log"
            elif pre is not None and c in ("u1", "u2"):
                why = (f"record 0 computed by {flag_name(pre)} before the switch to {flag_name(controller)}, as the "
                       "firmware does at the cycle end")  # fmt: skip
        logged32 = logged[c][:end].astype(np.float32)
        differs = logged[c][:end] != text[c]
        stats = column_stats(logged32, printed[c], judged, cls, differs)
        stats.why = why
        columns[c] = stats
        bad = np.flatnonzero(differs & judged)
        if len(bad):
            r = int(bad[0])
            result.first_differing[c] = r
            firsts.append(First(r, r, c, "output" if c in ("u1", "u2") else "firmware variable",
                                g(logged[c][r]), g(text[c][r]), float(logged32[r]), float(printed[c][r]),
                                record_time(r)))  # fmt: skip
    first = min(firsts, key=lambda f: (f.record, names.index(f.column))) if firsts else None
    return DiffReport(first, columns)


def lab_state_window(result: LabResult, tick: int, before: int, extra=()) -> list[dict]:
    """The replayed firmware's state after each of the `before` ticks before
    `tick` and after `tick` itself (ticks count records from the first)."""
    snapshot, counts, impl = result.setup
    fw = make_firmware(impl)
    fw.restore(snapshot)
    start = max(0, tick - before)
    fw.run(counts[:start])
    names = list(dict.fromkeys([*STATE_COLUMNS, *extra]))
    rows = []
    for t in range(start, min(tick + 1, len(counts))):
        fw.tick(int(counts[t, 0]), int(counts[t, 1]))
        rows.append({"tick": t, **capture_state(fw, names)})
    return rows


def lab_report(result: LabResult, before: int = 50) -> DiffReport:
    """The --diff / --json report of a checked lab log: its columns, the
    first divergence (ticks count records from the first) and the replayed
    firmware state of the `before` ticks before it."""
    report = result.report
    notes = ([result.controller_line] if result.controller_line else []) + list(result.notes)
    rows = []
    if report.first is not None and result.setup is not None:
        extra = [c for c in labfiles.SAVE_MODES[result.mode] if c not in STATE_COLUMNS]
        rows = lab_state_window(result, report.first.tick, before, extra)
    return DiffReport(report.first, report.columns, rows, notes)
