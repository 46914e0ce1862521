"""The engine's tick at N = 1, many ticks in one C call.

Between two host inputs a single run (``rpl run``, the shell's executive at
'max') ticks one firmware and one arm with nothing in Python: no sensor or
actuator stage, no tick fault, an arm that steps in C.  :class:`SingleLoop`
runs those ticks in plant/closed_loop.c: the firmware's own servo_tick (its
C function, passed by pointer: the firmware and the plant stay two
libraries, and ``make sanitize``'s build of the firmware is the one called),
the engine's safety rule, the plant's C step (bit-equal to NSKArm, tested),
the counts, errors, k and iSave of each tick kept for the recorder and the
run's figures.  On a tick where the safety rule fires, or where the plant's
state stops being finite (put back as it was before that step), the C
returns before the plant's step and Engine._finish_one ends that tick as
the per-tick path does: the same messages, the same state.
tests/host/test_fastloop.py holds every figure, saved word and record equal
to the per-tick path's.

A call runs at most :data:`CAP` ticks, so that Ctrl-C, progress and the
caller's checks come between two calls (a few ms apart).
"""

from __future__ import annotations

from time import perf_counter

import numpy as np

from nsklab.firmware import SAVE_GUARD, Firmware
from nsklab.firmware import ffi as fw_ffi
from nsklab.firmware import lib as fw_lib
from nsklab.host.core.engine import ERROR_LIMIT, Engine
from nsklab.host.core.recording import SAVE_WIDTHS
from nsklab.plant import NSKArm
from nsklab.plant import loop as arm_loop

ENABLED = True
"""False: every tick through Engine.tick() (the tests compare the two)."""

CAP = 4096
"""Ticks per C call at most (8 s of emulated time, a few ms of wall time)."""

_WORDS = (("u1", "u1"), ("u2", "u2"), ("err1", "err1"), ("err2", "err2"), ("host_trigger", "Host_Trigger"),
          ("faults", "VI_faults"), ("k", "k"), ("save_mode", "iSave"),
          ("user1", "User1"), ("user2", "User2"))  # fmt: skip


def _core_word(name: str) -> int:
    """The word of firmware variable `name` in a servo_core (a scalar: every
    variable the loop reads is in the core, not in a table)."""
    word = fw_lib.servo_core_word(Firmware.variable(name).offset)
    if word < 0:
        raise RuntimeError(f"{name} is not in the firmware's core")
    return word


def _address(ptr) -> int:
    return int(fw_ffi.cast("uintptr_t", ptr))


