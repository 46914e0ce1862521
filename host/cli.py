"""`rpl`: the lab PC's program from the command line.

rpl shell [--workdir DIR] [--speed X|max] [--impl c|reference] [--record FILE]    the interactive lab PC
rpl shell --script FILE [--workdir DIR] [--update] [--record FILE]    a session script, no terminal
rpl run --controller ACD --traj sin --cycles 6 --save 5 --out aaact.c [--set NAME=VALUE]    headless
rpl run --list-parameters                        every name --set takes
rpl run --list-controllers                       the firmware's control laws (name, flag, key)
rpl init DIR                                     a working set of lab files
rpl traj sin A1 F1 A2 F2 -o traj.tra
rpl traj circle [--r R] [--xc X] [--yc Y] [--tf T] [--elbow up|down] -o traj.tra
rpl replay LOG [--check|--lab|--play] [--impl c|reference|both] [--diff] [--before K] [--json]
rpl diff A B [--before K] [--json]               two logs or two records: the first divergence
rpl sweep SPEC.toml --out DIR [--workers K] [--chunk N] (every core by default); rpl sweep DIR --show ROW
rpl identify thesis [--link 1|2|both] [--true PARAMS.json] [--noise COUNTS] [--out DIR]
rpl identify oneshot [--from-log aaact.c] [--true PARAMS.json] [--noise COUNTS] [--rigid-body] [--out DIR]
rpl plot LOG [--out DIR] [--show]
rpl report [--out DIR] [--cycles N]

Exit status: 0 done; 1 replay or diff found a difference or a mixed set; 2 refused
(bad input, one line naming the source; nothing ran or was written); 3 a
run stopped for safety (what was saved is kept); 4 an upload that could not
be written (its data kept in the rescue file named); 5 a file could not be
written or read (disk full, I/O error); 6 neither an upload nor its rescue
could be written (the message says what was lost); 70 an internal error (a bug: one
line, the traceback in the file it names); 130 interrupted.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import re
import sys
import time

from nsklab import traj
from nsklab.firmware import InputError
from nsklab.host.interrupts import CTRL_C_IGNORED_BY_THE_CALLER, InterruptedAfter, forward_stop_signals
from nsklab.host.oserrors import internal_error_file as _internal_error_file
from nsklab.host.oserrors import one_line as _one_line
from nsklab.host.oserrors import os_error_line as _os_error_line
from nsklab.host.streams import StreamLost, guarded_streams
from nsklab.traj.cformat import C_FORM, UNDERFLOW, c_number, underflows
from nsklab.traj.safefile import resolved

# Exit status of every command (README, "Reliability").
EXIT_OK = 0
EXIT_DIFFERS = 1  # rpl replay: a difference, or a mixed set
EXIT_REFUSED = 2  # bad input, refused before anything ran or was written
EXIT_SAFETY = 3  # rpl run: stopped for safety (arm inactive); what was saved is kept
EXIT_RESCUED = 4  # the upload could not be written; the data is in the rescue file named
EXIT_IO = 5  # a file could not be written or read (disk full, I/O error): the message names it
EXIT_LOST = 6  # rpl run: neither the upload nor its rescue could be written; the message says what was lost
EXIT_INTERNAL = 70  # an internal error (a bug): one line, the traceback in a file it names
EXIT_INTERRUPTED = 130  # Ctrl-C; what was saved is kept

_REFUSED_ERRNOS = {errno.ENOENT, errno.EISDIR, errno.ENOTDIR, errno.EACCES, errno.EPERM, errno.ENAMETOOLONG,
                   errno.ELOOP, errno.EEXIST, errno.EROFS}  # fmt: skip


def _traj_sin(args) -> str:
    from nsklab.host.lab.pc import check_trajectory_target

    try:
        t = traj.sine(args.A1, args.F1, args.A2, args.F2)
    except traj.TrajectoryError as exc:  # the table's names (amp1, freq2) as this command's usage gives them
        words = {"amp": "A", "freq": "F"}
        raise traj.TrajectoryError(re.sub(r"\b(amp|freq)([12])\b", lambda m: words[m[1]] + m[2], str(exc))) from None
    check_trajectory_target(args.output)
    traj.write_tra(args.output, t)
    return f"wrote {args.output}: sine, {t.points} points per cycle (VI_PTS), {traj.FILE_ROWS} rows"


def _traj_circle(args) -> str:
    from nsklab.host.lab.pc import check_trajectory_target

    t = traj.circle(r=args.r, xc=args.xc, yc=args.yc, tf=args.tf, elbow=args.elbow)
    check_trajectory_target(args.output)
    traj.write_tra(args.output, t)
    return f"wrote {args.output}: circle r = {args.r:g} m about ({args.xc:g}, {args.yc:g}) m, {t.points} points"


def _speed(text: str):
    if text == "max":
        return None
    from nsklab.host.core.executive import Pacer

    value = c_number(text.strip())
    if value is None:
        raise argparse.ArgumentTypeError(f"speed must be a number (times real time) or 'max': {text!r}")
    try:
        Pacer(value)  # the executive's own bounds
    except ValueError as exc:
        message = str(exc) if "speed" in str(exc) else f"speed must be a number (times real time) or 'max': {text!r}"
        raise argparse.ArgumentTypeError(message) from None
    return value


class UsageError(InputError):
    """A mistake on the command line (one line, exit 2)."""


SIGNED_VALUE = re.compile(r"^-(\d|\.\d|inf|nan|max)", re.IGNORECASE)
"""A value that starts with '-': argparse's own rule (``-1``, ``-0.5``) takes
``-inf``, ``-1e-3``, ``-max`` for an option and says "expected one
argument"; with this rule a word that starts with '-' and a digit, a point
and a digit, inf, nan or max is a value, checked (and taken or refused,
``-1e``) in the option's own words.  No option of rpl looks so."""


