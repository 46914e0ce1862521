"""The run-time executive: one firmware instance, one plant, the 2 ms tick.

One tick (design.md), at t_n = n Ts:
  1. the resolvers give pos(t_n) = round(q(t_n) / c2r) to the firmware;
  2. control() runs once and leaves u1, u2;
  3. the D/A holds u_n over (t_n, t_n+1]; the plant integrates to t_n+1.
The tick is the engine's (nsklab.host.core.engine) at N = 1: the same
stages, safety rule and recorder as every headless run and sweep.  Host
actions (a variable write, Slave_Trigger, a key) are applied between ticks,
never inside one: they are queued and drained before the next tick, each
through nsklab.host.core.recording.apply_input.  Two stages sit on the
tick's boundary (nsklab.host.core.stages): `sensor_stages` between the
resolver counts and the firmware, `actuator_stages` between u and the plant;
both empty by default.
The tick count is the only clock the emulation knows, so the same actions at
the same ticks give the same bits at any pacing; pacing only decides how the
ticks are spread over wall-clock time (Pacer).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np

from nsklab.firmware import TS, AddressError, InputError, NSKLabError, checked_input
from nsklab.host.core.engine import ERROR_LIMIT, ArmGroup, Engine, FirmwareGroup
from nsklab.host.core.recording import HostInput, Recorder, apply_input
from nsklab.plant import NSKArm


class RunStopped(NSKLabError, RuntimeError):
    """The run was stopped for safety (fault, divergence); the arm is inactive."""


class Pacer:
    """Spreads ticks over wall time: `speed` times real time (500 ticks per
    second at 1), or as fast as possible (speed None).  Emulated time never
    skips: a host that falls behind is late, and that is measured."""

    BIN = 50e-6  # s, width of a lag histogram bin
    BINS = 4000  # up to 200 ms; later lags count in the last bin

    def __init__(self, speed: float | None = 1.0):
        self.set_speed(speed)
        self.ticks = 0
        self.late_ticks = 0  # ticks more than one tick period behind
        self.worst = 0.0  # s
        self._histogram = [0] * self.BINS  # O(1) per tick, O(bins) per report: no long calls holding the GIL

    SLOWEST, FASTEST = 1e-3, 1e4  # times real time; faster than that is 'max'

    def set_speed(self, speed: float | None) -> None:
        if speed is not None and not (math.isfinite(speed) and self.SLOWEST <= speed <= self.FASTEST):
            raise InputError(
                f"speed must be {self.SLOWEST:g} to {self.FASTEST:g} times real time, or 'max'; got {speed!r}"
            )
        self.speed = speed
        self._anchor = None

    def reanchor(self) -> None:
        """Forget the schedule (after a pause, a speed change)."""
        self._anchor = None

    def wait_for_tick(self, tick: int) -> None:
        """Sleep until `tick` is due; record how late it is."""
        if self.speed is None:
            return
        period = TS / self.speed
        now = time.perf_counter()
        if self._anchor is None:
            self._anchor = (now, tick)
        start, first = self._anchor
        due = start + (tick - first) * period
        if due > now:
            time.sleep(due - now)
            lag = 0.0
        else:
            lag = now - due
        self.ticks += 1
        self._histogram[min(int(lag / self.BIN), self.BINS - 1)] += 1
        if lag > self.worst:
            self.worst = lag
        if lag > period:
            self.late_ticks += 1

    def report(self) -> dict:
        """Ticks paced, ticks late by more than one tick, worst and 99th-
        percentile lag [ms] (the percentile to the histogram's 0.05 ms)."""
        p99 = 0.0
        if self.ticks:
            target, seen = 0.99 * self.ticks, 0
            for n, count in enumerate(self._histogram):
                seen += count
                if seen >= target:
                    p99 = n * self.BIN
                    break
        return {"ticks": self.ticks, "late": self.late_ticks, "worst_ms": self.worst * 1e3, "p99_ms": p99 * 1e3}


class Executive:
    """Firmware + plant + the tick.  Thread-safe entry points: put(), key(),
    pause(), resume(); everything else runs on the thread that calls tick().

    Safety: a firmware fault (a non-finite or out-of-range torque, VI_faults),
    a plant whose state stops being finite, a failing stage, or a tracking
    error beyond `error_limit` while tracking stops the run: zero torque,
    trigger off, RunStopped with the tick and the reason."""

    error_limit = ERROR_LIMIT  # rad: half a turn off the trajectory is a runaway, not tracking

    def __init__(self, firmware, arm: NSKArm | None = None):
        self.fw = firmware
        self.arm = arm or NSKArm()
        self.tick_count = 0
        self._queue: deque[HostInput] = deque()
        self._lock = threading.Lock()
        self.recorder: Recorder | None = None  # while a session is recorded
        self.sensor_stages: list = []  # stage(tick, pos1, pos2) -> (pos1, pos2), see stages.py
        self.actuator_stages: list = []  # stage(tick, u1, u2) -> (u1, u2)
        self.fault_texts: list[str] = []  # the faults injected (shell: fault, faults)
        self._fault_plans: list = []
        self._plant_events: list = []
        self._late: list = []  # (tick, host input) of writes a host:late fault holds back
        self.engine = Engine(FirmwareGroup([firmware]), ArmGroup([self.arm]), [self.sensor_stages],
                             [self.actuator_stages], [None])  # fmt: skip
        self.report = lambda text: None  # one line about a host input that failed (the runner says it)
        self.history: deque = deque(maxlen=4000)  # (User1, User2) per tick for the strip chart
        self._loop = False  # the engine's SingleLoop (run_ticks), made on first use; None: none for this firmware
        self.stopped: str | None = None  # why the last run was stopped for safety
        self.stop_tick: int | None = None

    # -- host actions ------------------------------------------------------------
    def put(self, name: str, value, source: str = "program") -> None:
        """PutFloat/PutInt by name: applied before the next tick.  The name and
        the value are checked now, in the caller, as the firmware will store
        them (checked_input): a refused value never reaches the queue."""
        var = self.fw.variable(name)
        if var.count != 1:
            raise InputError(f"{name} is a table of {var.count} values: load tables with load_tables()")
        self.submit(HostInput.write(name, checked_input(var, value), source))

    def submit(self, host_input: HostInput) -> None:
        """Queue any host input (a write or a table load) for the next tick."""
        with self._lock:
            self._queue.append(host_input)

    def key(self, name: str, value: float) -> None:
        """A key press that writes `name` (F-keys, F12)."""
        self.put(name, value, source="key")

    def get(self, name: str):
        """GetFloat by name (the firmware's current value)."""
        return self.fw[name]

    def put_address(self, address: int, value) -> None:
        """PutFloat / PutInt by word address (as Rpl.c's addr_ constants)."""
        self.put(self.name_at(address), value)

    def get_address(self, address: int):
        """GetFloat by word address."""
        return self.fw.peek(address)

    def name_at(self, address: int) -> str:
        """The scalar variable at word `address` (tables are written with
        load_tables); raises AddressError outside the map."""
        self.fw.peek(address)  # AddressError outside the map
        for name in self.fw.names():
            var = self.fw.variable(name)
            if var.address == address and var.count == 1:
                return name
        raise AddressError(f"0x{address:08X} is inside a table: write tables with load_tables()")

    @staticmethod
    def sample_time(seconds: float) -> None:
        """Sample_Time(Ts): the emulated DSP ticks at servo.c's 2 ms only."""
        if abs(seconds - TS) > 1e-12:
            raise InputError(f"Sample_Time({seconds:g}): the emulated DSP ticks at {TS:g} s (servo.c's Ts) only")

    def slave_trigger(self, value: float) -> None:
        """Slave_Trigger(x): the executive's Host_Trigger."""
        self.put("Host_Trigger", float(value))

    def torque_mode_on(self) -> None:
        """Torque_Mode(): the drivers in torque mode."""
        self.arm.mode = "torque"

    def velocity_mode_on(self) -> None:
        self.arm.mode = "velocity"

    # -- faults (nsklab.host.core.faults), live ----------------------------------------
    def add_fault(self, text: str, seed: int = 0) -> str:
        """Inject a fault from now on (its @AT counts from now); returns its text."""
        from nsklab.host.core.faults import MAX_FAULTS, InstanceFaults, MotorFaults, lay_out, parse_fault

        fault = parse_fault(text)
        if len(self.fault_texts) >= MAX_FAULTS:
            raise InputError(f"at most {MAX_FAULTS} faults at once ('faults clear' takes them out)")
        plan = lay_out((fault.text,), seed + len(self.fault_texts), self.tick_count, 2**62)
        if plan.sensor is not None:
            self.sensor_stages.append(plan.sensor)
        if plan.actuator is not None:
            self.actuator_stages.insert(0, plan.actuator)
        self._fault_plans.append(plan)
        combined = InstanceFaults()
        motors = []
        for p in self._fault_plans:
            combined.overrun |= p.overrun
            combined.jitter += p.jitter
            combined.host += p.host
            combined.plant_events += p.plant_events
            motors += p.motor.faults if p.motor is not None else []
        self.engine.faults[0] = combined
        self.arm.torque_hook = MotorFaults(motors) if motors else None
        self._plant_events = sorted(combined.plant_events)
        self.fault_texts.append(fault.text)
        return fault.text

    def clear_faults(self) -> int:
        """Take every fault out; returns how many there were."""
        from nsklab.host.core.faults import ActuatorFaults, SensorFaults

        n = len(self.fault_texts)
        self.sensor_stages[:] = [s for s in self.sensor_stages if not isinstance(s, SensorFaults)]
        self.actuator_stages[:] = [s for s in self.actuator_stages if not isinstance(s, ActuatorFaults)]
        self._fault_plans, self.fault_texts, self._plant_events = [], [], []
        self.engine.faults[0] = None
        self.arm.torque_hook = None
        return n

    def _drain(self) -> None:
        with self._lock:
            actions, self._queue = list(self._queue), deque()
        while self._plant_events and self._plant_events[0][0] <= self.tick_count:  # arm faults due now
            _, kind, value = self._plant_events.pop(0)
            try:
                self.arm.set_payload(value) if kind == "payload" else self.arm.scale_friction(value)
            except Exception as exc:  # the tick never dies: the fault ends itself
                self.report(f"fault arm:{kind}={value:g} not applied: {exc}")
        plan = self.engine.faults[0]
        if plan is not None and plan.host:
            kept = []
            for host_input in actions:  # host:drop, host:late act on the host's writes, not on the safety rule's
                fate, ticks = plan.host_fate(self.tick_count)
                if fate == "late":
                    self._late.append((self.tick_count + ticks, host_input))
                elif fate == "keep":
                    kept.append(host_input)
            actions = kept
        if self._late:
            due = [x for t, x in self._late if t <= self.tick_count]
            self._late = [(t, x) for t, x in self._late if t > self.tick_count]
            actions = due + actions
        for host_input in actions:
            try:
                self._apply(host_input)
            except Exception as exc:  # the tick never dies: the action ends itself
                self.report(f"host input {host_input.name or 'tables'} refused, not applied: {exc}")

    def _apply(self, host_input: HostInput) -> None:
        apply_input(self.fw, host_input)
        if self.recorder is not None:
            if host_input.copy_from is not None:  # recorded as the write it became
                host_input = HostInput.write(host_input.name, self.fw[host_input.name], host_input.source)
            self.recorder.record_input(self.tick_count, host_input)

    # -- the tick ----------------------------------------------------------------
    def tick(self) -> tuple[int, int]:
        """One 2 ms tick: the engine's, at N = 1 (nsklab.host.core.engine);
        raises RunStopped (arm made inactive) on a fault, after the tick's
        bookkeeping: the tick count and the record stay consistent whatever
        happens."""
        self._drain()
        engine = self.engine
        engine.recorders[0] = self.recorder
        return self._ticked(engine.tick())

    def run_ticks(self, most: int, until=()) -> int:
        """Up to `most` ticks, as that many tick() calls would run them, in
        C calls (nsklab.host.core.fastloop) where nothing in Python needs
        them: no stage, tick fault or arm fault due, nothing late; returns
        the ticks that ran (at least one), none after the first where the
        `until` conditions hold (fastloop.SingleLoop.run).  Raises RunStopped
        as tick()."""
        self._drain()
        engine = self.engine
        engine.recorders[0] = self.recorder
        if self._loop is False:
            from nsklab.host.core.fastloop import SingleLoop

            self._loop = SingleLoop.of(engine)
        due = [t for t, *_ in self._plant_events[:1]] + [t for t, _ in self._late]
        n = min([most, *(t - self.tick_count for t in due)])
        if n <= 1 or self._loop is None or not self._loop.usable():
            self._ticked(engine.tick())
            return 1
        ran, stopped = self._loop.run(n, user=True, until=until)
        self.tick_count = engine.tick_count
        self.history.extend(map(tuple, self._loop.user[max(0, ran - self.history.maxlen) : ran].tolist()))
        if stopped is None:
            return ran
        self._ticked(stopped)
        return ran + 1

    def _ticked(self, stopped) -> tuple[int, int]:
        """tick()'s bookkeeping after the engine's tick."""
        engine = self.engine
        self.tick_count = engine.tick_count
        fw = self.fw
        self.history.append((fw["User1"], fw["User2"]))
        if stopped[0]:
            if not all(np.isfinite(self.arm.q)) or not all(np.isfinite(self.arm.qd)):
                self.arm.reset()
            self._stopped(f"tick {self.tick_count - 1} (t = {(self.tick_count - 1) * TS:.3f} s): {engine.why[0]}")
        return fw["u1"], fw["u2"]

    def start_recording(self) -> None:
        """Record from now on: the firmware snapshot, then every tick's inputs."""
        self._drain()
        self.recorder = Recorder(self.fw.snapshot(), self.tick_count)
        self.recorder.last_k = self.fw["k"]

    def load_tables(self, rows) -> int:
        """Write trajectory rows into the firmware's tables (between ticks),
        recorded so that a replay loads them at the same tick."""
        self._drain()
        host_input = HostInput.tables(rows)
        self._apply(host_input)
        return len(host_input.rows)

    def _make_safe(self, why: str) -> None:
        """Zero torque (controlflag 100), trigger off, and stop the run."""
        self.engine.recorders[0] = self.recorder
        self.engine.make_safe(None)  # the engine's one safety rule, applied before the next tick and recorded
        if not all(np.isfinite(self.arm.q)) or not all(np.isfinite(self.arm.qd)):
            self.arm.reset()
        self._stopped(why)

    def _stopped(self, why: str) -> None:
        self.stopped = why
        self.stop_tick = self.tick_count - 1
        raise RunStopped(why)

    def make_safe_quietly(self, why: str) -> None:
        """_make_safe without the exception (for a host that caught a bug)."""
        try:
            self._make_safe(why)
        except RunStopped:
            pass

    @property
    def time(self) -> float:
        """Emulated time [s]."""
        return self.tick_count * TS
