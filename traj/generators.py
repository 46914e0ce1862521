"""The lab's desired trajectories: the sine of Rpl.c's Download_sin() and the
circle of Section 5.1.  Units: s, rad, rad/s, rad/s^2."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import PTS as FIRMWARE_ROWS  # servo.c's PTS: rows of the firmware's tables
from nsklab.firmware import (
    TS,  # s, servo.c's Ts: the firmware's tick and Rpl.c's Ts
    InputError,
)
from nsklab.firmware._common import as_float32
from nsklab.traj import kinematics

PI2 = 6.2831854  # Rpl.c's PI2, as the seed writes it
FILE_ROWS = 2501  # Rpl.c's P5000: rows of traj.tra, rows read_traj_from_file() reads


class TrajectoryError(InputError):
    """A trajectory that cannot be built; the message says where and why."""


@dataclass(frozen=True)
class Trajectory:
    """A desired joint trajectory sampled at Ts.

    t : (n,) s.   q, qd, qdd : (n, 2) rad, rad/s, rad/s^2 (joints 1, 2).
    One cycle is the n rows; the firmware's VI_PTS is n.  ``params`` records
    the generator and its arguments.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    params: dict

    @property
    def points(self) -> int:
        return len(self.t)

    def columns(self) -> np.ndarray:
        """(n, 6): q1 q2 dq1 dq2 ddq1 ddq2, the column order of traj.tra."""
        return np.column_stack([self.q, self.qd, self.qdd])


def _check_rows(n: int, what: str) -> None:
    if n > FILE_ROWS:
        raise TrajectoryError(
            f"{what} needs {n} rows; traj.tra and read_traj_from_file() hold at most {FILE_ROWS} "
            f"(the firmware's tables {FIRMWARE_ROWS})"
        )
    if n < 2:
        raise TrajectoryError(f"{what} gives {n} row(s); a cycle needs at least 2")


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise TrajectoryError(f"{name} must be a positive number, got {value!r}")
    return value


def sine(amp1=0.8, freq1=0.2, amp2=0.8, freq2=0.2) -> Trajectory:
    """Download_sin() of Rpl.c: q_j = A_j sin(2 pi f_j t), with the seed's
    float arithmetic.  One cycle of the slower joint:
    nPts = (int)(1.0 / (min(f1, f2) * Ts)) rows (0.2 Hz gives 2499, not 2500:
    0.2f is 0.20000000298...).  Values are C floats; each expression is
    evaluated in double, as the seed's double PI2 and sin/cos make it."""
    for name, value in (("amp1", amp1), ("amp2", amp2)):  # AMP1, AMP2 are C floats
        if not math.isfinite(as_float32(float(value))):
            raise TrajectoryError(f"{name} must be a finite number within float32, got {value!r}")
    for name, value in (("freq1", freq1), ("freq2", freq2)):
        _positive(name, value)
        if not as_float32(float(value)) > 0:
            raise TrajectoryError(f"{name} = {value!r} Hz is 0 as the C float the lab PC stores")
    a1, f1, a2, f2 = (as_float32(float(v)) for v in (amp1, freq1, amp2, freq2))
    slowest = f1 if f1 < f2 else f2  # if(FREQ1<FREQ2)tmp1=FREQ1; else tmp1=FREQ2;
    points = 1.0 / (slowest * TS)  # nPts=1.0/(tmp1*Ts);
    if not points <= 10 * FILE_ROWS:  # inf for a frequency near float32's smallest
        raise TrajectoryError(
            f"a sine of {min(freq1, freq2):g} Hz needs {points:.3g} rows; traj.tra holds at most {FILE_ROWS} "
            f"(the slowest frequency is {1 / (FILE_ROWS * TS):g} Hz)"
        )
    n = int(points)
    _check_rows(n, f"a sine of {min(freq1, freq2):g} Hz")
    f32 = np.float32
    rows = np.empty((n, 6), dtype=np.float32)
    t = np.empty(n, dtype=np.float64)
    for i in range(n):
        tt = float(f32(float(f32(i)) * TS))  # tt=(float)i*Ts;
        w1t, w2t = PI2 * f1 * tt, PI2 * f2 * tt
        rows[i] = (
            f32(a1 * math.sin(w1t)),
            f32(a2 * math.sin(w2t)),
            f32(PI2 * f1 * a1 * math.cos(w1t)),
            f32(PI2 * f2 * a2 * math.cos(w2t)),
            f32(-PI2 * f1 * a1 * PI2 * f1 * math.sin(w1t)),
            f32(-PI2 * f2 * a2 * PI2 * f2 * math.sin(w2t)),
        )
        t[i] = tt
    params = {"kind": "sin", "amp1": a1, "freq1": f1, "amp2": a2, "freq2": f2}
    return Trajectory(t, rows[:, 0:2].astype(float), rows[:, 2:4].astype(float), rows[:, 4:6].astype(float), params)


