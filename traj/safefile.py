"""Opening the files a person or another file names, the one way: a regular
file only (a FIFO, a device, a socket or a folder is refused by name, and
never waited on), inside the folder it belongs to when there is one (no
``..`` or symlink out of it), and never more bytes than its format holds
(reading stops one byte past the bound).

Every reader of the project opens through here: traj.tra and its note
(nsklab.traj.tra), the lab files (nsklab.host.lab.files), the sidecar and
the record (nsklab.host.lab.record), the friction-parameter JSON
(nsklab.host.identify.files), the sweep spec (nsklab.host.batch.sweep).
A refusal is a LabFileError: one line naming the file.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import stat
from collections import Counter
from pathlib import Path

from nsklab.firmware import InputError

KIB, MIB, GIB = 1 << 10, 1 << 20, 1 << 30


class LabFileError(InputError):
    """A lab file that cannot be read; the message names the file and line."""


class TooLarge(LabFileError):
    """A file past its format's bound; `text` holds the part read (the
    bound's bytes), for a reader that can say which row went too far."""

    def __init__(self, message: str, text: str = ""):
        super().__init__(message)
        self.text = text


_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))  # fmt: skip


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _size_text(n: int) -> str:
    for unit, size in (("GiB", GIB), ("MiB", MIB), ("KiB", KIB)):
        if n >= size:
            return f"{n / size:g} {unit}"
    return f"{n} bytes"


def check_no_nul(path) -> None:
    """A LabFileError for a name holding a NUL character: no file system takes
    one (a name from a spec or a JSON file may; the fourth probe: Python's
    ValueError 'embedded null byte', an internal error, exit 70)."""
    name = os.fspath(path)
    if ("\x00" if isinstance(name, str) else b"\x00") in name:
        shown = repr(name)[:80]
        raise LabFileError(f"{shown}: a file name holds no NUL character (\\u0000): name a file of the folder")


def resolved(path) -> Path:
    """Path(path).resolve(), or a LabFileError naming `path` when a symlink on
    its way loops (Python 3.11's RuntimeError, a later one's ELOOP): the
    seventh probe's `ln -s loop loop; rpl run --out loop` ran the whole run,
    then ended as an internal error with nothing uploaded."""
    try:
        return Path(path).resolve()
    except RuntimeError:
        pass
    except OSError as exc:
        if exc.errno != errno.ELOOP:
            raise
    raise symlink_loop(path)


def symlink_loop(path) -> LabFileError:
    """The one line for a name whose symlinks loop."""
    return LabFileError(f"{os.fspath(path)}: a symlink on its way loops (leads back to itself); remove it or give "
                        "another name")  # fmt: skip


def inside(path, folder) -> bool:
    """Whether `path`, every symlink and ``..`` followed, lies in `folder`
    (a name holding a NUL: a LabFileError, check_no_nul)."""
    check_no_nul(path)
    check_no_nul(folder)
    real, root = os.path.realpath(path), os.path.realpath(folder)
    return real == root or real.startswith(root.rstrip(os.sep) + os.sep)


def check_inside(path, folder, what: str = "files") -> None:
    """LabFileError unless `path` lies in `folder` once resolved."""
    if folder is not None and not inside(path, folder):
        raise LabFileError(f"{os.fspath(path)}: leads outside {os.fspath(folder)} (through '..', an absolute path "
                           f"or a symlink); {what} are read and written inside it")  # fmt: skip


def named_input(name, folder, source: str) -> str:
    """The path of the input file `name` that `source` names (an option,
    ``--traj``, or a file and key, ``spec.toml [base] traj``): a relative
    name is `folder`'s, and the file must lie inside `folder` once every
    ``..`` and symlink is followed.  The one rule for a file named on the
    command line or in a file: a LabFileError, saying how to proceed,
    otherwise.  Open the path it returns with ``folder=folder``."""
    text = os.fspath(name)
    if not text.strip():
        raise LabFileError(f"{text!r}: is no file name; name a file")
    if text not in (".", "..") and os.path.basename(text) in ("", ".", ".."):  # "x.c/." would be read as x.c
        raise LabFileError(f"{text}: names a folder, not a file (it ends in '/', '/.' or '..'); name the file")
    path = text if os.path.isabs(text) else os.path.join(os.fspath(folder), text)
    if not inside(path, folder):
        raise LabFileError(f"{source} {text}: leads outside the working folder {os.fspath(folder)} (an absolute "
                           "path, '..' or a symlink); inputs are read inside it: copy the file into it, or give "
                           "--workdir the folder that holds it")  # fmt: skip
    return path


