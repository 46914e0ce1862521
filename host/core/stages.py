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
identification run needs; any callable of the same form works.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

Stage = Callable[[int, int, int], tuple[int, int]]


def describe(stage) -> str:
    """A one-line description of a stage: a function's name, else its repr."""
    name = getattr(stage, "__name__", None)
    return name if isinstance(name, str) else repr(stage)


def _link(link: int) -> int:
    if link not in (1, 2):
        raise ValueError(f"link must be 1 or 2, got {link!r}")
    return link


@dataclass
class ResolverNoise:
    """Gaussian noise of `sigma` counts on both resolvers, seeded: the same
    seed gives the same noise at any pacing."""

    sigma: float
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise ValueError(f"ResolverNoise: sigma must be >= 0 counts, got {self.sigma!r}")
        self._rng = np.random.default_rng(self.seed)

    def __call__(self, tick: int, pos1: int, pos2: int) -> tuple[int, int]:
        n1, n2 = self._rng.normal(0.0, self.sigma, size=2)
        return pos1 + round(n1), pos2 + round(n2)


@dataclass(frozen=True)
class ResolverOffset:
    """A constant offset of `counts` on one resolver from tick `start` on."""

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

    link: int
    gain: float
    start: int = 0

    def __post_init__(self):
        _link(self.link)
        if not math.isfinite(self.gain):
            raise ValueError(f"DacGain: gain must be finite, got {self.gain!r}")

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
