"""Batch runs: N experiments in lock step give each one's single-run figures."""

import math

import pytest

from nsklab.host.batch.runner import run_batch
from nsklab.host.core.experiment import run
from nsklab.host.core.spec import ExperimentSpec

BASE = ExperimentSpec(amp=0.3, freq=1.0, cycles=1, save_mode=5)


def specs():
    return [
        BASE.with_settings([("controller", "ACD")]),
        BASE.with_settings([("controller", "PD"), ("plant.p1", 3.6)]),
        BASE.with_settings([("controller", "ACS"), ("plant.lugre.link1.fs", 8.0), ("payload", 3.0)]),
        BASE.with_settings([("controller", "CT"), ("friction", "dahl")]),
        BASE.with_settings([("controller", "AC"), ("friction", "stribeck")]),  # the scalar path
        BASE.with_settings([("controller", "ACD"), ("plant.resolver_noise", 1.0)]),  # the scalar path, seeded
        BASE.with_settings([("controller", "PD"), ("payload", 5.0), ("plant.payload_at", 0.4)]),
    ]


def test_every_instance_has_its_single_runs_figures():
    batch, timing = run_batch(specs())
    assert timing["instances"] == 7 and timing["instance_ticks"] > 7 * 1800
    for spec, got in zip(specs(), batch):
        single = run(spec)
        assert got.stop_tick is None and got.ticks_tracked == single.ticks_tracked == 500
        assert math.isclose(got.norm1, single.norm2[0], rel_tol=1e-12)
        assert math.isclose(got.norm2, single.norm2[1], rel_tol=1e-12)
        assert (got.max1, got.max2) == tuple(single.max_abs.tolist())
        assert got.saturated == single.session.ex.arm.saturations and got.faults == single.session.fw.faults


def test_a_safety_stop_freezes_that_instance_only(tmp_path):
    from nsklab import traj

    text = traj.tra_text(traj.sine(0.3, 1.0, 0.3, 1.0)).splitlines(keepends=True)
    text[200] = "1e30 1e30 0 0 0 0 \n"
    (tmp_path / "t.tra").write_text("".join(text))
    (tmp_path / "ok.tra").write_text(traj.tra_text(traj.sine(0.3, 1.0, 0.3, 1.0)))
    good = ExperimentSpec(cycles=1, save_mode=5, traj="ok.tra", points=500, controller="PD")
    stopping = ExperimentSpec(cycles=1, save_mode=5, traj="t.tra", points=500, controller="PD")
    results, _ = run_batch([good, stopping, good], tmp_path)
    singles = [run(good, tmp_path), run(stopping, tmp_path), run(good, tmp_path)]
    for got, single in zip(results, singles):
        assert (got.stop_tick is None) == (single.stopped is None) and got.ticks_tracked == single.ticks_tracked
        assert math.isclose(got.norm1, single.norm2[0], rel_tol=1e-12)
        assert got.faults == single.session.fw.faults
    assert results[1].stop_tick == singles[1].stop_tick and results[1].ticks_tracked == 200
    assert results[0].stop_tick is None and results[0] == results[2]


def test_a_batch_must_share_its_timeline():
    with pytest.raises(ValueError, match="share"):
        run_batch([BASE, BASE.with_settings([("cycles", 2)])])
