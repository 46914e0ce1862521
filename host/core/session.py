"""The lab session without files: the executive, the runner, the lab PC's
keys and the RPL procedures that need no file (Rpl.c, Appendix A.2).

The procedures are generators (see nsklab.host.core.runner) named as in
Rpl.c; the ones that read or write the lab's files live in the lab room
(nsklab.host.lab.pc.LabPC, a Session in a working folder).  Where the seed is
wrong, the port says so:
  - go_point()'s zWait_For(-7.0) leaves on `fabs(tmp2)<0.04 && fabs(tmp1)<0.05`,
    where tmp1, tmp2 are Rpl.c's own scratch floats (`float tmp1,tmp2;`), not
    read from the DSP: 0 at test()'s go_point, so it leaves at its first pass and
    the homing is zWait_For(1.0)'s second.  A second go_point in the seed would
    find aaa.c's controller and save mode in them and never return; here every
    go_point is the first one (README, H1).
"""

from __future__ import annotations

import threading

from nsklab.firmware import Firmware, FirmwareLike, InputError
from nsklab.host.core.controllers import (
    FLAG_NAMES,
    KEY_F1,
    KEY_F10,
    KEY_F12,
    KEY_INACTIVE,
    KEY_STAY,
    KEY_ZERO,
    flag_name,
)
from nsklab.host.core.executive import Executive, Pacer
from nsklab.host.core.recording import HostInput, save_mode_of
from nsklab.host.core.runner import RPLError, Runner, Ticks, Until, seconds
from nsklab.plant import NSKArm


def make_firmware(impl: str = "c") -> FirmwareLike:
    """A fresh firmware: the C one ("c") or the Python reference."""
    if impl == "c":
        return Firmware()
    if impl == "reference":
        from nsklab.firmware.reference import ReferenceFirmware

        return ReferenceFirmware()
    raise InputError(f"unknown firmware implementation {impl!r}: c or reference")


