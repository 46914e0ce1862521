"""Section 5.4's identification of one link's LuGre parameters, as four
experiments on the emulated arm (nsklab.host.identify.lab) and the seed's
fits:

  Fc, beta2  a sinusoidal torque; where |q_dot| is well above the Stribeck
             velocity, friction f = tau - J q_ddot = Fc sgn(q_dot) + beta2 q_dot,
             by least squares (eq. 5.17-5.22; J the link's nominal inertia);
  Fs         a slow torque ramp from rest, both ways: the torque at break-away;
  ws         slow motion at constant velocities under the firmware's PD: the
             steady friction f(v) = Fc + (Fs - Fc) exp(-(v/ws)^2) + beta2 v, so
             gamma(v) = ln((f - Fc - beta2 v)/(Fs - Fc)) = -(v/ws)^2, a line
             through the origin in v^2 (eq. 5.23-5.27);
  beta0      pre-sliding: a small sinusoidal torque well below Fs, where the
             friction is beta0 z and z follows the displacement: the slope of
             torque against position (eq. 5.28-5.30).

Each estimate comes with a 95 % confidence half-width: from the
least-squares covariance (Fc, beta2, ws, beta0) and from the repeated
break-aways (Fs: Student's t, at least one D/A count of torque).  beta1 is not identified (the seed does not either).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nsklab.host.identify import lab
from nsklab.host.identify.failures import check_finite, step
from nsklab.host.interrupts import held_sigint
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2

SEED = {1: LUGRE_LINK1, 2: LUGRE_LINK2}
PRESLIDING = 0.3  # the pre-sliding torque's amplitude, times the identified Fs
SLOW_STIFFER = 4.0  # the PD's kp during slow motion (kd: its square root): steady tracking, no stick-slip


@dataclass(frozen=True)
class Estimate:
    value: float
    ci95: float  # half-width of the 95 % confidence interval


@dataclass
class LinkResult:
    link: int
    estimates: dict  # fc, beta2, fs, ws, beta0 -> Estimate
    data: dict = field(default_factory=dict)  # what the figures plot


def _ls(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares: (coefficients, their 95 % half-widths)."""
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    residual = y - X @ coef
    dof = max(len(y) - X.shape[1], 1)
    cov = (residual @ residual / dof) * np.linalg.inv(X.T @ X)
    return coef, 1.96 * np.sqrt(np.diag(cov))


def coulomb_viscous(ex, link: int) -> tuple[Estimate, Estimate, dict]:
    s = SEED[link]
    amplitude, freq, seconds = 3.0 * s.fs, 0.5, 8.0
    log = lab.open_loop(ex, link, lambda n: amplitude * math.sin(2 * math.pi * freq * n * lab.TS),
                        int(seconds / lab.TS))  # fmt: skip
    v, f = lab.friction_of(log)
    use = np.isfinite(v) & (np.abs(v) > 1.0) & (np.arange(len(v)) * lab.TS > 2.0)  # sliding, past the start-up
    coef, ci = _ls(np.column_stack([np.sign(v[use]), v[use]]), f[use])
    return Estimate(coef[0], ci[0]), Estimate(coef[1], ci[1]), {"v": v[use], "f": f[use]}


def breakaway(new_bench, link: int, repeats: int = 1) -> tuple[Estimate, dict]:
    """A ramp from rest, both ways, `repeats` times, each on the arm as it
    starts (at rest, the bristles relaxed: `new_bench()`), after 0.5 s at
    zero torque: the friction f = tau - J q_ddot at its
    peak around the break-away (where the velocity passes half the seed's
    Stribeck velocity for ten ticks in a row)."""
    s = SEED[link]
    rate, rest = 0.06 * s.fs, 0.5  # N m/s, s: slow, so that the peak is the static one
    ticks = int((rest + 2.25 * s.fs / rate) / lab.TS)  # to 2.25 times the seed's Fs
    found = []
    for _ in range(repeats):
        for sign in (1.0, -1.0):
            ex = new_bench()
            log = lab.open_loop(ex, link, lambda n, sign=sign: sign * rate * max(n * lab.TS - rest, 0.0), ticks)
            v, f = lab.friction_of(log, window=41)
            f = sign * f
            fast = np.isfinite(v) & (sign * v > 0.5 * s.ws) & (np.arange(len(v)) * lab.TS > rest + 0.2)
            run = np.convolve(fast, np.ones(10), mode="valid") == 10  # ten ticks in a row
            moving = np.flatnonzero(run)
            if len(moving):
                at = moving[0]
                window = slice(max(at - int(0.5 / lab.TS), 0), at + int(0.2 / lab.TS))
                found.append(float(np.nanmax(f[window])))
    values = np.array(found)
    # Student's t for the few break-aways (two, by default: 12.7 standard errors), and never below one
    # D/A count of torque: the two ramps of a symmetric arm agree to the bit, and a zero interval would
    # claim a certainty the D/A's resolution does not give
    with held_sigint():  # a Ctrl-C while scipy loads its C extensions (host/interrupts.py)
        from scipy.stats import t as student

    resolution = 1.0 / lab.T2C[link - 1]
    spread = student.ppf(0.975, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values)) if len(values) > 1 else 0
    half = max(spread, resolution) if len(values) else float("nan")
    mean = float(values.mean()) if len(values) else float("nan")  # no break-away: not fitted (said by the caller)
    return Estimate(mean, float(half)), {"breakaways": values}


