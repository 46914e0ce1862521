"""Atomic file writing: a temporary file in the same folder, then rename.
Never a half-written file; an earlier upload is kept, the whole set of its
files together, as one numbered generation."""

from __future__ import annotations

import contextlib
import errno
import io
import os
import stat

from nsklab.firmware._common import check_replaceable as check_replaceable  # re-exported: the one rule
from nsklab.firmware._common import stage_file, write_atomically, write_failed  # the one writer
from nsklab.firmware._common import stream_error as stream_error  # re-exported
from nsklab.traj.safefile import LabFileError, read_head, symlink_loop


def _rename(source, target) -> None:
    try:
        os.replace(source, os.fspath(target))
    except OSError as exc:
        raise write_failed(target, exc) from None


def make_folder(path) -> None:
    """mkdir -p `path`, or WriteFailed naming it in the project's words (a
    read-only parent, a file of that name)."""
    try:
        os.makedirs(os.fspath(path), exist_ok=True)
    except FileExistsError:
        raise LabFileError(f"{os.fspath(path)}: exists and is not a folder") from None
    except OSError as exc:
        raise write_failed(path, exc) from None
    except RecursionError:  # os.makedirs recurses once a folder (the fifteenth probe: 1100 levels, exit 70)
        depth = os.fspath(path).count(os.sep) + 1
        raise LabFileError(f"{os.fspath(path)}: a path of {depth} folders, too deep to make; give a shorter one"
                           ) from None  # fmt: skip


@contextlib.contextmanager
def output_folder(path):
    """mkdir -p `path` for a command's outputs; if the command then fails
    (a full disk, Ctrl-C), the folders it made are removed again when they
    hold no file -- an empty folder is no result (files written are kept)."""
    path = os.fspath(path)
    if not path.strip():  # abspath('') is the working folder itself
        raise LabFileError(f"{path!r}: is no folder name; give the results a folder (made when absent)")
    made, p = [], os.path.abspath(path)
    while not os.path.lexists(p):
        made.append(p)
        p = os.path.dirname(p)
    make_folder(path)
    try:
        yield path
    except BaseException:
        for top in reversed(made):  # the outermost folder made, and every empty folder in it
            for root, _, _ in os.walk(top, topdown=False):
                try:
                    os.rmdir(root)  # only when empty
                except OSError:
                    pass
        raise


def write_text(path, text: str) -> None:
    """Write `text` to `path`: temporary file, fsync, rename over."""
    write_atomically(path, text)