def circle_phase_coefficients(tf: float) -> np.ndarray:
    """a0..a7 of phi(t) (eq. 5.2) from eq. 5.6: phi 0 -> 2 pi over tf with
    zero velocity, acceleration and jerk at both ends."""
    rows = []
    for t in (0.0, tf):
        rows.append([t**k for k in range(8)])
        rows.append([k * t ** (k - 1) if k >= 1 else 0.0 for k in range(8)])
        rows.append([k * (k - 1) * t ** (k - 2) if k >= 2 else 0.0 for k in range(8)])
        rows.append([k * (k - 1) * (k - 2) * t ** (k - 3) if k >= 3 else 0.0 for k in range(8)])
    A = np.array([rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6], rows[7]])
    b = np.array([0, 0, 0, 0, 2 * np.pi, 0, 0, 0], dtype=float)
    return np.linalg.solve(A, b)


def circle(r=0.1, xc=0.48, yc=0.0, tf=4.0, elbow="down", l1=kinematics.L1, l2=kinematics.L2, margin=0.05):
    """The circle of Section 5.1: x = xc + r cos phi, y = yc + r sin phi
    (eq. 5.1), phi the 7th-order polynomial of eq. 5.2-5.6, joint angles by
    inverse kinematics (eq. 4.6-4.8), qd = J^-1 xd (eq. 4.5),
    qdd = J^-1 (xdd - Jdot qd).  (The scanned MATLAB's ddq expressions have
    OCR damage; this is the textbook form, checked against finite
    differences.)  Refused: a point out of reach, or one within `margin` of
    a singular configuration (|sin q2| < margin, eq. 4.4)."""
    r = _positive("radius r", r)
    tf = _positive("duration tf", tf)
    xc, yc = float(xc), float(yc)
    if not (math.isfinite(xc) and math.isfinite(yc)):
        raise TrajectoryError(f"the centre must be finite, got ({xc}, {yc})")
    n = int(round(tf / TS))
    _check_rows(n, f"a circle of tf = {tf:g} s")
    t = np.arange(n) * TS
    a = circle_phase_coefficients(tf)
    powers = np.vander(t, 8, increasing=True)
    phi = powers @ a
    dphi = powers[:, :7] @ (a[1:] * np.arange(1, 8))
    ddphi = powers[:, :6] @ (a[2:] * np.arange(2, 8) * np.arange(1, 7))
    x, y = xc + r * np.cos(phi), yc + r * np.sin(phi)
    dx, dy = -r * np.sin(phi) * dphi, r * np.cos(phi) * dphi
    ddx = -r * np.sin(phi) * ddphi - r * np.cos(phi) * dphi**2
    ddy = r * np.cos(phi) * ddphi - r * np.sin(phi) * dphi**2
    d = (x**2 + y**2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    for name, bad in (("leaves the workspace", np.abs(d) > 1.0), ("passes too near a singularity", None)):
        if bad is None:
            bad = np.sqrt(np.clip(1.0 - d * d, 0.0, 1.0)) < margin
        if bad.any():
            k = int(np.argmax(bad))
            raise TrajectoryError(
                f"the circle {name} at t = {t[k]:.3f} s, point ({x[k]:.4f}, {y[k]:.4f}) m "
                f"(reach {abs(l1 - l2):.4f}..{l1 + l2:.4f} m, |sin q2| >= {margin})"
            )
    q1, q2 = kinematics.inverse(x, y, elbow, l1, l2)
    q1 = np.unwrap(q1)  # a circle about the base must not jump by 2 pi
    J = kinematics.jacobian(q1, q2, l1, l2)
    qd = np.linalg.solve(J, np.stack([dx, dy], axis=-1)[..., None])[..., 0]
    w1, w12 = qd[:, 0], qd[:, 0] + qd[:, 1]
    jdot_qd = np.stack(
        [
            -l1 * np.cos(q1) * w1**2 - l2 * np.cos(q1 + q2) * w12**2,
            -l1 * np.sin(q1) * w1**2 - l2 * np.sin(q1 + q2) * w12**2,
        ],
        axis=-1,
    )
    qdd = np.linalg.solve(J, (np.stack([ddx, ddy], axis=-1) - jdot_qd)[..., None])[..., 0]
    params = {"kind": "circle", "r": r, "xc": xc, "yc": yc, "tf": tf, "elbow": elbow}
    return Trajectory(t, np.stack([q1, q2], axis=-1), qd, qdd, params)
