"""What a typed line and a key do to the session, run at a tick boundary:
one code path for the terminal, a script and a recording (so a recorded
session replays to the same bits and the same messages)."""

from __future__ import annotations

from collections.abc import Callable

from nsklab.host.core.controllers import KEY_INACTIVE
from nsklab.host.lab.pc import LabPC
from nsklab.host.shell.commands import CommandError, Quit, execute
from nsklab.host.shell.script import KEYS

Say = Callable[..., None]  # say(text, style="")


def type_line(session: LabPC, line: str, say: Say, refused: list[str] | None = None) -> bool:
    """Run one typed line as the shell does (echo, answer or one-line
    error); True when it asks to leave.  A refused line is added to
    `refused` when one is given (a script keeps what a refused upload would
    have written: host/shell/headless.py)."""
    say(f"rpl> {line}", "class:prompt")
    try:
        text = execute(session, line)
    except CommandError as exc:
        say(str(exc), "class:log.error")
        if refused is not None:
            refused.append(line)
    except Quit:
        return True
    else:
        if text:
            say(text)
    return False


def press_key(session: LabPC, name: str, say: Say) -> None:
    """A key by its lab name (script.KEYS).  Ctrl-C is inactive during a
    run or a procedure, else a hint."""
    code = KEYS[name]
    if code is not None:
        say(session.press(code))
    elif session.runner.busy or session.fw["Host_Trigger"] == 1.0:
        say("Ctrl-C: " + session.press(KEY_INACTIVE))
    else:
        say("(Ctrl-D or 'quit' leaves the shell)")
