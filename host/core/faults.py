"""Faults and the lab's imperfections, injected at every stage of the tick.

A fault is data: ``TARGET:KIND[=VALUE][@AT][+FOR][#SEED]`` (AT and FOR in s;
without ``@`` from the run's first tick, with ``@AT`` from AT s after the
saved cycles begin -- the window a payload step counts from too; without
``+`` to the end; SEED for the kinds that draw, default the run's seed plus
the fault's place in the plan).  The targets sit on design.md's tick:

    resolver1/2 --> [sensor] --> dsp: control() --> dac1/2 --> motor1/2 --> arm
                                    ^ host writes (between ticks)

:data:`TABLE` is the one list of pairs: every TARGET x KIND either acts as
its row says, with the unit given, or is refused with one line naming what
is wrong (:func:`parse_fault`); none is accepted and then ignored.
`rpl run --list-faults` prints the table.

What a fault does is in the record (the counts the firmware saw, the D/A
counts the plant got, the host writes as they were applied, the ticks whose
control was not computed), so a replay of a faulted run is bit-identical.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import TS, InputError
from nsklab.traj.cformat import finite_c_number

KINDS = {
    "off": ("", "the signal is zero: resolver reads 0 counts, D/A word 0, no torque"),
    "stuck": ("", "the signal holds the value it had when the fault began"),
    "bias": ("{unit}", "adds VALUE"),
    "drift": ("{unit}/s", "adds VALUE x (t - AT)"),
    "noise": ("{unit} (sigma)", "adds Gaussian noise of standard deviation VALUE, seeded"),
    "scale": ("x", "multiplies by VALUE"),
    "delay": ("ticks", "the value of VALUE ticks before"),
    "intermittent": (
        "probability per tick",
        "drops out (resolver: the last reading held; D/A, motor: zero) with probability VALUE each tick, seeded",
    ),  # fmt: skip
    "garbage": ("", "a random value each tick (resolver: any 16-bit count; D/A: any 12-bit word), seeded"),
    "quantise": ("{unit}", "rounds to a multiple of VALUE"),
    "saturate": ("{unit}", "clips to -VALUE ... VALUE"),
    "ripple": ("N m, periods per revolution", "adds A sin(n q) (VALUE = A,n): the motor's torque ripple"),
    "overrun": ("ticks", "VALUE ticks from AT whose control() is not computed: the outputs held"),
    "jitter": (
        "us (sigma)",
        "the sample taken delta late, delta ~ N(0, VALUE) clipped to +-Ts/2: counts of q + q_dot delta, seeded",
    ),  # fmt: skip
    "drop": ("probability", "each host write in the window lost with probability VALUE (default 1), seeded"),
    "late": ("ticks", "each host write in the window applied VALUE ticks late"),
    "payload": ("kg", "the payload becomes VALUE"),
    "friction": ("x", "both links' LuGre force levels (Fc, Fs, beta0, beta1, beta2) times VALUE"),
}
"""kind -> (unit, what it does); {unit} is the target's own unit."""

SIGNAL_KINDS = ("off", "stuck", "bias", "drift", "noise", "scale", "delay", "intermittent", "garbage", "quantise",
                "saturate")  # fmt: skip
TARGETS = {
    "resolver1": ("counts", "the counts the DSP reads of link 1", SIGNAL_KINDS),
    "resolver2": ("counts", "the counts the DSP reads of link 2", SIGNAL_KINDS),
    "dac1": ("counts", "the D/A word the DSP writes for link 1", SIGNAL_KINDS),
    "dac2": ("counts", "the D/A word the DSP writes for link 2", SIGNAL_KINDS),
    "motor1": ("N m", "the torque link 1's amplifier gives",
               ("off", "stuck", "bias", "drift", "noise", "scale", "intermittent", "quantise", "saturate", "ripple")),
    "motor2": ("N m", "the torque link 2's amplifier gives",
               ("off", "stuck", "bias", "drift", "noise", "scale", "intermittent", "quantise", "saturate", "ripple")),
    "arm": ("", "the plant", ("payload", "friction")),
    "dsp": ("", "the tick itself", ("overrun", "jitter")),
    "host": ("", "the host's writes", ("drop", "late")),
}  # fmt: skip
"""target -> (unit of its signal, what it is, the kinds it takes)."""

