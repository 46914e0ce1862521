"""The shell's typed-line history: .rpl_history in the working folder, or memory.

`folder_history()` gives a prompt_toolkit history that keeps every line in
memory and appends it to .rpl_history while that file can be written: a
regular file (or none yet) in the working folder, opened without following a
symlink and without waiting on a FIFO.  When it cannot be — a read-only
folder, a full disk, a file replaced by a symlink or a FIFO since — the
history goes on in memory, and one line says so, once (issue 23, S22): a
typed line always runs at once, never behind a traceback.
"""

import datetime
import errno
import os
import stat
from pathlib import Path

from prompt_toolkit.history import FileHistory, History, InMemoryHistory

from nsklab.firmware._common import _WHY

NAME = ".rpl_history"  # also nsklab.host.lab.pc.HISTORY_NAME: no upload or trajectory is written under it
MAX_BYTES = 1 << 20
"""The history read at start is the file's last MiB at most (older lines are not offered)."""
MAX_ENTRY = 4096
"""Characters in an entry offered (the longest line the shell takes): a longer one, from an edited or foreign
file, is not offered (the eighth probe: a 300 000-character entry recalled with Up held the shell for good)."""
_MORE_WHY = {errno.ELOOP: "it is a symlink", errno.ENXIO: "it is a FIFO", errno.EMLINK: "it is a symlink"}


def _why(exc: OSError) -> str:
    return _MORE_WHY.get(exc.errno) or _WHY.get(exc.errno) or exc.strerror or type(exc).__name__


class FolderHistory(FileHistory):
    """FileHistory that degrades to memory with one line (`say`) when its file cannot be read or written."""

    def __init__(self, path, say, recall_earlier: bool = True):
        super().__init__(str(path))
        self._say, self.lost = say, None  # lost: why the file is no longer written (None: it is)
        self._recall_earlier = recall_earlier  # False: the earlier sessions' lines are not offered (piped input)

    def _give_up(self, why: str) -> None:
        if self.lost is None:
            self.lost = why
            self._say(f"history: {NAME} cannot be written ({why}); kept in memory")

    def load_history_strings(self):
        """The typed lines, newest first, from the file's last MAX_BYTES
        (prompt_toolkit's format: '+'-prefixed lines, one entry after each
        '#' line); opened without following a symlink or waiting on a FIFO.
        None for a piped session (the tenth probe: an Up key in piped input
        recalled an earlier session's `quit`)."""
        if not self._recall_earlier:
            return []
        try:
            fd = os.open(self.filename, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except FileNotFoundError:
            return []
        except OSError as exc:
            self._give_up(_why(exc))
            return []
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                self._give_up("it is not a regular file")
                return []
            start = max(0, info.st_size - MAX_BYTES)
            os.lseek(fd, start, os.SEEK_SET)
            data = os.read(fd, MAX_BYTES)
        except OSError as exc:
            self._give_up(_why(exc))
            return []
        finally:
            os.close(fd)
        lines = data.decode("utf-8", errors="replace").split("\n")
        if start:
            lines = lines[1:]  # a line cut by the bound is not offered
        strings, entry = [], []
        for line in lines:
            if line.startswith("+"):
                entry.append(line[1:])
            elif entry:
                strings.append("\n".join(entry))
                entry = []
        if entry:
            strings.append("\n".join(entry))
        return [s for s in reversed(strings) if len(s) <= MAX_ENTRY]

    def store_string(self, string: str) -> None:
        if self.lost is not None:
            return
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
        text = f"\n# {datetime.datetime.now()}\n" + "".join(f"+{line}\n" for line in string.split("\n"))
        try:
            fd = os.open(self.filename, flags, 0o666)
            try:
                if not stat.S_ISREG(os.fstat(fd).st_mode):
                    raise OSError(errno.ENXIO, "not a regular file")
                os.write(fd, text.encode("utf-8", errors="replace"))
            finally:
                os.close(fd)
        except OSError as exc:
            self._give_up(_why(exc))


def folder_history(workdir, say, recall_earlier: bool = True) -> History:
    """The history of a shell in `workdir`: the folder's .rpl_history when it is a regular file or
    none yet, else memory only (a symlink, FIFO or device there is left alone; nothing outside is read);
    `recall_earlier` False: the file's earlier lines are not offered (a piped session's own are)."""
    path = Path(workdir) / NAME
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return FolderHistory(path, say, recall_earlier)
    except OSError as exc:
        say(f"history: {NAME} cannot be read ({_why(exc)}); kept in memory")
        return InMemoryHistory()
    if not stat.S_ISREG(info.st_mode):
        say(f"history: {NAME} is not a regular file (a symlink, FIFO or device is left alone); kept in memory")
        return InMemoryHistory()
    return FolderHistory(path, say, recall_earlier)
