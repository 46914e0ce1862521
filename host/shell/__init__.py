"""`rpl shell`: the lab PC in a terminal (prompt-toolkit).

One app-state object (the LabPC session); key bindings from a factory; the status
toolbar and the strip chart are pure functions of the state; the executive
ticks on a background thread and the screen refreshes five times a second.

Keys as on the lab PC: F1-F10 set VF_controlflag to 1-10 (the seed's
$command - 58: F1 ACS, F2 ACD, F3 CT, F4 AC, F7 home, F8 CT + LuGre, F10 PD),
F12 the save trigger.  The seed's three Windows keys (91, 92, 93) are Alt-I
(inactive), Alt-S (stay) and Alt-Z (zero); Ctrl-C during a run is inactive.
"""

from __future__ import annotations

import errno
import gc
import os
import re
import sys
import threading
import time
from collections import deque
from pathlib import Path

from prompt_toolkit.application import Application
from prompt_toolkit.buffer import Buffer
from prompt_toolkit.completion import Completer, Completion, PathCompleter
from prompt_toolkit.data_structures import Point
from prompt_toolkit.document import Document
from prompt_toolkit.key_binding import KeyBindings, merge_key_bindings
from prompt_toolkit.keys import Keys
from prompt_toolkit.layout import HSplit, Layout, Window
from prompt_toolkit.layout.controls import BufferControl, FormattedTextControl
from prompt_toolkit.layout.dimension import Dimension
from prompt_toolkit.layout.processors import BeforeInput
from prompt_toolkit.styles import Style

from nsklab.firmware import InputError
from nsklab.host.interrupts import CTRL_C_IGNORED_BY_THE_CALLER, forward_stop_signals, held_sigint
from nsklab.host.lab.pc import LabPC, init_workdir
from nsklab.host.shell import chart
from nsklab.host.shell.actions import press_key, type_line
from nsklab.host.shell.commands import COMMANDS, KEY_HELP
from nsklab.host.shell.history import MAX_ENTRY, folder_history
from nsklab.host.shell.script import RECORDING_TITLE, SessionRecorder, without_comment
from nsklab.traj.atomic import make_folder, write_text

LAB_FILES = ("address.c", "addresss.c", "aaa.c", "traj.tra")
LOG_LINES = 200  # messages the shell keeps in view; the window scrolls to the newest
MAX_LINE = MAX_ENTRY  # characters a typed line holds (a longer one is dropped and said), 4096

STYLE = Style.from_dict(
    {
        "toolbar": "reverse",
        "toolbar.keys": "reverse italic",
        "chart.one": "ansiyellow bold",
        "chart.two": "ansicyan bold",
        "chart.zero": "ansibrightblack",
        "chart.scale": "ansibrightblack",
        "log.error": "ansired",
        "prompt": "bold",
    }
)


class ShellCompleter(Completer):
    """Commands first; then variable names or file names as the command takes."""

    def __init__(self, session: LabPC):
        self.session = session
        self.paths = PathCompleter(get_paths=lambda: [str(session.workdir)])

    def get_completions(self, document, complete_event):
        text = document.text_before_cursor
        words = text.split()
        if len(words) == 0 or (len(words) == 1 and not text.endswith(" ")):
            prefix = words[0] if words else ""
            for name in COMMANDS:
                if name.startswith(prefix):
                    yield Completion(name, -len(prefix))
            return
        command = COMMANDS.get(words[0])
        if command is None:
            return
        prefix = "" if text.endswith(" ") else words[-1]
        if command.variables:
            for name in self.session.fw.names():
                if name.startswith(prefix):
                    yield Completion(name, -len(prefix))
        elif command.files:
            yield from self.paths.get_completions(Document(prefix, len(prefix)), complete_event)


