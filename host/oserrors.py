"""An OSError in the project's words: the file it names, then why -- never
Python's bare "[Errno N] ..." text (issue 23: every message names its source)."""

from __future__ import annotations

import errno
import os
import re
import tempfile
import time
import traceback

OS_WORDS = {errno.ENOENT: "no such file or folder", errno.EISDIR: "is a folder", errno.EEXIST: "exists",
            errno.ENOTDIR: "a part of the path is not a folder", errno.EACCES: "permission denied",
            errno.EPERM: "permission denied", errno.ELOOP: "too many levels of symlinks",
            errno.ENAMETOOLONG: "the name is too long for the file system (255 bytes a name, 4096 a path)",
            errno.EROFS: "the file system is read-only", errno.ENOSPC: "the disk is full"}  # fmt: skip

REMOVED_CWD = "the current folder no longer exists (removed under this command): cd into one that does"


def cwd_exists() -> bool:
    """Whether the current folder still exists (os.getcwd() fails once it is removed)."""
    try:
        os.getcwd()
    except OSError:
        return False
    return True


LINE_LIMIT = 2000  # characters of a refusal's line: an input it quotes is shortened in its middle


_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f]")


def visible(text: str) -> str:
    """`text` with each control character (ESC, BEL, C1's CSI ...) shown as
    its escape, ``\\x1b``: a file name or address that holds one, quoted
    in a message, drove the terminal instead (the thirteenth probe)."""
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], text)


def one_line(exc: Exception) -> str:
    """The exception's message on one line (a KeyError's without its quotes),
    at most LINE_LIMIT characters: a refusal quoting a huge input (a script
    of one 900 000-character line, the eighth probe) keeps its start and end."""
    text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    line = visible(" ".join(str(text).split())) or type(exc).__name__
    if len(line) > LINE_LIMIT:
        cut = len(line) - LINE_LIMIT + 200
        line = f"{line[: LINE_LIMIT - 400]} ...[{cut} characters left out]... {line[-200:]}"
    return line


def os_error_line(exc: OSError) -> str:
    """`exc` as one line: the file it names (a long name shortened), then why;
    a removed current folder said as such; the project's own OSErrors
    (WriteFailed, UploadFailed) keep their messages, which name their files."""
    if exc.errno == errno.ENOENT and exc.filename is None and not cwd_exists():
        return REMOVED_CWD
    if exc.errno not in OS_WORDS or exc.filename is None:
        if exc.errno is not None and exc.strerror and str(exc).startswith("[Errno"):  # Python's words, no file
            return exc.strerror[:1].lower() + exc.strerror[1:]
        return one_line(exc)
    name = os.fspath(exc.filename)
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    if len(name) > 80:
        name = f"{name[:40]}...{name[-20:]} ({len(name)} characters)"
    return f"{visible(name)}: {OS_WORDS[exc.errno]}"


def internal_error_file(folder, text: str | None = None) -> str:
    """The traceback of an internal error (`text`, else the exception being
    handled) in a new file in `folder`, else the temporary folder; its name."""
    text = traceback.format_exc() if text is None else text
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for place in (folder, tempfile.gettempdir()):
        try:
            fd, name = tempfile.mkstemp(prefix=f"rpl-internal-error-{stamp}-", suffix=".txt", dir=place)
            with os.fdopen(fd, "w") as f:
                f.write(text)
            return name
        except OSError:
            continue
    return "(nowhere: no folder could be written)"
