"""One experiment run headless, from an ExperimentSpec: for `rpl run`, the
report and the sweeps.  Writing the lab files is a separate step after the
run (nsklab.host.lab.pc.write_run_files); the run itself writes nothing.

The arm starts at rest at the trajectory's first point (where go_point()
leaves it); the firmware is reset (controlflag 99), takes the spec's gains
as read_parameter() writes them (one every 0.1 s; Section 5.2's by default,
the addresss.c that `rpl init` writes), then the spec's firmware settings,
holds there, then tracks `cycles` cycles with the chosen controller, saving
from the first tracking tick in the chosen save mode (iSave is set directly,
so the seed's "mode 0 until the first cycle end" does not apply).  With
`warmup_cycles`, that many cycles are tracked first without saving -- as in
the lab, where F12 at a cycle end started the six saved cycles.  The
tracking error is the firmware's own err1, err2 [rad] on every tracking
tick; its 2-norm is sqrt(sum e^2) over all cycles (MATLAB's norm(e)).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nsklab import traj
from nsklab.firmware import TS
from nsklab.host.core.runner import Ticks
from nsklab.host.core.session import Session
from nsklab.host.core.spec import ExperimentSpec, section_5_2_gains
from nsklab.plant import NSKArm

RPL_NPTS = 2000  # Rpl.c's nPts + nStayPts when nothing says a file's points (2000 + 0)
PROGRESS_TICKS = 5000  # tracking ticks between progress calls (10 s of emulated time)

ESTIMATES = ("VF_p1", "VF_p2", "VF_p3", "VF_f1", "VF_f2", "VF_g1", "VF_g2", "VF_beta01", "VF_beta11",
             "VF_beta31", "VF_beta02", "VF_beta12", "VF_beta32", "VF_z01", "VF_z11", "VF_z02", "VF_z12")  # fmt: skip


KEEP_TICKS = 1_000_000
"""Per-tick arrays (errors, estimates) are kept for runs of up to this many
tracking ticks (16 MB of errors); longer runs keep only running sums, so a
run's memory does not grow with its length."""


@dataclass
class RunResult:
    """What a run gave.  errors: (ticks, 2) rad per tracking tick, None for a
    run longer than KEEP_TICKS; norm2 and max_abs [rad] cover the tracking
    ticks that ran (all of them, or those before a stop)."""

    spec: ExperimentSpec
    controller: int
    trajectory: dict
    cycles: int
    points: int
    errors: np.ndarray | None
    estimates: dict  # name -> (ticks,) of VF_p1.. etc. per tracking tick
    pacing: dict
    wall_s: float
    session: Session  # the firmware and the record, for the lab files
    ticks_tracked: int = 0
    stopped: str | None = None  # why the run was stopped for safety
    stop_tick: int | None = None  # the executive's tick of the stop
    interrupted: bool = False  # Ctrl-C (or a progress callback) ended it early
    sum_squares: tuple[float, float] = (0.0, 0.0)
    peaks: tuple[float, float] = (0.0, 0.0)
    upload: object = None  # nsklab.host.lab.files.Upload once the lab files are written

    @property
    def complete(self) -> bool:
        return not self.stopped and not self.interrupted

    @property
    def norm2(self) -> np.ndarray:
        if self.errors is not None:
            return np.sqrt((self.errors**2).sum(axis=0))
        return np.sqrt(np.array(self.sum_squares))

    @property
    def max_abs(self) -> np.ndarray:
        if self.errors is not None:
            return np.abs(self.errors).max(axis=0) if len(self.errors) else np.zeros(2)
        return np.array(self.peaks)


def trajectory_rows(spec: ExperimentSpec, workdir=".") -> tuple[np.ndarray, int, dict]:
    """(rows as the firmware loads them, points per cycle, description) of
    the spec's trajectory: the sine, the circle, or a traj.tra (relative to
    `workdir`)."""
    if spec.traj in ("sin", "circle"):
        t = traj.sine(spec.amp, spec.freq, spec.amp, spec.freq) if spec.traj == "sin" else traj.circle()
        return traj.as_loaded(t), t.points, t.params  # the bits a traj.tra of it would give
    path = Path(spec.traj) if Path(spec.traj).is_absolute() else Path(workdir) / spec.traj
    rows = traj.read_tra(path, None if Path(spec.traj).is_absolute() else workdir)  # a relative name stays in it
    points = spec.points or traj.points_beside(path) or RPL_NPTS  # the lab PC's rule, as LabPC's
    return rows, points, {"kind": "file", "file": str(path)}


