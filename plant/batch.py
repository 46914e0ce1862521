"""N NSK arms stepped together: each instance with its own parameters (p1-p3
and payload, friction model and per-link friction parameters, drive,
each giving the bits of its own NSKArm.

Instances in torque mode with no friction, Dahl or LuGre -- the sweeps' case -- are stepped by one C call
(plant/arm_batch.c, the scalar arm's fast path operation for operation,
libm's exp/sin/cos as Python's math: bit-equal, where numpy's vectorised exp
would round differently and by an array's layout); every other instance
(static or Bliman-Sorine friction, velocity mode) steps its
own NSKArm, so a batch takes any mix and every instance keeps its NSKArm's
bits.

>>> arms = [NSKArm(friction="lugre", arm=ArmParameters(p1=p)) for p in (3.2, 3.4, 3.6)]
>>> batch = ArmBatch(arms)
>>> batch.step(u)          # u: (N, 2) D/A counts held for one tick
>>> batch.counts()         # (N, 2) resolver counts
"""

from __future__ import annotations

import math

import numpy as np

from nsklab.firmware import TS
from nsklab.plant import friction as friction_models
from nsklab.plant._arm_batch import ffi, lib
from nsklab.plant.arm import NSKArm

_MODELS = {"none": lib.ARM_NONE, "dahl": lib.ARM_DAHL, "lugre": lib.ARM_LUGRE}


def in_c(arm: NSKArm) -> bool:
    """The arm steps in C: no friction, Dahl or LuGre, torque mode, no torque hook."""
    return arm.friction_name in _MODELS and arm.mode == "torque" and arm.torque_hook is None


