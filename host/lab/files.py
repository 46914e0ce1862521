"""The lab PC's files, read and written as Rpl.c reads and writes them.

Every writer is atomic (traj.atomic); uploads keep an earlier file as a
numbered backup (``aaact.c.1``, ...).  Every reader reports a mistake in one
line naming the file and line.  traj.tra lives in traj.tra (re-exported here).

aaa.c -- the experiment (read_data_from_file())
    ``AMP1 FREQ1 AMP2 FREQ2 ctr save saveto``: whitespace-separated, the six
    numbers scanned as C floats, ``ctr`` goes to VF_controlflag1, ``save`` to
    VF_csaveflag1.  ``saveto`` was a DOS path (``c:\\robot\\zhu\\aaact.c``);
    the emulator keeps its last path component as a file name in the working
    folder; one that ends in a separator (a folder) is refused.  It may be
    absent (then the upload goes to aaact.c, as in the seed).
    As the seed's fscanf: tokens after the file name are ignored.  Refused:
    a number beyond float32, and a saveto that names an input of the session
    (traj.tra, aaa.c, addresss.c, address.c, aaaref.c).

address.c / addresss.c -- the address map and the parameter file
    One C declaration per variable, ``unsigned long addr_VF_kp1 = 0x0003002C;``,
    and in the parameter file a value may follow the semicolon
    (``... = 0x0003002C; 2040``).  Parsed as the seed's read_parameter() scans:
    whitespace-separated tokens; the last token holding ``_`` is the name; after
    a token holding ``=`` skip three characters (`` 0x``), read two groups of up
    to four hex digits (high and low half of the address), a token (``;``), then
    one more token: a value unless it contains ``unsigned``.  Each form, as the
    seed reads it or refused in one line (tests/host/test_lab_logs.py compares
    with the seed's own read_parameter()):
      - a value on the next line: read, as the seed does;
      - ``2040;``: read as 2040, as the seed's atof();
      - ``;2040`` (no space): refused -- the seed drops the value unseen;
      - ``1,5``, ``12abc``: refused -- the seed's atof() reads 1 and 12;
      - a value beyond float32 (``3.4028236e38``) or not whole for an int
        variable: refused -- the seed stores inf or a truncation.
    Fixed: the seed wrote 0 to the last variable of a file that gave it no
    value (atof of a stale token); here a declaration without a value writes
    nothing.  Better than the lab: a name whose address differs from this
    firmware's map is refused, naming both variables, instead of poking the
    wrong word.

aaact.c -- the uploaded buffer (Upload_Table1())
    One record per line: the time ``li*Ts`` of record li, then the save mode's
    values (SAVE_MODES), C's %g.  Kept from the seed: mode 0 prints its 7th and
    8th values (z01, z02) divided by t2c_1 and t2c_2.  Fixed: save mode 6 has
    no branch in the seed, which writes an empty file (it is uploaded here,
    13 values); the seed's loop reads a fixed 6*(nPts-1) records whatever was
    saved -- 14988 for the 2499-point sine, fewer than the 16376 a 7-cycle
    save in mode 5 fills, and in mode 0 far past the 2340 it fills and past
    the end of TF_output: only the records actually saved (k / width) are
    written here, so the project's file and the seed's agree on their common
    records.

aaaref.c -- the reference table
    ``t q1 q2 dq1 dq2 ddq1 ddq2`` for each of the cycle's rows (VI_PTS, the
    seed's nPts + nStayPts), C's %g.  Beside aaact.c it is aaaref.c, as the
    seed writes it; an upload under another name NAME gets its own
    ``NAME.aaaref.c`` (reference_name), so that every upload set is
    self-contained: a later upload never changes an earlier set's table.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import OUTPUT_WORDS, PTS, SAVE_LAYOUTS, T2C, TS, VARIABLES, FirmwareLike, checked_input
from nsklab.host.core.controllers import CONTROLLERS
from nsklab.host.core.parameters import SAVE_MODE_RANGE
from nsklab.host.core.recording import save_mode_of
from nsklab.traj import LabFileError, parse_tra, read_tra, safefile, tra_text, write_tra
from nsklab.traj.atomic import write_generation, write_text
from nsklab.traj.cformat import c_number, c_prefix, g, parse_float32
from nsklab.traj.tra import LINE_BYTES, finite_float32, finite_number

T2C_F32 = tuple(np.float32(x) for x in T2C)  # t2c_1, t2c_2 as the firmware stores them

SAVE_MODES: dict[int, tuple[str, ...]] = SAVE_LAYOUTS

# What each file holds at most (read no further): aaa.c a line; an address map a declaration a word
# of the firmware, with room for comments; aaact.c the records TF_output holds; aaaref.c a row a table row.
EXPERIMENT_BYTES = 64 * safefile.KIB
ADDRESS_BYTES = len(VARIABLES) * 2 * safefile.KIB
UPLOAD_BYTES = OUTPUT_WORDS * 2 * LINE_BYTES
REFERENCE_BYTES = PTS * LINE_BYTES
"""savedata()'s values of each save mode, in order: the C's own table."""

INPUT_NAMES = ("traj.tra", "aaa.c", "addresss.c", "address.c", "aaaref.c")
"""What a session reads (aaaref.c is the upload's own reference table): no upload may be named so."""

UNITS = {
    "err1": "rad", "err2": "rad", "dq1": "rad/s", "dq2": "rad/s", "ddq1": "rad/s^2", "ddq2": "rad/s^2",
    "u1": "D/A counts", "u2": "D/A counts", "VF_z01": "rad", "VF_z02": "rad", "VF_z11": "rad", "VF_z12": "rad",
    "VF_z01/t2c_1": "rad per (counts/N m)", "VF_z02/t2c_2": "rad per (counts/N m)",
    "VF_beta01": "N m/rad", "VF_beta02": "N m/rad", "VF_beta11": "N m s/rad", "VF_beta12": "N m s/rad",
    "VF_beta31": "N m s/rad", "VF_beta32": "N m s/rad",
    "VF_p1": "kg m^2", "VF_p2": "kg m^2", "VF_p3": "kg m^2",
    "VF_f1": "N m s/rad", "VF_f2": "N m s/rad", "VF_g1": "N m", "VF_g2": "N m", "t": "s",
}  # fmt: skip
UNITS |= {f"VF_{name}{n}": unit for n in (1, 2) for name, unit in (  # ACD6's estimates (save mode 19)
    ("b0hat", "N m/rad"), ("b1hat", "N m s/rad"), ("b2hat", "N m s/rad"), ("Fchat", "N m"), ("Fshat", "N m"),
    ("wshat", "rad/s"))}  # fmt: skip


def upload_columns(mode: int) -> tuple[str, ...]:
    """The column names of aaact.c in save mode `mode` (time first)."""
    names = list(SAVE_MODES[mode])
    if mode == 0:  # the seed prints tf7/t2c_1 and tf8/t2c_2
        names[6], names[7] = "VF_z01/t2c_1", "VF_z02/t2c_2"
    return ("t", *names)


# -- aaa.c -------------------------------------------------------------------


@dataclass(frozen=True)
class Experiment:
    """aaa.c: sine amplitudes [rad] and frequencies [Hz], the controller and
    save mode the save trigger switches to, and the upload's file name."""

    amp1: float
    freq1: float
    amp2: float
    freq2: float
    controller: float
    save: float
    saveto: str = "aaact.c"


def _dos_name(path: str, where: str) -> str:
    """The file name of a DOS path (``c:\\robot\\zhu\\aaact.c`` -> ``aaact.c``);
    a path that ends in a separator names a folder, no file: refused (the
    seed's fopen() of it failed, and the upload with it)."""
    name = re.split(r"[\\/:]", path)[-1]
    if not name:
        raise LabFileError(f"{where}: saveto {path} names a folder, not a file; end it with a file name "
                           "(e.g. aaact.c)")  # fmt: skip
    return name


def _tokens(text: str):
    """(token, line number) of every whitespace-separated token."""
    for number, line in enumerate(text.splitlines(), start=1):
        for token in line.split():
            yield token, number


def parse_experiment(text: str, name: str = "aaa.c") -> Experiment:
    tokens = list(_tokens(text))
    fields = ("AMP1", "FREQ1", "AMP2", "FREQ2", "ctr", "save")
    if len(tokens) < 6:
        line = tokens[-1][1] if tokens else 1
        raise LabFileError(f"{name}:{line}: {len(tokens)} values, need 6 numbers ({' '.join(fields)}) and a file name")
    values = []
    for (token, line), field in zip(tokens[:6], fields):
        finite_float32(token, f"{name}:{line}", field)  # the lab PC's fscanf("%f") stores C floats
        values.append(token)
    amp1, freq1, amp2, freq2, ctr, save = (float(v) for v in parse_float32(values))
    where = f"{name}:{tokens[5][1]}"
    if save not in SAVE_MODES:  # savedata() has no branch for it: F12 would save nothing
        raise LabFileError(f"{where}: save = {values[5]} is no save mode of the firmware (0-{max(SAVE_MODES)}); "
                           "F12 would save nothing -- give one of them")  # fmt: skip
    if ctr not in CONTROLLERS.values():  # a flag no law has: zero torque after F12
        laws = ", ".join(f"{n} {f}" for n, f in CONTROLLERS.items())
        raise LabFileError(f"{name}:{tokens[4][1]}: ctr = {values[4]} is no control law of the firmware ({laws}); "
                           "'set VF_controlflag1 N' in the shell writes any number")  # fmt: skip
    saveto = _dos_name(tokens[6][0], f"{name}:{tokens[6][1]}") if len(tokens) >= 7 else "aaact.c"
    if saveto.lower() in INPUT_NAMES:
        raise LabFileError(f"{name}:{tokens[6][1]}: saveto {saveto} is an input of the lab session; the upload would "
                           "overwrite it -- name another file (e.g. aaact.c)")  # fmt: skip
    return Experiment(amp1, freq1, amp2, freq2, ctr, save, saveto)


def read_experiment(path, folder=None) -> Experiment:
    return parse_experiment(_read(path, EXPERIMENT_BYTES, "an aaa.c (one line)", folder), os.fspath(path))


def experiment_text(e: Experiment) -> str:
    return f"{g(e.amp1)} {g(e.freq1)} {g(e.amp2)} {g(e.freq2)} {g(e.controller)} {g(e.save)} {e.saveto}\n"


def write_experiment(path, e: Experiment) -> None:
    write_text(path, experiment_text(e))


# -- address.c / addresss.c ----------------------------------------------------


@dataclass(frozen=True)
class AddressEntry:
    """One declaration: name (without ``addr_``), word address, the value
    that follows it in a parameter file (or None), its line."""

    name: str
    address: int
    value: float | None
    line: int


class _Scanner:
    """The fscanf/fseek calls of read_parameter() over a text."""

    def __init__(self, text: str):
        self.text, self.pos = text, 0
        self._counted, self._lines = 0, 1  # newlines before _counted: line() counts on from the last call

    def line(self) -> int:
        if self.pos < self._counted:
            self._lines -= self.text.count("\n", self.pos, self._counted)
        else:
            self._lines += self.text.count("\n", self._counted, self.pos)
        self._counted = self.pos
        return self._lines

    def _skip_space(self):
        while self.pos < len(self.text) and self.text[self.pos].isspace():
            self.pos += 1

    def token(self) -> str | None:  # fscanf("%s")
        self._skip_space()
        start = self.pos
        while self.pos < len(self.text) and not self.text[self.pos].isspace():
            self.pos += 1
        return self.text[start : self.pos] if self.pos > start else None

    def seek(self, n: int):  # fseek(fn, n, SEEK_CUR)
        self.pos = min(self.pos + n, len(self.text))

    def hex4(self) -> int | None:  # fscanf("%04x")
        self._skip_space()
        start = self.pos
        while self.pos < len(self.text) and self.pos - start < 4 and self.text[self.pos] in "0123456789abcdefABCDEF":
            self.pos += 1
        return int(self.text[start : self.pos], 16) if self.pos > start else None


def parse_addresses(text: str, name: str = "addresss.c") -> list[AddressEntry]:
    """Every declaration of an address.c / addresss.c text, scanned as
    read_parameter() scans it."""
    scan = _Scanner(text)
    entries, current = [], None
    while True:
        token = scan.token()
        if token is None:
            break
        if "_" in token:
            current = token
        if "=" not in token:
            continue
        line = scan.line()
        if current is None or not current.startswith("addr_"):
            raise LabFileError(f"{name}:{line}: '=' without an addr_ name before it")
        scan.seek(3)
        high, low = scan.hex4(), scan.hex4()
        if high is None or low is None:
            raise LabFileError(f"{name}:{line}: {current}: the address must be written 0x followed by 8 hex digits")
        address = (high << 16) + (low & 0xFFFF)
        end = scan.token()  # ";"
        if end is None or not end.startswith(";"):
            raise LabFileError(f"{name}:{line}: {current}: expected ';' after the address")
        if end.strip(";"):  # ";2040": read_parameter() takes it as the ';' and drops the value unseen
            raise LabFileError(f"{name}:{line}: {current}: put a space between ';' and {end.strip(';')!r} "
                               "(Rpl.c's read_parameter() would skip the value without a word)")  # fmt: skip
        mark = scan.pos
        value_token = scan.token()
        value = None
        if value_token is not None and "unsigned" not in value_token:
            # the seed's next fscanf("%s"), wherever it is: a value on the next line is read too
            value = _parameter_value(value_token, f"{name}:{scan.line()}", current)
        elif value_token is not None:
            scan.pos = mark  # "unsigned" opens the next declaration
        entries.append(AddressEntry(current[len("addr_") :], address, value, line))
        current = None
    if not entries and text.strip():  # text, but no declaration: not an address map (never read as "no values")
        raise LabFileError(f"{name}: no declaration in it (unsigned long addr_NAME = 0x00000000; VALUE); "
                           "not an address map")  # fmt: skip
    return entries


def _parameter_value(token: str, where: str, label: str) -> float:
    """A parameter value as read_parameter()'s atof() reads it, where that is
    what its writer meant: a number, or a number with trailing ';'s
    (``2040;``).  Anything else atof() would read only in part (``1,5`` as
    1, ``12abc`` as 12) is refused, saying what atof() would make of it."""
    text = token.rstrip(";") or token
    if c_number(text) is None:
        seed = c_prefix(text)
        raise LabFileError(f"{where}: {label} = {token!r} is not a number (Rpl.c's atof() would read {seed:g}; "
                           "write it with a decimal point, e.g. 1.5)") from None  # fmt: skip
    return finite_number(text, where, label)  # a value a double holds as 0 (1e-400) refused there too


def read_addresses(path, folder=None) -> list[AddressEntry]:
    what = f"an address map ({len(VARIABLES)} declarations)"
    return parse_addresses(_read(path, ADDRESS_BYTES, what, folder), os.fspath(path))


def parameter_text(fw, values: dict[str, float]) -> str:
    """An addresss.c: every variable's declaration, with `values` after the
    ones named there (in the map's order)."""
    lines = []
    for name in fw.names():
        line = f"unsigned long addr_{name} = 0x{fw.address(name):08X};"
        if name in values:
            line += f" {g(values[name])}"
        lines.append(line + "\n")
    return "".join(lines)


def check_parameters(fw, entries: list[AddressEntry], name: str = "addresss.c") -> list[tuple[str, float]]:
    """Check every valued entry against `fw`'s map; returns the (name, value)
    writes, or raises naming the first wrong line.  Writes nothing."""
    known = set(fw.names())
    writes = []
    for e in entries:
        if e.value is None:
            continue
        if e.name not in known:
            raise LabFileError(f"{name}:{e.line}: this firmware has no variable {e.name}")
        if fw.address(e.name) != e.address:
            try:
                other = _name_at(fw, e.address)
            except LookupError:
                other = "no variable"
            raise LabFileError(
                f"{name}:{e.line}: addr_{e.name} = 0x{e.address:08X} is {other} in this firmware "
                f"(its {e.name} is at 0x{fw.address(e.name):08X}): a map from another build?"
            )
        try:  # the one check at the boundary, as the firmware will store the value
            writes.append((e.name, checked_input(fw.variable(e.name), e.value)))
        except ValueError as exc:
            raise LabFileError(f"{name}:{e.line}: {exc}") from None
    return writes


def load_parameters(fw, entries: list[AddressEntry], name: str = "addresss.c") -> list[tuple[str, float]]:
    """Poke every valued entry into `fw` after checking all of them against
    its map (nothing is written if any is wrong); returns (name, value)."""
    writes = check_parameters(fw, entries, name)
    for var, value in writes:  # atof() into a float, then PutFloat (PutInt for the int words)
        fw[var] = float(np.float32(value)) if fw.variable(var).kind == "f" else value
    return writes


def _name_at(fw, address: int) -> str:
    for var in fw.names():
        v = fw.variable(var)
        if v.address <= address < v.address + v.count:
            return var if v.count == 1 else f"{var}[{address - v.address}]"
    raise LookupError(address)


# -- aaact.c / aaaref.c ----------------------------------------------------------


def saved_records(fw, k: int | None = None, mode: int | None = None) -> np.ndarray:
    """(records, width) float32: what savedata() wrote into TF_output (k
    words in save mode `mode`, by default the firmware's own)."""
    mode = save_mode_of(fw) if mode is None else mode
    if mode is None:
        return np.zeros((0, 0), dtype=np.float32)
    width = len(SAVE_MODES[mode])
    n = min(fw["k"] if k is None else k, OUTPUT_WORDS) // width
    return fw.table("TF_output")[: n * width].reshape(n, width).copy()


def upload_text(mode: int, records: np.ndarray) -> str:
    """aaact.c text of `records` saved in `mode`."""
    lines = []
    for li, row in enumerate(records):
        values = [float(np.float32(li)) * TS]  # (float)li*Ts, Ts a double #define
        values += [float(v) for v in row]
        if mode == 0:
            values[7] = float(np.float32(row[6]) / T2C_F32[0])  # tf7/t2c_1, float / float
            values[8] = float(np.float32(row[7]) / T2C_F32[1])
        lines.append(" ".join(g(v) for v in values) + "\n")
    return "".join(lines)


def reference_text(tables, points: int) -> str:
    """aaaref.c text: ``(float)i*Ts`` and the six table values, i < points;
    `tables` is a firmware (its TF_ tables) or six arrays."""
    if isinstance(tables, FirmwareLike):
        tables = [tables.table(n) for n in ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")]
    lines = []
    for i in range(points):
        values = [float(np.float32(i)) * TS] + [float(t[i]) for t in tables]
        lines.append(" ".join(g(v) for v in values) + "\n")
    return "".join(lines)


@dataclass(frozen=True)
class Upload:
    mode: int
    records: int
    path: str
    reference: str
    backups: tuple[str, ...]


@dataclass(frozen=True)
class SavedData:
    """What an upload writes, copied out of the firmware between ticks."""

    mode: int
    records: np.ndarray
    tables: tuple[np.ndarray, ...]
    points: int


def capture(fw, points: int | None = None, k: int | None = None, mode: int | None = None,
            empty: bool = False) -> SavedData:  # fmt: skip
    """Copy what was saved and the reference table out of `fw` (fast: do it
    between ticks; format and write afterwards, off the tick).  `k` and
    `mode` override the firmware's when a stop has already reset k.  With
    `empty`, nothing saved is no error: no records (mode -1), the table."""
    mode = save_mode_of(fw) if mode is None else mode
    if mode is None and empty:
        tables = tuple(fw.table(n).copy() for n in ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2"))
        points = max(0, min(int(fw["VI_PTS"] if points is None else points), len(tables[0])))
        return SavedData(-1, np.zeros((0, 0), np.float32), tables, points)
    if mode is None:
        raise LabFileError(
            f"nothing to upload: save mode VF_csaveflag = {fw['VF_csaveflag']:g} saves nothing (press F12 during a run)"
        )
    points = fw["VI_PTS"] if points is None else points
    tables = tuple(fw.table(n).copy() for n in ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2"))
    points = max(0, min(int(points), len(tables[0])))
    return SavedData(mode, saved_records(fw, k, mode), tables, points)


def reference_name(upload) -> str:
    """The reference table of the upload set `upload`: aaaref.c beside
    aaact.c (Upload_Table1()'s fixed pairing, kept byte for byte), and beside
    any other upload NAME its own ``NAME.aaaref.c``: a later upload under
    another name never replaces this set's table (the seed's fixed aaaref.c
    would)."""
    name = os.path.basename(os.fspath(upload))
    return "aaaref.c" if name == "aaact.c" else f"{name}.aaaref.c"  # AAACT.C is another file here: its own table


def reference_path(upload):
    """reference_name(upload), in the upload's folder."""
    return os.path.join(os.path.dirname(os.fspath(upload)), reference_name(upload))


def reference_of(log):
    """The reference table that goes with the log `log`: the one its sidecar
    names (in that generation: aaact.c.2 -> aaaref.c.2), else the set's own
    ``NAME.aaaref.c``, else the lab's aaaref.c beside it."""
    from nsklab.host.lab.record import RecordError, read_sidecar, sidecar_name

    log = os.fspath(log)
    folder, name = os.path.dirname(log), os.path.basename(log)
    if os.path.lexists(sidecar_name(log)):
        try:
            info = read_sidecar(sidecar_name(log))
        except RecordError:
            info = None
        if info is not None and "reference" in info:
            first = info.get("upload", name)
            suffix = name[len(first) :] if name.startswith(first) else ""
            return os.path.join(folder, info["reference"] + suffix)
    own = os.path.join(folder, reference_name(name))
    return own if os.path.lexists(own) else os.path.join(folder, "aaaref.c")


def upload_members(data: SavedData, path, reference) -> list[tuple]:
    """The lab files of an upload as write_generation() members: aaact.c and
    aaaref.c, each with its name in generation n (aaact.c.n, aaaref.c.n)."""
    path, reference = os.fspath(path), os.fspath(reference)
    return [
        (path, upload_text(data.mode, data.records), lambda n: f"{path}.{n}"),
        (reference, reference_text(data.tables, data.points), lambda n: f"{reference}.{n}"),
    ]


def write_upload(data: SavedData, path="aaact.c", reference=None) -> Upload:
    """Write captured data: `path` and `reference` (by default
    reference_path(path)) as one generation (the earlier pair kept together
    as aaact.c.N, aaaref.c.N, and with them an earlier emulator upload's
    sidecar and record, aaact.c.N.json, aaact.c.N.rec.npz: a set is never
    split, and the new pair has none beside it)."""
    reference = reference_path(path) if reference is None else reference
    up = os.fspath(path)
    companions = [
        (f"{up}{suffix}", None, lambda n, suffix=suffix: f"{up}.{n}{suffix}") for suffix in (".json", ".rec.npz")
    ]  # fmt: skip -- an earlier emulator set's sidecar and record go with it
    backups = write_generation(upload_members(data, path, reference) + companions)
    return Upload(data.mode, len(data.records), os.fspath(path), os.fspath(reference), tuple(backups))


def upload(fw, path="aaact.c", reference=None, points: int | None = None) -> Upload:
    """Upload_Table1(): what was saved to `path` and the reference table to
    `reference` (both atomically, earlier files kept as backups)."""
    return write_upload(capture(fw, points), path, reference)


def parse_upload(text: str, mode: int, name: str = "aaact.c") -> dict[str, np.ndarray]:
    """Named float64 columns of an aaact.c text saved in `mode`."""
    if mode not in SAVE_MODES:
        raise LabFileError(f"{name}: save mode {mode} is unknown ({SAVE_MODE_RANGE})")
    columns = upload_columns(mode)
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != len(columns):
            raise LabFileError(
                f"{name}:{number}: {len(fields)} columns, save mode {mode} has {len(columns)} ({' '.join(columns)})"
            )
        if len(rows) >= OUTPUT_WORDS:
            raise LabFileError(f"{name}:{number}: more records than TF_output holds")
        rows.append([finite_number(field, f"{name}:{number}") for field in fields])
        lines.append(number)
    data = np.array(rows, dtype=np.float64).reshape(len(rows), len(columns))
    with np.errstate(over="ignore"):
        beyond = ~np.isfinite(data.astype(np.float32))  # the DSP saved float32s: a larger value is no record of it
    if beyond.any():
        r, c = np.argwhere(beyond)[0]
        raise LabFileError(f"{name}:{lines[r]}: {columns[c]} = {data[r, c]:g} is beyond float32 (what the DSP saves)")
    return {c: data[:, n] for n, c in enumerate(columns)}


def read_upload(path, mode: int, folder=None) -> dict[str, np.ndarray]:
    what = f"an aaact.c ({OUTPUT_WORDS} records at most)"
    return parse_upload(_read(path, UPLOAD_BYTES, what, folder, lambda t: parse_upload(t, mode, os.fspath(path))),
                        mode, os.fspath(path))  # fmt: skip


def parse_reference(text: str, name: str = "aaaref.c") -> dict[str, np.ndarray]:
    rows = []
    columns = ("t", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2")
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 7:
            raise LabFileError(f"{name}:{number}: {len(fields)} columns, need 7 ({' '.join(columns)})")
        if len(rows) >= PTS:
            raise LabFileError(f"{name}:{number}: more rows than the firmware's tables hold ({PTS})")
        # the table's values are the TF_ tables' C floats (the tenth probe: 1e39 went on to numpy's warnings)
        rows.append([finite_float32(field, f"{name}:{number}") for field in fields])
    if not rows:
        raise LabFileError(f"{name}: no rows (the reference table holds one row per point of the cycle)")
    data = np.array(rows, dtype=np.float64).reshape(len(rows), 7)
    return {c: data[:, n] for n, c in enumerate(columns)}


def read_reference(path, folder=None) -> dict[str, np.ndarray]:
    what = f"an aaaref.c ({PTS} rows at most)"
    return parse_reference(_read(path, REFERENCE_BYTES, what, folder, lambda t: parse_reference(t, os.fspath(path))),
                           os.fspath(path))  # fmt: skip


def _read(path, limit: int = UPLOAD_BYTES, what: str = f"an aaact.c ({OUTPUT_WORDS} records at most)", folder=None,
          parse_rows=None) -> str:  # fmt: skip
    """The text of a lab file: a regular file (in `folder` when given), at
    most `limit` bytes.  Past the bound, `parse_rows` of the whole lines read
    names the row that goes too far, if one does; else the size is named."""
    try:
        return safefile.read_text(path, limit, folder, what)
    except safefile.TooLarge as exc:
        whole = safefile.whole_lines(exc.text)
        if parse_rows is not None and whole.strip():
            parse_rows(whole)
        raise


__all__ = [
    "AddressEntry",
    "Experiment",
    "LabFileError",
    "SAVE_MODES",
    "Upload",
    "load_parameters",
    "parameter_text",
    "parse_addresses",
    "parse_experiment",
    "parse_reference",
    "parse_tra",
    "parse_upload",
    "read_addresses",
    "read_experiment",
    "read_reference",
    "read_tra",
    "read_upload",
    "save_mode_of",
    "tra_text",
    "upload",
    "upload_columns",
    "write_experiment",
    "write_tra",
]
