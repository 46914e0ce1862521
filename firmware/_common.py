"""What the C firmware and the Python reference share: errors, the rules for
values the host writes, the checks on position arrays, the address.c text.

Nothing here knows the variable layout: each implementation has its own.
"""

from __future__ import annotations

import difflib
import errno
import math
import numbers
import os
import re
import socket
import stat
import tempfile
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
UINT32_MAX = 2**32 - 1


FLT_MAX = float(np.finfo(np.float32).max)  # 3.4028234663852886e+38, the largest float32, as a double


def as_float32(x: float) -> float:
    """x as the float32 the firmware stores (inf past float32's range)."""
    with np.errstate(over="ignore"):
        return float(np.float32(x))


class NSKLabError(Exception):
    """The root of every error the project raises on purpose."""


class InputError(NSKLabError, ValueError):
    """A person's mistake (a value, a name, a file): one line that names its
    source; `rpl` exits 2 and nothing ran or was written.  Anything else that
    reaches `rpl` is an internal error and says so."""


class FirmwareError(InputError):
    """Base class of the firmware's errors (a value or an address a host gave)."""


class AddressError(FirmwareError, LookupError):
    """A word address outside the firmware's map."""


@dataclass(frozen=True)
class Variable:
    """One host-visible firmware variable.

    kind is ``"f"`` (float32), ``"i"`` (int32) or ``"u"`` (uint32); ``offset``
    is in 32-bit words from the map's base address, ``address`` the word
    address of its first element; ``count`` is 1 for scalars.
    """

    name: str
    kind: str
    count: int
    offset: int
    initial: float
    address: int


@dataclass(frozen=True)
class Law:
    """One control law of the firmware's law table (firmware/laws/law_table.c).

    ``flag`` is the VF_controlflag that selects it, ``key`` the lab PC's key
    (F<flag>), ``from_seed`` whether the seed's servo.c has it; ``owns``
    names the variables it adapts or observes with the value controlflag 99
    restores; ``display_modes`` / ``save_modes`` are the VF_display and
    VF_csaveflag1 values that show its state.
    """

    flag: int
    name: str
    key: str
    title: str
    from_seed: bool
    owns: tuple[tuple[str, float], ...]
    display_modes: tuple[int, ...]
    save_modes: tuple[int, ...]


@runtime_checkable
class FirmwareLike(Protocol):
    """What the host needs of a firmware: the C one (:class:`Firmware`) and the
    Python reference (:class:`ReferenceFirmware`) both are one.  Units are
    the seed's: resolver counts in, D/A counts out."""

    implementation: str

    def tick(self, pos1: int, pos2: int) -> tuple[int, int]: ...
    def run(self, pos) -> np.ndarray: ...
    def reset(self) -> None: ...
    def init_control(self) -> None: ...
    @staticmethod
    def names() -> list[str]: ...
    @staticmethod
    def variable(name: str) -> Variable: ...
    def __getitem__(self, name: str): ...
    def __setitem__(self, name: str, value) -> None: ...
    def table(self, name: str) -> np.ndarray: ...
    @staticmethod
    def address(name: str) -> int: ...
    def peek(self, address: int): ...
    def poke(self, address: int, value) -> None: ...
    def snapshot(self) -> bytes: ...
    def scalar_bytes(self) -> bytes: ...
    def restore(self, data: bytes) -> None: ...
    @property
    def faults(self) -> int: ...


def unknown_name(name: str, names) -> KeyError:
    """The KeyError for an unknown variable, listing the closest names."""
    close = difflib.get_close_matches(str(name), list(names), n=5, cutoff=0.5)
    hint = f"; closest: {', '.join(close)}" if close else ""
    return KeyError(f"no firmware variable {name!r}{hint}")


