"""The controllers by name and flag, and the lab PC's key codes (Rpl.c).

servo.c picks its control law by VF_controlflag; the lab PC's F-keys wrote
that flag ($command - 58), F12 the save trigger, and three Windows keys the
stop modes.  One table here serves the shell, `rpl run`, the report and the
experiment spec.
"""

from __future__ import annotations

from nsklab.firmware import InputError

CONTROLLERS = {"PD": 10, "CT": 3, "AC": 4, "ACS": 1, "ACD": 2, "CTL": 8}
"""Names accepted on the command line -> VF_controlflag (CTL: CT + LuGre)."""

FLAG_NAMES = {10: "PD", 3: "CT", 4: "AC", 1: "ACS", 2: "ACD", 8: "CT+LuGre", 7: "home", 100: "inactive",
              98: "stay", 97: "zero", 99: "reset", 0: "no controller"}  # fmt: skip
"""VF_controlflag -> what servo.c does with it."""

# the seed's $command codes
KEY_F1, KEY_F10, KEY_F12 = 59, 68, 88
KEY_INACTIVE, KEY_STAY, KEY_ZERO = 91, 92, 93


def controller_flag(name, raw: bool = True) -> int:
    """PD, CT, AC, ACS, ACD, CTL or a seed number -> controlflag.  With
    `raw` False a number must be a control law's flag (a flag servo.c has no
    law for puts out zero torque: refused, unless asked for raw)."""
    text = str(name).upper()
    if text in CONTROLLERS:
        return CONTROLLERS[text]
    try:
        number = float(name)
    except ValueError:
        raise InputError(f"unknown controller {name!r}: use PD, CT, AC, ACS, ACD, CTL or a number") from None
    if number != number or abs(number) == float("inf") or number != int(number):
        raise InputError(f"controller number must be a whole number, got {name!r}")
    if not raw and int(number) not in CONTROLLERS.values():
        laws = ", ".join(f"{n} ({f})" for n, f in CONTROLLERS.items())
        raise InputError(f"controller {name!r} is no control law of the firmware ({laws}); --raw writes it "
                         "to VF_controlflag as the DSP would take it")  # fmt: skip
    return int(number)


def flag_name(flag: float) -> str:
    """A readable name of a controlflag value (NaN included)."""
    if flag != flag:
        return "NaN"
    if flag == int(flag) and int(flag) in FLAG_NAMES:
        return FLAG_NAMES[int(flag)]
    return f"{flag:g}"
