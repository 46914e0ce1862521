"""The one engine: N instances of the lab, one tick for all of them.

One tick (design.md), at t_n = n Ts, for every instance j:
  1. the resolvers give counts = round(q(t_n) / c2r);
  2. the sensor stages of j change them (noise, offsets, faults): pos_j;
  3. control() runs once on pos_j (one C call ticks every firmware of a
     batch) and leaves u_j;
  4. the actuator stages of j change u_j;
  5. one safety rule: a tracking error beyond `ERROR_LIMIT` while tracking,
     a new firmware fault (VI_faults), a failing stage -> zero torque now;
  6. the D/A holds u_j over (t_n, t_n+1]; the plant integrates to t_n+1
     (a state that stops being finite is the safety rule's too);
  7. the recorder of j (if any) keeps pos_j, the u the plant got (when an
     actuator stage ran) and which records the tick saved.
Host inputs (writes, table loads, the payload of the plant) are applied
between ticks through :meth:`Engine.apply`, never inside one, and recorded.
An instance the safety rule stopped is made safe (controlflag 100, trigger
off, u = 0; recorded as host inputs of source "safety") before the next
tick; the caller decides what follows (a batch freezes it, the shell goes on).

The engine takes a *firmware set* and a *plant set*: FirmwareBatch (N C
instances in one array) or :class:`FirmwareGroup` (separate FirmwareLike
objects: the Python reference, the shell's one firmware), and ArmBatch (N
arms, one C call) or :class:`ArmGroup` (separate NSKArm objects).  Each
instance's bits are those of its own Firmware and NSKArm (tested).
"""

from __future__ import annotations

import math
from time import perf_counter

import numpy as np

from nsklab.host.core.recording import SAVE_WIDTHS, HostInput, Recorder
from nsklab.host.core.stages import describe
from nsklab.plant import PlantError
from nsklab.traj import load_rows

ERROR_LIMIT = math.pi
"""rad: a tracking error beyond half a turn while tracking is a runaway, not tracking."""

_F32_ONE = np.float32(1.0)
SAFE_WRITES = (("VF_controlflag", 100.0), ("Host_Trigger", 0.0), ("u1", 0), ("u2", 0))
"""The safety rule's writes: zero torque (servo.c's stop branch), trigger off."""


class FirmwareGroup:
    """Separate firmware objects (C or reference) seen as one set: the same
    calls as FirmwareBatch's that the engine makes."""

    def __init__(self, firmwares):
        self.members = list(firmwares)
        self.n = len(self.members)
        self.implementation = self.members[0].implementation if self.members else "c"

    def tick(self, pos) -> np.ndarray:
        out = np.empty((self.n, 2), dtype=np.int64)
        for j, fw in enumerate(self.members):
            out[j] = fw.tick(int(pos[j, 0]), int(pos[j, 1]))
        return out

    def get(self, name: str) -> np.ndarray:
        return np.array([fw[name] for fw in self.members])

    def set(self, name: str, values, mask=None) -> None:
        values = np.broadcast_to(np.asarray(values), (self.n,))
        for j, fw in enumerate(self.members):
            if mask is None or mask[j]:
                fw[name] = values[j].item()

    def copy_scalar(self, target: str, source: str, mask=None) -> None:
        for j, fw in enumerate(self.members):
            if mask is None or mask[j]:
                fw[target] = float(fw[source])

    def load_rows(self, rows, mask=None) -> None:
        for j, fw in enumerate(self.members):
            if mask is None or mask[j]:
                load_rows(fw, rows[j] if np.ndim(rows) == 3 else rows)

    @property
    def faults(self) -> np.ndarray:
        return np.array([fw.faults for fw in self.members], dtype=np.int64)

    def snapshot(self, j: int) -> bytes:
        return self.members[j].snapshot()

    def restore(self, j: int, data: bytes) -> None:
        self.members[j].restore(data)

    def instance_scalar(self, j: int, name: str):
        return self.members[j][name]

    def instance(self, j: int):
        """Instance j as a firmware object (its own state, live)."""
        return self.members[j]


