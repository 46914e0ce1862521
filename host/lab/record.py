"""Session records and the upload's sidecar.

record (``aaact.c.rec.npz``, numpy's compressed archive)
    ``snapshot``  the firmware's whole state (bytes) when recording started;
    ``positions`` (n, 2) int32 resolver counts of every tick since;
    ``action_tick``, ``action_name``, ``action_value``, ``action_source``:
    every host action with the tick (counted from the snapshot) before which
    it was applied; ``saved`` the float32 records the upload wrote, bit for
    bit; ``record_tick`` the tick at which each of them was saved.
    Replaying (nsklab.host.analysis.replay) restores the snapshot and re-runs the firmware on
    these inputs: no plant is needed, the positions are what the resolvers gave.

sidecar (``aaact.c.json``)
    What the lab file cannot say: save mode, named columns with units and
    scale, controllers, trajectory, gains, plant, firmware implementation and
    build, emulator version, the record's file name and its sha256.  The lab
    format of aaact.c itself is never changed.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from dataclasses import dataclass
from importlib import metadata

import numpy as np

from nsklab.firmware import PTS, SAVE_LAYOUTS, InputError
from nsklab.host.core.recording import Recorder
from nsklab.traj import safefile
from nsklab.traj.atomic import write_bytes, write_text

SIDECAR_BYTES, SIDECAR_DEPTH = safefile.MIB, 16  # a few kB: the run's description, the set's hashes
RECORD_BYTES = safefile.GIB  # compressed; a day of shell ticks is about 0.7 GB unpacked
RECORD_UNPACKED_BYTES = 4 * safefile.GIB  # the arrays, unpacked: refused before any is read (a zip bomb)
SET_FILE_BYTES = RECORD_BYTES  # any file of an upload set, hashed


def emulator_version() -> str:
    try:
        return metadata.version("nsk-servo-lab")
    except metadata.PackageNotFoundError:
        return "unknown"


def record_name(upload_path) -> str:
    return os.fspath(upload_path) + ".rec.npz"


def sidecar_name(upload_path) -> str:
    return os.fspath(upload_path) + ".json"


def write_record(path, recorder: Recorder, saved: np.ndarray) -> str:
    """Write the record atomically; returns its sha256."""
    data = record_bytes(recorder, saved)
    write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def record_bytes(recorder: Recorder, saved: np.ndarray, save_mode: int | None = None) -> bytes:
    """The record file's bytes (numpy's compressed archive); with
    `save_mode`, the record keeps it too (a sidecar edited to another mode of
    the same width is then caught)."""
    buffer = io.BytesIO()
    n = len(saved)
    ticks = np.array([recorder.record_ticks.get(r, -1) for r in range(n)], dtype=np.int64)
    loads = recorder.table_loads
    np.savez_compressed(
        buffer,
        snapshot=np.frombuffer(recorder.snapshot, dtype=np.uint8),
        start_tick=np.int64(recorder.start_tick),
        positions=recorder.positions_array(),
        action_tick=np.array([a[0] for a in recorder.actions], dtype=np.int64),
        action_name=np.array([a[1] for a in recorder.actions], dtype="U32"),
        action_value=np.array([a[2] for a in recorder.actions], dtype=np.float64),
        action_source=np.array([a[3] for a in recorder.actions], dtype="U8"),
        saved=np.ascontiguousarray(saved, dtype=np.float32),
        record_tick=ticks,
        table_tick=np.array([t for t, _ in loads], dtype=np.int64),
        table_rows=np.array([len(r) for _, r in loads], dtype=np.int64),
        tables=np.concatenate([r for _, r in loads]) if loads else np.zeros((0, 6), np.float32),
        **({} if recorder.applied is None else {"applied": recorder.applied.as_array()}),
        **({"skipped": np.array(recorder.skipped, dtype=np.int64)} if recorder.skipped else {}),
        **({} if save_mode is None else {"save_mode": np.int64(save_mode)}),
    )
    return buffer.getvalue()


@dataclass
class Record:
    snapshot: bytes
    positions: np.ndarray
    actions: list  # (tick, name, value, source)
    table_loads: list  # (tick, rows)
    saved: np.ndarray
    record_tick: np.ndarray
    applied: np.ndarray | None = None  # D/A counts after an actuator stage, if one ran
    skipped: tuple = ()  # ticks whose control() did not run (a dsp:overrun fault)
    save_mode: int | None = None  # the upload's save mode, as the record itself keeps it (None: an older record)


class RecordError(InputError):
    """A record or sidecar that cannot be used; the message says which and why."""


def read_record(path, folder=None) -> Record:
    """The record at `path`, checked: every array of the right kind and
    shape, every action a firmware scalar with a value it can hold.  Any
    other file raises RecordError with one line (a zip that is not one, a
    truncated or altered archive, a record of another build)."""
    return _read_record(path, folder)[0]


class RecordChanged(RecordError):
    """The record is not the one a sidecar hashed (its sha256 differs)."""


def read_hashed_record(path, sha256: str, folder=None) -> Record:
    """read_record of the record whose sha256 its sidecar gives: the bytes
    hashed are the bytes read, through one open file (the seventh probe: a
    record swapped between a separate hash check and the read was replayed
    as the sidecar's, and said DIFFERS).  RecordChanged when the file is
    another, before it is parsed."""
    return _read_record(path, folder, sha256)[0]


def read_record_and_sha256(path, folder=None) -> tuple[Record, str]:
    """(read_record, the sha256 of the very bytes it read): for a caller
    that notes a record its sidecar did not hash rather than refusing it."""
    return _read_record(path, folder)


def _read_record(path, folder=None, sha256: str | None = None) -> tuple[Record, str]:
    if folder is None:  # a record is a companion: read beside its upload, never through a link out of its folder
        folder = os.path.dirname(os.path.abspath(path))
    try:
        fd = safefile.open_regular(path, folder)
    except safefile.LabFileError as exc:
        if not os.path.lexists(path):
            raise RecordError(f"{path}: the record file is missing (it sits next to the upload)") from None
        raise RecordError(str(exc)) from None
    try:
        with os.fdopen(fd, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > RECORD_BYTES:
                raise RecordError(f"{path}: {size} bytes, larger than a record ({RECORD_BYTES} bytes at most)")
            digest = _sha256_of_open(f, path)
            if sha256 is not None and digest != sha256:
                raise RecordChanged(f"{path}: changed since the upload, or from another upload (its sha256 differs "
                                    "from the sidecar's)")  # fmt: skip
            f.seek(0)
            if zipfile.is_zipfile(f):
                unpacked = sum(i.file_size for i in zipfile.ZipFile(f).infolist())
                if unpacked > RECORD_UNPACKED_BYTES:
                    raise RecordError(f"{path}: its arrays unpack to {unpacked} bytes, more than a record holds "
                                      f"({RECORD_UNPACKED_BYTES}); not read")  # fmt: skip
                _check_headers(zipfile.ZipFile(f), path)
            f.seek(0)
            with np.load(f, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files}
    except RecordError:
        raise
    except Exception as exc:  # BadZipFile, zlib.error, EOFError, ValueError, OSError: all "not a record"
        raise RecordError(f"{path}: not a readable record ({type(exc).__name__}: {_first_line(exc)})") from None
    try:
        return _record_of(arrays), digest
    except (KeyError, ValueError, TypeError) as exc:
        raise RecordError(f"{path}: not a readable record ({_first_line(exc)})") from None


def _sha256_of_open(f, path) -> str:
    """The sha256 of the open file `f` from its start, at most RECORD_BYTES."""
    digest, total = hashlib.sha256(), 0
    while piece := f.read(safefile.MIB):
        total += len(piece)
        if total > RECORD_BYTES:  # grown since its fstat
            raise RecordError(f"{path}: larger than a record ({RECORD_BYTES} bytes at most)")
        digest.update(piece)
    return digest.hexdigest()


def _check_headers(archive: zipfile.ZipFile, path) -> None:
    """Each array's header, read before any array is: plain numbers (no
    Python objects), and no more bytes than its member holds -- a header
    that claims a larger shape would have numpy allocate it (a 3 MB file
    asking for 11 GiB)."""
    for info in archive.infolist():
        if not info.filename.endswith(".npy"):
            raise RecordError(f"{path}: not a readable record (its member {info.filename!r} is no array: a record "
                              "holds .npy arrays only)")  # fmt: skip
        name = info.filename[:-4]
        with archive.open(info) as member:
            try:
                version = np.lib.format.read_magic(member)
            except ValueError:  # numpy: "EOF: reading magic string" or "the magic string is not correct"
                raise RecordError(f"{path}: not a readable record ({name!r} is no array: it does not start as "
                                  "a .npy file does)") from None  # fmt: skip
            if version not in ((1, 0), (2, 0)):
                raise RecordError(f"{path}: not a readable record ({name!r}: an array header of version {version})")
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            try:
                shape, _, dtype = read(member)
            except ValueError:
                raise RecordError(f"{path}: not a readable record ({name!r}: its array header cannot be read)") \
                    from None  # fmt: skip
        if dtype.hasobject:
            raise RecordError(f"{path}: not a readable record ({name!r} holds Python objects, not numbers)")
        if any(not isinstance(d, int) or d < 0 for d in shape):
            raise RecordError(f"{path}: not a readable record ({name!r} claims shape {shape}: an array's sizes are "
                              "whole numbers >= 0)")  # fmt: skip
        claimed = math.prod(shape) * dtype.itemsize
        if claimed > info.file_size:
            raise RecordError(f"{path}: not a readable record ({name!r} claims shape {shape}, {claimed} bytes, "
                              f"but holds {info.file_size}); not read")  # fmt: skip


def _first_line(exc: Exception) -> str:
    text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    return (str(text).splitlines() or [""])[0]


def _record_of(z: dict) -> Record:
    from nsklab.firmware import VARIABLES
    from nsklab.firmware._common import checked_value

    def need(name, kind, ndim, width=None):
        if name not in z:
            raise KeyError(f"it has no {name!r}")
        a = z[name]
        if a.dtype.kind not in kind or a.ndim != ndim or (width is not None and a.shape[1] != width):
            raise InputError(f"{name!r} has dtype {a.dtype} and shape {a.shape}")
        return a

    positions = need("positions", "i", 2, 2).astype(np.int32)
    ticks, names = need("action_tick", "i", 1), need("action_name", "U", 1)
    values, sources = need("action_value", "f", 1), need("action_source", "U", 1)
    if not len(ticks) == len(names) == len(values) == len(sources):
        raise InputError("its action arrays differ in length")
    scalars = {v.name: v for v in VARIABLES if v.count == 1}
    for name, value in zip(names.tolist(), values.tolist()):
        if name not in scalars:
            raise InputError(f"an action writes {name!r}, which is no firmware scalar")
        checked_value(scalars[name], value)
    if len(ticks) and (ticks.min() < 0 or ticks.max() > len(positions)):
        raise InputError("an action's tick lies outside the record")
    table_ticks, table_rows = need("table_tick", "i", 1), need("table_rows", "i", 1)
    tables = need("tables", "f", 2, 6).astype(np.float32)
    if len(table_ticks) != len(table_rows) or (table_rows < 1).any() or table_rows.sum() != len(tables):
        raise InputError("its table loads do not add up")
    loads, at = [], 0
    for tick, n in zip(table_ticks.tolist(), table_rows.tolist()):
        loads.append((tick, tables[at : at + n]))
        at += n
    snapshot = need("snapshot", "u", 1)
    from nsklab.firmware.reference import _WORDS

    if snapshot.nbytes != 4 * _WORDS:
        raise InputError(f"its firmware snapshot is {snapshot.nbytes} bytes, not this firmware's {4 * _WORDS}")
    saved = need("saved", "f", 2).astype(np.float32)
    record_tick = need("record_tick", "i", 1)
    if len(record_tick) != len(saved):
        raise InputError("its saved records and their ticks differ in number")
    applied = need("applied", "i", 2, 2).astype(np.int32) if "applied" in z else None
    skipped = tuple(need("skipped", "i", 1).tolist()) if "skipped" in z else ()
    if skipped and (min(skipped) < 0 or max(skipped) >= len(positions)):
        raise InputError("a skipped tick lies outside the record")
    actions = list(zip(ticks.tolist(), names.tolist(), values.tolist(), sources.tolist()))
    save_mode = int(need("save_mode", "i", 0)) if "save_mode" in z else None
    return Record(snapshot.tobytes(), positions, actions, loads, saved, record_tick, applied, skipped, save_mode)


def check_record_kept(info: dict, sidecar) -> None:
    """A RecordError when the upload of this sidecar has no record (it could
    not be kept: a full temporary folder in a long session)."""
    if info.get("record_sha256") is None:
        why = info.get("record_lost", "it has none")
        raise RecordError(f"{sidecar}: {why} (the record could not be kept when it was uploaded); rpl replay --lab "
                          "checks the log as the lab wrote it")  # fmt: skip


def check_save_mode(record: Record, info: dict, sidecar) -> None:
    """The sidecar's save mode is the one the record keeps (when it keeps one)."""
    if record.save_mode is not None and record.save_mode != info["save_mode"]:
        raise RecordError(f"{sidecar}: save mode {info['save_mode']}, but the record was saved in mode "
                          f"{record.save_mode}: the sidecar was edited, or is another upload's")  # fmt: skip


