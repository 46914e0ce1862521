"""A sweep's batch (issue 22): its instances share the trajectory's tables
and, keeping nothing saved, give every figure of their single runs."""

import numpy as np
import pytest

from nsklab.firmware.batch import FirmwareBatch
from nsklab.host.core.experiment import run, run_batch
from nsklab.host.core.spec import ExperimentSpec

BASE = ExperimentSpec(amp=0.3, freq=1.0, cycles=1, save_mode=0)
SPECS = [
    BASE.with_settings([("controller", "ACD")]),
    BASE.with_settings([("controller", "PD"), ("plant.p1", 3.6)]),
    BASE.with_settings([("controller", "ACD6"), ("payload", 3.0)]),
]


def test_without_save_buffers_every_figure_is_the_single_runs(monkeypatch):
    batches = []
    made = FirmwareBatch.__init__

    def spy(self, *args, **kwargs):
        made(self, *args, **kwargs)
        batches.append(self)

    monkeypatch.setattr(FirmwareBatch, "__init__", spy)
    light, _ = run_batch(SPECS, keep_saved=False)
    (batch,) = batches
    assert batch.table_sets() == 1 and not any(batch.keeps_saved(j) for j in range(batch.n))
    assert batch.bytes_per_instance < 21 * 1024  # a core, a third of one table set
    full, _ = run_batch(SPECS)
    for spec, a, b in zip(SPECS, light, full):
        single = run(spec)
        assert a.row == b.row == single.row
        assert a.sum_squares == single.sum_squares and a.peaks == single.peaks
        assert a.session.saved_k == b.session.saved_k == single.session.saved_k > 0
        assert not a.session.fw.table("TF_output").any()  # nothing kept...
        k = single.session.saved_k
        assert np.array_equal(b.session.fw.table("TF_output")[:k].view(np.uint32),
                              single.session.fw.table("TF_output")[:k].view(np.uint32))  # fmt: skip


def test_records_need_the_save_buffers():
    with pytest.raises(ValueError, match="keep_saved"):
        run_batch(SPECS, records=True, keep_saved=False)
