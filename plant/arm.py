"""The NSK two-link direct-drive arm in counts: D/A counts in, resolver
counts out, one 2 ms tick at a time.

Timing (design.md): the D/A value u_n is held over (t_n, t_n+1]; step()
integrates the arm over that interval in `substeps` equal sub-steps.

Integration.  The rigid body  M(q) qdd + C(q, qd) qd = tau - f  (eq. 4.12-
4.14) is written in momentum form with P = M(q) qd + beta1 z, so LuGre's stiff
beta1 dz/dt term never drives the arm directly:
    q' = qd = M^-1 (P - beta1 z)
    P1' = tau1 - beta0 z1 - beta2 qd1
    P2' = tau2 - beta0 z2 - beta2 qd2 - p3 sin(q2) qd1 (qd1 + qd2)
    z'  = qd - beta0 |qd| / g(qd) z                       (eq. 5.13)
and each sub-step is one step of exponential time differencing RK4 (Cox &
Matthews 2002): the bristles' relaxation rate beta0 |qd| / g(qd), frozen at
the sub-step's start, is integrated exactly, everything else with RK4
weights.  Stable however stiff the bristles are (their time constant is a
fraction of a millisecond while slipping), exact at their quasi-steady state,
fourth order in smooth motion.  Dahl and Bliman-Sorine take the same path;
without friction it is classic RK4.  Static friction models (memoryless,
discontinuous at rest) take the explicit midpoint rule with Karnopp stick-
slip: a joint at rest, or whose velocity just changed sign, stays at rest
while the friction needed to hold it is within the model's breakaway torque.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import (
    TS,  # s, the firmware's tick (servo.c Ts)
    InputError,
    NSKLabError,
)
from nsklab.plant import friction as friction_models
from nsklab.plant.params import LUGRE_LINK1, LUGRE_LINK2, ArmParameters, DriveParameters, LuGreParameters


def _phi123(x: float) -> tuple[float, float, float]:
    """phi1, phi2, phi3 of x:  phi_k(x) = sum_j x^j / (j+k)!  (phi_k(0) = 1/k!)."""
    if abs(x) < 0.05:  # Taylor series: no cancellation (8 terms: < 1e-16 here)
        p1 = p2 = p3 = 0.0
        term = 1.0  # x^j / j!
        for j in range(8):
            p1 += term / (j + 1)
            p2 += term / ((j + 1) * (j + 2))
            p3 += term / ((j + 1) * (j + 2) * (j + 3))
            term *= x / (j + 1)
        return p1, p2, p3
    p1 = math.expm1(x) / x
    p2 = (p1 - 1.0) / x
    return p1, p2, (p2 - 0.5) / x


def _etd_coefficients(rate: float, h: float) -> tuple[float, float, float, float, float, float]:
    """ETDRK4 coefficients of one component with linear part -rate:
    (e^(ch/2), h/2 phi1(ch/2), e^(ch), weight of F(u), of F(a) and F(b),
    of F(c)), c = -rate.  At rate 0 these are RK4's (1, h/2, 1, h/6, h/3, h/6)."""
    if rate == 0.0:
        return (1.0, 0.5 * h, 1.0, h / 6.0, h / 3.0, h / 6.0)
    x = -rate * h
    if abs(x) < 0.05:
        half1 = _phi123(0.5 * x)[0]
        p1, p2, p3 = _phi123(x)
        eh = math.exp(0.5 * x)
    else:
        em = math.expm1(0.5 * x)  # e^(x/2) - 1
        eh = em + 1.0
        half1 = em / (0.5 * x)
        p1 = em * (eh + 1.0) / x  # (e^x - 1) / x
        p2 = (p1 - 1.0) / x
        p3 = (p2 - 0.5) / x
    return (
        eh,
        0.5 * h * half1,
        eh * eh,
        h * (p1 - 3.0 * p2 + 4.0 * p3),
        2.0 * h * (p2 - 2.0 * p3),
        h * (4.0 * p3 - p2),
    )


# -- the rigid body, each term written once (eq. 4.12-4.14) -----------------------------


