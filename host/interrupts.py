"""Ctrl-C held over the imports of C extensions.

A SIGINT that lands while Python imports a C extension (numpy, scipy,
matplotlib's, Dask's) can be swallowed by the extension's own C code and
come back as an ImportError with no trace of the interrupt (numpy:
'PyCapsule_Import could not import module "datetime"'), which `rpl` would
report as a missing package or an internal error.  Under held_sigint() a
Ctrl-C is only noted, and raised as KeyboardInterrupt the moment the hold
ends -- in Python code the command's own guard covers ("rpl: interrupted",
exit 130).  The longest hold is the command line's first import, about
0.3 s.  (A handler, not a signal mask: a mask holds for one thread only,
and a process's Ctrl-C goes to any thread that does not block it.)
"""

import contextlib
import signal
import threading


class InterruptedAfter(KeyboardInterrupt):
    """A Ctrl-C held over a command's last writes, raised once they are done:
    its text says what was written, whole (`rpl: interrupted after ...`; the
    tenth probe: a report written whole under a SIGTERM said only "rpl:
    interrupted")."""


@contextlib.contextmanager
def held_sigint(done: str | None = None):
    """A Ctrl-C during the block noted, not raised; as the block ends the
    earlier SIGINT handler is back and gets it (Python's default raises
    KeyboardInterrupt -- InterruptedAfter(`done`) when the block ran to its
    end and `done` says what it wrote -- an outer hold notes it: holds
    nest).  Outside the main thread, where no handler can be set, nothing is
    held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []  # SIGTERM and SIGHUP, answered as Ctrl-C (forward_stop_signals), are held with it
    earlier = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    finished = False
    try:
        yield
        finished = True
    finally:
        signal.signal(signal.SIGINT, earlier)
        if caught:
            _deliver(earlier, done if finished else None, stopped=any(s != signal.SIGINT for s in caught))


def _deliver(handler, done: str | None = None, stopped: bool = False) -> None:
    """A Ctrl-C noted under a hold, given to the handler it displaced; a
    SIGTERM or SIGHUP (`stopped`) ends the command even where Ctrl-C is
    ignored (the caller's SIG_IGN: `rpl run &` in a script)."""
    if done is not None and handler is signal.default_int_handler:
        raise InterruptedAfter(done)
    if callable(handler):
        handler(signal.SIGINT, None)
    elif handler != signal.SIG_IGN or stopped:  # SIG_DFL, or one set outside Python: Python's own answer
        raise KeyboardInterrupt


STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))
"""`kill PID` and a terminal's hang-up: a command ends on them as on Ctrl-C."""

CTRL_C_IGNORED_BY_THE_CALLER = signal.getsignal(signal.SIGINT) == signal.SIG_IGN
"""The command was started with SIGINT ignored (`rpl run … &` in a script: the shell ignores it for a background job,
so that a Ctrl-C at the terminal stops the script, not the job): Ctrl-C stays ignored (the thirteenth probe: the
job was stopped by a Ctrl-C meant for the script; Python keeps an inherited SIG_IGN, rpl's own handlers replaced
it).  SIGTERM and SIGHUP still end the command as a Ctrl-C would."""

IGNORED_BY_THE_CALLER = frozenset(s for s in STOP_SIGNALS if signal.getsignal(s) == signal.SIG_IGN)
"""The stop signals the command was started ignoring (`nohup rpl run … &`: SIGHUP), as its process found them when
this module was first imported: they stay ignored, here and in a sweep's workers (the tenth probe: the run nohup
protected ended at the hang-up, its SIG_IGN replaced by the Ctrl-C answer)."""


def _as_ctrl_c(signum, frame) -> None:
    """SIGTERM or SIGHUP: what a Ctrl-C would do now -- the handler SIGINT
    has (rpl run's between-ticks stop, a hold's note, Python's
    KeyboardInterrupt).  The fourth probe: `kill PID` cut an upload's or a
    sweep's writes (staging files left, a new results.csv beside the earlier
    records) and orphaned a sweep's workers."""
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler):
        handler(signum, frame)  # a hold notes which it was: a SIGTERM ends a command that ignores Ctrl-C
    else:  # SIG_DFL, or SIG_IGN inherited (`rpl … &` in a script): `kill PID` still ends the command
        raise KeyboardInterrupt