NEEDS_VALUE = {"bias", "drift", "noise", "scale", "delay", "intermittent", "quantise", "saturate", "ripple",
               "overrun", "jitter", "late", "payload", "friction"}  # fmt: skip
NO_VALUE = {"off", "stuck", "garbage"}
MAX_DELAY = 1000  # ticks: a delay line this long is 2 s
MAX_FAULTS = 64  # faults in one plan
_NUMBER_CHARS = r"(?:[^@+#]|(?<=[eE])\+)+"  # a '+' after e or E is an exponent's, not FOR's
_PATTERN = re.compile(rf"^(?P<target>[a-z0-9]+):(?P<kind>[a-z]+)(=(?P<value>{_NUMBER_CHARS}))?"
                      rf"(@(?P<at>{_NUMBER_CHARS}))?(\+(?P<for>[^#]+))?(#(?P<seed>.*))?$")  # fmt: skip


def _num(x: float) -> str:
    """The shortest text that reads back to the same double ("36", "0.8", "1e+300")."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def table_text() -> str:
    """`rpl run --list-faults`: every target x kind that acts, with its unit."""
    lines = [f"{'target':<10} {'kind':<13} {'VALUE unit':<28} what", f"{'-' * 10} {'-' * 13} {'-' * 28} ----"]
    for target, (unit, _, kinds) in TARGETS.items():
        for kind in kinds:
            u, doc = KINDS[kind]
            lines.append(f"{target:<10} {kind:<13} {u.format(unit=unit) or '-':<28} {doc}")
    lines.append("")
    lines.append(
        "Every other pair is refused.  --fault TARGET:KIND[=VALUE][@AT][+FOR][#SEED]: AT, FOR in s; "
        "without @ from the run's start, @AT from AT s after the saved cycles begin; without + to the end."
    )
    return "\n".join(lines)


@dataclass(frozen=True)
class Fault:
    """One fault of the plan (see the module docstring); `at` and `span` in
    s (`at` None: from the run's first tick; `span` None: to the end)."""

    target: str
    kind: str
    value: tuple[float, ...] = ()
    at: float | None = None
    span: float | None = None
    seed: int | None = None

    @property
    def text(self) -> str:
        out = f"{self.target}:{self.kind}"
        if self.value:
            out += "=" + ",".join(_num(v) for v in self.value)
        if self.at is not None:
            out += f"@{_num(self.at)}"
        if self.span is not None:
            out += f"+{_num(self.span)}"
        if self.seed is not None:
            out += f"#{self.seed}"
        return out

    def window(self, saved_start: int, end: int) -> tuple[int, int]:
        """[first, last) tick of the fault in a run whose saved cycles start at `saved_start`."""
        first = 0 if self.at is None else saved_start + math.ceil(self.at / TS - 1e-9)
        if self.kind == "overrun":
            return first, min(end, first + int(self.value[0]))
        last = end if self.span is None else first + max(1, math.ceil(self.span / TS - 1e-9))
        return first, min(last, end)


def _number(text: str, what: str, spec: str) -> float:
    return finite_c_number(text, f"fault {spec!r}: {what}", InputError)  # as C's strtod: no 1_000, no other digits


def parse_fault(spec: str) -> Fault:
    """A fault from ``TARGET:KIND[=VALUE][@AT][+FOR][#SEED]``; InputError
    (one line naming what is wrong) for anything the table does not have."""
    if not isinstance(spec, str) or len(spec) > 200:
        raise InputError("a fault is TARGET:KIND[=VALUE][@AT][+FOR][#SEED] in at most 200 characters")
    text = spec.strip().replace(" ", "")
    m = _PATTERN.match(text)
    if re.search(r"[=,@]\+", text):  # the tenth probe: bias=+5 refused without saying why
        raise InputError(f"fault {spec!r}: a '+' begins FOR (the fault's duration): write a positive VALUE or AT "
                         "without its '+' (bias=5, not bias=+5)")  # fmt: skip
    if not m:
        raise InputError(f"fault {spec!r}: write TARGET:KIND[=VALUE][@AT][+FOR][#SEED], e.g. resolver1:stuck@2+0.5 "
                         "(rpl run --list-faults)")  # fmt: skip
    target, kind = m["target"], m["kind"]
    if target not in TARGETS:
        raise InputError(f"fault {spec!r}: no target {target!r}; the targets are {', '.join(TARGETS)}")
    if kind not in KINDS:
        raise InputError(f"fault {spec!r}: no kind {kind!r}; the kinds are {', '.join(KINDS)}")
    unit, _, kinds = TARGETS[target]
    if kind not in kinds:
        raise InputError(f"fault {spec!r}: {target} does not take {kind} (it takes {', '.join(kinds)})")
    values = () if m["value"] is None else tuple(_number(v, "VALUE", spec) for v in m["value"].split(","))
    if kind in NO_VALUE and values:
        raise InputError(f"fault {spec!r}: {kind} takes no VALUE")
    if kind == "drop" and not values:
        values = (1.0,)
    if kind in NEEDS_VALUE and not values:
        raise InputError(f"fault {spec!r}: {kind} needs a VALUE [{KINDS[kind][0].format(unit=unit)}]")
    _check_values(spec, kind, values)
    at = None if m["at"] is None else _number(m["at"], "AT", spec)
    span = None if m["for"] is None else _number(m["for"], "FOR", spec)
    if at is not None and not 0 <= at <= 1e6:
        raise InputError(f"fault {spec!r}: AT must be 0 to 1e6 s")
    if span is not None and not 0 < span <= 1e6:
        raise InputError(f"fault {spec!r}: FOR must be more than 0 and at most 1e6 s")
    if kind == "overrun" and span is not None:
        raise InputError(f"fault {spec!r}: overrun's VALUE is its length in ticks; it takes no +FOR")
    seed = None if m["seed"] is None else m["seed"]
    if seed is not None:
        if not re.fullmatch(r"[0-9]{1,19}", seed) or int(seed) >= 2**63:
            raise InputError(f"fault {spec!r}: SEED must be a whole number from 0 to 2^63 - 1, got {seed!r}")
        seed = int(seed)
    return Fault(target, kind, values, at, span, seed)


def _check_values(spec: str, kind: str, v: tuple) -> None:
    def need(ok: bool, what: str) -> None:
        if not ok:
            raise InputError(f"fault {spec!r}: {kind} {what}")

    if kind == "ripple":
        need(len(v) == 2 and 0 <= v[0] <= 1e4 and 0 < v[1] <= 1e4, "takes A,n: amplitude A from 0 to 1e4 N m and "
             "n from 0 (not included) to 1e4 periods per revolution (e.g. ripple=0.8,36)")  # fmt: skip
        return
    need(len(v) <= 1, "takes one VALUE")
    if not v:
        return
    x = v[0]
    if kind in ("delay", "overrun", "late"):
        need(x == int(x) and 1 <= x <= MAX_DELAY, f"takes a whole number of ticks from 1 to {MAX_DELAY}")
    elif kind in ("intermittent", "drop"):
        need(0 <= x <= 1, "takes a probability from 0 to 1")
    elif kind in ("noise", "jitter"):
        need(0 <= x <= 1e6, "takes a standard deviation from 0 to 1e6")
    elif kind == "quantise":  # a subnormal step overflowed the rounding (the fourteenth probe: 1e-310 stopped the
        need(1e-6 <= x <= 1e9, "takes a step from 1e-6 to 1e9")  # run with Python's "cannot convert infinity")
    elif kind == "saturate":
        need(0 < x <= 1e9, "takes a limit > 0, at most 1e9")
    elif kind == "payload":
        need(0 <= x <= 100, "takes 0 to 100 kg")
    elif kind == "friction":
        need(0 < x <= 100, "takes a factor more than 0 and at most 100")
    else:
        need(abs(x) <= 1e9, "takes |VALUE| <= 1e9")


def parse_plan(data: dict, where: str) -> tuple[str, ...]:
    """A plan file's faults (``[[fault]]`` tables with target, kind, value,
    at, for, seed), as fault texts."""
    faults = data.get("fault", [])
    unknown = set(data) - {"fault"}
    if unknown or not isinstance(faults, list):
        raise InputError(f"{where}: a plan is [[fault]] tables (target, kind, value, at, for, seed)")
    if len(faults) > MAX_FAULTS:
        raise InputError(f"{where}: at most {MAX_FAULTS} faults in a plan")
    out = []
    for n, f in enumerate(faults, 1):
        if not isinstance(f, dict) or set(f) - {"target", "kind", "value", "at", "for", "seed"}:
            raise InputError(f"{where}: fault {n}: keys are target, kind, value, at, for, seed")
        for key, pattern in (("target", r"[a-z0-9]+"), ("kind", r"[a-z]+")):
            if not isinstance(f.get(key), str) or not re.fullmatch(pattern, f[key]):
                raise InputError(f"{where}: fault {n}: {key} is a word, got {f.get(key)!r}")
        for key in ("value", "at", "for", "seed"):
            v = f.get(key)
            items = v if key == "value" and isinstance(v, list) else [v]
            if v is not None and not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items):
                shown = repr(v) if isinstance(v, (int, float, str, list)) else f"{v} (a TOML {type(v).__name__})"
                raise InputError(f"{where}: fault {n}: {key} takes numbers, got {shown}")
        text = f"{f.get('target', '')}:{f.get('kind', '')}"
        value = f.get("value")
        if value is not None:
            text += "=" + (",".join(str(x) for x in value) if isinstance(value, list) else str(value))
        for key, mark in (("at", "@"), ("for", "+"), ("seed", "#")):
            if f.get(key) is not None:
                text += f"{mark}{f[key]}"
        try:
            out.append(parse_fault(text).text)
        except InputError as exc:
            raise InputError(f"{where}: fault {n}: {exc}") from None
    return tuple(out)


