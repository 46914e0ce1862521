"""A person's TOML (sweep specs, fault plans), parsed with bounds tomllib lacks.

The text is already bounded in bytes (1 MiB at most); what it may still hold
that tomllib answers badly: nesting a thousand deep (RecursionError), keys of
many dotted parts (tomllib's work grows with the square of a key's path: the
tenth probe's 100 000-part key ran for minutes, the eleventh's 7 000 keys of
126-part paths 35 s), a number of thousands of digits (int()'s ValueError),
and a float a double holds as 0 (``1e-400``: taken as 0, unsaid).  Each is
one line naming the file.  A key's path is measured by a scan of the text,
linear in its length (the eleventh probe: the tenth's regular expression
backtracked for hours on a long comment), before tomllib sees it.
"""

from __future__ import annotations

import re
import tomllib

from nsklab.traj.cformat import Underflow, toml_float
from nsklab.traj.safefile import past_byte_order_mark

MAX_KEY_PARTS = 8
"""Parts of a key's path, its table's header included ([base] plant.lugre.link1.beta2 is 5)."""

_SPECIAL = re.compile(r"[#\"'\n.=\[\]{},]")
_BASIC_END = re.compile(r"\\.|[\"\n]", re.S)  # a basic string ends at its quote (or, unclosed, at the line's end)
_MULTILINE_BASIC_END = re.compile(r'\\.|"""', re.S)


def _after_string(text: str, i: int) -> int:
    """The index just past the string that starts at text[i] (a quote)."""
    if text.startswith('"""', i):
        for m in _MULTILINE_BASIC_END.finditer(text, i + 3):
            if m.group() == '"""':
                return m.end()
        return len(text)
    if text.startswith("'''", i):
        end = text.find("'''", i + 3)
        return len(text) if end < 0 else end + 3
    if text[i] == "'":
        ends = [k for k in (text.find("'", i + 1), text.find("\n", i + 1)) if k >= 0]
        return min(ends) + (text[min(ends)] == "'") if ends else len(text)
    for m in _BASIC_END.finditer(text, i + 1):
        if m.group() == '"':
            return m.end()
        if m.group() == "\n":
            return m.start()
    return len(text)


def longest_key_path(text: str) -> int:
    """The most parts of any key's path in the TOML `text`: a top-level key's
    with its table's header, an inline table's key on its own.  A scan that
    tracks strings, comments, headers and the nesting of values; the text
    need not be valid TOML (tomllib judges that after)."""
    worst, parts, header = 0, 1, 0
    mode, stack = "key", []  # mode: key, header, after (a header's line), value
    i, n = 0, len(text)
    while True:
        m = _SPECIAL.search(text, i)
        if m is None:
            return worst
        i, c = m.start(), m.group()
        if c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        if c in "\"'":
            i = _after_string(text, i)
            continue
        i += 1
        if c == "\n":
            if not stack:
                mode, parts = "key", 1
        elif mode in ("key", "header"):
            if c == ".":
                parts += 1
                worst = max(worst, parts + (header if mode == "key" and not stack else 0))
            elif c == "=" and mode == "key":
                worst = max(worst, parts + (header if not stack else 0))
                mode, parts = "value", 1
            elif c == "[" and mode == "key" and not stack and parts == 1:
                mode = "header"
            elif c == "]" and mode == "header":
                worst, header, mode, parts = max(worst, parts), parts, "after", 1
            elif c == "}" and stack:  # an empty inline table
                stack.pop()
                mode = "value"
        elif mode == "value":
            if c in "[{":
                stack.append(c)
                if c == "{":
                    mode, parts = "key", 1
            elif c in "]}" and stack:
                stack.pop()
            elif c == "," and stack and stack[-1] == "{":
                mode, parts = "key", 1


def loads(text: str, path, what: str, error) -> dict:
    """The TOML `text` of the file `path` (`what`: "spec", "fault plan"), or
    `error` (the caller's refusal kind) naming the file and the reason.  One
    byte-order mark at its start is skipped, as JSON's is (safefile.read_json;
    Notepad writes one; tomllib calls it an "Invalid statement")."""
    text = past_byte_order_mark(text, path, error)
    if longest_key_path(text) > MAX_KEY_PARTS:
        raise error(f"{path}: not a TOML {what} (a key of more than {MAX_KEY_PARTS} dotted parts, its table's "
                    "included)")  # fmt: skip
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
