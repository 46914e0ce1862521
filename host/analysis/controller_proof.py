"""Which controller, with which gains, made a lab log: proven from the log,
not taken from aaa.c, addresss.c or the options.

The claimed controller is replayed first, its estimates starting from
addresss.c's values (where the lab's test() and `rpl run` without warm-up
start them); when its torque and logged estimates do not come back, every
controller of the table (nsklab.host.core.controllers) is tried, then PD
with gains fitted to the logged torque.  What explains the log is named;
when nothing does, the verdict says what the log does not hold (an adaptive
controller's estimates when saving began, serr under a non-zero VF_lamai)
and why no later record determines it, or that the torque differs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nsklab.firmware import TS
from nsklab.host.core.controllers import CONTROLLERS, flag_name

ADAPTIVE = {1: ("VF_p1", "VF_p2", "VF_p3", "VF_f1", "VF_f2", "VF_g1", "VF_g2"),
            4: ("VF_p1", "VF_p2", "VF_p3"),
            2: ("VF_p1", "VF_p2", "VF_p3", "VF_z01", "VF_z02", "VF_z11", "VF_z12", "VF_beta01", "VF_beta02",
                "VF_beta11", "VF_beta12", "VF_beta31", "VF_beta32"),
            8: ("VF_z01", "VF_z02", "VF_z11", "VF_z12", "VF_beta01", "VF_beta02", "VF_beta11", "VF_beta12",
                "VF_beta31", "VF_beta32")}  # fmt: skip
"""The estimates and observer states each adaptive control law's torque depends on (servo.c)."""

SLIDING = (1, 2, 3, 4, 8)
"""The control laws whose reference velocity weighs serr, the integral of err, by VF_lamai (eq. 3.18)."""

START_RECORDS = 20
"""An adaptive controller started from the wrong estimates misses the torque
from its first records on; one that gives it back on this many first
records had the right start, and a later miss is a difference."""

FEW = 0.01
"""A controller explains a log when its torque comes back on all records but
at most this share (those few are then differences of the log: edits)."""

PD_GAINS = (("VF_kp1", "VF_kd1", "err1", "u1", "t2c_1", "VF_tau1max"),
            ("VF_kp2", "VF_kd2", "err2", "u2", "t2c_2", "VF_tau2max"))  # fmt: skip


@dataclass
class Candidates:
    """What the proof needs of a log: the claimed controller and where the
    claim comes from, a replay (flag, gains) -> saved records, the records
    a replay misses, how many records are judged and from which, the
    parameter file's VF_lamai1, VF_lamai2, a PD gain fit (misses -> gains)
    and the parameter file's PD gains."""

    claimed: int
    source: str
    replay: Callable
    misses: Callable
    judged: int
    u_from: int
    lamai: tuple
    fit_pd: Callable
    folder_gains: dict


@dataclass
class Verdict:
    """The controller (and gains: None, addresss.c's) the log is judged
    under, the line that says why, whether the claim stands, and whether
    the state producing the torque is known (else it is not judged)."""

    flag: int
    line: str
    ok: bool = True
    gains: dict | None = None
    state_known: bool = True


def _explains(missed: np.ndarray, judged: int) -> bool:
    return len(missed) <= FEW * judged