class SingleLoop:
    """Instance 0 of a single-instance engine, many ticks a call."""

    def __init__(self, engine: Engine):
        self.engine = engine
        self.fw, self.arm = engine.fw.members[0], engine.plant.arms[0]
        ffi = arm_loop.ffi
        self._tick = ffi.cast("arm_controller_tick", _address(fw_ffi.addressof(fw_lib, "servo_tick_core")))
        # a call ticks a core bound to the Firmware's own struct (its variables
        # copied in before the call and back after it; its tables and save buffer
        # in place), not the struct: no tick pays servo_tick()'s copy in and out
        self._core = fw_ffi.new("servo_core *")
        self._controller = ffi.cast("struct servo_core *", _address(self._core))
        self._words = arm_loop.new_words()
        for field, name in _WORDS:
            setattr(self._words, field, _core_word(name))
        self._loop = arm_loop.ArmLoop(self.arm)
        self._io = arm_loop.new_io()
        self._positions = np.empty((CAP, 2), dtype=np.int32)
        self._k = np.empty(CAP, dtype=np.uint32)
        self._modes = np.empty(CAP, dtype=np.int32)
        self.user = np.empty((CAP, 2), dtype=np.float32)  # User1, User2 of each tick that ran (with `user`)
        self._c_positions = ffi.from_buffer("int32_t[]", self._positions)
        self._c_k = ffi.from_buffer("uint32_t[]", self._k)
        self._c_modes = ffi.from_buffer("int32_t[]", self._modes)
        self._c_user = ffi.from_buffer("float[]", self.user)
        self.sums = (0.0, 0.0, 0.0, 0.0)

    @staticmethod
    def of(engine: Engine) -> SingleLoop | None:
        """A SingleLoop for `engine` if it is one C firmware and one NSKArm,
        else None (a stand-in arm, as --play's recorded counts, ticks in Python)."""
        if not (ENABLED and engine._single and type(engine.fw.members[0]) is Firmware):
            return None
        if not isinstance(engine.plant.arms[0], NSKArm):
            return None
        return SingleLoop(engine)

    def usable(self) -> bool:
        """No Python stage needs the next ticks (looked at before every call:
        the shell's stages, faults and drive mode may change between ticks)."""
        engine = self.engine
        plan = engine.faults[0]
        return (not engine.sensor[0] and not engine.actuator[0] and engine.plant.arms[0] is self.arm
                and (plan is None or not (plan.jitter or plan.overrun))
                and arm_loop.ArmLoop.takes(self.arm))  # fmt: skip

    def run(self, count: int, errors=None, sums=None, user: bool = False, until=()):
        """Up to `count` ticks (at most CAP).  `errors`: a (count, 2) float64
        array that gets err1, err2 of each tick that ran; `sums`: (sum1,
        sum2, peak1, peak2) to add each tick's err^2 and |err| to (the result
        in self.sums); `user`: keep User1, User2 of each tick in self.user;
        `until`: up to two (variable, op, value) conditions (op one of <=,
        <, >=, >, ==) after the first tick where all hold, no more ticks.
        Returns (ticks that ran, None), or, when the safety rule stopped the
        tick after them, (ticks that ran, the engine's stop mask of that
        tick, which is then done too)."""
        engine, fw, io, ffi = self.engine, self.fw, self._io, arm_loop.ffi
        count = min(int(count), CAP)
        rec = engine.recorders[0]
        recording = rec is not None and not rec.closed
        io.c2r = self.arm.drive.c2r
        io.error_limit = ERROR_LIMIT
        io.faults_seen = int(engine._faults_seen[0])
        io.positions = self._c_positions if recording else ffi.NULL
        io.k = self._c_k if recording else ffi.NULL
        io.save_mode = self._c_modes if recording else ffi.NULL
        io.user = self._c_user if user else ffi.NULL
        io.errors = ffi.from_buffer("double[]", errors) if errors is not None else ffi.NULL
        io.keep_sums = sums is not None
        io.n_until = len(until)
        for slot, (name, op, value) in zip(io.until, until):
            var = Firmware.variable(name)
            slot.offset, slot.kind = _core_word(name), arm_loop.WORD_KINDS[var.kind]
            slot.op, slot.value = arm_loop.OPS[op], value
        if sums is not None:
            io.sum1, io.sum2, io.peak1, io.peak2 = sums
        first = engine.tick_count
        self._loop.load()
        t0 = perf_counter()
        fw_lib.servo_core_of_state(self._core, fw._state)
        ran = self._loop.run(self._tick, self._controller, self._words, count, io)
        fw_lib.servo_core_store(self._core, fw._state)
        engine.spent[0] += perf_counter() - t0  # the firmware's and the plant's C together
        self._loop.store(ran)
        stop = io.stop
        if sums is not None:
            self.sums = (io.sum1, io.sum2, io.peak1, io.peak2)
        if recording:
            handed_back = stop in (arm_loop.RULE, arm_loop.PLANT)  # a tick whose counts the firmware read, not done
            _record(rec, self._positions, self._k, self._modes, ran, ran + handed_back, first)
        engine.tick_count = first + ran
        if ran:
            engine.last_e = (io.last1, io.last2)
            engine.errors[0, 0], engine.errors[0, 1] = io.last1, io.last2
            engine.plant._broken[0] = False
            engine.why = [None]
        if stop in (arm_loop.RAN, arm_loop.UNTIL):
            return ran, None
        return ran, engine._finish_one(fw["u1"], fw["u2"], None)


def _record(rec, positions, k, modes, ran: int, seen: int, first: int) -> None:
    """Recorder.position() of the first `seen` ticks and Recorder.after_tick()
    of the first `ran` (ticks first, first + 1, ...), in bulk, with the same
    outcome tick by tick: the record closes on the tick that fills TF_output."""
    k = k[:ran].astype(np.int64)
    last = ran
    if rec.close_when_full:
        full = np.flatnonzero(k >= SAVE_GUARD)
        if len(full):
            last = int(full[0]) + 1  # after_tick closes the record on that tick: later ticks are not kept
            seen = last
    rec.positions.extend(positions[:seen])
    if not last:
        return
    k = k[:last]
    modes = modes[:last]
    if (modes == modes[0]).all():  # the save mode of every tick (the common case: no sort)
        width = np.full(last, SAVE_WIDTHS.get(int(modes[0])) or 0, dtype=np.int64)
    else:
        kinds, which = np.unique(modes, return_inverse=True)
        width = np.array([SAVE_WIDTHS.get(int(m)) or 0 for m in kinds], dtype=np.int64)[which.reshape(-1)]
    before = np.concatenate(([rec.last_k], k[:-1]))
    grew = np.flatnonzero((width > 0) & (k > before))
    if len(grew):
        w = width[grew]
        lo, hi = before[grew] // w, k[grew] // w
        n = hi - lo
        since = first - rec.start_tick  # the tick that saved each record, since the recording's start
        m = len(grew)
        if (n == 1).all() and grew[-1] - grew[0] == m - 1 and lo[-1] - lo[0] == m - 1:  # a record every tick
            a, b = int(lo[0]), int(grew[0]) + since
            rec.record_ticks.update(zip(range(a, a + m), range(b, b + m)))
        else:
            ticks = np.repeat(grew + since, n)
            records = np.repeat(lo - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
            rec.record_ticks.update(zip(records.tolist(), ticks.tolist()))
    rec.last_k = int(k[-1])
    if last < ran or (rec.close_when_full and k[-1] >= SAVE_GUARD):
        rec.closed = True


__all__ = ["CAP", "ENABLED", "SingleLoop"]