def checked_value(var: Variable, value):
    """The value `value` becomes in `var`, or a clear error.

    float variables take any real number (NaN and inf included: the host can
    write them, the firmware must survive them) within float32 range; int and
    uint variables take integral values within their 32-bit range.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{var.name} takes a number, not {type(value).__name__}")
    if var.kind == "f":
        x = float(value)
        if math.isfinite(x) and abs(x) > FLT_MAX:  # as the firmware's PutFloat judges it: the double, not its float
            # (the eighth probe: 3.4028235e38 rounds to FLT_MAX, passed here, and the C refused it unnamed)
            raise InputError(f"{var.name} is a float32: {x!r} is out of its range (|x| <= {FLT_MAX!r}, FLT_MAX)")
        return x
    x = float(value) if not isinstance(value, numbers.Integral) else int(value)
    if isinstance(x, float) and not (math.isfinite(x) and x == math.floor(x)):
        raise InputError(f"{var.name} is an integer variable: {value!r} is not a whole number")
    n = int(x)
    lo, hi = (INT32_MIN, INT32_MAX) if var.kind == "i" else (0, UINT32_MAX)
    if not lo <= n <= hi:  # a float said as given (the tenth probe: 1e39 as its 40-digit integer)
        shown = n if isinstance(x, int) else repr(x)
        raise InputError(f"{var.name} is a 32-bit {'int' if var.kind == 'i' else 'unsigned'}: {shown} is out of range "
                         f"({lo} to {hi})")  # fmt: skip
    return n


def checked_input(var: Variable, value):
    """A value a person gave for `var` (command line, shell, lab file), as
    the firmware will store it: a finite number within float32 for a float
    variable, a whole number within 32 bits for an int one.  The one check
    at the boundary; raises ValueError with a line that names the variable.
    (:func:`checked_value`, for the firmware API, also lets NaN and inf
    through: the firmware must survive them, a person need not type them.)"""
    try:
        x = checked_value(var, value)
    except TypeError as exc:
        raise InputError(str(exc)) from None
    if var.kind == "f" and not math.isfinite(as_float32(x)):
        raise InputError(f"{var.name} is a float32 and takes a finite number, got {value!r}")
    if var.kind == "f" and x != 0 and as_float32(x) == 0:  # 1e-50 would silently be stored as 0
        raise InputError(f"{var.name} is a float32: {value!r} is below its smallest (1.4e-45) and would be "
                         "stored as 0; give 0 or a larger value")  # fmt: skip
    return x


def checked_positions(pos) -> np.ndarray:
    """`pos` as a C-contiguous int32 array of shape (n, 2), or a clear error."""
    arr = np.asarray(pos)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"pos must have shape (n, 2): one row (pos1, pos2) per tick; got shape {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise TypeError(f"pos must hold integer resolver counts; got dtype {arr.dtype}")
    if arr.size and (arr.min() < INT32_MIN or arr.max() > INT32_MAX):
        raise InputError("pos values must fit in int32 resolver counts")
    return np.ascontiguousarray(arr, dtype=np.int32)


def checked_count(name: str, value) -> int:
    """A resolver count for tick(): an int within int32."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer resolver count, not {type(value).__name__}")
    n = int(value)
    if not INT32_MIN <= n <= INT32_MAX:
        raise InputError(f"{name} = {n} does not fit in an int32 resolver count")
    return n


def address_c_text(variables) -> str:
    """The lab's address map: one C declaration per variable.

    ``unsigned long addr_VF_kp1 = 0x000300A4;`` -- the form the seed's Rpl.c
    includes and its read_parameter() parses (8 hex digits after ``0x``).
    """
    lines = [f"unsigned long addr_{v.name} = 0x{v.address:08X};\n" for v in variables]
    return "".join(lines)


_UMASK = os.umask(0)
os.umask(_UMASK)  # read once, at import: new files get the mode the user's umask gives


