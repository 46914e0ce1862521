"""`rpl diff A B`: two uploads compared, with the report of `rpl replay --diff`.

Two records (each aaact.c with its sidecar and record: the C against the
reference, two versions of the emulator, two arithmetics) are compared
tick by tick, in the tick's own order: the firmware state they start from,
then before each tick the host inputs (every write and table load), the
resolver counts the firmware got (after the sensor stage), the firmware
state control() left (every scalar, bit for bit), the outputs (u1, u2, and
what an actuator stage passed on); then the saved records.  The first
divergence is named at the first tick and stage where anything differs,
with A's and B's values, their float32 bits and ULP distance, and both
firmwares' state over the ticks before it.

Two texts (lab logs, or whenever a side has no record) are compared
column by column, value for value (the %g text's precision); the state
before a divergence comes from replaying A as a lab log, when it can be.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from nsklab.firmware import VARIABLES
from nsklab.host.analysis.divergence import STATE_COLUMNS, DiffReport, First, column_stats, exact_text, record_time
from nsklab.host.analysis.precision import BITS, EXACT, TEXT
from nsklab.host.analysis.replay import OUTPUTS, _make, record_window
from nsklab.host.core.recording import InputSchedule, apply_input, replay_inputs
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import (
    RecordError,
    check_record_kept,
    check_save_mode,
    file_sha256,
    read_record_and_sha256,
    read_sidecar,
    record_name,
    sidecar_name,
)
from nsklab.traj.cformat import g

SCALAR_NAMES = [v.name for v in VARIABLES if v.count == 1]
"""Scalar word n of a snapshot is SCALAR_NAMES[n] (scalars come first)."""
_KINDS = {v.name: v.kind for v in VARIABLES}


def _has_record(log: Path) -> bool:
    return Path(sidecar_name(log)).exists() and Path(record_name(log)).exists()


def diff_logs(a, b, impl: str | None = None, before: int = 50, mode: int | None = None) -> DiffReport:
    """A against B; `impl`: the firmware both are re-run on (default: each
    record's own, from its sidecar; c for texts); `mode`: the save mode of
    two texts without a sidecar or aaa.c (rpl diff --save-mode)."""
    a, b = Path(a), Path(b)
    for p in (a, b):
        if not p.exists():  # a dangling link or a loop of links said as what it is (the tenth probe: "no such file")
            why = "a symlink that leads nowhere (a loop, or a missing target)" if p.is_symlink() else "no such file"
            raise RecordError(f"{p}: {why}")
    if mode is not None and mode not in labfiles.SAVE_MODES:
        raise RecordError(f"--save-mode {mode}: no such save mode ({labfiles.SAVE_MODE_RANGE})")
    if _has_record(a) and _has_record(b):
        edited = [label for label, p in (("A", a), ("B", b)) if not _text_is_its_sidecars(p)]
        if not edited:
            if mode is not None:  # as rpl replay: the sidecars say the save modes, a second word is refused
                raise RecordError(f"--save-mode belongs to logs without a record: {a} and {b} are uploads whose "
                                  "sidecars say their save modes (leave it out)")  # fmt: skip
            report = diff_records(a, b, impl, before)
            for label, p in (("A", a), ("B", b)):  # a set without its table is no whole set: a mixed set, as replay
                table = _missing_table(p)
                if table is not None:
                    report.notes.insert(0, f"{label}'s set has lost its table {table} (the set is not whole): the "
                                           "records are compared, the table is not")  # fmt: skip
                    report.mixed = True
            return report
        report = diff_texts(a, b, impl or "c", before, mode)  # an edited text: the records cannot speak for it
        report.notes.insert(0, f"{' and '.join(edited)}'s aaact.c is not the text its sidecar was written with "
                               "(sha256 differs: edited, or left from another upload): the texts are compared, "
                               "value by value")  # fmt: skip
        report.mixed = True
        return report
    return diff_texts(a, b, impl or "c", before, mode)


def _missing_table(log: Path) -> str | None:
    """The name of the reference table the sidecar of `log` hashed, when it
    is not beside the log (the final probe: `rpl diff` said "no divergence"
    of such a set, where `rpl replay` calls it a mixed set); else None."""
    info = read_sidecar(sidecar_name(log))
    hashes = info.get("sha256") if isinstance(info.get("sha256"), dict) else {}
    first = str(info.get("upload", log.name))
    reference = info.get("reference")
    if not reference or reference not in hashes or not log.name.startswith(first):
        return None
    name = str(reference) + log.name[len(first) :]  # aaact.c.2's table is aaaref.c.2
    return None if os.path.isfile(log.parent / name) else name  # a dangling or looping link is no table either


def _text_is_its_sidecars(log: Path) -> bool:
    """Whether an upload's text is the one its sidecar hashed (a sidecar without the hash: yes)."""
    info = read_sidecar(sidecar_name(log))
    first = str(info.get("upload", log.name))  # the name it was uploaded as (aaact.c.2 was aaact.c), as replay reads it
    hashes = info.get("sha256") if isinstance(info.get("sha256"), dict) else {}
    if hashes and first not in hashes or not log.name.startswith(first):  # another upload's sidecar beside it
        return False
    want = hashes.get(first)
    if want is not None and file_sha256(log) != want:
        return False
    suffix = log.name[len(first) :]  # aaact.c.2's table is aaaref.c.2
    reference = str(info.get("reference", "")) + suffix if info.get("reference") else None
    if reference and info["reference"] in hashes and (log.parent / reference).is_file():
        # the set's table is its own; read beside the log, never through a link out of its folder
        return file_sha256(log.parent / reference, os.path.dirname(os.path.abspath(log))) == hashes[info["reference"]]
    return True


# -- two records ------------------------------------------------------------------------------------


def _record_of(log: Path, notes: list, label: str, edited: list | None = None):
    """(sidecar, record) of an upload; a record its sidecar did not hash is
    noted, and its label added to `edited` (a mixed set, as `rpl replay`
    says: the seventh probe's diff of a record copied from another upload
    said "no divergence", exit 0)."""
    info = read_sidecar(sidecar_name(log))
    check_record_kept(info, sidecar_name(log))
    path = Path(record_name(log))
    record, sha256 = read_record_and_sha256(path, os.path.dirname(os.path.abspath(log)))  # one open file for both
    if sha256 != info["record_sha256"]:
        notes.append(f"{label}'s record is not the one its sidecar was written with (sha256 differs: edited, or "
                     "another upload's): a mixed set")  # fmt: skip
        if edited is not None:
            edited.append(label)
    check_save_mode(record, info, sidecar_name(log))
    width, mode = len(labfiles.SAVE_MODES[info["save_mode"]]), info["save_mode"]
    if record.saved.ndim != 2 or (len(record.saved) and record.saved.shape[1] != width):
        held = record.saved.shape[1] if record.saved.ndim == 2 else "?"
        raise RecordError(f"{sidecar_name(log)}: save mode {mode} saves {width} values a record, but the record "
                          f"holds {held}: the sidecar is not this record's (edited?)")  # fmt: skip
    return info, record


def _word_value(words: np.ndarray, n: int):
    kind = _KINDS[SCALAR_NAMES[n]]
    w = np.uint32(words[n])
    if kind == "f":
        return float(w.view(np.float32))
    return int(w.view(np.int32)) if kind == "i" else int(w)


def _first_word(wa: np.ndarray, wb: np.ndarray) -> int | None:
    bad = np.flatnonzero(wa != wb)
    if not len(bad):
        return None
    inner = [n for n in bad if SCALAR_NAMES[n] not in OUTPUTS]  # a variable before an output: earlier in the tick
    return int(inner[0] if inner else bad[0])


def _value_first(tick, column, stage, va, vb, record=None) -> First:
    return First(tick, record, column, stage, exact_text(va), exact_text(vb), float(va), float(vb),
                 None if record is None else record_time(record))  # fmt: skip


def _input_divergence(t: int, ia: list, ib: list) -> First | None:
    for n in range(max(len(ia), len(ib))):
        x = ia[n] if n < len(ia) else None
        y = ib[n] if n < len(ib) else None
        if x is None or y is None:
            one = x if x is not None else y
            name = "tables" if one.rows is not None else one.name
            va = np.nan if x is None else (x.value if x.rows is None else len(x.rows))
            vb = np.nan if y is None else (y.value if y.rows is None else len(y.rows))
            return _value_first(t, name, "host input", va, vb)
        if (x.rows is None) != (y.rows is None) or (x.rows is None and x.name != y.name):
            return First(t, None, x.name or "tables", "host input", x.name or "tables", y.name or "tables",
                         np.nan, np.nan)  # fmt: skip
        if x.rows is None:
            fa, fb = np.float32(x.value), np.float32(y.value)
            if fa.view(np.uint32) != fb.view(np.uint32) or float(x.value) != float(y.value):
                return _value_first(t, x.name, "host input", x.value, y.value)
        elif x.rows.shape != y.rows.shape or (x.rows.view(np.uint32) != y.rows.view(np.uint32)).any():
            if x.rows.shape != y.rows.shape:
                return _value_first(t, "tables", "host input", len(x.rows), len(y.rows))
            r, c = np.argwhere(x.rows.view(np.uint32) != y.rows.view(np.uint32))[0]
            name = ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")[c] + f"[{r}]"
            return _value_first(t, name, "host input", x.rows[r, c], y.rows[r, c])
    return None


def _first_data_difference(ra, rb, sa: InputSchedule, sb: InputSchedule, ticks: int) -> int:
    """The first tick below `ticks` where two records' own data differ --
    a host input, the resolver counts, a tick that ran no control(), the
    applied D/A words -- else `ticks`."""
    first = [ticks]
    counts = np.flatnonzero((ra.positions[:ticks] != rb.positions[:ticks]).any(axis=1))
    if len(counts):
        first.append(int(counts[0]))
    for t in sorted(set(sa.input_ticks()) | set(sb.input_ticks())):
        if t >= min(first):
            break
        if _input_divergence(t, sa.at(t), sb.at(t)) is not None:
            first.append(t)
            break
    first.extend(t for t in sa.skipped ^ sb.skipped if t < ticks)
    if ra.applied is not None and rb.applied is not None:
        words = np.flatnonzero((ra.applied[:ticks] != rb.applied[:ticks]).any(axis=1))
        if len(words):
            first.append(int(words[0]))
    return min(first)


def _tick_divergence(ra, rb, impl_a: str, impl_b: str) -> tuple[First | None, list]:
    """The first tick and stage where two records differ (see the module docstring)."""
    notes = []
    fa, fb = _make(impl_a), _make(impl_b)
    fa.restore(ra.snapshot)
    fb.restore(rb.snapshot)
    wa = np.frombuffer(fa.scalar_bytes(), np.uint32)
    wb = np.frombuffer(fb.scalar_bytes(), np.uint32)
    n = _first_word(wa, wb)
    if n is not None:
        return _value_first(0, SCALAR_NAMES[n], "initial state", _word_value(wa, n), _word_value(wb, n)), notes
    if ra.snapshot != rb.snapshot:
        ta = np.frombuffer(ra.snapshot, np.uint32)
        tb = np.frombuffer(rb.snapshot, np.uint32)
        word = int(np.flatnonzero(ta != tb)[0])
        var = next(v for v in VARIABLES if v.offset <= word < v.offset + v.count)
        va, vb = ta[word : word + 1].view(np.float32)[0], tb[word : word + 1].view(np.float32)[0]
        return _value_first(0, f"{var.name}[{word - var.offset}]", "initial state", va, vb), notes
    sa, sb = InputSchedule.of(ra), InputSchedule.of(rb)
    pa, pb = ra.positions, rb.positions
    ticks = min(len(pa), len(pb))
    if len(pa) != len(pb):
        notes.append(f"A has {len(pa)} ticks, B {len(pb)}: compared over the first {ticks}")
    applied = ra.applied is not None or rb.applied is not None  # a side without one gave the plant its firmware's u
    skip_a, skip_b = sa.skipped, sb.skipped
    start = 0
    if impl_a == impl_b and (ra.applied is None) == (rb.applied is None):
        # one firmware from one snapshot on the same inputs and counts is in the same state (it is deterministic):
        # the first tick can differ only where the records' own data first do; both firmwares are brought there at
        # a replay's speed instead of being compared word by word on every tick (minutes for 10^7 ticks)
        start = _first_data_difference(ra, rb, sa, sb, ticks)
        if start == ticks:
            return None, notes
        replay_inputs(fa, pa[:start], sa)
        fb.restore(fa.snapshot())  # the same data up to `start`: B's firmware is A's there (one replay, not two)
    for t in range(start, ticks):
        ia, ib = sa.at(t), sb.at(t)
        first = _input_divergence(t, ia, ib)
        if first is not None:
            return first, notes
        for h in ia:
            apply_input(fa, h)
        for h in ib:
            apply_input(fb, h)
        if pa[t, 0] != pb[t, 0] or pa[t, 1] != pb[t, 1]:
            c = 0 if pa[t, 0] != pb[t, 0] else 1
            return _value_first(t, f"pos{c + 1}", "sensor stage", int(pa[t, c]), int(pb[t, c])), notes
        if (t in skip_a) != (t in skip_b):  # a dsp:overrun: one side's control() did not run on this tick
            return _value_first(t, "control() ran", "dsp tick (overrun)", int(t not in skip_a),
                                int(t not in skip_b)), notes  # fmt: skip
        if t not in skip_a:
            fa.tick(int(pa[t, 0]), int(pa[t, 1]))
        if t not in skip_b:
            fb.tick(int(pb[t, 0]), int(pb[t, 1]))
        wa = np.frombuffer(fa.scalar_bytes(), np.uint32)
        wb = np.frombuffer(fb.scalar_bytes(), np.uint32)
        n = _first_word(wa, wb)
        if n is not None:
            name = SCALAR_NAMES[n]
            stage = "output" if name in OUTPUTS else "firmware variable"
            return _value_first(t, name, stage, _word_value(wa, n), _word_value(wb, n)), notes
        if applied:  # the D/A words the plant got: after an actuator stage (a D/A fault), else the firmware's u
            ua = ra.applied[t] if ra.applied is not None else (fa["u1"], fa["u2"])
            ub = rb.applied[t] if rb.applied is not None else (fb["u1"], fb["u2"])
            if ua[0] != ub[0] or ua[1] != ub[1]:
                c = 0 if ua[0] != ub[0] else 1
                return _value_first(t, f"applied u{c + 1}", "actuator stage (D/A)", int(ua[c]), int(ub[c])), notes
    return None, notes


def _implementation(info: dict) -> str:
    impl = info.get("firmware", {}).get("implementation", "c") if isinstance(info.get("firmware"), dict) else "c"
    return impl if impl in ("c", "reference") else "c"


def diff_records(a: Path, b: Path, impl: str | None = None, before: int = 50) -> DiffReport:
    notes: list = []
    edited: list = []
    ia, ra = _record_of(a, notes, "A", edited)
    ib, rb = _record_of(b, notes, "B", edited)
    impl_a, impl_b = impl or _implementation(ia), impl or _implementation(ib)
    if impl_a != impl_b:
        notes.append(f"A re-run on the {impl_a} firmware, B on the {impl_b} (each record's own)")
    report = _compare(ra, rb, int(ia["save_mode"]), int(ib["save_mode"]), impl_a, impl_b, before, notes)
    if report.first is not None:
        for label, info in (("A", ia), ("B", ib)):
            active = _faults_by(info, report.first.tick)
            if active:
                notes.append(f"{label}'s faults begun by tick {report.first.tick}: {', '.join(active)} (a motor "
                             "or arm fault shows in a record where it reaches the resolvers)")  # fmt: skip
    report.mixed = report.mixed or bool(edited)
    return report


def _faults_by(info: dict, tick: int) -> list[str]:
    """The faults of a run (its sidecar's experiment) that had begun by `tick`."""
    experiment, windows = info.get("experiment"), info.get("windows")
    if not isinstance(experiment, dict) or not isinstance(windows, dict) or "saved" not in windows:
        return []
    from nsklab.host.core.faults import parse_fault

    out = []
    for text in experiment.get("faults", []) or []:
        try:
            first, _ = parse_fault(str(text)).window(int(windows["saved"][0]), 2**62)
        except (ValueError, TypeError, IndexError):
            continue
        if first <= tick:
            out.append(f"{text} (from tick {first})")
    return out


def diff_implementations(log, before: int = 50) -> DiffReport:
    """`rpl replay --diff --impl both`: one record re-run on the C firmware
    (A) and on the Python reference (B), compared tick by tick."""
    log = Path(log)
    notes: list = []
    info, record = _record_of(log, notes, "the log")
    if notes:
        raise RecordError(f"{record_name(log)}: changed since the upload (its sha256 differs from the sidecar's)")
    from nsklab.host.analysis.replay import replay_firmware

    mode = int(info["save_mode"])
    width = len(labfiles.SAVE_MODES[mode])
    n = len(record.saved)
    sides = [replay_firmware(record, which).table("TF_output")[: n * width].reshape(n, width).copy()
             for which in ("c", "reference")]  # fmt: skip
    ra = _replayed(record, sides[0])
    rb = _replayed(record, sides[1])
    return _compare(ra, rb, mode, mode, "c", "reference", before, ["A: the C firmware, B: the Python reference"])


def _replayed(record, saved):
    from dataclasses import replace

    return replace(record, saved=saved)


def _saved_divergence(ra, rb, n: int, mode: int) -> First:
    """The first saved record (and its first column) where A and B differ, bit for bit."""
    bad = ra.saved[:n].view(np.uint32) != rb.saved[:n].view(np.uint32)
    record = int(np.flatnonzero(bad.any(axis=1))[0])
    c = int(np.flatnonzero(bad[record])[0])
    tick = int(ra.record_tick[record]) if record < len(ra.record_tick) else -1
    return _value_first(tick, labfiles.SAVE_MODES[mode][c], "saved record", ra.saved[record, c], rb.saved[record, c],
                        record=record)  # fmt: skip


def _compare(ra, rb, mode_a, mode_b, impl_a, impl_b, before, notes) -> DiffReport:
    columns, n = {}, 0
    if mode_a != mode_b:
        notes.append(f"A saved in mode {mode_a}, B in mode {mode_b}: their records are not compared")
    else:
        n = min(len(ra.saved), len(rb.saved))
        if len(ra.saved) != len(rb.saved):
            notes.append(f"A saved {len(ra.saved)} records, B {len(rb.saved)}: compared over the first {n}")
        judged = np.ones(n, bool)
        for c, name in enumerate(labfiles.SAVE_MODES[mode_a]):
            columns[name] = column_stats(ra.saved[:n, c], rb.saved[:n, c], judged, BITS)
    first, more = _tick_divergence(ra, rb, impl_a, impl_b)
    notes += more
    saved_only = first is None and mode_a == mode_b and any(c.differing for c in columns.values())
    if saved_only:  # the ticks both hold agree, what was saved does not (saved past the common ticks)
        first = _saved_divergence(ra, rb, n, mode_a)
        notes.append(f"the {min(len(ra.positions), len(rb.positions))} ticks both records hold agree; the saved "
                     f"records differ from record {first.record} (saved at A's tick {first.tick})")  # fmt: skip
    if first is not None:
        # the first saved record that differs, when the divergence reaches one
        differing = [int(np.flatnonzero(ra.saved[:n, c].view(np.uint32) != rb.saved[:n, c].view(np.uint32))[0])
                     for c in range(ra.saved.shape[1]) if mode_a == mode_b and columns[
                         labfiles.SAVE_MODES[mode_a][c]].differing]  # fmt: skip
        first.record = min(differing) if differing else None
        first.time = None if first.record is None else record_time(first.record)
        if first.record is None:
            notes.append("no saved record differs: the divergence does not reach what was saved")
    report = DiffReport(first, columns, notes=notes)
    if first is not None and before >= 0 and not saved_only:
        named = [first.column] if first.column in SCALAR_NAMES else []
        extra = named + [c for c in labfiles.SAVE_MODES[mode_a] if c not in STATE_COLUMNS and c not in named]
        report.before = record_window(ra, impl_a, first.tick, before, extra, other=rb, other_names=named,
                                      other_impl=impl_b)  # fmt: skip
    return report


# -- two texts --------------------------------------------------------------------------------------


def _mode_of_text(log: Path, given: int | None = None) -> int:
    if given is not None:
        if given not in labfiles.SAVE_MODES:
            raise RecordError(f"--save-mode {given}: no such save mode ({labfiles.SAVE_MODE_RANGE})")
        return given
    if Path(sidecar_name(log)).exists():
        return int(read_sidecar(sidecar_name(log))["save_mode"])
    from nsklab.host.analysis.lab_replay import _mode_of

    text = labfiles._read(log)
    first = next((line.split() for line in text.splitlines() if line.split()), None)
    if first is None:
        raise RecordError(f"{log}: empty: no record to compare")
    folder = log.parent
    experiment = labfiles.read_experiment(folder / "aaa.c", folder) if (folder / "aaa.c").exists() else None
    return _mode_of(log, len(first), None, experiment)[0]


def _one_ends(ta, tb, n: int) -> First:
    """The first divergence of two texts whose first `n` records agree and
    one of which ends there: record n, held by one log only (NaN for the
    other)."""
    shown = [(g(t[n]), float(t[n])) if len(t) > n else (f"(ends: {len(t)} records)", float("nan")) for t in (ta, tb)]
    return First(n, n, "records", "aaact.c text: one log ends", shown[0][0], shown[1][0], shown[0][1], shown[1][1],
                 record_time(n))  # fmt: skip


def diff_texts(a: Path, b: Path, impl: str = "c", before: int = 50, given: int | None = None) -> DiffReport:
    mode = _mode_of_text(a, given)
    mode_b = _mode_of_text(b, given)
    if mode != mode_b:
        raise RecordError(f"{a} is save mode {mode}, {b} save mode {mode_b}: their columns are not the same")
    ca, cb = labfiles.read_upload(a, mode), labfiles.read_upload(b, mode)
    names = labfiles.upload_columns(mode)
    n = min(len(ca["t"]), len(cb["t"]))
    without = [label for label, p in (("A", a), ("B", b)) if not _has_record(p)]
    why = f"{' and '.join(without)} {'has' if len(without) == 1 else 'have'} no record" if without else \
        "a text differs from its record"  # fmt: skip
    notes = [f"compared as aaact.c text, value for value ({why})"]
    if len(ca["t"]) != len(cb["t"]):
        notes.append(f"A has {len(ca['t'])} records, B {len(cb['t'])}: compared over the first {n}")
    columns, firsts = {}, []
    judged = np.ones(n, bool)
    for name in names:
        x, y = ca[name][:n], cb[name][:n]
        bad = x != y
        cls = EXACT if name in ("t", "u1", "u2") else TEXT
        columns[name] = column_stats(x.astype(np.float32), y.astype(np.float32), judged, cls, bad)
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            firsts.append(First(r, r, name, "aaact.c text", g(x[r]), g(y[r]), float(x[r]), float(y[r]),
                                record_time(r)))  # fmt: skip
    first = min(firsts, key=lambda f: (f.record, names.index(f.column))) if firsts else None
    if first is None and len(ca["t"]) != len(cb["t"]):  # the common records agree, one log goes on: a difference
        first = _one_ends(ca["t"], cb["t"], n)  # (the eighth probe: a 1-cycle log against a 2-cycle one, a cut log
        # and test()'s empty aaact.c against a whole one were "no divergence", exit 0)
    report = DiffReport(first, columns, notes=notes)
    if first is not None and before >= 0 and first.column != "records":
        from nsklab.host.analysis.lab_replay import check_lab, lab_state_window

        try:
            result = check_lab(a, mode=mode, impl=impl)
        except ValueError as exc:
            report.notes.append(f"no firmware state before it: A cannot be replayed as a lab log ({exc})")
        else:
            if result.setup is None:
                report.notes.append("no firmware state before it: A's save mode logs no errors to rebuild from")
            else:
                extra = [c for c in labfiles.SAVE_MODES[mode] if c not in STATE_COLUMNS]
                report.before = lab_state_window(result, first.tick, before, extra)
                report.notes.append("the state before it is A's, replayed as a lab log")
    return report
