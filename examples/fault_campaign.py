"""Read a fault_campaign sweep: for each controller and fault, the 2-norm of
the tracking error (both links summed in quadrature) over the saved cycles as
a ratio to the same controller's fault-free run, or the tick of the safety
stop; a table (Markdown) and a heat map.

python examples/fault_campaign.py DIR      (writes DIR/fault_campaign.md, DIR/fault_campaign.png)
"""

import csv
import math
import sys
from pathlib import Path


def main(folder: str) -> None:
    folder = Path(folder)
    with open(folder / "results.csv") as f:
        rows = list(csv.DictReader(f))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    faults = list(dict.fromkeys(r["faults"] for r in rows))
    cell = {}
    for r in rows:
        norm = math.hypot(float(r["norm1"]), float(r["norm2"]))
        cell[(r["controller"], r["faults"])] = (norm, r["status"])
    ratios, lines = {}, ["| fault | " + " | ".join(controllers) + " |", "|---|" + "---:|" * len(controllers)]
    for fault in faults:
        out = []
        for c in controllers:
            norm, status = cell[(c, fault)]
            base = cell[(c, "")][0]
            if status != "ok":
                out.append(status.replace("stopped at tick", "stop @"))
                ratios[(c, fault)] = None
            else:
                ratios[(c, fault)] = norm / base
                out.append(f"{norm / base:.2f}")
        lines.append(f"| `{fault or 'none'}` | " + " | ".join(out) + " |")
    text = "\n".join(lines) + "\n"
    (folder / "fault_campaign.md").write_text(text)
    sys.stdout.write(text)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grid = np.array([[np.nan if ratios[(c, f)] is None else math.log10(ratios[(c, f)]) for c in controllers]
                     for f in faults])  # fmt: skip
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    image = ax.imshow(grid, cmap="magma_r", aspect="auto", vmin=0, vmax=max(1.0, np.nanmax(grid)))
    ax.set_xticks(range(len(controllers)), controllers)
    ax.set_yticks(range(len(faults)), [f or "none" for f in faults], fontsize=8)
    for i, f in enumerate(faults):
        for k, c in enumerate(controllers):
            r = ratios[(c, f)]
            ax.text(k, i, "stop" if r is None else f"{r:.1f}", ha="center", va="center", fontsize=7,
                    color="white" if r is not None and math.log10(r) > 0.6 else "black")  # fmt: skip
    ax.set_title("2-norm of e over the saved cycles / the fault-free run's\n(blank: stopped for safety)")
    ax.set_xlabel("controller")
    ax.set_ylabel("fault (from 2 s into the saved cycles)")
    fig.colorbar(image, ax=ax, label="log10 of the ratio [-]")
    fig.tight_layout()
    fig.savefig(folder / "fault_campaign.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fault_campaign")
