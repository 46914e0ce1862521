"""ACD6 beside ACD on the emulated arm: the figures of firmware/README.md's
"ACD6: evaluation".

python examples/acd6_evaluation.py table      2-norms on the thesis's sine, 6 cycles, for
                                              nominal, scaled and random LuGre plants, and payloads
python examples/acd6_evaluation.py estimates  examples/acd6_estimates.png: ACD6's twelve estimates
                                              against the plant's values over the 6 cycles
python examples/acd6_evaluation.py slow       examples/acd6_estimates_slow.png: the same on a 0.1 rad sine,
                                              |qdot| <= 0.13 rad/s: through the Stribeck region
python examples/acd6_evaluation.py hour       720 cycles of the 5 s sine (one emulated hour): the
                                              range of every estimate, sampled every 10 s

Every run is `rpl run --controller ACD|ACD6 --traj sin --cycles 6` with the
plant's friction set through plant.lugre.linkN.* (the same as --set).
"""

from __future__ import annotations

import sys
import time

import numpy as np

import nsklab.host.core.experiment as experiment
from nsklab.host.core.spec import ExperimentSpec
from nsklab.plant.params import LUGRE_LINK1, LUGRE_LINK2

FIELDS = ("beta0", "beta1", "beta2", "fc", "fs", "ws")
ESTIMATE = dict(zip(FIELDS, ("VF_b0hat", "VF_b1hat", "VF_b2hat", "VF_Fchat", "VF_Fshat", "VF_wshat")))
NOMINAL = {1: LUGRE_LINK1, 2: LUGRE_LINK2}


def plant(factors) -> list[tuple[str, float]]:
    """--set pairs of the plant whose (link, field) is factors[(link, field)] x nominal (1 if absent)."""
    pairs = []
    for n, p in NOMINAL.items():
        pairs += [(f"plant.lugre.link{n}.{f}", getattr(p, f) * factors.get((n, f), 1.0)) for f in FIELDS]
    return pairs


def random_factors(seed: int) -> dict:
    """Each of the twelve parameters x a log-uniform factor in 0.5-2."""
    rng = np.random.default_rng(seed)
    return {(n, f): float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))) for n in (1, 2) for f in FIELDS}


def cases() -> list[tuple[str, dict, float]]:
    everything = [(n, f) for n in (1, 2) for f in FIELDS]
    rows = [("nominal", {}, 0.0)]
    rows += [(f"friction x{s:g}", dict.fromkeys(everything, s), 0.0) for s in (0.5, 2.0)]
    rows += [(f"random plant {seed}", random_factors(seed), 0.0) for seed in range(1, 6)]
    rows += [("payload 7.5 kg", {}, 7.5), ("payload 7.5 kg, friction x2", dict.fromkeys(everything, 2.0), 7.5)]
    rows += [("payload 10 kg", {}, 10.0)]
    return rows


def run(controller: str, factors: dict, payload: float = 0.0, cycles: int = 6, **kwargs):
    spec = ExperimentSpec(controller=controller, traj="sin", cycles=cycles, save_mode=5, payload=payload, **kwargs)
    return experiment.run(spec.with_settings(plant(factors)))


def _cell(result) -> str:
    text = f"{result.norm2[0]:.3f} / {result.norm2[1]:.3f}"
    return text + (" (safety stop)" if result.stopped else "")


def table() -> None:
    print("| plant | ACD 2-norm link 1 / 2 [rad] | ACD6 2-norm link 1 / 2 [rad] | ACD6 / ACD |")
    print("|---|---:|---:|---:|")
    for name, factors, payload in cases():
        acd, acd6 = run("ACD", factors, payload), run("ACD6", factors, payload)
        ratio = acd6.norm2 / acd.norm2
        print(f"| {name} | {_cell(acd)} | {_cell(acd6)} | {ratio[0]:.2f} / {ratio[1]:.2f} |")


def estimates(path: str = "examples/acd6_estimates.png", amp: float = 0.8) -> None:
    """ACD6's twelve estimates against the nominal plant's over 6 cycles of the sine of amplitude `amp` [rad]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    result = run("ACD6", {}, keep_estimates=True, amp=amp)
    t = np.arange(result.ticks_tracked) * experiment.TS
    fig, axes = plt.subplots(6, 2, figsize=(10, 12), sharex=True)
    for j, n in enumerate((1, 2)):
        for i, f in enumerate(FIELDS):
            ax = axes[i, j]
            ax.plot(t, result.estimates[f"{ESTIMATE[f]}{n}"], lw=0.9, label="ACD6 estimate")
            ax.axhline(getattr(NOMINAL[n], f), color="k", ls="--", lw=0.8, label="plant")
            ax.set_ylabel(f"{f}, link {n}")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"ACD6 on the {amp:g} rad, 0.2 Hz sine, nominal plant: the six LuGre estimates of each link from zero")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    print(f"wrote {path}")


def _long_run(controller: str, cycles: int, names: list[str], settings=()):
    """(result, CPU seconds, name -> values sampled every 10 s) of a long run."""
    seen = {name: [] for name in names}
    sessions = []
    original = experiment.Session

    def capturing(*args, **kwargs):  # the run's session, to read its firmware between ticks
        sessions.append(original(*args, **kwargs))
        return sessions[-1]

    def sample(done, total):
        for name in seen:
            seen[name].append(sessions[-1].fw[name])

    experiment.Session = capturing
    try:
        start = time.process_time()
        spec = ExperimentSpec(controller=controller, traj="sin", cycles=cycles, save_mode=5).with_settings(settings)
        result = experiment.run(spec, progress=sample)
        return result, time.process_time() - start, {name: np.array(v) for name, v in seen.items()}
    finally:
        experiment.Session = original


def hour(cycles: int = 720) -> None:
    """The range of every ACD6 estimate (and ACD's p_hat) over `cycles` cycles, sampled every 10 s."""
    p_hat = ["VF_p1", "VF_p2", "VF_p3"]
    for controller, names in (("ACD6", [f"{ESTIMATE[f]}{n}" for n in (1, 2) for f in FIELDS] + p_hat), ("ACD", p_hat)):
        result, cpu, seen = _long_run(controller, cycles, names)
        print(f"{controller}: {result.ticks_tracked} ticks ({result.ticks_tracked * experiment.TS / 60:.1f} min "
              f"emulated) in {cpu:.0f} s CPU, stop: {result.stopped}, 2-norm {result.norm2[0]:.3f} / "
              f"{result.norm2[1]:.3f}")  # fmt: skip
        for name, values in seen.items():
            print(f"  {name:10} first {values[0]:10.4g}  last {values[-1]:10.4g}  "
                  f"min {values.min():10.4g}  max {values.max():10.4g}")  # fmt: skip


if __name__ == "__main__":

    def slow():
        estimates("examples/acd6_estimates_slow.png", amp=0.1)

    commands = {"table": table, "estimates": estimates, "slow": slow, "hour": hour}
    commands[sys.argv[1] if len(sys.argv) > 1 else "table"]()