class ArmGroup:
    """Separate NSKArm objects seen as one plant set (ArmBatch's calls)."""

    def __init__(self, arms):
        self.arms = list(arms)
        self.n = len(self.arms)
        self._broken = np.zeros(self.n, dtype=bool)
        self.errors: dict[int, str] = {}

    def counts(self) -> np.ndarray:
        return np.array([a.counts() for a in self.arms], dtype=np.int64).reshape(self.n, 2)

    def step(self, u) -> None:
        for j, arm in enumerate(self.arms):
            try:
                arm.step(int(u[j, 0]), int(u[j, 1]))
                self._broken[j] = False
            except PlantError as exc:
                self._broken[j] = True
                self.errors[j] = str(exc)

    @property
    def broken(self) -> np.ndarray:
        return self._broken.copy()

    @property
    def saturations(self) -> np.ndarray:
        return np.array([a.saturations for a in self.arms], dtype=np.int64)

    def set_payload(self, j: int, kg: float) -> None:
        self.arms[j].set_payload(kg)

    def scale_friction(self, j: int, factor: float) -> None:
        self.arms[j].scale_friction(factor)

    def state_of(self, j: int) -> tuple[float, float, float, float]:
        a = self.arms[j]
        return a._q1, a._q2, a._v1, a._v2

    def sync(self):
        return self.arms


