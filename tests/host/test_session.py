"""The executive and the RPL procedures: the tick, determinism across
pacings, test() end to end, go_point's rule, a second test(), faults, rpl run and init."""

import filecmp

import numpy as np
import pytest

from nsklab import traj
from nsklab.firmware import Firmware
from nsklab.host.core.controllers import KEY_F1, KEY_F12
from nsklab.host.core.executive import Executive, Pacer
from nsklab.host.core.runner import RPLError, Runner, Ticks
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.pc import LabPC as Session
from nsklab.host.lab.pc import init_workdir, run_in_workdir
from nsklab.plant import NSKArm

FAST = traj.sine(0.3, 1.0, 0.3, 1.0)  # 500 points a cycle: short tests
N = FAST.points


def test_tick_order_and_actions_between_ticks():
    ex = Executive(Firmware(), NSKArm())
    ex.put("VF_kp1", 100.0)
    assert ex.fw["VF_kp1"] == 2040.0  # not yet: applied before the next tick
    ex.tick()
    assert ex.fw["VF_kp1"] == 100.0 and ex.tick_count == 1 and ex.arm.ticks == 1


def scripted_session(workdir, speed):
    """A session whose keys come at fixed ticks: F10 (PD), F2 (ACD), F12."""
    init_workdir(workdir)
    traj.write_tra(workdir / "traj.tra", FAST)
    # F12 switches to PD: ACD at 1 Hz with Section 5.2's gains runs away (and is stopped for safety)
    labfiles.write_experiment(workdir / "aaa.c", labfiles.Experiment(0.3, 1.0, 0.3, 1.0, 10, 5, "aaact.c"))
    session = Session(workdir, speed=speed)

    def program():
        yield from session.set_current_ref()
        yield from session.read_parameter()
        yield from session.read_data_from_file()
        yield from session.read_traj_from_file()
        session.ex.put("VI_PTS", session.points)
        session.ex.put("VF_CYCNUM", 2.0)
        session.ex.slave_trigger(1.0)
        yield Ticks(40)
        session.press(KEY_F1 + 9)  # F10
        yield Ticks(60)
        session.press(KEY_F1 + 1)  # F2
        yield Ticks(10)
        session.press(KEY_F12)
        yield Ticks(N * 9)
        session.keep_saved()
        session.ex.slave_trigger(0.0)
        yield Ticks(5)

    session.runner.run(program(), "scripted")
    up = session.upload("aaact.c")
    return session, up


@pytest.mark.slow
def test_same_session_same_files_at_any_pacing(tmp_path):
    files = {}
    for speed in (1.0, 20.0, None):  # real time, 20 x, as fast as possible
        folder = tmp_path / f"speed-{speed}"
        folder.mkdir()
        session, up = scripted_session(folder, speed)
        assert up.records > 0
        files[speed] = folder
    for speed in (20.0, None):
        for name in ("aaact.c", "aaaref.c"):
            assert filecmp.cmp(files[1.0] / name, files[speed] / name, shallow=False), (name, speed)
    assert session.fw["VF_controlflag"] == 10.0 and not session.ex.stopped  # F12 switched to aaa.c's controller


def test_pacer_measures_lateness():
    pacer = Pacer(1.0)
    pacer.wait_for_tick(0)
    import time

    time.sleep(0.01)  # 10 ms behind: five ticks
    pacer.wait_for_tick(1)
    report = pacer.report()
    assert report["late"] == 1 and report["worst_ms"] > 5


