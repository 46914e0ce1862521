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

from array import array
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import SAVE_LAYOUTS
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

    @classmethod
    def write(cls, name: str, value, source: str = "program") -> HostInput:
        return cls(name=name, value=value, source=source)

    @classmethod
    def tables(cls, rows, source: str = "program") -> HostInput:
        return cls(rows=np.array(rows, dtype=np.float32), source=source)


def apply_input(fw, host_input: HostInput) -> None:
    """The one place a host input reaches a firmware (between ticks)."""
    if host_input.rows is not None:
        load_rows(fw, host_input.rows)
    else:
        fw[host_input.name] = host_input.value


class InputSchedule:
    """A record's inputs laid out by tick (counted from the record's start).

    Within a tick, writes come before table loads, as they were applied: a
    write touches a scalar and a load only the tables, so the order between
    the two kinds does not change the state; each kind keeps its own order.
    """

    def __init__(self, actions, table_loads):
        self._by_tick: dict[int, list[HostInput]] = {}
        for tick, name, value, source in actions:
            self._by_tick.setdefault(int(tick), []).append(HostInput(name=name, value=value, source=source))
        for tick, rows in table_loads:
            self._by_tick.setdefault(int(tick), []).append(HostInput(rows=np.asarray(rows, np.float32)))

    def at(self, tick: int) -> list[HostInput]:
        """The inputs applied before tick `tick`."""
        return self._by_tick.get(tick, [])

    @classmethod
    def of(cls, record) -> InputSchedule:
        """The schedule of a Record or a Recorder."""
        return cls(record.actions, record.table_loads)


def replay_inputs(fw, positions, schedule: InputSchedule):
    """Re-run `fw` on recorded resolver counts with the schedule's inputs
    applied before each tick; returns `fw`."""
    for t, (p1, p2) in enumerate(np.asarray(positions).tolist()):
        for host_input in schedule.at(t):
            apply_input(fw, host_input)
        fw.tick(p1, p2)
    return fw


@dataclass
class Recorder:
    """Collects a session's inputs from the moment it starts."""

    snapshot: bytes
    start_tick: int
    positions: array = field(default_factory=lambda: array("i"))
    actions: list = field(default_factory=list)  # (tick since start, name, value, source)
    table_loads: list = field(default_factory=list)  # (tick since start, (n, 6) float32 rows)
    record_ticks: dict = field(default_factory=dict)  # record index -> tick it was saved at
    last_k: int = 0
    applied: array | None = None  # D/A counts after the actuator stage, when one is present

    def position(self, pos1: int, pos2: int) -> None:
        self.positions.append(pos1)
        self.positions.append(pos2)

    def actuation(self, u1: int, u2: int) -> None:
        if self.applied is None:  # the first tick with an actuator stage: the earlier ones passed u through
            self.applied = array("i", [0] * (2 * (self.ticks() - 1)))
        self.applied.append(u1)
        self.applied.append(u2)

    def record_input(self, tick: int, host_input: HostInput) -> None:
        if host_input.rows is not None:
            self.table_loads.append((tick - self.start_tick, host_input.rows))
        else:
            self.actions.append((tick - self.start_tick, host_input.name, float(host_input.value), host_input.source))

    def after_tick(self, tick: int, k: int, width: int | None) -> None:
        """Note which records the tick that just ran saved (k grew)."""
        if width and k > self.last_k:
            for r in range(self.last_k // width, k // width):
                self.record_ticks[r] = tick - 1 - self.start_tick
        self.last_k = k

    def ticks(self) -> int:
        return len(self.positions) // 2

    def frozen(self) -> Recorder:
        """A copy that later ticks do not change (for a background upload)."""
        return Recorder(
            self.snapshot,
            self.start_tick,
            array("i", self.positions),
            list(self.actions),
            list(self.table_loads),
            dict(self.record_ticks),
            self.last_k,
            None if self.applied is None else array("i", self.applied),
        )


def save_mode_of(fw, flag: float | None = None) -> int | None:
    """The save mode Upload_Table1() would use (VF_csaveflag), if it saves."""
    flag = fw["VF_csaveflag"] if flag is None else flag
    mode = int(flag) if flag == flag and abs(flag) != float("inf") and flag == int(flag) else None
    return mode if mode in SAVE_LAYOUTS else None