class Engine:
    """N instances: firmware set, plant set, per-instance stages and recorders.

    `sensor[j]`, `actuator[j]`: lists of stages of instance j (callables
    ``stage(tick, a, b) -> (a, b)``; see nsklab.host.core.stages); an empty
    list costs nothing.  `recorders[j]`: a Recorder or None."""

    def __init__(self, firmware, plant, sensor=None, actuator=None, recorders=None, faults=None):
        self.fw, self.plant = firmware, plant
        self.n = n = firmware.n
        if plant.n != n:
            raise ValueError(f"{n} firmwares and {plant.n} arms: one of each an instance")
        self.sensor = sensor if sensor is not None else [[] for _ in range(n)]
        self.actuator = actuator if actuator is not None else [[] for _ in range(n)]
        self.recorders: list[Recorder | None] = recorders if recorders is not None else [None] * n
        self.tick_count = 0
        self._faults_seen = firmware.faults.copy()
        self.why: list[str | None] = [None] * n  # why the last tick stopped each instance
        self.spent = [0.0, 0.0]  # s in the firmware's C call, in the plant's (make bench's shares)
        self.errors = np.zeros((n, 2))  # err1, err2 [rad] after the last tick (float64 of the firmware's float32)
        # A batch's stages and recorders are fixed when it is made (the instances that have any are listed
        # once); a single instance's (the shell's) may change between ticks and is looked at every tick.
        self._fixed = n > 1
        self._sensing = [j for j in range(n) if self.sensor[j]]
        self._actuating = [j for j in range(n) if self.actuator[j]]
        self._recording = [j for j in range(n) if self.recorders[j] is not None]
        # faults of the tick itself (nsklab.host.core.faults): a sample taken late, a control() not computed
        self.faults = faults if faults is not None else [None] * n
        self._jittering = [j for j in range(n) if self.faults[j] is not None and self.faults[j].jitter]
        self._overrunning = [j for j in range(n) if self.faults[j] is not None and self.faults[j].overrun]
        # One instance of separate objects (the shell, a single run): the same tick on Python scalars, where
        # numpy's cost per call would be most of the tick (tests hold it bit-equal to the batch's).
        self._single = n == 1 and isinstance(firmware, FirmwareGroup) and isinstance(plant, ArmGroup)
        self.last_e = (0.0, 0.0)  # err1, err2 [rad] after the last tick, of instance 0
        self._no, self._yes = np.zeros(1, dtype=bool), np.ones(1, dtype=bool)

    # -- host inputs, between ticks ---------------------------------------------------
    def apply(self, host_input: HostInput, values=None, mask=None) -> None:
        """Apply one host input to the instances in `mask` (all: None) before
        the next tick, and record it.  `values` (N,) gives each instance its
        own value of a write; a copy input (``HostInput.copy``) writes each
        instance's own `source` variable's value (set_current_ref's ref = pos)."""
        fw = self.fw
        if host_input.rows is not None:
            rows = host_input.rows
            fw.load_rows(rows, mask)
            for j, rec in enumerate(self.recorders):
                if rec is not None and (mask is None or mask[j]):
                    rec.record_input(self.tick_count, HostInput.tables(rows[j] if rows.ndim == 3 else rows,
                                                                       host_input.source))  # fmt: skip
            return
        if host_input.copy_from is not None:
            fw.copy_scalar(host_input.name, host_input.copy_from, mask)
        else:
            values = host_input.value if values is None else values
            fw.set(host_input.name, values, mask)
        if any(r is not None for r in self.recorders):
            stored = fw.get(host_input.name)  # as the firmware stored it
            for j, rec in enumerate(self.recorders):
                if rec is not None and (mask is None or mask[j]):
                    rec.record_input(self.tick_count, HostInput.write(host_input.name, stored[j].item(),
                                                                      host_input.source))  # fmt: skip

    def set_payload(self, j: int, kg: float) -> None:
        """The plant's payload of instance j [kg], from the next tick on."""
        self.plant.set_payload(j, kg)

    # -- the tick ---------------------------------------------------------------------------
    def tick(self) -> np.ndarray:
        """One 2 ms tick of every instance; returns the (N,) mask of the
        instances the safety rule stopped on it (made safe already; the
        reasons in `self.why`)."""
        if self._single:
            return self._tick_one()
        n, fw, plant = self.n, self.fw, self.plant
        if not self._fixed:
            self._sensing = [0] if self.sensor[0] else []
            self._actuating = [0] if self.actuator[0] else []
            self._recording = [0] if self.recorders[0] is not None else []
            plan = self.faults[0]
            self._jittering = [0] if plan is not None and plan.jitter else []
            self._overrunning = [0] if plan is not None and plan.overrun else []
        why: list[str | None] = [None] * n
        counts = plant.counts()
        tick = self.tick_count
        for j in self._jittering:  # dsp:jitter: the sample taken delta late, counts of q + q_dot delta
            delta = self.faults[j].jitter_at(tick)
            if delta:
                q1, q2, v1, v2 = plant.state_of(j)
                c2r = plant.arms[j].drive.c2r
                counts[j] = round((q1 + v1 * delta) / c2r), round((q2 + v2 * delta) / c2r)
        for j in self._sensing:
            a, b, failed = _through(self.sensor[j], "sensor", tick, int(counts[j, 0]), int(counts[j, 1]))
            counts[j] = a, b
            why[j] = failed
        recorders = self.recorders
        for j in self._recording:
            recorders[j].position(int(counts[j, 0]), int(counts[j, 1]))
        skipped = [j for j in self._overrunning if tick in self.faults[j].overrun]
        kept = {j: fw.snapshot(j) for j in skipped}  # dsp:overrun: control() not computed on this tick
        t0 = perf_counter()
        u = np.array(fw.tick(counts), dtype=np.int64)
        self.spent[0] += perf_counter() - t0
        for j in skipped:
            fw.restore(j, kept[j])  # the DSP's state as it was: pos not read, outputs held
            u[j] = fw.instance_scalar(j, "u1"), fw.instance_scalar(j, "u2")
            if recorders[j] is not None:
                recorders[j].skip(self.tick_count)
        for j in self._actuating:
            a, b, failed = _through(self.actuator[j], "actuator", tick, int(u[j, 0]), int(u[j, 1]))
            u[j] = a, b
            why[j] = why[j] or failed
            if recorders[j] is not None:
                recorders[j].actuation(a, b)
        stop = np.zeros(n, dtype=bool)
        for j in (*self._sensing, *self._actuating):
            stop[j] = why[j] is not None
        tracking = fw.get("Host_Trigger") == _F32_ONE
        errors = self.errors
        errors[:, 0], errors[:, 1] = fw.get("err1"), fw.get("err2")
        e1, e2 = errors[:, 0], errors[:, 1]
        with np.errstate(invalid="ignore"):
            runaway = tracking & ~((np.abs(e1) <= ERROR_LIMIT) & (np.abs(e2) <= ERROR_LIMIT))
        faults = fw.faults
        faulted = faults != self._faults_seen
        self._faults_seen = faults.copy()
        for j in np.flatnonzero((runaway | faulted) & ~stop):
            if runaway[j]:
                why[j] = (f"tracking error ({e1[j]:.6g}, {e2[j]:.6g}) rad beyond the safety limit of "
                          f"{ERROR_LIMIT:g} rad (check the trajectory's values)")  # fmt: skip
            else:
                why[j] = f"firmware fault (VI_faults = {faults[j]}): a non-finite torque was stopped at the D/A"
        stop |= runaway | faulted
        if stop.any():
            u[stop] = 0  # a faulty tick holds zero torque
        t0 = perf_counter()
        plant.step(u)
        self.spent[1] += perf_counter() - t0
        broken = plant.broken & ~stop
        for j in np.flatnonzero(broken):
            why[j] = getattr(plant, "errors", {}).get(j) or "the plant's state stopped being finite"
        stop |= broken
        self.tick_count += 1
        if self._recording:
            k, save = fw.get("k"), fw.get("iSave")
            for j in self._recording:
                recorders[j].after_tick(self.tick_count, int(k[j]), SAVE_WIDTHS.get(int(save[j])))
        self.why = why
        if stop.any():
            self.make_safe(stop)
        return stop

    def _tick_one(self) -> np.ndarray:
        """tick() of one instance, step for step (see tick())."""
        fw, arm = self.fw.members[0], self.plant.arms[0]
        tick = self.tick_count
        plan = self.faults[0]
        a, b = arm.counts()
        why = None
        if plan is not None and plan.jitter:  # dsp:jitter
            delta = plan.jitter_at(tick)
            if delta:
                c2r = arm.drive.c2r
                a, b = round((arm._q1 + arm._v1 * delta) / c2r), round((arm._q2 + arm._v2 * delta) / c2r)
        if self.sensor[0]:
            a, b, why = _through(self.sensor[0], "sensor", tick, a, b)
        rec = self.recorders[0]
        if rec is not None:
            rec.position(a, b)
        skipped = plan is not None and tick in plan.overrun
        kept = fw.snapshot() if skipped else None  # dsp:overrun
        t0 = perf_counter()
        u1, u2 = fw.tick(a, b)
        self.spent[0] += perf_counter() - t0
        if skipped:
            fw.restore(kept)
            u1, u2 = fw["u1"], fw["u2"]
            if rec is not None:
                rec.skip(tick)
        if self.actuator[0]:
            u1, u2, failed = _through(self.actuator[0], "actuator", tick, u1, u2)
            why = why or failed
            if rec is not None:
                rec.actuation(u1, u2)
        return self._finish_one(u1, u2, why)

    def _finish_one(self, u1: int, u2: int, why: str | None) -> np.ndarray:
        """The rest of _tick_one's tick after control() and the actuator
        stages: the safety rule, the plant, the recorder (also where the C
        loop of nsklab.host.core.fastloop hands a tick back)."""
        fw, arm, rec = self.fw.members[0], self.plant.arms[0], self.recorders[0]
        e1, e2 = float(fw["err1"]), float(fw["err2"])
        self.last_e = (e1, e2)
        self.errors[0, 0], self.errors[0, 1] = e1, e2
        if why is None and fw["Host_Trigger"] == 1.0 and not (abs(e1) <= ERROR_LIMIT and abs(e2) <= ERROR_LIMIT):
            why = (f"tracking error ({e1:.6g}, {e2:.6g}) rad beyond the safety limit of "
                   f"{ERROR_LIMIT:g} rad (check the trajectory's values)")  # fmt: skip
        faults = fw.faults
        if faults != self._faults_seen[0]:
            self._faults_seen[0] = faults
            if why is None:
                why = f"firmware fault (VI_faults = {faults}): a non-finite torque was stopped at the D/A"
        stopped = why is not None
        if stopped:
            u1 = u2 = 0  # a faulty tick holds zero torque
        t0 = perf_counter()
        try:
            arm.step(u1, u2)
            self.plant._broken[0] = False
        except PlantError as exc:
            self.plant._broken[0] = True
            self.plant.errors[0] = str(exc)
            if not stopped:
                why, stopped = str(exc), True
        self.spent[1] += perf_counter() - t0
        self.tick_count += 1
        if rec is not None:
            rec.after_tick(self.tick_count, fw["k"], SAVE_WIDTHS.get(fw["iSave"]))
        self.why = [why]
        if stopped:
            self.make_safe(None)
            return self._yes
        return self._no

    def make_safe(self, mask) -> None:
        """The safety rule's writes to the instances in `mask`, before the next tick."""
        for name, value in SAFE_WRITES:
            self.apply(HostInput.write(name, value, "safety"), mask=mask)


def _word(x) -> int:
    """int(x) within a 32-bit register (a stage's huge value saturates it)."""
    x = float(x) if not isinstance(x, int) else x
    if x != x:
        raise ValueError("a stage gave NaN")
    return int(min(max(x, -(2**31)), 2**31 - 1))


def _through(stages: list, kind: str, tick: int, a: int, b: int):
    """(a, b) through a list of stages; a stage that raises is taken out and
    named (the run then stops safely)."""
    for stage in list(stages):
        try:
            a, b = stage(tick, a, b)
            a, b = _word(a), _word(b)  # a count or a D/A word is a 32-bit register
        except Exception as exc:  # a stage is a person's code or data: the tick never dies
            stages.remove(stage)
            return a, b, f"{kind} stage {describe(stage)} failed and was removed: {exc}"
    return a, b, None


__all__ = ["ERROR_LIMIT", "ArmGroup", "Engine", "FirmwareGroup", "SAFE_WRITES"]
