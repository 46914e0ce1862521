"""The RPL program of the lab PC (Rpl.c, Appendix A.2) on the emulator.

A Session is a working folder with the lab's files, an Executive and a
Runner.  The procedures are generators (see nsklab.host.core.runner) named as in Rpl.c.
Where the seed is wrong, the port says so:
  - go_point() waited with zWait_For(-7.0), which never returns by itself:
    here it waits until the home error and velocity settle (|e| < 1e-3 rad,
    |dq| < 0.01 rad/s for 0.2 s) and gives up after 10 s with a message.
  - after read_parameter() a controlflag still 7 (home) would never track:
    test() selects PD (10) and says so.
  - read_parameter() first emptied aaact.c (fopen "w"): the upload now keeps
    earlier files as numbered backups instead.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np

from nsklab import traj
from nsklab.firmware import Firmware, build_info, write_address_c
from nsklab.host.lab import files as labfiles
from nsklab.host.core.executive import Executive, Pacer
from nsklab.host.lab.record import emulator_version, frozen, record_name, sidecar_name, write_record, write_sidecar
from nsklab.host.core.runner import RPLError, Runner, Ticks, Until, seconds
from nsklab.plant import NSKArm

C2R = 0.00004091

CONTROLLERS = {"PD": 10, "CT": 3, "AC": 4, "ACS": 1, "ACD": 2, "CTL": 8}
FLAG_NAMES = {10: "PD", 3: "CT", 4: "AC", 1: "ACS", 2: "ACD", 8: "CT+LuGre", 7: "home", 100: "inactive",
              98: "stay", 97: "zero", 99: "reset", 0: "no controller"}  # fmt: skip

# Section 5.2's gains and initial estimates, as an addresss.c gives them.
SECTION_5_2 = {
    "VF_kp1": 85 * 24, "VF_kp2": 18 * 4, "VF_kd1": 1.9 * 24, "VF_kd2": 1.9 * 4,  # servo.c's PD gains
    "VF_lamap1": 15, "VF_lamap2": 15, "VF_lamai1": 0, "VF_lamai2": 0,  # Lambda_p = diag(15, 15)
    "VF_Fv1": 100, "VF_Fv2": 25,  # Lambda_v = diag(100, 25)
    "VF_gAmmap1": 1, "VF_gAmmap2": 0.2, "VF_gAmmap3": 0.2,  # Gamma = diag(1, 0.2, 0.2)
    "VF_gAmmaf1": 1, "VF_gAmmaf2": 1, "VF_gAmmag1": 1, "VF_gAmmag2": 1,  # Gamma_fs = diag(1, 1, 1, 1)
    "VF_gamma01": 100, "VF_gamma02": 25, "VF_gamma11": 100, "VF_gamma12": 25,  # Gamma_0, Gamma_1
    "VF_gamma31": 100, "VF_gamma32": 25,  # Gamma_3 = diag(100, 25)
    "VF_p1": 1.7, "VF_p2": 0.5, "VF_p3": 0.5,  # beta_hat(0)
}  # fmt: skip

# the seed's $command codes
KEY_F1, KEY_F10, KEY_F12 = 59, 68, 88
KEY_INACTIVE, KEY_STAY, KEY_ZERO = 91, 92, 93


def controller_flag(name) -> int:
    """PD, CT, AC, ACS, ACD, CTL or a seed number -> controlflag."""
    text = str(name).upper()
    if text in CONTROLLERS:
        return CONTROLLERS[text]
    try:
        number = float(name)
    except ValueError:
        raise ValueError(f"unknown controller {name!r}: use PD, CT, AC, ACS, ACD, CTL or a number") from None
    if number != int(number):
        raise ValueError(f"controller number must be whole, got {name!r}")
    return int(number)


def init_workdir(folder, overwrite: bool = False) -> list[str]:
    """`rpl init`: a working set of lab files (address.c, addresss.c with
    Section 5.2's gains, aaa.c for the sine experiment with ACD saving in mode
    5, traj.tra with the thesis's sine).  Existing files are kept unless
    `overwrite`; returns the files written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []

    def want(name):
        return overwrite or not (folder / name).exists()

    if want("address.c"):
        write_address_c(folder / "address.c")
        written.append("address.c")
    if want("addresss.c"):
        from nsklab.traj.atomic import write_text

        write_text(folder / "addresss.c", labfiles.parameter_text(Firmware(), SECTION_5_2))
        written.append("addresss.c")
    if want("aaa.c"):
        labfiles.write_experiment(folder / "aaa.c", labfiles.Experiment(0.8, 0.2, 0.8, 0.2, 2, 5, "aaact.c"))
        written.append("aaa.c")
    if want("traj.tra"):
        traj.write_tra(folder / "traj.tra", traj.sine(0.8, 0.2, 0.8, 0.2))
        written.append("traj.tra")
    return written


def cycle_points(rows: np.ndarray) -> int:
    """The cycle length of a traj.tra: its rows up to the final run of rows
    equal to the last (Download_sin() pads with repeats of the last row)."""
    last = rows[-1]
    n = len(rows)
    while n > 1 and np.array_equal(rows[n - 2], last):
        n -= 1
    return n


class Session:
    """One lab session in a working folder."""

    def __init__(self, workdir=".", impl: str = "c", speed: float | None = 1.0, friction: str = "lugre",
                 payload: float = 0.0, arm: NSKArm | None = None):  # fmt: skip
        self.workdir = Path(workdir)
        fw = Firmware() if impl == "c" else _reference()
        self.impl = impl
        self.ex = Executive(fw, arm or NSKArm(friction=friction, payload=payload))
        self.runner = Runner(self.ex, Pacer(speed))
        self.experiment: labfiles.Experiment | None = None
        self.points: int | None = None  # VI_PTS of the loaded trajectory
        self.trajectory_name = ""
        self.last_key = 0
        self.saved_k = 0  # k when a run was stopped by a key, for the upload
        self.saved_mode: int | None = None
        self.uploads: list[labfiles.Upload] = []
        self.watch: list[str] = []  # variables the shell's status line shows
        self.background_uploads = False  # the shell writes uploads off the executive thread
        self.trajectory_info: dict = {}
        self.ex.start_recording()  # every session is recorded: uploads can be replayed

    @property
    def fw(self):
        return self.ex.fw

    def path(self, name) -> Path:
        p = Path(name)
        return p if p.is_absolute() else self.workdir / p

    def say(self, text: str) -> None:
        self.runner.say(text)

    # -- keys ------------------------------------------------------------------------
    def press(self, code: int) -> str:
        """A key of the lab PC, by the seed's $command code; returns what it did."""
        self.last_key = code
        if KEY_F1 <= code <= KEY_F10:
            flag = code - 58
            self.ex.key("VF_controlflag", float(flag))
            return f"F{flag}: controller {FLAG_NAMES.get(flag, flag)}"
        if code == KEY_F12:
            self.ex.key("VF_csaveflag", 100.0)
            return "F12: save trigger (at the cycle end: controller VF_controlflag1, save mode VF_csaveflag1, 7 cycles)"
        if code in (KEY_INACTIVE, KEY_STAY, KEY_ZERO):
            return self.end_run(code)
        raise ValueError(f"no key with code {code}")

    def keep_saved(self) -> None:
        """Remember how much was saved: Slave_Trigger(0) and the stop modes
        reset k, but TF_output keeps the data and the upload needs its length."""
        if self.fw["k"]:
            self.saved_k, self.saved_mode = self.fw["k"], labfiles.save_mode_of(self.fw)

    def end_run(self, code: int) -> str:
        """inactive (91), stay (92), zero (93): end the run, keep what was saved."""
        self.keep_saved()
        self.runner.cancel_program()
        flag = {KEY_INACTIVE: 100, KEY_STAY: 98, KEY_ZERO: 97}[code]
        self.last_key = code

        def ending():
            self.ex.key("VF_controlflag", float(flag))
            yield Ticks(1)
            if flag != 100:  # then hold where it is / at zero with PID (trigger off)
                self.ex.put("VF_controlflag", 10.0)
                yield Ticks(1)

        self.runner.start_program(ending(), FLAG_NAMES[flag])
        kept = f"; {self.saved_k} words saved are kept for 'upload'" if self.saved_k else ""
        what = {100: "inactive: zero torque", 98: "stay: holding the arm where it is", 97: "zero: back to 0 and hold"}
        return what[flag] + kept

    # -- RPL procedures (generators) ----------------------------------------------------
    def wait_for(self, s: float):
        """Wait_For(s) in emulated time."""
        yield seconds(s)

    def set_current_ref(self):
        self.ex.put("ref1", float(self.ex.arm.counts()[0]))
        self.ex.put("ref2", float(self.ex.arm.counts()[1]))
        yield Ticks(0)

    def go_point(self, timeout: float = 10.0):
        """Home to (VF_q1, VF_q2) with the firmware's mode 7 PID, wait until
        settled (|e| < 1e-3 rad and |dq| < 0.01 rad/s for 0.2 s), then hold."""
        self.ex.put("VF_controlflag", 7.0)
        yield Ticks(1)
        calm = {"ticks": 0}

        def settled():
            fw = self.fw
            ok = max(abs(fw["err1"]), abs(fw["err2"])) < 1e-3 and max(abs(fw["dq1"]), abs(fw["dq2"])) < 0.01
            calm["ticks"] = calm["ticks"] + 1 if ok else 0
            return calm["ticks"] >= 100

        yield Until(
            settled,
            int(timeout / 0.002),
            f"go_point: the arm did not settle at (VF_q1, VF_q2) within {timeout:g} s "
            f"(check the PD gains VF_kp1/VF_kd1 and VF_tau1max, or press F7 again)",
        )
        yield seconds(1.0)  # zWait_For(1.0)
        yield from self.set_current_ref()

    def off_tick(self, work, ticks: int = 50):
        """Run `work()` (file reading, parsing) on a helper thread while the
        arm keeps ticking, and take its result after exactly `ticks` ticks
        (waiting longer only if it is not done: at 'max' speed).  The result
        arrives at the same tick at any pacing, and real time stays on time."""
        box = {}

        def job():
            try:
                box["value"] = work()
            except Exception as exc:  # re-raised on the program's side
                box["error"] = exc

        thread = threading.Thread(target=job, name="rpl-io", daemon=True)
        thread.start()
        yield Ticks(ticks)
        thread.join()
        if "error" in box:
            raise box["error"]
        return box["value"]

    def read_parameter(self, name="addresss.c"):
        """Load the parameter file: each value written, then 0.1 s (as the seed)."""
        entries = yield from self.off_tick(lambda: labfiles.read_addresses(self.path(name)))
        writes = labfiles.check_parameters(self.fw, entries, name)
        for var, value in writes:
            self.ex.put(var, value)
            yield seconds(0.1)
        self.say(f"{name}: {len(writes)} parameters loaded")

    def read_data_from_file(self, name="aaa.c"):
        e = yield from self.off_tick(lambda: labfiles.read_experiment(self.path(name)))
        self.experiment = e
        self.ex.put("VF_controlflag1", e.controller)
        self.ex.put("VF_csaveflag1", e.save)
        self.say(
            f"[Amp1:{e.amp1:g} Freq1:{e.freq1:g} Amp2:{e.amp2:g} Freq2:{e.freq2:g} "
            f"ctr:{e.controller:g} save:{e.save:g} saveto:{e.saveto}]"
        )

    def read_traj_from_file(self, name="traj.tra"):
        rows = yield from self.off_tick(lambda: traj.read_tra(self.path(name)))
        self.ex.load_tables(rows)  # between ticks: the program runs between ticks
        self.points = cycle_points(rows)
        self.trajectory_name = name
        self.trajectory_info = {"kind": "file", "file": name, "points": self.points}
        self.say(f"{name}: {len(rows)} rows, {self.points} points per cycle")

    def download(self, trajectory: traj.Trajectory, name="traj.tra"):
        """Write a generated trajectory to traj.tra and read it back (Download_sin)."""
        traj.write_tra(self.path(name), trajectory)
        yield from self.read_traj_from_file(name)
        self.points = trajectory.points
        self.trajectory_info = dict(trajectory.params, points=trajectory.points)

    def test(self):
        """Rpl.c's test(): home, parameters, experiment, trajectory, the run
        until the cycles are done (keys work), hold, upload."""
        self.ex.slave_trigger(0.0)
        self.ex.torque_mode_on()
        self.ex.put("VF_controlflag", 99.0)
        yield seconds(0.1)
        yield from self.go_point()
        yield from self.read_parameter()
        if self.fw["VF_controlflag"] == 7.0:
            self.ex.put("VF_controlflag", 10.0)
            self.say("controlflag was still 7 (home) after the parameters: PD (10) selected; F1-F10 choose another")
        yield from self.read_data_from_file()
        yield from self.read_traj_from_file()
        yield from self.track(cycles=None)
        self.upload(self.experiment.saveto if self.experiment else "aaact.c", background=self.background_uploads)

    def track(self, cycles: int | None):
        """VI_PTS, VF_CYCNUM, Slave_Trigger(1), wait until the cycles are done,
        set_current_ref(), Slave_Trigger(0), Wait_For(.5)."""
        if self.points is None:
            raise RPLError("no trajectory loaded: use 'sin', 'circle' or 'load' first")
        self.ex.put("VI_PTS", self.points)
        if cycles is None:
            cycles = self.fw["VF_CYCNUM"]
            if cycles < 1:
                cycles = 1  # CYC_NUM
        self.ex.put("VF_CYCNUM", float(cycles))
        self.ex.slave_trigger(1.0)
        yield Ticks(2)
        yield Until(lambda: self.fw["VF_CYCNUM"] <= 0 and self.fw["i"] > self.points)
        self.keep_saved()
        yield from self.set_current_ref()
        self.ex.slave_trigger(0.0)
        yield seconds(0.5)

    # -- files ----------------------------------------------------------------------------
    def upload(self, name="aaact.c", reference="aaaref.c", background: bool = False):
        """Upload_Table1(): what was saved to `name`, the table to `reference`.
        The data is copied at once; with `background` the files are formatted
        and written on another thread, so that the ticks are not held up."""
        if self.fw["k"] == 0 and self.saved_k:  # a stop reset k; TF_output still has the data
            data = labfiles.capture(self.fw, self.points, k=self.saved_k, mode=self.saved_mode)
        else:
            data = labfiles.capture(self.fw, self.points)
        recorder = frozen(self.ex.recorder) if self.ex.recorder is not None else None
        info = self.sidecar_info(data, name, reference)

        def write():
            try:
                up = labfiles.write_upload(data, self.path(name), self.path(reference))
                if recorder is not None:
                    rec = record_name(self.path(name))
                    info["record_sha256"] = write_record(rec, recorder, data.records)
                    info["record_ticks"] = recorder.ticks()
                    write_sidecar(sidecar_name(self.path(name)), info)
            except OSError as exc:
                self.say(f"upload to {name} failed: {exc}")
                return None
            self.uploads.append(up)
            backups = f" (earlier kept as {', '.join(os.path.basename(b) for b in up.backups)})" if up.backups else ""
            self.say(f"uploaded {up.records} records of save mode {up.mode} to {name}, table to {reference}{backups}")
            return up

        if not background:
            return write()
        threading.Thread(target=write, name="upload").start()
        return None

    def sidecar_info(self, data, name, reference) -> dict:
        """The upload's sidecar: what aaact.c itself cannot say."""
        fw = self.fw
        arm = self.ex.arm
        columns = labfiles.upload_columns(data.mode)
        scale = {c: 1.0 for c in columns}
        if data.mode == 0:
            scale.update({"VF_z01/t2c_1": 1 / 8.3551, "VF_z02/t2c_2": 1 / 51.75})
        actions = self.ex.recorder.actions if self.ex.recorder else []
        flags = sorted({float(fw["VF_controlflag"])} | {float(v) for _, n, v, _ in actions if n == "VF_controlflag"})
        return {
            "upload": os.path.basename(os.fspath(name)),
            "reference": os.path.basename(os.fspath(reference)),
            "save_mode": data.mode,
            "records": int(len(data.records)),
            "columns": [
                {"name": c, "unit": labfiles.UNITS.get(c.split("/")[0], ""), "scale": scale[c]} for c in columns
            ],  # fmt: skip
            "controllers": [{"flag": f, "name": FLAG_NAMES.get(int(f), str(f))} for f in flags if f == f],
            "trajectory": self.trajectory_info,
            "points": self.points,
            "gains": {n: fw[n] for n in SECTION_5_2},
            "plant": {
                "friction": arm.friction_name,
                "mode": arm.mode,
                "substeps": arm.substeps,
                "payload_kg": arm.payload,
                "p": [arm.params.p1, arm.params.p2, arm.params.p3],
                "resolver_noise_counts": arm.resolver_noise,
            },
            "firmware": {"implementation": self.impl, **build_info()},
            "emulator_version": emulator_version(),
            "record_file": os.path.basename(record_name(name)),
            "record_sha256": None,
        }

    # -- status ------------------------------------------------------------------------------
    def status(self) -> dict:
        fw = self.fw
        flag = fw["VF_controlflag"]
        rep = self.runner.pacer.report()
        speed = self.runner.pacer.speed
        return {
            "cycles": fw["VF_CYCNUM"],
            "key": self.last_key,
            "p": (fw["VF_p1"], fw["VF_p2"], fw["VF_p3"]),
            "e": (fw["VF_abs_err1"], fw["VF_abs_err2"]),
            "controller": FLAG_NAMES.get(int(flag), f"{flag:g}") if flag == flag else "NaN",
            "trigger": fw["Host_Trigger"],
            "time": self.ex.time,
            "speed": "max" if speed is None else f"{speed:g}x",
            "paused": self.runner.paused,
            "late": rep["late"],
            "worst_ms": rep["worst_ms"],
            "program": self.runner.program_name if self.runner.busy else "",
            "save": fw["VF_csaveflag"],
            "k": fw["k"],
        }


def _reference():
    from nsklab.firmware.reference import ReferenceFirmware

    return ReferenceFirmware()
