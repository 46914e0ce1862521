"""Friction models of one joint, each its own class (thesis Chapter 2).

Every model gives the friction torque f [N m] that opposes the joint at
velocity v [rad/s].  Static models (2.5-2.8) are memoryless; the plant
gives them Karnopp stick-slip handling through ``breakaway`` (the largest
torque the joint resists at rest).  Dynamic models (2.10, 2.12-2.15, 2.17)
have internal states, linear in the state with velocity-dependent
coefficients, x' = forcing(v) - rate(v) x; the plant integrates them with the
rate solved exactly (exponential time differencing), which stays stable where
explicit schemes are not (LuGre's bristles relax in well under a millisecond
while slipping).
"""

from __future__ import annotations

import math

from nsklab.firmware import InputError
from nsklab.plant.params import LuGreParameters


def _sgn(v: float) -> float:
    return 1.0 if v > 0 else -1.0 if v < 0 else 0.0


class FrictionModel:
    """Interface: ``force(v)``; dynamic models also ``state``, ``rates``,
    ``derivative`` and ``set_state``."""

    dynamic = False
    breakaway = 0.0  # N m, static models only
    # Dynamic models may have a friction term  momentum_gain * d(state[0])/dt
    # (LuGre's beta1 dz/dt); the plant folds it into the joint's momentum,
    # P = M qd + momentum_gain * state[0], so that no stiff dz/dt term drives
    # the arm, and ``rhs`` returns the friction without it.
    momentum_gain = 0.0

    def force(self, v: float) -> float:
        raise NotImplementedError

    # Dynamic models are linear in their state x with velocity-dependent
    # coefficients,  x' = forcing(v) - rate(v) * x  (element-wise); the plant
    # integrates them with the rate as an integrating factor.
    def rates(self, v: float) -> tuple[float, ...]:
        return (self.rate1(v),) if self.single_state else ()

    def derivative(self, v: float, x: tuple[float, ...], tau: float) -> tuple[tuple[float, ...], float]:
        """(x', tau - (f - momentum_gain * x[0]')) at velocity v, state x and
        motor torque tau: the state equation and the torque left to move the
        joint (the gain term is folded into the momentum)."""
        if self.single_state:
            dx, net = self.deriv1(v, x[0], tau)
            return (dx,), net
        return (), tau - self.force(v)

    def set_state(self, x: tuple[float, ...]) -> None:
        """Replace the internal state."""

    # One-state models (Dahl, LuGre) give their equations once, in scalar
    # form: rate1(v), and deriv1(v, x, tau) -> (x', tau - (f - gain x'));
    # rates() and derivative() above are built from them.
    single_state = False

    def reset(self) -> None:
        """Internal state back to rest."""

    @property
    def state(self) -> tuple[float, ...]:
        return ()


class NoFriction(FrictionModel):
    """f = 0."""

    def force(self, v):
        return 0.0


class Coulomb(FrictionModel):
    """Coulomb friction (eq. 2.5):  f = Fc sgn(v)."""

    def __init__(self, fc: float):
        self.fc = self.breakaway = fc

    def force(self, v):
        return self.fc * _sgn(v)


class Viscous(FrictionModel):
    """Coulomb + viscous friction (eq. 2.6):  f = Fc sgn(v) + Fv v."""

    def __init__(self, fc: float, fv: float):
        self.fc, self.fv = fc, fv
        self.breakaway = fc

    def force(self, v):
        return self.fc * _sgn(v) + self.fv * v


class Stiction(FrictionModel):
    """Coulomb + viscous + stiction (eq. 2.7):  f = Fc sgn(v) + Fv v when
    sliding; at rest up to Fs of the applied torque is resisted."""

    def __init__(self, fc: float, fv: float, fs: float):
        self.fc, self.fv = fc, fv
        self.breakaway = fs

    def force(self, v):
        return self.fc * _sgn(v) + self.fv * v


class Stribeck(FrictionModel):
    """Stribeck friction (eq. 2.8):
    f = Fv v + Fc sgn(v) + (Fs - Fc) exp(-(v/vs)^2) sgn(v)."""

    def __init__(self, fc: float, fv: float, fs: float, vs: float):
        self.fc, self.fv, self.fs, self.vs = fc, fv, fs, vs
        self.breakaway = fs

    def force(self, v):
        return self.fv * v + (self.fc + (self.fs - self.fc) * math.exp(-((v / self.vs) ** 2))) * _sgn(v)


class Dahl(FrictionModel):
    """Dahl model (eq. 2.10) with alpha = 1:
    df/dt = sigma (1 - f/Fc sgn(v)) v = sigma v - (sigma |v| / Fc) f."""

    dynamic = True

    def __init__(self, fc: float, sigma: float):
        self.fc, self.sigma = fc, sigma
        self.f = 0.0

    def force(self, v):
        return self.f

    def set_state(self, x):
        (self.f,) = x

    single_state = True

    def rate1(self, v):
        return self.sigma * abs(v) / self.fc

    def deriv1(self, v, f, tau):
        return self.sigma * v - self.rate1(v) * f, tau - f

    @property
    def x(self):
        return self.f

    @x.setter
    def x(self, value):
        self.f = value

    def reset(self):
        self.f = 0.0

    @property
    def state(self):
        return (self.f,)