# -- the faults in the tick ------------------------------------------------------------------------


@dataclass
class SignalFault:
    """A fault on one signal (a resolver's counts, a D/A word, a motor's
    torque) over [first, last) ticks; `index` 0 or 1 picks the link."""

    fault: Fault
    index: int
    first: int
    last: int
    rng: np.random.Generator
    integral: bool  # counts (resolver, D/A) or N m (motor)
    low: float = -(2.0**31)
    high: float = 2.0**31 - 1
    _held: float | None = None
    _last: float | None = None
    _line: list = field(default_factory=list)

    def apply(self, tick: int, x: float, q: float = 0.0) -> float:
        f, kind = self.fault, self.fault.kind
        if kind == "delay":  # the signal of VALUE ticks before (the first value the run had, before that)
            n = int(f.value[0])
            self._line.append(x)
            if len(self._line) > n + 1:
                self._line.pop(0)
            return self._line[0] if self.first <= tick < self.last else x
        if not self.first <= tick < self.last:
            self._last = x
            return x
        v = f.value[0] if f.value else 0.0
        if kind == "off":
            y = 0.0
        elif kind == "stuck":
            if self._held is None:
                self._held = x  # its value on the fault's first tick
            y = self._held
        elif kind == "bias":
            y = x + v
        elif kind == "drift":
            y = x + v * (tick - self.first) * TS
        elif kind == "noise":
            y = x + self.rng.normal(0.0, v)
        elif kind == "scale":
            y = x * v
        elif kind == "intermittent":
            lost = self.rng.random() < v
            y = (self._last if self._last is not None else x) if lost and self.index_kind == "resolver" else (
                0.0 if lost else x)  # fmt: skip
        elif kind == "garbage":
            y = float(self.rng.integers(-(2**15), 2**15)) if self.index_kind == "resolver" else float(
                self.rng.integers(-2048, 2048))  # fmt: skip
        elif kind == "quantise":
            y = v * round(x / v)
        elif kind == "saturate":
            y = min(max(x, -v), v)
        elif kind == "ripple":
            y = x + f.value[0] * math.sin(f.value[1] * q)
        else:  # pragma: no cover - parse_fault refuses every other pair
            raise InputError(f"fault {f.text}: not a signal fault")
        if self.index_kind == "resolver":
            self._last = y
        if self.integral:
            y = min(max(round(y), self.low), self.high)
        return y

    @property
    def index_kind(self) -> str:
        return self.fault.target.rstrip("12")


