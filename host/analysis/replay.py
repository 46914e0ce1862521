"""`rpl replay LOG`: re-run the firmware on what drove a saved upload.

--check, for a log the emulator made (aaact.c + aaact.c.json + aaact.c.rec.npz):
restore the firmware snapshot of the record, apply every recorded host action
and table load at its tick, tick the firmware with every recorded resolver
count, then compare (1) the records it saves with the recorded float32
records, bit for bit, and (2) the aaact.c text they give with the file on
disk, value for value.  Any difference -- a firmware change, an edited or
corrupted file -- is reported per column (largest difference, first differing
record and the tick that saved it) and makes the exit status non-zero.

--lab, for a lab log with no record: nsklab.host.analysis.lab_replay.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nsklab.host.core.recording import InputSchedule, replay_inputs
from nsklab.host.core.session import make_firmware
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import RecordError, file_sha256, read_record, read_sidecar, record_name, sidecar_name


@dataclass
class ColumnDiff:
    column: str
    max_diff: float
    first_record: int
    first_tick: int


@dataclass
class CheckResult:
    implementation: str
    records: int
    ticks: int
    bits: list = field(default_factory=list)  # ColumnDiff of the float32 records
    text: list = field(default_factory=list)  # ColumnDiff of the aaact.c values
    notes: list = field(default_factory=list)  # files of the set that are not the sidecar's (a mixed set)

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
        raise ValueError(f"unknown implementation {impl!r}: c, reference or both") from None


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
            worst = float(np.nanmax(delta)) if np.isfinite(delta).any() else float("nan")
            tick = int(ticks[first]) if first < len(ticks) else -1
            diffs.append(ColumnDiff(name, worst, first, tick))
    return diffs


def _generation_names(log: Path, info: dict) -> tuple[Path, Path, str]:
    """(record, reference, suffix) of the upload set `log` belongs to: an
    earlier generation aaact.c.N has aaact.c.N.rec.npz and aaaref.c.N."""
    first = str(info.get("upload", log.name))
    suffix = log.name[len(first) :] if log.name.startswith(first) else ""
    return Path(record_name(log)), log.parent / (str(info.get("reference", "aaaref.c")) + suffix), first


def check(log, impl: str = "c") -> list[CheckResult]:
    """Replay an emulator log and compare; one result per implementation.

    The sidecar holds the sha256 of every file of its set: a record that is
    not the sidecar's is refused (RecordError); an aaact.c that is not the
    sidecar's (edited, or left from another upload: a mixed set) is compared
    all the same and reported as such, not as a firmware difference."""
    log = Path(log)
    info = read_sidecar(sidecar_name(log))
    mode = int(info["save_mode"])
    if mode not in labfiles.SAVE_MODES:
        raise RecordError(f"{sidecar_name(log)}: save mode {mode} is unknown (0-18)")
    record_path, reference_path, first = _generation_names(log, info)
    if not record_path.exists():
        raise RecordError(f"{record_path}: the record file is missing (it sits next to the upload)")
    if file_sha256(record_path) != info["record_sha256"]:
        raise RecordError(
            f"{record_path}: changed since the upload, or from another upload (its sha256 differs from the sidecar's)"
        )
    hashes = info.get("sha256", {})
    notes = []
    if first in hashes and (not log.exists() or file_sha256(log) != hashes[first]):
        notes.append(f"{log.name} is not the file this sidecar and record were written with (sha256 differs): "
                     "edited since the upload, or left from another upload (a mixed set)")  # fmt: skip
    reference_name = str(info.get("reference", "aaaref.c"))
    if reference_name in hashes and reference_path.exists() and file_sha256(reference_path) != hashes[reference_name]:
        notes.append(f"{reference_path.name} is not the reference table of this upload (sha256 differs)")
    record = read_record(record_path)
    logged = labfiles.read_upload(log, mode)
    names = labfiles.upload_columns(mode)
    logged_values = np.column_stack([logged[c] for c in names]) if len(logged["t"]) else np.zeros((0, len(names)))
    if len(logged_values) != info["records"]:
        why = "truncated, or from another upload" if notes else "truncated?"
        raise RecordError(f"{log}: {len(logged_values)} records, the sidecar says {info['records']} ({why})")
    width = len(labfiles.SAVE_MODES[mode])
    results = []
    for which in ("c", "reference") if impl == "both" else (impl,):
        fw = replay_firmware(record, which)
        n = info["records"]
        saved = fw.table("TF_output")[: n * width].reshape(n, width).copy()
        result = CheckResult(which, n, len(record.positions), notes=list(notes))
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
            continue
        status = 1
        verdict = "MIXED SET OR EDITED FILE" if r.mixed and not r.bits else "DIFFERS"
        lines.append(f"{log}: {r.implementation} firmware: {verdict} ({r.records} records over {r.ticks} ticks)")
        lines += [f"  {note}" for note in r.notes]
        for kind, diffs in (("saved float32 bits", r.bits), ("aaact.c values", r.text)):
            for d in diffs:
                lines.append(
                    f"  {kind}: column {d.column}: largest difference {d.max_diff:.6g}, "
                    f"first at record {d.first_record} (tick {d.first_tick})"
                )
    return "\n".join(lines), status
