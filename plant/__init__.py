"""The NSK Megatorque two-link arm in counts: rigid body (eq. 4.12-4.14),
friction models (Chapter 2, Section 5.4), drives and resolvers (Section 4.1).

>>> from plant import NSKArm
>>> arm = NSKArm()             # seed defaults, LuGre, torque mode, q = qd = 0
>>> arm.step(100, -20)         # D/A counts held for one 2 ms tick
>>> arm.counts()               # resolver counts
"""

from nsklab.plant.arm import TS, ArmState, NSKArm, PlantError
from nsklab.plant.friction import MODELS
from nsklab.plant.params import LUGRE_LINK1, LUGRE_LINK2, ArmParameters, DriveParameters, LuGreParameters

__all__ = [
    "MODELS",
    "TS",
    "ArmParameters",
    "ArmState",
    "DriveParameters",
    "LUGRE_LINK1",
    "LUGRE_LINK2",
    "LuGreParameters",
    "NSKArm",
    "PlantError",
]