class SensorFaults:
    """The resolver faults of one instance, as a sensor stage."""

    kind = "sensor"

    def __init__(self, faults: list[SignalFault]):
        self.faults = faults

    def __call__(self, tick: int, a: int, b: int) -> tuple[int, int]:
        ab = [a, b]
        for f in self.faults:
            ab[f.index] = f.apply(tick, ab[f.index])
        return int(ab[0]), int(ab[1])

    def __repr__(self) -> str:
        return "faults(" + ", ".join(f.fault.text for f in self.faults) + ")"


class ActuatorFaults(SensorFaults):
    """The D/A faults of one instance, as an actuator stage."""

    kind = "actuator"


class MotorFaults:
    """The motor faults of one instance: the arm's torque hook
    ``(tick, tau1, tau2, q1, q2) -> (tau1, tau2)`` [N m, rad]."""

    def __init__(self, faults: list[SignalFault]):
        self.faults = faults

    def __call__(self, tick: int, tau1: float, tau2: float, q1: float, q2: float) -> tuple[float, float]:
        tau, q = [tau1, tau2], (q1, q2)
        for f in self.faults:
            tau[f.index] = f.apply(tick, tau[f.index], q[f.index])
        return tau[0], tau[1]


@dataclass
class InstanceFaults:
    """Everything one instance's plan does, laid out for the engine."""

    sensor: SensorFaults | None = None
    actuator: ActuatorFaults | None = None
    motor: MotorFaults | None = None
    plant_events: list = field(default_factory=list)  # (tick, "payload" | "friction", value)
    overrun: set = field(default_factory=set)  # ticks whose control() is not computed
    jitter: list = field(default_factory=list)  # (first, last, sigma [s], rng)
    host: list = field(default_factory=list)  # (first, last, kind, value, rng)
    windows: list = field(default_factory=list)  # (first, last) of every fault

    def jitter_at(self, tick: int) -> float:
        """The sample's lateness delta [s] at `tick` (0 outside every jitter window)."""
        delta = 0.0
        for first, last, sigma, rng in self.jitter:
            if first <= tick < last:
                delta += min(max(rng.normal(0.0, sigma), -TS / 2), TS / 2)
        return delta

    def host_fate(self, tick: int) -> tuple[str, int]:
        """("keep" | "drop" | "late", ticks) for a host write due at `tick`."""
        for first, last, kind, value, rng in self.host:
            if first <= tick < last:
                if kind == "drop":
                    if rng.random() < value:
                        return "drop", 0
                else:
                    return "late", int(value)
        return "keep", 0