class WriteFailed(OSError):
    """A file that could not be written: the message names it and says why
    in the project's words (``errno`` and ``strerror`` are the system's)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else super().__str__()


_WHY = {errno.EROFS: "the folder is read-only", errno.EACCES: "the folder is not writable",
        errno.EPERM: "the folder is not writable", errno.ENOSPC: "the disk is full",
        errno.EDQUOT: "the disk quota is used up", errno.ENOENT: "its folder does not exist",
        errno.EISDIR: "it is a folder", errno.ENOTDIR: "a part of its path is not a folder",
        errno.ENAMETOOLONG: "the name is too long for the file system (255 bytes a name)",
        errno.EFBIG: "the file is too large (past this process's file-size limit, ulimit -f)"}  # fmt: skip


def write_failed(path, exc: OSError) -> WriteFailed:
    """The WriteFailed of `exc`, naming `path`."""
    if isinstance(exc, WriteFailed):
        return exc
    why = _WHY.get(exc.errno, exc.strerror or type(exc).__name__)
    if exc.errno == errno.ENOENT and os.path.isdir(os.path.dirname(os.path.abspath(os.fspath(path)))):
        why = "its folder takes no new files (a system folder?)"  # /proc: it exists, mkstemp finds no entry
    said = exc.strerror or str(exc)  # the system's words in brackets only beside the project's (never twice)
    failed = WriteFailed(f"{os.fspath(path)}: cannot be written: {why}" + (f" ({said})" if said != why else ""))
    failed.errno, failed.strerror = exc.errno, exc.strerror
    return failed


_HOST = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"
STAGE_PREFIX = f".rpl-{_HOST}-"
"""Every staging file is ``.rpl-HOST-PID-XXXXXXXX.tmp``: the machine and the
process that write it, so that what a killed one left (kill -9 during an
upload) is known for its own and cleared by the next write into the folder."""
_STAGE_TAIL = re.compile(r"(\d{1,10})-[a-z0-9_]{8}\.tmp")  # what follows STAGE_PREFIX (tempfile's 8 characters)
_CLEARED: set[str] = set()  # folders whose stale staging files this process has cleared


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):  # another user's process (alive), or no pid at all (kept: not ours)
        return True
    return True


def clear_stale_stages(folder) -> list[str]:
    """Remove from `folder` the staging files of this machine's processes
    that are gone (killed mid-write: nothing could answer a kill -9); once per
    folder and process.  A live process's, another machine's (a shared folder
    of a Dask cluster) and any other file are never touched.  Returns the
    names removed."""
    folder = os.fspath(folder)
    if folder in _CLEARED:
        return []
    _CLEARED.add(folder)
    removed = []
    try:
        with os.scandir(folder) as entries:
            for entry in entries:
                if not entry.name.startswith(STAGE_PREFIX):
                    continue
                tail = _STAGE_TAIL.fullmatch(entry.name[len(STAGE_PREFIX) :])
                if tail is None or int(tail.group(1)) == os.getpid() or _pid_alive(int(tail.group(1))):
                    continue
                try:
                    if entry.is_file(follow_symlinks=False):
                        os.unlink(entry.path)
                        removed.append(entry.name)
                except OSError:
                    pass
    except OSError:  # an unreadable folder: its staging fails on its own, in the caller's words
        pass
    return removed


def stage_file(path, data: bytes | str) -> str:
    """Write `data` (text as UTF-8, newlines untouched) to a new temporary
    file beside `path`, fsynced, with the mode the umask gives; returns its
    name.  os.replace(tmp, path) then puts it in place atomically.  A
    failure (a read-only folder, a full disk) leaves no file and raises
    WriteFailed naming `path`."""
    if isinstance(data, str):  # a file name that is not UTF-8 (a Latin-1 folder's), quoted in the text, is written
        data = data.encode("utf-8", "surrogateescape")  # as its own bytes (the fifteenth probe: identified.md's
    path = os.fspath(path)  # UnicodeEncodeError lost the fit, exit 70)
    check_file_name(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        clear_stale_stages(folder)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f"{STAGE_PREFIX}{os.getpid()}-", suffix=".tmp")
    except OSError as exc:
        raise write_failed(path, exc) from None
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise write_failed(path, exc) from None
        raise
    return tmp


def check_file_name(path) -> None:
    """`path` names a file: not empty or blank, not ending in a separator,
    '.' or '..' (abspath('') is the folder itself, so the temporary file of
    an empty name went to the folder above it) -- else an InputError."""
    name = os.fspath(path)
    if os.path.basename(name).strip() in ("", ".", ".."):
        raise InputError(f"{name!r}: is no file name; give the output a file's name (e.g. traj.tra)")


def process_file(path) -> str | None:
    """The /proc path that `path` is, or leads to through its folders or its
    links (a process's open file: /dev/stdout is /proc/self/fd/1), else
    None.  Such a name is no file to write: its link, renamed as an earlier
    generation, would be replaced by a regular file (the eighth probe: with
    standard output a file, `rpl traj -o /dev/stdout` moved the system's
    /dev/stdout link and wrote a file in its place)."""
    name = os.path.abspath(os.fspath(path))
    for _ in range(40):  # the kernel's own bound on a chain of links
        # each hop's folders resolved (the ninth probe: x1 -> /dev/fd/1, whose /dev/fd is a link to /proc/self/fd)
        name = os.path.join(os.path.realpath(os.path.dirname(name)), os.path.basename(name))
        if name == "/proc" or name.startswith("/proc/"):
            return name
        try:
            target = os.readlink(name)
        except OSError:
            return None
        name = os.path.normpath(os.path.join(os.path.dirname(name), target))
    return None


def stream_error(path) -> None:
    """An InputError when `path` is or leads to a process's open file (process_file)."""
    stream = process_file(path)
    if stream is not None:
        raise InputError(f"{os.fspath(path)}: is a process's open file ({stream}: a standard stream, or a file a "
                         "program holds open); an output is written to a file by its name -- give one (for standard "
                         "output, the shell's > FILE)")  # fmt: skip


def check_replaceable(path) -> None:
    """A file may be written at `path`: a file's name (check_file_name), and
    nothing is there, or a regular file or a symlink (replaced as a link); a
    folder, FIFO, device or socket is never replaced, nor a process's open
    file (/dev/stdout, /proc/self/fd/N) -- an InputError naming it (before
    any work is done)."""
    check_file_name(path)
    name = os.fspath(path)
    stream_error(name)
    try:
        mode = os.lstat(name).st_mode
    except FileNotFoundError:
        return
    except OSError:
        return  # the write itself will say why
    link = ""
    if stat.S_ISLNK(mode):  # what it leads to counts (the sixth probe: --out /dev/stdout, a link to a pipe or a
        try:  # terminal, was replaced by a regular file, the link kept as a generation)
            mode = os.stat(name).st_mode
        except OSError:
            return  # a dangling link: replaced as a link
        link = "a symlink to "
    if stat.S_ISREG(mode):
        return
    kind = "a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else "a device or socket"
    raise InputError(f"{name}: is {link}{kind}; an output never replaces one (remove it, or choose another name)")


def write_atomically(path, data: bytes | str) -> None:
    """Write `data` to `path`: a temporary file in the same folder, fsync,
    then rename over `path`, so that a reader sees the old file or the new
    one, never half of one.  The file's mode follows the umask, as open()
    would give it.  The project's one atomic writer (nsklab.traj.atomic
    builds its generations of backups on it)."""
    check_replaceable(path)
    tmp = stage_file(path, data)
    try:
        os.replace(tmp, os.fspath(path))
    except BaseException as exc:
        os.unlink(tmp)
        if isinstance(exc, OSError):
            raise write_failed(path, exc) from None
        raise
