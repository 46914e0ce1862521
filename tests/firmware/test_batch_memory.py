"""The batch's memory (issue 22): instances that load the same rows share one
table set, a save buffer only where one is kept, a table write is
copy-on-write; every instance keeps the bits of its own single Firmware."""

import numpy as np
import pytest

from nsklab.firmware import OUTPUT_WORDS, Firmware, FirmwareError, ffi
from nsklab.firmware.batch import FirmwareBatch
from tests.firmware.lockstep import following_positions, sine_tables

TABLES = ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")
OUTPUT = Firmware.variable("TF_output")


def rows_of(tables) -> np.ndarray:
    return np.column_stack([tables[name] for name in TABLES])


def tracking(fw_or_batch, flag=2.0):
    """ACD tracking a 600-row cycle, saving in mode 0 (every tick 14 words)."""
    fw_or_batch["VF_controlflag"], fw_or_batch["VI_PTS"], fw_or_batch["Host_Trigger"] = flag, 600, 1.0


def single(rows, pokes=()) -> Firmware:
    fw = Firmware()
    for column, name in enumerate(TABLES):
        fw.table(name)[:] = rows[:, column]
    for address, value in pokes:
        fw.poke(address, value)
    tracking(fw)
    return fw


def run_both(batch, singles, ticks=1300):
    """Tick the batch and the singles on the same counts: every u equal,
    and every word of each instance's state at the end."""
    positions = np.stack([following_positions(ticks, rows=600, seed=j) for j in range(batch.n)], axis=1)
    for t in range(ticks):
        u = batch.tick(positions[t])
        for j, fw in enumerate(singles):
            assert tuple(u[j]) == fw.tick(int(positions[t, j, 0]), int(positions[t, j, 1])), (t, j)
    for j, fw in enumerate(singles):
        assert batch.snapshot(j) == fw.snapshot(), j


def test_instances_that_load_the_same_rows_share_one_table_set():
    a, b = rows_of(sine_tables()), rows_of(sine_tables(amp1=0.5, freq1=0.4))
    batch = FirmwareBatch(4)
    batch.load_rows(a)
    assert batch.table_sets() == 1
    batch.load_rows(np.stack([a, a, b, a]))  # one each, two distinct: two sets
    assert batch.table_sets() == 2
    assert np.shares_memory(batch.table(0, "TF_q1"), batch.table(3, "TF_q1"))  # views of one set
    assert not np.shares_memory(batch.table(0, "TF_q1"), batch.table(2, "TF_q1"))
    assert np.array_equal(batch["TF_dq1"][2], b[:, 2]) and np.array_equal(batch["TF_dq1"][1], a[:, 2])
    tracking(batch)
    run_both(batch, [single(a), single(a), single(b), single(a)])
    with pytest.raises(Exception, match="read-only"):
        batch.table(0, "TF_q1")[0] = 1.0


def test_memory_per_instance_is_the_core_and_a_share_of_the_tables():
    rows = rows_of(sine_tables())
    saving, not_saving = FirmwareBatch(100), FirmwareBatch(100, keep_saved=False)
    for batch in (saving, not_saving):
        batch.load_rows(rows)
    core, tables = ffi.sizeof("servo_core"), 6 * 2503 * 4
    assert not_saving.bytes_per_instance == core + tables / 100
    assert saving.bytes_per_instance == core + tables / 100 + 4 * OUTPUT_WORDS
    assert not_saving.bytes_per_instance <= 16 * 1024 < ffi.sizeof("servo_state")


