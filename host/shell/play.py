"""`rpl replay LOG --play`: a saved session played back through the shell's
live display (status line and strip chart), as if it were running.

The firmware is restored from the record's snapshot and driven, at the chosen
pacing, by the recorded resolver counts, host actions and table loads; a
stand-in arm gives the counts, so the plot and the status show what the lab
PC showed.  Keys and commands work on the replayed firmware (and so make it
depart from the recording from then on).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from nsklab.firmware import C2R, TS
from nsklab.host.core.recording import InputSchedule
from nsklab.host.core.runner import Ticks
from nsklab.host.lab.pc import LabPC
from nsklab.host.lab.record import check_record_kept, read_record, read_sidecar, record_name, sidecar_name


class PlaybackArm:
    """An arm that is the recorded resolver counts: counts() gives the next
    one (the last one when the record ends); step() does nothing."""

    def __init__(self, positions: np.ndarray, info: dict):
        self.positions = positions
        self.index = 0
        self.mode = "torque"
        plant = info.get("plant", {})
        self.friction_name = f"playback of {plant.get('friction', '?')}"
        self.substeps = plant.get("substeps", 1)
        self.payload = plant.get("payload_kg", 0.0)
        self.saturations = 0
        self.params = type("P", (), {"p1": 0.0, "p2": 0.0, "p3": 0.0})()
        self.t = 0.0

    def counts(self):
        i = min(self.index, len(self.positions) - 1)
        return int(self.positions[i, 0]), int(self.positions[i, 1])

    def step(self, u1, u2):
        self.index += 1
        self.t = self.index * TS

    @property
    def q(self):
        return np.array(self.counts(), dtype=float) * C2R

    @property
    def qd(self):
        return np.zeros(2)

    def reset(self, q=(0.0, 0.0), qd=(0.0, 0.0)):
        pass


class Playback:
    """What a playback played: the record's ticks the firmware ran (counted by
    the executive from the program's first tick), of `total`; ticks past
    the record (the firmware goes on live until the shell is left) are not
    counted as played."""

    def __init__(self, session, total: int):
        self.session, self.total, self.start = session, total, None

    def begin(self) -> None:
        self.start = self.session.ex.tick_count

    @property
    def ticks_since(self) -> int:
        return 0 if self.start is None else self.session.ex.tick_count - self.start

    @property
    def played(self) -> int:
        return min(self.ticks_since, self.total)

    @property
    def live(self) -> int:
        return max(0, self.ticks_since - self.total)

    def summary(self, log) -> str:
        name = Path(log).name
        if self.played < self.total:
            return f"played {self.played} of the {self.total} ticks of {name}"
        live = f", then {self.live} live ticks" if self.live else ""
        return f"played {self.played} ticks of {name}{live}"


def playback_session(log, speed: float | None = 1.0) -> tuple[LabPC, object]:
    """A session that replays `log`, and the program that feeds it; the
    session's `playback` (a Playback) counts the ticks played."""
    log = Path(log)
    info = read_sidecar(sidecar_name(log))
    check_record_kept(info, sidecar_name(log))
    record = read_record(record_name(log))  # aaact.c.N.rec.npz for an earlier generation aaact.c.N
    arm = PlaybackArm(record.positions, info)
    session = LabPC(log.parent, impl=info.get("firmware", {}).get("implementation", "c"), speed=speed, arm=arm)
    session.fw.restore(record.snapshot)
    session.points = info.get("points")
    schedule = InputSchedule.of(record)
    playback = session.playback = Playback(session, len(record.positions))

    def program():
        playback.begin()
        for t in range(len(record.positions)):
            for host_input in schedule.at(t):  # the one replay engine: every write and table load of tick t
                session.ex.submit(dataclasses.replace(host_input, source="playback"))
            yield Ticks(1)
        session.say(f"end of {log.name}: {playback.summary(log)}; the firmware goes on live until you leave")

    return session, program()


def play(log, speed: float | None = 1.0, input=None, output=None) -> str:
    """`rpl replay LOG --play`: the log's session in the shell's screen; the
    closing line.  SIGTERM and SIGHUP end it as Ctrl-D does, then the command
    as on Ctrl-C (exit 130), as the shell's (the seventh probe: ignored, the
    playback going on live until a typed quit)."""
    from nsklab.host.interrupts import CTRL_C_IGNORED_BY_THE_CALLER
    from nsklab.host.shell import _leave_on_stop_signals, _say_loop_errors, build_app

    sys.setswitchinterval(0.0002)
    session, program = playback_session(log, speed)
    app = build_app(session, input=input, output=output)
    app.shell_state.add(f"playing {log} ({'max' if speed is None else f'{speed:g}x'}); Ctrl-D leaves")
    session.runner.start_program(program, "playback")
    session.runner.start()
    ended_by: list = []
    restore = _leave_on_stop_signals(app, ended_by)
    try:
        if not ended_by:
            app.run(set_exception_handler=False, pre_run=lambda: _say_loop_errors(app, os.path.dirname(log) or "."),
                    handle_sigint=not CTRL_C_IGNORED_BY_THE_CALLER)  # fmt: skip
    except EOFError:  # input that ends: the playback ends as with Ctrl-D
        pass
    finally:
        session.runner.stop()
        restore()
    if ended_by:
        raise KeyboardInterrupt
    return session.playback.summary(log)
