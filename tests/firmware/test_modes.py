"""Every controlflag mode: the C firmware, the Python reference and the
seed's own servo.c agree bit for bit after every tick, and each mode does
what the seed's code does."""

import numpy as np
import pytest

from nsklab.firmware import LAWS, Firmware
from tests.firmware.lockstep import C2R, following_positions, sine_tables

UNASSIGNED = [flag for flag in (0, 5, 6, 9, 42) if flag not in {law.flag for law in LAWS}]
SEED_LAWS = [law for law in LAWS if law.from_seed]
NEW_LAWS = [law for law in LAWS if not law.from_seed]
# every law of the seed and two flags no law has, against the seed's own servo.c
TRACKING_FLAGS = {law.flag: law.name for law in SEED_LAWS} | {flag: f"unassigned-{flag}" for flag in UNASSIGNED[:2]}


def start_tracking(ls, flag, pts=600, cycles=3):
    ls.load(sine_tables())
    ls.set("VI_PTS", pts)
    ls.set("VF_CYCNUM", cycles)
    ls.set("VF_controlflag", flag)
    ls.set("Host_Trigger", 1.0)


@pytest.mark.parametrize("flag", list(TRACKING_FLAGS), ids=list(TRACKING_FLAGS.values()))
def test_tracking_controller_matches_seed(trio, flag):
    start_tracking(trio, flag, pts=600, cycles=3)
    positions = following_positions(2000, rows=600, seed=flag)
    trio.run(positions)
    fw = trio.leader
    # three passes of 600 rows (cycle ends at ticks 599, 1199, 1799), then the
    # hold: the references stay where the arm was at the last cycle end
    assert fw["VF_CYCNUM"] == 0.0
    assert fw["i"] == 600 + 11
    assert (fw["r1"], fw["r2"]) == (float(positions[1799, 0]), float(positions[1799, 1]))
    assert (fw["r1"], fw["r2"]) != (fw["qq1"], fw["qq2"])  # the arm moved on since: r is the held point


@pytest.mark.parametrize("law", NEW_LAWS, ids=[law.name for law in NEW_LAWS])
def test_new_law_c_matches_reference(pair, law):
    """A law the seed lacks: the C and the reference, bit for bit."""
    start_tracking(pair, law.flag, pts=600, cycles=3)
    pair.run(following_positions(2000, rows=600, seed=law.flag))
    assert pair.leader["VF_CYCNUM"] == 0.0


@pytest.mark.parametrize("flag", UNASSIGNED)
def test_unassigned_flag_gives_zero_torque_while_tracking(flag):
    fw = Firmware()
    fw.table("TF_q1")[:] = 0.5
    fw["VF_controlflag"] = flag
    fw["Host_Trigger"] = 1.0
    assert fw.tick(100, 200) == (0, 0)
    assert fw["tau1"] == 0.0 and fw["tau2"] == 0.0


def test_pd_torque_is_the_seed_formula():
    fw = Firmware()
    tables = sine_tables()
    for name, values in tables.items():
        fw.table(name)[:] = values
    fw["Host_Trigger"] = 1.0
    fw["VF_controlflag"] = 10
    fw.tick(1000, -500)
    err1 = np.float32(np.float32(C2R) * np.float32(1000) - tables["TF_q1"][0])
    derr1 = np.float32(err1 / np.float32(0.002))
    tau1 = -(np.float32(2040) * err1 + np.float32(1.9 * 24) * derr1)
    tau1 = min(max(tau1, np.float32(-121)), np.float32(121))
    assert fw["err1"] == err1
    assert fw["u1"] == int(np.float32(tau1) * np.float32(8.3551))


def test_home_mode_7_drives_to_target(trio):
    trio.set("VF_q1", 0.1)
    trio.set("VF_q2", -0.05)
    trio.set("ki1", 0.5)  # ki is host-writable and persists (kp/kd are copied each tick)
    trio.set("VF_controlflag", 7)
    target = np.array([0.1 / C2R, -0.05 / C2R])
    pos = np.linspace([0, 0], target, 400).round().astype(np.int32)
    trio.run(pos)
    fw = trio.leader
    assert fw["controlflag"] == 7
    # at the target the PID output is small; on the way it pushes toward it
    assert abs(fw["err1"]) < 1e-3 and abs(fw["err2"]) < 1e-3
    first = Firmware()
    first["VF_q1"] = 0.1
    first["VF_controlflag"] = 7
    u1, _ = first.tick(0, 0)
    assert u1 > 0  # err1 < 0 -> -(int)(kp*err1*t2c) > 0


