"""`rpl`: the lab PC's program from the command line.

rpl traj sin A1 F1 A2 F2 -o traj.tra
rpl traj circle [--r R] [--xc X] [--yc Y] [--tf T] [--elbow up|down] -o traj.tra
"""

from __future__ import annotations

import argparse
import sys

import traj
from traj import LabFileError, TrajectoryError


def _traj_sin(args) -> str:
    t = traj.sine(args.A1, args.F1, args.A2, args.F2)
    traj.write_tra(args.output, t)
    return f"wrote {args.output}: sine, {t.points} points per cycle (VI_PTS), {traj.FILE_ROWS} rows"


def _traj_circle(args) -> str:
    t = traj.circle(r=args.r, xc=args.xc, yc=args.yc, tf=args.tf, elbow=args.elbow)
    traj.write_tra(args.output, t)
    return f"wrote {args.output}: circle r = {args.r:g} m about ({args.xc:g}, {args.yc:g}) m, {t.points} points"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rpl",
        description="The lab PC's RPL program for the emulated NSK arm: trajectories, runs, the interactive shell.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    tp = sub.add_parser("traj", help="write a trajectory file (traj.tra)", description="Write traj.tra.")
    tsub = tp.add_subparsers(dest="kind", required=True, metavar="KIND")
    s = tsub.add_parser(
        "sin", help="the sine of Download_sin()", description="q_j = A_j sin(2 pi F_j t), Rpl.c's Download_sin()."
    )
    s.add_argument("A1", type=float, help="joint 1 amplitude [rad]")
    s.add_argument("F1", type=float, help="joint 1 frequency [Hz]")
    s.add_argument("A2", type=float, help="joint 2 amplitude [rad]")
    s.add_argument("F2", type=float, help="joint 2 frequency [Hz]")
    s.add_argument("-o", "--output", default="traj.tra", help="file to write (default traj.tra)")
    s.set_defaults(run=_traj_sin)
    c = tsub.add_parser(
        "circle", help="the circle of Section 5.1", description="End effector on a circle (Section 5.1)."
    )
    c.add_argument("--r", type=float, default=0.1, help="radius [m] (default 0.1)")
    c.add_argument("--xc", type=float, default=0.48, help="centre x [m] (default 0.48)")
    c.add_argument("--yc", type=float, default=0.0, help="centre y [m] (default 0)")
    c.add_argument("--tf", type=float, default=4.0, help="duration of one circle [s] (default 4)")
    c.add_argument("--elbow", choices=["up", "down"], default="down", help="elbow configuration (default down, q2 > 0)")
    c.add_argument("-o", "--output", default="traj.tra", help="file to write (default traj.tra)")
    c.set_defaults(run=_traj_circle)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        message = args.run(args)
    except (TrajectoryError, LabFileError, OSError) as exc:
        sys.stderr.write(f"rpl: {exc}\n")
        return 2
    if message:
        sys.stdout.write(message + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
