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
trust-region reflective) in the logarithms of the six parameters, from three
starts (the seed's values times 0.5, 1 and 2); the best is kept.  With
`rigid_body`, p1, p2 and p3 are estimated too and the links are fitted
together (the inertia couples them).

The 95 % intervals come from the Jacobian at the optimum with a Newey-West
(Bartlett) covariance of the residuals, which overlapping windows correlate
over a window's length.  They are statistical only: the bias of the filter
and of a model that does not fit the arm is not in them.  A parameter whose
half-width exceeds IDENTIFIABLE of its value is flagged as poorly
identifiable: the experiment did not excite it enough for the data to pin
it down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nsklab.firmware import C2R, TS
from nsklab.host.identify.lab import savgol
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, ArmParameters

NAMES = ("fc", "fs", "ws", "beta0", "beta1", "beta2")
RIGID = ("p1", "p2", "p3")
SEED = (LUGRE_LINK1, LUGRE_LINK2)
STARTS = (0.5, 1.0, 2.0)  # times the seed's values
WINDOW_TICKS = 50  # one window, 0.1 s
STRIDE_TICKS = 2  # a window starts every second tick
FILTER_QUIET, FILTER_NOISY = 11, 21  # Savitzky-Golay lengths [ticks]: quantisation only; resolver noise
NOISY_COUNTS = 0.45  # above this rms of q about its local cubic [counts], the longer filter
IDENTIFIABLE = 0.10  # a 95 % half-width above this fraction of the value: poorly identifiable


@dataclass(frozen=True)
class JointEstimate:
    value: float
    ci95: float  # half-width of the 95 % interval (statistical only)
    identifiable: bool


@dataclass
class JointResult:
    estimates: dict  # "link1"/"link2" -> {name: JointEstimate}; "rigid" -> {p1, p2, p3} when estimated
    filter_ticks: int
    noise_counts: float  # rms of q about its local cubic fit [counts]: the log's own noise level
    windows: int
    rms_residual: dict  # link -> N m, the windows' mean torque residual at the optimum
    starts_agree: dict  # link -> the largest relative spread of the parameters over the starts that converged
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


def bristles(dq: np.ndarray, fc: float, fs: float, ws: float, beta0: float) -> tuple[np.ndarray, np.ndarray]:
    """(z at the samples [rad], the integral of z over each tick [rad s]) along
    the path increments dq [rad] from z = 0: eq. 5.13 with the velocity
    v = dq / Ts held over each tick, solved exactly,
        z(t) = z_ss + (z0 - z_ss) exp(-r t),  r = beta0 |v| / g(v),  z_ss = sgn(v) g(v) / beta0."""
    v = dq / TS
    g = fc + (fs - fc) * np.exp(-((v / ws) ** 2))
    rate = beta0 * np.abs(v) / g
    decay = np.exp(-rate * TS)
    target = np.sign(v) * g / beta0
    moving = rate > 0
    frac = np.where(moving, -np.expm1(-rate * TS) / np.where(moving, rate, 1.0), TS)  # int_0^Ts exp(-r t) dt
    z = np.empty(len(dq) + 1)
    integral = np.empty(len(dq))
    zz = 0.0
    for k, (m, zt, d, f) in enumerate(zip(moving.tolist(), target.tolist(), decay.tolist(), frac.tolist())):
        if m:
            integral[k] = zt * TS + (zz - zt) * f
            zz = zt + (zz - zt) * d
        else:  # at rest: z stays
            integral[k] = zz * TS
        z[k + 1] = zz
    z[0] = 0.0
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
            raise ValueError(f"the log holds {n} records: too short for the windows ({WINDOW_TICKS} ticks)")
        cum_tau = np.vstack([np.zeros(2), np.cumsum(tau * TS, axis=0)])  # int_0^t_n tau
        self.impulse = cum_tau[self.b] - cum_tau[self.a]
        self.displacement = q[self.b] - q[self.a]
        self.dq = np.diff(self.qs, axis=0)
        self.cos2, self.sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])

    def momentum_change(self, p1: float, p2: float, p3: float) -> tuple[np.ndarray, np.ndarray]:
        """(P_j(t_b) - P_j(t_a) + int_a^b kappa_j dt) of each window, j = 1, 2."""
        v1, v2 = self.v[:, 0], self.v[:, 1]
        m11, m12 = p1 + 2 * p3 * self.cos2, p2 + p3 * self.cos2
        P1, P2 = m11 * v1 + m12 * v2, m12 * v1 + p2 * v2
        kappa = p3 * self.sin2 * v1 * (v1 + v2)
        cum_kappa = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * TS)])
        a, b = self.a, self.b
        return P1[b] - P1[a], P2[b] - P2[a] + cum_kappa[b] - cum_kappa[a]

    def residual(self, j: int, lugre, momentum: np.ndarray) -> np.ndarray:
        """Window residuals of link j (0, 1) [N m] for LuGre values (fc, fs, ws, beta0, beta1, beta2)."""
        fc, fs, ws, beta0, beta1, beta2 = lugre
        z, integral = bristles(self.dq[:, j], fc, fs, ws, beta0)
        cum = np.concatenate([[0.0], np.cumsum(integral)])
        a, b = self.a, self.b
        r = momentum + beta1 * (z[b] - z[a]) - self.impulse[:, j] + beta0 * (cum[b] - cum[a])
        return (r + beta2 * self.displacement[:, j]) / (WINDOW_TICKS * TS)

    def window_friction(self, j: int, lugre, momentum: np.ndarray) -> dict:
        """Each window's mean velocity [rad/s], mean friction from the data,
        (int tau - momentum change) / T, and from the model [N m]: the
        figure's points (residual = model - data)."""
        length = WINDOW_TICKS * TS
        data = (self.impulse[:, j] - momentum) / length
        middle = (self.a + self.b) // 2
        return {"t": middle * TS, "q": self.qs[middle, j], "v": self.displacement[:, j] / length, "f_data": data,
                "f_model": data + self.residual(j, lugre, momentum)}  # fmt: skip


