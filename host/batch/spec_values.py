"""A sweep spec's values by their TOML type, refused in the project's words.

tomllib gives a spec's values as str, int, float, bool, list, dict and
datetime's date, datetime and time.  Each parameter takes some of these
types only (a number, a word, a law's name or flag, fault texts); a value of
another type is refused here, before the parameter table checks its value,
in one line that names the spec, the table and the key, says what the key
takes and what it got (in TOML's terms, never a Python repr):

    s.toml: [base] payload: takes a number, got a date (1979-05-27)
"""

from __future__ import annotations

import datetime as dt
import json

from nsklab.firmware import InputError
from nsklab.host.core.parameters import PARAMETERS, canonical, is_known

NUMBER_KINDS = ("float", "f")
WHOLE_KINDS = ("int", "i", "u")
SHOWN = 40  # characters of a string shown in a refusal


class SweepError(InputError):
    """A sweep spec that cannot be run; the message names the key."""


def kind_of(value) -> str:
    """What a TOML value is, in words: "a list", "a date (1979-05-27)" ..."""
    if isinstance(value, bool):
        return f"a boolean ({'true' if value else 'false'})"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    if isinstance(value, str):
        text = value if len(value) <= SHOWN else value[: SHOWN - 3] + "..."
        return f"a string ({json.dumps(text)})"
    if isinstance(value, list):
        return "a list" if value else "an empty list"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, dt.datetime):  # before date: a datetime is a date too
        return f"a date and time ({value.isoformat()})"
    if isinstance(value, dt.date):
        return f"a date ({value.isoformat()})"
    if isinstance(value, dt.time):
        return f"a time ({value.isoformat()})"
    return "a value of no TOML type"


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _takes(kind: str, in_list: bool) -> tuple:
    """(does a value fit, the words of what fits) for a parameter of `kind`."""
    if kind in NUMBER_KINDS:
        return is_number, "a number"
    if kind in WHOLE_KINDS:
        return is_number, "a whole number"
    if kind == "controller":
        from nsklab.host.core.controllers import CONTROLLERS

        return (lambda v: is_number(v) or isinstance(v, str)), f"a law's name or flag ({', '.join(CONTROLLERS)})"
    if kind == "faults" and not in_list:
        return (lambda v: isinstance(v, str) or (isinstance(v, list) and all(isinstance(t, str) for t in v))), (
            "fault texts (a string, ';' between two, or a list of strings)"
        )
    if kind == "faults":
        return (lambda v: isinstance(v, str)), "fault texts (a string, ';' between two)"
    if kind == "traj":
        return (lambda v: isinstance(v, str)), "sin, circle or a traj.tra file name"
    if kind == "choice":
        return (lambda v: isinstance(v, str)), "a word"
    return (lambda v: True), ""


def check(name: str, value, where: str, in_list: bool = False) -> None:
    """Refuse `value` for parameter `name` (the table's name or an alias) if
    its TOML type is one the parameter never takes; `where` is the spec,
    table and key ("s.toml: [base] payload"); `in_list`: one value of an
    axis's list (faults then takes one string)."""
    if not is_known(name):
        return  # an unknown name: refused where names are checked, in their words
    p = PARAMETERS[canonical(name)]
    fits, words = _takes(p.kind, in_list)
    if p.kind == "choice":
        words = f"one of {', '.join(p.choices)}"
    if not fits(value):
        raise SweepError(f"{where}: takes {words}, got {kind_of(value)}")


def check_extra(key: str, value, where: str) -> None:
    """The [base] keys that are no parameter: set (a table), stages (a list
    of strings), friction_params and plant_friction (file names)."""
    if key == "set":
        fits, words = isinstance(value, dict), "a table of NAME = VALUE (rpl run --set's)"
    elif key == "stages":
        fits = isinstance(value, list) and all(isinstance(v, str) for v in value)
        words = 'a list of declarations, e.g. ["ResolverOffset(link=1, counts=9)"]'
        if isinstance(value, list) and not fits:
            value = next(v for v in value if not isinstance(v, str))
            words = "declarations, each a string"
    else:
        fits, words = isinstance(value, str), "a file name (in --workdir)"
    if not fits:
        raise SweepError(f"{where} {key}: takes {words}, got {kind_of(value)}")


def check_numbers(values: list, where: str, what: str) -> None:
    """Each of `values` a number (a scale's factors, a draw's bounds)."""
    for v in values:
        if not is_number(v):
            raise SweepError(f"{where}: {what}, got {kind_of(v)}")


def axis_label(name: str) -> str:
    """An axis as the spec writes its key (a linked axis in quotes)."""
    return json.dumps(name) if " " in name else name