def run(spec: ExperimentSpec, workdir=".", stages=None, progress=None) -> RunResult:
    """Run `spec` headless; `stages` = (sensor, actuator) lists of tick
    stages (nsklab.host.core.stages); `progress(done, total)` is called
    between ticks every PROGRESS_TICKS tracking ticks (a KeyboardInterrupt
    from it, or from Ctrl-C, ends the run between two ticks with the arm
    made safe and what was saved kept)."""
    rows, points, description = trajectory_rows(spec, workdir)
    arm = NSKArm(**{k: v for k, v in spec.arm_kwargs().items() if v is not None})
    arm.reset(q=(float(rows[0, 0]), float(rows[0, 1])))
    session = Session(impl=spec.impl, speed=spec.speed, arm=arm)
    session.trajectory_info = description
    fw, ex = session.fw, session.ex
    if stages is not None:
        ex.sensor_stages[:], ex.actuator_stages[:] = stages
    cycles, flag = spec.cycles, spec.controller_flag
    total = cycles * points
    keep = total <= KEEP_TICKS
    errors = np.empty((total, 2)) if keep else None
    estimates = {name: np.empty(total) for name in ESTIMATES} if spec.keep_estimates and keep else {}
    gains = section_5_2_gains() if spec.gains is None else spec.gains
    stats = {"done": 0, "s1": 0.0, "s2": 0.0, "m1": 0.0, "m2": 0.0}
    if ex.recorder is not None:
        ex.recorder.close_when_full = True  # the run never empties the buffer: later ticks cannot be uploaded

    def program():
        yield from session.set_current_ref()
        ex.put("VF_controlflag", 99.0)  # every adaptive variable to its VVFF_ default
        yield Ticks(1)
        if gains:
            yield from session.apply_parameters(gains, "addresss.c")
        for name, value in spec.firmware_settings():
            ex.put(name, value)
        ex.load_tables(rows)
        session.points = points
        ex.put("VI_PTS", points)
        ex.put("VF_CYCNUM", float(cycles + spec.warmup_cycles))
        ex.put("VF_controlflag", float(flag))
        if spec.payload_at is not None:
            arm.schedule_payload(spec.payload, at=arm.t + TS + spec.payload_at)
        ex.put("iSave", -1)  # nothing saved during the warm-up cycles
        ex.put("VF_csaveflag", -1.0)
        ex.slave_trigger(1.0)
        yield Ticks(spec.warmup_cycles * points)
        ex.put("iSave", int(spec.save_mode))  # save from this tick (a cycle start) on
        ex.put("VF_csaveflag", float(spec.save_mode))
        ex.put("k", 0)
        for n in range(total):
            yield Ticks(1)
            e1, e2 = fw["err1"], fw["err2"]
            if keep:
                errors[n] = e1, e2
                for name in estimates:
                    estimates[name][n] = fw[name]
            else:
                stats["s1"] += e1 * e1
                stats["s2"] += e2 * e2
                stats["m1"], stats["m2"] = max(stats["m1"], abs(e1)), max(stats["m2"], abs(e2))
            stats["done"] = n + 1
            if progress is not None and (n + 1) % PROGRESS_TICKS == 0:
                progress(n + 1, total)
        session.keep_saved()
        yield from session.set_current_ref()
        ex.slave_trigger(0.0)
        ex.put("VF_controlflag", 10.0)
        yield Ticks(1)

    start = time.perf_counter()
    interrupted = False
    try:
        session.runner.run(program(), "run")
    except KeyboardInterrupt:  # between two ticks (the program's progress call) or a Ctrl-C
        interrupted = True
        session.runner.cancel_program()
        session.keep_saved()
        ex.make_safe_quietly("interrupted")
    wall = time.perf_counter() - start
    done = stats["done"]
    if progress is not None and not interrupted:
        progress(done, total)
    if keep:
        errors = errors[:done]
        estimates = {name: values[:done] for name, values in estimates.items()}
    result = RunResult(spec, flag, description, cycles, points, errors, estimates, session.runner.pacer.report(),
                       wall, session, ticks_tracked=done, interrupted=interrupted,
                       sum_squares=(stats["s1"], stats["s2"]), peaks=(stats["m1"], stats["m2"]))  # fmt: skip
    if ex.stopped and not interrupted:
        result.stopped, result.stop_tick = ex.stopped, ex.stop_tick
    return result


__all__ = ["ESTIMATES", "RunResult", "run", "trajectory_rows"]
