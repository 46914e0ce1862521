"""All six LuGre parameters of each link from one log, jointly: the
estimator of `rpl identify oneshot` (the future work of the seed's 6.2).

What a log gives: the resolver positions q_n [rad] every Ts and the torque
tau_n = u_n / t2c [N m] the D/A held over [t_n, t_n+1).  Nothing else: no
velocity sensor, no torque sensor, no friction state.

The equation (the plant's momentum form, eq. 4.12-4.14 with eq. 5.13-5.15):
    P1 = M11 q1' + M12 q2',  P2 = M12 q1' + p2 q2'
    d/dt (Pj + beta1_j z_j) = tau_j - beta0_j z_j - beta2_j qj' - kappa_j
    z_j' = qj' - beta0_j |qj'| / g_j(qj') z_j,   g = Fc + (Fs - Fc) exp(-(v/ws)^2)
with kappa_1 = 0, kappa_2 = p3 sin(q2) q1' (q1' + q2').  Integrated over a
window [t_a, t_b] it needs no acceleration:
    Pj(t_b) - Pj(t_a) + beta1 (z(t_b) - z(t_a))
        = int tau dt - beta0 int z dt - beta2 (q(t_b) - q(t_a)) - int kappa dt
The torque's integral is exact (a sum of held values), the displacement is
counts; only the velocities at the two ends come from a filter (a cubic
Savitzky-Golay fit), so the stick-slip jolts that ruin a q'' estimate enter
only where a window ends in one.  The windows are 0.1 s long and start every
second tick (overlapping: each end's filter error is averaged over many).

z is simulated along the smoothed measured path with the friction law's own
exact step (z relaxes towards sgn(v) g(v) / beta0 at rate beta0 |v| / g(v),
the velocity held over each tick), so a candidate (Fc, Fs, ws, beta0) gives
z and its integral; the residual of every window, divided by its length
(a mean torque, N m), is minimised by nonlinear least squares (scipy's
trust-region reflective) in the logarithms of the six parameters, each kept
within x1/50-x50 of the seed's, from three starts (the seed's values times
0.5, 1 and 2); the best is kept.  Each link's bristle deflection at the
first record is a seventh unknown (a log may begin mid-motion, or at rest
holding a torque after homing).  With
`rigid_body`, p1, p2 and p3 are estimated too and the links are fitted
together (the inertia couples them).

The 95 % intervals come from the Jacobian at the optimum with a Newey-West
(Bartlett) covariance of the residuals, which overlapping windows correlate
over a window's length.  They are statistical only: the bias of the filter
and of a model that does not fit the arm is not in them.  A parameter whose
half-width exceeds IDENTIFIABLE of its value is flagged as poorly
identifiable: the experiment did not excite it enough for the data to pin
it down.  A direction the data do not inform at all (J'J singular) gets no
made-up interval: its parameters' are infinite.  And a parameter that moves
by more than IDENTIFIABLE along a flagged one's profile (the flagged one
held at either end of its interval, the rest refitted) is flagged with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import C2R, TS, InputError
from nsklab.host.identify.lab import savgol
from nsklab.host.interrupts import held_sigint
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, ArmParameters
from nsklab.plant.arm import kinetic_gradient, mass_terms

NAMES = ("fc", "fs", "ws", "beta0", "beta1", "beta2")
RIGID = ("p1", "p2", "p3")
SEED = (LUGRE_LINK1, LUGRE_LINK2)
STARTS = (0.5, 1.0, 2.0)  # times the seed's values
WINDOW_TICKS = 50  # one window, 0.1 s
STRIDE_TICKS = 2  # a window starts every second tick
FILTER_QUIET, FILTER_NOISY = 11, 21  # Savitzky-Golay lengths [ticks]: quantisation only; resolver noise
NOISY_COUNTS = 0.45  # above this rms of q about its local cubic [counts], the longer filter
BOUND = 50.0  # the fit keeps each parameter within the seed's value times or over this
IDENTIFIABLE = 0.10  # a 95 % half-width above this fraction of the value: poorly identifiable


@dataclass(frozen=True)
class JointEstimate:
    value: float
    ci95: float  # half-width of the 95 % interval (statistical only; inf: the data do not bound it)
    identifiable: bool
    note: str = ""  # why it is not, when that is not its own interval


@dataclass
class JointResult:
    estimates: dict  # "link1"/"link2" -> {name: JointEstimate}; "rigid" -> {p1, p2, p3} when estimated
    filter_ticks: int
    noise_counts: float  # rms of q about its local cubic fit [counts]: the log's own noise level
    windows: int
    rms_residual: dict  # link -> N m, the windows' mean torque residual at the optimum
    starts_agree: dict  # link -> the largest difference of log(parameter) between the starts that found the optimum
    start_deflection: dict  # link -> z at the first record [rad], estimated with the parameters
    data: dict = field(default_factory=dict)  # what the figures plot


def _filter(x: np.ndarray, window: int, deriv: int) -> np.ndarray:
    c = savgol(window, 3, deriv)[::-1] / TS**deriv
    return np.convolve(x, c, mode="same")


def noise_level(q: np.ndarray) -> float:
    """rms of the positions about their local cubic (FILTER_QUIET ticks), in
    counts: about 0.3 for quantisation alone (a uniform error has 0.29)."""
    h = FILTER_QUIET // 2 + 1
    e = [(q[:, j] - _filter(q[:, j], FILTER_QUIET, 0))[h:-h] / C2R for j in range(q.shape[1])]
    return float(np.sqrt(np.mean(np.concatenate(e) ** 2)))


def _phi12(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """phi1(-x) = (1 - e^-x) / x and phi2(-x) = (e^-x - 1 + x) / x^2 for x >= 0,
    by their series where the closed forms cancel (phi1(0) = 1, phi2(0) = 1/2)."""
    small = x < 0.05
    xs = np.where(small, x, 0.0)
    p1, p2, term = np.zeros_like(x), np.zeros_like(x), np.ones_like(x)
    for j in range(8):  # term = (-x)^j / (j+1)!; the sums' tails are below 1e-16 for x < 0.05
        p1 += term
        p2 += term / (j + 2)
        term = term * -xs / (j + 2)
    xl = np.where(small, 1.0, x)
    big1 = -np.expm1(-xl) / xl
    return np.where(small, p1, big1), np.where(small, p2, (1.0 - big1) / xl)


def bristles(dq: np.ndarray, fc: float, fs: float, ws: float, beta0: float,
             z0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(z at the samples [rad], the integral of z over each tick [rad s]) along
    the path increments dq [rad] from z = z0: eq. 5.13 with the velocity
    v = dq / Ts held over each tick, solved exactly (exponential time
    differencing, no division by a vanishing rate):
        z1 = z0 e^-x + dq phi1(-x),   int z dt = Ts (z0 phi1(-x) + dq phi2(-x)),
    x = r Ts, r = beta0 |v| / g(v) the bristles' relaxation rate.  At rest z
    stays; sliding steadily it settles at sgn(v) g(v) / beta0."""
    v = dq / TS
    g = fc + (fs - fc) * np.exp(-((v / ws) ** 2))
    x = beta0 * np.abs(dq) / np.maximum(g, 1e-300)  # g > 0 but for a fit's wildest trial values
    decay = np.exp(-x)
    p1, p2 = _phi12(x)
    z = np.empty(len(dq) + 1)
    integral = np.empty(len(dq))
    zz = float(z0)
    z[0] = zz
    for k, (e, a, b, d) in enumerate(zip(decay.tolist(), p1.tolist(), p2.tolist(), dq.tolist())):
        integral[k] = TS * (zz * a + d * b)
        zz = zz * e + d * a
        z[k + 1] = zz
    return z, integral


