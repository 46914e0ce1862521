"""The Python API of both implementations: names, addresses, errors,
snapshots, batch runs, address.c."""

import re

import numpy as np
import pytest

from nsklab import firmware
from nsklab.firmware import AddressError, Firmware
from nsklab.firmware import reference as ref_module
from nsklab.firmware.reference import ReferenceFirmware

IMPLS = [Firmware, ReferenceFirmware]


@pytest.fixture(params=IMPLS, ids=["c", "reference"])
def fw(request):
    return request.param()


def test_both_maps_are_the_same():
    """Written independently, the two layouts agree name for name, word for word."""
    assert [(v.name, v.kind, v.count, v.offset) for v in firmware.VARIABLES] == [
        (v.name, v.kind, v.count, v.offset) for v in ref_module.VARIABLES
    ]
    assert firmware.address_c() == ref_module.address_c()


def test_fresh_state_is_identical_and_seeded():
    c, r = Firmware(), ReferenceFirmware()
    assert c.snapshot() == r.snapshot()
    assert c["VI_PTS"] == 1300 and c["VF_CYCNUM"] == 1.0  # init_control()
    assert c["VF_controlflag"] == 10.0 and c["VF_csaveflag"] == 99.0
    assert c["kd1"] == np.float32(1.9 * 24) and c["l1"] == np.float32(14.5 * 0.0254)
    assert c["inv_vs1"] == np.float32((1 / 0.14) ** 2)


def test_every_seed_global_is_visible(fw):
    names = set(fw.names())
    for name in ["VF_kp1", "TF_output", "TF_ddq2", "Yp23", "k", "i", "iSave", "ft_data", "oldg2", "alpha",
                 "pos1", "u2", "ref1", "Host_Trigger", "User1", "User_Data", "VI_faults"]:  # fmt: skip
        assert name in names


def test_get_set_kinds(fw):
    fw["VF_kp1"] = 1000.5
    assert fw["VF_kp1"] == 1000.5 and isinstance(fw["VF_kp1"], float)
    fw["VI_PTS"] = 2000.0  # PutInt of a whole float
    assert fw["VI_PTS"] == 2000 and isinstance(fw["VI_PTS"], int)
    fw["VF_q1"] = 0.1
    assert fw["VF_q1"] == np.float32(0.1)  # rounded to float32 like PutFloat
    fw["k"] = 2**32 - 1
    assert fw["k"] == 2**32 - 1


@pytest.mark.parametrize(
    "name, value, error",
    [
        ("VI_PTS", 2.5, ValueError),
        ("VI_PTS", 2**31, ValueError),
        ("k", -1, ValueError),
        ("VF_kp1", "fast", TypeError),
        ("VF_kp1", 1e39, ValueError),
        ("i", float("nan"), ValueError),
    ],
)
def test_bad_values_raise_and_write_nothing(fw, name, value, error):
    before = fw.snapshot()
    with pytest.raises(error, match=name):
        fw[name] = value
    assert fw.snapshot() == before


def test_unknown_name_lists_closest(fw):
    with pytest.raises(KeyError, match=r"VF_kp1"):
        fw["VF_kp"]
    with pytest.raises(KeyError, match="no firmware variable"):
        fw["nonsense_name"] = 1


def test_addresses_and_peek_poke(fw):
    base = 0x00030000
    assert fw.address("pos1") == base
    assert fw.address("VF_tau2max") == base + 9
    addr = fw.address("VF_kp1")
    fw.poke(addr, 555.0)
    assert fw["VF_kp1"] == 555.0 and fw.peek(addr) == 555.0
    row = fw.address("TF_q2") + 17
    fw.poke(row, 0.75)
    assert fw.table("TF_q2")[17] == 0.75 and fw.peek(row) == 0.75
    fw.poke(fw.address("VI_PTS"), 321)
    assert fw["VI_PTS"] == 321


END = firmware.VARIABLES[-1].address + firmware.VARIABLES[-1].count


@pytest.mark.parametrize("address", [0, 0x0002FFFF, END, END + 1000, 0xFFFFFFFF])
def test_address_outside_map_raises_and_writes_nothing(fw, address):
    before = fw.snapshot()
    with pytest.raises(AddressError, match=f"0x{address:08X}"):
        fw.poke(address, 1.0)
    with pytest.raises(AddressError):
        fw.peek(address)
    assert fw.snapshot() == before


def test_tables_are_writable_views_bounded_to_the_struct(fw):
    q1 = fw.table("TF_q1")
    assert q1.dtype == np.float32 and q1.shape == (2503,)
    q1[:] = 0.5
    assert fw.peek(fw.address("TF_q1") + 2502) == 0.5
    assert fw.table("TF_output").shape == (0x8000,)
    with pytest.raises(IndexError):
        q1[2503] = 1.0
    with pytest.raises(ValueError, match="scalar"):
        fw.table("VF_kp1")
    with pytest.raises(ValueError, match="2503"):
        fw["TF_q1"] = np.zeros(10)


