"""The shell's typed commands: one table of name, arguments, help and the
function that runs it.  Every user mistake becomes one line saying what to do
(CommandError); nothing here prints a traceback."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from nsklab import traj
from nsklab.firmware import DISPLAY_MODES, PTS, InputError
from nsklab.host.core.controllers import (
    CONTROLLERS,
    FLAG_NAMES,
    KEY_F12,
    KEY_INACTIVE,
    KEY_STAY,
    KEY_ZERO,
    controller_flag,
)
from nsklab.host.core.runner import RPLError, Ticks
from nsklab.host.core.spec import MAX_CYCLES
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.pc import LabPC
from nsklab.host.oserrors import os_error_line
from nsklab.host.shell.script import not_utf8, without_comment


class CommandError(InputError):
    """A user mistake; the message says what to do."""


class Quit(Exception):
    """The user asked to leave."""


@dataclass(frozen=True)
class Command:
    name: str
    usage: str
    help: str
    run: Callable[[LabPC, list[str]], str | None]
    files: bool = False  # complete file names
    variables: bool = False  # complete variable names


def _number(text: str, what: str) -> float:
    from nsklab.traj.cformat import finite_c_number

    return finite_c_number(text, what, CommandError)  # C's decimal form, as the lab PC's atof read it


def _args(args, low, high, usage):
    if not low <= len(args) <= high:
        raise CommandError(f"usage: {usage}")


def _start(session: LabPC, program, name: str) -> str:
    try:
        session.runner.start_program(program, name)
    except RPLError as exc:
        raise CommandError(str(exc)) from None
    return f"{name} started"


def _download(session: LabPC, t: traj.Trajectory, what: str) -> str:
    def program():
        yield from session.download(t)

    _start(session, program(), "download")
    return f"{what}: {t.points} points per cycle, downloading to traj.tra"


def cmd_sin(session, args):
    _args(args, 4, 4, "sin A1 F1 A2 F2   (amplitudes rad, frequencies Hz)")
    a1, f1, a2, f2 = (_number(a, n) for a, n in zip(args, ("A1", "F1", "A2", "F2")))
    return _download(session, traj.sine(a1, f1, a2, f2), "sine")


def cmd_circle(session, args):
    _args(args, 0, 4, "circle [r xc yc tf]   (m, m, m, s)")
    values = [_number(a, n) for a, n in zip(args, ("r", "xc", "yc", "tf"))]
    defaults = [0.1, 0.48, 0.0, 4.0]
    r, xc, yc, tf = values + defaults[len(values) :]
    return _download(session, traj.circle(r=r, xc=xc, yc=yc, tf=tf), "circle")


def _program_on_file(session, args, usage, default, method, name):
    _args(args, 0, 1, usage)
    file = args[0] if args else default
    if not session.path(file).exists():
        raise CommandError(f"{file}: no such file in {session.workdir} ('rpl init' writes the default lab files)")
    return _start(session, method(file), name)


def cmd_load(session, args):
    usage = "load [traj.tra] [--points N]"
    points = None
    if "--points" in args:
        at = args.index("--points")
        if at + 1 >= len(args):
            raise CommandError(f"usage: {usage}")
        points = _number(args[at + 1], "N")
        if not (points == int(points) and 2 <= points <= PTS):
            raise CommandError(f"--points takes a whole number 2-{PTS} (rows of the firmware's tables)")
        args = args[:at] + args[at + 2 :]
        points = int(points)
    return _program_on_file(session, args, usage, "traj.tra",
                            lambda file: session.read_traj_from_file(file, points), "load")  # fmt: skip


def cmd_params(session, args):
    return _program_on_file(session, args, "params [addresss.c]", "addresss.c", session.read_parameter, "params")


def cmd_exp(session, args):
    return _program_on_file(session, args, "exp [aaa.c]", "aaa.c", session.read_data_from_file, "exp")


def cmd_test(session, args):
    _args(args, 0, 0, "test")
    for name in ("addresss.c", "aaa.c", "traj.tra"):
        if not session.path(name).exists():
            raise CommandError(f"test needs {name} in {session.workdir}: 'rpl init' writes a working set")
    return _start(session, session.test(), "test")


def cmd_run(session, args):
    _args(args, 0, 1, "run [cycles]")
    cycles = None
    if args:
        cycles = _number(args[0], "cycles")
        if not (1 <= cycles <= MAX_CYCLES and cycles == int(cycles)):
            raise CommandError(f"cycles must be a whole number from 1 to {MAX_CYCLES} (VF_CYCNUM is a float32)")
    if session.points is None:
        raise CommandError("no trajectory loaded: use 'sin', 'circle' or 'load' first")

    def run():
        yield from session.track(None if cycles is None else int(cycles))
        session.say(f"run: done at t = {session.ex.time:.1f} s, holding; 'upload' writes what was saved")

    return _start(session, run(), "run")


def cmd_save(session, args):
    _args(args, 0, 0, "save")
    return session.press(KEY_F12)


def cmd_upload(session, args):
    _args(args, 0, 1, "upload [file]")
    try:
        name = args[0] if args else (session.experiment.saveto if session.experiment else "aaact.c")
        up = session.upload(name, background=session.background_uploads)  # typed lines run on the ticking thread
    except labfiles.LabFileError as exc:
        raise CommandError(str(exc)) from None
    return None if up else ""


def cmd_home(session, args):
    _args(args, 0, 0, "home")
    return _start(session, session.go_point(), "home")


def _ending(code):
    def run(session, args):
        _args(args, 0, 0, {KEY_INACTIVE: "inactive", KEY_STAY: "stay", KEY_ZERO: "zero"}[code])
        return session.end_run(code)

    return run


def cmd_payload(session, args):
    _args(args, 1, 1, "payload KG")
    from nsklab.host.core.parameters import MAX_PAYLOAD_KG

    mass = _number(args[0], "KG")
    if not 0.0 <= mass <= MAX_PAYLOAD_KG:  # the parameter table's range, as rpl run's --payload
        raise CommandError(f"payload must be 0 to {MAX_PAYLOAD_KG:g} kg, got {args[0]}")
    session.ex.arm.set_payload(mass)  # typed lines run between ticks: from the next tick
    p = session.ex.arm.params
    return f"payload {mass:g} kg at the end effector (arm p1 p2 p3 = {p.p1:.4f} {p.p2:.4f} {p.p3:.4f})"


def cmd_fault(session, args):
    _args(args, 1, 1, "fault TARGET:KIND[=VALUE][@AT][+FOR][#SEED]   (AT, FOR in s from now; rpl run --list-faults)")
    text = session.ex.add_fault(args[0], seed=0)  # typed lines run between ticks: from the next tick
    return f"fault {text} injected (from now; 'faults' lists them, 'faults clear' takes them out)"


def cmd_faults(session, args):
    _args(args, 0, 1, "faults [clear]")
    if args:
        if args[0] != "clear":
            raise CommandError("usage: faults [clear]")
        return f"{session.ex.clear_faults()} faults taken out"
    return "faults: " + (", ".join(session.ex.fault_texts) or "none")


def cmd_controller(session, args):
    _args(args, 1, 1, f"controller NAME|N   ({' '.join(CONTROLLERS)}, or the seed's number)")
    try:
        flag = controller_flag(args[0], raw=False)  # a flag no law has (zero torque): refused, as rpl run without --raw
    except ValueError as exc:
        text = str(exc).replace("rpl run --raw writes it", f"'set VF_controlflag {args[0]}' writes it")
        raise CommandError(text) from None
    session.ex.put("VF_controlflag", float(flag))
    return f"controller {FLAG_NAMES.get(flag, flag)} (VF_controlflag = {flag})"


def _variable(session, name):
    try:
        return session.fw.variable(name)
    except KeyError as exc:
        raise CommandError(exc.args[0]) from None


def cmd_set(session, args):
    _args(args, 2, 2, "set NAME VALUE")
    var = _variable(session, args[0])
    if var.count != 1:
        raise CommandError(f"{var.name} is a table of {var.count} values: use 'load' or 'sin'")
    value = float(args[1]) if args[1].lower() in ("nan", "inf", "-inf") else _number(args[1], "VALUE")
    if var.kind != "f":
        if value != int(value):
            raise CommandError(f"{var.name} is an integer variable: give a whole number")
        value = int(value)
    session.ex.put(var.name, value)
    return f"{var.name} = {args[1]} (from the next tick)"


def cmd_get(session, args):
    if not args:
        raise CommandError("usage: get NAME...")
    out = []
    for name in args:
        var = _variable(session, name)
        value = session.fw[var.name]
        if var.count != 1:
            out.append(f"{var.name}[{var.count}] = {value[0]:g} {value[1]:g} ... {value[-1]:g}")
        else:
            out.append(f"{var.name} = {value:g}  (0x{var.address:08X})")
    return "\n".join(out)


def cmd_watch(session, args):
    for name in args:
        _variable(session, name)
    session.watch = list(args)
    return f"watching {' '.join(args)}" if args else "watch list cleared"


def cmd_display(session, args):
    last = DISPLAY_MODES - 1
    _args(args, 1, 1, f"display N   (0-{last}: the firmware's display modes)")
    mode = _number(args[0], "N")
    if mode != int(mode) or not 0 <= mode <= last:
        raise CommandError(f"display mode must be a whole number 0-{last}")
    session.ex.put("VF_display", mode)
    return f"display mode {int(mode)}"


def cmd_speed(session, args):
    _args(args, 1, 1, "speed X|max")
    speed = None if args[0] == "max" else _number(args[0], "speed")
    if speed is not None and speed <= 0:
        raise CommandError("speed must be positive, or 'max'")
    session.runner.pacer.set_speed(speed)
    return f"speed {'max' if speed is None else f'{speed:g}x real time'}"


def cmd_pause(session, args):
    _args(args, 0, 0, "pause")  # extra words refused, as save's and home's are
    session.runner.pause()
    return f"paused at t = {session.ex.time:.3f} s"


def cmd_resume(session, args):
    _args(args, 0, 0, "resume")  # extra words refused, as save's and home's are
    session.runner.resume()
    return "resumed"


def cmd_status(session, args):
    _args(args, 0, 0, "status")  # extra words refused, as save's and home's are
    s = session.status()
    return (
        f"t = {s['time']:.3f} s, controller {s['controller']}, trigger {s['trigger']:g}, cycles left {s['cycles']:g}, "
        f"save mode {s['save']:g} (k = {s['k']}), p = {s['p'][0]:.4f} {s['p'][1]:.4f} {s['p'][2]:.4f}, "
        f"e = {s['e'][0]:.4f} {s['e'][1]:.4f}, speed {s['speed']}, late ticks {s['late']} "
        f"(worst {s['worst_ms']:.2f} ms)" + (f", running {s['program']}" if s["program"] else "")
    )


def cmd_help(session, args):
    if args:
        command = COMMANDS.get(args[0])
        if command is None:
            raise CommandError(f"no command {args[0]!r}; 'help' lists them")
        return f"{command.usage}\n  {command.help}"
    width = max(len(c.usage) for c in COMMANDS.values())
    lines = [f"  {c.usage:<{width}}  {c.help.splitlines()[0]}" for c in COMMANDS.values()]
    return "\n".join(["commands (help CMD for one):", *lines, KEY_HELP])


def cmd_quit(session, args):
    _args(args, 0, 0, "quit")  # extra words refused, as save's and home's are
    raise Quit()


STATUS_HELP = """  The status line, e.g.  4 88[p1: 1.8089 p2: 0.4971 p3: 0.5438 e1: 1.7775 e2:1.8453] | ACD | ...
  is what Rpl.c's zWait_For() printed, then the emulator's own fields:
    4         VF_CYCNUM: the cycles left in this run (F12's cycle end sets 7)
    88        the last key's code, Rpl.c's $command: F1-F10 59-68, F12 88, Alt-I/S/Z 91/92/93
    p1 p2 p3  VF_p1 VF_p2 VF_p3: the rigid-body parameters the adaptive laws estimate
    e1 e2     VF_abs_err1, VF_abs_err2: the sum of |err| over the last finished cycle's ticks [rad]
              (divide by the points per cycle for the mean |error|)
    ACD       the controller (VF_controlflag);  trigger: Host_Trigger (1 while tracking)
    t         emulated time [s];  1x / max: the pacing;  late: ticks more than a tick behind
    test      the procedure running (test, run, home, an upload ...)
  The chart above: 'User1 * / User2 +', the firmware's two display channels, picked by
  'display N' (VF_display): 0 err1, err2 x 50 [rad]; 1 torques u/t2c [N m]; 10 p1, p2; 17 q1d, q2d."""


def _key_line() -> str:
    """F<flag> of every law in the firmware's table, and F7 (home), in key order."""
    keys = {flag: FLAG_NAMES[flag] for flag in CONTROLLERS.values()} | {7: FLAG_NAMES[7]}
    return "  ".join(f"F{flag} {keys[flag]}" for flag in sorted(keys))


KEY_HELP = (
    f"keys: {_key_line()}  (F1-F10: VF_controlflag 1-10)  "
    "F12 save trigger;  Alt-I inactive  Alt-S stay  Alt-Z zero  Ctrl-C inactive during a run  Ctrl-D quit"
)

COMMANDS: dict[str, Command] = {
    c.name: c
    for c in [
        Command("sin", "sin A1 F1 A2 F2", "download a sine (Download_sin) into traj.tra and the tables", cmd_sin),
        Command("circle", "circle [r xc yc tf]", "download the circle of Section 5.1", cmd_circle),
        Command(
            "load",
            "load [traj.tra] [--points N]",
            "read a trajectory file into the tables; VI_PTS is N, "
            "else traj.tra.json's, else Rpl.c's nPts (2000, or the last sin's)",
            cmd_load,
            files=True,
        ),
        Command("params", "params [addresss.c]", "load a parameter file (read_parameter)", cmd_params, files=True),
        Command(
            "exp", "exp [aaa.c]", "read the experiment file: controller and save mode for F12", cmd_exp, files=True
        ),
        Command(
            "test",
            "test",
            "the lab's whole session: home, params, exp, load, run, then the upload by itself (Rpl.c's RPL())\n"
            "  it says when F12 must come: before the last PD cycle's end (VF_CYCNUM, 1 if 0)",
            cmd_test,
        ),
        Command("run", "run [cycles]", "track the loaded trajectory (keys work), then hold", cmd_run),
        Command("save", "save", "the save trigger (F12)", cmd_save),
        Command(
            "upload", "upload [file]", "write what was saved (aaact.c) and the table (aaaref.c)", cmd_upload, files=True
        ),  # fmt: skip
        Command("home", "home", "go to (VF_q1, VF_q2) with PID (go_point)", cmd_home),
        Command("stay", "stay", "end the run: zero torque, hold reference here (Rpl.c's key 92)", _ending(KEY_STAY)),
        Command("zero", "zero", "end the run: zero torque, hold reference 0 (Rpl.c's key 93)", _ending(KEY_ZERO)),
        Command("inactive", "inactive", "end the run, zero torque", _ending(KEY_INACTIVE)),
        Command("payload", "payload KG", "the arm grips a payload at the end effector (Figures 3.4, 3.8)", cmd_payload),
        Command(
            "fault",
            "fault TARGET:KIND[=VALUE][@AT][+FOR]",
            "inject a fault from now, e.g. resolver1:stuck@2+0.5 (rpl run --list-faults)",
            cmd_fault,
        ),
        Command("faults", "faults [clear]", "list the injected faults, or take them all out", cmd_faults),
        Command("controller", "controller NAME|N", f"select {' '.join(CONTROLLERS)} or a seed number", cmd_controller),
        Command("set", "set NAME VALUE", "write a firmware variable (between ticks)", cmd_set, variables=True),
        Command("get", "get NAME...", "read firmware variables", cmd_get, variables=True),
        Command("watch", "watch NAME...", "show variables in the status line", cmd_watch, variables=True),
        Command(
            "display",
            "display N",
            "pick the firmware's display mode for the chart (User1 *, User2 +; 'help status' lists some)",
            cmd_display,
        ),
        Command("speed", "speed X|max", "pacing: X times real time or as fast as possible", cmd_speed),
        Command("pause", "pause", "stop emulated time", cmd_pause),
        Command("resume", "resume", "restart emulated time", cmd_resume),
        Command("status", "status", "one line of the session's state\n" + STATUS_HELP, cmd_status),
        Command("help", "help [CMD]", "this list, or one command", cmd_help),
        Command("quit", "quit", "leave the shell (Ctrl-D)", cmd_quit),
    ]
}


def execute(session: LabPC, line: str) -> str | None:
    """Run one typed line; returns the text to show (CommandError, Quit raise).
    A '#' at the line's start or after a blank begins a comment, as in a
    script (the eighth probe: live, `set VF_kp1 5 # tuned` was refused, and
    its recording, whose reader drops the comment, set the gain); a line
    that is not UTF-8 text (a Latin-1 terminal's bytes) is refused whole."""
    stray = not_utf8(line)
    if stray is not None:
        raise CommandError(f"a typed line is UTF-8 text, and byte 0x{stray:02x} is not: the line was not run "
                           "(retype it in UTF-8)")  # fmt: skip
    words = without_comment(line).split()
    if not words:
        return None
    command = COMMANDS.get(words[0])
    if command is None:
        import difflib

        close = difflib.get_close_matches(words[0], COMMANDS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise CommandError(f"unknown command {words[0]!r}{hint} ('help' lists the commands)")
    try:
        return command.run(session, words[1:])
    except (CommandError, Quit):
        raise
    except OSError as exc:  # the project's words, the file named (the eighth probe: "[Errno 36] File name too long")
        raise CommandError(os_error_line(exc)) from None
    except (traj.TrajectoryError, labfiles.LabFileError, RPLError, ValueError, KeyError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        raise CommandError(message) from None


__all__ = ["COMMANDS", "Command", "CommandError", "KEY_HELP", "Quit", "Ticks", "execute"]
