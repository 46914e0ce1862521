"""Experiments headless, from ExperimentSpecs: `rpl run`, the report, the
sweeps and the identification benches all run here, on one engine.

:func:`run_batch` compiles each spec to its timeline
(nsklab.host.core.timeline) and runs N of them in lock step on one
:class:`~nsklab.host.core.engine.Engine` (one C call ticks all the
firmwares, one all the arms); :func:`run` is ``run_batch([spec])[0]``.
There is no second driver: a sweep's row is a run, and its record replays
like one.  Writing the lab files is a separate step after the run
(nsklab.host.lab.pc.write_run_files); the run itself writes nothing.

The arm starts at rest at the trajectory's first point (where go_point()
leaves it).  The tracking error is the firmware's own err1, err2 [rad] after
every tick of the saved window; its 2-norm is sqrt(sum e^2) over those ticks
(MATLAB's norm(e)), summed in tick order in float64 -- the same bits in a
single run and in a batch.
"""

from __future__ import annotations

import bisect
import functools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nsklab import traj
from nsklab.firmware import TS, InputError
from nsklab.host.core.engine import ArmGroup, Engine, FirmwareGroup
from nsklab.host.core.executive import Pacer
from nsklab.host.core.fastloop import SingleLoop
from nsklab.host.core.faults import check_windows, lay_out
from nsklab.host.core.recording import HostInput, Recorder, save_mode_of
from nsklab.host.core.spec import ExperimentSpec, section_5_2_gains
from nsklab.host.core.stages import ResolverNoise, declaration, parse_stage
from nsklab.host.core.timeline import PlantInput, Timeline, compile_spec
from nsklab.plant import NSKArm
from nsklab.traj import safefile

RPL_NPTS = 2000  # Rpl.c's nPts + nStayPts when nothing says a file's points (2000 + 0)
PROGRESS_TICKS = 5000  # ticks between progress calls (10 s of emulated time)

ESTIMATES = ("VF_p1", "VF_p2", "VF_p3", "VF_f1", "VF_f2", "VF_g1", "VF_g2", "VF_beta01", "VF_beta11",
             "VF_beta31", "VF_beta02", "VF_beta12", "VF_beta32", "VF_z01", "VF_z11", "VF_z02", "VF_z12")  # fmt: skip
ESTIMATES += tuple(f"VF_{name}{link}" for link in (1, 2)
                   for name in ("b0hat", "b1hat", "b2hat", "Fchat", "Fshat", "wshat"))  # ACD6's  # fmt: skip

KEEP_TICKS = 1_000_000
"""Per-tick arrays (errors, estimates) of a single run are kept for up to
this many tracking ticks (16 MB of errors); the figures never need them."""


@dataclass
class LabInstance:
    """What an upload needs of one instance after its run: its firmware (in
    the state the run left it, or froze it at a safety stop), its arm, its
    record, the trajectory, and what was saved (k, save mode) when tracking
    ended (Slave_Trigger(0) resets k; TF_output keeps the data)."""

    fw: object
    arm: NSKArm
    recorder: Recorder | None
    points: int
    trajectory_info: dict
    impl: str
    stage_descriptions: dict
    saved_k: int = 0
    saved_mode: int | None = None


