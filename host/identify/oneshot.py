"""`rpl identify oneshot`: one experiment the lab's own firmware can run, and
the joint estimate of all six LuGre parameters of both links from its log
(nsklab.host.identify.joint).

The experiment is an ordinary `rpl run`: the tool writes a traj.tra, the
firmware's PD (or CT) tracks it once, saving in mode 0 (or 6: err, dq and u
are what the estimator reads), and the upload is the lab's aaact.c, aaaref.c,
aaa.c and addresss.c.  The estimate then reads only those files (as
`--from-log` does with a lab's own), never the run's sidecar or record.

The trajectory, for each link at once, designed from the seed's values (the
lab's prior; a plant within x0.5-x2 of them is still excited well):
  0-2.3 s     slow sweeps, each way: from rest, the reference creeps off at
              0.15 ws while the bristles hold the arm (pre-sliding: the PD's
              torque builds up to break-away, beta0 and beta1), then its
              velocity rises exponentially to 4 ws in 1 s (equal time per
              factor of velocity: the whole Stribeck curve crossed slowly:
              Fs, ws), then back to rest in 0.15 s;
  2.3-4.68 s  one period of a fast velocity sine, 2.5 rad/s: Fc and beta2
              (and the inertia, for the rigid-body option).
Its 2340 points are what save mode 0 holds (the DSP saves while k < 0x7ff0,
14 words a record).  The PD's gains are Section 5.2's with kp x4 and kd x2:
slow motion on the weaker gains sticks and slips (the Stribeck curve's
negative slope exceeds the link-2 kd of 7.6), which the filter cannot follow.

Decided, against the issue's sketch of separate pre-sliding dwells: a 0.8 s
pre-sliding sine (0.3 Fs at 2.5 Hz) first, or dwells at rest between the
sweeps, made every estimate worse (on 30 random plants the worst ws error
went from 0.7 % to 3.6 %, and 0.3 s dwells gave 12 %): the arm moves a few
resolver counts there, and the bristles' force follows the sub-count motion
the counts do not show.  The pre-sliding the estimate uses is the stick at
each sweep's start, where the torque ramps up through the whole pre-sliding
range within tens of counts of travel.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from nsklab.firmware import SAVE_GUARD, SAVE_LAYOUTS, TS, InputError
from nsklab.host.identify.failures import ExperimentStopped
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2
from nsklab.traj import Trajectory, write_tra

POINTS = -(-SAVE_GUARD // len(SAVE_LAYOUTS[0]))  # ceil(0x7ff0 / 14) = 2340: the records save mode 0 holds
SWEEP_SECONDS, SWEEP_STOP_SECONDS, SWEEP_FROM, SWEEP_TO = 1.0, 0.15, 0.15, 4.0  # the velocities: times ws
FAST_VELOCITY = 2.5  # rad/s
KP_TIMES, KD_TIMES = 4.0, 2.0  # the experiment's gains: Section 5.2's times these
SAVE_MODES = (0, 6)  # the save modes that log err, dq and u


def experiment_gains() -> dict[str, float]:
    """The PD gains of the experiment, as its addresss.c gives them: Section
    5.2's kp times KP_TIMES, kd times KD_TIMES."""
    from nsklab.host.core.spec import SECTION_5_2

    times = {"VF_kp1": KP_TIMES, "VF_kp2": KP_TIMES, "VF_kd1": KD_TIMES, "VF_kd2": KD_TIMES}
    return {name: SECTION_5_2[name] * k for name, k in times.items()}


EXCITATION = {"generator": "oneshot"}  # what traj.tra.json says of the excitation: an experiment folder oneshot filled


def design(lugre=(LUGRE_LINK1, LUGRE_LINK2)) -> Trajectory:
    """The oneshot trajectory (module docstring) for a prior `lugre`."""
    t = np.arange(POINTS) * TS
    qs, vs, accs = [], [], []
    for s in lugre:
        v = np.zeros(POINTS)
        t0, lo, hi = 0.0, SWEEP_FROM * s.ws, SWEEP_TO * s.ws
        for sign in (1.0, -1.0):
            m = (t >= t0) & (t < t0 + SWEEP_SECONDS)
            v[m] = sign * lo * np.exp((t[m] - t0) / SWEEP_SECONDS * math.log(hi / lo))
            t0 += SWEEP_SECONDS
            m = (t >= t0) & (t < t0 + SWEEP_STOP_SECONDS)
            v[m] = sign * hi * 0.5 * (1 + np.cos(math.pi * (t[m] - t0) / SWEEP_STOP_SECONDS))
            t0 += SWEEP_STOP_SECONDS
        period = (POINTS - 1) * TS - t0
        m = t >= t0
        v[m] = FAST_VELOCITY * np.sin(2 * math.pi * (t[m] - t0) / period)
        qs.append(np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * TS)]))  # the positions of v
        vs.append(v)
        accs.append(np.gradient(v, TS))
    return Trajectory(t, np.column_stack(qs), np.column_stack(vs), np.column_stack(accs), dict(EXCITATION))


