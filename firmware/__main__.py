"""`python -m nsklab.firmware`: the address map of this firmware build.

python -m nsklab.firmware address-map [-o address.c]
"""

from __future__ import annotations

import argparse
import sys

from nsklab.firmware import address_c, write_address_c


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nsklab.firmware", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    amap = sub.add_parser("address-map", help="write the lab's address.c for this firmware build")
    amap.add_argument("-o", "--output", help="file to write (default: standard output)")
    args = parser.parse_args(argv)
    if args.output:
        write_address_c(args.output)
    else:
        sys.stdout.write(address_c())
    return 0


if __name__ == "__main__":
    sys.exit(main())