def check_windows(texts, saved_start: int, end: int) -> None:
    """Every fault of a plan begins before its run ends (a fault that never
    acts is refused, never accepted and ignored)."""
    for text in texts:
        f = parse_fault(text)
        first, _ = f.window(saved_start, end)
        if first >= end:
            raise InputError(f"fault {text!r}: it would begin at t = {first * TS:.3f} s, after the run's last tick "
                             f"({(end - 1) * TS:.3f} s): AT counts from the saved cycles' start")  # fmt: skip


def lay_out(texts, seed: int, saved_start: int, end: int) -> InstanceFaults | None:
    """The plan `texts` (fault texts) of one run, laid out by tick; None when empty."""
    if not texts:
        return None
    out = InstanceFaults()
    sensor, actuator, motor = [], [], []
    for n, text in enumerate(texts):
        f = parse_fault(text)
        first, last = f.window(saved_start, end)
        out.windows.append((first, last))
        rng = np.random.default_rng(f.seed if f.seed is not None else seed + n)
        kind, target = f.kind, f.target
        if target.startswith("resolver"):
            sensor.append(SignalFault(f, int(target[-1]) - 1, first, last, rng, True))
        elif target.startswith("dac"):
            actuator.append(SignalFault(f, int(target[-1]) - 1, first, last, rng, True))
        elif target.startswith("motor"):
            motor.append(SignalFault(f, int(target[-1]) - 1, first, last, rng, False))
        elif target == "arm":
            out.plant_events.append((first, kind, f.value[0]))
        elif kind == "overrun":
            out.overrun.update(range(first, last))
        elif kind == "jitter":
            out.jitter.append((first, last, f.value[0] * 1e-6, rng))
        else:
            out.host.append((first, last, kind, f.value[0], rng))
    out.sensor = SensorFaults(sensor) if sensor else None
    out.actuator = ActuatorFaults(actuator) if actuator else None
    out.motor = MotorFaults(motor) if motor else None
    return out


__all__ = ["Fault", "InstanceFaults", "KINDS", "TARGETS", "lay_out", "parse_fault", "parse_plan", "table_text"]