COMMAND_DONE = False
"""Set (by the entry, as its first step once the command has its status, with no call between: no handler can run
before it) when only the interpreter's exit is left: a SIGTERM or SIGHUP answered from then on changes nothing (the
fourteenth probe: one answered as Ctrl-C while SIGINT, SIGTERM and SIGHUP were being ignored was a KeyboardInterrupt
outside every guard, Python's traceback, exit -2)."""

STOPS_RECEIVED: list[int] = []
"""The SIGTERMs and SIGHUPs this process has had (a hung-up terminal's last failing write is then no I/O error)."""


def forward_stop_signals(handler=_as_ctrl_c):
    """SIGTERM and SIGHUP answered as Ctrl-C (or by `handler`: the shell's
    end as by quit) from now on, in the main thread only; returns the
    function that puts the earlier handlers back."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def noted(signum, frame):
        STOPS_RECEIVED.append(signum)
        if not COMMAND_DONE:
            handler(signum, frame)

    earlier = {signum: signal.signal(signum, noted) for signum in STOP_SIGNALS if signum not in IGNORED_BY_THE_CALLER}

    def restore() -> None:
        for signum, handler in earlier.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)

    return restore


def keep_ctrl_c_raised_in_callbacks() -> None:
    """A Ctrl-C whose KeyboardInterrupt was raised where Python cannot raise
    it -- a weakref callback, a __del__, the garbage collector's run, all
    within an import -- is given again to the main thread, to whatever
    handler SIGINT has then (rpl's guard: "rpl: interrupted", 130; a hold's
    note), instead of Python's "Exception ignored in ..." and the command
    going on (the thirteenth probe: a Ctrl-C early in a sweep was ignored
    so, and the sweep ran to its end, exit 0; once in about 110 tries).
    Every other such exception goes to Python's own hook."""
    import _thread
    import sys

    earlier = sys.unraisablehook
    if getattr(earlier, "keeps_ctrl_c", False):
        return

    def hook(unraisable) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):  # given again once the callback is over: from here,
            again = threading.Timer(0.01, _thread.interrupt_main)  # the main thread's handler would raise it in
            again.daemon = True  # this hook, where it is lost the same way; nothing happens when SIGINT is ignored
            again.start()  # by then (the command done)
        else:
            earlier(unraisable)

    hook.keeps_ctrl_c = True
    sys.unraisablehook = hook


def quiet_for_the_exit() -> None:
    """SIGINT, SIGTERM and SIGHUP ignored, all three, as the command ends:
    its status is what it returns, whatever comes in the interpreter's
    exit (a signal's own end there reported a complete command as killed,
    143, the tenth probe; a Python handler is no answer: the interpreter's
    finalisation puts the system's back first, the eleventh).  Called in
    a loop that drops a KeyboardInterrupt and calls again (the entry's): a
    signal's Python handler can run between two of these settings, or as
    this function is entered (the thirteenth and fourteenth probes: a
    SIGTERM there gave Python's traceback, or killed the command as it
    ended)."""
    for signum in (*STOP_SIGNALS, signal.SIGINT):
        signal.signal(signum, signal.SIG_IGN)


def default_stop_signals() -> None:
    """SIGTERM and SIGHUP back to the system's answer (a sweep's worker, whose
    parent ends it), or ignored when the command was started ignoring them."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN if signum in IGNORED_BY_THE_CALLER else signal.SIG_DFL)


def release_signals() -> None:
    """SIGINT, SIGTERM and SIGHUP unblocked (the console command `rpl` starts
    the entry with them blocked: host/launcher/rpl); one pending since then
    is answered here, by the handlers in force (the entry's: Ctrl-C's)."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, *STOP_SIGNALS})


def pyplot():
    """matplotlib.pyplot on the Agg back end (figures are rendered to PNG in
    memory), imported with SIGINT held."""
    with held_sigint():
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    return plt