def test_run_matches_ticks(fw):
    pos = np.cumsum(np.random.default_rng(0).integers(-50, 50, size=(500, 2)), axis=0)
    other = type(fw)()
    for f in (fw, other):
        f["VF_controlflag"] = 2
        f["Host_Trigger"] = 1.0
    u = fw.run(pos)
    ticks = np.array([other.tick(int(a), int(b)) for a, b in pos])
    assert u.dtype == np.int32 and u.shape == (500, 2)
    assert np.array_equal(u, ticks) and fw.snapshot() == other.snapshot()


@pytest.mark.parametrize(
    "pos, error, message",
    [
        (np.zeros((10, 3), np.int32), ValueError, r"shape \(n, 2\)"),
        (np.zeros(10, np.int32), ValueError, "shape"),
        (np.zeros((10, 2), np.float64), TypeError, "integer"),
        (np.full((2, 2), 2**40), ValueError, "int32"),
    ],
)
def test_run_rejects_bad_arrays(fw, pos, error, message):
    before = fw.snapshot()
    with pytest.raises(error, match=message):
        fw.run(pos)
    assert fw.snapshot() == before


def test_tick_rejects_non_integer_counts(fw):
    with pytest.raises(TypeError, match="pos1"):
        fw.tick(1.5, 0)
    with pytest.raises(ValueError, match="pos2"):
        fw.tick(0, 2**31)
    assert fw.tick(np.int64(5), np.int16(-3)) == type(fw)().tick(5, -3)


def test_empty_run(fw):
    assert fw.run(np.zeros((0, 2), np.int32)).shape == (0, 2)


def test_snapshot_restore_roundtrip_and_across_implementations():
    c, r = Firmware(), ReferenceFirmware()
    for f in (c, r):
        f["VF_controlflag"] = 2
        f["Host_Trigger"] = 1.0
        f.run(np.arange(400).reshape(200, 2) * 7)
    snap = c.snapshot()
    assert snap == r.snapshot()
    fresh_c, fresh_r = Firmware(), ReferenceFirmware()
    fresh_c.restore(snap)
    fresh_r.restore(snap)
    assert fresh_c.snapshot() == snap == fresh_r.snapshot()
    assert fresh_c.tick(10, 20) == fresh_r.tick(10, 20) == c.tick(10, 20)
    with pytest.raises(ValueError, match="bytes"):
        fresh_c.restore(snap[:-4])


def test_instances_are_independent():
    a, b = Firmware(), Firmware()
    a["VF_kp1"] = 1.0
    a.table("TF_q1")[:] = 3.0
    assert b["VF_kp1"] == 2040.0 and not b.table("TF_q1").any()


def test_reset_gives_fresh_state(fw):
    fw["VF_kp1"] = 1.0
    fw.tick(5, 5)
    fw.reset()
    assert fw.snapshot() == type(fw)().snapshot()


def test_address_c_is_the_lab_form(tmp_path):
    path = tmp_path / "address.c"
    firmware.write_address_c(path)
    lines = path.read_text().splitlines()
    assert len(lines) == len(firmware.VARIABLES)
    pattern = re.compile(r"^unsigned long addr_(\w+) = 0x([0-9A-F]{8});$")
    for line, var in zip(lines, firmware.VARIABLES):
        match = pattern.match(line)
        assert match and match.group(1) == var.name and int(match.group(2), 16) == var.address
    assert "unsigned long addr_VF_kp1 = 0x0003002C;" in lines


def test_constants_come_from_the_c_and_match_the_reference():
    """One source: PTS, the buffer, the save guard, the base address, the
    status codes and the save layouts are read from the C; the reference's
    own copies agree."""
    from nsklab import firmware
    from nsklab.firmware import lib, reference

    assert (firmware.PTS, firmware.OUTPUT_WORDS, firmware.SAVE_GUARD) == (lib.SERVO_PTS, 0x8000, 0x7FF0)
    assert firmware.PTS == reference.PTS and firmware.OUTPUT_WORDS == reference.OUTPUT_WORDS
    assert firmware.SAVE_GUARD == reference.SAVE_GUARD and firmware.BASE_ADDRESS == reference.BASE_ADDRESS
    assert firmware.SAVE_LAYOUTS == reference.SAVE_LAYOUTS
    assert firmware.DISPLAY_MODES == reference.DISPLAY_MODES
    assert set(reference.DISPLAY_CHANNELS) | {0, 1} == set(range(reference.DISPLAY_MODES))
    assert (firmware.TS, firmware.C2R, firmware.T2C, firmware.V2C) == (0.002, 0.00004091, (8.3551, 51.75), 204.8)
    assert lib.servo_save_width(-1) == lib.servo_save_width(lib.SERVO_SAVE_MODES) == -1
    assert lib.servo_save_word(5, 2) == -1


def test_both_implementations_are_firmware_like():
    from nsklab.firmware import FirmwareLike
    from nsklab.firmware.reference import ReferenceFirmware

    assert isinstance(Firmware(), FirmwareLike) and isinstance(ReferenceFirmware(), FirmwareLike)
    assert not isinstance(object(), FirmwareLike)
