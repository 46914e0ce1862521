"""aaa.c, address.c / addresss.c, aaact.c / aaaref.c: formats, the seed's
quirks kept and its bugs fixed, every error path."""

import os

import numpy as np
import pytest

from nsklab import traj
from nsklab.firmware import Firmware, address_c
from nsklab.host.lab import files as L
from nsklab.traj import LabFileError
from tests.firmware.lockstep import following_positions

# -- aaa.c --------------------------------------------------------------------------


def test_experiment_file_and_dos_path():
    e = L.parse_experiment("0.8 0.2\n0.8 0.2 2 5 c:\\robot\\zhu\\run7.c\n")
    assert (e.controller, e.save, e.saveto) == (2.0, 5.0, "run7.c")
    assert e.freq1 == float(np.float32(0.2))  # scanned into a C float
    assert L.parse_experiment("0.8 0.2 0.8 0.2 2 5").saveto == "aaact.c"


def test_experiment_round_trip(tmp_path):
    e = L.Experiment(0.8, 0.2, 0.6, 0.25, 2.0, 5.0, "aaact.c")
    L.write_experiment(tmp_path / "aaa.c", e)
    back = L.read_experiment(tmp_path / "aaa.c")
    assert back == L.Experiment(*(float(np.float32(v)) for v in (0.8, 0.2, 0.6, 0.25, 2.0, 5.0)), "aaact.c")
    assert (tmp_path / "aaa.c").read_text() == "0.8 0.2 0.6 0.25 2 5 aaact.c\n"


@pytest.mark.parametrize(
    "text, message",
    [
        ("0.8 0.2 0.8\n", r"aaa.c:1: 3 values, need 6"),
        ("0.8 0.2 0.8 zero 2 5 x.c\n", r"aaa.c:1: FREQ2 = 'zero' is not a number"),
        ("0.8 0.2\n0.8 0.2 inf 5 x.c\n", r"aaa.c:2: ctr = inf is not a finite"),
        ("0.8 0.2 0.8 0.2 2 5 aaaref.c\n", r"aaa.c:1: saveto aaaref.c is an input"),
        ("0.8 0.2 0.8 1e39 2 5 x.c\n", r"aaa.c:1: FREQ2 = 1e39 is beyond float32"),
        ("", r"aaa.c:1: 0 values"),
    ],
)
def test_bad_experiment_files(text, message):
    with pytest.raises(LabFileError, match=message):
        L.parse_experiment(text)


def test_experiment_file_tokens_after_the_name_are_ignored_as_the_seed_does():
    assert L.parse_experiment("0.8 0.2 0.8 0.2 2 5 c:\\robot\\x.c extra words\n").saveto == "x.c"


# -- address.c / addresss.c ---------------------------------------------------------


def test_the_firmwares_map_parses_back():
    fw = Firmware()
    entries = L.parse_addresses(address_c(), "address.c")
    assert [(e.name, e.address) for e in entries] == [(n, fw.address(n)) for n in fw.names()]
    assert all(e.value is None for e in entries)


def test_parameter_file_round_trip_and_load():
    fw = Firmware()
    values = {"VF_kp1": 2040, "VF_lamap1": 15, "VF_Fv2": 25, "VF_gamma01": 100, "VI_PTS": 2499, "VF_kd1": 45.6}
    text = L.parameter_text(fw, values)
    assert "unsigned long addr_VF_kp1 = 0x0003002C; 2040\n" in text
    writes = L.load_parameters(fw, L.parse_addresses(text))
    assert dict(writes) == {k: float(v) for k, v in values.items()}
    assert fw["VF_gamma01"] == 100.0 and fw["VI_PTS"] == 2499 and fw["VF_kd1"] == np.float32(45.6)


def test_value_on_the_last_line_and_lab_spacing():
    text = "unsigned long addr_VF_kp1 = 0x0003002C; 100\nunsigned long addr_VF_kp2 = 0x0003002D;"
    entries = L.parse_addresses(text)
    assert [(e.name, e.value) for e in entries] == [("VF_kp1", 100.0), ("VF_kp2", None)]
    fw = Firmware()
    L.load_parameters(fw, entries)
    assert fw["VF_kp2"] == 72.0  # the seed wrote atof(";") = 0 here


def test_map_from_another_build_is_refused_naming_both():
    fw = Firmware()
    text = "unsigned long addr_VF_kp1 = 0x000300A4; 2040\n"
    with pytest.raises(
        LabFileError, match=r"addresss.c:1: addr_VF_kp1 = 0x000300A4 is \S+ in this firmware .*0x0003002C"
    ):
        L.load_parameters(fw, L.parse_addresses(text))
    assert fw["VF_kp1"] == 2040.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("unsigned long addr_VF_nope = 0x0003002C; 5\n", r"addresss.c:1: this firmware has no variable VF_nope"),
        ("unsigned long addr_VF_kp1 = 0x0003002C; fast\n", r"addresss.c:1: addr_VF_kp1 = 'fast' is not a number"),
        ("unsigned long addr_VF_kp1 = 0x0003002C; nan\n", r"addresss.c:1: addr_VF_kp1 = nan is not a finite"),
        ("unsigned long addr_VF_kp1 = zz;\n", r"addresss.c:1: addr_VF_kp1: the address must be"),
        ("unsigned long addr_VI_PTS = 0x0003006C; 2.5\n", r"VI_PTS is an integer variable"),
        ("x = 5\n", r"addresss.c:1: '=' without an addr_ name"),
    ],
)
def test_bad_parameter_files(text, message):
    fw = Firmware()
    before = fw.snapshot()
    with pytest.raises(LabFileError, match=message):
        L.load_parameters(fw, L.parse_addresses(text))
    assert fw.snapshot() == before


