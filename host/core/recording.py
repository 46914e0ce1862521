"""What drives a session, as data: host inputs, the recorder that collects
them, and the one replay engine that applies them again.

A host input is applied between ticks, never inside one (design.md): a
variable write (PutFloat / PutInt, a key, Slave_Trigger) or a table load
(the trajectory into TF_q1 ... TF_ddq2).  :func:`apply_input` is the one
place an input reaches a firmware: the live executive, `rpl replay` and the
shell's playback all call it, and :class:`InputSchedule` is the one way a
record's inputs are laid out by tick.

The recorder keeps what the firmware saw: the resolver counts after the
sensor stage, and, when an actuator stage is present, the D/A counts the
plant got after it.  A replay that feeds these counts back re-applies
whatever the stages did.  The record file (nsklab.host.lab.record) is the
lab room's business; nothing here reads or writes a file.
"""

from __future__ import annotations

import os
import tempfile
from array import array
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import SAVE_GUARD, SAVE_LAYOUTS
from nsklab.traj import load_rows

SAVE_WIDTHS = {mode: len(names) for mode, names in SAVE_LAYOUTS.items()}
"""Words per record of each save mode."""


@dataclass(frozen=True)
class HostInput:
    """One host input: a write of `value` to the variable `name`, or (with
    `rows`, an (n, 6) float32 array) a load of the trajectory tables."""

    name: str | None = None
    value: float | None = None
    rows: np.ndarray | None = None
    source: str = "program"  # program, key, script, safety, playback
    copy_from: str | None = None  # a copy: name = the firmware's own `copy_from` (set_current_ref's ref = pos)

    @classmethod
    def write(cls, name: str, value, source: str = "program") -> HostInput:
        return cls(name=name, value=value, source=source)

    @classmethod
    def copy(cls, name: str, source_name: str, source: str = "program") -> HostInput:
        """PutFloat(name, GetFloat(source_name)): the value is the firmware's
        own when it is applied (recorded as the plain write it became)."""
        return cls(name=name, copy_from=source_name, source=source)

    @classmethod
    def tables(cls, rows, source: str = "program") -> HostInput:
        return cls(rows=np.array(rows, dtype=np.float32), source=source)


def apply_input(fw, host_input: HostInput) -> None:
    """The one place a host input reaches a firmware (between ticks)."""
    if host_input.rows is not None:
        load_rows(fw, host_input.rows)
    elif host_input.copy_from is not None:
        fw[host_input.name] = float(fw[host_input.copy_from])
    else:
        fw[host_input.name] = host_input.value


class InputSchedule:
    """A record's inputs laid out by tick (counted from the record's start).

    Within a tick, writes come before table loads, as they were applied: a
    write touches a scalar and a load only the tables, so the order between
    the two kinds does not change the state; each kind keeps its own order.
    """

    def __init__(self, actions, table_loads, skipped=()):
        self.skipped = frozenset(int(t) for t in skipped)  # ticks that ran no control() (dsp:overrun)
        self._by_tick: dict[int, list[HostInput]] = {}
        for tick, name, value, source in actions:
            self._by_tick.setdefault(int(tick), []).append(HostInput(name=name, value=value, source=source))
        for tick, rows in table_loads:
            self._by_tick.setdefault(int(tick), []).append(HostInput(rows=np.asarray(rows, np.float32)))

    def input_ticks(self):
        """The ticks that have inputs."""
        return self._by_tick.keys()

    def at(self, tick: int) -> list[HostInput]:
        """The inputs applied before tick `tick`."""
        return self._by_tick.get(tick, [])

    @classmethod
    def of(cls, record) -> InputSchedule:
        """The schedule of a Record or a Recorder."""
        return cls(record.actions, record.table_loads, getattr(record, "skipped", ()))


REPLAY_CHUNK = 1 << 16
"""Ticks of resolver counts made Python ints at once when a record is replayed."""


