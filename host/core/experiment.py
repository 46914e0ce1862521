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

ESTIMATES = ("VF_p1", "VF_p2", "VF_p3", "VF_f1", "VF_f2", "VF_g1", "VF_g2", "VF_beta01", "VF_beta11",
             "VF_beta31", "VF_beta02", "VF_beta12", "VF_beta32", "VF_z01", "VF_z11", "VF_z02", "VF_z12")  # fmt: skip


@dataclass
class RunResult:
    spec: ExperimentSpec
    controller: int
    trajectory: dict
    cycles: int
    points: int
    errors: np.ndarray  # (ticks, 2) rad
    estimates: dict  # name -> (ticks,) of VF_p1.. etc. per tracking tick
    pacing: dict
    wall_s: float
    session: Session  # the firmware and the record, for the lab files
    upload: object = None  # nsklab.host.lab.files.Upload once the lab files are written

    @property
    def norm2(self) -> np.ndarray:
        return np.sqrt((self.errors**2).sum(axis=0))

    @property
    def max_abs(self) -> np.ndarray:
        return np.abs(self.errors).max(axis=0)


def trajectory_rows(spec: ExperimentSpec, workdir=".") -> tuple[np.ndarray, int, dict]:
    """(rows as the firmware loads them, points per cycle, description) of
    the spec's trajectory: the sine, the circle, or a traj.tra (relative to
    `workdir`)."""
    if spec.traj in ("sin", "circle"):
        t = traj.sine(spec.amp, spec.freq, spec.amp, spec.freq) if spec.traj == "sin" else traj.circle()
        return traj.as_loaded(t), t.points, t.params  # the bits a traj.tra of it would give
    path = Path(spec.traj) if Path(spec.traj).is_absolute() else Path(workdir) / spec.traj
    rows = traj.read_tra(path)
    return rows, traj.cycle_points(rows), {"kind": "file", "file": str(path)}


def run(spec: ExperimentSpec, workdir=".", stages=None) -> RunResult:
    """Run `spec` headless; `stages` = (sensor, actuator) lists of tick
    stages (nsklab.host.core.stages)."""
    rows, points, description = trajectory_rows(spec, workdir)
    arm = NSKArm(**{k: v for k, v in spec.arm_kwargs().items() if v is not None})
    arm.reset(q=(float(rows[0, 0]), float(rows[0, 1])))
    session = Session(impl=spec.impl, speed=spec.speed, arm=arm)
    session.trajectory_info = description
    fw, ex = session.fw, session.ex
    if stages is not None:
        ex.sensor_stages[:], ex.actuator_stages[:] = stages
    cycles, flag = spec.cycles, spec.controller_flag
    errors = np.empty((cycles * points, 2))
    estimates = {name: np.empty(cycles * points) for name in ESTIMATES} if spec.keep_estimates else {}
    gains = section_5_2_gains() if spec.gains is None else spec.gains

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
        for n in range(cycles * points):
            yield Ticks(1)
            errors[n] = fw["err1"], fw["err2"]
            for name in estimates:
                estimates[name][n] = fw[name]
        session.keep_saved()
        yield from session.set_current_ref()
        ex.slave_trigger(0.0)
        ex.put("VF_controlflag", 10.0)
        yield Ticks(1)

    start = time.perf_counter()
    session.runner.run(program(), "run")
    wall = time.perf_counter() - start
    return RunResult(spec, flag, description, cycles, points, errors, estimates, session.runner.pacer.report(), wall,
                     session)  # fmt: skip


__all__ = ["ESTIMATES", "RunResult", "run", "trajectory_rows"]
