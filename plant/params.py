"""Parameters of the NSK arm, its drives and resolvers, as frozen dataclasses.

Every default cites the seed (thesis) section or equation it comes from; the
few the seed does not give are marked "assumed" with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nsklab.firmware import C2R, LINK_LENGTHS, T2C, V2C, InputError  # the lab's constants, as servo.c declares them


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class ArmParameters:
    """Rigid-body parameters of the two-link planar arm (eq. 4.12-4.20).

    p1, p2, p3 : kg m^2
        Coupled inertia parameters of M(q) (eq. 4.14); defaults are the
        seed's nominal values (servo.c ``p1=3.4, p2=0.4, p3=0.3``).
    l1, l2 : m
        Link lengths, 14.5 in and 9.5 in (servo.c ``l1``, ``l2``).
    """

    p1: float = 3.4
    p2: float = 0.4
    p3: float = 0.3
    l1: float = LINK_LENGTHS[0]  # servo.c's l1 (the C's table, one source)
    l2: float = LINK_LENGTHS[1]

    def __post_init__(self):
        for name in ("p1", "p2", "l1", "l2"):
            _positive(f"plant.{name}", getattr(self, name))  # the parameter table's name of it (rpl --set, sweeps)
        _non_negative("plant.p3", self.p3)
        # M(q) is positive definite for every q2 iff p2 > 0 and
        # min over q2 of det M = p1 p2 - p2^2 - p3^2 > 0 (and then p1 > 2 p3 follows)
        if self.p1 * self.p2 - self.p2**2 - self.p3**2 <= 0 or self.p1 - 2 * self.p3 <= 0:
            raise InputError(
                f"plant.p1={self.p1}, plant.p2={self.p2}, plant.p3={self.p3}: M(q) is not positive definite for "
                "every q (need p1*p2 - p2**2 - p3**2 > 0)"
            )

    def with_payload(self, mass: float) -> ArmParameters:
        """A point mass [kg] at the end effector, as the seed's MATLAB adds it:
        p1 += m (l1^2 + l2^2), p2 += m l2^2, p3 += m l1 l2 (eq. 4.18-4.20)."""
        _non_negative("payload mass", mass)
        return ArmParameters(
            p1=self.p1 + mass * (self.l1**2 + self.l2**2),
            p2=self.p2 + mass * self.l2**2,
            p3=self.p3 + mass * self.l1 * self.l2,
            l1=self.l1,
            l2=self.l2,
        )


@dataclass(frozen=True)
class DriveParameters:
    """D/A converters, NSK drivers and resolvers (Section 4.1).

    t2c_1, t2c_2 : D/A counts per N m (servo.c ``t2c_1``, ``t2c_2``).
    v2c : D/A counts per volt; the 12-bit D/A spans +-10 V (servo.c ``v2c``).
    dac_min, dac_max : counts; 12 bits, -2048 .. 2047.
    tau1_max, tau2_max : N m; the Megatorque motors' limits (245 and 40 N m).
    c2r : rad per resolver count (servo.c ``c2r``).
    velocity_per_volt : rad/s per volt of the velocity-mode command.  Assumed:
        +-10 V commands +-3 rad/s (the seed gives no figure).
    velocity_kp_1, velocity_kp_2 : N m per rad/s; velocity-mode proportional
        gains.  Assumed: a 50 Hz velocity loop on each link's own inertia
        (kp = J * 2 pi * 50 with J1 = p1 + 2 p3, J2 = p2).
    velocity_ki_1, velocity_ki_2 : N m per rad; integral gains, assumed at a
        5 Hz corner (ki = kp * 2 pi * 5).
    driver_period : s; the driver's velocity-loop period, 550 us (4.1.1).
    """

    t2c_1: float = T2C[0]
    t2c_2: float = T2C[1]
    v2c: float = V2C
    dac_min: int = -2048
    dac_max: int = 2047
    tau1_max: float = 245.0
    tau2_max: float = 40.0
    c2r: float = C2R
    velocity_per_volt: float = 0.3
    velocity_kp_1: float = 4.0 * 2 * math.pi * 50
    velocity_kp_2: float = 0.4 * 2 * math.pi * 50
    velocity_ki_1: float = 4.0 * 2 * math.pi * 50 * 2 * math.pi * 5
    velocity_ki_2: float = 0.4 * 2 * math.pi * 50 * 2 * math.pi * 5
    driver_period: float = 550e-6

    def __post_init__(self):
        for name in ("t2c_1", "t2c_2", "v2c", "tau1_max", "tau2_max", "c2r", "velocity_per_volt", "driver_period"):
            _positive(name, getattr(self, name))
        for name in ("velocity_kp_1", "velocity_kp_2", "velocity_ki_1", "velocity_ki_2"):
            _non_negative(name, getattr(self, name))
        if not self.dac_min < 0 < self.dac_max:
            raise InputError(f"dac_min < 0 < dac_max required, got {self.dac_min}, {self.dac_max}")


@dataclass(frozen=True)
class LuGreParameters:
    """LuGre friction of one joint (eq. 2.17, 5.13-5.15).

    fc : N m, Coulomb level.   fs : N m, stiction level (fs >= fc).
    ws : rad/s, Stribeck velocity.   beta0 : N m/rad, bristle stiffness.
    beta1 : N m s/rad, bristle damping.   beta2 : N m s/rad, viscous.

    The seed identifies fc, beta2, fs, ws, beta0 (Section 5.4) but not beta1.
    Assumed: beta1 = sqrt(beta0 * J) with J the link's own inertia at q2 = 0
    (J1 = p1 + 2 p3 = 4.0, J2 = p2 = 0.4 kg m^2), i.e. damping ratio 0.5 of
    the pre-sliding oscillation sqrt(beta0 / J) -- the convention of Canudas
    de Wit et al. (1995, sigma1 = sqrt(sigma0) for unit mass): the bristles
    ring down within a few cycles at rest without adding much damping when
    sliding.
    """

    fc: float
    fs: float
    ws: float
    beta0: float
    beta1: float
    beta2: float

    def __post_init__(self):
        for name in ("fc", "fs", "ws", "beta0"):
            _positive(name, getattr(self, name))
        for name in ("beta1", "beta2"):
            _non_negative(name, getattr(self, name))
        if self.fs < self.fc:
            raise InputError(f"fs ({self.fs}) must not be below fc ({self.fc}): stiction is at least Coulomb")


# Section 5.4, identified values; beta1 as documented above.
LUGRE_LINK1 = LuGreParameters(fc=1.857, fs=11.0, ws=0.14, beta0=3410.0, beta1=math.sqrt(3410.0 * 4.0), beta2=1.9291)
LUGRE_LINK2 = LuGreParameters(fc=0.7805, fs=1.6, ws=0.096, beta0=838.0, beta1=math.sqrt(838.0 * 0.4), beta2=0.38)