class _Windows:
    """The log's window sums that do not depend on the parameters."""

    def __init__(self, q: np.ndarray, tau: np.ndarray, filter_ticks: int):
        n = len(q)
        self.q, self.filter_ticks = q, filter_ticks
        self.qs = np.column_stack([_filter(q[:, j], filter_ticks, 0) for j in range(2)])
        self.v = np.column_stack([_filter(q[:, j], filter_ticks, 1) for j in range(2)])
        h = filter_ticks // 2 + 1  # the filter's ends are not used
        self.a = np.arange(h, n - h - WINDOW_TICKS, STRIDE_TICKS)
        self.b = self.a + WINDOW_TICKS
        if len(self.a) < 10:
            raise InputError(f"the log holds {n} records: too short for the windows ({WINDOW_TICKS} ticks)")
        cum_tau = np.vstack([np.zeros(2), np.cumsum(tau * TS, axis=0)])  # int_0^t_n tau
        self.impulse = cum_tau[self.b] - cum_tau[self.a]
        self.displacement = q[self.b] - q[self.a]
        self.dq = np.diff(self.qs, axis=0)
        self.cos2, self.sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])

    def momentum_change(self, p1: float, p2: float, p3: float) -> tuple[np.ndarray, np.ndarray]:
        """(P_j(t_b) - P_j(t_a) + int_a^b kappa_j dt) of each window, j = 1, 2."""
        v1, v2 = self.v[:, 0], self.v[:, 1]
        m11, m12 = mass_terms(p1, p2, p3, self.cos2)  # eq. 4.14, element-wise along the log
        P1, P2 = m11 * v1 + m12 * v2, m12 * v1 + p2 * v2
        kappa = kinetic_gradient(p3, self.sin2, v1, v2)  # the momentum form's -dT/dq2
        cum_kappa = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * TS)])
        a, b = self.a, self.b
        return P1[b] - P1[a], P2[b] - P2[a] + cum_kappa[b] - cum_kappa[a]

    def residual(self, j: int, lugre, momentum: np.ndarray, z0: float = 0.0) -> np.ndarray:
        """Window residuals of link j (0, 1) [N m] for LuGre values (fc, fs,
        ws, beta0, beta1, beta2) and the bristles' deflection z0 [rad] at the
        log's first record."""
        fc, fs, ws, beta0, beta1, beta2 = lugre
        z, integral = bristles(self.dq[:, j], fc, fs, ws, beta0, z0)
        cum = np.concatenate([[0.0], np.cumsum(integral)])
        a, b = self.a, self.b
        r = momentum + beta1 * (z[b] - z[a]) - self.impulse[:, j] + beta0 * (cum[b] - cum[a])
        return (r + beta2 * self.displacement[:, j]) / (WINDOW_TICKS * TS)

    def window_friction(self, j: int, lugre, momentum: np.ndarray, z0: float = 0.0) -> dict:
        """Each window's mean velocity [rad/s], mean friction from the data,
        (int tau - momentum change) / T, and from the model [N m]: the
        figure's points (residual = model - data)."""
        length = WINDOW_TICKS * TS
        data = (self.impulse[:, j] - momentum) / length
        middle = (self.a + self.b) // 2
        return {"t": middle * TS, "q": self.qs[middle, j], "v": self.displacement[:, j] / length, "f_data": data,
                "f_model": data + self.residual(j, lugre, momentum, z0)}  # fmt: skip


