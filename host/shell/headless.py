"""`rpl shell --script FILE`: a keyboard session run with no terminal, as
fast as the machine goes, printing what the shell would show.

Each typed line and key is applied at a tick boundary, exactly where the
shell's ticking thread applies the live ones (Runner.call_between_ticks), so
the same inputs at the same ticks give the same lab files, byte for byte, as
a session typed at the terminal.  Emulated time moves by the script's waits
only: `speed`, `pause` and `resume` are answered as in the shell and change
nothing here.

Exit status: 0 every expect holds; 1 at the first that does not (the run
stops there, the line named) or a 'wait until idle' that never ends; the
CLI gives 2 for a script that cannot be read (ScriptError, with its line).
"""

from __future__ import annotations

import os
import sys
import time

from nsklab.firmware import Firmware, InputError
from nsklab.firmware._common import stream_error
from nsklab.host.core.executive import Pacer
from nsklab.host.lab.pc import LabPC, RescueFailed, capture_upload, folder_exists, rescue_upload
from nsklab.host.shell import prepare_workdir, start_session, uploads_line
from nsklab.host.shell.actions import press_key, type_line
from nsklab.host.shell.script import (
    IDLE_LIMIT_TICKS,
    RECORDING_TITLE,
    Expect,
    ExpectFile,
    Key,
    SessionRecorder,
    Type,
    Wait,
    WaitIdle,
    count_records,
    holds,
    number_text,
    read_script,
)
from nsklab.traj.atomic import write_text


class Unpaced(Pacer):
    """A pacer that never waits: `speed X` is remembered and shown, and the
    script still runs as fast as possible."""

    def wait_for_tick(self, tick: int) -> None:
        return


def run_script(path, workdir=".", update: bool = False, record=None, impl: str = "c", friction: str = "lugre",
               out=None) -> int:  # fmt: skip
    """Run the script at `path` in `workdir`; returns the exit status (0, 1
    at a failing expect; 4 or 6 for a failed upload, 5 when the working folder
    was removed, as rpl run's).
    With `update`, the numbers of `==` and `records` expects are rewritten
    from this run (the other comparisons are bounds: kept, and checked); with
    `record`, the session is written there as a script (waits in ticks).
    Raises ScriptError (exit 2) before anything runs for a bad script."""
    out = out or sys.stdout
    source = str(path)
    if update:  # rewritten in place: a process's open file (/dev/stdin) is no script file (the eighth probe)
        stream_error(path)
    actions = read_script(path, Firmware())
    intro = prepare_workdir(workdir)
    session = LabPC(workdir, impl=impl, speed=None, friction=friction)
    session.protected = (path,) + ((record,) if record is not None else ())  # an upload never replaces them
    session.runner.pacer = Unpaced(None)

    def say(text, style: str = "") -> None:
        for line in str(text).splitlines() or [""]:
            out.write(line + "\n")

    session.runner.on_message = say
    start_session(session, workdir, intro, say)
    recorder = SessionRecorder() if record is not None else None
    header = (f"{RECORDING_TITLE} {time.strftime('%Y-%m-%d %H:%M')} from {source} (impl {impl}, "
              f"friction {friction})")  # fmt: skip
    try:
        return _run_actions(session, actions, path, update, record, recorder, header, say)
    except KeyboardInterrupt:  # Ctrl-C: what was recorded so far is kept, and said (then exit 130)
        if recorder is not None:
            end = session.ex.tick_count
            try:
                write_text(record, recorder.text(end, f"{header}\ninterrupted (Ctrl-C) at tick {end}"))
                say(f"{source}: interrupted at tick {end}; the session up to it is recorded in {record}")
            except (OSError, InputError) as exc:
                say(f"{source}: interrupted at tick {end}; --record {record} not written: {exc}")
        raise