class Session:
    """One lab session: firmware, arm, executive, runner; recorded from the
    start, so that whatever it saves can be replayed."""

    def __init__(self, impl: str = "c", speed: float | None = 1.0, friction: str = "lugre", payload: float = 0.0,
                 arm: NSKArm | None = None):  # fmt: skip
        self.impl = impl
        self.ex = Executive(make_firmware(impl), arm or NSKArm(friction=friction, payload=payload))
        self.runner = Runner(self.ex, Pacer(speed))
        self.points: int | None = None  # VI_PTS of the loaded trajectory
        self.trajectory_name = ""
        self.trajectory_info: dict = {}
        self.last_key = 0
        self.saved_k = 0  # k when a run was stopped by a key, for the upload
        self.saved_mode: int | None = None
        self.watch: list[str] = []  # variables the shell's status line shows
        self.ex.start_recording()

    @property
    def fw(self) -> FirmwareLike:
        return self.ex.fw

    @property
    def arm(self) -> NSKArm:
        return self.ex.arm

    @property
    def recorder(self):
        return self.ex.recorder

    @property
    def stage_descriptions(self) -> dict:
        from nsklab.host.core.stages import declaration

        return {"sensor": [declaration(s) for s in self.ex.sensor_stages],
                "actuator": [declaration(s) for s in self.ex.actuator_stages]}  # fmt: skip

    def say(self, text: str) -> None:
        self.runner.say(text)

    # -- keys ------------------------------------------------------------------------
    def press(self, code: int) -> str:
        """A key of the lab PC, by the seed's $command code; returns what it did."""
        self.last_key = code
        if KEY_F1 <= code <= KEY_F10:
            flag = code - 58
            self.ex.key("VF_controlflag", float(flag))
            if flag not in FLAG_NAMES:  # the seed's key writes any flag; servo.c has no law for it
                return f"F{flag}: controller {flag} -- no control law has flag {flag}: zero torque (as servo.c does)"
            return f"F{flag}: controller {FLAG_NAMES[flag]}"
        if code == KEY_F12:
            self.ex.key("VF_csaveflag", 100.0)
            return "F12: save trigger (at the cycle end: controller VF_controlflag1, save mode VF_csaveflag1, 7 cycles)"
        if code in (KEY_INACTIVE, KEY_STAY, KEY_ZERO):
            return self.end_run(code)
        raise InputError(f"no key with code {code}")

    def keep_saved(self) -> None:
        """Remember how much was saved: Slave_Trigger(0) and the stop modes
        reset k, but TF_output keeps the data and the upload needs its length."""
        if self.fw["k"]:
            self.saved_k, self.saved_mode = self.fw["k"], save_mode_of(self.fw)

    def end_run(self, code: int) -> str:
        """inactive (91), stay (92), zero (93), as Rpl.c's zWait_For() does:
        controlflag 100, 98 or 97 and Slave_Trigger(0).  In all three the
        firmware puts out zero torque on every tick (servo.c's stop branch);
        98 sets the hold references where the arm is, 97 to zero, for the
        next run.  Rpl.c then left the program (bye()); the shell stays.
        What was saved is kept for 'upload'."""
        self.keep_saved()
        self.runner.cancel_program()
        flag = {KEY_INACTIVE: 100, KEY_STAY: 98, KEY_ZERO: 97}[code]
        self.last_key = code

        def ending():
            self.ex.key("VF_controlflag", float(flag))
            self.ex.slave_trigger(0.0)
            yield Ticks(1)

        self.runner.start_program(ending(), FLAG_NAMES[flag])
        # only a save mode's words are kept: k counts on in save mode 99/100 too (the sixth probe: "27986 words saved
        # are kept" before any F12, and 'upload' then found nothing)
        saved = self.saved_k if self.saved_mode is not None else 0
        kept = f"; {saved} words saved are kept for 'upload'" if saved else ""
        what = {100: "inactive: zero torque", 98: "stay: zero torque, the hold reference set here for the next run",
                97: "zero: zero torque, the hold reference set to 0 for the next run"}  # fmt: skip
        return what[flag] + kept

    # -- RPL procedures (generators) ----------------------------------------------------
    def wait_for(self, s: float):
        """Wait_For(s) in emulated time."""
        yield seconds(s)

    def set_current_ref(self):
        """Rpl.c's set_current_ref(): ref = pos, the counts the DSP saw on its
        last tick (after the sensor stages), not the arm's true angle."""
        self.ex.submit(HostInput.copy("ref1", "pos1"))
        self.ex.submit(HostInput.copy("ref2", "pos2"))
        yield Ticks(0)

    def go_point(self):
        """go_point(): controlflag 7 (servo.c's homing PID to VF_q1, VF_q2),
        zWait_For(-7.0) -- one pass: its test reads Rpl.c's tmp1, tmp2, both 0
        here -- then zWait_For(1.0) and set_current_ref().  The DSP goes on
        homing in mode 7 until a key or a run changes VF_controlflag."""
        self.ex.put("VF_controlflag", 7.0)
        yield Ticks(1)  # zWait_For(-7.0): fabs(tmp2) < 0.04 && fabs(tmp1) < 0.05 holds at the first pass
        yield seconds(1.0)  # zWait_For(1.0)
        yield from self.set_current_ref()
        self.say(f"home: e1 {self.fw['err1']:+.4f} rad, e2 {self.fw['err2']:+.4f} rad after 1 s of homing "
                 "(mode 7 holds (VF_q1, VF_q2) until F1-F10 or a run)")  # fmt: skip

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

    def apply_parameters(self, writes, name: str = "parameters"):
        """read_parameter()'s writes, checked: each value written, then 0.1 s (as the seed)."""
        for var, value in writes:
            self.ex.put(var, value)
            yield seconds(0.1)
        self.say(f"{name}: {len(writes)} parameters loaded")

    def load_trajectory(self, rows, points: int, info: dict, name: str = "trajectory") -> None:
        """Rows into the firmware's tables (between ticks: procedures run
        between ticks); `points` is the cycle's VI_PTS."""
        self.ex.load_tables(rows)
        self.points = int(points)
        self.trajectory_name = name
        self.trajectory_info = dict(info, points=int(points))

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
        yield Until(lambda: self.fw["VF_CYCNUM"] <= 0 and self.fw["i"] > self.points,
                    words=lambda: (("VF_CYCNUM", "<=", 0.0), ("i", ">", float(self.points))))  # fmt: skip
        self.keep_saved()
        yield from self.set_current_ref()
        self.ex.slave_trigger(0.0)
        yield seconds(0.5)

    # -- status ------------------------------------------------------------------------------
    def status(self) -> dict:
        fw = self.fw
        rep = self.runner.pacer.report()
        speed = self.runner.pacer.speed
        return {
            "cycles": fw["VF_CYCNUM"],
            "key": self.last_key,
            "p": (fw["VF_p1"], fw["VF_p2"], fw["VF_p3"]),
            "e": (fw["VF_abs_err1"], fw["VF_abs_err2"]),
            "controller": flag_name(fw["VF_controlflag"]),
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