class _Parser(argparse.ArgumentParser):
    """argparse, with a mistake as one line instead of the usage text and a
    second line, and a value that starts with '-' read as SIGNED_VALUE says."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = SIGNED_VALUE  # argparse's attribute for its rule (no public setting)

    def error(self, message):
        explicit = re.fullmatch(r"argument (-\w)/(--[\w-]+): ignored explicit argument '(.*)'", message)
        if explicit:  # '-help' is argparse's -h with the value 'elp': say it as an unknown option
            message = f"unknown option {explicit[1]}{explicit[3]} (options take two dashes: {explicit[2]})"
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
        number = _c_float(value)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{name}: {exc}") from None
    return name, int(number) if number.is_integer() and name in ("cycles", "save_mode", "plant.substeps") else number


def _c_float(text: str) -> float:
    """A number on the command line, read as C reads one (traj.cformat.c_number:
    ``1_000`` and other scripts' digits are none); a decimal beyond a
    double's range is said so, not turned into inf (``inf`` and ``nan`` as
    words go on to the parameter's own finiteness check)."""
    value = c_number(text.strip())
    shown = text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"
    if value is None:
        raise argparse.ArgumentTypeError(f"{shown!r} is not a number ({C_FORM})")
    if math.isinf(value) and "inf" not in text.lower():
        raise argparse.ArgumentTypeError(f"{shown} is beyond a double's range (|x| < 1.8e308)")
    if underflows(text.strip(), value):
        raise argparse.ArgumentTypeError(f"{shown} {UNDERFLOW}")
    return value


def _list_parameters() -> str:
    from nsklab.host.core.parameters import listing

    return listing()


def _option_type(p):
    """argparse's type for a parameter of the table (the check itself is the table's, at the boundary)."""
    if p.name == "speed":
        return _speed
    if p.kind == "int":
        return _whole
    if p.kind == "float":
        return _c_float
    return str


def _file_name(text: str) -> str:
    """A file named on the command line, as given; one whose name ends in
    '/', '/.' or '..' names a folder (pathlib reads "x.c/." as x.c: the
    thirteenth probe's --from-log, plot, diff, replay and run --out read or
    wrote x.c)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is no file name; name a file")
    if os.path.basename(text) in ("", ".", ".."):
        raise argparse.ArgumentTypeError(f"{text!r} names a folder, not a file (it ends in '/', '/.' or '..'); name "
                                         "the file")  # fmt: skip
    return text


def _folder_name(text: str) -> str:
    """A folder named on the command line, as given; a blank name is none (the fifteenth probe: `--workdir ''`
    was the current folder, unsaid)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is no folder name; name a folder (. for this one)")
    return text


def _whole(text: str) -> int:
    """A whole number as C's strtol reads its digits (exact, however many:
    the option's own range then says if it is too large), or a decimal form
    of one (``1e3``)."""
    if re.fullmatch(r"[+-]?[0-9]{1,40}", text.strip()):
        return int(text.strip())
    if re.fullmatch(r"[+-]?[0-9]+", text.strip()):
        raise argparse.ArgumentTypeError(f"a whole number of {len(text.strip())} digits is beyond any count or seed")
    value = c_number(text.strip())
    if value is not None and underflows(text.strip(), value):  # 1e-400: a double's 0, and no count (the thirteenth
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")  # probe: "give 0 or a larger value")
    number = _c_float(text)
    if not number.is_integer():
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
    return int(number)


def _table_options(parser) -> None:
    """rpl run's experiment options, one per row of the parameter table, with unit and default."""
    from nsklab.host.core.parameters import EXPERIMENT

    for p in EXPERIMENT:
        if not p.option:
            continue
        unit = f" [{p.unit}]" if p.unit else ""
        choices = p.choices if p.kind == "choice" else None
        text = f"{p.doc}{unit}; {p.range_text} (default {p.default_text})"
        parser.add_argument(f"--{p.name.replace('_', '-')}", dest=p.name, type=_option_type(p), default=p.default,
                            choices=choices, help=text)  # fmt: skip


class ProgressBar:
    """`rpl run`'s progress on a terminal (standard error): ticks done,
    ticks per second and the time left; nothing when it is not a terminal."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream  # at call time: a test may have swapped it
        self.shown = self.stream.isatty()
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


def _read_plan(path, workdir=".") -> tuple[str, ...]:
    """--faults PLAN.toml: [[fault]] tables, a regular file of at most 1 MiB
    in the working folder (a relative name is the working folder's)."""
    from nsklab.host import tomlinput
    from nsklab.host.core.faults import parse_plan
    from nsklab.traj import safefile

    where = safefile.named_input(path, workdir, "--faults")
    try:
        text = safefile.read_text(where, 1 << 20, folder=workdir, what="a fault plan")
        data = tomlinput.loads(text, path, "fault plan", InputError)
    except InputError:
        raise
    except FileNotFoundError:
        raise InputError(f"{path}: no such fault plan") from None
    except OSError as exc:
        raise InputError(f"{path}: the fault plan cannot be read ({exc.strerror or type(exc).__name__})") from None
    return parse_plan(data, str(path))


def _run(args) -> str | int:
    if args.list_parameters:
        return _list_parameters()
    if args.list_faults:
        from nsklab.host.core.faults import table_text

        return table_text()
    if args.list_controllers:
        from nsklab.host.core.controllers import controller_list

        return controller_list().rstrip("\n")
    import signal

    from nsklab.host.core.parameters import EXPERIMENT
    from nsklab.host.core.spec import ExperimentSpec
    from nsklab.traj import safefile

    if args.traj not in ("sin", "circle"):  # --traj names a file of the working folder (as every input)
        safefile.named_input(args.traj, args.workdir, "--traj")
    if args.traj in ("sin", "circle") and args.points is not None:  # said, not ignored
        raise InputError(f"--points is VI_PTS of a traj.tra file; --traj {args.traj} has its own points "
                         "(write it with rpl traj and give the file to set them)")  # fmt: skip
    if args.traj != "sin":  # --amp and --freq shape the sine only: said, not ignored (a default value changes nothing)
        from nsklab.host.core.parameters import EXPERIMENT

        given = [f"--{p.name}" for p in EXPERIMENT if p.name in ("amp", "freq") and getattr(args, p.name) != p.default]
        if given:
            raise InputError(f"{' and '.join(given)} shape the sine (--traj sin); --traj {args.traj} has its own "
                             "shape: leave them out")  # fmt: skip
    if os.path.basename(args.out).strip() in ("", ".", ".."):  # ' ', 'x/' or 'x.c/.' (pathlib's x.c: the thirteenth
        # probe): no file name an upload can take
        raise InputError(f"--out {args.out!r}: give a file name for the upload (e.g. aaact.c or runs/a.c)")
    plan, plans = [], {}
    for path in args.faults:  # each plan file, in order, then the --fault texts
        same = os.path.realpath(os.path.join(args.workdir, path))
        if same in plans:  # its faults would be applied twice (a bias doubled): a slip, not a plan (the sixth probe)
            raise InputError(f"--faults {path}: the plan is given twice (as --faults {plans[same]} too); give each "
                             "plan once (repeat a [[fault]] table inside it to apply a fault twice)")  # fmt: skip
        plans[same] = path
        plan += list(_read_plan(path, args.workdir))
    plan += list(args.fault)
    spec = ExperimentSpec(stages=tuple(args.stage), raw_controller=args.raw).with_settings(
        [(p.name, getattr(args, p.name)) for p in EXPERIMENT if p.option] + [("faults", tuple(plan))] + list(args.set)
    )
    if args.friction_params or args.plant_friction:
        from nsklab.host.identify.files import firmware_settings, plant_settings, read_lugre

        def lugre(option, name):  # a file of the working folder, as --traj and --faults
            return read_lugre(safefile.named_input(name, args.workdir, option), args.workdir)

        pairs = plant_settings(lugre("--plant-friction", args.plant_friction)) if args.plant_friction else []
        pairs += firmware_settings(lugre("--friction-params", args.friction_params)) if args.friction_params else []
        spec = spec.with_settings(pairs + list(args.set))  # --set still has the last word
    from nsklab.host.core.faults import check_windows
    from nsklab.host.lab.pc import run_timeline

    timeline = run_timeline(args.workdir, spec)  # before anything is written: the faults' windows checked on it
    check_windows(spec.faults, timeline.windows["saved"][0], timeline.ticks)
    from nsklab.host.core.overwrites import check_not_overwritten

    check_not_overwritten(timeline, [(n, v) for n, v in args.set if not n.startswith("plant.")], "--set ")
    if args.dry_run:
        if args.json:
            return json.dumps({"windows": timeline.windows, "ticks": timeline.ticks, "stages": list(spec.stages),
                               "faults": list(spec.faults), "inputs": timeline.rows()})  # fmt: skip
        head = [f"stage: {t}" for t in spec.stages] + [f"fault: {t}" for t in spec.faults]
        return "\n".join([*head, timeline.text()])
    bar, interrupt = ProgressBar(), {"asked": False}

    def on_sigint(signum, frame):
        interrupt["asked"] = True  # the run ends between two ticks, the arm made safe, what was saved kept

    if CTRL_C_IGNORED_BY_THE_CALLER:  # `rpl run &` in a script: Ctrl-C stays ignored; `kill PID` still stops the
        previous, put_back = None, forward_stop_signals(on_sigint)  # run between two ticks, what was saved kept
    else:
        previous, put_back = signal.signal(signal.SIGINT, on_sigint), None
    try:  # the handler stays till the report is out: a Ctrl-C as the table is written is said as after the last
        return _run_and_report(args, spec, bar, interrupt)  # tick (the fifteenth probe: a bare "interrupted", 130)
    finally:
        if put_back is None:
            signal.signal(signal.SIGINT, previous)
        else:
            put_back()


def _run_and_report(args, spec, bar, interrupt) -> int:
    """rpl run's experiment, its upload and its table; the exit status."""
    from nsklab.host.lab.pc import RescueFailed, UploadFailed, run_in_workdir

    try:
        plans = [p if os.path.isabs(p) else os.path.join(args.workdir, p) for p in args.faults]
        plans += [os.path.join(args.workdir, f) for f in (args.friction_params, args.plant_friction) if f]  # inputs
        result = run_in_workdir(args.workdir, spec, out=args.out, upload=not args.no_upload, progress=bar,
                                interrupted=lambda: interrupt["asked"], inputs=plans)  # fmt: skip
    except UploadFailed as exc:
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return EXIT_RESCUED
    except RescueFailed as exc:  # nothing could be written anywhere: its own status, the message says what was lost
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return EXIT_LOST
    finally:
        bar.close()
    if args.json:
        sys.stdout.write(json.dumps(run_json(result), sort_keys=True) + "\n")
    else:
        sys.stdout.write(_run_text(result, args) + "\n")
    if result.stopped:
        sys.stderr.write(
            f"rpl: run stopped for safety at {result.stopped}; the arm is inactive (zero torque), "
            f"the statistics and the upload cover the {result.ticks_tracked} tracking ticks before\n"
        )
        return EXIT_SAFETY
    if result.interrupted:  # what it kept, said (the tenth probe: "what was saved is kept" with nothing saved)
        if result.upload is not None:
            kept = f"what was saved is kept in {result.upload.path}"
        else:
            kept = "nothing written (--no-upload)" if args.no_upload else "nothing had been saved yet: nothing uploaded"
        sys.stderr.write(f"rpl: interrupted after {result.ticks_tracked} tracking ticks; {kept}\n")
        return EXIT_INTERRUPTED
    if interrupt["asked"]:  # after the last tick (the upload, the statistics): said, not swallowed
        done = f"its upload {result.upload.path} written" if result.upload is not None else "nothing to upload"
        sys.stderr.write(f"rpl: interrupted after the run's last tick: the run is complete, {done}\n")
        return EXIT_INTERRUPTED
    return EXIT_OK


def run_json(result) -> dict:
    """`rpl run --json`: the run's parameters (the table's names, the --set
    settings, the stages) and every figure of a sweep row, at full precision."""
    from nsklab.host.core.parameters import EXPERIMENT

    spec = result.spec
    data = {p.name: getattr(spec, p.field) for p in EXPERIMENT}
    data.update({name: value for name, value in spec.settings})
    data["stages"] = list(spec.stages)
    data["faults"] = list(spec.faults)
    data.update(result.row)
    if result.fault_norms is not None:
        data["fault_window_ticks"] = result.fault_norms["window"]
        data["during_norm1"], data["during_norm2"] = result.fault_norms["during"]
        data["after_norm1"], data["after_norm2"] = result.fault_norms["after"]
    data["ticks"] = result.ticks
    data["loop_s"] = result.loop_s
    if result.upload is not None:
        data["upload"] = result.upload.path
    return data


def _run_text(result, args) -> str:
    from nsklab.host.core.controllers import FLAG_NAMES

    where = (
        f"{result.upload.records} records of save mode {result.upload.mode} in {result.upload.path} "
        f"(table in {result.upload.reference})"
        if result.upload is not None
        else ("no lab files written (--no-upload)" if args.no_upload else "no lab files written: nothing was saved")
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
    return "\n".join(lines)


def _replay(args) -> str:
    from nsklab.host.analysis import replay

    os.close(traj.safefile.open_regular(args.log))  # the log itself first: missing, a folder, a FIFO, a device
    if not args.lab and (args.controller is not None or args.save_mode is not None or args.infer):
        raise InputError("--controller, --save-mode and --infer belong to --lab (a log without a record); an "
                         "emulator upload's record and sidecar say them")  # fmt: skip

    if args.lab:
        from nsklab.host.analysis.lab_replay import check_lab, lab_report

        impl = "c" if args.impl == "both" else args.impl
        result = check_lab(args.log, mode=args.save_mode, controller=args.controller, impl=impl, infer=args.infer)
        if args.diff or args.json:
            report = lab_report(result, args.before)
            print(report.json_text() if args.json else report.text(result.describe(args.log).splitlines()[0]))
        else:
            print(result.describe(args.log))
        return EXIT_OK if result.ok else EXIT_DIFFERS
    if args.play:
        from nsklab.host.shell.play import play, playback_session

        if sys.stdin is None or not sys.stdin.isatty() or not sys.stdout.isatty():  # checked after the log
            playback_session(args.log, args.speed)  # the log's own refusals first (a bad sidecar, record)
            raise InputError("--play shows the session live in a terminal (the status line and strip chart): run "
                             "it in one, or replay LOG without --play to check it")  # fmt: skip
        return play(args.log, speed=args.speed)
    if (args.diff or args.json) and args.impl == "both":
        from nsklab.host.analysis.logdiff import diff_implementations

        report = diff_implementations(args.log, args.before)
        print(report.json_text() if args.json else report.text(f"{args.log}: C (A) against reference (B)", ("A", "B")))
        return EXIT_DIFFERS if report.differs else EXIT_OK
    if args.diff or args.json:
        report = replay.record_report(args.log, args.impl, args.before)
        print(report.json_text() if args.json else report.text(f"{args.log}: replayed from its record"))
        return EXIT_DIFFERS if report.differs else EXIT_OK
    impl = args.impl
    try:
        results = replay.check(args.log, impl)
    except replay.MixedSet as exc:  # the record is another upload's: a finding (exit 1), as a mixed set is
        print(f"{args.log}: MIXED SET OR EDITED FILE: {_one_line(exc)}")
        return EXIT_DIFFERS
    text, status = replay.describe(results, args.log)
    print(text)
    return status


def _diff(args) -> int:
    from nsklab.host.analysis.logdiff import diff_logs

    report = diff_logs(args.a, args.b, impl=args.impl, before=args.before, mode=args.save_mode)
    print(report.json_text() if args.json else report.text(f"{args.a} (A) against {args.b} (B)", ("A", "B")))
    return EXIT_DIFFERS if report.differs else EXIT_OK


def _sweep(args) -> str | int:
    from nsklab.host.batch import sweep

    if args.show is not None:  # rpl sweep DIR --show ROW (or SPEC --out DIR --show ROW)
        return sweep.show(args.out if args.out is not None else args.spec, args.show)
    if args.out is None or not args.out.strip():
        raise InputError("rpl sweep SPEC.toml needs --out DIR (the folder for results.csv and sweep.json)")
    start = time.perf_counter()
    shown = sys.stderr.isatty()

    def progress(done, total, instance_ticks, wall):
        if shown:
            rate = instance_ticks / wall if wall > 0 else 0.0
            left = wall / done * (total - done) if done else float("inf")
            sys.stderr.write(f"\r{done}/{total} points, {rate:,.0f} instance-ticks/s, {left:,.0f} s left ")
            sys.stderr.flush()

    try:
        summary = sweep.run_sweep(args.spec, args.out, workers=args.workers, chunk=args.chunk, progress=progress,
                                  workdir=args.workdir, dask=args.dask, resume=args.resume,
                                  records=args.records, yes=args.yes)  # fmt: skip
    except sweep.WorkerLost as exc:
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return EXIT_INTERRUPTED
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


def np_errstate():
    """numpy's floating-point errors silenced (their results are checked where they matter)."""
    import numpy as np

    return np.errstate(all="ignore")


def _identify(args) -> str | int:
    """A safety stop of an experiment (exit 3) or a fit that cannot be made (exit 1): one line (issue 23, S21)."""
    import warnings

    from nsklab.host.identify.failures import IdentificationFailed

    try:
        # a hard plant's data may give numpy NaN on the way (an empty slice, 0/0): the estimates are checked
        # for being finite and a failed fit is one line in the project's words, not numpy's warnings before it
        from contextlib import nullcontext

        from nsklab.traj.atomic import output_folder

        folder = nullcontext() if args.out is None or os.path.lexists(args.out) else output_folder(args.out)
        with warnings.catch_warnings(), np_errstate(), folder:  # a folder it made is gone again if nothing is kept
            warnings.simplefilter("ignore", RuntimeWarning)
            return _identify_table(args)
    except IdentificationFailed as exc:
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return exc.exit_status


def _identify_table(args) -> str:
    from nsklab.host.identify.files import read_lugre
    from nsklab.host.identify.report import identify
    from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2
    from nsklab.traj import safefile

    true = safefile.named_input(args.true, args.workdir, "--true") if args.true else None  # an input: in --workdir
    links = (1, 2) if args.link == "both" else (int(args.link),)
    if args.out is not None:  # a file in the folder's place, a folder or FIFO where a result goes: refused now
        from nsklab.host.identify.report import own_results
        from nsklab.traj.atomic import check_output_folder, check_own_outputs

        figure = "oneshot_link{}.png" if args.method == "oneshot" else "identify_link{}.png"
        check_output_folder(args.out, ("identified.json", "identified.md", *(figure.format(n) for n in links)))
        check_own_outputs(args.out, own_results(figure.format(n) for n in links), "rpl identify")
    lugre = read_lugre(true, args.workdir) if true else (LUGRE_LINK1, LUGRE_LINK2)
    if not (args.noise >= 0 and args.noise == args.noise and args.noise < 1e3):
        raise InputError(f"--noise takes a number of counts from 0 to below 1000, got {args.noise!r}")
    if args.method == "oneshot":
        from nsklab.host.identify.oneshot import SAVE_MODES
        from nsklab.host.identify.report import identify_oneshot

        if args.from_log is not None and args.noise:
            raise InputError("--from-log estimates from a log as it is: --noise belongs to the emulated experiment "
                             "(leave it out, or leave out --from-log)")  # fmt: skip
        if args.save_mode is not None and args.save_mode not in SAVE_MODES:
            raise InputError(f"--save-mode {args.save_mode}: oneshot reads save mode 0 or 6 (err, dq and u)")
        table, written = identify_oneshot(
            links, lugre, args.noise, args.out, true_given=bool(args.true), from_log=args.from_log,
            save_mode=args.save_mode, controller=args.controller, rigid_body=args.rigid_body, seed=args.seed,
        )  # fmt: skip
    else:
        for option in ("from_log", "save_mode", "rigid_body"):
            if getattr(args, option):
                raise InputError(f"--{option.replace('_', '-')} belongs to rpl identify oneshot, not thesis")
        table, written = identify(links, lugre, args.noise, args.out, true_given=bool(args.true))
    return table + (f"\nwrote {', '.join(f'{args.out}/{w}' for w in written)}" if written else "")


def _plot(args) -> str:
    from contextlib import nullcontext

    from nsklab.host.analysis.plots import plot_log
    from nsklab.traj.atomic import output_folder

    # a folder this command makes is not left empty by a failure (the seventh probe: `ulimit -f` left pl/), as
    # report's and identify's
    folder = nullcontext() if args.out is None or os.path.lexists(args.out) else output_folder(args.out)
    with folder:
        written = plot_log(args.log, out=args.out, mode=args.save_mode, show=args.show)
    return "wrote " + ", ".join(written) if written else f"{args.log}: nothing to plot in this save mode"


def _report(args) -> str:
    from nsklab.host.analysis.report import run_report

    if not args.out.strip():
        raise InputError("--out '': give the folder for report.md and its figures (default report)")
    return run_report(args.out, cycles=args.cycles)


def _shell(args) -> str | int:
    if args.record is not None:  # refused before the session, not lost at its end
        from pathlib import Path

        from nsklab.host.lab.pc import INPUT_FILES, set_member_role

        record = Path(args.record)
        folder = resolved(record).parent
        if os.path.basename(args.record).strip() in ("", ".", ".."):  # Path("") is ".", the working folder
            raise InputError(f"--record {args.record!r}: is no file name; name a new file (e.g. session.rpl)")
        if not folder.is_dir() or record.is_dir():
            raise InputError(f"--record {args.record}: give a file in a folder that exists")
        if record.is_symlink() or (record.exists() and not record.is_file()):
            raise InputError(f"--record {args.record}: is a symlink or a special file; name a new or regular file")
        sidecar = record.with_name(record.name + ".json")  # an upload's log under any name (AAACT.C) has one
        if record.exists() and (record.suffix.lower() in (".c", ".tra", ".json", ".npz", ".toml") or sidecar.exists()):
            raise InputError(f"--record {args.record}: is a lab file, an upload's or a plan; the recording would "
                             "replace it -- name a new file (e.g. session.rpl)")  # fmt: skip
        role = set_member_role(record) or ("the name of a sidecar of an upload set" if record.name.endswith(".json")
                                           else None)  # fmt: skip
        if role is not None:  # a name an upload or a sweep gives its files: refused before, not at the upload
            raise InputError(f"--record {args.record}: is {role}; the recording would replace it or be taken for "
                             "it -- name a new file (e.g. session.rpl)")  # fmt: skip
        names = (*INPUT_FILES, ".rpl_history")  # the history too
        inputs = {Path(os.path.realpath(Path(args.workdir) / name)) for name in names}
        if args.script is not None:
            inputs.add(Path(os.path.realpath(args.script)))
        if resolved(record) in inputs:
            raise InputError(f"--record {args.record}: is an input of this session (the script, a lab file or the "
                             "history); "
                             "the recording would overwrite it -- choose another name")  # fmt: skip
        from nsklab.host.shell.script import is_recording

        if record.is_file() and not is_recording(record):  # a new file or an earlier recording only (the ninth
            # probe: a user's own script or notes under that name were replaced, no copy, unsaid)
            raise InputError(f"--record {args.record}: exists and is no recording of rpl shell (its first line is "
                             "not '# rpl shell session recorded ...'); the recording would replace it -- name a new "
                             "file, or move it away")  # fmt: skip
        from nsklab.traj.atomic import check_writable

        check_writable(folder)  # a read-only folder refused before the session, not after it
    if args.script is not None:
        from nsklab.host.shell.headless import run_script

        return run_script(args.script, args.workdir, update=args.update, record=args.record, impl=args.impl,
                          friction=args.friction)  # fmt: skip
    if args.update:
        raise InputError("--update rewrites a script's expects: give it with --script FILE")
    if sys.stdin is None:  # closed at start: the shell has nothing to read typed lines from
        raise InputError("standard input is closed: the shell reads typed lines from it -- run it in a terminal, "
                         "pipe lines into it, or give --script FILE")  # fmt: skip
    from nsklab.host.shell import run_shell

    return run_shell(args.workdir, speed=args.speed, impl=args.impl, friction=args.friction, record=args.record)


def _controller(text: str) -> int:
    from nsklab.host.core.controllers import controller_flag

    try:
        return controller_flag(text, raw=False)  # a replay judges a law's log: a flag no law has is refused
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _before(text: str) -> int:
    try:
        value = _whole(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"--before takes a number of ticks, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--before takes a number of ticks >= 0, got {value}")
    return value


def _diff_options(parser, diff_flag: bool = True) -> None:
    if diff_flag:
        parser.add_argument("--diff", action="store_true",
                            help="the first divergence: tick, record, column, both values as text and float32 bits, "
                            "their ULP distance, and the firmware state of the ticks before it")  # fmt: skip
    parser.add_argument("--before", type=_before, default=50, metavar="K",
                        help="ticks of firmware state shown before the first divergence (default 50)")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="the report as one JSON object")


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
    sh.add_argument(
        "--workdir",
        default=".",
        type=_folder_name,
        help="working folder with the lab files (default .; written when empty)",
    )
    sh.add_argument("--speed", type=_speed, default=1.0, help="times real time, or 'max' (default 1)")
    sh.add_argument("--impl", choices=["c", "reference"], default="c", help="firmware implementation (default c)")
    sh.add_argument("--friction", default="lugre", help="plant friction model (default lugre)")
    sh.add_argument("--script", metavar="FILE", help="run a session script with no terminal, as fast as possible "
                    "(exit 0 every expect holds, 1 the first that fails, 2 a bad script)")  # fmt: skip
    sh.add_argument(
        "--record", metavar="FILE", help="write the session as a script (typed lines, keys, waits in ticks)"
    )
    sh.add_argument("--update", action="store_true", help="with --script: rewrite the numbers of its == and records "
                    "expects from this run")  # fmt: skip
    sh.set_defaults(run=_shell)

    rn = sub.add_parser(
        "run",
        help="run an experiment headless and upload it",
        description="The lab's experiment without a terminal: the arm at rest at the trajectory's first point, "
        "the working folder's addresss.c, saving from the first tick, upload.",
    )
    _table_options(rn)
    rn.add_argument("--out", default="aaact.c",
                    help="upload file (default aaact.c, table aaaref.c; NAME.aaaref.c beside another)")  # fmt: skip
    rn.add_argument(
        "--workdir", default=".", type=_folder_name, help="working folder (default .; missing lab files are written)"
    )
    rn.add_argument("--stage", action="append", default=[], metavar="DECLARATION",
                    help="a tick stage, e.g. 'ResolverOffset(link=1, counts=1000)' or 'DacGain(link=2, gain=0.8)'; "
                    "repeatable (default none)")  # fmt: skip
    rn.add_argument("--fault", action="append", default=[], metavar="TARGET:KIND[=VALUE][@AT][+FOR]",
                    help="a fault, e.g. resolver1:stuck@2+0.5, dac2:bias=50@1, motor1:ripple=0.8,36 (AT, FOR in s "
                    "from the saved cycles' start); repeatable (default none)")  # fmt: skip
    rn.add_argument("--faults", action="append", default=[], metavar="PLAN.toml",
                    help="a fault plan: [[fault]] tables; repeatable (default none)")  # fmt: skip
    rn.add_argument("--list-faults", action="store_true", help="the table of targets x kinds with units, and exit")
    rn.add_argument("--raw", action="store_true",
                    help="take a --controller number no law has (servo.c then puts out zero torque)")  # fmt: skip
    rn.add_argument("--dry-run", action="store_true", help="print the experiment's timeline tick by tick, run nothing")
    rn.add_argument("--json", action="store_true",
                    help="print one JSON object: the parameters and the figures at full precision")  # fmt: skip
    rn.add_argument("--set", type=_setting, action="append", default=[], metavar="NAME=VALUE",
                    help="any parameter: a firmware variable (VF_kp1=2040) or the plant's (plant.p1=3.6, "
                    "plant.lugre.link1.fs=9); repeatable; --list-parameters lists the names")  # fmt: skip
    rn.add_argument("--list-parameters", action="store_true",
                    help="list every parameter (--set names, these options): unit, range, default")  # fmt: skip
    rn.add_argument("--list-controllers", action="store_true", help="list the firmware's control laws, and exit")
    rn.add_argument("--no-upload", action="store_true", help="run only: write no lab files")
    rn.add_argument("--friction-params", default=None, metavar="PARAMS.json", type=_file_name,
                    help="identified LuGre parameters into the firmware's Fc, Fs, inv_vs of both links")  # fmt: skip
    rn.add_argument("--plant-friction", default=None, metavar="PARAMS.json", type=_file_name,
                    help="the emulated plant's LuGre parameters (identified.json's schema)")  # fmt: skip
    rn.set_defaults(run=_run)

    rp = sub.add_parser(
        "replay",
        help="re-run the firmware on a saved log and compare (--check), or play it back (--play)",
        description="--check (the default): re-run the firmware on what an emulator upload recorded and compare "
        "every uploaded column, record by record; exit 1 on any difference.  --lab: a lab log without a record "
        "(aaact.c, aaaref.c, addresss.c).  --play: play the log back through the shell's display.",
    )
    rp.add_argument("log", type=_file_name,
                    help="the upload (aaact.c); its sidecar aaact.c.json and record sit beside it")  # fmt: skip
    mode = rp.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="replay and compare (default)")
    mode.add_argument("--play", action="store_true", help="play the log back with the live display")
    mode.add_argument("--lab", action="store_true", help="a lab log with no record: rebuild positions from errors")
    rp.add_argument("--impl", choices=["c", "reference", "both"], default="c", help="firmware to re-run (default c)")
    rp.add_argument("--speed", type=_speed, default=1.0, help="--play pacing: times real time or max (default 1)")
    rp.add_argument(
        "--save-mode",
        type=_whole,
        default=None,
        help="--lab: the log's save mode (default: aaa.c's beside the log, else the columns' one mode)",
    )
    rp.add_argument(
        "--controller",
        type=_controller,
        default=None,
        help="--lab: the controller that ran, as rpl run takes it (PD, CT, AC, ACS, ACD, CTL or a flag; "
        "default: aaa.c's ctr beside the log); checked against the log",
    )
    rp.add_argument("--infer", action="store_true",
                    help="--lab: when another controller explains the log, judge under it and say so")  # fmt: skip
    _diff_options(rp)
    rp.set_defaults(run=_replay)

    df = sub.add_parser("diff", help="compare two logs or two records: the first divergence, every column's distance",
                        description="Compare two uploads: two records (aaact.c with sidecar and record: tick by "
                        "tick, host inputs, sensor counts, firmware state, outputs) or two aaact.c texts; exit 1 "
                        "when they differ.")  # fmt: skip
    df.add_argument("a", type=_file_name, help="the first upload (aaact.c)")
    df.add_argument("b", type=_file_name, help="the second upload")
    df.add_argument("--impl", choices=["c", "reference"], default=None,
                    help="firmware both are re-run on (default: each record's own, from its sidecar)")  # fmt: skip
    df.add_argument("--save-mode", type=_whole, default=None,
                    help="the save mode of two lab logs without a sidecar or aaa.c beside them")  # fmt: skip
    _diff_options(df, diff_flag=False)
    df.set_defaults(run=_diff)

    sw = sub.add_parser("sweep", help="many experiments in lock-step batches: results.csv, sweep.json",
                        description="Run the [base] experiment over the [grid] and the [random] draws of a TOML "
                        "spec (nsklab.host.batch.sweep); --show DIR ROW prints the rpl run of one row.")  # fmt: skip
    sw.add_argument("spec", help="the sweep's TOML spec (with --show: the sweep's folder)")
    sw.add_argument("--out", default=None, help="folder for results.csv and sweep.json (required)")
    sw.add_argument("--show", type=_whole, default=None, metavar="ROW", help="print the rpl run command of ROW")
    sw.add_argument(
        "--workers",
        type=_whole,
        default=None,
        help=f"local processes (default: every core, {os.cpu_count() or 1} here; 1: in this process)",
    )
    sw.add_argument("--chunk", type=_whole, default=None,
                    help="instances a batch, at most 10000 (default: the points split evenly over the workers, "
                    "at most 1000, about 190 MB)")  # fmt: skip
    sw.add_argument(
        "--workdir", default=".", type=_folder_name, help="where traj.tra files of the spec are (default .)"
    )
    sw.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="send the chunks to a Dask scheduler at ADDRESS, or 'local' for a LocalCluster")  # fmt: skip
    sw.add_argument("--resume", action="store_true", help="run only the chunks DIR/chunks does not hold yet")
    sw.add_argument(
        "--records",
        action="store_true",
        help="each row's upload set and record in DIR/records/row-NNNNN/ (rpl replay checks it)",
    )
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
        type=_file_name,
        metavar="PARAMS.json",
        help="the emulated plant's LuGre parameters (with --from-log: what the table compares with)",
    )
    idp.add_argument("--workdir", default=".", type=_folder_name, help="the folder --true is read in (default .)")
    idp.add_argument("--noise", type=_c_float, default=0.0, metavar="COUNTS",
                     help="resolver noise, standard deviation [counts] (default 0)")  # fmt: skip
    idp.add_argument(
        "--out", default=None, help="folder for identified.json, identified.md, figures (default: none, the table only)"
    )
    idp.add_argument(
        "--from-log",
        default=None,
        type=_file_name,
        metavar="aaact.c",
        help="oneshot: estimate from this lab log (aaaref.c, aaa.c beside it; save mode 0 or 6)",
    )
    idp.add_argument(
        "--save-mode", type=_whole, default=None, help="oneshot: the save mode (0 or 6; default 0, or the log's aaa.c)"
    )
    idp.add_argument("--controller", choices=["PD", "CT"], default="PD", help="oneshot: the tracking controller")
    idp.add_argument("--rigid-body", action="store_true", help="oneshot: estimate p1, p2, p3 too")
    idp.add_argument("--seed", type=_whole, default=0, help="oneshot: the resolver noise's seed (default 0)")
    idp.set_defaults(run=_identify)

    pl = sub.add_parser("plot", help="figures of an upload (PNG; a window with --show)",
                        description="Position, velocity and tracking error per link, and the estimates the save "
                        "mode logs, like the thesis's figures.")  # fmt: skip
    pl.add_argument("log", type=_file_name, help="the upload (aaact.c); aaaref.c beside it gives the positions")
    pl.add_argument("--out", default=None, help="folder for the PNG files (default: beside the log)")
    pl.add_argument("--save-mode", type=_whole, default=None, help="the save mode, when there is no sidecar")
    pl.add_argument("--show", action="store_true", help="open a window as well, when a display exists")
    pl.set_defaults(run=_plot)

    rt = sub.add_parser("report", help="the thesis's experiment matrix: table and figures",
                        description="PD, CT, AC, ACS, ACD and CT+LuGre on the sine and the circle, six cycles each, "
                        "and the payload experiment; writes report.md and figures.")  # fmt: skip
    rt.add_argument("--out", default="report", help="folder to write (default report)")
    rt.add_argument("--cycles", type=_whole, default=6, help="saved cycles per experiment (default 6)")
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
    s.add_argument("A1", type=_c_float, help="joint 1 amplitude [rad]")
    s.add_argument("F1", type=_c_float, help="joint 1 frequency [Hz]")
    s.add_argument("A2", type=_c_float, help="joint 2 amplitude [rad]")
    s.add_argument("F2", type=_c_float, help="joint 2 frequency [Hz]")
    s.add_argument("-o", "--output", default="traj.tra", help="file to write (default traj.tra)")
    s.set_defaults(run=_traj_sin)
    c = tsub.add_parser(
        "circle", help="the circle of Section 5.1", description="End effector on a circle (Section 5.1)."
    )
    c.add_argument("--r", type=_c_float, default=0.1, help="radius [m] (default 0.1)")
    c.add_argument("--xc", type=_c_float, default=0.48, help="centre x [m] (default 0.48)")
    c.add_argument("--yc", type=_c_float, default=0.0, help="centre y [m] (default 0)")
    c.add_argument("--tf", type=_c_float, default=4.0, help="duration of one circle [s] (default 4)")
    c.add_argument("--elbow", choices=["up", "down"], default="down", help="elbow configuration (default down, q2 > 0)")
    c.add_argument("-o", "--output", default="traj.tra", help="file to write (default traj.tra)")
    c.set_defaults(run=_traj_circle)
    return parser


