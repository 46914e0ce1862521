"""Plant speed and accuracy: us per arm.step() for each friction model, and
for LuGre the error against solve_ivp and the cost of each sub-step setting."""

from __future__ import annotations

import sys
import time

import numpy as np

from nsklab.plant import MODELS, NSKArm


def _us_per_step(arm, n=2000, repeats=7) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            arm.step(300, -50)
        best = min(best, time.perf_counter() - t0)
        arm.reset()
    return best / n * 1e6


def run() -> dict[str, float]:
    figures = {f"step(), {name}, default [us]": _us_per_step(NSKArm(friction=name)) for name in MODELS}
    try:
        from nsklab.plant.reference import simulate, varied_torques
    except ImportError:  # scipy is a test dependency
        return figures
    torques = varied_torques(1000)
    reference = simulate(torques, "lugre")[:2]
    for substeps in (1, 2, 4, 8):
        arm = NSKArm(substeps=substeps)
        for u1, u2 in torques:
            arm.step(int(u1), int(u2))
        label = f"LuGre, {substeps} sub-step(s)"
        figures[f"{label}: |q - solve_ivp| after 2 s [urad]"] = np.abs(arm.q - reference).max() * 1e6
        figures[f"{label}: step() [us]"] = _us_per_step(NSKArm(substeps=substeps), n=1000)
    return figures


if __name__ == "__main__":
    for name, value in run().items():
        sys.stdout.write(f"{name:60s} {value:10.3f}\n")
