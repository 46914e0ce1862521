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
import os
from array import array
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from nsklab.host.core.recording import Recorder
from nsklab.traj.atomic import write_bytes, write_text


def emulator_version() -> str:
    try:
        return metadata.version("nsk-servo-lab")
    except metadata.PackageNotFoundError:
        return "unknown"


def record_name(upload_path) -> str:
    return os.fspath(upload_path) + ".rec.npz"


def sidecar_name(upload_path) -> str:
    return os.fspath(upload_path) + ".json"


def _pairs(counts: array) -> np.ndarray:
    return np.frombuffer(counts.tobytes(), dtype=np.int32).reshape(-1, 2)


def write_record(path, recorder: Recorder, saved: np.ndarray) -> str:
    """Write the record atomically; returns its sha256."""
    buffer = io.BytesIO()
    n = len(saved)
    ticks = np.array([recorder.record_ticks.get(r, -1) for r in range(n)], dtype=np.int64)
    loads = recorder.table_loads
    np.savez_compressed(
        buffer,
        snapshot=np.frombuffer(recorder.snapshot, dtype=np.uint8),
        start_tick=np.int64(recorder.start_tick),
        positions=_pairs(recorder.positions),
        action_tick=np.array([a[0] for a in recorder.actions], dtype=np.int64),
        action_name=np.array([a[1] for a in recorder.actions], dtype="U32"),
        action_value=np.array([a[2] for a in recorder.actions], dtype=np.float64),
        action_source=np.array([a[3] for a in recorder.actions], dtype="U8"),
        saved=np.ascontiguousarray(saved, dtype=np.float32),
        record_tick=ticks,
        table_tick=np.array([t for t, _ in loads], dtype=np.int64),
        table_rows=np.array([len(r) for _, r in loads], dtype=np.int64),
        tables=np.concatenate([r for _, r in loads]) if loads else np.zeros((0, 6), np.float32),
        **({} if recorder.applied is None else {"applied": _pairs(recorder.applied)}),
    )
    data = buffer.getvalue()
    write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


@dataclass
class Record:
    snapshot: bytes
    positions: np.ndarray
    actions: list  # (tick, name, value, source)
    table_loads: list  # (tick, rows)
    saved: np.ndarray
    record_tick: np.ndarray
    applied: np.ndarray | None = None  # D/A counts after an actuator stage, if one ran


class RecordError(ValueError):
    """A record or sidecar that cannot be used; the message says which and why."""


def read_record(path) -> Record:
    try:
        with np.load(path, allow_pickle=False) as z:
            actions = list(
                zip(
                    z["action_tick"].tolist(),
                    z["action_name"].tolist(),
                    z["action_value"].tolist(),
                    z["action_source"].tolist(),
                )  # fmt: skip
            )
            loads, at = [], 0
            for tick, n in zip(z["table_tick"].tolist(), z["table_rows"].tolist()):
                loads.append((tick, z["tables"][at : at + n]))
                at += n
            applied = z["applied"] if "applied" in z.files else None
            return Record(
                z["snapshot"].tobytes(), z["positions"], actions, loads, z["saved"], z["record_tick"], applied
            )
    except FileNotFoundError:
        raise RecordError(f"{path}: the record file is missing (it sits next to the upload)") from None
    except (OSError, ValueError, KeyError) as exc:
        raise RecordError(f"{path}: not a readable record ({exc})") from None


def write_sidecar(path, info: dict) -> None:
    write_text(path, json.dumps(info, indent=2, sort_keys=True) + "\n")


def read_sidecar(path) -> dict:
    try:
        with open(path) as f:
            info = json.load(f)
    except FileNotFoundError:
        raise RecordError(f"{path}: no sidecar (an emulator upload writes one; for a lab log use --lab)") from None
    except json.JSONDecodeError as exc:
        raise RecordError(f"{path}: the sidecar is not valid JSON (line {exc.lineno})") from None
    for key in ("save_mode", "columns", "records", "record_file", "record_sha256"):
        if key not in info:
            raise RecordError(f"{path}: the sidecar lacks '{key}'")
    return info


def file_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