def test_rpl_test_sequence_end_to_end(tmp_path):
    init_workdir(tmp_path)
    traj.write_tra(tmp_path / "traj.tra", FAST)
    session = Session(tmp_path, speed=None)

    def keyboard(tick):  # F12 once, during the first cycle
        if (
            session.fw["VF_csaveflag"] not in (100.0, 5.0)
            and session.fw["Host_Trigger"] == 1.0
            and session.fw["i"] > 50
        ):
            session.press(KEY_F12)

    session.runner.after_tick.append(keyboard)
    session.runner.run(session.test(), "test")
    messages = "\n".join(session.runner.messages)
    assert "26 parameters loaded" in messages
    assert "PD (10) selected" in messages
    assert session.uploads and session.uploads[0].records == 7 * N + 1
    cols = labfiles.read_upload(tmp_path / "aaact.c", 5)
    assert len(cols["err1"]) == 7 * N + 1
    assert np.abs(cols["err1"][N:]).max() < 0.02  # ACD tracks


def test_go_point_follows_the_seeds_rule(tmp_path):
    """zWait_For(-7.0)'s test reads Rpl.c's tmp1, tmp2 (0): one pass, then
    zWait_For(1.0); it ends whatever the arm does, and says where it is."""
    session = Session(tmp_path, speed=None)
    session.fw["VF_kp1"] = 0.0  # no stiffness: it cannot reach the target
    session.fw["VF_kd1"] = 0.0
    session.fw["VF_q1"] = 0.5
    session.runner.run(session.go_point(), "home")
    assert session.ex.tick_count == 1 + 500 and session.fw["VF_controlflag"] == 7.0
    assert "home: e1 -0.5000 rad" in session.runner.messages[-1]


def f2_f12_keyboard(session):
    """F2 and F12 once in each run, 50 rows into its first cycle."""
    armed = {"yes": True}

    def keyboard(tick):
        fw = session.fw
        if fw["Host_Trigger"] == 0.0:
            armed["yes"] = True
        elif fw["i"] > 50 and armed["yes"]:
            session.press(KEY_F1 + 1)
            session.press(KEY_F12)
            armed["yes"] = False

    return keyboard


def test_a_second_test_after_home(tmp_path):
    """test(), then home, then test() with F2 and F12: a second log (the
    arm sits in stiction after the first run; homing must not wait for it)."""
    init_workdir(tmp_path)
    traj.write_tra(tmp_path / "traj.tra", FAST)
    session = Session(tmp_path, speed=None)
    session.runner.after_tick.append(f2_f12_keyboard(session))
    session.runner.run(session.test(), "test")
    session.runner.run(session.go_point(), "home")
    session.runner.run(session.test(), "test")
    assert [u.records for u in session.uploads] == [7 * N + 1, 7 * N + 1]
    assert (tmp_path / "aaact.c.1").exists() and session.fw["VF_controlflag"] == 2.0


@pytest.mark.parametrize("ending", ["stay", "zero", "inactive"])
def test_home_and_test_after_a_stop(tmp_path, ending):
    from nsklab.host.core.controllers import KEY_INACTIVE, KEY_STAY, KEY_ZERO

    init_workdir(tmp_path)
    traj.write_tra(tmp_path / "traj.tra", FAST)
    session = Session(tmp_path, speed=None)

    def program():
        yield from session.test()

    session.runner.start_program(program(), "test")
    while not (session.fw["Host_Trigger"] == 1.0 and session.fw["i"] > 100):  # into the cycle's tracking
        session.runner.step()
    session.press({"stay": KEY_STAY, "zero": KEY_ZERO, "inactive": KEY_INACTIVE}[ending])
    while session.runner.busy:
        session.runner.step()
    session.runner.run(session.go_point(), "home")
    session.runner.after_tick.append(f2_f12_keyboard(session))
    session.runner.run(session.test(), "test")
    assert session.uploads[-1].records == 7 * N + 1


def test_fault_stops_the_run_with_zero_torque(tmp_path):
    session = Session(tmp_path, speed=None)

    def program():
        yield Ticks(5)
        with pytest.raises(ValueError, match="finite"):  # a person cannot type it...
            session.ex.put("VF_kp1", float("nan"))
        session.fw["VF_kp1"] = float("nan")  # ...but the firmware must survive it (a memory fault)
        yield Ticks(50)

    session.runner.run(program(), "fault")
    assert session.fw["VF_controlflag"] == 100.0
    assert any("firmware fault" in m for m in session.runner.messages)
    assert session.ex.stopped and session.fw.faults >= 1


