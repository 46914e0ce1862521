"""Batch speed: N closed loops in lock step (LuGre plant, ACD), in one
process, and the firmware batch alone against the seed's own servo.c."""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from nsklab.firmware.batch import FirmwareBatch
from nsklab.host.batch.runner import run_batch
from nsklab.host.batch.sweep import run_sweep
from nsklab.host.core.spec import ExperimentSpec


def lockstep(n: int = 2000) -> dict[str, float]:
    specs = [ExperimentSpec(controller="ACD", cycles=1).with_settings([("Fc1", float(f))])
             for f in np.linspace(0.9, 3.7, n)]  # fmt: skip
    _, timing = run_batch(specs)
    return {
        f"batch of {n}: closed-loop instance-ticks per second (1 process)": timing["instance_ticks"] / timing["wall_s"]
    }


def two_workers(n: int = 4000) -> dict[str, float]:
    spec = f'[base]\ncontroller = "ACD"\ncycles = 1\n[random]\nn = {n}\nseed = 1\n"Fc1" = {{uniform = [0.9, 3.7]}}\n'
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "s.toml")
        with open(path, "w") as f:
            f.write(spec)
        summary = run_sweep(path, os.path.join(tmp, "out"), workers=2, chunk=n // 2)
    return {f"sweep of {n} on 2 workers: instance-ticks per second (wall)": summary["instance_ticks_per_s"]}


def firmware_only(n: int = 10000, ticks: int = 200) -> dict[str, float]:
    fb = FirmwareBatch(n)
    fb["VF_controlflag"], fb["Host_Trigger"], fb["VI_PTS"] = 2.0, 1.0, 2000
    pos = np.zeros((n, 2), dtype=np.int32)
    start = time.perf_counter()
    for t in range(ticks):
        pos[:, 0] = t
        fb.tick(pos)
    per = (time.perf_counter() - start) / (n * ticks)
    return {"FirmwareBatch.tick, ACD [ns per instance-tick]": per * 1e9,
            "memory per instance: servo_state [kB]": fb.bytes_per_instance / 1024}  # fmt: skip


def run() -> dict[str, float]:
    return {**firmware_only(), **lockstep(), **two_workers()}
