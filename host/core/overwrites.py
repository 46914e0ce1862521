"""A firmware setting the run itself writes over is refused, not lost.

`rpl run --set VF_controlflag=42` or a sweep's `set = {VI_PTS = 100}` is
queued with the settings; the run's own inputs at the same tick (the
controller of the saved cycles, the trajectory's VI_PTS) would then replace
it without a word.  The experiment's timeline says so before anything runs.
"""

from __future__ import annotations

from nsklab.firmware import InputError

OPTION_OF = {"VF_controlflag": "controller (rpl run --controller; --raw for a flag no law has)",
             "VI_PTS": "points (rpl run --points, with a traj.tra file)", "VF_csaveflag": "save (rpl run --save)",
             "VF_csaveflag1": "save (rpl run --save)"}  # fmt: skip


def check_not_overwritten(timeline, settings, where: str = "") -> None:
    """InputError when a (name, value) of `settings` is written over by a
    later input of `timeline` at the same tick; `where` prefixes the message
    (``--set `` or ``spec.toml: set ``)."""
    entries = list(timeline.entries)
    for name, value in settings:
        at = next((i for i, (_, w) in enumerate(entries) if getattr(w, "name", None) == name
                   and getattr(w, "value", None) == value), None)  # fmt: skip
        if at is None:
            continue
        tick = entries[at][0]
        later = [w for t, w in entries[at + 1 :] if t == tick and getattr(w, "name", None) == name]
        if later:
            hint = OPTION_OF.get(name, "the parameter that sets it (rpl run --list-parameters)")
            raise InputError(f"{where}{name}={value:g}: the run writes {name} = {later[-1].value:g} itself at tick "
                             f"{tick}, after it: the setting would be lost; give it as {hint}")  # fmt: skip