def _newey_west(jac: np.ndarray, r: np.ndarray, lags: int) -> np.ndarray:
    """Covariance of least-squares estimates whose residuals are correlated over
    `lags` neighbours: (J'J)^-1 S (J'J)^-1, S with Bartlett weights."""
    bread = np.linalg.pinv(jac.T @ jac)
    g = jac * r[:, None]
    meat = g.T @ g
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1)
        gamma = g[lag:].T @ g[:-lag]
        meat += w * (gamma + gamma.T)
    return bread @ meat @ bread


def _start(j: int, k: float) -> np.ndarray:
    s = SEED[j]
    x = np.array([getattr(s, n) for n in NAMES]) * k
    x[1] = max(x[1], 1.2 * x[0])  # fs above fc
    return x


def estimate(q: np.ndarray, tau: np.ndarray, rigid_body: bool = False, filter_ticks: int | None = None,
             arm: ArmParameters | None = None) -> JointResult:  # fmt: skip
    """Both links' LuGre parameters (and p1, p2, p3 with `rigid_body`) from
    positions q (n, 2) [rad] and held torques tau (n, 2) [N m] sampled every Ts."""
    from scipy.optimize import least_squares

    q, tau = np.asarray(q, dtype=np.float64), np.asarray(tau, dtype=np.float64)
    noise = noise_level(q)
    if filter_ticks is None:
        filter_ticks = FILTER_NOISY if noise > NOISY_COUNTS else FILTER_QUIET
    w = _Windows(q, tau, filter_ticks)
    arm = ArmParameters() if arm is None else arm  # the nominal p1, p2, p3 unless estimated
    rigid = np.array([arm.p1, arm.p2, arm.p3])
    lags = WINDOW_TICKS // STRIDE_TICKS

    groups = [(0, 1)] if rigid_body else [(0,), (1,)]
    estimates, rms, agree = {}, {}, {}
    for fitted in groups:

        def residuals(x, fitted=fitted):
            theta = np.exp(x)
            p = theta[-3:] if rigid_body else rigid
            momentum = w.momentum_change(*p)
            return np.concatenate([w.residual(j, theta[6 * i : 6 * i + 6], momentum[j]) for i, j in enumerate(fitted)])

        solutions = []
        for k in STARTS:
            x0 = np.concatenate([_start(j, k) for j in fitted] + ([rigid] if rigid_body else []))
            solutions.append(least_squares(residuals, np.log(x0), method="trf", x_scale=1.0))
        best = min(solutions, key=lambda s: s.cost)
        close = [s for s in solutions if s.cost <= best.cost * 1.01 + 1e-12]  # the starts that found it
        spread = float(np.max(np.ptp([np.exp(s.x) for s in close], axis=0) / np.exp(best.x))) if len(close) > 1 else 0.0
        theta = np.exp(best.x)
        jac = best.jac / theta[None, :]  # d r / d theta (the fit ran in log theta)
        cov = _newey_west(jac, best.fun, lags)
        half = 1.96 * np.sqrt(np.clip(np.diag(cov), 0.0, None))
        r = best.fun.reshape(len(fitted), -1)
        for i, j in enumerate(fitted):
            key = f"link{j + 1}"
            estimates[key] = {
                name: JointEstimate(float(theta[6 * i + m]), float(half[6 * i + m]),
                                    bool(half[6 * i + m] <= IDENTIFIABLE * theta[6 * i + m]))
                for m, name in enumerate(NAMES)
            }  # fmt: skip
            rms[key] = float(np.sqrt(np.mean(r[i] ** 2)))
            agree[key] = spread
        if rigid_body:
            estimates["rigid"] = {
                name: JointEstimate(float(theta[-3 + m]), float(half[-3 + m]),
                                    bool(half[-3 + m] <= IDENTIFIABLE * theta[-3 + m]))
                for m, name in enumerate(RIGID)
            }  # fmt: skip
    p = [estimates["rigid"][n].value for n in RIGID] if rigid_body else rigid
    momentum = w.momentum_change(*p)
    data = {}
    for j in (0, 1):
        lug = [estimates[f"link{j + 1}"][n].value for n in NAMES]
        data[f"link{j + 1}"] = w.window_friction(j, lug, momentum[j])
    return JointResult(estimates, filter_ticks, noise, len(w.a), rms, agree, data)


def relative_error(value: float, true: float) -> float:
    return (value - true) / true if true else math.inf
