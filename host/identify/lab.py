"""The identification bench: the emulated arm driven as the lab would drive
it for an identification experiment, and the signal processing of the log.

One link is excited, the other held at zero by the firmware's PID
(Host_Trigger 0, controlflag 10); the excited link's D/A counts are replaced
by an open-loop torque sequence through an actuator stage, or (slow motion)
the firmware's PD tracks a constant-velocity trajectory on it.  What is
logged is what the lab could log: the resolver counts every 2 ms and the
D/A counts the drive got (torque = u / t2c).  Velocities and accelerations
come from the counts by a Savitzky-Golay filter (the low-pass smoothing the
seed suggests for finite differences).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import C2R, PTS, T2C, TS, Firmware
from nsklab.host.core.executive import Executive
from nsklab.host.core.recording import HostInput
from nsklab.host.core.spec import section_5_2_gains
from nsklab.host.core.stages import ResolverNoise
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, ArmParameters, NSKArm

_NOMINAL = ArmParameters()
NOMINAL_J = (_NOMINAL.p1 + 2 * _NOMINAL.p3, _NOMINAL.p2)
"""kg m^2: each link's own inertia with the other at q2 = 0 (p1 + 2 p3, p2),
the nominal values the seed's identification divides by."""


@dataclass
class Log:
    """Counts and applied torque of one experiment on one link."""

    link: int  # 1 or 2
    q: np.ndarray  # rad, from the counts
    tau: np.ndarray  # N m the excited link's drive applied (u / t2c)
    q_held: np.ndarray  # rad, the held link's counts

    @property
    def t(self) -> np.ndarray:
        return np.arange(len(self.q)) * TS


class _Excitation:
    """Actuator stage: link `link`'s D/A counts from `torque(n)` [N m]."""

    def __init__(self, link: int, torque):
        self.link, self.torque, self.start, self.applied = link, torque, None, []

    def __call__(self, tick, u1, u2):
        if self.start is None:
            self.start = tick
        tau = self.torque(tick - self.start)
        u = int(round(tau * T2C[self.link - 1]))
        self.applied.append(u)
        return (u, u2) if self.link == 1 else (u1, u)


class _Counts:
    """Sensor stage that logs the counts the firmware gets."""

    def __init__(self):
        self.counts = []

    def __call__(self, tick, p1, p2):
        self.counts.append((p1, p2))
        return p1, p2


HOLD_STIFFER = 10.0
"""The held link's PID gain kp times this (kd times its square root): the
reaction of the excited link must not swing the held one, whose motion the
seed's equations leave out (they divide by the excited link's J alone)."""


def bench(lugre=(LUGRE_LINK1, LUGRE_LINK2), noise: float = 0.0, seed: int = 0, link: int = 1) -> Executive:
    """Firmware + arm at rest at q = 0, Section 5.2's gains, PID holding both
    links, the one that is not identified (`link` is) held stiffer."""
    ex = Executive(Firmware(), NSKArm(friction="lugre", lugre=tuple(lugre)))
    other = 3 - link
    for name, value in section_5_2_gains():
        if name == f"VF_kp{other}":
            value *= HOLD_STIFFER
        elif name == f"VF_kd{other}":
            value *= math.sqrt(HOLD_STIFFER)
        ex.put(name, value)
    ex.put("VF_controlflag", 10.0)
    ex.put("Host_Trigger", 0.0)
    ex.put("ref1", 0.0)
    ex.put("ref2", 0.0)
    if noise:
        ex.sensor_stages.append(ResolverNoise(noise, seed))
    for _ in range(50):  # settle
        ex.tick()
    return ex


def open_loop(ex: Executive, link: int, torque, ticks: int) -> Log:
    """Drive link `link` with torque(n) [N m] for `ticks` ticks, the other held."""
    counts, excite = _Counts(), _Excitation(link, torque)
    ex.sensor_stages.append(counts)
    ex.actuator_stages.append(excite)
    try:
        for _ in range(ticks):
            ex.tick()
    finally:
        ex.sensor_stages.remove(counts)
        ex.actuator_stages.remove(excite)
    c = np.array(counts.counts, dtype=np.float64)
    return Log(link, c[:, link - 1] * C2R, np.array(excite.applied, dtype=np.float64) / T2C[link - 1],
               c[:, 2 - link] * C2R)  # fmt: skip