def _covariance(jac: np.ndarray, r: np.ndarray, lags: int) -> tuple[np.ndarray, np.ndarray]:
    """(covariance, unidentified) of least-squares estimates whose residuals
    are correlated over `lags` neighbours: the Newey-West sandwich
    (J'J)^+ S (J'J)^+ with Bartlett weights.  A direction of the parameters
    the data do not inform (an eigenvalue of J'J below 1e-10 of the largest)
    is left out of the inverse, and each parameter with a part in it is
    marked unidentified (its interval is infinite)."""
    info = jac.T @ jac
    values, vectors = np.linalg.eigh(info)
    null = values < 1e-10 * max(values.max(), np.finfo(float).tiny)
    unidentified = np.any(np.abs(vectors[:, null]) > 0.05, axis=1)
    keep = vectors[:, ~null]
    bread = keep @ np.diag(1.0 / values[~null]) @ keep.T
    g = jac * r[:, None]
    meat = g.T @ g
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1)
        gamma = g[lag:].T @ g[:-lag]
        meat += w * (gamma + gamma.T)
    return bread @ meat @ bread, unidentified


def _moved_with_the_unidentified(residuals, x, sigma, flagged, others, names, bounds) -> dict:
    """{index: note} of the parameters that move by more than IDENTIFIABLE of
    their value along a flagged parameter's profile: each flagged one held in
    turn at either end of its own 95 % interval (at most x0.5 and x2 of its
    estimate), the rest refitted.  The linearised interval misses this when
    the cost's valley is curved: a parameter tied to an unidentified one is
    no better known than it."""
    with held_sigint():  # a Ctrl-C while scipy loads its C extensions (host/interrupts.py)
        from scipy.optimize import least_squares

    lower, upper = bounds
    moved = {}
    for f in flagged if others else []:
        free = [i for i in range(len(x)) if i != f]
        step = min(1.96 * sigma[f], math.log(2.0)) if np.isfinite(sigma[f]) else math.log(2.0)
        for sign in (-1.0, 1.0):
            held = x.copy()
            held[f] = np.clip(x[f] + sign * step, lower[f], upper[f])

            def sub(y, held=held, free=free):
                trial = held.copy()
                trial[free] = y
                return residuals(trial)

            refitted = held.copy()
            refitted[free] = least_squares(sub, x[free], bounds=(lower[free], upper[free]), method="trf").x
            for i in others:
                if abs(refitted[i] - x[i]) > math.log1p(IDENTIFIABLE):
                    moved.setdefault(i, set()).add(names[f].split(".")[-1])
    return {i: "moves with " + ", ".join(sorted(by)) for i, by in moved.items()}


