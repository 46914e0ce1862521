"""The controllers by name and flag, and the lab PC's key codes (Rpl.c).

servo.c picks its control law by VF_controlflag; the lab PC's F-keys wrote
that flag ($command - 58), F12 the save trigger, and three Windows keys the
stop modes.  The laws come from the firmware's own table
(firmware/laws/law_table.c, read as nsklab.firmware.LAWS); the shell, `rpl
run`, the report and the experiment spec read them here.
"""

from __future__ import annotations

from nsklab.firmware import LAWS, InputError

SHOWN_AS = {"CTL": "CT+LuGre"}
"""How a few laws are printed (the thesis's name) where the command line's name is short."""

CONTROLLERS = {law.name: law.flag for law in LAWS}
"""Names accepted on the command line -> VF_controlflag, in the firmware table's order."""

FLAG_NAMES = {law.flag: SHOWN_AS.get(law.name, law.name) for law in LAWS} | {
    7: "home", 100: "inactive", 98: "stay", 97: "zero", 99: "reset", 0: "no controller"}  # fmt: skip
"""VF_controlflag -> what servo.c does with it."""

KEYS = {law.key: law.name for law in LAWS}
"""The lab PC's F-key of each law (F<flag>) -> its name."""


def controller_list() -> str:
    """`rpl run --list-controllers`: one line per law of the firmware's table."""
    rows = [f"{'name':<5} {'flag':>4}  {'key':<4} {'seed':<4}  title"]
    for law in LAWS:
        rows.append(f"{law.name:<5} {law.flag:>4}  {law.key:<4} {'yes' if law.from_seed else 'no':<4}  {law.title}")
    return "\n".join(rows) + "\n"


def _names() -> str:
    return ", ".join(CONTROLLERS)


# the seed's $command codes
KEY_F1, KEY_F10, KEY_F12 = 59, 68, 88
KEY_INACTIVE, KEY_STAY, KEY_ZERO = 91, 92, 93


def controller_flag(name, raw: bool = True) -> int:
    """A law's name (PD, CT, AC, ACS, ACD, CTL, ...) or a seed number ->
    controlflag.  With `raw` False a number must be a control law's flag (a
    flag servo.c has no law for puts out zero torque: refused, unless asked
    for raw)."""
    text = str(name).upper()
    if text in CONTROLLERS:
        return CONTROLLERS[text]
    from nsklab.traj.cformat import UNDERFLOW, c_number, underflows

    # a number in C's decimal form only, as the lab PC's C read it (the seventh probe: '５', '٥' and '1_0' were
    # Python's float() of them: ACD6, ACD6 and PD); a TOML number as it is
    number = c_number(name) if isinstance(name, str) else None if isinstance(name, bool) else float(name)
    if number is None:
        raise InputError(f"unknown controller {name!r}: use {_names()} or a number (C's decimal form)")
    if isinstance(name, str) and underflows(name.strip(), number):  # the twelfth probe: 1e-400 ran as flag 0
        raise InputError(f"controller number {name} {UNDERFLOW}")
    if number != number or abs(number) == float("inf") or number != int(number):
        raise InputError(f"controller number must be a whole number, got {name!r}")
    if abs(number) >= 2**24:  # VF_controlflag is a float32: beyond 2^24 the flag is not the number given
        raise InputError(f"controller number {name!r} is beyond 2^24: VF_controlflag (a float32) cannot hold it")
    if not raw and int(number) not in CONTROLLERS.values():
        laws = ", ".join(f"{n} ({f})" for n, f in CONTROLLERS.items())
        raise InputError(f"controller {name!r} is no control law of the firmware ({laws}); rpl run --raw writes it "
                         "to VF_controlflag as the DSP would take it")  # fmt: skip
    return int(number)


def flag_name(flag: float) -> str:
    """A readable name of a controlflag value (NaN included)."""
    if flag != flag:
        return "NaN"
    if flag == int(flag) and int(flag) in FLAG_NAMES:
        return FLAG_NAMES[int(flag)]
    return f"{flag:g}"