@dataclass
class RunResult:
    """One instance's run.  norm2 and max_abs [rad] per link over the saved
    ticks that ran (all, or those before a stop); errors: (ticks, 2) rad per
    saved tick when kept (a single run), else None; saturated: D/A values the
    drives clipped; faults: VI_faults; stop_tick: the tick of a safety stop."""

    spec: ExperimentSpec
    controller: int
    trajectory: dict
    cycles: int
    points: int
    errors: np.ndarray | None
    estimates: dict
    pacing: dict
    wall_s: float
    session: LabInstance
    ticks_tracked: int = 0
    stopped: str | None = None
    stop_tick: int | None = None
    interrupted: bool = False
    sum_squares: tuple[float, float] = (0.0, 0.0)
    peaks: tuple[float, float] = (0.0, 0.0)
    saturated: int = 0
    faults: int = 0
    ticks: int = 0  # ticks that ran
    loop_s: float = 0.0  # wall time of the tick loop
    upload: object = None  # nsklab.host.lab.files.Upload once the lab files are written
    timeline: Timeline | None = field(default=None, repr=False)
    fault_norms: dict | None = None  # the faults' ticks [first, last) and the 2-norms during and after them [rad]

    @property
    def complete(self) -> bool:
        return not self.stopped and not self.interrupted

    @property
    def norm2(self) -> np.ndarray:
        return np.sqrt(np.array(self.sum_squares))

    @property
    def max_abs(self) -> np.ndarray:
        return np.array(self.peaks)

    @property
    def status(self) -> str:
        if self.stop_tick is not None:
            return f"stopped at tick {self.stop_tick}"
        return "interrupted" if self.interrupted else "ok"

    @property
    def row(self) -> dict:
        """A sweep row's figures, at full precision (`rpl run --json`)."""
        n1, n2 = (math.sqrt(x) for x in self.sum_squares)
        return {"norm1": n1, "norm2": n2, "max1": float(self.peaks[0]), "max2": float(self.peaks[1]),
                "saturated": int(self.saturated), "VI_faults": int(self.faults), "status": self.status,
                "stop_tick": self.stop_tick, "ticks_tracked": int(self.ticks_tracked)}  # fmt: skip


def trajectory_rows(spec: ExperimentSpec, workdir=".") -> tuple[np.ndarray, int, dict]:
    """(rows as the firmware loads them, points per cycle, description) of
    the spec's trajectory: the sine, the circle, or a traj.tra (relative to
    `workdir`)."""
    if spec.traj in ("sin", "circle"):
        rows, points, params = _built_in_rows(spec.traj, spec.amp, spec.freq) if spec.traj == "sin" else \
            _built_in_rows("circle")  # fmt: skip
        return rows, points, dict(params)
    path = Path(safefile.named_input(spec.traj, workdir, "traj"))  # inside workdir, absolute or relative
    rows = traj.read_tra(path, workdir)
    noted = None if spec.points else traj.points_beside(path, workdir)
    points = spec.points or noted or RPL_NPTS  # the lab PC's rule, as LabPC's
    source = ("--points" if spec.points else f"from {os.path.basename(traj.tra.points_name(path))}" if noted
              else "Rpl.c's nPts + nStayPts: no traj.tra.json beside it")  # fmt: skip
    traj.cover_points(rows, points, spec.traj, source)
    return rows, points, {"kind": "file", "file": str(path)}


@functools.lru_cache(maxsize=64)
def _built_in_rows(kind: str, amp: float = 0.0, freq: float = 0.0) -> tuple[np.ndarray, int, dict]:
    """trajectory_rows of the sine (amp [rad], freq [Hz], both joints) or the
    circle, made once a process (the rows read-only: every run shares them)."""
    t = traj.sine(amp, freq, amp, freq) if kind == "sin" else traj.circle()
    rows = traj.as_loaded(t)  # the bits a traj.tra of it would give
    rows.setflags(write=False)
    return rows, t.points, dict(t.params)


def shape_key(spec: ExperimentSpec) -> tuple:
    """What decides a timeline's shape, without building it: specs with the
    same key run in one batch."""
    gains = None if spec.gains is None else tuple(n for n, _ in spec.gains)
    return (spec.traj, spec.amp if spec.traj == "sin" else None, spec.freq if spec.traj == "sin" else None,
            spec.points, spec.cycles, spec.warmup_cycles, spec.hold, spec.payload_at, gains,
            tuple(n for n, _ in spec.firmware_settings()), spec.impl)  # fmt: skip


def stages_of(spec: ExperimentSpec) -> tuple[list, list]:
    """Fresh (sensor, actuator) stage objects of `spec`: plant.resolver_noise
    first (the one resolver noise model), then its declared stages."""
    sensor, actuator = [], []
    sigma = spec.plant_settings().get("plant.resolver_noise", 0.0)
    if sigma:
        sensor.append(ResolverNoise(float(sigma), seed=spec.seed))
    for text in spec.stages:
        stage = parse_stage(text)
        (sensor if stage.kind == "sensor" else actuator).append(stage)
    return sensor, actuator


