"""Read an imperfections sweep: for each imperfection, the 2-norm ratio
ACD / X (X = CT, AC, ACS) per link; the thesis says about 0.1-0.2.

python examples/imperfections.py DIR
"""

import csv
import sys


def main(folder: str) -> None:
    with open(f"{folder}/results.csv") as f:
        rows = list(csv.DictReader(f))
    by = {(r["controller"], r["faults"]): r for r in rows}
    faults = list(dict.fromkeys(r["faults"] for r in rows))
    print("| imperfection | ACD/CT link 1, 2 | ACD/AC link 1, 2 | ACD/ACS link 1, 2 |")
    print("|---|---|---|---|")
    for fault in faults:
        acd = by[("ACD", fault)]
        cells = []
        for other in ("CT", "AC", "ACS"):
            x = by[(other, fault)]
            if "ok" not in (acd["status"], x["status"]) or acd["status"] != "ok" or x["status"] != "ok":
                cells.append("stopped")
                continue
            cells.append(", ".join(f"{float(acd[f'norm{j}']) / float(x[f'norm{j}']):.2f}" for j in (1, 2)))
        print(f"| `{fault or 'none'}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "imperfections")
