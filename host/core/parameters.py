"""The one table of experiment parameters: each name with its unit, range,
default and one line of doc.

`rpl run`'s options and their defaults, `--set NAME=VALUE`, a sweep's
`[base]` keys and axes, :class:`~nsklab.host.core.spec.ExperimentSpec`'s
defaults and `rpl run --list-parameters` all read it.  Three families:

  - the experiment itself (``controller``, ``traj``, ``amp`` ...): the
    options of `rpl run`, under the same names in a sweep's `[base]`;
  - the plant (``plant.p1`` ... ``plant.lugre.link2.beta2``);
  - every firmware scalar by its seed name (``VF_kp1``), checked as the
    firmware will store it (finite as a float32, a whole number in range for
    an int); those rows are made from the firmware's own variable table.

Every value a person gives is checked here, once, before anything runs
(:func:`checked`); a refusal is an :class:`InputError` naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from nsklab.firmware import PTS, SAVE_LAYOUTS, VARIABLES, InputError
from nsklab.firmware._common import checked_input
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, MODELS, ArmParameters, DriveParameters, LuGreParameters

SAVE_MODES = tuple(sorted(SAVE_LAYOUTS))
SAVE_MODE_RANGE = f"{SAVE_MODES[0]}-{SAVE_MODES[-1]}"
"""The firmware's save modes (savedata()'s layouts, read from the C)."""

MAX_CYCLES = 2**24  # VF_CYCNUM is a float32: whole numbers are exact up to 2^24
MAX_PAYLOAD_KG = 100.0  # the drives' 245 / 40 N m cannot move more about the arm's 0.6 m reach
MAX_INERTIA = 1e3  # kg m^2: p1-p3 beyond this are no arm the drives could move (a typo)
MAX_LENGTH = 10.0  # m
MAX_FRICTION = 1e7  # N m, N m s/rad, N m/rad: LuGre levels and stiffnesses beyond this are typos
DRIVE_FACTOR = 100.0  # plant.drive.* floats: from 1/100 to 100 times their seed values
MIN_WS = 1e-6  # rad/s: the Stribeck velocity divides (g(v) = Fc + (Fs - Fc) exp(-(v/ws)^2))


@dataclass(frozen=True)
class Parameter:
    """One parameter: `kind` is "float", "int", "choice", "controller",
    "traj" or a firmware kind ("f", "i", "u"); `low`/`high` bound a number
    (inclusive; None: no bound), `choices` a choice."""

    name: str
    unit: str
    default: object
    doc: str
    kind: str = "float"
    low: float | None = None
    high: float | None = None
    choices: tuple = ()
    field: str | None = None  # the ExperimentSpec field it sets (experiment parameters)
    optional: bool = False  # None is a value (e.g. points: from the file)
    option: bool = True  # rpl run has an option of its name (faults has --fault and --faults instead)

    @property
    def range_text(self) -> str:
        if self.kind == "choice":
            return ", ".join(self.choices)
        if self.kind == "controller":
            from nsklab.host.core.controllers import CONTROLLERS

            return ", ".join(CONTROLLERS) + " or a controlflag number"
        if self.kind == "traj":
            return "sin, circle or a file name"
        if self.kind == "faults":
            return "fault texts, ';' between two (rpl run --list-faults)"
        if self.kind in ("f", "i", "u"):
            return {"f": "finite float32", "i": "int32", "u": "uint32"}[self.kind]
        form = (lambda x: str(int(x))) if self.kind == "int" else (lambda x: f"{x:g}")
        lo = "" if self.low is None else form(self.low)
        hi = "" if self.high is None else form(self.high)
        return f"{lo} to {hi}" if lo and hi else (f">= {lo}" if lo else (f"<= {hi}" if hi else "any finite"))

    @property
    def default_text(self) -> str:
        if self.default == ():
            return "none"
        if self.default is None:
            return {"points": "from the file", "payload_at": "from the start", "speed": "max"}.get(self.name, "none")
        return f"{self.default:g}" if isinstance(self.default, float) else str(self.default)


def _experiment() -> tuple[Parameter, ...]:
    return (
        Parameter("controller", "", "ACD", "the control law (VF_controlflag)", "controller", field="controller"),
        Parameter("traj", "", "sin", "the trajectory (a file: traj.tra's format)", "traj", field="traj"),
        Parameter("amp", "rad", 0.8, "sine amplitude, both joints", low=-math.pi, high=math.pi, field="amp"),
        Parameter("freq", "Hz", 0.2, "sine frequency, both joints", low=0.01, high=50.0, field="freq"),
        Parameter(
            "points",
            "ticks",
            None,
            "VI_PTS of a traj.tra file (default: its traj.tra.json, else Rpl.c's nPts)",
            "int",
            2,
            PTS,
            field="points",
            optional=True,
        ),  # fmt: skip
        Parameter("cycles", "", 6, "saved cycles", "int", 1, MAX_CYCLES, field="cycles"),
        Parameter("warmup", "", 0, "cycles tracked first, unsaved", "int", 0, MAX_CYCLES, field="warmup_cycles"),
        Parameter(
            "save",
            "",
            5,
            "the save mode (savedata()'s layout)",
            "int",
            SAVE_MODES[0],
            SAVE_MODES[-1],
            field="save_mode",
        ),  # fmt: skip
        Parameter(
            "hold",
            "s",
            0.002,
            "the hold after tracking (arm held by the PID where it is)",
            low=0.002,
            high=3600.0,
            field="hold",
        ),  # fmt: skip
        Parameter("payload", "kg", 0.0, "payload at the end effector", low=0.0, high=MAX_PAYLOAD_KG, field="payload"),
        Parameter(
            "payload_at",
            "s",
            None,
            "step the payload in this long after the saved cycles begin",
            low=0.0,
            high=1e6,
            field="payload_at",
            optional=True,
        ),  # fmt: skip
        Parameter(
            "friction", "", "lugre", "the plant's friction model", "choice", choices=tuple(MODELS), field="friction"
        ),  # fmt: skip
        Parameter(
            "seed", "", 0, "seed of the resolver noise (plant.resolver_noise)", "int", 0, 2**63 - 1, field="seed"
        ),  # fmt: skip
        Parameter(
            "speed",
            "x real time",
            None,
            "pacing (default: as fast as possible)",
            low=1e-3,
            high=1e4,
            field="speed",
            optional=True,
        ),  # fmt: skip
        Parameter("impl", "", "c", "firmware implementation", "choice", choices=("c", "reference"), field="impl"),
        Parameter(
            "faults",
            "",
            (),
            "the fault plan: TARGET:KIND[=VALUE][@AT][+FOR][#SEED] ...",
            "faults",
            field="faults",
            option=False,
        ),  # fmt: skip
    )


ALIASES = {"warmup_cycles": "warmup", "save_mode": "save", "payload-at": "payload_at",
           "plant.payload": "payload", "plant.payload_at": "payload_at"}  # fmt: skip
"""Other spellings of experiment parameters (the ExperimentSpec field names,
the option's hyphen, the plant.* forms)."""


def _plant() -> tuple[Parameter, ...]:
    arm, drive = ArmParameters(), DriveParameters()
    units = {"p1": "kg m^2", "p2": "kg m^2", "p3": "kg m^2", "l1": "m", "l2": "m"}
    rows = [Parameter(f"plant.{f.name}", units[f.name], getattr(arm, f.name), f"rigid body {f.name} (eq. 4.12-4.14)",
                      low=0.0, high=MAX_LENGTH if f.name.startswith("l") else MAX_INERTIA)
            for f in dataclasses.fields(ArmParameters)]  # fmt: skip
    rows += [
        Parameter("plant.substeps", "", 1, "integrator sub-steps per tick", "int", 1, 1024),
        Parameter(
            "plant.resolver_noise",
            "counts",
            0.0,
            "Gaussian resolver noise (standard deviation), seeded by seed",
            low=0.0,
            high=1e3,
        ),  # fmt: skip
    ]
    drive_units = {"t2c_1": "counts/(N m)", "t2c_2": "counts/(N m)", "v2c": "counts/V", "dac_min": "counts",
                   "dac_max": "counts", "tau1_max": "N m", "tau2_max": "N m", "c2r": "rad/count",
                   "velocity_per_volt": "rad/s/V", "driver_period": "s"}  # fmt: skip
    for f in dataclasses.fields(DriveParameters):
        if f.name == "driver_period":  # documented, not modelled (the velocity loop is continuous): not a setting
            continue
        value = getattr(drive, f.name)
        integral = isinstance(value, int)
        if integral:  # the D/A's ends: a 16-bit converter at most, each end on its side of zero
            lo, hi = (-(2**15), -1) if value < 0 else (1, 2**15 - 1)
        else:  # a drive, motor or resolver 100 times off its seed value is a typo, not a variation
            lo, hi = value / DRIVE_FACTOR, value * DRIVE_FACTOR
        rows.append(Parameter(f"plant.drive.{f.name}", drive_units.get(f.name, ""), value, f"drive {f.name}",
                              "int" if integral else "float", lo, hi))  # fmt: skip
    units_lugre = {"fc": "N m", "fs": "N m", "ws": "rad/s", "beta0": "N m/rad", "beta1": "N m s/rad",
                   "beta2": "N m s/rad"}  # fmt: skip
    for link, base in (("link1", LUGRE_LINK1), ("link2", LUGRE_LINK2)):
        for f in dataclasses.fields(LuGreParameters):
            low = MIN_WS if f.name == "ws" else 0.0
            rows.append(Parameter(f"plant.lugre.{link}.{f.name}", units_lugre[f.name], getattr(base, f.name),
                                  f"plant friction of {link} (Section 5.4)", low=low, high=MAX_FRICTION))  # fmt: skip
    return tuple(rows)


def _firmware() -> tuple[Parameter, ...]:
    return tuple(Parameter(v.name, "", v.initial, "firmware variable (written after the gains)", v.kind)
                 for v in VARIABLES if v.count == 1)  # fmt: skip


EXPERIMENT = _experiment()
PLANT = _plant()
FIRMWARE = _firmware()
PARAMETERS = {p.name: p for p in (*EXPERIMENT, *PLANT, *FIRMWARE)}
"""Every parameter by name."""

EXPERIMENT_NAMES = tuple(p.name for p in EXPERIMENT)
_FIRMWARE_BY_NAME = {v.name: v for v in VARIABLES if v.count == 1}


def is_known(name: str) -> bool:
    """`name` is a parameter of the table or an alias of one (no message built: canonical()'s close matches
    cost milliseconds a name, the tenth probe's 60 000 unknown names a minute)."""
    return ALIASES.get(name, name) in PARAMETERS


def canonical(name: str) -> str:
    """The table's name for `name` (aliases resolved); InputError if unknown."""
    name = ALIASES.get(name, name)
    if name not in PARAMETERS:
        from nsklab.firmware._common import unknown_name

        message = str(unknown_name(name, list(PARAMETERS)).args[0]).replace("no firmware variable", "no parameter")
        raise InputError(f"{message} (rpl run --list-parameters lists them)")
    return name


def parameter(name: str) -> Parameter:
    return PARAMETERS[canonical(name)]


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} takes a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:  # a whole number of more than 308 digits (TOML reads up to 4300)
        raise InputError(f"{name} takes a finite number, got a whole number of {len(str(abs(value)))} digits") from None
    if not math.isfinite(x):
        raise InputError(f"{name} takes a finite number, got {value!r}")
    return x