def constant_velocity(ex: Executive, link: int, velocity: float, seconds: float) -> Log:
    """The firmware's PD tracking q_d = v t on link `link` (the other at 0) for
    `seconds`, from where the link is; logs counts and the PD's torque."""
    rows = int(min(PTS, round(seconds / TS)))
    start = ex.fw["qq1" if link == 1 else "qq2"] * C2R  # from where the link is
    table = np.zeros((rows, 6), dtype=np.float32)
    table[:, link - 1] = start + velocity * np.arange(rows) * TS
    table[:, link + 1] = velocity
    ex.load_tables(table)  # host inputs, recorded, between ticks: no direct firmware writes
    counts = _Counts()
    ex.sensor_stages.append(counts)
    ex.put("VI_PTS", rows)
    ex.put("VF_CYCNUM", 1.0)
    ex.put("i", 0)
    ex.slave_trigger(1.0)
    applied = []
    try:
        for _ in range(rows - 1):
            u = ex.tick()
            applied.append(u[link - 1])
    finally:
        ex.sensor_stages.remove(counts)
        ex.slave_trigger(0.0)
        _hold_here(ex)
    c = np.array(counts.counts, dtype=np.float64)
    return Log(link, c[: len(applied), link - 1] * C2R, np.array(applied, dtype=np.float64) / T2C[link - 1],
               c[: len(applied), 2 - link] * C2R)  # fmt: skip


NOMINAL_COUPLING = _NOMINAL.p2 + _NOMINAL.p3  # kg m^2: M12 = p2 + p3 cos q2 at q2 = 0, nominal


def friction_of(log: Log, window: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """(q_dot, f): the excited link's friction f = tau - J q_ddot - M12 q_ddot_held,
    eq. 5.17 with the held link's small motion taken out too (both resolvers
    are logged), nominal J and M12.  The torque at t_n is the mean of the
    two held values that meet there, (tau_n-1 + tau_n) / 2: the D/A holds
    tau_n over (t_n, t_n+1] (design.md's timing rule), and the centred
    filter's q_ddot at t_n is centred on t_n too.  Taking tau_n alone put the
    torque half a tick late: on a fast sinusoidal torque a lag that reads as
    viscous friction (-2 % on beta2, -3 % on Fc on a plant that slides at
    4 rad/s)."""
    v, a = derivatives(log.q, window)
    _, a_held = derivatives(log.q_held, window)
    return v, torque_at_samples(log.tau) - NOMINAL_J[log.link - 1] * a - NOMINAL_COUPLING * a_held


def torque_at_samples(tau: np.ndarray) -> np.ndarray:
    """The torque at each sample instant t_n [N m]: (tau_n-1 + tau_n) / 2, the
    two held values that meet there (the first sample: tau_0)."""
    return np.concatenate([tau[:1], 0.5 * (tau[1:] + tau[:-1])])


def savgol(window: int, order: int, deriv: int) -> np.ndarray:
    """Savitzky-Golay coefficients (centred, odd `window`) of derivative `deriv`."""
    half = window // 2
    x = np.arange(-half, half + 1, dtype=np.float64)
    basis = np.vander(x, order + 1, increasing=True)
    return np.linalg.pinv(basis)[deriv] * math.factorial(deriv)


def smoothed(q: np.ndarray, window: int = 41, order: int = 3) -> np.ndarray:
    """q through the same Savitzky-Golay filter (the ends, where the window
    does not fit, kept as they are)."""
    c = savgol(window, order, 0)[::-1]
    out = np.convolve(q, c, mode="same")
    out[: window // 2] = q[: window // 2]
    out[-(window // 2) :] = q[-(window // 2) :]
    return out


def derivatives(q: np.ndarray, window: int = 41, order: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(q_dot [rad/s], q_ddot [rad/s^2]) of q sampled every Ts; the ends,
    where the window does not fit, are NaN."""
    out = []
    for deriv in (1, 2):
        c = savgol(window, order, deriv)[::-1] / TS**deriv
        d = np.convolve(q, c, mode="same")
        d[: window // 2] = np.nan
        d[-(window // 2) :] = np.nan
        out.append(d)
    return out[0], out[1]


def _hold_here(ex: Executive) -> None:
    """set_current_ref(): ref = pos, what the DSP saw (host inputs before the next tick)."""
    ex.submit(HostInput.copy("ref1", "pos1"))
    ex.submit(HostInput.copy("ref2", "pos2"))


def settle(ex: Executive, seconds: float = 1.5) -> None:
    """Hold both links where they are (PID) until the arm is at rest again."""
    _hold_here(ex)
    for _ in range(int(round(seconds / TS))):
        ex.tick()
