"""Drives the executive: ticks, the RPL program between ticks, pacing.

An RPL procedure is a generator.  It runs between ticks, writes through the
executive, and yields what it waits for:
    yield Ticks(n)                       n ticks of emulated time
    yield Until(predicate, timeout, why) until predicate() holds after a tick
Because the program advances only at tick boundaries, a session is the same
bits at any pacing: real time, N times real time, as fast as possible,
paused and resumed.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from nsklab.firmware import InputError
from nsklab.host.core.executive import TS, Executive, Pacer, RunStopped
from nsklab.host.core.fastloop import CAP
from nsklab.host.oserrors import os_error_line


class RPLError(InputError, RuntimeError):
    """An RPL procedure could not go on; the message says what to do."""


@dataclass
class Ticks:
    n: int


@dataclass
class Until:
    """Wait until predicate() holds after a tick.  `words`, if given, says the
    same in the firmware's variables: a callable giving up to two (name, op,
    value) conditions, all of which hold exactly when predicate() does, so
    that the ticks of the wait can run in C calls (Executive.run_ticks)."""

    predicate: Callable[[], bool]
    timeout_ticks: int | None = None
    why: str = ""
    words: Callable[[], tuple] | None = None


def seconds(s: float) -> Ticks:
    """Wait_For(s) in emulated time."""
    return Ticks(max(0, int(round(s / TS))))


class Runner:
    """Runs the executive's ticks and one program at a time.

    run(program) drives the program to its end on the calling thread (the
    headless path); start() runs a background thread that ticks for ever,
    holding the arm when no program runs (the shell's path)."""

    def __init__(self, executive: Executive, pacer: Pacer | None = None):
        self.ex = executive
        self.pacer = pacer or Pacer(None)
        self.program = None
        self.program_name = ""
        self._wait: Ticks | Until | None = None
        self._wait_start = 0
        self._paused = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.messages: list[str] = []
        self.on_message: Callable[[str], None] | None = None
        self.error: str | None = None
        self.after_tick: list[Callable[[int], None]] = []  # hooks: scripted keys, recorders
        self._between: deque[Callable[[], None]] = deque()  # the shell's lines and keys, for the next boundary
        self._lock = threading.Lock()
        executive.report = self.say

    # -- messages ------------------------------------------------------------------
    def say(self, text: str) -> None:
        self.messages.append(text)
        if self.on_message:
            self.on_message(text)

    # -- programs --------------------------------------------------------------------
    def start_program(self, generator, name: str) -> None:
        with self._lock:
            if self.program is not None:
                raise RPLError(f"'{self.program_name}' is running; wait for it or press Ctrl-C")
            self.program, self.program_name, self._wait, self.error = generator, name, None, None

    @property
    def busy(self) -> bool:
        return self.program is not None

    def cancel_program(self, why: str = "") -> None:
        with self._lock:
            if self.program is not None:
                self.program.close()
                self.program, self._wait = None, None
                if why:
                    self.say(why)

    def _advance_program(self) -> None:
        """Run the program until it waits on something not yet true."""
        while self.program is not None:
            wait = self._wait
            if isinstance(wait, Ticks):
                if self.ex.tick_count - self._wait_start < wait.n:
                    return
            elif isinstance(wait, Until):
                if not wait.predicate():
                    if wait.timeout_ticks is not None and self.ex.tick_count - self._wait_start >= wait.timeout_ticks:
                        self._fail(RPLError(wait.why or "timed out"))
                    return
            try:
                self._wait = self.program.send(None)
                self._wait_start = self.ex.tick_count
            except StopIteration:
                with self._lock:
                    self.program, self._wait = None, None
            except Exception as exc:  # the tick never dies: a failing procedure ends itself
                self._fail(exc)

    def _fail(self, exc: Exception) -> None:
        if isinstance(exc, OSError):  # the file and why, never the bare "[Errno 2] ..." (seventh probe)
            message = os_error_line(exc)
        else:
            message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            message = (str(message).splitlines() or [type(exc).__name__])[0]  # one line
        self.error = f"{self.program_name}: {message}"
        with self._lock:
            if self.program is not None:
                self.program.close()
            self.program, self._wait = None, None
        self.say(self.error)

    # -- ticking ----------------------------------------------------------------------
    def call_between_ticks(self, action: Callable[[], None]) -> None:
        """Run `action` on the ticking thread at the next tick boundary, before
        the program advances: a typed line or a key takes effect at a tick
        that is known, so a recorded session replays to the bit."""
        self._between.append(action)

    def _run_between(self) -> None:
        while self._between:
            action = self._between.popleft()
            try:
                action()
            except Exception as exc:  # the tick never dies
                self.say(f"internal error in a typed line or key: {type(exc).__name__}: {exc}")

    def step(self, until_done: bool = False, most: int = 1) -> int:
        """The shell's lines and keys, the program between ticks, then one
        paced tick (none with `until_done` once the program has ended: a
        headless run ticks only as long as its program waits); returns the
        ticks that ran.  With `most` > 1, unpaced ('max'), no hook and no
        line or key waiting, up to `most` ticks the program waits through
        (Ticks) run at once (Executive.run_ticks: in C where nothing in Python
        needs them), as that many steps would run them."""
        self._run_between()
        if self._stop.is_set():  # 'quit' at this boundary: not one tick more
            return 0
        running = self.program is not None
        self._advance_program()
        if until_done and self.program is None:
            return 0
        before = self.ex.tick_count
        self.pacer.wait_for_tick(before)
        wait, until = self._wait, ()
        if self.program is not None:  # a wait ends at a tick boundary the batch must not cross
            if isinstance(wait, Ticks):
                most = min(most, wait.n - (before - self._wait_start))
            elif isinstance(wait, Until) and wait.words is not None:
                until = wait.words()
                if wait.timeout_ticks is not None:
                    most = min(most, wait.timeout_ticks - (before - self._wait_start))
            else:
                most = 1
        elif running:  # the program ended here: one tick (the caller may be waiting for that)
            most = 1
        try:
            if most > 1 and self.pacer.speed is None and not self.after_tick and not self._between:
                self.ex.run_ticks(most, until)
            else:
                self.ex.tick()
        except RunStopped as exc:
            self.cancel_program()
            self.say(f"run stopped for safety, arm inactive (zero torque): {exc}")
        for hook in list(self.after_tick):
            try:
                hook(self.ex.tick_count)
            except Exception as exc:  # a failing hook ends itself
                self.after_tick.remove(hook)
                self.say(f"after-tick hook {getattr(hook, '__name__', hook)!r} failed and was removed: {exc}")
        return self.ex.tick_count - before

    def run(self, generator, name: str = "program") -> None:
        """Drive `generator` to its end on this thread (headless)."""
        self.start_program(generator, name)
        self._advance_program()
        while self.program is not None:
            self.step(until_done=True)
        if self.error:
            raise RPLError(self.error)

    def start(self) -> None:
        """Tick for ever on a background thread (the shell)."""
        self._thread = threading.Thread(target=self._loop, name="executive", daemon=True)
        self._thread.start()

    # At 'max' (and wherever the pacer never sleeps) the tick thread would keep
    # the GIL: its short C calls drop and retake it before a waiting thread
    # wakes, and the terminal's thread starves on a quiet machine.  So it
    # sleeps BREAK every SLICE of ticking: keys and commands are answered
    # within a fraction of a second, at a cost of BREAK / SLICE in speed.
    SLICE, BREAK = 0.010, 0.002  # s of wall time
    FREE_RUNNING = 40.0  # times real time: above it the period (< 50 us) is below a tick's own cost

    def _loop(self) -> None:
        slice_start = time.perf_counter()
        while not self._stop.is_set():
            if self._paused.is_set():
                self._run_between()
                time.sleep(0.01)
                continue
            speed = self.pacer.speed
            if speed is None or speed > self.FREE_RUNNING:
                if time.perf_counter() - slice_start >= self.SLICE:
                    time.sleep(self.BREAK)
                    slice_start = time.perf_counter()
            try:
                self.step(most=CAP if speed is None else 1)  # 'max': the ticks no one looks at in C calls
            except Exception as exc:  # a bug, not a fault: one line, the arm made safe, ticking goes on
                self.cancel_program()
                self.ex.make_safe_quietly(f"internal error: {type(exc).__name__}: {exc}")
                self.say(f"internal error, arm inactive (zero torque): {type(exc).__name__}: {exc}")

    def stop(self) -> None:
        """Stop ticking; the lines and keys still queued run at this last boundary."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
            self._run_between()

    def pause(self) -> None:
        self._paused.set()

    def resume(self) -> None:
        self.pacer.reanchor()
        self._paused.clear()

    @property
    def paused(self) -> bool:
        return self._paused.is_set()