def toolbar_text(session: LabPC) -> list[tuple[str, str]]:
    """The status toolbar: what the seed printed (cycles, last key, p1 p2 p3,
    e1 e2), controller, trigger, time, pacing, lateness, and the keys."""
    s = session.status()
    run = f" | {s['program']}" if s["program"] else ""
    pace = "paused" if s["paused"] else s["speed"]
    line1 = (
        f" {s['cycles']:g} {s['key']}[p1:{s['p'][0]: 6.4f} p2:{s['p'][1]: 6.4f} p3:{s['p'][2]: 6.4f} "
        f"e1:{s['e'][0]: 6.4f} e2:{s['e'][1]:6.4f}] | {s['controller']} | trigger {s['trigger']:g} | "
        f"t {s['time']:8.3f} s | {pace} | late {s['late']} (worst {s['worst_ms']:.1f} ms){run} "
    )
    lines = [("class:toolbar", line1 + "\n")]
    if session.watch:
        watched = "  ".join(f"{n}={_fmt(session.fw[n])}" for n in session.watch)
        lines.append(("class:toolbar", f" {watched} \n"))
    lines.append(("class:toolbar.keys", " " + KEY_HELP + " "))
    return lines


def _fmt(value) -> str:
    try:
        return f"{value:g}"
    except (TypeError, ValueError):
        return str(value)


class ShellState:
    """The shell's own state next to the session: the message log."""

    def __init__(self, session: LabPC):
        self.session = session
        self.log: deque[tuple[str, str]] = deque(maxlen=200)
        self._lock = threading.Lock()
        self._shown: int | None = None  # lines in the last log_text
        self.added = 0  # lines added in all
        self.drawn = 0  # of them, the ones the last log_text could show (a line added later was never on screen)
        self.transcript = None  # a Transcript when standard output is no terminal: every line written once
        self.history_note: str | None = None  # why the typed lines are kept in memory only, if they are
        session.runner.on_message = self.add

    def add(self, text: str, style: str = "") -> None:
        with self._lock:
            for line in str(text).splitlines() or [""]:
                self.log.append((style, line))
                self.added += 1
                if self.transcript is not None:
                    self.transcript.add(line)

    def never_drawn(self) -> list[str]:
        """The lines added since the screen was last drawn (at most the log's
        200): what a terminal shell prints after its screen is gone -- the
        eighth probe: an upload typed just before quit failed unsaid, its
        rescue file unnamed, its loss unsaid."""
        with self._lock:
            count = min(self.added - self.drawn, len(self.log))
            return [line for _, line in list(self.log)[len(self.log) - count :]] if count > 0 else []

    def cursor_line(self, height: int = 200) -> int:
        """The last line of the text log_text last returned (of log_text(height)
        before any): the message window keeps its (hidden) cursor there, so the
        newest message is in view.  prompt-toolkit asks for the text and then
        for the cursor; a message added between the two (the ticking thread
        writes them) must not put the cursor below the text it drew."""
        with self._lock:
            shown = self._shown if self._shown is not None else min(len(self.log), height)
            return max(0, shown - 1)

    def log_text(self, height: int) -> list[tuple[str, str]]:
        with self._lock:
            lines = list(self.log)[-height:]
            self._shown = len(lines)
            self.drawn = self.added
        return [(style, line + "\n") for style, line in lines]


def at_boundary(session: LabPC, action) -> None:
    """Run `action` at the next tick boundary on the ticking thread (at once
    when no thread ticks): a line or a key takes effect at a known tick."""
    thread = session.runner._thread
    if thread is not None and thread.is_alive():
        session.runner.call_between_ticks(action)
    else:
        action()


