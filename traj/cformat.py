"""C's text conversions as the lab PC did them: printf's ``%g`` and
scanf's ``%g`` / ``%f`` into a 32-bit float.

Python's ``'%g' % x`` follows C99 exactly (6 significant digits, trailing
zeros stripped, two-digit exponents, ``-0``, ``inf``, ``nan``).  scanf into a
``float`` rounds the decimal text once, straight to float32; going through a
double first can round twice, so :func:`parse_float32` corrects the rare
double-rounding ties exactly.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np

_C_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_C_NONFINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
_C_PREFIX = re.compile(r"[ \t\n\v\f\r]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def c_number(text: str) -> float | None:
    """The double that C's atof() / sscanf("%f") reads from the whole token
    `text`, or None when C would not read all of it as one number.

    C's decimal form only: ASCII digits, an optional sign, point and
    exponent (``2040``, ``-.5``, ``1e-3``, ``3.``).  Python's float() also
    takes ``1_000``, Arabic-Indic ``\u0663``, fullwidth ``\uff15`` and
    surrounding blanks; to C those are not numbers (atof reads 1, 0, 0).
    ``inf`` and ``nan`` (C99's strtod) come back as such, for the caller's
    finiteness check to name; hexadecimal floats (C99 only, not the lab
    PC's C) are not numbers."""
    if _C_DECIMAL.fullmatch(text) or _C_NONFINITE.fullmatch(text):
        return float(text)
    return None


def underflows(text: str, value: float) -> bool:
    """Whether the decimal `text` names a nonzero number that its double
    `value` holds as 0 (``1e-400``: below a double's smallest, 4.9e-324)."""
    return value == 0.0 and re.search(r"[1-9]", re.split(r"[eE]", text, maxsplit=1)[0]) is not None


UNDERFLOW = "is below a double's smallest (4.9e-324) and would be read as 0; give 0 or a larger value"
"""The refusal of a number that underflows (underflows()): the tenth probe's 1e-400, taken as 0 unsaid where 1e-46,
below a float32's smallest, was refused."""


class Underflow(Exception):
    """A TOML float that underflows (toml_float); its text is the message's start."""


def toml_float(text: str) -> float:
    """tomllib's parse_float for the emulator's TOML (sweep specs, fault
    plans): the float of `text`, or Underflow for one a double holds as 0
    (tomllib itself gives 0.0 for 1e-400, unsaid)."""
    value = float(text)
    if underflows(text.replace("_", ""), value):
        raise Underflow(f"{text} {UNDERFLOW}")
    return value


C_FORM = "C's decimal form, e.g. 2040 or 1e-3"
"""How a refusal of a typed number says what a number is (shell, scripts, faults, the command line)."""


def finite_c_number(text: str, what: str, error=ValueError) -> float:
    """c_number(text), finite, or `error` (the caller's InputError kind)
    naming `what`: the one rule for a number a person types in the shell, a
    script or a fault (a lab file's reader names its file and line instead)."""
    value = c_number(text)
    if value is None:
        raise error(f"{what} must be a number, got {text!r} ({C_FORM})")
    if not math.isfinite(value):
        raise error(f"{what} must be finite, got {text!r}")
    if underflows(text, value):
        raise error(f"{what}: {text} {UNDERFLOW}")
    return value


def c_prefix(text: str) -> float:
    """What atof() makes of `text`: the number its longest decimal prefix
    spells (after C's blanks), 0 when there is none."""
    match = _C_PREFIX.match(text)
    return float(match.group(0)) if match else 0.0


def g(x) -> str:
    """printf("%g", x) of a C float or double (floats are promoted first)."""
    return "%g" % float(x)  # noqa: UP031 -- the printf spec, on purpose


def _exact_float32(text: str) -> np.float32:
    """The float32 nearest to the decimal `text` (ties to even), exactly."""
    value = Fraction(text)
    f = np.float32(float(value))
    if not np.isfinite(f):
        return f
    below = np.nextafter(f, np.float32(-np.inf))
    above = np.nextafter(f, np.float32(np.inf))
    best = f
    for candidate in (below, above):
        d_best, d_cand = abs(Fraction(float(best)) - value), abs(Fraction(float(candidate)) - value)
        if d_cand < d_best or (d_cand == d_best and int(candidate.view(np.uint32)) % 2 == 0):
            best = candidate
    return np.float32(best)


def parse_float32(texts) -> np.ndarray:
    """scanf("%g") into float of each decimal string: float32, rounded once."""
    doubles = np.array([float(t) for t in texts], dtype=np.float64)
    singles = doubles.astype(np.float32)
    # double rounding can only bite when the double lands on a float32 midpoint
    with np.errstate(over="ignore"):  # the neighbours of FLT_MAX are inf
        lower = np.nextafter(singles, np.float32(-np.inf)).astype(np.float64)
        upper = np.nextafter(singles, np.float32(np.inf)).astype(np.float64)
    s64 = singles.astype(np.float64)
    suspect = np.isfinite(doubles) & ((doubles == (s64 + lower) / 2) | (doubles == (s64 + upper) / 2))
    for index in np.nonzero(suspect)[0]:
        singles[index] = _exact_float32(texts[index])
    return singles
