"""`rpl`: the lab PC's program from the command line.

rpl shell [--workdir DIR] [--speed X|max] [--impl c|reference]    the interactive lab PC
rpl run --controller ACD --traj sin --cycles 6 --save 5 --out aaact.c [--set NAME=VALUE]    headless
rpl run --list-parameters                        every name --set takes
rpl init DIR                                     a working set of lab files
rpl traj sin A1 F1 A2 F2 -o traj.tra
rpl traj circle [--r R] [--xc X] [--yc Y] [--tf T] [--elbow up|down] -o traj.tra
rpl replay LOG [--check|--lab|--play] [--impl c|reference|both]
rpl sweep SPEC.toml --out DIR [--workers K] [--chunk N]; rpl sweep DIR --show ROW
rpl identify thesis [--link 1|2|both] [--true PARAMS.json] [--noise COUNTS] [--out DIR]
rpl identify oneshot [--from-log aaact.c] [--true PARAMS.json] [--noise COUNTS] [--rigid-body] [--out DIR]
rpl plot LOG [--out DIR] [--show]
rpl report [--out DIR] [--cycles N]

Exit status: 0 done; 1 replay found a difference or a mixed set; 2 refused
(bad input, one line naming the source; nothing ran or was written); 3 a
run stopped for safety (what was saved is kept); 4 an upload that could not
be written (its data kept in the rescue file named); 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
import time

from nsklab import traj
from nsklab.traj import LabFileError, TrajectoryError

# Exit status of every command (README, "Reliability").
EXIT_OK = 0
EXIT_DIFFERS = 1  # rpl replay: a difference, or a mixed set
EXIT_REFUSED = 2  # bad input, refused before anything ran or was written
EXIT_SAFETY = 3  # rpl run: stopped for safety (arm inactive); what was saved is kept
EXIT_RESCUED = 4  # the upload could not be written; the data is in the rescue file named
EXIT_INTERRUPTED = 130  # Ctrl-C; what was saved is kept


def _traj_sin(args) -> str:
    t = traj.sine(args.A1, args.F1, args.A2, args.F2)
    traj.write_tra(args.output, t)
    return f"wrote {args.output}: sine, {t.points} points per cycle (VI_PTS), {traj.FILE_ROWS} rows"


def _traj_circle(args) -> str:
    t = traj.circle(r=args.r, xc=args.xc, yc=args.yc, tf=args.tf, elbow=args.elbow)
    traj.write_tra(args.output, t)
    return f"wrote {args.output}: circle r = {args.r:g} m about ({args.xc:g}, {args.yc:g}) m, {t.points} points"


def _speed(text: str):
    if text == "max":
        return None
    from nsklab.host.core.executive import Pacer

    try:
        value = float(text)
        Pacer(value)  # the executive's own bounds
    except ValueError as exc:
        message = str(exc) if "speed" in str(exc) else f"speed must be a number (times real time) or 'max': {text!r}"
        raise argparse.ArgumentTypeError(message) from None
    return value


class UsageError(Exception):
    """A mistake on the command line (one line, exit 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse, with a mistake as one line instead of the usage text and a second line."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _init(args) -> str:
    from nsklab.host.lab.pc import init_workdir

    written = init_workdir(args.folder, overwrite=args.force)
    kept = "" if args.force else " (existing files kept; --force rewrites them)"
    return f"{args.folder}: wrote {', '.join(written) if written else 'nothing'}{kept}"


def _setting(text: str) -> tuple[str, object]:
    """`--set NAME=VALUE`: a number, or a word for controller, traj, friction."""
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise argparse.ArgumentTypeError(f"--set takes NAME=VALUE (e.g. VF_kp1=2040 or plant.p1=3.6), got {text!r}")
    if name in ("controller", "traj", "friction"):
        return name, value
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--set {name}: {value!r} is not a number") from None
    return name, int(number) if number.is_integer() and name in ("cycles", "save_mode", "plant.substeps") else number


def _list_parameters() -> str:
    from nsklab.host.core.spec import parameter_names

    rows = parameter_names()
    width = max(len(n) for n, _ in rows)
    return "\n".join(f"{n:<{width}}  {what}" for n, what in rows)


class ProgressBar:
    """`rpl run`'s progress on a terminal (standard error): ticks done,
    ticks per second and the time left; nothing when it is not a terminal."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.shown = stream.isatty()
        self.start = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if not self.shown or total <= 0:
            return
        elapsed = max(time.perf_counter() - self.start, 1e-9)
        rate = done / elapsed
        left = (total - done) / rate if rate > 0 else float("inf")
        bar = "#" * int(30 * done / total)
        self.stream.write(f"\r[{bar:<30}] {100 * done / total:5.1f}% {done}/{total} ticks, {rate:,.0f} ticks/s, "
                          f"{left:,.0f} s left ")  # fmt: skip
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\r" + " " * 100 + "\r")
            self.stream.flush()


def _run(args) -> str | int:
    if args.list_parameters:
        return _list_parameters()
    import signal

    from nsklab.host.core.controllers import FLAG_NAMES
    from nsklab.host.core.spec import ExperimentSpec
    from nsklab.host.lab.pc import UploadFailed, run_in_workdir

    spec = ExperimentSpec(
        controller=args.controller, traj=args.traj, amp=args.amp, freq=args.freq, cycles=args.cycles,
        warmup_cycles=args.warmup, seed=args.seed,
        save_mode=args.save, points=args.points, payload=args.payload, payload_at=args.payload_at,
        friction=args.friction,
        speed=args.speed, impl=args.impl,
    ).with_settings(args.set)  # fmt: skip
    if args.friction_params or args.plant_friction:
        from nsklab.host.identify.files import firmware_settings, plant_settings, read_lugre

        pairs = plant_settings(read_lugre(args.plant_friction)) if args.plant_friction else []
        pairs += firmware_settings(read_lugre(args.friction_params)) if args.friction_params else []
        spec = spec.with_settings(pairs + list(args.set))  # --set still has the last word
    bar, interrupt = ProgressBar(), {"asked": False}

    def progress(done, total):
        bar(done, total)
        if interrupt["asked"]:
            raise KeyboardInterrupt  # between two ticks: the run ends cleanly

    def on_sigint(signum, frame):
        interrupt["asked"] = True

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        result = run_in_workdir(args.workdir, spec, out=args.out, upload=not args.no_upload, progress=progress)
    except UploadFailed as exc:
        sys.stderr.write(f"rpl: {exc}\n")
        return EXIT_RESCUED
    finally:
        signal.signal(signal.SIGINT, previous)
        bar.close()
    where = (
        f"{result.upload.records} records of save mode {result.upload.mode} in {result.upload.path} "
        f"(table in {result.upload.reference})"
        if result.upload is not None
        else "no lab files written (--no-upload)"
    )
    ran = f"{result.cycles} cycles of {result.points} points"
    if not result.complete:
        ran = f"{result.ticks_tracked} of {result.cycles * result.points} tracking ticks ({ran})"
    lines = [
        f"{FLAG_NAMES.get(result.controller, result.controller)} on {result.trajectory.get('kind')}: {ran}, {where}",
        f"{'joint':>6} {'2-norm of e [rad]':>18} {'max |e| [rad]':>14}",
    ]
    for j in range(2):
        lines.append(f"{j + 1:>6} {result.norm2[j]:18.6f} {result.max_abs[j]:14.6f}")
    pace = result.pacing
    if args.speed is not None:
        lines.append(
            f"pacing: {pace['late']} of {pace['ticks']} ticks late by more than a tick, worst {pace['worst_ms']:.2f} ms"
        )
    sys.stdout.write("\n".join(lines) + "\n")
    if result.stopped:
        sys.stderr.write(
            f"rpl: run stopped for safety at {result.stopped}; the arm is inactive (zero torque), "
            f"the statistics and the upload cover the {result.ticks_tracked} tracking ticks before\n"
        )
        return EXIT_SAFETY
    if result.interrupted:
        sys.stderr.write(f"rpl: interrupted after {result.ticks_tracked} tracking ticks; what was saved is kept\n")
        return EXIT_INTERRUPTED
    return EXIT_OK


def _replay(args) -> str:
    from nsklab.host.analysis import replay

    if args.lab:
        from nsklab.host.analysis.lab_replay import check_lab

        impl = "c" if args.impl == "both" else args.impl
        result = check_lab(args.log, mode=args.save_mode, controller=args.controller, impl=impl)
        print(result.describe(args.log))
        return EXIT_OK if result.ok else EXIT_DIFFERS
    if args.play:
        from nsklab.host.shell.play import play

        return play(args.log, speed=args.speed)
    impl = args.impl
    results = replay.check(args.log, impl)
    text, status = replay.describe(results, args.log)
    print(text)
    return status


def _sweep(args) -> str | int:
    from nsklab.host.batch import sweep

    if args.show is not None:
        return sweep.show(args.spec, args.show)
    if args.out is None:
        raise ValueError("rpl sweep SPEC.toml needs --out DIR (the folder for results.csv and sweep.json)")
    start = time.perf_counter()
    shown = sys.stderr.isatty()

    def progress(done, total, instance_ticks, wall):
        if shown:
            rate = instance_ticks / wall if wall > 0 else 0.0
            left = wall / done * (total - done) if done else float("inf")
            sys.stderr.write(f"\r{done}/{total} points, {rate:,.0f} instance-ticks/s, {left:,.0f} s left ")
            sys.stderr.flush()

    summary = sweep.run_sweep(args.spec, args.out, workers=args.workers, chunk=args.chunk, progress=progress,
                              workdir=args.workdir, dask=args.dask, resume=args.resume, yes=args.yes)  # fmt: skip
    if shown:
        sys.stderr.write("\r" + " " * 80 + "\r")
    rate, resumed = summary["instance_ticks_per_s"], summary["resumed_points"]
    figures = "".join(f", {args.out}/{f}" for f in summary["figures"])
    how = summary["engine"] + (f", {resumed} points resumed" if resumed else "")
    speed = f", {rate:,.0f} instance-ticks/s" if rate else ""
    return (
        f"{summary['points']} points in {summary['chunks']} chunks ({how}), {time.perf_counter() - start:.1f} s"
        f"{speed}: {args.out}/results.csv, {args.out}/sweep.json{figures}"
    )


def _identify(args) -> str:
    from nsklab.host.identify.files import read_lugre
    from nsklab.host.identify.report import identify
    from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2

    lugre = read_lugre(args.true) if args.true else (LUGRE_LINK1, LUGRE_LINK2)
    if not (args.noise >= 0 and args.noise == args.noise and args.noise < 1e3):
        raise ValueError(f"--noise takes a number of counts >= 0, got {args.noise!r}")
    links = (1, 2) if args.link == "both" else (int(args.link),)
    if args.method == "oneshot":
        from nsklab.host.identify.oneshot import SAVE_MODES
        from nsklab.host.identify.report import identify_oneshot

        if args.from_log is not None and args.noise:
            raise ValueError("--from-log estimates from a log as it is: --noise belongs to the emulated experiment "
                             "(leave it out, or leave out --from-log)")  # fmt: skip
        if args.save_mode is not None and args.save_mode not in SAVE_MODES:
            raise ValueError(f"--save-mode {args.save_mode}: oneshot reads save mode 0 or 6 (err, dq and u)")
        table, written = identify_oneshot(
            links, lugre, args.noise, args.out, true_given=bool(args.true), from_log=args.from_log,
            save_mode=args.save_mode, controller=args.controller, rigid_body=args.rigid_body, seed=args.seed,
        )  # fmt: skip
    else:
        for option in ("from_log", "save_mode", "rigid_body"):
            if getattr(args, option):
                raise ValueError(f"--{option.replace('_', '-')} belongs to rpl identify oneshot, not thesis")
        table, written = identify(links, lugre, args.noise, args.out, true_given=bool(args.true))
    return table + (f"\nwrote {', '.join(f'{args.out}/{w}' for w in written)}" if written else "")


def _plot(args) -> str:
    from nsklab.host.analysis.plots import plot_log

    written = plot_log(args.log, out=args.out, mode=args.save_mode, show=args.show)
    return "wrote " + ", ".join(written) if written else f"{args.log}: nothing to plot in this save mode"


def _report(args) -> str:
    from nsklab.host.analysis.report import run_report

    return run_report(args.out, cycles=args.cycles)


def _shell(args) -> str:
    from nsklab.host.shell import run_shell

    return run_shell(args.workdir, speed=args.speed, impl=args.impl, friction=args.friction)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rpl",
        description="The lab PC's RPL program for the emulated NSK arm: the interactive shell, headless runs, "
        "trajectories and lab files, replay of saved logs, plots, the thesis's experiment report, sweeps of many "
        "experiments and friction identification.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sh = sub.add_parser("shell", help="the interactive lab PC (F-keys, F12, strip chart)",
                        description="The lab PC: F1-F10 select controllers, F12 saves, commands with completion; "
                        "'help' inside lists them.")  # fmt: skip
    sh.add_argument("--workdir", default=".", help="working folder with the lab files (default .; written when empty)")
    sh.add_argument("--speed", type=_speed, default=1.0, help="times real time, or 'max' (default 1)")
    sh.add_argument("--impl", choices=["c", "reference"], default="c", help="firmware implementation (default c)")
    sh.add_argument("--friction", default="lugre", help="plant friction model (default lugre)")
    sh.set_defaults(run=_shell)

    rn = sub.add_parser(
        "run",
        help="run an experiment headless and upload it",
        description="The lab's experiment without a terminal: the arm at rest at the trajectory's first point, "
        "the working folder's addresss.c, saving from the first tick, upload.",
    )
    rn.add_argument("--controller", default="ACD", help="PD, CT, AC, ACS, ACD, CTL (CT + LuGre) or a seed number")
    rn.add_argument("--traj", default="sin", help="sin, circle, or a traj.tra file (default sin)")
    rn.add_argument("--points", type=int, default=None,
                    help="VI_PTS of a traj.tra file (default: its traj.tra.json, else Rpl.c's nPts, 2000)")  # fmt: skip
    rn.add_argument("--amp", type=float, default=0.8, help="sine amplitude, both joints [rad] (default 0.8)")
    rn.add_argument("--freq", type=float, default=0.2, help="sine frequency, both joints [Hz] (default 0.2)")
    rn.add_argument("--cycles", type=int, default=6, help="cycles to track (default 6)")
    rn.add_argument("--warmup", type=int, default=0, help="cycles tracked first without saving (default 0)")
    rn.add_argument("--seed", type=int, default=0, help="seed of the resolver noise, plant.resolver_noise (default 0)")
    rn.add_argument("--save", type=int, default=5, help="save mode 0-18 (default 5: err1, err2)")
    rn.add_argument(
        "--out",
        default="aaact.c",
        help="upload file (default aaact.c, its table aaaref.c; NAME.aaaref.c for another NAME)",
    )
    rn.add_argument("--payload", type=float, default=0.0, help="payload at the end effector [kg] (default 0)")
    rn.add_argument("--payload-at", type=float, default=None, help="step the payload in at this time [s] of the run")
    rn.add_argument("--friction", default="lugre", help="plant friction model (default lugre)")
    rn.add_argument("--workdir", default=".", help="working folder (default .; missing lab files are written)")
    rn.add_argument("--speed", type=_speed, default=None, help="times real time, or max (default max)")
    rn.add_argument("--impl", choices=["c", "reference"], default="c", help="firmware implementation (default c)")
    rn.add_argument("--set", type=_setting, action="append", default=[], metavar="NAME=VALUE",
                    help="any parameter: a firmware variable (VF_kp1=2040) or the plant's (plant.p1=3.6, "
                    "plant.lugre.link1.fs=9); repeatable; --list-parameters lists the names")  # fmt: skip
    rn.add_argument("--list-parameters", action="store_true", help="list every name --set takes, and exit")
    rn.add_argument("--no-upload", action="store_true", help="run only: write no lab files")
    rn.add_argument("--friction-params", default=None, metavar="PARAMS.json",
                    help="identified LuGre parameters into the firmware's Fc, Fs, inv_vs of both links")  # fmt: skip
    rn.add_argument("--plant-friction", default=None, metavar="PARAMS.json",
                    help="the emulated plant's LuGre parameters (identified.json's schema)")  # fmt: skip
    rn.set_defaults(run=_run)

    rp = sub.add_parser(
        "replay",
        help="re-run the firmware on a saved log and compare (--check), or play it back (--play)",
        description="--check (the default): re-run the firmware on what an emulator upload recorded and compare "
        "every uploaded column, record by record; exit 1 on any difference.  --lab: a lab log without a record "
        "(aaact.c, aaaref.c, addresss.c).  --play: play the log back through the shell's display.",
    )
    rp.add_argument("log", help="the upload (aaact.c); its sidecar aaact.c.json and record sit beside it")
    mode = rp.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="replay and compare (default)")
    mode.add_argument("--play", action="store_true", help="play the log back with the live display")
    mode.add_argument("--lab", action="store_true", help="a lab log with no record: rebuild positions from errors")
    rp.add_argument("--impl", choices=["c", "reference", "both"], default="c", help="firmware to re-run (default c)")
    rp.add_argument("--speed", type=_speed, default=1.0, help="--play pacing: times real time or max (default 1)")
    rp.add_argument(
        "--save-mode",
        type=int,
        default=None,
        help="--lab: the log's save mode (default: aaa.c's beside the log, else the columns' one mode)",
    )
    rp.add_argument(
        "--controller",
        type=float,
        default=None,
        help="--lab: the controller that ran (default: aaa.c's ctr beside the log)",
    )
    rp.set_defaults(run=_replay)

    sw = sub.add_parser("sweep", help="many experiments in lock-step batches: results.csv, sweep.json",
                        description="Run the [base] experiment over the [grid] and the [random] draws of a TOML "
                        "spec (nsklab.host.batch.sweep); --show DIR ROW prints the rpl run of one row.")  # fmt: skip
    sw.add_argument("spec", help="the sweep's TOML spec (with --show: the sweep's folder)")
    sw.add_argument("--out", default=None, help="folder for results.csv and sweep.json")
    sw.add_argument("--show", type=int, default=None, metavar="ROW", help="print the rpl run command of ROW")
    sw.add_argument("--workers", type=int, default=1, help="local processes (default 1: in this process)")
    sw.add_argument("--chunk", type=int, default=1000, help="instances a batch at most (default 1000: about 190 MB)")
    sw.add_argument("--workdir", default=".", help="where traj.tra files of the spec are (default .)")
    sw.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="send the chunks to a Dask scheduler at ADDRESS, or 'local' for a LocalCluster")  # fmt: skip
    sw.add_argument("--resume", action="store_true", help="run only the chunks DIR/chunks does not hold yet")
    sw.add_argument("--yes", action="store_true", help="run a sweep of more than 10^6 points (refused without it)")
    sw.set_defaults(run=_sweep)

    idp = sub.add_parser("identify", help="identify the LuGre friction parameters (emulated arm or a lab log)",
                         description="thesis: Section 5.4's four experiments a link and the seed's fits. oneshot: "
                         "one experiment the lab's firmware can run (PD tracking a designed traj.tra, save mode "
                         "0 or 6), or a lab log (--from-log), and all six LuGre parameters of each link "
                         "estimated jointly from the log alone.")  # fmt: skip
    idp.add_argument("method", choices=["thesis", "oneshot"], help="thesis: Section 5.4's method; oneshot: one log")
    idp.add_argument(
        "--link", choices=["1", "2", "both"], default="both", help="the link(s) to identify (default both)"
    )
    idp.add_argument(
        "--true",
        default=None,
        metavar="PARAMS.json",
        help="the emulated plant's LuGre parameters (with --from-log: what the table compares with)",
    )
    idp.add_argument("--noise", type=float, default=0.0, metavar="COUNTS", help="resolver noise (standard deviation)")
    idp.add_argument("--out", default=None, help="folder for identified.json, identified.md and the figures")
    idp.add_argument(
        "--from-log",
        default=None,
        metavar="aaact.c",
        help="oneshot: estimate from this lab log (aaaref.c, aaa.c beside it; save mode 0 or 6)",
    )
    idp.add_argument(
        "--save-mode", type=int, default=None, help="oneshot: the save mode (0 or 6; default 0, or the log's aaa.c)"
    )
    idp.add_argument("--controller", choices=["PD", "CT"], default="PD", help="oneshot: the tracking controller")
    idp.add_argument("--rigid-body", action="store_true", help="oneshot: estimate p1, p2, p3 too")
    idp.add_argument("--seed", type=int, default=0, help="oneshot: the resolver noise's seed (default 0)")
    idp.set_defaults(run=_identify)

    pl = sub.add_parser("plot", help="figures of an upload (PNG; a window with --show)",
                        description="Position, velocity and tracking error per link, and the estimates the save "
                        "mode logs, like the thesis's figures.")  # fmt: skip
    pl.add_argument("log", help="the upload (aaact.c); aaaref.c beside it gives the positions")
    pl.add_argument("--out", default=None, help="folder for the PNG files (default: beside the log)")
    pl.add_argument("--save-mode", type=int, default=None, help="the save mode, when there is no sidecar")
    pl.add_argument("--show", action="store_true", help="open a window as well, when a display exists")
    pl.set_defaults(run=_plot)

    rt = sub.add_parser("report", help="the thesis's experiment matrix: table and figures",
                        description="PD, CT, AC, ACS, ACD and CT+LuGre on the sine and the circle, six cycles each, "
                        "and the payload experiment; writes report.md and figures.")  # fmt: skip
    rt.add_argument("--out", default="report", help="folder to write (default report)")
    rt.add_argument("--cycles", type=int, default=6, help="saved cycles per experiment (default 6)")
    rt.set_defaults(run=_report)

    it = sub.add_parser("init", help="write a working set of lab files", description="Write address.c, "
                        "addresss.c (Section 5.2 gains), aaa.c (sine, ACD, save mode 5) and traj.tra.")  # fmt: skip
    it.add_argument("folder", nargs="?", default=".", help="folder (default .)")
    it.add_argument("--force", action="store_true", help="rewrite existing files")
    it.set_defaults(run=_init)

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


def _one_line(exc: Exception) -> str:
    text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(str(text).split()) or type(exc).__name__


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        sys.stderr.write(f"rpl: {exc}\n")
        return EXIT_REFUSED
    from nsklab.host.core.runner import RPLError

    try:
        message = args.run(args)
    except (TrajectoryError, LabFileError, RPLError, ValueError, OSError) as exc:  # RecordError, SweepError: ValueError
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return EXIT_REFUSED
    except KeyboardInterrupt:
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    if isinstance(message, int):  # the command printed its own report
        return message
    if message:
        sys.stdout.write(message + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
