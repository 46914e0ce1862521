"""`rpl`'s console entry point: Ctrl-C is one line and exit 130 from the
first instant.

The command line imports numpy, cffi and the firmware before it can catch
anything (about 0.3 s); a Ctrl-C then gave Python's KeyboardInterrupt
traceback.  This module imports nothing but the standard library's sys and
nsklab.host.interrupts (signal, contextlib) before it guards the import of
nsklab.host.cli, which it makes with SIGINT held: a Ctrl-C while numpy loads
its C extension came back as numpy's ImportError, sometimes with no trace of
the interrupt ('PyCapsule_Import could not import module "datetime"').

What no Python code can guard is the interpreter's own start (its site
module, the console script's first import line: the first few hundredths of
a second), so the console command `rpl` (host/launcher/rpl) starts this entry
with SIGINT, SIGTERM and SIGHUP blocked: one there stays pending, and main()
unblocks them after the imports, inside its guard, where it becomes "rpl:
interrupted", exit 130.  Once the command has returned, a Ctrl-C is ignored: it came
in the interpreter's exit, after the work and its last line (the final
probe: a sweep done, its summary printed, then killed by the signal).
"""

import sys

from nsklab.host import interrupts
from nsklab.host.interrupts import (
    forward_stop_signals,
    held_sigint,
    keep_ctrl_c_raised_in_callbacks,
    quiet_for_the_exit,
    release_signals,
)

EXIT_INTERRUPTED = 130


def main(argv=None) -> int:
    """`rpl` (nsklab.host.cli.main), with Ctrl-C during its imports said in one line."""
    keep_ctrl_c_raised_in_callbacks()  # one that lands in an import's weakref callback is not lost
    forward_stop_signals()  # SIGTERM and SIGHUP as Ctrl-C from here (the eighth probe: a `kill PID` in the first
    status = None  # half second, the launcher blocking SIGINT only, ended the command unsaid)
    try:
        try:
            with held_sigint():  # numpy's C extension would swallow a Ctrl-C into an ImportError (host/interrupts.py)
                from nsklab.host.cli import main as cli_main
            release_signals()  # a Ctrl-C, SIGTERM or SIGHUP of the start or the imports, pending till now, lands here
            status = cli_main(argv)
        except KeyboardInterrupt:  # the imports', or in the few instructions as cli.main ends (its handlers put
            pass  # back): said below, not Python's traceback (the twelfth probe)
    finally:  # the command is done, its status set: a Ctrl-C, SIGTERM or SIGHUP in the interpreter's exit (its
        interrupts.COMMAND_DONE = True  # no call before it: SIGTERM and SIGHUP are answered by nothing from here
        while True:  # teardown) changes nothing now (the tenth, eleventh and thirteenth probes).  The loop is here,
            try:  # not in the function: a signal's handler can run as the function is entered, before its own
                quiet_for_the_exit()  # try (the fourteenth probe: a SIGTERM there was Python's traceback, -2)
                break
            except KeyboardInterrupt:
                continue
    if status is None:
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    return status


if __name__ == "__main__":
    sys.exit(main())
