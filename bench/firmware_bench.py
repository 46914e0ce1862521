"""Firmware speed: C control() in a C loop (against the seed's own code
compiled the same way), fw.tick() from Python, fw.run() per tick, and the
reference's tick."""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from nsklab.firmware import Firmware
from nsklab.firmware._build import COMPILE_FLAGS
from nsklab.firmware.reference import ReferenceFirmware

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEED_FLAGS = ["-std=gnu89", "-O2", "-ffp-contract=off", "-fno-fast-math", "-w"]


def _build_loop(tmp, firmware_source, firmware_flags, loop_source) -> str:
    """A C timing loop; the firmware source (a file, or a list: servo.c and
    its laws) is compiled with its own flags, the loop with the firmware's
    pinned flags."""
    exe = os.path.join(tmp, "loop")
    includes = ["-I", os.path.join(ROOT, "firmware"), "-I", os.path.join(ROOT, "bench", "c")]
    objects = []
    sources = [firmware_source] if isinstance(firmware_source, str) else list(firmware_source)
    units = [(source, firmware_flags) for source in sources] + [(loop_source, COMPILE_FLAGS)]
    for n, (source, flags) in enumerate(units):
        objects.append(os.path.join(tmp, f"{n}.o"))
        subprocess.run(["gcc", *flags, *includes, "-c", source, "-o", objects[-1]], check=True)
    subprocess.run(["gcc", *objects, "-o", exe, "-lm"], check=True)
    return exe


def _instructions_per_tick(exe) -> float:
    """Instructions per tick under callgrind (repeatable, unlike wall time on
    a shared machine): the difference of two run lengths cancels the setup."""
    if shutil.which("valgrind") is None:
        return float("nan")
    counts = []
    for ticks in (20_000, 120_000):
        out = subprocess.run(
            ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", exe, str(ticks)],
            check=True, capture_output=True, text=True,
        ).stderr  # fmt: skip
        counts.append(int(re.search(r"Collected : (\d+)", out).group(1)))
    return (counts[1] - counts[0]) / 100_000


def _c_loops(pairs, ticks=2_000_000, repeats=9) -> dict[str, float]:
    """Best-of ns per tick of each loop, the loops run alternately so that a
    busy moment of the machine hits all of them alike."""
    with tempfile.TemporaryDirectory() as tmp:
        exes = {}
        for name, (source, flags, loop) in pairs.items():
            os.makedirs(os.path.join(tmp, str(len(exes))))
            exes[name] = _build_loop(os.path.join(tmp, str(len(exes))), source, flags, loop)
        best = {name: float("inf") for name in exes}
        for _ in range(repeats):
            for name, exe in exes.items():
                out = subprocess.run([exe, str(ticks)], check=True, capture_output=True, text=True).stdout
                best[name] = min(best[name], float(out.split()[0]))
        figures = {}
        for name, exe in exes.items():
            figures[f"{name} [ns/tick]"] = best[name]
            figures[f"{name} [instructions/tick]"] = _instructions_per_tick(exe)
        return figures


def seed_loop_ns(ticks=2_000_000, repeats=5) -> float:
    """The seed's own servo.c control(), ACD, in a plain C loop [ns/tick]:
    the yardstick every speed figure is divided by, measured in the same run."""
    loops = os.path.join(ROOT, "bench", "c")
    seed_c = os.path.join(ROOT, "tests", "seed", "servo_seed.c")
    with tempfile.TemporaryDirectory() as tmp:
        exe = _build_loop(tmp, seed_c, SEED_FLAGS, os.path.join(loops, "loop_seed.c"))
        runs = [subprocess.run([exe, str(ticks)], check=True, capture_output=True, text=True) for _ in range(repeats)]
        return min(float(r.stdout.split()[0]) for r in runs)


def _sine_firmware(impl):
    fw = impl()
    t = np.arange(2503) * 0.002
    w = 2 * np.pi * 0.2
    for j in (1, 2):
        fw.table(f"TF_q{j}")[:] = 0.8 * np.sin(w * t)
        fw.table(f"TF_dq{j}")[:] = 0.8 * w * np.cos(w * t)
        fw.table(f"TF_ddq{j}")[:] = -0.8 * w * w * np.sin(w * t)
    fw["VI_PTS"] = 2500
    fw["VF_CYCNUM"] = 1e9
    fw["VF_controlflag"] = 2
    fw["Host_Trigger"] = 1.0
    return fw


def _positions(n):
    t = (np.arange(n) % 2500) * 0.002
    w = 2 * np.pi * 0.2
    counts = np.round(0.8 * np.sin(w * t) / 0.00004091 - 150 * np.cos(w * t)).astype(np.int32)
    return np.stack([counts, counts], axis=1)


def _best(fn, repeats=5):
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run() -> dict[str, float]:
    loops = os.path.join(ROOT, "bench", "c")
    firmware_c = [os.path.join(ROOT, "firmware", "servo.c"),
                  *sorted(glob.glob(os.path.join(ROOT, "firmware", "laws", "*.c")))]  # fmt: skip
    seed_c = os.path.join(ROOT, "tests", "seed", "servo_seed.c")
    figures = _c_loops(
        {
            "C control(), ACD, C loop": (firmware_c, COMPILE_FLAGS, os.path.join(loops, "loop_firmware.c")),
            "seed servo.c, same flags": (seed_c, SEED_FLAGS, os.path.join(loops, "loop_seed.c")),
        }
    )
    fw = _sine_firmware(Firmware)
    pos = _positions(100_000)
    ticks = [(int(a), int(b)) for a, b in pos[:50_000]]

    def python_ticks():
        tick = fw.tick
        for a, b in ticks:
            tick(a, b)

    figures["fw.tick() from Python [us/call]"] = _best(python_ticks) / len(ticks) * 1e6
    figures["fw.run(), 1e5 ticks [us/tick]"] = _best(lambda: fw.run(pos)) / len(pos) * 1e6
    ref = _sine_firmware(ReferenceFirmware)
    figures["reference tick [us/tick]"] = _best(lambda: ref.run(pos[:3000]), repeats=3) / 3000 * 1e6
    return figures


if __name__ == "__main__":
    for name, value in run().items():
        sys.stdout.write(f"{name:48s} {value:10.3f}\n")