def main(argv=None) -> int:
    """`rpl`: the exit status; a failing write to standard output or error is one line, exit 5 (host/streams.py).
    SIGTERM and SIGHUP end the command as Ctrl-C does (host/interrupts.py)."""
    from nsklab.host.interrupts import forward_stop_signals

    restore = forward_stop_signals()
    status = None
    try:
        with guarded_streams():
            status = _main(argv)
        return status
    except StreamLost as lost:
        if hung_up(lost):  # a closed terminal: its SIGHUP's exit status, not 5 (the eighth probe)
            return EXIT_INTERRUPTED
        return lost.status()
    except KeyboardInterrupt:  # before the command runs (its parser being built): the same one line
        if status is not None:  # ... or after its last line, as the streams are flushed: its own status stands
            return status  # (the twelfth probe: "rpl: interrupted", 130, after a complete command)
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    finally:
        try:
            restore()
        except KeyboardInterrupt:  # one as the handlers are put back, the command done (the twelfth probe: Python's
            pass  # traceback, a death by SIGINT)


def hung_up(lost) -> bool:
    """A write that failed because the terminal was closed under the command
    (EIO on a terminal, or after a SIGHUP or SIGTERM): the closed terminal's
    answer is 130, as SIGHUP's, and nothing can be said on it."""
    import errno

    from nsklab.host.interrupts import STOPS_RECEIVED

    if lost.error.errno != errno.EIO:
        return False
    stream = sys.__stdout__ if lost.name == "standard output" else sys.__stderr__
    try:
        terminal = stream is not None and os.isatty(stream.fileno())
    except (OSError, ValueError):
        terminal = False
    return terminal or bool(STOPS_RECEIVED)