COUNT_MIN, COUNT_MAX = -(2**31), 2**31 - 1  # the resolver counts' 32-bit register


def _register(x: float) -> int:
    """round(x) within the counts' register (NaN: 0)."""
    if x != x:
        return 0
    if x >= COUNT_MAX:
        return COUNT_MAX
    if x <= COUNT_MIN:
        return COUNT_MIN
    return round(x)


def mass_terms(p1: float, p2: float, p3: float, c: float) -> tuple[float, float]:
    """M(q) of eq. 4.14 at cos(q2) = c: (M11, M12); M22 = p2.
    M11 = p1 + 2 p3 cos q2, M12 = M21 = p2 + p3 cos q2 [kg m^2]."""
    return p1 + 2.0 * p3 * c, p2 + p3 * c


def solve_mass(m11: float, m12: float, p2: float, r1: float, r2: float) -> tuple[float, float]:
    """x = M^-1 r for M = [[m11, m12], [m12, p2]] (Cramer's rule)."""
    det = m11 * p2 - m12 * m12
    return (p2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def coriolis_torque(p3: float, s: float, v1: float, v2: float) -> tuple[float, float]:
    """C(q, qd) qd of eq. 4.13 at sin(q2) = s [N m]:
    (-p3 s (2 qd1 qd2 + qd2^2), p3 s qd1^2)."""
    return -(p3 * s * (2.0 * v1 * v2 + v2 * v2)), p3 * s * v1 * v1


def kinetic_gradient(p3: float, s: float, v1: float, v2: float) -> float:
    """-dT/dq2 = p3 sin(q2) qd1 (qd1 + qd2) [N m]: the momentum form's
    P2' = tau2 - f2 - kinetic_gradient (T = 1/2 qd^T M(q) qd)."""
    return p3 * s * v1 * (v1 + v2)


def mass_matrix(p: ArmParameters, q2: float) -> np.ndarray:
    """M(q) of eq. 4.14 [kg m^2], from :func:`mass_terms`."""
    m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(q2))
    return np.array([[m11, m12], [m12, p.p2]])


def coriolis_matrix(p: ArmParameters, q2: float, qd) -> np.ndarray:
    """C(q, qd) of eq. 4.13, from the Christoffel symbols of M; C qd is
    :func:`coriolis_torque`.  The scan prints C12 = -(q1 + q2) p3 sin q2: the
    velocities qd1 + qd2 are meant (the MATLAB of Appendix B and the
    regressor 3.12 agree)."""
    s = math.sin(q2)
    qd1, qd2 = qd
    return p.p3 * s * np.array([[-qd2, -(qd1 + qd2)], [qd1, 0.0]])


@dataclass(frozen=True)
class ArmState:
    """A snapshot of an NSKArm (NSKArm.state / set_state).  q [rad], qd
    [rad/s], friction: each joint's model state, integral: the velocity-mode
    PI integrators [rad], ticks since reset, tau [N m] of the last tick."""

    q: tuple[float, float]
    qd: tuple[float, float]
    friction: tuple[tuple[float, ...], tuple[float, ...]]
    integral: tuple[float, float]
    ticks: int
    tau: tuple[float, float]
    payload: float
    payload_schedule: tuple[tuple[float, float], ...]
    saturations: int


class PlantError(NSKLabError, RuntimeError):
    """The plant's state stopped being finite."""