def _firmware_set(impl: str, n: int, keep_saved: bool = True):
    if impl == "c" and n == 1:  # one instance: its own Firmware (the engine's scalar tick), the batch's bits
        from nsklab.firmware import Firmware

        return FirmwareGroup([Firmware()])
    if impl == "c":
        from nsklab.firmware.batch import FirmwareBatch

        return FirmwareBatch(n, keep_saved)
    from nsklab.firmware.reference import ReferenceFirmware

    return FirmwareGroup([ReferenceFirmware() for _ in range(n)])


def _arm(spec: ExperimentSpec, rows) -> NSKArm:
    arm = NSKArm(**{k: v for k, v in spec.arm_kwargs().items() if v is not None})
    arm.reset(q=(float(rows[0, 0]), float(rows[0, 1])))
    return arm


def run_batch(specs, workdir=".", progress=None, stages=None, records: bool = False, keep: bool = False,
              interrupted=None, keep_saved: bool = True) -> tuple[list[RunResult], dict]:  # fmt: skip
    """Run `specs` in lock step on one engine; returns their results (in
    order) and the timing (instance-ticks, wall seconds).

    The specs must share a timeline's shape (:func:`shape_key`; a sweep
    groups its points so).  `stages`: extra (sensor, actuator) stage lists
    for a single spec (callables); `records`: keep each instance's record
    (for its upload and replay); `keep`: per-tick errors and, with
    spec.keep_estimates, the adaptive estimates; `progress(done, total)` every
    PROGRESS_TICKS ticks; `interrupted()` true ends the run between two ticks,
    every instance made safe and what was saved kept (so does Ctrl-C);
    `keep_saved` false (a sweep without records): a batch keeps no save
    buffer, k counts as ever and each result's TF_output is zero (~1 kB of
    firmware state an instance, its trajectory's tables shared)."""
    specs = list(specs)
    n = len(specs)
    if n < 1:
        raise InputError("a batch needs at least one experiment")
    if records and not keep_saved:
        raise InputError("a record's upload needs what was saved: records go with keep_saved")
    if stages is not None and n != 1:
        raise InputError("stage objects go with one spec; declare a batch's stages in its specs")
    made: dict = {}  # one trajectory per distinct (traj, amp, freq, points): a sweep's points share them
    trajectories = []
    for s in specs:
        key = (s.traj, s.amp, s.freq, s.points)
        if key not in made:
            made[key] = trajectory_rows(s, workdir)
        trajectories.append(made[key])
    timelines = []
    for s, (rows, points, _) in zip(specs, trajectories):
        gains = section_5_2_gains() if s.gains is None else s.gains
        timelines.append(compile_spec(s, rows, points, gains))
    shapes = {t.shape() for t in timelines}
    if len(shapes) != 1 or len({s.impl for s in specs}) != 1:
        raise InputError("a batch's experiments must share the timeline's shape (gains, settings, points, cycles, "
                         "payload step) and the firmware: group them with shape_key()")  # fmt: skip
    timeline = timelines[0]
    arms = [_arm(s, t[0]) for s, t in zip(specs, trajectories)]
    saved_start, saved_end = timeline.windows["saved"]
    for s in specs:
        check_windows(s.faults, saved_start, timeline.ticks)
        for text in s.stages:
            start = getattr(parse_stage(text), "start", 0)
            if start >= timeline.ticks:
                raise InputError(f"stage {text!r}: start tick {start} is after the run's last tick "
                                 f"({timeline.ticks - 1}): it would never act")  # fmt: skip
    plans = [lay_out(s.faults, s.seed, saved_start, timeline.ticks) for s in specs]
    per_stage = [stages_of(s) for s in specs]
    if stages is not None:
        per_stage[0][0].extend(stages[0])
        per_stage[0][1].extend(stages[1])
    plant_events: dict[int, list] = {}  # tick -> [(instance, "payload" | "friction", value)]
    for j, plan in enumerate(plans):
        if plan is None:
            continue
        if plan.sensor is not None:
            per_stage[j][0].append(plan.sensor)  # after the declared stages: the counts the DSP reads
        if plan.actuator is not None:
            per_stage[j][1].insert(0, plan.actuator)  # the D/A words the DSP writes, before the drive's stages
        arms[j].torque_hook = plan.motor
        for tick, kind, value in plan.plant_events:
            plant_events.setdefault(tick, []).append((j, kind, value))
    plant = _plant_set(arms)
    fw = _firmware_set(specs[0].impl, n, keep_saved)
    recorders = None
    if records:
        recorders = []
        for j in range(n):
            rec = Recorder(fw.snapshot(j), 0)
            rec.last_k = 0
            rec.close_when_full = True  # a headless run never empties the buffer: later ticks cannot be uploaded
            recorders.append(rec)
    engine = Engine(fw, plant, [p[0] for p in per_stage], [p[1] for p in per_stage], recorders, plans)
    total = saved_end - saved_start
    keep = keep and total <= KEEP_TICKS
    errors = np.empty((n, total, 2)) if keep else None
    estimates = {name: np.empty((n, total)) for name in ESTIMATES} if keep and specs[0].keep_estimates else {}
    sums = np.zeros((n, 2))
    peaks = np.zeros((n, 2))
    done = np.zeros(n, dtype=np.int64)
    active = np.ones(n, dtype=bool)
    stop_tick: list[int | None] = [None] * n
    stop_why: list[str | None] = [None] * n
    frozen: dict[int, tuple] = {}  # j -> (firmware snapshot, saturations, VI_faults) at its stop
    saved_k = np.zeros(n, dtype=np.int64)
    saved_flag = np.full(n, np.nan)
    by_tick = timeline.by_tick()
    host_faulted = [j for j, plan in enumerate(plans) if plan is not None and plan.host]
    late: dict[int, list] = {}  # tick -> [(instance, input)] of host:late writes
    windows = [_fault_span(plan) for plan in plans]
    faulted = [(j, span) for j, span in enumerate(windows) if span is not None]  # only these cost a loop a tick
    during, after = np.zeros((n, 2)), np.zeros((n, 2))
    pacer = Pacer(specs[0].speed)
    single = engine._single
    s1 = s2 = m1 = m2 = 0.0  # the single instance's sums and peaks (float64, in tick order)
    was_interrupted = False
    # one instance that no Python stage needs: the ticks between two of these in C calls (fastloop)
    fast = SingleLoop.of(engine) if single and pacer.speed is None and not estimates and plans[0] is None else None
    if fast is not None and not fast.usable():
        fast = None
    bounds = sorted({*by_tick, *plant_events, saved_start, saved_end, timeline.ticks})
    started = time.perf_counter()
    tick = 0
    try:
        while tick < timeline.ticks:
            if tick == saved_end:  # keep_saved(): what was saved, before Slave_Trigger(0) resets k
                k, flag = fw.get("k"), fw.get("VF_csaveflag")
                saved_k[active], saved_flag[active] = k[active], flag[active]
            for j, kind, value in plant_events.get(tick, ()):  # arm faults, between ticks
                if active[j]:
                    engine.set_payload(j, value) if kind == "payload" else plant.scale_friction(j, value)
            for j, what in late.pop(tick, ()):  # host:late writes due now
                if active[j]:
                    _apply_one(engine, j, what)
            for index, _ in by_tick.get(tick, ()):
                inputs = [t.entries[index][1] for t in timelines]
                mask = active
                if host_faulted:
                    mask = active.copy()
                    for j in host_faulted:
                        fate, ticks = plans[j].host_fate(tick)
                        if fate != "keep" and not isinstance(inputs[j], PlantInput):
                            mask[j] = False
                            if fate == "late":
                                late.setdefault(tick + ticks, []).append((j, inputs[j]))
                _apply(engine, inputs, mask)
            if interrupted is not None and interrupted():
                was_interrupted = True
                break
            pacer.wait_for_tick(tick)
            if fast is not None:  # up to the next host input, window, progress call or CAP ticks in one call
                end = min(bounds[bisect.bisect_right(bounds, tick)], (tick // PROGRESS_TICKS + 1) * PROGRESS_TICKS)
                i, saved = tick - saved_start, saved_start <= tick < saved_end
                ran, stopped = fast.run(end - tick, errors[0, i : i + end - tick] if saved and errors is not None
                                        else None, (s1, s2, m1, m2) if saved else None)  # fmt: skip
                if saved:
                    s1, s2, m1, m2 = fast.sums
                    done[0] = i + ran if ran else done[0]
                tick += ran
                if stopped is None:  # all ran: the next boundary (the C stopped at none)
                    if progress is not None and tick % PROGRESS_TICKS == 0:
                        progress(tick, timeline.ticks)
                    continue
            else:
                stopped = engine.tick()
            if single and saved_start <= tick < saved_end:  # one instance: Python floats, the same sums
                i = tick - saved_start
                if not stopped[0]:
                    e1, e2 = engine.last_e
                    s1 += e1 * e1
                    s2 += e2 * e2
                    m1, m2 = max(m1, abs(e1)), max(m2, abs(e2))
                    done[0] = i + 1
                    span = windows[0]
                    if span is not None and tick >= span[0]:
                        (during if tick < span[1] else after)[0] += (e1 * e1, e2 * e2)
                if errors is not None:
                    errors[0, i] = engine.last_e
                    for name in estimates:
                        estimates[name][0, i] = fw.members[0][name]
            elif saved_start <= tick < saved_end:
                i = tick - saved_start
                e = engine.errors
                ok = active & ~stopped  # the run's figures read err after the tick: not on a stopping one
                if ok.all():
                    sums += e * e
                    np.maximum(peaks, np.abs(e), out=peaks)
                else:
                    sums[ok] += e[ok] * e[ok]
                    peaks[ok] = np.maximum(peaks[ok], np.abs(e[ok]))
                done[ok] = i + 1
                for j, span in faulted:  # the error during the faults and after them
                    if ok[j] and tick >= span[0]:
                        (during if tick < span[1] else after)[j] += e[j] * e[j]
                if errors is not None:
                    errors[:, i] = e
                    for name in estimates:
                        estimates[name][:, i] = fw.get(name)
            newly = None if stopped is engine._no else stopped & active  # one instance, running: nothing to do
            if newly is not None and newly.any():
                saturations, faults, k, flag = plant.saturations, fw.faults, fw.get("k"), fw.get("VF_csaveflag")
                for j in np.flatnonzero(newly):
                    stop_tick[j], stop_why[j] = tick, f"tick {tick} (t = {tick * TS:.3f} s): {engine.why[j]}"
                    frozen[j] = (fw.snapshot(j), int(saturations[j]), int(faults[j]))
                    if saved_start <= tick < saved_end:
                        saved_k[j], saved_flag[j] = k[j], flag[j]
                    if recorders is not None:
                        recorders[j].closed = True  # the run of j ends here, its safety writes recorded
                active &= ~newly
                if not active.any():
                    break
            if progress is not None and (tick + 1) % PROGRESS_TICKS == 0:
                progress(tick + 1, timeline.ticks)
            tick += 1
    except KeyboardInterrupt:  # Ctrl-C with no handler installed: between two ticks all the same
        was_interrupted = True
    if was_interrupted:
        k, flag = fw.get("k"), fw.get("VF_csaveflag")
        running = active & (saved_k == 0)
        saved_k[running], saved_flag[running] = k[running], flag[running]
        engine.make_safe(active)
    loop = time.perf_counter() - started
    if single:
        sums[0], peaks[0] = (s1, s2), (m1, m2)
    ticks_run = engine.tick_count
    if progress is not None and not was_interrupted:
        progress(ticks_run, timeline.ticks)
    arms = plant.sync()
    saturations, faults = plant.saturations, fw.faults
    results = []
    for j, spec in enumerate(specs):
        rows, points, description = trajectories[j]
        if j in frozen:
            snap, sat, flt = frozen[j]
            instance_fw = _restored(fw, j, snap)
        else:
            sat, flt = int(saturations[j]), int(faults[j])
            later = not keep_saved and not isinstance(fw, FirmwareGroup)  # a sweep's row reads none of it
            instance_fw = fw.instance(j, later=True) if later else fw.instance(j)
        sensor, actuator = per_stage[j]
        mode = save_mode_of(instance_fw, float(saved_flag[j])) if saved_k[j] else None
        instance = LabInstance(instance_fw, arms[j], recorders[j] if recorders else None, points,
                               dict(description, points=points), spec.impl,
                               {"sensor": [declaration(s) for s in sensor],
                                "actuator": [declaration(s) for s in actuator]},
                               int(saved_k[j]), mode)  # fmt: skip
        kept = int(done[j])
        results.append(RunResult(
            spec, spec.controller_flag, description, spec.cycles, points,
            errors[j, :kept] if errors is not None else None,
            {name: values[j, :kept] for name, values in estimates.items()},
            pacer.report(), loop, instance, ticks_tracked=kept, stopped=stop_why[j], stop_tick=stop_tick[j],
            interrupted=was_interrupted and stop_tick[j] is None,
            sum_squares=(float(sums[j, 0]), float(sums[j, 1])), peaks=(float(peaks[j, 0]), float(peaks[j, 1])),
            saturated=sat, faults=flt, ticks=ticks_run if stop_tick[j] is None else stop_tick[j] + 1, loop_s=loop,
            timeline=timelines[j] if n == 1 else None,
            fault_norms=None if windows[j] is None else {
                "window": list(windows[j]), "during": np.sqrt(during[j]).tolist(), "after": np.sqrt(after[j]).tolist()},
        ))  # fmt: skip
    return results, {"instances": n, "ticks": ticks_run, "instance_ticks": n * ticks_run, "wall_s": loop,
                     "firmware_s": engine.spent[0], "plant_s": engine.spent[1]}  # fmt: skip


def _plant_set(arms):
    if len(arms) == 1:  # one instance: its own NSKArm (the engine's scalar tick), bit-equal to ArmBatch's
        return ArmGroup(arms)
    from nsklab.plant.batch import ArmBatch

    return ArmBatch(arms)


def _restored(fw, j: int, snapshot: bytes):
    """Instance j's firmware as it was at its stop."""
    if isinstance(fw, FirmwareGroup):
        member = fw.members[j]
        copy = type(member)()
        copy.restore(snapshot)
        return copy
    from nsklab.firmware import Firmware

    copy = Firmware()
    copy.restore(snapshot)
    return copy


def _fault_span(plan) -> tuple[int, int] | None:
    """[first, last) ticks that cover every fault of a plan."""
    if plan is None or not plan.windows:
        return None
    return min(a for a, _ in plan.windows), max(b for _, b in plan.windows)


def _apply_one(engine: Engine, j: int, what) -> None:
    """One host input to instance j alone (a write a host:late fault delayed)."""
    mask = np.zeros(engine.n, dtype=bool)
    mask[j] = True
    if what.rows is not None:
        engine.apply(HostInput(rows=what.rows, source=what.source), mask=mask)
    elif what.copy_from is not None:
        engine.apply(what, mask=mask)
    else:
        engine.apply(what, values=np.full(engine.n, float(what.value)), mask=mask)


def _apply(engine: Engine, inputs: list, active: np.ndarray) -> None:
    """One timeline entry of every instance (the same target, each its own value)."""
    first = inputs[0]
    if isinstance(first, PlantInput):
        for j, what in enumerate(inputs):
            if active[j]:
                engine.set_payload(j, what.value)
        return
    mask = None if active.all() else active
    if first.rows is not None:
        # one (rows) for all when they agree (each timeline holds its own copy of
        # the shared trajectory): not an (N, 2503, 6) stack of equal tables
        same = all(x.rows is first.rows or np.array_equal(x.rows, first.rows) for x in inputs)
        rows = first.rows if same else np.stack([x.rows for x in inputs])
        engine.apply(HostInput(rows=rows, source=first.source), mask=mask)
    elif first.copy_from is not None:
        engine.apply(first, mask=mask)
    else:
        values = np.array([x.value for x in inputs], dtype=np.float64)
        engine.apply(first, values=values, mask=mask)


def run(spec: ExperimentSpec, workdir=".", stages=None, progress=None, interrupted=None) -> RunResult:
    """Run `spec` headless: ``run_batch([spec])[0]``, recorded (for the
    upload) and with its per-tick errors; `stages` = (sensor, actuator)
    lists of extra tick stages (nsklab.host.core.stages)."""
    results, _ = run_batch([spec], workdir, progress=progress, stages=stages, records=True, keep=True,
                           interrupted=interrupted)  # fmt: skip
    return results[0]


__all__ = ["ESTIMATES", "LabInstance", "RunResult", "run", "run_batch", "shape_key", "stages_of", "trajectory_rows"]