def prove_controller(c: Candidates, infer: bool) -> Verdict:
    claimed, source = c.claimed, c.source
    name = f"{flag_name(claimed)} (flag {claimed}, {source})"
    said = f"{flag_name(claimed)} {source}" if source == "as aaa.c says" else f"{flag_name(claimed)} ({source})"
    tail = " (--infer: judged under it)" if infer else " (--infer judges under it)"
    missed = {claimed: c.misses(c.replay(claimed))}
    serr = claimed in SLIDING and any(v != 0 for v in c.lamai)
    if len(missed[claimed]):
        for flag in dict.fromkeys(CONTROLLERS.values()):
            missed.setdefault(flag, c.misses(c.replay(flag)))
    best = min(missed, key=lambda f: (len(missed[f]), f != claimed))
    if _explains(missed[claimed], c.judged) and len(missed[claimed]) <= len(missed[best]):
        line = f"controller {name}: its torque and estimates come back from the log: proven"
        if serr:
            line += " (with serr1 = serr2 = 0 when saving began, which the log bears out)"
        return Verdict(claimed, line)
    if _explains(missed[best], c.judged):
        line = f"the log is explained by {flag_name(best)} (flag {best}), not by {said}" + tail
        return Verdict(best if infer else claimed, line, ok=infer)
    first_miss = int(missed[claimed][0])
    tried = ", ".join(flag_name(f) for f in missed)
    gains = c.fit_pd(lambda g: c.misses(c.replay(10, g)))
    if gains is not None:
        stated = ", ".join(f"{k} = {v:g}" for k, v in gains.items())
        folder = ", ".join(f"{c.folder_gains[k]:g}" for k in gains)
        line = (f"the log is explained by PD (flag 10) with {stated} (addresss.c: {folder}), not by {said} with "
                "addresss.c's gains" + tail)  # fmt: skip
        return Verdict(10, line, ok=infer, gains=gains) if infer else Verdict(claimed, line, ok=False)
    if serr:
        link = 1 if c.lamai[0] != 0 else 2
        line = (f"controller {name}: not proven -- its reference velocity weighs serr{link}, the integral of err "
                f"since the firmware started, by VF_lamai{link} = {c.lamai[link - 1]:g}; serr is not in the log, and "
                "an integral's start never washes out, so no record's torque is determined (it does not come back "
                f"from record {first_miss} with serr = 0; no other controller explains the log: tried "
                f"{tried})")  # fmt: skip
        return Verdict(claimed, line, state_known=False)
    if claimed in ADAPTIVE and first_miss >= c.u_from + START_RECORDS:
        line = (f"controller {name}: its torque comes back on records {c.u_from}-{first_miss - 1} and not from "
                f"record {first_miss} on: the estimates' start is right (an adapted start shows from the first "
                "records), so what follows are differences")  # fmt: skip
        return Verdict(claimed, line)
    if claimed in ADAPTIVE:
        line = (f"controller {name}: not proven -- its torque depends on {', '.join(ADAPTIVE[claimed])} when saving "
                "began, which the log does not hold; started from addresss.c's values (where the lab's test() and "
                f"`rpl run` without warm-up start them) it does not come back from record {first_miss} on, and no "
                f"other controller explains the log (tried {tried}): the estimates had adapted before saving "
                "began; they integrate the error, so their start never washes out and no later record determines "
                "them")  # fmt: skip
        return Verdict(claimed, line, state_known=False)
    line = (f"controller {name}: its torque does not come back from record {first_miss} on, and no controller "
            f"explains the log (tried {tried}, and PD with gains fitted to the torque): the gains of addresss.c are "
            "not the run's?")  # fmt: skip
    return Verdict(claimed, line, ok=False)


def fit_pd_gains(logged: dict, u_from: int, fw, misses: Callable, judged: int) -> dict | None:
    """PD's gains that give the logged torque back, when the folder's do not.

    u = trunc(-(kp e + kd edot) t2c) (servo.c, PD) is linear in kp, kd: a
    least-squares fit over the unsaturated records (e and edot from the
    logged err, u's truncation interval's middle) gives them to a few
    digits; each is then written with 3 to 7 significant digits, as a
    parameter file writes gains, and the one whose replay `misses` no more
    than a few records is returned (None: none, or no u logged).  `fw`
    holds the parameter file's t2c and torque limits."""
    if "u1" not in logged or len(logged["u1"]) < 10:
        return None
    fit = {}
    for kp, kd, e, u, t2c, taumax in PD_GAINS:
        err = logged[e]
        edot = np.diff(err) / TS
        counts = logged[u][1:]
        mid = (counts + 0.5 * np.sign(counts)) / fw[t2c]
        use = np.abs(counts) < fw[taumax] * fw[t2c] - 1
        use[: max(0, u_from - 1)] = False
        if use.sum() < 3:
            return None
        (p, d), *_ = np.linalg.lstsq(np.column_stack([err[1:], edot])[use], -mid[use], rcond=None)
        fit[kp], fit[kd] = float(p), float(d)
    for digits in range(3, 8):
        gains = {k: float(f"{v:.{digits}g}") for k, v in fit.items()}
        if _explains(misses(gains), judged):
            return gains
    return None