def test_vi_pts_rule(tmp_path):
    """VI_PTS: given (load --points), else traj.tra.json, else Rpl.c's nPts + nStayPts."""
    init_workdir(tmp_path)
    session = Session(tmp_path, speed=None)
    session.runner.run(session.read_traj_from_file(), "load")
    assert session.points == 2499 and "from traj.tra.json" in session.runner.messages[-1]
    held = traj.tra_text(traj.sine(0.3, 1.0, 0.3, 1.0))  # 500 rows, then the last repeated: a hold
    (tmp_path / "mine.tra").write_text(held)
    session.runner.run(session.read_traj_from_file("mine.tra"), "load")
    assert session.points == 2000 and "nPts + nStayPts" in session.runner.messages[-1]
    session.runner.run(session.read_traj_from_file("mine.tra", points=600), "load")
    assert session.points == 600
    session.runner.run(session.download(traj.sine(0.5, 0.5, 0.5, 0.5)), "sin")  # Download_sin() sets nPts
    session.runner.run(session.read_traj_from_file("mine.tra"), "load")
    assert session.points == 1000


@pytest.mark.parametrize("controller", ["PD", "CT", "AC", "ACS", "ACD", "CTL", "10"])
def test_rpl_run_every_controller(tmp_path, controller):
    result = run_in_workdir(tmp_path, ExperimentSpec(controller=controller, amp=0.3, freq=1.0, cycles=2, save_mode=5))
    assert result.upload.records == 2 * N
    assert result.errors.shape == (2 * N, 2)
    assert np.all(result.norm2 > 0) and np.all(result.max_abs < 1.0)
    cols = labfiles.read_upload(tmp_path / "aaact.c", 5)
    assert np.allclose(cols["err1"], result.errors[:, 0], rtol=1e-5, atol=1e-9)