def test_an_instance_without_a_buffer_gives_the_same_torques_bit_for_bit():
    rows = rows_of(sine_tables())
    batch = FirmwareBatch(2, keep_saved=[True, False])
    batch.load_rows(rows)
    tracking(batch)
    fw = single(rows)
    positions = following_positions(1300, rows=600, seed=4)
    for t in range(1300):
        u = batch.tick(np.stack([positions[t], positions[t]]))
        assert tuple(u[0]) == tuple(u[1]) == fw.tick(int(positions[t, 0]), int(positions[t, 1])), t
    assert batch.keeps_saved(0) and not batch.keeps_saved(1)
    assert batch["k"][0] == batch["k"][1] == fw["k"] > 0  # k counts where nothing is kept
    kept, not_kept = (np.frombuffer(batch.snapshot(j), dtype=np.uint32) for j in (0, 1))
    assert batch.snapshot(0) == fw.snapshot()
    outside = np.ones(kept.size, dtype=bool)
    outside[OUTPUT.offset : OUTPUT.offset + OUTPUT.count] = False
    assert np.array_equal(kept[outside], not_kept[outside])  # every bit but the buffer's
    assert not not_kept[~outside].any() and kept[~outside].any()
    with pytest.raises(FirmwareError, match="keeps no save buffer"):
        batch.table(1, "TF_output")
    with pytest.raises(FirmwareError, match="keeps no save buffer"):
        batch.peek(1, OUTPUT.address)


def test_a_table_write_through_the_address_map_is_copy_on_write():
    rows = rows_of(sine_tables())
    batch = FirmwareBatch(3)
    batch.load_rows(rows)
    word = Firmware.address("TF_q1") + 5  # TF_q1[5]: a host's download of one word
    before = batch.peek(0, word)
    batch.poke(1, word, 0.125)
    assert batch.peek(1, word) == 0.125 and batch.peek(0, word) == batch.peek(2, word) == before
    assert batch.table_sets() == 2
    batch.poke(1, word + 1, 0.25)  # its own copy now: written in place, no third set
    assert batch.table_sets() == 2 and batch.peek(2, word + 1) != 0.25
    pokes = [(word, 0.125), (word + 1, 0.25)]
    tracking(batch)
    run_both(batch, [single(rows), single(rows, pokes), single(rows)])


def test_a_table_write_by_name_to_some_instances_leaves_the_others():
    rows = rows_of(sine_tables())
    batch = FirmwareBatch(3)
    batch.load_rows(rows)
    batch.set("TF_dq2", np.full(2503, 0.5), mask=np.array([False, True, True]))
    assert batch.table_sets() == 2  # instances 1 and 2 wrote the same: they share again
    assert np.shares_memory(batch.table(1, "TF_q1"), batch.table(2, "TF_q1"))
    assert np.array_equal(batch["TF_dq2"][0], rows[:, 3]) and (batch["TF_dq2"][1:] == 0.5).all()
    batch.load_rows(rows)  # the same rows again: one set for all, the written one freed
    assert batch.table_sets() == 1 and np.array_equal(batch["TF_dq2"][1], rows[:, 3])


def test_a_restore_keeps_every_bit_and_makes_a_buffer_where_one_is_needed():
    rows = rows_of(sine_tables())
    fw = single(rows)
    for a, b in following_positions(700, rows=600):
        fw.tick(int(a), int(b))
    batch = FirmwareBatch(2, keep_saved=False)
    batch.load_rows(rows)
    batch.restore(1, fw.snapshot())  # a state that saved something: instance 1 now keeps a buffer
    assert batch.keeps_saved(1) and not batch.keeps_saved(0)
    assert batch.snapshot(1) == fw.snapshot()
    assert batch.table_sets() == 1  # the same tables as instance 0's: shared
    assert batch.instance(1).snapshot() == fw.snapshot()
    assert batch.peek(1, OUTPUT.address) == fw.peek(OUTPUT.address)


def test_an_instance_made_later_has_the_variables_of_when_it_was_asked_for():
    rows = rows_of(sine_tables())
    batch = FirmwareBatch(2, keep_saved=False)
    batch.load_rows(rows)
    tracking(batch)
    positions = np.stack([following_positions(400, rows=600, seed=j) for j in range(2)], axis=1)
    for t in range(300):
        batch.tick(positions[t])
    want = batch.snapshot(1)
    later = batch.instance(1, later=True)
    for t in range(300, 400):
        batch.tick(positions[t])
    assert later["k"] == np.frombuffer(want, dtype=np.uint32)[Firmware.variable("k").offset] != batch["k"][1]
    assert later.snapshot() == want and later.implementation == "c"