def make_key_bindings(state: ShellState, app_exit, recorder: SessionRecorder | None = None) -> KeyBindings:
    """F1-F10, F12, Alt-I/S/Z, Ctrl-C, Ctrl-D; each key at a tick boundary."""
    kb = KeyBindings()
    session = state.session

    def key(name):
        def at_tick():
            if recorder is not None:
                recorder.key(session.ex.tick_count, name)
            press_key(session, name, state.add)

        at_boundary(session, at_tick)

    def press(name):
        def handler(event):
            key(name)

        return handler

    for n in range(1, 11):
        kb.add(f"f{n}")(press(f"F{n}"))
    kb.add("f12")(press("F12"))
    kb.add("escape", "i")(press("Alt-I"))
    kb.add("escape", "s")(press("Alt-S"))
    kb.add("escape", "z")(press("Alt-Z"))

    @kb.add("c-c")
    @kb.add("<sigint>")  # a SIGINT to a shell reading a pipe (no terminal to type ^C): the Ctrl-C key, as typed
    def _(event):
        buffer = event.app.current_buffer
        if buffer.text and not (session.runner.busy or session.fw["Host_Trigger"] == 1.0):
            buffer.reset()  # the terminal's own: nothing reaches the session
        else:
            key("Ctrl-C")

    @kb.add("c-d")
    def _(event):
        if not event.app.current_buffer.text:
            app_exit(event.app)

    @kb.add("c-@")  # over emacs's start-selection: with a selection made, Enter takes no line and no key types (a
    def _(event):  # NUL in piped input, Ctrl-Space typed: every later line was lost, the seventh probe); nothing here
        pass

    @kb.add(Keys.Vt100MouseEvent)  # over prompt-toolkit's own: the shell asks the terminal for no mouse reports, so
    def _(event):  # such a sequence is an ANSI colour code in piped or pasted text (`\x1b[31m`), whose parse as a
        pass  # report was a traceback and "Press ENTER to continue..." for ever (the seventh probe): dropped

    return kb


def build_app(session: LabPC, input=None, output=None, chart_height: int = 12,
              recorder: SessionRecorder | None = None, recall_earlier: bool = True) -> Application:  # fmt: skip
    """The shell's Application on `session` (input/output for tests); with
    `recorder`, every typed line and key is noted at its tick; without
    `recall_earlier` (piped input) the history offers this session's lines only."""
    state = ShellState(session)

    def leave(app, typed: str = ""):
        """End the session here: ticking stops (what was typed before runs
        at the last boundary, the recording ends there), then the app."""
        session.runner.stop()
        if typed:
            state.add(f"rpl> {typed}", "class:prompt")
        if app.is_running and not (app.future is not None and app.future.done()):
            app.exit(result="bye")

    overlong = [False]  # the line being typed passed MAX_LINE: dropped up to its Enter, or until it is cleared
    dropping = [False]

    def on_insert(buffer: Buffer) -> None:
        """A line longer than MAX_LINE is dropped as it comes (prompt-toolkit's
        work per character grows with the line: a 100 kB pasted line took
        minutes), and said once at its Enter."""
        if len(buffer.text) > MAX_LINE:
            overlong[0], dropping[0] = True, True
            try:
                buffer.reset()
            finally:
                dropping[0] = False

    line_keys = KeyBindings()

    @line_keys.add("c-u")  # emacs's unix-line-discard, and the line is a new one even when the overlong one's
    def _(event):  # reset had left it empty (the fifteenth probe: 50 000 pasted, Ctrl-U, and `get` was dropped)
        overlong[0] = False
        event.current_buffer.delete_before_cursor(count=len(event.current_buffer.document.text_before_cursor))

    def on_change(buffer: Buffer) -> None:
        """A line the user clears (Ctrl-U, Ctrl-C, backspace to its start) is a new line: the next
        command typed is no part of the overlong one (the fourteenth probe: it was dropped with it)."""
        if overlong[0] and not dropping[0] and not buffer.text:
            overlong[0] = False

    def accept(buffer: Buffer) -> bool:
        if overlong[0]:
            overlong[0] = False
            state.add(f"a typed line holds at most {MAX_LINE} characters: that one was dropped", "class:log.error")
            return False
        line = buffer.text.strip()
        if not line:
            return False
        if without_comment(line).split() == ["quit"]:  # at once: piped input may end right after it ('quit now':
            # its usage; `quit # done` is quit, as in a script: the ninth probe)
            leave(app, line)
            return False

        def at_tick():
            if recorder is not None and line.split()[0] != "quit":
                recorder.typed(session.ex.tick_count, line)
            if type_line(session, line, state.add):  # not reached: quit is handled at once
                app.loop.call_soon_threadsafe(leave, app)

        at_boundary(session, at_tick)
        return False

    def history_said(text: str, style: str = "") -> None:  # said at once, and again in the bye line (the eighth
        state.history_note = text  # probe: said at the start, it scrolled away before anyone read it)
        state.add(text, style)

    # memory, said once, when it cannot be written
    history = folder_history(session.workdir, history_said, recall_earlier)
    buffer = Buffer(completer=ShellCompleter(session), history=history, accept_handler=accept, multiline=False,
                    complete_while_typing=False, on_text_insert=on_insert, on_text_changed=on_change)  # fmt: skip

    def chart_fragments():
        width = max(20, (app.output.get_size().columns if app.output else 80) - 1)
        rows = chart.render(session.ex.history, width, chart_height)
        out = [("class:chart.scale", f" User1 * / User2 +  (display mode {session.fw['VF_display']:g})\n")]
        for row in rows:
            out.extend(row)
            out.append(("", "\n"))
        return out

    body = HSplit(
        [
            Window(FormattedTextControl(chart_fragments), height=chart_height + 1),
            Window(
                FormattedTextControl(
                    lambda: state.log_text(LOG_LINES),
                    show_cursor=False,
                    get_cursor_position=lambda: Point(0, state.cursor_line(LOG_LINES)),
                ),
                height=Dimension(min=3, preferred=8),
                wrap_lines=True,
            ),  # fmt: skip
            Window(BufferControl(buffer, input_processors=[BeforeInput("rpl> ", style="class:prompt")]), height=1),
            Window(
                FormattedTextControl(lambda: toolbar_text(session)), height=Dimension(min=2, max=3), wrap_lines=True
            ),  # fmt: skip
        ]
    )
    app = Application(
        layout=Layout(body, focused_element=buffer),
        key_bindings=merge_key_bindings([make_key_bindings(state, leave, recorder), line_keys]),
        style=STYLE,
        full_screen=True,
        refresh_interval=0.2,
        input=input,
        output=output,
    )
    app.timeoutlen = ESCAPE_WAIT  # a lone Esc waits this long for its key (prompt-toolkit's 1 s: the tenth
    # probe's Esc, then `status` typed 0.8 s later, was Alt-S, "stay", and ended the run in progress)
    app.shell_state = state
    app.shell_leave = leave  # the session's end as `quit` makes it (SIGTERM, SIGHUP: run_shell)
    _paste_as_typed(app.input)
    return app


