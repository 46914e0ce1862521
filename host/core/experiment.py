"""`rpl run`: the lab's experiment without a terminal, for scripts and CI.

The arm starts at rest at the trajectory's first point (where go_point()
leaves it); the firmware is reset (controlflag 99), takes the working
folder's addresss.c (Section 5.2's gains when `rpl init` wrote it), holds
there, then tracks `cycles` cycles with the chosen controller, saving from
the first tracking tick in the chosen save mode (iSave is set directly, so
the seed's "mode 0 until the first cycle end" does not apply), and uploads.
With `warmup_cycles`, that many cycles are tracked first without saving --
as in the lab, where F12 at a cycle end started the six saved cycles.
The tracking error is the firmware's own err1, err2 [rad] on every tracking
tick; its 2-norm is sqrt(sum e^2) over all cycles (MATLAB's norm(e)).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from nsklab import traj
from nsklab.host.core.runner import Ticks
from nsklab.host.lab.pc import Session, controller_flag, cycle_points, init_workdir
from nsklab.plant import NSKArm


@dataclass
class RunResult:
    controller: int
    trajectory: dict
    cycles: int
    points: int
    errors: np.ndarray  # (ticks, 2) rad
    estimates: dict  # name -> (ticks,) of VF_p1.. etc. per tracking tick
    upload: object
    pacing: dict
    wall_s: float

    @property
    def norm2(self) -> np.ndarray:
        return np.sqrt((self.errors**2).sum(axis=0))

    @property
    def max_abs(self) -> np.ndarray:
        return np.abs(self.errors).max(axis=0)


ESTIMATES = ("VF_p1", "VF_p2", "VF_p3", "VF_f1", "VF_f2", "VF_g1", "VF_g2", "VF_beta01", "VF_beta11",
             "VF_beta31", "VF_beta02", "VF_beta12", "VF_beta32", "VF_z01", "VF_z11", "VF_z02", "VF_z12")  # fmt: skip


def run_experiment(
    workdir=".",
    controller="ACD",
    trajectory="sin",
    amp=0.8,
    freq=0.2,
    cycles=6,
    save=5,
    out="aaact.c",
    payload=0.0,
    payload_at=None,
    friction="lugre",
    speed=None,
    impl="c",
    params=None,
    keep_estimates=False,
    warmup_cycles=0,
) -> RunResult:
    """One headless experiment; see the module docstring."""
    workdir = Path(workdir)
    init_workdir(workdir)  # writes only the missing lab files
    flag = controller_flag(controller)
    if not (isinstance(cycles, int) and cycles >= 1):
        raise ValueError(f"cycles must be a whole number >= 1, got {cycles!r}")
    if not (isinstance(warmup_cycles, int) and warmup_cycles >= 0):
        raise ValueError(f"warmup_cycles must be a whole number >= 0, got {warmup_cycles!r}")
    if trajectory == "sin":
        trajectory = traj.sine(amp, freq, amp, freq)
    elif trajectory == "circle":
        trajectory = traj.circle()
    if isinstance(trajectory, traj.Trajectory):
        rows = traj.as_loaded(trajectory)  # the bits a traj.tra of it would give
        points = trajectory.points
        description = trajectory.params
    else:  # a traj.tra file
        path = Path(trajectory) if Path(trajectory).is_absolute() else workdir / trajectory
        rows = traj.read_tra(path)
        points = cycle_points(rows)
        description = {"kind": "file", "file": str(path)}
    arm = NSKArm(friction=friction, payload=payload if payload_at is None else 0.0)
    arm.reset(q=(float(rows[0, 0]), float(rows[0, 1])))
    session = Session(workdir, impl=impl, speed=speed, arm=arm)
    session.trajectory_info = description
    fw, ex = session.fw, session.ex
    errors = np.empty((cycles * points, 2))
    estimates = {name: np.empty(cycles * points) for name in ESTIMATES} if keep_estimates else {}

    def program():
        yield from session.set_current_ref()
        ex.put("VF_controlflag", 99.0)  # every adaptive variable to its VVFF_ default
        yield Ticks(1)
        if (workdir / "addresss.c").exists():
            yield from session.read_parameter("addresss.c")
        for name, value in (params or {}).items():
            ex.put(name, value)
        ex.load_tables(rows)
        session.points = points
        ex.put("VI_PTS", points)
        ex.put("VF_CYCNUM", float(cycles + warmup_cycles))
        ex.put("VF_controlflag", float(flag))
        if payload_at is not None:
            arm.schedule_payload(payload, at=arm.t + 0.002 + payload_at)
        ex.put("iSave", -1)  # nothing saved during the warm-up cycles
        ex.put("VF_csaveflag", -1.0)
        ex.slave_trigger(1.0)
        yield Ticks(warmup_cycles * points)
        ex.put("iSave", int(save))  # save from this tick (a cycle start) on
        ex.put("VF_csaveflag", float(save))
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
    up = session.upload(out, str(Path(out).with_name("aaaref.c")))
    return RunResult(flag, description, cycles, points, errors, estimates, up, session.runner.pacer.report(), wall)


__all__ = ["ESTIMATES", "RunResult", "run_experiment"]