def _main(argv) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return EXIT_REFUSED
    try:
        message = args.run(args)
    except InputError as exc:  # the project's one root of a person's mistakes
        sys.stderr.write(f"rpl: {_one_line(exc)}\n")
        return EXIT_REFUSED
    except OSError as exc:
        if exc.errno in _REFUSED_ERRNOS:  # a file a person named: missing, a folder, not readable
            sys.stderr.write(f"rpl: {_os_error_line(exc)}\n")
            return EXIT_REFUSED
        sys.stderr.write(f"rpl: could not write or read a file ({_os_error_line(exc)}); check the disk and the "
                         "folder\n")  # fmt: skip
        return EXIT_IO
    except KeyboardInterrupt as exc:  # after a command's last writes: what it wrote, whole (InterruptedAfter)
        said = f"interrupted after {exc}" if isinstance(exc, InterruptedAfter) else "interrupted"
        sys.stderr.write(f"rpl: {said}\n")
        return EXIT_INTERRUPTED
    except MemoryError as exc:  # the machine's memory (or a ulimit -v) is no bug: the eighth probe's 3 GiB record
        sys.stderr.write(
            f"rpl: not enough memory for this command ({_one_line(exc)}): a file it "
            "reads may be far larger than it should be; free memory, or raise the limit (ulimit -v)\n"
        )
        return EXIT_IO
    except Exception as exc:  # a bug, not the user's mistake: say so, keep the details
        where = _internal_error_file(getattr(args, "workdir", None) or ".")
        sys.stderr.write(f"rpl: internal error (a bug in rpl, not in your input): {type(exc).__name__}: "
                         f"{_one_line(exc)}; the details are in {where}\n")  # fmt: skip
        return EXIT_INTERNAL
    if isinstance(message, int):  # the command printed its own report
        return message
    if message:
        sys.stdout.write(message + "\n")
    return 0


if __name__ == "__main__":  # python -m nsklab.host.cli: the console entry's own guard and end (nsklab.host.entry)
    from nsklab.host.entry import main as entry_main

    sys.exit(entry_main())
