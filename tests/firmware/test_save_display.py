"""Every save mode (the seed's 0-18) and display mode (the seed's 0-19), the
full buffer, the saving quirks of the seed -- C, reference and seed's servo.c
in lockstep; the modes of the emulator's own laws C against reference."""

import numpy as np
import pytest

from nsklab.firmware import DISPLAY_MODES, LAWS, Firmware
from nsklab.firmware.reference import DISPLAY_CHANNELS, SAVE_LAYOUTS
from tests.firmware.lockstep import Follower, Lockstep, following_positions, sine_tables

GUARD = 0x7FF0
SEED_SAVE_MODES = list(range(19))
SEED_DISPLAY_MODES = list(range(20))
# (law, save mode) and (law, display mode) of the laws the seed lacks, where the seed has no such mode
NEW_SAVES = [(law, m) for law in LAWS if not law.from_seed for m in law.save_modes if m not in SEED_SAVE_MODES]
NEW_DISPLAYS = [(law, m) for law in LAWS if not law.from_seed for m in law.display_modes if m not in SEED_DISPLAY_MODES]


def start_saving(ls, save_mode, controller=2, pts=300):
    """Track with the save trigger armed from the start: the first cycle end
    switches to `controller` and `save_mode` and restarts k (7 cycles)."""
    ls.load(sine_tables())
    ls.set("VI_PTS", pts)
    ls.set("VF_CYCNUM", 1)
    ls.set("VF_controlflag", 10)
    ls.set("VF_controlflag1", controller)
    ls.set("VF_csaveflag1", save_mode)
    ls.set("VF_csaveflag", 100)
    ls.set("Host_Trigger", 1.0)


@pytest.mark.parametrize("law, mode", NEW_SAVES, ids=[f"{law.name}-{m}" for law, m in NEW_SAVES])
def test_own_law_save_mode_c_matches_reference(pair, law, mode):
    start_saving(pair, mode, controller=law.flag)
    pts = 300
    pair.run(following_positions(pts * 8 + 20, rows=pts, seed=mode))
    assert pair.leader["k"] == len(SAVE_LAYOUTS[mode]) * (1 + 7 * pts)


@pytest.mark.parametrize("law, mode", NEW_DISPLAYS, ids=[f"{law.name}-{m}" for law, m in NEW_DISPLAYS])
def test_own_law_display_mode_c_matches_reference(pair, law, mode):
    pair.load(sine_tables())
    pair.set("VI_PTS", 400)
    pair.set("VF_controlflag", law.flag)
    pair.set("VF_display", mode)
    pair.set("Host_Trigger", 1.0)
    pair.run(following_positions(300, rows=400, seed=mode))
    a, b = DISPLAY_CHANNELS[mode]
    assert (pair.leader["User1"], pair.leader["User2"]) == (pair.leader[a], pair.leader[b])


@pytest.mark.parametrize("mode", SEED_SAVE_MODES + [len(SAVE_LAYOUTS), 99])
def test_save_mode_matches_seed(trio, mode):
    if mode == 3:  # F1: the seed's ddq1/ddq2 are stale; compare TF_output C vs reference only
        trio.followers[1].output = False
    start_saving(trio, mode, controller=1 if mode in (6, 8, 9, 10, 11) else 2)
    pts = 300
    trio.run(following_positions(pts * 8 + 20, rows=pts, seed=mode))
    fw = trio.leader
    width = len(SAVE_LAYOUTS.get(mode, ()))
    # one record on the trigger's cycle-end tick, then one per tracking tick
    # of the 7 saved cycles; nothing during the hold that follows
    records = 1 + 7 * pts
    assert fw["k"] == width * records
    assert fw["VF_CYCNUM"] == 0.0 and fw["VF_csaveflag"] == float(mode)
    # (the first pass saved in mode 0, 14 words a tick: the seed's quirk)
    assert not fw.table("TF_output")[max(width * records, 14 * pts) :].any()


def test_save_mode_5_records_are_err1_err2(pair):
    start_saving(pair, 5, controller=10)
    pos = following_positions(600, rows=300)
    errors = []
    for n, (p1, p2) in enumerate(pos):
        pair.tick(p1, p2)
        if n >= 299:
            errors.append((pair.leader["err1"], pair.leader["err2"]))
    out = pair.leader.table("TF_output")
    # record 0 is the cycle-end tick itself (k restarted before savedata)
    assert np.array_equal(out[: 2 * len(errors)].reshape(-1, 2), np.array(errors, dtype=np.float32))


def test_seed_saves_mode_0_before_the_first_cycle_end(pair):
    """iSave starts at 0 and changes only at a cycle end: the first pass of a
    run saves 14 values a tick (the seed's quirk, kept)."""
    pair.load(sine_tables())
    pair.set("VI_PTS", 300)
    pair.set("VF_CYCNUM", 2)
    pair.set("Host_Trigger", 1.0)
    pair.run(following_positions(10, rows=300))
    assert pair.leader["k"] == 140


def test_full_buffer_stops_at_guard(trio):
    """Mode 0 over a whole 2500-row cycle overruns the buffer: savedata()
    stops at the first k >= 0x7ff0 and nothing is written past it."""
    trio.followers[0].output = True
    start_saving(trio, 0, controller=10, pts=2500)
    trio.output_every = 500
    trio.run(following_positions(2500 + 2400, rows=2500, seed=3))
    fw = trio.leader
    k = fw["k"]
    assert GUARD <= k < GUARD + 14 and k % 14 == 0
    assert not fw.table("TF_output")[k:].any()
    for follower in trio.followers:
        trio.compare_output(follower.fw)


@pytest.mark.parametrize("mode", SEED_DISPLAY_MODES + [DISPLAY_MODES])
def test_display_mode_matches_seed(trio, mode):
    trio.load(sine_tables())
    trio.set("VI_PTS", 400)
    trio.set("VF_CYCNUM", 2)
    trio.set("VF_controlflag", 2)
    trio.set("VF_display", mode)
    trio.set("Host_Trigger", 1.0)
    trio.run(following_positions(300, rows=400, seed=mode))
    fw = trio.leader
    if mode == 0:
        assert fw["User1"] == np.float32(fw["err1"]) * np.float32(50)
    elif mode == 1:
        assert fw["User1"] == np.float32(fw["u1"]) / np.float32(8.3551)
    elif mode in DISPLAY_CHANNELS:
        a, b = DISPLAY_CHANNELS[mode]
        assert (fw["User1"], fw["User2"]) == (fw[a], fw[b])


def test_unknown_display_mode_leaves_channels():
    fw = Firmware()
    fw["VF_display"] = 10
    fw.tick(0, 0)
    fw["VF_display"] = DISPLAY_MODES
    fw["VF_p1"] = 9.0
    fw.tick(0, 0)
    assert fw["User1"] == np.float32(1.7)


def test_lockstep_reports_first_divergence():
    """The comparison names the tick and the variable."""
    a, b = Firmware(), Firmware()
    ls = Lockstep(a, Follower(b))
    ls.tick(0, 0)
    b["VF_kp1"] = 1.0
    with pytest.raises(AssertionError, match=r"tick 2: .*\n.*u1"):
        ls.tick(100, 100)