def write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` the same way: temporary file, fsync, rename."""
    write_atomically(path, data)


def write_figure(path, fig, dpi: int) -> None:
    """A matplotlib figure as a PNG file at `path`: rendered in memory, then
    written as write_bytes writes (temporary file in the same folder, fsync,
    rename over), so that a failing render or write leaves the earlier file
    whole and no temporary file."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    write_bytes(path, buffer.getvalue())


def check_output_folder(folder, names) -> None:
    """Before a long computation whose files go to ``folder/NAME`` for each
    of `names`: `folder` is a folder or absent (made later), and no name is
    taken by a folder, FIFO or device -- else one line naming it, before
    anything runs (a refusal after the work would lose it)."""
    path = os.fspath(folder)
    if not path.strip():  # abspath('') is the working folder: its files would land in the one above
        raise LabFileError(f"{path!r}: is no folder name; give the results a folder (made when absent)")
    if os.path.lexists(path) and not os.path.isdir(path):
        raise LabFileError(f"{path}: exists and is not a folder; give a folder for the results (made when absent)")
    for name in names:
        check_replaceable(os.path.join(path, name))


OWN_HEAD_BYTES = 64 * 1024  # what is read of an existing output to tell whether a command of rpl wrote it


def drawn_by_matplotlib(head: bytes) -> bool:
    """A PNG that matplotlib wrote (its Software tag): every figure rpl draws."""
    return head.startswith(b"\x89PNG") and b"Matplotlib" in head


def check_own_outputs(folder, recognisers: dict, command: str) -> None:
    """Before a command replaces ``folder/NAME`` with its result: a regular
    file already there must be one this command writes, as its recogniser
    (NAME -> a test of the file's first OWN_HEAD_BYTES) tells; else one line
    naming it, before anything runs (the seventh probe: `rpl report`,
    `identify` and `rpl plot` replaced a user's own report.md,
    identified.json or PNG of those names in a folder they never wrote)."""
    for name, ours in recognisers.items():
        path = os.path.join(os.fspath(folder), name)
        try:
            head = read_head(path, OWN_HEAD_BYTES)
        except (OSError, LabFileError):
            continue  # absent, or a folder/FIFO (check_replaceable's to refuse): nothing of a user's to keep
        if not ours(head):
            raise LabFileError(f"{path}: exists and is not a file {command} wrote (yours?); it is never replaced: "
                               "move it away, or give another --out")  # fmt: skip


def check_writable(folder) -> None:
    """Before a long computation whose files go into `folder`: a file can be
    made there (staged and removed), else WriteFailed naming the folder
    (read-only, full, not writable) before anything runs."""
    try:
        os.unlink(stage_file(os.path.join(os.fspath(folder), ".rpl-write-check"), b""))
    except OSError as exc:  # named by the folder, not the probe's name
        raise write_failed(folder, OSError(exc.errno, exc.strerror)) from None


def _undo(placed, moved) -> None:
    """Best effort, in reverse: the new files placed removed (their data is
    the caller's still), the earlier ones renamed back."""
    for path in reversed(placed):
        try:
            os.unlink(path)
        except OSError:
            pass
    for path, backup in reversed(moved):
        try:
            os.replace(os.fspath(backup), os.fspath(path))
        except OSError:
            pass


def _check_member(path) -> None:
    """`path` may be moved to a generation: absent, a regular file, or a
    symlink (moved as a link) that dangles or leads to a regular file -- a
    link to a FIFO or a device counts by what it leads to (the seventh probe:
    `rpl traj -o` a link to /dev/stdout replaced it), and a looping one is
    refused by name."""
    stream_error(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    link = ""
    if stat.S_ISLNK(mode):
        try:
            mode = os.stat(path).st_mode
        except FileNotFoundError:
            return  # a dangling link: moved as a link
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise symlink_loop(path) from None
            raise
        link = "a symlink to "
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "a FIFO or a device, not a regular file"
        raise LabFileError(f"{os.fspath(path)}: is {link}{kind}; give a file name (it is never moved or replaced)")


def write_generation(members) -> list[str]:
    """Write a set of files as one generation.  `members` is a list of
    (path, data, backup) with backup(n) the name of that file in generation
    n.  Every new content is staged in a temporary file first (if that fails,
    nothing is moved or replaced); then the files of the existing set are
    renamed to the first generation n free for all of them, and the new
    files are renamed into place in the order given.  A member whose data is
    None has no new content: its existing file only moves to the generation
    with the others (a set's companion the new set does not have).  Returns
    the backups' names."""
    for path, _, _ in members:  # only a file is kept as a backup: a folder, a FIFO, a device is never moved
        _check_member(path)
    staged = []
    try:
        for path, data, _ in members:
            staged.append(None if data is None else stage_file(path, data))
        n = 1
        while any(os.path.lexists(backup(n)) for _, _, backup in members):
            n += 1
        backups, moved, placed = [], [], []
        try:
            for path, _, backup in members:
                if os.path.lexists(path):
                    _rename(path, backup(n))
                    moved.append((path, backup(n)))
                    backups.append(backup(n))
            for (path, _, _), tmp in zip(members, list(staged)):
                if tmp is not None:
                    _rename(tmp, path)
                    staged.remove(tmp)
                    placed.append(path)
        except BaseException:  # a rename failed (a generation's name too long for the file system): the earlier set
            _undo(placed, moved)  # back whole under its names, never split (the fifth probe); the caller rescues
            raise
        return backups
    finally:
        for tmp in staged:
            if tmp is None:
                continue
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
