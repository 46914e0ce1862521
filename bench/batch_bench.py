"""Batch speed: N closed loops in lock step (LuGre plant, ACD), in one
process, and the firmware batch alone against the seed's own servo.c."""

from __future__ import annotations

import os
import tempfile

import numpy as np

from bench.firmware_bench import seed_loop_ns
from nsklab.firmware import ffi
from nsklab.firmware.batch import FirmwareBatch
from nsklab.host.batch.sweep import run_sweep
from nsklab.host.core.experiment import run_batch
from nsklab.host.core.spec import ExperimentSpec


def lockstep(n: int = 2000) -> dict[str, float]:
    specs = [ExperimentSpec(controller="ACD", cycles=1).with_settings([("Fc1", float(f))])
             for f in np.linspace(0.9, 3.7, n)]  # fmt: skip
    seed = seed_loop_ns()  # the yardstick, measured in the same run
    _, timing = run_batch(specs, keep_saved=False)  # as a sweep without records: no save buffers
    per = 1e9 / timing["instance_ticks"]
    whole = timing["wall_s"] * per
    return {
        "seed servo.c control(), ACD, C loop [ns/tick] (the yardstick)": seed,
        f"batch of {n}: closed-loop instance-ticks per second (1 process)": timing["instance_ticks"] / timing["wall_s"],
        "  closed loop per instance-tick [x seed loop]": whole / seed,
        "  of which the firmware's C call [ns per instance-tick]": timing["firmware_s"] * per,
        "  of which the firmware's C call [x seed loop]": timing["firmware_s"] * per / seed,
        "  of which the plant's C call [ns per instance-tick]": timing["plant_s"] * per,
        "  of which the plant's C call [x seed loop]": timing["plant_s"] * per / seed,
    }


def two_workers(n: int = 4000) -> dict[str, float]:
    """One sweep of n random points, in this process (--workers 1) and on 2
    workers, each with rpl sweep's defaults (the points split evenly)."""
    spec = f'[base]\ncontroller = "ACD"\ncycles = 1\n[random]\nn = {n}\nseed = 1\n"Fc1" = {{uniform = [0.9, 3.7]}}\n'
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "s.toml")
        with open(path, "w") as f:
            f.write(spec)
        for workers in (1, 2):
            summary = run_sweep(path, os.path.join(tmp, f"out{workers}"), workers=workers)
            rates[workers] = summary["instance_ticks_per_s"]
    return {
        f"sweep of {n}, 1 process: instance-ticks per second": rates[1],
        f"sweep of {n} on 2 workers: instance-ticks per second": rates[2],
        "  2 workers against 1 process [x]": rates[2] / rates[1],
    }


def firmware_only(n: int = 10000) -> dict[str, float]:
    """Firmware state per instance of a batch of n that loaded one trajectory:
    the compact cores, the shared table set once, the save buffers kept."""
    rows = np.zeros((2503, 6), dtype=np.float32)
    figures = {"memory per instance: one servo_state [kB]": ffi.sizeof("servo_state") / 1024}
    for keep, what in ((False, "not saving"), (True, "saving")):
        batch = FirmwareBatch(n, keep_saved=keep)
        batch.load_rows(rows)
        figures[f"memory per instance: batch of {n}, {what}, tables shared [kB]"] = batch.bytes_per_instance / 1024
    return figures


def run() -> dict[str, float]:
    return {**firmware_only(), **lockstep(), **two_workers()}