ESCAPE_WAIT = 0.3  # s: a lone Esc, flushed as a key after prompt-toolkit's ttimeoutlen (0.5 s), waits this
# long for the key it may prefix: Esc, then a key within about 0.8 s, is Alt-key (a terminal sends Alt-S as ESC s)


PASTE_MARKS = ("\x1b[200~", "\x1b[201~")  # a terminal's bracketed paste: its start and end


CSI_LONGEST = 32  # characters of a CSI's parameters and intermediates: a mouse report or a CPR takes about 12
_CSI_BODY = re.compile(r"[\x30-\x3f\x20-\x2f]*")
_CSI_FINAL = re.compile(r"[\x40-\x7e]")
ESC_RUN_LONGEST = 2  # ESCs in a row a key sends: Esc then Alt-Esc, or Alt and a CSI key (ESC ESC [ A)
_ESC_RUN = re.compile(f"\x1b{{{ESC_RUN_LONGEST + 1},}}")


def _without_paste_marks(data: str) -> str:
    """`data` with every bracketed-paste mark dropped, also those that
    dropping one makes (``ESC [2`` + ``ESC [200~`` + ``00~``)."""
    while any(mark in data for mark in PASTE_MARKS):
        for mark in PASTE_MARKS:
            data = data.replace(mark, "")
    return data


_ALT_KEY = re.compile(r"\x1b(?=[^\x00-\x1f\x1b\[O\x7f])")  # an Alt-key's ESC: one before a plain character


def _past_the_alt_keys_of_a_read(data: str) -> str:
    """`data` with the ESC of each Alt-key past the first ESCAPES_PER_READ
    dropped, its key then typed as a plain one: a pasted blob of Alt-keys
    (ESC x * 50 000) cost prompt-toolkit's parser and key processor seconds,
    the DSP's ticks late (the fifteenth probe).  Typed, a read holds one."""
    seen = 0

    def kept(match) -> str:
        nonlocal seen
        seen += 1
        return match.group() if seen <= ESCAPES_PER_READ else ""

    return _ALT_KEY.sub(kept, data) if data.count("\x1b") > ESCAPES_PER_READ else data


