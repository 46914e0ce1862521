"""The batch firmware: N instances in one array, one C call a tick; each
instance's bits are those of a separate Firmware given the same inputs."""

import numpy as np
import pytest

from nsklab.firmware import LAWS, Firmware
from nsklab.firmware.batch import FirmwareBatch
from tests.firmware.lockstep import following_positions, sine_tables


def test_each_instance_equals_its_own_firmware():
    """One instance per law of the table (and one more ACD), each saving in a mode of its own law."""
    n, ticks = len(LAWS) + 1, 1500
    rng = np.random.default_rng(5)
    batch = FirmwareBatch(n)
    singles = [Firmware() for _ in range(n)]
    tables = sine_tables()
    rows = np.column_stack([tables[k] for k in ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")])
    batch.load_rows(rows)
    flags = np.array([law.flag for law in LAWS] + [2], dtype=float)
    kp = rng.uniform(500, 3000, n)
    batch["VF_controlflag"], batch["VF_kp1"], batch["VI_PTS"], batch["Host_Trigger"] = flags, kp, 600, 1.0
    batch["iSave"] = np.array([law.save_modes[-1] for law in LAWS] + [0])
    for j, fw in enumerate(singles):
        for name in ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2"):
            fw.table(name)[:] = tables[name]
        fw["VF_controlflag"], fw["VF_kp1"], fw["VI_PTS"], fw["Host_Trigger"] = flags[j], kp[j], 600, 1.0
        fw["iSave"] = int(batch["iSave"][j])
    positions = np.stack([following_positions(ticks, rows=600, seed=j) for j in range(n)], axis=1)
    for t in range(ticks):
        if t == 700:  # a host write to one instance only
            batch.view("VF_kd1")[3] = np.float32(10.0)
            singles[3]["VF_kd1"] = 10.0
        u = batch.tick(positions[t])
        for j, fw in enumerate(singles):
            assert tuple(u[j]) == fw.tick(int(positions[t, j, 0]), int(positions[t, j, 1])), (t, j)
    for j, fw in enumerate(singles):
        assert batch.snapshot(j) == fw.snapshot(), j


def test_variables_per_instance_and_shared_tables():
    batch = FirmwareBatch(3)
    batch["VF_kp1"] = [1.0, 2.0, 3.0]
    assert batch["VF_kp1"].tolist() == [1.0, 2.0, 3.0] and batch["VF_kp1"].dtype == np.float32
    batch["TF_q1"] = np.arange(2503, dtype=np.float32)  # one row for every instance
    assert np.array_equal(batch["TF_q1"][2], np.arange(2503, dtype=np.float32))
    batch.restore(1, Firmware().snapshot())
    assert batch["VF_kp1"].tolist() == [1.0, Firmware()["VF_kp1"], 3.0]
    for name, value, message in [("VF_kp1", 1e39, "out of its range"), ("VI_PTS", 2.5, "whole number"),
                                 ("k", -1, "out of range"), ("VF_nope", 1, "VF_kp1")]:  # fmt: skip
        with pytest.raises((ValueError, KeyError), match=message):
            batch[name] = value
    with pytest.raises(ValueError, match="instances"):
        FirmwareBatch(0)
