"""Read a plant_variation sweep: for each random plant, the 2-norm ratios
ACD/CT and ACD/AC per link, and the plants where "ACD about one fifth of CT
and AC" holds (every ratio within 0.1-0.33, the report's criterion).

python examples/plant_variation.py DIR
"""

import csv
import sys
from collections import defaultdict

import numpy as np


def main(folder: str) -> None:
    with open(f"{folder}/results.csv") as f:
        rows = list(csv.DictReader(f))
    params = [k for k in rows[0] if k.startswith("plant.")]
    plants = defaultdict(dict)
    for r in rows:
        if r["status"] != "ok":
            continue
        key = tuple(r[p] for p in params)
        plants[key][r["controller"]] = (float(r["norm1"]), float(r["norm2"]))
    ratios, holds, keys = [], [], []
    for key, by in plants.items():
        if not {"ACD", "CT", "AC"} <= set(by):
            continue
        rs = [by["ACD"][j] / by[other][j] for other in ("CT", "AC") for j in (0, 1)]
        ratios.append(rs)
        keys.append(key)
        if all(0.1 <= x <= 0.33 for x in rs):
            holds.append(key)
    ratios = np.array(ratios)
    print(
        f"{len(ratios)} plants; ACD/CT link 1 {np.median(ratios[:, 0]):.2f}, link 2 {np.median(ratios[:, 1]):.2f}; "
        f"ACD/AC link 1 {np.median(ratios[:, 2]):.2f}, link 2 {np.median(ratios[:, 3]):.2f} (medians)"
    )
    print(
        f"lowest ratios: ACD/CT {ratios[:, 0].min():.2f}, {ratios[:, 1].min():.2f}; "
        f"ACD/AC {ratios[:, 2].min():.2f}, {ratios[:, 3].min():.2f}"
    )
    print(f"'ACD about a fifth of CT and AC' on both links holds for {len(holds)} of {len(ratios)} plants")
    for j, link in ((0, 1), (1, 2)):
        fifth = np.all((ratios[:, [j, j + 2]] >= 0.1) & (ratios[:, [j, j + 2]] <= 0.33), axis=1)
        print(f"  on link {link} alone: {int(fifth.sum())} plants")
        if fifth.any():
            values = np.array([[float(v) for v in k] for k in keys])
            for n, p in enumerate(params):
                print(f"    {p}: mean {values[fifth, n].mean():.3g} there, {values[:, n].mean():.3g} over all")
    if holds:
        all_values = np.array([[float(v) for v in k] for k in plants], dtype=float)
        held = np.array([[float(v) for v in k] for k in holds], dtype=float)
        for n, p in enumerate(params):
            print(f"  {p}: {held[:, n].mean():.3g} where it holds, {all_values[:, n].mean():.3g} over all")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "plant_variation")
