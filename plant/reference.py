"""The arm's equations written out independently for scipy's solve_ivp
(Radau, tight tolerances): the accuracy reference of the plant's integrator,
used by the tests and by `make bench`.  Needs scipy (the test extra); the
constants here are this module's own copy on purpose, as for
nsklab.firmware.reference."""

import math

import numpy as np

from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, ArmParameters

T2C = (8.3551, 51.75)


def _g(v, b):
    return b.fc + (b.fs - b.fc) * math.exp(-((v / b.ws) ** 2))


def rhs(t, y, tau, p, friction):
    q1, q2, v1, v2, z1, z2 = y
    if friction == "lugre":
        b1, b2 = LUGRE_LINK1, LUGRE_LINK2
        zd1 = v1 - b1.beta0 * abs(v1) / _g(v1, b1) * z1
        zd2 = v2 - b2.beta0 * abs(v2) / _g(v2, b2) * z2
        f1 = b1.beta0 * z1 + b1.beta1 * zd1 + b1.beta2 * v1
        f2 = b2.beta0 * z2 + b2.beta1 * zd2 + b2.beta2 * v2
    elif friction == "dahl":  # state z is the friction force itself (alpha = 1)
        b1, b2 = LUGRE_LINK1, LUGRE_LINK2
        zd1 = b1.beta0 * v1 - b1.beta0 * abs(v1) / b1.fc * z1
        zd2 = b2.beta0 * v2 - b2.beta0 * abs(v2) / b2.fc * z2
        f1, f2 = z1, z2
    else:
        zd1 = zd2 = f1 = f2 = 0.0
    c, s = math.cos(q2), math.sin(q2)
    M = np.array([[p.p1 + 2 * p.p3 * c, p.p2 + p.p3 * c], [p.p2 + p.p3 * c, p.p2]])
    Cqd = np.array([-p.p3 * s * (2 * v1 * v2 + v2 * v2), p.p3 * s * v1 * v1])
    qdd = np.linalg.solve(M, np.array(tau) - Cqd - np.array([f1, f2]))
    return [v1, v2, qdd[0], qdd[1], zd1, zd2]


def simulate(u, friction="lugre", p=None, y0=None):
    """Joint angles after holding each row of D/A counts `u` for 2 ms."""
    from scipy.integrate import solve_ivp  # scipy: the test extra, imported only here

    p = p or ArmParameters()
    y = np.zeros(6) if y0 is None else np.asarray(y0, float)
    for u1, u2 in u:
        tau = (u1 / T2C[0], u2 / T2C[1])
        sol = solve_ivp(rhs, (0.0, 0.002), y, method="Radau", rtol=1e-11, atol=1e-13, args=(tau, p, friction))
        y = sol.y[:, -1]
    return y


def varied_torques(n=1000):
    """2 s of D/A counts: sines, a square wave and steps -- reversals included."""
    t = np.arange(n) * 0.002
    u1 = 600 * np.sin(2 * np.pi * 0.7 * t) + 200 * np.sign(np.sin(2 * np.pi * 1.3 * t))
    u2 = 150 * np.sin(2 * np.pi * 1.1 * t + 0.5) + 40 * (t > 1.2)
    return np.stack([u1, u2], axis=1).round().astype(int)