def stribeck_velocity(ex, link: int, fc: float, beta2: float, fs: float) -> tuple[Estimate, dict]:
    velocities = np.geomspace(0.02, 0.6, 10)
    kp, kd = f"VF_kp{link}", f"VF_kd{link}"
    ex.put(kp, ex.fw[kp] * SLOW_STIFFER)  # stiffer: no stick-slip (host inputs, recorded)
    ex.put(kd, ex.fw[kd] * math.sqrt(SLOW_STIFFER))
    steady = []
    for v in velocities:
        for sign in (1.0, -1.0):
            log = lab.constant_velocity(ex, link, sign * v, 4.0)
            tail = slice(len(log.tau) // 2, None)  # the steady half
            steady.append((v, sign * log.tau[tail].mean()))
    v, f = np.array(steady).T
    ratio = (f - fc - beta2 * v) / (fs - fc)
    use = (ratio > 0.1) & (ratio < 0.9)
    gamma = np.log(ratio[use])
    x = -(v[use] ** 2)
    coef, ci = _ls(x[:, None], gamma)  # gamma = x / ws^2
    inv_ws2, half = coef[0], ci[0]
    ws = 1.0 / math.sqrt(inv_ws2) if inv_ws2 > 0 else float("nan")
    ws_half = 0.5 * ws * half / inv_ws2 if inv_ws2 > 0 else float("nan")  # d ws = ws/2 d(1/ws^2)/(1/ws^2)
    return Estimate(ws, ws_half), {"v": v, "f": f, "v_used": v[use], "gamma": gamma}


def _bristles(dq: np.ndarray, beta0: float, fs: float) -> np.ndarray:
    """z along a measured pre-sliding path from rest (z = 0): the LuGre state
    equation quasi-static (|v| far below ws, so g(v) = Fs), in the path
    variable: dz = dq (1 - beta0 z sgn(dq) / Fs)."""
    z, out, k = 0.0, np.empty(len(dq) + 1), beta0 / fs
    out[0] = 0.0
    for n, d in enumerate(dq.tolist()):
        if d:
            z += d * (1.0 - k * z * (1.0 if d > 0 else -1.0))
        out[n + 1] = z
    return out


def presliding(ex, link: int, fs: float) -> tuple[Estimate, dict]:
    """A small sinusoidal torque from rest: tau = beta0 z + b q_dot + c, z the
    bristles' deflection along the measured displacement (eq. 5.28-5.30 with
    the pre-sliding hysteresis the LuGre state gives, so that the loop's
    flattening is not read as a softer spring; b takes the damping beta1 z'
    and beta2 q_dot).  beta0 by a one-dimensional search, its 95 % interval
    from the least squares at the optimum."""
    amplitude = PRESLIDING * fs  # the hysteresis is modelled: a larger loop, more counts, less noise
    log = lab.open_loop(ex, link, lambda n: amplitude * math.sin(2 * math.pi * 0.5 * n * lab.TS), int(6.0 / lab.TS))
    q = log.q - log.q[0]
    v, _ = lab.derivatives(q)
    use = np.isfinite(v)
    tau = lab.torque_at_samples(log.tau)  # at the samples' instants, as q and v are
    slope, _ = _ls(np.column_stack([q[use], np.ones(use.sum())]), tau[use])
    dq = np.diff(lab.smoothed(q, 81))  # the path without the counts' steps and noise: z must not follow them

    def fit(beta0):
        z = _bristles(dq, beta0, fs)[use]
        X = np.column_stack([beta0 * z, v[use], np.ones(use.sum())])
        coef, ci = _ls(X, tau[use])
        return coef, ci, z

    def cost(beta0):  # the spring's coefficient must come out as 1: the fit is consistent with beta0
        coef, _, _ = fit(beta0)
        return (coef[0] - 1.0) ** 2

    lo, hi = 0.5 * slope[0], 3.0 * slope[0]  # golden-section search on beta0
    g = (math.sqrt(5) - 1) / 2
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    for _ in range(40):
        if cost(a) < cost(b):
            hi, b = b, a
            a = hi - g * (hi - lo)
        else:
            lo, a = a, b
            b = lo + g * (hi - lo)
    beta0 = 0.5 * (lo + hi)
    coef, ci, z = fit(beta0)
    return Estimate(beta0, beta0 * ci[0]), {"q": q[use], "tau": tau[use], "intercept": coef[2], "z": z}


def identify_link(link: int, lugre=(LUGRE_LINK1, LUGRE_LINK2), noise: float = 0.0, seed: int = 0) -> LinkResult:
    """Section 5.4's four experiments on link `link` of an arm whose plant
    friction is `lugre`; returns the estimates and the figures' data."""
    runs = iter(range(1, 1000))

    def new_bench():  # each experiment from rest; the noise seeded per experiment
        return lab.bench(lugre, noise, seed * 1000 + next(runs), link)

    what = f"identify thesis, link {link}"  # each experiment: a safety stop or an impossible fit in one line
    with step(f"{what}, the sinusoidal-torque experiment", "fc and beta2"):
        fc, beta2, cv = coulomb_viscous(new_bench(), link)
    with step(f"{what}, the break-away ramps", "fs"):
        fs, ba = breakaway(new_bench, link)
    with step(f"{what}, the constant-velocity runs", "ws"):
        ws, sv = stribeck_velocity(new_bench(), link, fc.value, beta2.value, fs.value)
    with step(f"{what}, the pre-sliding sine", "beta0"):
        beta0, ps = presliding(new_bench(), link, fs.value)
    estimates = {"fc": fc, "beta2": beta2, "fs": fs, "ws": ws, "beta0": beta0}
    check_finite(what, estimates)
    return LinkResult(link, estimates, {"coulomb_viscous": cv, "breakaway": ba, "stribeck": sv, "presliding": ps})
