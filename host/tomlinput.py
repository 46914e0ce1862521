"""A person's TOML (sweep specs, fault plans), parsed with bounds tomllib lacks.

The text is already bounded in bytes (1 MiB at most); what it may still hold
that tomllib answers badly: nesting a thousand deep (RecursionError), a
dotted key of thousands of parts (tomllib's work grows with the square of
their number: the tenth probe's 100 000-part key ran for minutes), a number
of thousands of digits (int()'s ValueError), and a float a double holds as 0
(``1e-400``: taken as 0, unsaid).  Each is one line naming the file.
"""

from __future__ import annotations

import re
import tomllib

from nsklab.traj.cformat import Underflow, toml_float

MAX_KEY_PARTS = 64  # parts of one dotted key (a.b.c = ...): a spec or a plan needs three at most
_KEY_PART = r"(?:[A-Za-z0-9_-]+|\"[^\"\n]*\"|'[^'\n]*')"
_LONG_DOTTED_KEY = re.compile(rf"(?:{_KEY_PART}[ \t]*\.[ \t]*){{{MAX_KEY_PARTS},}}")


def loads(text: str, path, what: str, error) -> dict:
    """The TOML `text` of the file `path` (`what`: "spec", "fault plan"), or
    `error` (the caller's refusal kind) naming the file and the reason."""
    if _LONG_DOTTED_KEY.search(text):
        raise error(f"{path}: not a TOML {what} (a dotted key of more than {MAX_KEY_PARTS} parts)")
    try:
        return tomllib.loads(text, parse_float=toml_float)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not a TOML {what} ({' '.join(str(exc).split())})") from None
    except RecursionError:
        raise error(f"{path}: not a TOML {what} (nested too deep)") from None
    except Underflow as exc:
        raise error(f"{path}: {exc}") from None
    except ValueError:  # tomllib's int() of a number of thousands of digits
        raise error(f"{path}: not a TOML {what} (a number of more than 4300 digits)") from None
