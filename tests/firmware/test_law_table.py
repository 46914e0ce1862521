"""The table of control laws: the C's (firmware/laws/law_table.c) and the
reference's agree row for row, and each row is what the firmware does."""

import numpy as np
import pytest

from nsklab import firmware
from nsklab.firmware import LAWS, SAVE_LAYOUTS, Firmware
from nsklab.firmware import reference as ref_module
from tests.firmware.lockstep import following_positions, sine_tables

SEED_MAP = __file__.replace("test_law_table.py", "data/address_seed_map.c")


def test_the_reference_has_the_same_table():
    assert LAWS == ref_module.LAWS


def test_flags_names_and_keys_are_unique_and_keys_are_the_lab_pcs():
    assert len({law.flag for law in LAWS}) == len(LAWS)
    assert len({law.name for law in LAWS}) == len(LAWS)
    for law in LAWS:
        assert law.key == f"F{law.flag}" and 1 <= law.flag <= 10  # key code = flag + 58 (F1..F10)
        assert law.flag not in (7, 97, 98, 99, 100)  # the executive's modes


def test_owned_variables_are_floats_with_one_default_each():
    defaults = {}
    for law in LAWS:
        for name, reset in law.owns:
            assert Firmware.variable(name).kind == "f" and Firmware.variable(name).count == 1
            assert defaults.setdefault(name, reset) == reset, f"{name}: two laws restore different values"


def test_display_and_save_modes_exist():
    for law in LAWS:
        assert law.save_modes and all(mode in SAVE_LAYOUTS for mode in law.save_modes)
        assert law.display_modes and all(0 <= mode for mode in law.display_modes)


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_reset_99_restores_every_owned_variable(law):
    fw = Firmware()
    for name, _ in law.owns:
        fw[name] = 123.0
    fw["VF_controlflag"] = 99
    fw.tick(0, 0)
    for name, reset in law.owns:
        assert fw[name] == np.float32(reset), name


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_the_flag_runs_the_law(law):
    """While tracking, the flag's law gives a torque (no flag of the table
    falls through to the zero torque of an unassigned flag)."""
    fw = Firmware()
    for name, values in sine_tables().items():
        fw.table(name)[:] = values
    fw["VF_controlflag"] = law.flag
    fw["Host_Trigger"] = 1.0
    fw.run(following_positions(50, seed=law.flag))
    assert fw["controlflag"] == law.flag and (fw["tau1"], fw["tau2"]) != (0.0, 0.0)
    assert fw["VI_faults"] == 0


def test_existing_addresses_do_not_move():
    """Lab files name words by address: the seed's map (166 variables, as
    before the law table) is a prefix of today's, word for word."""
    with open(SEED_MAP) as f:
        seed_map = f.read().splitlines()
    assert firmware.address_c().splitlines()[: len(seed_map)] == seed_map
    assert ref_module.address_c().splitlines()[: len(seed_map)] == seed_map
