"""The precision each logged column is judged at, and the distances a
replay reports.

A column is judged at the precision it was written with, never at an
absolute constant:

  exact     the text is a whole number (D/A counts u1, u2; the time li*Ts,
            which the writer prints from the record index): the same number;
  text      a float32 printed with C's ``%g`` (six significant digits): the
            replayed float32, printed the same way (traj.cformat.g), gives
            the same text -- one unit in the sixth digit is a difference;
  0 ULP     a float32 of the emulator's record: the replayed bits are the
            recorded bits.

:data:`TOLERANCE_TABLE` gives the class of every column of every save mode,
for the two kinds of log; the README's replay section renders it
(:func:`tolerance_markdown`, tested to agree).
"""

from __future__ import annotations

import numpy as np

from nsklab.firmware import SAVE_LAYOUTS

EXACT, TEXT, BITS, NOT_JUDGED = "exact", "text", "0 ULP", "not judged"

ESTIMATES = ("VF_z01/t2c_1", "VF_z02/t2c_2", "VF_z01", "VF_z02", "VF_z11", "VF_z12", "VF_beta01", "VF_beta02",
             "VF_beta11", "VF_beta12", "VF_beta31", "VF_beta32", "VF_p1", "VF_p2", "VF_p3", "VF_f1", "VF_f2",
             "VF_g1", "VF_g2")  # fmt: skip
"""The adaptive estimates and observer states: they integrate the error, so
they follow from the log only once their value when saving began is known."""

ERROR_MODES = (0, 5, 6)
"""The save modes that log err1, err2: the only lab logs whose positions can be rebuilt."""


def upload_columns(mode: int) -> tuple[str, ...]:
    """aaact.c's columns in save mode `mode`, time first (mode 0 prints z0 / t2c)."""
    names = list(SAVE_LAYOUTS[mode])
    if mode == 0:
        names[6], names[7] = "VF_z01/t2c_1", "VF_z02/t2c_2"
    return ("t", *names)


def record_class(column: str) -> str:
    """The class of a column in an emulator log (aaact.c with its record):
    the float32 record bit for bit, the time exact."""
    return EXACT if column == "t" else BITS


def lab_class(mode: int, column: str) -> tuple[str, str]:
    """(class, condition) of a column of a lab log (`rpl replay --lab`)."""
    if column == "t":
        return EXACT, "li*Ts of the record index"
    if mode not in ERROR_MODES:
        return NOT_JUDGED, "no err1, err2 in the log: the positions cannot be rebuilt"
    if column in ("err1", "err2"):
        return TEXT, "every record"
    if column in ("dq1", "dq2"):
        return TEXT, "from record 1 (record 0's gives the count before it)"
    if column in ("u1", "u2"):
        return EXACT, "where the controller's state is known (see the torque rule)"
    if column in ESTIMATES:
        return TEXT, "where their value when saving began is known"
    return TEXT, "every record"


def _table() -> list[tuple[str, str, str, str]]:
    """Columns with the same classes in the same save modes share a row; the
    save modes that cannot be re-run from a lab log share one."""
    groups: dict[tuple, list[str]] = {}
    modes_of: dict[str, list[int]] = {}
    for mode in SAVE_LAYOUTS:
        for column in upload_columns(mode):
            if lab_class(mode, column)[0] != NOT_JUDGED:
                modes_of.setdefault(column, []).append(mode)
    for column, modes in modes_of.items():
        cls, condition = lab_class(modes[0], column)
        groups.setdefault((record_class(column), f"{cls}: {condition}", tuple(modes)), []).append(column)
    rows = [(" ".join(cols), _modes_text(list(modes)), rec, lab) for (rec, lab, modes), cols in groups.items()]
    other = [m for m in SAVE_LAYOUTS if m not in ERROR_MODES]
    cls, condition = lab_class(other[0], upload_columns(other[0])[1])
    rows.append(("every other column", _modes_text(other), BITS, f"{cls}: {condition}"))
    return rows


def _modes_text(modes: list[int]) -> str:
    """1, 3, 5, 8-18"""
    parts, start = [], None
    for n, m in enumerate(modes):
        if start is None:
            start = m
        if n + 1 == len(modes) or modes[n + 1] != m + 1:
            parts.append(f"{start}" if start == m else f"{start}-{m}")
            start = None
    return ", ".join(parts)


TOLERANCE_TABLE = _table()
"""(column, save modes, class in an emulator log, class in a lab log) for
every column of every save mode."""


def tolerance_markdown() -> str:
    """:data:`TOLERANCE_TABLE` as the README's table."""
    lines = ["| column | save modes | emulator log (record) | lab log (`--lab`) |", "|---|---|---|---|"]
    lines += [f"| {_code(c)} | {m} | {r} | {lab} |" for c, m, r, lab in TOLERANCE_TABLE]
    return "\n".join(lines) + "\n"


def _code(columns: str) -> str:
    return columns if columns.startswith("every") else " ".join(f"`{c}`" for c in columns.split())


# -- distances ----------------------------------------------------------------------------------


def ordered_bits(values) -> np.ndarray:
    """float32 values as int64 on one line: adjacent floats differ by 1, and
    -0 and +0 are the same point."""
    bits = np.asarray(values, dtype=np.float32).view(np.int32).astype(np.int64)
    return np.where(bits < 0, -(bits & 0x7FFFFFFF), bits)


def ulp_distance(a, b) -> np.ndarray:
    """How many float32 steps apart a and b are (int64; NaN counts as far)."""
    a32, b32 = np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32)
    distance = np.abs(ordered_bits(a32) - ordered_bits(b32))
    both_nan = np.isnan(a32) & np.isnan(b32)
    one_nan = np.isnan(a32) ^ np.isnan(b32)
    return np.where(both_nan, 0, np.where(one_nan, np.int64(1) << 32, distance))


def hex_bits(value) -> str:
    """The float32 bit pattern of `value`, ``0x3a011d3c``."""
    return f"0x{int(np.float32(value).view(np.uint32)):08x}"