def _run_actions(session, actions, path, update, record, recorder, header, say) -> int:
    """run_script's actions in order; the exit status."""
    source = str(path)
    step = session.runner.step
    updates: dict[int, tuple[tuple[int, int], str]] = {}
    failed: list[str] = []
    refused: list[str] = []  # the typed lines refused (a refused upload's records are kept at the end)
    expects = 0
    for n, action in enumerate(actions):
        where = f"{source}:{action.line}"
        if isinstance(action, Type):
            if recorder is not None and action.command.split()[0] != "quit":
                recorder.typed(session.ex.tick_count, action.command)
            if type_line(session, action.command, say, refused):
                rest = len(actions) - n - 1
                later = f"; its {rest} later line(s) are not run" if rest else ""
                say(f"{where}: quit: the script ends here{later}")
                break
        elif isinstance(action, Key):
            if recorder is not None:
                recorder.key(session.ex.tick_count, action.name)
            press_key(session, action.name, say)
        elif isinstance(action, Wait):
            left = action.ticks
            while left > 0:
                left -= max(1, step(most=left))  # as `left` steps would (a step that ran none counts one)
        elif isinstance(action, WaitIdle):
            waited = 0
            while session.runner.busy:
                if waited >= IDLE_LIMIT_TICKS:
                    say(f"{where}: {action.text}: '{session.runner.program_name}' still running after "
                        f"{IDLE_LIMIT_TICKS} ticks ({IDLE_LIMIT_TICKS * 0.002:g} s emulated)")  # fmt: skip
                    if recorder is not None:  # said, as at a failing expect (CI's hypothesis example: F7, home,
                        # during test(), then `wait until idle`: the recording was not written, unsaid)
                        say(f"{source}: --record {record} not written: the script stopped at its wait")
                    return _keep_refused_upload(session, refused, source, say) or upload_status(session) or 1
                waited += max(1, step(most=IDLE_LIMIT_TICKS - waited))
        else:
            expects += 1
            verdict, value = check(session, action)
            if update and (action.op == "==" if isinstance(action, Expect) else value is not None):
                updates[action.line] = (action.span, number_text(value, getattr(action, "integer", True)))
                verdict = True
            shown = _missing(session, action) if value is None else number_text(value, getattr(action, "integer", True))
            if verdict:
                say(f"{where}: {action.text}: holds ({shown})")
            else:
                say(f"{where}: {action.text}: FAILS, it is {shown}")
                failed.append(where)
                if not update:
                    if recorder is not None:
                        say(f"{source}: --record {record} not written: the script stopped at its failing expect")
                    return _keep_refused_upload(session, refused, source, say) or upload_status(session) or 1
    end = session.ex.tick_count
    if recorder is not None:
        write_text(record, recorder.text(end, header))
    if update and failed:  # a bound that fails is the script's verdict: nothing is rewritten from a failed run
        say(f"{source}: not rewritten: {len(failed)} expect bounds fail (--update rewrites only a run that passes)")
    elif update:
        write_updates(path, updates)
        say(f"{source}: {len(updates)} expect numbers rewritten from this run")
    kept = _keep_refused_upload(session, refused, source, say)
    verdict = f"{expects - len(failed)} of {expects} expects hold" if failed else f"all {expects} expects hold"
    say(f"{source}: {verdict}; {end} ticks ({end * 0.002:.3f} s emulated); {uploads_line(session)}")
    status = kept or upload_status(session)
    if not status and not folder_exists(session.workdir):  # the seventh probe: a test() cut by it ended exit 0
        say(f"{source}: the working folder {session.workdir_absolute} was removed during the script: what needed "
            "its files could not run (exit 5)")  # fmt: skip
        return EXIT_IO
    return status or (1 if failed else 0)


EXIT_IO = 5  # as rpl run's (host/cli.py): a file could not be written or read


def _keep_refused_upload(session: LabPC, refused: list[str], source: str, say) -> int:
    """A script that typed an upload that was refused (a folder in the
    name's place, a folder made read-only) and ended with those records
    never uploaded: they are kept in a rescue file, as a failed write's are,
    and the script's status is rpl run's for it (4; 6 when no rescue could
    be written).  The seventh probe: the records were said "gone with the
    session" and the script exited 0.  0 when nothing needed keeping."""
    uploads = [line for line in refused if line.split()[:1] == ["upload"]]
    left = session.unuploaded_records()
    if not uploads or not left:
        return 0
    pending = capture_upload(session)
    try:
        rescue = rescue_upload(pending, session.workdir)
    except RescueFailed as exc:
        say(f"{source}: '{uploads[-1]}' was refused and the script ended: {exc}")
        return 6
    say(f"{source}: '{uploads[-1]}' was refused and the script ended: its {left} records are kept in {rescue} (exit 4)")
    session.mark_kept(rescue, pending.data)  # kept: no longer said to be gone with the session
    return 4


def upload_status(session: LabPC) -> int:
    """The exit status of uploads that failed, as rpl run's (README): 6 when
    a run's data was lost (no rescue could be written), 4 when it is kept in
    a rescue file; 0 when none failed."""
    kinds = {kind for kind, _ in session.failed_uploads}
    return 6 if "lost" in kinds else 4 if "rescued" in kinds else 0


def _missing(session: LabPC, action) -> str:
    """How an `expect file` target that gave no records is shown."""
    import os

    target = session.path(action.file)
    return "not a regular file" if os.path.lexists(target) and not target.is_file() else "no such file"


def check(session: LabPC, action) -> tuple[bool, object]:
    """(holds, the value found) for an expect; the value of a missing file is None."""
    if isinstance(action, ExpectFile):
        target = session.path(action.file)
        if not target.is_file():
            return False, None
        found = count_records(target)
        return found == action.records, found
    assert isinstance(action, Expect)
    value = session.fw[action.name]
    return holds(action, value), value


def write_updates(path, updates: dict[int, tuple[tuple[int, int], str]]) -> None:
    """Rewrite the numbers at their spans, line by line, atomically."""
    from nsklab.host.shell.script import MAX_SCRIPT_BYTES
    from nsklab.traj import safefile

    lines = safefile.read_text(path, MAX_SCRIPT_BYTES, what="a session script").splitlines(keepends=True)
    for number, ((start, end), text) in updates.items():
        raw = lines[number - 1]
        lines[number - 1] = raw[:start] + text + raw[end:]
    # a script reached through a symlink is rewritten where it is (the eighth probe: the link was replaced by an
    # updated copy, the script itself left as it was, unsaid)
    write_text(os.path.realpath(path), "".join(lines))
