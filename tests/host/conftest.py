"""Each test leaves the process's Ctrl-C, SIGTERM and SIGHUP answers as it
found them: `rpl`'s entry ignores all three as a command ends (its status
set, and marks the command done), which in a test worker would outlive the test; and Python's hook
for exceptions it cannot raise (the entry replaces it), as it found it."""

import signal
import sys

import pytest

_ANSWERED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@pytest.fixture(autouse=True)
def _signal_answers_put_back():
    saved = {signum: signal.getsignal(signum) for signum in _ANSWERED}
    hook = sys.unraisablehook
    yield
    sys.unraisablehook = hook
    from nsklab.host import interrupts

    interrupts.COMMAND_DONE = False  # the entry sets it as a command ends
    for signum, handler in saved.items():
        if handler is not None:
            signal.signal(signum, handler)
