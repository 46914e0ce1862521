"""N experiments in lock step: one FirmwareBatch, one ArmBatch, one tick for
all N at a time.  Each instance follows the timeline of
nsklab.host.core.experiment.run() for its own spec -- the same host writes
before the same ticks, the same safety stops -- so its figures are those of
its single run (the tests compare them with `rpl run`).

The N specs of a batch must share the timeline's shape (the number of
gains and their names, the firmware settings' names, the points, cycles and
warm-up cycles): the sweep groups its points so.  Each instance's values,
trajectory, plant and save mode are its own.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import TS
from nsklab.firmware.batch import FirmwareBatch
from nsklab.host.core.executive import Executive
from nsklab.host.core.experiment import trajectory_rows
from nsklab.host.core.spec import ExperimentSpec, section_5_2_gains
from nsklab.plant import NSKArm
from nsklab.plant.batch import ArmBatch

PARAMETER_TICKS = int(round(0.1 / TS))  # read_parameter()'s zWait_for(0.1) between two values


@dataclass(frozen=True)
class PointResult:
    """One instance's figures: 2-norm and max |e| per link [rad] over the
    tracking ticks that ran, D/A values clipped, firmware faults, and the
    tick of a safety stop (None: it ran to the end)."""

    norm1: float
    norm2: float
    max1: float
    max2: float
    saturated: int
    faults: int
    stop_tick: int | None
    ticks_tracked: int

    @property
    def status(self) -> str:
        return "ok" if self.stop_tick is None else f"stopped at tick {self.stop_tick}"


def _shape(spec: ExperimentSpec, points: int, gains) -> tuple:
    return (tuple(n for n, _ in gains), tuple(n for n, _ in spec.firmware_settings()), points, spec.cycles,
            spec.warmup_cycles)  # fmt: skip


def run_batch(specs: list[ExperimentSpec], workdir=".", progress=None) -> tuple[list[PointResult], dict]:
    """Run `specs` in lock step; returns their results and a timing dict
    (instance-ticks, wall seconds)."""
    n = len(specs)
    made: dict = {}  # one trajectory per distinct (traj, amp, freq, points): a sweep's points share them
    trajectories = []
    for s in specs:
        key = (s.traj, s.amp, s.freq, s.points)
        if key not in made:
            made[key] = trajectory_rows(s, workdir)
        trajectories.append(made[key])
    gains = [section_5_2_gains() if s.gains is None else s.gains for s in specs]
    shapes = {_shape(s, t[1], g) for s, t, g in zip(specs, trajectories, gains)}
    if len(shapes) != 1:
        raise ValueError("a batch's experiments must share gains, settings, points and cycles: group them first")
    points, cycles, warmup = trajectories[0][1], specs[0].cycles, specs[0].warmup_cycles
    arms = []
    for spec, (rows, _, _) in zip(specs, trajectories):
        arm = NSKArm(**{k: v for k, v in spec.arm_kwargs().items() if v is not None})
        arm.reset(q=(float(rows[0, 0]), float(rows[0, 1])))
        arms.append(arm)
    plant, fw = ArmBatch(arms), FirmwareBatch(n)
    active = np.ones(n, dtype=bool)
    stop_tick = np.full(n, -1, dtype=np.int64)
    faults_seen = fw.faults.copy()
    stats = np.zeros((n, 4))  # sum e1^2, sum e2^2, max |e1|, max |e2|
    frozen_faults = np.zeros(n, dtype=np.int64)
    frozen_saturations = np.zeros(n, dtype=np.int64)
    done = np.zeros(n, dtype=np.int64)
    limit = Executive.error_limit

    def write(name, values) -> None:  # a host write, before the next tick, to the running instances
        view = fw.view(name)
        values = np.broadcast_to(np.asarray(values, dtype=np.float64), (n,))
        keep = view.copy()
        fw[name] = values
        view[~active] = keep[~active]

    tick = 0
    spent = [0.0, 0.0]  # s in the firmware's C call, in the plant's
    started = time.perf_counter()

    def step(track: int | None = None) -> None:
        nonlocal tick
        counts = plant.counts()
        t0 = time.perf_counter()
        u = fw.tick(counts)
        spent[0] += time.perf_counter() - t0
        why = np.zeros(n, dtype=bool)
        tracking = fw.view("Host_Trigger") == np.float32(1.0)
        e = np.column_stack([fw.view("err1"), fw.view("err2")]).astype(np.float64)
        with np.errstate(invalid="ignore"):
            why |= tracking & ~np.all(np.abs(e) <= limit, axis=1)
        faults = fw.faults
        why |= faults != faults_seen
        faults_seen[:] = faults
        u_plant = np.where(why[:, None], 0, u)
        t0 = time.perf_counter()
        plant.step(u_plant)
        spent[1] += time.perf_counter() - t0
        why |= plant.broken
        newly = why & active
        if track is not None:  # the run's program reads err after the tick: not on a stopping one
            ok = (active & ~newly)[:, None]
            with np.errstate(invalid="ignore", over="ignore"):
                square = np.where(ok, e * e, 0.0)  # + 0.0 and max(., 0) leave a sum of squares, a max |e| as they are
                stats[:, 0:2] += square
                np.maximum(stats[:, 2:4], np.where(ok, np.abs(e), 0.0), out=stats[:, 2:4])
            done[ok[:, 0]] = track + 1
        if newly.any():  # _make_safe(): zero torque, trigger off; the instance's run ends here
            for name, value in (("VF_controlflag", 100.0), ("Host_Trigger", 0.0), ("u1", 0), ("u2", 0)):
                fw.view(name)[newly] = value
            stop_tick[newly] = tick
            frozen_faults[newly] = fw.faults[newly]
            frozen_saturations[newly] = plant.saturations[newly]
            active[newly] = False
        tick += 1

    def set_current_ref() -> None:  # as Session.set_current_ref(): two counts() calls (a noisy resolver draws twice)
        write("ref1", plant.counts()[:, 0].astype(np.float64))
        write("ref2", plant.counts()[:, 1].astype(np.float64))

    set_current_ref()
    write("VF_controlflag", 99.0)
    step()
    # read_parameter(): each value, then 0.1 s
    for g in range(len(gains[0])):
        write(gains[0][g][0], [gs[g][1] for gs in gains])
        for _ in range(PARAMETER_TICKS):
            step()
    # the firmware settings, the tables, the run's set-up
    settings = [s.firmware_settings() for s in specs]
    for k in range(len(settings[0])):
        write(settings[0][k][0], [st[k][1] for st in settings])
    rows = np.stack([t[0] for t in trajectories])
    keep = {name: fw.view(name)[~active].copy() for name in ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1",
                                                             "TF_ddq2")}  # fmt: skip
    fw.load_rows(rows)
    for name, old in keep.items():
        fw.view(name)[~active] = old
    write("VI_PTS", points)
    write("VF_CYCNUM", float(cycles + warmup))
    write("VF_controlflag", [float(s.controller_flag) for s in specs])
    for spec, arm in zip(specs, arms):
        if spec.payload_at is not None:
            arm.schedule_payload(spec.payload, at=tick * TS + TS + spec.payload_at)
    write("iSave", -1)
    write("VF_csaveflag", -1.0)
    write("Host_Trigger", 1.0)
    for _ in range(warmup * points):
        step()
    write("iSave", [s.save_mode for s in specs])
    write("VF_csaveflag", [float(s.save_mode) for s in specs])
    write("k", 0)
    total = cycles * points
    for i in range(total):
        step(track=i)
        if progress is not None and (i + 1) % 5000 == 0:
            progress(i + 1, total)
    set_current_ref()
    write("Host_Trigger", 0.0)
    write("VF_controlflag", 10.0)
    step()
    wall = time.perf_counter() - started
    saturations, faults = plant.saturations, fw.faults
    results = []
    for j in range(n):
        stopped = stop_tick[j] >= 0
        results.append(PointResult(
            norm1=math.sqrt(stats[j, 0]), norm2=math.sqrt(stats[j, 1]), max1=float(stats[j, 2]),
            max2=float(stats[j, 3]), saturated=int(frozen_saturations[j] if stopped else saturations[j]),
            faults=int(frozen_faults[j] if stopped else faults[j]),
            stop_tick=int(stop_tick[j]) if stopped else None, ticks_tracked=int(done[j]),
        ))  # fmt: skip
    return results, {"instances": n, "ticks": tick, "instance_ticks": n * tick, "wall_s": wall,
                     "firmware_s": spent[0], "plant_s": spent[1]}  # fmt: skip