def _start(j: int, k: float) -> np.ndarray:
    """The fit's start for link j: log of the seed's values times k, and no
    initial bristle deflection."""
    s = SEED[j]
    x = np.array([getattr(s, n) for n in NAMES]) * k
    x[1] = max(x[1], 1.2 * x[0])  # fs above fc
    return np.append(np.log(x), 0.0)


PER_LINK = len(NAMES) + 1  # the six parameters' logarithms, and z0 in units of Fs / beta0


def estimate(q: np.ndarray, tau: np.ndarray, rigid_body: bool = False, filter_ticks: int | None = None,
             arm: ArmParameters | None = None) -> JointResult:  # fmt: skip
    """Both links' LuGre parameters (and p1, p2, p3 with `rigid_body`) from
    positions q (n, 2) [rad] and held torques tau (n, 2) [N m] sampled every
    Ts.  Each link's bristle deflection at the first record is estimated
    too (a log may begin anywhere: the lab's F12 saves from a cycle's end)."""
    with held_sigint():  # a Ctrl-C while scipy loads its C extensions (host/interrupts.py)
        from scipy.optimize import least_squares

    q, tau = np.asarray(q, dtype=np.float64), np.asarray(tau, dtype=np.float64)
    if len(q) < WINDOW_TICKS + FILTER_NOISY + 2:  # said before any filter runs on too few records
        raise InputError(f"the log holds {len(q)} records: too short for the windows ({WINDOW_TICKS} ticks)")
    noise = noise_level(q)
    if filter_ticks is None:
        filter_ticks = FILTER_NOISY if noise > NOISY_COUNTS else FILTER_QUIET
    w = _Windows(q, tau, filter_ticks)
    arm = ArmParameters() if arm is None else arm  # the nominal p1, p2, p3 unless estimated
    rigid = np.array([arm.p1, arm.p2, arm.p3])
    lags = WINDOW_TICKS // STRIDE_TICKS

    def link_values(x, i):
        block = x[PER_LINK * i : PER_LINK * (i + 1)]
        lugre = np.exp(block[:-1])
        return lugre, block[-1] * lugre[1] / lugre[3]  # z0 = u Fs / beta0

    groups = [(0, 1)] if rigid_body else [(0,), (1,)]
    estimates, rms, agree, start_state = {}, {}, {}, {}
    for fitted in groups:

        def residuals(x, fitted=fitted):
            momentum = w.momentum_change(*(np.exp(x[-3:]) if rigid_body else rigid))
            out = []
            for i, j in enumerate(fitted):
                lugre, z0 = link_values(x, i)
                out.append(w.residual(j, lugre, momentum[j], z0))
            return np.concatenate(out)

        centre = np.concatenate([_start(j, 1.0) for j in fitted] + ([np.log(rigid)] if rigid_body else []))
        span = np.where(np.arange(len(centre)) % PER_LINK == len(NAMES), 0.0, math.log(BOUND))
        if rigid_body:
            span[-3:] = math.log(BOUND)
        lower, upper = centre - span, centre + span
        lower[span == 0], upper[span == 0] = -1.0, 1.0  # |z0| <= Fs / beta0, LuGre's bound
        solutions = []
        for k in STARTS:
            x0 = np.concatenate([_start(j, k) for j in fitted] + ([np.log(rigid)] if rigid_body else []))
            solutions.append(least_squares(residuals, x0, bounds=(lower, upper), method="trf", x_scale=1.0))
        best = min(solutions, key=lambda s: s.cost)
        close = [s for s in solutions if s.cost <= best.cost * 1.01 + 1e-12]  # the starts that found it
        logs = [i for i in range(len(best.x)) if rigid_body and i >= len(best.x) - 3 or i % PER_LINK < len(NAMES)]
        spread = max((float(np.max(np.abs(s.x[logs] - best.x[logs]))) for s in close), default=0.0)
        cov, unidentified = _covariance(best.jac, best.fun, lags)
        sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))  # of log theta (and of u)
        value = np.exp(best.x)  # theta, for the log entries
        half = np.where(unidentified, math.inf, 1.96 * value * sigma)  # d theta = theta d(log theta)
        ok = half <= IDENTIFIABLE * value
        names = [f"link{j + 1}.{n}" for j in fitted for n in (*NAMES, "z0")] + (list(RIGID) if rigid_body else [])
        notes = _moved_with_the_unidentified(residuals, best.x, np.where(unidentified, np.inf, sigma),
                                             [i for i in logs if not ok[i]], [i for i in logs if ok[i]], names,
                                             (lower, upper))  # fmt: skip
        for i in notes:
            ok[i] = False

        def entry(i, value=value, half=half, ok=ok, notes=notes):
            return JointEstimate(float(value[i]), float(half[i]), bool(ok[i]), notes.get(i, ""))

        r = best.fun.reshape(len(fitted), -1)
        for i, j in enumerate(fitted):
            key = f"link{j + 1}"
            estimates[key] = {name: entry(PER_LINK * i + m) for m, name in enumerate(NAMES)}
            start_state[key] = float(link_values(best.x, i)[1])
            rms[key] = float(np.sqrt(np.mean(r[i] ** 2)))
            agree[key] = spread
        if rigid_body:
            n = len(best.x) - 3
            estimates["rigid"] = {name: entry(n + m) for m, name in enumerate(RIGID)}
    p = [estimates["rigid"][n].value for n in RIGID] if rigid_body else rigid
    momentum = w.momentum_change(*p)
    data = {}
    for j in (0, 1):
        key = f"link{j + 1}"
        lug = [estimates[key][n].value for n in NAMES]
        data[key] = w.window_friction(j, lug, momentum[j], start_state[key])
    return JointResult(estimates, filter_ticks, noise, len(w.a), rms, agree, start_state, data)
