"""`rpl`'s console entry point: Ctrl-C is one line and exit 130 from the
first instant.

The command line imports numpy, cffi and the firmware before it can catch
anything (about 0.3 s); a Ctrl-C then gave Python's KeyboardInterrupt
traceback.  This module imports nothing but the standard library's sys and
signal before it guards the import of nsklab.host.cli (a Ctrl-C while numpy
loads its C extension reaches it as numpy's ImportError, its cause the
interrupt).

What no Python code can guard is the interpreter's own start (its site
module, the console script's first import line: the first few hundredths of
a second), so the console command `rpl` (host/launcher/rpl) starts this entry
with SIGINT blocked: a Ctrl-C there stays pending, and main() unblocks it
inside its guard, where it becomes "rpl: interrupted", exit 130.
"""

import signal
import sys

EXIT_INTERRUPTED = 130


def main(argv=None) -> int:
    """`rpl` (nsklab.host.cli.main), with Ctrl-C during its imports said in one line."""
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a Ctrl-C of the start, pending, lands here
        from nsklab.host.cli import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    except ImportError as exc:  # a Ctrl-C while numpy loads its C extension comes back as numpy's ImportError
        if not _interrupted(exc):
            raise
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    return cli_main(argv)


def _interrupted(exc: BaseException) -> bool:
    """A KeyboardInterrupt somewhere in `exc`'s chain of causes."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


if __name__ == "__main__":
    sys.exit(main())