def replay_inputs(fw, positions, schedule: InputSchedule):
    """Re-run `fw` on recorded resolver counts with the schedule's inputs
    applied before each tick; returns `fw`.  The ticks between two inputs
    (or skipped ticks) run as one block, in one C call for the C firmware
    (Firmware.run: control() on the counts, as tick() by tick; a record of
    10^7 ticks replays in seconds, not minutes), a block of REPLAY_CHUNK at a
    time (bounded memory: never one list of the whole record)."""
    positions = np.asarray(positions)
    n = len(positions)
    skipped = schedule.skipped
    marks = sorted(t for t in {*schedule.input_ticks(), *skipped} if 0 <= t < n)
    t = 0
    for mark in (*marks, n):
        _run_block(fw, positions[t:mark])  # ticks t .. mark-1: no input, none skipped
        if mark == n:
            break
        for host_input in schedule.at(mark):
            apply_input(fw, host_input)
        if mark not in skipped:
            fw.tick(int(positions[mark, 0]), int(positions[mark, 1]))
        t = mark + 1
    return fw


def _run_block(fw, block: np.ndarray) -> None:
    for start in range(0, len(block), REPLAY_CHUNK):
        fw.run(block[start : start + REPLAY_CHUNK])


class PairLog:
    """An append-only log of int32 pairs (resolver or D/A counts, one pair a
    tick): in memory up to `chunk` pairs, then spilled to an anonymous
    temporary file, so that a session of any length holds at most `chunk`
    pairs in memory (8 bytes a tick go to disk: 14 MB an hour at real time).
    A spill that fails (a full temporary folder) never stops the tick: the
    log is then `broken` (why, in words), holds nothing and takes no more
    pairs -- the record it belongs to is lost, the session goes on."""

    def __init__(self, chunk: int = 1 << 18):
        self.chunk = int(chunk)
        self.tail = array("i")  # the pairs not yet spilled, flat
        self._file = None
        self._spilled = 0  # pairs in the file
        self._read_only = False
        self.broken: str | None = None

    def append(self, a: int, b: int) -> None:
        if self.broken:
            return
        tail = self.tail
        tail.append(a)
        tail.append(b)
        if len(tail) >= 2 * self.chunk:
            self._spill_or_break()

    def _spill_or_break(self) -> None:
        try:
            self._spill()
        except OSError as exc:
            self.broken = (f"the session's record could not grow in the temporary folder {tempfile.gettempdir()} "
                           f"({exc.strerror or exc})")  # fmt: skip
            self.tail = array("i")
            self._spilled, self._file = 0, None

    def extend(self, pairs) -> None:
        """append() of each row of an (n, 2) int32 array, in order (the C
        loop's counts of many ticks, nsklab.host.core.fastloop)."""
        flat = np.ascontiguousarray(pairs, dtype=np.int32).ravel()
        start = 0
        while start < len(flat) and not self.broken:
            take = flat[start : start + 2 * self.chunk - len(self.tail)]
            self.tail.frombytes(take.tobytes())
            start += len(take)
            if len(self.tail) >= 2 * self.chunk:
                self._spill_or_break()

    def _spill(self) -> None:
        if not self.tail:
            return
        if self._read_only:
            raise RuntimeError("a frozen PairLog does not grow")
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix="nsklab-record-")
        self._file.seek(0, os.SEEK_END)
        self.tail.tofile(self._file)
        self._file.flush()
        self._spilled += len(self.tail) // 2
        del self.tail[:]

    def __len__(self) -> int:
        return self._spilled + len(self.tail) // 2

    def frozen(self) -> PairLog:
        """A read-only copy of the pairs so far: later appends do not change it."""
        copy = PairLog(self.chunk)
        if self._file is not None:
            self._spill_or_break()
        copy.broken = self.broken
        if not self.broken and self._file is None:
            copy.tail = array("i", self.tail)
        elif not self.broken:
            copy._file, copy._spilled = self._file, self._spilled
        copy._read_only = True
        return copy

    def as_array(self) -> np.ndarray:
        """(n, 2) int32; a spilled log is a read-only memory map of its file
        (its tail spilled first: no copy of the whole log is made in memory)."""
        if self._file is not None and self.tail and not self._read_only:
            self._spill_or_break()
        tail = np.frombuffer(self.tail.tobytes(), dtype=np.int32).reshape(-1, 2)
        if self._file is None:
            return tail
        spilled = np.memmap(self._file, dtype=np.int32, mode="r", shape=(self._spilled, 2))
        return spilled if not len(tail) else np.concatenate([spilled, tail])


