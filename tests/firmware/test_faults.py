"""Faults the DSP would have mangled silently: a non-finite or out-of-range
(int) conversion gives 0 and counts in VI_faults (F2) -- the same in both
implementations."""

import numpy as np
import pytest

from nsklab.firmware import Firmware
from nsklab.firmware.reference import ReferenceFirmware
from tests.firmware.lockstep import Lockstep, following_positions, sine_tables


@pytest.fixture
def pair():
    return Lockstep(Firmware(), ReferenceFirmware())


def test_nan_gain_in_hold_gives_zero_output_and_counts(pair):
    pair.set("VF_kp1", float("nan"))
    out = pair.tick(100, 100)
    fw = pair.leader
    assert out[0] == 0 and fw["VI_faults"] == 1 and fw.faults == 1
    assert out[1] != 0  # joint 2 is unaffected
    pair.tick(100, 100)
    assert fw["VI_faults"] == 2


@pytest.mark.parametrize("flag", [10, 4, 1, 2, 3, 8])
def test_nan_parameter_while_tracking(pair, flag):
    pair.load(sine_tables())
    pair.set("VI_PTS", 300)
    pair.set("Host_Trigger", 1.0)
    pair.set("VF_controlflag", flag)
    pair.run(following_positions(50, rows=300))
    pair.set("VF_Fv1" if flag != 10 else "VF_kd1", float("nan"))
    pair.set("VF_kd1", float("nan"))
    pair.set("VF_Fv1", float("nan"))
    out = pair.tick(*following_positions(51, rows=300)[-1])
    assert out[0] == 0 and pair.leader.faults >= 1


def test_nan_controlflag_is_a_fault(pair):
    pair.set("VF_controlflag", float("nan"))
    pair.tick(0, 0)
    assert pair.leader["controlflag"] == 0 and pair.leader.faults == 1


def test_infinite_torque_limit_and_overflowing_product(pair):
    pair.set("VF_tau1max", float("inf"))
    pair.set("VF_kp1", 3e38)
    out = pair.tick(-100000, 0)
    assert out[0] == 0 and pair.leader.faults == 1  # tmp1*t2c_1 = inf


def test_int_min_negation_is_a_fault(pair):
    """-(int)x with (int)x == INT32_MIN would overflow: a fault, output 0."""
    pair.set("c2r", 1.0)  # err1 = qq1 exactly
    pair.set("t2c_1", 1.0)
    pair.set("VF_kd1", 0.0)
    pair.set("VF_kp1", 2.0**11)
    pair.set("VF_tau1max", 1e12)
    pair.tick(-(2**20), 0)  # tmp1 * t2c_1 == -2^31 exactly
    assert pair.leader["tmp1"] == -(2.0**31)
    assert pair.leader["u1"] == 0 and pair.leader.faults == 1


def test_fault_counter_is_host_visible_and_resettable():
    fw = Firmware()
    fw["VF_display"] = float("inf")
    fw.tick(0, 0)
    assert fw.peek(fw.address("VI_faults")) == 1
    fw["VI_faults"] = 0
    assert fw.faults == 0


def test_extreme_host_writes_do_not_crash():
    """i, VI_PTS, k at their extremes: wraps like registers, stays in bounds (F3, F4)."""
    for impl in (Firmware, ReferenceFirmware):
        fw = impl()
        fw["Host_Trigger"] = 1.0
        fw["VF_controlflag"] = 0
        fw["VI_PTS"] = 2**31 - 1
        fw["i"] = 2**31 - 2
        fw.tick(0, 0)
        assert fw["i"] == -(2**31) + 10  # i == VI_PTS-1: cycle end; VI_PTS+10 wraps; then i++
        fw["VI_PTS"] = -(2**31)
        fw.tick(0, 0)
        fw["k"] = 2**32 - 1
        fw.tick(0, 0)
    c, r = Firmware(), ReferenceFirmware()
    for fw in (c, r):
        fw["Host_Trigger"] = 1.0
        fw["VI_PTS"] = 2**31 - 1
        fw["i"] = 2**31 - 2
        fw["VF_CYCNUM"] = 0
        fw.tick(3, 4)
    assert c.snapshot() == r.snapshot()
    assert not np.isnan(c.table("TF_output")).any()