def write_sidecar(path, info: dict) -> None:
    write_text(path, json.dumps(info, indent=2, sort_keys=True) + "\n")


_SIDECAR_TYPES = {"save_mode": int, "columns": list, "records": int, "record_file": str, "record_sha256": str}
_OPTIONAL_TYPES = {"upload": str, "reference": str, "sha256": dict, "points": (int, type(None))}


def read_sidecar(path) -> dict:
    """The sidecar at `path`, checked: a regular file of at most
    SIDECAR_BYTES, a JSON object with the keys a replay needs, each of its
    type, its file names (record, upload, reference) names beside it;
    anything else is a RecordError (one line)."""
    if not os.path.lexists(path):
        raise RecordError(f"{path}: no sidecar (an emulator upload writes one; for a lab log use --lab)") from None
    try:
        info = safefile.read_json(path, SIDECAR_BYTES, SIDECAR_DEPTH, os.path.dirname(os.path.abspath(path)),
                                  "a sidecar")  # fmt: skip
    except safefile.LabFileError as exc:
        raise RecordError(f"{exc} (the sidecar)") from None
    if not isinstance(info, dict):
        raise RecordError(f"{path}: the sidecar is not a JSON object")
    if "generator" in info and "save_mode" not in info:  # rpl traj's note: the file beside it is a trajectory
        log = os.fspath(path)[: -len(".json")] if os.fspath(path).endswith(".json") else os.fspath(path)
        raise RecordError(f"{log}: is a trajectory ({path} is its note, written by rpl traj), not an upload: give "
                          "an upload's log (aaact.c), or a lab log with --lab")  # fmt: skip
    lost = info.get("record_sha256", "") is None and isinstance(info.get("record_lost"), str)
    for key, kind in _SIDECAR_TYPES.items():
        if key == "record_sha256" and lost:  # an upload whose record could not be kept: its lab files are whole
            continue
        if key not in info:
            raise RecordError(f"{path}: the sidecar lacks '{key}'")
        if not isinstance(info[key], kind) or isinstance(info[key], bool):
            words = {int: "a whole number", list: "a list", str: "a text"}[kind]
            raise RecordError(f"{path}: the sidecar's '{key}' is not {words} (it is {json.dumps(info[key])[:40]})")
    for key, kind in _OPTIONAL_TYPES.items():
        if key in info and (not isinstance(info[key], kind) or isinstance(info[key], bool)):
            raise RecordError(f"{path}: the sidecar's '{key}' has the wrong type")
    if info["records"] < 0 or not all(isinstance(v, str) for v in info.get("sha256", {}).values()):
        raise RecordError(f"{path}: the sidecar's record count or hashes are malformed")
    if info["save_mode"] not in SAVE_LAYOUTS:  # every reader of the set (replay, diff, plot) relies on it
        raise RecordError(f"{path}: save mode {info['save_mode']} is unknown ({min(SAVE_LAYOUTS)}-"
                          f"{max(SAVE_LAYOUTS)})")  # fmt: skip
    if info.get("points") is not None and not 0 <= info["points"] <= PTS:
        raise RecordError(f"{path}: the sidecar's points {info['points']} is beyond the firmware's 0-{PTS} rows")
    for key in ("record_file", "upload", "reference"):
        name = info.get(key, "-")
        if os.path.basename(name) != name or name in ("", ".", ".."):
            raise RecordError(f"{path}: the sidecar's {key} {name!r} must be a file name beside it")
    return info


def file_sha256(path, folder=None) -> str:
    """The sha256 of a file of an upload set: a regular file (in `folder`
    when given), read in pieces, at most SET_FILE_BYTES."""
    try:
        return safefile.sha256_of(path, SET_FILE_BYTES, folder, "a file of an upload set")
    except safefile.LabFileError as exc:
        raise RecordError(str(exc)) from None
