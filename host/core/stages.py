"""The tick's two stages: where faults, noise and excitation enter the loop.

design.md's tick, with the stages on its boundary:

    counts = round(q / c2r) --> [sensor stage] --> control() --> u --> [actuator stage] --> plant

A stage is a callable ``stage(tick, a, b) -> (a, b)``: resolver counts in and
out for the sensor stage, D/A counts for the actuator stage; `tick` is the
executive's tick count.  The executive holds two plain lists of them
(``Executive.sensor_stages``, ``Executive.actuator_stages``), empty by
default, applied in order; with none the bits are those of the plain tick.
What the stages do is recorded (the counts the firmware saw, the D/A counts
the plant got), so a replay re-applies it; ``describe(stage)`` names a stage
in the sidecar.

The stages below are the faults and disturbances a sweep or an
identification run needs; any callable of the same form works.  A stage of
this module is also data: its declaration ``ResolverOffset(link=1,
counts=1000)`` (its repr, :func:`declaration`) makes it again
(:func:`parse_stage`), so a spec, a sweep's worker, a sidecar and a replay
carry stages as text.  The resolver has one noise model, :class:`ResolverNoise`
(``plant.resolver_noise`` is that stage, first in the sensor list).
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable
from dataclasses import MISSING, dataclass, field
from dataclasses import fields as dataclasses_fields

import numpy as np

from nsklab.firmware import InputError
from nsklab.traj.cformat import UNDERFLOW, underflows

Stage = Callable[[int, int, int], tuple[int, int]]


def describe(stage) -> str:
    """A one-line description of a stage: a function's name, else its repr."""
    name = getattr(stage, "__name__", None)
    return name if isinstance(name, str) else repr(stage)


def _link(link: int) -> int:
    if link not in (1, 2):
        raise InputError(f"link must be 1 or 2, got {link!r}")
    return link


@dataclass
class ResolverNoise:
    """Gaussian noise of `sigma` counts on both resolvers, seeded: the same
    seed gives the same noise at any pacing.  pos + round(n), n ~ N(0, sigma)
    a resolver and a tick, drawn (link 1, link 2) from one generator."""

    kind = "sensor"
    sigma: float
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise InputError(f"ResolverNoise: sigma must be >= 0 counts, got {self.sigma!r}")
        self._rng = np.random.default_rng(self.seed)

    def __call__(self, tick: int, pos1: int, pos2: int) -> tuple[int, int]:
        n1, n2 = self._rng.normal(0.0, self.sigma, size=2)
        return pos1 + round(n1), pos2 + round(n2)


@dataclass(frozen=True)
class ResolverOffset:
    """A constant offset of `counts` on one resolver from tick `start` on."""

    kind = "sensor"
    link: int
    counts: int
    start: int = 0

    def __post_init__(self):
        _link(self.link)

    def __call__(self, tick: int, pos1: int, pos2: int) -> tuple[int, int]:
        if tick < self.start:
            return pos1, pos2
        return (pos1 + self.counts, pos2) if self.link == 1 else (pos1, pos2 + self.counts)


@dataclass
class StuckResolver:
    """One resolver freezes at its value of tick `start` (a lost signal)."""

    kind = "sensor"
    link: int
    start: int = 0
    _held: int | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        _link(self.link)

    def __call__(self, tick: int, pos1: int, pos2: int) -> tuple[int, int]:
        if tick < self.start:
            return pos1, pos2
        if self._held is None:
            self._held = pos1 if self.link == 1 else pos2
        return (self._held, pos2) if self.link == 1 else (pos1, self._held)


@dataclass(frozen=True)
class DacGain:
    """A drive whose gain is off by `gain` (u -> round(gain u)) on one link,
    from tick `start` on: a mis-scaled D/A or driver."""

    kind = "actuator"
    link: int
    gain: float
    start: int = 0

    def __post_init__(self):
        _link(self.link)
        if not math.isfinite(self.gain):
            raise InputError(f"DacGain: gain must be finite, got {self.gain!r}")

    def __call__(self, tick: int, u1: int, u2: int) -> tuple[int, int]:
        if tick < self.start:
            return u1, u2
        if self.link == 1:
            return round(self.gain * u1), u2
        return u1, round(self.gain * u2)


