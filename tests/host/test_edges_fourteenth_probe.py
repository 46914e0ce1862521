"""The thirteenth probe's open cases and the fourteenth probe's findings,
each shown before it was mended."""

import os
import signal

import pytest

SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP}


@pytest.mark.parametrize("name", sorted(SIGNALS))
def test_a_signal_while_the_entry_quiets_its_signals_changes_nothing(monkeypatch, name):
    """Thirteenth probe: a SIGTERM in the instructions after the entry's
    finally had ignored SIGINT, and before it ignored SIGTERM, was answered
    as Ctrl-C -- a KeyboardInterrupt raised out of the finally (Python's
    traceback, exit -2; 2 of 28 tries).  Here the signal lands just after
    the first of the entry's last settings, whichever that is."""
    from nsklab.host import cli, entry

    real_signal = signal.signal
    armed = []

    def setting(signum, handler):
        earlier = real_signal(signum, handler)
        if armed and handler == signal.SIG_IGN and not armed[0]:
            armed[0] = True
            os.kill(os.getpid(), SIGNALS[name])
        return earlier

    def command(argv):
        armed.append(False)
        return 0

    monkeypatch.setattr(signal, "signal", setting)
    monkeypatch.setattr(cli, "main", command)
    assert entry.main(["init", "x"]) == 0
    assert armed == [True]
    for signum in SIGNALS.values():
        assert signal.getsignal(signum) == signal.SIG_IGN, signum


@pytest.mark.parametrize("unit", ["\x1b", "\x1b\x1b[200~", "x\x1b\x1b\x1b"])
def test_a_pasted_run_of_escapes_is_two_escape_keys_and_never_held_whole(unit):
    """Thirteenth probe: a pasted blob of 100 000 lone ESCs held the terminal
    shell deaf for minutes -- the bound held every trailing ESC of a read,
    re-read the run at each read, and gave it to the parser in one block at
    the key flush, each ESC a key.  Now a run is cut to its last two: what
    is held stays small, and the parser gets at most two Escape keys a run."""
    from prompt_toolkit.input.vt100_parser import Vt100Parser

    from nsklab.host.shell import CSI_LONGEST, ESC_RUN_LONGEST, EscapeBound

    keys = []
    parser, bound = Vt100Parser(keys.append), EscapeBound()
    text = unit * 100_000
    for at in range(0, len(text), 1024):  # prompt-toolkit reads a terminal 1024 bytes at a time
        passed = bound.feed(text[at : at + 1024])
        assert "\x1b" * (ESC_RUN_LONGEST + 1) not in passed
        parser.feed(passed)
        assert len(bound._held) <= ESC_RUN_LONGEST + CSI_LONGEST + 3
    parser.feed(bound.flush())
    parser.flush()
    escapes = sum(1 for key in keys if key.data == "\x1b")
    assert escapes <= (2 if unit != "x\x1b\x1b\x1b" else 2 * 100_000)
    assert sum(1 for key in keys if key.data == "x") == (100_000 if unit.startswith("x") else 0)


def test_a_ctrl_c_raised_in_a_weakref_callback_still_ends_the_command(tmp_path):
    """Thirteenth probe: a Ctrl-C early in a sweep landed in an import's
    weakref callback, where Python cannot raise it: "Exception ignored in
    ...: KeyboardInterrupt", and the sweep ran to its end, exit 0.  The
    entry gives such a Ctrl-C again to the main thread: one line, 130."""
    import subprocess
    import sys

    program = """
import sys, weakref
import nsklab.host.cli as cli

class Module:
    pass

def command(argv):
    def callback(ref):
        raise KeyboardInterrupt  # the Ctrl-C's handler, run inside the callback
    module = Module()
    kept = weakref.ref(module, callback)
    del module
    for _ in range(10_000_000):  # the sweep going on
        pass
    print("ran to its end")
    return 0

cli.main = command
from nsklab.host import entry
sys.exit(entry.main(["sweep"]))
"""
    done = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 130, (done.stdout, done.stderr)
    assert done.stderr == "rpl: interrupted\n" and "ran to its end" not in done.stdout


def test_other_exceptions_python_cannot_raise_are_still_said_by_python(tmp_path):
    import subprocess
    import sys

    program = """
import gc, sys
from nsklab.host.interrupts import keep_ctrl_c_raised_in_callbacks
keep_ctrl_c_raised_in_callbacks()

class Leaky:
    def __del__(self):
        raise ValueError("in a __del__")

Leaky()
gc.collect()
print("went on")
"""
    done = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout == "went on\n"
    assert "Exception ignored" in done.stderr and "ValueError: in a __del__" in done.stderr
