"""One engine: a single run is run_batch([spec])[0], and every instance of a
batch gives its single run's figures and saved words bit for bit."""

import dataclasses

import numpy as np
import pytest

from nsklab import traj
from nsklab.host.core.experiment import run, run_batch
from nsklab.host.core.spec import ExperimentSpec

BASE = ExperimentSpec(amp=0.3, freq=1.0, cycles=1, save_mode=5)


def mixed():
    """Specs of one timeline shape, each with its own controller and plant."""
    return [
        BASE.with_settings([("controller", "ACD")]),
        BASE.with_settings([("controller", "PD"), ("plant.p1", 3.6)]),
        BASE.with_settings([("controller", "ACS"), ("plant.lugre.link1.fs", 8.0), ("payload", 3.0)]),
        BASE.with_settings([("controller", "CT"), ("friction", "dahl")]),
        BASE.with_settings([("controller", "AC"), ("friction", "stribeck")]),  # the plant's scalar path
        BASE.with_settings([("controller", "ACD"), ("plant.resolver_noise", 1.0)]),  # a seeded sensor stage
    ]


def saved_words(result) -> np.ndarray:
    k = result.session.saved_k or result.session.fw["k"]
    return result.session.fw.table("TF_output")[:k].view(np.uint32)


def same(a, b) -> None:
    """Every figure and every saved word equal (==, not isclose)."""
    assert a.row == b.row
    assert a.sum_squares == b.sum_squares and a.peaks == b.peaks
    assert a.session.saved_k == b.session.saved_k and a.session.saved_mode == b.session.saved_mode
    assert np.array_equal(saved_words(a), saved_words(b))


def test_every_instance_of_a_mixed_batch_has_its_single_runs_bits():
    batch, timing = run_batch(mixed())
    assert timing["instances"] == 6
    for spec, got in zip(mixed(), batch):
        single = run(spec)
        assert got.stop_tick is None and got.ticks_tracked == single.ticks_tracked == 500
        same(got, single)


def stopping_spec(tmp_path) -> ExperimentSpec:
    text = traj.tra_text(traj.sine(0.3, 1.0, 0.3, 1.0)).splitlines(keepends=True)
    text[200] = "1e30 1e30 0 0 0 0 \n"
    (tmp_path / "t.tra").write_text("".join(text))
    return ExperimentSpec(cycles=1, save_mode=5, traj="t.tra", points=500, controller="PD")


@pytest.mark.parametrize(
    "kind",
    ["payload step", "resolver noise", "stage", "safety stop"],
)
def test_seven_copies_of_a_spec_are_its_single_run(kind, tmp_path):
    spec = {
        "payload step": BASE.with_settings([("controller", "ACS"), ("payload", 5.0), ("payload_at", 0.4)]),
        "resolver noise": BASE.with_settings([("controller", "ACD"), ("plant.resolver_noise", 1.5), ("seed", 3)]),
        "stage": dataclasses.replace(
            BASE, controller="CT", stages=("ResolverOffset(link=1, counts=40, start=700)", "DacGain(link=2, gain=0.7)")
        ),  # fmt: skip
        "safety stop": stopping_spec(tmp_path),
    }[kind]
    single = run(spec, tmp_path)
    batch, _ = run_batch([spec] * 7, tmp_path, records=True)
    for got in batch:
        same(got, single)
        assert got.stop_tick == single.stop_tick and got.stopped == single.stopped
        a, b = got.session.recorder, single.session.recorder
        assert np.array_equal(a.positions_array(), b.positions_array())
        assert a.actions == b.actions and a.record_ticks == b.record_ticks
    if kind == "safety stop":
        assert single.stop_tick is not None and single.ticks_tracked == 200


def test_a_safety_stop_freezes_that_instance_only(tmp_path):
    (tmp_path / "ok.tra").write_text(traj.tra_text(traj.sine(0.3, 1.0, 0.3, 1.0)))
    good = ExperimentSpec(cycles=1, save_mode=5, traj="ok.tra", points=500, controller="PD")
    stopping = stopping_spec(tmp_path)
    results, _ = run_batch([good, stopping, good], tmp_path)
    singles = [run(good, tmp_path), run(stopping, tmp_path), run(good, tmp_path)]
    for got, single in zip(results, singles):
        same(got, single)
    assert results[1].stop_tick == singles[1].stop_tick and results[1].ticks_tracked == 200
    assert results[0].row == results[2].row


def test_a_batch_must_share_its_timeline():
    with pytest.raises(ValueError, match="share"):
        run_batch([BASE, BASE.with_settings([("cycles", 2)])])
