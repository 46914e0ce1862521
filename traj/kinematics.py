"""Kinematics of the two-link planar arm (Section 4.3)."""

from __future__ import annotations

import numpy as np

from nsklab.firmware import LINK_LENGTHS, InputError

L1, L2 = LINK_LENGTHS  # m, servo.c's l1, l2 (14.5 in, 9.5 in): the C's table, one source


def forward(q1, q2, l1=L1, l2=L2):
    """End-effector (x, y) [m] of joint angles (q1, q2) [rad] (eq. 4.1)."""
    return l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2)


def jacobian(q1, q2, l1=L1, l2=L2) -> np.ndarray:
    """J(q) of eq. 4.3, shape (..., 2, 2)."""
    s1, c1 = np.sin(q1), np.cos(q1)
    s12, c12 = np.sin(q1 + q2), np.cos(q1 + q2)
    return np.stack(
        [np.stack([-l1 * s1 - l2 * s12, -l2 * s12], axis=-1), np.stack([l1 * c1 + l2 * c12, l2 * c12], axis=-1)],
        axis=-2,
    )


def inverse(x, y, elbow="down", l1=L1, l2=L2):
    """Joint angles (q1, q2) [rad] reaching (x, y) [m] (eq. 4.6-4.8).

    elbow "down" takes q2 = +acos(d), the seed's MATLAB (Pddiff.m) choice;
    "up" takes q2 = -acos(d).  q1 = atan2(y, x) - atan2(l2 sin q2, l1 + l2 cos q2),
    the quadrant-safe form of eq. 4.7.
    """
    if elbow not in ("up", "down"):
        raise InputError(f"elbow must be 'up' or 'down', got {elbow!r}")
    d = (np.asarray(x) ** 2 + np.asarray(y) ** 2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)  # eq. 4.6
    q2 = np.arccos(np.clip(d, -1.0, 1.0)) * (1.0 if elbow == "down" else -1.0)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))  # eq. 4.7
    return q1, q2