@dataclass(frozen=True)
class DacExcitation:
    """Adds a table of D/A counts, one row (du1, du2) per tick from tick
    `start` on (identification excitation; zero after the table ends)."""

    kind = "actuator"
    table: tuple[tuple[int, int], ...]
    start: int = 0

    def __call__(self, tick: int, u1: int, u2: int) -> tuple[int, int]:
        n = tick - self.start
        if 0 <= n < len(self.table):
            du1, du2 = self.table[n]
            return u1 + du1, u2 + du2
        return u1, u2

    def __repr__(self) -> str:
        return f"DacExcitation({len(self.table)} ticks from tick {self.start})"


_C_DECIMAL = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$", re.ASCII)
DECLARABLE = {cls.__name__: cls for cls in (ResolverNoise, ResolverOffset, StuckResolver, DacGain)}
"""The stages a declaration can name."""
MAX_DECLARATION = 1000  # characters


def declaration(stage) -> str:
    """The text that makes `stage` again (its repr: ``ResolverOffset(link=1, counts=1000, start=0)``)."""
    return repr(stage) if type(stage).__name__ in DECLARABLE else describe(stage)


def parse_stage(text: str):
    """A stage from its declaration ``Name(field=value, ...)``; InputError
    (one line naming the text) for anything else."""
    from nsklab.firmware import InputError

    if not isinstance(text, str) or len(text) > MAX_DECLARATION:
        raise InputError(f"a stage is declared as Name(field=value, ...) in at most {MAX_DECLARATION} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError:
        tree = None
    if isinstance(tree, ast.Name):
        tree = ast.Call(func=tree, args=[], keywords=[])
    if not isinstance(tree, ast.Call) or not isinstance(tree.func, ast.Name) or tree.args:
        raise InputError(
            f"stage {text!r}: declare it as Name(field=value, ...), e.g. ResolverOffset(link=1, counts=1000)"
        )
    cls = DECLARABLE.get(tree.func.id)
    if cls is None:
        raise InputError(f"stage {text!r}: no stage {tree.func.id!r}; the stages are {', '.join(DECLARABLE)}")
    kwargs = {}
    for kw in tree.keywords:
        source = ast.get_source_segment(text.strip(), kw.value) or ""
        if not _C_DECIMAL.match(source.replace(" ", "")):
            raise InputError(f"stage {text!r}: {kw.arg} takes a decimal number (as C reads it), got {source!r}")
        try:
            kwargs[kw.arg] = ast.literal_eval(kw.value)
        except ValueError:
            raise InputError(f"stage {text!r}: {kw.arg} takes a number") from None
        if isinstance(kwargs[kw.arg], float) and underflows(source.replace(" ", ""), kwargs[kw.arg]):
            raise InputError(f"stage {text!r}: {kw.arg}: {source.strip()} {UNDERFLOW}")  # the twelfth probe
    fields = {f.name for f in dataclasses_fields(cls) if f.init}
    unknown = set(kwargs) - fields
    if unknown or None in kwargs:
        raise InputError(f"stage {text!r}: {cls.__name__} takes {', '.join(sorted(fields))}")
    names = [kw.arg for kw in tree.keywords]
    if len(set(names)) != len(names):
        raise InputError(f"stage {text!r}: a field is given twice")
    for name, value in kwargs.items():
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**64:  # float() would overflow
            raise InputError(f"stage {text!r}: {name} is beyond its range, got a whole number of "
                             f"{len(str(abs(value)))} digits")  # fmt: skip
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"stage {text!r}: {name} takes a finite number, got {value!r}")
        if name in ("link", "start", "seed", "counts") and value != int(value):  # counts: the twelfth probe's 1000.7
            raise InputError(f"stage {text!r}: {name} takes a whole number, got {value!r}")
        limit = {"start": 2.0**40, "seed": 2.0**63 - 1}.get(name, 1e9)
        low = 0 if name in ("start", "seed", "sigma") else -limit
        if not low <= value <= limit:
            raise InputError(f"stage {text!r}: {name} must be {low:g} to {limit:g}, got {value!r}")
        if name in ("link", "start", "seed", "counts"):
            kwargs[name] = int(value)
    missing = {f.name for f in dataclasses_fields(cls) if f.init and f.default is MISSING} - set(kwargs)
    if missing:
        raise InputError(f"stage {text!r}: {cls.__name__} needs {', '.join(sorted(missing))}")
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise InputError(f"stage {text!r}: {exc}") from None
    except ValueError as exc:
        raise InputError(f"stage {text!r}: {exc}") from None