@pytest.mark.parametrize("flag", [100, 98, 97])
def test_stop_modes_zero_output_and_set_hold(trio, flag):
    start_tracking(trio, 2, pts=600, cycles=3)
    trio.run(following_positions(300, rows=600))
    trio.set("VF_controlflag", flag)
    out = trio.tick(1234, -4321)
    fw = trio.leader
    assert out == (0, 0)
    assert fw["i"] == 0 and fw["k"] == 0 and fw["Host_Trigger"] == 0.0
    expected = (1234.0, -4321.0) if flag in (100, 98) else (0.0, 0.0)
    assert (fw["ref1"], fw["ref2"]) == expected
    # the host then selects PD with the trigger off: PID hold at ref1, ref2
    trio.set("VF_controlflag", 10)
    trio.run(np.array([[1234, -4321]] * 50) + np.arange(50)[:, None])
    assert fw["i"] == 0
    if flag == 97:
        assert fw["u1"] < 0  # pushed back toward zero


def test_reset_99_restores_defaults_and_keeps_output(trio):
    start_tracking(trio, 2, pts=600, cycles=2)
    trio.run(following_positions(500, rows=600))
    for name in ("VF_p1", "VF_beta01", "VF_z02", "VF_gAmmaf1", "VF_lamap1", "VF_Fv2"):
        trio.set(name, 123.0)
    before = trio.tick(5000, 6000)
    trio.set("VF_controlflag", 99)
    after = trio.tick(5000, 6000)
    fw = trio.leader
    assert after == before  # the seed's goto m1 leaves u1, u2 as they were
    assert fw["VF_controlflag"] == 0.0
    assert fw["VF_p1"] == np.float32(1.7) and fw["VF_beta01"] == 0.0 and fw["VF_z02"] == 0.0
    assert fw["VF_gAmmaf1"] == 1.0 and fw["VF_lamap1"] == 15.0 and fw["VF_Fv2"] == 25.0
    assert fw["VF_lamai1"] == np.float32(0.01)
    trio.run(following_positions(200, rows=600))  # flag 0: zero torque while tracking


def test_host_trigger_off_holds_at_ref(trio):
    trio.set("ref1", 1000.0)
    trio.set("ref2", -2000.0)
    trio.set("VF_controlflag", 4)
    trio.set("Host_Trigger", 0.5)  # anything but 1.0 is "off"
    trio.run(np.full((100, 2), [900, -1900]))
    fw = trio.leader
    assert fw["err1"] == np.float32(np.float32(C2R) * np.float32(-100.0))
    assert fw["u1"] > 0 and fw["u2"] < 0 and fw["i"] == 0


def test_mode_switches_mid_run(trio):
    start_tracking(trio, 10, pts=500, cycles=4)
    pos = following_positions(2400, rows=500, seed=7)
    flags = [law.flag for law in SEED_LAWS]
    for n, flag in enumerate(flags + flags[:2]):
        trio.set("VF_controlflag", flag)
        trio.run(pos[n * 300 : (n + 1) * 300])


def test_every_law_switched_mid_run_c_against_reference(pair):
    start_tracking(pair, 10, pts=500, cycles=4)
    pos = following_positions(300 * (len(LAWS) + 1), rows=500, seed=8)
    for n, law in enumerate([*LAWS, LAWS[0]]):
        pair.set("VF_controlflag", law.flag)
        pair.run(pos[n * 300 : (n + 1) * 300])


def test_cycle_end_publishes_abs_errors(trio):
    start_tracking(trio, 10, pts=200, cycles=2)
    pos = following_positions(199, rows=200)
    trio.run(pos)
    fw = trio.leader
    running = fw["abs_err1"]
    assert fw["VF_abs_err1"] == 0.0 and running > 0
    trio.tick(*following_positions(200, rows=200)[199])
    assert fw["VF_abs_err1"] > running and fw["abs_err1"] == 0.0
    assert fw["VF_CYCNUM"] == 1.0 and fw["i"] == 0


def test_save_trigger_switches_controller_and_save_mode(trio):
    start_tracking(trio, 10, pts=300, cycles=2)
    trio.set("VF_controlflag1", 2)
    trio.set("VF_csaveflag1", 5)
    trio.run(following_positions(100, rows=300))
    trio.set("VF_csaveflag", 100)  # F12
    trio.run(following_positions(200, start_row=100, rows=300))
    fw = trio.leader
    assert fw["VF_controlflag"] == 2.0 and fw["VF_csaveflag"] == 5.0
    assert fw["VF_CYCNUM"] == 7.0 and fw["k"] == 2  # restarted, then one save of mode 5
    trio.run(following_positions(700, start_row=0, rows=300))
    assert fw["k"] == 2 * 701


def test_table_rows_beyond_pts_read_last_row():
    """F3: a host-written VI_PTS above PTS cannot read past the tables."""
    fw = Firmware()
    fw.table("TF_q1")[-1] = 0.25
    fw["VI_PTS"] = 5000
    fw["i"] = 4000
    fw["Host_Trigger"] = 1.0
    fw.tick(0, 0)
    assert fw["q1d"] == 0.25 and fw["i"] == 4001
    fw["i"] = -7
    fw.tick(0, 0)
    assert fw["q1d"] == fw.table("TF_q1")[0]