def open_regular(path, folder=None) -> int:
    """A read-only descriptor of the regular file `path` (in `folder`, when
    given), or a LabFileError naming it.  Opened without blocking: a FIFO is
    refused at once, never waited on."""
    name = os.fspath(path)
    check_inside(name, folder)
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:  # a dangling link said as one (the eleventh probe: replay, plot said "no such file")
        dangling = os.path.islink(name)
        raise LabFileError(f"{name}: " + ("a symlink that leads nowhere (a loop, or a missing target)" if dangling
                                          else "no such file")) from None  # fmt: skip
    except IsADirectoryError:
        raise LabFileError(f"{name}: is a folder, not a file") from None
    except PermissionError:
        raise LabFileError(f"{name}: cannot be read (permission denied)") from None
    except OSError as exc:
        try:  # a socket cannot be opened at all (ENXIO): say what it is, as for a FIFO
            mode = os.stat(name).st_mode
        except OSError:
            mode = stat.S_IFREG
        if not stat.S_ISREG(mode):
            raise LabFileError(f"{name}: is {_kind(mode)}, not a regular file; name a file") from None
        raise LabFileError(f"{name}: cannot be opened ({exc.strerror or type(exc).__name__})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise LabFileError(f"{name}: is {_kind(info.st_mode)}, not a regular file; name a file")
        if folder is not None:  # the file opened is the one checked (no symlink swapped in meanwhile)
            real = os.stat(os.path.realpath(name))
            if (real.st_dev, real.st_ino) != (info.st_dev, info.st_ino):
                raise LabFileError(f"{name}: changed while it was opened; try again")
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_bytes(path, limit: int, folder=None, what: str = "the file") -> bytes:
    """The bytes of the regular file `path`, at most `limit` of them: a
    longer file is a TooLarge naming `what` its format holds (read no
    further than one byte past the bound)."""
    fd = open_regular(path, folder)
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise LabFileError(f"{os.fspath(path)}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    if len(data) > limit:
        raise TooLarge(f"{os.fspath(path)}: larger than {_size_text(limit)}, more than {what} holds; not read further",
                       data[:limit].decode("utf-8", errors="replace"))  # fmt: skip
    return data


def read_head(path, count: int, folder=None) -> bytes:
    """The first `count` bytes of the regular file `path` (all of a shorter
    one): what tells whose a file is (a recording's title, a chunk's start,
    a figure's tag).  A LabFileError or OSError when it cannot be read."""
    with os.fdopen(open_regular(path, folder), "rb") as f:
        return f.read(count)


def read_text(path, limit: int, folder=None, what: str = "the file") -> str:
    """read_bytes as UTF-8 text, with universal newlines (``\\r\\n`` and
    ``\\r`` read as ``\\n``, as open() in text mode reads them)."""
    data = read_bytes(path, limit, folder, what)
    try:
        return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        byte = data[exc.start]
        raise LabFileError(f"{os.fspath(path)}:{line}: not a text file (byte 0x{byte:02x} is not UTF-8)") from None


def whole_lines(text: str) -> str:
    """`text` up to its last newline: what a bounded read holds whole."""
    cut = text.rfind("\n")
    return text[: cut + 1] if cut >= 0 else ""


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)


def json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in a JSON text."""
    depth = deepest = 0
    for char in _STRING.sub('""', text):
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


MAX_INT_DIGITS = 308  # a whole number of 308 digits is below 1e308: a float holds it


def past_byte_order_mark(text: str, name, error=LabFileError) -> str:
    """`text` past one UTF-8 byte-order mark at its start, as some editors
    save (Notepad); two are `error` naming the file (the fourteenth probe:
    the parser's own words)."""
    if text.startswith("\ufeff"):
        text = text[1:]
    if text.startswith("\ufeff"):
        raise error(f"{os.fspath(name)}: starts with two byte-order marks; save it as UTF-8 (with one mark, or none)")
    return text


def read_json(path, limit: int, max_depth: int, folder=None, what: str = "the file"):
    """The JSON value of `path`, bounded in size, in nesting depth and in
    the digits of a whole number (no more than a float holds); a
    LabFileError naming the file (and the line) otherwise."""
    text = read_text(path, limit, folder, what)
    name = os.fspath(path)
    text = past_byte_order_mark(text, name)  # the eleventh probe: json's own "decode using utf-8-sig"
    depth = json_depth(text)
    if depth > max_depth:
        raise LabFileError(f"{name}: nested {depth} deep; {what} nests at most {max_depth} deep")

    def whole(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_INT_DIGITS:
            raise LabFileError(f"{name}: a whole number of {len(digits.lstrip('-'))} digits; no value of {what} "
                               f"has more than {MAX_INT_DIGITS}")  # fmt: skip
        return int(digits)

    def one_each(pairs: list) -> dict:  # a key given twice was the last one silently (the fourth probe)
        value = dict(pairs)
        if len(value) < len(pairs):
            twice = next(k for k, n in Counter(k for k, _ in pairs).items() if n > 1)
            raise LabFileError(f"{name}: the key {twice!r} is given twice in one object; give each key once")
        return value

    def real(digits: str) -> float:  # 1e-400, which a double holds as 0, refused as everywhere (the eleventh probe)
        from nsklab.traj.cformat import UNDERFLOW, underflows

        value = float(digits)
        if underflows(digits, value):
            raise LabFileError(f"{name}: {digits} {UNDERFLOW}")
        return value

    try:
        return json.loads(text, parse_int=whole, parse_float=real, object_pairs_hook=one_each)
    except json.JSONDecodeError as exc:
        raise LabFileError(f"{name}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise LabFileError(f"{name}: nested too deep for {what}") from None


def sha256_of(path, limit: int, folder=None, what: str = "the file") -> str:
    """The sha256 of the regular file `path`, read in pieces, at most `limit` bytes."""
    fd = open_regular(path, folder)
    digest, total = hashlib.sha256(), 0
    with os.fdopen(fd, "rb") as f:
        while piece := f.read(MIB):
            total += len(piece)
            if total > limit:
                raise TooLarge(f"{os.fspath(path)}: larger than {_size_text(limit)}, more than {what} holds")
            digest.update(piece)
    return digest.hexdigest()


def check_folder_for_writing(folder, inside_of=None) -> None:
    """Before writing into `folder`: it is a real folder, not a symlink (nor
    leads through one out of `inside_of`); a LabFileError otherwise.  Files
    are never written or deleted through a link."""
    name = os.fspath(folder)
    if os.path.islink(name):
        raise LabFileError(f"{name}: is a symlink; the program writes and deletes only in a real folder "
                           "(remove the link)")  # fmt: skip
    if inside_of is not None:
        check_inside(name, inside_of, "its files")
    if os.path.exists(name) and not os.path.isdir(name):
        raise LabFileError(f"{name}: exists and is not a folder")