def checked(name: str, value):
    """`value` as parameter `name` takes it, or an InputError naming both:
    the one check at the boundary."""
    p = parameter(name)
    if value is None and p.optional:
        return None
    if p.kind in ("f", "i", "u"):
        return checked_input(_FIRMWARE_BY_NAME[p.name], value)  # finite, as the firmware will store it
    if p.kind == "controller":
        from nsklab.host.core.controllers import controller_flag

        controller_flag(value)
        return value
    if p.kind == "traj":
        if not isinstance(value, str) or not value:
            raise InputError(f"traj takes sin, circle or a traj.tra file name, got {value!r}")
        return value
    if p.kind == "faults":
        from nsklab.host.core.faults import parse_fault

        if not isinstance(value, (str, tuple, list)):
            raise InputError(f"faults takes fault texts (';' between two), got {value!r}")
        texts = [t for t in value.split(";")] if isinstance(value, str) else list(value)
        if not all(isinstance(t, str) for t in texts):
            raise InputError(f"faults takes fault texts, got {value!r}")
        return tuple(parse_fault(t).text for t in texts if t.strip())
    if p.kind == "choice":
        if value not in p.choices:
            raise InputError(f"{p.name} takes one of {', '.join(p.choices)}, got {value!r}")
        return value
    x = _number(p.name, value)
    if p.kind == "int":
        if x != int(x):
            raise InputError(f"{p.name} takes a whole number, got {value!r}")
        x = int(value) if isinstance(value, numbers.Integral) else int(x)  # an int exactly (a seed of 2^63 - 1)
    if (p.low is not None and x < p.low) or (p.high is not None and x > p.high):
        unit = f" {p.unit}" if p.unit else ""
        raise InputError(f"{p.name} must be {p.range_text}{unit}, got {value!r}")
    return x


def listing() -> str:
    """`rpl run --list-parameters`: name, unit, range, default, doc."""
    rows = [(p.name, p.unit, p.range_text, p.default_text, p.doc) for p in PARAMETERS.values()]
    head = ("name", "unit", "range", "default", "what")
    widths = [max(len(r[k]) for r in (*rows, head)) for k in range(4)]
    lines = ["  ".join(f"{c:<{w}}" for c, w in zip(head[:4], widths)) + "  " + head[4]]
    lines += ["  ".join(f"{c:<{w}}" for c, w in zip(r[:4], widths)) + "  " + r[4] for r in rows]
    return "\n".join(lines)


__all__ = ["ALIASES", "EXPERIMENT", "PARAMETERS", "Parameter", "SAVE_MODES", "canonical", "checked", "listing"]
