"""`rpl identify thesis`: Section 5.4's identification on the emulated arm,
its table, DIR/identified.json, DIR/identified.md and the figures (like
Figures 5.4-5.9: friction against velocity with the fit, the gamma fit for
ws, torque against position in pre-sliding for beta0)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from nsklab.host.identify.thesis import SEED, identify_link
from nsklab.traj.atomic import write_text

UNITS = {"fc": "N m", "fs": "N m", "ws": "rad/s", "beta0": "N m/rad", "beta1": "N m s/rad", "beta2": "N m s/rad"}


def identify(links, lugre, noise: float = 0.0, out=None, true_given: bool = False) -> tuple[str, list[str]]:
    results = {link: identify_link(link, lugre, noise) for link in links}
    against = "true" if true_given else "seed"
    lines = [f"{'':6} {'parameter':>9} {against:>12} {'identified':>12} {'95 % CI':>12} {'error':>8}"]
    doc = {
        "method": "thesis (Section 5.4: four experiments a link)",
        "noise_counts": noise,
        "experiment": "sinusoidal torque, break-away ramps, constant velocities under PD, pre-sliding sine",
    }
    for link, r in results.items():
        reference = lugre[link - 1] if true_given else SEED[link]
        entry = {}
        for name, e in r.estimates.items():
            ref = getattr(reference, name)
            ci = "+-" + format(e.ci95, ".3g")
            error = 100 * (e.value - ref) / ref
            lines.append(f"{'link ' + str(link):6} {name:>9} {ref:12.5g} {e.value:12.5g} {ci:>12} {error:+7.1f}%")
            entry[name] = {"value": float(e.value), "ci95": float(e.ci95), "unit": UNITS[name]}
        entry["beta1"] = {"value": None, "ci95": None, "unit": UNITS["beta1"],
                          "note": "not identified by this method (nor by the seed)"}  # fmt: skip
        doc[f"link{link}"] = entry
    table = "\n".join(lines)
    written = []
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        ident = {
            k: ({n: v for n, v in d.items() if n != "beta1"} if k.startswith("link") else d) for k, d in doc.items()
        }
        write_text(out / "identified.json", json.dumps(ident, indent=2) + "\n")
        write_text(out / "identified.md", "# Friction identification (Section 5.4)\n\n```\n" + table + "\n```\n")
        written = ["identified.json", "identified.md", *_figures(out, results)]
    return table, written


def _figures(out: Path, results) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for link, r in results.items():
        e, d = r.estimates, r.data
        fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
        cv = d["coulomb_viscous"]
        ax[0].plot(cv["v"], cv["f"], ".", ms=1.5, label="tau - J qdd")
        v = np.linspace(cv["v"].min(), cv["v"].max(), 200)
        ax[0].plot(v, e["fc"].value * np.sign(v) + e["beta2"].value * v, "r", label="Fc sgn(v) + beta2 v")
        st = d["stribeck"]
        ax[0].plot(st["v"], st["f"], "ko", ms=3, label="steady, slow motion")
        ax[0].set(xlabel="q_dot [rad/s]", ylabel="friction [N m]", title=f"link {link}: friction against velocity")
        ax[0].legend(fontsize=7)
        ax[1].plot(st["v_used"] ** 2, st["gamma"], "ko")
        x = np.linspace(0, (st["v_used"] ** 2).max() if len(st["v_used"]) else 1, 50)
        ax[1].plot(x, -x / e["ws"].value ** 2, "r")
        ax[1].set(xlabel="v^2 [rad^2/s^2]", ylabel="gamma", title=f"gamma fit: ws = {e['ws'].value:.4g} rad/s")
        ps = d["presliding"]
        ax[2].plot(ps["q"] * 1e3, ps["tau"], ".", ms=1.5)
        ax[2].plot(ps["q"] * 1e3, e["beta0"].value * ps["z"] + ps["intercept"], "r", lw=0.8,
                   label="beta0 z + c (LuGre's pre-sliding loop)")  # fmt: skip
        ax[2].legend(fontsize=7)
        ax[2].set(
            xlabel="displacement [mrad]", ylabel="torque [N m]", title=f"pre-sliding: beta0 = {e['beta0'].value:.4g}"
        )
        fig.tight_layout()
        name = f"identify_link{link}.png"
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        names.append(name)
    return names
