"""A keyboard session as a script: one action a line, `#` comments, the lab's
key names, emulated time.

    type LINE                  a shell command line, as typed at rpl>
    key NAME                   F1-F10, F12, Alt-I, Alt-S, Alt-Z, Ctrl-C
    wait N s                   N seconds of emulated time (rounded to ticks of 2 ms)
    wait N ticks               N ticks
    wait until idle            until the running procedure (test, run, home, ...) has ended
    expect NAME OP NUMBER      a firmware variable, OP one of == != < <= > >=
    expect file NAME records N an uploaded log in the working folder and its record count

A float variable is compared as the firmware stores it (the number rounded to
float32), an integer one exactly.  Every mistake is one ScriptError naming
the file and the line (`session.rpl:7: ...`); nothing is run then.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import TS, InputError
from nsklab.host.core.controllers import KEY_F1, KEY_F12, KEY_INACTIVE, KEY_STAY, KEY_ZERO
from nsklab.traj.cformat import finite_c_number

KEYS: dict[str, int | None] = {
    **{f"F{n}": KEY_F1 + n - 1 for n in range(1, 11)},
    "F12": KEY_F12,
    "Alt-I": KEY_INACTIVE,
    "Alt-S": KEY_STAY,
    "Alt-Z": KEY_ZERO,
    "Ctrl-C": None,  # the shell decides: inactive during a run, else a hint
}
"""The lab's key names and the seed's $command codes (Ctrl-C: see the shell)."""

OPS = {
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
}
MAX_WAIT_TICKS = 10**8  # 55 hours of emulated time: more is a typo
IDLE_LIMIT_TICKS = 300_000  # 600 s: 'wait until idle' gives up after it (exit 1)


class ScriptError(InputError):
    """A script that cannot be read; the message names the file and line."""


@dataclass(frozen=True)
class Action:
    line: int  # 1-based line number in the script
    text: str  # the line as written (comments and blanks stripped)


@dataclass(frozen=True)
class Type(Action):
    command: str


@dataclass(frozen=True)
class Key(Action):
    name: str  # canonical: one of KEYS


@dataclass(frozen=True)
class Wait(Action):
    ticks: int


@dataclass(frozen=True)
class WaitIdle(Action):
    pass


@dataclass(frozen=True)
class Expect(Action):
    name: str
    op: str
    number: float
    integer: bool  # compared exactly (an int variable), else in float32
    span: tuple[int, int]  # where the number is in the raw line (for --update)


@dataclass(frozen=True)
class ExpectFile(Action):
    file: str
    records: int
    span: tuple[int, int]


_KEY_BY_LOWER = {k.lower(): k for k in KEYS}
_EXPECT = re.compile(r"^expect\s+(\S+)\s*(==|!=|<=|>=|<|>)\s*(\S+)\s*$")
_EXPECT_FILE = re.compile(r"^expect\s+file\s+(\S+)\s+records\s+(\S+)\s*$")


_COMMENT = re.compile(r"(^|\s)#")


def without_comment(raw: str) -> str:
    """`raw` up to its comment: a '#' at the line's start or after a blank
    (a fault's #SEED, typed in a line, is no comment).  The one rule of a
    script's lines and the shell's typed lines."""
    m = _COMMENT.search(raw)
    return raw if m is None else raw[: m.start()]


def _strip_comment(raw: str) -> str:
    return without_comment(raw).strip()


def not_utf8(text: str) -> int | None:
    """The first byte of `text` that was not UTF-8 where it was read (kept
    as a surrogate escape, U+DC80-U+DCFF), or None."""
    return next((ord(c) - 0xDC00 for c in text if "\udc80" <= c <= "\udcff"), None)


def _finite(text: str, what: str) -> float:
    return finite_c_number(text, what, InputError)  # C's decimal form: not 1_000, not other scripts' digits


def parse_line(raw: str, line: int, firmware=None) -> Action | None:
    """One line of a script (None for a blank or comment line); raises
    ValueError saying what is wrong.  With `firmware`, expect names are
    checked against its variable table."""
    text = _strip_comment(raw)
    if not text:
        return None
    word, _, rest = text.partition(" ")
    rest = rest.strip()
    if word == "type":
        if not rest:
            raise InputError("type needs a command line: type sin 0.8 0.2 0.8 0.2")
        return Type(line, text, " ".join(rest.split()))
    if word == "key":
        name = _KEY_BY_LOWER.get(rest.lower())
        if name is None:
            raise InputError(f"no key {rest!r}: {', '.join(KEYS)}")
        return Key(line, text, name)
    if word == "wait":
        return _parse_wait(line, text, rest)
    if word == "expect":
        return _parse_expect(line, raw, text, firmware)
    raise InputError(f"unknown action {word!r}: type, key, wait, expect (one a line, # comments)")


def _parse_wait(line: int, text: str, rest: str) -> Action:
    words = rest.split()
    if words == ["until", "idle"]:
        return WaitIdle(line, text)
    if len(words) != 2 or words[1] not in ("s", "ticks"):
        raise InputError("wait N s, wait N ticks or wait until idle")
    value = _finite(words[0], "N")
    if value < 0:
        raise InputError(f"N must not be negative, got {words[0]!r}")
    ticks_given = value if words[1] == "ticks" else value / TS  # 1e308 s is inf ticks: compared before int()
    if ticks_given > MAX_WAIT_TICKS:  # (the seventh probe: `wait 1e308 s` was int()'s OverflowError, exit 70)
        raise InputError(f"a wait of {words[0]} {words[1]} is more than {MAX_WAIT_TICKS} ticks "
                         f"({MAX_WAIT_TICKS * TS:g} s)")  # fmt: skip
    if words[1] == "ticks":
        if value != int(value):
            raise InputError(f"ticks are whole, got {words[0]!r}")
        ticks = int(value)
    else:
        ticks = int(round(value / TS))
    if ticks > MAX_WAIT_TICKS:
        raise InputError(f"a wait of {ticks} ticks is more than {MAX_WAIT_TICKS} ({MAX_WAIT_TICKS * TS:g} s)")
    return Wait(line, text, ticks)


def _parse_expect(line: int, raw: str, text: str, firmware) -> Action:
    body = without_comment(raw)
    m = _EXPECT_FILE.match(text)
    if m:
        count = _finite(m.group(2), "N")
        if count < 0 or count != int(count):
            raise InputError(f"records N is a whole number >= 0, got {m.group(2)!r}")
        start = body.rindex(m.group(2))
        return ExpectFile(line, text, m.group(1), int(count), (start, start + len(m.group(2))))
    m = _EXPECT.match(text)
    if not m:
        raise InputError("expect NAME OP NUMBER (OP one of == != < <= > >=) or expect file NAME records N")
    name, op, number_text = m.groups()
    number = _finite(number_text, "NUMBER")
    integer = False
    if firmware is not None:
        var = firmware.variable(name)  # KeyError names the closest
        if var.count != 1:
            raise InputError(f"{name} is a table of {var.count} values: expect takes a scalar")
        integer = var.kind != "f"
        if not integer and abs(number) > float(np.finfo(np.float32).max):
            raise InputError(f"{name} is a float32: {number_text} is out of its range")
    start = body.rindex(number_text)
    return Expect(line, text, name, op, number, integer, (start, start + len(number_text)))


def parse_script(text: str, source: str = "script", firmware=None) -> list[Action]:
    """Every action of a script, in order; ScriptError at the first bad line."""
    actions = []
    for n, raw in enumerate(text.splitlines(), start=1):
        try:
            action = parse_line(raw, n, firmware)
        except (ValueError, KeyError) as exc:
            message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            raise ScriptError(f"{source}:{n}: {message}") from None
        if action is not None:
            actions.append(action)
    return actions


MAX_SCRIPT_BYTES = 1 << 20  # 1 MiB: some 30 000 lines of a session


def read_script(path, firmware=None) -> list[Action]:
    """parse_script of a file (a regular file of at most MAX_SCRIPT_BYTES);
    ScriptError when it cannot be read."""
    from nsklab.traj import safefile

    try:
        text = safefile.read_text(path, MAX_SCRIPT_BYTES, what="a session script")
    except InputError as exc:
        raise ScriptError(str(exc)) from None
    except OSError as exc:
        raise ScriptError(f"{path}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    return parse_script(text, str(path), firmware)


def holds(expect: Expect, value) -> bool:
    """Whether the firmware's `value` satisfies `expect`, compared as stored."""
    if expect.integer:
        return OPS[expect.op](int(value), expect.number)
    return bool(OPS[expect.op](np.float32(value), np.float32(expect.number)))


def number_text(value, integer: bool) -> str:
    """A firmware value as an expect line writes it: the shortest text that
    reads back to the same float32 (or the int)."""
    if integer:
        return str(int(value))
    text = str(np.float32(value))
    return text[:-2] if text.endswith(".0") else text


def count_records(path) -> int:
    """The records of an uploaded log: its non-empty lines."""
    with open(path, encoding="utf-8") as f:
        return sum(1 for line in f if line.strip())


def format_wait(ticks: int) -> str:
    return f"wait {ticks} ticks"


def _escaped(text: str) -> str:
    """`text` with the bytes that were not UTF-8 (and any other non-ASCII) as \\xNN: writable, readable back."""
    return text.encode("utf-8", "surrogateescape").decode("ascii", "backslashreplace")


RECORDING_TITLE = "rpl shell session recorded"
"""How every recording's first line begins (after its '# '): how --record knows an earlier one."""


def is_recording(path) -> bool:
    """Whether the regular file `path` begins as a recording rpl shell wrote."""
    from nsklab.traj import safefile

    start = f"# {RECORDING_TITLE} ".encode()
    try:
        return safefile.read_head(path, len(start)) == start
    except (OSError, InputError):
        return False


class SessionRecorder:
    """A session written as a script: each typed line and key at the tick
    boundary where it took effect, the ticks between them as waits."""

    def __init__(self, start_tick: int = 0):
        self.lines: list[str] = []
        self.last_tick = start_tick

    def _wait_until(self, tick: int) -> None:
        if tick > self.last_tick:
            self.lines.append(format_wait(tick - self.last_tick))
            self.last_tick = tick

    def typed(self, tick: int, command: str) -> None:
        """A typed line as `type LINE`; a line that runs nothing (a comment
        alone) or that the shell refuses unread (not UTF-8) as a comment: a
        recording always reads back, and replays what ran (the eighth probe:
        `type # a note` was a recording rpl refused, a non-UTF-8 line its
        internal error)."""
        self._wait_until(tick)
        line = " ".join(command.split())
        if not_utf8(line) is not None:
            self.lines.append(f"# typed, refused (not UTF-8 text): {_escaped(line)}")
        elif not without_comment(line).strip():
            self.lines.append(line if line.startswith("#") else f"# {line}")
        else:
            self.lines.append(f"type {line}")

    def key(self, tick: int, name: str) -> None:
        self._wait_until(tick)
        self.lines.append(f"key {name}")

    def text(self, end_tick: int, header: str = "") -> str:
        """The script, with a last wait up to `end_tick` (the session's end)."""
        self._wait_until(end_tick)
        head = [f"# {_escaped(line) if not_utf8(line) is not None else line}" for line in header.splitlines()]
        return "\n".join([*head, *self.lines, f"# end at tick {end_tick} ({end_tick * TS:.3f} s emulated)"]) + "\n"