# -- aaact.c / aaaref.c ---------------------------------------------------------------


def saved_run(mode, controller=2, pts=300):
    fw = Firmware()
    traj.load_rows(fw, traj.as_loaded(traj.sine()))
    fw["VI_PTS"] = pts
    fw["VF_CYCNUM"] = 1
    fw["VF_controlflag1"] = controller
    fw["VF_csaveflag1"] = mode
    fw["VF_csaveflag"] = 100
    fw["Host_Trigger"] = 1.0
    fw.run(following_positions(pts * 3, rows=pts))
    return fw


def test_save_modes_match_the_firmwares_own_table():
    from nsklab.firmware.reference import SAVE_LAYOUTS

    assert L.SAVE_MODES == SAVE_LAYOUTS


@pytest.mark.parametrize("mode", [0, 2, 5, 6, 7, 17])
def test_upload_writes_only_saved_records(tmp_path, mode):
    fw = saved_run(mode)
    width = len(L.SAVE_MODES[mode])
    up = L.upload(fw, tmp_path / "aaact.c", tmp_path / "aaaref.c")
    assert up.mode == mode and up.records == fw["k"] // width == 601
    cols = L.read_upload(tmp_path / "aaact.c", mode)
    assert list(cols) == list(L.upload_columns(mode))
    assert cols["t"][:3] == pytest.approx([0.0, 0.002, 0.004])
    saved = fw.table("TF_output")[: up.records * width].reshape(-1, width)
    for n, name in enumerate(L.SAVE_MODES[mode]):
        got = cols[L.upload_columns(mode)[n + 1]]
        expected = saved[:, n].astype(float)
        if mode == 0 and n in (6, 7):  # the seed's quirk: z01/t2c_1, z02/t2c_2
            expected = expected / (8.3551, 51.75)[n - 6]
        assert np.allclose(got, expected, rtol=1e-5, atol=1e-12), name
    ref = L.read_reference(tmp_path / "aaaref.c")
    assert len(ref["t"]) == 300 and ref["q1"][1] == pytest.approx(0.00201062)


def test_mode_0_line_is_the_seeds_format(tmp_path):
    records = np.array([[1e-4, -2e-4, 0.5, -0.5, 120, -30, 8.3551, 51.75, 1, 2, 3, 4, 5, 6]], dtype=np.float32)
    line = L.upload_text(0, records)
    assert line == "0 0.0001 -0.0002 0.5 -0.5 120 -30 1 1 1 2 3 4 5 6\n"


def test_upload_keeps_earlier_files(tmp_path):
    fw = saved_run(5)
    first = L.upload(fw, tmp_path / "aaact.c", tmp_path / "aaaref.c")
    second = L.upload(fw, tmp_path / "aaact.c", tmp_path / "aaaref.c")
    assert first.backups == ()
    assert sorted(os.path.basename(b) for b in second.backups) == ["aaact.c.1", "aaaref.c.1"]
    L.upload(fw, tmp_path / "aaact.c", tmp_path / "aaaref.c")
    assert (tmp_path / "aaact.c.2").exists()
    assert (tmp_path / "aaact.c.1").read_text() == (tmp_path / "aaact.c").read_text()


def test_nothing_saved_is_a_clear_error(tmp_path):
    fw = Firmware()  # VF_csaveflag = 99: no save mode
    with pytest.raises(LabFileError, match="nothing to upload: save mode VF_csaveflag = 99"):
        L.upload(fw, tmp_path / "aaact.c", tmp_path / "aaaref.c")
    assert not (tmp_path / "aaact.c").exists()


@pytest.mark.parametrize(
    "text, mode, message",
    [
        ("0 1 2 3\n", 5, r"aaact.c:1: 4 columns, save mode 5 has 3"),
        ("0 1 2\n0.002 1 x\n", 5, r"aaact.c:2: 'x' is not a number"),
        ("0 1 inf\n", 5, r"aaact.c:1: inf is not a finite"),
        ("0 1 2\n", 42, r"save mode 42 is unknown"),
    ],
)
def test_bad_uploads(text, mode, message):
    with pytest.raises(LabFileError, match=message):
        L.parse_upload(text, mode)


def test_bad_reference_file():
    with pytest.raises(LabFileError, match=r"aaaref.c:1: 3 columns, need 7"):
        L.parse_reference("0 1 2\n")