class EscapeBound:
    """Terminal input with every CSI (``ESC [`` ... final byte) longer than
    CSI_LONGEST, or cut by a control byte before its final byte, dropped
    before prompt-toolkit's parser sees it: the parser's work grows with the cube of a sequence's length
    (the tenth probe: ``ESC [`` + 5000 digits held the shell for minutes, the
    DSP's ticks starved).  A CSI cut by the end of a read is held until the
    next read or the key flush (flush()), so a split one is judged whole.
    A run of ESCs longer than any key sends is cut to its last
    ESC_RUN_LONGEST: held whole, a pasted run of 100 000 was re-read at
    every read and given to the parser in one block, each ESC a key (the
    thirteenth probe: the shell deaf for minutes).  What is held is thus
    at most two ESCs and a CSI's CSI_LONGEST + 3 characters."""

    def __init__(self) -> None:
        self._held = ""
        self._dropping = False

    def feed(self, data: str) -> str:
        """What of `data` (after what was held) goes on to the parser now,
        bracketed-paste marks dropped first: dropped after, one inside a CSI
        rejoined its halves into an overlong one (the eleventh probe:
        ``ESC [`` + ``ESC [200~`` + 5000 digits held the shell again)."""
        data, self._held = _ESC_RUN.sub("\x1b" * ESC_RUN_LONGEST, _without_paste_marks(self._held + data)), ""
        out, i = [], 0
        while i < len(data):
            if self._dropping:  # the rest of an overlong CSI's body, then its final byte, if it has one
                end = _CSI_BODY.match(data, i).end()
                if end == len(data):
                    return "".join(out)
                self._dropping = False
                i = end + 1 if _CSI_FINAL.match(data, end) else end
                continue
            start = data.find("\x1b[", i)
            # an ESC just before a CSI that is dropped or held goes with it: passed on, it would stay the parser's
            # pending prefix and join what follows the dropped CSI (the twelfth probe: ESC, a dropped CSI, then
            # `[` + 5000 digits, was ESC [ + 5000 digits to the parser)
            before = data[i:] if start < 0 else data[i:start]
            plain = before.rstrip("\x1b")
            if start < 0:
                out.append(plain)
                self._held = before[len(plain) :]  # ESCs that may begin a CSI: judged with the next read
                break
            end = _CSI_BODY.match(data, start + 2).end()
            if end - (start + 2) > CSI_LONGEST:
                out.append(plain)
                self._dropping, i = True, end
            elif end == len(data):
                out.append(plain)
                self._held = before[len(plain) :] + data[start:]  # cut by the read: judged with the next
                break
            elif _CSI_FINAL.match(data, end):
                out.append(before + data[start : end + 1])
                i = end + 1
            else:  # cut by a control byte or another ESC: no terminal sends it, and passed on it would stay the
                out.append(plain)  # parser's pending prefix for what follows (the eleventh probe): dropped
                i = end
        return "".join(out)

    def flush(self) -> str:
        """What was held (prompt-toolkit's key flush: no more input came)."""
        held, self._held = self._held, ""
        return held


ESCAPES_PER_READ = 4  # Escape keys (a lone Esc, an Alt-key's first half) one read gives on; typed, a read has one


