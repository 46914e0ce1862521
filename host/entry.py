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

import signal
import sys

from nsklab.host.interrupts import forward_stop_signals, held_sigint, ignore_stop_signals, release_signals

EXIT_INTERRUPTED = 130


def main(argv=None) -> int:
    """`rpl` (nsklab.host.cli.main), with Ctrl-C during its imports said in one line."""
    restore = forward_stop_signals()  # SIGTERM and SIGHUP as Ctrl-C from here (the eighth probe: a `kill PID` in
    try:  # the first half second, the launcher blocking SIGINT only, ended the command unsaid)
        with held_sigint():  # numpy's C extension would swallow a Ctrl-C into an ImportError (host/interrupts.py)
            from nsklab.host.cli import main as cli_main
        release_signals()  # a Ctrl-C, SIGTERM or SIGHUP of the start or of the imports, pending till now, lands here
    except KeyboardInterrupt:
        restore()
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    status = None
    try:
        status = cli_main(argv)
        return status
    except KeyboardInterrupt:  # in the few instructions as cli.main ends (its handlers put back): said, not Python's
        sys.stderr.write("rpl: interrupted\n")  # traceback (the twelfth probe)
        return EXIT_INTERRUPTED
    finally:  # the command is done: a Ctrl-C in the interpreter's exit (its teardown) changes nothing now
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        restore()  # SIGTERM and SIGHUP back to the system's, or, once the command has its status, ignored as
        if status is not None:  # SIGINT is (the tenth probe: a run complete, then killed by a SIGTERM in the
            ignore_stop_signals()  # teardown, exit 143)


if __name__ == "__main__":
    sys.exit(main())