@dataclass
class Recorder:
    """Collects a session's inputs from the moment it starts.

    With `close_when_full` (a headless run, which never empties the save
    buffer) recording ends once TF_output is full (k >= SAVE_GUARD): no
    later tick can change what an upload writes, so the record stays
    bounded however long the run goes on."""

    snapshot: bytes
    start_tick: int
    chunk_ticks: int = 1 << 18
    actions: list = field(default_factory=list)  # (tick since start, name, value, source)
    table_loads: list = field(default_factory=list)  # (tick since start, (n, 6) float32 rows)
    record_ticks: dict = field(default_factory=dict)  # record index -> tick it was saved at
    last_k: int = 0
    close_when_full: bool = False
    closed: bool = False
    positions: PairLog = None  # resolver counts the firmware saw, one pair a tick
    applied: PairLog | None = None  # D/A counts after the actuator stage, when one is present
    skipped: list = field(default_factory=list)  # ticks since start whose control() did not run (dsp:overrun)

    def __post_init__(self):
        if self.positions is None:
            self.positions = PairLog(self.chunk_ticks)

    def position(self, pos1: int, pos2: int) -> None:
        if not self.closed:
            self.positions.append(pos1, pos2)

    def actuation(self, u1: int, u2: int) -> None:
        if self.closed:
            return
        if self.applied is None:  # the first tick with an actuator stage: the earlier ones passed u through
            self.applied = PairLog(self.chunk_ticks)
            for _ in range(self.ticks() - 1):
                self.applied.append(0, 0)
        self.applied.append(u1, u2)

    def record_input(self, tick: int, host_input: HostInput) -> None:
        if self.closed:
            return
        if host_input.rows is not None:
            self.table_loads.append((tick - self.start_tick, host_input.rows))
        else:
            self.actions.append((tick - self.start_tick, host_input.name, float(host_input.value), host_input.source))

    def skip(self, tick: int) -> None:
        """dsp:overrun: the tick at `tick` ran no control(): a replay skips it too."""
        if not self.closed:
            self.skipped.append(tick - self.start_tick)

    def after_tick(self, tick: int, k: int, width: int | None) -> None:
        """Note which records the tick that just ran saved (k grew)."""
        if self.closed:
            return
        if width and k > self.last_k:
            for r in range(self.last_k // width, k // width):
                self.record_ticks[r] = tick - 1 - self.start_tick
        self.last_k = k
        if self.close_when_full and k >= SAVE_GUARD:
            self.closed = True

    def ticks(self) -> int:
        return len(self.positions)

    @property
    def failure(self) -> str | None:
        """Why the record was lost (its counts could not be kept), or None."""
        return self.positions.broken or (self.applied.broken if self.applied is not None else None)

    def positions_array(self) -> np.ndarray:
        return self.positions.as_array()

    def frozen(self) -> Recorder:
        """A copy that later ticks do not change (for a background upload)."""
        return Recorder(
            self.snapshot,
            self.start_tick,
            self.chunk_ticks,
            list(self.actions),
            list(self.table_loads),
            dict(self.record_ticks),
            self.last_k,
            self.close_when_full,
            True,
            self.positions.frozen(),
            None if self.applied is None else self.applied.frozen(),
            list(self.skipped),
        )


def save_mode_of(fw, flag: float | None = None) -> int | None:
    """The save mode Upload_Table1() would use (VF_csaveflag), if it saves."""
    flag = fw["VF_csaveflag"] if flag is None else flag
    mode = int(flag) if flag == flag and abs(flag) != float("inf") and flag == int(flag) else None
    return mode if mode in SAVE_LAYOUTS else None
