"""`rpl`'s console entry point: Ctrl-C is one line and exit 130 from the
first instant.

The command line imports numpy, cffi and the firmware before it can catch
anything (about 0.3 s); a Ctrl-C then gave Python's KeyboardInterrupt
traceback.  This module imports nothing but the standard library's sys
before it guards the import of nsklab.host.cli.
"""

import sys

EXIT_INTERRUPTED = 130


def main(argv=None) -> int:
    """`rpl` (nsklab.host.cli.main), with Ctrl-C during its imports said in one line."""
    try:
        from nsklab.host.cli import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("rpl: interrupted\n")
        return EXIT_INTERRUPTED
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
