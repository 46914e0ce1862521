"""Standard output and standard error that fail in one line, for every subcommand.

A write to standard output or error can fail: the disk behind a redirection is
full (`> /dev/full`), the stream was closed (`>&-`), or its reader went away
(`| head`).  `guarded_streams()` wraps both streams for the length of `rpl`'s
main: a failing write raises `StreamLost` (a BaseException, so no handler that
keeps a tick alive swallows it), and `StreamLost.status()` turns it into one
line on standard error (if that can still be written) and the exit status:
5 for a failed write, 141 for a broken pipe (quiet, as a writer killed by
SIGPIPE shows in the usual shells).  A stream closed at start is held open on
the null device, so no file the program opens takes its number and receives
its text; a write to it fails as a closed stream.  A character the
stream's encoding cannot hold (a file name under PYTHONIOENCODING=ascii) is
written escaped (``\xfc``), as Python escapes it on standard error.
"""

import contextlib
import errno
import os
import sys

EXIT_IO = 5  # as host/cli.py's: a file (here standard output or error) could not be written
EXIT_BROKEN_PIPE = 128 + 13  # SIGPIPE: the reader went away; what `yes | head` shows

_WORDS = {
    errno.ENOSPC: "no space left",
    errno.EDQUOT: "the disk quota is used up",
    errno.EBADF: "it is closed",
    errno.EIO: "an I/O error",
    errno.EROFS: "the file system is read-only",
    errno.EFBIG: "the file is too large",
}


class StreamLost(BaseException):
    """A write to standard output or error failed (`name` says which; `error` is the OSError)."""

    def __init__(self, name: str, error: OSError):
        super().__init__(f"{name}: cannot be written ({_WORDS.get(error.errno, error.strerror or str(error))})")
        self.name, self.error = name, error

    @property
    def broken_pipe(self) -> bool:
        return self.error.errno == errno.EPIPE

    def status(self) -> int:
        """Say it once on standard error (unless it is that stream, or a broken pipe); the exit status."""
        if self.broken_pipe:
            return EXIT_BROKEN_PIPE
        if self.name != "standard error":
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stderr.write(f"rpl: {self}\n")
                sys.stderr.flush()
        return EXIT_IO


class _Guarded:
    """A text stream whose failing write or flush raises StreamLost; everything else is the stream's."""

    def __init__(self, stream, name: str):
        self._stream, self._name = stream, name

    def _call(self, method, *args):
        try:
            if self._stream is None:
                raise OSError(errno.EBADF, "closed")
            return getattr(self._stream, method)(*args)
        except OSError as exc:
            self._silence()
            raise StreamLost(self._name, exc) from exc

    def write(self, text):
        return self._call("write", text)

    def writelines(self, lines):
        return self._call("writelines", lines)

    def flush(self):
        return self._call("flush")

    def isatty(self) -> bool:
        return self._stream is not None and self._stream.isatty()

    def _silence(self):
        """Point the failed stream's descriptor at the null device: the buffer's last flush at exit succeeds."""
        stream = self._stream
        if stream is None or stream not in (sys.__stdout__, sys.__stderr__):
            return
        with contextlib.suppress(OSError, ValueError, AttributeError):
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, stream.fileno())
            os.close(null)

    def __getattr__(self, attr):
        if self._stream is None:
            raise AttributeError(attr)
        return getattr(self._stream, attr)


def _hold_closed_descriptors():
    """Standard input, output and error closed at start: held on the null device, so no file opened takes them."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)


@contextlib.contextmanager
def guarded_streams():
    """sys.stdout and sys.stderr guarded while the block runs; both flushed (guarded) at its end."""
    _hold_closed_descriptors()
    for stream in (sys.stdout, sys.stderr):  # a name the stream's encoding lacks (PYTHONIOENCODING=ascii): escaped
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.reconfigure(errors="backslashreplace")
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Guarded(saved[0], "standard output"), _Guarded(saved[1], "standard error")
    try:
        yield
    finally:  # also after argparse's SystemExit (--help into a full disk)
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            sys.stdout, sys.stderr = saved