class BlimanSorine(FrictionModel):
    """Bliman-Sorine second-order model (eq. 2.12-2.15), in time:
    x1' = -|v|/(eta ef) x1 + f1/(eta ef) v,   x2' = -|v|/ef x2 - f2/ef v,
    f = x1 + x2;  steady sliding gives (f1 - f2) sgn(v), the fast state x1
    gives the stiction peak near f1."""

    dynamic = True

    def __init__(self, f1: float, f2: float, eta: float, ef: float):
        if not 0 < eta < 1:
            raise InputError(f"eta must lie in (0, 1), got {eta}")
        self.f1, self.f2, self.eta, self.ef = f1, f2, eta, ef
        self.x1 = self.x2 = 0.0

    def force(self, v):
        return self.x1 + self.x2

    def rates(self, v):
        return (abs(v) / (self.eta * self.ef), abs(v) / self.ef)

    def derivative(self, v, x, tau):
        fast = self.eta * self.ef
        x1, x2 = x
        return ((self.f1 * v - abs(v) * x1) / fast, (-self.f2 * v - abs(v) * x2) / self.ef), tau - (x1 + x2)

    def set_state(self, x):
        self.x1, self.x2 = x

    def reset(self):
        self.x1 = self.x2 = 0.0

    @property
    def state(self):
        return (self.x1, self.x2)


class LuGre(FrictionModel):
    """LuGre model (eq. 2.17, 5.13-5.15):
    dz/dt = v - beta0 |v| / g(v) z,   g(v) = Fc + (Fs - Fc) exp(-(v/ws)^2),
    f = beta0 z + beta1 dz/dt + beta2 v."""

    dynamic = True

    def __init__(self, p: LuGreParameters):
        self.p = p
        self.momentum_gain = p.beta1
        self._stribeck, self._inv_ws2 = p.fs - p.fc, 1.0 / (p.ws * p.ws)
        self.z = 0.0

    def rate1(self, v: float) -> float:
        """beta0 |v| / g(v) [1/s], g(v) = Fc + (Fs - Fc) exp(-(v/ws)^2) (eq. 5.13-5.14):
        the relaxation rate the plant's exponential integrator freezes."""
        p = self.p
        return p.beta0 * abs(v) / (p.fc + (p.fs - p.fc) * math.exp(-((v / p.ws) ** 2)))

    def force(self, v):
        p = self.p
        zdot, net = self.deriv1(v, self.z, 0.0)  # net = -(beta0 z + beta2 v)
        return p.beta1 * zdot - net

    def set_state(self, x):
        (self.z,) = x

    single_state = True

    def deriv1(self, v, z, tau):
        """(dz/dt, tau - beta0 z - beta2 v): the state equation and the torque
        left after the friction without its beta1 dz/dt term (folded into
        the momentum)."""
        p = self.p
        # g(v) here as v*v/ws^2, one rounding from rate1's (v/ws)^2: both forms
        # are kept so that every figure made so far reproduces bit for bit (the
        # circle's table moves in its 4th digit with a one-ulp change here: the
        # resolver counts of a slow arm sit near their rounding boundaries)
        rate = p.beta0 * abs(v) / (p.fc + self._stribeck * math.exp(-v * v * self._inv_ws2))
        return v - rate * z, tau - p.beta0 * z - p.beta2 * v

    @property
    def x(self):
        return self.z

    @x.setter
    def x(self, value):
        self.z = value

    def reset(self):
        self.z = 0.0

    @property
    def state(self):
        return (self.z,)


MODELS = ("none", "coulomb", "viscous", "stiction", "stribeck", "dahl", "bliman-sorine", "lugre")


def make(name: str, p: LuGreParameters) -> FrictionModel:
    """The model `name` for a joint whose identified values are `p`
    (Section 5.4): each model takes the levels it has from them.
    Bliman-Sorine: f1 = Fs, f2 = Fs - Fc, eta = 0.5, and ef chosen so its
    stiffness at rest, (f1/eta - f2)/ef, equals beta0."""
    if name == "none":
        return NoFriction()
    if name == "coulomb":
        return Coulomb(p.fc)
    if name == "viscous":
        return Viscous(p.fc, p.beta2)
    if name == "stiction":
        return Stiction(p.fc, p.beta2, p.fs)
    if name == "stribeck":
        return Stribeck(p.fc, p.beta2, p.fs, p.ws)
    if name == "dahl":
        return Dahl(p.fc, p.beta0)
    if name == "bliman-sorine":
        f1, f2, eta = p.fs, p.fs - p.fc, 0.5
        return BlimanSorine(f1, f2, eta, (f1 / eta - f2) / p.beta0)
    if name == "lugre":
        return LuGre(p)
    raise InputError(f"unknown friction model {name!r}; choose one of {', '.join(MODELS)}")
