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
  - the experiment itself: the options of `rpl run` by the same names
    (``controller``, ``traj``, ``amp``, ``cycles``, ``warmup``, ``save`` ...).
Each is a row of the one parameter table (nsklab.host.core.parameters):
unit, range, default, doc.
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass

from nsklab.firmware import VARIABLES, InputError
from nsklab.host.core.controllers import controller_flag
from nsklab.host.core.parameters import EXPERIMENT, MAX_CYCLES, PARAMETERS, canonical, checked
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, ArmParameters, DriveParameters, LuGreParameters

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


def section_5_2_gains() -> tuple[tuple[str, float], ...]:
    """Section 5.2's gains in the address map's order, each the double that
    `rpl init`'s addresss.c gives (its %g text read back): the parameters
    read_parameter() writes, 0.1 s apart."""
    from nsklab.traj.cformat import g

    return tuple((v.name, float(g(SECTION_5_2[v.name]))) for v in VARIABLES if v.name in SECTION_5_2)


def parameter_names() -> list[tuple[str, str]]:
    """Every name `--set` takes, with what it is (the parameter table's doc)."""
    return [(p.name, f"{p.doc} [{p.unit}], {p.range_text}, default {p.default_text}") for p in PARAMETERS.values()]


def checked_setting(name: str, value):
    """`value` as `name` will take it, or an InputError naming both (the
    parameter table's one check)."""
    return checked(name, value)


def _default(name: str):
    return PARAMETERS[name].default


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment.  Units: amp rad, freq Hz, payload kg, payload_at s
    (into the tracking), speed times real time (None: as fast as possible).

    gains: the parameters read_parameter() writes, (name, value) in order,
    0.1 s apart (None: Section 5.2's, as `rpl init` writes them); settings:
    the `--set NAME=VALUE` pairs, firmware variables written after the gains
    and plant.* parameters (see the module docstring).
    """

    controller: str | int = _default("controller")
    traj: str = _default("traj")
    amp: float = _default("amp")
    freq: float = _default("freq")
    cycles: int = _default("cycles")
    warmup_cycles: int = _default("warmup")
    save_mode: int = _default("save")
    points: int | None = _default("points")  # VI_PTS of a traj.tra file (None: its traj.tra.json, else Rpl.c's)
    payload: float = _default("payload")
    payload_at: float | None = _default("payload_at")  # s from the start of the saved cycles
    friction: str = _default("friction")
    gains: tuple[tuple[str, float], ...] | None = None
    settings: tuple[tuple[str, float], ...] = ()
    speed: float | None = _default("speed")
    seed: int = _default("seed")  # the resolver noise generator's seed: the same spec gives the same bits
    impl: str = _default("impl")
    keep_estimates: bool = False
    hold: float = _default("hold")  # s the arm is held after tracking
    stages: tuple[str, ...] = ()  # tick stages by declaration (nsklab.host.core.stages.parse_stage)
    raw_controller: bool = False  # a controlflag number no law has, written as the DSP would take it

    def __post_init__(self):
        for p in EXPERIMENT:
            value = getattr(self, p.field)
            if p.kind == "int" and not (value is None and p.optional):
                if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                    raise InputError(f"{p.name} must be a whole number, got {value!r}")
            checked(p.name, value)
        controller_flag(self.controller, raw=self.raw_controller)
        if self.cycles + self.warmup_cycles > MAX_CYCLES:
            raise InputError(f"cycles + warmup must be at most {MAX_CYCLES} (VF_CYCNUM is a float32)")
        for name, value in self.settings:
            checked(name, value)
        for name, value in self.gains or ():
            if name not in _SCALARS:
                raise InputError(f"gains: no firmware variable {name!r}")
            checked(name, value)
        if not isinstance(self.stages, tuple):
            raise InputError(f"stages is a tuple of declarations, got {self.stages!r}")
        from nsklab.host.core.stages import parse_stage

        for text in self.stages:
            parse_stage(text)
        if self.payload_at is not None or self.payload:
            self.arm_parameters().with_payload(self.payload)  # a payload the arm can take

    # -- building ------------------------------------------------------------------------
    def with_settings(self, pairs) -> ExperimentSpec:
        """A copy with NAME=VALUE pairs applied: experiment fields by name,
        everything else (checked) into `settings`, later pairs winning."""
        fields, settings = {}, dict(self.settings)
        for name, value in pairs:
            name = canonical(name)
            p = PARAMETERS[name]
            if p.field is not None:
                fields[p.field] = checked(name, value)
            else:
                settings[name] = checked(name, value)
        return dataclasses.replace(self, settings=tuple(settings.items()), **fields)

    @property
    def controller_flag(self) -> int:
        return controller_flag(self.controller)

    def firmware_settings(self) -> list[tuple[str, float]]:
        return [(n, v) for n, v in self.settings if not n.startswith("plant.")]

    def plant_settings(self) -> dict[str, float]:
        return {n: v for n, v in self.settings if n.startswith("plant.")}

    def arm_parameters(self) -> ArmParameters:
        """The rigid body of this experiment (before any payload)."""
        plant = self.plant_settings()
        return ArmParameters(**{n: plant[f"plant.{n}"] for n in _ARM_FIELDS if f"plant.{n}" in plant})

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
        }