class NSKArm:
    """The arm, its two drives and resolvers.

    Parameters
    ----------
    friction : str
        One of plant.friction.MODELS (default "lugre", Section 5.4 values).
    mode : "torque" or "velocity"
        Driver mode (Section 4.1.1).  Torque: tau = u / t2c.  Velocity: the
        D/A voltage is a velocity set-point and the driver's PI loop makes
        the torque (gains in DriveParameters, assumed).
    substeps : int
        Sub-steps per 2 ms tick.  Default 1: with LuGre, 5e-6 rad (1/8 of a
        resolver count) from solve_ivp after 2 s of a torque sequence far
        harsher than the thesis's, at about 25 us a step; 4 sub-steps give
        2e-7 rad at about 70 us (`make bench` prints the table).  Velocity
        mode uses at least 4 (0.5 ms), so the driver's 550 us loop is
        sampled about as often as the real driver samples it.
    arm, drive, lugre : parameter dataclasses (seed defaults).
    payload : kg at the end effector at the start.

    The resolvers are ideal, round(q / c2r): resolver noise is a sensor
    stage of the tick (nsklab.host.core.stages.ResolverNoise), its one model.
    """

    _fast = True  # the scalar ETDRK4 for <= 1 friction state per joint (bit-equal to the general one)

    def __init__(
        self,
        friction: str = "lugre",
        mode: str = "torque",
        substeps: int = 1,
        arm: ArmParameters | None = None,
        drive: DriveParameters | None = None,
        lugre: tuple[LuGreParameters, LuGreParameters] = (LUGRE_LINK1, LUGRE_LINK2),
        payload: float = 0.0,
    ):
        if mode not in ("torque", "velocity"):
            raise InputError(f"mode must be 'torque' or 'velocity', got {mode!r}")
        if not (isinstance(substeps, numbers.Integral) and substeps >= 1):
            raise InputError(f"substeps must be a whole number >= 1, got {substeps!r}")
        self.friction_name = friction
        self.friction = (friction_models.make(friction, lugre[0]), friction_models.make(friction, lugre[1]))
        self.mode = mode
        self.substeps = int(substeps)
        self.base = arm or ArmParameters()
        self.drive = drive or DriveParameters()
        self.saturations = 0  # D/A values clipped to the 12-bit range
        self.torque_hook = None  # (tick, tau1, tau2, q1, q2) -> (tau1, tau2) [N m]: a motor fault (torque mode)
        self._payload_schedule: list[tuple[float, float]] = []
        self.set_payload(payload)
        self.reset()

    # -- state ---------------------------------------------------------------
    def reset(self, q=(0.0, 0.0), qd=(0.0, 0.0)) -> None:
        """Put the arm at joint angles q [rad] and velocities qd [rad/s],
        friction states at rest, time 0."""
        q1, q2 = (float(x) for x in q)
        v1, v2 = (float(x) for x in qd)
        if not all(math.isfinite(x) for x in (q1, q2, v1, v2)):
            raise InputError("reset needs finite q and qd")
        self._q1, self._q2, self._v1, self._v2 = q1, q2, v1, v2
        for f in self.friction:
            f.reset()
        self._integral = [0.0, 0.0]  # velocity-mode PI integrators
        self.t = 0.0
        self.ticks = 0
        self.tau = (0.0, 0.0)

    @property
    def state(self) -> ArmState:
        """Everything that decides the arm's future: a snapshot for
        :meth:`set_state` (joint state, friction states, drive integrators,
        time, payload and its schedule, the noise generator)."""
        return ArmState(
            q=(self._q1, self._q2),
            qd=(self._v1, self._v2),
            friction=(self.friction[0].state, self.friction[1].state),
            integral=(self._integral[0], self._integral[1]),
            ticks=self.ticks,
            tau=self.tau,
            payload=self.payload,
            payload_schedule=tuple(self._payload_schedule),
            saturations=self.saturations,
        )

    def set_state(self, state: ArmState) -> None:
        """Put the arm back to a :attr:`state` snapshot (of an arm with the
        same friction model)."""
        for f, x in zip(self.friction, state.friction):
            if len(x) != len(f.state):
                raise InputError(f"a {self.friction_name} arm has {len(f.state)} friction states a joint, got {len(x)}")
        (self._q1, self._q2), (self._v1, self._v2) = state.q, state.qd
        for f, x in zip(self.friction, state.friction):
            f.set_state(tuple(x))
        self._integral = list(state.integral)
        self.ticks = state.ticks
        self.t = state.ticks * TS
        self.tau = state.tau
        self.set_payload(state.payload)
        self._payload_schedule = list(state.payload_schedule)
        self.saturations = state.saturations

    @property
    def q(self) -> np.ndarray:
        """Joint angles [rad]."""
        return np.array([self._q1, self._q2])

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities [rad/s]."""
        return np.array([self._v1, self._v2])

    def counts(self) -> tuple[int, int]:
        """Resolver counts round(q / c2r), within the 32-bit register that
        holds them (an arm that ran away saturates it, never overflows it)."""
        c2r = self.drive.c2r
        return _register(self._q1 / c2r), _register(self._q2 / c2r)

    # -- payload -------------------------------------------------------------
    def set_payload(self, mass: float) -> None:
        """A point mass [kg] at the end effector, from now on."""
        self.params = self.base.with_payload(float(mass))
        self.payload = float(mass)

    def scale_friction(self, factor: float) -> None:
        """Both links' LuGre force levels (fc, fs, beta0, beta1, beta2) times
        `factor`, from now on; the friction states are kept."""
        for j, f in enumerate(self.friction):
            p = getattr(f, "p", None)
            if p is None:
                raise InputError(f"scale_friction: the {self.friction_name} model has no LuGre parameters")
            state = f.state
            new = friction_models.make(self.friction_name, dataclasses.replace(
                p, fc=p.fc * factor, fs=p.fs * factor, beta0=p.beta0 * factor, beta1=p.beta1 * factor,
                beta2=p.beta2 * factor))  # fmt: skip
            new.set_state(state)
            self.friction = (new, self.friction[1]) if j == 0 else (self.friction[0], new)

    def schedule_payload(self, mass: float, at: float) -> None:
        """Set the payload to `mass` [kg] at emulated time `at` [s] (the
        thesis's payload experiment steps it in at t = 2 s)."""
        self.base.with_payload(float(mass))  # validates
        self._payload_schedule.append((float(at), float(mass)))
        self._payload_schedule.sort()

    # -- energy ---------------------------------------------------------------
    def kinetic_energy(self) -> float:
        """1/2 qd^T M(q) qd [J]."""
        p = self.params
        m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(self._q2))
        v1, v2 = self._v1, self._v2
        return 0.5 * (m11 * v1 * v1 + 2 * m12 * v1 * v2 + p.p2 * v2 * v2)

    # -- one tick --------------------------------------------------------------
    def _dac(self, name: str, u) -> int:
        if isinstance(u, (bool, np.bool_)) or not isinstance(u, numbers.Integral):
            if isinstance(u, numbers.Real) and not math.isfinite(float(u)):
                raise InputError(f"{name} = {u!r}: D/A counts must be finite integers")
            raise TypeError(f"{name} = {u!r}: D/A counts must be integers, not {type(u).__name__}")
        u = int(u)
        d = self.drive
        if u < d.dac_min or u > d.dac_max:
            self.saturations += 1
            u = min(max(u, d.dac_min), d.dac_max)
        return u

    def step(self, u1: int, u2: int) -> None:
        """Hold D/A counts (u1, u2) for one 2 ms tick."""
        u1, u2 = self._dac("u1", u1), self._dac("u2", u2)
        while self._payload_schedule and self._payload_schedule[0][0] <= self.t + 1e-12:
            self.set_payload(self._payload_schedule.pop(0)[1])
        try:
            tau1, tau2 = self._integrate(u1, u2)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:  # math domain errors of an exploded state
            raise PlantError(f"plant state became non-finite at t = {self.t:.3f} s (u = {u1}, {u2}): the "
                             f"integration overflowed ({type(exc).__name__})") from None  # fmt: skip
        self.tau = (tau1, tau2)
        self.ticks += 1
        self.t = self.ticks * TS
        if not all(math.isfinite(x) for x in (self._q1, self._q2, self._v1, self._v2)):
            raise PlantError(f"plant state became non-finite at t = {self.t:.3f} s (u = {u1}, {u2})")

    def _integrate(self, u1: int, u2: int) -> tuple[float, float]:
        """Integrate over one tick with the D/A counts held; returns the torques."""
        d = self.drive
        h = TS / self.substeps
        if self.mode == "torque":
            tau1 = min(max(u1 / d.t2c_1, -d.tau1_max), d.tau1_max)
            tau2 = min(max(u2 / d.t2c_2, -d.tau2_max), d.tau2_max)
            if self.torque_hook is not None:  # the amplifier's torque, faulted (nsklab.host.core.faults)
                tau1, tau2 = self.torque_hook(self.ticks, tau1, tau2, self._q1, self._q2)
            f1 = self.friction[0]
            if self._fast and f1.breakaway == 0.0 and (f1.single_state or not f1.dynamic):
                self._etdrk4_fast(tau1, tau2, h, self.substeps)
            else:
                for _ in range(self.substeps):
                    self._substep(tau1, tau2, h)
        else:
            w1 = u1 / d.v2c * d.velocity_per_volt
            w2 = u2 / d.v2c * d.velocity_per_volt
            n = max(self.substeps, 4)
            h = TS / n
            for _ in range(n):
                tau1, tau2 = self._velocity_loop(w1, w2, h)
                self._substep(tau1, tau2, h)
        return tau1, tau2

    def _velocity_loop(self, w1: float, w2: float, h: float) -> tuple[float, float]:
        """The drivers' PI velocity loops, sampled once per sub-step."""
        d = self.drive
        out = []
        for j, (w, v, kp, ki, lim) in enumerate(
            ((w1, self._v1, d.velocity_kp_1, d.velocity_ki_1, d.tau1_max),
             (w2, self._v2, d.velocity_kp_2, d.velocity_ki_2, d.tau2_max))
        ):  # fmt: skip
            e = w - v
            tau = kp * e + ki * self._integral[j]
            if -lim < tau < lim:
                self._integral[j] += e * h  # anti-windup: integrate only when not saturated
            out.append(min(max(tau, -lim), lim))
        return out[0], out[1]

    def _accel(self, q2, v1, v2, r1, r2):
        """qdd from M(q) qdd = r - C(q, qd) qd  (eq. 4.12-4.14)."""
        p = self.params
        m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(q2))
        c1, c2 = coriolis_torque(p.p3, math.sin(q2), v1, v2)
        return solve_mass(m11, m12, p.p2, r1 - c1, r2 - c2)

    def _substep(self, tau1: float, tau2: float, h: float) -> None:
        f1 = self.friction[0]
        if f1.breakaway > 0.0:
            self._static_substep(tau1, tau2, h)
        elif self._fast and (f1.single_state or not f1.dynamic):
            self._etdrk4_fast(tau1, tau2, h)
        else:
            self._etdrk4(tau1, tau2, h)

    def _etdrk4_fast(self, tau1: float, tau2: float, h: float, count: int = 1) -> None:
        """`count` sub-steps of :meth:`_etdrk4` for at most one friction state
        per joint (no friction, Dahl, LuGre): the same arithmetic in the same
        order on scalars instead of lists (tests/plant/test_model.py shows the
        two bit-equal), with the same M, C and friction functions."""
        f1, f2 = self.friction
        p = self.params
        p1, p2, p3 = p.p1, p.p2, p.p3
        sin, cos = math.sin, math.cos
        dyn = f1.dynamic
        if dyn:
            g1, g2 = f1.momentum_gain, f2.momentum_gain
            d1, d2 = f1.deriv1, f2.deriv1
            rate1, rate2 = f1.rate1, f2.rate1
            z1, z2 = f1.x, f2.x
        else:
            g1 = g2 = z1 = z2 = 0.0
        ra = rb = 0.0
        ka = kb = _etd_coefficients(0.0, h)

        def stage(q2, big1, big2, z1, z2):
            """F(y) = f(y) + rate * y for y = (q1, q2, P1, P2, z1, z2)."""
            m11, m12 = mass_terms(p1, p2, p3, cos(q2))
            v1, v2 = solve_mass(m11, m12, p2, big1 - g1 * z1, big2 - g2 * z2)
            gradient = kinetic_gradient(p3, sin(q2), v1, v2)
            if dyn:
                dz1, net1 = d1(v1, z1, tau1)
                dz2, net2 = d2(v2, z2, tau2)
                return v1, v2, net1, net2 - gradient, dz1 + ra * z1, dz2 + rb * z2
            return v1, v2, tau1, tau2 - gradient, 0.0, 0.0

        q1, q2, v1, v2 = self._q1, self._q2, self._v1, self._v2
        hh = 0.5 * h
        w0, w1 = h / 6.0, h / 3.0
        for _ in range(count):
            # each sub-step starts from (q, qd, z), as the general one does: P = M(q) qd + G z
            m11, m12 = mass_terms(p1, p2, p3, cos(q2))
            big1 = m11 * v1 + m12 * v2 + g1 * z1
            big2 = m12 * v1 + p2 * v2 + g2 * z2
            if dyn:
                ra, rb = rate1(v1), rate2(v2)
                ka, kb = _etd_coefficients(ra, h), _etd_coefficients(rb, h)
            n = stage(q2, big1, big2, z1, z2)
            # y_a = E(h/2) y + h/2 phi1(ch/2) F(y)      (E = 1, h/2 phi1 = h/2 for q and P)
            qa2 = q2 + hh * n[1]
            pa1, pa2 = big1 + hh * n[2], big2 + hh * n[3]
            za1, za2 = ka[0] * z1 + ka[1] * n[4], kb[0] * z2 + kb[1] * n[5]
            fa = stage(qa2, pa1, pa2, za1, za2)
            # y_b = E(h/2) y + h/2 phi1(ch/2) F(y_a)
            fb = stage(
                q2 + hh * fa[1], big1 + hh * fa[2], big2 + hh * fa[3],
                ka[0] * z1 + ka[1] * fa[4], kb[0] * z2 + kb[1] * fa[5],
            )  # fmt: skip
            # y_c = E(h/2) y_a + h/2 phi1(ch/2) (2 F(y_b) - F(y))
            fc = stage(
                qa2 + hh * (2.0 * fb[1] - n[1]),
                pa1 + hh * (2.0 * fb[2] - n[2]), pa2 + hh * (2.0 * fb[3] - n[3]),
                ka[0] * za1 + ka[1] * (2.0 * fb[4] - n[4]), kb[0] * za2 + kb[1] * (2.0 * fb[5] - n[5]),
            )  # fmt: skip
            # y+ = E(h) y + h (phi1 - 3 phi2 + 4 phi3) F(y) + 2h (phi2 - 2 phi3) (F(a) + F(b)) + h (4 phi3 - phi2) F(c)
            q1 = q1 + w0 * (n[0] + fc[0]) + w1 * (fa[0] + fb[0])
            q2 = q2 + w0 * (n[1] + fc[1]) + w1 * (fa[1] + fb[1])
            big1 = big1 + w0 * (n[2] + fc[2]) + w1 * (fa[2] + fb[2])
            big2 = big2 + w0 * (n[3] + fc[3]) + w1 * (fa[3] + fb[3])
            if dyn:
                z1 = ka[2] * z1 + ka[3] * n[4] + ka[4] * (fa[4] + fb[4]) + ka[5] * fc[4]
                z2 = kb[2] * z2 + kb[3] * n[5] + kb[4] * (fa[5] + fb[5]) + kb[5] * fc[5]
            m11, m12 = mass_terms(p1, p2, p3, cos(q2))
            v1, v2 = solve_mass(m11, m12, p2, big1 - g1 * z1, big2 - g2 * z2)
        self._q1, self._q2, self._v1, self._v2 = q1, q2, v1, v2
        if dyn:
            f1.x, f2.x = z1, z2

    def _rhs(self, tau1, tau2, y, n1):
        """d/dt of y = (q1, q2, P1, P2, x1..., x2...) in momentum form:
        P = M(q) qd + G x0 (G: the models' momentum gains), so
          qd   = M^-1 (P - G x0)
          P1'  = tau1 - f1                      (f without the G x0' term)
          P2'  = tau2 - f2 - p3 sin(q2) qd1 (qd1 + qd2)   (= tau2 - f2 + dT/dq2)
        (each model's derivative() gives x' and tau - f).
          x'   = the friction models' state equations."""
        f1, f2 = self.friction
        p = self.params
        q2, big1, big2 = y[1], y[2], y[3]
        x1, x2 = y[4 : 4 + n1], y[4 + n1 :]
        m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(q2))
        g1 = f1.momentum_gain * x1[0] if x1 else 0.0
        g2 = f2.momentum_gain * x2[0] if x2 else 0.0
        v1, v2 = solve_mass(m11, m12, p.p2, big1 - g1, big2 - g2)
        dx1, net1 = f1.derivative(v1, x1, tau1) if x1 else ((), tau1)
        dx2, net2 = f2.derivative(v2, x2, tau2) if x2 else ((), tau2)
        return [v1, v2, net1, net2 - kinetic_gradient(p.p3, math.sin(q2), v1, v2), *dx1, *dx2]

    def _etdrk4(self, tau1: float, tau2: float, h: float) -> None:
        """One sub-step of exponential time differencing RK4 (Cox & Matthews
        2002) in momentum form.  Each friction state's relaxation rate, frozen
        at the sub-step's start, is integrated exactly through the phi
        functions; the scheme keeps the bristles' quasi-steady state exactly
        (a plain integrating-factor scheme drifts there), is fourth order where
        the motion is smooth, and is stable however fast the bristles relax.
        Rate-free components (q, P) get the classic RK4 weights."""
        f1, f2 = self.friction
        p = self.params
        x1, x2 = f1.state, f2.state
        n1 = len(x1)
        m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(self._q2))
        v1, v2 = self._v1, self._v2
        y = [
            self._q1,
            self._q2,
            m11 * v1 + m12 * v2 + (f1.momentum_gain * x1[0] if x1 else 0.0 * 0.0),
            m12 * v1 + p.p2 * v2 + (f2.momentum_gain * x2[0] if x2 else 0.0 * 0.0),
            *x1,
            *x2,
        ]
        rates = [*f1.rates(v1), *f2.rates(v2)]  # of the friction states; q and P have none
        coef = [_etd_coefficients(0.0, h)] * 4 + [_etd_coefficients(r, h) for r in rates]
        rhs = self._rhs

        def nonlinear(yy):  # F(y) = f(y) + rate * y (the friction states only)
            d = rhs(tau1, tau2, yy, n1)
            return d[:4] + [x + r * v for x, r, v in zip(d[4:], rates, yy[4:])]

        fn = nonlinear(y)
        ya = [k[0] * v + k[1] * f if i >= 4 else v + k[1] * f for i, (k, v, f) in enumerate(zip(coef, y, fn))]
        fa = nonlinear(ya)
        yb = [k[0] * v + k[1] * f if i >= 4 else v + k[1] * f for i, (k, v, f) in enumerate(zip(coef, y, fa))]
        fb = nonlinear(yb)
        yc = [k[0] * v + k[1] * (2.0 * g - f) if i >= 4 else v + k[1] * (2.0 * g - f)
              for i, (k, v, g, f) in enumerate(zip(coef, ya, fb, fn))]  # fmt: skip
        fc = nonlinear(yc)
        out = []
        for i, (k, v, f0, f1_, f2_, f3) in enumerate(zip(coef, y, fn, fa, fb, fc)):
            if i >= 4:  # ETDRK4's combination
                out.append(k[2] * v + k[3] * f0 + k[4] * (f1_ + f2_) + k[5] * f3)
            else:  # q and P: no rate, classic RK4 (k[3] == k[5] == h/6, k[4] == h/3)
                out.append(v + k[3] * (f0 + f3) + k[4] * (f1_ + f2_))
        self._q1, self._q2 = out[0], out[1]
        x1, x2 = tuple(out[4 : 4 + n1]), tuple(out[4 + n1 :])
        f1.set_state(x1)
        f2.set_state(x2)
        m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(self._q2))
        g1 = f1.momentum_gain * x1[0] if x1 else 0.0 * 0.0
        g2 = f2.momentum_gain * x2[0] if x2 else 0.0 * 0.0
        self._v1, self._v2 = solve_mass(m11, m12, p.p2, out[2] - g1, out[3] - g2)

    def _static_substep(self, tau1: float, tau2: float, h: float) -> None:
        """Midpoint step with Karnopp stick-slip for memoryless friction."""
        q1, q2, v1, v2 = self._q1, self._q2, self._v1, self._v2
        stuck1, stuck2 = self._stuck(q2, v1, v2, tau1, tau2)
        a1, a2 = self._static_accel(q2, v1, v2, tau1, tau2, stuck1, stuck2)
        half = 0.5 * h
        v1m, v2m = v1 + half * a1, v2 + half * a2
        a1, a2 = self._static_accel(q2 + half * v2, v1m, v2m, tau1, tau2, stuck1, stuck2)
        n1, n2 = v1 + h * a1, v2 + h * a2
        self._q1, self._q2 = q1 + h * v1m, q2 + h * v2m
        # a velocity that changes sign has passed through rest: stop there and
        # let the next sub-step decide between sticking and breaking away
        self._v1 = 0.0 if stuck1 or (v1 != 0.0 and n1 * v1 < 0.0) else n1
        self._v2 = 0.0 if stuck2 or (v2 != 0.0 and n2 * v2 < 0.0) else n2

    def _static_accel(self, q2, v1, v2, tau1, tau2, stuck1, stuck2):
        f1, f2 = self.friction
        if stuck1 and stuck2:
            return 0.0, 0.0
        p = self.params
        if stuck1:  # qdd1 = 0: row 2 alone moves joint 2
            b2 = tau2 - f2.force(v2) - coriolis_torque(p.p3, math.sin(q2), v1, v2)[1]
            return 0.0, b2 / p.p2
        if stuck2:  # qdd2 = 0: row 1 alone moves joint 1
            m11 = mass_terms(p.p1, p.p2, p.p3, math.cos(q2))[0]
            b1 = tau1 - f1.force(v1) - coriolis_torque(p.p3, math.sin(q2), v1, v2)[0]
            return b1 / m11, 0.0
        return self._accel(q2, v1, v2, tau1 - f1.force(v1), tau2 - f2.force(v2))

    def _stuck(self, q2, v1, v2, tau1, tau2) -> tuple[bool, bool]:
        """Which joints at rest stay at rest (Karnopp): the friction needed
        to hold them must be within their breakaway torque."""
        f1, f2 = self.friction
        rest1, rest2 = v1 == 0.0, v2 == 0.0
        if not (rest1 or rest2):
            return False, False
        p = self.params
        m11, m12 = mass_terms(p.p1, p.p2, p.p3, math.cos(q2))
        m22 = p.p2
        c1, c2 = coriolis_torque(p.p3, math.sin(q2), v1, v2)
        b1, b2 = tau1 - c1, tau2 - c2  # r - C qd, friction apart
        if rest1 and rest2:
            # both held: the friction needed is b itself
            hold1, hold2 = abs(b1) <= f1.breakaway, abs(b2) <= f2.breakaway
            if hold1 and hold2:
                return True, True
            if hold1 != hold2:
                return self._stuck_one(hold1, b1, b2, m11, m12, m22, v1, v2)
            return False, False
        return self._stuck_one(rest1, b1, b2, m11, m12, m22, v1, v2)

    def _stuck_one(self, first, b1, b2, m11, m12, m22, v1, v2):
        f1, f2 = self.friction
        if first:  # joint 1 held, joint 2 moves: a2 = (b2 - f2)/m22, needed f1 = b1 - m12 a2
            slide = f2.force(v2) if v2 != 0.0 else math.copysign(f2.breakaway, b2)
            a2 = (b2 - slide) / m22
            return abs(b1 - m12 * a2) <= f1.breakaway, False
        slide = f1.force(v1) if v1 != 0.0 else math.copysign(f1.breakaway, b1)
        a1 = (b1 - slide) / m11
        return False, abs(b2 - m12 * a1) <= f2.breakaway
