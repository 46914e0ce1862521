"""The report of a comparison: every column's largest distance and the first
divergence, with the firmware state of the ticks before it.

Shared by `rpl replay` (a log against its replay), `rpl replay --diff` and
`rpl diff A B` (two logs or two records).  ``--json`` prints
:meth:`DiffReport.as_json`:

    {"first": {"tick", "record", "column", "stage", "time", "logged", "replayed",
               "logged_hex", "replayed_hex", "ulp"} or null,
     "columns": {NAME: {"max_ulp", "max_abs", "judged", "class", "differing"}},
     "before": [{"tick", NAME: value, ...}, ...], "notes": [...]}

`stage` says where in the tick the difference first appears, in the tick's
own order: ``host input`` (a write or table load before the tick),
``sensor stage`` (the resolver counts the firmware got), ``firmware
variable`` (the state control() left), ``output`` (u1, u2 and what the
actuator stage passed on), then ``saved record`` and ``aaact.c text``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import TS
from nsklab.host.analysis.precision import hex_bits, ulp_distance

STAGES = ("initial state", "host input", "sensor stage", "firmware variable", "output", "saved record", "aaact.c text")

STATE_COLUMNS = ("i", "k", "pos1", "pos2", "err1", "err2", "dq1", "dq2", "tau1", "tau2", "u1", "u2",
                 "VF_controlflag")  # fmt: skip
"""The firmware variables of the --before table (the save mode's own are added)."""


def exact_text(value) -> str:
    """A value as text that reads back to the same float32 (%.9g), or an int."""
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    v = float(value)
    return "%.9g" % float(np.float32(v)) if np.isfinite(v) else str(v)  # noqa: UP031


@dataclass
class ColumnStats:
    """One column's comparison: its class (precision.py), whether it was
    judged, the largest distance over the judged records (ULP of the float32
    values, and the absolute difference in the column's unit), and how many
    records differ."""

    judged: bool
    cls: str
    max_ulp: int = 0
    max_abs: float = 0.0
    differing: int = 0
    why: str = ""

    def as_json(self) -> dict:
        out = {"max_ulp": int(self.max_ulp), "max_abs": float(self.max_abs), "judged": self.judged,
               "class": self.cls, "differing": int(self.differing)}  # fmt: skip
        if self.why:
            out["why"] = self.why
        return out


@dataclass
class First:
    """The first divergence."""

    tick: int
    record: int | None
    column: str
    stage: str
    logged: str
    replayed: str
    logged_value: float
    replayed_value: float
    time: float | None = None

    @property
    def ulp(self) -> int:
        return int(ulp_distance(self.logged_value, self.replayed_value))

    def as_json(self) -> dict:
        return {
            "tick": self.tick,
            "record": self.record,
            "column": self.column,
            "stage": self.stage,
            "time": self.time,
            "logged": self.logged,
            "replayed": self.replayed,
            "logged_hex": hex_bits(self.logged_value),
            "replayed_hex": hex_bits(self.replayed_value),
            "ulp": self.ulp,
        }

    def text(self, names=("logged", "replayed")) -> list[str]:
        where = f"tick {self.tick}"
        if self.record is not None:
            where += f", record {self.record}"
        if self.time is not None:
            where += f", t = {self.time:g} s"
        return [
            f"first divergence: {where}, column {self.column} ({self.stage})",
            f"  {names[0]:>8}: {self.logged:<16} {hex_bits(self.logged_value)}",
            f"  {names[1]:>8}: {self.replayed:<16} {hex_bits(self.replayed_value)}",
            f"  distance: {self.ulp} ULP (float32), {abs(self.logged_value - self.replayed_value):.6g} absolute"
            if not (math.isnan(self.logged_value) or math.isnan(self.replayed_value)) else
            "  distance: none to measure (one side has no value here)",
        ]  # fmt: skip


@dataclass
class DiffReport:
    first: First | None
    columns: dict = field(default_factory=dict)  # name -> ColumnStats
    before: list = field(default_factory=list)  # rows (dicts) of firmware state, the last the divergent tick's
    notes: list = field(default_factory=list)
    mixed: bool = False  # a file of a set is not the one its sidecar hashed: a finding, as a difference is

    @property
    def differs(self) -> bool:
        return self.first is not None or self.mixed

    def as_json(self) -> dict:
        return {
            "first": None if self.first is None else self.first.as_json(),
            "columns": {n: c.as_json() for n, c in self.columns.items()},
            "before": [{k: _json_value(v) for k, v in row.items()} for row in self.before],
            "notes": list(self.notes),
            "mixed": self.mixed,
        }

    def json_text(self) -> str:
        return json.dumps(self.as_json(), indent=2)

    def text(self, title: str, names=("logged", "replayed")) -> str:
        lines = [title]
        if self.mixed:
            lines.append("MIXED SET OR EDITED FILE: a file is not the one its sidecar was written with (see the note)")
        if self.first is None:
            lines.append("no divergence: every judged column agrees")
        else:
            lines += self.first.text(names)
        for name, c in self.columns.items():
            if not c.judged:
                lines.append(f"  {name}: not judged ({c.why})" if c.why else f"  {name}: not judged")
                continue
            verdict = f"{c.differing} records differ" if c.differing else "agrees"
            lines.append(f"  {name} [{c.cls}]: {verdict}; largest distance {c.max_ulp} ULP, {c.max_abs:.6g} absolute")
        if self.before:
            ticks = len(self.before) - 1
            lines.append(f"firmware state of the {ticks} ticks before it (replayed; > the divergent tick):")
            lines += state_table(self.before)
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _json_value(v):
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return float(v)
    return v


def state_table(rows: list[dict]) -> list[str]:
    """Rows of firmware state as an aligned text table (%.9g floats)."""
    if not rows:
        return []
    names = list(rows[0])
    cells = [[_cell(row.get(n)) for n in names] for row in rows]
    widths = [max(len(n), *(len(c[i]) for c in cells)) for i, n in enumerate(names)]
    out = ["    " + " ".join(n.rjust(w) for n, w in zip(names, widths))]
    for r, c in enumerate(cells):
        mark = "  > " if r == len(cells) - 1 else "    "
        out.append(mark + " ".join(x.rjust(w) for x, w in zip(c, widths)))
    return out


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    return exact_text(v)


def capture_state(fw, names) -> dict:
    return {n: fw[n] for n in names}


def column_stats(logged: np.ndarray, replayed: np.ndarray, judged: np.ndarray, cls: str,
                 differs: np.ndarray | None = None) -> ColumnStats:  # fmt: skip
    """A column's stats over the `judged` records; `differs` marks the
    records that differ at the column's precision (by default: other bits)."""
    a32, b32 = np.asarray(logged, np.float32), np.asarray(replayed, np.float32)
    if differs is None:
        differs = a32.view(np.uint32) != b32.view(np.uint32)
    differs = differs & judged
    if not judged.any():
        return ColumnStats(True, cls)
    ulp = ulp_distance(a32[judged], b32[judged])
    with np.errstate(invalid="ignore"):
        delta = np.abs(np.asarray(logged, float)[judged] - np.asarray(replayed, float)[judged])
    finite = delta[np.isfinite(delta)]
    return ColumnStats(True, cls, int(ulp.max()), float(finite.max()) if len(finite) else float("nan"),
                       int(differs.sum()))  # fmt: skip


def record_time(record: int) -> float:
    """li*Ts of record li, as Upload_Table1() prints it."""
    return float(np.float32(record)) * TS