def run_experiment(out, lugre=None, noise: float = 0.0, seed: int = 0, controller: str = "PD",
                   save_mode: int = 0) -> Path:  # fmt: skip
    """Write DIR/traj.tra, track it once on the emulated arm whose plant
    friction is `lugre` (None: the seed's), save in `save_mode`, upload the
    lab files to `out`; returns the path of aaact.c."""
    from nsklab.firmware import Firmware
    from nsklab.host.core.controllers import controller_flag
    from nsklab.host.core.spec import SECTION_5_2, ExperimentSpec
    from nsklab.host.identify.files import plant_settings
    from nsklab.host.lab import files as labfiles
    from nsklab.host.lab.pc import run_in_workdir
    from nsklab.traj.atomic import make_folder, write_text

    if save_mode not in SAVE_MODES:
        raise InputError(f"save mode {save_mode}: oneshot saves in mode 0 or 6 (they log err, dq and u)")
    out = Path(out)
    make_folder(out)
    # the lab files of the experiment, as the lab would leave them beside the log: the table, the
    # experiment (no sine: its amplitudes 0), the gains
    write_tra(out / "traj.tra", design())
    flag = controller_flag(controller)
    labfiles.write_experiment(out / "aaa.c", labfiles.Experiment(0, 0, 0, 0, flag, save_mode, "aaact.c"))
    write_text(out / "addresss.c", labfiles.parameter_text(Firmware(), {**SECTION_5_2, **experiment_gains()}))
    settings = (plant_settings(lugre) if lugre is not None else []) + [("plant.resolver_noise", float(noise))]
    spec = ExperimentSpec(controller=controller, traj="traj.tra", cycles=1, save_mode=save_mode, seed=seed)
    result = run_in_workdir(out, spec.with_settings(settings), out="aaact.c")
    if result.interrupted:  # Ctrl-C: what was saved is uploaded; nothing is estimated from a cut log
        raise KeyboardInterrupt
    if result.stopped:  # exit 3 as rpl run's; the lab files and what was saved stay in `out`
        raise ExperimentStopped(f"identify oneshot: the experiment stopped for safety at {result.stopped}: nothing "
                                "identified")  # fmt: skip
    return out / "aaact.c"


def read_log(log, save_mode: int | None = None):
    """(q [rad], tau [N m], notes) of a lab log in save mode 0 or 6, from
    aaact.c and the aaaref.c (and aaa.c, addresss.c) beside it, no sidecar:
    positions rebuilt as round((err + q_d) / c2r) counts
    (nsklab.host.analysis.lab_replay), torque as u / t2c with u clipped to the
    12-bit D/A's range (what the drive got), t2c_1 and t2c_2 those addresss.c
    gives, else the seed's.  Records past what the DSP saved are left out."""
    from nsklab.firmware import C2R, T2C, Firmware
    from nsklab.host.analysis.lab_replay import rebuild_positions
    from nsklab.host.lab import files as labfiles
    from nsklab.host.lab.record import RecordError
    from nsklab.plant import DriveParameters

    rebuilt = rebuild_positions(log, save_mode)
    if rebuilt.mode not in SAVE_MODES:
        raise RecordError(f"{log}: save mode {rebuilt.mode} does not log err, dq and u; oneshot reads mode 0 or 6")
    notes = list(rebuilt.notes)
    t2c = dict(zip(("t2c_1", "t2c_2"), T2C))
    params = rebuilt.log.parent / "addresss.c"
    if params.exists():
        entries = labfiles.read_addresses(params, params.parent)  # beside the log, no link out of its folder
        given = dict(labfiles.check_parameters(Firmware(), entries, "addresss.c"))
        for name in t2c:
            if name in given and given[name] != t2c[name]:
                t2c[name] = given[name]
                notes.append(f"{name} = {given[name]:g} D/A counts per N m, from addresss.c")
    if not all(v > 0 for v in t2c.values()):
        raise RecordError(f"{params}: t2c_1 and t2c_2 must be positive (D/A counts per N m), got {t2c}")
    u = np.column_stack([rebuilt.columns["u1"], rebuilt.columns["u2"]])[: rebuilt.end]
    dac = DriveParameters()
    tau = np.clip(u, dac.dac_min, dac.dac_max) / np.array([t2c["t2c_1"], t2c["t2c_2"]])
    return rebuilt.counts * C2R, tau, notes