class ArmBatch:
    """`arms`, stepped together; their states live here until :meth:`sync`.
    The arms' payload schedules (NSKArm.schedule_payload) are the ones they
    have when the batch is made; later payload changes go through
    :meth:`set_payload`."""

    def __init__(self, arms):
        self.arms = list(arms)
        self.n = len(self.arms)
        self.fast = np.array([in_c(a) for a in self.arms], dtype=bool)
        self._fast_index = np.flatnonzero(self.fast)
        self._slow_index = np.flatnonzero(~self.fast)
        m = len(self._fast_index)
        self._params = ffi.new("arm_params[]", max(m, 1))
        self._states = ffi.new("arm_state[]", max(m, 1))
        for k, j in enumerate(self._fast_index):
            self._load(k, self.arms[j])
        # arm_state as numpy sees it: q1 q2 v1 v2 z1 z2 tau1 tau2, saturations, bad, the cached cos/sin of q2
        layout = np.dtype([("x", np.float64, 8), ("saturations", np.int64), ("bad", np.int32),
                           ("trig_ok", np.int32), ("trig", np.float64, 3)])  # fmt: skip
        assert layout.itemsize == ffi.sizeof("arm_state")
        self._records = np.frombuffer(ffi.buffer(self._states), dtype=layout)
        self._state_words = self._records["x"]
        self._u = np.zeros((max(m, 1), 2), dtype=np.int32)
        self._u_c = ffi.from_buffer("int32_t[]", self._u)
        self.ticks = self.arms[0].ticks if self.arms else 0
        # the C instances whose arm has payload steps to come (NSKArm.schedule_payload
        # before the batch is made): step() looks at these only, not at every arm
        self._scheduled = [k for k, j in enumerate(self._fast_index) if self.arms[j]._payload_schedule]
        c2r = {a.drive.c2r for a in self.arms}
        self._c2r = np.array([a.drive.c2r for a in self.arms])
        self._uniform_c2r = c2r.pop() if len(c2r) == 1 else None

    def _load(self, k: int, arm: NSKArm) -> None:
        p, s = self._params[k], self._states[k]
        self._load_params(k, arm)
        d = arm.drive
        p.t2c_1, p.t2c_2, p.tau1_max, p.tau2_max = d.t2c_1, d.t2c_2, d.tau1_max, d.tau2_max
        p.dac_min, p.dac_max = d.dac_min, d.dac_max
        p.model = _MODELS[arm.friction_name]
        p.substeps = arm.substeps
        self._load_friction(k, arm)
        s.q1, s.q2, s.v1, s.v2 = arm._q1, arm._q2, arm._v1, arm._v2
        s.z1 = arm.friction[0].x if arm.friction[0].dynamic else 0.0
        s.z2 = arm.friction[1].x if arm.friction[1].dynamic else 0.0
        s.tau1, s.tau2 = arm.tau
        s.saturations, s.bad, s.trig_ok = arm.saturations, 0, 0

    def _load_friction(self, k: int, arm: NSKArm) -> None:
        """Each link's friction parameters of `arm` into C instance k."""
        p = self._params[k]
        for j, f in enumerate(arm.friction):
            if isinstance(f, friction_models.LuGre):
                lp = f.p
                p.fc[j], p.fs[j], p.ws[j], p.beta0[j], p.beta1[j], p.beta2[j] = (
                    lp.fc, lp.fs, lp.ws, lp.beta0, lp.beta1, lp.beta2)  # fmt: skip
                p.stribeck[j], p.inv_ws2[j] = f._stribeck, f._inv_ws2  # the model's own invariants, its bits
            elif isinstance(f, friction_models.Dahl):
                p.fc[j], p.beta0[j], p.beta1[j] = f.fc, f.sigma, 0.0

    def _load_params(self, k: int, arm: NSKArm) -> None:
        p = self._params[k]
        p.p1, p.p2, p.p3 = arm.params.p1, arm.params.p2, arm.params.p3

    # -- one tick ---------------------------------------------------------------------------
    def counts(self) -> np.ndarray:
        """(N, 2) resolver counts, round(q / c2r) as each NSKArm.counts() gives them."""
        out = np.empty((self.n, 2), dtype=np.int64)
        m = len(self._fast_index)
        if m == self.n and self._uniform_c2r is not None:  # every arm in C: the counts in C too
            lib.arm_counts_batch(self._states, m, self._uniform_c2r, ffi.from_buffer("int64_t[]", out))
            return out
        if m:
            q = self._state_words[: len(self._fast_index), 0:2]
            c2r = self._uniform_c2r if self._uniform_c2r is not None else self._c2r[self._fast_index, None]
            with np.errstate(invalid="ignore"):
                x = np.nan_to_num(np.rint(q / c2r), nan=0.0)  # Python's round(): half to even, as rint
            out[self._fast_index] = np.clip(x, -(2.0**31), 2.0**31 - 1)  # the counts' 32-bit register
        for j in self._slow_index:
            out[j] = self.arms[j].counts()
        return out

    def step(self, u) -> None:
        """Hold D/A counts u (N, 2) for one 2 ms tick on every arm."""
        u = np.asarray(u)
        t = self.ticks * TS
        for k in self._scheduled:  # payload steps, as NSKArm.step() takes them
            arm = self.arms[self._fast_index[k]]
            if arm._payload_schedule and arm._payload_schedule[0][0] <= t + 1e-12:
                while arm._payload_schedule and arm._payload_schedule[0][0] <= t + 1e-12:
                    arm.set_payload(arm._payload_schedule.pop(0)[1])
                self._load_params(k, arm)
        if self._scheduled and not all(self.arms[self._fast_index[k]]._payload_schedule for k in self._scheduled):
            self._scheduled = [k for k in self._scheduled if self.arms[self._fast_index[k]]._payload_schedule]
        m = len(self._fast_index)
        if m:
            self._u[:m] = u if m == self.n else u[self._fast_index]
            lib.arm_step_batch(self._params, self._states, m, self._u_c, TS)
        for j in self._slow_index:
            self.arms[j].step(int(u[j, 0]), int(u[j, 1]))
        self.ticks += 1

    def state_of(self, j: int) -> tuple[float, float, float, float]:
        """(q1, q2, qd1, qd2) of instance j [rad, rad/s] now."""
        k = np.flatnonzero(self._fast_index == j)
        if len(k):
            x = self._state_words[int(k[0])]
            return float(x[0]), float(x[1]), float(x[2]), float(x[3])
        a = self.arms[j]
        return a._q1, a._q2, a._v1, a._v2

    def scale_friction(self, j: int, factor: float) -> None:
        """Instance j's LuGre force levels times `factor` from the next step on (NSKArm.scale_friction)."""
        arm = self.arms[j]
        k = np.flatnonzero(self._fast_index == j)
        if len(k):  # the C instance holds the state: give it back to the arm, scale, load the parameters again
            x = self._state_words[int(k[0])]
            if arm.friction[0].dynamic:
                arm.friction[0].x, arm.friction[1].x = float(x[4]), float(x[5])
        arm.scale_friction(factor)
        if len(k):
            self._load_friction(int(k[0]), arm)

    def set_payload(self, j: int, kg: float) -> None:
        """Instance j's payload [kg] from the next step on (NSKArm.set_payload)."""
        arm = self.arms[j]
        arm.set_payload(kg)
        k = np.flatnonzero(self._fast_index == j)
        if len(k):
            self._load_params(int(k[0]), arm)

    # -- state -------------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        out = np.empty((self.n, 2))
        out[self._fast_index] = self._state_words[: len(self._fast_index), 0:2]
        for j in self._slow_index:
            out[j] = self.arms[j].q
        return out

    @property
    def saturations(self) -> np.ndarray:
        out = np.zeros(self.n, dtype=np.int64)
        out[self._fast_index] = self._records["saturations"][: len(self._fast_index)]
        for j in self._slow_index:
            out[j] = self.arms[j].saturations
        return out

    @property
    def broken(self) -> np.ndarray:
        """(N,) bool: the instance's state stopped being finite."""
        out = np.zeros(self.n, dtype=bool)
        out[self._fast_index] = self._records["bad"][: len(self._fast_index)] != 0
        for j in self._slow_index:
            a = self.arms[j]
            out[j] = not all(math.isfinite(x) for x in (a._q1, a._q2, a._v1, a._v2))
        return out

    def sync(self) -> list[NSKArm]:
        """Write the C instances' states back into their NSKArms; returns them."""
        for k, j in enumerate(self._fast_index):
            arm, s = self.arms[j], self._states[k]
            arm._q1, arm._q2, arm._v1, arm._v2 = s.q1, s.q2, s.v1, s.v2
            if arm.friction[0].dynamic:
                arm.friction[0].x, arm.friction[1].x = s.z1, s.z2
            arm.tau, arm.saturations = (s.tau1, s.tau2), int(s.saturations)
            arm.ticks, arm.t = self.ticks, self.ticks * TS
        return self.arms
