"""An experiment as data: one frozen spec that `rpl run`, the report and the
sweeps take, and the one way to name any parameter (`--set NAME=VALUE`).

Names (``rpl run --list-parameters`` prints them all):
  - a firmware scalar by its seed name (``VF_kp1``, ``VF_Fc1``, ``VI_PTS``):
    written after the gains, checked as the firmware will store it;
  - the plant: ``plant.p1``, ``plant.p2``, ``plant.p3``, ``plant.l1``,
    ``plant.l2`` [kg m^2, m], ``plant.payload`` [kg], ``plant.payload_at``
    [s], ``plant.substeps``, ``plant.resolver_noise`` [counts],
    ``plant.drive.<field>`` (t2c_1, tau1_max, ...), and
    ``plant.lugre.link1.<fc|fs|ws|beta0|beta1|beta2>`` (and ``link2``), the
    plant's friction parameters whatever its model takes from them;
  - the experiment itself: ``controller``, ``traj``, ``payload``,
    ``friction``, ``cycles``, ``save_mode``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from nsklab.firmware import SAVE_LAYOUTS, VARIABLES, FirmwareError
from nsklab.firmware._common import checked_value
from nsklab.host.core.controllers import controller_flag
from nsklab.host.core.executive import Pacer
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, MODELS, ArmParameters, DriveParameters, LuGreParameters

# Section 5.2's gains and initial estimates, as an addresss.c gives them.
SECTION_5_2 = {
    "VF_kp1": 85 * 24, "VF_kp2": 18 * 4, "VF_kd1": 1.9 * 24, "VF_kd2": 1.9 * 4,  # servo.c's PD gains
    "VF_lamap1": 15, "VF_lamap2": 15, "VF_lamai1": 0, "VF_lamai2": 0,  # Lambda_p = diag(15, 15)
    "VF_Fv1": 100, "VF_Fv2": 25,  # Lambda_v = diag(100, 25)
    "VF_gAmmap1": 1, "VF_gAmmap2": 0.2, "VF_gAmmap3": 0.2,  # Gamma = diag(1, 0.2, 0.2)
    "VF_gAmmaf1": 1, "VF_gAmmaf2": 1, "VF_gAmmag1": 1, "VF_gAmmag2": 1,  # Gamma_fs = diag(1, 1, 1, 1)
    "VF_gamma01": 100, "VF_gamma02": 25, "VF_gamma11": 100, "VF_gamma12": 25,  # Gamma_0, Gamma_1
    "VF_gamma31": 100, "VF_gamma32": 25,  # Gamma_3 = diag(100, 25)
    "VF_p1": 1.7, "VF_p2": 0.5, "VF_p3": 0.5,  # beta_hat(0)
}  # fmt: skip

_SCALARS = {v.name: v for v in VARIABLES if v.count == 1}
_ARM_FIELDS = tuple(f.name for f in dataclasses.fields(ArmParameters))
_DRIVE_FIELDS = tuple(f.name for f in dataclasses.fields(DriveParameters))
_LUGRE_FIELDS = tuple(f.name for f in dataclasses.fields(LuGreParameters))
MAX_CYCLES = 2**24  # VF_CYCNUM is a float32: whole numbers are exact up to 2^24

_EXPERIMENT_FIELDS = {"controller", "traj", "payload", "friction", "cycles", "save_mode"}
_PLANT_SCALARS = {"plant.payload": "payload", "plant.payload_at": "payload_at"}


def section_5_2_gains() -> tuple[tuple[str, float], ...]:
    """Section 5.2's gains in the address map's order, each the double that
    `rpl init`'s addresss.c gives (its %g text read back): the parameters
    read_parameter() writes, 0.1 s apart."""
    from nsklab.traj.cformat import g

    return tuple((v.name, float(g(SECTION_5_2[v.name]))) for v in VARIABLES if v.name in SECTION_5_2)


def parameter_names() -> list[tuple[str, str]]:
    """Every name `--set` takes, with what it is (default or kind)."""
    rows = [(name, f"experiment: {what}") for name, what in (
        ("controller", "PD, CT, AC, ACS, ACD, CTL or a controlflag number"), ("traj", "sin, circle or a traj.tra"),
        ("payload", "kg at the end effector"), ("friction", "plant friction model: " + ", ".join(MODELS)),
        ("cycles", "saved cycles"), ("save_mode", f"save mode 0-{len(SAVE_LAYOUTS) - 1}"))]  # fmt: skip
    arm, drive = ArmParameters(), DriveParameters()
    rows += [(f"plant.{n}", f"plant rigid body, default {getattr(arm, n):g}") for n in _ARM_FIELDS]
    rows += [("plant.payload", "kg, default 0"), ("plant.payload_at", "s into the run, default: from the start")]
    rows += [("plant.substeps", "integrator sub-steps per tick, default 1"),
             ("plant.resolver_noise", "counts (standard deviation), default 0")]  # fmt: skip
    rows += [(f"plant.drive.{n}", f"drive, default {getattr(drive, n):g}") for n in _DRIVE_FIELDS]
    for link, p in (("link1", LUGRE_LINK1), ("link2", LUGRE_LINK2)):
        rows += [(f"plant.lugre.{link}.{n}", f"plant friction, default {getattr(p, n):g}") for n in _LUGRE_FIELDS]
    kinds = {"f": "float32", "i": "int32", "u": "uint32"}
    rows += [(v.name, f"firmware {kinds[v.kind]}, initial {v.initial:g}") for v in _SCALARS.values()]
    return rows


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ValueError(f"{name} takes a finite number, got {value!r}")
    return float(value)


def checked_setting(name: str, value) -> float:
    """`value` as `name` will take it, or a ValueError naming both."""
    if name in _SCALARS:
        try:
            return checked_value(_SCALARS[name], value)
        except (TypeError, FirmwareError) as exc:
            raise ValueError(str(exc)) from None
    if not name.startswith("plant."):
        from nsklab.firmware._common import unknown_name

        raise ValueError(str(unknown_name(name, [n for n, _ in parameter_names()]).args[0]).replace(
            "no firmware variable", "no parameter"))  # fmt: skip
    parts = name.split(".")
    if name == "plant.substeps":
        if (isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value)
                or value != int(value) or not 1 <= value <= 1024):  # fmt: skip
            raise ValueError(f"plant.substeps takes a whole number from 1 to 1024, got {value!r}")
        return int(value)
    known = (
        (len(parts) == 2 and parts[1] in (*_ARM_FIELDS, "resolver_noise"))
        or (len(parts) == 3 and parts[1] == "drive" and parts[2] in _DRIVE_FIELDS)
        or (len(parts) == 4 and parts[1] == "lugre" and parts[2] in ("link1", "link2") and parts[3] in _LUGRE_FIELDS)
    )
    if not known:
        raise ValueError(f"no plant parameter {name!r} (rpl run --list-parameters lists them)")
    return _finite(name, value)


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment.  Units: amp rad, freq Hz, payload kg, payload_at s
    (into the tracking), speed times real time (None: as fast as possible).

    gains: the parameters read_parameter() writes, (name, value) in order,
    0.1 s apart (None: Section 5.2's, as `rpl init` writes them); settings:
    the `--set NAME=VALUE` pairs, firmware variables written after the gains
    and plant.* parameters (see the module docstring).
    """

    controller: str | int = "ACD"
    traj: str = "sin"
    amp: float = 0.8
    freq: float = 0.2
    cycles: int = 6
    warmup_cycles: int = 0
    save_mode: int = 5
    points: int | None = None  # VI_PTS of a traj.tra file (None: its traj.tra.json, else Rpl.c's 2000)
    payload: float = 0.0
    payload_at: float | None = None
    friction: str = "lugre"
    gains: tuple[tuple[str, float], ...] | None = None
    settings: tuple[tuple[str, float], ...] = ()
    speed: float | None = None
    seed: int | None = 0  # the resolver noise generator's seed: the same spec gives the same bits
    impl: str = "c"
    keep_estimates: bool = False

    def __post_init__(self):
        controller_flag(self.controller)
        for name in ("cycles", "warmup_cycles", "save_mode"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ValueError(f"{name} must be a whole number, got {value!r}")
        if not (1 <= self.cycles and 0 <= self.warmup_cycles and self.cycles + self.warmup_cycles <= MAX_CYCLES):
            raise ValueError(
                f"cycles must be 1 to {MAX_CYCLES} in all (VF_CYCNUM is a float32), warmup_cycles >= 0; "
                f"got {self.cycles}, {self.warmup_cycles}"
            )
        if self.points is not None and (isinstance(self.points, bool) or not isinstance(self.points, numbers.Integral)
                                        or not 2 <= self.points <= 2503):  # fmt: skip
            raise ValueError(f"points must be a whole number 2-2503 (the firmware's tables), got {self.points!r}")
        if self.save_mode not in SAVE_LAYOUTS:
            raise ValueError(f"save mode must be 0-{len(SAVE_LAYOUTS) - 1}, got {self.save_mode}")
        if self.friction not in MODELS:
            raise ValueError(f"unknown friction model {self.friction!r}; choose one of {', '.join(MODELS)}")
        _finite("amp", self.amp)
        _finite("freq", self.freq)
        if _finite("payload", self.payload) < 0:
            raise ValueError(f"payload must be >= 0 kg, got {self.payload!r}")
        if self.payload_at is not None and _finite("payload_at", self.payload_at) < 0:
            raise ValueError(f"payload_at must be >= 0 s, got {self.payload_at!r}")
        if self.speed is not None:
            Pacer(self.speed)  # the executive's bounds: one check
        if self.impl not in ("c", "reference"):
            raise ValueError(f"unknown firmware implementation {self.impl!r}: c or reference")
        for name, value in self.settings:
            checked_setting(name, value)
        for name, value in self.gains or ():
            if name not in _SCALARS:
                raise ValueError(f"gains: no firmware variable {name!r}")
            checked_setting(name, value)

    # -- building ------------------------------------------------------------------------
    def with_settings(self, pairs) -> ExperimentSpec:
        """A copy with NAME=VALUE pairs applied: experiment fields by name,
        everything else (checked) into `settings`, later pairs winning."""
        fields, settings = {}, dict(self.settings)
        for name, value in pairs:
            if name in _EXPERIMENT_FIELDS:
                fields[name] = value
            elif name in _PLANT_SCALARS:
                fields[_PLANT_SCALARS[name]] = _finite(name, value)
            else:
                settings[name] = checked_setting(name, value)
        return dataclasses.replace(self, settings=tuple(settings.items()), **fields)

    @property
    def controller_flag(self) -> int:
        return controller_flag(self.controller)

    def firmware_settings(self) -> list[tuple[str, float]]:
        return [(n, v) for n, v in self.settings if not n.startswith("plant.")]

    def plant_settings(self) -> dict[str, float]:
        return {n: v for n, v in self.settings if n.startswith("plant.")}

    def arm_kwargs(self) -> dict:
        """NSKArm(**kwargs) of this experiment (payload_at aside: it is a schedule)."""
        plant = self.plant_settings()
        arm = {n: plant[f"plant.{n}"] for n in _ARM_FIELDS if f"plant.{n}" in plant}
        drive = {n: plant[f"plant.drive.{n}"] for n in _DRIVE_FIELDS if f"plant.drive.{n}" in plant}
        links = []
        for link, base in (("link1", LUGRE_LINK1), ("link2", LUGRE_LINK2)):
            changed = {n: plant[f"plant.lugre.{link}.{n}"] for n in _LUGRE_FIELDS if f"plant.lugre.{link}.{n}" in plant}
            links.append(dataclasses.replace(base, **changed) if changed else base)
        return {
            "friction": self.friction,
            "substeps": int(plant.get("plant.substeps", 1)),
            "arm": ArmParameters(**arm) if arm else None,
            "drive": DriveParameters(**{**dataclasses.asdict(DriveParameters()), **drive}) if drive else None,
            "lugre": tuple(links),
            "payload": self.payload if self.payload_at is None else 0.0,
            "resolver_noise": float(plant.get("plant.resolver_noise", 0.0)),
            "seed": self.seed,
        }
