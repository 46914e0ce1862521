"""`rpl replay LOG`: re-run the firmware on what drove a saved upload.

--check, for a log the emulator made (aaact.c + aaact.c.json + aaact.c.rec.npz):
restore the firmware snapshot of the record, apply every recorded host action
and table load at its tick, tick the firmware with every recorded resolver
count, then compare (1) the records it saves with the recorded float32
records, bit for bit, and (2) the aaact.c text they give with the file on
disk, value for value.  Any difference -- a firmware change, an edited or
corrupted file -- is reported per column (largest difference, first differing
record and the tick that saved it) and makes the exit status non-zero.

--diff (record_report): the same comparison as one report (divergence.py):
every saved column's largest distance in ULP, the first divergence with
both values as text and float32 bits, and the replayed firmware's state over
the ticks before it, with the host inputs of each tick.

--lab, for a lab log with no record: nsklab.host.analysis.lab_replay;
two uploads against each other (`rpl diff`): nsklab.host.analysis.logdiff.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nsklab.firmware import InputError
from nsklab.host.analysis.divergence import (
    STATE_COLUMNS,
    DiffReport,
    First,
    capture_state,
    column_stats,
    exact_text,
    record_time,
)
from nsklab.host.analysis.precision import BITS, TEXT, ulp_distance
from nsklab.host.core.recording import InputSchedule, apply_input, replay_inputs
from nsklab.host.core.session import make_firmware
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import (
    RecordChanged,
    RecordError,
    check_record_kept,
    check_save_mode,
    emulator_version,
    file_sha256,
    read_hashed_record,
    read_sidecar,
    record_name,
    sidecar_name,
)
from nsklab.traj import LabFileError
from nsklab.traj.cformat import g


@dataclass
class ColumnDiff:
    column: str
    max_diff: float
    first_record: int
    first_tick: int
    max_ulp: int = 0  # float32 steps apart, at the worst record


@dataclass
class CheckResult:
    implementation: str
    records: int
    ticks: int
    bits: list = field(default_factory=list)  # ColumnDiff of the float32 records
    text: list = field(default_factory=list)  # ColumnDiff of the aaact.c values
    notes: list = field(default_factory=list)  # files of the set that are not the sidecar's (a mixed set)
    said: list = field(default_factory=list)  # what the verdict does not hang on (another emulator's upload)

    @property
    def mixed(self) -> bool:
        return bool(self.notes)

    @property
    def identical(self) -> bool:
        return not self.bits and not self.text


def _make(impl: str):
    try:
        return make_firmware(impl)
    except ValueError:
        raise InputError(f"unknown implementation {impl!r}: c, reference or both") from None


def replay_firmware(record, impl: str = "c"):
    """The firmware after re-running the record (the one replay engine:
    nsklab.host.core.recording)."""
    fw = _make(impl)
    fw.restore(record.snapshot)
    return replay_inputs(fw, record.positions, InputSchedule.of(record))


def _column_diffs(columns, a: np.ndarray, b: np.ndarray, ticks: np.ndarray, exact_bits: bool) -> list[ColumnDiff]:
    diffs = []
    n = min(len(a), len(b))
    for c, name in enumerate(columns):
        x, y = a[:n, c], b[:n, c]
        bad = (x.view(np.uint32) != y.view(np.uint32)) if exact_bits else (x != y)
        if len(a) != len(b):
            bad = np.concatenate([bad, np.ones(abs(len(a) - len(b)), bool)])
        if bad.any():
            first = int(np.argmax(bad))
            with np.errstate(invalid="ignore"):
                delta = np.abs(x.astype(float) - y.astype(float))
            nan_against = bool(np.isnan(delta[bad[:n]]).any())  # NaN on one side: no distance is 0 (the probe)
            worst = float(np.nanmax(delta)) if np.isfinite(delta).any() and not nan_against else float("nan")
            tick = int(ticks[first]) if first < len(ticks) else -1
            ulp = int(ulp_distance(x, y).max()) if n else 0
            diffs.append(ColumnDiff(name, worst, first, tick, ulp))
    return diffs


class MixedSet(RecordError):
    """The record is not the one the sidecar beside it was written with: a
    mixed set or an edited file (rpl replay exits 1, as for any mixed set)."""


def _generation_names(log: Path, info: dict) -> tuple[Path, Path, str]:
    """(record, reference, suffix) of the upload set `log` belongs to: an
    earlier generation aaact.c.N has aaact.c.N.rec.npz and aaaref.c.N."""
    first = str(info.get("upload", log.name))
    suffix = log.name[len(first) :] if log.name.startswith(first) else ""
    return Path(record_name(log)), log.parent / (str(info.get("reference", "aaaref.c")) + suffix), first


def _load(log: Path):
    """(sidecar, mode, record, aaact.c's values, column names, notes) of an
    emulator log, checked as :func:`check` describes."""
    if not os.path.lexists(sidecar_name(log)) and os.path.isfile(log) and os.path.getsize(log) == 0:
        raise RecordError(f"{log}: empty: nothing was saved (test() without F12 writes an empty aaact.c, as Rpl.c's "
                          "Upload_Table1() does); nothing to replay")  # fmt: skip
    info = read_sidecar(sidecar_name(log))  # its save mode one of the firmware's (read_sidecar checks it)
    check_record_kept(info, sidecar_name(log))
    mode = int(info["save_mode"])
    record_path, reference_path, first = _generation_names(log, info)
    if not record_path.exists():
        raise RecordError(f"{record_path}: the record file is missing (it sits next to the upload)")
    here = os.path.dirname(os.path.abspath(log))  # the companions are read beside the log, never through a link out
    try:  # hashed and read through one open file: a record swapped between the two is never taken for this one
        record = read_hashed_record(record_path, info["record_sha256"], here)
    except RecordChanged as exc:
        raise MixedSet(str(exc)) from None
    hashes = info.get("sha256", {})
    notes = []
    reference_name = str(info.get("reference", "aaaref.c"))
    for name in (first, reference_name):  # the emulator's sidecar lists both: one it lacks cannot be verified
        if name not in hashes:
            notes.append(f"{sidecar_name(log)} lists no sha256 of {name}: the sidecar was edited, {name} cannot "
                         "be verified (a mixed set)")  # fmt: skip
    if first in hashes and (not log.exists() or file_sha256(log) != hashes[first]):
        notes.append(f"{log.name} is not the file this sidecar and record were written with (sha256 differs): "
                     "edited since the upload, or left from another upload (a mixed set)")  # fmt: skip
    if reference_name in hashes and not reference_path.is_file():  # a member the sidecar lists is gone (or a
        # dangling or looping link in its place: the seventh probe's "bit-identical", exit 0)
        gone = "missing" if not os.path.lexists(reference_path) else "a link to no file"
        notes.append(f"{reference_path.name}, the reference table of this set (its sidecar lists its sha256), is "
                     f"{gone}: the set is not whole (a mixed set)")  # fmt: skip
    known = reference_name in hashes and reference_path.exists()
    if known and file_sha256(reference_path, here) != hashes[reference_name]:
        notes.append(f"{reference_path.name} is not the reference table of this upload (sha256 differs)")
    check_save_mode(record, info, sidecar_name(log))
    foreign = any(n.startswith(f"{log.name} is not the file") for n in notes)  # another upload's log, or edited
    try:
        logged = labfiles.read_upload(log, mode)
    except LabFileError as exc:
        if not foreign:
            raise
        raise MixedSet(f"{log.name} is not the file this sidecar was written with (sha256 differs), nor a "
                       f"log of its save mode {mode}: {' '.join(str(exc).split())}") from None  # fmt: skip
    names = labfiles.upload_columns(mode)
    logged_values = np.column_stack([logged[c] for c in names]) if len(logged["t"]) else np.zeros((0, len(names)))
    if len(logged_values) != info["records"]:
        if foreign:  # another upload's log: a mixed set, exit 1
            raise MixedSet(f"{log}: {len(logged_values)} records, the sidecar says {info['records']}: "
                           f"{log.name} is not the file this sidecar was written with (sha256 differs)")  # fmt: skip
        why = "truncated, or from another upload" if notes else "truncated?"
        raise RecordError(f"{log}: {len(logged_values)} records, the sidecar says {info['records']} ({why})")
    return info, mode, record, logged_values, names, notes


def check(log, impl: str = "c") -> list[CheckResult]:
    """Replay an emulator log and compare; one result per implementation.

    The sidecar holds the sha256 of every file of its set: a record that is
    not the sidecar's is refused (RecordError); an aaact.c that is not the
    sidecar's (edited, or left from another upload: a mixed set) is compared
    all the same and reported as such, not as a firmware difference."""
    log = Path(log)
    info, mode, record, logged_values, names, notes = _load(log)
    width = len(labfiles.SAVE_MODES[mode])
    results = []
    for which in ("c", "reference") if impl == "both" else (impl,):
        fw = replay_firmware(record, which)
        n = info["records"]
        saved = fw.table("TF_output")[: n * width].reshape(n, width).copy()
        result = CheckResult(which, n, len(record.positions), notes=list(notes))
        recorded, this = info.get("emulator_version"), emulator_version()
        if recorded != this:  # the firmware's bits are this build's: an upload of another one is replayed on it
            result.said.append(f"note: uploaded by emulator {recorded or 'of an unknown version'}, replayed by {this}")
        result.bits = _column_diffs(labfiles.SAVE_MODES[mode], record.saved, saved, record.record_tick, True)
        text_values = _text_values(labfiles.upload_text(mode, saved), len(names))
        result.text = _column_diffs(names, logged_values, text_values, record.record_tick, False)
        results.append(result)
    return results


def _text_values(text: str, width: int) -> np.ndarray:
    tokens = text.split()
    return np.array([float(t) for t in tokens], dtype=np.float64).reshape(-1, width) if tokens else np.zeros((0, width))


def describe(results: list[CheckResult], log) -> tuple[str, int]:
    """The report and the exit status (0 only if every check is identical)."""
    lines, status = [], 0
    for r in results:
        if r.identical and not r.mixed:  # a mixed set is exit 1, as the README says
            lines.append(f"{log}: {r.implementation} firmware: {r.records} records over {r.ticks} ticks, bit-identical")
            lines += [f"  {note}" for note in r.said]
            continue
        status = 1
        verdict = "MIXED SET OR EDITED FILE" if r.mixed and not r.bits else "DIFFERS"
        lines.append(f"{log}: {r.implementation} firmware: {verdict} ({r.records} records over {r.ticks} ticks)")
        lines += [f"  {note}" for note in r.notes + r.said]
        for kind, diffs in (("saved float32 bits", r.bits), ("aaact.c values", r.text)):
            for d in diffs:
                lines.append(
                    f"  {kind}: column {d.column}: largest difference {d.max_diff:.6g} ({d.max_ulp} ULP), "
                    f"first at record {d.first_record} (tick {d.first_tick}); --diff shows the state before it"
                )
    return "\n".join(lines), status


# -- --diff: the first divergence and the state before it ------------------------------------------

OUTPUTS = ("u1", "u2")


def input_text(host_inputs) -> str:
    """The host inputs of one tick, as ``VF_kp1=2040 tables(500)``."""
    parts = []
    for h in host_inputs:
        parts.append(f"tables({len(h.rows)})" if h.rows is not None else f"{h.name}={exact_text(h.value)}")
    return " ".join(parts)


def record_window(record, impl: str, tick: int, before: int, extra=(), other=None, other_names=(),
                  other_impl: str | None = None) -> list[dict]:  # fmt: skip
    """The replayed firmware's state after each of the `before` ticks before
    `tick` and after `tick` itself, with the host inputs applied before each;
    `other` (a second record) adds its inputs and its `other_names` values."""
    names = list(dict.fromkeys([*STATE_COLUMNS, *extra]))
    sides = [(record, "", names, impl)]
    if other is not None:
        sides.append((other, "B:", list(other_names), other_impl or impl))
    firmwares = []
    start = max(0, min(tick, len(record.positions)) - before)
    for rec, _, _, which in sides:
        fw = _make(which)
        fw.restore(rec.snapshot)
        schedule = InputSchedule.of(rec)
        replay_inputs(fw, rec.positions[:start], schedule)
        firmwares.append((fw, schedule, rec))
    rows = []
    for t in range(start, min(tick + 1, len(record.positions))):
        row = {"tick": t}
        for (fw, schedule, rec), (_, prefix, wanted, _) in zip(firmwares, sides):
            if t >= len(rec.positions):
                continue
            for host_input in schedule.at(t):
                apply_input(fw, host_input)
            fw.tick(int(rec.positions[t, 0]), int(rec.positions[t, 1]))
            row[prefix + "inputs"] = input_text(schedule.at(t)) or "-"
            row.update({prefix + k: v for k, v in capture_state(fw, wanted).items()})
        rows.append(row)
    return rows


def record_report(log, impl: str = "c", before: int = 50) -> DiffReport:
    """`rpl replay --diff` of an emulator log: every saved column bit for bit
    (0 ULP) and aaact.c's text against the record's values printed again;
    the first divergence with the firmware state of the `before` ticks
    before it."""
    log = Path(log)
    info, mode, record, logged_values, names, notes = _load(log)
    impl = "c" if impl == "both" else impl
    width = len(labfiles.SAVE_MODES[mode])
    n = info["records"]
    fw = replay_firmware(record, impl)
    saved = fw.table("TF_output")[: n * width].reshape(n, width).copy()
    columns, firsts = {}, []
    ticks = record.record_tick
    judged = np.ones(min(n, len(record.saved)), bool)
    for c, name in enumerate(labfiles.SAVE_MODES[mode]):
        a, b = record.saved[: len(judged), c], saved[: len(judged), c]
        stats = column_stats(a, b, judged, BITS)
        columns[name] = stats
        if stats.differing:
            r = int(np.flatnonzero(a.view(np.uint32) != b.view(np.uint32))[0])
            stage = "output" if name in OUTPUTS else "firmware variable"
            firsts.append(First(int(ticks[r]), r, name, stage, exact_text(a[r]), exact_text(b[r]), float(a[r]),
                                float(b[r]), record_time(r)))  # fmt: skip
    text_values = _text_values(labfiles.upload_text(mode, saved), len(names))
    for c, name in enumerate(names):
        a, b = logged_values[:, c], text_values[:, c] if len(text_values) else logged_values[:, c]
        bad = a != b
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            key = f"{name} (aaact.c text)"
            columns[key] = column_stats(a, b, np.ones(len(a), bool), TEXT, bad)
            if not firsts:
                firsts.append(First(int(ticks[r]) if r < len(ticks) else -1, r, name, "aaact.c text", g(a[r]),
                                    g(b[r]), float(a[r]), float(b[r]), record_time(r)))  # fmt: skip
    first = min(firsts, key=lambda f: (f.record, f.stage == "aaact.c text")) if firsts else None
    report = DiffReport(first, columns, notes=list(notes))
    if first is not None and first.tick >= 0 and before >= 0:
        extra = [c for c in labfiles.SAVE_MODES[mode] if c not in STATE_COLUMNS]
        report.before = record_window(record, impl, first.tick, before, extra)
    return report