class TypedRuns:
    """The keys the parser finds, given on to prompt-toolkit with each run of
    plain printable characters of one read as one key, the paste key whose
    binding inserts its text (a bracketed paste's, with no marks: no line
    ends are in a run).  prompt-toolkit's work is per key (its bindings'
    filters, its cache), about half a millisecond each here: a pasted 20 kB,
    key by key, held the interpreter for seconds and the DSP's ticks were
    seconds late (the fourteenth probe).  Typed by hand, a key is a read of
    its own: a run of one, the key itself.  The key after an Escape is its
    own (Esc then s is Alt-S); past ESCAPES_PER_READ Escapes in one read (a
    pasted blob of Alt-keys: 50 000 held the shell for 90 s) an Escape is
    dropped and the key after it typed as a plain one."""

    def __init__(self, deliver) -> None:
        self._deliver, self._run, self._after_escape, self._escapes = deliver, [], False, 0

    def key(self, press) -> None:
        if press.key == Keys.Escape:
            self._escapes += 1
            if self._escapes > ESCAPES_PER_READ:
                return
        plain = press.key == press.data and len(press.data) == 1 and press.data.isprintable()
        if plain and not self._after_escape:
            self._run.append(press.data)
            return
        self._give_run()
        self._after_escape = press.key == Keys.Escape
        self._deliver(press)

    def end_of_read(self) -> None:
        """What a read brought is all given on."""
        self._give_run()
        self._escapes = 0

    def _give_run(self) -> None:
        if self._run:
            from prompt_toolkit.key_binding import KeyPress

            text, self._run = "".join(self._run), []
            self._deliver(KeyPress(text, text) if len(text) == 1 else KeyPress(Keys.BracketedPaste, text))


def _paste_as_typed(input) -> None:
    """Pasted text is typed text: its lines run one by one, as the lab PC's
    keyboard took them.  prompt-toolkit's bracketed paste held everything
    after a start mark until an end mark (the eighth probe: a lone
    `\x1b[200~`, piped or typed, swallowed every later line, quit and Ctrl-C
    included), and made a pasted block of lines one line.  The marks are
    dropped before the parser sees them (EscapeBound: one split across two
    reads is held, as any CSI cut by a read, and judged whole)."""
    parser = getattr(input, "vt100_parser", None)  # Vt100Input, the pipe input too; none in a test's DummyInput
    if parser is None or not hasattr(parser, "_in_bracketed_paste"):
        return
    feed, flush = parser.feed, parser.flush
    bound = EscapeBound()  # drops the paste marks too
    runs = TypedRuns(parser.feed_key_callback)
    parser.feed_key_callback = runs.key

    def typed_feed(data: str) -> None:
        feed(_past_the_alt_keys_of_a_read(bound.feed(data)))
        runs.end_of_read()

    def flush_held() -> None:
        held = bound.flush()
        if held:
            feed(held)
        flush()
        runs.end_of_read()

    parser.feed, parser.flush = typed_feed, flush_held


def _say_loop_errors(app: Application, workdir) -> None:
    """An exception in the input's event loop (a key binding's, prompt-
    toolkit's own) is one line in the log, the traceback in a file, and the
    session goes on -- never prompt-toolkit's traceback and "Press ENTER to
    continue...", which no piped input answers (the seventh probe: a hang)."""
    import asyncio
    import traceback

    from nsklab.host.oserrors import internal_error_file

    def handler(loop, context) -> None:
        exc = context.get("exception")
        if isinstance(exc, OSError) and exc.errno == errno.EIO:  # the terminal closed (its redraw's EIO): a hang-up,
            app.shell_leave(app)  # no bug -- the session ends as by quit (the eighth probe: a traceback file left)
            return
        if exc is None:
            text = str(context.get("message", "an error in the input's event loop"))
        else:
            text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            where = internal_error_file(workdir, text)
            text = f"{type(exc).__name__}: {' '.join(str(exc).split())} (the traceback is in {where})"
        app.shell_state.add(f"internal error in the shell's input, the session goes on: {text}", "class:log.error")

    asyncio.get_running_loop().set_exception_handler(handler)


def _leave_on_stop_signals(app: Application, ended_by: list):
    """SIGTERM and SIGHUP end the session as `quit` does (the running upload
    written, what is lost said) and the command then as on Ctrl-C: the
    fourth probe's `kill PID` or closed terminal killed the shell at once,
    cutting an upload (its staging file left).  Returns the function that puts
    the earlier handlers back."""

    def on_signal(signum, frame):
        ended_by.append(signum)
        loop = getattr(app, "loop", None)
        if loop is not None and app.is_running:
            loop.call_soon_threadsafe(app.shell_leave, app)

    return forward_stop_signals(on_signal)


