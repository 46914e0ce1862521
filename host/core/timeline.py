"""An experiment as a timeline: the ordered host inputs ``(tick, input)`` and
its named windows.

:func:`compile_spec` turns an ExperimentSpec into one; a record's inputs are
one (nsklab.host.core.recording.InputSchedule); a script of a keyboard
session is one a person wrote.  The engine applies the inputs of tick n
before tick n runs (between ticks, never inside one).

The headless experiment's timeline (the seed's RPL procedures, as `rpl run`
runs them):

  set-up   tick 0: VF_controlflag 99 (every adaptive variable to its default);
           tick 1: set_current_ref() -- ref = pos, what the DSP saw (Rpl.c);
           then each gain as read_parameter() writes it, 0.1 s apart
           (Section 5.2's, or the working folder's addresss.c); then the
           spec's firmware settings (--set)
  warm-up  the tables, VI_PTS, VF_CYCNUM, the controller, iSave -1 (nothing
           saved), Host_Trigger 1: `warmup` cycles tracked unsaved
  saved    iSave and VF_csaveflag the save mode, k = 0: `cycles` cycles
           tracked and saved; a payload step counts from this window's start
  hold     set_current_ref(), Host_Trigger 0, VF_controlflag 10 (PID): the
           arm held where the DSP sees it, `hold` s
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import TS
from nsklab.host.core.recording import HostInput

PARAMETER_TICKS = int(round(0.1 / TS))
"""read_parameter()'s zWait_for(0.1) between two values, in ticks."""

WINDOWS = ("set-up", "warm-up", "saved", "hold")


@dataclass(frozen=True)
class PlantInput:
    """A change of the plant between ticks: `name` "payload", `value` kg."""

    name: str
    value: float


@dataclass
class Timeline:
    """`entries`: (tick, HostInput | PlantInput) in the order applied;
    `windows`: name -> [start, end) ticks; `ticks`: how many ticks run."""

    entries: list[tuple[int, HostInput | PlantInput]]
    windows: dict[str, tuple[int, int]]
    ticks: int
    notes: dict = field(default_factory=dict)

    def by_tick(self) -> dict[int, list[tuple[int, HostInput | PlantInput]]]:
        """{tick: [(entry index, input), ...]}."""
        out: dict = {}
        for i, (tick, what) in enumerate(self.entries):
            out.setdefault(tick, []).append((i, what))
        return out

    def shape(self) -> tuple:
        """What must agree for timelines to run in one batch: the ticks, the
        windows, and each entry's tick and target (values may differ)."""
        return (self.ticks, tuple(self.windows.items()), tuple((t, _target(w)) for t, w in self.entries))

    def window_of(self, tick: int) -> str:
        for name, (a, b) in self.windows.items():
            if a <= tick < b:
                return name
        return "after"

    def rows(self) -> list[list]:
        """[tick, window, input] of every entry (`rpl run --dry-run --json`)."""
        return [[tick, self.window_of(tick), _describe(what)] for tick, what in self.entries]

    def text(self) -> str:
        """`rpl run --dry-run`: every input with its tick, time and window."""
        lines = [f"{'tick':>8} {'t [s]':>9}  {'window':<8} input"]
        starts = {a: name for name, (a, b) in self.windows.items()}
        shown = set()
        for tick, what in self.entries:
            for a in sorted(x for x in starts if x <= tick and x not in shown):
                shown.add(a)
                lines.append(f"{a:>8} {a * TS:>9.3f}  {starts[a]:<8} -- {starts[a]} window starts "
                             f"({self.windows[starts[a]][1] - a} ticks)")  # fmt: skip
            lines.append(f"{tick:>8} {tick * TS:>9.3f}  {self.window_of(tick):<8} {_describe(what)}")
        for a in sorted(x for x in starts if x not in shown):
            lines.append(f"{a:>8} {a * TS:>9.3f}  {starts[a]:<8} -- {starts[a]} window starts "
                         f"({self.windows[starts[a]][1] - a} ticks)")  # fmt: skip
        lines.append(f"{self.ticks:>8} {self.ticks * TS:>9.3f}  end      -- {self.ticks} ticks in all")
        return "\n".join(lines)


def _target(what) -> str:
    if isinstance(what, PlantInput):
        return f"plant.{what.name}"
    if what.rows is not None:
        return "tables"
    return what.name if what.copy_from is None else f"{what.name}<-{what.copy_from}"


def _describe(what) -> str:
    if isinstance(what, PlantInput):
        return f"plant {what.name} = {what.value:g} kg"
    if what.rows is not None:
        return f"load tables TF_q1 ... TF_ddq2: {len(what.rows)} rows"
    if what.copy_from is not None:
        return f"{what.name} = {what.copy_from} (the value the DSP has then)"
    return f"{what.name} = {what.value:g}"


def payload_tick(saved_start: int, seconds: float) -> int:
    """The first tick at or after `seconds` [s] into the saved window."""
    return saved_start + max(0, math.ceil(seconds / TS - 1e-9))


def compile_spec(spec, rows: np.ndarray, points: int, gains) -> Timeline:
    """The timeline of `spec` (an ExperimentSpec) with its trajectory `rows`
    ((m, 6) float32), `points` a cycle (VI_PTS) and `gains` ((name, value)
    pairs read_parameter() writes)."""
    entries: list = []

    def put(tick, name, value):
        entries.append((tick, HostInput.write(name, value)))

    put(0, "VF_controlflag", 99.0)
    t = 1
    entries.append((t, HostInput.copy("ref1", "pos1")))
    entries.append((t, HostInput.copy("ref2", "pos2")))
    for name, value in gains:
        put(t, name, value)
        t += PARAMETER_TICKS
    for name, value in spec.firmware_settings():
        put(t, name, value)
    warm = t
    entries.append((warm, HostInput.tables(rows)))
    put(warm, "VI_PTS", points)
    put(warm, "VF_CYCNUM", float(spec.cycles + spec.warmup_cycles))
    put(warm, "VF_controlflag", float(spec.controller_flag))
    put(warm, "iSave", -1)  # nothing saved during the warm-up cycles
    put(warm, "VF_csaveflag", -1.0)
    put(warm, "Host_Trigger", 1.0)
    saved = warm + spec.warmup_cycles * points
    put(saved, "iSave", int(spec.save_mode))  # save from this tick (a cycle start) on
    put(saved, "VF_csaveflag", float(spec.save_mode))
    put(saved, "k", 0)
    hold = saved + spec.cycles * points
    if spec.payload_at is not None:
        at = payload_tick(saved, spec.payload_at)
        if at >= hold:  # a step that never comes is refused, not ignored
            from nsklab.firmware import InputError

            raise InputError(f"payload_at {spec.payload_at:g} s is after the saved cycles end "
                             f"({(hold - saved) * TS:g} s): it would never step in")  # fmt: skip
        entries.append((at, PlantInput("payload", float(spec.payload))))
    entries.append((hold, HostInput.copy("ref1", "pos1")))
    entries.append((hold, HostInput.copy("ref2", "pos2")))
    put(hold, "Host_Trigger", 0.0)
    put(hold, "VF_controlflag", 10.0)
    end = hold + max(1, int(round(spec.hold / TS)))
    entries.sort(key=lambda e: e[0])  # stable: the order within a tick is kept
    windows = {"set-up": (0, warm), "warm-up": (warm, saved), "saved": (saved, hold), "hold": (hold, end)}
    return Timeline(entries, windows, end, {"points": points})


__all__ = ["PARAMETER_TICKS", "PlantInput", "Timeline", "WINDOWS", "compile_spec", "payload_tick"]
