"""`python -m firmware`: the address map, and a short demo of the firmware.

python -m firmware address-map [-o address.c]
python -m firmware demo [--impl c|reference]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from firmware import Firmware, address_c, write_address_c
from firmware.reference import ReferenceFirmware

C2R = 0.00004091


def demo(impl: str) -> int:
    """Track the thesis's sine (0.8 rad, 0.2 Hz) for one cycle with each
    tracking controller, against an arm that lags the reference, and print
    the firmware's per-cycle |error| sums and outputs."""
    make = Firmware if impl == "c" else ReferenceFirmware
    t = np.arange(2503) * 0.002
    w = 2 * np.pi * 0.2
    rows = 2500
    lag = np.round(0.8 * np.sin(w * t[:rows]) / C2R - 150 * np.cos(w * t[:rows])).astype(np.int32)
    pos = np.stack([lag, lag], axis=1)
    print(f"firmware demo ({impl}): one 5 s cycle of the 0.2 Hz sine per controller, arm lagging by 150 counts")
    print(f"{'controller':>12} {'VF_abs_err1':>12} {'VF_abs_err2':>12} {'max|u1|':>8} {'max|u2|':>8}")
    for flag, name in [(10, "PD"), (3, "CT"), (4, "AC"), (1, "ACS"), (2, "ACD"), (8, "CT+LuGre")]:
        fw = make()
        for j in (1, 2):
            fw.table(f"TF_q{j}")[:] = 0.8 * np.sin(w * t)
            fw.table(f"TF_dq{j}")[:] = 0.8 * w * np.cos(w * t)
            fw.table(f"TF_ddq{j}")[:] = -0.8 * w * w * np.sin(w * t)
        fw["VI_PTS"] = rows
        fw["VF_CYCNUM"] = 1
        fw["VF_controlflag"] = flag
        fw["Host_Trigger"] = 1.0
        u = fw.run(pos)
        print(f"{name:>12} {fw['VF_abs_err1']:12.4f} {fw['VF_abs_err2']:12.4f} "
              f"{np.abs(u[:, 0]).max():8d} {np.abs(u[:, 1]).max():8d}")  # fmt: skip
    print("(closed-loop runs with the plant arrive with the rpl shell; see README)")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m firmware", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    amap = sub.add_parser("address-map", help="write the lab's address.c for this firmware build")
    amap.add_argument("-o", "--output", help="file to write (default: standard output)")
    dem = sub.add_parser("demo", help="drive the firmware through every tracking controller")
    dem.add_argument("--impl", choices=["c", "reference"], default="c")
    args = parser.parse_args(argv)
    if args.command == "address-map":
        if args.output:
            write_address_c(args.output)
        else:
            sys.stdout.write(address_c())
        return 0
    return demo(args.impl)


if __name__ == "__main__":
    sys.exit(main())