def prepare_workdir(workdir) -> str:
    """An empty working folder gets the default lab files; say what is there."""
    workdir = Path(workdir)
    make_folder(workdir)  # a file or FIFO of that name: one line, not errno's words
    present = [n for n in LAB_FILES if (workdir / n).exists()]
    if not present:
        written = init_workdir(workdir)
        return f"{workdir}: new working folder, wrote {', '.join(written)} (Section 5.2 gains, sine, ACD, save mode 5)"
    missing = [n for n in LAB_FILES if n not in present]
    return f"{workdir}: lab files {' '.join(present)}" + (f"; missing {' '.join(missing)}" if missing else "")


def uploads_line(session: LabPC) -> str:
    """The files the session uploaded, each named once (how many generations)."""
    names = [os.path.basename(u.path) for u in session.uploads]
    counts = {n: names.count(n) for n in names}
    line = ", ".join(n if c == 1 else f"{n} ({c} generations)" for n, c in counts.items()) or "nothing uploaded"
    left = session.unuploaded_records()
    if left:  # said, not dropped silently (the final probe: F12, then quit: only "nothing uploaded")
        line += (f"; {left} records saved since the last upload were not uploaded: they are gone with the session "
                 "('upload NAME' before quit keeps them)")  # fmt: skip
    return line


def start_session(session: LabPC, workdir, intro: str, say, autostart: bool = True) -> None:
    """What the shell says and starts at tick 0: the same for the terminal
    and a script, so that a recorded session replays from the same state."""
    say(intro)
    say("The robot is running under PD control. 'help' lists the commands; F-keys pick controllers.")
    if autostart and all((Path(workdir) / n).exists() for n in LAB_FILES[1:]):
        session.ex.put("VF_CYCNUM", 3.0)
        say("test: homing, loading addresss.c, aaa.c, traj.tra, then 3 cycles under PD, the upload")
        session.runner.start_program(session.test(), "test")


def _feed_bounded_lines(fd: int, pipe, say) -> None:
    """Piped standard input (descriptor `fd`), line by line, into the app's
    `pipe`: a line of more than MAX_LINE characters is read no further than
    its end, dropped and said (prompt-toolkit's work per character grows with
    the line: a 100 kB line took minutes); the pipe is closed at the end of
    the input (EOF).  Read with os.read, never through sys.stdin's buffered
    reader: this daemon thread may still wait in a read when the session
    ends, and a buffered reader's lock held then aborted the interpreter's
    exit ("Fatal Python error: _enter_buffered_busy", exit 134: the final
    probe, `(echo quit; sleep 2) | rpl shell`)."""
    pending, dropping = b"", False
    try:
        while True:
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                break
            pending += chunk
            while True:
                end = pending.find(b"\n")
                if end < 0:
                    if len(pending) > MAX_LINE:  # no end in sight: drop what came, keep dropping to the end
                        pending, dropping = b"", True
                    break
                line, pending = pending[: end + 1], pending[end + 1 :]
                if dropping or len(line) > MAX_LINE + 1:
                    dropping = False
                    say(f"a typed line holds at most {MAX_LINE} characters: that one was dropped", "class:log.error")
                    continue
                pipe.send_bytes(line)
        if pending and not dropping:  # a last line without its newline: typed with its Enter (the ninth probe: it
            pipe.send_bytes(pending + b"\n")  # was dropped unsaid -- `printf 'status\nset VF_kp1 5' | rpl shell`)
        elif dropping:
            say(f"a typed line holds at most {MAX_LINE} characters: that one was dropped", "class:log.error")
    except (OSError, ValueError):  # the input or the pipe went away: the session ends as at EOF
        pass
    finally:
        try:
            pipe.close()
        except (OSError, ValueError):
            pass