def test_rpl_run_cli(tmp_path, capsys):
    from nsklab.host.cli import main

    assert main(["run", "--workdir", str(tmp_path), "--controller", "ACD", "--freq", "1", "--amp", "0.3",
                 "--cycles", "1", "--out", "x.c"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "ACD on sin: 1 cycles of 500 points" in out and "2-norm" in out
    assert (tmp_path / "x.c").exists() and (tmp_path / "x.c.aaaref.c").exists()  # its own table: a set of its own
    assert main(["run", "--workdir", str(tmp_path), "--controller", "warp"]) == 2
    assert "unknown controller 'warp'" in capsys.readouterr().err


def test_rpl_run_circle_and_payload(tmp_path):
    result = run_in_workdir(
        tmp_path, ExperimentSpec(controller="ACD", traj="circle", cycles=1, payload=2.0, payload_at=2.0)
    )
    assert result.points == 2000 and result.upload.records == 2000


def test_init_writes_a_working_set(tmp_path):
    from nsklab.host.cli import main

    assert main(["init", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["aaa.c", "address.c", "addresss.c", "traj.tra", "traj.tra.json"]
    values = {e.name: e.value for e in labfiles.read_addresses(tmp_path / "addresss.c") if e.value is not None}
    assert values["VF_lamap1"] == 15 and values["VF_Fv1"] == 100 and values["VF_Fv2"] == 25
    assert values["VF_gamma02"] == 25 and values["VF_gAmmap2"] == 0.2 and values["VF_p1"] == 1.7
    e = labfiles.read_experiment(tmp_path / "aaa.c")
    assert (e.controller, e.save) == (2.0, 5.0)
    (tmp_path / "aaa.c").write_text("mine\n")
    init_workdir(tmp_path)
    assert (tmp_path / "aaa.c").read_text() == "mine\n"  # kept


def test_runner_refuses_a_second_program(tmp_path):
    runner = Runner(Executive(Firmware(), NSKArm()))
    runner.start_program(iter([Ticks(5)]), "one")
    with pytest.raises(RPLError, match="'one' is running"):
        runner.start_program(iter([]), "two")


def test_executive_by_address_and_sample_time():
    from nsklab.firmware import AddressError

    ex = Executive(Firmware(), NSKArm())
    ex.put_address(ex.fw.address("VF_kp1"), 321.0)
    ex.tick()
    assert ex.get_address(ex.fw.address("VF_kp1")) == 321.0 and ex.get("VF_kp1") == 321.0
    with pytest.raises(AddressError):
        ex.put_address(0x10, 1.0)
    with pytest.raises(AddressError, match="inside a table"):
        ex.put_address(ex.fw.address("TF_q1") + 5, 1.0)
    ex.sample_time(0.002)
    with pytest.raises(ValueError, match="ticks at 0.002 s"):
        ex.sample_time(0.001)


def test_velocity_mode_switch():
    ex = Executive(Firmware(), NSKArm())
    ex.velocity_mode_on()
    assert ex.arm.mode == "velocity"
    ex.torque_mode_on()
    assert ex.arm.mode == "torque"


def test_the_tick_loop_yields_at_max_speed(monkeypatch):
    """At 'max' the tick thread sleeps a BREAK every SLICE of ticking (on a
    clock that moves 1 ms a look), so the terminal's thread gets the GIL."""
    from nsklab.host.core import runner as runner_module

    class Clock:
        now, sleeps = 0.0, []

        def perf_counter(self):
            self.now += 1e-3
            return self.now

        def sleep(self, s):
            self.sleeps.append(s)

    clock = Clock()
    monkeypatch.setattr(runner_module, "time", clock)
    runner = Runner(Executive(Firmware(), NSKArm()), Pacer(None))

    def stop_after(tick):
        if tick >= 200:
            runner._stop.set()

    runner.after_tick.append(stop_after)
    runner._loop()
    assert runner.ex.tick_count == 200
    assert len(clock.sleeps) >= 200 // 11 and set(clock.sleeps) == {Runner.BREAK}


@pytest.mark.parametrize("late", [0.0, 0.2])
def test_test_says_when_f12_must_come(tmp_path, late):
    """F12 at the time test() names records 7 cycles; 0.2 s later, nothing."""
    import re

    init_workdir(tmp_path)
    traj.write_tra(tmp_path / "traj.tra", FAST)
    session = Session(tmp_path, speed=None)
    deadline = {}

    def keyboard(tick):
        said = [m for m in session.runner.messages if "press F12 before" in m]
        if said and "t" not in deadline:
            deadline["t"] = float(re.search(r"press F12 before t = ([\d.]+) s", said[0]).group(1))
        if "t" in deadline and session.ex.time >= deadline["t"] + late and not deadline.get("pressed"):
            session.press(KEY_F12)
            deadline["pressed"] = True

    session.runner.after_tick.append(keyboard)
    session.runner.run(session.test(), "test")
    assert "1 cycles of 500 points under PD" in next(m for m in session.runner.messages if "press F12" in m)
    assert session.uploads[0].records == (0 if late else 7 * N + 1)


def test_upload_after_test_writes_no_second_generation(tmp_path):
    from nsklab.host.shell import uploads_line
    from nsklab.host.shell.commands import execute

    init_workdir(tmp_path)
    traj.write_tra(tmp_path / "traj.tra", FAST)
    session = Session(tmp_path, speed=None)
    session.runner.after_tick.append(f2_f12_keyboard(session))
    session.runner.run(session.test(), "test")
    execute(session, "upload")
    assert "aaact.c already holds this save" in session.runner.messages[-1]
    assert not (tmp_path / "aaact.c.1").exists() and uploads_line(session) == "aaact.c"
    execute(session, "upload other.c")  # another name: written
    assert uploads_line(session) == "aaact.c, other.c"
