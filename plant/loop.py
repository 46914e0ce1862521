"""One arm and its controller for many ticks in one C call
(plant/closed_loop.c): the host engine's tick at N = 1 when no Python stage
needs the ticks.  The controller is anything with a C tick function
``void tick(struct servo_state *, int32_t pos1, int32_t pos2)`` and 32-bit
words at known offsets (the firmware's servo_tick and its variable table);
the plant library never links against it.

>>> loop = ArmLoop(arm)               # arm: an NSKArm that ArmLoop.takes(arm)
>>> loop.load()                       # the arm's state and parameters into C
>>> ran = loop.run(tick, state, words, n, io)
>>> loop.store(ran)                   # the C state back into the arm, ran ticks later
"""

from __future__ import annotations

from nsklab.firmware import TS
from nsklab.plant._arm_batch import ffi, lib
from nsklab.plant.arm import NSKArm
from nsklab.plant.batch import ArmBatch, in_c

RAN, RULE, PLANT, UNTIL = lib.ARM_LOOP_RAN, lib.ARM_LOOP_RULE, lib.ARM_LOOP_PLANT, lib.ARM_LOOP_UNTIL
"""arm_loop.stop: every tick ran; the safety rule fired on the last one (its
plant step not taken); the plant's state stopped being finite on it (the
state put back to before that step); the `until` conditions hold after the
last one."""
WORD_KINDS = {"f": lib.ARM_WORD_F, "i": lib.ARM_WORD_I, "u": lib.ARM_WORD_U}
OPS = {"<=": lib.ARM_LE, "<": lib.ARM_LT, ">=": lib.ARM_GE, ">": lib.ARM_GT, "==": lib.ARM_EQ}


class ArmLoop:
    """The C copy of one NSKArm, for closed-loop runs of many ticks."""

    @staticmethod
    def takes(arm: NSKArm) -> bool:
        """The arm steps in C (ArmBatch's models, torque mode, no torque hook)
        and has no payload scheduled inside the ticks."""
        return in_c(arm) and not arm._payload_schedule

    def __init__(self, arm: NSKArm):
        self.arm = arm
        self._batch = ArmBatch([arm])  # its params and state: one instance of arm_step_batch's
        self.params, self.state = self._batch._params, self._batch._states

    def load(self) -> None:
        """The arm's state and parameters (payload, friction, drive) into C."""
        self._batch._load(0, self.arm)

    def run(self, tick, controller, words, n: int, io) -> int:
        """Up to n ticks (see plant/closed_loop.c); returns the ticks whose
        plant step was taken (io.stop says why it stopped early)."""
        return lib.arm_closed_loop(tick, controller, words, self.params, self.state, n, TS, io)

    def store(self, ran: int) -> None:
        """The C state back into the arm, `ran` ticks after load()."""
        arm, s = self.arm, self.state[0]
        arm._q1, arm._q2, arm._v1, arm._v2 = s.q1, s.q2, s.v1, s.v2
        if arm.friction[0].dynamic:
            arm.friction[0].x, arm.friction[1].x = s.z1, s.z2
        arm.saturations = int(s.saturations)
        if ran:
            arm.tau = (s.tau1, s.tau2)
            arm.ticks += ran
            arm.t = arm.ticks * TS


def new_io():
    """A fresh arm_loop (all fields zero, pointers NULL)."""
    return ffi.new("arm_loop *")


def new_words():
    return ffi.new("arm_loop_words *")


__all__ = ["OPS", "PLANT", "RAN", "RULE", "UNTIL", "WORD_KINDS", "ArmLoop", "new_io", "new_words", "ffi"]