def run_shell(workdir=".", speed: float | None = 1.0, impl: str = "c", friction: str = "lugre",
              autostart: bool = True, input=None, output=None, record=None) -> str:  # fmt: skip
    """Run the interactive shell; returns a closing line.  With `record`, the
    session is written there as a script (nsklab.host.shell.script)."""
    # the executive thread must get the GIL back within a fraction of a tick
    # while the screen is drawn (the default switch interval is 5 ms)
    sys.setswitchinterval(0.0002)
    intro = prepare_workdir(workdir)
    session = LabPC(workdir, impl=impl, speed=speed, friction=friction)
    session.background_uploads = True
    recorder = SessionRecorder() if record is not None else None
    piped = None
    if input is None and sys.stdin is not None and not sys.stdin.isatty():
        from prompt_toolkit.input import create_pipe_input

        pipe_context = create_pipe_input()  # piped lines, bounded, go through it (_feed_bounded_lines)
        piped = input = pipe_context.__enter__()
    transcript = None
    if output is None and sys.stdout is not None and not sys.stdout.isatty():  # a file or a pipe: plain lines
        from prompt_toolkit.output import DummyOutput

        from nsklab.host.shell.transcript import Transcript

        output, transcript = DummyOutput(), Transcript(sys.stdout)
    app = build_app(session, input=input, output=output, recorder=recorder, recall_earlier=piped is None)
    app.shell_state.transcript = transcript
    start_session(session, workdir, intro, app.shell_state.add, autostart)
    if piped is not None:
        threading.Thread(target=_feed_bounded_lines, args=(sys.stdin.fileno(), piped, app.shell_state.add),
                         daemon=True).start()  # fmt: skip
    gc.collect()
    gc.freeze()  # the objects made so far stay out of the collector's way: shorter pauses while ticking
    session.runner.start()
    ended_by: list = []
    restore = _leave_on_stop_signals(app, ended_by)
    record_failure = None
    try:
        if not ended_by:
            app.run(set_exception_handler=False, pre_run=lambda: _say_loop_errors(app, workdir),
                    handle_sigint=not CTRL_C_IGNORED_BY_THE_CALLER)  # fmt: skip
    except EOFError:  # piped input that ends without 'quit': the session ends as with Ctrl-D
        pass
    finally:
        # Ctrl-C held while the session ends (the sixth probe: one pressed as the shell waited for an upload typed
        # just before quit cut it, unsaid): it lands after, as "interrupted", the upload written
        with held_sigint():
            session.runner.stop()
            session.finish_uploads()  # an upload typed just before quit is written (and said) before the end
            if piped is not None:
                pipe_context.__exit__(None, None, None)
            if transcript is not None:
                transcript.close()
        if transcript is not None and transcript.failure is not None:  # the output failed: rpl's own line, status
            raise transcript.failure
        if recorder is not None:
            header = (f"{RECORDING_TITLE} {time.strftime('%Y-%m-%d %H:%M')} in {workdir} (impl {impl}, "
                      f"friction {friction})\nreplay: rpl shell --script FILE --workdir DIR, DIR as this one was "
                      "at the start (an empty folder gets the default lab files)")  # fmt: skip
            try:
                write_text(record, recorder.text(session.ex.tick_count, header))
            except (OSError, InputError) as exc:  # said after the bye line, which says the rest (the eighth probe:
                record_failure = exc  # the failure's line was the session's last, in place of its bye)
    rep = session.runner.pacer.report()
    uploads = uploads_line(session)
    recorded = f"; session recorded in {record}" if record is not None and record_failure is None else ""
    if record_failure is not None:
        recorded = f"; the session is NOT recorded ({record}: see below)"
    if app.shell_state.history_note is not None:
        recorded += f"; {app.shell_state.history_note}"
    bye = (f"bye: {session.ex.time:.1f} s emulated, {rep['late']} of {rep['ticks']} ticks late by more than a "
           f"tick (worst {rep['worst_ms']:.1f} ms); {uploads}{recorded}")  # fmt: skip
    if transcript is None:  # a terminal: the lines its screen never showed (an upload's end after quit) before bye
        bye = "\n".join([*app.shell_state.never_drawn(), bye])
    restore()
    if ended_by:  # SIGTERM or SIGHUP: the session ended as by quit, said; then the command as on Ctrl-C (exit 130)
        try:
            sys.stdout.write(bye + "\n")
            sys.stdout.flush()
        except OSError:  # a hung-up terminal takes nothing more
            pass
        raise KeyboardInterrupt
    if record_failure is not None:  # the bye first, then the failure as rpl's own line and status
        sys.stdout.write(bye + "\n")
        sys.stdout.flush()
        raise record_failure
    return bye
